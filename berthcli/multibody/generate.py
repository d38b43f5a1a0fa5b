"""Multibody reference traces from MuJoCo, checked and with provenance (reference_data/README.md).

One run: build the scene for a scenario (:mod:`berthcli.multibody.model`), settle the preloaded
grasp, impose the approach velocities at the first instant of contact, then integrate the whole
trace in C with :func:`mujoco.rollout.rollout` (notes/mujoco.md: its sensor data match a Python
step loop to 1e-17, at 1.2–1.5 s wall per simulated second instead of 2.9 s).

Every column comes from MuJoCo's own sensors, evaluated inside ``mj_step`` at the start of each
step, so all channels of a row belong to the same instant:

- positions / velocities: ``framepos`` / ``framelinvel`` of the chaser's and target's centres of
  mass, and ``subtreecom`` / ``subtreelinvel`` of the arm root, i.e. the centre of mass of the
  whole 14 kg arm + gripper + jaws, so that total linear momentum is exactly
  1500 u_chaser + 500 u_target + 14 u_ee;
- per clamp, a ``contact`` sensor on the pad–bar pair: normal force = ``force[0]`` (what
  ``mj_contactForce`` returns, from ``efc_force``), penetration Δ = −``dist`` (``contact.dist``),
  penetration rate Δ̇ = −``linvel[0]`` (the normal relative velocity, equal to ``efc_vel`` of the
  normal row; positive ``linvel`` separates). Nothing is recomputed.

The trace clock is the paper's: t = scenario t0 + MuJoCo time since the velocities were imposed.
The checks fail loudly with :class:`ComputationError`: both clamps in contact
at every step of the window, total linear momentum drift below 1e-6 relative, and the least-squares
fit of F on (Δ, Δ̇) per clamp returns the requested k within 1 %.

The meta holds no wall time or date, so that regenerating gives byte-identical files.
"""

from __future__ import annotations

import sys
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import mujoco
import numpy as np
from mujoco import rollout

import berthcli
from berthcli.errors import BerthError, ComputationError
from berthcli.io.config import Scenario
from berthcli.io.model_spec import DEFAULT_SAMPLE, SHIPPED, SUBTREE_COM, ReferenceSettings
from berthcli.io.traces import Trace, all_columns, sha256_file
from berthcli.multibody.model import (
    CLAMPS,
    CONTACT_FIELDS,
    DEFAULT_DT,
    DEFAULT_SETTLE,
    BerthingModel,
    ModelSettings,
)

MIN_DT = 1e-7  # s: a finer MuJoCo step only multiplies the work (the default is 1e-5 s)
MAX_ROWS = 1_000_000  # rows of one written trace (~550 MB of CSV)
MAX_DURATION = 100.0  # s simulated (the standard set needs 0.5 s)
LONG_DURATION = 0.5  # s, the long trace of the standard set
MOMENTUM_TOL = 1e-6  # relative drift of total linear momentum
K_TOL = 0.01  # relative error of the fitted contact stiffness
STICK_SPEED_DEFAULT = 1e-5  # m/s, the paper's eps_v, if the scenario gives none
MOMENTUM_ROLES = ("chaser_vel", "target_vel", "arm_vel")  # sensor roles (model.sensor_roles)



@dataclass(frozen=True)
class Sampling:
    """Integration step, output step and trace length (rows), validated."""

    dt: float
    sample: float
    stride: int  # integration steps per written row

    def rows(self, duration: float, option: str = "--duration") -> int:
        n = duration / self.sample
        if not n <= MAX_ROWS:
            raise BerthError(f"{option}: {duration:g} s at --step {self.sample:g} s is {n:.3g} "
                             f"rows; at most {MAX_ROWS:,} are written")
        rows = round(n)
        if duration <= 0 or rows < 1 or abs(n - rows) > 1e-6 * max(1.0, n):
            raise BerthError(
                f"{option}: {duration:g} s must be a positive multiple of --step "
                f"{self.sample:g} s"
            )
        return rows + 1


def sampling(dt: float = DEFAULT_DT, sample: float = DEFAULT_SAMPLE) -> Sampling:
    """Check the integration and output steps (``--step`` / ``--substeps``, or the old ``--dt``
    and ``--sample``; one-line errors naming the option)."""
    if not (np.isfinite(dt) and MIN_DT <= dt <= 1e-4):
        raise BerthError(f"--dt (the integration step, --step / --substeps): must be >= "
                         f"{MIN_DT:g} and <= 1e-4 s (the jaw contact mode), got {dt:g}")
    if not np.isfinite(sample) or sample < dt:
        raise BerthError(f"--step: must be >= the integration step {dt:g} s, got {sample:g}")
    stride = round(sample / dt)
    if abs(stride * dt - sample) > 1e-9 * sample:
        raise BerthError(f"--step: {sample:g} s must be a whole multiple of the integration step "
                         f"{dt:g} s (--step / --substeps, or --dt)")
    return Sampling(dt=dt, sample=sample, stride=stride)


@dataclass
class Run:
    """One integrated run: the sensor rows of every integration step, from t0 on."""

    scenario: Scenario
    bm: BerthingModel
    sampling: Sampling
    sensordata: np.ndarray  # (nstep, nsensordata), row i at MuJoCo time i dt
    initial_residuals: dict[str, float]
    wall_s: float
    reference: ReferenceSettings = ReferenceSettings()

    def sensor(self, role: str) -> np.ndarray:
        """The rows of the sensor of one role (:func:`berthcli.multibody.model.sensor_roles`),
        shape (nstep, dim)."""
        m = self.bm.model
        i = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_SENSOR, self.bm.sensor_names[role])
        if i < 0:
            raise ComputationError(f"{self.bm.where}: no sensor for {role!r}")
        adr, dim = int(m.sensor_adr[i]), int(m.sensor_dim[i])
        return self.sensordata[:, adr:adr + dim]

    def contact(self, clamp: str, field: str) -> np.ndarray:
        """One field (found, force, dist, linvel, angvel) of a clamp's contact sensor."""
        return self.sensor(f"clamp_{clamp}")[:, CONTACT_FIELDS[field]]


def model_settings(scenario: Scenario, dt: float, preload: float, settle: float,
                   grasp_offset: float = 0.0) -> ModelSettings:
    """The model settings a scenario implies: Table 5 contact law per clamp and mu = mu_d."""
    c = scenario.contact
    return ModelSettings(k=(c.k_sx, c.k_dx), c=(c.c_sx, c.c_dx), mu=scenario.friction.mu_d,
                         dt=dt, preload=preload, settle=settle, grasp_offset=grasp_offset)


def run(
    scenario: Scenario,
    duration: float,
    samp: Sampling,
    preload: float | None = None,
    settle: float = DEFAULT_SETTLE,
    grasp_offset: float = 0.0,
    reference: ReferenceSettings | None = None,
) -> Run:
    """Settle the grasp, impose the scenario's velocities and integrate ``duration`` seconds.

    ``reference``: the model and its start (default: the scenario's ``[reference]``, else the
    bundled model); ``preload`` (N per clamp): default the model's."""
    ref = reference or scenario.reference or ReferenceSettings()
    preload = ref.model.preload if preload is None else preload
    bm = BerthingModel(model_settings(scenario, samp.dt, preload, settle, grasp_offset),
                       ref.model)
    bm.check_masses(scenario.masses, str(scenario.path))
    bm.grasp()
    residuals = bm.impose_velocities(*scenario.velocities, w_target=ref.target_w)
    m, d = bm.model, bm.data
    _check_total_momentum(bm)
    spec = mujoco.mjtState.mjSTATE_FULLPHYSICS
    state0 = np.zeros(mujoco.mj_stateSize(m, spec))
    mujoco.mj_getState(m, d, state0, spec)
    nstep = (samp.rows(duration) - 1) * samp.stride + 1  # the last row's sensors need one step
    start = time.perf_counter()
    _, sensordata = rollout.rollout(
        m, d, state0[None], d.ctrl.copy()[None, None], nstep=nstep,
        initial_warmstart=d.qacc_warmstart.copy()[None],
    )
    wall = time.perf_counter() - start
    return Run(scenario, bm, samp, sensordata[0], residuals, wall, ref)


def _check_total_momentum(bm: BerthingModel) -> None:
    """The three lumped bodies carry all the momentum: Σ m u = MuJoCo's whole-model momentum."""
    m, d = bm.model, bm.data
    mujoco.mj_subtreeVel(m, d)
    total = m.body_subtreemass[0] * d.subtree_linvel[0]
    m_chaser, m_target, m_ee = bm.masses
    lumped = (m_chaser * _com_velocity(bm, bm.spec.chaser)
              + m_target * _com_velocity(bm, bm.spec.target)
              + m_ee * d.subtree_linvel[bm.body[bm.spec.ee_root]])
    if np.max(np.abs(total - lumped)) > 1e-12 * max(1e-300, float(np.max(np.abs(total)))):
        raise ComputationError(f"lumped momentum {lumped} differs from the model's {total}")


def _com_velocity(bm: BerthingModel, body: str) -> np.ndarray:
    res = np.zeros(6)
    mujoco.mj_objectVelocity(bm.model, bm.data, mujoco.mjtObj.mjOBJ_BODY, bm.body[body], res, 0)
    return res[3:]


# --------------------------------------------------------------------------------------------
# traces, checks, diagnostics
# --------------------------------------------------------------------------------------------
def trace_data(r: Run, rows: int) -> dict[str, np.ndarray]:
    """Canonical columns of the first ``rows`` samples (every ``stride``-th step)."""
    idx = np.arange(rows) * r.sampling.stride
    data: dict[str, np.ndarray] = {"t": r.scenario.t0 + np.arange(rows) * r.sampling.sample}
    for body in ("chaser", "target", "ee"):
        pos, vel = r.sensor(f"{body}_pos")[idx], r.sensor(f"{body}_vel")[idx]
        for a, axis in enumerate("xyz"):
            data[f"{body}_{axis}"] = pos[:, a]
            data[f"{body}_v{axis}"] = vel[:, a]
    for clamp in CLAMPS:
        data[f"fn_{clamp}"] = r.contact(clamp, "force")[idx, 0]
        data[f"pen_{clamp}"] = -r.contact(clamp, "dist")[idx, 0]
        data[f"pen_rate_{clamp}"] = -r.contact(clamp, "linvel")[idx, 0]
    if r.bm.spec.rates:
        for body in ("chaser", "target", "ee"):
            w = r.sensor(f"{body}_w")[idx]
            for a, axis in enumerate("xyz"):
                data[f"{body}_w{axis}"] = w[:, a]
    return {c: np.ascontiguousarray(data[c]) for c in all_columns(data)}


def momentum(r: Run, steps: slice) -> np.ndarray:
    """Total linear momentum Σ m u of the three lumped bodies at every step, shape (n, 3); the
    end-effector's u is its whole subtree's centre of mass velocity, whatever point the trace
    records."""
    return sum(mass * r.sensor(role)[steps]
               for mass, role in zip(r.bm.masses, MOMENTUM_ROLES, strict=True))


def contact_fit(fn: np.ndarray, pen: np.ndarray, rate: np.ndarray) -> dict[str, float]:
    """Least squares F = k Δ + c Δ̇ (no intercept), with the force R²."""
    design = np.column_stack([pen, rate])
    (k, c), *_ = np.linalg.lstsq(design, fn, rcond=None)
    resid = fn - design @ np.array([k, c])
    tss = float(np.sum((fn - fn.mean()) ** 2))
    r2 = 1.0 - float(np.sum(resid**2)) / tss if tss > 0 else float("nan")
    return {"k": float(k), "c": float(c), "r2_force": r2}


def check_window(r: Run, rows: int) -> dict[str, Any]:
    """The generator's checks over the first ``rows`` samples; returns the figures for the meta.

    Raises :class:`ComputationError` naming the failed check.
    """
    samp, t0 = r.sampling, r.scenario.t0
    steps = slice(0, (rows - 1) * samp.stride + 1)
    window = f"t = {t0:g} to {t0 + (rows - 1) * samp.sample:.6g} s"
    if not np.all(np.isfinite(r.sensordata[steps])):
        raise ComputationError(f"the simulation produced non-finite values ({window})")

    # 1. both clamps in contact at every integration step of the window
    for clamp in CLAMPS:
        found = r.contact(clamp, "found")[steps, 0]
        fn = r.contact(clamp, "force")[steps, 0]
        lost = (found < 1) | (fn <= 0)
        if lost.any():
            i = int(np.argmax(lost))
            raise ComputationError(
                f"clamp {clamp} lost contact at t = {t0 + i * samp.dt:.8g} s ({window})"
            )

    # 2. total linear momentum drift
    p = momentum(r, steps)
    scale = float(np.linalg.norm(p[0]))
    if scale == 0.0:
        scale = float(sum(m * np.linalg.norm(r.sensor(role)[0])
                          for m, role in zip(r.bm.masses, MOMENTUM_ROLES, strict=True)))
    drift = float(np.max(np.linalg.norm(p - p[0], axis=1))) / scale if scale > 0 else 0.0
    if not drift < MOMENTUM_TOL:
        raise ComputationError(
            f"total linear momentum drifted by {drift:.3g} (relative) over {window}; "
            f"the bar is {MOMENTUM_TOL:g}"
        )

    # 3. the contact law returns the requested k
    data = trace_data(r, rows)
    fits, forces, pens, slip = {}, {}, {}, {}
    eps_v = r.scenario.friction.eps_v or STICK_SPEED_DEFAULT
    for i, clamp in enumerate(CLAMPS):
        want = r.bm.settings.k[i]
        fit = contact_fit(data[f"fn_{clamp}"], data[f"pen_{clamp}"], data[f"pen_rate_{clamp}"])
        fit["k_requested"] = want
        fit["c_requested"] = r.bm.settings.c[i]
        fit["k_error"] = fit["k"] / want - 1.0
        fits[clamp] = fit
        if not abs(fit["k_error"]) < K_TOL:
            raise ComputationError(
                f"clamp {clamp}: fitted contact stiffness {fit['k']:.6g} N/m is "
                f"{100 * fit['k_error']:+.3g} % off the requested {want:.6g} N/m ({window})"
            )
        fn = r.contact(clamp, "force")[steps]
        forces[clamp] = [float(fn[:, 0].min()), float(fn[:, 0].max())]
        pen = -r.contact(clamp, "dist")[steps, 0]
        pens[clamp] = [float(pen.min()), float(pen.max())]
        slip[clamp] = slip_summary(r.contact(clamp, "linvel")[steps, 1:3],
                                   r.contact(clamp, "angvel")[steps, 0], fn, samp.dt,
                                   r.bm.settings.mu, eps_v)
    return {
        "both_clamps_in_contact": True,
        "momentum_drift_relative": drift,
        "momentum_tolerance": MOMENTUM_TOL,
        "contact_fit": fits,
        "contact_fit_tolerance": K_TOL,
        "fn_range": forces,
        "pen_range": pens,
        "friction": slip,
    }


def slip_summary(v_t: np.ndarray, spin: np.ndarray, force: np.ndarray, dt: float, mu: float,
                 eps_v: float) -> dict[str, Any]:
    """Stick/slip from the relative motion at the contact, at every integration step.

    Slip means a tangential relative speed |v_t| > eps_v (the paper's threshold). Reports when the
    initial slip ends, how much of the rest slips, the largest spin rate about the clamp normal
    (torsional slip: the pad turning on the bar face) and the largest share of the friction cone
    that the tangential force uses (in MuJoCo's elliptic cone the torsional moment takes the rest).
    """
    speed = np.hypot(v_t[:, 0], v_t[:, 1])
    cone = np.hypot(force[:, 1], force[:, 2]) / (mu * force[:, 0])
    below = np.nonzero(speed <= eps_v)[0]
    if below.size == 0:
        return {"regime": "slip throughout", "stick_speed": eps_v,
                "max_slip_speed": float(speed.max()), "max_spin_rate": float(np.abs(spin).max())}
    first = int(below[0])
    slipping = speed[first:] > eps_v
    if slipping.any():
        regime = "initial slip, then stick with intermittent slip episodes"
    else:
        regime = "initial slip, then stick"
    return {
        "regime": regime,
        "stick_speed": eps_v,
        "initial_slip_duration": first * dt,
        "initial_slip_speed": float(speed[0]),
        "slip_fraction_after": float(slipping.mean()),
        "max_speed_after": float(speed[first:].max()),
        "max_spin_rate_after": float(np.abs(spin[first:]).max()),
        "max_tangential_share_of_cone_after": float(cone[first:].max()),
    }


# --------------------------------------------------------------------------------------------
# files
# --------------------------------------------------------------------------------------------
def file_tag(scenario: Scenario) -> str:
    """``paper_1mms`` -> ``1mms``: the bundled files are mb_1mms.csv and mb_1mms_long.csv."""
    name = scenario.name
    return name[len("paper_"):] if name.startswith("paper_") else name


def trace_meta(r: Run, rows: int, checks: dict[str, Any],
               scenario_sha256: str | None = None) -> dict[str, Any]:
    """Provenance: engine, model hashes, every setting, the checks. No times or dates.

    ``scenario_sha256``: the scenario file's hash when the caller has it (a Dask worker may not
    see the file)."""
    bm, s, samp = r.bm, r.scenario, r.sampling
    spec = bm.spec
    velocities = dict(zip(("chaser", "target", "ee"), (list(v) for v in s.velocities), strict=True))
    source = (f"berthcli/multibody/{Path(spec.mjcf).name}" if spec.name in SHIPPED
              else str(spec.mjcf))
    meta = {
        "generator": "berth reference generate",
        "generator_version": berthcli.__version__,
        "source": source,
        "source_sha256": bm.xml_sha256,
        "engine": "MuJoCo",
        "engine_version": mujoco.__version__,
        "model_sha256": {"xml": bm.xml_sha256, "compiled": bm.compiled_sha256()},
        "model_sha256_note": "compiled = sha256 of the binary model (mj_saveModel) after every "
                             "setting below was applied, i.e. the model as run",
        "scenario": {"name": s.name, "file": s.path.name,
                     "sha256": scenario_sha256 or sha256_file(s.path)},
        "column_mapping": "native: the generator writes the canonical columns (docs/formats.md)",
        "column_sources": {
            "chaser_*, target_*": "framepos / framelinvel sensors of the body's centre of mass, "
                                  "world frame",
            "ee_*": _ee_source(bm),
            "fn_*": "contact sensor force[0] on the pad-bar pair (= mj_contactForce normal "
                    "component, from efc_force)",
            "pen_*": "-dist of that contact (mjContact.dist)",
            "pen_rate_*": "-linvel[0] of that contact (the normal row's efc_vel; > 0 penetrating)",
        },
        "clock": "t = scenario t0 + MuJoCo time since the approach velocities were imposed; "
                 "the preloaded grasp settled for 'settle' seconds at rest before t0",
        "t0": s.t0,
        "duration": (rows - 1) * samp.sample,
        "sampling": {"timestep": samp.dt, "sample": samp.sample, "stride": samp.stride,
                     "rows": rows},
        "masses": dict(zip(("chaser", "target", "ee"), bm.masses, strict=True)),
        "initial_velocities": velocities,
        "initial_velocity_method": _start_method(r),
        "initial_velocity_residuals": r.initial_residuals,
        "settings": bm.applied_settings(),
        "friction_model": f"MuJoCo Coulomb friction with ONE coefficient mu = {bm.settings.mu:g}: "
                          "the scenario's mu_d (the paper's dynamic coefficient); there is no "
                          "separate static coefficient, so stick holds up to mu_d, not mu_s. "
                          "Elliptic cone, condim 4 (torsional friction about the clamp normal), "
                          "noslip post-solve",
        "checks": checks,
        "notes": [
            "Ferrauto et al., IAC 2025, Section 4: the paper's Simscape traces are not public; "
            "this trace is MuJoCo's, from the model in the repository (reference_data/README.md).",
            "Positions are absolute in the model's world frame (chaser COM at the origin at "
            "the start of the settle); the scenario's [initial] *_p are not used.",
        ],
    }
    if spec.name != "bundled":  # the bundled traces' meta predates the key: kept byte for byte
        meta["multibody_model"] = {
            **spec.describe(), "mjcf_sha256": bm.xml_sha256,
            "recorded_ee_point": _ee_source(bm), "start": spec.start,
            "target_angular_velocity": list(r.reference.target_w),
            "pen_rate_at_t0": {c: float(-r.contact(c, "linvel")[0, 0]) for c in CLAMPS},
        }
    return meta


def _ee_source(bm: BerthingModel) -> str:
    """What the ee_* columns record, for the meta."""
    spec = bm.spec
    if spec.ee_point == SUBTREE_COM:
        return (f"subtreecom / subtreelinvel of body {spec.ee_root}: centre of mass of the "
                f"whole {bm.masses[2]:g} kg arm + gripper + jaws")
    return (f"framepos / framelinvel of body {spec.ee_point}'s centre of mass (rigid with the "
            f"gripper), world frame; the lumped end-effector ({spec.ee_root}'s subtree, "
            f"{bm.masses[2]:g} kg) is not this point")


def _start_method(r: Run) -> str:
    """How the initial state was imposed, for the meta."""
    spec = r.bm.spec
    ee = ("mj_jacSubtreeCom (ee COM velocity)" if spec.ee_point == SUBTREE_COM
          else f"mj_jacBodyCom of {spec.ee_point} (ee point velocity)")
    target = ("no angular velocity" if not any(r.reference.target_w)
              else f"the target turning at {list(r.reference.target_w)} rad/s (world axes)")
    if spec.start == "pads_at_rest":
        return ("chaser and target: free-joint linear velocity, " + target + "; ee: arm and "
                f"jaw joint rates solved from {ee}, mj_jacBody (no gripper rotation) and zero "
                "pad normal velocity relative to the bar")
    return ("chaser and target: free-joint velocity of the centre of mass, " + target + "; ee: "
            f"arm joint rates solved from {ee} and mj_jacBody (no gripper rotation); jaw hinge "
            "rates 0 (start 'jaws_rigid': the pads meet the bar at the relative normal velocity)")


def standard_outputs(stem: str, window: float, duration: float | None,
                     samp: Sampling) -> list[tuple[str, int]]:
    """(file name, rows) of a reference run: ``<stem>.csv`` over the window and
    ``<stem>_long.csv`` over 0.5 s, or with a duration one ``<stem>.csv`` of that length."""
    if duration is None:
        return [(f"{stem}.csv", samp.rows(window, "[window] t1 - t0")),
                (f"{stem}_long.csv", samp.rows(LONG_DURATION))]
    return [(f"{stem}.csv", samp.rows(duration))]


def generate(
    scenario: Scenario,
    out_dir: Path,
    duration: float | None = None,
    dt: float = DEFAULT_DT,
    sample: float = DEFAULT_SAMPLE,
    log: bool = True,
    progress: Callable[[str], None] | None = None,
) -> list[Path]:
    """Run the model and write its traces to ``out_dir``; returns the CSV paths written.
    ``log``: the wall time on stderr; ``progress(message)``: told before the (long) rollout.

    ``duration=None`` writes the standard set from one run of 0.5 s: ``<stem>.csv`` over the
    scenario's window (t1 - t0) and ``<stem>_long.csv`` over 0.5 s (the first rows of both are
    identical); the stem is ``[reference] stem``, default ``mb_<tag>``. With a duration, one
    file ``<stem>.csv`` of that length. The model is the scenario's ``[reference]`` one (default
    the bundled). Every file is checked
    before any is written.
    """
    samp = sampling(dt, sample)
    ref = scenario.reference
    stem = ref.stem if ref is not None and ref.stem else f"mb_{file_tag(scenario)}"
    outputs = standard_outputs(stem, scenario.t1 - scenario.t0, duration, samp)
    total = max((rows - 1) * samp.sample for _, rows in outputs)
    if total > MAX_DURATION:
        raise BerthError(f"--duration: {total:g} s of MuJoCo simulation; at most "
                         f"{MAX_DURATION:g} s (about 1.6 s of wall time per simulated second)")
    if progress is not None:
        progress(f"{scenario.name}: MuJoCo, {total:g} s simulated at dt = {samp.dt:g} s "
                 "(about 1.6 s wall per simulated second)")
    r = run(scenario, total, samp)
    traces = []
    for name, rows in outputs:
        checks = check_window(r, rows)
        trace = Trace(trace_data(r, rows), trace_meta(r, rows, checks))
        traces.append((Path(out_dir) / name, trace))
    paths = []
    for path, trace in traces:
        trace.write(path)
        paths.append(path)
    if log:
        print(
            f"berth reference: {scenario.name}: simulated {total:g} s at dt = {samp.dt:g} s in "
            f"{r.wall_s:.3f} s wall ({r.wall_s / total:.3f} s per simulated second, rollout); "
            f"wrote {', '.join(str(p) for p in paths)}",
            file=sys.stderr,
        )
    return paths
