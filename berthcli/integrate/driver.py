"""The compiled switch/event driver: one run or a whole PSO swarm in one call, for any model.

:func:`kernel` compiles the driver once per model from the model's compiled interface
(:class:`berthcli.models.interface.Compiled`, as scipy's ``RungeKutta`` takes its tables):
everything that is not the model's is here and shared, the step, its error control, the dense
output, the events, the output grid, the work budget; the model supplies its physics and the
step policy that suits it (where a step ends, how the clamp forces vary over it).

Method: Dormand-Prince 5(4) with local extrapolation, FSAL, step-size control on the embedded
error estimate (PI control, as in dopri5), and Hairer's 4th-order continuous extension (dense
output), :mod:`berthcli.integrate.rk`. Why: inside the calibration bounds the problem is at most
mildly stiff, so an explicit method, whose stability limit the error control finds by itself, is
cheaper per step than an implicit one; each friction mode has a smooth right-hand side, so a
high-order method takes long steps between the switches; and the dense output serves both the
output grid and the location of the switches.

Events: after every accepted step the current mode's switch functions are checked at its end
(and at the force table's breakpoints inside it, where the model says a switch can happen
there); a switch is located on the dense output by Illinois regula falsi to 1e-13 s on the side
where the function has crossed, the step is cut there, the model's stick reset applied where the
band is entered, and integration restarts in the new mode. A reversal of the relative velocity
within a slip step counts as entering the band.

Stick map: where a model's right-hand side is linear in the state and X_n in stick
(``linear_stick``) and its steps end on the table's breakpoints, one step over a whole table
interval is a fixed linear map of (y, X_n at both ends), its error estimate and end-of-step F_req
included; the closure that :func:`_stick_map` compiles builds it once per run by stepping the
n + 2 unit vectors, and a later stick step over an interval of that length is one small matrix
product instead of six right-hand sides: the same step, accepted by the same error norm.

Work budget: after :data:`WORK_STEPS` steps the mean step since t0 must stay above
:data:`MIN_MEAN_STEP`, or the run is abandoned as too stiff, naming the stiffest mode.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit, prange

from berthcli.integrate import rk
from berthcli.integrate.closures import closure_njit
from berthcli.models import JIT, compiled
from berthcli.models.contact import bisect_right, clamp_force_table, interp
from berthcli.models.friction import next_mode
from berthcli.models.interface import Compiled
from berthcli.models.params import STICK

STAT_STEPS, STAT_REJECTED, STAT_RHS, STAT_EVENTS = range(4)
N_STATS = 4
MAX_EVENTS = 100_000
# Status of a run: finished, abandoned (step size underflow, too many switches), or too stiff
# for the explicit method (the work budget ran out).
OK, FAILED, TOO_STIFF = 0, -1, -2
# Work budget: after WORK_STEPS steps (accepted or rejected) the mean step since t0 must stay
# above MIN_MEAN_STEP. Real runs take a few hundred to a few thousand steps.
WORK_STEPS = 1_000_000
MIN_MEAN_STEP = 1e-8  # s
# the stick map serves intervals of its own length to within this (relative): a uniform trace's
# sample spacing varies by ~1e-11 in floating point, whose effect on a step is far below atol
MAP_H_TOL = 1e-9


@njit(**JIT)
def over_budget(stats, elapsed):
    """True when the run has used up its work budget (see WORK_STEPS)."""
    return stats[STAT_STEPS] + stats[STAT_REJECTED] > WORK_STEPS + elapsed / MIN_MEAN_STEP


@njit(fastmath=True, **JIT)
def _apply_map(m, y, x0, x1, acc):
    """acc = m^T (y, x0, x1), row by row so that the inner loop vectorises (fastmath: the
    sums may be reassociated, which only reorders roundings)."""
    n = y.shape[0]
    for i in range(m.shape[1]):
        acc[i] = m[n, i] * x0 + m[n + 1, i] * x1
    for c in range(n):
        yc = y[c]
        for i in range(m.shape[1]):
            acc[i] += m[c, i] * yc


@njit(**JIT)
def _take_map_step(y, acc, rtol, atol, ynew):
    """ynew from :func:`_apply_map`'s result; returns the error norm of :func:`rk.error_norm`."""
    n = y.shape[0]
    err = 0.0
    for i in range(n):
        ynew[i] = acc[i]
        err += (acc[n + i] / (atol[i] + rtol * max(abs(y[i]), abs(acc[i])))) ** 2
    return math.sqrt(err / n)


def kernel(model: str | Compiled):
    """The compiled driver of ``model`` (its name or interface): (one run, a batch run in
    parallel), see :func:`simulate_one` below for the arguments. Built once per model (looked
    up by name: hashing the whole interface would cost more than a short run), compiled or
    loaded from numba's cache on first use."""
    name = model if isinstance(model, str) else model.name
    if name not in _KERNELS:
        _KERNELS[name] = _build(compiled(model))
    return _KERNELS[name]


_KERNELS: dict[str, tuple] = {}


def _build(model: Compiled):
    """The model's (simulate_one, simulate_batch), compiled as closures over its functions."""
    initial_step, switch_at, first_crossing, after_switch = _step_tools(model)
    simulate_one = _integrator(model, initial_step, switch_at, first_crossing, after_switch)

    @closure_njit(cache=True, parallel=True, error_model="numpy")
    def simulate_batch(P, y0, t_out, pen_t, pen_d, pen_r, rtol, atol, max_step, out, stats,
                       status):
        """Integrate every parameter set (rows of ``P``) in one call, in parallel across cores."""
        for b in prange(P.shape[0]):
            status[b] = simulate_one(P[b], y0, t_out, pen_t, pen_d, pen_r, rtol, atol, max_step,
                                     out[b], stats[b])

    return simulate_one, simulate_batch


def _step_tools(model: Compiled):
    """The driver's pieces outside its inner loop: the starting step size, the switch function
    on a step's dense output, the first crossing of a switch in a step, and the restart after
    a switch."""
    rhs, switches, enter_band = model.rhs, model.switches, model.enter_band
    mode_after = model.next_mode
    if mode_after is None:  # one contact: its two switch functions decide

        @closure_njit(**JIT)
        def mode_after(mode, y, p, aux, tau, ns, nd, g1, g2):
            new, reset = next_mode(mode, g1, g2)
            return enter_band(y, p, aux, tau, ns, nd) if reset else new

    @closure_njit(**JIT)
    def initial_step(y, f, p, aux, mode, tau, ns, nd, rtol, atol, max_step, work, f1):
        """Hairer's starting step size: an explicit Euler probe of the second derivative."""
        h0 = rk.initial_probe(y, f, rtol, atol, max_step, work)
        rhs(work, p, aux, mode, tau, ns, nd, f1)
        return rk.initial_step(y, f, f1, h0, rtol, atol, max_step)

    @closure_njit(**JIT)
    def switch_at(mode, r, theta, t, h, t_start, p, aux, n_t, n_s, n_d, v0x, v0y, v0z, ya):
        """The smaller switch function of ``mode`` at theta of the current step."""
        rk.dense(r, theta, ya)
        tt = t + theta * h
        g1, g2 = switches(mode, ya, p, aux, tt - t_start, interp(tt, n_t, n_s),
                          interp(tt, n_t, n_d), v0x, v0y, v0z)
        return min(g1, g2)

    @closure_njit(**JIT)
    def first_crossing(mode, r, lo, hi, t, h, t_start, p, aux, n_t, n_s, n_d, v0x, v0y, v0z,
                       ya, bracket):
        """Illinois regula falsi on the dense output: the step fraction of the first crossing
        in [lo, hi]."""
        bracket[0] = lo
        bracket[1] = hi
        bracket[2] = switch_at(mode, r, lo, t, h, t_start, p, aux, n_t, n_s, n_d, v0x, v0y, v0z,
                               ya)
        bracket[3] = switch_at(mode, r, hi, t, h, t_start, p, aux, n_t, n_s, n_d, v0x, v0y, v0z,
                               ya)
        bracket[4] = 0.0
        for _ in range(200):
            if rk.bracket_done(bracket, h):
                break
            theta = rk.bracket_propose(bracket)
            g = switch_at(mode, r, theta, t, h, t_start, p, aux, n_t, n_s, n_d, v0x, v0y, v0z,
                          ya)
            rk.bracket_update(bracket, theta, g)
        return bracket[1]

    @closure_njit(**JIT)
    def after_switch(mode, y, t, tau, p, aux, n_t, n_s, n_d, v0x, v0y, v0z, k, rtol, atol_v,
                     max_step, ytmp, stats):
        """At a located switch: the next mode (``y`` reset where the stick band is entered),
        k[0] = f(y) in it and a fresh starting step; returns (mode, h)."""
        ns = interp(t, n_t, n_s)
        nd = interp(t, n_t, n_d)
        g1, g2 = switches(mode, y, p, aux, tau, ns, nd, v0x, v0y, v0z)
        mode = mode_after(mode, y, p, aux, tau, ns, nd, g1, g2)
        rhs(y, p, aux, mode, tau, ns, nd, k[0])
        h = initial_step(y, k[0], p, aux, mode, tau, ns, nd, rtol, atol_v, max_step, ytmp, k[1])
        stats[STAT_RHS] += 2
        return mode, h

    return initial_step, switch_at, first_crossing, after_switch


def _stick_map(model: Compiled):
    """The stick map (module docstring): a STICK step of a linear model as a linear map."""
    n = model.n_state
    rhs = model.rhs

    @closure_njit(**JIT)
    def stick_map(p, aux, h, k, ytmp, work, m):
        """The Dormand-Prince step of length ``h`` in STICK as the linear map it is there, into
        m (n + 2, 2 n + 2): row c is the step's response to the c-th entry of z = (y, X_n at the
        step start, X_n at its end); columns 0..n-1 the 5th-order solution, n..2n-1 the embedded
        error estimate, 2n and 2n + 1 F_req at the step's end (for the switch test). Built by
        stepping each unit vector of z: n + 2 steps."""
        for col in range(n + 2):
            for i in range(n):
                work[i] = 0.0
            x0 = 1.0 if col == n else 0.0
            x1 = 1.0 if col == n + 1 else 0.0
            if col < n:
                work[col] = 1.0
            rhs(work, p, aux, STICK, 0.0, 0.0, x0, k[0])
            for st in range(1, 6):
                c = rk.C[st]
                rk.stage_state(work, k, h, st, ytmp)
                rhs(ytmp, p, aux, STICK, 0.0, 0.0, x0 + c * (x1 - x0), k[st])
            rk.solution(work, k, h, ytmp)
            for i in range(n):
                m[col, i] = ytmp[i]
            fry, frz, _ = rhs(ytmp, p, aux, STICK, 0.0, 0.0, x1, k[6])
            m[col, 2 * n], m[col, 2 * n + 1] = fry, frz
            rk.error_estimate(k, h, ytmp)
            for i in range(n):
                m[col, n + i] = ytmp[i]

    return stick_map


def _integrator(model: Compiled, initial_step, switch_at, first_crossing, after_switch):
    """simulate_one: the adaptive loop over the model's modes (docs/models.md). Its inner
    loop is one function on purpose: each call there with the loop's arrays costs ~0.1 µs
    per step (+7 % on the paper kernel for the Dormand-Prince step alone, benchmarks/README.md)."""
    n, n_aux, linear_stick = model.n_state, model.n_aux, model.linear_stick
    prepare, clamp_law, start = model.prepare, model.clamp_law, model.start
    tolerances, initial_mode, finish = model.tolerances, model.initial_mode, model.finish
    rhs, velocity, switches_with = model.rhs, model.velocity, model.switches_with
    plan_step, forcing = model.plan_step, model.forcing
    stage_forcing, end_forcing = model.stage_forcing, model.end_forcing
    probes, stick_safe = model.probes, model.stick_safe
    store = model.store
    stick_map = _stick_map(model)

    @closure_njit(**JIT)
    def simulate_one(p_in, y0, t_out, pen_t, pen_d, pen_r, rtol, atol, max_step, out, stats):
        """Integrate from t_out[0] to t_out[-1]; write the model's output state at every t_out
        into ``out``.

        ``p_in``: the model's parameter vector; ``y0``: its full state at t_out[0]; ``pen_*``:
        the penetration table (times, delta (n, 2), delta_dot (n, 2)). ``stats`` receives steps,
        rejected steps, right-hand-side evaluations and switches. Returns ``OK``, ``FAILED``
        (step size underflow, too many switches) or ``TOO_STIFF`` (the work budget ran out).
        """
        p = p_in.copy()
        aux = np.zeros(n_aux)
        prepare(p, y0, aux)
        ksx, csx, kdx, cdx = clamp_law(p)
        n_t, n_s, n_d = clamp_force_table(ksx, csx, kdx, cdx, pen_t, pen_d, pen_r)
        n_brk = n_t.shape[0]
        atol_v = tolerances(p, atol)
        k = np.empty((7, n))
        r = np.empty((5, n))
        y = np.empty(n)
        start(y0, y)
        ynew = np.empty(n)
        ytmp = np.empty(n)
        ya = np.empty(n)
        f = np.zeros(4)
        bracket = np.zeros(5)
        m = np.empty((n + 2, 2 * n + 2)) if linear_stick else np.empty((1, 1))  # the stick map
        map_h = 0.0
        acc = np.empty(2 * n + 2)
        for i in range(N_STATS):
            stats[i] = 0
        t_start = t_out[0]
        t = t_start
        t_end = t_out[t_out.shape[0] - 1]
        ns0 = interp(t, n_t, n_s)
        nd0 = interp(t, n_t, n_d)
        mode = initial_mode(y, p, aux, 0.0, ns0, nd0)
        finish(p, aux, t_out, out)
        i_out = 0
        while i_out < t_out.shape[0] and t_out[i_out] <= t:
            store(y, out, i_out)
            i_out += 1
        rhs(y, p, aux, mode, 0.0, ns0, nd0, k[0])
        h = initial_step(y, k[0], p, aux, mode, 0.0, ns0, nd0, rtol, atol_v, max_step, ytmp, k[1])
        stats[STAT_RHS] += 2
        v0x, v0y, v0z = velocity(y, p, aux, 0.0)
        min_h = 1e-14 * max(1.0, abs(t_end))
        err_old = 1e-4
        rejected = False
        k0_valid = True  # k[0] = f(t, y) (FSAL); a stick-map step leaves it stale
        j = bisect_right(n_t, t)  # the next breakpoint
        while t_end - t > 10.0 * min_h:
            # --- the step and its forcing -----------------------------------------------------
            t_step, h, j = plan_step(mode, t, h, rejected, j, n_t, t_end, min_h, y, k[0], p)
            if h < min_h:
                return FAILED
            if over_budget(stats, t - t_start):
                return TOO_STIFF
            forcing(mode, t, h, j, n_t, n_s, n_d, f)
            ns1, nd1 = end_forcing(mode, f, h, t_step, n_t, n_s, n_d)
            tau = t - t_start
            g1 = g2 = 1.0
            mapped = False  # the step was the stick map, with no switch inside
            if (linear_stick and mode == STICK and 1 <= j < n_brk and t == n_t[j - 1]
                    and t_step == n_t[j] and (i_out == t_out.shape[0] or t_out[i_out] >= t_step)):
                # a whole breakpoint interval in stick: the step is the precomputed linear map
                if map_h == 0.0:
                    stick_map(p, aux, h, k, ytmp, ya, m)
                    map_h = h
                    k0_valid = False
                    stats[STAT_RHS] += 7 * (n + 2)
                if abs(h - map_h) <= MAP_H_TOL * map_h:
                    _, nd_start = stage_forcing(f, 0.0, h)
                    _apply_map(m, y, nd_start, nd1, acc)
                    err = _take_map_step(y, acc, rtol, atol_v, ynew)
                    k0_valid = False
                    if err <= 1.0:
                        g1, g2 = switches_with(STICK, ynew, p, aux, tau + h, ns1, nd1, acc[2 * n],
                                               acc[2 * n + 1], ns1, v0x, v0y, v0z)
                        mapped = min(g1, g2) > 0.0
            if not mapped:
                # --- one Dormand-Prince step -----------------------------------------------
                if not k0_valid:
                    ns, nd = stage_forcing(f, 0.0, h)
                    rhs(y, p, aux, mode, tau, ns, nd, k[0])
                    stats[STAT_RHS] += 1
                    k0_valid = True
                for st in range(1, 6):
                    c = rk.C[st]
                    rk.stage_state(y, k, h, st, ytmp)
                    ns, nd = stage_forcing(f, c, h)
                    rhs(ytmp, p, aux, mode, t - t_start + c * h, ns, nd, k[st])
                rk.solution(y, k, h, ynew)
                fry, frz, n_end = rhs(ynew, p, aux, mode, t - t_start + h, ns1, nd1, k[6])
                stats[STAT_RHS] += 6
                err = rk.error_norm(y, ynew, k, h, rtol, atol_v)
                if not err <= 1.0:  # also rejects NaN
                    stats[STAT_REJECTED] += 1
                    h *= rk.reject_factor(err)
                    rejected = True
                    continue
                g1, g2 = switches_with(mode, ynew, p, aux, t - t_start + h, ns1, nd1, fry, frz,
                                       n_end, v0x, v0y, v0z)
            stats[STAT_STEPS] += 1
            t_new = t_step
            probing = probes(mode)
            dense_ready = False
            if probing or (i_out < t_out.shape[0] and t_out[i_out] < t_new):
                rk.dense_coefficients(y, ynew, k, h, r)
                dense_ready = True
            # --- switch detection -------------------------------------------------------------
            hit_lo = 0.0
            hit_hi = -1.0
            if probing:  # the breakpoints of N(t) inside the step, then its end
                jp = n_brk if stick_safe(y, ynew, p, n_t, n_s, j, t, t_new) else j
                prev = 0.0
                while jp < n_brk and n_t[jp] < t_new:
                    theta = (n_t[jp] - t) / h
                    if switch_at(mode, r, theta, t, h, t_start, p, aux, n_t, n_s, n_d, v0x, v0y,
                                 v0z, ya) <= 0.0:
                        hit_lo = prev
                        hit_hi = theta
                        break
                    prev = theta
                    jp += 1
                if hit_hi < 0.0 and min(g1, g2) <= 0.0:
                    hit_lo = prev
                    hit_hi = 1.0
            elif min(g1, g2) <= 0.0:  # in slip this includes a reversal within the step
                hit_hi = 1.0
            if hit_hi > 0.0:
                if not dense_ready:
                    rk.dense_coefficients(y, ynew, k, h, r)
                hit_hi = first_crossing(mode, r, hit_lo, hit_hi, t, h, t_start, p, aux, n_t, n_s,
                                        n_d, v0x, v0y, v0z, ya, bracket)
                t_new = t + hit_hi * h
                rk.dense(r, hit_hi, ynew)
            # --- output on the grid inside (t, t_new] -----------------------------------------
            while i_out < t_out.shape[0] and t_out[i_out] <= t_new:
                if hit_hi < 0.0 and t_out[i_out] == t_new:
                    store(ynew, out, i_out)
                else:
                    rk.dense(r, min((t_out[i_out] - t) / h, 1.0), ya)
                    store(ya, out, i_out)
                i_out += 1
            # --- accept -----------------------------------------------------------------------
            t = t_new
            for i in range(n):
                y[i] = ynew[i]
            tau = t - t_start
            if hit_hi > 0.0:
                stats[STAT_EVENTS] += 1
                if stats[STAT_EVENTS] > MAX_EVENTS:
                    return FAILED
                mode, h = after_switch(mode, y, t, tau, p, aux, n_t, n_s, n_d, v0x, v0y, v0z, k,
                                       rtol, atol_v, max_step, ytmp, stats)
            else:
                if not mapped:
                    for i in range(n):
                        k[0, i] = k[6, i]
                h = min(h * rk.pi_factor(err, err_old, rejected), max_step)
                err_old = max(err, 1e-10)
                rejected = False
            v0x, v0y, v0z = velocity(y, p, aux, tau)
        while i_out < t_out.shape[0]:
            store(y, out, i_out)
            i_out += 1
        return OK

    return simulate_one


def compile_kernel(model: str | Compiled, batch: bool = True) -> None:
    """Compile (or load from numba's cache) the model's driver for the argument types every
    caller passes, so that a timed run measures the integration, not the JIT. ``batch=False``:
    the one run only (:func:`run`), for a caller that never runs a batch: the batch costs a
    third as much again to compile cold (it re-optimises the one run inside it)."""
    from numba import types

    one, many = kernel(model)
    v, m, f = types.float64[::1], types.float64[:, ::1], types.float64
    one.compile((v, v, v, v, m, m, f, f, f, m, types.int64[::1]))
    if batch:
        many.compile((m, v, v, v, m, m, f, f, f, types.float64[:, :, ::1], types.int64[:, ::1],
                      types.int64[::1]))


def run(p, y0, t_out, pen_t, pen_d, pen_r, rtol=1e-6, atol=1e-10, max_step=np.inf,
        model: str | Compiled = "paper"):
    """One simulation of ``model`` (its name or its compiled interface): returns (states
    (n, n_out), stats dict). Raises ComputationError on failure."""
    from berthcli.errors import ComputationError

    model = compiled(model)
    one, _ = kernel(model)
    t_out = np.ascontiguousarray(t_out, dtype=np.float64)
    out = np.empty((t_out.size, model.n_out))
    stats = np.zeros(N_STATS, dtype=np.int64)
    status = one(
        np.ascontiguousarray(p, dtype=np.float64), np.ascontiguousarray(y0, dtype=np.float64),
        t_out, *_pen(pen_t, pen_d, pen_r), rtol, atol, max_step, out, stats,
    )  # fmt: skip
    if status == TOO_STIFF:
        raise ComputationError(f"kernel: {too_stiff(p, model)}")
    if status != OK:
        raise ComputationError("kernel: step size underflow or too many stick-slip switches")
    return out, _stats_dict(stats)


def run_batch(P, y0, t_out, pen_t, pen_d, pen_r, rtol=1e-6, atol=1e-10, max_step=np.inf,
              model: str | Compiled = "paper"):
    """A batch of simulations: (states (b, n, n_out), stats (b, 4), status (b,) OK = 0)."""
    model = compiled(model)
    _, batch = kernel(model)
    P = np.ascontiguousarray(np.atleast_2d(P), dtype=np.float64)
    t_out = np.ascontiguousarray(t_out, dtype=np.float64)
    out = np.empty((P.shape[0], t_out.size, model.n_out))
    stats = np.zeros((P.shape[0], N_STATS), dtype=np.int64)
    status = np.zeros(P.shape[0], dtype=np.int64)
    batch(
        P, np.ascontiguousarray(y0, dtype=np.float64), t_out, *_pen(pen_t, pen_d, pen_r), rtol,
        atol, max_step, out, stats, status,
    )  # fmt: skip
    return out, stats, status


def too_stiff(p, model: str | Compiled = "paper") -> str:
    """Why a run was abandoned for its work budget, naming the stiffest mode."""
    name, rate = compiled(model).stiffest_rate(np.asarray(p, dtype=np.float64))
    return (f"too stiff for the explicit method: the mean step fell below {MIN_MEAN_STEP:g} s "
            f"after {WORK_STEPS} steps; the stiffest mode is {name} = {rate:.3g} 1/s (check the "
            "parameters, or try an implicit solver: ode15s, ode23t)")


def _pen(pen_t, pen_d, pen_r):
    return (
        np.ascontiguousarray(pen_t, dtype=np.float64),
        np.ascontiguousarray(pen_d, dtype=np.float64),
        np.ascontiguousarray(pen_r, dtype=np.float64),
    )


def _stats_dict(stats) -> dict[str, int]:
    return {
        "steps": int(stats[STAT_STEPS]),
        "rejected": int(stats[STAT_REJECTED]),
        "rhs_evaluations": int(stats[STAT_RHS]),
        "switches": int(stats[STAT_EVENTS]),
    }
