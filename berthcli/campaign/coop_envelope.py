"""``berth campaign validate`` on a cooperative campaign (``reference = "cooperative"``): the
composed LPM of a cooperative LPM scenario (``--scenario``, ``model = "cooperative"``,
configs/coop.toml; its ``params`` or ``--params``) scored on every case as ``berth validate``
scores a cooperative trace (docs/validation.md, "Cooperative berthing"): as the scenario's
``[contact] penetration`` says (trace-driven, or free-running: its grasps' jaws), by
:func:`berthcli.fit.coop.case_of`, :func:`~berthcli.fit.coop.run` and
:func:`~berthcli.fit.coop.scores` over the first 25 ms and over the long window (the case's
trace, at most 0.5 s). The case's friction coefficient is the LPM's ``mu_d`` (``mu_s`` raised
to it when below); its speeds, capture and preload reach the LPM through the trace (start state,
the layout's capture instants, the clamps' penetrations).

The result is an :class:`berthcli.campaign.envelope.Envelope`, so the envelope report
(:mod:`berthcli.report.envelope`) writes it as it writes a single-reference campaign's.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

from berthcli.campaign.design import COOP_FACTORS
from berthcli.campaign.envelope import (
    CaseResult,
    CaseScores,
    Envelope,
    case_trace,
    evaluate,
    factors_of,
    read_folder,
)
from berthcli.errors import BerthError, is_file

#: s: the windows berth validate scores a cooperative trace over (berthcli.api.coop.WINDOWS);
#: the long one is the case's whole trace when shorter
HORIZONS = (0.025, 0.5)
MODEL = "cooperative"  # the envelope's model key (file names: envelope_cooperative.csv)


def _finite(value: Any) -> Any:
    """A JSON-ready copy: NaN (an R² of a channel without variance) as None."""
    if isinstance(value, dict):
        return {k: _finite(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [_finite(v) for v in value]
    if isinstance(value, float) and not math.isfinite(value):
        return None
    return value


@dataclass(frozen=True)
class CoopScores:
    """The figures of :func:`berthcli.fit.coop.scores` over one window, read as the envelope
    reads a :class:`berthcli.fit.scores.Scores`."""

    t0: float
    t1: float
    samples: int
    figures: dict[str, Any]

    @property
    def mean_displacement(self) -> float | None:
        """The mean R² of the absolute positions, every body and axis."""
        v = self.figures["mean_r2_position"]
        return v if math.isfinite(v) else None

    @property
    def worst_deformation(self) -> tuple[float | None, str]:
        """The largest NRMSE of a scored coupling deformation, and its channel (``grasp b x``)."""
        worst: tuple[float | None, str] = (None, "")
        for name, c in self.figures["couplings"].items():
            for axis, v, ok in zip("xyz", c["nrmse"], c["scored"], strict=True):
                if ok and math.isfinite(v) and (worst[0] is None or v > worst[0]):
                    worst = (v, f"{name} {axis}")
        return worst

    def json(self) -> dict[str, Any]:
        return {"window": [self.t0, self.t1], "samples": self.samples, **_finite(self.figures)}


@dataclass
class CoopEnvelope(Envelope):
    """A cooperative LPM scenario and its parameters over a cooperative campaign."""

    params_file: Path | None = None

    @property
    def params_path(self) -> Path | None:
        return self.params_file

    @property
    def positions_note(self) -> str:
        """Which positions the mean R² averages: every recorded body's x y z that moves at
        least 1 µm over the window (:func:`berthcli.fit.coop.scores`)."""
        for c in self.scored:
            bodies = len(next(iter(c.scores.values())).window.figures["bodies"])
            return f"{3 * bodies} channels, each scored where it moves >= 1 µm"
        return "no case scored"


def _window(model: Any, trace: Any, duration: float | None) -> CoopScores:
    from berthcli.fit import coop

    case = coop.case_of(model, trace, duration)
    return CoopScores(float(case.t[0]), float(case.t[-1]), int(case.t.size),
                      coop.scores(model, case, coop.run(model, case)))


def score_case(model: Any, trace: Any) -> CaseScores:
    """One case: 25 ms and the long window (the trace's length, at most 0.5 s); the whole
    trace too when it is longer."""
    length = round(float(trace.t[-1] - trace.t[0]), 9)
    spans = sorted({min(h, length) for h in HORIZONS})
    horizons = {h: _window(model, trace, h) for h in spans}
    window = horizons[spans[-1]] if length <= spans[-1] else _window(model, trace, None)
    return CaseScores(window, horizons)


def lpm_of(scenario: Path | str | None, params: Path | str | None) -> tuple[Any, Path | None]:
    """The cooperative LPM (``--scenario``) with ``--params`` (default: the scenario's own
    ``params``), and the parameter file used."""
    from berthcli.io.coop_model import is_cooperative_model, load_coop_model, load_coop_params

    if scenario is None:
        raise BerthError("--scenario: a cooperative campaign is scored by the composed LPM: give "
                         'a cooperative LPM scenario (model = "cooperative", e.g. '
                         "configs/coop.toml)")
    if not is_file(Path(scenario)):
        raise BerthError(f"--scenario: no such file: {scenario}")
    if not is_cooperative_model(scenario):
        raise BerthError(f"--scenario: {scenario} is not a cooperative LPM scenario (model = "
                         '"cooperative", e.g. configs/coop.toml), which scores a cooperative '
                         "campaign")
    model = load_coop_model(scenario)
    if params is None:
        return model, model.params
    return model.with_values(load_coop_params(params, model)), Path(params)


def evaluate_coop(folder: Path, record: dict[str, Any], rows: dict[str, dict[str, str]],
                  scenario: Path | str | None, params: Path | str | None) -> CoopEnvelope:
    """Score the cooperative LPM on every finished case of a checked cooperative campaign
    folder; a failed case is listed, not scored."""

    model, used = lpm_of(scenario, params)
    if not rows:
        raise BerthError(f"{folder}: no manifest.csv rows: generate the campaign first")
    names = [f for f in COOP_FACTORS if any(f in c["factors"] for c in record["cases"])]
    label = (f"cooperative LPM ({model.path.name}, parameters "
             f"{used.name if used is not None else 'as the scenario states them'})")
    results = []
    for c in record["cases"]:
        name, factors = c["case"], factors_of(c["factors"], names)
        row = rows.get(name)
        if row is None or row["status"] != "ok":
            results.append(CaseResult(name, factors, "failed",
                                      row["error"] if row else "not generated yet"))
            continue
        trace = case_trace(folder, row, name)
        lpm = model
        if "friction" in factors:
            mu = factors["friction"]
            lpm = replace(model, mu_d=mu, mu_s=max(model.mu_s, mu))
        result = CaseResult(name, factors, "ok")
        result.scores[(MODEL, model.penetration)] = score_case(lpm, trace)
        results.append(result)
    return CoopEnvelope(folder, record, model, None, [(MODEL, label)], (model.penetration,),
                        names, results, params_file=used)


def evaluate_campaign(folder: Path | str, params: Path | str | None = None,
                      scenario: Path | str | None = None) -> Envelope:
    """``berth campaign validate``: a cooperative campaign by :func:`evaluate_coop`, any other
    by :func:`berthcli.campaign.envelope.evaluate`."""
    folder = Path(folder)
    record, rows = read_folder(folder)
    if record.get("reference") == "cooperative":
        return evaluate_coop(folder, record, rows, scenario, params)
    return evaluate(folder, params=params, scenario=scenario, read=(record, rows))
