"""berth simulate --solver fixed and berth realtime on the cooperative LPM scenario
(configs/coop.toml): the composition's grasps free-running in the rig's fixed-step scheme."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from berthcli.api.coop_fixed import REFERENCE_ATOL
from berthcli.io.traces import read_trace

ROOT = Path(__file__).resolve().parents[2]
COOP = ROOT / "configs/coop.toml"
CASE_C = ROOT / "reference_data/coop_c_long.csv"  # b captures at 0.25 s


def adaptive_positions(duration: float) -> dict[str, np.ndarray]:
    """Each body's recorded position along coop_c, configs/coop.toml free-running, by the
    adaptive driver at rtol 1e-10 (the accuracy reference of berth realtime)."""
    from berthcli.fit import coop
    from berthcli.integrate import driver
    from berthcli.io.coop_model import load_coop_model

    model = load_coop_model(COOP).free_running()
    ref = read_trace(CASE_C)
    case = coop.case_of(model, ref, duration)
    a = coop.assembly_of(model, case.captures)
    bundle, p, pen_t, pen_d, pen_r = coop.compiled_inputs(a, case)
    y, _ = driver.run(p, case.y0, case.t, pen_t, pen_d, pen_r, rtol=1e-10, atol=REFERENCE_ATOL,
                      max_step=model.max_step, model=bundle)
    out = a.channels(y)
    return {b: ref.body_positions(b)[0] + out[:, 3 * i : 3 * i + 3]
            for i, b in enumerate(case.bodies)}


def test_simulate_fixed_runs_the_trace_driven_scenario_free_running(run_cli, tmp_path):
    """coop.toml is trace-driven: --solver fixed runs its grasps with their jaws (what a rig
    can run), on the trace's grid, through b's capture at 0.25 s; every body within 1e-6 m of
    the adaptive driver's free-running run (measured 1.4e-7 m over 0.5 s)."""
    out = tmp_path / "lpm.csv"
    res = run_cli("simulate", "--scenario", COOP, "--trace", CASE_C, "--t-end", "0.3",
                  "--solver", "fixed", "--out", out, "--json")
    assert res.code == 0, res.err
    s = json.loads(res.out)
    assert (s["solver"], s["penetration"], s["samples"]) == ("fixed", "model", 3001)
    assert (s["step_s"], s["substeps"], s["steps"], s["switches"]) == (1e-3, 10, 300, 2)
    lpm, ref = read_trace(out), read_trace(CASE_C)
    assert lpm.layout == ref.layout
    np.testing.assert_array_equal(lpm.t, ref.t[:3001])
    assert "free-running jaws, fixed steps of 0.001 s, 10 RK4 substeps each" in lpm.meta["note"]
    want = adaptive_positions(0.3)
    for body in ref.layout.bodies:
        assert np.abs(lpm.body_positions(body) - want[body]).max() <= 1e-6
    fn = lpm.grasp_channels("b")["fn"]  # b's jaws open until its capture, then the preload
    assert fn[lpm.t < 0.25].max() < 0.1 and np.abs(fn[-1] - 150.0).max() < 5.0


@pytest.mark.parametrize(("args", "message"), [
    (("--solver", "fixed", "--step", "0"), "--step: must be a finite time > 0 s, got 0"),
    (("--solver", "fixed", "--step", "1e-7"),
     "--step: 1e-07 s is below the floor of 1e-06 s (a communication step of 1 MHz)"),
    (("--solver", "fixed", "--substeps", "0"), "--substeps: must be >= 1, got 0"),
    (("--solver", "fixed", "--step", "1e-6", "--substeps", "1000"),
     "--step 1e-06 with --substeps 1000: 5e+08 RK4 substeps over the run (0.5 s); the work "
     "budget is 1e+08 substeps (a longer step, fewer substeps or a shorter run)"),
    (("--step", "1e-3"), "--step: only for --solver fixed, not kernel"),
    (("--substeps", "20"), "--substeps: only for --solver fixed, not kernel"),
    (("--solver", "ode45", "--substeps", "20"),
     "--solver: not for a cooperative scenario (the composed LPM runs with the compiled "
     "kernel, its clamps as the scenario says; docs/cli.md)"),
])
def test_bad_fixed_step_options_on_a_cooperative_scenario_are_one_line(run_cli, tmp_path,
                                                                       args, message):
    out = tmp_path / "lpm.csv"
    res = run_cli("simulate", "--scenario", COOP, "--trace", CASE_C, *args, "--out", out)
    assert res.code == 2
    assert res.err == f"berth: error: {message}\n"
    assert not out.exists()


def test_a_substep_beyond_the_compositions_stability_names_the_rate(run_cli, tmp_path):
    """4 substeps of 1 ms diverge (5 are stable); the failure names stiffest_rate's estimate."""
    out = tmp_path / "lpm.csv"
    res = run_cli("simulate", "--scenario", COOP, "--trace", CASE_C, "--solver", "fixed",
                  "--substeps", "4", "--out", out)
    assert res.code == 1
    assert ("the substep 0.00025 s times the fastest rate, grasp 0's C_g,x/I = 3.06e+04 1/s, is "
            "7.65 (RK4 is stable below about 2.8): more --substeps") in res.err
    assert not out.exists()


def test_realtime_steps_the_composition_as_a_rig(run_cli):
    """The rig loop on the composition from coop_c's first sample (b's capture at 0.25 s lands
    in the timed steps): every key, and the accuracy against the adaptive driver over 0.5 s
    within 1e-6 m (measured 1.4e-7 m)."""
    res = run_cli("realtime", "--scenario", COOP, "--trace", CASE_C, "--steps", "600", "--json")
    assert res.code == 0, res.err
    s = json.loads(res.out)
    assert (s["model"], s["steps"], s["step_s"], s["substeps"]) == ("cooperative", 600, 1e-3,
                                                                     10)
    assert s["p50_us"] <= s["p99_us"] <= s["max_us"]
    assert s["max_error_m"] <= 1e-6 and s["error_window_s"] == pytest.approx(0.5)
    assert s["parameters"] == {"arms and grasps": "configs/calibrated_coop.toml",
                               "bodies, jaws and contact": "configs/coop.toml"}


@pytest.mark.parametrize("option", [("--params", str(ROOT / "configs/calibrated_coop.toml")),
                                    ("--model", "extended")])
def test_realtime_refuses_what_a_cooperative_scenario_names_itself(run_cli, option):
    res = run_cli("realtime", "--scenario", COOP, *option)
    assert res.code == 2
    assert res.err == (f"berth: error: {option[0]}: not for a cooperative scenario (the composed "
                       "LPM runs with the compiled kernel, its clamps as the scenario says; "
                       "docs/cli.md)\n")


@pytest.mark.parametrize("command", ["simulate", "realtime"])
def test_a_servicer_without_its_preload_cannot_run_free_running(run_cli, tmp_path, command):
    """--solver fixed and realtime run the grasps with their jaws: a servicer that states no
    preload is one line, naming the file and the servicer, and nothing is written."""
    text = COOP.read_text().replace('"../', f'"{ROOT}/').replace(
        'params = "calibrated_coop.toml"', f'params = "{ROOT}/configs/calibrated_coop.toml"')
    cut = text.rindex("preload = 150.0")
    scenario = tmp_path / "no_preload.toml"
    scenario.write_text(text[:cut] + text[text.index("\n", cut) + 1 :])
    out = tmp_path / "lpm.csv"
    extra = ("--solver", "fixed", "--out", out) if command == "simulate" else ()
    res = run_cli(command, "--scenario", scenario, *extra)
    assert res.code == 2
    assert res.err == (f"berth: error: {scenario}: [servicers.b] preload: missing; penetration "
                       "= \"model\" (free-running grasps) needs every servicer's jaws and "
                       "preload\n")
    assert not out.exists()
