"""The plain-numpy statements of the models (models/paper_reference.py and
models/extended_reference.py)
against the compiled ones, and the extended reference against the paper's in its zero-offset,
no-X_n limit: right-hand sides, stick forces, switch functions, stick resets and mode logic, for
seeded random states, parameter sets and every mode."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from berthcli.io.config import load_scenario
from berthcli.models import contact
from berthcli.models import extended as ext
from berthcli.models import extended_reference as xref
from berthcli.models import paper as lpm
from berthcli.models import paper_reference as pref
from berthcli.models.extended import extended_vector
from berthcli.models.params import (
    BREAKAWAY,
    SLIP,
    STICK,
    ExtendedArm,
    Geometry,
    LPMParams,
)

ROOT = Path(__file__).resolve().parents[2]
BUNDLED = load_scenario(ROOT / "configs/paper_1mms.toml").geometry
MODES = (STICK, SLIP, BREAKAWAY)
CASES = 60  # random (parameters, state) pairs per test and configuration
RTOL = 1e-12


def assert_close(ref, compiled, what: str, block: int = 3) -> None:
    """Equal to RTOL relative to the largest entry of each ``block`` consecutive entries."""
    ref = np.atleast_1d(np.asarray(ref, dtype=float))
    compiled = np.atleast_1d(np.asarray(compiled, dtype=float))
    assert ref.shape == compiled.shape, what
    for i in range(0, ref.size, block):
        a, b = ref[i : i + block], compiled[i : i + block]
        scale = max(np.abs(a).max(), np.abs(b).max())
        assert np.abs(a - b).max() <= RTOL * scale, (what, i, a, b)


def assert_switch_close(ref, compiled, what: str) -> None:
    """Switch functions: equal to RTOL of max(1, |g|) (each is dimensionless, O(1) near zero)."""
    for a, b in zip(ref, compiled, strict=True):
        assert abs(a - b) <= RTOL * max(1.0, abs(a), abs(b)), (what, ref, compiled)


def random_lpm(rng: np.random.Generator, slip_axes: str) -> LPMParams:
    """Masses, arm, contact and friction drawn over (and beyond) the calibration ranges,
    with zeros in the arm, as Table 4 has."""
    k = rng.uniform(0.0, 2e5, 3) * (rng.random(3) > 0.2)
    c = rng.uniform(0.0, 2e5, 3) * (rng.random(3) > 0.2)
    mu_s = rng.uniform(0.2, 1.0)
    return LPMParams.of(
        m_chaser=rng.uniform(500.0, 3000.0), m_target=rng.uniform(50.0, 1000.0),
        m_ee=rng.uniform(2.0, 50.0), k_arm=tuple(k), c_arm=tuple(c),
        k_sx=rng.uniform(1e6, 1e8), c_sx=rng.uniform(0.0, 10.0), k_dx=rng.uniform(1e6, 1e8),
        c_dx=rng.uniform(0.0, 10.0), mu_s=mu_s, mu_d=rng.uniform(0.05, 1.0) * mu_s,
        eps_v=10.0 ** rng.uniform(-6.0, -4.0), slip_axes=slip_axes,
    )  # fmt: skip


def random_paper_state(rng: np.random.Generator, eps_v: float) -> np.ndarray:
    """q ~ 10 um, u ~ 1 mm/s; the ee-target relative velocity outside, near or inside the
    stick band (each component scaled separately, so x may sit outside while y, z are in)."""
    y = np.concatenate([rng.normal(0.0, 1e-5, 9), rng.normal(0.0, 1e-3, 9)])
    scale = eps_v * 10.0 ** rng.uniform(-2.0, 2.0, 3)
    y[15:18] = y[12:15] + rng.normal(0.0, 1.0, 3) * scale
    return y


def random_geometry(rng: np.random.Generator) -> Geometry:
    def vec(s):
        return tuple(rng.normal(0.0, s, 3))

    return Geometry((0.0, 0.0, 0.0), tuple(rng.uniform(100.0, 3000.0, 3)),
                    tuple(rng.uniform(5.0, 200.0, 3)), tuple(rng.uniform(0.01, 0.5, 3)),
                    vec(1.0), vec(0.3), vec(0.2), vec(0.7))


GEOMETRIES = {
    "bundled": lambda rng: BUNDLED,
    "zero": lambda rng: Geometry.zero((0.0, 0.0, 0.0)),
    "random": random_geometry,
}


def random_arm(rng: np.random.Generator) -> ExtendedArm:
    return ExtendedArm.of(K_t=10.0 ** rng.uniform(3, 7, 3), C_t=10.0 ** rng.uniform(0, 4, 3),
                          K_r=10.0 ** rng.uniform(0, 5, 3), C_r=10.0 ** rng.uniform(-3, 3, 3))


def random_extended_state(rng: np.random.Generator, p: np.ndarray) -> np.ndarray:
    """q ~ 10 um, th ~ 0.1 mrad, u ~ 1 mm/s, w ~ 10 mrad/s; the contact points' relative
    velocity brought outside, near or inside the band by adjusting u3."""
    y = np.concatenate([rng.normal(0.0, 1e-5, 9), rng.normal(0.0, 1e-4, 9),
                        rng.normal(0.0, 1e-3, 9), rng.normal(0.0, 1e-2, 9)])
    eps_v = p[ext.EPSV]
    target = rng.normal(0.0, 1.0, 3) * eps_v * 10.0 ** rng.uniform(-2.0, 2.0, 3)
    y[ext.U3 : ext.U3 + 3] += target - np.array(ext.contact_velocity(y, p))
    return y


def extended_case(rng, geometry: str, slip_axes: str, net_normal: bool):
    lp = random_lpm(rng, slip_axes)
    p = extended_vector(lp, GEOMETRIES[geometry](rng), random_arm(rng), net_normal)
    return p, random_extended_state(rng, p)


# --------------------------------------------------------------------------------------------
# the paper's model, eq. (1)-(7)
# --------------------------------------------------------------------------------------------
@pytest.mark.parametrize("slip_axes", ["yz", "xyz"])
@pytest.mark.parametrize("mode", MODES)
def test_paper_reference_rhs_equals_the_compiled_rhs(mode, slip_axes):
    rng = np.random.default_rng(100 + mode + 10 * (slip_axes == "xyz"))
    for _ in range(CASES):
        p = random_lpm(rng, slip_axes).as_array()
        named = pref.PaperParams.from_vector(p)
        y = random_paper_state(rng, named.eps_v)
        n = rng.uniform(0.0, 500.0)
        dy = np.empty(18)
        lpm.rhs(y, p, mode, n, dy)
        assert_close(pref.rhs(y, named, mode, n), dy, f"rhs, mode {mode}")
        assert_close(pref.required_stick_force(y, named), lpm.required_stick_force(y, p),
                     "F_req", block=2)


@pytest.mark.parametrize("slip_axes", ["yz", "xyz"])
def test_paper_reference_switches_resets_and_modes_equal_the_compiled(slip_axes):
    rng = np.random.default_rng(200 + (slip_axes == "xyz"))
    seen = set()
    for _ in range(CASES):
        p = random_lpm(rng, slip_axes).as_array()
        named = pref.PaperParams.from_vector(p)
        y = random_paper_state(rng, named.eps_v)
        # F_req is near mu_s N in some cases, so every switch outcome occurs
        n = np.hypot(*lpm.required_stick_force(y, p)) / named.mu_s * rng.uniform(0.5, 2.0)
        v0 = random_paper_state(rng, named.eps_v)[15:18] - y[12:15]
        for mode in MODES:
            assert_switch_close(pref.switch_values(mode, y, named, n, v0),
                                lpm.switch_values(mode, y, p, n, *v0), f"switch, mode {mode}")
            y_c = y.copy()
            new = lpm.next_mode(mode, y_c, p, n, *v0)
            new_ref, y_ref = pref.next_mode(mode, y, named, n, v0)
            assert new_ref == new
            assert_close(y_ref, y_c, f"next_mode state, mode {mode}")
            seen.add((mode, new))
        y_c = y.copy()
        lpm.stick_reset(y_c, p)
        assert_close(pref.stick_reset(y, named), y_c, "stick reset")
        y_c = y.copy()
        new = lpm.initial_mode(y_c, p, n)
        new_ref, y_ref = pref.initial_mode(y, named, n)
        assert new_ref == new
        assert_close(y_ref, y_c, "initial_mode state")
    # the cases cover every outcome of a switch: stick -> breakaway, breakaway -> slip, and the
    # reset into stick or breakaway (slip_axes "xyz": stick -> slip, reset into slip too)
    for outcome in ((STICK, BREAKAWAY), (BREAKAWAY, SLIP), (SLIP, STICK), (SLIP, BREAKAWAY)):
        assert outcome in seen
    if slip_axes == "xyz":
        assert (STICK, SLIP) in seen and (SLIP, SLIP) in seen


def test_stick_reset_zeroes_the_tangential_relative_velocity_and_conserves_momentum():
    rng = np.random.default_rng(300)
    for _ in range(CASES):
        named = pref.PaperParams.from_vector(random_lpm(rng, "yz").as_array())
        y = random_paper_state(rng, named.eps_v)
        after = pref.stick_reset(y, named)
        _, _, _, _, u2, u3 = pref.unpack(after)
        assert np.all(np.abs((u3 - u2)[1:]) <= 1e-15 * np.abs(y[12:]).max())
        before_p = named.m2 * y[12:15] + named.m3 * y[15:18]
        np.testing.assert_allclose(named.m2 * u2 + named.m3 * u3, before_p, rtol=1e-13,
                                   atol=1e-16 * np.abs(before_p).max())


def test_stick_force_keeps_ee_and_target_together():
    """In STICK the reference's tangential accelerations of ee and target are equal (Karnopp)."""
    rng = np.random.default_rng(301)
    for _ in range(CASES):
        named = pref.PaperParams.from_vector(random_lpm(rng, "yz").as_array())
        _, a2, a3 = pref.accelerations(random_paper_state(rng, named.eps_v), named, STICK, 300.0)
        assert_close(a3[1:], a2[1:], "stick accelerations", block=2)


def test_paper_reference_normal_forces_equal_the_compiled_ones():
    rng = np.random.default_rng(400)
    t = np.linspace(0.0, 0.01, 41)
    for _ in range(10):
        p = random_lpm(rng, "yz")
        named = pref.PaperParams.from_vector(p.as_array())
        pen = rng.normal(5e-6, 3e-6, (t.size, 2))  # some negative: the clip at zero matters
        rate = rng.normal(0.0, 1e-4, (t.size, 2))
        f_sx, f_dx = pref.clamp_normal_forces(named, pen[:, 0], pen[:, 1], rate[:, 0], rate[:, 1])
        compiled = contact.clamp_forces_at(t, (p.k_sx, p.k_dx), (p.c_sx, p.c_dx), t, pen, rate)
        np.testing.assert_array_equal(np.column_stack([f_sx, f_dx]), compiled)
        assert (f_sx == 0.0).any() and (f_sx > 0.0).any()
        times, total, diff = contact.clamp_force_table(p.k_sx, p.c_sx, p.k_dx, p.c_dx, t, pen, rate)
        at = np.isin(times, t)
        np.testing.assert_allclose(total[at], f_sx + f_dx, rtol=1e-15)
        np.testing.assert_allclose(diff[at], f_sx - f_dx, rtol=1e-15, atol=1e-15 * total.max())


# --------------------------------------------------------------------------------------------
# the extended model
# --------------------------------------------------------------------------------------------
CONFIGS = [(g, a, x) for g in GEOMETRIES for a in ("yz", "xyz") for x in (True, False)]


@pytest.mark.parametrize("geometry,slip_axes,net_normal", CONFIGS)
def test_extended_reference_equals_the_compiled_model(geometry, slip_axes, net_normal):
    rng = np.random.default_rng(800 + CONFIGS.index((geometry, slip_axes, net_normal)))
    for _ in range(CASES):
        p, y = extended_case(rng, geometry, slip_axes, net_normal)
        named = xref.ExtendedParams.from_vector(p)
        n_total, n_diff = rng.uniform(0.0, 500.0), rng.normal(0.0, 5.0)
        wa, wb, wd = ext.contact_compliance(p)
        assert_close(np.linalg.inv(xref.tangential_compliance(named)).ravel(),
                     [wa, wb, wb, wd], "W_t^-1", block=4)
        assert_close(xref.contact_velocity(y, named), ext.contact_velocity(y, p), "v_c")
        assert_close(xref.stick_force(y, named, n_diff), ext.stick_force(y, p, n_diff), "F_req",
                     block=2)
        for mode in MODES:
            dy = np.empty(36)
            f_req = ext.rhs(y, p, mode, n_total, n_diff, dy)
            assert_close(xref.rhs(y, named, mode, n_total, n_diff), dy, f"rhs, mode {mode}")
            assert_close(xref.stick_force(y, named, n_diff), f_req, "F_req of rhs", block=2)
        y_c = y.copy()
        ext.stick_reset(y_c, p)
        y_ref = xref.stick_reset(y, named)
        assert_close(y_ref, y_c, "stick reset")
        residual = np.abs(xref.contact_velocity(y_ref, named)[1:]).max()
        assert residual <= 1e-12 * np.abs(y[ext.U1:]).max()


@pytest.mark.parametrize("slip_axes", ["yz", "xyz"])
@pytest.mark.parametrize("geometry", list(GEOMETRIES))
def test_extended_reference_switches_and_modes_equal_the_compiled(geometry, slip_axes):
    rng = np.random.default_rng(500 + list(GEOMETRIES).index(geometry) + 10 * (slip_axes == "xyz"))
    seen = set()
    for _ in range(CASES):
        p, y = extended_case(rng, geometry, slip_axes, net_normal=True)
        named = xref.ExtendedParams.from_vector(p)
        n_diff = rng.normal(0.0, 5.0)
        n_total = (np.hypot(*ext.stick_force(y, p, n_diff)) / named.mu_s
                   * rng.uniform(0.5, 2.0))
        v0 = np.array(ext.contact_velocity(random_extended_state(rng, p), p))
        for mode in MODES:
            assert_switch_close(xref.switch_values(mode, y, named, n_total, n_diff, v0),
                                ext.switch_values(mode, y, p, n_total, n_diff, *v0),
                                f"switch, mode {mode}")
            y_c = y.copy()
            new = ext.next_mode(mode, y_c, p, n_total, n_diff, *v0)
            new_ref, y_ref = xref.next_mode(mode, y, named, n_total, n_diff, v0)
            assert new_ref == new
            assert_close(y_ref, y_c, f"next_mode state, mode {mode}")
            seen.add((mode, new))
        y_c = y.copy()
        new = ext.initial_mode(y_c, p, n_total, n_diff)
        new_ref, y_ref = xref.initial_mode(y, named, n_total, n_diff)
        assert new_ref == new
        assert_close(y_ref, y_c, "initial_mode state")
    for outcome in ((STICK, BREAKAWAY), (BREAKAWAY, SLIP), (SLIP, STICK), (SLIP, BREAKAWAY)):
        assert outcome in seen


def test_extended_stick_reset_conserves_linear_and_angular_momentum():
    rng = np.random.default_rng(600)
    for _ in range(CASES):
        p, y = extended_case(rng, "random", "yz", True)
        after = xref.stick_reset(y, xref.ExtendedParams.from_vector(p))
        (lin0, ang0), (lin1, ang1) = (ext.momentum(v, p) for v in (y, after))
        assert_close(lin1[0], lin0[0], "linear momentum")
        assert_close(ang1[0], ang0[0], "angular momentum")


# --------------------------------------------------------------------------------------------
# the extended model's promise: zero offsets and X_n off give eq. (7)
# --------------------------------------------------------------------------------------------
def embed(y18: np.ndarray, rng: np.random.Generator | None = None) -> np.ndarray:
    """The 18-state as a 36-state; with ``rng``, random rotations and rates added."""
    y = np.zeros(36)
    y[ext.CHANNELS] = y18
    if rng is not None:
        y[ext.TH1 : ext.TH1 + 9] = rng.normal(0.0, 1e-4, 9)
        y[ext.W1 : ext.W1 + 9] = rng.normal(0.0, 1e-2, 9)
    return y


@pytest.mark.parametrize("slip_axes", ["yz", "xyz"])
def test_extended_reference_reduces_to_the_paper_reference(slip_axes):
    """Zero offsets, X_n off, K_t = k_R, C_t = c_R: the translations follow eq. (7) whatever
    the (now decoupled) rotations do, and without rotations these stay zero."""
    rng = np.random.default_rng(700 + (slip_axes == "xyz"))
    for _ in range(CASES):
        lp = random_lpm(rng, slip_axes)
        arm = ExtendedArm.of(K_t=lp.k_arm, C_t=lp.c_arm, K_r=rng.uniform(1.0, 1e4, 3),
                             C_r=rng.uniform(0.0, 1e2, 3))
        pe = xref.ExtendedParams.from_vector(
            extended_vector(lp, Geometry.zero((0.0, 0.0, 0.0)), arm, net_normal=False))
        pp = pref.PaperParams.from_vector(lp.as_array())
        y18 = random_paper_state(rng, pp.eps_v)
        v0 = random_paper_state(rng, pp.eps_v)[15:18] - y18[12:15]
        n_diff = rng.normal(0.0, 50.0)
        n_total = np.hypot(*pref.required_stick_force(y18, pp)) / pp.mu_s * rng.uniform(0.5, 2)
        for y36 in (embed(y18), embed(y18, rng)):
            assert_close(xref.stick_force(y36, pe, n_diff), pref.required_stick_force(y18, pp),
                         "F_req", block=2)
            for mode in MODES:
                d36 = xref.rhs(y36, pe, mode, n_total, n_diff)
                assert_close(d36[ext.CHANNELS], pref.rhs(y18, pp, mode, n_total), "rhs")
                assert_switch_close(xref.switch_values(mode, y36, pe, n_total, n_diff, v0),
                                    pref.switch_values(mode, y18, pp, n_total, v0), "switch")
                m36, after36 = xref.next_mode(mode, y36, pe, n_total, n_diff, v0)
                m18, after18 = pref.next_mode(mode, y18, pp, n_total, v0)
                assert m36 == m18
                assert_close(after36[ext.CHANNELS], after18, "next_mode state")
            assert_close(xref.stick_reset(y36, pe)[ext.CHANNELS], pref.stick_reset(y18, pp),
                         "stick reset")
        d36 = xref.rhs(embed(y18), pe, SLIP, n_total, n_diff)
        np.testing.assert_array_equal(d36[ext.W1 : ext.W1 + 9], 0.0)
