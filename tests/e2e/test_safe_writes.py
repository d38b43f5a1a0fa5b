"""Hostile input II, items 1, 7 and 8: an output never destroys an input (by inode, sidecars
included), streams are written through, a failed, interrupted or stdout-less command leaves the
old outputs, and every multi-file output survives a kill or an interrupt at each rename."""

from __future__ import annotations

import os
import shutil
import signal
import stat
import subprocess
import sys
import threading
import time
import tomllib
from pathlib import Path

import pytest
from conftest import assert_user_error

from berthcli.io import atomic
from berthcli.io.traces import meta_path, read_trace

ROOT = Path(__file__).resolve().parents[2]
MB = ROOT / "reference_data/mb_1mms.csv"
SCENARIO = ROOT / "configs/paper_1mms.toml"
ONE_MODEL = ("--params", ROOT / "configs/calibrated_1mms.toml")  # a whole report, one model
MISSION = ROOT / "configs/mission_leo.toml"


@pytest.fixture
def work(tmp_path) -> Path:
    """A scratch folder holding copies of mb_1mms.csv and its sidecar, as the campaign ran."""
    shutil.copy(MB, tmp_path / "mb_1mms.csv")
    shutil.copy(meta_path(MB), tmp_path / "mb_1mms.meta.json")
    return tmp_path


def contents(folder: Path) -> dict[str, bytes]:
    return {p.name: p.read_bytes() for p in sorted(folder.iterdir()) if p.is_file()}


def hidden(folder: Path) -> list[str]:
    return sorted(p.name for p in folder.iterdir() if p.name.startswith("."))


def berth(*args, **kwargs) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "berthcli", *map(str, args)],
                          capture_output=True, text=True, **kwargs)


def one_line(err: str) -> str:
    lines = err.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in err, err
    return lines[0]


# --------------------------------------------------------------------------------------------
# item 1: outputs against inputs
# --------------------------------------------------------------------------------------------
@pytest.mark.parametrize("args", [
    ("simulate", "--scenario", SCENARIO, "--trace", "mb_1mms.csv", "--out", "mb_1mms"),
    ("simulate", "--scenario", SCENARIO, "--trace", "mb_1mms.csv", "--out", "mb_1mms.meta.json"),
    ("import", "mb_1mms.csv", "--out", "mb_1mms.txt"),
    ("simulate", "--scenario", SCENARIO, "--trace", "./sub/../mb_1mms.csv", "--out",
     "sub/../mb_1mms.meta.json"),
], ids=["no extension", "onto the sidecar", "import .txt", "spelled with .."])
def test_an_output_never_overwrites_an_inputs_sidecar(run_cli, work, monkeypatch, args):
    """The output-is-an-input check compared only the CSV paths: these rewrote the input's
    provenance, or wrote CSV into it."""
    monkeypatch.chdir(work)
    (work / "sub").mkdir()
    before = contents(work)
    r = run_cli(*args)
    assert_user_error(r, "--out", "is also an input of this command", "mb_1mms.meta.json")
    assert contents(work) == before
    read_trace(work / "mb_1mms.csv")


@pytest.mark.parametrize("alias", ["symlink", "hard link", "sidecar symlink"])
def test_an_output_that_is_an_input_by_inode_is_refused(run_cli, work, alias):
    if alias == "symlink":
        out = work / "link.csv"
        out.symlink_to(work / "mb_1mms.csv")
    elif alias == "hard link":
        out = work / "hard.csv"
        os.link(work / "mb_1mms.csv", out)
    else:  # out.csv is new, but its sidecar is a link to the input's sidecar
        out = work / "out.csv"
        (work / "out.meta.json").symlink_to(work / "mb_1mms.meta.json")
    before = contents(work)
    r = run_cli("simulate", "--scenario", SCENARIO, "--trace", work / "mb_1mms.csv", "--out",
                out)
    assert_user_error(r, "--out", "is also an input of this command")
    assert contents(work) == before


@pytest.mark.parametrize("command", ["fit-contact", "calibrate"])
def test_a_parameter_file_target_must_be_one(run_cli, work, command):
    """fit-contact --out mission.toml replaced its [contact] and every comment; calibrate --out
    onto a scenario the same with [arm]/[calibration]."""
    target = work / ("mission.toml" if command == "fit-contact" else "scenario.toml")
    shutil.copy(MISSION if command == "fit-contact" else SCENARIO, target)
    before = target.read_bytes()
    if command == "fit-contact":
        r = run_cli("fit-contact", work / "mb_1mms.csv", "--out", target)
    else:  # refused before the swarm runs
        r = run_cli("calibrate", work / "mb_1mms.csv", "--iterations", "1", "--out", target)
    assert_user_error(r, "--out", "is not a berth parameter file")
    assert target.read_bytes() == before


def test_a_parameter_file_is_still_merged_into(run_cli, work):
    out = work / "p.toml"
    shutil.copy(ROOT / "configs/calibrated_1mms.toml", out)
    r = run_cli("fit-contact", work / "mb_1mms.csv", "--out", out)
    assert r.code == 0, r.err
    assert "[arm]" in out.read_text() and "[contact]" in out.read_text()


def char_device(path: Path) -> Path:
    """A private copy of /dev/null (so a regression replaces this node, not the machine's)."""
    try:
        os.mknod(path, stat.S_IFCHR | 0o666, os.makedev(1, 3))
    except PermissionError:
        pytest.skip("making a device node needs root")
    return path


def test_a_device_is_written_through_with_no_sidecar(run_cli, work):
    """--out /dev/null as root renamed a temporary over the device entry, leaving a regular
    file and a .meta.json beside it."""
    null = char_device(work / "null")
    r = run_cli("simulate", "--scenario", SCENARIO, "--trace", work / "mb_1mms.csv", "--out",
                null)
    assert r.code == 0, r.err
    assert stat.S_ISCHR(null.stat().st_mode)
    assert not (work / "null.meta.json").exists() and hidden(work) == []


def test_a_fifo_is_written_through(work):
    fifo = work / "pipe.csv"
    os.mkfifo(fifo)
    rfd = os.open(fifo, os.O_RDONLY | os.O_NONBLOCK)  # a reader, before berth opens it
    finished = threading.Event()
    got = bytearray()

    def read():
        while True:
            try:
                chunk = os.read(rfd, 1 << 16)
            except BlockingIOError:
                chunk = None
            if chunk:
                got.extend(chunk)
            elif finished.is_set():
                return
            else:
                time.sleep(0.01)

    reader = threading.Thread(target=read)
    reader.start()
    r = berth("simulate", "--scenario", SCENARIO, "--trace", work / "mb_1mms.csv", "--out",
              fifo, timeout=300)
    finished.set()
    reader.join()
    os.close(rfd)
    assert r.returncode == 0, r.stderr
    assert stat.S_ISFIFO(fifo.lstat().st_mode)
    assert got.startswith(b"t,chaser_x") and got.count(b"\n") == 252
    assert not (work / "pipe.meta.json").exists()


def test_a_symlink_to_a_report_folder_is_written_where_it_points(run_cli, work):
    """validate/mission --out LINK replaced the link with a new folder and left .LINK.berth-old."""
    (work / "real").mkdir()
    link = work / "rep"
    link.symlink_to("real")
    args = ("validate", "--scenario", SCENARIO, *ONE_MODEL, "--solvers", "kernel", "--repeats",
            "1", "--out", link)
    for _ in range(2):  # the second run replaces what the first wrote
        r = run_cli(*args)
        assert r.code == 0, r.err
        assert link.is_symlink() and (work / "real" / "summary.json").is_file()
        assert hidden(work) == []


# --------------------------------------------------------------------------------------------
# item 7: a failed command leaves the old outputs; warnings and stdout faults are one line
# --------------------------------------------------------------------------------------------
def huge_departure(folder: Path) -> Path:
    text = MISSION.read_text().replace('scenario = "', f'scenario = "{ROOT}/configs/', 1)
    text = text.replace('params = "', f'params = "{ROOT}/configs/', 1)
    lines = [("dv = [1e300, 0, 0]" if line.startswith("dv =") else line)
             for line in text.splitlines()]
    path = folder / "huge.toml"
    path.write_text("\n".join(lines) + "\n")
    return path


def test_a_failed_mission_writes_nothing_and_no_raw_warning(run_cli, work):
    """[departure] dv = [1e300, 0, 0]: numpy's RuntimeWarnings on stderr, exit 1, yet a
    complete --out folder."""
    mission = huge_departure(work)
    r = run_cli("mission", "--scenario", mission, "--out", work / "m", "--json")
    assert r.code == 1 and "total_dv is not finite" in one_line(r.err)
    assert not (work / "m").exists() and hidden(work) == []
    r = run_cli("mission", "--scenario", mission, "--out", work / "m")  # succeeds: warned
    assert r.code == 0
    assert "RuntimeWarning:" not in r.err and "sqnorm" not in r.err
    assert "berth: warning: numpy.linalg: overflow" in r.err


def simulate_args(work: Path, out: str = "sim.csv", t_end: str = "6.98") -> list:
    return ["simulate", "--scenario", SCENARIO, "--trace", work / "mb_1mms.csv", "--t-end",
            t_end, "--out", work / out, "--json"]


@pytest.mark.parametrize("fault", ["/dev/full", "closed", "pipe closed"])
def test_a_stdout_fault_is_one_line_and_writes_nothing(work, fault):
    """simulate --json > /dev/full: exit 2, "No space left on device" naming no path, after
    writing its outputs."""
    args = [sys.executable, "-m", "berthcli", *map(str, simulate_args(work))]
    if fault == "/dev/full":
        with open("/dev/full", "w") as full:
            r = subprocess.run(args, stdout=full, stderr=subprocess.PIPE, text=True)
    elif fault == "closed":
        r = subprocess.run(["sh", "-c", '"$@" 1>&-', "sh", *args], stderr=subprocess.PIPE,
                           text=True)
    else:
        read, write = os.pipe()
        os.close(read)
        r = subprocess.run(args, stdout=write, stderr=subprocess.PIPE, text=True)
        os.close(write)
    assert r.returncode == 1, r.stderr
    assert one_line(r.stderr).startswith("berth: error: stdout:")
    assert sorted(contents(work)) == ["mb_1mms.csv", "mb_1mms.meta.json"]
    assert hidden(work) == []


# --------------------------------------------------------------------------------------------
# item 8: signals, renames, concurrent writers, readers of a pair
# --------------------------------------------------------------------------------------------
def handles_sigterm(pid: int) -> bool:
    """The process has a handler for SIGTERM (berth installs its handlers first thing)."""
    try:
        text = Path(f"/proc/{pid}/status").read_text()
    except OSError:
        return False
    caught = int(next(line for line in text.splitlines() if line.startswith("SigCgt:"))
                 .split()[1], 16)
    return bool(caught & (1 << (signal.SIGTERM - 1)))


@pytest.mark.parametrize(("signum", "code", "line"), [
    (signal.SIGINT, 130, "berth: interrupted"), (signal.SIGTERM, 143, "berth: terminated")])
@pytest.mark.parametrize("when", ["at start", "while working"])
def test_a_signal_is_one_line_and_its_status(work, signum, code, line, when):
    """SIGTERM killed berth outright (temporaries left); Ctrl-C at start-up gave a traceback or
    the raw signal status."""
    args = simulate_args(work)
    proc = subprocess.Popen([sys.executable, "-m", "berthcli", *map(str, args)],
                            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True,
                            start_new_session=True)
    ready = False
    for _ in range(2000):
        ready = handles_sigterm(proc.pid)
        if ready or proc.poll() is not None:
            break
        time.sleep(0.005)
    if not ready:
        proc.kill()
        proc.communicate()
    assert ready, "berth never installed its SIGTERM handler"
    if when == "while working":
        time.sleep(0.5)
    os.killpg(proc.pid, signum)
    _, err = proc.communicate(timeout=300)
    if proc.returncode == 0:  # finished before the signal: then the outputs are complete
        read_trace(work / "sim.csv")
        return
    assert proc.returncode == code, err
    assert one_line(err) == line
    assert not (work / "sim.csv").exists() and hidden(work) == []


def trace_rows(path: Path) -> int:
    return len(read_trace(path))


@pytest.mark.parametrize("k", [1, 2, 3])
def test_an_interrupt_at_any_rename_leaves_a_complete_pair(run_cli, work, monkeypatch, k):
    """KeyboardInterrupt between the CSV's and the sidecar's rename left a new CSV with the old
    sidecar: "rows: says 151, but out.csv has 251"."""
    assert run_cli(*simulate_args(work, t_end="6.99")).code == 0
    old, real, calls = trace_rows(work / "sim.csv"), os.replace, []

    def replace(src, dst):
        if Path(dst).parent == work:
            calls.append(dst)
            if len(calls) == k:
                raise KeyboardInterrupt
        real(src, dst)

    monkeypatch.setattr(os, "replace", replace)
    r = run_cli(*simulate_args(work, t_end="6.98"))
    monkeypatch.setattr(os, "replace", real)
    assert r.code == 130 and one_line(r.err) == "berth: interrupted"
    assert trace_rows(work / "sim.csv") in (old, 51)  # whole: old or new, never a mix
    assert hidden(work) == []


KILL_AT_RENAME = """
import os, signal, sys
real, count = os.replace, [0]
folder, k = os.path.realpath(sys.argv[1]), int(sys.argv[2])
def replace(src, dst):
    real(src, dst)
    if os.path.dirname(os.path.realpath(dst)) == folder:
        count[0] += 1
        if count[0] == k:
            os.kill(os.getpid(), signal.SIGKILL)
os.replace = replace
sys.argv = ["berth", *sys.argv[3:]]
from berthcli.cli import main
main()
"""


def killed_at_rename(folder: Path, k: int, *args) -> int:
    return subprocess.run([sys.executable, "-c", KILL_AT_RENAME, folder, str(k), *map(str, args)],
                          capture_output=True).returncode


@pytest.mark.parametrize("k", [1, 2])
def test_kill_9_between_the_renames_of_a_pair_is_completed_by_the_next_write(work, k):
    """kill -9 between the two renames left a pair no reader could use, for good."""
    assert berth(*simulate_args(work, t_end="6.99")).returncode == 0
    assert killed_at_rename(work, k, *simulate_args(work, t_end="6.98")) == -signal.SIGKILL
    r = berth(*simulate_args(work, out="other.csv"))  # any write into the folder completes it
    assert r.returncode == 0, r.stderr
    assert trace_rows(work / "sim.csv") == 51
    assert hidden(work) == []


@pytest.mark.parametrize("k", [1, 2])
def test_kill_9_between_the_renames_of_a_calibration_is_completed(work, k):
    """A new history beside the old parameter file."""
    out = work / "cal.toml"
    base = ["calibrate", work / "mb_1mms.csv", "--iterations", "2", "--particles", "4",
            "--no-polish", "--out", out]
    assert berth(*base, "--seed", "1").returncode == 0
    assert killed_at_rename(work, k, *base, "--seed", "2") == -signal.SIGKILL
    assert berth(*simulate_args(work, out="other.csv")).returncode == 0
    record = tomllib.loads(out.read_text())["calibration"]
    history = (work / "cal.history.csv").read_text().splitlines()
    assert record["seed"] == 2 and float(history[-1].split(",")[1]) == record["cost"]
    assert hidden(work) == []


@pytest.mark.kill9
@pytest.mark.parametrize("k", [1, 2])
def test_kill_9_between_the_renames_of_a_report_swap_is_completed(work, k):
    """rep/ gone, only .rep.berth-old left."""
    rep = work / "rep"
    args = ["validate", "--scenario", SCENARIO, *ONE_MODEL, "--solvers", "kernel", "--repeats",
            "1", "--out", rep]
    assert berth(*args).returncode == 0
    (rep / "mine.txt").write_text("a user's file")
    assert killed_at_rename(work, k, *args) == -signal.SIGKILL
    assert berth(*simulate_args(work, out="other.csv")).returncode == 0
    assert (rep / "summary.json").is_file() and (rep / "mine.txt").read_text() == "a user's file"
    assert hidden(work) == []


def test_two_report_writers_at_once_keep_a_users_file(tmp_path, monkeypatch):
    """validate --out rep twice at once, interleaved: one failed ("Directory not empty"), the
    user's file sat in .rep.berth-old, and the next run deleted it."""
    rep = tmp_path / "rep"
    with atomic.owned_dir(rep) as tmp:
        (tmp / "a.txt").write_text("0")
    (rep / "mine.txt").write_text("a user's file")
    inside, go, done = threading.Event(), threading.Event(), threading.Event()
    errors: list[BaseException] = []

    def second():
        try:
            with atomic.owned_dir(rep) as tmp:
                (tmp / "a.txt").write_text("2")
                inside.set()
                go.wait(60)
        except BaseException as exc:  # noqa: BLE001 - reported below
            errors.append(exc)
        finally:
            done.set()

    real = os.replace

    def replace(src, dst):
        real(src, dst)
        if Path(src) == rep and not go.is_set():  # the first writer moved rep aside
            go.set()
            done.wait(2)  # the second writer may finish now (or waits for the lock)

    thread = threading.Thread(target=second)
    thread.start()
    inside.wait(60)  # the second writer is building its folder
    monkeypatch.setattr(os, "replace", replace)
    try:
        with atomic.owned_dir(rep) as tmp:
            (tmp / "a.txt").write_text("1")
    except Exception as exc:  # noqa: BLE001
        errors.append(exc)
    go.set()
    thread.join()
    monkeypatch.setattr(os, "replace", real)
    with atomic.owned_dir(rep) as tmp:  # the next run
        (tmp / "a.txt").write_text("3")
    assert (rep / "mine.txt").read_text() == "a user's file", errors
    assert errors == []
    assert hidden(tmp_path) == []


def test_a_pair_from_two_writes_is_refused_not_read(run_cli, work):
    """Same rows, another run's sidecar: read as if it described this CSV."""
    for name, solver in (("a.csv", "kernel"), ("b.csv", "ode45")):
        args = simulate_args(work, out=name)
        assert run_cli(*args[:-1], "--solver", solver).code == 0
    shutil.copy(work / "b.meta.json", work / "a.meta.json")
    from berthcli.errors import BerthError

    with pytest.raises(BerthError, match="csv_sha256 is not that of"):
        read_trace(work / "a.csv")


def test_temporaries_of_a_dead_process_whose_pid_was_reused_are_removed(run_cli, work):
    """A temporary named after pid 1 (alive: init) but another start time is a dead run's."""
    stale = work / ".berth-1.1-0123abcd.tmp"
    stale.write_text("half a trace")
    assert run_cli(*simulate_args(work)).code == 0
    assert not stale.exists()
