"""The extended LPM's geometry read from an MJCF file (docs/models.md), without MuJoCo.

Masses, centres of mass and inertias of the three lumped bodies and the two action points (the
arm's, a site rigid with the gripper: the wrist of docs/models.md by default, the arm's centre of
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
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

from berthcli.errors import BerthError, require_file
from berthcli.models import arm_matrix
from berthcli.models.gripper import Jaw
from berthcli.models.params import CENTRE, ArmLink, Geometry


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
    element: ET.Element | None = None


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
    return _Body(name, origin, mass, com, inertia, children, sites, elem)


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


def _read_jaw(body: _Body, pad: str, closing: float, ee_com: np.ndarray, mjcf: Path) -> Jaw:
    """A jaw from its body: one hinge joint (any axis but x; its sign chosen so that a positive
    turn closes the jaw) and a sphere geom ``pad``; points from the end-effector's centre of
    mass (docs/models.md, "Jaws of any layout")."""
    where = f"{mjcf}: jaw body {body.name}"
    joints = [j for j in body.element.findall("joint") if j.get("type", "hinge") == "hinge"]
    geoms = [g for g in body.element.findall("geom") if g.get("name") == pad]
    if len(joints) != 1 or len(geoms) != 1 or geoms[0].get("type") != "sphere":
        raise BerthError(f"{where}: needs one hinge joint and a sphere geom named {pad!r}")
    joint, geom = joints[0], geoms[0]
    axis = _vec(joint.get("axis", "0 0 1"), where)
    if not np.linalg.norm(axis) > 0.0:
        raise BerthError(f"{where}: its hinge axis is zero")
    axis = axis / np.linalg.norm(axis)
    i_c = float(axis @ (body.inertia * axis))  # diagonal inertia of an unrotated body
    jaw = Jaw(closing=closing, hinge=_t(body.origin + _vec(joint.get("pos"), where) - ee_com),
              axis=_t(axis), pad=_t(body.origin + _vec(geom.get("pos"), where) - ee_com),
              pad_radius=float(geom.get("size", "0").split()[0]),
              com=_t(body.com - ee_com), mass=float(body.mass), inertia=i_c,
              damping=float(joint.get("damping", "0")))
    if jaw.problem() is None or jaw.lever >= 0.0:
        problem = jaw.problem()
    else:  # the MJCF's axis turns the other way: a positive turn about its opposite closes
        jaw = replace(jaw, axis=_t(-axis))
        problem = jaw.problem()
    if problem is not None:
        raise BerthError(f"{where}: the free-running clamps cannot represent it: {problem}")
    return jaw


def _t(v: np.ndarray) -> tuple[float, float, float]:
    return tuple(float(x) for x in v)  # type: ignore[return-value]


def read_geometry(
    mjcf: Path,
    chaser: str = "chaser",
    target: str = "target",
    ee_root: str = "upper_arm",
    rigid_root: str = "gripper",
    arm_site: str = "wrist",
    contact_site: str = "grapple_point",
    jaws: tuple[str, str] = ("jaw_sx", "jaw_dx"),
    pads: tuple[str, str] = ("pad_sx", "pad_dx"),
    ee_body: str | None = None,
    links: bool = False,
) -> Geometry:
    """The extended model's geometry from the MJCF's grasp pose (the pose its bodies are written
    in), and the jaws (sx closes along +x, dx along -x) when the model has bodies named ``jaws``.
    ``arm_site = "centre"`` (reserved: it wins over a site of that name) puts the arm's action
    point at the centre of compliance of the hinge chain ``ee_root`` -> ``rigid_root``.
    ``ee_body``: the body whose centre of mass the trace's ee channels record (None: the whole
    end-effector's, the subtree of ``ee_root``). ``links``: the arm's links as bodies of their
    own, with the hinges (:func:`arm_links`; the arm must be six hinges)."""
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
                              ("site", contact_site, sites),
                              *((("site", arm_site, sites),) if arm_site != CENTRE else ())):
        if name not in table:
            raise BerthError(f"{mjcf}: no {kind} named {name!r}")
    if ee_body is not None and ee_body not in by_name:
        raise BerthError(f"{mjcf}: no body named {ee_body!r} (ee_point)")
    c1, t2 = by_name[chaser], by_name[target]
    m3, c3, _ = _subtree(by_name[ee_root])
    mr, cr, tensor_r = _subtree(by_name[rigid_root])
    d = cr - c3
    tensor3 = tensor_r + mr * (d @ d * np.eye(3) - np.outer(d, d))
    contact = sites[contact_site]
    arm = (centre_of_compliance(mjcf, ee_root, rigid_root) if arm_site == CENTRE
           else sites[arm_site])

    t = _t
    jaw_geometry = None
    if all(name in by_name for name in jaws):
        jaw_geometry = tuple(_read_jaw(by_name[name], pad, closing, c3, mjcf)
                             for name, pad, closing in zip(jaws, pads, (1.0, -1.0), strict=True))
    try:  # the matrix arm's prior, when the arm is a chain of six hinges
        stiffness, damping = (tuple(float(v) for v in m.ravel())
                              for m in arm_matrices(mjcf, arm, ee_root, rigid_root))
    except BerthError:
        stiffness = damping = None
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
        jaws=jaw_geometry,
        arm_site=arm_site,
        arm_stiffness=stiffness,
        arm_damping=damping,
        ee_point=None if ee_body is None else t(by_name[ee_body].com - c3),
        **(dict(zip(("hinges", "links"), arm_links(mjcf, c3, ee_root, rigid_root), strict=True))
           if links else {}),
    )


@dataclass(frozen=True)
class ArmJoint:
    """One hinge of the arm's chain at the grasp pose: its name, body, a world point on its
    axis, the unit axis, and its stiffness (N m/rad) and damping (N m s/rad)."""

    name: str
    body: str
    point: tuple[float, float, float]
    axis: tuple[float, float, float]
    stiffness: float
    damping: float


def arm_joints(mjcf: Path, root: str = "upper_arm", tip: str = "gripper") -> list[ArmJoint]:
    """The hinge joints from body ``root`` down to ``tip`` (the arm's chain, chaser side
    first), as the MJCF writes them at the grasp pose."""
    mjcf = Path(mjcf)
    by_name = _bodies(mjcf)
    chain: list[_Body] = []

    def find(body: _Body, path: list[_Body]) -> bool:
        path = path + [body]
        if body.name == tip:
            chain.extend(path)
            return True
        return any(find(child, path) for child in body.children)

    if root not in by_name or not find(by_name[root], []):
        raise BerthError(f"{mjcf}: no chain of bodies from {root!r} to {tip!r}")
    joints = []
    for body in chain:
        for joint in body.element.findall("joint"):
            if joint.get("type", "hinge") != "hinge":
                continue
            where = f"{mjcf}: joint {joint.get('name', '?')}"
            axis = _vec(joint.get("axis", "0 0 1"), where)
            if not np.linalg.norm(axis) > 0.0:
                raise BerthError(f"{where}: its hinge axis is zero")
            joints.append(ArmJoint(joint.get("name", ""), body.name,
                                   _t(body.origin + _vec(joint.get("pos"), where)),
                                   _t(axis / np.linalg.norm(axis)),
                                   float(joint.get("stiffness", "0")),
                                   float(joint.get("damping", "0"))))
    return joints


def _bodies(mjcf: Path) -> dict[str, _Body]:
    world = ET.parse(mjcf).getroot().find("worldbody")
    return {b.name: b for top in world.findall("body")
            for b in _walk(_read_body(top, np.zeros(3), mjcf))}


def arm_links(mjcf: Path, ee_com: np.ndarray, root: str = "upper_arm", tip: str = "gripper"
              ) -> tuple[tuple, tuple[ArmLink, ...]]:
    """The arm's six hinges (point from ``ee_com``, unit axis; chaser side first) and its links:
    the bodies with mass of ``root``'s subtree outside ``tip``'s, each with the number of
    hinges that move it (those on its path from ``root``)."""
    joints = arm_joints(mjcf, root, tip)
    if len(joints) != 6:
        raise BerthError(f"{mjcf}: the arm from {root!r} to {tip!r} has {len(joints)} hinge "
                         "joints; links = true needs 6 (the links' motion from the gripper's)")
    problem = arm_matrix.singular_hinges(np.array([j.point for j in joints]),
                                         np.array([j.axis for j in joints]))
    if problem is not None:
        raise BerthError(f"{mjcf}: the arm from {root!r} to {tip!r}: {problem}")
    by_name = _bodies(mjcf)
    rigid = {b.name for b in _walk(by_name[tip])}
    chain = {j.name for j in joints}
    links: list[ArmLink] = []

    def visit(body: _Body, above: set[str]) -> None:
        if body.name in rigid:
            return
        own = [j for j in body.element.findall("joint") if j.get("name", "") not in chain]
        if own:
            raise BerthError(f"{mjcf}: body {body.name!r} of the arm has a joint outside its "
                             f"six-hinge chain ({own[0].get('name', '?')}); links = true "
                             "cannot place it")
        moved = above | {body.name}
        if body.mass > 0.0:
            links.append(ArmLink(float(body.mass), _t(body.com - ee_com), _t(body.inertia),
                                 sum(j.body in moved for j in joints)))
        for child in body.children:
            visit(child, moved)

    visit(by_name[root], set())
    hinges = tuple((_t(np.asarray(j.point) - ee_com), j.axis) for j in joints)
    return hinges, tuple(links)


def arm_matrices(mjcf: Path, point: np.ndarray, root: str = "upper_arm",
                 tip: str = "gripper") -> tuple[np.ndarray, np.ndarray]:
    """The arm's 6 x 6 stiffness and damping at a world ``point`` rigid with body ``tip``, the
    chaser held: K = J^-T K_q J^-1 and C = J^-T C_q J^-1 on (translation, rotation), world axes,
    over the hinge joints from body ``root`` down to ``tip`` (the grasp pose: every joint at its
    springref 0). The same as :func:`berthcli.multibody.compliance.arm_stiffness`, from the
    XML alone (no MuJoCo)."""
    joints = arm_joints(mjcf, root, tip)
    if len(joints) != 6:
        raise BerthError(f"{mjcf}: the arm from {root!r} to {tip!r} has {len(joints)} hinge "
                         "joints; a 6 x 6 Cartesian stiffness needs 6")
    j_inv = np.linalg.inv(arm_matrix.twists([j.point for j in joints], [j.axis for j in joints],
                                            point))
    k_q = np.diag([j.stiffness for j in joints])
    c_q = np.diag([j.damping for j in joints])
    return j_inv.T @ k_q @ j_inv, j_inv.T @ c_q @ j_inv


def centre_of_compliance(mjcf: Path, root: str = "upper_arm", tip: str = "gripper") -> np.ndarray:
    """World point (rigid with body ``tip``, grasp pose) of least translation-rotation coupling
    of the arm's stiffness: :func:`arm_matrices` at the tip's frame origin (any point rigid
    with it gives the same centre) moved by :func:`arm_matrix.compliance_centre`."""
    mjcf = Path(mjcf)
    by_name = _bodies(mjcf)
    if tip not in by_name:
        raise BerthError(f"{mjcf}: no body named {tip!r}")
    origin = by_name[tip].origin
    stiffness, _ = arm_matrices(mjcf, origin, root, tip)
    return origin + arm_matrix.compliance_centre(stiffness)


@dataclass(frozen=True)
class PadFriction:
    """The pads' contact friction as an MJCF ``<contact><pair>`` states it: MuJoCo's one
    tangential coefficient (``friction[0]``) and, with ``condim`` >= 4, the torsional one
    (``friction[2]``, m; else 0)."""

    mu: float
    torsion: float
    pairs: str  # the pairs' names, for the scenario's comment


def pad_friction(mjcf: Path, pads: tuple[str, str]) -> PadFriction | None:
    """The friction of the explicit contact pairs of the pads (both alike), or None when the
    model gives none for them, or different ones (the geoms' own friction then applies, which
    berth does not combine)."""
    found = []
    for pair in ET.parse(mjcf).getroot().iter("pair"):
        geoms = {pair.get("geom1"), pair.get("geom2")}
        name = pair.get("name") or "+".join(sorted(g for g in geoms if g))
        for pad in pads:
            if pad in geoms:
                try:
                    f = [float(v) for v in
                         (pair.get("friction") or "1 1 0.005 0.0001 0.0001").split()]
                    condim = int(pair.get("condim", "3"))
                except ValueError:
                    raise BerthError(f"{mjcf}: contact pair {name}: friction must be numbers "
                                     "and condim an integer") from None
                torsion = f[2] if condim >= 4 and len(f) > 2 else 0.0
                found.append((f[0] if f else 1.0, torsion, name))
    if len(found) != 2 or found[0][:2] != found[1][:2]:
        return None
    return PadFriction(found[0][0], found[0][1], ", ".join(f[2] for f in found))
