"""The arrays of a record file by name: CSV, MATLAB ``.mat`` v5 and v7.3, and HDF5.

Files: ``.csv``/``.txt`` (header row of names, ``#`` comment lines; the options of a mapping's
``[csv]`` table), ``.mat`` v5 (any MATLAB ``save``; read with :func:`scipy.io.loadmat`) and v7.3
(HDF5 with MATLAB's header; MATLAB stores arrays transposed there, so an N x k matrix is a k x N
dataset: it is read back as N x k), and plain HDF5 (``.h5``, datasets at the root as
:mod:`maglevsim.output` writes them). The format is found from the file's first bytes, not its
name. Every problem is a :class:`~maglevsim.errors.RecordError` naming the file.
"""

from __future__ import annotations

from pathlib import Path
from typing import Mapping

import numpy as np

from ..errors import RecordError
from .mapping import ChannelSource

__all__ = ["Store", "CsvStore", "MatStore", "H5Store", "open_store", "read_vector"]


class Store:
    """The arrays of one file, by name (dotted into structs and groups) or CSV column number.

    Parameters
    ----------
    path : Path
        The file.
    kind : str
        Its format, for messages (``"CSV"``, ``".mat v5"``, ``".mat v7.3"``, ``"HDF5"``).
    """

    def __init__(self, path: Path, kind: str):
        self.path, self.kind = path, kind

    def names(self) -> list[str]:
        """The names of the arrays at the top level (CSV columns, variables, datasets)."""
        raise NotImplementedError

    def get(self, name: str | int) -> np.ndarray | None:
        """The array ``name`` as float, or None if the file has none of that name.

        Parameters
        ----------
        name : str or int
            A name, dotted into structs and groups (``"rec.signals.values"``), or a CSV column number.

        Returns
        -------
        ndarray or None
            Float, as stored (a v7.3 matrix transposed back to MATLAB's N x k).
        """
        raise NotImplementedError

    def close(self) -> None:
        """Release the file."""


def _refuse_repeated_columns(path: Path, options: Mapping, width: int) -> None:
    """Refuse a CSV header that names a column twice (pandas would rename the second ``g1.1``)."""
    sep = options.get("delimiter", ",")
    with open(path, encoding="utf-8", errors="replace") as fh:
        skipped = 0
        for line in fh:
            if skipped < options.get("skip_rows", 0):
                skipped += 1
                continue
            if line.lstrip().startswith("#") or not line.strip():
                continue
            names = [n.strip() for n in line.rstrip("\r\n").split(sep)]
            for k, name in enumerate(names):
                if name in names[:k]:
                    raise RecordError(f"{path}: column {name!r} appears twice in the header (columns {names.index(name) + 1} "
                                      f"and {k + 1}); expected each column once")
            return


class CsvStore(Store):
    """A CSV file (see :class:`Store`).

    Parameters
    ----------
    path : Path
        The file.
    options : dict
        A mapping's ``[csv]`` table: ``delimiter``, ``decimal``, ``skip_rows``, ``header``.
    """

    def __init__(self, path: Path, options: Mapping):
        super().__init__(path, "CSV")
        import pandas as pd

        header = options.get("header", True)
        try:
            self.df = pd.read_csv(path, comment="#", sep=options.get("delimiter", ","),
                                  decimal=options.get("decimal", "."), skiprows=options.get("skip_rows", 0),
                                  header=0 if header else None, skipinitialspace=True)
        except FileNotFoundError:
            raise RecordError(f"{path}: no such file") from None
        except (OSError, ValueError, UnicodeDecodeError) as exc:
            raise RecordError(f"{path}: cannot read as CSV ({str(exc).splitlines()[0]})") from None
        self.df.columns = [str(c).strip() for c in self.df.columns]
        if header:
            _refuse_repeated_columns(path, options, len(self.df.columns))

    def names(self) -> list[str]:
        return list(self.df.columns)

    def get(self, name):
        if isinstance(name, int):
            if name >= self.df.shape[1]:
                return None
            col = self.df.iloc[:, name]
        elif name in self.df.columns:
            col = self.df[name]
        else:
            return None
        try:
            return col.to_numpy(dtype=float)
        except (TypeError, ValueError):
            raise RecordError(f"{self.path}: column {name!r}: expected numbers (empty cells are read as missing)") from None


class MatStore(Store):
    """A MATLAB ``.mat`` v5 file (see :class:`Store`).

    Parameters
    ----------
    path : Path
        The file.
    """

    def __init__(self, path: Path):
        super().__init__(path, ".mat v5")
        import scipy.io

        try:
            data = scipy.io.loadmat(path, simplify_cells=True)
        except FileNotFoundError:
            raise RecordError(f"{path}: no such file") from None
        except Exception as exc:  # scipy raises MatReadError, ValueError, TypeError ... on a bad file
            raise RecordError(f"{path}: cannot read as a MATLAB .mat file ({str(exc).splitlines()[0] or type(exc).__name__})") from None
        self.data = {k: v for k, v in data.items() if not k.startswith("__")}

    def names(self) -> list[str]:
        return list(self.data)

    def get(self, name):
        if isinstance(name, int):
            return None
        node = self.data
        for part in name.split("."):
            if not isinstance(node, dict) or part not in node:
                return None
            node = node[part]
        if isinstance(node, dict):
            raise RecordError(f"{self.path}: {name!r} is a struct (fields {', '.join(node)}), not an array")
        try:
            return np.asarray(node, dtype=float)
        except (TypeError, ValueError):
            raise RecordError(f"{self.path}: {name!r}: expected a numeric array, got MATLAB {type(node).__name__}") from None


class H5Store(Store):
    """An HDF5 file, or a MATLAB ``.mat`` v7.3 file (HDF5 behind a MATLAB header; see :class:`Store`).

    Parameters
    ----------
    path : Path
        The file.
    matlab : bool
        True for a MATLAB v7.3 file: its arrays are transposed back to MATLAB's layout.
    """

    def __init__(self, path: Path, matlab: bool):
        super().__init__(path, ".mat v7.3" if matlab else "HDF5")
        import h5py

        self.matlab = matlab
        try:
            self.f = h5py.File(path, "r")
        except OSError as exc:
            raise RecordError(f"{path}: cannot read as HDF5 ({exc})") from None

    def names(self) -> list[str]:
        return [k for k in self.f.keys() if not k.startswith("#")]

    def get(self, name):
        import h5py

        if isinstance(name, int):
            return None
        key = "/".join(name.split("."))
        if key not in self.f:
            return None
        node = self.f[key]
        if isinstance(node, h5py.Group):
            raise RecordError(f"{self.path}: {name!r} is a {'struct' if self.matlab else 'group'} "
                              f"(fields {', '.join(node.keys())}), not an array")
        if self.matlab and node.attrs.get("MATLAB_empty", 0):
            return np.zeros(0)
        if node.dtype.kind not in "biuf":
            raise RecordError(f"{self.path}: {name!r}: expected a numeric array, got {node.dtype}")
        a = np.asarray(node[()], dtype=float)
        # MATLAB writes column-major arrays as they lie in memory: an N x k matrix is a k x N dataset
        return a.T if self.matlab else a

    def close(self) -> None:
        self.f.close()


def open_store(path: Path, csv_options: Mapping) -> Store:
    """The store of a file, its format found from its first bytes (then its name).

    Parameters
    ----------
    path : Path
        The record file.
    csv_options : dict
        A mapping's ``[csv]`` table, used if the file is CSV.

    Returns
    -------
    Store
        Close it when done.

    Raises
    ------
    RecordError
        No such file, or it cannot be read in the format it has.
    """
    try:
        with open(path, "rb") as fh:
            first = fh.read(128)
    except FileNotFoundError:
        raise RecordError(f"{path}: no such file") from None
    except OSError as exc:
        raise RecordError(f"{path}: cannot read ({exc.strerror or exc})") from None
    import h5py

    if h5py.is_hdf5(path):
        return H5Store(path, matlab=first.startswith(b"MATLAB"))
    if first.startswith(b"MATLAB") or path.suffix.lower() == ".mat":
        return MatStore(path)
    return CsvStore(path, csv_options)


def read_vector(store: Store, src: ChannelSource, where_map: str) -> np.ndarray:
    """The stored numbers of one signal: a named vector, or a column (or row) of a matrix.

    Parameters
    ----------
    store : Store
        The open file.
    src : ChannelSource
        Where the signal is.
    where_map : str
        The mapping file, named in messages about its keys ("" without one).

    Returns
    -------
    ndarray, shape (N,), [stored unit]
        As stored (not yet converted, see :meth:`ChannelSource.convert`).

    Raises
    ------
    RecordError
        The name is missing from the file, not a vector, or the index is past the matrix.
    """
    path = store.path
    key = f"{src.key}.{'matrix' if src.matrix is not None else 'column'}"
    if where_map:
        key = f"{where_map}: {key}"
    name = src.matrix if src.matrix is not None else src.column
    a = store.get(name)
    if a is None:
        shown = ", ".join(map(str, store.names()[:20])) + (", ..." if len(store.names()) > 20 else "")
        thing = "column" if store.kind == "CSV" else "variable"
        raise RecordError(f"{path}: {key}: no {thing} {name!r} in the file (it has: {shown or 'nothing'})")
    if src.matrix is None:
        if a.ndim == 2 and 1 in a.shape:
            a = a.ravel()
        if a.ndim != 1:
            raise RecordError(f"{path}: {key}: {name!r} is a {' x '.join(map(str, a.shape))} array, not a vector; "
                              f"use matrix = {name!r} with index = k")
        return a
    if a.ndim == 1:
        a = a[:, None]
    if a.ndim != 2:
        raise RecordError(f"{path}: {key}: {name!r} is a {a.ndim}-D array; expected a matrix")
    if a.shape[1] > a.shape[0]:       # more columns than rows: one signal per row
        a = a.T
    if src.index >= a.shape[1]:
        raise RecordError(f"{path}: {key}: {name!r} holds {a.shape[1]} signals (index 0 to {a.shape[1] - 1}), "
                          f"got index = {src.index}")
    return a[:, src.index]
