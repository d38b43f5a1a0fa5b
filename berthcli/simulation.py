"""From scenario and trace to an LPM run and back to a canonical trace (``berth simulate``).

The numerical core sees displacements from t0 (docs/models.md); this module adds the trace's (or the
scenario's) absolute positions at t0 back, evaluates the model's normal forces, and copies the
penetrations of the source, so a simulation is a canonical trace like any reference.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

from berthcli.errors import BerthError
from berthcli.integrate.solvers import Problem, Result, solve
from berthcli.io.columns import (
    COLUMNS,
    PEN_COLUMNS,
    PEN_RATE_COLUMNS,
    POSITION_COLUMNS,
    VELOCITY_COLUMNS,
)
from berthcli.io.config import PENETRATIONS, Scenario, display_path
from berthcli.io.traces import Trace, sha256_file
from berthcli.models import compiled
from berthcli.models import extended as ext
from berthcli.models.extended import extended_vector
from berthcli.models.params import ExtendedArm, LPMParams

MAX_OUTPUT_SAMPLES = 1_000_000  # rows of a run without a trace (~550 MB of CSV, 200 MB held)


@dataclass(frozen=True)
class Setup:
    """A run ready for a solver, with what is needed to turn its result into a trace."""

    problem: Problem
    params: LPMParams
    origin: np.ndarray  # absolute positions at t0, (9,)
    penetration: str  # "trace" | "hold" | "model" (the free-running clamps)
    source: Path | None  # the trace the run follows, if any
    model: str = "paper"  # the LPM: "paper" | "extended" (problem.model is "jaws" free-running)
    pads_at_t0: str = ""  # free-running: where the pads' normal rates at t0 come from
    warnings: tuple[str, ...] = ()  # what the model says of this run (rigid pads: doubtful)


def setup(
    scenario: Scenario,
    trace: Trace | None = None,
    params: LPMParams | None = None,
    t_end: float | None = None,
    output_dt: float = 1e-4,
    model: str | None = None,
    extended_arm: ExtendedArm | None = None,
    penetration: str | None = None,
) -> Setup:
    """Initial state, output grid and penetration table of a run (docs/models.md; docs/cli.md).

    With a trace: its first sample is t0, its velocities there are the initial velocities, the
    output grid is its own time grid, and the penetration follows the scenario's
    ``contact.penetration`` ("trace": interpolated; "hold": held at its t0 value). Without a
    trace: the scenario's window, initial velocities and hold penetrations, on a uniform grid of
    ``output_dt``.

    ``model``: "paper" (eq. 7) or "extended" (docs/models.md; default: the scenario's); the extended
    model starts with no rotation and uses the scenario's geometry and ``extended_arm`` (default:
    the scenario's [extended] arm).

    ``penetration`` (default: the scenario's ``contact.penetration``; without a trace "hold"
    unless "model"): "model" runs the free-running clamps (:mod:`berthcli.models.jaws`), for
    either LPM: nothing but the trace's first sample is read (its velocities, and its normal
    forces: their mean is the jaws' common preload, and each jaw starts displaced so that its pad
    has the trace's force).
    """
    params = params or scenario.lpm_params()
    model = model or scenario.model
    penetration = penetration or scenario.contact.penetration
    if penetration not in PENETRATIONS:
        raise BerthError(f"--penetration: must be one of {', '.join(PENETRATIONS)}; got "
                         f"{penetration!r}")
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
        spin0 = trace.angular_velocities()[0]
        origin = trace.positions()[0]
        source = trace.path
        mode = penetration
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
        spin0 = np.zeros(9)
        origin = np.ravel(scenario.positions).astype(np.float64)
        mode, source = ("model" if penetration == "model" else "hold"), None
        hold = (scenario.contact.hold_sx, scenario.contact.hold_dx)
        pen_t = t[[0, -1]]
        pen_d = np.array([hold, hold], dtype=np.float64)
        pen_r = np.zeros_like(pen_d)
    pads_at_t0 = ""
    if mode == "model":
        start_forces = (tuple(float(f) for f in trace.normal_forces()[0]) if trace is not None
                        else (params.k_sx * hold[0], params.k_dx * hold[1]))
        start_rates = (tuple(float(r) for r in trace.penetration_rates()[0])
                       if trace is not None else None)
        problem = free_running(scenario, params, model, extended_arm, y0, t, start_forces,
                               start_rates=start_rates, spin=spin0)
        pads_at_t0 = (PADS_FROM_TRACE if start_rates is not None else PADS_AT_REST)
    elif model == "extended":
        if scenario.geometry is None or scenario.extended is None:
            raise BerthError(f"{scenario.path}: the extended model needs [geometry] and [extended]")
        p = extended_vector(params, scenario.geometry, extended_arm or scenario.extended.arm,
                            scenario.extended.net_normal)
        y0 = np.concatenate([np.zeros(18), y0[9:], spin0])
        y0[24:27] -= np.cross(spin0[6:], p[ext.EE_POINT : ext.EE_POINT + 3]) * p[ext.EE_RIGID]
        problem = Problem(p, y0, t, pen_t, pen_d, pen_r, model="extended")
    else:
        problem = Problem(params.as_array(), y0, t, pen_t, pen_d, pen_r)
    return Setup(problem, params, origin, mode, source, model, pads_at_t0, _doubts(problem))


def _doubts(problem: Problem) -> tuple[str, ...]:
    """What the model says of a run's own validity: with rigid pads, a grasp as fast as the
    pads (:func:`berthcli.models.rigid_pads.doubtful`)."""
    if problem.model != "rigid_pads":
        return ()
    from berthcli.models.rigid_pads import doubtful

    said = doubtful(problem.p)
    return (said,) if said else ()


PADS_FROM_TRACE = "the trace's first-sample pen_rate_sx, pen_rate_dx"
PADS_AT_REST = "at rest relative to the bar (no trace)"


def free_running(scenario: Scenario, params: LPMParams, model: str,
                 extended_arm: ExtendedArm | None, y0: np.ndarray, t: np.ndarray,
                 start_forces: tuple[float, float], locked: bool = False,
                 start_rates: tuple[float, float] | None = None,
                 spin: np.ndarray | None = None) -> Problem:
    """The free-running problem (:mod:`berthcli.models.jaws`; with the geometry's links,
    :mod:`berthcli.models.links`) of either LPM from the bodies' initial velocities
    ``y0[9:18]`` (the end-effector's: of the point the trace records, ``[geometry] ee_point``,
    by default its whole centre of mass).

    The paper model runs as the extended one with zero offsets, its arm as K_t, C_t, and point
    jaws (no rotation: no spin coupling, no friction moments). ``start_forces``: the two pads'
    normal forces at t0; the jaws' actuators are alike (as in the MJCF) and hold their mean, each
    jaw starts displaced from that equilibrium so that its pad has its own force.
    ``start_rates``: the pads' normal rates relative to the bar at t0 (a trace's first-sample
    ``pen_rate_*``; the jaws' rates relative to the gripper follow); None: at rest. ``spin``:
    the bodies' angular velocities at t0 (9; the extended model's, zero by default).
    """
    from berthcli.models import jaws as jm
    from berthcli.models.jaws import jaws_vector
    from berthcli.models.params import Geometry

    geometry = scenario.geometry
    if geometry is None or geometry.jaws is None:
        raise BerthError(f"{scenario.path}: penetration = \"model\" (free-running clamps) needs "
                         "[geometry] with the jaws (an MJCF with jaw bodies, or explicit values)")
    jaws = geometry.jaws
    if model == "extended":
        if scenario.extended is None:
            raise BerthError(f"{scenario.path}: the extended model needs [extended]")
        arm = extended_arm or scenario.extended.arm
    else:
        arm = ExtendedArm.of(K_t=params.k_arm, C_t=params.c_arm, K_r=(0.0,) * 3, C_r=(0.0,) * 3)
        geometry = replace(Geometry.zero(geometry.masses), ee_point=geometry.ee_point)
    preload = (0.5 * (start_forces[0] + start_forces[1]),) * 2  # alike actuators
    p = jaws_vector(extended_vector(params, geometry, arm, net_normal=True), jaws, preload,
                    locked, point=model != "extended", torsion=scenario.friction.torsion,
                    cone=scenario.friction.grasp_limit == "cone",
                    turn=scenario.friction.levers == "turned")
    offsets = np.array([(start_forces[jj] - preload[jj]) / k
                        for jj, k in enumerate((params.k_sx, params.k_dx))])
    module = jm
    rigid = scenario.contact.pads == "rigid" and not locked
    if geometry.links and not locked:  # the arm's links as bodies of their own
        if rigid:
            raise BerthError(f"{scenario.path}: [contact] pads = \"rigid\" runs without the "
                             "arm's links: set [geometry] links = false, or pads = \"compliant\"")
        from berthcli.models import links as module

        p = module.links_vector(p, geometry.hinges, geometry.links)
    elif rigid:  # the pads' rigid limit, without their stiff mode
        from berthcli.models import rigid_pads as module

        if scenario.friction.levers == "turned":
            raise BerthError(f"{scenario.path}: [contact] pads = \"rigid\" keeps the grasp "
                             "pose's friction levers: set [friction] levers = \"pose\", or pads "
                             "= \"compliant\"")

        p = module.rigid_vector(p)
    state = module.start_state(p, np.asarray(y0[9:18], dtype=np.float64),
                               spin if model == "extended" else None, offsets, start_rates,
                               locked)
    pen_t = t[[0, -1]]  # nothing is read from a trace after t0
    return Problem(p, state, t, pen_t, np.zeros((2, 2)), np.zeros((2, 2)),
                   model=module.BUNDLE.name)


def trace_states(problem: Problem, y: np.ndarray) -> np.ndarray:
    """The 18 trace channels (displacements, velocities of chaser, target, ee) of a run, or of
    a batch of runs (leading axes): the model's ``channels`` (the free-running end-effector's is
    its whole centre of mass)."""
    return compiled(problem.model).channels(problem.p, y)


def clamp_channels(problem: Problem, y: np.ndarray) -> tuple[np.ndarray, np.ndarray,
                                                             np.ndarray]:
    """Normal force, penetration and its rate per clamp (n, 2) each along a run: from the
    model's own state free-running, else eq. (2) on the run's penetration table."""
    return compiled(problem.model).clamps(problem.p, y, problem.t, problem.pen_t, problem.pen_d,
                                          problem.pen_r)


def to_trace(run: Setup, y: np.ndarray, meta: dict) -> Trace:
    """The canonical trace of a run: absolute positions, model normal forces, penetrations."""
    prob = run.problem
    t = prob.t
    force, pen, rate = clamp_channels(prob, y)
    y = trace_states(prob, y)
    data = {"t": t}
    positions = run.origin[None, :] + y[:, :9]
    for i, c in enumerate(POSITION_COLUMNS):
        data[c] = positions[:, i]
    for i, c in enumerate(VELOCITY_COLUMNS):
        data[c] = y[:, 9 + i]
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
    model: str | None = None,
    penetration: str | None = None,
    step: float | None = None,
    substeps: int | None = None,
    generator: str = "berth simulate",
) -> tuple[Trace, Result]:
    """Run ``model`` (default: the scenario's) with ``solver`` (default: the scenario's) and
    return the trace and result; ``step``, ``substeps``: the ``fixed`` solver's. The one run of
    both ``berth simulate`` and ``berth validate`` (``generator`` names which, in the meta)."""
    from berthcli import __version__

    run = setup(scenario, trace, params, t_end, model=model, penetration=penetration)
    settings = scenario.solver
    name = solver or settings.name
    result = solve(run.problem, name, settings.rtol, settings.atol, settings.max_step,
                   step=step, substeps=substeps)
    meta = {
        "generator": f"{generator} {__version__}",
        "model": run.model,
        "solver": name,
        "tolerances": {"rtol": settings.rtol, "atol": settings.atol, "max_step": settings.max_step},
        "scenario": display_path(scenario.path),
        "penetration": run.penetration,
        **({"pad_rates_t0": run.pads_at_t0} if run.pads_at_t0 else {}),
        **({"warnings": list(run.warnings)} if run.warnings else {}),
        "params": params_dict(run.params),
        "stats": result.stats,
    }
    if run.model == "extended":
        assert scenario.extended is not None
        meta["extended"] = {**scenario.extended.arm.sections(),
                            "net_normal": scenario.extended.net_normal}
        del meta["params"]["arm"]  # the paper model's arm does not enter the extended model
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
