"""The FMU's C model (berthcli/fmu/src) and the compiled kernel are two implementations of one
model: their right-hand sides, derived parameters and fixed steps agree on random states, for
both LPMs and both free-running models (compliant and rigid pads), so neither can drift from the
other."""

from __future__ import annotations

import ctypes
from pathlib import Path

import numpy as np
import pytest

from berthcli import api
from berthcli.fmu import export
from berthcli.integrate import fixed
from berthcli.models import extended as ext
from berthcli.models import jaws as jm
from berthcli.models import rigid_pads as rp
from berthcli.models.params import BREAKAWAY, SLIP, STICK
from tests.conftest import rigid_pads_scenario

ROOT = Path(__file__).resolve().parents[2]
TRACE = ROOT / "reference_data/mb_3mms_long.csv"
DOUBLES = np.ctypeslib.ndpointer(dtype=np.float64, flags="C_CONTIGUOUS")


def build(folder: Path, pads: str = "compliant"):
    """berth_model.c alone (no FMI layer), the model with ``pads``, as a shared library."""
    export.write_sources(folder, pads=pads)
    lib_path = folder / "berth_model.so"
    export.compile_shared([folder / "berth_model.c"], [folder], lib_path)
    lib = ctypes.CDLL(str(lib_path))
    lib.berth_rhs.argtypes = [DOUBLES, DOUBLES, ctypes.c_int, ctypes.c_void_p, DOUBLES, DOUBLES]
    lib.berth_fill_derived.argtypes = [DOUBLES, DOUBLES]
    lib.berth_clamp_forces.argtypes = [DOUBLES, DOUBLES, ctypes.c_void_p,
                                       ctypes.POINTER(ctypes.c_double),
                                       ctypes.POINTER(ctypes.c_double)]
    lib.berth_advance.argtypes = [DOUBLES, DOUBLES, DOUBLES, ctypes.c_int, ctypes.c_double,
                                  ctypes.c_int64, ctypes.c_void_p, DOUBLES]
    lib.berth_advance.restype = ctypes.c_int
    lib.berth_start.argtypes = [DOUBLES, DOUBLES, ctypes.c_void_p, DOUBLES]
    lib.berth_start.restype = ctypes.c_int
    return lib


@pytest.fixture(scope="session")
def cmodel(tmp_path_factory):
    """The compliant pads' C model, built once per session."""
    return build(tmp_path_factory.mktemp("cmodel"))


@pytest.fixture(scope="session")
def rigid_cmodel(tmp_path_factory):
    """The rigid pads' C model (BERTH_RIGID_PADS), built once per session."""
    return build(tmp_path_factory.mktemp("rigid_cmodel"), "rigid")


def vector(free_params, model):
    run = api.free_running(trace=TRACE, params=free_params[model], model=model).setup
    return run.problem.p.copy(), run.problem.y0.copy()


def random_state(rng, y0):
    """A state near the grasp: displacements ~10 um, rotations and the grasp's slip ~1e-4 rad,
    rates ~1 mm/s."""
    y = y0.copy()
    scale = np.r_[np.full(9, 1e-5), np.full(9, 1e-4), np.full(9, 1e-3), np.full(9, 1e-3),
                  np.full(2, 1e-6), np.full(2, 1e-4), np.full(3, 1e-4)]
    return y + rng.normal(size=y.size) * scale


def assert_rhs_agree(cmodel, y: np.ndarray, p: np.ndarray, rhs=jm.rhs) -> None:
    """The C right-hand side and friction outputs are the compiled kernel's (``rhs``) in every
    mode."""
    for mode in (STICK, SLIP, BREAKAWAY):
        want = np.empty(jm.N_STATE)
        fry, frz, n_total = rhs(y, p, mode, want)
        got, fr = np.empty(jm.N_STATE), np.empty(3)
        cmodel.berth_rhs(y, p, mode, None, got, fr)
        np.testing.assert_allclose(got, want, rtol=1e-13, atol=1e-13 * np.abs(want).max())
        np.testing.assert_allclose(fr, (fry, frz, n_total), rtol=1e-13, atol=1e-9)


@pytest.mark.parametrize("model", ["paper", "extended"])
def test_the_right_hand_sides_agree_on_random_states(cmodel, free_params, model):
    p, y0 = vector(free_params, model)
    rng = np.random.default_rng(17)
    for _ in range(200):
        y = random_state(rng, y0)
        assert_rhs_agree(cmodel, y, p)


@pytest.mark.parametrize("model", ["paper", "extended"])
def test_the_derived_parameters_agree(cmodel, free_params, model):
    """The FMU recomputes the jaws' inverse mass matrix itself (the stick compliance is the
    state's, computed in each right-hand side as jaws.stick_compliance does), and nothing else
    of the vector."""
    p, y0 = vector(free_params, model)
    q = p.copy()
    q[jm.MINV:jm.MINV + 64] = 0.0
    assert cmodel.berth_fill_derived(q, y0) == 0
    np.testing.assert_allclose(q[jm.MINV:jm.MINV + 64], p[jm.MINV:jm.MINV + 64], rtol=1e-12,
                               atol=1e-12 * np.abs(p[jm.MINV:jm.MINV + 64]).max())
    np.testing.assert_array_equal(q[:jm.MINV], p[:jm.MINV])


def test_the_full_six_by_six_arm_agrees(cmodel, free_params):
    """The arm as a full symmetric 6 x 6 spring-damper (arm6): scaled in C as in Python."""
    p, y0 = vector(free_params, "extended")
    rng = np.random.default_rng(6)
    a = rng.normal(size=(6, 6))
    p[ext.ARM6] = 1.0
    p[ext.K0:ext.K0 + 36] = (a @ a.T * 1e4).ravel()
    p[ext.C0:ext.C0 + 36] = (a @ a.T * 10.0).ravel()
    p[ext.KS:ext.KS + 6] = rng.uniform(0.5, 2.0, 6)
    p[ext.CS:ext.CS + 6] = rng.uniform(0.5, 2.0, 6)
    jm.fill_derived(p)
    q = p.copy()
    q[ext.KM:ext.KM + 72] = 0.0
    cmodel.berth_fill_derived(q, y0)
    y = random_state(rng, y0)
    want, got, fr = np.empty(jm.N_STATE), np.empty(jm.N_STATE), np.empty(3)
    jm.rhs(y, p, SLIP, want)
    cmodel.berth_rhs(y, q, SLIP, None, got, fr)
    np.testing.assert_allclose(got, want, rtol=1e-12, atol=1e-12 * np.abs(want).max())


@pytest.mark.parametrize("model", ["paper", "extended"])
def test_the_fixed_steps_agree_through_the_stick_slip_switch(cmodel, free_params, model):
    """50 communication steps from the trace's first sample: slip, the band entry and its
    stick reset in the first 0.5 ms, then stick; C and numba step for step."""
    p, y0 = vector(free_params, model)
    steps = list(side_by_side(cmodel, p, "jaws", p, y0))
    # started in slip (the trace's first sample), entered the band
    assert {mode for mode, _, _ in steps[1:]} == {STICK}


def side_by_side(cmodel, p_c: np.ndarray, model: str, p: np.ndarray, y0: np.ndarray,
                 steps: int = 50):
    """The C model (vector ``p_c``) and numba's fixed-step scheme of ``model`` (vector ``p``)
    from ``y0``, 1 ms steps of 10 substeps: yields (mode, C state, numba state) at the start
    and after each step, the modes equal and the states within 1e-12."""
    yc, yp = y0.copy(), y0.copy()
    kc, kp = np.empty(y0.size), np.empty(y0.size)
    wc, wp = np.empty((4, y0.size)), np.empty((4, y0.size))
    mc = cmodel.berth_start(yc, p_c, None, kc)
    scheme = fixed.scheme(model)
    pp, aux = scheme.prepared(p, y0)
    mp = scheme.start(yp, pp, aux, kp)
    yield mp, yc, yp
    for k in range(steps):
        mc = cmodel.berth_advance(yc, kc, p_c, mc, 1e-3, 10, None, wc)
        mp = scheme.advance(yp, kp, pp, aux, mp, k * 1e-3, 1e-3, 10, wp)
        assert mc == mp
        np.testing.assert_allclose(yc, yp, rtol=1e-12, atol=1e-15)
        yield mp, yc, yp


def off_plane(p: np.ndarray) -> np.ndarray:
    """``p`` with jaws whose contact points lie off their hinges' planes (friction levers and
    their turn along y and z, the bar's width for the grasp couple), centres of mass moving
    along y and z too, and the ee channels of a point rigid with the gripper: every term of a
    jaw of any layout."""
    q = p.copy()
    for jj, sign in enumerate((1.0, -1.0)):
        j = jm.JAW[jj]
        q[j + jm.FRIC : j + jm.FRIC + 2] = (-0.125, 0.03 * sign)
        q[j + jm.TURN : j + jm.TURN + 2] = (-12.5, 3.0 * sign)
        q[j + jm.GAMMA + 1 : j + jm.GAMMA + 3] = (0.02 * sign, -0.01)
        q[j + jm.CURL] *= -0.5
    q[jm.WIDTH] = 0.04
    q[jm.TORSION] = 0.004
    q[ext.EE_RIGID], q[ext.EE_POINT : ext.EE_POINT + 3] = 1.0, (0.01, 0.12, -0.03)
    q[ext.KG : ext.KG + 3], q[ext.CG : ext.CG + 3] = (2e3, 5e3, 2e4), (1.0, 2.0, 5.0)
    jm.fill_derived(q)
    return q


def test_a_jaw_of_any_layout_agrees(cmodel, free_params):
    """Friction moments on the hinges and their levers' turn (the contact velocity, the stick
    force's bias and compliance at the state), the grasp couple's share on the jaws, the jaws'
    turn of the grasp and the rigid ee point: the C model's derived data, right-hand side and
    trace channels are the compiled kernel's."""
    p, y0 = vector(free_params, "extended")
    p = off_plane(p)
    q = p.copy()
    q[jm.MINV:jm.MINV + 64] = 0.0
    assert cmodel.berth_fill_derived(q, y0) == 0
    np.testing.assert_allclose(q[jm.MINV:jm.MINV + 64], p[jm.MINV:jm.MINV + 64], rtol=1e-12,
                               atol=1e-12 * np.abs(p[jm.MINV:jm.MINV + 64]).max())
    cmodel.berth_trace_states.argtypes = [DOUBLES, DOUBLES, DOUBLES]
    rng = np.random.default_rng(29)
    for _ in range(100):
        y = random_state(rng, y0)
        assert_rhs_agree(cmodel, y, p)
        out = np.empty(18)
        cmodel.berth_trace_states(y, p, out)
        np.testing.assert_allclose(out, jm.channels(p, y), rtol=1e-14, atol=1e-20)


# --------------------------------------------------------------------------------------------
# Rigid pads (berthcli/models/rigid_pads.py): the C model built with BERTH_RIGID_PADS
# --------------------------------------------------------------------------------------------
@pytest.fixture(scope="session")
def rigid_scenario(tmp_path_factory):
    return rigid_pads_scenario(tmp_path_factory.mktemp("rigid_scenario") / "rigid.toml")


def rigid_vector(free_params, scenario, model):
    """The rigid pads' parameter vector as the run has it (derived entries not yet filled) and
    its start state."""
    run = api.free_running(trace=TRACE, scenario=scenario, params=free_params[model],
                           model=model).setup
    assert run.problem.model == "rigid_pads"
    return run.problem.p.copy(), run.problem.y0.copy()


def derived(p: np.ndarray, y0: np.ndarray) -> np.ndarray:
    """``p`` with the rigid pads' derived entries, by the compiled kernel."""
    q = p.copy()
    rp.fill_derived(q, y0)
    return q


def c_pad_forces(cmodel, y: np.ndarray, p: np.ndarray) -> tuple[float, float]:
    fs, fd = ctypes.c_double(), ctypes.c_double()
    cmodel.berth_clamp_forces(y, p, None, ctypes.byref(fs), ctypes.byref(fd))
    return fs.value, fd.value


def assert_rigid_agree(cmodel, y: np.ndarray, p: np.ndarray, y0: np.ndarray) -> None:
    """The C right-hand side, friction outputs and pad forces are the compiled kernel's."""
    assert_rhs_agree(cmodel, y, p, rp.rhs)
    # pad_forces derives p from its first row: the start state p was derived at
    want = rp.pad_forces(p, np.vstack([y0, y]))[1]
    np.testing.assert_allclose(c_pad_forces(cmodel, y, p), want, rtol=1e-13)


def assert_derived_agree(cmodel, p: np.ndarray, y0: np.ndarray) -> None:
    """C's berth_fill_derived on ``p`` (its derived entries zeroed) is rigid_pads.fill_derived's,
    block by block (P, P Gc^T, W, R, R Gc^T, N_pre, h'_j)."""
    want = derived(p, y0)
    q = p.copy()
    q[jm.MINV:jm.MINV + 64] = 0.0
    q[jm.N_PARAMS:] = 0.0
    assert cmodel.berth_fill_derived(q, y0) == 0
    bounds = (rp.PROJ, rp.PG, rp.W, rp.R, rp.RG, rp.N_PRE, rp.H0, rp.N_PARAMS)
    for a, b in zip(bounds[:-1], bounds[1:], strict=True):
        np.testing.assert_allclose(q[a:b], want[a:b], rtol=1e-12,
                                   atol=1e-12 * max(np.abs(want[a:b]).max(), 1e-300))
    np.testing.assert_allclose(q[: jm.N_PARAMS], want[: jm.N_PARAMS], rtol=1e-12,
                               atol=1e-12 * np.abs(want[jm.MINV:jm.MINV + 64]).max())


@pytest.mark.parametrize("model", ["paper", "extended"])
def test_the_rigid_pads_derived_entries_agree(rigid_cmodel, free_params, rigid_scenario, model):
    """The FMU computes P, W, R ... itself from the parameters and the start state."""
    assert_derived_agree(rigid_cmodel, *rigid_vector(free_params, rigid_scenario, model))


@pytest.mark.parametrize("model", ["paper", "extended"])
def test_the_rigid_pads_right_hand_sides_agree_on_random_states(rigid_cmodel, free_params,
                                                                 rigid_scenario, model):
    p, y0 = rigid_vector(free_params, rigid_scenario, model)
    p = derived(p, y0)
    rng = np.random.default_rng(23)
    for _ in range(200):
        assert_rigid_agree(rigid_cmodel, random_state(rng, y0), p, y0)


def test_rigid_pads_of_any_layout_agree(rigid_cmodel, free_params, rigid_scenario):
    """Off-plane jaws (friction levers: R Gc^T is no longer 0, friction changes the pads'
    normal forces), the grasp's cone and the rigid ee point, with rigid pads."""
    p, y0 = rigid_vector(free_params, rigid_scenario, "extended")
    p = off_plane(p)
    assert_derived_agree(rigid_cmodel, p, y0)
    p = derived(p, y0)
    assert np.abs(p[rp.RG : rp.RG + 4]).max() > 0.0
    rng = np.random.default_rng(31)
    for _ in range(100):
        assert_rigid_agree(rigid_cmodel, random_state(rng, y0), p, y0)


@pytest.mark.parametrize("model", ["paper", "extended"])
def test_the_rigid_pads_fixed_steps_agree_through_the_stick_slip_switch(
        rigid_cmodel, free_params, rigid_scenario, model):
    """As the compliant model's: slip at the trace's first sample, the band entry and its stick
    reset on the constraint, then stick, C and numba step for step; the pad forces at every
    communication point (stick, inside the band) as berth simulate writes them."""
    p0, y0 = rigid_vector(free_params, rigid_scenario, model)
    p = derived(p0, y0)
    modes = []
    for i, (mode, yc, yp) in enumerate(side_by_side(rigid_cmodel, p, "rigid_pads", p0, y0)):
        modes.append(mode)
        if i > 0:
            want = rp.pad_forces(p0, np.vstack([y0, yp]))[1]
            np.testing.assert_allclose(c_pad_forces(rigid_cmodel, yc, p), want, rtol=1e-12)
    assert modes[0] == SLIP and set(modes[1:]) == {STICK}
