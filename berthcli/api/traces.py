"""``berth import`` and ``berth fit-contact``: a multibody export onto the canonical trace, and
the clamp contact law fitted to it (eq. 2)."""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

from berthcli.api.common import (
    PathLike,
    Window,
    as_input,
    as_path,
    bounded,
    guarded,
)
from berthcli.errors import BerthError, ComputationError

if TYPE_CHECKING:
    from berthcli.api.common import ScenarioIn, TraceIn
    from berthcli.fit.contact import ContactFit
    from berthcli.io.config import Scenario
    from berthcli.io.traces import Trace


@bounded("light", "importing a trace")
def import_trace(
    source: PathLike, map_file: PathLike | None = None, *, window: Window | None = None,
    auto_window: bool = False, scenario: PathLike | None = None, params: PathLike | None = None,
) -> Trace:
    """A multibody export (CSV, MATLAB .mat, tab-separated) as a canonical SI trace; its
    ``meta["warnings"]`` says what the import noticed, ``meta["import_checks"]`` what it
    checked. ``scenario``: also hold the trace to its masses (total momentum, the target's
    force balance); ``params``: to its [contact] law. ``trace.write(path)`` writes it."""
    from berthcli.io.config import load_scenario
    from berthcli.io.importer import import_trace as run
    from berthcli.io.inputs import expected
    from berthcli.io.param_files import load_params

    if window is not None and auto_window:
        raise BerthError("--window and --auto-window: give one or the other")
    sc = load_scenario(Path(scenario)) if scenario is not None else None
    pf = load_params(Path(params)) if params is not None else None
    if pf is not None and pf.contact is None:
        raise BerthError(f"--params: {pf.path} has no [contact] section (the law import checks "
                         "the forces against)")
    wanted = expected(sc, pf) if sc is not None or pf is not None else None
    return run(Path(source), as_path(map_file), window=window, auto_window=auto_window,
               expected=wanted)


# ---------------------------------------------------------------------------------------------
# berth fit-contact
# ---------------------------------------------------------------------------------------------
@dataclass
class ContactFitResult:
    """The clamp contact fit of one trace (eqs. 10–12) and what was said about it.

    ``problems``: why a clamp's fit is still not a fit (too few samples, R² below 0); such a
    fit is reported but :meth:`write` refuses it.
    """

    fit: ContactFit
    trace: Trace
    scenario: Scenario
    alpha_source: str
    warnings: list[str]
    problems: list[str]
    note: str | None

    @property
    def where(self) -> str:
        return str(self.trace.path)

    @property
    def parameters(self) -> dict[str, float]:
        """The [contact] section: k and c per clamp and alpha."""
        return self.fit.parameters()

    @guarded("writing the results")
    def write(self, out: PathLike) -> None:
        """Merge the [contact] section into the parameter file ``out`` (other sections kept)."""
        from berthcli.io.param_files import write_params

        if self.problems:
            raise BerthError(f"{self.where}: {self.problems[0]}: not a fit; {out} not written")
        write_params(Path(out), {"contact": self.parameters})

    @guarded("writing the figure")
    def plot(self, path: PathLike) -> None:
        """Measured vs fitted force and the histogram of k_t, per clamp."""
        from berthcli.report import contact_fit as report

        report.plot(self.fit, self.trace.t, Path(path), title=self.where)

    def summary(self) -> dict[str, Any]:
        from berthcli.report import contact_fit as report

        return report.summary(self.fit, trace=self.where)

    def table(self) -> str:
        from berthcli.fit.contact import against_reference
        from berthcli.io.config import display_path
        from berthcli.report import contact_fit as report
        from berthcli.report.escape import md_text
        from berthcli.signals.consistency import times

        c = self.scenario.contact
        ratio = against_reference(self.fit, {"k_sx": c.k_sx, "k_dx": c.k_dx})
        reference = (f"Against the [contact] of {md_text(display_path(self.scenario.path))} "
                     "(the paper's Table 5 in the bundled scenarios): "
                     + ", ".join(f"k_{clamp} {times(r)}" for clamp, r in ratio.items())
                     + " (information only: the trace's units are checked against the "
                     "scenario's masses)")
        return report.markdown_table(self.fit, trace=self.where, alpha_source=self.alpha_source,
                                     reference=reference)


@bounded("light", "fitting the contact law")
def fit_contact(
    trace: TraceIn, *, scenario: ScenarioIn | None = None, alpha: float | None = None,
    fit_alpha: bool = False,
) -> ContactFitResult:
    """Contact stiffness and damping per clamp (paper Section 5, eqs. 10–12).

    ``alpha`` (s) fixes c = alpha k (default: the scenario's ``contact.alpha``); ``fit_alpha``
    fits k and c jointly by least squares instead. A fit that describes no spring–damper (not
    finite, k <= 0, c < 0, R² below -1) raises :class:`ComputationError`.
    """

    from berthcli.fit.contact import fit_contact as fit_law
    from berthcli.fit.contact import not_a_fit, refusal
    from berthcli.fit.contact import warnings as fit_warnings
    from berthcli.io.inputs import command_inputs

    if alpha is not None and fit_alpha:
        raise BerthError("--alpha and --fit-alpha: give one or the other")
    if alpha is not None and not (math.isfinite(alpha) and alpha >= 0.0):
        raise BerthError(f"--alpha: must be a finite number >= 0 s, got {alpha:g}")
    inputs = command_inputs(as_input(scenario), None, [as_input(trace)], None)
    sc, (tr,) = inputs.scenario, inputs.traces
    if alpha is None:
        alpha, source = sc.contact.alpha, f"contact.alpha of {sc.path.name}"
    else:
        source = "--alpha"
    fit = fit_law(tr.normal_forces(), tr.penetrations(), tr.penetration_rates(), alpha,
                  fit_alpha=fit_alpha, where=str(trace))
    derived = tr.meta.get("derived") or {}
    why = refusal(fit, derived, where=str(trace))
    if why is not None:  # valid data, but no spring-damper fits it: a failed computation
        raise ComputationError(why)
    warned = inputs.warnings + fit_warnings(fit, derived)
    return ContactFitResult(fit, tr, sc, source, warned, not_a_fit(fit), inputs.note)
