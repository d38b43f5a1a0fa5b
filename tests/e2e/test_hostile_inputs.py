"""Hostile input to every reader (issue 14 item 1): the causes the fuzz found, one test each,
with the exact message (tests/e2e/test_fuzz.py finds them; these pin them down).

Each input is a bundled file with one thing wrong. A reader either reads what the file says or
refuses it in one line naming the file and the row, column, key or option.
"""

from __future__ import annotations

import json
import tomllib
import warnings
from pathlib import Path

import numpy as np
import pytest
from conftest import assert_user_error

from berthcli.errors import BerthError
from berthcli.io.columns import COLUMNS
from berthcli.io.config import bundled
from berthcli.io.importer import import_trace
from berthcli.io.traces import Trace, read_trace

MB_1MMS = bundled("reference_data/mb_1mms.csv")
SCENARIO = bundled("configs/paper_1mms.toml")
MISSION = bundled("configs/mission_leo.toml")


def bundled_lines() -> list[str]:
    return MB_1MMS.read_text().splitlines()


def write(path: Path, lines: list[str], meta: str | bytes | None = None) -> Path:
    path.write_text("\n".join(lines) + "\n")
    if meta is not None:
        side = path.with_name(path.stem + ".meta.json")
        side.write_bytes(meta.encode() if isinstance(meta, str) else meta)
    return path


def set_cell(lines: list[str], row: int, column: str, text: str) -> list[str]:
    """``row`` counts as in messages (1 = the header)."""
    lines = list(lines)
    cells = lines[row - 1].split(",")
    cells[lines[0].split(",").index(column)] = text
    lines[row - 1] = ",".join(cells)
    return lines


def bundled_toml(path: Path, old: str, new: str, into: Path) -> Path:
    """A copy of a bundled TOML with one line replaced, its relative paths made absolute."""
    text = path.read_text()
    assert old in text, old
    text = text.replace(old, new)
    for rel in ("../reference_data/", "calibrated_", "paper_1mms.toml"):
        text = text.replace(f'"{rel}', f'"{path.parent / rel}')
    into.write_text(text)
    return into


# --------------------------------------------------------------------------------------------
# canonical traces: what was read is what the file says
# --------------------------------------------------------------------------------------------
def test_an_extra_field_on_every_row_is_refused_not_shifted(run_cli, tmp_path):
    # pandas took the first column as the index: fit-contact then reported k_dx = 0.95 N/m
    lines = bundled_lines()
    t = write(tmp_path / "t.csv", [lines[0]] + [line + ",0" for line in lines[1:]])
    res = run_cli("fit-contact", t, "--json")
    assert_user_error(res, f"{t}: row 2: 26 fields, but the header (row 1) names 25 columns (an "
                           "extra field, or a decimal comma?)")


def test_a_decimal_comma_is_refused_at_its_row(run_cli, tmp_path):
    lines = bundled_lines()
    lines[5] = lines[5].replace(".", ",", 1)
    t = write(tmp_path / "t.csv", lines)
    assert_user_error(run_cli("fit-contact", t), f"{t}: row 6: 26 fields, but the header")


def test_a_duplicated_column_is_refused_not_resolved_to_the_first(run_cli, tmp_path):
    lines = bundled_lines()
    t = write(tmp_path / "t.csv", [lines[0] + ",fn_sx"] + [line + ",7" for line in lines[1:]])
    assert_user_error(run_cli("fit-contact", t), f"{t}: row 1: column fn_sx appears twice in the "
                                                 "header (fields 20 and 26), so it is ambiguous")


def test_a_blank_line_between_rows_is_refused_where_it_is(tmp_path):
    lines = bundled_lines()
    t = write(tmp_path / "t.csv", lines[:10] + [""] + lines[10:])
    with pytest.raises(BerthError, match="^" + str(t) + ": row 11: blank line between data rows$"):
        read_trace(t)


@pytest.mark.parametrize(("cell", "why"), [
    ("nan", "'nan' is not finite"),
    ("1e400", "inf is not finite"),
    ("'0.5'", "\"'0.5'\" is not a number"),
    ('"0.5"', "'\"0.5\"' is not a number"),
])  # fmt: skip
def test_a_bad_cell_names_row_and_column(tmp_path, cell, why):
    t = write(tmp_path / "t.csv", set_cell(bundled_lines(), 8, "chaser_z", cell))
    with pytest.raises(BerthError) as exc:
        read_trace(t)
    assert str(exc.value) == f"{t}: row 8, column chaser_z: {why}"


def test_values_are_read_bit_for_bit_by_the_typed_parse(tmp_path):
    # spaces around cells and CRLF line ends are read the same, and exactly
    lines = bundled_lines()
    spaced = [" , ".join(line.split(",")) for line in lines]
    t = tmp_path / "t.csv"
    t.write_bytes(("\r\n".join(spaced) + "\r\n").encode())
    a, b = read_trace(MB_1MMS), read_trace(t)
    for c in COLUMNS:
        assert a.data[c].tobytes() == b.data[c].tobytes()
    assert np.array_equal(a.data["t"], [float(x.split(",")[0]) for x in lines[1:]])


# --------------------------------------------------------------------------------------------
# meta sidecars: one validated path
# --------------------------------------------------------------------------------------------
DEEP = "[" * 5000 + "]" * 5000


@pytest.mark.parametrize(("meta", "why"), [
    ('{"a": 1}'.encode("utf-16"), "UTF-16 or UTF-32 text; a meta sidecar is UTF-8 JSON"),
    (bytes(range(256)), "not UTF-8 text (byte 129); a meta sidecar is UTF-8 JSON"),
    (b'{"notes": "\xff\xfe"}', "not UTF-8 text (byte 12); a meta sidecar is UTF-8 JSON"),
    ('{"notes": ' + DEEP + "}", "nested more than 64 levels deep"),
    ('{"notes": ' + "[" * 70 + "]" * 70 + "}", "nested 71 levels deep (at most 64)"),
    ('{"rows": 1' + "0" * 5000 + "}", "an integer of 5001 digits"),
    ("[1, 2]", "a meta sidecar is a JSON object, got an array"),
    ('"text"', "a meta sidecar is a JSON object, got text"),
    ('{"window": NaN}', "NaN is not a finite number (JSON has none)"),
    ('{"notes": [1e400]}', "1e400 is beyond the float range"),
    ('{"generator": 5}', "generator: must be text, got a number"),
    ('{"window": "6.975:7"}', "window: must be [t0, t1] in s or null, got text"),
    ('{"rows": 250}', "rows: says 250, but {t} has 251 data rows (cut short, or the sidecar of "
                      "another version of the file?)"),
    ('{"units": {"t": "ms"}}', "units: t is in 'ms', but a canonical trace is SI ('s'); bring "
                               "other units in with berth import"),
    ('{"columns": ["t"]}', "columns: lists 1 columns that are not the 25 of the header of {t} in "
                           "order (the sidecar of another version of the file?)"),
    ("{", "not valid JSON: Expecting property name enclosed in double quotes: line 1 column 2 "
          "(char 1)"),
])  # fmt: skip
def test_a_bad_meta_sidecar_is_refused_in_one_line(run_cli, tmp_path, meta, why):
    t = write(tmp_path / "t.csv", bundled_lines(), meta)
    side = tmp_path / "t.meta.json"
    res = run_cli("validate", t, "--solvers", "kernel", "--repeats", "1", "--json")
    assert_user_error(res)
    assert res.err.strip() == f"berth: error: {side}: {why.format(t=t)}"


def test_the_bundled_sidecars_are_valid():
    for name in ("mb_1mms", "mb_3mms", "mb_1mms_long", "mb_3mms_long", "lpm_recovery"):
        trace = read_trace(bundled(f"reference_data/{name}.csv"))
        assert trace.meta["rows"] == len(trace)


def test_an_unreadable_upstream_meta_is_a_note_on_import(run_cli, tmp_path):
    t = write(tmp_path / "t.csv", bundled_lines(), '{"notes": ' + DEEP + "}")
    res = run_cli("import", t, "--out", tmp_path / "o.csv")
    assert res.code == 0, res.err
    meta = json.loads((tmp_path / "o.meta.json").read_text())
    assert "source_meta" not in meta
    assert f"not carried over: {tmp_path / 't.meta.json'}: nested more than 64 levels deep" \
        in meta["notes"]


# --------------------------------------------------------------------------------------------
# import sources: the strict number grammar
# --------------------------------------------------------------------------------------------
@pytest.mark.parametrize(("cell", "why"), [
    ("6_975", "'6_975' is not a number (no '_' digit separators)"),
    ("\u0661", "'\u0661' is not a number"),  # float() reads the Arabic-Indic digit one as 1
    ("0x10", "'0x10' is not a number"),
])  # fmt: skip
def test_import_refuses_what_float_would_misread(run_cli, tmp_path, cell, why):
    t = write(tmp_path / "t.csv", set_cell(bundled_lines(), 3, "fn_sx", cell))
    res = run_cli("import", t, "--out", tmp_path / "o.csv")
    assert_user_error(res)
    assert res.err.strip() == f"berth: error: {t}: row 3, column 'fn_sx': {why}"


def test_import_fast_and_row_by_row_parses_agree_bit_for_bit(tmp_path):
    # a quoted cell sends the file to the row-by-row reader; the values are the same
    lines = bundled_lines()
    plain = write(tmp_path / "plain.csv", lines)
    quoted = write(tmp_path / "quoted.csv", set_cell(lines, 4, "ee_x",
                                                     '"' + lines[3].split(",")[7] + '"'))
    a, b = import_trace(plain), import_trace(quoted)
    for c in COLUMNS:
        assert a.data[c].tobytes() == b.data[c].tobytes()


# --------------------------------------------------------------------------------------------
# TOML readers
# --------------------------------------------------------------------------------------------
BIG = "1" + "0" * 400


@pytest.mark.parametrize(("old", "new", "why"), [
    ("k_sx = 3.3682e7", f"k_sx = {BIG}", "[contact] k_sx: must be within the float range (about "
                                         "1.8e308), got an integer of 401 digits"),
    ("k_sx = 3.3682e7", "k_sx = 1" + "0" * 5000,
     "not valid TOML: an integer of more than 4300 digits"),
    ("k_sx = 3.3682e7", "k_sx = " + "[" * 2000 + "]" * 2000,
     "not valid TOML: arrays or tables nested too deeply"),
    ("seed = 2025", "seed = 4294967296", "[calibration] seed: must be <= 4294967295, got "
                                         "4294967296"),
    ("particles = 60", f"particles = {BIG}", "[calibration] particles: must be <= 10000, got an "
                                             "integer of 401 digits"),
])  # fmt: skip
def test_scenario_values_beyond_range_are_refused(run_cli, tmp_path, old, new, why):
    sc = bundled_toml(SCENARIO, old, new, tmp_path / "s.toml")
    res = run_cli("simulate", "--scenario", sc, "--out", tmp_path / "sim.csv")
    assert_user_error(res)
    assert res.err.strip() == f"berth: error: {sc}: {why}"


def test_a_window_too_long_to_write_is_refused_naming_the_key(run_cli, tmp_path):
    sc = bundled_toml(SCENARIO, "t1 = 7.0", "t1 = 1e6", tmp_path / "s.toml")
    res = run_cli("simulate", "--scenario", sc, "--out", tmp_path / "sim.csv")
    assert_user_error(res, f"{sc}: [window] t1: 1e+06 s is 999993 s after t0, 1e+10 output "
                           "samples of 0.0001 s; at most 1,000,000 are written (99.9999 s)")


@pytest.mark.parametrize(("new", "why"), [
    ("at_bounds = 5", "[calibration] at_bounds: must be a list of strings, got 5"),
    ("at_bounds = []\nwhen = 1979-05-27", "calibration.when: a TOML date or time; give it as a "
                                          "string"),
    ("at_bounds = []\ncost_history = [1.0, nan]", "calibration.cost_history[1]: must be finite, "
                                                  "got nan"),
    ('at_bounds = []\nseed = "2025"', "[calibration] seed: must be an integer, got '2025'"),
])  # fmt: skip
def test_a_bad_calibration_record_is_refused(run_cli, tmp_path, new, why):
    path = bundled("configs/calibrated_1mms.toml")
    text = path.read_text()
    if "seed" in new:
        text = text.replace("seed = 2025\n", "")
    start = text.index("at_bounds = [")
    end = text.index("]", start) + 1
    p = tmp_path / "p.toml"
    p.write_text(text[:start] + new + text[end:])
    res = run_cli("validate", "--params", p, "--solvers", "kernel", "--repeats", "1", "--json")
    assert_user_error(res)
    assert res.err.strip() == f"berth: error: {p}: {why}"


# --------------------------------------------------------------------------------------------
# command-line values
# --------------------------------------------------------------------------------------------
@pytest.mark.parametrize(("args", "why"), [
    (("simulate", "--t-end", "inf"), "--t-end: 'inf' is not finite"),
    (("simulate", "--t-end", "1e6"), "--t-end: 1e+06 s is 999993 s after t0, 1e+10 output "
                                     "samples of 0.0001 s; at most 1,000,000 are written "
                                     "(99.9999 s)"),
    (("fit-contact", str(MB_1MMS), "--alpha", "1_0"),
     "--alpha: '1_0' is not a number (no '_' digit separators)"),
    (("fit-contact", str(MB_1MMS), "--alpha", "\u00a01e-8"),
     "--alpha: '\\xa01e-8' is not a number (it holds U+00A0 (no-break space): only spaces and "
     "tabs may surround a number)"),
    (("calibrate", "--seed", "4294967296"), "--seed: must be <= 4294967295, got 4294967296"),
    (("calibrate", "--particles", "1" + "0" * 30), "--particles: '1000000000000000000000000000000'"
                                                   " is out of range"),
    (("orbit", "propagate", "--state", "1,2,3,4,5,6", "--t", "0", "--a", "1e300"),
     "--a-km: must be <= 1e+06 km, got 1e+300"),
    (("orbit", "propagate", "--state", "1,2,3,4,5,1_0", "--t", "0", "--a", "7000"),
     "--state: expected 6 comma-separated numbers; number 6: '1_0' is not a number (no '_' "
     "digit separators)"),
    (("validate", "--params", ""), "--params: an empty file name"),
    (("import", "x" * 300, "--out", "o.csv"), "SOURCE: a file name longer than 255 bytes"),
    (("reference", "generate", "--out", "ref", "--dt", "5e-324"),
     "--dt (the integration step, --step / --substeps): must be >= 1e-07 and <= 1e-4 s (the "
     "jaw contact mode), got 4.94066e-324"),
    (("calibrate", "--particles", "2", "--iterations", "1", "--no-polish", "--restarts", "101"),
     "--restarts: must be <= 100, got 101"),
    (("validate", "--solvers", "kernel", "--repeats", "1001"),
     "--repeats: must be <= 1000, got 1001"),
    (("reference", "generate", "--out", "ref", "--duration", "nan"),
     "--duration: 'nan' is not finite"),
    (("reference", "generate", "--out", "ref", "--duration", "0.001", "--sample", "1e9"),
     "--duration: 0.001 s must be a positive multiple of --step 1e+09 s"),
    (("reference", "generate", "--out", "ref", "--duration", "1e9", "--sample", "1e3"),
     "--duration: 1e+09 s of MuJoCo simulation; at most 100 s (about 1.6 s of wall time per "
     "simulated second)"),
])  # fmt: skip
def test_an_option_value_out_of_range_is_refused_naming_it(run_cli, tmp_path, monkeypatch,
                                                            args, why):
    monkeypatch.chdir(tmp_path)
    res = run_cli(*args, *(("--out", "sim.csv") if args[0] == "simulate" else ()))
    assert_user_error(res)
    assert res.err.strip() == f"berth: error: {why}"


# --------------------------------------------------------------------------------------------
# missions
# --------------------------------------------------------------------------------------------
@pytest.mark.parametrize(("old", "new", "why"), [
    ("output_dt = 1.0e-4     # s", "output_dt = 1e-300", "[contact] output_dt: 1e-300 s over "
     "duration = 0.025 s is 2.5e+298 output samples; at most 1,000,000 per phase"),
    ("sample_dt = 5.0 ", "sample_dt = 1e-300", "[approach] sample_dt: 1e-300 s over the legs and "
     "holds = 2640 s is 2.64e+303 output samples; at most 1,000,000 per phase"),
    ("altitude = 400.0e3", "altitude = 1e300", "[orbit] altitude: must be <= 1e+09, got 1e+300"),
    ("corrections = 3 ", "corrections = 101", "[approach] corrections: must be <= 100, got 101"),
    ("max_accel = 0.005 ", "max_accel = 1e-300", "[arm] max_speed, max_accel: the move would "
     "take 4.56e+150 s, more than 1e+07 s"),
    ("ee_stowed = [0.0, 1.10, 0.0]", "ee_stowed = [0.0, 1.10, -7.9e302]",  # numpy warned
     "[approach] waypoints: the last waypoint must bring the stowed ee within epsilon = 3.603 m "
     "of the grapple point (it leaves inf m), or the arm phase never starts"),
    ("leg_times = [900.0, 700.0, 500.0, 300.0]", "leg_times = [900.0, 700.0, 500.0, 1e-300]",
     "[approach]: transfer time 0 s makes the two-impulse transfer singular"),
])  # fmt: skip
def test_mission_settings_that_cannot_run_are_refused(run_cli, tmp_path, old, new, why):
    m = bundled_toml(MISSION, old, new, tmp_path / "m.toml")
    with warnings.catch_warnings(record=True) as caught:  # on a terminal: lines on stderr
        warnings.simplefilter("always")
        res = run_cli("mission", "--scenario", m, "--out", tmp_path / "out")
    assert [str(w.message) for w in caught] == []
    assert_user_error(res)
    assert res.err.strip() == f"berth: error: {m}: {why}"
    assert not (tmp_path / "out").exists()


# --------------------------------------------------------------------------------------------
# contact fits that are not fits
# --------------------------------------------------------------------------------------------
def contact_trace(path: Path, force: np.ndarray, pen: np.ndarray, rate: np.ndarray) -> Path:
    base = read_trace(MB_1MMS)
    n = len(base)
    data = dict(base.data)
    for clamp in ("sx", "dx"):
        data[f"fn_{clamp}"], data[f"pen_{clamp}"], data[f"pen_rate_{clamp}"] = (
            np.resize(force, n), np.resize(pen, n), np.resize(rate, n))
    Trace(data).write(path)
    return path


def test_a_fit_from_one_contact_sample_is_not_written(run_cli, tmp_path):
    force = np.zeros(251)
    force[100] = 150.0
    t = contact_trace(tmp_path / "t.csv", force, np.full(251, 4.5e-6), np.zeros(251))
    out = tmp_path / "fit.toml"
    res = run_cli("fit-contact", t, "--out", out)
    assert_user_error(res)
    assert res.err.strip() == (f"berth: error: {t}: clamp sx: fitted from 1 contact sample(s), "
                               f"fewer than 3: not a fit; {out} not written")
    assert not out.exists()


def test_a_fit_worse_than_the_mean_is_flagged_and_not_written(run_cli, tmp_path):
    rng = np.random.default_rng(14)
    force = 150.0 + 10.0 * rng.standard_normal(251)  # unrelated to the penetration
    pen = 4.5e-6 * (1.0 + 0.05 * rng.standard_normal(251))  # R² of the fit between -1 and 0
    t = contact_trace(tmp_path / "t.csv", force, np.abs(pen), 1e-4 * rng.standard_normal(251))
    res = run_cli("fit-contact", t)
    assert res.code == 0, res.err
    warnings = [ln for ln in res.err.splitlines() if ln.startswith("berth: warning:")]
    assert len(warnings) == 2 and "R² of the force fit is" in warnings[0]
    assert "below 0 (eq. 10 explains fn_sx worse than its mean): not a fit" in warnings[0]
    out = tmp_path / "fit.toml"
    assert_user_error(run_cli("fit-contact", t, "--out", out), "clamp sx: R² of the force fit is",
                      f"not a fit; {out} not written")
    assert not out.exists()


def test_a_fit_far_worse_than_the_mean_is_refused(run_cli, tmp_path):
    """R² below -1 (RSS above twice the force's own variance): no contact law, exit 1."""
    rng = np.random.default_rng(14)
    force = 150.0 + 10.0 * rng.standard_normal(251)
    pen = 4.5e-6 * (1.0 + 0.5 * rng.standard_normal(251))
    t = contact_trace(tmp_path / "t.csv", force, np.abs(pen), 1e-4 * rng.standard_normal(251))
    out = tmp_path / "fit.toml"
    for args in ((), ("--out", out)):
        res = run_cli("fit-contact", t, *args)
        assert res.code == 1 and len(res.err.strip().splitlines()) == 1
        assert "so k and c describe nothing" in res.err
    assert not out.exists()


def test_a_fit_with_an_infinite_stiffness_is_not_written(run_cli, tmp_path):
    # a subnormal penetration: F / delta overflows, and fit-contact --out wrote k = inf
    t = contact_trace(tmp_path / "t.csv", np.full(251, 150.0), np.full(251, 1e-320),
                      np.zeros(251))
    out = tmp_path / "fit.toml"
    with warnings.catch_warnings(record=True) as caught:  # numpy's overflow warnings, too
        warnings.simplefilter("always")
        res = run_cli("fit-contact", t, "--out", out)
    assert [str(w.message) for w in caught] == []
    assert res.code == 1 and res.err == (
        f"berth: computation failed: {t}: the ratio fit of eq. (12) of clamp sx gives "
        "k = inf N/m, c = inf N s/m: not finite\n")
    assert not out.exists()


def test_calibrate_refuses_a_fitted_contact_law_that_is_not_finite(run_cli, tmp_path):
    t = contact_trace(tmp_path / "t.csv", np.full(251, 150.0), np.full(251, 1e-320),
                      np.zeros(251))
    res = run_cli("calibrate", t, "--particles", "2", "--iterations", "1", "--no-polish")
    assert_user_error(res)
    assert res.err.strip() == (f"berth: error: {t}: the ratio fit of eq. (12) of clamp sx gives "
                               "k = inf N/m, c = inf N s/m: not finite: not a fit of the contact "
                               "law; give it in --params [contact]")


def test_a_good_fit_is_written_without_a_word(run_cli, tmp_path):
    out = tmp_path / "fit.toml"
    res = run_cli("fit-contact", MB_1MMS, "--out", out)
    assert res.code == 0 and "warning" not in res.err
    law = tomllib.loads(out.read_text())["contact"]
    assert abs(law["k_sx"] / 3.3682e7 - 1) < 0.01


def test_calibrate_refuses_to_hold_a_contact_fit_that_is_not_a_fit(run_cli, tmp_path):
    force = np.zeros(251)
    force[100] = 150.0
    t = contact_trace(tmp_path / "t.csv", force, np.full(251, 4.5e-6), np.zeros(251))
    res = run_cli("calibrate", t, "--particles", "2", "--iterations", "1", "--no-polish")
    assert_user_error(res)
    assert res.err.strip() == (f"berth: error: {t}: clamp sx: fitted from 1 contact sample(s), "
                               "fewer than 3: not a fit of the contact law; give it in --params "
                               "[contact]")


def test_a_non_finite_result_is_a_failed_computation_not_invalid_json(run_cli):
    # --mu 1e308 overflows the mean motion; --json then raised "Out of range float values"
    res = run_cli("orbit", "propagate", "--state", "-100,0,0,0,0,0", "--t", "0,600", "--a",
                  "7000", "--mu", "1e308", "--json")
    assert res.code == 1 and res.out == ""
    assert res.err.strip() == ("berth: computation failed: orbit propagate: the state at t = 0 s "
                               "is not finite (overflow: --mu 1e+308 m^3/s^2, --a-km 7000?)")
