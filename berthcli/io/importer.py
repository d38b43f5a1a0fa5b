"""``berth import``: bring a multibody export onto the canonical SI trace (docs/formats.md,
"Import maps" and "Import rules"): read the source (:mod:`berthcli.io.import_read`) as its map
says (:mod:`berthcli.io.import_map`), convert the units, derive missing penetration rates,
check every rate against its position and the contact window, and write the trace and its
meta. Warnings go to ``meta["warnings"]``; the command prints them as ``berth: warning: ...``.
"""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from berthcli import __version__
from berthcli.errors import BerthError, is_file, require_file
from berthcli.io import units as units_mod
from berthcli.io.layout import THREE_BODY, Layout
from berthcli.io.physics import Expected, check_balances
from berthcli.io.sidecar import read_meta
from berthcli.io.traces import Trace, meta_path, sha256_file, with_layout
from berthcli.io.units import Unit

if TYPE_CHECKING:
    from berthcli.signals.consistency import RateCheck
    from berthcli.signals.derivative import Smoothness

from berthcli.io.import_map import ImportMap, canonical_map, load_map
from berthcli.io.import_read import Raw, col_label, one_line, read_mat, read_text

IMPORTER = "berth import"
UNIFORM_STEP_TOL = 1e-3  # relative deviation from the median step still called uniform
REFUSE_FACTOR = 3.0  # a rate this many times off the slope of its position: a unit slip, refused
WARN_FACTOR = 1.5  # off by this much (but less than REFUSE_FACTOR): warned
MIN_CONTACT_S = 1e-3  # a contact window shorter than this is warned about


def rate_pairs(layout: Layout) -> tuple[tuple[str, str], ...]:
    """Each (position, its rate) of the layout: the bodies' positions and velocities, then each
    grasp's penetrations and their rates."""
    return tuple(zip(layout.position_columns + layout.pen_columns,
                     layout.velocity_columns + layout.pen_rate_columns, strict=True))

# --------------------------------------------------------------------------------------------
# the import
# --------------------------------------------------------------------------------------------
def _resolve_unit(src: Path, spec: ImportMap, raw: Raw, c: str) -> tuple[Unit, str]:
    """The unit of canonical column ``c`` and where it came from (map, units row, SI)."""
    colspec = spec.columns[c]
    si = spec.layout.units
    unit, origin = colspec.unit, (
        f"map {colspec.unit_key}" if colspec.unit_key else "canonical SI (no --map)"
    )
    if c in raw.file_units:
        text, row = raw.file_units[c]
        where = f"{src}: row {row}, {col_label(raw.names[c], c)}"
        found = units_mod.lookup(text)
        if found is None:
            if unit is None:
                known = units_mod.known(units_mod.dimension_of(c, si))
                raise BerthError(f"{where}: unknown unit {text!r} in the units row (known "
                                 f"units: {', '.join(known)})")
        elif found.dimension != units_mod.dimension_of(c, si):
            raise BerthError(f"{where}: the units row says {text!r}, a {found.dimension} unit, "
                             f"but {c} is a {units_mod.dimension_of(c, si)}")
        elif unit is None:
            unit, origin = found, f"units row {row}"
        elif unit.factor != found.factor:
            said = (f"{spec.path}: {colspec.unit_key} says {unit.symbol!r}" if spec.path
                    else f"without --map the source must be in SI ({unit.symbol!r})")
            raise BerthError(f"{where}: the units row says {text!r}, but {said}")
    if unit is None:
        unit, origin = units_mod.si_unit(units_mod.dimension_of(c, si)), "SI (not stated)"
    return unit, origin


def _derive_rates(
    src: Path, spec: ImportMap, raw: Raw, data: dict[str, np.ndarray], missing: list[str]
) -> tuple[dict[str, Any], list[str]]:
    """Savitzky-Golay derivative of pen_* for each missing pen_rate_* (needs a uniform step):
    the window and order of least estimated error (berthcli/signals/derivative.py) unless the map's
    [derive] fixes them. Returns the meta record per column and the warnings."""
    from berthcli.signals import derivative

    t = data["t"]
    n = t.size
    steps = np.diff(t)
    median = float(np.median(steps))
    off = np.abs(steps - median) > UNIFORM_STEP_TOL * median
    if off.any():
        i = int(np.argmax(off)) + 1
        raise BerthError(
            f"{src}: row {raw.rows[i]}, {col_label(raw.names['t'], 't')}: the time step "
            f"{steps[i - 1]:.6g} s differs from the median step {median:.6g} s by more than "
            f"{UNIFORM_STEP_TOL:.1%}; {missing[0]} is not in the source and its Savitzky-Golay "
            "derivative needs a uniform step (map a penetration-rate column or export at a fixed "
            "step)"
        )
    if n < 3:
        raise BerthError(f"{src}: {missing[0]} cannot be derived from {n} samples (needs >= 3)")
    delta = (float(t[-1]) - float(t[0])) / (n - 1)
    fixed = [k for k, v in (("window", spec.sg_window), ("polyorder", spec.sg_polyorder))
             if v is not None]
    if len(fixed) == 2:
        chosen_by = f"{spec.path}: [derive]"
    else:
        chosen_by = ("the data: least estimated mean-square error of the derivative"
                     + (f" ({fixed[0]} from {spec.path}: [derive])" if fixed else ""))
    derived: dict[str, Any] = {}
    warnings: list[str] = []
    for c in missing:
        pen = c.replace("pen_rate_", "pen_")
        fit = derivative.estimate(data[pen], spec.sg_window, spec.sg_polyorder, dt=delta)
        data[c] = derivative.derivative(data[pen], delta, fit.window, fit.polyorder)
        derived[c] = {
            "method": "savitzky-golay",
            "function": "scipy.signal.savgol_filter(deriv=1, mode='interp')",
            "from": pen,
            "window_samples": fit.window,
            "polyorder": fit.polyorder,
            "delta_s": delta,
            "chosen_by": chosen_by,
            "candidates": fit.candidates,
            "noise_m": fit.noise,
            "rate_rms_m_s": fit.rate_rms,
            "rms_error_m_s": fit.rms_error,
            "r2_estimate": fit.r2,
        }
        warning = _rate_warning(c, pen, fit, n)
        if warning is not None:
            if fixed:
                free = derivative.estimate(data[pen], dt=delta)
                if free.r2 is not None and (fit.r2 is None or free.r2 > fit.r2):
                    warning += (f" (left to the data, window {free.window} and order "
                                f"{free.polyorder} would give an estimated R² of {free.r2:.3f})")
            warnings.append(warning)
    return derived, warnings


def _rate_warning(c: str, pen: str, fit: Smoothness, n: int) -> str | None:
    """The warning for a derived rate too rough to trust, with the measured figures."""
    from berthcli.signals.derivative import TRUSTED_R2

    how = f"Savitzky-Golay, window {fit.window}, order {fit.polyorder}"
    advice = "map a measured penetration-rate column if the source has one"
    if fit.noise is None:
        return (f"{c} is derived from {pen} over only {n} samples ({how}): too few to measure "
                f"its noise, so its accuracy is unknown; {advice}")
    if fit.r2 is None:
        return (f"{c} is derived from {pen} ({how}), but {pen} varies no more than its sample "
                f"noise ({fit.noise:.2g} m rms): the derived rate is its mean slope plus noise; "
                f"{advice}")
    if fit.r2 < TRUSTED_R2:
        return (f"{c} is derived from {pen} ({how}) with an estimated R² of {fit.r2:.2f} against "
                f"the true rate (below {TRUSTED_R2:g}): an rms error of "
                f"{fit.rms_error:.2g} m/s on a rate of {fit.rate_rms:.2g} m/s rms, from a sample "
                f"noise of {fit.noise:.2g} m in {pen}; {advice}")
    return None


def _read_as(mapping: dict[str, Any], c: str) -> str:
    return f"{c} read as {mapping[c]['unit']}, {mapping[c]['unit_from']}"


def _unit_scaled(mapping: dict[str, Any], c: str, by: float) -> str | None:
    """The known unit by × the size of the one column c was read in (None: no unit fits)."""
    unit = units_mod.lookup(mapping[c]["unit"])
    assert unit is not None
    return units_mod.fitting_unit(unit.dimension, float(unit.factor) * by)


def _length_size(symbol: str) -> float | None:
    """The length unit of a position's unit, or of a rate's numerator (mm/s -> mm), in m."""
    unit = units_mod.lookup(symbol.split("/")[0])
    return float(unit.factor) if unit is not None and unit.dimension == "length" else None


def _spread(units: dict[str, str]) -> float:
    """How far apart the declared length units are: the largest over the smallest (1: they
    agree), over positions, penetrations and the numerators of their rates."""
    sizes = [s for s in map(_length_size, units.values()) if s]
    return max(sizes) / min(sizes) if sizes else 1.0


def column_span(columns: list[str], order: tuple[str, ...] = THREE_BODY.columns) -> str:
    """Columns in canonical order (``order``: the layout's), a run of three or more as 'first
    to last' (chaser_x to ee_z)."""
    index = sorted(order.index(c) for c in columns)
    runs: list[list[int]] = []
    for i in index:
        if runs and i == runs[-1][-1] + 1:
            runs[-1].append(i)
        else:
            runs.append([i])
    return ", ".join(f"{order[r[0]]} to {order[r[-1]]}" if len(r) >= 3
                     else ", ".join(order[i] for i in r) for r in runs)


def _group_name(columns: list[str], lay: Layout) -> str:
    body = any(c in lay.position_columns + lay.velocity_columns for c in columns)
    pen = any(c in lay.pen_columns + lay.pen_rate_columns for c in columns)
    rates = columns[0] in lay.velocity_columns + lay.pen_rate_columns
    if rates:
        return "rates and penetration rates" if body and pen else "rates" if body else \
            "penetration rates"
    return "positions and penetrations" if body and pen else "positions" if body else \
        "penetrations"


def _read_group(mapping: dict[str, Any], columns: list[str]) -> str:
    """'read as m, map [units] length' for a group of columns (each distinct origin once)."""
    seen = dict.fromkeys(f"{mapping[c]['unit']}, {mapping[c]['unit_from']}" for c in columns)
    return "; ".join(seen)


def _common_slip(src: Path, judged: list[RateCheck], bad: list[RateCheck],
                 mapping: dict[str, Any], lay: Layout) -> str | None:
    """The message for pairs that share one factor F, naming the group whose declared unit is
    out of line with the others: the time when positions and rates already share their length
    unit (m and m/s), else the positions' or the rates' unit whose change by F brings the
    declared length units of positions, penetrations and rates closest together (both, when
    the two changes do equally well). Body pairs off while the penetration pairs fit (or the
    reverse) point at the group that is off. None when no single group explains the pairs."""
    from berthcli.signals.consistency import pooled_factor, times

    fine = [c for c in judged if c not in bad]
    pooled = pooled_factor(bad)
    if len(bad) < 2 or not np.isfinite(pooled):
        return None
    if any(max(c.factor / pooled, pooled / c.factor) > 1.0 + units_mod.FIT_TOLERANCE
           for c in bad):
        return None
    bad_pen = [c for c in bad if c.position in lay.pen_columns]
    fine_pen = [c for c in fine if c.position in lay.pen_columns]
    first = bad[0]
    head = f"{src}: {first.rate} is {times(first.factor)} the slope of {first.position}"
    counted = f"{len(bad)} pairs, pooled {times(pooled)}"
    if not fine:
        scope = f", and so is every rate ({counted})"
    elif not bad_pen and len(fine_pen) == len(fine):
        scope = f", and so is every body's rate ({counted}), but not the penetrations' rates"
    elif len(bad_pen) == len(bad) and not fine_pen:
        scope = f", and so is the other penetration's ({counted}), but no body's rate"
    else:
        return None
    positions, rates = [c.position for c in bad], [c.rate for c in bad]
    agree = all(_length_size(mapping[c.position]["unit"]) == _length_size(mapping[c.rate]["unit"])
                for c in judged)
    time_fits = _unit_scaled(mapping, "t", 1.0 / pooled) if not fine else None
    if time_fits and agree:
        return f"{head}{scope}: is t in {time_fits}? ({_read_as(mapping, 't')})"
    declared = {c: mapping[c]["unit"] for c in lay.position_columns + lay.pen_columns
                + lay.velocity_columns + lay.pen_rate_columns
                if c in mapping and "unit" in mapping[c]}
    options = []
    for group, other, by in ((positions, rates, pooled), (rates, positions, 1.0 / pooled)):
        fits = {c: _unit_scaled(mapping, c, by) for c in group}
        if all(fits.values()):
            spread = _spread(declared | fits)
            options.append((spread, group, other, "/".join(dict.fromkeys(fits.values()))))
    if not options:
        if time_fits:
            return f"{head}{scope}: is t in {time_fits}? ({_read_as(mapping, 't')})"
        return None
    best = min(o[0] for o in options)
    chosen = [o for o in options if o[0] <= best * (1.0 + 1e-9)]
    if len(chosen) == 1:
        _, group, other, unit = chosen[0]
        others = "/".join(dict.fromkeys(mapping[c]["unit"] for c in other))
        return (f"{head}{scope}: are the {_group_name(group, lay)} "
                f"({column_span(group, lay.columns)}) in {unit}? (read as "
                f"{_read_group(mapping, group)}; the {_group_name(other, lay)} as {others})")
    asks = " or ".join(f"the {_group_name(g, lay)} ({column_span(g, lay.columns)}) in {u}"
                       for _, g, _, u in chosen)
    reads = "; ".join(f"{_group_name(g, lay)} read as {_read_group(mapping, g)}"
                      for _, g, _, _ in chosen)
    return f"{head}{scope}: are {asks}? ({reads})"


def _check_rates(src: Path, data: dict[str, np.ndarray], mapping: dict[str, Any],
                 lay: Layout = THREE_BODY) -> tuple[list[str], int]:
    """Refuse a rate that is a unit slip off the slope of its position; warn at a smaller factor.
    Returns the warnings and how many pairs were judged.

    Every pair (position, rate) the source holds is fitted (berthcli/signals/consistency.py). When
    the pairs off share one factor, the group whose declared unit is out of line is named
    (:func:`_common_slip`); otherwise the first pair off names its two columns.
    """
    from berthcli.signals.consistency import rate_check, times

    t = data["t"]
    checks = [rate_check(t, data[p], data[v], (p, v)) for p, v in rate_pairs(lay)
              if v in data]
    judged = [c for c in checks if c.judged]

    def off(c: RateCheck, by: float) -> bool:
        return max(c.factor, 1.0 / c.factor) >= by

    bad = [c for c in judged if off(c, REFUSE_FACTOR)]
    if bad:
        common = _common_slip(src, judged, bad, mapping, lay)
        if common is not None:
            raise BerthError(common)
        first = bad[0]
        head = f"{src}: {first.rate} is {times(first.factor)} the slope of {first.position}"
        fitting = ((first.rate, _unit_scaled(mapping, first.rate, 1.0 / first.factor)),
                   (first.position, _unit_scaled(mapping, first.position, first.factor)))
        guesses = [f"{col} in {fits}" for col, fits in fitting if fits]
        wrong = "is a column mapped to the wrong signal?"
        guess = f"is {' or '.join(guesses)}?" if guesses else wrong
        raise BerthError(f"{head}: {guess} ({_read_as(mapping, first.rate)}; "
                         f"{_read_as(mapping, first.position)})")
    return [
        f"{c.rate} is {times(c.factor)} the slope of {c.position} (the fit explains "
        f"{c.r2:.1%} of {c.position}): too far off for noise, too close for a unit slip; is a "
        "column mapped to the wrong signal?"
        for c in judged if off(c, WARN_FACTOR)
    ], len(judged)


def _duration(seconds: float) -> str:
    for unit, size in (("s", 1.0), ("ms", 1e-3), ("µs", 1e-6)):
        if seconds >= size:
            return f"{seconds / size:.3g} {unit}"
    return f"{seconds * 1e9:.3g} ns"


def _check_contact(spec: ImportMap, data: dict[str, np.ndarray], mapping: dict[str, Any]
                   ) -> list[str]:
    """Warn when the contact (a normal force above the --auto-window floor) lasts less than
    MIN_CONTACT_S: a time unit read 1000× too small shows so even where no rate can be judged."""
    from berthcli.signals.consistency import contact_span

    forces = np.column_stack([data[c] for c in spec.layout.force_columns])
    peak = float(forces.max())
    floor = spec.force_floor if spec.force_floor is not None else spec.relative_floor * peak
    span = contact_span(data["t"], forces, floor) if peak > 0.0 else None
    if span is None or span[1] < 3 or span[0] >= MIN_CONTACT_S:
        return []
    length, count = span
    hint = ""
    for factor in (1e3, 1e6):
        fits = _unit_scaled(mapping, "t", factor)
        if length * factor >= MIN_CONTACT_S and fits:
            hint = (f"; is t in {fits}? ({_read_as(mapping, 't')}; {factor:g}× longer would be "
                    f"{_duration(length * factor)})")
            break
    return [f"the normal forces are above the floor ({floor:.3g} N) for only {_duration(length)} "
            f"({count} samples), but a berthing contact lasts milliseconds or more (the paper's "
            f"window: 25 ms){hint}"]


def _auto_window(src: Path, spec: ImportMap, data: dict[str, np.ndarray]) -> tuple[float, dict]:
    """Start time of --auto-window: the first sample where either normal force exceeds the floor."""
    names = spec.layout.force_columns
    forces = np.column_stack([data[c] for c in names])
    peak = float(forces.max())
    if spec.force_floor is not None:
        floor, rule = spec.force_floor, f"force_floor = {spec.force_floor:g} N from {spec.path}"
    else:
        floor = spec.relative_floor * peak
        rule = f"{100 * spec.relative_floor:g} % of the larger peak normal force, {peak:.6g} N"
    above = (forces > floor).any(axis=1)
    if not above.any():
        either = f"{', '.join(names[:-1])} or {names[-1]}"
        raise BerthError(f"{src}: --auto-window: no sample where {either} exceeds the floor "
                         f"{floor:.6g} N ({rule})")
    i = int(np.argmax(above))
    which = [c for c, a in zip(names, forces[i] > floor, strict=True) if a]
    t0 = float(data["t"][i])
    info = {"floor_N": floor, "rule": rule, "start_s": t0, "first_column": which[0]}
    return t0, info


def _read_source(src: Path, spec: ImportMap) -> tuple[Raw, str]:
    """The source's raw columns and its format (``csv`` | ``mat``; ``auto`` decided by the
    extension or the MAT header); an empty file or one that cannot be read is refused."""
    try:
        with src.open("rb") as fh:
            first = fh.read(64)
            blank = not first.strip()
            while blank and (chunk := fh.read(1 << 20)):
                blank = not chunk.strip()
        fmt = spec.format
        if fmt == "auto":
            is_mat = src.suffix.lower() == ".mat" or first.startswith(b"MATLAB 5.0 MAT-file")
            fmt = "mat" if is_mat else "csv"
        if blank:
            raise BerthError(f"{src}: file is empty")
        raw = read_mat(src, spec) if fmt == "mat" else read_text(src, spec)
    except OSError as exc:
        raise BerthError(f"{src}: cannot read: {exc.strerror or one_line(exc)}") from None
    return raw, fmt


def _to_si(src: Path, spec: ImportMap, raw: Raw) -> tuple[dict[str, np.ndarray],
                                                         dict[str, Any], dict[str, str]]:
    """Each column in SI (time offset added), with where its unit came from; a value that is not
    finite or overflows, and a time that does not increase, are refused naming row and column."""
    data: dict[str, np.ndarray] = {}
    mapping: dict[str, Any] = {}
    source_units: dict[str, str] = {}
    for c in spec.layout.columns:
        if c not in raw.names:
            continue
        unit, origin = _resolve_unit(src, spec, raw, c)
        with np.errstate(over="ignore", invalid="ignore"):  # overflow is reported just below
            values = unit.to_si(raw.values[c])
            if c == "t" and spec.time_offset:
                values = values + spec.time_offset
        bad = ~np.isfinite(values)
        if bad.any():
            i = int(np.argmax(bad))
            v = raw.values[c][i]
            why = "is not finite" if not np.isfinite(v) else f"{unit.symbol} overflows in SI"
            raise BerthError(f"{src}: row {raw.rows[i]}, {col_label(raw.names[c], c)}: {v} {why}")
        data[c] = values
        mapping[c] = {"column": raw.names[c], "unit": unit.symbol, "unit_from": origin}
        source_units[c] = unit.symbol
    steps = np.diff(data["t"])
    if (steps <= 0).any():
        i = int(np.argmax(steps <= 0)) + 1
        traw, u = raw.values["t"], source_units["t"]
        kind = "is duplicated" if steps[i - 1] == 0 else "is not increasing"
        raise BerthError(f"{src}: row {raw.rows[i]}, {col_label(raw.names['t'], 't')}: time "
                         f"{traw[i]:.17g} {u} {kind} (row {raw.rows[i - 1]}: {traw[i - 1]:.17g} "
                         f"{u})")
    return data, mapping, source_units


def _own_layout(src: Path) -> Layout:
    """The layout a canonical source's own sidecar names (a re-import without ``--map``); the
    three-body one without a readable sidecar (whose fault is a note of the import)."""
    upstream = meta_path(src)
    if upstream == src or not is_file(upstream):
        return THREE_BODY
    try:
        return Layout.from_meta(read_meta(upstream), str(upstream))
    except BerthError:
        return THREE_BODY


def _three_body_checks(src: Path, spec: ImportMap, expected: Expected | None) -> None:
    """Refuse --scenario and --params on an N-body import: their checks (berthcli/io/physics.py)
    hold the three bodies' masses and one grasp's contact law."""
    if expected is None or spec.layout.is_three_body:
        return
    where = f"{spec.path}: [layout]" if spec.path is not None else f"{meta_path(src)}: layout"
    raise BerthError(f"{where}: {spec.layout.describe()}; the checks of --scenario and "
                     "--params hold the three-body layout (chaser, target, ee); import without "
                     "them")


def import_trace(
    source: Path | str,
    map_file: Path | str | None = None,
    *,
    window: tuple[float, float] | None = None,
    auto_window: bool = False,
    expected: Expected | None = None,
) -> Trace:
    """Read ``source`` through ``map_file`` (or as a canonical SI table) into a canonical Trace.

    ``window`` crops to T0 <= t <= T1 (seconds, after the time offset); ``auto_window`` starts at
    the first sample where a normal force exceeds the floor. ``expected`` (the masses of
    ``--scenario``, the contact law of ``--params``) adds the momentum, force-balance and
    contact-law checks of berthcli/io/physics.py. Raises :class:`BerthError` with a one-line
    message naming the file and the row/column or key for any bad input; nothing is written
    here (the caller writes the trace, atomically). ``meta["import_checks"]`` says what was
    checked.
    """
    from berthcli.io.paths import find_input

    src = find_input(source)
    if window is not None and auto_window:
        raise BerthError("--window and --auto-window: give one or the other")
    spec = (load_map(find_input(map_file)) if map_file is not None
            else canonical_map(_own_layout(src)))
    _three_body_checks(src, spec, expected)
    require_file(src)
    raw, fmt = _read_source(src, spec)
    n = raw.rows.size
    if n < 2:
        raise BerthError(f"{src}: needs at least 2 samples, got {n}")

    data, mapping, source_units = _to_si(src, spec, raw)
    t = data["t"]

    notes = [spec.notes] if spec.notes else []
    warnings, judged = _check_rates(src, data, mapping, spec.layout)
    missing = [c for c in spec.layout.pen_rate_columns if c not in data]
    derived, derive_warnings = _derive_rates(src, spec, raw, data, missing) if missing else ({}, [])
    warnings += derive_warnings + _check_contact(spec, data, mapping)
    checks = [f"rates against positions ({judged} pairs judged)", "contact duration"]
    if expected is not None:
        read_in = {c: (m["unit"], m["unit_from"]) for c, m in mapping.items() if "unit" in m}
        read_in |= {c: ("m/s", "derived at import") for c in derived}
        balance_warnings, balances = check_balances(str(src), data, expected, read_in)
        warnings += balance_warnings
        checks += balances
    for c, d in derived.items():
        mapping[c] = {"derived_from": d["from"], "method": d["method"]}
        r2 = "not measurable" if d["r2_estimate"] is None else f"{d['r2_estimate']:.3f}"
        notes.append(f"{c} derived from {d['from']} by Savitzky-Golay differentiation "
                     f"(window {d['window_samples']} samples, polyorder {d['polyorder']}, chosen "
                     f"by {d['chosen_by']}; estimated R² against the true rate {r2})")
    if raw.file_units:
        against = "the map" if spec.path is not None else "SI (no --map)"
        notes.append(f"units row on row {raw.info['units_row']} of the source read and checked "
                     f"against {against}")

    meta: dict[str, Any] = {
        "importer": IMPORTER,
        "berth_version": __version__,
        "source": str(src),
        "source_sha256": sha256_file(src),
        "source_format": raw.info,
        "map": None if spec.path is None else str(spec.path),
        "map_sha256": None if spec.path is None else sha256_file(spec.path),
        "exporter": spec.exporter,
        "mapping": mapping,
        "units": dict(spec.layout.units),
        "source_units": source_units,
        "time_offset_s": spec.time_offset,
        "derived": derived,
        "import_checks": checks,
        "window": None,
        "window_from": None,
        "notes": notes,
        "warnings": warnings,
    }
    if fmt == "csv":
        upstream = meta_path(src)
        if is_file(upstream) and upstream != src:
            try:
                meta["source_meta"] = read_meta(upstream)
            except BerthError as exc:
                notes.append(f"not carried over: {exc}")

    meta.update(with_layout({}, spec.layout))  # the layout key of an N-body trace
    trace = Trace(data, meta, src)  # meta is the trace's own: the window keys are added below
    if window is not None:
        meta["window_from"] = "--window"
        trace = trace.window(window[0], window[1], where="--window")
    elif auto_window:
        t0, info = _auto_window(src, spec, data)
        meta["window_from"] = "--auto-window"
        meta["auto_window"] = info
        notes.append(f"--auto-window: starts at t = {t0:.9g} s, the first sample where "
                     f"{info['first_column']} exceeds {info['floor_N']:.6g} N ({info['rule']})")
        trace = trace.window(t0, float(t[-1]), where="--auto-window")
    return trace
