"""Calibration: ``berth calibrate`` (PSO on the arm's stiffness and damping) and ``berth identify``
(which of the calibrated parameters the traces pin down)."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

from berthcli.cli.core import (
    JsonOpt,
    ParamsOpt,
    PenetrationOpt,
    ScenarioOpt,
    StartsOpt,
    TracesArg,
    app,
    display,
    emit_json,
    input_path,
    integer,
    log_lines,
    number,
    parse_stages,
    parse_window,
    say,
    warn,
    wrote,
)
from berthcli.errors import BerthError

# the swarm of berth calibrate: its size, when it stops, its seed, restarts and polish
ParticlesOpt = Annotated[
    int | None,
    typer.Option("--particles", parser=integer("--particles", 2,
                                               "berthcli.io.config:MAX_PARTICLES"),
                 help="Swarm size, 2 to 10000 (default: the scenario's)."),
]
IterationsOpt = Annotated[
    int | None,
    typer.Option("--iterations", parser=integer("--iterations", 1,
                                                "berthcli.io.config:MAX_ITERATIONS"),
                 help="At most this many PSO iterations, 1 to 1e6."),
]
FtolOpt = Annotated[
    float | None,
    typer.Option("--ftol", parser=number("--ftol", ge=0.0),
                 help="Relative change of the best cost that counts as a stall, >= 0."),
]
StallOpt = Annotated[
    int | None,
    typer.Option("--stall", parser=integer("--stall", 1, "berthcli.io.config:MAX_ITERATIONS"),
                 help="Stop after this many stalled iterations, 1 to 1e6."),
]
SwarmSeedOpt = Annotated[
    int | None,
    typer.Option("--seed", parser=integer("--seed", 0, "berthcli.io.config:MAX_SEED"),
                 help="Seed of the swarm, 0 to 2^32 - 1."),
]
RestartsOpt = Annotated[
    int,
    typer.Option("--restarts", parser=integer("--restarts", 1,
                                              "berthcli.fit.calibrate:MAX_RESTARTS"),
                 help="Independently seeded swarms, 1 to 100; the spread of each parameter "
                 "across them is reported."),
]
PolishOpt = Annotated[
    bool | None,
    typer.Option("--polish/--no-polish", help="Refine the best particle by least squares "
                 "within the bounds (default: the scenario's, on)."),
]
FixOpt = Annotated[
    list[str] | None,
    typer.Option("--fix", help="NAME[=VALUE]: hold a parameter out of the search at VALUE "
                 "(default: the scenario's or --params' value); repeatable; names as the "
                 "tables print them (k_RX, K_t,x, K_g,y)."),
]
BoundsOpt = Annotated[
    list[str] | None,
    typer.Option("--bounds", help="NAME=LO:HI: search a parameter between LO and HI (its unit) "
                 "instead of the scenario's [calibration] bounds; repeatable."),
]


def parse_fix(items: list[str] | None) -> dict[str, float | None]:
    """``--fix NAME[=VALUE]`` (repeatable) -> {NAME: VALUE or None}."""
    from berthcli.io.numtext import parse_float

    out: dict[str, float | None] = {}
    for item in items or []:
        name, eq, value = item.partition("=")
        name = name.strip()
        if not name:
            raise BerthError(f"--fix: expected NAME or NAME=VALUE, got {item!r}")
        if name in out:
            raise BerthError(f"--fix {name}: given twice")
        try:
            out[name] = parse_float(value.strip()) if eq else None
        except ValueError:
            raise BerthError(f"--fix {name}: VALUE must be a finite number, got "
                             f"{value!r}") from None
    return out


def parse_bounds(items: list[str] | None) -> dict[str, tuple[float, float]]:
    """``--bounds NAME=LO:HI`` (repeatable) -> {NAME: (LO, HI)}."""
    from berthcli.io.numtext import parse_float

    out: dict[str, tuple[float, float]] = {}
    for item in items or []:
        name, _, span = item.partition("=")
        name = name.strip()
        try:
            lo, hi = (parse_float(x.strip()) for x in span.split(":"))
        except ValueError:
            raise BerthError(f"--bounds: expected NAME=LO:HI, two finite numbers, got "
                             f"{item!r}") from None
        if not name:
            raise BerthError(f"--bounds: expected NAME=LO:HI, got {item!r}")
        if name in out:
            raise BerthError(f"--bounds {name}: given twice")
        out[name] = (lo, hi)
    return out


@app.command(
    "calibrate",
    short_help="Calibrate the arm's stiffness and damping by PSO (Section 4).",
    epilog="Example: berth calibrate reference_data/mb_1mms.csv --out configs/calibrated.toml "
    "--json. Several traces: one parameter set, the objective summed.",
)
def calibrate_cmd(
    traces: TracesArg = None,
    scenario: ScenarioOpt = None,
    params: ParamsOpt = None,
    model: Annotated[
        str | None,
        typer.Option("--model", metavar="[paper|extended]",
                     help="paper (eq. 7, 6 arm parameters) or extended (docs/models.md, "
                     "12 diagonal arm parameters, or 12 scales of the matrix arm; 6 more with "
                     "the grasp); default: the scenario's."),
    ] = None,
    particles: ParticlesOpt = None,
    iterations: IterationsOpt = None,
    ftol: FtolOpt = None,
    stall: StallOpt = None,
    seed: SwarmSeedOpt = None,
    normalise: Annotated[
        str | None, typer.Option("--normalise", metavar="[none|variance|group]",
                                    help="The objective's channel weights.")
    ] = None,
    channels: Annotated[str | None, typer.Option("--channels", metavar="[all|positions]",
                                                          help="The channels fitted.")] = None,
    restarts: RestartsOpt = 1,
    polish: PolishOpt = None,
    window: Annotated[str | None, typer.Option("--window", help="T0:T1 in seconds.")] = None,
    stages: Annotated[
        str | None,
        typer.Option("--stages", help="SWARM_S,POLISH_S: the swarm over the first SWARM_S "
                     "seconds of each trace, then the polish over its first POLISH_S on "
                     "positions and deformation (docs/validation.md), e.g. 0.025,0.5."),
    ] = None,
    penetration: PenetrationOpt = None,
    campaign: Annotated[
        Path | None,
        typer.Option("--campaign", parser=input_path("--campaign"),
                     help="Campaign folder (berth campaign generate): fit jointly on its "
                     "--train cases, score the rest."),
    ] = None,
    train: Annotated[
        str | None,
        typer.Option("--train", help="With --campaign: a FRACTION in (0, 1) of the finished "
                     "cases (seeded draw) or a comma-separated LIST of case names."),
    ] = None,
    identifiability: Annotated[
        bool,
        typer.Option("--identifiability", help="Then analyse the optimum: Fisher information "
                     "under a stated noise model, a profile per parameter, the multi-start "
                     "spread (as berth identify)."),
    ] = False,
    starts: StartsOpt = 6,
    fix: FixOpt = None,
    bounds: BoundsOpt = None,
    out: Annotated[
        Path | None,
        typer.Option("--out", help="Parameter TOML to write ([arm], [contact], [calibration]); "
                     "the convergence history goes beside it (.history.csv, .convergence.png)."),
    ] = None,
    json_out: JsonOpt = False,
) -> None:
    """PSO on the arm's stiffness and damping: 6 parameters for the paper's model, 12 for the
    extended model (18 with the grasp), as in the paper's Section 4 (Tables 4 and 6)."""
    import berthcli.cli.coop as coop

    if coop.is_coop(scenario):  # every option by name: the ones it does not take are refused
        return coop.calibrate(**{k: v for k, v in locals().items() if k != "coop"})
    from berthcli import api
    from berthcli.io.targets import check_output
    fixed, searched = parse_fix(fix), parse_bounds(bounds)
    if out is not None:  # --out may be the --params file (updated), never a trace or scenario
        from berthcli.io.param_files import check_params_target

        out_file, *beside = api.output_files(out)
        check_output("--out", out_file, [*(traces or []), scenario], companions=beside)
        check_params_target("--out", out_file)
    from berthcli.progress import iteration_bar
    with iteration_bar("PSO", display(), log_lines()) as show:
        result = api.calibrate(
            traces, scenario=scenario, params=params, window=parse_window(window),
            penetration=penetration, model=model, particles=particles, iterations=iterations,
            stall=stall, ftol=ftol, seed=seed, normalise=normalise, channels=channels,
            restarts=restarts, polish=polish, progress=show, stages=parse_stages(stages),
            campaign=campaign, train=train, identifiability=identifiability, starts=starts,
            fix=fixed, bounds=searched,
        )  # fmt: skip
    summary = result.summary()
    if out is not None:  # first: a write that fails is the one line on stderr
        result.write(out)
        mean = summary["mean_r2_position"]
        files = ", ".join(p.name for p in api.output_files(out)[1:])
        wrote(f"wrote {out} ({files} beside it): {result.calibration.space.model} model, "
              f"cost {result.calibration.cost:.6g}, mean R² of positions "
              + ("undefined" if mean is None else f"{mean:.4f}"))
    say(result.contact_note)
    warn(result.warnings)
    for note in result.notes:
        say(note)
    if json_out:
        emit_json(summary)
    else:
        print(result.table())


# --------------------------------------------------------------------------------------------
# berth identify
# --------------------------------------------------------------------------------------------
@app.command(
    "identify",
    short_help="Say which calibrated parameters the traces pin down.",
    epilog="Example: berth identify reference_data/mb_1mms.csv --params "
    "configs/calibrated_extended_joint.toml --json",
)
def identify_cmd(
    traces: TracesArg = None,
    scenario: ScenarioOpt = None,
    params: ParamsOpt = None,
    model: Annotated[str | None, typer.Option("--model", metavar="[paper|extended]",
                                              help="Default: the parameter file's.")] = None,
    penetration: PenetrationOpt = None,
    window: Annotated[str | None, typer.Option("--window", help="T0:T1 in seconds.")] = None,
    starts: StartsOpt = 6,
    seed: Annotated[
        int | None,
        typer.Option("--seed", parser=integer("--seed", 0, "berthcli.io.config:MAX_SEED"),
                     help="Seed of the Sobol starts (default: the scenario's calibration seed)."),
    ] = None,
    json_out: JsonOpt = False,
) -> None:
    """Which calibrated arm parameters the traces pin down: Fisher information at the optimum
    under a stated noise model, a profile per parameter, the multi-start spread."""
    from berthcli import api
    from berthcli.progress import step_status
    from berthcli.report.identifiability import markdown

    with step_status(display(), log_lines()) as show:
        result = api.identify(traces, scenario=scenario, params=params, model=model,
                              penetration=penetration, window=parse_window(window),
                              starts=starts, seed=seed, progress=show)
    warn(result["warnings"])
    if json_out:
        emit_json({"identifiability": result})
    else:
        print(markdown(result, f"Identifiability: {result['model']} model on "
                               + ", ".join(Path(t).name for t in result["traces"])), end="")
