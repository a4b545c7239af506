"""The paper's Section 3.3 result on the default config (five scans per batch), run through the stages.

Fig. 8 of Wilhelm, Koehler et al. (2002): without fringe tracking the white-light fringe wanders from scan to scan;
with FINITO + OPDC + DL it stays put. Issue 2 quantifies this: scatter without ≥ 5× scatter with, which is < λ/2.
"""

from pathlib import Path

import numpy as np
import pytest
import yaml

from imod.config.cases import resolve_cases
from imod.pipeline.run import run_case

ROOT = Path(__file__).resolve().parents[2]


@pytest.fixture(scope="module")
def paper_cases():
    raw = yaml.safe_load((ROOT / "config/config.yaml").read_text())
    schema = yaml.safe_load((ROOT / "workflow/schemas/config.schema.yaml").read_text())
    cases = resolve_cases(raw, schema, root=ROOT)
    return {name: run_case(cfg, root=ROOT) for name, cfg in cases.items()}


def test_white_light_fringe_scatter(paper_cases):
    off = paper_cases["no_fringe_tracking"]["vinci"]["white_light_fringe_opd_true"].values
    on = paper_cases["fringe_tracking"]["vinci"]["white_light_fringe_opd_true"].values
    assert len(off) == len(on) == 5
    s_off, s_on = np.std(off, ddof=1), np.std(on, ddof=1)
    assert s_off >= 5 * s_on
    assert s_on < 2.2e-6 / 2


def test_same_atmosphere_in_both_cases(paper_cases):
    a = paper_cases["no_fringe_tracking"]["disturbances"]
    b = paper_cases["fringe_tracking"]["disturbances"]
    assert np.array_equal(a["piston_opd"].values, b["piston_opd"].values)
    # open loop: the residual OPD is exactly the differential piston
    loop = paper_cases["no_fringe_tracking"]["closed_loop"]
    p = a["piston_opd"].values
    assert np.array_equal(loop["residual_opd"].values[0], p[0] - p[1])


def test_uncorrected_siderostat_tilt_coupling(paper_cases):
    # docs/physics.md §5: for a flat-top pupil at β = 1.121 the coupling against an image offset x [λ/D] is
    # ρ ≈ ρ0 exp(−a x²), a = (π/2β)² = 1.964 (Gaussian approximation, good to x ≈ 0.5); the siderostat has no
    # tip/tilt loop, so the realised atmospheric tilt sets the coupling of every frame.
    case = paper_cases["fringe_tracking"]
    tilt = case["disturbances"]["tilt"].values  # (arm, axis, time) on-sky [rad]
    v = case["vinci"]
    start, sub = int(round(1.0 * 4000)), 5
    n = v.sizes["frame"]
    lam_d = 2.2e-6 / 0.35
    for arm in range(2):
        t = tilt[arm, :, start:start + n * sub].reshape(2, n, sub).mean(axis=2) / lam_d
        predicted = 0.8145 * np.exp(-1.964 * (t[0] ** 2 + t[1] ** 2))
        rho = v["coupling_efficiency"].values[:, arm]
        assert rho.mean() == pytest.approx(predicted.mean(), rel=0.01)
        assert np.corrcoef(rho, predicted)[0, 1] > 0.99
        assert rho.max() <= 0.8146


def test_fringe_tracking_residual_is_small_and_open_loop_is_not(paper_cases):
    on = paper_cases["fringe_tracking"]["vinci"]["residual_opd"].values
    off = paper_cases["no_fringe_tracking"]["vinci"]["residual_opd"].values
    assert np.std(on) < 1.65e-6 / 10  # well inside the FINITO H-band fringe (no wraps)
    assert np.std(off) > 10 * np.std(on)
