"""Unit tests of imod.control: delay line, fringe sensor, OPD controller, fringe-tracking loop."""

from __future__ import annotations

import control
import numpy as np
import pytest

from imod.control import (
    Controller,
    DelayLine,
    FringeSensor,
    FringeTracker,
    block_response,
    delay_line_model,
    loop_margins,
    loop_transfer_functions,
    opd_controller,
    simulate_fringe_tracking,
    wrap_phase,
)
from imod.control.controller import frequency_response
from imod.control.delay_line import piezo_minus3db_frequency_hz, steady_state
from imod.io.netcdf import DIMENSIONS, check_metadata, read_dataset, write_dataset

FS = 4000.0  # simulation rate [Hz] used throughout (the default design point)
LAMBDA_H = 1.65e-6  # FringeSensor default wavelength [m]
# the sensor of these tests (FringeSensor has no defaults): H band, 1 kHz, latency 1, 1000 e-, visibility 1
SENSOR = dict(wavelength_m=LAMBDA_H, bandwidth_m=0.30e-6, sample_rate_hz=1000.0, latency_samples=1,
              photons_per_sample=1000.0, visibility=1.0, read_noise_e=10.0)
DL = DelayLine.from_config()  # the schema's delay line: piezo 300 Hz, zeta 0.7, carriage 2 Hz


def make_sensor(**kw) -> FringeSensor:
    return FringeSensor(**{**SENSOR, **kw})


def noise_free_sensor(**kw) -> FringeSensor:
    return make_sensor(photons_per_sample=np.inf, **kw)


def tracker(sensor=None, *, sample_rate_hz=FS, fringe_tracking=True, reference_arm=1, acquisition=True,
            kind="PI", integral_gain=0.25, proportional_gain=None) -> FringeTracker:
    """The default design point (PI 0.25 / 0.10, I 0.25) unless told otherwise."""
    kp = (0.10 if kind == "PI" else 0.0) if proportional_gain is None else proportional_gain
    return FringeTracker(sensor=sensor or make_sensor(), delay_line=DL,
                         controller=Controller(kind=kind, integral_gain=integral_gain, proportional_gain=kp),
                         simulation_rate_hz=sample_rate_hz, fringe_tracking=fringe_tracking,
                         reference_arm=reference_arm, acquisition=acquisition)


def run(piston, sensor=None, rng=None, **kw):
    ft = tracker(sensor or noise_free_sensor(), **kw)
    return simulate_fringe_tracking(np.asarray(piston), ft, rng=rng or np.random.default_rng(0))


def two_arm(p0: np.ndarray) -> np.ndarray:
    """Piston on arm 0, reference arm 1 at zero: residual of baseline '0-1' = p0 + d0."""
    return np.vstack([p0, np.zeros_like(p0)])


# ----------------------------------------------------------------------------------------------- delay line


def test_delay_line_unit_dc_gain_and_piezo_offloaded():
    dl = delay_line_model(DL, sample_rate_hz=FS)
    dc = control.dcgain(dl)
    assert abs(dc[0, 0] - 1.0) < 1e-9  # total OPD follows the command at DC
    assert abs(dc[1, 0]) < 1e-9  # the carriage has offloaded the piezo at DC
    assert list(dl.state_labels) == ["piezo_displacement", "piezo_velocity", "carriage_displacement"]
    assert list(dl.output_labels) == ["opd", "piezo_opd"] and list(dl.input_labels) == ["opd_command"]
    assert dl.dt == pytest.approx(1.0 / FS, rel=1e-15)


@pytest.mark.parametrize("f_p, zeta", [(300.0, 0.7), (200.0, 0.5)])
def test_delay_line_minus3db_frequency(f_p, zeta):
    dl = delay_line_model(DelayLine.from_config({"piezo_frequency_hz": f_p, "piezo_damping": zeta}),
                          sample_rate_hz=FS)
    siso = dl[0, 0]

    def mag(f):
        return abs(frequency_response(siso, f)[0])

    lo, hi = 0.5 * f_p, 3.0 * f_p  # bracket: |H| > 1/sqrt(2) at lo, < at hi
    assert mag(lo) > 2**-0.5 > mag(hi)
    for _ in range(60):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if mag(mid) > 2**-0.5 else (lo, mid)
    f3 = piezo_minus3db_frequency_hz(DelayLine.from_config({"piezo_frequency_hz": f_p, "piezo_damping": zeta}))
    assert abs(lo / f3 - 1.0) < 0.10


def test_delay_line_default_bandwidth_and_flatness():
    assert piezo_minus3db_frequency_hz(DL) == pytest.approx(1.0100 * 300.0, rel=1e-4)
    siso = delay_line_model(DL, sample_rate_hz=FS)[0, 0]
    f = np.linspace(0.01, 100.0, 2000)  # fringe-tracking band: flat within 10 %, no resonance peak
    mag = np.abs(frequency_response(siso, f))
    assert np.all(np.abs(mag - 1.0) < 0.1)
    assert np.max(np.abs(frequency_response(siso, np.linspace(0.01, 2000.0, 20000)))) < 1.01


def test_delay_line_stable_and_rejects_unstable_carriage():
    dl = delay_line_model(DL, sample_rate_hz=FS)
    assert np.max(np.abs(dl.poles())) < 1.0
    with pytest.raises(ValueError, match="carriage_bandwidth_hz"):
        DelayLine.from_config({"piezo_frequency_hz": 10.0, "piezo_damping": 0.1, "carriage_bandwidth_hz": 5.0})
    with pytest.raises(ValueError, match="sample_rate_hz"):
        delay_line_model(DL, sample_rate_hz=-1.0)


def test_block_update_step_equals_forced_response():
    dl = delay_line_model(DL, sample_rate_hz=FS)
    m = 4
    blk = block_response(dl, m)
    u_blocks = np.zeros(500)
    u_blocks[5:] = 1e-6  # 1 um OPD step
    u_blocks[300:] = -0.4e-6
    x0 = np.array([1e-9, -2e-6, 3e-8])
    y_blk, x_start = blk.simulate(u_blocks, x0)
    ref = control.forced_response(dl, T=np.arange(u_blocks.size * m) / FS, U=np.repeat(u_blocks, m), X0=x0)
    scale = np.max(np.abs(ref.outputs), axis=1, keepdims=True)
    assert np.max(np.abs(y_blk - ref.outputs) / scale) < 1e-12
    assert np.max(np.abs(x_start - ref.states[:, ::m].T)) < 1e-12 * np.max(np.abs(ref.states))


# --------------------------------------------------------------------------------------------------- sensor


def test_sensor_noise_statistics_match_formula():
    sensor = make_sensor()  # N = 1000 e-, 4 pixels, 10 e- read noise
    n, ron, npx = sensor.photons_per_sample, sensor.read_noise_e, sensor.n_pixels
    sigma0 = np.sqrt(2.0 * (n + npx * ron**2)) / (sensor.visibility * n)
    assert sensor.noise_rms_rad(0.0) == pytest.approx(sigma0, rel=1e-14)
    rng = np.random.default_rng(42)
    for opd in (0.0, 3.0e-6):
        truth = np.full(200_000, opd)
        meas = sensor.measure(truth, rng)
        err_rad = wrap_phase(2.0 * np.pi * (meas - truth) / sensor.wavelength_m)
        expected = sensor.noise_rms_rad(opd)
        assert abs(np.std(err_rad) / expected - 1.0) < 0.05
        assert abs(np.mean(err_rad)) < 5.0 * expected / np.sqrt(truth.size)
    assert sensor.noise_rms_rad(3.0e-6) > 1.15 * sigma0  # the envelope loss is visible


def test_sensor_wrapping_noise_free():
    s = noise_free_sensor()
    lam = s.wavelength_m
    rng = np.random.default_rng(0)
    assert s.measure(0.6 * lam, rng) == pytest.approx(-0.4 * lam, rel=1e-12)
    assert s.measure(-0.6 * lam, rng) == pytest.approx(0.4 * lam, rel=1e-12)
    assert s.measure(0.5 * lam, rng) == pytest.approx(0.5 * lam, rel=1e-12)  # interval is (-lam/2, lam/2]
    assert s.measure(-0.5 * lam, rng) == pytest.approx(0.5 * lam, rel=1e-12)
    assert s.measure(2.25 * lam, rng) == pytest.approx(0.25 * lam, rel=1e-12)
    assert float(s.noise_rms_rad(0.0)) == 0.0


def test_sensor_coherence_envelope_is_sinc():
    s = make_sensor(visibility=0.8)
    lc = s.wavelength_m**2 / s.bandwidth_m  # coherence length, 9.075 um
    assert s.effective_visibility(0.0) == pytest.approx(0.8, rel=1e-15)
    assert s.effective_visibility(0.5 * lc) == pytest.approx(0.8 * 2.0 / np.pi, rel=1e-12)  # sinc(pi/2)
    assert s.effective_visibility(lc) < 1e-12  # first zero of the envelope
    opd = np.array([0.3, 1.0, 2.5, 4.0]) * 1e-6
    x = np.pi * s.bandwidth_m / s.wavelength_m**2 * opd
    assert np.allclose(s.noise_rms_rad(0.0) / s.noise_rms_rad(opd), np.abs(np.sin(x) / x), rtol=1e-12)
    assert np.isfinite(s.measure(lc, np.random.default_rng(1)))  # envelope zero: random phase, not NaN


def test_sensor_rejects_bad_parameters():
    with pytest.raises(ValueError, match="latency_samples"):
        make_sensor(latency_samples=-1)
    with pytest.raises(ValueError, match="visibility"):
        make_sensor(visibility=1.5)
    with pytest.raises(ValueError, match="photons_per_sample"):
        make_sensor(photons_per_sample=0.0)


# ----------------------------------------------------------------------------------------------- controller


def test_controller_velocity_form():
    ki, kp = 0.3, 0.15
    c = opd_controller(Controller(kind="PI", integral_gain=ki, proportional_gain=kp), sample_rate_hz=1000.0)
    e = np.random.default_rng(3).standard_normal(200)
    u_ss = control.forced_response(c, T=np.arange(e.size) / 1000.0, U=e).outputs
    u = np.empty_like(e)
    prev_u, prev_e = 0.0, 0.0
    for k, ek in enumerate(e):
        prev_u = prev_u + ki * ek + kp * (ek - prev_e)
        prev_e = ek
        u[k] = prev_u
    assert np.max(np.abs(u_ss - u)) < 1e-12
    with pytest.raises(ValueError, match="kind"):
        Controller(kind="PID", integral_gain=0.25, proportional_gain=0.1)
    with pytest.raises(ValueError, match="proportional_gain"):
        Controller(kind="I", integral_gain=0.25, proportional_gain=0.1)


@pytest.mark.parametrize("kind", ["PI", "I"])
def test_default_loop_is_stable_with_margins(kind):
    r = loop_margins(tracker(kind=kind))
    assert r["closed_loop_stable"] == 1.0
    assert r["phase_margin_deg"] >= 40.0
    assert r["gain_margin_db"] >= 6.0
    assert 10.0 <= r["gain_crossover_hz"] <= 100.0  # "tens of Hz"
    assert r["sensitivity_peak"] <= 2.0


def test_too_much_gain_is_unstable():
    # sanity check of loop_margins: beyond the gain margin the loop must be reported unstable
    gm = loop_margins(tracker())["gain_margin"]
    r = loop_margins(tracker(integral_gain=0.25 * gm * 1.05, proportional_gain=0.10 * gm * 1.05))
    assert r["closed_loop_stable"] == 0.0


@pytest.mark.parametrize("gain", [0.1, 0.2, 0.3])
def test_gain_margin_of_an_integrator_loop_is_at_the_phase_crossover(gain):
    """The gain margin is 1/|L| where arg L = -180 deg at f > 0, and scaling the gains by it reaches |1 + L| = 0;
    python-control alone reported a crossover at 0 Hz with GM 0.668 for a stable I loop with k_i = 0.2 (the
    integrator's pole makes L(z = 1) a huge real number of rounding sign)."""
    ft = tracker(kind="I", integral_gain=gain)
    r = loop_margins(ft)
    assert r["closed_loop_stable"] == 1.0 and r["phase_crossover_hz"] > 1.0 and r["gain_margin"] > 1.0
    f = np.linspace(1.0, 499.0, 200001)
    L = frequency_response(loop_transfer_functions(ft)["open_loop"], f)
    i = np.argmin(np.abs(np.angle(L) + np.pi))        # the phase crossover on a fine grid
    assert abs(f[i] - r["phase_crossover_hz"]) < 0.05
    assert r["gain_margin"] == pytest.approx(1.0 / abs(L[i]), rel=1e-3)
    assert loop_margins(tracker(kind="I", integral_gain=gain * r["gain_margin"] * 1.02))["closed_loop_stable"] == 0.0


# ---------------------------------------------------------------------------------------------- closed loop


@pytest.mark.parametrize("f0", [1.0, 30.0])
def test_sinusoid_rejection_matches_sensitivity(f0):
    """1 Hz: the brief's case; 30 Hz (near crossover): sensitive to the loop delay and DL dynamics."""
    t = np.arange(int(6 * FS)) / FS
    amp = 1e-6
    ds = run(two_arm(amp * np.sin(2 * np.pi * f0 * t)))
    s_pred = abs(frequency_response(loop_transfer_functions(tracker())["sensitivity"], f0)[0])
    sel = t >= 2.0  # 4 full periods after the transients
    basis = np.column_stack([np.sin(2 * np.pi * f0 * t[sel]), np.cos(2 * np.pi * f0 * t[sel])])
    coef, *_ = np.linalg.lstsq(basis, ds.residual_opd.values[0, sel], rcond=None)
    assert abs(np.hypot(*coef) / (amp * s_pred) - 1.0) < 0.10
    # sensor-rate (period-mean) residual: the linear model is exact there
    ts = ds.sample_time.values
    sels = ts >= 2.0
    bs = np.column_stack([np.sin(2 * np.pi * f0 * ts[sels]), np.cos(2 * np.pi * f0 * ts[sels])])
    coef_s, *_ = np.linalg.lstsq(bs, ds.sensor_opd_true.values[0, sels], rcond=None)
    x = np.pi * f0 / FS
    amp_mean = amp * abs(np.sin(4 * x) / (4 * np.sin(x)))  # mean of 4 samples per sensor period
    assert abs(np.hypot(*coef_s) / (amp_mean * s_pred) - 1.0) < 1e-3
    if f0 == 1.0:
        assert 0.01 < s_pred < 0.05  # ~ 2 pi f0 / (k_i f_s) for a type-1 loop


def test_constant_offset_driven_to_zero():
    offset = 0.3 * LAMBDA_H
    p = two_arm(np.full(int(3 * FS), offset))
    ds = run(p, acquisition=False)
    r = ds.residual_opd.values[0]
    assert abs(r[0] - offset) < 1e-15  # not pre-positioned: starts at the full offset
    assert np.max(np.abs(r[-int(0.5 * FS):])) < 1e-6 * offset  # integral action
    assert ds.delay_line_opd.values[0, -1] == pytest.approx(-offset, rel=1e-6)
    assert np.max(np.abs(ds.delay_line_piezo_opd.values[0, -int(0.1 * FS):])) < 0.01 * offset  # offloaded
    assert np.all(ds.delay_line_opd.values[1] == 0.0)  # reference arm stays at its model position


def test_acquisition_locks_on_white_light_fringe():
    offset = 2.3 * LAMBDA_H  # beyond the +-lambda/2 capture range of the phase sensor
    p = two_arm(np.full(int(2 * FS), offset))
    locked = run(p, acquisition=True).residual_opd.values[0]
    assert np.max(np.abs(locked)) < 1e-15
    free = run(p, acquisition=False).residual_opd.values[0]
    assert abs(free[-1] - 2.0 * LAMBDA_H) < 1e-6 * LAMBDA_H  # locks on the 2nd fringe


def test_realistic_piston_residual_below_lambda_over_20():
    """Taylor-frozen-flow Kolmogorov differential piston, good conditions.

    Disturbance (assumptions of the test): r0 = 0.125 m at 500 nm (0.8" seeing), wind v = 5 m/s,
    baseline B = 16 m (E0-G0), aperture D = 0.35 m. One-sided PSD W = A f^-8/3 between f1 = 0.2 v/B and
    f2 = 0.3 v/D, continued as f^-2/3 below f1 and f^-17/3 above f2 (Conan et al. 1995 asymptotes
    [unverified]); A from the differential structure function 2 x 6.88 (v tau / r0)^(5/3) (lambda/2pi)^2
    [derived]: A = 6.88 (v/r0)^(5/3) (lambda/2pi)^2 / ((2 pi)^(5/3) * 2.088).
    """
    rng = np.random.default_rng(2024)
    n = int(20 * FS)
    f = np.fft.rfftfreq(n, 1.0 / FS)
    r0, v, b, d, lam0 = 0.125, 5.0, 16.0, 0.35, 0.5e-6
    a = 6.88 * (v / r0) ** (5 / 3) * (lam0 / (2 * np.pi)) ** 2 / ((2 * np.pi) ** (5 / 3) * 2.088)
    f1, f2 = 0.2 * v / b, 0.3 * v / d
    ff = np.maximum(f, f[1])
    w = np.where(ff < f1, a * f1 ** -2.0 * ff ** (-2 / 3),
                 np.where(ff < f2, a * ff ** (-8 / 3), a * f2**3 * ff ** (-17 / 3)))
    w[0] = 0.0
    df = FS / n
    spec = np.sqrt(w * df / 2.0) * (rng.standard_normal(f.size) + 1j * rng.standard_normal(f.size)) * n
    piston = np.fft.irfft(spec, n)
    assert 0.5e-6 < np.std(piston) < 20e-6  # a few-um piston, as seen by VINCI
    ds = run(two_arm(piston))
    resid = ds.residual_opd.values[0]
    rms = np.sqrt(np.mean(resid[int(1 * FS):] ** 2))
    assert rms < LAMBDA_H / 20.0
    # the same number from the linear sensitivity applied to this realisation's spectrum
    s_f = np.ones(f.size)
    band = f <= 500.0
    s_f[band] = np.abs(frequency_response(loop_transfer_functions(tracker())["sensitivity"], f[band]))
    p_f = np.fft.rfft(piston - piston[0])
    pred = np.sqrt(2.0 * np.sum(np.abs(p_f * s_f) ** 2) / n**2)
    assert abs(rms / pred - 1.0) < 0.10


def test_fringe_tracking_off_residual_is_input_differential_piston():
    rng = np.random.default_rng(7)
    p = rng.standard_normal((3, 4003)) * 1e-6  # 3 arms, n_time not a multiple of the period
    sensor = make_sensor()
    ds = simulate_fringe_tracking(p, tracker(sensor, fringe_tracking=False, reference_arm=2),
                                  rng=np.random.default_rng(11))
    assert list(ds.baseline.values) == ["0-2", "1-2"]
    assert np.array_equal(ds.residual_opd.values, p[:2] - p[2])
    assert np.all(ds.delay_line_opd.values == 0.0) and np.all(ds.delay_line_command.values == 0.0)
    assert ds.attrs["fringe_tracking"] == 0
    n_s = 4003 // 4
    means = (p[:2, : n_s * 4] - p[2, : n_s * 4]).reshape(2, n_s, 4).mean(axis=2)
    # open-loop telemetry: same draws as FringeSensor.measure on the period means (+ 1 padded period)
    normal = np.random.default_rng(11).standard_normal((2, n_s + 1))[:, :n_s]
    assert np.allclose(ds.sensor_opd_measured.values, sensor.measure_from_normal(means, normal), rtol=0,
                       atol=1e-15)
    assert ds.sizes["sample"] == n_s


def test_closed_loop_internals_consistent():
    """Noisy closed loop: the fast float loop equals the reference DL and sensor implementations."""
    n = int(1 * FS)
    p = two_arm(0.2e-6 + 0.3e-6 * np.sin(2 * np.pi * 3.0 * np.arange(n) / FS))
    sensor = make_sensor(photons_per_sample=300.0)
    ds = simulate_fringe_tracking(p, tracker(sensor), rng=np.random.default_rng(9))
    dl = delay_line_model(DL, sample_rate_hz=FS)
    cmd = ds.delay_line_command.values[0]
    x0 = steady_state(dl, -p[0, 0])  # acquisition pre-positioning
    ref = control.forced_response(dl, T=np.arange(n) / FS, U=cmd, X0=x0).outputs
    assert np.max(np.abs(ds.delay_line_opd.values[0] - ref[0])) < 1e-12 * np.max(np.abs(ref[0]))
    assert np.max(np.abs(ds.delay_line_piezo_opd.values[0] - ref[1])) < 1e-12 * np.max(np.abs(ref[0]))
    normal = np.random.default_rng(9).standard_normal((1, n // 4))
    expected = sensor.measure_from_normal(ds.sensor_opd_true.values, normal)
    assert np.allclose(ds.sensor_opd_measured.values, expected, rtol=0, atol=1e-15)
    # the command of period k+2 (latency 1) comes from the measurement of period k (PI velocity form)
    u = cmd[::4]
    e = -ds.sensor_opd_measured.values[0]
    du = u[3:] - u[2:-1]  # u[k+2] - u[k+1], k >= 1
    assert np.allclose(du, 0.25 * e[1:-2] + 0.10 * (e[1:-2] - e[:-3]), rtol=0, atol=1e-18)
    assert ds.residual_opd_rms.values[0] < 0.1 * LAMBDA_H
    assert ds.sensor_noise_rms.values[0, 0] == pytest.approx(
        sensor.noise_rms_m(ds.sensor_opd_true.values[0, 0]), rel=1e-12)


def test_wrap_step_locks_on_neighbouring_fringe():
    n = int(2 * FS)
    step = np.where(np.arange(n) >= int(0.5 * FS), 1.0, 0.0)
    big = run(two_arm(0.8 * LAMBDA_H * step)).residual_opd.values[0]
    # measured as -0.2 lambda: the loop pushes the OPD to the next fringe, +1 lambda
    assert abs(big[-1] - LAMBDA_H) < 1e-6 * LAMBDA_H
    assert np.max(big) > 0.8 * LAMBDA_H
    small = run(two_arm(0.4 * LAMBDA_H * step)).residual_opd.values[0]
    assert abs(small[-1]) < 1e-6 * LAMBDA_H  # within +-lambda/2: back on the white-light fringe


def test_dataset_metadata_and_vocabulary(tmp_path):
    p = two_arm(np.full(403, 1e-7))  # n_time not a multiple of the sensor period
    ds = run(p)
    check_metadata(ds)
    assert ds.sizes["time"] == 403 and ds.sizes["sample"] == 100
    write_dataset(ds, tmp_path / "ft.nc", title="fringe tracking")
    back = read_dataset(tmp_path / "ft.nc")
    assert list(back.baseline.values) == ["0-1"]
    assert np.array_equal(back.residual_opd.values, ds.residual_opd.values)
    assert set(ds.dims) <= set(DIMENSIONS)
    for name in ("piston_opd", "delay_line_opd", "delay_line_command", "path_opd"):
        assert ds[name].dims == ("arm", "time") and ds[name].attrs["units"] == "m"
    assert ds.residual_opd.dims == ("baseline", "time")
    assert ds.sensor_opd_measured.dims == ("baseline", "sample")
    assert ds.attrs["fringe_tracking"] == 1 and isinstance(ds.attrs["fringe_tracking"], int)
    assert ds.attrs["sensor_rate_hz"] == 1000.0 and ds.attrs["latency_samples"] == 1
    assert ds.sample_time.values[1] == pytest.approx(1e-3)


# -------------------------------------------------------------------------------------------- errors


def test_error_non_divisible_rates():
    with pytest.raises(ValueError, match=r"sensor\.sample_rate_hz=1500\.0.*simulation_rate_hz=4000\.0"):
        simulate_fringe_tracking(np.zeros((2, 100)), tracker(make_sensor(sample_rate_hz=1500.0), sample_rate_hz=4000.0),
                                 rng=np.random.default_rng(0))


@pytest.mark.parametrize("shape", [(100,), (1, 100), (2, 3), (2, 10, 3)])
def test_error_bad_piston_shape(shape):
    with pytest.raises(ValueError, match=r"piston_opd_m.*" + re_shape(shape)):
        run(np.zeros(shape))


def re_shape(shape) -> str:
    return str(tuple(shape)).replace("(", r"\(").replace(")", r"\)")


def test_error_bad_reference_arm_and_values():
    with pytest.raises(ValueError, match="reference_arm.*2"):
        run(np.zeros((2, 100)), reference_arm=2)
    bad = np.zeros((2, 100))
    bad[0, 5] = np.nan
    with pytest.raises(ValueError, match="piston_opd_m"):
        run(bad)
