"""``berth reference generate``: multibody reference traces from the MuJoCo model."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

import berthcli.cli.core as core  # its VERBOSITY as the root options set it
from berthcli.cli.core import (
    JsonOpt,
    ScenarioOpt,
    command_group,
    display,
    emit_json,
    log_lines,
    number,
)

reference_app = command_group(
    "reference", "Multibody reference traces from the MuJoCo model in berthcli/multibody "
    '(optional extra: pip install -e ".[multibody]").',
    short_help="Multibody reference traces from MuJoCo.",
)


@reference_app.command(
    "generate",
    short_help="Run the MuJoCo model and write reference traces.",
    epilog="Example: berth reference generate --scenario configs/paper_1mms.toml "
    "--out reference_data",
)
def reference_generate_cmd(
    out: Annotated[Path, typer.Option("--out", help="Folder to write the traces to.")],
    scenario: ScenarioOpt = None,
    duration: Annotated[
        float | None,
        typer.Option("--duration", parser=number("--duration"),
                     help="Simulated seconds from t0, written as one file mb_<case>.csv. "
                     "Default: the standard set, mb_<case>.csv over the "
                     "scenario's window and mb_<case>_long.csv over 0.5 s."),
    ] = None,
    dt: Annotated[
        float, typer.Option("--dt", parser=number("--dt"), help="Integration step, s.")
    ] = 1e-5,
    sample: Annotated[
        float, typer.Option("--sample", parser=number("--sample"),
                            help="Output sample step, s (a multiple of --dt).")
    ] = 1e-4,
    json_out: JsonOpt = False,
) -> None:
    """Run the MuJoCo berthing model for a scenario; write checked canonical traces."""
    from berthcli import api
    from berthcli.io.atomic import current
    from berthcli.io.traces import sha256_file
    from berthcli.progress import step_status

    with step_status(display(), log_lines()) as show:
        paths = api.generate_reference(out, scenario=scenario, duration=duration, dt=dt,
                                       sample=sample, log=core.VERBOSITY > 0, progress=show)
    if json_out:
        emit_json({"traces": [{"path": str(p), "sha256": sha256_file(current(p))}
                              for p in paths]})  # the files are renamed into place after stdout
