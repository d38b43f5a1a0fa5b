"""The canonical trace format (docs/formats.md): exact round trip, sidecar, array views, windows."""

from __future__ import annotations

import hashlib
import json
from pathlib import Path

import numpy as np
import pytest

from berthcli.errors import BerthError
from berthcli.io import traces
from berthcli.io.columns import (
    COLUMNS,
    FORCE_COLUMNS,
    PEN_COLUMNS,
    PEN_RATE_COLUMNS,
    POSITION_COLUMNS,
    UNITS,
    VELOCITY_COLUMNS,
)
from berthcli.io.traces import Trace, meta_path, read_trace, sha256_file


def random_data(n: int = 50, seed: int = 0) -> dict[str, np.ndarray]:
    """Every column; values spread over many magnitudes, so %.17g has digits to lose."""
    rng = np.random.default_rng(seed)
    data = {"t": 6.975 + np.cumsum(rng.uniform(1e-6, 1e-4, n))}
    for i, c in enumerate(COLUMNS[1:]):
        data[c] = rng.standard_normal(n) * 10.0 ** rng.integers(-12, 8, n) + i
    data["fn_sx"][:3] = [0.0, 5e-324, 1.7976931348623157e308]  # zero, subnormal, max
    return data


def numbered(n: int = 10) -> dict[str, np.ndarray]:
    """Column k holds k*1000 + row, so every view's order can be read off its values."""
    return {c: k * 1000.0 + np.arange(n, dtype=float) for k, c in enumerate(COLUMNS)}


# --------------------------------------------------------------------------------------------
# files
# --------------------------------------------------------------------------------------------
def test_round_trip_is_bitwise(tmp_path):
    data = random_data()
    path = tmp_path / "run.csv"
    Trace(data, {"generator": "test"}).write(path)
    back = read_trace(path)
    for c in COLUMNS:
        assert back.data[c].dtype == np.float64
        assert back.data[c].tobytes() == data[c].tobytes(), c
    # writing what was read gives the same bytes (byte-identical output for identical input)
    again = tmp_path / "again.csv"
    back.write(again)
    assert again.read_bytes() == path.read_bytes()


def test_csv_layout(tmp_path):
    path = tmp_path / "run.csv"
    Trace(numbered(3)).write(path)
    lines = path.read_bytes().decode().split("\n")
    assert lines[0] == ",".join(COLUMNS)
    assert lines[1].split(",")[:3] == ["0", "1000", "2000"]
    assert len(lines) == 5 and lines[-1] == ""  # header, 3 rows, final newline
    assert b"\r" not in path.read_bytes()


def test_meta_sidecar_written_beside(tmp_path):
    path = tmp_path / "sub" / "run.csv"
    Trace(random_data(n=7), {"source": "x.csv", "notes": ["a"]}).write(path)
    side = tmp_path / "sub" / "run.meta.json"
    assert meta_path(path) == side and side.is_file()
    meta = json.loads(side.read_text())
    assert meta["source"] == "x.csv" and meta["notes"] == ["a"]
    assert meta["columns"] == list(COLUMNS)
    assert meta["rows"] == 7
    # the units of the columns the file has (none of the optional angular velocities here)
    assert meta["units"] == {c: UNITS[c] for c in COLUMNS}
    assert read_trace(path).meta == meta
    assert sorted(p.name for p in side.parent.iterdir()) == ["run.csv", "run.meta.json"]


def test_write_sets_path_and_keeps_given_units(tmp_path):
    """Given units are kept; every column written gets its canonical unit beside them."""
    trace = Trace(numbered(), {"units": {"t": "s", "ambient": "K"}})
    trace.write(tmp_path / "a.csv")
    assert trace.path == tmp_path / "a.csv"
    units = json.loads(meta_path(tmp_path / "a.csv").read_text())["units"]
    assert units == {"ambient": "K"} | {c: UNITS[c] for c in COLUMNS}


def test_meta_path_and_sha256(tmp_path):
    assert meta_path(Path("d/run.csv")) == Path("d/run.meta.json")
    p = tmp_path / "f.bin"
    p.write_bytes(b"berth" * 1000)
    assert sha256_file(p) == hashlib.sha256(b"berth" * 1000).hexdigest()


def test_failed_write_leaves_no_file(tmp_path):
    out = tmp_path / "run.csv"
    trace = Trace(numbered(), {"bad": object()})  # not JSON: fails after the CSV was written
    with pytest.raises(TypeError):
        trace.write(out)
    assert list(tmp_path.iterdir()) == []  # no CSV, no sidecar, no temporaries


def test_failed_write_keeps_the_previous_file(tmp_path, monkeypatch):
    out = tmp_path / "run.csv"
    Trace(numbered(4)).write(out)
    before = out.read_bytes(), meta_path(out).read_bytes()

    def broken(path, data, layout=None):
        Path(path).write_text("t,chaser_x\n1,")  # half a file, then a failure
        raise OSError("disk full")

    monkeypatch.setattr(traces, "write_csv", broken)
    with pytest.raises(BerthError, match="disk full"):  # one line naming the path, exit 2
        Trace(numbered(9)).write(out)
    assert (out.read_bytes(), meta_path(out).read_bytes()) == before
    assert sorted(p.name for p in tmp_path.iterdir()) == ["run.csv", "run.meta.json"]


# --------------------------------------------------------------------------------------------
# array views for the numerical core
# --------------------------------------------------------------------------------------------
def test_views_shapes_and_order():
    n = 10
    tr = Trace(numbered(n))
    k = {c: i for i, c in enumerate(COLUMNS)}
    assert len(tr) == n and tr.span == (0.0, 9.0)
    pos = tr.positions()
    assert pos.shape == (n, 9)
    assert list(pos[0]) == [1000.0 * k[c] for c in POSITION_COLUMNS]
    assert POSITION_COLUMNS[:3] == ("chaser_x", "chaser_y", "chaser_z")
    assert POSITION_COLUMNS[3:6] == ("target_x", "target_y", "target_z")
    assert POSITION_COLUMNS[6:] == ("ee_x", "ee_y", "ee_z")
    vel = tr.velocities()
    assert vel.shape == (n, 9)
    assert list(vel[3]) == [1000.0 * k[c] + 3 for c in VELOCITY_COLUMNS]
    assert VELOCITY_COLUMNS[0] == "chaser_vx" and VELOCITY_COLUMNS[-1] == "ee_vz"
    assert tr.normal_forces().shape == (n, 2)
    assert list(tr.normal_forces()[0]) == [1000.0 * k["fn_sx"], 1000.0 * k["fn_dx"]]
    assert list(tr.penetrations()[0]) == [1000.0 * k[c] for c in PEN_COLUMNS]
    assert list(tr.penetration_rates()[0]) == [1000.0 * k[c] for c in PEN_RATE_COLUMNS]
    assert FORCE_COLUMNS == ("fn_sx", "fn_dx")


def test_state_matrix_is_displacement_from_t0_then_velocity():
    data = random_data(n=20)
    tr = Trace(data)
    y = tr.state_matrix()
    assert y.shape == (20, 18)
    np.testing.assert_array_equal(y[0, :9], np.zeros(9))
    np.testing.assert_array_equal(y[:, :9], tr.positions() - tr.positions()[0])
    np.testing.assert_array_equal(y[:, 9:], tr.velocities())
    np.testing.assert_array_equal(y[:, 0], data["chaser_x"] - data["chaser_x"][0])
    np.testing.assert_array_equal(y[:, 17], data["ee_vz"])


# --------------------------------------------------------------------------------------------
# windows
# --------------------------------------------------------------------------------------------
def test_window_keeps_both_edges():
    tr = Trace(numbered(10), {"k": 1}, Path("src.csv"))
    w = tr.window(2.0, 5.0)
    assert list(w.t) == [2.0, 3.0, 4.0, 5.0]
    assert w.meta["window"] == [2.0, 5.0] and w.meta["k"] == 1
    assert "window" not in tr.meta  # the original is untouched
    assert w.path == Path("src.csv")
    np.testing.assert_array_equal(w.data["ee_vz"], tr.data["ee_vz"][2:6])


def test_window_whole_span_and_rounding_at_the_edges():
    tr = Trace(numbered(10))
    assert len(tr.window(0.0, 9.0)) == 10
    # an edge off by a hair of the step (printed times, unit conversion) still counts
    w = tr.window(2.0 + 1e-9, 5.0 - 1e-9)
    assert list(w.t) == [2.0, 3.0, 4.0, 5.0]
    assert len(tr.window(-1e-9, 9.0 + 1e-9)) == 10
    # between samples: only the samples inside
    assert list(tr.window(2.5, 4.5).t) == [3.0, 4.0]


@pytest.mark.parametrize(
    ("t0", "t1", "fragment"),
    [
        (-1.0, 5.0, "outside the data (0 to 9 s)"),
        (2.0, 9.5, "outside the data"),
        (10.0, 11.0, "outside the data"),
        (5.0, 5.0, "outside the data"),
        (6.0, 3.0, "outside the data"),
        (2.2, 2.8, "fewer than 2 samples"),
        (3.0, 3.5, "fewer than 2 samples"),
    ],
)
def test_window_errors(t0, t1, fragment):
    tr = Trace(numbered(10), path=Path("run.csv"))
    with pytest.raises(BerthError, match=r"^run\.csv: --window") as info:
        tr.window(t0, t1)
    assert fragment in str(info.value)


def test_window_error_names_the_option():
    with pytest.raises(BerthError, match="--auto-window 20:30"):
        Trace(numbered(10)).window(20.0, 30.0, where="--auto-window")


# --------------------------------------------------------------------------------------------
# validation on construction and on reading
# --------------------------------------------------------------------------------------------
def test_trace_refuses_bad_tables():
    d = numbered(5)
    d["pen_sx"][3] = np.inf
    with pytest.raises(BerthError, match=r"row 4, column pen_sx: inf is not finite"):
        Trace(d)
    d = numbered(5)
    d["t"][2] = d["t"][1]
    with pytest.raises(BerthError, match=r"row 3, column t: .* is duplicated"):
        Trace(d)
    d = numbered(5)
    d["t"][3] = 0.5
    with pytest.raises(BerthError, match=r"row 4, column t: .* is not increasing"):
        Trace(d)
    with pytest.raises(BerthError, match="at least 2 samples"):
        Trace(numbered(1))
    d = numbered(5)
    d["ee_x"] = d["ee_x"][:4]
    with pytest.raises(BerthError, match="column ee_x has 4 values, expected 5"):
        Trace(d)


def test_read_trace_names_file_line_and_column(tmp_path):
    path = tmp_path / "run.csv"
    Trace(numbered(6)).write(path)
    lines = path.read_text().splitlines()
    cells = lines[3].split(",")
    cells[COLUMNS.index("target_vy")] = "oops"
    lines[3] = ",".join(cells)
    path.write_text("\n".join(lines) + "\n")
    with pytest.raises(BerthError, match=r"run\.csv: row 4, column target_vy: 'oops' is not a"):
        read_trace(path)


def test_read_trace_file_errors(tmp_path):
    with pytest.raises(BerthError, match="file not found"):
        read_trace(tmp_path / "nope.csv")
    (tmp_path / "empty.csv").write_text("")
    with pytest.raises(BerthError, match="file is empty"):
        read_trace(tmp_path / "empty.csv")
    (tmp_path / "short.csv").write_text("t,chaser_x\n0,1\n1,2\n")
    with pytest.raises(BerthError, match="column chaser_y is missing"):
        read_trace(tmp_path / "short.csv")
    Trace(numbered(3)).write(tmp_path / "ok.csv")
    (tmp_path / "ok.meta.json").write_text("{not json")
    with pytest.raises(BerthError, match=r"ok\.meta\.json: not valid JSON"):
        read_trace(tmp_path / "ok.csv")


def test_read_trace_without_sidecar(tmp_path):
    path = tmp_path / "run.csv"
    Trace(numbered(3)).write(path)
    meta_path(path).unlink()
    tr = read_trace(path)
    assert tr.meta == {} and tr.path == path and len(tr) == 3
