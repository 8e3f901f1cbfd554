"""Output files and folders: written so that no reader sees half a file or a mix of two runs.

Files
    :func:`atomic_write` writes a file beside its target (``.NAME.PID-XXXXXXXX.tmp``) and renames
    it into place. A temporary file left by a killed process (its PID no longer alive) is removed
    by the next write of the same file.

Folders
    :func:`output_folder` builds a command's folder in a sibling temporary folder
    (``.NAME.tmp-PID-XXXXXXXX``), writes ``manifest.json`` there last, and only then puts the
    folder in place: renamed when the target does not exist or is empty, swapped atomically with
    a previous output folder otherwise. Files a previous maglevsim command listed in its manifest
    are dropped (nothing of an older run survives beside the new one); other regular files found
    in the target (a scenario file kept beside the outputs, say) are carried over unchanged but
    are not part of the output. Interrupted, a command leaves the target as it was; the temporary
    folder of a killed process is removed by the next command writing the same target.

``manifest.json``
    ``{"format": "maglevsim-output/1", "command": ..., "maglevsim": VERSION, "created": ISO time
    (UTC), "files": [{"name": relative path, "size": bytes, "sha256": hex}, ...],
    "history": [earlier commands of an updated folder]}``. :func:`check_output` tells a reader
    whether a folder is complete (the manifest present and every file it lists of the listed
    size and checksum).

Every ``OSError`` while writing becomes one :class:`OutputError` naming the file and what to do.
"""

from __future__ import annotations

import ctypes
import ctypes.util
import errno as _errno
import hashlib
import json
import os
import re
import secrets
import shutil
import stat
import threading
import warnings
from contextlib import contextmanager
from dataclasses import dataclass, field
from datetime import datetime, timezone
from pathlib import Path
from typing import Callable, Iterator

from .errors import MaglevError

__all__ = ["atomic_write_text", "atomic_write", "output_folder", "check_output", "require_output", "check_target",
           "check_source", "staged", "OutputCheck", "OutputError", "OutputWarning", "MANIFEST", "MANIFEST_FORMAT"]

#: The name of the manifest, the last file written into a complete output folder.
MANIFEST = "manifest.json"
#: The ``format`` of a manifest.
MANIFEST_FORMAT = "maglevsim-output/1"

_TMP_FILE = re.compile(r"^\.(?P<name>.+)\.(?P<pid>\d+)-[0-9a-f]{8}\.tmp$")
_LEGACY_TMP_FILE = re.compile(r"^\..+\.[a-z0-9_]{8}\.tmp$")          # tempfile.mkstemp's, before PIDs
_TMP_DIR = re.compile(r"^\.(?P<name>.+)\.(?P<kind>tmp|old)-(?P<pid>\d+)-[0-9a-f]{8}$")


class OutputError(MaglevError, OSError):
    """An output could not be written (or a reader found an output folder incomplete).

    A subclass of ``OSError`` too: ``errno`` is that of the failure (``ENOSPC`` for a full disk),
    or None; the message is one line naming the file and what to do.

    Parameters
    ----------
    message : str
        One line.
    errno : int, optional
        The ``errno`` of the failure.
    """

    def __init__(self, message: str, errno: int | None = None):
        super().__init__(message)
        self.errno = errno


class OutputWarning(UserWarning):
    """An output folder read without a manifest (written by hand, by another program or an
    older maglevsim): its files cannot be checked."""


# --- where the folders being built are ----------------------------------------------------------

_LOCK = threading.Lock()
_STAGING: dict[Path, Path] = {}          # target folder (absolute) -> the temporary folder built


def _abs(path: Path) -> Path:
    return Path(os.path.abspath(path))


def staged(path: str | os.PathLike) -> Path:
    """Where ``path`` is really written: inside the temporary folder when ``path`` lies in a
    folder being built by :func:`output_folder`, else ``path`` itself.

    Parameters
    ----------
    path : str or path-like
        A file (or folder) in an output folder.

    Returns
    -------
    Path
    """
    path = Path(path)
    p = _abs(path)
    with _LOCK:
        for target, tmp in _STAGING.items():
            if p == target or target in p.parents:
                return tmp / p.relative_to(target)
    return path


def _shown(path: Path) -> Path:
    """The name a user knows: a path in a temporary folder shown at its final place."""
    p = _abs(path)
    with _LOCK:
        for target, tmp in _STAGING.items():
            if p == tmp or tmp in p.parents:
                return target / p.relative_to(tmp)
    return path


def _advice(exc: OSError) -> str:
    code = exc.errno
    text = str(exc.strerror or exc).replace("\n", " ")
    if code == _errno.ENOSPC or "No space left" in text:
        return f"{text} (the disk is full): free some space or choose another --out"
    if code == _errno.EDQUOT:
        return f"{text} (over quota): free some space or choose another --out"
    if code in (_errno.EROFS, _errno.EACCES, _errno.EPERM):
        return f"{text}: the folder cannot be written; choose another --out"
    return f"{text}: check the folder, or choose another --out"


def _error(path: Path, exc: OSError, doing: str = "cannot write") -> OutputError:
    return OutputError(f"{_shown(path)}: {doing}: {_advice(exc)}", exc.errno)


def _alive(pid: int) -> bool:
    if pid == os.getpid():
        return True
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:          # another user's process
        return True
    except OSError:
        return True
    return True


def _remove_stale_files(folder: Path, name: str) -> None:
    """Remove the temporary files of ``name`` in ``folder`` left by dead processes."""
    try:
        entries = os.listdir(folder)
    except OSError:
        return
    for entry in entries:
        m = _TMP_FILE.match(entry)
        if m and m["name"] == name and not _alive(int(m["pid"])):
            try:
                os.unlink(folder / entry)
            except OSError:
                pass


# --- files ---------------------------------------------------------------------------------------

def check_target(path: str | os.PathLike, kind: str, label: str = "out", *, update: bool = False,
                 new_folder: bool = True) -> Path:
    """Refuse an output target that exists and is not of the right kind.

    Parameters
    ----------
    path : str or path-like
        Where an output goes.
    kind : {"file", "folder"}
        A file output must be a regular file (or not exist); a folder output a folder (or not
        exist). A device node such as ``/dev/null``, a fifo or a socket is never replaced.
    label : str
        The name of the option or argument, put in front of the message (``"--out"``).
    update : bool
        (Folders) the folder will be updated by :func:`output_folder` rather than replaced.
    new_folder : bool
        (Files) a missing folder of the file may be created; False: refuse it (a mistyped path).

    Notes
    -----
    A folder is also refused when it is the current folder (or holds it), or when it holds
    subfolders or special files without being a previous maglevsim output
    (:func:`output_folder` could not replace it safely).

    Returns
    -------
    Path
        ``path``.
    """
    path = Path(path)
    try:
        st = os.stat(path)
    except FileNotFoundError:
        if kind == "file" and not new_folder and not _abs(path).parent.is_dir():
            raise OutputError(f"{label} {path}: the folder {path.parent} does not exist; create it or choose "
                              f"another {label}", _errno.ENOENT) from None
        return path
    except NotADirectoryError:
        raise OutputError(f"{label} {path}: a part of the path is a file, not a folder; choose another {label}",
                          _errno.ENOTDIR) from None
    except OSError as exc:
        raise OutputError(f"{label} {path}: cannot look at it: {_advice(exc)}", exc.errno) from None
    if kind == "folder" and not stat.S_ISDIR(st.st_mode):
        what = "a file" if stat.S_ISREG(st.st_mode) else "not a regular file or folder (a device?)"
        raise OutputError(f"{label} {path}: exists and is {what}, not a folder; name a new folder, an empty one "
                          f"or a previous maglevsim output folder", _errno.ENOTDIR)
    if kind == "file" and not stat.S_ISREG(st.st_mode):
        what = "a folder" if stat.S_ISDIR(st.st_mode) else "not a regular file (a device?)"
        raise OutputError(f"{label} {path}: exists and is {what}; name a new or regular file", _errno.EEXIST)
    if kind == "folder":
        target, cwd = _abs(path), _abs(Path.cwd())
        if target == cwd or target in cwd.parents:
            raise OutputError(f"{label} {path}: is the current folder or holds it; name another folder")
        if not update:
            manifest, _ = _read_manifest(target)
            _refuse_foreign(target, {r["name"] for r in (manifest or {}).get("files", [])}, label)
    return path


def atomic_write(path: str | os.PathLike, write: Callable[[Path], None]) -> None:
    """Call ``write(tmp_path)`` on a temporary file in ``path``'s folder, then rename it to ``path``.

    On any exception the temporary file is removed and ``path`` is left as it was. Inside
    :func:`output_folder`, a file of the folder being built is written into its temporary folder
    (:func:`staged`). Stale temporary files of ``path`` left by dead processes are removed first.

    Parameters
    ----------
    path : str or path-like
        The file written; an existing one must be a regular file (:func:`check_target`).
    write : callable ``write(tmp_path) -> None``
        Writes the whole content to ``tmp_path``.

    Raises
    ------
    OutputError
        For any ``OSError`` while writing: one line naming ``path`` and what to do.
    """
    path = staged(path)
    check_target(path, "file", "file")
    tmp_path = path.parent / f".{path.name}.{os.getpid()}-{secrets.token_hex(4)}.tmp"
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        _remove_stale_files(path.parent, path.name)
        os.close(os.open(tmp_path, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o666))     # the usual mode, umask applied
    except OSError as exc:
        raise _error(path, exc) from None
    try:
        write(tmp_path)
        os.replace(tmp_path, path)
    except BaseException as exc:
        try:
            tmp_path.unlink(missing_ok=True)
        except OSError:
            pass
        if isinstance(exc, OSError) and not isinstance(exc, MaglevError):
            raise _error(path, exc) from None
        raise


def atomic_write_text(path: str | os.PathLike, text: str) -> None:
    """Write ``text`` (UTF-8) to ``path`` atomically (:func:`atomic_write`).

    Parameters
    ----------
    path : str or path-like
        The file written.
    text : str
        Its whole content.
    """
    atomic_write(path, lambda p: p.write_text(text, encoding="utf-8"))


# --- the manifest --------------------------------------------------------------------------------

def _sha256(path: Path) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


def _is_temporary(name: str) -> bool:
    return bool(_TMP_FILE.match(name) or _LEGACY_TMP_FILE.match(name) or _TMP_DIR.match(name))


def _listing(folder: Path, exclude: frozenset[str] = frozenset()) -> list[dict]:
    """Every regular file under ``folder`` (relative POSIX names, sorted) with its size and sha256."""
    rows = []
    for root, dirs, files in os.walk(folder):
        dirs[:] = sorted(d for d in dirs if not _is_temporary(d))
        for name in sorted(files):
            p = Path(root) / name
            rel = p.relative_to(folder).as_posix()
            if name == MANIFEST and Path(root) == folder or _is_temporary(name) or rel in exclude:
                continue
            if p.is_file():
                rows.append({"name": rel, "size": p.stat().st_size, "sha256": _sha256(p)})
    return sorted(rows, key=lambda r: r["name"])


def _version() -> str:
    from . import __version__

    return __version__


@dataclass(frozen=True)
class OutputCheck:
    """Whether an output folder is complete.

    Parameters
    ----------
    path : Path
        The folder.
    complete : bool
        ``manifest.json`` is present and readable, and every file it lists has the listed size
        and sha256.
    problems : tuple of str
        What is wrong, one line each (empty when complete).
    manifest : dict or None
        The manifest, when it could be read.
    unlisted : tuple of str
        Files in the folder that the manifest does not list (not part of the output).
    """

    path: Path
    complete: bool
    problems: tuple[str, ...] = ()
    manifest: dict | None = None
    unlisted: tuple[str, ...] = field(default=())

    @property
    def has_manifest(self) -> bool:
        """A manifest was found (the folder was written by maglevsim)."""
        return self.manifest is not None


def _read_manifest(folder: Path) -> tuple[dict | None, str | None]:
    p = folder / MANIFEST
    if not p.exists():
        return None, None
    try:
        data = json.loads(p.read_text(encoding="utf-8"))
        if not isinstance(data, dict) or data.get("format") != MANIFEST_FORMAT or not isinstance(data.get("files"), list):
            raise ValueError(f"not a {MANIFEST_FORMAT} manifest")
        for row in data["files"]:
            if not (isinstance(row, dict) and isinstance(row.get("name"), str) and isinstance(row.get("size"), int)
                    and isinstance(row.get("sha256"), str)):
                raise ValueError(f"a file entry is not {{name, size, sha256}}: {row!r}")
    except (OSError, ValueError) as exc:
        return None, f"{p}: unreadable manifest ({str(exc).splitlines()[0] if str(exc) else type(exc).__name__})"
    return data, None


def check_output(path: str | os.PathLike) -> OutputCheck:
    """Tell whether an output folder is complete: its manifest present and its checksums right.

    Parameters
    ----------
    path : str or path-like
        An output folder (of ``run``, ``paper``, ``analyze``, ``estimate``, ...).

    Returns
    -------
    OutputCheck
        ``complete`` False with the reasons in ``problems`` for a missing folder, a missing or
        unreadable manifest, or a listed file missing, of another size or another sha256.
    """
    folder = Path(path)
    if not folder.is_dir():
        return OutputCheck(folder, False, (f"{folder}: not a folder",))
    manifest, bad = _read_manifest(folder)
    if manifest is None:
        return OutputCheck(folder, False, (bad or f"{folder}: no {MANIFEST} (not a complete maglevsim output "
                                                  f"folder: interrupted, or not written by maglevsim)",))
    problems = []
    listed = set()
    for row in manifest["files"]:
        name = row["name"]
        listed.add(name)
        p = folder / name
        if not p.is_file():
            problems.append(f"{p}: listed in {MANIFEST} but missing")
            continue
        size = p.stat().st_size
        if size != row["size"]:
            problems.append(f"{p}: {size} bytes, the manifest says {row['size']}")
        elif _sha256(p) != row["sha256"]:
            problems.append(f"{p}: its sha256 differs from the manifest's (changed after it was written)")
    unlisted = tuple(r["name"] for r in _listing(folder) if r["name"] not in listed)
    return OutputCheck(folder, not problems, tuple(problems), manifest, unlisted)


def require_output(path: str | os.PathLike, what: str = "folder") -> OutputCheck:
    """Refuse an incomplete maglevsim output folder; warn about one without a manifest.

    Parameters
    ----------
    path : str or path-like
        The folder a reader is about to read.
    what : str
        What the folder is, put in front of the message (``"estimate folder"``).

    Returns
    -------
    OutputCheck

    Raises
    ------
    OutputError
        The folder is a maglevsim output whose manifest is unreadable, or a file it lists is
        missing or changed, or it is a temporary folder of an interrupted command.

    Warns
    -----
    OutputWarning
        The folder has no manifest (its files are read as they are).
    """
    check = check_output(path)
    folder = Path(path)
    if _TMP_DIR.match(_abs(folder).name):
        raise OutputError(f"{what} {folder}: the temporary folder of an unfinished command, not an output; "
                          f"run the command again")
    if check.complete:
        return check
    if check.has_manifest or (folder / MANIFEST).exists():
        raise OutputError(f"{what} {folder} is incomplete or mixed: {check.problems[0]}; "
                          f"run the command that wrote it again")
    if folder.is_dir():
        warnings.warn(f"{what} {folder} has no {MANIFEST}: its files cannot be checked (written by hand, by "
                      f"another program, by an older maglevsim, or interrupted)", OutputWarning, stacklevel=2)
    return check


def check_source(path: str | os.PathLike, what: str = "file") -> None:
    """Refuse a file read from an incomplete maglevsim output folder.

    A file from a folder with a manifest must be listed in it with its size and checksum (and
    the folder complete); a file from a temporary folder of an interrupted command is refused; a
    file from any other folder is read as it is.

    Parameters
    ----------
    path : str or path-like
        A file about to be read (a record, a scenario file).
    what : str
        What the file is, put in front of the message (``"record"``).

    Raises
    ------
    OutputError
    """
    path = Path(path)
    folder = _abs(path).parent
    if _TMP_DIR.match(folder.name):
        raise OutputError(f"{what} {path}: in the temporary folder of an unfinished command; run it again")
    if not (folder / MANIFEST).exists():
        return
    check = check_output(folder)
    if not check.complete:
        raise OutputError(f"{what} {path}: its folder is an incomplete or mixed output: {check.problems[0]}; "
                          f"run the command that wrote it again")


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
