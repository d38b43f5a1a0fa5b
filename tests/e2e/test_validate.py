"""berth validate: R², Table 7, the report folder and its atomic replacement, JSON, the whole
import -> fit-contact -> calibrate -> validate chain, and bad input (docs/validation.md)."""

from __future__ import annotations

import contextlib
import csv
import io
import json
import math
import shutil
from pathlib import Path

import numpy as np
import pytest
from conftest import assert_user_error

from berthcli.cli import main
from berthcli.fit.scores import score
from berthcli.integrate.solvers import SOLVERS
from berthcli.io.atomic import write_manifest
from berthcli.io.columns import COLUMNS, POSITION_COLUMNS, VELOCITY_COLUMNS
from berthcli.io.config import load_scenario
from berthcli.io.traces import Trace, read_trace, sha256_file
from berthcli.models.params import ParameterSet
from berthcli.report import tables as tab
from berthcli.report import validation as rep
from berthcli.report.validation_json import scores_json
from berthcli.validate import (
    PAPER_TABLE7_LABEL,
    Evaluation,
    Model,
    ModelResult,
    ModelRun,
    Validation,
)

ROOT = Path(__file__).resolve().parents[2]
SCENARIO = ROOT / "configs/paper_1mms.toml"
MB1 = ROOT / "reference_data/mb_1mms.csv"
MB3 = ROOT / "reference_data/mb_3mms.csv"
# the bundled scenario validates the paper model and the two extended-model calibrations it
# lists (params_extended), so the parameter tables come one per model
MODEL_KEYS = ("paper", "extended_mb_1mms", "extended_mb_1mms_mb_3mms",
              "extended_mb_1mms_long_mb_3mms_long")
REPORT_FILES = {
    "report.md", "report.html", "summary.json",
    *(f"{kind}_{body}.png" for kind in ("positions", "velocities")
      for body in ("chaser", "target", "ee")),
    "normal_forces.png", "deformation.png", "deformation_free.png",
    "residuals.png", "holdout_positions.png", "convergence.png",
    *(f"{name}.{ext}" for name in ("glance", "headline", "r2_positions", "r2_velocities",
                                   "r2_forces", "horizons", "deformation", "solvers")
      for ext in ("csv", "tex")),
    *(f"parameters_{key}.{ext}" for key in MODEL_KEYS for ext in ("csv", "tex")),
    ".berth-manifest.json",
}  # fmt: skip


def run_main(*args: object) -> tuple[int, str, str]:
    """The CLI in-process for module-scoped fixtures (run_cli needs the function-scoped capsys)."""
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        try:
            main([str(a) for a in args])
            code = 0
        except SystemExit as exc:
            code = exc.code if isinstance(exc.code, int) else 1
    return code, out.getvalue(), err.getvalue()


# --------------------------------------------------------------------------------------------
# R², by hand
# --------------------------------------------------------------------------------------------
def tiny_trace(**columns: list[float]) -> Trace:
    """A 4-sample canonical trace: the given columns, every other one constant zero."""
    n = 4
    data = {c: np.zeros(n) for c in COLUMNS}
    data["t"] = np.array([0.0, 1e-4, 2e-4, 3e-4])
    for name, values in columns.items():
        data[name] = np.array(values, dtype=float)
    return Trace(data)


REFERENCE = tiny_trace(chaser_x=[0, 1, 2, 3], chaser_y=[0, 1, 2, 3], chaser_vx=[5, 5, 5, 5],
                       fn_sx=[150, 151, 152, 153], fn_dx=[150, 150, 150, 150])
MODEL = tiny_trace(chaser_x=[0, 1, 2, 4], chaser_y=[0, 1, 2, 3], chaser_vx=[5, 5, 5, 6],
                   fn_sx=[150, 151, 152, 152], fn_dx=[150, 150, 151, 150])


def test_r2_against_a_hand_computed_case():
    # chaser_x: mean 1.5, TSS = 2.25 + 0.25 + 0.25 + 2.25 = 5, RSS = (4 - 3)^2 = 1 -> 0.8
    # chaser_y: exact -> 1.0; fn_sx: TSS = 5 (same values + 150), RSS = 1 -> 0.8
    s = score(REFERENCE, MODEL)
    assert s.positions[0] == pytest.approx(0.8, abs=1e-15)
    assert s.positions[1] == 1.0
    assert s.forces[0] == pytest.approx(0.8, abs=1e-12)
    # the mean r of displacements is over the defined channels only: (0.8 + 1.0) / 2
    assert s.mean_displacement == pytest.approx(0.9, abs=1e-15)
    assert s.samples == 4 and (s.t0, s.t1) == (0.0, 3e-4)


def test_zero_variance_channels_are_null_in_json_and_a_dash_in_tables():
    s = score(REFERENCE, MODEL)
    # chaser_vx, fn_dx and every all-zero channel have no variance in the reference
    assert math.isnan(s.velocities[0]) and math.isnan(s.forces[1])
    assert np.isnan(s.positions[2:]).all()
    j = scores_json(s)
    assert j["r2"]["chaser"] == {"x": pytest.approx(0.8), "y": 1.0, "z": None}
    assert j["r2_velocity"]["chaser"]["x"] is None
    assert j["r2_force"]["sx"] == pytest.approx(0.8) and j["r2_force"]["dx"] is None
    assert j["mean_r2_velocity"] is None
    json.dumps(j, allow_nan=False)  # valid JSON: no NaN anywhere

    v = fake_validation(REFERENCE, MODEL)
    table = rep.r2_table(v, "positions")
    md = table.markdown()
    assert "| paper (eq. 7) | in-sample trace | 0.8000 | 1.0000 | — |" in md
    assert md.splitlines()[4].endswith("| 0.9000 |")  # the mean over the defined channels
    rows = table.csv().splitlines()
    assert rows[1] == "paper (eq. 7),in-sample trace,0.8,1.0,,,,,,,,0.9"  # undefined: empty cell
    assert "---" in table.latex("tab:x")  # "—" in LaTeX
    assert "<td class=\"num\">—</td>" in table.html()
    forces = rep.force_table(v).markdown()
    assert "| paper (eq. 7) | trace-driven | in-sample trace | 0.8000 | — |" in forces


def fake_validation(reference: Trace, model: Trace) -> Validation:
    """A Validation of one hand-made model run, no timings."""
    run = ModelRun(model, "kernel", 0.0)
    m = Model("paper", "paper (eq. 7)", "test", ParameterSet(()), ("kernel",),
              lambda tr, s, pen: run)
    result = ModelResult(m, (Evaluation(0, "trace", run, score(reference, model), {}, run),), [])
    return Validation(load_scenario(SCENARIO), None, reference, (), "kernel", 1, [result],
                      (reference,))


def test_table_formats():
    t = tab.Table("x", "R² of x_y & 50 % — µm", [tab.Column("a"), tab.Column("b", tab.fixed(2),
                                                                           "r")],
                  [["p_1", -1.5], ["q", None]], ["note with `code`"])
    latex = t.latex("tab:x")
    for fragment in ("\\toprule", "\\midrule", "\\bottomrule", "$R^2$ of x\\_y \\& 50 \\% --- "
                     "$\\mu$m", "p\\_1 & $-$1.50", "q & ---"):
        assert fragment in latex, fragment
    assert t.csv().splitlines() == ["a,b", "p_1,-1.5", "q,"]
    assert "<code>code</code>" in t.html()


# --------------------------------------------------------------------------------------------
# one scenario, every solver, with a hold-out: Table 7, the report folder, JSON
# --------------------------------------------------------------------------------------------
def mean_position_r2(trace: Path, params: Path, folder: Path, *options: str) -> float:
    """Mean R² = 1 - RSS/TSS over the nine position channels of ``berth simulate`` with
    ``params`` along ``trace``, computed here from the two CSV files."""
    out = folder / f"{trace.stem}.csv"
    code, _, err = run_main("simulate", "--trace", trace, "--params", params, "--out", out,
                            *options)
    assert code == 0, err
    reference, model = read_trace(trace), read_trace(out)
    r2 = [1.0 - ((reference.data[c] - model.data[c]) ** 2).sum()
          / ((reference.data[c] - reference.data[c].mean()) ** 2).sum() for c in POSITION_COLUMNS]
    return float(np.mean(r2))


@pytest.fixture(scope="module")
def full_report(tmp_path_factory):
    folder = tmp_path_factory.mktemp("validate") / "report"
    code, out, err = run_main("validate", "--scenario", SCENARIO, "--holdout", MB3,
                              "--repeats", "1", "--report-dir", folder, "--json")
    assert code == 0, err
    return folder, json.loads(out)


def test_table7_has_every_solver_and_the_papers_column(full_report):
    folder, summary = full_report
    assert [s["name"] for s in summary["solvers"]] == list(SOLVERS)  # kernel included
    with (folder / "solvers.csv").open(newline="") as fh:
        rows = list(csv.reader(fh))
    header = rows[0]
    assert "paper (MATLAB, i7): wall [ms]" in header and "× faster than real time" in header
    table = [dict(zip(header, r, strict=True)) for r in rows[1:]]
    by_name = {r["solver"]: r for r in table if r["model"] == "paper (eq. 7)"}
    assert set(by_name) == set(SOLVERS)
    extended = [r for r in table if r["model"].startswith("extended")]
    assert extended and {r["solver"] for r in extended} == {"kernel"}
    # the paper's Table 7 as printed (simulation time, mean r), not the module's copy of it
    table7 = {"ode23": (0.0405, 0.6434), "ode23t": (0.0186, 0.6434), "ode23tb": (0.0520, 0.6434),
              "ode23s": (0.1990, 0.6434), "ode45": (0.0795, 0.6434), "ode15s": (0.0657, 0.6440),
              "ode113": (0.0785, 0.6434), "ode78": (0.1243, 0.6434)}
    for name, (wall, r) in table7.items():
        assert float(by_name[name]["paper (MATLAB, i7): wall [ms]"]) == pytest.approx(wall * 1e3)
        assert float(by_name[name]["paper (MATLAB, i7): mean r"]) == r
    assert by_name["kernel"]["paper (MATLAB, i7): wall [ms]"] == ""  # not in the paper
    md = (folder / "report.md").read_text()
    assert PAPER_TABLE7_LABEL in md
    for name in SOLVERS:
        assert f"| {name} |" in md
    for s in summary["solvers"]:
        assert s["repeats"] == 1 and s["wall_s_min"] <= s["wall_s_mean"] <= s["wall_s_max"]
        assert s["realtime_ratio"] == pytest.approx(s["wall_s_mean"] / s["sim_s"])
        assert s["sim_s"] == pytest.approx(0.025)
        assert s["mean_r2"] == pytest.approx(summary["mean_r2_displacement"], abs=1e-3)


def test_report_folder_has_every_file(full_report):
    folder, _ = full_report
    assert {p.name for p in folder.iterdir()} == REPORT_FILES
    for png in folder.glob("*.png"):
        assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    html = (folder / "report.html").read_text()
    assert html.count("data:image/png;base64,") == len(list(folder.glob("*.png")))
    assert 'src="http' not in html and ".png\"" not in html  # self-contained
    md = (folder / "report.md").read_text()
    for png in folder.glob("*.png"):
        assert f"]({png.name})" in md
    for tex in folder.glob("*.tex"):
        text = tex.read_text()
        assert "\\toprule" in text and "\\midrule" in text and "\\bottomrule" in text


def test_the_report_leads_with_a_short_table_and_its_figures_fill_the_page(full_report):
    """Issue 29: the first table is the recommended free-running stand-in against the paper's
    eq. (7) on every trace (2 rows per trace, not the headline's 8); every figure is >= 1200 px
    wide, as the page, and each position figure has a residual row under its panels."""
    from PIL import Image

    folder, _ = full_report
    md = (folder / "report.md").read_text()
    first = md.index("**At a glance")
    assert first < md.index("[Headline](#headline)") < md.index("**Headline")
    rows = [line for line in md[first:].split("\n\n")[1].splitlines()[2:]]
    traces = len(rows) // 2  # this report's: the reference and its hold-out
    assert traces == 2 and len(rows) == 2 * traces, rows
    assert all(r.startswith("| recommended: extended, 6×6 arm + grasp") for r in rows[:traces])
    assert all(r.startswith("| paper (eq. 7) | trace-driven |") for r in rows[traces:])
    for png in folder.glob("*.png"):
        with Image.open(png) as image:
            assert image.width >= 1200, (png.name, image.width)
    html = (folder / "report.html").read_text()
    assert '<th class="num" title="paper (MATLAB, i7): wall [ms]">paper [ms]</th>' in html


def test_extended_parameters_name_the_arm_site_the_scenario_uses(full_report):
    """The bundled scenarios put the arm at `arm_centre` ([geometry] arm_site): the extended
    parameters say so, not a generic (or another) site."""
    folder, _ = full_report
    with (folder / "parameters_extended_mb_1mms.csv").open(newline="") as fh:
        notes = {r["parameter"]: r["note"] for r in csv.DictReader(fh)}
    assert notes["K_t,x"] == ("extended arm translational stiffness x at the arm site "
                              "'arm_centre' of the multibody model")
    assert not any("wrist" in n or "action point" in n for n in notes.values())


def test_json_keys_and_summary_json(full_report, tmp_path_factory):
    folder, summary = full_report
    for key in ("r2", "r2_velocity", "r2_force", "mean_r2_displacement", "solvers", "holdout",
                "models", "versions", "seed", "tolerances", "inputs"):
        assert key in summary, key
    for key in ("name", "wall_s_mean", "sim_s", "realtime_ratio", "mean_r2"):
        assert key in summary["solvers"][0]
    assert set(summary["r2"]) == {"chaser", "target", "ee"}
    assert set(summary["r2"]["ee"]) == {"x", "y", "z"}
    assert set(summary["r2_force"]) == {"sx", "dx", "x_n"}
    holdout = summary["holdout"]
    assert holdout["trace"].endswith("mb_3mms.csv")
    assert {"r2", "r2_velocity", "mean_r2_displacement"} <= set(holdout)
    assert summary["models"][0]["label"] == "paper (eq. 7)"
    # the scores are those of the validated parameters, recomputed here from a simulated trace
    params = ROOT / summary["params"]
    for trace, scores in ((MB1, summary), (MB3, holdout)):
        assert scores["mean_r2_displacement"] == pytest.approx(
            mean_position_r2(trace, params, tmp_path_factory.mktemp("sim")), abs=1e-9)
    assert set(summary["versions"]) >= {"berth", "numpy", "scipy", "numba", "pyswarms", "python"}
    assert summary["seed"] == 2025  # the shipped calibration's
    assert summary["tolerances"] == {"rtol": 1e-6, "atol": 1e-10, "max_step": 2.5e-3}
    inputs = summary["inputs"]
    assert inputs["trace"]["sha256"] == sha256_file(MB1)
    assert inputs["holdout"]["sha256"] == sha256_file(MB3)
    assert inputs["scenario"]["sha256"] == sha256_file(SCENARIO)
    assert inputs["params"]["path"].endswith("calibrated_1mms.toml")
    on_disk = json.loads((folder / "summary.json").read_text())
    assert on_disk["r2"] == summary["r2"] and on_disk["inputs"] == inputs
    # the R² tables carry a row per model and trace, a column per channel
    rows = (folder / "r2_positions.csv").read_text().splitlines()
    assert rows[0] == ("model,trace,ch x,ch y,ch z,tg x,tg y,tg z,ee x,ee y,ee z,mean")
    assert [r.split(",")[:2] for r in rows[1:3]] == [["paper (eq. 7)", "in-sample mb_1mms"],
                                                     ["paper (eq. 7)", "hold-out mb_3mms"]]
    assert [m["label"] for m in summary["models"]][1:] == [
        "extended, fit on mb_1mms", "extended, fit on mb_1mms + mb_3mms",
        "extended, 6×6 arm + grasp, fit free-running on mb_1mms_long + mb_3mms_long"]
    # every model, both clamp force sources, every trace, with the long-trace horizons
    evaluations = summary["models"][1]["evaluations"]
    assert {(e["penetration"], e["kind"]) for e in evaluations} == {
        (p, k) for p in ("trace", "model") for k in ("in-sample", "hold-out")}
    ins = next(e for e in evaluations if e["kind"] == "in-sample" and e["penetration"] == "model")
    assert set(ins["horizons"]) == {"0.025", "0.1", "0.5"}
    assert ins["horizons"]["0.5"]["samples"] == 5001
    assert set(ins["deformation"]) == {f"{p} {a}" for p in ("arm deflection", "grasp motion")
                                       for a in "xyz"}
    assert ins["worst_deformation"]["channel"] in ins["deformation"]


# --------------------------------------------------------------------------------------------
# atomic replacement
# --------------------------------------------------------------------------------------------
def snapshot(folder: Path) -> dict[str, bytes]:
    return {p.name: p.read_bytes() for p in folder.iterdir()}


@pytest.mark.parametrize("failure", [RuntimeError, KeyboardInterrupt])
def test_a_run_that_fails_midway_leaves_the_previous_report_intact(
    run_cli, tmp_path, monkeypatch, failure
):
    folder = tmp_path / "rep"
    folder.mkdir()
    (folder / "report.md").write_text("the previous report")
    (folder / "positions_chaser.png").write_bytes(b"previous figure")
    write_manifest(folder)  # a report berth wrote
    before = snapshot(folder)

    from berthcli.report import figures

    def broken(*a, **k):
        raise failure("figure failed")

    monkeypatch.setattr(figures, "residuals", broken)  # after the position figures are written
    args = ("validate", "--scenario", SCENARIO, "--solvers", "kernel", "--repeats", "1",
            "--report-dir", folder)
    if failure is KeyboardInterrupt:
        assert run_cli(*args).code == 130
    else:
        with pytest.raises(RuntimeError, match="figure failed"):
            run_cli(*args)
    assert snapshot(folder) == before
    assert [p.name for p in tmp_path.iterdir()] == ["rep"]  # no temporary left beside it


# --------------------------------------------------------------------------------------------
# every bundled scenario, cross hold-out
# --------------------------------------------------------------------------------------------
def test_no_scenario_runs_every_bundled_one_with_the_cross_holdout(run_cli, tmp_path):
    root = tmp_path / "reports"
    (root / "paper_1mms").mkdir(parents=True)
    (root / "paper_1mms" / "report.md").write_text("a previous report's file")
    write_manifest(root / "paper_1mms")
    write_manifest(root)
    (root / "paper_1mms" / "mine.txt").write_text("a user's notes in a berth report folder")
    (root / "notes.txt").write_text("a user's notes beside the reports")
    r = run_cli("validate", "--solvers", "kernel", "--repeats", "1", "--report-dir", root,
                "--json")
    assert r.code == 0, r.err
    scenarios = json.loads(r.out)["scenarios"]
    assert set(scenarios) == {"paper_1mms", "paper_3mms"}
    assert scenarios["paper_1mms"]["holdout"]["trace"].endswith("mb_3mms.csv")
    assert scenarios["paper_3mms"]["holdout"]["trace"].endswith("mb_1mms.csv")
    for name in scenarios:  # and every model on the blind case, which no choice has seen
        for model in scenarios[name]["models"]:
            cross, blind = model["holdouts"]
            assert not cross["blind"] and blind["blind"]
            assert blind["trace"].endswith("mb_blind_2mms.csv")
    assert scenarios["paper_3mms"]["params"].endswith("calibrated_3mms.toml")
    # the cross hold-out scores the 1 mm/s parameters on the 3 mm/s trace and back
    for name, other in (("paper_1mms", MB3), ("paper_3mms", MB1)):
        assert scenarios[name]["holdout"]["mean_r2_displacement"] == pytest.approx(
            mean_position_r2(other, ROOT / scenarios[name]["params"], tmp_path), abs=1e-9)
    index = (root / "README.md").read_text()
    for name in scenarios:
        assert f"({name}/report.md)" in index
        assert (root / name / "report.md").is_file()
    assert "wrote" in r.err
    assert (root / "paper_1mms" / "report.md").read_text() != "a previous report's file"
    # what berth did not write is kept, inside its folders and beside them
    assert (root / "paper_1mms" / "mine.txt").read_text().startswith("a user's notes")
    assert (root / "notes.txt").read_text().startswith("a user's notes")
    assert sorted(p.name for p in root.iterdir()) == [
        ".berth-manifest.json", "README.md", "notes.txt", "paper_1mms", "paper_3mms"]


def test_default_report_folders():
    own = fake_validation(REFERENCE, MODEL)  # no path: taken as the scenario's own trace
    assert rep.report_target([own], None, every=False) == Path("results/paper_1mms")
    other = Trace(REFERENCE.data, {}, Path("elsewhere/my_run.csv"))
    v = fake_validation(other, MODEL)  # a TRACE never overwrites the scenario's report
    assert rep.report_target([v], None, every=False) == Path("results/my_run")
    assert rep.report_target([v], Path("x"), every=False) == Path("x")
    assert rep.report_target([own], None, every=True) == Path("results")
    # a name is never a path: a trace named "..csv" once wiped reports/
    dots = fake_validation(Trace(REFERENCE.data, {}, Path("elsewhere/..csv")), MODEL)
    assert rep.report_target([dots], None, every=False) == Path("results/report")


@pytest.mark.parametrize("where", ["other", ".", ".."])
def test_report_dir_refuses_a_folder_berth_did_not_write(run_cli, tmp_path, monkeypatch, where):
    """--report-dir once deleted everything in the folder (a notes.txt and a sub/ folder were
    gone), and crashed with a traceback on '.' and '..'."""
    work = tmp_path / "work"
    (work / "sub").mkdir(parents=True)
    (work / "notes.txt").write_text("mine")
    (work / "sub" / "data.csv").write_text("1,2")
    monkeypatch.chdir(work if where != "other" else tmp_path)
    target = "work" if where == "other" else where
    r = run_cli("validate", "--scenario", SCENARIO, "--solvers", "kernel", "--repeats", "1",
                "--report-dir", target)
    if where == "other":
        assert_user_error(r, "--report-dir", "not empty and was not written by berth")
    else:
        assert_user_error(r, "--report-dir", "is the current folder or holds it")
    assert (work / "notes.txt").read_text() == "mine"
    assert (work / "sub" / "data.csv").read_text() == "1,2"
    assert sorted(p.name for p in work.iterdir()) == ["notes.txt", "sub"]


# --------------------------------------------------------------------------------------------
# import -> fit-contact -> calibrate -> validate
# --------------------------------------------------------------------------------------------
TRUE_ARM = {"k": [6.0e4, 1.2e5, 4.0e4], "c": [3.0e3, 1.5e4, 8.0e3]}
SOURCE_NAMES = {c: c.replace("_", ".").upper() for c in COLUMNS}
SOURCE_NAMES["t"] = "Time"
SCALE = {"t": 1e3, "fn_sx": 1e-3, "fn_dx": 1e-3, "pen_sx": 1e6, "pen_dx": 1e6}  # ms, kN, um
SCALE |= dict.fromkeys(POSITION_COLUMNS, 1e3) | dict.fromkeys(VELOCITY_COLUMNS, 1e3)  # mm(/s)
SCALE |= {"pen_rate_sx": 1e3, "pen_rate_dx": 1e3}  # mm/s


def export_mm_kn(trace: Trace, path: Path) -> Path:
    """The trace as a multibody tool might export it: ';' separated, decimal comma, a preamble,
    ms / mm / mm/s / kN / um, its own column names; and the map that reads it back."""
    lines = ["exported by a test", "units: ms, mm, mm/s, kN, um",
             ";".join(SOURCE_NAMES[c] for c in COLUMNS)]
    table = np.column_stack([trace.data[c] * SCALE.get(c, 1.0) for c in COLUMNS])
    lines += [";".join(repr(float(v)).replace(".", ",") for v in row) for row in table]
    path.write_text("\n".join(lines) + "\n")
    columns = {c: SOURCE_NAMES[c] for c in COLUMNS}
    columns |= {c: {"column": SOURCE_NAMES[c], "unit": "um"} for c in ("pen_sx", "pen_dx")}
    mapping = ['format = "csv"', "[csv]", 'delimiter = ";"', 'decimal = ","', "header_row = 3",
               "[units]", 'time = "ms"', 'length = "mm"', 'velocity = "mm/s"', 'force = "kN"',
               "[columns]"]
    for c, v in columns.items():
        mapping.append(f'{c} = "{v}"' if isinstance(v, str)
                       else f'{c} = {{ column = "{v["column"]}", unit = "{v["unit"]}" }}')
    map_path = path.with_suffix(".map.toml")
    map_path.write_text("\n".join(mapping) + "\n")
    return map_path


def test_import_fit_contact_calibrate_validate_end_to_end(run_cli, tmp_path):
    from berthcli.io.traces import read_trace

    truth = tmp_path / "truth.toml"
    truth.write_text(
        f"[arm]\nk = {TRUE_ARM['k']}\nc = {TRUE_ARM['c']}\n"
        "[contact]\nk_sx = 3.3682e7\nc_sx = 2.0790\nk_dx = 3.126e7\nc_dx = 1.9297\n"
        "alpha = 6.17e-8\n"
    )
    sim = tmp_path / "lpm.csv"
    r = run_cli("simulate", "--solver", "rk4", "--trace", MB1, "--params", truth,
                "--t-end", "6.985", "--out", sim)
    assert r.code == 0, r.err
    source = tmp_path / "export.csv"
    mapping = export_mm_kn(read_trace(sim), source)

    imported = tmp_path / "imported.csv"
    r = run_cli("import", source, "--map", mapping, "--out", imported)
    assert r.code == 0, r.err
    np.testing.assert_allclose(read_trace(imported).positions(), read_trace(sim).positions(),
                               rtol=1e-12, atol=1e-15)

    contact = tmp_path / "params.toml"
    r = run_cli("fit-contact", imported, "--out", contact)
    assert r.code == 0, r.err
    r = run_cli("calibrate", imported, "--params", contact, "--particles", "20",
                "--iterations", "40", "--seed", "3", "--out", contact)
    assert r.code == 0, r.err

    folder = tmp_path / "report"
    r = run_cli("validate", imported, "--params", contact, "--solvers", "kernel,ode45",
                "--repeats", "1", "--report-dir", folder, "--json")
    assert r.code == 0, r.err
    summary = json.loads(r.out)
    assert summary["mean_r2_displacement"] > 0.999  # an LPM trace, recovered parameters
    assert [s["name"] for s in summary["solvers"]] == ["kernel", "ode45"]
    # eq. (7) keeps the target's x velocity constant: zero variance, R² undefined
    assert summary["r2_velocity"]["target"]["x"] is None
    assert summary["holdout"] is None
    assert summary["inputs"]["trace"]["sha256"] == sha256_file(imported)
    assert summary["inputs"]["params"]["sha256"] == sha256_file(contact)
    assert summary["calibration"]["seed"] == 3 and summary["seed"] == 3
    files = {p.name for p in folder.iterdir()}
    # one model (the --params file has no [extended]); convergence.png from calibrate
    one_model = {f for f in REPORT_FILES if not f.startswith("parameters_")}
    # no long version of this trace: no horizons, no deformation over 0.5 s
    no_long = {"deformation.png", "deformation_free.png", "horizons.csv", "horizons.tex",
               "deformation.csv", "deformation.tex"}
    assert files == (one_model - {"holdout_positions.png"} - no_long
                     | {"parameters.csv", "parameters.tex"})
    md = (folder / "report.md").read_text()
    velocity_rows = (folder / "r2_velocities.csv").read_text().splitlines()
    assert velocity_rows[0].split(",")[5] == "tg x" and velocity_rows[1].split(",")[5] == ""
    assert "imported.csv" in md and "params.toml" in md


# --------------------------------------------------------------------------------------------
# bad input
# --------------------------------------------------------------------------------------------
@pytest.mark.parametrize(
    ("args", "fragments"),
    [
        (["missing.csv"], ["missing.csv", "file not found"]),
        (["--solvers", "ode23t,ode99"], ["--solvers", "ode99"]),
        (["--solvers", ""], ["--solvers"]),
        (["--repeats", "0"], ["--repeats"]),
        (["--repeats", "many"], ["--repeats"]),
        (["--holdout", "nope.csv"], ["nope.csv", "file not found"]),
        (["--params", "nope.toml"], ["nope.toml", "file not found"]),
        (["--window", "1:2"], ["--window", "outside the data"]),
    ],
)
def test_bad_input_is_one_line_exit_2_and_no_report(run_cli, tmp_path, args, fragments):
    folder = tmp_path / "rep"
    r = run_cli("validate", *args, "--report-dir", folder)
    assert_user_error(r, *fragments)
    assert not folder.exists()
    assert list(tmp_path.iterdir()) == []


def test_a_folder_given_as_trace_points_at_out(run_cli, tmp_path):
    r = run_cli("validate", tmp_path, "--report")
    assert_user_error(r, str(tmp_path), "--out DIR")


def test_a_missing_convergence_history_is_a_warning_not_an_error(run_cli, tmp_path):
    params = tmp_path / "cal.toml"  # names calibrated_1mms.history.csv, which is not beside it
    params.write_text((ROOT / "configs/calibrated_1mms.toml").read_text())
    r = run_cli("validate", "--params", params, "--solvers", "kernel", "--repeats", "1",
                "--json")
    assert r.code == 0, r.err
    assert "warning" in r.err and "history" in r.err
    summary = json.loads(r.out)
    assert summary["inputs"]["history"] is None
    assert summary["params"].endswith("cal.toml") and summary["calibration"]["seed"] == 2025


def test_a_trace_is_validated_with_the_scenario_its_meta_names(run_cli, tmp_path):
    """`berth validate mb_3mms.csv` once used the 1 mm/s scenario's calibration silently and
    reported R² -1.36 instead of its own 0.388."""
    r = run_cli("validate", MB3, "--solvers", "kernel", "--repeats", "1", "--json")
    assert r.code == 0, r.err
    summary = json.loads(r.out)
    assert summary["scenario"] == "paper_3mms"
    assert summary["params"].endswith("calibrated_3mms.toml")
    assert summary["mean_r2_displacement"] == pytest.approx(0.3876, abs=5e-5)  # README
    assert "berth: scenario" in r.err and "configs/paper_3mms.toml" in r.err
    # a trace naming no scenario: the default one, and the output says what it used
    bare = tmp_path / "bare.csv"
    shutil.copy(MB3, bare)
    r = run_cli("validate", bare, "--solvers", "kernel", "--repeats", "1")
    assert r.code == 0, r.err
    # stderr says which scenario and why; the console output names the parameters
    assert "berth: scenario: the default configs/paper_1mms.toml" in r.err
    assert "since bare.csv names none" in r.err
    assert "parameters: `" in r.out and "calibrated_1mms.toml" in r.out


def test_validate_with_the_hold_source_scores_the_hold_run(run_cli, tmp_path):
    """`--penetration hold --json` once ended in an IndexError: only the trace and model
    sources were scored, and the model's own (hold) had no evaluation."""
    params = tmp_path / "arm.toml"  # an [arm] only: it records no clamp force source
    params.write_text('[arm]\nk = [1.0e5, 2.0e5, 0.0]\nc = [1.0e5, 0.0, 1.33e3]\n')
    r = run_cli("validate", "--params", params, "--penetration", "hold", "--solvers", "kernel",
                "--repeats", "1", "--json")
    assert r.code == 0, r.err
    paper = json.loads(r.out)["models"][0]
    assert paper["penetration"] == "hold"
    assert paper["mean_r2_displacement"] == pytest.approx(
        mean_position_r2(MB1, params, tmp_path, "--penetration", "hold"), abs=1e-9)
