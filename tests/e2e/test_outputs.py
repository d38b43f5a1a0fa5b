"""Outputs never destroy inputs, file system faults are one line, and kill -9 at any moment
leaves either the old or the new complete set of outputs."""

from __future__ import annotations

import errno
import json
import os
import re
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from conftest import assert_user_error

from berthcli.io import traces

ROOT = Path(__file__).resolve().parents[2]
MB = ROOT / "reference_data/mb_1mms.csv"


@pytest.fixture
def trace_copy(tmp_path) -> Path:
    path = tmp_path / "in" / "mb.csv"
    path.parent.mkdir()
    shutil.copy(MB, path)
    shutil.copy(MB.with_name("mb_1mms.meta.json"), path.with_name("mb.meta.json"))
    return path


def simulate(run_cli, trace: Path, out) -> object:
    return run_cli("simulate", "--trace", trace, "--t-end", "6.98", "--out", out)


def test_an_output_that_is_an_input_is_refused(run_cli, trace_copy, tmp_path):
    """simulate --out equal to --trace overwrote the reference."""
    before = trace_copy.read_bytes()
    assert_user_error(simulate(run_cli, trace_copy, trace_copy), "--out",
                      "is also an input of this command")
    assert trace_copy.read_bytes() == before
    cal = run_cli("calibrate", trace_copy, "--iterations", "2", "--out", trace_copy)
    assert_user_error(cal, "--out", "is also an input")
    assert trace_copy.read_bytes() == before
    assert sorted(p.name for p in trace_copy.parent.iterdir()) == ["mb.csv", "mb.meta.json"]


@pytest.mark.parametrize("case", ["folder", "below a file", "parent loop", "nul byte",
                                  "read-only"])
def test_bad_destinations_are_one_line(run_cli, trace_copy, tmp_path, case):
    if case == "folder":
        out, fragment = tmp_path, "is a folder"
    elif case == "below a file":
        (tmp_path / "file").write_text("x")
        out, fragment = tmp_path / "file" / "sim.csv", "is not a folder"
    elif case == "parent loop":
        (tmp_path / "loop").symlink_to(tmp_path / "loop")
        out, fragment = tmp_path / "loop" / "sim.csv", "loop"
    elif case == "nul byte":
        out, fragment = f"{tmp_path}/a\0b.csv", "null byte"
    else:  # /sys is mounted read-only, even for root
        if os.access("/sys", os.W_OK) and not Path("/sys/kernel").is_dir():
            pytest.skip("no read-only file system to write to")
        out, fragment = "/sys/berth-sim.csv", "/sys"
    r = simulate(run_cli, trace_copy, out)
    assert_user_error(r, "--out" if case != "read-only" else "", fragment)


def test_a_full_disk_is_one_line_and_leaves_nothing(run_cli, trace_copy, tmp_path, monkeypatch):
    def full(path, data, layout=None):
        Path(path).write_text("t,chaser_x\n1,")
        raise OSError(errno.ENOSPC, "No space left on device", str(path))

    monkeypatch.setattr(traces, "write_csv", full)
    out = tmp_path / "sim.csv"
    r = simulate(run_cli, trace_copy, out)
    assert_user_error(r, "No space left on device")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["in"]


def test_a_long_legal_name_is_written(run_cli, trace_copy, tmp_path):
    """A 245-character name once failed: the temporary's prefix pushed it past 255."""
    out = tmp_path / ("s" * 241 + ".csv")
    r = simulate(run_cli, trace_copy, out)
    assert r.code == 0, r.err
    assert out.is_file() and out.with_name("s" * 241 + ".meta.json").is_file()


# --------------------------------------------------------------------------------------------
# kill -9 at random moments
# --------------------------------------------------------------------------------------------
def berth(*args: object) -> list[str]:
    return [sys.executable, "-m", "berthcli", *map(str, args)]


def snapshot(folder: Path) -> dict[str, bytes]:
    return {str(p.relative_to(folder)): p.read_bytes() for p in sorted(folder.rglob("*"))
            if p.is_file()}


def leftovers(folder: Path) -> list[str]:
    """Hidden entries (temporaries, half-swapped folders) beside the outputs."""
    return sorted(p.name for p in folder.iterdir() if p.name.startswith("."))


def kill_at(args: list[str], delay: float, cwd: Path) -> int:
    proc = subprocess.Popen(args, cwd=cwd, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        proc.wait(timeout=delay)
    except subprocess.TimeoutExpired:
        proc.send_signal(signal.SIGKILL)
        proc.wait()
    return proc.returncode


def kill_moments(command: list[str], cwd: Path, kills: int, seed: int) -> tuple[float, list]:
    """The duration of one full run, and seeded kill moments spread over it."""
    start = time.perf_counter()
    subprocess.run(command, cwd=cwd, check=True, capture_output=True)
    duration = time.perf_counter() - start
    rng = np.random.default_rng(seed)
    return duration, sorted(rng.uniform(0.05, 1.1, size=kills) * duration)


KILLS = int(os.environ.get("BERTH_KILLS", "4"))  # more with BERTH_KILLS=N


@pytest.mark.kill9
def test_kill_9_during_validate_report_leaves_the_old_or_a_new_complete_report(tmp_path):
    """One model (--params: the paper's), so that the nine runs (killed, then re-run) are as
    short as a whole report folder allows; what is tested is the swap, not the models."""
    report = tmp_path / "rep"
    command = berth("validate", "--scenario", ROOT / "configs/paper_1mms.toml", "--params",
                    ROOT / "configs/calibrated_1mms.toml", "--solvers", "kernel", "--repeats",
                    "1", "--report-dir", report)
    _, moments = kill_moments(command, tmp_path, KILLS, seed=14)
    complete = set(snapshot(report))
    for delay in moments:
        old = snapshot(report)
        kill_at(command, delay, tmp_path)
        now = snapshot(report) if report.is_dir() else {}
        if now != old:  # then it is a whole new report
            assert set(now) == complete, delay
            manifest = json.loads(now[".berth-manifest.json"])["entries"]
            assert sorted(manifest) == sorted(n for n in complete if n != ".berth-manifest.json")
            json.loads(now["summary.json"])
        subprocess.run(command, cwd=tmp_path, check=True, capture_output=True)
        assert leftovers(tmp_path) == [], delay  # the next run removed the temporaries
        assert set(snapshot(report)) == complete


def test_kill_9_during_calibrate_leaves_the_old_or_the_new_set(tmp_path):
    """calibrate --out wrote params, history and figure separately: 18 of 24 kills left a
    mixed set."""
    out = tmp_path / "cal.toml"
    files = [out, tmp_path / "cal.history.csv", tmp_path / "cal.convergence.png"]
    command = berth("calibrate", "--iterations", "30", "--no-polish", "--seed", "1",
                    "--out", out)
    _, moments = kill_moments(command, tmp_path, KILLS, seed=9)
    for i, delay in enumerate(moments):
        old = [f.read_bytes() for f in files]
        seeded = berth("calibrate", "--iterations", "30", "--no-polish", "--seed", 2 + i,
                       "--out", out)
        kill_at(seeded, delay, tmp_path)
        now = [f.read_bytes() for f in files]
        changed = [a != b for a, b in zip(old, now, strict=True)]
        assert not any(changed) or all(changed), (delay, changed)
        if all(changed):  # the new parameter file names its own history and seed
            assert f"seed = {2 + i}" in now[0].decode()
        subprocess.run(command, cwd=tmp_path, check=True, capture_output=True)
        assert leftovers(tmp_path) == [], delay


# --------------------------------------------------------------------------------------------
# user text in report.html
# --------------------------------------------------------------------------------------------
EVIL = ('evil <script>alert(1)</script> [click](javascript:alert(2)) '
        '[x](y" onmouseover="alert(3)) `code" onmouseover="alert(4)`')


def test_user_text_cannot_run_script_in_report_html(run_cli, tmp_path):
    """A scenario's description and file names reached report.html as live javascript: links
    and onmouseover attributes."""
    from html.parser import HTMLParser

    text = (ROOT / "configs/paper_1mms.toml").read_text()
    text = text.replace('description = "', f"description = {json.dumps(EVIL)} # ", 1)
    trace = tmp_path / 'run"onmouseover=alert(5).csv'
    shutil.copy(MB, trace)
    text = text.replace('trace = "../reference_data/mb_1mms.csv"',
                        f"trace = {json.dumps(str(trace))}")
    text = text.replace('params = "calibrated_1mms.toml"',
                        f'params = {json.dumps(str(ROOT / "configs/calibrated_1mms.toml"))}')
    text = re.sub(r"params_extended = \[.*?\]", "", text, count=1, flags=re.S)
    scenario = tmp_path / "evil.toml"
    scenario.write_text(text)
    r = run_cli("validate", "--scenario", scenario, "--solvers", "kernel", "--repeats", "1",
                "--report-dir", tmp_path / "rep")
    assert r.code == 0, r.err
    page = (tmp_path / "rep" / "report.html").read_text()
    assert "alert(1)" in page  # the text is there, as text

    class Tags(HTMLParser):
        found: list[tuple[str, list]] = []

        def handle_starttag(self, tag, attrs):
            self.found.append((tag, attrs))

    parser = Tags()
    parser.feed(page)
    assert "script" not in {tag for tag, _ in parser.found}
    names = {name for _, attrs in parser.found for name, _ in attrs}
    allowed = {"lang", "charset", "name", "content", "class", "href", "src", "alt", "id",
               "title"}  # title: a short header's full name (berth's text, not the user's)
    assert names <= allowed, names
    for _, attrs in parser.found:
        for name, value in attrs:
            if name == "href":
                assert ":" not in value or value.startswith(("http://", "https://")), value
