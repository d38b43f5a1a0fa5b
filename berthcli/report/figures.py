"""Validation figures in the paper's style (Ferrauto et al., Figs. 4-13).

Reference (multibody) solid blue, LPM dashed red (a second model dotted green, ...), x/y/z
panels, labelled axes with units. Each function returns a matplotlib :class:`Figure` on an Agg
canvas (no pyplot global state); :func:`save` writes it.

Readability choices, since the signals are micrometres on metre-sized offsets over 25 ms:

- time is plotted as t - t0 in ms, with t0 (s) in the axis label;
- a position is plotted as its change from t0, p - p(t0), in µm (nm or mm when that reads
  better), with p(t0) in metres in the panel's title: the curves are exactly the absolute
  positions of the paper's figures, without an offset like "1e-5 + 2.9" on the axis;
- forces are in N with no axis offset.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from matplotlib.axes import Axes
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from berthcli.io.columns import AXES, BODIES
from berthcli.io.traces import Trace

DPI = 100
WIDTH = 12.5  # in: 1250 px, the report page's width (report/document.py's CSS)
REFERENCE_STYLE = {"color": "tab:blue", "ls": "-", "lw": 1.8}
MODEL_STYLES = (
    {"color": "tab:red", "ls": "--", "lw": 1.6},
    {"color": "tab:green", "ls": ":", "lw": 1.8},
    {"color": "tab:purple", "ls": "-.", "lw": 1.4},
    {"color": "tab:orange", "ls": "-", "lw": 1.2},
    {"color": "tab:brown", "ls": "--", "lw": 1.2},
)  # one per model of a report (five at most today: no two alike)
BODY_TITLES = {"chaser": "chaser", "target": "target", "ee": "end-effector"}
CLAMP_TITLES = {"sx": "left clamp (sx)", "dx": "right clamp (dx)"}
REFERENCE_LABEL = "multibody (reference)"


@dataclass(frozen=True)
class Curve:
    """One model's trajectory to plot against the reference, with its R² per channel."""

    label: str
    trace: Trace
    r2_positions: np.ndarray | None = None  # (9,)
    r2_forces: np.ndarray | None = None  # (2,), or (3,) with X_n
    r2_velocities: np.ndarray | None = None  # (9,)
    r2_deformation: np.ndarray | None = None  # (6,)


def new_figure(width: float, height: float) -> Figure:
    """A constrained-layout figure on an Agg canvas (no pyplot state), ``width`` x ``height``
    inches at :data:`DPI`."""
    fig = Figure(figsize=(width, height), layout="constrained", dpi=DPI)
    FigureCanvasAgg(fig)
    return fig


def model_style(i: int) -> dict:
    """The line style of the i-th model of a figure."""
    return MODEL_STYLES[i % len(MODEL_STYLES)]


def length_unit(values: np.ndarray) -> tuple[float, str]:
    """(factor, unit) that puts a displacement's largest magnitude between ~0.5 and 500."""
    peak = float(np.max(np.abs(values))) if np.size(values) else 0.0
    if peak >= 0.5e-3:
        return 1e3, "mm"
    if peak >= 0.5e-6 or peak == 0.0:
        return 1e6, "µm"
    return 1e9, "nm"


def _time_ms(trace: Trace, t0: float) -> np.ndarray:
    return (trace.t - t0) * 1e3


def _time_label(t0: float) -> str:
    return f"t − t0 [ms]   (t0 = {t0:.6g} s)"


MARKS_PAD = 14.0  # points between a panel and its title when a row of R² marks sits between


def _r2_marks(ax: Axes, curves: Sequence[Curve], index: int, field: str) -> None:
    """Each model's R² of the panel's channel, in the model's own colour (so a number is never
    ambiguous between models), in a row above the panel's right end; the panel's title moves
    up a line so that a long row cannot run into it."""
    from berthcli.report.tables import fixed

    values = [getattr(c, field) for c in curves]
    if any(v is None for v in values):
        return
    width = 0.62 / ax.get_position().width / ax.figure.get_figwidth()  # one mark, axes units
    n = len(values)
    for i, v in enumerate(values):  # above the panel's right end, left to right in model order
        ax.text(1.0 - (n - 1 - i) * width, 1.01, f"R² {fixed(4)(float(v[index]))}",
                transform=ax.transAxes, ha="right", va="bottom", fontsize="x-small",
                color=model_style(i)["color"])
    ax.set_title(ax.get_title(loc="left"), loc="left", fontsize="medium", pad=MARKS_PAD)


def _legend(fig: Figure, axes: Axes, width_in: float) -> None:
    """One legend for the figure, below the panels (above them it collides with the title),
    in as many columns as its labels fit across the figure (so no entry is cut off)."""
    from berthcli.report.escape import mpl_text

    handles, labels = axes.get_legend_handles_labels()
    labels = [mpl_text(label) for label in labels]  # model labels hold file names
    per_char = 0.075  # inch per character of the legend's font, with the handle's share
    widest = max(len(label) for label in labels) + 6
    ncols = max(1, min(len(labels), int(width_in / (widest * per_char))))
    fig.legend(handles, labels, loc="outside lower center", ncols=ncols, frameon=False)


def _finish_panel(ax: Axes, curves: Sequence[Curve], index: int | None = None,
                  field: str = "") -> None:
    """Each model's R² mark (when ``field`` names one), a light grid, plain y tick labels."""
    if field:
        _r2_marks(ax, curves, index, field)
    ax.grid(True, alpha=0.3)
    ax.ticklabel_format(axis="y", useOffset=False)


def _finish(fig: Figure, axes: np.ndarray, t0: float, title: str) -> Figure:
    """Time label under the bottom row, the title, one legend below the panels."""
    bottom = np.atleast_2d(axes)[-1]  # the panels of the bottom row (or of the one row)
    for ax in bottom:
        ax.set_xlabel(_time_label(t0))
    from berthcli.report.escape import mpl_text

    fig.suptitle(mpl_text(title))  # titles hold scenario and file names
    first = axes.flat[0]
    _legend(fig, first, fig.get_figwidth())
    return fig


def _position_panel(ax: Axes, reference: Trace, curves: Sequence[Curve], channel: int,
                    t0: float, short: bool) -> None:
    """One position channel as p - p(t0) against t - t0, reference and every model."""
    column = reference.positions()[:, channel]
    origin = float(column[0])
    series = [column - origin] + [c.trace.positions()[:, channel] - origin for c in curves]
    factor, unit = length_unit(np.concatenate(series))
    ax.plot(_time_ms(reference, t0), series[0] * factor, label=REFERENCE_LABEL,
            **REFERENCE_STYLE)
    for i, (curve, values) in enumerate(zip(curves, series[1:], strict=True)):
        ax.plot(_time_ms(curve.trace, t0), values * factor, label=f"LPM, {curve.label}",
                **model_style(i))
    axis = AXES[channel % 3]
    body = BODIES[channel // 3]
    ax.set_ylabel(f"{axis} − {axis}(t0) [{unit}]")
    if short:
        ax.set_title(f"{BODY_TITLES[body]}, {axis}", loc="left", fontsize="medium")
    else:
        ax.set_title(f"{axis} axis, {axis}(t0) = {_metres(origin)}", loc="left",
                     fontsize="medium")
    _finish_panel(ax, curves, channel, "r2_positions")


def _metres(value: float) -> str:
    """An absolute position to the micrometre the panels resolve: "2.900000 m", not
    "1.59661e-11 m" for a body that starts at the origin (and no "-0.000000")."""
    return f"{round(value, 6) + 0.0:.6f} m"


def positions(reference: Trace, curves: Sequence[Curve], body: str, title: str) -> Figure:
    """Absolute position of one body, x/y/z columns (paper Figs. 4-6, 9-11), each with the
    residual model − reference below it: curves that lie on each other above are told apart
    there."""
    fig = new_figure(WIDTH, 6.6)
    axes = fig.subplots(2, 3, sharex=True, height_ratios=(2, 1))
    t0 = float(reference.t[0])
    b = BODIES.index(body)
    for a in range(3):
        _position_panel(axes[0, a], reference, curves, 3 * b + a, t0, short=False)
        _residual_panel(axes[1, a], reference, curves, 3 * b + a, t0,
                        f"{AXES[a]}: LPM − multibody", labelled=False)
    return _finish(fig, axes, t0, title)


def _residual_panel(ax: Axes, reference: Trace, curves: Sequence[Curve], channel: int,
                    t0: float, title: str, labelled: bool = True) -> None:
    """Model − reference of one position channel, each model in its own style (``labelled``:
    its lines named for the legend)."""
    errors = [c.trace.positions()[:, channel] - reference.positions()[:, channel]
              for c in curves]
    factor, unit = length_unit(np.concatenate(errors) if errors else np.zeros(1))
    ax.axhline(0.0, color="0.5", lw=0.8)
    for i, (curve, err) in enumerate(zip(curves, errors, strict=True)):
        ax.plot(_time_ms(curve.trace, t0), err * factor, **model_style(i),
                **({"label": f"LPM, {curve.label} − multibody"} if labelled else {}))
    ax.set_ylabel(f"Δ{AXES[channel % 3]} [{unit}]")
    ax.set_title(title, loc="left", fontsize="medium" if labelled else "small")
    _finish_panel(ax, curves)


def velocities(reference: Trace, curves: Sequence[Curve], body: str, title: str) -> Figure:
    """Velocity of one body, x/y/z panels, in mm/s (the paper plots positions only; velocity
    R² is where an LPM often falls short)."""
    fig = new_figure(WIDTH, 4.6)
    axes = fig.subplots(1, 3, sharex=True)
    t0 = float(reference.t[0])
    b = BODIES.index(body)
    for a, ax in enumerate(axes):
        k = 3 * b + a
        ax.plot(_time_ms(reference, t0), reference.velocities()[:, k] * 1e3,
                label=REFERENCE_LABEL, **REFERENCE_STYLE)
        for i, curve in enumerate(curves):
            ax.plot(_time_ms(curve.trace, t0), curve.trace.velocities()[:, k] * 1e3,
                    label=f"LPM, {curve.label}", **model_style(i))
        ax.set_ylabel(f"v{AXES[a]} [mm/s]")
        ax.set_title(f"{AXES[a]} axis", loc="left", fontsize="medium")
        _finish_panel(ax, curves, k, "r2_velocities")
    return _finish(fig, axes, t0, title)


def deformation(reference: Trace, curves: Sequence[Curve], title: str) -> Figure:
    """The deformation coordinates, 2 x 3 panels: arm deflection q3 - q1 (end-effector relative
    to chaser, top) and grasp motion q2 - q3 (target relative to end-effector, bottom), x y z,
    in µm (nm or mm where that reads better)."""
    from berthcli.fit.metrics import deformation as coordinates

    fig = new_figure(WIDTH, 6.4)
    axes = fig.subplots(2, 3, sharex=True)
    t0 = float(reference.t[0])
    ref = coordinates(reference.state_matrix())
    runs = [coordinates(c.trace.state_matrix()) for c in curves]
    for k in range(6):
        ax = axes[k // 3, k % 3]
        factor, unit = length_unit(np.concatenate([ref[:, k]] + [r[:, k] for r in runs]))
        ax.plot(_time_ms(reference, t0), ref[:, k] * factor, label=REFERENCE_LABEL,
                **REFERENCE_STYLE)
        for i, (curve, run) in enumerate(zip(curves, runs, strict=True)):
            ax.plot(_time_ms(curve.trace, t0), run[:, k] * factor, label=f"LPM, {curve.label}",
                    **model_style(i))
        what, symbol = ("arm deflection", "q3 − q1") if k < 3 else ("grasp motion", "q2 − q3")
        ax.set_title(f"{what} {AXES[k % 3]}", loc="left", fontsize="medium")
        ax.set_ylabel(f"{symbol} [{unit}]")
        _finish_panel(ax, curves, k, "r2_deformation")
    return _finish(fig, axes, t0, title)


def positions_grid(reference: Trace, curves: Sequence[Curve], title: str) -> Figure:
    """All three bodies, 3 x 3 panels (rows: chaser, target, end-effector; columns: x y z); used
    for the hold-out trace."""
    fig = new_figure(WIDTH, 8.4)
    axes = fig.subplots(3, 3, sharex=True)
    t0 = float(reference.t[0])
    for b in range(3):
        for a in range(3):
            _position_panel(axes[b, a], reference, curves, 3 * b + a, t0, short=True)
    return _finish(fig, axes, t0, title)


def normal_forces(reference: Trace, curves: Sequence[Curve], title: str) -> Figure:
    """Normal force of the left (sx) and right (dx) clamps (paper Figs. 7-8, 12-13) and the net
    clamp force X_n = F_sx - F_dx."""
    from berthcli.io.columns import CLAMPS

    fig = new_figure(WIDTH, 4.6)
    axes = fig.subplots(1, 3, sharex=True)
    t0 = float(reference.t[0])

    def series(trace: Trace, j: int) -> np.ndarray:
        f = trace.normal_forces()
        return f[:, j] if j < 2 else f[:, 0] - f[:, 1]

    for j, ax in enumerate(axes):
        ax.plot(_time_ms(reference, t0), series(reference, j), label=REFERENCE_LABEL,
                **REFERENCE_STYLE)
        for i, curve in enumerate(curves):
            ax.plot(_time_ms(curve.trace, t0), series(curve.trace, j),
                    label=f"LPM, {curve.label}", **model_style(i))
        if j < 2:
            ax.set_ylabel(rf"$F_{{n,{CLAMPS[j]}}}$ [N]")
            ax.set_title(f"normal force, {CLAMP_TITLES[CLAMPS[j]]}", loc="left",
                         fontsize="medium")
        else:
            ax.set_ylabel(r"$X_n$ [N]")
            ax.set_title("net clamp force X_n = F_sx − F_dx", loc="left", fontsize="medium")
        _finish_panel(ax, curves, j, "r2_forces")
    return _finish(fig, axes, t0, title)


def residuals(reference: Trace, curves: Sequence[Curve], title: str) -> Figure:
    """LPM - reference position per body and axis, 3 x 3 panels: where and when each model
    departs from the multibody run."""
    fig = new_figure(WIDTH, 8.4)
    axes = fig.subplots(3, 3, sharex=True)
    t0 = float(reference.t[0])
    for b in range(3):
        for a in range(3):
            _residual_panel(axes[b, a], reference, curves, 3 * b + a, t0,
                            f"{BODY_TITLES[BODIES[b]]}, {AXES[a]}")
    return _finish(fig, axes, t0, title)


def save(fig: Figure, path: Path) -> None:
    """Write a PNG with a 256-colour palette: a third of the size of matplotlib's RGBA file for
    these line plots, so the self-contained report.html stays small. No timestamp is written, so
    identical figures give identical files."""
    import io

    from PIL import Image

    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=DPI)
    buf.seek(0)
    with Image.open(buf) as image:
        # zlib's default level: optimize=True took 0.1 s a figure for 4 % of its size
        image.convert("RGB").quantize(colors=256).save(path, format="PNG")
