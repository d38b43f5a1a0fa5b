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

import json
import os
import shlex
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from berthcli.fit.metrics import DEFORMATION_NAMES
from berthcli.io.columns import AXES, BODIES
from berthcli.io.traces import Trace
from berthcli.models.params import CENTRE
from berthcli.report.document import (
    Block,
    FigureBlock,
    Heading,
    Items,
    Para,
    TableBlock,
    html_document,
    markdown,
    slug,
)
from berthcli.report.escape import (
    latex_label,
    md_cell,
    md_code,
    md_link,
    md_plain,
    md_text,
)
from berthcli.report.tables import Column, Table, fixed, plain, significant, times
from berthcli.report.validation_figures import FigureFile, write_figures
from berthcli.report.validation_json import inputs, machine, summary, versions
from berthcli.report.validation_labels import (
    R2,
    SOURCE_LABEL,
    SOURCE_NOTE,
    code_path,
    eval_rows,
    file_key,
    holdout_kind,
    holdout_label,
    in_sample,
    none_if_nan,
    shown_path,
    trace_label,
    trace_note,
    trace_stem,
)
from berthcli.validate import (
    PAPER_TABLE7,
    PAPER_TABLE7_LABEL,
    PAPER_TABLE7_SIM_S,
    Evaluation,
    ModelResult,
    Validation,
    is_own_trace,
)


# --------------------------------------------------------------------------------------------
# tables
# --------------------------------------------------------------------------------------------
def scores_table(v: Validation, name: str, caption: str, pairs: list[tuple[str, Evaluation]],
                 notes: list[str]) -> Table:
    """One row per (label, evaluation): its clamp forces and trace, the paper's mean r at 25 ms
    and over the long horizon, and the worst deformation channel there."""
    horizon = max((max(e.horizons) for _, e in pairs if e.horizons), default=None)
    rows = []
    for label, e in pairs:
        longest = e.horizons.get(horizon) if horizon is not None else None
        worst, channel = longest.worst_deformation if longest else (None, "")
        short = e.short.mean_displacement if e.short else None
        rows.append([label, SOURCE_LABEL[e.penetration], trace_label(v, e), short,
                     longest.mean_displacement if longest else None, worst, channel])
    h = f" {horizon:g} s" if horizon else " (long)"
    return Table(
        name, caption,
        [Column("model"), Column("clamp forces"), Column("trace"),
         Column("mean R² 25 ms", R2, "r"), Column(f"mean R²{h}", R2, "r"),
         Column(f"worst deformation NRMSE{h}", fixed(3), "r"), Column("channel")], rows, notes)


def headline_table(v: Validation) -> Table:
    """The headline: every model, source and trace (:func:`scores_table`)."""
    return scores_table(
        v, "headline", "Headline: mean R² of the absolute positions (the paper's r) and the "
        "worst deformation channel", [(res.model.label, e) for res, e in eval_rows(v)],
        [trace_note(v), SOURCE_NOTE,
         "Deformation: arm deflection q3 − q1 and grasp motion q2 − q3 per axis; NRMSE = RMS "
         "error / range of the reference, over the channels whose range is at least 1 µm."])


def glance_table(v: Validation) -> Table | None:
    """The report's first screen: the recommended model, the free-running stand-in (the last
    model calibrated free-running: what a rig runs), against the paper's eq. (7), each with its
    own clamp forces on every trace (:func:`headline_table` has every model and source)."""
    paper = next((r for r in v.results if r.model.key == "paper"), None)
    stand_in = next((r for r in reversed(v.results) if r.model.penetration == "model"), None)
    chosen = [(r, tag) for r, tag in ((stand_in, "recommended: "), (paper, "")) if r is not None]
    if not chosen:
        return None
    return scores_table(
        v, "glance", "At a glance: the recommended model against the paper's eq. (7), mean R² "
        "of the absolute positions", [(tag + r.model.label, e) for r, tag in chosen
                                      for e in r.own()],
        ["Recommended: the free-running stand-in, the model a rig runs (nothing read from the "
         "reference after its first sample); every model and clamp force source is in the "
         "headline table below. A blind hold-out is a case no choice has seen."])


def r2_table(v: Validation, quantity: str) -> Table:
    """R² per body and axis of ``quantity`` ("positions": the paper's r, or "velocities") at
    the reference's window, one row per model and trace (each model with its own source)."""
    rows = []
    for res, e in eval_rows(v, sources=False):
        values = getattr(e.scores, quantity)
        mean = e.scores.mean_displacement if quantity == "positions" else e.scores.mean_velocity
        rows.append([res.model.label, trace_label(v, e)] + [none_if_nan(x) for x in values]
                    + [mean])
    what = "positions (the paper's r)" if quantity == "positions" else "velocities"
    channels = [Column(f"{BODY_SHORT[b]} {a}", R2, "r") for b in BODIES for a in AXES]
    return Table(
        f"r2_{quantity}", f"R² of the {what}, LPM against the multibody reference",
        [Column("model"), Column("trace")] + channels + [Column("mean", R2, "r")], rows,
        [trace_note(v), "Each model with the clamp forces it was calibrated with. R² = 1 − "
         "RSS/TSS on the reference's time grid; — where the reference channel has no variance "
         "(R² undefined). ch = chaser, tg = target, ee = end-effector."])


BODY_SHORT = {"chaser": "ch", "target": "tg", "ee": "ee"}


def force_table(v: Validation) -> Table:
    """R² of each clamp's normal force (paper Figs. 7-8, 12-13) and of X_n, both sources."""
    rows = [[res.model.label, SOURCE_LABEL[e.penetration], trace_label(v, e),
             none_if_nan(e.scores.forces[0]), none_if_nan(e.scores.forces[1]),
             none_if_nan(e.scores.x_n)]
            for res, e in eval_rows(v)]
    return Table(
        "r2_forces", "R² of the normal forces and the net clamp force X_n = F_sx − F_dx",
        [Column("model"), Column("clamp forces"), Column("trace"), Column("sx (left)", R2, "r"),
         Column("dx (right)", R2, "r"), Column("X_n", R2, "r")], rows,
        [trace_note(v), "Trace-driven, the force is k·δ + c·δ̇ on the reference's own "
         "penetrations, so its R² measures the contact law of Table 5, not the motion; "
         "free-running, it is the model's prediction."])


def horizons_table(v: Validation) -> Table:
    """Mean R² of the absolute positions and the worst deformation NRMSE over each horizon."""
    horizons = sorted({h for _, e in eval_rows(v) for h in e.horizons})
    rows = []
    for res, e in eval_rows(v):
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
        [trace_note(v) + "; " + _long_note(v), SOURCE_NOTE])


def _long_note(v: Validation) -> str:
    """Which trace each horizon was scored on: the trace itself, or its long version."""
    names = [f"{code_path(trace.path)} on {code_path(long.path)}"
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
    for res, e in eval_rows(v):
        if not e.horizons:
            continue
        horizon = max(e.horizons)
        d = e.horizons[horizon].deformation
        cells = [none_if_nan(float(x)) if scored else f"({float(x):.3f})"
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
    source = (code_path(res.model.source) if res.model.source is not None
              else f"the [arm] and [contact] of {code_path(v.scenario.path)}")
    name = "parameters" if len(v.results) == 1 else f"parameters_{file_key(res.model.key)}"
    return Table(name, f"Parameters of the LPM {res.model.label}",
                 [Column("parameter"), Column("value", significant(6), "r"), Column("unit"),
                  Column("note")], rows, [f"from {source}"])


def solver_table(v: Validation) -> Table:
    """Table 7: wall time of each solver over the repeats, real-time ratio, mean R², and the
    paper's own figures beside."""
    several = len(v.results) > 1
    columns = ([Column("model")] if several else []) + [
        Column("solver"), Column("method"),
        Column("wall mean [ms]", significant(4), "r", "mean [ms]"),
        Column("wall min [ms]", significant(4), "r", "min [ms]"),
        Column("wall max [ms]", significant(4), "r", "max [ms]"),
        Column("simulated [s]", significant(4), "r", "sim [s]"),
        Column("real-time ratio (wall/sim)", significant(3), "r", "wall/sim"),
        Column("× faster than real time", times, "r", "× real time"),
        Column("mean R² displacements", R2, "r", "mean R²"),
        Column("paper (MATLAB, i7): wall [ms]", significant(4), "r", "paper [ms]"),
        Column("paper (MATLAB, i7): mean r", R2, "r", "paper r"),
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
        f"{code_path(v.reference.path)}.",
        "Real-time ratio = wall time / simulated time (below 1: faster than real time).",
        f"Columns \"paper (MATLAB, i7)\": {PAPER_TABLE7_LABEL}, the 1 mm/s case, "
        f"{PAPER_TABLE7_SIM_S:g} s simulated, mean of 5 runs; MATLAB's solvers, not these (the "
        "paper has no kernel).",
        "The page's headers are short (mean, min, max, sim, wall/sim, × real time, mean R², "
        "paper): the CSV and LaTeX files carry these names in full.",
        "Methods: MATLAB names mapped to their nearest scipy or project equivalents "
        "(docs/models.md); "
        "ode23s runs scipy's Radau (scipy has no Rosenbrock method).",
    ]
    return Table("solvers", "Simulation times for the different solvers (paper Table 7 style)",
                 columns, rows, notes)


def tables(v: Validation) -> list[Table]:
    """Every table of the report, in report order."""
    glance = glance_table(v)
    out = ([glance] if glance else []) + [headline_table(v)]
    out += [parameters_table(v, r) for r in v.results]
    out += [r2_table(v, "positions"), r2_table(v, "velocities"), force_table(v)]
    if any(e.horizons for _, e in eval_rows(v)):
        out += [horizons_table(v), deformation_table(v)]
    return out + [solver_table(v)]


# --------------------------------------------------------------------------------------------
# the document
# --------------------------------------------------------------------------------------------
def _parameter_source(v: Validation) -> str:
    if v.params is None or v.params.path is None:
        return (f"the scenario's own [arm] and [contact] "
                f"({code_path(v.scenario.path)})")
    text = code_path(v.params.path)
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
    return (f"{code_path(trace.path)}, t = {t0:.6g} to {t1:.6g} s, {len(trace)} samples"
            + (f" ({md_text(made)})" if made else ""))


def document(v: Validation, figures: Sequence[FigureFile]) -> list[Block]:
    """The report's content, in order."""
    sc = v.scenario
    all_tables = {t.name: t for t in tables(v)}
    sections: list[tuple[str, list[Block]]] = []
    sections.append(("Headline", [TableBlock(all_tables["headline"])]))
    setting = [
        f"scenario: {code_path(sc.path)}",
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
    if "glance" in all_tables:
        blocks.append(TableBlock(all_tables["glance"]))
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
    return md_text(trace_stem(ref)), (
        f"{code_path(ref.path)}, {t0:g}–{t1:g} s; masses, friction, geometry and settings "
        f"from the scenario {code_path(sc.path)} ({md_text(sc.name)})")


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
        parts.append(shown_path(ref.path))
    if "window" in ref.meta and not (own and _same_window(ref, sc.t0, sc.t1)):
        t0, t1 = ref.span
        parts += ["--window", f"{t0:.10g}:{t1:.10g}"]
    parts += ["--scenario", shown_path(sc.path)]
    if v.params is not None and v.params.path is not None:
        parts += ["--params", shown_path(v.params.path)]
    for trace in v.holdouts:
        if trace.path is not None:
            parts += ["--holdout", shown_path(trace.path)]
    solvers = [t.name for t in v.results[0].timings]
    if solvers != list(SOLVERS):
        parts += ["--solvers", ",".join(solvers)]
    parts += ["--repeats", str(v.repeats), "--report"]
    return " ".join(shlex.quote(p) for p in parts)


def _same_window(trace: Trace, t0: float, t1: float) -> bool:
    lo, hi = trace.span
    step = float(np.min(np.diff(trace.t)))
    return abs(lo - t0) < 1e-6 * step + 1e-12 and abs(hi - t1) < 0.5 * step


# --------------------------------------------------------------------------------------------
# writing
# --------------------------------------------------------------------------------------------
def console(v: Validation) -> str:
    """What the command prints on stdout without ``--json``: the R² tables and Table 7."""
    parts = [f"## {_title(v)[0]}", "", f"scenario: {code_path(v.scenario.path)}; parameters: "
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
    labels = list(dict.fromkeys(holdout_kind(t) for v in validations for t in v.holdouts))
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
        for res, e in eval_rows(v):
            if e.index != 0:
                continue
            cells = dict.fromkeys(labels, "—")
            for i, trace in enumerate(v.holdouts, start=1):
                other = res.evaluation(i, e.penetration)
                if other is not None and other.short is not None:
                    cells[holdout_kind(trace)] = (f"{R2(other.short.mean_displacement)} "
                                           f"({md_cell(md_text(trace_stem(trace)))}"
                                           f"{in_sample(other)})")
            longest = e.longest
            worst, channel = longest.worst_deformation if longest else (None, "")
            lines.append(" | ".join([
                f"| {md_cell(md_link(md_text(v.scenario.name), rel + '/report.md'))}" if first
                else "|", md_cell(md_text(res.model.label)), SOURCE_LABEL[e.penetration],
                (f"{R2(e.short.mean_displacement)}{in_sample(e, ' (', ')')}" if e.short
                 else "—"), *cells.values(),
                R2(longest.mean_displacement) if longest else "—",
                f"{fixed(3)(worst)} ({channel})" if worst is not None else "—"]) + " |")
            first = False
    lines += ["", f"The paper's mean r of displacements is {PAPER_TABLE7['ode23t'][1]:.4f} "
              "(Table 7, its Simscape trace of the 1 mm/s case).", ""]
    return "\n".join(lines)


__all__ = ["build", "console", "plain", "summary", "tables", "write_reports"]
