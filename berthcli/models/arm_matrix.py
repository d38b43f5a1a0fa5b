"""The arm's 6 x 6 stiffness as a point moves: the rigid-body shift and the centre of compliance
(docs/models.md, "Where the arm acts").

A matrix K on (translation, rotation) at a point A maps a small rigid displacement d_A = (t_A, θ)
of the end-effector at A to the wrench (force, moment about A), world axes. The same rigid motion
seen at B = A + r has t_A = t_B + θ × (A − B) = t_B + [r]× θ, so

    d_A = T(r) d_B,   T(r) = [[I, [r]×], [0, I]],   K_B = T(r)ᵀ K_A T(r)

(the energy ½ dᵀ K d is the same at both points; T(r)ᵀ = [[I, 0], [−[r]×, I]] is the map of a
wrench from A to B). The translational block never changes; the coupling block becomes
K_tr + K_tt [r]×, affine in r, so the centre of compliance (least ‖K_tr‖_F) is a linear
least-squares problem with a 3 x 3 closed form. The same T moves a damping matrix.

Pure numpy; no I/O.
"""

from __future__ import annotations

import numpy as np

_EYE = np.eye(3)


def cross_matrix(r: np.ndarray) -> np.ndarray:
    """[r]×, the matrix of r × (·)."""
    x, y, z = np.asarray(r, dtype=np.float64)
    return np.array([[0.0, -z, y], [z, 0.0, -x], [-y, x, 0.0]])


def transform(r: np.ndarray) -> np.ndarray:
    """T(r) = [[I, [r]×], [0, I]]: the displacement at A of a rigid motion given at A + r."""
    t = np.eye(6)
    t[:3, 3:] = cross_matrix(r)
    return t


def twists(points: np.ndarray, axes: np.ndarray, at: np.ndarray,
           moving: int | None = None) -> np.ndarray:
    """6 x n: column k the displacement (translation at ``at``, rotation) per radian of hinge k
    (a point on its axis, the unit axis), zero from hinge ``moving`` on (hinges that do not move
    the point). With six hinges and every one moving, J: theta = J^-1 d."""
    points, axes, at = (np.asarray(v, dtype=np.float64) for v in (points, axes, at))
    columns = np.vstack([np.cross(axes, at - points).T, axes.T])
    if moving is not None:
        columns[:, moving:] = 0.0
    return columns


def singular_hinges(points: np.ndarray, axes: np.ndarray) -> str | None:
    """Why six hinges cannot place the gripper (their twists dependent: theta = J^-1 d has no
    answer), or None. Any point serves: J at another point is T(r) J, T invertible."""
    j = twists(points, axes, np.zeros(3))
    if j.shape != (6, 6):
        return f"{j.shape[1]} hinges, not 6"
    condition = np.linalg.cond(j)
    if not np.isfinite(condition) or condition > 1e12:
        return (f"their twists are dependent (condition number {condition:.3g}): no joint "
                "angles give every displacement of the gripper")
    return None


def _square6(k: np.ndarray) -> np.ndarray:
    k = np.asarray(k, dtype=np.float64)
    if k.shape != (6, 6):
        raise ValueError(f"a 6 x 6 matrix is needed, got shape {k.shape}")
    return k


def shift(k: np.ndarray, r: np.ndarray) -> np.ndarray:
    """The matrix (stiffness or damping) at the point moved by ``r`` from where ``k`` is given:
    T(r)ᵀ k T(r). Symmetric, and positive (semi-)definite when ``k`` is: T is invertible."""
    t = transform(r)
    return t.T @ _square6(k) @ t


def coupling_slope(k: np.ndarray) -> np.ndarray:
    """The 9 x 3 matrix M with vec(shift(k, r)[:3, 3:]) = vec(k[:3, 3:]) + M r (row-major vec):
    column i is vec(K_tt [e_i]×)."""
    k_tt = _square6(k)[:3, :3]
    return np.column_stack([(k_tt @ cross_matrix(e)).ravel() for e in _EYE])


def compliance_centre(k: np.ndarray) -> np.ndarray:
    """The shift r of least translation–rotation coupling ‖shift(k, r)[:3, 3:]‖_F: the normal
    equations MᵀM r = −Mᵀ vec(K_tr) of :func:`coupling_slope`, with MᵀM = tr(K_tt²) I − K_tt²
    for a symmetric K_tt (positive definite when K_tt is, so the centre is unique). Only the
    stiffness decides: a damping matrix is moved to the same point, not minimised on its own."""
    k = _square6(k)
    k_tt = 0.5 * (k[:3, :3] + k[:3, :3].T)
    square = k_tt @ k_tt
    normal = np.trace(square) * _EYE - square
    return np.linalg.solve(normal, -coupling_slope(k).T @ k[:3, 3:].ravel())


def coupling_ratio(k: np.ndarray) -> float:
    """‖K_tr‖_F / √(‖K_tt‖_F ‖K_rr‖_F): the coupling relative to the geometric mean of the
    diagonal blocks, dimensionless (N/rad against √(N/m · N m/rad)) and the same in any unit of
    length and any world axes; 0 for a decoupled arm."""
    k = _square6(k)
    diag = np.linalg.norm(k[:3, :3]) * np.linalg.norm(k[3:, 3:])
    return float(np.linalg.norm(k[:3, 3:]) / np.sqrt(diag)) if diag > 0.0 else 0.0
