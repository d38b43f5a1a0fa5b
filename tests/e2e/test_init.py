"""berth init (docs/cli.md): a starting scenario from a trace, every value commented with its
source, the unknowns "FILL IN" until the user fills them; refused overwrites and bad input in one
line, exit 2, nothing written."""

from __future__ import annotations

import json
import tomllib
from pathlib import Path

import numpy as np
from conftest import assert_user_error

from berthcli.io.traces import read_trace

ROOT = Path(__file__).resolve().parents[2]
LONG = ROOT / "reference_data" / "mb_1mms_long.csv"
# configs/free_running.toml's Table 5 values: what the user fills in
CONTACT = {"k_sx": "3.3682e7", "c_sx": "2.0790", "k_dx": "3.126e7", "c_dx": "1.9297"}


def fill(text: str, values: dict[str, str]) -> str:
    for key, value in values.items():
        line = f'{key} = "FILL IN"'
        assert line in text, key
        text = text.replace(line, f"{key} = {value}", 1)
    return text


def test_init_with_the_mjcf_runs_free_after_the_contact_is_filled_in(run_cli, tmp_path):
    out = tmp_path / "X.toml"
    res = run_cli("init", LONG, "--mjcf", "bundled", "--out", out)
    assert res.code == 0, res.err
    assert res.err == (f'wrote {out}: a starting scenario; fill in the 4 values marked "FILL '
                       'IN": [contact] k_sx, [contact] c_sx, [contact] k_dx, [contact] c_dx\n')
    text = out.read_text()
    data = tomllib.loads(text)
    first = read_trace(LONG)
    assert data["window"] == {"t0": 6.975, "t1": 7.0}
    np.testing.assert_allclose(data["initial"]["ee_v"], [first.data[f"ee_v{a}"][0] for a in "xyz"],
                               rtol=1e-14)
    assert data["contact"]["hold_sx"] == float(f"{first.data['pen_sx'][0]:.15g}")
    assert data["geometry"]["mjcf"] == "bundled" and data["masses"]["ee"] == 14.0
    # the bundled arm's links (1.2 kg) move its free modes by 9 % when lumped: kept lumped
    assert data["geometry"]["links"] is False and "move by up to 9 %" in text
    assert "t0 = 6.975  # the trace's first sample" in text
    assert "# the subtree of MJCF body upper_arm: arm, gripper and jaws" in text
    assert 'k_sx = "FILL IN"  ' in text and "# FILL IN: N/m, clamp sx's stiffness" in text
    assert "mu_s = 0.5        # static coefficient, Section 3.4; a default of " \
           "configs/free_running.toml" in text
    # every value line has its comment
    assert all("#" in line for line in text.splitlines()
               if " = " in line and not line.startswith(("description", "#")))
    res = run_cli("simulate", "--scenario", out, "--trace", LONG, "--out", tmp_path / "s.csv")
    assert_user_error(res, f"{out}: [contact] k_sx: not filled in yet: replace \"FILL IN\" by "
                      "a number")
    out.write_text(fill(text, CONTACT))
    res = run_cli("simulate", "--scenario", out, "--trace", LONG, "--penetration", "model",
                  "--out", tmp_path / "s.csv", "--json")
    assert res.code == 0, res.err
    got = json.loads(res.out)
    assert (got["model"], got["penetration"], got["samples"]) == ("extended", "model", 5001)


def test_init_without_the_mjcf_loads_only_once_the_geometry_is_filled_in(run_cli, tmp_path):
    from berthcli.io.config import load_scenario
    from berthcli.io.mjcf import read_geometry
    from berthcli.multibody import MODEL_XML

    out = tmp_path / "Y.toml"
    res = run_cli("init", LONG, "--out", out, "--json")
    assert res.code == 0, res.err
    summary = json.loads(res.out)
    assert summary["mjcf"] is None and "[geometry.jaws] hinge_sx" in summary["placeholders"]
    text = fill(out.read_text(), CONTACT)
    assert "chaser = 1500.0  # the trace's meta (masses)" in text
    out.write_text(text)
    res = run_cli("validate", LONG, "--scenario", out, "--solvers", "kernel", "--repeats", "1")
    assert_user_error(res, f"{out}: [geometry] inertia_chaser: not filled in yet: replace "
                      "\"FILL IN\" by a list of 3 numbers")
    g = read_geometry(MODEL_XML)
    sx, dx = g.jaws
    values = {k: list(getattr(g, k)) for k in ("inertia_chaser", "inertia_target", "inertia_ee",
                                                 "b1", "a3", "r3", "r2")}
    values |= {f"{k}_{c}": list(getattr(j, k)) for k in ("hinge", "axis", "pad", "com")
               for c, j in (("sx", sx), ("dx", dx))}
    values |= {k: getattr(sx, k) for k in ("pad_radius", "mass", "inertia", "damping")}
    values |= {"K_t": [8.6e4, 3.3e5, 8.6e4], "C_t": [3.2e2, 1.3e3, 3.2e2],
               "K_r": [1.1e4, 2.1e4, 1.4e4], "C_r": [3.8e1, 6.3e1, 4.7e1]}
    out.write_text(fill(text, {k: json.dumps(v) for k, v in values.items()}))
    scenario = load_scenario(out)
    assert scenario.geometry.jaws[0].lever == sx.lever and scenario.model == "extended"
    res = run_cli("simulate", "--scenario", out, "--trace", LONG, "--out", tmp_path / "s.csv")
    assert res.code == 0, res.err


def test_an_existing_scenario_is_kept_unless_forced(run_cli, tmp_path):
    out = tmp_path / "X.toml"
    out.write_text("mine\n")
    assert_user_error(run_cli("init", LONG, "--out", out), f"--out: {out} exists; give --force")
    assert out.read_text() == "mine\n"
    res = run_cli("init", LONG, "--out", out, "--force")
    assert res.code == 0, res.err
    assert out.read_text().startswith("# A starting scenario written by berth init")


def test_bad_input_is_one_line_and_writes_nothing(run_cli, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    assert_user_error(run_cli("init", "none.csv"), "none.csv: file not found")
    assert_user_error(run_cli("init", LONG, "--mjcf", "none.xml"), "none.xml: file not found")
    renamed = tmp_path / "renamed.xml"
    xml = (ROOT / "berthcli" / "multibody" / "berthing.xml").read_text()
    renamed.write_text(xml.replace('name="chaser"', 'name="servicer"'))
    assert_user_error(run_cli("init", LONG, "--mjcf", renamed), "no body named 'chaser'")
    assert_user_error(run_cli("init", LONG, "--arm-site", "arm_centre"),
                      "the MJCF naming options need --mjcf")
    assert_user_error(run_cli("init", LONG, "--mjcf", ROOT / "configs" / "free_running.toml"),
                      "free_running.toml: not valid XML")
    copy = tmp_path / "run.csv"
    copy.write_bytes(LONG.read_bytes())
    assert_user_error(run_cli("init", copy, "--out", copy, "--force"), "--out")
    assert copy.read_bytes() == LONG.read_bytes()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["renamed.xml", "run.csv"]
    # the default --out: the trace's name in the current folder; the naming options read it
    res = run_cli("init", LONG, "--mjcf", renamed, "--chaser-body", "servicer")
    assert res.code == 0, res.err
    data = tomllib.loads((tmp_path / "mb_1mms_long.toml").read_text())
    assert data["geometry"]["chaser_body"] == "servicer"
    assert data["geometry"]["mjcf"] == "renamed.xml"


def test_init_on_a_foreign_trace_marks_the_recorded_point_and_validates_once_filled(
        run_cli, tmp_path):
    """The foreign model's trace records the hand's centre of mass (its meta says so): without
    the MJCF, init marks ee_point to fill in, naming the body; filled with configs/foreign.toml's
    numbers (the arm's diagonal as its start) the scenario validates, and it reads the point."""
    trace = ROOT / "reference_data" / "foreign_a_long.csv"
    foreign = tomllib.loads((ROOT / "configs" / "foreign.toml").read_text())
    out = tmp_path / "F.toml"
    res = run_cli("init", trace, "--out", out, "--json")
    assert res.code == 0, res.err
    assert "[geometry] ee_point" in json.loads(res.out)["placeholders"]
    text = out.read_text()
    assert "record the centre of mass of body hand (its meta)" in text
    g, jaws, arm = foreign["geometry"], foreign["geometry"]["jaws"], foreign["extended"]
    values = {k: g[k] for k in ("inertia_chaser", "inertia_target", "inertia_ee", "b1", "a3",
                                "r3", "r2", "ee_point")}
    values |= {k: v for k, v in jaws.items()}
    values |= {k: foreign["contact"][k] for k in CONTACT}
    k0, c0 = np.diag(arm["K0"]), np.diag(arm["C0"])
    values |= {"K_t": k0[:3].tolist(), "K_r": k0[3:].tolist(), "C_t": c0[:3].tolist(),
               "C_r": c0[3:].tolist()}
    out.write_text(fill(text, {k: json.dumps(v) for k, v in values.items()}))
    res = run_cli("validate", trace, "--scenario", out, "--solvers", "kernel", "--repeats", "1")
    assert res.code == 0, res.err
    from berthcli.io.config import load_scenario

    assert load_scenario(out).geometry.ee_point == tuple(g["ee_point"])


def test_init_carries_the_links_where_they_move_the_arms_modes(run_cli, tmp_path):
    """The foreign arm's links (2.05 of 12.29 kg) move its free modes by 30 % when lumped: init
    writes links = true (berth init's threshold: 10 %)."""
    out = tmp_path / "f.toml"
    xml = ROOT / "berthcli" / "multibody" / "foreign.xml"
    res = run_cli("init", ROOT / "reference_data" / "foreign_a.csv", "--mjcf", xml,
                  "--chaser-body", "servicer", "--target-body", "client", "--ee-root", "link_1",
                  "--rigid-root", "hand", "--arm-site", "wrist_point", "--contact-site",
                  "handrail_mid", "--jaws", "finger_left,finger_right", "--pads",
                  "tip_left,tip_right", "--out", out)
    assert res.code == 0, res.err
    text = out.read_text()
    assert tomllib.loads(text)["geometry"]["links"] is True
    assert "the arm's links (2.05 kg) as bodies: lumped, its free modes move by up to 30 %" in text
    # the pads' contact pairs (condim 4, friction 0.3 0.3 0.004): their coefficients
    friction = tomllib.loads(text)["friction"]
    assert (friction["mu_s"], friction["mu_d"], friction["torsion"]) == (0.5, 0.3, 0.004)
    assert "pad contact pairs grip_left, grip_right: torsional friction[2] (condim 4)" in text
