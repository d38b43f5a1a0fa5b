"""Traces of N bodies and G grasps (docs/formats.md): the layout's rules and their messages, the
columns it implies, N-body round trips, the three-body trace unchanged byte for byte, and the
one-line refusal of the commands that run the three-body LPM."""

from __future__ import annotations

import copy
import json
from pathlib import Path

import numpy as np
import pytest
from conftest import ROOT, assert_user_error

from berthcli.errors import BerthError
from berthcli.io import columns
from berthcli.io.layout import THREE_BODY, Arm, Grasp, Layout
from berthcli.io.traces import Trace, meta_path, read_trace

COOP = {
    "bodies": ["servicer_a", "servicer_b", "target", "ee_a", "ee_b"],
    "arms": [{"name": "a", "root": "servicer_a", "tip": "ee_a"},
             {"name": "b", "root": "servicer_b", "tip": "ee_b"}],
    "grasps": [{"name": "a", "ee": "ee_a", "target": "target"},
               {"name": "b", "ee": "ee_b", "target": "target", "capture": 0.25}],
}
FIVE = Layout.from_meta({"layout": COOP}, "coop.meta.json")


def coop_data(n: int = 40, seed: int = 3) -> dict[str, np.ndarray]:
    """Every column of FIVE with distinct values (physics-free: an I/O test)."""
    rng = np.random.default_rng(seed)
    data = {c: rng.normal(size=n) for c in FIVE.columns}
    data["t"] = np.arange(n) * 0.01
    return data


# --------------------------------------------------------------------------------------------
# the columns
# --------------------------------------------------------------------------------------------
def test_the_three_body_layout_is_todays_columns_in_todays_order():
    assert THREE_BODY.columns == columns.COLUMNS
    assert THREE_BODY.position_columns == columns.POSITION_COLUMNS
    assert THREE_BODY.velocity_columns == columns.VELOCITY_COLUMNS
    assert THREE_BODY.force_columns == columns.FORCE_COLUMNS
    assert THREE_BODY.pen_columns == columns.PEN_COLUMNS
    assert THREE_BODY.pen_rate_columns == columns.PEN_RATE_COLUMNS
    assert THREE_BODY.clamp_columns == columns.CLAMP_COLUMNS
    assert THREE_BODY.rate_columns == columns.RATE_COLUMNS
    assert list(THREE_BODY.units.items()) == list(columns.UNITS.items())
    assert THREE_BODY.bodies == columns.BODIES
    assert THREE_BODY.grasp_columns("") == {"fn": ("fn_sx", "fn_dx"), "pen": ("pen_sx", "pen_dx"),
                                            "pen_rate": ("pen_rate_sx", "pen_rate_dx")}


def test_an_n_body_layout_names_its_columns_in_the_written_order():
    assert FIVE.bodies == tuple(COOP["bodies"])
    assert FIVE.arms == (Arm("a", "servicer_a", "ee_a"), Arm("b", "servicer_b", "ee_b"))
    assert FIVE.grasps == (Grasp("a", "ee_a", "target"), Grasp("b", "ee_b", "target", 0.25))
    assert FIVE.columns[:4] == ("t", "servicer_a_x", "servicer_a_y", "servicer_a_z")
    assert FIVE.columns[13:19] == ("ee_b_x", "ee_b_y", "ee_b_z", "servicer_a_vx", "servicer_a_vy",
                                   "servicer_a_vz")
    assert FIVE.columns[31:] == ("fn_a_sx", "fn_a_dx", "pen_a_sx", "pen_a_dx", "pen_rate_a_sx",
                                 "pen_rate_a_dx", "fn_b_sx", "fn_b_dx", "pen_b_sx", "pen_b_dx",
                                 "pen_rate_b_sx", "pen_rate_b_dx")
    assert len(FIVE.columns) == 1 + 15 + 15 + 12
    assert FIVE.grasp_columns("b")["pen_rate"] == ("pen_rate_b_sx", "pen_rate_b_dx")
    assert FIVE.rate_columns[:3] == ("servicer_a_wx", "servicer_a_wy", "servicer_a_wz")
    units = FIVE.units
    assert (units["ee_b_vz"], units["fn_b_dx"], units["pen_a_sx"], units["pen_rate_b_sx"],
            units["target_wy"], units["t"]) == ("m/s", "N", "m", "m/s", "rad/s", "s")
    assert FIVE.describe() == "5 bodies and 2 grasps with a capture time"
    assert not FIVE.is_three_body


def test_to_meta_reads_back_for_every_layout():
    assert Layout.from_meta({"layout": FIVE.to_meta()}, "x") == FIVE
    assert FIVE.to_meta() == COOP
    assert Layout.from_meta({"layout": THREE_BODY.to_meta()}, "x") == THREE_BODY
    assert Layout.from_meta({}, "x") == THREE_BODY
    assert Layout.from_meta({"layout": None}, "x") == THREE_BODY


# --------------------------------------------------------------------------------------------
# every rule, its exact message
# --------------------------------------------------------------------------------------------
def changed(path: list, value) -> dict:
    layout = copy.deepcopy(COOP)
    node = layout
    for key in path[:-1]:
        node = node[key]
    if value is KeyError:
        del node[path[-1]]
    else:
        node[path[-1]] = value
    return layout


BODIES = "(servicer_a, servicer_b, target, ee_a, ee_b)"
RULES = [
    (["grasps", 1, "ee"], "ee_c", f"layout.grasps[1].ee: 'ee_c' is not one of the bodies {BODIES}"),
    (["arms", 0, "root"], "chaser", f"layout.arms[0].root: 'chaser' is not one of the bodies "
                                    f"{BODIES}"),
    (["arms", 1, "tip"], "servicer_b", "layout.arms[1].tip: 'servicer_b' is the arm's root too; "
                                       "an arm joins two bodies"),
    (["grasps", 0, "target"], "ee_a", "layout.grasps[0].target: 'ee_a' is the grasp's ee too; a "
                                      "grasp holds another body"),
    (["grasps", 0, "target"], "moon", f"layout.grasps[0].target: 'moon' is not one of the bodies "
                                      f"{BODIES}"),
    (["bodies", 2], "Target", "layout.bodies[2]: 'Target' is not a name ([a-z][a-z0-9_]*, at "
                              "most 32 characters)"),
    (["bodies", 2], "2nd", "layout.bodies[2]: '2nd' is not a name ([a-z][a-z0-9_]*, at most 32 "
                           "characters)"),
    (["bodies", 2], "t" * 33, f"layout.bodies[2]: {'t' * 33!r} is not a name ([a-z][a-z0-9_]*, "
                              "at most 32 characters)"),
    (["bodies", 2], "", "layout.bodies[2]: '' is not a name ([a-z][a-z0-9_]*, at most 32 "
                        "characters)"),
    (["bodies", 4], "ee_a", "layout.bodies[4]: 'ee_a' is listed twice (also bodies[3])"),
    (["arms", 1, "name"], "a", "layout.arms[1].name: 'a' is listed twice (also arms[0])"),
    (["grasps", 1, "name"], "a", "layout.grasps[1].name: 'a' is listed twice (also grasps[0])"),
    (["grasps", 1, "name"], "B", "layout.grasps[1].name: 'B' is not a name ([a-z][a-z0-9_]*, at "
                                 "most 32 characters)"),
    (["grasps", 1, "name"], "", "layout.grasps[1].name: '' is the name of the three-body "
                                "layout's arm and grasp only (bodies chaser, target, ee; arm "
                                "chaser to ee; grasp ee on target)"),
    (["bodies"], ["target"], "layout.bodies: needs at least 2 bodies, got 1"),
    (["grasps"], [], "layout.grasps: needs at least one grasp, got none"),
    (["grasps"], KeyError, "layout.grasps: required key is missing"),
    (["arms", 0, "tip"], KeyError, "layout.arms[0].tip: required key is missing"),
    (["grasps", 0, "jaws"], 2, "layout.grasps[0].jaws: unknown key (a grasp has name, ee, target, "
                               "capture)"),
    (["grasp"], [], "layout.grasp: unknown key (a layout has bodies, arms, grasps)"),
    (["bodies"], "target", "layout.bodies: must be an array, got text"),
    (["arms", 0], "a", "layout.arms[0]: must be an object, got text"),
    (["bodies", 0], 7, "layout.bodies[0]: must be text, got a number"),
    (["grasps", 1, "ee"], None, "layout.grasps[1].ee: must be text, got null"),
    (["grasps", 1, "capture"], "0.5", "layout.grasps[1].capture: must be a time in s (a finite "
                                      "number) or null, got text"),
    (["grasps", 1, "capture"], True, "layout.grasps[1].capture: must be a time in s (a finite "
                                     "number) or null, got true"),
    (["grasps", 1, "name"], "rate_a", "layout.grasps[1].name: its column pen_rate_a_sx is also a "
                                      "column of grasps[0].name; rename one"),
]


@pytest.mark.parametrize(("path", "value", "message"), RULES,
                         ids=[r[2].split(":")[0] + f"={r[1]!r}"[:30] for r in RULES])
def test_every_rule_is_refused_in_one_line_naming_file_and_key(path, value, message):
    with pytest.raises(BerthError) as err:
        Layout.from_meta({"layout": changed(path, value)}, "run.meta.json")
    assert str(err.value) == f"run.meta.json: {message}"


@pytest.mark.parametrize(("value", "message"), [
    ([], "layout: must be an object, got an array"),
    ({"bodies": ["chaser", "target", "ee"], "arms": [{"name": "", "root": "target", "tip": "ee"}],
      "grasps": [{"name": "", "ee": "ee", "target": "target"}]},
     "layout.arms[0].name: '' is the name of the three-body layout's arm and grasp only (bodies "
     "chaser, target, ee; arm chaser to ee; grasp ee on target)"),
])
def test_the_layout_itself_and_the_empty_name(value, message):
    with pytest.raises(BerthError) as err:
        Layout.from_meta({"layout": value}, "run.meta.json")
    assert str(err.value) == f"run.meta.json: {message}"


def test_a_capture_time_and_no_arms_are_allowed():
    layout = Layout.from_meta({"layout": changed(["arms"], [])}, "x")
    assert layout.arms == () and layout.grasps[1].capture == 0.25
    assert Layout.from_meta({"layout": changed(["grasps", 1, "capture"], None)}, "x").grasps[1] \
        == Grasp("b", "ee_b", "target")


# --------------------------------------------------------------------------------------------
# traces: round trips, byte identity, messages
# --------------------------------------------------------------------------------------------
def test_an_n_body_trace_round_trips_with_its_layout(tmp_path):
    data = coop_data()
    data |= {c: np.full(40, 0.5) for c in FIVE.body_rate_columns("target")}
    out = tmp_path / "coop.csv"
    Trace(data, {"notes": ["synthetic"]}, layout=FIVE).write(out)
    header = out.read_text().splitlines()[0].split(",")
    assert header == [*FIVE.columns, "target_wx", "target_wy", "target_wz"]
    meta = json.loads(meta_path(out).read_text())
    assert meta["layout"] == COOP and meta["columns"] == header
    assert meta["units"]["fn_b_sx"] == "N" and meta["units"]["target_wz"] == "rad/s"
    back = read_trace(out)
    assert back.layout == FIVE
    assert set(back.data) == set(header)
    for c in header:
        assert np.array_equal(back.data[c], data[c]), c
    assert back.body_positions("ee_b").shape == (40, 3)
    assert np.array_equal(back.body_positions("ee_b")[:, 2], data["ee_b_z"])
    assert np.array_equal(back.body_velocities("servicer_a")[:, 0], data["servicer_a_vx"])
    channels = back.grasp_channels("b")
    assert set(channels) == {"fn", "pen", "pen_rate"}
    assert np.array_equal(channels["pen_rate"], np.column_stack([data["pen_rate_b_sx"],
                                                                  data["pen_rate_b_dx"]]))
    assert back.positions().shape == (40, 15) and back.state_matrix().shape == (40, 30)
    assert np.array_equal(back.angular_velocities()[:, 6:9], np.full((40, 3), 0.5))
    again = tmp_path / "again.csv"
    back.write(again)
    assert again.read_bytes() == out.read_bytes()
    assert back.window(0.1, 0.2).layout == FIVE


def test_one_clamp_accessor_needs_one_grasp():
    trace = Trace(coop_data(), layout=FIVE)
    with pytest.raises(BerthError, match=r"^trace: 5 bodies and 2 grasps with a capture time: "
                                         r"the clamp channels are per grasp \(grasp_channels\)$"):
        trace.normal_forces()
    with pytest.raises(BerthError, match=r"^trace: no body 'chaser' in its layout \(bodies "
                                         r"servicer_a, servicer_b, target, ee_a, ee_b\)$"):
        trace.body_positions("chaser")
    with pytest.raises(BerthError, match=r"^no grasp 'c' in the layout \(grasps: 'a', 'b'\)$"):
        trace.grasp_channels("c")


@pytest.mark.parametrize("name", ["mb_1mms", "lpm_recovery", "foreign_a"])
def test_a_three_body_trace_reads_and_writes_as_before(tmp_path, name):
    src = ROOT / "reference_data" / f"{name}.csv"
    trace = read_trace(src)
    assert trace.layout == THREE_BODY and "layout" not in trace.meta
    out = tmp_path / f"{name}.csv"
    trace.write(out)
    assert out.read_bytes() == src.read_bytes()
    written = json.loads(meta_path(out).read_text())
    bundled = json.loads(meta_path(src).read_text())
    assert "layout" not in written
    assert {k: v for k, v in written.items() if k != "csv_sha256"} == \
        {k: v for k, v in bundled.items() if k != "csv_sha256"}
    assert np.array_equal(trace.positions(), trace.columns(columns.POSITION_COLUMNS))
    assert np.array_equal(trace.penetration_rates(), trace.columns(columns.PEN_RATE_COLUMNS))
    twice = tmp_path / "twice.csv"
    read_trace(out).write(twice)
    assert meta_path(twice).read_bytes() == meta_path(out).read_bytes()


def write_coop(tmp_path: Path, data: dict[str, np.ndarray] | None = None) -> Path:
    out = tmp_path / "coop.csv"
    Trace(coop_data() if data is None else data, layout=FIVE).write(out)
    return out


def drop_column(csv: Path, column: str) -> None:
    """Rewrite ``csv`` (and its sidecar's columns and checksum) without ``column``."""
    from berthcli.io.traces import sha256_file

    rows = [line.split(",") for line in csv.read_text().splitlines()]
    j = rows[0].index(column)
    csv.write_text("".join(",".join(r[:j] + r[j + 1:]) + "\n" for r in rows))
    meta = json.loads(meta_path(csv).read_text())
    meta["columns"].remove(column)
    meta["csv_sha256"] = sha256_file(csv)
    meta_path(csv).write_text(json.dumps(meta))


def test_a_missing_grasp_column_is_named(tmp_path):
    csv = write_coop(tmp_path)
    drop_column(csv, "fn_b_sx")
    with pytest.raises(BerthError) as err:
        read_trace(csv)
    assert str(err.value) == (f"{csv}: column fn_b_sx is missing (not a canonical trace of the "
                              f"layout in {meta_path(csv)}: 5 bodies and 2 grasps with a capture "
                              "time)")
    data = coop_data()
    del data["pen_rate_a_dx"]
    with pytest.raises(BerthError, match=r"^trace: column pen_rate_a_dx is missing \(not a "
                                         r"canonical trace of the layout of the trace: "):
        Trace(data, layout=FIVE)


def test_a_three_body_missing_column_message_is_unchanged(tmp_path):
    out = tmp_path / "run.csv"
    read_trace(ROOT / "reference_data" / "mb_1mms.csv").write(out)
    drop_column(out, "fn_dx")
    with pytest.raises(BerthError) as err:
        read_trace(out)
    assert str(err.value) == f"{out}: column fn_dx is missing (not a canonical trace)"


def test_bad_cells_and_time_name_row_and_column_in_an_n_body_trace(tmp_path):
    csv = write_coop(tmp_path)
    lines = csv.read_text().splitlines()
    j = lines[0].split(",").index("pen_b_dx")
    cells = lines[5].split(",")
    cells[j] = "nan"
    bad = tmp_path / "bad.csv"
    bad.write_text("\n".join([*lines[:5], ",".join(cells), *lines[6:]]) + "\n")
    meta_path(bad).write_text(json.dumps({"layout": COOP}))
    with pytest.raises(BerthError) as err:
        read_trace(bad)
    assert str(err.value) == f"{bad}: row 6, column pen_b_dx: 'nan' is not finite"
    cells[j] = "x1"
    bad.write_text("\n".join([*lines[:5], ",".join(cells), *lines[6:]]) + "\n")
    with pytest.raises(BerthError, match=r": row 6, column pen_b_dx: "):
        read_trace(bad)
    data = coop_data()
    data["t"][7] = data["t"][6]
    with pytest.raises(BerthError) as err:
        Trace(data, layout=FIVE)
    assert str(err.value) == "trace: row 8, column t: time 0.059999999999999998 is duplicated"
    data = coop_data()
    data["fn_a_dx"][3] = np.inf
    with pytest.raises(BerthError, match=r"^trace: row 4, column fn_a_dx: inf is not finite$"):
        Trace(data, layout=FIVE)


def test_a_sidecar_record_is_checked_against_its_layout(tmp_path):
    csv = write_coop(tmp_path)
    meta = json.loads(meta_path(csv).read_text())
    meta["mapping"] = {"fn_b_sx": {"unit": "N"}}
    meta_path(csv).write_text(json.dumps(meta))
    assert read_trace(csv).layout == FIVE
    meta["mapping"] = {"chaser_x": {"unit": "m"}}
    meta_path(csv).write_text(json.dumps(meta))
    with pytest.raises(BerthError, match=r"coop.meta.json: mapping: 'chaser_x' is not one of t, "
                                         r"servicer_a_x, "):
        read_trace(csv)
    meta["mapping"] = {}
    meta["units"]["pen_b_sx"] = "mm"
    meta_path(csv).write_text(json.dumps(meta))
    with pytest.raises(BerthError, match=r"coop.meta.json: units: pen_b_sx is in 'mm', but a "
                                         r"canonical trace is SI \('m'\)"):
        read_trace(csv)
    meta["layout"]["grasps"][1]["ee"] = "ee_c"
    meta_path(csv).write_text(json.dumps(meta))
    with pytest.raises(BerthError) as err:
        read_trace(csv)
    assert str(err.value) == (f"{meta_path(csv)}: layout.grasps[1].ee: 'ee_c' is not one of the "
                              f"bodies {BODIES}")


# --------------------------------------------------------------------------------------------
# the commands that run the three-body LPM refuse an N-body trace
# --------------------------------------------------------------------------------------------
@pytest.mark.parametrize("args", [
    ("simulate", "--trace", "{csv}", "--out", "{out}"),
    ("simulate", "--trace", "{csv}", "--params",
     str(ROOT / "configs" / "calibrated_extended_joint.toml"), "--out", "{out}"),
    ("validate", "{csv}"),
    ("calibrate", "{csv}", "--out", "{out}"),
    ("init", "{csv}", "--out", "{out}"),
], ids=["simulate", "simulate-extended", "validate", "calibrate", "init"])
def test_a_command_that_runs_the_lpm_refuses_an_n_body_trace(run_cli, tmp_path, args):
    csv = write_coop(tmp_path)
    out = tmp_path / "out.toml" if args[0] in ("calibrate", "init") \
        else tmp_path / "out.csv"
    result = run_cli(*(a.format(csv=csv, out=out) for a in args))
    assert_user_error(result, f"{csv}: 5 bodies and 2 grasps with a capture time (layout in "
                              f"{meta_path(csv)}); the LPM (models paper and extended) runs the "
                              "three-body layout (chaser, target, ee); a cooperative trace runs "
                              "with a cooperative scenario (--scenario configs/coop.toml, "
                              "docs/cli.md)")
    assert not out.exists()
