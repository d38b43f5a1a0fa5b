"""The arm's 6 x 6 matrix moved between points and its centre of compliance
(berthcli/models/arm_matrix.py, docs/models.md "Where the arm acts")."""

from __future__ import annotations

import numpy as np
import pytest

from berthcli.io.mjcf import arm_matrices, read_geometry
from berthcli.models import arm_matrix as am
from berthcli.multibody import MODEL_XML

RNG = np.random.default_rng(20250611)
DRAWS = 20


def spd(rng: np.random.Generator, n: int = 6) -> np.ndarray:
    """A random symmetric positive definite matrix with eigenvalues over three decades."""
    q, _ = np.linalg.qr(rng.normal(size=(n, n)))
    return q @ np.diag(10.0 ** rng.uniform(2.0, 5.0, n)) @ q.T


def block_diagonal(rng: np.random.Generator) -> np.ndarray:
    k = np.zeros((6, 6))
    k[:3, :3], k[3:, 3:] = spd(rng, 3), spd(rng, 3)
    return k


def test_shift_there_and_back_is_the_identity():
    for _ in range(DRAWS):
        k, r = spd(RNG), RNG.uniform(-2.0, 2.0, 3)
        back = am.shift(am.shift(k, r), -r)
        np.testing.assert_allclose(back, k, rtol=0, atol=1e-10 * np.abs(k).max())
        # and two shifts add
        s = RNG.uniform(-2.0, 2.0, 3)
        np.testing.assert_allclose(am.shift(am.shift(k, r), s), am.shift(k, r + s),
                                   rtol=0, atol=1e-10 * np.abs(am.shift(k, r + s)).max())


def test_shift_keeps_symmetric_positive_definite_and_the_translational_block():
    for _ in range(DRAWS):
        k, r = spd(RNG), RNG.uniform(-2.0, 2.0, 3)
        moved = am.shift(k, r)
        np.testing.assert_allclose(moved, moved.T, rtol=0, atol=1e-12 * np.abs(moved).max())
        assert np.linalg.eigvalsh(moved).min() > 0.0
        np.testing.assert_array_equal(moved[:3, :3], k[:3, :3])  # forces do not depend on it
        # the coupling block is affine in r: K_tr + K_tt [r]x
        np.testing.assert_allclose(moved[:3, 3:], k[:3, 3:] + k[:3, :3] @ am.cross_matrix(r),
                                   rtol=0, atol=1e-10 * np.abs(moved).max())


def test_the_centre_of_a_shifted_decoupled_arm_is_the_shift():
    for _ in range(DRAWS):
        r = RNG.uniform(-1.5, 1.5, 3)
        k = am.shift(block_diagonal(RNG), -r)  # decoupled at the point r from where k is given
        assert am.coupling_ratio(k) > 1e-3
        centre = am.compliance_centre(k)
        np.testing.assert_allclose(centre, r, rtol=0, atol=1e-9)
        at_centre = am.shift(k, centre)
        assert np.linalg.norm(at_centre[:3, 3:]) <= 1e-9 * np.linalg.norm(k)
        assert am.coupling_ratio(at_centre) <= 1e-9


def test_the_centre_is_a_least_squares_minimum():
    """For a coupled arm the closed form beats every nearby point and equals a general
    least-squares solve of the affine block."""
    for _ in range(DRAWS):
        k = spd(RNG)
        centre = am.compliance_centre(k)
        best = np.linalg.norm(am.shift(k, centre)[:3, 3:])
        for step in np.vstack([np.eye(3), -np.eye(3)]) * 1e-3:
            assert np.linalg.norm(am.shift(k, centre + step)[:3, 3:]) > best
        lstsq, *_ = np.linalg.lstsq(am.coupling_slope(k), -k[:3, 3:].ravel(), rcond=None)
        np.testing.assert_allclose(centre, lstsq, rtol=0, atol=1e-9 * np.abs(lstsq).max())


def test_the_coupling_ratio_does_not_depend_on_the_unit_of_length():
    k = spd(RNG)
    # in millimetres: N/mm (a thousandth), N mm/rad (a thousand times), N/rad unchanged
    k_mm = np.block([[k[:3, :3] * 1e-3, k[:3, 3:]], [k[3:, :3], k[3:, 3:] * 1e3]])
    assert am.coupling_ratio(k_mm) == pytest.approx(am.coupling_ratio(k), rel=1e-12)
    assert am.coupling_ratio(block_diagonal(RNG)) == 0.0


def test_shift_refuses_a_matrix_of_the_wrong_shape():
    with pytest.raises(ValueError, match="6 x 6"):
        am.shift(np.eye(3), np.zeros(3))


# -- the sign of T, pinned by the multibody arm ---------------------------------------------
WRIST, CENTRE = (read_geometry(MODEL_XML, arm_site=site) for site in ("wrist", "arm_centre"))


def matrices(g) -> tuple[np.ndarray, np.ndarray]:
    """J^-T K_q J^-1 and J^-T C_q J^-1 of the bundled arm at the geometry's arm site."""
    return np.reshape(g.arm_stiffness, (6, 6)), np.reshape(g.arm_damping, (6, 6))


def test_the_shift_is_the_multibody_arm_at_another_point():
    """The bundled arm's matrices at the wrist, shifted by r = arm_centre - wrist, are the same
    chain's matrices evaluated at arm_centre (rounding only), stiffness and damping alike. The
    other sign (-[r]x below the diagonal, Tᵀ K T) is off by a twentieth of the matrix: this
    pins the convention."""
    r = np.subtract(CENTRE.b1, WRIST.b1)  # b1 runs from one chaser centre of mass to each site
    assert np.linalg.norm(r) > 0.2
    for at_wrist, at_centre in zip(matrices(WRIST), matrices(CENTRE), strict=True):
        np.testing.assert_allclose(am.shift(at_wrist, r), at_centre, rtol=0,
                                   atol=1e-14 * np.abs(at_centre).max())
    k_wrist, k_centre = matrices(WRIST)[0], matrices(CENTRE)[0]
    other = np.eye(6)
    other[3:, :3] = -am.cross_matrix(r)
    assert np.abs(other.T @ k_wrist @ other - k_centre).max() > 0.05 * np.abs(k_centre).max()
    # the world point the reader evaluates at: the wrist, chaser + (0, 1.95, 0) in berthing.xml
    np.testing.assert_allclose(arm_matrices(MODEL_XML, np.array([0.0, 1.95, 0.0]))[0], k_wrist,
                               rtol=0, atol=1e-14 * np.abs(k_wrist).max())


def test_the_bundled_arm_centre_site_is_the_computed_centre():
    """berthing.xml's arm_centre (written to 0.1 mm: "0 -0.3908 0.0900" from the gripper) is the
    centre of compliance of the chain upper_arm -> gripper to that rounding, 5e-5 m, and the
    coupling ratio falls there from 0.345 (wrist) to 0.0851."""
    k_wrist = matrices(WRIST)[0]
    r = am.compliance_centre(k_wrist)
    assert np.abs(r - np.subtract(CENTRE.b1, WRIST.b1)).max() <= 5e-5
    assert am.coupling_ratio(k_wrist) == pytest.approx(0.345, abs=1e-3)
    assert am.coupling_ratio(am.shift(k_wrist, r)) == pytest.approx(0.0851, abs=1e-4)
    # the same centre from any starting point of the chain: the site itself
    np.testing.assert_allclose(np.subtract(CENTRE.b1, WRIST.b1) + am.compliance_centre(
        matrices(CENTRE)[0]), r, rtol=0, atol=1e-12)
