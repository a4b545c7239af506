"""Atmospheric turbulence: phase spectra and Taylor frozen-flow temporal PSDs of piston and tilt.

All quantities are SI. Spatial frequency ``kappa`` is in cycles per metre (k = 2 pi kappa). Temporal PSDs are
one-sided (integral over 0 < f < inf equals the variance). Piston spectra are returned in optical path
difference (OPD) units [m2 Hz-1]: (lambda / 2 pi)**2 times the phase PSD, with ``r0`` given at ``lambda``;
since r0**(-5/3) scales as lambda**(-2) the result does not depend on the wavelength. Tilt spectra are
on-sky angles per axis [rad2 Hz-1], Zernike (Z-)tilt.

Geometry: positions are (East, North) in metres. ``wind_azimuth_deg`` is the direction the wind blows
*toward*, measured from North through East (0 deg: toward North, 90 deg: toward East). The wind unit
vector is therefore ``w = (sin az, cos az)`` in (East, North); the transverse unit vector is
``p = (cos az, -sin az)`` (``w`` turned 90 deg clockwise, i.e. to the right of the wind).

Sources (tags of ``docs/physics.md``): von Karman spectrum and Kolmogorov structure function
(section 1.1); Taylor-flow PSD integral of Conan, Rousset & Madec 1995, JOSA A 12, 1559 (section 1.2);
Z-tilt filter and Noll 1976 tilt variance (section 1.3); coherence time of Roddier 1981 (section 1.1).

The spectral models take the turbulence whole, as an :class:`imod.atmosphere.turbulence.Turbulence` (r0 at its
wavelength, wind speed and direction, outer scale); the closed-form laws (:func:`von_karman_phase_psd`,
:func:`piston_psd_asymptotes`, :func:`tilt_variance_rad2`, :func:`differential_piston_variance_m2`) keep plain
numeric arguments: each is one formula of a few quantities, valid for any r0 (not only a configured one), and the
Kolmogorov asymptotes would silently ignore an outer scale passed with a whole turbulence. :func:`r0_at_wavelength`
and :func:`coherence_time_s` live in :mod:`imod.atmosphere.turbulence` and are re-exported here.

Cross-spectrum sign convention
------------------------------
``W_ij(f) = 2 * integral R_ij(tau) exp(-2 pi i f tau) dtau`` (one-sided) with
``R_ij(tau) = E[p_i(t + tau) p_j(t)]``. With frozen flow ``phi(r, t) = phi0(r - V t w)`` this gives

    W_ij(f) = exp(-2 pi i f (r_i - r_j).w / V) * (2/V) (lambda/2pi)**2
              * integral dk_perp Phi(k) A_i(k) A_j(k) cos(2 pi (r_i - r_j).p k_perp),   k_par = f / V,

i.e. the form ``(2/V) integral Phi A_i A_j exp(+2 pi i (r_i - r_j).kappa)`` taken at ``kappa_par = -f/V``
(its complex conjugate at ``kappa_par = +f/V``). This is the
sign for which :func:`imod.atmosphere.timeseries.synthesize` (``x = irfft(N X)``, time dependence ``exp(+2 pi i f t)``)
makes a downstream aperture *lag* an upstream one: if ``r_i = r_j + d w`` then ``p_i(t) = p_j(t - d/V)``.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, NamedTuple

import numpy as np
from scipy import special
from scipy.interpolate import CubicSpline

from imod.atmosphere.turbulence import coherence_time_s, r0_at_wavelength

if TYPE_CHECKING:
    from imod.atmosphere.turbulence import Turbulence

__all__ = [
    "VON_KARMAN_CONSTANT",
    "KOLMOGOROV_STRUCTURE_CONSTANT",
    "PistonAsymptotes",
    "von_karman_phase_psd",
    "piston_cross_spectral_matrix",
    "piston_psd",
    "differential_piston_psd",
    "tilt_psd",
    "piston_psd_asymptotes",
    "tilt_variance_rad2",
    "differential_piston_variance_m2",
    "r0_at_wavelength",
    "coherence_time_s",
]

_G = special.gamma
#: Phase-PSD constant, (24/5 Gamma(6/5))**(5/6) Gamma(11/6)**2 / (2 pi**(11/3)) = 0.022896
#: (docs/physics.md §1.1 [derived]; the spectrum itself is standard, Noll 1976 / Roddier 1981).
VON_KARMAN_CONSTANT = (
    (24.0 / 5.0 * _G(6.0 / 5.0)) ** (5.0 / 6.0) * _G(11.0 / 6.0) ** 2 / (2.0 * np.pi ** (11.0 / 3.0))
)
#: Kolmogorov phase structure function constant, 2 (24/5 Gamma(6/5))**(5/6) = 6.8839 (docs/physics.md §1.1).
KOLMOGOROV_STRUCTURE_CONSTANT = 2.0 * (24.0 / 5.0 * _G(6.0 / 5.0)) ** (5.0 / 6.0)
#: Low-frequency point/piston phase PSD coefficient 2 C sqrt(pi) Gamma(4/3)/Gamma(11/6) = 0.0771
#: [rad2 Hz-1 per r0**(-5/3) V**(5/3) f**(-8/3)] (Conan et al. 1995; docs/physics.md §1.2 [derived]).
_PISTON_LOW_COEFF = 2.0 * VON_KARMAN_CONSTANT * np.sqrt(np.pi) * _G(4.0 / 3.0) / _G(11.0 / 6.0)
#: High-frequency piston coefficient 8 C sqrt(pi) Gamma(17/6) / (pi**4 Gamma(10/3)) = 0.00207
#: [per r0**(-5/3) D**(-3) V**(14/3) f**(-17/3)], from the mean of J1**2 (docs/physics.md §1.2 [derived]).
_PISTON_HIGH_COEFF = (
    8.0 * VON_KARMAN_CONSTANT * np.sqrt(np.pi) * _G(17.0 / 6.0) / (np.pi**4 * _G(10.0 / 3.0))
)
#: Kolmogorov Z-tilt coefficient variance per axis <a2^2> = 0.4489 (D/r0)**(5/3) (Noll 1976), closed form
#: 16 pi C pi**(5/3) * Weber-Schafheitlin integral of x**(-14/3) J2(x)**2 (docs/physics.md §1.3 [derived]).
_ZTILT_COEFF = (
    16.0 * np.pi * VON_KARMAN_CONSTANT * np.pi ** (5.0 / 3.0)
    * _G(14.0 / 3.0) * _G(1.0 / 6.0)
    / (2.0 ** (14.0 / 3.0) * _G(17.0 / 6.0) ** 2 * _G(29.0 / 6.0))
)

# --- numerical integration settings (kappa_perp quadrature and internal frequency grid) -------------------
_LOG_POINTS_PER_DECADE = 160  # log-spaced kappa_perp nodes per decade (envelope of Phi)
_APERTURE_PERIOD_POINTS = 8  # uniform nodes per 1/D (the period of J1**2(pi D kappa) in kappa)
_MAX_LINEAR_POINTS = 20000  # cap on the uniform part (only reached for kappa_par >> 1/D)
_MAX_DIRECT_FREQUENCIES = 600  # above this many frequencies, compute on an internal grid and interpolate
_SUPPORT_POINTS_PER_DECADE = 40  # internal frequency grid: log part
_SUPPORT_RIPPLE_POINTS = 6  # internal frequency grid: uniform nodes per V/D (high-f aperture ripple)
_MAX_SUPPORT_LINEAR_POINTS = 1500
_CHUNK_ELEMENTS = 2**20  # frequencies x kappa nodes evaluated at once (bounds temporary memory)


class PistonAsymptotes(NamedTuple):
    """Analytic Kolmogorov asymptotes of the single-aperture piston PSD (OPD units).

    Parameters
    ----------
    low_m2_per_hz : numpy.ndarray
        f << V/D asymptote 0.0771 r0^(-5/3) V^(5/3) f^(-8/3) (lambda/2pi)^2 [m2 Hz-1].
    high_m2_per_hz : numpy.ndarray
        f >> V/D asymptote 0.00207 r0^(-5/3) D^(-3) V^(14/3) f^(-17/3) (lambda/2pi)^2 [m2 Hz-1].
    knee_frequency_hz : float
        Intersection of the two asymptotes, 0.2995 V/D [Hz] (Conan et al. 1995: 0.3 V/D).
    """

    low_m2_per_hz: np.ndarray
    high_m2_per_hz: np.ndarray
    knee_frequency_hz: float


# ----------------------------------------------------------------------------------------------------------
# validation helpers
# ----------------------------------------------------------------------------------------------------------
def _positive(name: str, value: float) -> float:
    value = float(value)
    if not np.isfinite(value) or value <= 0:
        raise ValueError(f"{name} must be a finite positive number, got {value!r}")
    return value


def _outer_scale(outer_scale_m: float | None) -> float | None:
    """Return L0 in metres or ``None`` for Kolmogorov (``None`` or ``inf``)."""
    if outer_scale_m is None or (np.isinf(outer_scale_m) and outer_scale_m > 0):
        return None
    return _positive("outer_scale_m", outer_scale_m)


def _frequencies(frequency_hz) -> np.ndarray:
    f = np.asarray(frequency_hz, dtype=float)
    if not np.all(np.isfinite(f)) or np.any(f < 0):
        raise ValueError("frequency_hz must be finite and >= 0")
    return f


def _opd_factor(r0_wavelength_m: float) -> float:
    """(lambda / 2 pi)**2 [m2 rad-2]: phase variance at lambda -> OPD variance."""
    return (_positive("r0_wavelength_m", r0_wavelength_m) / (2.0 * np.pi)) ** 2


def _wind_vectors(wind_azimuth_deg: float) -> tuple[np.ndarray, np.ndarray]:
    az = np.deg2rad(float(wind_azimuth_deg))
    return np.array([np.sin(az), np.cos(az)]), np.array([np.cos(az), -np.sin(az)])


# ----------------------------------------------------------------------------------------------------------
# spectra and special functions
# ----------------------------------------------------------------------------------------------------------
def von_karman_phase_psd(kappa_cpm, *, r0_m: float, outer_scale_m: float | None = None) -> np.ndarray:
    """Von Karman phase power spectral density.

    Phi(kappa) = 0.022896 r0^(-5/3) (kappa^2 + L0^(-2))^(-11/6), docs/physics.md §1.1; the constant is
    :data:`VON_KARMAN_CONSTANT` = (24/5 Gamma(6/5))^(5/6) Gamma(11/6)^2 / (2 pi^(11/3)).

    Parameters
    ----------
    kappa_cpm : array_like
        Modulus of the spatial frequency [cycles m-1], any shape.
    r0_m : float
        Fried parameter [m] at the wavelength for which the phase is wanted.
    outer_scale_m : float or None
        Outer scale L0 [m]; ``None`` (or ``inf``) is the Kolmogorov limit L0 -> inf.

    Returns
    -------
    numpy.ndarray
        Phi [rad2 m2] (per unit area in cycles m-1), same shape as ``kappa_cpm``. Kolmogorov at
        ``kappa = 0`` gives ``inf``.
    """
    r0 = _positive("r0_m", r0_m)
    L0 = _outer_scale(outer_scale_m)
    k2 = np.square(np.asarray(kappa_cpm, dtype=float))
    if L0 is not None:
        k2 = k2 + L0**-2
    with np.errstate(divide="ignore"):
        return VON_KARMAN_CONSTANT * r0 ** (-5.0 / 3.0) * k2 ** (-11.0 / 6.0)


def _airy_amplitude(x: np.ndarray) -> np.ndarray:
    """2 J1(x) / x, the Fourier transform of a unit-mean disc (x = pi D kappa >= 0)."""
    small = x < 1e-3
    xs = np.where(small, 1.0, x)
    return np.where(small, 1.0 - x**2 / 8.0 + x**4 / 192.0, 2.0 * special.j1(xs) / xs)


def _ztilt_amplitude(x: np.ndarray) -> np.ndarray:
    """2 J2(x) / x (Noll 1976 n = 1 radial filter), with J2 = 2 J1(x)/x - J0(x) away from 0."""
    small = x < 1e-2
    xs = np.where(small, 1.0, x)
    j2 = 2.0 * special.j1(xs) / xs - special.j0(xs)
    return np.where(small, x / 4.0 - x**3 / 48.0 + x**5 / 1536.0, 2.0 * j2 / xs)


def _one_minus_sinc(t: np.ndarray) -> np.ndarray:
    small = np.abs(t) < 0.05
    ts = np.where(small, 1.0, t)
    return np.where(small, t**2 / 6.0 - t**4 / 120.0 + t**6 / 5040.0, 1.0 - np.sin(ts) / ts)


def _spherical_j1(t: np.ndarray) -> np.ndarray:
    small = np.abs(t) < 0.05
    ts = np.where(small, 1.0, t)
    return np.where(small, t / 3.0 - t**3 / 30.0 + t**5 / 840.0, (np.sin(ts) - ts * np.cos(ts)) / ts**2)


def _trapezoid_weights(x: np.ndarray) -> np.ndarray:
    h = np.diff(x)
    w = np.zeros_like(x)
    w[:-1] += 0.5 * h
    w[1:] += 0.5 * h
    return w


def _filon_one_minus_cos_weights(x: np.ndarray, omega: float) -> np.ndarray:
    """Node weights w with sum_k w_k g(x_k) = integral g(x) (1 - cos(omega x)) dx, g piecewise linear.

    Filon-type rule: the oscillating factor is integrated exactly against the linear interpolant of the
    smooth envelope, so the nodes need only resolve the envelope, not the period 2 pi / omega. The
    ``1 - cos`` kernel is evaluated in a cancellation-free form (2 sin^2(omega m / 2) + cos(omega m)
    (1 - sinc theta)), so small differences (coherence close to 1) keep their relative precision.
    """
    h = np.diff(x)
    m = 0.5 * (x[1:] + x[:-1])
    theta = 0.5 * omega * h
    wm = omega * m
    c0 = 2.0 * np.sin(0.5 * wm) ** 2 + np.cos(wm) * _one_minus_sinc(theta)
    slope = np.sin(wm) * _spherical_j1(theta)
    w = np.zeros_like(x)
    w[:-1] += 0.5 * h * (c0 - slope)
    w[1:] += 0.5 * h * (c0 + slope)
    return w


def _kperp_grid(kc_min: float, kc_max: float, d_min: float, d_max: float, resolution: float) -> np.ndarray:
    """Non-uniform kappa_perp nodes [cycles m-1] from 0 for frequencies with kappa_c in [kc_min, kc_max].

    Union of (i) log-spaced nodes from 1e-3 kappa_c,min to max(100/D_min, 30 kappa_c,max) that resolve the
    envelope Phi(sqrt(kappa_par^2 + kappa_perp^2)) (width kappa_c = sqrt(kappa_par^2 + L0^-2)), and
    (ii) uniform nodes of step 1/(8 D_max) up to max(30/D_min, 6 kappa_c,max) that resolve the aperture
    filter oscillations (period 1/D in kappa). The baseline oscillation cos(2 pi dr_perp kappa_perp) is
    handled exactly by the Filon rule and needs no nodes.
    """
    k_lo = 1e-3 * kc_min
    k_hi = max(100.0 / d_min, 30.0 * kc_max)
    n_log = int(np.ceil(_LOG_POINTS_PER_DECADE * resolution * np.log10(k_hi / k_lo))) + 1
    k_lin = min(k_hi, max(30.0 / d_min, 6.0 * kc_max))
    n_lin = int(min(np.ceil(k_lin * _APERTURE_PERIOD_POINTS * resolution * d_max),
                    _MAX_LINEAR_POINTS * resolution))
    nodes = ([0.0], np.geomspace(k_lo, k_hi, n_log), np.linspace(0.0, k_lin, n_lin + 1))
    return np.unique(np.concatenate(nodes))


def _kperp_bands(kc: np.ndarray, d_min: float, d_max: float, resolution: float):
    """Group frequencies into bands of kappa_c (factor 4, edges 4**b cycles m-1) with one grid each.

    Yields ``(index_array, nodes)``; the nodes cover the band's requested kappa_c range, so low-frequency
    bands do not pay for the dense aperture nodes needed at high frequency.
    """
    band = np.floor(np.log(kc) / np.log(4.0)).astype(int)
    for b in np.unique(band):
        idx = np.flatnonzero(band == b)
        yield idx, _kperp_grid(float(kc[idx].min()), float(kc[idx].max()), d_min, d_max, resolution)


def _support_frequencies(f_pos: np.ndarray, wind_speed_m_s: float, d_max: float,
                         resolution: float) -> np.ndarray:
    """Frequencies [Hz] on which the spectra are computed before interpolation to ``f_pos``.

    Few frequencies: ``f_pos`` itself. Many: log-spaced (40 per decade) between min and max, plus a uniform
    grid of step V/(6 D_max) that resolves the aperture ripple of the f^(-17/3) tail (at most 1500 nodes).
    """
    if f_pos.size <= _MAX_DIRECT_FREQUENCIES:
        return f_pos
    f_lo, f_hi = f_pos[0], f_pos[-1]
    n_log = max(64, int(np.ceil(_SUPPORT_POINTS_PER_DECADE * resolution * np.log10(f_hi / f_lo)))) + 1
    step = wind_speed_m_s / (_SUPPORT_RIPPLE_POINTS * resolution * d_max)
    n_lin = int(min(np.ceil((f_hi - f_lo) / step), _MAX_SUPPORT_LINEAR_POINTS * resolution))
    grid = np.concatenate((np.geomspace(f_lo, f_hi, n_log), np.linspace(f_lo, f_hi, max(n_lin, 2))))
    return np.unique(np.clip(grid, f_lo, f_hi))


def _chunks(n_rows: int, n_cols: int):
    step = max(1, _CHUNK_ELEMENTS // max(n_cols, 1))
    for start in range(0, n_rows, step):
        yield slice(start, min(start + step, n_rows))


# ----------------------------------------------------------------------------------------------------------
# piston model: diagonal PSDs and coherences on a support grid, interpolated to any frequency
# ----------------------------------------------------------------------------------------------------------
class _PistonModel:
    """Multi-aperture piston cross-spectra, computed once on a support grid.

    Stores, per support frequency, the OPD PSD of each arm (``diag``, [m2 Hz-1]) and for each pair i < j
    ``one_minus_rho`` = 1 - rho_ij, with rho_ij the real (Taylor-phase-free) coherence. Evaluation at other
    frequencies interpolates log(diag) with a cubic spline in log f (resolves the aperture ripple of the
    tail to < 0.5 %) and 1 - rho linearly in log f (a convex combination of positive semi-definite
    coherence matrices stays positive semi-definite), and applies the Taylor phase exp(-2 pi i f dr_par/V)
    analytically.
    """

    def __init__(self, frequency_hz, turbulence: Turbulence, *, positions_m, diameters_m, resolution: float = 1.0):
        pos = np.asarray(positions_m, dtype=float)
        if pos.ndim != 2 or pos.shape[1] != 2 or pos.shape[0] < 1:
            raise ValueError(f"positions_m must have shape (n_arm, 2) [East, North], got {pos.shape}")
        n_arm = pos.shape[0]
        diam = np.broadcast_to(np.asarray(diameters_m, dtype=float), (n_arm,)).copy()
        if not np.all(np.isfinite(diam)) or np.any(diam <= 0):
            raise ValueError("diameters_m must be finite and positive")
        self.n_arm = n_arm
        self._spline = None
        self.V = _positive("wind_speed_m_s", turbulence.wind_speed_m_s)
        r0 = _positive("r0_m", turbulence.r0_m)
        self.opd = _opd_factor(turbulence.r0_wavelength_m)
        L0 = _outer_scale(turbulence.outer_scale_m)
        w_hat, p_hat = _wind_vectors(turbulence.wind_azimuth_deg)
        self.pairs = [(i, j) for i in range(n_arm) for j in range(i + 1, n_arm)]
        dr = np.array([pos[i] - pos[j] for i, j in self.pairs]).reshape(-1, 2)
        self.dr_par = dr @ w_hat  # [m], (n_pair,)
        dr_perp = np.abs(dr @ p_hat)  # [m], (n_pair,)

        f = np.unique(_frequencies(frequency_hz).ravel())
        f_pos = f[f > 0]
        if f_pos.size == 0:
            self.support = np.array([])
            return
        support = _support_frequencies(f_pos, self.V, float(diam.max()), resolution)
        self.support = support
        kpar = support / self.V
        kappa0 = 0.0 if L0 is None else 1.0 / L0
        kc = np.sqrt(kpar**2 + kappa0**2)
        uniq, arm_u = np.unique(diam, return_inverse=True)
        pair_u = [(int(arm_u[i]), int(arm_u[j])) for i, j in self.pairs]
        groups: dict[tuple[int, int], list[int]] = {}
        for p, key in enumerate(pair_u):
            groups.setdefault(tuple(sorted(key)), []).append(p)

        n_s = support.size
        I_u = np.empty((n_s, uniq.size))  # integral of Phi A_u^2 over the full kappa_perp line
        E = np.empty((n_s, len(self.pairs)))  # integral of Phi [(A_i-A_j)^2/2 + A_i A_j (1 - cos)]
        for band, x in _kperp_bands(kc, float(diam.min()), float(diam.max()), resolution):
            t_w = _trapezoid_weights(x)
            filon = {key: np.stack([_filon_one_minus_cos_weights(x, 2.0 * np.pi * dr_perp[p]) for p in idx],
                                   axis=1)
                     for key, idx in groups.items()}
            for sl in _chunks(band.size, x.size):
                rows = band[sl]
                q2 = kpar[rows, None] ** 2 + x[None, :] ** 2
                phi = VON_KARMAN_CONSTANT * r0 ** (-5.0 / 3.0) * (q2 + kappa0**2) ** (-11.0 / 6.0)
                q = np.sqrt(q2)
                amp = [_airy_amplitude(np.pi * d * q) for d in uniq]
                for u in range(uniq.size):
                    I_u[rows, u] = 2.0 * ((phi * amp[u] ** 2) @ t_w)
                for (u, v), idx in groups.items():
                    prod = phi * amp[u] * amp[v]
                    e = prod @ filon[(u, v)]
                    if u != v:
                        e = e + (0.5 * phi * (amp[u] - amp[v]) ** 2 @ t_w)[:, None]
                    E[np.ix_(rows, idx)] = 2.0 * e
        I_arm = I_u[:, arm_u]
        self.diag = (2.0 / self.V) * self.opd * I_arm  # [m2 Hz-1], (n_s, n_arm)
        omr = np.empty_like(E)
        for p, (i, j) in enumerate(self.pairs):
            si, sj = np.sqrt(I_arm[:, i]), np.sqrt(I_arm[:, j])
            omr[:, p] = (E[:, p] - 0.5 * (si - sj) ** 2) / (si * sj)
        self.one_minus_rho = self._project(np.clip(omr, 0.0, 2.0))

    def _project(self, omr: np.ndarray) -> np.ndarray:
        """Make each real coherence matrix positive semi-definite (clip negative eigenvalues, unit diag)."""
        if self.n_arm < 3:
            return omr
        C = self._coherence(omr)
        lam, U = np.linalg.eigh(C)
        bad = lam.min(axis=1) < -1e-13
        if not np.any(bad):
            return omr
        Cb = np.einsum("kij,kj,klj->kil", U[bad], np.clip(lam[bad], 0.0, None), U[bad])
        s = np.sqrt(np.einsum("kii->ki", Cb))
        Cb = Cb / (s[:, :, None] * s[:, None, :])
        out = omr.copy()
        for p, (i, j) in enumerate(self.pairs):
            out[bad, p] = 1.0 - Cb[:, i, j]
        return out

    def _coherence(self, omr: np.ndarray) -> np.ndarray:
        C = np.broadcast_to(np.eye(self.n_arm), (omr.shape[0], self.n_arm, self.n_arm)).copy()
        for p, (i, j) in enumerate(self.pairs):
            C[:, i, j] = C[:, j, i] = 1.0 - omr[:, p]
        return C

    # -- evaluation --------------------------------------------------------------------------------------
    def _check_range(self, f_pos: np.ndarray) -> None:
        if f_pos.size and (self.support.size == 0 or f_pos.min() < self.support[0] * (1 - 1e-12)
                           or f_pos.max() > self.support[-1] * (1 + 1e-12)):
            raise ValueError("frequency outside the range the model was built for")

    def _interp_diag(self, f_pos: np.ndarray) -> np.ndarray:
        self._check_range(f_pos)
        if f_pos.size == 0:
            return np.zeros((0, self.n_arm))
        if self.support.size == 1:
            return np.broadcast_to(self.diag[0], (f_pos.size, self.n_arm)).copy()
        if self._spline is None:
            self._spline = CubicSpline(np.log(self.support), np.log(self.diag), axis=0)
        return np.exp(self._spline(np.log(f_pos)))

    def _interp_omr(self, f_pos: np.ndarray) -> np.ndarray:
        if f_pos.size == 0:
            return np.zeros((0, len(self.pairs)))
        if self.support.size == 1:
            return np.broadcast_to(self.one_minus_rho[0], (f_pos.size, len(self.pairs))).copy()
        return self._interp_omr_pair(f_pos, slice(None))

    def _interp_omr_pair(self, f_pos: np.ndarray, pairs) -> np.ndarray:
        """1 - rho for the pair indices ``pairs`` (linear in log f), shape (n_freq, n_selected)."""
        table = self.one_minus_rho[:, pairs].reshape(self.support.size, -1)
        if self.support.size == 1:
            return np.broadcast_to(table[0], (f_pos.size, table.shape[1])).copy()
        ls = np.log(self.support)
        lf = np.log(f_pos)
        k = np.clip(np.searchsorted(ls, lf, side="right") - 1, 0, ls.size - 2)
        w = ((lf - ls[k]) / (ls[k + 1] - ls[k]))[:, None]
        return (1.0 - w) * table[k] + w * table[k + 1]

    def diagonal(self, frequency_hz) -> np.ndarray:
        """OPD PSD of each arm [m2 Hz-1], shape (n_freq, n_arm); 0 at f = 0."""
        f = _frequencies(frequency_hz).ravel()
        out = np.zeros((f.size, self.n_arm))
        pos = f > 0
        out[pos] = self._interp_diag(f[pos])
        return out

    def matrix(self, frequency_hz) -> np.ndarray:
        """Complex cross-spectral matrix [m2 Hz-1], shape (n_freq, n_arm, n_arm); 0 at f = 0."""
        f = _frequencies(frequency_hz).ravel()
        n = self.n_arm
        W = np.zeros((f.size, n * n), dtype=complex)  # flat (i, j) -> i n + j, reshaped at the end
        rows = np.flatnonzero(f > 0)
        fp = f[rows]
        d = self._interp_diag(fp)
        contiguous = rows.size > 0 and rows[-1] - rows[0] + 1 == rows.size
        Wp = W[rows[0]:rows[-1] + 1] if contiguous else np.zeros((rows.size, n * n), dtype=complex)
        Wp[:, np.arange(n) * (n + 1)] = d
        if self.pairs:
            ii, jj = np.array(self.pairs).T
            angle = (-2.0 * np.pi / self.V) * fp[:, None] * self.dr_par[None, :]
            s = np.sqrt(d)
            amp = s[:, ii] * s[:, jj] * (1.0 - self._interp_omr(fp))
            w_ij = np.empty(amp.shape, dtype=complex)
            w_ij.real = amp * np.cos(angle)
            w_ij.imag = amp * np.sin(angle)
            Wp[:, ii * n + jj] = w_ij
            Wp[:, jj * n + ii] = np.conj(w_ij)
        if not contiguous:
            W[rows] = Wp
        return W.reshape(f.size, n, n)

    def differential(self, frequency_hz, i: int, j: int) -> np.ndarray:
        """PSD of p_i - p_j [m2 Hz-1], W_ii + W_jj - 2 Re W_ij evaluated without cancellation."""
        if i == j:
            raise ValueError("differential piston needs two different arms")
        if i > j:
            i, j = j, i
        p = self.pairs.index((i, j))
        f = _frequencies(frequency_hz).ravel()
        out = np.zeros(f.size)
        pos = f > 0
        fp = f[pos]
        d = self._interp_diag(fp)
        si, sj = np.sqrt(d[:, i]), np.sqrt(d[:, j])
        omr = self._interp_omr_pair(fp, [p])[:, 0]
        half_phase = np.pi * fp * self.dr_par[p] / self.V
        # 1 - rho cos(a) = (1 - rho) + rho * 2 sin^2(a/2)
        out[pos] = (si - sj) ** 2 + 2.0 * si * sj * (omr + (1.0 - omr) * 2.0 * np.sin(half_phase) ** 2)
        return out


def _reshape_like(values: np.ndarray, frequency_hz) -> np.ndarray:
    return values.reshape(np.shape(frequency_hz) + values.shape[1:])


def piston_cross_spectral_matrix(frequency_hz, turbulence: Turbulence, *, positions_m, diameters_m) -> np.ndarray:
    """One-sided OPD cross-spectral matrix of the pistons of several apertures (Taylor frozen flow).

    W_ij(f) = (2/V) (lambda/2pi)^2 exp(-2 pi i f dr_par/V) integral dk_perp Phi(k) A_i(k) A_j(k)
    cos(2 pi dr_perp k_perp), k_par = f/V, |k| = sqrt(k_par^2 + k_perp^2), A = 2 J1(pi D k)/(pi D k),
    dr = r_i - r_j (Conan, Rousset & Madec 1995; docs/physics.md §1.2). See the module docstring for the
    sign convention (a downstream aperture lags). The k_perp integral uses a non-uniform node set
    (log-spaced around k_c plus uniform at 8 nodes per 1/D) with a Filon rule for the baseline
    oscillation, evaluated as 1 - rho without cancellation; the real coherence matrix is projected onto
    the positive semi-definite cone (clipping of numerical negative eigenvalues, < 1e-4 in practice).

    With more than 600 distinct positive frequencies the spectra are computed on an internal grid (log,
    40 per decade, plus uniform steps of V/(6 D_max)) and interpolated: cubic spline in log-log for the
    diagonal (< 0.5 % error, also across the nulls of the high-frequency aperture ripple) and linearly in
    log f for the real coherence; the Taylor phase is applied exactly.

    Parameters
    ----------
    frequency_hz : array_like
        Temporal frequencies [Hz] >= 0, any shape (n_freq after flattening). W(0) is returned as 0 (it
        is infinite for Kolmogorov; synthesized series have no DC component).
    turbulence : Turbulence
        r0 at its wavelength, frozen-flow speed V and direction (toward, from North through East), outer
        scale L0 (``None``: Kolmogorov); :class:`imod.atmosphere.turbulence.Turbulence`.
    positions_m : array_like, shape (n_arm, 2)
        Aperture centres (East, North) [m]; tested up to 8 arms.
    diameters_m : float or array_like, shape (n_arm,)
        Aperture diameters [m] (uniform circular pupils).

    Returns
    -------
    numpy.ndarray, complex, shape frequency_hz.shape + (n_arm, n_arm)
        W_ij(f) [m2 Hz-1], Hermitian and positive semi-definite at each frequency.
    """
    model = _PistonModel(frequency_hz, turbulence, positions_m=positions_m, diameters_m=diameters_m)
    return _reshape_like(model.matrix(frequency_hz), frequency_hz)


def piston_psd(frequency_hz, turbulence: Turbulence, *, diameter_m: float) -> np.ndarray:
    """Single-aperture piston OPD PSD (Conan, Rousset & Madec 1995; docs/physics.md §1.2), one-sided.

    W(f) = (2/V) (lambda/2pi)^2 integral dk_perp Phi(k) [2 J1(pi D k)/(pi D k)]^2, k_par = f/V. Low f:
    f^(-8/3); high f: f^(-17/3) with a decaying J1 ripple (see :func:`piston_psd_asymptotes`).

    Parameters
    ----------
    frequency_hz : array_like
        Frequencies [Hz] >= 0; W(0) is returned as 0.
    turbulence : Turbulence
        r0 at its wavelength, frozen-flow speed V and outer scale L0 (the wind direction does not enter).
    diameter_m : float
        Aperture diameter D [m].

    Returns
    -------
    numpy.ndarray
        One-sided OPD PSD [m2 Hz-1], shape of ``frequency_hz``.
    """
    model = _PistonModel(frequency_hz, turbulence, positions_m=[[0.0, 0.0]], diameters_m=diameter_m)
    return _reshape_like(model.diagonal(frequency_hz)[:, 0], frequency_hz)


def differential_piston_psd(frequency_hz, turbulence: Turbulence, *, baseline_m, diameter_m: float) -> np.ndarray:
    """Differential piston OPD PSD [m2 Hz-1] of two equal apertures, W11 + W22 - 2 Re W12.

    Equivalent to the filter [2 J1(pi D k)/(pi D k)]^2 4 sin^2(pi B.k) of Conan et al. 1995 (docs/physics.md
    §1.2); evaluated as 2 W11 [(1 - rho) + rho 2 sin^2(pi f B_par / V)] so that the f^(-2/3) regime
    (f << 0.2 V/B, where W_diff << W11) keeps full relative precision.

    Parameters
    ----------
    frequency_hz : array_like
        Frequencies [Hz] >= 0; W(0) is returned as 0.
    turbulence : Turbulence
        As in :func:`piston_cross_spectral_matrix`.
    baseline_m : array_like, shape (2,)
        Baseline vector (East, North) [m] from aperture 2 to aperture 1 (the PSD is even in B).
    diameter_m : float
        Aperture diameter D [m] of both apertures.

    Returns
    -------
    numpy.ndarray
        One-sided PSD [m2 Hz-1], shape of ``frequency_hz``.
    """
    b = np.asarray(baseline_m, dtype=float)
    if b.shape != (2,):
        raise ValueError(f"baseline_m must have shape (2,) [East, North], got {b.shape}")
    model = _PistonModel(frequency_hz, turbulence, positions_m=np.stack([b, np.zeros(2)]), diameters_m=diameter_m)
    return _reshape_like(model.differential(frequency_hz, 0, 1), frequency_hz)


# ----------------------------------------------------------------------------------------------------------
# tilt
# ----------------------------------------------------------------------------------------------------------
class _TiltModel:
    """Z-tilt angle-of-arrival PSDs (parallel and perpendicular to the wind) on a support grid.

    W_a(f) = (2/V) integral dk_perp Phi(k) 2 [2 J2(pi D k)/(pi D k)]^2 2 cos^2(phi) (parallel) or
    2 sin^2(phi) (perpendicular), phi the angle of k to the wind, cos(phi) = k_par/|k| (docs/physics.md §1.3,
    Noll 1976 Q_j); angle alpha = 2 lambda a_2 / (pi D), so W_alpha = (2 lambda / (pi D))^2 W_a [rad2 Hz-1].
    The parallel/perpendicular cross-spectrum vanishes (odd integrand in k_perp).
    """

    def __init__(self, frequency_hz, turbulence: Turbulence, *, diameter_m, resolution: float = 1.0):
        D = _positive("diameter_m", diameter_m)
        r0 = _positive("r0_m", turbulence.r0_m)
        lam = _positive("r0_wavelength_m", turbulence.r0_wavelength_m)
        self.V = V = _positive("wind_speed_m_s", turbulence.wind_speed_m_s)
        L0 = _outer_scale(turbulence.outer_scale_m)
        self._spline = None
        f = np.unique(_frequencies(frequency_hz).ravel())
        f_pos = f[f > 0]
        self.support = np.array([]) if f_pos.size == 0 else _support_frequencies(f_pos, V, D, resolution)
        self.psd = np.empty((self.support.size, 2))
        if f_pos.size == 0:
            return
        kpar = self.support / V
        kappa0 = 0.0 if L0 is None else 1.0 / L0
        kc = np.sqrt(kpar**2 + kappa0**2)
        scale = (2.0 / V) * (2.0 * lam / (np.pi * D)) ** 2
        for band, x in _kperp_bands(kc, D, D, resolution):
            t_w = _trapezoid_weights(x)
            for sl in _chunks(band.size, x.size):
                rows = band[sl]
                kp2 = kpar[rows, None] ** 2
                q2 = kp2 + x[None, :] ** 2  # > 0 since kappa_par > 0
                phi = VON_KARMAN_CONSTANT * r0 ** (-5.0 / 3.0) * (q2 + kappa0**2) ** (-11.0 / 6.0)
                base = phi * 2.0 * _ztilt_amplitude(np.pi * D * np.sqrt(q2)) ** 2 * 2.0 / q2
                self.psd[rows, 0] = 2.0 * scale * ((base * kp2) @ t_w)
                self.psd[rows, 1] = 2.0 * scale * ((base * x[None, :] ** 2) @ t_w)

    def evaluate(self, frequency_hz, axis: int) -> np.ndarray:
        f = _frequencies(frequency_hz).ravel()
        out = np.zeros(f.size)
        pos = f > 0
        fp = f[pos]
        if fp.size:
            if self.support.size == 0 or fp.min() < self.support[0] * (1 - 1e-12) or \
                    fp.max() > self.support[-1] * (1 + 1e-12):
                raise ValueError("frequency outside the range the model was built for")
            if self.support.size == 1:
                out[pos] = self.psd[0, axis]
            else:
                if self._spline is None:
                    self._spline = CubicSpline(np.log(self.support), np.log(self.psd), axis=0)
                out[pos] = np.exp(self._spline(np.log(fp))[:, axis])
        return out


_TILT_AXES = {"parallel": 0, "perpendicular": 1}


def tilt_psd(frequency_hz, turbulence: Turbulence, *, diameter_m: float, axis: str = "parallel") -> np.ndarray:
    """Z-tilt angle-of-arrival PSD per axis [rad2 Hz-1] of one circular aperture (Taylor frozen flow).

    Z-tilt filter |Q|^2 = 2 [2 J2(pi D k)/(pi D k)]^2 2 cos^2(phi) (parallel to the wind) or 2 sin^2(phi)
    (perpendicular), docs/physics.md §1.3 (Conan et al. 1995; Noll 1976); alpha = 2 lambda a_2 / (pi D). Low f:
    f^(-2/3) (0.0771 / 0.115 lambda^2 r0^(-5/3) V^(-1/3) for parallel / perpendicular, Kolmogorov); high
    f: f^(-17/3). Kolmogorov integral: :func:`tilt_variance_rad2`. Achromatic (lambda^2 r0^(-5/3)).

    Parameters
    ----------
    frequency_hz : array_like
        Frequencies [Hz] >= 0 (0 gives 0).
    turbulence : Turbulence
        r0 at its wavelength, wind speed V and outer scale L0 (``axis`` is relative to the wind direction).
    diameter_m : float
        Aperture diameter D [m].
    axis : {"parallel", "perpendicular"}
        Tilt axis relative to the wind direction.

    Returns
    -------
    numpy.ndarray
        One-sided PSD of the on-sky tilt angle along ``axis`` [rad2 Hz-1], shape of ``frequency_hz``.
    """
    if axis not in _TILT_AXES:
        raise ValueError(f"axis must be 'parallel' or 'perpendicular', got {axis!r}")
    model = _TiltModel(frequency_hz, turbulence, diameter_m=diameter_m)
    return _reshape_like(model.evaluate(frequency_hz, _TILT_AXES[axis]), frequency_hz)


# ----------------------------------------------------------------------------------------------------------
# analytic references
# ----------------------------------------------------------------------------------------------------------
def piston_psd_asymptotes(frequency_hz, *, diameter_m: float, r0_m: float, r0_wavelength_m: float,
                          wind_speed_m_s: float) -> PistonAsymptotes:
    """Kolmogorov asymptotes of the single-aperture piston OPD PSD (Conan et al. 1995; docs/physics.md §1.2).

    low  = (lambda/2pi)^2 0.0771 r0^(-5/3) V^(5/3) f^(-8/3)            (f << V/D, = point phase PSD)
    high = (lambda/2pi)^2 0.00207 r0^(-5/3) D^(-3) V^(14/3) f^(-17/3)    (f >> V/D, mean over J1 ripple)
    knee = (0.00207/0.0771)^(1/3) V/D = 0.2995 V/D. Exact coefficients are the closed forms in
    ``_PISTON_LOW_COEFF`` and ``_PISTON_HIGH_COEFF``.

    Parameters
    ----------
    frequency_hz : array_like
        Frequencies [Hz] > 0.
    diameter_m : float
        Aperture diameter D [m].
    r0_m : float
        Fried parameter [m] at ``r0_wavelength_m``.
    r0_wavelength_m : float
        Wavelength [m] of ``r0_m``.
    wind_speed_m_s : float
        Wind speed V [m s-1].

    Returns
    -------
    PistonAsymptotes
        ``low_m2_per_hz``, ``high_m2_per_hz`` (shape of ``frequency_hz``) and ``knee_frequency_hz``.
    """
    f = np.asarray(frequency_hz, dtype=float)
    D = _positive("diameter_m", diameter_m)
    r0 = _positive("r0_m", r0_m)
    V = _positive("wind_speed_m_s", wind_speed_m_s)
    opd = _opd_factor(r0_wavelength_m)
    with np.errstate(divide="ignore"):
        low = opd * _PISTON_LOW_COEFF * r0 ** (-5.0 / 3.0) * V ** (5.0 / 3.0) * f ** (-8.0 / 3.0)
        high = opd * _PISTON_HIGH_COEFF * r0 ** (-5.0 / 3.0) * D**-3 * V ** (14.0 / 3.0) * f ** (-17.0 / 3.0)
    knee = (_PISTON_HIGH_COEFF / _PISTON_LOW_COEFF) ** (1.0 / 3.0) * V / D
    return PistonAsymptotes(low, high, float(knee))


def tilt_variance_rad2(diameter_m: float, r0_m: float, r0_wavelength_m: float) -> float:
    """Kolmogorov Z-tilt angle-of-arrival variance per axis [rad2]: 0.182 lambda^2 D^(-1/3) r0^(-5/3).

    (2 lambda/(pi D))^2 <a_2^2> with <a_2^2> = 0.4489 (D/r0)^(5/3) per axis (Noll 1976; closed form in
    ``_ZTILT_COEFF``, docs/physics.md §1.3); both axes together are twice this. Achromatic.

    Parameters
    ----------
    diameter_m : float
        Aperture diameter D [m].
    r0_m : float
        Fried parameter [m] at ``r0_wavelength_m``.
    r0_wavelength_m : float
        Wavelength [m] of ``r0_m``.

    Returns
    -------
    float
        Variance of the Z-tilt angle of arrival along one axis [rad2].
    """
    D = _positive("diameter_m", diameter_m)
    r0 = _positive("r0_m", r0_m)
    lam = _positive("r0_wavelength_m", r0_wavelength_m)
    return float((2.0 * lam / (np.pi * D)) ** 2 * _ZTILT_COEFF * (D / r0) ** (5.0 / 3.0))


def differential_piston_variance_m2(baseline_m, r0_m: float, r0_wavelength_m: float) -> float:
    """Kolmogorov point-to-point OPD variance [m2]: (lambda/2pi)^2 6.88 (B/r0)^(5/3) (docs/physics.md §1.1).

    This is the phase structure function at separation B converted to OPD. The differential piston of two
    apertures of diameter D is slightly smaller: to leading order the ratio is
    1 - 0.299 (D/B)^(5/3) + 0.174 (D/B)^2 (the first term is 2 x the piston-removed variance
    1.0299 (D/r0)^(5/3) of Noll 1976, the second the averaging of D_phi over the apertures) [derived];
    for D/B < 0.01 the difference is < 1e-4.

    Parameters
    ----------
    baseline_m : float or array_like, shape (2,)
        Baseline length [m] or vector (East, North) [m].
    r0_m : float
        Fried parameter [m] at ``r0_wavelength_m``.
    r0_wavelength_m : float
        Wavelength [m] of ``r0_m``.

    Returns
    -------
    float
        Point-to-point OPD variance [m2] at separation B.
    """
    B = float(np.linalg.norm(np.atleast_1d(np.asarray(baseline_m, dtype=float))))
    r0 = _positive("r0_m", r0_m)
    return float(_opd_factor(r0_wavelength_m) * KOLMOGOROV_STRUCTURE_CONSTANT * (B / r0) ** (5.0 / 3.0))
