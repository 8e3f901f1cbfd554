"""A record file read by slices of samples: a long record in bounded memory.

:func:`open_record` gives a :class:`RecordReader` whose :meth:`~RecordReader.read` returns the
samples ``k0 .. k1 - 1`` as a :class:`~maglevsim.records.Record` (its ``start`` the front magnets'
position at ``k0`` by the tachometer, the speed integrated from the file's first sample), checked as
:func:`~maglevsim.records.load_record` checks a whole record: the time finite, increasing and
continuing the slice before; each channel's values within what its sensor reads; runs of missing
samples at most ``max_nan_run`` long (counted within a slice).

- **HDF5** (a ``run``'s ``signals.h5``, any file of 1-D datasets): each slice read from the
  datasets directly; the reader holds nothing between reads but the running position.
- **CSV** with a header: read forwards in blocks (pandas' chunked reader, only the columns used);
  slices must come in order (``k0`` never smaller than the previous slice's), overlapping ones
  included: the reader keeps the rows from the last ``k0`` on. The number of rows is counted once
  (a pass over the file's bytes).
- Anything else (``.mat`` files, a mapping that reads a matrix, a CSV without a header) is read whole
  by :func:`~maglevsim.records.load_record` and sliced (views, no copies): correct, but its memory
  grows with the record (:attr:`RecordReader.streamed` False).
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Mapping

import numpy as np

from .._timebase import check_time, printed_grid
from ..errors import RecordError
from ..units import to_si
from .channels import CHANNELS
from .mapping import ChannelSource, RecordMap, as_map
from .record import Record, _check_range, _longest_missing_run, load_record

__all__ = ["RecordReader", "open_record"]

#: Rows per block of the CSV reader.
CSV_BLOCK = 200_000


class RecordReader:
    """Slices of one record file (module docstring); :func:`open_record` makes one.

    Parameters
    ----------
    source : str
        The file, for messages.
    n : int
        Samples in the record (at least 2).
    t0, t_last : float, [s]
        Its first and last time.
    names : tuple of str
        Channels present.
    speed : float, str, pint Quantity or None, [m/s]
        The speed told, for a file without a ``speed`` column.
    start : float, [m]
        The front magnets' position at the first sample.
    streamed : bool
        Slices are read from the file (True) or from a record held whole (False).
    max_nan_run : int or None
        Longest run of missing samples a channel may have; None: 1 % of the record's samples.

    Attributes
    ----------
    n : int
        Samples in the record.
    dt : float, [s]
        Mean sample step (from the first and the last time).
    t0 : float, [s]
        First time.
    source : str
        The file, for messages.
    streamed : bool
        True: slices are read from the file, memory bounded by the slice; False: the record is held
        whole.
    names : tuple of str
        Channels present.
    """

    def __init__(self, source: str, n: int, t0: float, t_last: float, names: tuple[str, ...], *, speed,
                 start: float, streamed: bool, max_nan_run: int | None):
        if n < 2:
            raise RecordError(f"{source}: t: expected at least 2 samples, got {n}")
        self.source, self.n, self.t0, self.names, self.streamed = source, int(n), float(t0), names, streamed
        self.dt = float((t_last - t0) / (n - 1))
        if not self.dt > 0:
            raise RecordError(f"{source}: t: the last time {t_last:g} s is not after the first {t0:g} s")
        self._speed = speed
        self._start = float(start)
        self._limit = max(1, int(round(0.01 * n))) if max_nan_run is None else int(max_nan_run)
        self.timebase = None

    # -- what each kind of file reads ------------------------------------------------------------------
    def _columns(self, k0: int, k1: int) -> tuple[np.ndarray, dict[str, np.ndarray]]:
        """Time [s] and SI channels (``speed`` among them, if the file has one) of samples ``k0 .. k1 - 1``."""
        raise NotImplementedError

    def close(self) -> None:
        """Release the file."""

    def __enter__(self) -> "RecordReader":
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    # -- the common part -------------------------------------------------------------------------------
    def read(self, k0: int, k1: int) -> Record:
        """Samples ``k0 .. k1 - 1`` as a checked record.

        Parameters
        ----------
        k0, k1 : int
            ``0 <= k0 < k1 <= n``, ``k1 - k0 >= 2``; for a CSV, ``k0`` at least the previous read's.

        Returns
        -------
        Record
            ``start``: the front magnets' position at ``k0``, the file's speed integrated from its
            first sample (the trapezoid rule, as :meth:`Record.x_front`).

        Raises
        ------
        RecordError
            A bad slice (module docstring), or one outside the record.
        """
        k0, k1 = int(k0), min(int(k1), self.n)
        if not 0 <= k0 < k1 - 1:
            raise RecordError(f"{self.source}: samples {k0} to {k1}: expected 0 <= k0 < k1 - 1 within {self.n} samples")
        t, raw = self._columns(k0, k1)
        where = self.source
        t, _ = check_time(t, error=RecordError, where=where)
        try:
            check_time(t, error=RecordError, uniform=True, where=where)
        except RecordError:
            grid = printed_grid(t)
            if grid is None:
                raise
            t = grid.times(t.size)
            self.timebase = self.timebase or grid
        for name, v in raw.items():
            run, first = _longest_missing_run(v)
            if run > self._limit:
                raise RecordError(f"{where}: {name}: {run} missing (NaN) samples in a row from t = {t[first]:.6g} s; "
                                  f"at most {self._limit} are masked (max_nan_run)")
            _check_range(where, name, v, t)
        speed = raw.pop("speed", None)
        if speed is None and self._speed is not None:
            speed = to_si(self._speed, "speed", name="speed", error=RecordError, where=where)
        start = self._position(k0, t, speed)
        return Record(t, raw, speed, start, source=where)

    def _position(self, k0: int, t: np.ndarray, speed) -> float:
        """The tachometer's position at sample ``k0``: from the last slice where it covers ``k0``, else
        integrated from the file's first sample."""
        if speed is None:
            return self._start
        if np.ndim(speed) == 0:
            return self._start + float(speed) * (float(t[0]) - self.t0)
        v = np.asarray(speed, dtype=float)
        j0, tt, vv, x = self._prev
        if k0 == 0:
            x = self._start
        elif j0 <= k0 < j0 + tt.size:
            x = x + float(np.trapezoid(vv[:k0 - j0 + 1], tt[:k0 - j0 + 1]))
        else:
            x, k = self._start, 0
            while k < k0:
                k1 = min(k0 + 1, k + CSV_BLOCK)
                tb, raw = self._columns(k, k1)
                x += float(np.trapezoid(raw["speed"], tb))
                k = k1 - 1
        self._prev = (k0, t, v, x)
        return x

    _prev: tuple = (0, np.zeros(0), np.zeros(0), 0.0)


class _H5Reader(RecordReader):
    """An HDF5 file of 1-D datasets (a ``run``'s ``signals.h5``), read by slices."""

    def __init__(self, path: Path, rmap: RecordMap, f, sources: dict[str, ChannelSource], time: ChannelSource, *,
                 speed, start, max_nan_run):
        self.f, self.sources, self.time, self.rmap = f, sources, time, rmap
        ds = {name: self._dataset(src) for name, src in sources.items()}
        n = min(d.shape[0] for d in ds.values())
        for name, d in ds.items():
            if d.shape[0] != n:
                raise RecordError(f"{path}: {name}: {d.shape[0]} samples, but another channel has {n}")
        self._ds = ds
        if time.rate is None:
            td = self._dataset(time)
            if td.shape[0] != n:
                raise RecordError(f"{path}: t: {td.shape[0]} samples, but the channels have {n}")
            self._td = td
            t0, t1 = (float(time.convert(np.asarray(td[k:k + 1], dtype=float))[0]) for k in (0, n - 1))
        else:
            self._td = None
            t0, t1 = time.start, time.start + (n - 1) / time.rate
        names = tuple(c for c in CHANNELS if c in sources)
        super().__init__(str(path), n, t0, t1, names, speed=speed, start=start, streamed=True,
                         max_nan_run=max_nan_run)

    def _dataset(self, src: ChannelSource):
        node = self.f
        for part in str(src.column).split("."):
            node = node[part]
        if len(node.shape) != 1:
            raise _Unsupported
        return node

    def _columns(self, k0, k1):
        if self._td is not None:
            t = self.time.convert(np.asarray(self._td[k0:k1], dtype=float))
        else:
            t = self.time.start + np.arange(k0, k1) / self.time.rate
        return t, {name: src.convert(np.asarray(self._ds[name][k0:k1], dtype=float))
                   for name, src in self.sources.items()}

    def close(self) -> None:
        self.f.close()


class _CsvReader(RecordReader):
    """A CSV file with a header, read forwards in blocks of the columns used."""

    def __init__(self, path: Path, rmap: RecordMap, sources: dict[str, ChannelSource], time: ChannelSource,
                 columns: list[str], *, speed, start, max_nan_run):
        self.path, self.rmap, self.sources, self.time, self.columns = path, rmap, sources, time, columns
        o = rmap.csv
        self._options = dict(comment="#", sep=o.get("delimiter", ","), decimal=o.get("decimal", "."),
                             skipinitialspace=True, index_col=False)
        self._skip = o.get("skip_rows", 0)
        first = self._frame(nrows=2)
        if first.shape[0] == 0:
            raise RecordError(f"{path}: no rows of data")
        n = _count_rows(path, self._skip)
        t0 = float(self._time(first)[0])
        t_last = self._last_time(n)
        names = tuple(c for c in CHANNELS if c in sources)
        super().__init__(str(path), n, t0, t_last, names, speed=speed, start=start, streamed=True,
                         max_nan_run=max_nan_run)
        self._it = None
        self._buf = None                  # (first row, DataFrame)

    def _usecols(self):
        want = set(self.columns)
        return lambda c: str(c).strip() in want

    def _frame(self, **kw):
        import pandas as pd

        try:
            df = pd.read_csv(self.path, **self._options, skiprows=self._skip, header=0, usecols=self._usecols(), **kw)
        except (OSError, ValueError, UnicodeDecodeError) as exc:
            raise RecordError(f"{self.path}: cannot read as CSV ({str(exc).splitlines()[0]})") from None
        return _stripped(df)

    def _time(self, df) -> np.ndarray:
        if self.time.rate is not None:
            return self.time.start + np.arange(df.shape[0]) / self.time.rate
        return self.time.convert(_floats(self.path, df, self.time.column))

    def _last_time(self, n: int) -> float:
        if self.time.rate is not None:
            return self.time.start + (n - 1) / self.time.rate
        with open(self.path, "rb") as fh:             # the last line
            fh.seek(0, os.SEEK_END)
            size = fh.tell()
            fh.seek(max(0, size - 65536))
            tail = fh.read().rstrip().splitlines()[-1].decode()
        import io

        import pandas as pd

        head = _stripped(pd.read_csv(self.path, **self._options, skiprows=self._skip, header=0, nrows=0)).columns
        df = _stripped(pd.read_csv(io.StringIO(self._options["sep"].join(head) + "\n" + tail), **self._options,
                                   header=0, usecols=self._usecols()))
        return float(self.time.convert(_floats(self.path, df, self.time.column))[-1])

    def _columns(self, k0, k1):
        import pandas as pd

        if self._buf is None or k0 < self._buf[0]:
            if self._buf is not None:
                raise RecordError(f"{self.path}: a CSV record is read forwards: samples from {k0} after "
                                  f"{self._buf[0]}")
            self._it = pd.read_csv(self.path, **self._options, skiprows=self._skip, header=0,
                                   usecols=self._usecols(), chunksize=CSV_BLOCK)
            self._buf = (0, None)
        j0, df = self._buf
        if df is not None and k0 > j0:
            df = df.iloc[k0 - j0:]
            j0 = k0
        while (0 if df is None else df.shape[0]) < k1 - j0:
            try:
                block = _stripped(next(self._it))
            except StopIteration:
                break
            df = block if df is None else pd.concat([df, block], ignore_index=True)
        self._buf = (j0, df.reset_index(drop=True))
        part = df.iloc[k0 - j0:k1 - j0]
        if self.time.rate is not None:
            t = self.time.start + np.arange(k0, k0 + part.shape[0]) / self.time.rate
        else:
            t = self.time.convert(_floats(self.path, part, self.time.column))
        return t, {name: src.convert(_floats(self.path, part, src.column)) for name, src in self.sources.items()}


    def close(self) -> None:
        if self._it is not None:
            self._it.close()
        self._it = self._buf = None


class _Unsupported(Exception):
    """A file or mapping the slice readers do not read: read whole instead."""


class _WholeReader(RecordReader):
    """A record read whole (:func:`load_record`) and sliced."""

    def __init__(self, record: Record):
        self.record = record
        super().__init__(record.source, record.t.size, record.t[0], record.t[-1], record.names, speed=None,
                         start=record.start, streamed=False, max_nan_run=None)
        self.timebase = record.timebase

    def read(self, k0, k1):
        r = self.record
        k0, k1 = int(k0), min(int(k1), self.n)
        if not 0 <= k0 < k1 - 1:
            raise RecordError(f"{self.source}: samples {k0} to {k1}: expected 0 <= k0 < k1 - 1 within {self.n} samples")
        start = float(r.x_front()[k0]) if r.speed is not None and k0 else r.start
        speed = None if r.speed is None else r.speed[k0:k1]
        return Record(r.t[k0:k1], {c: v[k0:k1] for c, v in r.channels.items()}, speed, start, r.source)


def _stripped(df):
    df.columns = [str(c).strip() for c in df.columns]
    return df


def _floats(path, df, column) -> np.ndarray:
    try:
        return df[column].to_numpy(dtype=float)
    except (TypeError, ValueError):
        raise RecordError(f"{path}: column {column!r}: expected numbers (empty cells are read as missing)") from None


def _count_rows(path: Path, skip: int) -> int:
    """Data rows of a CSV: its lines less the skipped ones, the header, comment lines and blank lines (a
    file over 1 MB: the comments of its first 200 lines and the blank lines at its end)."""
    if path.stat().st_size <= 1 << 20:
        with open(path, "rb") as fh:
            lines = fh.read().splitlines()[skip:]
        return sum(1 for line in lines if line.strip() and not line.lstrip().startswith(b"#")) - 1
    n, last = 0, b"\n"
    with open(path, "rb") as fh:
        while True:
            block = fh.read(1 << 24)
            if not block:
                break
            n += block.count(b"\n")
            last = block[-1:]
    if last != b"\n":
        n += 1
    with open(path, "rb") as fh:                       # blank lines at the end are no rows
        fh.seek(0, os.SEEK_END)
        fh.seek(max(0, fh.tell() - 65536))
        tail = fh.read()
    stripped = tail.rstrip()
    n -= tail[len(stripped):].count(b"\n") - (1 if last == b"\n" else 0)
    with open(path, "rb") as fh:                       # comment lines (the header's notes) and blank lines
        head = [line for line in (fh.readline() for _ in range(skip + 200)) if line]
    blank_or_comment = sum(1 for line in head[skip:] if not line.strip() or line.lstrip().startswith(b"#"))
    return n - skip - 1 - blank_or_comment


def open_record(path: str | os.PathLike, mapping: RecordMap | Mapping | str | os.PathLike | None = None, *,
                speed: object = None, start: object = 0.0, max_nan_run: int | None = None) -> RecordReader:
    """A reader of a record file by slices (module docstring); its arguments as :func:`load_record`'s.

    Parameters
    ----------
    path : str or path
        CSV, ``.mat`` or HDF5 file.
    mapping : path, dict, RecordMap or None
        The mapping file (:mod:`maglevsim.records.mapping`); None: the project's own names, SI.
    speed : float, str or pint Quantity, [m/s], optional
        Vehicle speed if the file has no ``speed`` column.
    start : float, str or pint Quantity, [m]
        Guideway coordinate of the front magnets at the first sample.
    max_nan_run : int, optional
        Longest run of missing samples a channel may have; default 1 % of the record's samples.

    Returns
    -------
    RecordReader
        Close it when done (or use it as a context manager).

    Raises
    ------
    RecordError
        The file cannot be read, or a channel is missing (as :func:`load_record`).
    """
    path = Path(path)
    rmap = as_map(mapping)
    x0 = to_si(start, "length", name="start", error=RecordError, where=str(path))
    try:
        reader = _slice_reader(path, rmap, speed, x0, max_nan_run)
    except RecordError:
        raise
    except Exception:                       # noqa: BLE001 - any file the slice readers do not read is read whole,
        reader = None                       # by the loader that names what is wrong with it, if anything
    if reader is None:
        return _WholeReader(load_record(path, rmap, speed=speed, start=start, max_nan_run=max_nan_run))
    return reader


def _sources(names: list[str], rmap: RecordMap, path: Path) -> dict[str, ChannelSource]:
    """The channels a default mapping reads from ``names`` (the measured ones first), or the mapping's."""
    if not rmap.default:
        if any(s.matrix is not None for s in rmap.channels):
            raise _Unsupported
        return {s.name: s for s in rmap.channels}
    have = set(names)
    out = {}
    for name in CHANNELS + ("speed",):
        for alias in (f"{name}_meas", name):
            if alias in have:
                out[name] = ChannelSource(name, alias, key=alias)
                break
    if not any(n in out for n in CHANNELS):
        raise RecordError(f"{path}: no channel named {', '.join(CHANNELS)} (SI units); "
                          f"for other names or units give a mapping file (--map)")
    return out


def _slice_reader(path: Path, rmap: RecordMap, speed, start, max_nan_run) -> RecordReader | None:
    from ..io.paths import regular_file

    regular_file(path, "", "record file", error=RecordError)
    import h5py

    time = rmap.time
    if time.matrix is not None:
        raise _Unsupported
    from .stores import file_head

    first = file_head(path)
    if h5py.is_hdf5(path):
        if first.startswith(b"MATLAB"):
            raise _Unsupported
        f = h5py.File(path, "r")
        try:
            sources = _sources([k for k in f.keys() if not k.startswith("#")], rmap, path)
            for src in sources.values():
                node = f
                for part in str(src.column).split("."):
                    if part not in node:
                        raise _Unsupported      # the whole reader names what is missing
                    node = node[part]
            return _H5Reader(path, rmap, f, sources, time, speed=speed, start=start, max_nan_run=max_nan_run)
        except BaseException:
            f.close()
            raise
    if first.startswith(b"MATLAB") or path.suffix.lower() == ".mat" or not rmap.csv.get("header", True):
        raise _Unsupported
    import pandas as pd

    try:
        header = _stripped(pd.read_csv(path, comment="#", sep=rmap.csv.get("delimiter", ","),
                                       skiprows=rmap.csv.get("skip_rows", 0), header=0, nrows=0,
                                       skipinitialspace=True, index_col=False)).columns
    except (OSError, ValueError, UnicodeDecodeError):
        raise _Unsupported from None
    names = list(header)
    if len(set(names)) != len(names):
        raise _Unsupported
    sources = _sources(names, rmap, path)
    columns = [s.column for s in sources.values()] + ([time.column] if time.rate is None else [])
    if any(not isinstance(c, str) or c not in names for c in columns):
        raise _Unsupported
    return _CsvReader(path, rmap, sources, time, columns, speed=speed, start=start, max_nan_run=max_nan_run)
