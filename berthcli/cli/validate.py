"""``berth validate``: the LPM against its references (R², solver timing, figures, reports)."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

from berthcli.cli.core import (
    JsonOpt,
    PenetrationOpt,
    ScenarioOpt,
    app,
    display,
    emit_json,
    input_path,
    integer,
    log_lines,
    parse_window,
    say,
    spelled,
    warn,
    wrote,
)


@app.command(
    "validate",
    short_help="Score the LPM against its references (Tables 4-7).",
    epilog="Examples: berth validate --report (every bundled scenario, with the cross hold-out); "
    "berth validate --scenario configs/paper_1mms.toml --holdout reference_data/mb_3mms.csv "
    "--solvers ode23t,kernel --repeats 5 --out results/try --json",
)
def validate_cmd(
    trace: Annotated[
        Path | None,
        typer.Argument(parser=input_path("TRACE"),
                       help="Reference trace (default: the scenario's, over its window)."),
    ] = None,
    scenario: ScenarioOpt = None,
    params: Annotated[
        Path | None,
        typer.Option("--params", parser=input_path("--params"),
                     help="Parameter TOML to validate (default: the scenario's shipped "
                     "calibrated file, its params key, else its own [arm]/[contact])."),
    ] = None,
    window: Annotated[
        str | None, typer.Option("--window", help="T0:T1 in seconds, cuts the trace.")
    ] = None,
    solvers: Annotated[
        str | None,
        typer.Option("--solvers", metavar="SOLVER,...",
                     help="Comma-separated solvers to time (default: all, "
                     "ode23 ode45 ode78 ode113 ode15s ode23s ode23t ode23tb kernel)."),
    ] = None,
    repeats: Annotated[
        int,
        typer.Option("--repeats", parser=integer("--repeats", 1, "berthcli.validate:MAX_REPEATS"),
                     help="Timed runs per solver, 1 to 1000 (Table 7: 5)."),
    ] = 5,
    report: Annotated[
        bool,
        typer.Option("--report", help="Write the report folder: results/ (every bundled "
                     "scenario), results/<scenario>/ (or results/<trace stem>/ for a TRACE), or "
                     "--out."),
    ] = False,
    out: Annotated[
        Path | None,
        typer.Option("--out", help="Report folder (implies --report); with every "
                     "bundled scenario, the folder that gets one subfolder per scenario and a "
                     "README.md. A folder berth did not write is refused; files you added to "
                     "one it did are kept."),
    ] = None,
    report_dir: Annotated[
        Path | None, typer.Option("--report-dir", hidden=True, help="Old spelling of --out.")
    ] = None,
    penetration: PenetrationOpt = None,
    holdout: Annotated[
        list[Path] | None,
        typer.Option("--holdout", parser=input_path("--holdout"),
                     help="Also score the same parameters on this trace (not calibrated on it); "
                     "may be given several times."),
    ] = None,
    json_out: JsonOpt = False,
) -> None:
    """R² of the LPM against the reference, solver timing (Table 7), figures and reports.

    With no TRACE, --scenario, --params, --holdout or --window: every bundled scenario with its
    shipped calibrated parameters, each also scored on the other's trace (cross hold-out).
    """
    import berthcli.cli.coop as coop
    from berthcli import api
    from berthcli.validate import parse_solvers

    if coop.is_coop(scenario):
        coop.refuse({"--params": params, "--window": window, "--solvers": solvers,
                     "--repeats": repeats if repeats != 5 else None,
                     "--report-dir": report_dir})
        folder = out if out is not None else (Path("results") / "coop" if report else None)
        return coop.validate(scenario, [*([trace] if trace else []), *(holdout or [])], folder,
                             json_out, penetration)
    parse_solvers(solvers)  # a bad name is refused before any trace is read
    report_dir, option = spelled("--out", out, "--report-dir", report_dir)
    cases = api.validation_cases(trace, scenario=scenario, params=params,
                                 window=parse_window(window), holdout=holdout,
                                 penetration=penetration)
    partial = api.ValidationRun([], *cases)
    if report or report_dir is not None:
        from berthcli.io.atomic import check_owned

        check_owned(option, partial.report_folder(report_dir))
    from berthcli.progress import step_status

    with step_status(display(), log_lines()) as show:
        run = api.validate(solvers=solvers, repeats=repeats, progress=show, cases=cases)
    folders = run.write_report(report_dir) if report or report_dir is not None else []
    for note in run.notes:
        say(note)  # only once the run (and its report) succeeded, as every note
    warn(run.warnings)
    for folder in folders:
        wrote(f"wrote {folder}/")
    if json_out:
        emit_json(run.summary())
    else:
        print(run.console(), end="")
