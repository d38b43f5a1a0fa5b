"""The canonical trace's columns and their SI units (docs/formats.md, "Trace CSV"): time, the
three bodies' positions and velocities, the two clamps' force, penetration and its rate, and
the optional angular velocities."""

from __future__ import annotations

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
# optional: the bodies' angular velocities (world axes), per body all three or none; a run reads
# only their first sample, the start state's rotation rates (docs/formats.md)
RATE_COLUMNS = tuple(f"{b}_w{a}" for b in BODIES for a in AXES)
UNITS = {"t": "s"} | dict.fromkeys(POSITION_COLUMNS + PEN_COLUMNS, "m")
UNITS |= dict.fromkeys(VELOCITY_COLUMNS + PEN_RATE_COLUMNS, "m/s")
UNITS |= dict.fromkeys(FORCE_COLUMNS, "N")
UNITS |= dict.fromkeys(RATE_COLUMNS, "rad/s")
