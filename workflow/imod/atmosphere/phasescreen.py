"""Von Karman phase screens and frozen-flow Zernike time series of one telescope aperture.

Two products:

* :func:`phase_screen` - an ``n x n`` FFT phase screen [rad at the wavelength of ``r0``] with subharmonics
  (Lane, Glindemann & Dainty 1992; in the form of Johansson & Gavel 1994 / Schmidt 2010, docs/physics.md §1.6).
* :func:`zernike_series` - Noll Zernike coefficients [m of OPD] of a screen translating across a circular
  (optionally obscured) aperture at the wind speed (Taylor frozen flow), sampled at ``sample_rate_hz``:
  the higher-order atmospheric modal disturbances (Z4...Z37) of the integrated model.
* :func:`screen_series` - the same screen's Z2..Z<max_noll>, the slope of the residual beyond them (with
  :func:`centroid_tilt_matrix`: the image-centroid G-tilt) and the residual itself (:class:`ScreenResidual`,
  the strip the pupil crosses) for VINCI's fibre overlap (issue 13: coupling from the whole wavefront);
  :func:`residual_variance` is Noll's Delta_J it is tested against.

Spectral representation and normalisation
-----------------------------------------
The phase is a sum of plane waves over cells of the spatial-frequency plane (kappa in cycles m-1),

    phi(r) = Re sum_k c_k sqrt(A_k) exp(2 pi i kappa_k . r),    c_k = a_k + i b_k,  a_k, b_k ~ N(0, 1),

with ``A_k`` the phase power of cell k [rad2]: ``A_k = Phi(kappa_k) dkappa_u dkappa_v`` (midpoint rule), where
Phi = 0.022896 r0^(-5/3) (kappa^2 + L0^(-2))^(-11/6) [rad2 m2] is :func:`imod.atmosphere.spectra.von_karman_phase_psd`
(docs/physics.md §1.1). Then E[phi(r) phi(r')] = sum_k A_k cos(2 pi kappa_k . (r - r')), the quadrature of the
exact covariance integral(Phi cos); on an N x N grid of step dx this is ``phi = Re(N^2 ifft2(c sqrt(A)))`` with
dkappa = 1/(N dx) (the normalisation of Schmidt 2010 / docs/physics.md §1.6; the real part of a non-Hermitian
complex screen has exactly the variance sum A_k). The kappa = 0 cell is empty.

Low orders (the slowly converging Kolmogorov tilt, whose variance density grows as kappa^(1/3) towards
kappa -> 0) need two additions:

* **Subharmonics** (Lane et al. 1992): the empty central cell is tiled by 3 x 3 grids of cells of side
  dkappa / 3^p, p = 1..levels, each level's own centre being tiled by the next (the scheme of Schmidt 2010,
  aotools ``ft_sh_phase_screen``); the last centre is left empty. These waves are not periodic on the grid.
  The number of levels is chosen so that the Kolmogorov tilt variance omitted in the last centre
  (1.19 (h D)^(1/3) of Noll's value for a cell of half width h [derived: integral of Phi (pi D kappa/2)^2 over
  the disc kappa < h, over 0.898 (D/r0)^(5/3)]) is below 0.5 % for an aperture as large as the screen, or,
  for a finite L0, until h < 0.01 / L0 (flat spectrum: the omitted power vanishes as h^4).
* **Tilt-preserving cell weights** [derived, this module]: the midpoint rule is poor for cells whose
  width is comparable to their distance from the origin (Phi varies by 3^(11/3) = 56 across a subharmonic
  cell). For every cell with width / |kappa| > 0.1 (subharmonic cells, FFT cells next to the origin)
  ``A_k = integral_cell Phi(kappa) kappa^2 d2kappa / kappa_k^2`` (8 x 8 Gauss-Legendre), which makes the cell's
  contribution to the Zernike tilt exact (the tilt filter is proportional to kappa^2 for pi D kappa << 1).
  Plain Lane subharmonics (3 levels, midpoint weights) give 0.73-0.83 of Noll's Kolmogorov tilt for
  screens 4-16 D wide; with these weights and the automatic levels the ensemble tilt is within 1 % [derived:
  exact ensemble variances of the discretisation, tests/unit/test_atmosphere_phasescreen.py].

Square-grid anisotropy: for N dx = 4 D the ensemble Z6 (cos 2 theta astigmatism) is 6 % high, Z4 3 %, Z5 0 %
(the four axis cells next to the origin outweigh the diagonal ones); 1.5 % for N dx = 8 D [derived]. Use
screens >= 8 D wide where the second-order modes matter to better than 5 %.

Frozen-flow strip
-----------------
:func:`zernike_series` never builds a square screen. In a frame with axis ``u`` along the wind and ``v``
across, the screen is a strip of ``P = pupil_points`` pixels across (the pupil width) and ``N_u`` pixels along,
pixel dx = D / P. Along ``u`` the frequencies are those of an FFT of length ``N_u`` (periodic, dkappa_u =
1/(N_u dx)); across ``v`` the phase is synthesised directly on the P columns from a non-uniform set of
frequencies: uniform cells of width 1/W (W = ``screen_width_factor`` x D, the transverse period; 1/(4 D)
resolves the pupil-scale covariance) up to the Nyquist frequency 1/(2 dx), and, near kappa_v = 0, cells of
width 0.095 max(K, |kappa_v|) for the rows with |kappa_u| >= K (rows grouped by octaves), so that every cell
has width / |kappa| <= 0.1 and the midpoint rule holds; the remaining origin cell (dkappa_u x dkappa_u)
gets the subharmonics above (levels for aperture D). Cost is O(N_u P (n_v + log N_u)) with n_v ~ 2 W/dx +
O(100) columns, memory O(N_u P): a long strip along the wind is cheap, which a square screen of side N_u is
not. Ensemble variances of the discretisation for P = 64: Noll's Z2..Z21 within 1.4 %, Z22..Z37 within 3 %
(the pupil sampling); von Karman (L0 = 3 D, P = 16) Z2..Z11 within 0.1 % of the exact integral [derived].

The pupil is then a P x P window on the strip; its coefficients are one matrix product of the windows at all
integer pixel shifts with the least-squares projector of Noll modes 1..37 on the pupil pixels
(:func:`imod.optics.zernike.zernike_basis`: unit rms over the full disc of diameter D), of which the rows in
``noll`` are kept. All 37 are fitted whatever ``noll`` is: the modes are not exactly orthogonal on a pixel
grid, and fitting fewer modes lets the unfitted ones bias the fitted ones (coma -5 % at P = 16 when only
Z1..Z11 are fitted [derived]). The shift series (step dx / V in time) is interpolated to ``sample_rate_hz``
with a cubic spline. Justification: the temporal cut-off of radial order n is about 0.3 (n + 1) V / D (Conan
et al. 1995, docs/physics.md §1.3 [unverified]), 2.4 V / D for n = 7 (Z29..Z36), while the shift rate is
V / dx = P V / D = 64 V / D for P = 64: the spline interpolates signals sampled ~25 times per period at the
cut-off (relative error ~ (2 pi f dx / V)^4 / 384 < 1e-5 there). Output rates below 2 x the modal cut-off
alias, as real sampling would (no anti-alias filter is applied).

Long intervals: one strip holds at most ``max_strip_points`` pixels along the wind (default 2^16 = 65536,
[assumption]: peak memory ~0.35 GB at P = 64 with 34 modes). Longer runs are **chained**: independent strips
(successive draws of the same generator), consecutive shift series cross-faded over ``4 P`` shifts (4 D of
travel) with weights cos and sin of (pi/2) (s + 1/2) / (4 P) (sum of squares 1: the variance is preserved
exactly; correlations across a junction are lost, i.e. no power below ~ V / (strip length)). For an 8 m
aperture at P = 64 one strip holds 8 km of screen (the project's intervals are <= ~250 m).

Geometry (as :mod:`imod.atmosphere.spectra`): pupil coordinates (x, y) = (East, North), Zernike angle theta from x
towards y; ``wind_azimuth_deg`` is the direction the wind blows toward, from North through East, so the
screen moves along w = (sin az, cos az) and phi(r, t) = phi0(r - V t w).
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass
from typing import TYPE_CHECKING, ClassVar, NamedTuple

import numpy as np
from scipy import fft as sp_fft
from scipy.interpolate import CubicSpline

from imod.atmosphere.spectra import VON_KARMAN_CONSTANT
from imod.config.params import ConfigParams, check
from imod.optics.zernike import MAX_NOLL, noll_to_nm, zernike_basis

if TYPE_CHECKING:
    from imod.atmosphere.turbulence import Turbulence

__all__ = ["PhaseScreenSettings", "ScreenResidual", "ScreenSeries", "centroid_tilt_matrix", "noll_variance",
           "phase_screen", "residual_variance", "screen_series", "subharmonic_levels", "zernike_series"]


@dataclass(frozen=True)
class PhaseScreenSettings(ConfigParams):
    """Moving phase screens of the integrated model (config section ``atmosphere.phase_screen``).

    Parameters
    ----------
    max_noll : int
        Highest Noll index of the higher-order modes Z4..Z<max_noll> (4..37, the modes of
        :func:`imod.optics.zernike.zernike_basis`).
    pupil_points : int
        Screen samples P across the aperture (>= 8); the shift step is D / P.
    """

    SECTION: ClassVar[str] = "atmosphere.phase_screen"

    max_noll: int
    pupil_points: int

    def __post_init__(self) -> None:
        self.check_finite()
        for key, low, high in (("max_noll", 4, MAX_NOLL), ("pupil_points", 8, None)):
            v = getattr(self, key)
            ok = isinstance(v, int | np.integer) and not isinstance(v, bool) and v >= low and (high is None
                                                                                               or v <= high)
            check(ok, self.SECTION, key, v, f"an integer >= {low}" + (f" and <= {high}" if high else ""))

    @property
    def noll(self) -> list[int]:
        """Noll indices 4..max_noll of the series, in order."""
        return list(range(4, int(self.max_noll) + 1))

#: Cells with (largest width) / |kappa_centre| above this get tilt-preserving Gauss-Legendre weights
#: (midpoint error for kappa^(-5/3) is ~ 0.25 % at 0.1) [derived].
_CELL_RATIO_EXACT = 0.1
#: Gauss-Legendre order per axis of the cell integrals.
_GL_ORDER = 8
#: Width / left edge of the non-uniform strip columns (width / centre <= 2 r / (2 + r) < 0.1).
_COLUMN_WIDTH_RATIO = 0.095
#: Target fraction of the Kolmogorov Z-tilt variance left in the innermost (empty) subharmonic cell.
_TILT_OMISSION_TARGET = 0.005
#: Coefficient of the omitted fraction: 1.5 pi^3 C / 0.898 (D/r0 units) = 1.186 [derived, module docstring].
_TILT_OMISSION_COEFF = 1.5 * np.pi**3 * VON_KARMAN_CONSTANT / (2 * 0.4489)
_MAX_LEVELS = 20
#: Rows of the strip synthesised at once (bounds the temporary arrays).
_ROW_CHUNK = 4096
#: Windows projected at once.
_WINDOW_CHUNK = 512

_GL_X, _GL_W = np.polynomial.legendre.leggauss(_GL_ORDER)


# ----------------------------------------------------------------------------------------------------------
# validation
# ----------------------------------------------------------------------------------------------------------
def _positive(name: str, value) -> float:
    try:
        if isinstance(value, str | bytes):
            raise TypeError
        v = float(value)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be a finite positive number, got {value!r}") from None
    if not np.isfinite(v) or v <= 0:
        raise ValueError(f"{name} must be a finite positive number, got {value!r}")
    return v


def _kappa0(outer_scale_m) -> float:
    """1/L0 [cycles m-1]; 0 for Kolmogorov (``None`` or ``inf``)."""
    if outer_scale_m is None:
        return 0.0
    try:
        if isinstance(outer_scale_m, str | bytes):
            raise TypeError
        L0 = float(outer_scale_m)
    except (TypeError, ValueError):
        raise ValueError(f"outer_scale_m must be None, inf or a positive number [m], got {outer_scale_m!r}") \
            from None
    if np.isinf(L0) and L0 > 0:
        return 0.0
    if not np.isfinite(L0) or L0 <= 0:
        raise ValueError(f"outer_scale_m must be None, inf or a positive number [m], got {outer_scale_m!r}")
    return 1.0 / L0


def _as_float(value) -> float:
    """float(value), or NaN for strings and non-numbers (the caller's range check then names the argument)."""
    if isinstance(value, str | bytes):
        return float("nan")
    try:
        return float(value)
    except (TypeError, ValueError):
        return float("nan")


def _integer(name: str, value, minimum: int) -> int:
    if isinstance(value, bool) or not isinstance(value, int | np.integer) or value < minimum:
        raise ValueError(f"{name} must be an integer >= {minimum}, got {value!r}")
    return int(value)


def _generator(rng) -> np.random.Generator:
    if isinstance(rng, np.random.Generator):
        return rng
    if isinstance(rng, int | np.integer) and not isinstance(rng, bool) and rng >= 0:
        return np.random.default_rng(int(rng))
    raise ValueError(f"rng must be a numpy.random.Generator or a non-negative int seed, got {rng!r}")


def _levels_argument(subharmonics) -> int | None:
    """``True`` -> automatic (None), ``False`` -> 0, int >= 0 -> that many levels."""
    if isinstance(subharmonics, bool | np.bool_):
        return None if subharmonics else 0
    if isinstance(subharmonics, int | np.integer) and 0 <= subharmonics <= _MAX_LEVELS:
        return int(subharmonics)
    raise ValueError(f"subharmonics must be True, False or a number of levels 0..{_MAX_LEVELS}, "
                     f"got {subharmonics!r}")


# ----------------------------------------------------------------------------------------------------------
# spectral cells
# ----------------------------------------------------------------------------------------------------------
def _psd(k2: np.ndarray, r0_m: float, kappa0: float) -> np.ndarray:
    """Von Karman phase PSD [rad2 m2] at squared spatial frequency k2 [cycles2 m-2] (docs/physics.md §1.1)."""
    return VON_KARMAN_CONSTANT * r0_m ** (-5.0 / 3.0) * (k2 + kappa0**2) ** (-11.0 / 6.0)


def _cell_power(ku, kv, wu, wv, *, r0_m: float, kappa0: float) -> np.ndarray:
    """Phase power A [rad2] of cells centred at (ku, kv) [cycles m-1] with widths (wu, wv), broadcast.

    Midpoint Phi(kappa_c) wu wv where max(wu, wv) / |kappa_c| <= 0.1; elsewhere the tilt-preserving weight
    integral_cell Phi kappa^2 / kappa_c^2 (Gauss-Legendre 8 x 8). Cells centred at the origin must not occur.
    """
    ku, kv, wu, wv = np.broadcast_arrays(*(np.asarray(a, dtype=float) for a in (ku, kv, wu, wv)))
    k2 = ku**2 + kv**2
    out = _psd(k2, r0_m, kappa0) * wu * wv
    close = np.maximum(wu, wv) ** 2 > (_CELL_RATIO_EXACT**2) * k2
    if np.any(close):
        cu, cv, du, dv, c2 = (a[close][:, None, None] for a in (ku, kv, wu, wv, k2))
        qu = cu + 0.5 * du * _GL_X[None, :, None]
        qv = cv + 0.5 * dv * _GL_X[None, None, :]
        q2 = qu**2 + qv**2
        weights = 0.25 * _GL_W[None, :, None] * _GL_W[None, None, :]
        mean = np.sum(weights * _psd(q2, r0_m, kappa0) * q2, axis=(1, 2))
        out[close] = mean / c2[:, 0, 0] * du[:, 0, 0] * dv[:, 0, 0]
    return out


def subharmonic_levels(cell_size_cpm: float, aperture_m: float, outer_scale_m=None) -> int:
    """Number of subharmonic levels for an empty origin cell of side ``cell_size_cpm`` [cycles m-1].

    Smallest p with 1.19 (h_p D)^(1/3) <= 0.005, h_p = cell / (2 3^p) the half width of the innermost cell
    (the Kolmogorov tilt variance left out, as a fraction of Noll's 0.898 (D/r0)^(5/3), module docstring),
    or, for a finite L0, h_p <= 0.01 / L0; at most 20.

    Parameters
    ----------
    cell_size_cpm : float
        Side of the origin cell of the FFT grid, 1/(N dx) [cycles m-1] (the larger side for a rectangle).
    aperture_m : float
        Largest aperture [m] whose tilt must be right (the screen side for :func:`phase_screen`).
    outer_scale_m : float or None
        Outer scale L0 [m]; ``None`` is Kolmogorov.

    Returns
    -------
    int
        Number of levels (0..20).
    """
    cell = _positive("cell_size_cpm", cell_size_cpm)
    D = _positive("aperture_m", aperture_m)
    kappa0 = _kappa0(outer_scale_m)
    for p in range(_MAX_LEVELS + 1):
        h = 0.5 * cell / 3.0**p
        if _TILT_OMISSION_COEFF * (h * D) ** (1.0 / 3.0) <= _TILT_OMISSION_TARGET or h <= 0.01 * kappa0:
            return p
    return _MAX_LEVELS


def _subharmonic_cells(cell_u: float, cell_v: float, levels: int, *, r0_m: float, kappa0: float):
    """Frequencies (ku, kv) [cycles m-1] and powers [rad2] of the nested 3 x 3 subharmonic grids.

    Level p = 1..levels: the 8 non-central cells of side (cell_u, cell_v) / 3^p around the origin.
    """
    i, j = np.meshgrid([-1.0, 0.0, 1.0], [-1.0, 0.0, 1.0], indexing="ij")
    ring = (i != 0) | (j != 0)
    i, j = i[ring], j[ring]
    scale = 3.0 ** -np.arange(1, levels + 1)
    du = (cell_u * scale)[:, None] * np.ones_like(i)
    dv = (cell_v * scale)[:, None] * np.ones_like(j)
    ku, kv = (du * i).ravel(), (dv * j).ravel()
    power = _cell_power(ku, kv, du.ravel(), dv.ravel(), r0_m=r0_m, kappa0=kappa0)
    return ku, kv, power


def _expm1i(theta: np.ndarray) -> np.ndarray:
    """exp(i theta) - 1 without cancellation: 2 i sin(theta/2) exp(i theta/2)."""
    return 2j * np.sin(0.5 * theta) * np.exp(0.5j * theta)


def _plane_waves(coeff, ku, kv, u_m, v_m) -> np.ndarray:
    """Re sum_w coeff_w [exp(2 pi i (ku_w u + kv_w v)) - 1] on the grid u (rows) x v (columns) [rad].

    The -1 removes each wave's (large, for deep levels) piston; separable evaluation with
    e^(i(a+b)) - 1 = (e^(ia) - 1)(e^(ib) - 1) + (e^(ia) - 1) + (e^(ib) - 1), the exponentials computed once
    per distinct frequency.
    """
    if coeff.size == 0:
        return np.zeros((u_m.size, v_m.size))
    ku_unique, ku_index = np.unique(ku, return_inverse=True)
    kv_unique, kv_index = np.unique(kv, return_inverse=True)
    eu = _expm1i(2.0 * np.pi * np.outer(u_m, ku_unique))[:, ku_index]  # (n_u, n_w)
    ev = _expm1i(2.0 * np.pi * np.outer(v_m, kv_unique))[:, kv_index]  # (n_v, n_w)
    total = (eu * coeff) @ ev.T + (eu @ coeff)[:, None] + (ev @ coeff)[None, :]
    return total.real


def _complex_normal(rng: np.random.Generator, shape) -> np.ndarray:
    z = rng.standard_normal((*shape, 2))
    return z[..., 0] + 1j * z[..., 1]


# ----------------------------------------------------------------------------------------------------------
# square screen
# ----------------------------------------------------------------------------------------------------------
def phase_screen(n: int, dx_m: float, *, r0_m: float, outer_scale_m: float | None = None, rng,
                 subharmonics: bool | int = True) -> np.ndarray:
    """Square von Karman phase screen [rad at the wavelength of ``r0_m``] by the FFT method + subharmonics.

    phi = Re(N^2 ifft2(c sqrt(A))) + subharmonics, c complex standard normal (E|c|^2 = 2), A the cell power
    Phi(kappa) dkappa^2 with Phi = 0.022896 r0^(-5/3) (kappa^2 + L0^(-2))^(-11/6) and dkappa = 1/(N dx)
    (docs/physics.md §1.1, §1.6), so that E[phi(r) phi(r')] = sum A cos(2 pi kappa.(r - r')); tilt-preserving weights
    near the origin and Lane et al. (1992) subharmonics as described in the module docstring. The screen
    mean is not constrained (piston is meaningless for Kolmogorov); each subharmonic wave is written as
    Re c (exp(i 2 pi kappa.r) - 1), zero at the screen centre, so its (large) piston never enters.

    Parameters
    ----------
    n : int
        Screen side [pixels], >= 2.
    dx_m : float
        Pixel pitch [m].
    r0_m : float
        Fried parameter [m] at the wavelength for which the phase is wanted.
    outer_scale_m : float or None
        Outer scale L0 [m]; ``None`` (or ``inf``) is Kolmogorov.
    rng : numpy.random.Generator or int
        Random source (an int seeds ``numpy.random.default_rng``). Draws: 2 n^2 normals for the FFT cells,
        then 16 per subharmonic level.
    subharmonics : bool or int
        ``True``: automatic number of levels (:func:`subharmonic_levels` with the screen side as aperture);
        ``False``/0: none; an int: that many levels.

    Returns
    -------
    numpy.ndarray
        Phase [rad], shape (n, n); axis 0 is x, axis 1 is y, pixel (i, j) at ((i - n/2) dx, (j - n/2) dx).
    """
    n = _integer("n", n, 2)
    dx = _positive("dx_m", dx_m)
    r0 = _positive("r0_m", r0_m)
    kappa0 = _kappa0(outer_scale_m)
    levels = _levels_argument(subharmonics)
    rng = _generator(rng)

    dk = 1.0 / (n * dx)
    k = sp_fft.fftfreq(n, dx)
    ku, kv = np.meshgrid(k, k, indexing="ij")
    origin = (ku == 0) & (kv == 0)
    power = _cell_power(np.where(origin, dk, ku), kv, dk, dk, r0_m=r0, kappa0=kappa0)
    power[origin] = 0.0
    c = _complex_normal(rng, (n, n)) * np.sqrt(power)
    screen = (n * n * sp_fft.ifft2(c, workers=1)).real
    if levels is None:
        levels = subharmonic_levels(dk, n * dx, outer_scale_m)
    if levels:
        su, sv, sp = _subharmonic_cells(dk, dk, levels, r0_m=r0, kappa0=kappa0)
        coeff = _complex_normal(rng, sp.shape) * np.sqrt(sp)
        x = (np.arange(n) - n / 2) * dx
        screen += _plane_waves(coeff, su, sv, x, x)
    return screen


# ----------------------------------------------------------------------------------------------------------
# frozen-flow strip
# ----------------------------------------------------------------------------------------------------------
class _StripSpectrum:
    """Cells of the strip screen: FFT rows along the wind x non-uniform columns across it.

    Rows: ``ku`` (n_u,) [cycles m-1] in FFT order, width ``du`` = 1/(n_u dx). Columns (per group of rows):
    uniform cells of width 1/W (W = width_factor x pupil width) where width/|kappa_v| <= 0.1; below that,
    cells of width 0.095 max(K, |kappa_v|) (log-spaced above K) down to a central cell [-b, b], where rows are
    grouped by octaves of |ku| / du, K is the group's smallest |ku| and b = max(du/2, 0.05 K): every cell
    keeps width/|kappa| <= 0.1, and high rows need few columns. The origin cell
    (du x du, row 0) is empty and carries the subharmonics ``sub_ku``, ``sub_kv``, ``sub_power``.
    """

    def __init__(self, n_u: int, n_across: int, dx: float, *, r0_m: float, kappa0: float, width_factor: float,
                 levels: int | None, aperture_m: float):
        self.r0, self.kappa0 = r0_m, kappa0
        self.n_u = n_u
        self.du = 1.0 / (n_u * dx)
        self.ku = sp_fft.fftfreq(n_u, dx)
        n_wide = max(2, int(round(width_factor * n_across)))
        n_wide += n_wide % 2
        dv0 = 1.0 / (n_wide * dx)
        m_split = min(int(np.ceil(1.0 / _CELL_RATIO_EXACT)), n_wide // 2)
        uniform = np.arange(m_split + 1, n_wide // 2 + 1, dtype=float) * dv0
        split = (m_split + 0.5) * dv0 if m_split < n_wide // 2 else 0.5 / dx
        index = np.abs(np.rint(self.ku / self.du)).astype(np.int64)
        group = np.where(index == 0, 0, np.floor(np.log2(np.maximum(index, 1))).astype(np.int64) + 1)
        self.groups = []
        for g in np.unique(group):
            k_min = 0.0 if g == 0 else 2.0 ** (g - 1) * self.du
            kv, dv = self._columns(k_min, split, uniform, dv0, nyquist=n_wide // 2 * dv0)
            self.groups.append((np.flatnonzero(group == g), kv, dv))
        if levels is None:
            levels = subharmonic_levels(self.du, aperture_m, None if kappa0 == 0 else 1.0 / kappa0)
        self.sub_ku, self.sub_kv, self.sub_power = _subharmonic_cells(self.du, self.du, levels, r0_m=r0_m,
                                                                      kappa0=kappa0)

    def _columns(self, k_min: float, split: float, uniform: np.ndarray, dv0: float, nyquist: float):
        """Column centres and widths [cycles m-1] for rows with |ku| >= k_min.

        Central cell [-b, b], b = max(du/2, 0.05 k_min); then cells of width 0.095 max(k_min, edge) up to
        ``split`` (so width/|kappa| <= 0.1 in every cell; log-spaced for edge > k_min); uniform cells beyond.
        """
        b = min(max(0.5 * self.du, 0.5 * _CELL_RATIO_EXACT * k_min), split)
        edges = [b]
        while edges[-1] < split * (1.0 - 1e-12):
            edges.append(min(split, edges[-1] + _COLUMN_WIDTH_RATIO * max(k_min, edges[-1])))
        edges = np.asarray(edges)
        k_in, w_in = 0.5 * (edges[1:] + edges[:-1]), np.diff(edges)
        kv = np.concatenate((k_in, uniform))
        wv = np.concatenate((w_in, np.full(uniform.size, dv0)))
        keep = ~np.isclose(kv, nyquist) if uniform.size else np.ones(kv.size, bool)  # Nyquist column once
        return (np.concatenate((-kv[::-1], [0.0], kv[keep])),
                np.concatenate((wv[::-1], [2.0 * b], wv[keep])))

    def blocks(self):
        """Yield ``(rows, kv, power)``: row indices, column centres [cycles m-1] and cell powers [rad2].

        ``power`` has shape (rows.size, kv.size); the origin cell is 0. Blocks come in a fixed order (the
        order of the random draws).
        """
        for rows, kv, dv in self.groups:
            for start in range(0, rows.size, _ROW_CHUNK):
                r = rows[start:start + _ROW_CHUNK]
                ku = self.ku[r][:, None]
                origin = (ku == 0) & (kv[None, :] == 0)
                power = _cell_power(np.where(origin, self.du, ku), kv[None, :], self.du, dv[None, :],
                                    r0_m=self.r0, kappa0=self.kappa0)
                power[origin] = 0.0
                yield r, kv, power


def _strip(spec: _StripSpectrum, v_m: np.ndarray, dx: float, rng: np.random.Generator) -> np.ndarray:
    """Real strip phase [rad], shape (n_u, v_m.size): rows along the wind, pixel i at u = (i - n_u/2) dx."""
    h = np.zeros((spec.n_u, v_m.size), dtype=complex)  # along-wind spectrum (FFT order) on the v columns
    for rows, kv, power in spec.blocks():
        ev = np.exp(2j * np.pi * np.outer(kv, v_m))
        h[rows] = (_complex_normal(rng, power.shape) * np.sqrt(power)) @ ev
    strip = sp_fft.ifft(h, axis=0, overwrite_x=True, workers=1).real * spec.n_u
    coeff = _complex_normal(rng, spec.sub_power.shape) * np.sqrt(spec.sub_power)
    u_m = (np.arange(spec.n_u) - spec.n_u / 2) * dx
    strip += _plane_waves(coeff, spec.sub_ku, spec.sub_kv, u_m, v_m)
    return strip


def _pupil_projector(n_px: int, obscuration_ratio: float, n_fit: int, azimuth_deg: float):
    """Least-squares projector of Noll modes 1..n_fit on the pupil pixels of a P x P window.

    Window pixel (a, b) sits at (u, v) = ((a + 1/2 - P/2), (b + 1/2 - P/2)) dx in the wind frame; its sky
    position is (East, North) = u w + v p with w = (sin az, cos az), p = (cos az, -sin az).

    Returns
    -------
    pixels : numpy.ndarray
        Flat indices a P + b of the pupil pixels.
    projector : numpy.ndarray
        Shape (n_fit, n_pixels): coefficients = projector @ values.
    """
    c = (np.arange(n_px) + 0.5 - n_px / 2) / (n_px / 2)  # units of the pupil radius
    u, v = np.meshgrid(c, c, indexing="ij")
    rho = np.hypot(u, v)
    inside = (rho <= 1.0) & (rho >= obscuration_ratio)
    az = np.deg2rad(azimuth_deg)
    east = u * np.sin(az) + v * np.cos(az)
    north = u * np.cos(az) - v * np.sin(az)
    basis = zernike_basis(n_fit, east[inside], north[inside])
    return np.flatnonzero(inside.ravel()), np.linalg.pinv(basis)


def _shift_series(strip: np.ndarray, pixels: np.ndarray, projector: np.ndarray, n_nodes: int) -> np.ndarray:
    """Projections of the P x P windows starting at rows 0..n_nodes-1, shape (n_fit, n_nodes)."""
    n_v = strip.shape[1]
    strip = np.ascontiguousarray(strip)
    windows = np.lib.stride_tricks.as_strided(strip, shape=(n_nodes, n_v * n_v),
                                              strides=(strip.strides[0], strip.strides[1]), writeable=False)
    out = np.empty((projector.shape[0], n_nodes))
    for start in range(0, n_nodes, _WINDOW_CHUNK):
        stop = min(start + _WINDOW_CHUNK, n_nodes)
        out[:, start:stop] = projector @ windows[start:stop][:, pixels].T
    return out


def noll_variance(j: int) -> float:
    """Kolmogorov variance <a_j^2> [rad^2] of Noll mode j per (D/r0)^(5/3).

    Noll 1976 diagonal, closed form with the Weber-Schafheitlin integral (docs/physics.md §1.4): 0.4489 (Z2, Z3),
    0.02322 (Z4-Z6), 0.00619 (Z7-Z10), ...

    Parameters
    ----------
    j : int
        Noll index, >= 2 (piston has infinite Kolmogorov variance).

    Returns
    -------
    float
        <a_j^2> / (D/r0)^(5/3) [rad2], a_j the unit-rms Zernike coefficient of the phase.
    """
    from scipy.special import gamma

    n, _ = noll_to_nm(int(j))
    if n < 1:
        raise ValueError(f"j = {j}: piston (j = 1) has infinite Kolmogorov variance; expected j >= 2")
    weber = gamma(14 / 3) * gamma(n - 5 / 6) / (2 ** (14 / 3) * gamma(17 / 6) ** 2 * gamma(n + 23 / 6))
    return float((n + 1) * 8 * np.pi * VON_KARMAN_CONSTANT * np.pi ** (5 / 3) * weber)


def _noll_list(noll) -> list[int]:
    message = f"noll must be a non-empty sequence of distinct Noll indices in 1..{MAX_NOLL}, got {noll!r}"
    if isinstance(noll, str | bytes) or not isinstance(noll, Iterable):
        raise ValueError(message)
    modes = list(noll)
    if not modes or len(set(modes)) != len(modes) or any(
            isinstance(j, bool) or not isinstance(j, int | np.integer) or not 1 <= j <= MAX_NOLL for j in modes):
        raise ValueError(message)
    return [int(j) for j in modes]


def zernike_series(turbulence: Turbulence, *, diameter_m: float, obscuration_ratio: float = 0.0,
                   sample_rate_hz: float, n_samples: int, seed: int, pupil_points: int,
                   noll=range(4, MAX_NOLL + 1), screen_width_factor: float = 4.0, subharmonics: bool | int = True,
                   max_strip_points: int = 2**16) -> np.ndarray:
    """Frozen-flow Noll Zernike coefficient time series [m of OPD] of one aperture.

    A von Karman screen (r0 at ``r0_wavelength_m``, outer scale L0) translates across the pupil at
    ``wind_speed_m_s`` toward ``wind_azimuth_deg`` (Taylor frozen flow); its phase is fitted (least squares
    over the pupil pixels, modes 1..max(noll)) with unit-rms Noll Zernikes on the full disc of diameter D,
    and converted to OPD, coefficient [m] = a_j [rad] lambda / (2 pi): achromatic, since r0^(-5/3) scales
    as lambda^(-2). Method, normalisation, interpolation and chaining: module docstring.

    Parameters
    ----------
    turbulence : Turbulence
        r0 at its wavelength, wind speed V (> 0) and direction (toward, from North through East), outer
        scale L0 (``None``: Kolmogorov); :class:`imod.atmosphere.turbulence.Turbulence`. Its ``seed`` is not
        used: the screen of each aperture has its own ``seed``.
    diameter_m : float
        Aperture diameter D [m] (the Zernike normalisation radius is D/2).
    obscuration_ratio : float
        Central obscuration diameter / D, 0 <= eps < 1 (pixels with rho < eps are excluded from the fit;
        the modes are still the unit-disc Zernikes).
    sample_rate_hz : float
        Output sample rate [Hz]; sample k is at t = k / sample_rate_hz.
    n_samples : int
        Number of output samples, >= 1.
    seed : int
        Seed of ``numpy.random.default_rng``; the same arguments and seed give bitwise-identical output.
    pupil_points : int
        Pixels across the pupil P (>= 8); the screen pitch is dx = D / P, the shift step in time dx / V.
    noll : iterable of int
        Noll indices (1..37, distinct) of the output rows, in this order. Default Z4..Z37 (34 modes).
    screen_width_factor : float
        Transverse period of the strip in units of D (>= 2; default 4).
    subharmonics : bool or int
        Subharmonics of the strip's origin cell: ``True`` automatic (:func:`subharmonic_levels` with
        aperture D), ``False``/0 none, or a number of levels.
    max_strip_points : int
        Most pixels of one strip along the wind (>= 8 P); longer runs chain independent strips.

    Returns
    -------
    numpy.ndarray
        Shape (len(noll), n_samples): Zernike coefficients [m of OPD] (rms over the unit disc).
    """
    geo = _SeriesGeometry.build(turbulence, diameter_m=diameter_m, obscuration_ratio=obscuration_ratio,
                                sample_rate_hz=sample_rate_hz, n_samples=n_samples, seed=seed,
                                pupil_points=pupil_points, screen_width_factor=screen_width_factor,
                                subharmonics=subharmonics, max_strip_points=max_strip_points)
    modes = _noll_list(noll)
    values, _ = _series(geo, geo.projector[[j - 1 for j in modes]], keep_strip=False)
    return values


# ----------------------------------------------------------------------------------------------------------
# shared series machinery: the strip, its windows and any linear functional of the window pixels
# ----------------------------------------------------------------------------------------------------------
@dataclass(frozen=True, eq=False)
class _SeriesGeometry:
    """Validated arguments of a frozen-flow series and the pupil fit on the P x P window (wind frame)."""

    D: float
    eps: float
    r0: float
    lam: float
    V: float
    az: float
    kappa0: float
    fs: float
    n_samples: int
    seed: int
    P: int
    width: float
    levels: int | None
    max_points: int
    inside: np.ndarray      # (P, P) bool, pupil pixels of the window
    pixels: np.ndarray      # flat indices of the pupil pixels
    basis: np.ndarray       # (n_pixels, 37) Noll basis on the pupil pixels
    projector: np.ndarray   # (37, n_pixels) least-squares projector

    MARGIN: ClassVar[int] = 3  # extra shift nodes at each end (spline end conditions away from the output)

    @classmethod
    def build(cls, turbulence: Turbulence, *, diameter_m, obscuration_ratio, sample_rate_hz, n_samples, seed,
              pupil_points, screen_width_factor, subharmonics, max_strip_points) -> _SeriesGeometry:
        D = _positive("diameter_m", diameter_m)
        eps = _as_float(obscuration_ratio)
        if not 0.0 <= eps < 1.0:
            raise ValueError(f"obscuration_ratio must be in [0, 1), got {obscuration_ratio!r}")
        r0 = _positive("r0_m", turbulence.r0_m)
        lam = _positive("r0_wavelength_m", turbulence.r0_wavelength_m)
        V = _positive("wind_speed_m_s", turbulence.wind_speed_m_s)
        az = _as_float(turbulence.wind_azimuth_deg)
        if not np.isfinite(az):
            raise ValueError(f"wind_azimuth_deg must be a finite angle [deg], got {turbulence.wind_azimuth_deg!r}")
        kappa0 = _kappa0(turbulence.outer_scale_m)
        fs = _positive("sample_rate_hz", sample_rate_hz)
        n_samples = _integer("n_samples", n_samples, 1)
        seed = _integer("seed", seed, 0)
        P = _integer("pupil_points", pupil_points, 8)
        width = _positive("screen_width_factor", screen_width_factor)
        if width < 2.0:
            raise ValueError(f"screen_width_factor must be >= 2 (transverse period in units of D), got {width!r}")
        levels = _levels_argument(subharmonics)
        max_points = _integer("max_strip_points", max_strip_points, 8 * P)
        inside, pixels, basis = _pupil_fit(P, eps, MAX_NOLL, az)
        return cls(D, eps, r0, lam, V, az, kappa0, fs, n_samples, seed, P, width, levels, max_points, inside,
                   pixels, basis, np.linalg.pinv(basis))

    @property
    def dx(self) -> float:
        return self.D / self.P

    @property
    def n_nodes(self) -> int:
        duration_s = (self.n_samples - 1) / self.fs
        return int(np.ceil(duration_s * self.V / self.dx - 1e-9)) + 2 * self.MARGIN + 1


def _pupil_fit(n_px: int, obscuration_ratio: float, n_fit: int, azimuth_deg: float):
    """Pupil mask of the P x P window, flat pupil-pixel indices and the Noll basis on them (see
    :func:`_pupil_projector` for the geometry)."""
    c = (np.arange(n_px) + 0.5 - n_px / 2) / (n_px / 2)
    u, v = np.meshgrid(c, c, indexing="ij")
    rho = np.hypot(u, v)
    inside = (rho <= 1.0) & (rho >= obscuration_ratio)
    east, north = _wind_to_sky(u, v, azimuth_deg)
    return inside, np.flatnonzero(inside.ravel()), zernike_basis(n_fit, east[inside], north[inside])


def _wind_to_sky(u, v, azimuth_deg: float):
    """(East, North) of wind-frame coordinates (u along the wind, v across): u w + v p (module docstring)."""
    az = np.deg2rad(azimuth_deg)
    return u * np.sin(az) + v * np.cos(az), u * np.cos(az) - v * np.sin(az)


def _segments(geo: _SeriesGeometry) -> list[int]:
    """Shift nodes per chained strip (one strip when the run fits ``max_strip_points``)."""
    P, n_nodes = geo.P, geo.n_nodes
    overlap = 4 * P
    per_strip = geo.max_points - P + 1
    if n_nodes <= per_strip:
        return [n_nodes]
    segments: list[int] = []
    remaining = n_nodes
    while remaining > 0:
        take = min(per_strip, remaining + (overlap if segments else 0))
        take = max(take, overlap + 1)
        segments.append(take)
        remaining -= take - (overlap if len(segments) > 1 else 0)
    return segments


def _series(geo: _SeriesGeometry, rows: np.ndarray, *, keep_strip: bool):
    """Linear functionals ``rows`` (n_rows, n_pixels) of the pupil pixels of the moving window, as time series
    at the output rate (cubic spline of the shift nodes) [rows in rad/pixel-value units x lambda / 2 pi, i.e.
    m of OPD for a projector]. Chaining as in the module docstring. With ``keep_strip`` also the strip rows
    0..n_nodes + P - 2 [rad] (only for a single strip, else ValueError).

    Returns ``(values (n_rows, n_samples), strip or None)``.
    """
    P, dx = geo.P, geo.dx
    n_nodes = geo.n_nodes
    segments = _segments(geo)
    if keep_strip and len(segments) > 1:
        raise ValueError(f"the run needs {n_nodes} shift nodes, more than one strip of max_strip_points = "
                         f"{geo.max_points} holds: the screen residual needs a single strip (raise max_strip_points)")
    n_fit = rows.shape[0]
    v_m = (np.arange(P) + 0.5 - P / 2) * dx
    rng = np.random.default_rng(geo.seed)
    overlap = 4 * P
    nodes = np.empty((n_fit, n_nodes))
    position = 0
    spectra: dict[int, _StripSpectrum] = {}
    kept = None
    for k, seg in enumerate(segments):
        n_u = max(sp_fft.next_fast_len(seg + P - 1), sp_fft.next_fast_len(int(np.ceil(geo.width * P))))
        if n_u not in spectra:
            spectra[n_u] = _StripSpectrum(n_u, P, dx, r0_m=geo.r0, kappa0=geo.kappa0, width_factor=geo.width,
                                          levels=geo.levels, aperture_m=geo.D)
        strip = _strip(spectra[n_u], v_m, dx, rng)
        if keep_strip:
            kept = strip[:seg + P - 1].copy()
        # window rows R = seg-1 .. 0 are shift nodes 0 .. seg-1 (the screen moves toward +u)
        series = _shift_series(strip, geo.pixels, rows, seg)[:, ::-1]
        if k == 0:
            nodes[:, :seg] = series
            position = seg
        else:
            start = position - overlap
            ramp = 0.5 * np.pi * (np.arange(overlap) + 0.5) / overlap
            blend = nodes[:, start:position] * np.cos(ramp) + series[:, :overlap] * np.sin(ramp)
            nodes[:, start:position] = blend
            end = min(n_nodes, start + seg)
            nodes[:, position:end] = series[:, overlap:overlap + end - position]
            position = end
    nodes *= geo.lam / (2.0 * np.pi)  # rad at lambda -> m of OPD

    t_nodes = (np.arange(n_nodes) - geo.MARGIN) * dx / geo.V
    t_out = np.arange(geo.n_samples) / geo.fs
    return CubicSpline(t_nodes, nodes, axis=1)(t_out), kept


def _gradient_rows(geo: _SeriesGeometry) -> np.ndarray:
    """Mean finite-difference slope (East, North) over the pupil pixels, shape (2, n_pixels) [per m].

    x-slope along each window axis = mean over the pairs of adjacent pupil pixels (both inside) of
    (value_{i+1} - value_i) / dx (exact for a plane; the mean gradient of the bilinear interpolant over the
    pair cells), rotated from the wind frame (u, v) to (East, North)."""
    P, inside = geo.P, geo.inside
    idx = np.arange(P * P).reshape(P, P)
    g = np.zeros((2, P * P))
    for axis in (0, 1):
        lo = (slice(None, -1), slice(None)) if axis == 0 else (slice(None), slice(None, -1))
        hi = (slice(1, None), slice(None)) if axis == 0 else (slice(None), slice(1, None))
        pair = inside[lo] & inside[hi]
        w = 1.0 / (np.count_nonzero(pair) * geo.dx)
        np.add.at(g[axis], idx[hi][pair], w)
        np.add.at(g[axis], idx[lo][pair], -w)
    g_east, g_north = _wind_to_sky(g[0], g[1], geo.az)  # d/dE = sin az d/du + cos az d/dv, etc.
    return np.stack([g_east, g_north])[:, geo.pixels]


def centroid_tilt_matrix(noll, obscuration_ratio: float = 0.0, n_theta: int = 512) -> np.ndarray:
    """Mean wavefront gradient (G-tilt) of each Noll mode over the (annular) pupil, shape (2, n_modes).

    For OPD sum_j a_j Z_j(x/R, y/R) the mean slope over the pupil r in [eps R, R] is
    (G @ a) / R [m/m = rad on sky], G[:, j] = (1 / (pi (1 - eps^2))) integral (Z_j(1, t) - eps Z_j(eps, t))
    (cos t, sin t) dt (divergence theorem: the area integral of grad Z is the boundary integral of Z n),
    evaluated by the trapezoid rule on ``n_theta`` angles (exact for the trigonometric polynomials of degree
    < n_theta of Z1..Z37). This is what a quad cell or an imager senses (the image centroid; Tyler 1994,
    JOSA A 11, 358); the Z-tilt is a_2, a_3 alone. Unobscured: G = 2 for Z2/Z3, sqrt(8) for coma Z7/Z8
    on its own axis [derived: mean of d/dx sqrt(8)(3 r^2 - 2) x = sqrt(8)(9/4 + 3/4 - 2)], 0 for even-m modes.

    Parameters
    ----------
    noll : sequence of int
        Noll indices (1..37).
    obscuration_ratio : float
        Central obscuration diameter / D, 0 <= eps < 1.
    n_theta : int
        Quadrature angles (>= 64).

    Returns
    -------
    numpy.ndarray
        Shape (2, len(noll)): rows x (East), y (North); mean slope = G @ a / R with a [m rms].
    """
    modes = _noll_list(noll)
    eps = _as_float(obscuration_ratio)
    if not 0.0 <= eps < 1.0:
        raise ValueError(f"obscuration_ratio must be in [0, 1), got {obscuration_ratio!r}")
    n_theta = _integer("n_theta", n_theta, 64)
    t = 2.0 * np.pi * np.arange(n_theta) / n_theta
    n = max(modes)
    outer = zernike_basis(n, np.cos(t), np.sin(t))[:, [j - 1 for j in modes]]
    trig = np.stack([np.cos(t), np.sin(t)])
    integral = trig @ outer
    if eps > 0:
        inner = zernike_basis(n, eps * np.cos(t), eps * np.sin(t))[:, [j - 1 for j in modes]]
        integral = integral - eps * (trig @ inner)
    return integral * (2.0 * np.pi / n_theta) / (np.pi * (1.0 - eps**2))


@dataclass(frozen=True, eq=False)
class ScreenResidual:
    """The phase-screen OPD beyond Z1..Z<max_noll> over one aperture, at any time of its series.

    A compact representation: the frozen-flow strip itself (the pixels the pupil crosses during the run,
    (n_nodes + P - 1) x P values, e.g. 0.12 MB per UT arm in float32 for 4.2 s at 11.6 m/s, P = 64) instead
    of a map per sample (16800 x 64^2 x 4 B = 275 MB). The residual map at shift node k is the window
    W_k (rows ``first_row - k`` .. + P - 1) minus its least-squares projection on Z1..Z<max_noll> (fitted with
    Z1..Z37 on the pupil pixels, as :func:`zernike_series`); between nodes (one node per dx / V, ~10 ms for a
    UT) the maps are linearly interpolated in time, across the pupil bilinearly (a map per frame costs
    O(P^2 max_noll) once per node plus O(points) per sample).

    Parameters
    ----------
    strip_opd_m : numpy.ndarray
        Shape (n_rows, P): strip OPD [m], row r at wind-frame u = (r - first_row - P/2 + 1/2) dx relative to the
        pupil window of node 0.
    diameter_m : float
        Aperture D [m]; pixel dx = D / P.
    obscuration_ratio : float
        Central obscuration diameter / D.
    wind_speed_m_s : float
        Screen speed V [m/s].
    wind_azimuth_deg : float
        Direction the wind blows toward, from North through East [deg].
    max_noll : int
        Modes Z1..Z<max_noll> removed (carried by the beam state).
    first_row : int
        Strip row of the first window pixel at shift node 0 (``n_nodes - 1``).
    margin_nodes : int
        Node index of t = 0 (node k at t = (k - margin_nodes) dx / V).
    """

    strip_opd_m: np.ndarray
    diameter_m: float
    obscuration_ratio: float
    wind_speed_m_s: float
    wind_azimuth_deg: float
    max_noll: int
    first_row: int
    margin_nodes: int

    @property
    def pupil_points(self) -> int:
        """P, pixels across the aperture."""
        return int(np.shape(self.strip_opd_m)[1])

    @property
    def pixel_m(self) -> float:
        """Screen pixel dx = D / P [m]."""
        return float(self.diameter_m) / self.pupil_points

    def node_position(self, times_s: np.ndarray) -> np.ndarray:
        """Fractional shift node of each time [s] (node k at t = (k - margin_nodes) dx / V).

        Parameters
        ----------
        times_s : numpy.ndarray
            Times from the start of the series [s].

        Returns
        -------
        numpy.ndarray
            Node positions, the shape of ``times_s``.
        """
        return self.margin_nodes + np.asarray(times_s, dtype=float) * float(self.wind_speed_m_s) / self.pixel_m

    def node_maps(self, nodes) -> np.ndarray:
        """Residual maps on the P x P window of integer shift nodes, shape (n, P, P) [m] (wind frame u, v).

        Parameters
        ----------
        nodes : sequence of int
            Shift nodes (0 <= k <= first_row).

        Returns
        -------
        numpy.ndarray
            Window minus its projection on Z1..Z<max_noll>, also outside the pupil (Zernikes extrapolated).
        """
        P = self.pupil_points
        nodes = np.asarray(nodes, dtype=np.int64)
        if nodes.size and (nodes.min() < 0 or nodes.max() > self.first_row):
            raise ValueError(f"shift nodes {nodes.min()}..{nodes.max()} outside the strip's 0..{self.first_row}")
        inside, pixels, basis = _pupil_fit(P, float(self.obscuration_ratio), MAX_NOLL, float(self.wind_azimuth_deg))
        projector = np.linalg.pinv(basis)[:int(self.max_noll)]
        c = (np.arange(P) + 0.5 - P / 2) / (P / 2)
        u, v = np.meshgrid(c, c, indexing="ij")
        east, north = _wind_to_sky(u.ravel(), v.ravel(), float(self.wind_azimuth_deg))
        full = zernike_basis(int(self.max_noll), east, north)               # (P^2, max_noll)
        strip = np.asarray(self.strip_opd_m, dtype=float)
        windows = np.stack([strip[self.first_row - k:self.first_row - k + P].ravel() for k in nodes])  # (n, P^2)
        coeff = windows[:, pixels] @ projector.T
        return (windows - coeff @ full.T).reshape(len(nodes), P, P)

    def sample(self, times_s: np.ndarray, x_unit: np.ndarray, y_unit: np.ndarray):
        """Residual maps at pupil points for a set of times: the node maps the times need and each time's
        fractional index into them (linear interpolation in time).

        Parameters
        ----------
        times_s : numpy.ndarray
            Shape (n_t,): times [s].
        x_unit, y_unit : numpy.ndarray
            Shape (n_pts,): point positions East, North in units of the pupil radius D/2.

        Returns
        -------
        maps : numpy.ndarray
            Shape (n_maps, n_pts): residual OPD [m] at the points, bilinear across the P x P window.
        position : numpy.ndarray
            Shape (n_t,): fractional index into ``maps`` (residual(t) = (1 - f) maps[k] + f maps[k + 1]).
            Only the nodes next to a time are built (consecutive for a dense time series).
        """
        from scipy import ndimage

        pos = self.node_position(times_s)
        below = np.floor(pos).astype(np.int64)
        nodes = np.unique(np.concatenate([below, below + 1]))
        if nodes[0] < 0 or nodes[-1] > self.first_row:
            raise ValueError(f"times {np.min(times_s):.4g}..{np.max(times_s):.4g} s need shift nodes "
                             f"{nodes[0]}..{nodes[-1]}, outside the strip's 0..{self.first_row}")
        P = self.pupil_points
        az = np.deg2rad(float(self.wind_azimuth_deg))
        x_unit, y_unit = np.asarray(x_unit, dtype=float), np.asarray(y_unit, dtype=float)
        u = x_unit * np.sin(az) + y_unit * np.cos(az)          # inverse of _wind_to_sky (a rotation)
        v = x_unit * np.cos(az) - y_unit * np.sin(az)
        coords = np.stack([u * (P / 2) + P / 2 - 0.5, v * (P / 2) + P / 2 - 0.5])
        maps = self.node_maps(nodes)
        out = np.stack([ndimage.map_coordinates(m, coords, order=1, mode="nearest") for m in maps])
        return out, np.searchsorted(nodes, below) + (pos - below)


class ScreenSeries(NamedTuple):
    """Output of :func:`screen_series` (see there)."""

    zernike_m: np.ndarray
    residual_gradient_rad: np.ndarray
    residual: ScreenResidual


def screen_series(turbulence: Turbulence, *, diameter_m: float, obscuration_ratio: float = 0.0,
                  sample_rate_hz: float, n_samples: int, seed: int, pupil_points: int, max_noll: int = MAX_NOLL,
                  noll=None, screen_width_factor: float = 4.0, subharmonics: bool | int = True,
                  max_strip_points: int = 2**16) -> ScreenSeries:
    """One frozen-flow screen per aperture, everything the integrated model and VINCI take from it.

    The same strip (same seed and draws) as :func:`zernike_series`, hence the same Zernike coefficients, plus

    * the mean slope (East, North) [rad on sky] of the residual beyond Z1..Z<max_noll> over the pupil
      (finite differences between adjacent pupil pixels, :func:`_gradient_rows`, of the window minus its
      projection): the part of the image centroid (G-tilt) the modes do not carry. G-tilt =
      (:func:`centroid_tilt_matrix` @ a) / R + this.
    * the residual itself (:class:`ScreenResidual`) for the fibre overlap.

    Cost: the strip as :func:`zernike_series` (one more pair of rows in the window GEMM); the residual
    holds the strip's (n_nodes + P - 1) x P pixels. One strip only (ValueError when the run exceeds
    ``max_strip_points``: ~700 s for a UT at 11.6 m/s).

    Parameters
    ----------
    turbulence : Turbulence
        As :func:`zernike_series`.
    diameter_m : float
        Aperture diameter D [m].
    obscuration_ratio : float
        Central obscuration diameter / D.
    sample_rate_hz : float
        Output rate [Hz].
    n_samples : int
        Output samples.
    seed : int
        Screen seed.
    pupil_points : int
        Pixels P across the pupil.
    max_noll : int
        Highest mode carried by the beam state; the residual is the screen beyond Z1..Z<max_noll>.
    noll : iterable of int or None
        Rows of ``zernike_m``; default Z2..Z<max_noll>.
    screen_width_factor : float
        As :func:`zernike_series`.
    subharmonics : bool or int
        As :func:`zernike_series`.
    max_strip_points : int
        As :func:`zernike_series`.

    Returns
    -------
    ScreenSeries
        ``zernike_m`` (len(noll), n_samples) [m], ``residual_gradient_rad`` (2, n_samples) [rad],
        ``residual`` (:class:`ScreenResidual`).
    """
    max_noll = _integer("max_noll", max_noll, 1)
    if max_noll > MAX_NOLL:
        raise ValueError(f"max_noll must be <= {MAX_NOLL}, got {max_noll}")
    modes = _noll_list(range(2, max_noll + 1) if noll is None else noll)
    geo = _SeriesGeometry.build(turbulence, diameter_m=diameter_m, obscuration_ratio=obscuration_ratio,
                                sample_rate_hz=sample_rate_hz, n_samples=n_samples, seed=seed,
                                pupil_points=pupil_points, screen_width_factor=screen_width_factor,
                                subharmonics=subharmonics, max_strip_points=max_strip_points)
    grad = _gradient_rows(geo)
    carried = geo.projector[:max_noll]
    grad_res = grad - (grad @ geo.basis[:, :max_noll]) @ carried
    rows = np.vstack([geo.projector[[j - 1 for j in modes]], grad_res])
    values, strip = _series(geo, rows, keep_strip=True)
    residual = ScreenResidual(strip_opd_m=strip * (geo.lam / (2.0 * np.pi)), diameter_m=geo.D,
                              obscuration_ratio=geo.eps, wind_speed_m_s=geo.V, wind_azimuth_deg=geo.az,
                              max_noll=max_noll, first_row=geo.n_nodes - 1, margin_nodes=geo.MARGIN)
    return ScreenSeries(values[:len(modes)], values[len(modes):], residual)


def residual_variance(max_noll: int) -> float:
    """Noll's residual Delta_J [rad2 per (D/r0)^(5/3)]: Kolmogorov phase variance over an unobscured disc
    after removing Z1..Z<max_noll>, the sum of :func:`noll_variance` over the modes j > J (Noll 1976, JOSA 66,
    207; the closed-form diagonal summed over radial orders n <= 10^6, truncation < 1e-8). Delta_3 = 0.1347,
    Delta_21 = 0.0208 (Noll's table: 0.134, 0.0208), Delta_37 = 0.0128 (Noll's asymptote
    0.2944 J^(-sqrt(3)/2): 0.0129). The sum of all modes is 1.0324 with this module's Kolmogorov constant
    0.022896 (Noll's Delta_1 = 1.0299 was computed with a rounded constant).

    Parameters
    ----------
    max_noll : int
        J >= 1.

    Returns
    -------
    float
        Delta_J / (D/r0)^(5/3) [rad2].
    """
    from scipy.special import gammaln

    J = _integer("max_noll", max_noll, 1)
    n_J, _ = noll_to_nm(J)
    n = np.arange(max(n_J, 1), 10**6, dtype=float)
    per_mode = ((n + 1) * 8 * np.pi * VON_KARMAN_CONSTANT * np.pi ** (5 / 3)
                * np.exp(gammaln(14 / 3) + gammaln(n - 5 / 6) - (14 / 3) * np.log(2.0) - 2 * gammaln(17 / 6)
                         - gammaln(n + 23 / 6)))
    first_of_order = n_J * (n_J + 1) // 2 + 1          # Noll index of the first mode of radial order n_J
    left_in_order = (n_J + 1) - (J - first_of_order + 1)   # modes of order n_J beyond J
    counts = n + 1
    if n_J >= 1:                                        # J = 1 (n_J = 0): every order from n = 1 on
        counts[0] = left_in_order
    return float(np.sum(counts * per_mode))
