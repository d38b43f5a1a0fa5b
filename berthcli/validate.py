"""``berth validate``: how well the LPM reproduces the multibody reference, and how fast.

The paper validates its LPM two ways (Ferrauto et al., Sections 4-5):

- accuracy: R² = 1 - RSS/TSS (its "r") of the LPM's absolute positions against the multibody
  trace, body by body and axis by axis (Figs. 4-6 and 9-11), and the two clamps' normal forces
  (Figs. 7-8 and 12-13);
- speed: Table 7, the mean wall time of each MATLAB solver over 5 runs of the 0.025 s window,
  beside the mean r of displacements it reaches.

This module computes both for a list of labelled *models*. A :class:`Model` is a label, its
parameters and a function that runs it along a reference trace with a named solver, returning a
canonical trace; everything downstream (scores, timing, tables, figures, JSON) loops over the
list: the paper's eq. (7) and the extended LPM (docs/models.md), see :func:`models_for`.

Beyond the paper, the same parameters are scored on a *hold-out* trace they were not calibrated
on (e.g. the 1 mm/s parameters on the 3 mm/s trace), since the paper re-fits per velocity and
never shows how the fit carries over. Everything here is numbers;
:mod:`berthcli.report.validation` turns them into tables, figures and files.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from berthcli.errors import BerthError, is_file
from berthcli.fit.scores import SHORT, Scores, horizon_scores, long_trace, score
from berthcli.io.config import ParamFile, Scenario, bundled, load_scenario
from berthcli.io.history import read_history
from berthcli.io.param_files import load_params
from berthcli.io.traces import Trace, sha256_file
from berthcli.models.params import CENTRE, Parameter, ParameterSet

# Scenarios ``berth validate`` runs when given none (docs/validation.md): the paper's two cases,
# each with its shipped calibrated parameter file and its bundled MuJoCo reference trace.
BUNDLED_SCENARIOS = ("configs/paper_1mms.toml", "configs/paper_3mms.toml")
# The blind hold-out: a third approach case generated once after every modelling and
# calibration choice was made, and never used to make one (configs/blind_2mms.toml): the
# headline hold-out figure. The cross hold-out between the two paper cases is not blind: the
# arm site, the objective and the channels were chosen looking at it.
BLIND_SCENARIO = "configs/blind_2mms.toml"
DEFAULT_REPEATS = 5  # the paper averages Table 7 over 5 simulations (Section 5)
MAX_REPEATS = 1000  # timed runs per solver: more is a typo

# Table 7 of the paper: MATLAB solver, mean wall time over 5 runs [s], mean r of displacements.
# Measured on the paper's laptop (Dell Inspiron, Intel Core i7, 16 GB) for the 1 mm/s case,
# 0.025 s simulated. The paper prints ode23 twice with the same figures; it is listed once here.
PAPER_TABLE7: dict[str, tuple[float, float]] = {
    "ode23": (0.0405, 0.6434),
    "ode23t": (0.0186, 0.6434),
    "ode23tb": (0.0520, 0.6434),
    "ode23s": (0.1990, 0.6434),
    "ode45": (0.0795, 0.6434),
    "ode15s": (0.0657, 0.6440),
    "ode113": (0.0785, 0.6434),
    "ode78": (0.1243, 0.6434),
}
PAPER_TABLE7_SIM_S = 0.025
PAPER_TABLE7_LABEL = "the paper's MATLAB figures on its laptop (Intel i7, Table 7)"

Progress = Callable[[str], None]


# --------------------------------------------------------------------------------------------
# models
# --------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class ModelRun:
    """One simulation of a model along a reference trace: the canonical trace it produced (on the
    reference's time grid, absolute positions, model normal forces) and the solver's wall time,
    which excludes JIT compilation."""

    trace: Trace
    solver: str
    wall_s: float
    stats: dict[str, Any] = field(default_factory=dict)


@dataclass(frozen=True)
class Model:
    """A labelled LPM variant to validate: what it is, its parameters, the solvers it runs with,
    and ``simulate(reference, solver) -> ModelRun``, its trajectory along a reference trace."""

    key: str  # short name for files and JSON: "paper"
    label: str  # for tables and legends: "paper (eq. 7)"
    description: str
    parameters: ParameterSet
    solvers: tuple[str, ...]
    simulate: Callable[[Trace, str, str], ModelRun]  # (reference, solver, penetration)
    source: Path | None = None  # the parameter file the parameters came from
    at_bounds: tuple[str, ...] = ()  # parameters its calibration left on a bound
    penetration: str = "trace"  # the clamp force source it was calibrated with
    fitted_on: frozenset[str] | None = None  # sha256 of the traces it was calibrated on

    @property
    def name(self) -> str:
        """The LPM it runs, as ``--model`` names it: "paper" or "extended"."""
        return "paper" if self.key == "paper" else "extended"


def _calibration_record(pf: ParamFile | None) -> dict[str, Any]:
    record = pf.other.get("calibration") if pf is not None else None
    return record if isinstance(record, dict) else {}


def _fitted_on(pf: ParamFile | None) -> frozenset[str] | None:
    """The sha256 of the traces a parameter file's calibration record lists; None: no record
    (the scenario's own parameters, or a file written by hand)."""
    shas = _calibration_record(pf).get("trace_sha256")
    return frozenset(shas) if isinstance(shas, list) else None


def trace_kind(model: Model, shas: tuple[str | None, ...], blind: bool) -> str:
    """"in-sample" when the parameters were calibrated on the trace (its sha256, or that of its
    long version, the same run, is in their record), else "blind hold-out" for the case no
    choice has seen, "hold-out" for any other trace, or "no calibration record"."""
    if model.fitted_on is not None and any(s in model.fitted_on for s in shas if s):
        return "in-sample"
    if blind:
        return "blind hold-out"
    return "hold-out" if model.fitted_on is not None else "no calibration record"


def _runner(scenario: Scenario, model: str) -> Callable[[Trace, str, str], ModelRun]:
    """``simulate(reference, solver, penetration)`` of one model: the run ``berth simulate
    --scenario S --params P --model M --penetration SOURCE --trace REFERENCE`` makes
    (:func:`berthcli.simulation.simulate`, the one code path of both commands)."""
    from berthcli.simulation import simulate as run

    def simulate(reference: Trace, solver: str, penetration: str) -> ModelRun:
        trace, result = run(scenario, reference, solver=solver, model=model,
                            penetration=penetration, generator="berth validate")
        return ModelRun(trace, solver, result.wall_s, dict(result.stats))

    return simulate


def paper_model(scenario: Scenario, pf: ParamFile | None = None) -> Model:
    """The paper's 3-mass LPM, eq. (7), with the parameters of ``pf`` (default: the scenario's
    own [arm] and [contact]) applied to ``scenario``."""
    from berthcli.integrate.solvers import SOLVERS
    from berthcli.io.param_files import penetration_for

    sc = scenario.with_params(pf) if pf is not None else scenario
    penetration, _ = penetration_for(pf, None, sc)
    return Model(
        key="paper",
        label="paper (eq. 7)",
        description="3-mass LPM of eq. (7): arm spring-dampers, clamp spring-dampers, Karnopp "
        "stick-slip friction",
        parameters=sc.lpm_params().parameters(),
        solvers=tuple(SOLVERS) if penetration != "model" else ("kernel",),
        simulate=_runner(sc, "paper"),
        source=pf.path if pf is not None else None,
        at_bounds=tuple(_calibration_record(pf).get("at_bounds", [])),
        penetration=penetration,
        fitted_on=_fitted_on(pf),
    )


def extended_model(scenario: Scenario, pf: ParamFile) -> Model:
    """The extended LPM of docs/models.md with the [extended] arm (and the other sections) of a
    parameter file applied to ``scenario``."""
    from berthcli.integrate.solvers import COMPILED_SOLVERS
    from berthcli.io.param_files import penetration_for

    assert pf.extended is not None
    arm = pf.extended
    sc = scenario.with_params(pf)
    record = _calibration_record(pf)
    traces = record.get("traces", [])
    on = " + ".join(Path(t).stem for t in traces) if traces else pf.path.stem
    table = ParameterSet(Parameter(name, value) for name, value in arm.named(arm.grasp).items())
    key = "extended_" + "_".join(Path(t).stem for t in traces) if traces else "extended"
    links = ", links as bodies" if sc.geometry is not None and sc.geometry.links else ""
    return Model(
        key=key,
        label=("extended" + (", 6×6 arm + grasp" if arm.matrix else "") + links
               + (", fit free-running on " if record.get("penetration") == "model"
                  else ", fit on ") + on),
        description="extended LPM: end-effector and target rotation, the arm at "
        f"{_arm_site(sc)} ("
        + ("the multibody arm's 6 x 6 stiffness and damping scaled per degree of freedom"
           if arm.matrix else "translational and rotational spring-dampers")
        + ("; a rotational spring-damper at the grasp" if arm.grasp else "")
        + ("; free-running, the arm's links as bodies (the links model)" if links else "")
        + "), the net clamp force X_n, friction at "
        f"the contact point; arm parameters from {pf.path.name} (calibrated on {on})",
        parameters=table,
        solvers=tuple(s for s in COMPILED_SOLVERS if s != "rk4"),
        simulate=_runner(sc, "extended"),
        source=pf.path,
        at_bounds=tuple(record.get("at_bounds", [])),
        penetration=penetration_for(pf, None, sc)[0],
        fitted_on=_fitted_on(pf),
    )


def _arm_site(scenario: Scenario) -> str:
    site = scenario.geometry.arm_site if scenario.geometry is not None else ""
    if site == CENTRE:
        return "the arm's centre of compliance"
    return f"site {site!r} of the multibody model" if site else "the [geometry] offset a3"


def models_for(scenario: Scenario, params: ParamFile | None = None) -> list[Model]:
    """The models validated side by side for a scenario: the paper's eq. (7) first (when the
    parameters hold an [arm], or none were given), then the extended model for the [extended]
    section of ``params`` or, without one, for each of the scenario's ``params_extended``.

    ``scenario`` as loaded, no parameter file applied: each model applies its own file, so that
    each runs what ``berth simulate --scenario S --params FILE`` runs."""
    from berthcli.io.param_files import load_params

    extended = []
    if params is not None and params.extended is not None:
        extended = [params]
    elif params is None or params.path == scenario.params:
        extended = [load_params(path) for path in scenario.params_extended]
    models = [] if params is not None and params.arm is None and extended else [
        paper_model(scenario, params)]
    return models + [extended_model(scenario, pf) for pf in extended]


# --------------------------------------------------------------------------------------------
# solver timing (Table 7)
# --------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class SolverTiming:
    """One row of Table 7: wall times of ``repeats`` runs, simulated time and accuracy."""

    model: str  # Model.key
    name: str
    method: str
    walls: tuple[float, ...]
    sim_s: float
    mean_r2: float | None  # mean R² of displacements reached with this solver

    @property
    def wall_mean(self) -> float:
        return float(np.mean(self.walls))

    @property
    def wall_min(self) -> float:
        return float(np.min(self.walls))

    @property
    def wall_max(self) -> float:
        return float(np.max(self.walls))

    @property
    def realtime_ratio(self) -> float:
        """Wall time over simulated time (docs/validation.md): below 1 is faster than real time."""
        return self.wall_mean / self.sim_s

    @property
    def faster_than_realtime(self) -> float:
        """Simulated time over wall time: "N x faster than real time"."""
        return self.sim_s / self.wall_mean

    @property
    def paper(self) -> tuple[float, float] | None:
        """The paper's (wall s, mean r) for this solver, or None (e.g. the compiled kernel)."""
        return PAPER_TABLE7.get(self.name)


def time_solvers(
    model: Model,
    reference: Trace,
    solvers: tuple[str, ...],
    repeats: int,
    progress: Progress | None = None,
) -> list[SolverTiming]:
    """Table 7: each solver runs the model along ``reference`` once untimed (JIT, caches, and the
    trajectory its mean R² is computed from: the runs are deterministic), then ``repeats`` times
    timed. Solvers the model does not support are left out."""
    from berthcli.integrate.solvers import describe

    sim_s = float(reference.t[-1] - reference.t[0])
    rows = []
    for name in solvers:
        if name not in model.solvers:
            continue
        if progress is not None:
            progress(f"{model.label}: {name} (warm-up)")
        first = model.simulate(reference, name, model.penetration)
        walls = []
        for i in range(repeats):
            if progress is not None:
                progress(f"{model.label}: {name} {i + 1}/{repeats}")
            walls.append(model.simulate(reference, name, model.penetration).wall_s)
        rows.append(SolverTiming(model.key, name, describe(name, model.name), tuple(walls), sim_s,
                                 score(reference, first.trace).mean_displacement))
    return rows


def parse_solvers(text: str | None) -> tuple[str, ...]:
    """``--solvers a,b,...`` -> solver names (default: all of docs/models.md, kernel included)."""
    from berthcli.integrate.solvers import REFERENCE, SOLVERS

    if text is None:
        return tuple(SOLVERS)
    names = [part.strip() for part in text.split(",")]
    if not all(names):
        raise BerthError(f"--solvers: expected comma-separated solver names, got {text!r}")
    for name in names:
        if name == REFERENCE:
            raise BerthError(
                f"--solvers: {REFERENCE} is the accuracy reference (fixed-step RK4 at 0.25 µs), "
                f"not a solver of Table 7; run it with berth simulate --solver {REFERENCE}"
            )
        if name not in SOLVERS:
            raise BerthError(
                f"--solvers: unknown solver {name!r}; choose from {', '.join(SOLVERS)}"
            )
    return tuple(dict.fromkeys(names))


# --------------------------------------------------------------------------------------------
# one scenario
# --------------------------------------------------------------------------------------------
SOURCES = ("trace", "model")  # clamp forces: trace-driven (the paper's) and free-running


@dataclass(frozen=True)
class Evaluation:
    """One model with one clamp force source on one trace: the run along the trace (its figures
    and its scores over the trace's whole span) and the scores over each horizon of
    :data:`HORIZONS` from t0, each over exactly its own span, on the trace's long version (the
    trace itself when it has none)."""

    index: int  # 0: the reference, i: the Validation's hold-out i - 1
    penetration: str  # "trace" | "model"
    run: ModelRun
    scores: Scores
    horizons: dict[float, Scores]  # the horizons the (long) trace covers
    long_run: ModelRun
    kind: str = "in-sample"  # of the trace for this model's parameters: trace_kind()

    @property
    def short(self) -> Scores | None:
        """The scores over the paper's 25 ms window (:data:`SHORT`), None on a shorter trace."""
        return self.horizons.get(SHORT)

    @property
    def longest(self) -> Scores | None:
        """The scores over the longest horizon the trace covers."""
        return self.horizons[max(self.horizons)] if self.horizons else None


@dataclass(frozen=True)
class ModelResult:
    """Everything measured for one model: its evaluations (every trace, both sources) and its
    solver timings (with its own source)."""

    model: Model
    evaluations: tuple[Evaluation, ...]
    timings: list[SolverTiming]

    def evaluation(self, index: int, penetration: str | None = None) -> Evaluation | None:
        penetration = penetration or self.model.penetration
        return next((e for e in self.evaluations
                     if e.index == index and e.penetration == penetration), None)

    def own(self) -> list[Evaluation]:
        """The evaluations with the model's own source, reference first."""
        return sorted((e for e in self.evaluations if e.penetration == self.model.penetration),
                      key=lambda e: e.index)

    @property
    def run(self) -> ModelRun:
        return self.own()[0].run

    @property
    def scores(self) -> Scores:
        return self.own()[0].scores

    @property
    def holdout_runs(self) -> tuple[ModelRun, ...]:
        return tuple(e.run for e in self.own()[1:])

    @property
    def holdouts(self) -> tuple[Scores, ...]:
        return tuple(e.scores for e in self.own()[1:])

    @property
    def holdout(self) -> Scores | None:
        """The first hold-out (the cross hold-out of the bundled scenarios)."""
        return self.holdouts[0] if self.holdouts else None


@dataclass(frozen=True)
class Validation:
    """A validated scenario: inputs, settings, and one :class:`ModelResult` per model."""

    scenario: Scenario  # with the validated parameters applied
    params: ParamFile | None  # the parameter file used; None: the scenario's own [arm]/[contact]
    reference: Trace
    holdouts: tuple[Trace, ...]  # traces the parameters were not calibrated on
    solver: str  # the solver of the in-sample / hold-out runs (the scenario's)
    repeats: int
    results: list[ModelResult]
    longs: tuple[Trace, ...] = ()  # the traces the horizons were scored on, reference first
    history: np.ndarray | None = None  # PSO convergence of the parameter file's calibration
    history_path: Path | None = None
    warnings: tuple[str, ...] = ()  # said on stderr and in the report

    @property
    def holdout(self) -> Trace | None:
        return self.holdouts[0] if self.holdouts else None

    @property
    def calibration(self) -> dict[str, Any] | None:
        """The ``[calibration]`` record of the parameter file, when ``berth calibrate`` made it."""
        if self.params is None:
            return None
        record = self.params.other.get("calibration")
        return record if isinstance(record, dict) else None

    @property
    def seed(self) -> int:
        """The calibration's seed (the parameter file's record, else the scenario's setting)."""
        record = self.calibration or {}
        seed = record.get("seed")
        return int(seed) if isinstance(seed, int) else self.scenario.calibration.seed


def validated_params(scenario: Scenario, params: Path | None) -> ParamFile | None:
    """The parameters to validate: ``--params``, else the scenario's shipped calibrated file
    (its ``params`` key), else None: the scenario's own ``[arm]`` and ``[contact]`` (the paper's
    published Tables 4-6)."""
    path = params if params is not None else scenario.params
    return load_params(path) if path is not None else None


def convergence_history(
    pf: ParamFile | None,
) -> tuple[np.ndarray | None, Path | None, list[str]]:
    """The PSO history CSV named by the parameter file's ``[calibration] history`` (written by
    ``berth calibrate`` beside the file): (history, its path, warnings). (None, None, []) when
    the file records none; a named history that is missing is a warning, not an error, since
    it only feeds one figure."""
    record = pf.other.get("calibration") if pf is not None else None
    if not isinstance(record, dict) or not isinstance(record.get("history"), str):
        return None, None, []
    assert pf is not None and pf.path is not None
    path = pf.path.parent / record["history"]
    if not is_file(path):
        return None, None, [f"{pf.path}: [calibration] history {path} not found; the report "
                            "has no convergence figure"]
    return read_history(path), path, []


def validate(
    scenario: Scenario,
    reference: Trace,
    params: ParamFile | None = None,
    holdouts: tuple[Trace, ...] = (),
    solvers: tuple[str, ...] | None = None,
    repeats: int = DEFAULT_REPEATS,
    progress: Progress | None = None,
) -> Validation:
    """Score every model of the scenario on ``reference`` (and each of ``holdouts``) and time its
    solvers.

    ``scenario`` as loaded; ``params`` the file to validate (:func:`validated_params`), applied to
    it here and recorded for the report.
    """
    if repeats < 1:
        raise BerthError(f"--repeats: must be at least 1, got {repeats}")
    solvers = parse_solvers(None) if solvers is None else solvers
    solver = scenario.solver.name
    history, history_path, warnings = convergence_history(params)
    if progress is not None:
        report, name = progress, scenario.name

        def progress(message: str) -> None:
            report(f"{name}: {message}")

    from berthcli.io.inputs import checked

    results = []
    traces = (reference, *holdouts)
    longs = [long_trace(t) or t for t in traces]
    for t, long in zip(traces, longs, strict=True):  # a sibling read here: held to the same
        if long is not t:
            warnings = [*warnings, *checked(long, scenario, params)]
    shas = [tuple(sha256_file(x.path) if x.path is not None else None for x in (t, long))
            for t, long in zip(traces, longs, strict=True)]
    blind = [is_blind(t) for t in traces]
    free = scenario.geometry is not None and scenario.geometry.jaws is not None
    for model in models_for(scenario, params):
        evaluations = []
        sources = [s for s in SOURCES if s == "trace" or free]
        if model.penetration not in sources:  # e.g. --penetration hold: scored too
            sources.append(model.penetration)
        for penetration in sources:
            for i, (trace, long) in enumerate(zip(traces, longs, strict=True)):
                if progress is not None:
                    progress(f"{model.label}: {solver}, {penetration}, on {_name(trace)}")
                run = model.simulate(trace, solver, penetration)
                long_run = run if long is trace else model.simulate(long, solver, penetration)
                evaluations.append(Evaluation(
                    i, penetration, run, score(trace, run.trace),
                    horizon_scores(long, long_run.trace), long_run,
                    trace_kind(model, shas[i], blind[i])))
        results.append(ModelResult(model, tuple(evaluations),
                                   time_solvers(model, reference, solvers, repeats, progress)))
    applied = scenario.with_params(params) if params is not None else scenario
    return Validation(applied, params, reference, tuple(holdouts), solver, repeats, results,
                      tuple(longs), history, history_path, tuple(warnings))


def is_own_trace(scenario: Scenario, trace: Trace) -> bool:
    """The scenario's own reference trace (or a run of no file), not one the user gave."""
    return (scenario.trace is None or trace.path is None
            or Path(trace.path).resolve() == Path(scenario.trace).resolve())


def is_blind(trace: Trace) -> bool:
    """A trace of the blind case (its meta names the blind scenario)."""
    entry = trace.meta.get("scenario")
    name = entry.get("name") if isinstance(entry, dict) else None
    return name == Path(BLIND_SCENARIO).stem


def _name(trace: Trace) -> str:
    return trace.path.name if trace.path is not None else "trace"


# --------------------------------------------------------------------------------------------
# the bundled scenarios
# --------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class Case:
    """One scenario ready to validate: the scenario as loaded, the parameter file to validate
    (:func:`validated_params`), reference and hold-out traces."""

    scenario: Scenario
    params: ParamFile | None
    reference: Trace
    holdouts: tuple[Trace, ...]
    note: str | None = None  # where the scenario came from, when the command line did not say
    warnings: tuple[str, ...] = ()  # the traces' physics checks (berthcli/io/physics.py)


def single_case(
    scenario: Path | None,
    params: Path | None,
    trace: Path | None,
    window: tuple[float, float] | None,
    holdouts: list[Path] | None,
) -> Case:
    """One scenario as the command line names it: ``--scenario`` (default the one the TRACE's
    meta names, else the bundled 1 mm/s case, :func:`berthcli.io.inputs.command_inputs`); the
    parameters of :func:`validated_params`; TRACE, or the scenario's own trace cut to its
    window; each ``--holdout`` over its own span. Every trace is held to the scenario's masses
    and the parameter file's contact law (:func:`berthcli.io.inputs.checked`)."""
    from berthcli.io.inputs import checked, command_inputs
    from berthcli.io.traces import read_trace

    inputs = command_inputs(scenario, params, [trace] if trace is not None else None, window)
    assert inputs.base is not None
    pf, warned = inputs.params, list(inputs.warnings)
    if pf is None:
        pf = validated_params(inputs.base, None)
        if pf is not None:  # the scenario's shipped file: its contact law too
            warned += checked(inputs.traces[0], None, pf)
    read = tuple(read_trace(h) for h in holdouts or [])
    warned += [w for h in read for w in checked(h, inputs.base, pf)]
    return Case(inputs.base, pf, inputs.traces[0], read, inputs.note, tuple(warned))


def bundled_cases() -> list[Case]:
    """Every bundled scenario with its shipped parameters and trace, and two hold-outs: the
    cross hold-out (each scenario's parameters on the next scenario's trace: the 1 mm/s
    parameters on the 3 mm/s trace and back) and the blind case, which no choice has seen
    (:data:`BLIND_SCENARIO`)."""
    from berthcli.io.inputs import checked, scenario_trace

    loaded = []
    for relative in BUNDLED_SCENARIOS:
        sc = load_scenario(bundled(relative))
        pf = validated_params(sc, None)
        ref = scenario_trace(sc)
        loaded.append((sc, pf, ref, checked(ref, sc, pf)))
    blind_sc = load_scenario(bundled(BLIND_SCENARIO))
    blind = scenario_trace(blind_sc)
    warned = checked(blind, blind_sc)
    cases = []
    for i, (sc, pf, ref, ref_warned) in enumerate(loaded):
        other = (loaded[(i + 1) % len(loaded)][2],) if len(loaded) > 1 else ()
        cases.append(Case(sc, pf, ref, (*other, blind), warnings=tuple(ref_warned + warned)))
    return cases
