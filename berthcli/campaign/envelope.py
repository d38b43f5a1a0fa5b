"""``berth campaign validate``: one parameter set scored on every case of a campaign (a
cooperative campaign's by :mod:`berthcli.campaign.coop_envelope`, into the same Envelope).

Each finished case's trace is run by every model of the parameter file (the paper's eq. (7)
and/or the extended LPM, docs/models.md) with both clamp force sources: ``trace`` (the
multibody penetrations, as the paper) and ``model`` (free-running jaws: nothing read after the
first sample), and scored as ``berth validate`` scores a trace (docs/validation.md): the paper's
mean R² of absolute positions and the deformation coordinates (arm deflection, grasp motion;
R² and NRMSE = RMS error / range) over the case's window and over each horizon it covers
(25 ms, 0.1 s, 0.5 s).

The LPM scenario of a case is the campaign's scenario (or ``--scenario``) with the case's
factors applied (:func:`berthcli.campaign.generate.case_scenario`: its friction coefficient and
hold preload; its initial state comes from the trace). The LPM keeps the scenario's geometry, so
a grasp offset is a condition the model is not told about.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from berthcli.campaign.design import FACTORS, is_direction
from berthcli.campaign.generate import CAMPAIGN_FILE, case_scenario, checked_rows, read_record
from berthcli.errors import BerthError, is_file, show
from berthcli.fit.scores import HORIZONS, Scores, horizon_scores, score
from berthcli.io.config import ParamFile, Scenario, load_scenario
from berthcli.io.param_files import load_params
from berthcli.io.traces import meta_path, sha256_file
from berthcli.validate import Model, models_for

SOURCE_LABELS = {"trace": "trace-driven", "model": "free-running"}


@dataclass(frozen=True)
class CaseScores:
    """One model with one clamp force source on one case: the whole trace and each horizon."""

    window: Scores
    horizons: dict[float, Scores]

    @property
    def longest(self) -> Scores:
        """The scores over the longest horizon the case covers (else its whole window)."""
        return self.horizons[max(self.horizons)] if self.horizons else self.window


@dataclass
class CaseResult:
    name: str
    factors: dict[str, Any]
    status: str  # ok | failed (the multibody run failed: nothing to score)
    error: str = ""
    scores: dict[tuple[str, str], CaseScores] = field(default_factory=dict)  # (model, source)


@dataclass
class Envelope:
    """A parameter file over a campaign: per case scores, for every model and source."""

    folder: Path
    record: dict[str, Any]
    scenario: Scenario
    params: ParamFile | None
    models: list[tuple[str, str]]  # (key, label)
    sources: tuple[str, ...]
    factor_names: list[str]
    cases: list[CaseResult]
    warnings: list[str] = field(default_factory=list)  # the traces' physics checks

    @property
    def params_path(self) -> Path | None:
        """The parameter file scored (None: the scenario's shipped ones)."""
        return self.params.path if self.params is not None else None

    @property
    def positions_note(self) -> str:
        """Which absolute positions the mean R² averages: chaser, target, ee, x y z."""
        return "9 channels"

    @property
    def scored(self) -> list[CaseResult]:
        return [c for c in self.cases if c.status == "ok"]

    def worst(self, model: str, source: str) -> dict[str, CaseResult | None]:
        """The case of lowest absolute R² and the case of largest deformation NRMSE (longest
        horizon)."""
        def r2(c: CaseResult) -> float:
            v = c.scores[(model, source)].longest.mean_displacement
            return math.inf if v is None else v

        def nrmse(c: CaseResult) -> float:
            v = c.scores[(model, source)].longest.worst_deformation[0]
            return -math.inf if v is None else v

        scored = self.scored
        return {"r2": min(scored, key=r2) if scored else None,
                "nrmse": max(scored, key=nrmse) if scored else None}


def factors_of(record_factors: dict[str, Any], names: list[str]) -> dict[str, Any]:
    """A case's factors as the design drew them (a direction as a tuple)."""
    return {n: tuple(v) if is_direction(n) else v for n, v in record_factors.items()
            if n in names}


def read_folder(folder: Path) -> tuple[dict[str, Any], dict[str, dict[str, str]]]:
    """A campaign folder held to what generate recorded: (record, manifest rows by case);
    :func:`berthcli.campaign.generate.read_record` and ``checked_rows``."""
    record = read_record(folder)
    return record, checked_rows(folder, record)


def models_of(sc: Scenario, pf: ParamFile | None) -> list[Model]:
    """The models a parameter file validates (as ``berth validate``): the scenario's shipped
    files when none is given."""
    from berthcli.validate import validated_params

    return models_for(sc, pf or validated_params(sc, None))


def evaluate(folder: Path | str, params: Path | str | None = None,
             scenario: Path | str | None = None, cases: list[str] | None = None,
             param_file: ParamFile | None = None,
             read: tuple[dict[str, Any], dict[str, dict[str, str]]] | None = None) -> Envelope:
    """Score a parameter file on the finished cases of a single-reference campaign folder
    (``cases``: only these; ``read``: the folder's :func:`read_folder`, when the caller has
    it); a failed case is listed, not scored."""
    from berthcli.io.inputs import checked

    folder = Path(folder)
    record, rows = read if read is not None else read_folder(folder)
    if record.get("reference") == "cooperative":
        raise BerthError(f"{folder}: a cooperative campaign (reference = \"cooperative\"): "
                         "berth campaign validate scores it with the composed LPM (--scenario "
                         "configs/coop.toml); a single-reference parameter file does not apply")
    sc_path = Path(scenario) if scenario is not None else Path(record["scenario"])
    if not is_file(sc_path):
        if scenario is not None:
            raise BerthError(f"--scenario: no such file: {sc_path}")
        raise BerthError(f"{folder / CAMPAIGN_FILE}: scenario: no such file: {sc_path} (the folder "
                         "was generated elsewhere? give --scenario with the scenario it was "
                         f"generated from, sha256 {str(record.get('scenario_sha256'))[:12]}…)")
    if scenario is None and sha256_file(sc_path) != record["scenario_sha256"]:
        raise BerthError(f"{folder / CAMPAIGN_FILE}: scenario: {sc_path} has changed since the "
                         f"campaign was generated from it (sha256 {sha256_file(sc_path)[:12]}…, "
                         f"recorded {record['scenario_sha256'][:12]}…); give --scenario to score "
                         "against a scenario of your choice")
    from berthcli.io.coop_model import is_cooperative_model

    if is_cooperative_model(sc_path):
        raise BerthError(f"--scenario: {sc_path} is a cooperative LPM scenario, but {folder} is a "
                         "single-reference campaign (one chaser, arm and grasp); give the "
                         "scenario it was generated from, or none")
    base = load_scenario(sc_path)
    pf = param_file if param_file is not None else (
        load_params(params) if params is not None else None)
    if not rows:
        raise BerthError(f"{folder}: no manifest.csv rows: generate the campaign first")
    names = [f for f in FACTORS if any(f in c["factors"] for c in record["cases"])]
    drawn = {c["case"]: factors_of(c["factors"], names) for c in record["cases"]}
    wanted = cases if cases is not None else [c["case"] for c in record["cases"]]
    free = base.geometry is not None and base.geometry.jaws is not None
    sources = ("trace", "model") if free else ("trace",)
    results, labels, warned = [], {}, []
    for name in wanted:
        row = rows.get(name)
        factors = drawn.get(name, {})
        if row is None:
            results.append(CaseResult(name, factors, "failed", "not generated yet"))
            continue
        if row["status"] != "ok":
            results.append(CaseResult(name, factors, "failed", row["error"]))
            continue
        trace = case_trace(folder, row, name)
        model = record.get("multibody_model")  # the campaign's [multibody]: its preload
        sc = case_scenario(base, factors, model.get("preload") if isinstance(model, dict) else None)
        warned += checked(trace, sc, pf)
        result = CaseResult(name, factors, "ok")
        for model in models_of(sc, pf):
            labels[model.key] = model.label
            for source in sources:
                run = model.simulate(trace, sc.solver.name, source)
                result.scores[(model.key, source)] = CaseScores(
                    score(trace, run.trace), horizon_scores(trace, run.trace, HORIZONS))
        results.append(result)
    return Envelope(folder, record, base, pf, list(labels.items()), sources, names, results,
                    warned)


def case_trace(folder: Path, row: dict[str, str], name: str):
    """Case ``name``'s trace of its manifest ``row``, refused in one line when its sidecar says
    it is another case's (a swapped pair of files)."""
    from berthcli.io.traces import read_trace

    trace = read_trace(folder / row["trace"])
    own = trace.meta.get("campaign")
    if isinstance(own, dict) and own.get("case") not in (None, name):
        raise BerthError(f"{meta_path(folder / row['trace'])}: campaign.case: "
                         f"{show(own.get('case'))}, but it is the sidecar of {name}'s trace "
                         "(swapped?)")
    return trace


def training_split(folder: Path | str, train: str, seed: int) -> tuple[list[str], list[str]]:
    """``--train``: a FRACTION in (0, 1) of the finished cases, drawn by a permutation seeded
    with the calibration seed (at least one case each side), or a comma-separated LIST of case
    names. Returns (training, held-out) case names in design order."""
    import numpy as np

    folder = Path(folder)
    _, rows = read_folder(folder)
    ok = [name for name, r in rows.items() if r["status"] == "ok"]
    if not ok:
        raise BerthError(f"--campaign: {folder} has no finished case")
    from berthcli.io.numtext import FLOAT, NON_FINITE, strip_cell

    text = strip_cell(train)  # a number in berthcli.io.numtext's grammar is a fraction
    fraction = float(text) if FLOAT.fullmatch(text) or NON_FINITE.fullmatch(text) else None
    if fraction is not None:
        if not (math.isfinite(fraction) and 0.0 < fraction < 1.0):
            raise BerthError(f"--train: a fraction must lie strictly between 0 and 1, got {text}")
        if len(ok) < 2:
            raise BerthError(f"--train: {folder} has {len(ok)} finished case; a fraction needs "
                             "two (one to train on, one to validate)")
        n = min(max(1, round(fraction * len(ok))), len(ok) - 1)
        order = np.random.default_rng(seed).permutation(len(ok))
        chosen = {ok[i] for i in order[:n]}
    else:
        chosen = set()
        for name in (p.strip() for p in text.split(",")):
            if name not in ok:
                why = "not a finished case" if name else "an empty case name"
                raise BerthError(f"--train: {name!r}: {why} of {folder} (manifest.csv)")
            chosen.add(name)
    return [n for n in ok if n in chosen], [n for n in ok if n not in chosen]
