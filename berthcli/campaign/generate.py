"""``berth campaign generate``: the multibody reference of every case of a campaign, on Dask.

Each case is the campaign's scenario with its factors applied (:func:`case_scenario`), run by
:func:`berthcli.multibody.generate.run` on a worker, checked as ``berth reference generate``
checks its traces (both clamps in contact throughout, momentum, the contact law), and returned
to the client, which writes ``<case>.csv`` and its meta into the campaign folder and rewrites
``manifest.csv`` after every case (so a crash loses only the cases still running). A
cooperative campaign's case (``reference = "cooperative"``) is built and run by
:mod:`berthcli.campaign.coop` instead; the folder is the same.

- ``campaign.json``: the design as drawn (factors per case, seed, duration, the scenario and its
  sha256) and a fingerprint of what decides the traces; a folder holding another design is
  refused, so that a re-run can never mix two campaigns;
- ``manifest.csv``: one row per case: its factors, ``status`` (ok | failed), ``trace``,
  ``sha256``, ``wall_s`` (worker wall time of the case) and ``error``.

A re-run skips the cases whose row says ok and whose trace still has the recorded sha256, and
runs the rest (failed cases are retried: a deterministic failure fails again, an interrupted
run resumes). MuJoCo runs are deterministic and every case is independent, so the traces are
byte-identical whatever the number of workers or the cluster.
"""

from __future__ import annotations

import contextlib
import csv
import io
import json
import math
import re
import secrets
import time
from collections.abc import Callable
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np

from berthcli.campaign.design import (
    DESIGNS,
    MAX_CASES,
    MAX_DURATION,
    REFERENCES,
    Campaign,
    factor_problem,
    factor_table,
    factor_text,
    fingerprint,
    is_direction,
    load_campaign,
    parse_factor,
    rotation,
)
from berthcli.errors import BerthError, is_file, show
from berthcli.io.config import Scenario, load_scenario
from berthcli.io.numtext import FLOAT
from berthcli.io.sidecar import read_json_object
from berthcli.io.traces import meta_path, sha256_file

CAMPAIGN_FILE = "campaign.json"
MANIFEST_FILE = "manifest.csv"
STATUS = ("ok", "failed")
DEFAULT_PRELOAD = 150.0  # N, the multibody model's default (berthcli.multibody.model)


def case_scenario(sc: Scenario, factors: dict[str, Any],
                  preload: float | None = None) -> Scenario:
    """The scenario of one case (the factors as :mod:`berthcli.campaign.design` defines them):
    its initial velocities, friction and the hold penetrations of its preload (``preload``:
    the model's, when no factor sets it; default that of the scenario's model)."""
    v = np.array(sc.velocities, dtype=np.float64)  # chaser, target, ee
    speed0 = float(np.linalg.norm(v[0]))
    moved = any(f in factors for f in ("speed", "direction", "ee_rate", "target_rate"))
    if moved and speed0 == 0.0:
        raise BerthError(f"{sc.path}: [initial] chaser_v is zero: the campaign's speed and "
                         "direction factors need an approach direction")
    if moved:
        d0 = v[0] / speed0
        v *= factors.get("speed", speed0) / speed0
        d = np.asarray(factors.get("direction", d0), dtype=np.float64)
        v = v @ rotation(d0, d).T
        v[2] += factors.get("ee_rate", 0.0) * d
        v[1] += factors.get("target_rate", 0.0) * d
    friction = sc.friction
    if "friction" in factors:
        mu = factors["friction"]
        friction = replace(friction, mu_d=mu, mu_s=max(friction.mu_s, mu))
    if preload is None:
        preload = sc.reference.model.preload if sc.reference is not None else DEFAULT_PRELOAD
    preload = factors.get("preload", preload)
    contact = replace(sc.contact, hold_sx=preload / sc.contact.k_sx,
                      hold_dx=preload / sc.contact.k_dx)
    velocities = tuple(tuple(float(x) for x in row) for row in v)
    return replace(sc, velocities=velocities, friction=friction, contact=contact)


def run_case(spec: dict[str, Any]) -> dict[str, Any]:
    """One case of the bundled reference on a worker (:func:`recorded`)."""
    from berthcli.campaign.engine import recorded

    return recorded(_case_trace, spec)


def _case_trace(spec: dict[str, Any]):
    """The case's checked trace from the bundled multibody reference."""
    from berthcli.io.model_spec import ReferenceSettings
    from berthcli.io.traces import Trace
    from berthcli.multibody import generate as mb

    factors = spec["factors"]
    sc = spec["scenario"]
    samp = mb.sampling()
    rows = samp.rows(spec["duration"], "duration")
    model = spec.get("model")
    reference = None if model is None else ReferenceSettings(
        model=model, target_w=sc.reference.target_w if sc.reference else (0.0, 0.0, 0.0))
    r = mb.run(sc, spec["duration"], samp, preload=factors.get("preload"),
               grasp_offset=factors.get("grasp_offset", 0.0), reference=reference)
    checks = mb.check_window(r, rows)
    meta = mb.trace_meta(r, rows, checks, spec["scenario_sha256"])
    meta["generator"] = "berth campaign generate"
    meta["campaign"] = {"case": spec["name"], "factors": factors}
    return Trace(mb.trace_data(r, rows), meta)


# --------------------------------------------------------------------------------------------
# the campaign folder
# --------------------------------------------------------------------------------------------
def manifest_header(campaign: Campaign) -> list[str]:
    return ["case", *campaign.factor_names, "status", "trace", "sha256", "wall_s", "error"]


MANIFEST_MAX_BYTES = 64 << 20  # 10 000 cases take about 2 MiB
RECORD_MAX_BYTES = 16 << 20
SHA256 = re.compile(r"[0-9a-f]{64}")
NEEDED = ("case", "status", "trace", "sha256")


def read_manifest(folder: Path, header: list[str] | None = None) -> list[dict[str, str]]:
    """The rows of ``manifest.csv`` (empty when there is none): every row as wide as the
    header, naming case, status, trace and sha256, each case once (``header``: exactly these
    columns, in this order); one BerthError line naming the row otherwise."""
    path = Path(folder) / MANIFEST_FILE
    if not is_file(path):
        return []
    try:
        if path.stat().st_size > MANIFEST_MAX_BYTES:
            raise BerthError(f"{path}: larger than {MANIFEST_MAX_BYTES >> 20} MiB: not a "
                             "campaign manifest")
        with path.open(newline="", encoding="utf-8") as fh:
            table = list(csv.reader(fh))
    except (OSError, UnicodeDecodeError, csv.Error) as exc:
        raise BerthError(f"{path}: cannot read: {exc}") from None
    if not table:
        return []
    head = table[0]
    if header is not None and head != header:
        raise BerthError(f"{path}: row 1: the columns are {', '.join(head)}, not the campaign's "
                         f"{', '.join(header)} (edited, or the manifest of another campaign?)")
    missing = [c for c in NEEDED if c not in head]
    if missing or len(set(head)) != len(head):
        raise BerthError(f"{path}: row 1: not a campaign manifest header (case, ..., status, "
                         "trace, sha256, wall_s, error)")
    rows, seen = [], {}
    for i, cells in enumerate(table[1:], start=2):
        if len(cells) != len(head):
            raise BerthError(f"{path}: row {i}: {len(cells)} fields, but the header (row 1) "
                             f"names {len(head)} columns")
        row = dict(zip(head, cells, strict=True))
        if row["status"] not in STATUS or not row["case"]:
            raise BerthError(f"{path}: row {i}: not a campaign manifest row (case, status ok "
                             f"or failed), got status {show(row['status'])}")
        if row["case"] in seen:
            raise BerthError(f"{path}: row {i}: case {row['case']} appears twice (rows "
                             f"{seen[row['case']]} and {i})")
        seen[row["case"]] = i
        rows.append(row)
    return rows


def read_record(folder: Path) -> dict[str, Any]:
    """``campaign.json`` as :func:`campaign_record` writes it, checked: the keys validate
    reads typed, the cases named as the design names them with known factors in range, and
    the fingerprint that of its scenario_sha256, duration and cases (an edited record is
    refused). One BerthError line naming the key otherwise."""
    folder = Path(folder)
    path = folder / CAMPAIGN_FILE
    if not folder.is_dir():
        raise BerthError(f"DIR: {folder} is not a folder")
    if not is_file(path):
        raise BerthError(f"{folder}: no {CAMPAIGN_FILE}: not a campaign folder (berth campaign "
                         "generate writes one)")
    inside(folder, path)
    record = read_json_object(path, "a campaign record", RECORD_MAX_BYTES)

    def fail(key: str, why: str) -> BerthError:
        return BerthError(f"{path}: {key}: {why} (berth campaign generate writes it; edited?)")

    for key in ("scenario", "scenario_sha256", "fingerprint"):
        if not isinstance(record.get(key), str):
            raise fail(key, f"must be text, got {show(record.get(key))}")
    for key in ("scenario_sha256", "fingerprint"):
        if not SHA256.fullmatch(record[key]):
            raise fail(key, f"must be a sha256 (64 hex digits), got {show(record[key])}")
    duration = record.get("duration")
    if isinstance(duration, bool) or not isinstance(duration, int | float) or not (
            0 < duration <= MAX_DURATION):
        raise fail("duration", f"must be a number of seconds in (0, {MAX_DURATION:g}], got "
                               f"{show(duration)}")
    reference = record.get("reference", "single")
    if reference not in REFERENCES:
        raise fail("reference", f"must be one of {', '.join(REFERENCES)}, got {show(reference)}")
    cases = record.get("cases")
    if not isinstance(cases, list) or not 0 < len(cases) <= MAX_CASES:
        raise fail("cases", f"must be a list of 1 to {MAX_CASES} cases, got {show(cases)}")
    width = max(3, len(str(len(cases) - 1)))
    names = None
    for i, case in enumerate(cases):
        key = f"cases[{i}]"
        expected = f"case_{i:0{width}d}"
        if not isinstance(case, dict) or case.get("case") != expected:
            got = case.get("case") if isinstance(case, dict) else case
            raise fail(key, f"must be the case {expected} of the design, got {show(got)}")
        if case.get("trace") != f"{expected}.csv":
            raise fail(f"{key}.trace", f"must be {expected}.csv, got {show(case.get('trace'))}")
        factors = case.get("factors")
        if not isinstance(factors, dict) or not factors:
            raise fail(f"{key}.factors", f"must be an object of factors, got {show(factors)}")
        if names is None:
            names = list(factors)
        if sorted(factors) != sorted(names):
            raise fail(f"{key}.factors", f"names {', '.join(factors)}, the first case "
                                         f"{', '.join(names)}")
        for name, value in factors.items():
            why = factor_problem(name, value, reference)
            if why is not None:
                raise fail(f"{key}.factors.{name}", why)
    _check_design(record, names or [], fail, reference)
    model = record.get("multibody_model")
    if model is not None and not isinstance(model, dict):
        raise fail("multibody_model", f"must be an object, got {show(model)}")
    if fingerprint(record["scenario_sha256"], duration, [c["factors"] for c in cases],
                   model, reference) != record["fingerprint"]:
        raise fail("fingerprint", "does not match the record's scenario_sha256, duration and "
                                  "cases")
    return record


def _check_design(record: dict[str, Any], names: list[str], fail: Callable,
                  reference: str) -> None:
    """The record's design and factors (which the envelope report reads: the grid's axes, a
    direction's index), consistent with its cases."""
    if record.get("design") not in DESIGNS:
        raise fail("design", f"must be one of {', '.join(DESIGNS)}, got "
                             f"{show(record.get('design'))}")
    if not isinstance(record.get("campaign", ""), str):
        raise fail("campaign", f"must be text, got {show(record.get('campaign'))}")
    top = record.get("factors")
    if not isinstance(top, dict) or sorted(top) != sorted(names):
        raise fail("factors", f"must name the cases' factors {', '.join(names)}, got {show(top)}")
    for name, values in top.items():
        if not isinstance(values, list) or not values:
            raise fail(f"factors.{name}", f"must be a non-empty list, got {show(values)}")
        for v in values:
            why = factor_problem(name, v, reference)
            if why is not None:
                raise fail(f"factors.{name}", why)
        ranged = record["design"] != "grid" and not is_direction(name)
        if ranged and len(values) != 2:
            raise fail(f"factors.{name}", f"must be [low, high], got {show(values)}")
        for i, case in enumerate(record["cases"]):
            v = case["factors"][name]
            inside_it = values[0] <= v <= values[1] if ranged else v in values
            if not inside_it:
                raise fail(f"cases[{i}].factors.{name}", f"{show(v)} is not of the design's "
                                                         f"factors.{name} {show(values)}")


def inside(folder: Path, path: Path) -> None:
    """Refuse a file of a campaign folder that lies outside it (a symlink out, ``..``)."""
    try:
        real, root = path.resolve(), Path(folder).resolve()
    except (OSError, RuntimeError) as exc:  # a symlink loop
        raise BerthError(f"{path}: cannot resolve: {exc}") from None
    if real.parent != root:
        raise BerthError(f"{path}: lies outside the campaign folder {folder} (it resolves to "
                         f"{real}); a campaign's files are its own")


def checked_rows(folder: Path, record: dict[str, Any]) -> dict[str, dict[str, str]]:
    """The manifest rows of a checked record (:func:`read_record`), each held to what
    :func:`generate` writes: a case of the record with its factors; an ok row with the trace
    ``<case>.csv`` inside the folder whose sha256 is the one recorded; a failed row with its
    error and no trace; no trace without its row. One BerthError line naming the row
    otherwise."""
    folder = Path(folder)
    cases = {c["case"]: c["factors"] for c in record["cases"]}
    table = factor_table(record.get("reference", "single"))
    factor_names = [f for f in table if f in record["cases"][0]["factors"]]
    header = ["case", *factor_names, "status", "trace", "sha256", "wall_s", "error"]
    path = folder / MANIFEST_FILE
    if is_file(path):
        inside(folder, path)
    rows: dict[str, dict[str, str]] = {}
    for i, row in enumerate(read_manifest(folder, header), start=2):
        name = row["case"]
        at = f"{path}: row {i} ({name})"
        if name not in cases:
            raise BerthError(f"{path}: row {i}: case {show(name)} is not a case of "
                             f"{CAMPAIGN_FILE} (renamed?)")
        for f in factor_names:
            try:
                value = parse_factor(f, row[f])
            except ValueError as exc:
                raise BerthError(f"{at}, column {f}: {exc}") from None
            recorded = cases[name][f]
            if value != (tuple(recorded) if is_direction(f) else recorded):
                raise BerthError(f"{at}, column {f}: {row[f]} but {CAMPAIGN_FILE} records "
                                 f"{factor_text(f, recorded)} (edited?)")
        wall = row["wall_s"].strip(" \t")
        if not (FLOAT.fullmatch(wall) or wall == "nan"):
            raise BerthError(f"{at}, column wall_s: {show(row['wall_s'])} is not a number")
        if row["status"] == "failed":  # generate records why, and removes a stale trace
            if row["trace"] or row["sha256"] or not row["error"].strip():
                raise BerthError(f"{at}: a failed case has an error and no trace, but the row "
                                 f"has trace {show(row['trace'])}, sha256 "
                                 f"{show(row['sha256'])}, error {show(row['error'])} (edited?)")
            if is_file(folder / f"{name}.csv"):
                raise BerthError(f"{at}: the case failed, yet {name}.csv is in the folder "
                                 "(generate removes the trace of a failed case; edited?)")
        else:
            check_trace(folder, at, name, row)
        rows[name] = row
    for name in cases:
        if name not in rows and is_file(folder / f"{name}.csv"):
            raise BerthError(f"{path}: no row for {name}, yet {name}.csv is in the folder (a "
                             "row dropped, or a generate interrupted between the two: run berth "
                             "campaign generate again)")
    return rows


def check_trace(folder: Path, at: str, name: str, row: dict[str, str]) -> None:
    """An ok row's trace: ``<case>.csv``, inside the folder (its sidecar too), with the sha256
    the row records."""
    trace = f"{name}.csv"
    if row["trace"] != trace:
        raise BerthError(f"{at}, column trace: {show(row['trace'])}, but the case's trace is "
                         f"{trace} in the campaign folder (edited?)")
    if not SHA256.fullmatch(row["sha256"]):
        raise BerthError(f"{at}, column sha256: {show(row['sha256'])} is not a sha256 (64 hex "
                         "digits)")
    path = folder / trace
    if not is_file(path):
        raise BerthError(f"{at}: {path} is missing (moved or deleted? run berth campaign "
                         "generate again)")
    inside(folder, path)
    if is_file(meta_path(path)) or meta_path(path).is_symlink():
        inside(folder, meta_path(path))
    try:
        digest = sha256_file(path)
    except OSError as exc:
        raise BerthError(f"{path}: cannot read: {exc.strerror or exc}") from None
    if digest != row["sha256"]:
        raise BerthError(f"{at}: {trace} has sha256 {digest[:12]}..., the manifest records "
                         f"{row['sha256'][:12]}... (the trace changed after berth campaign "
                         "generate wrote it; run generate again to remake it)")


def manifest_text(campaign: Campaign, rows: dict[str, dict[str, str]]) -> str:
    out = io.StringIO()
    writer = csv.DictWriter(out, manifest_header(campaign), lineterminator="\n")
    writer.writeheader()
    for name in campaign.names:
        if name in rows:
            writer.writerow(rows[name])
    return out.getvalue()


def campaign_record(campaign: Campaign, scenario_sha256: str) -> dict[str, Any]:
    """What ``campaign.json`` holds: the design as drawn. No times, so re-runs rewrite it
    identically."""
    from berthcli.io.config import display_path

    return {
        "generator": "berth campaign generate",
        "campaign": display_path(campaign.path),
        "scenario": str(campaign.scenario),
        "scenario_sha256": scenario_sha256,
        "design": campaign.design,
        "samples": campaign.samples,
        "seed": campaign.seed,
        "duration": campaign.duration,
        "factors": campaign.factors,
        "fingerprint": campaign.fingerprint(scenario_sha256),
        "cases": [{"case": n, "trace": f"{n}.csv", "factors": f}
                  for n, f in zip(campaign.names, campaign.cases, strict=True)],
        **({"multibody_model": campaign.model_record()} if campaign.model is not None else {}),
        **({"reference": campaign.reference} if campaign.reference != "single" else {}),
    }


def check_folder(out: Path, fingerprint: str) -> None:
    """A campaign folder: new, empty, or holding this same design (one line otherwise)."""
    out = Path(out)
    if out.exists() and not out.is_dir():
        raise BerthError(f"--out: {out} exists and is not a folder")
    if not out.is_dir() or not any(out.iterdir()):
        return
    record = out / CAMPAIGN_FILE
    if not record.is_file():
        raise BerthError(f"--out: {out} is not empty and holds no {CAMPAIGN_FILE}: not a campaign "
                         "folder; give a new or empty folder")
    old = read_json_object(record, "a campaign record", RECORD_MAX_BYTES).get("fingerprint")
    if old != fingerprint:
        raise BerthError(f"--out: {out} holds another campaign (its {CAMPAIGN_FILE} has a "
                         "different design, scenario or duration); give another folder")


@dataclass
class GenerateRun:
    """What a ``campaign generate`` did: every case's manifest row, and which ran now."""

    campaign: Campaign
    out: Path
    rows: dict[str, dict[str, str]]
    ran: list[str] = field(default_factory=list)
    skipped: list[str] = field(default_factory=list)
    cluster: dict[str, Any] = field(default_factory=dict)
    wall_s: float = 0.0

    @property
    def failed(self) -> list[str]:
        return [n for n in self.campaign.names if self.rows[n]["status"] == "failed"]

    def summary(self) -> dict[str, Any]:
        return {
            "out": str(self.out), "campaign": str(self.campaign.path),
            "design": self.campaign.design, "cases": len(self.campaign.cases),
            "ran": self.ran, "skipped": self.skipped,
            "failed": [{"case": n, "error": self.rows[n]["error"]} for n in self.failed],
            "sha256": {n: self.rows[n]["sha256"] for n in self.campaign.names},
            "cluster": self.cluster, "wall_s": self.wall_s,
        }


def case_specs(campaign: Campaign, scenario_sha256: str
               ) -> tuple[list[dict[str, Any]], Callable[[dict[str, Any]], dict[str, Any]]]:
    """The worker's input of every case, and the function a worker runs on it (the single
    reference's :func:`run_case`, or :func:`berthcli.campaign.coop.run_case`)."""
    if campaign.reference == "cooperative":
        from berthcli.campaign import coop

        return coop.specs(campaign, scenario_sha256), coop.run_case
    sc = load_scenario(campaign.scenario)
    preload = campaign.model.preload if campaign.model is not None else None
    return [{"name": n, "factors": f, "scenario": case_scenario(sc, f, preload),
             "scenario_sha256": scenario_sha256, "duration": campaign.duration,
             "model": campaign.model}
            for n, f in zip(campaign.names, campaign.cases, strict=True)], run_case


def generate(campaign_path: Path, out: Path, workers: int | None = None,
             scheduler: str | None = None,
             log: Callable[[str], None] | None = None) -> GenerateRun:
    """Run every unfinished case of a campaign on Dask and keep the folder ``out``."""
    from berthcli.campaign import engine
    from berthcli.io.atomic import write_text

    engine.check_workers(workers, scheduler)
    try:
        import mujoco  # noqa: F401
    except ImportError:
        raise BerthError('berth campaign needs MuJoCo, the optional extra: '
                         'pip install -e ".[multibody]"') from None
    campaign = load_campaign(campaign_path)
    sha = sha256_file(campaign.scenario)
    record = campaign_record(campaign, sha)
    out = Path(out)
    check_folder(out, record["fingerprint"])
    specs, run_one = case_specs(campaign, sha)
    rows = {r["case"]: r for r in read_manifest(out) if r["case"] in campaign.names}
    todo, skipped = [], []
    for spec in specs:
        row = rows.get(spec["name"])
        path = out / f"{spec['name']}.csv"
        if row and row["status"] == "ok" and path.is_file() and sha256_file(path) == row["sha256"]:
            skipped.append(spec["name"])
        else:
            todo.append(spec)
    result = GenerateRun(campaign, out, rows, skipped=skipped,
                         cluster=engine.describe(workers, scheduler))
    start = time.perf_counter()
    # connect first: a cluster that cannot be reached leaves nothing behind
    with engine.client(workers, scheduler) if todo else contextlib.nullcontext() as c:
        try:
            out.mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            raise BerthError(f"--out: cannot create {out}: {exc.strerror or exc}") from None
        write_text(out / CAMPAIGN_FILE, json.dumps(record, indent=2) + "\n", "--out")
        token = secrets.token_hex(4)
        keys = [f"berth-{s['name']}-{token}" for s in todo]
        for i, res, exc in engine.run_all(c, run_one, todo, keys) if todo else ():
            name = todo[i]["name"]
            if exc is not None:
                res = {"status": "failed", "trace": None, "wall_s": math.nan,
                       "error": f"the cluster could not run the case: {exc}"}
            row = {"case": name, "status": res["status"], "trace": "", "sha256": "",
                   "wall_s": f"{res['wall_s']:.3f}", "error": res["error"]}
            row |= {f: factor_text(f, v) for f, v in todo[i]["factors"].items()}
            path = out / f"{name}.csv"
            if res["trace"] is not None:
                res["trace"].write(path)
                row |= {"trace": path.name, "sha256": sha256_file(path)}
            else:  # no stale trace of an earlier run beside a failed row
                for stale in (path, meta_path(path)):
                    stale.unlink(missing_ok=True)
            rows[name] = row
            write_text(out / MANIFEST_FILE, manifest_text(campaign, rows), "--out")
            result.ran.append(name)
            if log is not None:
                log(f"{name}: {res['status']} ({len(result.ran)}/{len(todo)})"
                    + (f": {res['error']}" if res["error"] else ""))
    result.wall_s = time.perf_counter() - start
    result.ran.sort()
    return result
