"""berth inspect (docs/cli.md): what berth reads from an MJCF or a scenario, as text and --json;
bad input in one line, exit 2."""

from __future__ import annotations

import json
import math
import re
from pathlib import Path

import numpy as np
import pytest
from conftest import assert_user_error

ROOT = Path(__file__).resolve().parents[2]
XML = ROOT / "berthcli" / "multibody" / "berthing.xml"
FREE = ROOT / "configs" / "free_running.toml"
# the end-effector's centre of mass in berthing.xml's world (upper_arm's subtree)
EE_COM = np.array([0.0, 2.0412857142857143, 0.012857142857142857])


def inspected(run_cli, *args) -> dict:
    res = run_cli("inspect", *args, "--json")
    assert res.code == 0, res.err
    return json.loads(res.out)


def test_the_bundled_mjcf_as_text(run_cli):
    res = run_cli("inspect", "bundled")
    assert res.code == 0 and res.err == "", res.err
    lines = res.out.splitlines()
    assert lines[0] == "berthcli/multibody/berthing.xml (bundled): MJCF"
    assert re.search(r"^  lever l +0\.08 m +0\.08 m$", res.out, re.MULTILINE)
    assert re.search(r"^  friction lever l\|u\| .* +0 m +0 m$", res.out, re.MULTILINE)
    assert re.search(r"^  ee +14 kg +inertia \(0\.0715049, ", res.out, re.MULTILINE)
    assert "  hinge chain upper_arm -> gripper: 6 joints" in lines
    assert "  at the action point (site wrist): (0, -0.0912857, -0.0128571) m from the ee COM" \
        in lines
    assert "recorded ee point: the whole end-effector's centre of mass (default)" in lines
    assert run_cli("inspect", XML).out == res.out  # "bundled" is that file


def test_the_bundled_mjcf_as_json(run_cli):
    from berthcli.multibody import compliance

    got = inspected(run_cli, "bundled")
    sx = got["jaws"]["sx"]
    assert sx["lever"] == pytest.approx(0.08, abs=1e-12) and sx["friction_lever"] == 0.0
    assert sx["mode_hz"] is None and sx["k"] is None  # an MJCF has no contact stiffness
    assert got["bodies"]["chaser"] == {"mass": 1500.0, "inertia": [1000.0, 1000.0, 1000.0]}
    arm = got["arm"]
    assert [j["joint"] for j in arm["chain"]][-1] == "wrist_roll"
    centre = EE_COM + np.array(arm["centre"]["position"])
    np.testing.assert_allclose(centre, compliance.compliance_centre(), rtol=0, atol=1e-6)
    # berthing.xml writes its arm_centre site to 0.1 mm
    assert np.abs(centre - compliance.site_position("arm_centre")).max() <= 1e-4
    assert arm["centre"]["coupling"] < 0.25 * arm["action_point"]["coupling"]
    k = np.array(arm["centre"]["K"])
    np.testing.assert_allclose(k, k.T, atol=1e-6)
    assert any("mode frequencies need a scenario" in n for n in got["notes"])


def test_a_scenario_gives_the_pad_modes(run_cli):
    got = inspected(run_cli, FREE)
    assert got["source"]["kind"] == "scenario" and got["offsets"]["arm_site"] == "arm_centre"
    for clamp, k in (("sx", 3.3682e7), ("dx", 3.126e7)):
        jaw = got["jaws"][clamp]
        i_h = 2.8333e-4 + 0.5 * 0.04**2  # berthing.xml's jaw: I_c + m d^2
        assert jaw["k"] == k
        assert jaw["mode_hz"] == pytest.approx(math.sqrt(k * 0.08**2 / i_h) / (2 * math.pi),
                                               rel=1e-9)
    # the action point is arm_centre already: the centre moves it by the site's rounding only
    assert np.abs(got["arm"]["centre"]["shift"]).max() < 1e-4
    text = run_cli("inspect", FREE).out
    assert re.search(r"^  pad mode .* +2245\.06 Hz +2162\.84 Hz$", text, re.MULTILINE)


def test_explicit_k0_c0_at_the_centre_of_compliance(run_cli):
    """configs/foreign.toml gives the arm as [extended] K0, C0, moved to the centre of
    compliance (action_point "centre"): inspect shows them there and says where the arm acts."""
    foreign = ROOT / "configs" / "foreign.toml"
    got = inspected(run_cli, foreign)
    assert got["offsets"]["arm_site"] == "centre" and got["arm"]["chain"] is None
    assert np.abs(got["arm"]["centre"]["shift"]).max() < 1e-12
    assert "explicit [geometry] values: the arm's matrices are [extended] K0, C0" in got["notes"]
    text = run_cli("inspect", foreign).out
    assert "(world axes at the grasp pose; the arm acts at its centre of compliance)" in text
    assert "site centre" not in text


@pytest.mark.parametrize(("name", "limit", "couple"), [
    ("foreign_links", "cone", 0.3 * 0.044 / 2), ("foreign", "torsion", None),
    ("free_running", "none", None)])
def test_a_scenario_shows_how_its_grasp_is_limited(run_cli, name, limit, couple):
    """The grasp's caps per newton of normal force: the pads' torsion mu_t, and in the cone
    mu_d w / 2 with w the pads' contact points' distance along x (foreign: 0.044 m)."""
    got = inspected(run_cli, ROOT / "configs" / f"{name}.toml")["grasp"]
    assert got["limit"] == limit
    assert got["torsion_m"] == (0.0 if limit == "none" else 0.004)
    assert got["couple_m"] == (None if couple is None else pytest.approx(couple, rel=1e-9))
    text = run_cli("inspect", ROOT / "configs" / f"{name}.toml").out
    assert {"cone": "inside the pads' friction cone", "torsion": 'grasp_limit = "torsion"',
            "none": "an unlimited spring-damper"}[limit] in text


def test_a_scenario_without_geometry_says_so(run_cli, tmp_path):
    text = (ROOT / "configs" / "paper_1mms.toml").read_text()
    scenario = tmp_path / "plain.toml"
    scenario.write_text(text[:text.index("[geometry]")].replace('params_extended = [', '#', 1)
                        .replace('"calibrated_extended_joint.toml",', "#")
                        .replace('"calibrated_free_joint.toml"]', "#"))
    res = run_cli("inspect", scenario)
    assert res.code == 0, res.err
    assert "has no [geometry]: point masses only" in res.out
    assert "  target  500 kg" in res.out.splitlines()
    got = inspected(run_cli, scenario)
    assert got["geometry"] is False and got["jaws"] is None and got["arm"] is None


def test_bad_input_is_one_line(run_cli, tmp_path):
    assert_user_error(run_cli("inspect", tmp_path / "none.xml"), "none.xml: file not found")
    assert_user_error(run_cli("inspect", ROOT / "configs" / "calibrated_1mms.toml"),
                      "calibrated_1mms.toml: not a scenario file")
    assert_user_error(run_cli("inspect", "bundled", "--target-body", "station"),
                      "berthing.xml: no body named 'station'")
    renamed = tmp_path / "renamed.xml"
    renamed.write_text(XML.read_text().replace('name="gripper"', 'name="hand"'))
    assert_user_error(run_cli("inspect", renamed), "renamed.xml: no body named 'gripper'")
    assert_user_error(run_cli("inspect", FREE, "--arm-site", "wrist"),
                      "the naming options are for an MJCF")
    assert_user_error(run_cli("inspect", ROOT / "README.md"), "give an MJCF model (.xml)")
    assert_user_error(run_cli("inspect", "bundled", "--jaws", "left"), "--jaws: expected two")
    bad = tmp_path / "bad.xml"
    bad.write_text("<mujoco><worldbody>")
    assert_user_error(run_cli("inspect", bad), "bad.xml: not valid XML")
    assert set(tmp_path.iterdir()) == {renamed, bad}  # inspect writes nothing


def test_the_naming_options_read_another_model(run_cli, tmp_path):
    renamed = tmp_path / "renamed.xml"
    renamed.write_text(XML.read_text().replace('name="gripper"', 'name="hand"')
                       .replace('name="jaw_sx"', 'name="left"'))
    got = inspected(run_cli, renamed, "--rigid-root", "hand", "--jaws", "left,jaw_dx")
    assert got["source"]["rigid_root"] == "hand" and got["jaws"]["sx"]["lever"] == \
        pytest.approx(0.08)


def test_the_links_are_listed(run_cli):
    """A links scenario: inspect lists the arm's links (mass, centre of mass, hinges moving
    each), the links model's bodies; a scenario without them lists none."""
    got = inspected(run_cli, ROOT / "configs" / "foreign_links.toml")
    assert [link["mass"] for link in got["links"]] == [0.9, 0.7, 0.45]
    assert [link["moved_by"] for link in got["links"]] == [2, 3, 5]
    text = run_cli("inspect", ROOT / "configs" / "foreign_links.toml").out
    assert "arm links ([geometry] links = true carries them as bodies): 3, 2.05 kg" in text
    assert "free arm modes (rad/s; chaser, arm and gripper, no contact):" in text
    assert got["arm_modes"]["lumped"][3] < 0.75 * got["arm_modes"]["links"][3]
    assert inspected(run_cli, FREE)["links"] == []
    bundled = inspected(run_cli, "bundled")  # an MJCF: its links, whether a scenario uses them
    assert [link["mass"] for link in bundled["links"]] == [0.4, 0.4, 0.4]
