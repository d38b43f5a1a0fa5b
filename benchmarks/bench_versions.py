"""The compiled kernel's time per run across checkouts of berth, side by side in one run.

    python benchmarks/bench_versions.py --tree old=/tmp/berth-83b479c --tree new=. [--json]

Each tree (a checkout, e.g. ``git worktree add /tmp/berth-83b479c 83b479c``) runs in its own
interpreter with its own numba cache, in alternating rounds so that a competing load on the
machine falls on every tree alike. Timed: the kernel's own wall time (``Result.wall_s`` of
``solve(problem, "kernel")``, which excludes the JIT and the set-up) for the paper model (eq. 7)
and the extended model, each on its tree's bundled 1 mm/s scenario with its own [arm] /
[extended] values and the trace it ships (25 ms); reported: the median over rounds of each
round's median, and the steps and right-hand-side evaluations (the same work in every tree).
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
from pathlib import Path

# Runs inside each tree: the modules moved between versions, so each import is tried in turn.
PROBE = r"""
import json, sys, time, importlib
def first(*names):
    for n in names:
        try:
            return importlib.import_module(n)
        except ImportError:
            pass
    raise ImportError(names)
config = first("berthcli.io.config", "berthcli.config")
traces = first("berthcli.io.traces", "berthcli.traces")
solvers = first("berthcli.integrate.solvers", "berthcli.solvers")
simulation = first("berthcli.simulation")
root = sys.argv[1]
repeats = int(sys.argv[2])
sc = config.load_scenario(root + "/configs/paper_1mms.toml")
tr = traces.read_trace(root + "/reference_data/mb_1mms.csv")
out = {}
for model in ("paper", "extended"):
    prob = simulation.setup(sc, tr, model=model, penetration="trace").problem
    tol = sc.solver
    r = solvers.solve(prob, "kernel", tol.rtol, tol.atol, tol.max_step)
    walls = [solvers.solve(prob, "kernel", tol.rtol, tol.atol, tol.max_step).wall_s
             for _ in range(repeats)]
    walls.sort()
    out[model] = {"us": walls[len(walls) // 2] * 1e6, "steps": r.stats.get("steps"),
                  "rhs": r.stats.get("rhs_evaluations")}
print(json.dumps(out))
"""


def measure(tree: Path, cache: Path, repeats: int) -> dict:
    env = dict(os.environ, PYTHONPATH=str(tree), NUMBA_CACHE_DIR=str(cache),
               BERTH_CACHE_DIR=str(cache), NUMBA_NUM_THREADS="1")
    out = subprocess.run([sys.executable, "-c", PROBE, str(tree), str(repeats)], env=env,
                         capture_output=True, text=True, check=True)
    return json.loads(out.stdout.strip().splitlines()[-1])


def main(argv: list[str] | None = None) -> dict:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--tree", action="append", required=True, metavar="LABEL=PATH")
    ap.add_argument("--rounds", type=int, default=5)
    ap.add_argument("--repeats", type=int, default=400, help="timed runs per round")
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args(argv)
    trees = dict(t.split("=", 1) for t in args.tree)
    rows: dict[str, list[dict]] = {label: [] for label in trees}
    with tempfile.TemporaryDirectory() as tmp:
        for label, path in trees.items():  # compile once, untimed
            measure(Path(path).resolve(), Path(tmp) / label, 1)
        for _ in range(args.rounds):
            for label, path in trees.items():
                rows[label].append(measure(Path(path).resolve(), Path(tmp) / label, args.repeats))
    summary = {}
    for label, runs in rows.items():
        summary[label] = {m: {"us": statistics.median(r[m]["us"] for r in runs),
                              "steps": runs[0][m]["steps"], "rhs": runs[0][m]["rhs"]}
                          for m in ("paper", "extended")}
    if args.json:
        print(json.dumps(summary, indent=2))
    else:
        print("| tree | paper [µs / 25 ms] | steps, rhs | extended [µs / 25 ms] | steps, rhs |")
        print("| --- | ---: | --- | ---: | --- |")
        for label, s in summary.items():
            p, e = s["paper"], s["extended"]
            print(f"| {label} | {p['us']:.1f} | {p['steps']}, {p['rhs']} | {e['us']:.1f} | "
                  f"{e['steps']}, {e['rhs']} |")
    return summary


if __name__ == "__main__":
    main()
