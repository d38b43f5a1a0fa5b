"""A starting scenario from a trace (``berth init``, docs/cli.md): what the trace and an MJCF
tell, every value commented with where it came from, and what berth cannot know written as the
placeholder :data:`~berthcli.io.tomlcheck.PLACEHOLDER`, which the loader refuses by key until a
number is put there. The layout is that of ``configs/free_running.toml``.
"""

from __future__ import annotations

import json
import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from berthcli.io.columns import BODIES, CLAMPS
from berthcli.io.config import DEFAULT_SEED, display_path
from berthcli.io.geometry_config import MJCF_NAMES, read_named
from berthcli.io.mjcf import pad_friction
from berthcli.io.tomlcheck import PLACEHOLDER
from berthcli.io.traces import Trace
from berthcli.models.params import EXTENDED, Geometry

WINDOW = 0.025  # s: the paper's contact window
FREE_RUNNING = "configs/free_running.toml"
_DEFAULT = f"a default of {FREE_RUNNING}"

# [section] key = value, comment: the defaults of configs/free_running.toml
_FRICTION = (("mu_s", 0.5, "static coefficient, Section 3.4"),
             ("mu_d", 0.3, "dynamic coefficient"), ("eps_v", 1.0e-5, "m/s, stick band"),
             ("slip_axes", "yz", "the tangential plane"))
_SOLVER = (("name", "kernel", "the compiled kernel"), ("rtol", 1.0e-6, ""),
           ("atol", 1.0e-10, "m and m/s alike"), ("max_step", 2.5e-3, "s"))
_CALIBRATION = (
    ("scale", 1.0e5, "paper model: parameter = scale * x"), ("lower", [0.0] * 6, ""),
    ("upper", [2.0] * 6, ""), ("particles", 60, ""), ("iterations", 60, ""), ("c1", 1.49, ""),
    ("c2", 1.49, ""), ("inertia", 0.7298, ""), ("ftol", 1.0e-6, ""), ("stall", 20, ""),
    ("seed", DEFAULT_SEED, ""), ("normalise", "variance", ""), ("channels", "positions", ""),
    ("polish", True, ""),
)  # fmt: skip
_ARM = (("k", [1.0e5, 2.0e5, 0.0], "N/m, a start (Table 4): berth calibrate fits it"),
        ("c", [1.0e5, 0.0, 1.33e3], "N s/m"))
_GRASP = (("grasp", True, "calibrate the grasp's rotational spring-damper"),
          ("K_g", [1.0e3] * 3, "N m/rad, a start"), ("C_g", [1.0e1] * 3, "N m s/rad, a start"),
          ("net_normal", True, "X_n = F_sx - F_dx on target and end-effector"),
          ("log_search", True, "search log10 of the parameters"))


def _bounds(arm: str) -> tuple:
    """``[extended.bounds]`` rows of one arm's groups: the search ranges they declare."""
    return tuple((key, list(g.search), g.unit) for key, g in EXTENDED.items() if g.arm == arm)


_EXPLICIT = (
    ("inertia_chaser", "kg m^2, diagonal about the chaser's centre of mass"),
    ("inertia_target", "kg m^2, the target's"), ("inertia_ee", "kg m^2, the end-effector's"),
    ("b1", "m, chaser centre of mass -> the arm's action point"),
    ("a3", "m, end-effector centre of mass -> the arm's action point"),
    ("r3", "m, end-effector centre of mass -> the contact point"),
    ("r2", "m, target centre of mass -> the contact point"),
)  # fmt: skip
_JAWS = tuple(
    (f"{k}_{c}", f"the {c} jaw's {what}")
    for k, what in (("hinge", "hinge: a point on its axis, m from the ee COM"),
                    ("axis", "hinge axis (a positive turn closes it)"),
                    ("pad", "pad centre, m from the ee COM"),
                    ("com", "centre of mass, m from the ee COM"))
    for c in CLAMPS
) + (("pad_radius", "m, the sphere pads' radius (0: point pads)"),
     ("mass", "kg, each jaw's"), ("inertia", "kg m^2, about its centre of mass along the hinge"),
     ("damping", "N m s/rad, hinge damping (0: none)"))


@dataclass
class Section:
    """One TOML table being drafted: (key, value, comment) rows, the value
    :data:`PLACEHOLDER` for what the user must give."""

    name: str
    comment: str = ""
    rows: list[tuple[str, Any, str]] = field(default_factory=list)

    def add(self, key: str, value: Any, comment: str = "") -> None:
        self.rows.append((key, value, comment))

    def fill_in(self, key: str, what: str) -> None:
        self.rows.append((key, PLACEHOLDER, f"{PLACEHOLDER}: {what}"))


def toml_value(value: Any) -> str:
    """A value as TOML: floats shortest-exact after 15 significant digits (so 6.9749999999999996
    reads 6.975), strings quoted."""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, int):
        return str(value)
    if isinstance(value, float):
        if not math.isfinite(value):
            raise ValueError(f"not a finite number: {value}")
        return repr(float(f"{value:.15g}"))
    if isinstance(value, list | tuple):
        return "[" + ", ".join(toml_value(v) for v in value) + "]"
    return json.dumps(str(value), ensure_ascii=False)


def render(preamble: list[str], root: Section, sections: list[Section]) -> str:
    """The scenario's text: the preamble as comments, the root keys, then each table; the
    comments of a table aligned."""
    lines = [f"# {line}".rstrip() for line in preamble] + [""]
    for section in [root, *sections]:
        if section.name:
            head = f"[{section.name}]"
            lines.append(f"{head:<20}# {section.comment}" if section.comment else head)
        cells = [(f"{k} = {toml_value(v)}", c) for k, v, c in section.rows]
        width = max((len(a) for a, c in cells if c), default=0)
        lines += [f"{a:<{width}}  # {c}" if c else a for a, c in cells]
        lines.append("")
    return "\n".join(lines)


# --------------------------------------------------------------------------------------------
# the sections
# --------------------------------------------------------------------------------------------
def _at(trace: Trace) -> str:
    return f"t = {toml_value(float(trace.t[0]))} s"


def _masses(trace: Trace, geometry: Geometry | None, mjcf_name: str, names: Mapping[str, str]
            ) -> Section:
    s = Section("masses", "kg")
    meta = trace.meta.get("masses")
    for i, body in enumerate(BODIES):
        if geometry is not None:
            what = (f"the subtree of MJCF body {names['ee_root']}: arm, gripper and jaws"
                    if body == "ee" else f"MJCF body {names[body + '_body']}")
            s.add(body, float(geometry.masses[i]), f"{what} ({mjcf_name})")
        elif isinstance(meta, dict) and isinstance(meta.get(body), int | float):
            s.add(body, float(meta[body]), "the trace's meta (masses)")
        else:
            s.fill_in(body, f"kg, the {body}'s mass")
    return s


def _window(trace: Trace) -> Section:
    s = Section("window", "s: the contact window")
    t0, end = float(trace.t[0]), float(trace.t[-1])
    s.add("t0", t0, "the trace's first sample")
    if t0 + WINDOW <= end:
        s.add("t1", t0 + WINDOW, "t0 + 25 ms, the paper's window")
    else:
        s.add("t1", end, "the trace's last sample (shorter than 25 ms)")
    return s


def _initial(trace: Trace) -> Section:
    s = Section("initial", f"m/s: the trace's first sample, {_at(trace)}")
    for body in BODIES:
        s.add(f"{body}_v", [float(trace.data[f"{body}_v{a}"][0]) for a in "xyz"],
              f"{body}_vx, _vy, _vz at {_at(trace)}")
    return s


def _contact(trace: Trace, jaws: bool) -> Section:
    s = Section("contact", "the clamps' spring-dampers, eq. (2)")
    for clamp in CLAMPS:
        s.fill_in(f"k_{clamp}", f"N/m, clamp {clamp}'s stiffness (run berth fit-contact on the "
                  "trace)")
        s.fill_in(f"c_{clamp}", f"N s/m, clamp {clamp}'s damping (berth fit-contact)")
    s.add("alpha", 6.17e-8, f"s, c/k of the contact fit: {_DEFAULT} (Table 5)")
    if jaws:
        s.add("penetration", "model", "free-running clamps: the jaws as hinged bodies")
    else:
        s.add("penetration", "trace", "the trace's penetrations (no jaws to run free)")
    for clamp in CLAMPS:
        pen = float(trace.data[f"pen_{clamp}"][0])
        if pen >= 0.0:
            s.add(f"hold_{clamp}", pen, f"m, pen_{clamp} at {_at(trace)}")
        else:
            s.add(f"hold_{clamp}", 0.0, f"m: pen_{clamp} at {_at(trace)} is {pen:.3g} (no "
                  "contact)")
    return s


def _defaults(name: str, comment: str, rows: tuple, default: str = _DEFAULT) -> Section:
    s = Section(name, comment)
    for key, value, note in rows:
        s.add(key, value, f"{note}; {default}" if note else default)
    return s


def _friction(mjcf: Path | None, names: Mapping[str, str], geometry: Geometry | None
              ) -> Section:
    """``[friction]``: the defaults, with the MJCF pads' pair friction where it states one (its
    coefficient as mu_d, its torsional one as torsion: the grasp's couple in the pads' cone)."""
    s = _defaults("friction", "Section 3.4", _FRICTION)
    stated = None
    if mjcf is not None and geometry is not None and geometry.jaws is not None:
        stated = pad_friction(mjcf, (names["pad_sx"], names["pad_dx"]))
    if stated is None:
        return s
    where = f"the MJCF's pad contact pairs {stated.pairs}"
    rows = {k: (v, n) for k, v, n in s.rows}
    if stated.mu > rows["mu_s"][0]:
        rows["mu_s"] = (stated.mu, "static coefficient, Section 3.4: mu_d, the least it may be")
    rows["mu_d"] = (stated.mu, f"{where}: friction[0], MuJoCo's one coefficient")
    s.rows = [(k, v, n) for k, (v, n) in rows.items()]
    if stated.torsion > 0.0:
        s.add("torsion", stated.torsion, f"m: {where}: torsional friction[2] (condim 4), the "
              "grasp's couple in the pads' friction cone (docs/models.md)")
    return s


def _geometry_mjcf(mjcf_value: str, mjcf_name: str, names: Mapping[str, str],
                   defaults: Mapping[str, str], ee_source: str | None,
                   body: str | None, geometry: Geometry) -> Section:
    s = Section("geometry", f"read from the multibody model {mjcf_name}")
    s.add("mjcf", mjcf_value, "the --mjcf given to berth init")
    for key, _ in MJCF_NAMES:
        kind = "site" if key.endswith("_site") else "geom" if key.startswith("pad") else "body"
        given = "given to berth init" if names[key] != defaults[key] else "the reader's default"
        s.add(key, names[key], f"the MJCF {kind} ({given}){_NAME_NOTES.get(key, '')}")
    if body is not None:
        s.add("ee_point", body, "the body whose centre of mass the trace's ee channels record "
              "(its meta)")
    else:
        s.add("ee_point", "com", _ee_comment(ee_source))
    if geometry.links and geometry.arm_stiffness is not None:
        from berthcli.models.links import arm_modes

        modes = arm_modes(geometry)
        shift = max(abs(a / b - 1.0) for a, b in zip(modes["lumped"], modes["links"],
                                                     strict=True))
        mass = sum(link.mass for link in geometry.links)
        s.add("links", bool(shift > LINKS_MATTER),
              f"the arm's links ({mass:g} kg) as bodies: lumped, its free modes move by up to "
              f"{100 * shift:.0f} % (berth inspect; true above {100 * LINKS_MATTER:.0f} %)")
    return s


#: the largest relative shift of the arm's free modes when its links are lumped above which
#: berth init writes links = true (docs/tutorial.md: then hold the arm's scales, fit the grasp)
LINKS_MATTER = 0.10


_NAME_NOTES = {"arm_site": "; where the arm acts: berth inspect shows the centre of compliance",
               "contact_site": "; where the clamps act"}


def _ee_comment(ee_source: str | None) -> str:
    base = "the point the trace's ee channels record: the whole end-effector's COM (default)"
    return f"{base}; the trace's meta says: {ee_source}" if ee_source else \
        f"{base}; or [x, y, z] m, a point rigid with the gripper"


def _geometry_explicit(ee_source: str | None,
                       body: str | None) -> tuple[Section, Section]:
    s = Section("geometry", "explicit values, m and kg m^2 at the grasp pose, world axes")
    for key, what in _EXPLICIT:
        s.fill_in(key, f"[x, y, z], {what}")
    if body is not None:
        s.fill_in("ee_point", f"[x, y, z] m: the trace's ee channels record the centre of mass of "
                  f"body {body} (its meta), from the end-effector's centre of mass")
    else:
        s.add("ee_point", "com", _ee_comment(ee_source))
    jaws = Section("geometry.jaws", "the free-running clamps' jaws (docs/formats.md)")
    for key, what in _JAWS:
        jaws.fill_in(key, f"[x, y, z], {what}" if "_" in key and key[-2:] in CLAMPS else what)
    return s, jaws


def _extended(matrix: bool) -> tuple[Section, Section]:
    s = Section("extended", "the extended LPM's arm at [geometry] arm_site")
    if matrix:
        s.add("arm", "matrix", "the multibody arm's own 6 x 6 stiffness and damping, scaled")
        s.add("K_scale", [1.0] * 6, f"tx ty tz rx ry rz, 1 = the MJCF's arm; {_DEFAULT}")
        s.add("C_scale", [1.0] * 6, _DEFAULT)
    else:
        for key in (k for k, g in EXTENDED.items() if g.arm == "diagonal"):
            s.fill_in(key, f"[x, y, z] {EXTENDED[key].unit}, a start: the diagonal of your "
                      "arm's Cartesian matrix at the action point (berth calibrate fits it)")
    for key, value, note in _GRASP:
        s.add(key, value, f"{note}; {_DEFAULT}")
    arm = _defaults("", "", _bounds("matrix" if matrix else "diagonal"),
                    _DEFAULT if matrix else "a default of configs/paper_1mms.toml")
    bounds = _defaults("extended.bounds", "[lower, upper] per group", _bounds("grasp"))
    bounds.rows[:0] = arm.rows
    return s, bounds


def _recorded_body(trace: Trace) -> str | None:
    """The body whose centre of mass the trace's ee channels record, when its meta names one
    (a multibody model of berth's that records other than the whole end-effector's)."""
    model = trace.meta.get("multibody_model")
    point = model.get("ee_point") if isinstance(model, dict) else None
    return point if isinstance(point, str) and point != "subtree_com" else None


def _ee_source(trace: Trace) -> str | None:
    sources = trace.meta.get("column_sources")
    value = sources.get("ee_*") if isinstance(sources, dict) else None
    return " ".join(value.split()) if isinstance(value, str) else None


# --------------------------------------------------------------------------------------------
# the draft
# --------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class Draft:
    """A starting scenario's text and what it leaves to fill in (keys as ``[section] key``)."""

    text: str
    placeholders: tuple[str, ...]
    warnings: tuple[str, ...] = ()


def relative_to(path: Path, out: Path) -> str:
    """``path`` as the scenario at ``out`` names it: relative to its folder when below it, else
    absolute (a bundled file by its absolute installed path)."""
    path, folder = Path(path).resolve(), Path(out).resolve().parent
    try:
        return str(path.relative_to(folder))
    except ValueError:
        return str(path)


def draft(trace: Trace, out: Path, mjcf: Path | None = None, bundled: bool = False,
          names: Mapping[str, str] | None = None) -> Draft:
    """The starting scenario for ``trace``, to be written at ``out``; the masses and geometry
    from ``mjcf`` (read by :func:`~berthcli.io.mjcf.read_geometry`; ``bundled``: the
    package's berthing.xml, written ``mjcf = "bundled"``) when given."""
    defaults = dict(MJCF_NAMES)
    names = defaults | dict(names or {})
    geometry, warnings = None, []
    if mjcf is not None:
        geometry = read_named(mjcf, names, links=None)  # the links: to say whether they matter
        warnings += _mass_check(trace, geometry)
    mjcf_name = "berthcli/multibody/berthing.xml" if bundled else (
        display_path(mjcf) if mjcf else "")
    jaws = geometry is None or geometry.jaws is not None
    matrix = geometry is not None and geometry.arm_stiffness is not None
    root = Section("")
    root.add("name", trace.path.stem if trace.path else "scenario", "the trace's file name")
    root.add("description", f"Starting scenario for {trace.path.name if trace.path else 'a trace'}"
             " (berth init)")
    root.add("model", "extended", "the extended LPM, free-running with the jaws")
    root.add("trace", relative_to(trace.path, out), "the trace berth init read")
    sections = [_masses(trace, geometry, mjcf_name, names), _window(trace), _initial(trace)]
    sections.append(_defaults("arm", "the paper model's arm, eq. (1), x y z", _ARM))
    sections += [_contact(trace, jaws), _friction(mjcf, names, geometry),
                 _defaults("solver", "docs/models.md", _SOLVER),
                 _defaults("calibration", "the PSO, docs/validation.md", _CALIBRATION)]
    if geometry is not None:
        value = "bundled" if bundled else relative_to(mjcf, out)
        sections.append(_geometry_mjcf(value, mjcf_name, names, defaults, _ee_source(trace),
                                       _recorded_body(trace), geometry))
    else:
        sections += list(_geometry_explicit(_ee_source(trace), _recorded_body(trace)))
    sections += list(_extended(matrix))
    missing = tuple(f"[{s.name}] {k}" if s.name else k for s in [root, *sections]
                    for k, v, _ in s.rows if v == PLACEHOLDER)
    return Draft(render(_preamble(trace, mjcf_name, missing), root, sections), missing,
                 tuple(warnings))


def _preamble(trace: Trace, mjcf_name: str, missing: tuple[str, ...]) -> list[str]:
    source = f" and the MJCF {mjcf_name}" if mjcf_name else ""
    return [f"A starting scenario written by berth init from {display_path(trace.path)}{source}.",
            "Each value's comment says where it came from. "
            f"{len(missing)} values are \"{PLACEHOLDER}\": berth cannot",
            "know them; put a number (or a list) in each, and berth refuses the file, naming",
            "the key, until then. Format: docs/formats.md; what berth reads: berth inspect.",
            "Units are SI; bodies: chaser (1), target (2), ee = arm + end-effector (3)."]


def _mass_check(trace: Trace, geometry: Geometry) -> list[str]:
    """A warning when the trace's meta records masses other than the MJCF's."""
    meta = trace.meta.get("masses")
    if not isinstance(meta, dict):
        return []
    off = [b for i, b in enumerate(BODIES) if isinstance(meta.get(b), int | float)
           and not math.isclose(meta[b], geometry.masses[i], rel_tol=1e-6)]
    return [f"the trace's meta records masses {meta} but the MJCF has "
            f"{dict(zip(BODIES, geometry.masses, strict=True))} ({', '.join(off)} differ)"
            ] if off else []
