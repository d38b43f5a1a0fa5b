"""berth inspect's numbers (berthcli/inspection.py): the arm's matrices moved to another point
and its centre of compliance against the MJCF's own Jacobian, the jaws' levers by hand."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest

from berthcli.inspection import arm_summary, describe, jaw_summary, render
from berthcli.io.mjcf import arm_joints, arm_matrices, read_geometry
from berthcli.models.gripper import Jaw
from berthcli.models.params import CENTRE
from berthcli.multibody import MODEL_XML

WRIST = np.array([0.0, 1.95, 0.0])  # world, berthing.xml's wrist site


def block_ratio(k: np.ndarray) -> float:
    return np.linalg.norm(k[:3, 3:]) / math.sqrt(np.linalg.norm(k[:3, :3])
                                                 * np.linalg.norm(k[3:, 3:]))


def test_the_arm_at_the_centre_is_the_arms_matrix_at_that_point():
    """The matrices inspect shows at the centre of compliance (moved there from the wrist by
    models/arm_matrix) are the chain's own J^-T K_q J^-1 evaluated at that point."""
    s = arm_summary(read_geometry(MODEL_XML, arm_site="wrist"))
    shift = np.array(s["centre"]["shift"])
    k2, c2 = arm_matrices(MODEL_XML, WRIST + shift)
    for key, direct in (("K", k2), ("C", c2)):
        np.testing.assert_allclose(s["centre"][key], direct, rtol=0,
                                   atol=1e-9 * np.abs(direct).max())
    np.testing.assert_allclose(s["action_point"]["K"], arm_matrices(MODEL_XML, WRIST)[0],
                               rtol=0, atol=1e-9 * np.abs(k2).max())
    np.testing.assert_allclose(np.subtract(s["centre"]["position"], s["action_point"]["position"]),
                               shift, rtol=0, atol=1e-15)


def test_the_centre_of_compliance_is_mujocos_and_the_arm_centre_site():
    from berthcli.multibody import compliance

    s = arm_summary(read_geometry(MODEL_XML, arm_site="wrist"))
    centre = WRIST + np.array(s["centre"]["shift"])
    np.testing.assert_allclose(centre, compliance.compliance_centre(), rtol=0, atol=1e-6)
    # the site is written to 0.1 mm in berthing.xml
    assert np.abs(centre - compliance.site_position("arm_centre")).max() <= 1e-4
    at_centre = s["centre"]["coupling"]
    for step in np.vstack([np.eye(3), -np.eye(3)]) * 0.01:
        assert block_ratio(arm_matrices(MODEL_XML, centre + step)[0]) > at_centre


def test_coupling_is_the_block_norm_ratio():
    s = arm_summary(read_geometry(MODEL_XML, arm_site="wrist"))
    for at in ("action_point", "centre"):
        assert s[at]["coupling"] == pytest.approx(block_ratio(np.array(s[at]["K"])), rel=1e-12)
    diagonal = read_geometry(MODEL_XML, arm_site="wrist")
    diagonal = replace(diagonal, arm_stiffness=tuple(np.diag([1.0, 2, 3, 4, 5, 6]).ravel()))
    assert arm_summary(diagonal)["action_point"]["coupling"] == 0.0


def test_an_arm_at_its_centre_of_compliance_is_said_so():
    """arm_site = "centre" (the reserved CENTRE, not an MJCF site) reads as the centre of
    compliance in the text, and the centre is where the arm already acts."""
    geometry = read_geometry(MODEL_XML, arm_site=CENTRE)
    s = describe(geometry, geometry.masses, source={"kind": "mjcf", "path": "berthing.xml"})
    assert np.abs(s["arm"]["centre"]["shift"]).max() < 1e-9
    text = render(s)
    assert "the arm acts at its centre of compliance" in text
    assert "at the action point (its centre of compliance)" in text
    assert "site centre" not in text


def test_the_chain_is_the_six_hinges_from_upper_arm_to_gripper():
    joints = arm_joints(MODEL_XML)
    assert [j.name for j in joints] == ["shoulder_yaw", "shoulder_pitch", "elbow",
                                        "wrist_pitch", "wrist_yaw", "wrist_roll"]
    assert joints[-1].axis == (0.0, 1.0, 0.0) and joints[0].stiffness == 5e4


def test_the_bundled_jaws_levers_and_mode_frequency_by_hand():
    jaw = read_geometry(MODEL_XML).jaws[0]
    k = 3.3682e7
    s = jaw_summary(jaw, k)
    assert s["lever"] == pytest.approx(0.08, abs=1e-12)
    assert s["friction_lever"] == pytest.approx(0.0, abs=1e-15)  # the contact in the hinge plane
    i_h = 2.8333e-4 + 0.5 * 0.04**2  # I_c + m d^2 of berthing.xml's jaw_sx
    assert s["hinge_inertia"] == pytest.approx(i_h, rel=1e-12)
    assert s["mode_hz"] == pytest.approx(math.sqrt(k * 0.08**2 / i_h) / (2 * math.pi), rel=1e-12)
    assert s["pad_mass"] == pytest.approx(i_h / 0.08**2, rel=1e-12) and s["problem"] is None
    assert jaw_summary(jaw)["mode_hz"] is None


def test_a_contact_point_off_the_hinge_plane_has_a_friction_lever():
    jaw = Jaw(1.0, hinge=(0.0, 0.0, 0.0), axis=(0.0, 0.0, -1.0), pad=(0.003, 0.08, 0.0),
              pad_radius=0.0, com=(0.0, 0.04, 0.0), mass=0.5, inertia=1e-4)
    s = jaw_summary(jaw, 1e7)
    assert s["lever"] == pytest.approx(0.08) and s["friction_lever"] == pytest.approx(0.003)


def test_a_jaw_the_clamps_cannot_represent_is_shown_with_its_problem():
    jaw = Jaw(1.0, hinge=(0.0, 0.0, 0.0), axis=(1.0, 0.0, 0.0), pad=(0.0, 0.08, 0.0),
              pad_radius=0.0, com=(0.0, 0.04, 0.0), mass=0.5, inertia=1e-4)
    s = jaw_summary(jaw, 1e7)
    assert "does not move its pad along x" in s["problem"]
    assert s["lever"] is None and s["mode_hz"] is None
