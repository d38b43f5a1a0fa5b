"""What every function of the API shares: path and choice checks, the loaders of scenarios,
parameter files and traces, and the guards that turn a memory or recursion limit into one
clear error."""

from __future__ import annotations

from collections.abc import Callable, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

from berthcli.errors import BerthError
from berthcli.memory import memory_guard, require_address_space

PathLike = str | Path
Window = tuple[float, float]
MODELS = ("paper", "extended")

if TYPE_CHECKING:
    from typing import TypeAlias

    from berthcli.io.config import ParamFile, Scenario
    from berthcli.io.traces import Trace

    # a file argument, or the object already read from it (:func:`as_input`)
    ScenarioIn: TypeAlias = PathLike | Scenario
    ParamsIn: TypeAlias = PathLike | ParamFile
    TraceIn: TypeAlias = PathLike | Trace


def bounded(kind: str, doing: str) -> Callable:
    """Decorate a command's function: refused under an address-space limit below the floor of
    ``kind`` (:data:`berthcli.memory.FLOORS`), a failed allocation inside it one
    ComputationError naming ``doing`` and the limit (:func:`berthcli.memory.out_of_memory`)."""
    import functools

    def decorate(fn: Callable) -> Callable:
        @functools.wraps(fn)
        def bounded(*args: Any, **kwargs: Any) -> Any:
            require_address_space(kind, doing)
            with memory_guard(doing):
                return fn(*args, **kwargs)

        return bounded

    return decorate


def guarded(doing: str) -> Callable:
    """Decorate a result's method (a write, a plot): a failed allocation is one line."""
    import functools

    def decorate(fn: Callable) -> Callable:
        @functools.wraps(fn)
        def guarded(*args: Any, **kwargs: Any) -> Any:
            with memory_guard(doing):
                return fn(*args, **kwargs)

        return guarded

    return decorate


def as_path(p: Any) -> Path | None:
    """A path argument as a Path; an object read from a file (a Scenario, ParamFile or Trace)
    as the path it was read from."""
    if p is None or isinstance(p, Path):
        return p
    return p.path if hasattr(p, "path") else Path(p)


def as_input(p: Any) -> Any:
    """A scenario, parameter-file or trace argument as the inputs layer takes it: an object
    already read (Scenario, ParamFile, Trace) as it is, a path as a Path."""
    return p if p is None or hasattr(p, "path") else Path(p)


def check_choice(option: str, value: str | None, allowed: Sequence[str]) -> None:
    if value is not None and value not in allowed:
        raise BerthError(f"{option}: must be one of {', '.join(allowed)}; got {value!r}")


@bounded("light", "reading a scenario")
def load_scenario(path: PathLike | None = None) -> Scenario:
    """A validated scenario (default: the bundled ``configs/paper_1mms.toml``)."""
    from berthcli.io.config import load_scenario as load

    return load(as_path(path))


@bounded("light", "reading a parameter file")
def load_params(path: PathLike) -> ParamFile:
    """A validated parameter file ([arm], [extended], [contact], [calibration])."""
    from berthcli.io.param_files import load_params as load

    return load(Path(path))


@bounded("light", "reading a trace")
def read_trace(path: PathLike) -> Trace:
    """A canonical trace and its meta (docs/formats.md)."""
    from berthcli.io.traces import read_trace as read

    return read(Path(path))


def fmu_options(out: PathLike, step: float | None, substeps: int | None) -> tuple[float, int]:
    """``berth export fmu``'s step and substeps (default: ``--solver fixed``'s), checked, and
    ``out`` an .fmu with a C compiler at hand: what both exports refuse first, in one line."""
    from berthcli.fmu import export as fmu
    from berthcli.integrate import fixed

    step = fixed.DEFAULT_STEP if step is None else step
    substeps = fixed.DEFAULT_SUBSTEPS if substeps is None else substeps
    fixed.check_settings(step, substeps)
    if Path(out).suffix != ".fmu":
        raise BerthError(f"--out: {out}: an FMU's name ends in .fmu")
    fmu.compiler()  # no compiler: one line now, before any work
    return step, substeps

