"""berth campaign: seeded designs, Dask execution, the campaign folder, the envelope report.

Designs of 2-4 cases of 5 ms of contact, so that the MuJoCo runs stay a fraction of a second.
"""

from __future__ import annotations

import csv
import json
import shutil
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("mujoco", reason='MuJoCo is the optional extra "multibody"')
pytest.importorskip("distributed")

from conftest import assert_user_error  # noqa: E402

from berthcli.campaign.design import draw_cases, load_campaign  # noqa: E402
from berthcli.campaign.generate import case_scenario  # noqa: E402
from berthcli.io.config import load_scenario  # noqa: E402
from berthcli.io.traces import read_trace  # noqa: E402

CONFIGS = Path(__file__).resolve().parents[2] / "configs"
SHORT = 0.005  # s of contact per case


def write_campaign(folder: Path, factors: str, design: str = "grid", extra: str = "",
                   duration: float = SHORT) -> Path:
    path = folder / "campaign.toml"
    path.write_text(f'scenario = "{CONFIGS / "paper_3mms.toml"}"\ndesign = "{design}"\n'
                    f"seed = 7\nduration = {duration}\n{extra}\n[factors]\n{factors}\n")
    return path


def manifest(folder: Path) -> list[dict[str, str]]:
    with (folder / "manifest.csv").open(newline="") as fh:
        return list(csv.DictReader(fh))


@pytest.fixture(scope="module")
def two_runs(tmp_path_factory):
    """The same 2-case design on a local cluster of 1 worker and of 2 workers."""
    from berthcli import api

    root = tmp_path_factory.mktemp("campaign")
    toml = write_campaign(root, "speed = [0.001, 0.004]\npreload = [130.0]\n"
                                "direction = [[2.0, -1.0, 1.5]]")
    runs = {n: api.campaign_generate(toml, root / f"w{n}", workers=n) for n in (1, 2)}
    return toml, root, runs


def test_traces_are_byte_identical_whatever_the_worker_count(two_runs):
    _, root, runs = two_runs
    one, two = (manifest(root / f"w{n}") for n in (1, 2))
    assert [r["status"] for r in one] == ["ok", "ok"]
    assert [r["sha256"] for r in one] == [r["sha256"] for r in two]
    assert one[0]["sha256"] != one[1]["sha256"]
    for row in one:
        a = (root / "w1" / row["trace"]).read_bytes()
        assert a == (root / "w2" / row["trace"]).read_bytes()
    assert runs[2].summary()["cluster"] == {"cluster": "local", "workers": 2}


def test_each_case_runs_at_its_factors(two_runs):
    """The trace's chaser starts at the case's speed along the normalised direction; the
    end-effector is carried with it (as in the scenario) and the target at rest; the clamps
    carry the case's preload at t0."""
    _, root, _ = two_runs
    direction = np.array([2.0, -1.0, 1.5]) / np.linalg.norm([2.0, -1.0, 1.5])
    for row, speed in zip(manifest(root / "w1"), (0.001, 0.004), strict=True):
        tr = read_trace(root / "w1" / row["trace"])
        v = tr.velocities()[0]
        np.testing.assert_allclose(v[0:3], speed * direction, rtol=0, atol=1e-15)
        np.testing.assert_allclose(v[3:6], 0.0, atol=1e-15)
        np.testing.assert_allclose(v[6:9], speed * direction, rtol=0, atol=1e-12)
        np.testing.assert_allclose(tr.normal_forces()[0], 130.0, rtol=0.05)
        assert tr.meta["campaign"]["factors"]["speed"] == speed
        assert tr.t[-1] - tr.t[0] == pytest.approx(SHORT)


def test_a_rerun_skips_finished_cases_and_redoes_a_damaged_one(two_runs, run_cli):
    toml, root, _ = two_runs
    res = run_cli("campaign", "generate", toml, "--out", root / "w1", "--workers", "1",
                  "--json")
    assert res.code == 0, res.err
    out = json.loads(res.out)
    assert out["skipped"] == ["case_000", "case_001"] and out["ran"] == []
    before = manifest(root / "w1")
    (root / "w1" / "case_001.csv").write_text("damaged\n")
    out = json.loads(run_cli("campaign", "generate", toml, "--out", root / "w1", "--workers",
                             "1", "--json").out)
    assert out["skipped"] == ["case_000"] and out["ran"] == ["case_001"]
    assert [r["sha256"] for r in manifest(root / "w1")] == [r["sha256"] for r in before]


def test_a_failed_case_is_recorded_and_the_others_go_on(tmp_path, run_cli):
    toml = write_campaign(tmp_path, "grasp_offset = [0.0, 0.5]")
    res = run_cli("campaign", "generate", toml, "--out", tmp_path / "out", "--workers", "1",
                  "--json")
    assert res.code == 1
    assert "1 of 2 cases failed (case_001: grasp offset 0.5 m: the pads would leave" in res.err
    rows = manifest(tmp_path / "out")
    assert [r["status"] for r in rows] == ["ok", "failed"]
    assert rows[1]["trace"] == "" and "would leave the grapple bar" in rows[1]["error"]
    assert (tmp_path / "out" / "case_000.csv").is_file()
    assert not (tmp_path / "out" / "case_001.csv").exists()
    assert json.loads(res.out)["failed"][0]["case"] == "case_001"


def test_grasp_offset_moves_the_target_along_the_bar(tmp_path):
    from berthcli import api

    toml = write_campaign(tmp_path, "grasp_offset = [0.0, 0.1]")
    api.campaign_generate(toml, tmp_path / "out", workers=1)
    a, b = (read_trace(tmp_path / "out" / f"case_00{i}.csv") for i in (0, 1))
    np.testing.assert_allclose(b.positions()[0, 3:6] - a.positions()[0, 3:6], [0, -0.1, 0],
                               atol=1e-9)
    np.testing.assert_allclose(b.positions()[0, [0, 1, 2, 6, 7, 8]],
                               a.positions()[0, [0, 1, 2, 6, 7, 8]], atol=1e-9)


# -------------------------------------------------------------------------------------------
# designs
# -------------------------------------------------------------------------------------------
def test_grid_is_the_product_in_factor_order(tmp_path):
    c = load_campaign(write_campaign(tmp_path, "preload = [120.0, 180.0]\nspeed = [1e-3, 2e-3]"))
    assert [(x["speed"], x["preload"]) for x in c.cases] == [
        (1e-3, 120.0), (1e-3, 180.0), (2e-3, 120.0), (2e-3, 180.0)]
    assert c.names == ["case_000", "case_001", "case_002", "case_003"]


@pytest.mark.parametrize("design", ["lhs", "sobol"])
def test_space_filling_designs_are_seeded_and_stratified(design):
    factors = {"speed": [0.001, 0.005], "preload": [100.0, 200.0],
               "direction": [(1.0, 0.0, 0.0), (0.0, 1.0, 0.0)]}
    a = draw_cases(design, factors, 8, seed=3)
    assert a == draw_cases(design, factors, 8, seed=3)
    assert a != draw_cases(design, factors, 8, seed=4)
    speeds = np.array([c["speed"] for c in a])
    assert np.all((speeds >= 0.001) & (speeds <= 0.005))
    # Latin hypercube and scrambled Sobol: one sample in each eighth of every factor's range
    assert sorted(np.floor((speeds - 0.001) / 0.0005).astype(int)) == list(range(8))
    assert sum(c["direction"] == (1.0, 0.0, 0.0) for c in a) == 4


def test_case_scenario_scales_turns_and_adds_rates():
    sc = load_scenario(CONFIGS / "paper_1mms.toml")
    d = np.array([0.0, 0.0, 1.0])
    case = case_scenario(sc, {"speed": 0.002, "direction": tuple(d), "ee_rate": 1e-4,
                              "target_rate": -1e-4, "friction": 0.6, "preload": 120.0})
    v0, v = np.array(sc.velocities), np.array(case.velocities)
    np.testing.assert_allclose(v[0], 0.002 * d, atol=1e-18)
    # the relative motions scale and turn with the approach: lengths and angles kept
    scale = 0.002 / np.linalg.norm(v0[0])
    np.testing.assert_allclose(np.linalg.norm(v[1] + 1e-4 * d), scale * np.linalg.norm(v0[1]))
    np.testing.assert_allclose(np.linalg.norm(v[2] - 1e-4 * d), scale * np.linalg.norm(v0[2]))
    assert case.friction.mu_d == 0.6 and case.friction.mu_s == 0.6
    assert case.contact.hold_sx == pytest.approx(120.0 / sc.contact.k_sx)


# -------------------------------------------------------------------------------------------
# bad input: one line, exit 2, nothing written
# -------------------------------------------------------------------------------------------
@pytest.mark.parametrize(("factors", "design", "extra", "fragment"), [
    ("colour = [1, 2]", "grid", "", "[factors] colour: unknown factor"),
    ("speed = [0.001, 0.002]", "lhs", "", "campaign.toml: samples: required key is missing"),
    ("speed = [0.001, 0.002, 0.003]", "sobol", "samples = 4",
     'speed: design = "sobol" takes [low, high]'),
    ("speed = [0.003, 0.001]", "lhs", "samples = 4", "speed: low 0.003 must be below high"),
    ("speed = [-0.001]", "grid", "", "[factors] speed[0]: must be > 0 and <= 0.05 m/s"),
    ("direction = [[0, 0, 0]]", "grid", "", "direction: a direction must be a finite, non-zero"),
    ("speed = [0.001, 0.001]", "grid", "", "[factors] speed: repeats a value"),
    ("", "grid", "", "[factors]: give at least one factor"),
    ("speed = [0.001]", "mesh", "", "design: must be one of grid, lhs, sobol"),
])
def test_bad_campaign_files_are_one_line(tmp_path, run_cli, factors, design, extra, fragment):
    toml = write_campaign(tmp_path, factors, design, extra)
    res = run_cli("campaign", "generate", toml, "--out", tmp_path / "out")
    assert_user_error(res, fragment)
    assert not (tmp_path / "out").exists()


def test_bad_options_and_folders_are_one_line(tmp_path, run_cli):
    toml = write_campaign(tmp_path, "speed = [0.001]")
    out = tmp_path / "out"
    assert_user_error(run_cli("campaign", "generate", toml, "--out", out, "--workers", "0"),
                      "--workers: must be >= 1")
    assert_user_error(run_cli("campaign", "generate", toml, "--out", out, "--workers", "1",
                              "--scheduler", "tcp://127.0.0.1:1"), "--workers and --scheduler")
    assert not out.exists()
    other = tmp_path / "other"
    other.mkdir()
    (other / "notes.txt").write_text("mine")
    assert_user_error(run_cli("campaign", "generate", toml, "--out", other),
                      "is not empty and holds no campaign.json")
    assert sorted(p.name for p in other.iterdir()) == ["notes.txt"]
    missing = tmp_path / "missing.toml"
    missing.write_text('scenario = "nowhere.toml"\ndesign = "grid"\nduration = 0.01\n'
                       "[factors]\nspeed = [0.001]\n")
    assert_user_error(run_cli("campaign", "generate", missing, "--out", out),
                      "missing.toml: scenario: no such file")


def test_a_folder_of_another_design_is_refused(two_runs, run_cli, tmp_path):
    _, root, _ = two_runs
    toml = write_campaign(tmp_path, "speed = [0.002]")
    assert_user_error(run_cli("campaign", "generate", toml, "--out", root / "w1"),
                      "holds another campaign")


def test_shipped_envelope_campaign_is_the_16_case_design():
    c = load_campaign(CONFIGS / "campaign_envelope.toml")
    assert len(c.cases) == 16
    assert sorted({x["speed"] for x in c.cases}) == [0.0005, 0.001, 0.003, 0.005]
    assert len({x["direction"] for x in c.cases}) == 2
    assert sorted({x["preload"] for x in c.cases}) == [120.0, 180.0]


# -------------------------------------------------------------------------------------------
# campaign validate
# -------------------------------------------------------------------------------------------
JOINT = CONFIGS / "calibrated_extended_joint.toml"


def test_validate_scores_every_case_as_berth_validate_does(two_runs, run_cli, tmp_path):
    """Per case and source, the figures are those of ``berth validate`` on that trace."""
    from berthcli.fit.scores import score
    from berthcli.report.validation_json import scores_json
    from berthcli.validate import extended_model

    _, root, _ = two_runs
    res = run_cli("campaign", "validate", root / "w1", "--params", JOINT, "--json",
                  "--out", tmp_path / "report")
    assert res.code == 0, res.err
    out = json.loads(res.out)
    assert [c["case"] for c in out["cases"]] == ["case_000", "case_001"]
    case = out["cases"][1]
    assert case["factors"]["speed"] == 0.004
    key = next(iter(out["models"]))
    got = case["models"][key]
    assert set(got) == {"trace", "model"}
    # recompute one: the free-running extended model on case_001's trace
    from berthcli.io.param_files import load_params

    pf = load_params(JOINT)
    sc = case_scenario(load_scenario(CONFIGS / "paper_3mms.toml"), {"speed": 0.004,
                                                                     "preload": 130.0})
    tr = read_trace(root / "w1" / "case_001.csv")
    run = extended_model(sc.with_params(pf), pf).simulate(tr, "kernel", "model")
    want = scores_json(score(tr, run.trace))
    assert got["model"]["window"]["mean_r2_displacement"] == pytest.approx(
        want["mean_r2_displacement"], rel=1e-12)
    worst = got["model"]["window"]["worst_deformation"]
    assert worst["channel"] == want["worst_deformation"]["channel"]
    assert worst["nrmse"] == pytest.approx(want["worst_deformation"]["nrmse"], rel=1e-12)
    files = sorted(p.name for p in (tmp_path / "report").iterdir())
    assert {"README.md", "report.html", "summary.json"} <= set(files)
    assert sum(f.startswith("heatmap_") for f in files) == 2
    readme = (tmp_path / "report" / "README.md").read_text()
    assert "case_001" in readme and "lowest absolute R²" in readme


def test_validate_report_is_deterministic(two_runs, tmp_path):
    from berthcli import api
    from berthcli.report.envelope import write_report

    _, root, _ = two_runs
    env = api.campaign_validate(root / "w1", params=JOINT)
    write_report(env, tmp_path / "a")
    write_report(api.campaign_validate(root / "w2", params=JOINT), tmp_path / "b")
    for name in ("README.md", "summary.json"):  # the campaign folders' names aside
        a = (tmp_path / "a" / name).read_text().replace(str(root / "w1"), "CAMPAIGN")
        assert a == (tmp_path / "b" / name).read_text().replace(str(root / "w2"), "CAMPAIGN")
    for png in (tmp_path / "a").glob("*.png"):
        assert png.read_bytes() == (tmp_path / "b" / png.name).read_bytes()


def test_validate_bad_folder_is_one_line(tmp_path, run_cli):
    assert_user_error(run_cli("campaign", "validate", tmp_path), "no campaign.json")
    assert_user_error(run_cli("campaign", "validate", tmp_path / "nope"), "is not a folder")


def test_a_moved_campaign_names_its_scenario_and_takes_another(two_runs, run_cli, tmp_path):
    """A folder generated in another checkout records a scenario path that is gone here."""
    _, root, _ = two_runs
    moved = tmp_path / "moved"
    shutil.copytree(root / "w1", moved)
    record = json.loads((moved / "campaign.json").read_text())
    scenario, record["scenario"] = record["scenario"], "/elsewhere/configs/paper_3mms.toml"
    (moved / "campaign.json").write_text(json.dumps(record))
    assert_user_error(run_cli("campaign", "validate", moved, "--params", JOINT),
                      "campaign.json: scenario: no such file: /elsewhere/configs/paper_3mms.toml "
                      "(the folder was generated elsewhere? give --scenario with the scenario it "
                      f"was generated from, sha256 {record['scenario_sha256'][:12]}")
    res = run_cli("campaign", "validate", moved, "--params", JOINT, "--scenario", scenario,
                  "--json")
    assert res.code == 0, res.err


# -------------------------------------------------------------------------------------------
# calibrate --campaign
# -------------------------------------------------------------------------------------------
def test_calibrate_on_training_cases_scores_the_held_out_ones(two_runs, run_cli, tmp_path):
    """The held-out scores are those of ``campaign validate`` with the written parameters."""
    _, root, _ = two_runs
    out = tmp_path / "fit.toml"
    res = run_cli("calibrate", "--campaign", root / "w1", "--train", "case_000", "--model",
                  "extended", "--params", JOINT, "--particles", "4", "--iterations", "2",
                  "--no-polish", "--out", out, "--json")
    assert res.code == 0, res.err
    camp = json.loads(res.out)["campaign"]
    assert camp["train"] == ["case_000"] and camp["holdout"] == ["case_001"]
    held = camp["holdout_scores"][0]
    assert held["case"] == "case_001"
    check = json.loads(run_cli("campaign", "validate", root / "w1", "--params", out,
                               "--json").out)
    again = check["cases"][1]["models"]
    (key, got), = held["models"].items()
    for source in ("trace", "model"):
        assert got[source]["window"]["mean_r2_displacement"] == pytest.approx(
            again[key][source]["window"]["mean_r2_displacement"], rel=1e-9)


def test_training_fraction_is_seeded_and_leaves_a_case_out(two_runs):
    from berthcli.campaign.envelope import training_split

    _, root, _ = two_runs
    train, held = training_split(root / "w1", "0.9", 5)
    assert len(train) == 1 and len(held) == 1 and set(train + held) == {"case_000", "case_001"}
    assert training_split(root / "w1", "0.9", 5) == (train, held)


@pytest.mark.parametrize(("args", "fragment"), [
    (["--train", "case_009"], "--train: 'case_009': not a finished case"),
    (["--train", "1.5"], "--train: a fraction must lie strictly between 0 and 1"),
    ([], "--campaign: needs --train FRACTION|LIST"),
])
def test_calibrate_campaign_bad_options(two_runs, run_cli, args, fragment):
    _, root, _ = two_runs
    assert_user_error(run_cli("calibrate", "--campaign", root / "w1", *args), fragment)


def test_train_needs_a_campaign(run_cli):
    assert_user_error(run_cli("calibrate", "--train", "0.5"), "--train: only with --campaign")


def test_an_existing_scheduler_gives_the_same_traces(two_runs, tmp_path, run_cli, monkeypatch):
    """--scheduler ADDRESS and DASK_SCHEDULER_ADDRESS run on a cluster berth did not start."""
    from distributed import LocalCluster

    toml, root, _ = two_runs
    with LocalCluster(n_workers=1, threads_per_worker=1, processes=True,
                      dashboard_address=None) as cluster:
        res = run_cli("campaign", "generate", toml, "--out", tmp_path / "s", "--scheduler",
                      cluster.scheduler_address, "--json")
        assert res.code == 0, res.err
        assert json.loads(res.out)["cluster"] == {"cluster": "scheduler",
                                                  "address": cluster.scheduler_address}
        monkeypatch.setenv("DASK_SCHEDULER_ADDRESS", cluster.scheduler_address)
        res = run_cli("campaign", "generate", toml, "--out", tmp_path / "e", "--json")
        assert json.loads(res.out)["cluster"]["cluster"] == "scheduler"
    want = [r["sha256"] for r in manifest(root / "w1")]
    assert [r["sha256"] for r in manifest(tmp_path / "s")] == want
    assert [r["sha256"] for r in manifest(tmp_path / "e")] == want


def test_an_unreachable_scheduler_is_one_line(tmp_path, run_cli):
    toml = write_campaign(tmp_path, "speed = [0.001]")
    res = run_cli("campaign", "generate", toml, "--out", tmp_path / "o", "--scheduler",
                  "tcp://127.0.0.1:9")
    assert_user_error(res, "--scheduler: cannot connect to tcp://127.0.0.1:9")
    assert not (tmp_path / "o").exists()


def test_help_imports_neither_dask_nor_numpy():
    """berth --help stays instant: dask (and the numerics) are imported by the commands."""
    import subprocess
    import sys

    code = ("import sys\nfrom berthcli.cli import main\ntry:\n    main(['campaign', '--help'])\n"
            "except SystemExit:\n    pass\n"
            "print(sorted(m for m in ('dask', 'distributed', 'numpy', 'mujoco') "
            "if m in sys.modules))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip().splitlines()[-1] == "[]"


def test_validate_holds_every_case_to_the_scenarios_masses(two_runs, run_cli, tmp_path):
    """The cases' traces met the scenario (each case's factors applied) unchecked: a scenario
    whose target and ee are not the traces' is refused in one line naming the case's trace.
    Over 5 ms the bodies' velocities barely change, so the total momentum hardly drifts; the
    target's force balance is 1/10 and names the target's mass that fits."""
    _, root, _ = two_runs
    text = (CONFIGS / "paper_3mms.toml").read_text().split("[geometry]")[0]
    wrong = tmp_path / "wrong_mass.toml"
    wrong.write_text(text.replace("target = 500.0", "target = 5000.0")
                     .replace("ee = 14.0", "ee = 50.0")
                     .replace('trace = "../', f'trace = "{CONFIGS.parent}/')
                     .replace('params = "', 'params = "../configs/'))
    res = run_cli("campaign", "validate", root / "w1", "--params",
                  CONFIGS / "calibrated_3mms.toml", "--scenario", wrong, "--out",
                  tmp_path / "report")
    assert_user_error(res, f"{root / 'w1' / 'case_000.csv'}: fn_sx − fn_dx is 1/10 of the "
                      f"target's rate of change of momentum (5000 kg of {wrong} × d target_vx/dt; "
                      "fit R² 1.0000): is the target 500 kg, or are the forces in another unit?")
    assert not (tmp_path / "report").exists()


def test_two_local_clusters_at_once_say_nothing():
    """Two berth campaigns on one machine: the second local cluster's HTTP server found port
    8787 taken and distributed warned on stderr ("Port 8787 is already in use")."""
    import warnings

    from berthcli.campaign.engine import client

    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        with client(workers=1), client(workers=1):
            pass
    assert [str(w.message) for w in caught if "Port" in str(w.message)] == []
