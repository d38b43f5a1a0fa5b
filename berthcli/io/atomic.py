"""Safe file output: inputs never overwritten, temporaries and renames, locks, folders berth owns.

The protocol (docs/formats.md, "How berth writes"):

- **Inputs.** While a command runs (:func:`command`), every file it opens for reading is noted
  (a Python audit hook: scenarios, parameter files, traces and their sidecars, maps, MJCF, ...).
  A file berth would write or replace (an output, its sidecar, history or figure, the entries of
  a report folder it replaces) that is the same file as one of them, by device and inode (so
  also through symbolic and hard links and whatever the spelling), or as the sidecar of one, is
  refused in one line naming both, before anything is renamed.
- **Temporaries.** Every file is written to a temporary in its destination folder
  (``.berth-<pid>.<start>-<random>.tmp``, short whatever the target's name) and renamed onto the
  target only when everything was written. A folder (a report, a mission) is built in a
  temporary sibling and swapped in (:func:`owned_dir`).
- **Staging.** Inside :func:`command`, the renames wait until the command has finished and its
  stdout was flushed (:meth:`Outputs.commit`): a command that fails, is interrupted, or cannot
  print its result leaves the old outputs, never new ones. :func:`immediate` opts out (campaign
  generate keeps each finished case at once).
- **Locks and journals.** The renames of one output (a trace and its sidecar; a parameter
  file, its history and figure; a folder swap) run under ``flock`` on the destination folder,
  so concurrent writers take turns and never interleave, and with SIGINT/SIGTERM held off. More
  than one rename is first written down in a journal (``.berth-<pid>.<start>-<random>.journal``):
  a process killed between the renames leaves it, and the next berth write into that folder
  completes them before anything else (then removes temporaries of processes that are gone).
- **Streams.** A target that is a character device, a FIFO or an open descriptor
  (``/dev/null``, ``/dev/stdout``, ``/dev/fd/N``) is opened and written, never renamed over;
  nothing is written beside it (no sidecar, history or figure). A FIFO must have a reader.
- **Links.** A target that is a symbolic link (to a file or to a report folder) is written where
  it points; the link stays. A link into a folder that does not exist (or a loop) is refused.
- Every OS error (read-only or full destination, a parent that is a file, a symlink loop, a NUL
  byte) becomes one :class:`BerthError` naming the path.
"""

from __future__ import annotations

import errno
import fcntl
import json
import os
import re
import secrets
import shutil
import stat
import sys
import threading
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path

from berthcli.errors import BerthError

MANIFEST = ".berth-manifest.json"
_TEMP = re.compile(r"^\.berth-(\d+)(?:\.(\d+))?-[0-9a-f]+\.(tmp|journal)$")
_LEGACY_OLD = re.compile(r"^\.(.+)\.berth-old$")
_FD_PATH = re.compile(r"^/(?:proc/(?:self|thread-self|\d+)/fd|dev/fd)/\d+$"
                      r"|^/dev/std(?:in|out|err)$")


def os_error(path: Path | str, exc: BaseException, action: str = "cannot write") -> BerthError:
    """One line for an OS error on ``path``."""
    reason = getattr(exc, "strerror", None) or str(exc)
    return BerthError(f"{path}: {action}: {reason}")


def safe_name(text: str, default: str = "report") -> str:
    """``text`` as one file-name component: letters, digits, ``. _ -`` kept, anything else (path
    separators included) becomes ``_``; no leading dot; at most 100 characters."""
    name = re.sub(r"[^A-Za-z0-9._-]+", "_", str(text)).lstrip(".")[:100]
    return name or default


# --------------------------------------------------------------------------------------------
# what this command reads
# --------------------------------------------------------------------------------------------
_reads: list = []  # paths opened for reading while recording (str, bytes or PathLike)
_rec = {"on": False, "quiet": 0, "own": [], "index": {}, "seen": 0}
_hook = {"installed": False}


def _audit(event: str, args: tuple) -> None:
    """Python audit hook: note each file opened for reading (builtin ``open``, ``os.open``)."""
    if event != "open" or not _rec["on"] or _rec["quiet"]:
        return
    try:
        path, mode, flags = args
        if path is None or isinstance(path, int):
            return
        if mode is None:
            reading = (flags & os.O_ACCMODE) == os.O_RDONLY
        else:
            reading = isinstance(mode, str) and "r" in mode and "+" not in mode
        if reading:
            _reads.append(path)
    except Exception:  # noqa: BLE001 - an audit hook must never make an open fail
        pass


def note_input(*paths: Path | str | None) -> None:
    """Count ``paths`` among the command's inputs (besides what the audit hook sees)."""
    _reads.extend(p for p in paths if p is not None)


@contextmanager
def _not_inputs() -> Iterator[None]:
    """Reads of berth's own bookkeeping (manifests, journals, the folder being replaced)."""
    _rec["quiet"] += 1
    try:
        yield
    finally:
        _rec["quiet"] -= 1


def own_folder(folder: Path | str) -> None:
    """Reads inside ``folder`` are of the command's own earlier outputs (a campaign folder it
    resumes), not inputs to protect."""
    _rec["own"].append(os.path.realpath(folder))


def _key(path) -> tuple[int, int] | None:
    try:
        st = os.stat(path)
    except (OSError, ValueError, TypeError):
        return None
    return (st.st_dev, st.st_ino) if stat.S_ISREG(st.st_mode) else None


def _sidecar(path) -> str | None:
    """``run.csv`` -> ``run.meta.json`` (berthcli.io.traces.meta_path, which imports this
    module)."""
    try:
        p = Path(os.fsdecode(path))
    except (TypeError, ValueError):
        return None
    if not p.name or p.name.endswith(".meta.json"):
        return None
    return str(p.with_name(p.stem + ".meta.json"))


def _inputs() -> dict[tuple[int, int], str]:
    """(device, inode) -> how it was read, of every input so far and each one's sidecar."""
    index = _rec["index"]
    new = _reads[_rec["seen"]:]
    _rec["seen"] = len(_reads)
    own = _rec["own"]
    for path in dict.fromkeys(new):
        try:
            shown = os.fsdecode(path)
        except (TypeError, ValueError):
            continue
        if own and any(_inside(os.path.realpath(shown), o) for o in own):
            continue
        for candidate, label in ((shown, shown), (_sidecar(shown), None)):
            if candidate is None:
                continue
            key = _key(candidate)
            if key is not None and key not in index:
                index[key] = f"read as {label}" if label else f"the sidecar of {shown}"
    return index


def _inside(path: str, folder: str) -> bool:
    return path == folder or path.startswith(folder.rstrip("/") + "/")


def _refuse_inputs(what: str, checks: list[tuple[str, str]], exempt: set = frozenset()) -> None:
    """Refuse writing any of ``checks`` ((path as the user sees it, real path)) that is an
    input of this command."""
    inputs = _inputs()
    if not inputs:
        return
    for shown, real in checks:
        key = _key(real)
        if key is not None and key in inputs and key not in exempt:
            raise BerthError(f"{what}: {shown} is also an input of this command ({inputs[key]});"
                             " give another output path")


def check_output(what: str, out: Path, inputs: list[Path | None] = (),
                 companions: list[Path] = ()) -> None:
    """Refuse now, before any work, an output file that cannot be written or would destroy an
    input: a folder, a path below a file, a link that leads nowhere, a block device, one of the
    command's ``inputs`` or their sidecars (also as ``companions``: the files written beside
    ``out``, such as its sidecar)."""
    out = Path(out)
    note_input(*inputs)
    target = resolve(what, out)
    if target.stream:
        return
    checks = [(str(out), str(target.real))]
    for companion in companions:
        shown = f"{companion}, written beside {out},"
        checks.append((shown, os.path.realpath(companion)))
    _check_parent(what, target.real)
    _refuse_inputs(what, checks)


def _check_parent(what: str, real: Path) -> None:
    try:
        parent = real.parent
        while not parent.exists() and parent != parent.parent:
            if parent.is_symlink():
                raise BerthError(f"{what}: {parent} is a symbolic link that leads nowhere (a "
                                 "loop, or a missing target)")
            parent = parent.parent
        if not parent.is_dir():
            raise BerthError(f"{what}: {parent} is not a folder")
    except (OSError, ValueError) as exc:
        raise os_error(real, exc, what) from None


# --------------------------------------------------------------------------------------------
# where a target really is
# --------------------------------------------------------------------------------------------
@dataclass
class Target:
    """An output path as given (``shown``) and where it goes (``real``); ``stream``: a device,
    FIFO or open descriptor, written through."""

    shown: Path
    real: Path
    stream: bool = False


def resolve(what: str, path: Path | str, folder: bool = False) -> Target:
    """Where writing ``path`` goes: symbolic links followed (a link that leads nowhere or loops
    is refused), a device, FIFO or descriptor marked as a stream (a block device is refused).
    ``folder``: the target is an output folder (no streams)."""
    shown = Path(path)
    try:
        text = os.fspath(shown)
        if "\0" in text:
            raise ValueError("embedded null byte")
        current = os.path.abspath(text)
        for _ in range(40):
            if _FD_PATH.match(current) and not folder:
                return Target(shown, Path(current), stream=True)
            if not os.path.islink(current):
                break
            link = os.readlink(current)
            base = os.path.realpath(os.path.dirname(current))
            current = os.path.abspath(os.path.join(base, link))
        else:
            raise BerthError(f"{what}: {shown} is a symbolic link loop")
        real = Path(os.path.realpath(current)) if current != os.path.abspath(text) else \
            Path(current)
        if real != Path(os.path.abspath(text)) and not os.path.lexists(real) \
                and not os.path.isdir(real.parent):
            raise BerthError(f"{what}: {shown} is a symbolic link to {real}, in a folder that "
                             "does not exist; give the real path")
        try:
            st = os.stat(real)
        except FileNotFoundError:
            return Target(shown, real)
        except NotADirectoryError:
            raise BerthError(f"{what}: {real.parent} is not a folder") from None
    except (OSError, ValueError) as exc:
        raise os_error(shown, exc, what) from None
    if stat.S_ISDIR(st.st_mode):
        if folder:
            return Target(shown, real)
        raise BerthError(f"{what}: {shown} is a folder")
    if folder:
        raise BerthError(f"{what}: {shown} exists and is not a folder")
    if stat.S_ISBLK(st.st_mode):
        raise BerthError(f"{what}: {shown} is a block device (a disk); berth does not write to "
                         "one")
    if not stat.S_ISREG(st.st_mode):
        return Target(shown, real, stream=True)
    return Target(shown, real)


def is_stream(path: Path | str) -> bool:
    """``path`` is written through (a device, FIFO or descriptor), with nothing beside it."""
    try:
        return resolve("output", path).stream
    except BerthError:
        return False


# --------------------------------------------------------------------------------------------
# temporaries, liveness
# --------------------------------------------------------------------------------------------
def _start_time(pid: int | str = "self") -> str | None:
    try:
        with _not_inputs(), open(f"/proc/{pid}/stat", encoding="ascii") as fh:
            return fh.read().rsplit(")", 1)[1].split()[19]
    except (OSError, IndexError):
        return None


_ME = {"pid": None, "id": None}


def _my_id() -> str:
    if _ME["pid"] != os.getpid():  # after a fork, the child's own
        start = _start_time()
        _ME.update(pid=os.getpid(), id=f"{os.getpid()}" + (f".{start}" if start else ""))
    return _ME["id"]


def _alive(pid: int, start: str | None) -> bool:
    if pid == os.getpid():
        return start is None or start == _start_time()
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except OSError:  # exists, but not ours
        pass
    if start is not None:
        now = _start_time(pid)
        return now is None or now == start  # another process that got the same pid: gone
    return True


def _temp_name(kind: str = "tmp") -> str:
    return f".berth-{_my_id()}-{secrets.token_hex(4)}.{kind}"


def _dead_entries(folder: Path, kind: str) -> list[Path]:
    try:
        entries = sorted(folder.iterdir())
    except OSError:
        return []
    found = []
    for entry in entries:
        m = _TEMP.match(entry.name)
        if m and m.group(3) == kind and not _alive(int(m.group(1)), m.group(2)):
            found.append(entry)
    return found


def _remove(entry: Path) -> None:
    if entry.is_dir() and not entry.is_symlink():
        shutil.rmtree(entry, ignore_errors=True)
    else:
        try:
            entry.unlink(missing_ok=True)
        except OSError:
            pass


def _in_staging(path: Path) -> bool:
    """``path`` is inside a folder being built (a temporary of :func:`owned_dir`)."""
    return any(_TEMP.match(part) for part in path.parent.parts)


def _make_parent(what: str, target: Path) -> Path:
    parent = target.parent
    try:
        parent.mkdir(parents=True, exist_ok=True)
    except (OSError, ValueError) as exc:
        raise os_error(parent, exc, f"{what}: cannot create the folder") from None
    if not parent.is_dir():
        raise BerthError(f"{what}: {parent} is not a folder")
    return parent


def _umask() -> int:
    current = os.umask(0)
    os.umask(current)
    return current


# --------------------------------------------------------------------------------------------
# locks, journals, recovery
# --------------------------------------------------------------------------------------------
_thread_locks: dict[str, threading.Lock] = {}


@contextmanager
def _folder_lock(folder: Path) -> Iterator[None]:
    """Exclusive ``flock`` on the folder itself (no lock file is left); a second writer waits
    (the lock is held only while renaming). Threads of one process take a lock of their own."""
    key = os.path.realpath(folder)
    tlock = _thread_locks.setdefault(key, threading.Lock())
    with tlock:
        try:
            fd = os.open(folder, os.O_RDONLY | os.O_DIRECTORY)
        except OSError as exc:
            raise os_error(folder, exc, "cannot open the folder") from None
        try:
            try:
                fcntl.flock(fd, fcntl.LOCK_EX)
            except OSError as exc:
                if exc.errno not in (errno.EBADF, errno.ENOLCK, errno.EINVAL, errno.ENOTSUP):
                    raise os_error(folder, exc, "cannot lock the folder") from None
                yield  # a file system without flock on folders: the journal still recovers
                return
            yield
        finally:
            os.close(fd)


def _write_journal(folder: Path, record: dict) -> Path:
    tmp = folder / _temp_name()
    journal = tmp.with_name(tmp.name[:-4] + ".journal")
    try:
        with open(tmp, "w", encoding="utf-8") as fh:
            json.dump(record, fh)
            fh.flush()
            os.fsync(fh.fileno())
        _rename(tmp, journal)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise
    return journal


def _replay(record: dict) -> None:
    """Complete the renames a journal lists (each step is skipped once done)."""
    if record.get("kind") == "folder":
        new, target, old = record["new"], record["target"], record.get("old")
        if os.path.lexists(new):
            if os.path.lexists(target) and old:
                os.replace(target, old)
            os.replace(new, target)
        if old and os.path.lexists(old):
            shutil.rmtree(old, ignore_errors=True)
        return
    for tmp, target in record["renames"]:
        if os.path.lexists(tmp):
            os.replace(tmp, target)


def _recover(folder: Path) -> None:
    """Under the folder's lock: finish the renames of writers that died between them (their
    journals), then remove their temporaries; restore a report folder an older berth left
    half swapped (``.<name>.berth-old`` without ``<name>``)."""
    with _not_inputs():
        for journal in _dead_entries(folder, "journal"):
            try:
                _replay(json.loads(journal.read_text(encoding="utf-8")))
            except (OSError, ValueError, KeyError, TypeError):
                pass  # an unreadable journal: its temporaries are removed below
            journal.unlink(missing_ok=True)
        for entry in _dead_entries(folder, "tmp"):
            _remove(entry)
        try:
            legacy = [e for e in folder.iterdir() if _LEGACY_OLD.match(e.name)]
        except OSError:
            legacy = []
        for old in legacy:
            target = folder / _LEGACY_OLD.match(old.name).group(1)
            if old.is_dir() and not os.path.lexists(target):
                os.replace(old, target)


def _prepare(folder: Path) -> None:
    with _folder_lock(folder):
        _recover(folder)


def _rename(src, dst) -> None:
    os.replace(src, dst)


# --------------------------------------------------------------------------------------------
# staged outputs
# --------------------------------------------------------------------------------------------
@dataclass
class _Files:
    """Temporaries to rename onto targets (companions first, the primary target last), or a
    stream target to write through."""

    what: str
    targets: list[Target]
    temps: list[Path]
    exempt: set = field(default_factory=set)  # inode of a file this command updates (merges)
    stream_fds: list = field(default_factory=list)

    def discard(self) -> None:
        for fd in self.stream_fds:
            try:
                os.close(fd)
            except OSError:
                pass
        for temp in self.temps:
            if not str(temp).startswith("/proc/"):
                try:
                    temp.unlink(missing_ok=True)
                except OSError:
                    pass

    def check(self) -> None:
        _refuse_inputs(self.what, [(str(t.shown), str(t.real)) for t in self.targets
                                   if not t.stream], self.exempt)

    def commit(self) -> None:
        primary = self.targets[0]
        if primary.stream:
            _write_through(self.what, primary, self.stream_fds[0])
            return
        folder = primary.real.parent
        if _in_staging(primary.real):
            self._rename_all()
            return
        with _folder_lock(folder):
            _recover(folder)
            self.check()
            journal = None
            if len(self.temps) > 1:
                pairs = [[str(t), str(g.real)] for t, g in self._order()]
                journal = _write_journal(folder, {"kind": "files", "renames": pairs})
            from berthcli import interrupts

            with interrupts.held():
                try:
                    self._rename_all()
                except BaseException:
                    _finish(journal, lambda: self._rename_all(skip_missing=True))
                    raise
                if journal is not None:
                    journal.unlink(missing_ok=True)

    def _order(self) -> list[tuple[Path, Target]]:
        pairs = list(zip(self.temps, self.targets, strict=True))
        return pairs[1:] + pairs[:1]  # companions first: the primary names or describes them

    def _rename_all(self, skip_missing: bool = False) -> None:
        mode = 0o666 & ~_umask()  # like a file the user writes, not mkstemp's 0600
        for temp, target in self._order():
            if skip_missing and not os.path.lexists(temp):
                continue
            try:
                os.chmod(temp, mode)
                _rename(temp, target.real)
            except OSError as exc:
                raise os_error(target.shown, exc) from None


def _finish(journal: Path | None, rest: Callable[[], None]) -> None:
    """Interrupted between renames: complete them now (the journal stays if that fails too, and
    the next write into the folder completes them)."""
    try:
        rest()
    except BaseException:  # noqa: BLE001 - the original exception is what is reported
        return
    if journal is not None:
        journal.unlink(missing_ok=True)


def _write_through(what: str, target: Target, source_fd: int) -> None:
    """Copy a staged stream output into its device, FIFO or descriptor (our own stdout is
    written through fd 1, after what the command printed; its faults are stdout's)."""
    from berthcli.cli_streams import StdoutError

    os.lseek(source_fd, 0, os.SEEK_SET)
    try:
        is_stdout = os.path.samestat(os.stat(target.real), os.fstat(1))
    except OSError:
        is_stdout = False
    if is_stdout:
        from berthcli.cli_streams import closed_at_start

        if closed_at_start():
            raise StdoutError(f"stdout ({target.shown}): cannot write: it is closed")
        try:
            sys.stdout.flush()
            _copy(source_fd, 1)
        except OSError as exc:
            raise StdoutError(f"stdout ({target.shown}): cannot write: "
                              f"{exc.strerror or exc}") from None
        return
    try:
        out_fd = os.open(target.real, os.O_WRONLY | os.O_NONBLOCK | os.O_NOCTTY)
    except OSError as exc:
        if exc.errno == errno.ENXIO:
            raise BerthError(f"{what}: {target.shown} is a FIFO that no process reads; start "
                             "the reader first") from None
        raise os_error(target.shown, exc) from None
    try:
        fcntl.fcntl(out_fd, fcntl.F_SETFL, fcntl.fcntl(out_fd, fcntl.F_GETFL) & ~os.O_NONBLOCK)
        _copy(source_fd, out_fd)
    except OSError as exc:
        raise os_error(target.shown, exc) from None
    finally:
        os.close(out_fd)


def _copy(source_fd: int, out_fd: int) -> None:
    while chunk := os.read(source_fd, 1 << 20):
        view = memoryview(chunk)
        while view:
            view = view[os.write(out_fd, view):]


@dataclass
class _Folder:
    """A folder built in a temporary sibling, to swap in for ``target``."""

    what: str
    target: Target
    tmp: Path

    def discard(self) -> None:
        if self.tmp.exists():
            shutil.rmtree(self.tmp, ignore_errors=True)

    def check(self) -> None:
        foreign = _check_replaceable(self.what, self.target.real)
        inputs = _inputs()
        if os.path.isdir(self.target.real) and inputs:
            for path in _replaced_files(self.target.real, foreign or []):
                if _key(path) in inputs:
                    raise BerthError(f"{self.what}: {self.target.shown} holds {path}, an input "
                                     "of this command, which the new folder would replace; give "
                                     "another folder")
        if foreign:
            for name in foreign:
                if os.path.lexists(self.tmp / name):
                    raise BerthError(f"{self.target.real / name}: berth did not write it and "
                                     "its new output has the same name; move it away first")

    def commit(self) -> None:
        target = self.target.real
        folder = target.parent
        old = None
        with _folder_lock(folder):
            _recover(folder)
            self.check()
            foreign = _check_replaceable(self.what, target)
            try:
                with _not_inputs():
                    if foreign:
                        _carry_foreign(target, self.tmp)
                old = folder / _temp_name() if os.path.lexists(target) else None
                record = {"kind": "folder", "new": str(self.tmp), "target": str(target),
                          "old": str(old) if old else None}
                journal = _write_journal(folder, record)
                from berthcli import interrupts

                with interrupts.held():
                    try:
                        if old is not None:
                            _rename(target, old)
                        _rename(self.tmp, target)
                    except BaseException:
                        _finish(journal, lambda: _replay(record))
                        raise
                    journal.unlink(missing_ok=True)
            except OSError as exc:
                raise os_error(self.target.shown, exc) from None
        if old is not None:
            shutil.rmtree(old, ignore_errors=True)


def _replaced_files(folder: Path, foreign: list[str]) -> Iterator[str]:
    """The files under ``folder`` a swap would remove (not the user's entries, which are
    kept)."""
    keep = set(foreign)
    for entry in sorted(Path(folder).iterdir()):
        if entry.name in keep:
            continue
        if entry.is_dir() and not entry.is_symlink():
            for path in entry.rglob("*"):
                yield str(path)
        else:
            yield str(entry)


class Outputs:
    """The outputs a command staged: renamed into place by :meth:`commit`, removed by
    :meth:`discard`."""

    def __init__(self) -> None:
        self.units: list[_Files | _Folder] = []
        self.immediate = 0
        self.staged: dict[str, Path] = {}

    def add(self, unit: _Files | _Folder) -> None:
        self.units.append(unit)
        if isinstance(unit, _Files):
            for temp, target in zip(unit.temps, unit.targets, strict=True):
                self.staged[str(target.shown)] = temp

    def commit(self) -> None:
        """Put every staged output in place: streams first (a stream that fails leaves the
        files unchanged), then each file set and folder, each under its folder's lock."""
        units = sorted(self.units, key=lambda u: not (isinstance(u, _Files)
                                                      and u.targets[0].stream))
        try:
            while units:
                units[0].commit()
                units.pop(0)
        finally:
            for unit in units:
                unit.discard()
            self.units = []
            self.staged = {}

    def discard(self) -> None:
        for unit in self.units:
            unit.discard()
        self.units = []
        self.staged = {}


_current: list[Outputs] = []


@contextmanager
def command() -> Iterator[Outputs]:
    """The scope of one CLI command: inputs are recorded; outputs are staged until
    :meth:`Outputs.commit` (the caller commits once stdout is flushed); anything not committed
    is removed when the block ends."""
    if not _hook["installed"]:
        sys.addaudithook(_audit)
        _hook["installed"] = True
    outputs = Outputs()
    _reads.clear()
    _rec.update(on=True, quiet=0, own=[], index={}, seen=0)
    _current.append(outputs)
    try:
        yield outputs
    finally:
        _current.remove(outputs)
        _rec["on"] = False
        _reads.clear()
        _rec.update(own=[], index={}, seen=0)
        outputs.discard()


@contextmanager
def immediate() -> Iterator[None]:
    """Inside :func:`command`: outputs written in this block are put in place at once."""
    if not _current:
        yield
        return
    _current[-1].immediate += 1
    try:
        yield
    finally:
        _current[-1].immediate -= 1


def _staging() -> Outputs | None:
    return _current[-1] if _current and not _current[-1].immediate else None


def current(path: Path | str) -> Path:
    """Where the content of output ``path`` is now: its staged temporary, or ``path``."""
    outputs = _current[-1] if _current else None
    staged = outputs.staged.get(str(path)) if outputs is not None else None
    return staged if staged is not None else Path(path)


def _run(unit: _Files | _Folder) -> None:
    """Stage ``unit`` in the current command, or put it in place now."""
    outputs = _staging()
    inside = isinstance(unit, _Files) and not unit.targets[0].stream and \
        _in_staging(unit.targets[0].real)
    if outputs is not None and not inside:
        outputs.add(unit)
        return
    try:
        unit.commit()
    finally:
        unit.discard()


# --------------------------------------------------------------------------------------------
# files
# --------------------------------------------------------------------------------------------
def _memory_file() -> tuple[int, Path]:
    """An anonymous file (gone with the process) to stage a stream's content in."""
    try:
        fd = os.memfd_create("berth-stream")
    except (AttributeError, OSError):
        import tempfile

        fd, name = tempfile.mkstemp(prefix=".berth-stream-")
        os.unlink(name)
    return fd, Path(f"/proc/self/fd/{fd}")


@contextmanager
def atomic_paths(*targets: Path, what: str = "output",
                 updates: Path | None = None) -> Iterator[list[Path]]:
    """Yield temporary paths beside ``targets`` (the first is the primary output, the rest
    are written beside it: sidecar, history, figure); rename them all onto the targets on
    success, companions first (inside :func:`command`: once the command has finished).

    On an exception every temporary is removed and no target is touched. A primary target that
    is a stream is written through and its companions are dropped. ``updates``: an output the
    command read on purpose (a parameter file it merges into), not an input to protect. An OS
    error becomes a :class:`BerthError` naming the path.
    """
    resolved = [resolve(what, t) for t in map(Path, targets)]
    for extra in resolved[1:]:
        if extra.stream:
            raise BerthError(f"{what}: {extra.shown} is not a regular file (a device or FIFO); "
                             "berth writes a file there beside its main output")
    exempt = {_key(updates)} - {None} if updates is not None else set()
    unit = _Files(what, resolved, [], exempt)
    try:
        if resolved[0].stream:
            for _ in resolved:
                fd, path = _memory_file()
                unit.stream_fds.append(fd)
                unit.temps.append(path)
        else:
            for target in resolved:
                parent = _make_parent(what, target.real)
                if not _in_staging(target.real):
                    _prepare(parent)
                temp = parent / _temp_name()
                unit.temps.append(temp)
            unit.check()
        try:
            yield list(unit.temps)
        except OSError as exc:
            raise os_error(getattr(exc, "filename", None) or targets[0], exc) from None
        _run(unit)
        unit = None
    finally:
        if unit is not None:
            unit.discard()


def write_text(path: Path, text: str, what: str = "output", updates: Path | None = None) -> None:
    """Write ``text`` to ``path`` atomically."""
    with atomic_paths(Path(path), what=what, updates=updates) as (tmp,):
        tmp.write_text(text, encoding="utf-8")


def replace_with(path: Path, write: Callable[[Path], None], what: str = "output") -> None:
    """Call ``write(tmp)`` and move ``tmp`` onto ``path`` only if it returns normally."""
    with atomic_paths(Path(path), what=what) as (tmp,):
        write(tmp)


# --------------------------------------------------------------------------------------------
# folders berth owns
# --------------------------------------------------------------------------------------------
def _manifest(folder: Path) -> list[str] | None:
    """The entries berth wrote into ``folder`` (None: no readable manifest)."""
    try:
        with _not_inputs():
            names = json.loads((folder / MANIFEST).read_text(encoding="utf-8"))["entries"]
    except (OSError, ValueError, KeyError, TypeError):
        return None
    return names if isinstance(names, list) and all(isinstance(n, str) for n in names) else None


def check_owned(what: str, target: Path) -> None:
    """Refuse now, before any work, a destination :func:`owned_dir` would refuse."""
    _check_replaceable(what, resolve(what, target, folder=True).real)


def _check_replaceable(what: str, target: Path) -> list[str] | None:
    """The entries of ``target`` berth did not write (they are kept), None for a new or empty
    folder; refuse a folder berth does not own."""
    cwd = Path.cwd().resolve()
    resolved = target.resolve()
    if resolved == cwd or resolved in cwd.parents:
        raise BerthError(f"{what}: {target} is the current folder or holds it; give a folder "
                         "inside it")
    if not target.exists():
        return None
    if not target.is_dir():
        raise BerthError(f"{what}: {target} exists and is not a folder")
    try:
        entries = sorted(p.name for p in target.iterdir())
    except OSError as exc:
        raise os_error(target, exc, f"{what}: cannot read the folder") from None
    if not entries:
        return None
    owned = _manifest(target)
    if owned is None:
        raise BerthError(f"{what}: {target} is not empty and was not written by berth (no "
                         f"{MANIFEST}); give a new or empty folder")
    return [e for e in entries if e not in owned and e != MANIFEST]


def _carry_foreign(old: Path, new: Path) -> None:
    """Keep, in the new folder, the entries of the old one berth did not write, also inside its
    subfolders that berth wrote (each with its own manifest)."""
    owned = _manifest(old)
    if owned is None:
        return
    for entry in sorted(old.iterdir()):
        if entry.name == MANIFEST:
            continue
        dest = new / entry.name
        if entry.name not in owned:
            if dest.exists() or dest.is_symlink():
                raise BerthError(f"{entry}: berth did not write it and its new output has the "
                                 "same name; move it away first")
            _keep(entry, new)
        elif entry.is_dir() and not entry.is_symlink() and dest.is_dir():
            _carry_foreign(entry, dest)


def _keep(entry: Path, into: Path) -> None:
    """Put a user's entry into the new folder without moving it: hard links (copies where the
    file system refuses a link), so the original stays where it is until the swap."""
    dest = into / entry.name
    if entry.is_symlink():
        os.symlink(os.readlink(entry), dest)
    elif entry.is_dir():
        shutil.copytree(entry, dest, symlinks=True, copy_function=_link_or_copy)
    else:
        _link_or_copy(entry, dest)


def _link_or_copy(src, dst) -> None:
    try:
        os.link(src, dst)
    except OSError:
        shutil.copy2(src, dst)


def write_manifest(folder: Path) -> None:
    """Record the entries of ``folder`` as berth's (deterministic: sorted names only)."""
    entries = sorted(p.name for p in Path(folder).iterdir() if p.name != MANIFEST)
    (Path(folder) / MANIFEST).write_text(
        json.dumps({"written_by": "berth", "entries": entries}, indent=1) + "\n",
        encoding="utf-8")


@contextmanager
def owned_dir(target: Path, what: str = "--out") -> Iterator[Path]:
    """Build a folder in a temporary sibling; swap it in for ``target`` only on success (inside
    :func:`command`: once the command has finished).

    ``target`` must be new, empty, or a folder berth wrote (see the module docstring); entries a
    user added to it are kept. A symbolic link to a folder is written where it points. The
    previous folder stays intact until the new one is complete.
    """
    real = resolve(what, target, folder=True)
    try:
        parent = _make_parent(what, real.real)
        _prepare(parent)
        _check_replaceable(what, real.real)
        tmp = parent / _temp_name()
        tmp.mkdir()
        tmp.chmod(0o777 & ~_umask())  # like a folder the user makes
    except (OSError, ValueError) as exc:
        raise os_error(target, exc) from None
    unit = _Folder(what, real, tmp)
    try:
        yield tmp
        try:
            write_manifest(tmp)
        except OSError as exc:
            raise os_error(target, exc) from None
        unit.check()
        _run(unit)
        unit = None
    finally:
        if unit is not None:
            unit.discard()

