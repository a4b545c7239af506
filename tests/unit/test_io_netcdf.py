"""The artefact writer: metadata enforced, provenance stored, atomic and byte-reproducible."""

import hashlib

import numpy as np
import pytest
import xarray as xr

from imod.io.netcdf import provenance, read_dataset, var, write_dataset


def _ds():
    return xr.Dataset({"x": var(np.arange(5.0), "time", "m", "test signal")},
                      coords={"time": var(np.arange(5) * 0.1, "time", "s", "time")})


def test_roundtrip_and_provenance(tmp_path):
    p = tmp_path / "a.nc"
    write_dataset(_ds(), p, title="t", config_slice={"r0_m": 1.1, "seed": 3})
    ds = read_dataset(p)
    assert np.array_equal(ds["x"].values, np.arange(5.0))
    assert ds["x"].attrs["units"] == "m"
    assert provenance(ds) == {"r0_m": 1.1, "seed": 3}
    assert ds.attrs["imod_version"]


def test_same_input_gives_identical_bytes(tmp_path):
    digests = []
    for name in ("a.nc", "b.nc"):
        write_dataset(_ds(), tmp_path / name, title="t", config_slice={"a": 1})
        digests.append(hashlib.sha256((tmp_path / name).read_bytes()).hexdigest())
    assert digests[0] == digests[1]


def test_missing_units_is_rejected_and_nothing_written(tmp_path):
    ds = _ds()
    ds["y"] = ("time", np.ones(5))
    with pytest.raises(ValueError, match="units"):
        write_dataset(ds, tmp_path / "bad.nc", title="t")
    assert list(tmp_path.iterdir()) == []


def test_unknown_dimension_is_rejected(tmp_path):
    ds = xr.Dataset({"x": var(np.ones(3), "bogus_dim", "1", "x")})
    with pytest.raises(ValueError, match="vocabulary"):
        write_dataset(ds, tmp_path / "bad.nc", title="t")


def test_failed_write_leaves_no_partial_file(tmp_path):
    ds = _ds()
    ds["obj"] = var(np.array([object(), object(), object(), object(), object()]), "time", "1", "unserialisable")
    with pytest.raises(Exception):  # noqa: B017 - any serialisation error
        write_dataset(ds, tmp_path / "c.nc", title="t")
    assert list(tmp_path.iterdir()) == []


# ---------------------------------------------------------------------------------------------- CF time (issue 16)
START = "2001-03-17T00:30:00"


def _timed(tmp_path):
    """A dataset with a CF time coordinate (seconds since START), an MJD and a duration, written and its path."""
    from imod.io.netcdf import MJD_EPOCH, time_var

    t = np.arange(7) * 0.25 + 1e-6 * np.arange(7)           # µs structure survives the round trip
    ds = xr.Dataset({"x": var(np.arange(7.0), "time", "m", "signal"),
                     "mjd": time_var(51985.02 + t / 86400.0, "time", MJD_EPOCH, "MJD", unit="days",
                                     coordinate=False),
                     "lag": var(np.arange(3) * 0.5, "sample", "s", "a duration")},
                    coords={"time": time_var(t, "time", START, "time since the batch start")})
    p = tmp_path / "t.nc"
    write_dataset(ds, p, title="t")
    return p, t


def test_time_coordinate_has_cf_units_and_decodes_to_dates(tmp_path):
    import re

    p, t = _timed(tmp_path)
    with xr.open_dataset(p, decode_times=False) as raw:
        a = raw["time"].attrs
        assert re.match(r"^seconds since \d{4}-\d\d-\d\dT", a["units"]) and a["units"] == f"seconds since {START}"
        assert a["calendar"] in ("standard", "proleptic_gregorian") and a["standard_name"] == "time"
        assert a["axis"] == "T" and raw["time"].dtype == np.float64
        assert raw["lag"].attrs["units"] == "s" and "standard_name" not in raw["lag"].attrs   # a duration
        assert raw["mjd"].attrs["units"] == "days since 1858-11-17T00:00:00"
    with xr.open_dataset(p) as ds:                          # CF tools' view: default decoding gives dates
        assert np.issubdtype(ds["time"].dtype, np.datetime64)
        expect = np.datetime64(START, "ns") + np.round(t * 1e9).astype("timedelta64[ns]")
        assert np.all(np.abs((ds["time"].values - expect).astype(np.int64)) <= 1000)       # 1 µs
        mjd0 = np.datetime64("1858-11-17T00:00:00", "ns")
        assert np.all(np.abs((ds["mjd"].values - mjd0).astype(np.int64) / 86400e9 - (51985.02 + t / 86400))
                      < 1e-10)
        assert ds["lag"].dtype == np.float64


def test_read_dataset_keeps_time_as_float_seconds(tmp_path):
    from imod.io.netcdf import time_origin

    p, t = _timed(tmp_path)
    ds = read_dataset(p)
    assert ds["time"].dtype == np.float64 and np.array_equal(ds["time"].values, t)
    assert ds["mjd"].dtype == np.float64
    assert time_origin(ds["time"]) == START and time_origin(ds["lag"]) is None


def test_time_attrs_refuse_a_start_that_is_not_iso():
    from imod.io.netcdf import time_attrs

    with pytest.raises(ValueError, match="ISO 8601"):
        time_attrs("17/03/2001")
    assert "axis" not in time_attrs(START, coordinate=False)


def test_with_time_origin_touches_attributes_only():
    from imod.io.netcdf import with_time_origin

    ds = _ds()
    before = ds["time"].values.copy()
    out = with_time_origin(ds, START)
    assert out["time"].attrs["units"] == f"seconds since {START}" and out["time"].attrs["axis"] == "T"
    assert np.array_equal(out["time"].values, before) and out["time"].dtype == before.dtype
    assert with_time_origin(_ds(), None)["time"].attrs["units"] == "s"
