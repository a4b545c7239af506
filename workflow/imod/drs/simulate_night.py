"""A simulated VINCI night with a known answer: targets of known uniform-disk diameter, calibrators, drifting T².

Each file is a batch of scans of one star on a real VLTI baseline (default U1-U3, station table
data/vlti_stations.csv), whose projection changes with hour angle (:func:`imod.geometry.baseline_geometry`). The
fringes are those of the test generator (tests/conftest.py): sawtooth scans, white-light fringe at a random
offset, κ matrix, photometry with 20 % rms fluctuations below 20 Hz, Poisson noise, frames sampled instantaneously;
here the coherent term is polychromatic with the star's uniform-disk visibility per channel
(:func:`imod.vinci.synthesis.uniform_disk_visibility`) weighted by the band's spectral density
(:func:`imod.drs.fourier.band_spectrum`), times √T²(t). Then μ² = T²(t) V²_broad, V²_broad =
:func:`imod.drs.calibration.uniform_disk_vis2_broadband`, the DRS's model. The transfer function drifts:
T²(t) = T0 + slope (t − t_mid) + A sin(2π (t − t_mid) / P).

Files are written with :func:`imod.vinci.fits.write_vinci_raw`, the sheet ``observations.csv`` beside them, and
``truth.json`` (true diameters, V², T² per file). CLI: ``python -m imod.drs.simulate_night data/nights/<name>``.
"""

from __future__ import annotations

import argparse
import csv
import io
import json
import os
from collections.abc import Sequence
from pathlib import Path

import numpy as np
from astropy import units as u
from astropy.time import Time

from imod.config.stations import load_station_table
from imod.drs.calibration import uniform_disk_vis2_broadband
from imod.drs.fourier import band_spectrum
from imod.geometry import baseline_geometry
from imod.io.atomic import atomic_path
from imod.vinci.fits import ArrayGeometry, VinciFrames, write_vinci_raw
from imod.vinci.synthesis import uniform_disk_visibility

#: VLTI array centre (ESO VisCalc, data/vlti_stations.csv header) [deg].
LATITUDE_DEG, LONGITUDE_DEG = -24.62794830, -70.40479659

#: Default stars: (name, role, UD diameter [mas], its 1-sigma error [mas], hour-angle offset of RA from the
#: night's mid-LST [h], declination [deg]). Targets resolved on U1-U3 (V² ~ 0.4-0.9), calibrators nearly not.
DEFAULT_STARS = (
    ("SIM_TGT_A", "target", 1.30, 0.0, -1.5, -40.0),
    ("SIM_TGT_B", "target", 2.10, 0.0, 1.0, -20.0),
    ("SIM_TGT_C", "target", 2.90, 0.0, 2.0, -55.0),
    ("SIM_CAL_1", "calibrator", 0.60, 0.05, -1.0, -35.0),
    ("SIM_CAL_2", "calibrator", 0.90, 0.06, 1.5, -30.0),
)

#: Default observing sequence (names of DEFAULT_STARS): calibrators bracket every target.
DEFAULT_SEQUENCE = ("SIM_CAL_1", "SIM_TGT_A", "SIM_CAL_2", "SIM_TGT_B", "SIM_CAL_1", "SIM_TGT_C", "SIM_CAL_2",
                    "SIM_TGT_A", "SIM_CAL_1", "SIM_TGT_B", "SIM_CAL_2", "SIM_TGT_C", "SIM_CAL_1")

_FS_HZ, _SPEED_M_S, _N_FRAMES = 800.0, 352e-6, 512   # tests/conftest.py: 5 frames per fringe at 2.2 µm
_KAPPA = {"I1_PA": 0.52, "I1_PB": 0.47, "I2_PA": 0.49, "I2_PB": 0.53}


def transfer_function(hours: np.ndarray, *, t0: float = 0.75, slope_per_h: float = -0.02,
                      amplitude: float = 0.006, period_h: float = 8.0) -> np.ndarray:
    """The simulated T² at ``hours`` from the middle of the night.

    Parameters
    ----------
    hours : ndarray
        Time from the middle of the night [h].
    t0 : float
        T² at mid-night.
    slope_per_h : float
        Linear drift [1/h].
    amplitude, period_h : float
        Slow sinusoid: amplitude (dimensionless) and period [h].

    Returns
    -------
    ndarray
        T² (dimensionless), the shape of ``hours``.
    """
    h = np.asarray(hours, dtype=np.float64)
    return t0 + slope_per_h * h + amplitude * np.sin(2 * np.pi * h / period_h)


def _lowpass_unit_noise(rng: np.random.Generator, n: int, fmax_hz: float) -> np.ndarray:
    spec = np.fft.rfft(rng.standard_normal(n))
    f = np.fft.rfftfreq(n, 1 / _FS_HZ)
    spec[(f > fmax_hz) | (f == 0)] = 0
    g = np.fft.irfft(spec, n)
    return g / g.std()


def _frames(rng: np.random.Generator, mjd0: float, n_scans: int, amplitude: np.ndarray, sigma: np.ndarray,
            flux_adu: float) -> VinciFrames:
    """Frames of one batch; ``amplitude`` (n_chan,) = √T² s_c Δσ V_c (coherent-term weight per channel)."""
    nf = n_scans * _N_FRAMES
    t = np.arange(nf) / _FS_HZ
    frame = np.arange(nf) % _N_FRAMES
    x = (frame - _N_FRAMES / 2) * _SPEED_M_S / _FS_HZ
    opd = x - rng.uniform(-30e-6, 30e-6, n_scans)[np.arange(nf) // _N_FRAMES]
    gamma = np.empty(nf)
    for s in range(0, nf, 16384):
        gamma[s:s + 16384] = np.cos(2 * np.pi * np.outer(opd[s:s + 16384], sigma)) @ amplitude
    pa = flux_adu * np.clip(1 + 0.2 * _lowpass_unit_noise(rng, nf, 20.0), 0.2, None)
    pb = 0.9 * flux_adu * np.clip(1 + 0.2 * _lowpass_unit_noise(rng, nf, 20.0), 0.2, None)
    k = _KAPPA
    i1 = k["I1_PA"] * pa + k["I1_PB"] * pb + 2 * np.sqrt(k["I1_PA"] * k["I1_PB"] * pa * pb) * gamma
    i2 = k["I2_PA"] * pa + k["I2_PB"] * pb - 2 * np.sqrt(k["I2_PA"] * k["I2_PB"] * pa * pb) * gamma
    sig = {n: rng.poisson(np.clip(v, 0, None)).astype(float) for n, v in
           {"PA": pa, "PB": pb, "I1": i1, "I2": i2}.items()}
    localopd = np.stack([0.5 * x, -0.5 * x], axis=1)
    return VinciFrames(pa=sig["PA"], pb=sig["PB"], i1=sig["I1"], i2=sig["I2"], time_mjd=mjd0 + t / 86400.0,
                       exptime_s=1 / _FS_HZ, opd_m=localopd + 10.0, localopd_m=localopd, stepping_phase=frame + 1)


def simulate_night(out_dir: str | os.PathLike, *, stars: Sequence[tuple] = DEFAULT_STARS,
                   sequence: Sequence[str] = DEFAULT_SEQUENCE, stations: tuple[str, str] = ("U1", "U3"),
                   station_table: str | os.PathLike = "data/vlti_stations.csv", date: str = "2003-02-15",
                   start_utc_h: float = 3.0, step_min: float = 30.0, n_scans: int = 12, flux_adu: float = 5e3,
                   band: tuple[float, float, str] = (2.0e-6, 2.4e-6, "flat_wavelength"), n_channels: int = 48,
                   seed: int = 20031, telescope_diameter_m: float = 8.2) -> dict:
    """Write a simulated night: raw VINCI files, ``observations.csv`` and ``truth.json`` in ``out_dir``.

    Parameters
    ----------
    out_dir : path-like
        Night directory (created).
    stars : sequence of tuple
        (name, role, UD diameter [mas], diameter error [mas], RA offset from mid-night LST [h], Dec [deg]).
    sequence : sequence of str
        Star names in observing order; one file each, ``step_min`` apart.
    stations : tuple of 2 str
        Baseline stations (rows of the station table).
    station_table : path-like
        Station table CSV (local E/N/U [m]).
    date : str
        UTC date of the night, ISO (YYYY-MM-DD).
    start_utc_h : float
        UTC of the first file [h].
    step_min : float
        Time between files [min].
    n_scans : int
        Scans per file (512 frames each at 800 Hz).
    flux_adu : float
        Mean P_A per frame [adu].
    band : tuple (band_min_m, band_max_m, band_shape)
        Band edges [m] and spectral density shape (match ``drs.band_min_m``/``band_max_m``/``band_shape``).
    n_channels : int
        Spectral channels of the polychromatic fringes.
    seed : int
        Seed of every random draw (file k uses ``seed + k``).
    telescope_diameter_m : float
        Aperture diameter written in ``ARRAY_GEOMETRY`` [m].

    Returns
    -------
    dict
        The truth (also ``truth.json``): ``files`` (per file: ``file``, ``object``, ``role``, ``mjd`` [d],
        ``baseline_m`` [m], ``vis2_true``, ``t2_true``, ``mu2_true``), ``stars`` (name -> diameter, role).
    """
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    table = load_station_table(station_table)
    enu = np.array([[table[s]["E_m"], table[s]["N_m"], table[s].get("U_m", 0.0)] for s in stations])
    info = {s[0]: s for s in stars}
    t_start = Time(f"{date}T00:00:00", scale="utc") + start_utc_h * u.hour
    hours = np.arange(len(sequence)) * step_min / 60.0
    t_mid = t_start + 0.5 * hours[-1] * u.hour
    lst_mid_h = t_mid.sidereal_time("mean", longitude=LONGITUDE_DEG * u.deg).to_value(u.hourangle)
    sigma, dens = band_spectrum(band[0], band[1], band[2], n_channels)
    dsig = sigma[1] - sigma[0]
    t2 = transfer_function(hours - 0.5 * hours[-1])
    files, sheet = [], io.StringIO()
    writer = csv.writer(sheet, lineterminator="\n")
    writer.writerow(["file", "role", "object", "uniform_disk_diameter_mas", "uniform_disk_diameter_err_mas"])
    for k, name in enumerate(sequence):
        _, role, diam, diam_err, ra_off_h, dec = info[name]
        ra_deg = float(((lst_mid_h + ra_off_h) % 24.0) * 15.0)
        t_k = t_start + hours[k] * u.hour
        dur_s = n_scans * _N_FRAMES / _FS_HZ
        geo = baseline_geometry(enu, ra_deg, dec, t_k + np.array([0.0, dur_s]) * u.s, latitude_deg=LATITUDE_DEG,
                                longitude_deg=LONGITUDE_DEG)
        pbl, pba = geo["projected_baseline_m"][0], geo["position_angle_deg"][0]
        b_mean = float(pbl.mean())
        vis = uniform_disk_visibility(sigma, b_mean, diam)
        frames = _frames(np.random.default_rng(seed + k), float(t_k.mjd), n_scans,
                         np.sqrt(t2[k]) * dens * dsig * vis, sigma, flux_adu)
        fname = f"VINCI_{k + 1:03d}_{name}.fits"
        header = {"OBJECT": name, "DATE-OBS": t_k.isot, "MJD-OBS": float(t_k.mjd), "RA": ra_deg, "DEC": dec,
                  "STATION1": stations[0], "STATION2": stations[1], "PBL12_START": round(float(pbl[0]), 4),
                  "PBL12_END": round(float(pbl[-1]), 4), "PBLA12_START": round(float(pba[0]), 3),
                  "PBLA12_END": round(float(pba[-1]), 3), "FT_STATUS": "OFF", "FRAME_RATE_HZ": _FS_HZ,
                  "SCAN_SPEED_M_S": _SPEED_M_S, "SCAN_LENGTH_M": _N_FRAMES * _SPEED_M_S / _FS_HZ,
                  "NSCANS": n_scans, "FRAMES_PER_SCAN": _N_FRAMES,
                  "HISTORY": [f"imod.drs.simulate_night seed={seed + k}: UD {diam} mas, T2 {t2[k]:.5f}"]}
        write_vinci_raw(out / fname, frames, header,
                        ArrayGeometry(tel_name=[f"UT_{s}" for s in stations], sta_name=list(stations),
                                      diameter_m=[telescope_diameter_m] * 2))
        b_hdr = 0.5 * (header["PBL12_START"] + header["PBL12_END"])
        v2 = uniform_disk_vis2_broadband(diam, b_hdr, *band)
        files.append({"file": fname, "object": name, "role": role, "mjd": float(t_k.mjd), "baseline_m": b_hdr,
                      "vis2_true": v2, "t2_true": float(t2[k]), "mu2_true": float(t2[k] * v2)})
        writer.writerow([fname, role, name, diam if role == "calibrator" else "", diam_err if role == "calibrator"
                         else ""])
    truth = {"files": files, "stars": {s[0]: {"role": s[1], "diameter_mas": s[2], "diameter_err_mas": s[3]}
                                       for s in stars},
             "band": list(band), "stations": list(stations), "seed": seed}
    for name, text in (("observations.csv", sheet.getvalue()), ("truth.json", json.dumps(truth, indent=1))):
        with atomic_path(out / name) as tmp, open(tmp, "w", encoding="utf-8") as fh:
            fh.write(text)
    return truth


def main(argv: Sequence[str] | None = None) -> int:
    """Command line: ``python -m imod.drs.simulate_night <night dir> [--seed N] [--n-scans N]``.

    Parameters
    ----------
    argv : sequence of str, optional
        Arguments (default ``sys.argv[1:]``).

    Returns
    -------
    int
        Exit status (0).
    """
    p = argparse.ArgumentParser(description="Write a simulated VINCI night (raw files, observations.csv, "
                                            "truth.json)")
    p.add_argument("night_dir")
    p.add_argument("--seed", type=int, default=20031)
    p.add_argument("--n-scans", type=int, default=12)
    p.add_argument("--station-table", default="data/vlti_stations.csv")
    a = p.parse_args(argv)
    truth = simulate_night(a.night_dir, seed=a.seed, n_scans=a.n_scans, station_table=a.station_table)
    print(f"{len(truth['files'])} files written to {a.night_dir}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
