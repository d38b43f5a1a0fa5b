"""Canonical traces (DESIGN §3): one CSV per run in SI units plus a ``<name>.meta.json`` sidecar.

A :class:`Trace` holds the table and its metadata and hands the numerical core plain numpy
arrays: positions and velocities in the LPM's body order (chaser, target, ee; x y z each), and
the clamp channels (sx, dx).
"""

from __future__ import annotations

import hashlib
import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from berthcli.errors import BerthError

BODIES = ("chaser", "target", "ee")
AXES = ("x", "y", "z")
CLAMPS = ("sx", "dx")

POSITION_COLUMNS = tuple(f"{b}_{a}" for b in BODIES for a in AXES)
VELOCITY_COLUMNS = tuple(f"{b}_v{a}" for b in BODIES for a in AXES)
FORCE_COLUMNS = tuple(f"fn_{c}" for c in CLAMPS)
PEN_COLUMNS = tuple(f"pen_{c}" for c in CLAMPS)
PEN_RATE_COLUMNS = tuple(f"pen_rate_{c}" for c in CLAMPS)
CLAMP_COLUMNS = FORCE_COLUMNS + PEN_COLUMNS + PEN_RATE_COLUMNS
COLUMNS = ("t",) + POSITION_COLUMNS + VELOCITY_COLUMNS + CLAMP_COLUMNS
UNITS = {"t": "s"} | dict.fromkeys(POSITION_COLUMNS + PEN_COLUMNS, "m")
UNITS |= dict.fromkeys(VELOCITY_COLUMNS + PEN_RATE_COLUMNS, "m/s")
UNITS |= dict.fromkeys(FORCE_COLUMNS, "N")

FLOAT_FORMAT = "%.17g"  # lossless round trip, and byte-identical output for identical input


def meta_path(csv_path: Path) -> Path:
    """``run.csv`` -> ``run.meta.json``."""
    csv_path = Path(csv_path)
    return csv_path.with_name(csv_path.stem + ".meta.json")


def sha256_file(path: Path) -> str:
    h = hashlib.sha256()
    with Path(path).open("rb") as fh:
        for chunk in iter(lambda: fh.read(1 << 20), b""):
            h.update(chunk)
    return h.hexdigest()


@dataclass
class Trace:
    """A canonical trace: ``data`` maps every column of :data:`COLUMNS` to a float array."""

    data: dict[str, np.ndarray]
    meta: dict[str, Any] = field(default_factory=dict)
    path: Path | None = None

    first_row: int = 1  # row number of the first sample in error messages

    def __post_init__(self) -> None:
        self.data = {c: np.asarray(self.data[c], dtype=np.float64) for c in COLUMNS}
        check_columns(self.data, str(self.path or "trace"), self.first_row)

    # -- arrays for the numerical core ---------------------------------------------------------
    @property
    def t(self) -> np.ndarray:
        return self.data["t"]

    def __len__(self) -> int:
        return self.t.size

    def columns(self, names: tuple[str, ...]) -> np.ndarray:
        return np.column_stack([self.data[c] for c in names])

    def positions(self) -> np.ndarray:
        """Absolute positions, shape (n, 9): chaser, target, ee; x y z each."""
        return self.columns(POSITION_COLUMNS)

    def velocities(self) -> np.ndarray:
        """Velocities, shape (n, 9), same order as :meth:`positions`."""
        return self.columns(VELOCITY_COLUMNS)

    def normal_forces(self) -> np.ndarray:
        """Normal force per clamp, shape (n, 2): sx, dx."""
        return self.columns(FORCE_COLUMNS)

    def penetrations(self) -> np.ndarray:
        return self.columns(PEN_COLUMNS)

    def penetration_rates(self) -> np.ndarray:
        return self.columns(PEN_RATE_COLUMNS)

    def state_matrix(self) -> np.ndarray:
        """Displacements from t0 and velocities, shape (n, 18): the LPM state along the trace."""
        pos = self.positions()
        return np.hstack([pos - pos[0], self.velocities()])

    @property
    def span(self) -> tuple[float, float]:
        return float(self.t[0]), float(self.t[-1])

    # -- windowing -------------------------------------------------------------------------
    def window(self, t0: float, t1: float, where: str = "--window") -> Trace:
        """The samples with t0 <= t <= t1 (a tolerance of 1e-6 of the smallest step is allowed)."""
        t = self.t
        step = float(np.min(np.diff(t))) if t.size > 1 else 0.0
        tol = 1e-6 * step
        lo, hi = self.span
        if t0 < lo - tol or t1 > hi + tol or not t0 < t1:
            raise BerthError(
                f"{self.path or 'trace'}: {where} {t0:g}:{t1:g} is outside the data "
                f"({lo:g} to {hi:g} s)"
            )
        keep = (t >= t0 - tol) & (t <= t1 + tol)
        if keep.sum() < 2:
            raise BerthError(
                f"{self.path or 'trace'}: {where} {t0:g}:{t1:g} holds fewer than 2 samples"
            )
        meta = dict(self.meta)
        meta["window"] = [float(t[keep][0]), float(t[keep][-1])]
        return Trace({c: v[keep] for c, v in self.data.items()}, meta, self.path)

    # -- files -----------------------------------------------------------------------------
    def write(self, path: Path) -> None:
        """Write the CSV and its meta sidecar together, atomically."""
        from berthcli.atomic import atomic_paths

        path = Path(path)
        with atomic_paths(path, meta_path(path)) as (tmp_csv, tmp_meta):
            write_csv(tmp_csv, self.data)
            meta = dict(self.meta)
            meta.setdefault("units", UNITS)
            meta["columns"] = list(COLUMNS)
            meta["rows"] = len(self)
            tmp_meta.write_text(json.dumps(meta, indent=2, sort_keys=True) + "\n")
        self.path = path


def write_csv(path: Path, data: dict[str, np.ndarray]) -> None:
    """Canonical CSV: header row, comma separated, ``%.17g`` numbers, ``\\n`` line ends."""
    table = np.column_stack([np.asarray(data[c], dtype=np.float64) for c in COLUMNS])
    with Path(path).open("w", encoding="utf-8", newline="\n") as fh:
        fh.write(",".join(COLUMNS) + "\n")
        np.savetxt(fh, table, delimiter=",", fmt=FLOAT_FORMAT)


def check_columns(data: dict[str, np.ndarray], where: str, first_row: int = 1) -> None:
    """Refuse a table that is not a valid canonical trace, naming the column and row at fault.

    ``first_row`` is the row number reported for the first sample (2 for a file with a header).
    """
    n = data["t"].size
    if n < 2:
        raise BerthError(f"{where}: needs at least 2 samples, got {n}")
    for c in COLUMNS:
        v = data[c]
        if v.shape != (n,):
            raise BerthError(f"{where}: column {c} has {v.size} values, expected {n}")
        bad = ~np.isfinite(v)
        if bad.any():
            i = int(np.argmax(bad))
            raise BerthError(f"{where}: row {i + first_row}, column {c}: {v[i]} is not finite")
    dt = np.diff(data["t"])
    if (dt <= 0).any():
        i = int(np.argmax(dt <= 0)) + 1
        kind = "duplicated" if dt[i - 1] == 0 else "not increasing"
        raise BerthError(
            f"{where}: row {i + first_row}, column t: time {data['t'][i]:.17g} is {kind}"
        )


def read_trace(path: Path | str) -> Trace:
    """Read a canonical CSV (and its meta sidecar when present)."""
    import pandas as pd

    path = Path(path)
    if not path.is_file():
        raise BerthError(f"{path}: file not found")
    try:
        frame = pd.read_csv(path, dtype=str, keep_default_na=False)
    except pd.errors.EmptyDataError:
        raise BerthError(f"{path}: file is empty") from None
    except (pd.errors.ParserError, UnicodeDecodeError) as exc:
        raise BerthError(f"{path}: not a readable CSV: {exc}") from None
    missing = [c for c in COLUMNS if c not in frame.columns]
    if missing:
        raise BerthError(f"{path}: column {missing[0]} is missing (not a canonical trace)")
    data = {}
    for c in COLUMNS:
        values = pd.to_numeric(frame[c], errors="coerce").to_numpy(dtype=np.float64)
        bad = np.isnan(values) & (frame[c].str.strip().str.lower() != "nan").to_numpy()
        if bad.any():
            i = int(np.argmax(bad))
            raise BerthError(
                f"{path}: row {i + 2}, column {c}: {frame[c].iloc[i]!r} is not a number"
            )
        data[c] = values
    meta: dict[str, Any] = {}
    mp = meta_path(path)
    if mp.is_file():
        try:
            meta = json.loads(mp.read_text())
        except json.JSONDecodeError as exc:
            raise BerthError(f"{mp}: not valid JSON: {exc}") from None
    return Trace(data, meta, path, first_row=2)
