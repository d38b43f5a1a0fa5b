"""``berth mission``: the hybrid mission timeline, one run or a Monte Carlo campaign."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

from berthcli.cli.core import (
    JsonOpt,
    SchedulerOpt,
    WorkersOpt,
    app,
    display,
    emit_json,
    input_path,
    integer,
    log_lines,
    warn,
    wrote,
)
from berthcli.errors import BerthError


@app.command(
    "mission",
    short_help="Run the hybrid mission timeline, or its Monte Carlo.",
    epilog="Example: berth mission --scenario configs/mission_leo.toml --out results/mission_leo",
)
def mission_cmd(
    scenario: Annotated[
        Path | None,
        typer.Option("--scenario", parser=input_path("--scenario"),
                     help="Mission TOML (default: configs/mission_leo.toml)."),
    ] = None,
    out: Annotated[
        Path | None,
        typer.Option("--out", help="Output folder (default: results/mission_<name>/, with "
                     "--monte-carlo results/mission_<name>_mc/)."),
    ] = None,
    monte_carlo: Annotated[
        int | None,
        typer.Option("--monte-carlo", parser=integer("--monte-carlo", 1,
                                                     "berthcli.mission.montecarlo:MAX_RUNS"),
                     help="Run N missions under approach dispersions ([monte_carlo] of the "
                     "mission TOML) on Dask; write runs.csv, summary.json, montecarlo.png."),
    ] = None,
    params: Annotated[
        Path | None,
        typer.Option("--params", parser=input_path("--params"),
                     help="Parameter file whose LPM runs the contact phase, free-running "
                     "(default: the mission file's params, in the bundled missions the "
                     "free-running stand-in configs/calibrated_free_joint.toml)."),
    ] = None,
    seed: Annotated[
        int | None,
        typer.Option("--seed", parser=integer("--seed", 0, "berthcli.io.config:MAX_SEED"),
                     help="Seed of the Monte Carlo draws (run i draws from [seed, i]); default "
                     "2025, berth's one default seed (calibrate's too)."),
    ] = None,
    workers: WorkersOpt = None,
    scheduler: SchedulerOpt = None,
    json_out: JsonOpt = False,
) -> None:
    """Run the hybrid mission timeline: approach, arm, contact (LPM), berthing, unberthing,
    departure; write the timeline, event log and figures, print each phase's real-time factor."""
    from berthcli import api
    from berthcli.mission import realtime_table

    if monte_carlo is None:
        for option, given in (("--seed", seed is not None), ("--workers", workers is not None),
                              ("--scheduler", scheduler is not None)):
            if given:
                raise BerthError(f"{option}: only with --monte-carlo N")
    else:
        from berthcli.campaign.engine import check_workers

        check_workers(workers, scheduler)
        mc, folder = api.mission_monte_carlo(monte_carlo, scenario=scenario, out=out, seed=seed,
                                             workers=workers, scheduler=scheduler, params=params)
        stats = mc.statistics()
        if json_out:
            emit_json(mc.summary())
        else:
            print(f"capture success {stats['successes']}/{stats['runs']}; peak clamp force "
                  + (f"p50 {stats['peak_clamp_force_N']['p50']:.4g} N, max "
                     f"{stats['peak_clamp_force_N']['max']:.4g} N"
                     if stats["peak_clamp_force_N"] else "-"))
        wrote(f"wrote {folder}")
        return

    from berthcli.progress import step_status

    with step_status(display(), log_lines()) as show:
        result, folder = api.mission(scenario, out, log=show, params=params)
    warn(result.warnings)
    from berthcli.mission.coop import CoopResult

    if isinstance(result, CoopResult):
        from berthcli.mission.coop_mission import event_table
        from berthcli.mission.coop_mission import summary as coop_summary

        text, summary_of = event_table, coop_summary
    else:
        from berthcli.mission.output import summary as summary_of

        text = realtime_table
    if json_out:
        emit_json({**summary_of(result), "out": str(folder)})
    else:
        print(text(result))
    wrote(f"wrote {folder}")
