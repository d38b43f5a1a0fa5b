"""berth export fmu --scenario configs/coop.toml: the cooperative FMU (the composed LPM, every
grasp free-running, in C) passes fmpy's validation, names its variables per body and grasp,
reproduces the composition's fixed-step run (its tunables too), takes external forces on the
rigid bodies, refuses what the model cannot take; bad options are one line. The FMU is built
once for the module."""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from berthcli import api
from berthcli.fit import coop
from berthcli.integrate import fixed
from berthcli.io.coop_model import load_coop_model
from berthcli.io.traces import read_trace
from tests.conftest import assert_user_error, rebuilt_from_every_source

fmpy = pytest.importorskip("fmpy")
from fmpy.validation import validate_fmu  # noqa: E402
from fmu_master import Slave, rebuilt_by_fmpy  # noqa: E402

ROOT = Path(__file__).resolve().parents[2]
SCENARIO = ROOT / "configs/coop.toml"
SPAN = 0.5  # s: the window the FMU and the fixed-step run are compared on


@pytest.fixture(scope="module")
def coop_fmu(tmp_path_factory):
    """(the exported FMU, the free-running model, its case over SPAN, its assembly)."""
    out = tmp_path_factory.mktemp("coop_fmu") / "coop.fmu"
    api.export_fmu_coop(out, SCENARIO)
    model = load_coop_model(SCENARIO).free_running()
    case = coop.case_of(model, read_trace(model.trace), SPAN)
    return out, model, case, coop.assembly_of(model, case.captures)


def simulate(fmu: Path, **kwargs):
    return fmpy.simulate_fmu(str(fmu), output_interval=1e-3, stop_time=SPAN, **kwargs)


def python_run(model, case, a=None):
    """The composition's fixed-step scheme (integrate.fixed over the bundle) in 1 ms steps of
    10 substeps, as a rig (and fmpy) steps it: (channels (n, 6B), states, mode codes)."""
    a = a or coop.assembly_of(model, case.captures)
    bundle, p, *_ = coop.compiled_inputs(a, case)
    scheme = fixed.scheme(bundle)
    p, aux = scheme.prepared(p, case.y0)
    y, k1, work = case.y0.copy(), np.empty(case.y0.size), np.empty((4, case.y0.size))
    modes = [scheme.start(y, p, aux, k1)]
    states = [y.copy()]
    for k in range(int(round(SPAN / 1e-3))):
        modes.append(scheme.advance(y, k1, p, aux, modes[-1], k * 1e-3, 1e-3, 10, work))
        states.append(y.copy())
    states = np.array(states)
    return a.channels(states), states, np.array(modes)


def test_fmpy_finds_no_problems(coop_fmu):
    assert validate_fmu(str(coop_fmu[0])) == []


def test_inputs_outputs_and_parameters_per_body_and_grasp(coop_fmu):
    fmu, model, case, a = coop_fmu
    md = fmpy.read_model_description(str(fmu))
    by = {c: [v.name for v in md.modelVariables if v.causality == c]
          for c in ("input", "output", "parameter")}
    rigid = ("servicer_a", "servicer_b", "target")  # not the end-effectors
    assert by["input"] == [f"F_{b}_{x}" for b in rigid for x in "xyz"]
    bodies = [b.name for b in a.bodies]
    columns = ([f"{b}_{x}" for b in bodies for x in "xyz"]
               + [f"{b}_v{x}" for b in bodies for x in "xyz"]
               + [f"{k}_{g}_{c}" for g in "ab" for k in ("fn", "pen", "pen_rate")
                  for c in ("sx", "dx")])
    assert by["output"] == columns + ["friction_mode_a", "friction_mode_b"]
    for name in ("arm_a.K_scale_x", "arm_b.C_scale_rz", "grasp_a.K_g_z", "grasp_b.c_dx",
                 "grasp_a.mu_d", "grasp_b.preload", "start.u_target_x", "origin.ee_b_z"):
        assert name in by["parameter"], name
    assert "re-exporting" in md.description
    starts = fmpy.util.get_start_values(str(fmu))
    assert float(starts["arm_a.K_scale_x"]) == model.servicers[0].values["K_scale"][0]
    assert float(starts["grasp_b.preload"]) == model.servicers[1].preload


def test_the_fmu_reproduces_simulate_fixed_column_by_column(coop_fmu, run_cli, tmp_path):
    """`berth simulate --scenario configs/coop.toml --solver fixed` over 0.5 s, at the FMU's
    1 ms communication points: every column to rounding (measured: positions 4.4e-16 m,
    velocities 2.3e-17 m/s, clamp forces 4.2e-12 N, penetrations 1.4e-19 m, their rates
    1.2e-15 m/s)."""
    fmu = coop_fmu[0]
    out = tmp_path / "fixed.csv"
    res = run_cli("simulate", "--scenario", SCENARIO, "--solver", "fixed", "--t-end", SPAN,
                  "--out", out)
    assert res.code == 0, res.err
    sim = read_trace(out)
    result = simulate(fmu)
    idx = np.rint((result["time"] - sim.t[0]) / (sim.t[1] - sim.t[0])).astype(int)
    assert np.abs(sim.t[idx] - result["time"]).max() < 1e-12
    columns = [c for c in sim.data if c != "t"]
    assert sorted(columns) == sorted(n for n in result.dtype.names
                                     if n != "time" and not n.startswith("friction_mode"))
    tolerance = {"fn": 1e-9, "pen": 1e-15, "pen_rate": 1e-12}
    for c in columns:
        kind = "pen_rate" if c.startswith("pen_rate") else c.split("_")[0]
        limit = tolerance.get(kind, 1e-12)  # positions (m) and velocities (m/s)
        assert np.abs(result[c] - sim.data[c][idx]).max() <= limit, c


def test_the_fmu_switches_as_the_fixed_step_scheme(coop_fmu):
    """Each grasp's friction mode at every communication point is the scheme's (both slip at
    first, then stick), and the states behind the outputs are the scheme's."""
    fmu, model, case, a = coop_fmu
    result = simulate(fmu)
    want, y, modes = python_run(model, case)
    np.testing.assert_array_equal(result["friction_mode_a"] + 3 * result["friction_mode_b"],
                                  modes)
    assert len(set(modes)) > 1  # the grasps do switch
    i = list(case.bodies).index("target")
    x0 = read_trace(model.trace).body_positions("target")[0]
    assert np.abs(result["target_y"] - (x0[1] + want[:, 3 * i + 1])).max() <= 1e-12


def test_tunables_reach_the_model(coop_fmu):
    """An arm's stiffness scale and a grasp's preload set as FMU parameters give the run of the
    scenario with those values (from the same start state)."""
    fmu, model, case, a = coop_fmu
    s_a, s_b = model.servicers
    scales = (2.0, *s_a.values["K_scale"][1:])
    changed = replace(model, servicers=(
        replace(s_a, values={**s_a.values, "K_scale": scales}), replace(s_b, preload=120.0)))
    result = simulate(fmu, start_values={"arm_a.K_scale_x": 2.0, "grasp_b.preload": 120.0})
    want = python_run(changed, case)[0]
    before = simulate(fmu)
    i = list(case.bodies).index("ee_a")
    x0 = read_trace(model.trace).body_positions("ee_a")[0]
    assert np.abs(result["ee_a_x"] - (x0[0] + want[:, 3 * i])).max() <= 1e-12
    assert np.abs(result["ee_a_x"] - before["ee_a_x"]).max() > 1e-7  # the change does act
    assert np.abs(result["fn_b_sx"] - before["fn_b_sx"]).max() > 1.0


def momentum(model, result) -> np.ndarray:
    """Total linear momentum from the outputs: the servicers', the target's and each whole
    end-effector's (links and jaws included) mass times its recorded velocity."""
    masses = {"target": model.target_mass}
    for s in model.servicers:
        masses[f"servicer_{s.name}"], masses[f"ee_{s.name}"] = s.mass, s.ee_mass
    return sum(m * np.column_stack([result[f"{b}_v{x}"] for x in "xyz"])
               for b, m in masses.items())


def test_an_external_force_on_the_target_changes_the_total_momentum_by_its_impulse(coop_fmu):
    fmu, model, case, a = coop_fmu
    force = np.array([20.0, -10.0, 5.0])
    signals = np.array([(1.0, *force)], dtype=[("time", np.float64)]
                       + [(f"F_target_{x}", np.float64) for x in "xyz"])
    pushed, free = simulate(fmu, input=signals), simulate(fmu)
    elapsed = (pushed["time"] - pushed["time"][0])[:, None]
    p_pushed, p_free = momentum(model, pushed), momentum(model, free)
    np.testing.assert_allclose(p_free - p_free[0], 0.0, atol=1e-9)
    np.testing.assert_allclose(p_pushed - p_pushed[0], elapsed * force, atol=1e-9)
    assert np.abs(pushed["target_x"] - free["target_x"]).max() > 1e-4  # 20 N over 0.5 s


def unzipped_coop(fmu, folder):
    import zipfile

    with zipfile.ZipFile(fmu) as zf:
        zf.extractall(folder)
    return folder, fmpy.read_model_description(str(fmu))


def test_set_real_refuses_what_the_model_cannot_take(coop_fmu, tmp_path):
    """A negative scale, a grasp's mu_d above its mu_s, a NaN input, a zero clamp stiffness:
    fmi2Error with one message naming the variable, nothing set."""
    slave = Slave(*unzipped_coop(coop_fmu[0], tmp_path / "unzipped"))
    try:
        for name, value in (("arm_a.K_scale_y", -1.0), ("grasp_b.mu_d", 0.9),
                            ("F_target_x", float("nan")), ("grasp_a.k_sx", 0.0)):
            before = slave.real(name)
            slave.refused("setReal", [slave.vr[name]], [value], naming=(name, "nothing set"))
            assert slave.real(name) == before
        assert slave.call("setReal", [slave.vr["grasp_b.mu_s"], slave.vr["grasp_b.mu_d"]],
                          [0.2, 0.1]) == 0  # together: fine
        assert slave.real("grasp_b.mu_d") == 0.1
    finally:
        slave.close()


def test_bad_options_are_one_line_and_write_nothing(run_cli, tmp_path):
    out = tmp_path / "x.fmu"
    base = ("export", "fmu", "--scenario", SCENARIO)
    cases = [
        ((*base, "--out", out, "--params", ROOT / "configs/calibrated_coop.toml"),
         ("--params: not for a cooperative scenario",)),
        ((*base, "--out", out, "--model", "extended"), ("--model: not for a cooperative",)),
        ((*base, "--out", tmp_path / "x.zip"), ("--out", ".fmu")),
        ((*base, "--out", out, "--step", "10"), ("--step", "1e-06 to 1 s")),
        ((*base, "--out", out, "--substeps", "0"), ("--substeps",)),
        ((*base, "--out", out, "--trace", ROOT / "reference_data/mb_1mms_long.csv"),
         ("mb_1mms_long.csv", "has no 'servicer_a'")),
        (("export", "fmu", "--out", out), ("--params: required",)),
    ]
    for args, fragments in cases:
        assert_user_error(run_cli(*args), *fragments)
        assert not out.exists() and not (tmp_path / "x.zip").exists()


def test_every_c_file_of_its_sources_builds_together_into_the_same_fmu(coop_fmu, tmp_path):
    """cc over all of sources/*.c (a rig's toolchain; berth_model.c and berth_fmu.c, the bundled
    FMU's, beside the composition's, no symbol twice, none missing) gives the shipped binary's
    numbers bit for bit, and those .c files are modelDescription's SourceFiles."""
    fmu = coop_fmu[0]
    rebuilt, compiled, declared = rebuilt_from_every_source(fmu, tmp_path)
    assert compiled == declared == ["berth_assembly.c", "berth_fmu.c", "berth_fmu_coop.c",
                                    "berth_model.c"]
    a, b = simulate(fmu), simulate(rebuilt)
    for name in a.dtype.names:
        np.testing.assert_array_equal(a[name], b[name], err_msg=name)


def test_the_fmu_rebuilt_from_its_sources_gives_the_same_numbers(coop_fmu, tmp_path):
    """Binaries removed, rebuilt by fmpy from sources/ (its SourceFiles: berth_model.c,
    berth_assembly.c, berth_fmu_coop.c and berth_fmu.c) with cmake."""
    import shutil

    pytest.importorskip("fmpy.build")
    if shutil.which("cmake") is None:
        pytest.skip("fmpy rebuilds with cmake")
    fmu = coop_fmu[0]
    a, b = simulate(fmu), simulate(rebuilt_by_fmpy(fmu, tmp_path))
    for name in ("target_x", "ee_a_vy", "fn_b_dx", "friction_mode_a"):
        assert np.abs(a[name] - b[name]).max() <= 1e-12, name


def test_without_a_c_compiler_the_export_is_refused_in_one_line(run_cli, tmp_path,
                                                               monkeypatch):
    from berthcli.fmu import export

    monkeypatch.setattr(export.shutil, "which", lambda name: None)
    out = tmp_path / "x.fmu"
    assert_user_error(run_cli("export", "fmu", "--scenario", SCENARIO, "--out", out),
                      "no C compiler")
    assert not out.exists()


def test_a_scenario_without_jaws_is_refused_in_one_line(run_cli, tmp_path):
    """The FMU runs every grasp free-running: a servicer without its jaws cannot be exported."""
    text = (SCENARIO.read_text().replace('"../reference_data/', f'"{ROOT}/reference_data/')
            .replace('"calibrated_coop.toml"', f'"{ROOT}/configs/calibrated_coop.toml"'))
    start = text.index("jaws = [", text.index("[servicers.b]"))
    end = text.index("\npreload", start) + 1
    scenario = tmp_path / "coop.toml"
    scenario.write_text(text[:start] + text[end:])
    out = tmp_path / "x.fmu"
    assert_user_error(run_cli("export", "fmu", "--scenario", scenario, "--out", out),
                      "[servicers.b] jaws: missing")
    assert not out.exists()


def test_a_step_beyond_the_work_bound_or_out_of_order_is_refused_and_changes_nothing(
        coop_fmu, tmp_path):
    """The bundled FMU's FMI layer holds for the composition: a step before initialisation,
    one of more than 1e6 substeps, one of zero length are fmi2Error with a message, and the
    outputs stay what they were; a valid step then moves them."""
    slave = Slave(*unzipped_coop(coop_fmu[0], tmp_path / "unzipped"))
    outputs = [slave.vr[n] for n in ("target_x", "ee_a_vy", "fn_b_sx")]
    try:
        slave.refused("doStep", 0.0, 1e-3,
                      naming=("not allowed while the instance is instantiated",))
        slave.start()
        before = slave.fmu.getReal(outputs)
        for h, said in ((100.001, "at most 1000000"), (0.0, "is zero")):
            slave.refused("doStep", slave.t0, h, naming=(said,))
            assert slave.fmu.getReal(outputs) == before
        modes = [slave.vr["friction_mode_a"], slave.vr["friction_mode_b"]]
        assert slave.fmu.getInteger(modes) == [1, 1]
        assert slave.call("doStep", slave.t0, 1e-3) == 0
        assert slave.fmu.getReal(outputs) != before
    finally:
        slave.close()
