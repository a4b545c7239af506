"""The turbulence of a case (config section ``atmosphere``) and its scalar laws: r0 scaling, coherence time, seeing.

:class:`Turbulence` is the typed form of the ``atmosphere`` section: one frozen-flow von Karman layer (Fried
parameter ``r0_m`` at ``r0_wavelength_m``, wind speed and direction, outer scale) plus the length of the synthetic
series and the random seed of the realisation. The spectral models (:mod:`imod.atmosphere.spectra`), the
disturbance series (:mod:`imod.atmosphere.disturbances`) and the moving phase screens
(:mod:`imod.atmosphere.phasescreen`) take it whole ("pass the system").

The scalar laws stay plain functions of numbers (they also apply to arrays of r0 and to values that are not a
configured turbulence, e.g. r0 at 500 nm for a FITS header): :func:`r0_at_wavelength` (r0 proportional to
lambda^(6/5)), :func:`coherence_time_s` (tau0 = 0.314 r0 / V, Roddier 1981) and :func:`seeing_fwhm_rad`
(0.98 lambda / r0). Sources: Roddier 1981, Prog. Optics 19, 281 (r0 scaling, tau0, seeing FWHM); Fried 1966,
JOSA 56, 1372 (r0).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, ClassVar

import numpy as np

from imod.config.params import ConfigParams, check

__all__ = ["Turbulence", "r0_at_wavelength", "coherence_time_s", "seeing_fwhm_rad"]

#: Roddier 1981 coherence time constant, tau0 = 0.314 r0 / V (docs/physics.md §1.1 [unverified]).
_COHERENCE_TIME_COEFF = 0.314
#: Kolmogorov long-exposure seeing FWHM = 0.98 lambda / r0 (docs/physics.md §1.1).
_SEEING_COEFF = 0.98


def r0_at_wavelength(r0_m, from_wavelength_m, to_wavelength_m):
    """Fried parameter [m] at another wavelength, r0 proportional to lambda^(6/5) (docs/physics.md §1.1).

    Parameters
    ----------
    r0_m : float or array_like
        Fried parameter [m] at ``from_wavelength_m``.
    from_wavelength_m : float
        Wavelength [m] at which ``r0_m`` is given.
    to_wavelength_m : float
        Wavelength [m] at which r0 is wanted.

    Returns
    -------
    numpy.ndarray
        r0 [m] at ``to_wavelength_m``, shape of ``r0_m`` (0-d for a scalar).
    """
    return np.asarray(r0_m, dtype=float) * (to_wavelength_m / from_wavelength_m) ** (6.0 / 5.0)


def coherence_time_s(r0_m, wind_speed_m_s):
    """Coherence time [s], tau0 = 0.314 r0 / V (Roddier 1981; docs/physics.md §1.1), at the wavelength of r0.

    Parameters
    ----------
    r0_m : float or array_like
        Fried parameter [m].
    wind_speed_m_s : float or array_like
        (Turbulence-weighted) wind speed [m s-1].

    Returns
    -------
    numpy.ndarray
        tau0 [s], broadcast shape of the inputs (0-d for scalars).
    """
    return _COHERENCE_TIME_COEFF * np.asarray(r0_m, dtype=float) / np.asarray(wind_speed_m_s, dtype=float)


def seeing_fwhm_rad(r0_m, wavelength_m):
    """Kolmogorov long-exposure seeing FWHM [rad], 0.98 lambda / r0 (docs/physics.md §1.1).

    Parameters
    ----------
    r0_m : float or array_like
        Fried parameter [m] at ``wavelength_m``.
    wavelength_m : float
        Wavelength [m].

    Returns
    -------
    numpy.ndarray
        FWHM on sky [rad], shape of ``r0_m``.
    """
    return _SEEING_COEFF * wavelength_m / np.asarray(r0_m, dtype=float)


def _is_real(value: Any) -> bool:
    return isinstance(value, int | float | np.integer | np.floating) and not isinstance(value, bool | np.bool_)


@dataclass(frozen=True)
class Turbulence(ConfigParams):
    """Frozen-flow von Karman turbulence of a case (config section ``atmosphere``).

    Build with :meth:`Turbulence.from_config` from the ``atmosphere`` slice (its ``phase_screen`` sub-section
    is carried by :class:`imod.atmosphere.phasescreen.PhaseScreenSettings`). The checks are the physical ones
    (positive r0, wavelength, speed and outer scale, a non-negative integer seed); the schema's upper bounds are
    configuration limits and are checked with the config.

    Parameters
    ----------
    r0_m : float
        Fried parameter [m] at ``r0_wavelength_m``.
    r0_wavelength_m : float
        Wavelength [m] at which ``r0_m`` is given.
    wind_speed_m_s : float
        Turbulence-weighted wind speed V of the Taylor frozen flow [m s-1].
    wind_azimuth_deg : float
        Direction the wind blows toward [deg], from North through East.
    outer_scale_m : float or None
        Von Karman outer scale L0 [m]; ``None`` is Kolmogorov (L0 -> infinity).
    min_series_duration_s : float
        Shortest length of the periodic synthetic series cut into scans [s].
    seed : int
        Seed of the atmospheric realisation (``numpy.random.default_rng``).
    """

    SECTION: ClassVar[str] = "atmosphere"
    IGNORED: ClassVar[frozenset[str]] = frozenset({"phase_screen"})

    r0_m: float
    r0_wavelength_m: float
    wind_speed_m_s: float
    wind_azimuth_deg: float
    outer_scale_m: float | None
    min_series_duration_s: float
    seed: int

    def __post_init__(self) -> None:
        s = self.SECTION
        for key in ("r0_m", "r0_wavelength_m", "wind_speed_m_s", "wind_azimuth_deg", "min_series_duration_s"):
            value = getattr(self, key)
            check(_is_real(value), s, key, value, "a number")
        self.check_finite()
        for key in ("r0_m", "r0_wavelength_m", "wind_speed_m_s", "min_series_duration_s"):
            value = getattr(self, key)
            check(value > 0, s, key, value, "a positive number")
        L0 = self.outer_scale_m
        check(L0 is None or (_is_real(L0) and math.isfinite(L0) and L0 > 0), s, "outer_scale_m", L0,
              "null (Kolmogorov) or a positive number [m]")
        check(isinstance(self.seed, int | np.integer) and not isinstance(self.seed, bool) and self.seed >= 0,
              s, "seed", self.seed, "an integer >= 0")

    @property
    def is_kolmogorov(self) -> bool:
        """True for an infinite outer scale (``outer_scale_m`` null)."""
        return self.outer_scale_m is None

    def r0_at(self, wavelength_m: float) -> float:
        """Fried parameter [m] at ``wavelength_m`` [m] (r0 proportional to lambda^(6/5))."""
        return float(r0_at_wavelength(self.r0_m, self.r0_wavelength_m, wavelength_m))

    def coherence_time_s(self, wavelength_m: float | None = None) -> float:
        """Coherence time tau0 = 0.314 r0 / V [s] at ``wavelength_m`` [m] (default: the wavelength of r0)."""
        r0 = self.r0_m if wavelength_m is None else r0_at_wavelength(self.r0_m, self.r0_wavelength_m,
                                                                      wavelength_m)
        return float(coherence_time_s(r0, self.wind_speed_m_s))

    def seeing_fwhm_rad(self, wavelength_m: float = 5.0e-7) -> float:
        """Kolmogorov seeing FWHM 0.98 lambda / r0(lambda) [rad] at ``wavelength_m`` [m] (default 500 nm)."""
        return float(seeing_fwhm_rad(self.r0_at(wavelength_m), wavelength_m))
