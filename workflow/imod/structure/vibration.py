"""Narrow-band mirror vibrations of a telescope (the UT machinery lines seen by the MANHATTAN II accelerometers).

The line library is a data table (``data/vibration/UT_vibration_lines.csv``; its header states the source of every
row): per telescope (UT1..UT4), mirror (M1..M7) and line the centre frequency f0 [Hz], the PSD full width at half
maximum W [Hz], the line's rms optical path for one telescope (OPL, [nm]) and optionally a frequency wander
[Hz]. Only single-mirror rows of the telescope enter a model: the coherent combinations (``M1-M3``, ``M4-M7``,
``M1-M7``) would count the same motion twice, rows without an amplitude are not lines, and rows below
``min_frequency_hz`` (10 Hz: the table flags them as accelerometer-noise and high-pass dominated) are dropped.

Mirror motion. The table's OPL is the accelerometer displacement along the mirror normal times the MANHATTAN II
geometric factor g (table header, from the MNII software: M1 2, M2 2, M3 sqrt 2, M4 sqrt 2, M5 1.9941, M6 1.8083,
M7 1.9822), so the rms displacement x = OPL / g is applied as the LOM perturbation ``<mirror>_tz`` (translation
along the element's vertex normal) and the OPD, image motion and every other beam-state row follow from the
optics (M1: Z1 = -1.98 tz in the UT LOM, 2 x the displacement times the paraboloid's pupil-mean obliquity).

Line process. Each line is a narrow-band Gaussian process: a complex Ornstein-Uhlenbeck envelope A(t) (correlation
exp(-pi W |tau|), E|A|^2 = sigma^2) on a carrier of slowly wandering frequency,

    x(t) = sqrt(2) Re{ A(t) exp(i phi(t)) },   phi(t) = 2 pi int (f0 + df(t)) dt,

whose autocorrelation with df = 0 is sigma^2 exp(-pi W |tau|) cos(2 pi f0 tau): a Lorentzian line of FWHM W and
variance sigma^2 (the narrow-band limit of a lightly damped resonance, damping ratio zeta = W / (2 f0), driven by
white noise).

Envelope nodes (issue 17). The envelope is drawn exactly (an AR(1) with rho_D = exp(-pi W D dt)) on nodes every
D = :func:`envelope_step` samples (the largest of 1, 2, 4, .., ``ENVELOPE_MAX_STEP`` with pi W D dt <=
``ENVELOPE_TOLERANCE``) and linearly interpolated between them, the nodes scaled by 1 / sqrt(c),
c = 1 - (1 - rho_D) (D^2 - 1) / (3 D^2), so that the record's mean variance stays sigma^2 exactly. The variance
ripples within each node interval by at most (1 - rho_D) / 2 <= ENVELOPE_TOLERANCE / 2 = 2 % (a cyclostationary
modulation at fs / D, well below the 1 / (2 sqrt(pi W T)) seed scatter of the rms, 9 % for W = 1 Hz over 10 s),
and the interpolation keeps the Lorentzian's core (the envelope spectrum is multiplied by sinc^2(f D dt) >= 0.9998
within its FWHM) but not its far tail: beyond fs / 2D from f0, where the Lorentzian has 2 W D / (pi fs) <= 0.8 % of
the line's power, the interpolated line has < 0.1 % (the rest is in the core, whose variance is kept; measured for
W = 1..10 Hz, ``tests/unit/test_structure_vibration.py``). The carrier of a
line without wander is exp(i (2 pi u + 2 pi f0 dt (k + 1))) in closed form. Cost per line and sample: 2 / D
normal draws instead of 2 (the draws were the model's largest cost: 1e7 per 10 s of 8 UT arms).

Frequency wander. df(t) is an Ornstein-Uhlenbeck frequency wander of rms ``drift_hz`` and correlation time
``drift_time_s`` (0: none). The table widths are resolution-limited upper bounds (0.488 Hz bins, one month of
data, so they already contain the month's wander): the default adds no drift [assumption A2 of the table
proposes 0.5 Hz where a model needs one].

Record length. The rms estimated over a record of length T scatters between seeds by
``rms_relative_scatter(W, T) = 1 / (2 sqrt(B T))`` (relative standard deviation), with the statistical bandwidth
B = (int G df)^2 / int G^2 df = pi W of a Lorentzian of FWHM W (= 2 x its equivalent noise bandwidth pi W / 2):
the variance estimate (1/T) int x^2 dt has relative variance 1 / (B T) for T >> 1/B (Bendat & Piersol, Random
Data, 4th ed., Sect. 8.2.1), and the rms half its relative scatter.
"""

from __future__ import annotations

import csv
import re
from dataclasses import dataclass
from pathlib import Path
from typing import ClassVar

import numpy as np

from imod.config.params import ConfigParams, check

__all__ = ["ENVELOPE_MAX_STEP", "ENVELOPE_TOLERANCE", "MNII_GEOMETRIC_FACTOR", "Vibration", "VibrationLine",
           "envelope_step", "line_envelope_nodes", "line_phase_rad", "line_psd", "line_series", "read_vibration_lines",
           "record_length_s", "rms_relative_scatter", "telescope_id_for_station", "vibration_displacements"]

#: longest envelope node step [samples] (module docstring, "Envelope nodes"); a power of two
ENVELOPE_MAX_STEP = 16
#: largest pi W D dt of an envelope node step (1 - rho_D <= this: variance ripple <= half of it)
ENVELOPE_TOLERANCE = 0.04

#: OPL per mirror-normal displacement of the MANHATTAN II software (S1 in the table header: mn2_dashboard_functions,
#: "checked with Salman on Aug 13 2022"); M1/M2 normal incidence, M3/M4 45 deg folds
MNII_GEOMETRIC_FACTOR = {"M1": 2.0, "M2": 2.0, "M3": float(np.sqrt(2.0)), "M4": float(np.sqrt(2.0)),
                         "M5": 1.9941, "M6": 1.8083, "M7": 1.9822}


@dataclass(frozen=True)
class Vibration(ConfigParams):
    """Vibration lines of one telescope type (config ``telescopes.<T>.vibration``).

    Parameters
    ----------
    enabled : bool
        Apply the lines (false: no vibration).
    table : str
        Line table (CSV, header ``telescope,mirror,axis,frequency_hz,width_hz,opd_rms_nm,drift_hz,source,note``).
    telescope_id : str
        Table telescope whose lines an arm gets: ``station`` (U1 -> UT1 .. U4 -> UT4 from the arm's station) or
        a table name (``UT1`` .. ``UT4``) for every arm of the type.
    mirrors : list of str
        Mirrors whose single-mirror rows are applied (each needs ``<mirror>_tz`` in the LOM).
    min_frequency_hz : float
        Lines below this frequency are dropped [Hz] (the table flags < 10 Hz as accelerometer-noise dominated).
    drift_hz : float
        Rms frequency wander of rows without a ``drift_hz`` value [Hz] (0: none).
    drift_time_s : float
        Correlation time of the frequency wander [s].
    seed : int
        Seed of the line series (arm ``a`` draws from ``seed + 1000 a``).
    """

    SECTION: ClassVar[str] = "telescopes.*.vibration"

    enabled: bool
    table: str
    telescope_id: str
    mirrors: list
    min_frequency_hz: float
    drift_hz: float
    drift_time_s: float
    seed: int

    def __post_init__(self):
        self.check_finite()
        s = self.SECTION
        check(isinstance(self.enabled, bool), s, "enabled", self.enabled, "true or false")
        check(self.telescope_id == "station" or re.fullmatch(r"UT[1-4]", str(self.telescope_id)) is not None, s,
              "telescope_id", self.telescope_id, "'station' or one of UT1..UT4")
        check(all(m in MNII_GEOMETRIC_FACTOR for m in self.mirrors), s, "mirrors", self.mirrors,
              f"mirrors among {sorted(MNII_GEOMETRIC_FACTOR)}")
        check(self.min_frequency_hz >= 0, s, "min_frequency_hz", self.min_frequency_hz, "a value >= 0")
        check(self.drift_hz >= 0, s, "drift_hz", self.drift_hz, "a value >= 0")
        check(self.drift_time_s > 0, s, "drift_time_s", self.drift_time_s, "a value > 0")
        check(isinstance(self.seed, int) and self.seed >= 0, s, "seed", self.seed, "an integer >= 0")


@dataclass(frozen=True)
class VibrationLine:
    """One narrow-band line on one mirror.

    Parameters
    ----------
    telescope : str
        Table telescope (``UT1`` ..).
    mirror : str
        Mirror (``M1`` ..).
    frequency_hz : float
        Line centre f0 [Hz].
    width_hz : float
        PSD FWHM W [Hz].
    opl_rms_m : float
        Rms optical path of the line for one telescope, as tabulated [m].
    displacement_rms_m : float
        Rms mirror displacement along its normal, ``opl_rms_m / g`` [m].
    drift_hz : float
        Rms frequency wander [Hz].
    source : str
        The row's source.
    """

    telescope: str
    mirror: str
    frequency_hz: float
    width_hz: float
    opl_rms_m: float
    displacement_rms_m: float
    drift_hz: float
    source: str


def telescope_id_for_station(station: str) -> str:
    """Table telescope of a UT station: ``U1`` -> ``UT1`` (stations U1..U4 carry UT1..UT4).

    Parameters
    ----------
    station : str
        Station name.

    Returns
    -------
    str
    """
    m = re.fullmatch(r"U([1-4])", str(station))
    if m is None:
        raise ValueError(f"station {station!r}: telescope_id 'station' needs a UT station U1..U4 (set "
                         "telescopes.<T>.vibration.telescope_id to UT1..UT4)")
    return f"UT{m.group(1)}"


def read_vibration_lines(path: str | Path, telescope: str, vibration: Vibration) -> list[VibrationLine]:
    """The lines of one telescope from the table (single-mirror piston rows with an amplitude; module docstring).

    Parameters
    ----------
    path : str or Path
        The line table.
    telescope : str
        Table telescope (``UT1`` .. ``UT4``).
    vibration : Vibration
        Mirrors, minimum frequency and default drift.

    Returns
    -------
    list of VibrationLine
        In table order.
    """
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"{path}: vibration line table not found")
    out = []
    with path.open(newline="") as fh:
        for r in csv.DictReader(line for line in fh if not line.startswith("#")):
            if (r["telescope"] != telescope or r["mirror"] not in vibration.mirrors or r["axis"] != "piston"
                    or not r["opd_rms_nm"] or not r["frequency_hz"]):
                continue
            f0 = float(r["frequency_hz"])
            if f0 < vibration.min_frequency_hz:
                continue
            opl = float(r["opd_rms_nm"]) * 1e-9
            width = float(r["width_hz"]) if r["width_hz"] else 0.488      # one S1 frequency bin [assumption]
            drift = float(r["drift_hz"]) if r["drift_hz"] else vibration.drift_hz
            out.append(VibrationLine(telescope=telescope, mirror=r["mirror"], frequency_hz=f0, width_hz=width,
                                     opl_rms_m=opl, displacement_rms_m=opl / MNII_GEOMETRIC_FACTOR[r["mirror"]],
                                     drift_hz=drift, source=r["source"]))
    return out


def line_psd(f_hz, *, frequency_hz: float, width_hz: float, rms: float) -> np.ndarray:
    """One-sided PSD of a line without drift [rms^2/Hz]: the Lorentzian of FWHM W plus its negative-frequency image.

    Parameters
    ----------
    f_hz : array_like
        Frequencies [Hz] (>= 0).
    frequency_hz : float
        Line centre f0 [Hz].
    width_hz : float
        FWHM W [Hz].
    rms : float
        Line rms (``int_0^inf G df = rms^2``).

    Returns
    -------
    ndarray
    """
    f = np.asarray(f_hz, float)
    g = width_hz / 2.0
    lor = lambda x: (g / np.pi) / (x ** 2 + g ** 2)                      # noqa: E731  unit-area Lorentzian
    return rms ** 2 * (lor(f - frequency_hz) + lor(f + frequency_hz))


def line_series(line: VibrationLine, *, sample_rate_hz: float, n_samples: int, rng: np.random.Generator,
                drift_time_s: float = 10.0, amplitude: str = "displacement") -> np.ndarray:
    """One realisation of a line (module docstring), stationary from the first sample.

    Parameters
    ----------
    line : VibrationLine
    sample_rate_hz : float
        Sample rate [Hz].
    n_samples : int
        Samples.
    rng : numpy.random.Generator
        Draws 2 n_nodes (envelope nodes, :func:`line_envelope_nodes`) and, with drift, n + 1 (wander) standard
        normals, in that order, then the start phase.
    drift_time_s : float
        Correlation time of the frequency wander [s].
    amplitude : {"displacement", "opl"}
        Rms of the series: ``displacement_rms_m`` or ``opl_rms_m``.

    Returns
    -------
    ndarray, shape (n_samples,)
        [m]
    """
    sigma = line.displacement_rms_m if amplitude == "displacement" else line.opl_rms_m
    dt = 1.0 / sample_rate_hz
    step = envelope_step(line.width_hz, sample_rate_hz)
    nodes = line_envelope_nodes(line, n_samples, dt, step, rng, sigma)
    k = np.arange(n_samples)
    f = (k % step) / step                                                # linear between the nodes
    env = (1.0 - f) * nodes[k // step] + f * nodes[np.minimum(k // step + 1, len(nodes) - 1)]
    phase = line_phase_rad(line, n_samples, dt, drift_time_s, rng)
    return np.sqrt(2.0) * np.real(env * np.exp(1j * phase))


def envelope_step(width_hz: float, sample_rate_hz: float) -> int:
    """Envelope node step D [samples] of a line: the largest of 1, 2, 4, .., :data:`ENVELOPE_MAX_STEP` with
    pi W D / fs <= :data:`ENVELOPE_TOLERANCE` (module docstring, "Envelope nodes").

    Parameters
    ----------
    width_hz : float
        Line FWHM W [Hz].
    sample_rate_hz : float
        Sample rate fs [Hz].

    Returns
    -------
    int
    """
    d = 1
    while 2 * d <= ENVELOPE_MAX_STEP and np.pi * width_hz * 2 * d / sample_rate_hz <= ENVELOPE_TOLERANCE:
        d *= 2
    return d


def line_envelope_nodes(line: VibrationLine, n_samples: int, dt_s: float, step: int, rng: np.random.Generator,
                        sigma: float) -> np.ndarray:
    """Complex envelope A of a line at its nodes, samples 0, D, 2D, .. (covering n_samples - 1), stationary start.

    The Ornstein-Uhlenbeck envelope sampled every D dt (AR(1), rho_D = exp(-pi W D dt)), scaled by 1 / sqrt(c),
    c = 1 - (1 - rho_D) (D^2 - 1) / (3 D^2): the mean variance of its linear interpolation over a node interval
    (module docstring).

    Parameters
    ----------
    line : VibrationLine
    n_samples : int
    dt_s : float
        Sample interval [s].
    step : int
        Node step D [samples] (:func:`envelope_step`).
    rng : numpy.random.Generator
        Draws 2 n_nodes standard normals (real parts, then imaginary parts).
    sigma : float
        Line rms (E|A|^2 = sigma^2 on average over the interpolated record).

    Returns
    -------
    ndarray, complex, shape (ceil((n_samples - 1) / D) + 1,)
    """
    from scipy.signal import lfilter

    n_nodes = -(-(max(int(n_samples), 1) - 1) // step) + 1
    rho = np.exp(-np.pi * line.width_hz * dt_s * step)
    c = 1.0 - (1.0 - rho) * (step * step - 1) / (3.0 * step * step)
    w = rng.standard_normal((2, n_nodes))
    w *= sigma / np.sqrt(2.0 * c)
    w[:, 0] /= np.sqrt(max(1.0 - rho ** 2, 1e-300))                    # stationary start: A_0 ~ CN(0, sigma^2 / c)
    env = lfilter([np.sqrt(1.0 - rho ** 2)], [1.0, -rho], w, axis=-1)
    return env[0] + 1j * env[1]


def line_phase_rad(line: VibrationLine, n_samples: int, dt_s: float, drift_time_s: float,
                   rng: np.random.Generator) -> np.ndarray:
    """Phase of a vibration line: uniform start, frequency wandering as an AR(1) of rms ``drift_hz``.

    Parameters
    ----------
    line : VibrationLine
        Its ``frequency_hz`` and ``drift_hz`` [Hz] are used.
    n_samples : int
        Samples.
    dt_s : float
        Sample interval [s].
    drift_time_s : float
        Correlation time of the frequency wander [s].
    rng : numpy.random.Generator
        Draws, with drift, n + 1 standard normals, then one uniform (the start phase).

    Returns
    -------
    ndarray, shape (n_samples,)
        Phase [rad], 2 pi (phi0 + cumulative sum of f dt); without wander 2 pi (phi0 + f0 dt (k + 1)).
    """
    from scipy.signal import lfilter

    if line.drift_hz <= 0:       # constant frequency: the cumulative sum in closed form (no rounding build-up)
        return 2 * np.pi * rng.uniform() + 2 * np.pi * (line.frequency_hz * dt_s) * np.arange(1, n_samples + 1)
    freq = np.full(n_samples, line.frequency_hz)
    r = np.exp(-dt_s / drift_time_s)
    e = rng.standard_normal(n_samples + 1) * line.drift_hz
    e[1:] *= np.sqrt(1.0 - r ** 2)
    freq = freq + lfilter([1.0], [1.0, -r], e)[1:]
    return 2 * np.pi * rng.uniform() + 2 * np.pi * np.cumsum(freq) * dt_s


def vibration_displacements(lines: list[VibrationLine], mirrors: list[str], *, sample_rate_hz: float,
                            n_samples: int, seed: int, drift_time_s: float = 10.0) -> np.ndarray:
    """Mirror-normal displacement series of every mirror, the sum of its lines (independent lines).

    Parameters
    ----------
    lines : list of VibrationLine
    mirrors : list of str
        Output rows.
    sample_rate_hz : float
        [Hz]
    n_samples : int
    seed : int
        One generator ``default_rng(seed)`` draws the lines in list order (:func:`line_series`).
    drift_time_s : float
        [s]

    Returns
    -------
    ndarray, shape (len(mirrors), n_samples)
        [m]
    """
    rng = np.random.default_rng(seed)
    out = np.zeros((len(mirrors), n_samples))
    for line in lines:
        out[mirrors.index(line.mirror)] += line_series(line, sample_rate_hz=sample_rate_hz, n_samples=n_samples,
                                                       rng=rng, drift_time_s=drift_time_s)
    return out


def rms_relative_scatter(width_hz: float, record_s: float) -> float:
    """Relative standard deviation between seeds of the rms of a Lorentzian line over a record (module docstring).

    Parameters
    ----------
    width_hz : float
        Line (or mode) FWHM W [Hz]; a mode of frequency f and damping ratio zeta has W = 2 zeta f.
    record_s : float
        Record length T [s].

    Returns
    -------
    float
        ``1 / (2 sqrt(pi W T))``.
    """
    return 1.0 / (2.0 * np.sqrt(np.pi * width_hz * record_s))


def record_length_s(width_hz: float, scatter: float) -> float:
    """Record length [s] for which :func:`rms_relative_scatter` equals ``scatter``: ``1 / (4 pi W scatter^2)``.

    Parameters
    ----------
    width_hz : float
        FWHM W [Hz].
    scatter : float
        Relative standard deviation of the rms between seeds.

    Returns
    -------
    float
    """
    return 1.0 / (4.0 * np.pi * width_hz * scatter ** 2)
