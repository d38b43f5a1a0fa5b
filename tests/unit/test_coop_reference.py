"""The cooperative multibody reference (berthcli/multibody/coop*.py, coop.xml; docs/formats.md):
short runs of 30 ms with servicer B capturing at 10 ms.

Momentum, the contact law per grasp after its capture, B's unpowered jaws before it, the two
arms' stiffness (not copies), the loader's one-line errors, determinism, and the N-body columns
of a written trace.
"""

from __future__ import annotations

import importlib.util
import json
import re
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from berthcli.errors import BerthError
from berthcli.io.coop_config import load_coop_scenario

CONFIGS = Path(__file__).resolve().parents[2] / "configs"
SHORT = 0.03  # s simulated after t0
CAPTURE = 0.01  # s: B's capture in the short runs
needs_mujoco = pytest.mark.skipif(
    importlib.util.find_spec("mujoco") is None,
    reason='MuJoCo is the optional extra "multibody": pip install -e ".[multibody]"',
)


def short_scenario(tmp_path: Path, **edits: str) -> Path:
    """configs/coop_b.toml with B capturing at CAPTURE, and ``edits`` (regex -> text)."""
    text = (CONFIGS / "coop_b.toml").read_text()
    text = re.sub(r"(?m)^capture = 0\.1 ", f"capture = {CAPTURE} ", text)
    for pattern, new in edits.items():
        text, n = re.subn(pattern, new, text, flags=re.M)
        assert n == 1, pattern
    path = tmp_path / "coop_short.toml"
    path.write_text(text)
    return path


@pytest.fixture(scope="module")
def short_run(tmp_path_factory):
    from berthcli.multibody import coop
    from berthcli.multibody.generate import sampling

    scenario = load_coop_scenario(short_scenario(tmp_path_factory.mktemp("coop")))
    assert scenario.servicers[1].capture == CAPTURE
    samp = sampling()
    return coop.run(scenario, SHORT, samp), samp.rows(SHORT)


@needs_mujoco
def test_total_linear_momentum_is_conserved(short_run):
    from berthcli.multibody import coop_trace

    r, _ = short_run
    p = coop_trace.momentum(r, slice(0, None))
    assert np.max(np.linalg.norm(p - p[0], axis=1)) / np.linalg.norm(p[0]) < 1e-6
    sc = r.cm.scenario  # and it is the scenario's at t0
    want = sc.target_mass * np.array(sc.target_velocity) + sum(
        sv.mass * np.array(sv.velocity) + r.cm.masses[f"ee_{sv.name}"] * np.array(sv.ee_velocity)
        for sv in sc.servicers)
    assert np.allclose(p[0], want, rtol=1e-12, atol=0)


@needs_mujoco
def test_contact_law_recovered_per_grasp_after_capture(short_run):
    from berthcli.multibody import coop_trace

    r, rows = short_run
    checks = coop_trace.check_window(r, rows)
    assert checks["grasps"]["b"]["both_pads_loaded_from"] >= CAPTURE
    for g in ("a", "b"):
        for i, c in enumerate(("sx", "dx")):
            fit = checks["grasps"][g]["contact_fit"][c]
            assert fit["k_requested"] == r.cm.scenario.k[i]
            assert abs(fit["k"] / fit["k_requested"] - 1) < 0.01, (g, c, fit)
            assert abs(fit["c"] / fit["c_requested"] - 1) < 0.01, (g, c, fit)


@needs_mujoco
def test_b_carries_no_preload_before_its_capture_and_holds_after(short_run):
    from berthcli.multibody import coop_trace

    r, _ = short_run
    first = r.capture_step("b")
    preload = r.cm.servicer["b"].preload
    for c in ("sx", "dx"):
        fn, pen, _ = coop_trace.clamp_channels(r, "b", c)
        before, after = fn[:first], fn[first:]
        # unpowered jaws: zero force but where the bar pushes a free jaw open (< 1e-3 preload)
        assert np.mean(before == 0.0) > 0.8, c
        assert before.max() < 1e-3 * preload, (c, before.max())
        assert np.all(pen[:first] > -5e-4)  # the pad stays within half a millimetre of its bar
        held = int(np.argmax(after > 0))
        assert held * r.sampling.dt < 1e-3  # the jaw closes within a millisecond
        assert np.all(after[held:] > 0) and after[held:].mean() > 0.5 * preload, c


@needs_mujoco
def test_the_two_arms_are_different():
    import mujoco

    from berthcli.io.model_spec import BUNDLED
    from berthcli.multibody import compliance
    from berthcli.multibody.coop import COOP_XML

    m, d = compliance.posed(COOP_XML)
    stiffness = {}
    for s in ("a", "b"):
        spec = replace(BUNDLED, ee_root=f"{s}_upper_arm", rigid_root=f"{s}_gripper")
        point = d.xipos[mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, f"{s}_gripper")]
        stiffness[s] = compliance.arm_stiffness(m, d, point, spec)[0]
    # B is turned 180 deg about z: express its stiffness in its own axes
    t = np.kron(np.eye(2), np.diag([-1.0, -1.0, 1.0]))
    k_b = t @ stiffness["b"] @ t.T
    # arm A is the bundled arm
    mb, db = compliance.posed()
    point = db.xipos[mujoco.mj_name2id(mb, mujoco.mjtObj.mjOBJ_BODY, "gripper")]
    assert np.allclose(stiffness["a"], compliance.arm_stiffness(mb, db, point)[0], rtol=1e-9)
    ratio = np.diag(k_b) / np.diag(stiffness["a"])
    assert np.all(np.abs(ratio - 1) > 0.1), ratio


@pytest.mark.parametrize(("edits", "message"), [
    ({r"^capture = 0\.01 ": "capture = -0.1 "}, "[servicers.b] capture: must be >= 0, got -0.1"),
    ({r"^\[servicers\.b\]": "[servicers.c]"},
     "[servicers] c: unknown servicer: the cooperative scene has a, b"),
    ({r"^k_sx = 3\.3e7": "k_sx = 0.0"},
     "[contact] k_sx: must be > 0 for a cooperative reference, got 0"),
])
def test_loader_errors_are_one_line_naming_file_table_key(tmp_path, edits, message):
    path = short_scenario(tmp_path, **edits)
    with pytest.raises(BerthError) as exc:
        load_coop_scenario(path)
    assert str(exc.value) == f"{path}: {message}"


@needs_mujoco
def test_the_generator_is_deterministic(short_run, tmp_path):
    from berthcli.multibody import coop
    from berthcli.multibody.generate import sampling

    r, _ = short_run
    again = coop.run(load_coop_scenario(short_scenario(tmp_path)), SHORT, sampling())
    assert np.array_equal(r.sensordata, again.sensordata)


@needs_mujoco
def test_written_trace_is_the_nbody_format(tmp_path):
    from berthcli import api
    from berthcli.multibody import coop_trace

    path = short_scenario(tmp_path)
    out = api.generate_reference(tmp_path / "out", scenario=path, duration=0.012, log=False)
    assert [p.name for p in out] == ["coop_b.csv"]
    from berthcli.io.layout import Layout

    header = out[0].read_text().splitlines()[0].split(",")
    meta = json.loads(out[0].with_name("coop_b.meta.json").read_text())
    assert header == list(Layout.from_meta(meta, "meta").columns)
    assert header[1:4] == ["servicer_a_x", "servicer_a_y", "servicer_a_z"]
    assert meta["layout"]["bodies"] == list(coop_trace.BODIES)
    assert [g["capture"] for g in meta["layout"]["grasps"]] == [0.0, CAPTURE]
    assert meta["rows"] == 121 and meta["checks"]["momentum_drift_relative"] < 1e-6
