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

The sensor-rate loop has two implementations (``method`` of :func:`simulate_fringe_tracking`), equal to
rounding (relative 1e-9 or better on every output, tested in ``tests/unit/test_control_loop_filter.py``):

- ``"step"``, the reference (:func:`_track_baseline`): the recursion above period by period, plain floats,
  one baseline after the other.
- ``"filter"`` (default, :func:`_track_filter`): write the measurement ``m_k = y_k + r_k`` (``y_k`` the
  period-mean residual OPD, ``r_k`` the sensor noise plus the wrap offset, a multiple of the wavelength).
  For a given ``r`` the loop is linear and time-invariant, so its state space (DL block state, controller
  integrator, queue of the ``1 + latency`` pending commands) is turned into transfer functions and run over
  the whole record with ``scipy.signal.lfilter``, all baselines at once. ``r`` is found by a fixed-point
  (Picard) iteration ``r <- F(y(r)) - y(r)`` with ``F`` the sensor formula (same float operations as the
  reference): noise scaling ``1/V(y)`` depends on ``y`` only weakly and wraps are causal, so the realistic
  cases converge in 1-7 iterations (criterion ``max_k |dr| <= 1e-13 (lambda + max|pbar| + |u0|)``, hence
  identical wraps). After a fringe jump the next guess holds the new fringe; a baseline that has not
  converged after ``_FILTER_MAX_ITER`` (30) iterations, or whose wraps progress too slowly to get there (a
  loop that keeps slipping fringes), is recomputed with ``"step"``; an unconverged result is never
  returned. ``ds.attrs["ft_method_used"]`` says which implementation produced each baseline. For 8 arms,
  40 000 samples at 4 kHz, a 1 kHz sensor with realistic noise and a locked loop, the whole call takes
  ~20 ms with ``"filter"`` (3 iterations) against ~65 ms with ``"step"`` (2-core development machine); a
  loop that keeps slipping fringes costs ``"filter"`` ~25 % more than ``"step"`` (iterations, then fallback).

Single-mode flux and loss of lock
---------------------------------
With ``arm_photons`` (photo-electrons per sensor sample of each arm: its full-aperture flux times its fibre
coupling ``eta_i(t)``, :mod:`imod.control.injection`) the phase noise of baseline ``(i, ref)`` in sample ``k`` is
``sqrt(2 (N_i + N_ref + n_pix sigma_ron^2)) / (V_eff 2 sqrt(N_i N_ref))`` and its fringe S/N ``1/sigma_phi`` at
zero OPD (:func:`imod.control.fringe_sensor.fringe_snr`); without it both beams carry half of the sensor's
constant ``photons_per_sample`` (the former model, bitwise). The lock state per sample follows from the S/N
alone (:func:`imod.control.fringe_sensor.lock_state`: lost at the first sample below
``sensor.lock_threshold_snr``, regained after ``sensor.relock_time_s`` above it), so it is known before the loop
runs. While unlocked the controller holds its command and its integrator (no integration of the noise): the
command computed from period ``k`` is the one computed from period ``k - 1``; on re-lock the velocity-form
controller restarts from its held integrator with ``e_{k-1} = 0``. No fringe search or group-delay
re-acquisition is modelled: on re-lock the phase loop closes on the fringe nearest to the current OPD. The
``"filter"`` path is used for the baselines locked throughout (the loop is then time-invariant); a baseline that
is unlocked in any sample is simulated with ``"step"`` (so both paths agree wherever both run).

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

import functools
import math
from dataclasses import dataclass
from typing import ClassVar, NamedTuple

import numpy as np
import xarray as xr

from imod.config.params import ConfigParams, check
from imod.control.controller import FringeTracker, loop_margins, opd_controller
from imod.control.delay_line import DelayLine, block_response, delay_line_model, steady_state
from imod.control.fringe_sensor import _SIG_MAX, _V_FLOOR, FringeSensor, lock_state
from imod.io.netcdf import var
from imod.progress import Progress

__all__ = ["ScanModulation", "add_scan_modulation", "simulate_fringe_tracking"]


@functools.lru_cache(maxsize=32)
def _loop_models(ft: FringeTracker) -> tuple:
    """DL model, its block response, the controller and the loop margins (cached: pure functions of ``ft``; the
    returned objects are shared and must not be modified).

    Returns
    -------
    tuple
        ``(dl, blk, ctrl, margins)``: :func:`imod.control.delay_line.delay_line_model` at the simulation rate,
        :func:`imod.control.delay_line.block_response` over ``m`` steps, :func:`imod.control.controller.
        opd_controller` at the sensor rate and the four margins used in the attributes (dict of floats).
    """
    fs = float(ft.simulation_rate_hz)
    dl = delay_line_model(ft.delay_line, sample_rate_hz=fs)
    blk = block_response(dl, ft.decimation)
    ctrl = opd_controller(ft.controller, sample_rate_hz=ft.sensor_rate_hz)
    mg = loop_margins(ft)
    keys = ("phase_margin_deg", "gain_margin_db", "gain_crossover_hz", "closed_loop_bandwidth_hz")
    return dl, blk, ctrl, {k: mg[k] for k in keys}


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


def _period_mean(a: np.ndarray, m: int) -> np.ndarray:
    """Mean over consecutive groups of ``m`` samples along the last axis: ``a.reshape(..., -1, m).mean(-1)``.

    For ``m < 8`` a sequential sum of the strided slices (faster, bitwise the same as the reshape-mean),
    otherwise the reshape-mean itself.

    Parameters
    ----------
    a : numpy.ndarray, shape (n, n_block * m)

    Returns
    -------
    numpy.ndarray, shape (n, n_block)
    """
    if m >= 8:
        return a.reshape(a.shape[0], -1, m).mean(axis=2)
    out = a[:, 0::m].copy()
    for i in range(1, m):
        out += a[:, i::m]
    out /= m
    return out


def _controller_scalars(ctrl) -> tuple[float, float, float, float]:
    """``(A, B, C, D)`` of the one-state SISO controller as floats."""
    return tuple(float(np.asarray(v).item()) for v in (ctrl.A, ctrl.B, ctrl.C, ctrl.D))


def _sensor_constants(sensor: FringeSensor) -> tuple[float, float, bool, float, float, float, float]:
    """Constants of the sensor model shared by both loop implementations (same float values).

    Returns
    -------
    tuple
        ``kph = 2 pi / lambda`` [rad/m], ``kopd = lambda / (2 pi)`` [m/rad], ``noisy``, ``pdsig = pi Delta
        sigma`` [rad/m], visibility ``vis`` [-], floor ``vmin = _V_FLOOR vis`` [-] and ``sig_num`` [rad] (phase
        noise rms times the effective visibility).
    """
    lam = float(sensor.wavelength_m)
    kph = 2.0 * math.pi / lam
    kopd = lam / (2.0 * math.pi)
    noisy = not sensor.noise_free
    pdsig = math.pi * sensor.wavenumber_width_per_m
    vis = float(sensor.visibility)
    vmin = _V_FLOOR * vis
    sig_num = sensor._noise_numerator() / float(sensor.photons_per_sample) if noisy else 0.0
    return kph, kopd, noisy, pdsig, vis, vmin, sig_num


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
    sig_num_k: np.ndarray | None = None,
    locked: np.ndarray | None = None,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Sensor-rate loop of one baseline with plain floats.

    Parameters
    ----------
    pbar : numpy.ndarray, shape (n_block,)
        Differential piston averaged over each sensor period [m].
    normal : numpy.ndarray, shape (n_block,)
        Standard-normal deviates of the sensor noise [-].
    sig_num_k : numpy.ndarray, shape (n_block,), optional
        Phase-noise rms times the effective visibility per period [rad] (single-mode flux); None: the sensor's
        constant (:func:`_sensor_constants`).
    locked : numpy.ndarray of bool, shape (n_block,), optional
        Lock state per period; unlocked: the controller holds its command and integrator. None: locked.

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
    ac, bc, cc, dc = _controller_scalars(ctrl)
    kph, kopd, noisy, pdsig, vis, vmin, sig_num = _sensor_constants(sensor)
    pi, twopi = math.pi, 2.0 * math.pi
    sin = math.sin

    n = pbar.size
    u_cmd = [float(u0)] * (n + 1 + latency)
    xs0, xs1, xs2, meas = [0.0] * n, [0.0] * n, [0.0] * n, [0.0] * n
    x0_, x1_, x2_ = (float(v) for v in x0)
    xc = float(u0) / cc  # integrator holds the initial command with zero error
    pb = pbar.tolist()
    zz = normal.tolist()
    sg = [sig_num] * n if sig_num_k is None else np.asarray(sig_num_k, dtype=float).tolist()
    lk = [True] * n if locked is None else np.asarray(locked, dtype=bool).tolist()
    for k in range(n):
        u = u_cmd[k]
        y = c0 * x0_ + c1 * x1_ + c2 * x2_ + dm * u + pb[k]
        if noisy:
            t = pdsig * y
            v = vis * abs(sin(t) / t) if t != 0.0 else vis
            if v < vmin:
                v = vmin
            ph = kph * y + sg[k] / v * zz[k]
        else:
            ph = kph * y
        mk = (pi - (pi - ph) % twopi) * kopd
        if lk[k]:
            e = -mk
            u_cmd[k + 1 + latency] = cc * xc + dc * e
            xc = ac * xc + bc * e
        else:                               # unlocked: hold the last command, no integration
            u_cmd[k + 1 + latency] = u_cmd[k + latency]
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


# ------------------------------------------------------------------------------------ whole-record fast path

_FILTER_MAX_ITER = 30  # fixed-point iterations before a baseline falls back to _track_baseline
_FILTER_RTOL = 1e-13  # convergence: max |r_new - r| <= _FILTER_RTOL * (lambda + max|pbar| + |z0|)
_FILTER_STALL_ITER = 5  # from this iteration on, give up early when the wraps' progress extrapolates too slow
_METHODS = ("filter", "step")


def _closed_loop_filters(blk, ctrl, latency: int) -> tuple[np.ndarray, np.ndarray]:
    """Transfer functions of the closed sensor-rate recursion of :func:`_track_baseline` (linear part).

    State ``s_k = [x_k (3, DL block state), xc_k (controller), u_k, u_{k+1}, ..., u_{k+latency}]`` (the command
    queue; ``u_k`` is applied over period ``k``); input ``w_k``, the loop signal that enters the error as
    ``e_k = -(z_k + w_k)`` with ``z_k = c_mean x_k + d_mean u_k`` the period-mean DL OPD. Outputs ``[z_k, u_k,
    x_k (3)]``. The numerators come from the Markov parameters ``C A^(j-1) B`` (structural leading zeros exact:
    ``z`` and ``u`` react to ``w`` after ``1 + latency`` periods, ``x`` after ``2 + latency``), the common
    denominator is the characteristic polynomial of the closed-loop matrix.

    Returns
    -------
    num : numpy.ndarray, shape (5, n + 1)
        Numerators (coefficients of ``z^-j``), rows ``z, u, x0, x1, x2``; ``n = 5 + latency``.
    den : numpy.ndarray, shape (n + 1,)
        Denominator, ``den[0] = 1``.
    """
    a_b, b_b = blk.a_block, blk.b_block
    c, dm = blk.c_mean[0], float(blk.d_mean[0])
    ac, bc, cc, dc = _controller_scalars(ctrl)
    lat = int(latency)
    n = 5 + lat
    iu, inew = 4, 4 + lat                  # u_k (applied now), u_{k+1+latency} (computed now)
    a = np.zeros((n, n))
    b = np.zeros(n)
    a[:3, :3] = a_b
    a[:3, iu] = b_b                         # x_{k+1} = A_b x_k + b_b u_k
    a[3, :3] = -bc * c                      # xc_{k+1} = ac xc_k + bc e_k
    a[3, 3] = ac
    a[3, iu] += -bc * dm
    b[3] = -bc
    for i in range(lat):                    # queue shift u_{k+1+i} -> position i
        a[iu + i, iu + i + 1] = 1.0
    a[inew, :3] += -dc * c                  # u_{k+1+latency} = cc xc_k + dc e_k
    a[inew, 3] += cc
    a[inew, iu] += -dc * dm
    b[inew] = -dc
    cmat = np.zeros((5, n))
    cmat[0, :3], cmat[0, iu] = c, dm
    cmat[1, iu] = 1.0
    cmat[2:, :3] = np.eye(3)
    den = np.real(np.poly(a))
    markov = np.zeros((5, n + 1))           # h_0 = 0 (no feedthrough), h_j = C A^(j-1) B
    v = b.copy()
    for j in range(1, n + 1):
        markov[:, j] = cmat @ v
        v = a @ v
    num = np.zeros((5, n + 1))
    for i in range(n + 1):                  # N = den * H truncated to degree n (Cayley-Hamilton: exact)
        num[:, i] = markov[:, i::-1] @ den[:i + 1]
    return num, den


def _measure_filter(y: np.ndarray, normal: np.ndarray, consts, sig_num_k: np.ndarray | None = None
                    ) -> tuple[np.ndarray, np.ndarray]:
    """Vectorised sensor output of :func:`_track_baseline` (same formula and float operations).

    ``sig_num_k`` (shape of ``y``), when given, replaces the constant ``sig_num`` of ``consts`` per period.

    Returns
    -------
    measured : numpy.ndarray, same shape as ``y``
        Wrapped, noisy measurement [m].
    wrap : numpy.ndarray, same shape as ``y``
        Phase removed by the wrapping, ``2 pi n`` with integer ``n`` (to rounding) [rad].
    """
    kph, kopd, noisy, pdsig, vis, vmin, sig_num = consts
    if sig_num_k is not None:
        sig_num = sig_num_k
    twopi = 2.0 * math.pi
    ph = kph * y
    if noisy:
        t = pdsig * y
        v = np.sin(t)
        with np.errstate(invalid="ignore", divide="ignore"):
            v /= t
        np.abs(v, out=v)
        v *= vis
        v[t == 0.0] = vis
        np.maximum(v, vmin, out=v)
        np.divide(sig_num, v, out=v)
        v *= normal
        ph += v
    ph_w = math.pi - ph                     # (pi - ph) % 2 pi, computed only where it is not the identity
    out = (ph_w < 0.0) | (ph_w >= twopi)
    if out.any():
        ph_w[out] %= twopi
    np.subtract(math.pi, ph_w, out=ph_w)
    ph -= ph_w
    ph_w *= kopd
    return ph_w, ph


def _hold_new_fringe(r: np.ndarray, dr: np.ndarray, wrap: np.ndarray, lam: float, latency: int) -> np.ndarray:
    """Next fixed-point guess after a wrap change (in place); first period of the change per baseline.

    The first period ``k_w`` where the wrap offset changed (``|dr| > lambda/2``) is exact (causality). When the
    change lasts longer than the loop delay (``> 1 + latency`` periods: a fringe jump, not a one-period noise
    wrap) the loop most likely locks on that new fringe ``n(k_w)``, so the wrap offset of all later periods of
    ``r`` is set to ``-n(k_w) lambda`` (noise part kept). A guess only (convergence is checked on the plain
    fixed point), it saves about one iteration per loop delay of the transient.

    Parameters
    ----------
    r : numpy.ndarray, shape (n_act, n_block)
        Next guess of the measurement offsets (modified in place) [m].
    dr : numpy.ndarray, shape (n_act, n_block)
        Change of ``r`` in the last iteration [m].
    wrap : numpy.ndarray, shape (n_act, n_block)
        Wrap phase ``2 pi n`` of ``r`` (:func:`_measure_filter`) [rad].
    lam : float
        Wavelength [m].
    latency : int
        Sensor latency [periods].

    Returns
    -------
    numpy.ndarray of int, shape (n_act,)
        ``k_w`` per baseline, ``n_block`` where no wrap changed.
    """
    n_block = r.shape[1]
    wrapped = np.abs(dr) > 0.5 * lam
    has = wrapped.any(axis=1)
    k_w = np.where(has, np.argmax(wrapped, axis=1), n_block)
    for i in np.flatnonzero(has):
        k = k_w[i]
        jump = lam * round(dr[i, k] / lam)
        same = np.abs(dr[i, k:] - jump) < 0.25 * lam
        run = int(np.argmin(same)) if not same.all() else same.size
        if run > 1 + latency and k + run < n_block:
            n = np.rint(wrap[i, k:] / (2.0 * math.pi))
            r[i, k:] += (n - n[0]) * lam
    return k_w


def _track_filter(
    pbar: np.ndarray,
    normal: np.ndarray,
    *,
    blk,
    ctrl,
    sensor: FringeSensor,
    latency: int,
    u0: np.ndarray,
    x0: np.ndarray,
    sig_num_k: np.ndarray | None = None,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Sensor-rate loop of all baselines at once: linear filters over the whole record + fixed-point iteration.

    Writing the measurement as ``m_k = y_k + r_k`` (``y_k`` the period-mean residual OPD, ``r_k`` the sensor
    noise and the wrap offset, a multiple of the wavelength), the recursion of :func:`_track_baseline` is linear
    for a given ``r``: ``y = pbar + z``, ``z = z0 + H_z(w)`` with the loop signal ``w = pbar + r + z0``
    (:func:`_closed_loop_filters`, ``scipy.signal.lfilter`` along time). The loop starts at its equilibrium
    (``x0`` is the DL equilibrium for the held command ``u0``, the integrator holds ``u0``, every queued command
    is ``u0``; ``z0 = c_mean x0 + d_mean u0 = u0``), so the initial-condition response is the constant
    ``(z0, u0, x0)`` and ``H`` acts from zero state. ``r`` is found by Picard iteration ``r <- F(y(r)) - y(r)``,
    ``F`` the sensor formula of :func:`_track_baseline`, starting from ``r = F(y) - y`` for ``y`` exact over
    the first ``1 + latency`` periods (no command change yet) and at the fringe nearest to the initial OPD
    afterwards; a baseline has converged when ``max_k |r_new - r| <= _FILTER_RTOL (lambda + max|pbar| + |z0|)``
    (so the wraps are identical). The loop being causal and ``F`` depending on ``y`` only weakly (the coherence
    envelope of the noise rms) besides the wraps, a few iterations suffice; each one makes at least
    ``1 + latency`` more periods exact, and after a fringe jump the next guess holds the new fringe
    (:func:`_hold_new_fringe`). From iteration ``_FILTER_STALL_ITER`` on, a baseline whose wraps changed in
    each of the last ``_FILTER_STALL_ITER`` iterations, with the first change advancing so slowly that,
    extrapolated, it would not reach the end of the record within ``_FILTER_MAX_ITER`` iterations (a loop
    that keeps slipping fringes), is given up at once.

    Parameters
    ----------
    pbar : numpy.ndarray, shape (n_base, n_block)
        Differential piston averaged over each sensor period [m].
    normal : numpy.ndarray, shape (n_base, n_block)
        Standard-normal deviates of the sensor noise [-].
    blk, ctrl, sensor, latency
        As :func:`_track_baseline`.
    u0 : numpy.ndarray, shape (n_base,)
        Initial (held and queued) command [m].
    x0 : numpy.ndarray, shape (n_base, 3)
        Initial DL state, ``steady_state(dl, u0)``.
    sig_num_k : numpy.ndarray, shape (n_base, n_block), optional
        Per-period noise numerator (single-mode flux, as :func:`_track_baseline`); None: the sensor's constant.

    Returns
    -------
    x_start : numpy.ndarray, shape (n_base, n_block, 3)
        DL state at the start of each sensor period (undefined where not converged).
    u_blocks : numpy.ndarray, shape (n_base, n_block)
        DL command held over each period [m].
    measured : numpy.ndarray, shape (n_base, n_block)
        Sensor output of each period [m].
    iterations : numpy.ndarray of int, shape (n_base,)
        Fixed-point iterations (linear-filter runs) used; ``-1`` where a baseline did not converge (within
        ``_FILTER_MAX_ITER``, given up early, or non-finite: an unstable loop); its outputs must then be
        recomputed with :func:`_track_baseline`.
    """
    from scipy.signal import lfilter

    pbar = np.asarray(pbar, dtype=float)
    n_base, n_block = pbar.shape
    num, den = _closed_loop_filters(blk, ctrl, latency)
    consts = _sensor_constants(sensor)
    lam = float(sensor.wavelength_m)
    u0 = np.asarray(u0, dtype=float)
    x0 = np.asarray(x0, dtype=float)
    c, dm = blk.c_mean[0], float(blk.d_mean[0])
    z0 = c[0] * x0[:, 0] + c[1] * x0[:, 1] + c[2] * x0[:, 2] + dm * u0
    base = pbar + z0[:, None]               # y = base + H_z(w), w = base + r
    tol = _FILTER_RTOL * (lam + np.max(np.abs(pbar), axis=1) + np.abs(z0))
    # initial guess of y: exact before the first command change, then the fringe nearest to the initial OPD
    n_exact = min(1 + int(latency), n_block)
    y_guess = np.repeat(lam * np.round(base[:, :1] / lam), n_block, axis=1)
    y_guess[:, :n_exact] = base[:, :n_exact]
    r = _measure_filter(y_guess, normal, consts, sig_num_k)[0] - y_guess
    measured = np.empty((n_base, n_block))
    r_used = np.empty((n_base, n_block))
    iterations = np.full(n_base, -1, dtype=int)
    active = np.arange(n_base)
    max_iter = int(_FILTER_MAX_ITER)
    first_wrap = np.zeros((n_base, max_iter + 1), dtype=int)   # first wrap change of each iteration
    for it in range(1, max_iter + 1):
        b_act = base[active]
        y = b_act + lfilter(num[0], den, b_act + r, axis=-1)
        finite = np.isfinite(y).all(axis=1)     # an unstable loop: leave it to the reference
        if not finite.all():
            active, r, y, b_act = active[finite], r[finite], y[finite], b_act[finite]
            if active.size == 0:
                break
        m_act, wrap = _measure_filter(y, normal[active], consts,
                                      None if sig_num_k is None else sig_num_k[active])
        r_new = m_act - y
        dr = r_new - r
        done = np.max(np.abs(dr), axis=1) <= tol[active]
        idx = active[done]
        measured[idx] = m_act[done]
        r_used[idx] = r[done]
        iterations[idx] = it
        keep = ~done
        active, r, dr, wrap = active[keep], r_new[keep], dr[keep], wrap[keep]
        if active.size == 0 or it == max_iter:
            break
        k_w = _hold_new_fringe(r, dr, wrap, lam, latency)
        first_wrap[active, it] = k_w
        if it >= _FILTER_STALL_ITER:            # extrapolated progress of the wraps too slow: reference loop
            recent = first_wrap[active, it - _FILTER_STALL_ITER + 1:it + 1]
            rate = (k_w - recent[:, 0]) / (_FILTER_STALL_ITER - 1)
            slow = np.all(recent < n_block, axis=1) & ((n_block - k_w) > (max_iter - it) * rate)
            active, r = active[~slow], r[~slow]
            if active.size == 0:
                break
    x_start = np.full((n_base, n_block, 3), np.nan)
    u_blocks = np.full((n_base, n_block), np.nan)
    ok = np.flatnonzero(iterations > 0)
    if ok.size:
        w = base[ok] + r_used[ok]
        u_blocks[ok] = u0[ok, None] + lfilter(num[1], den, w, axis=-1)
        for i in range(3):
            x_start[ok, :, i] = x0[ok, i, None] + lfilter(num[2 + i], den, w, axis=-1)
    return x_start, u_blocks, measured, iterations


def _dl_outputs(blk, x_start: np.ndarray, u_blocks: np.ndarray, ref: int) -> tuple[np.ndarray, np.ndarray]:
    """DL outputs and held command at every simulation sample, all arms at once (the reference arm's are 0).

    Same as :meth:`imod.control.delay_line.BlockResponse.outputs` per baseline (to rounding); the baselines
    are the arms ``0 .. n_arm - 1`` without ``ref``, in order.

    Parameters
    ----------
    x_start : numpy.ndarray, shape (n_base, n_block, n_state)
        DL state at the start of each sensor period.
    u_blocks : numpy.ndarray, shape (n_base, n_block)
        Command held over each period [m].
    ref : int
        Reference arm.

    Returns
    -------
    y : numpy.ndarray, shape (n_output, n_base + 1, n_block * m)
        DL outputs (``opd``, ``piezo_opd``) of every arm [m].
    cmd : numpy.ndarray, shape (n_base + 1, n_block * m)
        Held command of every arm [m].
    """
    n_out, m, _ = blk.c_steps.shape
    n_base, n_block = u_blocks.shape
    xu = np.concatenate([x_start, u_blocks[:, :, None]], axis=2)          # [x_k, u_k]
    cd = np.concatenate([blk.c_steps, blk.d_steps[:, :, None]], axis=2)   # [C A^i, d_i]: (n_out, m, n_state + 1)
    y = np.empty((n_out, n_base + 1, n_block, m))
    cmd = np.empty((n_base + 1, n_block, m))
    y[:, ref] = 0.0
    cmd[ref] = 0.0
    for arms, base in ((slice(0, ref), slice(0, ref)), (slice(ref + 1, None), slice(ref, None))):
        if arms.start == n_base + 1 or base.stop == 0:
            continue
        cmd[arms] = u_blocks[base, :, None]
        for o in range(n_out):
            np.matmul(xu[base], cd[o].T, out=y[o, arms])
    return y.reshape(n_out, n_base + 1, n_block * m), cmd.reshape(n_base + 1, n_block * m)


class _Run(NamedTuple):
    """Inputs of one simulation, prepared by :func:`_set_up` (shapes: ``n_base`` baselines, ``n_pad`` samples =
    ``n_block`` complete or padded sensor periods of ``m`` samples)."""

    piston: np.ndarray      # (n_arm, n_time) input piston [m]
    m: int                  # simulation samples per sensor period
    ref: int                # reference arm
    arms_ctrl: list         # controlled arms, one per baseline
    diff: np.ndarray        # (n_base, n_pad) differential piston without DL [m] (last period padded)
    pbar: np.ndarray        # (n_base, n_block) its period means [m]
    normal: np.ndarray      # (n_base, n_block) standard normals of the sensor noise
    models: tuple           # (dl, blk, ctrl, margins) of :func:`_loop_models`
    flux: _Flux             # per-sample noise, S/N and lock state (:func:`_flux`)


class _Flux(NamedTuple):
    """Single-mode flux of one simulation (:func:`_flux`)."""

    photons: np.ndarray | None   # (n_arm, n_block) photo-electrons per sample of each arm, or None
    sig_num: np.ndarray | None   # (n_base, n_block) noise numerator per period [rad], or None (constant)
    snr: np.ndarray              # (n_base, n_block) fringe S/N at zero OPD [-]
    locked: np.ndarray           # (n_base, n_block) lock state (bool)


def _arm_photons(arm_photons, n_arm: int, n_block: int) -> np.ndarray:
    """Validated (n_arm, n_block) photo-electrons per sample (a missing last, partial period repeats the last)."""
    ph = np.asarray(arm_photons, dtype=float)
    n_complete_ok = ph.ndim == 2 and ph.shape[0] == n_arm and ph.shape[1] in (n_block, n_block - 1) and ph.shape[1]
    if not n_complete_ok:
        raise ValueError(f"arm_photons has shape {ph.shape}; expected ({n_arm}, {n_block}) (one value per arm and "
                         "sensor period, the last partial period optional)")
    if not np.all(np.isfinite(ph)) or np.any(ph < 0):
        raise ValueError("arm_photons must be finite and >= 0")
    if ph.shape[1] < n_block:
        ph = np.concatenate([ph, ph[:, -1:]], axis=1)
    return ph


def _flux(sensor: FringeSensor, arm_photons, arms_ctrl: list, ref: int, n_arm: int, n_block: int) -> _Flux:
    """Per-period noise numerator, fringe S/N and lock state of every baseline (module docstring)."""
    n_base = len(arms_ctrl)
    if sensor.noise_free:
        snr = np.full((n_base, n_block), np.inf)
        return _Flux(None, None, snr, np.ones((n_base, n_block), dtype=bool))
    if arm_photons is None:
        n_half = 0.5 * float(sensor.photons_per_sample)
        snr = np.full((n_base, n_block), float(sensor.snr(n_half, n_half)))
        ph, sig = None, None
    else:
        ph = _arm_photons(arm_photons, n_arm, n_block)
        n1, n2 = ph[arms_ctrl], ph[ref][None, :]
        num = np.sqrt(2.0 * (n1 + n2 + sensor.n_pixels * float(sensor.read_noise_e) ** 2))
        coh = 2.0 * np.sqrt(n1 * n2)
        sig = np.minimum(np.where(coh > 0, num / np.where(coh > 0, coh, 1.0), _SIG_MAX), _SIG_MAX)
        snr = float(sensor.visibility) / sig
    locked = lock_state(snr, float(sensor.lock_threshold_snr), sensor.relock_samples)
    return _Flux(ph, sig, snr, locked)


class _Trajectory(NamedTuple):
    """Loop outputs over the padded record (:func:`_closed_loop`, :func:`_open_loop`)."""

    dl_opd: np.ndarray      # (n_arm, n_pad) DL OPD [m]
    dl_piezo: np.ndarray    # (n_arm, n_pad) its piezo share [m]
    dl_cmd: np.ndarray      # (n_arm, n_pad) held command [m]
    residual: np.ndarray    # (n_base, n_pad) residual OPD [m]
    true_mean: np.ndarray   # (n_base, n_block) period-mean residual [m]
    measured: np.ndarray    # (n_base, n_block) sensor output [m]
    used: list              # implementation per baseline
    iterations: np.ndarray  # (n_base,) filter iterations


def _set_up(piston_opd_m: np.ndarray, ft: FringeTracker, rng: np.random.Generator, method: str,
            arm_photons=None) -> _Run:
    """Validate the inputs, pad the record to whole sensor periods, draw the sensor noise."""
    if not isinstance(ft, FringeTracker):
        raise ValueError(f"ft must be a FringeTracker, got {type(ft).__name__}")
    if not isinstance(rng, np.random.Generator):
        raise ValueError(f"rng must be a numpy.random.Generator, got {type(rng).__name__}")
    if method not in _METHODS:
        raise ValueError(f"method = {method!r}: expected one of {_METHODS}")
    m = ft.decimation
    piston = _validate_piston(piston_opd_m, m)
    n_arm, n_time = piston.shape
    reference_arm = ft.reference_arm
    if (isinstance(reference_arm, bool) or int(reference_arm) != reference_arm
            or not 0 <= reference_arm < n_arm):
        raise ValueError(f"reference_arm must be an integer in [0, {n_arm}), got {reference_arm!r}")
    ref = int(reference_arm)
    models = _loop_models(ft)
    arms_ctrl = [i for i in range(n_arm) if i != ref]
    n_base = len(arms_ctrl)
    n_block = -(-n_time // m)
    n_pad = n_block * m
    padded = piston if n_pad == n_time else np.concatenate(
        [piston, np.repeat(piston[:, -1:], n_pad - n_time, axis=1)], axis=1)
    diff = padded[arms_ctrl] - padded[ref]  # (n_base, n_pad): opd_i without DL
    pbar = _period_mean(diff, m)
    normal = rng.standard_normal((n_base, n_block))
    flux = _flux(ft.sensor, arm_photons, arms_ctrl, ref, n_arm, n_block)
    return _Run(piston, m, ref, arms_ctrl, diff, pbar, normal, models, flux)


def _closed_loop(run: _Run, ft: FringeTracker, method: str) -> _Trajectory:
    """Fringe tracking on: the sensor-rate loop (``"filter"`` path, then ``"step"`` for what did not converge,
    or ``"step"`` throughout), then the DL outputs at the simulation rate."""
    dl, blk, ctrl, _ = run.models
    n_base, n_block = run.pbar.shape
    measured = np.empty((n_base, n_block))
    used = ["none"] * n_base
    iterations = np.zeros(n_base, dtype=int)
    u0 = -run.diff[:, 0] if bool(ft.acquisition) else np.zeros(n_base)
    x0 = np.array([steady_state(dl, float(u)) for u in u0])
    kw_loop = dict(blk=blk, ctrl=ctrl, sensor=ft.sensor, latency=ft.latency_samples)
    sig = run.flux.sig_num
    x_start = np.empty((n_base, n_block, 3))
    u_blocks = np.empty((n_base, n_block))
    fallback = np.arange(n_base)
    if method == "filter":                  # the baselines locked throughout; the others need "step"
        lin = np.flatnonzero(run.flux.locked.all(axis=1))
        if lin.size:
            xs, ub, ms, it = _track_filter(run.pbar[lin], run.normal[lin], u0=u0[lin], x0=x0[lin],
                                           sig_num_k=None if sig is None else sig[lin], **kw_loop)
            x_start[lin], u_blocks[lin], measured[lin] = xs, ub, ms
            iterations[lin] = np.maximum(it, 0)
            for j in lin:
                used[j] = "filter"
            fallback = np.setdiff1d(fallback, lin[it > 0])
    progress = Progress(f"fringe tracking: baselines stepped period by period ({n_block} periods each)", len(fallback))
    for j in fallback:
        x_start[j], u_blocks[j], measured[j] = _track_baseline(
            run.pbar[j], run.normal[j], u0=float(u0[j]), x0=x0[j],
            sig_num_k=None if sig is None else sig[j], locked=run.flux.locked[j], **kw_loop
        )
        used[j] = "step"
        progress.step()
    (dl_opd, dl_piezo), dl_cmd = _dl_outputs(blk, x_start, u_blocks, run.ref)
    residual = run.diff + dl_opd[run.arms_ctrl]
    true_mean = _period_mean(residual, run.m)
    return _Trajectory(dl_opd, dl_piezo, dl_cmd, residual, true_mean, measured, used, iterations)


def _open_loop(run: _Run, sensor: FringeSensor) -> _Trajectory:
    """Fringe tracking off: DLs at rest, the sensor records the differential piston (open-loop telemetry)."""
    n_arm = run.piston.shape[0]
    n_base, n_pad = run.diff.shape
    zeros = [np.zeros((n_arm, n_pad)) for _ in range(3)]
    if run.flux.sig_num is None:
        measured = sensor.measure_from_normal(run.pbar, run.normal)
    else:
        measured = _measure_filter(run.pbar.copy(), run.normal, _sensor_constants(sensor), run.flux.sig_num)[0]
    return _Trajectory(*zeros, run.diff, run.pbar, measured, ["none"] * n_base, np.zeros(n_base, dtype=int))


def _coords(run: _Run, n_complete: int, fs: float, latency: int, start_time_s: float) -> dict:
    """Coordinates of the fringe-tracking dataset."""
    m = run.m
    n_arm, n_time = run.piston.shape
    labels = [f"{i}-{run.ref}" for i in run.arms_ctrl]
    t = float(start_time_s) + np.arange(n_time) / fs
    ts = float(start_time_s) + np.arange(n_complete) * m / fs
    return {
        "time": var(t, "time", "s", "time"),
        "arm": var(np.arange(n_arm), "arm", "1", "interferometer arm index (0-based)"),
        "baseline": xr.Variable("baseline", np.array(labels, dtype=object),
                                attrs={"long_name": "baseline 'i-ref' (arm i against the reference arm)"}),
        "baseline_arm": var(np.array(run.arms_ctrl), "baseline", "1", "controlled arm i of the baseline"),
        "sample": var(np.arange(n_complete), "sample", "1", "sensor sample index"),
        "sample_time": var(ts, "sample", "s", "start time of the sensor sample integration",
                           comment=f"integration over [t, t + {m / fs!r} s); the command derived from it is "
                                   f"applied from t + {(1 + latency) * m / fs!r} s"),
    }


def _data_vars(piston: np.ndarray, dl_opd: np.ndarray, dl_piezo: np.ndarray, dl_cmd: np.ndarray,
               residual: np.ndarray, true_mean: np.ndarray, measured: np.ndarray, noise_rms: np.ndarray,
               rms: np.ndarray) -> dict:
    """Data variables of the fringe-tracking dataset (arrays already cut to the record)."""
    return {
        "piston_opd": var(piston, ("arm", "time"), "m", "piston OPD p_i of each arm (input)"),
        "delay_line_opd": var(dl_opd, ("arm", "time"), "m",
                              "delay-line OPD correction d_i (fringe tracking)"),
        "delay_line_piezo_opd": var(dl_piezo, ("arm", "time"), "m", "piezo fine-stage share of d_i"),
        "delay_line_command": var(dl_cmd, ("arm", "time"), "m",
                                  "OPD command applied to the delay line (held over each sensor period)"),
        "path_opd": var(piston + dl_opd, ("arm", "time"), "m",
                        "total optical-path excess L_i = p_i + d_i"),
        "residual_opd": var(residual, ("baseline", "time"), "m", "residual OPD L_i - L_ref"),
        "sensor_opd_true": var(true_mean, ("baseline", "sample"), "m",
                               "residual OPD averaged over the sensor sample (sensor input)"),
        "sensor_opd_measured": var(measured, ("baseline", "sample"), "m",
                                   "fringe-sensor OPD measurement (noisy, wrapped to (-lambda/2, lambda/2])"),
        "sensor_noise_rms": var(noise_rms, ("baseline", "sample"), "m", "fringe-sensor OPD noise rms"),
        "residual_opd_rms": var(rms, "baseline", "m", "rms of the residual OPD over the run"),
    }


def _attrs(ft: FringeTracker, run: _Run, traj: _Trajectory, rms: np.ndarray, method: str) -> dict:
    """Attributes of the fringe-tracking dataset (rates, gains, sensor, DL, margins, bookkeeping)."""
    sensor, dl = ft.sensor, ft.delay_line
    ki, kp = ft.controller.gains
    margins = run.models[3]
    fringe_tracking = bool(ft.fringe_tracking)
    dl_kw = dict(piezo_frequency_hz=dl.piezo_frequency_hz, piezo_damping=dl.piezo_damping,
                 carriage_bandwidth_hz=dl.carriage_bandwidth_hz, opd_per_displacement=dl.opd_per_displacement)
    return {
        "simulation_rate_hz": float(ft.simulation_rate_hz),
        "sensor_rate_hz": float(sensor.sample_rate_hz),
        "decimation": run.m,
        "latency_samples": ft.latency_samples,
        "fringe_tracking": int(fringe_tracking),
        "acquisition": int(bool(ft.acquisition) and fringe_tracking),
        "reference_arm": run.ref,
        "controller_kind": ft.controller.kind,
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
        "ft_method": method,
        "ft_method_used": ",".join(traj.used),
        "ft_filter_iterations": traj.iterations,
    }


def _assemble_dataset(run: _Run, traj: _Trajectory, ft: FringeTracker, start_time_s: float,
                      method: str) -> xr.Dataset:
    """Cut the padded record to the input length and the complete sensor periods; build the dataset."""
    n_time = run.piston.shape[1]
    n_complete = n_time // run.m
    sl = slice(0, n_time)
    dl_opd, dl_piezo, dl_cmd, residual = (a[:, sl] for a in (traj.dl_opd, traj.dl_piezo, traj.dl_cmd,
                                                               traj.residual))
    true_mean = traj.true_mean[:, :n_complete]
    measured = traj.measured[:, :n_complete]
    noise_rms = ft.sensor.noise_rms_m(true_mean)
    if run.flux.sig_num is not None:
        v_eff = np.maximum(ft.sensor.effective_visibility(true_mean), _V_FLOOR * float(ft.sensor.visibility))
        noise_rms = ft.sensor.wavelength_m / (2.0 * np.pi) * run.flux.sig_num[:, :n_complete] / v_eff
    rms = np.sqrt(np.mean(residual**2, axis=1))
    fs = float(ft.simulation_rate_hz)
    coords = _coords(run, n_complete, fs, ft.latency_samples, start_time_s)
    data = _data_vars(run.piston, dl_opd, dl_piezo, dl_cmd, residual, true_mean, measured, noise_rms, rms)
    data.update(_lock_vars(run, residual, n_complete, bool(ft.fringe_tracking)))
    attrs = _attrs(ft, run, traj, rms, method)
    attrs.update(lock_threshold_snr=float(ft.sensor.lock_threshold_snr), relock_time_s=float(ft.sensor.relock_time_s),
                 relock_samples=int(ft.sensor.relock_samples),
                 single_mode_flux=int(run.flux.photons is not None),
                 lock_note="locked: fringe S/N of the sample (from the flux) >= lock_threshold_snr, re-lock after "
                           "relock_time_s; unlocked: the OPD controller holds its command; no fringe search "
                           "modelled (re-lock on the nearest fringe)")
    return xr.Dataset(data_vars=data, coords=coords, attrs=attrs)


def _lock_vars(run: _Run, residual: np.ndarray, n_complete: int, fringe_tracking: bool) -> dict:
    """Lock state at the simulation rate, locked fraction, fringe S/N and per-arm photons (dataset variables)."""
    n_time = residual.shape[1]
    locked_s = run.flux.locked if fringe_tracking else np.zeros_like(run.flux.locked)
    locked_t = np.repeat(locked_s, run.m, axis=1)[:, :n_time]
    frac = locked_t.mean(axis=1)
    with np.errstate(invalid="ignore"):
        rms_locked = np.sqrt(np.sum(residual**2 * locked_t, axis=1) / np.sum(locked_t, axis=1))
    out = {
        "locked": var(locked_t.astype(np.int8), ("baseline", "time"), "1",
                      "fringe tracker locked (1) or not (0): fringe S/N >= lock_threshold_snr, with re-lock "
                      "confirmation; 0 throughout without fringe tracking"),
        "locked_fraction": var(frac, "baseline", "1", "fraction of the record with the fringe tracker locked"),
    }
    if fringe_tracking:
        out["residual_opd_rms_locked"] = var(rms_locked, "baseline", "m",
                                             "rms of the residual OPD over the locked samples (NaN: never locked)")
    if np.all(np.isfinite(run.flux.snr)):           # a noise-free sensor has no S/N (infinite): not stored
        out["fringe_snr"] = var(run.flux.snr[:, :n_complete], ("baseline", "sample"), "1",
                                "fringe S/N of the sensor sample at zero OPD (from the beams' photons)")
    if run.flux.photons is not None:
        out["sensor_photons"] = var(run.flux.photons[:, :n_complete], ("arm", "sample"), "1",
                                    "photo-electrons per sensor sample of each arm (flux x fibre coupling)")
    return out


def simulate_fringe_tracking(
    piston_opd_m: np.ndarray,
    ft: FringeTracker,
    *,
    rng: np.random.Generator,
    start_time_s: float = 0.0,
    method: str = "filter",
    arm_photons: np.ndarray | None = None,
) -> xr.Dataset:
    """Simulate the fringe-tracking loop of ``n_arm`` arms (star topology) at the simulation rate.

    See the module docstring for sign conventions, frame, timing and acquisition.

    Parameters
    ----------
    piston_opd_m : array_like, shape (n_arm, n_time)
        Piston OPD ``p_i`` of each arm at the simulation rate ``ft.simulation_rate_hz`` [m]; ``n_arm >= 2``,
        ``n_time`` at least one sensor period.
    ft : FringeTracker
        The loop: fringe sensor (rate, latency, wavelength, noise), controller, delay line (the same for every
        arm), simulation rate [Hz], ``fringe_tracking`` (``False``: DL commands are 0, the DLs follow only
        their geometric model, removed here, and the sensor still records measurements: open-loop telemetry),
        ``reference_arm`` (0-based index, ``< n_arm``) and ``acquisition`` (start locked on the white-light
        fringe, see the module docstring; only used with fringe tracking).
    rng : numpy.random.Generator
        Source of the sensor noise (``n_baseline x n_period`` standard normals, drawn once).
    start_time_s : float
        Time of the first sample [s].
    method : {"filter", "step"}
        Implementation of the closed sensor-rate loop (fringe tracking on); both give the same result to
        rounding (relative 1e-9 or better, tested). ``"step"``: the reference, a scalar recursion period by
        period, one baseline after the other. ``"filter"`` (default): all baselines at once as linear filters
        over the whole record (``scipy.signal.lfilter``) with a fixed-point iteration on the measurement's
        noise and wrap offsets; a baseline that has not converged within ``_FILTER_MAX_ITER`` iterations is
        recomputed with ``"step"`` (see the module docstring, Timing); baselines that lose lock run with
        ``"step"``. Unused with ``fringe_tracking=False``.
    arm_photons : array_like, shape (n_arm, n_sample), optional
        Photo-electrons per sensor sample of each arm (full-aperture flux x throughput x fibre coupling),
        ``n_sample`` = ``ceil(n_time / m)`` or ``n_time // m``; sets the per-sample noise, S/N and lock state
        (module docstring, Single-mode flux). None: each beam carries ``sensor.photons_per_sample / 2``.
        Ignored for a noise-free sensor (always locked).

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
        latency, ``fringe_tracking`` / ``acquisition`` as 0/1, loop margins, ``residual_opd_rms_m``;
        ``ft_method`` (the requested ``method``), ``ft_method_used`` (comma-separated, one entry per baseline in
        ``baseline`` order: ``"filter"``, ``"step"`` (requested, or the fallback of a non-converged
        ``"filter"``) or ``"none"`` without fringe tracking) and ``ft_filter_iterations`` (int per baseline:
        fixed-point iterations of the filter path, 0 where it was not used or did not converge). Lock:
        ``locked`` (baseline, time) 0/1, ``locked_fraction`` (baseline), ``residual_opd_rms_locked`` (baseline,
        fringe tracking only) [m], ``fringe_snr`` (baseline, sample; not for a noise-free sensor),
        ``sensor_photons`` (arm, sample, with ``arm_photons``); attributes ``lock_threshold_snr``,
        ``relock_time_s``, ``relock_samples``, ``single_mode_flux``, ``lock_note``.

    Raises
    ------
    ValueError
        ``ft`` not a :class:`~imod.control.controller.FringeTracker`, wrong ``piston_opd_m`` shape or
        non-finite values, ``reference_arm >= n_arm``, unknown ``method``.
    """
    run = _set_up(piston_opd_m, ft, rng, method, arm_photons)
    traj = _closed_loop(run, ft, method) if bool(ft.fringe_tracking) else _open_loop(run, ft.sensor)
    return _assemble_dataset(run, traj, ft, start_time_s, method)


# ------------------------------------------------------------------------------------------- scan modulation


@dataclass(frozen=True)
class ScanModulation(ConfigParams):
    """OPD scan modulation (sawtooth) on one arm's delay line (config section ``control.scan_modulation``).

    Parameters
    ----------
    arm : int
        Arm whose delay line scans (0-based), >= 0.
    peak_to_valley_m : float
        Sawtooth OPD peak-to-valley [m], >= 0; 0: no modulation.
    period_s : float
        Sawtooth period [s], > 0.

    Raises
    ------
    imod.config.cases.ConfigError
        (a ``ValueError``) a value out of range, naming the config key.
    """

    SECTION: ClassVar[str] = "control.scan_modulation"

    arm: int
    peak_to_valley_m: float
    period_s: float

    def __post_init__(self) -> None:
        self.check_finite()
        s = self.SECTION
        check(isinstance(self.arm, int | np.integer) and not isinstance(self.arm, bool) and self.arm >= 0, s,
              "arm", self.arm, "an integer >= 0")
        check(self.peak_to_valley_m >= 0, s, "peak_to_valley_m", self.peak_to_valley_m, "a value >= 0")
        check(self.period_s > 0, s, "period_s", self.period_s, "a value > 0")

    @property
    def enabled(self) -> bool:
        """True when the modulation is on (``peak_to_valley_m`` > 0)."""
        return bool(self.peak_to_valley_m)


def add_scan_modulation(ds: xr.Dataset, scan: ScanModulation, delay_line: DelayLine) -> xr.Dataset:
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
    scan : ScanModulation
        Arm, sawtooth OPD amplitude [m] and period [s] (linear ramp from -pv/2 to +pv/2, then fly-back).
    delay_line : DelayLine
        The DL model (:func:`imod.control.delay_line.delay_line_model`).

    Returns
    -------
    xarray.Dataset
        A copy of ``ds`` with the modulation added (attributes ``scan_modulation_*``).

    Raises
    ------
    ValueError
        ``scan.arm`` is not an arm of ``ds``.
    """
    from scipy.signal import lfilter, ss2tf

    arm, peak_to_valley_m, period_s = scan.arm, scan.peak_to_valley_m, scan.period_s
    n_arm = ds.sizes["arm"]
    if not 0 <= int(arm) < n_arm:
        raise ValueError(f"scan modulation arm = {arm}: expected 0 <= arm < {n_arm}")
    fs = float(ds.attrs["simulation_rate_hz"])
    t = np.arange(ds.sizes["time"]) / fs
    s = peak_to_valley_m * (np.mod(t / period_s, 1.0) - 0.5)
    dl = delay_line_model(delay_line, sample_rate_hz=fs)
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
