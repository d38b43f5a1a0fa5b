"""The figures of ``berth validate --report`` (paper Figs. 4-13 and beyond: velocities,
deformation, residuals, hold-outs, convergence; docs/validation.md)."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from berthcli.fit.scores import SHORT, Scores
from berthcli.io.columns import BODIES
from berthcli.io.traces import Trace
from berthcli.report.escape import (
    md_code,
    md_text,
)
from berthcli.report.validation_labels import (
    BODY_NAMES,
    PAPER_FIGURES,
    SOURCE_LABEL,
    code_path,
    holdout_label,
)
from berthcli.validate import (
    Evaluation,
    ModelResult,
    Validation,
)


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
                f"{code_path(long_ref.path)}: the multibody reference (solid blue) and {what}, "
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
                         float(polished) if isinstance(polished, int | float) else None,
                         width=figures.WIDTH * figures.DPI / 120)  # saved at 120 dpi
        made.append(FigureFile(
            "convergence.png", "PSO convergence of the calibration",
            f"Best and mean personal-best cost per iteration, from {code_path(v.history_path)}, "
            "and the cost after the least-squares polish.",
        ))  # fmt: skip
    return made


def _long_reference(v: Validation) -> Trace:
    """The in-sample trace's long version the horizons were scored on (the trace itself when
    it has none)."""
    return v.longs[0]
