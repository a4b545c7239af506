"""Single-mode fibre injection of the fringe sensor (FINITO, H band): each arm's coupling per sensor sample.

FINITO is a single-mode fibre sensor (Gai et al. 2003, Mem. SAIt 74, 472: the beams are injected into fibres
before the combination); its flux per sample is the arm's fibre coupling efficiency ``eta_i(t)`` at its own band
times the photon rate. The coupling is the overlap of the arm's wavefront with the fibre mode, computed with the
public functions of :mod:`imod.vinci.fiber` (paper eqs. 3-4; Shaklan & Roddier 1988):

- :func:`tilt_coupling`, for arms whose only aberration is a tilt (siderostat / piston cases): the exact tilt
  table :func:`imod.vinci.fiber.coupling_map` interpolated with :func:`imod.vinci.fiber.interpolate_map`;
- :func:`beam_state_coupling`, for arms with a Zernike series and a lateral pupil shift (the integrated model's
  closed-loop beam state): :func:`imod.vinci.fiber.coupling_amplitude_series`, with the phase-screen residual
  beyond the carried modes (:class:`imod.atmosphere.phasescreen.ScreenResidual`) where the case has one.

Model [assumptions, stated]: the FSU pupil is a uniform annulus (no spider), scalar (natural light into a
polarisation-maintaining fibre, the two polarisations couple alike), monochromatic at the band centre; the mode
radius is the Shaklan-Roddier optimum of the unobscured pupil at the band centre (``W = R / 1.1209``, so an
unaberrated unobscured pupil couples 0.8145); coupling is evaluated at the sensor-sample mean of the aberrations
(the sensor integrates over 1 ms, the aberrations of a tip/tilt-corrected beam change on >= 10 ms scales).
"""

from __future__ import annotations

import functools
from collections.abc import Sequence

import numpy as np

from imod.vinci.fiber import (
    coupling_amplitude_series,
    coupling_map,
    interpolate_map,
    optimal_mode_field_radius,
    zernike_pupil_basis,
)

__all__ = ["POLAR_NODES", "beam_state_coupling", "fsu_pupil_field", "period_mean", "tilt_coupling"]

_FOCAL_M = 1.0  # nominal injection focal length [m]: only W = lambda f / (pi omega0) matters, set by the optimum
#: (radial, azimuthal) nodes of the ``polar`` quadrature of :func:`beam_state_coupling` (Gauss-Legendre x midpoint):
#: chosen on the integrated benchmark's closed-loop beams (~1.1 rad rms at H over Z2-Z37), max |d rho| 1.5e-3 from
#: the converged integral (40 x 160 nodes), mean relative 8e-4; the 48-pixel grid: 6.2e-3, 8.6e-3 (docs/physics.md §5)
POLAR_NODES = (12, 36)


def fsu_pupil_field(pupil_diameter_m: float, obscuration_ratio: float, grid_points: int
                    ) -> tuple[np.ndarray, np.ndarray]:
    """Unit-power uniform annular pupil field on a square grid (the FSU's view of the beam).

    Pixels whose centre lies in ``eps R <= r <= R`` (``R = pupil_diameter_m / 2``, ``eps = obscuration_ratio``)
    carry the same real amplitude, normalised to ``sum |E|^2 dx^2 = 1``.

    Parameters
    ----------
    pupil_diameter_m : float
        Pupil diameter [m] (on sky or in the laboratory; the coupling does not depend on the scale).
    obscuration_ratio : float
        Central obscuration diameter / pupil diameter [-], in [0, 1).
    grid_points : int
        Pixels across the pupil (the grid spans exactly one diameter), >= 16.

    Returns
    -------
    field : numpy.ndarray, shape (grid_points, grid_points)
        Field [m^-1], real (complex dtype).
    x_m : numpy.ndarray, shape (grid_points,)
        Pixel-centre coordinates [m].
    """
    if not (np.isfinite(pupil_diameter_m) and pupil_diameter_m > 0):
        raise ValueError(f"pupil_diameter_m = {pupil_diameter_m!r}: expected a positive diameter [m]")
    if not 0.0 <= obscuration_ratio < 1.0:
        raise ValueError(f"obscuration_ratio = {obscuration_ratio!r}: expected a value in [0, 1)")
    n = int(grid_points)
    if n < 16:
        raise ValueError(f"grid_points = {grid_points!r}: expected an integer >= 16")
    radius = 0.5 * pupil_diameter_m
    dx = pupil_diameter_m / n
    x = (np.arange(n) + 0.5 - 0.5 * n) * dx
    r = np.hypot(x[:, None], x[None, :])
    inside = (r <= radius) & (r >= obscuration_ratio * radius)
    field = inside.astype(complex)
    field /= np.sqrt(np.sum(inside) * dx * dx)
    return field, x


def period_mean(a: np.ndarray, m: int) -> np.ndarray:
    """Mean over consecutive groups of ``m`` samples along the last axis, the last group possibly partial.

    Parameters
    ----------
    a : array_like, shape (..., n_time)
        Series at the simulation rate.
    m : int
        Samples per sensor period, >= 1.

    Returns
    -------
    numpy.ndarray, shape (..., ceil(n_time / m))
        Period means (the last one over the remaining ``n_time - m (n - 1)`` samples).

    Notes
    -----
    The group sums are one BLAS matrix-vector product of the (..., n_block, m) view with ones (one contiguous
    pass over ``a``; numpy's mean over a short last axis is ~4x slower and a sum of the m strided slices reads
    every cache line m times), then divided by m: equal to ``reshape(..., n_block, m).mean(-1)`` to rounding
    (the m terms may be added in another order, a few ulp).
    """
    a = np.asarray(a, dtype=float)
    n_time = a.shape[-1]
    n_block = -(-n_time // m)
    pad = n_block * m - n_time
    if pad:
        a = np.concatenate([a, np.repeat(a[..., -1:], pad, axis=-1)], axis=-1)
    r = a.reshape(a.shape[:-1] + (n_block, m))
    if m == 1:
        return r[..., 0].copy()
    s = np.matmul(r, np.ones(m))
    s /= m
    return s


def _mode_radius(wavelength_m: float, pupil_diameter_m: float) -> float:
    """Fibre mode-field radius [m] for the nominal focal length: the unobscured-pupil optimum."""
    return optimal_mode_field_radius(wavelength_m, _FOCAL_M, 0.5 * pupil_diameter_m)


def tilt_coupling(tilt_rad: np.ndarray, *, diameter_m: float, obscuration_ratio: float, wavelength_m: float,
                  grid_points: int = 48) -> np.ndarray:
    """Fibre coupling efficiency of a tilted, otherwise flat beam, per sample (siderostat / piston cases).

    ``eta(t) = |eta_amp(theta(t))|^2`` with the exact tilt table :func:`imod.vinci.fiber.coupling_map` of the
    annular pupil (65 x 65 tilts spanning 1.05 max |theta|) and its cubic interpolation
    :func:`imod.vinci.fiber.interpolate_map`; the pupil is taken on sky (diameter D, tilt on sky), which gives the
    same coupling as the laboratory pupil with the magnified tilt.

    Parameters
    ----------
    tilt_rad : array_like, shape (2, n_t)
        Wavefront tilt on sky (x, y) [rad], e.g. the sensor-sample means of ``disturbances.nc`` ``tilt``.
    diameter_m : float
        Aperture diameter D [m].
    obscuration_ratio : float
        Central obscuration ratio [-].
    wavelength_m : float
        Sensor band centre [m].
    grid_points : int
        Pixels across the pupil.

    Returns
    -------
    numpy.ndarray, shape (n_t,)
        Coupling efficiency [-], in [0, 0.8145] (0.8145 = flat unobscured pupil).
    """
    tilt = np.asarray(tilt_rad, dtype=float)
    if tilt.ndim != 2 or tilt.shape[0] != 2:
        raise ValueError(f"tilt_rad has shape {tilt.shape}; expected (2, n_t)")
    field, x = fsu_pupil_field(diameter_m, obscuration_ratio, grid_points)
    tmax = 1.05 * float(np.max(np.abs(tilt))) + 1e-12 if tilt.size else 1e-12
    grid = np.linspace(-tmax, tmax, 65)
    table = coupling_map(field, x, grid, wavelength_m=wavelength_m, focal_length_m=_FOCAL_M,
                         mode_field_radius_m=_mode_radius(wavelength_m, diameter_m))
    return np.abs(interpolate_map(table, grid, tilt[0], tilt[1])) ** 2


def beam_state_coupling(zernike_opd_m: np.ndarray, noll: Sequence[int], *, pupil_diameter_m: float,
                        obscuration_ratio: float, wavelength_m: float, shift_m: np.ndarray | None = None,
                        grid_points: int = 48, screen_residual=None, times_s: np.ndarray | None = None,
                        single_precision: bool = True, quadrature: str = "grid",
                        threads: int | None = None) -> np.ndarray:
    """Fibre coupling efficiency of an aberrated, laterally shifted beam, per sample (integrated cases).

    The exact overlap integral :func:`imod.vinci.fiber.coupling_amplitude_series` of the annular pupil with the
    OPD ``sum_j a_j(t) Z_j`` (:func:`imod.vinci.fiber.zernike_pupil_basis`, normalised on the pupil radius) and
    the lateral shift ``shift_m`` of the pupil relative to the fibre mode, plus (optionally) the phase-screen OPD
    beyond the carried modes, ``screen_residual``, sampled on this pupil grid at ``times_s`` and linearly
    interpolated in time between its shift nodes (:meth:`imod.atmosphere.phasescreen.ScreenResidual.sample`, as
    VINCI does in :mod:`imod.vinci.synthesis`): the same screen in metres of OPD, so its phase scales to the
    sensor band as 2 pi / wavelength_m. Grid axis v (first) is East, w North, in units of the pupil radius.

    Parameters
    ----------
    zernike_opd_m : array_like, shape (n_modes, n_t)
        Noll Zernike coefficients [m of OPD, rms over the disc] (Z2/Z3 carry the tilt), e.g. the sensor-sample
        means of the closed-loop beam state.
    noll : sequence of int
        Noll index of each row (2..37).
    pupil_diameter_m : float
        Diameter of the pupil on which the coefficients and ``shift_m`` are given [m] (the laboratory exit pupil
        for the beam state).
    obscuration_ratio : float
        Central obscuration ratio [-].
    wavelength_m : float
        Sensor band centre [m].
    shift_m : array_like, shape (2, n_t), optional
        Lateral pupil shift (dv, dw) [m] in the same pupil plane.
    grid_points : int
        Pixels across the pupil (``quadrature="grid"``).
    screen_residual : ScreenResidual, optional
        The arm's phase-screen residual beyond Z1..Z<max_noll> (:class:`imod.atmosphere.phasescreen.
        ScreenResidual`, e.g. :func:`imod.pipeline.disturbances.screen_residuals`); None: Zernikes only.
    times_s : array_like, shape (n_t,), optional
        Time of each sample from the start of the screen's series [s] (required with ``screen_residual``).
    single_precision : bool
        Exponentials and pixel sum in float32 (:func:`imod.vinci.fiber.coupling_amplitude_series`; ~10x faster,
        |eta|^2 within ~1e-6 relative of float64, ``tests/unit/test_control_injection_residual.py``).
    quadrature : {"grid", "polar"}
        The overlap integral's rule: ``grid``, the ``grid_points``-pixel square grid (:func:`fsu_pupil_field`);
        ``polar``, the :data:`POLAR_NODES` product Gauss rule on the annulus
        (:func:`imod.vinci.fiber.polar_pupil_nodes`: 432 nodes, within 1.5e-3 of the converged coupling on the
        integrated benchmark's closed-loop beams where the 48-pixel grid is within 6e-3; docs/physics.md §5) for a
        beam of Zernikes only. With a ``screen_residual`` the grid is used whatever ``quadrature`` says: the
        residual's structure (screen step D/32-D/64) is finer than the polar nodes, which then err by ~16 % mean
        relative against a 160-pixel grid where the 48-pixel grid errs by ~3 % (tests/unit/test_fiber_polar.py).
    threads : int, optional
        Worker threads of the overlap (:func:`imod.vinci.fiber.coupling_amplitude_series`; the result does not
        depend on it).

    Returns
    -------
    numpy.ndarray, shape (n_t,)
        Coupling efficiency [-].
    """
    coef = np.asarray(zernike_opd_m, dtype=float)
    noll = [int(j) for j in noll]
    if coef.ndim != 2 or coef.shape[0] != len(noll):
        raise ValueError(f"zernike_opd_m has shape {coef.shape}; expected ({len(noll)}, n_t) matching noll")
    if quadrature == "polar" and screen_residual is None:
        return _polar_coupling(coef, noll, pupil_diameter_m=pupil_diameter_m, obscuration_ratio=obscuration_ratio,
                               wavelength_m=wavelength_m, shift_m=shift_m, single_precision=single_precision,
                               threads=threads)
    if quadrature not in ("grid", "polar"):
        raise ValueError(f"quadrature = {quadrature!r}: expected 'grid' or 'polar'")
    field, x = fsu_pupil_field(pupil_diameter_m, obscuration_ratio, grid_points)
    basis = zernike_pupil_basis(noll, x, 0.5 * pupil_diameter_m)
    residual = None
    if screen_residual is not None:
        if times_s is None or np.shape(times_s) != (coef.shape[1],):
            raise ValueError(f"times_s must have shape ({coef.shape[1]},) with screen_residual, "
                             f"got {None if times_s is None else np.shape(times_s)}")
        unit = x / (0.5 * pupil_diameter_m)
        uv, uw = np.meshgrid(unit, unit, indexing="ij")
        maps, position = screen_residual.sample(np.asarray(times_s, dtype=float), uv.ravel(), uw.ravel())
        residual = (maps.reshape(len(maps), len(x), len(x)), position)
    eta = coupling_amplitude_series(field, x, wavelength_m=wavelength_m, focal_length_m=_FOCAL_M,
                                    mode_field_radius_m=_mode_radius(wavelength_m, pupil_diameter_m),
                                    phase_opd_m=(basis, coef),
                                    shift_m=None if shift_m is None else np.asarray(shift_m, dtype=float),
                                    residual_opd_m=residual, single_precision=single_precision, threads=threads)
    return np.abs(eta) ** 2


@functools.lru_cache(maxsize=16)
def _polar_nodes_basis(radius_m: float, obscuration_ratio: float, nodes: tuple, noll: tuple) -> tuple:
    """Polar nodes (v, w, area) [m, m, m^2] and the Noll Zernikes at them (n_modes, N), read-only, cached (the
    arms of a case share them)."""
    from imod.optics.zernike import zernike_basis
    from imod.vinci.fiber import polar_pupil_nodes

    v, w, area = polar_pupil_nodes(radius_m, obscuration_ratio, *nodes)
    basis = np.ascontiguousarray(np.moveaxis(zernike_basis(max(noll), v / radius_m, w / radius_m)
                                             [..., np.asarray(noll) - 1], -1, 0))
    for a in (v, w, area, basis):
        a.flags.writeable = False
    return v, w, area, basis


def _polar_coupling(coef: np.ndarray, noll: list[int], *, pupil_diameter_m: float, obscuration_ratio: float,
                    wavelength_m: float, shift_m, single_precision: bool, threads: int | None) -> np.ndarray:
    """:func:`beam_state_coupling` with ``quadrature="polar"`` and no screen residual: the same overlap on the
    :data:`POLAR_NODES` nodes (unit-power uniform field 1/sqrt(annulus area), Zernikes sampled at the nodes)."""
    from imod.vinci.fiber import coupling_amplitude_nodes

    radius = 0.5 * pupil_diameter_m
    v, w, area, basis = _polar_nodes_basis(float(radius), float(obscuration_ratio), tuple(POLAR_NODES), tuple(noll))
    field = np.full(len(v), 1.0 / np.sqrt(area.sum()), dtype=complex)
    eta = coupling_amplitude_nodes(field, v, w, area, wavelength_m=wavelength_m, focal_length_m=_FOCAL_M,
                                   mode_field_radius_m=_mode_radius(wavelength_m, pupil_diameter_m),
                                   phase_opd_m=(basis, coef),
                                   shift_m=None if shift_m is None else np.asarray(shift_m, dtype=float),
                                   single_precision=single_precision, threads=threads)
    return np.abs(eta) ** 2
