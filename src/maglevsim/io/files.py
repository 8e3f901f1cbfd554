"""Output files written atomically, the errors of writing, and where folders being built are.

:func:`atomic_write` writes a file beside its target (``.NAME.PID-XXXXXXXX.tmp``) and renames it
into place. A temporary file left by a killed process (its PID no longer alive) is removed by the
next write of the same file. Inside a folder being built by :func:`maglevsim.io.output_folder`,
files are written into its temporary folder (:func:`staged`). Every ``OSError`` while writing
becomes one :class:`OutputError` naming the file and what to do.
"""

from __future__ import annotations

import errno as _errno
import os
import re
import secrets
import stat
import threading
from pathlib import Path
from typing import Callable

from ..errors import MaglevError

__all__ = ["atomic_write_text", "atomic_write", "check_target", "staged", "OutputError", "OutputWarning"]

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
            from .folders import _refuse_foreign
            from .manifest import _read_manifest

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
