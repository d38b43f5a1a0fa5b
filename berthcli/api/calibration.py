"""``berth calibrate`` and ``berth identify``: PSO on the arm's stiffness and damping (paper
Section 4), and how well the traces determine each parameter."""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, replace
from pathlib import Path
from typing import TYPE_CHECKING, Any

from berthcli.api.common import (
    MODELS,
    PathLike,
    Window,
    as_input,
    as_path,
    bounded,
    check_choice,
    guarded,
)
from berthcli.errors import BerthError

if TYPE_CHECKING:
    import numpy as np

    from berthcli.api.common import ParamsIn, ScenarioIn, TraceIn
    from berthcli.fit.calibrate import Calibration
    from berthcli.io.config import Scenario
    from berthcli.io.traces import Trace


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

    @guarded("writing the results")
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
            from berthcli.report.identifiability import markdown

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


@bounded("kernels", "calibrating")
def calibrate(
    traces: Sequence[TraceIn] | None = None, *, scenario: ScenarioIn | None = None,
    params: ParamsIn | None = None, window: Window | None = None, penetration: str | None = None,
    model: str | None = None, particles: int | None = None, iterations: int | None = None,
    stall: int | None = None, ftol: float | None = None, seed: int | None = None,
    normalise: str | None = None, channels: str | None = None, restarts: int = 1,
    polish: bool | None = None, progress: Callable[[int, int, float], None] | None = None,
    stages: tuple[float, float] | None = None,
    campaign: PathLike | None = None, train: str | None = None,
    identifiability: bool = False, starts: int = 6,
    fix: Mapping[str, float | None] | None = None,
    bounds: Mapping[str, tuple[float, float]] | None = None,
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

    ``fix`` (name: value, None for the scenario's or parameter file's) holds parameters out of
    the search; ``bounds`` (name: (lower, upper)) replaces the bounds of others; names as the
    tables print them (``k_RX``, ``K_t,x``, ``K_g,y``). Both are recorded in the output.
    """
    if not 1 <= starts <= MAX_STARTS:
        raise BerthError(f"--starts: must be 1 to {MAX_STARTS}, got {starts}")
    if campaign is not None:
        result = _calibrate_campaign(
            traces, campaign, train, scenario=scenario, params=params, window=window,
            penetration=penetration, model=model, particles=particles, iterations=iterations,
            stall=stall, ftol=ftol, seed=seed, normalise=normalise, channels=channels,
            restarts=restarts, polish=polish, progress=progress, stages=stages, fix=fix,
            bounds=bounds)
    elif train is not None:
        raise BerthError("--train: only with --campaign DIR")
    else:
        result = _calibrate(traces, scenario=scenario, params=params, window=window,
                            penetration=penetration, model=model, particles=particles,
                            iterations=iterations, stall=stall, ftol=ftol, seed=seed,
                            normalise=normalise, channels=channels, restarts=restarts,
                            polish=polish, progress=progress, stages=stages, fix=fix,
                            bounds=bounds)
    if identifiability:
        result.identifiability = identifiability_of(
            result.calibrated_scenario(), result.traces, result.calibration.space.model,
            starts, result.calibration.seed)
    return result


def _calibrate(
    traces: Sequence[TraceIn] | None, *, scenario: ScenarioIn | None,
    params: ParamsIn | None, window: Window | None, penetration: str | None,
    model: str | None, particles: int | None, iterations: int | None, stall: int | None,
    ftol: float | None, seed: int | None, normalise: str | None, channels: str | None,
    restarts: int, polish: bool | None, progress: Callable[[int, int, float], None] | None,
    stages: tuple[float, float] | None = None,
    fix: Mapping[str, float | None] | None = None,
    bounds: Mapping[str, tuple[float, float]] | None = None,
) -> CalibrationResult:
    """:func:`calibrate` on traces (no campaign, no identifiability)."""
    from berthcli.fit.calibrate import calibrate as run
    from berthcli.fit.calibrate import fit_quality, with_contact
    from berthcli.fit.metrics import CHANNELS, NORMALISE
    from berthcli.io.inputs import checked, command_inputs, with_penetration
    from berthcli.io.traces import read_trace

    for option, value, allowed in (("--normalise", normalise, NORMALISE),
                                   ("--channels", channels, CHANNELS), ("--model", model, MODELS)):
        check_choice(option, value, allowed)
    paths = [as_input(t) for t in traces] if traces else None
    inputs = command_inputs(as_input(scenario), as_input(params), paths, window)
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
              polish=polish, progress=progress, long_traces=long_traces, fix=fix, bounds=bounds)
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
    from berthcli.report.envelope import envelope_table, summary, worst_lines

    if traces:
        raise BerthError("TRACE and --campaign: give one or the other")
    if train is None:
        raise BerthError("--campaign: needs --train FRACTION|LIST (the cases to fit on)")
    folder = Path(campaign)
    record = env.read_record(folder)
    if record.get("reference") == "cooperative":
        raise BerthError(f"--campaign: {folder} is a cooperative campaign; berth calibrate "
                         "--campaign fits single-reference ones (the cooperative LPM calibrates "
                         "with --scenario configs/coop.toml and its traces)")
    if any("friction" in c["factors"] for c in record["cases"]):
        raise BerthError(f"--campaign: {folder} varies friction; a joint fit runs one scenario, "
                         "so its cases must share the friction coefficient")
    sc_path = as_path(scenario) or Path(record["scenario"])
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
        "holdout_scores": summary(scored)["cases"], "table": table})


# ---------------------------------------------------------------------------------------------
# berth identify
# ---------------------------------------------------------------------------------------------
MAX_STARTS = 100


def identifiability_of(scenario: Scenario, traces: Sequence[Trace], model: str,
                       starts: int = 6, seed: int | None = None,
                       progress: Callable[[str], None] | None = None) -> dict[str, Any]:
    """Identifiability of the arm parameters the scenario carries (its parameter file applied)
    at their optimum on ``traces`` (:mod:`berthcli.fit.identifiability`); ``progress`` is
    told each step."""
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
    warm_up("kernel", cases[0].problem, batch=True)
    tol = (scenario.solver.rtol, scenario.solver.atol, scenario.solver.max_step)
    out = analyse(cases, base, space, base[space.columns], tol, starts=starts,
                  seed=scenario.calibration.seed if seed is None else seed, progress=progress)
    return {"model": model, "penetration": scenario.contact.penetration,
            "traces": [display_path(t.path) for t in traces], **out}


@bounded("kernels", "analysing identifiability")
def identify(
    traces: Sequence[TraceIn] | None = None, *, scenario: ScenarioIn | None = None,
    params: ParamsIn | None = None, model: str | None = None, penetration: str | None = None,
    window: Window | None = None, starts: int = 6, seed: int | None = None,
    progress: Callable[[str], None] | None = None,
) -> dict[str, Any]:
    """Which arm parameters of a parameter file (default: the scenario's own) the traces pin
    down: Fisher information under a stated noise model, profiles, multi-start spread;
    ``progress(message)`` is told each step."""
    from berthcli.io.config import display_path
    from berthcli.io.inputs import command_inputs, with_penetration
    from berthcli.io.param_files import model_for, penetration_for

    check_choice("--model", model, MODELS)
    inputs = command_inputs(as_input(scenario), as_input(params),
                            [as_input(t) for t in traces] if traces else None, window)
    sc, pf = inputs.scenario, inputs.params
    source, warning = penetration_for(pf, penetration, sc)
    sc = with_penetration(sc, source)
    chosen = model_for(pf, model, sc)
    result = identifiability_of(sc, inputs.traces, chosen, starts, seed, progress)
    result["params"] = display_path(pf.path) if pf is not None else None
    result["warnings"] = [*inputs.warnings, *([warning] if warning else [])]
    return result
