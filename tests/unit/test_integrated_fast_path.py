"""Issue 17: the optimised integrated-model path (and the blocked ray trace) equals the reference path.

The reference path is kept in the library (``imod.integrated.closed_loop.FAST_PATH = False``: the vibration lines
of :func:`imod.structure.vibration.vibration_displacements`, serial; ``threads=1``: the serial overlap loop and
structure outputs). On the small synthetic arm of ``conftest.py`` (two arms, 0.2 s at 4 kHz) with vibration
lines, higher-order Zernikes and the FSU's single-mode coupling, every output of the closed-loop stage agrees to
1e-9 of its largest magnitude; the pieces agree to rounding or bit for bit.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[2]


@pytest.fixture
def reference_path():
    """Switch the library to its reference path inside the test (restored afterwards)."""
    import imod.integrated.closed_loop as cl

    saved = cl.FAST_PATH

    def set_reference(on: bool):
        cl.FAST_PATH = not on

    yield set_reference
    cl.FAST_PATH = saved


def _stage(sim, dist, tel, *, threads: int, feedforward: bool = False):
    from imod.pipeline.integrated import integrated_closed_loop_stage

    control = sim.control()
    if feedforward:
        control["vibration_feedforward"] = {"enabled": True}
    return integrated_closed_loop_stage(
        dist, plants={"UT": sim.plant()}, loms={"UT": sim.lom()}, control=control, source=sim.SOURCE,
        atmosphere=sim.ATM, telescopes=[tel] * 2, telescope_names=["UT"] * 2, stations=["U1", "U2"],
        transforms={"UT": np.eye(48)}, root=str(ROOT), threads=threads)


def _case(sim):
    n = 800                                                   # 0.2 s at 4 kHz
    dist = sim.dist(n=n)
    noll = np.arange(4, 12)
    rng = np.random.default_rng(7)
    dist["zernike_opd"] = (("arm", "noll", "time"), np.cumsum(rng.standard_normal((2, noll.size, n)), -1) * 2e-9)
    dist = dist.assign_coords(noll=noll)
    tel = dict(sim.TEL, exit_pupil_diameter_m=0.018,
               vibration={"enabled": True, "table": "data/vibration/UT_vibration_lines.csv",
                          "telescope_id": "station", "seed": 31})
    return dist, tel


def test_integrated_stage_fast_path_equals_reference(integrated_sim, reference_path):
    sim = integrated_sim
    dist, tel = _case(sim)
    reference_path(True)
    ref = _stage(sim, dist, tel, threads=1)
    reference_path(False)
    fast = _stage(sim, dist, tel, threads=2)
    assert "vibration_piston" in ref and "fsu_coupling" in ref
    assert np.abs(ref["vibration_piston"].values).max() > 0
    checked = 0
    for k in ref.data_vars:
        if not np.issubdtype(ref[k].dtype, np.number):
            continue
        a, b = np.asarray(fast[k].values, float), np.asarray(ref[k].values, float)
        scale = max(np.abs(b).max(initial=0.0), 1e-300)
        assert np.abs(a - b).max(initial=0.0) <= 1e-9 * scale, k
        checked += 1
    assert checked > 20


@pytest.mark.parametrize("feedforward", [False, True])
def test_integrated_stage_is_bitwise_the_same_on_one_and_two_threads(integrated_sim, feedforward):
    """``threads`` sets every worker pool of the call (structure outputs, vibration lines, FSU coupling, the
    accelerometers' structure simulation); each pool splits independent work computed by the same operations."""
    sim = integrated_sim
    dist, tel = _case(sim)
    one = _stage(sim, dist, tel, threads=1, feedforward=feedforward)
    two = _stage(sim, dist, tel, threads=2, feedforward=feedforward)
    assert ("vibration_feedforward_opd" in one) == feedforward
    assert set(one.data_vars) == set(two.data_vars) and len(one.data_vars) > 20
    for k in one.data_vars:
        assert np.array_equal(one[k].values, two[k].values), k
    for k, v in one.attrs.items():
        assert np.array_equal(np.asarray(v), np.asarray(two.attrs[k])), k


def test_line_displacements_equal_the_reference_lines():
    from imod.integrated.closed_loop import line_displacements
    from imod.structure.vibration import VibrationLine, envelope_step, vibration_displacements

    # envelope node steps 16 (0.2 .. 1 Hz), 4 (10 Hz), 1 (30, 100 Hz); with and without wander; a record
    # that is not a whole number of blocks
    lines = [VibrationLine("UT1", "M1", 47.0, 0.5, 30e-9, 15e-9, 0.0, "test"),
             VibrationLine("UT1", "M3", 31.0, 0.2, 20e-9, 10e-9, 0.3, "test"),
             VibrationLine("UT1", "M1", 83.0, 1.0, 10e-9, 5e-9, 1.0, "test"),
             VibrationLine("UT1", "M1", 120.0, 10.0, 10e-9, 5e-9, 0.0, "test"),
             VibrationLine("UT1", "M3", 219.0, 30.0, 10e-9, 5e-9, 0.0, "test"),
             VibrationLine("UT1", "M3", 400.0, 100.0, 10e-9, 5e-9, 0.0, "test"),
             VibrationLine("UT1", "M1", 97.0, 1.0, 10e-9, 5e-9, 0.0, "test")]
    assert [envelope_step(ln.width_hz, 4000.0) for ln in lines] == [16, 16, 16, 4, 1, 1, 16]
    for n in (6000, 6007, 1):
        kw = dict(sample_rate_hz=4000.0, n_samples=n, seed=11, drift_time_s=5.0)
        ref = vibration_displacements(lines, ["M1", "M3"], **kw)
        fast = line_displacements(lines, ["M1", "M3"], **kw)
        assert fast.shape == ref.shape == (2, n)
        # the carrier phase is split as block start + offset: rounding of phases ~ 2 pi f0 t (4e3 rad: 1e-13)
        assert np.abs(fast - ref).max() <= 1e-12 * np.abs(ref).max()


@pytest.mark.parametrize("kw", [dict(single_precision=True), dict(single_precision=False),
                                dict(single_precision=True, wavelength_m=np.linspace(1.5e-6, 1.8e-6, 4))])
def test_threaded_coupling_is_bitwise_the_serial_one(kw):
    from imod.control.injection import fsu_pupil_field
    from imod.vinci.fiber import coupling_amplitude_series, zernike_pupil_basis

    field, x = fsu_pupil_field(8.0, 0.14, 24)
    noll = list(range(2, 12))
    rng = np.random.default_rng(2)
    n_t = 700
    args = dict(wavelength_m=1.65e-6, focal_length_m=1.0, mode_field_radius_m=1.4e-6, chunk_elements=4000,
                phase_opd_m=(zernike_pupil_basis(noll, x, 4.0), rng.standard_normal((10, n_t)) * 5e-8),
                shift_m=rng.standard_normal((2, n_t)) * 0.05, tilt_exit_rad=rng.standard_normal((2, n_t)) * 1e-8)
    args.update(kw)
    one = coupling_amplitude_series(field, x, threads=1, **args)
    two = coupling_amplitude_series(field, x, threads=2, **args)
    assert np.array_equal(one, two)


@pytest.mark.parametrize("m", [1, 2, 3, 4, 8, 9, 16])
def test_period_mean_is_the_blocked_mean(m):
    from imod.control.injection import period_mean

    a = np.random.default_rng(m).standard_normal((3, 5, 1001))
    pad = -(-1001 // m) * m - 1001
    b = np.concatenate([a, np.repeat(a[..., -1:], pad, axis=-1)], axis=-1)
    # the group sums are a BLAS matrix-vector product (terms possibly in another order than numpy's mean): equal
    # to rounding, a few ulp of the magnitude; the groups, the padding of the last one and the division are exact
    np.testing.assert_allclose(period_mean(a, m), b.reshape(3, 5, -1, m).mean(axis=-1), rtol=0,
                               atol=4 * np.finfo(float).eps * np.abs(a).max())


def test_blocked_ray_trace_is_bitwise_the_one_pass_trace(monkeypatch):
    """Issue 17's other fast path: the tracer runs large ray sets in cache-sized blocks (same values)."""
    import imod.optics.raytrace as rt
    from imod.optics.analysis import adjust_curvature, launch, pupil_samples
    from imod.optics.prescription import load_train

    train, _ = adjust_curvature(load_train(ROOT / "data/optics/UT.yaml"))
    p0, d0 = launch(train, *pupil_samples(train, 100))
    monkeypatch.setattr(rt, "BLOCK_MIN_RAYS", 1000)
    monkeypatch.setattr(rt, "BLOCK_RAYS", 1500)
    blocked = rt.trace(train.surfaces, p0, d0)
    monkeypatch.setattr(rt, "BLOCK_MIN_RAYS", 10**9)
    one = rt.trace(train.surfaces, p0, d0)
    for a, b in zip(blocked.points_m + blocked.k_in + blocked.k_out + blocked.normals,
                    one.points_m + one.k_in + one.k_out + one.normals, strict=True):
        assert np.array_equal(a, b)
    for f in ("opl_m", "position_m", "direction", "vignetted"):
        assert np.array_equal(getattr(blocked, f), getattr(one, f))
