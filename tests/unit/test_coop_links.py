"""The cooperative LPM with its arms' links as bodies (configs/coop.toml's ``hinges`` and
``links``; docs/models.md, "Assembly"): MuJoCo's kinetic energy, momentum, the recorded point."""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from berthcli.errors import BerthError
from berthcli.fit import coop
from berthcli.io.coop_model import load_coop_model
from berthcli.io.traces import read_trace
from berthcli.models.params import ArmLink

ROOT = Path(__file__).resolve().parents[2]
COOP = ROOT / "configs/coop.toml"
MODEL = load_coop_model(COOP)


def lumped(model=MODEL):
    """The same scenario with every arm's links lumped into its end-effector."""
    return replace(model, servicers=tuple(replace(s, links=None) for s in model.servicers))


def test_the_links_are_the_scenes():
    """configs/coop.toml's hinges and links are what coop_lumped reads from coop.xml."""
    pytest.importorskip("mujoco")
    from berthcli.multibody.coop_lumped import lumped_numbers

    numbers = lumped_numbers()
    for s in MODEL.servicers:
        hinges, links = s.links
        np.testing.assert_array_equal([[*p, *a] for p, a in hinges], numbers[s.name]["hinges"])
        np.testing.assert_array_equal([[k.mass, *k.com, *k.inertia, k.moved_by] for k in links],
                                      numbers[s.name]["links"])


def test_the_mass_matrix_is_mujocos():
    """The kinetic energy of both servicers, arms, grippers and the target: 1/2 v M v of the
    composition equals MuJoCo's 1/2 qdot M_q qdot of coop.xml for the same motion (the arms'
    hinge rates from the grippers' motion relative to their servicers, the jaws at rest;
    polarised: translations exactly, rotations within the diagonal inertias the LPM keeps)."""
    mujoco = pytest.importorskip("mujoco")
    from berthcli.multibody.compliance import hinge_chain, posed
    from berthcli.multibody.coop import COOP_XML
    from berthcli.multibody.coop_lumped import _spec

    a = coop.assembly_of(MODEL)
    m, d = posed(COOP_XML)
    mass = np.zeros((m.nv, m.nv))
    mujoco.mj_fullM(m, d, mass)
    nb = a.n_bodies
    index = {b.name: i for i, b in enumerate(a.bodies)}

    def qvel(v: np.ndarray) -> np.ndarray:
        u, w = v[: 3 * nb].reshape(nb, 3), v[3 * nb :].reshape(nb, 3)
        q = np.zeros(m.nv)
        for name, body in (("servicer_a", "a_chaser"), ("servicer_b", "b_chaser"),
                           ("target", "target")):
            i, b = index[name], m.body(body).id
            dof = m.jnt_dofadr[m.body_jntadr[b]]
            q[dof : dof + 3] = u[i] + np.cross(w[i], d.xpos[b] - d.xipos[b])
            q[dof + 3 : dof + 6] = d.xmat[b].reshape(3, 3).T @ w[i]  # body axes
        for s in MODEL.servicers:
            spec = _spec(s.name)
            hinges = hinge_chain(m, spec.ee_root, spec.rigid_root)
            dofs = [m.jnt_dofadr[j] for j in hinges]
            point = d.subtree_com[m.body(spec.ee_root).id] + np.asarray(s.a3)
            jp, jr = np.zeros((3, m.nv)), np.zeros((3, m.nv))
            mujoco.mj_jac(m, d, jp, jr, point, m.body(spec.rigid_root).id)
            c, e = index[f"servicer_{s.name}"], index[f"ee_{s.name}"]
            deflection = np.concatenate([u[e] + np.cross(w[e], s.a3) - u[c]
                                         - np.cross(w[c], s.b1), w[e] - w[c]])
            q[dofs] = np.linalg.solve(np.vstack([jp[:, dofs], jr[:, dofs]]), deflection)
        return q

    rng = np.random.default_rng(11)

    def motion(part: str) -> np.ndarray:
        v = np.zeros(6 * nb)
        v[slice(0, 3 * nb) if part == "translation" else slice(3 * nb, 6 * nb)] = \
            rng.normal(size=3 * nb)
        return v

    for x, y, rtol in (("translation", "translation", 1e-12),
                       ("translation", "rotation", 1e-9), ("rotation", "rotation", 1e-3)):
        for _ in range(3):
            vx, vy = motion(x), motion(y)
            assert vx @ a.mass @ vy == pytest.approx(qvel(vx) @ mass @ qvel(vy), rel=rtol)
    # the grippers alone moving: lumped, the links would translate with them
    vx = np.zeros(6 * nb)
    vx[3 * index["ee_a"] : 3 * index["ee_b"] + 3] = rng.normal(size=6)
    energy = qvel(vx) @ mass @ qvel(vx)
    assert vx @ a.mass @ vx == pytest.approx(energy, rel=1e-12)
    assert vx @ coop.assembly_of(lumped()).mass @ vx / energy - 1 > 0.03  # 4.1 %


def test_momentum_is_kept_with_links_through_the_switches():
    """Case B (B captures at 0.1 s) over 0.15 s through the compiled driver: the generalised
    momentum M v of the links' coupled mass matrix stays put on every common translation and
    rotation while grasps slip and stick (every force internal)."""
    from berthcli.integrate import assembled, driver

    case = coop.case_of(MODEL, read_trace(ROOT / "reference_data/coop_b_long.csv"), 0.15)
    a = coop.assembly_of(MODEL, case.captures)
    bundle, p, pen_t, pen_d, pen_r = assembled.compiled_inputs(a, case.clamps, case.t[0])
    y, stats = driver.run(p, case.y0, case.t, pen_t, pen_d, pen_r, rtol=1e-8, atol=1e-12,
                          model=bundle)
    assert stats["switches"] >= 2
    lin0, ang0 = a.momentum(y[0])
    for row in y[1:]:
        lin, ang = a.momentum(row)
        np.testing.assert_allclose(lin, lin0, rtol=0, atol=1e-12 * np.abs(lin0).max())
        np.testing.assert_allclose(ang, ang0, rtol=0, atol=1e-12 * np.abs(ang0).max())


def test_the_recorded_points_start_as_the_trace():
    """At t0 each body's recorded point (the ee's: the whole end-effector's centre of mass, links
    included) moves as the trace's first sample says."""
    trace = read_trace(ROOT / "reference_data/coop_c_long.csv")
    case = coop.case_of(MODEL, trace, 0.025)
    a = coop.assembly_of(MODEL)
    out = a.channels(case.y0)
    nb = a.n_bodies
    np.testing.assert_allclose(out[: 3 * nb], 0.0, atol=0)
    want = np.concatenate([trace.body_velocities(b.name)[0] for b in a.bodies])
    np.testing.assert_allclose(out[3 * nb :], want, rtol=1e-12, atol=1e-18)


def test_massless_links_are_the_lumped_arm():
    """Links of no mass leave the gripper the whole end-effector: the same mass matrix and
    recorded points as the lumped composition."""
    s0 = MODEL.servicers[0]
    light = tuple(ArmLink(1e-300, k.com, (0.0, 0.0, 0.0), k.moved_by) for k in s0.links[1])
    model = replace(MODEL, servicers=(replace(s0, links=(s0.links[0], light)),
                                      *MODEL.servicers[1:]))
    with_links = coop.assembly_of(model)
    without = coop.assembly_of(replace(model, servicers=(replace(s0, links=None),
                                                         *MODEL.servicers[1:])))
    np.testing.assert_allclose(with_links.mass, without.mass, rtol=0, atol=1e-12)
    np.testing.assert_allclose(with_links.recorded, without.recorded, rtol=0, atol=1e-12)


def edited(tmp_path: Path, old: str, new: str) -> Path:
    text = COOP.read_text()
    assert old in text
    path = tmp_path / "coop.toml"
    path.write_text(text.replace(old, new, 1).replace('"../', f'"{ROOT}/'))
    return path


@pytest.mark.parametrize(("old", "new", "message"), [
    ("[0.0, -0.9912857142857139, -0.012857142857142859, 0.0, 0.0, 1.0],",
     "[0.0, -0.9912857142857139, -0.012857142857142859, 0.0, 0.0, 2.0],",
     "[servicers.a] hinges: each row's axis (its last 3 numbers) must be a unit vector, got "
     "lengths [2.0, 1.0, 1.0, 1.0, 1.0, 1.0]"),
    ("[0.4, 0.0, -0.7662857142857138, 0.21214285714285713, 0.0135, 0.007, 0.007, 2.0],",
     "[0.4, 0.0, -0.7662857142857138, 0.21214285714285713, 0.0135, 0.007, 0.007, 2.5],",
     "[servicers.a] links[0]: needs mass > 0, inertias >= 0 and a whole number of hinges 0..6, "
     "got [0.4, 0.0, -0.7662857142857138, 0.21214285714285713, 0.0135, 0.007, 0.007, 2.5]"),
    ("[0.4, 0.0, -0.7662857142857138,", "[40.4, 0.0, -0.7662857142857138,",
     "[servicers.a] links: their mass must be below ee_mass"),
])
def test_bad_links_are_one_line(tmp_path, old, new, message):
    with pytest.raises(BerthError) as err:
        load_coop_model(edited(tmp_path, old, new))
    assert str(err.value).startswith(f"{tmp_path / 'coop.toml'}: {message}")
    assert "\n" not in str(err.value)
