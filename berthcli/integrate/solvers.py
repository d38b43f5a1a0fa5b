"""The paper's solver set by its MATLAB names (docs/models.md, Table 7), all running the same LPM.

| name    | method                                                                 |
| ------- | ---------------------------------------------------------------------- |
| ode23   | scipy RK23 (Bogacki-Shampine)                                          |
| ode45   | scipy RK45 (Dormand-Prince)                                            |
| ode78   | scipy DOP853                                                           |
| ode113  | scipy LSODA (Adams / BDF switching; MATLAB's ode113 is Adams-only)     |
| ode15s  | scipy BDF                                                              |
| ode23s  | scipy Radau (scipy has no Rosenbrock method)                           |
| ode23t  | trapezoidal rule, written in the project (:mod:`berthcli.integrate.implicit`) |
| ode23tb | TR-BDF2, written in the project                                        |
| kernel  | the project's compiled integrator (:mod:`berthcli.integrate.driver`)       |

``fixed`` (:mod:`berthcli.integrate.fixed`) is the free-running model's fixed-step scheme: RK4
substeps inside fixed communication steps, what a HIL rig runs (``--step``, ``--substeps``).

``rk4`` (fixed-step RK4 at 0.25 us, :mod:`berthcli.integrate.reference`) is accepted too: it is the
accuracy reference the others are checked against, and it makes the LPM traces with known
parameters for the recovery tests.

Every solver integrates the model mode by mode and restarts at each stick-slip switch. Every
solver but the kernel and rk4 runs through one mode-by-mode driver,
:func:`berthcli.integrate.scipy_adapter.integrate_modes`, which steps the solver object, checks the
switch functions after every step (the reversal test against the relative velocity at the
step's start) and locates a switch on the step's dense output.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np

from berthcli.models import compiled

SOLVERS: dict[str, str] = {
    "ode23": "scipy RK23 (Bogacki-Shampine 3(2))",
    "ode45": "scipy RK45 (Dormand-Prince 5(4))",
    "ode78": "scipy DOP853 (Dormand-Prince 8(5,3))",
    "ode113": "scipy LSODA (Adams/BDF switching)",
    "ode15s": "scipy BDF (variable order 1-5)",
    "ode23s": "scipy Radau IIA order 5 (no Rosenbrock method in scipy)",
    "ode23t": "trapezoidal rule with error control (berth)",
    "ode23tb": "TR-BDF2 (Hosea & Shampine 1996) (berth)",
    "kernel": "compiled Dormand-Prince 5(4) with events (berth, numba)",
}
FIXED = "fixed"  # RK4 substeps in fixed communication steps: free-running only, what a rig runs
REFERENCE = "rk4"  # fixed-step RK4 at 0.25 us: the accuracy reference, not one of the paper's
RK4_STEP = 2.5e-7  # s
SCIPY_METHODS = {
    "ode23": "RK23", "ode45": "RK45", "ode78": "DOP853", "ode113": "LSODA", "ode15s": "BDF",
    "ode23s": "Radau",
}  # fmt: skip
IMPLICIT_SCIPY = {"LSODA", "BDF", "Radau"}
COMPILED_SOLVERS = ("kernel", REFERENCE)  # every model runs with these


@dataclass(frozen=True)
class Problem:
    """One LPM run: parameter vector, initial state, output times, penetration table, and the
    model, by name (berthcli.models.MODELS) or as its compiled interface."""

    p: np.ndarray
    y0: np.ndarray
    t: np.ndarray
    pen_t: np.ndarray
    pen_d: np.ndarray
    pen_r: np.ndarray
    # "paper" (eq. 7, 18 states) | "extended" (36 states) | "jaws" (either, free-running, 40)
    model: str = "paper"


@dataclass
class Result:
    solver: str
    y: np.ndarray  # (n, n_out) on problem.t
    wall_s: float
    stats: dict[str, int] = field(default_factory=dict)
    method: str = ""  # what ran, for tables (:func:`describe`)


_WARM: set[tuple[str, str]] = set()


def warm_up(solver: str, problem: Problem, batch: bool = False) -> None:
    """Compile (or load from numba's cache) what ``solver`` needs for ``problem``'s model, so
    that timings measure the integration and not the JIT; ``batch``: the kernel's batch too
    (a calibration's swarm), which a single run does not compile."""
    key = (solver, compiled(problem.model).name, batch)
    if key in _WARM:
        return
    _WARM.add(key)
    if solver == "kernel":
        from berthcli.integrate import driver

        driver.compile_kernel(problem.model, batch=batch)
    else:  # the first two samples compile every function of the run
        _solve(_first_samples(problem), solver, 1e-6, 1e-10, np.inf, None, None)


def _first_samples(problem: Problem) -> Problem:
    from dataclasses import replace

    return replace(problem, t=problem.t[:2])


def describe(solver: str, model: str = "paper") -> str:
    """The method behind a solver name, for tables."""
    if solver == FIXED:
        return "RK4 substeps in fixed communication steps, switches at substep ends (berth)"
    if solver == "kernel":
        return (f"compiled Dormand-Prince 5(4) with events, {compiled(model).summary} "
                "(berth, numba)")
    return SOLVERS.get(solver, "fixed-step RK4 at 0.25 us (berth reference)")


def solve(
    problem: Problem,
    solver: str = "kernel",
    rtol: float = 1e-6,
    atol: float = 1e-10,
    max_step: float = np.inf,
    step: float | None = None,
    substeps: int | None = None,
) -> Result:
    """Run ``solver`` on ``problem``; the wall time excludes JIT compilation (see warm_up).
    ``step`` and ``substeps`` are the ``fixed`` solver's (default 1 ms and 10); another solver
    refuses them.

    A solution that is not finite (a diverged run) is a ComputationError naming the solver and
    the first sample where it happens, not a bad-input error about the trace it would make.
    """
    result = _solve(problem, solver, rtol, atol, max_step, step, substeps)
    bad = ~np.isfinite(result.y).all(axis=1)
    if bad.any():
        from berthcli.errors import ComputationError

        i = int(np.argmax(bad))
        hint = ""
        if solver == FIXED:  # an explicit substep beyond the stiffest rate's stability limit
            from berthcli.integrate.fixed import unstable_substep

            hint = "; " + unstable_substep(problem.model, problem.p, step or 1e-3,
                                           substeps or 10)
        raise ComputationError(f"{solver}: the solution diverged: not finite from t = "
                               f"{problem.t[i]:.9g} s (sample {i + 1} of {problem.t.size})"
                               + hint)
    return result


def _solve(problem: Problem, solver: str, rtol: float, atol: float, max_step: float,
           step: float | None, substeps: int | None) -> Result:
    from berthcli.errors import BerthError

    if solver not in SOLVERS and solver not in (FIXED, REFERENCE):
        raise BerthError(
            f"--solver: unknown solver {solver!r}; choose from {', '.join(SOLVERS)}, {FIXED} "
            f"(free-running, fixed steps) or {REFERENCE} (the fixed-step accuracy reference)"
        )
    if solver != FIXED and (step is not None or substeps is not None):
        raise BerthError(f"--{'step' if step is not None else 'substeps'}: only for --solver "
                         f"{FIXED}, not {solver}")
    if solver == FIXED:
        if not compiled(problem.model).free_running:
            raise BerthError(f"--solver {FIXED}: runs the free-running clamps only (penetration "
                             "= \"model\", --penetration model)")
        from berthcli.integrate import fixed

        step = fixed.DEFAULT_STEP if step is None else step
        substeps = fixed.DEFAULT_SUBSTEPS if substeps is None else substeps
        fixed.check_settings(step, substeps, float(problem.t[-1] - problem.t[0]))
        fixed.run(problem.p, problem.y0, problem.t[:2], step, substeps, model=problem.model)
        start = time.perf_counter()
        y, stats = fixed.run(problem.p, problem.y0, problem.t, step, substeps, model=problem.model)
        return Result(solver, y, time.perf_counter() - start, stats, describe(solver))
    model = compiled(problem.model)
    if solver not in COMPILED_SOLVERS and model.integrated.jacobian is None:
        raise BerthError(f"--solver: {model.title} run with {' or '.join(COMPILED_SOLVERS)}, "
                         f"not {solver}")
    warm_up(solver, problem)
    args = (problem.p, problem.y0, problem.t, problem.pen_t, problem.pen_d, problem.pen_r)
    if solver == REFERENCE:
        from berthcli.integrate.reference import rk4_reference

        start = time.perf_counter()
        y, switches = rk4_reference(*args, h_max=RK4_STEP, model=model)
        return Result(solver, y, time.perf_counter() - start,
                      {"step_s": RK4_STEP, "switches": switches}, describe(solver))
    if solver == "kernel":
        from berthcli.integrate import driver

        start = time.perf_counter()
        y, stats = driver.run(*args, rtol=rtol, atol=atol, max_step=max_step, model=model)
        return Result(solver, y, time.perf_counter() - start, stats, describe(solver, model))
    start = time.perf_counter()
    y, stats = _integrate_modes(solver, problem, rtol, atol, max_step)
    return Result(solver, y, time.perf_counter() - start, stats, describe(solver))


def _integrate_modes(solver: str, problem: Problem, rtol: float, atol: float, max_step: float):
    """The model's every-state form mode by mode through the one scipy-style driver
    (:mod:`berthcli.integrate.scipy_adapter`)."""
    import scipy.integrate

    from berthcli.integrate import implicit
    from berthcli.integrate.scipy_adapter import Modes, integrate_modes

    if solver in implicit.METHODS:
        solver_class, jacobian = implicit.METHODS[solver], True
    else:
        method = SCIPY_METHODS[solver]
        solver_class, jacobian = getattr(scipy.integrate, method), method in IMPLICIT_SCIPY
    system = Modes(compiled(problem.model), problem.p, problem.y0, problem.pen_t,
                   problem.pen_d, problem.pen_r)
    run = integrate_modes(solver_class, system, system.start(problem.y0), problem.t, rtol=rtol,
                          atol=atol, max_step=max_step, jacobian=jacobian, name=solver)
    return run.y, run.stats
