"""``berth simulate``, ``berth realtime`` and ``berth export fmu``: the LPM along a trace, and the
free-running model in fixed steps for a rig."""

from __future__ import annotations

import os
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import TYPE_CHECKING, Any

from berthcli.api.common import (
    MODELS,
    PathLike,
    as_input,
    as_path,
    bounded,
    check_choice,
    fmu_options,
    guarded,
    load_params,
)
from berthcli.errors import BerthError

if TYPE_CHECKING:
    from berthcli.api.common import ParamsIn, ScenarioIn, TraceIn
    from berthcli.integrate.solvers import Result
    from berthcli.io.config import ParamFile, Scenario
    from berthcli.io.traces import Trace


@dataclass
class SimulationResult:
    """One run of the LPM: the simulated trace, the solver's result and the choices made."""

    trace: Trace
    result: Result
    model: str
    penetration: str
    note: str | None
    warnings: list[str] = field(default_factory=list)  # the trace's checks, the source's record

    @guarded("writing the results")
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


def _run_inputs(trace: TraceIn | None, scenario: ScenarioIn | None, params: ParamsIn | None,
                model: str | None, penetration: str | None) -> _RunInputs:
    from berthcli.io.inputs import command_inputs, scenario_and_params, with_penetration
    from berthcli.io.param_files import model_for, penetration_for

    check_choice("--model", model, MODELS)
    reference, note, warned = None, None, []
    if trace is not None:
        inputs = command_inputs(as_input(scenario), as_input(params), [as_input(trace)], None)
        sc, pf, (reference,), note = inputs.scenario, inputs.params, inputs.traces, inputs.note
        warned = inputs.warnings
    else:
        sc, pf = scenario_and_params(as_input(scenario), as_input(params))
    source, warning = penetration_for(pf, penetration, sc)
    sc = with_penetration(sc, source)
    return _RunInputs(sc, pf, reference, model_for(pf, model, sc), note,
                      [*warned, *([warning] if warning else [])])


@bounded("kernels", "simulating")
def simulate(
    *, trace: TraceIn | None = None, scenario: ScenarioIn | None = None,
    params: ParamsIn | None = None, solver: str | None = None, t_end: float | None = None,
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
                            [*inp.warnings, *sim.meta.get("warnings", [])])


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


@bounded("kernels", "setting up the free-running model")
def free_running(
    *, trace: TraceIn | None = None, scenario: ScenarioIn | None = None,
    params: ParamsIn | None = None, model: str | None = None, command: str = "berth realtime",
) -> FreeRunning:
    """The free-running problem of ``berth realtime`` and ``berth export fmu`` (``command``): as
    :func:`simulate` chooses scenario, parameters and model, with the clamp forces always the
    model's own; a parameter file calibrated with another source is refused."""
    from berthcli.io.param_files import calibrated_penetration, parameter_sources
    from berthcli.simulation import setup

    if params is not None:
        pf = params if hasattr(params, "path") else load_params(params)
        recorded = calibrated_penetration(pf)
        if recorded is not None and recorded != "model":
            raise BerthError(
                f"{params}: calibrated with the clamp forces {SOURCE_WORDS.get(recorded, recorded)}"
                f" (penetration = {recorded!r}); {command} runs the free-running model, which "
                "needs a free-running calibration: make one with berth calibrate TRACE "
                "--scenario S.toml --penetration model --out FILE, S with the jaws in "
                "[geometry] (shipped: configs/calibrated_free_joint.toml)")
        params = pf  # read once
    inp = _run_inputs(trace, scenario, params, model, "model")
    run = setup(inp.scenario, inp.reference, model=inp.model, penetration="model")
    return FreeRunning(run, inp.scenario, inp.model, as_path(params), as_path(trace), inp.note,
                       parameter_sources(inp.scenario, inp.params, inp.model),
                       [*inp.warnings, *run.warnings])


SOURCE_WORDS = {"trace": "trace-driven", "hold": "held", "model": "free-running"}


def _cooperative(scenario: Any) -> bool:
    """Whether ``scenario`` (a path) is a cooperative LPM scenario (:mod:`api.coop_fixed`)."""
    from berthcli.io.coop_model import is_cooperative_model

    return isinstance(scenario, str | Path) and is_cooperative_model(scenario)


@dataclass
class RealtimeResult:
    """``berth realtime``: wall time per communication step and the scheme's accuracy."""

    model: str
    times: Any  # berthcli.realtime.StepTimes
    accuracy: Any  # berthcli.realtime.Accuracy
    note: str | None
    sources: dict[str, str] = field(default_factory=dict)  # parameter group -> where from
    warnings: list[str] = field(default_factory=list)  # the trace's physics checks
    granted: Any = None  # berthcli.scheduling.Granted with --rt, else None
    load: int = 0  # busy processes competing during the timed loop

    def summary(self) -> dict[str, Any]:
        t = self.times
        return {"model": self.model, "step_s": t.step_s, "substeps": t.substeps,
                "rt": self.granted.as_dict() if self.granted is not None else None,
                "load_processes": self.load,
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
                f"{self._os_line()}\n"
                f"wall per step: p50 {s['p50_us']:.2f} us, p99 {s['p99_us']:.2f} us, max "
                f"{s['max_us']:.1f} us; deadline {s['deadline_us']:g} us, overruns "
                f"{s['overruns']}\n"
                f"max error vs the adaptive kernel over the first {s['error_window_s']:g} s: "
                f"{s['max_error_m']:.3g} m (positions {s['max_position_error_m']:.3g}, "
                f"deformation {s['max_deformation_error_m']:.3g})\n")

    def _os_line(self) -> str:
        g = self.granted
        how = ("an ordinary process (no --rt)" if g is None else
               f"{g.scheduler}, " + (f"pinned to CPU {g.cpu}" if g.cpu is not None else
                                     "not pinned") + ", memory "
               + ("locked" if g.memory_locked else "not locked"))
        return f"loop: {how}; competing load: {self.load} busy process(es)"


@bounded("kernels", "running the real-time loop")
def realtime(
    *, trace: TraceIn | None = None, scenario: ScenarioIn | None = None,
    params: ParamsIn | None = None, model: str | None = None, step: float | None = None,
    substeps: int | None = None, steps: int | None = None, rt: bool = False,
    priority: int | None = None, cpu: int | None = None, load: int = 0,
) -> RealtimeResult:
    """Advance the free-running model ``steps`` communication steps (default 1e5) of ``step``
    (default 1 ms) with ``substeps`` RK4 substeps (default 10), as a rig would; the wall time of
    each step and the max error against the adaptive kernel (:mod:`berthcli.realtime`).

    ``rt``: the loop under SCHED_FIFO ``priority`` (default 80), pinned to ``cpu``, memory
    locked, as far as the OS grants (:mod:`berthcli.scheduling`; what it refused is a warning);
    ``load``: that many busy processes compete for the CPUs while the steps are timed."""
    from contextlib import nullcontext

    from berthcli import realtime as rt_loop
    from berthcli import scheduling
    from berthcli.integrate import fixed

    if not rt and (priority is not None or cpu is not None):
        raise BerthError(f"{'--priority' if priority is not None else '--cpu'}: only with --rt")
    priority = scheduling.RT_PRIORITY if priority is None else priority
    if not 1 <= priority <= 99:
        raise BerthError(f"--priority: SCHED_FIFO priorities are 1 to 99, got {priority}")
    if cpu is not None and hasattr(os, "sched_getaffinity") and cpu not in os.sched_getaffinity(0):
        raise BerthError(f"--cpu: {cpu} is not a CPU this process may run on "
                         f"({', '.join(map(str, sorted(os.sched_getaffinity(0))))})")
    if not 0 <= load <= scheduling.MAX_LOAD:
        raise BerthError(f"--load: must be 0 to {scheduling.MAX_LOAD} processes, got {load}")

    step = fixed.DEFAULT_STEP if step is None else step
    substeps = fixed.DEFAULT_SUBSTEPS if substeps is None else substeps
    steps = rt_loop.DEFAULT_STEPS if steps is None else steps
    if not 1 <= steps <= rt_loop.MAX_STEPS:
        raise BerthError(f"--steps: must be 1 to {rt_loop.MAX_STEPS}, got {steps}")
    fixed.check_settings(step, substeps, rt_loop.ACCURACY_WINDOW, "the accuracy window")
    fixed.check_settings(step, substeps, steps * step, f"the {steps} timed steps")
    if scenario is not None and _cooperative(scenario):
        from berthcli.api.coop_fixed import accuracy, rig

        if params is not None or model is not None:
            raise BerthError(f"--{'params' if params is not None else 'model'}: a cooperative "
                             "scenario names its own parameters and model")
        composed = rig(scenario, trace)
        problem, acc = composed.problem, accuracy(composed, step, substeps)
        free = FreeRunning(None, None, "cooperative", None, as_path(trace), None,
                           composed.sources)
    else:
        free = free_running(trace=trace, scenario=scenario, params=params, model=model)
        problem = free.setup.problem
        acc = rt_loop.accuracy(problem, step, substeps)
    # the load first: its processes must not inherit the loop's CPU and policy
    with scheduling.cpu_load(load), (scheduling.realtime_process(priority, cpu) if rt else
                                     nullcontext()) as granted:
        fifo = granted is not None and granted.priority is not None
        times = rt_loop.time_steps(problem, step, substeps, steps, rest=fifo)
    refused = granted.line() if granted is not None else None
    warnings = [*free.warnings, *([refused] if refused else [])]
    return RealtimeResult(free.model, times, acc, free.note, free.sources, warnings, granted,
                          load)


@bounded("kernels", "exporting the FMU")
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
    from berthcli.io.param_files import sources_line

    step, substeps = fmu_options(out, step, substeps)
    free = free_running(trace=trace, scenario=scenario, params=params, model=model,
                        command="berth export fmu")
    run = free.setup
    if run.problem.model == "links":
        raise BerthError(f"{free.scenario.path}: [geometry] links = true: the FMU's C model is "
                         "the stand-in with the links lumped (set links = false to export it)")
    t = run.problem.t
    t_end = t[0] + 0.5 if free.trace is None or t[-1] - t[0] < 0.5 else t[-1]
    source = f"the first sample of {free.trace.name}" if free.trace else "the scenario"
    pads = "rigid" if run.problem.model == "rigid_pads" else "compliant"
    kind = " with rigid pads" if pads == "rigid" else ""
    what = (f"berth free-running {free.model} LPM{kind} ({free.scenario.name}), "
            f"{sources_line(free.sources)}; initial state from {source}")
    exported = fmu.export(run.problem.p, run.problem.y0, run.origin, free.model, float(t[0]),
                          float(t_end), step, substeps, Path(out), what, pads=pads)
    return replace(exported, sources=free.sources, warnings=free.warnings)
