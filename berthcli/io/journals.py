"""The renames of one output under an exclusive ``flock`` on its folder, written down first in
a journal when there are several, so that a process killed between them leaves a record the next
berth write into that folder completes (docs/formats.md, "How berth writes")."""

from __future__ import annotations

import errno
import fcntl
import json
import os
import re
import shutil
import threading
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

from berthcli.io.targets import not_inputs, os_error
from berthcli.io.temporaries import dead_entries, remove_entry, temp_name

_LEGACY_OLD = re.compile(r"^\.(.+)\.berth-old$")  # the old folder of an earlier berth's swap
_thread_locks: dict[str, threading.Lock] = {}


@contextmanager
def folder_lock(folder: Path) -> Iterator[None]:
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


def write_journal(folder: Path, record: dict) -> Path:
    tmp = folder / temp_name()
    journal = tmp.with_name(tmp.name[:-4] + ".journal")
    try:
        with open(tmp, "w", encoding="utf-8") as fh:
            json.dump(record, fh)
            fh.flush()
            os.fsync(fh.fileno())
        rename(tmp, journal)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise
    return journal


def replay(record: dict) -> None:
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


def recover(folder: Path) -> None:
    """Under the folder's lock: finish the renames of writers that died between them (their
    journals), then remove their temporaries; restore a report folder an older berth left
    half swapped (``.<name>.berth-old`` without ``<name>``)."""
    with not_inputs():
        for journal in dead_entries(folder, "journal"):
            try:
                replay(json.loads(journal.read_text(encoding="utf-8")))
            except (OSError, ValueError, KeyError, TypeError):
                pass  # an unreadable journal: its temporaries are removed below
            journal.unlink(missing_ok=True)
        for entry in dead_entries(folder, "tmp"):
            remove_entry(entry)
        try:
            legacy = [e for e in folder.iterdir() if _LEGACY_OLD.match(e.name)]
        except OSError:
            legacy = []
        for old in legacy:
            target = folder / _LEGACY_OLD.match(old.name).group(1)
            if old.is_dir() and not os.path.lexists(target):
                os.replace(old, target)


def prepare_folder(folder: Path) -> None:
    with folder_lock(folder):
        recover(folder)


def rename(src, dst) -> None:
    os.replace(src, dst)
