"""berth as a library: one function per command, each returning a result object.

    from berthcli import api

    fit = api.fit_contact("reference_data/mb_1mms.csv")
    cal = api.calibrate(["reference_data/mb_1mms.csv"], particles=20, iterations=30)
    cal.write("params.toml")
    sim = api.simulate(trace="reference_data/mb_1mms.csv", params="params.toml")
    run = api.validate()                      # every bundled scenario, cross and blind hold-outs
    run.write_report("results")

Arguments are what the command line takes (paths, names, numbers); the defaults are the
scenario's (docs/formats.md), and a scenario not given is the one the trace names, else
``configs/paper_1mms.toml`` (:func:`berthcli.io.inputs.command_inputs`). Bad input raises
:class:`~berthcli.errors.BerthError`, a computation that fails
:class:`~berthcli.errors.ComputationError`; the CLI turns them into exit codes 2 and 1. Nothing
is printed: warnings and notes come back on the result (``warnings``, ``note``), and nothing is
written until a ``write`` method is called. Heavy modules are imported inside the functions.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import TYPE_CHECKING, Any

from berthcli.errors import BerthError, ComputationError
from berthcli.memory import memory_guard, require_address_space

if TYPE_CHECKING:
    import numpy as np

    from berthcli.campaign.envelope import Envelope
    from berthcli.campaign.generate import GenerateRun
    from berthcli.fit.calibrate import Calibration
    from berthcli.fit.contact import ContactFit
    from berthcli.integrate.solvers import Result
    from berthcli.io.config import ParamFile, Scenario
    from berthcli.io.traces import Trace
    from berthcli.mission.montecarlo import MonteCarloResult
    from berthcli.mission.records import MissionResult
    from berthcli.validate import Case, Validation

PathLike = str | Path
Window = tuple[float, float]
PENETRATIONS = ("trace", "hold", "model")
MODELS = ("paper", "extended")


def _bounded(kind: str, doing: str) -> Callable:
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


def _guarded(doing: str) -> Callable:
    """Decorate a result's method (a write, a plot): a failed allocation is one line."""
    import functools

    def decorate(fn: Callable) -> Callable:
        @functools.wraps(fn)
        def guarded(*args: Any, **kwargs: Any) -> Any:
            with memory_guard(doing):
                return fn(*args, **kwargs)

        return guarded

    return decorate


def _path(p: PathLike | None) -> Path | None:
    return None if p is None else Path(p)


def _choice(option: str, value: str | None, allowed: Sequence[str]) -> None:
    if value is not None and value not in allowed:
        raise BerthError(f"{option}: must be one of {', '.join(allowed)}; got {value!r}")


@_bounded("light", "reading a scenario")
def load_scenario(path: PathLike | None = None) -> Scenario:
    """A validated scenario (default: the bundled ``configs/paper_1mms.toml``)."""
    from berthcli.io.config import load_scenario as load

    return load(_path(path))


@_bounded("light", "reading a parameter file")
def load_params(path: PathLike) -> ParamFile:
    """A validated parameter file ([arm], [extended], [contact], [calibration])."""
    from berthcli.io.param_files import load_params as load

    return load(Path(path))


@_bounded("light", "reading a trace")
def read_trace(path: PathLike) -> Trace:
    """A canonical trace and its meta (docs/formats.md)."""
    from berthcli.io.traces import read_trace as read

    return read(Path(path))


# ---------------------------------------------------------------------------------------------
# berth inspect, berth init: what berth reads, and a starting scenario
# ---------------------------------------------------------------------------------------------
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


@_bounded("light", "inspecting a model")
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

    @_guarded("writing the scenario")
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


@_bounded("light", "drafting a scenario")
def init_scenario(trace: PathLike, *, out: PathLike | None = None, mjcf: PathLike | None = None,
                  names: dict[str, str] | None = None) -> InitResult:
    """A starting scenario for ``trace`` to be written at ``out`` (default: the trace's name
    with ``.toml``, in the current folder): masses and geometry from ``mjcf`` (``"bundled"``:
    the package's berthing.xml) when given, else placeholders; ``names``: the MJCF's bodies and
    sites."""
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
    made = draft(read(path), target, model, bundled=bundled, names=names)
    return InitResult(made.text, target, path, None if mjcf is None else str(mjcf),
                      made.placeholders, made.warnings)


# ---------------------------------------------------------------------------------------------
# berth import
# ---------------------------------------------------------------------------------------------
@_bounded("light", "importing a trace")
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
    return run(Path(source), _path(map_file), window=window, auto_window=auto_window,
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

    @_guarded("writing the results")
    def write(self, out: PathLike) -> None:
        """Merge the [contact] section into the parameter file ``out`` (other sections kept)."""
        from berthcli.io.param_files import write_params

        if self.problems:
            raise BerthError(f"{self.where}: {self.problems[0]}: not a fit; {out} not written")
        write_params(Path(out), {"contact": self.parameters})

    @_guarded("writing the figure")
    def plot(self, path: PathLike) -> None:
        """Measured vs fitted force and the histogram of k_t, per clamp."""
        from berthcli.report import contact_fit as report

        report.plot(self.fit, self.trace.t, Path(path), title=self.where)

    def summary(self) -> dict[str, Any]:
        from berthcli.report import contact_fit as report

        return report.summary(self.fit, trace=self.where)

    def table(self) -> str:
        from berthcli.fit.consistency import times
        from berthcli.fit.contact import against_reference
        from berthcli.io.config import display_path
        from berthcli.report import contact_fit as report
        from berthcli.report.escape import md_text

        c = self.scenario.contact
        ratio = against_reference(self.fit, {"k_sx": c.k_sx, "k_dx": c.k_dx})
        reference = (f"Against the [contact] of {md_text(display_path(self.scenario.path))} "
                     "(the paper's Table 5 in the bundled scenarios): "
                     + ", ".join(f"k_{clamp} {times(r)}" for clamp, r in ratio.items())
                     + " (information only: the trace's units are checked against the "
                     "scenario's masses)")
        return report.markdown_table(self.fit, trace=self.where, alpha_source=self.alpha_source,
                                     reference=reference)


@_bounded("light", "fitting the contact law")
def fit_contact(
    trace: PathLike, *, scenario: PathLike | None = None, alpha: float | None = None,
    fit_alpha: bool = False,
) -> ContactFitResult:
    """Contact stiffness and damping per clamp (paper Section 5, eqs. 10–12).

    ``alpha`` (s) fixes c = alpha k (default: the scenario's ``contact.alpha``); ``fit_alpha``
    fits k and c jointly by least squares instead. A fit that describes no spring–damper (not
    finite, k <= 0, c < 0, R² below -1) raises :class:`ComputationError`.
    """
    import math

    from berthcli.fit.contact import fit_contact as fit_law
    from berthcli.fit.contact import not_a_fit, refusal
    from berthcli.fit.contact import warnings as fit_warnings
    from berthcli.io.inputs import command_inputs

    if alpha is not None and fit_alpha:
        raise BerthError("--alpha and --fit-alpha: give one or the other")
    if alpha is not None and not (math.isfinite(alpha) and alpha >= 0.0):
        raise BerthError(f"--alpha: must be a finite number >= 0 s, got {alpha:g}")
    inputs = command_inputs(_path(scenario), None, [Path(trace)], None)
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


# ---------------------------------------------------------------------------------------------
# berth calibrate
# ---------------------------------------------------------------------------------------------
@dataclass
class CalibrationResult:
    """A PSO calibration (Section 4) with the scenario it used, its traces and the R² per
    channel (18 values) of the calibrated model on each trace."""

    calibration: Calibration
    scenario: Scenario
    traces: list[Trace]
    r2: list[np.ndarray]
    warnings: list[str]
    notes: list[str]  # the choices made for the user (scenario, stages)
    campaign: dict[str, Any] | None = None  # --campaign: the split and the held-out scores
    identifiability: dict[str, Any] | None = None  # --identifiability, at the optimum

    @property
    def contact_note(self) -> str | None:
        """Where the contact law held fixed came from, when it was fitted here."""
        if self.calibration.contact_source != "fitted":
            return None
        return ("contact parameters: fitted to the trace(s) as fit-contact does "
                f"(alpha = {self.scenario.contact.alpha:g} s)")

    @_guarded("writing the results")
    def write(self, out: PathLike) -> None:
        """Parameter file ``out`` (merged into an existing one), its ``.history.csv`` and
        ``.convergence.png``, as one unit."""
        from berthcli.report import calibration as report

        report.write_outputs(Path(out), self.calibration, self.scenario, self.traces)

    def summary(self) -> dict[str, Any]:
        from berthcli.report import calibration as report

        out = report.summary(self.calibration, self.scenario, self.traces, self.r2)
        if self.campaign is not None:
            out["campaign"] = self.campaign
        if self.identifiability is not None:
            out["identifiability"] = self.identifiability
        return out

    def calibrated_scenario(self) -> Scenario:
        """The scenario with the calibrated arm in place of its own."""
        cal, sc = self.calibration, self.scenario
        if cal.space.model == "extended":
            return replace(sc, extended=replace(sc.extended, arm=cal.extended))
        return replace(sc, arm=cal.arm)

    def table(self) -> str:
        from berthcli.report import calibration as report
        from berthcli.report.escape import md_text

        cal = self.calibration
        title = (f"Calibrated arm parameters ({md_text(self.scenario.name)}, {cal.space.model} "
                 "model)")
        text = report.markdown_table(cal, self.r2[0][:9], title)
        if self.campaign is not None:
            text += "\n" + self.campaign["table"]
        if self.identifiability is not None:
            from berthcli.fit.identifiability import markdown

            text += "\n" + markdown(self.identifiability, "Identifiability at the optimum")
        return text


def output_files(out: PathLike) -> list[Path]:
    """What :meth:`CalibrationResult.write` writes for ``out``; a name with no file name in it
    (``''``, ``.``, ``/``: the history's name is made from it) is refused."""
    out = Path(out)
    if out.name in ("", ".."):
        raise BerthError(f"--out: {str(out)!r} names a folder, not a parameter file (give e.g. "
                         "--out params.toml)")
    return [out, *(out.with_name(out.stem + s) for s in (".history.csv", ".convergence.png"))]


@_bounded("kernels", "calibrating")
def calibrate(
    traces: Sequence[PathLike] | None = None, *, scenario: PathLike | None = None,
    params: PathLike | None = None, window: Window | None = None, penetration: str | None = None,
    model: str | None = None, particles: int | None = None, iterations: int | None = None,
    stall: int | None = None, ftol: float | None = None, seed: int | None = None,
    normalise: str | None = None, channels: str | None = None, restarts: int = 1,
    polish: bool | None = None, progress: Callable[[int, int, float], None] | None = None,
    stages: tuple[float, float] | None = None,
    campaign: PathLike | None = None, train: str | None = None,
    identifiability: bool = False, starts: int = 6,
) -> CalibrationResult:
    """PSO on the arm's stiffness and damping (Tables 4 and 6), one parameter set for all
    ``traces`` (default: the scenario's own, over its window), the objective summed.

    The contact law is held fixed: the parameter file's [contact], else fitted to the traces as
    :func:`fit_contact` does. Settings left None are the scenario's [calibration].
    ``stages`` (swarm_s, polish_s): the swarm runs over the first swarm_s seconds of each
    trace, then the polish over its first polish_s on the long objective (docs/validation.md).

    ``identifiability``: then analyse the optimum on the traces (:func:`identifiability_of`,
    ``starts`` least-squares starts).

    ``campaign`` (a campaign folder) with ``train`` (a fraction or a list of cases,
    :func:`berthcli.campaign.envelope.training_split`): a joint fit on the training cases'
    traces (the scenario defaulting to the campaign's), scored on the held-out cases with both
    clamp force sources as ``berth campaign validate`` scores them.
    """
    if not 1 <= starts <= MAX_STARTS:
        raise BerthError(f"--starts: must be 1 to {MAX_STARTS}, got {starts}")
    if campaign is not None:
        result = _calibrate_campaign(
            traces, campaign, train, scenario=scenario, params=params, window=window,
            penetration=penetration, model=model, particles=particles, iterations=iterations,
            stall=stall, ftol=ftol, seed=seed, normalise=normalise, channels=channels,
            restarts=restarts, polish=polish, progress=progress, stages=stages)
    elif train is not None:
        raise BerthError("--train: only with --campaign DIR")
    else:
        result = _calibrate(traces, scenario=scenario, params=params, window=window,
                            penetration=penetration, model=model, particles=particles,
                            iterations=iterations, stall=stall, ftol=ftol, seed=seed,
                            normalise=normalise, channels=channels, restarts=restarts,
                            polish=polish, progress=progress, stages=stages)
    if identifiability:
        result.identifiability = identifiability_of(
            result.calibrated_scenario(), result.traces, result.calibration.space.model,
            starts, result.calibration.seed)
    return result


def _calibrate(
    traces: Sequence[PathLike] | None, *, scenario: PathLike | None,
    params: PathLike | None, window: Window | None, penetration: str | None,
    model: str | None, particles: int | None, iterations: int | None, stall: int | None,
    ftol: float | None, seed: int | None, normalise: str | None, channels: str | None,
    restarts: int, polish: bool | None, progress: Callable[[int, int, float], None] | None,
    stages: tuple[float, float] | None = None,
) -> CalibrationResult:
    """:func:`calibrate` on traces (no campaign, no identifiability)."""
    from berthcli.fit.calibrate import calibrate as run
    from berthcli.fit.calibrate import fit_quality, with_contact
    from berthcli.fit.metrics import CHANNELS, NORMALISE
    from berthcli.io.inputs import checked, command_inputs, with_penetration
    from berthcli.io.traces import read_trace

    for option, value, allowed in (("--normalise", normalise, NORMALISE),
                                   ("--channels", channels, CHANNELS), ("--model", model, MODELS)):
        _choice(option, value, allowed)
    paths = [Path(t) for t in traces] if traces else None
    inputs = command_inputs(_path(scenario), _path(params), paths, window)
    sc, pf, refs = with_penetration(inputs.scenario, penetration), inputs.params, inputs.traces
    long_traces = None
    stages, staged, warned = _default_stages(refs, stages, window, polish)
    if stages is not None:
        swarm_s, polish_s = stages
        if not (math.isfinite(polish_s) and 0.0 < swarm_s <= polish_s):
            raise BerthError(f"--stages: need 0 < SWARM_S <= POLISH_S, got "
                             f"{swarm_s:g},{polish_s:g}")
        for option, given in (("--window", window is not None), ("--no-polish", polish is False)):
            if given:
                raise BerthError(f"--stages: the stages set the windows and the polish; drop "
                                 f"{option}")
        full = refs  # TRACE arguments as read (no --window): the whole traces
        if not paths:
            full = [read_trace(sc.trace)]
            inputs.warnings.extend(checked(full[0], sc, pf))
        refs, long_traces = ([t.first(span, where="--stages") for t in full] for span in stages)
    sc, source = with_contact(sc, refs, pf.contact if pf is not None else None)
    warned = [*inputs.warnings, *warned]
    cal = run(sc, refs, model=model, particles=particles, iterations=iterations, stall=stall,
              ftol=ftol, seed=seed, normalise=normalise, channels=channels, restarts=restarts,
              polish=polish, progress=progress, long_traces=long_traces)
    cal.contact_source = source
    if cal.polish is not None and "failed" in cal.polish:
        warned.append(f"the least-squares polish failed ({cal.polish['failed']}); the "
                      "PSO result is kept")
    return CalibrationResult(cal, sc, refs, [fit_quality(sc, tr, cal) for tr in refs], warned,
                             [n for n in (inputs.note, staged) if n])


def _default_stages(traces: Sequence[Trace], stages: tuple[float, float] | None,
                    window: Window | None, polish: bool | None
                    ) -> tuple[tuple[float, float] | None, str | None, list[str]]:
    """(stages, note, warnings): ``--stages`` for traces longer than :data:`LONG_S` when none
    was given, the swarm over the paper's window and the polish over the whole traces
    (docs/validation.md). With ``--window`` the user chose the span; with ``--no-polish`` there
    is no second stage, so the swarm runs over the whole traces and a warning says how to make
    it fast."""
    from berthcli.fit.calibrate import SWARM_WINDOW_S

    span = min(float(t.t[-1] - t.t[0]) for t in traces)
    if stages is not None or window is not None or span <= LONG_S:
        return stages, None, []
    fast = f"--stages {SWARM_WINDOW_S:g},{span:g}"
    if polish is False:
        return None, None, [
            f"the traces are {span:g} s long: the swarm runs over all of them, which is slow; "
            f"{fast} runs it over {SWARM_WINDOW_S * 1e3:g} ms and polishes over the whole traces"]
    return (SWARM_WINDOW_S, span), (
        f"the traces are {span:g} s long: the swarm runs over their first "
        f"{SWARM_WINDOW_S * 1e3:g} ms, the polish over all {span:g} s (as {fast}; give --stages "
        f"{span:g},{span:g} for the swarm over the whole traces)"), []


LONG_S = 0.1  # s: a trace longer than this is calibrated in two stages unless told otherwise


def _calibrate_campaign(traces, campaign: PathLike, train: str | None, *, scenario, params,
                        window, **settings) -> CalibrationResult:
    """:func:`calibrate` on a campaign's training cases, then scored on the held-out ones."""
    from dataclasses import replace as dc_replace

    from berthcli.campaign import envelope as env
    from berthcli.io.config import ContactLaw, ParamFile, load_scenario
    from berthcli.report.envelope import envelope_table, worst_lines

    if traces:
        raise BerthError("TRACE and --campaign: give one or the other")
    if train is None:
        raise BerthError("--campaign: needs --train FRACTION|LIST (the cases to fit on)")
    folder = Path(campaign)
    record = env.read_record(folder)
    if any("friction" in c["factors"] for c in record["cases"]):
        raise BerthError(f"--campaign: {folder} varies friction; a joint fit runs one scenario, "
                         "so its cases must share the friction coefficient")
    sc_path = _path(scenario) or Path(record["scenario"])
    seed = settings["seed"]
    split_seed = load_scenario(sc_path).calibration.seed if seed is None else seed
    training, holdout = env.training_split(folder, train, split_seed)
    result = _calibrate([folder / f"{n}.csv" for n in training], scenario=sc_path,
                        params=params, window=window, **settings)
    cal, sc = result.calibration, result.scenario
    c = sc.contact
    record_cal = {"model": cal.space.model, "penetration": c.penetration,
                  "traces": [f"{n}.csv" for n in training]}
    fitted = ParamFile(
        path=Path("calibration.toml"),
        arm=cal.arm if cal.space.model == "paper" else None,
        contact=ContactLaw(c.k_sx, c.c_sx, c.k_dx, c.c_dx, c.alpha),
        extended=cal.extended if cal.space.model == "extended" else None,
        other={"calibration": record_cal})
    scored = env.evaluate(folder, scenario=sc_path, cases=holdout, param_file=fitted)
    key, label = scored.models[-1] if scored.models else ("", "")
    table = (envelope_table(scored, key, f"held-out cases, {label}").markdown() + "\n"
             + "\n".join(worst_lines(scored, key)) + "\n") if holdout else ""
    return dc_replace(result, campaign={
        "folder": str(folder), "train": training, "holdout": holdout,
        "holdout_scores": env.summary(scored)["cases"], "table": table})


# ---------------------------------------------------------------------------------------------
# berth identify
# ---------------------------------------------------------------------------------------------
MAX_STARTS = 100


def identifiability_of(scenario: Scenario, traces: Sequence[Trace], model: str,
                       starts: int = 6, seed: int | None = None) -> dict[str, Any]:
    """Identifiability of the arm parameters the scenario carries (its parameter file applied)
    at their optimum on ``traces`` (:mod:`berthcli.fit.identifiability`)."""
    from berthcli.fit.calibrate import make_case
    from berthcli.fit.identifiability import analyse
    from berthcli.fit.space import space_for
    from berthcli.integrate.solvers import warm_up
    from berthcli.io.config import display_path

    if not 1 <= starts <= MAX_STARTS:
        raise BerthError(f"--starts: must be 1 to {MAX_STARTS}, got {starts}")
    space = space_for(scenario, model)
    cases = [make_case(scenario, tr, "variance", "all", model) for tr in traces]
    base = cases[0].problem.p
    warm_up("kernel", cases[0].problem)
    tol = (scenario.solver.rtol, scenario.solver.atol, scenario.solver.max_step)
    out = analyse(cases, base, space, base[space.columns], tol, starts=starts,
                  seed=scenario.calibration.seed if seed is None else seed)
    return {"model": model, "penetration": scenario.contact.penetration,
            "traces": [display_path(t.path) for t in traces], **out}


@_bounded("kernels", "analysing identifiability")
def identify(
    traces: Sequence[PathLike] | None = None, *, scenario: PathLike | None = None,
    params: PathLike | None = None, model: str | None = None, penetration: str | None = None,
    window: Window | None = None, starts: int = 6, seed: int | None = None,
) -> dict[str, Any]:
    """Which arm parameters of a parameter file (default: the scenario's own) the traces pin
    down: Fisher information under a stated noise model, profiles, multi-start spread."""
    from berthcli.io.config import display_path
    from berthcli.io.inputs import command_inputs, with_penetration
    from berthcli.io.param_files import model_for, penetration_for

    _choice("--model", model, MODELS)
    inputs = command_inputs(_path(scenario), _path(params),
                            [Path(t) for t in traces] if traces else None, window)
    sc, pf = inputs.scenario, inputs.params
    source, warning = penetration_for(pf, penetration, sc)
    sc = with_penetration(sc, source)
    chosen = model_for(pf, model, sc)
    result = identifiability_of(sc, inputs.traces, chosen, starts, seed)
    result["params"] = display_path(pf.path) if pf is not None else None
    result["warnings"] = [*inputs.warnings, *([warning] if warning else [])]
    return result


# ---------------------------------------------------------------------------------------------
# berth simulate
# ---------------------------------------------------------------------------------------------
@dataclass
class SimulationResult:
    """One run of the LPM: the simulated trace, the solver's result and the choices made."""

    trace: Trace
    result: Result
    model: str
    penetration: str
    note: str | None
    warnings: list[str] = field(default_factory=list)  # the trace's checks, the source's record

    @_guarded("writing the results")
    def write(self, out: PathLike) -> None:
        """The simulated trace as a canonical CSV with its meta."""
        self.trace.write(Path(out))

    def summary(self) -> dict[str, Any]:
        t = self.trace.t
        return {"model": self.model, "penetration": self.penetration,
                "solver": self.result.solver, "samples": len(self.trace),
                "sim_s": float(t[-1] - t[0]), "wall_s": self.result.wall_s, **self.result.stats}


@dataclass
class _RunInputs:
    """What one run of :func:`simulate` (or a rig's) reads: the scenario with the parameter file
    and the clamp force source applied, the file, the reference trace, the model, and what to
    say about the choices (docs/cli.md, "berth simulate")."""

    scenario: Scenario
    params: ParamFile | None
    reference: Trace | None
    model: str
    note: str | None
    warnings: list[str]


def _run_inputs(trace: PathLike | None, scenario: PathLike | None, params: PathLike | None,
                model: str | None, penetration: str | None) -> _RunInputs:
    from berthcli.io.inputs import command_inputs, scenario_and_params, with_penetration
    from berthcli.io.param_files import model_for, penetration_for

    _choice("--model", model, MODELS)
    reference, note, warned = None, None, []
    if trace is not None:
        inputs = command_inputs(_path(scenario), _path(params), [Path(trace)], None)
        sc, pf, (reference,), note = inputs.scenario, inputs.params, inputs.traces, inputs.note
        warned = inputs.warnings
    else:
        sc, pf = scenario_and_params(_path(scenario), _path(params))
    source, warning = penetration_for(pf, penetration, sc)
    sc = with_penetration(sc, source)
    return _RunInputs(sc, pf, reference, model_for(pf, model, sc), note,
                      [*warned, *([warning] if warning else [])])


@_bounded("kernels", "simulating")
def simulate(
    *, trace: PathLike | None = None, scenario: PathLike | None = None,
    params: PathLike | None = None, solver: str | None = None, t_end: float | None = None,
    model: str | None = None, penetration: str | None = None, step: float | None = None,
    substeps: int | None = None,
) -> SimulationResult:
    """Run the LPM (eq. 7, or the extended model) with one solver.

    ``step`` (s) and ``substeps``: the communication step and RK4 substeps of the ``fixed``
    solver (free-running only; default 1 ms and 10, :mod:`berthcli.integrate.fixed`).

    With ``trace``: its initial state, time grid and (for ``penetration="trace"``) clamp
    penetrations; without: the scenario's initial velocities with the penetration held. The
    model is ``model``, else the parameter file's only model section, else the scenario's.
    """
    from berthcli.simulation import simulate as run

    inp = _run_inputs(trace, scenario, params, model, penetration)
    sim, result = run(inp.scenario, inp.reference, solver=solver, t_end=t_end, model=inp.model,
                      step=step, substeps=substeps)
    return SimulationResult(sim, result, inp.model, inp.scenario.contact.penetration, inp.note,
                            inp.warnings)


# ---------------------------------------------------------------------------------------------
# berth realtime, berth export fmu: the free-running model in fixed steps
# ---------------------------------------------------------------------------------------------
@dataclass
class FreeRunning:
    """The free-running model (penetration = "model") a rig runs: its run setup (initial state
    from the trace's first sample, or the scenario), scenario, model, parameter file, and
    where each parameter group came from."""

    setup: Any  # berthcli.simulation.Setup
    scenario: Scenario
    model: str
    params: Path | None
    trace: Path | None
    note: str | None
    sources: dict[str, str] = field(default_factory=dict)  # parameter group -> where from
    warnings: list[str] = field(default_factory=list)  # the trace's physics checks


@_bounded("kernels", "setting up the free-running model")
def free_running(
    *, trace: PathLike | None = None, scenario: PathLike | None = None,
    params: PathLike | None = None, model: str | None = None, command: str = "berth realtime",
) -> FreeRunning:
    """The free-running problem of ``berth realtime`` and ``berth export fmu`` (``command``): as
    :func:`simulate` chooses scenario, parameters and model, with the clamp forces always the
    model's own; a parameter file calibrated with another source is refused."""
    from berthcli.io.param_files import calibrated_penetration, parameter_sources
    from berthcli.simulation import setup

    if params is not None:
        recorded = calibrated_penetration(load_params(params))
        if recorded is not None and recorded != "model":
            raise BerthError(
                f"{params}: calibrated with the clamp forces {SOURCE_WORDS.get(recorded, recorded)}"
                f" (penetration = {recorded!r}); {command} runs the free-running model, which "
                "needs a free-running calibration: make one with berth calibrate TRACE "
                "--scenario S.toml --penetration model --out FILE, S with the jaws in "
                "[geometry] (shipped: configs/calibrated_free_joint.toml)")
    inp = _run_inputs(trace, scenario, params, model, "model")
    run = setup(inp.scenario, inp.reference, model=inp.model, penetration="model")
    return FreeRunning(run, inp.scenario, inp.model, _path(params), _path(trace), inp.note,
                       parameter_sources(inp.scenario, inp.params, inp.model), inp.warnings)


SOURCE_WORDS = {"trace": "trace-driven", "hold": "held", "model": "free-running"}


@dataclass
class RealtimeResult:
    """``berth realtime``: wall time per communication step and the scheme's accuracy."""

    model: str
    times: Any  # berthcli.realtime.StepTimes
    accuracy: Any  # berthcli.realtime.Accuracy
    note: str | None
    sources: dict[str, str] = field(default_factory=dict)  # parameter group -> where from
    warnings: list[str] = field(default_factory=list)  # the trace's physics checks

    def summary(self) -> dict[str, Any]:
        t = self.times
        return {"model": self.model, "step_s": t.step_s, "substeps": t.substeps,
                "steps": int(t.ns.size), "simulated_s": t.step_s * t.ns.size,
                "p50_us": t.percentile_us(50), "p99_us": t.percentile_us(99),
                "max_us": t.max_us, "deadline_us": t.step_s * 1e6, "overruns": t.overruns,
                "max_error_m": self.accuracy.max_m,
                "max_position_error_m": self.accuracy.position_m,
                "max_deformation_error_m": self.accuracy.deformation_m,
                "error_window_s": self.accuracy.window_s, "parameters": self.sources}

    def table(self) -> str:
        s = self.summary()
        from berthcli.io.param_files import sources_line

        return (f"{s['model']} model, free-running, {s['steps']} steps of {s['step_s']:g} s "
                f"({s['substeps']} RK4 substeps each)\n{sources_line(self.sources)}\n"
                f"wall per step: p50 {s['p50_us']:.2f} us, p99 {s['p99_us']:.2f} us, max "
                f"{s['max_us']:.1f} us; deadline {s['deadline_us']:g} us, overruns "
                f"{s['overruns']}\n"
                f"max error vs the adaptive kernel over the first {s['error_window_s']:g} s: "
                f"{s['max_error_m']:.3g} m (positions {s['max_position_error_m']:.3g}, "
                f"deformation {s['max_deformation_error_m']:.3g})\n")


@_bounded("kernels", "running the real-time loop")
def realtime(
    *, trace: PathLike | None = None, scenario: PathLike | None = None,
    params: PathLike | None = None, model: str | None = None, step: float | None = None,
    substeps: int | None = None, steps: int | None = None,
) -> RealtimeResult:
    """Advance the free-running model ``steps`` communication steps (default 1e5) of ``step``
    (default 1 ms) with ``substeps`` RK4 substeps (default 10), as a rig would; the wall time of
    each step and the max error against the adaptive kernel (:mod:`berthcli.realtime`)."""
    from berthcli import realtime as rt
    from berthcli.integrate import fixed

    step = fixed.DEFAULT_STEP if step is None else step
    substeps = fixed.DEFAULT_SUBSTEPS if substeps is None else substeps
    steps = rt.DEFAULT_STEPS if steps is None else steps
    if not 1 <= steps <= rt.MAX_STEPS:
        raise BerthError(f"--steps: must be 1 to {rt.MAX_STEPS}, got {steps}")
    fixed.check_settings(step, substeps, rt.ACCURACY_WINDOW, "the accuracy window")
    fixed.check_settings(step, substeps, steps * step, f"the {steps} timed steps")
    free = free_running(trace=trace, scenario=scenario, params=params, model=model)
    problem = free.setup.problem
    acc = rt.accuracy(problem, step, substeps)
    times = rt.time_steps(problem, step, substeps, steps)
    return RealtimeResult(free.model, times, acc, free.note, free.sources, free.warnings)


@_bounded("kernels", "exporting the FMU")
def export_fmu(
    out: PathLike, *, params: PathLike, trace: PathLike | None = None,
    scenario: PathLike | None = None, model: str | None = None, step: float | None = None,
    substeps: int | None = None,
) -> Any:
    """Write the free-running model as an FMI 2.0 co-simulation FMU built from the project's C
    sources (:mod:`berthcli.fmu.export`): the calibrated parameters and geometry of ``params``,
    the initial state from the trace's first sample (or the scenario), the same default step
    and substeps as ``--solver fixed``. Returns :class:`berthcli.fmu.export.ExportedFMU`."""
    from berthcli.fmu import export as fmu
    from berthcli.integrate import fixed
    from berthcli.io.param_files import sources_line

    step = fixed.DEFAULT_STEP if step is None else step
    substeps = fixed.DEFAULT_SUBSTEPS if substeps is None else substeps
    fixed.check_settings(step, substeps)
    if Path(out).suffix != ".fmu":
        raise BerthError(f"--out: {out}: an FMU's name ends in .fmu")
    fmu.compiler()  # no compiler: one line now, before any work
    free = free_running(trace=trace, scenario=scenario, params=params, model=model,
                        command="berth export fmu")
    run = free.setup
    t = run.problem.t
    t_end = t[0] + 0.5 if free.trace is None or t[-1] - t[0] < 0.5 else t[-1]
    source = f"the first sample of {free.trace.name}" if free.trace else "the scenario"
    what = (f"berth free-running {free.model} LPM ({free.scenario.name}), "
            f"{sources_line(free.sources)}; initial state from {source}")
    exported = fmu.export(run.problem.p, run.problem.y0, run.origin, free.model, float(t[0]),
                          float(t_end), step, substeps, Path(out), what)
    return replace(exported, sources=free.sources, warnings=free.warnings)


# ---------------------------------------------------------------------------------------------
# berth validate
# ---------------------------------------------------------------------------------------------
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

        return rep.report_target(self.cases, _path(report_dir), self.every)

    @_guarded("writing the results")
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


@_bounded("light", "reading the validation cases")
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
        cases = [val.single_case(_path(scenario), _path(params), _path(trace), window,
                                 [Path(h) for h in holdout or []])]
    return [replace(c, scenario=with_penetration(c.scenario, penetration)) for c in cases], every


@_bounded("reports", "validating")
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


# ---------------------------------------------------------------------------------------------
# berth mission, orbit, reference
# ---------------------------------------------------------------------------------------------
@_bounded("reports", "running the mission")
def mission(
    scenario: PathLike | None = None, out: PathLike | None = None,
    log: Callable[[str], None] | None = None,
) -> tuple[MissionResult, Path]:
    """Run the hybrid mission (approach, arm, contact, berthing, unberthing, departure) and
    write its folder (default ``results/mission_<name>/``); returns the result and folder."""
    from berthcli.io.config import bundled
    from berthcli.mission import run_and_write

    return run_and_write(_path(scenario) or bundled("configs/mission_leo.toml"), _path(out),
                         log=log)


@_bounded("reports", "running the Monte Carlo missions")
def mission_monte_carlo(
    runs: int, *, scenario: PathLike | None = None, out: PathLike | None = None,
    seed: int = 0, workers: int | None = None, scheduler: str | None = None,
) -> tuple[MonteCarloResult, Path]:
    """``runs`` dispersed missions on Dask (:mod:`berthcli.mission.montecarlo`), written to
    ``out`` (default ``results/mission_<name>_mc/``); returns the result and the folder."""
    from berthcli.io.atomic import check_owned
    from berthcli.io.config import bundled
    from berthcli.io.targets import safe_name
    from berthcli.mission import load_mission
    from berthcli.mission.montecarlo import run_monte_carlo, write_outputs

    cfg = load_mission(_path(scenario) or bundled("configs/mission_leo.toml"))
    target = Path(out) if out is not None else Path("results") / f"mission_{safe_name(cfg.name)}_mc"
    check_owned("--out", target)
    result = run_monte_carlo(cfg, runs, seed, workers=workers, scheduler=scheduler)
    return result, write_outputs(result, target)


@_bounded("light", "propagating the orbit")
def propagate_orbit(
    state: Sequence[float], times: Sequence[float], *, a: float, e: float = 0.0,
    theta0: float = 0.0, model: str = "ya", body: str = "earth", mu: float | None = None,
    frame: str = "lvlh",
) -> tuple[np.ndarray, list[str]]:
    """The chaser's state relative to the target at ``times`` (s) from ``state`` at t = 0
    (x, y, z, vx, vy, vz in m, m/s, ``frame``); ``a`` in m. Returns the states and warnings."""
    import math
    import warnings

    import numpy as np

    from berthcli.mission import orbits, relative_motion

    choices = {"--model": (model, relative_motion.MODELS), "--body": (body, tuple(orbits.BODIES)),
               "--frame": (frame, orbits.FRAMES)}
    for option, (value, allowed) in choices.items():
        _choice(option, value, allowed)
    for option, value in (("--a", a), ("--e", e), ("--theta0", theta0), ("--mu", mu)):
        if value is not None and not math.isfinite(value):
            raise BerthError(f"{option}: must be finite, got {value}")
    if not 0.0 <= e < 1.0:
        raise BerthError(f"--e: must satisfy 0 <= e < 1 (a closed orbit), got {e:g}")
    if mu is not None and not mu > 0:
        raise BerthError(f"--mu: must be > 0 m^3/s^2, got {mu:g}")
    if not a <= orbits.MAX_SEMI_MAJOR_AXIS:
        raise BerthError(f"--a: must be <= {orbits.MAX_SEMI_MAJOR_AXIS / 1e3:g} km, got "
                         f"{a / 1e3:g}")
    central = orbits.get_body(body, mu=mu)
    if not a * (1.0 - e) > central.radius:
        raise BerthError(
            f"--a: periapsis a(1-e) = {a * (1.0 - e) / 1e3:g} km is not above the "
            f"{central.name}'s radius {central.radius / 1e3:g} km"
        )
    orbit = orbits.Orbit(a, e, theta0, central)
    if model == "two-body" and len(times):
        far = max(times, key=abs)
        why = relative_motion.two_body_span_problem(orbit, far)
        if why is not None:
            raise BerthError(f"--times: {why}")
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always", relative_motion.EccentricityWarning)
        states = relative_motion.propagate(model, orbit, list(state), list(times), t0=0.0,
                                           frame=frame)
    if not np.isfinite(states).all():
        i = int(np.argmax(~np.isfinite(states).all(axis=1)))
        raise ComputationError(f"orbit propagate: the state at t = {times[i]:g} s is not finite "
                               f"(overflow: --mu {central.mu:g} m^3/s^2, --a {a / 1e3:g} km?)")
    return states, [str(w.message) for w in caught]


@_bounded("kernels", "generating the multibody reference")
def generate_reference(
    out: PathLike, *, scenario: PathLike | None = None, duration: float | None = None,
    dt: float = 1e-5, sample: float = 1e-4, log: bool = True,
    progress: Callable[[str], None] | None = None,
) -> list[Path]:
    """Multibody reference traces from a MuJoCo model (the ``multibody`` extra): the scenario's
    ``[reference]`` one, default the bundled;
    returns the CSV paths written. ``log``: the wall time on stderr; ``progress(message)``:
    told before the MuJoCo run."""
    try:
        import mujoco  # noqa: F401
    except ImportError:
        raise BerthError(
            'berth reference needs MuJoCo, the optional extra: pip install -e ".[multibody]"'
        ) from None
    from berthcli.multibody.generate import generate

    out = Path(out)
    if out.exists() and not out.is_dir():
        raise BerthError(f"--out: {out} exists and is not a folder")
    return generate(load_scenario(scenario), out, duration=duration, dt=dt, sample=sample,
                    log=log, progress=progress)


# ---------------------------------------------------------------------------------------------
# berth campaign
# ---------------------------------------------------------------------------------------------
@_bounded("kernels", "generating the campaign")
def campaign_generate(
    campaign: PathLike, out: PathLike, *, workers: int | None = None,
    scheduler: str | None = None, log: Callable[[str], None] | None = None,
) -> GenerateRun:
    """The multibody reference of every unfinished case of a campaign TOML, on Dask (a local
    cluster of ``workers`` processes, or the cluster at ``scheduler``); returns a
    :class:`berthcli.campaign.generate.GenerateRun`. Failed cases are recorded, not raised."""
    from berthcli.campaign.generate import generate

    return generate(Path(campaign), Path(out), workers=workers, scheduler=scheduler, log=log)


@_bounded("reports", "validating the campaign")
def campaign_validate(
    folder: PathLike, *, params: PathLike | None = None, scenario: PathLike | None = None,
) -> Envelope:
    """Score a parameter file (default: the scenario's shipped ones) on every finished case of
    a campaign folder, both clamp force sources; returns a
    :class:`berthcli.campaign.envelope.Envelope` (``berthcli.report.envelope`` writes it)."""
    from berthcli.campaign.envelope import evaluate

    return evaluate(Path(folder), params=_path(params), scenario=_path(scenario))
