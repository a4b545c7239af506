"""Tests of the VINCI raw FITS writer and reader (imod.vinci.fits)."""

from __future__ import annotations

import logging

import numpy as np
import pytest
from astropy.io import fits

from imod.vinci import fits as vinci_fits
from imod.vinci.fits import (
    REGION_NAMES,
    ArrayGeometry,
    VinciFileNotFoundError,
    VinciFormatError,
    VinciFrames,
    read_vinci_raw,
    write_vinci_raw,
)

N_FRAMES_PER_SCAN = 64
N_SCANS = 3
FRAME_RATE_HZ = 800.0


def _header(**over):
    hdr = {
        "OBJECT": "HD 128620", "DATE-OBS": "2003-02-15T08:30:12.345", "MJD-OBS": 52685.354309,
        "RA": 219.9021, "DEC": -60.8340, "STATION1": "E0", "STATION2": "G0", "PBL12_START": 15.8,
        "PBL12_END": 15.7, "PBLA12_START": 71.0, "PBLA12_END": 72.5, "FT_STATUS": "OFF",
        "FRAME_RATE_HZ": FRAME_RATE_HZ, "SCAN_SPEED_M_S": 352e-6, "SCAN_LENGTH_M": 28.16e-6,
        "NSCANS": N_SCANS, "FRAMES_PER_SCAN": N_FRAMES_PER_SCAN,
        "TAU0_S": 0.0031, "SEEING_ARCSEC": 0.62, "HISTORY": ["imod simulation seed=7", "config digest abc"],
    }
    hdr.update(over)
    return hdr


def _arrays(n_scans=N_SCANS, extra_frames=0, seed=0):
    rng = np.random.default_rng(seed)
    n = n_scans * N_FRAMES_PER_SCAN + extra_frames
    j = np.arange(n) % N_FRAMES_PER_SCAN
    x = (j - N_FRAMES_PER_SCAN / 2) * 352e-6 / FRAME_RATE_HZ
    # integer-valued counts so the float32 storage is exact
    return {
        "pa": rng.poisson(1000.0, n).astype(float), "pb": rng.poisson(900.0, n).astype(float),
        "i1": rng.poisson(950.0, n).astype(float), "i2": rng.poisson(940.0, n).astype(float),
        "time_mjd": 52685.354309 + np.arange(n) / FRAME_RATE_HZ / 86400.0,
        "exptime_s": np.full(n, 1.0 / FRAME_RATE_HZ),
        "opd_m": np.stack([np.full(n, 10.5), 12.25 + x], axis=1),
        "localopd_m": np.stack([np.zeros(n), x], axis=1),
        "stepping_phase": j + 1,
    }


@pytest.fixture
def good_file(tmp_path):
    path = tmp_path / "VINCI.2003-02-15T08:30:12.fits"
    write_vinci_raw(path, VinciFrames(**_arrays()), header=_header(),
                    array_geometry=ArrayGeometry(tel_name=["SID1", "SID2"], sta_name=["E0", "G0"],
                                                 diameter_m=[0.4, 0.4]))
    return path


def test_round_trip_arrays_keywords_and_region_order(good_file):
    arrays = _arrays()
    raw = read_vinci_raw(good_file)
    mapping = {"PA": "pa", "PB": "pb", "I1": "i1", "I2": "i2"}
    for region, arg in mapping.items():
        np.testing.assert_array_equal(raw.signals[region], arrays[arg])
        assert raw.signals[region].dtype == np.float64
    np.testing.assert_array_equal(raw.time_mjd, arrays["time_mjd"])
    np.testing.assert_array_equal(raw.opd_m, arrays["opd_m"])
    np.testing.assert_array_equal(raw.localopd_m, arrays["localopd_m"])
    np.testing.assert_array_equal(raw.stepping_phase, arrays["stepping_phase"])
    np.testing.assert_allclose(raw.exptime_s, arrays["exptime_s"], rtol=1e-7)  # float32 in the file
    assert raw.frames_per_scan == N_FRAMES_PER_SCAN and raw.n_scans == N_SCANS
    assert raw.frame_rate_hz == FRAME_RATE_HZ
    np.testing.assert_array_equal(raw.baseline_opd_m, arrays["localopd_m"][:, 0] - arrays["localopd_m"][:, 1])
    assert raw.scan_signals()["I2"].shape == (N_SCANS, N_FRAMES_PER_SCAN)
    np.testing.assert_array_equal(raw.scan_signals()["PA"][1], arrays["pa"][64:128])

    with fits.open(good_file) as hdul:
        assert [h.name for h in hdul] == ["PRIMARY", "ARRAY_GEOMETRY", "IMAGING_DETECTOR", "IMAGING_DATA"]
        h = hdul[0].header
        expected = {
            "INSTRUME": "VINCI", "TELESCOP": "ESO-VLTI", "OBJECT": "HD 128620", "EQUINOX": 2000.0,
            "DATE-OBS": "2003-02-15T08:30:12.345", "DATE": "2003-02-15T08:30:12", "MJD-OBS": 52685.354309,
            "RA": 219.9021, "DEC": -60.8340,
            "HIERARCH ESO ISS CONF STATION1": "E0", "HIERARCH ESO ISS CONF STATION2": "G0",
            "HIERARCH ESO ISS PBL12 START": 15.8, "HIERARCH ESO ISS PBL12 END": 15.7,
            "HIERARCH ESO ISS PBLA12 START": 71.0, "HIERARCH ESO ISS PBLA12 END": 72.5,
            "HIERARCH ESO DEL FT STATUS": "OFF", "HIERARCH ESO DET SCAN ST": True,
            "HIERARCH ESO DET SCAN NREADS": N_FRAMES_PER_SCAN, "HIERARCH ESO DET FRAM FREQ": FRAME_RATE_HZ,
            "HIERARCH ESO DET SCAN SPEED": 352e-6, "HIERARCH ESO DET SCAN LENGTH": 28.16e-6,
            "HIERARCH ESO DET NSCANS": N_SCANS, "HIERARCH ESO INS FILT1 NAME": "K",
            "HIERARCH ESO DPR CATG": "SCIENCE", "HIERARCH ESO DPR TECH": "INTERFEROMETRY",
            "HIERARCH ESO ISS AMBI TAU0 START": 0.0031, "HIERARCH ESO ISS AMBI FWHM START": 0.62,
        }
        for key, value in expected.items():
            assert h[key] == value, key
        assert "imod simulation seed=7" in [str(c) for c in h["HISTORY"]]
        # every numeric card's comment starts with a [unit] (conventions §4.10)
        for card in h.cards:
            numeric = isinstance(card.value, int | float) and not isinstance(card.value, bool)
            if numeric and card.keyword not in ("BITPIX", "NAXIS"):
                assert card.comment.startswith("["), card.keyword
        det = hdul["IMAGING_DETECTOR"]
        assert det.header["NREGION"] == 4
        assert [s.strip() for s in det.data["REGNAME"]] == ["PA", "PB", "I1", "I2"] == list(REGION_NAMES)
        np.testing.assert_array_equal(det.data["CORRELATION"], [0, 0, 1, 1])
        np.testing.assert_array_equal(det.data["PORTS"], [[1, 0], [2, 0], [1, 2], [1, 2]])
        data = hdul["IMAGING_DATA"]
        assert data.header["NREGION"] == 4 and data.header["MAXSTEP"] == N_FRAMES_PER_SCAN
        assert data.header["DATE-OBS"] == "2003-02-15T08:30:12.345" and data.header["MJD-OBS"] == 52685.354309
        formats = {c.name: c.format for c in data.columns}
        assert formats == {"FRAMECNT": "1J", "TIME": "1D", "EXPTIME": "1E", "OPD": "2D", "LOCALOPD": "2D",
                           "STEPPING_PHASE": "1I", "TARTYP": "1A", "TARGET": "1I", "DATA1": "1E",
                           "DATA2": "1E", "DATA3": "1E", "DATA4": "1E"}
        units = {c.name: c.unit for c in data.columns}
        assert (units["TIME"], units["EXPTIME"], units["OPD"], units["DATA1"]) == ("d", "s", "m", "adu")
        assert set(data.data["TARTYP"]) == {"T"}
        np.testing.assert_array_equal(data.data["DATA2"], _arrays()["pb"])  # DATA2 is PB
        geo = hdul["ARRAY_GEOMETRY"]
        assert [s.strip() for s in geo.data["STA_NAME"]] == ["E0", "G0"]
        assert geo.header["ARRAYX"] == 1945458.40719 and geo.header["FRAME"] == "GEOCENTRIC"
        hdul.verify("exception")


def test_writing_twice_gives_identical_bytes(tmp_path):
    a, b = tmp_path / "a.fits", tmp_path / "b.fits"
    write_vinci_raw(a, VinciFrames(**_arrays()), header=_header())
    write_vinci_raw(b, VinciFrames(**_arrays()), header=_header())
    first = a.read_bytes()
    assert first == b.read_bytes()
    write_vinci_raw(a, VinciFrames(**_arrays()), header=_header())  # overwrite in place
    assert a.read_bytes() == first
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a.fits", "b.fits"]  # no temporary left


def test_incomplete_trailing_scan_is_dropped_with_warning(tmp_path, caplog):
    path = tmp_path / "trunc.fits"
    write_vinci_raw(path, VinciFrames(**_arrays(extra_frames=20)), header=_header())
    with caplog.at_level(logging.WARNING, logger="imod.vinci.fits"):
        raw = read_vinci_raw(path)
    assert raw.n_scans == N_SCANS
    assert raw.scan_frame_index.shape == (N_SCANS, N_FRAMES_PER_SCAN)
    assert "dropped 1 incomplete scan" in caplog.text


def _rewrite(src, dst, *, data_cols=None, det_cols=None, drop=None):
    """Copy ``src`` to ``dst`` replacing columns of IMAGING_DATA / IMAGING_DETECTOR or dropping an HDU."""
    with fits.open(src) as hdul:
        out = [hdul[0].copy()]
        for hdu in hdul[1:]:
            if hdu.name == drop:
                continue
            repl = {"IMAGING_DATA": data_cols, "IMAGING_DETECTOR": det_cols}.get(hdu.name)
            if repl is None:
                out.append(hdu.copy())
                continue
            cols = []
            for c in hdu.columns:
                if c.name in repl:
                    if repl[c.name] is not None:
                        cols.append(repl[c.name])
                else:
                    cols.append(fits.Column(c.name, c.format, unit=c.unit, array=hdu.data[c.name]))
            cols += [c for name, c in repl.items() if c is not None and name not in hdu.columns.names]
            new = fits.BinTableHDU.from_columns(cols, header=hdu.header.copy(), name=hdu.name)
            out.append(new)
        fits.HDUList(out).writeto(dst)
    return dst


def test_reader_accepts_aliases_and_any_region_order(good_file, tmp_path):
    arrays = _arrays()
    # regions stored as PHOT_A, INTERF_1, INTERF_2, PHOT_B (aliases of docs/formats.md §1.3) with TARTYPE
    order = ["PHOT_A", "INTERF_1", "INTERF_2", "PHOT_B"]
    src = {"PHOT_A": "pa", "INTERF_1": "i1", "INTERF_2": "i2", "PHOT_B": "pb"}
    data_cols = {f"DATA{k + 1}": fits.Column(f"DATA{k + 1}", "1E", array=arrays[src[name]])
                 for k, name in enumerate(order)}
    data_cols["TARTYP"] = None
    data_cols["TARTYPE"] = fits.Column("TARTYPE", "1A", array=np.full(arrays["pa"].size, "T"))
    det_cols = {"REGNAME": fits.Column("REGNAME", "16A", array=np.array(order))}
    path = _rewrite(good_file, tmp_path / "alias.fits", data_cols=data_cols, det_cols=det_cols)
    raw = read_vinci_raw(path)
    for region, arg in {"PA": "pa", "PB": "pb", "I1": "i1", "I2": "i2"}.items():
        np.testing.assert_array_equal(raw.signals[region], arrays[arg])


def test_missing_imaging_data_hdu(good_file, tmp_path):
    path = _rewrite(good_file, tmp_path / "no_data.fits", drop="IMAGING_DATA")
    with pytest.raises(VinciFormatError, match=r"no_data\.fits: HDU IMAGING_DATA is missing"):
        read_vinci_raw(path)


def test_missing_imaging_detector_hdu(good_file, tmp_path):
    path = _rewrite(good_file, tmp_path / "no_det.fits", drop="IMAGING_DETECTOR")
    with pytest.raises(VinciFormatError, match=r"no_det\.fits: HDU IMAGING_DETECTOR is missing"):
        read_vinci_raw(path)


def test_wrong_opd_column_shape(good_file, tmp_path):
    n = _arrays()["pa"].size
    path = _rewrite(good_file, tmp_path / "opd1.fits",
                    data_cols={"OPD": fits.Column("OPD", "1D", unit="m", array=np.zeros(n))})
    with pytest.raises(VinciFormatError,
                       match=r"opd1\.fits: HDU IMAGING_DATA column OPD .*expected .*2 values per row"):
        read_vinci_raw(path)


def test_nan_in_data3_names_column_and_first_row(good_file, tmp_path):
    i1 = _arrays()["i1"].copy()
    i1[[70, 100]] = np.nan
    path = _rewrite(good_file, tmp_path / "nan.fits",
                    data_cols={"DATA3": fits.Column("DATA3", "1E", array=i1)})
    with pytest.raises(VinciFormatError,
                       match=r"nan\.fits: HDU IMAGING_DATA column DATA3 .*row 71 \(frame index 70\)"):
        read_vinci_raw(path)


def test_zero_photometry(good_file, tmp_path):
    n = _arrays()["pa"].size
    path = _rewrite(good_file, tmp_path / "dark.fits",
                    data_cols={"DATA2": fits.Column("DATA2", "1E", array=np.zeros(n))})
    with pytest.raises(VinciFormatError,
                       match=r"dark\.fits: HDU IMAGING_DATA column DATA2 \(REGNAME PB\) has median 0"):
        read_vinci_raw(path)
    assert read_vinci_raw(path, check_photometry=False).signals["PB"].max() == 0.0


def test_missing_data_column(good_file, tmp_path):
    path = _rewrite(good_file, tmp_path / "no4.fits", data_cols={"DATA4": None})
    with pytest.raises(VinciFormatError, match=r"no4\.fits: HDU IMAGING_DATA has no column DATA4"):
        read_vinci_raw(path)


def test_missing_file_and_not_fits(tmp_path):
    with pytest.raises(VinciFileNotFoundError, match="not found"):
        read_vinci_raw(tmp_path / "absent.fits")
    with pytest.raises(FileNotFoundError):
        read_vinci_raw(tmp_path / "absent.fits")
    bad = tmp_path / "text.fits"
    bad.write_text("this is not a FITS file\n" * 100)
    with pytest.raises(VinciFormatError, match=r"text\.fits: not a readable FITS file"):
        read_vinci_raw(bad)


def test_writer_rejects_bad_arguments_and_leaves_no_file(tmp_path):
    dest = tmp_path / "out.fits"
    arrays = _arrays()
    arrays["opd_m"] = arrays["opd_m"][:, 0]
    with pytest.raises(VinciFormatError, match="opd_m has shape"):
        write_vinci_raw(dest, VinciFrames(**arrays), header=_header())
    arrays = _arrays()
    arrays["i2"][5] = np.inf
    with pytest.raises(VinciFormatError, match="i2 has a non-finite value at frame 5"):
        write_vinci_raw(dest, VinciFrames(**arrays), header=_header())
    header = _header()
    del header["FT_STATUS"]
    with pytest.raises(VinciFormatError, match="missing required keys.*FT_STATUS"):
        write_vinci_raw(dest, VinciFrames(**_arrays()), header=header)
    with pytest.raises(VinciFormatError, match="stepping_phase spans"):
        write_vinci_raw(dest, VinciFrames(**_arrays()), header=_header(FRAMES_PER_SCAN=32))
    assert list(tmp_path.iterdir()) == []


def test_failed_write_leaves_no_partial_file(tmp_path, monkeypatch):
    dest = tmp_path / "out.fits"
    write_vinci_raw(dest, VinciFrames(**_arrays()), header=_header())
    before = dest.read_bytes()

    def broken_writeto(self, name, *args, **kwargs):
        with open(name, "wb") as fh:
            fh.write(b"SIMPLE  =   T" + b" " * 100)  # partial content, then the disk "fails"
        raise OSError("disk full")

    monkeypatch.setattr(vinci_fits.fits.HDUList, "writeto", broken_writeto)
    with pytest.raises(OSError, match="disk full"):
        write_vinci_raw(dest, VinciFrames(**_arrays(seed=1)), header=_header())
    with pytest.raises(OSError, match="disk full"):
        write_vinci_raw(tmp_path / "new.fits", VinciFrames(**_arrays()), header=_header())
    assert dest.read_bytes() == before  # the previous file is intact
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out.fits"]  # no temporary, no partial new.fits


def test_array_geometry_station_offsets_round_trip(tmp_path):
    path = tmp_path / "geo.fits"
    xyz = [[38.347, 29.129, -31.807], [82.754, 55.907, -54.350]]
    write_vinci_raw(path, VinciFrames(**_arrays()), header=_header(),
                    array_geometry=ArrayGeometry(tel_name=["SID1", "SID2"], sta_name=["E0", "G0"],
                                                 diameter_m=[0.4, 0.4], staxyz_m=xyz))
    with fits.open(path) as hdul:
        np.testing.assert_array_equal(hdul["ARRAY_GEOMETRY"].data["STAXYZ"], xyz)
        assert hdul["ARRAY_GEOMETRY"].columns["STAXYZ"].unit == "m"
    raw = read_vinci_raw(path)
    assert raw.sky_sources == () and raw.tartyp is None
    with pytest.raises(VinciFormatError, match="staxyz_m"):
        write_vinci_raw(path, VinciFrames(**_arrays()), header=_header(),
                        array_geometry=ArrayGeometry(tel_name=["A", "B"], sta_name=["E0", "G0"], staxyz_m=[1.0, 2.0]))


def test_reader_messages_end_with_the_cure(good_file, tmp_path):
    path = _rewrite(good_file, tmp_path / "no4.fits", data_cols={"DATA4": None})
    with pytest.raises(VinciFormatError, match=r"no4\.fits: HDU IMAGING_DATA has no column DATA4.*made by no rule: "
                                               r"the cure is fixing the file"):
        read_vinci_raw(path)
    case = tmp_path / "results" / "cases" / "ut_pair" / "vinci.fits"
    case.parent.mkdir(parents=True)
    _rewrite(good_file, case, data_cols={"DATA4": None})
    with pytest.raises(VinciFormatError, match=r"has no column DATA4;.*rule vinci_fits \(results/cases/ut_pair/"
                                               r"vinci\.fits\): rerun it with `snakemake --forcerun vinci_fits`"):
        read_vinci_raw(case)
    with pytest.raises(VinciFileNotFoundError, match=r"not found: .*absent.fits \[.*made by no rule"):
        read_vinci_raw(tmp_path / "absent.fits")
