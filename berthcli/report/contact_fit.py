"""Report of ``berth fit-contact`` (docs/validation.md): Table 5 style Markdown, JSON, figure.

Formats a :class:`berthcli.fit.contact.ContactFit`; computes nothing beyond eq. (2)/(10) for the
fitted force curve of the figure.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np

from berthcli.errors import BerthError
from berthcli.fit.contact import CLAMPS, ClampFit, ContactFit

DASH = "—"


def _finite(x: float | None) -> float | None:
    """A float for JSON, or None when undefined (JSON has no NaN)."""
    if x is None or not math.isfinite(x):
        return None
    return float(x)


def _g(x: float | None, digits: int = 6) -> str:
    return DASH if x is None or not math.isfinite(x) else f"{x:.{digits}g}"


def _spread_digits(k: float, iqr: float) -> int:
    """Significant digits that show the spread of k_t: 6, or more when the IQR is tiny relative
    to k (a clean trace gives k_t equal to 7 digits), at most 10."""
    if not (math.isfinite(k) and math.isfinite(iqr)) or iqr <= 0.0 or k == 0.0:
        return 6
    return int(min(10, max(6, math.ceil(math.log10(abs(k) / iqr)) + 2)))


def _r2(x: float | None) -> str:
    return DASH if x is None else f"{x:.6f}"


# --------------------------------------------------------------------------------------------
# Markdown
# --------------------------------------------------------------------------------------------
def markdown_table(fit: ContactFit, trace: str | None = None, alpha_source: str = "",
                   reference: str | None = None) -> str:
    """Table 5 style Markdown: one row per clamp (two with ``--fit-alpha``: ratio, least squares).

    Columns: clamp, k, c, α, mean / IQR / min-max of the per-sample k_t of eq. (12), samples used
    / rejected, and the force-fit R² of kΔ + cΔ̇ against F_n. Notes below the table give the
    rejection reasons, with the least-squares fit how the file's single α is chosen, and
    ``reference`` (a line comparing k with the scenario's, Markdown) when given. ``trace`` and
    ``alpha_source`` are plain text (they hold file names), escaped here.
    """
    from berthcli.report.escape import md_text

    both = fit.fit_alpha
    head = ["clamp"] + (["fit"] if both else []) + [
        "k [N/m]", "c [N s/m]", "α [s]", "k mean [N/m]", "k IQR [N/m]", "k min / max [N/m]",
        "used / rejected", "R² force",
    ]  # fmt: skip
    align = ["---"] + (["---"] if both else []) + ["---:"] * 8
    rows = []
    for clamp in CLAMPS:
        cf = fit.clamps[clamp]
        r = cf.ratio
        d = _spread_digits(r.k, r.k_iqr)
        ratio_row = [
            _g(r.k), _g(r.c, 5), _g(r.alpha, 4), _g(r.k_mean, d), _g(r.k_iqr, 4),
            f"{_g(r.k_min, d)} / {_g(r.k_max, d)}", f"{r.n_used} / {r.n_rejected}",
            _r2(r.r2_force),
        ]  # fmt: skip
        if not both:
            rows.append([clamp, *ratio_row])
            continue
        q = cf.lsq
        assert q is not None
        rows.append([clamp, "ratio, eq. (12)", *ratio_row])
        rows.append([
            clamp, "least squares, eq. (10)", _g(q.k), _g(q.c, 5), _g(q.alpha, 4), DASH, DASH,
            DASH, f"{q.n_used} / {q.n_rejected}", _r2(q.r2_force),
        ])  # fmt: skip
    lines = []
    title = "Contact stiffness and damping (paper Section 5, eq. 10-12)"
    if trace:
        title += f": {md_text(trace)}"
    lines += [f"**{title}**", ""]
    src = f" ({md_text(alpha_source)})" if alpha_source else ""
    lines.append(
        f"Ratio fit: k = median of k_t = F_n / (Δ + αΔ̇), c = αk, α = {fit.alpha_fixed:.4g} s{src}."
    )
    lines.append("")
    lines.append("| " + " | ".join(head) + " |")
    lines.append("| " + " | ".join(align) + " |")
    lines += ["| " + " | ".join(row) + " |" for row in rows]
    lines.append("")
    lines.append(
        f"Samples used: F_n > {fit.force_floor:g} × the clamp's peak F_n, Δ > 0 and, for the "
        f"ratio fit, |Δ + αΔ̇| > {fit.denominator_floor:g} × its median over those samples."
    )
    lines.append("")
    for clamp in CLAMPS:
        r = fit.clamps[clamp].ratio
        if r.n_rejected:
            lines.append(
                f"- {clamp}: rejected {r.n_below_force} below the force floor "
                f"({r.force_floor:.4g} N), {r.n_no_penetration} with Δ <= 0, "
                f"{r.n_below_denominator} below the denominator floor "
                f"({r.denominator_floor:.3g} m)."
            )
    if lines[-1] != "":
        lines.append("")
    if both:
        lines.append(
            f"Least squares: F_n = kΔ + cΔ̇ over the samples with F_n and Δ above their floors, "
            f"α = c/k implied; the "
            f"parameter file gets its k and c per clamp and alpha = {fit.alpha:.4g} s, the mean "
            "of the two implied α."
        )
    if reference:
        if lines[-1] != "":
            lines.append("")
        lines.append(reference + ".")
    while lines[-1] == "":
        lines.pop()
    return "\n".join(lines) + "\n"


# --------------------------------------------------------------------------------------------
# JSON (docs/cli.md)
# --------------------------------------------------------------------------------------------
def _ratio_dict(cf: ClampFit) -> dict[str, Any]:
    r = cf.ratio
    return {
        "k": r.k,
        "c": r.c,
        "alpha": r.alpha,
        "k_mean": r.k_mean,
        "k_median": r.k,
        "iqr": r.k_iqr,
        "q25": r.k_q25,
        "q75": r.k_q75,
        "min": r.k_min,
        "max": r.k_max,
        "n_used": r.n_used,
        "n_rejected": r.n_rejected,
        "rejected": {
            "force_floor": r.n_below_force,
            "no_penetration": r.n_no_penetration,
            "denominator_floor": r.n_below_denominator,
        },
        "r2_force": _finite(r.r2_force),
    }


def summary(fit: ContactFit, trace: str | None = None) -> dict[str, Any]:
    """The ``--json`` object: ``{"alpha", "sx": {"k", "c", "k_mean", "n_used", "n_rejected",
    "r2_force", …}, "dx": {…}}``.

    Ratio fit: each clamp's keys are the ratio fit's. With ``--fit-alpha``: ``k``, ``c``,
    ``alpha`` (implied), ``n_used``, ``n_rejected``, ``r2_force`` are the least-squares values
    (the ones written to the parameter file), the k_t statistics (``k_mean``, ``iqr``, ``min``,
    ``max``…) stay those of the ratio fit, which also sits beside whole as ``"ratio"``. The
    top-level ``alpha`` is the parameter file's: the fixed α, or the mean implied α.
    """
    out: dict[str, Any] = {
        "trace": trace,
        "method": "least_squares" if fit.fit_alpha else "ratio",
        "alpha": _finite(fit.alpha),
        "alpha_fixed": fit.alpha_fixed,
        "force_floor": fit.force_floor,
        "denominator_floor": fit.denominator_floor,
    }
    for clamp in CLAMPS:
        cf = fit.clamps[clamp]
        ratio = _ratio_dict(cf)
        if cf.lsq is None:
            out[clamp] = ratio
            continue
        q = cf.lsq
        entry = dict(ratio)
        entry.update(
            k=q.k, c=q.c, alpha=_finite(q.alpha), n_used=q.n_used, n_rejected=q.n_rejected,
            rejected={"force_floor": q.n_below_force, "no_penetration": q.n_no_penetration},
            r2_force=_finite(q.r2_force), ratio=ratio,
        )  # fmt: skip
        out[clamp] = entry
    return out


# --------------------------------------------------------------------------------------------
# figure
# --------------------------------------------------------------------------------------------
def plot_formats() -> dict[str, str]:
    """File extensions the figure can be written as (matplotlib's Agg canvas)."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    return FigureCanvasAgg(Figure()).get_supported_filetypes()


def plot_format(path: Path) -> str:
    """The format of ``--plot FILE`` from its extension; refuses an unknown one up front."""
    fmt = Path(path).suffix.lstrip(".").lower()
    formats = plot_formats()
    if fmt not in formats:
        raise BerthError(
            f"--plot: {path}: unknown figure format {fmt or '(no extension)'!r}; use one of "
            + ", ".join(sorted(formats))
        )
    return fmt


def _stiffness_unit(spread: float) -> tuple[float, str]:
    """(N/m per unit, unit) that puts a stiffness spread between ~0.5 and 500."""
    for scale, unit in ((1e9, "GN/m"), (1e6, "MN/m"), (1e3, "kN/m")):
        if spread >= 0.5 * scale:
            return scale, unit
    return 1.0, "N/m"


def plot(fit: ContactFit, t: np.ndarray, path: Path, title: str = "") -> None:
    """Per clamp: measured vs fitted normal force over time (top) and the histogram of k_t
    (bottom). Written atomically; format from the extension. Reference solid blue, ratio fit
    dashed red, least squares dotted green (the paper's figure style)."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    from berthcli.io.atomic import replace_with

    fmt = plot_format(path)
    fig = Figure(figsize=(11, 7.5), layout="constrained")
    FigureCanvasAgg(fig)
    axes = fig.subplots(2, len(CLAMPS), squeeze=False)
    t = np.asarray(t, dtype=np.float64)
    for j, clamp in enumerate(CLAMPS):
        cf = fit.clamps[clamp]
        r = cf.ratio
        ax = axes[0, j]
        ax.plot(t, cf.force, "-", color="tab:blue", lw=1.5, label="trace")
        ratio_f = np.maximum(0.0, r.k * cf.pen + r.c * cf.pen_rate)  # eq. (2)
        ax.plot(t, ratio_f, "--", color="tab:red", lw=1.2,
                label=f"ratio fit, R² = {_r2(r.r2_force)}")
        if cf.lsq is not None:
            q = cf.lsq
            lsq_f = np.maximum(0.0, q.k * cf.pen + q.c * cf.pen_rate)
            ax.plot(t, lsq_f, ":", color="tab:green", lw=1.5,
                    label=f"least squares, R² = {_r2(q.r2_force)}")
        ax.set_title(f"clamp {clamp}: normal force")
        ax.set_xlabel("t [s]")
        ax.set_ylabel(rf"$F_{{n,{clamp}}}$ [N]")
        ax.ticklabel_format(axis="y", useOffset=False)
        ax.legend(loc="best", fontsize="small")

        ax = axes[1, j]
        k_t = r.k_samples
        lo, hi = r.k_q25 - 3.0 * r.k_iqr, r.k_q75 + 3.0 * r.k_iqr
        inside = (k_t >= lo) & (k_t <= hi) if r.k_iqr > 0 else np.ones(k_t.size, bool)
        # k_t - median, in a unit that reads (the spread is 1e-5 of k: absolute values need
        # an axis offset like "+3.36853e7"), the median in the label
        scale, unit = _stiffness_unit(np.abs(k_t[inside] - r.k).max() if inside.any() else 0.0)
        ax.hist((k_t[inside] - r.k) / scale, bins=40, color="tab:blue", alpha=0.7)
        d = _spread_digits(r.k, r.k_iqr)
        ax.axvline(0.0, color="tab:red", ls="--", label=f"median {_g(r.k, d)} N/m")
        ax.axvline((r.k_mean - r.k) / scale, color="tab:orange", ls="-.",
                   label=f"mean {_g(r.k_mean, d)} N/m")
        if cf.lsq is not None:
            ax.axvline((cf.lsq.k - r.k) / scale, color="tab:green", ls=":",
                       label=f"least squares {_g(cf.lsq.k, d)} N/m")
        ax.ticklabel_format(axis="both", useOffset=False, style="plain")
        outside = int(k_t.size - np.count_nonzero(inside))
        note = f"\n({outside} beyond 3 IQR of the quartiles not shown)" if outside else ""
        ax.set_title(
            rf"clamp {clamp}: $k_t = F_n / (\Delta + \alpha\dot\Delta)$, {r.n_used} samples{note}"
        )
        ax.set_xlabel(rf"$k_{{t,{clamp}}}$ − median [{unit}]   (median {_g(r.k, d)} N/m)")
        ax.set_ylabel("samples")
        ax.legend(loc="best", fontsize="small")
    if title:
        from berthcli.report.escape import mpl_text

        fig.suptitle(mpl_text(title))  # the trace's path
    replace_with(Path(path), lambda tmp: fig.savefig(tmp, format=fmt, dpi=120))
