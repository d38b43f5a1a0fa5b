"""What berth reads from a multibody model or a scenario (``berth inspect``, docs/cli.md): the
bodies, offsets, jaws and arm as one plain dict, and that dict as aligned text, so that a user
checks their model before calibrating.

Points are in m from the end-effector's centre of mass at the grasp pose, world axes (as
:class:`~berthcli.models.params.Geometry` holds them). The arm's 6 x 6 matrices are shown at
the action point (``[geometry] arm_site``) and at the centre of compliance, moved there by
:mod:`berthcli.models.arm_matrix`.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

from berthcli.errors import BerthError, require_file
from berthcli.models import arm_matrix
from berthcli.models.gripper import Jaw, bar_width
from berthcli.models.params import CENTRE, Geometry

BODIES = ("chaser", "target", "ee")
CLAMPS = ("sx", "dx")
DOFS = ("tx", "ty", "tz", "rx", "ry", "rz")


# --------------------------------------------------------------------------------------------
# the summary
# --------------------------------------------------------------------------------------------
def _list(v: Any) -> list[float]:
    return [float(x) for x in v]


def _bodies(geometry: Geometry | None, masses: tuple[float, float, float]) -> dict[str, Any]:
    inertias = (None, None, None) if geometry is None else (
        geometry.inertia_chaser, geometry.inertia_target, geometry.inertia_ee)
    return {b: {"mass": float(m), "inertia": None if i is None else _list(i)}
            for b, m, i in zip(BODIES, masses, inertias, strict=True)}


def jaw_summary(jaw: Jaw, k: float | None = None) -> dict[str, Any]:
    """One jaw's data and levers (docs/models.md, "Jaws of any layout"); its pad mode's
    frequency sqrt(k l^2 / I_h) / 2 pi on a contact of stiffness ``k`` when given."""
    problem = jaw.problem()
    lever = jaw.lever if problem is None or abs(jaw.lever) > 0.0 else None
    out: dict[str, Any] = {
        "hinge": _list(jaw.hinge), "axis": _list(jaw.unit_axis), "pad": _list(jaw.pad),
        "contact": _list(jaw.contact), "pad_radius": jaw.pad_radius, "lever": lever,
        "friction_lever": None, "curl": None, "com_offset": jaw.com_offset,
        "hinge_inertia": jaw.hinge_inertia, "pad_mass": None, "mass": jaw.mass,
        "inertia": jaw.inertia, "damping": jaw.damping, "k": k, "mode_hz": None,
        "problem": problem,
    }
    if lever is not None:
        out |= {"friction_lever": float(abs(lever) * np.linalg.norm(jaw.friction)),
                "curl": jaw.curl, "pad_mass": jaw.pad_mass}
        if k is not None and jaw.hinge_inertia > 0.0:
            out["mode_hz"] = jaw.mode_rate(k) / (2.0 * math.pi)
    return out


def _at(point: np.ndarray, k: np.ndarray, c: np.ndarray) -> dict[str, Any]:
    return {"position": _list(point), "K": k.tolist(), "C": c.tolist(),
            "coupling": arm_matrix.coupling_ratio(k)}


def arm_summary(geometry: Geometry, chain: list | None = None) -> dict[str, Any] | None:
    """The arm's 6 x 6 stiffness and damping at the action point and at the centre of
    compliance (positions from the end-effector's centre of mass), and the hinge chain they
    came from when known (:class:`~berthcli.io.mjcf.ArmJoint`)."""
    if geometry.arm_stiffness is None or geometry.arm_damping is None:
        return None
    k = np.reshape(geometry.arm_stiffness, (6, 6))
    c = np.reshape(geometry.arm_damping, (6, 6))
    r = arm_matrix.compliance_centre(k)
    point = np.asarray(geometry.a3)
    return {
        "chain": None if chain is None else [
            {"joint": j.name, "body": j.body, "axis": _list(j.axis), "stiffness": j.stiffness,
             "damping": j.damping} for j in chain],
        "action_point": {"site": geometry.arm_site or None, **_at(point, k, c)},
        "centre": {"shift": _list(r), **_at(point + r, arm_matrix.shift(k, r),
                                             arm_matrix.shift(c, r))},
    }


def describe(geometry: Geometry | None, masses: tuple[float, float, float], *,
             source: Mapping[str, Any], contact_k: Mapping[str, float] | None = None,
             chain: list | None = None, notes: list[str] = ()) -> dict[str, Any]:
    """What berth reads, as one plain dict (the ``--json`` object): ``source``, ``bodies``,
    ``offsets``, ``jaws``, ``arm``, ``ee_point``, ``notes`` and ``warnings`` (the jaws'
    problems)."""
    out: dict[str, Any] = {"source": dict(source), "bodies": _bodies(geometry, masses),
                           "geometry": geometry is not None, "offsets": None, "jaws": None,
                           "arm": None, "ee_point": None, "links": [], "notes": list(notes),
                           "warnings": []}
    if geometry is None:
        return out
    out["offsets"] = {n: _list(getattr(geometry, n)) for n in ("b1", "a3", "r3", "r2")}
    out["offsets"]["arm_site"] = geometry.arm_site or None
    if geometry.jaws is not None:
        ks = contact_k or {}
        out["jaws"] = {clamp: jaw_summary(jaw, ks.get(clamp))
                       for clamp, jaw in zip(CLAMPS, geometry.jaws, strict=True)}
        out["warnings"] = [f"jaw {clamp}: {j['problem']}" for clamp, j in out["jaws"].items()
                           if j["problem"]]
    out["arm"] = arm_summary(geometry, chain)
    out["ee_point"] = None if geometry.ee_point is None else _list(geometry.ee_point)
    out["links"] = [{"mass": link.mass, "com": _list(link.com), "inertia": _list(link.inertia),
                     "moved_by": link.moved_by} for link in geometry.links]
    if geometry.links and geometry.arm_stiffness is not None:
        from berthcli.models.links import arm_modes

        out["arm_modes"] = arm_modes(geometry)
    return out


# --------------------------------------------------------------------------------------------
# the inputs: an MJCF or a scenario
# --------------------------------------------------------------------------------------------
def inspect_mjcf(mjcf: Path, names: Mapping[str, str] | None = None) -> dict[str, Any]:
    """What :func:`~berthcli.io.mjcf.read_geometry` reads from an MJCF, the bodies
    and sites named by ``names`` (the ``[geometry]`` keys of
    :data:`berthcli.io.geometry_config.MJCF_NAMES`; the reader's defaults otherwise)."""
    from berthcli.io.geometry_config import MJCF_NAMES, read_named

    n = {key: default for key, default in MJCF_NAMES} | dict(names or {})
    geometry = read_named(mjcf, n, links=None)  # the links too: what links = true would carry
    chain, notes = _chain(mjcf, n["ee_root"], n["rigid_root"], geometry)
    if geometry.jaws is None:
        notes.append(f"no jaw bodies named {n['jaw_sx']!r} and {n['jaw_dx']!r}: no jaws (the "
                     "free-running clamps need them)")
    notes.append("no contact stiffness in an MJCF: the jaws' mode frequencies need a "
                 "scenario's [contact] k_sx, k_dx")
    return describe(geometry, geometry.masses, chain=chain, notes=notes,
                    source={"kind": "mjcf", "path": _shown(mjcf)} | n)


def _chain(mjcf: Path, root: str, tip: str, geometry: Geometry) -> tuple[list | None, list[str]]:
    """The arm's hinge chain, and a note on why there are no 6 x 6 matrices when there are
    none."""
    from berthcli.io.mjcf import arm_joints, arm_matrices

    try:
        chain = arm_joints(mjcf, root, tip)
    except BerthError as exc:
        return None, [f"no arm matrices: {exc}"]
    if geometry.arm_stiffness is not None:
        return chain, []
    try:
        arm_matrices(mjcf, np.zeros(3), root, tip)
    except (BerthError, np.linalg.LinAlgError) as exc:
        return chain, [f"no arm matrices: {exc}"]
    return chain, []


def inspect_scenario(path: Path) -> dict[str, Any]:
    """What berth reads from a scenario: its masses, and its ``[geometry]`` (an MJCF's or
    explicit values) with the contact stiffness of each clamp for the jaws' mode frequency.
    A scenario without ``[geometry]`` is said so, not refused."""
    from berthcli.io.config import display_path, load_scenario
    from berthcli.io.geometry_config import MJCF_NAMES
    from berthcli.io.tomlcheck import read_toml

    data = read_toml(path)
    if not {"masses", "window"} & set(data):
        raise BerthError(f"{path}: not a scenario file (no [masses] or [window]); berth "
                         "inspect reads an MJCF (.xml) or a scenario TOML")
    scenario = load_scenario(path)
    source = {"kind": "scenario", "path": display_path(path)}
    k = {"sx": scenario.contact.k_sx, "dx": scenario.contact.k_dx}
    geometry = scenario.geometry
    if geometry is None:
        return describe(None, scenario.masses, source=source, notes=[
            f"{display_path(path)} has no [geometry]: point masses only, as the paper's "
            "eq. (7) needs; the extended and free-running models need one (docs/formats.md)"])
    raw = data.get("geometry", {})
    chain, notes = None, []
    if "mjcf" in raw:
        names = {key: raw.get(key, default) for key, default in MJCF_NAMES}
        source |= {"mjcf": _shown(Path(geometry.source))} | names
        chain, notes = _chain(Path(geometry.source), names["ee_root"], names["rigid_root"],
                              geometry)
    else:
        notes.append("explicit [geometry] values: the arm's matrices are [extended] K0, C0"
                     if geometry.arm_stiffness is not None else
                     "explicit [geometry] values: no arm matrices (they come from an MJCF's "
                     "six-hinge arm, or [extended] K0, C0)")
    out = describe(geometry, scenario.masses, source=source, contact_k=k, chain=chain,
                   notes=notes)
    out["grasp"] = grasp_summary(scenario.friction, geometry)
    return out


def grasp_summary(friction: Any, geometry: Geometry) -> dict[str, Any]:
    """How the free-running grasp's couple is limited (docs/models.md, "Friction at the pads"):
    the caps per newton of the clamps' total normal force, about x and about y and z."""
    width = bar_width(geometry.jaws) if geometry.jaws is not None else 0.0
    limit = friction.grasp_limit if friction.torsion > 0.0 else "none"
    return {"limit": limit, "torsion_m": friction.torsion, "width_m": width,
            "couple_m": friction.mu_d * width / 2.0 if limit == "cone" else None}


def _shown(path: Path) -> str:
    from berthcli.io.config import display_path
    from berthcli.multibody import MODEL_XML

    return "berthcli/multibody/berthing.xml (bundled)" if Path(path) == MODEL_XML else \
        display_path(path)


def inspect_source(source: str | Path, names: Mapping[str, str] | None = None
                   ) -> dict[str, Any]:
    """:func:`inspect_mjcf` or :func:`inspect_scenario` by the file's extension (``bundled``:
    the package's berthing.xml); ``names`` only for an MJCF."""
    from berthcli.io.paths import find_input
    from berthcli.multibody import MODEL_XML

    path = MODEL_XML if str(source) == "bundled" else find_input(source)
    require_file(path)
    suffix = path.suffix.lower()
    if suffix == ".toml":
        if names:
            raise BerthError(f"{path}: a scenario names its MJCF's bodies and sites in "
                             "[geometry]; the naming options are for an MJCF")
        return inspect_scenario(path)
    if suffix == ".xml":
        return inspect_mjcf(path, names)
    raise BerthError(f"{path}: give an MJCF model (.xml) or a scenario (.toml)")


# --------------------------------------------------------------------------------------------
# the text
# --------------------------------------------------------------------------------------------
def _n(x: float | None, unit: str = "") -> str:
    if x is None:
        return "-"
    text = f"{x:.6g}" if x != 0 else "0"
    return f"{text} {unit}".rstrip()


def _v(v: list[float] | None, unit: str = "") -> str:
    if v is None:
        return "-"
    return f"({', '.join(_n(x) for x in v)}) {unit}".rstrip()


def _rows(rows: list[tuple[str, str]], indent: str = "  ") -> list[str]:
    width = max(len(label) for label, _ in rows)
    return [f"{indent}{label.ljust(width)}  {value}" for label, value in rows]


def _bodies_text(s: dict[str, Any]) -> list[str]:
    rows = [(b, f"{_n(d['mass'], 'kg'):<10}  inertia {_v(d['inertia'], 'kg m^2')}"
             if d["inertia"] else _n(d["mass"], "kg")) for b, d in s["bodies"].items()]
    return ["bodies (mass; inertia: diagonal about the centre of mass)", *_rows(rows)]


_OFFSETS = {"b1": "chaser COM -> arm action point", "a3": "ee COM -> arm action point",
            "r3": "ee COM -> contact point", "r2": "target COM -> contact point"}


def _site(site: str | None) -> str:
    """Where the arm acts, in words: an MJCF site, or the reserved :data:`CENTRE`."""
    return "its centre of compliance" if site == CENTRE else f"site {site}"


def _offsets_text(s: dict[str, Any]) -> list[str]:
    o = s["offsets"]
    site = f"; the arm acts at {_site(o['arm_site'])}" if o["arm_site"] else ""
    rows = [(f"{k}  {what}", _v(o[k], "m")) for k, what in _OFFSETS.items()]
    return [f"offsets (world axes at the grasp pose{site})", *_rows(rows)]


_JAW_ROWS = (
    ("hinge point", "hinge", "m"), ("hinge axis", "axis", ""), ("pad centre", "pad", "m"),
    ("contact point", "contact", "m"), ("pad radius", "pad_radius", "m"),
    ("lever l", "lever", "m"), ("friction lever l|u| (off the hinge's plane)",
                               "friction_lever", "m"),
    ("curl", "curl", "1/m"), ("COM from the hinge axis", "com_offset", "m"),
    ("inertia about the hinge I_h", "hinge_inertia", "kg m^2"),
    ("pad mass I_h/l^2", "pad_mass", "kg"), ("mass", "mass", "kg"),
    ("inertia about its COM", "inertia", "kg m^2"), ("hinge damping", "damping", "N m s/rad"),
    ("contact stiffness k", "k", "N/m"), ("pad mode sqrt(k l^2/I_h)/2pi", "mode_hz", "Hz"),
)


def _jaws_text(s: dict[str, Any]) -> list[str]:
    jaws = s["jaws"]
    if jaws is None:
        return ["jaws: none read"]
    cells = [(label, [(_v if isinstance(jaws[c][key], list) else _n)(jaws[c][key], unit)
                      for c in CLAMPS]) for label, key, unit in _JAW_ROWS]
    first = max(len(v[0]) for _, v in cells)
    rows = [(label, f"{v[0].ljust(first)}  {v[1]}") for label, v in cells]
    header = ("", f"{'sx (closes along +x)'.ljust(first)}  dx (closes along -x)")
    lines = ["jaws (points in m from the ee COM)", *_rows([header, *rows])]
    return lines + [f"  warning: {w}" for w in s["warnings"]]


_K_UNITS = "K_tt N/m, K_tr N/rad, K_rr N m/rad"
_C_UNITS = "C_tt N s/m, C_tr N s/rad, C_rr N m s/rad"


def _matrix(name: str, units: str, m: list[list[float]]) -> list[str]:
    lines = [f"    {name} ({units}), rows and columns {' '.join(DOFS)}"]
    return lines + ["      " + " ".join(f"{x:>11.4g}" for x in row) for row in m]


def _arm_at(title: str, at: dict[str, Any]) -> list[str]:
    return [f"  {title}: {_v(at['position'], 'm')} from the ee COM",
            *_matrix("K", _K_UNITS, at["K"]), *_matrix("C", _C_UNITS, at["C"]),
            f"    coupling ||K_tr|| / sqrt(||K_tt|| ||K_rr||) = {at['coupling']:.4g}"]


def _arm_text(s: dict[str, Any]) -> list[str]:
    arm = s["arm"]
    if arm is None:
        return ["arm: no 6 x 6 matrices"]
    lines = ["arm"]
    if arm["chain"] is not None:
        src = s["source"]
        lines.append(f"  hinge chain {src['ee_root']} -> {src['rigid_root']}: "
                     f"{len(arm['chain'])} joints")
        lines += _rows([(j["joint"], f"body {j['body']:<12} axis {_v(j['axis']):<16} "
                         f"{_n(j['stiffness'], 'N m/rad')}, {_n(j['damping'], 'N m s/rad')}")
                        for j in arm["chain"]], indent="    ")
    site = arm["action_point"]["site"]
    lines += _arm_at(f"at the action point{f' ({_site(site)})' if site else ''}",
                     arm["action_point"])
    lines += _arm_at("at the centre of compliance", arm["centre"])
    return lines


def _ee_point_text(s: dict[str, Any]) -> list[str]:
    point = s["ee_point"]
    what = ("the whole end-effector's centre of mass (default)" if point is None
            else f"{_v(point, 'm')} from the ee COM, rigid with the gripper")
    return [f"recorded ee point: {what}"]


def _grasp_text(s: dict[str, Any]) -> list[str]:
    g = s.get("grasp")
    if g is None:
        return []
    head = "grasp (the couple the pads carry free-running, per N of the clamps' normal force)"
    if g["limit"] == "none":
        return [head, "  an unlimited spring-damper ([friction] torsion = 0)"]
    if g["limit"] == "torsion":
        return [head, f"  about x at most mu_t = {_n(g['torsion_m'], 'm')}; about y and z "
                      "unlimited (grasp_limit = \"torsion\", no memory)"]
    return [head, f"  inside the pads' friction cone: about x mu_t = {_n(g['torsion_m'], 'm')}, "
                  f"about y and z mu_d w/2 = {_n(g['couple_m'], 'm')} (w = "
                  f"{_n(g['width_m'], 'm')}), jointly",
            "  what exceeds the cone slips, and the twist stays where it slipped to"]


def _links_text(s: dict[str, Any]) -> list[str]:
    links = s.get("links") or []
    if not links:
        return []
    total = sum(link["mass"] for link in links)
    rows = [(f"link {i + 1}", f"{_n(link['mass'], 'kg')}, COM {_v(link['com'], 'm')}, "
             f"moved by {link['moved_by']} hinges") for i, link in enumerate(links)]
    lines = [f"arm links ([geometry] links = true carries them as bodies): {len(links)}, "
             f"{_n(total, 'kg')}", *_rows(rows)]
    modes = s.get("arm_modes")
    if modes:
        lines += ["  free arm modes (rad/s; chaser, arm and gripper, no contact):",
                  *_rows([(name, " ".join(f"{w:.4g}" for w in modes[key])) for name, key in
                          (("links lumped", "lumped"), ("links as bodies", "links"))],
                         indent="    ")]
    return lines


def render(s: dict[str, Any]) -> str:
    """The summary of :func:`describe` as aligned text, units on every number."""
    src = s["source"]
    head = f"{src['path']}: {'MJCF' if src['kind'] == 'mjcf' else 'scenario'}"
    head += f", geometry from the MJCF {src['mjcf']}" if "mjcf" in src else ""
    sections = [[head], _bodies_text(s)]
    if s["geometry"]:
        sections += [_offsets_text(s), _jaws_text(s), _grasp_text(s), _arm_text(s),
                     _links_text(s), _ee_point_text(s)]
    sections.append([f"note: {n}" for n in s["notes"]])
    return "\n\n".join("\n".join(lines) for lines in sections if lines) + "\n"
