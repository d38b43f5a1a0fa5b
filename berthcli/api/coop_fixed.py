"""The cooperative LPM in the rig's fixed-step scheme (:mod:`berthcli.integrate.fixed`):
``berth simulate --solver fixed`` and ``berth realtime`` on a cooperative scenario
(``model = "cooperative"``). Both run the grasps free-running, each with its jaws (a
trace-driven scenario's too: a rig has no trace to read; docs/cli.md), from the trace's first
sample."""

from __future__ import annotations

import math
import time
from dataclasses import dataclass
from typing import Any

import numpy as np

from berthcli.api.common import PathLike
from berthcli.errors import BerthError, ComputationError

# m, m/s: the accuracy reference's absolute tolerance, 10x the one-grasp models' (realtime's
# REFERENCE_ATOL): with the grasps' couple in the pads' cone ([friction] torsion) the kernel's
# step underflows at 1e-14 on configs/coop.toml (the slip sigma's tolerance is the ee's
# rotations', 4e-14 rad); at 1e-13 it takes 6449 steps over coop_c's 0.5 s
REFERENCE_ATOL = 1e-13


def fixed_run(bundle: Any, p: np.ndarray, y0: np.ndarray, t: np.ndarray, step: float,
              substeps: int) -> tuple[np.ndarray, dict[str, Any], float]:
    """The composition on ``t`` by the fixed-step scheme (compiled first, then timed): (states,
    stats, wall s); a diverged run is a ComputationError naming the fastest rate's substep
    (:func:`fixed.unstable_substep`), as ``--solver fixed`` of the bundled models."""
    from berthcli.integrate import fixed

    fixed.run(p, y0, t[:2], step, substeps, model=bundle)  # compile (or load) first
    start = time.perf_counter()
    y, stats = fixed.run(p, y0, t, step, substeps, model=bundle)
    wall = time.perf_counter() - start
    bad = ~np.isfinite(y).all(axis=1)
    if bad.any():
        i = int(np.argmax(bad))
        raise ComputationError(f"fixed: the solution diverged: not finite from t = {t[i]:.9g} s "
                               f"(sample {i + 1} of {t.size}); "
                               + fixed.unstable_substep(bundle, p, step, substeps))
    return y, stats, wall


def settings(step: float | None, substeps: int | None, span: float,
             what: str = "the run") -> tuple[float, int]:
    """(step, substeps) with the scheme's defaults (1 ms, 10), refused (one line) outside the
    scheme or beyond its work budget over ``span`` s (:func:`fixed.check_settings`)."""
    from berthcli.integrate import fixed

    step = fixed.DEFAULT_STEP if step is None else step
    substeps = fixed.DEFAULT_SUBSTEPS if substeps is None else substeps
    fixed.check_settings(step, substeps, span, what)
    return step, substeps


@dataclass
class CoopRig:
    """What a rig steps: the free-running composition from the trace's first sample (its
    ``problem``: packed vector, state, the trace's grid over the accuracy window, the bundle)."""

    model: Any  # berthcli.io.coop_model.CoopModel, free-running
    assembly: Any  # berthcli.models.assembly.Assembly
    problem: Any  # berthcli.integrate.solvers.Problem, model = the compiled bundle
    sources: dict[str, str]


def rig(scenario: PathLike, trace: PathLike | None = None,
        window: float | None = None) -> CoopRig:
    """The cooperative scenario free-running from ``trace``'s first sample (default: the
    scenario's trace), over ``window`` s of its grid (default: the accuracy window)."""
    from berthcli import realtime as rt_loop
    from berthcli.fit import coop
    from berthcli.integrate.solvers import Problem
    from berthcli.io.coop_model import load_coop_model
    from berthcli.io.param_files import display_path
    from berthcli.io.traces import read_trace

    model = load_coop_model(scenario).free_running()
    path = trace if trace is not None else model.trace
    if path is None:
        raise BerthError(f"{model.path}: names no trace; give --trace")
    case = coop.case_of(model, read_trace(path), window or rt_loop.ACCURACY_WINDOW)
    a = coop.assembly_of(model, case.captures)
    bundle, p, pen_t, pen_d, pen_r = coop.compiled_inputs(a, case)
    own = display_path(model.path)
    sources = {"arms and grasps": display_path(model.params) if model.params else own,
               "bodies, jaws and contact": own}
    return CoopRig(model, a, Problem(p, case.y0, case.t, pen_t, pen_d, pen_r, model=bundle),
                   sources)


def accuracy(r: CoopRig, step: float, substeps: int) -> Any:
    """Max error of the fixed-step scheme against the adaptive driver (rtol 1e-10 as
    :func:`berthcli.realtime.accuracy`, atol :data:`REFERENCE_ATOL`) at the communication points
    over the rig's window: the recorded points' positions, and each arm's and grasp's
    deformation."""
    from berthcli import realtime as rt_loop
    from berthcli.fit import coop
    from berthcli.integrate import driver, fixed

    pr = r.problem
    n = max(1, int(math.floor((pr.t[-1] - pr.t[0]) / step + 1e-9)))
    t = pr.t[0] + step * np.arange(n + 1)
    ref, _ = driver.run(pr.p, pr.y0, t, pr.pen_t, pr.pen_d, pr.pen_r,
                        rtol=rt_loop.REFERENCE_RTOL, atol=REFERENCE_ATOL,
                        max_step=r.model.max_step, model=pr.model)
    y, _ = fixed.run(pr.p, pr.y0, t, step, substeps, model=pr.model)
    window = float(t[-1] - t[0])
    if not np.isfinite(y).all():
        return rt_loop.Accuracy(window, math.inf, math.inf)
    nb = r.assembly.n_bodies
    got, want = r.assembly.channels(y)[:, : 3 * nb], r.assembly.channels(ref)[:, : 3 * nb]
    bodies = [b.name for b in r.assembly.bodies]

    def deformation(x):
        return np.hstack([x[:, 3 * bodies.index(b) : 3 * bodies.index(b) + 3]
                          - x[:, 3 * bodies.index(c) : 3 * bodies.index(c) + 3]
                          for _, b, c in coop.couplings(r.model)])

    return rt_loop.Accuracy(window, float(np.abs(got - want).max()),
                            float(np.abs(deformation(got) - deformation(want)).max()))
