"""The cooperative mission (two servicers, one target): captures in the order and at the instants
the approaches give, momentum kept by the composed phases, continuity, the berthed target at the
commanded position, recorded slips, the outputs, and one-line errors for a bad mission field."""

from __future__ import annotations

import json
import tomllib
from pathlib import Path

import numpy as np
import pytest
import tomli_w
from conftest import assert_user_error

from berthcli.mission.config import BODY_TO_LVLH as R
from berthcli.mission.coop import momentum
from berthcli.mission.coop_config import load_coop_mission
from berthcli.mission.coop_mission import run_coop_mission

REPO = Path(__file__).resolve().parents[2]
BASE = REPO / "configs" / "mission_coop.toml"
SHORT = {  # both approaches from 30 m, one leg each: b's slower, so a captures first
    "name": "coop_short",
    "servicers__a__approach__start": [-30.0, 0.0, 0.0],
    "servicers__a__approach__waypoints": [[-4.5, 0.0, 0.0]],
    "servicers__a__approach__leg_times": [300.0],
    "servicers__b__approach__start": [30.0, 0.0, 0.0],
    "servicers__b__approach__waypoints": [[4.6, 0.0, 0.0]],
    "servicers__b__approach__leg_times": [320.0],
    "servicers__a__arm__max_speed": 0.1, "servicers__a__arm__max_accel": 0.01,
    "servicers__b__arm__max_speed": 0.1, "servicers__b__arm__max_accel": 0.01,
    "contact__duration": 0.01,
    "berthing__max_speed": 0.1, "berthing__max_accel": 0.01, "berthing__dwell": 30.0,
    "unberthing__max_speed": 0.1, "unberthing__max_accel": 0.01,
    "departure__safe_distance": 10.0, "departure__output_dt": 10.0,
}


def _config(tmp_path: Path, filename: str = "mission.toml", **changes) -> Path:
    """The bundled cooperative mission with SHORT and ``section__key = value`` changes (None
    deletes the key), its scenario path absolute."""
    data = tomllib.loads(BASE.read_text())
    data["scenario"] = str(REPO / "configs" / data["scenario"])
    for dotted, value in {**SHORT, **changes}.items():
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


@pytest.fixture(scope="module")
def short(tmp_path_factory):
    cfg = load_coop_mission(_config(tmp_path_factory.mktemp("coop")))
    return run_coop_mission(cfg)


def _events(result, servicer):
    return {(e.phase_from, e.phase_to): e for e in result.events if e.servicer == servicer}


def test_both_captures_happen_in_the_order_and_at_the_instants_of_the_approaches(short):
    cfg = short.config
    for i, f in enumerate(cfg.flights):
        ev = _events(short, f.name)
        switch, capture = ev[("approach", "arm")], ev[("arm", "contact")]
        # the eps switch where the stowed ee is eps from the grapple point (before the hold burn)
        assert short.segment("approach").info["legs"][f.name]["eps_t"] == switch.t
        assert capture.t == short.captures[f.name]
        assert capture.distance[i] == pytest.approx(0.0, abs=1e-9)  # ee at its grapple point
        assert switch.t < capture.t
    assert short.order == ("a", "b") and short.captures["a"] < short.captures["b"]
    # the mission's phases switch at the captures: the first LPM at the first, both at the second
    starts = {s.phase: s.t[0] for s in short.segments}
    assert starts["contact_first"] == short.captures["a"]
    assert starts["contact_both"] == short.captures["b"]


def test_the_stowed_tip_crosses_eps_at_the_switch(short):
    cfg = short.config
    for f in cfg.flights:
        t_s = short.segment("approach").info["legs"][f.name]["eps_t"]
        seg = next(s for s in short.segments if t_s in s.t)
        x = seg.x[np.nonzero(seg.t == t_s)[0][0]]
        i = [g.name for g in cfg.flights].index(f.name)
        assert f.stowed_distance(x[6 * i:6 * i + 3]) == pytest.approx(cfg.epsilon, abs=1e-7)


def test_a_faster_second_approach_reverses_the_order(tmp_path):
    cfg = load_coop_mission(_config(tmp_path, **{
        "servicers__b__approach__leg_times": [280.0]}))
    result = run_coop_mission(cfg)
    assert result.order == ("b", "a")
    assert result.segment("contact_first").info["servicers"] == ["b"]
    assert result.segment("contact_both").t[0] == result.captures["a"]


def test_the_composed_phases_conserve_momentum(short):
    masses = short.masses
    for s in short.segments:
        if s.phase == "contact_first":  # the first servicer, its ee and the target
            first = [f.name for f in short.config.flights].index(short.order[0])
            bodies = [first, 2, 3 + first]
        elif s.phase in ("contact_both", "berthing", "unberthing"):
            bodies = range(5)
        else:
            continue
        p = sum(masses[b] * s.x[:, 6 * b + 3:6 * b + 6] for b in bodies)
        scale = max(sum(masses[b] * np.linalg.norm(s.x[k, 6 * b + 3:6 * b + 6]) for b in bodies)
                    for k in range(s.t.size))
        assert np.abs(p - p[0]).max() <= 1e-9 * scale, s.phase
    both, berth = short.segment("contact_both"), short.segment("berthing")
    # the hand-over to the stack keeps it too
    assert np.allclose(momentum(berth.x[0], masses), momentum(both.x[-1], masses),
                       rtol=0, atol=1e-12)


def test_each_phase_starts_from_the_previous_phases_end(short):
    change = short.segment("berthing").info["handover_velocity_change"]
    assert 0 < change < 1e-3
    for a, b in zip(short.segments, short.segments[1:], strict=False):
        assert a.t[-1] == b.t[0]
        pos = np.r_[[np.arange(6 * k, 6 * k + 3) for k in range(5)]].ravel()
        vel = pos + 3
        assert np.array_equal(a.x[-1, pos], b.x[0, pos]), (a.phase, b.phase)
        tol = change if b.phase == "berthing" else 0.0
        assert np.abs(a.x[-1, vel] - b.x[0, vel]).max() <= tol + 1e-15, (a.phase, b.phase)


def test_the_first_grasp_sticks_before_the_second_capture_and_both_end_stuck(short):
    eps_v = short.config.model.eps_v
    first = short.segment("contact_first").info["grasps"]["a"]
    assert first["stuck_from_t"] < short.captures["b"] and first["slip_end"] <= eps_v
    assert first["peak_friction_N"] == pytest.approx(0.3 * 2 * 150.0)  # mu_d N while it slips
    both = short.segment("contact_both").info["grasps"]
    assert set(both) == {"a", "b"} and all(w["slip_end"] <= eps_v for w in both.values())


def test_the_berthed_target_ends_at_the_commanded_position(short):
    cfg = short.config
    for phase, goal in (("berthing", "berthed"), ("unberthing", "release")):
        x = short.segment(phase).x[-1]
        for i, f in enumerate(cfg.flights):
            rel = R.T @ (x[12:15] + R @ np.asarray(f.grapple_point) - x[6 * i:6 * i + 3])
            assert np.allclose(rel, getattr(f, goal), rtol=0, atol=1e-6), (phase, f.name, rel)
    assert short.slips == [] and short.warnings == []


def test_a_grasp_overloaded_by_a_fast_berthing_is_recorded_as_a_slip(tmp_path):
    cfg = load_coop_mission(_config(tmp_path, **{"berthing__max_speed": 2.0,
                                                  "berthing__max_accel": 2.0}))
    result = run_coop_mission(cfg)
    slips = [s for s in result.slips if s["phase"] == "berthing"]
    assert slips and all(s["peak_demand_N"] > s["capacity_N"] == 150.0 for s in slips)
    assert any("static capacity" in w for w in result.warnings)


def test_cli_writes_the_outputs(tmp_path, run_cli):
    out = tmp_path / "out"
    res = run_cli("mission", "--scenario", _config(tmp_path), "--out", out)
    assert res.code == 0, res.err
    assert "clamps held" in res.out
    assert sorted(p.name for p in out.iterdir() if not p.name.startswith(".")) == sorted(
        ["timeline.csv", "events.json", "summary.json", "approach.png", "distance.png"])
    events = json.loads((out / "events.json").read_text())
    summary = json.loads((out / "summary.json").read_text())
    captures = {e["servicer"]: e["t"] for e in events if e["phase_to"] == "contact"}
    assert captures == summary["captures"] and summary["capture_order"] == ["a", "b"]
    assert "held" in summary["clamps"]
    neglected = summary["neglected_orbital_acceleration"]
    assert sorted(neglected) == ["berthing", "contact_both", "contact_first", "unberthing"]
    assert all(0 < v < 0.1 for phase in neglected.values() for v in phase.values())
    head = (out / "timeline.csv").read_text().splitlines()[0].split(",")
    assert head[:4] == ["t", "phase", "phase_a", "phase_b"] and head[-2:] == [
        "distance_a", "distance_b"] and len(head) == 4 + 30 + 2


@pytest.mark.parametrize(("changes", "fragment"), [
    ({"servicers__b__preload": -1.0}, "[servicers.b] preload"),
    ({"servicers__b": None}, "[servicers]"),
    ({"servicers__a__approach__waypoints": [[-20.0, 0.0, 0.0]]}, "[servicers.a.approach] "
                                                                 "waypoints"),
    ({"berthing__max_speed": 0.0}, "[berthing] max_speed"),
    ({"servicers__a__berthed": [0.0, 2.2]}, "[servicers.a] berthed"),
    ({"servicers__b__departure__dv": "up"}, "[servicers.b.departure] dv"),
    ({"contact__hold_dt": -0.1}, "[contact] hold_dt"),
    ({"scenario": str(REPO / "configs" / "paper_1mms.toml")}, "scenario"),
    ({"servicers__a__lift": 1.0}, "[servicers.a] lift"),
])
def test_a_bad_mission_field_is_one_line(tmp_path, run_cli, changes, fragment):
    out = tmp_path / "out"
    res = run_cli("mission", "--scenario", _config(tmp_path, **changes), "--out", out)
    assert_user_error(res, fragment)
    assert not out.exists()


def test_the_single_missions_options_are_refused(tmp_path, run_cli):
    path = _config(tmp_path)
    assert_user_error(run_cli("mission", "--scenario", path, "--params",
                              REPO / "configs" / "calibrated_coop.toml"), "--params")
    assert_user_error(run_cli("mission", "--scenario", path, "--monte-carlo", "2"),
                      "cooperative")


def test_a_second_arm_about_to_capture_waits_for_the_first_grasp(tmp_path):
    """b's approach 0.1 ms behind a's: at a's capture the target jumps, and b's re-aimed arm,
    within its bounds, takes longer to match the grapple point's new velocity; grasp a is
    in stick by then."""
    cfg = load_coop_mission(_config(tmp_path, **{
        "servicers__b__approach__waypoints": [[4.5, 0.0, 0.0]],
        "servicers__b__approach__leg_times": [300.0001]}))
    result = run_coop_mission(cfg)
    t_a, t_b = result.captures["a"], result.captures["b"]
    assert t_b - t_a > 0.1
    first = result.segment("contact_first").info["grasps"]["a"]
    assert first["stuck_from_t"] < t_b
    b_capture = _events(result, "b")[("arm", "contact")]
    assert b_capture.distance[1] == pytest.approx(0.0, abs=1e-9)


def test_simultaneous_captures_are_refused(tmp_path, run_cli):
    """Mirror-image approaches capture at the same instant: no first grasp to establish."""
    path = _config(tmp_path, **{"servicers__b__approach__waypoints": [[4.5, 0.0, 0.0]],
                                "servicers__b__approach__leg_times": [300.0]})
    res = run_cli("mission", "--scenario", path, "--out", tmp_path / "out")
    assert res.code == 1 and len(res.err.strip().splitlines()) == 1, res.err
    assert "both servicers capture at t = " in res.err and "Traceback" not in res.err
    assert not (tmp_path / "out").exists()
