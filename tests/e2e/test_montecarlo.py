"""berth mission --monte-carlo: seeded dispersions through the timeline, on Dask."""

from __future__ import annotations

import csv
import json
import math
from pathlib import Path

import numpy as np
import pytest
from conftest import assert_user_error

pytest.importorskip("distributed")

from berthcli.mission import load_mission, run_mission  # noqa: E402
from berthcli.mission.montecarlo import draw, run_monte_carlo  # noqa: E402

REPO = Path(__file__).resolve().parents[2]
LEO = REPO / "configs" / "mission_leo.toml"


def mission_file(folder: Path, monte_carlo: str = "", contact: float = 0.025) -> Path:
    text = LEO.read_text().replace('scenario = "paper_1mms.toml"',
                                   f'scenario = "{REPO / "configs" / "paper_1mms.toml"}"')
    text = text.replace('params = "calibrated_free_joint.toml"',
                        f'params = "{REPO / "configs" / "calibrated_free_joint.toml"}"')
    text = text.replace("duration = 0.025 ", f"duration = {contact} ")
    path = folder / "mission.toml"
    path.write_text(text + (f"\n[monte_carlo]\n{monte_carlo}\n" if monte_carlo else ""))
    return path


def rows(folder: Path) -> list[dict[str, str]]:
    with (folder / "runs.csv").open(newline="") as fh:
        return list(csv.DictReader(fh))


def test_runs_are_the_same_whatever_the_workers(tmp_path, run_cli):
    for n in (1, 2):
        res = run_cli("mission", "--monte-carlo", "3", "--seed", "4", "--workers", n, "--out",
                      tmp_path / f"w{n}", "--json")
        assert res.code == 0, res.err
    one, two = ((tmp_path / f"w{n}" / "runs.csv").read_bytes() for n in (1, 2))
    assert one == two
    out = json.loads(res.out)
    assert out["statistics"]["runs"] == 3 and out["seed"] == 4
    for row in rows(tmp_path / "w1"):
        assert row["success"] == "True"
        # the free-running clamps start at the 150 N preload and the capture only adds to it
        assert float(row["peak_clamp_force_N"]) >= 150.0 - 1e-6
    assert (tmp_path / "w1" / "montecarlo.png").is_file()


def test_a_run_draws_from_its_own_seed():
    cfg = load_mission(LEO)
    assert draw(cfg, 9, 2) == draw(cfg, 9, 2)
    assert draw(cfg, 9, 2) != draw(cfg, 9, 3)
    sig = np.array([draw(cfg, 1, i)["start_velocity_error"] for i in range(400)])
    assert np.std(sig) == pytest.approx(cfg.monte_carlo.velocity_sigma, rel=0.1)


def test_without_dispersions_every_run_is_the_nominal_mission(tmp_path):
    path = mission_file(tmp_path, "position_sigma = 0.0\nvelocity_sigma = 0.0\n"
                        "burn_magnitude_sigma = 0.0\nburn_pointing_sigma_deg = 0.0\n"
                        "capture_velocity_sigma = 0.0")
    cfg = load_mission(path)
    mc = run_monte_carlo(cfg, 2, 0, workers=1)
    nominal = run_mission(cfg)
    x_cap = next(e.state for e in nominal.events if e.phase_to == "contact")
    for o in mc.outcomes:
        assert o["success"]
        assert o["capture_speed_m_s"] == pytest.approx(float(np.linalg.norm(
            x_cap[15:18] - x_cap[9:12])), rel=1e-12)
    # the capture speed is the configured ee velocity relative to the target
    assert mc.outcomes[0]["capture_speed_m_s"] == pytest.approx(math.hypot(1e-3, 1e-3), rel=1e-9)


def test_a_failed_capture_is_an_outcome_and_the_others_go_on(tmp_path, run_cli):
    """A 0.5 ms contact window leaves the clamps slipping after a fast capture."""
    path = mission_file(tmp_path, "capture_velocity_sigma = 0.01", contact=0.0005)
    res = run_cli("mission", "--scenario", path, "--monte-carlo", "4", "--seed", "0",
                  "--workers", "1", "--out", tmp_path / "out", "--json")
    assert res.code == 0, res.err
    stats = json.loads(res.out)["statistics"]
    got = rows(tmp_path / "out")
    failed = [r for r in got if r["success"] == "False"]
    assert 0 < len(failed) < 4
    assert all(r["failure"].startswith("contact: the clamps still slip") for r in failed)
    assert stats["failures"] == {"contact": len(failed)}
    assert stats["success_rate"] == pytest.approx((4 - len(failed)) / 4)


@pytest.mark.parametrize(("args", "fragment"), [
    (["--monte-carlo", "0"], "--monte-carlo: must be >= 1"),
    (["--seed", "3"], "--seed: only with --monte-carlo N"),
    (["--monte-carlo", "2", "--workers", "1", "--scheduler", "tcp://127.0.0.1:1"],
     "--workers and --scheduler"),
])
def test_bad_options_are_one_line(tmp_path, run_cli, args, fragment):
    assert_user_error(run_cli("mission", *args, "--out", tmp_path / "o"), fragment)
    assert not (tmp_path / "o").exists()


def test_bad_dispersions_are_one_line(tmp_path, run_cli):
    path = mission_file(tmp_path, "velocity_sigma = -1.0")
    assert_user_error(run_cli("mission", "--scenario", path, "--monte-carlo", "2"),
                      "[monte_carlo] velocity_sigma: must be >= 0")
    path = mission_file(tmp_path, "spin_sigma = 1.0")
    assert_user_error(run_cli("mission", "--scenario", path, "--monte-carlo", "2"),
                      "[monte_carlo] spin_sigma: unknown key")
