"""Time-dependent exit-pupil fields (issue 6): exact fibre coupling with Zernike aberrations, tilt and pupil shift.

Checked against: the static coupling and the tilt table (same integral), the Shaklan-Roddier optimum 0.8145
(docs/physics.md §5), the second-order (Maréchal-type) law for a single-mode fibre, the Gaussian overlap of
a laterally shifted disc (independent 1-D quadrature), brute-force rolled fields, and the VINCI plumbing.
"""

import numpy as np
import pytest
from scipy import integrate

from imod.optics.pupil import flat_top_field
from imod.optics.zernike import zernike
from imod.vinci.fiber import (
    coupling_amplitude,
    coupling_amplitude_series,
    coupling_map,
    mode_radius_in_pupil,
    optimal_mode_field_radius,
    zernike_pupil_basis,
)
from imod.vinci.synthesis import _interp_weights, spectral_channels

LAM, F, R = 2.2e-6, 0.0468, 0.009  # paper Sect. 3.3: λ, injection focal length, exit-pupil radius
W0 = optimal_mode_field_radius(LAM, F, R)
KW = dict(focal_length_m=F, mode_field_radius_m=W0)
FIELD128 = flat_top_field(exit_pupil_diameter_m=0.018, n_points=128)


def _weighted_moments(j: int, beta: float) -> tuple[float, float]:
    """⟨Z_j⟩ and ⟨Z_j²⟩ over the unit disc with the weight E·Ψ ∝ exp(−β²ρ²) (flat-top E), by quadrature."""
    wgt = lambda r: np.exp(-(beta**2) * r**2) * r  # noqa: E731 (m = 0 modes: the θ integral cancels)
    z = lambda r: float(zernike(j, np.array(r), np.array(0.0)))  # noqa: E731
    norm = integrate.quad(wgt, 0, 1)[0]
    m1 = integrate.quad(lambda r: wgt(r) * z(r), 0, 1)[0] / norm
    m2 = integrate.quad(lambda r: wgt(r) * z(r) ** 2, 0, 1)[0] / norm
    return m1, m2


def _shifted_disc_coupling(s_m: float, radius_w_m: float) -> float:
    """|∫_{|y−s|<R} E Ψ dS|² for a unit-power disc of radius R displaced by s from the Gaussian Ψ (1-D quadrature).

    In polar coordinates about the mode axis, the circle of radius r lies inside the disc over the angle
    2π (r ≤ R − s) or 2 arccos((r² + s² − R²)/(2 r s)) (R − s < r < R + s).
    """
    def arc(r):
        if r <= R - s_m:
            return 2 * np.pi
        c = (r**2 + s_m**2 - R**2) / (2 * r * s_m)
        return 2 * np.arccos(np.clip(c, -1.0, 1.0))

    integral = integrate.quad(lambda r: r * np.exp(-(r**2) / radius_w_m**2) * arc(r), 0, R + s_m,
                              points=[R - s_m], limit=200, epsabs=1e-14)[0]
    amp = integral / np.sqrt(np.pi * R**2) * np.sqrt(2 / np.pi) / radius_w_m
    return amp**2


def test_no_aberration_equals_static_coupling_and_shaklan_roddier():
    field, x, _ = FIELD128
    n_t = 3
    zero_basis = zernike_pupil_basis(range(4, 38), x, R)
    e = coupling_amplitude_series(field, x, wavelength_m=LAM, phase_opd_m=(zero_basis, np.zeros((34, n_t))),
                                  tilt_exit_rad=np.zeros((2, n_t)), shift_m=np.zeros((2, n_t)), **KW)
    e0 = coupling_amplitude(field, x, wavelength_m=LAM, **KW)
    assert e.shape == (2, 2, n_t)
    assert np.max(np.abs(e - e0[..., None])) < 1e-10
    rho = np.sum(np.abs(e[..., 0]) ** 2, axis=1)
    assert rho == pytest.approx([0.8145, 0.8145], abs=1e-3)  # docs/physics.md §5 (β_opt = 1.1209)


@pytest.mark.parametrize("wavelengths_m", [np.array([2.2e-6]), 1 / np.linspace(1 / 2.4e-6, 1 / 2.0e-6, 5),
                                           np.array([2.0e-6, 2.13e-6, 2.4e-6])])
def test_tilt_series_equals_coupling_map_at_its_nodes(wavelengths_m):
    # uniform wavenumbers use the recurrence exp(i2πσ_kφ) = exp(i2πσ_0φ)·exp(i2πΔσφ)^k; non-uniform the direct path
    field, x, _ = flat_top_field(exit_pupil_diameter_m=0.018, n_points=64)
    grid = np.linspace(-1.2e-4, 1.2e-4, 7)
    tv, tw = np.meshgrid(grid, grid, indexing="ij")
    e = coupling_amplitude_series(field, x, wavelength_m=wavelengths_m, tilt_exit_rad=np.stack([tv.ravel(),
                                                                                               tw.ravel()]), **KW)
    for k, lam in enumerate(wavelengths_m):
        m = coupling_map(field, x, grid, wavelength_m=lam, **KW)
        assert np.max(np.abs(e[k].reshape(2, 2, 7, 7) - m)) < 1e-10


def test_z2_z3_are_exit_pupil_tilts_along_v_and_w():
    # Z2 = 2ρcosθ = 2v/R: a coefficient a [m rms] is the tilt θ_v = 2a/R (orientation shared with coupling_map)
    field, x, _ = flat_top_field(exit_pupil_diameter_m=0.018, n_points=64)
    b = zernike_pupil_basis([2, 3], x, R)
    a = np.array([[0.3e-6, 0.0], [0.0, -0.2e-6]])
    ez = coupling_amplitude_series(field, x, wavelength_m=LAM, phase_opd_m=(b, a), **KW)
    et = coupling_amplitude_series(field, x, wavelength_m=LAM, tilt_exit_rad=2 * a / R, **KW)
    assert np.max(np.abs(ez - et)) < 1e-12
    grid = np.array([-2 * 0.2e-6 / R, 0.0, 2 * 0.3e-6 / R])
    m = coupling_map(field, x, grid, wavelength_m=LAM, **KW)
    assert np.max(np.abs(ez[..., 0] - m[..., 2, 1])) < 1e-10  # θ_v = +2a/R along the first axis
    assert np.max(np.abs(ez[..., 1] - m[..., 1, 0])) < 1e-10  # θ_w = −2·0.2 µm/R along the second


@pytest.mark.parametrize("noll", [4, 11])
def test_small_aberration_follows_the_weighted_marechal_law(noll):
    # η/η0 = |Σ w e^{iφ}|² with w = EΨ/ΣEΨ  ⇒  1 − η/η0 = ⟨φ²⟩_w − ⟨φ⟩_w² + O(φ⁴)  (derived: expand e^{iφ})
    field, x, _ = FIELD128
    sigma_rad = 0.1
    a = sigma_rad * LAM / (2 * np.pi)
    e = coupling_amplitude_series(field[0, 0], x, wavelength_m=LAM,
                                  phase_opd_m=(zernike_pupil_basis([noll], x, R), np.array([[a]])), **KW)[0]
    e0 = coupling_amplitude(field[0, 0], x, wavelength_m=LAM, **KW)
    loss = 1 - abs(e) ** 2 / abs(e0) ** 2
    beta = R / float(mode_radius_in_pupil(LAM, F, W0))
    m1, m2 = _weighted_moments(noll, beta)
    sigma_eff2 = sigma_rad**2 * (m2 - m1**2)
    print(f"Z{noll}: loss {loss:.5f}, σ_eff² {sigma_eff2:.5f}, σ² {sigma_rad**2:.5f}")
    assert loss == pytest.approx(sigma_eff2, rel=0.02)  # fourth-order terms ~ σ² ≈ 1 %
    # the Gaussian weight matters: defocus loses 7 % less than the flat-pupil Maréchal σ², spherical 3 % more
    expected_ratio = {4: 0.926, 11: 1.033}[noll]
    assert sigma_eff2 / sigma_rad**2 == pytest.approx(expected_ratio, abs=0.003)


@pytest.mark.parametrize("shift_mm", [0.5, 1.5, 3.0])
def test_pupil_shift_matches_the_shifted_disc_overlap(shift_mm):
    field, x, _ = FIELD128
    s = shift_mm * 1e-3
    for direction in ((1.0, 0.0), (0.0, -1.0), (0.6, 0.8)):
        sh = s * np.array(direction)[:, None]
        e = coupling_amplitude_series(field[0, 0], x, wavelength_m=LAM, shift_m=sh, **KW)[0]
        expected = _shifted_disc_coupling(s, float(mode_radius_in_pupil(LAM, F, W0)))
        assert abs(e) ** 2 == pytest.approx(expected, abs=1e-3)
    assert expected < 0.8145 - 2e-3  # the shift is a real loss (0.5 mm: 0.0031)


def test_shift_is_the_rolled_field_with_its_aberration_and_tilt():
    # pupil (field, OPD and tilt) moved by +δ relative to the mode == analytic mode shift by −δ; brute force by
    # rolling the aberrated field by whole pixels on a grid with margin (no wrap-around)
    field, x, dx = flat_top_field(exit_pupil_diameter_m=0.018, n_points=96, margin=1.3)
    field = field.copy()
    field[0, 1] = 0.1 * field[0, 0]  # cross-polar leakage: all components non-zero
    noll = [4, 5, 7, 11, 22]
    b = zernike_pupil_basis(noll, x, R)
    rng = np.random.default_rng(4)
    n_t = 4
    coef = rng.normal(0, 40e-9, (len(noll), n_t))
    tilt = rng.normal(0, 3e-5, (2, n_t))
    ks = rng.integers(-5, 6, (2, n_t))
    for lams in (1 / np.linspace(1 / 2.4e-6, 1 / 2.0e-6, 4), np.array([2.05e-6, 2.3e-6])):
        e = coupling_amplitude_series(field, x, wavelength_m=lams, phase_opd_m=(b, coef), tilt_exit_rad=tilt,
                                      shift_m=ks * dx, **KW)
        for k, lam in enumerate(lams):
            for t in range(n_t):
                opd = np.tensordot(coef[:, t], b, 1) + tilt[0, t] * x[:, None] + tilt[1, t] * x[None, :]
                rolled = np.roll(field * np.exp(2j * np.pi / lam * opd), (ks[0, t], ks[1, t]), axis=(-2, -1))
                ref = coupling_amplitude(rolled, x, wavelength_m=lam, **KW)
                assert np.max(np.abs(e[k, ..., t] - ref)) < 1e-12
    # OPD maps per sample give the same as the modal pair
    cube = np.einsum("jt,jvw->tvw", coef, b)
    e_cube = coupling_amplitude_series(field, x, wavelength_m=lams, phase_opd_m=cube, tilt_exit_rad=tilt,
                                       shift_m=ks * dx, **KW)
    assert np.max(np.abs(e_cube - e)) < 1e-13


def test_frame_mean_inputs_match_full_rate_coupling():
    # VINCI evaluates η once per 1.25 ms frame from frame-mean inputs; compare with the frame mean of η at 4 kHz
    # for tilt up to 40 Hz (0.1 λ/D rms per axis), Z4-Z11 at 1-10 Hz (0.3 rad rms) and a 30 Hz pupil shift
    field, x, _ = flat_top_field(exit_pupil_diameter_m=0.018, n_points=48)
    noll = list(range(4, 12))
    sub, n = 5, 1000
    t = np.arange(n) / 4000.0
    rng = np.random.default_rng(2)
    tilt = np.zeros((2, n))
    for f_hz in (5.0, 17.0, 40.0):
        for ax in range(2):
            tilt[ax] += 0.1 / np.sqrt(1.5) * LAM / 0.018 * np.sin(2 * np.pi * f_hz * t + rng.uniform(0, 2 * np.pi))
    coef = np.array([0.3 / np.sqrt(len(noll)) * LAM / (2 * np.pi) * np.sqrt(2)
                     * np.sin(2 * np.pi * rng.uniform(1, 10) * t + rng.uniform(0, 2 * np.pi)) for _ in noll])
    shift = np.stack([0.2e-3 * np.sin(2 * np.pi * 30 * t), np.zeros(n)])
    b = zernike_pupil_basis(noll, x, R)
    full = coupling_amplitude_series(field[0, 0], x, wavelength_m=LAM, phase_opd_m=(b, coef), tilt_exit_rad=tilt,
                                     shift_m=shift, **KW)

    def frame_mean(a):
        return a.reshape(*a.shape[:-1], -1, sub).mean(axis=-1)

    per_frame = coupling_amplitude_series(field[0, 0], x, wavelength_m=LAM, phase_opd_m=(b, frame_mean(coef)),
                                          tilt_exit_rad=frame_mean(tilt), shift_m=frame_mean(shift), **KW)
    rho_err = np.max(np.abs(frame_mean(np.abs(full) ** 2) - np.abs(per_frame) ** 2)) / np.mean(np.abs(per_frame) ** 2)
    eta_err = np.max(np.abs(frame_mean(full) - per_frame)) / np.mean(np.abs(per_frame))
    print(f"frame-mean vs full rate: ρ {rho_err:.2e}, η {eta_err:.2e}; ρ std {np.std(np.abs(full) ** 2):.3f}")
    assert np.std(np.abs(full) ** 2) > 0.02  # the coupling does fluctuate
    assert rho_err < 1e-3 and eta_err < 1e-3


def test_bad_inputs_name_the_argument():
    field, x, _ = flat_top_field(exit_pupil_diameter_m=0.018, n_points=16)
    b = zernike_pupil_basis([4], x, R)
    with pytest.raises(ValueError, match="tilt_exit_rad"):
        coupling_amplitude_series(field, x, wavelength_m=LAM, tilt_exit_rad=np.zeros((3, 4)), **KW)
    with pytest.raises(ValueError, match="time-sample counts"):
        coupling_amplitude_series(field, x, wavelength_m=LAM, phase_opd_m=(b, np.zeros((1, 5))),
                                  shift_m=np.zeros((2, 4)), **KW)
    with pytest.raises(ValueError, match="coefficients"):
        coupling_amplitude_series(field, x, wavelength_m=LAM, phase_opd_m=(b, np.zeros((2, 5))), **KW)
    with pytest.raises(ValueError, match="wavelength_m"):
        coupling_amplitude_series(field, x, wavelength_m=-1.0, **KW)
    with pytest.raises(ValueError, match="noll_indices"):
        zernike_pupil_basis([0, 4], x, R)


# ---------------------------------------------------------------- VINCI plumbing (tests/unit/test_vinci.py set-up)
N_SIM = 5 * 512


@pytest.fixture
def base(vinci_base):
    """The set-up of tests/unit/test_vinci.py (fixture ``vinci_base``: same siderostat pair, 48-point flat top),
    noise-free, one scan."""
    return dict(vinci_base, read_noise_e=0.0, photon_noise=False, n_scans=1, start_index=0)


def _tilt():
    t = np.arange(N_SIM) / 4000.0
    tilt = np.zeros((2, 2, N_SIM))
    tilt[0, 0] = 0.15 * 2.2e-6 / 0.35 * np.sin(2 * np.pi * 3.0 * t)  # on-sky, ≤ 0.15 λ/D
    tilt[1, 1] = 0.1 * 2.2e-6 / 0.35 * np.cos(2 * np.pi * 7.0 * t)
    return tilt


def test_vinci_zero_aberration_equals_the_tilt_table_path(synthesize, vinci_field, base):
    zeros = dict(zernike_opd_m=[np.zeros((34, N_SIM)), np.zeros((34, N_SIM))], zernike_noll=range(4, 38),
                 pupil_shift_m=np.zeros((2, 2, N_SIM)))
    # no tilt: the table is evaluated at its exact centre node, so both paths compute the same integral
    flat = np.zeros((2, 2, N_SIM))
    ref = synthesize(path_opd_m=np.zeros((2, N_SIM)), tilt_rad=flat, **base)
    zero = synthesize(path_opd_m=np.zeros((2, N_SIM)), tilt_rad=flat, **base, **zeros)
    for name in ("PA", "PB"):
        assert np.max(np.abs(zero[name] / ref[name] - 1)) < 1e-6
    for name in ("I1", "I2"):
        assert np.max(np.abs(zero[name] - ref[name])) < 1e-6 * np.max(ref[name])
    # with tilt the new path is the exact integral at the frame-mean exit-pupil tilt (sky tilt × magnification);
    # the old path differs by its cubic tilt-table interpolation (measured 6.4e-5 at the tilt extremes, where
    # the 65-node table ends at 1.05 max|tilt|)
    tilt = _tilt()
    ref = synthesize(path_opd_m=np.zeros((2, N_SIM)), tilt_rad=tilt, **base)
    zero = synthesize(path_opd_m=np.zeros((2, N_SIM)), tilt_rad=tilt, **base, **zeros)
    assert np.std(ref["coupling"][0]) > 1e-3  # the tilt does modulate the coupling
    for name in ("PA", "PB"):
        assert np.max(np.abs(zero[name] / ref[name] - 1)) < 1e-4
    field, x = vinci_field
    sigma, _ = spectral_channels(2.0e-6, 2.4e-6, 96)
    lam_c = 1 / np.linspace(sigma[0], sigma[-1], 5)[2]  # centre coupling node, as r["coupling"]
    mag = 0.35 / 0.018
    for frame in (0, 66, 200, 333):
        for arm in (0, 1):
            th = tilt[arm][:, frame * 5:(frame + 1) * 5].mean(axis=1) * mag
            tilted = field * np.exp(2j * np.pi / lam_c * (th[0] * x[:, None] + th[1] * x[None, :]))
            eta = coupling_amplitude(tilted, x, wavelength_m=lam_c, focal_length_m=0.0468, mode_field_radius_m=4.1e-6)
            rho = 0.5 * np.sum(np.abs(eta) ** 2)
            assert zero["coupling"][arm, frame] == pytest.approx(rho, rel=1e-10)
            assert ref["coupling"][arm, frame] == pytest.approx(rho, rel=1e-4)


def test_vinci_defocus_lowers_the_photometry_by_the_weighted_marechal_factor(synthesize, vinci_field, base):
    sigma_rad_at_centre = 0.1  # rms defocus phase at 2.2 µm
    a = sigma_rad_at_centre * 2.2e-6 / (2 * np.pi)
    zern = [np.full((1, N_SIM), a), None]  # arm A only
    ref = synthesize(path_opd_m=np.zeros((2, N_SIM)), tilt_rad=np.zeros((2, 2, N_SIM)), **base)
    r = synthesize(path_opd_m=np.zeros((2, N_SIM)), tilt_rad=np.zeros((2, 2, N_SIM)), **base,
                         zernike_opd_m=zern, zernike_noll=[4])
    # expected: per coupling node, ρ0(λ)·(1 − σ_eff²(λ)), σ(λ) = 2πa/λ, weighted by the photon flux of the node
    sigma, dlam = spectral_channels(2.0e-6, 2.4e-6, 96)
    nodes = np.linspace(sigma[0], sigma[-1], 5)
    node_flux = dlam @ _interp_weights(nodes, sigma)  # flat photon density per unit wavelength
    rho0 = np.array([abs(coupling_amplitude(vinci_field[0][0, 0], vinci_field[1], wavelength_m=1 / s,
                                            focal_length_m=0.0468, mode_field_radius_m=4.1e-6)) ** 2 for s in nodes])
    loss = []
    for s in nodes:
        beta = R / float(mode_radius_in_pupil(1 / s, 0.0468, 4.1e-6))
        m1, m2 = _weighted_moments(4, beta)
        loss.append((2 * np.pi * a * s) ** 2 * (m2 - m1**2))
    expected_loss = 1 - np.sum(node_flux * rho0 * (1 - np.array(loss))) / np.sum(node_flux * rho0)
    ratio_pa = r["PA"] / ref["PA"]
    print(f"PA ratio {ratio_pa.mean():.5f}, expected {1 - expected_loss:.5f}")
    assert 1 - ratio_pa == pytest.approx(expected_loss, rel=0.05)
    assert r["PB"] == pytest.approx(ref["PB"], rel=1e-12)  # arm B untouched (tilt-table path)


def test_vinci_bad_aberration_inputs(synthesize, base):
    args = dict(path_opd_m=np.zeros((2, N_SIM)), tilt_rad=np.zeros((2, 2, N_SIM)), **base)
    with pytest.raises(ValueError, match="zernike_noll"):
        synthesize(**args, zernike_opd_m=[np.zeros((3, N_SIM)), None])
    with pytest.raises(ValueError, match=r"zernike_opd_m\[1\]"):
        synthesize(**args, zernike_opd_m=[None, np.zeros((3, 10))], zernike_noll=[4, 5, 6])
    with pytest.raises(ValueError, match="pupil_shift_m"):
        synthesize(**args, pupil_shift_m=np.zeros((2, N_SIM)))
