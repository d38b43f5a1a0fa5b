"""``berth realtime``: the free-running LPM advanced one communication step at a time, as a HIL
rig does, with the wall time of every step, and the fixed-step scheme's accuracy.

Timing: :func:`time.perf_counter_ns` around each call of the compiled one-step function
(:func:`berthcli.integrate.fixed.advance`) from Python. What is timed is the whole call: numba's
dispatch (argument checks, unboxing the arrays), the ``substeps`` RK4 substeps and the
stick-slip logic; the state stays in place in preallocated arrays, nothing is copied or written
per step, and Python's garbage collector is paused for the loop (a rig's task does not collect
garbage either). The deadline is the communication step itself: a step whose wall time exceeds
it is an overrun. With ``--rt`` the loop runs as a rig's task (:mod:`berthcli.scheduling`) and
rests between bursts of steps (:data:`BURST_NS`).

Accuracy: the maximum error, over the first :data:`ACCURACY_WINDOW` (0.5 s, the validated
horizon; the whole run if shorter) at the communication points, of the bodies' positions and of
the deformation coordinates (ee - chaser, target - ee) against the adaptive compiled kernel at
:data:`REFERENCE_RTOL` / :data:`REFERENCE_ATOL` (which agree with rtol 1e-11 to 2e-16 m on the
bundled cases). Over a 1e5-step run that reference would be as long as the run itself; the
0.5 s window is where the table of benchmarks/README.md was measured.
"""

from __future__ import annotations

import gc
import math
import time
from dataclasses import dataclass

import numpy as np

from berthcli.errors import ComputationError
from berthcli.integrate.solvers import Problem

ACCURACY_WINDOW = 0.5  # s
REFERENCE_RTOL = 1e-10
REFERENCE_ATOL = 1e-14
WARM_STEPS = 1000  # untimed steps before the timed ones (caches, branch predictors)
DEFAULT_STEPS = 100_000
# each timed step is a call from Python (~13 us, benchmarks/README.md): 1e7 steps take about
# 2 min (2.8 h of a 1 kHz rig), and with the default 10 substeps fill the fixed-step work
# budget (berthcli.integrate.fixed.WORK_SUBSTEPS); 1e8 took ~22 min
MAX_STEPS = 10_000_000


@dataclass(frozen=True)
class Accuracy:
    """Max error (m) of the fixed-step scheme against the adaptive kernel over ``window_s``."""

    window_s: float
    position_m: float  # chaser, target, ee positions
    deformation_m: float  # ee - chaser, target - ee

    @property
    def max_m(self) -> float:
        return max(self.position_m, self.deformation_m)


def _windowed(problem: Problem, step: float, window: float) -> Problem:
    """The problem on the communication grid from its t0 over ``window`` seconds."""
    n = max(1, int(math.floor(window / step + 1e-9)))
    t = problem.t[0] + step * np.arange(n + 1)
    return Problem(problem.p, problem.y0, t, t[[0, -1]], problem.pen_d, problem.pen_r,
                   model=problem.model)


def accuracy(problem: Problem, step: float, substeps: int,
             window: float = ACCURACY_WINDOW) -> Accuracy:
    """Max position and deformation error of :mod:`berthcli.integrate.fixed` at (step,
    substeps) against the adaptive kernel, at the communication points over ``window``."""
    from berthcli.integrate import fixed
    from berthcli.integrate.solvers import solve
    from berthcli.simulation import trace_states

    prob = _windowed(problem, step, window)
    ref = trace_states(prob, solve(prob, "kernel", REFERENCE_RTOL, REFERENCE_ATOL).y)
    y, _ = fixed.run(prob.p, prob.y0, prob.t, step, substeps, model=prob.model)
    got = trace_states(prob, y)
    if not np.isfinite(got).all():
        return Accuracy(float(prob.t[-1] - prob.t[0]), math.inf, math.inf)

    def deformation(s):
        return np.hstack([s[:, 6:9] - s[:, 0:3], s[:, 3:6] - s[:, 6:9]])

    return Accuracy(float(prob.t[-1] - prob.t[0]), float(np.abs(got[:, :9] - ref[:, :9]).max()),
                    float(np.abs(deformation(got) - deformation(ref)).max()))


@dataclass(frozen=True)
class StepTimes:
    """Wall time per communication step (ns) of a fixed-step run, and the final mode."""

    ns: np.ndarray
    step_s: float
    substeps: int
    final_state: np.ndarray

    def percentile_us(self, q: float) -> float:
        return float(np.percentile(self.ns, q)) / 1e3

    @property
    def max_us(self) -> float:
        return float(self.ns.max()) / 1e3

    @property
    def overruns(self) -> int:
        return int(np.count_nonzero(self.ns > self.step_s * 1e9))


BURST_NS = 400_000_000  # under SCHED_FIFO: steps back to back for at most this long, then
REST_S = 0.05  # this long off the CPU (untimed): Linux throttles a real-time task that runs
# 0.95 s of every second (kernel.sched_rt_runtime_us), a 50 ms stall a rig paced at its step
# never meets; 0.4 s on, 0.05 s off stays below that budget


def time_steps(problem: Problem, step: float, substeps: int, steps: int,
               rest: bool = False) -> StepTimes:
    """Advance ``problem``'s initial state ``steps`` communication steps, timing each call;
    ``rest``: off the CPU for :data:`REST_S` after each :data:`BURST_NS` of steps (untimed)."""
    from berthcli.integrate import fixed

    scheme = fixed.scheme(problem.model)
    p, aux = scheme.prepared(problem.p, problem.y0)
    n = problem.y0.size
    y = np.array(problem.y0, dtype=np.float64)
    k1 = np.empty(n)
    work = np.empty((4, n))
    warm = y.copy()
    warm_k1 = np.empty(n)
    mode = scheme.start(warm, p, aux, warm_k1)
    advance = scheme.advance
    for i in range(WARM_STEPS):  # compile (or load) and warm up, on a copy
        mode = advance(warm, warm_k1, p, aux, mode, i * step, step, substeps, work)
    mode = scheme.start(y, p, aux, k1)
    ns = np.empty(steps, dtype=np.int64)
    clock = time.perf_counter_ns
    collecting = gc.isenabled()
    gc.disable()
    burst = clock()
    try:
        for i in range(steps):
            t0 = clock()
            mode = advance(y, k1, p, aux, mode, i * step, step, substeps, work)
            t1 = clock()
            ns[i] = t1 - t0
            if rest and t1 - burst > BURST_NS:
                time.sleep(REST_S)
                burst = clock()
    finally:
        if collecting:
            gc.enable()
    if not np.isfinite(y).all():
        raise ComputationError(f"realtime: the state is not finite after {steps} steps of "
                               f"{step:g} s; "
                               + fixed.unstable_substep(problem.model, p, step, substeps))
    return StepTimes(ns, step, substeps, y)
