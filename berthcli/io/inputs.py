"""What the commands read: a scenario with an optional parameter file, and reference traces.

``--scenario`` defaults to the scenario the given trace names in its meta (the generator and
``berth simulate`` record it), else to the bundled 1 mm/s case; a TRACE argument overrides the
scenario's trace, and then the window is the trace's own span unless ``--window`` is given. The
scenario's own trace is cut to the scenario's window. Every trace is held to the scenario's
masses and the parameter file's contact law before any work (:func:`checked`,
berthcli/io/physics.py): a contradiction is refused, a smaller disagreement is a warning.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

from berthcli.errors import BerthError, is_file
from berthcli.io.config import (
    DEFAULT_SCENARIO,
    PENETRATIONS,
    ParamFile,
    Scenario,
    bundled,
    display_path,
    load_scenario,
)
from berthcli.io.param_files import load_params
from berthcli.io.physics import Expected, check_balances, trace_units
from berthcli.io.traces import Trace, meta_path, read_trace


@dataclass(frozen=True)
class Inputs:
    """A command's scenario (parameter file applied), the file, its traces, a note saying
    where the scenario came from when the command line did not name it (None otherwise), and
    the warnings of the physics checks (:func:`checked`)."""

    scenario: Scenario
    params: ParamFile | None
    traces: list[Trace]
    note: str | None = None
    warnings: list[str] = field(default_factory=list)
    base: Scenario | None = None  # the scenario as loaded, the parameter file not applied


def scenario_and_params(
    scenario: Scenario | Path | None, params: ParamFile | Path | None
) -> tuple[Scenario, ParamFile | None]:
    """The scenario, with the parameter file's sections applied when one is given (each a
    path, or an object already read: a library caller's own)."""
    sc = _scenario(scenario)
    if params is None:
        return sc, None
    pf = _params(params)
    return sc.with_params(pf), pf


def _scenario(scenario: Scenario | Path | None) -> Scenario:
    return scenario if isinstance(scenario, Scenario) else load_scenario(scenario)


def _params(params: ParamFile | Path) -> ParamFile:
    return params if isinstance(params, ParamFile) else load_params(params)


def with_penetration(scenario: Scenario, penetration: str | None) -> Scenario:
    """The scenario with ``--penetration`` (trace | hold | model) as its clamp force source."""
    from dataclasses import replace

    if penetration is None:
        return scenario
    if penetration not in PENETRATIONS:
        raise BerthError(f"--penetration: must be one of {', '.join(PENETRATIONS)}; got "
                         f"{penetration!r}")
    return replace(scenario, contact=replace(scenario.contact, penetration=penetration))


def named_scenario(trace: Trace) -> Path | None:
    """The scenario file a trace's meta names, if it can be found: the path as recorded
    (relative to the trace's folder or the current one), else a bundled ``configs/`` file of
    that name. ``berth reference generate`` records ``{"file", "name", "sha256"}``, ``berth
    simulate`` the path."""
    entry = trace.meta.get("scenario")
    recorded = entry.get("file") if isinstance(entry, dict) else entry
    if not isinstance(recorded, str) or not recorded.endswith(".toml"):
        return None
    folder = trace.path.parent if trace.path is not None else Path.cwd()
    try:  # a name no file system holds (too long, a NUL) names no scenario either
        for candidate in (folder / recorded, Path(recorded), folder.parent / "configs" / recorded,
                          bundled(f"configs/{Path(recorded).name}")):
            if is_file(candidate):
                return candidate
    except (OSError, ValueError):
        pass
    return None


def command_inputs(
    scenario: Scenario | Path | None,
    params: ParamFile | Path | None,
    traces: list[Trace | Path] | None,
    window: tuple[float, float] | None,
) -> Inputs:
    """Traces, scenario and parameter file of a command (see the module docstring); each a
    path, or an object already read."""
    read = [t if isinstance(t, Trace) else read_trace(t) for t in traces or []]
    note = None
    if scenario is None and read:
        named = {named_scenario(t) for t in read} - {None}
        if len(named) == 1 and all(named_scenario(t) is not None for t in read):
            scenario = named.pop()
            if scenario.resolve() != bundled(DEFAULT_SCENARIO).resolve():
                note = (f"scenario {display_path(scenario)}: the one {read[0].path.name} names "
                        "(give --scenario to choose another)")
        else:
            why = ("the traces name different scenarios" if named else
                   f"{read[0].path.name} names none" if len(read) == 1 else
                   "the traces name none")
            note = (f"scenario: the default {DEFAULT_SCENARIO}, the bundled 1 mm/s case (masses, "
                    f"friction, settings), since {why}; give --scenario S.toml for your model")
    base = _scenario(scenario)
    pf = _params(params) if params is not None else None
    sc = base.with_params(pf) if pf is not None else base
    if not read:
        read, window = [scenario_trace(sc, window)], None
    warnings = [w for t in read for w in checked(t, sc, pf)]
    return Inputs(sc, pf, [t.window(*window) for t in read] if window else read, note, warnings,
                  base)


def expected(scenario: Scenario | None, params: ParamFile | None = None) -> Expected:
    """What a trace is held to: the scenario's masses, the parameter file's [contact] law."""
    law = None
    if params is not None and params.contact is not None:
        law = {k: getattr(params.contact, k) for k in ("k_sx", "c_sx", "k_dx", "c_dx")}
    return Expected(
        scenario.masses if scenario is not None else None,
        display_path(scenario.path) if scenario is not None else "",
        law, display_path(params.path) if params is not None and params.path else "")


def checked(trace: Trace, scenario: Scenario | None, params: ParamFile | None = None
            ) -> list[str]:
    """The warnings of a trace held to the scenario's masses and the parameter file's contact
    law (momentum, the target's force balance, k·δ + c·δ̇); a contradiction raises. Every
    trace a command runs the LPM on passes here, so a trace of another layout is refused here
    (:func:`require_three_body`)."""
    require_three_body(trace)
    where = str(trace.path) if trace.path is not None else "trace"
    warnings, _ = check_balances(where, trace.data, expected(scenario, params),
                                 trace_units(trace.meta))
    return warnings

def scenario_trace(scenario: Scenario, window: tuple[float, float] | None = None) -> Trace:
    """The scenario's own trace, cut to ``window`` (default: the scenario's [window])."""
    if scenario.trace is None:
        raise BerthError(f"{scenario.path}: no trace given and the scenario names none")
    t0, t1 = window or (scenario.t0, scenario.t1)
    where = f"{scenario.path}: [window]" if window is None else "--window"
    return read_trace(scenario.trace).window(t0, t1, where=where)


def require_three_body(trace: Trace) -> None:
    """Refuse, in one line, a trace whose layout is not the three-body one (chaser, target, ee;
    one arm, one grasp, no capture time): every model runs that layout alone (docs/formats.md;
    which model runs depends on the command, --model and the parameter file, so none is named)."""
    layout = trace.layout
    if layout.is_three_body:
        return
    where = str(trace.path) if trace.path is not None else "trace"
    source = f"layout in {meta_path(trace.path)}" if trace.path is not None else "its layout"
    raise BerthError(f"{where}: {layout.describe()} ({source}); the LPM (models paper and "
                     "extended) runs the three-body layout (chaser, target, ee); a cooperative "
                     "trace runs with a cooperative scenario (--scenario configs/coop.toml, "
                     "docs/cli.md)")
