"""Campaign TOML: the envelope's factors and the seeded design that draws its cases.

A campaign file names a scenario (relative to the file, or absolute), a design and the factors::

    scenario = "../configs/paper_3mms.toml"
    design = "grid"          # grid | lhs | sobol (seeded)
    samples = 16             # lhs / sobol
    seed = 7
    duration = 0.5           # s of contact per case
    [factors]                # grid: lists of values; lhs / sobol: [low, high]
    speed = [0.001, 0.003]   # m/s, chaser approach speed
    preload = [120.0, 180.0] # N per clamp
    [multibody]              # optional: the model to run (default: the scenario's [reference],
    mjcf = "my_arm.xml"      # else the bundled one); "bundled", "foreign" or a path, and its
    chaser_body = "bus"      # names as a scenario's [reference] takes them (docs/formats.md)

Factors (SI units), each applied to the scenario's initial state or to the multibody model:

``speed``
    m/s: the chaser's approach speed. The scenario's whole initial velocity state (chaser,
    target, end-effector) is scaled by ``speed / |chaser_v|``, so a case is the scenario's
    approach at another speed (the relative motions scale with it).
``direction``
    unit vectors (any length given; normalised): the approach direction. The scaled velocity
    state is turned by the smallest rotation taking the scenario's chaser direction onto it.
    Categorical in every design: a list of vectors; lhs / sobol pick one per case from the
    sample's bin (``floor(u n)``).
``ee_rate``, ``target_rate``
    m/s: a velocity added to the end-effector's (the target's) initial velocity along the
    approach direction, i.e. a closing-rate error at first contact. (Angular rates are not a
    factor: the canonical trace holds no angular state, so an LPM started from it could not
    know them.)
``preload``
    N per clamp: the jaws' grasp preload (the multibody model's constant jaw torque).
``grasp_offset``
    m: where along the grapple bar the jaws close, from the grapple point towards the target's
    face (+ y of the multibody model). The LPM's geometry keeps the nominal grapple point, so
    a case with an offset measures what the offset costs a model that does not know it.
``friction``
    the multibody model's Coulomb coefficient (MuJoCo has one); the LPM's mu_d of the case
    (mu_s raised to it when below).

A cooperative campaign (``reference = "cooperative"``; docs/formats.md, "Cooperative
campaigns") names a cooperative scenario (``[servicers]``, :mod:`berthcli.io.coop_config`) and
runs ``berthcli/multibody/coop.xml``; its factors are :data:`COOP_FACTORS`, applied by
:mod:`berthcli.campaign.coop`.

Pure data and numbers: nothing here runs a simulation.
"""

from __future__ import annotations

import hashlib
import inspect
import itertools
import json
import math
import warnings
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from berthcli.errors import BerthError, show
from berthcli.io.model_spec import ModelSpec, spec_from_table
from berthcli.io.tomlcheck import Table, read_toml

DESIGNS = ("grid", "lhs", "sobol")
# factor -> (unit, lower limit, upper limit): values outside are typos or outside the model
FACTORS: dict[str, tuple[str, float, float]] = {
    "speed": ("m/s", 0.0, 0.05),
    "direction": ("", -math.inf, math.inf),
    "ee_rate": ("m/s", -0.05, 0.05),
    "target_rate": ("m/s", -0.05, 0.05),
    "preload": ("N", 0.0, 1000.0),
    "grasp_offset": ("m", -1.0, 1.0),  # the multibody model refuses what leaves its bar
    "friction": ("", 0.0, 2.0),
}
#: the multibody reference a campaign runs: one chaser, arm and grasp on one target (the bundled
#: model, or [multibody]'s), or two servicers on one target (coop.xml, docs/formats.md)
REFERENCES = ("single", "cooperative")
#: the cooperative reference's factors: per servicer its approach speed and direction, servicer
#: B's capture instant (s after t0; < 0.5 s, the long trace), the clamp preload of every grasp
#: and MuJoCo's one friction coefficient
COOP_FACTORS: dict[str, tuple[str, float, float]] = {
    "speed_a": ("m/s", 0.0, 0.05),
    "direction_a": ("", -math.inf, math.inf),
    "speed_b": ("m/s", 0.0, 0.05),
    "direction_b": ("", -math.inf, math.inf),
    "capture_b": ("s", 0.0, 0.5),
    "preload": ("N", 0.0, 1000.0),
    "friction": ("", 0.0, 2.0),
}
#: per reference, the factors whose lower and whose upper limit is excluded: a zero speed has no
#: direction, a zero preload no grasp; the cooperative scene's friction must be > 0 and a
#: capture at 0.5 s falls outside its long trace (berthcli.io.coop_config)
OPEN = {"single": (("speed", "preload"), ()),
        "cooperative": (("speed_a", "speed_b", "preload", "friction"), ("capture_b",))}
MAX_CASES = 10_000
MAX_DURATION = 10.0  # s of contact per case (about 15 s of wall each)


def factor_table(reference: str) -> dict[str, tuple[str, float, float]]:
    """The factors (unit, lower, upper limit) of a reference, in design order."""
    return COOP_FACTORS if reference == "cooperative" else FACTORS


def is_direction(name: str) -> bool:
    """Whether a factor is a direction (a categorical unit vector): ``direction``,
    ``direction_a``, ``direction_b``."""
    return name == "direction" or name.startswith("direction_")


def _inside(name: str, value: float, reference: str) -> bool:
    """Whether a finite number lies within a factor's limits (:data:`OPEN` excludes some)."""
    _, lo, hi = factor_table(reference)[name]
    below, above = OPEN[reference]
    return (math.isfinite(value) and (value > lo if name in below else value >= lo)
            and (value < hi if name in above else value <= hi))


@dataclass(frozen=True)
class Campaign:
    """A validated campaign file and its cases (one dict of factor values per case)."""

    path: Path
    scenario: Path
    design: str
    samples: int | None
    seed: int
    duration: float
    factors: dict[str, Any]  # as given: lists of values (grid) or [low, high] (lhs, sobol)
    cases: tuple[dict[str, Any], ...]
    model: ModelSpec | None = None  # [multibody]; None: the scenario's [reference] or the bundled
    reference: str = "single"  # REFERENCES

    @property
    def names(self) -> list[str]:
        """``case_000``, ``case_001``, ... in design order (as wide as the count needs)."""
        width = max(3, len(str(len(self.cases) - 1)))
        return [f"case_{i:0{width}d}" for i in range(len(self.cases))]

    @property
    def factor_names(self) -> list[str]:
        return [f for f in factor_table(self.reference) if f in self.factors]

    def fingerprint(self, scenario_sha256: str) -> str:
        """sha256 of what decides the traces: scenario contents, duration, every case and the
        [multibody] model (its description and MJCF sha256) when the campaign names one."""
        return fingerprint(scenario_sha256, self.duration, list(self.cases), self.model_record(),
                           self.reference)

    def model_record(self) -> dict[str, Any] | None:
        """The [multibody] model as the record keeps it, with its MJCF's sha256."""
        if self.model is None:
            return None
        mjcf = Path(self.model.mjcf)
        return {**self.model.describe(), "mjcf_sha256": hashlib.sha256(mjcf.read_bytes())
                .hexdigest()}


def fingerprint(scenario_sha256: str, duration: float, cases: list[dict[str, Any]],
                model: dict[str, Any] | None, reference: str = "single") -> str:
    """The campaign fingerprint (:meth:`Campaign.fingerprint`), from a record's fields too (a
    single-reference campaign's as before the cooperative reference existed)."""
    what: dict[str, Any] = {"scenario": scenario_sha256, "duration": duration, "cases": cases}
    if model is not None:
        what["model"] = model
    if reference != "single":
        what["reference"] = reference
    return hashlib.sha256(json.dumps(what, sort_keys=True).encode()).hexdigest()


def factor_text(name: str, value: Any) -> str:
    """A factor's value as written in manifest.csv (a direction as ``x y z``)."""
    if is_direction(name):
        return " ".join(repr(float(v)) for v in value)
    return repr(float(value))


def parse_factor(name: str, text: str) -> Any:
    """The inverse of :func:`factor_text`, in :mod:`berthcli.io.numtext`'s grammar (a
    direction: 3 numbers separated by spaces); ValueError naming what is wrong."""
    from berthcli.io.numtext import parse_float, strip_cell

    if is_direction(name):
        parts = strip_cell(text).replace("\t", " ").split(" ")
        values = tuple(parse_float(v) for v in parts if v)
        if len(values) != 3:
            raise ValueError(f"{show(text)} is not a direction (3 numbers)")
        return values
    return parse_float(text)


def factor_problem(name: str, value: Any, reference: str = "single") -> str | None:
    """Why ``value`` (read back from campaign.json) is no value of the factor ``name`` that a
    design of ``reference`` draws (None: it is one): a known factor, a finite number within its
    limits, a direction a unit vector of 3 numbers."""
    table = factor_table(reference)
    if name not in table:
        return f"unknown factor; known: {', '.join(table)}"
    if is_direction(name):
        ok = (isinstance(value, list) and len(value) == 3
              and all(isinstance(v, int | float) and not isinstance(v, bool) for v in value))
        if not ok or not abs(math.hypot(*value) - 1.0) < 1e-9:
            return f"must be a unit vector of 3 numbers, got {show(value)}"
        return None
    unit, lo, hi = table[name]
    if isinstance(value, bool) or not isinstance(value, int | float):
        return f"must be a number, got {show(value)}"
    if not _inside(name, value, reference):
        return f"must lie within [{lo:g}, {hi:g}] {unit}".rstrip() + f", got {show(value)}"
    return None


def rotation(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """The smallest rotation taking unit vector ``a`` onto unit vector ``b`` (Rodrigues)."""
    v, c = np.cross(a, b), float(a @ b)
    if c < -1.0 + 1e-12:  # opposite: half a turn about any axis normal to a
        axis = np.cross(a, [1.0, 0.0, 0.0] if abs(a[0]) < 0.9 else [0.0, 1.0, 0.0])
        axis /= np.linalg.norm(axis)
        return 2.0 * np.outer(axis, axis) - np.eye(3)
    vx = np.array([[0.0, -v[2], v[1]], [v[2], 0.0, -v[0]], [-v[1], v[0], 0.0]])
    return np.eye(3) + vx + vx @ vx / (1.0 + c)


def _unit(vector: Any, t: Table, key: str) -> tuple[float, float, float]:
    if (not isinstance(vector, list) or len(vector) != 3
            or not all(isinstance(v, int | float) and not isinstance(v, bool) for v in vector)):
        raise t.fail(key, f"each direction must be a list of 3 numbers, got {show(vector)}")
    v = np.array(vector, dtype=np.float64)
    norm = float(np.linalg.norm(v))
    if not (math.isfinite(norm) and norm > 0):
        raise t.fail(key, f"a direction must be a finite, non-zero vector, got {show(vector)}")
    return tuple(float(x) for x in v / norm)


def _number(value: Any, t: Table, key: str, name: str, reference: str) -> float:
    unit, lo, hi = factor_table(reference)[name]
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise t.fail(key, f"must be a number, got {show(value)}")
    value = float(value)
    if not _inside(name, value, reference):
        below, above = OPEN[reference]
        bound = (">" if name in below else ">=", "<" if name in above else "<=")
        raise t.fail(key, f"must be {bound[0]} {lo:g} and {bound[1]} {hi:g} {unit}".rstrip()
                     + f", got {show(value)}")
    return value


def _read_factors(t: Table, design: str, reference: str) -> dict[str, Any]:
    table = factor_table(reference)
    factors: dict[str, Any] = {}
    for key in t.data:
        if key not in table:
            kind = " of a cooperative campaign" if reference == "cooperative" else ""
            raise t.fail(key, f"unknown factor{kind}; known: {', '.join(table)}")
    for name in table:
        if not t.has(name):
            continue
        value = t.raw(name)
        if not isinstance(value, list) or not value:
            raise t.fail(name, f"must be a non-empty list, got {show(value)}")
        if is_direction(name):
            factors[name] = [_unit(v, t, name) for v in value]
        elif design == "grid":
            values = [_number(v, t, f"{name}[{i}]", name, reference) for i, v in enumerate(value)]
            if len(set(values)) != len(values):
                raise t.fail(name, "repeats a value")
            factors[name] = values
        else:
            if len(value) != 2:
                raise t.fail(name, f"design = \"{design}\" takes [low, high], got {show(value)}")
            lo, hi = (_number(v, t, f"{name}[{i}]", name, reference) for i, v in enumerate(value))
            if not lo < hi:
                raise t.fail(name, f"low {lo:g} must be below high {hi:g}")
            factors[name] = [lo, hi]
    if not factors:
        raise BerthError(f"{t.file}: [factors]: give at least one factor")
    return factors


def _unit_samples(design: str, d: int, n: int, seed: int) -> np.ndarray:
    """n points in [0, 1)^d from scipy.stats.qmc, seeded (scrambled Sobol, Latin hypercube)."""
    from scipy.stats import qmc

    engine = qmc.LatinHypercube if design == "lhs" else qmc.Sobol
    key = "rng" if "rng" in inspect.signature(engine.__init__).parameters else "seed"
    sampler = engine(d, **{key: np.random.default_rng(seed)})
    with warnings.catch_warnings():  # Sobol's balance warning for n not a power of 2
        warnings.simplefilter("ignore", UserWarning)
        return sampler.random(n)


def draw_cases(design: str, factors: dict[str, Any], samples: int | None,
               seed: int, reference: str = "single") -> list[dict[str, Any]]:
    """The cases of a design, in a fixed order: the grid as nested loops over the factors in
    :func:`factor_table` order (the last varying fastest); lhs / sobol one case per sample."""
    names = [f for f in factor_table(reference) if f in factors]
    if design == "grid":
        return [dict(zip(names, combo, strict=True))
                for combo in itertools.product(*(factors[n] for n in names))]
    u = _unit_samples(design, len(names), samples, seed)
    cases = []
    for row in u:
        case = {}
        for name, x in zip(names, row, strict=True):
            if is_direction(name):
                options = factors[name]
                case[name] = options[min(int(x * len(options)), len(options) - 1)]
            else:
                lo, hi = factors[name]
                case[name] = float(lo + x * (hi - lo))
        cases.append(case)
    return cases


def load_campaign(path: Path | str) -> Campaign:
    """Read and validate a campaign TOML; every error is one line naming the file and key."""
    path = Path(path)
    root = Table(read_toml(path), path)
    scenario = root.path("scenario")
    if not scenario.is_file():
        raise root.fail("scenario", f"no such file: {scenario}")
    reference = root.str("reference", "single", choices=REFERENCES)
    design = root.str("design", choices=DESIGNS)
    samples = None
    if root.has("samples") or design != "grid":
        samples = root.int("samples", ge=1, le=MAX_CASES)
    seed = root.int("seed", 0, ge=0, le=2**32 - 1)
    duration = root.float("duration", gt=0.0, le=MAX_DURATION)
    factors = _read_factors(root.table("factors"), design, reference)
    model = None
    if root.has("multibody"):
        if reference == "cooperative":
            raise root.fail("multibody", 'not for reference = "cooperative" (it runs '
                                         "berthcli/multibody/coop.xml)")
        t = root.table("multibody")
        model = spec_from_table(t)
        t.done()
    root.done()
    _check_reference(root, reference, scenario, duration, factors)
    cases = draw_cases(design, factors, samples, seed, reference)
    if len(cases) > MAX_CASES:
        raise root.fail("factors", f"the grid has {len(cases):,} cases; at most {MAX_CASES:,}")
    return Campaign(path, scenario, design, samples, seed, duration, factors, tuple(cases),
                    model, reference)


def _check_reference(root: Table, reference: str, scenario: Path, duration: float,
                     factors: dict[str, Any]) -> None:
    """The scenario is of the campaign's reference; a cooperative one (loaded, so that its own
    errors come first) covers the 25 ms window and every capture_b falls inside the trace."""
    from berthcli.io.coop_config import is_cooperative, load_coop_scenario

    cooperative = is_cooperative(scenario)
    if reference == "single":
        if cooperative:
            raise root.fail("scenario", f"{scenario} is a cooperative scenario ([servicers]); "
                                        'a campaign on it needs reference = "cooperative"')
        return
    if not cooperative:
        raise root.fail("scenario", f"{scenario} is not a cooperative scenario (no [servicers] "
                                    'table), which reference = "cooperative" runs (e.g. '
                                    "configs/coop_a.toml)")
    sc = load_coop_scenario(scenario)
    window = sc.t1 - sc.t0
    if duration < window * (1 - 1e-12):
        raise root.fail("duration", f"{duration:g} s does not cover the scenario's window "
                                    f"({window:g} s), which validate scores")
    late = [v for v in factors.get("capture_b", []) if not v < duration]
    if late:
        raise root.fail("factors", f"capture_b: {late[0]:g} s is not before the end of each "
                                   f"case's trace (duration = {duration:g} s)")
    if "capture_b" in factors and sc.servicers[0].capture != 0.0:
        raise root.fail("factors", f"capture_b: the scenario's servicer a captures at "
                                   f"{sc.servicers[0].capture:g} s; varying B's capture needs "
                                   "A's at t0 (capture = 0)")
