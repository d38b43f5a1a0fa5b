"""Cost per 1 ms step of the cooperative composition's fixed step beside the bundled jaws step.

Both are ``berth realtime``'s loop (:func:`berthcli.realtime.time_steps`: numba's dispatch from
Python included, 10 RK4 substeps per step): the extended model free-running with the shipped
stand-in (configs/calibrated_free_joint.toml) from the first sample of mb_1mms_long.csv, and
configs/coop.toml free-running (two servicers with their arms' links, both grasps with jaws: 74
states) from the first sample of coop_c_long.csv (b's capture at 0.25 s inside the timed
steps). The two alternate in ``--rounds`` rounds of ``--steps`` steps each, so that a change
of the machine's load hits both; the ratio is of the medians over all rounds. The accuracy of
the composition against the adaptive driver over 0.5 s is printed for each ``--substeps``.

    python benchmarks/bench_coop_fixed.py [--steps 20000] [--rounds 3] [--json]
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))


def main() -> None:
    from berthcli import api
    from berthcli.api.coop_fixed import accuracy, rig
    from berthcli.realtime import time_steps

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--steps", type=int, default=20_000)
    ap.add_argument("--rounds", type=int, default=3)
    ap.add_argument("--substeps", type=int, nargs="+", default=[7, 10, 20])
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args()

    jaws = api.free_running(params=ROOT / "configs/calibrated_free_joint.toml",
                            trace=ROOT / "reference_data/mb_1mms_long.csv").setup.problem
    composed = rig(ROOT / "configs/coop.toml", ROOT / "reference_data/coop_c_long.csv")
    ns = {"jaws": [], "cooperative": []}
    for _ in range(args.rounds):
        for name, problem in (("jaws", jaws), ("cooperative", composed.problem)):
            ns[name].append(time_steps(problem, 1e-3, 10, args.steps).ns)
    rows = {}
    for name, runs in ns.items():
        all_ns = np.concatenate(runs) / 1e3
        rows[name] = {"p50_us": float(np.percentile(all_ns, 50)),
                      "p99_us": float(np.percentile(all_ns, 99)), "max_us": float(all_ns.max()),
                      "overruns": int(np.count_nonzero(all_ns > 1e3)), "steps": int(all_ns.size)}
    ratio = rows["cooperative"]["p50_us"] / rows["jaws"]["p50_us"]
    errors = {sub: accuracy(composed, 1e-3, sub).max_m for sub in args.substeps}
    if args.json:
        print(json.dumps({"rows": rows, "p50_ratio": ratio,
                          "coop_max_error_m": {str(k): v for k, v in errors.items()}}, indent=1))
        return
    print("| step | states | steps | p50 (us) | p99 (us) | max (us) | overruns of 1 ms |")
    print("| --- | --- | --- | --- | --- | --- | --- |")
    for name, problem in (("jaws", jaws), ("cooperative", composed.problem)):
        r = rows[name]
        print(f"| {name} | {problem.y0.size} | {r['steps']} | {r['p50_us']:.2f} | "
              f"{r['p99_us']:.2f} | {r['max_us']:.1f} | {r['overruns']} |")
    print(f"\ncooperative / jaws, p50: {ratio:.2f}")
    for sub, err in errors.items():
        print(f"composition, 1 ms / {sub} substeps: max error {err:.3g} m over 0.5 s")


if __name__ == "__main__":
    main()
