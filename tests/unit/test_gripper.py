"""Jaws of any layout (berthcli/models/gripper.py): the levers the free-running clamps use,
held against MuJoCo's kinematics and generalised forces for a tilted jaw whose contact point is
off its hinge's plane; the config and MJCF readers; the grasp couple's share on each jaw."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from conftest import explicit_free_running

from berthcli.errors import BerthError
from berthcli.io.config import load_scenario
from berthcli.models import grasp
from berthcli.models import jaws as jm
from berthcli.models.gripper import Jaw

ROOT = Path(__file__).resolve().parents[2]
# A jaw that breaks the bundled conventions: a tilted hinge axis, the pad's centre on the hinge
# line with its contact point 6 mm beyond the hinge's plane, the centre of mass off the lever
BODY = np.array([-0.03, 0.01, 0.02])  # the jaw body's frame in the (fixed) gripper's
HINGE, AXIS = np.array([0.004, -0.05, 0.003]), np.array([0.2, 0.1, -1.0])
PAD, RADIUS = np.array([-0.008, 0.04, 0.001]), 0.006
COM, MASS, DIAG = np.array([0.002, 0.02, 0.001]), 0.3, np.array([1e-4, 2e-4, 3e-4])
TILTED_XML = f"""
<mujoco>
  <option gravity="0 0 0"/>
  <worldbody>
    <body name="gripper">
      <inertial pos="0 0 0" mass="1" diaginertia="0.01 0.01 0.01"/>
      <body name="jaw" pos="{' '.join(map(str, BODY))}">
        <joint name="hinge" type="hinge" pos="{' '.join(map(str, HINGE))}"
               axis="{' '.join(map(str, AXIS))}"/>
        <inertial pos="{' '.join(map(str, COM))}" mass="{MASS}"
                  diaginertia="{' '.join(map(str, DIAG))}"/>
        <geom name="pad" type="sphere" size="{RADIUS}" pos="{' '.join(map(str, PAD))}"/>
      </body>
    </body>
  </worldbody>
</mujoco>
"""
UNIT = AXIS / np.linalg.norm(AXIS)
TILTED = Jaw(closing=1.0, hinge=tuple(BODY + HINGE), axis=tuple(AXIS), pad=tuple(BODY + PAD),
             pad_radius=RADIUS, com=tuple(BODY + COM), mass=MASS,
             inertia=float(UNIT @ (DIAG * UNIT)))


@pytest.fixture(scope="module")
def tilted():
    mujoco = pytest.importorskip("mujoco")
    model = mujoco.MjModel.from_xml_string(TILTED_XML)
    return mujoco, model, mujoco.MjData(model)


def _posed(tilted, phi: float):
    mujoco, model, data = tilted
    data.qpos[0] = phi
    mujoco.mj_forward(model, data)
    return data


def test_the_tilted_jaw_breaks_the_bundled_conventions():
    assert TILTED.problem() is None and TILTED.lever > 0.0
    offset = abs((TILTED.contact - np.asarray(TILTED.hinge)) @ np.cross(UNIT, [1.0, 0, 0]))
    assert np.linalg.norm(TILTED.friction) * TILTED.lever > 5e-3  # friction has a lever
    assert offset > 0.0 and TILTED.curl != 0.0


@pytest.mark.parametrize("phi", [-0.03, -0.01, 0.004, 0.02])
def test_the_closing_is_mujocos_exactly_and_the_models_to_third_order(tilted, phi):
    mujoco, model, _ = tilted
    pad = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, "pad")
    x0 = _posed(tilted, 0.0).geom_xpos[pad, 0].copy()
    moved = _posed(tilted, phi).geom_xpos[pad, 0] - x0  # C = P + e rho x moves with P
    assert TILTED.exact_closing(phi) == pytest.approx(moved, abs=1e-15)
    s = TILTED.lever * phi
    p = np.zeros(jm.N_PARAMS)
    p[jm.JAW[0] + jm.LEVER], p[jm.JAW[0] + jm.CURL] = TILTED.lever, TILTED.curl
    closing, ratio = jm.pad_closing(p, 0, s)
    reach = np.linalg.norm(TILTED.arm)
    assert abs(closing - moved) < 0.2 * reach * abs(phi) ** 3  # h(s) is second order
    assert abs(s - moved) > 0.3 * abs(TILTED.curl) * s * s  # the curl is not negligible here


@pytest.mark.parametrize("phi", [0.0, 0.015])
def test_the_hinge_moments_of_normal_and_friction_forces_are_mujocos(tilted, phi):
    """a . ((C - H) x f) for a pad force f at the contact point, against MuJoCo's generalised
    force of that force on the hinge (mj_applyFT); at the grasp pose the model's levers: the
    normal force -e F x has the moment -F l, friction (0, f_y, f_z) l u . f."""
    mujoco, model, _ = tilted
    data = _posed(tilted, phi)
    jaw = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, "jaw")
    pad = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, "pad")
    contact = data.geom_xpos[pad] + TILTED.closing * RADIUS * np.array([1.0, 0, 0])
    for force in ([-TILTED.closing * 120.0, 0, 0], [0, 7.0, 0], [0, 0, -5.0], [3.0, -2.0, 4.0]):
        qfrc = np.zeros(model.nv)
        mujoco.mj_applyFT(model, data, np.asarray(force, float), np.zeros(3), contact, jaw, qfrc)
        assert TILTED.hinge_moment(phi, np.asarray(force)) == pytest.approx(qfrc[0], rel=1e-12)
    if phi == 0.0:
        assert TILTED.hinge_moment(0.0, [-120.0, 0, 0]) == pytest.approx(-120.0 * TILTED.lever)
        for f in ([0, 7.0, 0], [0, 0, -5.0]):
            assert TILTED.hinge_moment(0.0, f) == pytest.approx(
                TILTED.lever * (TILTED.friction @ f[1:]), rel=1e-12)


def test_the_jaws_inertia_and_centre_of_mass_motion_are_mujocos(tilted):
    mujoco, model, _ = tilted
    data = _posed(tilted, 0.0)
    full = np.zeros((model.nv, model.nv))
    mujoco.mj_fullM(model, data, full)
    assert TILTED.hinge_inertia == pytest.approx(full[0, 0], rel=1e-12)
    jacp = np.zeros((3, model.nv))
    jaw = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, "jaw")
    mujoco.mj_jac(model, data, jacp, None, data.xipos[jaw], jaw)
    np.testing.assert_allclose(TILTED.lever * TILTED.gamma, jacp[:, 0], atol=1e-15)


def test_the_bundled_layout_keeps_its_levers():
    """The old keys (lever, com_distance, pad_radius) read as the bundled layout: the contact
    point in the hinge's plane (no friction moment), curl rho / L^2, gamma (d / L) e x."""
    jaw = Jaw.bundled(-1.0, lever=0.08, mass=0.5, com_distance=0.04, inertia=2.8333e-4,
                      damping=0.05, com=(0.02, 0.1, 0.0), pad_radius=0.005)
    assert jaw.lever == pytest.approx(0.08) and jaw.problem() is None
    np.testing.assert_allclose(jaw.friction, 0.0, atol=1e-17)
    assert jaw.curl == pytest.approx(0.005 / 0.08**2)
    np.testing.assert_allclose(jaw.gamma, [-0.5, 0.0, 0.0], atol=1e-15)
    assert jaw.hinge_inertia == pytest.approx(2.8333e-4 + 0.5 * 0.04**2)


def test_the_bundled_mjcf_reads_as_the_old_keys_do():
    from berthcli.io.mjcf import read_geometry
    from berthcli.multibody import MODEL_XML

    geometry = read_geometry(MODEL_XML)
    for jaw in geometry.jaws:
        old = Jaw.bundled(jaw.closing, lever=0.08, mass=0.5, com_distance=0.04,
                          inertia=2.8333e-4, damping=0.05, com=jaw.com, pad_radius=0.005)
        for name in ("lever", "curl", "hinge_inertia"):
            assert getattr(jaw, name) == pytest.approx(getattr(old, name), rel=1e-12)
        np.testing.assert_allclose(jaw.friction, old.friction, atol=1e-15)
        np.testing.assert_allclose(jaw.gamma, old.gamma, atol=1e-15)


def _tilted_mjcf(tmp_path: Path, axis: str) -> Path:
    """The bundled MJCF with the sx jaw's hinge tilted (``axis``), behind the bar face."""
    from berthcli.multibody import MODEL_XML

    text = MODEL_XML.read_text()
    old = '<joint name="jaw_sx" type="hinge" axis="0 0 -1" pos="0 0 0" damping="0.05"/>'
    assert old in text
    path = tmp_path / "tilted.xml"
    path.write_text(text.replace(old, f'<joint name="jaw_sx" type="hinge" axis="{axis}" '
                                      'pos="-0.01 -0.002 0.003" damping="0.05"/>'))
    return path


def test_the_mjcf_reader_takes_a_tilted_jaw_behind_the_bar_face(tmp_path):
    from berthcli.io.mjcf import read_geometry

    sx = read_geometry(_tilted_mjcf(tmp_path, "0.1 0.2 1")).jaws[0]  # opens: read reversed
    assert sx.problem() is None and sx.lever > 0.0
    np.testing.assert_allclose(sx.unit_axis, -np.array([0.1, 0.2, 1]) / np.linalg.norm(
        [0.1, 0.2, 1]))
    assert abs(sx.friction[0]) * sx.lever > 5e-3  # its contact point is off the hinge's plane


def test_the_mjcf_reader_refuses_a_hinge_along_the_clamp_normal(tmp_path):
    from berthcli.io.mjcf import read_geometry

    with pytest.raises(BerthError, match=r"jaw body jaw_sx: the free-running clamps cannot "
                                         r"represent it: turning it does not move its pad"):
        read_geometry(_tilted_mjcf(tmp_path, "1 0 0"))


LAYOUT_KEYS = """
[geometry.jaws]
hinge_sx = {hinge_sx}
axis_sx = {axis_sx}
pad_sx = {pad_sx}
com_sx = {com_sx}
hinge_dx = {hinge_dx}
axis_dx = {axis_dx}
pad_dx = {pad_dx}
com_dx = {com_dx}
pad_radius = 0.005
mass = 0.5
inertia = 2.8333e-4
damping = 0.05
"""


def _scenario_with(tmp_path: Path, jaws: str) -> Path:
    """configs/free_running.toml with its geometry written out (the bundled MJCF's values), a
    diagonal arm, and ``jaws`` as its [geometry.jaws]."""
    return explicit_free_running(tmp_path / "scenario.toml", jaws)


def _layout_values() -> dict[str, list[float]]:
    from berthcli.io.mjcf import read_geometry
    from berthcli.multibody import MODEL_XML

    jaws = read_geometry(MODEL_XML).jaws
    return {f"{k}_{c}": list(getattr(j, k)) for j, c in zip(jaws, ("sx", "dx"), strict=True)
            for k in ("hinge", "axis", "pad", "com")}


def test_the_layout_keys_read_as_the_jaws_they_describe(tmp_path):
    """The bundled MJCF's jaws written out in the layout keys read back as the same jaws, and
    in the bundled layout's old keys as jaws with the same levers."""
    from berthcli.io.mjcf import read_geometry
    from berthcli.multibody import MODEL_XML

    jaws = read_geometry(MODEL_XML).jaws
    read = load_scenario(_scenario_with(tmp_path, LAYOUT_KEYS.format(**_layout_values())))
    assert read.geometry.jaws == jaws
    old = "\n".join(["[geometry.jaws]", "lever = 0.08", "com_distance = 0.04", "mass = 0.5",
                     "inertia = 2.8333e-4", "damping = 0.05", "pad_radius = 0.005",
                     f"com_sx = {list(jaws[0].com)}", f"com_dx = {list(jaws[1].com)}"])
    for a, b in zip(load_scenario(_scenario_with(tmp_path, old)).geometry.jaws, jaws,
                    strict=True):
        assert (a.lever, a.curl, a.hinge_inertia) == pytest.approx(
            (b.lever, b.curl, b.hinge_inertia), rel=1e-12)
        np.testing.assert_allclose(a.gamma, b.gamma, atol=1e-15)


@pytest.mark.parametrize(("edit", "message"), [
    (lambda t: t.replace("pad_radius = 0.005", "pad_radius = 0.005\nlever = 0.08"),
     r"\[geometry.jaws\] hinge_sx: give either the jaws' layout .* not both"),
    (lambda t: t.replace("axis_sx = [0.0, 0.0, -1.0]", "axis_sx = [1.0, 0.0, 0.0]"),
     r"\[geometry.jaws\] axis_sx: the sx jaw: turning it does not move its pad along x"),
    (lambda t: t.replace("axis_sx = [0.0, 0.0, -1.0]", "axis_sx = [0.0, 0.0, 1.0]"),
     r"axis_sx: the sx jaw: a positive turn about its axis opens it"),
])
def test_a_jaw_the_model_cannot_represent_is_refused_naming_the_key(tmp_path, edit, message):
    path = _scenario_with(tmp_path, edit(LAYOUT_KEYS.format(**_layout_values())))
    with pytest.raises(BerthError, match=message):
        load_scenario(path)


def test_the_grasp_couples_share_is_the_hinge_moment_of_its_pad_forces():
    """The grasp's couple G (y, z) is carried by equal and opposite pad friction forces across
    the bar's width w: f_sx = (0, -G_z, G_y) / w, f_dx = -f_sx; each jaw's generalised force is
    that force's hinge moment over its lever (so a couple about z changes X_n by 2 G_z r_x /
    (l w) when the contact points are r_x off the hinges' planes)."""
    mirror = Jaw(-1.0, (-TILTED.hinge[0] + 0.05, *TILTED.hinge[1:]), (-AXIS[0], AXIS[1], -AXIS[2]),
                 (-TILTED.pad[0] + 0.05, *TILTED.pad[1:]), RADIUS,
                 (-TILTED.com[0] + 0.05, *TILTED.com[1:]), MASS, TILTED.inertia)
    jaws = (TILTED, mirror)
    assert mirror.problem() is None
    p = jm.jaws_vector(np.ones(jm.ext.N_PARAMS), jaws, (100.0, 100.0))
    width = mirror.contact[0] - TILTED.contact[0]
    assert p[jm.WIDTH] == pytest.approx(width)
    gy, gz = 3.0, -8.0
    f_sx = np.array([0.0, -gz, gy]) / width
    q = grasp.grasp_jaw_forces(np.zeros(jm.N_STATE), p, gy, gz)
    for jaw, f, share in zip(jaws, (f_sx, -f_sx), q, strict=True):
        assert share == pytest.approx(jaw.hinge_moment(0.0, f) / jaw.lever, rel=1e-12)


@pytest.mark.parametrize("jaw", [TILTED, Jaw.bundled(1.0, 0.08, 0.5, 0.04, 2.8e-4)],
                         ids=["tilted", "bundled"])
def test_the_friction_levers_turn_as_the_exact_hinge_moment(jaw):
    """u(s) = u + u' s is the exact hinge moment of a unit pad friction force (y and z) at the
    turn phi = s / l, per unit l, to second order: the error falls at least 4 x per halving of s
    (8 x for the bundled layout, whose s^2 term vanishes), far below what the pose's levers miss
    (the turn itself)."""
    errors, missed = [], []
    for s in (4e-3, 2e-3, 1e-3):
        for axis in (1, 2):
            f = np.zeros(3)
            f[axis] = 1.0
            exact = jaw.hinge_moment(s / jaw.lever, f) / jaw.lever
            errors.append(abs(jaw.friction[axis - 1] + jaw.turn[axis - 1] * s - exact))
            missed.append(abs(jaw.friction[axis - 1] - exact))
    errors = np.array(errors).reshape(3, 2).max(axis=1)
    assert errors[0] / errors[1] > 3.9 and errors[1] / errors[2] > 3.9
    assert errors.max() < 0.02 * max(missed)


def _foreign_like(tmp_path: Path, ee_point: str = "") -> Path:
    """A free-running scenario with the tilted jaw and its mirror (contact points 6 mm off the
    hinges' planes), a grasp spring-damper, and ``ee_point``."""
    mirror = {"hinge_dx": [-TILTED.hinge[0] + 0.05, *TILTED.hinge[1:]],
              "axis_dx": [-AXIS[0], AXIS[1], -AXIS[2]],
              "pad_dx": [-TILTED.pad[0] + 0.05, *TILTED.pad[1:]],
              "com_dx": [-TILTED.com[0] + 0.05, *TILTED.com[1:]]}
    values = {"hinge_sx": list(TILTED.hinge), "axis_sx": list(AXIS), "pad_sx": list(TILTED.pad),
              "com_sx": list(TILTED.com), **mirror}
    values = {k: [float(x) for x in v] for k, v in values.items()}
    jaws = LAYOUT_KEYS.format(**values).replace("pad_radius = 0.005", f"pad_radius = {RADIUS}")
    path = _scenario_with(tmp_path, jaws)
    text = path.read_text().replace("[extended]\n", "[extended]\ngrasp = true\nK_g = [2.0e3, "
                                    "5.0e3, 2.0e4]\nC_g = [1.0, 2.0, 5.0]\n", 1)
    text = text.replace("[extended.bounds]\n", "[extended.bounds]\nK_g = [1.0, 1.0e6]\n"
                        "C_g = [1.0e-3, 1.0e3]\n", 1)
    if ee_point:
        text = text.replace("[geometry]\n", f"[geometry]\nee_point = {ee_point}\n", 1)
    path.write_text(text.replace('slip_axes = "yz"', 'slip_axes = "yz"\ntorsion = 0.004', 1))
    return path


@pytest.mark.parametrize("trace", ["mb_1mms_long", "mb_3mms"])
def test_momentum_is_conserved_with_friction_moments_on_the_hinges(tmp_path, trace):
    """Friction loads the hinges (the contact points are off the hinges' planes), the grasp's
    couple turns the jaws, the jaws start with the trace's pad rates: total linear and angular
    momentum stay conserved to 1e-12 through the stick-slip switches."""
    from berthcli.integrate.solvers import solve
    from berthcli.io.traces import read_trace
    from berthcli.simulation import setup

    scenario = load_scenario(_foreign_like(tmp_path))
    run = setup(scenario, read_trace(ROOT / f"reference_data/{trace}.csv"), model="extended")
    p = run.problem.p
    assert p[jm.WIDTH] > 0.0 and np.abs(p[jm.JAW[0] + jm.FRIC : jm.JAW[0] + jm.FRIC + 2]).max() > 0
    res = solve(run.problem, "kernel", rtol=1e-6, atol=1e-10)
    assert res.stats["switches"] >= 1
    lin, ang = jm.momentum(res.y, p)
    assert np.abs(lin - lin[0]).max() <= 1e-12 * np.abs(lin[0]).max()
    assert np.abs(ang - ang[0]).max() <= 1e-12 * np.abs(lin[0]).max()


@pytest.mark.parametrize("ee_point", ["", "[0.01, 0.12, -0.02]"])
def test_the_pads_start_with_the_traces_normal_rates(tmp_path, ee_point):
    """A trace whose first pen_rate is not zero (the jaws rigid with the gripper at t0): the
    model's pads start with those rates, and its ee channels with the trace's velocity, for
    the whole centre of mass and for a point rigid with the gripper; the meta says so."""
    from berthcli.io.traces import read_trace
    from berthcli.simulation import PADS_FROM_TRACE, setup, simulate, trace_states

    trace = read_trace(ROOT / "reference_data/mb_3mms.csv")
    data = {c: v.copy() for c, v in trace.data.items()}
    rel = data["ee_vx"][0] - data["target_vx"][0]  # the pads moving with the gripper
    data["pen_rate_sx"][0], data["pen_rate_dx"][0] = rel, -rel
    from berthcli.io.traces import Trace

    rigid = Trace(data, trace.meta, trace.path)
    scenario = load_scenario(_foreign_like(tmp_path, ee_point))
    run = setup(scenario, rigid, model="extended")
    y0 = run.problem.y0
    rates = jm.penetrations(y0, run.problem.p)[2:]
    np.testing.assert_allclose(rates, [rel, -rel], rtol=1e-12)
    start = trace_states(run.problem, y0[None, :])[0]
    np.testing.assert_allclose(start[9:], rigid.velocities()[0], rtol=1e-12, atol=1e-18)
    np.testing.assert_allclose(start[:9], 0.0, atol=1e-18)
    # the pads close at the gripper's rate: the jaws start rigid with it, not at rest on the bar
    np.testing.assert_allclose(y0[jm.SD : jm.SD + 2], 0.0, atol=1e-15 * abs(rel))
    at_rest = setup(scenario, trace, model="extended").problem.y0
    np.testing.assert_allclose(jm.penetrations(at_rest, run.problem.p)[2:], 0.0, atol=1e-15)
    assert abs(at_rest[jm.SD]) > 0.5 * abs(rel)
    sim, _ = simulate(scenario, rigid, model="extended", t_end=float(rigid.t[5]))
    assert sim.meta["pad_rates_t0"] == PADS_FROM_TRACE


def _with_rates(trace, rates: dict[str, float]):
    from berthcli.io.traces import Trace

    data = {c: v.copy() for c, v in trace.data.items()}
    for c, w in rates.items():
        data[c] = np.full(len(trace), w)
    return Trace(data, trace.meta, trace.path)


def test_a_traces_angular_velocities_are_read_and_written(tmp_path):
    from berthcli.io.columns import RATE_COLUMNS
    from berthcli.io.traces import read_trace

    trace = _with_rates(read_trace(ROOT / "reference_data/mb_1mms.csv"),
                        {"target_wx": 1e-3, "target_wy": -2e-3, "target_wz": 3e-3})
    trace.write(tmp_path / "spin.csv")
    back = read_trace(tmp_path / "spin.csv")
    np.testing.assert_array_equal(back.angular_velocities()[:, 3:6],
                                  [[1e-3, -2e-3, 3e-3]] * len(back))
    np.testing.assert_array_equal(back.angular_velocities()[:, [0, 1, 2, 6, 7, 8]], 0.0)
    assert back.meta["units"]["target_wx"] == "rad/s"
    assert [c for c in back.meta["columns"] if c in RATE_COLUMNS] == ["target_wx", "target_wy",
                                                                      "target_wz"]


def test_a_body_with_part_of_its_angular_velocity_is_refused():
    from berthcli.io.traces import read_trace

    with pytest.raises(BerthError, match=r"column target_wz is missing: a body's angular "
                                         r"velocity needs all three of target_wx, target_wy, "
                                         r"target_wz, or none"):
        _with_rates(read_trace(ROOT / "reference_data/mb_1mms.csv"),
                    {"target_wx": 1e-3, "target_wy": -2e-3})


@pytest.mark.parametrize("penetration", ["model", "trace"])
def test_the_bodies_start_with_the_traces_angular_velocities(tmp_path, penetration):
    """The first sample's angular velocities are the start state's rotation rates (the target
    turning at t0), and the recorded point rigid with the gripper starts with the trace's
    velocity also while the end-effector turns."""
    from berthcli.io.traces import read_trace
    from berthcli.simulation import setup, trace_states

    spin = {"chaser_wx": 1e-4, "chaser_wy": 0.0, "chaser_wz": -2e-4, "target_wx": 1.5e-3,
            "target_wy": -2e-3, "target_wz": 3e-3, "ee_wx": -1e-3, "ee_wy": 2e-3, "ee_wz": 5e-4}
    trace = _with_rates(read_trace(ROOT / "reference_data/mb_3mms.csv"), spin)
    scenario = load_scenario(_foreign_like(tmp_path, "[0.01, 0.12, -0.02]"))
    run = setup(scenario, trace, model="extended", penetration=penetration)
    y0 = run.problem.y0
    np.testing.assert_array_equal(y0[27:36], list(spin.values()))
    start = trace_states(run.problem, y0[None, :])[0]
    np.testing.assert_allclose(start[9:], trace.velocities()[0], rtol=1e-12, atol=1e-18)
    if penetration == "model":
        np.testing.assert_allclose(jm.penetrations(y0, run.problem.p)[2:], 0.0, atol=1e-15)


def _foreign_like_problem(tmp_path, trace="mb_3mms"):
    from berthcli.io.traces import read_trace
    from berthcli.simulation import setup

    return setup(load_scenario(_foreign_like(tmp_path)),
                 read_trace(ROOT / f"reference_data/{trace}.csv"), model="extended").problem


@pytest.mark.parametrize("axes", [(1.0, 0.0, 0.0), (0.0, 1.0, 0.0), (0.3, -0.5, 0.8)])
def test_the_grasps_couple_stays_inside_the_pads_friction_cone(tmp_path, axes):
    """The couple the pads carry is the spring-damper's for small twists and on the edge of the
    pads' joint cone, |G / cap| = 1 with cap = (mu_t N, mu_d N w/2, mu_d N w/2), along the
    spring-damper's direction for large ones (docs/models.md, "Friction at the pads")."""
    p = _foreign_like_problem(tmp_path).p
    assert p[jm.TORSION] == 0.004 and p[jm.WIDTH] > 0.0
    n_total = 200.0
    cap = np.array([0.004, p[jm.ext.MUD] * p[jm.WIDTH] / 2, p[jm.ext.MUD] * p[jm.WIDTH] / 2])
    cap *= n_total
    for twist in (1e-9, 1e-7, 1e-3, 1e-1):
        y = np.zeros(jm.N_STATE)
        y[jm.ext.TH3 : jm.ext.TH3 + 3] = twist * np.array(axes)
        out = np.array(grasp.grasp_couple(y, p, n_total))
        carried, linear = out[:3], out[3:]
        np.testing.assert_allclose(linear, -p[jm.ext.KG : jm.ext.KG + 3] * y[jm.ext.TH3 :
                                                                               jm.ext.TH3 + 3])
        g = np.linalg.norm(linear / cap)
        assert np.linalg.norm(carried / cap) <= 1.0 + 1e-15
        if g < 1e-3:
            np.testing.assert_allclose(carried, linear, rtol=1e-6)
        if g > 10:
            assert np.linalg.norm(carried / cap) == pytest.approx(1.0, rel=1e-8)
            np.testing.assert_allclose(carried / np.linalg.norm(carried),
                                       linear / np.linalg.norm(linear), rtol=1e-12, atol=1e-15)


def test_grasp_limit_torsion_limits_the_torsion_alone_without_memory(tmp_path):
    """``grasp_limit = "torsion"``: mu_t N tanh(G_x / mu_t N) about x, the spring-damper about y
    and z, no slip states (they stay 0 and outside the step control)."""
    p = _foreign_like_problem(tmp_path).p.copy()
    p[jm.CONE] = 0.0
    n_total, cap = 200.0, 0.004 * 200.0
    y = np.zeros(jm.N_STATE)
    y[jm.ext.TH3 : jm.ext.TH3 + 3] = (1e-3, 1e-2, 1e-2)
    y[jm.SIGMA : jm.SIGMA + 3] = 1e-3  # ignored
    out = grasp.grasp_couple(y, p, n_total)
    linear = -p[jm.ext.KG : jm.ext.KG + 3] * y[jm.ext.TH3 : jm.ext.TH3 + 3]
    assert out[0] == pytest.approx(cap * np.tanh(linear[0] / cap), rel=1e-15)
    np.testing.assert_allclose(out[1:3], linear[1:], rtol=1e-15)
    dy = np.full(jm.N_STATE, np.nan)
    grasp.slip_rates(y, p, n_total, dy)
    assert np.all(dy[jm.SIGMA : jm.SIGMA + 3] == 0.0)
    assert np.all(np.isinf(jm.absolute_tolerances(p, 1e-10)[jm.SIGMA : jm.SIGMA + 3]))


def test_a_slip_of_the_grasp_stays_where_it_went(tmp_path):
    """A target spun against the hand about the clamp normal: the pads carry at most their
    torsion, the twist grows far beyond what the spring could hold inside the cone, and what the
    spring holds at the end is within it: the rest is slip sigma (memory), not spring."""
    from dataclasses import replace

    from berthcli.integrate.solvers import solve

    problem = _foreign_like_problem(tmp_path, "mb_1mms_long")
    p, y0 = problem.p, problem.y0.copy()
    y0[jm.ext.W2] += 0.05  # rad/s about x
    problem = replace(problem, y0=y0, t=problem.t[problem.t <= problem.t[0] + 0.1])
    y = solve(problem, "kernel", rtol=1e-6, atol=1e-10).y
    n_total = np.array([sum(jm.clamp_forces(row, p)) for row in y])
    carried = np.array([grasp.grasp_couple(row, p, n)[0]
                        for row, n in zip(y, n_total, strict=True)])
    cap = 0.004 * n_total
    twist = y[:, jm.ext.TH3] - y[:, jm.ext.TH2]
    elastic = twist - y[:, jm.SIGMA]
    assert np.all(np.abs(carried) <= cap * (1 + 1e-15))
    assert abs(twist[-1]) > 10 * cap[-1] / p[jm.ext.KG]
    assert abs(p[jm.ext.KG] * elastic[-1]) < 1.01 * cap[-1] + p[jm.ext.CG] * 0.05


@pytest.mark.parametrize(("pairs", "want"), [
    ('condim="4" friction="0.4 0.4 0.006 0 0"', (0.4, 0.006)),
    ('condim="3" friction="0.4 0.4 0.006 0 0"', (0.4, 0.0)),
    ('condim="4"', (1.0, 0.005)),  # MuJoCo's pair default 1 1 0.005 0.0001 0.0001
    (None, None),  # different pairs: the geoms' own friction would apply, not read
])
def test_the_pads_pair_friction_is_read_from_the_mjcf(tmp_path, pairs, want):
    """berth init's [friction] from the pads' <contact><pair>: MuJoCo's coefficient and, with
    condim >= 4, the torsional one (friction[2])."""
    from berthcli.io.mjcf import pad_friction

    second = pairs if pairs is not None else 'condim="4" friction="0.5 0.5 0.006 0 0"'
    first = pairs if pairs is not None else 'condim="4" friction="0.4 0.4 0.006 0 0"'
    xml = tmp_path / "m.xml"
    xml.write_text(f"""<mujoco><worldbody/><contact>
      <pair name="a" geom1="pad_sx" geom2="bar" {first}/>
      <pair name="b" geom1="bar" geom2="pad_dx" {second}/>
    </contact></mujoco>""")
    got = pad_friction(xml, ("pad_sx", "pad_dx"))
    assert (None if got is None else (got.mu, got.torsion)) == want


def test_a_pads_pair_friction_that_is_not_a_number_is_one_line(tmp_path):
    from berthcli.io.mjcf import pad_friction

    xml = tmp_path / "m.xml"
    xml.write_text('<mujoco><contact><pair name="a" geom1="pad_sx" geom2="bar" '
                   'friction="0.3 x"/></contact></mujoco>')
    with pytest.raises(BerthError, match=r"m\.xml: contact pair a: friction must be numbers"):
        pad_friction(xml, ("pad_sx", "pad_dx"))

