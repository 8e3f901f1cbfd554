"""The local pool's spool: worker outcomes as raw NumPy arrays and JSON (never pickles), in a private folder."""

from __future__ import annotations

import json
import os
import shutil
import stat
from pathlib import Path

import numpy as np

from ..errors import CampaignError
from ..io.h5table import EncodedColumn
from .store import write_error
from .worker import Outcome, Table


__all__ = ["write_outcomes", "read_outcomes", "make_spool"]


#: The first bytes of a spool file, then the JSON header's length (8 bytes, little-endian), the header, the data.
MAGIC = b"maglevsim spool 1\n"


def write_outcomes(file, outcomes: list[Outcome]) -> None:
    """Write outcomes as raw arrays and a JSON header: a format that cannot hold code.

    The file: :data:`MAGIC`, the header's length, the header (JSON: each outcome's fields and,
    for each of its columns, where its bytes are, its dtype and shape), then the columns' bytes
    one after the other. A compressed column (:class:`~maglevsim.io.h5table.EncodedColumn`) is
    its chunks one after the other, its dtype, size, level and chunk lengths in the header. The
    arrays are written as they are in memory (no copy, no checksum: the file lives for one
    batch, in a folder private to this user).

    Parameters
    ----------
    file : binary file
    outcomes : list of Outcome
    """
    parts, meta = [], []
    offset = 0
    for o in outcomes:
        tables = {}
        for name, table in o.tables.items():
            columns = []
            for column in table.columns:
                if isinstance(column, EncodedColumn):
                    columns.append({"at": offset, "encoded": [column.dtype, column.size, column.level,
                                                              [len(c) for c in column.chunks]]})
                    parts += column.chunks
                    offset += column.nbytes
                else:
                    column = np.ascontiguousarray(column)
                    if column.dtype.hasobject:
                        raise ValueError(f"{name}: a column of Python objects cannot be spooled")
                    columns.append({"at": offset, "dtype": column.dtype.str, "shape": list(column.shape)})
                    parts.append(column)
                    offset += column.nbytes
            tables[name] = {"names": list(table.names), "units": list(table.units), "columns": columns}
        meta.append({"index": int(o.index), "status": o.status, "reason": o.reason,
                     "drawn": {p: (v if isinstance(v, str) else float(v)) for p, v in o.drawn.items()},
                     "seeds": {p: int(v) for p, v in o.seeds.items()}, "scenario": o.scenario, "tables": tables,
                     "timings": {p: float(v) for p, v in o.timings.items()},
                     "attributes": {p: (v if isinstance(v, str) else float(v)) for p, v in o.attributes.items()},
                     "warnings": [list(w) for w in o.warnings]})
    header = json.dumps({"outcomes": meta, "bytes": offset}).encode("utf-8")
    file.write(MAGIC + len(header).to_bytes(8, "little") + header)
    for part in parts:
        file.write(part.data if isinstance(part, np.ndarray) else part)


def read_outcomes(path: str | os.PathLike) -> list[Outcome]:
    """Read what :func:`write_outcomes` wrote (raw arrays of numbers and fixed-length strings only).

    Parameters
    ----------
    path : path

    Raises
    ------
    CampaignError
        The file is not such a file (it names the file).
    """
    try:
        with open(path, "rb") as f:
            data = f.read()
        if not data.startswith(MAGIC):
            raise ValueError("not a spool file")
        start = len(MAGIC) + 8
        size = int.from_bytes(data[len(MAGIC):start], "little")
        header = json.loads(data[start:start + size].decode("utf-8"))
        body = start + size
        if len(data) != body + int(header["bytes"]):
            raise ValueError(f"{len(data)} bytes, the header says {body + int(header['bytes'])}")
        out = []
        for m in header["outcomes"]:
            tables = {name: Table(tuple(t["names"]), tuple(_column(data, body, c) for c in t["columns"]),
                                  tuple(t["units"])) for name, t in m["tables"].items()}
            for t in tables.values():
                if len(t.columns) != len(t.names):
                    raise ValueError("a table's columns and names differ in number")
            out.append(Outcome(int(m["index"]), m["status"], m["reason"], m["drawn"], m["seeds"], m["scenario"],
                               tables, m["timings"], m.get("attributes", {}),
                               tuple((str(c), str(t)) for c, t in m.get("warnings", []))))
        return out
    except (OSError, ValueError, KeyError, TypeError, EOFError, AttributeError) as exc:
        raise CampaignError(f"{path}: not a batch of outcomes written by a worker ({type(exc).__name__}: {exc}); "
                            f"was the spool folder tampered with?") from None


def _column(data: bytes, body: int, column: dict):
    """A column as :func:`write_outcomes` wrote it: an array, or the compressed column it holds."""
    at = body + int(column["at"])
    encoded = column.get("encoded")
    if encoded is not None:
        dtype, size, level, lengths = encoded
        if np.dtype(dtype).kind not in "biuf":
            raise ValueError(f"a compressed column of dtype {np.dtype(dtype)} (numbers only)")
        ends = at + np.cumsum([0] + [int(n) for n in lengths])
        if ends[-1] > len(data) or min(lengths, default=0) < 0:
            raise ValueError("a compressed column's chunks run past the file")
        view = memoryview(data)                   # the chunks as views of the file's bytes: no copy
        return EncodedColumn(str(np.dtype(dtype).str), int(size),
                             tuple(view[a:b] for a, b in zip(ends[:-1], ends[1:])), int(level))
    dtype = np.dtype(column["dtype"])
    if dtype.hasobject or dtype.kind not in "biufcSU":
        raise ValueError(f"a column of dtype {dtype} (numbers and strings of fixed length only)")
    shape = tuple(int(n) for n in column["shape"])
    count = int(np.prod(shape, dtype=np.int64))
    if at + count * dtype.itemsize > len(data):
        raise ValueError("a column runs past the file")
    return np.frombuffer(data, dtype=dtype, count=count, offset=at).reshape(shape)


def make_spool(spool: Path) -> None:
    """Create the spool folder private to this user, or empty the one a killed run of ours left.

    Parameters
    ----------
    spool : Path

    Raises
    ------
    CampaignError
        ``spool`` exists and is not a folder of this user's that only this user can open
        (anyone who can write there could hand the campaign files of their own).
    """
    try:
        os.mkdir(spool, 0o700)
        return
    except FileExistsError:
        pass
    except OSError as exc:
        raise write_error(spool, exc) from None
    st = os.lstat(spool)
    why = None
    if not stat.S_ISDIR(st.st_mode):
        why = "it is not a folder" + (" (a symbolic link)" if stat.S_ISLNK(st.st_mode) else "")
    elif st.st_uid != os.getuid():
        why = f"it belongs to user id {st.st_uid}, not to this user ({os.getuid()})"
    elif st.st_mode & 0o077:
        why = f"its mode {stat.S_IMODE(st.st_mode):04o} lets other users in (expected 0700)"
    if why:
        raise CampaignError(f"{spool}: refusing this spool folder of the campaign's workers: {why}; remove it (and "
                            f"check who made it), then run again")
    for entry in os.scandir(spool):                 # a killed run's batches: they were never committed
        if entry.is_dir(follow_symlinks=False):
            shutil.rmtree(entry.path, ignore_errors=True)
        else:
            os.unlink(entry.path)



def _clear_spool(spool: Path) -> None:
    """Remove the spool a killed run of this user left (any other is left alone, for :func:`make_spool` to refuse)."""
    try:
        st = os.lstat(spool)
    except FileNotFoundError:
        return
    if stat.S_ISDIR(st.st_mode) and st.st_uid == os.getuid() and not st.st_mode & 0o077:
        shutil.rmtree(spool, ignore_errors=True)
