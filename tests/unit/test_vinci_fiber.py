"""Single-mode fiber coupling against closed forms (Shaklan & Roddier 1988) and the paper's numbers."""

import numpy as np
import pytest

from imod.optics.pupil import flat_top_field
from imod.vinci.fiber import (
    coupling_amplitude,
    coupling_map,
    interpolate_map,
    optimal_mode_field_radius,
    shaklan_roddier_efficiency,
)

LAM, F, R = 2.2e-6, 0.0468, 0.009  # paper Sect. 3.3


def test_paper_optimum_mode_field_radius():
    # paper footnote: w0 = 1.12 λ f / (π R) = 4.1 µm
    assert optimal_mode_field_radius(LAM, F, R) == pytest.approx(4.08e-6, rel=2e-3)


def test_shaklan_roddier_maximum():
    beta = np.linspace(0.9, 1.3, 4001)
    rho = shaklan_roddier_efficiency(beta)
    assert rho.max() == pytest.approx(0.8145, abs=2e-4)
    assert beta[np.argmax(rho)] == pytest.approx(1.1209, abs=1e-3)


def test_flat_top_18mm_pupil_couples_08145_at_optimum():
    field, x, _ = flat_top_field(exit_pupil_diameter_m=0.018, n_points=128)
    w0 = optimal_mode_field_radius(LAM, F, R)
    eta = coupling_amplitude(field, x, wavelength_m=LAM, focal_length_m=F, mode_field_radius_m=w0)
    rho = np.sum(np.abs(eta) ** 2, axis=1)  # per star polarisation
    assert rho == pytest.approx([0.8145, 0.8145], abs=1e-3)
    # polarisation: s couples only through the v component, p only through w
    assert abs(eta[0, 1]) == 0 and abs(eta[1, 0]) == 0


@pytest.mark.parametrize("alpha", [0.1395, 0.2])
def test_annular_pupil_matches_closed_form(alpha):
    field, x, _ = flat_top_field(exit_pupil_diameter_m=0.018, n_points=192, obscuration_ratio=alpha)
    for beta in (0.9, 1.1, 1.3):
        w_pupil = R / beta
        w0 = LAM * F / (np.pi * w_pupil)
        eta = coupling_amplitude(field[0, 0], x, wavelength_m=LAM, focal_length_m=F, mode_field_radius_m=w0)
        assert abs(eta) ** 2 == pytest.approx(shaklan_roddier_efficiency(beta, alpha), abs=1.5e-3)


def test_tilt_sensitivity_table():
    # docs/physics.md §5: exact pupil-plane coupling vs image offset x [λ/D] for β = 1.121
    table = {0.0: 0.8145, 0.1: 0.7987, 0.2: 0.7527, 0.3: 0.6812, 0.5: 0.4903, 0.7: 0.2906, 1.0: 0.0810}
    field, x, _ = flat_top_field(exit_pupil_diameter_m=0.018, n_points=128)
    w0 = 1.121 * LAM * F / (np.pi * R)
    offsets = np.array(sorted(table))
    tilts = offsets * LAM / 0.018
    grid = np.linspace(-1.2 * LAM / 0.018, 1.2 * LAM / 0.018, 121)
    m = coupling_map(field[0, 0], x, grid, wavelength_m=LAM, focal_length_m=F, mode_field_radius_m=w0)
    eta = interpolate_map(m, grid, tilts, np.zeros_like(tilts))
    assert np.abs(eta) ** 2 == pytest.approx([table[o] for o in offsets], abs=1.5e-3)
    # a tilt along w gives the same coupling (circular symmetry)
    eta_w = interpolate_map(m, grid, np.zeros_like(tilts), tilts)
    assert np.abs(eta_w) ** 2 == pytest.approx(np.abs(eta) ** 2, abs=1e-6)


def test_interpolated_map_equals_direct_evaluation():
    field, x, _ = flat_top_field(exit_pupil_diameter_m=0.018, n_points=64)
    w0 = optimal_mode_field_radius(LAM, F, R)
    grid = np.linspace(-1e-4, 1e-4, 65)
    m = coupling_map(field[0, 0], x, grid, wavelength_m=LAM, focal_length_m=F, mode_field_radius_m=w0)
    rng = np.random.default_rng(1)
    tx, ty = rng.uniform(-9e-5, 9e-5, (2, 20))
    direct = [coupling_amplitude(field[0, 0] * np.exp(1j * 2 * np.pi * (a * x[:, None] + b * x[None, :]) / LAM),
                                 x, wavelength_m=LAM, focal_length_m=F, mode_field_radius_m=w0)
              for a, b in zip(tx, ty, strict=True)]
    assert interpolate_map(m, grid, tx, ty) == pytest.approx(np.array(direct), abs=2e-5)
    with pytest.raises(ValueError, match="outside"):
        interpolate_map(m, grid, np.array([2e-4]), np.array([0.0]))
