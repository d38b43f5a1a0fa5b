"""One seeded Particle Swarm Optimization run (pyswarms' GlobalBestPSO) with MATLAB
particleswarm's bound handling and stopping test, as the paper's Section 4 ran it."""

from __future__ import annotations

import os
from collections.abc import Callable
from contextlib import contextmanager
from pathlib import Path

import numpy as np

from berthcli.fit.space import Space
from berthcli.io.config import (
    CalibrationSettings,
)


@contextmanager
def _seeded(seed: int):
    """pyswarms draws from numpy's global RNG: seed it, and give the caller's state back."""
    state = np.random.get_state()  # noqa: NPY002 (pyswarms only knows the legacy RNG)
    np.random.seed(seed)  # noqa: NPY002
    try:
        yield
    finally:
        np.random.set_state(state)  # noqa: NPY002


LOGGING_CONFIG = Path(__file__).parent.parent / "pyswarms_logging.yaml"


def _matlab_bounds():
    """pyswarms' star topology with MATLAB particleswarm's bound handling: a component pushed
    out of bounds is set on the bound and, if its velocity points outwards, that velocity
    component is set to zero (MATLAB's algorithm description, step "Enforce the bounds")."""
    from pyswarms.backend.topology import Star

    class MatlabBounds(Star):
        def compute_position(self, swarm, bounds, bh):
            raw = swarm.position + swarm.velocity
            position = super().compute_position(swarm, bounds, bh)
            lower, upper = bounds
            outward = (((raw < lower) & (swarm.velocity < 0.0))
                       | ((raw > upper) & (swarm.velocity > 0.0)))
            swarm.velocity[outward] = 0.0
            return position

    return MatlabBounds()


def _optimizer(settings: CalibrationSettings, space: Space, particles: int,
               start: np.ndarray | None = None):
    """GlobalBestPSO with the project's settings, built without pyswarms' logging set-up; its
    own tolerance test is off (:func:`stalled` is MATLAB's, applied in the objective).

    Every pyswarms Reporter (created on import and in each optimizer) reads the logging
    configuration named by LOG_CFG; ours is an incremental no-op, so the root logger keeps its
    handlers and no ./report.log appears.
    """
    previous = os.environ.get("LOG_CFG")
    os.environ["LOG_CFG"] = str(LOGGING_CONFIG)
    try:
        import pyswarms.single.global_best as gb

        init = None
        if start is not None:  # the start as the first particle, the rest as pyswarms draws
            init = np.random.uniform(space.lower, space.upper,  # noqa: NPY002 (seeded above)
                                     size=(particles, len(space.names)))
            init[0] = np.clip(start, space.lower, space.upper)
        opt = gb.GlobalBestPSO(
            n_particles=particles,
            dimensions=len(space.names),
            options={"c1": settings.c1, "c2": settings.c2, "w": settings.inertia},
            bounds=(space.lower, space.upper),
            bh_strategy="nearest",
            init_pos=init,
        )
        opt.top = _matlab_bounds()
        return opt
    finally:
        if previous is None:
            del os.environ["LOG_CFG"]
        else:
            os.environ["LOG_CFG"] = previous


def run_pso(
    objective: Callable[[np.ndarray], np.ndarray],
    settings: CalibrationSettings,
    space: Space,
    seed: int,
    particles: int | None = None,
    iterations: int | None = None,
    stall: int | None = None,
    ftol: float | None = None,
    progress: Callable[[int, int, float], None] | None = None,
    start: np.ndarray | None = None,
) -> dict:
    """One seeded swarm; returns best x, cost, history and why it stopped. ``start``: a point
    the swarm starts one particle at (the others drawn uniformly within the bounds)."""
    particles = particles or settings.particles
    iterations = iterations or settings.iterations
    stall = stall or settings.stall
    ftol = settings.ftol if ftol is None else ftol
    track = _Track(particles, len(space.names))

    def counted(x: np.ndarray) -> np.ndarray:
        cost = objective(x)
        track.add(x, cost)
        if progress is not None:
            progress(len(track.history), iterations, track.best)
        if stalled(track.history, stall, ftol):
            raise _Stalled
        return cost

    with _seeded(seed):
        opt = _optimizer(settings, space, particles, start)
        try:
            opt.optimize(counted, iters=iterations, verbose=False)
        except _Stalled:
            pass
    return {
        "x": track.best_x,
        "cost": track.best,
        "iterations": len(track.history),
        "evaluations": len(track.history) * particles,
        "stopped_by": "stall" if len(track.history) < iterations else "iterations",
        "history": np.array(track.history, dtype=np.float64),
        "mean_history": np.array(track.mean_pbest, dtype=np.float64),
    }


def stalled(history: list[float], stall: int, ftol: float) -> bool:
    """MATLAB particleswarm's stopping test: the relative change of the best cost over the last
    ``stall`` iterations (MaxStallIterations), (best then − best now) / max(1, |best now|), is
    at most ``ftol`` (FunctionTolerance; MATLAB's default 1e-6)."""
    if len(history) <= stall:
        return False
    best = history[-1]
    return (history[-1 - stall] - best) / max(1.0, abs(best)) <= ftol


class _Stalled(Exception):
    """Raised inside the objective to end pyswarms' loop at the iteration that stalled."""


class _Track:
    """The swarm's global best, personal bests and history, kept as pyswarms keeps them (a
    strictly lower cost replaces a best), so that the loop can end inside an iteration."""

    def __init__(self, particles: int, dimensions: int) -> None:
        self.best = np.inf
        self.best_x = np.full(dimensions, np.nan)
        self.pbest = np.full(particles, np.inf)
        self.history: list[float] = []
        self.mean_pbest: list[float] = []

    def add(self, x: np.ndarray, cost: np.ndarray) -> None:
        self.pbest = np.where(cost < self.pbest, cost, self.pbest)
        i = int(np.argmin(self.pbest))
        if self.pbest[i] < self.best:  # a new best can only be one of this iteration's
            self.best = float(self.pbest[i])
            self.best_x = np.array(x[i], dtype=np.float64)
        self.history.append(self.best)
        self.mean_pbest.append(float(np.mean(self.pbest)))
