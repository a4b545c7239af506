"""Transfer-function calibration of VINCI squared coherence factors (docs/methods.md §1.2 step 8, §1.4).

The instrument and atmosphere lower the measured μ² of every star by the same transfer function T² (frame
smearing, coupling, polarisation, residual piston, the estimator's normalisation constant). A calibrator of
known uniform-disk diameter θ gives T² = μ²_cal / V²_model(cal), and the target's calibrated
V² = μ²_target / T².

The model V² of a broadband measurement is not the monochromatic V²(B/λ_0): by Parseval on step 5, μ²
integrates the fringe power over the band, so

    V²_broad = ∫ [s(σ) V(B σ)]² dσ / ∫ s(σ)² dσ,     V_UD(B σ) = 2 J1(π θ B σ) / (π θ B σ)

with s the normalised spectral density of the band (:func:`imod.drs.fourier.band_spectrum`; [unverified] in the
reference, which follows from the estimator's definition; Kervella et al. 2003, A&A 404, 1087 stress that
VINCI measures "using a broadband K filter").

Errors (docs/methods.md §1.4 [unverified]): the statistical part combines the target's and calibrator's
bootstrap errors; the systematic part comes from the calibrator diameter uncertainty (common to every point
calibrated by that star) and is kept separate.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any, ClassVar

import numpy as np
from scipy import special

from imod.config.params import ConfigParams, check
from imod.drs.fourier import Reduction, band_spectrum

#: milliarcseconds to radians
MAS_TO_RAD = np.pi / 180.0 / 3600.0e3


@dataclass(frozen=True)
class Calibrator(ConfigParams):
    """The ``drs.calibrator`` config section: the transfer-function calibrator of a reduction.

    Exactly one of ``case`` and ``file`` is set (the schema's ``oneOf``); the section has no default (absent:
    no calibration), so ``from_config`` needs at least ``uniform_disk_diameter_mas`` and one of them.

    Parameters
    ----------
    case : str or None
        Name of the calibrator case under ``cases`` (its reduced ``drs.nc`` is the calibrator batch).
    file : str or None
        Raw VINCI file of the calibrator, relative to the working directory (reduced with the same parameters).
    uniform_disk_diameter_mas : float
        Calibrator uniform-disk angular diameter [mas] (0: point source).
    uniform_disk_diameter_err_mas : float
        1-sigma uncertainty of the diameter [mas] (systematic error of the calibrated V²).
    """

    SECTION: ClassVar[str] = "drs.calibrator"

    case: str | None
    file: str | None
    uniform_disk_diameter_mas: float
    uniform_disk_diameter_err_mas: float

    @classmethod
    def from_config(cls, slice_: Mapping[str, Any] | None = None, **overrides: Any) -> Calibrator:
        """Build from the ``drs.calibrator`` slice; ``case`` or ``file``, whichever is absent, is None.

        Parameters
        ----------
        slice_ : mapping, optional
            The ``drs.calibrator`` config section.
        **overrides
            Values that replace the slice's.

        Returns
        -------
        Calibrator
            The frozen, validated parameter object.
        """
        return super().from_config({"case": None, "file": None, **dict(slice_ or {})}, **overrides)

    def __post_init__(self) -> None:
        self.check_finite()
        s = self.SECTION
        check((self.case is None) != (self.file is None), s, "case", self.case,
              f"exactly one of case and file (file = {self.file!r})")
        for key in ("uniform_disk_diameter_mas", "uniform_disk_diameter_err_mas"):
            check(getattr(self, key) >= 0, s, key, getattr(self, key), ">= 0")

    def to_config(self) -> dict:
        """The object as a ``drs.calibrator`` slice (``case`` or ``file``, whichever is set, and the diameters)."""
        return {k: v for k, v in super().to_config().items() if v is not None}

    @property
    def name(self) -> str:
        """The calibrator's case name or raw file (as recorded in the reduced dataset)."""
        return str(self.case or self.file)


def uniform_disk_vis2_broadband(diameter_mas: float, baseline_m: float, band_min_m: float, band_max_m: float,
                                band_shape: str) -> float:
    """Broadband squared visibility of a uniform disk seen through the band (dimensionless).

    Parameters
    ----------
    diameter_mas : float
        Uniform-disk angular diameter [mas] (0: point source, V² = 1).
    baseline_m : float
        Projected baseline [m].
    band_min_m, band_max_m : float
        Band edges [m].
    band_shape : {"flat_wavelength", "flat_wavenumber"}
        Spectral density shape (:func:`imod.drs.fourier.band_spectrum`).

    Returns
    -------
    float
        V²_broad = ∫ [s(σ) V(B σ)]² dσ / ∫ s(σ)² dσ.
    """
    sigma, s = band_spectrum(band_min_m, band_max_m, band_shape, 512)
    z = np.pi * diameter_mas * MAS_TO_RAD * baseline_m * sigma
    with np.errstate(invalid="ignore", divide="ignore"):
        v = np.where(z > 0, 2.0 * special.j1(z) / np.where(z > 0, z, 1.0), 1.0)
    return float(np.sum((s * v) ** 2) / np.sum(s ** 2))


def calibrate(mu2_target: float, mu2_target_err: float, mu2_cal: float, mu2_cal_err: float, calibrator: Calibrator,
              reduction: Reduction, *, cal_baseline_m: float) -> dict[str, float]:
    """Calibrated V² of the target from a calibrator batch.

    Parameters
    ----------
    mu2_target, mu2_target_err : float
        Target squared coherence factor and its (bootstrap) error.
    mu2_cal, mu2_cal_err : float
        Calibrator squared coherence factor and its error.
    calibrator : Calibrator
        The calibrator: uniform-disk diameter and its 1-sigma uncertainty [mas].
    reduction : Reduction
        The reduction both batches went through: its band (``band_min_m``, ``band_max_m``, ``band_shape``)
        gives the broadband model V² (:func:`uniform_disk_vis2_broadband`).
    cal_baseline_m : float
        Projected baseline of the calibrator observation [m].

    Returns
    -------
    dict of float
        ``cal_model_vis2`` (broadband model V² of the calibrator), ``transfer_function`` T² and its
        statistical ``transfer_function_err`` and systematic ``transfer_function_sys`` errors, ``vis2``
        (calibrated V²), ``vis2_err_stat``, ``vis2_err_sys`` and ``vis2_err`` (quadrature sum).
    """
    if not mu2_cal > 0:
        raise ValueError(f"calibrate: calibrator mu2 = {mu2_cal!r}; expected > 0 (no accepted calibrator scan?)")
    diam, diam_err = calibrator.uniform_disk_diameter_mas, calibrator.uniform_disk_diameter_err_mas
    band = (reduction.band_min_m, reduction.band_max_m, reduction.band_shape)
    v2m = uniform_disk_vis2_broadband(diam, cal_baseline_m, *band)
    d = max(diam_err, 1e-6)
    v2p = uniform_disk_vis2_broadband(diam + d, cal_baseline_m, *band)
    v2n = uniform_disk_vis2_broadband(max(diam - d, 0.0), cal_baseline_m, *band)
    dv2 = 0.5 * abs(v2p - v2n) if diam_err > 0 else 0.0
    t2 = mu2_cal / v2m
    t2_stat = mu2_cal_err / v2m
    t2_sys = t2 * dv2 / v2m
    vis2 = mu2_target / t2
    stat = float(np.hypot(mu2_target_err / t2, vis2 * t2_stat / t2))
    sys = float(vis2 * t2_sys / t2)
    return {"cal_model_vis2": v2m, "transfer_function": t2, "transfer_function_err": t2_stat,
            "transfer_function_sys": t2_sys, "vis2": vis2, "vis2_err_stat": stat, "vis2_err_sys": sys,
            "vis2_err": float(np.hypot(stat, sys))}
