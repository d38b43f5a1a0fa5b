"""The ``berth`` command line: options in, library calls out, exit codes (DESIGN §13).

Nothing here computes anything. Heavy modules (numpy, scipy, numba, matplotlib) are imported
inside the commands so that ``berth --help`` stays instant.

Exit codes: 0 success; 2 bad input or usage (one line on stderr); 1 a computation that failed.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path
from typing import Annotated

import typer

from berthcli.errors import BerthError, ComputationError

app = typer.Typer(
    name="berth",
    help="Calibrate and validate a real-time lumped parameter model (LPM) of spacecraft berthing "
    "against multibody traces (Ferrauto et al., IAC 2025).",
    no_args_is_help=True,
    add_completion=False,
    pretty_exceptions_enable=False,
    rich_markup_mode=None,
)



@app.callback()
def _root() -> None:
    """Calibrate and validate a real-time LPM of spacecraft berthing against multibody traces."""


ScenarioOpt = Annotated[
    Path | None,
    typer.Option("--scenario", help="Scenario TOML (default: configs/paper_1mms.toml)."),
]
ParamsOpt = Annotated[
    Path | None, typer.Option("--params", help="Parameter TOML with [arm] and/or [contact].")
]
JsonOpt = Annotated[bool, typer.Option("--json", help="Print one JSON object on stdout.")]


def emit_json(obj: object) -> None:
    """The only thing a ``--json`` command prints on stdout."""
    sys.stdout.write(json.dumps(obj, indent=2, allow_nan=False) + "\n")


def parse_window(text: str | None) -> tuple[float, float] | None:
    """``--window T0:T1`` -> (T0, T1)."""
    if text is None:
        return None
    parts = text.split(":")
    try:
        t0, t1 = (float(p) for p in parts)
    except ValueError:
        raise BerthError(f"--window: expected T0:T1 in seconds, got {text!r}") from None
    if not t0 < t1:
        raise BerthError(f"--window: T0 must be less than T1, got {text!r}")
    return t0, t1


# --------------------------------------------------------------------------------------------
# berth import
# --------------------------------------------------------------------------------------------
@app.command(
    "import",
    epilog="Example: berth import run.csv --map configs/maps/simscape_mm_kN_ms.toml "
    "--out reference_data/run.csv --auto-window",
)
def import_cmd(
    source: Annotated[Path, typer.Argument(help="CSV, MATLAB .mat or tab-separated export.")],
    out: Annotated[Path, typer.Option("--out", help="Canonical trace CSV to write.")],
    map_file: Annotated[
        Path | None, typer.Option("--map", help="Mapping TOML: columns, units, CSV dialect.")
    ] = None,
    window: Annotated[
        str | None, typer.Option("--window", help="Keep T0 <= t <= T1 (seconds), e.g. 6.975:7.0.")
    ] = None,
    auto_window: Annotated[
        bool,
        typer.Option("--auto-window", help="Start at the first sample where a normal force "
                     "exceeds the floor."),
    ] = False,
) -> None:
    """Bring a multibody trace into the canonical SI format (DESIGN §3)."""
    from berthcli.importer import import_trace

    if window is not None and auto_window:
        raise BerthError("--window and --auto-window: give one or the other")
    trace = import_trace(source, map_file, window=parse_window(window), auto_window=auto_window)
    trace.write(out)
    t0, t1 = trace.span
    print(f"wrote {out}: {len(trace)} samples, t = {t0:.6g} to {t1:.6g} s", file=sys.stderr)


# --------------------------------------------------------------------------------------------
# entry point
# --------------------------------------------------------------------------------------------
def main(argv: list[str] | None = None) -> None:
    """Run the app; turn user errors into one line on stderr and exit code 2."""
    try:
        code = app(args=argv, prog_name="berth", standalone_mode=False)
    except BerthError as exc:
        print(f"berth: error: {exc}", file=sys.stderr)
        sys.exit(2)
    except ComputationError as exc:
        print(f"berth: computation failed: {exc}", file=sys.stderr)
        sys.exit(1)
    except (typer.Abort, KeyboardInterrupt):
        print("berth: interrupted", file=sys.stderr)
        sys.exit(130)
    except typer.Exit as exc:
        sys.exit(exc.exit_code)
    except Exception as exc:
        # click/typer usage errors (bad or missing options) carry their own message and code
        if hasattr(exc, "format_message") and hasattr(exc, "exit_code"):
            if type(exc).__name__ == "NoArgsIsHelpError":
                print(exc.format_message(), file=sys.stderr)
                sys.exit(2)
            print(f"berth: error: {exc.format_message()}", file=sys.stderr)
            sys.exit(2 if exc.exit_code == 2 else exc.exit_code)
        raise
    sys.exit(code if isinstance(code, int) else 0)
