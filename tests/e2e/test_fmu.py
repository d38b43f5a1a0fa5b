"""berth export fmu: the FMU passes fmpy's validation, reproduces `berth simulate --solver
fixed`, rebuilds from its own sources, takes external forces; bad options are one line."""

from __future__ import annotations

import shutil
import zipfile
from pathlib import Path

import numpy as np
import pytest

from berthcli import api
from berthcli.io.traces import FORCE_COLUMNS, POSITION_COLUMNS, VELOCITY_COLUMNS
from tests.conftest import assert_user_error

fmpy = pytest.importorskip("fmpy")
from fmpy.validation import validate_fmu  # noqa: E402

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


def test_the_fmu_rebuilt_from_its_sources_gives_the_same_numbers(fmus, tmp_path):
    """Binaries removed, rebuilt by fmpy from sources/ (buildDescription.xml) with cmake."""
    build = pytest.importorskip("fmpy.build")
    if shutil.which("cmake") is None:
        pytest.skip("fmpy rebuilds with cmake")
    fmu, sim = fmus[("extended", LONG[0].stem)]
    unzipped = tmp_path / "unzipped"
    with zipfile.ZipFile(fmu) as zf:
        zf.extractall(unzipped)
    shutil.rmtree(unzipped / "binaries")
    (tmp_path / "build").mkdir()
    build.build_platform_binary(unzipdir=unzipped, build_dir=tmp_path / "build")
    assert (unzipped / "binaries/linux64/berth_extended.so").is_file()
    rebuilt = tmp_path / "rebuilt.fmu"
    with zipfile.ZipFile(rebuilt, "w") as zf:
        for path in sorted(unzipped.rglob("*")):
            if path.is_file():
                zf.write(path, path.relative_to(unzipped).as_posix())
    a, b = run(fmu), run(rebuilt)
    idx = at_communication_points(sim, b["time"])
    for c in POSITION_COLUMNS:
        assert np.abs(a[c] - b[c]).max() <= 1e-12, c
        assert np.abs(b[c] - sim.data[c][idx]).max() <= 1e-9, c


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
    starts = fmpy.util.get_start_values(str(fmu))
    m = [float(starts[k]) for k in ("m1", "m2", "m3")]
    momentum = sum(mi * np.column_stack([result[f"{b}_v{a}"] for a in "xyz"])
                   for mi, b in zip(m, ("chaser", "target", "ee"), strict=True))
    elapsed = (result["time"] - result["time"][0])[:, None]
    np.testing.assert_allclose(momentum - momentum[0], elapsed * force, atol=1e-9)
    assert np.abs(momentum[-1] - momentum[0]).max() > 0.1  # the input did act


def test_bad_options_are_one_line_and_write_nothing(run_cli, free_params, tmp_path):
    out = tmp_path / "x.fmu"
    base = ("export", "fmu", "--params", free_params["extended"], "--trace", LONG[0])
    cases = [
        ((*base, "--out", tmp_path / "x.zip"), ("--out", ".fmu")),
        ((*base, "--out", out, "--step", "0"), ("--step", "> 0")),
        ((*base, "--out", out, "--substeps", "0"), ("--substeps",)),
        ((*base, "--out", out, "--model", "nonsense"), ("--model",)),
        (("export", "fmu", "--params", ROOT / "configs/calibrated_extended_joint.toml",
          "--out", out), ("penetration = 'trace'",)),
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
