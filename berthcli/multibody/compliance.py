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
from berthcli.io.model_spec import BUNDLED, ModelSpec
from berthcli.models import arm_matrix
from berthcli.multibody import MODEL_XML


def posed(mjcf: Path = MODEL_XML) -> tuple[mujoco.MjModel, mujoco.MjData]:
    """The model at its written pose (every arm joint at springref 0: the grasp pose)."""
    m = mujoco.MjModel.from_xml_path(str(mjcf))
    d = mujoco.MjData(m)
    mujoco.mj_forward(m, d)
    return m, d


def hinge_chain(m: mujoco.MjModel, root: str, tip: str) -> list[int]:
    """The hinge joints of the bodies from ``root`` down to ``tip`` (root first), found by
    walking the tree up from ``tip``; the chain must be six hinges."""
    ids = [mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, n) for n in (root, tip)]
    for name, i in zip((root, tip), ids, strict=True):
        if i < 0:
            raise BerthError(f"no body named {name!r}")
    chain = [ids[1]]
    while chain[-1] != ids[0]:
        if chain[-1] == 0:
            raise BerthError(f"body {tip!r} does not hang below {root!r}")
        chain.append(int(m.body_parentid[chain[-1]]))
    joints = [int(m.body_jntadr[b]) + i for b in reversed(chain)
              for i in range(int(m.body_jntnum[b]))]
    if len(joints) != 6 or any(m.jnt_type[j] != mujoco.mjtJoint.mjJNT_HINGE for j in joints):
        raise BerthError(f"the arm from {root!r} to {tip!r} has {len(joints)} joints; a 6 x 6 "
                         "Cartesian stiffness needs six hinges")
    return joints


def arm_stiffness(
    m: mujoco.MjModel, d: mujoco.MjData, point: np.ndarray, spec: ModelSpec = BUNDLED,
) -> tuple[np.ndarray, np.ndarray]:
    """6 x 6 stiffness and damping of the arm at a world ``point`` rigid with the gripper
    (``spec.rigid_root``), chaser held: K = J^-T K_q J^-1 on (translation, rotation), world
    axes, over the hinge chain from ``spec.ee_root``."""
    ids = hinge_chain(m, spec.ee_root, spec.rigid_root)
    dofs = [int(m.jnt_dofadr[i]) for i in ids]
    jp = np.zeros((3, m.nv))
    jr = np.zeros((3, m.nv))
    mujoco.mj_jac(m, d, jp, jr, np.asarray(point, dtype=np.float64),
                  mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, spec.rigid_root))
    j_inv = np.linalg.inv(np.vstack([jp[:, dofs], jr[:, dofs]]))
    k_q = np.diag([m.jnt_stiffness[i] for i in ids])
    c_q = np.diag([m.dof_damping[i] for i in dofs])
    return j_inv.T @ k_q @ j_inv, j_inv.T @ c_q @ j_inv


def coupling(m: mujoco.MjModel, d: mujoco.MjData, point: np.ndarray,
             spec: ModelSpec = BUNDLED) -> np.ndarray:
    """The translation-rotation block K[:3, 3:] of :func:`arm_stiffness` at ``point``."""
    return arm_stiffness(m, d, point, spec)[0][:3, 3:]


def compliance_centre(spec: ModelSpec = BUNDLED) -> np.ndarray:
    """World point (rigid with the gripper, at the grasp pose) of least translation-rotation
    coupling, in the Frobenius norm: the stiffness at the gripper's centre of mass moved by
    :func:`berthcli.models.arm_matrix.compliance_centre` (the block is affine in the point: a
    linear least-squares problem, solved in closed form)."""
    m, d = posed(spec.mjcf)
    origin = d.xipos[mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, spec.rigid_root)].copy()
    return origin + arm_matrix.compliance_centre(arm_stiffness(m, d, origin, spec)[0])


def site_position(name: str, mjcf: Path = MODEL_XML) -> np.ndarray:
    """World position of a site at the written pose."""
    m, d = posed(mjcf)
    return d.site_xpos[mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_SITE, name)].copy()
