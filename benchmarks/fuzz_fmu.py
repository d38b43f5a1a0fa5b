"""Runtime fuzz of the exported FMU: seeded random FMI 2.0 call sequences, each in its own
process, and a table of how they ended (benchmarks/README.md).

    python benchmarks/fuzz_fmu.py                       # 200 runs, seed 0
    python benchmarks/fuzz_fmu.py --runs 2000 --seed 7 --json

Exports one FMU per model (paper, extended, extended with rigid pads; the free-running cases of
free_cases.py) once, then runs ``--runs`` sequences, alternating the models. A sequence (a fresh
Python process calling the FMU's shared library through ctypes, with fmpy's native logger proxy
for the messages) has one or two instances, interleaved, and 5 to 40 calls drawn at random: step
sizes across magnitudes (1e-12 s to 1e3 s, whole and odd multiples of ``step``, 0, negative,
NaN, infinite, 1e300), fmi2SetReal on any variable (one to three at once) with values at and
beyond the declared min and max, NaN, infinite, negative, huge or tiny, fmi2SetInteger of
substeps and other value references, gets, and fmi2SetupExperiment,
fmi2Enter/ExitInitializationMode, fmi2Terminate, fmi2Reset, fmi2FreeInstance (the master's
freeMemory keeps the block, so calls after it are defined) and fresh instances in random order.

Each run ends as one of (the worst that happened in it):

- ``crash``: the process died on a signal (a segfault, an abort);
- ``hang``: it did not finish within ``--timeout`` s;
- ``accepted-wrong``: fmi2OK for what the FMU must refuse or with a wrong result: a non-finite
  value set or got, a value outside the variable's declared min/max (or a switch not 0/1, a
  closing direction not -1/+1, mu_d > mu_s) accepted, substeps outside 1 to 10000 accepted, a
  step of non-positive or non-finite size taken, a step taken in a state that allows none
  (after fmi2Terminate or fmi2FreeInstance), every output unchanged after a step of 1e-9 s or
  more, a refused fmi2SetReal that changed the value, or any status but OK, Discard, Error;
- ``silent error``: fmi2Error or fmi2Discard without a logged message;
- ``clean error``: at least one call refused (fmi2Error or fmi2Discard) with its message;
- ``ok``: every call fmi2OK.
"""

from __future__ import annotations

import argparse
import ctypes
import importlib.util
import json
import math
import random
import subprocess
import sys
import tempfile
import time
import xml.etree.ElementTree as ET
import zipfile
from collections import Counter
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
TRACE = ROOT / "reference_data/mb_1mms_long.csv"
OUTCOMES = ("ok", "clean error", "silent error", "crash", "hang", "accepted-wrong")
WORST_FIRST = ("crash", "hang", "accepted-wrong", "silent error", "clean error", "ok")
OK, WARNING, DISCARD, ERROR = 0, 1, 2, 3
LAST_SUCCESSFUL_TIME = 2
UNCHANGED_FLOOR = 1e-9  # s: a step at least this long moves some output (chaser ~1 mm/s)


# ============================================================================================
# The parent: export, run, count
# ============================================================================================
def export_fmus(folder: Path) -> dict[str, dict]:
    """One FMU per model, extracted; what a worker needs to drive it."""
    sys.path.insert(0, str(ROOT))
    sys.path.insert(0, str(ROOT / "benchmarks"))
    from free_cases import free_params

    from berthcli import api

    spec = importlib.util.find_spec("fmpy")
    if spec is None or not spec.submodule_search_locations:
        raise SystemExit("fuzz_fmu: needs fmpy (pip install -e .[fmu]) for its logger proxy")
    proxy = Path(next(iter(spec.submodule_search_locations))) / "logging/linux64/logging.so"
    (folder / "params").mkdir()
    from dataclasses import replace

    from berthcli.io.config import load_scenario

    params = free_params(folder / "params")
    free = load_scenario(ROOT / "configs/free_running.toml")
    rigid = replace(free, contact=replace(free.contact, pads="rigid"))
    found = {}
    for name, model, scenario in (("paper", "paper", free), ("extended", "extended", free),
                                  ("extended_rigid_pads", "extended", rigid)):
        fmu = folder / f"{name}.fmu"
        exported = api.export_fmu(fmu, params=params[model], trace=TRACE, model=model,
                                  scenario=scenario)
        unzipped = folder / name
        with zipfile.ZipFile(fmu) as zf:
            zf.extractall(unzipped)
        experiment = ET.parse(unzipped / "modelDescription.xml").find("DefaultExperiment")
        found[name] = {"library": str(unzipped / f"binaries/linux64/{exported.identifier}.so"),
                        "guid": exported.guid, "proxy": str(proxy),
                        "t0": float(experiment.get("startTime")),
                        "variables": described_variables(unzipped / "modelDescription.xml",
                                                         exported.variables)}
    return found


def described_variables(xml: Path, exported) -> list[dict]:
    """Every variable as modelDescription.xml declares it (min and max as written there), and
    the values a switch or a closing direction may take (the export's table)."""
    values = {v.name: v.bound.values for v in exported if getattr(v, "bound", None)}
    out = []
    for sv in ET.parse(xml).getroot().iter("ScalarVariable"):
        kind = next(iter(sv))
        out.append({"name": sv.get("name"), "vr": int(sv.get("valueReference")),
                    "causality": sv.get("causality"), "kind": kind.tag,
                    "start": float(kind.get("start")) if kind.get("start") else None,
                    "min": float(kind.get("min")) if kind.get("min") else None,
                    "max": float(kind.get("max")) if kind.get("max") else None,
                    "values": values.get(sv.get("name"), 0)})
    return out


def run_one(task: dict, timeout: float) -> dict:
    """One sequence in a fresh process: its report, or a crash or hang."""
    try:
        done = subprocess.run([sys.executable, __file__, "--worker"], input=json.dumps(task),
                              capture_output=True, text=True, timeout=timeout)
    except subprocess.TimeoutExpired:
        return {"outcome": "hang", "detail": f"no answer within {timeout:g} s", "calls": 0,
                "refused": 0, "steps": 0}
    if done.returncode < 0:
        return {"outcome": "crash", "detail": f"signal {-done.returncode}: "
                f"{done.stderr.strip()[-300:]}", "calls": 0, "refused": 0,
                "steps": 0}
    try:
        return json.loads(done.stdout.strip().splitlines()[-1])
    except (IndexError, json.JSONDecodeError):
        return {"outcome": "crash", "detail": f"exit {done.returncode}: "
                f"{done.stderr.strip()[-300:]}", "calls": 0, "refused": 0,
                "steps": 0}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=200, help="call sequences (default 200)")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--timeout", type=float, default=60.0,
                    help="s per sequence before it counts as a hang (default 60)")
    ap.add_argument("--json", action="store_true")
    ap.add_argument("--worker", action="store_true", help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.worker:
        print(json.dumps(Worker(json.loads(sys.stdin.read())).run()))
        return
    start = time.monotonic()
    with tempfile.TemporaryDirectory(prefix="berth-fuzz-fmu-") as tmp:
        fmus = export_fmus(Path(tmp))
        models = list(fmus)
        table = {m: Counter() for m in models}
        calls = {m: Counter() for m in models}
        examples: dict[str, list[str]] = {}
        for i in range(args.runs):
            model = models[i % len(models)]
            report = run_one(fmus[model] | {"seed": f"{args.seed}-{i}"}, args.timeout)
            table[model][report["outcome"]] += 1
            calls[model]["calls"] += report["calls"]
            calls[model]["refused"] += report["refused"]
            calls[model]["steps"] += report.get("steps", 0)
            if report["outcome"] not in ("ok", "clean error"):
                examples.setdefault(report["outcome"], [])
                if len(examples[report["outcome"]]) < 5:
                    examples[report["outcome"]].append(f"{model} run {i}: {report['detail']}")
    counts = {m: {k: table[m][k] for k in OUTCOMES} | {"runs": sum(table[m].values())}
              | dict(calls[m]) for m in models}
    counts["all"] = {k: sum(c[k] for c in counts.values()) for k in counts[models[0]]}
    result = {"seed": args.seed, "runs": args.runs, "timeout_s": args.timeout,
              "elapsed_s": round(time.monotonic() - start, 1), "counts": counts,
              "examples": examples}
    if args.json:
        print(json.dumps(result, indent=1))
        return
    head = ["model", "runs", *OUTCOMES, "calls", "refused calls", "steps taken"]
    print("| " + " | ".join(head) + " |")
    print("| --- |" + " ---: |" * (len(head) - 1))
    for model, row in counts.items():
        print("| " + " | ".join([model, str(row["runs"]), *(str(row[k]) for k in OUTCOMES),
                                 str(row["calls"]), str(row["refused"]),
                                 str(row["steps"])]) + " |")
    for kind, items in examples.items():
        print(f"\n{kind}:")
        for item in items:
            print(f"  - {item}")


# ============================================================================================
# The worker: one sequence of calls (ctypes only: no numpy, no berthcli, no fmpy import)
# ============================================================================================
LOGGER = ctypes.CFUNCTYPE(None, ctypes.c_void_p, ctypes.c_char_p, ctypes.c_int, ctypes.c_char_p,
                          ctypes.c_char_p)
ALLOCATE = ctypes.CFUNCTYPE(ctypes.c_void_p, ctypes.c_size_t, ctypes.c_size_t)
FREE = ctypes.CFUNCTYPE(None, ctypes.c_void_p)


class Callbacks(ctypes.Structure):
    _fields_ = [("logger", LOGGER), ("allocateMemory", ALLOCATE), ("freeMemory", FREE),
                ("stepFinished", ctypes.c_void_p), ("componentEnvironment", ctypes.c_void_p)]


class Wrong(Exception):
    """An fmi2OK (or a status) the FMU must not give: the run is accepted-wrong."""


def _same(a: float, b: float) -> bool:
    return a == b or (math.isnan(a) and math.isnan(b))


class Instance:
    """One instance as the worker believes it is: its handle, phase and current time."""

    def __init__(self, name: str, handle: int):
        self.name, self.handle = name, handle
        self.phase, self.time = "instantiated", 0.0


class Worker:
    def __init__(self, task: dict):
        self.rng = random.Random(task["seed"])
        self.guid = task["guid"].encode()
        self.vars = task["variables"]
        self.by_name = {v["name"]: v for v in self.vars}
        self.reals = [v for v in self.vars if v["kind"] == "Real"]
        self.outputs = [v["vr"] for v in self.reals if v["causality"] == "output"]
        self.step = self.by_name["step"]["start"]
        self.t0 = task["t0"]
        self.messages: dict[str, int] = Counter()
        self.calls = self.refused = self.taken = 0
        self.errors = 0
        self.lib = ctypes.CDLL(task["library"])
        self._declare()
        libc = ctypes.CDLL(None)
        libc.calloc.restype = ctypes.c_void_p
        libc.calloc.argtypes = [ctypes.c_size_t, ctypes.c_size_t]
        self.kept: list[int] = []  # freeMemory keeps every block: calls after a free are defined
        self.callbacks = Callbacks()
        self._refs = [LOGGER(self._log), ALLOCATE(libc.calloc), FREE(self.kept.append)]
        self.callbacks.logger, self.callbacks.allocateMemory, self.callbacks.freeMemory = \
            self._refs
        proxy = ctypes.CDLL(task["proxy"])
        proxy.addLoggerProxy.argtypes = [ctypes.c_void_p]
        proxy.addLoggerProxy(ctypes.byref(self.callbacks))
        self.count = 0

    def _declare(self) -> None:
        c, d, i, u, p = ctypes.c_void_p, ctypes.c_double, ctypes.c_int, ctypes.c_size_t, \
            ctypes.c_char_p
        vrs = ctypes.POINTER(ctypes.c_uint)
        for name, args in {
            "fmi2Instantiate": (p, i, p, p, ctypes.POINTER(Callbacks), i, i),
            "fmi2FreeInstance": (c,), "fmi2SetupExperiment": (c, i, d, d, i, d),
            "fmi2EnterInitializationMode": (c,), "fmi2ExitInitializationMode": (c,),
            "fmi2Terminate": (c,), "fmi2Reset": (c,), "fmi2DoStep": (c, d, d, i),
            "fmi2GetReal": (c, vrs, u, ctypes.POINTER(d)),
            "fmi2SetReal": (c, vrs, u, ctypes.POINTER(d)),
            "fmi2GetInteger": (c, vrs, u, ctypes.POINTER(i)),
            "fmi2SetInteger": (c, vrs, u, ctypes.POINTER(i)),
            "fmi2GetRealStatus": (c, i, ctypes.POINTER(d)),
            "fmi2SetDebugLogging": (c, i, u, c),
        }.items():
            f = getattr(self.lib, name)
            f.argtypes = list(args)
            f.restype = c if name == "fmi2Instantiate" else None \
                if name == "fmi2FreeInstance" else ctypes.c_int

    def _log(self, env, instance, status, category, message) -> None:
        self.messages[(instance or b"").decode()] += 1

    # ---- the FMI calls, each checked ------------------------------------------------------
    def status(self, inst: Instance, what: str, code: int) -> int:
        """Count the call; a refusal must come with a message, only OK/Discard/Error exist."""
        self.calls += 1
        if code not in (OK, DISCARD, ERROR):
            raise Wrong(f"{what} returned status {code}")
        if code != OK:
            self.refused += 1
            if self.messages[inst.name] == self.before:
                self.errors = max(self.errors, 2)  # a silent error
                self.silent = f"{what} returned {code} without a message"
            else:
                self.errors = max(self.errors, 1)
        return code

    def call(self, inst: Instance, what: str, function: str, *args) -> int:
        self.before = self.messages[inst.name]
        return self.status(inst, what, getattr(self.lib, function)(inst.handle, *args))

    def instantiate(self) -> Instance | None:
        self.count += 1
        name = f"i{self.count}"
        handle = self.lib.fmi2Instantiate(name.encode(), 1, self.guid, b"file:///nowhere",
                                          ctypes.byref(self.callbacks), 0, 0)
        self.calls += 1
        if handle is None:
            raise Wrong("fmi2Instantiate with the right GUID returned NULL")
        return Instance(name, handle)

    def get_reals(self, inst: Instance, vrs: list[int]) -> list[float] | None:
        arr = (ctypes.c_uint * len(vrs))(*vrs)
        out = (ctypes.c_double * len(vrs))()
        code = self.call(inst, "fmi2GetReal", "fmi2GetReal", arr, len(vrs), out)
        if code != OK:
            return None
        values = list(out)
        bad = [vr for vr, v in zip(vrs, values, strict=True) if not math.isfinite(v)]
        if bad:
            raise Wrong(f"fmi2GetReal fmi2OK with a non-finite value of variable {bad[0]}")
        return values

    # ---- the random actions ------------------------------------------------------------------
    def random_step(self) -> float:
        r = self.rng.random()
        if r < 0.15:
            return self.rng.choice([0.0, -0.0, math.nan, math.inf, -math.inf, -self.step, -1e300,
                                    1e300, 5e-324, 2.5e5, 3e5, 1e-300])
        if r < 0.6:
            return self.step * self.rng.choice([1, 1, 1, 2, 0.5, 10, 0.37, 1 + 1e-12])
        if r < 0.95:
            return 10 ** self.rng.uniform(-12, 1)
        return 10 ** self.rng.uniform(1, 3)

    def random_value(self, v: dict) -> float:
        r = self.rng.random()
        if r < 0.3:
            return self.rng.choice([math.nan, math.inf, -math.inf, 0.0, -0.0, -1.0, 1.0, 1e300,
                                    -1e300, 5e-324, -5e-324, 2.2250738585072014e-308, 1e-300,
                                    0.5, -150.0])
        edges = [e for e in (v["min"], v["max"]) if e is not None]
        if r < 0.5 and edges:
            edge = self.rng.choice(edges)
            return self.rng.choice([edge, math.nextafter(edge, -math.inf),
                                    math.nextafter(edge, math.inf)])
        if r < 0.8 and v["start"] is not None:
            return v["start"] * self.rng.choice([-1.0, 0.5, 2.0, 10.0, 1e3, 1e-3, 1 + 1e-9, 0.0])
        return self.rng.gauss(0.0, 1.0) * 10 ** self.rng.uniform(-300, 300)

    def admissible(self, v: dict, value: float) -> bool:
        if not math.isfinite(value) or v["causality"] == "output":
            return False
        if v["min"] is not None and value < v["min"]:
            return False
        if v["max"] is not None and value > v["max"]:
            return False
        return {1: value in (0.0, 1.0), 2: value in (-1.0, 1.0)}.get(v["values"], True)

    def set_reals(self, inst: Instance) -> None:
        chosen = [self.rng.choice(self.reals) for _ in range(self.rng.choice([1, 1, 1, 2, 3]))]
        values = [self.random_value(v) for v in chosen]
        vrs = [v["vr"] for v in chosen]
        if self.rng.random() < 0.02:  # a value reference that is no variable
            vrs[0], chosen[0] = 99_999, {"name": "none", "causality": "output", "min": None,
                                         "max": None, "values": 0}
        readable = [vr for vr, v in zip(vrs, chosen, strict=True) if v["name"] != "none"]
        before = self.peek(inst, readable)
        arr = (ctypes.c_uint * len(vrs))(*vrs)
        code = self.call(inst, "fmi2SetReal", "fmi2SetReal", arr, len(vrs),
                         (ctypes.c_double * len(vrs))(*values))
        after = self.peek(inst, readable)
        if code != OK:
            if before is not None and after is not None and not all(
                    _same(a, b) for a, b in zip(before, after, strict=True)):
                raise Wrong(f"a refused fmi2SetReal of {[v['name'] for v in chosen]} changed "
                            f"a value: {before} -> {after}")
            return
        final = {}
        for v, value in zip(chosen, values, strict=True):
            final[v["name"]] = value
        for v, value in zip(chosen, values, strict=True):
            if not self.admissible(v, final[v["name"]]):
                raise Wrong(f"fmi2SetReal fmi2OK for {v['name']} = {value!r} (declared min "
                            f"{v['min']}, max {v['max']})")
        mu = self.peek(inst, [self.by_name["mu_s"]["vr"], self.by_name["mu_d"]["vr"]])
        if mu is not None and mu[1] > mu[0]:
            raise Wrong(f"fmi2SetReal left mu_d = {mu[1]} > mu_s = {mu[0]}")

    def peek(self, inst: Instance, vrs: list[int]) -> list[float] | None:
        """Values read for a check (not counted as calls of the sequence)."""
        if not vrs or inst.phase == "freed":
            return None
        arr = (ctypes.c_uint * len(vrs))(*vrs)
        out = (ctypes.c_double * len(vrs))()
        before = self.messages[inst.name]
        code = self.lib.fmi2GetReal(inst.handle, arr, len(vrs), out)
        if code == OK:
            return list(out)
        if self.messages[inst.name] == before:
            self.errors = max(self.errors, 2)
            self.silent = "fmi2GetReal refused without a message"
        return None

    def set_integer(self, inst: Instance) -> None:
        vr = self.rng.choice([0, 0, 0, 0, 1, 7])
        value = self.rng.choice([0, -5, 1, 10, 10_000, 10_001, 3 * 10**8, 2**31 - 1, -(2**31),
                                 self.rng.randint(-(2**31), 2**31 - 1)])
        arr = (ctypes.c_uint * 1)(vr)
        code = self.call(inst, "fmi2SetInteger", "fmi2SetInteger", arr, 1,
                         (ctypes.c_int * 1)(value))
        if code == OK and not (vr == 0 and 1 <= value <= 10_000):
            raise Wrong(f"fmi2SetInteger fmi2OK for variable {vr} = {value}")

    def do_step(self, inst: Instance) -> None:
        h = self.random_step()
        t = inst.time if self.rng.random() < 0.95 else self.rng.choice([math.nan, 1e308, -1.0])
        before = self.peek(inst, self.outputs) if inst.phase == "stepping" else None
        code = self.call(inst, f"fmi2DoStep({t!r}, {h!r})", "fmi2DoStep", t, h, 1)
        if code == OK:
            if not (math.isfinite(h) and h > 0.0 and math.isfinite(t)):
                raise Wrong(f"fmi2DoStep fmi2OK for a step of {h!r} at {t!r}")
            if inst.phase != "stepping":
                raise Wrong(f"fmi2DoStep fmi2OK while the instance is {inst.phase}")
            after = self.get_reals(inst, self.outputs)
            if before is not None and after == before and h >= UNCHANGED_FLOOR:
                raise Wrong(f"fmi2DoStep fmi2OK for {h!r} s with every output unchanged")
            inst.time = t + h
            self.taken += 1

    def lifecycle(self, inst: Instance, action: str) -> Instance:
        if action == "setup":
            t = self.rng.choice([self.t0, self.t0, 0.0, 1e3, math.nan])
            code = self.call(inst, "fmi2SetupExperiment", "fmi2SetupExperiment", 0, 0.0, t, 0, 0.0)
            if code == OK:
                inst.time = t
        elif action == "enter":
            if self.call(inst, "fmi2EnterInitializationMode", "fmi2EnterInitializationMode") == OK:
                inst.phase = "initialising"
        elif action == "exit":
            if self.call(inst, "fmi2ExitInitializationMode", "fmi2ExitInitializationMode") == OK:
                inst.phase = "stepping"
        elif action == "terminate":
            if self.call(inst, "fmi2Terminate", "fmi2Terminate") == OK:
                if inst.phase in ("terminated", "freed"):
                    raise Wrong(f"fmi2Terminate fmi2OK while the instance is {inst.phase}")
                inst.phase = "terminated"
        elif action == "reset":
            if self.call(inst, "fmi2Reset", "fmi2Reset") == OK:
                if inst.phase == "freed":
                    raise Wrong("fmi2Reset fmi2OK after fmi2FreeInstance")
                inst.phase, inst.time = "instantiated", 0.0
        elif action == "free":
            self.before = self.messages[inst.name]
            self.lib.fmi2FreeInstance(inst.handle)
            self.calls += 1
            inst.phase = "freed"
        elif action == "new":
            return self.instantiate()
        elif action == "logging":
            self.call(inst, "fmi2SetDebugLogging", "fmi2SetDebugLogging",
                      self.rng.choice([0, 1]), 0, None)
        elif action == "status":
            out = ctypes.c_double()
            self.call(inst, "fmi2GetRealStatus", "fmi2GetRealStatus", LAST_SUCCESSFUL_TIME,
                      ctypes.byref(out))
        return inst

    def get_random(self, inst: Instance) -> None:
        if self.rng.random() < 0.7:
            vrs = [self.rng.choice(self.reals)["vr"] for _ in range(self.rng.randint(1, 4))]
            if self.rng.random() < 0.05:
                vrs.append(424_242)
            self.get_reals(inst, vrs)
        else:
            vr = self.rng.choice([0, 1, 2])
            self.call(inst, "fmi2GetInteger", "fmi2GetInteger", (ctypes.c_uint * 1)(vr), 1,
                      (ctypes.c_int * 1)())

    def start(self, inst: Instance) -> None:
        """The usual opening (most sequences): setup, init mode, some sets, exit."""
        self.lifecycle(inst, "setup")
        self.lifecycle(inst, "enter")
        for _ in range(self.rng.randint(0, 4)):
            self.set_reals(inst)
        if self.rng.random() < 0.3:
            self.set_integer(inst)
        self.lifecycle(inst, "exit")

    def calm(self) -> None:
        """A sequence a well-behaved master makes (one run in ten): valid steps and inputs
        only, then fmi2Terminate and fmi2FreeInstance; every call must be fmi2OK."""
        insts = [self.instantiate() for _ in range(self.rng.choice([1, 2]))]
        for inst in insts:
            self.call(inst, "fmi2SetupExperiment", "fmi2SetupExperiment", 0, 0.0, self.t0, 0, 0.0)
            inst.time = self.t0
            for action in ("enter", "exit"):
                self.lifecycle(inst, action)
        inputs = [v["vr"] for v in self.reals if v["causality"] == "input"]
        for _ in range(self.rng.randint(5, 40)):
            inst = self.rng.choice(insts)
            if self.rng.random() < 0.2:
                vr = self.rng.choice(inputs)
                self.call(inst, "fmi2SetReal", "fmi2SetReal", (ctypes.c_uint * 1)(vr), 1,
                          (ctypes.c_double * 1)(self.rng.uniform(-10.0, 10.0)))
            h = self.step * self.rng.choice([1, 1, 1, 2, 0.5, 0.37]) if self.rng.random() < 0.8 \
                else 10 ** self.rng.uniform(-9, 0)
            before = self.get_reals(inst, self.outputs)
            if self.call(inst, "fmi2DoStep", "fmi2DoStep", inst.time, h, 1) == OK:
                self.taken += 1
                inst.time += h
                if self.get_reals(inst, self.outputs) == before:
                    raise Wrong(f"fmi2DoStep fmi2OK for {h!r} s with every output unchanged")
        for inst in insts:
            self.lifecycle(inst, "terminate")
            self.lifecycle(inst, "free")

    def run(self) -> dict:
        self.silent = ""
        if self.rng.random() < 0.1:
            try:
                self.calm()
            except Wrong as exc:
                return self.report("accepted-wrong", str(exc))
            return self.report("clean error" if self.errors == 1 else "silent error"
                               if self.errors else "ok", self.silent)
        try:
            insts = [self.instantiate() for _ in range(self.rng.choice([1, 2]))]
            for inst in insts:
                if self.rng.random() < 0.8:
                    self.start(inst)
            actions = ["step"] * 10 + ["set"] * 4 + ["int"] + ["get"] * 2 + [
                "setup", "enter", "exit", "exit", "terminate", "reset", "free", "new",
                "logging", "status"]
            for _ in range(self.rng.randint(5, 40)):
                k = self.rng.randrange(len(insts))
                inst, action = insts[k], self.rng.choice(actions)
                if action == "step":
                    self.do_step(inst)
                elif action == "set":
                    self.set_reals(inst)
                elif action == "int":
                    self.set_integer(inst)
                elif action == "get":
                    self.get_random(inst)
                elif action == "new":
                    insts[k] = self.instantiate()
                    if self.rng.random() < 0.8:
                        self.start(insts[k])
                else:
                    insts[k] = self.lifecycle(inst, action)
        except Wrong as exc:
            return self.report("accepted-wrong", str(exc))
        if self.errors == 2:
            return self.report("silent error", self.silent)
        return self.report("clean error" if self.errors else "ok", "")

    def report(self, outcome: str, detail: str) -> dict:
        return {"outcome": outcome, "detail": detail, "calls": self.calls,
                "refused": self.refused, "steps": self.taken}


if __name__ == "__main__":
    main()
