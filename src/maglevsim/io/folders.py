"""Output folders, built aside and put in place complete with their manifest.

:func:`output_folder` builds a command's folder in a sibling temporary folder
(``.NAME.tmp-PID-XXXXXXXX``), writes ``manifest.json`` there last, and only then puts the folder
in place: renamed when the target does not exist or is empty, swapped atomically with a previous
output folder otherwise. Files a previous maglevsim command listed in its manifest are dropped
(nothing of an older run survives beside the new one); other regular files found in the target
(a scenario file kept beside the outputs, say) are carried over unchanged but are not part of the
output. Interrupted, a command leaves the target as it was; the temporary folder of a killed
process is removed by the next command writing the same target.
"""

from __future__ import annotations

import ctypes
import ctypes.util
import errno as _errno
import json
import os
import secrets
import shutil
from contextlib import contextmanager
from datetime import datetime, timezone
from pathlib import Path
from typing import Iterator

from ..errors import MaglevError
from .files import (_LOCK, _STAGING, _TMP_DIR, OutputError, _abs, _advice, _alive, _error, atomic_write_text,
                    check_target)
from .manifest import MANIFEST, MANIFEST_FORMAT, _is_temporary, _listing, _version, check_output

__all__ = ["output_folder"]

# --- folders -------------------------------------------------------------------------------------

def _renameat2():
    """libc's ``renameat2`` (Linux, glibc 2.28+), or None."""
    try:
        libc = ctypes.CDLL(ctypes.util.find_library("c") or "libc.so.6", use_errno=True)
        fn = libc.renameat2
    except (OSError, AttributeError):
        return None
    fn.argtypes = [ctypes.c_int, ctypes.c_char_p, ctypes.c_int, ctypes.c_char_p, ctypes.c_uint]
    fn.restype = ctypes.c_int
    return fn


_RENAMEAT2 = _renameat2()
_AT_FDCWD = -100
_RENAME_EXCHANGE = 2


def _exchange(a: Path, b: Path) -> bool:
    """Swap two folders atomically; False when the system cannot (the caller renames twice)."""
    if _RENAMEAT2 is None:
        return False
    if _RENAMEAT2(_AT_FDCWD, os.fsencode(a), _AT_FDCWD, os.fsencode(b), _RENAME_EXCHANGE) == 0:
        return True
    code = ctypes.get_errno()
    if code in (_errno.EINVAL, _errno.ENOSYS, _errno.ENOTSUP, _errno.EOPNOTSUPP):
        return False
    raise OSError(code, os.strerror(code), str(b))


def _remove_stale_folders(parent: Path, name: str, target: Path) -> None:
    """Remove the temporary folders of ``name`` left by dead processes; put back a previous
    output moved aside by a process killed between its two renames."""
    try:
        entries = sorted(os.listdir(parent))
    except OSError:
        return
    for entry in entries:
        m = _TMP_DIR.match(entry)
        if not (m and m["name"] == name) or _alive(int(m["pid"])):
            continue
        p = parent / entry
        try:
            if m["kind"] == "old" and not os.path.lexists(target):
                os.rename(p, target)
            elif p.is_symlink() or not p.is_dir():
                p.unlink()
            else:
                shutil.rmtree(p)
        except OSError as exc:
            raise _error(p, exc, "cannot remove the temporary folder of an interrupted command") from None


def _refuse_foreign(folder: Path, listed: set[str], label: str) -> None:
    """Refuse, before any work, a target holding subfolders or special files a previous output
    did not write (it is not a maglevsim output folder and cannot be replaced safely)."""
    try:
        entries = sorted(os.listdir(folder))
    except OSError as exc:
        raise OutputError(f"{label} {folder}: cannot list it: {_advice(exc)}", exc.errno) from None
    for entry in entries:
        p = folder / entry
        if entry == MANIFEST or _is_temporary(entry) or p.is_symlink() or p.is_file():
            continue
        if p.is_dir() and any(n.startswith(entry + "/") for n in listed):
            continue
        what = "the folder" if p.is_dir() else "the special file"
        raise OutputError(f"{label} {folder}: holds {what} {entry!r} and is not a maglevsim output folder; refusing "
                          f"to replace it: name a new folder, an empty one or a previous output folder",
                          _errno.EEXIST)


def _carry_over(old: Path, tmp: Path, drop: set[str], label: str) -> list[str]:
    """Link (or copy) the regular files of ``old`` not in ``drop`` into ``tmp``; their names."""
    kept = []
    for entry in sorted(os.listdir(old)):
        p = old / entry
        if entry == MANIFEST or entry in drop or _is_temporary(entry):
            continue
        if p.is_dir() and not p.is_symlink():
            if any(name.startswith(entry + "/") for name in drop):     # a subfolder of the previous output
                sub = _carry_over(p, tmp / entry, {n[len(entry) + 1:] for n in drop if n.startswith(entry + "/")},
                                  label)
                kept += [f"{entry}/{s}" for s in sub]
                continue
            raise OutputError(f"{label} {old}: holds the folder {entry!r} and is not a maglevsim output folder; "
                              f"refusing to replace it: name a new or empty folder", _errno.EEXIST)
        if not (p.is_file() or p.is_symlink()):
            raise OutputError(f"{label} {old}: holds {entry!r}, which is not a regular file; refusing to replace "
                              f"the folder: name a new or empty folder", _errno.EEXIST)
        if (tmp / entry).exists() or (tmp / entry).is_symlink():
            continue                                        # written by this command
        (tmp / entry).parent.mkdir(parents=True, exist_ok=True)
        try:
            if p.is_symlink():
                os.symlink(os.readlink(p), tmp / entry)
            else:
                os.link(p, tmp / entry)
        except OSError:
            shutil.copy2(p, tmp / entry)
        kept.append(entry)
    return kept


@contextmanager
def output_folder(path: str | os.PathLike, command: str, *, update: bool = False,
                  label: str = "out") -> Iterator[Path]:
    """Build an output folder aside and put it in place complete, with its manifest, at the end.

    Inside the ``with`` block, files are written into the temporary folder yielded, or to their
    final names in ``path`` through :func:`atomic_write` (which writes them into the temporary
    folder). On a normal exit, ``manifest.json`` is written last in the temporary folder, which
    then replaces ``path`` in one rename (or an atomic exchange). On an exception (Ctrl-C
    included) the temporary folder is removed and ``path`` is left as it was. Nested for the same
    folder, the inner call only yields the folder being built.

    Parameters
    ----------
    path : str or path-like
        The output folder: new, empty, a previous maglevsim output folder (its listed files are
        dropped), or a folder of regular files only (they are carried over, unlisted).
    command : str
        The command written into the manifest (``"run"``, ``"analyze"``, ...).
    update : bool
        Add files to a complete previous output folder, keeping all its files (``score`` adding
        ``score.json`` to an estimate folder); the manifest lists them all.
    label : str
        The name of the folder's option, put in front of messages (``"--out"``).

    Yields
    ------
    Path
        The temporary folder being built.

    Raises
    ------
    OutputError
        ``path`` exists and is not a folder, holds subfolders or special files without being a
        maglevsim output, or (``update``) is not a complete output; or any ``OSError`` while
        writing, named by file.
    """
    given = _abs(Path(path))
    target = Path(os.path.realpath(given)) if os.path.islink(given) else given     # a link: its folder
    with _LOCK:
        for t, tmp in _STAGING.items():
            if given in (t, tmp) or target in (t, tmp):
                nested = tmp
                break
        else:
            nested = None
    if nested is not None:
        yield nested
        return
    parent, name = target.parent, target.name
    _remove_stale_folders(parent, name, target)          # first: a previous output moved aside comes back
    check_target(path, "folder", label, update=update)
    previous, history = None, []
    if target.is_dir():
        check = check_output(target)
        if update:
            if not check.complete:
                raise OutputError(f"{label} {path}: {check.problems[0]}; run the command that wrote it again")
        previous = check.manifest if check.complete or check.has_manifest else None
        if previous is not None:
            history = list(previous.get("history", [])) + [{k: previous.get(k) for k in ("command", "maglevsim",
                                                                                            "created")}]
    try:
        parent.mkdir(parents=True, exist_ok=True)
        tmp = parent / f".{name}.tmp-{os.getpid()}-{secrets.token_hex(4)}"
        tmp.mkdir()
    except OSError as exc:
        raise _error(target, exc, "cannot create the output folder") from None
    with _LOCK:
        _STAGING[given] = _STAGING[target] = tmp
    try:
        try:
            yield tmp
        finally:
            with _LOCK:
                _STAGING.pop(given, None)
                _STAGING.pop(target, None)
        try:
            drop = set() if update else {r["name"] for r in (previous or {}).get("files", [])}
            old_files = _carry_over(target, tmp, drop, label) if target.is_dir() else []
            written = _listing(tmp, frozenset(old_files) if not update else frozenset())
        except OSError as exc:
            if isinstance(exc, MaglevError):
                raise
            raise _error(tmp, exc, "cannot gather the output folder") from None
        manifest = {"format": MANIFEST_FORMAT, "command": command, "maglevsim": _version(),
                    "created": datetime.now(timezone.utc).isoformat(timespec="seconds"), "files": written}
        if update and history:
            manifest["history"] = history
        atomic_write_text(tmp / MANIFEST, json.dumps(manifest, indent=2) + "\n")
        try:
            _put_in_place(tmp, target)
        except OSError as exc:
            raise _error(target, exc, "cannot put the output folder in place") from None
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise


def _put_in_place(tmp: Path, target: Path) -> None:
    """Rename ``tmp`` to ``target``: directly when ``target`` is missing or empty, else by an
    atomic exchange (or two renames), the previous folder then deleted."""
    try:
        os.rename(tmp, target)            # POSIX: succeeds onto a missing or empty folder
        return
    except OSError as exc:
        if exc.errno not in (_errno.ENOTEMPTY, _errno.EEXIST):
            raise
    if _exchange(tmp, target):
        shutil.rmtree(tmp, ignore_errors=True)            # tmp now holds the previous folder
        return
    aside = target.parent / f".{target.name}.old-{os.getpid()}-{secrets.token_hex(4)}"
    try:
        os.rename(target, aside)
        os.rename(tmp, target)
    except BaseException:
        if os.path.lexists(aside) and not os.path.lexists(target):
            os.rename(aside, target)      # the previous folder back (killed here: the next command does it)
        raise
    shutil.rmtree(aside, ignore_errors=True)
