"""Wavelet (time-frequency) analysis of VINCI interferograms: fringe detection, piston-jump test, wavelet μ².

Kervella et al. 2004 (A&A 425, 1161; abstract: "the implementation of the wavelet transform allows us to obtain
a good immunity of the fringe processing to false detections and large amplitude perturbations by the
atmospheric piston effect") compute a continuous wavelet transform of each normalised interferogram and both
select the scans and estimate μ² from it. Their exact parameters are not public (docs/methods.md §1.2
step 6 and §1.3 [unverified]); this module implements the method with documented choices:

* CWT with a complex Morlet wavelet ``cmorB-C`` (pywavelets ``pywt.cwt``, FFT method), ``n_scales`` scales
  whose centre frequencies are uniform over the μ² integration band [Hz]. B = 1.5 (time rms of the wavelet
  √(B/2)/f ≈ 0.87 fringe periods): short enough to resolve a phase step inside the ≈ 5-fringe packet, long
  enough to keep ≈ 6 % frequency resolution.
* Wavelet μ²: the energy Σ|W|² over the band scales and a time window of ± ``window_coherence_lengths``
  around the packet, minus its white-noise expectation (noise variance per frame × Σ|ψ_a|² per scale ×
  window length), divided by the same energy of a noiseless unit-μ model packet (the band shape's coherence
  function, at the scan's own white-light-fringe OPD and fringe-frequency scale). The estimator is thus
  normalised exactly like the Fourier one but ignores energy outside the packet's time window.
* Piston-jump test: the phase of W·conj(W_model) along the ridge scale (nearest to the packet's fringe
  frequency) over the packet core (model power > ¼ of its maximum) must be a smooth function of time: a
  weighted quadratic fit (which absorbs a piston speed and acceleration) leaves a residual rms that, for a
  step δ in OPD at the packet centre, grows as ≈ π δ/λ × (core fraction after the jump): 0.5 µm → ≈ 0.4 rad.
  The expected noise part (phase variance σ_W²/(2|W|²)) is computed per scan and returned.
* Wavelet fringe frequency: |W|²-weighted mean scale frequency over the window.
"""

from __future__ import annotations

import numpy as np
import pywt
from numpy.typing import NDArray

#: Complex Morlet wavelet: bandwidth B = 1.5, centre frequency C = 1 (pywavelets ``cmorB-C`` naming).
WAVELET = "cmor1.5-1.0"


def _scales(freqs_hz: NDArray, dt_s: float, wavelet: str) -> NDArray:
    return pywt.frequency2scale(wavelet, freqs_hz * dt_s)


def cwt(signal: NDArray, freqs_hz: NDArray, dt_s: float, wavelet: str = WAVELET) -> NDArray:
    """Continuous wavelet transform along the last axis.

    Parameters
    ----------
    signal : ndarray, shape (n_scan, n)
        Interferograms (dimensionless).
    freqs_hz : ndarray, shape (n_scales,)
        Centre frequencies of the scales [Hz].
    dt_s : float
        Frame period [s].
    wavelet : str
        pywavelets continuous wavelet name.

    Returns
    -------
    ndarray of complex, shape (n_scales, n_scan, n)
        Wavelet coefficients W(a, τ).
    """
    coef, _ = pywt.cwt(signal, _scales(freqs_hz, dt_s, wavelet), wavelet, sampling_period=dt_s, method="fft",
                       axis=-1)
    return coef


def filter_energy(n: int, freqs_hz: NDArray, dt_s: float, wavelet: str = WAVELET) -> NDArray:
    """Σ_t |ψ_a(t)|² of each scale's filter (response energy to a unit impulse).

    White noise of variance σ² per frame gives E|W(a, τ)|² = σ² × this, away from the scan edges.

    Parameters
    ----------
    n : int
        Scan length [frames] (the impulse sits in the middle of a 4 n series).
    freqs_hz : ndarray, shape (n_scales,)
        Centre frequencies of the scales [Hz].
    dt_s : float
        Frame period [s].
    wavelet : str
        pywavelets continuous wavelet name.

    Returns
    -------
    ndarray, shape (n_scales,)
        Filter energy of each scale (dimensionless).
    """
    imp = np.zeros((1, 4 * n))
    imp[0, 2 * n] = 1.0
    w = cwt(imp, freqs_hz, dt_s, wavelet)[:, 0, :]
    return np.sum(np.abs(w) ** 2, axis=1)


def wavelet_analysis(ic: NDArray, model: NDArray, *, dt_s: float, freqs_hz: NDArray, centre_index: NDArray,
                     half_window_frames: NDArray, ridge_freq_hz: NDArray, noise_var: NDArray,
                     wavelet: str = WAVELET) -> dict[str, NDArray]:
    """Wavelet μ², fringe frequency and phase-smoothness of each scan.

    Parameters
    ----------
    ic : ndarray, shape (n_scan, n)
        Normalised interferograms, not apodised (dimensionless).
    model : ndarray, shape (n_scan, n)
        Noiseless unit-μ model packet of each scan (same position, phase and frequency scale).
    dt_s : float
        Frame period [s].
    freqs_hz : ndarray, shape (n_scales,)
        Scale centre frequencies covering the integration band [Hz].
    centre_index : ndarray, shape (n_scan,)
        Fractional frame index of the packet (coherence-envelope maximum).
    half_window_frames : ndarray, shape (n_scan,)
        Half-width of the time window integrated for μ² [frames].
    ridge_freq_hz : ndarray, shape (n_scan,)
        Packet fringe frequency [Hz]; the ridge is the scale nearest to it.
    noise_var : ndarray, shape (n_scan,)
        White-noise variance of ``ic`` per frame (dimensionless²).
    wavelet : str
        pywavelets continuous wavelet name.

    Returns
    -------
    dict of ndarray, each shape (n_scan,)
        ``mu2`` (wavelet μ²), ``mu2_bias`` (subtracted noise energy / model energy), ``frequency_hz``
        (|W|²-weighted mean frequency [Hz]), ``phase_residual_rad`` (weighted rms of the quadratic-fit
        residual of the ridge phase relative to the model [rad]), ``phase_noise_rad`` (its expected
        noise part [rad]).
    """
    n_scan, n = ic.shape
    w = cwt(ic, freqs_hz, dt_s, wavelet)           # (s, scan, n)
    wm = cwt(model, freqs_hz, dt_s, wavelet)
    pw, pm = np.abs(w) ** 2, np.abs(wm) ** 2
    j = np.arange(n)[None, :]
    win = np.abs(j - centre_index[:, None]) <= half_window_frames[:, None]      # (scan, n)
    e_data = np.sum(pw * win[None], axis=(0, 2))
    e_model = np.sum(pm * win[None], axis=(0, 2))
    h2 = filter_energy(n, freqs_hz, dt_s, wavelet)
    e_noise = noise_var * win.sum(axis=1) * h2.sum()
    with np.errstate(invalid="ignore", divide="ignore"):
        mu2 = (e_data - e_noise) / e_model
        bias = e_noise / e_model
        freq = np.sum(pw * win[None] * freqs_hz[:, None, None], axis=(0, 2)) / e_data

    # ridge phase relative to the model, over the packet core
    k = np.argmin(np.abs(freqs_hz[:, None] - ridge_freq_hz[None, :]), axis=0)   # (scan,)
    rows = np.arange(n_scan)
    wr, wmr = w[k, rows], wm[k, rows]                                          # (scan, n)
    core = np.abs(wmr) ** 2 > 0.25 * np.max(np.abs(wmr) ** 2, axis=1, keepdims=True)
    rel = wr * np.conj(wmr)
    resid = np.full(n_scan, np.nan)
    pnoise = np.full(n_scan, np.nan)
    for s in range(n_scan):
        c = np.flatnonzero(core[s])
        if c.size < 5 or not np.all(np.isfinite(rel[s, c])):
            continue
        phi = np.unwrap(np.angle(rel[s, c]))
        wt = np.abs(wr[s, c]) ** 2
        t = (c - c.mean()) / max(1.0, c.size / 2)
        if not (np.all(np.isfinite(wt)) and np.sum(wt) > 0):
            resid[s], pnoise[s] = np.inf, 0.0  # no usable ridge (noise-dominated scan): rejected downstream
            continue
        try:
            coef = np.polyfit(t, phi, 2, w=np.sqrt(wt))
        except np.linalg.LinAlgError:
            resid[s], pnoise[s] = np.inf, 0.0  # ill-conditioned ridge-phase fit: rejected downstream
            continue
        r = phi - np.polyval(coef, t)
        resid[s] = np.sqrt(np.sum(wt * r ** 2) / np.sum(wt))
        # phase variance σ_W²/(2|W|²) per sample, weighted like the residual; the 3 fitted parameters remove
        # part of it (factor (m-3)/m)
        pnoise[s] = np.sqrt(c.size * noise_var[s] * h2[k[s]] / (2.0 * np.sum(wt)) * max(c.size - 3, 1) / c.size)
    return {"mu2": mu2, "mu2_bias": bias, "frequency_hz": freq, "phase_residual_rad": resid,
            "phase_noise_rad": pnoise}
