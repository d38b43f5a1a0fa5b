"""Parameter TOML files (docs/cli.md): read and write them, and decide what a command runs with
one, the model, the clamp-force source and where each value came from."""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

from berthcli.errors import BerthError, show
from berthcli.io.config import (
    ContactLaw,
    ParamFile,
    Scenario,
    display_path,
    find_config,
    read_arm,
    read_contact_law,
    read_extended_arm,
)
from berthcli.io.tomlcheck import Table, read_toml

MODELS = ("paper", "extended")
ARM_SECTION = {"paper": "[arm]", "extended": "[extended]"}


def model_for(pf: ParamFile | None, requested: str | None, scenario: Scenario) -> str:
    """The model a command runs with a parameter file, never ignoring an arm section silently.

    ``--model`` wins, but a file whose only arm section belongs to the other model is refused;
    without ``--model`` the file's own arm section decides (its ``[calibration] model`` when it
    holds both); without a file, the scenario's ``model``.
    """
    if requested is not None and requested not in MODELS:
        raise BerthError(f"--model: must be one of {', '.join(MODELS)}; got {requested!r}")
    if pf is None:
        return requested or scenario.model
    present = [m for m, arm in (("paper", pf.arm), ("extended", pf.extended)) if arm is not None]
    record = pf.other.get("calibration")
    recorded = record.get("model") if isinstance(record, dict) else None
    if requested is not None:
        if present and requested not in present:
            raise BerthError(
                f"{pf.path}: holds {ARM_SECTION[present[0]]}, the {present[0]} model's arm, but "
                f"--model {requested} needs {ARM_SECTION[requested]}"
            )
        return requested
    if len(present) == 1:
        return present[0]
    if len(present) == 2:
        if recorded in MODELS:
            return recorded
        raise BerthError(f"{pf.path}: holds both [arm] and [extended]; choose the model with "
                         "--model paper|extended")
    return scenario.model


def parameter_sources(scenario: Scenario, pf: ParamFile | None, model: str) -> dict[str, str]:
    """Where each parameter group of a run of ``model`` comes from: the parameter file's
    section, else the scenario's own (said, so that a file without an arm never passes the
    scenario's for a calibrated one)."""
    own = display_path(scenario.path)
    arm = ARM_SECTION[model]
    has = {"[arm]": pf is not None and pf.arm is not None,
           "[extended]": pf is not None and pf.extended is not None,
           "[contact]": pf is not None and pf.contact is not None}
    name = display_path(pf.path) if pf is not None and pf.path is not None else ""
    where = {section: (f"{name} {section}" if present
                       else f"{own} {section}" + (f" (not in {name})" if name else ""))
             for section, present in has.items()}
    out = {"arm": where[arm], "contact": where["[contact]"], "friction": f"{own} [friction]"}
    if model == "extended" or scenario.geometry is not None:
        out["geometry"] = f"{own} [geometry]"
    return out


def sources_line(sources: dict[str, str]) -> str:
    """``parameters: arm from cal.toml [arm], contact from ...``: :func:`parameter_sources` in
    one line, for the output and the FMU's description."""
    return "parameters: " + ", ".join(f"{group} from {where}" for group, where in sources.items())


def penetration_for(pf: ParamFile | None, requested: str | None,
                    scenario: Scenario) -> tuple[str, str | None]:
    """The clamp force source a command runs a parameter file with, and a warning: the one
    it was calibrated with (its ``[calibration] penetration``), else ``--penetration``, else
    the scenario's. ``--penetration`` wins over the record (``berth validate`` scores both
    sources, and ``berth simulate`` must be able to remake either), with a warning that the
    file was calibrated with the other."""
    recorded = calibrated_penetration(pf)
    if recorded is not None and requested is not None and requested != recorded:
        return requested, (f"{pf.path}: calibrated with penetration = {recorded!r}; running "
                           f"{requested!r} as --penetration asks")
    return requested or recorded or scenario.contact.penetration, None


def calibrated_penetration(pf: ParamFile | None) -> str | None:
    """The clamp force source a parameter file was calibrated with (its record), if it says."""
    record = pf.other.get("calibration") if pf is not None else None
    recorded = record.get("penetration") if isinstance(record, dict) else None
    return recorded if isinstance(recorded, str) else None


def load_params(path: Path | str) -> ParamFile:
    """Read a parameter file; each section present is validated like the scenario's (a
    relative path is looked for as :func:`find_config` says)."""
    path = find_config(path)
    root = Table(read_toml(path), path)
    arm = contact = None
    if root.has("arm"):
        t = root.table("arm")
        arm = read_arm(t)
        t.done()
    if root.has("contact"):
        t = root.table("contact")
        contact = ContactLaw(**read_contact_law(t))
        t.done()
    extended = None
    if root.has("extended"):
        t = root.table("extended")
        extended = read_extended_arm(t)
        t.done()
    if arm is None and contact is None and extended is None:
        raise BerthError(f"{path}: none of the sections [arm], [contact], [extended]")
    other = {k: v for k, v in root.data.items() if k not in ("arm", "contact", "extended")}
    _check_plain(other, path, "")
    if root.has("calibration"):
        other["calibration"] = _read_calibration_record(root.table("calibration"))
    return ParamFile(path=path, arm=arm, contact=contact, extended=extended, other=other)


# the [calibration] record berth calibrate writes (report/calibration.py), as validate reads it
CALIBRATION_RECORD = {
    "scenario": str, "traces": list, "trace_sha256": list, "contact_source": str,
    "normalise": str, "channels": str, "seed": int, "cost": float, "iterations": int,
    "evaluations": int, "stopped_by": str, "at_bounds": list, "history": str,
    "polish_cost_before": float, "polish_cost_after": float, "model": str, "penetration": str,
    "polish_failed": str, "versions": dict,
}  # fmt: skip


def _read_calibration_record(t: Table) -> dict[str, Any]:
    """A parameter file's ``[calibration]`` record: the keys validate reports typed (lists are
    of text), any other key kept as it is."""
    record = dict(t.data)
    for key, kind in CALIBRATION_RECORD.items():
        if not t.has(key):
            continue
        if kind is str:
            record[key] = t.str(key)
        elif kind is int:
            record[key] = t.int(key, ge=0)
        elif kind is float:
            record[key] = t.float(key)
        elif kind is dict:
            value = t.data[key]
            if not isinstance(value, dict) or not all(isinstance(v, str) for v in value.values()):
                raise t.fail(key, f"must be a table of version strings, got {show(value)}")
        elif not isinstance(t.data[key], list) or not all(isinstance(x, str) for x in t.data[key]):
            raise t.fail(key, f"must be a list of strings, got {show(t.data[key])}")
    return record


def _check_plain(value: Any, path: Path, where: str) -> None:
    """Refuse what the report and ``--json`` cannot carry: TOML dates and times, non-finite
    numbers, integers beyond 64 bits (in the sections berth keeps but does not read)."""
    import datetime

    stack = [(value, where)]
    while stack:
        node, at = stack.pop()
        if isinstance(node, dict):
            stack.extend((v, f"{at}.{k}" if at else str(k)) for k, v in node.items())
        elif isinstance(node, list):
            stack.extend((v, f"{at}[{i}]") for i, v in enumerate(node))
        elif isinstance(node, datetime.date | datetime.time):
            raise BerthError(f"{path}: {at}: a TOML date or time; give it as a string")
        elif isinstance(node, float) and not math.isfinite(node):
            raise BerthError(f"{path}: {at}: must be finite, got {node}")
        elif isinstance(node, int) and not isinstance(node, bool) and abs(node) > 2**63:
            raise BerthError(f"{path}: {at}: {show(node)} is beyond 64 bits")


def params_text(path: Path, sections: dict[str, dict[str, Any]], merge: bool = True) -> str:
    """The TOML of parameter sections; ``merge`` keeps the other sections of an existing file."""
    import tomli_w

    path = Path(path)
    data: dict[str, Any] = {}
    if merge and path.exists():
        data = read_toml(path)
    data.update(sections)
    return tomli_w.dumps(data)


def write_params(path: Path, sections: dict[str, dict[str, Any]], merge: bool = True) -> None:
    """Write parameter sections as TOML, atomically; ``merge`` keeps the file's other sections."""
    from berthcli.io.atomic import write_text

    write_text(path, params_text(path, sections, merge), what="--out", updates=Path(path))


#: the sections of a parameter file (berth calibrate, fit-contact --out; load_params)
PARAM_SECTIONS = ("arm", "contact", "extended", "calibration")
#: sections only a scenario, mission, campaign or import map has
NOT_PARAM_SECTIONS = ("masses", "window", "initial", "friction", "solver", "geometry", "orbit",
                      "approach", "berthing", "unberthing", "departure", "monte_carlo",
                      "factors", "design", "columns", "csv", "mat", "derive", "auto_window")


def check_params_target(what: str, path: Path) -> None:
    """Refuse, before any work, a parameter file to write into that exists and is not one.

    A berth parameter file parses as TOML, holds only tables at its top level (scenarios,
    missions, campaigns and import maps all have top-level keys: name, scenario, format), at
    least one of :data:`PARAM_SECTIONS`, none of :data:`NOT_PARAM_SECTIONS`; other tables (a
    user's ``[notes]``) are kept by the merge. An empty file is one. Merging replaces whole
    sections and drops comments, so nothing else may be taken for one; nor a device or FIFO
    (the file is merged into, its history written beside it)."""
    from berthcli.io.targets import resolve

    target = resolve(what, Path(path))
    if target.stream:
        raise BerthError(f"{what}: {path} is not a regular file (a device or FIFO); a parameter "
                         "file is merged into a file, with its history beside it")
    if not target.real.exists():
        return
    try:
        data = read_toml(target.real)
    except BerthError as exc:
        raise BerthError(f"{what}: {path} exists and is not a berth parameter file ({exc}); "
                         "give another path") from None
    scalar = next((k for k, v in data.items() if not isinstance(v, dict)), None)
    foreign = next((k for k in data if k in NOT_PARAM_SECTIONS), None)
    if data and (scalar or foreign or not any(k in data for k in PARAM_SECTIONS)):
        why = (f"a top-level key {scalar!r}" if scalar else f"a [{foreign}] section" if foreign
               else "none of " + ", ".join(f"[{s}]" for s in PARAM_SECTIONS))
        raise BerthError(f"{what}: {path} exists and is not a berth parameter file (it has "
                         f"{why}: a scenario, mission or map?); writing would replace its "
                         "sections and comments: give another path")
