"""The matrix arm without our MJCF: [extended] K0, C0 at the action point a user states, moved
to the centre of compliance (action_point), and [geometry] arm_site = "centre" for an MJCF
(docs/formats.md, docs/models.md "Where the arm acts")."""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np
import pytest

from berthcli.errors import BerthError
from berthcli.integrate.solvers import solve
from berthcli.io.config import load_scenario
from berthcli.io.mjcf import read_geometry
from berthcli.models import arm_matrix as am
from berthcli.models.params import CENTRE
from berthcli.multibody import MODEL_XML
from berthcli.simulation import setup

ROOT = Path(__file__).resolve().parents[2]
PAPER = ((ROOT / "configs/paper_1mms.toml").read_text()
         .replace('"../reference_data', f'"{ROOT}/reference_data')
         .replace('"calibrated', f'"{ROOT}/configs/calibrated'))
WRIST = read_geometry(MODEL_XML, arm_site="wrist")
K_WRIST = np.reshape(WRIST.arm_stiffness, (6, 6))
C_WRIST = np.reshape(WRIST.arm_damping, (6, 6))
MATRIX_BOUNDS = "K_scale = [1.0e-3, 1.0e3]\nC_scale = [1.0e-3, 1.0e3]\n"


def toml_matrix(m: np.ndarray) -> str:
    return "[" + ", ".join("[" + ", ".join(repr(float(x)) for x in row) + "]" for row in m) + "]"


def explicit(k0: str | None = None, c0: str | None = None, extra: str = "",
             geometry: str | None = None) -> str:
    """paper_1mms.toml with the MJCF's geometry typed out (the arm at the wrist) and a matrix
    arm given there."""
    if geometry is None:
        geometry = "[geometry]\n" + "".join(
            f"{k} = {list(getattr(WRIST, k))}\n"
            for k in ("inertia_chaser", "inertia_target", "inertia_ee", "b1", "a3", "r3", "r2"))
    lines = ['arm = "matrix"']
    if k0 is not None:
        lines.append(f"K0 = {k0}")
    if c0 is not None:
        lines.append(f"C0 = {c0}")
    head = PAPER[:PAPER.index("[geometry]")] + geometry + "\n"
    ext = PAPER[PAPER.index("[extended]"):]
    ext = ext.replace("[extended]", "[extended]\n" + "\n".join(lines) + "\n" + extra, 1)
    return head + ext.replace("[extended.bounds]", "[extended.bounds]\n" + MATRIX_BOUNDS, 1)


def load(tmp_path: Path, text: str):
    path = tmp_path / "s.toml"
    path.write_text(text)
    return load_scenario(path)


def test_a_matrix_given_at_the_wrist_is_the_mjcf_arm_at_its_centre(tmp_path):
    """A user without the MJCF types its geometry and the arm's matrices at the wrist; berth
    moves the arm to the centre of compliance: the same a3, b1 and matrices as the MJCF read
    with arm_site = "centre", and the same run."""
    user = load(tmp_path, explicit(toml_matrix(K_WRIST), toml_matrix(C_WRIST)))
    mjcf = load(tmp_path, PAPER.replace('arm_site = "arm_centre"', f'arm_site = "{CENTRE}"')
                .replace("[extended]", '[extended]\narm = "matrix"', 1)
                .replace("[extended.bounds]", "[extended.bounds]\n" + MATRIX_BOUNDS, 1))
    assert user.geometry.arm_site == mjcf.geometry.arm_site == CENTRE
    for key in ("a3", "b1"):
        np.testing.assert_allclose(getattr(user.geometry, key), getattr(mjcf.geometry, key),
                                   rtol=0, atol=1e-12)
    moved = np.subtract(user.geometry.a3, WRIST.a3)
    assert np.linalg.norm(moved) > 0.25  # the centre is 0.28 m from the wrist
    for key in ("arm_stiffness", "arm_damping"):
        a, b = (np.asarray(getattr(s.geometry, key)) for s in (user, mjcf))
        np.testing.assert_allclose(a, b, rtol=0, atol=1e-11 * np.abs(b).max())
    k = np.reshape(user.geometry.arm_stiffness, (6, 6))
    assert am.coupling_ratio(k) == pytest.approx(0.0851, abs=1e-4)
    runs = [setup(s, model="extended") for s in (user, mjcf)]
    ys = [solve(r.problem, "kernel", rtol=1e-10, atol=1e-14).y for r in runs]
    assert ys[0].shape == ys[1].shape
    scale = np.abs(ys[1][:, :18]).max()
    np.testing.assert_allclose(ys[0][:, :18], ys[1][:, :18], rtol=0, atol=1e-9 * scale)


def test_action_point_given_keeps_the_point_and_the_matrices(tmp_path):
    user = load(tmp_path, explicit(toml_matrix(K_WRIST), toml_matrix(C_WRIST),
                                   'action_point = "given"\n'))
    assert user.geometry.a3 == WRIST.a3 and user.geometry.b1 == WRIST.b1
    assert user.geometry.arm_site == ""
    np.testing.assert_allclose(user.geometry.arm_stiffness, WRIST.arm_stiffness, rtol=1e-15,
                               atol=0)
    np.testing.assert_allclose(user.geometry.arm_damping, WRIST.arm_damping, rtol=1e-15, atol=0)


def test_a_diagonal_arm_moves_to_the_centre_with_the_matrices(tmp_path):
    """K0, C0 with the diagonal arm: the point still moves (the diagonal arm acts at the centre,
    as the bundled scenarios' does at arm_centre) and a parameter file may pick the matrix."""
    text = (explicit(toml_matrix(K_WRIST), toml_matrix(C_WRIST))
            .replace('arm = "matrix"\n', "").replace(MATRIX_BOUNDS, ""))
    user = load(tmp_path, text)
    assert not user.extended.arm.matrix and user.geometry.arm_site == CENTRE
    np.testing.assert_allclose(np.subtract(user.geometry.a3, WRIST.a3),
                               am.compliance_centre(K_WRIST), rtol=0, atol=1e-15)


SYMMETRIC_BAD = K_WRIST.copy()
SYMMETRIC_BAD[0, 4] += 1e-6 * np.abs(K_WRIST).max()
INDEFINITE = K_WRIST.copy()
INDEFINITE[2, 2] = -1.0
NEGATIVE_C = -np.eye(6)
GOOD_K, GOOD_C = toml_matrix(K_WRIST), toml_matrix(C_WRIST)


@pytest.mark.parametrize(("k0", "c0", "extra", "key", "fragment"), [
    ("[[1.0, 2.0], [2.0, 1.0]]", GOOD_C, "", "K0", "must be a 6 x 6 matrix"),
    (GOOD_K, "[" + ", ".join(["[1.0, 0.0, 0.0, 0.0, 0.0]"] * 6) + "]", "", "C0",
     "must be a 6 x 6 matrix"),
    (GOOD_K.replace("[[", "[[1.0, ", 1), GOOD_C, "", "K0",  # a row of 7
     "must be a 6 x 6 matrix"),
    (toml_matrix(SYMMETRIC_BAD), GOOD_C, "", "K0", "must be symmetric (to 1e-09 relative): "
     "K0[0][4]"),
    (toml_matrix(INDEFINITE), GOOD_C, "", "K0", "must be positive definite"),
    (toml_matrix(np.zeros((6, 6))), GOOD_C, "", "K0", "must be positive definite"),
    (GOOD_K, toml_matrix(NEGATIVE_C), "", "C0", "must be positive semi-definite"),
    (GOOD_K, None, "", "C0", "required key is missing"),
    (None, GOOD_C, "", "K0", "required key is missing"),
    (GOOD_K, GOOD_C, 'action_point = "wrist"\n', "action_point", "must be one of given, centre"),
])
def test_bad_matrices_name_file_section_and_key(tmp_path, k0, c0, extra, key, fragment):
    with pytest.raises(BerthError) as err:
        load(tmp_path, explicit(k0, c0, extra))
    message = str(err.value)
    assert "\n" not in message
    assert message.startswith(f"{tmp_path / 's.toml'}: [extended] {key}"), message
    assert fragment in message, message


def test_a_non_number_entry_is_named(tmp_path):
    bad = K_WRIST.tolist()
    text = explicit(toml_matrix(K_WRIST).replace(repr(float(bad[3][1])), '"x"', 1), GOOD_C)
    with pytest.raises(BerthError, match=re.escape("[extended] K0[1][3]: must be a number")):
        load(tmp_path, text)


def test_a_zero_damping_prior_is_allowed(tmp_path):
    user = load(tmp_path, explicit(GOOD_K, toml_matrix(np.zeros((6, 6)))))
    assert not any(user.geometry.arm_damping)


def test_matrices_and_action_point_are_refused_where_they_mean_nothing(tmp_path):
    with pytest.raises(BerthError, match=r"\[extended\] K0: needs explicit \[geometry\]"):
        load(tmp_path, explicit(GOOD_K, GOOD_C, geometry='[geometry]\nmjcf = "bundled"\n'))
    text = PAPER.replace("[extended]", '[extended]\naction_point = "centre"', 1)
    with pytest.raises(BerthError, match=r"\[extended\] action_point: needs K0 and C0"):
        load(tmp_path, text)


def test_arm_site_centre_is_the_bundled_arm_centre_to_its_rounding():
    """The computed centre of the MJCF's chain is the site arm_centre (written to 0.1 mm) to
    5e-5 m, and the matrices there agree to that shift."""
    site = read_geometry(MODEL_XML, arm_site="arm_centre")
    centre = read_geometry(MODEL_XML, arm_site=CENTRE)
    offset = np.subtract(centre.a3, site.a3)
    np.testing.assert_array_equal(offset, np.subtract(centre.b1, site.b1))
    assert 1e-6 < np.abs(offset).max() <= 5e-5
    k_site = np.reshape(site.arm_stiffness, (6, 6))
    np.testing.assert_allclose(centre.arm_stiffness, am.shift(k_site, offset).ravel(), rtol=0,
                               atol=1e-12 * np.abs(k_site).max())


def test_arm_site_centre_needs_a_six_hinge_chain(tmp_path):
    text = PAPER.replace('arm_site = "arm_centre"', 'arm_site = "centre"\nrigid_root = "wrist"')
    with pytest.raises(BerthError, match=r"\[geometry\] mjcf: .* has 5 hinge joints"):
        load(tmp_path, text)


def test_a_bad_matrix_is_a_one_line_user_error(run_cli, tmp_path):
    from tests.conftest import assert_user_error

    path = tmp_path / "s.toml"
    path.write_text(explicit(toml_matrix(INDEFINITE), GOOD_C))
    res = run_cli("simulate", "--scenario", path, "--out", tmp_path / "o.csv")
    assert_user_error(res, str(path), "[extended] K0", "positive definite")
