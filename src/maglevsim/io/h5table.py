"""Tables in HDF5 as netCDF-4 lays them out: the one writer of a run's and a campaign's tables.

A table is one HDF5 group (or a file's root) holding one 1-D dataset per column, their order in
the group's attribute ``columns``. Written so that netCDF-4 readers (``xarray.open_dataset``
with ``engine="h5netcdf"`` or ``"netcdf4"``, ``ncdump``) see named dimensions and units:

- the time column ``t`` is a dimension scale (``t.make_scale``) attached to every other column,
  so that it is the table's coordinate; it carries the CF attributes ``units = "s"``,
  ``standard_name = "time"``, ``long_name = "time"`` and ``axis = "T"``;
- a table without ``t`` (the joints) gets a dimension without a coordinate, as netCDF-4 writes
  one: an empty dataset named after the dimension, a dimension scale whose ``NAME`` says "This
  is a netCDF dimension but not a netCDF variable" (it is not listed in ``columns``);
- every column with a unit has the attribute ``units`` (the CF name; files written before had
  ``unit``, which :func:`column_units` still reads);
- strings (text columns, attributes) are variable-length UTF-8, so that h5py reads them as ``str``;
- numeric columns are contiguous, or on request (a campaign's tables) chunked and compressed by
  HDF5's shuffle and deflate filters (:func:`compressed`), which every HDF5 reader applies; a
  column can also arrive compressed already (:func:`encode_column`, in another process), and its
  chunks are then stored as they are (``write_direct_chunk``), under the same filters.

:func:`encode_column` deflates with ISA-L (the ``isal`` package: about eight times the speed of
zlib's level 1 on a campaign's columns, for 5 % more bytes) where it is installed, else with
zlib; either writes the zlib stream that HDF5's deflate filter inflates.
"""

from __future__ import annotations

import zlib
from dataclasses import dataclass
from typing import Mapping, Sequence

import h5py
import numpy as np

try:
    from isal import isal_zlib as _deflate
except ImportError:                      # the declared dependency missing: zlib's own, slower
    _deflate = zlib

__all__ = ["write_columns", "column_units", "read_column", "time_attributes", "reattach_scales", "compressed",
           "EncodedColumn", "encode_column", "chunk_length", "write_attribute", "TIME", "STRING", "CHUNK", "LEVEL"]

#: The name of the time column, the tables' coordinate.
TIME = "t"
#: The one string type of the files: variable-length UTF-8 (read by h5py as ``str``).
STRING = h5py.string_dtype("utf-8")

_TIME_ATTRS = {"standard_name": "time", "long_name": "time", "axis": "T"}
#: netCDF-4's mark of a dimension that has no coordinate variable (then the length, width 10).
_DIMENSION_ONLY = "This is a netCDF dimension but not a netCDF variable."


def time_attributes() -> dict[str, str]:
    """The attributes of the time coordinate: ``units``, and CF's ``standard_name``, ``long_name``, ``axis``."""
    return {"units": "s", **_TIME_ATTRS}


#: The longest chunk of a compressed column [samples]: 64 k samples (256 kB of float32).
CHUNK = 1 << 16
#: The deflate level of a compressed column (HDF5's filter; :func:`encode_column`'s deflate).
LEVEL = 1


def chunk_length(n: int) -> int:
    """Samples per chunk of a compressed column of ``n`` samples: equal chunks of at most :data:`CHUNK`.

    ``ceil(n / k)`` with ``k = ceil(n / CHUNK)`` chunks, so that the last chunk's filling (HDF5
    fills it up to a whole chunk) is less than one sample per chunk.

    Parameters
    ----------
    n : int
        Samples of the column.

    Returns
    -------
    int, >= 1
    """
    n = max(1, int(n))
    k = -(-n // CHUNK)
    return -(-n // k)


def compressed(n: int, level: int = LEVEL) -> dict:
    """The ``create_dataset`` options of a compressed column of ``n`` samples.

    HDF5's own filters, which h5py, netCDF-4 (xarray's ``h5netcdf`` and ``netcdf4`` engines) and
    MATLAB's ``h5read`` apply without a plug-in: the byte shuffle, then deflate (gzip) at
    ``level``, in chunks of :func:`chunk_length` samples (the whole column when it has at most
    :data:`CHUNK`). Lossless.

    Parameters
    ----------
    n : int
        Samples of the column, >= 1.
    level : int
        Deflate level, 1..9.

    Returns
    -------
    dict
    """
    return {"chunks": (chunk_length(n),), "compression": "gzip", "compression_opts": level, "shuffle": True}


@dataclass(frozen=True, eq=False)
class EncodedColumn:
    """A numeric column compressed as :func:`compressed`'s filters store it, chunk by chunk.

    Made by :func:`encode_column` (in a worker process); :func:`write_columns` stores its chunks
    as they are, and HDF5 reads them through its own shuffle and deflate filters.

    Parameters
    ----------
    dtype : str
        The column's dtype (``numpy.dtype.str``, e.g. ``"<f4"``).
    size : int
        Samples of the column, >= 1.
    chunks : tuple of bytes (or of memoryview, read from a spool file)
        Chunk ``k`` (samples ``k * chunk`` on, the last one padded with zeros to a whole chunk),
        byte-shuffled then deflated (zlib stream).
    level : int
        The deflate level it was compressed at.
    """

    dtype: str
    size: int
    chunks: tuple[bytes, ...]
    level: int = LEVEL

    @property
    def chunk(self) -> int:
        """Samples per chunk (:func:`compressed`'s)."""
        return compressed(self.size)["chunks"][0]

    @property
    def nbytes(self) -> int:
        """Bytes of the compressed chunks (what the file stores of the column's data)."""
        return sum(len(c) for c in self.chunks)

    def decode(self) -> np.ndarray:
        """The column's values: ndarray, shape (size,), of :attr:`dtype`."""
        dtype = np.dtype(self.dtype)
        parts = []
        for data in self.chunks:
            raw = np.frombuffer(zlib.decompress(data), dtype=np.uint8)
            parts.append(raw.reshape(dtype.itemsize, -1).T.copy().view(dtype).ravel())
        return np.concatenate(parts)[:self.size]


def encode_column(data: np.ndarray, level: int = LEVEL) -> EncodedColumn:
    """Compress a numeric column as HDF5's shuffle and deflate filters of :func:`compressed` do.

    HDF5 filters each whole chunk, the last one filled up with the dataset's fill value (zero);
    its shuffle filter writes byte 0 of every element, then byte 1, and so on; its deflate
    filter inflates a zlib stream, written here by ISA-L at ``min(level, 3)`` (its levels are 0
    to 3) where the ``isal`` package is installed, else by zlib's ``compress2`` at the level.
    Done here, the compression can run in the process that made the column, and the file's one
    writer stores the chunks as they are (:func:`write_columns`).

    Parameters
    ----------
    data : ndarray, shape (n,)
        Numeric (not text), ``n >= 1``.
    level : int
        Deflate level, 1..9.

    Returns
    -------
    EncodedColumn
    """
    data = np.ascontiguousarray(data)
    if data.ndim != 1 or data.size == 0 or data.dtype.kind not in "biuf":
        raise ValueError(f"encode_column: a 1-D numeric column of at least one sample, got {data.dtype} {data.shape}")
    n = data.size
    chunk = compressed(n)["chunks"][0]
    size = data.dtype.itemsize
    out = []
    for start in range(0, n, chunk):
        part = data[start:start + chunk]
        if part.size < chunk:
            part = np.concatenate([part, np.zeros(chunk - part.size, dtype=data.dtype)])
        shuffled = part.view(np.uint8).reshape(chunk, size).T.tobytes() if size > 1 else part.tobytes()
        out.append(_deflate.compress(shuffled, min(level, 3) if _deflate is not zlib else level))
    return EncodedColumn(data.dtype.str, n, tuple(out), level)


def _dataset(group, name: str, data, compress: bool = False) -> h5py.Dataset:
    if isinstance(data, EncodedColumn):
        return _encoded_dataset(group, name, data)
    data = np.asarray(data)
    if data.dtype.kind == "S":
        data = np.char.decode(data, "utf-8")
    if data.dtype.kind in "UO":
        return group.create_dataset(name, data=data.astype(str).astype(object), dtype=STRING)
    options = compressed(data.size) if compress and data.size > 0 else {}
    return group.create_dataset(name, data=np.ascontiguousarray(data), **options)


def _encoded_dataset(group, name: str, column: EncodedColumn) -> h5py.Dataset:
    """A dataset of :func:`compressed`'s layout and filters, its chunks written as they came."""
    return h5py.Dataset(_encoded_id(group, name, column))


# -- HDF5's own calls, for the many small objects of a table ----------------------------------------------
# A campaign's commit creates a few dozen datasets and attributes; h5py's high-level calls spend most
# of their time in Python (each dataset's property list and datatype built anew, the value's dtype
# guessed). The calls below make the same HDF5 calls with the same property lists, datatypes and
# dataspaces as ``group.create_dataset(name, shape=(n,), dtype=..., **compressed(n, level))`` and
# ``obj.attrs[name] = value``, made once and kept.
_DCPL: dict = {}
_TYPES: dict = {}


def _dcpl(chunk: int, level: int):
    """The dataset creation property list of :func:`compressed`'s chunks and filters (as h5py fills it)."""
    plist = _DCPL.get((chunk, level))
    if plist is None:
        plist = h5py.h5p.create(h5py.h5p.DATASET_CREATE)
        plist.set_chunk((chunk,))
        plist.set_shuffle()
        plist.set_deflate(level)
        plist.set_obj_track_times(False)
        _DCPL[(chunk, level)] = plist
    return plist


def _types(dtype: np.dtype):
    """h5py's datatypes of ``dtype``: the file's (logical) and the memory's."""
    key = (dtype, h5py.check_string_dtype(dtype) is not None)        # a string's dtype equals an object's
    pair = _TYPES.get(key)
    if pair is None:
        pair = _TYPES[key] = (h5py.h5t.py_create(dtype, logical=True), h5py.h5t.py_create(dtype))
    return pair


def _name(name: str) -> bytes | None:
    """``name`` as h5py passes it to HDF5 (ASCII), or None for a name h5py would encode otherwise."""
    return name.encode("ascii") if name.isascii() else None


def _encoded_id(group, name: str, column: EncodedColumn):
    """The low-level dataset of :func:`_encoded_dataset`."""
    key = _name(name)
    if key is None:
        return group.create_dataset(name, shape=(column.size,), dtype=np.dtype(column.dtype),
                                    **compressed(column.size, column.level)).id
    chunk = column.chunk
    dsid = h5py.h5d.create(group.id, key, _types(np.dtype(column.dtype))[0],
                           h5py.h5s.create_simple((column.size,), None), dcpl=_dcpl(chunk, column.level))
    for k, data in enumerate(column.chunks):
        dsid.write_direct_chunk((k * chunk,), data)
    return dsid


def write_attribute(oid, name: str, value) -> None:
    """A new attribute, as ``obj.attrs[name] = value`` writes it, of the object whose low-level id is ``oid``.

    Parameters
    ----------
    oid : h5py.h5g.GroupID or h5py.h5d.DatasetID
        The object's id (``obj.id``).
    name : str
    value : str, list of str, numpy.float64 or numpy.int64
        A ``str`` as a variable-length UTF-8 string; a list of them as a 1-D array of such
        strings (``obj.attrs.create(name, value, dtype=STRING)``); a number as its scalar.
    """
    key = _name(name)
    if isinstance(value, str):
        data = np.array(value, dtype=STRING)
    elif isinstance(value, (list, tuple)):
        data = np.asarray(list(value), dtype=STRING)
    elif isinstance(value, (np.float64, np.int64)):
        data = np.asarray(value)
    else:
        data = None
    if key is None or data is None or h5py.h5a.exists(oid, key):
        obj = h5py.Dataset(oid) if isinstance(oid, h5py.h5d.DatasetID) else h5py.Group(oid)
        if isinstance(value, (list, tuple)):
            obj.attrs.create(name, value, dtype=STRING)
        else:
            obj.attrs[name] = value
        return
    file_type, memory_type = _types(data.dtype)
    attr = h5py.h5a.create(oid, key, file_type, h5py.h5s.create_simple(data.shape))
    try:
        attr.write(data, mtype=memory_type)
    finally:
        attr.close()


def write_columns(group, names: Sequence[str], columns: Sequence[np.ndarray], units: Mapping[str, str] | Sequence[str],
                  *, dimension: str = "row", compress: bool = False) -> None:
    """Write a table into ``group``: one dataset per column, ``t`` as their coordinate, ``units``.

    Parameters
    ----------
    group : h5py.Group or h5py.File
        Where the columns go (it must not hold datasets of the same names); created with
        ``track_order=True``, netCDF-4 readers list the columns in their order.
    names : sequence of str
        Column names, in order; written to the attribute ``columns``.
    columns : sequence of ndarray, each shape (n_rows,), or EncodedColumn
        The columns, in the order of ``names``; numbers as they are, text as UTF-8 strings; an
        :class:`EncodedColumn` stored compressed as it is (whatever ``compress`` says).
    units : mapping str -> str, or sequence of str
        Each column's unit (by name, or in the order of ``names``); ``""`` or absent: no ``units``.
    dimension : str
        The dimension's name when the table has no ``t`` column.
    compress : bool
        Numeric columns chunked and compressed (:func:`compressed`); each keeps its dtype.
    """
    names = list(names)
    if not isinstance(units, Mapping):
        units = dict(zip(names, units))
    write_attribute(group.id, "columns", names)
    if TIME in names:
        scale = _column_id(group, TIME, columns[names.index(TIME)], compress)
        h5py.h5ds.set_scale(scale, TIME.encode())
        for key, value in time_attributes().items():
            write_attribute(scale, key, value)
    else:
        first = columns[0] if len(columns) else ()
        n = first.size if isinstance(first, EncodedColumn) else len(first)
        scale = group.create_dataset(dimension, shape=(n,), dtype="f4").id
        h5py.h5ds.set_scale(scale, f"{_DIMENSION_ONLY}{n:10d}".encode())
    for name, data in zip(names, columns):
        ds = scale if name == TIME else _column_id(group, name, data, compress)
        if name != TIME:
            h5py.h5ds.attach_scale(ds, scale, 0)
        if units.get(name):
            write_attribute(ds, "units", units[name])


def _column_id(group, name: str, data, compress: bool):
    """The low-level dataset of a column (:func:`_dataset`)."""
    return _encoded_id(group, name, data) if isinstance(data, EncodedColumn) else _dataset(group, name, data,
                                                                                         compress).id


def column_units(group) -> dict[str, str]:
    """The unit of each column of a table group (``units``, or the older ``unit``; ``""`` if none).

    Parameters
    ----------
    group : h5py.Group or h5py.File
        A table written by :func:`write_columns` (or by a maglevsim before it: attribute ``unit``).

    Returns
    -------
    dict of str to str
        Column name to unit, in the order of the attribute ``columns``.
    """
    out = {}
    for name in _names(group):
        attrs = group[name].attrs
        value = attrs.get("units", attrs.get("unit", ""))
        out[name] = value.decode("utf-8") if isinstance(value, bytes) else str(value)
    return out


def read_column(ds: h5py.Dataset) -> np.ndarray:
    """A column's values; text (variable- or fixed-length) as a ``str`` array.

    Parameters
    ----------
    ds : h5py.Dataset
        A 1-D column.

    Returns
    -------
    ndarray, shape (n_rows,)
    """
    if h5py.check_string_dtype(ds.dtype) is not None:
        return ds.asstr()[()].astype(str)
    return ds[()]


def reattach_scales(group) -> None:
    """Attach again the dimension scales of every table under ``group`` (a copy made by ``Group.copy``).

    HDF5's object copy (``H5Ocopy``) copies the attributes that link a dimension scale and its
    columns (``DIMENSION_LIST``, ``REFERENCE_LIST``) with the object references of the source
    file, even with ``expand_refs``: in the copy they point at nothing. They are written anew here,
    in the order of the tables' ``columns``, as :func:`write_columns` wrote them.

    Parameters
    ----------
    group : h5py.Group
        The copy; every group under it (itself included) with a ``columns`` attribute is a table.
    """
    tables = [group] if "columns" in group.attrs else []
    group.visititems(lambda name, obj: tables.append(obj) if isinstance(obj, h5py.Group) and "columns" in obj.attrs
                     else None)
    for table in tables:
        scales = [table[k] for k in table if isinstance(table[k], h5py.Dataset) and table[k].is_scale]
        if not scales:
            continue
        scale = scales[0]
        if "REFERENCE_LIST" in scale.attrs:
            del scale.attrs["REFERENCE_LIST"]
        for name in _names(table):
            ds = table[name]
            if ds.id == scale.id:
                continue
            if "DIMENSION_LIST" in ds.attrs:
                del ds.attrs["DIMENSION_LIST"]
            ds.dims[0].attach_scale(scale)


def _names(group) -> list[str]:
    names = group.attrs["columns"]
    return [n.decode("utf-8") if isinstance(n, bytes) else str(n) for n in names]
