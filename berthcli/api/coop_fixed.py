"""The cooperative LPM in the rig's fixed-step scheme (:mod:`berthcli.integrate.fixed`):
``berth realtime`` on a cooperative scenario (``model = "cooperative"``; ``berth simulate
--solver fixed`` runs the same bundle through :func:`berthcli.integrate.solvers.solve`). Both run
the grasps free-running, each with its jaws (a trace-driven scenario's too: a rig has no trace
to read; docs/cli.md), from the trace's first sample."""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from berthcli.api.common import PathLike

# m, m/s: the accuracy reference's absolute tolerance, 10x the one-grasp models' (realtime's
# REFERENCE_ATOL): with the grasps' couple in the pads' cone ([friction] torsion) the kernel's
# step underflows at 1e-14 on configs/coop.toml (the slip sigma's tolerance is the ee's
# rotations', 4e-14 rad); at 1e-13 it takes 6449 steps over coop_c's 0.5 s
REFERENCE_ATOL = 1e-13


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
    from berthcli.api.coop import reference_trace, scenario_model
    from berthcli.fit import coop
    from berthcli.integrate.solvers import Problem
    from berthcli.io.param_files import display_path

    model = scenario_model(scenario, "model")
    case = coop.case_of(model, reference_trace(model, trace), window or rt_loop.ACCURACY_WINDOW)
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
