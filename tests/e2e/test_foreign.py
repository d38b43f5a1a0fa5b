"""The foreign multibody model (berthcli/multibody/foreign.xml) through the generator that knows
none of its names, and the bundled model unchanged by the model description.

Physical facts of the foreign runs: momentum conserved, the pads meeting the bar at the relative
normal velocity at t0 (start "jaws_rigid"), the preload settled before t0, the recorded ee = the
hand's centre of mass, the contact point off the hinge plane; the explicit numbers of
configs/foreign.toml; its centre of compliance by MuJoCo and by the XML reader; a campaign on it.
"""

from __future__ import annotations

import tomllib
from pathlib import Path

import numpy as np
import pytest

mujoco = pytest.importorskip(
    "mujoco", reason='MuJoCo is the optional extra "multibody": pip install -e ".[multibody]"'
)

from conftest import assert_user_error  # noqa: E402

from berthcli.io.config import load_scenario  # noqa: E402
from berthcli.io.model_spec import FOREIGN  # noqa: E402
from berthcli.io.traces import read_trace, sha256_file  # noqa: E402
from berthcli.multibody import generate as gen  # noqa: E402
from berthcli.multibody.model import CLAMPS, BerthingModel  # noqa: E402

ROOT = Path(__file__).resolve().parents[2]
CONFIGS = ROOT / "configs"
DATA = ROOT / "reference_data"
SHORT = 0.005  # s after t0 (plus the 20 ms settle)


@pytest.fixture(scope="module", params=["foreign_a", "foreign_c"])
def short_run(request):
    scenario = load_scenario(CONFIGS / f"{request.param}.toml")
    samp = gen.sampling()
    return gen.run(scenario, SHORT, samp), samp.rows(SHORT)


def started(name: str) -> BerthingModel:
    """The foreign model of a case, grasped and with its velocities imposed (not stepped)."""
    sc = load_scenario(CONFIGS / f"{name}.toml")
    bm = BerthingModel(gen.model_settings(sc, 1e-5, FOREIGN.preload, 0.02), FOREIGN)
    bm.grasp()
    bm.impose_velocities(*sc.velocities, w_target=sc.reference.target_w)
    return bm


def test_the_bundled_traces_are_unchanged(tmp_path):
    """The bundled model is one instance of the description: its traces byte for byte."""
    gen.generate(load_scenario(CONFIGS / "paper_1mms.toml"), tmp_path, log=False)
    for name in ("mb_1mms.csv", "mb_1mms_long.csv"):
        assert (tmp_path / name).read_bytes() == (DATA / name).read_bytes(), name


def test_foreign_run_passes_the_generators_checks_and_conserves_momentum(short_run):
    r, rows = short_run
    checks = gen.check_window(r, rows)
    assert checks["momentum_drift_relative"] < 1e-8
    p = gen.momentum(r, slice(0, None))
    drift = np.max(np.linalg.norm(p - p[0], axis=1)) / np.linalg.norm(p[0])
    assert drift < 1e-8
    # the lumped momentum at t0 is the scenario's chaser and target with the arm subtree's
    sc = r.scenario
    arm_v = r.sensor("arm_vel")[0]
    want = sc.masses[0] * np.array(sc.velocities[0]) + sc.masses[1] * np.array(sc.velocities[1])
    assert np.allclose(p[0], want + sc.masses[2] * arm_v, rtol=1e-12, atol=0)
    # and the arm subtree is not the recorded point: the hand's COM moves otherwise
    assert np.allclose(r.sensor("ee_vel")[0], sc.velocities[2], rtol=0, atol=1e-15)


@pytest.mark.parametrize("name", ["foreign_a", "foreign_c"])
def test_first_sample_pen_rates_are_the_relative_normal_velocity(name):
    """jaws_rigid: the pads move with the hand, so at t0 each pad's penetration rate is the
    hand's x velocity relative to the bar's contact point (the client turning in case C),
    opposite in sign between the clamps; the trace's first row says so."""
    bm = started(name)
    m, d = bm.model, bm.data
    trace = read_trace(DATA / f"{name}_long.csv")
    hand = bm.ee_velocity()
    for clamp in CLAMPS:
        i, _, _ = bm.clamp_contacts()[clamp]
        jac = np.zeros((3, m.nv))
        mujoco.mj_jac(m, d, jac, None, d.contact[i].pos, bm.body[FOREIGN.target])
        bar = jac @ d.qvel
        e = 1.0 if clamp == "sx" else -1.0
        expected = e * (hand[0] - bar[0])
        assert abs(expected) > 1e-3
        assert trace.data[f"pen_rate_{clamp}"][0] == pytest.approx(expected, rel=0, abs=1e-6)
        assert bm.pad_normal_rates()[clamp] == pytest.approx(expected, rel=0, abs=1e-12)
    rates = [trace.data[f"pen_rate_{c}"][0] for c in CLAMPS]
    assert rates[0] == pytest.approx(-rates[1], rel=1e-9)
    assert trace.meta["multibody_model"]["start"] == "jaws_rigid"
    assert trace.meta["multibody_model"]["ee_point"] == "hand"
    assert trace.meta["source"] == "berthcli/multibody/foreign.xml"
    assert trace.meta["multibody_model"]["mjcf_sha256"] == sha256_file(FOREIGN.mjcf)
    assert trace.meta["multibody_model"]["mjcf"] == "berthcli/multibody/foreign.xml"
    # the bodies' angular velocities: the client turns at t0 in case C, the others do not
    spin = trace.angular_velocities()[0]
    np.testing.assert_allclose(spin[3:6], [1.5e-3, -2e-3, 3e-3] if name == "foreign_c" else 0.0,
                               atol=1e-12)
    np.testing.assert_allclose(spin[[0, 1, 2, 6, 7, 8]], 0.0, atol=1e-12)


def test_clamp_forces_settle_at_the_preload_before_t0():
    sc = load_scenario(CONFIGS / "foreign_a.toml")
    bm = BerthingModel(gen.model_settings(sc, 1e-5, FOREIGN.preload, 0.02), FOREIGN)
    bm.grasp()
    for clamp, (_, force, _) in bm.clamp_contacts().items():
        assert force == pytest.approx(100.0, abs=0.01), clamp
    assert np.max(np.abs(bm.data.qvel)) < 1e-4  # at rest before the velocities are imposed


def test_recorded_ee_is_the_hands_centre_of_mass(short_run):
    """The ee channels are MuJoCo's xipos of the hand (and its COM velocity), step by step."""
    r, _ = short_run
    bm = started(r.scenario.name)
    m, d = bm.model, bm.data
    hand = bm.body["hand"]
    res = np.zeros(6)
    for step in range(40):
        mujoco.mj_forward(m, d)
        assert np.allclose(r.sensor("ee_pos")[step], d.xipos[hand], rtol=0, atol=1e-12)
        mujoco.mj_objectVelocity(m, d, mujoco.mjtObj.mjOBJ_BODY, hand, res, 0)
        assert np.allclose(r.sensor("ee_vel")[step], res[3:], rtol=0, atol=1e-12)
        mujoco.mj_step(m, d)


def test_contact_point_lies_off_the_hinge_plane_and_the_torque_is_its_moment():
    """Compiled model, preloaded: the contact point is >= 5 mm off the plane of the hinge axis
    normal to x (friction along y has a lever about the hinge); the jaw torque is the moment of
    the preload about the hinge axis."""
    sc = load_scenario(CONFIGS / "foreign_a.toml")
    bm = BerthingModel(gen.model_settings(sc, 1e-5, FOREIGN.preload, 0.0), FOREIGN)
    bm.grasp()
    m, d = bm.model, bm.data
    for clamp in CLAMPS:
        i, _, _ = bm.clamp_contacts()[clamp]
        jnt = bm.jaw_joint[clamp]
        pad = bm.geom[bm.pad[clamp]]
        normal = np.array(d.contact[i].frame[:3])
        point = d.geom_xpos[pad] + m.geom_size[pad, 0] * normal  # on the pad's surface
        r = point - d.xanchor[jnt]
        assert abs(d.xaxis[jnt][0]) < 1e-12  # hinge axis normal to x
        assert abs(r[0]) >= 5e-3, (clamp, r)
        assert bm.torque[clamp] == pytest.approx(100.0 * abs(r[1]), rel=1e-6)
        assert bm.theta0[clamp] > 0  # a positive turn closes


def test_explicit_numbers_of_foreign_toml_are_the_mjcfs():
    """configs/foreign.toml types every number a user without the MJCF would: each equals what
    berthcli/multibody/explicit.py computes from foreign.xml, to 1e-9."""
    from berthcli.multibody.explicit import lumped_numbers

    text = tomllib.loads((CONFIGS / "foreign.toml").read_text())
    want = lumped_numbers()
    assert text["trace"] == "../reference_data/foreign_a_long.csv"
    assert (text["window"]["t0"], text["window"]["t1"]) == (4.0, 4.025)
    a = load_scenario(CONFIGS / "foreign_a.toml")
    assert text["window"]["t0"] == a.t0 and text["window"]["t1"] == a.t1
    for key in ("k_sx", "c_sx", "k_dx", "c_dx"):
        assert text["contact"][key] == getattr(a.contact, key)

    def close(got, expected, where):
        np.testing.assert_allclose(np.asarray(got, dtype=float), np.asarray(expected),
                                   rtol=0, atol=1e-9 * max(1.0, np.abs(expected).max()),
                                   err_msg=where)

    for k, v in want["masses"].items():
        close(text["masses"][k], v, k)
    for k, v in want["geometry"].items():
        close(text["geometry"][k], v, k)
    for k, v in want["jaws"].items():
        close(text["geometry"]["jaws"][k], v, k)
    for k in ("K0", "C0"):
        close(text["extended"][k], want[k], k)
    # the layout the brief asks of the jaws: unit axes, sx closing along +x, dx along -x
    jaws = text["geometry"]["jaws"]
    for clamp, e in (("sx", 1.0), ("dx", -1.0)):
        axis = np.array(jaws[f"axis_{clamp}"])
        lever = np.array(jaws[f"pad_{clamp}"]) - np.array(jaws[f"hinge_{clamp}"])
        assert np.linalg.norm(axis) == pytest.approx(1.0)
        assert np.cross(axis, lever)[0] * e > 0


def test_foreign_centre_of_compliance_mujoco_equals_the_xml_reader():
    """compliance.py (MuJoCo, hinge chain found by walking the tree) and geometry.arm_matrices
    (the XML alone) give the same 6 x 6 stiffness and centre of compliance for foreign.xml."""
    from berthcli.io.mjcf import arm_matrices
    from berthcli.multibody import compliance

    m, d = compliance.posed(FOREIGN.mjcf)
    centre = compliance.compliance_centre(FOREIGN)
    hand = d.xipos[mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, "hand")]

    def block(point):
        return arm_matrices(FOREIGN.mjcf, point, FOREIGN.ee_root, FOREIGN.rigid_root)[0][:3, 3:]

    b0 = block(hand).ravel()
    cols = [(block(hand + 0.1 * e).ravel() - b0) / 0.1 for e in np.eye(3)]
    shift, *_ = np.linalg.lstsq(np.column_stack(cols), -b0, rcond=None)
    np.testing.assert_allclose(centre, hand + shift, rtol=0, atol=1e-9)
    k_mj, c_mj = compliance.arm_stiffness(m, d, centre, FOREIGN)
    k_xml, c_xml = arm_matrices(FOREIGN.mjcf, centre, FOREIGN.ee_root, FOREIGN.rigid_root)
    np.testing.assert_allclose(k_mj, k_xml, rtol=0, atol=1e-9 * np.abs(k_xml).max())
    np.testing.assert_allclose(c_mj, c_xml, rtol=0, atol=1e-9 * np.abs(c_xml).max())
    at_centre = np.linalg.norm(compliance.coupling(m, d, centre, FOREIGN))
    assert at_centre < np.linalg.norm(compliance.coupling(m, d, hand, FOREIGN))


def _scenario_with(tmp_path: Path, reference: str) -> Path:
    text = (CONFIGS / "foreign_a.toml").read_text()
    head, _, rest = text.partition("[reference]")
    rest = rest.split("\n[masses]", 1)[1]
    path = tmp_path / "case.toml"
    path.write_text(f"{head}[reference]\n{reference}\n\n[masses]{rest}")
    return path


@pytest.mark.parametrize(
    ("reference", "fragments"),
    [
        ('mjcf = "no_such.xml"', ("[reference] mjcf", "no_such.xml", "not found")),
        (f'mjcf = "{FOREIGN.mjcf}"', ("no body named 'chaser'",)),  # a path: bundled names
        ('mjcf = "foreign"\nchaser_body = "bus"', ("foreign.xml", "no body named 'bus'")),
        ('mjcf = "foreign"\nstart = "sideways"', ("[reference] start", "pads_at_rest")),
    ],
)
def test_bad_model_description_is_one_line(run_cli, tmp_path, reference, fragments):
    res = run_cli("reference", "generate", "--scenario", _scenario_with(tmp_path, reference),
                  "--duration", "0.001", "--out", tmp_path / "out")
    assert_user_error(res, *fragments)
    assert not (tmp_path / "out").exists()


def test_a_users_mjcf_by_path_with_its_names_runs(run_cli, tmp_path):
    """foreign.xml given as a user would: a path and every name, nothing shipped about it."""
    names = "\n".join(f'{k} = "{v}"' for k, v in (
        ("chaser_body", "servicer"), ("target_body", "client"), ("ee_root", "link_1"),
        ("rigid_root", "hand"), ("jaw_sx", "finger_left"), ("jaw_dx", "finger_right"),
        ("pad_sx", "tip_left"), ("pad_dx", "tip_right"), ("pair_sx", "grip_left"),
        ("pair_dx", "grip_right"), ("motor_sx", "drive_left"), ("motor_dx", "drive_right"),
        ("bar", "handrail"), ("grapple_site", "handrail_mid"), ("ee_point", "hand"),
        ("start", "jaws_rigid")))
    path = _scenario_with(tmp_path, f'mjcf = "{FOREIGN.mjcf}"\n{names}\npreload = 100.0\n'
                                    'stem = "user"')
    res = run_cli("reference", "generate", "--scenario", path, "--duration", "0.002",
                  "--out", tmp_path / "out")
    assert res.code == 0, res.err
    mine = read_trace(tmp_path / "out" / "user.csv")
    shipped = read_trace(DATA / "foreign_a_long.csv")
    for column, values in mine.data.items():
        if column != "t":
            np.testing.assert_array_equal(values, shipped.data[column][:len(values)], column)
    assert mine.meta["source"] == str(FOREIGN.mjcf)


def test_campaign_on_the_foreign_model(tmp_path):
    """A campaign file names the MJCF ([multibody]); its case runs on the foreign model."""
    from berthcli import api

    toml = tmp_path / "campaign.toml"
    toml.write_text(f'scenario = "{CONFIGS / "foreign_b.toml"}"\ndesign = "grid"\nseed = 1\n'
                    'duration = 0.002\n[factors]\nspeed = [0.002]\n'
                    '[multibody]\nmjcf = "foreign"\npreload = 120.0\n')
    run = api.campaign_generate(toml, tmp_path / "out", workers=1)
    assert run.failed == [], run.summary()
    trace = read_trace(tmp_path / "out" / "case_000.csv")
    assert trace.meta["source"] == "berthcli/multibody/foreign.xml"
    assert trace.meta["settings"]["preload"] == 120.0
    assert trace.data["fn_sx"][0] == pytest.approx(120.0, rel=0.01)
    record = (tmp_path / "out" / "campaign.json").read_text()
    assert '"multibody_model"' in record and '"jaws_rigid"' in record
    # a re-run skips the finished case: the record's fingerprint holds the model
    again = api.campaign_generate(toml, tmp_path / "out", workers=1)
    assert again.skipped == ["case_000"] and again.ran == []
