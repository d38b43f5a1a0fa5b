"""Parameters and layouts of the paper's LPM (DESIGN §4), importable without numba."""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

# Parameter vector layout (one row per parameter set in a batch).
M1, M2, M3, KX, KY, KZ, CX, CY, CZ, KSX, CSX, KDX, CDX, MUS, MUD, EPSV, XYZ = range(17)
N_PARAMS = 17

STICK, SLIP, BREAKAWAY = 0, 1, 2
MODE_NAMES = ("stick", "slip", "breakaway")

N_STATE = 18
BODIES = ("chaser", "target", "ee")
AXES = ("x", "y", "z")


@dataclass(frozen=True)
class LPMParams:
    """All physical parameters of eq. (7): masses, arm, contact and friction (DESIGN §4)."""

    m_chaser: float
    m_target: float
    m_ee: float
    k_arm: tuple[float, float, float]  # N/m, x y z, eq. (1)
    c_arm: tuple[float, float, float]  # N s/m
    k_sx: float  # N/m, eq. (2), left clamp
    c_sx: float  # N s/m
    k_dx: float  # right clamp
    c_dx: float
    mu_s: float = 0.5  # static friction, eq. (3)
    mu_d: float = 0.3  # dynamic friction, eq. (4)
    eps_v: float = 1e-5  # m/s, stick band
    slip_axes: str = "yz"  # "yz", or "xyz" as eq. (6) is printed

    def as_array(self) -> np.ndarray:
        """The parameter vector read by the compiled functions (layout: M1 ... XYZ)."""
        return np.array(
            [
                self.m_chaser, self.m_target, self.m_ee,
                *self.k_arm, *self.c_arm,
                self.k_sx, self.c_sx, self.k_dx, self.c_dx,
                self.mu_s, self.mu_d, self.eps_v,
                1.0 if self.slip_axes == "xyz" else 0.0,
            ],
            dtype=np.float64,
        )  # fmt: skip

    def with_arm(self, k: tuple[float, ...], c: tuple[float, ...]) -> LPMParams:
        return replace(self, k_arm=tuple(map(float, k)), c_arm=tuple(map(float, c)))


def arm_batch(base: LPMParams, arm: np.ndarray) -> np.ndarray:
    """Parameter matrix for a batch: ``arm`` rows are (kx, ky, kz, cx, cy, cz)."""
    arm = np.atleast_2d(np.asarray(arm, dtype=np.float64))
    batch = np.repeat(base.as_array()[None, :], arm.shape[0], axis=0)
    batch[:, KX : CZ + 1] = arm
    return batch
