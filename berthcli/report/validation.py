"""The report of ``berth validate``: tables, figures, report.md, report.html, summary.json.

Layout of a report folder (built in a temporary sibling and swapped in whole, so an interrupted
run leaves the previous report as it was):

- ``report.md`` and ``report.html`` (the same content; the HTML embeds its figures as base64 PNG
  and needs no other file), opening with a contents list and the headline table;
- figures: ``positions_<body>.png`` (paper Figs. 4-6 / 9-11), ``velocities_<body>.png``,
  ``normal_forces.png`` (Figs. 7-8 / 12-13, free-running, with X_n), ``deformation.png`` and
  ``deformation_free.png`` (arm deflection and grasp motion over the long trace),
  ``residuals.png``, ``holdout_positions.png`` per hold-out and ``convergence.png`` (the PSO
  history of the parameter file, with its polish);
- tables, each as ``.csv`` (full precision, empty cell where undefined) and ``.tex`` (booktabs);
- ``summary.json``: every number of the tables, the package versions, the seed, the solver
  tolerances and the sha256 of every input. It is also what ``--json`` prints.

What each table and figure shows: docs/validation.md. Apart from the wall times (Table 7 and its
JSON keys) the report is deterministic: no dates, paths relative to the working folder, PNGs
without timestamps.
"""

from __future__ import annotations

import base64
import json
import os
import platform
import shlex
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from berthcli.fit.metrics import DEFORMATION_NAMES
from berthcli.fit.scores import SHORT, Scores
from berthcli.io.columns import AXES, BODIES, CLAMPS
from berthcli.io.config import display_path
from berthcli.io.traces import Trace, sha256_file
from berthcli.models.params import CENTRE
from berthcli.report.escape import (
    CSV_NOTE,
    html_text,
    latex_label,
    md_cell,
    md_code,
    md_html,
    md_link,
    md_plain,
    md_text,
)
from berthcli.report.tables import Column, Table, fixed, plain, significant, times
from berthcli.validate import (
    PAPER_TABLE7,
    PAPER_TABLE7_LABEL,
    PAPER_TABLE7_SIM_S,
    SOURCES,
    Evaluation,
    ModelResult,
    SolverTiming,
    Validation,
    is_own_trace,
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
# what is where: traces, kinds, sources
# --------------------------------------------------------------------------------------------
SOURCE_LABEL = {"trace": "trace-driven", "model": "free-running"}


def trace_at(v: Validation, index: int) -> Trace:
    """The reference (0) or hold-out ``index - 1``."""
    return v.reference if index == 0 else v.holdouts[index - 1]




def trace_label(v: Validation, e: Evaluation) -> str:
    """"in-sample mb_1mms", "hold-out mb_3mms": the trace of a row and what it is for the
    row's model (two traces can both be in-sample, for a joint calibration)."""
    return f"{e.kind} {_stem(trace_at(v, e.index))}"


def holdout_label(trace: Trace) -> str:
    """"hold-out mb_3mms" or "blind hold-out mb_blind_2mms" (the case no choice has seen)."""
    stem = Path(trace.path).stem if trace.path is not None else "trace"
    return f"{'blind ' if is_blind_trace(trace) else ''}hold-out {stem}"


def is_blind_trace(trace: Trace) -> bool:
    from berthcli.validate import is_blind

    return is_blind(trace)


def _stem(trace: Trace) -> str:
    return Path(trace.path).stem if trace.path is not None else "trace"


def _rows(v: Validation, sources: bool = True):
    """(result, evaluation) in report order: model, then source (its own first), then trace."""
    for res in v.results:
        order = [res.model.penetration] + [s for s in SOURCES if s != res.model.penetration]
        for pen in order if sources else [res.model.penetration]:
            for e in sorted((e for e in res.evaluations if e.penetration == pen),
                            key=lambda e: e.index):
                yield res, e


def _trace_note(v: Validation) -> str:
    note = f"reference: {_code_path(v.reference.path)}"
    for trace in v.holdouts:
        note += f"; {md_text(holdout_label(trace))}: {_code_path(trace.path)}"
    note += (". A trace is in-sample for a model when its parameter file's calibration record "
             "lists it (or its long version, the same run) by sha256, a hold-out otherwise")
    if any(is_blind_trace(t) for t in v.holdouts):
        note += (". The blind case was generated after every modelling and calibration choice "
                 "and never used to make one; the other hold-out is not blind (choices were "
                 "made looking at it)")
    return note


SOURCE_NOTE = ("Sources of the clamp forces: trace-driven, eq. (2) on the reference's own "
               "penetrations (the paper's arrangement); free-running, the jaws as hinged bodies, "
               "nothing read from the trace after its first sample (docs/models.md).")


# --------------------------------------------------------------------------------------------
# tables
# --------------------------------------------------------------------------------------------
def headline_table(v: Validation) -> Table:
    """The headline: every model, source and trace, the paper's mean r at 25 ms and over the
    long trace, and the worst deformation channel over the long trace."""
    horizon = max((max(e.horizons) for _, e in _rows(v) if e.horizons), default=None)
    rows = []
    for res, e in _rows(v):
        longest = e.horizons.get(horizon) if horizon is not None else None
        worst, channel = longest.worst_deformation if longest else (None, "")
        short = e.short.mean_displacement if e.short else None
        rows.append([res.model.label, SOURCE_LABEL[e.penetration], trace_label(v, e), short,
                     longest.mean_displacement if longest else None, worst, channel])
    h = f" {horizon:g} s" if horizon else " (long)"
    return Table(
        "headline", "Headline: mean R² of the absolute positions (the paper's r) and the worst "
        "deformation channel",
        [Column("model"), Column("clamp forces"), Column("trace"),
         Column("mean R² 25 ms", R2, "r"), Column(f"mean R²{h}", R2, "r"),
         Column(f"worst deformation NRMSE{h}", fixed(3), "r"), Column("channel")], rows,
        [_trace_note(v), SOURCE_NOTE,
         "Deformation: arm deflection q3 − q1 and grasp motion q2 − q3 per axis; NRMSE = RMS "
         "error / range of the reference, over the channels whose range is at least 1 µm."])


def r2_table(v: Validation, quantity: str) -> Table:
    """R² per body and axis of ``quantity`` ("positions": the paper's r, or "velocities") at
    the reference's window, one row per model and trace (each model with its own source)."""
    rows = []
    for res, e in _rows(v, sources=False):
        values = getattr(e.scores, quantity)
        mean = e.scores.mean_displacement if quantity == "positions" else e.scores.mean_velocity
        rows.append([res.model.label, trace_label(v, e)] + [_nan(x) for x in values] + [mean])
    what = "positions (the paper's r)" if quantity == "positions" else "velocities"
    channels = [Column(f"{BODY_SHORT[b]} {a}", R2, "r") for b in BODIES for a in AXES]
    return Table(
        f"r2_{quantity}", f"R² of the {what}, LPM against the multibody reference",
        [Column("model"), Column("trace")] + channels + [Column("mean", R2, "r")], rows,
        [_trace_note(v), "Each model with the clamp forces it was calibrated with. R² = 1 − "
         "RSS/TSS on the reference's time grid; — where the reference channel has no variance "
         "(R² undefined). ch = chaser, tg = target, ee = end-effector."])


BODY_SHORT = {"chaser": "ch", "target": "tg", "ee": "ee"}


def force_table(v: Validation) -> Table:
    """R² of each clamp's normal force (paper Figs. 7-8, 12-13) and of X_n, both sources."""
    rows = [[res.model.label, SOURCE_LABEL[e.penetration], trace_label(v, e),
             _nan(e.scores.forces[0]), _nan(e.scores.forces[1]), _nan(e.scores.x_n)]
            for res, e in _rows(v)]
    return Table(
        "r2_forces", "R² of the normal forces and the net clamp force X_n = F_sx − F_dx",
        [Column("model"), Column("clamp forces"), Column("trace"), Column("sx (left)", R2, "r"),
         Column("dx (right)", R2, "r"), Column("X_n", R2, "r")], rows,
        [_trace_note(v), "Trace-driven, the force is k·δ + c·δ̇ on the reference's own "
         "penetrations, so its R² measures the contact law of Table 5, not the motion; "
         "free-running, it is the model's prediction."])


def horizons_table(v: Validation) -> Table:
    """Mean R² of the absolute positions and the worst deformation NRMSE over each horizon."""
    horizons = sorted({h for _, e in _rows(v) for h in e.horizons})
    rows = []
    for res, e in _rows(v):
        rows.append([res.model.label, SOURCE_LABEL[e.penetration], trace_label(v, e)]
                    + [e.horizons[h].mean_displacement if h in e.horizons else None
                       for h in horizons]
                    + [e.horizons[h].worst_deformation[0] if h in e.horizons else None
                       for h in horizons])
    cols = ([Column(f"R² {h:g} s", R2, "r") for h in horizons]
            + [Column(f"worst NRMSE {h:g} s", fixed(3), "r") for h in horizons])
    return Table(
        "horizons", "Accuracy against the horizon: mean R² of the absolute positions and the "
        "worst deformation NRMSE, on the long traces",
        [Column("model"), Column("clamp forces"), Column("trace")] + cols, rows,
        [_trace_note(v) + "; " + _long_note(v), SOURCE_NOTE])


def _long_note(v: Validation) -> str:
    """Which trace each horizon was scored on: the trace itself, or its long version."""
    names = [f"{_code_path(trace.path)} on {_code_path(long.path)}"
             for trace, long in zip((v.reference, *v.holdouts), v.longs, strict=True)
             if long is not trace]
    said = ("every horizon is scored over exactly its own span from t0 of the trace, "
            "a horizon the trace does not cover is left out")
    return said + ("; scored on the long version of a trace: " + ", ".join(names)
                   if names else "")


def deformation_table(v: Validation) -> Table:
    """NRMSE of each deformation channel over the longest horizon; a channel whose reference
    range is below 1 µm is shown in parentheses and not scored."""
    rows = []
    horizon = None
    for res, e in _rows(v):
        if not e.horizons:
            continue
        horizon = max(e.horizons)
        d = e.horizons[horizon].deformation
        cells = [_nan(float(x)) if scored else f"({float(x):.3f})"
                 for x, scored in zip(d["nrmse"], d["scored"], strict=True)]
        rows.append([res.model.label, SOURCE_LABEL[e.penetration], trace_label(v, e)] + cells)
    names = [Column(n.replace("arm deflection", "arm").replace("grasp motion", "grasp"),
                    fixed(3), "r") for n in DEFORMATION_NAMES]
    return Table(
        "deformation", f"NRMSE of the deformation coordinates over {horizon or 0:g} s",
        [Column("model"), Column("clamp forces"), Column("trace")] + names, rows,
        ["arm = arm deflection q3 − q1 (end-effector relative to chaser); grasp = grasp motion "
         "q2 − q3 (target relative to end-effector). NRMSE = RMS error / range of the "
         "reference; in parentheses: a range below 1 µm, shown, not scored. R² of every "
         "channel: summary.json."])


def parameters_table(v: Validation, res: ModelResult) -> Table:
    """The validated parameters (Tables 4-6 style), bound flags from the calibration record."""
    at_bounds = set(res.model.at_bounds)
    geometry = v.scenario.geometry
    site = (f"at the arm site '{geometry.arm_site}' of the multibody model"
            if geometry is not None and geometry.arm_site else "at its action point")
    if geometry is not None and geometry.arm_site == CENTRE:
        site = "at the arm's centre of compliance"
    rows = []
    for p in res.model.parameters.values():
        note = p.note.replace("at its action point", site)  # the site this scenario uses
        if p.name in at_bounds:
            note = (note + "; " if note else "") + "on a calibration bound: not identified"
        rows.append([p.name, p.value, p.unit, note])
    source = (_code_path(res.model.source) if res.model.source is not None
              else f"the [arm] and [contact] of {_code_path(v.scenario.path)}")
    name = "parameters" if len(v.results) == 1 else f"parameters_{_file_key(res.model.key)}"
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
        f"(JIT compilation excluded), on this machine ({md_text(cpu)}, {os.cpu_count()} logical "
        f"CPUs); tolerances rtol {v.scenario.solver.rtol:g}, atol {v.scenario.solver.atol:g}, "
        f"max step {v.scenario.solver.max_step:g} s; simulated: the reference window "
        f"{_code_path(v.reference.path)}.",
        "Real-time ratio = wall time / simulated time (below 1: faster than real time).",
        f"Columns \"paper (MATLAB, i7)\": {PAPER_TABLE7_LABEL}, the 1 mm/s case, "
        f"{PAPER_TABLE7_SIM_S:g} s simulated, mean of 5 runs; MATLAB's solvers, not these (the "
        "paper has no kernel).",
        "Methods: MATLAB names mapped to their nearest scipy or project equivalents "
        "(docs/models.md); "
        "ode23s runs scipy's Radau (scipy has no Rosenbrock method).",
    ]
    return Table("solvers", "Simulation times for the different solvers (paper Table 7 style)",
                 columns, rows, notes)


def tables(v: Validation) -> list[Table]:
    """Every table of the report, in report order."""
    out = [headline_table(v)] + [parameters_table(v, r) for r in v.results]
    out += [r2_table(v, "positions"), r2_table(v, "velocities"), force_table(v)]
    if any(e.horizons for _, e in _rows(v)):
        out += [horizons_table(v), deformation_table(v)]
    return out + [solver_table(v)]


def _nan(x: float) -> float | None:
    return None if not np.isfinite(x) else float(x)


def _path(path: Path | str | None) -> str:
    return display_path(path) if path is not None else "(in memory)"


def _code_path(path: Path | str | None) -> str:
    """A path in the report's Markdown: a code span (user text: any character)."""
    return md_code(_path(path))


def _file_key(key: str) -> str:
    """A model's key in a file name (the key holds trace stems from a parameter file)."""
    from berthcli.io.targets import safe_name

    return safe_name(key, "model")


# --------------------------------------------------------------------------------------------
# JSON (docs/cli.md)
# --------------------------------------------------------------------------------------------
def _by_body(values: np.ndarray) -> dict[str, dict[str, float | None]]:
    return {body: {axis: _nan(values[3 * b + a]) for a, axis in enumerate(AXES)}
            for b, body in enumerate(BODIES)}


def scores_json(s: Scores) -> dict[str, Any]:
    """R² of one run: ``r2`` (positions), ``r2_velocity``, ``r2_force`` (with X_n), means, the
    deformation coordinates (R², NRMSE, range, scored) and the trace."""
    d = s.deformation
    worst, channel = s.worst_deformation
    return {
        "trace": _path(s.trace),
        "window": [s.t0, s.t1],
        "samples": s.samples,
        "r2": _by_body(s.positions),
        "r2_velocity": _by_body(s.velocities),
        "r2_force": {c: _nan(s.forces[j]) for j, c in enumerate(CLAMPS)} | {"x_n": _nan(s.x_n)},
        "mean_r2_displacement": s.mean_displacement,
        "mean_r2_velocity": s.mean_velocity,
        "deformation": {name: {"r2": _nan(d["r2"][i]), "nrmse": _nan(d["nrmse"][i]),
                               "range_m": float(d["range"][i]), "scored": bool(d["scored"][i])}
                        for i, name in enumerate(DEFORMATION_NAMES)},
        "worst_deformation": {"nrmse": worst, "channel": channel},
    }


def evaluation_json(v: Validation, e: Evaluation) -> dict[str, Any]:
    """One model, source and trace: the scores at the trace's window and over each horizon."""
    return {"kind": e.kind, "penetration": e.penetration, **scores_json(e.scores),
            "horizons": {f"{h:g}": scores_json(sc) for h, sc in e.horizons.items()}}


def timing_json(t: SolverTiming) -> dict[str, Any]:
    """One Table 7 row: docs/cli.md keys first, then min/max, every run and the paper's row."""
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


def model_json(res: ModelResult, v: Validation) -> dict[str, Any]:
    """One model's results: in-sample scores (its own source), hold-outs, every evaluation
    (both sources, every trace and horizon), solver timings, parameters."""
    ins = scores_json(res.scores)
    return {
        "key": res.model.key,
        "label": res.model.label,
        "description": res.model.description,
        "model": res.model.name,
        "params": _path(res.model.source) if res.model.source is not None else None,
        "penetration": res.model.penetration,
        **{k: ins[k] for k in ("r2", "r2_velocity", "r2_force", "mean_r2_displacement",
                               "mean_r2_velocity")},
        "holdout": _holdout_json(res.holdout),
        "holdouts": [_holdout_json(h) | {"blind": is_blind_trace(t)}
                     for t, h in zip(v.holdouts, res.holdouts, strict=True)],
        "evaluations": [evaluation_json(v, e) for r, e in _rows(v) if r is res],
        "solvers": [timing_json(t) for t in res.timings],
        "parameters": res.model.parameters.numbers(),
    }


def _holdout_json(s: Scores | None) -> dict[str, Any] | None:
    if s is None:
        return None
    full = scores_json(s)
    keys = ("trace", "r2", "r2_velocity", "mean_r2_displacement", "r2_force", "mean_r2_velocity",
            "window", "samples")
    return {k: full[k] for k in keys}


def versions() -> dict[str, str]:
    """Versions of the packages that produced the numbers, and of Python."""
    from berthcli.versions import versions as of

    return of(VERSION_PACKAGES)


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
    """The validate ``--json`` object and ``summary.json`` (docs/cli.md).

    Top level: the first model's (the paper's) ``r2``, ``r2_velocity``, ``r2_force``,
    ``mean_r2_displacement``, ``holdout`` and ``solvers``; ``models`` repeats them for every
    model, side by side; then what the numbers depend on.
    """
    first = model_json(v.results[0], v)
    sc = v.scenario
    out: dict[str, Any] = {
        "scenario": sc.name,
        **{k: first[k] for k in ("r2", "r2_velocity", "r2_force", "mean_r2_displacement",
                                 "mean_r2_velocity", "holdout", "solvers")},
        "models": [model_json(r, v) for r in v.results],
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


def _curve(res: ModelResult, e: Evaluation, long: bool = False, source: bool = False):
    """A model's run along a trace (or the long trace) with its R² per channel, labelled by the
    model (and its clamp forces' source)."""
    from berthcli.report.figures import Curve

    label = res.model.label + (f", {SOURCE_LABEL[e.penetration]}" if source else "")
    if long:
        h = max(e.horizons)
        sc, trace = e.horizons[h], e.long_run.trace.window(*_span(e.horizons[h]))
    else:
        sc, trace = e.scores, e.run.trace
    return Curve(label, trace, sc.positions, np.append(sc.forces, sc.x_n), sc.velocities,
                 sc.deformation["r2"])


def _span(sc: Scores) -> tuple[float, float]:
    return sc.t0, sc.t1


def _curves(v: Validation, index: int = 0, penetration: str | None = None,
            long: bool = False) -> list:
    """One curve per model along trace ``index``, with its own source or ``penetration``."""
    out = []
    for res in v.results:
        e = res.evaluation(index, penetration)
        if e is not None and (not long or e.horizons):
            out.append(_curve(res, e, long, source=penetration is not None))
    return out


def _styles(v: Validation, capital: bool = False) -> str:
    """ "multibody (solid blue) and LPM (dashed red)", naming every model's line style."""
    from berthcli.report.figures import model_style

    names = {"--": "dashed", ":": "dotted", "-.": "dash-dotted", "-": "solid"}
    lpm = ", ".join(
        f"{md_text(r.model.label)} ({names[model_style(i)['ls']]} "
        f"{model_style(i)['color'].removeprefix('tab:')})"
        for i, r in enumerate(v.results))
    return ("Multibody" if capital else "multibody") + f" reference (solid blue) and LPM, {lpm}"


def write_figures(v: Validation, folder: Path) -> list[FigureFile]:
    """Render every figure into ``folder``; returns them in report order."""
    from berthcli.report import figures

    name = v.scenario.name
    paper = PAPER_FIGURES.get(name, {})
    cf = (lambda key: f" (cf. paper Fig. {paper[key]})") if paper else (lambda key: "")
    ref = v.reference
    curves = _curves(v)
    trace_name = Path(ref.path).name if ref.path else "reference"
    marks = ("each panel shows the change from t0, its value at t0 in the panel's title, and "
             "each model's R² in its own colour")
    made: list[FigureFile] = []

    def add(fig, file: str, heading: str, caption: str) -> None:
        figures.save(fig, folder / file)
        made.append(FigureFile(file, heading, caption))

    for body in BODIES:
        add(figures.positions(ref, curves, body, f"Absolute position of the {BODY_NAMES[body]}: "
                              f"{name}, {trace_name}"),
            f"positions_{body}.png", f"Absolute position of the {BODY_NAMES[body]}{cf(body)}",
            f"{_styles(v, capital=True)}, x/y/z; {marks}.")
    for body in BODIES:
        add(figures.velocities(ref, curves, body, f"Velocity of the {BODY_NAMES[body]}: {name}, "
                               f"{trace_name}"),
            f"velocities_{body}.png", f"Velocity of the {BODY_NAMES[body]}",
            f"{_styles(v, capital=True)}, x/y/z, with each model's R².")
    free = _curves(v, 0, "model") or curves
    forces = "s" if "-" in str(paper.get("forces", "")) else ""
    add(figures.normal_forces(ref, free, f"Normal forces and X_n: {name}, {trace_name}"),
        "normal_forces.png",
        "Normal forces of the left and right clamps, and X_n"
        + (f" (cf. paper Fig{forces}. {paper['forces']})" if paper else ""),
        "Left (sx) and right (dx) clamp normal force and their difference X_n: the multibody "
        "reference (solid blue) and each model free-running, its prediction (trace-driven "
        "models replay the reference's penetrations).")
    long_ref = _long_reference(v)
    if long_ref.t[-1] - long_ref.t[0] > SHORT + 1e-9:  # a longer span than the paper's window
        for file, pen, what in (("deformation.png", None, "each model with the clamp forces "
                                 "it was calibrated with"),
                                ("deformation_free.png", "model", "each model free-running")):
            long_curves = _curves(v, 0, pen, long=True)
            if not long_curves:
                continue
            span = long_curves[0].trace.span
            add(figures.deformation(long_ref.window(*span), long_curves,
                                    f"Deformation over {span[1] - span[0]:.3g} s: {name}, "
                                    f"{what}"),
                file, f"Deformation over the long trace, {what}",
                "Arm deflection q3 − q1 and grasp motion q2 − q3, x/y/z, on "
                f"{_code_path(long_ref.path)}: the multibody reference (solid blue) and {what}, "
                "with R².")
    add(figures.residuals(ref, curves, f"Position residuals, LPM − multibody: {name}"),
        "residuals.png", "Residuals, LPM − multibody",
        "Position error of the LPM per body (rows) and axis (columns).")
    for i, trace in enumerate(v.holdouts):
        hname = Path(trace.path).name if trace.path else "hold-out"
        label = holdout_label(trace)
        file = "holdout_positions.png" if i == 0 else f"holdout_{i + 1}_positions.png"
        add(figures.positions_grid(trace, _curves(v, i + 1),
                                   f"{label[0].upper() + label[1:]}: {name} parameters"),
            file, f"{md_text(label[0].upper() + label[1:])}: the same parameters on "
            f"{md_code(hname)}",
            "Positions (change from t0) of chaser, target and end-effector on a trace the "
            f"parameters were not calibrated on: {_styles(v)}.")
    if v.history is not None:
        from berthcli.report.calibration import plot_convergence

        polished = (v.calibration or {}).get("polish_cost_after")
        plot_convergence(v.history, folder / "convergence.png",
                         f"PSO convergence of {Path(v.params.path).name}" if v.params and
                         v.params.path else "PSO convergence",
                         float(polished) if isinstance(polished, int | float) else None)
        made.append(FigureFile(
            "convergence.png", "PSO convergence of the calibration",
            f"Best and mean personal-best cost per iteration, from {_code_path(v.history_path)}, "
            "and the cost after the least-squares polish.",
        ))  # fmt: skip
    return made


def _long_reference(v: Validation) -> Trace:
    """The in-sample trace's long version the horizons were scored on (the trace itself when
    it has none)."""
    return v.longs[0]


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
        return (f"the scenario's own [arm] and [contact] "
                f"({_code_path(v.scenario.path)})")
    text = _code_path(v.params.path)
    cal = v.calibration
    if cal:
        cost = cal.get("cost", float("nan"))
        cost = f"{float(cost):.6g}" if isinstance(cost, int | float) else str(cost)
        said = {k: md_text(cal.get(k)) for k in ("seed", "normalise", "channels", "iterations",
                                                 "stopped_by")}
        text += (f", made by `berth calibrate` (PSO, seed {said['seed']}, normalise "
                 f"{said['normalise']}, channels {said['channels']}, {said['iterations']}"
                 f" iterations, stopped by {said['stopped_by']}, cost {md_text(cost)})")
    return text


def _trace_source(trace: Trace) -> str:
    meta = trace.meta
    made = str(meta.get("generator", ""))
    if meta.get("engine"):
        made += f", {meta['engine']} {meta.get('engine_version', '')}".rstrip()
    t0, t1 = trace.span
    return (f"{_code_path(trace.path)}, t = {t0:.6g} to {t1:.6g} s, {len(trace)} samples"
            + (f" ({md_text(made)})" if made else ""))


def slug(text_md: str) -> str:
    """The anchor GitHub gives a Markdown heading (its text lower case, punctuation dropped,
    spaces as hyphens); report.html uses the same ids, so the contents links work in both."""
    import re

    text = re.sub(r"[^\w\- ]", "", md_plain(text_md).lower())
    return text.replace(" ", "-")


def document(v: Validation, figures: Sequence[FigureFile]) -> list[Block]:
    """The report's content, in order."""
    sc = v.scenario
    all_tables = {t.name: t for t in tables(v)}
    sections: list[tuple[str, list[Block]]] = []
    sections.append(("Headline", [TableBlock(all_tables["headline"])]))
    setting = [
        f"scenario: {_code_path(sc.path)}",
        f"reference trace: {_trace_source(v.reference)}",
        f"parameters: {_parameter_source(v)}",
    ]
    for trace in v.holdouts:
        setting.append(f"{md_text(holdout_label(trace))} trace: {_trace_source(trace)}")
    setting += [f"model: {md_text(r.model.label)}, {md_text(r.model.description)}; calibrated "
                f"{SOURCE_LABEL[r.model.penetration]}" for r in v.results]
    setting.append(
        f"R² and figures from the {md_code(v.solver)} solver (rtol {sc.solver.rtol:g}, atol "
        f"{sc.solver.atol:g}, max step {sc.solver.max_step:g} s); friction slip_axes "
        f"\"{md_text(sc.friction.slip_axes)}\"")
    sections.append(("Setting", [Items(tuple(setting))]))
    sections.append(("Parameters", [TableBlock(t) for name, t in all_tables.items()
                                    if name.startswith("parameters")]))
    accuracy: list[Block] = [Para(
        "R² = 1 − RSS/TSS per channel (paper Section 4, its \"r\"), the LPM against the "
        "multibody reference on the reference's time grid; positions compared as displacements "
        "from t0, which for two runs starting from the same absolute position is the R² of the "
        "absolute positions the paper plots. Beside it, the deformation the LPM exists to "
        "capture, and the accuracy over the long traces (docs/validation.md).")]
    accuracy += [TableBlock(all_tables[n]) for n in ("r2_positions", "r2_velocities",
                                                     "r2_forces", "horizons", "deformation")
                 if n in all_tables]
    sections.append(("Accuracy", accuracy))
    figs: list[Block] = []
    for fig in figures:
        figs += [Heading(3, fig.heading), FigureBlock(fig)]
    figs += [Para(f"Note: {md_text(w)}.") for w in v.warnings]
    sections.append(("Figures", figs))
    sections.append(("Solver timing (Table 7)", [
        Para("Each solver runs the whole window; the paper's Table 7 reports the mean of 5 "
             "runs of its MATLAB solvers on 0.025 s of the 1 mm/s case."),
        TableBlock(all_tables["solvers"])]))
    sections.append(("Provenance", [Items(tuple(_provenance(v))),
                                    Para(f"Reproduce: {md_code(reproduce_command(v))}")]))
    title, description = _title(v)
    blocks: list[Block] = [Heading(1, f"Validation of the LPM: {title}")]
    if description:
        blocks.append(Para(description + "."))
    blocks.append(Items(tuple(f"[{title}](#{slug(title)})" for title, _ in sections)))
    for title, content in sections:
        blocks += [Heading(2, title)] + content
    return blocks


def _title(v: Validation) -> tuple[str, str]:
    """The report's title and first line, as Markdown: the scenario's name and description when
    it ran on its own trace; else the trace's, its span, and the scenario that gave masses and
    settings."""
    sc, ref = v.scenario, v.reference
    if is_own_trace(sc, ref):
        return md_text(sc.name), md_text(sc.description)
    t0, t1 = ref.span
    return md_text(_stem(ref)), (
        f"{_code_path(ref.path)}, {t0:g}–{t1:g} s; masses, friction, geometry and settings "
        f"from the scenario {_code_path(sc.path)} ({md_text(sc.name)})")


def _provenance(v: Validation) -> list[str]:
    items = [f"{name} {ver}" for name, ver in versions().items()]
    out = ["versions: " + md_text(", ".join(items)), f"seed: {md_text(v.seed)}"]
    for key, entry in inputs(v).items():
        if entry is not None:
            out.append(f"{key}: {md_code(entry['path'])}, sha256 {md_code(entry['sha256'])}")
    return out


def reproduce_command(v: Validation) -> str:
    """A ``berth validate`` command that makes this report again (each word quoted for a POSIX
    shell where it needs it: a file name can hold any character)."""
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
    return " ".join(shlex.quote(p) for p in parts)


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
            out.append(_files_line(b.table))
        else:
            out.append(f"!{md_link(b.figure.heading, b.figure.name)}\n\n*{b.figure.caption}*")
    return "\n\n".join(out) + "\n"


def _files_line(table: Table) -> str:
    """The links to a table's CSV and LaTeX files (report.md), and what a ``'`` before a CSV
    cell means when the table has one."""
    name = table.name
    line = (f"Files: {md_link(md_text(name + '.csv'), name + '.csv')}, "
            f"{md_link(md_text(name + '.tex'), name + '.tex')}")
    return line + (f". {CSV_NOTE}" if table.csv_neutralised() else "")


CSS = """
body { font-family: system-ui, -apple-system, "Segoe UI", Roboto, sans-serif; line-height: 1.5;
       color: #1b1b1b; max-width: 1180px; margin: 2em auto; padding: 0 1em; }
h1 { border-bottom: 2px solid #1f4e79; padding-bottom: .2em; }
h2 { border-bottom: 1px solid #ccc; padding-bottom: .15em; margin-top: 2em; }
code { background: #f3f3f3; padding: 0 .25em; border-radius: 3px; font-size: 90%; }
.scroll { overflow-x: auto; max-width: 100%; }
table { border-collapse: collapse; margin: 1em 0 .3em; font-size: 88%; }
caption { caption-side: top; text-align: left; font-weight: 600; padding-bottom: .4em; }
th, td { padding: .25em .7em; border-bottom: 1px solid #ddd; }
th.num { white-space: normal; }  /* a long header wraps; its numbers do not */
td.txt { min-width: 7em; }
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
           f"<title>{html_text(title)}</title>", f"<style>{CSS}</style>", "</head>", "<body>"]
    for b in blocks:
        if isinstance(b, Heading):
            out.append(f'<h{b.level} id="{html_text(slug(b.text))}">{md_html(b.text)}'
                       f"</h{b.level}>")
        elif isinstance(b, Para):
            out.append(f"<p>{md_html(b.text)}</p>")
        elif isinstance(b, Items):
            out.append("<ul>" + "".join(f"<li>{md_html(i)}</li>" for i in b.items) + "</ul>")
        elif isinstance(b, TableBlock):
            note = (f'<p class="notes">{html_text(CSV_NOTE)}</p>'
                    if b.table.csv_neutralised() else "")
            out.append(f'<div class="scroll">{b.table.html()}{note}</div>')
        else:
            data = base64.b64encode((folder / b.figure.name).read_bytes()).decode("ascii")
            out.append(
                f'<figure><img src="data:image/png;base64,{data}" '
                f'alt="{html_text(md_plain(b.figure.heading))}">'
                f"<figcaption>{md_html(b.figure.caption)}</figcaption></figure>"
            )
    out += ["</body>", "</html>"]
    return "\n".join(out) + "\n"


# --------------------------------------------------------------------------------------------
# writing
# --------------------------------------------------------------------------------------------
def console(v: Validation) -> str:
    """What the command prints on stdout without ``--json``: the R² tables and Table 7."""
    parts = [f"## {_title(v)[0]}", "", f"scenario: {_code_path(v.scenario.path)}; parameters: "
             f"{_parameter_source(v)}", ""]
    for t in tables(v):
        if t.name.startswith("parameters"):
            continue
        parts.append(t.markdown())
    return "\n".join(parts)


def build(v: Validation, folder: Path) -> list[str]:
    """Write every file of the report into ``folder`` (an empty, temporary one)."""
    from berthcli.io.atomic import write_text

    figs = write_figures(v, folder)
    for t in tables(v):
        write_text(folder / f"{t.name}.csv", t.csv())
        label = latex_label(f"tab:{v.scenario.name}:{t.name}".replace("_", "-"))
        write_text(folder / f"{t.name}.tex", t.latex(label))
    blocks = document(v, figs)
    write_text(folder / "report.md", markdown(blocks))
    write_text(folder / "report.html",
               html_document(blocks, folder, f"berth validate: {md_plain(_title(v)[0])}"))
    write_text(folder / "summary.json",
               json.dumps(summary(v), indent=2, allow_nan=False) + "\n")
    return sorted(p.name for p in folder.iterdir())


def write_reports(validations: Sequence[Validation], target: Path, every: bool) -> list[Path]:
    """Write the report(s) into ``target``, all or nothing (built in a temporary sibling and
    swapped in; a folder berth did not write is refused, files a user added are kept).

    ``every``: one subfolder per scenario, named after it, and a README.md linking them;
    otherwise the one report fills ``target``. Returns the report folders written.
    """
    from berthcli.io.atomic import owned_dir, write_manifest
    from berthcli.io.targets import safe_name

    target = Path(target)
    with owned_dir(target, "--out") as tmp:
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
    from berthcli.io.targets import safe_name

    if report_dir is not None:
        return report_dir
    if every:
        return DEFAULT_ROOT
    (v,) = cases
    own = is_own_trace(v.scenario, v.reference)
    name = v.scenario.name if own else Path(v.reference.path).stem  # type: ignore[arg-type]
    return DEFAULT_ROOT / safe_name(name)


def index_markdown(validations: Sequence[Validation], folders: Sequence[str]) -> str:
    """reports/README.md: one line per scenario, model and clamp force source, linking its
    report (in subfolder ``folders``): the paper's mean r at 25 ms in-sample and on each
    hold-out, and over the long trace the mean r and the worst deformation channel."""
    labels = list(dict.fromkeys(_kind(t) for v in validations for t in v.holdouts))
    lines = ["# Validation reports", "",
             "Made by `berth validate --report` on the bundled scenarios: each model with its "
             "shipped calibrated parameters against the scenario's own multibody trace, "
             "against the other scenario's trace (hold-out, not blind: modelling "
             "and calibration choices were made looking at it) and against the blind case "
             "(generated after every choice, never used to make one); each with the clamp forces "
             "trace-driven (the paper's arrangement: the reference's own penetrations) and "
             "free-running (the jaws as hinged bodies: nothing read from the trace after t0). "
             "A cell says in-sample where the parameters were calibrated on that trace (their "
             "record lists it by sha256).",
             "", "Mean R² of the absolute positions (the paper's mean r) over 25 ms, and over "
             "the 0.5 s long trace with its worst deformation NRMSE (arm deflection, grasp "
             "motion; RMS error / range):", "",
             "| scenario | model | clamp forces | own trace | " + " | ".join(labels)
             + " | own trace 0.5 s | worst NRMSE 0.5 s |",
             "| --- | --- | --- | ---: | " + " | ".join("---:" for _ in labels) + " | ---: | --- |"]
    for v, rel in zip(validations, folders, strict=True):
        first = True
        for res, e in _rows(v):
            if e.index != 0:
                continue
            cells = dict.fromkeys(labels, "—")
            for i, trace in enumerate(v.holdouts, start=1):
                other = res.evaluation(i, e.penetration)
                if other is not None and other.short is not None:
                    cells[_kind(trace)] = (f"{R2(other.short.mean_displacement)} "
                                           f"({md_cell(md_text(_stem(trace)))}"
                                           f"{_in_sample(other)})")
            longest = e.longest
            worst, channel = longest.worst_deformation if longest else (None, "")
            lines.append(" | ".join([
                f"| {md_cell(md_link(md_text(v.scenario.name), rel + '/report.md'))}" if first
                else "|", md_cell(md_text(res.model.label)), SOURCE_LABEL[e.penetration],
                (f"{R2(e.short.mean_displacement)}{_in_sample(e, ' (', ')')}" if e.short
                 else "—"), *cells.values(),
                R2(longest.mean_displacement) if longest else "—",
                f"{fixed(3)(worst)} ({channel})" if worst is not None else "—"]) + " |")
            first = False
    lines += ["", f"The paper's mean r of displacements is {PAPER_TABLE7['ode23t'][1]:.4f} "
              "(Table 7, its Simscape trace of the 1 mm/s case).", ""]
    return "\n".join(lines)


def _in_sample(e: Evaluation, before: str = ", ", after: str = "") -> str:
    return f"{before}in-sample{after}" if e.kind == "in-sample" else ""


def _kind(trace: Trace) -> str:
    return "blind hold-out" if is_blind_trace(trace) else "hold-out"


__all__ = ["build", "console", "plain", "summary", "tables", "write_reports"]
