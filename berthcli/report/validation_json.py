"""``summary.json`` of ``berth validate`` (docs/cli.md): every number of the report's tables,
the package versions, the machine, the solver settings and the sha256 of every input; also what
``--json`` prints."""

from __future__ import annotations

import os
import platform
from pathlib import Path
from typing import Any

import numpy as np

from berthcli.fit.metrics import DEFORMATION_NAMES
from berthcli.fit.scores import Scores
from berthcli.io.columns import AXES, BODIES, CLAMPS
from berthcli.io.config import display_path
from berthcli.io.traces import sha256_file
from berthcli.report.validation_labels import eval_rows, is_blind_trace, none_if_nan, shown_path
from berthcli.validate import (
    PAPER_TABLE7,
    PAPER_TABLE7_LABEL,
    PAPER_TABLE7_SIM_S,
    Evaluation,
    ModelResult,
    SolverTiming,
    Validation,
)

VERSION_PACKAGES = ("berth", "numpy", "scipy", "numba", "pyswarms", "matplotlib", "pandas")


def _by_body(values: np.ndarray) -> dict[str, dict[str, float | None]]:
    return {body: {axis: none_if_nan(values[3 * b + a]) for a, axis in enumerate(AXES)}
            for b, body in enumerate(BODIES)}


def scores_json(s: Scores) -> dict[str, Any]:
    """R² of one run: ``r2`` (positions), ``r2_velocity``, ``r2_force`` (with X_n), means, the
    deformation coordinates (R², NRMSE, range, scored) and the trace."""
    d = s.deformation
    worst, channel = s.worst_deformation
    return {
        "trace": shown_path(s.trace),
        "window": [s.t0, s.t1],
        "samples": s.samples,
        "r2": _by_body(s.positions),
        "r2_velocity": _by_body(s.velocities),
        "r2_force": ({c: none_if_nan(s.forces[j]) for j, c in enumerate(CLAMPS)}
                     | {"x_n": none_if_nan(s.x_n)}),
        "mean_r2_displacement": s.mean_displacement,
        "mean_r2_velocity": s.mean_velocity,
        "deformation": {name: {"r2": none_if_nan(d["r2"][i]), "nrmse": none_if_nan(d["nrmse"][i]),
                               "range_m": float(d["range"][i]), "scored": bool(d["scored"][i])}
                        for i, name in enumerate(DEFORMATION_NAMES)},
        "worst_deformation": {"nrmse": worst, "channel": channel},
    }


def evaluation_json(v: Validation, e: Evaluation) -> dict[str, Any]:
    """One model, source and trace: the scores at the trace's window and over each horizon."""
    return {"kind": e.kind, "penetration": e.penetration, **scores_json(e.scores),
            "horizons": {f"{h:g}": scores_json(sc) for h, sc in e.horizons.items()}}


def timing_json(t: SolverTiming) -> dict[str, Any]:
    """One Table 7 row: docs/cli.md keys first, then min/max, every run and the paper's row."""
    paper = t.paper
    return {
        "name": t.name,
        "wall_s_mean": t.wall_mean,
        "sim_s": t.sim_s,
        "realtime_ratio": t.realtime_ratio,
        "mean_r2": t.mean_r2,
        "wall_s_min": t.wall_min,
        "wall_s_max": t.wall_max,
        "wall_s": list(t.walls),
        "repeats": len(t.walls),
        "faster_than_realtime": t.faster_than_realtime,
        "method": t.method,
        "paper": ({"wall_s": paper[0], "mean_r2": paper[1], "sim_s": PAPER_TABLE7_SIM_S}
                  if paper else None),
    }


def model_json(res: ModelResult, v: Validation) -> dict[str, Any]:
    """One model's results: in-sample scores (its own source), hold-outs, every evaluation
    (both sources, every trace and horizon), solver timings, parameters."""
    ins = scores_json(res.scores)
    return {
        "key": res.model.key,
        "label": res.model.label,
        "description": res.model.description,
        "model": res.model.name,
        "params": shown_path(res.model.source) if res.model.source is not None else None,
        "penetration": res.model.penetration,
        **{k: ins[k] for k in ("r2", "r2_velocity", "r2_force", "mean_r2_displacement",
                               "mean_r2_velocity")},
        "holdout": _holdout_json(res.holdout),
        "holdouts": [_holdout_json(h) | {"blind": is_blind_trace(t)}
                     for t, h in zip(v.holdouts, res.holdouts, strict=True)],
        "evaluations": [evaluation_json(v, e) for r, e in eval_rows(v) if r is res],
        "solvers": [timing_json(t) for t in res.timings],
        "parameters": res.model.parameters.numbers(),
    }


def _holdout_json(s: Scores | None) -> dict[str, Any] | None:
    if s is None:
        return None
    full = scores_json(s)
    keys = ("trace", "r2", "r2_velocity", "mean_r2_displacement", "r2_force", "mean_r2_velocity",
            "window", "samples")
    return {k: full[k] for k in keys}


def versions() -> dict[str, str]:
    """Versions of the packages that produced the numbers, and of Python."""
    from berthcli.versions import versions as of

    return of(VERSION_PACKAGES)


def machine() -> dict[str, Any]:
    """What the wall times were measured on."""
    cpu = platform.processor() or platform.machine()
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    return {"cpu": cpu, "logical_cpus": os.cpu_count(), "platform": platform.platform()}


def inputs(v: Validation) -> dict[str, dict[str, str] | None]:
    """Path and sha256 of every file the numbers depend on."""

    def entry(path: Path | None) -> dict[str, str] | None:
        if path is None or not Path(path).is_file():
            return None
        return {"path": display_path(path), "sha256": sha256_file(path)}

    return {
        "scenario": entry(v.scenario.path),
        "params": entry(v.params.path if v.params is not None else None),
        "history": entry(v.history_path),
        "trace": entry(v.reference.path),
        "holdout": entry(v.holdout.path if v.holdout is not None else None),
        **{f"holdout_{i + 1}": entry(t.path) for i, t in enumerate(v.holdouts[1:], start=1)},
    }


def summary(v: Validation) -> dict[str, Any]:
    """The validate ``--json`` object and ``summary.json`` (docs/cli.md).

    Top level: the first model's (the paper's) ``r2``, ``r2_velocity``, ``r2_force``,
    ``mean_r2_displacement``, ``holdout`` and ``solvers``; ``models`` repeats them for every
    model, side by side; then what the numbers depend on.
    """
    first = model_json(v.results[0], v)
    sc = v.scenario
    out: dict[str, Any] = {
        "scenario": sc.name,
        **{k: first[k] for k in ("r2", "r2_velocity", "r2_force", "mean_r2_displacement",
                                 "mean_r2_velocity", "holdout", "solvers")},
        "models": [model_json(r, v) for r in v.results],
        "trace": shown_path(v.reference.path),
        "window": list(v.reference.span),
        "samples": len(v.reference),
        "params": shown_path(v.params.path) if v.params is not None else None,
        "calibration": v.calibration,
        "solver": v.solver,
        "tolerances": {"rtol": sc.solver.rtol, "atol": sc.solver.atol,
                       "max_step": sc.solver.max_step},
        "penetration": sc.contact.penetration,
        "slip_axes": sc.friction.slip_axes,
        "repeats": v.repeats,
        "seed": v.seed,
        "paper_table7": {
            "label": PAPER_TABLE7_LABEL,
            "sim_s": PAPER_TABLE7_SIM_S,
            "solvers": {k: {"wall_s": w, "mean_r2": r} for k, (w, r) in PAPER_TABLE7.items()},
        },
        "versions": versions(),
        "machine": machine(),
        "inputs": inputs(v),
    }
    return out
