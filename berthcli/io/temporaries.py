"""Temporaries of berth's writes (``.berth-<pid>.<start>-<random>.tmp``) and the liveness of
the process that made one, so that the next write removes only those of processes that are gone
(the protocol in :mod:`berthcli.io.atomic`)."""


from __future__ import annotations

import os
import re
import secrets
import shutil
from pathlib import Path

from berthcli.errors import BerthError
from berthcli.io.targets import not_inputs, os_error

_TEMP = re.compile(r"^\.berth-(\d+)(?:\.(\d+))?-[0-9a-f]+\.(tmp|journal)$")

# --------------------------------------------------------------------------------------------
# temporaries, liveness
# --------------------------------------------------------------------------------------------
def _start_time(pid: int | str = "self") -> str | None:
    try:
        with not_inputs(), open(f"/proc/{pid}/stat", encoding="ascii") as fh:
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


def temp_name(kind: str = "tmp") -> str:
    return f".berth-{_my_id()}-{secrets.token_hex(4)}.{kind}"


def dead_entries(folder: Path, kind: str) -> list[Path]:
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


def remove_entry(entry: Path) -> None:
    if entry.is_dir() and not entry.is_symlink():
        shutil.rmtree(entry, ignore_errors=True)
    else:
        try:
            entry.unlink(missing_ok=True)
        except OSError:
            pass


def in_staging(path: Path) -> bool:
    """``path`` is inside a folder being built (a temporary of :func:`owned_dir`)."""
    return any(_TEMP.match(part) for part in path.parent.parts)


def make_parent(what: str, target: Path) -> Path:
    parent = target.parent
    try:
        parent.mkdir(parents=True, exist_ok=True)
    except (OSError, ValueError) as exc:
        raise os_error(parent, exc, f"{what}: cannot create the folder") from None
    if not parent.is_dir():
        raise BerthError(f"{what}: {parent} is not a folder")
    return parent


def umask() -> int:
    current = os.umask(0)
    os.umask(current)
    return current
