"""What a mission run records: its phases (times, states), the switches between them, the
burns, and the ee-grapple distance and total momentum of a state (paper Section 1)."""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from berthcli.mission.config import BODY_TO_LVLH, MissionConfig

Array = NDArray[np.float64]

PHASES = ("approach", "arm", "contact", "berthing", "unberthing", "departure")
BODIES = ("chaser", "target", "ee")
DISTANCE_DEFINITION = (
    "distance between the end-effector tip and the target's grapple point, |r_ee - (r_target + "
    "R g)|; until the arm phase the tip is the stowed tip carried rigidly by the chaser, "
    "r_chaser + R s (s = [geometry] ee_stowed, g = [geometry] grapple_point, R body to LVLH)"
)


# --------------------------------------------------------------------------------------------
# Results
# --------------------------------------------------------------------------------------------
@dataclass
class Segment:
    """One phase: times, states (n, 18) = chaser r v, target r v, ee r v (LVLH), wall time.

    The first row is the state carried from the previous phase after any impulse of this phase
    at that instant; the last row is the state handed to the next phase.
    """

    phase: str
    t: Array
    x: Array
    wall_s: float
    info: dict = field(default_factory=dict)

    @property
    def sim_s(self) -> float:
        return float(self.t[-1] - self.t[0])

    @property
    def realtime_factor(self) -> float:
        return self.sim_s / self.wall_s if self.wall_s > 0 else math.inf


@dataclass(frozen=True)
class Event:
    """A phase switch: time, phases, reason, and the state carried across (LVLH)."""

    t: float
    phase_from: str | None
    phase_to: str | None
    reason: str
    state: Array  # (18,)
    distance: float
    momentum: Array  # (3,) N s, m1 v1 + m2 v2 + m3 v3


@dataclass(frozen=True)
class BurnRecord:
    t: float
    phase: str
    kind: str
    dv: Array  # m/s, LVLH


@dataclass
class MissionResult:
    config: MissionConfig
    segments: list[Segment]
    events: list[Event]
    burns: list[BurnRecord]
    masses: tuple[float, float, float]
    jit_s: float
    warnings: list[str]
    neglected: dict[str, dict[str, float]]

    def segment(self, phase: str) -> Segment:
        for s in self.segments:
            if s.phase == phase:
                return s
        raise KeyError(phase)

    def timeline(self) -> tuple[Array, list[str], Array, Array]:
        """(t, phase per row, states (n, 18), distance (n,)): the phases joined, each switch
        row once (owned by the phase it starts)."""
        ts, phases, xs = [], [], []
        for i, s in enumerate(self.segments):
            stop = s.t.size - 1 if i + 1 < len(self.segments) else s.t.size
            ts.append(s.t[:stop])
            xs.append(s.x[:stop])
            phases.extend([s.phase] * stop)
        x = np.concatenate(xs)
        return np.concatenate(ts), phases, x, distances(x, self.config)

    def realtime(self) -> list[dict]:
        return [{"phase": s.phase, "t_start": float(s.t[0]), "t_end": float(s.t[-1]),
                 "sim_s": s.sim_s, "wall_s": s.wall_s, "realtime_factor": s.realtime_factor}
                for s in self.segments]


def distances(x: Array, cfg: MissionConfig) -> Array:
    """ee tip - grapple point distance (n,) of states (n, 18)."""
    g = BODY_TO_LVLH @ np.asarray(cfg.geometry.grapple_point)
    x = np.atleast_2d(x)
    return np.linalg.norm(x[:, 12:15] - x[:, 6:9] - g, axis=1)


def momentum(x: Array, masses: tuple[float, float, float]) -> Array:
    """Total linear momentum (n, 3) of chaser, target and ee, N s (LVLH)."""
    x = np.atleast_2d(x)
    return masses[0] * x[:, 3:6] + masses[1] * x[:, 9:12] + masses[2] * x[:, 15:18]
