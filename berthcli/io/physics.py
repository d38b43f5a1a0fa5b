"""Where a trace meets a scenario or a parameter file: the balances its physics must keep.

Contact and arm forces are internal to the three bodies, so under the trace's own masses the
total momentum does not move (drift about 1e-9 on the bundled traces); the target is touched
only by the clamps along their normal x, so its x momentum changes by the impulse of
fn_sx − fn_dx (least-squares factor 1.0000 ± 1e-4 on the bundled traces, R² 0.99999); and a
parameter file's contact law k·δ + c·δ̇ gives the trace's normal force on its own penetrations
(scale 1.0001 ± 1e-8). A wrong mass or a unit slip at import breaks one of them while every
number stays finite. The numerics are in :mod:`berthcli.signals.consistency`; here they become
one-line refusals (:class:`~berthcli.errors.BerthError`) and warnings naming the trace, the
file the masses or the law came from, the factor and the unit that would fit. Used by every
command that reads a trace with a scenario (:func:`berthcli.io.inputs.checked`) and by
``berth import --scenario/--params``.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from berthcli.errors import BerthError
from berthcli.io import units as units_mod
from berthcli.io.columns import CLAMPS, UNITS, VELOCITY_COLUMNS

REFUSE_FACTOR = 3.0  # the force balance this many times off 1 (either way): a unit slip
WARN_FACTOR = 1.5  # ... this many times: warned


@dataclass(frozen=True)
class Expected:
    """What a trace is held to: the bodies' masses (chaser, target, ee; kg) and where they came
    from, and optionally a contact law (``k_sx c_sx k_dx c_dx``) and its file."""

    masses: tuple[float, float, float] | None
    masses_from: str = ""
    law: Mapping[str, float] | None = None
    law_from: str = ""


Units = Mapping[str, tuple[str, str]]  # column -> (unit it was read in, where that unit came from)


def trace_units(meta: Mapping[str, Any]) -> dict[str, tuple[str, str]]:
    """The unit each column was read in, from an imported trace's meta (``mapping``), else SI
    as a canonical trace holds it; for the unit a factor points to."""
    mapping = meta.get("mapping") if isinstance(meta.get("mapping"), dict) else {}
    used = meta.get("map")
    of = f" of {Path(used).name}" if isinstance(used, str) else ""
    out = {}
    for c, si in UNITS.items():
        entry = mapping.get(c) if isinstance(mapping, dict) else None
        if isinstance(entry, dict) and isinstance(entry.get("unit"), str):
            out[c] = (entry["unit"], f"{entry.get('unit_from', 'the map')}{of}, at import")
        else:
            out[c] = (si, "a canonical trace is SI")
    return out


def _read_as(units: Units, columns: tuple[str, ...]) -> str:
    symbol, origin = units[columns[0]]
    return f"{', '.join(columns)} read as {symbol}, {origin}"


def _fits(units: Units, column: str, by: float) -> str | None:
    """The known unit ``by`` × the size of the one ``column`` was read in (None: none fits)."""
    unit = units_mod.lookup(units[column][0])
    if unit is None:
        return None
    return units_mod.fitting_unit(unit.dimension, float(unit.factor) * by)


def _percent(share: float) -> str:
    return f"{100.0 * share:.2g} %"


def check_balances(where: str, data: Mapping[str, np.ndarray], expected: Expected,
                   units: Units) -> tuple[list[str], list[str]]:
    """Refuse a trace whose momentum, force balance or contact law contradicts ``expected``;
    returns (warnings, what was checked, one phrase each, for the output)."""
    from berthcli.signals.consistency import (
        MOMENTUM_REFUSE,
        MOMENTUM_WARN,
        force_balance,
        law_check,
        momentum_drift,
        times,
    )

    warnings: list[str] = []
    checked: list[str] = []
    balance_ok = False
    if expected.masses is not None:
        m1, m2, m3 = expected.masses
        masses = (f"the masses of {expected.masses_from} (chaser {m1:g}, target {m2:g}, ee "
                  f"{m3:g} kg)")
        drift = momentum_drift(np.column_stack([data[c] for c in VELOCITY_COLUMNS]),
                               expected.masses)
        if np.isfinite(drift):
            head = (f"{where}: total momentum drifts by {_percent(drift)} over the trace under "
                    f"{masses}")
            if drift > MOMENTUM_REFUSE:
                raise BerthError(f"{head}; the trace's bodies do not have these masses")
            if drift > MOMENTUM_WARN:
                warnings.append(f"{head}; contact and arm forces are internal, so it should "
                                "stay put: are these the trace's masses?")
            checked.append(f"momentum (drift {drift:.2g})")
        fb = force_balance(data["t"], data["target_vx"], data["fn_sx"] - data["fn_dx"], m2)
        if fb.judged:
            factor = fb.factor
            off = max(factor, 1.0 / factor)
            head = (f"{where}: fn_sx − fn_dx is {times(factor)} the target's rate of change of "
                    f"momentum ({m2:g} kg of {expected.masses_from} × d target_vx/dt; fit R² "
                    f"{fb.r2:.4f})")
            if off >= REFUSE_FACTOR:
                fits = _fits(units, "fn_sx", 1.0 / factor)
                forces = ("fn_sx", "fn_dx")
                guess = (f"are fn_sx, fn_dx in {fits}? ({_read_as(units, forces)})" if fits
                         else f"is the target {m2 * factor:.4g} kg, or are the forces in "
                         "another unit?")
                raise BerthError(f"{head}: {guess}")
            if off >= WARN_FACTOR:
                warnings.append(f"{head}: too far off for noise, too close for a unit slip; is "
                                "a force column mapped to the wrong signal?")
            balance_ok = off < WARN_FACTOR
            checked.append(f"force balance ({factor:.4g})")
        else:
            checked.append("force balance (not judged: the target's x motion does not follow "
                           "the clamps)")
    if expected.law is not None:
        scales = []
        for clamp in CLAMPS:
            k, c = expected.law[f"k_{clamp}"], expected.law[f"c_{clamp}"]
            fn, pen, rate = f"fn_{clamp}", f"pen_{clamp}", f"pen_rate_{clamp}"
            lc = law_check(clamp, data[fn], data[pen], data[rate], k, c)
            if lc.refused:
                guesses = [f"{pen} in {u}" for u in [_fits(units, pen, lc.scale)] if u]
                if not balance_ok:
                    guesses += [f"{fn} in {u}" for u in [_fits(units, fn, 1.0 / lc.scale)] if u]
                reads = [_read_as(units, (pen,))] + ([] if balance_ok else
                                                     [_read_as(units, (fn,))])
                guess = (f"is {' or '.join(guesses)}? ({'; '.join(reads)})" if guesses
                         else f"a unit slip of {pen} or {fn}, or the contact law of another "
                         "trace?")
                raise BerthError(
                    f"{where}: {fn} is {times(lc.scale)} k_{clamp}·{pen} + c_{clamp}·{rate} with "
                    f"the [contact] of {expected.law_from} (k_{clamp} = {k:.4g} N/m, c_{clamp} = "
                    f"{c:.4g} N s/m; least-squares scale {lc.scale:.4g} ± {lc.stderr:.2g} over "
                    f"{lc.samples} contact samples): {guess}")
            if lc.judged:
                scales.append(f"{clamp} {lc.scale:.4g}")
        checked.append(f"contact law of {expected.law_from} ("
                       + (", ".join(scales) if scales else "not judged: too few contact samples")
                       + ")")
    return warnings, checked
