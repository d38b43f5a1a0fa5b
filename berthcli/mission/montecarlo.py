"""``berth mission --monte-carlo N``: the timeline under approach dispersions, on Dask.

Run i draws from its own generator, ``numpy.random.default_rng([seed, i])``, so a run's draws
and outcome do not depend on the number of workers or the order they finish in. Dispersions
(1-sigma, Gaussian, the mission TOML's ``[monte_carlo]``, defaults in
:class:`berthcli.mission.config.MonteCarloSettings`):

- the chaser's initial position and velocity at the first hold point (LVLH, per axis);
- every approach burn executed with a magnitude error (relative) and a pointing error (a
  rotation about a random axis normal to the burn): ``actuator`` of
  :func:`berthcli.mission.guidance.plan_approach`, whose re-targeting burns correct what they can;
- the end-effector's velocity relative to the target at first contact (body axes), the arm's
  capture tracking error.

Per run: **capture success** (the whole timeline completes: the grasp holds in stick at the end
of the contact window and the departure reaches the safe distance; otherwise the failure is
named), the **peak clamp force** (the larger clamp's normal force over the contact window, from
the timeline's contact phase, whose clamps are free-running: ``penetration = "model"``), the
**slip events** (stick-slip switches of the clamps in berthing and unberthing), and the **relative
rates**: the end-effector's speed relative to the target at capture and the target's speed
relative to the chaser at the end of the contact window.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

import numpy as np

from berthcli.errors import BerthError, ComputationError
from berthcli.mission.config import MissionConfig

MAX_RUNS = 100_000
OUTCOME_KEYS = ("success", "failure", "peak_clamp_force_N", "slip_events",
                "capture_speed_m_s", "contact_end_relative_speed_m_s")


def _normal_rotation(v: np.ndarray, angle: float, rng: np.random.Generator) -> np.ndarray:
    """``v`` turned by ``angle`` about a random axis normal to it (Rodrigues)."""
    n = float(np.linalg.norm(v))
    if n == 0.0 or angle == 0.0:
        return v
    axis = np.cross(v / n, rng.standard_normal(3))
    axis /= np.linalg.norm(axis)
    return (v * math.cos(angle) + np.cross(axis, v) * math.sin(angle)
            + axis * (axis @ v) * (1.0 - math.cos(angle)))


def draw(cfg: MissionConfig, seed: int, i: int) -> dict[str, Any]:
    """The dispersions of run ``i``: what is applied, as plain numbers."""
    mc = cfg.monte_carlo
    rng = np.random.default_rng([seed, i])
    return {
        "run": i,
        "start_position_error": (mc.position_sigma * rng.standard_normal(3)).tolist(),
        "start_velocity_error": (mc.velocity_sigma * rng.standard_normal(3)).tolist(),
        "capture_velocity_error": (mc.capture_velocity_sigma * rng.standard_normal(3)).tolist(),
        "burn_seed": int(rng.integers(2**63 - 1)),
    }


def run_one(spec: dict[str, Any]) -> dict[str, Any]:
    """One dispersed mission on a worker; never raises (a failure is an outcome)."""
    from berthcli.mission.timeline import Dispersion, run_mission

    cfg: MissionConfig = spec["config"]
    d = spec["draw"]
    mc = cfg.monte_carlo
    burn_rng = np.random.default_rng(d["burn_seed"])

    def actuator(dv: np.ndarray) -> np.ndarray:
        dv = np.asarray(dv, dtype=np.float64)
        scale = 1.0 + mc.burn_magnitude_sigma * burn_rng.standard_normal()
        angle = mc.burn_pointing_sigma * burn_rng.standard_normal()
        return scale * _normal_rotation(dv, angle, burn_rng)

    start = tuple(float(a + b) for a, b in zip(cfg.approach.start, d["start_position_error"],
                                               strict=True))
    capture = tuple(float(a + b) for a, b in zip(cfg.arm.capture_velocity,
                                                 d["capture_velocity_error"], strict=True))
    run_cfg = replace(cfg, approach=replace(cfg.approach, start=start),
                      arm=replace(cfg.arm, capture_velocity=capture))
    out: dict[str, Any] = {"run": d["run"], "success": False, "failure": "",
                           "peak_clamp_force_N": math.nan, "slip_events": -1,
                           "capture_speed_m_s": math.nan,
                           "contact_end_relative_speed_m_s": math.nan}
    begin = time.perf_counter()
    try:
        result = run_mission(run_cfg, dispersion=Dispersion(tuple(d["start_velocity_error"]),
                                                            actuator))
        x_cap = next(e.state for e in result.events if e.phase_to == "contact")
        out["capture_speed_m_s"] = float(np.linalg.norm(x_cap[15:18] - x_cap[9:12]))
        x_end = result.segment("contact").x[-1]
        out["contact_end_relative_speed_m_s"] = float(np.linalg.norm(x_end[9:12] - x_end[3:6]))
        out["slip_events"] = sum(len(result.segment(p).info["mode_switches"])
                                 for p in ("berthing", "unberthing"))
        out["peak_clamp_force_N"] = result.segment("contact").info["peak_clamp_force_N"]
        out["success"] = True
    except ComputationError as exc:  # a phase that cannot complete: the run's outcome
        out["failure"] = str(exc)
    out["wall_s"] = time.perf_counter() - begin
    return out


@dataclass
class MonteCarloResult:
    config: MissionConfig
    seed: int
    draws: list[dict[str, Any]]
    outcomes: list[dict[str, Any]]
    cluster: dict[str, Any]
    wall_s: float

    @property
    def successes(self) -> list[dict[str, Any]]:
        return [o for o in self.outcomes if o["success"]]

    def statistics(self) -> dict[str, Any]:
        """Capture success rate, and percentiles of each figure over the successful runs."""
        ok = self.successes
        stats: dict[str, Any] = {"runs": len(self.outcomes), "successes": len(ok),
                                 "success_rate": len(ok) / len(self.outcomes)}
        for key in OUTCOME_KEYS[2:]:
            v = np.array([o[key] for o in ok], dtype=np.float64)
            stats[key] = ({"mean": float(v.mean()), "std": float(v.std()),
                           "min": float(v.min()), "p50": float(np.percentile(v, 50)),
                           "p95": float(np.percentile(v, 95)), "max": float(v.max())}
                          if v.size else None)
        failures: dict[str, int] = {}
        for o in self.outcomes:
            if not o["success"]:
                reason = o["failure"].split(":")[0]
                failures[reason] = failures.get(reason, 0) + 1
        stats["failures"] = failures
        return stats

    def summary(self) -> dict[str, Any]:
        mc = self.config.monte_carlo
        return {"mission": self.config.name, "seed": self.seed,
                "dispersions": {**{k: getattr(mc, k) for k in (
                    "position_sigma", "velocity_sigma", "burn_magnitude_sigma",
                    "capture_velocity_sigma")},
                    "burn_pointing_sigma_deg": math.degrees(mc.burn_pointing_sigma)},
                "statistics": self.statistics(), "cluster": self.cluster,
                "wall_s": self.wall_s}


def run_monte_carlo(cfg: MissionConfig, n: int, seed: int, workers: int | None = None,
                    scheduler: str | None = None) -> MonteCarloResult:
    """``n`` dispersed missions of ``cfg`` on Dask, in run order."""
    import secrets

    from berthcli.campaign import engine

    if not 1 <= n <= MAX_RUNS:
        raise BerthError(f"--monte-carlo: must be 1 to {MAX_RUNS:,} runs, got {n}")
    engine.check_workers(workers, scheduler)
    draws = [draw(cfg, seed, i) for i in range(n)]
    specs = [{"config": cfg, "draw": d} for d in draws]
    outcomes: list[dict[str, Any] | None] = [None] * n
    start = time.perf_counter()
    token = secrets.token_hex(4)
    with engine.client(workers, scheduler) as c:
        for i, res, exc in engine.run_all(c, run_one, specs,
                                          [f"berth-mc-{i}-{token}" for i in range(n)]):
            if exc is not None:  # not an outcome of the dispersions: stop, naming the run
                raise ComputationError(f"Monte Carlo run {i}: {type(exc).__name__}: {exc}")
            outcomes[i] = res
    return MonteCarloResult(cfg, seed, draws, outcomes, engine.describe(workers, scheduler),
                            time.perf_counter() - start)


# --------------------------------------------------------------------------------------------
# files
# --------------------------------------------------------------------------------------------
def runs_csv(result: MonteCarloResult) -> str:
    """One row per run: its draws and its outcome (no wall times: deterministic)."""
    import csv
    import io

    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(["run", *(f"{k}_{a}" for k in ("start_position_error", "start_velocity_error",
                                               "capture_velocity_error") for a in "xyz"),
                *OUTCOME_KEYS])
    for d, o in zip(result.draws, result.outcomes, strict=True):
        w.writerow([d["run"], *(repr(v) for k in ("start_position_error", "start_velocity_error",
                                                  "capture_velocity_error") for v in d[k]),
                    *(repr(o[k]) if isinstance(o[k], float) else o[k] for k in OUTCOME_KEYS)])
    return buf.getvalue()


def figure(result: MonteCarloResult):
    """Histograms of peak clamp force, slip events and the two relative speeds, and the
    capture success count."""
    from berthcli.report.figures import WIDTH, new_figure

    fig = new_figure(WIDTH, 7.0)
    axes = fig.subplots(2, 3).ravel()
    ok = result.successes
    panels = (("peak_clamp_force_N", "peak clamp force [N]", 1.0),
              ("slip_events", "slip events (berthing + unberthing)", 1.0),
              ("capture_speed_m_s", "ee speed relative to target at capture [mm/s]", 1e3),
              ("contact_end_relative_speed_m_s",
               "target speed relative to chaser, end of contact [mm/s]", 1e3))
    for ax, (key, label, scale) in zip(axes, panels, strict=False):
        v = np.array([o[key] for o in ok], dtype=np.float64) * scale
        if v.size:
            ax.hist(v, bins=min(30, max(5, v.size // 3)), color="tab:blue")
        ax.set_xlabel(label)
        ax.set_ylabel("runs")
    ax = axes[4]
    fails = len(result.outcomes) - len(ok)
    ax.bar(["captured", "failed"], [len(ok), fails], color=["tab:green", "tab:red"])
    ax.set_ylabel("runs")
    ax.set_title(f"capture success {len(ok)}/{len(result.outcomes)}", loc="left",
                 fontsize="medium")
    axes[5].axis("off")
    fig.suptitle(f"Monte Carlo of mission {result.config.name}: {len(result.outcomes)} runs, "
                 f"seed {result.seed}")
    return fig


def write_outputs(result: MonteCarloResult, target: Path) -> Path:
    """``runs.csv``, ``summary.json`` (no wall times) and ``montecarlo.png``, as one folder."""
    import json

    from berthcli.io.atomic import owned_dir
    from berthcli.report.figures import save

    summary = result.summary()
    summary.pop("wall_s")
    summary.pop("cluster")
    with owned_dir(Path(target), "--out") as tmp:
        (tmp / "runs.csv").write_text(runs_csv(result))
        (tmp / "summary.json").write_text(json.dumps(summary, indent=2) + "\n")
        save(figure(result), tmp / "montecarlo.png")
    return Path(target)
