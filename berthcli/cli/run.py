"""Running the LPM: ``berth simulate`` (offline, one solver, a trace), ``berth realtime`` (stepped
as a rig steps it) and ``berth export fmu`` (handed to other tools)."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

from berthcli.cli.core import (
    JsonOpt,
    ParamsOpt,
    PenetrationOpt,
    ScenarioOpt,
    StepOpt,
    SubstepsOpt,
    app,
    check_trace_output,
    command_group,
    emit_json,
    input_path,
    integer,
    number,
    say,
    warn,
    wrote,
)


@app.command(
    "simulate",
    short_help="Run the LPM with one solver and write a trace.",
    epilog="Example: berth simulate --trace reference_data/mb_1mms.csv --solver ode23t "
    "--out sim.csv --json",
)
def simulate_cmd(
    out: Annotated[Path, typer.Option("--out", help="Canonical trace CSV to write.")],
    scenario: ScenarioOpt = None,
    params: ParamsOpt = None,
    trace: Annotated[
        Path | None,
        typer.Option("--trace", parser=input_path("--trace"),
                     help="Reference trace: initial state, time grid and penetrations. "
                     "Without it: the scenario's initial velocities, hold penetration."),
    ] = None,
    solver: Annotated[
        str | None,
        typer.Option("--solver", metavar="SOLVER",
                     help="ode23 ode45 ode78 ode113 ode15s ode23s ode23t ode23tb "
                     "kernel, rk4 (the accuracy reference: fixed-step RK4 at 0.25 us, not "
                     "timed by validate), or fixed (free-running: RK4 substeps in fixed "
                     "communication steps, as a rig runs it) (default: the scenario's)."),
    ] = None,
    step: StepOpt = None,
    substeps: SubstepsOpt = None,
    t_end: Annotated[
        float | None,
        typer.Option("--t-end", parser=number("--t-end"),
                     help="End time, s (default: trace or window end)."),
    ] = None,
    model: Annotated[
        str | None,
        typer.Option("--model", metavar="[paper|extended]",
                     help="paper (eq. 7) or extended (12-parameter arm, rotations, "
                     "net clamp force); default: the parameter file's arm section, else the "
                     "scenario's model."),
    ] = None,
    penetration: PenetrationOpt = None,
    json_out: JsonOpt = False,
) -> None:
    """Run the LPM (the paper's equation 7, or the extended model) with one solver and write
    a trace."""
    import berthcli.cli.coop as coop
    from berthcli import api

    check_trace_output(out, [trace, params, scenario])
    if coop.is_coop(scenario):
        coop.refuse({"--params": params, "--solver": None if solver == "fixed" else solver,
                     "--model": model, "--penetration": penetration})
        return coop.simulate(out, scenario, trace, t_end, json_out, solver, step, substeps)
    run = api.simulate(trace=trace, scenario=scenario, params=params, solver=solver,
                       t_end=t_end, model=model, penetration=penetration, step=step,
                       substeps=substeps)
    run.write(out)
    say(run.note)  # only once the run succeeded: bad input gets its one line and nothing else
    warn(run.warnings)
    summary = {**run.summary(), "out": str(out)}
    if json_out:
        emit_json(summary)
    else:
        wrote(f"wrote {out}: {summary['samples']} samples; {run.model} model, "
              f"{summary['solver']} took {summary['wall_s'] * 1e3:.3f} ms for "
              f"{summary['sim_s']:.6g} s simulated")


# --------------------------------------------------------------------------------------------
# berth realtime
# --------------------------------------------------------------------------------------------
ModelOpt = Annotated[
    str | None,
    typer.Option("--model", metavar="[paper|extended]",
                 help="paper (eq. 7) or extended; default: the parameter file's arm "
                 "section, else the scenario's model."),
]
FreeTraceOpt = Annotated[
    Path | None,
    typer.Option("--trace", parser=input_path("--trace"),
                 help="Trace whose first sample is the initial state (nothing else is read); "
                 "without it: the scenario's initial velocities and hold preloads."),
]


@app.command(
    "realtime",
    short_help="Step the free-running LPM as a rig would, timed.",
    epilog="Example: berth realtime --params configs/calibrated_free_joint.toml "
    "--trace reference_data/mb_1mms_long.csv --json",
)
def realtime_cmd(
    scenario: ScenarioOpt = None,
    params: ParamsOpt = None,
    trace: FreeTraceOpt = None,
    model: ModelOpt = None,
    step: StepOpt = None,
    substeps: SubstepsOpt = None,
    steps: Annotated[
        int | None,
        typer.Option("--steps", parser=integer("--steps", 1, "berthcli.realtime:MAX_STEPS"),
                     help="Communication steps to time, 1 to 1e7 (default 1e5)."),
    ] = None,
    rt: Annotated[
        bool, typer.Option("--rt", help="Run the timed loop as a rig's task: SCHED_FIFO, pinned "
                           "to one CPU, memory locked, as far as the OS grants (what it refuses "
                           "is said on stderr).")
    ] = False,
    priority: Annotated[
        int | None,
        typer.Option("--priority", parser=integer("--priority", 1, 99),
                     help="SCHED_FIFO priority with --rt, 1 to 99 (default 80)."),
    ] = None,
    cpu: Annotated[
        int | None,
        typer.Option("--cpu", parser=integer("--cpu", 0, 4095),
                     help="The CPU to pin the loop to with --rt (default: the last one "
                     "this process may use)."),
    ] = None,
    load: Annotated[
        int,
        typer.Option("--load", parser=integer("--load", 0, "berthcli.scheduling:MAX_LOAD"),
                     help="Busy processes competing for the CPUs while the steps are timed, "
                     "started and stopped by berth, 0 to 64."),
    ] = 0,
    json_out: JsonOpt = False,
) -> None:
    """Step the free-running LPM one communication step at a time, as a HIL rig does: wall time
    per step (p50, p99, max), overruns of the step deadline, max error vs the adaptive kernel."""
    import berthcli.cli.coop as coop
    from berthcli import api

    if coop.is_coop(scenario):  # the composition free-running (api.coop_fixed)
        coop.refuse({"--params": params, "--model": model})
    run = api.realtime(trace=trace, scenario=scenario, params=params, model=model, step=step,
                       substeps=substeps, steps=steps, rt=rt, priority=priority, cpu=cpu,
                       load=load)
    warn(run.warnings)
    say(run.note)
    if json_out:
        emit_json(run.summary())
    else:
        print(run.table(), end="")


# --------------------------------------------------------------------------------------------
# berth export fmu
# --------------------------------------------------------------------------------------------
export_app = command_group(
    "export", "Hand the model to other tools: an FMI 2.0 co-simulation FMU built from C.",
    short_help="Hand the model to other tools (an FMU).",
)


@export_app.command(
    "fmu",
    short_help="Build an FMI 2.0 co-simulation FMU of the model.",
    epilog="Example: berth export fmu --params configs/calibrated_free_joint.toml "
    "--trace reference_data/mb_1mms_long.csv --out berth_lpm.fmu; cooperative: berth export "
    "fmu --scenario configs/coop.toml --out coop.fmu",
)
def export_fmu_cmd(
    out: Annotated[Path, typer.Option("--out", help="FMU to write (.fmu).")],
    params: Annotated[
        Path | None, typer.Option("--params", parser=input_path("--params"),
                                  help="Parameter TOML (the free-running calibration; a "
                                  "cooperative scenario names its own).")
    ] = None,
    scenario: ScenarioOpt = None,
    trace: FreeTraceOpt = None,
    model: ModelOpt = None,
    step: StepOpt = None,
    substeps: SubstepsOpt = None,
    json_out: JsonOpt = False,
) -> None:
    """Export the free-running LPM as an FMI 2.0 co-simulation FMU: C sources (model, fixed-step
    RK4, stick-slip logic) built now with the system C compiler for Linux x86-64. With a
    cooperative --scenario, its composed LPM with every grasp free-running."""
    import berthcli.cli.coop as coop
    from berthcli import api
    from berthcli.errors import BerthError
    from berthcli.io.param_files import sources_line
    from berthcli.io.targets import check_output

    check_output("--out", out, [trace, params, scenario])
    if coop.is_coop(scenario):
        for option, value in (("--params", params), ("--model", model)):
            if value is not None:
                raise BerthError(f"{option}: not for a cooperative scenario (the FMU is its "
                                 "composed LPM with the parameters it names; docs/cli.md)")
        fmu = api.export_fmu_coop(out, scenario, trace=trace, step=step, substeps=substeps)
    elif params is None:
        raise BerthError("--params: required (the free-running calibration), unless --scenario "
                         "is a cooperative scenario")
    else:
        fmu = api.export_fmu(out, params=params, trace=trace, scenario=scenario, model=model,
                             step=step, substeps=substeps)
    warn(fmu.warnings)
    wrote(f"wrote {out}: {fmu.identifier}, {len(fmu.variables)} variables")
    say(sources_line(fmu.sources))
    if json_out:
        emit_json({"out": str(out), "identifier": fmu.identifier, "guid": fmu.guid,
                   "parameters": fmu.sources,
                   "variables": [{"name": v.name, "causality": v.causality, "unit": v.unit}
                                 for v in fmu.variables]})
