"""Relative orbital motion (paper Section 1): HCW, Yamanaka-Ankersen, frames, the nonlinear
two-body reference, the approach guidance and ``berth orbit propagate``.

Linearisation bound used against the two-body reference (stated once, used everywhere): over one
target period, with rho_max the largest chaser-target distance on the arc and r_p the periapsis
radius,

    |r_linear - r_true| <= K_POS * rho_max^2 / r_p          (relative error <= K_POS rho_max/r_p)
    |v_linear - v_true| <= K_POS * n_p * rho_max^2 / r_p    (n_p = angular rate at periapsis)

with K_POS = 30. The neglected gravity term is second order, (3/2)(rho/r) of the first-order
one, and it integrates into a secular along-track error over the orbit; measured K on these cases
runs from 0.3 to 23 (highest for the eccentric lunar orbit, whose periapsis passage dominates).
The bound alone could hide a first-order error on a short arc, so each case also checks that the
error is quadratic in the amplitude: halving the initial state divides it by 4 (+-2%). A
first-order model error, e.g. HCW on an elliptical orbit, divides by 2.
"""

from __future__ import annotations

import math
import warnings

import numpy as np
import pytest

from berthcli.errors import BerthError
from berthcli.mission import guidance, orbits
from berthcli.mission import relative_motion as motion

LEO = orbits.Orbit(6778.137e3, 0.0, 0.3)  # 400 km circular
E01 = orbits.Orbit(7500e3, 0.1, 0.5)
E04 = orbits.Orbit(12000e3, 0.4, 2.0)
LLO = orbits.Orbit(orbits.R_MOON + 100e3, 0.0, 0.0, orbits.MOON)  # ~100 km low lunar orbit
MOON_E03 = orbits.Orbit(2700e3, 0.3, 1.0, orbits.MOON)
ORBITS = {"leo": LEO, "e0.1": E01, "e0.4": E04, "llo": LLO, "moon-e0.3": MOON_E03}
K_POS = 30.0


def _state(orbit: orbits.Orbit, scale: float = 1.0) -> np.ndarray:
    """A ~100 m LVLH state with velocities of order n * 100 m (so motion stays ~100 m)."""
    n = orbit.n
    return scale * np.array([-100.0, 20.0, 30.0, 60.0 * n, -20.0 * n, 50.0 * n])


# --------------------------------------------------------------------------------------------
# bodies, orbits, Kepler
# --------------------------------------------------------------------------------------------
def test_body_constants_and_override():
    assert orbits.EARTH.mu == pytest.approx(3.986004418e14)
    assert orbits.MOON.mu == pytest.approx(4.9028e12, rel=1e-4)
    assert orbits.get_body("Moon") == orbits.MOON
    custom = orbits.get_body("earth", mu=3.986e14)
    assert custom.mu == 3.986e14 and custom.radius == orbits.R_EARTH
    assert orbits.Orbit(7000e3, body=custom).n == pytest.approx(math.sqrt(3.986e14 / 7000e3**3))
    with pytest.raises(BerthError, match="unknown central body"):
        orbits.get_body("mars")
    with pytest.raises(BerthError, match="mu"):
        orbits.get_body("earth", mu=-1.0)


@pytest.mark.parametrize(
    ("kwargs", "fragment"),
    [
        ({"a": 7000e3, "e": 1.0}, "eccentricity"),
        ({"a": 7000e3, "e": -0.1}, "eccentricity"),
        ({"a": 6000e3, "e": 0.0}, "periapsis"),
        ({"a": 7000e3, "e": 0.2}, "periapsis"),  # r_p = 5600 km, inside the Earth
        ({"a": -7000e3, "e": 0.0}, "semi-major"),
        ({"a": math.nan, "e": 0.0}, "finite"),
    ],
)
def test_orbit_refuses_bad_elements(kwargs, fragment):
    with pytest.raises(BerthError, match=fragment):
        orbits.Orbit(**kwargs)


@pytest.mark.parametrize("e", [0.0, 0.1, 0.5, 0.9, 0.99])
def test_kepler_newton(e):
    m = np.linspace(-20.0, 20.0, 401)
    ecc = orbits.solve_kepler(m, e)
    np.testing.assert_allclose(ecc - e * np.sin(ecc), m, atol=1e-12)
    assert np.all(np.diff(ecc) > 0)  # continuous across revolutions
    th = orbits.anomaly_eccentric_to_true(ecc, e)
    np.testing.assert_allclose(orbits.anomaly_true_to_mean(th, e), m, atol=1e-10)


def test_true_anomaly_clock():
    assert orbits.true_anomaly(E04, 0.0) == pytest.approx(E04.theta0)
    assert orbits.true_anomaly(E04, E04.period) == pytest.approx(E04.theta0 + 2 * math.pi)
    th = orbits.true_anomaly(E04, np.linspace(0, E04.period, 200))
    assert np.all(np.diff(th) > 0)
    # d theta/dt = k^2 rho^2 (the relation behind the YA scaling)
    dt = 1e-2
    rate = (orbits.true_anomaly(E04, 100 + dt) - orbits.true_anomaly(E04, 100 - dt)) / (2 * dt)
    thm = orbits.true_anomaly(E04, 100.0)
    assert rate == pytest.approx(E04.k2 * E04.rho(thm) ** 2, rel=1e-8)


# --------------------------------------------------------------------------------------------
# frames
# --------------------------------------------------------------------------------------------
def test_frame_axes_and_round_trip():
    hill = np.array([1.0, 2.0, 3.0, 4.0, 5.0, 6.0])  # R, along-track, H
    lvlh = orbits.hill_to_lvlh(hill)
    # x = V-bar = along-track, y = -H, z = R-bar = towards the centre = -radial
    np.testing.assert_array_equal(lvlh, [2.0, -3.0, -1.0, 5.0, -6.0, -4.0])
    np.testing.assert_array_equal(orbits.lvlh_to_hill(lvlh), hill)
    rng = np.random.default_rng(0)
    many = rng.normal(size=(50, 6))
    np.testing.assert_allclose(orbits.lvlh_to_hill(orbits.hill_to_lvlh(many)), many, atol=0)
    np.testing.assert_allclose(orbits.convert_frame(orbits.convert_frame(many, "lvlh", "hill"),
                                                    "hill", "lvlh"), many, atol=0)
    np.testing.assert_array_equal(orbits.convert_frame(many, "hill", "hill"), many)
    assert np.linalg.det(orbits.HILL_TO_LVLH) == pytest.approx(1.0)  # both right-handed
    with pytest.raises(BerthError, match="unknown frame"):
        orbits.convert_frame(hill, "hill", "eci")


@pytest.mark.parametrize("orbit", [LEO, E04], ids=["circular", "e0.4"])
def test_frames_against_inertial_geometry(orbit):
    """LVLH x along the target's velocity (circular) / its along-track, z towards the centre,
    y opposite to the angular momentum; and the inertial round trip is exact."""
    r_t, v_t = motion.target_inertial(orbit, 123.0)
    h = np.cross(r_t, v_t)
    def offset(state):
        r_c, _ = motion.relative_to_inertial(r_t, v_t, state, "lvlh")
        return (r_c - r_t) / np.linalg.norm(r_c - r_t)
    along = np.cross(h, r_t) / np.linalg.norm(np.cross(h, r_t))
    np.testing.assert_allclose(offset([1, 0, 0, 0, 0, 0]), along, atol=1e-12)
    np.testing.assert_allclose(offset([0, 0, 1, 0, 0, 0]), -r_t / np.linalg.norm(r_t), atol=1e-12)
    np.testing.assert_allclose(offset([0, 1, 0, 0, 0, 0]), -h / np.linalg.norm(h), atol=1e-12)
    if orbit.e == 0:
        np.testing.assert_allclose(along, v_t / np.linalg.norm(v_t), atol=1e-12)
    x = np.array([-80.0, 5.0, 12.0, 0.03, -0.01, 0.02])
    r_c, v_c = motion.relative_to_inertial(r_t, v_t, x, "lvlh")
    np.testing.assert_allclose(motion.inertial_to_relative(r_t, v_t, r_c, v_c, "lvlh"), x,
                               atol=1e-8)
    # a point fixed in the rotating frame co-rotates: its inertial velocity is omega x offset
    r_c, v_c = motion.relative_to_inertial(r_t, v_t, [0, 0, -10, 0, 0, 0], "lvlh")
    omega = h / np.dot(r_t, r_t)
    np.testing.assert_allclose(v_c - v_t, np.cross(omega, r_c - r_t), atol=1e-15)


def test_sign_higher_orbit_drifts_behind():
    """A chaser 10 m above the target (Hill x > 0, LVLH z < 0) at rest drifts backwards."""
    t = [LEO.period / 2]
    for model in ("hcw", "ya", "two-body"):
        lvlh = motion.propagate(model, LEO, [0, 0, -10, 0, 0, 0], t, frame="lvlh")[0]
        hill = motion.propagate(model, LEO, [10, 0, 0, 0, 0, 0], t, frame="hill")[0]
        assert lvlh[0] < -100  # behind: LVLH x (V-bar) negative, ~ -3 pi * 10 m
        assert hill[1] < -100  # the same in Hill: along-track negative
        np.testing.assert_allclose(orbits.hill_to_lvlh(hill), lvlh, atol=1e-6)


# --------------------------------------------------------------------------------------------
# state transition matrices
# --------------------------------------------------------------------------------------------
def _models_and_orbits():
    return [("hcw", LEO), ("hcw", LLO), ("ya", LEO), ("ya", E01), ("ya", E04), ("ya", MOON_E03)]


@pytest.mark.parametrize(("model", "orbit"), _models_and_orbits())
@pytest.mark.parametrize("frame", ["hill", "lvlh"])
def test_stm_identity_composition_determinant(model, orbit, frame):
    T = orbit.period
    np.testing.assert_allclose(motion.stm(model, orbit, 77.0, 77.0, frame), np.eye(6), atol=1e-12)
    for t0, t1, t2 in [(0.0, 0.3 * T, 0.9 * T), (-0.2 * T, 1.3 * T, 2.7 * T), (0.5 * T, 0.1 * T,
                                                                                -0.4 * T)]:
        p10 = motion.stm(model, orbit, t1, t0, frame)
        p21 = motion.stm(model, orbit, t2, t1, frame)
        p20 = motion.stm(model, orbit, t2, t0, frame)
        scale = np.abs(p20).max()
        np.testing.assert_allclose(p21 @ p10, p20, atol=1e-10 * scale)
        assert np.linalg.det(p20) == pytest.approx(1.0, abs=1e-8)


def test_ya_fundamental_inverse_is_exact():
    for e in (0.0, 0.1, 0.5, 0.9):
        for th in (-2.0, 0.0, 0.7, 3.0):
            np.testing.assert_allclose(
                motion.ya_fundamental_inverse(e, th) @ motion.ya_fundamental(e, th, 0.0), np.eye(4),
                atol=1e-13)


@pytest.mark.parametrize("orbit", [E01, E04, MOON_E03], ids=["e0.1", "e0.4", "moon-e0.3"])
def test_ya_satisfies_linearised_elliptic_equations(orbit):
    """dPhi/dt = A(t) Phi with A(t) the linearised relative motion about an elliptical orbit, in
    Hill axes (x'' = 2w y' + w' y + w^2 x + 2 mu/r^3 x, y'' = -2w x' - w' x + w^2 y - mu/r^3 y,
    z'' = -mu/r^3 z, w = theta rate): an independent check of the YA formulas, the scaling and
    the LVLH <-> Hill signs."""
    mu, t0, dt = orbit.mu, 0.0, 1e-2
    for t in (0.1 * orbit.period, 0.55 * orbit.period, 1.7 * orbit.period):
        th = float(orbits.true_anomaly(orbit, t))
        r = float(orbit.radius_at(th))
        w = orbit.h / r**2
        rdot = math.sqrt(mu / orbit.p) * orbit.e * math.sin(th)
        wdot = -2 * rdot * w / r
        g = mu / r**3
        A = np.zeros((6, 6))
        A[:3, 3:] = np.eye(3)
        A[3, :] = [w**2 + 2 * g, wdot, 0, 0, 2 * w, 0]
        A[4, :] = [-wdot, w**2 - g, 0, -2 * w, 0, 0]
        A[5, :] = [0, 0, -g, 0, 0, 0]
        dphi = (motion.stm("ya", orbit, t + dt, t0, "hill")
                - motion.stm("ya", orbit, t - dt, t0, "hill"))
        dphi /= 2 * dt
        rhs = A @ motion.stm("ya", orbit, t, t0, "hill")
        np.testing.assert_allclose(dphi, rhs, atol=1e-7 * np.abs(rhs).max())


def test_ya_at_zero_eccentricity_equals_hcw():
    moon = orbits.Orbit(orbits.R_MOON + 100e3, 0.0, -0.4, orbits.MOON)
    for orbit in (orbits.Orbit(6778e3, 0.0, 1.1), moon):
        for t0, t in [(0.0, 1000.0), (500.0, 2.3 * orbit.period), (100.0, -800.0)]:
            ya = motion.stm("ya", orbit, t, t0, "hill")
            np.testing.assert_allclose(ya, motion.hcw_stm(orbit.n, t - t0),
                                       atol=1e-9 * np.abs(ya).max())


def test_hcw_drift_free_condition_is_periodic():
    n = LEO.n
    x0 = np.array([50.0, -30.0, 10.0, 0.02, -2 * n * 50.0, 0.01])  # Hill, vy0 = -2 n x0
    after = motion.propagate("hcw", LEO, x0, [LEO.period], frame="hill")[0]
    np.testing.assert_allclose(after, x0, atol=1e-9)
    # without the condition the along-track position drifts by -(6 n x0 + 3 vy0) per second
    x1 = x0.copy()
    x1[4] = 0.0
    drifted = motion.propagate("hcw", LEO, x1, [LEO.period], frame="hill")[0]
    assert drifted[1] - x1[1] == pytest.approx(-6 * n * 50.0 * LEO.period, rel=1e-9)
    # the nonlinear motion agrees to second order (linearisation error mm on 60 m)
    true = motion.propagate("two-body", LEO, x0, [LEO.period], frame="hill")[0]
    assert np.linalg.norm(true[:3] - x0[:3]) < K_POS * 60.0**2 / LEO.a


def test_propagate_frames_consistent():
    x = _state(E01)
    ts = [0.0, 600.0, 4000.0]
    lvlh = motion.propagate("ya", E01, x, ts, frame="lvlh")
    hill = motion.propagate("ya", E01, orbits.lvlh_to_hill(x), ts, frame="hill")
    np.testing.assert_allclose(orbits.lvlh_to_hill(lvlh), hill, atol=1e-9)
    tb_l = motion.propagate("two-body", E01, x, ts, frame="lvlh")
    tb_h = motion.propagate("two-body", E01, orbits.lvlh_to_hill(x), ts, frame="hill")
    np.testing.assert_allclose(orbits.lvlh_to_hill(tb_l), tb_h, atol=1e-8)
    np.testing.assert_allclose(tb_l[0], x, atol=0)


# --------------------------------------------------------------------------------------------
# linear models against the nonlinear two-body reference
# --------------------------------------------------------------------------------------------
def _errors(model, orbit, x0, ts):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", motion.EccentricityWarning)
        lin = motion.propagate(model, orbit, x0, ts)
    true = motion.propagate("two-body", orbit, x0, ts)
    return (np.linalg.norm(lin[:, :3] - true[:, :3], axis=1),
            np.linalg.norm(lin[:, 3:] - true[:, 3:], axis=1), true)


@pytest.mark.parametrize("name", list(ORBITS))
def test_linear_models_agree_with_two_body_to_second_order(name):
    orbit = ORBITS[name]
    model = "hcw" if orbit.e == 0 else "ya"
    ts = np.linspace(0.0, orbit.period, 41)
    r_p = orbit.a * (1 - orbit.e)
    n_p = orbit.h / r_p**2
    for x0 in (_state(orbit), np.array([0.0, 0.0, -100.0, 0.0, 0.0, 0.0])):
        err_r, err_v, true = _errors(model, orbit, x0, ts)
        rho = np.linalg.norm(true[:, :3], axis=1).max()
        assert err_r.max() <= K_POS * rho**2 / r_p, (name, err_r.max(), rho**2 / r_p)
        assert err_v.max() <= K_POS * n_p * rho**2 / r_p
        half_r, _, _ = _errors(model, orbit, x0 / 2, ts)
        assert err_r.max() / half_r.max() == pytest.approx(4.0, rel=0.02)  # quadratic
    if orbit.e == 0:  # at e = 0 YA is HCW, so it passes the same test
        err_ya, _, _ = _errors("ya", orbit, _state(orbit), ts)
        err_hcw, _, _ = _errors("hcw", orbit, _state(orbit), ts)
        np.testing.assert_allclose(err_ya, err_hcw, atol=1e-9)


@pytest.mark.parametrize("name", ["e0.1", "e0.4", "moon-e0.3"])
def test_hcw_drifts_on_an_elliptical_orbit(name):
    orbit = ORBITS[name]
    ts = np.linspace(0.0, orbit.period, 41)
    x0 = _state(orbit)
    err_hcw, _, _ = _errors("hcw", orbit, x0, ts)
    err_ya, _, _ = _errors("ya", orbit, x0, ts)
    assert err_hcw[-1] > 100 * err_ya.max()  # metres against millimetres
    assert err_hcw[-1] > 0.1 * np.linalg.norm(x0[:3])  # tens of percent of the range
    half_orbit = len(ts) // 2
    assert err_hcw[half_orbit:].mean() > 2 * err_hcw[:half_orbit].mean()  # it grows
    half, _, _ = _errors("hcw", orbit, x0 / 2, ts)
    assert err_hcw.max() / half.max() == pytest.approx(2.0, rel=0.02)  # first order: wrong model


def test_hcw_warns_above_e_001():
    with pytest.warns(motion.EccentricityWarning, match=r"e = 0\.02 > 0\.01"):
        motion.propagate("hcw", orbits.Orbit(7000e3, 0.02), _state(LEO), [100.0])
    with pytest.warns(motion.EccentricityWarning):
        motion.stm("hcw", E01, 100.0)
    with pytest.warns(motion.EccentricityWarning):
        guidance.plan_approach("hcw", E01, [-100, 0, 0, 0, 0, 0], truth="ya")
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        motion.propagate("hcw", orbits.Orbit(7000e3, 0.005), _state(LEO), [100.0])
        motion.propagate("ya", E04, _state(E04), [100.0])


def test_two_body_integration_is_far_below_linearisation_error():
    """Tightening the reference's tolerances changes it by far less than the errors it bounds."""
    ts = np.linspace(0, E04.period, 9)
    a = motion.propagate_two_body(E04, _state(E04), ts)
    b = motion.propagate_two_body(E04, _state(E04), ts, rtol=1e-13, atol_m=1e-11)
    assert np.abs(a[:, :3] - b[:, :3]).max() < 1e-6  # vs. linearisation errors of ~1e-3 m
    back = motion.propagate_two_body(E04, a[-1], [0.0], t0=E04.period)[0]  # backwards in time
    np.testing.assert_allclose(back, _state(E04), atol=1e-6)


# --------------------------------------------------------------------------------------------
# propagation with impulses
# --------------------------------------------------------------------------------------------
def test_step_applies_the_impulse_then_propagates():
    x = np.array([-100.0, 0, 0, 0, 0, 0])
    dv = np.array([0.01, 0.0, -0.005])
    got = motion.step("ya", E01, x, 50.0, 300.0, dv)
    want = motion.propagate("ya", E01, x + np.r_[0, 0, 0, dv], [350.0], t0=50.0)[0]
    np.testing.assert_allclose(got, want, atol=1e-12)
    np.testing.assert_allclose(motion.step("ya", E01, x, 0.0, 0.0), x, atol=1e-12)


def test_propagate_impulsive_matches_piecewise_propagation():
    prop = motion.make_propagator("ya", E01)
    x0 = np.array([-100.0, 0, 0, 0, 0, 0])
    burns = [(100.0, [0.02, 0, 0]), (400.0, [0, 0, 0.01])]
    out = motion.propagate_impulsive(prop, x0, 0.0, burns, [50.0, 100.0, 250.0, 400.0, 700.0])
    a = motion.step("ya", E01, x0, 0.0, 100.0)
    b = motion.step("ya", E01, a, 100.0, 300.0, [0.02, 0, 0])
    np.testing.assert_allclose(out[1], a + np.r_[0, 0, 0, 0.02, 0, 0], atol=1e-12)  # post-burn
    np.testing.assert_allclose(out[3], b + np.r_[0, 0, 0, 0, 0, 0.01], atol=1e-12)
    np.testing.assert_allclose(out[4], motion.step("ya", E01, b, 400.0, 300.0, [0, 0, 0.01]),
                               atol=1e-12)
    with pytest.raises(BerthError, match="sorted"):
        motion.propagate_impulsive(prop, x0, 0.0, burns, [5.0, 1.0])


# --------------------------------------------------------------------------------------------
# approach guidance
# --------------------------------------------------------------------------------------------
def _rotation(axis, angle):
    k = np.asarray(axis, float) / np.linalg.norm(axis)
    K = np.array([[0, -k[2], k[1]], [k[2], 0, -k[0]], [-k[1], k[0], 0]])
    return np.eye(3) + math.sin(angle) * K + (1 - math.cos(angle)) * K @ K


def _hold_state(orbit):
    x0 = np.array([*guidance.DEFAULT_HOLD_LVLH, 0.0, 0.0, 0.0])
    x0[3:] = guidance.hold_velocity("ya", orbit, 0.0, x0[:3])
    return x0


@pytest.mark.parametrize("name", ["leo", "e0.1", "e0.4", "llo"])
def test_guidance_reaches_capture_zone_against_nonlinear_truth(name):
    orbit = ORBITS[name]
    ap = guidance.plan_approach("ya", orbit, _hold_state(orbit))  # truth: two-body
    assert ap.captured and ap.miss < 1e-3 and ap.speed < 1e-3
    assert np.all(np.diff(ap.t) > 0)
    assert len(ap.burns) == 4 * (3 + 2)
    assert ap.states[:, 0].max() < 0  # stays behind the target, never overshoots it
    np.testing.assert_allclose(ap.final_state[:3], guidance.DEFAULT_WAYPOINTS_LVLH[-1], atol=1e-3)
    for (_t, x_arr), wp in zip(ap.arrivals, guidance.DEFAULT_WAYPOINTS_LVLH, strict=True):
        assert np.linalg.norm(x_arr[:3] - wp) < 1e-3
    assert 0.05 < ap.total_dv < 0.5  # m/s for 100 m in ~half an orbit
    # the same burns replayed through the step machinery give the same trajectory
    replay = motion.propagate_impulsive(motion.make_propagator("two-body", orbit), ap.states[0],
                                        ap.t[0], ap.burns[1:], ap.t[1:])
    np.testing.assert_allclose(replay, ap.states[1:], atol=1e-6)


@pytest.mark.parametrize("name", ["leo", "e0.1", "llo"])
def test_guidance_is_closed_loop_under_burn_and_navigation_errors(name):
    """3 % over-burn, 2 deg pointing error, 2 cm / 20 um/s navigation noise: the re-targeting
    corrections keep the miss at the navigation noise level, open loop misses ~5x more."""
    orbit = ORBITS[name]
    actuator_matrix = 1.03 * _rotation([1, 1, 1], math.radians(2.0))

    def run(corrections):
        rng = np.random.default_rng(1)
        return guidance.plan_approach(
            "ya", orbit, _hold_state(orbit), corrections=corrections,
            actuator=lambda dv: actuator_matrix @ dv,
            navigation=lambda x, _t: x + np.r_[rng.normal(0, 0.02, 3), rng.normal(0, 2e-5, 3)],
        )

    closed, open_ = run(3), run(0)
    assert closed.captured
    assert closed.miss < 0.1 and closed.speed < 1e-3
    assert open_.miss > 2 * closed.miss
    assert any(b.kind == "correction" for b in closed.burns)
    assert not any(b.kind == "correction" for b in open_.burns)


def test_guidance_with_hcw_on_elliptical_orbit_is_rescued_by_corrections():
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", motion.EccentricityWarning)
        open_ = guidance.plan_approach("hcw", E04, _hold_state(E04), corrections=0)
        closed = guidance.plan_approach("hcw", E04, _hold_state(E04), corrections=3)
    ya = guidance.plan_approach("ya", E04, _hold_state(E04), corrections=0)
    assert ya.miss < 1e-3 < closed.miss < open_.miss


def test_guidance_options():
    ap = guidance.plan_approach("hcw", LEO, [-100, 0, 0, 0, 0, 0], [(-10, 0, 0)], leg_times=1200.0,
                                hold_times=300.0, corrections=0, truth="hcw", frame="lvlh",
                         sample_dt=60.0)
    assert ap.t_end == pytest.approx(1500.0)
    assert ap.captured and ap.miss < 1e-9
    assert [b.kind for b in ap.burns] == ["transfer", "arrival"]
    start = orbits.lvlh_to_hill([-100, 0, 0, 0, 0, 0])
    hill = guidance.plan_approach("hcw", LEO, start, [(0, -10, 0)],
                                  leg_times=1200.0, corrections=0, truth="hcw", frame="hill")
    np.testing.assert_allclose(orbits.hill_to_lvlh(hill.states[-1]), ap.states[-1 - 5], atol=1e-9)
    with pytest.raises(BerthError, match="leg_times"):
        guidance.plan_approach("ya", LEO, [-100, 0, 0, 0, 0, 0], leg_times=[100.0])
    with pytest.raises(BerthError, match="waypoints"):
        guidance.plan_approach("ya", LEO, [-100, 0, 0, 0, 0, 0], [(1, 2)])
    with pytest.raises(BerthError, match="guidance model"):
        guidance.plan_approach("two-body", LEO, [-100, 0, 0, 0, 0, 0])
    with pytest.raises(BerthError, match="6 finite numbers"):
        guidance.plan_approach("ya", LEO, [-100, 0, 0, 0, 0])
