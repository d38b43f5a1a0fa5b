"""The envelope report of ``berth campaign validate --out``: tables, heat maps, worst cases.

Files: ``README.md`` (Markdown), ``report.html`` (the same, figures embedded), one heat map PNG
per model and clamp force source (absolute-position R² and worst deformation NRMSE over the
factors, at the longest horizon the cases cover), ``envelope.csv`` and ``summary.json``. Nothing
records a wall time or a date, so the same campaign and parameters give the same files.
"""

from __future__ import annotations

import base64
import json
from pathlib import Path
from typing import Any

import numpy as np

from berthcli.campaign.coop_envelope import CoopScores
from berthcli.campaign.design import is_direction
from berthcli.campaign.envelope import SOURCE_LABELS, CaseResult, Envelope
from berthcli.report.escape import (
    CSV_NOTE,
    html_text,
    md_code,
    md_html,
    md_link,
    md_text,
    mpl_text,
)
from berthcli.report.tables import Column, Table, fixed, significant
from berthcli.report.validation_json import scores_json

FACTOR_LABELS = {"speed": "speed [mm/s]", "direction": "direction", "ee_rate": "ee rate [mm/s]",
                 "target_rate": "target rate [mm/s]", "preload": "preload [N]",
                 "grasp_offset": "grasp offset [mm]", "friction": "μ",
                 "speed_a": "A speed [mm/s]", "direction_a": "A direction",
                 "speed_b": "B speed [mm/s]", "direction_b": "B direction",
                 "capture_b": "B capture [ms]"}
MILLI = ("speed", "ee_rate", "target_rate", "grasp_offset", "speed_a", "speed_b", "capture_b")


def summary(env: Envelope) -> dict[str, Any]:
    """The ``--json`` object (no wall times: the committed report is deterministic)."""
    def case_json(c: CaseResult) -> dict[str, Any]:
        out: dict[str, Any] = {"case": c.name, "factors": c.factors, "status": c.status}
        if c.error:
            out["error"] = c.error
        models: dict[str, Any] = {}
        for (model, source), s in c.scores.items():
            entry = {"horizons": {f"{h:g}": _scores(x) for h, x in s.horizons.items()}}
            if not s.horizons or s.window.t1 - s.window.t0 > max(s.horizons) + 1e-9:
                entry["window"] = _scores(s.window)  # the whole trace, when longer
            models.setdefault(model, {})[source] = entry
        if models:
            out["models"] = models
        return out

    worst = {}
    for key, _ in env.models:
        for source in env.sources:
            w = env.worst(key, source)
            worst.setdefault(key, {})[source] = {
                "lowest_r2": w["r2"].name if w["r2"] else None,
                "largest_nrmse": w["nrmse"].name if w["nrmse"] else None}
    return {
        "campaign": str(env.folder),
        "scenario": env.scenario.name,
        "params": str(env.params_path) if env.params_path else None,
        "models": {k: label for k, label in env.models},
        "sources": list(env.sources),
        "factors": env.factor_names,
        "cases": [case_json(c) for c in env.cases],
        "worst": worst,
    }


def _scores(x: Any) -> dict[str, Any]:
    """One window's scores as JSON: a cooperative case's figures (CoopScores.json), else
    :func:`berthcli.report.validation_json.scores_json`."""
    return x.json() if isinstance(x, CoopScores) else scores_json(x)


def factor_cell(name: str, value: Any) -> str:
    """A factor as a table cell or a tick label (mm, mm/s, ms; a direction to 2 decimals)."""
    if is_direction(name):
        return "(" + ", ".join(f"{v:.2f}" for v in value) + ")"
    if name in MILLI:
        return f"{value * 1e3:.4g}"
    return f"{value:.4g}"


def _horizon(env: Envelope) -> str:
    hs = sorted({h for c in env.scored for s in c.scores.values() for h in s.horizons})
    return f"{hs[-1] * 1e3:g} ms" if hs else "the case's window"


def envelope_table(env: Envelope, model: str, label: str) -> Table:
    """One row per case: its factors, then per source the absolute R² at 25 ms and at the
    longest horizon and the worst deformation NRMSE (channel) there."""
    columns = [Column("case"), *(Column(FACTOR_LABELS[f], align="r") for f in env.factor_names)]
    two = _horizon(env) != "25 ms"  # the 25 ms window and a longer horizon
    for source in env.sources:
        s = SOURCE_LABELS[source]
        columns += [Column(f"{s}: R² 25 ms", fixed(3), "r"),
                    *([Column(f"{s}: R² {_horizon(env)}", fixed(3), "r")] if two else []),
                    Column(f"{s}: worst NRMSE", significant(3), "r"), Column("channel")]
    rows = []
    for c in env.cases:
        row: list[Any] = [c.name, *(factor_cell(f, c.factors[f]) if f in c.factors else "—"
                                    for f in env.factor_names)]
        for source in env.sources:
            s = c.scores.get((model, source))
            if s is None:
                row += [None] * (3 if two else 2) + [c.error[:60] if c.error else "—"]
                continue
            short = s.horizons.get(0.025, s.window)
            worst, channel = s.longest.worst_deformation
            row += [short.mean_displacement, *([s.longest.mean_displacement] if two else []),
                    worst, channel or "—"]
        rows.append(row)
    notes = [f"R²: the paper's mean R² of absolute positions ({env.positions_note}); NRMSE: "
             f"RMS error / range of the scored deformation channels (range >= 1 µm), at "
             f"{_horizon(env)}.",
             "; ".join({"trace": "trace-driven: clamp penetrations from the multibody trace "
                                 "(as the paper)",
                        "model": "free-running: the jaws' own state, nothing read after the "
                                 "first sample"}[s] for s in env.sources) + "."]
    return Table(f"envelope_{file_key(model)}", f"Envelope: {label}", columns, rows, notes)


def file_key(model: str) -> str:
    """A model's key in a file name (an extended model's key holds the stems of the traces its
    parameter file records)."""
    from berthcli.io.targets import safe_name

    return safe_name(model, "model")


def worst_lines(env: Envelope, model: str) -> list[str]:
    """Markdown bullets naming the worst cases of a model, per source."""
    lines = []
    for source in env.sources:
        w = env.worst(model, source)
        for what, c in (("lowest absolute R²", w["r2"]), ("largest deformation NRMSE",
                                                           w["nrmse"])):
            if c is None:
                continue
            s = c.scores[(model, source)].longest
            worst, channel = s.worst_deformation
            factors = ", ".join(f"{FACTOR_LABELS[f]} {factor_cell(f, v)}"
                                for f, v in c.factors.items())
            lines.append(f"- {SOURCE_LABELS[source]}, {what}: **{md_text(c.name)}** "
                         f"({factors}): R² {s.mean_displacement:.3f}, worst NRMSE {worst:.3g} "
                         f"({channel})")
    failed = [c for c in env.cases if c.status != "ok"]
    lines += [f"- not scored: {md_text(c.name)} (the multibody run failed: {md_text(c.error)})"
              for c in failed]
    return lines


def _grid_axes(env: Envelope) -> tuple[str, list[Any], list[tuple], list[str]]:
    """x: the factor with most levels; y: every combination of the others (in design order)."""
    levels = {f: [] for f in env.factor_names}
    for c in env.cases:
        for f in env.factor_names:
            if f in c.factors and c.factors[f] not in levels[f]:
                levels[f].append(c.factors[f])
    x = max(env.factor_names, key=lambda f: len(levels[f]))
    others = [f for f in env.factor_names if f != x]
    combos: list[tuple] = []
    for c in env.cases:
        key = tuple(c.factors.get(f) for f in others)
        if key not in combos:
            combos.append(key)
    labels = [", ".join(f"{FACTOR_LABELS[f]} {factor_cell(f, v)}" for f, v in
                        zip(others, k, strict=True)) or "all" for k in combos]
    return x, sorted(levels[x]) if not is_direction(x) else levels[x], combos, labels


R2_LIMITS = (0.0, 1.0)  # the heat map's colour scale of R²
NRMSE_LIMITS = (0.01, 3.0)  # and of the deformation NRMSE (log)


def heatmap(env: Envelope, model: str, source: str, label: str):
    """Two panels over the factors: absolute R² and worst deformation NRMSE (longest horizon).
    A grid design is drawn as cells (x: the factor of most levels, y: the other factors'
    combinations); lhs / sobol as points over their first two factors."""
    from matplotlib import colormaps
    from matplotlib.colors import LogNorm, Normalize

    from berthcli.report.figures import WIDTH, new_figure

    fig = new_figure(WIDTH, 4.6)
    axes = fig.subplots(1, 2)

    def values(c: CaseResult) -> tuple[float, float]:
        s = c.scores.get((model, source))
        if s is None:
            return np.nan, np.nan
        worst = s.longest.worst_deformation[0]
        r2 = s.longest.mean_displacement
        return (np.nan if r2 is None else r2), (np.nan if worst is None else worst)

    grid = env.record.get("design") == "grid"
    # absolute colour scales, the same for every envelope: a case at R² 0.35 never looks like
    # one at 0.95; beyond the limits the colour of the end, the bar's arrow says so
    norms = (Normalize(R2_LIMITS[0], R2_LIMITS[1]), LogNorm(*NRMSE_LIMITS))
    colours = (colormaps["viridis"].with_extremes(under="0.25"), colormaps["magma_r"])
    for k, (ax, title) in enumerate(zip(
            axes, (f"mean R² of absolute positions (colour {R2_LIMITS[0]:g} to "
                   f"{R2_LIMITS[1]:g}, below: grey)", f"worst deformation NRMSE (colour "
                   f"{NRMSE_LIMITS[0]:g} to {NRMSE_LIMITS[1]:g}, log)"), strict=True)):
        if grid:
            x, xs, combos, ylabels = _grid_axes(env)
            others = [f for f in env.factor_names if f != x]
            z = np.full((len(combos), len(xs)), np.nan)
            for c in env.cases:
                key = tuple(c.factors.get(f) for f in others)
                z[combos.index(key), xs.index(c.factors[x])] = values(c)[k]
            im = ax.imshow(z, cmap=colours[k], aspect="auto", norm=norms[k])
            for (i, j), v in np.ndenumerate(z):
                r, g, b, _ = im.cmap(im.norm(v)) if np.isfinite(v) else (1, 1, 1, 1)
                dark = 0.299 * r + 0.587 * g + 0.114 * b < 0.5  # white text on dark cells
                ax.text(j, i, "failed" if np.isnan(v) else f"{v:.3g}", ha="center",
                        va="center", fontsize="small", color="white" if dark else "black")
            ax.set_xticks(range(len(xs)), [factor_cell(x, v) for v in xs])
            ax.set_yticks(range(len(combos)), ylabels, fontsize="small")
            ax.set_xlabel(FACTOR_LABELS[x])
        else:
            fx = env.factor_names[0]
            fy = env.factor_names[1] if len(env.factor_names) > 1 else fx
            pts = [(c.factors[fx], c.factors[fy], values(c)[k]) for c in env.scored]
            enc = {f: (lambda v, f=f: v if not is_direction(f) else
                       [list(o) for o in env.record["factors"][f]].index(list(v)))
                   for f in (fx, fy)}
            xs = [enc[fx](p[0]) for p in pts]
            ys = [enc[fy](p[1]) for p in pts]
            im = ax.scatter(xs, ys, c=[p[2] for p in pts], cmap=colours[k], norm=norms[k],
                            s=80)
            ax.set_xlabel(FACTOR_LABELS[fx])
            ax.set_ylabel(FACTOR_LABELS[fy])
        fig.colorbar(im, ax=ax, extend=("min", "both")[k])
        ax.set_title(title, loc="left", fontsize="medium")
    fig.suptitle(f"{mpl_text(label)}, {SOURCE_LABELS[source]}, at {_horizon(env)}")
    return fig


def document(env: Envelope, figures: list[tuple[str, str]]) -> str:
    """README.md of the report (``figures``: file name and plain-text caption)."""
    params = md_code(env.params_path) if env.params_path is not None else "the scenario shipped"
    out = [f"# Envelope report: {md_text(env.record.get('campaign', env.folder))}", "",
           f"Scenario {md_text(env.scenario.name)}; design {md_text(env.record.get('design'))} "
           f"of {len(env.cases)} cases, {env.record.get('duration'):g} s of contact each; "
           f"parameters {params}. Written by `berth campaign validate`.", ""]
    for key, label in env.models:
        table = envelope_table(env, key, label)
        out += [table.markdown(), *([CSV_NOTE, ""] if table.csv_neutralised() else []),
                "", "Worst cases:", "", *worst_lines(env, key), ""]
    for file, caption in figures:
        out += [f"!{md_link(md_text(caption), file)}", "", f"*{md_text(caption)}*", ""]
    return "\n".join(out)


def write_report(env: Envelope, target: Path) -> Path:
    """Write the report folder (swapped in whole; a folder berth did not write is refused)."""
    from berthcli.io.atomic import owned_dir
    from berthcli.report.figures import save

    with owned_dir(Path(target), "--out") as tmp:
        figures = []
        for key, label in env.models:
            for source in env.sources:
                name = f"heatmap_{file_key(key)}_{source}.png"
                save(heatmap(env, key, source, label), tmp / name)
                figures.append((name, f"{label}, {SOURCE_LABELS[source]}: absolute R² and "
                                      "worst deformation NRMSE over the factors"))
        text = document(env, figures)
        (tmp / "README.md").write_text(text, encoding="utf-8")
        body = []
        for key, label in env.models:
            table = envelope_table(env, key, label)
            body.append(table.html())
            if table.csv_neutralised():
                body.append(f"<p>{html_text(CSV_NOTE)}</p>")
            body.append("<ul>" + "".join(f"<li>{md_html(x[2:])}</li>"
                                         for x in worst_lines(env, key)) + "</ul>")
        for file, caption in figures:
            data = base64.b64encode((tmp / file).read_bytes()).decode()
            body.append(f'<figure><img src="data:image/png;base64,{data}" '
                        f'alt="{html_text(caption)}">'
                        f"<figcaption>{html_text(caption)}</figcaption></figure>")
        (tmp / "report.html").write_text(
            "<!doctype html>\n<html><head><meta charset=\"utf-8\"><title>Envelope report</title>"
            "<style>body{font-family:sans-serif;max-width:80em;margin:auto}td.num{text-align:"
            "right}table{border-collapse:collapse}td,th{padding:2px 6px;border-bottom:1px solid"
            " #ddd}img{max-width:100%}</style></head><body>\n<h1>Envelope report</h1>\n"
            + "\n".join(body) + "\n</body></html>\n", encoding="utf-8")
        for key, label in env.models:
            table = envelope_table(env, key, label)
            (tmp / f"{table.name}.csv").write_text(table.csv())
        (tmp / "summary.json").write_text(json.dumps(summary(env), indent=1, allow_nan=False)
                                          + "\n")
    return Path(target)


def console(env: Envelope) -> str:
    """The envelope tables as Markdown, each followed by its worst cases, for the terminal."""
    return "\n".join(envelope_table(env, k, label).markdown() + "\nWorst cases:\n\n"
                     + "".join(line + "\n" for line in worst_lines(env, k))
                     for k, label in env.models)
