"""A multibody model's lumped-model numbers, as a user without the MJCF would type them.

``configs/foreign.toml`` is the foreign model's scenario written with explicit ``[masses]``,
``[geometry]``, ``[geometry.jaws]`` and ``[extended]`` K0/C0 instead of ``mjcf = ...``; this
module computes those numbers with MuJoCo from the compiled model at its written pose (the grasp
pose, jaws at rest), and a test holds the file to them. Run it to print the sections::

    python -m berthcli.multibody.explicit            # foreign.xml, FOREIGN's names

All vectors are in metres, world axes, from the lumped end-effector's centre of mass (the arm
subtree's, ``ee_root``); the arm acts at ``arm_site`` (default: the wrist).
"""

from __future__ import annotations

import sys
from typing import Any

import mujoco
import numpy as np

from berthcli.io.model_spec import FOREIGN, ModelSpec
from berthcli.multibody.compliance import arm_stiffness, posed
from berthcli.multibody.model import CLAMPS, TOWARDS_BAR


def _id(m: mujoco.MjModel, kind: mujoco.mjtObj, name: str) -> int:
    i = mujoco.mj_name2id(m, kind, name)
    if i < 0:
        raise KeyError(f"no {kind.name} named {name!r}")
    return int(i)


def lumped_numbers(spec: ModelSpec = FOREIGN, arm_site: str = "wrist_point") -> dict[str, Any]:
    """Masses, inertias, offsets, jaw layout and the arm's 6 x 6 K0, C0 at ``arm_site``."""
    m, d = posed(spec.mjcf)
    body = {n: _id(m, mujoco.mjtObj.mjOBJ_BODY, n)
            for n in (spec.chaser, spec.target, spec.ee_root, spec.rigid_root, *spec.jaws)}
    root = body[spec.ee_root]
    c3 = d.subtree_com[root].copy()
    chaser, target = body[spec.chaser], body[spec.target]

    def tensor(b: int) -> np.ndarray:
        rot = d.ximat[b].reshape(3, 3)
        return rot @ np.diag(m.body_inertia[b]) @ rot.T

    rigid = [b for b in range(m.nbody) if _below(m, b, body[spec.rigid_root])]
    inertia_ee = np.zeros((3, 3))
    for b in rigid:  # the part that turns with the gripper, about the ee's centre of mass
        r = d.xipos[b] - c3
        inertia_ee += tensor(b) + m.body_mass[b] * (r @ r * np.eye(3) - np.outer(r, r))
    arm = d.site_xpos[_id(m, mujoco.mjtObj.mjOBJ_SITE, arm_site)].copy()
    contact = d.site_xpos[_id(m, mujoco.mjtObj.mjOBJ_SITE, spec.grapple)].copy()
    k0, c0 = arm_stiffness(m, d, arm, spec)
    out: dict[str, Any] = {
        "masses": {"chaser": float(m.body_mass[chaser]), "target": float(m.body_mass[target]),
                   "ee": float(m.body_subtreemass[root])},
        "geometry": {
            "inertia_chaser": m.body_inertia[chaser].tolist(),
            "inertia_target": m.body_inertia[target].tolist(),
            "inertia_ee": np.diag(inertia_ee).tolist(),
            "b1": (arm - d.xipos[chaser]).tolist(),
            "a3": (arm - c3).tolist(),
            "r3": (contact - c3).tolist(),
            "r2": (contact - d.xipos[target]).tolist(),
            "ee_point": (d.xipos[body[spec.rigid_root]] - c3).tolist(),
        },
        "K0": k0.tolist(),
        "C0": c0.tolist(),
    }
    jaws: dict[str, Any] = {}
    shared = []
    for clamp, jaw, pad in zip(CLAMPS, spec.jaws, spec.pads, strict=True):
        b = body[jaw]
        jnt = int(m.body_jntadr[b])
        axis = d.xaxis[jnt].copy()
        g = _id(m, mujoco.mjtObj.mjOBJ_GEOM, pad)
        rel = d.geom_xpos[g] - d.xanchor[jnt]
        if np.cross(axis, rel)[0] * TOWARDS_BAR[clamp] < 0:  # a positive turn closes the jaw
            axis = -axis
        jaws[f"hinge_{clamp}"] = (d.xanchor[jnt] - c3).tolist()
        jaws[f"axis_{clamp}"] = axis.tolist()
        jaws[f"pad_{clamp}"] = (d.geom_xpos[g] - c3).tolist()
        jaws[f"com_{clamp}"] = (d.xipos[b] - c3).tolist()
        shared.append((float(m.geom_size[g, 0]), float(m.body_mass[b]),
                       float(axis @ tensor(b) @ axis), float(m.dof_damping[m.jnt_dofadr[jnt]])))
    if shared[0] != shared[1]:
        raise ValueError(f"the two jaws differ in pad radius, mass, inertia or damping: {shared}")
    jaws |= dict(zip(("pad_radius", "mass", "inertia", "damping"), shared[0], strict=True))
    out["jaws"] = jaws
    return out


def _below(m: mujoco.MjModel, b: int, root: int) -> bool:
    """Whether body ``b`` is ``root`` or hangs below it."""
    while b > 0:
        if b == root:
            return True
        b = int(m.body_parentid[b])
    return False


def _vec(v: list[float]) -> str:
    return "[" + ", ".join(repr(float(x)) for x in v) + "]"


def toml_sections(numbers: dict[str, Any]) -> str:
    """The [masses], [geometry], [geometry.jaws] and [extended] K0/C0 lines (full precision)."""
    g, j = numbers["geometry"], numbers["jaws"]
    lines = ["[masses]"] + [f"{k} = {v!r}" for k, v in numbers["masses"].items()]
    lines += ["", "[geometry]"] + [f"{k} = {_vec(v)}" for k, v in g.items()]
    lines += ["", "[geometry.jaws]"]
    lines += [f"{k} = {_vec(v) if isinstance(v, list) else repr(v)}" for k, v in j.items()]
    for name in ("K0", "C0"):
        lines += [f"{name} = ["] + [f"  {_vec(row)}," for row in numbers[name]] + ["]"]
    return "\n".join(lines) + "\n"


if __name__ == "__main__":  # pragma: no cover - the one-off that wrote configs/foreign.toml
    sys.stdout.write(toml_sections(lumped_numbers()))
