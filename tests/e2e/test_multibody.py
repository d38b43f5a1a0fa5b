"""MuJoCo reference generator (berthcli/multibody): short runs of a few ms each.

Checks the contact law (fitted k within 1 % per clamp), momentum conservation, both clamps
loaded, the canonical columns and clock, determinism, that the trace channels are MuJoCo's own
contact data, and the CLI's one-line errors.
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest

mujoco = pytest.importorskip(
    "mujoco", reason='MuJoCo is the optional extra "multibody": pip install -e ".[multibody]"'
)

from conftest import assert_user_error  # noqa: E402

from berthcli.io.columns import COLUMNS  # noqa: E402
from berthcli.io.config import load_scenario  # noqa: E402
from berthcli.io.traces import read_trace  # noqa: E402
from berthcli.multibody import generate as gen  # noqa: E402
from berthcli.multibody.model import CLAMPS, BerthingModel  # noqa: E402

CONFIGS = Path(__file__).resolve().parents[2] / "configs"
SHORT = 0.004  # s simulated after t0 (plus the 20 ms settle)


@pytest.fixture(scope="module", params=["paper_1mms", "paper_3mms"])
def short_run(request):
    scenario = load_scenario(CONFIGS / f"{request.param}.toml")
    samp = gen.sampling()
    r = gen.run(scenario, SHORT, samp)
    return r, samp.rows(SHORT)


def test_contact_law_returns_the_requested_stiffness(short_run):
    r, rows = short_run
    checks = gen.check_window(r, rows)
    for i, clamp in enumerate(CLAMPS):
        fit = checks["contact_fit"][clamp]
        assert fit["k_requested"] == r.bm.settings.k[i]
        assert abs(fit["k"] / fit["k_requested"] - 1) < 0.01, fit
        assert fit["r2_force"] > 0.999


def test_total_linear_momentum_is_conserved(short_run):
    r, rows = short_run
    p = gen.momentum(r, slice(0, None))
    drift = np.max(np.linalg.norm(p - p[0], axis=1)) / np.linalg.norm(p[0])
    assert drift < 1e-6
    # and it is the scenario's: 1500 u_chaser + 500 u_target + 14 u_ee at t0
    want = sum(m * np.array(v) for m, v in zip(r.scenario.masses, r.scenario.velocities,
                                                   strict=True))
    assert np.allclose(p[0], want, rtol=1e-12, atol=0)


def test_both_clamps_loaded_at_the_preload(short_run):
    r, rows = short_run
    data = gen.trace_data(r, rows)
    for clamp in CLAMPS:
        fn, pen = data[f"fn_{clamp}"], data[f"pen_{clamp}"]
        assert np.all((fn > 140.0) & (fn < 160.0)), (clamp, fn.min(), fn.max())
        assert np.all(pen > 0)
    found = np.concatenate([r.contact(c, "found")[:, 0] for c in CLAMPS])
    assert np.all(found >= 1)  # at every integration step, not only the written rows


def test_initial_state_is_the_scenario_at_t0(short_run):
    r, rows = short_run
    data = gen.trace_data(r, rows)
    assert data["t"][0] == r.scenario.t0  # the paper's clock
    assert np.allclose(np.diff(data["t"]), 1e-4, rtol=1e-9, atol=0)
    for body, v in zip(("chaser", "target", "ee"), r.scenario.velocities, strict=True):
        got = [data[f"{body}_v{a}"][0] for a in "xyz"]
        assert np.allclose(got, v, rtol=0, atol=1e-15), (body, got, v)
    for clamp in CLAMPS:  # preloaded and at rest relative to the bar along the normal
        assert abs(data[f"pen_rate_{clamp}"][0]) < 1e-12


def test_trace_channels_are_mujocos_contact_data():
    """The rollout's sensor rows equal a Python step loop reading mj_contactForce, contact.dist,
    efc_vel, the COM positions and velocities (notes/mujoco.md)."""
    scenario = load_scenario(CONFIGS / "paper_1mms.toml")
    samp = gen.sampling()
    r = gen.run(scenario, 0.0003, samp)
    bm = BerthingModel(gen.model_settings(scenario, samp.dt, 150.0, 0.02))
    bm.grasp()
    bm.impose_velocities(*scenario.velocities)
    m, d = bm.model, bm.data
    f = np.zeros(6)
    for step in range(r.sensordata.shape[0]):
        mujoco.mj_forward(m, d)
        for clamp in CLAMPS:
            (i,) = [j for j in range(d.ncon) if bm.geom[bm.pad[clamp]] in d.contact[j].geom]
            mujoco.mj_contactForce(m, d, i, f)
            con = d.contact[i]
            # Â of the scaled solref is MuJoCo's own diagonal of the normal row
            assert d.efc_diagA[con.efc_address] == pytest.approx(bm.a_hat[clamp], rel=1e-12)
            assert r.contact(clamp, "force")[step, 0] == pytest.approx(f[0], rel=1e-12)
            assert r.contact(clamp, "dist")[step, 0] == pytest.approx(con.dist, rel=1e-12)
            efc_vel = d.efc_vel[con.efc_address]
            assert r.contact(clamp, "linvel")[step, 0] == pytest.approx(efc_vel, rel=1e-9,
                                                                        abs=1e-15)
        assert np.allclose(r.sensor("target_pos")[step], d.xipos[bm.body["target"]],
                           rtol=1e-14, atol=0)
        mujoco.mj_step(m, d)


# --------------------------------------------------------------------------------------------
# the command
# --------------------------------------------------------------------------------------------
def _generate(run_cli, out: Path, *extra: str):
    return run_cli("reference", "generate", "--scenario", CONFIGS / "paper_1mms.toml",
                   "--duration", "0.002", "--out", out, *extra)


def test_cli_writes_a_canonical_trace_with_provenance(run_cli, tmp_path):
    res = _generate(run_cli, tmp_path)
    assert res.code == 0, res.err
    assert res.out == ""
    assert "wall" in res.err  # wall time on stderr, never in the files
    trace = read_trace(tmp_path / "mb_1mms.csv")
    assert tuple(trace.data) == COLUMNS
    assert len(trace) == 21
    meta = trace.meta
    assert meta["engine"] == "MuJoCo" and meta["engine_version"] == mujoco.__version__
    assert len(meta["model_sha256"]["xml"]) == 64 and len(meta["model_sha256"]["compiled"]) == 64
    settings = meta["settings"]
    assert settings["timestep"] == 1e-5 and settings["integrator"] == "implicitfast"
    assert settings["clamps"]["sx"]["k"] == 3.3682e7
    assert settings["clamps"]["dx"]["friction"][0] == 0.3
    assert meta["sampling"] == {"timestep": 1e-5, "sample": 1e-4, "stride": 10, "rows": 21}
    text = (tmp_path / "mb_1mms.meta.json").read_text()
    assert "wall" not in text and "date" not in text and "time\"" not in text


def test_cli_output_is_deterministic(run_cli, tmp_path):
    for sub in ("a", "b"):
        assert _generate(run_cli, tmp_path / sub).code == 0
    for name in ("mb_1mms.csv", "mb_1mms.meta.json"):
        assert (tmp_path / "a" / name).read_bytes() == (tmp_path / "b" / name).read_bytes()


@pytest.mark.parametrize(
    ("args", "fragments"),
    [
        (("--step", "1.5e-5"), ("--step: 1.5e-05 s must be a whole multiple of the "
                                "integration step 1e-05 s",)),
        (("--sample", "1.5e-5"), ("--step", "whole multiple")),  # the old spelling
        (("--dt", "0"), ("--dt",)),
        (("--dt", "abc"), ("--dt",)),
        (("--step", "1e-4", "--substeps", "10001"), ("--substeps",)),
        (("--step", "1e-4", "--substeps", "5000"), ("--dt (the integration step, --step / "
                                                    "--substeps): must be >= 1e-07",)),
        (("--step", "1e-4", "--substeps", "10", "--dt", "1e-5"),
         ("--dt: the old spelling of --substeps; give one of them",)),
        (("--step", "1e-4", "--sample", "1e-4"),
         ("--sample: the old spelling of --step; give one of them",)),
    ],
)
def test_cli_bad_option_is_one_line(run_cli, tmp_path, args, fragments):
    res = _generate(run_cli, tmp_path, *args)
    assert_user_error(res, *fragments)
    assert not list(tmp_path.iterdir())  # nothing written


def test_step_and_substeps_are_the_old_sample_and_dt(run_cli, tmp_path):
    """One vocabulary with simulate's --step/--substeps; the old names still work alike."""
    assert _generate(run_cli, tmp_path / "new", "--step", "2e-4", "--substeps", "20").code == 0
    assert _generate(run_cli, tmp_path / "old", "--sample", "2e-4", "--dt", "1e-5").code == 0
    for name in ("mb_1mms.csv", "mb_1mms.meta.json"):
        assert (tmp_path / "new" / name).read_bytes() == (tmp_path / "old" / name).read_bytes()


def test_cli_bad_duration(run_cli, tmp_path):
    res = run_cli("reference", "generate", "--duration", "0.00015", "--out", tmp_path)
    assert_user_error(res, "--duration", "multiple")


def test_cli_without_mujoco_says_how_to_install(run_cli, tmp_path, monkeypatch):
    monkeypatch.setitem(sys.modules, "mujoco", None)  # makes `import mujoco` fail
    res = run_cli("reference", "generate", "--out", tmp_path)
    assert_user_error(res, 'pip install -e ".[multibody]"')


def test_arm_centre_site_is_the_arms_centre_of_compliance():
    """berthing.xml's arm_centre is where multibody/compliance.py puts the centre of compliance
    (to the 0.1 mm the XML is written to), and there the arm's translation-rotation stiffness
    coupling is under a quarter of the wrist's (measured: 8.5e3 against 3.8e4)."""
    from berthcli.multibody import compliance

    centre = compliance.compliance_centre()
    site = compliance.site_position("arm_centre")
    assert np.abs(site - centre).max() <= 1e-4
    m, d = compliance.posed(compliance.MODEL_XML)
    at_centre = np.linalg.norm(compliance.coupling(m, d, centre))
    at_wrist = np.linalg.norm(compliance.coupling(m, d, compliance.site_position("wrist")))
    assert at_centre < 0.25 * at_wrist
    for shift in np.vstack([np.eye(3), -np.eye(3)]) * 0.01:  # a minimum, not a saddle
        assert np.linalg.norm(compliance.coupling(m, d, centre + shift)) > at_centre
    # the stiffness is that of the joints mapped through the arm: symmetric, positive definite
    k, c = compliance.arm_stiffness(m, d, centre)
    for mat in (k, c):
        np.testing.assert_allclose(mat, mat.T, rtol=0, atol=1e-9 * np.abs(mat).max())
        assert np.linalg.eigvalsh(mat).min() > 0
