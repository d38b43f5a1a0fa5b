"""``berth simulate``, ``berth validate`` and ``berth calibrate`` on a cooperative LPM scenario
(``model = "cooperative"``, configs/coop.toml): the composed LPM of several servicers on one
target against N-body traces (docs/formats.md; docs/validation.md, "Cooperative berthing")."""

from __future__ import annotations

import json
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from berthcli.api.common import PathLike, guarded
from berthcli.errors import BerthError

WINDOWS = (("25 ms", 0.025), ("0.5 s", 0.5))  # the windows validate scores
CAL_EVERY = 10  # the long window's samples the calibration fits (every 1 ms)


def scenario_model(scenario: PathLike, penetration: str | None = None,
                   with_params: bool = True):
    """The scenario, run with ``penetration`` ("trace", "model"; None: its own), with its
    ``params`` file's values or (``with_params=False``) its own."""
    from dataclasses import replace

    from berthcli.io.coop_model import PENETRATIONS, load_coop_model

    model = load_coop_model(scenario, with_params=with_params)
    if penetration is None:
        return model
    if penetration not in PENETRATIONS:
        raise BerthError(f"--penetration: a cooperative scenario runs {' or '.join(PENETRATIONS)}"
                         f", got {penetration!r}")
    return model.free_running() if penetration == "model" else replace(model,
                                                                        penetration="trace")


def reference_trace(model, trace: PathLike | None):
    """``trace`` (default: the scenario's own), read; a scenario naming none asks for it."""
    from berthcli.io.traces import read_trace

    path = trace if trace is not None else model.trace
    if path is None:
        raise BerthError(f"{model.path}: names no trace; give --trace")
    return read_trace(path)


def fitted_elsewhere(model) -> list[str]:
    """A warning when the scenario's parameter file was calibrated on the other clamp source
    (its ``[calibration] penetration``) than this run's: a free-running calibration leans on
    the grasps' cone, which a trace-driven grasp has not (docs/validation.md)."""
    import tomllib

    if model.params is None:
        return []
    with open(model.params, "rb") as fh:
        fitted = tomllib.load(fh).get("calibration", {}).get("penetration")
    said = {"model": "free-running", "trace": "trace-driven"}
    if fitted not in said or fitted == model.penetration:  # no record, or not one berth wrote
        return []
    return [f"{model.params}: calibrated {said[fitted]} (penetration = {fitted!r}); this run is "
            f"{said[model.penetration]}: give --penetration {fitted} for the LPM it fitted"]


@dataclass
class CoopSimulation:
    """One run of the composed LPM along a trace: its N-body trace and the run's figures."""

    trace: Any  # berthcli.io.traces.Trace
    wall_s: float
    stats: dict[str, int]
    model: str = "cooperative"
    penetration: str = "trace"
    note: str | None = None
    warnings: list[str] = field(default_factory=list)
    solver: str = "kernel"  # or "fixed" (integrate.solvers.solve)

    @guarded("writing the results")
    def write(self, out: PathLike) -> None:
        self.trace.write(Path(out))

    def summary(self) -> dict[str, Any]:
        t = self.trace.t
        return {"model": self.model, "penetration": self.penetration, "solver": self.solver,
                "samples": len(self.trace), "sim_s": float(t[-1] - t[0]),
                "wall_s": self.wall_s, **self.stats}


def simulate_coop(scenario: PathLike, trace: PathLike | None = None,
                  t_end: float | None = None, solver: str | None = None,
                  step: float | None = None, substeps: int | None = None) -> CoopSimulation:
    """The composed LPM along ``trace`` (default: the scenario's) to ``t_end`` (default: the
    trace's end): each body's position (the trace's at t0 plus the LPM's displacement) and
    velocity, each grasp's clamp forces (eq. (2) on the penetrations it ran on). ``solver``
    "fixed": the grasps free-running in the rig's scheme, ``step`` and ``substeps``
    (:func:`berthcli.integrate.solvers.solve`, as the bundled models'); None: the compiled
    kernel, clamps as the scenario says."""
    from berthcli.fit import coop
    from berthcli.integrate import driver
    from berthcli.io.traces import Trace
    from berthcli.models.contact import table_clamps

    if solver not in (None, "fixed"):
        raise BerthError(f"--solver: a cooperative scenario runs the compiled kernel or fixed, "
                         f"not {solver}")
    if solver is None and (step is not None or substeps is not None):
        raise BerthError(f"--{'step' if step is not None else 'substeps'}: only for --solver "
                         "fixed, not kernel")
    model = scenario_model(scenario, None if solver is None else "model")
    ref = reference_trace(model, trace)
    duration = None if t_end is None else t_end - ref.t[0]
    if duration is not None and not duration > 0:
        raise BerthError(f"--t-end: must be after the trace's first sample {ref.t[0]:g} s, "
                         f"got {t_end:g}")
    case = coop.case_of(model, ref, duration)
    a = coop.assembly_of(model, case.captures)
    bundle, p, pen_t, pen_d, pen_r = coop.compiled_inputs(a, case)
    if solver is not None:  # the bundled models' --solver fixed on the composition's bundle
        from berthcli.integrate.solvers import Problem, solve

        res = solve(Problem(p, case.y0, case.t, pen_t, pen_d, pen_r, model=bundle), solver,
                    step=step, substeps=substeps)
        y, stats, wall = res.y, res.stats, res.wall_s
        step, substeps = stats["step_s"], stats["substeps"]
    else:
        driver.run(p, case.y0, case.t[:2], pen_t, pen_d, pen_r, model=bundle)  # compile first
        start = time.perf_counter()
        y, stats = driver.run(p, case.y0, case.t, pen_t, pen_d, pen_r, rtol=model.rtol,
                              atol=model.atol, max_step=model.max_step, model=bundle)
        wall = time.perf_counter() - start
    out, nb = a.channels(y), a.n_bodies  # the recorded points' displacements and velocities
    data = {"t": case.t}
    for i, b in enumerate(case.bodies):
        x0 = ref.body_positions(b)[0]
        for k, axis in enumerate("xyz"):
            data[f"{b}_{axis}"] = x0[k] + out[:, 3 * i + k]
            data[f"{b}_v{axis}"] = out[:, 3 * (nb + i) + k]
    for i, (s, c) in enumerate(zip(model.servicers, case.clamps, strict=True)):
        force, pen, rate = (a.jaw_channels(y, i) if c is None else
                            table_clamps(c[:4], case.t, *c[4:]))
        for j, clamp in enumerate(("sx", "dx")):
            data[f"fn_{s.grasp}_{clamp}"] = force[:, j]
            data[f"pen_{s.grasp}_{clamp}"] = pen[:, j]
            data[f"pen_rate_{s.grasp}_{clamp}"] = rate[:, j]
    meta = {"generator": "berth simulate", "model": "cooperative",
            "scenario": str(model.path), "source": str(ref.path), "layout": ref.layout.to_meta(),
            "note": "the composed LPM of docs/models.md (Assembly), "
                    + ("free-running jaws" if model.penetration == "model" else
                       "trace-driven clamps")
                    + (f", fixed steps of {step:g} s, {substeps} RK4 substeps each" if solver
                       else "")}
    return CoopSimulation(Trace(data, meta), wall, stats, penetration=model.penetration,
                          solver=solver or "kernel", warnings=fitted_elsewhere(model))


@dataclass
class CoopValidation:
    """Scores of the composed LPM on each trace over each window (fit.coop.scores)."""

    scenario: str
    results: list[dict[str, Any]]
    penetration: str = "trace"
    warnings: list[str] = field(default_factory=list)

    def table(self) -> str:
        """One line per trace and window: the mean R² of the positions (every body and axis),
        the smallest R² of any channel, and the worst deformation NRMSE of any coupling."""
        lines = [f"{'trace':<20} {'window':>7} {'mean R² pos':>12} {'min R²':>9} "
                 f"{'worst NRMSE':>12}"]
        for r in self.results:
            lines.append(f"{r['trace']:<20} {r['window']:>7} {r['mean_r2_position']:>12.4f} "
                         f"{r['min_r2']:>9.4f} {r['worst_nrmse']:>12.4f}")
        return "\n".join(lines)

    @guarded("writing the report")
    def write(self, folder: PathLike) -> None:
        from berthcli.io.atomic import write_text

        folder = Path(folder)
        folder.mkdir(parents=True, exist_ok=True)
        write_text(folder / "coop_validation.json",
                   json.dumps({"scenario": self.scenario, "penetration": self.penetration,
                               "results": self.results}, indent=1, sort_keys=True) + "\n",
                   what="--report")
        write_text(folder / "coop_validation.md", self.table() + "\n", what="--report")


def validate_coop(scenario: PathLike, traces: list[PathLike] | None = None,
                  penetration: str | None = None) -> CoopValidation:
    """Every trace (default: the scenario's and the other bundled cooperative cases) over 25 ms
    and 0.5 s; ``penetration``: "model" runs the grasps free-running (default: the
    scenario's ``[contact] penetration``)."""
    from berthcli.fit import coop
    from berthcli.io.paths import bundled

    model = scenario_model(scenario, penetration)
    if not traces:
        traces = [bundled(f"reference_data/coop_{c}_long.csv") for c in "abc"]
    results = []
    for path in traces:
        ref = reference_trace(model, path)
        for label, duration in WINDOWS:
            case = coop.case_of(model, ref, duration)
            sc = coop.scores(model, case, coop.run(model, case))
            results.append({"trace": Path(path).name, "window": label, **sc})
    return CoopValidation(str(model.path), results, model.penetration, fitted_elsewhere(model))


@dataclass
class CoopCalibration:
    """The calibrated values of every servicer's arm and grasp, and the record."""

    values: dict[str, dict[str, tuple]]
    record: dict[str, Any]

    def toml(self) -> str:
        lines = ["# berth calibrate on a cooperative scenario (docs/validation.md)"]
        for s, groups in self.values.items():
            lines += ["", f"[servicers.{s}]"]
            lines += [f"{g} = [{', '.join(repr(float(v)) for v in vals)}]"
                      for g, vals in groups.items()]
        rec = self.record
        lines += ["", "[calibration]", f"cost = {rec['cost']!r}",
                  f"particles = {rec['particles']}", f"iterations = {rec['iterations']}",
                  f"seed = {rec['seed']}", f"penetration = {json.dumps(rec['penetration'])}",
                  f"cases = [{', '.join(json.dumps(c) for c in rec['cases'])}]"]
        return "\n".join(lines) + "\n"

    @guarded("writing the results")
    def write(self, out: PathLike) -> None:
        from berthcli.io.atomic import write_text

        write_text(Path(out), self.toml(), what="--out")


def calibrate_coop(scenario: PathLike, traces: list[PathLike] | None = None,
                   particles: int | None = None, iterations: int | None = None,
                   progress=None, penetration: str | None = None) -> CoopCalibration:
    """Every arm and grasp jointly on the scenario's trace (or ``traces``): its 25 ms window at
    every sample and the whole trace every :data:`CAL_EVERY`-th, from the scenario's own values
    (its ``params`` file is not read: the result does not depend on an earlier calibration),
    run with ``penetration`` (None: the scenario's; "model": free-running grasps)."""
    from dataclasses import replace

    from berthcli.fit import coop

    model = scenario_model(scenario, penetration, with_params=False)
    model = replace(model, particles=particles or model.particles,
                    iterations=iterations or model.iterations)
    cases = []
    for path in traces or [None]:
        ref = reference_trace(model, path)
        short, whole = coop.case_of(model, ref, 0.025), coop.case_of(model, ref, None, CAL_EVERY)
        cases += [replace(short, name=f"{short.name} first 25 ms"),
                  replace(whole, name=f"{whole.name} whole, every {CAL_EVERY} samples")]
    values, record = coop.calibrate(model, cases, progress=progress)
    return CoopCalibration(values, {**record, "penetration": model.penetration})


@dataclass
class GraspContactFits:
    """The contact fit of every grasp of an N-body trace (eqs. 10–12, per clamp)."""

    fits: dict[str, Any]  # grasp -> berthcli.fit.contact.ContactFit
    where: str
    alpha_source: str
    law: tuple[float, float] | None  # the scenario's k_sx, k_dx (information only)
    problems: list[str] = field(default_factory=list)

    def summary(self) -> dict[str, Any]:
        from berthcli.report import contact_fit as report

        return {"trace": self.where,
                "grasps": {g: report.summary(fit) for g, fit in self.fits.items()}}

    def table(self) -> str:
        from berthcli.fit.contact import against_reference
        from berthcli.report import contact_fit as report
        from berthcli.signals.consistency import times

        out = []
        for g, fit in self.fits.items():
            reference = None
            if self.law is not None:
                ratio = against_reference(fit, {"k_sx": self.law[0], "k_dx": self.law[1]})
                reference = ("Against the scenario's [contact]: "
                             + ", ".join(f"k_{c} {times(r)}" for c, r in ratio.items()))
            out.append(f"### grasp {g}\n\n" + report.markdown_table(
                fit, trace=self.where, alpha_source=self.alpha_source, reference=reference))
        return "\n".join(out)


def fit_contact_grasps(trace: PathLike, scenario: PathLike | None = None,
                       alpha: float | None = None, fit_alpha: bool = False
                       ) -> GraspContactFits:
    """Every grasp's clamps fitted on an N-body trace (each grasp's loaded samples: the fit's
    force floor leaves out a grasp's free jaws before its capture). ``alpha``: the --alpha, else
    the cooperative scenario's ``[contact] alpha``."""
    from berthcli.errors import ComputationError
    from berthcli.fit.contact import fit_contact as fit_law
    from berthcli.fit.contact import not_a_fit, refusal
    from berthcli.io.traces import read_trace

    tr = read_trace(trace)
    model = scenario_model(scenario) if scenario is not None else None
    if alpha is None:
        if model is None:
            raise BerthError(f"{trace}: an N-body trace: give --alpha, or --scenario a "
                             "cooperative scenario (its [contact] alpha)")
        alpha, source = model.alpha, f"contact.alpha of {model.path.name}"
    else:
        source = "--alpha"
    fits, problems = {}, []
    derived = tr.meta.get("derived") or {}
    for g in tr.layout.grasps:
        ch = tr.grasp_channels(g.name)
        where = f"{trace} grasp {g.name}"
        fit = fit_law(ch["fn"], ch["pen"], ch["pen_rate"], alpha, fit_alpha=fit_alpha,
                      where=where)
        why = refusal(fit, derived, where=where)
        if why is not None:
            raise ComputationError(why)
        problems += [f"grasp {g.name}: {p}" for p in not_a_fit(fit)]
        fits[g.name] = fit
    law = (model.law[0], model.law[2]) if model is not None else None
    return GraspContactFits(fits, str(trace), source, law, problems)
