"""The mission timeline of the paper's hybrid framework (paper Section 1; docs/formats.md).

:func:`load_mission` reads a mission TOML, :func:`run_mission` simulates approach, arm phase,
contact (LPM), berthing, unberthing and departure as one continuous timeline, and
:func:`write_outputs` writes the trace, event log, summary and figures. :func:`run_and_write`
does all three for ``berth mission``.
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

from berthcli.io.atomic import check_owned
from berthcli.mission.config import BODY_TO_LVLH, MissionConfig, load_mission
from berthcli.mission.output import FILES, realtime_table, write_outputs
from berthcli.mission.records import DISTANCE_DEFINITION, PHASES, MissionResult, distances, momentum
from berthcli.mission.timeline import run_mission

__all__ = [
    "BODY_TO_LVLH", "DISTANCE_DEFINITION", "FILES", "PHASES", "MissionConfig", "MissionResult",
    "default_out", "distances", "load_mission", "momentum", "realtime_table", "run_and_write",
    "run_mission", "write_outputs",
]  # fmt: skip


def default_out(cfg: MissionConfig) -> Path:
    """``results/mission_<name>/`` under the current folder (the name made a safe file name)."""
    from berthcli.io.targets import safe_name

    return Path("results") / f"mission_{safe_name(cfg.name)}"


def run_and_write(
    mission: MissionConfig | Path | str, out: Path | str | None = None,
    log: Callable[[str], None] | None = None,
) -> tuple[MissionResult, Path]:
    """Run and write a mission (``berth mission``; loaded first when a path); returns the
    result and the folder.

    Nothing is written unless the whole run succeeds (the folder is swapped in atomically).
    """
    cfg = mission if isinstance(mission, MissionConfig) else load_mission(mission)
    target = Path(out) if out is not None else default_out(cfg)
    check_owned("--out", target)
    result = run_mission(cfg, log=log)
    write_outputs(result, target)
    return result, target
