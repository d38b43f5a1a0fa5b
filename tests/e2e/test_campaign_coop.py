"""berth campaign on the cooperative reference (reference = "cooperative"): two servicers on one
target, the design's factors in each N-body trace, resume, failures, the composed LPM's envelope.

Designs of 2 cases of 50 ms (the 25 ms window and a short long window), so that the MuJoCo runs
stay about a second each.
"""

from __future__ import annotations

import csv
import json
import tomllib
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("mujoco", reason='MuJoCo is the optional extra "multibody"')
pytest.importorskip("distributed")

from conftest import assert_user_error  # noqa: E402

from berthcli.io.traces import read_trace  # noqa: E402

CONFIGS = Path(__file__).resolve().parents[2] / "configs"
COOP_B = CONFIGS / "coop_b.toml"  # B closes its jaws after t0
LPM, PARAMS = CONFIGS / "coop.toml", CONFIGS / "calibrated_coop.toml"
DURATION = 0.05  # s per case
DT = 1e-5  # s, the generator's integration step (a capture is rounded to it)
CAPTURE = 0.0123456  # s: B's capture of case_001, not on the step grid
FACTORS = (f"speed_a = [0.002]\nspeed_b = [0.0015]\ndirection_b = [[0.0, -2.0, 0.6]]\n"
           f"capture_b = [0.0, {CAPTURE}]\npreload = [130.0]\nfriction = [0.45]")


def write_campaign(folder: Path, factors: str = FACTORS, head: str = 'reference = "cooperative"',
                   scenario: Path = COOP_B, duration: float = DURATION, extra: str = "") -> Path:
    path = folder / "campaign.toml"
    path.write_text(f'{head}\nscenario = "{scenario}"\ndesign = "grid"\nduration = {duration}\n'
                    f"{extra}\n[factors]\n{factors}\n")
    return path


def manifest(folder: Path) -> list[dict[str, str]]:
    with (folder / "manifest.csv").open(newline="") as fh:
        return list(csv.DictReader(fh))


def unit(v) -> np.ndarray:
    return np.asarray(v, dtype=float) / np.linalg.norm(v)


@pytest.fixture(scope="module")
def campaign(tmp_path_factory):
    """A 2-case cooperative grid (B captured at t0, or 12.35 ms after), generated on 1 worker."""
    from berthcli import api

    root = tmp_path_factory.mktemp("coop_campaign")
    toml = write_campaign(root)
    run = api.campaign_generate(toml, root / "out", workers=1)
    return toml, root / "out", run


def test_the_manifest_has_one_row_per_case_with_its_factors(campaign):
    _, out, run = campaign
    rows = manifest(out)
    assert list(rows[0]) == ["case", "speed_a", "speed_b", "direction_b", "capture_b", "preload",
                             "friction", "status", "trace", "sha256", "wall_s", "error"]
    assert [(r["case"], r["status"], r["trace"]) for r in rows] == [
        ("case_000", "ok", "case_000.csv"), ("case_001", "ok", "case_001.csv")]
    assert [r["capture_b"] for r in rows] == ["0.0", repr(CAPTURE)]
    assert rows[0]["direction_b"] == " ".join(repr(float(x)) for x in unit([0.0, -2.0, 0.6]))
    from berthcli.io.traces import sha256_file

    assert [r["sha256"] for r in rows] == [sha256_file(out / r["trace"]) for r in rows]
    assert run.summary()["ran"] == ["case_000", "case_001"] and not run.failed
    record = json.loads((out / "campaign.json").read_text())
    assert record["reference"] == "cooperative"


def test_each_trace_shows_its_factors(campaign):
    """First sample, relative to the target (which moves as the scenario says): each servicer
    at its speed along its direction (A along the scenario's), its arm scaled (and turned) with
    it; A's clamps at the preload; B's capture in the layout at the integration step the jaws
    closed, its pads free before it; the friction coefficient MuJoCo ran with."""
    _, out, _ = campaign
    sc = tomllib.loads(COOP_B.read_text())
    a, b = sc["servicers"]["a"], sc["servicers"]["b"]
    u = np.asarray(sc["target"]["velocity"])
    for row, capture in zip(manifest(out), (0.0, CAPTURE), strict=True):
        tr = read_trace(out / row["trace"])
        v = {body: tr.body_velocities(body)[0] - u for body in tr.layout.bodies}
        np.testing.assert_allclose(v["target"], 0.0, rtol=0, atol=1e-15)
        scale_a = 0.002 / np.linalg.norm(np.subtract(a["velocity"], u))
        np.testing.assert_allclose(v["servicer_a"], scale_a * np.subtract(a["velocity"], u),
                                   rtol=0, atol=1e-15)
        np.testing.assert_allclose(v["ee_a"], scale_a * np.subtract(a["ee_velocity"], u),
                                   rtol=0, atol=1e-12)
        np.testing.assert_allclose(v["servicer_b"], 0.0015 * unit([0.0, -2.0, 0.6]), rtol=0,
                                   atol=1e-15)
        scale_b = 0.0015 / np.linalg.norm(np.subtract(b["velocity"], u))
        ee_b = scale_b * np.linalg.norm(np.subtract(b["ee_velocity"], u))
        assert np.linalg.norm(v["ee_b"]) == pytest.approx(ee_b, rel=1e-9)
        assert v["ee_b"][0] == pytest.approx(0.0, abs=1e-15)  # turned about x, the clamp normal
        np.testing.assert_allclose(tr.grasp_channels("a")["fn"][0], 130.0, rtol=0.01)
        grasps = {g.name: g.capture for g in tr.layout.grasps}
        assert grasps["a"] == 0.0
        assert grasps["b"] == round(capture / DT) * DT and abs(grasps["b"] - capture) <= DT / 2
        fn_b = tr.grasp_channels("b")["fn"]
        before = tr.t < grasps["b"] - 1e-9
        assert fn_b[before].max(initial=0.0) < 1e-3 * 130.0
        assert np.all(fn_b[tr.t > grasps["b"] + 2e-3] > 0)
        assert tr.meta["settings"]["grasps"]["b"]["clamps"]["sx"]["friction"][0] == 0.45
        assert tr.meta["campaign"] == {"case": row["case"], "factors": json.loads(
            (out / "campaign.json").read_text())["cases"][int(row["case"][-1])]["factors"]}


def test_each_trace_conserves_total_momentum(campaign):
    """Σ m v of the five bodies, from the trace's columns and the meta's masses, stays within
    the generator's tolerance (1e-6 relative) over every sample: no external force acts."""
    from berthcli.multibody.generate import MOMENTUM_TOL

    _, out, _ = campaign
    for row in manifest(out):
        tr = read_trace(out / row["trace"])
        p = sum(tr.meta["masses"][b] * tr.body_velocities(b) for b in tr.layout.bodies)
        drift = np.max(np.linalg.norm(p - p[0], axis=1)) / np.linalg.norm(p[0])
        assert drift < MOMENTUM_TOL
        assert tr.t[-1] - tr.t[0] == pytest.approx(DURATION)


def test_traces_are_byte_identical_on_two_workers(campaign, tmp_path):
    from berthcli import api

    toml, out, _ = campaign
    two = api.campaign_generate(toml, tmp_path / "w2", workers=2)
    assert two.summary()["cluster"] == {"cluster": "local", "workers": 2}
    assert [r["sha256"] for r in manifest(tmp_path / "w2")] == [r["sha256"] for r in
                                                                manifest(out)]


def test_an_edited_reference_in_the_record_is_refused(campaign, run_cli, tmp_path):
    """campaign.json without its reference reads as a single-reference campaign, whose
    factors are not the cooperative ones: refused in one line before anything is scored."""
    import shutil

    _, out, _ = campaign
    edited = tmp_path / "edited"
    shutil.copytree(out, edited)
    record = json.loads((edited / "campaign.json").read_text())
    del record["reference"]
    (edited / "campaign.json").write_text(json.dumps(record))
    assert_user_error(run_cli("campaign", "validate", edited, "--scenario", LPM),
                      "campaign.json: cases[0].factors.speed_a: unknown factor; known: speed")


def test_a_rerun_skips_finished_cases_and_redoes_a_damaged_one(campaign, run_cli):
    toml, out, _ = campaign
    res = run_cli("campaign", "generate", toml, "--out", out, "--workers", "1", "--json")
    assert res.code == 0, res.err
    assert json.loads(res.out)["skipped"] == ["case_000", "case_001"]
    before = manifest(out)
    (out / "case_000.csv").write_text("damaged\n")
    res = run_cli("campaign", "generate", toml, "--out", out, "--workers", "1", "--json")
    assert (json.loads(res.out)["ran"], json.loads(res.out)["skipped"]) == (["case_000"],
                                                                            ["case_001"])
    assert [r["sha256"] for r in manifest(out)] == [r["sha256"] for r in before]


def test_a_failed_case_is_recorded_and_the_others_go_on(tmp_path, run_cli):
    """B at 1 cm/s across its bar, captured at 40 ms: its pads do not stay loaded."""
    toml = write_campaign(tmp_path, "speed_b = [0.01]\ndirection_b = [[1.0, 0.0, 0.0]]\n"
                                    "capture_b = [0.0, 0.04]")
    res = run_cli("campaign", "generate", toml, "--out", tmp_path / "out", "--workers", "1",
                  "--json")
    assert res.code == 1
    assert "1 of 2 cases failed (case_001: grasp b: a pad lost contact" in res.err
    rows = manifest(tmp_path / "out")
    assert [r["status"] for r in rows] == ["ok", "failed"] and rows[1]["trace"] == ""
    assert not (tmp_path / "out" / "case_001.csv").exists()


@pytest.mark.parametrize(("head", "scenario", "factors", "extra", "fragments"), [
    ('reference = "coop"', COOP_B, "speed_a = [0.002]", "",
     ["reference: must be one of single, cooperative"]),
    ('reference = "cooperative"', COOP_B, "speed = [0.002]", "",
     ["[factors] speed: unknown factor of a cooperative campaign; known: speed_a, direction_a"]),
    ("", CONFIGS / "paper_3mms.toml", "speed_a = [0.002]", "",
     ["[factors] speed_a: unknown factor; known: speed, direction"]),
    ('reference = "cooperative"', CONFIGS / "paper_3mms.toml", "speed_a = [0.002]", "",
     ["scenario:", "is not a cooperative scenario (no [servicers] table)"]),
    ("", COOP_B, "preload = [130.0]", "",
     ["scenario:", 'is a cooperative scenario ([servicers]); a campaign on it needs reference = '
      '"cooperative"']),
    ('reference = "cooperative"', COOP_B, "capture_b = [0.0, 0.06]", "",
     ["factors: capture_b: 0.06 s is not before the end of each case's trace (duration = "
      "0.05 s)"]),
    ('reference = "cooperative"', COOP_B, "capture_b = [0.5]", "",
     ["[factors] capture_b[0]: must be >= 0 and < 0.5 s, got 0.5"]),
    ('reference = "cooperative"', COOP_B, "speed_b = [0.0]", "",
     ["[factors] speed_b[0]: must be > 0 and <= 0.05 m/s, got 0"]),
    ('reference = "cooperative"', COOP_B, "friction = [0.0]", "",
     ["[factors] friction[0]: must be > 0 and <= 2, got 0"]),
    ('reference = "cooperative"', COOP_B, "preload = [130.0]", '[multibody]\nmjcf = "foreign"',
     ['multibody: not for reference = "cooperative"']),
])
def test_a_bad_cooperative_campaign_is_one_line(tmp_path, run_cli, head, scenario, factors,
                                                extra, fragments):
    toml = write_campaign(tmp_path, factors, head=head, scenario=scenario, extra=extra)
    res = run_cli("campaign", "generate", toml, "--out", tmp_path / "out", "--workers", "1")
    assert_user_error(res, str(toml), *fragments)
    assert not (tmp_path / "out").exists()


def test_a_campaign_shorter_than_the_window_is_refused(tmp_path, run_cli):
    toml = write_campaign(tmp_path, "preload = [130.0]", duration=0.01)
    assert_user_error(run_cli("campaign", "generate", toml, "--out", tmp_path / "out"),
                      "duration: 0.01 s does not cover the scenario's window (0.025 s)")


# -------------------------------------------------------------------------------------------
# campaign validate: the composed LPM on every case
# -------------------------------------------------------------------------------------------
def test_validate_scores_every_case_as_validate_coop_does(campaign, run_cli, tmp_path):
    """Each case's 25 ms and long-window figures are those of ``berth validate --scenario`` (the
    composed LPM) on its trace, with the case's friction coefficient as the scenario's mu_d."""
    from berthcli import api

    _, out, _ = campaign
    res = run_cli("campaign", "validate", out, "--params", PARAMS, "--scenario", LPM, "--json")
    assert res.code == 0, res.err
    got = json.loads(res.out)
    assert [c["case"] for c in got["cases"]] == ["case_000", "case_001"]
    assert got["models"] == {"cooperative": "cooperative LPM (coop.toml, parameters "
                                            "calibrated_coop.toml)"}
    text = LPM.read_text()
    for key in ("trace", "params"):  # the copy's relative paths made absolute
        rel = tomllib.loads(text)[key]
        text = text.replace(f'"{rel}"', f'"{(LPM.parent / rel).resolve()}"')
    assert "mu_d = 0.3\n" in text
    scenario = tmp_path / "coop_mu.toml"
    scenario.write_text(text.replace("mu_d = 0.3\n", "mu_d = 0.45\n"))
    for case in got["cases"]:
        direct = api.validate_coop(scenario, [out / f"{case['case']}.csv"]).results
        windows = case["models"]["cooperative"]["trace"]["horizons"]
        assert list(windows) == ["0.025", "0.05"]
        for d, (h, w) in zip(direct, windows.items(), strict=True):
            assert w["mean_r2_position"] == d["mean_r2_position"], h
            assert w["worst_nrmse"] == d["worst_nrmse"], h
            assert w["window"] == pytest.approx([0.0, float(h)], abs=1e-12)


def test_validate_table_rows_are_the_cases_and_names_the_worst(campaign, run_cli, tmp_path):
    _, out, _ = campaign
    res = run_cli("campaign", "validate", out, "--params", PARAMS, "--scenario", LPM,
                  "--out", tmp_path / "report")
    assert res.code == 0, res.err
    table = [line for line in res.out.splitlines() if line.startswith("| case_")]
    assert [line.split("|")[1].strip() for line in table] == ["case_000", "case_001"]
    head = next(line for line in res.out.splitlines() if line.startswith("| case |"))
    assert "R² 25 ms" in head and "R² 50 ms" in head and "worst NRMSE" in head
    assert "(15 channels, each scored where it moves >= 1 µm)" in res.out
    assert "lowest absolute R²: **case_00" in res.out
    assert "largest deformation NRMSE: **case_00" in res.out
    with (tmp_path / "report" / "envelope_cooperative.csv").open(newline="") as fh:
        assert [r["case"] for r in csv.DictReader(fh)] == ["case_000", "case_001"]
    assert (tmp_path / "report" / "heatmap_cooperative_trace.png").is_file()


def test_validate_of_a_cooperative_campaign_needs_a_cooperative_lpm(campaign, run_cli):
    _, out, _ = campaign
    assert_user_error(run_cli("campaign", "validate", out, "--params", PARAMS),
                      "--scenario: a cooperative campaign is scored by the composed LPM")
    assert_user_error(run_cli("campaign", "validate", out, "--scenario",
                              CONFIGS / "paper_3mms.toml"),
                      "paper_3mms.toml is not a cooperative LPM scenario")
    assert_user_error(run_cli("campaign", "validate", out, "--scenario", LPM, "--params",
                              CONFIGS / "calibrated_1mms.toml"),
                      "calibrated_1mms.toml: [servicers]: required table is missing")
    assert_user_error(run_cli("calibrate", "--campaign", out, "--train", "case_000"),
                      "--campaign:", "is a cooperative campaign")


def test_a_single_reference_campaign_refuses_a_cooperative_lpm(tmp_path, run_cli):
    toml = write_campaign(tmp_path, "preload = [130.0]", head="",
                          scenario=CONFIGS / "paper_3mms.toml", duration=0.005)
    assert run_cli("campaign", "generate", toml, "--out", tmp_path / "out", "--workers",
                   "1").code == 0
    assert_user_error(run_cli("campaign", "validate", tmp_path / "out", "--scenario", LPM),
                      "--scenario:", "coop.toml is a cooperative LPM scenario, but",
                      "is a single-reference campaign")


def test_a_free_running_scenario_scores_and_labels_the_cases_free_running(campaign, run_cli,
                                                                          tmp_path):
    """[contact] penetration = "model": every case runs with the grasps' jaws, and the report
    says so (its figures validate's on the same trace with the case's mu_d)."""
    from berthcli import api

    _, out, _ = campaign
    text = LPM.read_text()
    for key in ("trace", "params"):
        rel = tomllib.loads(text)[key]
        text = text.replace(f'"{rel}"', f'"{(LPM.parent / rel).resolve()}"')
    scenario = tmp_path / "coop_free.toml"
    scenario.write_text(text.replace('penetration = "trace"', 'penetration = "model"'))
    res = run_cli("campaign", "validate", out, "--scenario", scenario, "--json")
    assert res.code == 0, res.err
    case = json.loads(res.out)["cases"][0]
    assert list(case["models"]["cooperative"]) == ["model"]
    mu = tmp_path / "coop_free_mu.toml"  # the case's friction coefficient, as the campaign's
    mu.write_text(scenario.read_text().replace("mu_d = 0.3\n", "mu_d = 0.45\n"))
    direct = api.validate_coop(mu, [out / f"{case['case']}.csv"]).results
    got = case["models"]["cooperative"]["model"]["horizons"]["0.025"]
    assert got["mean_r2_position"] == direct[0]["mean_r2_position"]
    res = run_cli("campaign", "validate", out, "--scenario", scenario)
    assert "- free-running: the jaws' own state" in res.out and "trace-driven" not in res.out
