"""Vibration lines of the UTs (imod.structure.vibration) and their path through the LOM (issue 13).

Known answers: the line table's single-mirror selection; a synthesized line's rms against the table within the
seed scatter derived for a Lorentzian line, 1 / (2 sqrt(pi W T)); its PSD peak at the table frequency; the seed
scatter law itself (and the 10 % between seeds of the chosen UT record length); the OPD of a pure M1 piston
through the traced UT LOM = 2 x the displacement times the paraboloid's pupil-mean obliquity (normal incidence:
2); the Paranal-like seismic PSD between NLNM and NHNM and rolled off above its table.
"""

from __future__ import annotations

import numpy as np
import pytest
from scipy.signal import welch

from imod.structure import vibration as vib

TABLE = "data/vibration/UT_vibration_lines.csv"


def _line(f0=47.7, width=0.98, opl=20e-9, mirror="M2", drift=0.0):
    return vib.VibrationLine(telescope="UT1", mirror=mirror, frequency_hz=f0, width_hz=width, opl_rms_m=opl,
                             displacement_rms_m=opl / vib.MNII_GEOMETRIC_FACTOR[mirror], drift_hz=drift, source="t")


def test_table_selection_single_mirrors_above_10_hz(repo_root):
    v = vib.Vibration.from_config({})
    for tid in ("UT1", "UT2", "UT3", "UT4"):
        lines = vib.read_vibration_lines(repo_root / TABLE, tid, v)
        assert lines and all(ln.telescope == tid for ln in lines)
        assert {ln.mirror for ln in lines} <= {f"M{k}" for k in range(1, 8)}       # no M1-M3 / M4-M7 combinations
        assert min(ln.frequency_hz for ln in lines) >= 10.0                         # < 10 Hz flagged rows dropped
        for ln in lines:                                                            # x = OPL / g (MNII factors)
            assert ln.displacement_rms_m * vib.MNII_GEOMETRIC_FACTOR[ln.mirror] == pytest.approx(ln.opl_rms_m)
    ut1 = vib.read_vibration_lines(repo_root / TABLE, "UT1", v)
    m3 = [ln for ln in ut1 if ln.mirror == "M3"]
    assert [ln.frequency_hz for ln in m3] == [19.0, 40.9]
    np.testing.assert_allclose([ln.opl_rms_m for ln in m3], [156e-9, 20e-9], rtol=1e-12)
    assert vib.telescope_id_for_station("U3") == "UT3"
    with pytest.raises(ValueError, match="U1..U4"):
        vib.telescope_id_for_station("G0")


def test_line_rms_matches_table_within_derived_seed_scatter():
    ln = _line()
    fs, T = 1000.0, 20.0
    sig = vib.rms_relative_scatter(ln.width_hz, T)                                 # 1.4 % for W = 0.98 Hz, 20 s
    for seed in range(5):
        x = vib.line_series(ln, sample_rate_hz=fs, n_samples=int(T * fs), rng=np.random.default_rng(seed),
                            amplitude="opl")
        assert abs(np.std(x) / ln.opl_rms_m - 1) < 4 * sig
    # the model PSD integrates to the line's variance
    f = np.linspace(0, 500, 500001)
    assert np.trapezoid(vib.line_psd(f, frequency_hz=47.7, width_hz=0.98, rms=1.0), f) == pytest.approx(1, rel=2e-3)


def test_line_psd_peaks_at_table_frequency_with_lorentzian_width():
    ln = _line(f0=24.5, width=1.46, mirror="M3", opl=66e-9)
    fs, n = 1000.0, 1 << 17
    x = np.concatenate([vib.line_series(ln, sample_rate_hz=fs, n_samples=n, rng=np.random.default_rng(s),
                                        amplitude="opl") for s in range(4)])
    f, p = welch(x, fs=fs, nperseg=8192)
    df = f[1] - f[0]
    assert abs(f[np.argmax(p)] - 24.5) <= 1.46 / 2                                 # peak within the half width
    near = np.abs(f - 24.5) < 1.46                                                 # power centroid: f0
    assert np.sum(f[near] * p[near]) / np.sum(p[near]) == pytest.approx(24.5, abs=0.05)
    half = f[p > p.max() / 2]                                                      # FWHM of the estimated PSD
    assert half.max() - half.min() == pytest.approx(1.46, abs=2 * df)
    model = vib.line_psd(f, frequency_hz=24.5, width_hz=1.46, rms=66e-9)
    band = (f > 20) & (f < 29)
    assert np.sum(p[band]) / np.sum(model[band]) == pytest.approx(1, rel=0.05)


def test_frequency_drift_wanders_with_the_configured_rms():
    ln = _line(f0=48.0, width=0.05, drift=0.5)
    fs, n = 400.0, 400 * 400
    x = vib.line_series(ln, sample_rate_hz=fs, n_samples=n, rng=np.random.default_rng(3), drift_time_s=20.0)
    seg = x.reshape(-1, 4000)                                                       # 10 s pieces
    peaks = [np.fft.rfftfreq(4000, 1 / fs)[np.argmax(np.abs(np.fft.rfft(s)))] for s in seg]
    assert 0.25 < np.std(peaks) < 0.8 and abs(np.mean(peaks) - 48.0) < 0.4


@pytest.mark.parametrize(("width_hz", "record_s"), [(2 * 0.02 * 5.85, 40.0), (0.49, 40.0), (0.49, 4.2)])
def test_seed_scatter_of_the_rms_follows_the_bandwidth_law(width_hz, record_s):
    """rms scatter between seeds = 1 / (2 sqrt(pi W T)); the UT record (40 s) gives <= 10 % for the slowest
    structural mode (5.85 Hz, zeta 2 %) and the slowest line (UT1 M1, 10.8 Hz, 0.49 Hz), 4.2 s does not."""
    ln = _line(f0=10.8 if width_hz > 0.3 else 5.85, width=width_hz, opl=1.0, mirror="M1")
    fs = 50.0                                                                       # the law does not depend on fs
    r = np.array([np.std(vib.line_series(ln, sample_rate_hz=fs, n_samples=int(record_s * fs),
                                         rng=np.random.default_rng(s), amplitude="opl")) for s in range(1000)])
    predicted = vib.rms_relative_scatter(width_hz, record_s)
    measured = np.std(r) / np.mean(r)
    assert measured == pytest.approx(predicted, rel=0.12)                          # 1000 seeds: +-2.2 % (1 sigma)
    assert (measured <= 0.10) == (record_s >= 40.0)
    assert vib.record_length_s(width_hz, predicted) == pytest.approx(record_s)


def test_m1_piston_through_the_traced_ut_lom_is_twice_the_displacement(repo_root):
    """Z1 per M1 normal displacement, ray traced: -2 <1 / (1 + r^2 / 4 f^2)> over the pupil (a paraboloid's path
    change dz (1 + cos theta)), -1.98 for the f/1.8 UT M1 and within 1 % of the normal-incidence 2."""
    from imod.optics.analysis import (
        adjust_curvature,
        beam_state,
        nominal_reference,
        pupil_samples,
        state_labels,
        zernike_projector,
    )
    from imod.optics.prescription import load_train

    train, _ = adjust_curvature(load_train(repo_root / "data/optics/UT.yaml"))
    x, y = pupil_samples(train, 24)
    ref = nominal_reference(train, x, y)
    proj = zernike_projector(ref, x, y, 4)
    labels, _ = state_labels(train, 4)

    def state(a):
        d = np.zeros(6)
        d[2] = a
        return beam_state(train, train.perturbed_surfaces({"M1": d}), ref, x, y, proj)

    h = 1e-6
    z1 = ((state(h) - state(-h)) / (2 * h))[labels.index("Z1")]
    radius, focal = 4.0, 14.4                                                       # 8.0 m pupil, f = R/2 = 14.4 m
    expect = -np.mean(2.0 / (1.0 + (x ** 2 + y ** 2) * radius ** 2 / (4 * focal ** 2)))
    assert z1 == pytest.approx(expect, rel=2e-3)
    assert z1 == pytest.approx(-2.0, rel=0.01)


def test_vibration_beam_state_is_the_lom_column_times_the_displacement(integrated_sim):
    from imod.integrated.closed_loop import ArmVibration, vibration_beam_state
    from imod.integrated.model import ArmModel, state_labels

    lom = integrated_sim.lom()
    labels = state_labels()
    arm = ArmModel(telescope="UT", station="U1", aperture_diameter_m=8.0, state_labels=labels,
                   lom=lom["sensitivity"].values, perturbation_labels=[str(p) for p in lom["perturbation"].values])
    ln = _line(f0=40.2, width=0.49, opl=12e-9, mirror="M1")
    v = ArmVibration(telescope_id="UT1", lines=[ln], mirrors=["M1"], seed=4, drift_time_s=10.0)
    z = np.zeros((len(labels), 8000))
    out = vibration_beam_state(arm, v, n_time=8000, sample_rate_hz=4000.0, out=z)
    col = arm.lom[:, arm.perturbation_labels.index("M1_tz")]
    np.testing.assert_allclose(z, np.outer(col, out["displacement"][0]), rtol=1e-12, atol=1e-24)
    assert out["opd_rms"][0] == pytest.approx(abs(col[labels.index("Z1")]) * np.std(out["displacement"][0]))
    assert out["table_opl_rms"][0] == pytest.approx(12e-9)


def test_paranal_site_psd_between_nlnm_and_nhnm_and_rolled_off(repo_root):
    from imod.structure import loads

    tab = loads.read_peterson_table(repo_root / "data/structure/peterson_nlnm_nhnm.csv")
    f = np.logspace(-4, 1, 200)
    site = loads.site_psd(f, repo_root / "data/structure/paranal_site_psd.csv")
    lo, hi = loads.peterson_psd(f, tab["NLNM"]), loads.peterson_psd(f, tab["NHNM"])
    np.testing.assert_allclose(site, np.sqrt(lo * hi), rtol=0.02)                  # the geometric mean, as stated
    cfg = {"model": "site", "site_table": "data/structure/paranal_site_psd.csv"}
    p = loads.seismic_psd(np.array([10.0, 20.0, 100.0, 1000.0]), cfg, root=repo_root)
    np.testing.assert_allclose(p[1:] / p[0], [2.0 ** -4, 10.0 ** -4, 100.0 ** -4], rtol=1e-9)   # f^-4, not flat
    nh = loads.seismic_psd(np.array([10.0, 100.0]), {"model": "NHNM"}, root=repo_root)
    assert nh[1] / nh[0] == pytest.approx(1e-4)


@pytest.mark.parametrize(("width_hz", "step"), [(0.98, 16), (2.44, 16), (10.0, 4), (30.0, 1)])
def test_envelope_nodes_keep_the_variance_and_the_lorentzian_core(width_hz, step):
    """Issue 17: the envelope drawn every D samples and interpolated (module docstring, "Envelope nodes") keeps the
    line's variance (mean over seeds within the seed scatter) and its PSD within fs / 2D of f0; beyond it, where the
    Lorentzian has <= 0.8 % of the power, the model has less (< 0.1 %)."""
    fs, f0, n = 4000.0, 200.0, 1 << 17
    assert vib.envelope_step(width_hz, fs) == step
    assert np.pi * width_hz * step / fs <= vib.ENVELOPE_TOLERANCE
    ln = _line(f0=f0, width=width_hz, opl=1.0)
    xs = [vib.line_series(ln, sample_rate_hz=fs, n_samples=n, rng=np.random.default_rng(s), amplitude="opl")
          for s in range(8)]
    var = np.mean([np.var(x) for x in xs])
    scatter = 2 * vib.rms_relative_scatter(width_hz, n / fs) / np.sqrt(len(xs))        # of the variance
    assert abs(var - 1.0) < 4 * scatter + 1e-3
    f, p = welch(np.stack(xs), fs=fs, nperseg=1 << 14)
    p = p.mean(axis=0)
    df = f[1] - f[0]
    model = vib.line_psd(f, frequency_hz=f0, width_hz=width_hz, rms=1.0)
    core = np.abs(f - f0) <= fs / (2 * step)
    far = ~core & (f > 1.0)
    assert np.sum(p[core]) / np.sum(model[core]) == pytest.approx(1.0, abs=4 * scatter + 0.01)
    assert np.sum(model[far]) * df <= 2 * width_hz * step / (np.pi * fs) + 1e-4
    assert np.sum(p[far]) * df < 1e-3 + (np.sum(model[far]) * df if step == 1 else 0.0)


def test_line_without_wander_has_the_closed_form_carrier():
    """Without wander the phase is 2 pi (u + f0 dt (k + 1)) (the reference's cumulative sum without its rounding
    build-up); with wander the cumulative sum of the wandering frequency."""
    ln = _line(f0=47.7, width=0.98)
    rng = np.random.default_rng(5)
    ph = vib.line_phase_rad(ln, 1000, 1e-3, 10.0, rng)
    u = np.random.default_rng(5).uniform()
    np.testing.assert_allclose(ph, 2 * np.pi * u + 2 * np.pi * 47.7e-3 * np.arange(1, 1001), rtol=0, atol=1e-12)
