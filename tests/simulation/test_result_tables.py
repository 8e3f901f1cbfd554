"""Result.to_xarray and Result.to_dataframe: units, the time coordinate, batches record by record."""

import numpy as np
import pytest
import xarray as xr

from maglevsim import jump, simulate


@pytest.fixture(scope="module")
def runs(loop):
    """A batch of three different jumps, and each of them simulated on its own."""
    t = np.linspace(0, 0.05, 51)
    h = np.stack([jump(t, 1, 1e-3, 0.01, 1.0), jump(t, 2, -2e-3, 0.02, 3.0), jump(t, 4, 0.5e-3, 0.005, 2.0)])
    return simulate(loop, t, h), [simulate(loop, t, h[b]) for b in range(3)]


def test_to_xarray_of_a_record(runs):
    res = runs[1][0]
    ds = res.to_xarray()
    assert list(ds.coords) == ["t"] and dict(ds.sizes) == {"t": 51}
    np.testing.assert_array_equal(ds["t"].to_numpy(), res.t)
    assert ds["t"].attrs == {"units": "s", "standard_name": "time", "long_name": "time", "axis": "T"}
    assert list(ds.data_vars) == list(res.outputs)
    for name in res.outputs:
        assert ds[name].dims == ("t",)
        np.testing.assert_array_equal(ds[name].to_numpy(), res[name])
        assert ds[name].attrs["units"] == res.units[name]
    assert ds["i2"].attrs["units"] == "A" and ds["a1"].attrs["units"] == "m/s^2" and ds["phi"].attrs["units"] == "rad"
    # by time, as xarray selects: the sample at 20 ms is row 20
    assert float(ds["c1"].sel(t=0.02)) == res["c1"][20]


def test_to_xarray_of_a_batch_holds_each_record(runs):
    batch, singles = runs
    ds = batch.to_xarray()
    assert dict(ds.sizes) == {"batch": 3, "t": 51} and ds["c2"].dims == ("batch", "t")
    for b, one in enumerate(singles):
        for name in ("c1", "c2", "i3", "theta"):
            np.testing.assert_allclose(ds[name].sel(batch=b).to_numpy(), one[name], rtol=1e-12, atol=1e-18)


def test_to_xarray_round_trips_through_a_netcdf_file(runs, tmp_path):
    res = runs[0]
    res.to_xarray().to_netcdf(tmp_path / "r.nc", engine="h5netcdf")
    with xr.open_dataset(tmp_path / "r.nc", engine="h5netcdf") as back:
        assert back["z"].attrs["units"] == "m" and back["t"].attrs["units"] == "s"
        np.testing.assert_array_equal(back["z"].to_numpy(), res["z"])


def test_to_dataframe_keeps_units(runs):
    res = runs[1][2]
    df = res.to_dataframe()
    assert list(df.columns) == ["t", *res.outputs] and len(df) == 51
    assert df.attrs["units"] == {"t": "s", **res.units}
    np.testing.assert_array_equal(df["g4"].to_numpy(), res["g4"])


def test_to_dataframe_of_a_batch_is_one_long_table(runs):
    batch, singles = runs
    df = batch.to_dataframe()
    assert list(df.columns) == ["batch", "t", *batch.outputs] and len(df) == 3 * 51
    assert df.attrs["units"]["batch"] == "" and df.attrs["units"]["c1"] == "m"
    for b, part in df.groupby("batch"):
        one = singles[b]
        np.testing.assert_array_equal(part["t"].to_numpy(), one.t)
        for name in one.outputs:
            np.testing.assert_allclose(part[name].to_numpy(), one[name], rtol=1e-12, atol=1e-18)
    indexed = df.set_index(["batch", "t"])
    assert indexed.loc[(2, batch.t[7]), "c3"] == batch["c3"][2, 7]
