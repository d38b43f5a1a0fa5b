"""berth export fmu: the FMU passes fmpy's validation, reproduces `berth simulate --solver
fixed`, rebuilds from its own sources, takes external forces; bad options are one line. A
hostile master (fmpy's low-level FMU2Slave) gets fmi2Error and a logged message for a step
the FMU cannot take, a value outside a variable's declared bounds, a call the FMI 2.0 state
machine does not allow, and two instances at once never share a value."""

from __future__ import annotations

import math
import shutil
import zipfile
from pathlib import Path

import numpy as np
import pytest

from berthcli import api
from berthcli.io.columns import FORCE_COLUMNS, POSITION_COLUMNS, VELOCITY_COLUMNS
from tests.conftest import assert_user_error, rebuilt_from_every_source, rigid_pads_scenario

fmpy = pytest.importorskip("fmpy")
from fmpy.validation import validate_fmu  # noqa: E402
from fmu_master import Slave, rebuilt_by_fmpy  # noqa: E402

ROOT = Path(__file__).resolve().parents[2]
LONG = sorted((ROOT / "reference_data").glob("mb_*_long.csv"))
CASES = [(m, t) for m in ("paper", "extended") for t in LONG]
OUTPUTS = list(POSITION_COLUMNS + VELOCITY_COLUMNS + FORCE_COLUMNS) + ["friction_mode"]


@pytest.fixture(scope="session")
def fmus(free_params, tmp_path_factory):
    """Every bundled case with both models: the exported FMU and `simulate --solver fixed`."""
    folder = tmp_path_factory.mktemp("fmus")
    built = {}
    for model, trace in CASES:
        out = folder / f"{model}_{trace.stem}.fmu"
        api.export_fmu(out, params=free_params[model], trace=trace, model=model)
        sim = api.simulate(trace=trace, params=free_params[model], model=model,
                           penetration="model", solver="fixed")
        built[(model, trace.stem)] = (out, sim.trace)
    return built


def run(fmu: Path):
    return fmpy.simulate_fmu(str(fmu), output_interval=1e-3, output=OUTPUTS)


def total_momentum(fmu: Path, result) -> np.ndarray:
    """Total linear momentum along an FMU's run, with the masses from its own parameters (the
    ee velocity output is its whole centre of mass's, jaws included)."""
    starts = fmpy.util.get_start_values(str(fmu))
    m = [float(starts[k]) for k in ("m1", "m2", "m3")]
    return sum(mi * np.column_stack([result[f"{b}_v{a}"] for a in "xyz"])
               for mi, b in zip(m, ("chaser", "target", "ee"), strict=True))


def at_communication_points(trace, times):
    idx = np.rint((np.asarray(times) - trace.t[0]) / (trace.t[1] - trace.t[0])).astype(int)
    assert np.abs(trace.t[idx] - times).max() < 1e-12
    return idx


def test_fmpy_finds_no_problems(fmus):
    for fmu, _ in fmus.values():
        assert validate_fmu(str(fmu)) == []


@pytest.mark.parametrize(("model", "trace"), CASES, ids=[f"{m}-{t.stem}" for m, t in CASES])
def test_the_fmu_reproduces_simulate_fixed(fmus, model, trace):
    fmu, sim = fmus[(model, trace.stem)]
    result = run(fmu)
    assert result["time"][0] == pytest.approx(sim.t[0]) and len(result) == 501
    idx = at_communication_points(sim, result["time"])
    for c in POSITION_COLUMNS:
        assert np.abs(result[c] - sim.data[c][idx]).max() <= 1e-9, c
    for c in VELOCITY_COLUMNS:
        assert np.abs(result[c] - sim.data[c][idx]).max() <= 1e-9, c
    for c in FORCE_COLUMNS:
        assert np.abs(result[c] - sim.data[c][idx]).max() <= 1e-6 * sim.data[c].max(), c
    assert set(np.unique(result["friction_mode"])) <= {0, 1, 2}


RIGID_TRACE = ROOT / "reference_data/mb_1mms_long.csv"


@pytest.fixture(scope="session")
def rigid_fmu(tmp_path_factory):
    """The stand-in with rigid pads ([contact] pads = "rigid", the shipped free-running
    calibration) on one trace: its FMU and `simulate --solver fixed`."""
    folder = tmp_path_factory.mktemp("rigid_fmu")
    scenario = rigid_pads_scenario(folder / "rigid.toml")
    params = ROOT / "configs/calibrated_free_joint.toml"
    out = folder / "rigid.fmu"
    exported = api.export_fmu(out, params=params, trace=RIGID_TRACE, scenario=scenario)
    sim = api.simulate(trace=RIGID_TRACE, scenario=scenario, params=params,
                       penetration="model", solver="fixed")
    return out, exported, sim.trace


def test_the_rigid_pads_fmu_reproduces_simulate_fixed(rigid_fmu):
    """The C model's rigid pads (the constraints' matrices computed by the FMU from its
    parameters and start values): fmpy finds no problems, and every output at the
    communication points is `simulate --solver fixed`'s, the pads' normal forces (the
    constraints' multipliers) among them."""
    fmu, exported, sim = rigid_fmu
    assert exported.identifier == "berth_extended_rigid_pads"
    assert validate_fmu(str(fmu)) == []
    result = run(fmu)
    assert result["time"][0] == pytest.approx(sim.t[0]) and len(result) == 501
    idx = at_communication_points(sim, result["time"])
    # measured 1.1e-15 m, 6.2e-15 m/s and 2.3e-12 N (of 150 N)
    for c in POSITION_COLUMNS + VELOCITY_COLUMNS:
        assert np.abs(result[c] - sim.data[c][idx]).max() <= 1e-12, c
    for c in FORCE_COLUMNS:
        assert np.abs(result[c] - sim.data[c][idx]).max() <= 1e-9 * sim.data[c].max(), c
    assert set(np.unique(result["friction_mode"])) <= {0, 1, 2}


def test_an_external_force_on_the_target_acts_through_the_rigid_pads(rigid_fmu):
    """Inputs F_target_*: the force enters the constrained dynamics (the pads carry it to the
    end-effector), and total linear momentum grows by its impulse F t."""
    fmu, _, _ = rigid_fmu
    force = np.array([-4.0, 2.5, 1.0])
    names = [("time", np.float64)] + [(f"F_target_{a}", np.float64) for a in "xyz"]
    signals = np.array([(6.0, *force)], dtype=names)
    t0 = float(fmpy.read_model_description(str(fmu)).defaultExperiment.startTime)
    result = fmpy.simulate_fmu(str(fmu), output_interval=1e-3, input=signals,
                               stop_time=t0 + 0.1, output=OUTPUTS)
    free = fmpy.simulate_fmu(str(fmu), output_interval=1e-3, stop_time=t0 + 0.1,
                             output=OUTPUTS)
    momentum = total_momentum(fmu, result)
    elapsed = (result["time"] - result["time"][0])[:, None]
    np.testing.assert_allclose(momentum - momentum[0], elapsed * force, atol=1e-9)
    # the pads carry the end-effector's share of the push along x: their multipliers change
    # from the first communication point on (measured 1.3e-3 N there, 1.2e-2 N at 0.1 s)
    change = np.abs(result["fn_sx"] - free["fn_sx"])
    assert change[0] > 1e-3 and change.max() > 1e-2


def test_only_the_compliant_pads_fmu_takes_turned_friction_levers(rigid_fmu, slave, tmp_path):
    """The rigid pads' constraints are constant matrices at the grasp pose's levers (their
    model refuses a turn, rigid_pads.rigid_vector): their FMU refuses jaw_*.turn_* but 0; the
    compliant pads' FMU takes one."""
    with zipfile.ZipFile(rigid_fmu[0]) as zf:
        zf.extractall(tmp_path)
    rigid = Slave(tmp_path, fmpy.read_model_description(str(rigid_fmu[0])))
    for name in ("jaw_sx.turn_y", "jaw_dx.turn_z"):
        rigid.refused("setReal", [rigid.vr[name]], [-12.5], naming=(name, "pose"))
        assert rigid.call("setReal", [rigid.vr[name]], [0.0]) == 0
    rigid.close()
    assert slave.call("setReal", [slave.vr["jaw_sx.turn_y"]], [-12.5]) == 0
    assert slave.real("jaw_sx.turn_y") == -12.5


def test_the_fmu_rebuilt_from_its_sources_gives_the_same_numbers(fmus, tmp_path):
    """Binaries removed, rebuilt by fmpy from sources/ (buildDescription.xml) with cmake."""
    pytest.importorskip("fmpy.build")
    if shutil.which("cmake") is None:
        pytest.skip("fmpy rebuilds with cmake")
    fmu, sim = fmus[("extended", LONG[0].stem)]
    rebuilt = rebuilt_by_fmpy(fmu, tmp_path)
    assert (tmp_path / "unzipped/binaries/linux64/berth_extended.so").is_file()
    a, b = run(fmu), run(rebuilt)
    idx = at_communication_points(sim, b["time"])
    for c in POSITION_COLUMNS:
        assert np.abs(a[c] - b[c]).max() <= 1e-12, c
        assert np.abs(b[c] - sim.data[c][idx]).max() <= 1e-9, c


def test_every_c_file_of_its_sources_builds_together_into_the_same_fmu(fmus, tmp_path):
    """cc over all of sources/*.c (a rig's toolchain; no symbol twice, none missing) gives the
    shipped binary's numbers bit for bit, and those .c files are modelDescription's SourceFiles."""
    fmu, _ = fmus[("extended", LONG[0].stem)]
    rebuilt, compiled, declared = rebuilt_from_every_source(fmu, tmp_path)
    assert compiled == declared == ["berth_fmu.c", "berth_fmu_jaws.c", "berth_model.c"]
    a, b = run(fmu), run(rebuilt)
    for c in OUTPUTS:
        np.testing.assert_array_equal(a[c], b[c], err_msg=c)


def test_an_external_force_on_the_chaser_changes_the_total_momentum_by_its_impulse(fmus):
    """Inputs F_chaser_*: total linear momentum grows by F t (the masses from the FMU's own
    parameters; the ee velocity output is its whole centre of mass's, jaws included)."""
    fmu, _ = fmus[("extended", LONG[0].stem)]
    force = np.array([3.0, -2.0, 1.5])
    signals = np.array([(6.0, *force)], dtype=[("time", np.float64), ("F_chaser_x", np.float64),
                                                ("F_chaser_y", np.float64),
                                                ("F_chaser_z", np.float64)])
    result = fmpy.simulate_fmu(str(fmu), output_interval=1e-3, input=signals,
                               stop_time=float(fmpy.read_model_description(str(fmu))
                               .defaultExperiment.startTime) + 0.1, output=OUTPUTS)
    momentum = total_momentum(fmu, result)
    elapsed = (result["time"] - result["time"][0])[:, None]
    np.testing.assert_allclose(momentum - momentum[0], elapsed * force, atol=1e-9)
    assert np.abs(momentum[-1] - momentum[0]).max() > 0.1  # the input did act


def test_bad_options_are_one_line_and_write_nothing(run_cli, free_params, tmp_path):
    out = tmp_path / "x.fmu"
    base = ("export", "fmu", "--params", free_params["extended"], "--trace", LONG[0])
    cases = [
        ((*base, "--out", tmp_path / "x.zip"), ("--out", ".fmu")),
        ((*base, "--out", out, "--step", "0"), ("--step", "> 0")),
        ((*base, "--out", out, "--step", "10"), ("--step", "1e-06 to 1 s")),
        ((*base, "--out", out, "--substeps", "0"), ("--substeps",)),
        ((*base, "--out", out, "--model", "nonsense"), ("--model",)),
        (("export", "fmu", "--params", ROOT / "configs/calibrated_extended_joint.toml",
          "--out", out), ("penetration = 'trace'",)),
        (("export", "fmu", "--params", ROOT / "configs/calibrated_free_links.toml",
          "--scenario", ROOT / "configs/free_running_links.toml", "--out", out),
         ("free_running_links.toml: [geometry] links = true: the FMU's C model is the stand-in "
          "with the links lumped",)),
    ]
    for args, fragments in cases:
        assert_user_error(run_cli(*args), *fragments)
        assert not out.exists() and not (tmp_path / "x.zip").exists()


def test_without_a_c_compiler_the_export_is_refused_in_one_line(run_cli, free_params, tmp_path,
                                                               monkeypatch):
    from berthcli.fmu import export

    monkeypatch.setattr(export.shutil, "which", lambda name: None)
    out = tmp_path / "x.fmu"
    result = run_cli("export", "fmu", "--params", free_params["paper"], "--out", out)
    assert_user_error(result, "no C compiler")
    assert not out.exists()


@pytest.fixture(scope="session")
def unzipped(fmus, tmp_path_factory):
    """The extended model's FMU of the first bundled trace, extracted, and its description."""
    fmu, _ = fmus[("extended", LONG[0].stem)]
    folder = tmp_path_factory.mktemp("hostile")
    with zipfile.ZipFile(fmu) as zf:
        zf.extractall(folder)
    return folder, fmpy.read_model_description(str(fmu))


@pytest.fixture
def slave(unzipped):
    s = Slave(*unzipped)
    yield s
    s.close()


def test_a_step_beyond_the_work_bound_is_refused_not_skipped(unzipped):
    """The campaign's fmi2DoStep(0, 2.5e5) at 1 ms and 10 substeps ran zero substeps and said
    fmi2OK (the int count overflowed); 1e4 substeps over 3e5 s never returned. Now: at most 1e6
    substeps per call (modelDescription.xml says so), a longer step refused with nothing done."""
    md = unzipped[1]
    assert "at most 1000000 substeps per call" in md.description
    s = Slave(*unzipped).start()
    before = s.values()
    for h in (2.5e5, 1e300, 100.001):
        s.refused("doStep", s.t0, h, naming=("fmi2DoStep", "at most 1000000", "nothing done"))
        assert s.values() == before
    s.fmu.doStep(s.t0, 1e-3)
    assert s.values() != before  # the instance steps on
    s.close()
    s = Slave(*unzipped)
    s.fmu.setInteger([s.vr["substeps"]], [10_000])
    s.start()
    before = s.values()
    s.refused("doStep", s.t0, 3e5, naming=("3e+12 RK4 substeps",))
    s.refused("doStep", s.t0, 0.101, naming=("1.01e+06 RK4 substeps",))
    assert s.values() == before
    s.fmu.doStep(s.t0, 0.1)  # 100 steps of 10 000 substeps: the bound itself, taken
    assert s.values() != before
    s.close()


def test_zero_negative_and_non_finite_step_sizes_are_refused_and_change_nothing(slave):
    """FMI 2.0, section 4.2.2: communicationStepSize must be > 0 (a zero step is no no-op);
    before, an infinite step ran (int)ceil(inf) substeps and failed the instance."""
    slave.start()
    before = slave.values()
    for h, why in ((math.inf, "is infinite"), (0.0, "is zero"), (-0.0, "is zero"),
                   (-1e-3, "is negative"), (-math.inf, "is infinite"), (math.nan, "NaN")):
        slave.refused("doStep", slave.t0, h, naming=("step size", why, "nothing done"))
        assert slave.values() == before
    slave.refused("doStep", math.nan, 1e-3, naming=("communication point",))
    slave.fmu.doStep(slave.t0, 1e-3)
    assert slave.values() != before


def test_calls_the_state_machine_does_not_allow_are_refused_with_a_message(slave):
    """FMI 2.0, section 4.2.4: after fmi2Terminate only getting values, fmi2Reset and
    fmi2FreeInstance; before, a step after fmi2Terminate failed without a word and an input
    was still set."""
    slave.refused("doStep", slave.t0, 1e-3, naming=("fmi2DoStep", "instantiated"))
    slave.start()
    slave.fmu.doStep(slave.t0, 1e-3)
    final = slave.values()
    slave.fmu.terminate()
    f_in, m1, sub = slave.vr["F_chaser_x"], slave.vr["m1"], slave.vr["substeps"]
    for function, args in (("doStep", (slave.t0 + 1e-3, 1e-3)), ("setReal", ([f_in], [1.0])),
                           ("setReal", ([m1], [1000.0])), ("setInteger", ([sub], [20])),
                           ("setupExperiment", ()), ("enterInitializationMode", ()),
                           ("exitInitializationMode", ()), ("terminate", ())):
        slave.refused(function, *args, naming=("terminated", "section 4.2.4"))
    assert slave.values() == final  # getting values after fmi2Terminate is allowed
    assert slave.real("F_chaser_x") == 0.0 and slave.real("m1") == 1500.0
    slave.fmu.reset()
    slave.start().fmu.doStep(slave.t0, 1e-3)
    assert slave.values() == final  # a reset instance runs as a new one


def test_calls_after_free_instance_are_refused_while_the_memory_is_kept(unzipped):
    """A master whose freeMemory keeps the block (the FMU now allocates with the master's
    functions, FMI 2.0 section 2.1.5) calls on after fmi2FreeInstance: each call is refused
    with a message, none steps a dead instance."""
    s = Slave(*unzipped, keep_memory=True).start()
    component = s.fmu.component
    s.fmu.fmi2FreeInstance(component)
    assert len(s.kept) == 1
    for function, args in (("fmi2DoStep", (component, s.t0, 1e-3, 1)),
                           ("fmi2Reset", (component,)), ("fmi2Terminate", (component,))):
        s.refused(function, *args, naming=(function, "freed"))
    before = len(s.messages)
    s.fmu.fmi2FreeInstance(component)  # twice: refused, the block not handed back again
    assert len(s.kept) == 1 and "freed" in s.messages[before]
    s.fmu.freeLibrary()
    fmpy.free(s.kept[0])


REFUSED = [  # (variable, value, fragments of the message)
    ("m1", -1.0, ("m1", "> 0")), ("I2_y", 0.0, ("I2_y", "> 0")), ("k_sx", math.nan, ("NaN",)),
    ("k_dx", 0.0, ("k_dx", "preload / k")), ("c_dx", -1.0, ("c_dx", ">= 0")),
    ("jaw_dx.lever", -0.08, ("jaw_dx.lever",)), ("jaw_sx.mass", 0.0, ("jaw_sx.mass",)),
    ("jaw_sx.preload", -150.0, (">= 0",)), ("jaw_sx.closing", 0.0, ("-1 or +1",)),
    ("eps_v", 0.0, ("eps_v",)), ("mu_d", 0.9, ("mu_d", "mu_s")),
    ("slip_xyz", 0.5, ("0 or 1",)), ("arm6", 0.0, ("arm6", "must stay 1")),
    ("K_scale[1]", -1.0, (">= 0",)), ("K0[1,1]", -1.0, (">= 0",)),
    ("start.u1_x", math.inf, ("start.u1_x", "infinite")), ("origin.ee_x", math.nan, ("NaN",)),
    ("F_chaser_x", math.nan, ("F_chaser_x", "NaN")), ("step", 0.0, ("step", "1e-06 to 1 s")),
    ("step", 10.0, ("1e-06 to 1 s",)), ("step", 1e-300, ("1e-06 to 1 s",)),
    ("chaser_x", 1.0, ("output",)),
]


def test_set_real_refuses_what_the_model_cannot_take_and_keeps_the_value(slave):
    """Before, fmi2SetReal took a negative mass or a NaN stiffness with fmi2OK."""
    for name, value, fragments in REFUSED:
        before = slave.real(name)
        slave.refused("setReal", [slave.vr[name]], [value], naming=(*fragments, "nothing set"))
        assert slave.real(name) == before, name
    m1, m2 = slave.vr["m1"], slave.vr["m2"]
    slave.refused("setReal", [m2, m1], [600.0, -1.0], naming=("m1",))
    assert slave.real("m2") == 500.0  # all or nothing
    mu = [slave.vr["mu_s"], slave.vr["mu_d"]]
    slave.refused("setReal", mu[:1], [0.2], naming=("mu_d", "mu_s"))  # 0.3 > 0.2
    slave.fmu.setReal(mu, [0.2, 0.1])  # lowered together: accepted
    assert (slave.real("mu_s"), slave.real("mu_d")) == (0.2, 0.1)
    slave.start()
    slave.fmu.setReal([slave.vr["F_chaser_x"]], [5.0])  # an input while stepping: fine
    slave.refused("setReal", [m1], [1000.0], naming=("m1", "fmi2ExitInitializationMode"))


def test_set_integer_refuses_substeps_outside_1_to_10000(slave):
    """The campaign's 3e8 or 2^31 - 1 substeps were accepted and never returned."""
    sub = slave.vr["substeps"]
    for value in (300_000_000, 2**31 - 1, 10_001, 0, -5, -(2**31)):
        slave.refused("setInteger", [sub], [value], naming=("substeps", "1 to 10000"))
        assert slave.fmu.getInteger([sub]) == [10]
    slave.refused("setInteger", [slave.vr["friction_mode"]], [1], naming=("output",))
    slave.fmu.setInteger([sub], [10_000])
    assert slave.fmu.getInteger([sub]) == [10_000]


def test_the_declared_bounds_are_the_ones_fmi2SetReal_enforces(unzipped):
    """Every min and max of modelDescription.xml: the bound itself accepted, the next double
    beyond it refused; the physical ones declared (masses, inertias, levers, stiffnesses of the
    clamps, eps_v > 0; dampings, friction >= 0)."""
    s = Slave(*unzipped)
    bounds = {v.name: (v.min, v.max) for v in unzipped[1].modelVariables
              if v.causality == "parameter"}
    for name in ("m1", "m2", "m3", "I1_x", "I3_z", "k_sx", "k_dx", "eps_v", "jaw_sx.lever",
                 "jaw_dx.mass"):
        assert float(bounds[name][0]) > 0.0, name
    for name in ("c_sx", "c_dx", "mu_s", "mu_d", "jaw_sx.damping", "jaw_sx.inertia",
                 "C_scale[4]"):
        assert float(bounds[name][0]) == 0.0, name
    assert bounds["step"] == ("1e-06", "1.0") and bounds["substeps"] == ("1", "10000")
    checked = 0
    for name, (low, high) in bounds.items():
        if name == "substeps":
            continue
        for edge, beyond in ((low, -math.inf), (high, math.inf)):
            if edge is None:
                continue
            edge = float(edge)
            s.refused("setReal", [s.vr[name]], [float(np.nextafter(edge, beyond))],
                      naming=(name,))
            # mu_s at its min 0 takes mu_d (0.3, <= mu_s) down with it, in the same call
            also = ([s.vr["mu_d"]], [0.0]) if name == "mu_s" else ([], [])
            assert s.call("setReal", [s.vr[name], *also[0]], [edge, *also[1]]) == 0, name
            assert s.real(name) == edge
            s.fmu.reset()
            checked += 1
    assert checked > 90  # every physical bound, both ends of the closed ranges
    s.close()


def test_two_instances_at_once_give_the_numbers_each_gives_alone(unzipped):
    """No static or global state: two instances with different parameters and inputs, stepped
    in turn, each give bit for bit what it gives alone."""
    settings = ({"m1": 3000.0, "k_sx": 2e7, "F_chaser_x": 5.0}, {"F_target_y": -2.0})

    def run_alone(reals):
        s = Slave(*unzipped).start(reals)
        rows = []
        for k in range(100):
            s.fmu.doStep(s.t0 + k * 1e-3, 1e-3)
            rows.append(s.values())
        s.close()
        return rows

    a, b = (Slave(*unzipped).start(r) for r in settings)
    together = ([], [])
    for k in range(100):
        for s, rows in zip((a, b), together, strict=True):
            s.fmu.doStep(s.t0 + k * 1e-3, 1e-3)
            rows.append(s.values())
    a.close()
    b.close()
    assert together[0] != together[1]  # they do differ
    assert together[0] == run_alone(settings[0])
    assert together[1] == run_alone(settings[1])
