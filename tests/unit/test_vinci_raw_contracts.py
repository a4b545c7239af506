"""The raw VINCI reader's input contracts and tolerances (issues 14 and 15): every bad raw input is refused by one
message naming the file, the value and what was expected (and the cure); what real raw files lack is tolerated.

Bad files are made by writing a good one with :func:`imod.vinci.fits.write_vinci_raw` and editing it with astropy.
"""

from __future__ import annotations

import logging
import time
import tracemalloc

import numpy as np
import pytest
import xarray as xr
from astropy.io import fits

from imod.drs.fourier import Reduction, reduce_batch
from imod.vinci.fits import (
    MAX_ABS_ADU,
    VinciFormatError,
    VinciFrames,
    complete_scan_index,
    read_vinci_raw,
    write_vinci_raw,
)

FPS = 64          # frames per scan of the small files
N_SCANS = 3
RATE_HZ = 800.0
MJD0 = 52685.354309
USER_CURE = "made by no rule: the cure is fixing the file"


def _header(**over):
    hdr = {"OBJECT": "HD 128620", "DATE-OBS": "2003-02-15T08:30:12.345", "MJD-OBS": MJD0, "RA": 219.9, "DEC": -60.8,
           "STATION1": "E0", "STATION2": "G0", "PBL12_START": 15.8, "PBL12_END": 15.7, "PBLA12_START": 71.0,
           "PBLA12_END": 72.5, "FT_STATUS": "OFF", "FRAME_RATE_HZ": RATE_HZ, "SCAN_SPEED_M_S": 352e-6,
           "SCAN_LENGTH_M": FPS * 352e-6 / RATE_HZ, "NSCANS": N_SCANS, "FRAMES_PER_SCAN": FPS}
    hdr.update(over)
    return hdr


def _frames(n_scans=N_SCANS, seed=0):
    rng = np.random.default_rng(seed)
    n = n_scans * FPS
    j = np.arange(n) % FPS
    x = (j - FPS / 2) * 352e-6 / RATE_HZ
    return {"pa": rng.poisson(1000.0, n).astype(float), "pb": rng.poisson(900.0, n).astype(float),
            "i1": rng.poisson(950.0, n).astype(float), "i2": rng.poisson(940.0, n).astype(float),
            "time_mjd": MJD0 + np.arange(n) / RATE_HZ / 86400.0, "exptime_s": np.full(n, 1.0 / RATE_HZ),
            "opd_m": np.stack([np.full(n, 10.5), 12.25 + x], axis=1), "localopd_m": np.stack([np.zeros(n), x], axis=1),
            "stepping_phase": j + 1}


@pytest.fixture
def good(tmp_path):
    path = tmp_path / "VINCI.good.fits"
    write_vinci_raw(path, VinciFrames(**_frames()), _header())
    return path


def _edit(src, dst, *, columns=None, primary=None, data_header=None):
    """Copy ``src`` to ``dst``: IMAGING_DATA ``columns`` {name: array or (array, unit) or None (drop)}, primary and
    IMAGING_DATA header cards {key: value or None (delete)}."""
    with fits.open(src) as hdul:
        out = []
        for hdu in hdul:
            hdu = hdu.copy()
            if hdu.name == "IMAGING_DATA":
                cols = []
                for c in hdu.columns:
                    repl = (columns or {}).get(c.name, c)
                    if repl is None:
                        continue
                    if repl is c:
                        cols.append(fits.Column(c.name, c.format, unit=c.unit, array=hdu.data[c.name]))
                    else:
                        arr, unit = repl if isinstance(repl, tuple) else (repl, c.unit)
                        cols.append(fits.Column(c.name, c.format, unit=unit, array=arr))
                hdu = fits.BinTableHDU.from_columns(cols, header=hdu.header, name="IMAGING_DATA")
                for key, value in (data_header or {}).items():
                    hdu.header.remove(key, ignore_missing=True) if value is None else hdu.header.set(key, value)
            elif isinstance(hdu, fits.PrimaryHDU):
                for key, value in (primary or {}).items():
                    hdu.header.remove(key, ignore_missing=True) if value is None else hdu.header.set(key, value)
            out.append(hdu)
        fits.HDUList(out).writeto(dst)
    return dst


def _fails(path, *fragments, **kw):
    """read_vinci_raw(path) raises VinciFormatError whose message holds the file name and every fragment."""
    with pytest.raises(VinciFormatError) as info:
        read_vinci_raw(path, **kw)
    msg = str(info.value)
    for text in (path.name, *fragments):
        assert text in msg, f"{text!r} not in: {msg}"
    return msg


# ------------------------------------------------------------------------------------------------------ TIME
def test_integer_frame_counter_in_time_is_named(good, tmp_path):
    n = N_SCANS * FPS
    path = _edit(good, tmp_path / "counter.fits", columns={"TIME": np.arange(n, dtype=float)})
    _fails(path, f"TIME = 0 .. {n - 1}, consecutive integers: a frame counter, not MJD",
           f"expected MJD [d] within 1 d of MJD-OBS = {MJD0:.6f}", USER_CURE)


def test_shuffled_time_names_the_first_out_of_order_frame(good, tmp_path):
    t = _frames()["time_mjd"]
    perm = np.random.default_rng(5).permutation(t.size)
    k = int(np.flatnonzero(np.diff(t[perm]) <= 0)[0]) + 1
    path = _edit(good, tmp_path / "shuffled.fits", columns={"TIME": t[perm]})
    _fails(path, f"TIME is not strictly increasing: frame index {k} (row {k + 1})", f"{t[perm][k]:.10f}",
           "expected frames in time order")


def test_reversed_time_refused_at_frame_1(good, tmp_path):
    t = _frames()["time_mjd"]
    path = _edit(good, tmp_path / "reversed.fits", columns={"TIME": t[::-1].copy()})
    _fails(path, "not strictly increasing: frame index 1 (row 2)", f"{t.size - 1} non-increasing step(s)")


def test_time_in_jd_or_far_from_mjd_obs_refused(good, tmp_path):
    t = _frames()["time_mjd"]
    path = _edit(good, tmp_path / "jd.fits", columns={"TIME": t + 2400000.5})
    _fails(path, f"TIME = {t[0] + 2400000.5:.8g} at row 1 (frame index 0)", "within 1 d of MJD-OBS")
    # without MJD-OBS the window is 1950..2100
    path = _edit(good, tmp_path / "nomjd.fits", columns={"TIME": t + 2400000.5}, primary={"MJD-OBS": None},
                 data_header={"MJD-OBS": None})
    _fails(path, "expected MJD [d] in 33282..88069 (1950-2100; the header has no MJD-OBS)")


def test_time_step_must_match_the_frame_rate(good, tmp_path):
    path = _edit(good, tmp_path / "rate.fits", primary={"HIERARCH ESO DET FRAM FREQ": 400.0})
    _fails(path, "TIME steps by 0.00125 s (median)", "1 / DET FRAM FREQ = 1 / 400 Hz = 0.0025 s")


# --------------------------------------------------------------------------------------- frames per scan, sizes
def test_absurd_nreads_fails_fast_without_allocating(good, tmp_path):
    path = _edit(good, tmp_path / "nreads.fits", primary={"HIERARCH ESO DET SCAN NREADS": 10**9},
                 data_header={"MAXSTEP": 10**9})
    tracemalloc.start()
    t0 = time.perf_counter()
    msg = _fails(path, "= 1000000000 frames per scan", f"NAXIS2 = {N_SCANS * FPS} rows",
                 f"expected <= {N_SCANS * FPS}")
    elapsed = time.perf_counter() - t0
    peak = tracemalloc.get_traced_memory()[1]
    tracemalloc.stop()
    assert elapsed < 1.0 and peak < 20e6, (elapsed, peak)
    assert "MAXSTEP" in msg
    # the two keywords disagreeing is itself refused
    path = _edit(good, tmp_path / "disagree.fits", primary={"HIERARCH ESO DET SCAN NREADS": 32})
    _fails(path, "frames per scan disagree", "MAXSTEP': 64", "DET SCAN NREADS': 32")


def test_zero_or_fractional_nreads_refused(good, tmp_path):
    for name, value in (("zero.fits", 0), ("half.fits", 63.5)):
        path = _edit(good, tmp_path / name, primary={"HIERARCH ESO DET SCAN NREADS": value},
                     data_header={"MAXSTEP": None})
        _fails(path, f"primary header keyword ESO DET SCAN NREADS = {value!r} frames per scan",
               "expected a positive integer")


def test_memory_estimate_checked_against_the_cap(good):
    _fails(good, f"NAXIS2 = {N_SCANS * FPS} rows of 14 values", "expected <= max_raw_bytes", max_raw_bytes=10_000)


def test_complete_scan_index_memory_is_linear_in_frames():
    # 200 000 frames of phase 1 with 100 000 frames per scan: the old (starts x frames) index was 160 GB
    tracemalloc.start()
    with pytest.raises(VinciFormatError, match="no complete scan of 100000 frames"):
        complete_scan_index(np.ones(200_000, dtype=np.int64), 100_000)
    assert tracemalloc.get_traced_memory()[1] < 50e6
    tracemalloc.stop()
    sp = np.concatenate([np.arange(1, 9), np.arange(1, 6), np.arange(1, 9), [1, 2]])  # full, short, full, short
    np.testing.assert_array_equal(complete_scan_index(sp, 8), [np.arange(8), np.arange(13, 21)])


def test_truncated_file_names_truncation_and_the_producer_rule(good, tmp_path):
    data = good.read_bytes()
    user = tmp_path / "user_trunc.fits"
    user.write_bytes(data[: len(data) - 5000])
    _fails(user, "truncated or corrupt FITS", "HDU 2 (IMAGING_DATA)", f"the file holds {len(data) - 5000} bytes",
           USER_CURE)
    case = tmp_path / "results" / "cases" / "demo" / "vinci.fits"
    case.parent.mkdir(parents=True)
    case.write_bytes(data[: len(data) - 5000])
    _fails(case, "truncated or corrupt FITS", "made by rule vinci_fits (results/cases/demo/vinci.fits)",
           "`snakemake --forcerun vinci_fits`")
    garbage = tmp_path / "header_cut.fits"
    garbage.write_bytes(data[:1000])
    _fails(garbage, "not a readable FITS file: truncated or corrupt FITS (file size 1000 bytes, not a multiple of "
           "the 2880-byte FITS block", USER_CURE)


def test_non_vinci_fits_image_refused(tmp_path):
    path = tmp_path / "image.fits"
    hdu = fits.PrimaryHDU(np.zeros((16, 16), dtype=np.float32))
    hdu.header["INSTRUME"] = "NACO"
    hdu.writeto(path)
    _fails(path, "not a VINCI raw file: INSTRUME = 'NACO'", "PrimaryHDU", "expected INSTRUME = 'VINCI'")


# ---------------------------------------------------------------------------------------------- OPD, EXPTIME
def test_opd_and_localopd_in_micron_named_as_unit_mix_up(good, tmp_path):
    f = _frames()
    path = _edit(good, tmp_path / "opd_um.fits", columns={"OPD": f["opd_m"] * 1e6, "LOCALOPD": f["localopd_m"] * 1e6})
    _fails(path, "column OPD = [10500000.0", "expected |OPD| <= 300 m", "unit mix-up (µm stored as m)")
    stroke = 63 * 352e-6 / RATE_HZ
    path = _edit(good, tmp_path / "local_um.fits", columns={"LOCALOPD": f["localopd_m"] * 1e6})
    _fails(path, f"LOCALOPD[:,0]-LOCALOPD[:,1] per scan, median of {N_SCANS} scans) is {stroke * 1e6:.6g} m",
           f"DET SCAN LENGTH = {FPS * 352e-6 / RATE_HZ:.6g} m", "a factor ~1e+06: a unit mix-up (µm stored as m)")
    path = _edit(good, tmp_path / "local_mm.fits", columns={"LOCALOPD": f["localopd_m"] * 1e3})
    _fails(path, "a factor ~1e+03: a unit mix-up (mm stored as m)")
    # with neither length nor speed in the header: the 1 µm .. 0.1 m window
    path = _edit(good, tmp_path / "local_um_nohdr.fits", columns={"LOCALOPD": f["localopd_m"] * 1e6},
                 primary={"HIERARCH ESO DET SCAN LENGTH": None, "HIERARCH ESO DET SCAN SPEED": None})
    _fails(path, "expected 1e-06..0.1 m (the header gives no scan length); a unit mix-up: the column in mm (0.02772 m) "
           "or µm (2.772e-05 m) stored as m?")


def test_length_columns_with_a_declared_unit_are_converted(good, tmp_path, caplog):
    f = _frames()
    path = _edit(good, tmp_path / "um_unit.fits", columns={"LOCALOPD": (f["localopd_m"] * 1e6, "um"),
                                                           "OPD": (f["opd_m"] * 1e3, "mm")})
    with caplog.at_level(logging.WARNING, logger="imod.vinci.fits"):
        raw = read_vinci_raw(path)
    np.testing.assert_allclose(raw.localopd_m, f["localopd_m"], rtol=1e-12, atol=1e-18)
    np.testing.assert_allclose(raw.opd_m, f["opd_m"], rtol=1e-12)
    assert "column LOCALOPD in 'um': converted to m" in caplog.text
    path = _edit(good, tmp_path / "furlong.fits", columns={"LOCALOPD": (f["localopd_m"], "furlong")})
    _fails(path, "column LOCALOPD has TUNIT 'furlong'; expected a length unit")


def test_exptime_zero_or_longer_than_a_frame_refused(good, tmp_path):
    n = N_SCANS * FPS
    path = _edit(good, tmp_path / "exp0.fits", columns={"EXPTIME": np.zeros(n)})
    _fails(path, "column EXPTIME = 0 s at row 1 (frame index 0)", f"{n} such frame(s); expected > 0 s")
    path = _edit(good, tmp_path / "exp2.fits", columns={"EXPTIME": np.full(n, 2.0 / RATE_HZ)})
    _fails(path, "EXPTIME = 0.0025 s at row 1", "exceeds the frame period 1 / DET FRAM FREQ = 1 / 800 Hz")


# ---------------------------------------------------------------------------------------------------- DATA
def test_absurd_and_nan_data_samples_named_with_their_frame(good, tmp_path):
    i1 = _frames()["i1"].copy()
    i1[70] = 3e38
    path = _edit(good, tmp_path / "huge.fits", columns={"DATA3": i1})
    _fails(path, "column DATA3 (REGNAME I1) = 3e+38 adu at row 71 (frame index 70)",
           f"expected |value| <= {MAX_ABS_ADU:g} adu")
    i1[70] = np.nan
    path = _edit(good, tmp_path / "nan.fits", columns={"DATA3": i1})
    _fails(path, "column DATA3 has a non-finite value [nan] (NaN/inf) at row 71 (frame index 70)",
           "expected finite numbers")


# ------------------------------------------------------------------------------------ tolerated absences
def test_missing_optional_columns_tolerated_and_required_ones_named(good, tmp_path, caplog):
    ref = read_vinci_raw(good)
    path = _edit(good, tmp_path / "bare.fits", columns={"TARTYP": None, "STEPPING_PHASE": None, "EXPTIME": None,
                                                        "OPD": None})
    with caplog.at_level(logging.WARNING, logger="imod.vinci.fits"):
        raw = read_vinci_raw(path)
    for text in ("bare.fits: HDU IMAGING_DATA has no TARTYP column: all 192 frames taken as target frames",
                 "no STEPPING_PHASE column: scans of 64", "no EXPTIME column", "no OPD column"):
        assert text in caplog.text, text
    np.testing.assert_array_equal(raw.scan_frame_index, ref.scan_frame_index)
    np.testing.assert_array_equal(raw.stepping_phase, ref.stepping_phase)
    np.testing.assert_allclose(raw.exptime_s, ref.exptime_s, rtol=1e-7)
    assert np.isnan(raw.opd_m).all() and raw.tartyp is None
    path = _edit(good, tmp_path / "nolocal.fits", columns={"LOCALOPD": None})
    _fails(path, "HDU IMAGING_DATA has no column LOCALOPD")
    path = _edit(good, tmp_path / "nosp.fits", columns={"STEPPING_PHASE": None}, data_header={"MAXSTEP": None},
                 primary={"HIERARCH ESO DET SCAN NREADS": None})
    _fails(path, "no column STEPPING_PHASE and the headers give no frames per scan")


def _reduction(**kw):
    return Reduction.from_config({"band_shape": "flat_wavenumber", "seed": 0, "photometry_cutoff_hz": None, **kw})


def _write(path, raw, *, tartyp=None, keep=None):
    """Write frames ``keep`` of the VinciRaw ``raw`` (512-frame scans of the conftest generator)."""
    keep = np.arange(raw.time_mjd.size) if keep is None else keep
    s = raw.signals
    header = _header(**{"MJD-OBS": float(raw.time_mjd[keep[0]]), "SCAN_LENGTH_M": 512 * 0.44e-6,
                        "FRAMES_PER_SCAN": 512, "NSCANS": 1})
    write_vinci_raw(path, VinciFrames(pa=s["PA"][keep], pb=s["PB"][keep], i1=s["I1"][keep], i2=s["I2"][keep],
                                      time_mjd=raw.time_mjd[keep], exptime_s=raw.exptime_s[keep],
                                      opd_m=raw.opd_m[keep], localopd_m=raw.localopd_m[keep],
                                      stepping_phase=raw.stepping_phase[keep],
                                      tartyp=None if tartyp is None else tartyp[keep]), header)
    return path


def test_missing_tartyp_reduces_like_the_file_with_it(make_scans, tmp_path, caplog):
    raw, _ = make_scans(n_scans=4, vis2=0.6, seed=3)
    with_tt = _write(tmp_path / "with.fits", raw)
    without = _edit(with_tt, tmp_path / "without.fits", columns={"TARTYP": None})
    with caplog.at_level(logging.WARNING, logger="imod.vinci.fits"):
        back = read_vinci_raw(without)
    assert "without.fits: HDU IMAGING_DATA has no TARTYP column" in caplog.text
    a, b = reduce_batch(read_vinci_raw(with_tt), _reduction()), reduce_batch(back, _reduction())
    assert int(b.n_accepted) == 4 and abs(float(b.vis2) - 0.6) < 0.05
    np.testing.assert_array_equal(a.mu2.values, b.mu2.values)


def _with_sky(raw, n_sky, seed=1):
    """``raw`` with ``n_sky`` sky frames (Poisson, 40-55 adu) before its first frame, 1/800 s apart."""
    rng = np.random.default_rng(seed)
    levels = {"PA": 40.0, "PB": 45.0, "I1": 50.0, "I2": 55.0}
    t0 = raw.time_mjd[0] - np.arange(n_sky, 0, -1) / RATE_HZ / 86400.0
    cat = {k: np.concatenate([rng.poisson(levels[k], n_sky) + 0.0, v + levels[k]]) for k, v in raw.signals.items()}
    pad = np.zeros((n_sky, 2))
    from imod.vinci.fits import VinciRaw

    return VinciRaw(signals=cat, time_mjd=np.concatenate([t0, raw.time_mjd]),
                    exptime_s=np.concatenate([np.full(n_sky, raw.exptime_s[0]), raw.exptime_s]),
                    opd_m=np.concatenate([pad + 10.0, raw.opd_m]), localopd_m=np.concatenate([pad, raw.localopd_m]),
                    stepping_phase=np.concatenate([np.arange(n_sky) % 512 + 1, raw.stepping_phase]),
                    header=raw.header, frames_per_scan=512, tartyp=np.array(["S"] * n_sky + ["T"] * raw.time_mjd.size))


def test_sky_in_a_separate_file_reduces_exactly_as_in_the_same_file(make_scans, tmp_path):
    raw, _ = make_scans(n_scans=4, vis2=0.5, seed=7)
    full = _with_sky(raw, 1024)
    n_sky = 1024
    tt = np.asarray(full.tartyp)
    same = _write(tmp_path / "same.fits", full, tartyp=tt)
    target = _write(tmp_path / "target.fits", full, tartyp=tt, keep=np.arange(n_sky, tt.size))
    sky = _write(tmp_path / "sky.fits", full, tartyp=tt, keep=np.arange(n_sky))
    sky_plain = _edit(sky, tmp_path / "sky_no_tartyp.fits", columns={"TARTYP": None, "STEPPING_PHASE": None})
    one = read_vinci_raw(same)
    for sky_file in (sky, sky_plain):
        two = read_vinci_raw(target, sky=[sky_file])
        assert two.sky_sources == (str(sky_file),) and two.frames_of_type("S").size == n_sky
        for bias in ("fit", "background"):
            a, b = reduce_batch(one, _reduction(bias_method=bias)), reduce_batch(two, _reduction(bias_method=bias))
            assert b.attrs["background_frames"] == n_sky
            np.testing.assert_array_equal(a.attrs["background_adu"], b.attrs["background_adu"])
            np.testing.assert_array_equal(a.mu2.values, b.mu2.values)
            assert float(a.vis2) == float(b.vis2)
    assert read_vinci_raw(target, sky=[sky]).frames_of_type("S").size == n_sky  # old call without sky: no S frames
    assert read_vinci_raw(target).frames_of_type("S").size == 0


def test_sky_file_of_another_night_or_exposure_refused(make_scans, tmp_path):
    raw, _ = make_scans(n_scans=2, vis2=0.5, seed=8)
    full = _with_sky(raw, 600)
    tt = np.asarray(full.tartyp)
    target = _write(tmp_path / "target.fits", full, tartyp=tt, keep=np.arange(600, tt.size))
    sky = _write(tmp_path / "sky.fits", full, tartyp=tt, keep=np.arange(600))
    mjd_late = float(full.time_mjd[0] + 3.0)
    late = _edit(sky, tmp_path / "sky_late.fits", columns={"TIME": full.time_mjd[:600] + 3.0},
                 primary={"MJD-OBS": mjd_late}, data_header={"MJD-OBS": mjd_late})
    with pytest.raises(VinciFormatError, match=r"sky_late\.fits: sky frames up to 3\.0\d+ d from the target file .*"
                                               r"target\.fits.*expected the same night .*made by no rule"):
        read_vinci_raw(target, sky=[late])
    short = _edit(sky, tmp_path / "sky_short.fits", columns={"EXPTIME": np.full(600, 0.5 / RATE_HZ)})
    with pytest.raises(VinciFormatError, match=r"sky_short\.fits: sky EXPTIME = 0\.000625 s .*expected the same "
                                               "exposure"):
        read_vinci_raw(target, sky=[short])


# ------------------------------------------------------------------------------------------------- STAXYZ
def test_pipeline_raw_file_carries_station_offsets_from_the_table(repo_root):
    from imod.config.stations import load_station_table
    from imod.pipeline.vinci import _staxyz

    table = load_station_table(repo_root / "data/vlti_stations.csv")
    names = ["E0", "G0", "H0"]
    geo = xr.Dataset({"station_enu": (("arm", "axis3"), [[table[s][k] for k in ("E_m", "N_m", "U_m")]
                                                         for s in names])},
                     coords={"station": ("arm", np.array(names, dtype=object))})
    xyz = np.array(_staxyz(geo, [0, 2], None, None))
    assert xyz.shape == (2, 3) and np.all(np.abs(xyz) > 1.0)           # real offsets, not the zeros of the stub
    enu = geo["station_enu"].values
    # a rotation: lengths and the E0-H0 baseline are kept
    np.testing.assert_allclose(np.linalg.norm(xyz, axis=1), np.linalg.norm(enu[[0, 2]], axis=1), rtol=1e-12)
    np.testing.assert_allclose(np.linalg.norm(xyz[1] - xyz[0]), np.linalg.norm(enu[2] - enu[0]), rtol=1e-12)
    # U = 0 stations: Z = cos(lat) N at the VLTI latitude -24.628 deg
    np.testing.assert_allclose(xyz[:, 2], np.cos(np.radians(-24.62794830)) * enu[[0, 2], 1], rtol=1e-12)


def test_corrupt_data_caught_by_the_datasum(good, tmp_path):
    summed = tmp_path / "summed.fits"
    with fits.open(good) as hdul:
        hdul.writeto(summed, checksum=True)
    assert read_vinci_raw(summed).n_scans == N_SCANS                    # intact: the DATASUM matches
    data = bytearray(summed.read_bytes())
    with fits.open(summed) as hdul:
        start = hdul["IMAGING_DATA"].fileinfo()["datLoc"]
    data[start + 100] ^= 0x01                                           # one flipped bit in the table
    corrupt = tmp_path / "corrupt.fits"
    corrupt.write_bytes(bytes(data))
    _fails(corrupt, "truncated or corrupt FITS: HDU IMAGING_DATA data do not match its DATASUM", USER_CURE)


def test_png_at_a_fits_path_named_as_png(tmp_path):
    from imod.vinci.fits import VinciFormatError, read_vinci_raw

    p = tmp_path / "obs.fits"
    p.write_bytes(b"\x89PNG\r\n\x1a\n" + bytes(5000))
    with pytest.raises(VinciFormatError, match=r"obs\.fits: not a readable FITS file: it is a PNG image, not FITS"):
        read_vinci_raw(p)
