"""Reproducible colouring of the Gaussian series (issue 15): the factor L (L L^H = S) of
:func:`imod.atmosphere.timeseries.colouring_factor` is continuous in the cross-spectral matrix, so a 1e-15 relative
change of S (or another LAPACK build, or another BLAS thread count) changes the series at the rounding level only.
The eigenvector factor U sqrt(Lambda) used before turned by an arbitrary angle inside (nearly) degenerate
eigenspaces: a 2e-3 relative change of the series for a 1e-15 change of the matrix."""

import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from imod.atmosphere import spectra as atm
from imod.atmosphere.timeseries import colouring_factor, frequency_grid, synthesize
from imod.atmosphere.turbulence import Turbulence

ROOT = Path(__file__).resolve().parents[2]
FS, N = 100.0, 4096


def _perturbed(S, rel, seed):
    """S (1 + rel E) elementwise with a random Hermitian E of unit entries, Hermitian again."""
    E = np.random.default_rng(seed).standard_normal(S.shape)
    E = 0.5 * (E + np.swapaxes(E, 1, 2))
    return S * (1.0 + rel * E)


def _spectrum(kind):
    f = frequency_grid(N, FS)
    s = np.zeros_like(f)
    s[1:] = 1e-12 / (1.0 + (f[1:] / 2.0) ** 2)
    if kind == "identical":  # two identical series: rank 1, eigenvalues (2 s, 0)
        S = s[:, None, None] * np.ones((1, 2, 2))
    elif kind == "identity_block":  # three independent equal channels and one coherent with the first
        S = s[:, None, None] * np.eye(4)[None]
        S[:, 3, 3] = 2 * s
        S[:, 0, 3] = S[:, 3, 0] = 0.999 * np.sqrt(2) * s
    else:  # the atmospheric piston of four apertures on a square (symmetric: pairs of equal eigenvalues)
        turb = Turbulence.from_config({"r0_m": 1.1, "r0_wavelength_m": 2.2e-6, "wind_speed_m_s": 11.6,
                                       "wind_azimuth_deg": 0.0, "seed": 0})
        S = atm.piston_cross_spectral_matrix(f, turb, positions_m=[[0, 0], [8, 0], [0, 8], [8, 8]], diameters_m=1.8)
    return S.astype(complex)


def _eigh_factor_series(S, rng):
    """The former colouring (eigenvectors times sqrt of the eigenvalues), for the comparison."""
    from imod.atmosphere.timeseries import _unit_coefficients

    n_ch = S.shape[1]
    c = _unit_coefficients(np.random.default_rng(rng), S.shape[0], n_ch, "gaussian", FS / N, True)
    lam, U = np.linalg.eigh(S[1:-1])
    X = np.zeros((S.shape[0], n_ch), complex)
    X[1:-1] = np.einsum("kij,kj->ki", U, np.sqrt(np.clip(lam, 0, None)) * c[1:-1])
    return np.fft.irfft(N * X.T, n=N, axis=-1)


@pytest.mark.parametrize("kind", ["identical", "identity_block", "piston_square"])
def test_relative_perturbation_1e_15_changes_the_series_below_1e_9(kind):
    S = _spectrum(kind)
    x = synthesize(S, sample_rate_hz=FS, n_samples=N, rng=7)
    for seed in range(3):
        y = synthesize(_perturbed(S, 1e-15, seed), sample_rate_hz=FS, n_samples=N, rng=7)
        change = np.max(np.abs(y - x)) / np.max(np.abs(x))
        assert change < 1e-9, (kind, seed, change)


def test_the_former_eigenvector_factor_was_not_continuous():
    # the same perturbation moved the eigh-coloured series by far more than the rounding level (the defect fixed)
    S = _spectrum("identity_block")
    x = _eigh_factor_series(S, 7)
    worst = max(np.max(np.abs(_eigh_factor_series(_perturbed(S, 1e-15, s), 7) - x)) / np.max(np.abs(x))
                for s in range(3))
    assert worst > 1e-6


@pytest.mark.parametrize("kind", ["identical", "identity_block", "piston_square"])
def test_factor_reproduces_the_matrix(kind):
    S = _spectrum(kind)[1:]
    L = colouring_factor(S)
    err = np.abs(np.einsum("kij,klj->kil", L, np.conj(L)) - S)
    scale = np.einsum("kii->k", np.abs(S))[:, None, None]
    assert np.max(err / scale) < 1e-9  # the floor costs at most 2.5e-11 n_ch of a channel's power


def test_factor_is_scale_invariant_and_diagonal_for_independent_channels():
    S = _spectrum("piston_square")[1:]
    d = np.array([1.0, 1e-6, 1e3, 2.0])  # channels in other units
    L = colouring_factor(S)
    Ls = colouring_factor(d[None, :, None] * S * d[None, None, :])
    np.testing.assert_allclose(Ls, d[None, :, None] * L, rtol=1e-9, atol=1e-12 * np.abs(Ls).max())
    D = np.zeros((3, 2, 2))
    D[:, 0, 0], D[:, 1, 1] = [1.0, 4.0, 9.0], [1e-20, 0.0, 2.0]
    np.testing.assert_allclose(colouring_factor(D), np.sqrt(D), rtol=1e-15, atol=0)


def test_coherent_pair_keeps_its_difference_spectrum():
    # a coherence deficit 1 - rho = 1e-6 (far above the 1e-10 floor): the difference x0 - x1 keeps its power
    f = frequency_grid(N, FS)
    s = np.zeros_like(f)
    s[1:] = 1.0
    rho = 1 - 1e-6
    S = np.zeros((f.size, 2, 2), complex)
    S[:, 0, 0] = S[:, 1, 1] = s
    S[:, 0, 1] = S[:, 1, 0] = rho * s
    L = colouring_factor(S[1:])
    # E|X0 - X1|^2 per bin from the factor: (L0 - L1)(L0 - L1)^H = 2 (1 - rho) s exactly
    dvar = np.sum(np.abs(L[:, 0] - L[:, 1]) ** 2, axis=-1)
    np.testing.assert_allclose(dvar, 2 * (1 - rho) * s[1:], rtol=1e-6)


_SCRIPT = """
import sys, numpy as np
sys.path.insert(0, sys.argv[1])
from imod.atmosphere import spectra as atm
from imod.atmosphere.timeseries import frequency_grid, synthesize
from imod.atmosphere.turbulence import Turbulence
f = frequency_grid(2**15, 200.0)
if sys.argv[3] == "model":
    turb = Turbulence.from_config({"r0_m": 1.1, "r0_wavelength_m": 2.2e-6, "wind_speed_m_s": 11.6,
                                   "wind_azimuth_deg": 0.0, "seed": 0})
    pos = [[0, 0], [8, 0], [0, 8], [8, 8], [30, 5], [12, 40]]
    S = atm.piston_cross_spectral_matrix(f, turb, positions_m=pos, diameters_m=1.8)
else:
    S = np.load(sys.argv[3])
np.save(sys.argv[2], synthesize(S, sample_rate_hz=200.0, n_samples=2**15, rng=11))
"""


def _run(tmp_path, threads, source):
    env = {**os.environ, "OPENBLAS_NUM_THREADS": threads, "OMP_NUM_THREADS": threads, "MKL_NUM_THREADS": threads}
    path = tmp_path / f"x{threads}_{Path(source).stem}.npy"
    subprocess.run([sys.executable, "-c", _SCRIPT, str(ROOT / "workflow"), str(path), source], env=env, check=True,
                   timeout=300)
    return np.load(path)


def test_synthesis_is_bitwise_identical_with_1_and_2_blas_threads(tmp_path):
    # six apertures (two degenerate pairs of the square): the colouring uses eigh and einsum only, no BLAS
    # product, so the series from one matrix is the same bit for bit
    turb = Turbulence.from_config({"r0_m": 1.1, "r0_wavelength_m": 2.2e-6, "wind_speed_m_s": 11.6,
                                   "wind_azimuth_deg": 0.0, "seed": 0})
    S = atm.piston_cross_spectral_matrix(frequency_grid(2**15, 200.0), turb,
                                         positions_m=[[0, 0], [8, 0], [0, 8], [8, 8], [30, 5], [12, 40]],
                                         diameters_m=1.8)
    np.save(tmp_path / "S.npy", S)
    one, two = (_run(tmp_path, t, str(tmp_path / "S.npy")) for t in ("1", "2"))
    assert one.shape == (6, 2**15) and np.std(one) > 0
    np.testing.assert_array_equal(one, two)


def test_model_and_synthesis_agree_to_1e_12_with_1_and_2_blas_threads(tmp_path):
    # the piston model's k_perp integrals are BLAS matrix-vector products, whose summation order depends on the
    # thread count (S differs by ~1e-16 relative): the series then differ at that level, far below 1e-12
    one, two = (_run(tmp_path, t, "model") for t in ("1", "2"))
    assert np.max(np.abs(one - two)) / np.max(np.abs(one)) < 1e-12
