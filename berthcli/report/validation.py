"""The report of ``berth validate`` (DESIGN §8, §13): tables, figures, report.md, report.html,
summary.json, one folder per scenario.

Layout of ``results/<scenario>/`` (built in a temporary sibling and swapped in whole, so an
interrupted run leaves the previous report as it was):

- ``report.md`` and ``report.html`` (the same content; the HTML embeds its figures as base64 PNG
  and needs no other file);
- figures: ``positions_chaser.png``, ``positions_target.png``, ``positions_ee.png`` (paper
  Figs. 4-6 / 9-11), ``normal_forces.png`` (Figs. 7-8 / 12-13), ``residuals.png``, and when
  present ``holdout_positions.png`` and ``convergence.png`` (the PSO history of the parameter
  file);
- tables, each as ``.csv`` (full precision, empty cell where undefined) and ``.tex`` (booktabs):
  ``parameters``, ``r2_positions``, ``r2_velocities``, ``r2_forces``, ``solvers`` (Table 7);
- ``summary.json``: every number of the tables, the package versions, the seed, the solver
  tolerances and the sha256 of every input. It is also what ``--json`` prints.

Apart from the wall times (the Table 7 columns and their JSON keys) the report is deterministic:
no dates, paths relative to the working folder, PNGs without timestamps.
"""

from __future__ import annotations

import base64
import html
import json
import os
import platform
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from berthcli.config import display_path
from berthcli.report.tables import Column, Table, fixed, inline_html, plain, significant, times
from berthcli.traces import AXES, BODIES, CLAMPS, Trace, sha256_file
from berthcli.validate import (
    PAPER_TABLE7,
    PAPER_TABLE7_LABEL,
    PAPER_TABLE7_SIM_S,
    ModelResult,
    Scores,
    SolverTiming,
    Validation,
)

# The paper's figures for its two cases, for captions ("cf. paper Fig. 4").
PAPER_FIGURES = {
    "paper_1mms": {"chaser": 4, "target": 5, "ee": 6, "forces": "7-8"},
    "paper_3mms": {"chaser": 9, "target": 10, "ee": 11, "forces": "12-13"},
}
BODY_NAMES = {"chaser": "chaser", "target": "target", "ee": "end-effector"}
R2 = fixed(4)
VERSION_PACKAGES = ("berth", "numpy", "scipy", "numba", "pyswarms", "matplotlib", "pandas")


# --------------------------------------------------------------------------------------------
# tables
# --------------------------------------------------------------------------------------------
def _score_columns(v: Validation) -> list[tuple[str, ModelResult, Scores]]:
    """(header, result, scores) per model and trace: in-sample, then hold-out when scored."""
    out = []
    for res in v.results:
        out.append((f"{res.model.label}, in-sample", res, res.scores))
        for trace, scores in zip(v.holdouts, res.holdouts, strict=True):
            out.append((f"{res.model.label}, {holdout_label(trace)}", res, scores))
    return out


def holdout_label(trace: Trace) -> str:
    """"hold-out mb_3mms" or "blind hold-out mb_blind_2mms" (the case no choice has seen)."""
    from berthcli.validate import is_blind

    stem = Path(trace.path).stem if trace.path is not None else "trace"
    return f"{'blind ' if is_blind(trace) else ''}hold-out {stem}"


def _trace_note(v: Validation) -> str:
    note = f"in-sample: `{_path(v.reference.path)}`"
    for trace in v.holdouts:
        note += (f"; {holdout_label(trace)}: `{_path(trace.path)}` (same parameters, not fitted "
                 "to it)")
    if any(is_blind_trace(t) for t in v.holdouts):
        note += (". The blind case was generated after every modelling and calibration choice "
                 "and never used to make one; the other hold-out is not blind (choices were "
                 "made looking at it)")
    return note


def is_blind_trace(trace: Trace) -> bool:
    from berthcli.validate import is_blind

    return is_blind(trace)


def r2_table(v: Validation, quantity: str) -> Table:
    """R² per body and axis of ``quantity`` ("positions": the paper's r, or "velocities"),
    one column per model and trace, and the mean over the defined channels."""
    cols = _score_columns(v)
    rows: list[list[Any]] = []
    for b, body in enumerate(BODIES):
        for a, axis in enumerate(AXES):
            rows.append([BODY_NAMES[body], axis] + [_nan(getattr(s, quantity)[3 * b + a])
                                                    for _, _, s in cols])
    means = [s.mean_displacement if quantity == "positions" else s.mean_velocity
             for _, _, s in cols]
    rows.append(["mean of the defined", ""] + means)
    what = "positions (the paper's r)" if quantity == "positions" else "velocities"
    return Table(
        name=f"r2_{quantity}",
        caption=f"R² of the {what}, LPM against the multibody reference",
        columns=[Column("body"), Column("axis")] + [Column(h, R2, "r") for h, _, _ in cols],
        rows=rows,
        notes=[
            _trace_note(v),
            "R² = 1 − RSS/TSS on the reference's time grid; — where the reference channel has "
            "no variance (R² undefined).",
        ],
    )


def force_table(v: Validation) -> Table:
    """R² of each clamp's normal force (paper Figs. 7-8, 12-13)."""
    cols = _score_columns(v)
    rows = [[CLAMP_NAME[c]] + [_nan(s.forces[j]) for _, _, s in cols]
            for j, c in enumerate(CLAMPS)]
    notes = [_trace_note(v)]
    if v.scenario.contact.penetration == "trace":
        notes.append(
            "The LPM's normal force is k·δ + c·δ̇ on the reference's own penetrations "
            "(contact.penetration = \"trace\", as in the paper), so this R² measures the contact "
            "law of Table 5, not the motion."
        )
    return Table("r2_forces", "R² of the normal forces, LPM against the multibody reference",
                 [Column("clamp")] + [Column(h, R2, "r") for h, _, _ in cols], rows, notes)


CLAMP_NAME = {"sx": "sx (left)", "dx": "dx (right)"}


def parameters_table(v: Validation, res: ModelResult) -> Table:
    """The validated parameters (Tables 4-6 style), bound flags from the calibration record."""
    at_bounds = set(res.model.at_bounds)
    rows = []
    for p in res.model.parameters.values():
        note = p.note
        if p.name in at_bounds:
            note = (note + "; " if note else "") + "on a calibration bound: not identified"
        rows.append([p.name, p.value, p.unit, note])
    source = (f"`{_path(res.model.source)}`" if res.model.source is not None
              else f"the [arm] and [contact] of `{_path(v.scenario.path)}`")
    name = "parameters" if len(v.results) == 1 else f"parameters_{res.model.key}"
    return Table(name, f"Parameters of the LPM {res.model.label}",
                 [Column("parameter"), Column("value", significant(6), "r"), Column("unit"),
                  Column("note")], rows, [f"from {source}"])


def solver_table(v: Validation) -> Table:
    """Table 7: wall time of each solver over the repeats, real-time ratio, mean R², and the
    paper's own figures beside."""
    several = len(v.results) > 1
    columns = ([Column("model")] if several else []) + [
        Column("solver"), Column("method"),
        Column("wall mean [ms]", significant(4), "r"),
        Column("wall min [ms]", significant(4), "r"),
        Column("wall max [ms]", significant(4), "r"),
        Column("simulated [s]", significant(4), "r"),
        Column("real-time ratio (wall/sim)", significant(3), "r"),
        Column("× faster than real time", times, "r"),
        Column("mean R² displacements", R2, "r"),
        Column("paper (MATLAB, i7): wall [ms]", significant(4), "r"),
        Column("paper (MATLAB, i7): mean r", R2, "r"),
    ]  # fmt: skip
    rows = []
    for res in v.results:
        for t in res.timings:
            paper = t.paper
            rows.append(([res.model.label] if several else []) + [
                t.name, t.method, t.wall_mean * 1e3, t.wall_min * 1e3, t.wall_max * 1e3,
                t.sim_s, t.realtime_ratio, t.faster_than_realtime, t.mean_r2,
                paper[0] * 1e3 if paper else None, paper[1] if paper else None,
            ])  # fmt: skip
    cpu = machine()["cpu"]
    notes = [
        f"Wall times: {v.repeats} timed run(s) per solver after one untimed warm-up run "
        f"(JIT compilation excluded), on this machine ({cpu}, {os.cpu_count()} logical CPUs); "
        f"tolerances rtol {v.scenario.solver.rtol:g}, atol {v.scenario.solver.atol:g}, max step "
        f"{v.scenario.solver.max_step:g} s; simulated: the reference window "
        f"`{_path(v.reference.path)}`.",
        "Real-time ratio = wall time / simulated time (below 1: faster than real time).",
        f"Columns \"paper (MATLAB, i7)\": {PAPER_TABLE7_LABEL}, the 1 mm/s case, "
        f"{PAPER_TABLE7_SIM_S:g} s simulated, mean of 5 runs; MATLAB's solvers, not these (the "
        "paper has no kernel).",
        "Methods: MATLAB names mapped to their nearest scipy or project equivalents (DESIGN §7); "
        "ode23s runs scipy's Radau (scipy has no Rosenbrock method).",
    ]
    return Table("solvers", "Simulation times for the different solvers (paper Table 7 style)",
                 columns, rows, notes)


def tables(v: Validation) -> list[Table]:
    """Every table of the report, in report order."""
    return ([parameters_table(v, r) for r in v.results]
            + [r2_table(v, "positions"), r2_table(v, "velocities"), force_table(v),
               solver_table(v)])


def _nan(x: float) -> float | None:
    return None if not np.isfinite(x) else float(x)


def _path(path: Path | str | None) -> str:
    return display_path(path) if path is not None else "(in memory)"


# --------------------------------------------------------------------------------------------
# JSON (DESIGN §13)
# --------------------------------------------------------------------------------------------
def _by_body(values: np.ndarray) -> dict[str, dict[str, float | None]]:
    return {body: {axis: _nan(values[3 * b + a]) for a, axis in enumerate(AXES)}
            for b, body in enumerate(BODIES)}


def scores_json(s: Scores) -> dict[str, Any]:
    """R² of one run: ``r2`` (positions), ``r2_velocity``, ``r2_force``, means, the trace."""
    return {
        "trace": _path(s.trace),
        "window": [s.t0, s.t1],
        "samples": s.samples,
        "r2": _by_body(s.positions),
        "r2_velocity": _by_body(s.velocities),
        "r2_force": {c: _nan(s.forces[j]) for j, c in enumerate(CLAMPS)},
        "mean_r2_displacement": s.mean_displacement,
        "mean_r2_velocity": s.mean_velocity,
    }


def timing_json(t: SolverTiming) -> dict[str, Any]:
    """One Table 7 row: DESIGN §13 keys first, then min/max, every run and the paper's row."""
    paper = t.paper
    return {
        "name": t.name,
        "wall_s_mean": t.wall_mean,
        "sim_s": t.sim_s,
        "realtime_ratio": t.realtime_ratio,
        "mean_r2": t.mean_r2,
        "wall_s_min": t.wall_min,
        "wall_s_max": t.wall_max,
        "wall_s": list(t.walls),
        "repeats": len(t.walls),
        "faster_than_realtime": t.faster_than_realtime,
        "method": t.method,
        "paper": ({"wall_s": paper[0], "mean_r2": paper[1], "sim_s": PAPER_TABLE7_SIM_S}
                  if paper else None),
    }


def model_json(res: ModelResult, holdouts: Sequence[Trace]) -> dict[str, Any]:
    """One model's results: in-sample scores, hold-out, solver timings, parameters."""
    ins = scores_json(res.scores)
    out: dict[str, Any] = {
        "key": res.model.key,
        "label": res.model.label,
        "description": res.model.description,
        **{k: ins[k] for k in ("r2", "r2_velocity", "r2_force", "mean_r2_displacement",
                               "mean_r2_velocity")},
        "holdout": _holdout_json(res.holdout),
        "holdouts": [_holdout_json(h) | {"blind": is_blind_trace(t)}
                     for t, h in zip(holdouts, res.holdouts, strict=True)],
        "solvers": [timing_json(t) for t in res.timings],
        "parameters": res.model.parameters.numbers(),
    }
    return out


def _holdout_json(s: Scores | None) -> dict[str, Any] | None:
    if s is None:
        return None
    full = scores_json(s)
    keys = ("trace", "r2", "r2_velocity", "mean_r2_displacement", "r2_force", "mean_r2_velocity",
            "window", "samples")
    return {k: full[k] for k in keys}


def versions() -> dict[str, str]:
    """Versions of the packages that produced the numbers, and of Python."""
    from importlib.metadata import PackageNotFoundError, version

    out = {}
    for name in VERSION_PACKAGES:
        try:
            out[name] = version(name)
        except PackageNotFoundError:
            out[name] = "not installed"
    out["python"] = platform.python_version()
    return out


def machine() -> dict[str, Any]:
    """What the wall times were measured on."""
    cpu = platform.processor() or platform.machine()
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    return {"cpu": cpu, "logical_cpus": os.cpu_count(), "platform": platform.platform()}


def inputs(v: Validation) -> dict[str, dict[str, str] | None]:
    """Path and sha256 of every file the numbers depend on."""

    def entry(path: Path | None) -> dict[str, str] | None:
        if path is None or not Path(path).is_file():
            return None
        return {"path": display_path(path), "sha256": sha256_file(path)}

    return {
        "scenario": entry(v.scenario.path),
        "params": entry(v.params.path if v.params is not None else None),
        "history": entry(v.history_path),
        "trace": entry(v.reference.path),
        "holdout": entry(v.holdout.path if v.holdout is not None else None),
        **{f"holdout_{i + 1}": entry(t.path) for i, t in enumerate(v.holdouts[1:], start=1)},
    }


def summary(v: Validation) -> dict[str, Any]:
    """The validate ``--json`` object and ``summary.json`` (DESIGN §13).

    Top level: the first model's (the paper's) ``r2``, ``r2_velocity``, ``r2_force``,
    ``mean_r2_displacement``, ``holdout`` and ``solvers``; ``models`` repeats them for every
    model, side by side; then what the numbers depend on.
    """
    first = model_json(v.results[0], v.holdouts)
    sc = v.scenario
    out: dict[str, Any] = {
        "scenario": sc.name,
        **{k: first[k] for k in ("r2", "r2_velocity", "r2_force", "mean_r2_displacement",
                                 "mean_r2_velocity", "holdout", "solvers")},
        "models": [model_json(r, v.holdouts) for r in v.results],
        "trace": _path(v.reference.path),
        "window": list(v.reference.span),
        "samples": len(v.reference),
        "params": _path(v.params.path) if v.params is not None else None,
        "calibration": v.calibration,
        "solver": v.solver,
        "tolerances": {"rtol": sc.solver.rtol, "atol": sc.solver.atol,
                       "max_step": sc.solver.max_step},
        "penetration": sc.contact.penetration,
        "slip_axes": sc.friction.slip_axes,
        "repeats": v.repeats,
        "seed": v.seed,
        "paper_table7": {
            "label": PAPER_TABLE7_LABEL,
            "sim_s": PAPER_TABLE7_SIM_S,
            "solvers": {k: {"wall_s": w, "mean_r2": r} for k, (w, r) in PAPER_TABLE7.items()},
        },
        "versions": versions(),
        "machine": machine(),
        "inputs": inputs(v),
    }
    return out


# --------------------------------------------------------------------------------------------
# figures
# --------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class FigureFile:
    """A figure of the report: file name, heading and caption."""

    name: str
    heading: str
    caption: str


def _curves(v: Validation, holdout: int | None = None):
    """One curve per model along the reference, or along hold-out number ``holdout``."""
    from berthcli.report.figures import Curve

    out = []
    for res in v.results:
        run, s = (res.run, res.scores) if holdout is None else (res.holdout_runs[holdout],
                                                                 res.holdouts[holdout])
        out.append(Curve(res.model.label, run.trace, s.positions, s.forces))
    return out


def _styles(v: Validation, capital: bool = False) -> str:
    """ "multibody (solid blue) and LPM (dashed red)", naming every model's line style."""
    from berthcli.report.figures import MODEL_STYLES

    names = {"--": "dashed", ":": "dotted", "-.": "dash-dotted", "-": "solid"}
    lpm = ", ".join(
        f"{r.model.label} ({names[MODEL_STYLES[i % len(MODEL_STYLES)]['ls']]} "
        f"{MODEL_STYLES[i % len(MODEL_STYLES)]['color'].removeprefix('tab:')})"
        for i, r in enumerate(v.results))
    text = f"multibody reference (solid blue) and LPM, {lpm}"
    return text[0].upper() + text[1:] if capital else text


def write_figures(v: Validation, folder: Path) -> list[FigureFile]:
    """Render every figure into ``folder``; returns them in report order."""
    from berthcli.report import figures

    name = v.scenario.name
    paper = PAPER_FIGURES.get(name, {})
    cf = (lambda key: f" (cf. paper Fig. {paper[key]})") if paper else (lambda key: "")
    ref = v.reference
    curves = _curves(v)
    trace_name = Path(ref.path).name if ref.path else "reference"
    made: list[FigureFile] = []
    for body in BODIES:
        title = f"Absolute position of the {BODY_NAMES[body]}: {name}, {trace_name}"
        fig = figures.positions(ref, curves, body, title)
        file = f"positions_{body}.png"
        figures.save(fig, folder / file)
        made.append(FigureFile(
            file, f"Absolute position of the {BODY_NAMES[body]}{cf(body)}",
            f"{_styles(v, capital=True)}, x/y/z; each panel shows the change from t0, its "
            "value at t0 in the panel's title, and the R².",
        ))  # fmt: skip
    fig = figures.normal_forces(ref, curves, f"Normal forces of the clamps: {name}, {trace_name}")
    figures.save(fig, folder / "normal_forces.png")
    forces = "s" if "-" in str(paper.get("forces", "")) else ""
    made.append(FigureFile(
        "normal_forces.png",
        "Normal forces of the left and right clamps"
        + (f" (cf. paper Fig{forces}. {paper['forces']})" if paper else ""),
        f"Left (sx) and right (dx) clamp normal force: {_styles(v)}.",
    ))  # fmt: skip
    fig = figures.residuals(ref, curves, f"Position residuals, LPM − multibody: {name}")
    figures.save(fig, folder / "residuals.png")
    made.append(FigureFile("residuals.png", "Residuals, LPM − multibody",
                           "Position error of the LPM per body (rows) and axis (columns)."))
    for i, trace in enumerate(v.holdouts):
        hname = Path(trace.path).name if trace.path else "hold-out"
        label = holdout_label(trace)
        fig = figures.positions_grid(trace, _curves(v, holdout=i),
                                     f"{label[0].upper() + label[1:]}: {name} parameters")
        file = "holdout_positions.png" if i == 0 else f"holdout_{i + 1}_positions.png"
        figures.save(fig, folder / file)
        made.append(FigureFile(
            file, f"{label[0].upper() + label[1:]}: the same parameters on `{hname}`",
            "Positions (change from t0) of chaser, target and end-effector on a trace the "
            f"parameters were not calibrated on: {_styles(v)}.",
        ))  # fmt: skip
    if v.history is not None:
        from berthcli.report.calibration import plot_convergence

        plot_convergence(v.history, folder / "convergence.png",
                         f"PSO convergence of {Path(v.params.path).name}" if v.params and
                         v.params.path else "PSO convergence")
        made.append(FigureFile(
            "convergence.png", "PSO convergence of the calibration",
            f"Best and mean personal-best cost per iteration, from `{_path(v.history_path)}`.",
        ))  # fmt: skip
    return made


# --------------------------------------------------------------------------------------------
# the document (rendered to Markdown and HTML)
# --------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class Heading:
    level: int
    text: str


@dataclass(frozen=True)
class Para:
    text: str


@dataclass(frozen=True)
class Items:
    items: tuple[str, ...]


@dataclass(frozen=True)
class TableBlock:
    table: Table


@dataclass(frozen=True)
class FigureBlock:
    figure: FigureFile


Block = Heading | Para | Items | TableBlock | FigureBlock


def _parameter_source(v: Validation) -> str:
    if v.params is None or v.params.path is None:
        return f"the scenario's own [arm] and [contact] (`{_path(v.scenario.path)}`)"
    text = f"`{_path(v.params.path)}`"
    cal = v.calibration
    if cal:
        text += (f", made by `berth calibrate` (PSO, seed {cal.get('seed')}, normalise "
                 f"{cal.get('normalise')}, channels {cal.get('channels')}, {cal.get('iterations')}"
                 f" iterations, stopped by {cal.get('stopped_by')}, cost "
                 f"{float(cal.get('cost', float('nan'))):.6g})")
    return text


def _trace_source(trace: Trace) -> str:
    meta = trace.meta
    made = meta.get("generator", "")
    if meta.get("engine"):
        made += f", {meta['engine']} {meta.get('engine_version', '')}".rstrip()
    t0, t1 = trace.span
    return (f"`{_path(trace.path)}`, t = {t0:.6g} to {t1:.6g} s, {len(trace)} samples"
            + (f" ({made})" if made else ""))


def _summary_items(v: Validation) -> list[str]:
    items = []
    for res in v.results:
        s = res.scores
        text = (f"{res.model.label}: mean R² of displacements (the paper's mean r) "
                f"**{R2(s.mean_displacement)}** in-sample")
        for trace, h in zip(v.holdouts, res.holdouts, strict=True):
            text += f", **{R2(h.mean_displacement)}** {holdout_label(trace)}"
        items.append(text + f"; the paper reports {PAPER_TABLE7['ode23t'][1]:.4f} (Table 7).")
        worst = _worst(s)
        if worst:
            items.append(f"{res.model.label}: lowest in-sample position R² {worst}.")
        if res.timings:
            fastest = min(res.timings, key=lambda t: t.wall_mean)
            items.append(
                f"{res.model.label}: fastest solver {fastest.name}, "
                f"{fastest.wall_mean * 1e3:.4g} ms for {fastest.sim_s:.4g} s simulated, "
                f"{times(fastest.faster_than_realtime)}× faster than real time."
            )
            slowest = max(res.timings, key=lambda t: t.realtime_ratio)
            verdict = "all faster than real time" if slowest.realtime_ratio < 1 else (
                f"{slowest.name} is the slowest at {slowest.realtime_ratio:.3g}× real time")
            items.append(f"{res.model.label}: {len(res.timings)} solver(s) timed, {verdict}.")
    return items


def _worst(s: Scores) -> str:
    ok = [(float(v), i) for i, v in enumerate(s.positions) if np.isfinite(v)]
    if not ok:
        return ""
    value, i = min(ok)
    return f"{R2(value)} ({BODY_NAMES[BODIES[i // 3]]} {AXES[i % 3]})"


def document(v: Validation, figures: Sequence[FigureFile]) -> list[Block]:
    """The report's content, in order."""
    sc = v.scenario
    all_tables = {t.name: t for t in tables(v)}
    blocks: list[Block] = [Heading(1, f"Validation of the LPM: {sc.name}")]
    if sc.description:
        blocks.append(Para(sc.description + "."))
    setting = [
        f"scenario: `{_path(sc.path)}`",
        f"reference trace: {_trace_source(v.reference)}",
        f"parameters: {_parameter_source(v)}",
    ]
    for trace in v.holdouts:
        setting.append(f"{holdout_label(trace)} trace: {_trace_source(trace)}")
    setting += [f"model: {r.model.label}, {r.model.description}" for r in v.results]
    setting.append(
        f"R² and figures from the `{v.solver}` solver (rtol {sc.solver.rtol:g}, atol "
        f"{sc.solver.atol:g}, max step {sc.solver.max_step:g} s); friction slip_axes "
        f"\"{sc.friction.slip_axes}\", penetration \"{sc.contact.penetration}\""
    )
    blocks += [Items(tuple(setting)), Heading(2, "Summary"), Items(tuple(_summary_items(v)))]

    blocks.append(Heading(2, "Parameters"))
    blocks += [TableBlock(t) for name, t in all_tables.items() if name.startswith("parameters")]

    blocks += [
        Heading(2, "Accuracy"),
        Para("R² = 1 − RSS/TSS per channel (paper Section 4, its \"r\"), the LPM against the "
             "multibody reference on the reference's time grid. Positions are compared as "
             "displacements from t0, which for two runs that start from the same absolute "
             "position is the R² of the absolute positions the paper plots. Hold-out columns "
             "score the same parameters on a trace they were not calibrated on (beyond the "
             "paper, which re-fits per case)."),
        TableBlock(all_tables["r2_positions"]),
        TableBlock(all_tables["r2_velocities"]),
        TableBlock(all_tables["r2_forces"]),
        Heading(2, "Figures"),
    ]
    for fig in figures:
        blocks += [Heading(3, fig.heading), FigureBlock(fig)]
    blocks += [Para(f"Note: {w}.") for w in v.warnings]
    blocks += [
        Heading(2, "Solver timing (Table 7)"),
        Para("Each solver of DESIGN §7 runs the whole window; the paper's Table 7 reports the "
             "mean of 5 runs of its MATLAB solvers on 0.025 s of the 1 mm/s case."),
        TableBlock(all_tables["solvers"]),
        Heading(2, "Provenance"),
        Items(tuple(_provenance(v))),
        Para(f"Reproduce: `{reproduce_command(v)}`"),
    ]
    return blocks


def _provenance(v: Validation) -> list[str]:
    items = [f"{name} {ver}" for name, ver in versions().items()]
    out = ["versions: " + ", ".join(items), f"seed: {v.seed}"]
    for key, entry in inputs(v).items():
        if entry is not None:
            out.append(f"{key}: `{entry['path']}`, sha256 `{entry['sha256']}`")
    return out


def reproduce_command(v: Validation) -> str:
    """A ``berth validate`` command that makes this report again."""
    from berthcli.integrate.solvers import SOLVERS

    sc, ref = v.scenario, v.reference
    parts = ["berth", "validate"]
    own = (sc.trace is not None and ref.path is not None
           and Path(ref.path).resolve() == Path(sc.trace).resolve())
    if not own and ref.path is not None:
        parts.append(_path(ref.path))
    if "window" in ref.meta and not (own and _same_window(ref, sc.t0, sc.t1)):
        t0, t1 = ref.span
        parts += ["--window", f"{t0:.10g}:{t1:.10g}"]
    parts += ["--scenario", _path(sc.path)]
    if v.params is not None and v.params.path is not None:
        parts += ["--params", _path(v.params.path)]
    for trace in v.holdouts:
        if trace.path is not None:
            parts += ["--holdout", _path(trace.path)]
    solvers = [t.name for t in v.results[0].timings]
    if solvers != list(SOLVERS):
        parts += ["--solvers", ",".join(solvers)]
    parts += ["--repeats", str(v.repeats), "--report"]
    return " ".join(parts)


def _same_window(trace: Trace, t0: float, t1: float) -> bool:
    lo, hi = trace.span
    step = float(np.min(np.diff(trace.t)))
    return abs(lo - t0) < 1e-6 * step + 1e-12 and abs(hi - t1) < 0.5 * step


def markdown(blocks: Sequence[Block]) -> str:
    """The report as Markdown; figures are links to the PNG files beside it."""
    out: list[str] = []
    for b in blocks:
        if isinstance(b, Heading):
            out.append("#" * b.level + " " + b.text)
        elif isinstance(b, Para):
            out.append(b.text)
        elif isinstance(b, Items):
            out.append("\n".join(f"- {item}" for item in b.items))
        elif isinstance(b, TableBlock):
            out.append(b.table.markdown().rstrip("\n"))
            out.append(f"Files: [{b.table.name}.csv]({b.table.name}.csv), "
                       f"[{b.table.name}.tex]({b.table.name}.tex)")
        else:
            alt = b.figure.heading.replace("`", "")
            out.append(f"![{alt}]({b.figure.name})\n\n*{b.figure.caption}*")
    return "\n\n".join(out) + "\n"


CSS = """
body { font-family: system-ui, -apple-system, "Segoe UI", Roboto, sans-serif; line-height: 1.5;
       color: #1b1b1b; max-width: 1180px; margin: 2em auto; padding: 0 1em; }
h1 { border-bottom: 2px solid #1f4e79; padding-bottom: .2em; }
h2 { border-bottom: 1px solid #ccc; padding-bottom: .15em; margin-top: 2em; }
code { background: #f3f3f3; padding: 0 .25em; border-radius: 3px; font-size: 90%; }
table { border-collapse: collapse; margin: 1em 0 .3em; font-size: 92%; }
caption { caption-side: top; text-align: left; font-weight: 600; padding-bottom: .4em; }
th, td { padding: .25em .7em; border-bottom: 1px solid #ddd; }
thead th { border-top: 2px solid #333; border-bottom: 1px solid #333; }
tbody tr:last-child td { border-bottom: 2px solid #333; }
tbody tr:nth-child(even) { background: #f7f9fb; }
.num { text-align: right; font-variant-numeric: tabular-nums; white-space: nowrap; }
.txt { text-align: left; }
ul.notes { font-size: 88%; color: #444; margin-top: .2em; }
figure { margin: 1em 0 2em; }
figure img { max-width: 100%; height: auto; border: 1px solid #e5e5e5; }
figcaption { font-size: 90%; color: #444; }
"""


def html_document(blocks: Sequence[Block], folder: Path, title: str) -> str:
    """The report as one self-contained HTML page: figures embedded as base64 PNG."""
    out = ["<!DOCTYPE html>", '<html lang="en">', "<head>", '<meta charset="utf-8">',
           '<meta name="viewport" content="width=device-width, initial-scale=1">',
           f"<title>{html.escape(title)}</title>", f"<style>{CSS}</style>", "</head>", "<body>"]
    for b in blocks:
        if isinstance(b, Heading):
            out.append(f"<h{b.level}>{inline_html(b.text)}</h{b.level}>")
        elif isinstance(b, Para):
            out.append(f"<p>{inline_html(b.text)}</p>")
        elif isinstance(b, Items):
            out.append("<ul>" + "".join(f"<li>{inline_html(i)}</li>" for i in b.items) + "</ul>")
        elif isinstance(b, TableBlock):
            out.append(b.table.html())
        else:
            data = base64.b64encode((folder / b.figure.name).read_bytes()).decode("ascii")
            out.append(
                f'<figure><img src="data:image/png;base64,{data}" '
                f'alt="{html.escape(b.figure.heading.replace("`", ""))}">'
                f"<figcaption>{inline_html(b.figure.caption)}</figcaption></figure>"
            )
    out += ["</body>", "</html>"]
    return "\n".join(out) + "\n"


# --------------------------------------------------------------------------------------------
# writing
# --------------------------------------------------------------------------------------------
def console(v: Validation) -> str:
    """What the command prints on stdout without ``--json``: the R² tables and Table 7."""
    parts = [f"## {v.scenario.name}", "", f"scenario: `{_path(v.scenario.path)}`; parameters: "
             f"{_parameter_source(v)}", ""]
    for t in tables(v):
        if t.name.startswith("parameters"):
            continue
        parts.append(t.markdown())
    return "\n".join(parts)


def build(v: Validation, folder: Path) -> list[str]:
    """Write every file of the report into ``folder`` (an empty, temporary one)."""
    from berthcli.atomic import write_text

    figs = write_figures(v, folder)
    for t in tables(v):
        write_text(folder / f"{t.name}.csv", t.csv())
        label = f"tab:{v.scenario.name}:{t.name}".replace("_", "-")
        write_text(folder / f"{t.name}.tex", t.latex(label))
    blocks = document(v, figs)
    write_text(folder / "report.md", markdown(blocks))
    write_text(folder / "report.html",
               html_document(blocks, folder, f"berth validate: {v.scenario.name}"))
    write_text(folder / "summary.json",
               json.dumps(summary(v), indent=2, allow_nan=False) + "\n")
    return sorted(p.name for p in folder.iterdir())


def write_reports(validations: Sequence[Validation], target: Path, every: bool) -> list[Path]:
    """Write the report(s) into ``target``, all or nothing (built in a temporary sibling and
    swapped in; a folder berth did not write is refused, files a user added are kept).

    ``every``: one subfolder per scenario, named after it, and a README.md linking them;
    otherwise the one report fills ``target``. Returns the report folders written.
    """
    from berthcli.atomic import owned_dir, safe_name, write_manifest

    target = Path(target)
    with owned_dir(target, "--report-dir") as tmp:
        if not every:
            (v,) = validations
            build(v, tmp)
            return [target]
        names = [safe_name(v.scenario.name) for v in validations]
        for v, name in zip(validations, names, strict=True):
            (tmp / name).mkdir()
            build(v, tmp / name)
            write_manifest(tmp / name)
        (tmp / "README.md").write_text(index_markdown(validations, names), encoding="utf-8")
    return [target / name for name in names]


DEFAULT_ROOT = Path("results")  # untracked: the committed reports/ is made with --report-dir


def report_target(cases: Sequence[Any], report_dir: Path | None, every: bool) -> Path:
    """Where the report goes: ``report_dir``, else ``results/`` for every bundled scenario, else
    ``results/<scenario name>/``, or ``results/<trace stem>/`` when a TRACE replaced the
    scenario's own (so a report on another trace never overwrites the scenario's). Names are
    made safe file names (a name is never a path). ``cases``: each with ``scenario`` and
    ``reference`` (a :class:`Validation`, or the case about to be validated)."""
    from berthcli.atomic import safe_name

    if report_dir is not None:
        return report_dir
    if every:
        return DEFAULT_ROOT
    (v,) = cases
    sc = v.scenario
    own = (sc.trace is None or v.reference.path is None
           or Path(v.reference.path).resolve() == Path(sc.trace).resolve())
    name = sc.name if own else Path(v.reference.path).stem  # type: ignore[arg-type]
    return DEFAULT_ROOT / safe_name(name)


def index_markdown(validations: Sequence[Validation], folders: Sequence[str]) -> str:
    """reports/README.md: one line per scenario and model, linking its report (in subfolder
    ``folders``), with the mean R² of displacements in-sample and on each hold-out."""
    labels = list(dict.fromkeys(_kind(t) for v in validations for t in v.holdouts))
    lines = ["# Validation reports", "",
             "Made by `berth validate --report` on the bundled scenarios: each model with its "
             "shipped calibrated parameters against the scenario's own multibody trace "
             "(in-sample), against the other scenario's trace (hold-out, not blind: modelling "
             "and calibration choices were made looking at it) and against the blind case "
             "(generated after every choice, never used to make one).", "",
             "Mean R² of displacements (the paper's mean r):", "",
             "| scenario | model | parameters | in-sample | "
             + " | ".join(labels) + " |",
             "| --- | --- | --- | ---: | " + " | ".join("---:" for _ in labels) + " |"]
    for v, rel in zip(validations, folders, strict=True):
        for i, res in enumerate(v.results):
            cells = dict.fromkeys(labels, "—")
            for trace, h in zip(v.holdouts, res.holdouts, strict=True):
                cells[_kind(trace)] = f"{R2(h.mean_displacement)} (`{Path(trace.path).name}`)"
            lines.append(" | ".join([
                f"| [{v.scenario.name}]({rel}/report.md)" if i == 0 else "|",
                res.model.label,
                f"`{res.model.source.name}`" if res.model.source else "scenario's own",
                R2(res.scores.mean_displacement), *cells.values()]) + " |")
    lines += ["", f"The paper's mean r of displacements is {PAPER_TABLE7['ode23t'][1]:.4f} "
              "(Table 7, its Simscape trace of the 1 mm/s case).", ""]
    return "\n".join(lines)


def _kind(trace: Trace) -> str:
    return "blind hold-out" if is_blind_trace(trace) else "hold-out"


__all__ = ["build", "console", "plain", "summary", "tables", "write_reports"]
