"""VINCI fringe model: fringe period, coherence length, smearing, antiphase and the fast channel sum."""

import numpy as np
import pytest
from scipy import signal

from imod.vinci.synthesis import (
    coherent_term,
    scan_modulation,
    spectral_channels,
    uniform_disk_visibility,
)


def _run(synthesize, base, n_scans=1, path=None, tilt=None, photon_noise=False, read_noise_e=0.0, **kw):
    """synthesize_scans on the siderostat-pair set-up ``base`` (fixture ``vinci_base``, tests/unit/conftest.py)."""
    n = 5 * 512 * n_scans
    path = np.zeros((2, n)) if path is None else path
    tilt = np.zeros((2, 2, n)) if tilt is None else tilt
    args = {**base, "read_noise_e": read_noise_e, **kw}
    return synthesize(path_opd_m=path, tilt_rad=tilt, start_index=0, n_scans=n_scans, photon_noise=photon_noise,
                       **args)


def test_fringe_period_is_five_frames(synthesize, vinci_base):
    r = _run(synthesize, vinci_base)
    d = r["I1"] - r["I2"]
    f, p = signal.periodogram(d - d.mean(), fs=800.0)
    f_centroid = np.sum(f * p) / np.sum(p)
    # the photon-weighted mean wavenumber of the 2.0-2.4 µm band sets the fringe frequency
    sigma, dlam = spectral_channels(2.0e-6, 2.4e-6, 96)
    f_expected = r["scan_speed_m_s"] * np.sum(sigma * dlam) / np.sum(dlam)
    assert f_centroid == pytest.approx(f_expected, rel=0.01)
    assert 800.0 / f_centroid == pytest.approx(5.0, rel=0.03)  # paper: 5 frames per fringe
    assert r["scan_speed_m_s"] == pytest.approx(352e-6, rel=0.002)  # paper: 352 µm/s


def test_packet_width_is_the_coherence_length(synthesize, vinci_base):
    r = _run(synthesize, vinci_base, photometric_fraction=0.3)
    d = (r["I1"] - r["I2"]) / (r["I1"] + r["I2"])
    x = r["scan_opd_m"]
    env2 = np.abs(signal.hilbert(d - d.mean())) ** 2
    # equivalent width ∫|Γ|² dx / max|Γ|² = ∫S² / (∫S)² (Parseval, Γ normalised); ≈ λ²/Δλ = 12.1 µm for a top-hat
    sigma, dlam = spectral_channels(2.0e-6, 2.4e-6, 96)
    s_sigma = dlam / np.diff(np.linspace(1 / 2.4e-6, 1 / 2.0e-6, 97))  # photon density per unit wavenumber
    dsig = sigma[1] - sigma[0]
    lc = np.sum(s_sigma**2) * dsig / (np.sum(s_sigma) * dsig) ** 2
    width = np.sum(env2) * (x[1] - x[0]) / env2.max()
    assert lc == pytest.approx(2.2e-6**2 / 0.4e-6, rel=0.03)
    assert width == pytest.approx(lc, rel=0.05)
    # packet centred at zero OPD when the residual OPD is zero
    assert x[np.argmax(env2)] == pytest.approx(0.0, abs=0.5e-6)


def test_antiphase_outputs_conserve_flux_and_contrast(synthesize, vinci_base):
    r = _run(synthesize, vinci_base)
    total = r["I1"] + r["I2"] + r["PA"] + r["PB"]
    rate = r["coupled_rate"].sum(axis=0) / 800.0 * 0.6 / 4.0  # detected adu per frame
    assert total == pytest.approx(rate, rel=1e-9)  # lossless couplers: fringes redistribute flux only
    d = (r["I1"] - r["I2"]) / (r["I1"] + r["I2"])
    # peak contrast = frame smearing sinc(π/5) = 0.935 for a point source (scan moves λ/5 per frame),
    # times the chromatic coupling mismatch (≈1); allow the discrete sampling of the packet peak
    assert np.max(np.abs(d)) == pytest.approx(np.sinc(1 / 5), abs=0.02)


def test_fast_channel_sum_matches_direct_sum():
    rng = np.random.default_rng(3)
    sigma, _ = spectral_channels(2.0e-6, 2.4e-6, 64)
    w = rng.uniform(0.5, 1.5, (64, 3))
    x = np.sort(rng.uniform(-110e-6, 110e-6, 4000))
    gamma = rng.normal(size=(3, 4000)) + 1j * rng.normal(size=(3, 4000))
    fast = coherent_term(x, sigma, w, gamma)
    direct = coherent_term(x, sigma, w, gamma, direct=True)
    assert np.max(np.abs(fast - direct)) < 1e-4 * np.max(np.abs(direct))


def test_piston_shifts_the_packet_and_tilt_reduces_coupling(synthesize, vinci_base):
    n = 5 * 512
    path = np.zeros((2, n))
    path[1] += 20e-6  # arm B longer by 20 µm: zero OPD where the scan reaches +20 µm
    r = _run(synthesize, vinci_base, path=path)
    assert r["white_light_fringe_opd_m"][0] == pytest.approx(20e-6, abs=0.1e-6)
    tilt = np.zeros((2, 2, n))
    tilt[0, 0] = 0.5 * 2.2e-6 / 0.35  # 0.5 λ/D on sky, arm A
    r2 = _run(synthesize, vinci_base, tilt=tilt)
    assert r2["coupling"][0].mean() == pytest.approx(0.4903, abs=0.01)  # docs/physics.md §5 table
    assert r2["coupling"][1].mean() == pytest.approx(0.8145, abs=0.002)


def test_uniform_disk_visibility_first_null():
    # first null of 2J1(z)/z at z = 3.8317: θ = 1.2197 λ/B
    lam, b = 2.2e-6, 56.0
    theta_mas = 1.21967 * lam / b / (np.pi / 180 / 3600e3)
    assert uniform_disk_visibility(np.array([1 / lam]), b, theta_mas)[0] == pytest.approx(0.0, abs=1e-4)
    assert uniform_disk_visibility(np.array([1 / lam]), b, 0.0)[0] == 1.0


def test_scan_modulation_is_a_centred_sawtooth():
    s = scan_modulation(3, 512, 5, peak_to_valley_m=225e-6)
    assert s.shape == (3 * 512 * 5,)
    assert s.max() - s.min() == pytest.approx(225e-6, rel=1e-3)
    assert s[: 2560].mean() == pytest.approx(0.0, abs=1e-12)
    assert np.all(np.diff(s[:2560]) > 0)


def test_photon_noise_statistics_and_reproducibility(synthesize, vinci_base):
    a = _run(synthesize, vinci_base, photon_noise=True, read_noise_e=15.0)
    b = _run(synthesize, vinci_base, photon_noise=True, read_noise_e=15.0)
    assert np.array_equal(a["PA"], b["PA"])
    c = _run(synthesize, vinci_base, photon_noise=True, read_noise_e=15.0, seed=2)
    assert not np.array_equal(a["PA"], c["PA"])
    noiseless = _run(synthesize, vinci_base)
    resid_e = (a["PA"] - noiseless["PA"]) * 4.0
    expected = np.sqrt(noiseless["PA"].mean() * 4.0 + 15.0**2)
    assert np.std(resid_e) == pytest.approx(expected, rel=0.1)
