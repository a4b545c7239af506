"""Fringe sensor unit (FSU) model: FINITO-like H-band phase sensor.

Facts (``docs/physics.md`` §4.2): FINITO is a two/three-beam H-band fringe sensor that
measures OPD pair-wise and feeds the delay-line loop [sourced: Gai et al. 2003]; it "controls the internal
OPD with a temporal modulation" [sourced: FSU-models abstract]; its sampling rate is of order 1 kHz
[unverified?]. The seed paper (§3.2.1) feeds the FSU through dichroic optics in a band different from the
science instrument's (VINCI, K band).

Model [proposal]: the temporal modulation of FINITO is summarised by an ABCD-like four-bin phase
estimator over one sensor sample (``n_pixels = 4`` intensity samples per fringe period). Each sample
returns the phase of the fringe averaged (boxcar) over the sample period, with white Gaussian phase
noise, wrapped to (-pi, pi] (the sensor cannot tell fringes apart, ambiguity lambda). The coherence
envelope of the H band (top-hat spectrum of width ``bandwidth_m``) reduces the fringe contrast away from
zero OPD. Not modelled: contrast loss from OPD motion within a sample, group-delay sensing, fringe search.

Single-mode flux and lock (issue 13). FINITO is a single-mode fibre sensor: the photons of arm ``i`` in a sample
are ``N_i = eta_i n_i`` with ``n_i`` the full-aperture flux through the FSU throughput
(:meth:`FringeSensorConfig.arm_photons_per_sample`) and ``eta_i`` the arm's H-band fibre coupling of that
sample (:mod:`imod.control.injection`). The fringe amplitude of a baseline goes with ``2 sqrt(N_1 N_2)`` and its
photon noise with ``N_1 + N_2``, so the ABCD phase noise generalises to

    sigma_phi = sqrt(2 (N_1 + N_2 + n_pix sigma_ron^2)) / (V_eff 2 sqrt(N_1 N_2)),

which is the formula of :meth:`FringeSensor.noise_rms_rad` for ``N_1 = N_2 = N/2``. The fringe S/N of a sample is
``1 / sigma_phi`` at zero OPD (:func:`fringe_snr`). Lock (:func:`lock_state`) [assumption, the FINITO lock
logic is not public]: the loop is locked while the expected S/N of the sample (from the flux, not an estimate
with its own noise) is >= ``lock_threshold_snr``; it loses lock at the first sample below, and re-locks once
the S/N has been back above the threshold for ``relock_time_s`` (confirmation). While unlocked the controller
holds its command (:mod:`imod.control.loop`). A fringe search or group-delay re-acquisition is not modelled: on
re-lock the phase loop closes on the fringe nearest to the current OPD (which may be a whole number of
wavelengths away from the white-light fringe).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import ClassVar

import numpy as np

from imod.config.params import ConfigParams, check
from imod.photometry import photon_rate

__all__ = ["FringeSensor", "FringeSensorConfig", "fringe_snr", "lock_state", "wrap_phase"]

_V_FLOOR = 1e-12  # relative floor on the effective visibility (avoids NaN at envelope zeros)
_SIG_MAX = 1e6  # cap on the phase-noise numerator per sample [rad] (no flux: a uniform random phase, not inf)


def fringe_snr(photons_1: np.ndarray | float, photons_2: np.ndarray | float, *, visibility: float,
               read_noise_e: float, n_pixels: int = 4) -> np.ndarray:
    """Fringe S/N of one ABCD sample at zero OPD: ``V 2 sqrt(N_1 N_2) / sqrt(2 (N_1 + N_2 + n_pix sigma_ron^2))``.

    The inverse of the phase-noise rms (module docstring; Shao et al. 1988, A&A 193, 357 for the ABCD estimate,
    [unverified: constant factor]): the coherent signal goes with ``sqrt(N_1 N_2)``, the photon noise with
    ``N_1 + N_2``. For ``N_1 = N_2 = N/2`` it is ``V N / sqrt(2 (N + n_pix sigma_ron^2))``, the S/N of
    :meth:`FringeSensor.noise_rms_rad`.

    Parameters
    ----------
    photons_1, photons_2 : array_like (broadcastable)
        Detected photo-electrons of the two beams in the sample [e-], >= 0.
    visibility : float
        Fringe visibility at zero OPD [-].
    read_noise_e : float
        Read noise per pixel and read [e- rms].
    n_pixels : int
        Pixels read per phase estimate (4 for ABCD).

    Returns
    -------
    numpy.ndarray
        S/N [-] (0 where either beam has no photons; ``inf`` for infinite fluxes and no read noise).
    """
    n1 = np.asarray(photons_1, dtype=float)
    n2 = np.asarray(photons_2, dtype=float)
    with np.errstate(invalid="ignore", divide="ignore"):
        snr = visibility * 2.0 * np.sqrt(n1 * n2) / np.sqrt(2.0 * (n1 + n2 + n_pixels * read_noise_e**2))
    return np.where((n1 > 0) & (n2 > 0), np.nan_to_num(snr, nan=np.inf), 0.0)


def lock_state(snr: np.ndarray, threshold: float, relock_samples: int) -> np.ndarray:
    """Lock state of the fringe tracker per sample from the fringe S/N (see the module docstring).

    Sample ``k`` of a baseline is "ok" when ``snr_k >= threshold``. The loop is locked from sample 0 if it is ok
    (the acquisition found the fringes before t = 0), loses lock at the first sample that is not ok, and re-locks
    after ``relock_samples`` consecutive ok samples (the confirmation time): a run of ok samples starting at
    ``s > 0`` is locked from ``s + relock_samples`` to its end. ``threshold <= 0``: always locked.

    Parameters
    ----------
    snr : array_like, shape (..., n_sample)
        Fringe S/N per sample [-].
    threshold : float
        Lock threshold on the S/N [-].
    relock_samples : int
        Confirmation samples before re-lock, >= 0.

    Returns
    -------
    numpy.ndarray of bool, shape of ``snr``
    """
    snr = np.asarray(snr, dtype=float)
    if threshold <= 0.0:
        return np.ones(snr.shape, dtype=bool)
    ok = snr >= threshold
    idx = np.broadcast_to(np.arange(ok.shape[-1]), ok.shape)
    prev = np.concatenate([np.zeros(ok.shape[:-1] + (1,), dtype=bool), ok[..., :-1]], axis=-1)
    start = np.maximum.accumulate(np.where(ok & ~prev, idx, 0), axis=-1)   # start of the current ok run
    return ok & ((idx - start >= int(relock_samples)) | (start == 0) & ok[..., :1])


def wrap_phase(phase_rad: np.ndarray | float) -> np.ndarray:
    """Wrap phases to the interval (-pi, pi] [rad].

    Parameters
    ----------
    phase_rad : array_like
        Phases [rad] (any shape).

    Returns
    -------
    numpy.ndarray
        Same shape, in (-pi, pi] [rad].
    """
    return np.pi - np.mod(np.pi - np.asarray(phase_rad, dtype=float), 2.0 * np.pi)


@dataclass(frozen=True)
class FringeSensor:
    """FINITO-like fringe sensor: wrapped phase of the sample-averaged OPD plus photon/read noise.

    The sensor model. Its fields are those of the config section ``control.fringe_sensor``
    (:class:`FringeSensorConfig`, where the defaults quoted below live) less ``throughput``, plus the derived
    ``photons_per_sample`` (:meth:`FringeSensorConfig.photons_per_sample`) and the fixed ``n_pixels``; build it
    with :meth:`FringeSensorConfig.sensor`. No field but ``n_pixels`` has a default.

    Parameters
    ----------
    wavelength_m : float
        Effective wavelength [m]; 1.65e-6 = H-band centre [sourced: FINITO is an H-band sensor; band
        centre is the standard Johnson/Bessell H value, unverified].
    bandwidth_m : float
        Spectral width of the (top-hat) band [m]; 0.30e-6 ~ H-band width [unverified]. Coherence length
        ``wavelength_m**2 / bandwidth_m`` = 9.1 um for the defaults [derived].
    sample_rate_hz : float
        Sensor sampling rate [Hz] (one phase estimate per sample); 1000 [unverified?: "of order 1 kHz"].
    latency_samples : int
        Extra delay, in sensor samples, between the end of a sample's integration and the instant the
        command computed from it is applied (read-out + computation + DL transport, including the
        "one sample delay" of the piezo in the docs/physics.md §4.2 proposal); 1 [proposal: "1-2 frames latency"].
    photons_per_sample : float
        Detected photo-electrons per sensor sample, all pixels together [e-]. E.g. 1000 [assumption]:
        H = 1.8 on a 0.35 m siderostat at 1 kHz with 2 % end-to-end throughput, using the H zero point
        1.13e-9 W m^-2 um^-1 [unverified, Bessell et al. 1998] -> 9.4e9 photons s^-1 m^-2 um^-1 at H = 0
        [derived]. ``numpy.inf`` gives a noise-free sensor.
    visibility : float
        Fringe visibility at zero OPD (object x instrument) [-], in (0, 1]; 0.8 [assumption].
    read_noise_e : float
        Detector read noise per pixel and read [e- rms]; 10 [unverified: HgCdTe PICNIC-class array].
    n_pixels : int
        Pixels (intensity samples) read per phase estimate; 4 for ABCD [Shao et al. 1988].
    lock_threshold_snr : float
        Fringe S/N below which the loop loses lock [-] (:func:`lock_state`); 0 (the default of this model
        class): no lock detection, always locked. The config default is the schema's.
    relock_time_s : float
        Confirmation time with the S/N back above the threshold before re-lock [s], >= 0.
    """

    wavelength_m: float
    bandwidth_m: float
    sample_rate_hz: float
    latency_samples: int
    photons_per_sample: float
    visibility: float
    read_noise_e: float
    n_pixels: int = 4
    lock_threshold_snr: float = 0.0
    relock_time_s: float = 0.0

    def __post_init__(self) -> None:
        for name in ("wavelength_m", "sample_rate_hz", "photons_per_sample"):
            value = float(getattr(self, name))
            if not value > 0.0 or math.isnan(value):
                raise ValueError(f"FringeSensor.{name} must be > 0, got {value!r}")
        for name in ("wavelength_m", "sample_rate_hz", "bandwidth_m", "read_noise_e"):
            if not math.isfinite(float(getattr(self, name))):
                raise ValueError(f"FringeSensor.{name} must be finite, got {getattr(self, name)!r}")
        if self.bandwidth_m < 0.0:
            raise ValueError(f"FringeSensor.bandwidth_m must be >= 0, got {self.bandwidth_m!r}")
        if self.read_noise_e < 0.0:
            raise ValueError(f"FringeSensor.read_noise_e must be >= 0, got {self.read_noise_e!r}")
        if not 0.0 < self.visibility <= 1.0:
            raise ValueError(f"FringeSensor.visibility must be in (0, 1], got {self.visibility!r}")
        if int(self.latency_samples) != self.latency_samples or self.latency_samples < 0:
            raise ValueError(
                f"FringeSensor.latency_samples must be an integer >= 0, got {self.latency_samples!r}"
            )
        if int(self.n_pixels) != self.n_pixels or self.n_pixels < 1:
            raise ValueError(f"FringeSensor.n_pixels must be an integer >= 1, got {self.n_pixels!r}")
        for name in ("lock_threshold_snr", "relock_time_s"):
            value = float(getattr(self, name))
            if not (math.isfinite(value) and value >= 0.0):
                raise ValueError(f"FringeSensor.{name} must be finite and >= 0, got {value!r}")

    @property
    def relock_samples(self) -> int:
        """Confirmation time in sensor samples, ``ceil(relock_time_s sample_rate_hz)`` (to 1e-9)."""
        return int(math.ceil(float(self.relock_time_s) * float(self.sample_rate_hz) - 1e-9))

    def snr(self, photons_1: np.ndarray | float, photons_2: np.ndarray | float) -> np.ndarray:
        """Fringe S/N at zero OPD for the beams' photo-electrons per sample (:func:`fringe_snr`).

        Parameters
        ----------
        photons_1, photons_2 : array_like
            Photo-electrons of the two beams per sample [e-].

        Returns
        -------
        numpy.ndarray
            S/N [-]; ``inf`` for a noise-free sensor.
        """
        if self.noise_free:
            return np.full(np.broadcast(np.asarray(photons_1), np.asarray(photons_2)).shape, np.inf)
        return fringe_snr(photons_1, photons_2, visibility=float(self.visibility),
                          read_noise_e=float(self.read_noise_e), n_pixels=int(self.n_pixels))

    @property
    def wavenumber_width_per_m(self) -> float:
        """Spectral width in wavenumber ``Delta sigma = Delta lambda / lambda^2`` [1/m]."""
        return self.bandwidth_m / self.wavelength_m**2

    @property
    def noise_free(self) -> bool:
        """True when ``photons_per_sample`` is infinite (no photon or read noise)."""
        return math.isinf(self.photons_per_sample)

    def effective_visibility(self, opd_m: np.ndarray | float) -> np.ndarray:
        """Fringe contrast at OPD ``opd_m`` [m]: ``V_eff = V |sinc(pi Delta sigma opd)|``, sinc x = sin x / x.

        Top-hat spectrum of wavenumber width ``Delta sigma`` [derived: Fourier transform of the band].

        Parameters
        ----------
        opd_m : array_like
            OPD [m] (any shape).

        Returns
        -------
        numpy.ndarray, same shape as ``opd_m``
        """
        return self.visibility * np.abs(np.sinc(self.wavenumber_width_per_m * np.asarray(opd_m, dtype=float)))

    def noise_rms_rad(self, opd_m: np.ndarray | float) -> np.ndarray:
        """Phase-noise rms of one ABCD-like phase estimate [rad].

        ``sigma_phi = sqrt(2 (N + n_pix sigma_ron^2)) / (V_eff N)`` with ``N = photons_per_sample``,
        ``sigma_ron = read_noise_e`` and ``V_eff`` from :meth:`effective_visibility`; the standard
        ABCD estimate (Shao et al. 1988, A&A 193, 357) [unverified: constant factor]. ``V_eff`` is
        floored at ``1e-12 V`` so that at a zero of the envelope the estimate becomes a (numerically)
        uniform random phase instead of NaN; zero for a noise-free sensor.

        Parameters
        ----------
        opd_m : array_like
            OPD seen by the sensor [m] (any shape).

        Returns
        -------
        numpy.ndarray, same shape as ``opd_m`` [rad]
        """
        v_eff = self.effective_visibility(opd_m)
        if self.noise_free:
            return np.zeros_like(v_eff)
        v_eff = np.maximum(v_eff, _V_FLOOR * self.visibility)
        return self._noise_numerator() / (v_eff * self.photons_per_sample)

    def _noise_numerator(self) -> float:
        """``sqrt(2 (N + n_pix sigma_ron^2))`` [e-]."""
        n = float(self.photons_per_sample)
        return math.sqrt(2.0 * (n + self.n_pixels * self.read_noise_e**2))

    def noise_rms_m(self, opd_m: np.ndarray | float) -> np.ndarray:
        """OPD-noise rms of one estimate [m]: ``lambda / (2 pi) * noise_rms_rad``.

        Parameters
        ----------
        opd_m : array_like
            OPD seen by the sensor [m] (any shape).

        Returns
        -------
        numpy.ndarray, same shape as ``opd_m`` [m]
        """
        return self.wavelength_m / (2.0 * np.pi) * self.noise_rms_rad(opd_m)

    def measure_from_normal(self, opd_mean_m: np.ndarray | float, normal: np.ndarray | float) -> np.ndarray:
        """Measured OPD for given standard-normal deviates (deterministic core of :meth:`measure`).

        ``(lambda / 2 pi) wrap(2 pi opd / lambda + sigma_phi(opd) z)``, wrap to (-pi, pi].

        Parameters
        ----------
        opd_mean_m : array_like
            OPD averaged over the sensor sample [m].
        normal : array_like, broadcastable to ``opd_mean_m``
            Standard-normal deviates ``z`` [-].

        Returns
        -------
        numpy.ndarray [m], in (-lambda/2, lambda/2]
        """
        opd = np.asarray(opd_mean_m, dtype=float)
        phase = 2.0 * np.pi / self.wavelength_m * opd
        if not self.noise_free:
            phase = phase + self.noise_rms_rad(opd) * np.asarray(normal, dtype=float)
        return self.wavelength_m / (2.0 * np.pi) * wrap_phase(phase)

    def measure(self, opd_mean_m: np.ndarray | float, rng: np.random.Generator) -> np.ndarray:
        """One noisy, wrapped OPD measurement per element of ``opd_mean_m`` [m].

        Parameters
        ----------
        opd_mean_m : array_like
            OPD averaged over the sensor sample [m] (any shape).
        rng : numpy.random.Generator
            Source of the noise; draws ``rng.standard_normal(shape)`` once (also when noise-free).

        Returns
        -------
        numpy.ndarray, same shape as ``opd_mean_m`` [m], in (-lambda/2, lambda/2]
        """
        normal = rng.standard_normal(np.shape(opd_mean_m))
        return self.measure_from_normal(opd_mean_m, normal)


@dataclass(frozen=True)
class FringeSensorConfig(ConfigParams):
    """Config section ``control.fringe_sensor``: the FINITO-like sensor less its derived photon count.

    The sensor model itself is :class:`FringeSensor`; :meth:`sensor` builds it once the photons per sample
    are known (they depend on the source and the apertures: :meth:`photons_per_sample`).

    Parameters
    ----------
    wavelength_m : float
        Central wavelength, H band [m], > 0.
    bandwidth_m : float
        Spectral bandwidth [m], > 0.
    sample_rate_hz : float
        Sensor (and controller) sampling rate [Hz], > 0.
    latency_samples : int
        Pure delay of the measurement [sensor samples], integer >= 0.
    throughput : float
        Sky-to-detector transmission of the FSU path incl. QE [-], in (0, 1].
    visibility : float
        Instrumental fringe contrast [-], in (0, 1].
    read_noise_e : float
        Detector read noise per pixel [e- rms], >= 0.
    lock_threshold_snr : float
        Fringe S/N below which the loop loses lock [-], >= 0 (0: always locked).
    relock_time_s : float
        Confirmation time before re-lock [s], >= 0.
    single_mode_coupling : bool
        Feed the sensor with each arm's H-band single-mode fibre coupling per sample (``False``: full-aperture
        flux, coupling 1).
    coupling_grid_points : int
        Pixels across the pupil of the coupling overlap integral (``coupling_quadrature`` grid), >= 16.
    coupling_quadrature : str
        Rule of the integrated cases' coupling overlap integral, ``polar`` or ``grid``
        (:func:`imod.control.injection.beam_state_coupling`).

    Raises
    ------
    imod.config.cases.ConfigError
        (a ``ValueError``) a value out of range, naming the config key.
    """

    SECTION: ClassVar[str] = "control.fringe_sensor"

    wavelength_m: float
    bandwidth_m: float
    sample_rate_hz: float
    latency_samples: int
    throughput: float
    visibility: float
    read_noise_e: float
    lock_threshold_snr: float
    relock_time_s: float
    single_mode_coupling: bool
    coupling_grid_points: int
    coupling_quadrature: str

    def __post_init__(self) -> None:
        self.check_finite()
        s = self.SECTION
        for key in ("wavelength_m", "bandwidth_m", "sample_rate_hz"):
            check(getattr(self, key) > 0, s, key, getattr(self, key), "a value > 0")
        lat = self.latency_samples
        check(isinstance(lat, int) and not isinstance(lat, bool) and lat >= 0, s, "latency_samples", lat,
              "an integer >= 0")
        check(0 < self.throughput <= 1, s, "throughput", self.throughput, "0 < value <= 1")
        check(0 < self.visibility <= 1, s, "visibility", self.visibility, "0 < value <= 1")
        check(self.read_noise_e >= 0, s, "read_noise_e", self.read_noise_e, "a value >= 0")
        check(self.lock_threshold_snr >= 0, s, "lock_threshold_snr", self.lock_threshold_snr, "a value >= 0")
        check(self.relock_time_s >= 0, s, "relock_time_s", self.relock_time_s, "a value >= 0")
        check(isinstance(self.single_mode_coupling, bool), s, "single_mode_coupling", self.single_mode_coupling,
              "a boolean")
        g = self.coupling_grid_points
        check(isinstance(g, int) and not isinstance(g, bool) and g >= 16, s, "coupling_grid_points", g,
              "an integer >= 16")
        check(self.coupling_quadrature in ("polar", "grid"), s, "coupling_quadrature", self.coupling_quadrature,
              "'polar' or 'grid'")

    def arm_photons_per_sample(self, magnitude_h: float, *, diameter_m: float, obscuration_ratio: float) -> float:
        """Photo-electrons per sensor sample of one beam at unit fibre coupling: aperture flux x throughput.

        Parameters
        ----------
        magnitude_h : float
            H magnitude of the source [mag].
        diameter_m : float
            Aperture diameter of the arm [m].
        obscuration_ratio : float
            Central obscuration ratio of the arm [-].

        Returns
        -------
        float
            ``photon_rate(H) / sample_rate_hz`` [e- per sample]; multiplied by the arm's coupling ``eta_i(t)``
            it is the flux ``N_i`` of :func:`fringe_snr`.
        """
        return photon_rate(magnitude_h, "H", diameter_m=diameter_m, bandwidth_m=self.bandwidth_m,
                           throughput=self.throughput, obscuration_ratio=obscuration_ratio) / self.sample_rate_hz

    def photons_per_sample(self, magnitude_h: float, *, diameter_m: float, obscuration_ratio: float) -> float:
        """Detected photo-electrons per sensor sample on a baseline: the H-band flux of its two beams.

        Parameters
        ----------
        magnitude_h : float
            H magnitude of the source [mag].
        diameter_m : float
            Aperture diameter of each beam [m] (the array's smallest).
        obscuration_ratio : float
            Central obscuration ratio [-] (the array's largest).

        Returns
        -------
        float
            ``2 photon_rate(H) / sample_rate_hz`` [e- per sample] (:func:`imod.photometry.photon_rate` through
            ``bandwidth_m`` and ``throughput``).
        """
        rate = 2.0 * photon_rate(magnitude_h, "H", diameter_m=diameter_m, bandwidth_m=self.bandwidth_m,
                                 throughput=self.throughput, obscuration_ratio=obscuration_ratio)
        return rate / self.sample_rate_hz

    def sensor(self, photons_per_sample: float) -> FringeSensor:
        """The :class:`FringeSensor` model with this configuration.

        Parameters
        ----------
        photons_per_sample : float
            Detected photo-electrons per sensor sample [e-]; ``numpy.inf``: noise-free sensor.

        Returns
        -------
        FringeSensor
            The sensor (``n_pixels`` = 4, ABCD).
        """
        return FringeSensor(wavelength_m=self.wavelength_m, bandwidth_m=self.bandwidth_m,
                            sample_rate_hz=self.sample_rate_hz, latency_samples=self.latency_samples,
                            photons_per_sample=photons_per_sample, visibility=self.visibility,
                            read_noise_e=self.read_noise_e, lock_threshold_snr=self.lock_threshold_snr,
                            relock_time_s=self.relock_time_s)
