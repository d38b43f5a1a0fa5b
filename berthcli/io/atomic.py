"""Safe file output: temporaries and renames, folders berth owns, names that stay names.

- :func:`atomic_paths` writes files to temporaries in the destination folder and renames them
  onto the targets only when everything was written, so an interrupted or failed run never
  leaves a half-written file where a result is expected. Temporaries are named
  ``.berth-<pid>-<random>.tmp`` (short, whatever the target's name) and those of a process that
  is gone are removed the next time berth writes into that folder.
- :func:`owned_dir` builds a whole output folder (a report, a mission) in a temporary sibling
  and swaps it in. berth replaces only folders it wrote itself: each holds a manifest,
  ``.berth-manifest.json``, listing its entries. A folder that exists, is not empty and has no
  manifest is refused; entries a user added to a berth folder are kept (hard-linked into the new
  folder before the swap, so an interruption at any moment loses nothing). After a kill between
  the two renames of the swap, the next run restores the previous folder.
- :func:`safe_name` turns a scenario's or trace's name into one file-name component.
- Every OS error (read-only or full destination, a parent that is a file, a symlink loop, a NUL
  byte) becomes one :class:`BerthError` naming the path.
"""

from __future__ import annotations

import json
import os
import re
import secrets
import shutil
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from pathlib import Path

from berthcli.errors import BerthError

MANIFEST = ".berth-manifest.json"
_TEMP = re.compile(r"^\.berth-(\d+)-[0-9a-f]+\.tmp$")


def os_error(path: Path | str, exc: BaseException, action: str = "cannot write") -> BerthError:
    """One line for an OS error on ``path``."""
    reason = getattr(exc, "strerror", None) or str(exc)
    return BerthError(f"{path}: {action}: {reason}")


def safe_name(text: str, default: str = "report") -> str:
    """``text`` as one file-name component: letters, digits, ``. _ -`` kept, anything else (path
    separators included) becomes ``_``; no leading dot; at most 100 characters."""
    name = re.sub(r"[^A-Za-z0-9._-]+", "_", str(text)).lstrip(".")[:100]
    return name or default


def check_output(what: str, out: Path, inputs: list[Path | None] = ()) -> None:
    """Refuse now, before any work, an output file that cannot be written or would destroy an
    input: a folder, a path below a file, one of the command's ``inputs``."""
    out = Path(out)
    try:
        if out.is_dir():
            raise BerthError(f"{what}: {out} is a folder")
        parent = out.parent
        while not parent.exists() and parent != parent.parent:
            if parent.is_symlink():
                raise BerthError(f"{what}: {parent} is a symbolic link that leads nowhere (a "
                                 "loop, or a missing target)")
            parent = parent.parent
        if not parent.is_dir():
            raise BerthError(f"{what}: {parent} is not a folder")
    except (OSError, ValueError) as exc:
        raise os_error(out, exc, what) from None
    for path in inputs:
        if path is not None and _same(out, path):
            raise BerthError(f"{what}: {out} is also an input of this command; give another "
                             "output path")


def _same(a: Path, b: Path) -> bool:
    try:
        return Path(a).exists() and Path(b).exists() and os.path.samefile(a, b)
    except (OSError, ValueError):
        return False


def _alive(pid: int) -> bool:
    if pid == os.getpid():
        return True
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except OSError:  # exists, but not ours
        return True
    return True


def _remove_stale_temporaries(folder: Path) -> None:
    """Temporaries left by berth processes that no longer run (kill -9, power loss)."""
    try:
        entries = list(folder.iterdir())
    except OSError:
        return
    for entry in entries:
        m = _TEMP.match(entry.name)
        if m and not _alive(int(m.group(1))):
            if entry.is_dir() and not entry.is_symlink():
                shutil.rmtree(entry, ignore_errors=True)
            else:
                entry.unlink(missing_ok=True)


def _temp_name() -> str:
    return f".berth-{os.getpid()}-{secrets.token_hex(4)}.tmp"


def _make_parent(what: str, target: Path) -> Path:
    parent = target.parent
    try:
        parent.mkdir(parents=True, exist_ok=True)
    except (OSError, ValueError) as exc:
        raise os_error(parent, exc, f"{what}: cannot create the folder") from None
    if not parent.is_dir():
        raise BerthError(f"{what}: {parent} is not a folder")
    return parent


@contextmanager
def atomic_paths(*targets: Path, what: str = "output") -> Iterator[list[Path]]:
    """Yield temporary paths beside ``targets``; rename them all onto the targets on success.

    On an exception every temporary is removed and no target is touched. An OS error becomes
    a :class:`BerthError` naming the path.
    """
    temps: list[Path] = []
    try:
        for target in map(Path, targets):
            if target.is_dir():
                raise BerthError(f"{what}: {target} is a folder")
            parent = _make_parent(what, target)
            _remove_stale_temporaries(parent)
            temp = parent / _temp_name()
            temps.append(temp)
        try:
            yield temps
            mode = 0o666 & ~_umask()  # like a file the user writes, not mkstemp's 0600
            for temp, target in zip(temps, targets, strict=True):
                os.chmod(temp, mode)
                os.replace(temp, target)
        except OSError as exc:
            raise os_error(getattr(exc, "filename", None) or targets[0], exc) from None
    finally:
        for temp in temps:
            try:
                temp.unlink(missing_ok=True)
            except OSError:
                pass


def _umask() -> int:
    current = os.umask(0)
    os.umask(current)
    return current


def write_text(path: Path, text: str, what: str = "output") -> None:
    """Write ``text`` to ``path`` atomically."""
    with atomic_paths(Path(path), what=what) as (tmp,):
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
        names = json.loads((folder / MANIFEST).read_text(encoding="utf-8"))["entries"]
    except (OSError, ValueError, KeyError, TypeError):
        return None
    return names if isinstance(names, list) and all(isinstance(n, str) for n in names) else None


def _old_name(target: Path) -> Path:
    return target.with_name(f".{target.name[:80]}.berth-old")


def check_owned(what: str, target: Path) -> None:
    """Refuse now, before any work, a destination :func:`owned_dir` would refuse."""
    _check_replaceable(what, Path(os.path.abspath(target)))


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


def _recover(target: Path) -> None:
    """Undo what an interrupted swap left: restore the previous folder if the new one never
    arrived, drop it if it did; remove temporaries of processes that are gone."""
    _remove_stale_temporaries(target.parent)
    old = _old_name(target)
    if old.is_dir():
        if target.exists():
            shutil.rmtree(old, ignore_errors=True)
        else:
            os.replace(old, target)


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
    """Build a folder in a temporary sibling; swap it in for ``target`` only on success.

    ``target`` must be new, empty, or a folder berth wrote (see the module docstring); entries a
    user added to it are kept. The previous folder stays intact until the new one is complete.
    """
    try:
        target = Path(os.path.abspath(target))
        parent = _make_parent(what, target)
        _recover(target)
        foreign = _check_replaceable(what, target)
        tmp = parent / _temp_name()
        tmp.mkdir()
        tmp.chmod(0o777 & ~_umask())  # like a folder the user makes
    except (OSError, ValueError) as exc:
        raise os_error(target, exc) from None
    try:
        yield tmp
        try:
            write_manifest(tmp)
            if foreign is not None:
                _carry_foreign(target, tmp)
            old = None
            if target.exists():
                old = _old_name(target)
                os.replace(target, old)
            os.replace(tmp, target)
            if old is not None:
                shutil.rmtree(old, ignore_errors=True)
        except OSError as exc:
            raise os_error(target, exc) from None
    finally:
        if tmp.exists():
            shutil.rmtree(tmp, ignore_errors=True)
