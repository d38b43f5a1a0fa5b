"""The cooperative mission run end to end (:mod:`.coop`, :mod:`.coop_berthing`) and its outputs:
timeline CSV, event log, summary and figures, as the single mission writes them (docs/formats.md,
"Cooperative mission").

Everything is built in a temporary folder and swapped in only when complete
(:func:`berthcli.io.atomic.owned_dir`), so a failed run leaves nothing behind.
"""

from __future__ import annotations

import json
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np

from berthcli.mission.coop import (
    CoopEvent,
    CoopResult,
    Track,
    body_indices,
    contact_phases,
    distances,
    fly,
    kinematic_state,
    masses_of,
    momentum,
)
from berthcli.mission.coop_berthing import departure, grapple_from_servicers, handover, move_phase
from berthcli.mission.coop_config import CoopMissionConfig, load_coop_mission
from berthcli.mission.orbits import convert_frame
from berthcli.mission.relative_motion import make_propagator

FILES = ("timeline.csv", "events.json", "summary.json", "approach.png", "distance.png")
PHASES = ("approach", "contact_first", "contact_both", "berthing", "unberthing", "departure")
CLAMPS_NOTE = ("clamps held: each grasp's clamp forces are its servicer's preload held from its "
               "capture (F_pre per clamp, X_n = 0), not free-running jaws")


def body_names(cfg: CoopMissionConfig) -> list[str]:
    """The five bodies in the state's order."""
    names = [f.name for f in cfg.flights]
    return [*(f"servicer_{n}" for n in names), "target", *(f"ee_{n}" for n in names)]


def run_coop_mission(cfg: CoopMissionConfig,
                     log: Callable[[str], None] | None = None) -> CoopResult:
    """Simulate the cooperative mission (:mod:`.coop`'s phases); the relative-motion models'
    eccentricity warnings collected in ``warnings``, once each."""
    import warnings

    from berthcli.mission.relative_motion import EccentricityWarning

    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always", EccentricityWarning)
        result = _run(cfg, log)
    seen = [str(w.message) for w in caught if issubclass(w.category, EccentricityWarning)]
    result.warnings = list(dict.fromkeys(seen)) + result.warnings
    return result


def _run(cfg: CoopMissionConfig, log: Callable[[str], None] | None) -> CoopResult:
    say = log or (lambda _msg: None)
    orbit = cfg.orbit.orbit()
    prop = make_propagator(cfg.orbit.truth, orbit, "lvlh")
    result = CoopResult(cfg, [], [], [], masses_of(cfg), {}, ("", ""))
    notes: list[tuple] = []

    def note(t, servicer, a, b, reason, x=None):
        notes.append((float(t), servicer, a, b, reason, x))
        say(f"t = {t:12.4f} s  {servicer or 'mission'}: {a or 'start'} -> {b or 'end'}")

    start = time.perf_counter()
    tracks = [fly(cfg, f, orbit, prop, result.burns, note) for f in cfg.flights]
    _approach(cfg, tracks, result)
    result.segments[0].wall_s = time.perf_counter() - start
    grasped, result.jit_s = contact_phases(cfg, tracks, result.segments, note)
    result.captures = {tr.flight.name: tr.t_cap for tr in tracks}
    result.order = tuple(sorted(result.captures, key=result.captures.get))
    result.segment("approach").info["legs"] = {
        tr.flight.name: {"eps_t": tr.t_s, "capture_t": tr.t_cap, "arm_s": tr.t_cap - tr.t_s,
                         "re_aimed": tr.flight.name == result.order[1]}
        for tr in tracks}
    stack, y, changes = handover(cfg, grasped)
    t, x = grasped.t, grasped.x
    for phase, lim, goal_of, nxt in (("berthing", cfg.berthing, "berthed", "unberthing"),
                                     ("unberthing", cfg.unberthing, "release", "departure")):
        goals = np.array([getattr(f, goal_of) for f in cfg.flights])
        t, y, x = move_phase(cfg, stack, phase, lim, goals, t, y, grasped.x, result)
        end = (np.round(grapple_from_servicers(cfg, x), 4) + 0.0).tolist()  # no -0.0
        note(t, None, phase, nxt, f"grapple points at {end} m from the servicers (body axes)"
             + ("; clamps open (release)" if phase == "unberthing" else ""))
    result.segment("berthing").info.update(changes)
    departure(cfg, prop, t, x, result, note)
    result.events = [_event(cfg, result, *n) for n in sorted(notes, key=lambda n: n[0])]
    result.warnings = [f"grasp {s['grasp']}: the {s['phase']} demanded {s['peak_demand_N']:.4g} N "
                       f"tangentially, above its static capacity {s['capacity_N']:.4g} N, from "
                       f"t = {s['t']:.6g} s (the reduced model holds it stuck)"
                       for s in result.slips]
    result.neglected = {s.phase: _neglected(cfg, s, result.masses) for s in result.segments
                        if s.phase not in ("approach", "departure")}
    return result


def _neglected(cfg: CoopMissionConfig, seg, masses) -> dict[str, float]:
    """What a contact-side phase leaves out, as the single mission reports it
    (:func:`berthcli.mission.timeline._neglected`): the linearised orbital relative
    accelerations of its bodies (those of the composed LPM in ``contact_first``) along it,
    their centre of mass's (common) and the largest body's relative to it (differential), peak
    (m/s^2) and time integral (m/s)."""
    from berthcli.mission.dynamics import relative_acceleration

    orbit, model = cfg.orbit.orbit(), "hcw" if cfg.orbit.model == "hcw" else "ya"
    names = seg.info.get("servicers", [f.name for f in cfg.flights])
    bodies = body_indices(cfg, tuple(names))  # contact_first: the composed LPM's bodies only
    acc = [relative_acceleration(model, orbit, seg.t, seg.x[:, 6 * b:6 * b + 6])
           for b in bodies]
    m = [masses[b] for b in bodies]
    com = sum(mb * a for mb, a in zip(m, acc, strict=True)) / sum(m)
    common = np.linalg.norm(com, axis=1)
    diff = np.max([np.linalg.norm(a - com, axis=1) for a in acc], axis=0)

    def integral(v: np.ndarray) -> float:
        return float(np.sum(0.5 * (v[1:] + v[:-1]) * np.diff(seg.t)))

    return {"common_max_accel": float(common.max()), "common_dv": integral(common),
            "differential_max_accel": float(diff.max()), "differential_dv": integral(diff)}


def _approach(cfg: CoopMissionConfig, tracks: list[Track], result: CoopResult) -> None:
    """Both flights up to the first capture, on the union of their samples."""
    from berthcli.mission.records import Segment

    t1 = min(tr.t_cap for tr in tracks)
    ts = np.unique(np.concatenate([tr.times(t1, tr.flight.arm.output_dt) for tr in tracks]
                                  + [[t1]]))
    xs = np.array([kinematic_state(tracks, float(t)) for t in ts])
    result.segments.append(Segment("approach", ts, xs, 0.0, {}))


def _event(cfg: CoopMissionConfig, result: CoopResult, t: float, servicer, a, b, reason,
           x) -> CoopEvent:
    """An event with the state at its instant (the first phase's row at that time)."""
    if x is None:
        for s in result.segments:
            hit = np.nonzero(s.t == t)[0]
            if hit.size:
                x = s.x[hit[0]]
                break
        else:  # pragma: no cover - every event time is a row of a phase
            raise AssertionError(f"no row at t = {t}")
    return CoopEvent(t, servicer, a, b, reason, np.array(x), tuple(distances(x, cfg)[0]),
                     momentum(x, result.masses)[0])


# --------------------------------------------------------------------------------------------
# outputs
# --------------------------------------------------------------------------------------------
def timeline(result: CoopResult) -> tuple[np.ndarray, list[str], np.ndarray]:
    """(t, phase per row, states (n, 30)): the phases joined, each switch row once."""
    ts, phases, xs = [], [], []
    segs = result.segments
    for i, s in enumerate(segs):
        stop = s.t.size - 1 if i + 1 < len(segs) else s.t.size
        ts.append(s.t[:stop])
        xs.append(s.x[:stop])
        phases += [s.phase] * stop
    return np.concatenate(ts), phases, np.concatenate(xs)


def _own_phase(result: CoopResult, name: str, t: float, phase: str) -> str:
    """A servicer's own phase at t: approach, arm, contact (from its capture) or the mission's."""
    legs = result.segment("approach").info["legs"][name]
    if t < legs["eps_t"]:
        return "approach"
    if t < legs["capture_t"]:
        return "arm"
    return "contact" if phase.startswith(("approach", "contact")) else phase


def _frame(x: np.ndarray, frame: str) -> np.ndarray:
    if frame == "lvlh":
        return x
    out = np.empty_like(x)
    for b in range(x.shape[1] // 6):
        out[:, 6 * b:6 * b + 6] = convert_frame(x[:, 6 * b:6 * b + 6], "lvlh", frame)
    return out


def timeline_csv(result: CoopResult) -> str:
    cfg = result.config
    t, phases, x = timeline(result)
    d = distances(x, cfg)
    x = _frame(x, cfg.orbit.frame)
    names = [f.name for f in cfg.flights]
    head = (["t", "phase", *(f"phase_{n}" for n in names)]
            + [f"{b}_{k}" for b in body_names(cfg) for k in ("x", "y", "z", "vx", "vy", "vz")]
            + [f"distance_{n}" for n in names])
    lines = [",".join(head)]
    for i in range(t.size):
        own = ",".join(_own_phase(result, n, float(t[i]), phases[i]) for n in names)
        vals = ",".join(f"{v:.15g}" for v in [*x[i], *d[i]])
        lines.append(f"{t[i]:.15g},{phases[i]},{own},{vals}")
    return "\n".join(lines) + "\n"


def events_json(result: CoopResult) -> list[dict]:
    cfg = result.config
    out = []
    for e in result.events:
        x = _frame(e.state[None, :], cfg.orbit.frame)[0]
        out.append({"t": e.t, "servicer": e.servicer, "phase_from": e.phase_from,
                    "phase_to": e.phase_to, "reason": e.reason, "frame": cfg.orbit.frame,
                    "state": {b: x[6 * i:6 * i + 6].tolist()
                              for i, b in enumerate(body_names(cfg))},
                    "distance": dict(zip([f.name for f in cfg.flights], e.distance,
                                         strict=True)),
                    "momentum_lvlh": e.momentum.tolist()})
    return out


def summary(result: CoopResult) -> dict:
    from berthcli.mission.output import _jsonable

    cfg = result.config
    return _jsonable({
        "name": cfg.name, "model": "cooperative", "config": str(cfg.path),
        "scenario": str(cfg.model.path), "frame": cfg.orbit.frame,
        "orbit": {"body": cfg.orbit.body.name, "a_m": cfg.orbit.a, "e": cfg.orbit.e,
                  "model": cfg.orbit.model, "truth": cfg.orbit.truth},
        "epsilon_m": cfg.epsilon, "bodies": body_names(cfg), "masses_kg": list(result.masses),
        "captures": result.captures, "capture_order": list(result.order),
        "clamps": CLAMPS_NOTE,
        "phases": [{"phase": s.phase, "t_start": float(s.t[0]), "t_end": float(s.t[-1]),
                    "sim_s": s.sim_s, "wall_s": s.wall_s} for s in result.segments],
        "phase_info": {s.phase: s.info for s in result.segments},
        "burns": [{"t": b.t, "phase": b.phase, "kind": b.kind, "dv": b.dv.tolist()}
                  for b in result.burns],
        "neglected_orbital_acceleration": result.neglected,
        "slips": result.slips, "jit_s": result.jit_s, "warnings": result.warnings,
        "t_end": float(result.segments[-1].t[-1]),
    })


def _figures(result: CoopResult, folder: Path) -> None:
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    from berthcli.mission.output import PHASE_COLOURS
    from berthcli.report.escape import mpl_text

    cfg = result.config
    colours = {**PHASE_COLOURS, "contact_first": "tab:red", "contact_both": "tab:pink"}
    t, phases, x = timeline(result)
    ph = np.array(phases)
    fig = Figure(figsize=(11, 4.8), layout="constrained")
    FigureCanvasAgg(fig)
    ax = fig.subplots()
    for name in PHASES:
        m = ph == name
        for i, f in enumerate(cfg.flights):
            ax.plot(x[m, 6 * i], x[m, 6 * i + 2], ".-" if i == 0 else "x-", ms=2, lw=1.0,
                    color=colours[name], label=f"{f.name}, {name}" if m.any() else None)
    ax.plot([0.0], [0.0], "k+", ms=10, label="target")
    ax.set_xlabel("x, V-bar (m)")
    ax.set_ylabel("z, R-bar (m, down)")
    ax.invert_yaxis()
    ax.set_title(f"{mpl_text(cfg.name)}: both servicers in the LVLH frame")
    ax.legend(fontsize=6, ncol=2)
    fig.savefig(folder / "approach.png", dpi=110)
    fig = Figure(figsize=(11, 4.8), layout="constrained")
    FigureCanvasAgg(fig)
    ax = fig.subplots()
    d = np.maximum(distances(x, cfg), 1e-7)
    for i, f in enumerate(cfg.flights):
        ax.semilogy(t, d[:, i], lw=1.2, label=f"servicer {f.name}")
    ax.axhline(cfg.epsilon, color="k", ls="--", lw=1.0, label=f"eps = {cfg.epsilon:g} m")
    for e in result.events:
        ax.axvline(e.t, color="0.6", lw=0.6, ls=":")
    ax.set_xlabel("time (s)")
    ax.set_ylabel("ee - grapple point distance (m)")
    ax.legend(fontsize=8)
    fig.savefig(folder / "distance.png", dpi=110)


def write_coop_outputs(result: CoopResult, out: Path) -> list[Path]:
    """Every output into ``out`` atomically; returns the files written."""
    from berthcli.io.atomic import owned_dir
    from berthcli.mission.output import _finite

    with owned_dir(Path(out), "--out") as tmp:
        (tmp / "timeline.csv").write_text(timeline_csv(result), encoding="utf-8")
        (tmp / "events.json").write_text(json.dumps(_finite(events_json(result)), indent=2,
                                                    allow_nan=False) + "\n", encoding="utf-8")
        (tmp / "summary.json").write_text(json.dumps(_finite(summary(result)), indent=2,
                                                     allow_nan=False) + "\n", encoding="utf-8")
        _figures(result, tmp)
    return [Path(out) / f for f in FILES]


def event_table(result: CoopResult) -> str:
    """The event log as text lines (what ``berth mission`` prints)."""
    lines = [f"{'t_s':>12}  {'who':<8} {'from':<14} {'to':<14} reason"]
    for e in result.events:
        lines.append(f"{e.t:12.4f}  {e.servicer or 'mission':<8} {e.phase_from or 'start':<14} "
                     f"{e.phase_to or 'end':<14} {e.reason}")
    lines.append(CLAMPS_NOTE)
    return "\n".join(lines)


def run_and_write_coop(path: Path | str, out: Path | str | None = None,
                       log: Callable[[str], None] | None = None) -> tuple[CoopResult, Path]:
    """Load, run and write a cooperative mission (``berth mission``)."""
    from berthcli.io.atomic import check_owned
    from berthcli.io.targets import safe_name

    cfg = load_coop_mission(path)
    target = Path(out) if out is not None else Path("results") / f"mission_{safe_name(cfg.name)}"
    check_owned("--out", target)
    result = run_coop_mission(cfg, log=log)
    write_coop_outputs(result, target)
    return result, target
