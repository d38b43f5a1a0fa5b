"""The composed LPM's compiled bundle against the extended model's own, side by side.

The bundled composition (chaser, arm, grasp, target: ``assembly.from_extended``) and the extended
bundle run through the one driver on the bundled 1 mm/s trace (25 ms, trace-driven, rtol 1e-6),
with the diagonal and with the matrix arm, alternating in rounds; and the cooperative case
(configs/coop.toml on coop_a, 25 ms and 0.5 s). Prints µs per run (median of the rounds), steps
and right-hand sides.

    python benchmarks/bench_assembly.py [--rounds 5] [--runs 50]
"""

from __future__ import annotations

import argparse
import statistics
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from berthcli.fit import coop  # noqa: E402
from berthcli.integrate import assembled, driver  # noqa: E402
from berthcli.io.config import load_scenario  # noqa: E402
from berthcli.io.coop_model import load_coop_model  # noqa: E402
from berthcli.io.traces import read_trace  # noqa: E402
from berthcli.models import extended as ext  # noqa: E402
from berthcli.models.assembly import from_extended  # noqa: E402
from berthcli.models.params import ExtendedArm  # noqa: E402
from berthcli.simulation import setup  # noqa: E402

ARMS = {
    "diagonal": ("configs/paper_1mms.toml", ExtendedArm.of(
        K_t=(8e4, 2.5e5, 6e4), C_t=(300.0, 2.0e3, 900.0), K_r=(1.2e4, 3.0e3, 6.0e3),
        C_r=(40.0, 5.0, 60.0), K_g=(1e3, 2e3, 3e3), C_g=(4.0, 5.0, 6.0))),
    "matrix": ("configs/free_running.toml", ExtendedArm.of(
        K_scale=(0.8, 1.2, 0.5, 1.5, 0.9, 1.1), C_scale=(1.0, 0.7, 1.3, 0.6, 1.0, 2.0),
        K_g=(1e3, 2e3, 3e3), C_g=(4.0, 5.0, 6.0))),
}


def _timed(call, runs: int) -> float:
    start = time.perf_counter()
    for _ in range(runs):
        call()
    return (time.perf_counter() - start) / runs * 1e6


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--rounds", type=int, default=5)
    ap.add_argument("--runs", type=int, default=50)
    args = ap.parse_args()
    trace = read_trace(ROOT / "reference_data/mb_1mms.csv")
    rows = []
    for arm_name, (scenario, arm) in ARMS.items():
        pr = setup(load_scenario(ROOT / scenario), trace, model="extended", extended_arm=arm,
                   penetration="trace").problem
        law = ext.BUNDLE.clamp_law(pr.p)
        bundle, p, pen_t, pen_d, pen_r = assembled.compiled_inputs(
            from_extended(pr.p), [(*law, pr.pen_t, pr.pen_d, pr.pen_r)], pr.t[0])
        calls = {
            "extended bundle": lambda pr=pr: driver.run(pr.p, pr.y0, pr.t, pr.pen_t, pr.pen_d,
                                                        pr.pen_r, model="extended"),
            "composition": lambda pr=pr, b=bundle, p=p, t=pen_t, d=pen_d, r=pen_r:
                driver.run(p, pr.y0, pr.t, t, d, r, model=b),
        }
        times = {k: [] for k in calls}
        for _ in range(args.rounds):
            for name, call in calls.items():
                times[name].append(_timed(call, args.runs))
        for name, call in calls.items():
            stats = call()[1]
            rows.append((f"bundled 1 mm/s 25 ms, {arm_name} arm", name,
                         statistics.median(times[name]), stats))
    model = load_coop_model(ROOT / "configs/coop.toml")
    long = read_trace(ROOT / "reference_data/coop_a_long.csv")
    for label, duration in (("25 ms", 0.025), ("0.5 s", None)):
        case = coop.case_of(model, long, duration)
        a = coop.assembly_of(model, case.captures)
        bundle, p, pen_t, pen_d, pen_r = assembled.compiled_inputs(a, case.clamps, case.t[0])

        def call(case=case, b=bundle, p=p, t=pen_t, d=pen_d, r=pen_r):
            return driver.run(p, case.y0, case.t, t, d, r, rtol=model.rtol, atol=model.atol,
                              max_step=model.max_step, model=b)

        call()
        runs = max(1, args.runs // (1 if duration else 10))
        t_us = statistics.median(_timed(call, runs) for _ in range(args.rounds))
        rows.append((f"coop_a {label}, 5 bodies 2 grasps", "composition", t_us, call()[1]))
    print("| case | bundle | µs per run | steps | rhs |")
    print("| --- | --- | ---: | ---: | ---: |")
    for case, name, t_us, stats in rows:
        print(f"| {case} | {name} | {t_us:.1f} | {stats['steps']} | "
              f"{stats['rhs_evaluations']} |")


if __name__ == "__main__":
    main()
