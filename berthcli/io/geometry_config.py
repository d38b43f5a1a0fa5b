"""The scenario's ``[geometry]`` (docs/formats.md): read from an MJCF by name, or given
explicitly with the jaws (``[geometry.jaws]``) and the arm's links (``[geometry.links]``)."""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import replace
from pathlib import Path

import numpy as np

from berthcli.errors import BerthError
from berthcli.io.tomlcheck import Table
from berthcli.models import arm_matrix
from berthcli.models.gripper import Jaw
from berthcli.models.params import ArmLink, Geometry

#: [geometry] keys naming the MJCF's bodies and sites, and their defaults (read_geometry's)
MJCF_NAMES = (
    ("chaser_body", "chaser"), ("target_body", "target"), ("ee_root", "upper_arm"),
    ("rigid_root", "gripper"), ("arm_site", "wrist"), ("contact_site", "grapple_point"),
    ("jaw_sx", "jaw_sx"), ("jaw_dx", "jaw_dx"), ("pad_sx", "pad_sx"), ("pad_dx", "pad_dx"),
)  # fmt: skip


def read_named(mjcf: Path, names: Mapping[str, str], *, ee_body: str | None = None,
               links: bool | None = False) -> Geometry:
    """:func:`berthcli.io.mjcf.read_geometry` with the bodies and sites named by ``names``
    (the keys of :data:`MJCF_NAMES`); ``links = None``: the arm's links too when its chain
    allows them (six hinges), as berth init and berth inspect report them."""
    from berthcli.io.mjcf import read_geometry

    args = (mjcf, names["chaser_body"], names["target_body"], names["ee_root"],
            names["rigid_root"], names["arm_site"], names["contact_site"],
            (names["jaw_sx"], names["jaw_dx"]), (names["pad_sx"], names["pad_dx"]))
    if links is None:
        try:
            return read_geometry(*args, ee_body=ee_body, links=True)
        except BerthError:  # no links to carry: read the rest (or raise what is wrong with it)
            links = False
    return read_geometry(*args, ee_body=ee_body, links=links)


def read_geometry_table(t: Table, masses: tuple[float, float, float]) -> Geometry:
    """[geometry]: ``mjcf = path`` (read from the multibody model; "bundled" is the package's
    berthing.xml, the model of the bundled reference traces, "foreign" its foreign.xml; the
    names default to the bundled model's either way) or explicit values; ``ee_point``
    (both): the point the trace's ee channels record (docs/formats.md)."""
    if t.has("mjcf"):
        from berthcli.io.model_spec import SHIPPED

        names = {k: t.str(k, d) for k, d in MJCF_NAMES}
        which = t.str("mjcf")
        mjcf = SHIPPED[which].mjcf if which in SHIPPED else t.path("mjcf")
        point = _ee_point(t, body_names=True)
        if isinstance(t.data.get("links"), dict):
            raise t.fail("links", "with mjcf the links come from the MJCF: links = true")
        links = t.bool("links", False)
        t.done()
        try:
            geometry = read_named(mjcf, names, ee_body=point if isinstance(point, str) else None,
                                  links=links)
        except BerthError as exc:  # name the scenario too: the MJCF may be fine, a name wrong
            raise t.fail("mjcf", str(exc)) from None
        if not np.allclose(geometry.masses, masses, rtol=1e-9):
            raise t.fail("mjcf", f"the model's masses {geometry.masses} differ from [masses]")
        if isinstance(point, tuple):
            geometry = replace(geometry, ee_point=point)
        return geometry
    values = {k: t.vector(k, 3, gt=0.0) for k in ("inertia_chaser", "inertia_target", "inertia_ee")}
    values |= {k: t.vector(k, 3) for k in ("b1", "a3", "r3", "r2")}
    if t.has("links") and not isinstance(t.raw("links"), dict):
        raise t.fail("links", "with explicit geometry the links are a table of their own: "
                     "[geometry.links] (docs/formats.md)")
    point = _ee_point(t, body_names=False)
    jaws = _read_jaws(t.table("jaws")) if t.has("jaws") else None
    hinges, links = _read_links(t.table("links"), masses[2]) if t.has("links") else ((), ())
    t.done()
    return Geometry(masses=masses, source=str(t.file), jaws=jaws, ee_point=point, links=links,
                    hinges=hinges, **values)


def _read_links(t: Table, m3: float) -> tuple[tuple, tuple[ArmLink, ...]]:
    """[geometry.links]: the arm's six hinges (``hinge_points``, ``hinge_axes``: 6 x 3, chaser
    side first; m from the end-effector's centre of mass at the grasp pose) and its links (per
    link ``mass``, ``com``, ``inertia`` diagonal about its centre of mass, ``moved_by``: how
    many hinges from the chaser move it), as a user without the MJCF gives them."""
    points, axes = t.matrix("hinge_points", 6, 3), t.matrix("hinge_axes", 6, 3)
    unit = []
    for i, axis in enumerate(axes):
        norm = float(np.linalg.norm(axis))
        if not norm > 0.0:
            raise t.fail(f"hinge_axes[{i}]", "must not be zero")
        unit.append(tuple(float(a) / norm for a in axis))
    masses = t.raw("mass")
    if not isinstance(masses, list) or not masses:
        raise t.fail("mass", f"must be a list of the links' masses (kg), got {masses!r}")
    n = len(masses)
    mass = t.vector("mass", n, gt=0.0)
    if sum(mass) >= m3:
        raise t.fail("mass", f"the links weigh {sum(mass):g} kg, not less than the whole "
                     f"end-effector's {m3:g} kg ([masses] ee)")
    com, inertia = t.matrix("com", n, 3), t.matrix("inertia", n, 3)
    moved = t.raw("moved_by")
    if (not isinstance(moved, list) or len(moved) != n
            or not all(isinstance(k, int) and not isinstance(k, bool) and 1 <= k <= 6
                       for k in moved)):
        raise t.fail("moved_by", f"must be a list of {n} integers from 1 to 6 (the hinges, "
                     f"counted from the chaser, that move each link), got {moved!r}")
    for i, row in enumerate(inertia):
        if min(row) < 0.0:
            raise t.fail(f"inertia[{i}]", f"must be >= 0, got {list(row)}")
    problem = arm_matrix.singular_hinges(np.array(points), np.array(unit))
    if problem is not None:
        raise t.fail("hinge_axes", f"the six hinges: {problem}")
    t.done()
    hinges = tuple(zip(points, unit, strict=True))
    return hinges, tuple(ArmLink(m, c, i, k) for m, c, i, k in
                         zip(mass, com, inertia, moved, strict=True))


def _ee_point(t: Table, body_names: bool) -> tuple[float, float, float] | str | None:
    """``ee_point``: "com" (default: the whole end-effector's centre of mass), a point rigid
    with the gripper [x, y, z] (m, from the end-effector's centre of mass, jaws at rest), or in
    an MJCF scenario the name of the body whose centre of mass the trace records."""
    if not t.has("ee_point"):
        return None
    value = t.raw("ee_point")
    if isinstance(value, str):
        if value == "com":
            return None
        if body_names:
            return value
        raise t.fail("ee_point", f"{value!r}: give \"com\" or a point [x, y, z] in m (a body "
                     "name needs [geometry] mjcf)")
    return t.vector("ee_point", 3)


# the bundled layout's keys (berthing.xml): hinged about -e z, the lever along +y
_BUNDLED_JAW_KEYS = ("lever", "com_distance")
_JAW_POINTS = ("hinge", "axis", "pad", "com")


def _read_jaws(t: Table) -> tuple[Jaw, Jaw]:
    """[geometry.jaws] (docs/formats.md): for each jaw a point on its hinge axis, the axis (a
    positive turn closes it), the pad's centre and its centre of mass (``hinge_sx``, ``axis_sx``,
    ``pad_sx``, ``com_sx``, the same for dx; m, from the end-effector's centre of mass at the
    grasp pose) and, shared, ``pad_radius``, ``mass``, ``inertia`` (about its centre of mass
    along the hinge axis), ``damping`` (hinge). Or the bundled layout's ``lever`` and
    ``com_distance`` (hinges along z, the contact points in the hinges' plane), with
    ``com_sx``/``com_dx``."""
    shared = {"mass": t.float("mass", gt=0.0), "inertia": t.float("inertia", ge=0.0),
              "damping": t.float("damping", 0.0, ge=0.0),
              "pad_radius": t.float("pad_radius", 0.0, ge=0.0)}
    given = [k for k in _BUNDLED_JAW_KEYS if t.has(k)]
    layout = [f"{k}_{c}" for k in _JAW_POINTS[:3] for c in ("sx", "dx") if t.has(f"{k}_{c}")]
    if given and layout:
        raise t.fail(layout[0], f"give either the jaws' layout (hinge_, axis_, pad_) or the "
                     f"bundled layout's {', '.join(_BUNDLED_JAW_KEYS)}, not both")
    jaws = []
    for clamp, closing in (("sx", 1.0), ("dx", -1.0)):
        if not layout:
            com = t.vector(f"com_{clamp}", 3, [0.0, 0.0, 0.0])
            jaw = Jaw.bundled(closing, lever=t.float("lever", gt=0.0),
                              com_distance=t.float("com_distance", ge=0.0), com=com, **shared)
        else:
            points = {k: t.vector(f"{k}_{clamp}", 3) for k in _JAW_POINTS}
            jaw = Jaw(closing, **points, **shared)
            problem = jaw.problem()
            if problem is not None:
                raise t.fail(f"axis_{clamp}", f"the {clamp} jaw: {problem}")
        jaws.append(jaw)
    t.done()
    return tuple(jaws)  # type: ignore[return-value]
