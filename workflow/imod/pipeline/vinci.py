"""Pipeline stages ``vinci`` and ``vinci_fits``: VINCI scans of a batch and its raw FITS file."""

from __future__ import annotations

import numpy as np
import xarray as xr

from imod.io.netcdf import var, with_time_origin
from imod.optics.pupil import field_from_dataset
from imod.progress import Progress


def _pair_index(geometry: xr.Dataset, beams) -> int:
    """Index of the baseline of the two VINCI beams in the geometry's baseline axis."""
    pairs = list(zip(geometry["baseline_arm1"].values.tolist(), geometry["baseline_arm2"].values.tolist(),
                     strict=True))
    return pairs.index((min(beams), max(beams)))


def _apertures(pupil_fields: list[xr.Dataset], telescopes: list[dict]) -> list:
    """Per-arm :class:`~imod.vinci.instrument.Aperture` from the pupil-field artefacts and the telescope configs."""
    from imod.vinci.instrument import Aperture

    out = []
    for f, t in zip(pupil_fields, telescopes, strict=True):
        field, x_m = field_from_dataset(f)[:2]
        out.append(Aperture(aperture_diameter_m=t["aperture_diameter_m"],
                            central_obscuration_ratio=t["central_obscuration_ratio"], field=field, x_m=x_m,
                            angular_magnification=float(f.attrs["angular_magnification"])))
    return out


def _beam_paths(closed_loop: xr.Dataset, disturbances: xr.Dataset, start: int):
    """:class:`~imod.vinci.synthesis.BeamPaths` of the closed loop (with the beam state of the integrated model)."""
    from imod.vinci.synthesis import BeamPaths

    rate = float(closed_loop.attrs["simulation_rate_hz"])
    tilt = disturbances["tilt"].values
    aberrations = {}
    if "beam_state_closed_loop" in closed_loop:
        # integrated model: the time-dependent pupil fields E_i(x) exp(j k sum_j z_ij(t) Z_j(x)) with the pupil
        # motion (dv, dw) come from the closed-loop beam state; its Z2/Z3 carry the residual tilt (atmosphere +
        # structure - tip/tilt correction, incl. the non-common path after the Coude focus), so the on-sky tilt
        # input is zero here
        z = closed_loop["beam_state_closed_loop"]
        labels = [str(s) for s in z["beam_state"].values]
        noll = [int(s[1:]) for s in labels if s.startswith("Z") and s[1:].isdigit() and int(s[1:]) >= 2]
        rows = [labels.index(f"Z{j}") for j in noll]
        zv = z.values
        aberrations = {"zernike_opd_m": [zv[i][rows] for i in range(zv.shape[0])], "zernike_noll": noll,
                       "pupil_shift_m": zv[:, [labels.index("dv"), labels.index("dw")]]}
        # the atmosphere beyond Z<max_noll>: the residual of the same phase screens (imod.atmosphere.phasescreen)
        from imod.pipeline.disturbances import screen_residuals

        aberrations["screen_residual"] = screen_residuals(disturbances)
        tilt = np.zeros_like(tilt)
    return BeamPaths(opd_m=closed_loop["path_opd"].values, tilt_rad=tilt, simulation_rate_hz=rate,
                     start_index=start, **aberrations)


def vinci_stage(closed_loop: xr.Dataset, disturbances: xr.Dataset, geometry: xr.Dataset,
                pupil_fields: list[xr.Dataset], *, vinci: dict, source: dict, telescopes: list[dict],
                warmup_s: float) -> xr.Dataset:
    """VINCI scans of the batch from the closed-loop paths, the tilts and the static pupil fields."""
    from imod.photometry import Source
    from imod.vinci.instrument import Instrument
    from imod.vinci.synthesis import synthesize_scans, vinci_dataset

    instrument = Instrument.from_config(vinci)
    a, b = instrument.beams
    start = int(round(warmup_s * float(closed_loop.attrs["simulation_rate_hz"])))
    baseline = float(geometry["projected_baseline"].values[_pair_index(geometry, (a, b))].mean())
    progress = Progress("vinci")
    paths = _beam_paths(closed_loop, disturbances, start)
    progress.start(f"{instrument.n_scans} scans of {instrument.frames_per_scan} frames, beams {a} and {b}, "
                   f"baseline {baseline:.1f} m, {'exact' if any(paths.exact_coupling) else 'tilt-table'}"
                   " coupling")
    res = synthesize_scans(paths, instrument, _apertures(pupil_fields, telescopes), Source.from_config(source),
                           baseline_m=baseline)
    stations = tuple(str(s) for s in geometry["station"].values[[a, b]])
    ds = vinci_dataset(res, instrument, start_time_s=warmup_s, stations=stations)
    ds.attrs["projected_baseline_m"] = baseline
    ds.attrs["coupling_screen_residual"] = int("screen_strip_opd" in disturbances
                                               and "beam_state_closed_loop" in closed_loop)
    ds.attrs["fringe_tracking"] = int(closed_loop.attrs.get("fringe_tracking", 0))
    ds["delay_line_opd"] = var(
        closed_loop["delay_line_opd"].values[[a, b]][:, start:start + ds.sizes["frame"] * res["sub_samples"]]
        .reshape(2, ds.sizes["frame"], res["sub_samples"]).mean(axis=2).T,
        ("frame", "beam"), "m", "delay-line OPD correction (frame mean, geometric delay removed)")
    progress.finish(f"{ds.sizes['frame']} frames of {instrument.n_scans} scans")
    return with_time_origin(ds, geometry.attrs.get("date_obs"))      # frame times: seconds since the batch start


def _fits_header(vinci: xr.Dataset, geometry: xr.Dataset, t0, mjd: np.ndarray, *, source: dict, stations: list[str],
                 telescopes: list[str], fringe_tracking: bool, atmosphere: dict, case: str) -> dict:
    """Primary-header values of the raw VINCI file (see :func:`imod.vinci.fits.write_vinci_raw`)."""
    from astropy import units as u

    from imod import __version__
    from imod.atmosphere.spectra import coherence_time_s, r0_at_wavelength
    from imod.photometry import Source

    src = Source.from_config(source)
    beams = list(vinci.attrs["beam_arms"])
    t = vinci["time"].values
    ib = _pair_index(geometry, beams)
    pbl = geometry["projected_baseline"].values[ib]
    pba = geometry["position_angle"].values[ib]
    r0_500 = r0_at_wavelength(atmosphere["r0_m"], atmosphere["r0_wavelength_m"], 500e-9)
    frames = int(vinci.attrs["frames_per_scan"])
    return {
        "OBJECT": src.name, "DATE-OBS": (t0 + (t[0] - 0.5 / vinci.attrs["frame_rate_hz"]) * u.s).isot,
        "MJD-OBS": float(mjd[0]), "RA": src.ra_deg, "DEC": src.dec_deg,
        "STATION1": stations[beams[0]], "STATION2": stations[beams[1]],
        "PBL12_START": round(float(pbl[0]), 4), "PBL12_END": round(float(pbl[-1]), 4),
        "PBLA12_START": round(float(pba[0]), 3), "PBLA12_END": round(float(pba[-1]), 3),
        "ALT_DEG": round(float(geometry["altitude"].values[0]), 3),
        "AZ_DEG": round(float(geometry["azimuth"].values[0]), 3),
        "T1NAME": f"{telescopes[beams[0]]}_{stations[beams[0]]}",
        "T2NAME": f"{telescopes[beams[1]]}_{stations[beams[1]]}",
        "FRNG_FREQ_HZ": round(float(vinci.attrs["scan_speed_m_s"]) / 2.2e-6, 3),
        "FT_STATUS": "ON" if fringe_tracking else "OFF", "FRAME_RATE_HZ": float(vinci.attrs["frame_rate_hz"]),
        "SCAN_SPEED_M_S": float(vinci.attrs["scan_speed_m_s"]),
        "SCAN_LENGTH_M": float(vinci.attrs["scan_speed_m_s"] * frames / vinci.attrs["frame_rate_hz"]),
        "NSCANS": int(vinci.attrs["n_scans"]), "FRAMES_PER_SCAN": frames,
        "SEEING_ARCSEC": round(float(0.98 * 500e-9 / r0_500 * 206264.806), 3),
        "TAU0_S": round(float(coherence_time_s(r0_500, atmosphere["wind_speed_m_s"])), 6),
        "HISTORY": [f"simulated by imod {__version__}, case {case}"],
    }


def _staxyz(geometry: xr.Dataset, beams: list[int], latitude_deg: float | None,
            longitude_deg: float | None) -> list[list[float]]:
    """``STAXYZ`` [m] of the two VINCI stations: their East/North/Up offsets from the station table
    (``geometry['station_enu']``, read from ``array.station_table`` by the geometry stage) rotated to geocentric
    offsets from the array centre (OIFITS 2, Duvert, Young & Hummel 2017, A&A 597, A8)."""
    from imod.config.stations import station_staxyz_m

    names = [str(geometry["station"].values[arm]) for arm in beams]
    enu = geometry["station_enu"].values[beams]
    table = {name: {"E_m": float(e), "N_m": float(n), "U_m": float(u)} for name, (e, n, u) in zip(names, enu,
                                                                                                 strict=True)}
    site = {k: v for k, v in (("latitude_deg", latitude_deg), ("longitude_deg", longitude_deg)) if v is not None}
    return station_staxyz_m(names, table, **site)


def vinci_fits_stage(path: str, vinci: xr.Dataset, geometry: xr.Dataset, closed_loop: xr.Dataset, *,
                     source: dict, observation: dict, stations: list[str], telescopes: list[str],
                     aperture_diameters_m: list[float], fringe_tracking: bool, atmosphere: dict, case: str,
                     latitude_deg: float | None = None, longitude_deg: float | None = None) -> None:
    """Write the raw VINCI FITS file of the batch (our VINCI layout).

    Parameters
    ----------
    path : str
        The raw file to write (``results/cases/<case>/vinci.fits``).
    vinci, geometry, closed_loop : xarray.Dataset
        The batch's scans (``vinci.nc``), the array geometry (``geometry.nc``: station East/North/Up [m], delays)
        and the closed loop (``closed_loop.nc``).
    source, observation, atmosphere : dict
        Config sections (target, ``date_obs``, seeing and coherence time for the header).
    stations, telescopes : list of str
        Station and telescope names per arm.
    aperture_diameters_m : list of float
        Aperture diameter per arm [m] (``ARRAY_GEOMETRY`` ``DIAMETER``).
    fringe_tracking : bool
        Fringe tracker on (header ``DEL FT STATUS``).
    case : str
        Case name (header ``HISTORY``).
    latitude_deg, longitude_deg : float, optional
        Geodetic latitude and east longitude of the array centre [deg] for ``STAXYZ`` (config ``array``); None:
        the VLTI array centre of the station table's source.
    """
    from astropy.time import Time

    from imod.vinci.fits import ArrayGeometry, VinciFrames, write_vinci_raw

    beams = list(vinci.attrs["beam_arms"])
    t = vinci["time"].values
    t0 = Time(observation["date_obs"], scale="utc")
    mjd = t0.mjd + t / 86400.0
    # per-beam delay-line OPD: geometric delay model relative to the reference of the pair, plus correction
    gt = geometry["time"].values
    delay = np.stack([np.interp(t, gt, geometry["delay"].values[arm]) for arm in beams], axis=1)
    opd = delay - delay.min(axis=1, keepdims=True) + vinci["delay_line_opd"].values
    header = _fits_header(vinci, geometry, t0, mjd, source=source, stations=stations, telescopes=telescopes,
                          fringe_tracking=fringe_tracking, atmosphere=atmosphere, case=case)
    frames = VinciFrames(pa=vinci["PA"].values, pb=vinci["PB"].values, i1=vinci["I1"].values, i2=vinci["I2"].values,
                         time_mjd=mjd, exptime_s=np.full(len(t), 1.0 / vinci.attrs["frame_rate_hz"]), opd_m=opd,
                         localopd_m=vinci["localopd"].values, stepping_phase=vinci["stepping_phase"].values)
    geo = ArrayGeometry(tel_name=[f"{telescopes[arm]}_{stations[arm]}" for arm in beams],
                        sta_name=[stations[arm] for arm in beams],
                        diameter_m=[aperture_diameters_m[arm] for arm in beams],
                        staxyz_m=_staxyz(geometry, beams, latitude_deg, longitude_deg))
    write_vinci_raw(path, frames, header, geo)
