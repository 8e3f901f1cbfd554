"""The arrays of a record file by name: CSV, MATLAB ``.mat`` v5 and v7.3, and HDF5.

Files: ``.csv``/``.txt`` (header row of names, ``#`` comment lines; the options of a mapping's
``[csv]`` table), ``.mat`` v5 (any MATLAB ``save``; read with :func:`scipy.io.loadmat`) and v7.3
(HDF5 with MATLAB's header; MATLAB stores arrays transposed there, so an N x k matrix is a k x N
dataset: it is read back as N x k), and plain HDF5 (``.h5``, datasets at the root as
:mod:`maglevsim.io.run_files` writes them). The format is found from the file's first bytes, not its
name. Every problem is a :class:`~maglevsim.errors.RecordError` naming the file.

Names in ``.mat`` files follow MATLAB's own syntax: dots into structs (``rec.signals.values``),
and a 1-based index into a struct array or a cell array (``yout.signals(2).values``,
``data{1}``), one linear index counted down the columns as MATLAB counts. In v7.3 a struct array
is a group whose fields are datasets of object references, one per element, and a cell array a
dataset of references (``MATLAB_class = "cell"``); both are followed. MATLAB objects (classdef
``MCOS`` objects such as a Simulink ``Dataset``, ``timeseries``, ``timetable`` or ``string``) are
stored in an undocumented form no reader outside MATLAB decodes: naming one, or a file holding
one without the name asked for, gives an error saying how to save its signals as arrays instead.
"""

from __future__ import annotations

import re
import warnings
from pathlib import Path
from typing import Mapping

import numpy as np

from ..errors import RecordError
from .mapping import ChannelSource

__all__ = ["Store", "CsvStore", "MatStore", "H5Store", "open_store", "read_vector", "object_advice", "file_head"]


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

    def objects(self) -> dict[str, str]:
        """The top-level variables that are MATLAB objects no reader here decodes, with their class."""
        return {}

    def close(self) -> None:
        """Release the file."""


#: MATLAB classes of plain data (anything else in a v7.3 file's ``MATLAB_class`` is an object).
_PLAIN_CLASSES = frozenset({"double", "single", "logical", "char", "struct", "cell", "int8", "uint8", "int16",
                            "uint16", "int32", "uint32", "int64", "uint64", "canonical empty", "function_handle"})

_INDEXED = re.compile(r"^(?P<field>[^(){}]+)(?:(?P<open>[({])\s*(?P<index>[^(){}]*?)\s*(?P<close>[)}]))?$")


def _parts(path: Path, name: str) -> list[tuple[str, str | None, int]]:
    """``"yout.signals(2).values"`` -> ``[("yout", None, 0), ("signals", "(", 2), ("values", None, 0)]``."""
    out = []
    for part in name.split("."):
        m = _INDEXED.match(part.strip())
        if m is None or (m["open"] and {"(": ")", "{": "}"}[m["open"]] != m["close"]):
            raise RecordError(f"{path}: {name!r}: cannot read {part!r}; expected a field name, optionally with a "
                              f"1-based index as in MATLAB: signals(2) or cells{{1}}")
        if not m["open"]:
            out.append((m["field"].strip(), None, 0))
            continue
        text = m["index"]
        if not text.isdigit():
            raise RecordError(f"{path}: {name!r}: index {text!r} in {part!r}: expected one linear index, an integer "
                              f">= 1 counted as MATLAB counts (down the columns)")
        if int(text) < 1:
            raise RecordError(f"{path}: {name!r}: index {text} in {part!r}: MATLAB indexes from 1; expected "
                              f"{m['field']}{m['open']}1{m['close']} for the first element")
        out.append((m["field"].strip(), m["open"], int(text)))
    return out


def _dotted(parts: list[tuple[str, str | None, int]]) -> str:
    """The MATLAB name of the first parts: ``yout.signals(2)``."""
    close = {"(": ")", "{": "}"}
    return ".".join(f"{f}{o}{k}{close[o]}" if o else f for f, o, k in parts)


def _suggest(parts: list[tuple[str, str | None, int]], n: int) -> str:
    """The name with a MATLAB index on the struct array ``parts[n - 1]``: ``a.s(1).x``; a 0-based
    number written as a field (``a.s.0.x``) becomes its 1-based index (``a.s(1).x``)."""
    field = parts[n][0]
    head = _dotted(parts[:n])
    if field.isdigit():
        rest = _dotted(parts[n + 1:])
        return f"{head}({int(field) + 1})" + (f".{rest}" if rest else "")
    return f"{head}(1).{_dotted(parts[n:])}"


def object_advice(name: str, matlab_class: str) -> str:
    """``name`` is a MATLAB object of class ``matlab_class``, and how to save its signals as arrays (one line,
    without the file: callers put it first).

    Parameters
    ----------
    name : str
        The variable (or field) holding the object.
    matlab_class : str
        Its MATLAB class, ``""`` if not known.

    Returns
    -------
    str
    """
    cls = matlab_class
    what = f"a MATLAB object (class {cls})" if cls else "a MATLAB object"
    if "Dataset" in cls or "SimulationOutput" in cls:
        how = (f"in MATLAB, take the signals out of it as arrays and save those, e.g. "
               f"v = {name}.getElement(1).Values; rec.time = v.Time; rec.gap = v.Data; save('rec.mat', 'rec') "
               f"(or tt = extractTimetable({name}); rec = table2struct(timetable2table(tt), 'ToScalar', true)), "
               f"or log in the 'Structure with time' format")
    elif "timeseries" in cls:
        how = f"in MATLAB, save rec.time = {name}.Time; rec.values = {name}.Data instead"
    elif "timetable" in cls or cls == "table":
        how = f"in MATLAB, save rec = table2struct(timetable2table({name}), 'ToScalar', true) instead"
    elif cls == "string":
        how = f"in MATLAB, save char({name}) instead"
    else:
        how = f"in MATLAB, save its numbers as plain arrays or a struct (struct({name})) instead"
    return (f"{name!r} is {what}, stored in a form only MATLAB can decode (scipy and h5py cannot "
            f"read it); {how}")


_COMPLEX = "complex values; a record holds real numbers (save the real part, or the magnitude, in MATLAB)"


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
                                  header=0 if header else None, skipinitialspace=True, index_col=False)
        except FileNotFoundError:
            raise RecordError(f"{path}: no such file") from None
        except (OSError, ValueError, UnicodeDecodeError) as exc:
            raise RecordError(f"{path}: cannot read as CSV ({str(exc).splitlines()[0]})") from None
        self.df.columns = [str(c).strip() for c in self.df.columns]
        # a trailing separator on every line, the header's too, leaves one empty unnamed column
        empty = [c for c in self.df.columns[-1:] if (c.startswith("Unnamed: ") or not header)
                 and self.df[c].isna().all() and self.df.shape[1] > 1]
        if empty:
            self.df = self.df.drop(columns=empty)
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


def _is_structs(node) -> bool:
    """True for a v5 struct array as scipy gives it: a list of dicts, or (2-D) an object array of mat_struct."""
    from scipy.io.matlab import mat_struct

    if isinstance(node, list):
        return True
    return (isinstance(node, np.ndarray) and node.dtype == object and node.size > 0
            and all(isinstance(e, mat_struct) for e in node.flat))


def _plain(node):
    """A scipy mat_struct (left unconverted inside a 2-D struct array) as a dict of its fields."""
    from scipy.io.matlab import mat_struct

    if isinstance(node, mat_struct):
        return {f: getattr(node, f) for f in node._fieldnames}
    return node


def _column_major(node) -> list:
    """The elements of a struct or cell array (scipy's list, nested lists or object array) in
    MATLAB's linear order, down the columns."""
    if isinstance(node, dict):
        return [node]
    if isinstance(node, np.ndarray):
        return list(node.ravel(order="F")) if node.ndim else [node[()]]
    if node and all(isinstance(row, list) for row in node):       # a 2-D struct array: a list of rows
        return [row[j] for j in range(len(node[0])) for row in node]
    return list(node)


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
        from scipy.io.matlab import MatlabOpaque

        try:
            with warnings.catch_warnings():       # scipy names every object variable "None" and warns on the second
                warnings.simplefilter("ignore")
                data = scipy.io.loadmat(path, simplify_cells=True)
        except FileNotFoundError:
            raise RecordError(f"{path}: no such file") from None
        except Exception as exc:  # scipy raises MatReadError, ValueError, TypeError ... on a bad file
            raise RecordError(f"{path}: cannot read as a MATLAB .mat file ({str(exc).splitlines()[0] or type(exc).__name__})") from None
        self.data, self._objects = {}, {}
        for k, v in data.items():
            if k.startswith("__"):
                continue
            if isinstance(v, MatlabOpaque):
                # scipy reads a top-level object without its name (the key "None"): the name is its field s0
                name, cls = (_opaque_text(v, "s0") or k), _opaque_text(v, "s2")
                self._objects[name] = cls
                self.data[name] = v
            else:
                self.data[k] = v

    def names(self) -> list[str]:
        return list(self.data)

    def objects(self) -> dict[str, str]:
        return dict(self._objects)

    def get(self, name):
        from scipy.io.matlab import MatlabOpaque

        if isinstance(name, int):
            return None
        parts = _parts(self.path, name)
        node = self.data
        for n, (field, brace, k) in enumerate(parts):
            here = _dotted(parts[:n])
            if _is_structs(node):
                raise RecordError(f"{self.path}: {here!r} is a struct array of {len(_column_major(node))} elements; "
                                  f"index it as MATLAB does: {_suggest(parts, n)}")
            if not isinstance(node, dict) or field not in node:
                return None
            node = _plain(node[field])
            if isinstance(node, MatlabOpaque):
                raise RecordError(f"{self.path}: " + object_advice(_dotted(parts[:n + 1]), self._objects.get(field, "")
                                                if n == 0 else _opaque_text(node, "s2")))
            if brace is not None:
                node = _plain(self._element(node, parts[:n + 1], brace, k))
        label = _dotted(parts)
        if isinstance(node, dict):
            raise RecordError(f"{self.path}: {label!r} is a struct (fields {', '.join(node)}), not an array")
        if _is_structs(node):
            raise RecordError(f"{self.path}: {label!r} is a struct array of {len(_column_major(node))} elements, not "
                              f"an array; index it as MATLAB does: {label}(1).field")
        if isinstance(node, np.ndarray) and node.dtype == object:
            raise RecordError(f"{self.path}: {label!r} is a cell array of {node.size} elements, not a numeric array; "
                              f"index it as MATLAB does: {label}{{1}}")
        if np.iscomplexobj(node):
            raise RecordError(f"{self.path}: {label!r}: {_COMPLEX}")
        try:
            return np.asarray(node, dtype=float)
        except (TypeError, ValueError):
            raise RecordError(f"{self.path}: {label!r}: expected a numeric array, got MATLAB {type(node).__name__}") from None

    def _element(self, node, parts, brace: str, k: int):
        """Element ``k`` (1-based) of a struct array (``brace = "("``) or a cell array (``"{"``)."""
        label = _dotted(parts)
        is_struct = isinstance(node, dict) or _is_structs(node)
        # scipy gives a cell array of structs as a list, like a struct array: either index reads it
        is_cell = isinstance(node, list) or (isinstance(node, np.ndarray) and node.dtype == object and not is_struct)
        if brace == "(" and not is_struct:
            raise RecordError(f"{self.path}: {label!r}: {parts[-1][0]!r} is not a struct array"
                              + ("; index a cell array with braces: {k}" if is_cell else
                                 "; index into an array with matrix = ... and index = k"))
        if brace == "{" and not is_cell:
            raise RecordError(f"{self.path}: {label!r}: {parts[-1][0]!r} is not a cell array"
                              + ("; index a struct array with parentheses: (k)" if is_struct else ""))
        items = _column_major(node)
        if k > len(items):
            raise RecordError(f"{self.path}: {label!r}: {parts[-1][0]!r} has {len(items)} element(s); expected an "
                              f"index from 1 to {len(items)}")
        return items[k - 1]


def _opaque_text(obj, field: str) -> str:
    """A text field of scipy's MatlabOpaque (``s0`` the variable's name, ``s2`` its class)."""
    try:
        v = obj[field][0] if getattr(obj, "ndim", 0) else obj[field]
    except (IndexError, KeyError, ValueError):
        return ""
    return v.decode("latin-1") if isinstance(v, bytes) else str(v)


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

    def objects(self) -> dict[str, str]:
        if not self.matlab:
            return {}
        return {k: _h5_class(self.f[k]) for k in self.names() if self._is_object(self.f[k])}

    @staticmethod
    def _is_object(node) -> bool:
        """True for a MATLAB object in a v7.3 file: a class that is not plain data, or an object to decode."""
        cls = _h5_class(node)
        return "MATLAB_object_decode" in node.attrs or bool(cls and cls not in _PLAIN_CLASSES)

    def get(self, name):
        import h5py

        if isinstance(name, int):
            return None
        parts = _parts(self.path, name) if self.matlab else [(p, None, 0) for p in name.split(".")]
        node, pending = self.f, None          # pending: the 1-based element of the struct array ``node``
        for n, (field, brace, k) in enumerate(parts):
            here = _dotted(parts[:n])
            if not isinstance(node, h5py.Group):
                return None
            array = self.matlab and node is not self.f and _is_struct_array(node)
            if array and pending is None:
                count = next(node[k].size for k in node.keys() if not k.startswith("#"))
                raise RecordError(f"{self.path}: {here!r} is a struct array of {count} elements; index it as "
                                  f"MATLAB does: {_suggest(parts, n)}")
            if field.startswith("#") or field not in node:
                return None
            child = node[field]
            if array:
                child = self._deref(child, pending, parts[:n])
            elif pending is not None and pending != 1:
                raise RecordError(f"{self.path}: {_dotted(parts[:n])!r}: {parts[n - 1][0]!r} has 1 element; expected "
                                  f"an index of 1")
            pending = None
            if self.matlab and self._is_object(child):
                raise RecordError(f"{self.path}: " + object_advice(_dotted(parts[:n + 1]), _h5_class(child)))
            if brace == "(":
                if isinstance(child, h5py.Group) and _h5_class(child) in ("struct", ""):
                    pending = k
                else:
                    raise RecordError(f"{self.path}: {_dotted(parts[:n + 1])!r}: {field!r} is not a struct array"
                                      + ("; index a cell array with braces: {k}" if _h5_class(child) == "cell" else
                                         "; index into an array with matrix = ... and index = k"))
            elif brace == "{":
                if not (isinstance(child, h5py.Dataset) and child.dtype == h5py.ref_dtype):
                    raise RecordError(f"{self.path}: {_dotted(parts[:n + 1])!r}: {field!r} is not a cell array")
                child = self._deref(child, k, parts[:n + 1])
            node = child
        label = _dotted(parts) if self.matlab else name
        if pending is not None and pending != 1 and not _is_struct_array(node):
            raise RecordError(f"{self.path}: {label!r}: {parts[-1][0]!r} has 1 element; expected an index of 1")
        if isinstance(node, h5py.Group):
            fields = [k for k in node.keys() if not k.startswith("#")]
            raise RecordError(f"{self.path}: {label!r} is a {'struct' if self.matlab else 'group'} "
                              f"(fields {', '.join(fields)}), not an array")
        if self.matlab and node.attrs.get("MATLAB_empty", 0):
            return np.zeros(0)
        if node.dtype == h5py.ref_dtype:
            what = "a cell array" if _h5_class(node) == "cell" else "an array of references"
            raise RecordError(f"{self.path}: {label!r} is {what} of {node.size} elements, not a numeric array; "
                              f"index it as MATLAB does: {label}{{1}}")
        if node.dtype.kind == "c" or (node.dtype.names is not None and set(node.dtype.names) == {"real", "imag"}):
            raise RecordError(f"{self.path}: {label!r}: {_COMPLEX}")
        if node.dtype.kind not in "biuf":
            raise RecordError(f"{self.path}: {label!r}: expected a numeric array, got {node.dtype}")
        a = np.asarray(node[()], dtype=float)
        # MATLAB writes column-major arrays as they lie in memory: an N x k matrix is a k x N dataset
        return a.T if self.matlab else a

    def _deref(self, refs, k: int, parts):
        """Element ``k`` (1-based, MATLAB's linear order) of a dataset of object references."""
        import h5py

        label = _dotted(parts)
        if refs.dtype != h5py.ref_dtype:
            raise RecordError(f"{self.path}: {label!r}: expected a dataset of MATLAB references, got {refs.dtype}")
        # the dataset's shape is MATLAB's reversed, so its C order is MATLAB's column-major linear order
        flat = np.asarray(refs[()]).ravel()
        if k > flat.size:
            raise RecordError(f"{self.path}: {label!r} has {flat.size} element(s); expected an index from 1 to "
                              f"{flat.size}")
        try:
            return self.f[flat[k - 1]]
        except (ValueError, KeyError, OSError):
            raise RecordError(f"{self.path}: {label!r}: element {k} is a broken reference") from None

    def close(self) -> None:
        self.f.close()


def _h5_class(node) -> str:
    """The ``MATLAB_class`` attribute of a v7.3 node as text (``""`` if none)."""
    v = node.attrs.get("MATLAB_class", b"")
    return v.decode("latin-1") if isinstance(v, bytes) else str(v)


def _is_struct_array(group) -> bool:
    """True for a v7.3 struct array (not a scalar struct): a group whose fields are all datasets of
    references with no MATLAB class of their own, one reference per element."""
    import h5py

    if _h5_class(group) != "struct":
        return False
    fields = [group[k] for k in group.keys() if not k.startswith("#")]
    return bool(fields) and all(isinstance(c, h5py.Dataset) and c.dtype == h5py.ref_dtype
                                and "MATLAB_class" not in c.attrs for c in fields)


def file_head(path: Path) -> bytes:
    """The first 128 bytes of a record file (its kind: HDF5, MATLAB, text).

    Parameters
    ----------
    path : Path

    Returns
    -------
    bytes

    Raises
    ------
    RecordError
        The file does not exist or cannot be read.
    """
    try:
        with open(path, "rb") as fh:
            return fh.read(128)
    except FileNotFoundError:
        raise RecordError(f"{path}: no such file") from None
    except OSError as exc:
        raise RecordError(f"{path}: cannot read ({exc.strerror or exc})") from None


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
    from ..io.paths import regular_file

    regular_file(path, "", "record file", error=RecordError)       # a FIFO or a device: never opened
    first = file_head(path)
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
    if src.rate is not None:          # a time vector from the rate, as long as the first channel
        n = read_vector(store, src.count_from, where_map).size
        return src.start + np.arange(n) / src.rate
    name = src.matrix if src.matrix is not None else src.column
    try:
        a = store.get(name)
    except RecordError as exc:          # name the mapping's key after the file
        text = str(exc)
        raise RecordError(text.replace(f"{path}: ", f"{path}: {key}: ", 1) if text.startswith(f"{path}: ")
                          else text) from None
    if a is None:
        shown = ", ".join(map(str, store.names()[:20])) + (", ..." if len(store.names()) > 20 else "")
        thing = "column" if store.kind == "CSV" else "variable"
        objects = store.objects()
        if objects:         # the signals are inside a MATLAB object: say so, not just "no variable"
            obj, cls = next(iter(objects.items()))
            plain = [n for n in store.names() if n not in objects]
            has = f" (it has: {', '.join(map(str, plain[:20]))} and" if plain else " (it has only"
            raise RecordError(f"{path}: {key}: no {thing} {name!r}{has} {len(objects)} MATLAB object(s)); "
                              + object_advice(obj, cls))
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
