"""Multi-rate simulation of the VLTI fringe-tracking loop (FSU -> OPDC -> delay lines), seed paper §3.2.1.

Sign conventions and frame
--------------------------
- Arm ``i`` has the total optical-path excess ``L_i(t) = p_i(t) + d_i(t)`` [m]: ``p_i`` is the
  atmospheric (and any other) piston OPD of arm ``i`` (input), ``d_i`` the delay-line OPD correction of
  arm ``i`` (output of the DL model).
- The geometric delay is tracked by each DL's own model trajectory (carriage sidereal motion) and is
  assumed perfect; it is removed from this frame [assumption]. The caller adds it back (e.g. for the
  FITS OPD column).
- Star topology around ``reference_arm``: the sensor measures baselines ``(i, ref)`` for every arm
  ``i != ref``, ``opd_i = L_i - L_ref``; the reference arm's DL stays at its model position
  (``d_ref = 0``) and the DL of arm ``i`` closes baseline ``(i, ref)``. The baselines are then decoupled:
  each is an independent SISO loop, which is how they are simulated (exact, not an approximation).
- The VINCI scan modulation is applied downstream of the FSU dichroic by VINCI's own scanner: the FSU
  does not see it and it is not part of this loop (the caller adds it).

Timing (multi-rate)
-------------------
Simulation rate ``f_sim`` (``sample_rate_hz``), sensor/controller rate ``f_s`` with integer
``m = f_sim / f_s``; sensor period ``k`` covers simulation samples ``k m ... k m + m - 1``.

1. The DL runs at ``f_sim``; its command is held (ZOH) over each sensor period.
2. The sensor returns the boxcar average of ``opd_i`` over the period, wrapped and noisy
   (:class:`imod.control.fringe_sensor.FringeSensor`).
3. The controller (:func:`imod.control.controller.opd_controller`, error ``e = -measured OPD``) updates
   at ``f_s``; the command computed from period ``k`` is applied over period ``k + 1 + latency_samples``.

This is exactly the linear model of :func:`imod.control.controller.loop_transfer_functions` when noise
and wrapping are inactive. The DL update over one period uses the precomputed block response
(:func:`imod.control.delay_line.block_response`); the DL outputs at every simulation sample are
reconstructed afterwards, vectorised, from the block-start states.

Acquisition
-----------
With ``acquisition=True`` and fringe tracking on, the fringe search / group-delay acquisition is assumed
to have found the white-light fringe before ``t = 0`` [assumption]: each DL starts at equilibrium at
``d_i(0) = -opd_i(0)`` (the negative of the baseline's initial piston OPD, sample 0), the controller
integrator holds that command, so the phase loop locks on the zero-OPD fringe. With
``acquisition=False`` the DLs start at rest at zero and the loop locks on the fringe nearest to the
initial OPD (a multiple of the wavelength away from zero if ``|opd_i(0)| > lambda/2``).
"""

from __future__ import annotations

import math

import numpy as np
import xarray as xr

from imod.control.controller import controller_gains, decimation, loop_margins, opd_controller
from imod.control.delay_line import block_response, delay_line_model, steady_state
from imod.control.fringe_sensor import _V_FLOOR, FringeSensor
from imod.io.netcdf import var

__all__ = ["simulate_fringe_tracking"]


def _validate_piston(piston_opd_m: np.ndarray, m: int) -> np.ndarray:
    piston = np.asarray(piston_opd_m, dtype=float)
    if piston.ndim != 2 or piston.shape[0] < 2:
        raise ValueError(
            f"piston_opd_m must have shape (n_arm >= 2, n_time), got shape {piston.shape}"
        )
    if piston.shape[1] < m:
        raise ValueError(
            f"piston_opd_m must cover at least one sensor period ({m} samples), got shape {piston.shape}"
        )
    if not np.all(np.isfinite(piston)):
        raise ValueError("piston_opd_m contains non-finite values")
    return piston


def _track_baseline(
    pbar: np.ndarray,
    normal: np.ndarray,
    *,
    blk,
    ctrl,
    sensor: FringeSensor,
    latency: int,
    u0: float,
    x0: np.ndarray,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Sensor-rate loop of one baseline with plain floats.

    Parameters
    ----------
    pbar : numpy.ndarray, shape (n_block,)
        Differential piston averaged over each sensor period [m].
    normal : numpy.ndarray, shape (n_block,)
        Standard-normal deviates of the sensor noise [-].

    Returns
    -------
    x_start : numpy.ndarray, shape (n_block, 3)
        DL state at the start of each sensor period.
    u_blocks : numpy.ndarray, shape (n_block,)
        DL command held over each period [m].
    measured : numpy.ndarray, shape (n_block,)
        Sensor output of each period [m].
    """
    (a00, a01, a02), (a10, a11, a12), (a20, a21, a22) = blk.a_block.tolist()
    b0, b1, b2 = blk.b_block.tolist()
    c0, c1, c2 = blk.c_mean[0].tolist()
    dm = float(blk.d_mean[0])
    ac, bc, cc, dc = (float(np.asarray(v).item()) for v in (ctrl.A, ctrl.B, ctrl.C, ctrl.D))
    lam = float(sensor.wavelength_m)
    kph = 2.0 * math.pi / lam
    kopd = lam / (2.0 * math.pi)
    pi, twopi = math.pi, 2.0 * math.pi
    noisy = not sensor.noise_free
    if noisy:
        pdsig = math.pi * sensor.wavenumber_width_per_m
        vis = float(sensor.visibility)
        vmin = _V_FLOOR * vis
        sig_num = sensor._noise_numerator() / float(sensor.photons_per_sample)
    sin = math.sin

    n = pbar.size
    u_cmd = [float(u0)] * (n + 1 + latency)
    xs0, xs1, xs2, meas = [0.0] * n, [0.0] * n, [0.0] * n, [0.0] * n
    x0_, x1_, x2_ = (float(v) for v in x0)
    xc = float(u0) / cc  # integrator holds the initial command with zero error
    pb = pbar.tolist()
    zz = normal.tolist()
    for k in range(n):
        u = u_cmd[k]
        y = c0 * x0_ + c1 * x1_ + c2 * x2_ + dm * u + pb[k]
        if noisy:
            t = pdsig * y
            v = vis * abs(sin(t) / t) if t != 0.0 else vis
            if v < vmin:
                v = vmin
            ph = kph * y + sig_num / v * zz[k]
        else:
            ph = kph * y
        mk = (pi - (pi - ph) % twopi) * kopd
        e = -mk
        u_cmd[k + 1 + latency] = cc * xc + dc * e
        xc = ac * xc + bc * e
        meas[k] = mk
        xs0[k] = x0_
        xs1[k] = x1_
        xs2[k] = x2_
        x0_, x1_, x2_ = (
            a00 * x0_ + a01 * x1_ + a02 * x2_ + b0 * u,
            a10 * x0_ + a11 * x1_ + a12 * x2_ + b1 * u,
            a20 * x0_ + a21 * x1_ + a22 * x2_ + b2 * u,
        )
    x_start = np.column_stack((xs0, xs1, xs2))
    return x_start, np.asarray(u_cmd[:n]), np.asarray(meas)


def simulate_fringe_tracking(
    piston_opd_m: np.ndarray,
    *,
    sample_rate_hz: float,
    fringe_tracking: bool,
    sensor: FringeSensor,
    rng: np.random.Generator,
    reference_arm: int = 1,
    kind: str = "PI",
    integral_gain: float | None = None,
    proportional_gain: float | None = None,
    piezo_frequency_hz: float = 300.0,
    piezo_damping: float = 0.7,
    carriage_bandwidth_hz: float = 2.0,
    opd_per_displacement: float = 2.0,
    acquisition: bool = True,
    start_time_s: float = 0.0,
) -> xr.Dataset:
    """Simulate the fringe-tracking loop of ``n_arm`` arms (star topology) at the simulation rate.

    See the module docstring for sign conventions, frame, timing and acquisition.

    Parameters
    ----------
    piston_opd_m : array_like, shape (n_arm, n_time)
        Piston OPD ``p_i`` of each arm at the simulation rate [m]; ``n_arm >= 2``, ``n_time`` at least
        one sensor period.
    sample_rate_hz : float
        Simulation rate [Hz]; ``sensor.sample_rate_hz`` must divide it.
    fringe_tracking : bool
        Close the loop. ``False``: DL commands are 0 (the DLs follow only their geometric model, removed
        here) and the sensor still records measurements (open-loop telemetry).
    sensor : FringeSensor
        Fringe sensor (rate, latency, wavelength, noise).
    rng : numpy.random.Generator
        Source of the sensor noise (``n_baseline x n_period`` standard normals, drawn once).
    reference_arm : int
        Index (0-based) of the reference arm of the star topology.
    kind, integral_gain, proportional_gain
        Controller, see :func:`imod.control.controller.opd_controller` (defaults there).
    piezo_frequency_hz, piezo_damping, carriage_bandwidth_hz, opd_per_displacement
        DL model, see :func:`imod.control.delay_line.delay_line_model` (same DL for every arm).
    acquisition : bool
        Start locked on the white-light fringe (see module docstring); only used with fringe tracking.
    start_time_s : float
        Time of the first sample [s].

    Returns
    -------
    xarray.Dataset
        Dimensions ``arm`` (n_arm), ``time`` (n_time), ``baseline`` (n_arm - 1, labels ``"i-ref"``),
        ``sample`` (complete sensor periods, ``n_time // m``). Variables [m]: ``piston_opd``,
        ``delay_line_opd``, ``delay_line_piezo_opd``, ``delay_line_command`` (held command applied at
        each simulation sample), ``path_opd`` = p + d (arm, time); ``residual_opd`` = L_i - L_ref
        (baseline, time); ``sensor_opd_true`` (period-mean residual), ``sensor_opd_measured``,
        ``sensor_noise_rms`` (baseline, sample); ``residual_opd_rms`` (baseline). Coordinate
        ``sample_time`` [s] is the start of each sensor period's integration. Attributes: rates, gains,
        latency, ``fringe_tracking`` / ``acquisition`` as 0/1, loop margins, ``residual_opd_rms_m``.

    Raises
    ------
    ValueError
        Non-divisible rates, wrong ``piston_opd_m`` shape or non-finite values, bad ``reference_arm``.
    """
    if not isinstance(sensor, FringeSensor):
        raise ValueError(f"sensor must be a FringeSensor, got {type(sensor).__name__}")
    if not isinstance(rng, np.random.Generator):
        raise ValueError(f"rng must be a numpy.random.Generator, got {type(rng).__name__}")
    fs = float(sample_rate_hz)
    m = decimation(fs, sensor.sample_rate_hz, simulation_name="sample_rate_hz",
                   sensor_name="sensor.sample_rate_hz")
    piston = _validate_piston(piston_opd_m, m)
    n_arm, n_time = piston.shape
    if (isinstance(reference_arm, bool) or int(reference_arm) != reference_arm
            or not 0 <= reference_arm < n_arm):
        raise ValueError(f"reference_arm must be an integer in [0, {n_arm}), got {reference_arm!r}")
    ref = int(reference_arm)
    ki, kp = controller_gains(kind, integral_gain, proportional_gain)
    latency = int(sensor.latency_samples)
    fringe_tracking = bool(fringe_tracking)
    acquisition = bool(acquisition)

    dl_kw = dict(piezo_frequency_hz=piezo_frequency_hz, piezo_damping=piezo_damping,
                 carriage_bandwidth_hz=carriage_bandwidth_hz, opd_per_displacement=opd_per_displacement)
    dl = delay_line_model(sample_rate_hz=fs, **dl_kw)
    blk = block_response(dl, m)
    ctrl = opd_controller(sample_rate_hz=sensor.sample_rate_hz, kind=kind, integral_gain=ki,
                          proportional_gain=kp)

    arms_ctrl = [i for i in range(n_arm) if i != ref]
    n_base = len(arms_ctrl)
    n_block = -(-n_time // m)
    n_pad = n_block * m
    n_complete = n_time // m
    padded = np.concatenate([piston, np.repeat(piston[:, -1:], n_pad - n_time, axis=1)], axis=1)
    diff = padded[arms_ctrl] - padded[ref]  # (n_base, n_pad): opd_i without DL
    pbar = diff.reshape(n_base, n_block, m).mean(axis=2)
    normal = rng.standard_normal((n_base, n_block))

    dl_opd = np.zeros((n_arm, n_pad))
    dl_piezo = np.zeros((n_arm, n_pad))
    dl_cmd = np.zeros((n_arm, n_pad))
    measured = np.empty((n_base, n_block))
    if fringe_tracking:
        for j, arm in enumerate(arms_ctrl):
            u0 = -diff[j, 0] if acquisition else 0.0
            x0 = steady_state(dl, u0)
            x_start, u_blocks, measured[j] = _track_baseline(
                pbar[j], normal[j], blk=blk, ctrl=ctrl, sensor=sensor, latency=latency, u0=u0, x0=x0
            )
            y = blk.outputs(x_start, u_blocks)
            dl_opd[arm], dl_piezo[arm] = y[0], y[1]
            dl_cmd[arm] = np.repeat(u_blocks, m)
        residual = diff + dl_opd[arms_ctrl]
        true_mean = residual.reshape(n_base, n_block, m).mean(axis=2)
    else:
        residual = diff
        true_mean = pbar
        measured = sensor.measure_from_normal(pbar, normal)

    sl = slice(0, n_time)
    piston_out = piston
    dl_opd, dl_piezo, dl_cmd, residual = dl_opd[:, sl], dl_piezo[:, sl], dl_cmd[:, sl], residual[:, sl]
    true_mean = true_mean[:, :n_complete]
    measured = measured[:, :n_complete]
    noise_rms = sensor.noise_rms_m(true_mean)
    rms = np.sqrt(np.mean(residual**2, axis=1))
    labels = [f"{i}-{ref}" for i in arms_ctrl]
    margins = loop_margins(simulation_rate_hz=fs, sensor_rate_hz=sensor.sample_rate_hz,
                           latency_samples=latency, kind=kind, integral_gain=ki, proportional_gain=kp,
                           **dl_kw)

    t = float(start_time_s) + np.arange(n_time) / fs
    ts = float(start_time_s) + np.arange(n_complete) * m / fs
    coords = {
        "time": var(t, "time", "s", "time"),
        "arm": var(np.arange(n_arm), "arm", "1", "interferometer arm index (0-based)"),
        "baseline": xr.Variable("baseline", np.array(labels, dtype=object),
                                attrs={"long_name": "baseline 'i-ref' (arm i against the reference arm)"}),
        "baseline_arm": var(np.array(arms_ctrl), "baseline", "1", "controlled arm i of the baseline"),
        "sample": var(np.arange(n_complete), "sample", "1", "sensor sample index"),
        "sample_time": var(ts, "sample", "s", "start time of the sensor sample integration",
                           comment=f"integration over [t, t + {m / fs!r} s); the command derived from it is "
                                   f"applied from t + {(1 + latency) * m / fs!r} s"),
    }
    data = {
        "piston_opd": var(piston_out, ("arm", "time"), "m", "piston OPD p_i of each arm (input)"),
        "delay_line_opd": var(dl_opd, ("arm", "time"), "m",
                              "delay-line OPD correction d_i (fringe tracking)"),
        "delay_line_piezo_opd": var(dl_piezo, ("arm", "time"), "m", "piezo fine-stage share of d_i"),
        "delay_line_command": var(dl_cmd, ("arm", "time"), "m",
                                  "OPD command applied to the delay line (held over each sensor period)"),
        "path_opd": var(piston_out + dl_opd, ("arm", "time"), "m",
                        "total optical-path excess L_i = p_i + d_i"),
        "residual_opd": var(residual, ("baseline", "time"), "m", "residual OPD L_i - L_ref"),
        "sensor_opd_true": var(true_mean, ("baseline", "sample"), "m",
                               "residual OPD averaged over the sensor sample (sensor input)"),
        "sensor_opd_measured": var(measured, ("baseline", "sample"), "m",
                                   "fringe-sensor OPD measurement (noisy, wrapped to (-lambda/2, lambda/2])"),
        "sensor_noise_rms": var(noise_rms, ("baseline", "sample"), "m", "fringe-sensor OPD noise rms"),
        "residual_opd_rms": var(rms, "baseline", "m", "rms of the residual OPD over the run"),
    }
    attrs = {
        "simulation_rate_hz": fs,
        "sensor_rate_hz": float(sensor.sample_rate_hz),
        "decimation": m,
        "latency_samples": latency,
        "fringe_tracking": int(fringe_tracking),
        "acquisition": int(acquisition and fringe_tracking),
        "reference_arm": ref,
        "controller_kind": kind,
        "integral_gain": ki,
        "proportional_gain": kp,
        "sensor_wavelength_m": float(sensor.wavelength_m),
        "sensor_bandwidth_m": float(sensor.bandwidth_m),
        "sensor_photons_per_sample": float(sensor.photons_per_sample),
        "sensor_visibility": float(sensor.visibility),
        "sensor_read_noise_e": float(sensor.read_noise_e),
        "sensor_n_pixels": int(sensor.n_pixels),
        **{k: float(v) for k, v in dl_kw.items()},
        "phase_margin_deg": margins["phase_margin_deg"],
        "gain_margin_db": margins["gain_margin_db"],
        "gain_crossover_hz": margins["gain_crossover_hz"],
        "closed_loop_bandwidth_hz": margins["closed_loop_bandwidth_hz"],
        "residual_opd_rms_m": rms,
        "sign_convention": "L_i = p_i + d_i; residual_opd = L_i - L_ref; d_ref = 0; "
                           "controller error = -measured OPD",
        "frame": "geometric delay removed (tracked by the DL model trajectory); VINCI scan not included",
    }
    return xr.Dataset(data_vars=data, coords=coords, attrs=attrs)


def add_scan_modulation(ds: xr.Dataset, *, arm: int, peak_to_valley_m: float, period_s: float,
                        piezo_frequency_hz: float = 300.0, piezo_damping: float = 0.7,
                        carriage_bandwidth_hz: float = 2.0) -> xr.Dataset:
    """Add an OPD scan-modulation command (sawtooth) on one arm's delay line to a fringe-tracking result.

    The command s(t) is fed forward to the delay line and, as the OPD controller's set-point, to the loop: the
    controller knows the commanded modulation and its DL response m = G_DL(s), so the sensed error relative to
    the set-point is unchanged and, the loop being linear in its error (wrapping acts on that error), the result
    is the exact superposition ``delay_line_opd[arm] += m``, ``path_opd[arm] += m``; ``residual_opd`` (relative to
    the set-point) is unchanged. Adds ``scan_modulation_command`` and ``scan_modulation_opd`` (arm, time) [m].

    Parameters
    ----------
    ds : xarray.Dataset
        :func:`simulate_fringe_tracking` output (``time``, ``arm``; ``attrs["simulation_rate_hz"]``).
    arm : int
        Arm whose delay line scans.
    peak_to_valley_m, period_s : float
        Sawtooth OPD amplitude [m] and period [s] (linear ramp from -pv/2 to +pv/2, then fly-back).
    piezo_frequency_hz, piezo_damping, carriage_bandwidth_hz : float
        The DL model (:func:`imod.control.delay_line.delay_line_model`).
    """
    from scipy.signal import lfilter, ss2tf

    n_arm = ds.sizes["arm"]
    if not 0 <= int(arm) < n_arm:
        raise ValueError(f"scan modulation arm = {arm}: expected 0 <= arm < {n_arm}")
    if peak_to_valley_m < 0 or period_s <= 0:
        raise ValueError(f"scan modulation: peak_to_valley_m = {peak_to_valley_m} must be >= 0 and period_s = "
                         f"{period_s} > 0")
    fs = float(ds.attrs["simulation_rate_hz"])
    t = np.arange(ds.sizes["time"]) / fs
    s = peak_to_valley_m * (np.mod(t / period_s, 1.0) - 0.5)
    dl = delay_line_model(sample_rate_hz=fs, piezo_frequency_hz=piezo_frequency_hz, piezo_damping=piezo_damping,
                          carriage_bandwidth_hz=carriage_bandwidth_hz)
    num, den = ss2tf(np.asarray(dl.A), np.asarray(dl.B), np.asarray(dl.C)[:1], np.asarray(dl.D)[:1])
    m = lfilter(num[0], den, s)
    cmd = np.zeros((n_arm, t.size))
    mod = np.zeros((n_arm, t.size))
    cmd[arm], mod[arm] = s, m
    out = ds.copy()
    out["delay_line_opd"] = out["delay_line_opd"] + mod
    out["path_opd"] = out["path_opd"] + mod
    for key in ("delay_line_opd", "path_opd"):
        out[key].attrs = dict(ds[key].attrs)
    out["scan_modulation_command"] = var(cmd, ("arm", "time"), "m", "OPD scan-modulation command (sawtooth)")
    out["scan_modulation_opd"] = var(mod, ("arm", "time"), "m", "DL response to the scan-modulation command")
    out.attrs.update(scan_modulation_arm=int(arm), scan_modulation_peak_to_valley_m=float(peak_to_valley_m),
                     scan_modulation_period_s=float(period_s))
    return out
