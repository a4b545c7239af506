"""Tests of imod.atmosphere.spectra against analytic turbulence results (docs/physics.md §1)."""

import numpy as np
import pytest
from scipy import special

from imod.atmosphere import spectra as atm
from imod.atmosphere.turbulence import Turbulence

G = special.gamma
LAM = 0.5e-6  # [m] wavelength of r0 in the generic tests
R0 = 0.2  # [m]
V = 10.0  # [m s-1]
OPD = (LAM / (2 * np.pi)) ** 2  # phase rad2 -> OPD m2


_TURBULENCE_KEYS = ("r0_m", "r0_wavelength_m", "wind_speed_m_s", "wind_azimuth_deg", "outer_scale_m")


def with_turbulence(fn, *args, **kw):
    """``fn(*args, turbulence, **rest)`` with the turbulence keys of ``kw`` as a Turbulence (wind azimuth 0 and
    Kolmogorov where unset, the former keyword defaults)."""
    t = {k: kw.pop(k) for k in _TURBULENCE_KEYS if k in kw}
    return fn(*args, Turbulence.from_config({"wind_azimuth_deg": 0.0, "seed": 0, **t}), **kw)


def loglog_slope(f, w):
    return np.polyfit(np.log(f), np.log(w), 1)[0]


# --- spectrum and structure function -------------------------------------------------------------------
def test_von_karman_constant_closed_form():
    closed = (24 / 5 * G(6 / 5)) ** (5 / 6) * G(11 / 6) ** 2 / (2 * np.pi ** (11 / 3))
    assert atm.VON_KARMAN_CONSTANT == pytest.approx(closed, rel=1e-14)
    assert atm.VON_KARMAN_CONSTANT == pytest.approx(0.022896, abs=5e-7)
    assert atm.von_karman_phase_psd(1.0, r0_m=1.0) == pytest.approx(0.022896, abs=5e-7)
    # finite outer scale: Phi(0) = C r0^-5/3 L0^(11/3); kappa >> 1/L0 tends to Kolmogorov
    assert atm.von_karman_phase_psd(0.0, r0_m=0.1, outer_scale_m=20.0) == pytest.approx(
        closed * 0.1 ** (-5 / 3) * 20.0 ** (11 / 3), rel=1e-12)
    vk = atm.von_karman_phase_psd(100.0, r0_m=0.1, outer_scale_m=20.0)
    ratio = vk / atm.von_karman_phase_psd(100.0, r0_m=0.1)
    assert ratio == pytest.approx(1.0, abs=1e-5)


def _structure_function(r, r0, L0=None):
    """D(r) = 4 pi integral Phi(kappa) [1 - J0(2 pi kappa r)] kappa dkappa, trapezoid in ln kappa."""
    kappa = np.geomspace(1e-8 / r, 1e6 / r, 14 * 400 + 1)
    x = 2 * np.pi * kappa * r
    one_minus_j0 = np.where(x < 1e-3, x**2 / 4 - x**4 / 64, 1 - special.j0(x))
    integrand = atm.von_karman_phase_psd(kappa, r0_m=r0, outer_scale_m=L0) * one_minus_j0 * kappa**2
    return 4 * np.pi * np.trapezoid(integrand, np.log(kappa))


@pytest.mark.parametrize("r", [0.02, 0.5, 30.0])
def test_kolmogorov_structure_function_from_psd(r):
    r0 = 0.1
    assert _structure_function(r, r0) == pytest.approx(6.88 * (r / r0) ** (5 / 3), rel=0.01)
    assert atm.KOLMOGOROV_STRUCTURE_CONSTANT == pytest.approx(6.8839, abs=1e-4)


def test_von_karman_structure_function_saturates():
    # D(r >> L0) = 2 C_phi(0), C_phi(0) = (L0/r0)^(5/3) Gamma(11/6)/(2^(5/6) pi^(8/3)) [24/5 Gamma(6/5)]^(5/6)
    #              * Gamma(5/6) 2^(-1/6)  (Assemat et al. 2006, docs/physics.md §1.1)
    r0, L0 = 0.1, 10.0
    c0 = (L0 / r0) ** (5 / 3) * G(11 / 6) / (2 ** (5 / 6) * np.pi ** (8 / 3)) \
        * (24 / 5 * G(6 / 5)) ** (5 / 6) * G(5 / 6) * 2 ** (-1 / 6)
    # = integral of Phi over the plane = (6 pi / 5) C (L0/r0)^(5/3) = 0.0863 (L0/r0)^(5/3) (docs/physics.md §1.1);
    # some tabulations quote 0.0858, 0.6 % low (rounding)
    assert c0 == pytest.approx(6 * np.pi / 5 * atm.VON_KARMAN_CONSTANT * (L0 / r0) ** (5 / 3), rel=1e-12)
    assert _structure_function(20 * L0, r0, L0) == pytest.approx(2 * c0, rel=0.01)


# --- single-aperture piston ---------------------------------------------------------------------------------
PISTON = dict(diameter_m=1.0, r0_m=R0, r0_wavelength_m=LAM, wind_speed_m_s=V)


def test_piston_psd_low_frequency_regime():
    D = PISTON["diameter_m"]
    f = np.geomspace(1e-3, 1e-2, 30) * V / D
    w = with_turbulence(atm.piston_psd, f, **PISTON)
    assert loglog_slope(f, w) == pytest.approx(-8 / 3, abs=0.05)
    low = atm.piston_psd_asymptotes(f, **PISTON).low_m2_per_hz
    np.testing.assert_allclose(low, OPD * 0.0771 * R0 ** (-5 / 3) * V ** (5 / 3) * f ** (-8 / 3), rtol=1e-3)
    np.testing.assert_allclose(w / low, 1.0, atol=0.05)


def test_piston_psd_high_frequency_regime():
    # far above the knee; the J1^2 ripple (relative amplitude ~ 1/sqrt(pi D f / V)) averages out over a decade
    D = PISTON["diameter_m"]
    f = np.geomspace(10, 100, 500) * V / D
    w = with_turbulence(atm.piston_psd, f, **PISTON)
    assert loglog_slope(f, w) == pytest.approx(-17 / 3, abs=0.05)
    high = atm.piston_psd_asymptotes(f, **PISTON).high_m2_per_hz
    np.testing.assert_allclose(high, OPD * 0.00207 * R0 ** (-5 / 3) * D**-3 * V ** (14 / 3) * f ** (-17 / 3),
                               rtol=1e-3)
    assert np.mean(w / high) == pytest.approx(1.0, abs=0.05)


def test_piston_psd_knee_near_0p3_v_over_d():
    D = PISTON["diameter_m"]
    assert atm.piston_psd_asymptotes(1.0, **PISTON).knee_frequency_hz == pytest.approx(0.30 * V / D, rel=0.01)
    # knee from coefficients fitted to the numerical PSD in the two asymptotic regimes
    f_lo = np.geomspace(1e-3, 1e-2, 20) * V / D
    f_hi = np.geomspace(10, 100, 500) * V / D
    c_lo = np.exp(np.mean(np.log(with_turbulence(atm.piston_psd, f_lo, **PISTON) * f_lo ** (8 / 3))))
    c_hi = np.mean(with_turbulence(atm.piston_psd, f_hi, **PISTON) * f_hi ** (17 / 3))
    knee = (c_hi / c_lo) ** (1 / 3)
    assert knee == pytest.approx(0.30 * V / D, rel=0.05)
    # the spectrum at the knee lies well below both asymptotes (rounded corner)
    w_knee = with_turbulence(atm.piston_psd, knee, **PISTON)
    assert w_knee < 0.8 * c_lo * knee ** (-8 / 3)


def test_opd_psd_is_wavelength_independent():
    f = np.geomspace(0.01, 100, 40)
    r0_k = float(atm.r0_at_wavelength(R0, LAM, 2.2e-6))
    kw = dict(diameter_m=0.35, wind_speed_m_s=V, outer_scale_m=22.0)
    a = with_turbulence(atm.piston_psd, f, r0_m=R0, r0_wavelength_m=LAM, **kw)
    b = with_turbulence(atm.piston_psd, f, r0_m=r0_k, r0_wavelength_m=2.2e-6, **kw)
    np.testing.assert_allclose(a, b, rtol=1e-10)
    ta = with_turbulence(atm.tilt_psd, f, diameter_m=0.35, r0_m=R0, r0_wavelength_m=LAM, wind_speed_m_s=V)
    tb = with_turbulence(atm.tilt_psd, f, diameter_m=0.35, r0_m=r0_k, r0_wavelength_m=2.2e-6, wind_speed_m_s=V)
    np.testing.assert_allclose(ta, tb, rtol=1e-10)


# --- differential piston ----------------------------------------------------------------------------------
def test_differential_piston_low_frequency_regime():
    # f << 0.2 V/B: (3.04 cos^2 theta + 4.56 sin^2 theta) B^2 r0^-5/3 V^-1/3 f^-2/3 (docs/physics.md §1.2),
    # closed-form coefficients 8 pi^2 C sqrt(pi) Gamma(4/3)/Gamma(11/6) (along the wind) and
    # 8 pi^2 C Gamma(3/2) Gamma(1/3)/Gamma(11/6) (across)
    B, theta = 10.0, np.deg2rad(30.0)
    baseline = B * np.array([np.sin(theta), np.cos(theta)])  # wind toward North: theta from the wind
    c_par = 8 * np.pi**2 * atm.VON_KARMAN_CONSTANT * np.sqrt(np.pi) * G(4 / 3) / G(11 / 6)
    c_perp = 8 * np.pi**2 * atm.VON_KARMAN_CONSTANT * G(3 / 2) * G(1 / 3) / G(11 / 6)
    assert (c_par, c_perp) == (pytest.approx(3.04, abs=0.01), pytest.approx(4.56, abs=0.01))
    f = np.geomspace(1e-5, 1e-3, 30) * V / B
    w = with_turbulence(atm.differential_piston_psd, f, baseline_m=baseline, wind_azimuth_deg=0.0, **PISTON)
    assert loglog_slope(f, w) == pytest.approx(-2 / 3, abs=0.05)
    asym = OPD * (c_par * np.cos(theta) ** 2 + c_perp * np.sin(theta) ** 2) * B**2 * R0 ** (-5 / 3) \
        * V ** (-1 / 3) * f ** (-2 / 3)
    np.testing.assert_allclose(w / asym, 1.0, atol=0.05)


def test_differential_piston_middle_and_tail_are_twice_single():
    D, B = 0.5, 100.0
    kw = dict(diameter_m=D, r0_m=R0, r0_wavelength_m=LAM, wind_speed_m_s=V)
    baseline = B * np.array([np.sin(np.pi / 4), np.cos(np.pi / 4)])  # 45 deg to the wind
    f_mid = np.geomspace(10 * V / B, 0.05 * V / D, 20)  # V/B << f << V/D
    w_mid = with_turbulence(atm.differential_piston_psd, f_mid, baseline_m=baseline, wind_azimuth_deg=0.0, **kw)
    np.testing.assert_allclose(w_mid / (2 * with_turbulence(atm.piston_psd, f_mid, **kw)), 1.0, atol=0.05)
    low = atm.piston_psd_asymptotes(f_mid, **kw).low_m2_per_hz
    np.testing.assert_allclose(w_mid / (2 * low), 1.0, atol=0.05)  # 0.154 r0^-5/3 V^5/3 f^-8/3
    f_tail = np.geomspace(10 * V / D, 100 * V / D, 300)
    w_tail = with_turbulence(atm.differential_piston_psd, f_tail, baseline_m=baseline, wind_azimuth_deg=0.0, **kw)
    np.testing.assert_allclose(w_tail / (2 * with_turbulence(atm.piston_psd, f_tail, **kw)), 1.0, atol=0.05)
    high = atm.piston_psd_asymptotes(f_tail, **kw).high_m2_per_hz
    assert np.mean(w_tail / (2 * high)) == pytest.approx(1.0, abs=0.05)


def _integral_with_tails(f, w, low_exponent, high_exponent):
    """Integral of a PSD sampled on a log grid, plus analytic power-law tails beyond both ends."""
    core = np.trapezoid(w * f, np.log(f))
    low_tail = f[0] * w[0] / (1 + low_exponent)  # w ~ f^low_exponent below f[0]
    high_tail = f[-1] * w[-1] / (-high_exponent - 1)
    return core + low_tail + high_tail


def test_differential_piston_variance_below_point_to_point():
    # Aperture-averaged differential piston for B >> D [derived, docs/physics.md §1.2 notation]:
    #   ratio to (lambda/2pi)^2 6.88 (B/r0)^(5/3)
    #       = 1 - 2 Delta_1/6.88 (D/B)^(5/3) + (25/144) (D/B)^2 + O((D/B)^4)
    # with Delta_1 = 1.0299 (Noll 1976 piston-removed variance) and 25/144 from averaging
    # grad^2 (B^5/3) over two discs. D/B = 0.1 gives 0.99529; neglected terms ~1e-5, quadrature ~1e-4,
    # hence the tolerance 1e-3. For D/B = 0.006 (paper case) the deficit is 6e-5.
    for D, B, az in [(1.0, 10.0, 30.0), (0.35, 56.54, 45.0)]:
        baseline = B * np.array([np.sin(np.deg2rad(70.0)), np.cos(np.deg2rad(70.0))])
        f = np.geomspace(1e-6 * V / B, 100 * V / D, 500)
        w = with_turbulence(atm.differential_piston_psd, f, baseline_m=baseline, diameter_m=D, r0_m=R0,
                            r0_wavelength_m=LAM,
                            wind_speed_m_s=V, wind_azimuth_deg=az)
        variance = _integral_with_tails(f, w, -2 / 3, -17 / 3)
        ratio = variance / atm.differential_piston_variance_m2(baseline, R0, LAM)
        expected = 1 - 2 * 1.0299 / 6.8839 * (D / B) ** (5 / 3) + 25 / 144 * (D / B) ** 2
        assert ratio == pytest.approx(expected, abs=1e-3)
        if D / B > 0.05:  # deficit (4.7e-3) well above the quadrature error: strictly below
            assert ratio < 1.0


# --- cross-spectral matrix ---------------------------------------------------------------------------------
VLTI = np.array([[45.896, -34.990], [96.711, -59.789], [-14.642, -55.812], [106.648, -39.444],
                 [38.063, -12.289], [0.487, -50.607], [114.460, -62.151], [66.716, -95.501]])
# stations G0 I1 A0 J1 G2 C0 J2 G1 (docs/physics.md §4.1)
MATRIX = dict(diameters_m=0.35, r0_m=1.1, r0_wavelength_m=2.2e-6, wind_speed_m_s=11.6, wind_azimuth_deg=30.0)


@pytest.mark.parametrize("outer_scale_m", [None, 22.0])
def test_cross_spectral_matrix_hermitian_psd_8_arms(outer_scale_m):
    f = np.concatenate(([0.0], np.geomspace(1e-3, 2000, 150)))
    W = with_turbulence(atm.piston_cross_spectral_matrix, f, positions_m=VLTI, outer_scale_m=outer_scale_m, **MATRIX)
    assert W.shape == (f.size, 8, 8) and np.iscomplexobj(W)
    np.testing.assert_array_equal(W, np.conj(np.swapaxes(W, 1, 2)))
    assert np.all(W[0] == 0)  # DC carries no power
    lam = np.linalg.eigvalsh(W[1:])
    assert np.all(lam[:, 0] >= -1e-12 * lam[:, -1])
    diag = np.real(np.einsum("kii->ki", W[1:]))
    single = with_turbulence(atm.piston_psd, f[1:], diameter_m=0.35, r0_m=1.1, r0_wavelength_m=2.2e-6,
                             wind_speed_m_s=11.6,
                             outer_scale_m=outer_scale_m)
    np.testing.assert_allclose(diag, np.broadcast_to(single[:, None], diag.shape), rtol=1e-12)


def test_cross_spectral_matrix_identical_positions_and_taylor_phase():
    f = np.geomspace(1e-3, 500, 60)
    d = 7.0  # [m] second aperture 7 m downstream (wind toward azimuth 30 deg)
    w_hat = np.array([np.sin(np.deg2rad(30.0)), np.cos(np.deg2rad(30.0))])
    pos = np.stack([VLTI[0], VLTI[0], VLTI[0] + d * w_hat])
    W = with_turbulence(atm.piston_cross_spectral_matrix, f, positions_m=pos, **MATRIX)
    np.testing.assert_allclose(W[:, 0, 1], W[:, 0, 0], rtol=1e-12)  # coherence 1, zero phase
    # downstream arm 2 lags: W_20 = exp(-2 pi i f d / V) W_00 (module docstring convention)
    np.testing.assert_allclose(W[:, 2, 0], np.exp(-2j * np.pi * f * d / 11.6) * W[:, 0, 0], rtol=1e-10)


def test_kappa_integral_converges():
    # doubling every quadrature density (log nodes, aperture nodes) changes W by < 0.5 %
    f = np.geomspace(1e-3, 2000, 120)
    pos = VLTI[[0, 1, 6]]  # 56 m, 69 m and 18 m baselines, oblique to the wind
    for L0 in (None, 22.0):
        kw = dict(positions_m=pos, outer_scale_m=L0, **MATRIX)
        m1 = with_turbulence(atm._PistonModel, f, **kw)
        m2 = with_turbulence(atm._PistonModel, f, resolution=2.0, **kw)
        W1, W2 = m1.matrix(f), m2.matrix(f)
        d1 = np.real(np.einsum("kii->ki", W1))
        norm = np.sqrt(d1[:, :, None] * d1[:, None, :])
        assert np.max(np.abs(W2 - W1) / norm) < 5e-3
        rho1, rho2 = 1 - m1.one_minus_rho, 1 - m2.one_minus_rho
        significant = np.abs(rho1) > 0.01
        assert np.any(significant)
        assert np.max(np.abs(rho2[significant] / rho1[significant] - 1)) < 5e-3
        dd1 = m1.differential(f, 0, 2)
        dd2 = m2.differential(f, 0, 2)
        assert np.max(np.abs(dd2 / dd1 - 1)) < 5e-3


def test_interpolated_matrix_matches_direct_evaluation():
    # > 600 frequencies: internal log/uniform grid + interpolation; compare with direct evaluation
    f_many = np.fft.rfftfreq(2**14, 1 / 4000.0)
    pos = VLTI[:3]
    W_many = with_turbulence(atm.piston_cross_spectral_matrix, f_many, positions_m=pos, outer_scale_m=22.0, **MATRIX)
    pick = np.unique(np.geomspace(1, f_many.size - 1, 80).astype(int))
    W_direct = with_turbulence(atm.piston_cross_spectral_matrix, f_many[pick], positions_m=pos, outer_scale_m=22.0,
                               **MATRIX)
    d_many = np.real(np.einsum("kii->ki", W_many[pick]))
    d_direct = np.real(np.einsum("kii->ki", W_direct))
    np.testing.assert_allclose(d_many, d_direct, rtol=0.01)
    norm = np.sqrt(d_direct[:, :, None] * d_direct[:, None, :])
    assert np.max(np.abs(W_many[pick] - W_direct) / norm) < 0.01


# --- tilt ----------------------------------------------------------------------------------------------
def test_tilt_variance_constants():
    # per axis: (2 lambda/(pi D))^2 x 0.4489 (D/r0)^(5/3) = 0.182 lambda^2 D^-1/3 r0^-5/3 (Noll 1976)
    assert atm._ZTILT_COEFF == pytest.approx(1.0299 - 0.582, abs=2e-3)
    value = atm.tilt_variance_rad2(0.4, 0.185, 500e-9)
    assert value == pytest.approx(0.182 * (500e-9) ** 2 * 0.4 ** (-1 / 3) * 0.185 ** (-5 / 3), rel=0.005)
    assert np.sqrt(value) == pytest.approx(1.02e-6, rel=0.01)  # docs/physics.md §1.3: 1.02 urad per axis


@pytest.mark.parametrize("axis", ["parallel", "perpendicular"])
def test_tilt_psd_integral_equals_noll_variance(axis):
    # Kolmogorov, 1e-6 V/D .. 100 V/D plus analytic f^-2/3 and f^-17/3 tails (their share is 1-2 %)
    D = 1.0
    f = np.geomspace(1e-6 * V / D, 100 * V / D, 600)
    w = with_turbulence(atm.tilt_psd, f, diameter_m=D, r0_m=R0, r0_wavelength_m=LAM, wind_speed_m_s=V, axis=axis)
    variance = _integral_with_tails(f, w, -2 / 3, -17 / 3)
    assert variance == pytest.approx(atm.tilt_variance_rad2(D, R0, LAM), rel=0.03)


@pytest.mark.parametrize(("axis", "coefficient"), [("parallel", 0.0771), ("perpendicular", 0.115)])
def test_tilt_psd_low_frequency_asymptote(axis, coefficient):
    # W_alpha = c lambda^2 r0^-5/3 V^-1/3 f^-2/3, independent of D (docs/physics.md §1.3 [derived])
    D = 1.0
    f = np.geomspace(1e-5, 1e-4, 10) * V / D
    w = with_turbulence(atm.tilt_psd, f, diameter_m=D, r0_m=R0, r0_wavelength_m=LAM, wind_speed_m_s=V, axis=axis)
    assert loglog_slope(f, w) == pytest.approx(-2 / 3, abs=0.05)
    np.testing.assert_allclose(w / (LAM**2 * R0 ** (-5 / 3) * V ** (-1 / 3) * f ** (-2 / 3)), coefficient,
                               rtol=0.05)
    f_hi = np.geomspace(10, 100, 300) * V / D
    w_hi = with_turbulence(atm.tilt_psd, f_hi, diameter_m=D, r0_m=R0, r0_wavelength_m=LAM, wind_speed_m_s=V, axis=axis)
    assert loglog_slope(f_hi, w_hi) == pytest.approx(-17 / 3, abs=0.05)  # Z-tilt tail


# --- scalar references -------------------------------------------------------------------------------
def test_paper_parameters():
    r0_500 = 0.185
    assert float(atm.r0_at_wavelength(r0_500, 500e-9, 2.2e-6)) == pytest.approx(1.1, rel=0.01)
    assert float(atm.coherence_time_s(0.1847, 11.6)) == pytest.approx(5.0e-3, rel=0.01)
    b = VLTI[0] - VLTI[1]
    assert np.linalg.norm(b) == pytest.approx(56.54, abs=0.01)
    # Kolmogorov two-point OPD rms over G0-I1 (docs/physics.md §1.1): 24.6 um; 0.4175 lambda (B/r0)^(5/6)
    sigma = np.sqrt(atm.differential_piston_variance_m2(b, r0_500, 500e-9))
    assert sigma == pytest.approx(24.6e-6, rel=0.01)
    assert sigma == pytest.approx(0.4175 * 500e-9 * (56.54 / r0_500) ** (5 / 6), rel=1e-3)


# --- the Turbulence object ------------------------------------------------------------------------------------
def test_turbulence_derived_quantities_and_checks():
    from imod.config.params import schema_defaults

    t = Turbulence.from_config({"r0_m": 1.1, "r0_wavelength_m": 2.2e-6, "wind_speed_m_s": 11.6, "seed": 3,
                                "phase_screen": {"max_noll": 11}})
    assert t.wind_azimuth_deg == schema_defaults("atmosphere")["wind_azimuth_deg"] and t.is_kolmogorov
    assert t.r0_at(500e-9) == float(atm.r0_at_wavelength(1.1, 2.2e-6, 500e-9))
    assert t.coherence_time_s() == float(atm.coherence_time_s(1.1, 11.6))
    assert t.coherence_time_s(500e-9) == float(atm.coherence_time_s(t.r0_at(500e-9), 11.6))
    assert t.seeing_fwhm_rad() == pytest.approx(0.98 * 500e-9 / t.r0_at(500e-9), rel=1e-15)
    for key, value in [("r0_m", 0.0), ("wind_speed_m_s", -1.0), ("outer_scale_m", 0.0), ("seed", -1),
                       ("wind_azimuth_deg", np.nan), ("r0_wavelength_m", "2.2e-6")]:
        with pytest.raises(ValueError, match=f"atmosphere.{key}"):
            Turbulence.from_config({"r0_m": 1.1, "r0_wavelength_m": 2.2e-6, "wind_speed_m_s": 11.6, "seed": 3,
                                    key: value})
