"""``berth validate`` scores exactly what ``berth simulate`` runs, each horizon over exactly its
own span, and says which scenario and parameters a user's trace is scored with.

The scores here are recomputed independently of berth's metrics: R² = 1 − RSS/TSS of each
displacement channel (position minus its value at t0), from the CSV ``berth simulate`` writes.
"""

from __future__ import annotations

import csv
import json
import shutil
from pathlib import Path

import numpy as np
import pytest
from conftest import explicit_free_running

from berthcli.io.config import load_scenario

ROOT = Path(__file__).resolve().parents[2]
REF = ROOT / "reference_data"
POSITIONS = [f"{b}_{a}" for b in ("chaser", "target", "ee") for a in "xyz"]
VELOCITIES = [f"{b}_v{a}" for b in ("chaser", "target", "ee") for a in "xyz"]


def columns(path: Path) -> dict[str, np.ndarray]:
    with path.open() as fh:
        rows = list(csv.reader(fh))
    table = np.array(rows[1:], dtype=float)
    return {name: table[:, i] for i, name in enumerate(rows[0])}


def r2(ref: np.ndarray, lpm: np.ndarray) -> float:
    rss = float(np.sum((ref - lpm) ** 2))
    tss = float(np.sum((ref - ref.mean()) ** 2))
    return 1.0 - rss / tss if tss > 0.0 else float("nan")


def scores(reference: Path, simulated: Path, horizon: float | None = None) -> dict[str, float]:
    """R² per position channel (as displacements from t0) and velocity channel, over the first
    ``horizon`` seconds (to half a sample) or the whole trace."""
    ref, sim = columns(reference), columns(simulated)
    t = ref["t"]
    n = len(t) if horizon is None else int(np.searchsorted(t, t[0] + horizon + 0.5 * (t[1] - t[0])))
    out = {c: r2(ref[c][:n] - ref[c][0], sim[c][:n] - sim[c][0]) for c in POSITIONS}
    out |= {c: r2(ref[c][:n], sim[c][:n]) for c in VELOCITIES}
    return out


def defined_mean(values) -> float:
    values = [v for v in values if np.isfinite(v)]
    return float(np.mean(values))


def test_the_headline_scores_25_ms_over_25_ms_on_a_long_trace(run_cli, tmp_path, monkeypatch):
    """On a 0.5 s trace the headline's 25 ms column was the 0.5 s value (0.9583 for both);
    each horizon is scored over exactly its own span, as simulate's output recomputed gives."""
    monkeypatch.chdir(ROOT)
    trace, params = REF / "mb_1mms_long.csv", ROOT / "configs/calibrated_1mms.toml"
    r = run_cli("validate", trace, "--params", params, "--solvers", "kernel", "--repeats", "1",
                "--report", "--out", tmp_path / "rep")
    assert r.code == 0, r.err
    with (tmp_path / "rep/headline.csv").open() as fh:
        rows = list(csv.DictReader(fh))
    row = next(x for x in rows if x["model"] == "paper (eq. 7)"
               and x["clamp forces"] == "trace-driven")
    r = run_cli("simulate", "--params", params, "--trace", trace, "--out", tmp_path / "sim.csv")
    assert r.code == 0, r.err
    short = defined_mean(scores(trace, tmp_path / "sim.csv", 0.025)[c] for c in POSITIONS)
    whole = defined_mean(scores(trace, tmp_path / "sim.csv")[c] for c in POSITIONS)
    assert abs(short - whole) > 0.01  # the two horizons differ on this trace
    assert float(row["mean R² 25 ms"]) == pytest.approx(short, abs=1e-12)
    assert float(row["mean R² 0.5 s"]) == pytest.approx(whole, abs=1e-12)
    # a user's file has no <name>_long.csv: the report says what each horizon was scored on
    notes = (tmp_path / "rep/report.md").read_text()
    assert "<name>_long.csv" not in notes
    assert "every horizon is scored over exactly its own span" in notes


def explicit_scenario(folder: Path) -> Path:
    """configs/free_running.toml with the geometry written out as a user without an MJCF
    would (the values the MJCF gives), a diagonal arm, and the shipped paper and diagonal
    extended calibrations validated."""
    g = load_scenario(ROOT / "configs/free_running.toml").geometry
    assert g is not None and g.jaws is not None
    jaw = g.jaws[0]
    vec = lambda v: "[" + ", ".join(repr(float(x)) for x in v) + "]"  # noqa: E731
    jaws = "\n".join([
        "", "[geometry.jaws]",
        *(f"{key}_{clamp} = {vec(getattr(j, key))}"
          for j, clamp in zip(g.jaws, ("sx", "dx"), strict=True)
          for key in ("hinge", "axis", "pad", "com")),
        f"mass = {jaw.mass!r}", f"inertia = {jaw.inertia!r}", f"damping = {jaw.damping!r}",
        f"pad_radius = {jaw.pad_radius!r}", ""])
    return explicit_free_running(folder / "explicit.toml", jaws,
                                 f"{ROOT}/configs/calibrated_extended_1mms.toml")


@pytest.mark.parametrize("kind", ["bundled", "explicit geometry", "free-running"])
def test_validate_scores_what_simulate_runs(run_cli, tmp_path, monkeypatch, kind):
    """Every model and clamp force source of ``berth validate`` against ``berth simulate`` run
    with that model's parameter file, model and source: the scores agree to 1e-12 (the paper
    model's row once ran the extended model under a scenario whose model is extended: R² 0.7496
    against simulate's 0.9788)."""
    monkeypatch.chdir(tmp_path)
    scenario = {"bundled": ROOT / "configs/paper_1mms.toml",
                "free-running": ROOT / "configs/free_running.toml",
                "explicit geometry": explicit_scenario(tmp_path)}[kind]
    trace = tmp_path / "mb_1mms.csv"  # no long sibling here: 25 ms only
    shutil.copy(REF / "mb_1mms.csv", trace)
    shutil.copy(REF / "mb_1mms.meta.json", tmp_path / "mb_1mms.meta.json")
    r = run_cli("validate", trace, "--scenario", scenario, "--solvers", "kernel", "--repeats",
                "1", "--json")
    assert r.code == 0, r.err
    models = json.loads(r.out)["models"]
    assert {m["model"] for m in models} == {"paper", "extended"}
    checked = 0
    for m in models:
        for e in m["evaluations"]:
            out = tmp_path / f"{m['key']}_{e['penetration']}.csv"
            params = Path(m["params"]) if Path(m["params"]).is_absolute() else ROOT / m["params"]
            r = run_cli("simulate", "--scenario", scenario, "--params", params, "--model",
                        m["model"], "--penetration", e["penetration"], "--trace", trace,
                        "--solver", "kernel", "--out", out)
            assert r.code == 0, r.err
            mine = scores(trace, out)
            for c in POSITIONS:
                body, axis = c.split("_")
                assert e["r2"][body][axis] == pytest.approx(mine[c], abs=1e-12), (m["key"], c)
            for c in VELOCITIES:
                body, axis = c.split("_v")
                assert e["r2_velocity"][body][axis] == pytest.approx(mine[c], abs=1e-12)
            checked += 1
    assert checked == 2 * len(models)  # both sources for every model


def test_a_users_trace_names_its_scenario_title_and_sample(run_cli, tmp_path, monkeypatch):
    """``berth validate run.csv`` with no --scenario says which scenario it used and why, titles
    the report by the trace and its span (not the bundled case's "contact window 6.975–7.0 s"),
    and calls a trace in-sample only for the parameters whose record lists its sha256."""
    monkeypatch.chdir(tmp_path)
    src = columns(REF / "mb_blind_2mms_long.csv")
    run = tmp_path / "run.csv"
    with run.open("w") as fh:  # a copy of a multibody run without its provenance sidecar
        fh.write(",".join(src) + "\n")
        for i in range(len(src["t"])):
            fh.write(",".join(repr(float(src[c][i])) for c in src) + "\n")
    r = run_cli("validate", run, "--solvers", "kernel", "--repeats", "1", "--report", "--out",
                tmp_path / "rep")
    assert r.code == 0, r.err
    assert ("berth: scenario: the default configs/paper_1mms.toml, the bundled 1 mm/s case "
            "(masses, friction, settings), since run.csv names none; give --scenario S.toml for "
            "your model") in r.err
    report = (tmp_path / "rep/report.md").read_text()
    assert report.startswith("# Validation of the LPM: run\n")
    assert "6.975-7.0 s" not in report.split("\n## ")[0]
    with (tmp_path / "rep/headline.csv").open() as fh:
        kinds = {row["trace"] for row in csv.DictReader(fh)}
    assert kinds == {"hold-out run"}  # no shipped calibration was fitted on this trace
    r = run_cli("validate", REF / "mb_1mms.csv", "--solvers", "kernel", "--repeats", "1",
                "--json")
    assert r.code == 0, r.err
    got = {(m["key"], e["kind"]) for m in json.loads(r.out)["models"]
           for e in m["evaluations"]}
    # the joint and free-running calibrations list mb_1mms (or its long version) as well
    assert {k for _, k in got} == {"in-sample"}
