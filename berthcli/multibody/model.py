"""The MuJoCo berthing scene: load ``berthing.xml``, apply a scenario, prepare the preloaded grasp.

The XML is static (the model lives in the repository); everything that depends on the
scenario is set here on the compiled model, following the measured recipe of notes/mujoco.md:

- Each clamp contact is the spring-damper F = k Δ + c Δ̇ of the scenario's ``[contact]`` (paper
  Table 5) through MuJoCo's direct ``solref`` format, scaled by the compile-time diagonal
  Â = body_invweight0[jaw] + body_invweight0[target] of the contact-normal row:
  ``solref = (-k Â, -c Â)`` with the smallest impedance ``solimp = (1e-4, 1e-4, 0.001, 0.5, 2)``.
  (The force is then -(k r + c v) to ~1e-4; unscaled values give k/Â.)
- Friction is Coulomb with one coefficient, the scenario's μ_d (MuJoCo has no separate static
  coefficient), elliptic cone, condim 4 (torsional friction about the clamp normal, which resists
  the end-effector pivoting about the pad line up to 0.004 m x F_n per clamp), noslip and
  ``solreffriction = (-1, -d0/dt)``: with the direct format the friction rows' damping is
  b = d0/(d_w dt) = 1/dt, i.e. the solver aims to cancel the slip velocity within one step, and
  noslip then removes the regularisation, so stick is rigid and slip carries μ F_n. The notes used
  5 noslip sweeps; measured here that leaves a stick creep of ~1e-6 m/s (MuJoCo's default
  noslip_tolerance 1e-6 ends the sweeps early), 20 sweeps to 1e-10 leave < 1e-7 m/s for ~10 %
  more wall time.
- The jaws are closed by constant torques (``motor`` actuators): jaw angle θ0 = asin(P / (k L)) for
  the preload P and pad lever L, torque P L cos θ0. A jaw is then free to rotate, so the two
  clamps' normal forces balance (paper Section 2) instead of coupling the end-effector to the
  target along x as position servos would (notes/mujoco.md).
- Initial state: the grasp settles at rest (~20 ms), then the chaser and target free-joint
  velocities are set and the arm and jaw joint rates are solved from the Jacobians so that the
  centre of mass of the whole 14 kg arm subtree has the wanted velocity, the gripper has no angular
  velocity and each pad keeps zero normal velocity relative to the bar (so the preload is not
  disturbed at t0). That instant is the trace's t0, the first instant of contact of the paper.
"""

from __future__ import annotations

import hashlib
import math
from dataclasses import dataclass
from typing import Any

import mujoco
import numpy as np

from berthcli.errors import BerthError, ComputationError
from berthcli.multibody import MODEL_XML

CLAMPS = ("sx", "dx")
CHASER, TARGET, ARM_ROOT, GRIPPER = "chaser", "target", "upper_arm", "gripper"
ARM_JOINTS = ("shoulder_yaw", "shoulder_pitch", "elbow", "wrist_pitch", "wrist_yaw", "wrist_roll")
JAW = {"sx": "jaw_sx", "dx": "jaw_dx"}  # jaw body, hinge joint and (with "_motor") actuator
PAD = {"sx": "pad_sx", "dx": "pad_dx"}
PAIR = {"sx": "clamp_sx", "dx": "clamp_dx"}  # <contact><pair> and <sensor><contact> names
BAR = "grapple_bar"
GRAPPLE = "grapple_point"  # site on the target: where the jaws close at zero grasp offset

SOLIMP = (1e-4, 1e-4, 0.001, 0.5, 2.0)  # smallest impedance: the force is the spring-damper
NOSLIP_ITERATIONS = 20  # notes: 5, which leaves a stick creep of ~1e-6 m/s; 20 leave ~8e-8
NOSLIP_TOLERANCE = 1e-10  # MuJoCo's default 1e-6 ends the sweeps early
DEFAULT_DT = 1e-5  # s; omega_max dt ~ 0.14 for the jaw on its contact (notes: keep <~ 0.3)
DEFAULT_PRELOAD = 150.0  # N per clamp; the scenarios' hold_sx/hold_dx assume it
DEFAULT_SETTLE = 0.02  # s at rest before the velocities are imposed

MASS_TOL = 1e-9  # relative: the scenario's [masses] must be the model's


@dataclass(frozen=True)
class ModelSettings:
    """The scenario-dependent values applied to the compiled model (all SI)."""

    k: tuple[float, float]  # N/m, contact stiffness (sx, dx)
    c: tuple[float, float]  # N s/m, contact damping (sx, dx)
    mu: float  # Coulomb coefficient (the paper's mu_d)
    dt: float = DEFAULT_DT
    preload: float = DEFAULT_PRELOAD
    settle: float = DEFAULT_SETTLE
    grasp_offset: float = 0.0  # m along the bar from the grapple point towards the target face
    noslip_iterations: int = NOSLIP_ITERATIONS
    noslip_tolerance: float = NOSLIP_TOLERANCE


def sha256_bytes(data: bytes) -> str:
    """Hex sha256 of bytes (model provenance in the trace meta)."""
    return hashlib.sha256(data).hexdigest()


class BerthingModel:
    """The compiled scene, its ids and the applied settings; ``data`` holds the current state."""

    def __init__(self, settings: ModelSettings) -> None:
        xml = MODEL_XML.read_bytes()
        self.xml_sha256 = sha256_bytes(xml)
        # from the string, not the path: the compiled model must not depend on the checkout
        self.model = mujoco.MjModel.from_xml_string(xml.decode("utf-8"))
        self.settings = settings
        m = self.model
        self.body = {n: self._id(mujoco.mjtObj.mjOBJ_BODY, n)
                     for n in (CHASER, TARGET, ARM_ROOT, GRIPPER, *JAW.values())}
        self.geom = {n: self._id(mujoco.mjtObj.mjOBJ_GEOM, n) for n in (*PAD.values(), BAR)}
        self.pair = {j: self._id(mujoco.mjtObj.mjOBJ_PAIR, PAIR[j]) for j in CLAMPS}
        self.jaw_joint = {j: self._id(mujoco.mjtObj.mjOBJ_JOINT, JAW[j]) for j in CLAMPS}
        self.motor = {j: self._id(mujoco.mjtObj.mjOBJ_ACTUATOR, JAW[j] + "_motor") for j in CLAMPS}
        self.arm_dofs = [int(m.jnt_dofadr[self._id(mujoco.mjtObj.mjOBJ_JOINT, n)])
                         for n in ARM_JOINTS]
        self.jaw_dofs = [int(m.jnt_dofadr[self.jaw_joint[j]]) for j in CLAMPS]
        self.free_dof = {b: int(m.jnt_dofadr[m.body_jntadr[self.body[b]]])
                         for b in (CHASER, TARGET)}
        self.masses = (
            float(m.body_mass[self.body[CHASER]]),
            float(m.body_mass[self.body[TARGET]]),
            float(m.body_subtreemass[self.body[ARM_ROOT]]),
        )
        self.lever = {j: self._jaw_lever(j) for j in CLAMPS}
        self.a_hat = {j: float(m.body_invweight0[self.body[JAW[j]], 0]
                               + m.body_invweight0[self.body[TARGET], 0]) for j in CLAMPS}
        self._apply(settings)
        self.data = mujoco.MjData(m)
        self.theta0: dict[str, float] = {}
        self.torque: dict[str, float] = {}

    # -- construction --------------------------------------------------------------------------
    def _id(self, kind: mujoco.mjtObj, name: str) -> int:
        i = mujoco.mj_name2id(self.model, kind, name)
        if i < 0:
            what = kind.name.split("_", 1)[1].lower()
            raise ComputationError(f"{MODEL_XML.name}: no {what} named {name!r}")
        return int(i)

    def _jaw_lever(self, clamp: str) -> float:
        """Lever L from the jaw hinge to the pad's contact point, with the layout it relies on.

        θ0 = asin(P/(kL)) and the torque P L cos θ0 assume that turning the jaw moves the contact
        point along the clamp normal x: hinge axis along z, and the contact point (pad centre
        plus one radius towards the bar) on the hinge's x, so also no tangential slip is needed
        when the gripper moves along x relative to the bar (the jaw just turns).
        """
        m = self.model
        jnt = self.jaw_joint[clamp]
        pad = self.geom[PAD[clamp]]
        radius = float(m.geom_size[pad, 0])
        towards_bar = 1.0 if clamp == "sx" else -1.0  # sx sits on the -x side of the bar
        contact = m.geom_pos[pad] + np.array([towards_bar * radius, 0.0, 0.0]) - m.jnt_pos[jnt]
        axis = m.jnt_axis[jnt]
        body_quat = m.body_quat[self.body[JAW[clamp]]]
        if (m.geom_type[pad] != mujoco.mjtGeom.mjGEOM_SPHERE or abs(contact[0]) > 1e-12
                or abs(contact[2]) > 1e-12 or abs(abs(axis[2]) - 1) > 1e-12
                or abs(body_quat[0] - 1) > 1e-15):
            raise ComputationError(
                f"{MODEL_XML.name}: jaw {JAW[clamp]}: needs a sphere pad whose contact point lies "
                "on the hinge's x, a hinge axis along z and an unrotated jaw frame"
            )
        return float(abs(contact[1]))

    def _apply(self, s: ModelSettings) -> None:
        """Set timestep, solver and per-clamp contact parameters on the compiled model."""
        m = self.model
        if m.opt.integrator != mujoco.mjtIntegrator.mjINT_IMPLICITFAST:
            raise ComputationError(f"{MODEL_XML.name}: integrator must be implicitfast")
        if m.opt.cone != mujoco.mjtCone.mjCONE_ELLIPTIC:
            raise ComputationError(f"{MODEL_XML.name}: cone must be elliptic")
        if m.opt.enableflags & mujoco.mjtEnableBit.mjENBL_DIAGEXACT:
            raise ComputationError(f"{MODEL_XML.name}: diagexact would make Â pose-dependent")
        m.opt.timestep = s.dt
        m.opt.noslip_iterations = s.noslip_iterations
        m.opt.noslip_tolerance = s.noslip_tolerance
        for i, clamp in enumerate(CLAMPS):
            p = self.pair[clamp]
            a = self.a_hat[clamp]
            m.pair_solref[p] = (-s.k[i] * a, -s.c[i] * a)
            m.pair_solimp[p] = SOLIMP
            m.pair_solreffriction[p] = (-1.0, -SOLIMP[0] / s.dt)
            m.pair_friction[p, 0:2] = s.mu

    def compiled_sha256(self) -> str:
        """sha256 of the binary model (MJB) with every setting applied: the model as run."""
        buf = np.zeros(mujoco.mj_sizeModel(self.model), dtype=np.uint8)
        mujoco.mj_saveModel(self.model, None, buf)
        return sha256_bytes(buf.tobytes())

    def applied_settings(self) -> dict[str, Any]:
        """The compiled settings as run, for the trace meta (plain JSON types)."""
        m = self.model
        opt = m.opt
        clamps = {}
        for clamp in CLAMPS:
            p = self.pair[clamp]
            clamps[clamp] = {
                "pair": PAIR[clamp],
                "geoms": [PAD[clamp], BAR],
                "k": self.settings.k[CLAMPS.index(clamp)],
                "c": self.settings.c[CLAMPS.index(clamp)],
                "a_hat": self.a_hat[clamp],
                "solref": [float(v) for v in m.pair_solref[p]],
                "solimp": [float(v) for v in m.pair_solimp[p]],
                "solreffriction": [float(v) for v in m.pair_solreffriction[p]],
                "friction": [float(v) for v in m.pair_friction[p]],
                "condim": int(m.pair_dim[p]),
                "jaw_lever": self.lever[clamp],
                "jaw_angle0": self.theta0.get(clamp),
                "jaw_torque": self.torque.get(clamp),
            }
        return {
            "timestep": float(opt.timestep),
            "integrator": mujoco.mjtIntegrator(opt.integrator).name.split("_", 1)[1].lower(),
            "cone": mujoco.mjtCone(opt.cone).name.split("_", 1)[1].lower(),
            "solver": mujoco.mjtSolver(opt.solver).name.split("_", 1)[1].lower(),
            "iterations": int(opt.iterations),
            "tolerance": float(opt.tolerance),
            "ls_iterations": int(opt.ls_iterations),
            "noslip_iterations": int(opt.noslip_iterations),
            "noslip_tolerance": float(opt.noslip_tolerance),
            "impratio": float(opt.impratio),
            "gravity": [float(v) for v in opt.gravity],
            "preload": self.settings.preload,
            "settle": self.settings.settle,
            **({"grasp_offset": self.settings.grasp_offset} if self.settings.grasp_offset else {}),
            "clamps": clamps,
        }

    def check_masses(self, masses: tuple[float, float, float], where: str) -> None:
        """The scenario's [masses] must be the model's: the model's geometry is built for them."""
        for name, want, have in zip(("chaser", "target", "ee"), masses, self.masses, strict=True):
            if abs(want - have) > MASS_TOL * have:
                raise BerthError(
                    f"{where}: [masses] {name} = {want:g} kg, but the multibody model "
                    f"({MODEL_XML.name}) has {have:g} kg; the reference model's masses are fixed"
                )

    # -- initial state -------------------------------------------------------------------------
    def grasp(self) -> None:
        """Preloaded grasp at rest, settled for ``settings.settle`` seconds (notes/mujoco.md)."""
        m, d, s = self.model, self.data, self.settings
        mujoco.mj_resetData(m, d)
        if s.grasp_offset:
            lo, hi = self.offset_range()
            if not lo <= s.grasp_offset <= hi:
                raise BerthError(f"grasp offset {s.grasp_offset:g} m: the pads would leave the "
                                 f"grapple bar; it must lie in [{lo:.4g}, {hi:.4g}] m")
            # the jaws close further along the bar: the target sits the other way along y
            d.qpos[m.jnt_qposadr[m.body_jntadr[self.body[TARGET]]] + 1] -= s.grasp_offset
        for i, clamp in enumerate(CLAMPS):
            ratio = s.preload / (s.k[i] * self.lever[clamp])
            if not 0.0 < ratio < 0.5:
                raise BerthError(
                    f"preload {s.preload:g} N is not achievable with k = {s.k[i]:g} N/m"
                )
            theta = math.asin(ratio)
            self.theta0[clamp] = theta
            self.torque[clamp] = s.preload * self.lever[clamp] * math.cos(theta)
            d.qpos[m.jnt_qposadr[self.jaw_joint[clamp]]] = theta
            d.ctrl[self.motor[clamp]] = self.torque[clamp]
        nsettle = round(s.settle / s.dt)
        if nsettle > 0:
            mujoco.mj_step(m, d, nstep=nsettle)
        mujoco.mj_forward(m, d)
        for clamp, (_, force, _) in self.clamp_contacts().items():
            if not abs(force - s.preload) < 0.05 * s.preload:
                raise ComputationError(
                    f"grasp did not settle: clamp {clamp} carries {force:.6g} N "
                    f"after {s.settle:g} s, preload {s.preload:g} N"
                )

    def offset_range(self) -> tuple[float, float]:
        """Grasp offsets (m, + towards the target face) that keep both pads on the bar: the
        bar's extent along y, less a pad radius, about the grapple point."""
        m = self.model
        bar, pad = self.geom[BAR], self.geom[PAD["sx"]]
        site = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_SITE, GRAPPLE)
        y0 = float(m.site_pos[site][1])
        half, centre, radius = (float(m.geom_size[bar][1]), float(m.geom_pos[bar][1]),
                                float(m.geom_size[pad][0]))
        return centre - half + radius - y0, centre + half - radius - y0

    def clamp_contacts(self) -> dict[str, tuple[int, float, float]]:
        """Per clamp: (contact index, normal force, dist) in the current ``data``; error if none."""
        m, d = self.model, self.data
        out = {}
        f = np.zeros(6)
        for clamp in CLAMPS:
            pad = self.geom[PAD[clamp]]
            found = [i for i in range(d.ncon) if pad in d.contact[i].geom]
            if not found or d.contact[found[0]].efc_address < 0:
                raise ComputationError(f"clamp {clamp}: pad {PAD[clamp]} is not in contact")
            i = found[0]
            mujoco.mj_contactForce(m, d, i, f)
            out[clamp] = (i, float(f[0]), float(d.contact[i].dist))
        return out

    def impose_velocities(
        self,
        v_chaser: tuple[float, float, float],
        v_target: tuple[float, float, float],
        v_ee: tuple[float, float, float],
    ) -> dict[str, float]:
        """Set the approach velocities at the current (settled) pose; reset the clock to 0.

        Chaser and target: free-joint linear velocities, no angular velocity. Arm and jaw joint
        rates (6 + 2 unknowns) from 8 linear conditions on the Jacobians: the 14 kg arm subtree's
        centre of mass moves at ``v_ee`` (mj_jacSubtreeCom), the gripper does not rotate
        (mj_jacBody), and each pad's normal velocity relative to the bar is zero (mj_jac at the
        contact point along its normal). Returns the largest residuals after the fact.
        """
        m, d = self.model, self.data
        mujoco.mj_forward(m, d)
        nv = m.nv
        qvel = np.zeros(nv)
        for body, v in ((CHASER, v_chaser), (TARGET, v_target)):
            a = self.free_dof[body]
            qvel[a:a + 3] = v  # free joint: world-frame linear velocity, then angular
        cols = self.arm_dofs + self.jaw_dofs
        jsub = np.zeros((3, nv))
        mujoco.mj_jacSubtreeCom(m, d, jsub, self.body[ARM_ROOT])
        jrot = np.zeros((3, nv))
        mujoco.mj_jacBody(m, d, None, jrot, self.body[GRIPPER])
        normal_rows = []
        for clamp, (i, _, _) in self.clamp_contacts().items():
            con = d.contact[i]
            n = np.array(con.frame[:3])
            jp_jaw, jp_bar = np.zeros((3, nv)), np.zeros((3, nv))
            mujoco.mj_jac(m, d, jp_jaw, None, con.pos, self.body[JAW[clamp]])
            mujoco.mj_jac(m, d, jp_bar, None, con.pos, self.body[TARGET])
            sign = 1.0 if con.geom[0] == self.geom[PAD[clamp]] else -1.0  # normal: geom1 -> geom2
            normal_rows.append(sign * n @ (jp_bar - jp_jaw))
        rows = np.vstack([jsub, jrot, np.array(normal_rows)])
        rhs = np.concatenate([np.asarray(v_ee) - jsub @ qvel, -jrot @ qvel, -rows[6:] @ qvel])
        system = rows[:, cols]
        if np.linalg.cond(system) > 1e8:
            raise ComputationError("arm Jacobian is singular at the grasp pose")
        qvel[cols] = np.linalg.solve(system, rhs)
        d.qvel[:] = qvel
        d.time = 0.0
        mujoco.mj_forward(m, d)
        mujoco.mj_subtreeVel(m, d)
        res = np.zeros(6)
        mujoco.mj_objectVelocity(m, d, mujoco.mjtObj.mjOBJ_BODY, self.body[GRIPPER], res, 0)
        ee_err = float(np.max(np.abs(d.subtree_linvel[self.body[ARM_ROOT]] - np.asarray(v_ee))))
        pad_err = max(abs(float(d.efc_vel[d.contact[i].efc_address]))
                      for i, _, _ in self.clamp_contacts().values())
        out = {"ee_velocity_error": ee_err,
               "gripper_angular_velocity": float(np.max(np.abs(res[:3]))),
               "pad_normal_velocity": pad_err}
        if max(out.values()) > 1e-9:
            raise ComputationError(f"could not impose the initial velocities: residuals {out}")
        return out
