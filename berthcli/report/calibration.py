"""Calibration outputs: Table 4/6 style table, JSON summary, parameter file, convergence history.

The parameter file is docs/cli.md's ``[arm]`` and ``[contact]`` plus a ``[calibration]`` section
recording how it was made, which ``validate`` reads to plot the PSO convergence.
"""

from __future__ import annotations

import csv
import io
from pathlib import Path
from typing import Any

import numpy as np

from berthcli.fit.calibrate import Calibration
from berthcli.io.config import Scenario, display_path
from berthcli.io.traces import Trace, sha256_file
from berthcli.versions import versions

BODY_NAMES = ("chaser", "target", "ee")


def r2_by_body(r2: np.ndarray) -> dict[str, dict[str, float | None]]:
    """18 (or 9) channel R² values -> {"chaser": {"x", "y", "z"}, "target": ..., "ee": ...}."""
    out: dict[str, dict[str, float | None]] = {}
    for b, body in enumerate(BODY_NAMES):
        out[body] = {
            axis: (None if np.isnan(r2[3 * b + a]) else float(r2[3 * b + a]))
            for a, axis in enumerate("xyz")
        }
    return out


def fmt_r2(value: float | None) -> str:
    """R² for tables: four decimals, "—" where undefined."""
    return "—" if value is None or not np.isfinite(value) else f"{value:.4f}"


CONTACT_SOURCES = {"params": "from --params", "fitted": "fitted to the traces",
                   "scenario": "the scenario's"}


def markdown_table(cal: Calibration, r2_positions: np.ndarray, title: str) -> str:
    """Table 4/6 of the paper: the six arm parameters, with bound flags, then R² per body.
    ``title`` is Markdown (user text in it escaped by the caller)."""
    from berthcli.report.escape import md_cell, md_text

    space = cal.space
    lower, upper = space.value_bounds()
    stats = cal.statistics
    stderr = stats.stderr if stats is not None else np.full(len(space.names), np.nan)
    init = stats.init if stats is not None else np.full(len(space.names), np.nan)
    lines = [f"### {title}", "", "| parameter | value | ± standard error | init | unit | bounds "
             "| note |", "| --- | ---: | ---: | ---: | --- | --- | --- |"]
    for name, unit, v, se, v0, lo, hi in zip(space.names, space.units, cal.values, stderr, init,
                                             lower, upper, strict=True):
        note = "on a bound: not identified by the data" if name in cal.at_bounds else ""
        if name in space.rebounded:
            note = "bounds from --bounds" + (f"; {note}" if note else "")
        lines.append(f"| {md_cell(md_text(name))} | {v:.5g} | {_stderr(se, v)} | "
                     f"{'—' if np.isnan(v0) else f'{v0:.5g}'} | {md_cell(md_text(unit))} | "
                     f"[{lo:.3g}, {hi:.3g}] | {note} |")
    for p in space.fixed:
        lines.append(f"| {md_cell(md_text(p.name))} | {p.value:.5g} | — | — | "
                     f"{md_cell(md_text(p.unit))} | — | fixed (--fix) |")
    lines += ["", "| R² of positions | x | y | z |", "| --- | ---: | ---: | ---: |"]
    for body, row in r2_by_body(r2_positions).items():
        lines.append(f"| {body} | " + " | ".join(fmt_r2(row[a]) for a in "xyz") + " |")
    contact = CONTACT_SOURCES.get(cal.contact_source, cal.contact_source)
    lines += [
        "",
        f"cost {cal.cost:.6g} (normalise {cal.normalise}, channels {cal.channels}), "
        f"{cal.iterations} iterations, {cal.evaluations} evaluations, {cal.wall_s:.2f} s, "
        f"stopped by {cal.stopped_by}; contact law {contact}; mean R² of positions "
        f"{fmt_r2(_mean(r2_positions))}",
    ]
    if cal.polish is not None and "failed" in cal.polish:
        lines.append(f"least-squares polish FAILED ({cal.polish['failed']}); the PSO result "
                     "is kept")
    elif cal.polish is not None:
        lines.append(
            f"least-squares polish: cost {cal.polish['cost_before']:.6g} -> "
            f"{cal.polish['cost_after']:.6g} ({cal.polish['nfev']} evaluations, counted in "
            "the total)"
        )
    if stats is not None:
        lines.append(statistics_line(stats))
    if cal.restarts:
        lines.append("")
        lines.append(spread_table(cal))
    return "\n".join(lines) + "\n"


def _stderr(se: float, value: float) -> str:
    """± the standard error, and relative to the value unless it exceeds it tenfold."""
    if not np.isfinite(se):
        return "—"
    rel = f" ({100 * se / abs(value):.3g} %)" if se < 10 * abs(value) else ""
    return f"{se:.3g}{rel}"


def statistics_line(stats) -> str:
    """The fit report's numbers (berthcli/fit/statistics.py) in one paragraph."""
    from berthcli.report.escape import md_text

    red = "undefined (fewer effective data than parameters)" if stats.redchi is None else \
        f"{stats.redchi:.4g}"
    text = (f"fit statistics (effective residuals, AR(1) per channel): χ² {stats.chi2:.4g} over "
            f"{stats.n_eff:.1f} effective data points ({stats.ndata} residuals), "
            f"{len(stats.names)} free parameters, ν = {stats.nfree:.1f}, reduced χ² {red}, "
            f"AIC {stats.aic:.2f}, BIC {stats.bic:.2f}")
    if stats.correlations:
        text += "; correlations above 0.9: " + ", ".join(
            f"{md_text(a)}–{md_text(b)} {r:+.3f}" for a, b, r in stats.correlations)
    return text


def spread_table(cal: Calibration) -> str:
    """Each parameter across the independently seeded swarms: an identifiability signal."""
    from berthcli.report.escape import md_cell, md_text

    xs = np.array([r["values"] for r in cal.restarts])
    lines = [f"Spread over {len(cal.restarts)} swarms (seeds {cal.restarts[0]['seed']}-"
             f"{cal.restarts[-1]['seed']}):", "",
             "| parameter | min | max | mean | spread (max-min)/mean |",
             "| --- | ---: | ---: | ---: | ---: |"]
    for i, name in enumerate(cal.space.names):
        col = xs[:, i]
        mean = col.mean()
        rel = (col.max() - col.min()) / abs(mean) if mean != 0 else float("inf")
        lines.append(f"| {md_cell(md_text(name))} | {col.min():.5g} | {col.max():.5g} | "
                     f"{mean:.5g} | {rel:.3g} |")
    return "\n".join(lines)


def summary(
    cal: Calibration, scenario: Scenario, traces: list[Trace], r2_all: list[np.ndarray]
) -> dict[str, Any]:
    """The ``--json`` object (docs/cli.md keys first)."""
    c = scenario.contact
    out: dict[str, Any] = {
        **arm_sections(cal),
        "model": cal.space.model,
        "contact": {"k_sx": c.k_sx, "c_sx": c.c_sx, "k_dx": c.k_dx, "c_dx": c.c_dx,
                    "alpha": c.alpha, "source": cal.contact_source},
        "cost": cal.cost,
        "iterations": cal.iterations,
        "evaluations": cal.evaluations,
        "wall_s": cal.wall_s,
        "stopped_by": cal.stopped_by,
        "at_bounds": list(cal.at_bounds),
        **choices(cal),
        "r2": r2_by_body(r2_all[0][:9]),
        "r2_velocity": r2_by_body(r2_all[0][9:]),
        "mean_r2_position": _mean(r2_all[0][:9]),
        "normalise": cal.normalise,
        "channels": cal.channels,
        "seed": cal.seed,
        "traces": [
            {"path": display_path(t.path), "r2": r2_by_body(r[:9]), "mean_r2_position":
             _mean(r[:9])} for t, r in zip(traces, r2_all, strict=True)
        ],
    }  # fmt: skip
    if cal.polish is not None:
        out["polish"] = cal.polish
    if cal.statistics is not None:
        out["statistics"] = cal.statistics.as_dict()
    if cal.restarts:
        out["restarts"] = cal.restarts
    return out


def _mean(values: np.ndarray) -> float | None:
    ok = ~np.isnan(values)
    return float(values[ok].mean()) if ok.any() else None


def param_sections(
    cal: Calibration, scenario: Scenario, traces: list[Trace], history_name: str
) -> dict[str, dict[str, Any]]:
    """``[arm]``, ``[contact]`` and ``[calibration]`` of the parameter file."""
    c = scenario.contact
    record: dict[str, Any] = {
        "scenario": display_path(scenario.path),
        "traces": [display_path(t.path) for t in traces],
        "trace_sha256": [sha256_file(t.path) for t in traces],
        "contact_source": cal.contact_source,
        "normalise": cal.normalise,
        "channels": cal.channels,
        "seed": cal.seed,
        "cost": cal.cost,
        "iterations": cal.iterations,
        "evaluations": cal.evaluations,
        "stopped_by": cal.stopped_by,
        "at_bounds": list(cal.at_bounds),
        **choices(cal),
        "history": history_name,
    }
    if cal.polish is not None and "failed" in cal.polish:
        record["polish_failed"] = cal.polish["failed"]
    elif cal.polish is not None:
        record["polish_cost_before"] = cal.polish["cost_before"]
        record["polish_cost_after"] = cal.polish["cost_after"]
        if "stages_s" in cal.polish:
            record["stages"] = cal.polish["stages_s"]
    if cal.statistics is not None:
        record["statistics"] = cal.statistics.record()
    record["model"] = cal.space.model
    record["penetration"] = scenario.contact.penetration
    record["versions"] = versions()  # byte-for-byte reproducible with these only
    return {
        **arm_sections(cal),
        "contact": {"k_sx": c.k_sx, "c_sx": c.c_sx, "k_dx": c.k_dx, "c_dx": c.c_dx,
                    "alpha": c.alpha},
        "calibration": record,
    }


def choices(cal: Calibration) -> dict[str, Any]:
    """What the user chose of the search (``--fix``, ``--bounds``), when anything: ``fixed``
    (name: value) and ``bounds`` (name: [lower, upper]), physical units."""
    out: dict[str, Any] = {}
    if cal.space.fixed:
        out["fixed"] = {p.name: p.value for p in cal.space.fixed}
    if cal.space.rebounded:
        out["bounds"] = {p.name: [p.lower, p.upper] for p in cal.space.parameters
                         if p.name in cal.space.rebounded}
    return out


def arm_sections(cal: Calibration) -> dict[str, dict]:
    """``[arm]`` (paper model: k, c) or ``[extended]`` (its arm, and the grasp when it has one),
    as the parameter files group them (:data:`berthcli.models.params.TOML_GROUPS`)."""
    if cal.space.model == "extended":
        return {"extended": cal.extended.sections()}
    return {"arm": cal.parameters.group("arm")}


def history_csv(cal: Calibration) -> str:
    """Convergence history: best and mean personal-best cost per iteration."""
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(["iteration", "best_cost", "mean_pbest_cost"])
    for i, (b, m) in enumerate(zip(cal.history, cal.mean_history, strict=True), start=1):
        w.writerow([i, repr(float(b)), repr(float(m))])
    return buf.getvalue()


def read_history(path: Path | io.StringIO) -> np.ndarray:
    """(iterations, 3) array of a history CSV written by :func:`history_csv`."""
    return np.loadtxt(path, delimiter=",", skiprows=1, ndmin=2)


def plot_convergence(history: np.ndarray, path: Path, title: str,
                     polished: float | None = None, width: float = 6.4) -> None:
    """:func:`convergence_figure` written to ``path`` (atomic), ``width`` inches at 120 dpi."""
    from berthcli.io.atomic import replace_with

    fig = convergence_figure(history, title, polished, width)
    replace_with(Path(path), lambda tmp: fig.savefig(tmp, format=Path(path).suffix[1:] or "png",
                                                     dpi=120))


def convergence_figure(history: np.ndarray, title: str, polished: float | None = None,
                       width: float = 6.4):
    """Best and mean personal-best cost against iteration, log scale (Agg), and the cost after
    the least-squares polish, which often does most of the work, one step after the swarm."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    from berthcli.report.escape import mpl_text

    fig = Figure(figsize=(width, 3.6), layout="constrained")
    FigureCanvasAgg(fig)
    ax = fig.add_subplot()
    ax.semilogy(history[:, 0], history[:, 1], color="tab:blue", label="best")
    ax.semilogy(history[:, 0], history[:, 2], color="tab:red", ls="--", label="mean personal best")
    if polished is not None and np.isfinite(polished) and polished > 0:
        last = history[-1, 0]
        ax.semilogy([last, last + 1], [history[-1, 1], polished], color="tab:green", ls="-",
                    marker="o", ms=4, label=f"after the least-squares polish ({polished:.4g})")
    ax.set_xlabel("iteration")
    ax.set_ylabel("cost")
    ax.set_title(mpl_text(title))  # the title holds a scenario or file name
    ax.grid(True, which="both", alpha=0.3)
    ax.legend()
    return fig


def write_outputs(out: Path, cal: Calibration, scenario: Scenario, traces: list[Trace]) -> None:
    """Parameter file (merged into an existing one), history CSV and convergence plot, as one
    unit: all three are written to temporaries first, then renamed under a journal, the
    parameter file last (it names its history), so a failure leaves none of them changed."""
    from berthcli.io.atomic import atomic_paths
    from berthcli.io.param_files import params_text

    out = Path(out)
    history = out.with_name(out.stem + ".history.csv")
    figure = out.with_name(out.stem + ".convergence.png")
    text = params_text(out, param_sections(cal, scenario, traces, history.name))
    table = history_csv(cal)
    polished = cal.polish.get("cost_after") if cal.polish else None
    fig = convergence_figure(read_history(io.StringIO(table)),
                             f"PSO convergence, {scenario.name}", polished)
    with atomic_paths(out, history, figure, what="--out", updates=out) as (tmp_out, tmp_history,
                                                                          tmp_figure):
        tmp_history.write_text(table, encoding="utf-8")
        fig.savefig(tmp_figure, format="png", dpi=120)
        tmp_out.write_text(text, encoding="utf-8")
