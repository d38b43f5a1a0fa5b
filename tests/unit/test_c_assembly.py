"""The cooperative FMU's C composition (berthcli/fmu/src/berth_assembly.c) and the compiled
bundle (berthcli/models/assembly_kernel.py) are two implementations of one model: on random
states of configs/coop.toml run free-running, in every mode code, their right-hand sides,
switch functions, stick resets and mode changes agree to rounding."""

from __future__ import annotations

import ctypes
from pathlib import Path

import numpy as np
import pytest

from berthcli.fit import coop
from berthcli.fmu import coop as fmu_coop
from berthcli.fmu import export
from berthcli.io.coop_model import load_coop_model
from berthcli.io.traces import read_trace
from berthcli.models import assembly_kernel as ak
from berthcli.models import assembly_pack as ap

ROOT = Path(__file__).resolve().parents[2]
DOUBLES = np.ctypeslib.ndpointer(dtype=np.float64, flags="C_CONTIGUOUS")
N_CODES = 9  # two grasps, three modes each
TAU = 0.004


@pytest.fixture(scope="module")
def setup(tmp_path_factory):
    """(C library, kernel bundle, packed vector, start state) of configs/coop.toml free-running."""
    model = load_coop_model(ROOT / "configs/coop.toml").free_running()
    case = coop.case_of(model, read_trace(model.trace), 0.025)
    a = coop.assembly_of(model, case.captures)
    bundle, p, *_ = coop.compiled_inputs(a, case)
    folder = tmp_path_factory.mktemp("casm")
    sources = fmu_coop.write_model_sources(folder, a.n_bodies, len(a.grasps), a.n_jawed)
    export.compile_shared(sources, [folder], folder / "asm.so")
    lib = ctypes.CDLL(str(folder / "asm.so"))
    vp, i, d = ctypes.c_void_p, ctypes.c_int, ctypes.c_double
    lib.berth_asm_rhs.argtypes = [DOUBLES, DOUBLES, DOUBLES, i, d, vp, DOUBLES]
    lib.berth_asm_velocity.argtypes = [DOUBLES, DOUBLES, DOUBLES]
    lib.berth_asm_switches.argtypes = [i, DOUBLES, DOUBLES, DOUBLES, d, vp, DOUBLES]
    lib.berth_asm_stop.argtypes = [DOUBLES, DOUBLES, DOUBLES, i, i]
    lib.berth_asm_enter.argtypes = [DOUBLES, DOUBLES, DOUBLES, d, vp, i, i]
    lib.berth_asm_initial_mode.argtypes = [DOUBLES, DOUBLES, DOUBLES, d, vp]
    lib.berth_asm_next_mode.argtypes = [i, DOUBLES, DOUBLES, DOUBLES, d, vp]
    lib.berth_asm_clamps.argtypes = [DOUBLES, DOUBLES, i, DOUBLES, DOUBLES, DOUBLES]
    return lib, bundle, p, case.y0, a


def random_state(rng, y0, nb, nj, slow=1.0):
    """A state near the grasp pose: displacements ~10 um, rotations ~1e-4 rad, rates ~1 mm/s
    (times ``slow``), jaws ~1 um and ~0.1 mm/s, the grasps' slip ~1e-4 rad."""
    scale = np.concatenate([np.full(3 * nb, 1e-5), np.full(3 * nb, 1e-4),
                            np.full(6 * nb, 1e-3 * slow), np.full(2 * nj, 1e-6),
                            np.full(2 * nj, 1e-4 * slow), np.full(3 * nj, 1e-4)])
    return y0 + rng.normal(size=y0.size) * scale


def aux_of(a):
    return np.zeros(ap.aux_size(a.n_bodies, len(a.grasps), a.n_jawed))


def states(setup, n=4, slow=1.0, seed=7):
    lib, bundle, p, y0, a = setup
    rng = np.random.default_rng(seed)
    return [random_state(rng, y0, a.n_bodies, a.n_jawed, slow) for _ in range(n)]


def relative(got, want):
    return np.abs(got - want).max() / max(np.abs(want).max(), 1e-300)


@pytest.mark.parametrize("captured", [True, False], ids=["captured", "before-capture"])
def test_rhs_equals_the_kernel_in_every_mode(setup, captured):
    lib, bundle, p, y0, a = setup
    p = p.copy()
    if not captured:  # grasp b's jaws open until 10 ms: no actuator, no couple
        p[ap.grasp_offset(p, 1) + ap.G_CAP] = 0.01
    worst = 0.0
    for y in states(setup):
        for mode in range(N_CODES):
            want, got = np.empty(y.size), np.empty(y.size)
            ak.rhs(y, p, aux_of(a), mode, TAU, 0.0, 0.0, want)
            lib.berth_asm_rhs(y, p, aux_of(a), mode, TAU, None, got)
            worst = max(worst, relative(got, want))
    assert worst <= 1e-14


def test_switch_functions_equal_the_kernel_in_every_mode(setup):
    lib, bundle, p, y0, a = setup
    ys = states(setup, 5, slow=0.01)
    for y, yv in zip(ys[1:], ys[:-1], strict=True):
        for mode in range(N_CODES):
            want_aux, got_aux = aux_of(a), aux_of(a)
            ak.velocity(yv, p, want_aux, TAU)
            lib.berth_asm_velocity(yv, p, got_aux)
            ak.switches(mode, y, p, want_aux, TAU, 0.0, 0.0, 0.0, 0.0, 0.0)
            want = np.array([ak._grasp_switches(mode, y, p, want_aux, TAU, g)
                             for g in range(len(a.grasps))]).ravel()
            got = np.empty(2 * len(a.grasps))
            lib.berth_asm_switches(mode, y, p, got_aux, TAU, None, got)
            np.testing.assert_allclose(got, want, rtol=1e-12, atol=1e-14)


def test_stick_reset_and_mode_changes_equal_the_kernel(setup):
    """The joint stick impulse of every set of entering grasps, the band entry, the mode at t0
    and after a located switch: the same modes, the same reset states."""
    lib, bundle, p, y0, a = setup
    for y in states(setup, 3, slow=0.003):
        for mode in range(N_CODES):
            for entering in (1, 2, 3):
                want, got = y.copy(), y.copy()
                m_want = ak._stop(want, p, aux_of(a), entering, mode)
                m_got = lib.berth_asm_stop(got, p, aux_of(a), entering, mode)
                assert m_got == m_want
                assert relative(got, want) <= 1e-14
                want, got = y.copy(), y.copy()
                m_want = ak._enter(want, p, aux_of(a), TAU, entering, mode)
                m_got = lib.berth_asm_enter(got, p, aux_of(a), TAU, None, entering, mode)
                assert m_got == m_want
                assert relative(got, want) <= 1e-14
            want, got = y.copy(), y.copy()
            want_aux, got_aux = aux_of(a), aux_of(a)
            ak.velocity(y, p, want_aux, TAU)
            lib.berth_asm_velocity(y, p, got_aux)
            m_want = ak.next_mode(mode, want, p, want_aux, TAU, 0.0, 0.0, 0.0, 0.0)
            assert lib.berth_asm_next_mode(mode, got, p, got_aux, TAU, None) == m_want
            assert relative(got, want) <= 1e-14
        want, got = y.copy(), y.copy()
        m_want = ak.initial_mode(want, p, aux_of(a), TAU, 0.0, 0.0)
        assert lib.berth_asm_initial_mode(got, p, aux_of(a), TAU, None) == m_want
        assert relative(got, want) <= 1e-14


def test_clamp_channels_equal_the_assembly(setup):
    lib, bundle, p, y0, a = setup
    for y in states(setup, 3):
        for g in range(len(a.grasps)):
            force, pen, rate = (np.empty(2) for _ in range(3))
            lib.berth_asm_clamps(y, p, g, force, pen, rate)
            want = a.jaw_channels(y[None, :], g)
            for got_, want_ in zip((force, pen, rate), want, strict=True):
                np.testing.assert_allclose(got_, want_[0], rtol=1e-13, atol=1e-18)


def test_the_fixed_step_scheme_equals_the_python_scheme(setup):
    """berth_asm_start and berth_asm_advance against berthcli.integrate.fixed's scheme of the
    bundle, 1 ms steps of 10 substeps over 0.3 s from the case's start (captures at t0): the
    same mode after every step, the states to rounding, and the grasps do switch."""
    from berthcli.integrate import fixed

    lib, bundle, p, y0, a = setup
    lib.berth_asm_start.argtypes = [DOUBLES, DOUBLES, DOUBLES, ctypes.c_double, ctypes.c_void_p,
                                    DOUBLES]
    lib.berth_asm_advance.argtypes = [DOUBLES, DOUBLES, DOUBLES, DOUBLES, ctypes.c_int,
                                      ctypes.c_double, ctypes.c_double, ctypes.c_int64,
                                      ctypes.c_void_p, DOUBLES]
    scheme = fixed.scheme(bundle)
    pp, aux = scheme.prepared(p, y0)
    yp, kp, wp = y0.copy(), np.empty(y0.size), np.empty((4, y0.size))
    yc, kc, wc, auxc = y0.copy(), np.empty(y0.size), np.empty((4, y0.size)), aux_of(a)
    mp = scheme.start(yp, pp, aux, kp)
    mc = lib.berth_asm_start(yc, p, auxc, 0.0, None, kc)
    assert mc == mp
    modes, worst = {mp}, 0.0
    for k in range(300):
        mp = scheme.advance(yp, kp, pp, aux, mp, k * 1e-3, 1e-3, 10, wp)
        mc = lib.berth_asm_advance(yc, kc, p, auxc, mc, k * 1e-3, 1e-3, 10, None, wc)
        assert mc == mp, f"step {k}"
        worst = max(worst, relative(yc, yp))
        modes.add(mp)
    assert worst <= 1e-12
    assert len(modes) >= 2
