"""Physics the inputs must keep where a trace meets a scenario or a parameter file (issue 24,
items 5 and 8): the total momentum under the scenario's masses, the target's force balance, the
parameter file's contact law; and the inputs found from any folder.

Every trace here is a bundled one, or derived from one by unit scaling; every scenario is a
bundled one with its masses changed.
"""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np
import pytest
from conftest import assert_user_error

from berthcli.io.columns import COLUMNS, PEN_RATE_COLUMNS
from berthcli.io.traces import Trace, read_trace

REPO = Path(__file__).resolve().parents[2]
CONFIGS = REPO / "configs"
DATA = REPO / "reference_data"
WRONG = ("the trace's bodies do not have these masses")


def scenario_with_masses(folder: Path, target: float, ee: float, name: str) -> Path:
    """configs/paper_1mms.toml with other target and ee masses, without the sections that
    tie it to the bundled multibody model (whose masses [geometry] checks) or its files."""
    text = (CONFIGS / "paper_1mms.toml").read_text().split("[geometry]")[0]
    text = text.replace("target = 500.0", f"target = {target!r}").replace("ee = 14.0",
                                                                           f"ee = {ee!r}")
    text = text.replace('trace = "../reference_data/', f'trace = "{DATA}/')
    text = re.sub(r'(?ms)^params = .*?^\[masses\]', "[masses]", text)
    path = folder / name
    path.write_text(text)
    return path


def copy_trace(src: Path, dest: Path, scale: dict[str, float] | None = None) -> Path:
    """A bundled trace written again (no sidecar), its columns multiplied by ``scale``."""
    truth = read_trace(src)
    Trace({c: truth.data[c] * (scale or {}).get(c, 1.0) for c in COLUMNS}).write(dest)
    dest.with_name(dest.stem + ".meta.json").unlink()
    return dest


@pytest.fixture
def in_tmp(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    return tmp_path


# --------------------------------------------------------------------------------------------
# the total momentum under the scenario's masses
# --------------------------------------------------------------------------------------------
def test_momentum_drift_of_the_bundled_long_trace_right_and_wrong_masses():
    from berthcli.signals.consistency import momentum_drift

    v = read_trace(DATA / "mb_1mms_long.csv").velocities()
    assert momentum_drift(v, (1500.0, 500.0, 14.0)) < 3e-9
    assert momentum_drift(v, (1500.0, 5000.0, 50.0)) == pytest.approx(0.691, abs=1e-3)


def test_calibrate_refuses_masses_the_trace_does_not_keep(run_cli, in_tmp):
    """The user trial: target 5000 kg and ee 50 kg against a trace of 500 and 14 kg: the total
    momentum drifts by 69 %; nothing is calibrated or written."""
    copy_trace(DATA / "mb_1mms_long.csv", in_tmp / "run.csv")
    scenario_with_masses(in_tmp, 5000.0, 50.0, "wrong_mass.toml")
    res = run_cli("calibrate", "run.csv", "--scenario", "wrong_mass.toml", "--out", "cal.toml")
    assert_user_error(res)
    assert res.err == ("berth: error: run.csv: total momentum drifts by 69 % over the trace under "
                       "the masses of wrong_mass.toml (chaser 1500, target 5000, ee 50 kg); "
                       f"{WRONG}\n")
    assert not (in_tmp / "cal.toml").exists()


@pytest.mark.parametrize("command", [
    ["simulate", "--trace", "run.csv", "--out", "sim.csv"],
    ["validate", "run.csv", "--solvers", "kernel", "--repeats", "1"],
    ["identify", "run.csv"],
    ["fit-contact", "run.csv"],
    ["realtime", "--trace", "run.csv", "--steps", "10"],
    ["export", "fmu", "--trace", "run.csv", "--params", "FREE", "--out", "m.fmu"],
], ids=lambda c: " ".join(c[:2]))
def test_every_command_that_meets_trace_and_scenario_refuses_them(run_cli, in_tmp, command,
                                                                 free_params):
    copy_trace(DATA / "mb_1mms.csv", in_tmp / "run.csv")
    scenario_with_masses(in_tmp, 5000.0, 50.0, "wrong_mass.toml")
    command = [str(free_params["paper"]) if c == "FREE" else c for c in command]
    args = command if "--scenario" in command else [*command, "--scenario", "wrong_mass.toml"]
    res = run_cli(*args)
    assert_user_error(res)
    assert res.err == ("berth: error: run.csv: total momentum drifts by 17 % over the trace under "
                       "the masses of wrong_mass.toml (chaser 1500, target 5000, ee 50 kg); "
                       f"{WRONG}\n")
    assert sorted(p.name for p in in_tmp.iterdir()) == ["run.csv", "wrong_mass.toml"]


def test_the_scenarios_own_trace_is_held_to_its_masses(run_cli, in_tmp):
    """No TRACE: the scenario's own trace (mb_1mms.csv over its window) is checked too."""
    scenario_with_masses(in_tmp, 5000.0, 50.0, "wrong_mass.toml")
    res = run_cli("simulate", "--scenario", "wrong_mass.toml", "--out", "sim.csv")
    assert res.code == 0  # without a trace nothing is read: the scenario's initial state
    res = run_cli("identify", "--scenario", "wrong_mass.toml")
    assert_user_error(res, f"{DATA / 'mb_1mms.csv'}: total momentum drifts by 17 %", WRONG)


def test_a_drift_of_a_few_percent_is_a_warning(run_cli, in_tmp):
    """ee 30 kg instead of 14: the momentum drifts by 3.9 %, between the 1 % warning and the
    10 % refusal: exit 0, one warning line, the fit as usual."""
    scenario_with_masses(in_tmp, 500.0, 30.0, "heavy_ee.toml")
    res = run_cli("fit-contact", DATA / "mb_1mms.csv", "--scenario", "heavy_ee.toml", "--json")
    assert res.code == 0, res.err
    assert res.err == (f"berth: warning: {DATA / 'mb_1mms.csv'}: total momentum drifts by 3.9 % "
                       "over the trace under the masses of heavy_ee.toml (chaser 1500, target "
                       "500, ee 30 kg); contact and arm forces are internal, so it should stay "
                       "put: are these the trace's masses?\n")


def test_a_zero_total_momentum_is_not_judged_by_its_rounding():
    """Bodies moving against each other with no net momentum (a centre-of-mass frame): the
    drift of a trace that keeps it is rounding, not 100 %."""
    from berthcli.signals.consistency import momentum_drift

    v1 = 1e-3 * np.sin(np.linspace(0.0, 3.0, 50))[:, None] * np.ones(3)
    v = np.hstack([v1, -3.0 * v1, np.zeros((50, 3))])  # 1500 v1 + 500 (-3 v1) = 0
    assert momentum_drift(v, (1500.0, 500.0, 14.0)) < 1e-12
    assert momentum_drift(v, (1500.0, 5000.0, 14.0)) > 0.9  # the wrong target: P swings


# --------------------------------------------------------------------------------------------
# the target's force balance
# --------------------------------------------------------------------------------------------
def test_the_force_balance_holds_on_every_bundled_mujoco_trace():
    from berthcli.signals.consistency import force_balance

    for path in sorted(DATA.glob("mb_*.csv")):
        tr = read_trace(path)
        fb = force_balance(tr.t, tr.data["target_vx"], tr.data["fn_sx"] - tr.data["fn_dx"], 500.0)
        assert fb.judged and abs(fb.factor - 1.0) < 5e-4 and fb.r2 > 0.99999, (path, fb)
    lpm = read_trace(DATA / "lpm_recovery.csv")  # the paper's LPM: the clamps do not move x
    fb = force_balance(lpm.t, lpm.data["target_vx"], lpm.data["fn_sx"] - lpm.data["fn_dx"], 500.0)
    assert not fb.judged


@pytest.mark.parametrize(("unit", "factor", "said", "fits"), [
    ("N", 1e-3, "1/1000 of", "kN"), ("kN", 1.0, "999.7×", "N")])
def test_forces_in_the_wrong_unit_are_refused_by_their_balance(run_cli, in_tmp, unit, factor,
                                                                said, fits):
    """Forces in kN imported as N (and N as kN) passed import and fit-contact with exit 0 (the
    latter warned of k against Table 5); the target's momentum says 1/1000 and names the unit."""
    from berthcli.io.importer import import_trace

    src = copy_trace(DATA / "mb_1mms.csv", in_tmp / "src.csv",
                     {"fn_sx": factor, "fn_dx": factor})
    m = in_tmp / "m.toml"
    m.write_text(f'[units]\nforce = "{unit}"\n')
    trace = in_tmp / "t.csv"
    import_trace(src, m).write(trace)
    res = run_cli("fit-contact", trace, "--scenario", CONFIGS / "paper_1mms.toml")
    assert_user_error(res)
    assert res.err == (f"berth: error: {trace}: fn_sx − fn_dx is {said} the target's rate of "
                       f"change of momentum (500 kg of configs/paper_1mms.toml × d "
                       f"target_vx/dt; fit R² 1.0000): are fn_sx, fn_dx in {fits}? (fn_sx, fn_dx "
                       f"read as {unit}, map [units] force of m.toml, at import)\n")


def test_forces_twice_their_balance_are_a_warning(run_cli, in_tmp):
    trace = copy_trace(DATA / "mb_1mms.csv", in_tmp / "t.csv", {"fn_sx": 2.0, "fn_dx": 2.0})
    scenario = CONFIGS / "paper_1mms.toml"
    res = run_cli("fit-contact", trace, "--scenario", scenario, "--json")
    assert res.code == 0, res.err
    assert res.err == (f"berth: warning: {trace}: fn_sx − fn_dx is 1.999× the target's rate of "
                       "change of momentum (500 kg of configs/paper_1mms.toml × d target_vx/dt; "
                       "fit R² 1.0000): too far off for noise, too close for a unit slip; is a "
                       "force column mapped to the wrong signal?\n")


def test_a_holdout_is_held_to_the_scenario_too(run_cli, tmp_path):
    """validate --holdout read the trace past every check."""
    bad = copy_trace(DATA / "mb_3mms.csv", tmp_path / "bad.csv", {"fn_sx": 1e-3, "fn_dx": 1e-3})
    scenario = CONFIGS / "paper_1mms.toml"
    res = run_cli("validate", "--scenario", scenario, "--holdout", bad, "--solvers", "kernel",
                  "--repeats", "1", "--out", tmp_path / "report")
    assert_user_error(res, f"{bad}: fn_sx − fn_dx is 1/1000 of the target's rate of change of "
                           "momentum", "are fn_sx, fn_dx in kN? (fn_sx, fn_dx read as N, a "
                           "canonical trace is SI)")
    assert not (tmp_path / "report").exists()


def test_fit_contact_shows_table_5_as_information_only(run_cli, in_tmp):
    """Penetrations 1000× too small give a k 1000× the paper's: no longer a warning (the law is
    the trace's to tell), a line of the table."""
    trace = copy_trace(DATA / "mb_1mms.csv", in_tmp / "t.csv",
                       {"pen_sx": 1e-3, "pen_dx": 1e-3, "pen_rate_sx": 1e-3, "pen_rate_dx": 1e-3})
    res = run_cli("fit-contact", trace, "--scenario", CONFIGS / "paper_1mms.toml")
    assert res.code == 0 and res.err == "", res.err
    assert res.out.splitlines()[-1] == (
        "Against the [contact] of configs/paper_1mms.toml (the paper's Table 5 in the "
        "bundled scenarios): k_sx 1000×, k_dx 1000× (information only: the trace's units are "
        "checked against the scenario's masses).")


# --------------------------------------------------------------------------------------------
# the parameter file's contact law
# --------------------------------------------------------------------------------------------
def mm_declared_um(folder: Path) -> tuple[Path, Path]:
    """mb_1mms.csv with its penetrations written in mm and no penetration rates, and a map
    that declares them um (the Simscape map's unit): every rate check passes."""
    src = copy_trace(DATA / "mb_1mms.csv", folder / "src.csv", {"pen_sx": 1e3, "pen_dx": 1e3})
    lines = src.read_text().splitlines()
    keep = [i for i, c in enumerate(lines[0].split(",")) if c not in PEN_RATE_COLUMNS]
    src.write_text("\n".join(",".join(row.split(",")[i] for i in keep) for row in lines) + "\n")
    m = folder / "m.toml"
    m.write_text('[columns]\npen_sx = { column = "pen_sx", unit = "um" }\n'
                 'pen_dx = { column = "pen_dx", unit = "um" }\n')
    return src, m


def test_penetrations_off_the_parameter_files_law_are_refused(run_cli, in_tmp):
    """Penetrations in mm imported as um against calibrated_1mms.toml's [contact]: the force
    is 1000× k·δ + c·δ̇, far beyond the fit's own error; simulate says so and writes nothing."""
    src, m = mm_declared_um(in_tmp)
    trace = in_tmp / "t.csv"
    assert run_cli("import", src, "--map", m, "--out", trace).code == 0
    params = CONFIGS / "calibrated_1mms.toml"
    res = run_cli("simulate", "--trace", trace, "--params", params, "--out", in_tmp / "s.csv")
    assert_user_error(res)
    line = res.err.strip()
    head = (f"berth: error: {trace}: fn_sx is 1000× k_sx·pen_sx + c_sx·pen_rate_sx with the "
            "[contact] of configs/calibrated_1mms.toml (k_sx = 3.369e+07 N/m, c_sx = 2.078 N "
            "s/m; least-squares scale 1000 ± ")
    assert line.startswith(head), line
    assert line.endswith(" over 251 contact samples): is pen_sx in mm? (pen_sx read as um, map "
                         "[columns.pen_sx] unit of m.toml, at import)")
    assert not (in_tmp / "s.csv").exists()


def test_law_check_is_one_on_the_bundled_traces_and_judges_only_contact():
    from berthcli.signals.consistency import law_check

    tr = read_trace(DATA / "mb_3mms_long.csv")
    lc = law_check("sx", tr.data["fn_sx"], tr.data["pen_sx"], tr.data["pen_rate_sx"], 3.3682e7,
                   2.079)
    assert lc.judged and not lc.refused and lc.samples == 5001
    assert abs(lc.scale - 1.0) < 2e-4 and lc.stderr < 1e-8  # beyond 3 sigma, within 50 %
    open_clamp = law_check("sx", np.zeros(50), np.zeros(50), np.zeros(50), 3.3682e7, 2.079)
    assert not open_clamp.judged and not open_clamp.refused


def test_bundled_traces_pass_every_scenario_and_parameter_file_silently():
    """The four bundled scenarios and the shipped parameter files against every bundled trace
    (MuJoCo and the LPM recovery trace): no refusal, no warning. The foreign model's traces
    (foreign_*.csv) are another model's, with other masses, and the cooperative ones
    (coop_*.csv) another scene's: not these scenarios' traces."""
    from berthcli.io.inputs import command_inputs

    scenarios = ["paper_1mms", "paper_3mms", "blind_2mms", "free_running"]
    params = [None, "calibrated_1mms", "calibrated_3mms", "calibrated_extended_joint",
              "calibrated_free_joint", "lpm_recovery_params"]
    others = ("foreign_", "coop_")
    for trace in sorted(t for t in DATA.glob("*.csv") if not t.name.startswith(others)):
        for s in scenarios:
            for p in params:
                inputs = command_inputs(CONFIGS / f"{s}.toml",
                                        CONFIGS / f"{p}.toml" if p else None, [trace], None)
                assert inputs.warnings == [], (trace.name, s, p, inputs.warnings)


# --------------------------------------------------------------------------------------------
# berth import --scenario / --params
# --------------------------------------------------------------------------------------------
def test_import_says_which_checks_ran(run_cli, in_tmp):
    src = DATA / "mb_1mms.csv"
    out = in_tmp / "a.csv"
    res = run_cli("import", src, "--out", out)
    assert res.code == 0 and res.err == (
        f"wrote {out}: 251 samples, t = 6.975 to 7 s; checked rates against positions (11 pairs "
        "judged), contact duration; not momentum or force balance (no --scenario)\n")
    res = run_cli("import", src, "--out", out, "--scenario", CONFIGS / "paper_1mms.toml",
                  "--params", CONFIGS / "calibrated_1mms.toml", "--json")
    assert res.code == 0, res.err
    checks = read_trace(out).meta["import_checks"]
    assert checks[:2] == ["rates against positions (11 pairs judged)", "contact duration"]
    assert re.fullmatch(r"momentum \(drift 1\.7e-09\)", checks[2])
    assert checks[3] == "force balance (0.9997)"
    assert checks[4] == "contact law of configs/calibrated_1mms.toml (sx 1, dx 1)"
    assert res.err.splitlines() == [f"wrote {out}: 251 samples, t = 6.975 to 7 s; checked "
                                    + ", ".join(checks)]


def test_import_with_a_scenario_refuses_forces_in_kn_declared_n(run_cli, in_tmp):
    """Issue 24 item 8 (3): kN declared as N imported with exit 0; with --scenario the target's
    force balance says 1/1000 and nothing is written."""
    src = copy_trace(DATA / "mb_3mms.csv", in_tmp / "src.csv",
                     {"fn_sx": 1e-3, "fn_dx": 1e-3})
    m = in_tmp / "m.toml"
    m.write_text('[units]\nforce = "N"\n')
    out = in_tmp / "out.csv"
    assert run_cli("import", src, "--map", m, "--out", out).code == 0  # no masses: no balance
    out.unlink()
    res = run_cli("import", src, "--map", m, "--out", out, "--scenario",
                  CONFIGS / "paper_3mms.toml")
    assert_user_error(res)
    assert res.err == (f"berth: error: {src}: fn_sx − fn_dx is 1/1000 of the target's rate of "
                       f"change of momentum (500 kg of configs/paper_3mms.toml × d "
                       "target_vx/dt; fit R² 1.0000): are fn_sx, fn_dx in kN? (fn_sx, fn_dx read "
                       "as N, map [units] force)\n")
    assert not out.exists()


def test_import_with_params_refuses_penetrations_in_mm_declared_um(run_cli, in_tmp):
    """Issue 24 item 8 (3): penetrations in mm declared um imported with exit 0; with --params
    the contact law says 1000× and names mm."""
    src, m = mm_declared_um(in_tmp)
    out = in_tmp / "out.csv"
    assert run_cli("import", src, "--map", m, "--out", out).code == 0  # no law: no check
    out.unlink()
    params = CONFIGS / "calibrated_1mms.toml"
    res = run_cli("import", src, "--map", m, "--out", out, "--scenario",
                  CONFIGS / "paper_1mms.toml", "--params", params)
    assert_user_error(res)
    line = res.err.strip()
    assert line.startswith(f"berth: error: {src}: fn_sx is 1000× k_sx·pen_sx + "
                           "c_sx·pen_rate_sx with the [contact] of configs/calibrated_1mms.toml "
                           "(k_sx = 3.369e+07 N/m, c_sx = 2.078 N s/m; least-squares scale "
                           "1000 ± "), line
    assert line.endswith("over 251 contact samples): is pen_sx in mm? (pen_sx read as um, map "
                         "[columns.pen_sx] unit)")
    assert not out.exists()
