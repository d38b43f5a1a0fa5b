"""Benchmark calibration on the bundled multibody traces (benchmarks/README.md, issue 6).

For each bundled case (1 and 3 mm/s, 25 ms windows): the default calibration (60 particles,
stall window 20, least-squares polish) and, for the benchmarks/README.md bar, a fixed budget of 60
particles x 200 iterations (a stall window longer than the run, so it cannot stop early).
Wall times exclude the JIT compile, which is measured separately in a fresh interpreter with an
empty numba cache. The free-running stand-in's calibration (the README's command) is also broken
down by compiled batch: (rows, samples) of each call, the calls, their wall time and the
integration steps they took (where its time goes: the swarm over 25 ms, the polish's Jacobians
and steps over 0.5 s).

    python benchmarks/bench_calibrate.py [--json]
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from collections import defaultdict
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from bench_lpm import jit_compile_seconds  # noqa: E402

from berthcli import api  # noqa: E402
from berthcli.fit.calibrate import calibrate, fit_quality, with_contact  # noqa: E402
from berthcli.integrate import driver  # noqa: E402
from berthcli.integrate.driver import compile_kernel  # noqa: E402
from berthcli.io.inputs import scenario_and_params, scenario_trace  # noqa: E402


def main(argv: list[str] | None = None) -> dict:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args(argv)
    compile_kernel("paper")
    cases = {}
    for case in ("1mms", "3mms"):
        sc, _ = scenario_and_params(ROOT / f"configs/paper_{case}.toml", None)
        refs = [scenario_trace(sc)]
        sc, _ = with_contact(sc, refs, None)
        default = calibrate(sc, refs)
        fixed = calibrate(sc, refs, iterations=200, stall=10_000, polish=False)  # never stalls
        r2 = fit_quality(sc, refs[0], default.arm)
        cases[case] = {
            "arm": {"k": list(default.arm.k), "c": list(default.arm.c)},
            "at_bounds": default.at_bounds,
            "cost": default.cost,
            "iterations": default.iterations,
            "evaluations": default.evaluations,
            "stopped_by": default.stopped_by,
            "wall_s": default.wall_s,
            "mean_r2_position": float(np.nanmean(r2[:9])),
            "r2_position": [None if np.isnan(v) else float(v) for v in r2[:9]],
            "fixed_200_iterations_wall_s": fixed.wall_s,
            "fixed_200_iterations_evaluations": fixed.evaluations,
        }
    # the free-running stand-in: the README's command (swarm over 25 ms, polish over 0.5 s)
    with batches_counted() as batches:
        free = api.calibrate([ROOT / f"reference_data/mb_{c}_long.csv" for c in ("1mms", "3mms")],
                             scenario=ROOT / "configs/free_running.toml", stages=(0.025, 0.5))
    summary = {"cases": cases, "free_joint": {
        "wall_s": free.calibration.wall_s, "iterations": free.calibration.iterations,
        "evaluations": free.calibration.evaluations, "cost": free.calibration.cost,
        "batches": batches}, "jit_compile_s": jit_compile_seconds()}
    if args.json:
        print(json.dumps(summary, indent=2))
    else:
        for name, c in cases.items():
            print(f"{name}: {c['iterations']} iterations, {c['evaluations']} evaluations, "
                  f"{c['wall_s']:.2f} s (stopped by {c['stopped_by']}); mean position R² "
                  f"{c['mean_r2_position']:.4f}; 60 x 200 iterations: "
                  f"{c['fixed_200_iterations_wall_s']:.2f} s")
            print(f"   k = {np.round(c['arm']['k'], 1)} N/m, c = {np.round(c['arm']['c'], 1)} "
                  f"N s/m, on bounds: {c['at_bounds']}")
        f = summary["free_joint"]
        print(f"free-running stand-in (--stages 0.025,0.5, both long traces): {f['wall_s']:.1f} s, "
              f"{f['iterations']} iterations, {f['evaluations']} evaluations")
        print("| rows | samples | calls | wall (s) | steps | µs per step |\n| ---: | ---: | ---: "
              "| ---: | ---: | ---: |")
        for b in f["batches"]:
            print(f"| {b['rows']} | {b['samples']} | {b['calls']} | {b['wall_s']:.2f} | "
                  f"{b['steps']} | {1e6 * b['wall_s'] / max(b['steps'], 1):.2f} |")
        print(f"JIT compile (excluded above): {summary['jit_compile_s']:.1f} s")
    return summary


@contextmanager
def batches_counted() -> Iterator[list[dict]]:
    """Count every compiled batch (``driver.run_batch``) inside the block by (rows, samples):
    the list yielded is filled with one row per shape when the block ends."""
    rows: list[dict] = []
    tally: dict = defaultdict(lambda: [0, 0.0, 0])
    original = driver.run_batch

    def counted(P, *args, **kwargs):
        start = time.perf_counter()
        out, stats, status = original(P, *args, **kwargs)
        entry = tally[(np.atleast_2d(P).shape[0], len(args[1]))]
        entry[0] += 1
        entry[1] += time.perf_counter() - start
        entry[2] += int(stats[:, 0].sum() + stats[:, 1].sum())  # accepted and rejected
        return out, stats, status

    driver.run_batch = counted
    try:
        yield rows
    finally:
        driver.run_batch = original
        rows.extend({"rows": r, "samples": n, "calls": c, "wall_s": w, "steps": st}
                    for (r, n), (c, w, st) in sorted(tally.items()))


if __name__ == "__main__":
    main()
