"""Benchmark the LPM solvers side by side in one run (benchmarks/README.md, issue 3 item 5).

Case: the paper's 1 mm/s scenario (Table 4 arm, Table 5 contact) following the penetrations of
the bundled MuJoCo trace reference_data/mb_1mms.csv, 0.025 s simulated, the scenario's solver
tolerances for every solver. For each solver: median wall time per simulation over repeats, RHS
evaluations, real-time factor (simulated / wall), and its error against fixed-step RK4 at
0.25 us (positions within 1e-3 of each channel's range and velocities within 1e-2 count as
"ok", the tolerance of the tests). Then the kernel alone, single and per particle in a
60-particle batch, the kernel / LSODA ratio, the JIT compile time (measured in a subprocess with
an empty numba cache) and, when mujoco is installed, the multibody model's wall time per
simulated second beside the kernel's. The extended model (docs/models.md) runs with its shipped
1 mm/s calibration (the scenario's first params_extended).

    python benchmarks/bench_lpm.py [--json] [--repeats N]
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from berthcli.integrate import driver  # noqa: E402
from berthcli.integrate.solvers import SOLVERS, solve, warm_up  # noqa: E402
from berthcli.io.config import load_scenario  # noqa: E402
from berthcli.io.param_files import load_params  # noqa: E402
from berthcli.io.traces import read_trace  # noqa: E402
from berthcli.models.params import arm_batch  # noqa: E402
from berthcli.simulation import setup  # noqa: E402


def median_time(fn, repeats: int, min_total: float = 0.2) -> float:
    """Median wall time of ``fn()``, repeating at least ``repeats`` times and ``min_total`` s."""
    times = []
    start = time.perf_counter()
    while len(times) < repeats or time.perf_counter() - start < min_total:
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return float(np.median(times))


def jit_compile_seconds() -> float:
    """First kernel call in a fresh interpreter with an empty numba cache: the real compile."""
    code = (
        "import time; t = time.perf_counter(); from berthcli.integrate import driver; "
        "driver.compile_kernel('paper'); print(time.perf_counter() - t)"
    )
    with tempfile.TemporaryDirectory() as cache:
        env = dict(os.environ, NUMBA_CACHE_DIR=cache, PYTHONPATH=str(ROOT))
        out = subprocess.run(
            [sys.executable, "-c", code], env=env, capture_output=True, text=True, check=True
        )
    return float(out.stdout.strip().splitlines()[-1])


def errors(y: np.ndarray, ref: np.ndarray) -> tuple[float, float]:
    """Largest error relative to each channel's range: positions, velocities."""
    span = np.ptp(ref, axis=0)
    rel = np.abs(y - ref).max(axis=0) / np.where(span > 0, span, 1.0)
    return float(rel[:9].max()), float(rel[9:].max())


def multibody_seconds_per_second(scenario) -> float | None:
    """MuJoCo wall time per simulated second on the same scenario (rollout, dt = 1e-5 s)."""
    try:
        from berthcli.multibody.generate import run, sampling
    except ImportError:
        return None
    duration = 0.025
    r = run(scenario, duration, sampling())
    return r.wall_s / duration


def main(argv: list[str] | None = None) -> dict:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--json", action="store_true", help="print one JSON object")
    ap.add_argument("--repeats", type=int, default=7)
    args = ap.parse_args(argv)

    scenario = load_scenario(ROOT / "configs/paper_1mms.toml")
    trace = read_trace(ROOT / "reference_data/mb_1mms.csv")
    prob = setup(scenario, trace).problem
    tol = scenario.solver
    sim_s = float(prob.t[-1] - prob.t[0])
    ref = solve(prob, "rk4").y

    rows = []
    for name in SOLVERS:
        warm_up(name, prob)
        result = solve(prob, name, tol.rtol, tol.atol, tol.max_step)
        wall = median_time(lambda n=name: solve(prob, n, tol.rtol, tol.atol, tol.max_step),
                           args.repeats)
        pos, vel = errors(result.y, ref)
        rows.append({
            "name": name, "wall_us": wall * 1e6, "rhs_evaluations":
            result.stats.get("rhs_evaluations"), "realtime_factor": sim_s / wall,
            "pos_err": pos, "vel_err": vel, "ok": pos <= 1e-3 and vel <= 1e-2,
        })  # fmt: skip

    kargs = (prob.p, prob.y0, prob.t, prob.pen_t, prob.pen_d, prob.pen_r)
    kernel_s = median_time(
        lambda: driver.run(*kargs, tol.rtol, tol.atol, tol.max_step), 2000, min_total=1.0
    )
    rng = np.random.default_rng(1)
    lo = np.array(scenario.calibration.lower) * scenario.calibration.scale
    hi = np.array(scenario.calibration.upper) * scenario.calibration.scale
    batch = arm_batch(scenario.lpm_params(), rng.uniform(lo, hi, size=(60, 6)))
    driver.run_batch(batch, *kargs[1:], tol.rtol, tol.atol, tol.max_step)
    batch_s = median_time(
        lambda: driver.run_batch(batch, *kargs[1:], tol.rtol, tol.atol, tol.max_step), 50
    )
    shipped = load_params(scenario.params_extended[0])  # the shipped 1 mm/s calibration
    ext = setup(scenario, trace, model="extended", extended_arm=shipped.extended).problem
    eargs = (ext.p, ext.y0, ext.t, ext.pen_t, ext.pen_d, ext.pen_r)
    warm_up("kernel", ext)
    extended_s = median_time(
        lambda: driver.run(*eargs, tol.rtol, tol.atol, tol.max_step, model="extended"), 200
    )
    ext_batch = np.repeat(ext.p[None, :], 60, axis=0)
    ext_batch_s = median_time(
        lambda: driver.run_batch(ext_batch, *eargs[1:], tol.rtol, tol.atol, tol.max_step,
                                 model="extended"), 10
    )
    lsoda = next(r for r in rows if r["name"] == "ode113")
    mb = multibody_seconds_per_second(scenario)
    summary = {
        "case": "paper_1mms on reference_data/mb_1mms.csv penetrations, Table 4/5 parameters",
        "sim_s": sim_s,
        "tolerances": {"rtol": tol.rtol, "atol": tol.atol, "max_step": tol.max_step},
        "solvers": rows,
        "kernel_us_per_sim": kernel_s * 1e6,
        "kernel_realtime_factor": sim_s / kernel_s,
        "lsoda_us_per_sim": lsoda["wall_us"],
        "kernel_vs_lsoda": lsoda["wall_us"] / (kernel_s * 1e6),
        "batch60_us_per_particle": batch_s / 60 * 1e6,
        "extended_kernel_us_per_sim": extended_s * 1e6,
        "extended_batch60_us_per_particle": ext_batch_s / 60 * 1e6,
        "jit_compile_s": jit_compile_seconds(),
        "multibody_wall_s_per_sim_s": mb,
        "kernel_wall_s_per_sim_s": kernel_s / sim_s,
        "cpu_count": os.cpu_count(),
    }
    if args.json:
        print(json.dumps(summary, indent=2))
    else:
        print_table(summary)
    return summary


def print_table(s: dict) -> None:
    print(f"LPM solvers, {s['case']}; {s['sim_s']:.3f} s simulated; tolerances {s['tolerances']}")
    print(f"{'solver':8s} {'wall/sim':>12s} {'RHS':>6s} {'x real time':>12s} "
          f"{'pos err':>9s} {'vel err':>9s}  ok")
    for r in s["solvers"]:
        print(f"{r['name']:8s} {r['wall_us']:10.1f}us {r['rhs_evaluations']:6d} "
              f"{r['realtime_factor']:12.1f} {r['pos_err']:9.1e} {r['vel_err']:9.1e}  "
              f"{'yes' if r['ok'] else 'NO'}")
    print(f"kernel single: {s['kernel_us_per_sim']:.1f} us per simulation = "
          f"{s['kernel_realtime_factor']:.0f}x faster than real time")
    print(f"kernel batch of 60: {s['batch60_us_per_particle']:.1f} us per particle "
          f"({s['cpu_count']} cores)")
    print(f"kernel vs ode113 (LSODA): {s['kernel_vs_lsoda']:.0f}x faster")
    print(f"extended model (docs/models.md), kernel: {s['extended_kernel_us_per_sim']:.1f} us per "
          f"simulation; {s['extended_batch60_us_per_particle']:.1f} us per particle in a batch "
          f"of 60")
    print(f"JIT compile (empty cache, subprocess): {s['jit_compile_s']:.1f} s")
    if s["multibody_wall_s_per_sim_s"] is not None:
        print(f"multibody (MuJoCo rollout): {s['multibody_wall_s_per_sim_s']:.2f} s wall per "
              f"simulated s; LPM kernel: {s['kernel_wall_s_per_sim_s'] * 1e3:.2f} ms "
              f"({s['multibody_wall_s_per_sim_s'] / s['kernel_wall_s_per_sim_s']:.0f}x cheaper)")


if __name__ == "__main__":
    main()
