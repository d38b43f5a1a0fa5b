"""What the commands read: a scenario with an optional parameter file, and reference traces.

DESIGN §13: ``--scenario`` defaults to the bundled 1 mm/s case; a TRACE argument overrides the
scenario's trace, and then the window is the trace's own span unless ``--window`` is given. The
scenario's own trace is cut to the scenario's window.
"""

from __future__ import annotations

from pathlib import Path

from berthcli.config import ParamFile, Scenario, load_params, load_scenario
from berthcli.errors import BerthError
from berthcli.traces import Trace, read_trace


def scenario_and_params(
    scenario: Path | None, params: Path | None
) -> tuple[Scenario, ParamFile | None]:
    """The scenario, with the parameter file's sections applied when one is given."""
    sc = load_scenario(scenario)
    if params is None:
        return sc, None
    pf = load_params(params)
    return sc.with_params(pf), pf


def reference_traces(
    scenario: Scenario, paths: list[Path] | None, window: tuple[float, float] | None
) -> list[Trace]:
    """The traces a command works on (see the module docstring)."""
    if not paths:
        if scenario.trace is None:
            raise BerthError(f"{scenario.path}: no trace given and the scenario names none")
        trace = read_trace(scenario.trace)
        t0, t1 = window or (scenario.t0, scenario.t1)
        return [trace.window(t0, t1, where=f"{scenario.path}: [window]" if window is None
                             else "--window")]
    traces = [read_trace(p) for p in paths]
    if window is not None:
        traces = [t.window(*window) for t in traces]
    return traces
