"""berth realtime and simulate --solver fixed on the command line."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from tests.conftest import assert_user_error

ROOT = Path(__file__).resolve().parents[2]
TRACE = ROOT / "reference_data/mb_1mms_long.csv"
KEYS = {"step_s", "substeps", "steps", "p50_us", "p99_us", "max_us", "overruns", "max_error_m"}


def test_realtime_reports_every_key_and_the_accuracy(run_cli, free_params):
    result = run_cli("realtime", "--params", free_params["extended"], "--trace", TRACE,
                     "--steps", "2000", "--json")
    assert result.code == 0, result.err
    s = json.loads(result.out)
    assert KEYS <= set(s)
    assert s["steps"] == 2000 and s["step_s"] == 1e-3 and s["substeps"] == 10
    assert s["p50_us"] <= s["p99_us"] <= s["max_us"] and 0 <= s["overruns"] <= 2000
    assert s["max_error_m"] <= 1e-6 and s["error_window_s"] == 0.5
    assert s["model"] == "extended"


def test_realtime_without_a_trace_starts_from_the_scenario(run_cli, free_params):
    result = run_cli("realtime", "--params", free_params["paper"], "--steps", "100",
                     "--step", "5e-4", "--substeps", "5")
    assert result.code == 0, result.err
    assert "paper model, free-running, 100 steps of 0.0005 s (5 RK4 substeps" in result.out


def test_bad_realtime_and_fixed_options_are_one_line(run_cli, free_params, tmp_path):
    p = free_params["extended"]
    out = tmp_path / "sim.csv"
    bare = tmp_path / "bare.toml"  # no [calibration] record: any source may be asked for
    bare.write_text(Path(p).read_text().split("[calibration]")[0])
    cases = [
        (("realtime", "--params", p, "--steps", "0"), ("--steps",)),
        (("realtime", "--params", p, "--step", "-1e-3"), ("--step", "> 0")),
        (("realtime", "--params", p, "--substeps", "100001"), ("--substeps",)),
        (("realtime", "--params", ROOT / "configs/calibrated_1mms.toml"),
         ("penetration = 'trace'",)),
        (("simulate", "--params", bare, "--trace", TRACE, "--penetration", "trace", "--solver",
          "fixed", "--out", out), ("--solver fixed", "free-running")),
        (("simulate", "--params", p, "--trace", TRACE, "--penetration", "model", "--step",
          "1e-3", "--out", out), ("--step", "only for --solver fixed")),
    ]
    for args, fragments in cases:
        assert_user_error(run_cli(*args), *fragments)
    assert not out.exists()


def test_simulate_fixed_writes_the_trace_on_the_reference_grid(run_cli, free_params, tmp_path):
    from berthcli.io.traces import read_trace

    out = tmp_path / "sim.csv"
    result = run_cli("simulate", "--params", free_params["paper"], "--trace", TRACE,
                     "--penetration", "model", "--solver", "fixed", "--substeps", "20",
                     "--out", out, "--json")
    assert result.code == 0, result.err
    s = json.loads(result.out)
    assert (s["solver"], s["substeps"], s["steps"]) == ("fixed", 20, 500)
    sim, ref = read_trace(out), read_trace(TRACE)
    assert (sim.t == ref.t).all()


def test_a_trace_calibrated_file_is_refused_saying_what_the_rig_needs(run_cli, tmp_path):
    """realtime and export fmu once blamed a --penetration option neither command has."""
    trace_fit = ROOT / "configs/calibrated_1mms.toml"  # calibrated trace-driven
    for command in (("realtime",), ("export", "fmu", "--out", tmp_path / "x.fmu")):
        result = run_cli(*command, "--params", trace_fit, "--trace", TRACE)
        name = "berth " + " ".join(command[:2] if command[0] == "export" else command)
        assert_user_error(result, f"{trace_fit}: calibrated with the clamp forces trace-driven "
                          f"(penetration = 'trace'); {name} runs the free-running model, which "
                          "needs a free-running calibration: make one with berth calibrate "
                          "TRACE --scenario S.toml --penetration model")
        assert "--penetration model was given" not in result.err
    assert not (tmp_path / "x.fmu").exists()


def test_the_fmu_and_realtime_say_where_each_parameter_group_came_from(run_cli, tmp_path):
    """A parameter file with only [contact] once gave an FMU with the paper's Table 4 arm
    without a word."""
    contact = tmp_path / "contact.toml"
    contact.write_text("[contact]\nk_sx = 3.3682e7\nc_sx = 2.079\nk_dx = 3.126e7\n"
                       "c_dx = 1.9297\nalpha = 6.17e-8\n")
    scenario = ROOT / "configs/free_running.toml"
    said = (f"arm from {scenario} [extended] (not in {contact}), contact from {contact} "
            f"[contact], friction from {scenario} [friction], geometry from {scenario} "
            "[geometry]").replace(str(ROOT) + "/", "")
    result = run_cli("realtime", "--params", contact, "--scenario", scenario, "--trace", TRACE,
                     "--steps", "10")
    assert result.code == 0, result.err
    assert f"parameters: {said}" in result.out.replace(str(ROOT) + "/", "")
    fmu = tmp_path / "c.fmu"
    result = run_cli("export", "fmu", "--params", contact, "--scenario", scenario, "--trace",
                     TRACE, "--out", fmu)
    assert result.code == 0, result.err
    assert f"berth: parameters: {said}" in result.err.replace(str(ROOT) + "/", "")
    import zipfile

    description = zipfile.ZipFile(fmu).read("modelDescription.xml").decode()
    assert said.replace(str(ROOT) + "/", "") in description.replace(str(ROOT) + "/", "")



def test_realtime_beyond_the_substeps_stability_names_the_rate(run_cli):
    """The foreign stand-in's grasp damping is far beyond RK4's limit at 1 kHz and 10 substeps
    (tests/unit/test_fixed_step.py): berth realtime says which rate and by how much, as
    simulate --solver fixed does, not only that the state is not finite."""
    import re

    result = run_cli("realtime", "--params", ROOT / "configs/calibrated_foreign.toml",
                     "--scenario", ROOT / "configs/foreign.toml", "--trace",
                     ROOT / "reference_data/foreign_a_long.csv", "--steps", "500")
    assert result.code == 1 and result.out == ""
    (line,) = result.err.strip().splitlines()
    found = re.fullmatch(r"berth: computation failed: realtime: the state is not finite after "
                         r"500 steps of 0\.001 s; the substep 0\.0001 s times the fastest rate, "
                         r"C_g,\w/I3 = (\S+) 1/s, is (\S+) \(RK4 is stable below about 2\.8\): "
                         r"more --substeps", line)
    assert found, line
    rate, times = map(float, found.groups())
    assert times > 2.8 and times == pytest.approx(1e-4 * rate, rel=1e-2)
