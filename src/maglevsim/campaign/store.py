"""The campaign dataset: one HDF5 file, written by one process, committed a scenario at a time.

Layout (every string a variable-length UTF-8 string, read by h5py as ``str``; every number a
numeric dataset or attribute; a netCDF-4 file, so that h5py, pandas, MATLAB's
``h5read``/``h5readatt`` and xarray read all of it)::

    /                          attributes: format = "maglevsim campaign", format_version = 3,
                               maglevsim_version, created (UTC, ISO 8601), seed, scenarios,
                               campaign_file, base_file, campaign_sha256, base_sha256,
                               vary (paths), vary_units, vary_distributions, seeds (derived seed
                               paths), clean (clean outputs stored), truth_rate ("simulation"
                               or "logging"), storage (how the columns are stored, one line)
    /campaign_toml, /base_toml scalar strings: the campaign file and the base scenario, as read
    /base_resolved_toml        scalar string: the base as used (its parameter file's keys inline)
    /scenarios/000042          attributes: index = 42, status = "pending" | "ok" | "failed"
        drawn                  attributes: each [vary] path -> its value (float64 in the unit of
                               /vary_units, or the chosen text), each derived seed path -> int64
        scenario               scalar string: the scenario as simulated (TOML, a valid scenario file)
        reason                 scalar string (failed only): why, one line
        measured/              t [s] at the logging rate, g1_meas..g4_meas [m], i1_meas..i4_meas [A],
                               a1_meas..a4_meas [m/s^2] (and speed_meas [m/s])
        truth/                 t [s], h1..h4 [m] (and hs1..hs4 when d_s != 0), x_front [m], speed [m/s],
                               at truth_rate (see below); attributes truth_model (the model
                               that simulated it), m, design_mass [kg]
        joints/                rail ("left" | "right" | "both"), x, height, length [m]
        clean/                 t and the clean outputs of ``clean`` (only if asked)

Each table group holds one 1-D dataset per column with an attribute ``units``, and the group
attribute ``columns`` lists them in order (the layout of ``maglevsim run --format h5``,
:mod:`maglevsim.io.h5table`): ``t`` is a dimension scale, the coordinate of its group's columns (the
joints have a dimension ``joint`` without coordinate), so that
``xarray.open_dataset(path, engine="h5netcdf", group="scenarios/000042/truth")`` gives a
Dataset on ``t`` with units.

Storage (the attribute ``storage`` says it in the file): every numeric column is chunked and
compressed by HDF5's byte shuffle and deflate filters (:func:`maglevsim.io.h5table.compressed`),
lossless and read by h5py, netCDF-4 and MATLAB without a plug-in. The workers compress the
columns (:func:`maglevsim.campaign.worker.encode_outcome`: ISA-L's deflate at level 1, the truth's
float32 heights at level 3) and a commit stores their chunks as they are (``write_direct_chunk``):
the compression runs on every worker, the writer only writes. The truth and clean outputs are
kept at the simulation's rate (``truth_rate = "simulation"``, the default), or at the logging rate
(``[campaign] truth_rate = "logging"``: every ``M``-th simulation sample, the simulation's rate being ``M`` times the logging rate; a scenario whose
rates are not in an integer ratio keeps its simulation's rate). A measured channel is float32 when float32's rounding, at most ``2^-24``
of its largest value, is under a thousandth of its noise RMS, and so are the truth's heights
against the gap sensors' noise RMS (:func:`maglevsim.campaign.worker.stored_tables`), float64
otherwise; times, positions, speeds and the clean outputs are float64. Each column's dtype is its
own; :func:`read_table` reads every number as float64.

Older formats are still read (scoring, :func:`~maglevsim.campaign.status.campaign_status`), not
finished: a run into one is refused. Format 2: the same layout,
every column float64 and contiguous, the truth at the simulation's rate. Format 1 (before
December 2026): fixed-length strings, attribute ``unit``, no dimension scales.

While a run writes the dataset, HDF5's lock keeps every other process out of it; the run keeps
a progress file beside it (``.NAME.progress.json``, replaced atomically at every commit and
removed at the end), which :func:`~maglevsim.campaign.status.campaign_status` reads (see
:mod:`~maglevsim.campaign.status`).

Commits, and why a kill cannot lose finished scenarios
------------------------------------------------------
HDF5 has no transactions, so the file is built so that no commit changes anything another
scenario depends on. The file is created whole and atomically (written beside, then renamed)
with every scenario's group already in ``/scenarios``, each marked ``status = "pending"``: the
index of the file never changes during a run. A commit writes the scenario's children inside
its own group, flushes, then overwrites its ``status`` attribute in place (the attribute's
fixed-size reference in the group's object header, and the short string it points to in the
file's global heap) and flushes again. A kill at any moment leaves every other group as it
was; the group being written is still ``pending``, and the next run clears and redoes it.
If the kill came during the commit's first flush, HDF5 may have written the group's index of
children (in place) but not yet the file's new end address, so that the index points past the
end of the file; such a group cannot be emptied. If it came during the second flush, the
status's reference and its string may be out of step, so that the status does not read as one
of ``pending``, ``ok``, ``failed``. The next run copies the dataset into a new file without such
groups (:func:`rebuild_store`, atomic: written beside, then renamed): they are redone.

Creating, opening, recovering
-----------------------------
A new dataset is written whole under a temporary name and linked into place with ``os.link``,
which fails if the name exists: of two runs started together on a new dataset exactly one
creates it, and it keeps the file open (HDF5's lock) from the first byte, so the other is told
that the dataset "is being written by another process". A dataset is opened read-only first,
and for writing only if a scenario is still to run: a finished dataset on a read-only disk is
reported complete. A truncated file (an interrupted copy, a full disk) is refused with its sizes;
:func:`recover_store` copies the scenarios it still holds whole into a new dataset, which the
same campaign then finishes.
"""

from __future__ import annotations

import datetime
import errno
import os
import re
import secrets
import shutil
from pathlib import Path

import h5py
import numpy as np
import tomli_w

from ..errors import CampaignError
from ..io.h5table import STRING, read_column, reattach_scales, write_attribute, write_columns
from ..io import atomic_write
from .status import ProgressFile
from .spec import Campaign
from .worker import Outcome

__all__ = ["FORMAT", "FORMAT_VERSION", "CampaignStore", "create_store", "rebuild_store", "recover_store",
           "open_dataset", "check_format", "write_error", "scenario_name", "read_table", "read_text", "text_attr",
           "READ_VERSIONS"]

FORMAT = "maglevsim campaign"
#: The format this maglevsim writes (3: netCDF-4 tables, ``units``, variable-length strings; compressed
#: columns, float32 measured channels where their noise allows, the truth at the simulation's or the logging rate).
FORMAT_VERSION = 3
#: The formats it reads (1: fixed-length strings and ``unit``, before December 2026; 2: every column
#: float64 and contiguous, the truth at the simulation's rate).
READ_VERSIONS = (1, 2, 3)
#: The attribute ``storage`` of the datasets written here.
STORAGE = ("numeric columns chunked, byte shuffle + deflate level 1, the truth's float32 heights level 3 (HDF5 built-in "
           "filters); measured channels "
           "float32 where 2^-24 of the channel's largest value is under 1e-3 of its noise RMS, truth heights where it "
           "is under 1e-3 of the gap noise RMS, else float64; times, positions, speeds and clean outputs float64")
_STATUS = ("pending", "ok", "failed")


def _version() -> str:
    from .. import __version__

    return __version__


def scenario_name(index: int, count: int) -> str:
    """``"000042"``: the group name of scenario ``index`` (at least 6 digits).

    Parameters
    ----------
    index : int
        The scenario's index, from 0.
    count : int
        Number of scenarios in the campaign; sets the width when it needs more than 6 digits.

    Returns
    -------
    str
    """
    return f"{index:0{max(6, len(str(count - 1)))}d}"


# -- strings -------------------------------------------------------------------------------------------
def text_attr(obj, name: str, text: str | list[str]) -> None:
    """Write a variable-length UTF-8 string attribute (or a 1-D array of them), read back as ``str``.

    Parameters
    ----------
    obj : h5py.Group or h5py.Dataset or h5py.File
        The object that gets the attribute.
    name : str
        The attribute's name.
    text : str or list of str
        One string, or a list written as a 1-D array.
    """
    obj.attrs.create(name, text if isinstance(text, str) else np.array(list(text), dtype=object), dtype=STRING)


def _text_dataset(group, name: str, text: str) -> None:
    group.create_dataset(name, data=text, dtype=STRING)


def read_text(value) -> str | list[str]:
    """A string attribute or dataset value as ``str`` (or a list of ``str``).

    Parameters
    ----------
    value : h5py.Dataset, bytes, str or ndarray
        An attribute's value or a string dataset (read whole); a 1-D array gives a list.

    Returns
    -------
    str or list of str
    """
    if isinstance(value, h5py.Dataset):
        value = value.asstr()[()] if h5py.check_string_dtype(value.dtype) is not None else value[()]
    if isinstance(value, np.ndarray) and value.ndim:
        return [read_text(v) for v in value]
    return value.decode("utf-8") if isinstance(value, bytes) else str(value)


def read_table(group) -> dict[str, np.ndarray]:
    """The columns of a table group, in order; string columns as ``str`` arrays.

    Parameters
    ----------
    group : h5py.Group
        A table group: one dataset per column, their order in its ``columns`` attribute (their
        units: :func:`maglevsim.io.h5table.column_units`).

    Returns
    -------
    dict of str to ndarray, shape (n_rows,)
        Numbers as float64 (a float32 column exactly, as it is stored) or as stored (integers).
    """
    out = {}
    for name in read_text(group.attrs["columns"]):
        column = read_column(group[name])
        out[name] = column.astype(np.float64) if column.dtype == np.float32 else column
    return out


# -- opening ------------------------------------------------------------------------------------------
def open_dataset(path: str | os.PathLike, mode: str = "r") -> h5py.File:
    """Open a campaign dataset, or fail with one line saying what is wrong with the file.

    Parameters
    ----------
    path : path
        The dataset.
    mode : {"r", "r+"}
        Read-only, or read and write.

    Returns
    -------
    h5py.File

    Raises
    ------
    CampaignError
        Missing; a folder, a FIFO or a device; being written by another process (HDF5's lock is held); truncated or not an HDF5
        file (with how to recover); not readable or writable (permissions, a read-only disk).
    """
    from ..io.paths import regular_file

    path = Path(path)
    doing = "reading" if mode == "r" else "writing"
    regular_file(path, "", "campaign dataset (HDF5)", error=CampaignError)     # a FIFO or a device: never opened
    try:
        return h5py.File(path, mode)
    except FileNotFoundError:
        raise CampaignError(f"{path}: no such campaign dataset") from None
    except BlockingIOError:
        raise CampaignError(f"{path} is being written by another process (a campaign running into it); wait for "
                            f"it to end, or write to another --out") from None
    except PermissionError:
        raise CampaignError(f"{path}: cannot open for {doing} (permission denied)") from None
    except OSError as exc:
        text = str(exc)
        if exc.errno == errno.EROFS or "Read-only file system" in text:
            raise CampaignError(f"{path}: cannot open for {doing} (on a read-only file system)") from None
        sizes = _truncated(text)
        if sizes is not None:
            raise CampaignError(f"{path}: truncated campaign dataset ({sizes[0]} of its {sizes[1]} bytes; an "
                                f"interrupted copy or a full disk?); copy the scenarios it still holds into a new "
                                f"dataset with maglevsim.campaign.recover_store({str(path)!r}, 'NEW.h5'), then run "
                                f"the campaign into NEW.h5 to redo the rest") from None
        if "signature not found" in text:
            empty = path.is_file() and path.stat().st_size == 0
            raise CampaignError(f"{path}: {'an empty file' if empty else 'not an HDF5 file (corrupt, or another kind of file)'}; "
                                f"expected a campaign dataset written by 'maglevsim campaign'") from None
        raise CampaignError(f"{path}: cannot open the campaign dataset for {doing} ({text})") from None


def _truncated(text: str) -> tuple[int, int] | None:
    """``(size, stored end)`` from HDF5's message on a truncated file, else ``None``."""
    m = re.search(r"truncated file: eof = (\d+).*stored_eof = (\d+)", text)
    return (int(m.group(1)), int(m.group(2))) if m else None


def check_format(f: h5py.File, path: str | os.PathLike, *, write: bool = False) -> None:
    """Refuse, with one line, a file that is not a campaign dataset of a format version read here.

    Parameters
    ----------
    f : h5py.File
        The open file.
    path : path
        Its name, in the message.
    write : bool
        The file is to be written (finished): only :data:`FORMAT_VERSION` will do; else any of
        :data:`READ_VERSIONS`.

    Raises
    ------
    CampaignError
    """
    a = f.attrs
    if read_text(a.get("format", b"")) != FORMAT or "scenarios" not in f or "scenarios" not in a:
        raise CampaignError(f"{path}: not a maglevsim campaign dataset (no format = {FORMAT!r} attribute); expected "
                            f"a dataset written by 'maglevsim campaign'")
    version = a.get("format_version")
    version = None if version is None else int(version)
    if version not in READ_VERSIONS:
        raise CampaignError(f"{path}: campaign dataset format {version}, this maglevsim reads formats "
                            f"{', '.join(map(str, READ_VERSIONS))} and writes format {FORMAT_VERSION}; use the "
                            f"maglevsim that wrote it, or start a new dataset")
    if write and version != FORMAT_VERSION:
        raise CampaignError(f"{path}: campaign dataset format {version} (written by an older maglevsim), this "
                            f"maglevsim reads it but finishes only format {FORMAT_VERSION}; finish it with the "
                            f"maglevsim that started it, or start a new dataset")


def write_error(path: str | os.PathLike, exc: OSError) -> CampaignError:
    """The one-line error of a failed write to a dataset or its spool: the file, why, what to do.

    Parameters
    ----------
    path : path
        The file or folder written.
    exc : OSError
        What the write raised (``ENOSPC``: the disk is full).

    Returns
    -------
    CampaignError
    """
    text = exc.strerror or str(exc)
    full = exc.errno == errno.ENOSPC or "No space left" in str(exc)
    what = "the disk is full: free space on it" if full else f"{text}: fix that"
    return CampaignError(f"{path}: cannot write ({what}); the finished scenarios are kept in the dataset: run the "
                         f"same command again to do the rest")


# -- creating ---------------------------------------------------------------------------------------
def _write_skeleton(f: h5py.File, campaign: Campaign) -> None:
    """The empty dataset of ``campaign``: its attributes, files, and every scenario pending."""
    f.attrs["format_version"] = np.int64(FORMAT_VERSION)
    text_attr(f, "format", FORMAT)
    text_attr(f, "maglevsim_version", _version())
    text_attr(f, "created", datetime.datetime.now(datetime.timezone.utc).isoformat(timespec="seconds"))
    f.attrs["seed"] = np.int64(campaign.seed)
    f.attrs["scenarios"] = np.int64(campaign.scenarios)
    text_attr(f, "campaign_file", campaign.path)
    text_attr(f, "base_file", campaign.base_path)
    text_attr(f, "campaign_sha256", campaign.campaign_sha256)
    text_attr(f, "base_sha256", campaign.base_sha256)
    text_attr(f, "vary", [v.path for v in campaign.vary])
    text_attr(f, "vary_units", [v.unit for v in campaign.vary])
    text_attr(f, "vary_distributions", [v.text for v in campaign.vary])
    text_attr(f, "seeds", list(campaign.seed_paths))
    text_attr(f, "clean", list(campaign.clean))
    text_attr(f, "truth_rate", campaign.truth_rate)
    text_attr(f, "storage", STORAGE)
    _text_dataset(f, "campaign_toml", campaign.text)
    _text_dataset(f, "base_toml", campaign.base_text)
    _text_dataset(f, "base_resolved_toml", tomli_w.dumps(campaign.base.to_dict()))
    scenarios = f.create_group("scenarios")
    for i in range(campaign.scenarios):
        g = scenarios.create_group(scenario_name(i, campaign.scenarios)).id
        write_attribute(g, "index", np.int64(i))
        write_attribute(g, "status", "pending")


def create_store(path: str | os.PathLike, campaign: Campaign) -> None:
    """Write the empty dataset of ``campaign`` (every scenario pending), atomically.

    Parameters
    ----------
    path : str or os.PathLike
        The HDF5 file to write (replaced if it exists).
    campaign : Campaign
    """
    atomic_write(path, lambda tmp: _write_skeleton_file(tmp, campaign))


def _write_skeleton_file(tmp: Path, campaign: Campaign) -> None:
    with h5py.File(tmp, "w") as f:
        _write_skeleton(f, campaign)


def _create_exclusive(path: Path, campaign: Campaign) -> h5py.File | None:
    """Create the dataset of ``campaign`` at ``path`` unless it exists; return it open for writing.

    Written whole under a temporary name, then linked to ``path`` (``os.link`` fails if ``path``
    exists, whoever made it in the meantime) while still open, so that HDF5's lock is held from
    the moment the name exists. ``None`` if another process created ``path`` first.
    """
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.name}.{os.getpid()}.{secrets.token_hex(4)}.tmp")
    f = None
    try:
        f = _bound_cache(h5py.File(tmp, "x", fs_strategy=FILE_SPACE))
        _write_skeleton(f, campaign)
        f.flush()
        try:
            os.link(tmp, path)
        except FileExistsError:
            f.close()
            return None
        except OSError as exc:
            if exc.errno not in (errno.EPERM, errno.EOPNOTSUPP, errno.ENOTSUP, errno.EMLINK):
                raise
            # no hard links here (some network or FAT file systems): claim the name, then rename over it
            try:
                os.close(os.open(path, os.O_CREAT | os.O_EXCL | os.O_WRONLY, 0o666))
            except FileExistsError:
                f.close()
                return None
            os.replace(tmp, path)
        return f
    except OSError as exc:
        if f is not None and f.id.valid:
            f.close()
        raise write_error(path, exc) from None
    except BaseException:
        if f is not None and f.id.valid:
            f.close()
        raise
    finally:
        tmp.unlink(missing_ok=True)


def rebuild_store(path: str | os.PathLike, pending: list[str]) -> None:
    """Copy a dataset into a new file, atomically, with the groups ``pending`` (names in
    ``/scenarios``) replaced by empty pending groups: how a group a kill left unreadable is
    dropped without reading it. Everything else is copied as it is (HDF5's object copy).

    Parameters
    ----------
    path : str or os.PathLike
        The dataset, replaced by the copy.
    pending : list of str
        Names of the groups under ``/scenarios`` to replace by empty pending ones.

    Raises
    ------
    CampaignError
        The copy cannot be written.
    """
    def write(tmp: Path) -> None:
        with h5py.File(path, "r") as src:
            _copy_store(src, tmp, set(pending))

    try:
        atomic_write(path, write)
    except OSError as exc:
        raise write_error(path, exc) from None


def _copy_store(src: h5py.File, tmp: Path, pending: set[str]) -> None:
    with h5py.File(tmp, "w") as dst:
        for key in src.attrs:
            dst.attrs.create(key, src.attrs[key], dtype=src.attrs.get_id(key).dtype)
        for key in src:
            if key != "scenarios":
                src.copy(src[key], dst, name=key)
        out = dst.create_group("scenarios")
        for name in src["scenarios"]:
            if name in pending:
                h = out.create_group(name)
                h.attrs["index"] = np.int64(int(name))
                h.attrs.create("status", "pending", dtype=STRING)
            else:
                src.copy(src["scenarios"][name], out, name=name)
                reattach_scales(out[name])        # HDF5's copy leaves their references pointing into src


def _status(group) -> str | None:
    """A scenario group's status, or None if it does not read as one of pending, ok, failed."""
    try:
        s = read_text(group.attrs["status"])
    except (KeyError, OSError, RuntimeError, ValueError, UnicodeDecodeError):
        return None
    return s if s in _STATUS else None


def _whole(obj, size: int) -> bool:
    """Whether every dataset under ``obj`` reads, with its data inside the file's first ``size`` bytes."""
    datasets = []
    obj.visititems(lambda name, o: datasets.append(o) if isinstance(o, h5py.Dataset) else None)
    for ds in datasets:
        offset = ds.id.get_offset()
        if offset is not None and offset + ds.id.get_storage_size() > size:
            return False
        ds[()]
        for key in ds.attrs:
            ds.attrs[key]
    for key in obj.attrs:
        obj.attrs[key]
    return True


def recover_store(damaged: str | os.PathLike, out: str | os.PathLike) -> tuple[int, int]:
    """Copy what a truncated (or partly overwritten) dataset still holds whole into a new dataset.

    The file is read as if its lost end were zeros; a finished scenario is kept only if every
    dataset and attribute of it reads and its data lies in the bytes that are there; the others
    become pending, for the same campaign to redo (``run_campaign(campaign, out)``).

    Parameters
    ----------
    damaged : path
        The damaged dataset (left as it is).
    out : path
        The new dataset (must not exist); written atomically.

    Returns
    -------
    kept, lost : int
        Finished scenarios copied, and finished ones that could not be (now pending).
    """
    damaged, out = Path(damaged), Path(out)
    if out.exists() or out.resolve() == damaged.resolve():
        raise CampaignError(f"{out}: exists; recover_store writes a new dataset (give a name that is not taken)")
    size = damaged.stat().st_size
    stored = size
    try:
        with h5py.File(damaged, "r"):             # does HDF5 open it at all?
            pass
    except OSError as exc:
        sizes = _truncated(str(exc))
        if sizes is None:
            raise CampaignError(f"{damaged}: cannot be read as an HDF5 file ({exc}); nothing to recover") from None
        stored = sizes[1]
    out.parent.mkdir(parents=True, exist_ok=True)
    padded = out.with_name(f".{out.name}.{secrets.token_hex(4)}.damaged")
    counts = [0, 0]

    def write(tmp: Path) -> None:
        shutil.copyfile(damaged, padded)
        os.truncate(padded, max(stored, size))            # the lost end read as zeros
        try:
            with h5py.File(padded, "r") as src:
                check_format(src, damaged)
                for key in src:
                    if key == "scenarios":
                        continue
                    obj = src[key]
                    if not (_whole(obj, size) if isinstance(obj, h5py.Group) else _whole_dataset(obj, size)):
                        raise CampaignError(f"{damaged}: its campaign and base scenario are lost ({key}); nothing to "
                                            f"recover, start the campaign again")
                lost = set()
                for name in src["scenarios"]:
                    try:
                        g = src["scenarios"][name]
                        status = read_text(g.attrs["status"])
                        keep = status in ("ok", "failed") and _whole(g, size)
                    except (KeyError, OSError, RuntimeError, ValueError):
                        status, keep = "unreadable", False
                    if not keep:
                        lost.add(name)
                        counts[1] += status != "pending"
                    else:
                        counts[0] += 1
                _copy_store(src, tmp, lost)
        finally:
            padded.unlink(missing_ok=True)

    try:
        atomic_write(out, write)
    except OSError as exc:
        raise write_error(out, exc) from None
    return counts[0], counts[1]


def _whole_dataset(ds, size: int) -> bool:
    offset = ds.id.get_offset()
    if offset is not None and offset + ds.id.get_storage_size() > size:
        return False
    ds[()]
    return True


# -- running --------------------------------------------------------------------------------------
#: Size of the HDF5 metadata cache of a dataset open for a run [bytes], fixed. HDF5's default grows
#: the cache with the objects read and written up to 32 MB (several hundred MB of resident memory for
#: a file of small objects), and every flush walks all the entries it holds: with the headers of a
#: large campaign's groups in it (every group is read at opening, and each commit adds its own), the
#: run would grow with the scenarios committed and each commit's flushes would take longer. A commit
#: needs a few hundred entries at a time: its group, the objects it writes, the nodes of the index on
#: the way to its group.
METADATA_CACHE = 256 << 10


#: HDF5's file-space strategy of a new dataset: ``"none"``, freed space is not tracked for reuse. HDF5's
#: default keeps, in memory, a record of every block a commit frees (the attributes it rewrites):
#: 4 kB of resident memory a commit, 400 MB over a campaign of 100,000. Untracked, the freed bytes stay
#: in the file: 7 % of a dataset of tiny scenarios (11 samples), well under 1 % of a realistic one.
FILE_SPACE = "none"


def _bound_cache(f: h5py.File) -> h5py.File:
    """Give ``f`` a metadata cache of :data:`METADATA_CACHE` bytes that never grows; return ``f``."""
    config = f.id.get_mdc_config()
    config.set_initial_size = True
    config.initial_size = config.min_size = config.max_size = METADATA_CACHE
    config.incr_mode = config.flash_incr_mode = config.decr_mode = 0        # H5C_incr__off, ..., H5C_decr__off
    f.id.set_mdc_config(config)
    return f


class CampaignStore:
    """The dataset of a campaign, open for a run (the only writer).

    Opening creates the file if it is not there (exclusively: see the module's docstring),
    checks that an existing one belongs to the same campaign (file, base scenario and package
    version), and clears any scenario left half-written by an interrupted run. A dataset with
    nothing left to run is only read (it may be on a read-only disk): :attr:`writable` is false.
    Open for writing, it keeps the dataset's progress file (:class:`~maglevsim.campaign.status.ProgressFile`)
    up to date at every commit, and removes it when closed.

    Parameters
    ----------
    path : str or os.PathLike
        The dataset's HDF5 file.
    campaign : Campaign
        The campaign it holds (or is to hold).
    """

    def __init__(self, path: str | os.PathLike, campaign: Campaign):
        self.path = Path(path)
        self.campaign = campaign
        self.file = None
        self.progress = None
        created = False
        if not self.path.exists():
            self.file = _create_exclusive(self.path, campaign)
            created = self.file is not None
        try:
            if self.file is None:                          # an existing dataset: read it first
                self.file = _bound_cache(open_dataset(self.path, "r"))
                self._check(write=False)
                self.status = self._statuses()
                if "pending" not in self.status.values():
                    ProgressFile.remove_stale(self.path)        # no run holds the file: one was killed
                    return
                self.file.close()
                try:
                    self.file = _bound_cache(open_dataset(self.path, "r+"))
                except CampaignError as exc:
                    if "cannot open for writing" not in str(exc):
                        raise
                    left = sum(1 for s in self.status.values() if s == "pending")
                    raise CampaignError(f"{exc}; {left} of its {campaign.scenarios} scenarios are still to run: copy "
                                        f"it to a writable folder and run the campaign into the copy") from None
            self._check(write=True)
            if created:                                    # written just now, every scenario pending and empty
                self.status, broken = dict.fromkeys(range(campaign.scenarios), "pending"), []
            else:
                self.status, broken = self._scan()
            if broken:
                self.file.close()
                rebuild_store(self.path, broken)
                self.file = _bound_cache(open_dataset(self.path, "r+"))
                self.status, broken = self._scan()
            self.progress = ProgressFile(self.path, campaign.scenarios, self.count("ok"), self.count("failed"))
        except BaseException:
            if self.file is not None:
                self.file.close()
            raise

    @property
    def writable(self) -> bool:
        """Whether the dataset is open for writing (it has scenarios to run)."""
        return self.file.mode == "r+"

    def _statuses(self) -> dict[int, str]:
        """Every scenario's status; one that does not read (a kill in a commit's second flush) as pending."""
        scenarios = self.file["scenarios"]
        n = self.campaign.scenarios
        try:
            groups = [scenarios[scenario_name(i, n)] for i in range(n)]
        except (KeyError, OSError, RuntimeError, ValueError) as exc:
            raise CampaignError(f"{self.path}: a scenario's group cannot be read ({exc}); copy the others out with "
                                f"maglevsim.campaign.recover_store({str(self.path)!r}, 'NEW.h5')") from None
        return {i: _status(g) or "pending" for i, g in enumerate(groups)}

    def _check(self, write: bool) -> None:
        a, c, p = self.file.attrs, self.campaign, self.path
        try:
            check_format(self.file, p, write=write)
        except CampaignError as exc:
            raise CampaignError(f"{exc}; choose another --out") from None
        if int(a["scenarios"]) != c.scenarios:
            raise CampaignError(f"{p}: holds {int(a['scenarios'])} scenarios, the campaign {c.scenarios}; write to a "
                                f"new --out")
        if read_text(a["campaign_sha256"]) != c.campaign_sha256:
            old = read_text(a["campaign_sha256"])[:12]
            raise CampaignError(f"{p}: was started from another campaign file (sha256 {old}, {c.path} now "
                                f"{c.campaign_sha256[:12]}); finish it with the file it was started from (stored "
                                f"in /campaign_toml), or write to a new --out")
        if read_text(a["base_sha256"]) != c.base_sha256:
            raise CampaignError(f"{p}: was started from another base scenario ({c.base_path}, or a file it reads, "
                                f"has changed since; it is stored in /base_toml); restore it or write to a new --out")
        if read_text(a["maglevsim_version"]) != _version():
            raise CampaignError(f"{p}: was started with maglevsim {read_text(a['maglevsim_version'])}, this is "
                                f"{_version()}; finish it with that version or write to a new --out")

    def _scan(self) -> tuple[dict[int, str], list[str]]:
        """Status of every scenario, and the pending groups that could not be cleared.

        A pending group with children was being committed when its run stopped; they are
        deleted. A kill during a commit's first flush can also leave the group's own index of
        children pointing at metadata that never reached the file (HDF5 writes the index in
        place and the file's end address last: "addr overflow"); such a group cannot be emptied
        and is listed, as is one whose status does not read (a kill in the second flush).
        """
        status, broken = {}, []
        scenarios = self.file["scenarios"]
        cleared = False
        for i in range(self.campaign.scenarios):
            name = scenario_name(i, self.campaign.scenarios)
            g = scenarios[name]
            s = _status(g)
            if s is None:
                broken.append(name)
                s = "pending"
            elif s == "pending":
                try:
                    children = list(g)
                    for child in children:
                        del g[child]
                    cleared |= bool(children)
                except (KeyError, OSError, RuntimeError, ValueError):
                    broken.append(name)
            status[i] = s
        if cleared:
            self.file.flush()
        return status, broken

    # -- queries ------------------------------------------------------------------------------
    def pending(self) -> list[int]:
        """Indices of the scenarios still to run, in order."""
        return [i for i, s in self.status.items() if s == "pending"]

    def count(self, status: str) -> int:
        """Number of scenarios with ``status``.

        Parameters
        ----------
        status : {"pending", "ok", "failed"}

        Returns
        -------
        int
        """
        return sum(1 for s in self.status.values() if s == status)

    # -- commit -------------------------------------------------------------------------------
    def commit(self, outcome: Outcome) -> None:
        """Write one scenario into its group, then mark it done (see the module's docstring).

        Parameters
        ----------
        outcome : Outcome
            The scenario's result; its ``index`` must be pending.

        Raises
        ------
        CampaignError
            The scenario is not pending, an earlier write failed, the dataset is read-only, the
            disk has no room for it, or the write fails.
        """
        i = outcome.index
        if self.status.get(i) != "pending":
            raise CampaignError(f"{self.path}: scenario {i} is {self.status.get(i, 'not in this campaign')}; "
                                f"not writing it twice")
        if self.broken:
            raise CampaignError(f"{self.path}: a write failed; not writing scenario {i} after it")
        if not self.writable:
            raise CampaignError(f"{self.path}: opened read-only (nothing was left to run); not writing scenario {i}")
        self._room(outcome)
        error = None
        try:
            self._write(outcome)
        except OSError as exc:
            error = write_error(self.path, exc)
            exc.__traceback__ = None        # _write's HDF5 objects must go before the file closes (HDF5 crashes else)
        if error is not None:
            self.broken = True
            raise error
        self.status[i] = outcome.status
        self.progress.committed(outcome.status, i)

    #: Bytes kept free on the dataset's disk beyond what a commit writes: HDF5 does not recover from a
    #: write that fails half-way (its cache cannot be flushed, and closing the file can crash the process).
    MARGIN = 4 << 20

    def _room(self, outcome: Outcome) -> None:
        """Refuse a commit for which the disk has no room, before HDF5 writes any of it."""
        need = sum(c.nbytes for t in outcome.tables.values() for c in t.columns) + len(outcome.scenario) + (64 << 10)
        try:
            free = shutil.disk_usage(self.path.parent).free
        except OSError:
            return
        if free < need + self.MARGIN:
            raise CampaignError(f"{self.path}: cannot write (the disk is full: {free} bytes free, scenario "
                                f"{outcome.index} needs about {need} and {self.MARGIN} are kept free): free space on "
                                f"it; the finished scenarios are kept in the dataset: run the same command again to "
                                f"do the rest")

    def _write(self, outcome: Outcome) -> None:
        g = self.file["scenarios"][scenario_name(outcome.index, self.campaign.scenarios)]
        drawn = g.create_group("drawn").id
        for path, value in outcome.drawn.items():
            write_attribute(drawn, path, value if isinstance(value, str) else np.float64(value))
        for path, value in outcome.seeds.items():
            write_attribute(drawn, path, np.int64(value))
        if outcome.scenario:
            _text_dataset(g, "scenario", outcome.scenario)
        if outcome.reason:
            _text_dataset(g, "reason", outcome.reason)
        for name, table in outcome.tables.items():
            tg = g.create_group(name, track_order=True)          # xarray lists the columns in order
            write_columns(tg, table.names, table.columns, table.units, dimension="joint" if name == "joints" else "row",
                          compress=name != "joints")
            if name == "truth":       # on the new child group: the scenario's own header is never grown
                for key, value in outcome.attributes.items():
                    write_attribute(tg.id, key, value if isinstance(value, str) else np.float64(value))
        self.file.flush()
        g.attrs.modify("status", outcome.status)
        self.file.flush()

    broken = False

    def close(self) -> None:
        """Close the file (and remove the progress file); a failed write at closing (a full disk) is a
        :class:`CampaignError`."""
        try:
            if self.file is not None and self.file.id.valid:
                try:
                    self.file.close()
                except OSError as exc:
                    raise write_error(self.path, exc) from None
        finally:
            if self.progress is not None:
                self.progress.close()
                self.progress = None

    def __enter__(self) -> "CampaignStore":
        return self

    def __exit__(self, kind, exc, tb) -> None:
        try:
            self.close()
        except CampaignError:
            if exc is None:
                raise                  # else the error already on its way says it first

