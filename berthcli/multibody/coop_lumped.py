"""The cooperative scene's lumped-model numbers: what ``configs/coop.toml`` states per servicer.

Computed with MuJoCo from ``coop.xml`` at its written pose (every arm joint at its spring's rest,
the grasp pose), as :mod:`berthcli.multibody.explicit` does for the foreign model; a test holds
the shipped scenario to them. Run it to print the sections::

    python -m berthcli.multibody.coop_lumped

Per servicer s: the servicer body and the lumped end-effector (the arm subtree ``s_upper_arm``:
its mass, and the inertia of the part that turns with the gripper about its centre of mass), the
arm's action point (the wrist-roll hinge's anchor) from both centres of mass (b1, a3), the
grasp point (site ``s_grapple_point``) from the ee's and the target's centres of mass (r3, r2),
the grasp's frame (the clamp normal from the sx pad's side to the dx pad's, then y and z turned
with it), and the multibody arm's 6 x 6 stiffness and damping at the action point,
K0 = J^-T K_q J^-1 (:func:`berthcli.multibody.compliance.arm_stiffness`); and the arm's six
hinges (point from the ee's centre of mass, unit axis, chaser side first) and its links (the
bodies with mass between the two: mass, centre of mass from the ee's, the diagonal of the
inertia in world axes, the hinges that move it), for the links as bodies (docs/models.md,
"Links model"); and its two jaws (sx, dx) in the grasp's frame, points from the ee's centre of
mass, for the free-running grasp (docs/models.md, "Jaws of any layout": closing, hinge point,
unit axis that closes it, pad centre and radius, centre of mass, mass, inertia about the axis,
hinge damping).
"""

from __future__ import annotations

import sys
from typing import Any

import mujoco
import numpy as np

from berthcli.io.coop_config import SERVICERS
from berthcli.io.model_spec import ModelSpec
from berthcli.multibody.compliance import arm_stiffness, hinge_chain, posed
from berthcli.multibody.coop import COOP_XML, TARGET
from berthcli.multibody.explicit import _below, _id, _vec


def _spec(s: str) -> ModelSpec:
    """Servicer s's names in coop.xml, as a model description (for the arm's hinge chain)."""
    return ModelSpec(COOP_XML, f"{s}_chaser", TARGET, f"{s}_upper_arm", f"{s}_gripper",
                     (f"{s}_jaw_sx", f"{s}_jaw_dx"), (f"{s}_pad_sx", f"{s}_pad_dx"),
                     (f"{s}_clamp_sx", f"{s}_clamp_dx"),
                     (f"{s}_jaw_sx_motor", f"{s}_jaw_dx_motor"), f"{s}_bar",
                     f"{s}_grapple_point", name="coop")


def lumped_numbers() -> dict[str, Any]:
    """The target's mass and inertia, and per servicer its numbers (module docstring)."""
    m, d = posed(COOP_XML)
    body = lambda name: _id(m, mujoco.mjtObj.mjOBJ_BODY, name)  # noqa: E731

    def tensor(b: int) -> np.ndarray:
        rot = d.ximat[b].reshape(3, 3)
        return rot @ np.diag(m.body_inertia[b]) @ rot.T

    target = body(TARGET)
    out: dict[str, Any] = {"target": {"mass": float(m.body_mass[target]),
                                      "inertia": np.diag(tensor(target)).tolist()}}
    for s in SERVICERS:
        spec = _spec(s)
        chaser, root = body(spec.chaser), body(spec.ee_root)
        c3 = d.subtree_com[root].copy()
        inertia_ee = np.zeros((3, 3))
        for b in range(m.nbody):
            if _below(m, b, body(spec.rigid_root)):
                r = d.xipos[b] - c3
                inertia_ee += tensor(b) + m.body_mass[b] * (r @ r * np.eye(3) - np.outer(r, r))
        arm = d.xanchor[_id(m, mujoco.mjtObj.mjOBJ_JOINT, f"{s}_wrist_roll")].copy()
        grasp = d.site_xpos[_id(m, mujoco.mjtObj.mjOBJ_SITE, spec.grapple)].copy()
        pads = [d.geom_xpos[_id(m, mujoco.mjtObj.mjOBJ_GEOM, p)] for p in spec.pads]
        normal = pads[1] - pads[0]
        normal = np.round(normal / np.linalg.norm(normal), 12)
        turn = np.diag([normal[0], normal[0], 1.0])  # a half turn about z when the normal is -x
        k0, c0 = arm_stiffness(m, d, arm, spec)
        out[s] = {
            "mass": float(m.body_mass[chaser]),
            "inertia": np.diag(tensor(chaser)).tolist(),
            "ee_mass": float(m.body_subtreemass[root]),
            "ee_inertia": np.diag(inertia_ee).tolist(),
            "b1": (arm - d.xipos[chaser]).tolist(),
            "a3": (arm - c3).tolist(),
            "r3": (grasp - c3).tolist(),
            "r2": (grasp - d.xipos[target]).tolist(),
            "axes": turn.tolist(),
            "K0": k0.tolist(),
            "C0": c0.tolist(),
            **_links(m, d, spec, c3, tensor),
            "jaws": _jaws(m, d, spec, c3, turn, tensor),
        }
    return out


def _jaws(m: mujoco.MjModel, d: mujoco.MjData, spec: ModelSpec, c3: np.ndarray,
          turn: np.ndarray, tensor) -> list[list[float]]:
    """Rows (sx, dx): closing, hinge (3), axis (3), pad (3), pad radius, centre of mass (3),
    mass, inertia about the axis, damping; turned to the grasp's frame, points from c3; the
    axis's sign the one whose positive turn closes the jaw (gripper.Jaw.lever > 0)."""
    from berthcli.models.gripper import Jaw

    rows = []
    for closing, jaw, pad in zip((1.0, -1.0), spec.jaws, spec.pads, strict=True):
        b = _id(m, mujoco.mjtObj.mjOBJ_BODY, jaw)
        j, g = int(m.body_jntadr[b]), _id(m, mujoco.mjtObj.mjOBJ_GEOM, pad)
        axis = turn @ d.xaxis[j]
        fields = {"hinge": turn @ (d.xanchor[j] - c3), "pad": turn @ (d.geom_xpos[g] - c3),
                  "com": turn @ (d.xipos[b] - c3)}
        inertia = float(d.xaxis[j] @ tensor(b) @ d.xaxis[j])
        made = Jaw(closing, axis=tuple(axis), pad_radius=float(m.geom_size[g, 0]),
                   mass=float(m.body_mass[b]), inertia=inertia,
                   damping=float(m.dof_damping[m.jnt_dofadr[j]]),
                   **{k: tuple(v) for k, v in fields.items()})
        if made.lever < 0.0:
            axis = -axis
        rows.append([closing, *fields["hinge"], *axis, *fields["pad"], made.pad_radius,
                     *fields["com"], made.mass, made.inertia, made.damping])
    return np.array(rows).tolist()


def _links(m: mujoco.MjModel, d: mujoco.MjData, spec: ModelSpec, c3: np.ndarray,
           tensor) -> dict[str, list]:
    """The arm's hinges (rows: point from c3, axis) and links (rows: mass, centre of mass from
    c3, inertia diagonal, how many hinges move it) between ``ee_root`` and ``rigid_root``."""
    body = lambda name: _id(m, mujoco.mjtObj.mjOBJ_BODY, name)  # noqa: E731
    ids = hinge_chain(m, spec.ee_root, spec.rigid_root)
    hinges = [[*(d.xanchor[j] - c3), *d.xaxis[j]] for j in ids]
    links = []
    for b in range(m.nbody):
        if (_below(m, b, body(spec.ee_root)) and not _below(m, b, body(spec.rigid_root))
                and m.body_mass[b] > 0.0):
            moved = sum(_below(m, b, int(m.jnt_bodyid[j])) for j in ids)
            links.append([float(m.body_mass[b]), *(d.xipos[b] - c3), *np.diag(tensor(b)),
                          float(moved)])
    return {"hinges": np.array(hinges).tolist(), "links": np.array(links).tolist()}


def toml_sections(numbers: dict[str, Any]) -> str:
    """[target] and [servicers.<s>] of configs/coop.toml (full precision)."""
    t = numbers["target"]
    lines = ["[target]", f"mass = {t['mass']!r}", f"inertia = {_vec(t['inertia'])}"]
    for s in SERVICERS:
        lines += ["", f"[servicers.{s}]", f'grasp = "{s}"']
        for key, value in numbers[s].items():
            if key in ("axes", "K0", "C0", "hinges", "links", "jaws"):
                lines += [f"{key} = ["] + [f"  {_vec(row)}," for row in value] + ["]"]
            else:
                lines.append(f"{key} = {_vec(value) if isinstance(value, list) else repr(value)}")
    return "\n".join(lines) + "\n"


if __name__ == "__main__":  # pragma: no cover - the one-off that wrote configs/coop.toml
    sys.stdout.write(toml_sections(lumped_numbers()))
