"""``berth import`` onto an N-body trace (docs/formats.md, "Traces of N bodies and G grasps"):
a map's ``[layout]`` and its columns, units per column, the layout in the written sidecar, bad
layout tables named by file and key. The source is a synthetic, physics-free table (straight
lines whose rates are their slopes): an I/O test of the mapping and the units."""

from __future__ import annotations

import json
import re
from pathlib import Path

import numpy as np
import pytest
from conftest import ROOT, assert_user_error

from berthcli.io.import_map import load_map
from berthcli.io.traces import meta_path, read_trace

MAP = ROOT / "configs" / "maps" / "coop_example.toml"
N, DT = 201, 0.005
SOURCE = {"servicer_a": "ServicerA", "servicer_b": "ServicerB", "target": "Target",
          "ee_a": "GripperA", "ee_b": "GripperB"}
# source unit of each kind of column: the map's [units] and its own per-column units
SCALE = {"pos": 1e-3, "vel": 1e-3, "fn": 1.0, "pen": 1e-6, "pen_rate": 1e-6, "t": 1.0}


def source_columns() -> dict[str, tuple[str, str, np.ndarray]]:
    """canonical -> (source name, kind, SI values)."""
    t = np.arange(N) * DT
    cols: dict[str, tuple[str, str, np.ndarray]] = {"t": ("Time", "t", t)}
    for i, (body, name) in enumerate(SOURCE.items()):
        for j, axis in enumerate("xyz"):
            v = 1e-3 * (i + 1) * (j - 1.5)
            cols[f"{body}_{axis}"] = (f"{name}.Pos.{axis.upper()}", "pos", 0.1 * i + j + v * t)
            cols[f"{body}_v{axis}"] = (f"{name}.Vel.{axis.upper()}", "vel", np.full(N, v))
    for g, rate in (("a", 2e-5), ("b", 4e-4)):
        for k, clamp in enumerate(("sx", "dx")):
            pen = -2e-4 + rate * (1 + 0.1 * k) * t
            cols[f"fn_{g}_{clamp}"] = (f"Grasp{g.upper()}.Fn.{clamp.upper()}", "fn",
                                       np.where(pen > 0, 3e7 * pen, 0.0) + (100.0 if g == "a"
                                                                            else 0.0))
            cols[f"pen_{g}_{clamp}"] = (f"Grasp{g.upper()}.Pen.{clamp.upper()}", "pen", pen)
            cols[f"pen_rate_{g}_{clamp}"] = (f"Grasp{g.upper()}.PenRate.{clamp.upper()}",
                                             "pen_rate", np.full(N, rate * (1 + 0.1 * k)))
    return cols


def write_source(path: Path, drop: tuple[str, ...] = ()) -> dict[str, np.ndarray]:
    """The tab-separated export in the map's units, an extra column at the front; returns the
    SI values per canonical column."""
    cols = {c: v for c, v in source_columns().items() if c not in drop}
    names = ["Step", *(name for name, _, _ in cols.values())]
    table = np.column_stack([np.arange(N), *(v / SCALE[kind] for _, kind, v in cols.values())])
    with path.open("w") as fh:
        fh.write("\t".join(names) + "\n")
        np.savetxt(fh, table, delimiter="\t", fmt="%.17g")
    return {c: v for c, (_, _, v) in cols.items()}


def test_an_n_body_export_is_mapped_onto_its_layout(run_cli, tmp_path):
    src, out = tmp_path / "coop.tab", tmp_path / "coop.csv"
    si = write_source(src)
    result = run_cli("import", src, "--map", MAP, "--out", out)
    assert result.code == 0, result.err
    trace = read_trace(out)
    layout = load_map(MAP).layout
    assert trace.layout == layout and layout.describe() == "5 bodies and 2 grasps with a " \
                                                           "capture time"
    assert layout.grasps[1].capture == 0.5
    assert out.read_text().splitlines()[0].split(",") == list(layout.columns)
    for c, v in si.items():
        np.testing.assert_allclose(trace.data[c], v, rtol=1e-12, atol=1e-15, err_msg=c)
    meta = json.loads(meta_path(out).read_text())
    assert meta["layout"] == layout.to_meta()
    assert meta["mapping"]["pen_b_dx"] == {"column": "GraspB.Pen.DX", "unit": "um",
                                           "unit_from": "map [columns.pen_b_dx] unit"}
    assert meta["mapping"]["ee_b_vz"] == {"column": "GripperB.Vel.Z", "unit": "mm/s",
                                          "unit_from": "map [units] velocity"}
    assert meta["source_units"]["pen_rate_a_sx"] == "um/s"
    assert meta["units"]["pen_rate_a_sx"] == "m/s" and meta["units"]["fn_b_dx"] == "N"
    assert meta["derived"] == {} and "rates against positions (19 pairs judged)" in \
        meta["import_checks"]


def test_a_missing_penetration_rate_of_a_grasp_is_derived(run_cli, tmp_path):
    src, out = tmp_path / "coop.tab", tmp_path / "coop.csv"
    si = write_source(src, drop=("pen_rate_b_sx", "pen_rate_b_dx"))
    text = MAP.read_text()
    text = re.sub(r"(?m)^pen_rate_b_.*\n", "", text)
    own = tmp_path / "map.toml"
    own.write_text(text)
    result = run_cli("import", src, "--map", own, "--out", out)
    assert result.code == 0, result.err
    trace = read_trace(out)
    meta = json.loads(meta_path(out).read_text())
    assert sorted(meta["derived"]) == ["pen_rate_b_dx", "pen_rate_b_sx"]
    assert meta["derived"]["pen_rate_b_sx"]["from"] == "pen_b_sx"
    np.testing.assert_allclose(trace.data["pen_rate_b_sx"], 4e-4, rtol=1e-6)
    np.testing.assert_allclose(trace.data["pen_rate_a_dx"], si["pen_rate_a_dx"], rtol=1e-12)


def test_a_canonical_n_body_trace_re_imports_with_its_own_layout(run_cli, tmp_path):
    src, first, again = tmp_path / "coop.tab", tmp_path / "coop.csv", tmp_path / "again.csv"
    write_source(src)
    assert run_cli("import", src, "--map", MAP, "--out", first).code == 0
    result = run_cli("import", first, "--out", again)
    assert result.code == 0, result.err
    assert read_trace(again).layout == read_trace(first).layout
    assert again.read_bytes() == first.read_bytes()


BODIES = "(servicer_a, servicer_b, target, ee_a, ee_b)"


@pytest.mark.parametrize(("old", "new", "message"), [
    ('{ name = "b", ee = "ee_b"', '{ name = "b", ee = "ee_c"',
     f"[layout] grasps[1].ee: 'ee_c' is not one of the bodies {BODIES}"),
    ('bodies = ["servicer_a", ', 'bodies = ["servicer_a", "servicer_a", ',
     "[layout] bodies[1]: 'servicer_a' is listed twice (also bodies[0])"),
    ('{ name = "a", root = "servicer_a", tip = "ee_a" }',
     '{ name = "a", root = "servicer_a", tip = "servicer_a" }',
     "[layout] arms[0].tip: 'servicer_a' is the arm's root too; an arm joins two bodies"),
    ("capture = 0.5", 'capture = "soon"',
     "[layout] grasps[1].capture: must be a time in s (a finite number) or null, got text"),
    ('t = "Time"', 't = "Time"\nchaser_x = "Chaser.X"', "[columns] chaser_x: unknown key"),
    ('format = "csv"\n', 'layout = 3\nformat = "csv"\n', "layout: must be a table, got 3"),
])
def test_a_bad_layout_table_is_one_line_naming_map_and_key(run_cli, tmp_path, old, new, message):
    src, out, bad = tmp_path / "coop.tab", tmp_path / "coop.csv", tmp_path / "bad.toml"
    write_source(src)
    text = MAP.read_text()
    assert old in text
    if old.startswith("format"):  # a top-level key layout, the [layout] table renamed away
        text = text.replace("[layout]\n", "[spare]\n")
    bad.write_text(text.replace(old, new, 1))
    result = run_cli("import", src, "--map", bad, "--out", out)
    assert_user_error(result, f"{bad}: {message}")
    assert not out.exists() and not meta_path(out).exists()


def test_the_three_body_checks_are_refused_on_an_n_body_import(run_cli, tmp_path):
    src, out = tmp_path / "coop.tab", tmp_path / "coop.csv"
    write_source(src)
    result = run_cli("import", src, "--map", MAP, "--out", out, "--scenario",
                     ROOT / "configs" / "paper_1mms.toml")
    assert_user_error(result, f"{MAP}: [layout]: 5 bodies and 2 grasps with a capture time; the "
                              "checks of --scenario and --params hold the three-body layout "
                              "(chaser, target, ee); import without them")
    assert not out.exists()
