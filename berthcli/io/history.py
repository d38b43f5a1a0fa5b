"""The PSO convergence history CSV that ``berth calibrate`` writes beside a parameter file."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from berthcli.errors import BerthError

HISTORY_HEADER = ["iteration", "best_cost", "mean_pbest_cost"]
HISTORY_MAX_BYTES = 64 << 20  # a million iterations take about 45 MiB


def read_history(path: Path) -> np.ndarray:
    """(iterations, 3) array of a PSO history CSV as ``berth calibrate`` writes it
    (:func:`berthcli.report.calibration.history_csv`): the header iteration, best_cost,
    mean_pbest_cost, then one row per iteration 1, 2, ... with two finite costs >= 0 in
    :mod:`berthcli.io.numtext`'s grammar. One BerthError line naming the row otherwise (numpy's
    reader took nan, inf and negative costs, warned raw on an empty file, and stopped at a
    UnicodeDecodeError)."""
    import csv

    from berthcli.io.numtext import parse_float, parse_int

    what = "not a convergence history"
    try:
        if path.stat().st_size > HISTORY_MAX_BYTES:
            raise BerthError(f"{path}: {what}: larger than {HISTORY_MAX_BYTES >> 20} MiB")
        with path.open(newline="", encoding="utf-8") as fh:
            table = list(csv.reader(fh))
    except (OSError, UnicodeDecodeError, csv.Error) as exc:
        raise BerthError(f"{path}: {what}: {exc}") from None
    if not table or [h.strip(" \t") for h in table[0]] != HISTORY_HEADER:
        raise BerthError(f"{path}: {what}: row 1 must be {','.join(HISTORY_HEADER)}")
    if len(table) < 2:
        raise BerthError(f"{path}: {what}: no iterations after the header")
    out = np.empty((len(table) - 1, 3))
    for i, cells in enumerate(table[1:], start=2):
        if len(cells) != 3:
            raise BerthError(f"{path}: {what}: row {i}: {len(cells)} fields, expected 3")
        try:
            n = parse_int(cells[0])
            costs = [parse_float(c) for c in cells[1:]]
        except ValueError as exc:
            raise BerthError(f"{path}: {what}: row {i}: {exc}") from None
        if n != i - 1:
            raise BerthError(f"{path}: {what}: row {i}: iteration {n}, expected {i - 1}")
        if min(costs) < 0:
            raise BerthError(f"{path}: {what}: row {i}: a cost below 0 ({min(costs):g})")
        out[i - 2] = (n, *costs)
    return out
