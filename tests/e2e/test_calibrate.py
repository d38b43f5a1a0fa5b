"""berth calibrate: parameter recovery, reproducibility, the pyswarms traps, outputs and errors."""

from __future__ import annotations

import json
import logging
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
from conftest import assert_user_error

from berthcli.fit.calibrate import calibrate, fit_quality, with_contact
from berthcli.fit.pso import run_pso
from berthcli.fit.space import paper_space
from berthcli.integrate.solvers import solve
from berthcli.io.config import load_scenario
from berthcli.io.param_files import load_params
from berthcli.io.traces import read_trace
from berthcli.simulation import setup, to_trace, trace_states

ROOT = Path(__file__).resolve().parents[2]
SCENARIO = load_scenario(ROOT / "configs/paper_1mms.toml")
MB = read_trace(ROOT / "reference_data/mb_1mms.csv")
TRUE_K = (1.5e5, 5.0e4, 9.0e4)  # N/m, inside the bounds [0, 2e5]
TRUE_C = (6.0e3, 2.5e4, 4.0e3)  # N s/m


@pytest.fixture(scope="module")
def lpm_trace(tmp_path_factory):
    """An LPM trace with known arm parameters: fixed-step RK4 (0.25 us) on the 1 mm/s case,
    following the penetrations of the bundled MuJoCo trace."""
    params = SCENARIO.lpm_params().with_arm(TRUE_K, TRUE_C)
    run = setup(SCENARIO, MB, params)
    y = solve(run.problem, "rk4").y
    path = tmp_path_factory.mktemp("lpm") / "known.csv"
    to_trace(run, y, {"generator": "tests: rk4 with known parameters"}).write(path)
    return read_trace(path)


def test_calibration_recovers_known_arm_parameters(lpm_trace):
    cal = calibrate(SCENARIO, [lpm_trace])
    np.testing.assert_allclose(cal.arm.c, TRUE_C, rtol=0.02)
    np.testing.assert_allclose(cal.arm.k, TRUE_K, rtol=0.10)
    r2 = fit_quality(SCENARIO, lpm_trace, cal)
    assert np.nanmean(r2[:9]) >= 0.999
    assert cal.at_bounds == []


def test_same_seed_gives_identical_results_and_the_callers_rng_is_restored(lpm_trace):
    np.random.seed(123)  # noqa: NPY002 (the legacy global RNG is what pyswarms uses)
    before = np.random.get_state()[1].copy()  # noqa: NPY002
    a = calibrate(SCENARIO, [lpm_trace], iterations=40, polish=False)
    after = np.random.get_state()[1]  # noqa: NPY002
    np.testing.assert_array_equal(before, after)
    b = calibrate(SCENARIO, [lpm_trace], iterations=40, polish=False)
    np.testing.assert_array_equal(a.x, b.x)
    np.testing.assert_array_equal(a.history, b.history)
    c = calibrate(SCENARIO, [lpm_trace], iterations=40, polish=False, seed=7)
    assert not np.array_equal(a.history, c.history)


def _plateau_objective(x: np.ndarray) -> np.ndarray:
    """Improves only in big steps, then is flat: a best cost that stalls for stretches."""
    return np.floor(10.0 * ((x - 0.7) ** 2).sum(axis=1)) / 10.0


def test_the_stall_window_is_honoured():
    """pyswarms' default ftol_iter=1 would stop at the first iteration without improvement;
    the run must go on until the best cost has not changed for ``stall`` iterations."""
    settings = SCENARIO.calibration
    run = run_pso(_plateau_objective, settings, paper_space(settings), seed=3, particles=10,
                  iterations=500, stall=20)
    history = run["history"]
    assert run["stopped_by"] == "stall"
    assert len(history) == run["iterations"]
    last_change = np.flatnonzero(np.diff(history) != 0)
    stalled_for = len(history) - 1 - (last_change[-1] + 1 if last_change.size else 0)
    assert stalled_for == 20
    # and it did not stop at an earlier flat stretch shorter than the window
    flat_runs = np.diff(np.flatnonzero(np.r_[True, np.diff(history) != 0, True]))
    assert (flat_runs[:-1] < 20).all() and flat_runs.size > 2


def test_an_optimum_on_a_bound_is_reached_exactly_and_flagged(lpm_trace):
    """Table 4's optimum sits on bounds; the 'nearest' boundary handling lands particles on
    the bound instead of wrapping them to the other side (pyswarms' default 'periodic')."""
    params = SCENARIO.lpm_params().with_arm((1.5e5, 5e4, 9e4), (6e3, 0.0, 4e3))
    run = setup(SCENARIO, MB, params)
    ref = to_trace(run, solve(run.problem, "rk4").y, {})
    pso = calibrate(SCENARIO, [ref], polish=False)
    assert pso.arm.c[1] == 0.0
    assert "c_RY" in pso.at_bounds
    polished = calibrate(SCENARIO, [ref])  # least squares stays strictly inside the bounds
    assert "c_RY" in polished.at_bounds


def test_calibration_leaves_logging_and_the_working_folder_alone(lpm_trace, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    root = logging.getLogger()
    handlers = list(root.handlers)
    calibrate(SCENARIO, [lpm_trace], iterations=5, polish=False)
    assert root.handlers == handlers
    assert not (tmp_path / "report.log").exists()


def test_restarts_report_the_spread_and_polish_never_raises_the_cost(lpm_trace):
    cal = calibrate(SCENARIO, [lpm_trace], iterations=30, restarts=3)
    assert [r["seed"] for r in cal.restarts] == [2025, 2026, 2027]
    assert cal.polish["cost_after"] <= cal.polish["cost_before"]
    # the cost the batch reported is the variance-normalised MSE (the mean of 1 - R² over the 18
    # channels) of one plain run at the calibrated arm, recomputed here
    assert (cal.normalise, cal.channels) == ("variance", "all")
    run = setup(SCENARIO, lpm_trace, SCENARIO.lpm_params(arm=cal.arm), model="paper")
    model = trace_states(run.problem, solve(run.problem, "kernel", SCENARIO.solver.rtol,
                                            SCENARIO.solver.atol, SCENARIO.solver.max_step).y)
    reference = lpm_trace.state_matrix()
    assert np.var(reference, axis=0).min() > 0
    one_minus_r2 = ((model - reference) ** 2).mean(axis=0) / np.var(reference, axis=0)
    assert cal.cost == pytest.approx(one_minus_r2.mean(), rel=1e-9)


def test_contact_comes_from_params_or_is_fitted():
    pf = load_params(ROOT / "configs/lpm_recovery_params.toml")
    sc, source = with_contact(SCENARIO, [MB], pf.contact)
    assert source == "params" and sc.contact.k_sx == pf.contact.k_sx
    sc, source = with_contact(replace(SCENARIO), [MB], None)
    assert source == "fitted"
    assert sc.contact.k_sx == pytest.approx(3.3682e7, rel=0.01)  # Table 5, set in MuJoCo


def test_cli_writes_parameters_history_and_json(run_cli, tmp_path, lpm_trace):
    out = tmp_path / "cal.toml"
    r = run_cli("calibrate", lpm_trace.path, "--out", out, "--json", "--iterations", "60",
                "--seed", "5")
    assert r.code == 0, r.err
    report = json.loads(r.out)
    for key in ("arm", "contact", "cost", "iterations", "evaluations", "wall_s", "stopped_by",
                "at_bounds", "r2"):
        assert key in report
    assert set(report["r2"]) == {"chaser", "target", "ee"}
    assert "fitted to the trace" in r.err  # no --params: contact fitted first, and said so
    pf = load_params(out)
    assert pf.arm.k == tuple(report["arm"]["k"])
    assert pf.other["calibration"]["seed"] == 5
    # the fit report (issue 29): lmfit's numbers, in --json and in the file's record alike
    stats = report["statistics"]
    assert stats["nfree"] == pytest.approx(stats["n_eff"] - 6)
    assert stats["aic"] == pytest.approx(stats["n_eff"] * np.log(stats["chi2"] / stats["n_eff"])
                                         + 12)
    assert list(stats["parameters"]) == ["k_RX", "c_RX", "k_RY", "c_RY", "k_RZ", "c_RZ"]
    assert all(p["stderr"] > 0 for p in stats["parameters"].values())
    assert pf.other["calibration"]["statistics"]["bic"] == stats["bic"]
    history = (tmp_path / "cal.history.csv").read_text().splitlines()
    assert history[0] == "iteration,best_cost,mean_pbest_cost"
    assert len(history) == report["iterations"] + 1
    assert (tmp_path / "cal.convergence.png").stat().st_size > 1000


@pytest.mark.parametrize(
    ("args", "fragments"),
    [
        (["--normalise", "median"], ["--normalise", "median"]),
        (["--channels", "forces"], ["--channels"]),
        (["missing.csv"], ["missing.csv", "file not found"]),
        (["--window", "1:2"], ["--window", "outside the data"]),
        (["--stages", "0.5,0.025"], ["--stages", "0 < SWARM_S <= POLISH_S"]),
        (["--stages", "0.025"], ["--stages", "SWARM_S,POLISH_S"]),
        (["--stages", "0.025,0.5", "--window", "6.975:7.0"], ["--stages", "drop --window"]),
        (["--stages", "0.025,0.5", "--no-polish"], ["--stages", "drop --no-polish"]),
        (["--stages", "0.01,0.5", str(ROOT / "reference_data/mb_1mms.csv")],
         ["mb_1mms.csv", "--stages", "outside the data"]),
        (["--fix", "K_t,x"], ["--fix: 'K_t,x' is not a parameter of the paper model's search",
                              "k_RX, c_RX, k_RY, c_RY, k_RZ, c_RZ"]),
        (["--fix", "k_RX=-1"], ["--fix k_RX: must be a finite value >= 0 (N/m), got -1"]),
        (["--fix", "k_RX=nan"], ["--fix k_RX: VALUE must be a finite number"]),
        (["--fix", "k_RX", "--fix", "k_RX=2"], ["--fix k_RX: given twice"]),
        (["--bounds", "k_RX=5:1"], ["--bounds k_RX: must be LO:HI with 0 <= LO < HI"]),
        (["--bounds", "k_RX"], ["--bounds: expected NAME=LO:HI"]),
        (["--fix", "k_RX", "--bounds", "k_RX=1:2"], ["--bounds k_RX: the parameter is fixed"]),
        ([a for n in ("k_RX", "c_RX", "k_RY", "c_RY", "k_RZ", "c_RZ") for a in ("--fix", n)],
         ["--fix: every parameter of the search is fixed"]),
        (["--scenario", str(ROOT / "configs/free_running.toml"), "--bounds", "K_g,x=0:1"],
         ["--bounds K_g,x: the search is logarithmic ([extended] log_search), so LO must be > 0"]),
    ],
)
def test_cli_bad_input(run_cli, tmp_path, args, fragments):
    out = tmp_path / "cal.toml"
    r = run_cli("calibrate", *args, "--out", out)
    assert_user_error(r, *fragments)
    assert not out.exists()


def test_a_clipped_component_loses_its_outward_velocity_as_in_matlab():
    """pyswarms kept the outward velocity of a particle clipped at a bound (MATLAB zeroes it)."""
    from pyswarms.backend.generators import create_swarm
    from pyswarms.backend.handlers import BoundaryHandler

    from berthcli.fit.pso import _matlab_bounds

    lower, upper = np.zeros(3), np.ones(3)
    swarm = create_swarm(n_particles=2, dimensions=3, bounds=(lower, upper))
    swarm.position = np.array([[0.9, 0.5, 0.1], [0.5, 0.5, 0.5]])
    swarm.velocity = np.array([[0.3, 0.2, -0.3], [0.1, -0.2, 0.3]])
    position = _matlab_bounds().compute_position(swarm, (lower, upper),
                                                 BoundaryHandler(strategy="nearest"))
    np.testing.assert_allclose(position, [[1.0, 0.7, 0.0], [0.6, 0.3, 0.8]])
    # components 0 and 2 of particle 0 were clipped with outward velocity: zeroed; the rest kept
    np.testing.assert_array_equal(swarm.velocity, [[0.0, 0.2, 0.0], [0.1, -0.2, 0.3]])


def test_polish_is_counted_and_a_failed_polish_keeps_the_swarm(lpm_trace, monkeypatch):
    """The reported evaluations and wall time once left out the polish (cost 0.665 -> 0.384),
    and a failure inside it threw away a finished PSO."""
    from berthcli.fit import calibrate as cal_mod

    plain = calibrate(SCENARIO, [lpm_trace], iterations=30, polish=False)
    assert plain.evaluations == 30 * 60 and plain.polish is None
    polished = calibrate(SCENARIO, [lpm_trace], iterations=30)
    assert polished.evaluations == 30 * 60 + polished.polish["nfev"] > 30 * 60
    assert polished.cost <= plain.cost
    real = cal_mod.case_states
    calls = []

    def failing(case, params, space, tol):
        calls.append(1)
        states, status = real(case, params, space, tol)
        return states, np.ones_like(status) if params.shape[0] == 1 else status

    monkeypatch.setattr(cal_mod, "case_states", failing)
    kept = calibrate(SCENARIO, [lpm_trace], iterations=30)
    assert "abandoned" in kept.polish["failed"]
    np.testing.assert_array_equal(kept.x, plain.x)
    assert kept.evaluations == plain.evaluations and kept.cost == plain.cost


def remake_commands() -> dict[str, list[str]]:
    """{shipped file: its berth calibrate arguments}, from the bash block of configs/README.md
    (the commands the repository documents are the ones tested)."""
    text = (ROOT / "configs/README.md").read_text()
    block = text.split("```bash\n")[1].split("```")[0].replace("\\\n", " ")
    out = {}
    for line in block.splitlines():
        args = line.split()
        assert args[:2] == ["berth", "calibrate"], line
        at = args.index("--out")
        out[Path(args[at + 1]).name] = args[2:at] + args[at + 2:]
    return out


# Across library versions a PSO's path moves with the floating point (numpy, scipy, numba):
# then the remade file must agree, not match. Stated tolerances (docs/validation.md):
COST_RTOL = 1e-3  # the final cost (the polish's, or the swarm's), relative
R2_ATOL = 1e-3  # the mean R² of the displacements on each calibration trace
PARAM_RTOL = 1e-4  # each arm parameter of the paper model (relative to max(|p|, 1e-6 range))


def mean_r2(file: Path, record: dict) -> list[float]:
    from berthcli import api
    from berthcli.fit.scores import score

    out = []
    for trace in record["traces"]:
        run = api.simulate(trace=trace, scenario=record["scenario"], params=file)
        out.append(score(read_trace(trace), run.trace).mean_displacement)
    return out


def remakes() -> list:
    """The commands of configs/README.md, those with --stages (a long-window free-running
    calibration: 1-2.5 min each) marked ``remake``, run by .ci/run and by ``-m remake``."""
    return [pytest.param(name, args, marks=[pytest.mark.remake] if "--stages" in args else [],
                         id=name)
            for name, args in sorted(remake_commands().items())]


@pytest.mark.parametrize(("name", "args"), remakes())
def test_the_shipped_calibrations_are_remade_by_their_commands(run_cli, tmp_path, monkeypatch,
                                                              name, args):
    """Each command of configs/README.md remakes its shipped file: byte for byte with the
    library versions the file records, within the stated tolerances with others (a fresh
    install with newer numpy/scipy/numba once failed here on the 8th digit of k_RX)."""
    from berthcli.versions import versions

    monkeypatch.chdir(ROOT)  # the files record paths relative to the repository root
    out = tmp_path / name
    r = run_cli("calibrate", *args, "--out", out)
    assert r.code == 0, r.err
    shipped_path = ROOT / "configs" / name
    shipped, made = load_params(shipped_path), load_params(out)
    record = shipped.other["calibration"]
    assert made.other["calibration"]["versions"] == versions()
    if record.get("versions") == versions():
        assert out.read_text() == shipped_path.read_text()
        history = record["history"]
        assert (tmp_path / history).read_bytes() == (ROOT / "configs" / history).read_bytes()
        return
    new = made.other["calibration"]
    key = "polish_cost_after" if "polish_cost_after" in record else "cost"
    assert new[key] == pytest.approx(record[key], rel=COST_RTOL)
    np.testing.assert_allclose(mean_r2(out, new), mean_r2(shipped_path, record), atol=R2_ATOL)
    if shipped.arm is not None:  # the paper model's optimum is one point; the extended
        # models' unidentified directions (docs/validation.md) move with the floating point
        scale = 1e-6 * 2e5
        for a, b in ((made.arm.k, shipped.arm.k), (made.arm.c, shipped.arm.c)):
            np.testing.assert_allclose(a, b, rtol=PARAM_RTOL, atol=scale)


def test_the_swarm_stops_as_matlab_does():
    """MATLAB's particleswarm stops when the best cost changed by at most FunctionTolerance
    (default 1e-6) relative to max(1, |cost|) over the last MaxStallIterations iterations; the
    default was 1e-20, said to be MATLAB's, and a 0.5 s calibration ran 1115 iterations."""
    from berthcli.fit.pso import stalled

    assert SCENARIO.calibration.ftol == 1e-6
    flat = [1.0, 0.8] + [0.8 - 4e-8 * i for i in range(1, 21)]  # 8e-7 over the last 20
    assert stalled(flat, 20, 1e-6) and not stalled(flat[:-1], 20, 1e-6)
    assert not stalled(flat, 20, 5e-7)
    # below 1 the change counts as absolute: 2e-8 on a cost of 2e-3 stalls, 2e-6 does not
    assert stalled([3e-3] + [2e-3 - 1e-9 * i for i in range(21)], 20, 1e-6)
    assert not stalled([3e-3] + [2e-3 - 1e-7 * i for i in range(21)], 20, 1e-6)


def test_a_long_trace_is_calibrated_in_two_stages_unless_told(run_cli, tmp_path, monkeypatch):
    """A 0.5 s trace without --stages once ran the swarm over the whole 0.5 s (638 s for the
    extended model): the swarm now runs over 25 ms and the polish over 0.5 s, as said."""
    monkeypatch.chdir(ROOT)
    long = ROOT / "reference_data/mb_1mms_long.csv"
    out = tmp_path / "p.toml"
    r = run_cli("calibrate", long, "--iterations", "25", "--out", out)
    assert r.code == 0, r.err
    assert ("berth: the traces are 0.5 s long: the swarm runs over their first 25 ms, the "
            "polish over all 0.5 s (as --stages 0.025,0.5; give --stages 0.5,0.5 for the swarm "
            "over the whole traces)") in r.err
    assert load_params(out).other["calibration"]["stages"] == [0.025, 0.5]
    r = run_cli("calibrate", long, "--iterations", "2", "--no-polish", "--out", out)
    assert r.code == 0, r.err
    assert ("berth: warning: the traces are 0.5 s long: the swarm runs over all of them, which "
            "is slow; --stages 0.025,0.5 runs it over 25 ms") in r.err


def test_fixed_parameters_keep_their_values_and_bounds_hold(run_cli, tmp_path):
    # --fix takes a parameter out of the search at the value given (or the scenario's), --bounds
    # replaces the settings' range of another; the parameter file says both
    out = tmp_path / "cal.toml"
    r = run_cli("calibrate", ROOT / "reference_data/mb_1mms.csv", "--particles", "6",
                "--iterations", "3", "--fix", "k_RX=123456", "--fix", "c_RY",
                "--bounds", "k_RZ=1e4:2e5", "--out", out)
    assert r.code == 0, r.err
    pf = load_params(out)
    assert pf.arm.k[0] == 123456.0 and pf.arm.c[1] == SCENARIO.arm.c[1]
    assert 1e4 <= pf.arm.k[2] <= 2e5
    record = pf.other["calibration"]
    assert record["fixed"] == {"k_RX": 123456.0, "c_RY": SCENARIO.arm.c[1]}
    assert record["bounds"] == {"k_RZ": [1e4, 2e5]}
    assert "| k_RX | 1.2346e+05 | — | — | N/m | — | fixed (--fix) |" in r.out
    assert "; contact law fitted to the traces; mean R² of positions 0." in r.out
    # and says what it wrote, as import, simulate and fit-contact do
    line = next(x for x in r.err.splitlines() if x.startswith("wrote "))
    assert line.startswith(f"wrote {out} (cal.history.csv, cal.convergence.png beside it): "
                           f"paper model, cost {record['cost']:.6g}, mean R² of positions 0.")

