"""The cooperative reference of a campaign (``reference = "cooperative"``; docs/formats.md,
"Cooperative campaigns"): each case is the campaign's cooperative scenario
(:mod:`berthcli.io.coop_config`) with its factors applied, run on a worker by the cooperative
generator (:mod:`berthcli.multibody.coop_trace`: the same run, checks, columns and meta as
``berth reference generate`` on that scenario) into one N-body trace of the campaign's duration,
whose first 25 ms are the window validate scores.

Factors (:data:`berthcli.campaign.design.COOP_FACTORS`, SI units):

``speed_a``, ``speed_b``
    m/s: servicer A's (B's) approach speed relative to the target. That servicer's
    centre-of-mass velocity and its arm's (``ee_velocity``), both relative to the target's
    (which is the scenario's), are scaled by ``speed / |velocity - target velocity|``: the
    scenario's approach of that servicer at another speed.
``direction_a``, ``direction_b``
    unit vectors (normalised): the servicer's approach direction relative to the target; its
    two relative velocities are turned by the smallest rotation taking the scenario's
    direction onto it. Categorical, as the single reference's ``direction``. (A grasp closing
    after t0 stays on its bar only while its arm's velocity relative to the target has no
    component along the clamp normal, x: a direction turned about x keeps it so.)
``capture_b``
    s after t0: when servicer B's jaws close (A's grasp holds from t0), rounded to the
    integration step (MuJoCo closes the jaws at a step; the trace's layout records the instant
    as run).
``preload``
    N per clamp, both grasps.
``friction``
    MuJoCo's one Coulomb coefficient (the scenario's ``mu_d``); validate gives the LPM it as
    ``mu_d`` (``mu_s`` raised to it when below).
"""

from __future__ import annotations

from dataclasses import replace
from typing import Any

import numpy as np

from berthcli.campaign.design import rotation
from berthcli.errors import BerthError
from berthcli.io.coop_config import CoopScenario, Servicer

GENERATOR = "berth campaign generate (cooperative)"


def _servicer(sv: Servicer, factors: dict[str, Any], dt: float,
              target: tuple[float, float, float]) -> Servicer:
    """One servicer with its factors: speed and direction of its two velocities relative to
    the ``target``'s, capture, preload."""
    s = sv.name
    u = np.asarray(target, dtype=np.float64)
    v = np.array([sv.velocity, sv.ee_velocity], dtype=np.float64) - u
    speed0 = float(np.linalg.norm(v[0]))
    changes: dict[str, Any] = {}
    if f"speed_{s}" in factors or f"direction_{s}" in factors:
        if speed0 == 0.0:
            raise BerthError(f"[servicers.{s}] velocity is the target's: the campaign's "
                             f"speed_{s} and direction_{s} factors need an approach direction")
        d0 = v[0] / speed0
        v *= factors.get(f"speed_{s}", speed0) / speed0
        d = np.asarray(factors.get(f"direction_{s}", d0), dtype=np.float64)
        v = v @ rotation(d0, d).T + u
        changes["velocity"] = tuple(float(x) for x in v[0])
        changes["ee_velocity"] = tuple(float(x) for x in v[1])
    if f"capture_{s}" in factors:
        changes["capture"] = round(factors[f"capture_{s}"] / dt) * dt
    if "preload" in factors:
        changes["preload"] = float(factors["preload"])
    return replace(sv, **changes)


def case_scenario(sc: CoopScenario, factors: dict[str, Any], dt: float) -> CoopScenario:
    """The cooperative scenario of one case (module docstring); ``dt``: the integration step a
    capture is rounded to."""
    servicers = tuple(_servicer(sv, factors, dt, sc.target_velocity) for sv in sc.servicers)
    mu = float(factors.get("friction", sc.mu))
    return replace(sc, servicers=servicers, mu=mu)


def specs(campaign: Any, scenario_sha256: str) -> list[dict[str, Any]]:
    """The worker's input of every case (:func:`run_case`): name, factors, case scenario."""
    from berthcli.io.coop_config import load_coop_scenario
    from berthcli.multibody.generate import sampling

    sc, dt = load_coop_scenario(campaign.scenario), sampling().dt
    return [{"name": n, "factors": f, "scenario": case_scenario(sc, f, dt),
             "scenario_sha256": scenario_sha256, "duration": campaign.duration}
            for n, f in zip(campaign.names, campaign.cases, strict=True)]


def run_case(spec: dict[str, Any]) -> dict[str, Any]:
    """One cooperative case on a worker: its checked N-body trace, or the error that stopped it
    (:func:`berthcli.campaign.engine.recorded`: never raises)."""
    from berthcli.campaign.engine import recorded

    return recorded(_case_trace, spec)


def _case_trace(spec: dict[str, Any]):
    """The case's checked N-body trace from the cooperative multibody reference."""
    from berthcli.io.traces import Trace
    from berthcli.multibody import coop_trace as ct
    from berthcli.multibody.coop import run
    from berthcli.multibody.generate import sampling

    sc, samp = spec["scenario"], sampling()
    rows = samp.rows(spec["duration"], "duration")
    r = run(sc, spec["duration"], samp)
    meta = ct.trace_meta(r, rows, ct.check_window(r, rows), spec["scenario_sha256"])
    meta["generator"] = GENERATOR
    meta["campaign"] = {"case": spec["name"], "factors": spec["factors"]}
    return Trace(ct.trace_data(r, rows, sc.t0), meta)
