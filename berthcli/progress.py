"""Progress of long work on stderr (docs/cli.md, "Stdout and stderr"): a rich display in place
when stderr is a terminal, plain log lines with ``-v``, nothing otherwise.

stdout is never touched, so ``--json`` and tables stay clean. rich comes with typer; it is
imported only when a display is shown, so ``berth --help`` stays light.
"""

from __future__ import annotations

import sys
from collections.abc import Callable, Iterator
from contextlib import contextmanager

#: ``show(i, n, best)``: iteration i of at most n, best cost so far; n = 0 announces the
#: least-squares polish (its evaluation count is not known in advance).
IterationProgress = Callable[[int, int, float], None]
#: ``show(message)``: the step now running.
StepProgress = Callable[[str], None]


def on_terminal() -> bool:
    """True when stderr is a terminal (a display in place makes sense there only)."""
    return sys.stderr.isatty()


@contextmanager
def iteration_bar(label: str, enabled: bool,
                  log: StepProgress | None = None) -> Iterator[IterationProgress | None]:
    """A bar of swarm iterations with the best cost (kept on screen when done, as a record of
    the run); a restart (the count starting again) opens a new bar. ``log`` instead of a
    display: one line per tenth of the iterations and one for the polish."""
    if not enabled:
        if log is None:
            yield None
            return

        def lines(i: int, n: int, best: float) -> None:
            if n == 0:
                log(f"{label}: least-squares polish from best cost {best:.6g}")
            elif i == 1 or i == n or i % max(1, n // 10) == 0:
                log(f"{label}: iteration {i}/{n}, best cost {best:.6g}")

        yield lines
        return
    from rich.console import Console
    from rich.progress import BarColumn, Progress, TextColumn, TimeElapsedColumn

    progress = Progress(
        TextColumn("{task.description}"), BarColumn(), TextColumn("{task.fields[count]}"),
        TextColumn("best cost {task.fields[best]}"), TimeElapsedColumn(),
        console=Console(file=sys.stderr), transient=False,
    )
    state = {"task": None, "last": 0, "runs": 0}

    def show(i: int, n: int, best: float) -> None:
        if n == 0:  # the polish: a pulsing bar, no count
            if state["task"] is not None:
                progress.stop_task(state["task"])
            state["task"] = progress.add_task("least-squares polish", total=None, count="",
                                              best=f"{best:.6g}")
            return
        if state["task"] is None or i < state["last"]:
            state["runs"] += 1
            name = label if state["runs"] == 1 else f"{label} (restart {state['runs']})"
            state["task"] = progress.add_task(name, total=n, count="", best="-")
        state["last"] = i
        progress.update(state["task"], completed=i, count=f"{i}/{n}", best=f"{best:.6g}")

    with progress:
        yield show


@contextmanager
def step_status(enabled: bool, log: StepProgress | None = None) -> Iterator[StepProgress | None]:
    """A spinner with the step now running and the time elapsed, cleared when done; ``log``
    instead of a display: one line per step."""
    if not enabled:
        yield log
        return
    from rich.console import Console
    from rich.progress import Progress, SpinnerColumn, TextColumn, TimeElapsedColumn

    progress = Progress(SpinnerColumn(), TextColumn("{task.description}"), TimeElapsedColumn(),
                        console=Console(file=sys.stderr), transient=True)
    task = progress.add_task("starting")

    def show(message: str) -> None:
        progress.update(task, description=message)

    with progress:
        yield show
