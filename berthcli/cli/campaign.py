"""``berth campaign``: multibody references over the operating envelope, their envelope report."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

from berthcli.cli.core import (
    _WROTE,
    JsonOpt,
    SchedulerOpt,
    WorkersOpt,
    command_group,
    display,
    emit_json,
    input_path,
    log_lines,
    warn,
    wrote,
)
from berthcli.errors import ComputationError

campaign_app = command_group(
    "campaign", "Campaigns over the operating envelope: multibody references of a seeded design on "
    "Dask, and the envelope report of a parameter file.",
    short_help="Campaigns over the operating envelope.",
)


@campaign_app.command(
    "generate",
    short_help="Multibody references of a seeded design, on Dask.",
    epilog="Example: berth campaign generate configs/campaign_envelope.toml --out "
    "results/envelope --workers 2 --json",
)
def campaign_generate_cmd(
    campaign: Annotated[Path, typer.Argument(parser=input_path("CAMPAIGN"),
                                             help="Campaign TOML (design and factors).")],
    out: Annotated[Path, typer.Option("--out", help="Campaign folder: one trace per case, "
                                      "manifest.csv, campaign.json.")],
    workers: WorkersOpt = None,
    scheduler: SchedulerOpt = None,
    json_out: JsonOpt = False,
) -> None:
    """Run the MuJoCo reference of every case of a campaign; re-runs skip finished cases."""
    from berthcli import api
    from berthcli.io import atomic
    from berthcli.io.targets import own_folder
    from berthcli.progress import step_status

    own_folder(out)  # a re-run reads its own traces and manifest, then rewrites them
    with step_status(display(), log_lines()) as show, atomic.immediate():  # each case kept
        run = api.campaign_generate(campaign, out, workers=workers, scheduler=scheduler,
                                    log=show)
    summary = run.summary()
    if json_out:
        emit_json(summary)
    else:
        _WROTE.append(f"{len(run.ran)} ran, {len(run.skipped)} skipped, {len(run.failed)} "
                      f"failed of {summary['cases']} cases; wrote {out}/manifest.csv")
    if run.failed:
        first = run.failed[0]
        raise ComputationError(f"{len(run.failed)} of {summary['cases']} cases failed "
                               f"({first}: {run.rows[first]['error']}); {out}/manifest.csv "
                               "records each")


@campaign_app.command(
    "validate",
    short_help="Score the LPM on every case of a campaign.",
    epilog="Example: berth campaign validate results/envelope --params "
    "configs/calibrated_extended_joint.toml --out reports/envelope --json",
)
def campaign_validate_cmd(
    dir: Annotated[Path, typer.Argument(parser=input_path("DIR"),  # named DIR in docs/cli.md
                                        help="Campaign folder (berth campaign generate).")],
    params: Annotated[
        Path | None,
        typer.Option("--params", parser=input_path("--params"),
                     help="Parameter TOML to score (default: the scenario's shipped files; "
                     "a cooperative scenario's params)."),
    ] = None,
    scenario: Annotated[
        Path | None,
        typer.Option("--scenario", parser=input_path("--scenario"),
                     help="LPM scenario (geometry, solver, contact law); default: the "
                     "campaign's. Each case's factors are applied to it. A cooperative "
                     "campaign needs a cooperative LPM scenario (configs/coop.toml)."),
    ] = None,
    out: Annotated[
        Path | None,
        typer.Option("--out", help="Report folder: README.md, report.html, heat maps, "
                     "envelope CSV, summary.json."),
    ] = None,
    json_out: JsonOpt = False,
) -> None:
    """Score one parameter set on every case of a campaign: absolute and deformation figures
    per case, both clamp force sources, and the envelope report."""
    from berthcli import api

    if out is not None:
        from berthcli.io.atomic import check_owned

        check_owned("--out", out)
    env = api.campaign_validate(dir, params=params, scenario=scenario)
    warn(env.warnings)
    from berthcli.report import envelope as report
    from berthcli.report.envelope import summary

    if out is not None:
        report.write_report(env, out)
        wrote(f"wrote {out}/")
    if json_out:
        emit_json(summary(env))
    else:
        print(report.console(env), end="")
