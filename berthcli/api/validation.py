"""``berth validate``: the LPM against its references, R² and solver timings (paper Tables 4-7)."""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import TYPE_CHECKING, Any

from berthcli.api.common import PathLike, Window, as_path, bounded, guarded
from berthcli.errors import BerthError

if TYPE_CHECKING:

    from berthcli.validate import Case, Validation


@dataclass
class ValidationRun:
    """Validations of one or every bundled scenario (``every``), with their notes."""

    validations: list[Validation]
    cases: list[Case]
    every: bool
    warnings: list[str] = field(default_factory=list)

    @property
    def notes(self) -> list[str]:
        return [c.note for c in self.cases if c.note]

    def report_folder(self, report_dir: PathLike | None = None) -> Path:
        """Where :meth:`write_report` writes: ``report_dir``, else ``results/`` (every bundled
        scenario) or ``results/<scenario or trace stem>/``."""
        from berthcli.report import validation as rep

        return rep.report_target(self.cases, as_path(report_dir), self.every)

    @guarded("writing the results")
    def write_report(self, report_dir: PathLike | None = None) -> list[Path]:
        """README.md, report.html, figures and summary.json per scenario (and an index for
        every bundled scenario); returns the folders written."""
        from berthcli.io.atomic import check_owned
        from berthcli.report import validation as rep

        target = self.report_folder(report_dir)
        check_owned("--out", target)
        return rep.write_reports(self.validations, target, self.every)

    def summary(self) -> dict[str, Any]:
        from berthcli.report import validation as rep

        if self.every:
            return {"scenarios": {v.scenario.name: rep.summary(v) for v in self.validations}}
        return rep.summary(self.validations[0])

    def console(self) -> str:
        from berthcli.report import validation as rep

        return "\n".join(rep.console(v) for v in self.validations)


@bounded("light", "reading the validation cases")
def validation_cases(
    trace: PathLike | None = None, *, scenario: PathLike | None = None,
    params: PathLike | None = None, window: Window | None = None,
    holdout: Sequence[PathLike] | None = None, penetration: str | None = None,
) -> tuple[list[Case], bool]:
    """What :func:`validate` will score, and whether it is every bundled scenario (nothing
    named: each with its shipped parameters, the cross and blind hold-outs)."""
    from berthcli import validate as val
    from berthcli.io.inputs import with_penetration

    if trace is not None and Path(trace).is_dir():
        raise BerthError(f"{trace}: is a folder, not a trace (the report folder is given with "
                         "--out DIR)")
    every = all(x is None for x in (trace, scenario, params, holdout, window))
    if every:
        cases = val.bundled_cases()
    else:
        cases = [val.single_case(as_path(scenario), as_path(params), as_path(trace), window,
                                 [Path(h) for h in holdout or []])]
    return [replace(c, scenario=with_penetration(c.scenario, penetration)) for c in cases], every


@bounded("reports", "validating")
def validate(
    trace: PathLike | None = None, *, scenario: PathLike | None = None,
    params: PathLike | None = None, window: Window | None = None,
    holdout: Sequence[PathLike] | None = None, solvers: str | Sequence[str] | None = None,
    repeats: int = 5, penetration: str | None = None,
    progress: Callable[[str], None] | None = None,
    cases: tuple[list[Case], bool] | None = None,
) -> ValidationRun:
    """R² of every model against the reference and its hold-outs, at 25 ms, 0.1 s and 0.5 s,
    with deformation scores, and the solver timing of Table 7 (docs/validation.md).

    ``solvers``: names or a comma-separated string (default: all). ``cases``: what
    :func:`validation_cases` returned, to check the report folder before the work.
    """
    from berthcli import validate as val

    names = val.parse_solvers(solvers if solvers is None or isinstance(solvers, str)
                              else ",".join(solvers))
    chosen, every = cases or validation_cases(trace, scenario=scenario, params=params,
                                              window=window, holdout=holdout,
                                              penetration=penetration)
    results = [val.validate(c.scenario, c.reference, c.params, c.holdouts, names, repeats,
                            progress) for c in chosen]
    return ValidationRun(results, chosen, every, [w for c in chosen for w in c.warnings]
                         + [w for v in results for w in v.warnings])
