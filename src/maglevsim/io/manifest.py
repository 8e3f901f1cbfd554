"""The manifest of an output folder, and the checks of a folder or file a command reads.

``manifest.json``
    ``{"format": "maglevsim-output/1", "command": ..., "maglevsim": VERSION, "created": ISO time
    (UTC), "files": [{"name": relative path, "size": bytes, "sha256": hex}, ...],
    "history": [earlier commands of an updated folder]}``. :func:`check_output` tells a reader
    whether a folder is complete (the manifest present and every file it lists of the listed
    size and checksum); :func:`require_output` and :func:`check_source` refuse what a command
    must not read. It is written last into a folder by :func:`maglevsim.io.output_folder`.
"""

from __future__ import annotations

import hashlib
import json
import os
import warnings
from dataclasses import dataclass, field
from pathlib import Path

from .files import _TMP_DIR, _TMP_FILE, _LEGACY_TMP_FILE, OutputError, OutputWarning, _abs

__all__ = ["check_output", "require_output", "check_source", "OutputCheck", "MANIFEST", "MANIFEST_FORMAT"]

#: The name of the manifest, the last file written into a complete output folder.
MANIFEST = "manifest.json"
#: The ``format`` of a manifest.
MANIFEST_FORMAT = "maglevsim-output/1"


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
    from .. import __version__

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
