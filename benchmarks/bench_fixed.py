"""Accuracy of the fixed-step scheme (``--solver fixed``) per (step, substeps) pair.

For both LPMs free-running (benchmarks/free_cases.py) from the first sample of every bundled
0.5 s trace: the max error, at the communication points over 0.5 s, of the bodies' positions
and of the deformation coordinates (ee - chaser, target - ee) against the adaptive kernel at
rtol 1e-10, atol 1e-14 (:func:`berthcli.realtime.accuracy`); the worst over the cases, with
h * rate of the stiffest mode (the jaws' pad mode; with ``--pads rigid`` the stand-in with
rigid pads, whose fastest mode is the arm's or the grasp's) at the substep. Prints a markdown
table.

    python benchmarks/bench_fixed.py [--pads rigid] [--json]
"""

from __future__ import annotations

import argparse
import json
import sys
from dataclasses import replace
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "benchmarks"))

from free_cases import TRACES, free_params  # noqa: E402

from berthcli import api  # noqa: E402
from berthcli.io.config import load_scenario  # noqa: E402
from berthcli.models import compiled  # noqa: E402
from berthcli.realtime import accuracy  # noqa: E402

PAIRS = [(step, n) for step in (5e-4, 1e-3, 2e-3) for n in (2, 4, 5, 8, 10, 20, 50)]
RIGID_PAIRS = [(1e-3, n) for n in (1, 2, 3, 4, 5, 10)]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--pads", choices=("compliant", "rigid"), default="compliant")
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args()
    params = free_params()
    scenario = load_scenario(ROOT / "configs/free_running.toml")
    scenario = replace(scenario, contact=replace(scenario.contact, pads=args.pads))
    problems = {(model, trace.stem): api.free_running(trace=trace, params=path, model=model,
                                                      scenario=scenario).setup.problem
                for model, path in params.items() for trace in TRACES}
    rows = []
    for step, n in (PAIRS if args.pads == "compliant" else RIGID_PAIRS):
        for model in params:
            worst_pos = worst_def = 0.0
            rate = 0.0
            for (m, _), prob in problems.items():
                if m != model:
                    continue
                acc = accuracy(prob, step, n)
                worst_pos = max(worst_pos, acc.position_m)
                worst_def = max(worst_def, acc.deformation_m)
                rate = compiled(prob.model).stiffest_rate(prob.p)[1]
            rows.append({"model": model, "step_s": step, "substeps": n,
                         "h_rate": step / n * rate, "position_m": worst_pos,
                         "deformation_m": worst_def})
    if args.json:
        print(json.dumps({"params": {m: str(p) for m, p in params.items()},
                          "traces": [t.name for t in TRACES], "rows": rows}, indent=2))
        return
    print(f"cases: {', '.join(t.name for t in TRACES)}; params: "
          f"{', '.join(f'{m} {p.name}' for m, p in params.items())}\n")
    print("| step (s) | substeps | substep (s) | h x fastest rate | model | max position error (m) "
          "| max deformation error (m) |")
    print("| --- | --- | --- | --- | --- | --- | --- |")
    for r in rows:
        mark = "" if max(r["position_m"], r["deformation_m"]) <= 1e-6 else " (> 1e-6)"
        print(f"| {r['step_s']:g} | {r['substeps']} | {r['step_s'] / r['substeps']:.3g} | "
              f"{r['h_rate']:.2f} | {r['model']} | {r['position_m']:.2g}{mark} | "
              f"{r['deformation_m']:.2g} |")


if __name__ == "__main__":
    main()
