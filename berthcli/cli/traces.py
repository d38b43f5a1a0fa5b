"""Traces in: ``berth import`` (a multibody export into the canonical format) and ``berth
fit-contact`` (the contact law fitted to a trace)."""

from __future__ import annotations

import os
import sys
from pathlib import Path
from typing import Annotated

import typer

from berthcli.cli.core import (
    JsonOpt,
    ScenarioOpt,
    app,
    check_trace_output,
    emit_json,
    input_path,
    number,
    parse_window,
    say,
    warn,
    wrote,
)
from berthcli.errors import BerthError


@app.command(
    "import",
    short_help="Bring a multibody export into the canonical trace.",
    epilog="Example: berth import run.csv --map configs/maps/simscape_mm_kN_ms.toml "
    "--out reference_data/run.csv --auto-window",
)
def import_cmd(
    source: Annotated[Path, typer.Argument(parser=input_path("SOURCE"),
                                    help="CSV, MATLAB .mat or tab-separated export.")],
    out: Annotated[Path, typer.Option("--out", help="Canonical trace CSV to write.")],
    map_file: Annotated[
        Path | None,
        typer.Option("--map", parser=input_path("--map"),
                     help="Mapping TOML: columns, units, CSV dialect."),
    ] = None,
    window: Annotated[
        str | None, typer.Option("--window", help="Keep T0 <= t <= T1 (seconds), e.g. 6.975:7.0.")
    ] = None,
    auto_window: Annotated[
        bool,
        typer.Option("--auto-window", help="Start at the first sample where a normal force "
                     "exceeds the floor."),
    ] = False,
    scenario: Annotated[
        Path | None,
        typer.Option("--scenario", parser=input_path("--scenario"),
                     help="Scenario TOML whose masses the trace must keep: its total momentum "
                     "and the target's force balance are checked."),
    ] = None,
    params: Annotated[
        Path | None,
        typer.Option("--params", parser=input_path("--params"),
                     help="Parameter TOML whose [contact] k, c the trace's forces must follow "
                     "on its own penetrations."),
    ] = None,
    json_out: JsonOpt = False,
) -> None:
    """Bring a multibody trace into the canonical SI format (docs/formats.md)."""
    from berthcli import api

    check_trace_output(out, [source, map_file, scenario, params])
    trace = api.import_trace(source, map_file, window=parse_window(window),
                             auto_window=auto_window, scenario=scenario, params=params)
    trace.write(out)
    warn(trace.meta["warnings"])
    t0, t1 = trace.span
    checks = trace.meta["import_checks"]
    unchecked = "" if scenario is not None else "; not momentum or force balance (no --scenario)"
    wrote(f"wrote {out}: {len(trace)} samples, t = {t0:.6g} to {t1:.6g} s; checked "
          f"{', '.join(checks)}{unchecked}")
    if json_out:
        emit_json({"out": str(out), "samples": len(trace), "t0": t0, "t1": t1,
                   "columns": list(trace.data), "warnings": list(trace.meta["warnings"]),
                   "checks": list(checks)})


# --------------------------------------------------------------------------------------------
# berth fit-contact
# --------------------------------------------------------------------------------------------
@app.command(
    "fit-contact",
    short_help="Fit each clamp's contact stiffness and damping (eq. 2).",
    epilog="Example: berth fit-contact reference_data/mb_1mms.csv --fit-alpha "
    "--out params.toml --plot contact.png",
)
def fit_contact_cmd(
    trace: Annotated[
        Path,
        typer.Argument(parser=input_path("TRACE"),
                       help="Canonical trace CSV (uses fn_*, pen_*, pen_rate_* per clamp)."),
    ],
    scenario: ScenarioOpt = None,
    alpha: Annotated[
        float | None,
        typer.Option("--alpha", parser=number("--alpha"),
                     help="Damping ratio c/k of eq. (11), s (default: the scenario's "
                     "contact.alpha, 6.17e-8 s for the paper's cases)."),
    ] = None,
    fit_alpha: Annotated[
        bool,
        typer.Option("--fit-alpha", help="Fit k and c jointly by least squares, eq. (10), with "
                     "no fixed alpha, beside the ratio fit; its k and c are the result and the "
                     "file's alpha is the mean of the two clamps' implied c/k."),
    ] = False,
    out: Annotated[
        Path | None,
        typer.Option("--out", help="Parameter TOML to write the [contact] section to (other "
                     "sections of an existing file are kept)."),
    ] = None,
    plot: Annotated[
        Path | None,
        typer.Option("--plot", help="Figure (.png, .pdf, .svg, ...): measured vs fitted force "
                     "and the histogram of k_t, per clamp."),
    ] = None,
    json_out: JsonOpt = False,
) -> None:
    """Contact stiffness and damping per clamp from a trace, as in the paper's Section 5
    (equations 10 to 12)."""
    import berthcli.cli.coop as coop

    if coop.is_coop(scenario) or coop.is_nbody_trace(trace):  # every grasp of an N-body trace
        coop.refuse({"--out": out, "--plot": plot})
        return coop.fit_contact(trace, scenario, alpha, fit_alpha, json_out)
    from berthcli import api
    from berthcli.io.param_files import check_params_target
    from berthcli.io.targets import check_output
    from berthcli.report.contact_fit import plot_format

    if out is not None:  # a parameter file to merge into, never the trace or the scenario
        check_output("--out", out, [trace, scenario])
        check_params_target("--out", out)
    if plot is not None:
        check_output("--plot", plot, [trace, scenario])
        if out is not None and Path(os.path.abspath(plot)) == Path(os.path.abspath(out)):
            raise BerthError(f"--plot: {plot} is also --out; give two files")
        plot_format(plot)
    fit = api.fit_contact(trace, scenario=scenario, alpha=alpha, fit_alpha=fit_alpha)
    warn(fit.warnings)
    if out is not None:
        fit.write(out)  # refuses a fit that is not one, before anything is written
        how = "least squares; alpha = mean implied c/k" if fit_alpha else "ratio fit"
        wrote(f"wrote {out} [contact] ({how})")
    warn(f"{trace}: {problem}: not a fit" for problem in fit.problems)
    if plot is not None:
        fit.plot(plot)
        wrote(f"wrote {plot}")
    say(fit.note)
    if json_out:
        emit_json(fit.summary())
    else:
        sys.stdout.write(fit.table())
