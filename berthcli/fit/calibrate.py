"""PSO calibration of the arm stiffness and damping (paper Section 4, Tables 4 and 6).

pyswarms' GlobalBestPSO searches (k_RX, c_RX, k_RY, c_RY, k_RZ, c_RZ) in scaled units
(parameter = scale * x, scale 1e5, bounds from the scenario). The defaults follow MATLAB's
``particleswarm``, the paper's tool: swarm min(100, 10 nvars) = 60, at most 200 nvars = 1200
iterations, c1 = c2 = 1.49, stop when the best cost has changed by at most MATLAB's
FunctionTolerance, 1e-6 relative, over 20 iterations (MaxStallIterations; :func:`stalled`,
MATLAB's test, in place of pyswarms' per-iteration ``ftol``). MATLAB adapts
the inertia within [0.1, 1.1]; pyswarms keeps it constant, and we use w = 0.7298, the
constriction value of Clerc & Kennedy that goes with c1 = c2 ~ 1.49.

pyswarms traps, each handled here (and tested):

- ``ftol`` with the default ``ftol_iter=1`` stops at the first iteration whose best cost does not
  improve (often the third), and even with ``ftol_iter`` it tests each iteration's change, not
  the window's: we leave it off and apply MATLAB's test ourselves;
- the default ``bh_strategy="periodic"`` wraps a particle leaving one bound to the other; the
  paper's optimum sits on bounds (Table 4), so we use ``"nearest"``, and, as MATLAB does, set
  to zero each velocity component that still points out of the bound its position was clipped
  to (pyswarms' velocity handlers keep that outward velocity, so a clipped particle kept
  pushing against the bound: :class:`MatlabBounds`);
- seeding goes only through numpy's global RNG: we seed it and restore the caller's state after;
- ``velocity_clamp`` is one pair for all dimensions: searching in scaled units makes it fair
  (we leave it unset, as MATLAB does);
- constructing an optimizer attaches a stderr handler and a ./report.log file handler to the
  root logger; we construct it with a reporter that leaves logging alone.

The whole swarm is evaluated per iteration as one batch through the compiled kernel.

The extended model (docs/models.md) is calibrated the same way over its 12 arm parameters
(K_t, C_t, K_r, C_r at the scenario's arm site, x y z each), with bounds per group from its
``[extended.bounds]`` and, since those ranges span decades, the swarm searching log10 of the
parameters. A :class:`Space` holds what differs between the two.

At the optimum found, :func:`berthcli.fit.statistics.fit_statistics` gives the fit report
(standard errors, correlations, AIC, BIC) on the objective minimised last.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field, replace

import numpy as np

from berthcli.errors import BerthError, ComputationError
from berthcli.fit.metrics import objective_weights, r2, weighted_cost
from berthcli.fit.pso import run_pso
from berthcli.fit.space import Space, space_for
from berthcli.fit.statistics import FitStatistics, fit_statistics, forward_rows
from berthcli.integrate import driver
from berthcli.integrate.solvers import Problem, warm_up
from berthcli.io.config import (
    CalibrationSettings,
    ContactLaw,
    Scenario,
)
from berthcli.io.traces import Trace
from berthcli.models.params import (
    PAPER_ARM,
    Arm,
    ExtendedArm,
    ParameterSet,
)
from berthcli.simulation import setup, trace_states

FAILED_COST = 1e30  # a particle whose run was abandoned (never happens inside sane bounds)
BOUND_TOL = 1e-6  # distance to a bound, in search units relative to the range, "on the bound"
MAX_RESTARTS = 100  # independently seeded swarms (--restarts): more is a typo
SWARM_WINDOW_S = 0.025  # s: the swarm's window on long traces, the paper's (Section 4.1)


@dataclass(frozen=True)
class Case:
    """One trace to fit: its LPM problem, reference states and objective weights."""

    problem: Problem
    reference: np.ndarray  # (n, 18) displacements from t0 and velocities
    weights: np.ndarray  # (18,)


@dataclass
class Calibration:
    """What a calibration found, and how (docs/validation.md; docs/cli.md)."""

    space: Space
    x: np.ndarray  # best particle, search coordinates
    cost: float
    iterations: int
    evaluations: int
    wall_s: float
    stopped_by: str  # "stall" | "iterations"
    at_bounds: list[str]
    history: np.ndarray  # best cost per iteration
    mean_history: np.ndarray  # mean personal-best cost per iteration
    seed: int
    settings: CalibrationSettings
    normalise: str
    channels: str
    contact_source: str = "scenario"
    restarts: list[dict] = field(default_factory=list)
    polish: dict | None = None
    statistics: FitStatistics | None = None  # at x, on the objective minimised last

    @property
    def values(self) -> np.ndarray:
        """The calibrated parameters in physical units, in the space's order."""
        return self.space.values(self.x)

    @property
    def parameters(self) -> ParameterSet:
        """The calibrated parameters, with their bounds and search."""
        return ParameterSet([*(replace(p, value=float(v)) for p, v in
                               zip(self.space.parameters, self.values, strict=True)),
                             *self.space.fixed])

    @property
    def arm(self) -> Arm:
        """The paper model's arm (eq. 1), for a paper-model calibration."""
        return Arm(self.parameters[n] for n in PAPER_ARM)

    @property
    def extended(self) -> ExtendedArm:
        """The extended model's arm (docs/models.md), for an extended-model calibration."""
        assert self.space.arm is not None
        return self.space.arm.with_values(self.parameters.numbers())


def make_case(
    scenario: Scenario, trace: Trace, normalise: str, channels: str, model: str = "paper"
) -> Case:
    """The LPM problem following ``trace`` (its grid, t0 state, penetrations) and the weights."""
    run = setup(scenario, trace, model=model)
    reference = trace.state_matrix()
    return Case(run.problem, reference, objective_weights(reference, normalise, channels))


def case_states(case: Case, params: np.ndarray, space: Space, solver_tol):
    """The trace channels (b, n, 18) of every parameter row along a case, and the run status."""
    prob = case.problem
    out, _, status = driver.run_batch(
        params, prob.y0, prob.t, prob.pen_t, prob.pen_d, prob.pen_r, *solver_tol,
        model=prob.model,
    )  # fmt: skip
    return trace_states(prob, out), status


def batch_parameters(base: np.ndarray, space: Space, x: np.ndarray) -> np.ndarray:
    """The model's parameter vector ``base`` with the search coordinates ``x`` (one row each)."""
    params = np.repeat(base[None, :], x.shape[0], axis=0)
    params[:, space.columns] = space.values(x)
    return params


def misfit(case: Case, states: np.ndarray, weight: float = 1.0) -> np.ndarray:
    """sqrt(weight w_c / n) (model - reference): its squared sum over channels and samples is
    ``weight`` times the swarm's objective on ``case`` (one row per run of ``states``)."""
    n = case.reference.shape[0]
    return (states - case.reference) * np.sqrt(weight * case.weights / n)


def batch_costs(cases: list[Case], base: np.ndarray, space: Space, x: np.ndarray, solver_tol):
    """Objective of every particle, summed over the cases: one compiled batch per case."""
    x = np.atleast_2d(x)
    params = batch_parameters(base, space, x)
    total = np.zeros(x.shape[0])
    for case in cases:
        states, status = case_states(case, params, space, solver_tol)
        cost = weighted_cost(states, case.reference, case.weights)
        total += np.where((status == 0) & np.isfinite(cost), cost, FAILED_COST)
    return total


def calibrate(
    scenario: Scenario,
    traces: list[Trace],
    *,
    model: str | None = None,
    particles: int | None = None,
    iterations: int | None = None,
    stall: int | None = None,
    ftol: float | None = None,
    seed: int | None = None,
    normalise: str | None = None,
    channels: str | None = None,
    restarts: int = 1,
    polish: bool | None = None,
    progress: Callable[[int, int, float], None] | None = None,
    long_traces: list[Trace] | None = None,
    fix: Mapping[str, float | None] | None = None,
    bounds: Mapping[str, tuple[float, float]] | None = None,
) -> Calibration:
    """Fit the arm parameters of ``model`` (default: the scenario's) to one or several traces,
    the objective summed over them. The scenario's contact law (already set from --params or
    a contact fit) is held fixed.

    With ``long_traces`` (the same runs over a longer window) the polish refines the swarm's
    best on the long objective (:func:`polish_long`) instead of the swarm's own. ``fix`` holds
    parameters at a value (None: the scenario's), ``bounds`` replaces the settings' bounds of
    others (:meth:`Space.restricted`).
    """
    settings = scenario.calibration
    model = model or scenario.model
    space = space_for(scenario, model)
    if fix or bounds:
        space = space.restricted(current_values(scenario, space), fix or {}, bounds or {})
    seed = settings.seed if seed is None else seed
    polish = settings.polish if polish is None else polish
    normalise = normalise or settings.normalise
    channels = channels or settings.channels
    cases = [make_case(scenario, tr, normalise, channels, model) for tr in traces]
    base = space.with_fixed(cases[0].problem.p)
    tol = (scenario.solver.rtol, scenario.solver.atol, scenario.solver.max_step)
    warm_up("kernel", cases[0].problem, batch=True)

    def objective(x: np.ndarray) -> np.ndarray:
        return batch_costs(cases, base, space, x, tol)

    long_cases = [make_long_case(scenario, tr, model) for tr in long_traces or []] or None

    start = time.perf_counter()
    runs = []
    for r in range(max(1, restarts)):
        runs.append(run_pso(objective, settings, space, seed + r, particles, iterations, stall,
                            ftol, progress))
    best = min(runs, key=lambda run: run["cost"])
    x = best["x"]
    evaluations = sum(run["evaluations"] for run in runs)
    polished = None
    if polish:
        if progress is not None:  # n = 0: the polish, no iteration count (berthcli.progress)
            progress(0, 0, best["cost"])
        x, polished, chosen = _polish(scenario, space, base, cases, long_cases, x, tol,
                                      [traces, long_traces or []])
        evaluations += polished["nfev"] + chosen
    try:
        init = current_values(scenario, space)
        statistics = fit_statistics(
            lambda rows: objective_blocks(cases, long_cases, base, space, rows, tol), space, x,
            np.array([init[name] for name in space.names]))  # P + 1 runs, a report: not counted
    except ComputationError:  # a run abandoned next to the optimum: no report, the fit stands
        statistics = None
    wall = time.perf_counter() - start
    at_bounds = [
        name for name, v, lo, hi in zip(space.names, x, space.lower, space.upper, strict=True)
        if min(v - lo, hi - v) <= BOUND_TOL * (hi - lo)
    ]  # fmt: skip
    spread = [
        {"seed": seed + i, "cost": run["cost"], "values": space.values(run["x"]).tolist(),
         "iterations": run["iterations"], "stopped_by": run["stopped_by"]}
        for i, run in enumerate(runs)
    ]  # fmt: skip
    return Calibration(
        space=space,
        x=x,
        cost=best["cost"] if x is best["x"] else float(objective(x[None, :])[0]),
        iterations=sum(run["iterations"] for run in runs),
        evaluations=evaluations,
        wall_s=wall,
        stopped_by=best["stopped_by"],
        at_bounds=at_bounds,
        history=best["history"],
        mean_history=best["mean_history"],
        seed=seed,
        settings=settings,
        normalise=normalise,
        channels=channels,
        restarts=spread if restarts > 1 else [],
        polish=polished,
        statistics=statistics,
    )


def _polish(scenario: Scenario, space: Space, base: np.ndarray, cases: list, long_cases,
            x: np.ndarray, tol: tuple[float, float, float], groups: list[list[Trace]]):
    """The least-squares polish of the swarm's best ``x``: on the long objective with
    ``long_cases`` (from the better of the swarm's best and the scenario's own values), else
    on the swarm's; returns (x, its record, the runs spent choosing the start). A failed
    polish keeps the swarm's best."""
    try:
        if not long_cases:
            x_new, polished = polish_best(cases, base, space, x, tol)
            return x_new, polished, 0
        # the swarm's best over its short window may extrapolate worse than the scenario's
        # own values (for the matrix arm: the multibody arm itself)
        starts = np.vstack([x, scenario_start(scenario, space)])
        costs = (long_residuals(cases, long_cases, base, space, starts, tol) ** 2).sum(1)
        best = int(np.argmin(costs))
        x_new, polished = polish_long(cases, long_cases, base, space, starts[best], tol)
        polished["start"] = ("swarm", "scenario")[best]
        polished["stages_s"] = [round(float(min(tr.t[-1] - tr.t[0] for tr in group)), 9)
                                for group in groups]
        return x_new, polished, len(starts)
    except (ComputationError, ValueError) as exc:  # a finished swarm is not thrown away
        return x, {"failed": str(exc), "nfev": 0}, 0


# The long-window objective (docs/validation.md): a free-running stand-in is judged on absolute
# positions at the swarm's window and over the long window, and on the deformation over the
# long window; weights on the squared residuals, a position channel over the long window = 1
SHORT_WEIGHT = 4.0  # the swarm's own objective over its window: the short horizon kept
DEFORMATION_WEIGHT = 9.0  # a deformation channel, RMS error over its range (NRMSE)
LONG_EVALUATIONS = 25  # least-squares iterations of the long polish (each one Jacobian batch)


def current_values(scenario: Scenario, space: Space) -> dict[str, float]:
    """The scenario's own values (its parameter file's, when applied) of the space's model."""
    return space.arm.named() if space.arm is not None else scenario.lpm_params().named()


def scenario_start(scenario: Scenario, space: Space) -> np.ndarray:
    """The scenario's own values of the varying parameters, search coordinates, in bounds."""
    named = current_values(scenario, space)
    with np.errstate(divide="ignore"):  # log10(0) = -inf: clipped to the lower bound
        x = space.coordinates(np.array([named[n] for n in space.names]))
    return np.clip(x, space.lower, space.upper)


@dataclass(frozen=True)
class LongCase:
    """One trace over the long window: its problem, reference channels and the scales that
    turn model - reference into the long objective's residuals."""

    problem: Problem
    reference: np.ndarray  # (n, 18)
    position_scale: np.ndarray  # (9,): sqrt(n 9 variance); inf for a channel that does not move
    deformation_scale: np.ndarray  # (6,): range sqrt(n 6 / weight); inf below MIN_RANGE


def make_long_case(scenario: Scenario, trace: Trace, model: str) -> LongCase:
    """The long-window case of ``trace`` (:data:`DEFORMATION_WEIGHT`, docs/validation.md)."""
    from berthcli.fit.metrics import MIN_RANGE, deformation

    reference = trace.state_matrix()
    n = reference.shape[0]
    var = reference[:, :9].var(axis=0)
    span = np.ptp(deformation(reference), axis=0)
    return LongCase(
        setup(scenario, trace, model=model).problem, reference,
        np.where(var > 1e-24, np.sqrt(n * 9 * var), np.inf),
        np.where(span >= MIN_RANGE, span * np.sqrt(n * 6 / DEFORMATION_WEIGHT), np.inf),
    )  # fmt: skip


def objective_blocks(cases: list[Case], long_cases: list[LongCase] | None, base: np.ndarray,
                     space: Space, x: np.ndarray, tol) -> list[np.ndarray]:
    """Residual blocks (b, samples, channels), one compiled batch per case, for the rows of
    ``x``, whose squared sum is the objective: without ``long_cases`` the swarm's; with them
    the long objective, i.e. the swarm's (x :data:`SHORT_WEIGHT`), the absolute positions over
    the long window (variance-normalised) and the deformation channels over it (NRMSE)."""
    from berthcli.fit.metrics import deformation

    x = np.atleast_2d(x)
    params = batch_parameters(base, space, x)
    weight = 1.0 if long_cases is None else SHORT_WEIGHT
    blocks = []
    for case in cases:
        states, status = case_states(case, params, space, tol)
        _check(status)
        blocks.append(misfit(case, states, weight))
    for case in long_cases or []:
        states, status = case_states(case, params, space, tol)
        _check(status)
        blocks.append((states[..., :9] - case.reference[:, :9]) / case.position_scale)
        blocks.append((deformation(states) - deformation(case.reference))
                      / case.deformation_scale)
    return blocks


def long_residuals(cases: list[Case], long_cases: list[LongCase], base: np.ndarray,
                   space: Space, x: np.ndarray, tol) -> np.ndarray:
    """The long objective's residuals (:func:`objective_blocks`), one row per row of ``x``."""
    blocks = objective_blocks(cases, long_cases, base, space, x, tol)
    return np.concatenate([b.reshape(b.shape[0], -1) for b in blocks], axis=1)


def _check(status: np.ndarray) -> None:
    if np.any(status != 0):
        raise ComputationError("polish: the kernel abandoned a run")


def polish_long(cases: list[Case], long_cases: list[LongCase], base: np.ndarray, space: Space,
                x0: np.ndarray, tol) -> tuple[np.ndarray, dict]:
    """Refine the best particle on the long objective (:func:`long_residuals`) with scipy's
    least_squares inside the bounds; the Jacobian by forward differences, all its columns one
    compiled batch. ``nfev`` counts every parameter set run."""
    from scipy.optimize import least_squares

    count = [0]
    lower, upper = space.lower, space.upper

    def fun(x: np.ndarray) -> np.ndarray:
        count[0] += 1
        return long_residuals(cases, long_cases, base, space, x, tol)[0]

    def jac(x: np.ndarray) -> np.ndarray:
        rows, step = forward_rows(x, upper)
        count[0] += rows.shape[0]
        r = long_residuals(cases, long_cases, base, space, rows, tol)
        return ((r[1:] - r[0]) / step[:, None]).T

    start = np.clip(x0, lower, upper)
    before = float(np.sum(fun(start) ** 2))
    fit = least_squares(fun, start, jac=jac, bounds=(lower, upper), x_scale="jac", method="trf",
                        max_nfev=LONG_EVALUATIONS)
    after = float(np.sum(fit.fun**2))
    x = fit.x if after <= before else start
    return x, {"cost_before": before, "cost_after": min(after, before), "nfev": count[0],
               "status": int(fit.status)}


def polish_best(cases: list[Case], base: np.ndarray, space: Space, x0: np.ndarray, tol):
    """Refine the best particle with scipy's least_squares inside the bounds.

    The residual vector is sqrt(w_c / n) (model - reference) over channels and samples, so its
    squared norm is exactly the PSO objective. ``nfev`` counts every parameter set run (the
    finite-difference Jacobian's included), as the PSO's evaluations do.
    """
    from scipy.optimize import least_squares

    count = [0]

    def residuals(x: np.ndarray) -> np.ndarray:
        count[0] += 1
        return np.concatenate([b[0].ravel() for b in
                               objective_blocks(cases, None, base, space, x, tol)])

    before = float(np.sum(residuals(x0) ** 2))
    start = np.clip(x0, space.lower, space.upper)
    fit = least_squares(residuals, start, bounds=(space.lower, space.upper), x_scale="jac",
                        method="trf")
    after = float(np.sum(fit.fun**2))
    x = fit.x if after <= before else x0
    return x, {"cost_before": before, "cost_after": min(after, before), "nfev": count[0],
               "status": int(fit.status)}


def fit_quality(scenario: Scenario, trace: Trace, cal: Calibration | Arm) -> np.ndarray:
    """R² per channel (18 values) against ``trace`` of the LPM with calibrated parameters."""
    from berthcli.integrate.solvers import solve

    if isinstance(cal, Arm):
        run = setup(scenario, trace, scenario.lpm_params(arm=cal), model="paper")
    elif cal.space.model == "extended":
        run = setup(scenario, trace, model="extended", extended_arm=cal.extended)
    else:
        run = setup(scenario, trace, scenario.lpm_params(arm=cal.arm), model="paper")
    y = solve(run.problem, "kernel", scenario.solver.rtol, scenario.solver.atol,
              scenario.solver.max_step).y
    return r2(trace.state_matrix(), trace_states(run.problem, y))


def with_contact(
    scenario: Scenario, traces: list[Trace], params: ContactLaw | None
) -> tuple[Scenario, str]:
    """The scenario with the contact law to hold fixed, and where it came from.

    From the parameter file when it has a [contact] section; otherwise fitted to the traces as
    ``berth fit-contact`` does, with the scenario's alpha (eq. 11-12), all traces pooled.
    """
    from berthcli.fit.contact import fit_contact, not_a_fit, refusal

    if params is not None:
        contact = replace(
            scenario.contact, k_sx=params.k_sx, c_sx=params.c_sx, k_dx=params.k_dx,
            c_dx=params.c_dx, alpha=params.alpha,
        )  # fmt: skip
        return replace(scenario, contact=contact), "params"
    where = ", ".join(str(t.path) for t in traces)
    fit = fit_contact(
        np.vstack([t.normal_forces() for t in traces]),
        np.vstack([t.penetrations() for t in traces]),
        np.vstack([t.penetration_rates() for t in traces]),
        scenario.contact.alpha,
        where=where,
    )
    why = refusal(fit, traces[0].meta.get("derived") or {}, where=where)
    if why is not None:
        raise BerthError(f"{why}: not a fit of the contact law; give it in --params [contact]")
    problems = not_a_fit(fit)
    if problems:
        raise BerthError(f"{where}: {problems[0]}: not a fit of the contact law; give it in "
                         "--params [contact]")
    law = fit.parameters()
    contact = replace(scenario.contact, **law)
    return replace(scenario, contact=contact), "fitted"
