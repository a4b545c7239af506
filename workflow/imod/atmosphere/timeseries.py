"""Stationary Gaussian time series from one-sided (cross-)power spectral densities (FFT synthesis).

Method (docs/physics.md §1.5 [derived]): on the rfft grid f_k = k df, df = fs / N, k = 0 .. N//2,

    X_k = L_k (0.5 sqrt(df)) (a_k + i b_k),     a_k, b_k ~ N(0, 1) per channel      ("gaussian")
    x   = irfft(N X, n=N)                        (time dependence exp(+2 pi i f t))

with L_k L_k^H = S_k, the one-sided cross-spectral matrix at f_k. The colouring factor is canonical and
continuous in S_k (:func:`colouring_factor`): with D_k = diag(S_k)^(1/2) and the coherence matrix
C_k = D_k^-1 S_k D_k^-1 (unit diagonal), L_k = D_k g(C_k), where g(C) = U g(Lambda) U^H is the principal square
root of C through its eigen-decomposition C = U Lambda U^H. g(C) does not depend on which eigenvectors the
eigen-solver returns inside a (nearly) degenerate eigenspace, so a 1e-15 relative change of S_k, or another
LAPACK build, changes the series at the rounding level only (the eigenvector factor U sqrt(Lambda) used before
could turn by an arbitrary angle inside such a subspace: 2e-3 relative change of the series for a 1e-15 change
of the matrix). Below ``COHERENCE_FLOOR`` (tau = 1e-10, in units of the unit-diagonal C) the root is continued
linearly, g(lambda) = lambda / sqrt(tau) (g(lambda) = sqrt(lambda) above, 0 for lambda < 0 from rounding):
sqrt is not Lipschitz at 0 (a rank-deficient matrix, e.g. fully coherent channels, moved by delta would move the
series by sqrt(delta)); with the floor the factor is Lipschitz with constant 1 / (2 sqrt(tau)) = 5e4, and the
power of a coherence eigen-component below tau (a coherence deficit 1 - rho < 1e-10, which double precision
resolves to ~1e-6 relative only) is reduced to lambda^2 / tau: at most tau / 4 = 2.5e-11 of the channel power.
The DC bin is set to 0 (the series
has zero mean). For even N the Nyquist bin must be real: it uses the real part (co-spectrum) of S and a
real draw X = L sqrt(df) a, so that it carries S df like every other bin. Hence

    E[var(x)] = sum_{k=1}^{N//2} S_k df                                  (exact normalisation)

and for ``method="random_phase"`` with one channel the realised variance equals it exactly (amplitude
sqrt(S_k df / 2), uniform phase; random sign at Nyquist). With several channels ``random_phase`` draws a
unit-modulus phasor per channel, coloured by L_k (exact in expectation; exact per channel for a diagonal S_k).

The cross-spectrum convention is W_ij(f) = 2 integral E[x_i(t + tau) x_j(t)] exp(-2 pi i f tau) dtau, the
one used by :mod:`imod.atmosphere.spectra`.

Caveats: the series is periodic with period T = N / fs, and there is no power below 1/T (the first
non-zero bin). Red spectra (piston, f^(-8/3)) therefore need N large enough that 1/T is well below the
frequencies of interest; generate one long series and cut pieces from it.

Random draws (documented for reproducibility): ``gaussian`` makes one call
``rng.standard_normal((n_freq, n_ch, 2))`` (a = [..., 0], b = [..., 1]); ``random_phase`` makes one call
``rng.random((n_freq, n_ch))`` (u; phase 2 pi u, Nyquist sign +1 if u < 0.5 else -1). Draws for the DC bin
are made and discarded. Same generator state gives bitwise-identical output.
"""

from __future__ import annotations

import numpy as np
from scipy import signal

__all__ = ["COHERENCE_FLOOR", "colouring_factor", "frequency_grid", "synthesize", "welch_psd"]

_METHODS = ("gaussian", "random_phase")
_EIGH_CHUNK = 2**15  # frequencies per factorisation batch (bounds temporary memory: ~6 arrays of chunk n_ch^2 x 16 B)
#: eigenvalue of the unit-diagonal coherence matrix below which the square root is continued linearly (see above)
COHERENCE_FLOOR = 1e-10


def _as_generator(rng) -> np.random.Generator:
    if isinstance(rng, np.random.Generator):
        return rng
    if isinstance(rng, int | np.integer) and not isinstance(rng, bool):
        return np.random.default_rng(int(rng))
    raise TypeError("rng must be a numpy.random.Generator or an int seed")


def frequency_grid(n_samples: int, sample_rate_hz: float) -> np.ndarray:
    """Frequencies of the rfft bins [Hz], ``numpy.fft.rfftfreq(n_samples, 1 / sample_rate_hz)``.

    Parameters
    ----------
    n_samples : int
        Number of time samples N (>= 2).
    sample_rate_hz : float
        Sampling rate fs [Hz].

    Returns
    -------
    numpy.ndarray, shape (N // 2 + 1,)
        f_k = k fs / N [Hz], k = 0 .. N // 2.
    """
    n = int(n_samples)
    if n < 2 or n != n_samples:
        raise ValueError(f"n_samples must be an integer >= 2, got {n_samples!r}")
    fs = float(sample_rate_hz)
    if not np.isfinite(fs) or fs <= 0:
        raise ValueError(f"sample_rate_hz must be positive, got {sample_rate_hz!r}")
    return np.fft.rfftfreq(n, d=1.0 / fs)


def _unit_coefficients(rng: np.random.Generator, n_freq: int, n_ch: int, method: str, df: float,
                       nyquist: bool) -> np.ndarray:
    """Random coefficients c (n_freq, n_ch) with E[c c^H] = df/2 (interior) and df (real Nyquist)."""
    if method == "gaussian":
        z = rng.standard_normal((n_freq, n_ch, 2))
        c = (0.5 * np.sqrt(df)) * (z[..., 0] + 1j * z[..., 1])
        if nyquist:
            c[-1] = np.sqrt(df) * z[-1, :, 0]
    else:
        u = rng.random((n_freq, n_ch))
        c = np.sqrt(0.5 * df) * np.exp(2j * np.pi * u)
        if nyquist:
            c[-1] = np.sqrt(df) * np.where(u[-1] < 0.5, 1.0, -1.0)
    c[0] = 0.0
    return c


def _synthesize_independent(psd, *, sample_rate_hz: float, n_samples: int, rng, method: str = "gaussian"):
    """Independent channels from real one-sided PSDs ``psd`` (n_freq, n_ch) [unit2 Hz-1] -> (n_ch, N).

    Same algorithm and draw sequence as :func:`synthesize` with a diagonal matrix, without eigen-solver.
    """
    rng = _as_generator(rng)
    if method not in _METHODS:
        raise ValueError(f"method must be one of {_METHODS}, got {method!r}")
    n = int(n_samples)
    f = frequency_grid(n, sample_rate_hz)
    S = np.asarray(psd, dtype=float)
    if S.ndim != 2 or S.shape[0] != f.size:
        raise ValueError(f"psd must have shape ({f.size}, n_ch) on frequency_grid({n}, fs), got {S.shape}")
    if not np.all(np.isfinite(S[1:])) or np.any(S[1:] < 0):
        raise ValueError("psd must be finite and >= 0 (the DC bin is ignored)")
    df = float(sample_rate_hz) / n
    c = _unit_coefficients(rng, f.size, S.shape[1], method, df, nyquist=(n % 2 == 0))
    amp = np.sqrt(S)
    amp[0] = 0.0
    X = (amp * c).T
    return np.fft.irfft(n * X, n=n, axis=-1)


def synthesize(psd_matrix, *, sample_rate_hz: float, n_samples: int, rng,
               method: str = "gaussian") -> np.ndarray:
    """Real stationary time series with a prescribed one-sided (cross-)spectral density.

    Parameters
    ----------
    psd_matrix : array_like
        One-sided PSD on ``frequency_grid(n_samples, sample_rate_hz)``: shape (n_freq,) real for one
        channel, or (n_freq, n_ch, n_ch) complex Hermitian positive semi-definite cross-spectral matrix
        [unit2 Hz-1]. The DC bin (index 0) is ignored (may be inf); at even N the imaginary part at
        Nyquist (quad-spectrum) cannot be represented by a real series and is ignored.
    sample_rate_hz : float
        Sampling rate fs [Hz].
    n_samples : int
        Number of samples N; the series has period T = N / fs and no power below 1/T.
    rng : numpy.random.Generator or int
        Source of randomness (an int is used as a seed for ``numpy.random.default_rng``).
    method : {"gaussian", "random_phase"}
        Gaussian Fourier amplitudes (each realisation Gaussian), or deterministic amplitudes with random
        phases (one channel: realised variance exactly sum_{k>=1} S_k df).

    Returns
    -------
    numpy.ndarray
        Shape (n_ch, N) (or (N,) for 1-D input) [unit], zero mean, E[var] = sum_{k=1}^{N//2} S_k df.
    """
    rng = _as_generator(rng)
    if method not in _METHODS:
        raise ValueError(f"method must be one of {_METHODS}, got {method!r}")
    n = int(n_samples)
    f = frequency_grid(n, sample_rate_hz)
    S = np.asarray(psd_matrix)
    if S.ndim == 1:
        if np.iscomplexobj(S):
            raise ValueError("a single-channel PSD must be real")
        return _synthesize_independent(S[:, None], sample_rate_hz=sample_rate_hz, n_samples=n, rng=rng,
                                       method=method)[0]
    if S.ndim != 3 or S.shape[0] != f.size or S.shape[1] != S.shape[2]:
        raise ValueError(f"psd_matrix must have shape ({f.size},) or ({f.size}, n_ch, n_ch), got {S.shape}")
    if not np.all(np.isfinite(S[1:])):
        raise ValueError("psd_matrix must be finite (the DC bin is ignored)")
    n_ch = S.shape[1]
    df = float(sample_rate_hz) / n
    nyquist = n % 2 == 0
    c = _unit_coefficients(rng, f.size, n_ch, method, df, nyquist)
    X = np.zeros((f.size, n_ch), dtype=complex)
    stop = f.size - 1 if nyquist else f.size
    for start in range(1, stop, _EIGH_CHUNK):
        sl = slice(start, min(start + _EIGH_CHUNK, stop))
        L = colouring_factor(np.asarray(S[sl], dtype=complex))
        X[sl] = np.einsum("kij,kj->ki", L, c[sl])
    if nyquist:
        L = colouring_factor(np.real(np.asarray(S[-1:])))
        X[-1] = np.einsum("kij,kj->ki", L, np.real(c[-1:]))[0]
    return np.fft.irfft(n * X.T, n=n, axis=-1)


def colouring_factor(S) -> np.ndarray:
    """Canonical colouring factor L (L L^H = S) of Hermitian PSD matrices, continuous in S.

    L = D g(C) with D = diag(S)^(1/2), C = D^-1 S D^-1 (unit diagonal; a channel of zero power has a zero row
    and column) and g(C) = U g(Lambda) U^H the principal square root of C, continued linearly below
    :data:`COHERENCE_FLOOR` (see the module docstring). The result does not depend on the eigenvectors chosen
    inside degenerate eigenspaces, is invariant to the scale (units) of each channel, and equals
    diag(sqrt(S_ii)) for a diagonal S (to rounding). Products are evaluated with ``numpy.einsum`` (no BLAS call), so the
    result does not depend on the number of BLAS threads.

    Parameters
    ----------
    S : array_like, shape (n_freq, n_ch, n_ch)
        Hermitian positive semi-definite (cross-)spectral matrices [unit2 Hz-1] (real or complex); the
        Hermitian part is used, negative diagonal entries from rounding count as 0.

    Returns
    -------
    numpy.ndarray, shape (n_freq, n_ch, n_ch)
        L [unit Hz-1/2] with L L^H = S up to the floor (relative deficit of a channel's power <= 2.5e-11
        n_ch); real for real S.
    """
    S = np.asarray(S)
    H = 0.5 * (S + np.conj(np.swapaxes(S, 1, 2)))
    d = np.sqrt(np.clip(np.real(np.einsum("kii->ki", H)), 0.0, None))
    inv = np.divide(1.0, d, out=np.zeros_like(d), where=d > 0)
    C = inv[:, :, None] * H * inv[:, None, :]
    lam, U = np.linalg.eigh(C)
    lam = np.clip(lam, 0.0, None)
    g = np.where(lam >= COHERENCE_FLOOR, np.sqrt(lam), lam / np.sqrt(COHERENCE_FLOOR))
    root = np.einsum("kij,kj,klj->kil", U, g, np.conj(U))
    return d[:, :, None] * root


def welch_psd(x, sample_rate_hz: float, nperseg: int) -> tuple[np.ndarray, np.ndarray]:
    """One-sided Welch PSD estimate (``scipy.signal.welch``, Hann window, 50 % overlap, mean removed).

    Parameters
    ----------
    x : array_like
        Series [unit], the last axis is time.
    sample_rate_hz : float
        Sampling rate [Hz].
    nperseg : int
        Segment length [samples]; frequency resolution fs / nperseg.

    Returns
    -------
    frequency_hz : numpy.ndarray
        Frequencies [Hz].
    psd : numpy.ndarray
        One-sided PSD [unit2 Hz-1] (integral over frequency ~ variance), shape x.shape[:-1] + (n_freq,).
    """
    return signal.welch(np.asarray(x, dtype=float), fs=float(sample_rate_hz), nperseg=int(nperseg),
                        detrend="constant", scaling="density", return_onesided=True, axis=-1)
