"""The mission timeline (paper Section 1): phases, switches, continuity, config errors, outputs."""

from __future__ import annotations

import json
import math
import tomllib
from pathlib import Path

import numpy as np
import pytest
import tomli_w
from conftest import assert_user_error

from berthcli.errors import ComputationError
from berthcli.integrate.solvers import Problem, solve
from berthcli.io.atomic import write_manifest
from berthcli.io.config import load_scenario
from berthcli.mission import (
    BODY_TO_LVLH,
    PHASES,
    distances,
    guidance,
    load_mission,
    momentum,
    orbits,
    run_mission,
)
from berthcli.mission import relative_motion as motion
from berthcli.mission.dynamics import (
    Hold,
    Quintic,
    SetPoint,
    bounded_move,
    integrate_forced,
    relative_acceleration,
)
from berthcli.models.contact import hold_penetration

REPO = Path(__file__).resolve().parents[2]
CONFIGS = {name: REPO / "configs" / f"mission_{name}.toml" for name in ("leo", "llo")}
SCENARIO = REPO / "configs" / "paper_1mms.toml"


@pytest.fixture(scope="module")
def missions():
    return {name: run_mission(load_mission(path)) for name, path in CONFIGS.items()}


def _config(tmp_path: Path, base: str = "leo", filename: str = "mission.toml", **changes) -> Path:
    """A copy of a bundled mission in tmp_path with ``section__key = value`` changes applied
    (value None deletes the key); the scenario path is made absolute."""
    data = tomllib.loads(CONFIGS[base].read_text())
    data["scenario"] = str(SCENARIO)
    data["params"] = str(REPO / "configs" / data["params"])
    for dotted, value in changes.items():
        keys = dotted.split("__")
        table = data
        for k in keys[:-1]:
            table = table.setdefault(k, {})
        if value is None:
            table.pop(keys[-1], None)
        else:
            table[keys[-1]] = value
    path = tmp_path / filename
    path.write_text(tomli_w.dumps(data))
    return path


SHORT = {
    "name": "short",
    "approach__start": [-30.0, 0.0, 0.0],
    "approach__waypoints": [[-10.0, 0.0, 0.0], [-4.5, 0.0, 0.0]],
    "approach__leg_times": [400.0, 300.0],
    "approach__hold_times": 0.0,
    "arm__max_speed": 0.1,
    "arm__max_accel": 0.01,
    "contact__duration": 0.01,
    "berthing__grapple": [0.0, 3.0, 0.0],
    "berthing__max_speed": 0.1,
    "berthing__max_accel": 0.01,
    "berthing__dwell": 0.0,
    "berthing__output_dt": 0.5,
    "unberthing__max_speed": 0.1,
    "unberthing__max_accel": 0.01,
    "unberthing__dwell": 0.0,
    "unberthing__output_dt": 0.5,
    "departure__dv": [0.0, 0.0, -0.05],
    "departure__burn_delay": 0.0,
    "departure__safe_distance": 6.0,
}


# --------------------------------------------------------------------------------------------
# the whole timeline
# --------------------------------------------------------------------------------------------
@pytest.mark.parametrize("name", ["leo", "llo"])
def test_mission_runs_through_every_phase_in_order(missions, name):
    r = missions[name]
    cfg = r.config
    assert [s.phase for s in r.segments] == list(PHASES)
    pairs = [(e.phase_from, e.phase_to) for e in r.events]
    assert pairs == list(zip((None, *PHASES), (*PHASES, None), strict=True))
    times = [e.t for e in r.events]
    assert times == sorted(times) and times[0] == 0.0
    for a, b in zip(r.segments[:-1], r.segments[1:], strict=True):
        assert a.t[-1] == b.t[0]  # contiguous in time
        assert np.all(np.diff(a.t) > 0)
    t, phases, x, d = r.timeline()
    assert np.all(np.diff(t) > 0)
    order = [PHASES.index(p) for p in phases]
    assert order == sorted(order) and set(order) == set(range(len(PHASES)))
    assert d[-1] == pytest.approx(cfg.departure.safe_distance, abs=1e-6)
    assert r.warnings == []
    # the orbital model is the configured one; YA on the elliptical lunar orbit
    assert cfg.orbit.model == {"leo": "hcw", "llo": "ya"}[name]
    assert cfg.orbit.body.name == {"leo": "earth", "llo": "moon"}[name]
    # the contact phase ran the compiled kernel, ended in stick, and the grasp held throughout
    contact = r.segment("contact")
    assert contact.info["solver"] == "kernel"
    # free-running clamps (the jaws as hinged bodies): nothing held, momentum conserved
    assert contact.info["penetration"] == "model"
    masses = cfg.scenario.masses
    mom = momentum(contact.x, masses)
    np.testing.assert_allclose(mom, np.repeat(mom[:1], len(mom), 0), rtol=0,
                               atol=1e-12 * np.abs(mom).max())
    assert contact.sim_s == pytest.approx(cfg.contact.duration)
    assert contact.info["tangential_slip_end"] <= cfg.scenario.friction.eps_v
    for phase in ("berthing", "unberthing"):
        info = r.segment(phase).info
        assert info["mode_switches"] == []
        assert info["peak_friction_demand_N"] < 0.01 * info["static_friction_capacity_N"]
    # berthed and released where the config says (grapple point relative to the chaser)
    g = BODY_TO_LVLH @ np.asarray(cfg.geometry.grapple_point)
    for phase, want in (("berthing", cfg.berthing.grapple), ("unberthing", cfg.unberthing.grapple)):
        end = r.segment(phase).x[-1]
        got = BODY_TO_LVLH.T @ (end[6:9] + g - end[0:3])
        np.testing.assert_allclose(got, want, atol=1e-4)
    # every phase reports a real-time factor
    for row in r.realtime():
        assert row["sim_s"] > 0 and row["wall_s"] > 0 and math.isfinite(row["realtime_factor"])


@pytest.mark.parametrize("name", ["leo", "llo"])
def test_switch_to_arm_phase_within_one_step_of_the_eps_crossing(missions, name):
    r = missions[name]
    cfg = r.config
    eps = cfg.geometry.epsilon
    event = r.events[1]
    assert (event.phase_from, event.phase_to) == ("approach", "arm")
    assert event.distance == pytest.approx(eps, abs=1e-9)
    app = r.segment("approach")
    d_app = distances(app.x, cfg)
    assert np.all(d_app[:-1] >= eps) and app.t[-1] == event.t
    # independent: re-fly the recorded burns from the start on a fine grid around the event
    orbit = cfg.orbit.orbit()
    prop = motion.make_propagator(cfg.orbit.truth, orbit, "lvlh")
    x0 = r.events[0].state[:6]
    burns = [(b.t, b.dv) for b in r.burns if b.phase == "approach"]
    fine_dt = 0.01
    fine = event.t + np.arange(-cfg.approach.sample_dt, cfg.approach.sample_dt, fine_dt)
    chaser = motion.propagate_impulsive(prop, x0, 0.0, burns, fine)
    s = BODY_TO_LVLH @ np.asarray(cfg.geometry.ee_stowed)
    g = BODY_TO_LVLH @ np.asarray(cfg.geometry.grapple_point)
    d = np.linalg.norm(chaser[:, :3] + s - g, axis=1)
    first = int(np.argmax(d < eps))
    assert d[first] < eps <= d[first - 1]
    t_cross = float(fine[first])
    assert t_cross - fine_dt <= event.t <= t_cross  # within one fine step, not just one output
    # the arm phase starts at the crossing and the distance then falls to zero at capture
    arm = r.segment("arm")
    d_arm = distances(arm.x, cfg)
    assert d_arm[0] == pytest.approx(eps, abs=1e-9) and d_arm[-1] < 1e-9


@pytest.mark.parametrize("name", ["leo", "llo"])
def test_momentum_is_continuous_across_the_contact_side_switches(missions, name):
    r = missions[name]
    chain = [r.segment(p) for p in ("arm", "contact", "berthing", "unberthing", "departure")]
    p_capture = momentum(chain[0].x[-1], r.masses)[0]
    scale = max(float(np.linalg.norm(p_capture)), 1e-3)
    for a, b in zip(chain[:-1], chain[1:], strict=True):
        pa = momentum(a.x[-1], r.masses)[0]
        pb = momentum(b.x[0], r.masses)[0]
        np.testing.assert_allclose(pb, pa, atol=1e-12 * scale)
        if b.phase != "berthing":
            np.testing.assert_array_equal(b.x[0], a.x[-1])  # the whole state is carried
            continue
        # the extended contact phase hands its grasp (in stick) to the paper LPM: the target's
        # and ee's tangential velocities become their momentum-weighted mean, the rest carried
        jump = b.info["handover_velocity_change"]
        assert 0.0 < jump < 1e-4
        np.testing.assert_array_equal(b.x[0][:9], a.x[-1][:9])  # chaser, target positions
        np.testing.assert_array_equal(b.x[0][12:15], a.x[-1][12:15])  # the ee's
        np.testing.assert_allclose(b.x[0], a.x[-1], rtol=0, atol=jump * (1 + 1e-9))
    # no external force from first contact to release: total momentum is constant throughout
    for seg in chain[1:4]:
        p = momentum(seg.x, r.masses)
        np.testing.assert_allclose(p, np.repeat(p_capture[None, :], len(p), 0),
                                   atol=1e-10 * scale)
    # the events carry the same momentum
    for e in r.events[2:6]:
        np.testing.assert_allclose(e.momentum, p_capture, atol=1e-10 * scale)
    # at capture the target is at rest and the ee moves at the capture velocity relative to it
    cap = chain[0].x[-1]
    np.testing.assert_allclose(cap[9:12], 0.0, atol=1e-15)
    v_rel = BODY_TO_LVLH.T @ (cap[15:18] - cap[9:12])
    np.testing.assert_allclose(v_rel, r.config.arm.capture_velocity, atol=1e-12)


@pytest.mark.parametrize("name", ["leo", "llo"])
def test_arm_move_is_smooth_and_bounded(missions, name):
    r = missions[name]
    arm = r.config.arm
    info = r.segment("arm").info
    assert info["peak_speed"] <= arm.max_speed * (1 + 1e-9)
    assert info["peak_accel"] <= arm.max_accel * (1 + 1e-9)
    x = r.segment("arm").x
    # the chaser holds station: only the hold impulse at the switch, then its hold law
    hold = [b for b in r.burns if b.kind == "hold"]
    assert len(hold) == 1 and hold[0].t == r.segment("arm").t[0]
    np.testing.assert_allclose(r.events[1].state[3:6] + hold[0].dv, x[0, 3:6], atol=1e-15)
    rho = x[:, 12:15] - x[:, 0:3]
    np.testing.assert_allclose(rho[0], BODY_TO_LVLH @ np.asarray(r.config.geometry.ee_stowed),
                               atol=1e-12)


# --------------------------------------------------------------------------------------------
# the numerics the phases use
# --------------------------------------------------------------------------------------------
def test_quintic_meets_its_boundary_conditions():
    rng = np.random.default_rng(3)
    p0, v0, a0, p1, v1, a1 = rng.normal(size=(6, 3))
    q = Quintic.fit(2.0, 7.0, p0, v0, a0, p1, v1, a1)
    (ps, vs, as_) = q(np.array([2.0, 9.0]))
    np.testing.assert_allclose(ps, [p0, p1], atol=1e-12)
    np.testing.assert_allclose(vs, [v0, v1], atol=1e-12)
    np.testing.assert_allclose(as_, [a0, a1], atol=1e-12)
    for t in (2.5, 5.0, 8.9):
        for got, want in zip(q.at(t), (arr[0] for arr in q(t)), strict=True):
            np.testing.assert_allclose(got, want, atol=1e-12)


def test_bounded_move_respects_speed_and_acceleration():
    goal = (np.array([3.0, -1.0, 0.5]), np.array([0.002, 0.0, -0.001]), np.zeros(3))
    q = bounded_move(0.0, np.zeros(3), np.zeros(3), lambda _t: goal, 0.05, 0.004)
    vmax, amax = q.peaks(20001)
    assert vmax <= 0.05 * (1 + 1e-6) and amax <= 0.004 * (1 + 1e-6)
    assert vmax > 0.95 * 0.05 or amax > 0.95 * 0.004  # and it is not needlessly slow
    np.testing.assert_allclose(q(q.t1)[1][0], goal[1], atol=1e-12)


def test_hold_is_the_ya_natural_hold_on_v_bar():
    orbit = orbits.Orbit(orbits.R_MOON + 120e3, 0.03, 1.0, orbits.MOON)
    r_s = np.array([-5.4, 0.0, 0.0])
    hold = Hold("ya", orbit, 300.0, r_s)
    ts = np.array([300.0, 400.0, 800.0])
    r, v, a = hold(ts)
    np.testing.assert_allclose(v[0], guidance.hold_velocity("ya", orbit, 300.0, r_s), rtol=1e-12)
    want = motion.propagate("ya", orbit, np.concatenate([r[0], v[0]]), ts, t0=300.0)
    np.testing.assert_allclose(r, want[:, :3], atol=1e-9)
    np.testing.assert_allclose(v, want[:, 3:], atol=1e-12)
    dt = 1e-2
    vp = hold(ts + dt)[1]
    vm = hold(ts - dt)[1]
    np.testing.assert_allclose(a, (vp - vm) / (2 * dt), atol=1e-12)
    assert np.all(Hold("hcw", orbit, 0.0, r_s)(ts)[0] == r_s)


@pytest.mark.parametrize("model,orbit", [
    ("hcw", orbits.Orbit(orbits.R_EARTH + 400e3)),
    ("ya", orbits.Orbit(orbits.R_MOON + 120e3, 0.03, 1.0, orbits.MOON)),
    ("ya", orbits.Orbit(12000e3, 0.3, 0.4)),
])  # fmt: skip
def test_relative_acceleration_is_the_linear_models_acceleration(model, orbit):
    x0 = np.array([-5.0, 0.3, 0.4, 0.01, -0.02, 0.005])
    t, dt = 500.0, 0.5
    xs = motion.propagate(model, orbit, x0, [t - dt, t, t + dt])
    fd = (xs[2, 3:] - xs[0, 3:]) / (2 * dt)
    a = relative_acceleration(model, orbit, t, xs[1])[0]
    np.testing.assert_allclose(a, fd, atol=1e-9 * np.abs(fd).max() + 1e-12, rtol=1e-5)


def _lpm_case():
    sc = load_scenario(SCENARIO)
    p = sc.lpm_params().as_array()
    hold = (sc.contact.hold_sx, sc.contact.hold_dx)
    n_total = sc.contact.k_sx * hold[0] + sc.contact.k_dx * hold[1]
    y0 = np.concatenate([np.zeros(9), np.ravel(sc.velocities)])
    return sc, p, hold, n_total, y0


def test_berthing_integrator_without_setpoint_is_the_lpm():
    # the forced-LPM integrator of berthing reproduces the compiled kernel on the paper's
    # 1 mm/s case (slip, the stick switch, then stick) when the set-point does not move
    sc, p, hold, n_total, y0 = _lpm_case()
    t = np.linspace(0.0, 0.025, 251)
    ref = solve(Problem(p, y0, t, *hold_penetration(0.0, 0.025, hold)), "kernel",
                rtol=1e-10, atol=1e-14, max_step=1e-4)
    run = integrate_forced(p, y0, t, n_total, SetPoint(), rtol=1e-10, atol=1e-14)
    assert [s[1:] for s in run.switches] == [("slip", "stick")]
    np.testing.assert_allclose(run.y[:, :9], ref.y[:, :9], atol=1e-10)
    np.testing.assert_allclose(run.y[:, 9:], ref.y[:, 9:], atol=1e-8)


def test_berthing_setpoint_moves_the_grasped_target_and_conserves_momentum():
    sc, p, hold, n_total, y0 = _lpm_case()
    y0 = np.zeros(18)  # grasped and at rest
    delta = np.array([0.0, -0.5, 0.0])
    move = Quintic.fit(0.0, 30.0, np.zeros(3), np.zeros(3), np.zeros(3), delta, np.zeros(3),
                       np.zeros(3))
    t = np.linspace(0.0, 40.0, 161)
    run = integrate_forced(p, y0, t, n_total, SetPoint((move,)))
    m = (p[0], p[1], p[2])
    x = np.hstack([run.y[:, 0:3], run.y[:, 9:12], run.y[:, 3:6], run.y[:, 12:15],
                   run.y[:, 6:9], run.y[:, 15:18]])
    mom = momentum(x, m)
    np.testing.assert_allclose(mom, np.repeat(mom[:1], len(mom), 0), atol=1e-12)
    assert run.switches == []  # the grasp sticks
    rel = (run.y[-1, 3:6] - run.y[-1, 0:3]) - (y0[3:6] - y0[0:3])
    np.testing.assert_allclose(rel, delta, atol=2e-4)  # the target followed the set-point


# --------------------------------------------------------------------------------------------
# configuration errors
# --------------------------------------------------------------------------------------------
BAD = [
    ({"geometry__epsilon": -1.0}, "[geometry] epsilon"),
    ({"orbit__model": "cw"}, "[orbit] model"),
    ({"orbit__truth": "kepler"}, "[orbit] truth"),
    ({"orbit__e": 1.2}, "[orbit] e"),
    ({"orbit__a": 7000e3}, "[orbit] a"),
    ({"orbit__altitude": -10.0}, "[orbit] altitude"),
    ({"orbit__body": "mars"}, "[orbit] body"),
    ({"approach__waypoints": [[-50.0, 0.0, 0.0], [-4.5, 0.0]]}, "[approach] waypoints[1]"),
    ({"approach__waypoints": [[-50.0, 0.0, 0.0], [-9.0, 0.0, 0.0]],
      "approach__leg_times": 500.0}, "[approach] waypoints"),
    ({"approach__leg_times": [900.0, 700.0]}, "[approach] leg_times"),
    ({"approach__leg_times": [900.0, 700.0, -1.0, 300.0]}, "[approach] leg_times[2]"),
    ({"approach__start": [-3.0, 0.0, 0.0]}, "[approach] start"),
    ({"arm__max_speed": 0.0}, "[arm] max_speed"),
    ({"arm__capture_velocity": [0.0, 0.2, 0.0]}, "[arm] capture_velocity"),
    ({"arm__max_sped": 0.1}, "[arm] max_sped"),
    ({"contact__output_dt": 0.1}, "[contact] output_dt"),
    ({"berthing__grapple": [0.0, 2.2]}, "[berthing] grapple"),
    ({"departure__safe_distance": 2.0}, "[departure] safe_distance"),
    ({"departure__dv": "fast"}, "[departure] dv"),
    ({"departure__burn_delay": 1e5}, "[departure] burn_delay"),
    ({"scenario": "no_such_scenario.toml"}, "scenario"),
    ({"departure": None}, "[departure]"),
]


@pytest.mark.parametrize("changes,key", BAD, ids=[k for _, k in BAD])
def test_bad_config_values_give_one_line_errors(tmp_path, run_cli, changes, key):
    path = _config(tmp_path, **changes)
    if "scenario" in changes:  # relative to the mission file's folder
        text = path.read_text().replace(str(SCENARIO), changes["scenario"])
        path.write_text(text)
    out = tmp_path / "out"
    res = run_cli("mission", "--scenario", path, "--out", out)
    assert_user_error(res, str(path), key)
    assert not out.exists()


def test_scenario_path_resolves_against_the_config_folder(tmp_path):
    sub = tmp_path / "sub"
    sub.mkdir()
    (sub / "lpm.toml").write_text(SCENARIO.read_text().replace(
        '"../reference_data/mb_1mms.csv"', f'"{REPO / "reference_data" / "mb_1mms.csv"}"'))
    path = _config(sub)
    path.write_text(path.read_text().replace(str(SCENARIO), "lpm.toml"))
    assert load_mission(path).scenario.path == (sub / "lpm.toml").resolve()


def test_hcw_on_an_eccentric_orbit_warns(tmp_path, run_cli):
    path = _config(tmp_path, **SHORT, orbit__e=0.05, orbit__altitude=2000e3)
    res = run_cli("mission", "--scenario", path, "--out", tmp_path / "out")
    assert res.code == 0, res.err
    assert "berth: warning" in res.err and "e = 0.05" in res.err


# --------------------------------------------------------------------------------------------
# command line
# --------------------------------------------------------------------------------------------
def test_cli_writes_the_outputs(tmp_path, run_cli):
    path = _config(tmp_path, **SHORT)
    out = tmp_path / "out"
    res = run_cli("mission", "--scenario", path, "--out", out)
    assert res.code == 0, res.err
    for f in ("timeline.csv", "events.json", "summary.json", "approach.png", "distance.png"):
        assert (out / f).stat().st_size > 0, f
    for phase in PHASES:
        assert phase in res.out
    assert "realtime" in res.out
    import pandas as pd

    tl = pd.read_csv(out / "timeline.csv")
    assert list(tl.columns[:2]) == ["t", "phase"] and tl.columns[-1] == "distance"
    assert {f"{b}_{k}" for b in ("chaser", "target", "ee")
            for k in ("x", "y", "z", "vx", "vy", "vz")} <= set(tl.columns)
    assert list(dict.fromkeys(tl["phase"])) == list(PHASES)
    assert np.all(np.diff(tl["t"]) > 0)
    events = json.loads((out / "events.json").read_text())
    assert [e["phase_to"] for e in events] == [*PHASES, None]
    for e in events:
        assert {"t", "phase_from", "phase_to", "reason", "state", "distance",
                "momentum"} <= set(e)
        assert set(e["state"]) == {"chaser", "target", "ee"}
    summary = json.loads((out / "summary.json").read_text())
    assert [p["phase"] for p in summary["phases"]] == list(PHASES)
    assert all(p["realtime_factor"] > 0 for p in summary["phases"])
    assert "grapple" in summary["distance_definition"]


def test_the_contact_phase_runs_the_model_of_params(tmp_path, run_cli, missions):
    """Issue 29: the bundled missions run the free-running stand-in in contact (said in the
    output); --params runs another calibrated model, and the Monte Carlo takes it too."""
    stand_in = missions["leo"].segment("contact").info
    assert (stand_in["model"], stand_in["params"]) == ("extended",
                                                        "configs/calibrated_free_joint.toml")
    path = _config(tmp_path, **SHORT)
    res = run_cli("mission", "--scenario", path, "--out", tmp_path / "o",
                  "--params", REPO / "configs/calibrated_1mms.toml")
    assert res.code == 0, res.err
    assert ("contact phase: the paper LPM of the parameter file configs/calibrated_1mms.toml, "
            "free-running clamps") in res.out
    summary = json.loads((tmp_path / "o" / "summary.json").read_text())
    assert summary["phase_info"]["contact"]["model"] == "paper"
    assert "handover_velocity_change" not in summary["phase_info"]["berthing"]
    mc = run_cli("mission", "--scenario", path, "--monte-carlo", "1", "--workers", "1",
                 "--out", tmp_path / "mc", "--params", REPO / "configs/calibrated_1mms.toml",
                 "--json")
    assert mc.code == 0, mc.err
    assert json.loads(mc.out)["seed"] == 2025  # berth's one default seed, as calibrate's


def test_an_extended_file_needs_the_scenarios_extended_section(tmp_path, run_cli):
    bare = tmp_path / "bare.toml"
    text = SCENARIO.read_text()
    bare.write_text(text[:text.index("[extended]")].replace(
        '"../reference_data/mb_1mms.csv"', f'"{REPO / "reference_data" / "mb_1mms.csv"}"'))
    path = _config(tmp_path, scenario=str(bare), params=None)
    res = run_cli("mission", "--scenario", path, "--out", tmp_path / "o", "--params",
                  REPO / "configs/calibrated_free_joint.toml")
    assert_user_error(res, "calibrated_free_joint.toml: an extended-model file, and the "
                      f"mission's scenario {bare} has no [extended] section")
    assert not (tmp_path / "o").exists()


def test_cli_default_output_folder(tmp_path, run_cli, monkeypatch):
    path = _config(tmp_path, **SHORT)
    monkeypatch.chdir(tmp_path)
    res = run_cli("mission", "--scenario", path)
    assert res.code == 0, res.err
    assert (tmp_path / "results" / "mission_short" / "timeline.csv").is_file()


def test_cli_writes_nothing_when_the_mission_fails(tmp_path, run_cli):
    # the chaser cannot reach the safe distance in 10 s: a computation error, exit 1
    path = _config(tmp_path, **SHORT, departure__max_time=10.0)
    out = tmp_path / "out"
    res = run_cli("mission", "--scenario", path, "--out", out)
    assert res.code == 1 and "safe distance" in res.err and "Traceback" not in res.err
    assert not out.exists()
    # an earlier result survives a failed run untouched
    out.mkdir()
    (out / "keep.txt").write_text("earlier run")
    write_manifest(out)
    res = run_cli("mission", "--scenario", path, "--out", out)
    assert res.code == 1
    assert sorted(p.name for p in out.iterdir()) == [".berth-manifest.json", "keep.txt"]
    assert not [p for p in tmp_path.iterdir() if p.name.startswith(".")]
    # a folder berth did not write is refused before the run
    (out / ".berth-manifest.json").unlink()
    assert_user_error(run_cli("mission", "--scenario", path, "--out", out), "--out",
                      "not written by berth")
    assert sorted(p.name for p in out.iterdir()) == ["keep.txt"]


def test_cli_refuses_an_output_path_that_is_a_file(tmp_path, run_cli):
    path = _config(tmp_path, **SHORT)
    out = tmp_path / "out.txt"
    out.write_text("not a folder")
    res = run_cli("mission", "--scenario", path, "--out", out)
    assert_user_error(res, "--out")
    assert out.read_text() == "not a folder"


def test_library_errors_are_computation_errors(tmp_path):
    cfg = load_mission(_config(tmp_path, **SHORT, departure__max_time=10.0))
    with pytest.raises(ComputationError, match="safe distance"):
        run_mission(cfg)
