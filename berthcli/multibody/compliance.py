"""The arm's Cartesian stiffness at the gripper and its centre of compliance (docs/models.md).

The extended LPM lumps the arm into diagonal translational and rotational spring-dampers acting
at one point of the end-effector. A serial arm's Cartesian stiffness K = J^-T K_q J^-1 (joint
stiffness K_q, Jacobian J of the gripper at that point, chaser held) has a translation-rotation
coupling block that depends on the point: at the wrist of the bundled arm it is as large as the
diagonal (x with the rotation about z, z with the rotation about x: 2.2e4 N/rad against
8.6e4 N/m and 2e4 N m/rad), which diagonal springs cannot represent. At the centre of
compliance, the point that minimises that coupling, it falls to 22 % (the translational block's
own y-z term, -3.7e4 N/m against 3.3e5 and 8.6e4, does not depend on the point). berthing.xml
carries that point as the site ``arm_centre``; the bundled scenarios let the arm act there
(``[geometry] arm_site``), and a test checks that the site is where this module puts it.
The arm is any hinge chain from body ``root`` down to ``tip`` (``[geometry] ee_root``,
``rigid_root``), walked in MuJoCo's body tree; the centre is that of
:func:`berthcli.models.arm_matrix.compliance_centre`, the one computation of it.

Needs the optional ``mujoco`` extra.
"""

from __future__ import annotations

from pathlib import Path

import mujoco
import numpy as np

from berthcli.errors import BerthError
from berthcli.models import arm_matrix
from berthcli.multibody import MODEL_XML

ROOT, TIP = "upper_arm", "gripper"  # the arm chain's ends: [geometry] ee_root, rigid_root


def posed(mjcf: Path = MODEL_XML) -> tuple[mujoco.MjModel, mujoco.MjData]:
    """The model at its written pose (every arm joint at springref 0: the grasp pose)."""
    m = mujoco.MjModel.from_xml_path(str(mjcf))
    d = mujoco.MjData(m)
    mujoco.mj_forward(m, d)
    return m, d


def _body(m: mujoco.MjModel, name: str) -> int:
    i = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, name)
    if i < 0:
        raise BerthError(f"the multibody model has no body named {name!r}")
    return i


def chain_joints(m: mujoco.MjModel, root: str = ROOT, tip: str = TIP) -> list[int]:
    """The hinge joints of the bodies from ``root`` down to ``tip`` (both included), as
    :func:`berthcli.multibody.geometry.arm_matrices` walks the XML."""
    body, top = _body(m, tip), _body(m, root)
    bodies = [body]
    while body != top:
        if body == 0:
            raise BerthError(f"the multibody model has no chain of bodies from {root!r} to {tip!r}")
        body = int(m.body_parentid[body])
        bodies.append(body)
    joints = [j for b in reversed(bodies)
              for j in range(m.body_jntadr[b], m.body_jntadr[b] + m.body_jntnum[b])
              if m.jnt_type[j] == mujoco.mjtJoint.mjJNT_HINGE]
    if len(joints) != 6:
        raise BerthError(f"the arm from {root!r} to {tip!r} has {len(joints)} hinge joints; a "
                         "6 x 6 Cartesian stiffness needs 6")
    return joints


def arm_stiffness(
    m: mujoco.MjModel, d: mujoco.MjData, point: np.ndarray, root: str = ROOT, tip: str = TIP,
) -> tuple[np.ndarray, np.ndarray]:
    """6 x 6 stiffness and damping of the arm at a world ``point`` rigid with body ``tip``,
    chaser held: K = J^-T K_q J^-1 on (translation, rotation), world axes, over the hinges of
    :func:`chain_joints`."""
    ids = chain_joints(m, root, tip)
    dofs = [int(m.jnt_dofadr[i]) for i in ids]
    jp = np.zeros((3, m.nv))
    jr = np.zeros((3, m.nv))
    mujoco.mj_jac(m, d, jp, jr, np.asarray(point, dtype=np.float64), _body(m, tip))
    j_inv = np.linalg.inv(np.vstack([jp[:, dofs], jr[:, dofs]]))
    k_q = np.diag([m.jnt_stiffness[i] for i in ids])
    c_q = np.diag([m.dof_damping[i] for i in dofs])
    return j_inv.T @ k_q @ j_inv, j_inv.T @ c_q @ j_inv


def coupling(m: mujoco.MjModel, d: mujoco.MjData, point: np.ndarray) -> np.ndarray:
    """The translation-rotation block K[:3, 3:] of :func:`arm_stiffness` at ``point``."""
    return arm_stiffness(m, d, point)[0][:3, 3:]


def compliance_centre(mjcf: Path = MODEL_XML, root: str = ROOT, tip: str = TIP) -> np.ndarray:
    """World point (rigid with ``tip``, at the grasp pose) of least translation-rotation
    coupling, in the Frobenius norm: the stiffness at the tip's centre of mass moved by
    :func:`berthcli.models.arm_matrix.compliance_centre` (the block is affine in the point: a
    linear least-squares problem, solved in closed form)."""
    m, d = posed(mjcf)
    origin = d.xipos[_body(m, tip)].copy()
    return origin + arm_matrix.compliance_centre(arm_stiffness(m, d, origin, root, tip)[0])


def site_position(name: str, mjcf: Path = MODEL_XML) -> np.ndarray:
    """World position of a site at the written pose."""
    m, d = posed(mjcf)
    return d.site_xpos[mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_SITE, name)].copy()
