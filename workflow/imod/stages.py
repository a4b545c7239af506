"""One function per pipeline stage: config slices and input artefacts in, artefact out.

Rule scripts (``workflow/scripts/*.py``) are thin adapters around these functions; the functions are
the public way to run a stage from Python (tests, notebooks, other workflow engines).
"""

from __future__ import annotations

import logging
import math

import numpy as np
import xarray as xr

from imod.config import load_station_table
from imod.geometry import geometry_dataset
from imod.io.netcdf import var
from imod.optics.pupil import field_from_dataset, pupil_field_dataset

log = logging.getLogger(__name__)


def geometry_stage(station_table: str, *, array: dict, source: dict, observation: dict,
                   duration_s: float) -> xr.Dataset:
    """Array geometry over the simulated interval (stations, baselines, delays, (u, v))."""
    table = load_station_table(station_table)
    stations = [a["station"] for a in array["arms"]]
    enu = np.array([[table[s]["E_m"], table[s]["N_m"], table[s]["U_m"]] for s in stations])
    ds = geometry_dataset(stations=stations, station_enu_m=enu, ra_deg=source["ra_deg"],
                          dec_deg=source["dec_deg"], date_obs=observation["date_obs"], duration_s=duration_s,
                          latitude_deg=array["latitude_deg"], longitude_deg=array["longitude_deg"])
    # a single arm has no baseline: its (empty) baseline variables are left out
    return ds.drop_dims("baseline") if len(stations) == 1 else ds


def optics_prescription(telescope: dict) -> str:
    """Optical-train file of a telescope type (``optics.prescription`` or ``data/optics/<kind>.yaml``)."""
    return telescope.get("optics", {}).get("prescription") or f"data/optics/{telescope['kind']}.yaml"


def pupil_field_stage(name: str, telescope: dict) -> xr.Dataset:
    """Static exit-pupil field of a telescope type (ray traced through its optical train, VCM adjusted)."""
    optics = telescope.get("optics", {})
    traced = optics.get("traced_field", True)
    return pupil_field_dataset(telescope=name, kind=telescope["kind"],
                               aperture_diameter_m=telescope["aperture_diameter_m"],
                               exit_pupil_diameter_m=telescope["exit_pupil_diameter_m"],
                               n_points=telescope["pupil_grid_points"],
                               obscuration_ratio=telescope["central_obscuration_ratio"],
                               prescription=optics_prescription(telescope) if traced else None,
                               wavelength_m=optics.get("wavelength_m", 2.2e-6))


def lom_stage(telescope: dict) -> xr.Dataset:
    """Linear optical model (``lom.nc``) of a telescope type: FD sensitivities, convergence, linearity range."""
    from imod.optics.lom import lom_dataset

    o = telescope.get("optics", {})
    return lom_dataset(optics_prescription(telescope), rays_across=o.get("rays_across", 116),
                       zernike_terms=o.get("zernike_terms", 37),
                       translation_step_m=o.get("translation_step_m", 1e-6),
                       rotation_step_rad=o.get("rotation_step_rad", 1e-7),
                       linearity_tolerance=o.get("linearity_tolerance", 0.1))


def series_length(duration_s: float, min_series_duration_s: float, rate_hz: float) -> int:
    """Power-of-two length of the periodic synthetic series (≥ both durations) [samples]."""
    n = max(duration_s, min_series_duration_s) * rate_hz
    return 1 << max(4, math.ceil(math.log2(n)))


def disturbances_stage(geometry: xr.Dataset, *, atmosphere: dict, aperture_diameters_m: list[float],
                       simulation_rate_hz: float, duration_s: float, structure: dict | None = None,
                       phase_screen: dict | None = None) -> xr.Dataset:
    """Atmospheric piston (correlated across arms) and tip/tilt per arm at the simulation rate; with
    ``structure`` (arms whose telescope type has a structure model) also wind forces and ground acceleration;
    with ``phase_screen`` (integrated model) the higher-order Zernike series Z4..Z<max_noll> per arm from moving
    von Kármán phase screens (``zernike_opd`` (arm, noll, time) [m])."""
    from imod.disturbances import atmospheric_disturbances

    n_samples = series_length(duration_s, atmosphere["min_series_duration_s"], simulation_rate_hz)
    n_keep = int(round(duration_s * simulation_rate_hz))
    ds = atmospheric_disturbances(
        positions_m=geometry["station_enu"].values[:, :2], diameters_m=np.asarray(aperture_diameters_m),
        r0_m=atmosphere["r0_m"], r0_wavelength_m=atmosphere["r0_wavelength_m"],
        wind_speed_m_s=atmosphere["wind_speed_m_s"], wind_azimuth_deg=atmosphere["wind_azimuth_deg"],
        outer_scale_m=atmosphere["outer_scale_m"], sample_rate_hz=simulation_rate_hz, n_samples=n_samples,
        duration_s=n_keep / simulation_rate_hz, seed=atmosphere["seed"])
    if structure is not None:
        from imod.structure.disturbances import add_structural_disturbances

        # preroll (integrated model): the structure starts in its stationary response at t = 0. 8 s = 5.9 decay
        # times 1/(zeta omega) of the slowest UT mode (5.85 Hz, zeta = 2 %: 1.36 s; AT modes are faster), so the
        # start transient is below 0.3 %; no preroll for the other cases
        pre = int(round(8.0 * simulation_rate_hz)) if phase_screen is not None else 0
        ds = add_structural_disturbances(ds, **structure, sample_rate_hz=simulation_rate_hz, n_samples=n_samples,
                                         preroll_samples=min(pre, n_samples - n_keep))
    if phase_screen is not None:
        ds = add_phase_screen_zernikes(ds, atmosphere=atmosphere, aperture_diameters_m=aperture_diameters_m,
                                       simulation_rate_hz=simulation_rate_hz, **phase_screen)
    return ds


def add_phase_screen_zernikes(ds: xr.Dataset, *, atmosphere: dict, aperture_diameters_m: list[float],
                              obscuration_ratios: list[float], simulation_rate_hz: float, max_noll: int = 37,
                              pupil_points: int = 64, code: str = "") -> xr.Dataset:
    """Add ``zernike_opd`` (arm, noll, time) [m]: Noll Z4..Z<max_noll> of a frozen-flow von Kármán screen moving
    across each aperture (independent screens per arm, seed ``atmosphere.seed + 7919 (arm + 1)``: the
    higher-order modes of apertures tens of metres apart are nearly uncorrelated — the correlated piston and
    tilt come from the multi-aperture cross-spectral model). ``code`` only triggers reruns."""
    from imod.phasescreen import zernike_series

    noll = list(range(4, int(max_noll) + 1))
    n_t = ds.sizes["time"]
    out = np.empty((len(aperture_diameters_m), len(noll), n_t))
    for a, (d, obs) in enumerate(zip(aperture_diameters_m, obscuration_ratios, strict=True)):
        out[a] = zernike_series(diameter_m=d, obscuration_ratio=obs, r0_m=atmosphere["r0_m"],
                                r0_wavelength_m=atmosphere["r0_wavelength_m"],
                                wind_speed_m_s=atmosphere["wind_speed_m_s"],
                                wind_azimuth_deg=atmosphere["wind_azimuth_deg"],
                                outer_scale_m=atmosphere["outer_scale_m"], sample_rate_hz=simulation_rate_hz,
                                n_samples=n_t, noll=noll, seed=int(atmosphere["seed"]) + 7919 * (a + 1),
                                pupil_points=int(pupil_points))
    ds = ds.assign_coords(noll=("noll", np.array(noll)))
    ds["noll"].attrs.update(units="1", long_name="Noll index of the Zernike mode")
    ds["zernike_opd"] = var(out, ("arm", "noll", "time"), "m",
                            "higher-order Zernike coefficients (Noll, rms-normalised) of the moving phase screen")
    return ds


def fringe_sensor(fs: dict, *, magnitude_h: float, telescopes: list[dict], noise: bool = True):
    """FINITO-like :class:`imod.control.fringe_sensor.FringeSensor` from the ``control.fringe_sensor`` slice.

    Photons per sample on a baseline: the two beams' H-band fluxes through the smaller aperture (the larger
    obscuration) of the array; ``noise=False``: noise-free sensor (infinite photons).
    """
    from imod.control.fringe_sensor import FringeSensor
    from imod.photometry import photon_rate

    d = min(t["aperture_diameter_m"] for t in telescopes)
    obs = max(t["central_obscuration_ratio"] for t in telescopes)
    rate = 2.0 * photon_rate(magnitude_h, "H", diameter_m=d, bandwidth_m=fs["bandwidth_m"],
                             throughput=fs["throughput"], obscuration_ratio=obs)
    return FringeSensor(wavelength_m=fs["wavelength_m"], bandwidth_m=fs["bandwidth_m"],
                        sample_rate_hz=fs["sample_rate_hz"], latency_samples=fs["latency_samples"],
                        photons_per_sample=rate / fs["sample_rate_hz"] if noise else np.inf,
                        visibility=fs["visibility"], read_noise_e=fs["read_noise_e"])


def with_scan_modulation(ds: xr.Dataset, control: dict) -> xr.Dataset:
    """Apply ``control.scan_modulation`` (when its peak-to-valley is > 0) to a fringe-tracking result."""
    mod = control.get("scan_modulation") or {}
    if not mod.get("peak_to_valley_m"):
        return ds
    from imod.control.loop import add_scan_modulation

    dl = control["delay_line"]
    return add_scan_modulation(ds, arm=mod.get("arm", 0), peak_to_valley_m=mod["peak_to_valley_m"],
                               period_s=mod.get("period_s", 1.0), piezo_frequency_hz=dl["piezo_frequency_hz"],
                               piezo_damping=dl["piezo_damping"], carriage_bandwidth_hz=dl["carriage_bandwidth_hz"])


def closed_loop_stage(disturbances: xr.Dataset, *, control: dict, magnitude_h: float,
                      telescopes: list[dict]) -> xr.Dataset:
    """Fringe-tracking loop (FINITO + OPDC + delay lines) or open loop, per the case."""
    from imod.control.loop import simulate_fringe_tracking

    sensor = fringe_sensor(control["fringe_sensor"], magnitude_h=magnitude_h, telescopes=telescopes)
    rng = np.random.default_rng(control["seed"])
    dl = control["delay_line"]
    ctl = control["controller"]
    ds = simulate_fringe_tracking(
        disturbances["piston_opd"].values, sample_rate_hz=control["simulation_rate_hz"],
        fringe_tracking=control["fringe_tracking"], reference_arm=control["reference_arm"], sensor=sensor,
        kind=ctl["kind"], integral_gain=ctl["integral_gain"],
        proportional_gain=ctl["proportional_gain"], piezo_frequency_hz=dl["piezo_frequency_hz"],
        piezo_damping=dl["piezo_damping"], carriage_bandwidth_hz=dl["carriage_bandwidth_hz"],
        acquisition=control["acquisition"], rng=rng)
    ds.attrs["fsu_photons_per_sample"] = sensor.photons_per_sample
    return with_scan_modulation(ds, control)


def integrated_stage(disturbances: xr.Dataset, *, lom_paths: list[str], plant_paths: list[str], control: dict,
                     integrated: dict, telescopes: list[dict], magnitude_h: float | None = None,
                     root: str = ".") -> xr.Dataset:
    """Integrated model closed loop (:func:`imod.integrated.stage.integrated_closed_loop_stage`) from the
    per-type artefacts: ``lom_paths`` in ``integrated.lom_types`` order, ``plant_paths`` in
    ``integrated.plant_types`` order (``magnitude_h``: unused, the source slice is in ``integrated``)."""
    from imod.integrated.stage import integrated_closed_loop_stage, structure_transforms
    from imod.io.netcdf import read_dataset

    loms = {t: read_dataset(p) for t, p in zip(integrated["lom_types"], lom_paths, strict=True)}
    plants = {t: read_dataset(p) for t, p in zip(integrated["plant_types"], plant_paths, strict=True)}
    kinds = dict(zip(integrated["telescope_names"], telescopes, strict=True))
    transforms = structure_transforms(loms, plants, kinds, root=root)
    return integrated_closed_loop_stage(
        disturbances, plants=plants, loms=loms, control=control, source=integrated["source"],
        atmosphere=integrated["atmosphere"], telescopes=telescopes, telescope_names=integrated["telescope_names"],
        stations=integrated["stations"], transforms=transforms)


def vinci_stage(closed_loop: xr.Dataset, disturbances: xr.Dataset, geometry: xr.Dataset,
                pupil_fields: list[xr.Dataset], *, vinci: dict, source: dict, telescopes: list[dict],
                warmup_s: float) -> xr.Dataset:
    """VINCI scans of the batch from the closed-loop paths, the tilts and the static pupil fields."""
    from imod.vinci import synthesize_scans, vinci_dataset

    rate = float(closed_loop.attrs["simulation_rate_hz"])
    a, b = vinci["beam1_arm"], vinci["beam2_arm"]
    start = int(round(warmup_s * rate))
    pairs = list(zip(geometry["baseline_arm1"].values.tolist(), geometry["baseline_arm2"].values.tolist(),
                     strict=True))
    ib = pairs.index((min(a, b), max(a, b)))
    baseline = float(geometry["projected_baseline"].values[ib].mean())
    fields = [field_from_dataset(f)[:2] for f in pupil_fields]
    mags = [float(f.attrs["angular_magnification"]) for f in pupil_fields]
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
        tilt = np.zeros_like(tilt)
    res = synthesize_scans(
        path_opd_m=closed_loop["path_opd"].values, tilt_rad=tilt, **aberrations,
        simulation_rate_hz=rate, start_index=start, beams=(a, b), modulation_arm=vinci["modulation_arm"],
        fields=fields, magnifications=mags,
        aperture_diameters_m=[t["aperture_diameter_m"] for t in telescopes],
        obscuration_ratios=[t["central_obscuration_ratio"] for t in telescopes],
        magnitude_k=source["magnitude_k"], baseline_m=baseline,
        uniform_disk_diameter_mas=source["uniform_disk_diameter_mas"], frame_rate_hz=vinci["frame_rate_hz"],
        frames_per_scan=vinci["frames_per_scan"], n_scans=vinci["n_scans"],
        scan_opd_peak_to_valley_m=vinci["scan_opd_peak_to_valley_m"], band_min_m=vinci["band_min_m"],
        band_max_m=vinci["band_max_m"], n_channels=vinci["n_channels"],
        n_coupling_wavelengths=vinci["n_coupling_wavelengths"],
        fiber_focal_length_m=vinci["fiber_focal_length_m"],
        fiber_mode_field_radius_m=vinci["fiber_mode_field_radius_m"],
        photometric_fraction=vinci["photometric_fraction"], coupler_split=vinci["coupler_split"],
        throughput=vinci["throughput"], quantum_efficiency=vinci["quantum_efficiency"],
        read_noise_e=vinci["read_noise_e"], gain_e_per_adu=vinci["gain_e_per_adu"],
        photon_noise=vinci["photon_noise"], seed=vinci["seed"])
    stations = tuple(str(s) for s in geometry["station"].values[[a, b]])
    ds = vinci_dataset(res, frame_rate_hz=vinci["frame_rate_hz"], frames_per_scan=vinci["frames_per_scan"],
                       n_scans=vinci["n_scans"], start_time_s=warmup_s, stations=stations, beams=(a, b),
                       modulation_arm=vinci["modulation_arm"])
    ds.attrs["projected_baseline_m"] = baseline
    ds.attrs["fringe_tracking"] = int(closed_loop.attrs.get("fringe_tracking", 0))
    ds["delay_line_opd"] = var(
        closed_loop["delay_line_opd"].values[[a, b]][:, start:start + ds.sizes["frame"] * res["sub_samples"]]
        .reshape(2, ds.sizes["frame"], res["sub_samples"]).mean(axis=2).T,
        ("frame", "beam"), "m", "delay-line OPD correction (frame mean, geometric delay removed)")
    return ds


def vinci_fits_stage(path: str, vinci: xr.Dataset, geometry: xr.Dataset, closed_loop: xr.Dataset, *,
                     source: dict, observation: dict, stations: list[str], telescopes: list[str],
                     aperture_diameters_m: list[float], fringe_tracking: bool, atmosphere: dict, case: str) -> None:
    """Write the raw VINCI FITS file of the batch (our VINCI layout)."""
    from astropy import units as u
    from astropy.time import Time

    from imod import __version__
    from imod.atmosphere import coherence_time_s, r0_at_wavelength
    from imod.io.vinci_fits import write_vinci_raw

    beams = list(vinci.attrs["beam_arms"])
    t = vinci["time"].values
    t0 = Time(observation["date_obs"], scale="utc")
    mjd = t0.mjd + t / 86400.0
    # per-beam delay-line OPD: geometric delay model relative to the reference of the pair, plus correction
    gt = geometry["time"].values
    delay = np.stack([np.interp(t, gt, geometry["delay"].values[arm]) for arm in beams], axis=1)
    opd = delay - delay.min(axis=1, keepdims=True) + vinci["delay_line_opd"].values
    ib = list(zip(geometry["baseline_arm1"].values, geometry["baseline_arm2"].values, strict=True)).index(
        (min(beams), max(beams)))
    pbl = geometry["projected_baseline"].values[ib]
    pba = geometry["position_angle"].values[ib]
    r0_500 = r0_at_wavelength(atmosphere["r0_m"], atmosphere["r0_wavelength_m"], 500e-9)
    frames = int(vinci.attrs["frames_per_scan"])
    header = {
        "OBJECT": source["name"], "DATE-OBS": (t0 + (t[0] - 0.5 / vinci.attrs["frame_rate_hz"]) * u.s).isot,
        "MJD-OBS": float(mjd[0]), "RA": source["ra_deg"], "DEC": source["dec_deg"],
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
    write_vinci_raw(
        path, pa=vinci["PA"].values, pb=vinci["PB"].values, i1=vinci["I1"].values, i2=vinci["I2"].values,
        time_mjd=mjd, exptime_s=np.full(len(t), 1.0 / vinci.attrs["frame_rate_hz"]), opd_m=opd,
        localopd_m=vinci["localopd"].values, stepping_phase=vinci["stepping_phase"].values, header=header,
        array_geometry={"tel_name": [f"{telescopes[arm]}_{stations[arm]}" for arm in beams],
                        "sta_name": [stations[arm] for arm in beams],
                        "diameter_m": [aperture_diameters_m[arm] for arm in beams]})


def drs_stage(fits_path: str, oifits_path: str, *, wavelength_m: float, band_min_m: float, band_max_m: float,
              photometry_cutoff_hz: float, min_photometry_sigma: float, max_frequency_offset: float,
              bootstrap_samples: int, seed: int, band_shape: str = "flat_wavelength", kappa_source: str = "auto",
              bias_method: str = "fit", wavelet: bool = True, max_phase_residual_rad: float = 0.08,
              sigma_clip: float = 4.0, estimator: str = "fourier", calibrator: dict | None = None,
              calibrator_input: str | None = None) -> xr.Dataset:
    """Reduce a raw VINCI file (ours or a user's, same layout) to per-scan μ² and write OIFITS v2.

    Parameters
    ----------
    fits_path, oifits_path : str
        Raw VINCI file in; OIFITS v2 file out.
    wavelength_m ... estimator :
        The ``drs`` config slice (workflow/schemas/config.schema.yaml); see :func:`imod.drs.reduce_batch`.
    calibrator : dict, optional
        ``drs.calibrator``: ``case`` or ``file``, ``uniform_disk_diameter_mas``,
        ``uniform_disk_diameter_err_mas``. None: no calibration, the OIFITS holds the uncalibrated μ²
        (``CALSTAT = 'U'``).
    calibrator_input : str, optional
        The calibrator's reduced ``drs.nc`` (``case``) or raw file (``file``, reduced here with the same
        parameters). None with a calibrator set means this file is the calibrator itself: not calibrated.

    Returns
    -------
    xarray.Dataset
        :func:`imod.drs.reduce_batch` output plus, when calibrated, ``vis2_calibrated``, its errors,
        ``transfer_function`` and ``calibrator_model_vis2``.
    """
    from imod.drs_calibration import calibrate
    from imod.io.netcdf import read_dataset
    from imod.io.oifits import write_oifits_vis2

    kw = dict(wavelength_m=wavelength_m, band_min_m=band_min_m, band_max_m=band_max_m,
              photometry_filter_hz=photometry_cutoff_hz, min_photometry_sigma=min_photometry_sigma,
              max_fringe_frequency_error=max_frequency_offset, bootstrap_samples=bootstrap_samples, seed=seed,
              band_shape=band_shape, kappa_source=kappa_source, bias_method=bias_method, wavelet=wavelet,
              max_phase_residual_rad=max_phase_residual_rad, sigma_clip=sigma_clip, estimator=estimator)
    ds, raw, diameters, tel_names = _reduce_file(fits_path, kw)
    cal = None
    if calibrator is not None and calibrator_input is not None:
        if str(calibrator_input).endswith(".nc"):
            cds = read_dataset(calibrator_input)
        else:
            cds = _reduce_file(calibrator_input, kw)[0]
        cal = calibrate(float(ds["vis2"]), float(ds["vis2_err"]), float(cds["vis2"]), float(cds["vis2_err"]),
                        cal_diameter_mas=calibrator["uniform_disk_diameter_mas"],
                        cal_diameter_err_mas=calibrator.get("uniform_disk_diameter_err_mas", 0.0),
                        cal_baseline_m=float(cds.attrs["projected_baseline_m"]), band_min_m=band_min_m,
                        band_max_m=band_max_m, band_shape=band_shape)
        for key, unit_name in (("vis2", "calibrated squared visibility mu2 / T2"),
                               ("vis2_err", "total error of vis2_calibrated (stat + sys in quadrature)"),
                               ("vis2_err_stat", "statistical error of vis2_calibrated"),
                               ("vis2_err_sys", "systematic error of vis2_calibrated (calibrator diameter)"),
                               ("transfer_function", "transfer function T2 = mu2_cal / V2_model(cal)"),
                               ("transfer_function_err", "statistical error of the transfer function"),
                               ("transfer_function_sys", "systematic error of T2 (calibrator diameter)"),
                               ("cal_model_vis2", "broadband uniform-disk model V2 of the calibrator")):
            name = key.replace("vis2", "vis2_calibrated", 1) if key.startswith("vis2") else key
            name = "calibrator_model_vis2" if key == "cal_model_vis2" else name
            ds[name] = var(cal[key], (), "1", unit_name)
        ds["calibrator_mu2"] = var(float(cds["vis2"]), (), "1", "calibrator batch squared coherence factor")
        ds.attrs["calibrator"] = str(calibrator.get("case") or calibrator.get("file"))
        ds.attrs["calibrator_source"] = str(calibrator_input)
        ds.attrs["calibrator_diameter_mas"] = float(calibrator["uniform_disk_diameter_mas"])
    ds.attrs["calibrated"] = int(cal is not None)
    h = raw.header
    pbl = float(ds.attrs["projected_baseline_m"])
    pba = np.deg2rad(0.5 * (h["HIERARCH ESO ISS PBLA12 START"] + h["HIERARCH ESO ISS PBLA12 END"]))
    stations = [str(h["HIERARCH ESO ISS CONF STATION1"]), str(h["HIERARCH ESO ISS CONF STATION2"])]
    value, err = (cal["vis2"], cal["vis2_err"]) if cal else (float(ds["vis2"]), float(ds["vis2_err"]))
    extra = {"HIERARCH IMOD DRS ESTIMATOR": (estimator, "mu2 estimator"),
             "HIERARCH IMOD DRS NACCEPT": (int(ds["n_accepted"]), "[1] accepted scans"),
             "HIERARCH IMOD DRS NSCANS": (int(ds.sizes["scan"]), "[1] scans in file"),
             "HIERARCH IMOD DRS BANDSHAPE": (band_shape, "band shape")}
    if cal:
        extra.update({"HIERARCH IMOD CAL NAME": (ds.attrs["calibrator"], "calibrator"),
                      "HIERARCH IMOD CAL DIAM": (float(calibrator["uniform_disk_diameter_mas"]),
                                                 "[mas] calibrator UD diameter"),
                      "HIERARCH IMOD CAL T2": (round(cal["transfer_function"], 6), "[1] transfer function"),
                      "HIERARCH IMOD CAL VIS2SYS": (round(cal["vis2_err_sys"], 6),
                                                    "[1] systematic error")})
    write_oifits_vis2(
        oifits_path, target_name=str(h["OBJECT"]), ra_deg=float(h["RA"]), dec_deg=float(h["DEC"]),
        mjd=np.atleast_1d(float(ds["mjd"].values)), int_time_s=np.atleast_1d(float(ds["int_time_s"].values)),
        vis2=np.atleast_1d(value), vis2_err=np.atleast_1d(err),
        ucoord_m=np.atleast_1d(pbl * np.sin(pba)), vcoord_m=np.atleast_1d(pbl * np.cos(pba)),
        eff_wave_m=wavelength_m, eff_band_m=band_max_m - band_min_m, station_names=stations,
        station_xyz_m=None, telescope_names=tel_names or stations, diameters_m=diameters, date_obs=str(h["DATE-OBS"]),
        calibrated=cal is not None, extra_header=extra)
    return ds


def _reduce_file(fits_path: str, kw: dict) -> tuple[xr.Dataset, object, list[float], list[str] | None]:
    """Read a raw VINCI file, reduce it; return (dataset, raw, OI_ARRAY diameters, telescope names)."""
    from astropy.io import fits

    from imod.drs import reduce_batch
    from imod.io.vinci_fits import read_vinci_raw

    raw = read_vinci_raw(fits_path)
    with fits.open(fits_path) as hdul:
        if "ARRAY_GEOMETRY" in hdul:
            diameters = [float(d) for d in hdul["ARRAY_GEOMETRY"].data["DIAMETER"]]
            tel_names = [str(t) for t in hdul["ARRAY_GEOMETRY"].data["TEL_NAME"]]
        else:
            log.warning("%s has no ARRAY_GEOMETRY HDU: OI_ARRAY diameters set to 0", fits_path)
            diameters, tel_names = [0.0, 0.0], None
    ds = reduce_batch(raw, **kw)
    h = raw.header
    for key in ("HIERARCH ESO ISS PBL12 START", "HIERARCH ESO ISS PBL12 END", "HIERARCH ESO ISS PBLA12 START",
                "HIERARCH ESO ISS PBLA12 END", "HIERARCH ESO ISS CONF STATION1", "HIERARCH ESO ISS CONF STATION2",
                "OBJECT", "RA", "DEC", "DATE-OBS"):
        if key not in h:
            from imod.io.vinci_fits import VinciFormatError
            raise VinciFormatError(f"{fits_path}: primary header lacks keyword {key} (needed for OIFITS)")
    ds.attrs["projected_baseline_m"] = 0.5 * (float(h["HIERARCH ESO ISS PBL12 START"])
                                              + float(h["HIERARCH ESO ISS PBL12 END"]))
    ds.attrs["object"] = str(h["OBJECT"])
    ds.attrs["fringe_tracker"] = str(h.get("HIERARCH ESO DEL FT STATUS", "unknown"))
    ds.attrs["source_file"] = str(fits_path)
    return ds, raw, [d if np.isfinite(d) else 0.0 for d in diameters], tel_names


def run_case(cfg: dict, *, root: str = ".") -> dict[str, xr.Dataset]:
    """Run the stages of one resolved case in memory (geometry → VINCI), as the DAG does.

    Parameters
    ----------
    cfg : dict
        A fully merged, validated case config (an entry of :func:`imod.config.resolve_cases`).
    root : str
        Directory against which the station table path is resolved.

    Returns
    -------
    dict
        ``geometry``, ``disturbances``, ``closed_loop``, ``vinci`` datasets.
    """
    from pathlib import Path

    v = cfg["vinci"]
    duration = cfg["control"]["warmup_s"] + v["n_scans"] * v["frames_per_scan"] / v["frame_rate_hz"]
    arms = cfg["array"]["arms"]
    if len(arms) < 2:
        raise ValueError(f"run_case: array.arms has {len(arms)} arm; the piston model and VINCI need >= 2 arms (a "
                         "single-arm case runs only the integrated model: closed_loop.nc, integrated_report.html)")
    tels = [cfg["telescopes"][a["telescope"]] for a in arms]
    geo = geometry_stage(str(Path(root) / cfg["array"]["station_table"]), array=cfg["array"], source=cfg["source"],
                         observation=cfg["observation"], duration_s=duration)
    fields = {name: pupil_field_stage(name, cfg["telescopes"][name]) for name in {a["telescope"] for a in arms}}
    dist = disturbances_stage(geo, atmosphere=cfg["atmosphere"],
                              aperture_diameters_m=[t["aperture_diameter_m"] for t in tels],
                              simulation_rate_hz=cfg["control"]["simulation_rate_hz"], duration_s=duration)
    loop = closed_loop_stage(dist, control=cfg["control"], magnitude_h=cfg["source"]["magnitude_h"], telescopes=tels)
    vin = vinci_stage(loop, dist, geo, [fields[a["telescope"]] for a in arms], vinci=v, source=cfg["source"],
                      telescopes=tels, warmup_s=cfg["control"]["warmup_s"])
    return {"geometry": geo, "disturbances": dist, "closed_loop": loop, "vinci": vin}
