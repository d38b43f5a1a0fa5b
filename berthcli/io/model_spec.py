"""Which multibody model a reference run uses: its MJCF, the names in it and its conventions
(the ``[reference]`` of a scenario).

The generator (:mod:`berthcli.multibody.model`, :mod:`.generate`) reads every body, joint, geom,
pair and actuator it needs through a :class:`ModelSpec`, so that a user's MJCF runs as the
bundled one does (docs/formats.md, "The multibody model of a reference run"). Two instances ship:
:data:`BUNDLED` (``berthing.xml``, the model of the ``mb_*`` traces) and :data:`FOREIGN`
(``foreign.xml``, a second model built to other conventions, a stand-in for a user's).

The arm's hinge chain is not named: it is every hinge joint on the bodies from ``ee_root`` down
to ``rigid_root`` (the gripper), found by walking the tree. Each jaw body has one hinge joint.

Pure data: importing this module does not import MuJoCo.
"""

from __future__ import annotations

from dataclasses import dataclass, fields, replace
from pathlib import Path
from typing import Any

from berthcli.errors import BerthError, require_file
from berthcli.io.tomlcheck import Table

# the shipped MJCFs, in berthcli/multibody/ beside the generator that runs them
MODEL_XML = Path(__file__).resolve().parent.parent / "multibody" / "berthing.xml"
FOREIGN_XML = MODEL_XML.with_name("foreign.xml")

#: the recorded end-effector point: the arm subtree's centre of mass, or a named body's
SUBTREE_COM = "subtree_com"
#: start conventions at t0 (the instant the approach velocities are imposed)
STARTS = ("pads_at_rest", "jaws_rigid")
#: how the constant jaw torque for the preload is found
JAW_TORQUES = ("moment", "lever")
#: the reference run's steps, s: MuJoCo's (omega_max dt ~ 0.14 for the jaw on its contact;
#: notes: keep <~ 0.3) and between written rows (``berth reference generate --step``)
DEFAULT_DT = 1e-5
DEFAULT_SAMPLE = 1e-4


@dataclass(frozen=True)
class ModelSpec:
    """A multibody model for ``berth reference generate`` and ``berth campaign generate``.

    ``start``: ``"pads_at_rest"`` solves the arm and jaw rates so that each pad has zero normal
    velocity relative to the bar; ``"jaws_rigid"`` keeps the jaws' hinge rates at 0, so the jaws
    move rigidly with the gripper and each pad meets the bar at the relative normal velocity.
    ``jaw_torque``: ``"moment"`` is the moment of the preload about the hinge axis, with the
    jaw at the angle where its pad carries the preload (any layout); ``"lever"`` is
    P L cos(asin(P / (k L))), the first-order form that the bundled traces were made with (it
    needs the bundled layout: hinge along z, contact point on the hinge's x).
    """

    mjcf: Path
    chaser: str
    target: str
    ee_root: str  # the arm's root body: its whole subtree is the LPM's end-effector (mass m3)
    rigid_root: str  # the gripper: the arm's last body, the jaws hang on it
    jaws: tuple[str, str]  # jaw bodies (sx, dx), one hinge joint each
    pads: tuple[str, str]  # pad geoms (sx, dx)
    pairs: tuple[str, str]  # <contact><pair> of each pad with the bar (sx, dx)
    motors: tuple[str, str]  # constant-torque actuators on the jaw hinges (sx, dx)
    bar: str  # the grapple bar's geom (on the target)
    grapple: str  # site on the target where the jaws close at zero grasp offset
    preload: float = 150.0  # N per clamp
    ee_point: str = SUBTREE_COM  # or the name of a body whose centre of mass is recorded
    start: str = "pads_at_rest"
    jaw_torque: str = "moment"
    name: str = ""  # "bundled", "foreign", or the file's stem
    # the trace also records the bodies' angular velocities (chaser, target and the gripper,
    # world axes: the columns *_wx *_wy *_wz, the start state's rotation rates)
    rates: bool = False

    def __post_init__(self) -> None:
        if self.start not in STARTS:
            raise BerthError(f"start: must be one of {', '.join(STARTS)}, got {self.start!r}")
        if self.jaw_torque not in JAW_TORQUES:
            raise BerthError(f"jaw_torque: must be one of {', '.join(JAW_TORQUES)}, got "
                             f"{self.jaw_torque!r}")
        if not self.preload > 0:
            raise BerthError(f"preload: must be > 0 N, got {self.preload!r}")

    @property
    def label(self) -> str:
        """The model's name for messages and the meta."""
        return self.name or Path(self.mjcf).stem

    def describe(self) -> dict[str, Any]:
        """The spec as plain JSON types (the trace meta); the MJCF by its package name when it
        ships with berth, so that a trace does not record the machine's paths."""
        out = {}
        for f in fields(self):
            value = getattr(self, f.name)
            out[f.name] = (_shown(value) if isinstance(value, Path)
                           else list(value) if isinstance(value, tuple) else value)
        return out


def _shown(path: Path) -> str:
    """``berthcli/multibody/foreign.xml`` for a file of the package, else the path as given."""
    package = Path(__file__).resolve().parents[1]
    try:
        return str(Path(package.name) / Path(path).resolve().relative_to(package))
    except ValueError:
        return str(path)


BUNDLED = ModelSpec(
    mjcf=MODEL_XML, chaser="chaser", target="target", ee_root="upper_arm", rigid_root="gripper",
    jaws=("jaw_sx", "jaw_dx"), pads=("pad_sx", "pad_dx"), pairs=("clamp_sx", "clamp_dx"),
    motors=("jaw_sx_motor", "jaw_dx_motor"), bar="grapple_bar", grapple="grapple_point",
    preload=150.0, ee_point=SUBTREE_COM, start="pads_at_rest", jaw_torque="lever",
    name="bundled",
)

FOREIGN = ModelSpec(
    mjcf=FOREIGN_XML, chaser="servicer", target="client", ee_root="link_1", rigid_root="hand",
    jaws=("finger_left", "finger_right"), pads=("tip_left", "tip_right"),
    pairs=("grip_left", "grip_right"), motors=("drive_left", "drive_right"), bar="handrail",
    grapple="handrail_mid", preload=100.0, ee_point="hand", start="jaws_rigid",
    jaw_torque="moment", name="foreign", rates=True,
)

SHIPPED = {"bundled": BUNDLED, "foreign": FOREIGN}

#: TOML key -> (ModelSpec field, index for the per-clamp pairs)
_NAME_KEYS = {
    "chaser_body": ("chaser", None), "target_body": ("target", None), "ee_root": ("ee_root", None),
    "rigid_root": ("rigid_root", None), "jaw_sx": ("jaws", 0), "jaw_dx": ("jaws", 1),
    "pad_sx": ("pads", 0), "pad_dx": ("pads", 1), "pair_sx": ("pairs", 0),
    "pair_dx": ("pairs", 1), "motor_sx": ("motors", 0), "motor_dx": ("motors", 1),
    "bar": ("bar", None), "grapple_site": ("grapple", None), "ee_point": ("ee_point", None),
    "start": ("start", None),
}  # fmt: skip


def spec_from_table(t: Table) -> ModelSpec:
    """The model a TOML table names: ``mjcf = "bundled" | "foreign" | path`` (relative to the
    file), and optionally its names (``chaser_body``, ``target_body``, ``ee_root``,
    ``rigid_root``, ``jaw_sx``/``_dx``, ``pad_*``, ``pair_*``, ``motor_*``, ``bar``,
    ``grapple_site``), ``preload`` (N), ``ee_point`` and ``start``. A shipped model's names are
    its own; a path's default to the bundled model's. Reads only those keys of ``t``."""
    which = t.str("mjcf", "bundled")
    if which in SHIPPED:
        base = SHIPPED[which]
    else:
        path = t.path("mjcf")
        try:
            require_file(path)
        except BerthError as exc:
            raise t.fail("mjcf", f"{exc} (\"bundled\", \"foreign\" or an MJCF file)") from None
        base = replace(BUNDLED, mjcf=path, name="", jaw_torque="moment")
    changes: dict[str, Any] = {}
    for key, (field_name, index) in _NAME_KEYS.items():
        if not t.has(key):
            continue
        choices = STARTS if key == "start" else ()
        value = t.str(key, choices=choices)
        if not value:
            raise t.fail(key, "must name something, got an empty string")
        if index is None:
            changes[field_name] = value
        else:
            pair = list(changes.get(field_name, getattr(base, field_name)))
            pair[index] = value
            changes[field_name] = tuple(pair)
    if t.has("preload"):
        changes["preload"] = t.float("preload", gt=0.0, le=1000.0)
    return replace(base, **changes)


@dataclass(frozen=True)
class ReferenceSettings:
    """A scenario's ``[reference]``: the model to run and what the generator does with it."""

    model: ModelSpec = BUNDLED
    stem: str | None = None  # file names <stem>.csv, <stem>_long.csv; default mb_<case>
    target_w: tuple[float, float, float] = (0.0, 0.0, 0.0)  # rad/s at t0, world axes


def reference_from_table(t: Table) -> ReferenceSettings:
    """``[reference]`` of a scenario: the model (:func:`spec_from_table`), ``stem`` (the file
    names) and ``target_w`` (rad/s, the target's angular velocity at t0, world axes)."""
    model = spec_from_table(t)
    stem = t.str("stem", None)
    if stem is not None and (not stem or any(c in stem for c in "/\\") or stem.startswith(".")):
        raise t.fail("stem", f"must be a plain file name stem, got {stem!r}")
    target_w = t.vector("target_w", 3, [0.0, 0.0, 0.0], ge=-1.0, le=1.0)
    t.done()
    return ReferenceSettings(model=model, stem=stem, target_w=target_w)
