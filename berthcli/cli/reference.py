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
    integer,
    log_lines,
    number,
    spelled,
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
    step: Annotated[
        float | None,
        typer.Option("--step", parser=number("--step"),
                     help="Output sample step, s (default 1e-4), as simulate's --step."),
    ] = None,
    substeps: Annotated[
        int | None,
        typer.Option("--substeps", parser=integer("--substeps", 1, "berthcli.integrate.fixed:"
                                                  "MAX_SUBSTEPS"),
                     help="MuJoCo integration steps per output step (default: step / 1e-5 s, "
                     "10 at the default step)."),
    ] = None,
    sample: Annotated[
        float | None,
        typer.Option("--sample", parser=number("--sample"), hidden=True,
                     help="Old spelling of --step."),
    ] = None,
    dt: Annotated[
        float | None,
        typer.Option("--dt", parser=number("--dt"), hidden=True,
                     help="Old: the integration step, s (--step / --substeps)."),
    ] = None,
    json_out: JsonOpt = False,
) -> None:
    """Run the MuJoCo berthing model for a scenario; write checked canonical traces."""
    from berthcli import api
    from berthcli.io.atomic import current
    from berthcli.io.traces import sha256_file
    from berthcli.progress import step_status

    sample, dt = _steps(step, substeps, sample, dt)

    with step_status(display(), log_lines()) as show:
        paths = api.generate_reference(out, scenario=scenario, duration=duration, dt=dt,
                                       sample=sample, log=core.VERBOSITY > 0, progress=show)
    if json_out:
        emit_json({"traces": [{"path": str(p), "sha256": sha256_file(current(p))}
                              for p in paths]})  # the files are renamed into place after stdout


def _steps(step: float | None, substeps: int | None, sample: float | None,
           dt: float | None) -> tuple[float, float]:
    """(output step, integration step) from --step/--substeps, or the old --sample/--dt; the
    integration step's range is checked with the rest (berthcli.multibody.generate)."""
    from berthcli.io.model_spec import DEFAULT_DT, DEFAULT_SAMPLE

    out, _ = spelled("--step", step, "--sample", sample)
    spelled("--substeps", substeps, "--dt", dt)  # --dt is the integration step itself
    out = DEFAULT_SAMPLE if out is None else out
    if dt is None:  # without --substeps, MuJoCo's own step (step / 1e-5 substeps)
        dt = out / substeps if substeps is not None else DEFAULT_DT
    return out, dt
