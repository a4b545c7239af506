"""Tests of imod.atmosphere.phasescreen against Noll (1976) and the Taylor-flow tilt spectra (docs/physics.md §1).

References used as truth: Noll's Kolmogorov variances from the closed form (n+1) 8 pi C pi^(5/3) W_n, W_n the
Weber-Schafheitlin integral of x^(-14/3) J_(n+1)^2 (docs/physics.md §1.4); von Karman variances from the radial
integral of Phi (n+1) [2 J_(n+1)(pi D k)/(pi D k)]^2 (scipy quad); tilt PSDs from imod.atmosphere.spectra.tilt_psd
(Conan et al. 1995 integral, docs/physics.md §1.3). Zernike coefficients in the tests are fitted independently of
the module (least squares on Z1..Z37 built with imod.optics.zernike.zernike_basis).
"""

import numpy as np
import pytest
from scipy import integrate, signal, special

from imod.atmosphere import phasescreen as ps
from imod.atmosphere import spectra as atm
from imod.atmosphere.turbulence import Turbulence
from imod.optics.zernike import noll_to_nm, zernike_basis

G = special.gamma
C = atm.VON_KARMAN_CONSTANT


_TURBULENCE_KEYS = ("r0_m", "r0_wavelength_m", "wind_speed_m_s", "wind_azimuth_deg", "outer_scale_m")


def with_turbulence(fn, *args, **kw):
    """``fn(*args, turbulence, **rest)`` with the turbulence keys of ``kw`` as a Turbulence (wind azimuth 0 and
    Kolmogorov where unset, the former defaults of zernike_series; its ``seed`` stays its own)."""
    t = {k: kw.pop(k) for k in _TURBULENCE_KEYS if k in kw}
    return fn(*args, Turbulence.from_config({"wind_azimuth_deg": 0.0, "seed": 0, **t}), **kw)


# the closed form lives in the library (used by the pipeline tier too); checked against Noll's published numbers in
# test_noll_closed_form_reproduces_published_values
noll_variance = ps.noll_variance


def von_karman_variance(n: int, diameter_m: float, outer_scale_m: float | None) -> float:
    """<a_j^2> [rad2] for r0 = 1 m: integral 2 pi k Phi(k) (n+1) [2 J_(n+1)(pi D k)/(pi D k)]^2 dk."""
    k0sq = 0.0 if outer_scale_m is None else outer_scale_m**-2

    def f(k):
        x = np.pi * diameter_m * k
        return 2 * np.pi * k * C * (k * k + k0sq) ** (-11 / 6) * (n + 1) * (2 * special.jv(n + 1, x) / x) ** 2

    edges = np.array([0.0, 0.25, 1.0, 4.0, 16.0, 64.0, 400.0]) / diameter_m
    return sum(integrate.quad(f, a, b, limit=400)[0] for a, b in zip(edges[:-1], edges[1:], strict=True))


def projector(n_px: int, modes) -> np.ndarray:
    """LS projector (len(modes), n_px^2) of Z1..Z37 on an unobscured n_px-pixel pupil (zeros outside)."""
    c = (np.arange(n_px) + 0.5 - n_px / 2) / (n_px / 2)
    x, y = np.meshgrid(c, c, indexing="ij")
    inside = np.hypot(x, y) <= 1
    pinv = np.linalg.pinv(zernike_basis(37, x[inside], y[inside]))
    full = np.zeros((37, n_px * n_px))
    full[:, inside.ravel()] = pinv
    return full[[j - 1 for j in modes]]


def loglog_slope(f, w):
    return np.polyfit(np.log(f), np.log(w), 1)[0]


def test_noll_closed_form_reproduces_published_values():
    # docs/physics.md §1.4: 0.4489, 0.02322, 0.00619, 0.00245, 0.00119 (D/r0)^(5/3); Noll residuals
    # Delta_1 - Delta_3 = 1.0299 - 0.134 = 2 x 0.448
    assert [noll_variance(j) for j in (2, 4, 7, 11, 16)] == pytest.approx(
        [0.4489, 0.02322, 0.00619, 0.00245, 0.00119], rel=2e-3)
    assert 2 * noll_variance(2) == pytest.approx(1.0299 - 0.134, rel=3e-3)  # table rounded to 0.2 %
    assert von_karman_variance(1, 1.0, None) == pytest.approx(noll_variance(2), rel=1e-4)


# ----------------------------------------------------------------------------------------------------------
# square screens
# ----------------------------------------------------------------------------------------------------------
def test_phase_screen_kolmogorov_noll_variances():
    """600 screens 8 D wide, pupils of 16 px every 8 px: <a_j^2> = Noll for j = 2..21 within 10 %."""
    n_px, n, stride, n_screens = 16, 128, 8, 600
    modes = list(range(2, 22))
    proj = projector(n_px, modes)
    rng = np.random.default_rng(2024)
    acc = np.zeros(len(modes))
    for _ in range(n_screens):
        screen = ps.phase_screen(n, 1.0 / n_px, r0_m=1.0, outer_scale_m=None, rng=rng)  # D = 1 m = r0
        windows = np.lib.stride_tricks.sliding_window_view(screen, (n_px, n_px))[::stride, ::stride]
        coeff = proj @ windows.reshape(-1, n_px * n_px).T
        acc += np.mean(coeff**2, axis=1)
    ratio = acc / n_screens / np.array([noll_variance(j) for j in modes])
    print("phase_screen <a_j^2>/Noll, j=2..21:", np.round(ratio, 3))
    assert ratio == pytest.approx(np.ones(len(modes)), abs=0.10)
    # statistical precision here is ~2.6 % for tilt, ~0.5 % above: the mean of Z4..Z21 is tighter
    assert np.mean(ratio[2:]) == pytest.approx(1.0, abs=0.03)


def test_phase_screen_subharmonics_restore_tilt_and_are_reproducible():
    # Without subharmonics a 4 D screen misses most of the Kolmogorov tilt (the kappa^(1/3) convergence):
    # ensemble values from the same random numbers (common random numbers over 300 screens)
    n_px, n = 16, 64
    proj = projector(n_px, [2, 3])
    tilt = {}
    for sub in (True, False):
        rng = np.random.default_rng(7)
        acc = 0.0
        for _ in range(300):
            s = ps.phase_screen(n, 1.0 / n_px, r0_m=1.0, rng=rng, subharmonics=sub)
            w = np.lib.stride_tricks.sliding_window_view(s, (n_px, n_px))[::16, ::16].reshape(-1, n_px**2)
            acc += np.mean((proj @ w.T) ** 2)
        tilt[sub] = acc / 300 / noll_variance(2)
    print("tilt/Noll with, without subharmonics:", tilt)
    assert tilt[True] == pytest.approx(1.0, abs=0.12)
    assert tilt[False] < 0.6
    a = ps.phase_screen(32, 0.1, r0_m=0.2, outer_scale_m=20.0, rng=np.random.default_rng(3))
    b = ps.phase_screen(32, 0.1, r0_m=0.2, outer_scale_m=20.0, rng=3)
    assert a.shape == (32, 32) and np.array_equal(a, b)


# ----------------------------------------------------------------------------------------------------------
# strip discretisation (exact ensemble variances; uses the module's private spectral cells)
# ----------------------------------------------------------------------------------------------------------
def _strip_ensemble_variance(n_u, n_px, diameter_m, outer_scale_m, modes):
    """sum over cells of A |G_j(kappa)|^2 for a window on the strip: the generator's exact <a_j^2> [rad2]."""
    dx = diameter_m / n_px
    kappa0 = 0.0 if outer_scale_m is None else 1.0 / outer_scale_m
    spec = ps._StripSpectrum(n_u, n_px, dx, r0_m=1.0, kappa0=kappa0, width_factor=4.0, levels=None,
                             aperture_m=diameter_m)
    proj = projector(n_px, modes).reshape(len(modes), n_px, n_px)
    u = np.arange(n_px) * dx
    v = (np.arange(n_px) + 0.5 - n_px / 2) * dx
    out = np.zeros(len(modes))
    for rows, kv, power in spec.blocks():
        eu = np.exp(2j * np.pi * np.outer(spec.ku[rows], u))
        ev = np.exp(2j * np.pi * np.outer(kv, v))
        for i in range(len(modes)):
            out[i] += np.sum(power * np.abs(eu @ proj[i] @ ev.T) ** 2)
    eu = np.exp(2j * np.pi * np.outer(spec.sub_ku, u))
    ev = np.exp(2j * np.pi * np.outer(spec.sub_kv, v))
    for i in range(len(modes)):
        out[i] += np.sum(spec.sub_power * np.abs(np.einsum("wa,ab,wb->w", eu, proj[i], ev)) ** 2)
    return out


def test_strip_discretisation_ensemble_variances():
    modes = list(range(2, 22))
    kolmogorov = _strip_ensemble_variance(1024, 16, 1.0, None, modes)  # D = r0 = 1 m
    ratio = kolmogorov / np.array([noll_variance(j) for j in modes])
    print("strip ensemble <a_j^2>/Noll, j=2..21:", np.round(ratio, 4))
    assert ratio == pytest.approx(np.ones(len(modes)), abs=0.02)
    # von Karman, L0 = 25 m on an 8 m aperture: against the exact radial integrals
    modes = list(range(2, 12))
    vk = _strip_ensemble_variance(1024, 16, 8.0, 25.0, modes)
    exact = np.array([von_karman_variance(noll_to_nm(j)[0], 8.0, 25.0) for j in modes])
    print("strip ensemble <a_j^2>/exact von Karman, j=2..11:", np.round(vk / exact, 4))
    assert vk / exact == pytest.approx(np.ones(len(modes)), abs=0.01)


# ----------------------------------------------------------------------------------------------------------
# frozen-flow time series
# ----------------------------------------------------------------------------------------------------------
D, V, LAM, R0 = 1.0, 16.0, 1.0e-6, 0.5  # aperture [m], wind [m s-1], r0 wavelength [m], r0 [m]
OPD2 = (LAM / (2 * np.pi)) ** 2 * (D / R0) ** (5 / 3)  # Noll unit (D/r0)^(5/3) rad2 -> m2 of OPD


def tilt_reference_m2_hz(f, axis):
    """OPD Zernike-tilt PSD [m2 Hz-1] = (D/4)^2 x angle PSD (alpha = 4 c2 / D)."""
    return with_turbulence(atm.tilt_psd, f, diameter_m=D, r0_m=R0, r0_wavelength_m=LAM, wind_speed_m_s=V,
                           axis=axis) * (D / 4) ** 2


@pytest.fixture(scope="module")
def long_run():
    """16000 D of travel (chained strips), P = 8, wind toward East: Z2 along the wind, Z3 across."""
    fs = 64.0
    z = with_turbulence(ps.zernike_series, diameter_m=D, r0_m=R0, r0_wavelength_m=LAM, wind_speed_m_s=V,
                        wind_azimuth_deg=90.0,
                        sample_rate_hz=fs, n_samples=int(16000 * D / V * fs), noll=(2, 3), seed=11,
                        pupil_points=8)
    return fs, z


@pytest.fixture(scope="module")
def fine_run():
    """1024 D of travel, P = 32, output at 400 Hz (nodes at V/dx = 512 Hz, cubic interpolation)."""
    fs = 400.0
    z = with_turbulence(ps.zernike_series, diameter_m=D, r0_m=R0, r0_wavelength_m=LAM, wind_speed_m_s=V,
                        wind_azimuth_deg=90.0,
                        sample_rate_hz=fs, n_samples=int(1024 * D / V * fs), noll=range(2, 12), seed=5,
                        pupil_points=32)
    return fs, z


def test_tilt_psd_low_frequency_asymptote(long_run):
    """0.005-0.05 V/D: slope -2/3 along the wind (+-0.3); both axes match tilt_psd within 15 %."""
    fs, z = long_run
    f, p = signal.welch(z, fs, nperseg=int(1000 * D / V * fs), detrend="linear")
    band = (f >= 0.005 * V / D) & (f <= 0.05 * V / D)
    slope = loglog_slope(f[band], p[0, band])
    par = np.mean(p[0, band] / tilt_reference_m2_hz(f[band], "parallel"))
    perp = np.mean(p[1, band] / tilt_reference_m2_hz(f[band], "perpendicular"))
    print(f"low band: slope along wind {slope:.3f}; PSD / tilt_psd: parallel {par:.3f}, perpendicular {perp:.3f}")
    assert slope == pytest.approx(-2 / 3, abs=0.3)
    assert par == pytest.approx(1.0, abs=0.15)
    assert perp == pytest.approx(1.0, abs=0.15)
    # orientation: across the wind the tilt is stronger at low f (asymptotes 0.115 vs 0.0771, docs/physics.md §1.3;
    # 1.29 x on average in this band), so swapped axes would fail the two checks above and this one
    ref_ratio = np.mean(tilt_reference_m2_hz(f[band], "perpendicular")) / np.mean(
        tilt_reference_m2_hz(f[band], "parallel"))
    assert ref_ratio > 1.2
    assert np.mean(p[1, band]) / np.mean(p[0, band]) == pytest.approx(ref_ratio, rel=0.15)


def test_tilt_psd_high_frequency_asymptote(fine_run):
    """2-6 V/D: slope -17/3 across the wind (+-0.3); 1-4 V/D: both axes match tilt_psd within 15 %."""
    fs, z = fine_run
    f, p = signal.welch(z[:2], fs, nperseg=int(fs), detrend="linear")
    band = (f >= 2 * V / D) & (f <= 6 * V / D)
    slope = loglog_slope(f[band], p[1, band])
    level = (f >= 1 * V / D) & (f <= 4 * V / D)
    par = np.mean(p[0, level] / tilt_reference_m2_hz(f[level], "parallel"))
    perp = np.mean(p[1, level] / tilt_reference_m2_hz(f[level], "perpendicular"))
    print(f"high band: slope across wind {slope:.3f}; PSD / tilt_psd: parallel {par:.3f}, "
          f"perpendicular {perp:.3f}")
    assert slope == pytest.approx(-17 / 3, abs=0.3)
    assert par == pytest.approx(1.0, abs=0.15)
    assert perp == pytest.approx(1.0, abs=0.15)


def test_time_series_variance_matches_noll(fine_run):
    """Mean square of Z4..Z10 over 1024 D of frozen flow = Noll within 15 % (ensemble = time statistics)."""
    _, z = fine_run
    ratio = np.mean(z[2:9] ** 2, axis=1) / (OPD2 * np.array([noll_variance(j) for j in range(4, 11)]))
    print("time series <a_j^2>/Noll, j=4..10:", np.round(ratio, 3))
    assert ratio == pytest.approx(np.ones(7), abs=0.15)


def test_outer_scale_reduces_tilt_more_than_defocus():
    """L0 = 25 m, D = 8 m: <a_j^2> / Noll = exact von Karman ratio (tilt 0.141, defocus 0.673, coma 0.853)."""
    d, r0, lam = 8.0, 0.2, 0.5e-6
    z = with_turbulence(ps.zernike_series, diameter_m=d, r0_m=r0, r0_wavelength_m=lam, wind_speed_m_s=10.0,
                        wind_azimuth_deg=45.0,
                        outer_scale_m=25.0, sample_rate_hz=10.0, n_samples=8000, noll=range(2, 11), seed=3,
                        pupil_points=16)
    noll = (lam / (2 * np.pi)) ** 2 * (d / r0) ** (5 / 3) * np.array([noll_variance(j) for j in range(2, 11)])
    measured = np.mean(z**2, axis=1) / noll
    exact = np.array([von_karman_variance(n, d, 25.0) / von_karman_variance(n, d, None) for n in (1, 2, 3)])
    tilt, defocus, coma = measured[0:2].mean(), measured[2:5].mean(), measured[5:9].mean()
    print(f"L0 = 25 m: measured tilt {tilt:.3f} defocus {defocus:.3f} coma {coma:.3f}; exact {np.round(exact, 3)}")
    assert exact == pytest.approx([0.1407, 0.6727, 0.8531], abs=2e-3)
    assert tilt == pytest.approx(exact[0], rel=0.15)
    assert defocus == pytest.approx(exact[1], rel=0.10)
    assert coma == pytest.approx(exact[2], rel=0.10)
    assert tilt < 0.5 * defocus and defocus < coma < 1.0


def test_chained_strips_preserve_variance_without_jumps():
    """max_strip_points = 16 P forces ~90 cross-faded strips over 1000 D: variance and continuity kept."""
    z = with_turbulence(ps.zernike_series, diameter_m=1.0, r0_m=1.0, r0_wavelength_m=2 * np.pi, wind_speed_m_s=1.0,
                        sample_rate_hz=64.0, n_samples=64000, noll=range(4, 11), seed=2, pupil_points=16,
                        max_strip_points=256)
    ratio = np.mean(z**2, axis=1) / np.array([noll_variance(j) for j in range(4, 11)])  # lambda/2pi = 1 m
    steps = np.diff(z, axis=1)
    jump = np.max(np.abs(steps), axis=1) / np.std(steps, axis=1)
    print("chained <a_j^2>/Noll:", np.round(ratio, 3), "max |step| / rms step:", np.round(jump, 1))
    assert ratio == pytest.approx(np.ones(7), abs=0.15)
    assert np.mean(ratio) == pytest.approx(1.0, abs=0.05)
    assert np.all(jump < 7.0)
    # a hard splice of two independent series would be a step of ~sqrt(2) x rms(z): far above 7 rms steps
    assert np.all(np.sqrt(2) * np.std(z, axis=1) > 7.0 * np.std(steps, axis=1))


def test_wind_direction_sign_matches_a_pupil_dragged_over_square_screens():
    """phi(r, t) = phi0(r - V t w): E[a2(t + tau) a4(t)] at tau = D/(4V) built by hand vs zernike_series.

    Reference: a 16-px pupil slid across square screens so that at step k it sees phi0(r - k dx x) (screen
    moving toward +x = East). The lagged tilt-defocus correlation is odd in the flow direction.
    """
    n_px, lag = 16, 4
    proj = projector(n_px, [2, 4])
    rng = np.random.default_rng(9)
    num = var2 = var4 = 0.0
    for _ in range(120):
        s = ps.phase_screen(128, 1.0 / n_px, r0_m=1.0, rng=rng)
        rows = np.lib.stride_tricks.sliding_window_view(s, (n_px, n_px))[:, 56]  # windows along x
        a = (proj @ rows.reshape(rows.shape[0], -1).T)[:, ::-1]  # time runs toward decreasing start row
        num += np.mean(a[0, lag:] * a[1, :-lag])
        var2 += np.mean(a[0] ** 2)
        var4 += np.mean(a[1] ** 2)
    reference = num / np.sqrt(var2 * var4)

    def lagged(az, first):
        z = with_turbulence(ps.zernike_series, diameter_m=1.0, r0_m=1.0, r0_wavelength_m=2 * np.pi, wind_speed_m_s=1.0,
                            wind_azimuth_deg=az, sample_rate_hz=16.0, n_samples=32000, noll=(first, 4), seed=4,
                            pupil_points=n_px)
        return np.mean(z[0, lag:] * z[1, :-lag]) / np.sqrt(np.mean(z[0] ** 2) * np.mean(z[1] ** 2))

    east, west, north_z3 = lagged(90.0, 2), lagged(270.0, 2), lagged(0.0, 3)
    print(f"rho[a(t+D/4V), a4(t)]: hand-built {reference:.3f}; toward E (Z2) {east:.3f}, toward W (Z2) "
          f"{west:.3f}, toward N (Z3) {north_z3:.3f}")
    assert reference < -0.15
    assert east == pytest.approx(reference, abs=0.08)
    assert north_z3 == pytest.approx(reference, abs=0.08)
    assert west == pytest.approx(-reference, abs=0.08)


# ----------------------------------------------------------------------------------------------------------
# API behaviour
# ----------------------------------------------------------------------------------------------------------
UT = dict(diameter_m=8.0, obscuration_ratio=0.14, r0_m=0.1, r0_wavelength_m=0.5e-6, wind_speed_m_s=10.0,
          wind_azimuth_deg=30.0, outer_scale_m=25.0, pupil_points=64)


def test_reproducible_shapes_and_sample_rate_consistency():
    a = with_turbulence(ps.zernike_series, **UT, sample_rate_hz=1000.0, n_samples=1001, seed=42)
    b = with_turbulence(ps.zernike_series, **UT, sample_rate_hz=1000.0, n_samples=1001, seed=42)
    c = with_turbulence(ps.zernike_series, **UT, sample_rate_hz=1000.0, n_samples=1001, seed=43)
    assert a.shape == (34, 1001) and a.dtype == np.float64
    assert np.array_equal(a, b)
    assert not np.allclose(a, c)
    # the same screen sampled twice as fast: identical values at the common instants
    fast = with_turbulence(ps.zernike_series, **UT, sample_rate_hz=2000.0, n_samples=2001, seed=42)
    assert np.array_equal(fast[:, ::2], a)
    # the noll argument selects and orders rows of the same 37-mode fit
    sub = with_turbulence(ps.zernike_series, **UT, sample_rate_hz=1000.0, n_samples=1001, seed=42, noll=[11, 4])
    assert sub == pytest.approx(a[[7, 0]], rel=1e-12, abs=1e-12 * np.abs(a).max())
    # achromatic in OPD: r0 scaled as lambda^(6/5) gives the same metres (to rounding)
    r0_k = float(atm.r0_at_wavelength(0.1, 0.5e-6, 2.2e-6))
    k = with_turbulence(ps.zernike_series, **{**UT, "r0_m": r0_k, "r0_wavelength_m": 2.2e-6}, sample_rate_hz=1000.0,
                        n_samples=1001, seed=42)
    assert k == pytest.approx(a, rel=1e-9, abs=1e-9 * np.abs(a).max())


def test_ut_target_runs_fast():
    import time

    t0 = time.perf_counter()
    z = with_turbulence(ps.zernike_series, **UT, sample_rate_hz=4000.0, n_samples=40000, seed=1)
    elapsed = time.perf_counter() - t0
    print(f"8 m, 34 modes, 40000 samples at 4 kHz, V = 10 m/s: {elapsed:.3f} s")
    assert z.shape == (34, 40000) and np.all(np.isfinite(z))
    assert elapsed < 2.0


@pytest.mark.parametrize(("override", "name"), [
    ({"diameter_m": 0.0}, "diameter_m"),
    ({"diameter_m": np.nan}, "diameter_m"),
    ({"obscuration_ratio": 1.0}, "obscuration_ratio"),
    ({"obscuration_ratio": -0.1}, "obscuration_ratio"),
    ({"r0_m": -0.1}, "r0_m"),
    ({"r0_wavelength_m": 0.0}, "r0_wavelength_m"),
    ({"wind_speed_m_s": 0.0}, "wind_speed_m_s"),
    ({"wind_azimuth_deg": np.inf}, "wind_azimuth_deg"),
    ({"outer_scale_m": -5.0}, "outer_scale_m"),
    ({"outer_scale_m": "25"}, "outer_scale_m"),
    ({"sample_rate_hz": 0.0}, "sample_rate_hz"),
    ({"n_samples": 0}, "n_samples"),
    ({"n_samples": 10.5}, "n_samples"),
    ({"noll": [4, 38]}, "noll"),
    ({"noll": [4, 4]}, "noll"),
    ({"noll": []}, "noll"),
    ({"noll": 4}, "noll"),
    ({"seed": -1}, "seed"),
    ({"seed": 1.5}, "seed"),
    ({"pupil_points": 4}, "pupil_points"),
    ({"screen_width_factor": 1.0}, "screen_width_factor"),
    ({"subharmonics": -1}, "subharmonics"),
    ({"max_strip_points": 100}, "max_strip_points"),
])
def test_zernike_series_rejects_bad_input(override, name):
    kwargs = {**UT, "sample_rate_hz": 100.0, "n_samples": 10, "seed": 0, **override}
    with pytest.raises(ValueError, match=name):
        with_turbulence(ps.zernike_series, **kwargs)


@pytest.mark.parametrize(("args", "kwargs", "name"), [
    ((1, 0.1), {}, "n"),
    ((16, 0.0), {}, "dx_m"),
    ((16, 0.1), {"r0_m": 0.0}, "r0_m"),
    ((16, 0.1), {"outer_scale_m": 0.0}, "outer_scale_m"),
    ((16, 0.1), {"rng": "seed"}, "rng"),
    ((16, 0.1), {"subharmonics": 2.5}, "subharmonics"),
])
def test_phase_screen_rejects_bad_input(args, kwargs, name):
    kw = {"r0_m": 0.1, "rng": 0, **kwargs}
    with pytest.raises(ValueError, match=name):
        ps.phase_screen(*args, **kw)
