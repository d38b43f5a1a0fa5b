"""The bodies, arms and grasps a trace holds (docs/formats.md, "Traces of N bodies and G grasps"):
the sidecar's ``layout`` key, checked rule by rule, and the column names and units it implies.
No ``layout`` key is the three-body layout (chaser, target, ee; one arm, one grasp) of today."""

from __future__ import annotations

import math
import re
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

from berthcli.errors import BerthError, json_kind, show
from berthcli.io.columns import AXES, CLAMPS

NAME = re.compile(r"[a-z][a-z0-9_]*")
MAX_NAME = 32
LAYOUT_KEYS = ("bodies", "arms", "grasps")
ARM_KEYS = ("name", "root", "tip")
GRASP_KEYS = ("name", "ee", "target", "capture")

#: fail(key, message) -> the error to raise; key is relative to the layout ("grasps[1].ee")
Fail = Callable[[str, str], BerthError]


@dataclass(frozen=True)
class Arm:
    """A spring-damper coupling between two bodies: ``root`` (a servicer) and ``tip`` (its ee)."""

    name: str
    root: str
    tip: str


@dataclass(frozen=True)
class Grasp:
    """Two jaws (sx, dx) of body ``ee`` on body ``target``; ``capture``: the time (s, the trace's
    clock) the jaws' preload is applied, None for the first sample."""

    name: str
    ee: str
    target: str
    capture: float | None = None


@dataclass(frozen=True)
class Layout:
    """The bodies (in column order), arms and grasps of a trace, and the columns they imply."""

    bodies: tuple[str, ...]
    arms: tuple[Arm, ...]
    grasps: tuple[Grasp, ...]

    # -- the columns -----------------------------------------------------------------------
    @property
    def position_columns(self) -> tuple[str, ...]:
        return tuple(f"{b}_{a}" for b in self.bodies for a in AXES)

    @property
    def velocity_columns(self) -> tuple[str, ...]:
        return tuple(f"{b}_v{a}" for b in self.bodies for a in AXES)

    def grasp_columns(self, grasp: Grasp | str) -> dict[str, tuple[str, str]]:
        """The grasp's channels: ``{"fn": (sx, dx), "pen": ..., "pen_rate": ...}`` column names;
        the grasp named "" (the three-body layout's) has no infix: ``fn_sx``."""
        g = self.grasp(grasp)
        infix = f"{g.name}_" if g.name else ""
        return {kind: tuple(f"{kind}_{infix}{c}" for c in CLAMPS)
                for kind in ("fn", "pen", "pen_rate")}  # type: ignore[misc]

    def _channel(self, kind: str) -> tuple[str, ...]:
        return tuple(c for g in self.grasps for c in self.grasp_columns(g)[kind])

    @property
    def force_columns(self) -> tuple[str, ...]:
        return self._channel("fn")

    @property
    def pen_columns(self) -> tuple[str, ...]:
        return self._channel("pen")

    @property
    def pen_rate_columns(self) -> tuple[str, ...]:
        return self._channel("pen_rate")

    @property
    def clamp_columns(self) -> tuple[str, ...]:
        """Per grasp in layout order: its fn, pen and pen_rate pairs (the written order)."""
        return tuple(c for g in self.grasps for cs in self.grasp_columns(g).values() for c in cs)

    @property
    def columns(self) -> tuple[str, ...]:
        """The required columns in the written order: t, positions, velocities, grasps."""
        return ("t",) + self.position_columns + self.velocity_columns + self.clamp_columns

    def body_rate_columns(self, body: str) -> tuple[str, str, str]:
        return tuple(f"{body}_w{a}" for a in AXES)  # type: ignore[return-value]

    @property
    def rate_columns(self) -> tuple[str, ...]:
        """The optional angular velocities (rad/s), per body all three or none, after the rest."""
        return tuple(c for b in self.bodies for c in self.body_rate_columns(b))

    @property
    def units(self) -> dict[str, str]:
        """Every column's SI unit, the optional rates' included."""
        units = {"t": "s"} | dict.fromkeys(self.position_columns + self.pen_columns, "m")
        units |= dict.fromkeys(self.velocity_columns + self.pen_rate_columns, "m/s")
        units |= dict.fromkeys(self.force_columns, "N")
        return units | dict.fromkeys(self.rate_columns, "rad/s")

    # -- lookup and description --------------------------------------------------------------
    def grasp(self, grasp: Grasp | str) -> Grasp:
        """The grasp of that name (or that grasp, when it is this layout's)."""
        for g in self.grasps:
            if g == grasp or g.name == grasp:
                return g
        raise BerthError(f"no grasp {show(getattr(grasp, 'name', grasp))} in the layout "
                         f"(grasps: {', '.join(repr(g.name) for g in self.grasps)})")

    @property
    def is_three_body(self) -> bool:
        return self == THREE_BODY

    def describe(self) -> str:
        """``5 bodies and 2 grasps``, for messages (a capture time is named: the model has none)."""
        g = len(self.grasps)
        text = f"{len(self.bodies)} bodies and {g} grasp{'s' if g != 1 else ''}"
        if any(x.capture is not None for x in self.grasps):
            text += " with a capture time"
        return text

    # -- the sidecar -------------------------------------------------------------------------
    def to_meta(self) -> dict[str, Any]:
        """The ``layout`` value of a sidecar (JSON): what :meth:`from_meta` reads back."""
        grasps = []
        for g in self.grasps:
            entry: dict[str, Any] = {"name": g.name, "ee": g.ee, "target": g.target}
            if g.capture is not None:
                entry["capture"] = g.capture
            grasps.append(entry)
        return {"bodies": list(self.bodies),
                "arms": [{"name": a.name, "root": a.root, "tip": a.tip} for a in self.arms],
                "grasps": grasps}

    @classmethod
    def from_meta(cls, meta: dict[str, Any], where: str) -> Layout:
        """The layout of a sidecar ``meta`` read from file ``where``: its ``layout`` key (null or
        absent: :data:`THREE_BODY`), every rule checked; one-line errors name file and key."""
        value = meta.get("layout")
        if value is None:
            return THREE_BODY

        def fail(key: str, message: str) -> BerthError:
            return BerthError(f"{where}: layout{'.' + key if key else ''}: {message}")

        return parse(value, fail)


def _object(value: Any, key: str, keys: tuple[str, ...], required: tuple[str, ...],
            fail: Fail, what: str) -> dict[str, Any]:
    """``value`` as an object of the given keys (``required`` present), or the error naming
    ``key``."""
    if not isinstance(value, dict):
        raise fail(key, f"must be an object, got {json_kind(value)}")
    for k in value:
        if k not in keys:
            raise fail(f"{key}.{k}" if key else k, f"unknown key ({what} has {', '.join(keys)})")
    for k in required:
        if k not in value:
            raise fail(f"{key}.{k}" if key else k, "required key is missing")
    return value


def _list(value: Any, key: str, fail: Fail) -> list[Any]:
    if not isinstance(value, list):
        raise fail(key, f"must be an array, got {json_kind(value)}")
    return value


def _name(value: Any, key: str, fail: Fail, empty_ok: bool = False) -> str:
    if not isinstance(value, str):
        raise fail(key, f"must be text, got {json_kind(value)}")
    if value == "" and empty_ok:
        return value
    if value == "" and not key.startswith("bodies"):
        raise fail(key, "'' is the name of the three-body layout's arm and grasp only (bodies "
                        "chaser, target, ee; arm chaser to ee; grasp ee on target)")
    if not NAME.fullmatch(value) or len(value) > MAX_NAME:
        raise fail(key, f"{show(value)} is not a name ([a-z][a-z0-9_]*, at most {MAX_NAME} "
                        "characters)")
    return value


def _unique(names: list[str], key: str, fail: Fail) -> None:
    seen: dict[str, int] = {}
    for i, n in enumerate(names):
        if n in seen:
            raise fail(f"{key}[{i}]" + (".name" if key != "bodies" else ""),
                       f"{show(n)} is listed twice (also {key}[{seen[n]}])")
        seen[n] = i


def _body(value: Any, key: str, bodies: tuple[str, ...], fail: Fail) -> str:
    if not isinstance(value, str):
        raise fail(key, f"must be text, got {json_kind(value)}")
    if value not in bodies:
        raise fail(key, f"{show(value)} is not one of the bodies ({', '.join(bodies)})")
    return value


def _capture(value: Any, key: str, fail: Fail) -> float | None:
    if value is None:
        return None
    if isinstance(value, bool) or not isinstance(value, int | float) or not math.isfinite(value):
        raise fail(key, f"must be a time in s (a finite number) or null, got {json_kind(value)}")
    return float(value)


def parse(value: Any, fail: Fail) -> Layout:
    """A layout from its JSON (or TOML) value, every rule of the format checked; ``fail(key,
    message)`` makes the one-line error naming the file and the key."""
    _object(value, "", LAYOUT_KEYS, LAYOUT_KEYS, fail, "a layout")
    raw_bodies = _list(value["bodies"], "bodies", fail)
    bodies = tuple(_name(b, f"bodies[{i}]", fail) for i, b in enumerate(raw_bodies))
    _unique(list(bodies), "bodies", fail)
    if len(bodies) < 2:
        raise fail("bodies", f"needs at least 2 bodies, got {len(bodies)}")
    raw_arms = _list(value["arms"], "arms", fail)
    raw_grasps = _list(value["grasps"], "grasps", fail)
    # "" names the three-body layout's arm and grasp, so that THREE_BODY.to_meta() reads back
    empty_ok = bodies == THREE_BODY.bodies and len(raw_arms) == len(raw_grasps) == 1
    arms = []
    for i, a in enumerate(raw_arms):
        key = f"arms[{i}]"
        _object(a, key, ARM_KEYS, ARM_KEYS, fail, "an arm")
        arm = Arm(_name(a["name"], f"{key}.name", fail, empty_ok),
                  _body(a["root"], f"{key}.root", bodies, fail),
                  _body(a["tip"], f"{key}.tip", bodies, fail))
        if arm.root == arm.tip:
            raise fail(f"{key}.tip", f"{show(arm.tip)} is the arm's root too; an arm joins two "
                                     "bodies")
        arms.append(arm)
    _unique([a.name for a in arms], "arms", fail)
    grasps = []
    for i, g in enumerate(raw_grasps):
        key = f"grasps[{i}]"
        _object(g, key, GRASP_KEYS, GRASP_KEYS[:3], fail, "a grasp")
        grasp = Grasp(_name(g["name"], f"{key}.name", fail, empty_ok),
                      _body(g["ee"], f"{key}.ee", bodies, fail),
                      _body(g["target"], f"{key}.target", bodies, fail),
                      _capture(g.get("capture"), f"{key}.capture", fail))
        if grasp.ee == grasp.target:
            raise fail(f"{key}.target", f"{show(grasp.target)} is the grasp's ee too; a grasp "
                                        "holds another body")
        grasps.append(grasp)
    _unique([g.name for g in grasps], "grasps", fail)
    if not grasps:
        raise fail("grasps", "needs at least one grasp, got none")
    layout = Layout(bodies, tuple(arms), tuple(grasps))
    empty = [k for k, x in (("arms[0].name", arms), ("grasps[0].name", grasps))
             if x and x[0].name == ""]
    if empty and replace_capture(layout) != THREE_BODY:
        raise fail(empty[0], "'' is the name of the three-body layout's arm and grasp only "
                             "(bodies chaser, target, ee; arm chaser to ee; grasp ee on target)")
    _distinct_columns(layout, fail)
    return layout


def replace_capture(layout: Layout) -> Layout:
    """The layout with no grasp's capture time (to compare its shape alone)."""
    from dataclasses import replace

    return replace(layout, grasps=tuple(replace(g, capture=None) for g in layout.grasps))


def _distinct_columns(layout: Layout, fail: Fail) -> None:
    """Refuse names whose columns coincide: grasps ``a`` and ``rate_a`` both imply
    ``pen_rate_a_sx``."""
    owner: dict[str, str] = {}
    parts = [(f"bodies[{i}]", (*layout.position_columns[3 * i:3 * i + 3],
                               *layout.velocity_columns[3 * i:3 * i + 3],
                               *layout.body_rate_columns(b)))
             for i, b in enumerate(layout.bodies)]
    parts += [(f"grasps[{i}].name", layout.clamp_columns[6 * i:6 * i + 6])
              for i in range(len(layout.grasps))]
    for key, cols in parts:
        for c in cols:
            if c in owner:
                raise fail(key, f"its column {c} is also a column of {owner[c]}; rename one")
            owner[c] = key


THREE_BODY = Layout(("chaser", "target", "ee"), (Arm("", "chaser", "ee"),),
                    (Grasp("", "ee", "target"),))
