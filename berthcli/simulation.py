"""From scenario and trace to an LPM run and back to a canonical trace (``berth simulate``).

The numerical core sees displacements from t0 (DESIGN §2); this module adds the trace's (or the
scenario's) absolute positions at t0 back, evaluates the model's normal forces, and copies the
penetrations of the source, so a simulation is a canonical trace like any reference.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from berthcli.config import Scenario, display_path
from berthcli.core.params import ExtendedArm, LPMParams, extended_vector
from berthcli.errors import BerthError
from berthcli.solvers import Problem, Result, solve
from berthcli.traces import (
    COLUMNS,
    PEN_COLUMNS,
    PEN_RATE_COLUMNS,
    POSITION_COLUMNS,
    VELOCITY_COLUMNS,
    Trace,
    sha256_file,
)

MAX_OUTPUT_SAMPLES = 1_000_000  # rows of a run without a trace (~550 MB of CSV, 200 MB held)


@dataclass(frozen=True)
class Setup:
    """A run ready for a solver, with what is needed to turn its result into a trace."""

    problem: Problem
    params: LPMParams
    origin: np.ndarray  # absolute positions at t0, (9,)
    penetration: str  # "trace" | "hold"
    source: Path | None  # the trace the run follows, if any


def setup(
    scenario: Scenario,
    trace: Trace | None = None,
    params: LPMParams | None = None,
    t_end: float | None = None,
    output_dt: float = 1e-4,
    model: str | None = None,
    extended_arm: ExtendedArm | None = None,
) -> Setup:
    """Initial state, output grid and penetration table of a run (DESIGN §4, §13).

    With a trace: its first sample is t0, its velocities there are the initial velocities, the
    output grid is its own time grid, and the penetration follows the scenario's
    ``contact.penetration`` ("trace": interpolated; "hold": held at its t0 value). Without a
    trace: the scenario's window, initial velocities and hold penetrations, on a uniform grid of
    ``output_dt``.

    ``model``: "paper" (eq. 7) or "extended" (DESIGN §14; default: the scenario's); the extended
    model starts with no rotation and uses the scenario's geometry and ``extended_arm`` (default:
    the scenario's [extended] arm).
    """
    params = params or scenario.lpm_params()
    model = model or scenario.model
    if t_end is not None and not math.isfinite(t_end):
        raise BerthError(f"--t-end: must be a finite time in s, got {t_end}")
    if trace is not None:
        if t_end is not None:
            t0 = float(trace.t[0])
            if not t_end > t0:
                raise BerthError(f"--t-end: {t_end:g} s is not after the trace's start {t0:g} s")
            if t_end > trace.t[-1] + 1e-12:
                raise BerthError(
                    f"--t-end: {t_end:g} s is after the trace's end {trace.t[-1]:g} s"
                )
            trace = trace.window(t0, t_end, where="--t-end")
        t = trace.t.copy()
        y0 = np.concatenate([np.zeros(9), trace.velocities()[0]])
        origin = trace.positions()[0]
        source = trace.path
        mode = scenario.contact.penetration
        pen_d, pen_r = trace.penetrations(), trace.penetration_rates()
        if mode == "hold":
            pen_t = t[[0, -1]]
            pen_d = np.repeat(pen_d[:1], 2, axis=0)
            pen_r = np.zeros_like(pen_d)
        else:
            pen_t = t
    else:
        t1 = scenario.t1 if t_end is None else t_end
        where = "--t-end" if t_end is not None else f"{scenario.path}: [window] t1"
        if not t1 > scenario.t0:
            raise BerthError(f"{where}: {t1:g} s is not after the scenario's t0 {scenario.t0:g} s")
        n = max(2, int(round((t1 - scenario.t0) / output_dt)) + 1)
        if n > MAX_OUTPUT_SAMPLES:
            raise BerthError(
                f"{where}: {t1:g} s is {t1 - scenario.t0:g} s after t0, {n:.3g} output samples of "
                f"{output_dt:g} s; at most {MAX_OUTPUT_SAMPLES:,} are written "
                f"({(MAX_OUTPUT_SAMPLES - 1) * output_dt:g} s)"
            )
        t = np.linspace(scenario.t0, t1, n)
        y0 = np.concatenate([np.zeros(9), np.ravel(scenario.velocities)])
        origin = np.ravel(scenario.positions).astype(np.float64)
        mode, source = "hold", None
        hold = (scenario.contact.hold_sx, scenario.contact.hold_dx)
        pen_t = t[[0, -1]]
        pen_d = np.array([hold, hold], dtype=np.float64)
        pen_r = np.zeros_like(pen_d)
    if model == "extended":
        if scenario.geometry is None or scenario.extended is None:
            raise BerthError(f"{scenario.path}: the extended model needs [geometry] and [extended]")
        p = extended_vector(params, scenario.geometry, extended_arm or scenario.extended.arm,
                            scenario.extended.net_normal)
        y0 = np.concatenate([np.zeros(18), y0[9:], np.zeros(9)])
        problem = Problem(p, y0, t, pen_t, pen_d, pen_r, model="extended")
    else:
        problem = Problem(params.as_array(), y0, t, pen_t, pen_d, pen_r)
    return Setup(problem, params, origin, mode, source)


def trace_states(problem: Problem, y: np.ndarray) -> np.ndarray:
    """The 18 trace channels (displacements, velocities of chaser, target, ee) of a run."""
    if problem.model == "extended":
        from berthcli.core.extended import CHANNELS

        return y[..., CHANNELS]
    return y


def to_trace(run: Setup, y: np.ndarray, meta: dict) -> Trace:
    """The canonical trace of a run: absolute positions, model normal forces, penetrations."""
    from berthcli.core.lpm import clamp_forces_at

    prob = run.problem
    t = prob.t
    y = trace_states(prob, y)
    data = {"t": t}
    positions = run.origin[None, :] + y[:, :9]
    for i, c in enumerate(POSITION_COLUMNS):
        data[c] = positions[:, i]
    for i, c in enumerate(VELOCITY_COLUMNS):
        data[c] = y[:, 9 + i]
    pen = np.column_stack([np.interp(t, prob.pen_t, prob.pen_d[:, j]) for j in range(2)])
    rate = np.column_stack([np.interp(t, prob.pen_t, prob.pen_r[:, j]) for j in range(2)])
    lp = run.params
    force = clamp_forces_at(t, (lp.k_sx, lp.k_dx), (lp.c_sx, lp.c_dx), prob.pen_t, prob.pen_d,
                            prob.pen_r)
    for j, c in enumerate(("fn_sx", "fn_dx")):
        data[c] = force[:, j]
    for j in range(2):
        data[PEN_COLUMNS[j]] = pen[:, j]
        data[PEN_RATE_COLUMNS[j]] = rate[:, j]
    assert set(data) == set(COLUMNS)
    return Trace(data, meta)


def simulate(
    scenario: Scenario,
    trace: Trace | None = None,
    params: LPMParams | None = None,
    solver: str | None = None,
    t_end: float | None = None,
) -> tuple[Trace, Result]:
    """Run the LPM with ``solver`` (default: the scenario's) and return the trace and result."""
    from berthcli import __version__

    run = setup(scenario, trace, params, t_end)
    settings = scenario.solver
    name = solver or settings.name
    result = solve(run.problem, name, settings.rtol, settings.atol, settings.max_step)
    meta = {
        "generator": f"berth simulate {__version__}",
        "model": run.problem.model,
        "solver": name,
        "tolerances": {"rtol": settings.rtol, "atol": settings.atol, "max_step": settings.max_step},
        "scenario": display_path(scenario.path),
        "penetration": run.penetration,
        "params": params_dict(run.params),
        "stats": result.stats,
    }
    if run.source is not None:
        meta["source"] = {"path": display_path(run.source), "sha256": sha256_file(run.source)}
    return to_trace(run, result.y, meta), result


def params_dict(p: LPMParams) -> dict:
    """LPM parameters as plain JSON/TOML values."""
    return {
        "masses": [p.m_chaser, p.m_target, p.m_ee],
        "arm": {"k": list(p.k_arm), "c": list(p.c_arm)},
        "contact": {"k_sx": p.k_sx, "c_sx": p.c_sx, "k_dx": p.k_dx, "c_dx": p.c_dx},
        "friction": {"mu_s": p.mu_s, "mu_d": p.mu_d, "eps_v": p.eps_v, "slip_axes": p.slip_axes},
    }
