"""Where berth may write: the files a command reads (never overwritten, by device and inode),
where a target really is (links followed, streams told apart), and one line for an OS error
(docs/formats.md, "How berth writes"; the protocol in :mod:`berthcli.io.atomic`)."""


from __future__ import annotations

import os
import re
import stat
import sys
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path

from berthcli.errors import BerthError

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
def not_inputs() -> Iterator[None]:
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


def file_key(path) -> tuple[int, int] | None:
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


def input_keys() -> dict[tuple[int, int], str]:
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
            key = file_key(candidate)
            if key is not None and key not in index:
                index[key] = f"read as {label}" if label else f"the sidecar of {shown}"
    return index


def _inside(path: str, folder: str) -> bool:
    return path == folder or path.startswith(folder.rstrip("/") + "/")


def refuse_inputs(what: str, checks: list[tuple[str, str]], exempt: set = frozenset()) -> None:
    """Refuse writing any of ``checks`` ((path as the user sees it, real path)) that is an
    input of this command."""
    inputs = input_keys()
    if not inputs:
        return
    for shown, real in checks:
        key = file_key(real)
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
    refuse_inputs(what, checks)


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


@contextmanager
def recording_inputs() -> Iterator[None]:
    """While the block runs (one command), every file opened for reading counts as an input."""
    if not _hook["installed"]:
        sys.addaudithook(_audit)
        _hook["installed"] = True
    _reads.clear()
    _rec.update(on=True, quiet=0, own=[], index={}, seen=0)
    try:
        yield
    finally:
        _rec["on"] = False
        _reads.clear()
        _rec.update(own=[], index={}, seen=0)
