"""``berth campaign generate``: the multibody reference of every case of a campaign, on Dask.

Each case is the campaign's scenario with its factors applied (:func:`case_scenario`), run by
:func:`berthcli.multibody.generate.run` on a worker, checked as ``berth reference generate``
checks its traces (both clamps in contact throughout, momentum, the contact law), and returned
to the client, which writes ``<case>.csv`` and its meta into the campaign folder and rewrites
``manifest.csv`` after every case (so a crash loses only the cases still running):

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
import secrets
import time
from collections.abc import Callable
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np

from berthcli.campaign.design import Campaign, factor_text, load_campaign
from berthcli.errors import BerthError, ComputationError
from berthcli.io.config import Scenario, load_scenario
from berthcli.io.traces import meta_path, sha256_file

CAMPAIGN_FILE = "campaign.json"
MANIFEST_FILE = "manifest.csv"
STATUS = ("ok", "failed")
DEFAULT_PRELOAD = 150.0  # N, the multibody model's default (berthcli.multibody.model)


def _rotation(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """The smallest rotation taking unit vector ``a`` onto unit vector ``b`` (Rodrigues)."""
    v, c = np.cross(a, b), float(a @ b)
    if c < -1.0 + 1e-12:  # opposite: half a turn about any axis normal to a
        axis = np.cross(a, [1.0, 0.0, 0.0] if abs(a[0]) < 0.9 else [0.0, 1.0, 0.0])
        axis /= np.linalg.norm(axis)
        return 2.0 * np.outer(axis, axis) - np.eye(3)
    vx = np.array([[0.0, -v[2], v[1]], [v[2], 0.0, -v[0]], [-v[1], v[0], 0.0]])
    return np.eye(3) + vx + vx @ vx / (1.0 + c)


def case_scenario(sc: Scenario, factors: dict[str, Any]) -> Scenario:
    """The scenario of one case (the factors as :mod:`berthcli.campaign.design` defines them):
    its initial velocities, friction and the hold penetrations of its preload."""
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
        v = v @ _rotation(d0, d).T
        v[2] += factors.get("ee_rate", 0.0) * d
        v[1] += factors.get("target_rate", 0.0) * d
    friction = sc.friction
    if "friction" in factors:
        mu = factors["friction"]
        friction = replace(friction, mu_d=mu, mu_s=max(friction.mu_s, mu))
    preload = factors.get("preload", DEFAULT_PRELOAD)
    contact = replace(sc.contact, hold_sx=preload / sc.contact.k_sx,
                      hold_dx=preload / sc.contact.k_dx)
    velocities = tuple(tuple(float(x) for x in row) for row in v)
    return replace(sc, velocities=velocities, friction=friction, contact=contact)


def run_case(spec: dict[str, Any]) -> dict[str, Any]:
    """One case on a worker: the checked trace, or the error that stopped it (never raises)."""
    start = time.perf_counter()
    try:
        from berthcli.io.traces import Trace
        from berthcli.multibody import generate as mb

        factors = spec["factors"]
        sc = spec["scenario"]
        samp = mb.sampling()
        rows = samp.rows(spec["duration"], "duration")
        r = mb.run(sc, spec["duration"], samp, preload=factors.get("preload", DEFAULT_PRELOAD),
                   grasp_offset=factors.get("grasp_offset", 0.0))
        checks = mb.check_window(r, rows)
        meta = mb.trace_meta(r, rows, checks, spec["scenario_sha256"])
        meta["generator"] = "berth campaign generate"
        meta["campaign"] = {"case": spec["name"], "factors": factors}
        trace = Trace(mb.trace_data(r, rows), meta)
        return {"status": "ok", "trace": trace, "error": "",
                "wall_s": time.perf_counter() - start}
    except (BerthError, ComputationError) as exc:
        error = str(exc)
    except Exception as exc:  # noqa: BLE001 - a case's failure is recorded, the others go on
        error = f"{type(exc).__name__}: {exc}"
    return {"status": "failed", "trace": None, "error": error,
            "wall_s": time.perf_counter() - start}


# --------------------------------------------------------------------------------------------
# the campaign folder
# --------------------------------------------------------------------------------------------
def manifest_header(campaign: Campaign) -> list[str]:
    return ["case", *campaign.factor_names, "status", "trace", "sha256", "wall_s", "error"]


def read_manifest(folder: Path) -> list[dict[str, str]]:
    """The rows of ``manifest.csv`` (empty when there is none)."""
    path = Path(folder) / MANIFEST_FILE
    if not path.is_file():
        return []
    try:
        with path.open(newline="", encoding="utf-8") as fh:
            rows = list(csv.DictReader(fh))
    except (OSError, UnicodeDecodeError, csv.Error) as exc:
        raise BerthError(f"{path}: cannot read: {exc}") from None
    for i, row in enumerate(rows, start=2):
        if row.get("status") not in STATUS or not row.get("case"):
            raise BerthError(f"{path}: row {i}: not a campaign manifest row (case, status)")
    return rows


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
    try:
        old = json.loads(record.read_text(encoding="utf-8")).get("fingerprint")
    except (OSError, UnicodeDecodeError, ValueError, AttributeError) as exc:
        raise BerthError(f"{record}: cannot read: {exc}") from None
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
    sc = load_scenario(campaign.scenario)
    sha = sha256_file(campaign.scenario)
    record = campaign_record(campaign, sha)
    out = Path(out)
    check_folder(out, record["fingerprint"])
    specs = [{"name": n, "factors": f, "scenario": case_scenario(sc, f), "scenario_sha256": sha,
              "duration": campaign.duration} for n, f in zip(campaign.names, campaign.cases,
                                                             strict=True)]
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
        for i, res, exc in engine.run_all(c, run_case, todo, keys) if todo else ():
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
