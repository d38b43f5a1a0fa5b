"""Big inputs (issue 14 item 5): the readers hold about the table of floats, not the text.

A 50 000-row trace (26 MiB) made by tiling the bundled 0.5 s trace; the peak of the memory
Python and numpy allocate while reading it (tracemalloc) is compared with the file's size.
Before, read_trace held every cell as a Python string (2.7x the file) and import every row
split into lists (7.3x); a 1e6-row trace needed 1.6 GB and 4.2 GB.
"""

from __future__ import annotations

import tracemalloc
from pathlib import Path

import numpy as np
import pytest

from berthcli.errors import BerthError
from berthcli.io.columns import COLUMNS
from berthcli.io.config import bundled
from berthcli.io.importer import import_trace
from berthcli.io.traces import Trace, read_trace

ROWS = 50_000


@pytest.fixture(scope="module")
def big_trace(tmp_path_factory) -> Path:
    src = read_trace(bundled("reference_data/mb_1mms_long.csv"))
    reps = -(-ROWS // len(src))
    data = {c: np.tile(src.data[c], reps)[:ROWS] for c in COLUMNS}
    data["t"] = src.t[0] + 1e-4 * np.arange(ROWS)
    path = tmp_path_factory.mktemp("big") / "big.csv"
    Trace(data, {"generator": "test_big_inputs"}).write(path)
    return path


def peak_ratio(read, path: Path) -> float:
    """Peak traced allocation while ``read(path)`` runs, over the file's size."""
    read(path)  # imports and caches outside the measurement
    tracemalloc.start()
    try:
        read(path)
        _, peak = tracemalloc.get_traced_memory()
    finally:
        tracemalloc.stop()
    return peak / path.stat().st_size


def test_read_trace_holds_less_than_the_file(big_trace):
    # the float table is 0.36x the file, transposed once; measured 0.73x (2.71x before)
    assert peak_ratio(read_trace, big_trace) < 1.0


def test_import_holds_less_than_the_file(big_trace):
    # the table and its SI copy are 0.73x the file; measured 0.88x (7.3x before)
    assert peak_ratio(import_trace, big_trace) < 1.2


def test_a_decimal_comma_export_is_imported_within_the_same_bound(big_trace, tmp_path):
    text = big_trace.read_text()
    src = tmp_path / "run.csv"
    src.write_text(text.replace(",", ";").replace(".", ","))
    a, b = import_trace(big_trace), import_trace(src)
    for c in COLUMNS:
        assert a.data[c].tobytes() == b.data[c].tobytes()
    assert peak_ratio(import_trace, src) < 1.2


def test_a_bad_cell_deep_in_a_big_file_is_named_by_row_and_column(big_trace, tmp_path):
    lines = big_trace.read_text().splitlines()
    cells = lines[40_000].split(",")
    cells[COLUMNS.index("fn_sx")] = "1.5x"
    lines[40_000] = ",".join(cells)
    bad = tmp_path / "bad.csv"
    bad.write_text("\n".join(lines) + "\n")
    with pytest.raises(BerthError) as exc:
        read_trace(bad)
    assert str(exc.value) == f"{bad}: row 40001, column fn_sx: '1.5x' is not a number"
    with pytest.raises(BerthError) as exc:
        import_trace(bad)
    assert str(exc.value) == f"{bad}: row 40001, column 'fn_sx': '1.5x' is not a number"
