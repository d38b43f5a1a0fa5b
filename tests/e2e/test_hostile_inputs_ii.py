"""Hostile input II (items 4 to 6): bounded work, no traceback, nothing wrong accepted.

Each test is one finding of the independent campaign (or of benchmarks/fuzz_limits.py), with
the exact outcome: a run that would hang is bounded and refused in one line, a resource limit
that a native library would crash on is refused up front, an edited campaign folder is refused
naming what no longer matches what ``berth campaign generate`` recorded.
"""

from __future__ import annotations

import os
import resource
import subprocess
import sys
from pathlib import Path

import pytest
from conftest import assert_user_error

from berthcli.io.config import bundled

REPO = Path(__file__).resolve().parents[2]
MB_1MMS = bundled("reference_data/mb_1mms.csv")
MB_1MMS_LONG = bundled("reference_data/mb_1mms_long.csv")
FREE_PARAMS = bundled("configs/calibrated_free_joint.toml")
FREE_SCENARIO = bundled("configs/free_running.toml")


def berth_limited(args: list[object], cwd: Path, address_space: int | None = None,
                  timeout: float = 300.0, env: dict[str, str] | None = None
                  ) -> subprocess.CompletedProcess:
    """``python -m berthcli ARGS`` in a child under an address-space limit (bytes)."""

    def limit() -> None:
        if address_space is not None:
            resource.setrlimit(resource.RLIMIT_AS, (address_space, address_space))

    return subprocess.run([sys.executable, "-m", "berthcli", *map(str, args)], cwd=cwd,
                          capture_output=True, text=True, timeout=timeout, preexec_fn=limit,
                          env=env)


def assert_one_line(proc: subprocess.CompletedProcess, code: int, *fragments: str) -> None:
    lines = proc.stderr.strip().splitlines()
    assert proc.returncode == code, (proc.returncode, proc.stderr[-2000:])
    assert len(lines) == 1 and "Traceback" not in proc.stderr, proc.stderr[-2000:]
    for fragment in fragments:
        assert fragment in lines[0], (fragment, lines[0])


# --------------------------------------------------------------------------------------------
# item 4: resource limits
# --------------------------------------------------------------------------------------------
def test_blas_runs_one_thread_under_a_memory_limit_unless_told_otherwise():
    # each OpenBLAS thread maps a 32 MiB buffer at load and retries a failed one for ever;
    # without a limit the default stays (the shipped calibrations' last bits depend on it)
    env = {k: v for k, v in os.environ.items() if k not in ("OPENBLAS_NUM_THREADS",
                                                            "MKL_NUM_THREADS")}
    code = "import os, berthcli; print(os.environ.get('OPENBLAS_NUM_THREADS'))"

    def child(limit: bool, **extra: str) -> str:
        def preexec() -> None:
            if limit:
                resource.setrlimit(resource.RLIMIT_AS, (8 << 30, 8 << 30))

        return subprocess.run([sys.executable, "-c", code], env={**env, **extra},
                              capture_output=True, text=True, preexec_fn=preexec).stdout.strip()

    assert child(limit=True) == "1"
    assert child(limit=True, OPENBLAS_NUM_THREADS="3") == "3"
    assert child(limit=False) == "None"


@pytest.mark.parametrize("args", [
    ("simulate", "--trace", MB_1MMS, "--out", "sim.csv", "--json"),
    ("calibrate", MB_1MMS, "--iterations", "1", "--particles", "2", "--no-polish"),
])  # fmt: skip
def test_a_low_address_space_limit_is_one_line_not_a_hang(tmp_path, args):
    # under ulimit -v 450000 OpenBLAS hung in blas_thread_init; elsewhere a MemoryError or
    # ImportError traceback, LLVM aborting, a segfault
    proc = berth_limited(list(args), tmp_path, address_space=450_000 * 1024)
    assert_one_line(proc, 1, "berth: computation failed: out of memory while ",
                    "the address-space limit is 439 MiB (ulimit -v); this needs at least 1 GiB")
    assert not (tmp_path / "sim.csv").exists()


@pytest.mark.parametrize(("args", "floor"), [
    # --substeps' limit lives in berthcli.integrate.fixed: parsing it loaded numba (exit 2,
    # "Could not find/load shared object file 'libllvmlite.so'")
    (("simulate", "--trace", MB_1MMS, "--substeps", "5", "--out", "sim.csv"), "1 GiB"),
    (("fit-contact", MB_1MMS), "384 MiB"),  # an ImportError traceback (scipy.special)
])  # fmt: skip
def test_a_command_below_its_floor_stops_before_its_options_load_libraries(tmp_path, args,
                                                                           floor):
    proc = berth_limited(list(args), tmp_path, address_space=200 << 20)
    assert_one_line(proc, 1, f"out of memory while starting berth {args[0]}: the address-space "
                             f"limit is 200 MiB (ulimit -v); this needs at least {floor}")
    helped = berth_limited([args[0], "--help"], tmp_path, address_space=200 << 20)
    assert helped.returncode == 0 and helped.stdout.startswith(f"Usage: berth {args[0]}")


@pytest.mark.parametrize("size", [1024, 0])
def test_a_write_that_fails_is_the_only_line(tmp_path, size):
    # the contact note was printed before the write failed: two lines; with no file at all
    # numba's parallel layer could not make its semaphore and warned in eight more
    def small_files() -> None:
        resource.setrlimit(resource.RLIMIT_FSIZE, (size, size))

    proc = subprocess.run([sys.executable, "-m", "berthcli", "calibrate", str(MB_1MMS),
                           "--iterations", "1", "--particles", "2", "--no-polish", "--out",
                           "p.toml"], cwd=tmp_path, capture_output=True, text=True,
                          preexec_fn=small_files, timeout=300)
    assert_one_line(proc, 2, "File too large")


def test_a_trace_too_large_for_the_limit_is_refused_before_it_is_read(monkeypatch):
    from berthcli import memory
    from berthcli.errors import ComputationError
    from berthcli.io.traces import read_trace

    used = memory.address_space_used()
    assert used is not None
    # room for the interpreter and the reserve, not for the 251 x 25 table and its columns
    monkeypatch.setattr(memory, "address_space_limit", lambda: used + memory.READ_RESERVE + 50_000)
    with pytest.raises(ComputationError) as exc:
        read_trace(MB_1MMS)
    assert str(exc.value).startswith(
        f"out of memory while reading {MB_1MMS} (251 rows x 25 columns: the table and its "
        "columns): it needs 98 KiB, and the address-space limit ")


def test_an_import_too_large_for_the_limit_is_refused_before_it_is_parsed(monkeypatch):
    from berthcli import memory
    from berthcli.errors import ComputationError
    from berthcli.io.importer import import_trace

    used = memory.address_space_used()
    assert used is not None
    monkeypatch.setattr(memory, "address_space_limit", lambda: used + memory.READ_RESERVE + 50_000)
    with pytest.raises(ComputationError, match=f"^out of memory while reading {MB_1MMS} "):
        import_trace(MB_1MMS)


def test_a_memory_error_is_one_line_naming_the_limit():
    from berthcli.memory import memory_guard, out_of_memory

    assert out_of_memory(ValueError("x"), "x") is None
    assert out_of_memory(OSError(12, "Cannot allocate memory"), "x") is not None
    assert out_of_memory(ImportError("libfoo.so: failed to map segment from shared object"),
                         "x") is not None
    with pytest.raises(Exception) as exc:
        with memory_guard("simulating"):
            raise MemoryError
    assert type(exc.value).__name__ == "ComputationError"
    assert str(exc.value).startswith("out of memory while simulating (")


# --------------------------------------------------------------------------------------------
# item 4: bounded work
# --------------------------------------------------------------------------------------------
def test_a_two_body_span_beyond_the_bound_is_refused(run_cli):
    # ran until killed: DOP853 over 1.7e8 orbits
    res = run_cli("orbit", "propagate", "--state", "-100,0,0,0,0,0", "--times", "0,1e12",
                  "--a", "7000", "--model", "two-body", "--json")
    assert_user_error(res, "--times: t = 1e+12 s is 1.72e+08 orbits of the target from t0 "
                           "(period 5828.52 s); the two-body reference propagates at most 1000 "
                           "orbits")
    res = run_cli("orbit", "propagate", "--state", "-100,0,0,0,0,0", "--times", "0,-6e6",
                  "--a", "7000", "--model", "two-body")
    assert_user_error(res, "--times: t = -6e+06 s is 1.03e+03 orbits")


FIXED = ("simulate", "--solver", "fixed", "--params", FREE_PARAMS, "--scenario", FREE_SCENARIO,
         "--trace", MB_1MMS_LONG)  # fmt: skip


def test_a_fixed_step_below_the_floor_is_refused(run_cli, tmp_path):
    # 1e-300 overflowed the step count: exit 0, "steps": -9223372036854775807, nothing run
    for step in ("1e-300", "1e-12", "9e-7"):
        res = run_cli(*FIXED, "--step", step, "--out", tmp_path / "f.csv", "--json")
        assert_user_error(res, f"--step: {float(step):g} s is below the floor of 1e-06 s")
    assert not (tmp_path / "f.csv").exists()


def test_fixed_substeps_over_the_span_are_bounded_by_the_work_budget(run_cli, tmp_path):
    res = run_cli(*FIXED, "--step", "1e-6", "--substeps", "10000", "--out", tmp_path / "f.csv")
    assert_user_error(res, "--step 1e-06 with --substeps 10000: 5e+09 RK4 substeps over the run "
                           "(0.5 s); the work budget is 1e+08 substeps")


@pytest.mark.parametrize(("extra", "why"), [
    (("--step", "1e-300"), "--step: 1e-300 s is below the floor of 1e-06 s"),  # a ValueError
    (("--step", "1e-5", "--substeps", "10000"), "5e+08 RK4 substeps over the accuracy window"),
    (("--step", "1e-5", "--substeps", "20", "--steps", "10000000"),
     "2e+08 RK4 substeps over the 10000000 timed steps (100 s)"),
    (("--steps", "100000000"), "--steps: must be <= 10000000, got 100000000"),  # ~22 min
])  # fmt: skip
def test_realtime_steps_are_bounded_by_the_work_budget(run_cli, extra, why):
    res = run_cli("realtime", "--params", FREE_PARAMS, "--scenario", FREE_SCENARIO, *extra)
    assert_user_error(res, why)


def test_the_budget_leaves_the_default_run_alone():
    from berthcli.integrate import fixed

    fixed.check_settings(fixed.DEFAULT_STEP, fixed.DEFAULT_SUBSTEPS, 3600.0)  # an hour at 1 kHz
    with pytest.raises(Exception, match="work budget"):
        fixed.check_settings(fixed.DEFAULT_STEP, fixed.DEFAULT_SUBSTEPS, 10_001.0)


def mission_with(tmp_path: Path, old: str, new: str) -> Path:
    """configs/mission_leo.toml with one line replaced, its scenario and params paths made
    absolute."""
    source = bundled("configs/mission_leo.toml")
    text = source.read_text()
    assert old in text, old
    text = text.replace(old, new)
    for name in ("paper_1mms.toml", "calibrated_free_joint.toml"):
        text = text.replace(f'"{name}"', f'"{source.parent / name}"')
    path = tmp_path / "mission.toml"
    path.write_text(text)
    return path


@pytest.mark.parametrize(("start", "shown"), [
    ("[3e20, 1e20, -1e20]", "[3e+20, 1e+20, -1e+20] is 3.317e+20 m"),  # scipy brentq ValueError
    ("[1e9, 1e9, 1e9]", "is 1.732e+09 m"),  # accepted: a 'mission' from beyond the orbit
])  # fmt: skip
def test_an_approach_start_beyond_the_linear_models_reach_is_refused(run_cli, tmp_path, start,
                                                                      shown):
    m = mission_with(tmp_path, "start = [-100.0, 0.0, 0.0]", f"start = {start}")
    res = run_cli("mission", "--scenario", m, "--out", tmp_path / "out")
    assert_user_error(res, f"{m}: [approach] start: ", shown, "from the target; the approach "
                           "stays within 6.778e+04 m (0.01 of the periapsis radius")
    assert not (tmp_path / "out").exists()


def test_a_two_body_mission_beyond_the_bound_is_refused(run_cli, tmp_path):
    m = mission_with(tmp_path, 'truth = "hcw"', 'truth = "two-body"')
    text = m.read_text().replace("leg_times = [900.0, 700.0, 500.0, 300.0]",
                                 "leg_times = [9e9, 700.0, 500.0, 300.0]")
    m.write_text(text.replace("sample_dt = 5.0", "sample_dt = 1e5"))
    res = run_cli("mission", "--scenario", m, "--out", tmp_path / "out")
    assert_user_error(res, f"{m}: [approach] leg_times: the legs and holds: t = 9e+09 s is "
                           "1.62e+06 orbits of the target from t0")


# --------------------------------------------------------------------------------------------
# item 6: one whitespace policy for every number read as text (docs/formats.md, "Numbers")
# --------------------------------------------------------------------------------------------
def cell_edited(path: Path, row: int, column: str, text: str) -> Path:
    """mb_1mms.csv with one cell replaced (``row`` as in messages: 1 is the header)."""
    lines = MB_1MMS.read_text().splitlines()
    cells = lines[row - 1].split(",")
    cells[lines[0].split(",").index(column)] = text
    lines[row - 1] = ",".join(cells)
    path.write_text("\n".join(lines) + "\n")
    return path


@pytest.mark.parametrize("cell", ["\t1e-3", "1e-3 ", " \t1e-3\t "])
def test_spaces_and_tabs_around_a_trace_cell_are_read_as_the_number(tmp_path, cell):
    # the typed fast path and the row-by-row reader alike
    from berthcli.io import traces

    t = cell_edited(tmp_path / "t.csv", 8, "chaser_z", cell)
    assert traces.read_trace(t).data["chaser_z"][6] == 1e-3
    names, offset = traces._read_header(t)
    rows = traces._read_rows(t, offset, names, 251)
    assert rows[6, names.index("chaser_z")] == 1e-3


@pytest.mark.parametrize(("cell", "named"), [
    ("\u00a01e-3", "U+00A0 (no-break space)"),
    ("1e-3\u2003", "U+2003 (em space)"),
    ("1e-3\x0b", "U+000B (a control character)"),
])  # fmt: skip
def test_other_whitespace_in_a_trace_cell_is_refused_naming_it(run_cli, tmp_path, cell, named):
    t = cell_edited(tmp_path / "t.csv", 8, "chaser_z", cell)
    res = run_cli("fit-contact", t, "--json")
    assert_user_error(res, f"{t}: row 8, column chaser_z: {cell!r} is not a number (it holds "
                           f"{named}: only spaces and tabs may surround a number)")


def test_a_command_line_number_follows_the_same_rule(run_cli, tmp_path):
    # main refused ' 1e-8' for --alpha ("spaces around it") but read '0,\xa0600' for --times
    res = run_cli("orbit", "propagate", "--state", "-100, 0, 0, 0, 0, 0", "--times",
                  "0,\t600 ", "--a", " 7000", "--json")
    assert res.code == 0, res.err
    res = run_cli("orbit", "propagate", "--state", "-100,0,0,0,0,0", "--times", "0,\u00a0600",
                  "--a", "7000")
    assert_user_error(res, "--times: expected comma-separated numbers; number 2: '\\xa0600' is "
                           "not a number (it holds U+00A0 (no-break space)")
    res = run_cli("fit-contact", MB_1MMS, "--alpha", " 6.17e-8\t", "--json")
    assert res.code == 0, res.err


def test_an_imported_cell_follows_the_same_rule(run_cli, tmp_path):
    # the importer stripped any Unicode whitespace: a no-break space was read as nothing
    src = cell_edited(tmp_path / "src.csv", 8, "chaser_z", "1e-3\u00a0")
    res = run_cli("import", src, "--out", tmp_path / "out.csv")
    assert_user_error(res, f"{src}: row 8, column 'chaser_z': '1e-3\\xa0' is not a number (it "
                           "holds U+00A0 (no-break space)")
    spaced = cell_edited(tmp_path / "spaced.csv", 8, "chaser_z", " 1e-3\t")
    res = run_cli("import", spaced, "--out", tmp_path / "out.csv")
    assert res.code == 0, res.err


def test_a_whitespace_delimited_import_splits_on_spaces_and_tabs_only(run_cli, tmp_path):
    # str.split() took the no-break space before a number for a separator: read silently
    lines = MB_1MMS.read_text().splitlines()
    rows = [" ".join(line.split(",")) for line in lines]
    rows[7] = rows[7].replace(" ", " \u00a0", 1)
    src = tmp_path / "src.txt"
    src.write_text("\n".join(rows) + "\n")
    m = tmp_path / "map.toml"
    m.write_text('[csv]\ndelimiter = "whitespace"\n')
    res = run_cli("import", src, "--map", m, "--out", tmp_path / "out.csv")
    assert_user_error(res, f"{src}: row 8, ", "is not a number (it holds U+00A0 (no-break space)")


# --------------------------------------------------------------------------------------------
# item 5: tracebacks in the readers of user files
# --------------------------------------------------------------------------------------------
def sidecar_with(tmp_path: Path, key: str, value: object) -> Path:
    """mb_1mms.csv and its sidecar with ``key`` set to ``value``."""
    import json
    import shutil

    t = tmp_path / "t.csv"
    shutil.copy(MB_1MMS, t)
    meta = json.loads(MB_1MMS.with_name("mb_1mms.meta.json").read_text())
    meta[key] = value
    t.with_name("t.meta.json").write_text(json.dumps(meta))
    return t


@pytest.mark.parametrize(("key", "value", "why"), [
    ("derived", [1], "derived: must be an object, got an array"),  # AttributeError
    ("derived", {"pen_rate_sx": 5}, "derived.pen_rate_sx: must be an object, got a number"),
    ("derived", {"pen_rate_sx": {"r2_estimate": "high"}},
     "derived.pen_rate_sx.r2_estimate: must be a number, got text"),  # format ValueError
    ("derived", {"pen_sx": {}}, "derived: 'pen_sx' is not one of pen_rate_sx, pen_rate_dx"),
    ("mapping", {"fn_sx": {"unit": 3}}, "mapping.fn_sx.unit: must be text, got a number"),
    ("campaign", {"case": ["c"]}, "campaign.case: must be text, got an array"),
])  # fmt: skip
def test_a_sidecar_record_of_the_wrong_shape_is_refused_naming_it(run_cli, tmp_path, key, value,
                                                                    why):
    t = sidecar_with(tmp_path, key, value)
    assert_user_error(run_cli("fit-contact", t, "--json"), f"{t.with_name('t.meta.json')}: {why}")


def test_a_sidecar_scenario_no_file_system_holds_is_no_scenario(run_cli, tmp_path):
    # bundled() asked the file system about a 300-byte name: "File name too long", exit 2,
    # naming configs/xxx...toml, a path the user never gave
    t = sidecar_with(tmp_path, "scenario", {"file": "x" * 300 + ".toml"})
    res = run_cli("fit-contact", t, "--json")
    assert res.code == 0, res.err


@pytest.mark.parametrize(("derive", "why"), [
    ("window = 249\npolyorder = 248", "[derive] window: must be <= 101, got 249"),  # ValueError
    ("window = 101\npolyorder = 100", "[derive] polyorder: must be <= 7, got 100"),
    ("polyorder = 8", "[derive] polyorder: must be <= 7, got 8"),
])  # fmt: skip
def test_the_derive_rules_are_the_differentiators(run_cli, tmp_path, derive, why):
    lines = MB_1MMS.read_text().splitlines()
    keep = [j for j, h in enumerate(lines[0].split(",")) if not h.startswith("pen_rate")]
    src = tmp_path / "src.csv"
    src.write_text("\n".join(",".join(line.split(",")[j] for j in keep) for line in lines) + "\n")
    m = tmp_path / "map.toml"
    m.write_text(f"[derive]\n{derive}\n")
    assert_user_error(run_cli("import", src, "--map", m, "--out", tmp_path / "o.csv"),
                      f"{m}: {why}")


@pytest.mark.parametrize(("out", "shown"), [("", "'.'"), (".", "'.'"), ("/", "'/'")])
def test_calibrate_out_that_names_no_file_is_refused(run_cli, out, shown):
    # ValueError: PosixPath('.') has an empty name
    res = run_cli("calibrate", MB_1MMS, "--iterations", "1", "--particles", "2", "--no-polish",
                  "--out", out)
    assert_user_error(res, f"--out: {shown} names a folder, not a parameter file")


# --------------------------------------------------------------------------------------------
# items 5 and 6: a campaign folder is held to what berth campaign generate recorded
# --------------------------------------------------------------------------------------------
@pytest.fixture(scope="module")
def campaign_folder(tmp_path_factory):
    """A 3-case campaign of 5 ms each, generated once: (campaign TOML, folder)."""
    pytest.importorskip("mujoco")
    pytest.importorskip("distributed")
    from berthcli import api

    root = tmp_path_factory.mktemp("campaign")
    toml = root / "campaign.toml"
    toml.write_text(f'scenario = "{bundled("configs/paper_3mms.toml")}"\ndesign = "grid"\n'
                    "seed = 7\nduration = 0.005\n[factors]\nspeed = [0.001, 0.003, 0.005]\n"
                    "preload = [150.0]\n")
    api.campaign_generate(toml, root / "camp", workers=1)
    return toml, root / "camp"


def edited(campaign_folder, tmp_path: Path) -> Path:
    import shutil

    folder = tmp_path / "camp"
    shutil.copytree(campaign_folder[1], folder)
    return folder


def manifest_lines(folder: Path) -> list[str]:
    return (folder / "manifest.csv").read_text().splitlines()


def write_manifest(folder: Path, lines: list[str]) -> None:
    (folder / "manifest.csv").write_text("\n".join(lines) + "\n")


def test_an_unedited_campaign_is_scored(run_cli, campaign_folder, tmp_path):
    import json

    folder = edited(campaign_folder, tmp_path)
    res = run_cli("campaign", "validate", folder, "--json")
    assert res.code == 0, res.err
    cases = json.loads(res.out)["cases"]
    assert [c["status"] for c in cases] == ["ok"] * 3


def test_manifest_edits_are_refused_naming_row_and_column(run_cli, campaign_folder, tmp_path):
    folder = edited(campaign_folder, tmp_path)
    m = folder / "manifest.csv"
    lines = manifest_lines(folder)
    edits = {
        # ValueError: could not convert string to float: 'fast'
        "fast": ([lines[0], lines[1].replace("case_000,0.001", "case_000,fast"), *lines[2:]],
                 f"{m}: row 2 (case_000), column speed: 'fast' is not a number"),
        # scored at the edited speed without a word
        "speed": ([lines[0], lines[1].replace("case_000,0.001", "case_000,0.002"), *lines[2:]],
                  f"{m}: row 2 (case_000), column speed: 0.002 but campaign.json records 0.001"),
        # KeyError: 'case_00x'
        "renamed": ([lines[0], lines[1].replace("case_000,", "case_00x,", 1), *lines[2:]],
                    f"{m}: row 2: case 'case_00x' is not a case of campaign.json (renamed?)"),
        "duplicated": ([lines[0], lines[1], lines[1], *lines[3:]],
                       f"{m}: row 3: case case_000 appears twice (rows 2 and 3)"),
        "dropped": ([lines[0], *lines[2:]], f"{m}: no row for case_000, yet case_000.csv is in "
                                            "the folder"),
        "sha256": ([lines[0], lines[1].replace(lines[1].split(",")[5], "0" * 64), *lines[2:]],
                   f"{m}: row 2 (case_000): case_000.csv has sha256 "),
        "outside": ([lines[0], lines[1].replace(",case_000.csv,", ",../x.csv,"), *lines[2:]],
                    f"{m}: row 2 (case_000), column trace: '../x.csv', but the case's trace is "
                    "case_000.csv in the campaign folder"),
        "failed": ([lines[0], lines[1].replace(",ok,", ",failed,"), *lines[2:]],
                   f"{m}: row 2 (case_000): a failed case has an error and no trace"),
        "width": ([lines[0], lines[1] + ",extra", *lines[2:]],
                  f"{m}: row 2: 9 fields, but the header (row 1) names 8 columns"),
    }
    for name, (new, why) in edits.items():
        write_manifest(folder, new)
        res = run_cli("campaign", "validate", folder, "--json")
        assert_user_error(res, why)
        assert res.err.startswith("berth: error: "), name
    write_manifest(folder, lines)
    assert run_cli("campaign", "validate", folder, "--json").code == 0


def test_a_trace_changed_or_linked_from_outside_is_refused(run_cli, campaign_folder, tmp_path):
    folder = edited(campaign_folder, tmp_path)
    trace = folder / "case_001.csv"
    original = trace.read_bytes()
    lines = trace.read_text().splitlines()
    lines[5] = lines[5].replace("0.", "1.", 1)
    trace.write_text("\n".join(lines) + "\n")  # still a valid trace, another one
    res = run_cli("campaign", "validate", folder, "--json")
    assert_user_error(res, f"{folder / 'manifest.csv'}: row 3 (case_001): case_001.csv has "
                           "sha256 ", "the trace changed after berth campaign generate wrote it")
    outside = tmp_path / "elsewhere.csv"
    outside.write_bytes(original)
    trace.unlink()
    trace.symlink_to(outside)  # the same bytes, from outside the folder
    res = run_cli("campaign", "validate", folder, "--json")
    assert_user_error(res, f"{trace}: lies outside the campaign folder {folder} (it resolves "
                           f"to {outside})")


def test_a_swapped_sidecar_is_refused(run_cli, campaign_folder, tmp_path):
    import shutil

    folder = edited(campaign_folder, tmp_path)
    shutil.copy(folder / "case_000.meta.json", folder / "case_001.meta.json")
    res = run_cli("campaign", "validate", folder, "--json")
    # the sidecar's csv_sha256 (written since the safe writes) names the CSV it belongs to
    assert_user_error(res, f"{folder / 'case_001.meta.json'}: csv_sha256 is not that of "
                           f"{folder / 'case_001.csv'}")


@pytest.mark.parametrize(("edit", "why"), [
    (lambda r: r.update(notes="edited by hand") or r, None),  # a key validate does not read
    (lambda r: r["cases"][1]["factors"].update(speed=0.005) or r,
     "fingerprint: does not match the record's scenario_sha256, duration and cases"),
    (lambda r: r["cases"][1].update(case="case_009") or r,
     "cases[1]: must be the case case_001 of the design, got 'case_009'"),
    (lambda r: r.update(duration=1e300) or r, "duration: must be a number of seconds in (0, 10]"),
    (lambda r: r.update(cases={}) or r, "cases: must be a list of 1 to 10000 cases"),
    (lambda r: r["cases"][0]["factors"].update(speed="fast") or r,
     "cases[0].factors.speed: must be a number, got 'fast'"),
    # the envelope report indexes the design's factors: a KeyError / ValueError in the report
    (lambda r: r["factors"].update(speed=[0.001]) or r,
     "cases[1].factors.speed: 0.003 is not of the design's factors.speed [0.001]"),
    (lambda r: r.update(design="lhs") or r,
     "factors.speed: must be [low, high], got [0.001, 0.003, 0.005]"),
])  # fmt: skip
def test_campaign_json_edits_are_refused_naming_the_key(run_cli, campaign_folder, tmp_path, edit,
                                                       why):
    import json

    folder = edited(campaign_folder, tmp_path)
    record = folder / "campaign.json"
    record.write_text(json.dumps(edit(json.loads(record.read_text()))))
    res = run_cli("campaign", "validate", folder, "--out", tmp_path / "report", "--json")
    if why is None:
        assert res.code == 0, res.err
    else:
        assert_user_error(res, f"{record}: {why}")


def test_a_deeply_nested_campaign_json_is_one_line(run_cli, campaign_folder, tmp_path):
    # RecursionError, in validate and in a generate re-run alike
    folder = edited(campaign_folder, tmp_path)
    record = folder / "campaign.json"
    record.write_text(record.read_text().rstrip()[:-1] + ', "x": ' + "[" * 100_000
                      + "]" * 100_000 + "}")
    assert_user_error(run_cli("campaign", "validate", folder),
                      f"{record}: nested more than 64 levels deep")
    assert_user_error(run_cli("campaign", "generate", campaign_folder[0], "--out", folder,
                              "--workers", "1"), f"{record}: nested more than 64 levels deep")


def test_a_scenario_changed_since_generation_is_refused(run_cli, campaign_folder, tmp_path):
    import json
    import shutil

    folder = edited(campaign_folder, tmp_path)
    record = folder / "campaign.json"
    data = json.loads(record.read_text())
    shutil.copytree(Path(data["scenario"]).parent, tmp_path / "configs")  # its params beside
    scenario = tmp_path / "configs" / "paper_3mms.toml"
    data["scenario"] = str(scenario)  # a key outside the fingerprint: the path may move
    record.write_text(json.dumps(data))
    assert run_cli("campaign", "validate", folder, "--json").code == 0
    scenario.write_text(scenario.read_text() + "\n# edited\n")
    res = run_cli("campaign", "validate", folder, "--json")
    assert_user_error(res, f"{record}: scenario: {scenario} has changed since the campaign was "
                           "generated from it")
    assert run_cli("campaign", "validate", folder, "--scenario", scenario, "--json").code == 0


# --------------------------------------------------------------------------------------------
# item 6: a calibration search that no kernel could integrate
# --------------------------------------------------------------------------------------------
def scenario_with(tmp_path: Path, old: str, new: str) -> Path:
    """configs/paper_1mms.toml with one line replaced, its relative paths made absolute."""
    source = bundled("configs/paper_1mms.toml")
    text = source.read_text()
    assert old in text, old
    text = text.replace(old, new)
    for rel in ("../reference_data/", "calibrated_"):
        text = text.replace(f'"{rel}', f'"{source.parent / rel}')
    path = tmp_path / "s.toml"
    path.write_text(text)
    return path


@pytest.mark.parametrize(("scale", "shown"), [("1e300", "2e+300"), ("1e308", "inf")])
def test_a_calibration_scale_beyond_any_arm_is_refused(run_cli, tmp_path, scale, shown):
    # 1e308: OverflowError in pyswarms' swarm generator; 1e300: numpy overflow warnings
    s = scenario_with(tmp_path, "scale = 1.0e5", f"scale = {scale}")
    res = run_cli("calibrate", MB_1MMS, "--scenario", s, "--iterations", "2", "--particles", "4")
    assert_user_error(res, f"{s}: [calibration] scale: the search reaches scale x upper = "
                           f"{shown} (N/m, N s/m); at most 1e+12")


def test_extended_bounds_beyond_any_arm_are_refused(run_cli, tmp_path):
    s = scenario_with(tmp_path, "K_t = [1.0e3, 1.0e7]", "K_t = [1.0e3, 1.0e300]")
    res = run_cli("calibrate", MB_1MMS, "--scenario", s, "--iterations", "2", "--particles", "4")
    assert_user_error(res, f"{s}: [extended.bounds] K_t: upper bound 1e+300 is beyond 1e+12")


# --------------------------------------------------------------------------------------------
# item 5: the convergence history beside a parameter file
# --------------------------------------------------------------------------------------------
@pytest.mark.parametrize(("history", "why"), [
    (b"iteration,best_cost,mean_pbest_cost\n", "no iterations after the header"),  # raw warning
    (b"iteration,best_cost,mean_pbest_cost\n1,nan,2\n", "row 2: 'nan' is not finite"),  # drawn
    (b"iteration,best_cost,mean_pbest_cost\n1,-5,2\n", "row 2: a cost below 0 (-5)"),
    (b"iteration,best_cost,mean_pbest_cost\n2,1,1\n", "row 2: iteration 2, expected 1"),
    (bytes(range(128, 256)), "'utf-8' codec can't decode byte 0x80"),
])  # fmt: skip
def test_a_convergence_history_is_read_strictly(run_cli, tmp_path, history, why):
    import shutil

    params = tmp_path / "calibrated_1mms.toml"
    shutil.copy(bundled("configs/calibrated_1mms.toml"), params)
    h = tmp_path / "calibrated_1mms.history.csv"
    h.write_bytes(history)
    res = run_cli("validate", "--params", params, "--solvers", "kernel", "--repeats", "1",
                  "--out", tmp_path / "report")
    assert_user_error(res, f"{h}: not a convergence history: {why}")


# --------------------------------------------------------------------------------------------
# item 5: stdout closed
# --------------------------------------------------------------------------------------------
@pytest.mark.parametrize("args", [
    ("fit-contact", MB_1MMS, "--json"),
    ("fit-contact", MB_1MMS),
    ("simulate", "--trace", MB_1MMS, "--out", "sim.csv", "--json"),
])  # fmt: skip
def test_a_closed_stdout_is_one_line_not_an_attribute_error(tmp_path, args):
    # 1>&-: Python sets sys.stdout to None; sys.stdout.write was an AttributeError traceback.
    # A stdout fault is not the user's input: exit 1 (docs/cli.md, exit codes)
    proc = subprocess.run([sys.executable, "-m", "berthcli", *map(str, args)], cwd=tmp_path,
                          stderr=subprocess.PIPE, text=True, preexec_fn=lambda: os.close(1),
                          timeout=300)
    assert_one_line(proc, 1, "berth: error: stdout: cannot write the result: it is closed; no "
                             "output file was written or changed")
