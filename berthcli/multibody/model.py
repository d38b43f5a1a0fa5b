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
  velocities are set (the target may also turn) and the arm's joint rates are solved from the
  Jacobians so that the recorded end-effector point (the arm subtree's centre of mass, or a
  body's) has the wanted velocity and the gripper has no angular velocity; the jaws follow the
  model's start convention (:mod:`berthcli.io.model_spec`): ``pads_at_rest`` also solves the
  jaw rates so that each pad keeps zero normal velocity relative to the bar (the preload is not
  disturbed at t0), ``jaws_rigid`` keeps them at 0. That instant is the trace's t0, the first
  instant of contact of the paper.

Every name comes from the model description (:class:`~berthcli.io.model_spec.ModelSpec`); the
sensors the generator reads are the MJCF's own when it has them, else added before compiling.
"""

from __future__ import annotations

import hashlib
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import mujoco
import numpy as np

from berthcli.errors import BerthError, ComputationError
from berthcli.io.model_spec import BUNDLED, DEFAULT_DT, SHIPPED, SUBTREE_COM, ModelSpec

CLAMPS = ("sx", "dx")
TOWARDS_BAR = {"sx": 1.0, "dx": -1.0}  # sx sits on the -x side of the bar (e_j of docs/models.md)

SOLIMP = (1e-4, 1e-4, 0.001, 0.5, 2.0)  # smallest impedance: the force is the spring-damper
NOSLIP_ITERATIONS = 20  # notes: 5, which leaves a stick creep of ~1e-6 m/s; 20 leave ~8e-8
NOSLIP_TOLERANCE = 1e-10  # MuJoCo's default 1e-6 ends the sweeps early
DEFAULT_PRELOAD = BUNDLED.preload  # N per clamp; the bundled scenarios' hold_sx/hold_dx assume it
DEFAULT_SETTLE = 0.02  # s at rest before the velocities are imposed

MASS_TOL = 1e-9  # relative: the scenario's [masses] must be the model's
CONTACT_DATA = 395  # data="found force dist linvel angvel" of a contact sensor (bit mask)
CONTACT_FIELDS = {"found": slice(0, 1), "force": slice(1, 4), "dist": slice(4, 5),
                  "linvel": slice(5, 8), "angvel": slice(8, 11)}  # in that order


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


def sensor_roles(spec: ModelSpec) -> dict[str, tuple]:
    """The sensors the generator reads, by role: (type, objtype, objname, reftype, refname,
    intprm). ``ee_*`` is the recorded end-effector point, ``arm_vel`` the arm subtree's centre
    of mass velocity (the lumped end-effector's momentum), ``clamp_*`` the pad-bar contact."""
    s, o = mujoco.mjtSensor, mujoco.mjtObj
    body, none, geom = o.mjOBJ_BODY, o.mjOBJ_UNKNOWN, o.mjOBJ_GEOM
    roles: dict[str, tuple] = {}
    for role, name in (("chaser", spec.chaser), ("target", spec.target)):
        roles[f"{role}_pos"] = (s.mjSENS_FRAMEPOS, body, name, none, "", (0, 0, 0))
        roles[f"{role}_vel"] = (s.mjSENS_FRAMELINVEL, body, name, none, "", (0, 0, 0))
    if spec.ee_point == SUBTREE_COM:
        roles["ee_pos"] = (s.mjSENS_SUBTREECOM, body, spec.ee_root, none, "", (0, 0, 0))
        roles["ee_vel"] = (s.mjSENS_SUBTREELINVEL, body, spec.ee_root, none, "", (0, 0, 0))
    else:
        roles["ee_pos"] = (s.mjSENS_FRAMEPOS, body, spec.ee_point, none, "", (0, 0, 0))
        roles["ee_vel"] = (s.mjSENS_FRAMELINVEL, body, spec.ee_point, none, "", (0, 0, 0))
    roles["arm_vel"] = (s.mjSENS_SUBTREELINVEL, body, spec.ee_root, none, "", (0, 0, 0))
    if spec.rates:  # world-frame angular velocities; the end-effector's is its gripper's
        for role, name in (("chaser", spec.chaser), ("target", spec.target),
                           ("ee", spec.rigid_root)):
            roles[f"{role}_w"] = (s.mjSENS_FRAMEANGVEL, body, name, none, "", (0, 0, 0))
    for clamp, pad in zip(CLAMPS, spec.pads, strict=True):
        roles[f"clamp_{clamp}"] = (s.mjSENS_CONTACT, geom, pad, geom, spec.bar,
                                   (CONTACT_DATA, 1, 1))  # reduce = mindist, num = 1
    return roles


def compile_model(spec: ModelSpec) -> tuple[mujoco.MjModel, bytes, dict[str, str]]:
    """The compiled model, its XML bytes and the sensor name of each role: the MJCF's own
    sensor when it has one of that kind on those objects, else one added (``berth_<role>``)."""
    path = Path(spec.mjcf)
    try:
        xml = path.read_bytes()
    except OSError as exc:
        raise BerthError(f"{path}: cannot read the MJCF: {exc.strerror or exc}") from None
    try:
        # a shipped model from its text: the compiled model must not depend on the checkout
        mj = (mujoco.MjSpec.from_string(xml.decode("utf-8")) if spec.name in SHIPPED
              else mujoco.MjSpec.from_file(str(path)))
    except (ValueError, UnicodeDecodeError) as exc:
        raise BerthError(f"{path}: not a model MuJoCo can read: "
                         f"{' '.join(str(exc).split())}") from None
    where = path.name if spec.name in SHIPPED else str(path)
    bodies = [spec.chaser, spec.target, spec.ee_root, spec.rigid_root, *spec.jaws]
    for kind, name in ([("body", n) for n in bodies]
                       + [("body", spec.ee_point)] * (spec.ee_point != SUBTREE_COM)
                       + [("geom", n) for n in (*spec.pads, spec.bar)]):
        if (mj.body(name) if kind == "body" else mj.geom(name)) is None:
            raise BerthError(f"{where}: no {kind} named {name!r}")
    names: dict[str, str] = {}
    taken = {sn.name for sn in mj.sensors}
    for role, (kind, objtype, objname, reftype, refname, intprm) in sensor_roles(spec).items():
        for sn in mj.sensors:
            if (sn.type == kind and sn.objtype == objtype and sn.objname == objname
                    and sn.reftype == reftype and sn.refname == refname
                    and tuple(int(v) for v in sn.intprm) == intprm):
                names[role] = sn.name
                break
        else:
            name = f"berth_{role}"
            while name in taken:
                name += "_"
            mj.add_sensor(name=name, type=kind, objtype=objtype, objname=objname,
                          reftype=reftype, refname=refname, intprm=list(intprm))
            taken.add(name)
            names[role] = name
    try:
        model = mj.compile()
    except ValueError as exc:  # e.g. a sensor on a body the MJCF does not have
        raise BerthError(f"{path}: does not compile with the names of the model description: "
                         f"{' '.join(str(exc).split())}") from None
    return model, xml, names


def set_clamp(m: mujoco.MjModel, pair: int, k: float, c: float, a_hat: float, dt: float,
              mu: float) -> None:
    """One pad-bar pair as the spring-damper F = k Δ + c Δ̇ (module docstring: the direct
    solref scaled by Â, the smallest impedance, friction cancelling the slip within a step)."""
    m.pair_solref[pair] = (-k * a_hat, -c * a_hat)
    m.pair_solimp[pair] = SOLIMP
    m.pair_solreffriction[pair] = (-1.0, -SOLIMP[0] / dt)
    m.pair_friction[pair, 0:2] = mu


class BerthingModel:
    """The compiled scene, its ids and the applied settings; ``data`` holds the current state."""

    def __init__(self, settings: ModelSettings, spec: ModelSpec = BUNDLED) -> None:
        self.spec = spec
        self.where = str(spec.mjcf) if spec.name not in SHIPPED else Path(spec.mjcf).name
        self.model, xml, self.sensor_names = compile_model(spec)
        self.xml_sha256 = sha256_bytes(xml)
        self.settings = settings
        m = self.model
        body_names = {spec.chaser, spec.target, spec.ee_root, spec.rigid_root, *spec.jaws}
        if spec.ee_point != SUBTREE_COM:
            body_names.add(spec.ee_point)
        self.body = {n: self._id(mujoco.mjtObj.mjOBJ_BODY, n) for n in body_names}
        self.jaw_body = dict(zip(CLAMPS, spec.jaws, strict=True))
        self.pad = dict(zip(CLAMPS, spec.pads, strict=True))
        self.geom = {n: self._id(mujoco.mjtObj.mjOBJ_GEOM, n) for n in (*spec.pads, spec.bar)}
        self.pair = {j: self._id(mujoco.mjtObj.mjOBJ_PAIR, p)
                     for j, p in zip(CLAMPS, spec.pairs, strict=True)}
        self.jaw_joint = {j: self._jaw_hinge(j) for j in CLAMPS}
        self.motor = {j: self._motor(j, a) for j, a in zip(CLAMPS, spec.motors, strict=True)}
        self.arm_joints = self.hinge_chain()
        self.arm_dofs = [int(m.jnt_dofadr[j]) for j in self.arm_joints]
        self.jaw_dofs = [int(m.jnt_dofadr[self.jaw_joint[j]]) for j in CLAMPS]
        self.free_dof = {}
        for b in (spec.chaser, spec.target):
            jnt = int(m.body_jntadr[self.body[b]])
            if jnt < 0 or m.jnt_type[jnt] != mujoco.mjtJoint.mjJNT_FREE:
                raise BerthError(f"{self.where}: body {b!r} must be free-floating (a free joint)")
            self.free_dof[b] = int(m.jnt_dofadr[jnt])
        self.masses = (
            float(m.body_mass[self.body[spec.chaser]]),
            float(m.body_mass[self.body[spec.target]]),
            float(m.body_subtreemass[self.body[spec.ee_root]]),
        )
        self.lever = ({j: self._jaw_lever(j) for j in CLAMPS} if spec.jaw_torque == "lever"
                      else {})
        self.a_hat = {j: float(m.body_invweight0[self.body[self.jaw_body[j]], 0]
                               + m.body_invweight0[self.body[spec.target], 0]) for j in CLAMPS}
        self._apply(settings)
        self.data = mujoco.MjData(m)
        self.theta0: dict[str, float] = {}
        self.torque: dict[str, float] = {}

    # -- construction --------------------------------------------------------------------------
    def _id(self, kind: mujoco.mjtObj, name: str) -> int:
        i = mujoco.mj_name2id(self.model, kind, name)
        if i < 0:
            what = kind.name.split("_", 1)[1].lower()
            raise BerthError(f"{self.where}: no {what} named {name!r}")
        return int(i)

    def _jaw_hinge(self, clamp: str) -> int:
        """The one hinge joint of a jaw body."""
        m, name = self.model, self.jaw_body[clamp]
        b = self.body[name]
        joints = [int(m.body_jntadr[b]) + i for i in range(int(m.body_jntnum[b]))]
        if len(joints) != 1 or m.jnt_type[joints[0]] != mujoco.mjtJoint.mjJNT_HINGE:
            raise BerthError(f"{self.where}: jaw body {name!r} must have exactly one hinge joint")
        return joints[0]

    def _motor(self, clamp: str, name: str) -> int:
        """The jaw's actuator: a torque on its hinge."""
        m = self.model
        a = self._id(mujoco.mjtObj.mjOBJ_ACTUATOR, name)
        if (m.actuator_trntype[a] != mujoco.mjtTrn.mjTRN_JOINT
                or int(m.actuator_trnid[a, 0]) != self.jaw_joint[clamp]):
            raise BerthError(f"{self.where}: actuator {name!r} must act on the hinge of jaw "
                             f"{self.jaw_body[clamp]!r}")
        return a

    def hinge_chain(self) -> list[int]:
        """The arm's joints, root to tip: every joint of the bodies from ``ee_root`` down to
        ``rigid_root``, which must be six hinges (the Jacobian solves of the initial state)."""
        m, spec = self.model, self.spec
        root, tip = self.body[spec.ee_root], self.body[spec.rigid_root]
        chain = [tip]
        while chain[-1] != root:
            parent = int(m.body_parentid[chain[-1]])
            if parent == 0:
                raise BerthError(f"{self.where}: body {spec.rigid_root!r} does not hang below "
                                 f"{spec.ee_root!r}: no arm chain between them")
            chain.append(parent)
        joints = [int(m.body_jntadr[b]) + i for b in reversed(chain)
                  for i in range(int(m.body_jntnum[b]))]
        if len(joints) != 6 or any(m.jnt_type[j] != mujoco.mjtJoint.mjJNT_HINGE for j in joints):
            raise BerthError(f"{self.where}: the arm from {spec.ee_root!r} to "
                             f"{spec.rigid_root!r} has {len(joints)} joints; six hinges needed")
        return joints

    def _jaw_lever(self, clamp: str) -> float:
        """Lever L from the jaw hinge to the pad's contact point, with the layout it relies on
        (``jaw_torque = "lever"``, the bundled model).

        θ0 = asin(P/(kL)) and the torque P L cos θ0 assume that turning the jaw moves the contact
        point along the clamp normal x: hinge axis along z, and the contact point (pad centre
        plus one radius towards the bar) on the hinge's x, so also no tangential slip is needed
        when the gripper moves along x relative to the bar (the jaw just turns).
        """
        m = self.model
        jnt = self.jaw_joint[clamp]
        pad = self.geom[self.pad[clamp]]
        radius = float(m.geom_size[pad, 0])
        contact = (m.geom_pos[pad] + np.array([TOWARDS_BAR[clamp] * radius, 0.0, 0.0])
                   - m.jnt_pos[jnt])
        axis = m.jnt_axis[jnt]
        body_quat = m.body_quat[self.body[self.jaw_body[clamp]]]
        if (m.geom_type[pad] != mujoco.mjtGeom.mjGEOM_SPHERE or abs(contact[0]) > 1e-12
                or abs(contact[2]) > 1e-12 or abs(abs(axis[2]) - 1) > 1e-12
                or abs(body_quat[0] - 1) > 1e-15):
            raise BerthError(
                f"{self.where}: jaw {self.jaw_body[clamp]}: jaw_torque \"lever\" needs a sphere "
                "pad whose contact point lies on the hinge's x, a hinge axis along z and an "
                "unrotated jaw frame (\"moment\" takes any layout)"
            )
        return float(abs(contact[1]))

    def _apply(self, s: ModelSettings) -> None:
        """Set timestep, solver and per-clamp contact parameters on the compiled model."""
        m = self.model
        if m.opt.integrator != mujoco.mjtIntegrator.mjINT_IMPLICITFAST:
            raise BerthError(f"{self.where}: integrator must be implicitfast")
        if m.opt.cone != mujoco.mjtCone.mjCONE_ELLIPTIC:
            raise BerthError(f"{self.where}: cone must be elliptic")
        if m.opt.enableflags & mujoco.mjtEnableBit.mjENBL_DIAGEXACT:
            raise BerthError(f"{self.where}: diagexact would make Â pose-dependent")
        m.opt.timestep = s.dt
        m.opt.noslip_iterations = s.noslip_iterations
        m.opt.noslip_tolerance = s.noslip_tolerance
        for i, clamp in enumerate(CLAMPS):
            set_clamp(m, self.pair[clamp], s.k[i], s.c[i], self.a_hat[clamp], s.dt, s.mu)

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
        for i, clamp in enumerate(CLAMPS):
            p = self.pair[clamp]
            clamps[clamp] = {
                "pair": self.spec.pairs[i],
                "geoms": [self.pad[clamp], self.spec.bar],
                "k": self.settings.k[i],
                "c": self.settings.c[i],
                "a_hat": self.a_hat[clamp],
                "solref": [float(v) for v in m.pair_solref[p]],
                "solimp": [float(v) for v in m.pair_solimp[p]],
                "solreffriction": [float(v) for v in m.pair_solreffriction[p]],
                "friction": [float(v) for v in m.pair_friction[p]],
                "condim": int(m.pair_dim[p]),
                "jaw_lever": self.lever.get(clamp, self.jaw_lever_at_start(clamp)),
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

    def jaw_lever_at_start(self, clamp: str) -> float | None:
        """The normal force's lever about the hinge axis at the jaw's start angle (torque /
        preload), when the grasp has been made."""
        tau = self.torque.get(clamp)
        return None if tau is None else abs(tau) / self.settings.preload

    def check_masses(self, masses: tuple[float, float, float], where: str) -> None:
        """The scenario's [masses] must be the model's: the model's geometry is built for them."""
        for name, want, have in zip(("chaser", "target", "ee"), masses, self.masses, strict=True):
            if abs(want - have) > MASS_TOL * have:
                raise BerthError(
                    f"{where}: [masses] {name} = {want:g} kg, but the multibody model "
                    f"({self.where}) has {have:g} kg; the reference model's masses are fixed"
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
            # the jaws close further along the bar: the target sits the other way
            axis, sign = self._bar_axis()
            adr = m.jnt_qposadr[m.body_jntadr[self.body[self.spec.target]]]
            if axis == 1 and sign > 0 and m.body_quat[self.body[self.spec.target]][0] == 1:
                d.qpos[adr + 1] -= s.grasp_offset  # as the bundled traces were made
            else:
                rot = np.zeros(9)
                mujoco.mju_quat2Mat(rot, m.body_quat[self.body[self.spec.target]])
                d.qpos[adr:adr + 3] -= sign * s.grasp_offset * rot.reshape(3, 3)[:, axis]
        for i, clamp in enumerate(CLAMPS):
            if self.spec.jaw_torque == "lever":
                ratio = s.preload / (s.k[i] * self.lever[clamp])
                if not 0.0 < ratio < 0.5:
                    raise BerthError(
                        f"preload {s.preload:g} N is not achievable with k = {s.k[i]:g} N/m"
                    )
                theta = math.asin(ratio)
                torque = s.preload * self.lever[clamp] * math.cos(theta)
            else:
                theta, torque = self._jaw_closing(clamp, s.preload / s.k[i])
            self.theta0[clamp] = theta
            self.torque[clamp] = torque
            d.qpos[m.jnt_qposadr[self.jaw_joint[clamp]]] = theta
            d.ctrl[self.motor[clamp]] = torque / float(m.actuator_gear[self.motor[clamp], 0])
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

    def _jaw_closing(self, clamp: str, depth: float) -> tuple[float, float]:
        """Jaw angle at which the pad penetrates the bar by ``depth`` (= P/k), and the hinge
        torque that holds the preload there: the moment of the pad's normal force about the
        hinge axis, a · ((C − H) × P n), from MuJoCo's contact point C and normal n, the hinge
        anchor H and axis a (any layout), plus the hinge's own spring if it has one."""
        m, d, s = self.model, self.data, self.settings
        jaw = self.jaw_body[clamp]
        jnt = self.jaw_joint[clamp]
        adr = int(m.jnt_qposadr[jnt])
        pad, bar = self.geom[self.pad[clamp]], self.geom[self.spec.bar]
        fromto = np.zeros(6)

        def pen(theta: float) -> float:
            d.qpos[adr] = theta
            mujoco.mj_kinematics(m, d)
            return -mujoco.mj_geomDistance(m, d, pad, bar, 1.0, fromto)

        pen(0.0)
        axis = d.xaxis[jnt].copy()
        if abs(axis[0]) > 0.99:
            raise BerthError(f"{self.where}: jaw {jaw}: its hinge axis lies along x, the clamp "
                             "normal: turning it cannot press the pad onto the bar")
        h = 1e-7  # rad: the pad moves ~1e-8 m, far inside the contact's smooth range
        theta = 0.0
        for _ in range(30):
            p0 = pen(theta)
            slope = (pen(theta + h) - pen(theta - h)) / (2 * h)
            if not abs(slope) > 1e-6:  # m/rad
                raise BerthError(f"{self.where}: jaw {jaw}: turning it does not move its pad "
                                 f"{self.pad[clamp]!r} towards the bar")
            step = (depth - p0) / slope
            theta += step
            if abs(step) < 1e-15 + 1e-12 * abs(theta):
                break
        if not abs(theta) < 0.5 or not abs(pen(theta) - depth) < 1e-6 * depth:
            raise BerthError(f"{self.where}: jaw {jaw}: no jaw angle presses pad "
                             f"{self.pad[clamp]!r} {depth:.3g} m into the bar "
                             f"({self.spec.bar!r}): are they in contact at the written pose?")
        mujoco.mj_forward(m, d)
        found = [i for i in range(d.ncon)
                 if {int(d.contact[i].geom[0]), int(d.contact[i].geom[1])} == {pad, bar}]
        if not found:
            raise BerthError(f"{self.where}: jaw {jaw}: pad {self.pad[clamp]!r} makes no contact "
                             f"with {self.spec.bar!r} (a <contact><pair> of the two?)")
        con = d.contact[found[0]]
        normal = np.array(con.frame[:3]) * (1.0 if con.geom[0] == pad else -1.0)  # pad -> bar
        moment = float(axis @ np.cross(con.pos - d.xanchor[jnt], s.preload * normal))
        spring = float(m.jnt_stiffness[jnt]) * (theta - float(m.qpos_spring[adr]))
        return theta, moment + spring

    def _bar_axis(self) -> tuple[int, float]:
        """The bar's long axis (its box's longest half-size, target frame) and the sign that
        points from the grapple point towards the target's centre of mass (+1 when normal)."""
        m = self.model
        bar = self.geom[self.spec.bar]
        axis = int(np.argmax(m.geom_size[bar]))
        site = self._id(mujoco.mjtObj.mjOBJ_SITE, self.spec.grapple)
        towards = (m.body_ipos[self.body[self.spec.target]] - m.site_pos[site])[axis]
        return axis, (-1.0 if towards < 0 else 1.0)

    def offset_range(self) -> tuple[float, float]:
        """Grasp offsets (m, + towards the target's centre of mass along the bar) that keep both
        pads on the bar: the bar's extent along its long axis, less a pad radius, about the
        grapple point."""
        m = self.model
        bar, pad = self.geom[self.spec.bar], self.geom[self.spec.pads[0]]
        axis, sign = self._bar_axis()
        site = self._id(mujoco.mjtObj.mjOBJ_SITE, self.spec.grapple)
        y0 = float(m.site_pos[site][axis])
        half, centre, radius = (float(m.geom_size[bar][axis]), float(m.geom_pos[bar][axis]),
                                float(m.geom_size[pad][0]))
        lo, hi = centre - half + radius - y0, centre + half - radius - y0
        return (lo, hi) if sign > 0 else (-hi, -lo)

    def clamp_contacts(self) -> dict[str, tuple[int, float, float]]:
        """Per clamp: (contact index, normal force, dist) in the current ``data``; error if none."""
        m, d = self.model, self.data
        out = {}
        f = np.zeros(6)
        for clamp in CLAMPS:
            pad = self.geom[self.pad[clamp]]
            found = [i for i in range(d.ncon) if pad in d.contact[i].geom]
            if not found or d.contact[found[0]].efc_address < 0:
                raise ComputationError(f"clamp {clamp}: pad {self.pad[clamp]} is not in contact")
            i = found[0]
            mujoco.mj_contactForce(m, d, i, f)
            out[clamp] = (i, float(f[0]), float(d.contact[i].dist))
        return out

    def ee_velocity(self) -> np.ndarray:
        """Velocity of the recorded end-effector point in the current ``data`` (after
        mj_forward)."""
        m, d = self.model, self.data
        if self.spec.ee_point == SUBTREE_COM:
            mujoco.mj_subtreeVel(m, d)
            return d.subtree_linvel[self.body[self.spec.ee_root]].copy()
        res = np.zeros(6)
        mujoco.mj_objectVelocity(m, d, mujoco.mjtObj.mjOBJ_BODY, self.body[self.spec.ee_point],
                                 res, 0)
        return res[3:].copy()

    def pad_normal_rates(self) -> dict[str, float]:
        """Per clamp, the penetration rate (normal velocity of the pad into the bar, m/s)."""
        d = self.data
        return {clamp: -float(d.efc_vel[d.contact[i].efc_address])
                for clamp, (i, _, _) in self.clamp_contacts().items()}

    def impose_velocities(
        self,
        v_chaser: tuple[float, float, float],
        v_target: tuple[float, float, float],
        v_ee: tuple[float, float, float],
        w_target: tuple[float, float, float] = (0.0, 0.0, 0.0),
    ) -> dict[str, float]:
        """Set the approach velocities at the current (settled) pose; reset the clock to 0.

        Chaser and target: free-joint velocities such that their centres of mass move at
        ``v_chaser``, ``v_target``; the chaser does not turn, the target turns at ``w_target``
        (rad/s, world axes). Arm joint rates from linear conditions on the Jacobians: the
        recorded end-effector point moves at ``v_ee`` (mj_jacSubtreeCom or mj_jacBodyCom), the
        gripper does not rotate (mj_jacBody); with ``pads_at_rest`` the two jaw rates are
        unknowns too and each pad's normal velocity relative to the bar is zero (mj_jac at the
        contact point along its normal), with ``jaws_rigid`` the jaw rates are 0. Returns the
        largest residuals after the fact.
        """
        m, d, spec = self.model, self.data, self.spec
        mujoco.mj_forward(m, d)
        nv = m.nv
        qvel = np.zeros(nv)
        for body, v in ((spec.chaser, v_chaser), (spec.target, v_target)):
            a = self.free_dof[body]
            qvel[a:a + 3] = v  # free joint: world-frame linear velocity, then angular
        if any(w_target):
            b = self.body[spec.target]
            a = self.free_dof[spec.target]
            w = np.asarray(w_target, dtype=np.float64)
            # the free joint's linear velocity is its frame origin's; the angular, in its frame
            qvel[a:a + 3] = np.asarray(v_target) - np.cross(w, d.xipos[b] - d.xpos[b])
            qvel[a + 3:a + 6] = d.xmat[b].reshape(3, 3).T @ w
        rigid_jaws = spec.start == "jaws_rigid"
        cols = self.arm_dofs if rigid_jaws else self.arm_dofs + self.jaw_dofs
        jee = np.zeros((3, nv))
        if spec.ee_point == SUBTREE_COM:
            mujoco.mj_jacSubtreeCom(m, d, jee, self.body[spec.ee_root])
        else:
            mujoco.mj_jacBodyCom(m, d, jee, None, self.body[spec.ee_point])
        jrot = np.zeros((3, nv))
        mujoco.mj_jacBody(m, d, None, jrot, self.body[spec.rigid_root])
        blocks = [jee, jrot]
        if not rigid_jaws:
            normal_rows = []
            for clamp, (i, _, _) in self.clamp_contacts().items():
                con = d.contact[i]
                n = np.array(con.frame[:3])
                jp_jaw, jp_bar = np.zeros((3, nv)), np.zeros((3, nv))
                mujoco.mj_jac(m, d, jp_jaw, None, con.pos, self.body[self.jaw_body[clamp]])
                mujoco.mj_jac(m, d, jp_bar, None, con.pos, self.body[spec.target])
                sign = 1.0 if con.geom[0] == self.geom[self.pad[clamp]] else -1.0  # geom1 -> 2
                normal_rows.append(sign * n @ (jp_bar - jp_jaw))
            blocks.append(np.array(normal_rows))
        rows = np.vstack(blocks)
        rhs = np.concatenate([np.asarray(v_ee) - jee @ qvel, -jrot @ qvel, -rows[6:] @ qvel])
        system = rows[:, cols]
        if np.linalg.cond(system) > 1e8:
            raise ComputationError("arm Jacobian is singular at the grasp pose")
        qvel[cols] = np.linalg.solve(system, rhs)
        d.qvel[:] = qvel
        d.time = 0.0
        mujoco.mj_forward(m, d)
        res = np.zeros(6)
        mujoco.mj_objectVelocity(m, d, mujoco.mjtObj.mjOBJ_BODY, self.body[spec.rigid_root],
                                 res, 0)
        out = {"ee_velocity_error": float(np.max(np.abs(self.ee_velocity() - np.asarray(v_ee)))),
               "gripper_angular_velocity": float(np.max(np.abs(res[:3])))}
        if rigid_jaws:
            out["jaw_rate"] = float(np.max(np.abs(d.qvel[self.jaw_dofs])))
        else:
            out["pad_normal_velocity"] = max(abs(v) for v in self.pad_normal_rates().values())
        if max(out.values()) > 1e-9:
            raise ComputationError(f"could not impose the initial velocities: residuals {out}")
        return out
