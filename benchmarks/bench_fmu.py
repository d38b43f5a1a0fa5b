"""Wall time per 1 ms communication step: the FMU's C model in a tiny C host, the FMU through
fmpy, and `berth realtime`'s numba path, side by side (benchmarks/README.md).

The extended model free-running from the first sample of reference_data/mb_1mms_long.csv,
1 ms steps of 10 RK4 substeps, 1e5 steps each:

- C host (benchmarks/fmu_host.c): berth_advance timed with clock_gettime in C, nothing else;
- fmpy: fmi2DoStep through fmpy's ctypes wrapper (instantiate_fmu), perf_counter_ns around
  each call (ctypes' call overhead included);
- numba: berth realtime's figure (perf_counter_ns around the compiled one-step function).

    python benchmarks/bench_fmu.py [--steps N] [--rt] [--load N] [--pads rigid]
                                   [--substeps N] [--json]

``--rt``: the C host and berth realtime run their loops as a rig's task (SCHED_FIFO 80, one
CPU, locked memory: berthcli/scheduling.py; refusals on stderr); ``--load N``: N busy
processes compete for the CPUs during every measurement (berth's own, stopped after);
``--pads rigid``: the stand-in with rigid pads (configs/free_running.toml with [contact] pads =
"rigid"), ``--substeps``: RK4 substeps per 1 ms step (default 10).
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
import time
import zipfile
from dataclasses import replace
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "benchmarks"))

from free_cases import free_params  # noqa: E402

from berthcli import api  # noqa: E402
from berthcli.fmu.export import compiler  # noqa: E402
from berthcli.io.config import load_scenario  # noqa: E402
from berthcli.scheduling import cpu_load  # noqa: E402

TRACE = ROOT / "reference_data/mb_1mms_long.csv"


def stats(ns: np.ndarray, step: float = 1e-3) -> dict:
    return {"p50_us": float(np.percentile(ns, 50)) / 1e3,
            "p99_us": float(np.percentile(ns, 99)) / 1e3, "max_us": float(ns.max()) / 1e3,
            "overruns": int(np.count_nonzero(ns > step * 1e9)), "steps": int(ns.size)}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--steps", type=int, default=100_000)
    ap.add_argument("--rt", action="store_true")
    ap.add_argument("--load", type=int, default=0)
    ap.add_argument("--pads", choices=("compliant", "rigid"), default="compliant")
    ap.add_argument("--substeps", type=int, default=10)
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args()
    with cpu_load(args.load):
        rows = measure(args)
    if args.json:
        print(json.dumps(rows, indent=2))
        return
    how = (f", {args.pads} pads, {args.substeps} substeps" + (", --rt" if args.rt else "")
           + (f", {args.load} busy processes" if args.load else ""))
    print(f"| path{how} | steps | p50 (us) | p99 (us) | max (us) | overruns of 1 ms |")
    print("| --- | --- | --- | --- | --- | --- |")
    for name, r in rows.items():
        print(f"| {name} | {r['steps']} | {r['p50_us']:.2f} | {r['p99_us']:.2f} | "
              f"{r['max_us']:.1f} | {r['overruns']} |")


def measure(args: argparse.Namespace) -> dict:
    """The three paths' step times (the load, when asked, already running)."""
    params = free_params()["extended"]
    scenario = load_scenario(ROOT / "configs/free_running.toml")
    scenario = replace(scenario, contact=replace(scenario.contact, pads=args.pads))
    run = dict(trace=TRACE, scenario=scenario, params=params, model="extended",
               substeps=args.substeps)
    rows = {}
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        fmu = tmp / "berth.fmu"
        api.export_fmu(fmu, **run)
        with zipfile.ZipFile(fmu) as zf:
            zf.extractall(tmp / "x")
        host = tmp / "host"
        subprocess.run([compiler(), "-O2", "-ffp-contract=off", f"-I{tmp / 'x/sources'}",
                        str(ROOT / "benchmarks/fmu_host.c"), str(tmp / "x/sources/berth_model.c"),
                        "-o", str(host), "-lm"], check=True)
        out = subprocess.run([str(host), str(args.steps), *(["rt"] if args.rt else [])],
                             capture_output=True, text=True, check=True)
        for line in out.stderr.splitlines():
            if line.startswith("refused:"):
                print(f"C host {line}", file=sys.stderr)
        rows["FMU C model, C host"] = stats(np.array(out.stdout.split(), dtype=np.int64))
        from fmpy import instantiate_fmu, read_model_description

        md = read_model_description(str(fmu))
        inst = instantiate_fmu(str(tmp / "x"), md)
        t0 = float(md.defaultExperiment.startTime)
        inst.setupExperiment(startTime=t0)
        inst.enterInitializationMode()
        inst.exitInitializationMode()
        ns = np.empty(args.steps, dtype=np.int64)
        clock = time.perf_counter_ns
        for i in range(args.steps):
            a = clock()
            inst.doStep(currentCommunicationPoint=t0 + i * 1e-3, communicationStepSize=1e-3)
            ns[i] = clock() - a
        inst.terminate()
        inst.freeInstance()
        rows["FMU through fmpy (doStep)"] = stats(ns)
    rt = api.realtime(**run, steps=args.steps, rt=args.rt)
    for line in rt.warnings:
        print(line, file=sys.stderr)
    s = rt.summary()
    rows["berth realtime (numba)"] = {k: s[k] for k in ("p50_us", "p99_us", "max_us",
                                                        "overruns", "steps")}
    return rows


if __name__ == "__main__":
    main()
