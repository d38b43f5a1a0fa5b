"""The extended LPM's geometry read from an MJCF file (DESIGN §14), without MuJoCo.

Masses, centres of mass and inertias of the three lumped bodies and the two action points (the
arm's, a site rigid with the gripper: the wrist of DESIGN §14 by default, the arm's centre of
compliance in the bundled scenarios; the contact point, where the clamps act) come from the
multibody model itself, so the numbers are never typed twice. The reader handles the subset of
MJCF that berthing.xml uses: nested bodies placed by ``pos`` only (no rotations), ``inertial`` with
``pos``, ``mass`` and ``diaginertia``, and named sites. The end-effector's mass and centre of
mass are those of the whole subtree of the arm's root body (arm links, gripper and jaws), as in
the traces. Its rotational inertia is that of the part that turns rigidly with the gripper (the
gripper's subtree: housing and jaws; the light arm links have joints of their own and mostly
translate), taken about the end-effector's centre of mass by the parallel-axis theorem; the
model uses its diagonal (berthing.xml: (0.0715, 0.0326, 0.0698) kg m^2, largest off-diagonal
term 0.0059).
"""

from __future__ import annotations

import xml.etree.ElementTree as ET
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from berthcli.core.params import Geometry
from berthcli.errors import BerthError, require_file


def _vec(text: str | None, where: str, n: int = 3) -> np.ndarray:
    if text is None:
        return np.zeros(n)
    try:
        values = np.array([float(v) for v in text.split()])
    except ValueError:
        raise BerthError(f"{where}: not {n} numbers: {text!r}") from None
    if values.size != n:
        raise BerthError(f"{where}: expected {n} numbers, got {text!r}")
    return values


@dataclass
class _Body:
    name: str
    origin: np.ndarray  # world position of the body frame
    mass: float
    com: np.ndarray  # world position of the centre of mass
    inertia: np.ndarray  # diagonal about its own COM
    children: list[_Body]
    sites: dict[str, np.ndarray]


def _read_body(elem: ET.Element, parent_origin: np.ndarray, path: Path) -> _Body:
    name = elem.get("name", "")
    where = f"{path}: body {name or '?'}"
    for attr in ("quat", "euler", "axisangle", "xyaxes", "zaxis"):
        if elem.get(attr) is not None:
            raise BerthError(f"{where}: rotated bodies ({attr}) are not supported by the reader")
    origin = parent_origin + _vec(elem.get("pos"), where)
    inertial = elem.find("inertial")
    mass, com, inertia = 0.0, origin.copy(), np.zeros(3)
    if inertial is not None:
        mass = float(inertial.get("mass", "0"))
        com = origin + _vec(inertial.get("pos"), f"{where} inertial")
        inertia = _vec(inertial.get("diaginertia"), f"{where} inertial diaginertia")
    sites = {s.get("name", ""): origin + _vec(s.get("pos"), f"{where} site") for s in
             elem.findall("site")}
    children = [_read_body(child, origin, path) for child in elem.findall("body")]
    return _Body(name, origin, mass, com, inertia, children, sites)


def _walk(body: _Body):
    yield body
    for child in body.children:
        yield from _walk(child)


def _subtree(body: _Body) -> tuple[float, np.ndarray, np.ndarray]:
    """Mass, COM and the inertia tensor about that COM of a body's subtree."""
    parts = list(_walk(body))
    mass = sum(b.mass for b in parts)
    com = sum(b.mass * b.com for b in parts) / mass
    tensor = np.zeros((3, 3))
    for b in parts:
        d = b.com - com
        tensor += np.diag(b.inertia) + b.mass * (d @ d * np.eye(3) - np.outer(d, d))
    return mass, com, tensor


def read_geometry(
    mjcf: Path,
    chaser: str = "chaser",
    target: str = "target",
    ee_root: str = "upper_arm",
    rigid_root: str = "gripper",
    arm_site: str = "wrist",
    contact_site: str = "grapple_point",
) -> Geometry:
    """Geometry of DESIGN §14 from the MJCF's grasp pose (the pose its bodies are written in)."""
    mjcf = Path(mjcf)
    require_file(mjcf)
    try:
        world = ET.parse(mjcf).getroot().find("worldbody")
    except ET.ParseError as exc:
        raise BerthError(f"{mjcf}: not valid XML: {exc}") from None
    if world is None:
        raise BerthError(f"{mjcf}: no <worldbody>")
    bodies = [_read_body(b, np.zeros(3), mjcf) for b in world.findall("body")]
    by_name = {b.name: b for top in bodies for b in _walk(top)}
    sites = {name: pos for b in by_name.values() for name, pos in b.sites.items()}
    for kind, name, table in (("body", chaser, by_name), ("body", target, by_name),
                              ("body", ee_root, by_name), ("body", rigid_root, by_name),
                              ("site", arm_site, sites),
                              ("site", contact_site, sites)):
        if name not in table:
            raise BerthError(f"{mjcf}: no {kind} named {name!r}")
    c1, t2 = by_name[chaser], by_name[target]
    m3, c3, _ = _subtree(by_name[ee_root])
    mr, cr, tensor_r = _subtree(by_name[rigid_root])
    d = cr - c3
    tensor3 = tensor_r + mr * (d @ d * np.eye(3) - np.outer(d, d))
    arm, contact = sites[arm_site], sites[contact_site]

    def t(v: np.ndarray) -> tuple[float, float, float]:
        return tuple(float(x) for x in v)

    return Geometry(
        masses=(c1.mass, t2.mass, float(m3)),
        inertia_chaser=t(c1.inertia),
        inertia_target=t(t2.inertia),
        inertia_ee=t(np.diag(tensor3)),
        b1=t(arm - c1.com),
        a3=t(arm - c3),
        r3=t(contact - c3),
        r2=t(contact - t2.com),
        source=str(mjcf),
    )
