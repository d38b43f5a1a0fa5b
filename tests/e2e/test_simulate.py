"""berth simulate: every solver on the bundled 1 mm/s scenario, and its bad-input errors."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from conftest import assert_user_error

from berthcli.integrate.solvers import SOLVERS
from berthcli.io.config import load_scenario
from berthcli.io.param_files import load_params
from berthcli.io.traces import read_trace

ROOT = Path(__file__).resolve().parents[2]
SCENARIO = ROOT / "configs/paper_1mms.toml"
MB = ROOT / "reference_data/mb_1mms.csv"


@pytest.mark.parametrize("solver", list(SOLVERS))
def test_simulate_runs_every_solver_on_the_paper_scenario(run_cli, tmp_path, solver):
    out = tmp_path / "sim.csv"
    r = run_cli("simulate", "--scenario", SCENARIO, "--solver", solver, "--out", out, "--json")
    assert r.code == 0, r.err
    report = json.loads(r.out)
    assert report["solver"] == solver
    assert report["rhs_evaluations"] > 0 and report["wall_s"] > 0
    sim = read_trace(out)
    assert sim.t[0] == pytest.approx(6.975) and sim.t[-1] == pytest.approx(7.0)
    assert sim.meta["solver"] == solver and sim.meta["penetration"] == "hold"
    # arm, clamps and friction are internal forces: the three bodies' total linear momentum is
    # conserved (every method here keeps a linear invariant up to rounding and Newton's residual)
    p = load_scenario(SCENARIO).lpm_params()
    momentum = sum(m * sim.columns(tuple(f"{body}_v{a}" for a in "xyz")) for m, body in
                   ((p.m_chaser, "chaser"), (p.m_target, "target"), (p.m_ee, "ee")))
    target = p.m_target * np.abs(sim.columns(("target_vx", "target_vy", "target_vz"))).max()
    assert np.abs(momentum - momentum[0]).max() < 1e-12 * target


def test_simulate_follows_a_trace_on_its_grid(run_cli, tmp_path):
    out = tmp_path / "sim.csv"
    r = run_cli("simulate", "--trace", MB, "--out", out, "--t-end", "6.985")
    assert r.code == 0, r.err
    ref, sim = read_trace(MB), read_trace(out)
    n = len(sim)
    np.testing.assert_array_equal(sim.t, ref.t[:n])
    np.testing.assert_array_equal(sim.positions()[0], ref.positions()[0])  # absolute at t0
    np.testing.assert_array_equal(sim.velocities()[0], ref.velocities()[0])
    np.testing.assert_array_equal(sim.penetrations(), ref.penetrations()[:n])
    assert sim.meta["source"]["sha256"]


@pytest.mark.parametrize(
    ("args", "fragments"),
    [
        (["--solver", "ode99"], ["--solver", "ode99"]),
        (["--trace", "missing.csv"], ["missing.csv", "file not found"]),
        (["--t-end", "6.0"], ["--t-end", "not after"]),
        (["--trace", str(MB), "--t-end", "9.0"], ["--t-end", "after the trace's end"]),
        (["--params", "nope.toml"], ["nope.toml", "file not found"]),
    ],
)
def test_simulate_bad_input_is_one_line_and_no_output(run_cli, tmp_path, args, fragments):
    out = tmp_path / "sim.csv"
    r = run_cli("simulate", *args, "--out", out)
    assert_user_error(r, *fragments)
    assert not out.exists()


EXTENDED_1MMS = ROOT / "configs/calibrated_extended_1mms.toml"


def test_simulate_runs_the_model_whose_arm_the_parameter_file_holds(run_cli, tmp_path):
    """An [extended]-only file once ran eq. (7) with the scenario's Table 4 arm, exit 0."""
    from berthcli.fit.metrics import r2

    out = tmp_path / "sim.csv"
    r = run_cli("simulate", "--trace", MB, "--params", EXTENDED_1MMS, "--out", out, "--json")
    assert r.code == 0, r.err
    assert json.loads(r.out)["model"] == "extended"
    sim, ref = read_trace(out), read_trace(MB)
    assert sim.meta["model"] == "extended" and "arm" not in sim.meta["params"]
    assert sim.meta["extended"]["K_t"] == list(load_params(EXTENDED_1MMS).extended.vector("K_t"))
    # its calibration's figure (README): mean position R^2 0.997 on this trace
    scores = r2(ref.state_matrix()[:, :9], sim.state_matrix()[:, :9])
    assert np.nanmean(scores) > 0.99


def test_a_parameter_section_the_chosen_model_does_not_use_is_refused(run_cli, tmp_path):
    out = tmp_path / "sim.csv"
    r = run_cli("simulate", "--trace", MB, "--params", EXTENDED_1MMS, "--model", "paper",
                "--out", out)
    assert_user_error(r, "calibrated_extended_1mms.toml", "holds [extended]",
                      "--model paper needs [arm]")
    both = tmp_path / "both.toml"
    both.write_text(EXTENDED_1MMS.read_text().replace("[calibration]", "[drop]").split(
        "[drop]")[0] + (ROOT / "configs/calibrated_1mms.toml").read_text().split("[contact]")[0])
    r = run_cli("simulate", "--params", both, "--out", out)
    assert_user_error(r, "both.toml", "holds both [arm] and [extended]", "--model")
    assert not out.exists()


# --------------------------------------------------------------------------------------------
# stiff and diverging runs: bounded work, the real cause named
# --------------------------------------------------------------------------------------------
def stiff_params(tmp_path, **arm) -> Path:
    text = (ROOT / "configs/calibrated_1mms.toml").read_text().split("[calibration]")[0]
    path = tmp_path / "stiff.toml"
    path.write_text(text.replace(text[text.index("[arm]"):text.index("[contact]")],
                                 f"[arm]\nk = {arm['k']}\nc = {arm['c']}\n\n"))
    return path


@pytest.mark.parametrize("solver", ["kernel", "ode23"])
def test_a_too_stiff_run_stops_with_its_stiffest_mode_named(run_cli, tmp_path, solver):
    """Arm damping 1e12 N s/m ran the kernel for 165 s, ode23/45/78 past 60 s."""
    params = stiff_params(tmp_path, k=[1e5, 1e5, 1e5], c=[1e12, 1e12, 1e12])
    out = tmp_path / "sim.csv"
    r = run_cli("simulate", "--trace", MB, "--params", params, "--solver", solver, "--out", out)
    assert r.code == 1, r.err
    assert "too stiff" in r.err and "arm c_RX/m3 = 7.14e+10 1/s" in r.err
    assert len(r.err.strip().splitlines()) == 1 and not out.exists()


def test_rk4_refuses_a_step_that_cannot_resolve_the_contact(run_cli, tmp_path):
    """At contact k = 1e12 N/m RK4 at 0.25 us returned ee_vz = -3.0e-3 m/s, silently, where
    the kernel, ode23t, ode15s and ode23s agree on 7.9e-4. Such a law is 3e4 times the
    trace's own forces, which the command line now refuses (berthcli/io/physics.py): the
    solvers are run on it below the command line, as a what-if."""
    import re

    from berthcli.errors import ComputationError
    from berthcli.io.inputs import scenario_and_params
    from berthcli.simulation import simulate

    text = (ROOT / "configs/calibrated_1mms.toml").read_text()
    params = tmp_path / "hard.toml"
    params.write_text(re.sub(r"^(k_sx|k_dx) = .*$", r"\1 = 1e12", text, flags=re.M))
    assert params.read_text().count("= 1e12") == 2
    r = run_cli("simulate", "--trace", MB, "--params", params, "--out", tmp_path / "cli.csv")
    assert_user_error(r, "fn_sx is 1/2.969e+04 of k_sx·pen_sx + c_sx·pen_rate_sx")
    sc, _ = scenario_and_params(ROOT / "configs/paper_1mms.toml", params)
    trace = read_trace(MB)
    ref = None
    for solver in ("kernel", "ode23t", "ode15s"):
        vz = simulate(sc, trace, solver=solver, model="paper")[0].velocities()[-1, 8]
        ref = vz if ref is None else ref
        assert vz == pytest.approx(ref, rel=1e-4)
    with pytest.raises(ComputationError, match="no accuracy reference here") as caught:
        simulate(sc, trace, solver="rk4", model="paper")
    assert "rk4" in str(caught.value)


def test_a_diverged_run_is_a_failed_computation_naming_the_solver():
    """A diverged run once exited 2 blaming "trace: row 2 ... nan is not finite"."""
    from berthcli.errors import ComputationError
    from berthcli.integrate.solvers import Problem, solve
    from berthcli.models.contact import hold_penetration
    from berthcli.models.params import LPMParams

    p = LPMParams.of(1500.0, 500.0, 14.0, (1e5,) * 3, (-1e6,) * 3, 3e7, 2.0, 3e7, 2.0)  # c < 0
    y0 = np.zeros(18)
    y0[15:] = 1e-3
    t = np.linspace(0.0, 0.025, 26)
    with pytest.raises(ComputationError, match=r"^rk4: the solution diverged: not finite from"):
        solve(Problem(p.as_array(), y0, t, *hold_penetration(0.0, 0.025, (5e-6, 5e-6))), "rk4")
