"""VINCI data reduction: the FLUOR/VINCI estimators of the squared coherence factor μ².

Implements docs/methods.md §1.2 steps 0-7 on one batch (step 8, the transfer-function calibration, is
:mod:`imod.drs.calibration`; the wavelet analysis is :mod:`imod.drs.wavelet`):

0. Background: the mean of the sky frames (``TARTYP = 'S'``) is subtracted from every channel; with
   ``bias_method='background'`` their power spectrum, through the same normalisation, is the noise bias
   (CdF97 §7).
1. κ from the single-beam frames ('A', 'B') when present (κ_nA = ⟨I_n⟩/⟨P_A⟩ with only beam A open), else
   the batch fit below.
6. Besides the Fourier tests below, the wavelet analysis (complex Morlet CWT) gives a wavelet μ² per scan
   and rejects scans whose ridge phase (relative to a model packet) is not smooth: piston jumps of 0.3-1 µm
   that the envelope test misses and that bias μ² by −3 to −25 %. Then iterative k-σ clipping.

Band shape: the μ² normalisation uses the coherence envelope |Γ(u)|² of the configured spectral density s(σ)
(``band_shape``): flat in wavenumber, or flat photon density per unit wavelength (s ∝ 1/σ², what imod.vinci.synthesis
simulates). With the flat-band normalisation the latter would read Δσ ∫ s² dσ = 1.011 times too high.

Parameters: :class:`Reduction` (the ``drs`` config section) and :class:`ReductionMethod` (method constants the
config does not expose: apodization, band margin, bias windows, edge margin, envelope-mismatch limit, ...).

Method (Coudé du Foresto, Ridgway & Mariotti 1997, A&AS 121, 379, "CdF97"; Kervella et al. 2004,
A&A 425, 1161, "K04"; pndrs ``pndrsProcess.i`` / ``pndrsSignal.i``):

1. κ matrix: least squares of Ĩ_n on (P̃_A, P̃_B) over all frames of the batch, no constant term, where ~
   is the photometry low-pass of step 2 applied to every signal (CdF97 §8: "best linear fit to I of P_A and
   P_B"; fringes are zero-mean and high-frequency, so the low-pass removes them).
2. Photometry: zero-phase Butterworth low-pass of P_A, P_B per scan (``scipy.signal.sosfiltfilt``, order 8),
   cut-off ``photometry_cutoff_hz`` (config default 30 Hz; None: v/λ_max/4 = 36.7 Hz for 352 µm/s) — a stand-in
   for the Wiener filter of CdF97 §7 / pndrs ``pndrsSignalWienerFiltering``.
3. Normalisation (CdF97 §6):
   I_n^c = (I_n − κ_nA P̃_A − κ_nB P̃_B) / (2 √(κ_nA κ_nB P̃_A P̃_B)),
   I^c = (I_1^c − I_2^c)/2, per-scan mean removed, then apodised by the same window A_j for every scan
   (default Tukey, α = 0.5).
4. Power spectrum: X_m = FFT_j(A_j I^c_j) at temporal frequencies f_m = m f_s / N (f_s frame rate, N frames
   per scan); the fringe band is [v/λ_max, v/λ_min] with v the scan speed measured from ``LOCALOPD``.
5. Bias and μ²: per scan, the white-noise bias B_m = a + b f_m is fitted to |X_m|² in two out-of-band
   windows (pndrs ``pndrsScanComputeAmp2PerScan``, bias method 2), and

       μ² = (4/N) Σ_{m ∈ band'} (|X_m|² − B_m)  /  Σ_j A_j² sinc²(π Δσ (x_j − x̂_0)),

   band' being the fringe band widened by ``band_margin`` times its width on each side (default 1:
   117-205 Hz for 147-176 Hz; it keeps the energy of packets whose frequency piston shifts by up to
   ~20 %, cf. pndrs K band 0.38-0.62 µm⁻¹), Δσ = 1/λ_min − 1/λ_max, x_j the OPD of frame j and x̂_0 the
   measured white-light-fringe OPD.

   Derivation: for an unresolved source, I^c = Re Γ(x − x_0) with Γ(u) = ∫ s(σ) e^{2iπσu} dσ, ∫ s = 1;
   for a flat (top-hat in wavenumber) band |Γ(u)|² = sinc²(π Δσ u). Parseval gives
   (2/N) Σ_{m>0} |X_m|² = Σ_j A_j² (Re Γ_j)² ≈ ½ Σ_j A_j² |Γ_j|² (the term in Γ² oscillates at 2σ_0 and
   sums to ≈ 0), hence μ² = V² exactly in expectation. The denominator is the envelope-weighted window
   energy (the pndrs ``norm²`` of ``pndrsComputeCoherentNorm2``, with the photometry already divided
   out), so μ² does not depend on where the packet sits in the scan, nor on the window. With A ≡ 1 and
   the whole packet in the scan it is the constant 1/(Δσ Δx) (Δx = v/f_s) for a flat band, i.e.
   μ² = 2 T Δf_band ∫_band' (PSD − bias) df with T = N/f_s, Δf_band = v Δσ and PSD the one-sided
   density 2|X_m|²/(N f_s) [1/Hz]. With the true band shape in the denominator the estimator returns V²
   for any s(σ); a wrong shape leaves a constant factor that cancels in the calibration.

   x̂_0 is the maximum (3-point parabola) of the envelope |z| of the analytic signal of the non-apodised
   I^c, band-passed around the packet's own fringe frequency, corrected once by the offset that the same
   processing gives on a noiseless top-hat packet placed at the first estimate (scan truncation and the
   sharp band-pass bias the raw peak by up to 0.08 µm near the edges).
6. Selection (K04 abstract: automated selection of interferograms; CdF97 §7). A scan is rejected if
   min P̃_A or min P̃_B < ``min_photometry_sigma`` × photometric noise rms; the packet is closer than
   ``edge_margin_coherence_lengths`` × 1/Δσ to a scan edge; the fringe frequency (peak of the PSD smoothed
   by a box of the fringe-band width) departs from v/λ_0 by more than ``max_frequency_offset``
   (piston speed); or the coherence envelope, rescaled by the scan's own fringe frequency, differs in shape
   from the batch-median envelope by more than ``max_envelope_mismatch`` + 4 × its noise expectation
   (packet split or distorted: piston jump). Non-finite scans are rejected too. Reasons are recorded.
7. Batch: vis2 = mean of μ² over accepted scans; vis2_err = standard deviation of the means of
   ``bootstrap_samples`` resamples of the accepted scans (pndrs ``pndrsSignalComputeAmp2Ratio``), seeded.

Not corrected (common to target and calibrator, or second order): fringe smearing within a frame
(contrast × sinc(π Δx/λ)); the μ² loss ∝ v/(v + v_piston) of packets crossed at a different speed; the
positive bias ≈ σ²(P̃_A)/P_A² + σ²(P̃_B)/P_B² from dividing by noisy photometry (2e-4 at 1000 adu/frame).
"""

from __future__ import annotations

import logging
import warnings
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any, ClassVar

import numpy as np
import xarray as xr
from numpy.typing import NDArray
from scipy import signal

from imod.config.params import ConfigParams, check
from imod.io.netcdf import MJD_EPOCH, time_var, var
from imod.progress import Progress
from imod.vinci.fits import VinciRaw

log = logging.getLogger(__name__)

#: Wavelet used by the time-frequency analysis (see imod.drs.wavelet.WAVELET).
WAVELET_NAME = "cmor1.5-1.0"

#: Widening of the band used for the coherence envelope, each side, as a fraction of the fringe-band width.
_ENVELOPE_MARGIN = 0.25

#: κ coefficients: output I_n per unit of beam photometry P_A, P_B (adu/adu).
KAPPA_NAMES = ("I1_PA", "I1_PB", "I2_PA", "I2_PB")

#: Spectral density shapes of the band (:func:`band_spectrum`; config key ``drs.band_shape``).
BAND_SHAPES = ("flat_wavenumber", "flat_wavelength")

#: Sources of the κ matrix (config key ``drs.kappa_source``; a mapping of :data:`KAPPA_NAMES` also works).
KAPPA_SOURCES = ("auto", "fit", "calibration")

#: Noise-bias methods (config key ``drs.bias_method``).
BIAS_METHODS = ("fit", "background")

#: Per-scan μ² estimators averaged into the batch vis2 (config key ``drs.estimator``).
ESTIMATORS = ("fourier", "wavelet")


def band_spectrum(band_min_m: float, band_max_m: float, shape: str, n: int = 256
                  ) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Normalised spectral density s(σ) of the detected fringes over the band (∫ s dσ = 1).

    Parameters
    ----------
    band_min_m, band_max_m : float
        Band edges [m] (top-hat transmission).
    shape : {"flat_wavenumber", "flat_wavelength"}
        "flat_wavenumber": s constant in σ; "flat_wavelength": photon density flat per unit wavelength,
        s(σ) ∝ |dλ/dσ| = 1/σ² (what ``imod.vinci.synthesis`` simulates: channels uniform in σ with photon weights ∝ dλ).
    n : int
        Number of wavenumber samples (midpoints).

    Returns
    -------
    sigma_m : ndarray, shape (n,)
        Wavenumbers [1/m].
    s : ndarray, shape (n,)
        Density [m] with Σ s Δσ = 1.
    """
    if shape not in BAND_SHAPES:
        raise ValueError(f"band_shape = {shape!r}; expected one of {BAND_SHAPES}")
    s1, s2 = 1.0 / band_max_m, 1.0 / band_min_m
    d = (s2 - s1) / n
    sigma = s1 + (np.arange(n) + 0.5) * d
    dens = np.ones(n) if shape == "flat_wavenumber" else sigma ** -2.0
    return sigma, dens / (dens.sum() * d)


def equivalent_width_factor(band_min_m: float, band_max_m: float, shape: str) -> float:
    """Δσ ∫ s² dσ: the factor by which a flat-band normalisation overestimates μ² for the shape s (≥ 1).

    Parameters
    ----------
    band_min_m, band_max_m : float
        Band edges [m].
    shape : {"flat_wavenumber", "flat_wavelength"}
        Spectral density shape (:func:`band_spectrum`).

    Returns
    -------
    float
        1 for "flat_wavenumber"; 1.0111 for "flat_wavelength" over 2.0-2.4 µm.
    """
    sigma, dens = band_spectrum(band_min_m, band_max_m, shape, 4096)
    d = sigma[1] - sigma[0]
    return float((sigma[-1] - sigma[0] + d) * np.sum(dens ** 2) * d)


class CoherenceFunction:
    """Γ(u) = ∫ s(σ) e^{2iπσu} dσ of a band shape, tabulated as e^{2iπσ̄u} H(u) with a slow envelope H.

    Parameters
    ----------
    band_min_m, band_max_m : float
        Band edges [m] (:func:`band_spectrum`).
    shape : {"flat_wavenumber", "flat_wavelength"}
        Spectral density shape (:func:`band_spectrum`).
    u_max_m : float
        Largest |u| needed [m].
    step_m : float
        Table step [m] (linear interpolation of the slow envelope; 0.05 µm gives < 1e-4 relative error).
    """

    def __init__(self, band_min_m: float, band_max_m: float, shape: str, u_max_m: float, step_m: float = 5e-8):
        sigma, dens = band_spectrum(band_min_m, band_max_m, shape)
        d = sigma[1] - sigma[0]
        self.sigma_mean_m = float(np.sum(sigma * dens) * d)            # [1/m]
        n = int(np.ceil(u_max_m / step_m)) + 2
        self.u = np.arange(-n, n + 1) * step_m
        self.h = np.exp(2j * np.pi * np.outer(self.u, sigma - self.sigma_mean_m)) @ (dens * d)

    def envelope(self, u: NDArray) -> NDArray[np.complex128]:
        """Slow complex envelope H(u) (|H(0)| = 1)."""
        return np.interp(u, self.u, self.h.real) + 1j * np.interp(u, self.u, self.h.imag)

    def __call__(self, u: NDArray) -> NDArray[np.complex128]:
        """Γ(u), complex, same shape as ``u`` [m]."""
        return np.exp(2j * np.pi * self.sigma_mean_m * u) * self.envelope(u)


def _window(name: str, n: int, tukey_alpha: float) -> NDArray[np.float64]:
    if name == "hann":
        return signal.windows.hann(n, sym=True)
    if name == "tukey":
        return signal.windows.tukey(n, alpha=tukey_alpha, sym=True)
    if name in ("none", "boxcar"):
        return np.ones(n)
    raise ValueError(f"apodization = {name!r}; expected 'tukey', 'hann' or 'none'")


def _fit_kappa(i_n: NDArray, pa: NDArray, pb: NDArray) -> tuple[float, float]:
    """Least squares i_n ≈ κ_A pa + κ_B pb over all frames (2x2 normal equations)."""
    a = np.array([[np.dot(pa, pa), np.dot(pa, pb)], [np.dot(pa, pb), np.dot(pb, pb)]])
    b = np.array([np.dot(pa, i_n), np.dot(pb, i_n)])
    if 1.0 - a[0, 1] ** 2 / (a[0, 0] * a[1, 1]) < 1e-6:
        raise ValueError("kappa fit is degenerate: P_A and P_B are proportional (no independent photometric "
                         "fluctuations); pass kappa_source as a mapping of the four coefficients")
    ka, kb = np.linalg.solve(a, b)
    return float(ka), float(kb)


def _parabolic_peak(y: NDArray, k: NDArray) -> NDArray:
    """Sub-sample offset of the maximum of each row of ``y`` at integer index ``k`` (3-point parabola)."""
    n = y.shape[1]
    k = np.clip(k, 1, n - 2)
    rows = np.arange(y.shape[0])
    ym, y0, yp = y[rows, k - 1], y[rows, k], y[rows, k + 1]
    denom = ym - 2 * y0 + yp
    with np.errstate(invalid="ignore", divide="ignore"):
        off = np.where(denom < 0, 0.5 * (ym - yp) / denom, 0.0)
    return k + np.clip(off, -0.5, 0.5)


def _half_max_width(env: NDArray, peak: NDArray) -> NDArray:
    """Full width at half maximum (in samples, linearly interpolated) of each row around ``peak``."""
    n_scan, n = env.shape
    rows = np.arange(n_scan)
    kpk = np.clip(np.rint(peak).astype(int), 0, n - 1)
    half = 0.5 * env[rows, kpk]
    below = env < half[:, None]
    j = np.arange(n)[None, :]
    left = np.where(below & (j < kpk[:, None]), j, -1).max(axis=1)
    right = np.where(below & (j > kpk[:, None]), j, n).min(axis=1)
    width = np.full(n_scan, np.nan)
    ok = (left >= 0) & (right < n)
    lo, hi = left[ok], right[ok]
    r = rows[ok]
    # linear interpolation of the half-level crossings
    xl = lo + (half[ok] - env[r, lo]) / (env[r, lo + 1] - env[r, lo])
    xr_ = hi - (half[ok] - env[r, hi]) / (env[r, hi - 1] - env[r, hi])
    width[ok] = xr_ - xl
    return width


def _envelope_peak(ic: NDArray, x: NDArray, keep: NDArray[np.bool_]
                   ) -> tuple[NDArray, NDArray, NDArray, NDArray]:
    """Coherence-envelope maximum of each scan.

    Parameters
    ----------
    ic : ndarray, shape (n_scan, n)
        Interferograms (dimensionless).
    x : ndarray, shape (n_scan, n)
        OPD of each frame [m].
    keep : ndarray of bool, shape (n,) or (n_scan, n)
        Positive frequencies (``numpy.fft.fftfreq`` order) kept for the analytic signal.

    Returns
    -------
    x_peak : ndarray, shape (n_scan,)
        OPD of the envelope maximum [m] (3-point parabola on |z|², linear interpolation of ``x``).
    z_peak : ndarray of complex, shape (n_scan,)
        Analytic signal at the nearest frame (its argument is the fringe phase there).
    env2 : ndarray, shape (n_scan, n)
        Squared envelope |z|².
    j_peak : ndarray, shape (n_scan,)
        Fractional frame index of the maximum.
    """
    n_scan, n = ic.shape
    z = np.fft.ifft(np.where(np.atleast_2d(keep), 2.0 * np.fft.fft(ic, axis=1), 0.0), axis=1)
    env2 = np.abs(z) ** 2
    jpk = _parabolic_peak(env2, np.argmax(env2, axis=1))
    rows = np.arange(n_scan)
    j0 = np.clip(np.floor(jpk).astype(int), 0, n - 2)
    frac = jpk - j0
    x_peak = x[rows, j0] * (1 - frac) + x[rows, j0 + 1] * frac
    z_peak = z[rows, np.clip(np.rint(jpk).astype(int), 0, n - 1)]
    return x_peak, z_peak, env2, jpk


def _envelope_mismatch(env: NDArray, jpk: NDArray, scale: NDArray, half_width: int, noise_var: NDArray,
                       usable: NDArray[np.bool_]) -> tuple[NDArray, NDArray]:
    """Shape mismatch of each coherence envelope with the batch-median envelope.

    Parameters
    ----------
    env : ndarray, shape (n_scan, n)
        Envelopes |z| (dimensionless).
    jpk : ndarray, shape (n_scan,)
        Fractional frame index of each envelope maximum.
    scale : ndarray, shape (n_scan,)
        Frequency scale of each packet (its envelope is narrower by this factor); undone before comparing.
    half_width : int
        Half-width of the compared segment [frames, at scale 1].
    noise_var : ndarray, shape (n_scan,)
        Noise variance of z per frame (from the fitted bias).
    usable : ndarray of bool, shape (n_scan,)
        Scans that enter the median template (at least 3 are needed, else NaN is returned).

    Returns
    -------
    mismatch : ndarray, shape (n_scan,)
        1 − cos² of the angle between the aligned, rescaled envelope and the template, minus the expected
        noise contribution (so ≈ 0 for an undistorted packet at any SNR).
    noise_part : ndarray, shape (n_scan,)
        The expected noise contribution ½ n_w σ_z² / Σ |z|² that was subtracted.
    """
    n_scan, n = env.shape
    offs = np.arange(-half_width, half_width + 1)
    pos = jpk[:, None] + offs[None, :] / scale[:, None]
    inside = (pos >= 0) & (pos <= n - 1)
    j0 = np.clip(np.floor(pos).astype(int), 0, n - 2)
    frac = np.clip(pos - j0, 0.0, 1.0)
    rows = np.arange(n_scan)[:, None]
    seg = np.where(inside, env[rows, j0] * (1 - frac) + env[rows, j0 + 1] * frac, np.nan)
    energy = np.nansum(seg ** 2, axis=1)
    n_in = inside.sum(axis=1)
    with np.errstate(invalid="ignore", divide="ignore"):
        unit = seg / np.sqrt(energy)[:, None]
        noise_part = 0.5 * n_in / scale * noise_var / energy
    if usable.sum() < 3:
        return np.full(n_scan, np.nan), noise_part
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)  # all-NaN columns (packets at scan edges)
        template = np.nanmedian(unit[usable], axis=0)
    # compare on the part of the segment inside each scan only (packets near an edge are truncated)
    tpl = np.where(inside, np.nan_to_num(template)[None, :], 0.0)
    seg0 = np.nan_to_num(seg)
    with np.errstate(invalid="ignore", divide="ignore"):
        cos2 = np.sum(seg0 * tpl, axis=1) ** 2 / (energy * np.sum(tpl ** 2, axis=1))
    return 1.0 - cos2 - noise_part, noise_part


@dataclass(frozen=True)
class Reduction(ConfigParams):
    """The ``drs`` config section: parameters of the μ² reduction of one batch (steps 0-7).

    Field names are the schema keys of ``drs`` (workflow/schemas/config.schema.yaml), which also gives their
    defaults: build with ``Reduction.from_config(cfg["drs"])``. The ``calibrator`` sub-section is carried by
    :class:`imod.drs.calibration.Calibrator`.

    Parameters
    ----------
    wavelength_m : float
        Effective wavelength λ_0 [m]; the expected fringe frequency is v/λ_0.
    band_min_m, band_max_m : float
        Edges of the band [m] (top-hat transmission); fringe band [v/λ_max, v/λ_min] [Hz].
    photometry_cutoff_hz : float or None
        Cut-off of the zero-phase Butterworth low-pass of P_A, P_B [Hz]. Photometric fluctuations above it
        are treated as noise; keep it below the low bias window (order-8 filtfilt: power gain 2e-4 at 1.3 ×
        cut-off). None (not expressible in a config file) takes 0.25 v/λ_max (36.7 Hz for 352 µm/s and
        λ_max = 2.4 µm).
    min_photometry_sigma : float
        Reject a scan if min P̃_A or min P̃_B < this × the photometric noise rms (CdF97 §7: 3-10).
    max_frequency_offset : float
        Reject a scan whose fringe frequency departs from v/λ_0 by more than this fraction (piston speed).
    bootstrap_samples : int
        Number of bootstrap resamples of the accepted scans for ``vis2_err``.
    seed : int
        Seed of the bootstrap generator.
    band_shape : {"flat_wavelength", "flat_wavenumber"}
        Spectral density of the detected fringes (:func:`band_spectrum`); the μ² normalisation uses its
        coherence envelope |Γ|², so μ² = V² for either shape (a flat-band normalisation applied to a
        "flat_wavelength" band would overestimate μ² by :func:`equivalent_width_factor` = 1.011).
    kappa_source : {"auto", "fit", "calibration"} or mapping
        "fit": least squares over the batch; "calibration": from the single-beam frames of the file
        (``TARTYP`` 'A': κ_nA = ⟨I_n⟩/⟨P_A⟩; 'B': κ_nB = ⟨I_n⟩/⟨P_B⟩, background subtracted; CdF97 §8,
        docs/methods.md §1.2 step 1); "auto": "calibration" when both kinds of frames are present, else "fit";
        or (programmatic use) a mapping with keys ``I1_PA``, ``I1_PB``, ``I2_PA``, ``I2_PB`` (adu/adu).
    bias_method : {"fit", "background"}
        "fit": a + b f fitted out of band per scan (pndrs; includes photon noise); "background": PSD of the
        sky frames through the same normalisation (CdF97 §7; detector noise only, for faint sources where
        it dominates). Needs ≥ one full scan length of 'S' frames.
    wavelet : bool
        Run the wavelet analysis (:mod:`imod.drs.wavelet`): wavelet μ², ridge-phase piston-jump test.
    max_phase_residual_rad : float
        Reject a scan whose ridge-phase residual exceeds this plus 3 × its noise expectation [rad]
        (piston jump; a 0.5 µm jump at the packet centre gives ≈ 0.4 rad in K).
    sigma_clip : float
        Iterative k-σ clipping of the μ² of the otherwise accepted scans (0 disables); needs ≥ 5 scans.
        4: a Gaussian batch of 500 scans then loses 0.03 good scans on average (3σ: 1.4), and the
        clipping bias of the skewed low-SNR μ² distribution stays negligible (docs/methods.md §1.2 suggests k ≈ 3
        [unverified]).
    estimator : {"fourier", "wavelet"}
        Which per-scan μ² the batch ``vis2`` averages (both are always stored when ``wavelet``).
    """

    SECTION: ClassVar[str] = "drs"
    IGNORED: ClassVar[frozenset[str]] = frozenset({"calibrator"})

    wavelength_m: float
    band_min_m: float
    band_max_m: float
    photometry_cutoff_hz: float | None
    min_photometry_sigma: float
    max_frequency_offset: float
    bootstrap_samples: int
    seed: int
    band_shape: str
    kappa_source: str | Mapping[str, float]
    bias_method: str
    wavelet: bool
    max_phase_residual_rad: float
    sigma_clip: float
    estimator: str

    def __post_init__(self) -> None:
        self.check_finite()
        s = self.SECTION
        for key in ("wavelength_m", "band_min_m", "band_max_m", "max_frequency_offset", "max_phase_residual_rad"):
            check(getattr(self, key) > 0, s, key, getattr(self, key), "> 0")
        check(self.band_min_m < self.band_max_m, s, "band_min_m", self.band_min_m,
              f"< band_max_m = {self.band_max_m!r}")
        check(self.photometry_cutoff_hz is None or self.photometry_cutoff_hz > 0, s, "photometry_cutoff_hz",
              self.photometry_cutoff_hz, "> 0 (or None: 0.25 v/lambda_max)")
        check(self.min_photometry_sigma >= 0, s, "min_photometry_sigma", self.min_photometry_sigma, ">= 0")
        check(self.sigma_clip >= 0, s, "sigma_clip", self.sigma_clip, ">= 0 (0: no clipping)")
        for key in ("bootstrap_samples", "seed"):
            value = getattr(self, key)
            check(isinstance(value, int | np.integer) and not isinstance(value, bool) and value >= 0, s, key, value,
                  "an integer >= 0")
        check(self.band_shape in BAND_SHAPES, s, "band_shape", self.band_shape, f"one of {BAND_SHAPES}")
        if isinstance(self.kappa_source, str):
            check(self.kappa_source in KAPPA_SOURCES, s, "kappa_source", self.kappa_source,
                  f"one of {KAPPA_SOURCES} or a mapping of {KAPPA_NAMES}")
        else:
            check(isinstance(self.kappa_source, Mapping) and set(KAPPA_NAMES) <= set(self.kappa_source), s,
                  "kappa_source", self.kappa_source, f"one of {KAPPA_SOURCES} or a mapping of {KAPPA_NAMES}")
        check(self.bias_method in BIAS_METHODS, s, "bias_method", self.bias_method, f"one of {BIAS_METHODS}")
        check(isinstance(self.wavelet, bool | np.bool_), s, "wavelet", self.wavelet, "true or false")
        check(self.estimator in ESTIMATORS, s, "estimator", self.estimator, f"one of {ESTIMATORS}")
        check(self.estimator != "wavelet" or self.wavelet, s, "estimator", self.estimator,
              "'fourier' when wavelet is false (the wavelet estimator needs wavelet: true)")

    @property
    def coherence_length_m(self) -> float:
        """Coherence length 1/Δσ of the band [m] (Δσ = 1/λ_min − 1/λ_max)."""
        return 1.0 / (1.0 / self.band_min_m - 1.0 / self.band_max_m)


@dataclass(frozen=True)
class ReductionMethod:
    """Method constants of :func:`reduce_batch` that the config does not expose (defaults are the method's).

    Parameters
    ----------
    photometry_filter_order : int
        Butterworth order of the photometry low-pass (applied forward and backward, so the magnitude
        response is squared).
    apodization : {"tukey", "hann", "none"}
        Window A_j applied to every scan before the FFT (same window for all scans).
    tukey_alpha : float
        Taper fraction of the Tukey window (0.5: flat over the central half of the scan).
    band_margin : float
        Widening of the μ² integration band on each side, as a fraction of the fringe-band width
        (1: the band [v/λ_max, v/λ_min] becomes 117-205 Hz for 352 µm/s).
    bias_windows_hz : ((f_lo0, f_lo1), (f_hi0, f_hi1)) or None
        Out-of-band windows [Hz] where the white-noise bias a + b f is fitted; None: (0.35 v/λ_max,
        0.7 v/λ_max) and (end of the integration band + 0.2 v/λ_min, 0.95 f_s/2), i.e. (51, 103) and
        (240, 380) Hz for 352 µm/s at 800 Hz.
    edge_margin_coherence_lengths : float
        Reject a scan whose packet is closer than this many coherence lengths 1/Δσ to a scan edge.
    max_envelope_mismatch : float
        Reject a scan whose rescaled coherence envelope differs from the batch-median envelope by more than
        this (1 − cos², over ±2.5 coherence lengths) plus 4 × its noise expectation. Needs ≥ 3 usable scans.
    frame_rate_hz : float or None
        Override of the frame rate [Hz]; None: ``raw.frame_rate_hz`` (header DET FRAM FREQ or 1/EXPTIME).
    background : {"auto", "none"}
        Step 0: "auto" subtracts the mean of the 'S' frames from every channel when there are any.
    wavelet_scales : int
        Number of CWT scales across the integration band.
    wavelet_window_coherence_lengths : float
        Half-width of the time window of the wavelet μ² [coherence lengths 1/Δσ].
    """

    photometry_filter_order: int = 8
    apodization: str = "tukey"
    tukey_alpha: float = 0.5
    band_margin: float = 1.0
    bias_windows_hz: tuple[tuple[float, float], tuple[float, float]] | None = None
    edge_margin_coherence_lengths: float = 1.0
    max_envelope_mismatch: float = 0.005
    frame_rate_hz: float | None = None
    background: str = "auto"
    wavelet_scales: int = 24
    wavelet_window_coherence_lengths: float = 2.5

    def __post_init__(self) -> None:
        if self.apodization not in ("tukey", "hann", "none", "boxcar"):
            raise ValueError(f"apodization = {self.apodization!r}; expected 'tukey', 'hann' or 'none'")
        if self.background not in ("auto", "none"):
            raise ValueError(f"background = {self.background!r}; expected 'auto' or 'none'")

    @property
    def apodization_label(self) -> str:
        """The window as recorded in the dataset attributes (``tukey(alpha=0.5)``, ``hann``, ``none``)."""
        return self.apodization if self.apodization != "tukey" else f"tukey(alpha={self.tukey_alpha:g})"


@dataclass(frozen=True)
class _ScanPlan:
    """Frame timing, scan speed and frequency plan of one batch (shared by steps 2-7)."""

    n_scan: int
    n: int                      # frames per scan
    fs: float                   # frame rate [Hz]
    dt: float                   # frame period [s]
    v: float                    # scan speed [m/s]
    dx: float                   # OPD step per frame [m]
    x: NDArray                  # (scan, frame) OPD [m]
    coherence_length_m: float
    f0: float                   # v/λ_0 [Hz]
    f1: float                   # v/λ_max [Hz]
    f2: float                   # v/λ_min [Hz]
    margin: float               # widening of the integration band [Hz]
    nyq: float                  # Nyquist frequency [Hz]
    fc: float                   # photometry cut-off [Hz]
    bias_windows: tuple[float, float, float, float]   # bl0, bl1, bh0, bh1 [Hz]


@dataclass(frozen=True)
class _Photometry:
    """Step 2: low-passed photometry P̃_A, P̃_B (scan, frame), the filter, the noise rms and min SNR per scan."""

    sos: NDArray
    pt: dict[str, NDArray]
    noise: dict[str, float]
    snr_min: NDArray


@dataclass(frozen=True)
class _Spectrum:
    """Steps 4-5: power spectrum |X_m|² of the apodised interferograms and its noise bias."""

    freq: NDArray               # (n//2+1,) [Hz]
    power: NDArray              # (scan, n//2+1)
    band: NDArray               # integration-band mask
    bias: NDArray               # (scan, n//2+1)
    coef: NDArray               # (2, scan) bias a + b f
    energy: NDArray             # (scan,) bias-subtracted band energy
    energy_bias: NDArray        # (scan,) bias energy in the band


@dataclass(frozen=True)
class _Fringe:
    """White-light fringe and coherence envelope of each scan."""

    f_fringe: NDArray           # fringe frequency [Hz]
    scale: NDArray              # frequency scale of the packet (piston speed)
    keep: NDArray               # (scan, n) band-pass of the analytic signal
    x_wlf: NDArray              # white-light-fringe OPD [m]
    jpk: NDArray                # fractional frame index of the envelope maximum
    env: NDArray                # (scan, n) envelope |z|
    fwhm_opd: NDArray           # [m]
    gamma_fn: CoherenceFunction
    direction: NDArray          # +1 / -1 (increasing / decreasing OPD)


@dataclass(frozen=True)
class _Selection:
    """Step 6: per-scan acceptance, reasons and the clipping statistics."""

    accepted: NDArray           # int8 (scan,)
    reason_str: NDArray         # object (scan,)
    mu2_used: NDArray           # μ² of the configured estimator
    mismatch: NDArray
    phase_limit: NDArray
    clip_mean: float
    clip_std: float


def _subtract_background(raw: VinciRaw, reduction: Reduction, method: ReductionMethod
                         ) -> tuple[NDArray, dict[str, float]]:
    """Step 0: sky frames and the mean level [adu] of each channel over them (0 without sky frames)."""
    sky = raw.frames_of_type("S")
    bg_level = {k: 0.0 for k in ("PA", "PB", "I1", "I2")}
    if method.background == "auto" and sky.size:
        bg_level = {k: float(np.mean(v[sky])) for k, v in raw.signals.items()}
        log.info("%s: background subtracted from %d sky frames: %s adu", raw.source, sky.size,
                 {k: round(v, 3) for k, v in bg_level.items()})
    if reduction.bias_method == "background" and sky.size < raw.frames_per_scan:
        raise ValueError(f"reduce_batch: {raw.source}: bias_method 'background' needs >= {raw.frames_per_scan} "
                         f"sky frames (TARTYP 'S'); found {sky.size}")
    return sky, bg_level


def _scan_plan(raw: VinciRaw, sig: dict[str, NDArray], reduction: Reduction, method: ReductionMethod) -> _ScanPlan:
    """Frame rate, scan speed from ``LOCALOPD``, fringe and bias bands; checks that they are consistent."""
    n_scan, n = sig["PA"].shape
    if n < 16:
        raise ValueError(f"reduce_batch: {raw.source}: {n} frames per scan is too few")
    fs = float(method.frame_rate_hz if method.frame_rate_hz is not None else raw.frame_rate_hz)
    dt = 1.0 / fs
    x = raw.to_scans(raw.baseline_opd_m)                         # (scan, frame) [m]
    v_scan = np.abs(x[:, -1] - x[:, 0]) / ((n - 1) * dt)          # [m/s]
    v = float(np.median(v_scan))
    if not v > 0:
        raise ValueError(f"reduce_batch: {raw.source}: LOCALOPD does not scan (speed {v} m/s)")
    v_hdr = raw.scan_speed_m_s
    if v_hdr is not None and abs(v_hdr / v - 1) > 0.05:
        log.warning("%s: header DET SCAN SPEED %.4g m/s differs from LOCALOPD speed %.4g m/s; "
                    "using the latter", raw.source, v_hdr, v)
    sigma1, sigma2 = 1.0 / reduction.band_max_m, 1.0 / reduction.band_min_m   # [1/m]
    f1, f2, f0 = v * sigma1, v * sigma2, v / reduction.wavelength_m         # [Hz]
    margin = method.band_margin * (f2 - f1)
    nyq = 0.5 * fs
    if f2 + margin >= nyq:
        raise ValueError(f"reduce_batch: fringe band up to {f2 + margin:.1f} Hz exceeds Nyquist {nyq:.1f} Hz")
    cutoff = reduction.photometry_cutoff_hz
    fc = float(cutoff) if cutoff is not None else 0.25 * f1
    bias_windows_hz = method.bias_windows_hz
    if bias_windows_hz is None:
        bias_windows_hz = ((0.35 * f1, 0.7 * f1), (f2 + margin + 0.2 * f2, 0.95 * nyq))
    (bl0, bl1), (bh0, bh1) = bias_windows_hz
    if not (0 < fc < bl0 < bl1 < f1 - margin and f2 + margin < bh0 < bh1 <= nyq):
        raise ValueError(
            f"reduce_batch: need 0 < photometry cut-off ({fc:.1f}) < low bias window ({bl0:.1f}-{bl1:.1f}) "
            f"< integration band ({f1 - margin:.1f}-{f2 + margin:.1f}) < high bias window "
            f"({bh0:.1f}-{bh1:.1f}) <= Nyquist ({nyq:.1f}) [Hz]")
    if 1.3 * fc > bl0:
        log.warning("%s: photometry cut-off %.1f Hz is close to the low bias window (%.1f Hz): the filtered "
                    "photometric noise may bias the noise estimate", raw.source, fc, bl0)
    return _ScanPlan(n_scan=n_scan, n=n, fs=fs, dt=dt, v=v, dx=v * dt, x=x, coherence_length_m=1.0 / (sigma2 - sigma1),
                     f0=f0, f1=f1, f2=f2, margin=margin, nyq=nyq, fc=fc, bias_windows=(bl0, bl1, bh0, bh1))


def _filter_photometry(sig: dict[str, NDArray], plan: _ScanPlan, order: int) -> _Photometry:
    """Step 2: zero-phase low-pass of P_A, P_B, their noise rms (MAD of the residual) and min SNR per scan."""
    sos = signal.butter(order, plan.fc, btype="low", fs=plan.fs, output="sos")
    pt = {k: signal.sosfiltfilt(sos, sig[k], axis=1) for k in ("PA", "PB")}
    noise = {k: 1.4826 * float(np.median(np.abs(sig[k] - pt[k] - np.median(sig[k] - pt[k]))))
             for k in ("PA", "PB")}
    with np.errstate(divide="ignore", invalid="ignore"):
        snr_min = np.minimum(pt["PA"].min(axis=1) / noise["PA"], pt["PB"].min(axis=1) / noise["PB"])
    return _Photometry(sos=sos, pt=pt, noise=noise, snr_min=snr_min)


def _kappa_matrix(raw: VinciRaw, sig: dict[str, NDArray], phot: _Photometry, bg_level: dict[str, float],
                  kappa_source: str | Mapping[str, float]) -> tuple[dict[str, float], str]:
    """Step 1: κ coefficients (keys :data:`KAPPA_NAMES`) and how they were obtained."""
    cal_a, cal_b = raw.frames_of_type("A"), raw.frames_of_type("B")
    if kappa_source == "auto":
        kappa_source = "calibration" if (cal_a.size and cal_b.size) else "fit"
    if kappa_source == "calibration":
        if not (cal_a.size and cal_b.size):
            raise ValueError(f"reduce_batch: {raw.source}: kappa_source 'calibration' needs single-beam frames "
                             f"TARTYP 'A' and 'B'; found {cal_a.size} and {cal_b.size}")
        kappa = {}
        for out in ("I1", "I2"):
            for beam, idx in (("PA", cal_a), ("PB", cal_b)):
                den = float(np.mean(raw.signals[beam][idx])) - bg_level[beam]
                if not den > 0:
                    raise ValueError(f"reduce_batch: {raw.source}: calibration frames of beam {beam[1]} have "
                                     f"mean {beam} = {den:g} adu after background; expected > 0")
                kappa[f"{out}_{beam}"] = (float(np.mean(raw.signals[out][idx])) - bg_level[out]) / den
    elif isinstance(kappa_source, str):
        if kappa_source != "fit":
            raise ValueError(f"kappa_source = {kappa_source!r}; expected 'fit', 'calibration', 'auto' or a "
                             f"mapping of {KAPPA_NAMES}")
        # regress the low-passed I_n on the low-passed P_A, P_B: the same linear filter on both sides keeps
        # the fit unbiased (filter attenuation near the cut-off cancels) and removes most photon noise
        # from the regressors (errors-in-variables bias) and the fringes from I_n.
        kappa = {}
        pa_all, pb_all = phot.pt["PA"].ravel(), phot.pt["PB"].ravel()
        for out in ("I1", "I2"):
            i_low = signal.sosfiltfilt(phot.sos, sig[out], axis=1).ravel()
            kappa[f"{out}_PA"], kappa[f"{out}_PB"] = _fit_kappa(i_low, pa_all, pb_all)
    else:
        kappa = {k: float(kappa_source[k]) for k in KAPPA_NAMES}
        kappa_source = "given"
    if min(kappa.values()) <= 0:
        raise ValueError(f"reduce_batch: {raw.source}: non-positive kappa coefficient {kappa}")
    return kappa, kappa_source


def _normalise(sig: dict[str, NDArray], pt: dict[str, NDArray], kappa: dict[str, float]
               ) -> tuple[NDArray, NDArray, NDArray]:
    """Step 3: I^c = (I_1^c − I_2^c)/2, mean removed, (scan, frame); the finite-scan mask; P̃_A P̃_B (NaN if ≤ 0)."""
    with np.errstate(divide="ignore", invalid="ignore"):
        pp = np.where((pt["PA"] > 0) & (pt["PB"] > 0), pt["PA"] * pt["PB"], np.nan)
        ic = {}
        for out in ("I1", "I2"):
            ka, kb = kappa[f"{out}_PA"], kappa[f"{out}_PB"]
            ic[out] = (sig[out] - ka * pt["PA"] - kb * pt["PB"]) / (2.0 * np.sqrt(ka * kb * pp))
    icomb = 0.5 * (ic["I1"] - ic["I2"])
    icomb = icomb - icomb.mean(axis=1, keepdims=True)
    finite = np.all(np.isfinite(icomb), axis=1)
    return icomb, finite, pp


def _background_bias(raw: VinciRaw, sky: NDArray, bg_level: dict[str, float], kappa: dict[str, float],
                     window: NDArray, pp: NDArray, band: NDArray, n_scan: int) -> tuple[NDArray, NDArray]:
    """Step 5, ``bias_method='background'``: PSD of the sky frames through the same normalisation.

    The sky frames are taken in segments of one scan length at unit photometry; the detector noise of I^c
    scales as 1/sqrt(P_A P_B) frame by frame, hence the per-scan factor. Returns the bias (scan, n//2+1)
    and the equivalent coefficients (2, scan) of a + b f.
    """
    n = window.size
    nseg = sky.size // n
    seg = {o: (raw.signals[o][sky[:nseg * n]] - bg_level[o]).reshape(nseg, n)
           / (2.0 * np.sqrt(kappa[f"{o}_PA"] * kappa[f"{o}_PB"])) for o in ("I1", "I2")}
    bgc = 0.5 * (seg["I1"] - seg["I2"])
    bgc = bgc - bgc.mean(axis=1, keepdims=True)
    psd_bg = np.mean(np.abs(np.fft.rfft(bgc * window, axis=1)) ** 2, axis=0)     # (n//2+1,)
    with np.errstate(invalid="ignore", divide="ignore"):
        fac = np.sum(window[None, :] ** 2 / pp, axis=1) / np.sum(window ** 2)
    bias = fac[:, None] * psd_bg[None, :]
    coef = np.stack([fac * float(np.mean(psd_bg[band])), np.zeros(n_scan)])
    return bias, coef


def _power_spectrum(icomb_safe: NDArray, window: NDArray, plan: _ScanPlan, bias_method: str,
                    background: tuple[VinciRaw, NDArray, dict[str, float], dict[str, float], NDArray]) -> _Spectrum:
    """Steps 4-5: |X_m|² of the apodised interferograms, the noise bias and the band energies.

    ``background`` = (raw, sky frames, background levels, κ, P̃_A P̃_B), used by ``bias_method='background'``.
    """
    freq = np.fft.rfftfreq(plan.n, plan.dt)                        # [Hz]
    power = np.abs(np.fft.rfft(icomb_safe * window, axis=1)) ** 2  # |X_m|^2, (scan, n//2+1)
    bl0, bl1, bh0, bh1 = plan.bias_windows
    band = (freq >= plan.f1 - plan.margin) & (freq <= plan.f2 + plan.margin)
    bias_mask = ((freq >= bl0) & (freq <= bl1)) | ((freq >= bh0) & (freq <= bh1))
    if bias_mask.sum() < 4 or band.sum() < 3:
        raise ValueError(f"reduce_batch: too few frequency bins (band {band.sum()}, bias {bias_mask.sum()}); "
                         "scans too short")
    # bias fit a + b f (pndrs), vectorised over scans
    design = np.stack([np.ones(bias_mask.sum()), freq[bias_mask]], axis=1)
    coef = np.linalg.pinv(design) @ power[:, bias_mask].T          # (2, scan)
    bias = coef[0][:, None] + coef[1][:, None] * freq[None, :]     # (scan, n//2+1)
    if bias_method == "background":
        raw, sky, bg_level, kappa, pp = background
        bias, coef = _background_bias(raw, sky, bg_level, kappa, window, pp, band, plan.n_scan)
    energy = (2.0 / plan.n) * np.sum(power[:, band] - bias[:, band], axis=1)
    energy_bias = (2.0 / plan.n) * np.sum(bias[:, band], axis=1)
    return _Spectrum(freq=freq, power=power, band=band, bias=bias, coef=coef, energy=energy, energy_bias=energy_bias)


def _fringe_frequency(spec: _Spectrum, plan: _ScanPlan) -> tuple[NDArray, NDArray]:
    """Peak of the bias-subtracted PSD smoothed by a box of the fringe-band width [Hz], and the packet scale."""
    f0, f1, f2, freq = plan.f0, plan.f1, plan.f2, spec.freq
    search = (freq >= 0.3 * f0) & (freq <= min(2.5 * f0, plan.nyq))
    nbox = max(1, int(round((f2 - f1) / (plan.fs / plan.n))))
    smooth = signal.convolve(spec.power - spec.bias, np.ones((1, nbox)) / nbox, mode="same")
    smooth_s = np.where(search[None, :], smooth, np.min(smooth, axis=1, keepdims=True))
    fpk = _parabolic_peak(smooth_s, np.argmax(smooth_s, axis=1))
    f_fringe = np.interp(fpk, np.arange(freq.size), freq)         # [Hz]
    # frequency scale of each packet relative to a piston-free one (piston speed: s = (v + v_p)/v)
    scale = np.clip(f_fringe / (0.5 * (f1 + f2)), 0.5, 2.0)
    return f_fringe, scale


def _white_light_fringe(icomb_safe: NDArray, spec: _Spectrum, plan: _ScanPlan, reduction: Reduction) -> _Fringe:
    """White-light-fringe OPD and coherence envelope of each scan.

    Envelope of the analytic signal of the non-apodised interferogram band-passed around the packet's own
    frequency (the nominal band x scale, +-25% of its width), then one model-based correction of the bias
    that scan truncation and the sharp band-pass put on the peak: the same processing applied to a
    noiseless top-hat packet at the first estimate.
    """
    f_fringe, scale = _fringe_frequency(spec, plan)
    x, f1, f2 = plan.x, plan.f1, plan.f2
    ffull = np.fft.fftfreq(plan.n, plan.dt)
    lo, hi = (f1 - _ENVELOPE_MARGIN * (f2 - f1)) * scale, (f2 + _ENVELOPE_MARGIN * (f2 - f1)) * scale
    keep = (ffull[None, :] >= lo[:, None]) & (ffull[None, :] <= hi[:, None])   # (scan, n)
    x_wlf0, z_pk, env2, jpk = _envelope_peak(icomb_safe, x, keep)
    gamma_fn = CoherenceFunction(reduction.band_min_m, reduction.band_max_m, reduction.band_shape,
                                 u_max_m=2.5 * float(np.max(x.max(axis=1) - x.min(axis=1))), step_m=1e-7)
    direction = np.where(x[:, -1] >= x[:, 0], 1.0, -1.0)          # scans of decreasing OPD too
    u = (x - x_wlf0[:, None]) * (scale * direction)[:, None]     # OPD along the scan, piston-rescaled
    model = np.real(np.exp(1j * np.angle(z_pk))[:, None] * gamma_fn(u))
    x_model = _envelope_peak(model, x, keep)[0]
    x_wlf = x_wlf0 - (x_model - x_wlf0)                            # [m]
    env = np.sqrt(env2)
    fwhm_opd = _half_max_width(env, jpk) * plan.dx                 # [m]
    return _Fringe(f_fringe=f_fringe, scale=scale, keep=keep, x_wlf=x_wlf, jpk=jpk, env=env, fwhm_opd=fwhm_opd,
                   gamma_fn=gamma_fn, direction=direction)


def _packet_mismatch(fringe: _Fringe, spec: _Spectrum, window: NDArray, finite: NDArray, plan: _ScanPlan,
                     reduction: Reduction, method: ReductionMethod) -> tuple[NDArray, NDArray]:
    """Packet shape test (split or distorted packet: piston jump): envelope mismatch and its rejection limit.

    Over +-2.5 coherence lengths, after rescaling each envelope by its frequency scale; noise variance of z per
    frame from the fitted bias: sigma^2 (I^c) = B / sum(A^2), sigma_z^2 = 4 n_keep sigma^2 / N.
    """
    coef, scale = spec.coef, fringe.scale
    noise_var_z = (4.0 * fringe.keep.sum(axis=1) / plan.n * (coef[0] + coef[1] * 0.5 * (plan.f1 + plan.f2) * scale)
                   / np.sum(window ** 2))
    usable = finite & (np.abs(fringe.f_fringe / plan.f0 - 1) <= reduction.max_frequency_offset)
    half_width = int(round(2.5 * plan.coherence_length_m / plan.dx))
    mismatch, mismatch_noise = _envelope_mismatch(fringe.env, fringe.jpk, scale, half_width, noise_var_z, usable)
    mismatch_limit = method.max_envelope_mismatch + 4.0 * mismatch_noise   # noise rms of mismatch ~ 0.6 x noise part
    return mismatch, mismatch_limit


def _fourier_mu2(fringe: _Fringe, spec: _Spectrum, window: NDArray, finite: NDArray, plan: _ScanPlan
                 ) -> tuple[NDArray, NDArray]:
    """Step 5: μ² and its subtracted bias per scan, normalised by the envelope-weighted window energy."""
    denom = np.sum(window[None, :] ** 2 * np.abs(fringe.gamma_fn.envelope(plan.x - fringe.x_wlf[:, None])) ** 2,
                   axis=1)
    mu2 = np.where(finite, 2.0 * spec.energy / denom, np.nan)
    mu2_bias = np.where(finite, 2.0 * spec.energy_bias / denom, np.nan)
    return mu2, mu2_bias


def _wavelet_step(icomb_safe: NDArray, fringe: _Fringe, spec: _Spectrum, window: NDArray, finite: NDArray,
                  plan: _ScanPlan, reduction: Reduction, method: ReductionMethod) -> dict[str, NDArray]:
    """Step 6: wavelet analysis (Kervella et al. 2004): wavelet μ², ridge-phase piston-jump test (NaN if off)."""
    n_scan = plan.n_scan
    if not reduction.wavelet:
        return {k: np.full(n_scan, np.nan) for k in ("mu2", "mu2_bias", "frequency_hz", "phase_residual_rad",
                                                     "phase_noise_rad")}
    from imod.drs.wavelet import wavelet_analysis

    x, f1, f2, margin, scale, coef = plan.x, plan.f1, plan.f2, plan.margin, fringe.scale, spec.coef
    u_final = (x - fringe.x_wlf[:, None]) * (scale * fringe.direction)[:, None]
    wmodel = np.real(fringe.gamma_fn(u_final))
    noise_var_ic = (coef[0] + coef[1] * 0.5 * (f1 + f2) * scale) / np.sum(window ** 2)
    wav = wavelet_analysis(
        icomb_safe, wmodel, dt_s=plan.dt, freqs_hz=np.linspace(f1 - margin, f2 + margin, method.wavelet_scales),
        centre_index=fringe.jpk,
        half_window_frames=method.wavelet_window_coherence_lengths * plan.coherence_length_m / plan.dx / scale,
        ridge_freq_hz=fringe.f_fringe, noise_var=noise_var_ic)
    for key in wav:
        wav[key] = np.where(finite, wav[key], np.nan)
    return wav


def _rejection_reasons(finite: NDArray, snr_min: NDArray, fringe: _Fringe, mismatch: NDArray,
                       mismatch_limit: NDArray, wav: dict[str, NDArray], phase_limit: NDArray, plan: _ScanPlan,
                       reduction: Reduction, method: ReductionMethod) -> list[list[str]]:
    """Step 6: the reasons (possibly none) for rejecting each scan, from every test but the σ clipping."""
    x, f0, f_fringe, x_wlf = plan.x, plan.f0, fringe.f_fringe, fringe.x_wlf
    min_sigma, max_offset = reduction.min_photometry_sigma, reduction.max_frequency_offset
    edge_m = method.edge_margin_coherence_lengths * plan.coherence_length_m
    xmin, xmax = x.min(axis=1), x.max(axis=1)
    edge_dist = np.minimum(x_wlf - xmin, xmax - x_wlf)
    reasons: list[list[str]] = [[] for _ in range(plan.n_scan)]
    tests = [
        (~finite, lambda k: "non-finite normalised interferogram (photometry <= 0)"),
        (finite & (snr_min < min_sigma),
         lambda k: f"low photometry (min {snr_min[k]:.1f} sigma < {min_sigma:g})"),
        (finite & (edge_dist < edge_m),
         lambda k: f"packet near scan edge ({edge_dist[k] * 1e6:.1f} um < {edge_m * 1e6:.1f} um)"),
        (finite & (np.abs(f_fringe / f0 - 1) > max_offset),
         lambda k: f"fringe frequency {f_fringe[k]:.1f} Hz off v/lambda0 = {f0:.1f} Hz by "
                   f"{100 * (f_fringe[k] / f0 - 1):+.0f}% (piston)"),
        (finite & (mismatch > mismatch_limit),
         lambda k: f"distorted packet (envelope mismatch {mismatch[k]:.4f} > {mismatch_limit[k]:.4f}; "
                   "piston jump?)"),
        (finite & (wav["phase_residual_rad"] > phase_limit),
         lambda k: f"piston jump (wavelet ridge-phase residual {wav['phase_residual_rad'][k]:.2f} rad > "
                   f"{phase_limit[k]:.2f} rad)"),
        (finite & (np.abs(wav["frequency_hz"] / f0 - 1) > max_offset),
         lambda k: f"wavelet packet frequency {wav['frequency_hz'][k]:.1f} Hz off v/lambda0 = {f0:.1f} Hz"),
    ]
    for mask, text in tests:
        for k in np.flatnonzero(mask):
            reasons[k].append(text(k))
    return reasons


def _sigma_clip(mu2_used: NDArray, reasons: list[list[str]], sigma_clip: float) -> tuple[float, float]:
    """Iterative k-σ clipping of the scans that passed every other test; appends to ``reasons``; (mean, std)."""
    acc = np.array([not r for r in reasons])
    clip_mean = clip_std = np.nan
    if sigma_clip > 0 and acc.sum() >= 5:
        keep_c = acc.copy()
        for _ in range(20):
            m, sd = float(mu2_used[keep_c].mean()), float(mu2_used[keep_c].std(ddof=1))
            new = acc & (np.abs(mu2_used - m) <= sigma_clip * sd)
            if np.array_equal(new, keep_c) or new.sum() < 5:
                break
            keep_c = new
        clip_mean, clip_std = m, sd
        for k in np.flatnonzero(acc & ~keep_c):
            reasons[k].append(f"sigma-clipped (mu2 {mu2_used[k]:.4f} is {abs(mu2_used[k] - m) / sd:.1f} sigma "
                              f"from {m:.4f})")
    return clip_mean, clip_std


def _select_scans(mu2: NDArray, wav: dict[str, NDArray], finite: NDArray, snr_min: NDArray, fringe: _Fringe,
                  mismatch: tuple[NDArray, NDArray], plan: _ScanPlan, reduction: Reduction,
                  method: ReductionMethod) -> _Selection:
    """Step 6: rejection tests, then σ clipping of the configured estimator's μ²."""
    phase_limit = reduction.max_phase_residual_rad + 3.0 * wav["phase_noise_rad"]
    reasons = _rejection_reasons(finite, snr_min, fringe, mismatch[0], mismatch[1], wav, phase_limit, plan,
                                 reduction, method)
    mu2_used = mu2 if reduction.estimator == "fourier" else wav["mu2"]
    clip_mean, clip_std = _sigma_clip(mu2_used, reasons, reduction.sigma_clip)
    accepted = np.array([not r for r in reasons], dtype=np.int8)
    reason_str = np.array(["; ".join(r) for r in reasons], dtype=object)
    return _Selection(accepted=accepted, reason_str=reason_str, mu2_used=mu2_used, mismatch=mismatch[0],
                      phase_limit=phase_limit, clip_mean=clip_mean, clip_std=clip_std)


def _batch_average(raw: VinciRaw, mu2: NDArray, wav: dict[str, NDArray], sel: _Selection, reduction: Reduction
                   ) -> dict[str, Any]:
    """Step 7: batch means over the accepted scans, bootstrap error, epoch and integration time."""
    n_scan = mu2.size
    acc = sel.accepted.astype(bool)
    vis2_fourier = float(mu2[acc].mean()) if acc.any() else np.nan
    vis2_wavelet = float(wav["mu2"][acc].mean()) if acc.any() else np.nan
    mu2_acc = sel.mu2_used[acc]
    n_acc = int(acc.sum())
    if n_acc == 0:
        log.warning("%s: no scan accepted out of %d", raw.source, n_scan)
        vis2 = vis2_err = np.nan
    else:
        vis2 = float(mu2_acc.mean())
        if n_acc > 1 and reduction.bootstrap_samples > 1:
            rng = np.random.default_rng(reduction.seed)
            draws = rng.integers(0, n_acc, size=(reduction.bootstrap_samples, n_acc))
            vis2_err = float(mu2_acc[draws].mean(axis=1).std(ddof=1))
        else:
            vis2_err = np.nan
    log.info("%s: %d/%d scans accepted, vis2 = %.4f +- %.4f", raw.source, n_acc, n_scan, vis2, vis2_err)
    time_s = raw.to_scans(raw.time_mjd)
    exptime = raw.to_scans(raw.exptime_s)
    scan_mjd = time_s.mean(axis=1)
    mjd = float(scan_mjd[acc].mean()) if n_acc else float(scan_mjd.mean())
    int_time = float(exptime[acc].sum())
    return {"vis2": vis2, "vis2_err": vis2_err, "vis2_fourier": vis2_fourier, "vis2_wavelet": vis2_wavelet,
            "n_acc": n_acc, "scan_mjd": scan_mjd, "mjd": mjd, "int_time": int_time}


def reduce_batch(raw: VinciRaw, reduction: Reduction, method: ReductionMethod | None = None) -> xr.Dataset:
    """Reduce one batch of VINCI scans to per-scan μ² and a batch squared coherence factor.

    Parameters
    ----------
    raw : VinciRaw
        Batch of scans (``read_vinci_raw``); sky/background frames (``TARTYP = 'S'``) and single-beam
        calibration frames ('A', 'B') may be present.
    reduction : Reduction
        The ``drs`` config section (bands, photometry cut-off, selection limits, bootstrap, band shape, κ source,
        bias method, wavelet analysis, σ clipping, estimator).
    method : ReductionMethod, optional
        Method constants the config does not expose (apodization, bias windows, band margin, ...); default
        ``ReductionMethod()``.

    Returns
    -------
    xarray.Dataset
        Dims ``scan`` (n_scans) and ``frame`` (frames_per_scan). Per scan: ``mu2``, ``mu2_bias``,
        ``white_light_fringe_opd`` [m], ``fringe_frequency_hz`` [Hz], ``envelope_fwhm_opd`` [m],
        ``envelope_mismatch``, ``photometry_min_snr``, ``scan_mjd`` [d], ``accepted`` (0/1),
        ``reject_reason`` (str, "" if accepted); per frame: ``normalized_interferogram`` (scan, frame),
        ``opd`` (scan, frame) [m]; scalars ``kappa_I1_PA``, ``kappa_I1_PB``, ``kappa_I2_PA``,
        ``kappa_I2_PB``, ``vis2``, ``vis2_err``, ``n_accepted``, ``mjd`` [d], ``int_time_s`` [s].
        Attributes hold the reduction parameters (frame rate, scan speed, bands).
    """
    method = method if method is not None else ReductionMethod()
    progress = Progress("drs reduction", steps=["photometry and kappa", "spectra and fringe", "wavelet", "selection"],
                        logger=log)
    progress.begin("photometry and kappa", f"{raw.source}")
    sky, bg_level = _subtract_background(raw, reduction, method)
    sig = {k: v - bg_level[k] for k, v in raw.scan_signals().items()}
    plan = _scan_plan(raw, sig, reduction, method)
    phot = _filter_photometry(sig, plan, method.photometry_filter_order)
    kappa, kappa_source = _kappa_matrix(raw, sig, phot, bg_level, reduction.kappa_source)
    icomb, finite, pp = _normalise(sig, phot.pt, kappa)
    icomb_safe = np.where(finite[:, None], icomb, 0.0)
    window = _window(method.apodization, plan.n, method.tukey_alpha)
    progress.begin("spectra and fringe", f"{plan.n_scan} scans of {plan.n} frames")
    spec = _power_spectrum(icomb_safe, window, plan, reduction.bias_method, (raw, sky, bg_level, kappa, pp))
    fringe = _white_light_fringe(icomb_safe, spec, plan, reduction)
    mismatch = _packet_mismatch(fringe, spec, window, finite, plan, reduction, method)
    mu2, mu2_bias = _fourier_mu2(fringe, spec, window, finite, plan)
    progress.begin("wavelet", "on" if reduction.wavelet else "off")
    wav = _wavelet_step(icomb_safe, fringe, spec, window, finite, plan, reduction, method)
    progress.begin("selection", f"{reduction.bootstrap_samples} bootstrap samples")
    sel = _select_scans(mu2, wav, finite, phot.snr_min, fringe, mismatch, plan, reduction, method)
    avg = _batch_average(raw, mu2, wav, sel, reduction)
    data_vars = _batch_variables(mu2, mu2_bias, wav, icomb, phot, fringe, sel, avg, kappa, plan, reduction)
    coords = {
        "scan": var(np.arange(plan.n_scan, dtype=np.int32), "scan", "1", "scan index in the batch"),
        "frame": var(np.arange(plan.n, dtype=np.int32), "frame", "1", "frame index within the scan"),
    }
    attrs = _batch_attrs(raw, plan, phot, sky, bg_level, kappa_source, sel, reduction, method)
    progress.finish(f"{int(avg['n_acc'])}/{plan.n_scan} scans accepted, vis2 = {float(avg['vis2']):.4f} "
                    f"+- {float(avg['vis2_err']):.4f}")
    return xr.Dataset(data_vars, coords=coords, attrs=attrs)


def _batch_variables(mu2: NDArray, mu2_bias: NDArray, wav: dict[str, NDArray], icomb: NDArray, phot: _Photometry,
                     fringe: _Fringe, sel: _Selection, avg: dict[str, Any], kappa: dict[str, float], plan: _ScanPlan,
                     reduction: Reduction) -> dict[str, xr.Variable]:
    """The data variables of :func:`reduce_batch`'s dataset."""
    estimator = reduction.estimator
    data_vars = {
        "mu2": var(mu2, "scan", "1", "squared coherence factor per scan (FLUOR Fourier estimator)"),
        "mu2_bias": var(mu2_bias, "scan", "1", "noise bias subtracted from mu2 (fitted a + b f)"),
        "white_light_fringe_opd": var(fringe.x_wlf, "scan", "m",
                                      "baseline OPD LOCALOPD[:,0]-LOCALOPD[:,1] at the coherence-envelope "
                                      "maximum"),
        "fringe_frequency_hz": var(fringe.f_fringe, "scan", "Hz", "peak of the band-smoothed fringe power spectrum"),
        "envelope_fwhm_opd": var(fringe.fwhm_opd, "scan", "m", "FWHM of the coherence envelope in OPD"),
        "envelope_mismatch": var(sel.mismatch, "scan", "1",
                                 "1 - cos^2(envelope, batch-median envelope) minus its noise expectation"),
        "photometry_min_snr": var(phot.snr_min, "scan", "1",
                                  "min over the scan of filtered photometry / noise rms"),
        "scan_mjd": time_var(avg["scan_mjd"], "scan", MJD_EPOCH, "mean MJD of the scan frames", unit="days",
                             coordinate=False),
        "accepted": var(sel.accepted, "scan", "1", "1 if the scan passed all selection tests, else 0"),
        "reject_reason": xr.Variable(("scan",), sel.reason_str, attrs={"long_name": "reasons for rejection"}),
        "normalized_interferogram": var(icomb, ("scan", "frame"), "1",
                                        "normalised interferogram (I1c - I2c)/2, mean removed, not apodised"),
        "opd": var(plan.x, ("scan", "frame"), "m", "baseline scanner OPD LOCALOPD[:,0]-LOCALOPD[:,1]"),
        "vis2": var(avg["vis2"], (), "1", f"batch squared coherence factor (mean {estimator} mu2 of accepted scans)"),
        "vis2_fourier": var(avg["vis2_fourier"], (), "1", "mean Fourier mu2 of the accepted scans"),
        "vis2_wavelet": var(avg["vis2_wavelet"], (), "1", "mean wavelet mu2 of the accepted scans"),
        "mu2_wavelet": var(wav["mu2"], "scan", "1", "squared coherence factor per scan (wavelet estimator)"),
        "mu2_wavelet_bias": var(wav["mu2_bias"], "scan", "1", "noise bias subtracted from mu2_wavelet"),
        "wavelet_frequency_hz": var(wav["frequency_hz"], "scan", "Hz",
                                    "|W|^2-weighted mean fringe frequency in the packet window"),
        "wavelet_phase_residual": var(wav["phase_residual_rad"], "scan", "rad",
                                      "rms residual of the ridge phase after a quadratic fit (piston jump test)"),
        "wavelet_phase_limit": var(sel.phase_limit, "scan", "rad", "rejection limit of wavelet_phase_residual"),
        "vis2_err": var(avg["vis2_err"], (), "1", "bootstrap standard error of vis2"),
        "n_accepted": var(np.int32(avg["n_acc"]), (), "1", "number of accepted scans"),
        "mjd": time_var(avg["mjd"], (), MJD_EPOCH, "mean MJD of the accepted scans", unit="days", coordinate=False),
        "int_time_s": var(avg["int_time"], (), "s", "total exposure time of the accepted scans"),
    }
    for name in KAPPA_NAMES:
        data_vars[f"kappa_{name}"] = var(kappa[name], (), "1",
                                         f"kappa coefficient {name.replace('_', ' / ')} (adu/adu)")
    return data_vars


def _batch_attrs(raw: VinciRaw, plan: _ScanPlan, phot: _Photometry, sky: NDArray, bg_level: dict[str, float],
                 kappa_source: str, sel: _Selection, reduction: Reduction, method: ReductionMethod) -> dict[str, Any]:
    """The attributes of :func:`reduce_batch`'s dataset (the reduction parameters)."""
    r, m = reduction, method
    f1, f2, margin = plan.f1, plan.f2, plan.margin
    return {
        "source_file": raw.source,
        "frame_rate_hz": plan.fs,
        "scan_speed_m_s": plan.v,
        "wavelength_m": float(r.wavelength_m),
        "band_min_m": float(r.band_min_m),
        "band_max_m": float(r.band_max_m),
        "coherence_length_m": plan.coherence_length_m,
        "fringe_band_hz": np.array([f1, f2]),
        "integration_band_hz": np.array([f1 - margin, f2 + margin]),
        "bias_windows_hz": np.array(plan.bias_windows),
        "photometry_filter_hz": plan.fc,
        "photometry_filter_order": int(m.photometry_filter_order),
        "photometry_noise_adu": np.array([phot.noise["PA"], phot.noise["PB"]]),
        "apodization": m.apodization_label,
        "kappa_source": kappa_source,
        "bootstrap_samples": int(r.bootstrap_samples),
        "band_shape": r.band_shape,
        "equivalent_width_factor": equivalent_width_factor(r.band_min_m, r.band_max_m, r.band_shape),
        "bias_method": r.bias_method,
        "background_frames": int(sky.size if m.background == "auto" else 0),
        "background_adu": np.array([bg_level[k] for k in ("PA", "PB", "I1", "I2")]),
        "estimator": r.estimator,
        "wavelet": WAVELET_NAME if r.wavelet else "none",
        "max_phase_residual_rad": float(r.max_phase_residual_rad),
        "wavelet_window": float(m.wavelet_window_coherence_lengths),
        "sigma_clip": float(r.sigma_clip),
        "sigma_clip_mean": float(sel.clip_mean),
        "sigma_clip_std": float(sel.clip_std),
        "seed": int(r.seed),
        "method": ("FLUOR/VINCI Fourier mu2 (Coude du Foresto et al. 1997; Kervella et al. 2004; "
                   "pndrs bias fit)"),
    }
