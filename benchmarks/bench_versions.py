"""The compiled kernel's time per run across checkouts of berth, side by side in one run.

    python benchmarks/bench_versions.py --tree old=/tmp/berth-83b479c --tree new=. [--json]

Each tree (a checkout, e.g. ``git worktree add /tmp/berth-83b479c 83b479c``) runs in its own
interpreter with its own numba cache, in alternating rounds so that a competing load on the
machine falls on every tree alike. Timed: the kernel's own wall time (``Result.wall_s`` of
``solve(problem, "kernel")``, which excludes the JIT and the set-up) for the paper model (eq. 7)
and the extended model, each on its tree's bundled 1 mm/s scenario with its own [arm] /
[extended] values and the trace it ships (25 ms), and the free-running stand-in
(configs/calibrated_free_joint.toml, the first 25 ms of mb_1mms_long.csv), the same with rigid
pads ([contact] pads = "rigid") and the links model (configs/calibrated_free_links.toml, the
same; "failed" in a tree without them); reported: the
median over rounds of each round's median, and the steps and right-hand-side evaluations (the
same work in every tree).

Each interpreter runs with its tree as the current folder, so that ``python -c`` imports that
tree's berthcli (the current folder comes before PYTHONPATH and any installed copy).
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
root, repeats, model = sys.argv[1], int(sys.argv[2]), sys.argv[3]
FREE = {"free": ("free_running", "calibrated_free_joint"),
        "rigid": ("free_running", "calibrated_free_joint"),
        "links": ("free_running_links", "calibrated_free_links")}
if model in FREE:  # a shipped free-running model over the first 25 ms of its trace
    import pathlib, tempfile
    from berthcli import api
    trace = traces.read_trace(root + "/reference_data/mb_1mms_long.csv")
    name, params = FREE[model]
    scenario = f"{root}/configs/{name}.toml"
    if model == "rigid":  # the stand-in with [contact] pads = "rigid"
        text = pathlib.Path(scenario).read_text().replace('"../', f'"{root}/')
        scenario = pathlib.Path(tempfile.mkdtemp()) / "rigid.toml"
        scenario.write_text(text.replace('penetration = "model"',
                                         'penetration = "model"\npads = "rigid"'))
    kw = dict(trace=trace.path, scenario=scenario,
              params=f"{root}/configs/{params}.toml", penetration="model",
              t_end=float(trace.t[0]) + 0.025)
    r = api.simulate(**kw).result
    walls = sorted(api.simulate(**kw).result.wall_s for _ in range(repeats))
    print(json.dumps({"us": walls[len(walls) // 2] * 1e6, "steps": r.stats.get("steps"),
                      "rhs": r.stats.get("rhs_evaluations")}))
    sys.exit(0)
sc = config.load_scenario(root + "/configs/paper_1mms.toml")
tr = traces.read_trace(root + "/reference_data/mb_1mms.csv")
prob = simulation.setup(sc, tr, model=model).problem  # the trace's penetrations
tol = sc.solver
r = solvers.solve(prob, "kernel", tol.rtol, tol.atol, tol.max_step)
walls = sorted(solvers.solve(prob, "kernel", tol.rtol, tol.atol, tol.max_step).wall_s
               for _ in range(repeats))
print(json.dumps({"us": walls[len(walls) // 2] * 1e6, "steps": r.stats.get("steps"),
                  "rhs": r.stats.get("rhs_evaluations")}))
"""
MODELS = ("paper", "extended", "free", "rigid", "links")


def measure(tree: Path, cache: Path, repeats: int, model: str) -> dict | None:
    """One interpreter's median kernel time on ``model``; None when the tree fails (three
    tries: an old tree may crash now and then, 83b479c's extended kernel on today's numba)."""
    env = dict(os.environ, PYTHONPATH=str(tree), NUMBA_CACHE_DIR=str(cache),
               BERTH_CACHE_DIR=str(cache), NUMBA_NUM_THREADS="1")
    for _ in range(3):
        out = subprocess.run([sys.executable, "-c", PROBE, str(tree), str(repeats), model],
                             env=env, cwd=tree, capture_output=True, text=True)
        if out.returncode == 0:
            return json.loads(out.stdout.strip().splitlines()[-1])
        print(f"{tree} {model}: the probe failed ({out.returncode}): "
              f"{out.stderr.strip()[-300:]}", file=sys.stderr)
    return None


def main(argv: list[str] | None = None) -> dict:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--tree", action="append", required=True, metavar="LABEL=PATH")
    ap.add_argument("--rounds", type=int, default=5)
    ap.add_argument("--repeats", type=int, default=400, help="timed runs per round")
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args(argv)
    trees = dict(t.split("=", 1) for t in args.tree)
    rows: dict[str, dict[str, list[dict]]] = {t: {m: [] for m in MODELS} for t in trees}
    with tempfile.TemporaryDirectory() as tmp:
        for label, path in trees.items():  # compile once, untimed
            for m in MODELS:
                measure(Path(path).resolve(), Path(tmp) / label, 1, m)
        for _ in range(args.rounds):
            for label, path in trees.items():
                for m in MODELS:
                    got = measure(Path(path).resolve(), Path(tmp) / label, args.repeats, m)
                    if got is not None:
                        rows[label][m].append(got)
    summary = {}
    for label, by_model in rows.items():
        summary[label] = {m: {"us": statistics.median(r["us"] for r in runs) if runs else None,
                              "steps": runs[0]["steps"] if runs else None,
                              "rhs": runs[0]["rhs"] if runs else None, "rounds": len(runs)}
                          for m, runs in by_model.items()}
    if args.json:
        print(json.dumps(summary, indent=2))
    else:
        print("| tree | paper [µs / 25 ms] | steps, rhs | extended [µs / 25 ms] | steps, rhs | "
              "free-running [µs / 25 ms] | steps, rhs | rigid pads [µs / 25 ms] | steps, rhs | "
              "links [µs / 25 ms] | steps, rhs |")
        print("| --- | ---: | --- | ---: | --- | ---: | --- | ---: | --- | ---: | --- |")
        def cell(r: dict) -> str:
            return "failed" if r["us"] is None else f"{r['us']:.1f}"

        for label, s in summary.items():
            print(f"| {label} | " + " | ".join(f"{cell(r)} | {r['steps']}, {r['rhs']}"
                                             for r in (s[m] for m in MODELS)) + " |")
    return summary


if __name__ == "__main__":
    main()
