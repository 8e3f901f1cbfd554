"""A run's HDF5 files are netCDF-4 files: xarray (h5netcdf, and netCDF-C through netCDF4) reads them
on the time coordinate with units, with the values of the run's CSV files."""

import h5py
import numpy as np
import pandas as pd
import pytest
import xarray as xr

from maglevsim.cli import main
from maglevsim.io.h5table import column_units, read_column, write_columns

RUN = """
[vehicle]
sensor_offset = "40 mm"
[run]
duration = "0.3 s"
sample_rate = "2 kHz"
speed = "20 m/s"
start = "0 m"
[[guideway.joint]]
rail = "left"
position = "3 m"
height = "0.5 mm"
[noise]
seed = 1
gap = "1 um"
current = "10 mA"
logging_rate = "500 Hz"
[noise.logger]
anti_aliasing = "none"
"""

#: The units of docs/model.md's outputs, written out here: gaps and clearances m, currents A, sensor and
#: amplifier voltages V, accelerations m/s^2, heave m, roll and pitch rad.
EXPECTED_UNITS = {**{f"{p}{k}": u for p, u in (("c", "m"), ("g", "m"), ("i", "A"), ("s", "V"), ("u", "V"),
                                               ("a", "m/s^2")) for k in range(1, 5)},
                  "z": "m", "phi": "rad", "theta": "rad", "t": "s", **{f"h{k}": "m" for k in range(1, 5)},
                  **{f"hs{k}": "m" for k in range(1, 5)}, "x_front": "m",
                  **{f"g{k}_meas": "m" for k in range(1, 5)}, **{f"i{k}_meas": "A" for k in range(1, 5)},
                  **{f"a{k}_meas": "m/s^2" for k in range(1, 5)}}


@pytest.fixture(scope="module")
def run_folders(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("run")
    (tmp / "s.toml").write_text(RUN)
    for fmt in ("csv", "h5"):
        assert main(["run", str(tmp / "s.toml"), "--out", str(tmp / fmt), "--no-plots", "--format", fmt]) == 0
    return tmp / "csv", tmp / "h5"


@pytest.mark.parametrize("engine", ["h5netcdf", "netcdf4"])
@pytest.mark.parametrize("stem", ["signals", "truth", "measured"])
def test_run_files_open_in_xarray_on_the_time_coordinate(run_folders, stem, engine):
    csv, h5 = run_folders
    df = pd.read_csv(csv / f"{stem}.csv")
    with xr.open_dataset(h5 / f"{stem}.h5", engine=engine) as ds:
        assert list(ds.dims) == ["t"] and list(ds.coords) == ["t"]               # no phony_dim_0
        assert ds["t"].attrs["units"] == "s" and ds["t"].attrs["standard_name"] == "time"
        assert ["t", *ds.data_vars] == list(df.columns)                           # every CSV column, in order
        for col in df.columns:
            np.testing.assert_allclose(ds[col].to_numpy(), df[col].to_numpy(), rtol=1e-9, atol=1e-300)
            assert ds[col].attrs["units"] == EXPECTED_UNITS[col], col
    if stem == "measured":
        assert len(df) == 151 and np.allclose(np.diff(df["t"]), 2e-3)           # its own time axis, 500 Hz


def test_run_file_attributes_are_str(run_folders):
    with h5py.File(run_folders[1] / "signals.h5", "r") as f:
        assert f["i1"].attrs["units"] == "A" and list(f.attrs["columns"])[:2] == ["t", "c1"]
        assert column_units(f)["a3"] == "m/s^2"


def test_column_units_read_files_written_before_units(tmp_path):
    """The layout before: an attribute ``unit`` (fixed-length in campaign datasets), no dimension scales."""
    with h5py.File(tmp_path / "old.h5", "w") as f:
        f.attrs["columns"] = [b"t", b"g1"]
        f["t"] = np.arange(3.0)
        f["g1"] = np.arange(3.0)
        f["t"].attrs["unit"] = "s"
        f["g1"].attrs.create("unit", np.array(b"m", dtype="S1"), dtype=h5py.string_dtype("utf-8", 1))
    with h5py.File(tmp_path / "old.h5", "r") as f:
        assert column_units(f) == {"t": "s", "g1": "m"}


def test_a_table_without_time_has_a_named_dimension_and_text_as_str(tmp_path):
    rail = np.array([b"left", b"both"], dtype="S5")
    with h5py.File(tmp_path / "j.h5", "w") as f:
        write_columns(f.create_group("joints"), ["rail", "x"], [rail, np.array([3.0, 8.5])], ["", "m"],
                      dimension="joint")
    with xr.open_dataset(tmp_path / "j.h5", engine="h5netcdf", group="joints") as ds:
        assert dict(ds.sizes) == {"joint": 2} and list(ds.data_vars) == ["rail", "x"]
        assert list(ds["rail"].to_numpy()) == ["left", "both"] and ds["x"].attrs["units"] == "m"
        assert "units" not in ds["rail"].attrs
    with h5py.File(tmp_path / "j.h5", "r") as f:
        assert list(read_column(f["joints/rail"])) == ["left", "both"]


# -- columns compressed before the writer: their chunks stored as they are --------------------------------
def _direct_cases():
    """Columns of every dtype a campaign stores, one shorter than a chunk, one of several chunks with a partial
    last chunk, one of exactly two chunks, one of one sample (HDF5's shuffle leaves one element as it is)."""
    from maglevsim.io.h5table import CHUNK

    rng = np.random.default_rng(34)
    return {"f8_short": np.cumsum(rng.standard_normal(5_001)),
            "f4_partial": (1e-4 * rng.standard_normal(2 * CHUNK + 123)).astype(np.float32),
            "f8_whole": np.linspace(0.0, 10.0, 2 * CHUNK),
            "i8_one": np.array([-7], dtype=np.int64),
            "u2": rng.integers(0, 4096, 3_000).astype(np.uint16)}


def test_chunks_are_equal_and_at_most_the_longest():
    """A compressed column's chunks: as few as chunks of at most ``CHUNK`` samples allow, equal, and
    filling the last one up to a whole chunk adds fewer samples than there are chunks."""
    from maglevsim.io.h5table import CHUNK, chunk_length, compressed

    for n in (1, 2, 5_001, CHUNK - 1, CHUNK, CHUNK + 1, 100_001, 2 * CHUNK, 2 * CHUNK + 123, 10 ** 6 + 1):
        c = chunk_length(n)
        count = -(-n // c)
        assert c <= CHUNK and count == -(-n // CHUNK), n
        assert 0 <= count * c - n < count, n
        assert compressed(n)["chunks"] == (c,)
    assert chunk_length(100_001) == 50_001 and chunk_length(20_001) == 20_001


def test_precompressed_columns_read_as_hdf5_filters_write_them(tmp_path):
    """A column compressed by ``encode_column`` and stored with ``write_direct_chunk`` reads back, through
    HDF5's own shuffle and deflate filters, as the same column written by h5py with those filters; the
    dataset has the same dtype, chunks and filter pipeline; every chunk HDF5 writes, inflated by zlib, is
    the byte-shuffled chunk ``encode_column`` deflated (the last one filled up with zeros)."""
    import zlib

    from maglevsim.io.h5table import compressed, encode_column

    cases = _direct_cases()
    with h5py.File(tmp_path / "t.h5", "w") as f:
        ours, theirs = f.create_group("ours", track_order=True), f.create_group("theirs", track_order=True)
        write_columns(ours, list(cases), [encode_column(c) for c in cases.values()], [""] * len(cases), compress=True)
        for name, c in cases.items():
            theirs.create_dataset(name, data=c, **compressed(c.size))
    with h5py.File(tmp_path / "t.h5", "r") as f:
        for name, c in cases.items():
            a, b = f["ours"][name], f["theirs"][name]
            assert a.dtype == b.dtype == c.dtype and a.shape == b.shape == c.shape, name
            assert a.chunks == b.chunks and a.compression == b.compression == "gzip", name
            assert a.compression_opts == b.compression_opts and a.shuffle and b.shuffle, name
            pa, pb = a.id.get_create_plist(), b.id.get_create_plist()
            assert [pa.get_filter(k)[:3] for k in range(pa.get_nfilters())] == \
                [pb.get_filter(k)[:3] for k in range(pb.get_nfilters())], name
            np.testing.assert_array_equal(a[()], c, err_msg=name)
            np.testing.assert_array_equal(a[()], b[()], err_msg=name)
            encoded = encode_column(c)
            np.testing.assert_array_equal(encoded.decode(), c, err_msg=name)
            for k in range(b.id.get_num_chunks()):
                info = b.id.get_chunk_info(k)
                mask, data = b.id.read_direct_chunk(info.chunk_offset)
                assert mask == 0
                assert zlib.decompress(data) == zlib.decompress(encoded.chunks[k]), (name, k)
            assert a.id.get_num_chunks() == b.id.get_num_chunks() == len(encoded.chunks), name


def test_precompressed_columns_open_in_xarray(tmp_path):
    """A table of precompressed columns is the same netCDF-4 table to xarray as one compressed by HDF5."""
    from maglevsim.io.h5table import encode_column

    t = np.arange(3_000) / 2_000.0
    g = (1e-5 * np.sin(40.0 * t)).astype(np.float32)
    with h5py.File(tmp_path / "x.h5", "w") as f:
        write_columns(f.create_group("ours", track_order=True), ["t", "g1"], [encode_column(t), encode_column(g)],
                      ["s", "m"], compress=True)
        write_columns(f.create_group("theirs", track_order=True), ["t", "g1"], [t, g], ["s", "m"], compress=True)
    a = xr.open_dataset(tmp_path / "x.h5", engine="h5netcdf", group="ours")
    b = xr.open_dataset(tmp_path / "x.h5", engine="h5netcdf", group="theirs")
    xr.testing.assert_identical(a, b)
    assert a["g1"].dtype == np.float32 and a["g1"].attrs["units"] == "m"
    a.close()
    b.close()


def test_precompressed_chunks_inflate_the_same_whichever_deflate_wrote_them(monkeypatch):
    """ISA-L's deflate (the ``isal`` package) and zlib's, where it is missing, write chunks that zlib
    inflates to the same shuffled bytes."""
    import zlib

    from maglevsim.io import h5table

    for name, c in _direct_cases().items():
        ours = h5table.encode_column(c)
        monkeypatch.setattr(h5table, "_deflate", zlib)
        plain = h5table.encode_column(c)
        monkeypatch.undo()
        assert len(ours.chunks) == len(plain.chunks), name
        for a, b in zip(ours.chunks, plain.chunks):
            assert zlib.decompress(a) == zlib.decompress(b), name
        np.testing.assert_array_equal(plain.decode(), c, err_msg=name)
