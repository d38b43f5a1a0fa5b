"""Safe file output (docs/formats.md, "How berth writes"): every file written to a temporary
beside its target and renamed into place only when the command has succeeded; the renames of
one output together, under a lock on the folder and a journal that the next writer completes;
inputs never overwritten (:mod:`berthcli.io.targets`), streams written in place, folders berth
owns swapped whole with what a user added kept. Every OS error becomes one
:class:`BerthError` naming the path.
"""

from __future__ import annotations

import errno
import fcntl
import json
import os
import shutil
import sys
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path

from berthcli.errors import BerthError
from berthcli.io.journals import folder_lock, prepare_folder, recover, rename, replay, write_journal
from berthcli.io.targets import (
    Target,
    file_key,
    input_keys,
    not_inputs,
    os_error,
    recording_inputs,
    refuse_inputs,
    resolve,
)
from berthcli.io.temporaries import (
    in_staging,
    make_parent,
    temp_name,
    umask,
)

MANIFEST = ".berth-manifest.json"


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
        refuse_inputs(self.what, [(str(t.shown), str(t.real)) for t in self.targets
                                   if not t.stream], self.exempt)

    def commit(self) -> None:
        primary = self.targets[0]
        if primary.stream:
            _write_through(self.what, primary, self.stream_fds[0])
            return
        folder = primary.real.parent
        if in_staging(primary.real):
            self._rename_all()
            return
        with folder_lock(folder):
            recover(folder)
            self.check()
            journal = None
            if len(self.temps) > 1:
                pairs = [[str(t), str(g.real)] for t, g in self._order()]
                journal = write_journal(folder, {"kind": "files", "renames": pairs})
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
        mode = 0o666 & ~umask()  # like a file the user writes, not mkstemp's 0600
        for temp, target in self._order():
            if skip_missing and not os.path.lexists(temp):
                continue
            try:
                os.chmod(temp, mode)
                rename(temp, target.real)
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
        inputs = input_keys()
        if os.path.isdir(self.target.real) and inputs:
            for path in _replaced_files(self.target.real, foreign or []):
                if file_key(path) in inputs:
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
        with folder_lock(folder):
            recover(folder)
            self.check()
            foreign = _check_replaceable(self.what, target)
            try:
                with not_inputs():
                    if foreign:
                        _carry_foreign(target, self.tmp)
                old = folder / temp_name() if os.path.lexists(target) else None
                record = {"kind": "folder", "new": str(self.tmp), "target": str(target),
                          "old": str(old) if old else None}
                journal = write_journal(folder, record)
                from berthcli import interrupts

                with interrupts.held():
                    try:
                        if old is not None:
                            rename(target, old)
                        rename(self.tmp, target)
                    except BaseException:
                        _finish(journal, lambda: replay(record))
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
    outputs = Outputs()
    try:
        with recording_inputs():
            _current.append(outputs)
            try:
                yield outputs
            finally:
                _current.remove(outputs)
    finally:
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
        in_staging(unit.targets[0].real)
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
    exempt = {file_key(updates)} - {None} if updates is not None else set()
    unit = _Files(what, resolved, [], exempt)
    try:
        if resolved[0].stream:
            for _ in resolved:
                fd, path = _memory_file()
                unit.stream_fds.append(fd)
                unit.temps.append(path)
        else:
            for target in resolved:
                parent = make_parent(what, target.real)
                if not in_staging(target.real):
                    prepare_folder(parent)
                temp = parent / temp_name()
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
        with not_inputs():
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
        parent = make_parent(what, real.real)
        prepare_folder(parent)
        _check_replaceable(what, real.real)
        tmp = parent / temp_name()
        tmp.mkdir()
        tmp.chmod(0o777 & ~umask())  # like a folder the user makes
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
