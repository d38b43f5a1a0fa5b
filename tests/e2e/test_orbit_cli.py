"""``berth orbit propagate``: the command line over berthcli.mission (paper Section 1)."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from conftest import assert_user_error

from berthcli.mission import orbits
from berthcli.mission import relative_motion as motion

LEO = orbits.Orbit(6778.137e3, 0.0, 0.3)  # 400 km circular
E01 = orbits.Orbit(7500e3, 0.1, 0.5)
LLO = orbits.Orbit(orbits.R_MOON + 100e3, 0.0, 0.0, orbits.MOON)  # ~100 km low lunar orbit


# --------------------------------------------------------------------------------------------
# berth orbit propagate
# --------------------------------------------------------------------------------------------
STATE = "-100,0,0,0,0,0"


def test_cli_json_matches_library(run_cli):
    res = run_cli("orbit", "propagate", "--model", "ya", "--body", "earth", "--a", "7500",
                  "--e", "0.1", "--theta0", "0.5", "--state", "-100,20,30,0.01,-0.02,0.03",
                  "--frame", "lvlh", "--t", "0,600,3600.5", "--json")
    assert res.code == 0, res.err
    data = json.loads(res.out)
    assert set(data) == {"t", "states"}
    assert data["t"] == [0.0, 600.0, 3600.5]
    want = motion.propagate("ya", orbits.Orbit(7500e3, 0.1, 0.5), [-100, 20, 30, 0.01, -0.02, 0.03],
                            data["t"])
    np.testing.assert_allclose(np.array(data["states"]), want, rtol=1e-12, atol=1e-12)
    assert len(data["states"][0]) == 6


def test_cli_hcw_hill_drift_free_and_table(run_cli):
    n = math.sqrt(orbits.MU_EARTH / 6778e3**3)
    state = f"50,-30,10,0.02,{-2 * n * 50!r},0.01"
    period = 2 * math.pi / n
    res = run_cli("orbit", "propagate", "--model", "hcw", "--a", "6778", "--state", state,
                  "--frame", "hill", "--t", f"{period!r}", "--json")
    assert res.code == 0, res.err
    np.testing.assert_allclose(json.loads(res.out)["states"][0],
                               [50, -30, 10, 0.02, -2 * n * 50, 0.01], atol=1e-8)
    table = run_cli("orbit", "propagate", "--model", "hcw", "--a", "6778", "--state", state,
                    "--frame", "hill", "--t", "0,100")
    assert table.code == 0
    lines = table.out.strip().splitlines()
    assert lines[0].split() == ["t_s", "x_m", "y_m", "z_m", "vx_m_s", "vy_m_s", "vz_m_s"]
    assert len(lines) == 3 and float(lines[2].split()[0]) == 100.0


def test_cli_moon_two_body_and_equals_syntax(run_cli):
    res = run_cli("orbit", "propagate", "--model", "two-body", "--body", "moon", "--a", "1837.4",
                  f"--state={STATE}", "--t", "1000", "--json")
    assert res.code == 0, res.err
    got = json.loads(res.out)["states"][0]
    want = motion.propagate("two-body", LLO, [-100, 0, 0, 0, 0, 0], [1000.0])[0]
    np.testing.assert_allclose(got, want, rtol=1e-9, atol=1e-9)


def test_cli_mu_override(run_cli):
    res = run_cli("orbit", "propagate", "--model", "hcw", "--a", "7000", "--mu", "4.0e14",
                  "--state", "0,0,-10,0,0,0", "--t", "500", "--json")
    assert res.code == 0, res.err
    orbit = orbits.Orbit(7000e3, body=orbits.get_body("earth", mu=4.0e14))
    np.testing.assert_allclose(json.loads(res.out)["states"][0],
                               motion.propagate("hcw", orbit, [0, 0, -10, 0, 0, 0], [500.0])[0])


def test_cli_hcw_on_elliptical_orbit_warns_on_stderr(run_cli):
    res = run_cli("orbit", "propagate", "--model", "hcw", "--a", "7500", "--e", "0.1",
                  "--state", STATE, "--t", "100", "--json")
    assert res.code == 0
    json.loads(res.out)  # stdout is still only the JSON object
    assert "warning" in res.err and "e = 0.1" in res.err and "ya" in res.err
    quiet = run_cli("orbit", "propagate", "--model", "ya", "--a", "7500", "--e", "0.1",
                    "--state", STATE, "--t", "100", "--json")
    assert quiet.err == ""


@pytest.mark.parametrize(
    ("args", "fragments"),
    [
        (["--state", "-100,0,0,0,0"], ["--state", "6", "got 5"]),
        (["--state", "-100,0,0,0,0,x"], ["--state"]),
        (["--state", "-100,0,0,0,0,nan"], ["--state"]),
        (["--e", "1.0"], ["--e", "0 <= e < 1"]),
        (["--e", "-0.2"], ["--e"]),
        (["--a", "6000"], ["--a", "radius"]),
        (["--a", "7000", "--e", "0.2"], ["--a", "periapsis"]),
        (["--body", "moon", "--a", "1700"], ["--a", "moon"]),
        (["--model", "cw"], ["--model", "hcw, ya, two-body"]),
        (["--body", "mars"], ["--body", "earth, moon"]),
        (["--frame", "eci"], ["--frame", "hill, lvlh"]),
        (["--t", ""], ["--t"]),
        (["--t", "1,,2"], ["--t"]),
        (["--t", "1,inf"], ["--t"]),
        (["--mu", "-3"], ["--mu"]),
        (["--theta0", "nan"], ["--theta0"]),
    ],
)
def test_cli_bad_options(run_cli, args, fragments):
    base = {"--model": "ya", "--body": "earth", "--a": "7000", "--e": "0", "--theta0": "0",
            "--state": STATE, "--frame": "lvlh", "--t": "100"}
    for key, value in zip(args[::2], args[1::2], strict=True):
        base[key] = value
    argv = ["orbit", "propagate"]
    for key, value in base.items():
        argv.append(f"{key}={value}")
    res = run_cli(*argv, "--json")
    assert_user_error(res, *fragments)
    assert res.out == ""


def test_the_semi_major_axis_is_given_in_km_by_name(run_cli):
    """--a was in km while a mission TOML's a is in m: the option now says its unit; the old
    spelling gives the same states, both at once and neither are refused."""
    args = ("orbit", "propagate", "--state", STATE, "--times", "0,600", "--json")
    new, old = run_cli(*args, "--a-km", "7000"), run_cli(*args, "--a", "7000")
    assert new.code == 0 and new.out == old.out
    assert_user_error(run_cli(*args), "--a-km: required, the semi-major axis in km")
    assert_user_error(run_cli(*args, "--a", "7000", "--a-km", "7000"),
                      "--a: the old spelling of --a-km; give one of them")
    assert "--a-km" in run_cli("orbit", "propagate", "--help").out


def test_cli_missing_required_option(run_cli):
    res = run_cli("orbit", "propagate", "--a", "7000", "--t", "1")
    assert res.code == 2 and "--state" in res.err
