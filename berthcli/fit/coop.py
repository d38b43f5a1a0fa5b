"""The cooperative LPM against its traces: runs, scores and the joint calibration of every arm
and grasp (docs/validation.md, "Cooperative berthing").

A case is one trace's window: the start state from its first sample, each grasp's clamp forces
from its own penetration channels (eq. (2), trace-driven) or, with ``penetration = "model"``,
from its jaws' own state (free-running: the jaws start at the first sample's penetrations and
rates, and nothing else is read from the trace's clamps), the reference channels of every body
(displacement from t0 and velocity, x y z). Scores are R² per body and axis, and per coupling
the deformation it exists to capture: an arm's tip relative to its root, a grasp's target
relative to its end-effector. The calibration varies, per servicer, its arm's 12 scales and its
grasp's K_g, C_g (log-uniform within the scenario's bounds), all servicers in one objective, the
mean over channels and cases of MSE / variance (the mean of 1 - R²), the swarm evaluated as one
compiled batch (:func:`berthcli.integrate.driver.run_batch`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from berthcli.errors import BerthError, ComputationError
from berthcli.fit.metrics import MIN_RANGE, nrmse, r2
from berthcli.integrate import assembled, driver
from berthcli.io.coop_model import GROUPS, SCALES, CoopModel
from berthcli.io.traces import Trace
from berthcli.models import assembly_pack
from berthcli.models.assembly import Assembly, GraspCoupling, Servicer, compose


def _matrix(prior, scale) -> np.ndarray:
    """D prior D with D = diag(sqrt(scale)) (the matrix arm's scaling, docs/models.md)."""
    d = np.sqrt(np.asarray(scale, dtype=float))
    return d[:, None] * np.asarray(prior, dtype=float) * d[None, :]


def assembly_of(model: CoopModel, captures: dict[str, float] | None = None) -> Assembly:
    """The scenario's servicers on its target (:func:`berthcli.models.assembly.compose`) with
    its parameter values; ``captures``: each grasp's capture, s after t0 (default: at t0).
    Free-running (``penetration = "model"``): each grasp carries its jaws."""
    from berthcli.models.assembly_jaws import jaws_parameters

    captures = captures or {}
    free = model.penetration == "model"
    servicers = [Servicer(
        s.name, s.mass, np.array(s.inertia), s.ee_mass, np.array(s.ee_inertia), np.array(s.b1),
        np.array(s.a3), np.array(s.r3), np.array(s.r2), _matrix(s.K0, s.values["K_scale"]),
        _matrix(s.C0, s.values["C_scale"]),
        GraspCoupling(s.grasp, -1, np.zeros(3), -1, np.zeros(3), model.mu_s, model.mu_d,
                      model.eps_v, model.xyz, True, np.array(s.values["K_g"]),
                      np.array(s.values["C_g"]), np.array(s.axes),
                      captures.get(s.grasp, 0.0),
                      jaws_parameters(s.jaws, s.preload, model.law, s.ee_mass, s.ee_inertia,
                                      model.torsion, model.levers == "turned")
                      if free else None), s.links)
        for s in model.servicers]
    return compose(servicers, model.target_mass, np.array(model.target_inertia))


@dataclass(frozen=True)
class CoopCase:
    """One trace's window for the cooperative LPM (module docstring)."""

    name: str
    t: np.ndarray
    y0: np.ndarray
    clamps: list[tuple | None]  # None: a free-running grasp
    reference: np.ndarray  # (n, 6B): displacements, then velocities, in the assembly's bodies
    bodies: tuple[str, ...]
    captures: dict[str, float]  # each grasp's capture, s after t0 (the trace's layout)


def case_of(model: CoopModel, trace: Trace, duration: float | None = None,
            every: int = 1) -> CoopCase:
    """The case of ``trace`` over ``duration`` s from its first sample (default: the whole
    trace), the reference and output every ``every``-th sample."""
    from berthcli.models.assembly_jaws import start_state

    a = assembly_of(model)
    bodies = tuple(b.name for b in a.bodies)
    where = str(trace.path or "trace")
    missing = [b for b in bodies if b not in trace.layout.bodies]
    missing += [s.grasp for s in model.servicers
                if s.grasp not in [g.name for g in trace.layout.grasps]]
    if missing:
        raise BerthError(f"{where}: the trace's layout ({trace.layout.describe()}) has no "
                         f"{missing[0]!r}, which {model.path.name} names")
    t = trace.t
    end = t.size if duration is None else int(np.searchsorted(t, t[0] + duration * (1 + 1e-12),
                                                              side="right"))
    if end < 2:
        raise BerthError(f"{where}: fewer than 2 samples in the first {duration:g} s")
    rows = np.arange(0, end, every)
    if rows[-1] != end - 1:
        rows = np.append(rows, end - 1)
    disp, vel = [], []
    for b in bodies:
        pos, v = trace.body_positions(b)[:end], trace.body_velocities(b)[:end]
        disp.append(pos[rows] - pos[0])
        vel.append(v[rows])
    y0 = np.zeros(a.n_state)  # the bodies' velocities that move the recorded points as the trace
    nb = a.n_bodies
    y0[6 * nb : 9 * nb] = np.linalg.solve(a.recorded[:, : 3 * nb], np.concatenate(
        [v[0] for v in vel]))
    clamps, first = [], {}
    for i, s in enumerate(model.servicers):
        ch = trace.grasp_channels(s.grasp)
        if model.penetration == "model":  # the jaws from the first sample, nothing read after
            clamps.append(None)
            first[i] = (ch["pen"][0], ch["pen_rate"][0])
        else:
            clamps.append((*model.law, t[:end], ch["pen"][:end], ch["pen_rate"][:end]))
    if first:
        y0 = start_state(a, np.concatenate([v[0] for v in vel]), first)
    name = trace.path.stem if trace.path is not None else "trace"
    captures = {g.name: max(0.0, g.capture - t[0]) for g in trace.layout.grasps
                if g.capture is not None}
    return CoopCase(name, t[rows], y0, clamps, np.hstack(disp + vel), bodies, captures)


def compiled_inputs(a: Assembly, case: CoopCase):
    """The driver's inputs (:func:`assembled.compiled_inputs`), its steps ending on the window's
    ends (a free-running grasp has no table, as the jaws model's runs)."""
    return assembled.compiled_inputs(a, case.clamps, case.t[0], case.t[[0, -1]])


def run(model: CoopModel, case: CoopCase) -> np.ndarray:
    """The composed LPM's channels over the case (compiled kernel)."""
    a = assembly_of(model, case.captures)
    bundle, p, pen_t, pen_d, pen_r = compiled_inputs(a, case)
    y, _ = driver.run(p, case.y0, case.t, pen_t, pen_d, pen_r, rtol=model.rtol,
                      atol=model.atol, max_step=model.max_step, model=bundle)
    return a.channels(y)


def couplings(model: CoopModel) -> list[tuple[str, str, str]]:
    """(name, body, relative to): each arm's tip to its root, each grasp's target to its ee."""
    out = []
    for s in model.servicers:
        out.append((f"arm {s.name}", f"ee_{s.name}", f"servicer_{s.name}"))
        out.append((f"grasp {s.grasp}", "target", f"ee_{s.name}"))
    return out


def scores(model: CoopModel, case: CoopCase, lpm: np.ndarray) -> dict:
    """R² per body and axis (displacement, velocity), their smallest and the mean over the
    displacements, and per coupling its deformation's R², NRMSE and range, and the worst NRMSE.
    A channel that moves less than :data:`MIN_RANGE` m over the window (a body axis, or a
    coupling's deformation) is shown, not scored: its R² measures the reference's noise."""
    nb = len(case.bodies)
    ref = case.reference
    r = r2(ref, lpm)
    moving = np.ptp(ref[:, : 3 * nb], axis=0) >= MIN_RANGE
    out = {"bodies": {}, "couplings": {}}
    for i, b in enumerate(case.bodies):
        out["bodies"][b] = {"displacement": r[3 * i : 3 * i + 3].tolist(),
                            "velocity": r[3 * (nb + i) : 3 * (nb + i) + 3].tolist(),
                            "scored": moving[3 * i : 3 * i + 3].tolist()}
    for name, body, base in couplings(model):
        i, j = case.bodies.index(body), case.bodies.index(base)
        d_ref = ref[:, 3 * i : 3 * i + 3] - ref[:, 3 * j : 3 * j + 3]
        d_lpm = lpm[:, 3 * i : 3 * i + 3] - lpm[:, 3 * j : 3 * j + 3]
        span = np.ptp(d_ref, axis=0)
        out["couplings"][name] = {"r2": r2(d_ref, d_lpm).tolist(),
                                  "nrmse": nrmse(d_ref, d_lpm).tolist(),
                                  "range": span.tolist(), "scored": (span >= MIN_RANGE).tolist()}
    scored = r[np.concatenate([moving, moving])]
    finite = scored[np.isfinite(scored)]
    out["min_r2"] = float(finite.min()) if finite.size else float("nan")
    disp = r[: 3 * nb][moving & np.isfinite(r[: 3 * nb])]
    # the mean R² of the absolute positions (docs/validation.md, "Mean r"), every scored channel
    out["mean_r2_position"] = float(disp.mean()) if disp.size else float("nan")
    nr = [v for c in out["couplings"].values() for v, ok in zip(c["nrmse"], c["scored"],
                                                               strict=True) if ok]
    out["worst_nrmse"] = float(max(nr)) if nr else float("nan")
    return out


# -- the joint calibration -----------------------------------------------------------------
def search_space(model: CoopModel) -> list[tuple[str, str, int, float, float]]:
    """(servicer, group, index, lower, upper) of every searched entry, in search order."""
    out = []
    for s in model.servicers:
        for g in GROUPS:
            lo, hi = model.bounds[g]
            out += [(s.name, g, k, lo, hi) for k in range(6 if g in SCALES else 3)]
    return out


def values_of(model: CoopModel, x: np.ndarray) -> dict[str, dict[str, tuple]]:
    """The parameter groups of one point of the search (log10 of each entry)."""
    out: dict[str, dict[str, list]] = {}
    for (s, g, k, _, _), v in zip(search_space(model), x, strict=True):
        out.setdefault(s, {}).setdefault(g, [0.0] * (6 if g in SCALES else 3))[k] = 10.0 ** v
    return {s: {g: tuple(v) for g, v in groups.items()} for s, groups in out.items()}


def start_point(model: CoopModel) -> np.ndarray:
    """The scenario's values as a search point (clipped into the bounds)."""
    space = search_space(model)
    by = {s.name: s.values for s in model.servicers}
    return np.array([np.log10(np.clip(by[s][g][k], lo, hi)) for s, g, k, lo, hi in space])


def residuals(model: CoopModel, cases: list[CoopCase], xs: np.ndarray
              ) -> tuple[np.ndarray, np.ndarray]:
    """(residuals (len(xs), m), ok (len(xs),)) at each row of ``xs``: (LPM - reference) over
    sqrt(var_c n_t n_c n_cases) for every case, sample and channel with variance, so that
    each row's sum of squares is the objective (the mean of MSE / variance)."""
    blocks, ok = [], np.ones(xs.shape[0], dtype=bool)
    for case in cases:
        a = assembly_of(model, case.captures)
        bundle, p0, pen_t, pen_d, pen_r = compiled_inputs(a, case)
        P = np.empty((xs.shape[0], p0.size))
        for row, x in enumerate(xs):
            P[row] = p0
            m = model.with_values(values_of(model, x))
            for i, s in enumerate(m.servicers):
                assembly_pack.set_arm(P[row], i, _matrix(s.K0, s.values["K_scale"]),
                                        _matrix(s.C0, s.values["C_scale"]))
                assembly_pack.set_grasp(P[row], i, s.values["K_g"], s.values["C_g"])
        y, _, status = driver.run_batch(P, case.y0, case.t, pen_t, pen_d, pen_r,
                                        rtol=model.rtol, atol=model.atol,
                                        max_step=model.max_step, model=bundle)
        var = case.reference.var(axis=0)
        keep = var > 0
        scale = np.sqrt(var[keep] * case.t.size * keep.sum() * len(cases))
        r = (a.channels(y)[..., keep] - case.reference[:, keep]) / scale
        blocks.append(r.reshape(xs.shape[0], -1))
        ok &= (status == 0) & np.isfinite(blocks[-1]).all(axis=1)
    return np.hstack(blocks), ok


def costs(model: CoopModel, cases: list[CoopCase], xs: np.ndarray) -> np.ndarray:
    """The objective at each row of ``xs``: mean over cases and channels of MSE / variance
    (channels without variance left out); a failed run costs infinity."""
    r, ok = residuals(model, cases, xs)
    return np.where(ok, (r**2).sum(axis=1), np.inf)


def polish(model: CoopModel, cases: list[CoopCase], x0: np.ndarray, space: CoopSpace,
           step: float = 1e-4) -> tuple[np.ndarray, dict]:
    """scipy's least_squares (trf) from the swarm's best inside the bounds; the forward
    difference Jacobian is one compiled batch of len(x) + 1 runs."""
    from scipy.optimize import least_squares

    def fun(x: np.ndarray) -> np.ndarray:
        r, ok = residuals(model, cases, x[None])
        return r[0] if ok[0] else np.full(r.shape[1], 1e3)

    def jac(x: np.ndarray) -> np.ndarray:
        h = np.where(x + step <= space.upper, step, -step)
        xs = np.vstack([x, x + np.diag(h)])
        r, _ = residuals(model, cases, xs)
        return ((r[1:] - r[0]) / h[:, None]).T

    before = float(np.sum(fun(x0) ** 2))
    fit = least_squares(fun, np.clip(x0, space.lower, space.upper), jac=jac,
                        bounds=(space.lower, space.upper), x_scale="jac", method="trf",
                        max_nfev=60)
    after = float(np.sum(fit.fun**2))
    x = fit.x if after < before else x0
    return x, {"cost_before": before, "cost_after": min(before, after),
               "evaluations": int(fit.nfev), "status": int(fit.status)}


@dataclass(frozen=True)
class CoopSpace:
    """The search space as :func:`berthcli.fit.pso.run_pso` reads it: names and log10 bounds."""

    names: tuple[str, ...]
    lower: np.ndarray
    upper: np.ndarray


def space_of(model: CoopModel) -> CoopSpace:
    entries = search_space(model)
    axes = {6: ("tx", "ty", "tz", "rx", "ry", "rz"), 3: ("x", "y", "z")}
    names = tuple(f"{s}.{g},{axes[6 if g in SCALES else 3][k]}" for s, g, k, _, _ in entries)
    return CoopSpace(names, np.log10([e[3] for e in entries]), np.log10([e[4] for e in entries]))


def calibrate(model: CoopModel, cases: list[CoopCase], progress=None) -> tuple[dict, dict]:
    """One seeded swarm (:func:`berthcli.fit.pso.run_pso`: MATLAB particleswarm's settings and
    stall test, the scenario's particles, iterations and seed, one particle at the scenario's
    values: the multibody arm's prior at scale 1) over every servicer's arm scales and grasp
    K_g, C_g jointly, then :func:`polish` from its best; returns (values, record)."""
    from berthcli.fit.pso import run_pso
    from berthcli.io.config import CalibrationSettings

    space = space_of(model)
    settings = CalibrationSettings(
        scale=1.0, lower=(), upper=(), particles=model.particles, iterations=model.iterations,
        c1=1.49, c2=1.49, inertia=0.7298, ftol=1e-6, stall=20, seed=model.seed,
        normalise="variance", channels="all", polish=False)
    run = run_pso(lambda xs: costs(model, cases, xs), settings, space, model.seed,
                  progress=progress, start=start_point(model))
    if not np.isfinite(run["cost"]):
        raise ComputationError("calibrate: every particle's run failed")
    x, polished = polish(model, cases, run["x"], space)
    record = {"cost": polished["cost_after"], "swarm_cost": float(run["cost"]),
              "particles": model.particles, "iterations": run["iterations"],
              "stopped_by": run["stopped_by"], "seed": model.seed,
              "cases": [c.name for c in cases], "polish": polished,
              "history": run["history"].tolist()}
    return values_of(model, x), record
