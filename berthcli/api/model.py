"""``berth inspect`` and ``berth init``: what berth reads from a model, and a starting scenario."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

from berthcli.api.common import PathLike, bounded, guarded
from berthcli.errors import BerthError

if TYPE_CHECKING:

    pass


@dataclass
class InspectResult:
    """What berth reads from an MJCF or a scenario (:mod:`berthcli.inspection`)."""

    data: dict[str, Any]

    @property
    def warnings(self) -> list[str]:
        return list(self.data["warnings"])

    def summary(self) -> dict[str, Any]:
        """The ``--json`` object."""
        return self.data

    def text(self) -> str:
        """Aligned text, units on every number."""
        from berthcli.inspection import render

        return render(self.data)


@bounded("light", "inspecting a model")
def inspect(model: PathLike, *, names: dict[str, str] | None = None) -> InspectResult:
    """What berth reads from ``model``: an MJCF (``"bundled"``: the package's berthing.xml;
    ``names`` its bodies and sites, the ``[geometry]`` keys) or a scenario TOML."""
    from berthcli.inspection import inspect_source

    return InspectResult(inspect_source(model, names))


@dataclass
class InitResult:
    """A starting scenario drafted from a trace (:mod:`berthcli.io.scaffold`), not written
    until :meth:`write`."""

    text: str
    out: Path
    trace: Path
    mjcf: str | None
    placeholders: tuple[str, ...]
    warnings: tuple[str, ...]

    @guarded("writing the scenario")
    def write(self, force: bool = False) -> None:
        """The scenario at ``out``, atomically; an existing file only with ``force``."""
        from berthcli.errors import is_file
        from berthcli.io.atomic import write_text

        if is_file(self.out) and not force:
            raise BerthError(f"--out: {self.out} exists; give --force to replace it")
        write_text(self.out, self.text, what="--out")

    def summary(self) -> dict[str, Any]:
        """The ``--json`` object."""
        return {"out": str(self.out), "trace": str(self.trace), "mjcf": self.mjcf,
                "placeholders": list(self.placeholders), "warnings": list(self.warnings)}


@bounded("light", "drafting a scenario")
def init_scenario(trace: PathLike, *, out: PathLike | None = None, mjcf: PathLike | None = None,
                  names: dict[str, str] | None = None) -> InitResult:
    """A starting scenario for ``trace`` to be written at ``out`` (default: the trace's name
    with ``.toml``, in the current folder): masses and geometry from ``mjcf`` (``"bundled"``:
    the package's berthing.xml) when given, else placeholders; ``names``: the MJCF's bodies and
    sites."""
    from berthcli.io.inputs import require_three_body
    from berthcli.io.paths import find_input
    from berthcli.io.scaffold import draft
    from berthcli.io.targets import check_output
    from berthcli.io.traces import read_trace as read
    from berthcli.multibody import MODEL_XML

    path = find_input(trace)
    target = Path(out) if out is not None else Path(Path(trace).stem + ".toml")
    bundled = mjcf is not None and str(mjcf) == "bundled"
    model = MODEL_XML if bundled else (None if mjcf is None else find_input(mjcf))
    if names and model is None:
        raise BerthError("the MJCF naming options need --mjcf")
    check_output("--out", target, [path, model])
    read_in = read(path)
    require_three_body(read_in)  # a scenario drafts the three bodies' masses and state
    made = draft(read_in, target, model, bundled=bundled, names=names)
    return InitResult(made.text, target, path, None if mjcf is None else str(mjcf),
                      made.placeholders, made.warnings)
