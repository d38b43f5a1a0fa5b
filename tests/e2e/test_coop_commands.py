"""berth simulate, validate and calibrate on the cooperative LPM scenario (configs/coop.toml):
N-body outputs, one-line refusals of the options it does not take."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from berthcli.io.traces import read_trace

ROOT = Path(__file__).resolve().parents[2]
COOP = ROOT / "configs/coop.toml"
LONG = ROOT / "reference_data/coop_b_long.csv"


def test_simulate_writes_the_n_body_trace(run_cli, tmp_path):
    out = tmp_path / "lpm.csv"
    res = run_cli("simulate", "--scenario", COOP, "--trace", LONG, "--t-end", "0.02",
                  "--out", out)
    assert res.code == 0, res.err
    assert res.err.startswith(f"wrote {out}: 201 samples; cooperative model, kernel took ")
    lpm, ref = read_trace(out), read_trace(LONG)
    assert lpm.layout == ref.layout  # bodies, arms, grasps with their capture instants
    np.testing.assert_array_equal(lpm.t, ref.t[:201])
    for body in ref.layout.bodies:  # the start state is the trace's first sample (the ee's
        # centre of mass solved from the links' and gripper's velocities: to rounding)
        np.testing.assert_array_equal(lpm.body_positions(body)[0], ref.body_positions(body)[0])
        np.testing.assert_allclose(lpm.body_velocities(body)[0], ref.body_velocities(body)[0],
                                   rtol=1e-12, atol=1e-18)
    # b captures at 0.1 s: in the first 20 ms its free jaws carry at most the reference's bar
    # (1e-3 of the 150 N preload), a grasp's couple acting only from its capture on
    assert lpm.grasp_channels("b")["fn"].max() < 0.15
    assert [g.capture for g in lpm.layout.grasps] == [0.0, 0.1]


@pytest.mark.parametrize(("command", "option", "value"), [
    ("simulate", "--solver", "ode45"), ("validate", "--window", "0:0.01"),
    ("calibrate", "--model", "extended"),
])
def test_an_option_a_cooperative_scenario_does_not_take_is_one_line(run_cli, tmp_path,
                                                                    command, option, value):
    extra = ["--out", tmp_path / "x.csv"] if command == "simulate" else []
    res = run_cli(command, "--scenario", COOP, option, value, *extra)
    assert res.code == 2
    assert res.err == (f"berth: error: {option}: not for a cooperative scenario (the composed "
                       "LPM runs with the compiled kernel, its clamps as the scenario says; "
                       "docs/cli.md)\n")
    assert not (tmp_path / "x.csv").exists()


def test_validate_scores_every_body_and_coupling(run_cli, tmp_path):
    res = run_cli("validate", "--scenario", COOP, LONG, "--out", tmp_path / "rep", "--json")
    assert res.code == 0, res.err
    summary = json.loads(res.out)
    assert [(r["trace"], r["window"]) for r in summary["results"]] == [
        ("coop_b_long.csv", "25 ms"), ("coop_b_long.csv", "0.5 s")]
    for r in summary["results"]:
        assert set(r["bodies"]) == {"servicer_a", "servicer_b", "target", "ee_a", "ee_b"}
        assert set(r["couplings"]) == {"arm a", "grasp a", "arm b", "grasp b"}
    written = json.loads((tmp_path / "rep" / "coop_validation.json").read_text())
    assert written["results"] == summary["results"]


def test_fit_contact_fits_every_grasp_of_an_n_body_trace(run_cli):
    res = run_cli("fit-contact", LONG, "--scenario", COOP, "--json")
    assert res.code == 0, res.err
    grasps = json.loads(res.out)["grasps"]
    assert set(grasps) == {"a", "b"}
    for g in grasps.values():  # the scene's law, k = 3.3e7 and 3.1e7 N/m
        assert g["sx"]["k"] == pytest.approx(3.3e7, rel=1e-3)
        assert g["dx"]["k"] == pytest.approx(3.1e7, rel=1e-3)
        assert g["sx"]["r2_force"] > 0.999
    # b captures at 0.1 s: its free jaws' first 1000 samples fall below the force floor
    assert 1000 <= grasps["b"]["sx"]["n_rejected"] <= 1010
    assert grasps["a"]["sx"]["n_rejected"] == 0


def test_fit_contact_on_an_n_body_trace_needs_an_alpha_and_writes_no_file(run_cli, tmp_path):
    res = run_cli("fit-contact", LONG)
    assert res.code == 2
    assert res.err == (f"berth: error: {LONG}: an N-body trace: give --alpha, or --scenario a "
                       "cooperative scenario (its [contact] alpha)\n")
    res = run_cli("fit-contact", LONG, "--alpha", "3e-5", "--out", tmp_path / "p.toml")
    assert res.code == 2 and res.err.startswith("berth: error: --out: not for a cooperative")
    assert not (tmp_path / "p.toml").exists()


def test_validate_runs_the_grasps_free_running_when_asked(run_cli, tmp_path):
    """--penetration model: each grasp's clamp forces from its jaws' own state (the scenario's
    default is trace-driven); the scores are the free-running run's, not the trace-driven's."""
    free = run_cli("validate", "--scenario", COOP, LONG, "--penetration", "model", "--json",
                   "--out", tmp_path / "rep")
    assert free.code == 0, free.err
    driven = run_cli("validate", "--scenario", COOP, LONG, "--json")
    assert driven.code == 0, driven.err
    free, driven = json.loads(free.out), json.loads(driven.out)
    assert (free["penetration"], driven["penetration"]) == ("model", "trace")
    assert [r["window"] for r in free["results"]] == ["25 ms", "0.5 s"]
    assert free["results"][1]["mean_r2_position"] != driven["results"][1]["mean_r2_position"]
    written = json.loads((tmp_path / "rep" / "coop_validation.json").read_text())
    assert written["penetration"] == "model"


def test_a_penetration_the_composed_lpm_does_not_run_is_one_line(run_cli, tmp_path):
    res = run_cli("validate", "--scenario", COOP, LONG, "--penetration", "hold", "--out",
                  tmp_path / "rep")
    assert res.code == 2
    assert res.err == ("berth: error: --penetration: a cooperative scenario runs trace or "
                       "model, got 'hold'\n")
    assert not (tmp_path / "rep").exists()


def test_simulate_free_running_writes_the_jaws_own_clamp_forces(run_cli, tmp_path):
    """A scenario with [contact] penetration = "model": the trace's clamp channels give the
    jaws' start; the written clamp forces are the model's own (A's preloaded pads within 0.5 N
    of MuJoCo's over 20 ms, not the trace's numbers)."""
    text = (COOP.read_text().replace('penetration = "trace"', 'penetration = "model"')
            .replace('"../reference_data/', f'"{ROOT}/reference_data/')
            .replace('params = "calibrated_coop.toml"',
                     f'params = "{ROOT}/configs/calibrated_coop.toml"'))
    scenario, out = tmp_path / "coop_free.toml", tmp_path / "lpm.csv"
    scenario.write_text(text)
    res = run_cli("simulate", "--scenario", scenario, "--trace", LONG, "--t-end", "0.02",
                  "--out", out, "--json")
    assert res.code == 0, res.err
    assert json.loads(res.out)["penetration"] == "model"
    lpm, ref = read_trace(out), read_trace(LONG)
    assert "free-running" in lpm.meta["note"]
    for g in ("a", "b"):
        mine, theirs = lpm.grasp_channels(g), ref.grasp_channels(g)
        np.testing.assert_allclose(mine["pen"][0], theirs["pen"][0], rtol=0, atol=1e-15)
        assert not np.array_equal(mine["fn"][1:], theirs["fn"][1:201])
    assert np.abs(lpm.grasp_channels("a")["fn"] - ref.grasp_channels("a")["fn"][:201]).max() < 0.5


def test_calibrate_refuses_a_penetration_the_composed_lpm_does_not_run(run_cli, tmp_path):
    res = run_cli("calibrate", "--scenario", COOP, "--penetration", "hold", "--out",
                  tmp_path / "cal.toml")
    assert res.code == 2
    assert res.err == ("berth: error: --penetration: a cooperative scenario runs trace or "
                       "model, got 'hold'\n")
    assert not (tmp_path / "cal.toml").exists()


def test_calibrate_free_running_fits_the_jaws_model_and_says_so(monkeypatch):
    """--penetration model: the swarm runs every grasp with its jaws (free-running), and the
    written record names it, so a calibration file says which LPM it was fitted on."""
    from berthcli import api
    from berthcli.fit import coop

    seen = []

    def swarm(model, cases, progress=None):
        seen.append((model.penetration, [c.clamps for c in cases]))
        return {}, {"cost": 0.5, "particles": 2, "iterations": 1, "seed": 1, "cases": []}

    monkeypatch.setattr(coop, "calibrate", swarm)
    result = api.calibrate_coop(COOP, [LONG], penetration="model")
    assert seen[0][0] == "model"
    assert all(c is None for clamps in seen[0][1] for c in clamps)  # no table: the jaws' own
    assert 'penetration = "model"' in result.toml()
    api.calibrate_coop(COOP, [LONG])
    assert seen[1][0] == "trace" and all(c is not None for c in seen[1][1][0])


def test_a_run_on_the_other_clamp_source_than_the_calibrations_is_warned(run_cli, tmp_path):
    """configs/calibrated_coop.toml was fitted free-running ([calibration] penetration =
    "model"): a trace-driven validate or simulate says so on stderr; a free-running one does
    not."""
    cal = ROOT / "configs/calibrated_coop.toml"
    warning = (f"berth: warning: {cal}: calibrated free-running (penetration = 'model'); this "
               "run is trace-driven: give --penetration model for the LPM it fitted\n")
    res = run_cli("validate", "--scenario", COOP, LONG, "--json")
    assert res.code == 0 and res.err == warning, res.err
    res = run_cli("simulate", "--scenario", COOP, "--trace", LONG, "--t-end", "0.01", "--out",
                  tmp_path / "lpm.csv")
    assert res.code == 0 and warning in res.err, res.err
    res = run_cli("validate", "--scenario", COOP, LONG, "--penetration", "model", "--json")
    assert res.code == 0 and res.err == "", res.err


def test_a_calibration_record_berth_did_not_write_is_no_warning(tmp_path):
    """A parameter file whose [calibration] has no penetration, or one berth does not know, is
    not taken as a clamp source (no warning, no error)."""
    from dataclasses import replace

    from berthcli.api.coop import fitted_elsewhere
    from berthcli.io.coop_model import load_coop_model

    model = load_coop_model(COOP)
    text = (ROOT / "configs/calibrated_coop.toml").read_text()
    for line in ('', 'penetration = "hold"\n'):
        params = tmp_path / "p.toml"
        params.write_text(text.replace('penetration = "model"\n', line))
        assert fitted_elsewhere(replace(model, params=params)) == []
    assert len(fitted_elsewhere(model)) == 1  # the shipped one: free-running, run trace-driven
