"""``berth export fmu``: the free-running LPM as an FMI 2.0 co-simulation FMU built from C.

What the FMU holds (README, "Hand the FMU to a rig"):

- ``modelDescription.xml``: every non-derived entry of the model's parameter vector as a
  parameter with its value as start value (value reference = its index in berth's layout;
  the 6 x 6 arm prior only when the model uses it), the initial state (``start.*``, from the
  trace's first sample or the scenario, each pad at its t0 force) and the absolute positions at t0
  (``origin.*``) as parameters, ``step`` and ``substeps``; inputs ``F_chaser_x`` ...
  ``F_target_z`` (N, at the centres of mass, world axes); outputs named as the canonical trace
  columns (``chaser_x`` ... ``ee_vz``, ``fn_sx``, ``fn_dx``, docs/formats.md) and
  ``friction_mode`` (0 stick, 1 slip, 2 breakaway).
- ``binaries/linux64/<modelIdentifier>.so`` built now with the system C compiler.
- ``sources/``: the C model and integrator (berth_model.c), the FMI layer every FMU shares
  (berth_fmu.c) over the model interface of berth_fmu_model.h (berth_fmu_jaws.c), each .c a
  unit of its own (berthcli/fmu/src), the generated
  ``berth_layout.h`` (the compiled layouts of :mod:`berthcli.models.extended`,
  :mod:`berthcli.models.jaws` and :mod:`berthcli.models.rigid_pads`, the only place their
  indices are written in C, and which of the two models, compliant or rigid pads, is built) and
  ``berth_config.h`` (this FMU's start values and GUID), ``berth_fmi2.h`` (the project's own
  declaration of the FMI 2.0 functions it implements: no standard header is shipped) and
  ``buildDescription.xml``; the same .c files are in modelDescription.xml's ``SourceFiles``.

What the FMU accepts is written here once (:data:`FIELD_BOUNDS`, :data:`JAW_BOUNDS`,
:data:`STEP_BOUNDS`, :data:`MAX_WORK`): into modelDescription.xml as ``min``/``max`` and
descriptions, and into ``berth_config.h`` as the table fmi2SetReal checks.
"""

from __future__ import annotations

import hashlib
import shutil
import subprocess
import sys
import tempfile
import uuid
import zipfile
from dataclasses import dataclass, field
from pathlib import Path
from xml.sax.saxutils import quoteattr

import numpy as np

from berthcli.errors import BerthError, ComputationError
from berthcli.models.params import DECLARED, EXTENDED

HERE = Path(__file__).resolve().parent
# berth_fmu.c: the FMI layer of every FMU, over the model of berth_fmu_jaws.c (berth_model.c)
C_SOURCES = ("berth_model.c", "berth_fmu_jaws.c", "berth_fmu.c")
# berth_fmi2.h: the project's own declaration of the FMI 2.0 interface berth_fmu.c implements
C_HEADERS = ("berth_model.h", "berth_jaws.h", "berth_fmu_jaws.h", "berth_fmu_model.h",
             "berth_fmi2.h")
GENERATED = ("berth_layout.h", "berth_config.h")
# -ffp-contract=off: no fused multiply-adds, so the C model rounds as the compiled kernel does
CFLAGS = ("-std=c99", "-O2", "-fPIC", "-shared", "-ffp-contract=off")
PLATFORM = "linux64"
# value references beside the parameter vector's indices (Real), and the Integer ones
VR_X0, VR_ORIGIN, VR_STEP, VR_OUT, VR_IN = 10_000, 10_100, 10_200, 20_000, 30_000
VR_SUBSTEPS, VR_MODE = 0, 1
VALUE_REFERENCES = {"X0": VR_X0, "ORIGIN": VR_ORIGIN, "STEP": VR_STEP, "OUT": VR_OUT,
                    "IN": VR_IN, "SUBSTEPS": VR_SUBSTEPS, "MODE": VR_MODE}  # berth_config.h
DERIVED = {"winv", "inv", "KM", "CM"}  # computed by the FMU itself (berth_fill_derived)
ARM6_ONLY = {"K0", "C0", "K_scale", "C_scale"}
FORCE_INPUTS = tuple(f"F_{b}_{a}" for b in ("chaser", "target") for a in "xyz")
# Units and descriptions of the extended layout's fields that are no declared parameter
# (docs/models.md): inertias, offsets, switches, the 6 x 6 arm prior. The masses, arm, grasp,
# contact and friction take theirs from berthcli.models.params.DECLARED (field_texts).
BODY_NAMES = ("chaser", "target", "end-effector")
UNDECLARED = {
    **{f"I{i}": ("kg.m2", f"{body} inertia (diagonal)") for i, body in enumerate(BODY_NAMES, 1)},
    **{name: ("m", text) for name, text in {
        "b1": "chaser centre of mass to the arm's action point",
        "a3": "end-effector centre of mass to the arm's action point",
        "r3": "end-effector centre of mass to the contact point",
        "r2": "target centre of mass to the contact point"}.items()},
    **{name: ("1", text) for name, text in {
        "slip_xyz": "1: the slip speed includes the normal velocity (eq. 6 as printed)",
        "net_normal": "1: the net clamp force X_n acts (extended model)",
        "arm6": "1: the arm is the full 6 x 6 spring-damper K0, C0 scaled",
        "K0": "6 x 6 arm stiffness prior (translation then rotation)",
        "C0": "6 x 6 arm damping prior",
        "ee_rigid": "1: the ee outputs are of the point ee_point rigid with the gripper, 0: of "
                    "the end-effector's centre of mass"}.items()},
    "ee_point": ("m", "end-effector centre of mass to the point its outputs record"),
}
JAW_TEXT = {
    "closing": ("1", "direction along x its pad closes"),
    "lever": ("m", "the contact point's closing along x per radian of turn"),
    "curl": ("1/m", "second-order closing h(s) = s + curl s^2 / 2 (a rolling sphere pad)"),
    "mass": ("kg", "jaw mass"),
    "gamma": ("1", "its centre of mass's velocity per unit pad rate"),
    "inertia": ("kg.m2", "inertia about its centre of mass along the hinge axis"),
    "hinge_inertia": ("kg.m2", "inertia about the hinge axis"),
    "damping": ("N.m.s/rad", "hinge damping"),
    "preload": ("N", "actuator torque over the lever (preload at the pad)"),
    "com": ("m", "its centre of mass from the end-effector's"), "axis": ("1", "hinge axis"),
    "friction": ("1", "hinge moment of a unit pad friction force per unit lever (y, z)"),
    "turn": ("1/m", "the friction levers' change per unit closing, friction + turn s (y, z)"),
}
STATE_NAMES = tuple(f"{v}{b}_{a}" for v in ("q", "th", "u", "w") for b in (1, 2, 3)
                    for a in "xyz") + ("s_sx", "s_dx", "sd_sx", "sd_dx", "slip_x", "slip_y",
                                        "slip_z")

# The work bound: RK4 substeps one fmi2DoStep may take, ceil(H / step) * substeps (a step that
# needs more is refused, never truncated). 1e6 substeps are about 0.6 s of one core
# (benchmarks/README.md: 6 us per 1 ms step of 10), 100 s of model time at the defaults; the
# campaign's 2.5e5 s step at 1 ms and 10 substeps (2.5e9) is refused at once.
MAX_WORK = 1_000_000
ANY_VALUE, SWITCH, SIGN = 0, 1, 2  # what else a value must be: anything, 0 or 1, -1 or +1
FLOAT_MAX = sys.float_info.max
FLOAT_MIN = sys.float_info.min  # the smallest normal double: "> 0" as an inclusive bound


@dataclass(frozen=True)
class Bound:
    """What fmi2SetReal accepts for a variable: ``min <= value <= max`` (inclusive, as FMI's
    ``min`` and ``max``; ``-FLOAT_MAX``/``FLOAT_MAX``: none), a finite number, and with
    ``values`` SWITCH or SIGN only 0 or 1, -1 or +1; ``text`` says it in words."""

    min: float = -FLOAT_MAX
    max: float = FLOAT_MAX
    values: int = ANY_VALUE
    text: str = ""

    def admits(self, value: float) -> bool:
        allowed = {SWITCH: (0.0, 1.0), SIGN: (-1.0, 1.0)}.get(self.values)
        return (bool(np.isfinite(value)) and self.min <= value <= self.max
                and (allowed is None or value in allowed))


FREE = Bound()
POSITIVE = Bound(FLOAT_MIN, text="> 0")
NON_NEGATIVE = Bound(0.0, text=">= 0")
# The physical bounds of the extended layout's exported fields (docs/models.md; the scenario
# reader's, berthcli/io/config.py, but a clamp stiffness > 0: the pad's t0 penetration is its
# preload / k). arm6 and net_normal are fixed by the export (:func:`parameter_bound`); the
# 6 x 6 priors K0, C0 have a diagonal >= 0. Every field must be here: a new one needs its bound.
FIELD_BOUNDS: dict[str, Bound] = {
    **dict.fromkeys(("m1", "m2", "m3", "I1", "I2", "I3", "eps_v"), POSITIVE),
    **dict.fromkeys(("b1", "a3", "r3", "r2"), FREE),
    **dict.fromkeys((*EXTENDED, "c_sx", "c_dx", "mu_s"), NON_NEGATIVE),
    **dict.fromkeys(("k_sx", "k_dx"), Bound(FLOAT_MIN, text="> 0 (the pad's t0 penetration is "
                                            "its preload / k)")),
    "mu_d": Bound(0.0, text=">= 0 and <= mu_s"),
    "slip_xyz": Bound(0.0, 1.0, SWITCH, "0 or 1"),
    "ee_rigid": Bound(0.0, 1.0, SWITCH, "0 or 1"), "ee_point": FREE,
}
FIXED_FIELDS = {"arm6": "the arm the export chose (its 6 x 6 prior is exported only when 1)",
                "net_normal": "the free-running model always applies X_n"}
# A jaw's (the scenario reader's: a jaw's inertia about its centre of mass may be 0, a point
# mass off the hinge; a singular mass matrix is refused by fmi2ExitInitializationMode)
JAW_BOUNDS: dict[str, Bound] = {
    "closing": Bound(-1.0, 1.0, SIGN, "-1 or +1"), "lever": POSITIVE, "curl": FREE,
    "mass": POSITIVE, "gamma": FREE, "inertia": NON_NEGATIVE, "hinge_inertia": POSITIVE,
    "damping": NON_NEGATIVE, "preload": NON_NEGATIVE, "com": FREE,
    "axis": Bound(-1.0, 1.0, text="-1 to 1 (unit axis)"), "friction": FREE, "turn": FREE,
}
POSE_LEVERS = Bound(0.0, 0.0, text="0: the rigid pads keep the grasp pose's friction levers")
# The FMU's communication step (s): 1 us (1 MHz) to 1 s, the --step a rig may give
STEP_BOUNDS = Bound(1e-6, 1.0, text="1e-06 to 1 s")


def substeps_bound() -> Bound:
    """The ``substeps`` the FMU accepts: those of ``--substeps`` (1 to
    :data:`berthcli.integrate.fixed.MAX_SUBSTEPS`)."""
    from berthcli.integrate.fixed import MAX_SUBSTEPS

    return Bound(1, MAX_SUBSTEPS, text=f"1 to {MAX_SUBSTEPS}")


def parameter_bound(field: str, i: int, value: float) -> Bound:
    """What fmi2SetReal accepts for entry ``i`` of the extended layout's field ``field``
    (``value``: its start value, which a fixed field keeps)."""
    if field in FIXED_FIELDS:
        return Bound(value, value, SWITCH, f"fixed by the export: {FIXED_FIELDS[field]}")
    if field in ("K0", "C0"):
        return NON_NEGATIVE if i // 6 == i % 6 else FREE
    return FIELD_BOUNDS[field]


@dataclass(frozen=True)
class Variable:
    name: str
    vr: int
    causality: str  # parameter | input | output
    description: str
    unit: str = ""
    start: float | int | None = None
    kind: str = "Real"
    bound: Bound | None = None  # what fmi2SetReal accepts (None: not settable, an output)

    def described(self) -> str:
        """The description with the bound in words (modelDescription.xml)."""
        return f"{self.description}; {self.bound.text}" if self.bound and self.bound.text \
            else self.description


def layout_header(pads: str = "compliant") -> str:
    """berth_layout.h: the indices of the parameter vector and the state, from the Python
    layouts (:data:`berthcli.models.extended.LAYOUT`, :mod:`berthcli.models.jaws_layout`,
    :mod:`berthcli.models.rigid_pads`), and which model the C builds (``pads``)."""
    from berthcli.io.config import PADS
    from berthcli.models import extended as ext
    from berthcli.models import jaws_layout as jm
    from berthcli.models import rigid_pads as rp
    from berthcli.models.params import layout_offsets

    if pads not in PADS:
        raise ValueError(f"pads: one of {PADS}, got {pads!r}")
    rigid = pads == "rigid"

    lines = ["/* Generated by berth export fmu from berth's compiled layouts: do not edit. */",
             "#ifndef BERTH_LAYOUT_H", "#define BERTH_LAYOUT_H"]
    for name, start in layout_offsets(ext.LAYOUT).items():
        if name != "size":
            lines.append(f"#define BERTH_P_{name.upper()} {start}")
    for name, start in layout_offsets(jm.JAW_FIELDS).items():
        if name != "size":
            lines.append(f"#define BERTH_J_{name.upper()} {start}")
    lines += [f"#define BERTH_P_JAW_SX {jm.JAW[0]}", f"#define BERTH_P_JAW_DX {jm.JAW[1]}",
              f"#define BERTH_P_LOCK {jm.LOCK}", f"#define BERTH_P_MINV {jm.MINV}",
              f"#define BERTH_P_WIDTH {jm.WIDTH}", f"#define BERTH_P_TORSION {jm.TORSION}",
              f"#define BERTH_P_CONE {jm.CONE}"]
    # the rigid pads' derived entries after the jaws' vector (their model only, else unused)
    lines += [f"#define BERTH_RIGID_PADS {int(rigid)}", f"#define BERTH_NZ {rp.NZ}",
              f"#define BERTH_Z_STATE {{{', '.join(map(str, rp.Z_STATE))}}}",
              *(f"#define BERTH_P_{name} {getattr(rp, name)}"
                for name in ("PROJ", "PG", "W", "R", "RG", "N_PRE", "H0")),
              f"#define BERTH_N_PARAMS {rp.N_PARAMS if rigid else jm.N_PARAMS}"]
    for name in ("Q1", "Q2", "Q3", "TH1", "TH2", "TH3", "U1", "U2", "U3", "W1", "W2", "W3"):
        lines.append(f"#define BERTH_Y_{name} {getattr(ext, name)}")
    lines += [f"#define BERTH_Y_S {jm.S}", f"#define BERTH_Y_SD {jm.SD}",
              f"#define BERTH_Y_SIGMA {jm.SIGMA}",
              f"#define BERTH_N_STATE {jm.N_STATE}", "#endif", ""]
    return "\n".join(lines)


def field_texts(name: str, size: int) -> list[tuple[str, str]]:
    """(unit, description) of each of the ``size`` entries of the extended layout's field
    ``name``: a declared parameter's, or its group's members' (:data:`EXTENDED`: "K_t" holds
    "K_t,x" ...), from :data:`berthcli.models.params.DECLARED`; else :data:`UNDECLARED`'s.
    Units in the FMU's notation: "N s/m" is written "N.s/m", dimensionless "1"."""
    members = ([name] if name in DECLARED
               else list(EXTENDED[name].members) if name in EXTENDED else [])
    if not members:
        return [UNDECLARED[name]] * size
    if len(members) != size:
        raise ValueError(f"layout field {name!r} has {size} entries, DECLARED {len(members)}")
    return [(DECLARED[m][0].replace(" ", ".") or "1", DECLARED[m][1]) for m in members]


def parameter_variables(p: np.ndarray) -> list[Variable]:
    """The exported entries of the parameter vector ``p`` (value reference = index)."""
    from berthcli.models import extended as ext
    from berthcli.models import jaws_layout as jm
    from berthcli.models.params import layout_offsets

    out = []
    offsets = layout_offsets(ext.LAYOUT)
    arm6 = p[ext.ARM6] > 0.5
    for name, size in ext.LAYOUT:
        if name in DERIVED or (name in ARM6_ONLY and not arm6):
            continue
        for i, (unit, text) in enumerate(field_texts(name, size)):
            label = (name if size == 1 else f"{name}_{'xyz'[i]}" if size == 3
                     else f"{name}[{i + 1}]" if size == 6 else f"{name}[{i // 6 + 1},{i % 6 + 1}]")
            vr = offsets[name] + i
            out.append(Variable(label, vr, "parameter", text, unit,
                                bound=parameter_bound(name, i, float(p[vr]))))
    jaw, rigid = layout_offsets(jm.JAW_FIELDS), p.size != jm.N_PARAMS  # rigid: no turn
    for clamp, base in zip(jm.CLAMPS, jm.JAW, strict=True):
        for name, size in jm.JAW_FIELDS:
            unit, text = JAW_TEXT[name]
            bound = POSE_LEVERS if rigid and name == "turn" else JAW_BOUNDS[name]
            for i in range(size):
                label = f"jaw_{clamp}.{name}" + (f"_{'xyz'[i]}" if size == 3 else
                                                  f"_{'yz'[i]}" if size == 2 else "")
                out.append(Variable(label, base + jaw[name] + i, "parameter",
                                    f"{clamp} jaw: {text}", unit, bound=bound))
    out.append(Variable("jaws.width", jm.WIDTH, "parameter", "the bar's width between the two "
                        "pads' contact points along x (the grasp couple's lever; 0: none)", "m",
                        bound=NON_NEGATIVE))
    out.append(Variable("jaws.torsion", jm.TORSION, "parameter", "the pads' torsional friction "
                        "coefficient: the grasp's torque about x is at most this times the "
                        "normal force (0: no limit)", "m", bound=NON_NEGATIVE))
    out.append(Variable("jaws.cone", jm.CONE, "parameter", "1: the grasp's couple within the "
                        "pads' friction cone, its slip kept; 0: the torsion alone limited", "1",
                        bound=NON_NEGATIVE))
    return [Variable(v.name, v.vr, v.causality, v.description, v.unit, float(p[v.vr]),
                     bound=v.bound) for v in out]


def variables(p: np.ndarray, x0: np.ndarray, origin: np.ndarray, step: float,
              substeps: int) -> list[Variable]:
    """Every variable of the FMU, in modelDescription order."""
    from berthcli.io.columns import FORCE_COLUMNS, POSITION_COLUMNS, VELOCITY_COLUMNS

    out = parameter_variables(p)
    out += [Variable(f"start.{n}", VR_X0 + i, "parameter", "initial state (berth's layout: "
                     "displacements from t0, small rotations, rates; jaw pads)",
                     start=float(x0[i]), bound=FREE) for i, n in enumerate(STATE_NAMES)]
    out += [Variable(f"origin.{n}", VR_ORIGIN + i, "parameter", "absolute position at t0",
                     "m", float(origin[i]), bound=FREE) for i, n in enumerate(POSITION_COLUMNS)]
    out.append(Variable("step", VR_STEP, "parameter", "communication step of the fixed-step "
                        "scheme (a fmi2DoStep of H runs n = ceil(H / step) equal steps of H / n)",
                        "s", float(step), bound=STEP_BOUNDS))
    out.append(Variable("substeps", VR_SUBSTEPS, "parameter", "RK4 substeps per step (a "
                        f"fmi2DoStep runs at most {MAX_WORK} substeps in all)",
                        start=int(substeps), kind="Integer", bound=substeps_bound()))
    out += [Variable(n, VR_IN + i, "input", "external force at the centre of mass, world axes",
                     "N", 0.0, bound=FREE) for i, n in enumerate(FORCE_INPUTS)]
    units = ["m"] * 9 + ["m/s"] * 9 + ["N", "N"]
    names = POSITION_COLUMNS + VELOCITY_COLUMNS + FORCE_COLUMNS
    out += [Variable(n, VR_OUT + i, "output", "as the canonical trace column (docs/formats.md)",
                     units[i]) for i, n in enumerate(names)]
    out.append(Variable("friction_mode", VR_MODE, "output", "clamp friction: 0 stick, 1 slip, "
                        "2 breakaway", kind="Integer"))
    return out


def _number(x: float | int) -> str:
    return str(x) if isinstance(x, int) else repr(float(x))


def work_text() -> str:
    """The work bound and the step settings' bounds in words (the model's description)."""
    return (f"fmi2DoStep(t, H) runs n = ceil(H / step) equal steps of `substeps` RK4 substeps, "
            f"at most {MAX_WORK} substeps per call (a longer H is refused with fmi2Error, "
            f"never truncated); step {STEP_BOUNDS.text}, substeps {substeps_bound().text}; "
            "fmi2SetReal refuses a value outside a variable's min and max, a non-finite one, "
            "or mu_d > mu_s")


def _bound_attributes(v: Variable) -> str:
    """The ``min`` and ``max`` of a settable variable's type element (none when unbounded)."""
    if v.bound is None:
        return ""
    attrs = ""
    if v.bound.min != -FLOAT_MAX:
        attrs += f' min="{_number(v.bound.min)}"'
    if v.bound.max != FLOAT_MAX:
        attrs += f' max="{_number(v.bound.max)}"'
    return attrs


def model_description(identifier: str, guid: str, description: str, vars_: list[Variable],
                      t0: float, t_end: float, step: float,
                      sources: tuple[str, ...] = C_SOURCES) -> str:
    """modelDescription.xml (FMI 2.0, co-simulation); ``sources``: the .c files it builds from."""
    units = sorted({v.unit for v in vars_ if v.unit})
    lines = ['<?xml version="1.0" encoding="UTF-8"?>',
             f'<fmiModelDescription fmiVersion="2.0" modelName={quoteattr(identifier)} '
             f'guid={quoteattr(guid)} description={quoteattr(description)} '
             'generationTool="berth export fmu" variableNamingConvention="flat" '
             f'numberOfEventIndicators="0">',
             f'  <CoSimulation modelIdentifier={quoteattr(identifier)} needsExecutionTool="false" '
             'canHandleVariableCommunicationStepSize="true" canInterpolateInputs="false" '
             'canBeInstantiatedOnlyOncePerProcess="false" canNotUseMemoryManagementFunctions='
             '"false" canGetAndSetFMUstate="false" canSerializeFMUstate="false" '
             'providesDirectionalDerivative="false">',
             '    <SourceFiles>',
             *(f'      <File name="{s}"/>' for s in sources),
             '    </SourceFiles>',
             '  </CoSimulation>',
             '  <UnitDefinitions>',
             *(f'    <Unit name={quoteattr(u)}/>' for u in units),
             '  </UnitDefinitions>',
             f'  <DefaultExperiment startTime="{_number(t0)}" stopTime="{_number(t_end)}" '
             f'stepSize="{_number(step)}"/>',
             '  <ModelVariables>']
    outputs = []
    for index, v in enumerate(vars_, start=1):
        if v.causality == "output":
            outputs.append(index)
        variability = ("fixed" if v.causality == "parameter" else
                       "discrete" if v.kind == "Integer" else "continuous")
        initial = ' initial="exact"' if v.causality == "parameter" else ""
        lines.append(f'    <ScalarVariable name={quoteattr(v.name)} valueReference="{v.vr}" '
                     f'description={quoteattr(v.described())} causality="{v.causality}" '
                     f'variability="{variability}"{initial}>')
        attrs = "" if v.start is None else f' start="{_number(v.start)}"'
        attrs += _bound_attributes(v)
        if v.unit:
            attrs += f" unit={quoteattr(v.unit)}"
        lines.append(f"      <{v.kind}{attrs}/>")
        lines.append("    </ScalarVariable>")
    lines += ['  </ModelVariables>', '  <ModelStructure>', '    <Outputs>',
              *(f'      <Unknown index="{i}"/>' for i in outputs), '    </Outputs>',
              '    <InitialUnknowns>', *(f'      <Unknown index="{i}"/>' for i in outputs),
              '    </InitialUnknowns>', '  </ModelStructure>', '</fmiModelDescription>', '']
    return "\n".join(lines)


def build_description(identifier: str, sources: tuple[str, ...] = C_SOURCES) -> str:
    """sources/buildDescription.xml: how a rig's toolchain rebuilds the binary."""
    files = "\n".join(f'      <SourceFile name="{s}"/>' for s in sources)
    return ('<?xml version="1.0" encoding="UTF-8"?>\n<fmiBuildDescription fmiVersion="3.0">\n'
            f'  <BuildConfiguration modelIdentifier={quoteattr(identifier)}>\n'
            '    <SourceFileSet language="C99">\n'
            f'{files}\n    </SourceFileSet>\n  </BuildConfiguration>\n'
            '</fmiBuildDescription>\n')


def _c_array(name: str, ctype: str, values) -> str:
    body = ",\n    ".join(", ".join(_number(v) for v in values[i:i + 4])
                          for i in range(0, len(values), 4))
    return f"static const {ctype} {name}[] = {{\n    {body}\n}};"


def _c_string(text: str) -> str:
    if not text.isascii() or any(c in text for c in '"\\\n'):
        raise ValueError(f"not a plain C string: {text!r}")
    return f'"{text}"'


def _c_bound(x: float) -> str:
    return "DBL_MAX" if x == FLOAT_MAX else "-DBL_MAX" if x == -FLOAT_MAX else _number(x)


def parameters_table(vars_: list[Variable], n_params: int) -> str:
    """BERTH_PARAMETERS: per entry of the parameter vector its variable's name and bound
    (a NULL name: no variable, a derived or unused entry)."""
    rows = ["{NULL, 0.0, 0.0, BERTH_ANY_VALUE, NULL}"] * n_params
    kinds = {ANY_VALUE: "BERTH_ANY_VALUE", SWITCH: "BERTH_SWITCH", SIGN: "BERTH_SIGN"}
    for v in vars_:
        if v.causality == "parameter" and v.kind == "Real" and v.vr < n_params:
            b = v.bound
            rows[v.vr] = (f"{{{_c_string(v.name)}, {_c_bound(b.min)}, {_c_bound(b.max)}, "
                          f"{kinds[b.values]}, {_c_string(b.text or 'any finite value')}}}")
    return "\n".join([
        "/* What fmi2SetReal accepts for each entry of the parameter vector (modelDescription",
        " * .xml's min and max): min <= value <= max, a finite number, and for BERTH_SWITCH 0 or",
        " * 1, for BERTH_SIGN -1 or +1. A NULL name: no variable (a derived or unused entry). */",
        "#define BERTH_ANY_VALUE 0", "#define BERTH_SWITCH 1", "#define BERTH_SIGN 2",
        "typedef struct {", "    const char *name;", "    double min, max;", "    int values;",
        "    const char *text;", "} BerthParameter;",
        "static const BerthParameter BERTH_PARAMETERS[BERTH_N_PARAMS] = {",
        *(f"    {row}," for row in rows), "};"])


def _c_names(name: str, names) -> str:
    return (f"static const char *const {name}[] = {{"
            + ", ".join(_c_string(n) for n in names) + "};")


def fmi_defines(identifier: str, guid: str, vrs: dict[str, int], step: float,
                substeps: int) -> list[str]:
    """The lines of berth_config.h the FMI layer (berth_fmu.c) reads of every FMU: identifier,
    GUID, the first value reference of each kind (``vrs``), the step settings and their bounds,
    and the work bound."""
    sub = substeps_bound()
    return [
        f'#define BERTH_MODEL_IDENTIFIER "{identifier}"', f'#define BERTH_GUID "{guid}"',
        *(f"#define BERTH_VR_{kind} {vr}" for kind, vr in vrs.items()),
        f"#define BERTH_STEP_START {_number(step)}",
        f"#define BERTH_SUBSTEPS_START {int(substeps)}",
        f"#define BERTH_STEP_MIN {_number(STEP_BOUNDS.min)}",
        f"#define BERTH_STEP_MAX {_number(STEP_BOUNDS.max)}",
        f"#define BERTH_SUBSTEPS_MIN {sub.min}", f"#define BERTH_SUBSTEPS_MAX {sub.max}",
        "/* the work bound: RK4 substeps per fmi2DoStep call */",
        f"#define BERTH_MAX_WORK {MAX_WORK}"]


def config_header(identifier: str, guid: str, p: np.ndarray, x0: np.ndarray,
                  origin: np.ndarray, step: float, substeps: int, vars_: list[Variable]) -> str:
    """berth_config.h: this FMU's identifier, GUID, value references, start values, variable
    names and what fmi2SetReal, fmi2SetInteger and fmi2DoStep accept."""
    from berthcli.io.columns import FORCE_COLUMNS, POSITION_COLUMNS, VELOCITY_COLUMNS

    return "\n".join([
        "/* Generated by berth export fmu: this FMU's start values and bounds. */",
        "#ifndef BERTH_CONFIG_H", "#define BERTH_CONFIG_H", "#include <float.h>", "",
        '#include "berth_layout.h"', '#include "berth_fmu_jaws.h"',
        *fmi_defines(identifier, guid, VALUE_REFERENCES, step, substeps),
        _c_array("BERTH_P_START", "double", [float(v) for v in p]),
        _c_array("BERTH_X0_START", "double", [float(v) for v in x0]),
        _c_array("BERTH_ORIGIN_START", "double", [float(v) for v in origin]),
        parameters_table(vars_, len(p)),
        _c_names("BERTH_START_NAMES", [f"start.{n}" for n in STATE_NAMES]),
        _c_names("BERTH_ORIGIN_NAMES", [f"origin.{n}" for n in POSITION_COLUMNS]),
        _c_names("BERTH_INPUT_NAMES", FORCE_INPUTS),
        _c_names("BERTH_OUTPUT_NAMES", POSITION_COLUMNS + VELOCITY_COLUMNS + FORCE_COLUMNS),
        "#endif", ""])


def compiler() -> str:
    """The system C compiler (cc, else gcc), or a one-line BerthError."""
    for name in ("cc", "gcc"):
        found = shutil.which(name)
        if found:
            return found
    raise BerthError("berth export fmu: no C compiler (cc or gcc) on PATH: install one (e.g. "
                     "apt-get install gcc)")


def compile_shared(sources: list[Path], include: list[Path], out: Path) -> None:
    """Build the shared library ``out`` from C ``sources``; a failed build is a
    ComputationError naming the compiler's first error line."""
    cmd = [compiler(), *CFLAGS, *(f"-I{d}" for d in include), *map(str, sources), "-o",
           str(out), "-lm"]
    done = subprocess.run(cmd, capture_output=True, text=True)
    if done.returncode != 0:
        first = next((line for line in done.stderr.splitlines() if "error" in line),
                     done.stderr.strip().splitlines()[0] if done.stderr.strip() else "")
        raise ComputationError(f"export fmu: the C build failed: {first}")


def build_and_pack(root: Path, identifier: str, sources: list[Path], out: Path) -> None:
    """Compile ``sources`` (in root/sources) into root's binaries/ and zip the folder (with its
    modelDescription.xml) into the FMU ``out``, written atomically: nothing on a failed build."""
    from berthcli.io.atomic import atomic_paths

    binary = root / "binaries" / PLATFORM / f"{identifier}.so"
    binary.parent.mkdir(parents=True)
    compile_shared(sources, [root / "sources"], binary)
    with atomic_paths(out, what="--out") as (target,):
        with zipfile.ZipFile(target, "w", zipfile.ZIP_DEFLATED) as zf:
            for path in sorted(root.rglob("*")):
                if path.is_file():
                    zf.write(path, path.relative_to(root).as_posix())


def write_sources(folder: Path, config: str | None = None,
                  pads: str = "compliant") -> list[Path]:
    """The C sources and headers (berth_fmi2.h among them) and the generated headers, the
    layout of the model with ``pads``, into ``folder``; returns the .c files."""
    folder.mkdir(parents=True, exist_ok=True)
    for name in C_SOURCES + C_HEADERS:
        shutil.copyfile(HERE / "src" / name, folder / name)
    (folder / "berth_layout.h").write_text(layout_header(pads))
    if config is not None:
        (folder / "berth_config.h").write_text(config)
    return [folder / name for name in C_SOURCES]


def check_start_values(vars_: list[Variable]) -> None:
    """Every start value within what the FMU accepts (its min and max; mu_d <= mu_s), else a
    one-line BerthError naming the variable: the FMU never declares a start it would refuse."""
    for v in vars_:
        if v.bound is not None and v.start is not None and not v.bound.admits(v.start):
            raise BerthError(f"export fmu: {v.name} = {v.start:g} is outside what the FMU "
                             f"accepts ({v.bound.text})")
    starts = {v.name: v.start for v in vars_}
    if starts["mu_d"] > starts["mu_s"]:
        raise BerthError(f"export fmu: mu_d = {starts['mu_d']:g} must be <= mu_s = "
                         f"{starts['mu_s']:g}")


@dataclass(frozen=True)
class ExportedFMU:
    """What :func:`export` wrote: the FMU and its model identifier, GUID and variables."""

    path: Path
    identifier: str
    guid: str
    variables: list[Variable]
    sources: dict[str, str] = field(default_factory=dict)  # parameter group -> where from
    warnings: list[str] = field(default_factory=list)  # the trace's physics checks (api)


def export(p: np.ndarray, x0: np.ndarray, origin: np.ndarray, model: str, t0: float,
           t_end: float, step: float, substeps: int, out: Path, description: str,
           pads: str = "compliant") -> ExportedFMU:
    """Build the FMU of the free-running model with parameter vector ``p`` (the layout of
    :mod:`berthcli.models.jaws`, or with ``pads`` = "rigid" of
    :mod:`berthcli.models.rigid_pads`), initial state ``x0``, absolute positions ``origin`` at
    t0, into ``out`` (written atomically)."""
    from berthcli.models import jaws as jm
    from berthcli.models import rigid_pads as rp

    size = rp.N_PARAMS if pads == "rigid" else jm.N_PARAMS
    if p.size != size:
        raise ValueError(f"export fmu: a parameter vector of {p.size} entries for {pads} pads "
                         f"({size} expected)")
    if p[jm.LOCK] > 0.5:
        raise BerthError("export fmu: the jaws are locked (a test switch); nothing to export")
    for what, values in (("parameter", p), ("initial state", x0), ("origin", origin)):
        if not np.isfinite(values).all():
            raise BerthError(f"export fmu: a {what} value is not finite")
    if not STEP_BOUNDS.admits(step):
        raise BerthError(f"--step: the FMU takes a step of {STEP_BOUNDS.text}, got {step:g}")
    identifier = f"berth_{model}" + ("_rigid_pads" if pads == "rigid" else "")
    vars_ = variables(p, x0, origin, step, substeps)
    check_start_values(vars_)
    description = f"{description}. {work_text()}"
    digest = hashlib.sha256(model_description(identifier, "", description, vars_, t0, t_end,
                                              step).encode())
    for name in C_SOURCES + C_HEADERS:
        digest.update((HERE / "src" / name).read_bytes())
    guid = "{" + str(uuid.UUID(bytes=digest.digest()[:16])) + "}"
    xml = model_description(identifier, guid, description, vars_, t0, t_end, step)
    config = config_header(identifier, guid, p, x0, origin, step, substeps, vars_)
    with tempfile.TemporaryDirectory(prefix="berth-fmu-") as tmp:
        root = Path(tmp)
        sources = write_sources(root / "sources", config, pads)
        (root / "sources" / "buildDescription.xml").write_text(build_description(identifier))
        (root / "modelDescription.xml").write_text(xml)
        build_and_pack(root, identifier, sources, Path(out))
    return ExportedFMU(Path(out), identifier, guid, vars_)
