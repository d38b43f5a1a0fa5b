"""What every ``berth`` command shares: the app and its root options (``--quiet``, ``-v``,
``--version``), the option types and parsers, the output helpers (notes, warnings, ``wrote``
lines, ``--json``), and :func:`main`, which runs a command and maps its errors to one line on
stderr and an exit code (docs/cli.md).

The command modules beside this one register their commands on :data:`app`; the package
(:mod:`berthcli.cli`) imports them. Nothing here imports them, nor anything heavy at the top.
"""

from __future__ import annotations

import json
import sys
from contextlib import contextmanager
from pathlib import Path
from typing import Annotated, Any

import typer

from berthcli.errors import BerthError, ComputationError
from berthcli.io.numtext import parse_float, parse_int

app = typer.Typer(
    name="berth",
    help="Calibrate and validate a real-time lumped parameter model (LPM) of spacecraft berthing "
    "against multibody traces (Ferrauto et al., IAC 2025).",
    no_args_is_help=True,
    pretty_exceptions_enable=False,
    rich_markup_mode=None,
)


def command_group(name: str, help: str, short_help: str) -> typer.Typer:
    """A group of subcommands (``berth NAME ...``) registered on the app; ``short_help`` is its
    line in ``berth --help``, a whole sentence that fits it."""
    group = typer.Typer(help=help, no_args_is_help=True, rich_markup_mode=None)
    app.add_typer(group, name=name, short_help=short_help)
    return group


#: notes, warnings and ``wrote`` lines, printed once the command's outputs are in place
#: (emptied in place, never rebound: the command modules import it by name)
_WROTE: list[str] = []

#: How much goes to stderr besides results, errors and warnings: 0 (``--quiet``) nothing else,
#: 1 notes, ``wrote`` lines and progress on a terminal, 2 (``-v``) also the step-by-step log
#: (phases, cases, solver runs) as plain lines whether or not stderr is a terminal.
#: Set by the root callback: read it as ``core.VERBOSITY`` elsewhere, not a copy of the name.
VERBOSITY = 1


def _version(value: bool) -> None:
    """``--version``: print ``berth <version>`` and stop."""
    if value:
        from berthcli import __version__

        print(f"berth {__version__}")
        raise typer.Exit(0)


@app.callback()
def _root(
    ctx: typer.Context,
    version: Annotated[
        bool, typer.Option("--version", callback=_version, is_eager=True,
                           help="Print the version and exit.")
    ] = False,
    quiet: Annotated[
        bool, typer.Option("--quiet", "-q", help="Only results, errors and warnings: no notes, "
                           "no 'wrote' lines, no progress.")
    ] = False,
    verbose: Annotated[
        bool, typer.Option("--verbose", "-v", help="Also the step-by-step log on stderr "
                           "(phases, cases, solver runs), terminal or not.")
    ] = False,
) -> None:
    """Calibrate and validate a real-time LPM of spacecraft berthing against multibody traces."""
    global VERBOSITY
    if quiet and verbose:
        raise BerthError("--quiet and --verbose: give one of them")
    VERBOSITY = 0 if quiet else 2 if verbose else 1
    # before the command's options are parsed (some of their limits load numpy or numba); the
    # parsed words are not kept for the callback, so --help is looked for in sys.argv
    from berthcli.memory import require_command_floor

    require_command_floor(ctx.invoked_subcommand, sys.argv[1:])


def number(option: str, ge: float | None = None):
    """Parser of a numeric option: a finite number in :mod:`berthcli.io.numtext`'s grammar (no
    ``1_000``, ``inf`` or ``nan``), ``>= ge`` when given; a bad value is one line naming the
    option."""

    def parse(text: str | float) -> float:
        if isinstance(text, int | float):  # a default
            return float(text)
        try:
            value = parse_float(text)
        except ValueError as exc:
            raise BerthError(f"{option}: {exc}") from None
        if ge is not None and not value >= ge:
            raise BerthError(f"{option}: must be >= {ge:g}, got {value:g}")
        return value

    return parse


def integer(option: str, lo: int, hi: int | str):
    """Parser of an integer option in [lo, hi]; ``hi`` may be ``"module:NAME"``, a limit
    imported when the option is given (so that ``--help`` stays light)."""

    def parse(text: str | int) -> int:
        if isinstance(text, int):
            return text
        limit = hi
        if isinstance(limit, str):
            import importlib

            module, name = limit.split(":")
            limit = getattr(importlib.import_module(module), name)
        try:
            return parse_int(text, lo, limit)
        except ValueError as exc:
            raise BerthError(f"{option}: {exc}") from None

    return parse


def input_path(option: str):
    """Parser of a file to read: refuses an empty name (Path("") would be the current folder)
    and names that no file system holds, naming the option."""

    def parse(text: str | Path) -> Path:
        if isinstance(text, Path):
            return text
        if not text:
            raise BerthError(f"{option}: an empty file name")
        if any(len(part.encode("utf-8", "surrogateescape")) > 255 for part in text.split("/")):
            raise BerthError(f"{option}: a file name longer than 255 bytes")
        return Path(text)

    return parse


ScenarioOpt = Annotated[
    Path | None,
    typer.Option("--scenario", parser=input_path("--scenario"),
                 help="Scenario TOML (default: configs/paper_1mms.toml)."),
]
ParamsOpt = Annotated[
    Path | None, typer.Option("--params", parser=input_path("--params"),
                              help="Parameter TOML with [arm] and/or [contact].")
]
JsonOpt = Annotated[bool, typer.Option("--json", help="Print one JSON object on stdout.")]
PenetrationOpt = Annotated[
    str | None,
    typer.Option("--penetration", metavar="[trace|hold|model]",
                 help="Clamp forces from: trace (the reference's penetrations, "
                 "as the paper), hold (held at t0) or model (free-running jaws: nothing read "
                 "after the first sample); default: the scenario's [contact] penetration."),
]

TracesArg = Annotated[
    list[Path] | None,
    typer.Argument(parser=input_path("TRACE"),
                   help="Reference trace(s); default: the scenario's, over its window."),
]
StepOpt = Annotated[
    float | None,
    typer.Option("--step", parser=number("--step"),
                 help="Communication step of the fixed-step scheme, s (default 1e-3: 1 kHz)."),
]
SubstepsOpt = Annotated[
    int | None,
    typer.Option("--substeps", parser=integer("--substeps", 1,
                                              "berthcli.integrate.fixed:MAX_SUBSTEPS"),
                 help="RK4 substeps per communication step, 1 to 10000 (default 10)."),
]


StartsOpt = Annotated[
    int,
    typer.Option("--starts", parser=integer("--starts", 1, "berthcli.api.calibration:MAX_STARTS"),
                 help="Least-squares starts of the multi-start spread (the optimum and Sobol "
                 "points of the bounds), 1 to 100."),
]


WorkersOpt = Annotated[
    int | None,
    typer.Option("--workers", parser=integer("--workers", 1, "berthcli.campaign.engine:"
                                             "MAX_WORKERS"),
                 help="Size of the local Dask cluster: single-threaded worker processes "
                 "(default: one per core)."),
]
SchedulerOpt = Annotated[
    str | None,
    typer.Option("--scheduler", help="Address of an existing Dask scheduler, e.g. "
                 "tcp://127.0.0.1:8786 (default: $DASK_SCHEDULER_ADDRESS, else a local "
                 "cluster)."),
]


def say(message: str | None) -> None:
    """A note for the user on stderr (stdout stays for results and --json), once the command
    succeeded; none with ``--quiet``."""
    if message and VERBOSITY:
        _WROTE.append(f"berth: {message}")


def wrote(message: str) -> None:
    """A ``wrote <file>`` line on stderr, once the outputs are in place; none with
    ``--quiet``."""
    if VERBOSITY:
        _WROTE.append(message)


def log_lines():
    """The step-by-step log: plain lines on stderr with ``-v``, else None (the terminal
    progress display shows the same steps in place)."""
    if VERBOSITY < 2:
        return None
    return lambda message: print(f"berth: {message}", file=sys.stderr, flush=True)


def display() -> bool:
    """A progress display in place: stderr is a terminal, neither --quiet nor -v."""
    from berthcli.progress import on_terminal

    return VERBOSITY == 1 and on_terminal()


def warn(messages) -> None:
    """Each warning on its own line on stderr, once the command succeeded (a failed one says
    one line: its error)."""
    for message in messages:
        _WROTE.append(f"berth: warning: {message}")


def emit_json(obj: object) -> None:
    """The only thing a ``--json`` command prints on stdout (strict JSON: a NaN or infinity in
    the result is a failed computation, named by its key, not invalid output)."""
    try:
        text = json.dumps(obj, indent=2, allow_nan=False)
    except ValueError:
        raise ComputationError(f"--json: {_non_finite(obj)} is not finite") from None
    sys.stdout.write(text + "\n")


def _non_finite(obj: object, where: str = "result") -> str:
    """The key path of the first NaN or infinity in a JSON-able object."""
    import math

    stack = [(obj, where)]
    while stack:
        node, at = stack.pop(0)
        if isinstance(node, float) and not math.isfinite(node):
            return at
        if isinstance(node, dict):
            stack += [(v, f"{at}.{k}") for k, v in node.items()]
        elif isinstance(node, list | tuple):
            stack += [(v, f"{at}[{i}]") for i, v in enumerate(node)]
    return where


def spelled(new: str, value: Any, old: str, old_value: Any) -> tuple[Any, str]:
    """(the value, the option that gave it) of an option or its hidden old spelling (None:
    neither given, named by ``new``); both at once is refused."""
    if value is not None and old_value is not None:
        raise BerthError(f"{old}: the old spelling of {new}; give one of them")
    return (value, new) if old_value is None else (old_value, old)


def parse_window(text: str | None) -> tuple[float, float] | None:
    """``--window T0:T1`` -> (T0, T1)."""
    if text is None:
        return None
    parts = text.split(":")
    try:
        t0, t1 = (parse_float(p) for p in parts)
    except ValueError:
        raise BerthError(f"--window: expected T0:T1, two finite numbers of seconds, got "
                         f"{text!r}") from None
    if not t0 < t1:
        raise BerthError(f"--window: T0 must be less than T1, got {text!r}")
    return t0, t1


def parse_stages(text: str | None) -> tuple[float, float] | None:
    """``--stages SWARM_S,POLISH_S`` -> (SWARM_S, POLISH_S)."""
    if text is None:
        return None
    try:
        swarm, polish = (parse_float(p) for p in text.split(","))
    except ValueError:
        raise BerthError(f"--stages: expected SWARM_S,POLISH_S, two finite numbers of seconds, "
                         f"got {text!r}") from None
    return swarm, polish  # their order and sign: berthcli.api.calibrate checks them


def _parse_numbers(option: str, text: str, count: int | None = None) -> list[float]:
    """``--opt 1,2,3`` -> finite floats; ``count`` numbers exactly when given."""
    from berthcli.errors import show

    parts = text.split(",")  # spaces and tabs around each number: parse_float allows them
    what = f"{count} comma-separated numbers" if count else "comma-separated numbers"
    if count is not None and len(parts) != count:
        raise BerthError(f"{option}: expected {what}, got {len(parts)} in {show(text)}")
    values = []
    for i, p in enumerate(parts, start=1):
        try:
            values.append(parse_float(p))
        except ValueError as exc:
            raise BerthError(f"{option}: expected {what}; number {i}: {exc}") from None
    return values


def check_trace_output(out: Path, inputs: list[Path | None]) -> None:
    """Refuse, before any work, a trace output (CSV and sidecar) that would overwrite an input
    or its sidecar; a device or FIFO target gets the CSV only (docs/formats.md)."""
    from berthcli.io.targets import check_output, is_stream
    from berthcli.io.traces import meta_path

    stream = is_stream(out)
    check_output("--out", out, inputs, companions=[] if stream else [meta_path(out)])
    if stream and VERBOSITY:  # said once the run succeeded, as every note
        _WROTE.append(f"berth: --out {out} is not a regular file: the CSV is written to it, "
                      "no sidecar")


# --------------------------------------------------------------------------------------------
# entry point
# --------------------------------------------------------------------------------------------
def refuse_repeats(argv: list[str]) -> None:
    """A single-valued option given twice is refused (click would keep the last silently: a
    second --params overriding the first); options that take a list (--holdout) may repeat."""
    import typer.main

    command = typer.main.get_command(app)
    seen: dict[str, str] = {}
    words = iter(argv)
    for word in words:
        if word == "--":
            return
        if hasattr(command, "commands") and word in command.commands:
            command, seen = command.commands[word], {}
            continue
        flag = word.split("=", 1)[0]
        param = next((p for p in command.params if flag in (*p.opts, *p.secondary_opts)),
                     None) if flag.startswith("-") else None
        if param is None or getattr(param, "is_eager", False):
            continue
        if not param.multiple:
            if param.name in seen:
                before = "" if seen[param.name] == flag else f" (as {seen[param.name]} before)"
                raise BerthError(f"{flag}: given twice{before}; give it once (a second value "
                                 "would silently replace the first)")
            seen[param.name] = flag
        if "=" not in word and not param.is_flag and param.nargs == 1:
            next(words, None)  # its value, which may look like a command or an option


def main(argv: list[str] | None = None) -> None:
    """Run the app; turn user errors into one line on stderr and exit code 2.

    The command's outputs are staged (:func:`berthcli.io.atomic.command`) and put in place only
    after it finished and its stdout was flushed: a command that fails, is interrupted or
    cannot write its result leaves the old outputs. Python warnings (numpy's overflow, ...) are
    berth warning lines, shown once each when the command succeeds.
    """
    from berthcli import interrupts
    from berthcli.cli_streams import guard
    from berthcli.io import atomic

    previous, _ = guard()
    _WROTE.clear()
    code: int | None = 0
    failed = True
    caught: list[str] = []
    try:
        with atomic.command() as outputs, _python_warnings(caught):
            refuse_repeats(sys.argv[1:] if argv is None else argv)
            code = app(args=argv, prog_name="berth", standalone_mode=False)
            if interrupts.signalled() is not None:  # swallowed by a library on its way
                raise interrupts.Interrupted(interrupts.signalled())
            sys.stdout.flush()  # a result that cannot be delivered leaves no file changed
            outputs.commit()
            failed = False
    except BaseException as exc:
        if interrupts.signalled() is not None and not isinstance(exc, SystemExit):
            # a signal's exception, or what an import it hit made of it (ImportError)
            status, line = interrupts.EXIT[interrupts.signalled()]
            _error(line, status)
        _exit_for(exc)
    finally:
        sys.stdout = previous
        if failed and VERBOSITY >= 2:  # the error line says what failed; -v also says these
            for line in _WROTE + [f"berth: warning: {w}" for w in caught]:
                print(line, file=sys.stderr)
    warn(caught)
    for line in _WROTE:
        print(line, file=sys.stderr)
    sys.exit(code if isinstance(code, int) else 0)


def _exit_for(exc: BaseException) -> None:
    """One line on stderr and the exit status for what ended a command."""
    from berthcli import interrupts
    from berthcli.cli_streams import StdoutError

    try:
        raise exc
    except BerthError as exc:
        _error(f"berth: error: {exc}", 2)
    except ComputationError as exc:
        _error(f"berth: computation failed: {exc}", 1)
    except StdoutError as exc:
        _error(f"berth: error: {exc}; no output file was written or changed", 1)
    except (typer.Abort, KeyboardInterrupt, interrupts.Interrupted) as exc:
        status, line = interrupts.status(exc)
        _error(line, status)
    except typer.Exit as exc:
        sys.exit(exc.exit_code)
    except OSError as exc:  # a file system fault no check caught: one line naming the path
        where = f"{exc.filename}: " if exc.filename else ""
        _error(f"berth: error: {where}{exc.strerror or exc}", 2)
    except Exception as exc:
        # click/typer usage errors (bad or missing options) carry their own message and code
        if hasattr(exc, "format_message") and hasattr(exc, "exit_code"):
            if type(exc).__name__ == "NoArgsIsHelpError":
                _error(exc.format_message(), 2)
            _error(f"berth: error: {exc.format_message()}", 2 if exc.exit_code == 2
                   else exc.exit_code)
        raise


def _error(line: str, code: int) -> None:
    """The one line of a failed command, and its exit status."""
    print(line, file=sys.stderr)
    sys.exit(code)


@contextmanager
def _python_warnings(caught: list[str]):
    """Collect into ``caught`` the warnings Python code issues during a command (each once),
    instead of printing them raw with their source line."""
    import warnings

    with warnings.catch_warnings():
        def show(message, category, filename, lineno, file=None, line=None):
            where = _module_of(filename)
            text = f"{where}: {message} ({category.__name__})"
            if text not in caught:
                caught.append(text)

        warnings.showwarning = show
        yield caught


def _module_of(filename: str) -> str:
    """``.../site-packages/numpy/linalg/_linalg.py`` -> ``numpy.linalg``."""
    parts = Path(filename).parts
    for anchor in ("site-packages", "dist-packages"):
        if anchor in parts:
            parts = parts[parts.index(anchor) + 1:]
            break
    else:
        if "berthcli" in parts:
            parts = parts[parts.index("berthcli"):]
        else:
            parts = parts[-1:]
    names = list(parts[:-1]) or [Path(filename).stem]
    return ".".join(names)
