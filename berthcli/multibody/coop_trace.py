"""Cooperative reference traces: columns, checks and files in the N-body trace format
(docs/formats.md, "berth reference generate"; the layout of issue 30 item 2).

Bodies ``servicer_a, servicer_b, target, ee_a, ee_b`` (centres of mass; ``ee_*`` is the whole arm
subtree's), grasps ``a`` and ``b`` with their capture instants in the meta's ``layout``. The
columns are MuJoCo's own sensors: ``framepos``/``framelinvel``, ``subtreecom``/``subtreelinvel``,
and per clamp the contact sensor (normal force, −dist, −normal relative velocity) while the pad
touches its bar; an open pad has no contact, so its ``pen`` is −(the distance sensor), a gap < 0,
and its ``pen_rate`` the central difference of that distance over the integration steps.

Every file is checked before any is written (as :mod:`berthcli.multibody.generate` does): total
linear momentum drift below 1e-6 relative, and per grasp from its capture on both pads loaded at
every step and the fit F = k Δ + c Δ̇ returning the requested k and c within 1 %.
"""

from __future__ import annotations

import sys
from collections.abc import Callable
from pathlib import Path
from typing import Any

import mujoco
import numpy as np

import berthcli
from berthcli.errors import BerthError, ComputationError
from berthcli.io.config import display_path
from berthcli.io.coop_config import SERVICERS, CoopScenario
from berthcli.io.model_spec import DEFAULT_DT, DEFAULT_SAMPLE
from berthcli.io.traces import Trace, sha256_file
from berthcli.multibody.coop import CoopRun, run
from berthcli.multibody.generate import (
    K_TOL,
    LONG_DURATION,
    MOMENTUM_TOL,
    contact_fit,
    sampling,
    slip_summary,
    standard_outputs,
)
from berthcli.multibody.model import CLAMPS

BODIES = ("servicer_a", "servicer_b", "target", "ee_a", "ee_b")
GRASPS = SERVICERS
#: the body of each arm's root and tip, and each grasp's two bodies (the N-body layout)
ARMS = tuple({"name": s, "root": f"servicer_{s}", "tip": f"ee_{s}"} for s in SERVICERS)
PRE_CAPTURE_FORCE = 1e-3  # of the preload: the most a free (unpowered) jaw the bar pushes may carry
MAX_GAP = 5e-4  # m: an open pad may leave its bar face by at most half a millimetre


def clamp_channels(r: CoopRun, g: str, c: str) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(fn, pen, pen_rate) of one clamp at every integration step: the contact sensor's while
    the pad touches, else zero force, the gap from the distance sensor and its rate."""
    found = r.contact(g, c, "found")[:, 0] >= 1
    fn = np.where(found, r.contact(g, c, "force")[:, 0], 0.0)
    gap = r.sensor(f"gap_{g}_{c}")[:, 0]
    rate = -np.gradient(gap, r.sampling.dt) if gap.size > 1 else np.zeros_like(gap)
    pen = np.where(found, -r.contact(g, c, "dist")[:, 0], -gap)
    pen_rate = np.where(found, -r.contact(g, c, "linvel")[:, 0], rate)
    return fn, pen, pen_rate


def trace_data(r: CoopRun, rows: int, t0: float) -> dict[str, np.ndarray]:
    """The N-body columns of the first ``rows`` samples (every ``stride``-th step); the
    trace writes them in its layout's order."""
    idx = np.arange(rows) * r.sampling.stride
    data = {"t": t0 + np.arange(rows) * r.sampling.sample}
    for b in BODIES:
        pos, vel = r.sensor(f"{b}_pos")[idx], r.sensor(f"{b}_vel")[idx]
        for i, a in enumerate("xyz"):
            data[f"{b}_{a}"], data[f"{b}_v{a}"] = pos[:, i], vel[:, i]
    for g in GRASPS:
        for c in CLAMPS:
            fn, pen, rate = clamp_channels(r, g, c)
            data[f"fn_{g}_{c}"], data[f"pen_{g}_{c}"] = fn[idx], pen[idx]
            data[f"pen_rate_{g}_{c}"] = rate[idx]
    return {k: np.ascontiguousarray(v) for k, v in data.items()}


def momentum(r: CoopRun, steps: slice) -> np.ndarray:
    """Σ m u of the five lumped bodies at every step, (n, 3): the whole model's momentum."""
    return sum(r.cm.masses[b] * r.sensor(f"{b}_vel")[steps] for b in BODIES)


def pre_capture(r: CoopRun, g: str, upto: int) -> dict[str, Any]:
    """A grasp's free jaws over steps [0, upto) before its capture: the largest force a pad
    carried (the bar pushing an unpowered jaw open) and its largest gap; refused above
    PRE_CAPTURE_FORCE x preload or MAX_GAP."""
    if upto <= 0:
        return {}
    out = {}
    for c in CLAMPS:
        fn, pen, _ = (x[:upto] for x in clamp_channels(r, g, c))
        out[c] = {"fn_max": float(fn.max()), "gap_max": float(max(0.0, -pen.min())),
                  "touching_fraction": float((fn > 0).mean())}
        if (out[c]["fn_max"] > PRE_CAPTURE_FORCE * r.cm.servicer[g].preload
                or out[c]["gap_max"] > MAX_GAP):
            raise ComputationError(
                f"grasp {g}: before its capture pad {c} carried {out[c]['fn_max']:.3g} N or "
                f"left its bar by {out[c]['gap_max']:.3g} m (bars {PRE_CAPTURE_FORCE:g} x "
                f"preload, {MAX_GAP:g} m): choose gentler relative velocities")
    return {"before_capture": out}


def _grasp_checks(r: CoopRun, g: str, last: int, window: str) -> dict[str, Any]:
    """One grasp's checks over steps [0, last): free jaws before its capture, both pads loaded
    from the first step both are after it, the contact law fitted on the loaded steps."""
    cm, dt = r.cm, r.sampling.dt
    sv, first = cm.servicer[g], r.capture_step(g)
    chans = {c: clamp_channels(r, g, c) for c in CLAMPS}
    loaded = np.all([chans[c][0][:last] > 0 for c in CLAMPS], axis=0)
    loaded[:first] = False
    if not loaded.any():
        raise ComputationError(f"grasp {g}: its pads never both carry force after the capture "
                               f"at {sv.capture:g} s ({window})")
    held = int(np.argmax(loaded))
    lost = ~loaded[held:]
    if lost.any():
        raise ComputationError(f"grasp {g}: a pad lost contact at t = "
                               f"{(held + int(np.argmax(lost))) * dt:.8g} s after t0 ({window})")
    out: dict[str, Any] = {"capture": sv.capture, "both_pads_loaded_from": held * dt,
                           **pre_capture(r, g, first),
                           "contact_fit": {}, "fn_range": {}, "pen_range": {}, "friction": {}}
    for i, c in enumerate(CLAMPS):
        fn, pen, rate = (x[held:last] for x in chans[c])
        fit = contact_fit(fn, pen, rate)
        want_k, want_c = cm.scenario.k[i], cm.scenario.c[i]
        fit.update(k_requested=want_k, c_requested=want_c, k_error=fit["k"] / want_k - 1.0,
                   c_error=fit["c"] / want_c - 1.0)
        if not (abs(fit["k_error"]) < K_TOL and abs(fit["c_error"]) < K_TOL):
            raise ComputationError(f"grasp {g} clamp {c}: fitted k = {fit['k']:.6g} N/m, "
                                   f"c = {fit['c']:.6g} N s/m, more than {100 * K_TOL:g} % off "
                                   f"the requested {want_k:.6g}, {want_c:.6g} ({window})")
        out["contact_fit"][c] = fit
        out["fn_range"][c] = [float(fn.min()), float(fn.max())]
        out["pen_range"][c] = [float(pen.min()), float(pen.max())]
        steps = slice(held, last)
        out["friction"][c] = slip_summary(
            r.contact(g, c, "linvel")[steps, 1:3], r.contact(g, c, "angvel")[steps, 0],
            r.contact(g, c, "force")[steps], dt, cm.scenario.mu, cm.scenario.eps_v)
    return out


def check_window(r: CoopRun, rows: int) -> dict[str, Any]:
    """The generator's checks over the first ``rows`` samples; the figures for the meta.
    Raises :class:`ComputationError` naming the failed check."""
    samp = r.sampling
    last = (rows - 1) * samp.stride + 1
    window = f"0 to {(rows - 1) * samp.sample:.6g} s after t0"
    if not np.all(np.isfinite(r.sensordata[:last])):
        raise ComputationError(f"the simulation produced non-finite values ({window})")
    p = momentum(r, slice(0, last))
    scale = float(np.linalg.norm(p[0])) or float(
        sum(r.cm.masses[b] * np.linalg.norm(r.sensor(f"{b}_vel")[0]) for b in BODIES))
    drift = float(np.max(np.linalg.norm(p - p[0], axis=1))) / scale if scale > 0 else 0.0
    if not drift < MOMENTUM_TOL:
        raise ComputationError(f"total linear momentum drifted by {drift:.3g} (relative) over "
                               f"{window}; the bar is {MOMENTUM_TOL:g}")
    return {
        "momentum_drift_relative": drift,
        "momentum_tolerance": MOMENTUM_TOL,
        "contact_fit_tolerance": K_TOL,
        "pre_capture_force_tolerance": PRE_CAPTURE_FORCE,
        "pre_capture_gap_tolerance": MAX_GAP,
        "grasps": {g: (_grasp_checks(r, g, last, window) if r.capture_step(g) < last
                       else {"capture": r.cm.servicer[g].capture, **pre_capture(r, g, last)})
                   for g in GRASPS},
    }


def layout(scenario: CoopScenario) -> dict[str, Any]:
    """The N-body layout of the meta: bodies, arms, grasps with their capture instants (s, on
    the trace's clock)."""
    captures = {sv.name: scenario.t0 + sv.capture for sv in scenario.servicers}
    return {"bodies": list(BODIES), "arms": [dict(a) for a in ARMS],
            "grasps": [{"name": g, "ee": f"ee_{g}", "target": "target", "capture": captures[g]}
                       for g in GRASPS]}


def trace_meta(r: CoopRun, rows: int, checks: dict[str, Any],
               scenario_sha256: str | None = None) -> dict[str, Any]:
    """Provenance of one cooperative trace: engine, model hashes, scenario, clock, sampling,
    masses, initial velocities, settings per grasp, checks, layout. No times or dates.
    ``scenario_sha256``: the scenario file's, when the caller has it (a campaign's worker may
    not see the file)."""
    cm, sc, samp = r.cm, r.cm.scenario, r.sampling
    velocities = {"target": list(sc.target_velocity)}
    for sv in sc.servicers:
        velocities[f"servicer_{sv.name}"] = list(sv.velocity)
        velocities[f"ee_{sv.name}"] = list(sv.ee_velocity)
    return {
        "generator": "berth reference generate (cooperative)",
        "generator_version": berthcli.__version__,
        "source": "berthcli/multibody/coop.xml",
        "source_sha256": cm.xml_sha256,
        "engine": "MuJoCo",
        "engine_version": mujoco.__version__,
        "model_sha256": {"xml": cm.xml_sha256, "compiled": cm.compiled_sha256()},
        "model_sha256_note": "compiled = sha256 of the binary model (mj_saveModel) after every "
                             "setting below was applied, i.e. the model as run",
        "scenario": {"name": sc.name, "file": sc.path.name, "path": display_path(sc.path),
                     "sha256": scenario_sha256 or sha256_file(sc.path)},
        "layout": layout(sc),
        "column_sources": {
            "servicer_*, target": "framepos / framelinvel of the body's centre of mass, world",
            "ee_*": "subtreecom / subtreelinvel of <s>_upper_arm: the whole arm + gripper + "
                    "jaws of servicer <s>",
            "fn_*, pen_*, pen_rate_*": "the pad-bar contact sensor while the pad touches its "
                                       "bar (force[0], -dist, -linvel[0]); an open pad: fn 0, "
                                       "pen = -(distance sensor), pen_rate = its central "
                                       "difference over the integration steps",
        },
        "clock": "t = scenario t0 + MuJoCo time since the approach velocities were imposed; "
                 "the grasps captured at t0 settled preloaded for 'settle' seconds at rest "
                 "before t0, the others with their jaws unpowered on their bar faces",
        "t0": sc.t0,
        "duration": (rows - 1) * samp.sample,
        "sampling": {"timestep": samp.dt, "sample": samp.sample, "stride": samp.stride,
                     "rows": rows},
        "masses": dict(cm.masses),
        "initial_velocities": velocities,
        "initial_velocity_method": "servicers and target: free-joint linear velocity of the "
                                   "centre of mass, no rotation; per servicer its arm and jaw "
                                   "rates solved from mj_jacSubtreeCom (ee velocity), "
                                   "mj_jacBody (no gripper rotation) and zero pad normal "
                                   "velocity relative to its bar (pads_at_rest)",
        "initial_velocity_residuals": r.initial_residuals,
        "settings": settings(r),
        "friction_model": f"MuJoCo Coulomb friction with ONE coefficient mu = {sc.mu:g} (the "
                          "scenario's mu_d); elliptic cone, condim 4, noslip post-solve",
        "checks": checks,
        "notes": [
            "A cooperative case (the paper's future work): two servicers with their own arms "
            "and grasps on one target; the model is berthcli/multibody/coop.xml (its header lists "
            "both arms).",
            "Positions are absolute in the model's world frame (servicer A's centre of mass at "
            "the origin at the start of the settle).",
        ],
    }


def settings(r: CoopRun) -> dict[str, Any]:
    """The compiled settings as run, per grasp and clamp (plain JSON types)."""
    cm, m = r.cm, r.cm.model
    opt = m.opt
    grasps = {}
    for s, g in cm.grasps.items():
        sv = cm.servicer[s]
        clamps = {}
        for i, c in enumerate(CLAMPS):
            p = g.pairs[c]
            clamps[c] = {
                "pair": f"{s}_clamp_{c}", "geoms": [f"{s}_pad_{c}", f"{s}_bar"],
                "k": cm.scenario.k[i], "c": cm.scenario.c[i], "a_hat": cm.a_hat[(s, c)],
                "solref": [float(v) for v in m.pair_solref[p]],
                "solimp": [float(v) for v in m.pair_solimp[p]],
                "solreffriction": [float(v) for v in m.pair_solreffriction[p]],
                "friction": [float(v) for v in m.pair_friction[p]],
                "condim": int(m.pair_dim[p]), "jaw_lever": g.lever[c],
                "jaw_angle0": cm.theta0[(s, c)], "jaw_torque": cm.torque[(s, c)],
            }
        grasps[s] = {"preload": sv.preload, "capture": sv.capture,
                     "jaws_before_capture": "zero torque, at the angle where each pad touches "
                                            "its bar face" if sv.capture > 0 else None,
                     "clamps": clamps}
    return {
        "timestep": float(opt.timestep),
        "integrator": mujoco.mjtIntegrator(opt.integrator).name.split("_", 1)[1].lower(),
        "cone": mujoco.mjtCone(opt.cone).name.split("_", 1)[1].lower(),
        "solver": mujoco.mjtSolver(opt.solver).name.split("_", 1)[1].lower(),
        "iterations": int(opt.iterations), "tolerance": float(opt.tolerance),
        "noslip_iterations": int(opt.noslip_iterations),
        "noslip_tolerance": float(opt.noslip_tolerance),
        "gravity": [float(v) for v in opt.gravity], "settle": cm.settle, "grasps": grasps,
    }


def generate(
    scenario: CoopScenario, out_dir: Path, duration: float | None = None,
    dt: float = DEFAULT_DT, sample: float = DEFAULT_SAMPLE, log: bool = True,
    progress: Callable[[str], None] | None = None,
) -> list[Path]:
    """Run the cooperative scene and write ``<stem>.csv`` (the window) and ``<stem>_long.csv``
    (0.5 s) from one run, or with ``duration`` one ``<stem>.csv``; every file is checked
    before any is written. Returns the CSV paths."""
    samp = sampling(dt, sample)
    outputs = standard_outputs(scenario.stem, scenario.t1 - scenario.t0, duration, samp)
    total = max((rows - 1) * samp.sample for _, rows in outputs)
    if total > LONG_DURATION * 20:
        raise BerthError(f"--duration: {total:g} s of MuJoCo simulation; at most "
                         f"{LONG_DURATION * 20:g} s for a cooperative run")
    if progress is not None:
        progress(f"{scenario.name}: MuJoCo (cooperative), {total:g} s simulated at "
                 f"dt = {samp.dt:g} s")
    r = run(scenario, total, samp)
    files = [(Path(out_dir) / name, trace_data(r, rows, scenario.t0),
              trace_meta(r, rows, check_window(r, rows))) for name, rows in outputs]
    for path, data, meta in files:
        Trace(data, meta).write(path)  # the layout is the meta's
    if log:
        print(f"berth reference: {scenario.name}: simulated {total:g} s at dt = {samp.dt:g} s "
              f"in {r.wall_s:.3f} s wall (rollout); wrote "
              f"{', '.join(str(p) for p, _, _ in files)}", file=sys.stderr)
    return [p for p, _, _ in files]
