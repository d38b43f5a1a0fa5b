"""multibody/compliance.py walks the arm chain in MuJoCo's body tree, not the bundled joint
names, and agrees with the XML-only reader (io/mjcf.py) and models/arm_matrix.py."""

from __future__ import annotations

import numpy as np
import pytest

pytest.importorskip(
    "mujoco", reason='MuJoCo is the optional extra "multibody": pip install -e ".[multibody]"'
)

from berthcli.errors import BerthError  # noqa: E402
from berthcli.io.mjcf import arm_matrices, centre_of_compliance  # noqa: E402
from berthcli.multibody import MODEL_XML, compliance  # noqa: E402


def test_mujocos_chain_is_the_xml_readers_chain():
    m, d = compliance.posed(MODEL_XML)
    names = [m.joint(j).name for j in compliance.hinge_chain(m, "upper_arm", "gripper")]
    assert names == ["shoulder_yaw", "shoulder_pitch", "elbow", "wrist_pitch", "wrist_yaw",
                     "wrist_roll"]
    centre = compliance.compliance_centre()
    np.testing.assert_allclose(centre, centre_of_compliance(MODEL_XML), rtol=0, atol=1e-12)
    for ours, xml in zip(compliance.arm_stiffness(m, d, centre), arm_matrices(MODEL_XML, centre),
                         strict=True):
        np.testing.assert_allclose(ours, xml, rtol=0, atol=1e-9 * np.abs(xml).max())


def test_a_chain_that_is_not_six_hinges_is_refused():
    m, _ = compliance.posed(MODEL_XML)
    with pytest.raises(BerthError, match="has 5 joints; a 6 x 6 Cartesian stiffness needs six"):
        compliance.hinge_chain(m, "upper_arm", "wrist")
    with pytest.raises(BerthError, match="body 'upper_arm' does not hang below 'gripper'"):
        compliance.hinge_chain(m, "gripper", "upper_arm")
    with pytest.raises(BerthError, match="no body named 'elbow_link'"):
        compliance.hinge_chain(m, "upper_arm", "elbow_link")
