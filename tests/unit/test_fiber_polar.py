"""Issue 17: the FSU coupling overlap on the polar product quadrature (``coupling_quadrature: polar``).

The rule (:func:`imod.vinci.fiber.polar_pupil_nodes`, 12 x 36 Gauss-Legendre x midpoint nodes on the annulus) is
exact to rounding for the flat annular pupil (Shaklan-Roddier with obscuration) and for a tilted flat pupil (the
1-D Bessel integral), converges spectrally for aberrated beams and is closer to the converged overlap than the
48-pixel grid it replaces as the default, with a bounded difference from that grid.
"""

from __future__ import annotations

import numpy as np
import pytest
from scipy import integrate, special

from imod.control.injection import POLAR_NODES, beam_state_coupling, fsu_pupil_field
from imod.vinci.fiber import (
    coupling_amplitude_nodes,
    coupling_amplitude_series,
    polar_pupil_nodes,
    shaklan_roddier_efficiency,
)

LAMBDA_H = 1.65e-6
D_LAB = 0.018                                   # laboratory pupil [m] (the coupling does not depend on the scale)
R = D_LAB / 2
NOLL = list(range(2, 38))


def _flat(obs: float, nodes=POLAR_NODES):
    v, w, a = polar_pupil_nodes(R, obs, *nodes)
    return np.full(len(v), 1.0 / np.sqrt(a.sum()), complex), v, w, a


def _mode(beta: float = 1.1209):
    """(focal length, mode-field radius) giving W = R / beta at LAMBDA_H."""
    return 1.0, beta * LAMBDA_H / (np.pi * R)


@pytest.mark.parametrize("obs", [0.0, 0.1395, 0.3])
def test_polar_nodes_integrate_the_annulus_and_the_flat_pupil_exactly(obs):
    field, v, w, a = _flat(obs)
    assert a.sum() == pytest.approx(np.pi * R * R * (1 - obs**2), rel=1e-14)
    assert np.all(np.hypot(v, w) <= R) and np.all(np.hypot(v, w) >= obs * R)
    for beta in (0.8, 1.1209, 1.6):
        f, w0 = _mode(beta)
        eta = coupling_amplitude_nodes(field, v, w, a, wavelength_m=LAMBDA_H, focal_length_m=f, mode_field_radius_m=w0)
        rho = abs(eta[0]) ** 2
        assert rho == pytest.approx(float(shaklan_roddier_efficiency(beta, obs)), rel=1e-12)
        if obs == 0.0 and beta == 1.1209:
            assert rho == pytest.approx(0.8145, abs=1e-4)                  # Shaklan-Roddier optimum


def test_polar_coupling_versus_tilt_is_the_bessel_integral():
    """A tilt theta multiplies the field by exp(i k theta v): eta = 2 pi E0 int psi(r) J0(k theta r) r dr."""
    obs = 0.1395
    field, v, w, a = _flat(obs)
    f, w0 = _mode()
    wr = LAMBDA_H * f / (np.pi * w0)
    tilts = np.linspace(0.0, 1.5, 7) * LAMBDA_H / D_LAB                  # up to 1.5 lambda / D
    eta = coupling_amplitude_nodes(field, v, w, a, wavelength_m=LAMBDA_H, focal_length_m=f, mode_field_radius_m=w0,
                                   tilt_exit_rad=np.stack([tilts, np.zeros_like(tilts)]))
    e0 = 1.0 / np.sqrt(np.pi * R * R * (1 - obs**2))
    k = 2 * np.pi / LAMBDA_H
    for t, e in zip(tilts, eta, strict=True):
        ref = 2 * np.pi * e0 * np.sqrt(2 / np.pi) / wr * integrate.quad(
            lambda r, t=t: np.exp(-r * r / wr**2) * special.j0(k * t * r) * r, obs * R, R, epsabs=0, epsrel=1e-12)[0]
        assert abs(e) ** 2 == pytest.approx(ref**2, rel=1e-10, abs=1e-13)


def _beams(n_t: int, rms_rad: float, seed: int = 3):
    """Zernike coefficients (36, n_t) [m]: ~``rms_rad`` rad rms at H over Z2-Z37 (equal per mode, as the
    integrated benchmark's closed-loop beams: ~50 nm per mode, 1.1 rad in all), and a pupil shift [m]."""
    rng = np.random.default_rng(seed)
    coef = rng.standard_normal((len(NOLL), n_t)) * rms_rad / np.sqrt(len(NOLL)) * LAMBDA_H / (2 * np.pi)
    return coef, rng.standard_normal((2, n_t)) * 1e-4 * D_LAB


def test_polar_coupling_is_closer_to_the_converged_overlap_than_the_48_pixel_grid():
    """Aberrated beams of 1.1 rad rms: the default 12 x 36 rule within 5e-3 of the converged overlap (the
    40 x 160 rule, itself converged to ~1e-9) where the 48-pixel grid is off by more; the difference from the grid
    (the model before issue 17) is bounded by 2e-2 absolute (the grid's own staircase error, 1 % relative on
    average)."""
    coef, shift = _beams(150, 1.1)
    kw = dict(pupil_diameter_m=D_LAB, obscuration_ratio=0.1395, wavelength_m=LAMBDA_H, shift_m=shift,
              single_precision=False)
    polar = beam_state_coupling(coef, NOLL, quadrature="polar", **kw)
    grid = beam_state_coupling(coef, NOLL, quadrature="grid", grid_points=48, **kw)
    import imod.control.injection as inj

    saved = inj.POLAR_NODES
    try:
        inj.POLAR_NODES = (40, 160)
        conv = beam_state_coupling(coef, NOLL, quadrature="polar", **kw)
        inj.POLAR_NODES = (30, 120)
        conv2 = beam_state_coupling(coef, NOLL, quadrature="polar", **kw)
    finally:
        inj.POLAR_NODES = saved
    assert np.abs(conv2 - conv).max() < 1e-8
    err_polar, err_grid = np.abs(polar - conv).max(), np.abs(grid - conv).max()
    assert err_polar < 5e-3 and err_polar < err_grid
    assert np.mean(np.abs(polar / conv - 1)) < 0.5 * np.mean(np.abs(grid / conv - 1))
    assert np.abs(polar - grid).max() < 2e-2
    assert 0.1 < conv.mean() < 0.5                               # a strongly aberrated beam, as in the benchmark


def test_polar_coupling_float32_and_threads():
    """The float32 evaluation (the FSU's) agrees with float64 to ~1e-6 and is bitwise the same on 1 and 2 threads
    (time chunks computed by the same operations)."""
    coef, shift = _beams(900, 1.1, seed=4)
    kw = dict(pupil_diameter_m=D_LAB, obscuration_ratio=0.1395, wavelength_m=LAMBDA_H, shift_m=shift,
              quadrature="polar")
    r64 = beam_state_coupling(coef, NOLL, single_precision=False, **kw)
    r32 = beam_state_coupling(coef, NOLL, single_precision=True, **kw)
    assert np.abs(r32 - r64).max() < 2e-6
    field, v, w, a = _flat(0.1395)
    f, w0 = _mode()
    from imod.optics.zernike import zernike_basis

    basis = np.moveaxis(zernike_basis(37, v / R, w / R)[..., np.array(NOLL) - 1], -1, 0)
    args = dict(wavelength_m=LAMBDA_H, focal_length_m=f, mode_field_radius_m=w0, phase_opd_m=(basis, coef),
                shift_m=shift, single_precision=True, chunk_elements=40000)
    one = coupling_amplitude_nodes(field, v, w, a, threads=1, **args)
    two = coupling_amplitude_nodes(field, v, w, a, threads=2, **args)
    assert np.array_equal(one, two)


def test_grid_series_is_the_node_overlap_on_the_pixels():
    """coupling_amplitude_series is coupling_amplitude_nodes on the grid's pupil pixels (weight dx^2)."""
    field, x = fsu_pupil_field(D_LAB, 0.1395, 24)
    iv, iw = np.nonzero(field != 0)
    coef, shift = _beams(50, 0.5)
    from imod.vinci.fiber import zernike_pupil_basis

    basis = zernike_pupil_basis(NOLL, x, R)
    f, w0 = _mode()
    args = dict(wavelength_m=LAMBDA_H, focal_length_m=f, mode_field_radius_m=w0, shift_m=shift)
    grid = coupling_amplitude_series(field, x, phase_opd_m=(basis, coef), **args)
    dx = x[1] - x[0]
    nodes = coupling_amplitude_nodes(field[iv, iw], x[iv], x[iw], np.full(len(iv), dx * dx),
                                     phase_opd_m=(basis[:, iv, iw], coef), **args)
    np.testing.assert_allclose(nodes, grid, rtol=1e-13, atol=1e-15)


@pytest.mark.parametrize("shift_rel", [1e-6, 1e-5, 3e-4])
def test_float32_shift_series_is_the_exponential_to_float32_resolution(monkeypatch, shift_rel):
    """A lateral shift with |2 y.delta| / W^2 <= SHIFT_SERIES_MAX takes exp(m) as 1 + m + m^2/2 in the float32
    path (remainder < 2.1e-8); the result agrees with the exp path and with float64 to float32 resolution. The
    largest shift here (3e-4 of the pupil, |m| ~ 2.5e-3) is near the bound; the benchmark's closed-loop shifts are
    ~5e-6 of the laboratory pupil (|m| ~ 1e-4)."""
    import imod.vinci.fiber as fiber

    coef, _ = _beams(600, 1.1, seed=6)
    shift = np.random.default_rng(8).standard_normal((2, 600)) * shift_rel * D_LAB
    kw = dict(pupil_diameter_m=D_LAB, obscuration_ratio=0.1395, wavelength_m=LAMBDA_H, shift_m=shift,
              quadrature="polar")
    series = beam_state_coupling(coef, NOLL, single_precision=True, **kw)
    r64 = beam_state_coupling(coef, NOLL, single_precision=False, **kw)
    monkeypatch.setattr(fiber, "SHIFT_SERIES_MAX", 0.0)
    expo = beam_state_coupling(coef, NOLL, single_precision=True, **kw)
    assert np.abs(series - r64).max() < 2e-6 and np.abs(expo - r64).max() < 2e-6
    assert np.abs(series - expo).max() < 2e-6
    no_shift = beam_state_coupling(coef, NOLL, single_precision=False, **dict(kw, shift_m=None))
    if shift_rel >= 3e-4:
        assert np.abs(r64 - no_shift).max() > 1e-6           # the shift matters at this size


def test_with_a_screen_residual_the_coupling_uses_the_grid_which_resolves_it():
    """The phase-screen residual beyond Z37 (screen step D/32) is finer than the polar nodes: sampled there, the
    mean coupling of a no-AO 8 m beam (r0 = 12.6 cm at 0.5 um, ideal tip/tilt, rho ~ 0.01) errs by ~16 % relative
    to a 160-pixel grid, the 48-pixel grid by ~3 %. So ``quadrature="polar"`` with a residual is the grid rule,
    bit for bit, and that rule is within 5 % of the fine grid (mean relative) while the polar nodes would not be."""
    from imod.atmosphere.phasescreen import screen_series
    from imod.atmosphere.turbulence import Turbulence
    from imod.control.injection import _polar_nodes_basis, beam_state_coupling
    from imod.vinci.fiber import coupling_amplitude_nodes

    d, obs, lam, rate, n = 8.0, 0.1395, 1.65e-6, 1000.0, 120
    noll = list(range(2, 38))
    turb = Turbulence(r0_m=0.126, r0_wavelength_m=0.5e-6, wind_speed_m_s=10.0, wind_azimuth_deg=30.0,
                      outer_scale_m=None, min_series_duration_s=1.0, seed=0)
    res = screen_series(turb, diameter_m=d, obscuration_ratio=obs, sample_rate_hz=rate, n_samples=n, seed=5,
                        pupil_points=32, max_noll=37)
    state = res.zernike_m.copy()
    state[:2] = 0.0
    t = np.arange(n) / rate
    kw = dict(pupil_diameter_m=d, obscuration_ratio=obs, wavelength_m=lam, screen_residual=res.residual, times_s=t)
    polar = beam_state_coupling(state, noll, **kw, quadrature="polar")
    grid = beam_state_coupling(state, noll, **kw, quadrature="grid")
    np.testing.assert_array_equal(polar, grid)
    fine = beam_state_coupling(state, noll, **kw, quadrature="grid", grid_points=160)
    assert np.mean(np.abs(grid / fine - 1)) < 0.05
    # what the polar nodes would give (the residual sampled at the nodes): clearly worse
    r = d / 2
    v, w, area, basis = _polar_nodes_basis(r, obs, (12, 36), tuple(noll))
    from imod.control.injection import _mode_radius
    eta = coupling_amplitude_nodes(np.full(len(v), 1 / np.sqrt(area.sum()), dtype=complex), v, w, area,
                                   wavelength_m=lam, focal_length_m=1.0, mode_field_radius_m=_mode_radius(lam, d),
                                   phase_opd_m=(basis, state), residual_opd_m=res.residual.sample(t, v / r, w / r))
    assert np.mean(np.abs(np.abs(eta) ** 2 / fine - 1)) > 2 * np.mean(np.abs(grid / fine - 1))
