"""Atmospheric disturbance time series for an interferometer: correlated pistons and per-arm tilts.

Builds the multi-aperture piston cross-spectral matrix and the Z-tilt spectra of :mod:`imod.atmosphere.spectra`
on the FFT grid of one long periodic series (N = ``n_samples`` samples at ``sample_rate_hz``), draws the
series with :func:`imod.atmosphere.timeseries.synthesize`, and keeps the first ``duration_s`` seconds. Generating a
long series and keeping a part is how the low-frequency power of the red piston spectrum is represented
(docs/physics.md §1.5): the series has no power below 1/T, T = N / fs.

Tilts of different arms are drawn independently: the inter-aperture tilt correlation is negligible for
B >> D (B = 56 m, D = 0.35 m; docs/physics.md §1.3), whereas the piston correlation is kept in full
through the cross-spectral matrix.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np
import xarray as xr

from imod.atmosphere.spectra import _outer_scale, _PistonModel, _TiltModel, _wind_vectors
from imod.atmosphere.timeseries import _synthesize_independent, frequency_grid, synthesize
from imod.atmosphere.turbulence import coherence_time_s
from imod.io.netcdf import var
from imod.progress import Progress

if TYPE_CHECKING:
    from imod.atmosphere.turbulence import Turbulence

__all__ = ["atmospheric_disturbances"]


def atmospheric_disturbances(turbulence: Turbulence, *, positions_m, diameters_m, sample_rate_hz: float,
                             n_samples: int, duration_s: float, n_psd_points: int = 400,
                             method: str = "gaussian") -> xr.Dataset:
    """Piston OPD and tip/tilt time series of turbulence over several apertures (Taylor frozen flow).

    Parameters
    ----------
    turbulence : Turbulence
        The turbulence (:class:`imod.atmosphere.turbulence.Turbulence`): r0 at its wavelength, frozen-flow wind
        speed and direction (toward, from North through East), outer scale (``None``: Kolmogorov, stored as -1
        in the attributes) and ``seed``, the seed of ``numpy.random.default_rng``. Draw sequence:
        ``rng.spawn(2)`` gives a piston and a tilt generator; the piston generator feeds one
        :func:`imod.atmosphere.timeseries.synthesize` call on the full (n_arm x n_arm) matrix, the tilt
        generator one call for 2 n_arm independent channels in the order (arm 0 parallel, arm 0
        perpendicular, arm 1 parallel, ...). Same seed gives identical output.
    positions_m : array_like, shape (n_arm, 2)
        Aperture centres (East, North) [m].
    diameters_m : float or array_like, shape (n_arm,)
        Aperture diameters [m].
    sample_rate_hz : float
        Sampling rate fs [Hz].
    n_samples : int
        Length N of the long periodic series from which the output is cut (period T = N / fs).
    duration_s : float
        Kept duration [s]; round(duration_s * fs) samples from t = 0, at most N.
    n_psd_points : int
        Number of log-spaced frequencies (1/T to fs/2) of the stored model PSDs.
    method : {"gaussian", "random_phase"}
        Fourier-amplitude statistics (see :func:`imod.atmosphere.timeseries.synthesize`).

    Returns
    -------
    xarray.Dataset
        ``piston_opd`` (arm, time) [m], mean over the long series removed; ``tilt`` (arm, axis, time) [rad]
        on-sky angle, axis "x" = East, "y" = North; model PSDs on ``frequency``: ``psd_piston`` (arm,
        frequency), ``psd_differential_piston`` (baseline, frequency, only for n_arm >= 2),
        ``psd_tilt_parallel`` / ``psd_tilt_perpendicular`` (arm, frequency) relative to the wind and
        ``psd_tilt`` (arm, axis, frequency) in x/y; arm geometry; attributes with the parameters and the
        realised rms of each series.
    """
    pos = np.asarray(positions_m, dtype=float)
    if pos.ndim != 2 or pos.shape[1] != 2 or pos.shape[0] < 1:
        raise ValueError(f"positions_m must have shape (n_arm, 2) [East, North], got {pos.shape}")
    n_arm = pos.shape[0]
    diam = np.broadcast_to(np.asarray(diameters_m, dtype=float), (n_arm,)).copy()
    fs = float(sample_rate_hz)
    n = int(n_samples)
    n_keep = int(round(float(duration_s) * fs))
    if not 1 <= n_keep <= n:
        raise ValueError(f"duration_s * sample_rate_hz = {n_keep} samples must lie in [1, n_samples = {n}]")
    if int(n_psd_points) < 2:
        raise ValueError("n_psd_points must be >= 2")
    period_s = n / fs

    f_fft = frequency_grid(n, fs)
    f_psd = np.geomspace(1.0 / period_s, fs / 2.0, int(n_psd_points))
    f_psd[0], f_psd[-1] = f_fft[1], f_fft[-1]  # identical end points, so both lie in the model range

    rng = np.random.default_rng(turbulence.seed)
    piston_rng, tilt_rng = rng.spawn(2)
    progress = Progress("atmosphere", steps=["piston", "tilt"])
    progress.begin("piston", f"{n_arm} x {n_arm} cross-spectral matrix on {f_fft.size} frequencies, FFT synthesis")
    pmodel, piston, model_var_piston = _piston_series(turbulence, pos, diam, f_fft, fs, n, piston_rng, method)
    progress.begin("tilt", f"Z-tilt spectra of {np.unique(diam).size} aperture size(s), {2 * n_arm} channels")
    tilt = _tilt_series(turbulence, diam, f_fft, f_psd, fs, n, tilt_rng, method)
    progress.finish()

    ds = xr.Dataset(
        coords={
            "time": var(np.arange(n_keep) / fs, "time", "s", "time since the start of the series"),
            "arm": var(np.arange(n_arm), "arm", "1", "interferometer arm index (0-based)"),
            "axis": var(np.array(["x", "y"]), "axis", "1", "tilt axis: x = East, y = North"),
            "frequency": var(f_psd, "frequency", "Hz", "frequency of the model PSDs (log, 1/T to fs/2)"),
        },
    )
    ds["piston_opd"] = var(piston[:, :n_keep], ("arm", "time"), "m", "atmospheric piston optical path")
    ds["tilt"] = var(tilt["xy"][:, :, :n_keep], ("arm", "axis", "time"), "rad", "atmospheric tilt, on-sky angle")
    ds["position_east"] = var(pos[:, 0], "arm", "m", "aperture centre, East coordinate")
    ds["position_north"] = var(pos[:, 1], "arm", "m", "aperture centre, North coordinate")
    ds["diameter"] = var(diam, "arm", "m", "aperture diameter")
    ds["psd_piston"] = var(pmodel.diagonal(f_psd).T, ("arm", "frequency"), "m2 Hz-1",
                           "one-sided piston OPD power spectral density (model)")
    ds["psd_tilt_parallel"] = var(tilt["psd_par"], ("arm", "frequency"), "rad2 Hz-1",
                                  "one-sided Z-tilt PSD, axis parallel to the wind (model)")
    ds["psd_tilt_perpendicular"] = var(tilt["psd_perp"], ("arm", "frequency"), "rad2 Hz-1",
                                       "one-sided Z-tilt PSD, axis perpendicular to the wind (model)")
    ds["psd_tilt"] = var(tilt["psd_xy"], ("arm", "axis", "frequency"), "rad2 Hz-1",
                         "one-sided Z-tilt PSD along x (East) and y (North) (model)")

    attrs = _parameter_attrs(turbulence, method, fs, n, period_s, n_keep)
    attrs.update(_rms_attrs(piston, model_var_piston, tilt))
    pairs = [(i, j) for i in range(n_arm) for j in range(i + 1, n_arm)]
    if pairs:
        ds = _add_baselines(ds, attrs, pmodel, pos, piston, pairs, f_psd, f_fft, fs, n)
    ds.attrs.update(attrs)
    return ds


def _piston_series(turbulence: Turbulence, pos, diam, f_fft, fs: float, n: int, rng, method: str):
    """Piston model, long piston series (n_arm, N) [m] (mean removed) and model variances per arm [m2]."""
    pmodel = _PistonModel(f_fft, turbulence, positions_m=pos, diameters_m=diam)
    W = pmodel.matrix(f_fft)
    piston = synthesize(W, sample_rate_hz=fs, n_samples=n, rng=rng, method=method)
    del W
    piston -= piston.mean(axis=1, keepdims=True)
    model_var_piston = pmodel.diagonal(f_fft)[1:].sum(axis=0) * (fs / n)
    return pmodel, piston, model_var_piston


def _tilt_series(turbulence: Turbulence, diam, f_fft, f_psd, fs: float, n: int, rng, method: str) -> dict:
    """Tilts parallel / perpendicular per arm (independent arms), rotated into East/North, and their model PSDs.

    Returns ``pp`` (n_arm, 2, N) and ``xy`` (n_arm, 2, N) series [rad], ``model_var_pp`` (2 n_arm,) [rad2],
    ``psd_par``, ``psd_perp`` (n_arm, n_psd) and ``psd_xy`` (n_arm, 2, n_psd) [rad2 Hz-1].
    """
    n_arm = diam.size
    uniq = np.unique(diam)
    tmodels = {d: _TiltModel(f_fft, turbulence, diameter_m=d) for d in uniq}
    tilt_fft = np.empty((f_fft.size, 2 * n_arm))
    tilt_psd_par = np.empty((n_arm, f_psd.size))
    tilt_psd_perp = np.empty((n_arm, f_psd.size))
    for a, d in enumerate(diam):
        tilt_fft[:, 2 * a] = tmodels[d].evaluate(f_fft, 0)
        tilt_fft[:, 2 * a + 1] = tmodels[d].evaluate(f_fft, 1)
        tilt_psd_par[a] = tmodels[d].evaluate(f_psd, 0)
        tilt_psd_perp[a] = tmodels[d].evaluate(f_psd, 1)
    tpp = _synthesize_independent(tilt_fft, sample_rate_hz=fs, n_samples=n, rng=rng, method=method)
    tpp -= tpp.mean(axis=1, keepdims=True)
    model_var_tilt_pp = tilt_fft[1:].sum(axis=0) * (fs / n)
    del tilt_fft
    w_hat, p_hat = _wind_vectors(turbulence.wind_azimuth_deg)
    rot = np.stack([w_hat, p_hat], axis=1)  # (East/North, parallel/perpendicular)
    tpp = tpp.reshape(n_arm, 2, n)
    tilt = np.einsum("xc,act->axt", rot, tpp)
    psd_tilt_xy = np.einsum("xc,acf->axf", rot**2, np.stack([tilt_psd_par, tilt_psd_perp], axis=1))
    return {"pp": tpp, "xy": tilt, "model_var_pp": model_var_tilt_pp, "psd_par": tilt_psd_par,
            "psd_perp": tilt_psd_perp, "psd_xy": psd_tilt_xy}


def _parameter_attrs(turbulence: Turbulence, method: str, fs: float, n: int, period_s: float, n_keep: int) -> dict:
    """Dataset attributes of the turbulence and the series parameters."""
    L0 = turbulence.outer_scale_m
    return {
        "r0_m": float(turbulence.r0_m),
        "r0_wavelength_m": float(turbulence.r0_wavelength_m),
        "outer_scale_m": -1.0 if _outer_scale(L0) is None else float(L0),
        "outer_scale_note": "outer_scale_m = -1 means Kolmogorov (infinite outer scale)",
        "wind_speed_m_s": float(turbulence.wind_speed_m_s),
        "wind_azimuth_deg": float(turbulence.wind_azimuth_deg),
        "wind_azimuth_convention": "direction the wind blows toward, from North through East",
        "seed": int(turbulence.seed),
        "method": method,
        "sample_rate_hz": fs,
        "n_samples_long": n,
        "period_s": period_s,
        "duration_s": n_keep / fs,
        "coherence_time_s": float(coherence_time_s(turbulence.r0_m, turbulence.wind_speed_m_s)),
        "tilt_inter_arm_correlation": "neglected (B >> D); piston correlation kept in full",
        "rms_note": "rms_*: realised rms of the long series; model_rms_*: sqrt(sum_k S_k df), FFT grid",
    }


def _rms_attrs(piston, model_var_piston, tilt: dict) -> dict:
    """Realised and model rms of the piston and tilt series of every arm (attributes)."""
    attrs = {}
    tpp, xy, model_var_tilt_pp = tilt["pp"], tilt["xy"], tilt["model_var_pp"]
    for a in range(piston.shape[0]):
        attrs[f"rms_piston_opd_arm{a}_m"] = float(np.std(piston[a]))
        attrs[f"model_rms_piston_opd_arm{a}_m"] = float(np.sqrt(model_var_piston[a]))
        for c, name in enumerate(("parallel", "perpendicular")):
            attrs[f"rms_tilt_arm{a}_{name}_rad"] = float(np.std(tpp[a, c]))
            attrs[f"model_rms_tilt_arm{a}_{name}_rad"] = float(np.sqrt(model_var_tilt_pp[2 * a + c]))
        for c, name in enumerate(("x", "y")):
            attrs[f"rms_tilt_arm{a}_{name}_rad"] = float(np.std(xy[a, c]))
    return attrs


def _add_baselines(ds: xr.Dataset, attrs: dict, pmodel, pos, piston, pairs, f_psd, f_fft, fs: float,
                   n: int) -> xr.Dataset:
    """Baseline coordinates, differential-piston model PSDs and rms (``attrs`` is updated in place)."""
    labels = np.array([f"{i}-{j}" for i, j in pairs])
    ds = ds.assign_coords(
        baseline=var(labels, "baseline", "1", "baseline label 'i-j' (arm indices)"),
        baseline_arm1=var(np.array([i for i, _ in pairs]), "baseline", "1", "first arm of the baseline"),
        baseline_arm2=var(np.array([j for _, j in pairs]), "baseline", "1", "second arm of the baseline"),
    )
    psd_diff = np.stack([pmodel.differential(f_psd, i, j) for i, j in pairs])
    ds["psd_differential_piston"] = var(
        psd_diff, ("baseline", "frequency"), "m2 Hz-1",
        "one-sided differential piston OPD PSD, piston(arm1) - piston(arm2) (model)")
    ds["baseline_east"] = var(np.array([pos[i, 0] - pos[j, 0] for i, j in pairs]), "baseline", "m",
                              "baseline vector arm1 - arm2, East component")
    ds["baseline_north"] = var(np.array([pos[i, 1] - pos[j, 1] for i, j in pairs]), "baseline", "m",
                               "baseline vector arm1 - arm2, North component")
    for i, j in pairs:
        attrs[f"rms_differential_piston_{i}_{j}_m"] = float(np.std(piston[i] - piston[j]))
        attrs[f"model_rms_differential_piston_{i}_{j}_m"] = float(
            np.sqrt(pmodel.differential(f_fft, i, j)[1:].sum() * (fs / n)))
    return ds
