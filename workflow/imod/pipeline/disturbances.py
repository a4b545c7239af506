"""Pipeline stage ``disturbances``: atmospheric piston and tilt, structure loads, phase-screen Zernikes."""

from __future__ import annotations

import math

import numpy as np
import xarray as xr

from imod.atmosphere.phasescreen import PhaseScreenSettings
from imod.atmosphere.turbulence import Turbulence
from imod.io.netcdf import var, with_time_origin
from imod.progress import Progress


def series_length(duration_s: float, min_series_duration_s: float, rate_hz: float) -> int:
    """Power-of-two length of the periodic synthetic series (≥ both durations) [samples]."""
    n = max(duration_s, min_series_duration_s) * rate_hz
    return 1 << max(4, math.ceil(math.log2(n)))


def disturbances_stage(geometry: xr.Dataset, *, atmosphere: dict, aperture_diameters_m: list[float],
                       simulation_rate_hz: float, duration_s: float, structure: dict | None = None,
                       phase_screen: dict | None = None) -> xr.Dataset:
    """Atmospheric piston (correlated across arms) and tip/tilt per arm at the simulation rate; with
    ``structure`` (arms whose telescope type has a structure model) also wind forces and ground acceleration;
    with ``phase_screen`` (integrated model: the ``atmosphere.phase_screen`` slice plus ``obscuration_ratios``
    per arm) the higher-order Zernike series Z4..Z<max_noll> per arm from moving von Kármán phase screens
    (``zernike_opd`` (arm, noll, time) [m])."""
    turbulence = Turbulence.from_config(atmosphere)
    n_samples = series_length(duration_s, turbulence.min_series_duration_s, simulation_rate_hz)
    n_keep = int(round(duration_s * simulation_rate_hz))
    steps = ["piston and tilt", *(["structure loads"] if structure is not None else []),
             *(["phase screens"] if phase_screen is not None else [])]
    with Progress("disturbances", steps=steps) as progress:
        progress.start(f"{len(aperture_diameters_m)} arms, {n_keep} samples at {simulation_rate_hz:g} Hz "
                       f"({n_keep / simulation_rate_hz:g} s) cut from a {n_samples}-sample periodic series")
        ds = _disturbances(progress, geometry, turbulence, n_samples, n_keep, aperture_diameters_m=aperture_diameters_m,
                           simulation_rate_hz=simulation_rate_hz, structure=structure, phase_screen=phase_screen)
        progress.finish(f"{ds.sizes['time']} samples, {len(ds.data_vars)} variables")
    # the series start at the batch start (observation.date_obs): CF epoch of the time coordinate
    return with_time_origin(ds, geometry.attrs.get("date_obs"))


def _disturbances(progress: Progress, geometry: xr.Dataset, turbulence: Turbulence, n_samples: int, n_keep: int, *,
                  aperture_diameters_m: list[float], simulation_rate_hz: float, structure: dict | None,
                  phase_screen: dict | None) -> xr.Dataset:
    """The steps of :func:`disturbances_stage`, each reported to ``progress``."""
    from imod.atmosphere.disturbances import atmospheric_disturbances

    progress.begin("piston and tilt", f"FFT synthesis of {len(aperture_diameters_m)} correlated pistons and "
                                      f"{2 * len(aperture_diameters_m)} tilt channels, {n_samples} samples")
    ds = atmospheric_disturbances(
        turbulence, positions_m=geometry["station_enu"].values[:, :2], diameters_m=np.asarray(aperture_diameters_m),
        sample_rate_hz=simulation_rate_hz, n_samples=n_samples, duration_s=n_keep / simulation_rate_hz)
    if structure is not None:
        from imod.structure.loads import add_structural_disturbances

        progress.begin("structure loads", f"wind forces and ground acceleration, {n_samples} samples")
        # preroll (integrated model): the structure starts in its stationary response at t = 0. 8 s = 5.9 decay
        # times 1/(zeta omega) of the slowest UT mode (5.85 Hz, zeta = 2 %: 1.36 s; AT modes are faster), so the
        # start transient is below 0.3 %; no preroll for the other cases
        pre = int(round(8.0 * simulation_rate_hz)) if phase_screen is not None else 0
        ds = add_structural_disturbances(ds, **structure, sample_rate_hz=simulation_rate_hz, n_samples=n_samples,
                                         preroll_samples=min(pre, n_samples - n_keep))
    if phase_screen is not None:
        screen = dict(phase_screen)
        obscuration_ratios = screen.pop("obscuration_ratios")
        settings = PhaseScreenSettings.from_config(screen)
        progress.begin("phase screens", f"moving von Karman screens, {len(aperture_diameters_m)} arms, "
                                        f"Z4..Z{settings.max_noll}, {settings.pupil_points} pixels across")
        ds = add_phase_screen_zernikes(ds, turbulence, settings,
                                       aperture_diameters_m=aperture_diameters_m,
                                       obscuration_ratios=obscuration_ratios, simulation_rate_hz=simulation_rate_hz)
    return ds


def add_phase_screen_zernikes(ds: xr.Dataset, turbulence: Turbulence, screen: PhaseScreenSettings, *,
                              aperture_diameters_m: list[float], obscuration_ratios: list[float],
                              simulation_rate_hz: float) -> xr.Dataset:
    """Everything of the integrated model's atmosphere that one frozen-flow von Kármán screen per aperture gives
    (:func:`imod.atmosphere.phasescreen.screen_series`; independent screens per arm, seed
    ``atmosphere.seed + 7919 (arm + 1)``: the higher-order modes and tilts of apertures tens of metres apart are
    nearly uncorrelated, while the correlated piston stays from the multi-aperture cross-spectral model, which
    fringe tracking needs):

    - ``zernike_opd`` (arm, noll, time) [m]: Noll Z4..Z<max_noll>;
    - ``tilt`` (arm, axis, time) [rad]: **replaced** by the Z-tilt of the same screen, theta = 4 a_2,3 / D (so
      tilt and coma are correlated as in one atmosphere); the cross-spectral model's PSDs stay as the model;
    - ``centroid_tilt`` (arm, axis, time) [rad]: the G-tilt (mean wavefront slope over the pupil, what a
      quad cell / imager senses): Z-tilt + (:func:`~imod.atmosphere.phasescreen.centroid_tilt_matrix` @ a) / R
      over Z4..Z<max_noll> + the slope of the residual beyond them;
    - ``screen_strip_opd`` (arm, strip_row, strip_column) [m, float32] with ``screen_first_row`` and
      ``screen_pixel_m`` (arm): the strip pixels the pupil crosses
      (:class:`~imod.atmosphere.phasescreen.ScreenResidual`), from which VINCI rebuilds the residual beyond
      Z<max_noll> at its coupling times (:func:`screen_residuals`); ~0.12 MB per UT arm for 4.2 s (a map per
      sample would be 275 MB).
    """
    from imod.atmosphere.phasescreen import centroid_tilt_matrix, screen_series

    max_noll = int(screen.max_noll)
    noll = list(range(2, max_noll + 1))
    n_t = ds.sizes["time"]
    n_arm = len(aperture_diameters_m)
    zern = np.empty((n_arm, len(noll) - 2, n_t))
    tilt = np.empty((n_arm, 2, n_t))
    centroid = np.empty((n_arm, 2, n_t))
    residuals = []
    progress = Progress("disturbances: phase screens (arms)", n_arm)
    for a, (d, obs) in enumerate(zip(aperture_diameters_m, obscuration_ratios, strict=True)):
        res = screen_series(turbulence, diameter_m=d, obscuration_ratio=obs, sample_rate_hz=simulation_rate_hz,
                            n_samples=n_t, max_noll=max_noll, seed=int(turbulence.seed) + 7919 * (a + 1),
                            pupil_points=int(screen.pupil_points))
        zern[a] = res.zernike_m[2:]
        tilt[a] = res.zernike_m[:2] * (4.0 / d)
        g = centroid_tilt_matrix(noll, obs)
        centroid[a] = (g @ res.zernike_m) / (0.5 * d) + res.residual_gradient_rad
        residuals.append(res.residual)
        progress.step()
    ds = ds.assign_coords(noll=("noll", np.array(noll[2:])))
    ds["noll"].attrs.update(units="1", long_name="Noll index of the Zernike mode")
    ds["zernike_opd"] = var(zern, ("arm", "noll", "time"), "m",
                            "higher-order Zernike coefficients (Noll, rms-normalised) of the moving phase screen")
    ds["tilt"] = var(tilt, ("arm", "axis", "time"), "rad",
                     "atmospheric Z-tilt, on-sky angle (Z2, Z3 of the moving phase screen: 4 a / D)")
    ds["centroid_tilt"] = var(centroid, ("arm", "axis", "time"), "rad",
                              "atmospheric G-tilt (image centroid: mean wavefront slope over the pupil), on-sky")
    for a in range(n_arm):
        for k, axis in enumerate(("x", "y")):
            ds.attrs[f"rms_tilt_arm{a}_{axis}_rad"] = float(np.std(tilt[a, k]))
            ds.attrs[f"rms_centroid_tilt_arm{a}_{axis}_rad"] = float(np.std(centroid[a, k]))
    ds.attrs["tilt_source"] = ("phase screen per arm (Z2/Z3 of the screen that gives Z4..Z<max_noll>); psd_tilt* "
                               "and the parallel/perpendicular rms attrs are the cross-spectral model's")
    return add_screen_strips(ds, residuals)


def add_screen_strips(ds: xr.Dataset, residuals: list) -> xr.Dataset:
    """Add the residual screens (:class:`imod.atmosphere.phasescreen.ScreenResidual` per arm) to ``ds``: the strips
    zero-padded to a common row count (float32, m), their first rows and pixels per arm, the common attributes."""
    n_rows = max(r.strip_opd_m.shape[0] for r in residuals)
    P = residuals[0].pupil_points
    if any(r.pupil_points != P for r in residuals):
        raise ValueError("screen strips of one case must share pupil_points")
    strips = np.zeros((len(residuals), n_rows, P), dtype=np.float32)
    for a, r in enumerate(residuals):
        strips[a, :r.strip_opd_m.shape[0]] = r.strip_opd_m
    ds["screen_strip_opd"] = var(strips, ("arm", "strip_row", "strip_column"), "m",
                                 "frozen-flow phase-screen strip crossed by the pupil (wind frame: rows along the "
                                 "wind), OPD; imod.atmosphere.phasescreen.ScreenResidual")
    ds["screen_first_row"] = var(np.array([r.first_row for r in residuals]), "arm", "1",
                                 "strip row of the pupil window's first pixel at shift node 0")
    ds["screen_pixel_m"] = var(np.array([r.pixel_m for r in residuals]), "arm", "m", "screen pixel D / P")
    ds["screen_obscuration_ratio"] = var(np.array([r.obscuration_ratio for r in residuals]), "arm", "1",
                                         "central obscuration ratio of the screen's pupil fit")
    ds.attrs["screen_max_noll"] = int(residuals[0].max_noll)
    ds.attrs["screen_margin_nodes"] = int(residuals[0].margin_nodes)
    return ds


def screen_residuals(ds: xr.Dataset) -> list | None:
    """Per arm the :class:`imod.atmosphere.phasescreen.ScreenResidual` stored by :func:`add_screen_strips`, or
    None when ``ds`` (a ``disturbances.nc``) has no screen strips (siderostat / piston-only cases)."""
    from imod.atmosphere.phasescreen import ScreenResidual

    if "screen_strip_opd" not in ds:
        return None
    strips = ds["screen_strip_opd"].values
    out = []
    for a in range(strips.shape[0]):
        first = int(ds["screen_first_row"].values[a])
        P = strips.shape[2]
        out.append(ScreenResidual(
            strip_opd_m=strips[a, :first + P].astype(float), diameter_m=float(ds["screen_pixel_m"].values[a]) * P,
            obscuration_ratio=float(ds["screen_obscuration_ratio"].values[a]),
            wind_speed_m_s=float(ds.attrs["wind_speed_m_s"]), wind_azimuth_deg=float(ds.attrs["wind_azimuth_deg"]),
            max_noll=int(ds.attrs["screen_max_noll"]), first_row=first,
            margin_nodes=int(ds.attrs["screen_margin_nodes"])))
    return out
