"""Delay-line (DL) dynamics: linear-motor carriage + piezo fine stage, as a discrete state-space model.

Facts and proposals (``docs/physics.md`` §4.2):

- The VLTI DL is a cat's eye on a carriage driven by linear motors, with the tertiary (variable curvature
  mirror) on a piezo fine stage; positioning "a few nm"; "two-stage control ... linear motor ... combined
  with piezo" [sourced: ESO DL pages, eso9811].
- No public transfer function or bandwidth was found [sourced: absence]. The model below is therefore a
  documented **proposal**: piezo = 2nd-order low-pass of a few hundred Hz; carriage = slow large-stroke
  follower that offloads the piezo [proposal, docs/physics.md §4.2]. The seed paper (§3.2.1) used a discrete
  state-space model identified on site; that identified model is not public, so it is not reproduced.
- Only the DL's response to the fringe-tracking command is modelled. The DL's own geometric-delay
  trajectory (sidereal tracking by the carriage) is assumed perfect and removed from this frame (see
  :mod:`imod.control.loop`).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

import control
import numpy as np

from imod.config.params import ConfigParams, check

__all__ = [
    "BlockResponse",
    "DelayLine",
    "block_response",
    "delay_line_model",
    "delay_line_parameters_doc",
    "piezo_minus3db_frequency_hz",
    "steady_state",
]

delay_line_parameters_doc = """\
Delay-line model (continuous time, then zero-order-hold sampled) [proposal, docs/physics.md §4.2].

States (mechanical displacements, not OPD):
  piezo_displacement     x_p  [m]    fine-stage (VCM piezo) displacement relative to the carriage
  piezo_velocity         v_p  [m/s]  d x_p / dt
  carriage_displacement  x_c  [m]    carriage displacement (fringe-tracking part only)
Input:
  opd_command            u    [m OPD]
Outputs:
  opd                    kappa (x_p + x_c)  [m OPD], total DL OPD correction
  piezo_opd              kappa x_p          [m OPD], piezo share (stroke budget)

Equations, kappa = opd_per_displacement (= 2 for a cat's eye: moving the retro-reflector by x changes
the optical path by 2x [derived, retro-reflection geometry]):
  dx_p/dt = v_p
  dv_p/dt = w_p^2 (u/kappa - x_c - x_p) - 2 zeta_p w_p v_p      (piezo: 2nd-order low-pass, target = the
                                                                part of the command the carriage lacks)
  dx_c/dt = w_c x_p                                             (carriage: first-order follower that
                                                                offloads the piezo, bandwidth f_c)
with w_p = 2 pi piezo_frequency_hz, w_c = 2 pi carriage_bandwidth_hz.

Transfer function command -> opd:  H(s) = P(s) (s + w_c) / (s + w_c P(s)),
with P(s) = w_p^2 / (s^2 + 2 zeta w_p s + w_p^2) the piezo low-pass.
At DC x_p -> 0 and kappa x_c -> u: unit DC gain, piezo centred (offloaded). For w_c << w_p, H ~ P, so
the high-frequency response is the piezo's. Characteristic polynomial s^3 + 2 zeta w_p s^2 + w_p^2 s +
w_c w_p^2: stable iff w_c < 2 zeta w_p (Routh) [derived].

Defaults (config schema, section ``control.delay_line``; :class:`DelayLine`) [proposal]: piezo_frequency_hz =
300 ("a few hundred Hz"), piezo_damping = 0.7 (well damped, no resonance peak; a controlled piezo stage),
carriage_bandwidth_hz = 2 (slow, large-stroke offload); opd_per_displacement = 2 (cat's eye, a constant:
``DelayLine.opd_per_displacement``).
"""

STATE_LABELS = ("piezo_displacement", "piezo_velocity", "carriage_displacement")
OUTPUT_LABELS = ("opd", "piezo_opd")


def _check_positive(name: str, value: float) -> float:
    value = float(value)
    if not np.isfinite(value) or value <= 0.0:
        raise ValueError(f"{name} must be a positive finite number, got {value!r}")
    return value


def _is_number(v) -> bool:
    return isinstance(v, int | float) and not isinstance(v, bool)


@dataclass(frozen=True)
class DelayLine(ConfigParams):
    """Delay-line model parameters (config section ``control.delay_line``) [proposal, docs/physics.md §4.2].

    See :data:`delay_line_parameters_doc` for the equations. The three fields are the schema keys (no defaults
    here: :meth:`from_config` fills them from the schema); the cat's-eye factor ``opd_per_displacement`` is a
    constant of the design, not a config key.

    Parameters
    ----------
    piezo_frequency_hz : float
        Natural frequency ``f_p`` of the piezo fine stage [Hz] [proposal: "a few hundred Hz"], > 0.
    piezo_damping : float
        Damping ratio ``zeta_p`` of the piezo stage [-] [proposal], > 0.
    carriage_bandwidth_hz : float
        Bandwidth ``f_c`` of the carriage offload loop [Hz] [proposal], > 0 and
        ``< 2 piezo_damping piezo_frequency_hz`` (Routh stability of the model).

    Raises
    ------
    imod.config.cases.ConfigError
        (a ``ValueError``) non-finite or non-positive value, or an unstable carriage/piezo pair.
    """

    SECTION: ClassVar[str] = "control.delay_line"
    #: OPD per unit mechanical displacement [-]: 2 for a cat's eye (retro-reflection) [derived]
    opd_per_displacement: ClassVar[float] = 2.0

    piezo_frequency_hz: float
    piezo_damping: float
    carriage_bandwidth_hz: float

    def __post_init__(self) -> None:
        self.check_finite()
        s = self.SECTION
        for key in ("piezo_frequency_hz", "piezo_damping", "carriage_bandwidth_hz"):
            value = getattr(self, key)
            check(_is_number(value) and value > 0, s, key, value, "a number > 0")
        limit = 2.0 * self.piezo_damping * self.piezo_frequency_hz
        check(self.carriage_bandwidth_hz < limit, s, "carriage_bandwidth_hz", self.carriage_bandwidth_hz,
              f"< 2*piezo_damping*piezo_frequency_hz = {limit:.4g} for stability (Routh)")


def _continuous_model(delay_line: DelayLine) -> control.StateSpace:
    wp = 2.0 * np.pi * float(delay_line.piezo_frequency_hz)
    zeta = float(delay_line.piezo_damping)
    wc = 2.0 * np.pi * float(delay_line.carriage_bandwidth_hz)
    kappa = float(delay_line.opd_per_displacement)
    a = np.array([[0.0, 1.0, 0.0], [-wp**2, -2.0 * zeta * wp, -wp**2], [wc, 0.0, 0.0]])
    b = np.array([[0.0], [wp**2 / kappa], [0.0]])
    c = np.array([[kappa, 0.0, kappa], [kappa, 0.0, 0.0]])
    d = np.zeros((2, 1))
    return control.ss(
        a, b, c, d, inputs=["opd_command"], outputs=list(OUTPUT_LABELS), states=list(STATE_LABELS)
    )


def delay_line_model(delay_line: DelayLine, *, sample_rate_hz: float) -> control.StateSpace:
    """Discrete state-space model of one delay line, zero-order-hold sampled.

    See :data:`delay_line_parameters_doc` for the equations and the sources of the parameters.

    Parameters
    ----------
    delay_line : DelayLine
        Piezo and carriage parameters. States are mechanical displacements; input and outputs are OPD
        (``DelayLine.opd_per_displacement`` = 2, cat's eye, does not change the input/output map).
    sample_rate_hz : float
        Sampling rate of the discrete model [Hz]; ``dt = 1 / sample_rate_hz`` [s].

    Returns
    -------
    control.StateSpace
        Discrete system (``dt = 1/sample_rate_hz``), 3 states ``piezo_displacement`` [m],
        ``piezo_velocity`` [m/s], ``carriage_displacement`` [m]; input ``opd_command`` [m OPD]; outputs
        ``opd`` [m OPD] (total) and ``piezo_opd`` [m OPD].

    Raises
    ------
    ValueError
        ``delay_line`` is not a :class:`DelayLine`, or ``sample_rate_hz`` is not a positive finite number.
    """
    if not isinstance(delay_line, DelayLine):
        raise ValueError(f"delay_line must be a DelayLine, got {type(delay_line).__name__}")
    fs = _check_positive("sample_rate_hz", sample_rate_hz)
    sysc = _continuous_model(delay_line)
    sysd = sysc.sample(1.0 / fs, method="zoh")
    return control.ss(
        sysd.A, sysd.B, sysd.C, sysd.D, 1.0 / fs,
        inputs=["opd_command"], outputs=list(OUTPUT_LABELS), states=list(STATE_LABELS),
    )


def piezo_minus3db_frequency_hz(delay_line: DelayLine) -> float:
    """-3 dB frequency of the piezo 2nd-order low-pass [Hz].

    ``f_3dB = f_p sqrt(1 - 2 zeta^2 + sqrt((1 - 2 zeta^2)^2 + 1))`` [derived, standard 2nd-order result];
    1.0100 f_p for zeta = 0.7. The full DL model ``H`` equals ``P`` up to corrections of order
    ``f_c / f_p``, so this is also the DL bandwidth.

    Parameters
    ----------
    delay_line : DelayLine
        Uses ``piezo_frequency_hz`` [Hz] and ``piezo_damping`` [-].

    Returns
    -------
    float
        The -3 dB frequency [Hz].
    """
    q = 1.0 - 2.0 * delay_line.piezo_damping**2
    return float(delay_line.piezo_frequency_hz * np.sqrt(q + np.sqrt(q * q + 1.0)))


def steady_state(sys: control.StateSpace, u: float) -> np.ndarray:
    """Equilibrium state ``x = (I - A)^-1 B u`` of a discrete SISO-input system held at input ``u``.

    Parameters
    ----------
    sys : control.StateSpace
        Discrete system with one input (e.g. :func:`delay_line_model`).
    u : float
        Held input (for the DL: OPD command [m]).

    Returns
    -------
    numpy.ndarray, shape (n_state,)
    """
    a = np.asarray(sys.A)
    b = np.asarray(sys.B)[:, 0]
    return np.linalg.solve(np.eye(a.shape[0]) - a, b * float(u))


@dataclass(frozen=True)
class BlockResponse:
    """Exact response of a discrete single-input system over a block of ``m`` steps with a held input.

    With the state ``x_k`` at the start of block ``k`` and the input ``u_k`` held over its ``m`` steps:
    ``x_{k+1} = a_block x_k + b_block u_k`` and the output at sub-step ``i`` (sample ``k m + i``) is
    ``y = c_steps[:, i] @ x_k + d_steps[:, i] u_k``. Built by :func:`block_response`.

    Parameters
    ----------
    a_block : numpy.ndarray, shape (n_state, n_state)
        ``A^m``.
    b_block : numpy.ndarray, shape (n_state,)
        ``sum_{j<m} A^j B``.
    c_steps : numpy.ndarray, shape (n_output, m, n_state)
        ``C A^i``.
    d_steps : numpy.ndarray, shape (n_output, m)
        ``C sum_{j<i} A^j B + D``.
    c_mean : numpy.ndarray, shape (n_output, n_state)
        Block average of ``c_steps`` (boxcar integration over the block).
    d_mean : numpy.ndarray, shape (n_output,)
        Block average of ``d_steps``.
    """

    a_block: np.ndarray
    b_block: np.ndarray
    c_steps: np.ndarray
    d_steps: np.ndarray
    c_mean: np.ndarray
    d_mean: np.ndarray

    @property
    def n_substeps(self) -> int:
        """Number of steps ``m`` per block."""
        return int(self.d_steps.shape[1])

    def simulate(self, u_blocks: np.ndarray, x0: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
        """Outputs at every step for block-held inputs (vectorised reconstruction).

        Parameters
        ----------
        u_blocks : array_like, shape (n_block,)
            Input held over each block.
        x0 : array_like, shape (n_state,), optional
            State at the start of block 0 (zero by default).

        Returns
        -------
        y : numpy.ndarray, shape (n_output, n_block * m)
            Outputs at every step.
        x_start : numpy.ndarray, shape (n_block, n_state)
            State at the start of each block.
        """
        u_blocks = np.asarray(u_blocks, dtype=float)
        n_state = self.a_block.shape[0]
        x = np.zeros(n_state) if x0 is None else np.asarray(x0, dtype=float).copy()
        x_start = np.empty((u_blocks.size, n_state))
        for k, u in enumerate(u_blocks):
            x_start[k] = x
            x = self.a_block @ x + self.b_block * u
        return self.outputs(x_start, u_blocks), x_start

    def outputs(self, x_start: np.ndarray, u_blocks: np.ndarray) -> np.ndarray:
        """Outputs at every step from the block-start states and block inputs.

        Parameters
        ----------
        x_start : numpy.ndarray, shape (n_block, n_state)
        u_blocks : numpy.ndarray, shape (n_block,)

        Returns
        -------
        numpy.ndarray, shape (n_output, n_block * m)
        """
        y = np.einsum("oms,ks->okm", self.c_steps, x_start)
        y += self.d_steps[:, None, :] * np.asarray(u_blocks, dtype=float)[None, :, None]
        return y.reshape(y.shape[0], -1)


def block_response(sys: control.StateSpace, n_substeps: int) -> BlockResponse:
    """Precompute the :class:`BlockResponse` of a discrete single-input system over ``n_substeps`` steps.

    Parameters
    ----------
    sys : control.StateSpace
        Discrete system with one input.
    n_substeps : int
        Block length ``m`` [steps], e.g. simulation rate / sensor rate.

    Returns
    -------
    BlockResponse
        The block matrices (``a_block``, ``b_block``, ``c_steps``, ``d_steps``, ``c_mean``, ``d_mean``).
    """
    m = int(n_substeps)
    if m < 1 or m != n_substeps:
        raise ValueError(f"n_substeps must be a positive integer, got {n_substeps!r}")
    a = np.asarray(sys.A, dtype=float)
    b = np.asarray(sys.B, dtype=float)[:, 0]
    c = np.asarray(sys.C, dtype=float)
    d = np.asarray(sys.D, dtype=float)[:, 0]
    n = a.shape[0]
    c_steps = np.empty((c.shape[0], m, n))
    d_steps = np.empty((c.shape[0], m))
    a_pow = np.eye(n)
    b_sum = np.zeros(n)
    for i in range(m):
        c_steps[:, i, :] = c @ a_pow
        d_steps[:, i] = c @ b_sum + d
        b_sum = a_pow @ b + b_sum
        a_pow = a @ a_pow
    return BlockResponse(
        a_block=a_pow, b_block=b_sum, c_steps=c_steps, d_steps=d_steps,
        c_mean=c_steps.mean(axis=1), d_mean=d_steps.mean(axis=1),
    )
