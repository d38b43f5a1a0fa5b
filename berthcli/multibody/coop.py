"""The cooperative MuJoCo scene: two servicers, each with its arm and grasp, on one target
(``coop.xml``; the paper's future work, cooperative missions; reference_data/README.md).

The recipe is the bundled generator's (:mod:`berthcli.multibody.model`, notes/mujoco.md), per
grasp: each clamp is the spring-damper F = k Δ + c Δ̇ through the direct ``solref`` scaled by
Â = body_invweight0[jaw] + body_invweight0[target], the smallest impedance ``SOLIMP``, elliptic
cone, condim 4, noslip 20 sweeps to 1e-10 and ``solreffriction = (-1, -d0/dt)``; the jaws are
constant-torque motors, θ0 = asin(P / (k L)) and torque P L cos θ0.

What is new is the **capture**: a grasp's jaws apply zero torque before its capture instant and
the preload torque from it on (a step in the rollout's control sequence). A grasp captured at t0
is preloaded and settled at rest as the bundled one; a later one starts with its jaws at the
angle where each pad just meets its bar face (zero force) and the pads at rest relative to the
bar, so before its capture it carries no force unless the bar itself pushes a free jaw open.

Then each servicer's and the target's centre-of-mass velocities are imposed, and per servicer
the arm and jaw rates are solved from the Jacobians: the arm subtree's centre of mass moves at
``ee_velocity``, the gripper does not rotate, each pad has zero normal velocity relative to its
bar (``pads_at_rest``). The trace is integrated in C by :func:`mujoco.rollout.rollout`;
:mod:`berthcli.multibody.coop_trace` checks and writes it.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass
from pathlib import Path

import mujoco
import numpy as np
from mujoco import rollout

from berthcli.errors import BerthError, ComputationError
from berthcli.io.coop_config import SERVICERS, CoopScenario
from berthcli.multibody.generate import Sampling
from berthcli.multibody.model import (
    CLAMPS,
    CONTACT_FIELDS,
    DEFAULT_SETTLE,
    NOSLIP_ITERATIONS,
    NOSLIP_TOLERANCE,
    set_clamp,
    sha256_bytes,
)

COOP_XML = Path(__file__).resolve().with_name("coop.xml")
TARGET = "target"
MASS_TOL = 1e-9  # relative: the scenario's masses must be the model's
RESIDUAL_TOL = 1e-9  # m/s, rad/s: the imposed initial state's largest residual


@dataclass(frozen=True)
class Grasp:
    """The ids of one servicer and its grasp in the compiled scene (names ``<s>_*``)."""

    name: str
    chaser: int  # body ids
    arm_root: int
    gripper: int
    jaws: dict[str, int]
    pads: dict[str, int]  # geom ids
    bar: int
    pairs: dict[str, int]
    motors: dict[str, int]
    jaw_qpos: dict[str, int]
    arm_dofs: list[int]
    jaw_dofs: list[int]
    chaser_dof: int
    lever: dict[str, float]  # m, hinge to the pad's contact point


def _id(m: mujoco.MjModel, kind: mujoco.mjtObj, name: str) -> int:
    i = mujoco.mj_name2id(m, kind, name)
    if i < 0:
        raise BerthError(f"coop.xml: no {kind.name.split('_', 1)[1].lower()} named {name!r}")
    return int(i)


def _free_dof(m: mujoco.MjModel, body: int) -> int:
    jnt = int(m.body_jntadr[body])
    if jnt < 0 or m.jnt_type[jnt] != mujoco.mjtJoint.mjJNT_FREE:
        raise BerthError(f"coop.xml: body {m.body(body).name!r} must be free-floating")
    return int(m.jnt_dofadr[jnt])


def _grasp(m: mujoco.MjModel, s: str) -> Grasp:
    """Servicer ``s``'s ids: the arm is every hinge from ``<s>_upper_arm`` to ``<s>_gripper``."""
    body, geom = mujoco.mjtObj.mjOBJ_BODY, mujoco.mjtObj.mjOBJ_GEOM
    root, tip = _id(m, body, f"{s}_upper_arm"), _id(m, body, f"{s}_gripper")
    chain = [tip]
    while chain[-1] != root:
        chain.append(int(m.body_parentid[chain[-1]]))
    joints = [int(m.body_jntadr[b]) + i for b in reversed(chain)
              for i in range(int(m.body_jntnum[b]))]
    if len(joints) != 6 or any(m.jnt_type[j] != mujoco.mjtJoint.mjJNT_HINGE for j in joints):
        raise BerthError(f"coop.xml: arm {s} has {len(joints)} joints; six hinges needed")
    jaws = {c: _id(m, body, f"{s}_jaw_{c}") for c in CLAMPS}
    pads = {c: _id(m, geom, f"{s}_pad_{c}") for c in CLAMPS}
    jaw_joint = {c: int(m.body_jntadr[jaws[c]]) for c in CLAMPS}
    lever = {}
    for c in CLAMPS:  # the bundled layout (model.BerthingModel._jaw_lever): lever along y
        contact = m.geom_pos[pads[c]] - m.jnt_pos[jaw_joint[c]]
        lever[c] = float(abs(contact[1]))
    return Grasp(
        name=s, chaser=_id(m, body, f"{s}_chaser"), arm_root=root, gripper=tip, jaws=jaws,
        pads=pads, bar=_id(m, geom, f"{s}_bar"),
        pairs={c: _id(m, mujoco.mjtObj.mjOBJ_PAIR, f"{s}_clamp_{c}") for c in CLAMPS},
        motors={c: _id(m, mujoco.mjtObj.mjOBJ_ACTUATOR, f"{s}_jaw_{c}_motor") for c in CLAMPS},
        jaw_qpos={c: int(m.jnt_qposadr[jaw_joint[c]]) for c in CLAMPS},
        arm_dofs=[int(m.jnt_dofadr[j]) for j in joints],
        jaw_dofs=[int(m.jnt_dofadr[jaw_joint[c]]) for c in CLAMPS],
        chaser_dof=_free_dof(m, _id(m, body, f"{s}_chaser")), lever=lever,
    )


class CoopModel:
    """The compiled cooperative scene with a scenario's contact law applied; ``data`` holds
    the current state."""

    def __init__(self, scenario: CoopScenario, dt: float, settle: float = DEFAULT_SETTLE) -> None:
        self.scenario, self.dt, self.settle = scenario, dt, settle
        xml = COOP_XML.read_bytes()
        self.xml_sha256 = sha256_bytes(xml)
        # from its text, as the shipped models: the compiled model must not depend on the checkout
        self.model = mujoco.MjModel.from_xml_string(xml.decode("utf-8"))
        m = self.model
        self.target = _id(m, mujoco.mjtObj.mjOBJ_BODY, TARGET)
        self.target_dof = _free_dof(m, self.target)
        self.grasps = {s: _grasp(m, s) for s in SERVICERS}
        self.servicer = {sv.name: sv for sv in scenario.servicers}
        self.a_hat = {(s, c): float(m.body_invweight0[g.jaws[c], 0]
                                    + m.body_invweight0[self.target, 0])
                      for s, g in self.grasps.items() for c in CLAMPS}
        self.masses = {"target": float(m.body_mass[self.target])}
        for s, g in self.grasps.items():
            self.masses[f"servicer_{s}"] = float(m.body_mass[g.chaser])
            self.masses[f"ee_{s}"] = float(m.body_subtreemass[g.arm_root])
        self._check_masses()
        self._apply()
        self.data = mujoco.MjData(m)
        self.theta0: dict[tuple[str, str], float] = {}
        self.torque: dict[tuple[str, str], float] = {}

    def _check_masses(self) -> None:
        """The scenario's masses must be the model's: the scene is built for them."""
        sc = self.scenario
        wanted = [("target", "[target] mass", sc.target_mass)]
        wanted += [(f"servicer_{sv.name}", f"[servicers.{sv.name}] mass", sv.mass)
                   for sv in sc.servicers]
        for body, where, want in wanted:
            have = self.masses[body]
            if abs(want - have) > MASS_TOL * have:
                raise BerthError(f"{sc.path}: {where}: {want:g} kg, but the cooperative model "
                                 f"(coop.xml) has {have:g} kg; the reference model's masses are "
                                 "fixed")

    def _apply(self) -> None:
        """Timestep, noslip and each clamp's contact law on the compiled model."""
        m, sc = self.model, self.scenario
        m.opt.timestep = self.dt
        m.opt.noslip_iterations = NOSLIP_ITERATIONS
        m.opt.noslip_tolerance = NOSLIP_TOLERANCE
        for s, g in self.grasps.items():
            for i, c in enumerate(CLAMPS):
                set_clamp(m, g.pairs[c], sc.k[i], sc.c[i], self.a_hat[(s, c)], self.dt, sc.mu)

    def compiled_sha256(self) -> str:
        """sha256 of the binary model (MJB) with every setting applied: the model as run."""
        buf = np.zeros(mujoco.mj_sizeModel(self.model), dtype=np.uint8)
        mujoco.mj_saveModel(self.model, None, buf)
        return sha256_bytes(buf.tobytes())

    # -- the grasps -----------------------------------------------------------------------------
    def jaw_closing(self, s: str) -> dict[str, tuple[float, float]]:
        """Per clamp of servicer ``s``: (θ0, torque) = (asin(P / (k L)), P L cos θ0)."""
        sv, out = self.servicer[s], {}
        for i, c in enumerate(CLAMPS):
            lever = self.grasps[s].lever[c]
            ratio = sv.preload / (self.scenario.k[i] * lever)
            if not 0.0 < ratio < 0.5:
                raise BerthError(f"{self.scenario.path}: [servicers.{s}] preload: "
                                 f"{sv.preload:g} N is not achievable with k = "
                                 f"{self.scenario.k[i]:g} N/m")
            theta = math.asin(ratio)
            out[c] = (theta, sv.preload * lever * math.cos(theta))
        return out

    def grasp(self) -> None:
        """Grasps captured at t0 preloaded, the others touching with zero torque; settle at
        rest for ``settle`` s; then put every open jaw back at its touching angle."""
        m, d = self.model, self.data
        mujoco.mj_resetData(m, d)
        for s, g in self.grasps.items():
            for c, (theta, torque) in self.jaw_closing(s).items():
                self.theta0[(s, c)], self.torque[(s, c)] = theta, torque
                if self.servicer[s].capture == 0.0:
                    d.qpos[g.jaw_qpos[c]] = theta
                    d.ctrl[g.motors[c]] = torque / float(m.actuator_gear[g.motors[c], 0])
        nsettle = round(self.settle / self.dt)
        if nsettle > 0:
            mujoco.mj_step(m, d, nstep=nsettle)
        for s, g in self.grasps.items():
            if self.servicer[s].capture > 0.0:
                for c in CLAMPS:
                    d.qpos[g.jaw_qpos[c]] = self._touching_angle(g, c)
        mujoco.mj_forward(m, d)
        f = np.zeros(6)
        for s in self.grasps:
            if self.servicer[s].capture > 0.0:
                continue
            for c, i in self.contacts(s).items():
                mujoco.mj_contactForce(m, d, i, f)
                preload = self.servicer[s].preload
                if not abs(f[0] - preload) < 0.05 * preload:
                    raise ComputationError(f"grasp {s} did not settle: clamp {c} carries "
                                           f"{f[0]:.6g} N after {self.settle:g} s, preload "
                                           f"{preload:g} N")

    def _touching_angle(self, g: Grasp, c: str) -> float:
        """The jaw angle at which the pad's distance to its bar is 0 (Newton on
        mj_geomDistance, the jaw's other joints as they are)."""
        m, d = self.model, self.data
        adr, fromto = g.jaw_qpos[c], np.zeros(6)

        def dist(theta: float) -> float:
            d.qpos[adr] = theta
            mujoco.mj_kinematics(m, d)
            return mujoco.mj_geomDistance(m, d, g.pads[c], g.bar, 1.0, fromto)

        theta, h = float(d.qpos[adr]), 1e-7
        for _ in range(30):
            slope = (dist(theta + h) - dist(theta - h)) / (2 * h)
            step = -dist(theta) / slope
            theta += step
            if abs(step) < 1e-15:
                break
        if not abs(dist(theta)) < 1e-12:
            raise ComputationError(f"grasp {g.name}: jaw {c} cannot be put on its bar face")
        return theta

    def contacts(self, s: str) -> dict[str, int]:
        """Per clamp of servicer ``s``: the index of its active pad-bar contact; error if none."""
        d, g, out = self.data, self.grasps[s], {}
        for c in CLAMPS:
            found = [i for i in range(d.ncon) if g.pads[c] in d.contact[i].geom]
            if not found or d.contact[found[0]].efc_address < 0:
                raise ComputationError(f"grasp {s}: pad {c} is not in contact")
            out[c] = found[0]
        return out

    def pad_normal_row(self, g: Grasp, c: str) -> np.ndarray:
        """The row n · (J_bar − J_pad) at the pad's contact point: the penetration rate of the
        pad into its bar. From MuJoCo's contact when there is one, else the bar face's normal at
        the pad's nearest point (a touching open jaw, dist = 0, has no contact)."""
        m, d, nv = self.model, self.data, self.model.nv
        found = [i for i in range(d.ncon) if g.pads[c] in d.contact[i].geom]
        if found:
            con = d.contact[found[0]]
            point = np.array(con.pos)
            normal = np.array(con.frame[:3]) * (1.0 if con.geom[0] == g.pads[c] else -1.0)
        else:
            fromto = np.zeros(6)
            mujoco.mj_geomDistance(m, d, g.pads[c], g.bar, 1.0, fromto)
            point = fromto[3:].copy()  # on the bar
            face = d.geom_xmat[g.bar].reshape(3, 3)[:, 0]
            normal = face * math.copysign(1.0, face @ (d.geom_xpos[g.bar] - d.geom_xpos[g.pads[c]]))
        jp_jaw, jp_bar = np.zeros((3, nv)), np.zeros((3, nv))
        mujoco.mj_jac(m, d, jp_jaw, None, point, g.jaws[c])
        mujoco.mj_jac(m, d, jp_bar, None, point, self.target)
        return normal @ (jp_bar - jp_jaw)  # pad -> bar normal: > 0 closing

    def impose_velocities(self) -> dict[str, float]:
        """Set the scenario's velocities at the settled pose; solve each arm's and jaws' rates;
        reset the clock to 0. Returns the largest residuals (refused above RESIDUAL_TOL)."""
        m, d, sc = self.model, self.data, self.scenario
        mujoco.mj_forward(m, d)
        qvel = np.zeros(m.nv)
        qvel[self.target_dof:self.target_dof + 3] = sc.target_velocity
        for s, g in self.grasps.items():
            qvel[g.chaser_dof:g.chaser_dof + 3] = self.servicer[s].velocity
        jees = {}
        for s, g in self.grasps.items():
            jee, jrot = np.zeros((3, m.nv)), np.zeros((3, m.nv))
            mujoco.mj_jacSubtreeCom(m, d, jee, g.arm_root)
            mujoco.mj_jacBody(m, d, None, jrot, g.gripper)
            rows = np.vstack([jee, jrot, [self.pad_normal_row(g, c) for c in CLAMPS]])
            cols = g.arm_dofs + g.jaw_dofs
            rhs = np.concatenate([np.asarray(self.servicer[s].ee_velocity) - jee @ qvel,
                                  -jrot @ qvel, -rows[6:] @ qvel])
            system = rows[:, cols]
            if np.linalg.cond(system) > 1e8:
                raise ComputationError(f"arm {s}: the Jacobian is singular at the grasp pose")
            qvel[cols] = np.linalg.solve(system, rhs)
            jees[s] = rows
        d.qvel[:] = qvel
        d.time = 0.0
        mujoco.mj_forward(m, d)
        mujoco.mj_subtreeVel(m, d)
        res, out = np.zeros(6), {}
        for s, g in self.grasps.items():
            mujoco.mj_objectVelocity(m, d, mujoco.mjtObj.mjOBJ_BODY, g.gripper, res, 0)
            ee = d.subtree_linvel[g.arm_root] - np.asarray(self.servicer[s].ee_velocity)
            out[f"ee_{s}_velocity_error"] = float(np.max(np.abs(ee)))
            out[f"gripper_{s}_angular_velocity"] = float(np.max(np.abs(res[:3])))
            out[f"pad_{s}_normal_velocity"] = float(np.max(np.abs(jees[s][6:] @ d.qvel)))
        if max(out.values()) > RESIDUAL_TOL:
            raise ComputationError(f"could not impose the initial velocities: residuals {out}")
        return out

    def controls(self, nstep: int) -> np.ndarray:
        """The jaw torques of every step, (nstep, nu): 0 before each grasp's capture step, the
        preload torque from it on (a grasp captured at t0 holds it throughout)."""
        m = self.model
        ctrl = np.zeros((nstep, m.nu))
        for s, g in self.grasps.items():
            first = round(self.servicer[s].capture / self.dt)
            for c in CLAMPS:
                ctrl[first:, g.motors[c]] = (self.torque[(s, c)]
                                             / float(m.actuator_gear[g.motors[c], 0]))
        return ctrl


@dataclass
class CoopRun:
    """One integrated cooperative run: the sensor rows of every integration step from t0."""

    cm: CoopModel
    sampling: Sampling
    sensordata: np.ndarray  # (nstep, nsensordata), row i at MuJoCo time i dt
    initial_residuals: dict[str, float]
    wall_s: float

    def sensor(self, name: str) -> np.ndarray:
        """The rows of one sensor of coop.xml, shape (nstep, dim)."""
        m = self.cm.model
        i = _id(m, mujoco.mjtObj.mjOBJ_SENSOR, name)
        adr, dim = int(m.sensor_adr[i]), int(m.sensor_dim[i])
        return self.sensordata[:, adr:adr + dim]

    def contact(self, grasp: str, clamp: str, field: str) -> np.ndarray:
        """One field (found, force, dist, linvel, angvel) of a clamp's contact sensor."""
        return self.sensor(f"clamp_{grasp}_{clamp}")[:, CONTACT_FIELDS[field]]

    def capture_step(self, grasp: str) -> int:
        """The integration step at which a grasp's preload torque starts."""
        return round(self.cm.servicer[grasp].capture / self.sampling.dt)


def run(scenario: CoopScenario, duration: float, samp: Sampling,
        settle: float = DEFAULT_SETTLE) -> CoopRun:
    """Settle, impose the velocities and integrate ``duration`` s with the capture steps."""
    cm = CoopModel(scenario, samp.dt, settle)
    cm.grasp()
    residuals = cm.impose_velocities()
    m, d = cm.model, cm.data
    kind = mujoco.mjtState.mjSTATE_FULLPHYSICS
    state0 = np.zeros(mujoco.mj_stateSize(m, kind))
    mujoco.mj_getState(m, d, state0, kind)
    nstep = (samp.rows(duration) - 1) * samp.stride + 1
    for sv in scenario.servicers:
        if sv.capture > duration:
            raise BerthError(f"{scenario.path}: [servicers.{sv.name}] capture: {sv.capture:g} s "
                             f"lies after the {duration:g} s simulated")
    start = time.perf_counter()
    _, sensordata = rollout.rollout(m, d, state0[None], cm.controls(nstep)[None], nstep=nstep,
                                    initial_warmstart=d.qacc_warmstart.copy()[None])
    return CoopRun(cm, samp, sensordata[0], residuals, time.perf_counter() - start)
