"""Wall time per 1 ms communication step of the cooperative FMU (configs/coop.toml, every grasp
free-running: berth_assembly.c) through fmpy, beside `berth realtime`'s numba path on the same
scenario (benchmarks/README.md, "Cooperative FMU").

    python benchmarks/bench_fmu_coop.py [--steps N] [--json]

1 ms steps of 10 RK4 substeps from the first sample of the scenario's trace; fmpy:
perf_counter_ns around each fmi2DoStep (ctypes' call overhead included).
"""

from __future__ import annotations

import argparse
import json
import sys
import tempfile
import time
import zipfile
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from berthcli import api  # noqa: E402

SCENARIO = ROOT / "configs/coop.toml"


def stats(ns: np.ndarray, step: float = 1e-3) -> dict:
    return {"p50_us": float(np.percentile(ns, 50)) / 1e3,
            "p99_us": float(np.percentile(ns, 99)) / 1e3, "max_us": float(ns.max()) / 1e3,
            "overruns": int(np.count_nonzero(ns > step * 1e9)), "steps": int(ns.size)}


def fmpy_steps(steps: int) -> dict:
    """fmi2DoStep of 1 ms, ``steps`` times, through fmpy's ctypes wrapper."""
    from fmpy import instantiate_fmu, read_model_description

    with tempfile.TemporaryDirectory() as tmp:
        fmu = Path(tmp) / "coop.fmu"
        api.export_fmu_coop(fmu, SCENARIO)
        with zipfile.ZipFile(fmu) as zf:
            zf.extractall(Path(tmp) / "x")
        md = read_model_description(str(fmu))
        inst = instantiate_fmu(str(Path(tmp) / "x"), md)
        t0 = float(md.defaultExperiment.startTime)
        inst.setupExperiment(startTime=t0)
        inst.enterInitializationMode()
        inst.exitInitializationMode()
        ns = np.empty(steps, dtype=np.int64)
        clock = time.perf_counter_ns
        for i in range(steps):
            a = clock()
            inst.doStep(currentCommunicationPoint=t0 + i * 1e-3, communicationStepSize=1e-3)
            ns[i] = clock() - a
        inst.terminate()
        inst.freeInstance()
    return stats(ns)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--steps", type=int, default=100_000)
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args()
    rows = {"cooperative FMU through fmpy (doStep)": fmpy_steps(args.steps)}
    s = api.realtime(scenario=SCENARIO, steps=args.steps).summary()
    rows["berth realtime --scenario configs/coop.toml (numba)"] = {
        k: s[k] for k in ("p50_us", "p99_us", "max_us", "overruns", "steps")}
    if args.json:
        print(json.dumps(rows, indent=1))
        return
    print("| path | steps | p50 (µs) | p99 (µs) | max (µs) | overruns of 1 ms |")
    print("| --- | --- | --- | --- | --- | --- |")
    for name, r in rows.items():
        print(f"| {name} | {r['steps']} | {r['p50_us']:.2f} | {r['p99_us']:.2f} | "
              f"{r['max_us']:.1f} | {r['overruns']} |")


if __name__ == "__main__":
    main()
