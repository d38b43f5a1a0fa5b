"""Scenario and parameter files: the bundled configs load; bad values are refused by key."""

from __future__ import annotations

from pathlib import Path

import pytest

from berthcli.errors import BerthError
from berthcli.io.config import bundled, load_scenario
from berthcli.io.param_files import load_params, write_params

CONFIGS = Path(__file__).resolve().parents[2] / "configs"


@pytest.mark.parametrize("name", ["paper_1mms", "paper_3mms"])
def test_bundled_scenarios_load(name):
    s = load_scenario(CONFIGS / f"{name}.toml")
    assert s.name == name
    assert s.masses == (1500.0, 500.0, 14.0)
    assert s.t1 - s.t0 == pytest.approx(0.025)
    assert s.trace is not None and s.trace.is_absolute()  # resolved against the file's folder
    assert s.trace.parent == (CONFIGS.parent / "reference_data").resolve()
    p = s.lpm_params()
    assert p.mu_d <= p.mu_s


def test_default_scenario_is_the_1mms_case():
    s = load_scenario()
    assert s.name == "paper_1mms"
    assert s.arm.k == (1e5, 2e5, 0.0)  # Table 4
    assert s.velocities[0] == (9.2192e-4, 9.9673e-4, 9.8205e-4)  # Table 1
    assert bundled("configs/paper_1mms.toml").is_file()


def _write(tmp_path: Path, text: str) -> Path:
    path = tmp_path / "s.toml"
    path.write_text(text)
    return path


def _scenario_text(**replace: str) -> str:
    text = (CONFIGS / "paper_1mms.toml").read_text()
    for old, new in replace.items():
        assert old in text
        text = text.replace(old, new)
    return text


@pytest.mark.parametrize(
    ("old", "new", "fragment"),
    [
        ("chaser = 1500.0", "chaser = -1.0", "[masses] chaser: must be > 0"),
        ("chaser = 1500.0", 'chaser = "heavy"', "[masses] chaser: must be a number"),
        ("k_sx = 3.3682e7", "k_sx = -3.0", "[contact] k_sx: must be >= 0"),
        ("k = [1.0e5, 2.0e5, 0.0]", "k = [1.0e5, -2.0e5, 0.0]", "[arm] k[1]: must be >= 0"),
        ("k = [1.0e5, 2.0e5, 0.0]", "k = [1.0e5, 2.0e5]", "[arm] k: must be a list of 3"),
        ("mu_d = 0.3", "mu_d = 0.6", "[friction] mu_d: must be <= mu_s"),
        ("t1 = 7.0", "t1 = 6.0", "[window] t1: must be greater than t0"),
        ('slip_axes = "yz"', 'slip_axes = "xy"', "[friction] slip_axes: must be one of"),
        ('slip_axes = "yz"', 'slip_axes = "yz"\ngrasp_limit = "pads"',
         "[friction] grasp_limit: must be one of"),
        ('slip_axes = "yz"', 'slip_axes = "yz"\nlevers = "bent"',
         "[friction] levers: must be one of"),
        ('name = "kernel"', 'name = "ode99"', "[solver] name: must be one of"),
        ("eps_v = 1.0e-5", "eps_v = 1.0e-5\nepsv = 2", "[friction] epsv: unknown key"),
        ("[masses]", "[mass]", "[masses]: required table is missing"),
        ("stall = 20", "stall = 2.5", "[calibration] stall: must be an integer"),
        ('arm_site = "arm_centre"', 'arm_site = "elbow"', "no site named 'elbow'"),
        ('arm_site = "arm_centre"', 'arm_site = "arm_centre"\nlinks = "yes"',
         "[geometry] links: must be true or false, got 'yes'"),
        ('arm_site = "arm_centre"', 'arm_site = "arm_centre"\nlinks = true\nee_root = "forearm"',
         "the arm from 'forearm' to 'gripper' has 4 hinge joints; links = true needs 6"),
    ],
)
def test_bad_scenario_values_name_file_and_key(tmp_path, old, new, fragment):
    path = _write(tmp_path, _scenario_text(**{old: new}))
    with pytest.raises(BerthError) as exc:
        load_scenario(path)
    message = str(exc.value)
    assert str(path) in message
    assert fragment in message
    assert "\n" not in message


def test_malformed_toml_and_missing_file(tmp_path):
    path = _write(tmp_path, "name = \n")
    with pytest.raises(BerthError, match="not valid TOML"):
        load_scenario(path)
    with pytest.raises(BerthError, match="file not found"):
        load_scenario(tmp_path / "nope.toml")


def test_param_file_round_trip_keeps_other_sections(tmp_path):
    path = tmp_path / "p.toml"
    path.write_text('[notes]\nsource = "kept"\n[arm]\nk = [1.0, 2.0, 3.0]\nc = [4.0, 5.0, 6.0]\n')
    write_params(
        path,
        {"contact": {"k_sx": 3e7, "c_sx": 2.0, "k_dx": 3.1e7, "c_dx": 1.9, "alpha": 6.5e-8}},
    )
    p = load_params(path)
    assert p.arm.k == (1.0, 2.0, 3.0)
    assert p.contact.k_dx == 3.1e7
    assert p.other["notes"]["source"] == "kept"
    s = load_scenario().with_params(p)
    assert s.arm.c == (4.0, 5.0, 6.0)
    assert s.contact.alpha == 6.5e-8
    assert s.contact.penetration == "trace"  # untouched by the parameter file


@pytest.mark.parametrize(("old", "new", "message"), [
    ("[geometry]          # explicit: no mjcf", "[geometry]\nlinks = true",  # foreign.toml
     "[geometry] links: with explicit geometry the links are a table of their own: "
     "[geometry.links] (docs/formats.md)"),
    ("moved_by = [2, 3, 5]", "moved_by = [2, 3, 7]",
     "[geometry.links] moved_by: must be a list of 3 integers from 1 to 6 (the hinges, counted "
     "from the chaser, that move each link), got [2, 3, 7]"),
    ("mass = [0.9, 0.7, 0.45]", "mass = [9.0, 7.0, 0.45]",
     "[geometry.links] mass: the links weigh 16.45 kg, not less than the whole end-effector's "
     "12.29 kg ([masses] ee)"),
    ("  [0.0, 1.0, 0.0],\n  [0.0, 0.0, 1.0],\n  [0.0, 0.0, 1.0],",
     "  [0.0, 0.0, 0.0],\n  [0.0, 0.0, 1.0],\n  [0.0, 0.0, 1.0],",
     "[geometry.links] hinge_axes[0]: must not be zero"),
    ("  [1.0, 0.0, 0.0],\n  [0.0, 1.0, 0.0],\n  [0.0, 0.0, 1.0],\n]\nmass",
     "  [0.0, 1.0, 0.0],\n  [0.0, 1.0, 0.0],\n  [0.0, 0.0, 1.0],\n]\nmass",
     "[geometry.links] hinge_axes: the six hinges: their twists are dependent (condition "
     "number"),
])
def test_explicit_links_are_checked(tmp_path, old, new, message):
    """configs/foreign_links.toml's [geometry.links] with one thing wrong: one line naming it."""
    name = "foreign.toml" if new.endswith("links = true") else "foreign_links.toml"
    text = (CONFIGS / name).read_text()
    assert old in text
    path = _write(tmp_path, text.replace(old, new, 1).replace('"../', f'"{CONFIGS.parent}/'))
    with pytest.raises(BerthError) as exc:
        load_scenario(path)
    assert str(exc.value).startswith(f"{path}: {message}") and "\n" not in str(exc.value)
