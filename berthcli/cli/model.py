"""The user's model before calibrating: ``berth inspect`` (what berth reads from an MJCF or a
scenario) and ``berth init`` (a starting scenario from a trace)."""

from __future__ import annotations

import functools
import inspect
from pathlib import Path
from typing import Annotated, get_type_hints

import typer

from berthcli.cli.core import JsonOpt, app, emit_json, input_path, warn, wrote
from berthcli.errors import BerthError


def _name(option: str, help: str):
    return Annotated[str | None, typer.Option(option, help=help)]


ChaserOpt = _name("--chaser-body", "MJCF body of the chaser (default chaser).")
TargetOpt = _name("--target-body", "MJCF body of the target (default target).")
EeRootOpt = _name("--ee-root", "Root body of the arm's subtree: the end-effector's mass and "
                  "centre of mass, and the arm chain's first body (default upper_arm).")
RigidRootOpt = _name("--rigid-root", "Root of the part rigid with the gripper: its inertia, "
                     "and the arm chain's last body (default gripper).")
ArmSiteOpt = _name("--arm-site", "Site where the arm acts (default wrist).")
ContactSiteOpt = _name("--contact-site", "Site where the clamps act (default grapple_point).")
JawsOpt = _name("--jaws", "The jaw bodies SX,DX (default jaw_sx,jaw_dx).")
PadsOpt = _name("--pads", "The jaws' sphere pad geoms SX,DX (default pad_sx,pad_dx).")


_NAMING = (("chaser_body", ChaserOpt), ("target_body", TargetOpt), ("ee_root", EeRootOpt),
           ("rigid_root", RigidRootOpt), ("arm_site", ArmSiteOpt),
           ("contact_site", ContactSiteOpt), ("jaws", JawsOpt), ("pads", PadsOpt))


def mjcf_names(jaws: str | None = None, pads: str | None = None,
               **single: str | None) -> dict[str, str]:
    """The naming options given, as ``[geometry]`` keys."""
    names = dict(single)
    for option, value, keys in (("--jaws", jaws, ("jaw_sx", "jaw_dx")),
                                ("--pads", pads, ("pad_sx", "pad_dx"))):
        if value is not None:
            parts = value.split(",")
            if len(parts) != 2 or not all(p.strip() for p in parts):
                raise BerthError(f"{option}: expected two names SX,DX, got {value!r}")
            names |= dict(zip(keys, (p.strip() for p in parts), strict=True))
    for key, value in names.items():
        if value is not None and not value.strip():
            raise BerthError(f"--{key.replace('_', '-')}: an empty name")
    return {k: v for k, v in names.items() if v is not None}


def naming_options(command):
    """The MJCF naming options (``--chaser-body`` ... ``--pads``) in place of ``command``'s
    ``names`` parameter, which receives the given ones as ``[geometry]`` keys (None: none)."""
    signature = inspect.signature(command)
    hints = get_type_hints(command, include_extras=True)
    params = []
    for p in signature.parameters.values():
        if p.name == "names":
            params += [inspect.Parameter(n, p.kind, default=None, annotation=a)
                       for n, a in _NAMING]
        else:
            params.append(p.replace(annotation=hints[p.name]))

    @functools.wraps(command)
    def wrapper(**kwargs):
        given = {n: kwargs.pop(n) for n, _ in _NAMING}
        return command(**kwargs, names=mjcf_names(**given) or None)

    wrapper.__signature__ = signature.replace(parameters=params, return_annotation=None)
    wrapper.__annotations__ = {p.name: p.annotation for p in params} | {"return": None}
    return wrapper


@app.command(
    "inspect",
    short_help="Show what berth reads from a model or a scenario.",
    epilog="Example: berth inspect bundled; berth inspect configs/free_running.toml --json",
)
@naming_options
def inspect_cmd(
    model: Annotated[str, typer.Argument(
        metavar="MODEL", help="MJCF model (.xml; bundled: berthcli/multibody/berthing.xml) or "
        "scenario (.toml).")],
    names: dict[str, str] | None = None,
    json_out: JsonOpt = False,
) -> None:
    """Show what berth reads from a multibody model or a scenario: masses, inertias, offsets,
    each jaw's levers and mode frequency, the arm's chain and its 6 x 6 matrices at the action
    point and at the centre of compliance."""
    from berthcli import api

    input_path("MODEL")(model)
    result = api.inspect(model, names=names)
    warn(result.warnings)
    if json_out:
        emit_json(result.summary())
    else:
        print(result.text(), end="")


@app.command(
    "init",
    short_help="Write a starting scenario for a trace.",
    epilog="Example: berth init reference_data/mb_1mms_long.csv --mjcf bundled --out case.toml",
)
@naming_options
def init_cmd(
    trace: Annotated[Path, typer.Argument(parser=input_path("TRACE"),
                                          help="Canonical trace (and its meta, if any).")],
    mjcf: Annotated[
        str | None,
        typer.Option("--mjcf", help="MJCF model of the run (bundled: "
                     "berthcli/multibody/berthing.xml): masses and geometry; without it they "
                     "are left to fill in."),
    ] = None,
    out: Annotated[
        Path | None,
        typer.Option("--out", help="Scenario TOML to write (default: the trace's name with "
                     ".toml, in the current folder)."),
    ] = None,
    force: Annotated[bool, typer.Option("--force", help="Replace an existing --out.")] = False,
    names: dict[str, str] | None = None,
    json_out: JsonOpt = False,
) -> None:
    """Write a starting scenario for a trace: every value commented with where it came from,
    every unknown marked "FILL IN"."""
    from berthcli import api

    if mjcf is not None:
        input_path("--mjcf")(mjcf)
    result = api.init_scenario(trace, out=out, mjcf=mjcf, names=names)
    result.write(force=force)
    warn(result.warnings)
    if json_out:
        emit_json(result.summary())
    else:
        left = result.placeholders
        todo = (f"fill in the {len(left)} values marked \"FILL IN\": {', '.join(left)}" if left
                else "nothing to fill in")
        wrote(f"wrote {result.out}: a starting scenario; {todo}")
