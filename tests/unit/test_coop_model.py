"""The cooperative LPM scenario (configs/coop.toml) and its runs, scores and objective
(berthcli/io/coop_model.py, berthcli/fit/coop.py, berthcli/api/coop.py)."""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from berthcli.errors import BerthError
from berthcli.fit import coop
from berthcli.io.coop_model import load_coop_model
from berthcli.io.traces import read_trace

ROOT = Path(__file__).resolve().parents[2]
COOP = ROOT / "configs/coop.toml"
MODEL = load_coop_model(COOP)


def test_the_shipped_numbers_are_the_cooperative_scenes():
    """configs/coop.toml's target and servicers are what coop_lumped computes from coop.xml."""
    pytest.importorskip("mujoco")
    from berthcli.multibody.coop_lumped import lumped_numbers

    numbers = lumped_numbers()
    assert MODEL.target_mass == numbers["target"]["mass"]
    np.testing.assert_array_equal(MODEL.target_inertia, numbers["target"]["inertia"])
    for s in MODEL.servicers:
        for key in ("b1", "a3", "r3", "r2", "inertia", "ee_inertia", "axes", "K0", "C0"):
            np.testing.assert_array_equal(np.array(getattr(s, key)), numbers[s.name][key])
        assert (s.mass, s.ee_mass) == (numbers[s.name]["mass"], numbers[s.name]["ee_mass"])
        np.testing.assert_array_equal(  # the free-running grasp's jaws, in its frame
            [[j.closing, *j.hinge, *j.axis, *j.pad, j.pad_radius, *j.com, j.mass, j.inertia,
              j.damping] for j in s.jaws], numbers[s.name]["jaws"])


def test_the_jaws_preload_is_the_reference_cases():
    """Each servicer's preload is the one every bundled cooperative case closes its jaws with."""
    from berthcli.io.coop_config import load_coop_scenario

    for case in "abc":
        scene = load_coop_scenario(ROOT / f"configs/coop_{case}.toml")
        for s in MODEL.servicers:
            assert s.preload == next(sv.preload for sv in scene.servicers if sv.name == s.name)


def edited(tmp_path: Path, old: str, new: str) -> Path:
    text = COOP.read_text()
    assert old in text
    path = tmp_path / "coop.toml"
    text = text.replace(old, new, 1).replace('"../reference_data/', f'"{ROOT}/reference_data/')
    path.write_text(text)
    return path


@pytest.mark.parametrize(("old", "new", "message"), [
    ("[1.0, 0.0, 0.0],\n  [0.0, 1.0, 0.0],", "[1.0, 0.0, 0.0],\n  [0.0, 0.9, 0.0],",
     "[servicers.a] axes: must be a rotation: orthonormal rows, right-handed"),
    ('grasp = "b"', 'grasp = "a"', "[servicers] b.grasp: grasp 'a' is held by two servicers"),
    ("mu_s = 0.5", "mu_s = -0.5", "[friction] mu_s: must be > 0"),
    ("  [1.0, -0.02, 0.0787", "  [-1.0, -0.02, 0.0787",
     "[servicers.a] jaws[0]: its closing must be +1 (row 0: sx, then dx)"),
    ("0.0, 0.0, -1.0, -0.025, 0.1587", "0.0, 0.0, 1.0, -0.025, 0.1587",
     "[servicers.a] jaws[0]: a positive turn about its axis opens it: give the opposite axis"),
    ('penetration = "trace"', 'penetration = "hold"',
     "[contact] penetration: must be one of"),
    ("torsion = 0.004", "torsion = -0.004", "[friction] torsion: must be >= 0"),
])
def test_a_bad_cooperative_scenario_is_one_line(tmp_path, old, new, message):
    with pytest.raises(BerthError) as err:
        load_coop_model(edited(tmp_path, old, new))
    assert str(err.value).startswith(f"{tmp_path / 'coop.toml'}: {message}")
    assert "\n" not in str(err.value)


def test_free_running_needs_every_servicers_jaws(tmp_path):
    path = edited(tmp_path, 'penetration = "trace"', 'penetration = "model"')
    assert load_coop_model(path, with_params=False).penetration == "model"
    text = path.read_text()
    at = text.index("[servicers.b]")
    path.write_text(text[:at] + text[at:].replace("preload = 150.0", "", 1))
    with pytest.raises(BerthError) as err:
        load_coop_model(path, with_params=False)
    assert str(err.value) == (f"{path}: [servicers.b] preload: missing; penetration = \"model\" "
                              "(free-running grasps) needs every servicer's jaws and preload")


def test_the_torsion_puts_each_free_grasps_couple_in_the_pads_cone():
    """[friction] torsion = mu_t (coop.xml's pairs: 4 mm): each free-running grasp's jaws
    vector carries it and the cone, so its couple slips beyond mu_t N about the pad line."""
    from berthcli.models import grasp
    from berthcli.models.jaws_layout import TORSION

    assert MODEL.torsion == 0.004
    for model, cone in ((MODEL.free_running(), True),
                        (replace(MODEL.free_running(), torsion=0.0), False)):
        for g in coop.assembly_of(model).grasps:
            assert g.jaws[TORSION] == model.torsion
            assert grasp.has_cone(g.jaws) is cone


def test_a_trace_without_the_scenarios_bodies_is_refused():
    three_body = read_trace(ROOT / "reference_data/mb_1mms.csv")
    with pytest.raises(BerthError, match=r"mb_1mms.csv: the trace's layout \(3 bodies and 1 "
                                         r"grasp\) has no 'servicer_a', which coop.toml names"):
        coop.case_of(MODEL, three_body)


@pytest.fixture(scope="module")
def lpm_trace(tmp_path_factory):
    """The composed LPM's own run along coop_a (25 ms): a trace whose parameters are known."""
    from berthcli import api

    out = tmp_path_factory.mktemp("lpm") / "lpm.csv"
    api.simulate_coop(COOP, ROOT / "reference_data/coop_a_long.csv", t_end=0.025).write(out)
    return read_trace(out)


def test_the_objective_vanishes_at_the_parameters_that_made_the_trace(lpm_trace):
    """On the LPM's own trace (its clamp channels are the penetrations it ran on), the
    objective is zero at the scenario's values and grows away from them; R² is 1."""
    case = coop.case_of(MODEL, lpm_trace)
    x0 = coop.start_point(MODEL)
    moved = x0 + np.where(np.arange(x0.size) % 5 == 0, 0.3, 0.0)
    cost = coop.costs(MODEL, [case], np.vstack([x0, moved]))
    assert cost[0] < 1e-16 and cost[1] > 1e-4
    sc = coop.scores(MODEL, case, coop.run(MODEL, case))
    assert sc["min_r2"] > 1 - 1e-12
    assert sc["worst_nrmse"] < 1e-6


def test_the_swarm_improves_on_a_moved_start(lpm_trace):
    """A small seeded swarm from the scenario moved off the truth finds a lower cost than the
    moved start, with the values it reports."""
    case = coop.case_of(MODEL, lpm_trace)
    groups = {s.name: {"K_g": tuple(3.0 * np.array(s.values["K_g"]))} for s in MODEL.servicers}
    moved = replace(MODEL.with_values(groups), particles=16, iterations=15)
    start = coop.costs(moved, [case], coop.start_point(moved)[None])[0]
    values, record = coop.calibrate(moved, [case])
    assert record["cost"] < start
    found = coop.costs(moved.with_values(values), [case],
                       coop.start_point(moved.with_values(values))[None])[0]
    assert found == pytest.approx(record["cost"], rel=1e-9)
