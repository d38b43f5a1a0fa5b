"""berth identify and calibrate --identifiability: which arm parameters the traces pin down."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from conftest import assert_user_error

from berthcli import api

REPO = Path(__file__).resolve().parents[2]
DATA, CONFIGS = REPO / "reference_data", REPO / "configs"


def test_the_lpm_own_trace_identifies_every_parameter_at_its_truth():
    """The recovery trace was made by the paper's LPM with known parameters: the optimum is
    the truth and every parameter is pinned down."""
    out = api.identify([DATA / "lpm_recovery.csv"], params=CONFIGS / "lpm_recovery_params.toml",
                       starts=2)
    truth = {"k_RX": 6e4, "c_RX": 3e3, "k_RY": 1.2e5, "c_RY": 1.5e4, "k_RZ": 4e4, "c_RZ": 8e3}
    for p in out["parameters"]:
        assert p["value"] == pytest.approx(truth[p["name"]], rel=1e-4), p["name"]
        assert p["identified"], (p["name"], p["reasons"])
        assert p["ci95"][1] / p["ci95"][0] < 1.001  # exact data: the round-off pins them
    from berthcli.report.identifiability import markdown

    assert "the optimum moved" not in markdown(out, "at the truth")  # it started there


def test_the_text_says_when_the_optimum_moved_and_the_steps_are_shown(run_cli):
    """The shipped calibration's optimum is on its own objective, not identify's: the re-fit
    moves it, and the text says so with the file's and the new values (it once showed k_RY
    29.69 against 95 513 in the file without a word); -v logs each step."""
    res = run_cli("-v", "identify", DATA / "mb_1mms.csv", "--params",
                  CONFIGS / "calibrated_1mms.toml", "--starts", "1")
    assert res.code == 0, res.err
    moved = [line for line in res.out.splitlines() if "the optimum moved" in line]
    assert len(moved) == 1 and "k_RY 2e+05 → " in moved[0], res.out
    for step in ("re-fitting the optimum", "profile of k_RX (1/6)", "profile of c_RZ (6/6)",
                 "least squares from start 1/1", "Fisher information"):
        assert f"berth: {step}" in res.err, step


@pytest.fixture(scope="module")
def shipped(run_cli_module):
    res = run_cli_module("identify", DATA / "mb_1mms.csv", "--params",
                         CONFIGS / "calibrated_1mms.toml", "--starts", "3", "--json")
    assert res.code == 0, res.err
    return json.loads(res.out)["identifiability"]


@pytest.fixture(scope="module")
def run_cli_module():
    import io
    from contextlib import redirect_stderr, redirect_stdout

    from conftest import CliResult

    from berthcli.cli import main

    def run(*args):
        out, err = io.StringIO(), io.StringIO()
        code = 0
        with redirect_stdout(out), redirect_stderr(err):
            try:
                main([str(a) for a in args])
            except SystemExit as exc:
                code = exc.code if isinstance(exc.code, int) else 0
        return CliResult(code, out.getvalue(), err.getvalue())

    return run


def test_the_shipped_paper_calibration_verdicts(shipped):
    """k_RZ sits on its zero bound (the 1 mm/s trace has no z arm stiffness to see); the x
    spring-damper is pinned down."""
    by = {p["name"]: p for p in shipped["parameters"]}
    assert not by["k_RZ"]["identified"] and "on a bound" in by["k_RZ"]["reasons"]
    assert by["k_RX"]["identified"] and by["c_RX"]["identified"]
    assert shipped["names"] == ["k_RX", "c_RX", "k_RY", "c_RY", "k_RZ", "c_RZ"]


def test_profiles_sit_above_the_optimum(shipped):
    """The reported optimum is the lowest chi2 the analysis met: no profile goes below it."""
    for p in shipped["parameters"]:
        for side in p["profile"].values():
            assert side["delta_chi2"] >= 0.0, p["name"]


def test_correlation_is_a_correlation_matrix(shipped):
    c = np.array(shipped["correlation"])
    np.testing.assert_allclose(c, c.T, atol=1e-12)
    np.testing.assert_allclose(np.diag(c), 1.0, atol=1e-9)
    assert np.all(np.abs(c) <= 1.0 + 1e-9)
    assert shipped["condition_number"] > 1.0


def test_calibrate_with_identifiability(run_cli):
    res = run_cli("calibrate", DATA / "mb_1mms.csv", "--particles", "6", "--iterations", "3",
                  "--identifiability", "--starts", "1", "--json")
    assert res.code == 0, res.err
    ident = json.loads(res.out)["identifiability"]
    assert [p["name"] for p in ident["parameters"]][:2] == ["k_RX", "c_RX"]
    assert {"name", "value", "identified", "se_log", "profile", "multistart"} <= set(
        ident["parameters"][0])


@pytest.mark.parametrize(("args", "fragment"), [
    (["--starts", "0"], "--starts: must be >= 1"),
    (["--model", "huge"], "--model: must be one of paper, extended"),
])
def test_bad_options(run_cli, args, fragment):
    assert_user_error(run_cli("identify", DATA / "mb_1mms.csv", *args), fragment)
