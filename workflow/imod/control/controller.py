"""OPD controller (OPDC) law and the linear model of the sampled fringe-tracking loop.

The OPDC control law is not public [sourced: docs/physics.md §4.2, Mérand et al. 2012 name only]. Model
[proposal, docs/physics.md §4.2]: a discrete PI on the FSU phase at the sensor rate, in velocity form

    u_k = u_{k-1} + k_i e_k + k_p (e_k - e_{k-1}),    e_k = -(measured OPD)_k,

i.e. ``C(z) = k_i z / (z - 1) + k_p`` (``kind="I"``: ``k_p = 0``). ``u`` is the DL OPD command [m], ``e``
the OPD error [m]; both gains are dimensionless (per sensor sample).

Linear loop model (exactly the one simulated by :func:`imod.control.loop.simulate_fringe_tracking`
in the absence of noise and phase wrapping), at the sensor rate ``f_s`` with ``m = f_sim / f_s``:

- the command ``u_k`` is held (ZOH) over sensor period ``k``, during which the DL model runs at the
  simulation rate;
- the sensor returns the boxcar average of the OPD over the period's ``m`` simulation samples;
- the command computed from period ``k``'s measurement is applied over period ``k + 1 + latency``.

So ``L(z) = C(z) z^-(1 + latency) G(z)`` with ``G`` the DL from held command to period-mean OPD
(:class:`imod.control.delay_line.BlockResponse`), ``S = 1/(1 + L)`` the residual/disturbance transfer
of period-mean OPDs, ``T = L/(1 + L)``.

Default gains (config schema, section ``control.controller``, :class:`Controller`; designed with
:func:`loop_margins` for the defaults: f_sim = 4 kHz, f_s = 1 kHz, latency 1, DL piezo 300 Hz / zeta 0.7,
carriage 2 Hz) [derived, design choice]: PI ``k_i = 0.25``, ``k_p = 0.10``; I ``k_i = 0.25`` (``k_p = 0``).
They give the crossover frequencies and margins listed in :data:`DEFAULT_DESIGN_NOTE`: PI crossover
~41 Hz, PM ~61 deg, GM ~8.6 dB.

The loop as one system (python-control's "pass the system" style) is :class:`FringeTracker`: fringe sensor,
controller, delay line, simulation rate, reference arm, acquisition; :func:`loop_transfer_functions`,
:func:`loop_margins` and :func:`imod.control.loop.simulate_fringe_tracking` take it.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

import control
import numpy as np

from imod.config.params import ConfigParams, check
from imod.control.delay_line import DelayLine, block_response, delay_line_model
from imod.control.fringe_sensor import FringeSensor

__all__ = [
    "DEFAULT_DESIGN_NOTE",
    "Controller",
    "FringeTracker",
    "decimation",
    "frequency_response",
    "loop_margins",
    "loop_transfer_functions",
    "opd_controller",
    "sensor_rate_plant",
]

DEFAULT_DESIGN_NOTE = (
    "Design [derived with loop_margins, defaults f_sim 4 kHz, f_s 1 kHz, latency 1]: requirement "
    "PM >= 45 deg, GM >= 6 dB, max|S| <= 2; chosen with extra robustness (max|S| ~ 1.7). "
    "PI k_i=0.25 k_p=0.10: gain crossover 40.8 Hz, |S|=1 at 41.4 Hz, |T| -3 dB at 103 Hz, PM 60.9 deg, "
    "GM 8.6 dB (phase crossover 120 Hz), max|S| 1.68. "
    "I k_i=0.25: crossover 40.1 Hz, PM 55.8 deg, GM 8.5 dB, max|S| 1.77. "
    "The largest k_i meeting max|S| <= 2 is ~0.31 (crossover ~51 Hz): the loop delay (1 period ZOH + "
    "half-period boxcar + 1 period latency ~ 2.5 ms) limits the bandwidth."
)

_KINDS = ("PI", "I")


def _is_number(v) -> bool:
    return isinstance(v, int | float) and not isinstance(v, bool)


@dataclass(frozen=True)
class Controller(ConfigParams):
    """OPD controller law and gains (config section ``control.controller``), see the module docstring.

    Parameters
    ----------
    kind : {"PI", "I"}
        Control law: velocity-form PI, or pure integrator.
    integral_gain : float
        ``k_i`` [-, per sensor sample], finite and > 0.
    proportional_gain : float
        ``k_p`` [-], finite and >= 0; must be 0 with ``kind="I"`` (an integrator has no proportional term:
        set ``control.controller.proportional_gain: 0``, the schema default 0.1 is the PI design's).

    Raises
    ------
    imod.config.cases.ConfigError
        (a ``ValueError``) unknown ``kind``, a gain out of range, or ``k_p != 0`` with ``kind="I"``.
    """

    SECTION: ClassVar[str] = "control.controller"

    kind: str
    integral_gain: float
    proportional_gain: float

    def __post_init__(self) -> None:
        s = self.SECTION
        check(self.kind in _KINDS, s, "kind", self.kind, f"one of {_KINDS}")
        self.check_finite()
        ki, kp = self.integral_gain, self.proportional_gain
        check(_is_number(ki) and ki > 0, s, "integral_gain", ki, "a positive finite number")
        check(_is_number(kp) and kp >= 0, s, "proportional_gain", kp, "a finite number >= 0")
        if self.kind == "I":
            check(kp == 0, s, "proportional_gain", kp, "0 with kind 'I' (no proportional term)")

    @property
    def gains(self) -> tuple[float, float]:
        """``(k_i, k_p)`` as floats [-]."""
        return float(self.integral_gain), float(self.proportional_gain)


@dataclass(frozen=True)
class FringeTracker:
    """The fringe-tracking loop as one system: FSU, OPD controller and delay lines (seed paper §3.2.1).

    Star topology around ``reference_arm`` (every other arm's DL closes its baseline with the reference arm,
    :mod:`imod.control.loop`); the same controller and DL model for every baseline. Analysis functions take the
    whole system (:func:`loop_transfer_functions`, :func:`loop_margins`,
    :func:`imod.control.loop.simulate_fringe_tracking`). Built from the ``control`` config slice by
    :func:`imod.pipeline.closed_loop.fringe_tracker`; the fields named as ``control`` keys have no defaults.

    Parameters
    ----------
    sensor : FringeSensor
        Fringe sensor (rate, latency, wavelength, noise); its rate must divide ``simulation_rate_hz``.
    controller : Controller
        OPD controller law and gains.
    delay_line : DelayLine
        Delay-line model (the same for every arm).
    simulation_rate_hz : float
        Rate of the simulation (DL model) [Hz], > 0.
    fringe_tracking : bool
        Close the loop; ``False``: DL commands 0, the sensor still records (open-loop telemetry).
    reference_arm : int
        Index (0-based) of the reference arm of the star topology, >= 0 (and < the number of arms).
    acquisition : bool
        Start locked on the white-light fringe (only used with fringe tracking).

    Raises
    ------
    ValueError
        Wrong types, a non-positive rate, a sensor rate that does not divide ``simulation_rate_hz``, or a
        negative ``reference_arm``.
    """

    sensor: FringeSensor
    controller: Controller
    delay_line: DelayLine
    simulation_rate_hz: float
    fringe_tracking: bool
    reference_arm: int
    acquisition: bool

    def __post_init__(self) -> None:
        for name, cls in (("sensor", FringeSensor), ("controller", Controller), ("delay_line", DelayLine)):
            if not isinstance(getattr(self, name), cls):
                raise ValueError(f"{name} must be a {cls.__name__}, got {type(getattr(self, name)).__name__}")
        for name in ("fringe_tracking", "acquisition"):
            if not isinstance(getattr(self, name), bool | np.bool_):
                raise ValueError(f"{name} must be a bool, got {getattr(self, name)!r}")
        ref = self.reference_arm
        if isinstance(ref, bool) or not isinstance(ref, int | np.integer) or ref < 0:
            raise ValueError(f"reference_arm must be an integer >= 0, got {ref!r}")
        _ = self.decimation

    @property
    def decimation(self) -> int:
        """Simulation samples per sensor period ``m`` (:func:`decimation`; ``ValueError`` if not an integer)."""
        return decimation(self.simulation_rate_hz, self.sensor.sample_rate_hz, simulation_name="simulation_rate_hz",
                          sensor_name="sensor.sample_rate_hz")

    @property
    def sensor_rate_hz(self) -> float:
        """Sensor and controller rate [Hz]."""
        return float(self.sensor.sample_rate_hz)

    @property
    def latency_samples(self) -> int:
        """Sensor latency [sensor periods]."""
        return int(self.sensor.latency_samples)


def opd_controller(controller: Controller, *, sample_rate_hz: float) -> control.StateSpace:
    """Discrete OPD controller ``C(z) = k_i z/(z - 1) + k_p`` at the sensor rate.

    State-space form (one state, the integrator): ``x_{k+1} = x_k + k_i e_k``,
    ``u_k = x_k + (k_i + k_p) e_k``, equivalent to the velocity form
    ``u_k = u_{k-1} + k_i e_k + k_p (e_k - e_{k-1})``.

    Parameters
    ----------
    controller : Controller
        Control law and gains ``k_i``, ``k_p`` [-].
    sample_rate_hz : float
        Controller (= sensor) rate [Hz]; ``dt = 1/sample_rate_hz``.

    Returns
    -------
    control.StateSpace
        Input ``opd_error`` [m], output ``opd_command`` [m], state ``integrator`` [m].
    """
    if not isinstance(controller, Controller):
        raise ValueError(f"controller must be a Controller, got {type(controller).__name__}")
    fs = float(sample_rate_hz)
    if not (np.isfinite(fs) and fs > 0.0):
        raise ValueError(f"sample_rate_hz must be a positive finite number, got {sample_rate_hz!r}")
    ki, kp = controller.gains
    return control.ss(
        [[1.0]], [[ki]], [[1.0]], [[ki + kp]], 1.0 / fs,
        inputs=["opd_error"], outputs=["opd_command"], states=["integrator"],
    )


def decimation(
    simulation_rate_hz: float,
    sensor_rate_hz: float,
    *,
    simulation_name: str = "simulation_rate_hz",
    sensor_name: str = "sensor_rate_hz",
) -> int:
    """Integer ratio ``m`` = simulation rate / sensor rate.

    Parameters
    ----------
    simulation_rate_hz : float
        Simulation rate [Hz], > 0.
    sensor_rate_hz : float
        Sensor rate [Hz], > 0; must divide ``simulation_rate_hz``.
    simulation_name, sensor_name : str
        Names of the two rates in the error message.

    Returns
    -------
    int
        ``m >= 1``.

    Raises
    ------
    ValueError
        A rate not positive and finite, or a ratio that is not a positive integer (naming both rates).
    """
    for name, value in ((simulation_name, simulation_rate_hz), (sensor_name, sensor_rate_hz)):
        if not (np.isfinite(float(value)) and float(value) > 0.0):
            raise ValueError(f"{name} must be a positive finite number, got {value!r}")
    ratio = float(simulation_rate_hz) / float(sensor_rate_hz)
    m = int(round(ratio))
    if m < 1 or abs(ratio - m) > 1e-9 * max(1.0, ratio):
        raise ValueError(
            f"the sensor rate {sensor_name}={sensor_rate_hz!r} must divide the simulation rate "
            f"{simulation_name}={simulation_rate_hz!r} (ratio {ratio!r} is not a positive integer)"
        )
    return m


def sensor_rate_plant(ft: FringeTracker) -> control.StateSpace:
    """DL seen by the sensor: held command -> OPD averaged over each sensor period, at the sensor rate.

    ``G = ss(A^m, sum_{j<m} A^j B, mean_i C A^i, mean_i C sum_{j<i} A^j B)`` from the simulation-rate DL
    model (:func:`imod.control.delay_line.delay_line_model`), ``m = simulation_rate_hz / sensor_rate_hz``.

    Parameters
    ----------
    ft : FringeTracker
        The loop (uses its delay line, simulation rate and sensor rate).

    Returns
    -------
    control.StateSpace
        SISO, ``dt = 1/sensor_rate_hz``, input ``opd_command`` [m], output ``opd_mean`` [m].
    """
    m = ft.decimation
    dl = delay_line_model(ft.delay_line, sample_rate_hz=ft.simulation_rate_hz)
    blk = block_response(dl, m)
    return control.ss(
        blk.a_block, blk.b_block[:, None], blk.c_mean[:1], blk.d_mean[:1, None], 1.0 / float(ft.sensor.sample_rate_hz),
        inputs=["opd_command"], outputs=["opd_mean"], states=list(dl.state_labels),
    )


def _delay(n: int, dt: float) -> control.StateSpace:
    """Pure delay ``z^-n`` as a shift register (``n >= 1``)."""
    a = np.eye(n, k=-1)
    b = np.zeros((n, 1))
    b[0, 0] = 1.0
    c = np.zeros((1, n))
    c[0, -1] = 1.0
    return control.ss(a, b, c, [[0.0]], dt)


def loop_transfer_functions(ft: FringeTracker) -> dict[str, control.StateSpace]:
    """Linear model of the sampled loop at the sensor rate.

    Parameters
    ----------
    ft : FringeTracker
        The loop (rates, sensor latency, controller, delay line).

    Returns
    -------
    dict
        ``plant`` G (held command -> period-mean DL OPD), ``controller`` C, ``delay`` z^-(1+latency),
        ``open_loop`` L = C z^-(1+latency) G, ``sensitivity`` S = 1/(1+L) (disturbance -> residual),
        ``complementary`` T = L/(1+L); all discrete SISO state-space systems, ``dt = 1/sensor_rate_hz``.
    """
    latency_samples = ft.sensor.latency_samples
    if int(latency_samples) != latency_samples or latency_samples < 0:
        raise ValueError(f"latency_samples must be an integer >= 0, got {latency_samples!r}")
    plant = sensor_rate_plant(ft)
    ctrl = opd_controller(ft.controller, sample_rate_hz=ft.sensor.sample_rate_hz)
    dt = 1.0 / float(ft.sensor.sample_rate_hz)
    delay = _delay(int(latency_samples) + 1, dt)
    open_loop = control.series(plant, delay, ctrl)
    one = control.ss([], [], [], [[1.0]], dt)
    return {
        "plant": plant,
        "controller": ctrl,
        "delay": delay,
        "open_loop": open_loop,
        "sensitivity": control.feedback(one, open_loop),
        "complementary": control.feedback(open_loop, one),
    }


def frequency_response(sys: control.StateSpace, freq_hz: np.ndarray | float) -> np.ndarray:
    """Complex response of a discrete SISO system at ``z = exp(2 pi j f dt)``.

    Parameters
    ----------
    sys : control.StateSpace or control.TransferFunction
        Discrete SISO system.
    freq_hz : array_like
        Frequencies [Hz].

    Returns
    -------
    numpy.ndarray
        Complex response [-], shape of ``numpy.atleast_1d(freq_hz)``.
    """
    tf = control.ss2tf(sys) if isinstance(sys, control.StateSpace) else sys
    num, den = np.asarray(tf.num[0][0], dtype=float), np.asarray(tf.den[0][0], dtype=float)
    z = np.exp(2j * np.pi * np.atleast_1d(np.asarray(freq_hz, dtype=float)) * float(sys.dt))
    return np.polyval(num, z) / np.polyval(den, z)


def _first_crossing(freq: np.ndarray, mag: np.ndarray, level: float, rising: bool) -> float:
    """First frequency where ``mag`` reaches ``level`` (linear interpolation) [Hz]; NaN if never."""
    idx = np.flatnonzero(mag >= level) if rising else np.flatnonzero(mag <= level)
    if idx.size == 0:
        return float("nan")
    i = int(idx[0])
    if i == 0:
        return float(freq[0])
    f0, f1, m0, m1 = freq[i - 1], freq[i], mag[i - 1], mag[i]
    return float(f0 + (level - m0) * (f1 - f0) / (m1 - m0))


def _margins_without_dc(open_loop) -> tuple[float, float, float, float, float]:
    """python-control's margins of a loop with an integrator, without the spurious phase crossover at 0 Hz.

    ``control.stability_margins`` evaluates L at z = 1, where the integrator's pole makes it a huge real number
    whose sign is rounding: it can report a phase crossover at 0 rad/s with a gain margin < 1 for a stable loop
    (I controller, k_i = 0.2: GM 0.668 at 0 Hz instead of 3.32 at 104 Hz). Crossovers at w = 0 are dropped; the
    smallest gain margin at w > 0 is kept (inf if none), and the smallest phase margin (as python-control).

    Returns
    -------
    tuple of float
        gain margin [-], phase margin [deg], stability margin [-], phase crossover [rad/s], gain crossover [rad/s].
    """
    gms, pms, sms, wpcs, wgcs, _ = (np.atleast_1d(np.asarray(x, dtype=float))
                                    for x in control.stability_margins(open_loop, returnall=True))
    keep = wpcs > 0.0
    if np.any(keep):
        i = int(np.argmin(np.where(keep, gms, np.inf)))
        gm, wpc = float(gms[i]), float(wpcs[i])
    else:
        gm, wpc = float("inf"), float("nan")
    j = int(np.argmin(pms)) if pms.size else None
    pm = float(pms[j]) if j is not None else float("inf")
    wgc = float(wgcs[j]) if j is not None else float("nan")
    return gm, pm, float(np.min(sms)) if sms.size else float("nan"), wpc, wgc


def loop_margins(ft: FringeTracker) -> dict[str, float]:
    """Stability margins and bandwidths of the sampled fringe-tracking loop (python-control).

    Parameters
    ----------
    ft : FringeTracker
        The loop, as for :func:`loop_transfer_functions`.

    Returns
    -------
    dict
        ``gain_margin`` [-] (``inf`` if none), ``gain_margin_db`` [dB], ``phase_margin_deg`` [deg],
        ``stability_margin`` [-] (min |1 + L|), ``gain_crossover_hz`` [Hz] (|L| = 1),
        ``phase_crossover_hz`` [Hz] (arg L = -180 deg), ``sensitivity_bandwidth_hz`` [Hz] (first |S| = 1:
        the disturbance-rejection bandwidth), ``closed_loop_bandwidth_hz`` [Hz] (first |T| = -3 dB),
        ``sensitivity_peak`` [-] (max |S|), ``closed_loop_stable`` (1.0 / 0.0: all closed-loop poles
        strictly inside the unit circle).
    """
    tfs = loop_transfer_functions(ft)
    gm, pm, sm, wpc, wgc = _margins_without_dc(tfs["open_loop"])
    nyquist = 0.5 * float(ft.sensor.sample_rate_hz)
    freq = np.linspace(nyquist * 1e-4, nyquist, 20001)
    l_resp = frequency_response(tfs["open_loop"], freq)
    s_mag = np.abs(1.0 / (1.0 + l_resp))
    t_mag = np.abs(l_resp / (1.0 + l_resp))
    poles = tfs["sensitivity"].poles()
    gm = float(gm)
    return {
        "gain_margin": gm,
        "gain_margin_db": float(20.0 * np.log10(gm)) if np.isfinite(gm) and gm > 0 else float("inf"),
        "phase_margin_deg": float(pm),
        "stability_margin": float(sm),
        "gain_crossover_hz": float(wgc) / (2.0 * np.pi),
        "phase_crossover_hz": float(wpc) / (2.0 * np.pi),
        "sensitivity_bandwidth_hz": _first_crossing(freq, s_mag, 1.0, rising=True),
        "closed_loop_bandwidth_hz": _first_crossing(freq, t_mag, 1.0 / np.sqrt(2.0), rising=False),
        "sensitivity_peak": float(s_mag.max()),
        "closed_loop_stable": float(np.all(np.abs(poles) < 1.0)),
    }
