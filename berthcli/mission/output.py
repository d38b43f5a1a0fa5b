"""Mission outputs: timeline CSV, event log JSON, summary JSON and two figures (paper Section 1).

Everything is built in a temporary folder and swapped in only when complete
(:func:`berthcli.io.atomic.owned_dir`), so a failed run leaves nothing behind. matplotlib is
imported here only, through its Agg canvas (no display, no pyplot state).
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np

from berthcli.io.config import display_path
from berthcli.mission.orbits import HILL_TO_LVLH, convert_frame
from berthcli.mission.records import BODIES, DISTANCE_DEFINITION, PHASES, MissionResult, distances
from berthcli.report.escape import mpl_text

FILES = ("timeline.csv", "events.json", "summary.json", "approach.png", "distance.png")
STATE_KEYS = ("x", "y", "z", "vx", "vy", "vz")
PHASE_COLOURS = {
    "approach": "tab:blue", "arm": "tab:orange", "contact": "tab:red",
    "berthing": "tab:green", "unberthing": "tab:purple", "departure": "tab:brown",
}  # fmt: skip
DISTANCE_FLOOR = 1e-7  # m: distances below are drawn at the floor on the log axis


def _frame_states(x: np.ndarray, frame: str) -> np.ndarray:
    """States (n, 18) from LVLH into the output frame, body by body."""
    if frame == "lvlh":
        return x
    out = np.empty_like(x)
    for i in range(3):
        out[:, 6 * i:6 * i + 6] = convert_frame(x[:, 6 * i:6 * i + 6], "lvlh", frame)
    return out


def _frame_vector(v: np.ndarray, frame: str) -> np.ndarray:
    """A 3-vector from LVLH into the output frame."""
    return np.asarray(v) if frame == "lvlh" else HILL_TO_LVLH.T @ np.asarray(v)


def _state_dict(x: np.ndarray) -> dict[str, list[float]]:
    return {b: [float(v) for v in x[6 * i:6 * i + 6]] for i, b in enumerate(BODIES)}


def timeline_csv(result: MissionResult) -> str:
    """The timeline: t, phase, chaser/target/ee states in the output frame, distance."""
    frame = result.config.orbit.frame
    t, phases, x, d = result.timeline()
    x = _frame_states(x, frame)
    head = ["t", "phase"] + [f"{b}_{k}" for b in BODIES for k in STATE_KEYS] + ["distance"]
    lines = [",".join(head)]
    for i in range(t.size):
        vals = ",".join(f"{v:.15g}" for v in x[i])
        lines.append(f"{t[i]:.15g},{phases[i]},{vals},{d[i]:.15g}")
    return "\n".join(lines) + "\n"


def events_json(result: MissionResult) -> list[dict]:
    """The event log: one entry per switch, with the state carried across it."""
    frame = result.config.orbit.frame
    out = []
    for e in result.events:
        x = _frame_states(e.state[None, :], frame)[0]
        out.append({
            "t": e.t, "phase_from": e.phase_from, "phase_to": e.phase_to, "reason": e.reason,
            "frame": frame, "state": _state_dict(x), "distance": e.distance,
            "momentum": [float(v) for v in _frame_vector(e.momentum, frame)],
        })  # fmt: skip
    return out


def summary(result: MissionResult) -> dict:
    cfg = result.config
    seg_info = {s.phase: _jsonable(s.info) for s in result.segments}
    return {
        "name": cfg.name,
        "config": str(cfg.path),
        "scenario": str(cfg.scenario.path),
        "frame": cfg.orbit.frame,
        "orbit": {"body": cfg.orbit.body.name, "a_m": cfg.orbit.a, "e": cfg.orbit.e,
                  "theta0_rad": cfg.orbit.theta0, "model": cfg.orbit.model,
                  "truth": cfg.orbit.truth, "period_s": cfg.orbit.orbit().period},
        "epsilon_m": cfg.geometry.epsilon,
        "distance_definition": DISTANCE_DEFINITION,
        "masses_kg": list(result.masses),
        "phases": result.realtime(),
        "jit_s": result.jit_s,
        "t_end": float(result.segments[-1].t[-1]),
        "burns": [{"t": b.t, "phase": b.phase, "kind": b.kind, "dv": b.dv.tolist(),
                   "dv_norm": float(np.linalg.norm(b.dv))} for b in result.burns],
        "total_dv": float(sum(np.linalg.norm(b.dv) for b in result.burns)),
        "phase_info": seg_info,
        "neglected_orbital_acceleration": result.neglected,
        "warnings": result.warnings,
    }


def _jsonable(obj):
    if isinstance(obj, dict):
        return {str(k): _jsonable(v) for k, v in obj.items()}
    if isinstance(obj, list | tuple):
        return [_jsonable(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return obj.tolist()
    if isinstance(obj, np.generic):
        return obj.item()
    return obj


# --------------------------------------------------------------------------------------------
# figures
# --------------------------------------------------------------------------------------------
def _plane(frame: str) -> tuple[int, int, str, str, bool]:
    """(horizontal, vertical) state indices, labels and whether to invert the vertical axis."""
    if frame == "lvlh":
        return 0, 2, "x, V-bar (m)", "z, R-bar (m, towards the centre: drawn downwards)", True
    return 1, 0, "y, along-track (m)", "x, radial (m, outwards)", False


def _plot_approach(result: MissionResult, path: Path) -> None:
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    frame = result.config.orbit.frame
    ih, iv, lh, lv, invert = _plane(frame)
    fig = Figure(figsize=(12, 5.2), layout="constrained")
    FigureCanvasAgg(fig)
    axes = fig.subplots(1, 2)
    t, phases, x, _ = result.timeline()
    x = _frame_states(x, frame)
    ph = np.array(phases)
    for ax, zoom in zip(axes, (False, True), strict=True):
        for name in PHASES:
            m = ph == name
            if not np.any(m):
                continue
            colour = PHASE_COLOURS[name]
            ax.plot(x[m, ih], x[m, iv], ".-", ms=2, lw=1.2, color=colour, label=f"chaser, {name}")
            if zoom:
                ax.plot(x[m, 12 + ih], x[m, 12 + iv], "--", lw=0.9, color=colour, alpha=0.8)
        ax.plot(x[:, 6 + ih], x[:, 6 + iv], "k-", lw=1.0)
        ax.plot([0.0], [0.0], "k+", ms=10, label="target (frame origin)")
        for e in result.events:
            xe = _frame_states(e.state[None, :], frame)[0]
            ax.plot(xe[ih], xe[iv], "kx", ms=6)
        ax.set_xlabel(lh)
        ax.set_ylabel(lv)
        ax.grid(True, alpha=0.3)
        if zoom:
            span = 1.5 * max(result.config.geometry.epsilon + 2.5, 6.0)
            ax.set_xlim(-span, 0.4 * span)
            ax.set_ylim(-0.7 * span, 0.7 * span)
            ax.set_aspect("equal", adjustable="box")
            ax.set_title("close range (dashed: end-effector tip; x: phase switches)")
        else:
            ax.set_title(f"{mpl_text(result.config.name)}: trajectory in the {frame.upper()} "
                         "frame")
            ax.legend(fontsize=7, loc="best")
        if invert:
            ax.invert_yaxis()
    fig.savefig(path, dpi=120)


def _plot_distance(result: MissionResult, path: Path) -> None:
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    eps = result.config.geometry.epsilon
    fig = Figure(figsize=(11, 4.8), layout="constrained")
    FigureCanvasAgg(fig)
    ax = fig.subplots()
    for s in result.segments:
        d = np.maximum(distances(s.x, result.config), DISTANCE_FLOOR)
        ax.semilogy(s.t, d, "-", lw=1.4, color=PHASE_COLOURS[s.phase],
                    label=f"{s.phase} ({s.sim_s:.4g} s)")
    ax.axhline(eps, color="k", ls="--", lw=1.0, label=f"eps = {eps:g} m")
    for e in result.events:
        ax.axvline(e.t, color="0.6", lw=0.6, ls=":")
    ax.set_xlabel("time (s)")
    ax.set_ylabel("ee tip - grapple point distance (m)")
    ax.set_title(f"{mpl_text(result.config.name)}: distance against time (values below "
                 f"{DISTANCE_FLOOR:g} m drawn at {DISTANCE_FLOOR:g} m)")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=8, loc="best")
    fig.savefig(path, dpi=120)


# --------------------------------------------------------------------------------------------
# writing
# --------------------------------------------------------------------------------------------
def write_outputs(result: MissionResult, out: Path) -> list[Path]:
    """Write every output into ``out`` atomically; returns the files written."""
    from berthcli.io.atomic import owned_dir

    out = Path(out)
    with owned_dir(out, "--out") as tmp:
        (tmp / "timeline.csv").write_text(timeline_csv(result), encoding="utf-8")
        (tmp / "events.json").write_text(
            json.dumps(events_json(result), indent=2, allow_nan=False) + "\n", encoding="utf-8")
        (tmp / "summary.json").write_text(
            json.dumps(_finite(summary(result)), indent=2, allow_nan=False) + "\n",
            encoding="utf-8")
        _plot_approach(result, tmp / "approach.png")
        _plot_distance(result, tmp / "distance.png")
    return [out / f for f in FILES]


def _finite(obj):
    """inf/nan (e.g. an unmeasurably fast phase's real-time factor) as null in JSON."""
    if isinstance(obj, dict):
        return {k: _finite(v) for k, v in obj.items()}
    if isinstance(obj, list):
        return [_finite(v) for v in obj]
    if isinstance(obj, float) and not math.isfinite(obj):
        return None
    return obj


def realtime_table(result: MissionResult) -> str:
    """The per-phase real-time factors as a small text table."""
    rows = [f"{'phase':<11} {'t_start_s':>12} {'sim_s':>12} {'wall_s':>10} {'realtime_x':>12}"]
    for r in result.realtime():
        rows.append(f"{r['phase']:<11} {r['t_start']:>12.4f} {r['sim_s']:>12.5g} "
                    f"{r['wall_s']:>10.4g} {r['realtime_factor']:>12.4g}")
    total_sim = sum(r["sim_s"] for r in result.realtime())
    total_wall = sum(r["wall_s"] for r in result.realtime())
    rows.append(f"{'total':<11} {'':>12} {total_sim:>12.5g} {total_wall:>10.4g} "
                f"{total_sim / total_wall:>12.4g}")
    contact = next(s for s in result.segments if s.phase == "contact")
    rows.append(f"(contact: the LPM kernel alone ran {contact.info['kernel_realtime_factor']:.4g}x "
                f"real time; JIT compile / cache load {result.jit_s:.3g} s, excluded)")
    rows.append(contact_model_line(result))
    return "\n".join(rows)


def contact_model_line(result: MissionResult) -> str:
    """Which LPM ran the contact phase and from which file, and what berthing ran."""
    info = next(s for s in result.segments if s.phase == "contact").info
    source = (f"the parameter file {info['params']}" if info.get("params") else
              f"the scenario {display_path(result.config.scenario.path)}")
    return (f"contact phase: the {info['model']} LPM of {source}, free-running clamps; "
            "berthing and unberthing: the paper LPM with the arm's set-point")
