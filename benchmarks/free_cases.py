"""The free-running cases the fixed-step and FMU benchmarks run (benchmarks/README.md).

Both LPMs, each with its free-running calibration on the bundled model's traces (a parameter
file whose ``[calibration]`` records ``penetration = "model"`` and ``mb_*`` traces); while a
model has none shipped, its trace-calibrated file stands in with the record dropped (a file
without a record may run with any source), so the benchmarks run before and after the
free-running calibrations land. Every bundled 0.5 s trace gives the initial state.
"""

from __future__ import annotations

import tempfile
import tomllib
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
TRACES = sorted((ROOT / "reference_data").glob("mb_*_long.csv"))
STAND_INS = {"paper": "calibrated_1mms.toml", "extended": "calibrated_extended_joint.toml"}


def free_params(folder: Path | None = None) -> dict[str, Path]:
    """One parameter file per model: a shipped free-running calibration, else the stand-in
    without its record, written into ``folder`` (default: a temporary one)."""
    found: dict[str, Path] = {}
    for path in sorted((ROOT / "configs").glob("calibrated*.toml")):
        record = tomllib.loads(path.read_text()).get("calibration", {})
        bundled = all(Path(t).name.startswith("mb_") for t in record.get("traces", ["?"]))
        if (record.get("penetration") == "model" and record.get("model") in STAND_INS
                and bundled):  # not calibrated_foreign.toml: another multibody model's
            found.setdefault(record["model"], path)
    folder = Path(folder or tempfile.mkdtemp(prefix="berth-free-"))
    for model, name in STAND_INS.items():
        if model not in found:
            text = (ROOT / "configs" / name).read_text()
            stand_in = folder / f"standin_{model}.toml"
            stand_in.write_text(text.split("[calibration]")[0])
            found[model] = stand_in
    return found
