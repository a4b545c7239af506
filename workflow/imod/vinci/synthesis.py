"""VINCI instrument model: modal filtering, sawtooth OPD scans, partially coherent polychromatic fringes.

Model (paper Sect. 3.2.4; Coudé du Foresto, Ridgway & Mariotti 1997):

* Each beam i is injected into a single-mode fiber; the complex coupling amplitude
  η_i^Pol(λ, t) (paper eq. 3) follows from the static exit-pupil field and the instantaneous tilt
  (the piston phase enters the fringe term below). Tilt is taken per frame (tilt changes on ≳ 10 ms
  scales, a frame is 1.25 ms); η is computed exactly at ``n_coupling_wavelengths`` wavelengths and
  interpolated linearly in wavenumber to the spectral channels. Optionally (issue 6) the pupil field is
  time dependent, E_i(x, t) = E_i(x) exp(i 2π/λ Δφ_i(x, t)) with Δφ_i a Noll Zernike series and a lateral
  pupil shift; η then comes per frame from the exact overlap integral
  (:func:`imod.vinci.fiber.coupling_amplitude_series`) instead of the tilt table.
* The MONA-like coupler (as FLUOR): a Y coupler taps a fraction y of each fibre to the photometric
  outputs PA, PB; an X coupler with power split x combines the rest into I1 and I2 in antiphase:
  I1 = κ1A F_A + κ1B F_B + 2√(κ1A κ1B) Φ,   I2 = κ2A F_A + κ2B F_B − 2√(κ2A κ2B) Φ,
  κ1i = (1−y)x, κ2i = (1−y)(1−x), with F_i the coupled photon rate and Φ the coherent term.
* Polychromatic, partially coherent superposition: for each star polarisation the fields of the two
  arms interfere, Φ_Pol = Σ_c √(N_A,c N_B,c) V_c Re[γ_Pol(σ_c) exp(i2πσ_c x)], γ_Pol = Σ_comp η_A η_B*,
  over ``n_channels`` channels uniform in wavenumber across the band (top-hat transmission, flat
  photon spectral density per unit wavelength); the two polarisations are added in intensity, each
  carrying half of the naturally polarised flux. x = (L_A + s_A) − (L_B + s_B) is the OPD including the
  atmospheric piston, the delay-line correction and the scan s (sawtooth in the modulation arm).
* Frames integrate over the frame time: the intensity is computed at the simulation rate (several
  sub-samples per frame) and averaged, which reproduces the fringe-smearing factor sinc(π/5) at 5
  frames per fringe. No dead time between frames or scans (stated assumption: the sawtooth returns
  instantly).
* Detector: Poisson photon noise on QE × photons, Gaussian read noise, conversion gain to adu.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import NamedTuple

import numpy as np
import xarray as xr
from scipy import special

from imod.io.netcdf import var
from imod.photometry import Source, photon_flux_density
from imod.progress import Progress
from imod.vinci.fiber import coupling_amplitude_series, coupling_map, interpolate_map, zernike_pupil_basis
from imod.vinci.instrument import Aperture, Instrument, spectral_channels

__all__ = ["MAS_TO_RAD", "BeamPaths", "coherent_term", "scan_modulation", "spectral_channels", "synthesize_scans",
           "uniform_disk_visibility", "vinci_dataset", "white_light_fringe_positions"]

#: milliarcseconds to radians
MAS_TO_RAD = np.pi / 180.0 / 3600.0e3


def uniform_disk_visibility(sigma_m: np.ndarray, baseline_m: float, diameter_mas: float) -> np.ndarray:
    """Uniform-disk visibility 2 J1(πθBσ)/(πθBσ) per wavenumber (1 for a point source).

    Parameters
    ----------
    sigma_m : array_like, shape (n,)
        Wavenumbers 1/λ [m⁻¹].
    baseline_m : float
        Projected baseline B [m].
    diameter_mas : float
        Uniform-disk angular diameter θ [mas]; 0 = point source.

    Returns
    -------
    ndarray, shape (n,)
        Visibility amplitude (dimensionless, 1 at zero baseline).
    """
    z = np.pi * diameter_mas * MAS_TO_RAD * baseline_m * np.asarray(sigma_m)
    out = np.ones_like(z)
    nz = z > 1e-12
    out[nz] = 2.0 * special.j1(z[nz]) / z[nz]
    return out


def scan_modulation(n_scans: int, frames_per_scan: int, sub_samples: int, *, peak_to_valley_m: float):
    """Sawtooth OPD modulation sampled at the simulation rate, centred on zero OPD.

    Parameters
    ----------
    n_scans : int
        Number of scans.
    frames_per_scan : int
        Frames per scan.
    sub_samples : int
        Simulation samples per frame.
    peak_to_valley_m : float
        OPD excursion of each scan [m].

    Returns
    -------
    ndarray, shape (n_scans * frames_per_scan * sub_samples,)
        Scan OPD [m]: linear from −ptv/2 to +ptv/2 over each scan, instantaneous fly-back.
    """
    n_per_scan = frames_per_scan * sub_samples
    ramp = (np.arange(n_per_scan) + 0.5) / n_per_scan * peak_to_valley_m - peak_to_valley_m / 2.0
    return np.tile(ramp, n_scans)


def _interp_weights(sigma_nodes: np.ndarray, sigma: np.ndarray) -> np.ndarray:
    """Linear-interpolation weights w[c, n] from nodes to channels (rows sum to 1)."""
    w = np.zeros((len(sigma), len(sigma_nodes)))
    for n in range(len(sigma_nodes)):
        e = np.zeros(len(sigma_nodes))
        e[n] = 1.0
        w[:, n] = np.interp(sigma, sigma_nodes, e)
    return w


def coherent_term(x_m: np.ndarray, sigma_m: np.ndarray, weights: np.ndarray, gamma: np.ndarray, *,
                  grid_step_m: float = 0.02e-6, chunk: int = 262144, direct: bool = False) -> np.ndarray:
    """Φ(t) = Re Σ_n γ_n(t) Σ_c W_cn exp(i2πσ_c x(t)), the polychromatic coherent term.

    Parameters
    ----------
    x_m : ndarray, shape (n,)
        OPD samples [m].
    sigma_m : ndarray, shape (n_ch,)
        Channel wavenumbers [m⁻¹].
    weights : ndarray, shape (n_ch, n_nodes)
        Channel weights (photon rate × visibility × interpolation weight to coupling nodes).
    gamma : ndarray, complex, shape (n_nodes, n)
        Mutual coupling amplitude of the two beams per node and sample.
    grid_step_m : float
        OPD step of the envelope table [m].
    chunk : int
        Samples per block of the envelope interpolation (memory, not results).
    direct : bool
        Evaluate the channel sum directly (reference implementation, slow).

    Returns
    -------
    ndarray, shape (n,)
        Φ in the units of ``weights`` × ``gamma`` (photons/s in :func:`synthesize_scans`).
    """
    if direct:
        out = np.empty(len(x_m))
        for k0 in range(0, len(x_m), 32768):
            k1 = min(k0 + 32768, len(x_m))
            g = np.exp(1j * 2.0 * np.pi * np.outer(x_m[k0:k1], sigma_m)) @ weights
            out[k0:k1] = np.real(np.sum(g * gamma[:, k0:k1].T, axis=1))
        return out
    sbar = float(np.mean(sigma_m))
    xg = np.arange(x_m.min() - 4 * grid_step_m, x_m.max() + 5 * grid_step_m, grid_step_m)
    h = np.exp(1j * 2.0 * np.pi * np.outer(xg, sigma_m - sbar)) @ weights  # (n_grid, n_nodes)
    out = np.empty(len(x_m))
    for k0 in range(0, len(x_m), chunk):
        k1 = min(k0 + chunk, len(x_m))
        xk = x_m[k0:k1]
        carrier = np.exp(1j * 2.0 * np.pi * sbar * xk)
        acc = np.zeros(k1 - k0, dtype=complex)
        for n in range(weights.shape[1]):
            hn = np.interp(xk, xg, h[:, n].real) + 1j * np.interp(xk, xg, h[:, n].imag)
            acc += gamma[n, k0:k1] * hn
        out[k0:k1] = np.real(acc * carrier)
    return out


def white_light_fringe_positions(x_scans: np.ndarray, scan_scans: np.ndarray) -> np.ndarray:
    """Scan OPD at which the total OPD crosses zero (the white-light fringe), per scan.

    Linear interpolation between the two samples that bracket the sample of smallest |x|.

    Parameters
    ----------
    x_scans : ndarray, shape (n_scans, n)
        Total OPD at the simulation rate, one row per scan [m].
    scan_scans : ndarray, shape (n_scans, n)
        Scan OPD at the same samples [m].

    Returns
    -------
    ndarray, shape (n_scans,)
        Scan OPD of the white-light fringe [m].
    """
    n_scans, n = x_scans.shape
    rows = np.arange(n_scans)
    k = np.clip(np.argmin(np.abs(x_scans), axis=1), 1, n - 2)
    # choose the neighbour on the other side of zero (or the next sample if x[k] is exactly 0)
    kn = np.where(np.sign(x_scans[rows, k - 1]) != np.sign(x_scans[rows, k]), k - 1, k + 1)
    x0, x1 = x_scans[rows, k], x_scans[rows, kn]
    s0, s1 = scan_scans[rows, k], scan_scans[rows, kn]
    denom = np.where(x1 != x0, x1 - x0, 1.0)
    return np.where(x1 != x0, s0 - x0 * (s1 - s0) / denom, s0)


def _check_aberration_inputs(zernike_opd_m, zernike_noll, pupil_shift_m, path_shape) -> list[bool]:
    """Validate the optional aberration / pupil-shift inputs; per arm, whether the exact coupling is used."""
    n_arm, n_sim = path_shape
    use = [False] * n_arm
    if zernike_opd_m is not None:
        if len(zernike_opd_m) != n_arm:
            raise ValueError(f"zernike_opd_m has {len(zernike_opd_m)} entries; expected one per arm ({n_arm})")
        if zernike_noll is None:
            raise ValueError("zernike_noll = None: the Noll indices of the zernike_opd_m rows are required")
        n_modes = len(zernike_noll)
        for arm, c in enumerate(zernike_opd_m):
            if c is None:
                continue
            shape = np.shape(c)
            if shape != (n_modes, n_sim):
                raise ValueError(f"zernike_opd_m[{arm}] has shape {shape}; expected ({n_modes}, {n_sim}) "
                                 "(len(zernike_noll), simulation samples)")
            use[arm] = True
    if pupil_shift_m is not None:
        if np.shape(pupil_shift_m) != (n_arm, 2, n_sim):
            raise ValueError(f"pupil_shift_m has shape {np.shape(pupil_shift_m)}; expected ({n_arm}, 2, {n_sim})")
        use = [True] * n_arm
    return use


@dataclass(frozen=True, eq=False)
class BeamPaths:
    """What the arms deliver at the simulation rate: path excess, tilt and (optionally) pupil aberrations.

    Parameters
    ----------
    opd_m : ndarray, shape (n_arm, n_sim)
        Optical path excess of each arm (atmospheric piston + delay-line correction), geometric delay
        removed [m].
    tilt_rad : ndarray, shape (n_arm, 2, n_sim)
        On-sky wavefront tilt (x = East, y = North) per arm [rad].
    simulation_rate_hz : float
        Sample rate of the series [Hz]; an integer multiple of the VINCI frame rate.
    start_index : int
        Simulation sample at which the first scan starts (e.g. after the loop warm-up).
    zernike_opd_m : list of (ndarray, shape (n_modes, n_sim), or None), optional
        Per arm, Noll Zernike coefficients of the exit-pupil OPD [m rms over the exit pupil, radius =
        aperture_diameter / (2 × magnification)], modes ``zernike_noll``; None for an arm without aberration.
        Z2/Z3 act as tilt on top of ``tilt_rad`` (do not count tilt twice).
    zernike_noll : sequence of int, optional
        Noll indices (1..37) of the rows of ``zernike_opd_m`` (e.g. 4..37); required with it.
    pupil_shift_m : ndarray, shape (n_arm, 2, n_sim), optional
        Lateral shift (δv, δw) of each arm's exit pupil relative to the fibre-mode axis [m].
    screen_residual : list of (ScreenResidual or None), optional
        Per arm, the atmospheric OPD beyond the modes of ``zernike_opd_m``
        (:class:`imod.atmosphere.phasescreen.ScreenResidual`, times from sample 0 of the series), added to the
        phase of the exact overlap at each frame's mean time (the exit-pupil axes v, w are the Zernike x, y =
        East, North of the sky, as for ``zernike_opd_m``); None for an arm without it.

    Attributes
    ----------
    exact_coupling : tuple of bool, shape (n_arm,)
        Per arm, whether the coupling comes from the exact overlap integral (aberration series or pupil shift
        given) rather than the tilt table.
    """

    opd_m: np.ndarray
    tilt_rad: np.ndarray
    simulation_rate_hz: float
    start_index: int = 0
    zernike_opd_m: Sequence | None = None
    zernike_noll: Sequence[int] | None = None
    pupil_shift_m: np.ndarray | None = None
    screen_residual: Sequence | None = None
    exact_coupling: tuple[bool, ...] = field(init=False, repr=False)

    def __post_init__(self) -> None:
        if np.ndim(self.opd_m) != 2:
            raise ValueError(f"opd_m has shape {np.shape(self.opd_m)}; expected (n_arm, n_sim)")
        n_arm, n_sim = np.shape(self.opd_m)
        if np.ndim(self.tilt_rad) != 3 or np.shape(self.tilt_rad)[:2] != (n_arm, 2):
            raise ValueError(f"tilt_rad has shape {np.shape(self.tilt_rad)}; expected ({n_arm}, 2, n_sim)")
        use = _check_aberration_inputs(self.zernike_opd_m, self.zernike_noll, self.pupil_shift_m, (n_arm, n_sim))
        if self.screen_residual is not None:
            if len(self.screen_residual) != n_arm:
                raise ValueError(f"screen_residual has {len(self.screen_residual)} entries; expected one per arm "
                                 f"({n_arm})")
            use = [u or r is not None for u, r in zip(use, self.screen_residual, strict=True)]
        object.__setattr__(self, "exact_coupling", tuple(use))

    def window(self, n_sim: int) -> slice:
        """The ``n_sim`` simulation samples of the batch, from ``start_index``.

        Parameters
        ----------
        n_sim : int
            Samples the batch needs (frames × sub-samples per frame).

        Returns
        -------
        slice
            ``slice(start_index, start_index + n_sim)`` along the sample axis.

        Raises
        ------
        ValueError
            The series is shorter than ``start_index + n_sim``.
        """
        n_series = np.shape(self.opd_m)[1]
        if self.start_index + n_sim > n_series:
            raise ValueError(f"the batch needs {self.start_index + n_sim} simulation samples but the closed-loop "
                             f"series has {n_series}")
        return slice(self.start_index, self.start_index + n_sim)


class _CoupledFlux(NamedTuple):
    """Per-frame coupling and photon rates of the two beams (see :func:`_coupled_flux`)."""

    rho_a: np.ndarray  # (node, frame) coupling efficiency of beam A (natural light)
    rho_b: np.ndarray
    gamma: np.ndarray  # (node, frame) mutual coupling amplitude, summed over polarisation and component
    rate_a: np.ndarray  # (frame,) coupled photon rate [photons/s]
    rate_b: np.ndarray
    coh_weights: np.ndarray  # (n_ch, n_nodes) weights of the coherent term


def _scan_opd(paths: BeamPaths, instrument: Instrument, sl: slice, sub: int):
    """Scan OPD, total OPD A − B with the scan and residual OPD without it, at the simulation rate [m]."""
    a, b = instrument.beams
    scan = scan_modulation(instrument.n_scans, instrument.frames_per_scan, sub,
                           peak_to_valley_m=instrument.scan_opd_peak_to_valley_m)
    s_a = scan if instrument.modulation_arm == a else 0.0
    s_b = scan if instrument.modulation_arm == b else 0.0
    path_opd_m = paths.opd_m
    residual = path_opd_m[a, sl] - path_opd_m[b, sl]
    x = (path_opd_m[a, sl] + s_a) - (path_opd_m[b, sl] + s_b)
    return scan, x, residual


def _exact_coupling(paths: BeamPaths, arm: int, aperture: Aperture, instrument: Instrument, tilt_lab: np.ndarray,
                    sl: slice, sub: int, sigma_nodes: np.ndarray) -> np.ndarray:
    """Complex coupling (n_nodes, 2 pol, 2 comp, n_frames) of one arm from the exact overlap integral."""
    n_frames = instrument.n_frames
    field, xg = aperture.field, aperture.x_m
    phase = None
    if paths.zernike_opd_m is not None and paths.zernike_opd_m[arm] is not None:
        coef = np.asarray(paths.zernike_opd_m[arm], dtype=float)[:, sl]
        coef = coef.reshape(len(coef), n_frames, sub).mean(axis=2)
        radius_m = aperture.exit_pupil_radius_m  # exit-pupil radius (pupil.py: D / magnification)
        phase = (zernike_pupil_basis(list(paths.zernike_noll), xg, radius_m), coef)
    shift = None
    if paths.pupil_shift_m is not None:
        shift = np.asarray(paths.pupil_shift_m[arm], dtype=float)[:, sl].reshape(2, n_frames, sub).mean(axis=2)
    residual = None
    if paths.screen_residual is not None and paths.screen_residual[arm] is not None:
        # the screen beyond the carried modes at each frame's mean time, on the exit-pupil grid (v, w) / R_exit
        t_frame = (sl.start + np.arange(n_frames) * sub + 0.5 * (sub - 1)) / paths.simulation_rate_hz
        unit = xg / aperture.exit_pupil_radius_m
        uv, uw = np.meshgrid(unit, unit, indexing="ij")
        maps, position = paths.screen_residual[arm].sample(t_frame, uv.ravel(), uw.ravel())
        residual = (maps.reshape(len(maps), len(xg), len(xg)), position)
    return coupling_amplitude_series(field, xg, wavelength_m=1.0 / sigma_nodes,
                                     focal_length_m=instrument.fiber_focal_length_m,
                                     mode_field_radius_m=instrument.fiber_mode_field_radius_m, phase_opd_m=phase,
                                     tilt_exit_rad=tilt_lab, shift_m=shift, residual_opd_m=residual)


def _tilt_table_coupling(aperture: Aperture, instrument: Instrument, tilt_lab: np.ndarray,
                         sigma_nodes: np.ndarray) -> np.ndarray:
    """Complex coupling (n_nodes, 2 pol, 2 comp, n_frames) of one arm from the cubic-interpolated tilt table."""
    field, xg = aperture.field, aperture.x_m
    tmax = 1.05 * np.max(np.abs(tilt_lab)) + 1e-12
    grid = np.linspace(-tmax, tmax, 65)
    e = np.zeros((len(sigma_nodes), 2, 2, tilt_lab.shape[1]), dtype=complex)
    for n, s_n in enumerate(sigma_nodes):
        m = coupling_map(field, xg, grid, wavelength_m=1.0 / s_n, focal_length_m=instrument.fiber_focal_length_m,
                         mode_field_radius_m=instrument.fiber_mode_field_radius_m)
        for p in range(2):
            for c in range(2):
                if np.any(field[p, c]):
                    e[n, p, c] = interpolate_map(m[p, c], grid, tilt_lab[0], tilt_lab[1])
    return e


def _arm_coupling(paths: BeamPaths, arm: int, aperture: Aperture, instrument: Instrument, sl: slice, sub: int,
                  sigma_nodes: np.ndarray) -> np.ndarray:
    """Coupling amplitudes of one arm per node and frame (tilt averaged over each frame), shape (n_nodes, 2, 2, n)."""
    tilt_lab = (paths.tilt_rad[arm][:, sl].reshape(2, instrument.n_frames, sub).mean(axis=2)
                * aperture.angular_magnification)
    if paths.exact_coupling[arm]:
        return _exact_coupling(paths, arm, aperture, instrument, tilt_lab, sl, sub, sigma_nodes)
    return _tilt_table_coupling(aperture, instrument, tilt_lab, sigma_nodes)


def _coupled_flux(eta_a: np.ndarray, eta_b: np.ndarray, apertures: tuple[Aperture, Aperture],
                  instrument: Instrument, source: Source, dlam: np.ndarray, w_cn: np.ndarray,
                  vis: np.ndarray) -> _CoupledFlux:
    """Coupling efficiencies, mutual coupling, coupled photon rates and coherent-term weights of the two beams."""
    # natural light: each star polarisation carries half the flux; fields are unit power per polarisation
    rho_a = 0.5 * np.sum(np.abs(eta_a) ** 2, axis=(1, 2))  # (node, frame)
    rho_b = 0.5 * np.sum(np.abs(eta_b) ** 2, axis=(1, 2))
    gamma = 0.5 * np.sum(eta_a * np.conj(eta_b), axis=(1, 2))  # (node, frame), summed over pol and comp

    n_lambda = photon_flux_density(source.magnitude_k, "K")  # photons s-1 m-2 m-1
    area_a = apertures[0].collecting_area_m2 * instrument.throughput
    area_b = apertures[1].collecting_area_m2 * instrument.throughput
    n_c = n_lambda * dlam  # photons s-1 m-2 per channel
    node_flux = n_c @ w_cn  # (node,)
    rate_a = area_a * (node_flux @ rho_a)  # (frame,) photons/s coupled
    rate_b = area_b * (node_flux @ rho_b)
    coh_weights = (np.sqrt(area_a * area_b) * n_c * vis)[:, None] * w_cn  # (n_ch, n_nodes)
    return _CoupledFlux(rho_a, rho_b, gamma, rate_a, rate_b, coh_weights)


def _mean_photons(instrument: Instrument, flux: _CoupledFlux, phi_frame: np.ndarray) -> dict[str, np.ndarray]:
    """Mean detected-photon numbers per frame of PA, PB, I1, I2 (MONA-like Y and X couplers)."""
    y = instrument.photometric_fraction
    (k1a, k1b), (k2a, k2b) = instrument.kappa
    t_frame = instrument.frame_time_s
    rate_a, rate_b = flux.rate_a, flux.rate_b
    return {
        "PA": y * rate_a * t_frame,
        "PB": y * rate_b * t_frame,
        "I1": (k1a * rate_a + k1b * rate_b + 2.0 * np.sqrt(k1a * k1b) * phi_frame) * t_frame,
        "I2": (k2a * rate_a + k2b * rate_b - 2.0 * np.sqrt(k2a * k2b) * phi_frame) * t_frame,
    }


def _detect(mean_ph: dict[str, np.ndarray], instrument: Instrument) -> dict[str, np.ndarray]:
    """Detector signals [adu]: Poisson photon noise on QE × photons (optional), Gaussian read noise, gain."""
    rng = np.random.default_rng(instrument.seed)
    out = {}
    for name in ("PA", "PB", "I1", "I2"):
        electrons = instrument.quantum_efficiency * np.clip(mean_ph[name], 0.0, None)
        if instrument.photon_noise:
            electrons = rng.poisson(electrons).astype(float)
        electrons = electrons + rng.normal(0.0, instrument.read_noise_e, instrument.n_frames)
        out[name] = electrons / instrument.gain_e_per_adu
    return out


def synthesize_scans(paths: BeamPaths, instrument: Instrument, apertures: Sequence[Aperture], source: Source, *,
                     baseline_m: float, chunk: int = 32768) -> dict:
    """Synthesise a batch of VINCI scans.

    Parameters
    ----------
    paths : BeamPaths
        Path excess, tilt and optional aberrations of every arm at the simulation rate, and the sample at which
        the batch starts.
    instrument : Instrument
        The ``vinci`` section: beams, scan, band, fibre injection, couplers, detector and noise.
    apertures : sequence of Aperture, length n_arm
        Collecting aperture and static exit-pupil field of each arm (only the two VINCI beams are used).
    source : imod.photometry.Source
        The star: ``magnitude_k`` sets the photon rate, ``uniform_disk_diameter_mas`` the visibility.
    baseline_m : float
        Projected baseline used for the source visibility [m].
    chunk : int
        Simulation samples per block of the coherent-term evaluation (memory, not results).

    Notes
    -----
    With none of ``paths.zernike_opd_m``, ``paths.pupil_shift_m`` (the default) the coupling comes from the exact
    tilt table :func:`imod.vinci.fiber.coupling_map` with cubic interpolation (unchanged). For an arm with an
    aberration series, or for all arms when ``pupil_shift_m`` is given, the complex coupling per frame and
    coupling wavelength is the exact overlap integral :func:`imod.vinci.fiber.coupling_amplitude_series` of the
    static field with the frame-mean aberration, exit-pupil tilt (sky tilt × magnification) and shift,
    i.e. the same per-frame time resolution as the tilt table (frame 1.25 ms; Z4+ of an 8 m pupil vary
    below ~10 Hz, the frame-mean error is checked against full-rate evaluation in the unit tests).

    Returns
    -------
    dict of ndarrays
        Frame series ``PA, PB, I1, I2`` [adu] (n_frames,), ``opd_m`` (n_frames,) frame-mean OPD
        including the scan, ``residual_opd_m`` (n_frames,) without the scan, ``scan_opd_m`` (n_frames,),
        ``coupling`` (2, n_frames) coupling efficiency of each beam at the band centre,
        ``coupled_rate`` (2, n_frames) coupled photon rate [photons/s], ``white_light_fringe_opd_m``
        (n_scans,) true scan OPD at which the total OPD crosses zero, ``sigma_m`` (n_channels,) [m⁻¹],
        ``dlambda_m`` (n_channels,) [m], ``visibility`` (n_channels,), ``kappa`` (2, 2)
        [[κ1A, κ1B], [κ2A, κ2B]], ``mean_photons`` (dict of (n_frames,)), and the scalars ``sub_samples``
        and ``scan_speed_m_s`` [m/s].

    Raises
    ------
    ValueError
        The simulation rate is not a multiple of the frame rate, or the series is too short for the batch.
    """
    sub = instrument.sub_samples(paths.simulation_rate_hz)
    n_frames = instrument.n_frames
    sl = paths.window(n_frames * sub)
    scan, x, residual = _scan_opd(paths, instrument, sl, sub)

    # spectral channels and coupling nodes
    sigma, dlam = instrument.spectral_channels()
    sigma_nodes = instrument.coupling_wavenumbers(sigma)
    w_cn = _interp_weights(sigma_nodes, sigma)  # (n_ch, n_nodes)
    vis = uniform_disk_visibility(sigma, baseline_m, source.uniform_disk_diameter_mas)

    # coupling amplitudes per beam, node, frame (tilt averaged over each frame)
    pair = tuple(apertures[arm] for arm in instrument.beams)
    progress = Progress("vinci synthesis", steps=["coupling", "coherent term", "detection"])
    progress.begin("coupling", f"2 beams x {len(sigma_nodes)} wavelengths x {n_frames} frames "
                               f"({'exact overlap' if any(paths.exact_coupling) else 'tilt table'})")
    beams = Progress("vinci synthesis: beams coupled", 2)
    etas = []
    for arm in instrument.beams:
        etas.append(_arm_coupling(paths, arm, apertures[arm], instrument, sl, sub, sigma_nodes))
        beams.step()
    eta_a, eta_b = etas
    flux = _coupled_flux(eta_a, eta_b, pair, instrument, source, dlam, w_cn, vis)

    # Coherent term at the simulation rate, averaged per frame. The channel sum
    # G_n(x) = Σ_c W_cn exp(i2πσ_c x) is written as exp(i2πσ̄x)·H_n(x) with a slowly varying envelope
    # H_n (bandwidth Δσ/2), tabulated on a fine OPD grid and linearly interpolated (relative error
    # < 1e-4 for the 0.02 µm grid step; checked against the direct sum in the unit tests).
    frame_of = np.repeat(np.arange(n_frames), sub)
    progress.begin("coherent term", f"{n_frames * sub} samples x {len(sigma)} channels")
    phi = coherent_term(x, sigma, flux.coh_weights, flux.gamma[:, frame_of], chunk=chunk)
    phi_frame = phi.reshape(n_frames, sub).mean(axis=1)  # photons/s

    progress.begin("detection", f"{n_frames} frames, {instrument.n_scans} scans")
    mean_ph = _mean_photons(instrument, flux, phi_frame)
    out = _detect(mean_ph, instrument)
    scan_frame = scan.reshape(n_frames, sub).mean(axis=1)
    res_frame = residual.reshape(n_frames, sub).mean(axis=1)
    per_scan = instrument.frames_per_scan * sub
    wlf = white_light_fringe_positions(x.reshape(instrument.n_scans, per_scan),
                                       scan.reshape(instrument.n_scans, per_scan))
    centre = instrument.n_coupling_wavelengths // 2
    out.update(
        opd_m=x.reshape(n_frames, sub).mean(axis=1), residual_opd_m=res_frame, scan_opd_m=scan_frame,
        coupling=np.stack([flux.rho_a[centre], flux.rho_b[centre]]), coupled_rate=np.stack([flux.rate_a, flux.rate_b]),
        white_light_fringe_opd_m=wlf, sigma_m=sigma, dlambda_m=dlam, visibility=vis,
        kappa=instrument.kappa, sub_samples=sub, scan_speed_m_s=instrument.scan_speed_m_s, mean_photons=mean_ph,
    )
    progress.finish()
    return out


def vinci_dataset(result: dict, instrument: Instrument, *, start_time_s: float, stations: tuple[str, str]
                  ) -> xr.Dataset:
    """Pack :func:`synthesize_scans` output as the ``vinci.nc`` artefact.

    Parameters
    ----------
    result : dict
        Output of :func:`synthesize_scans`.
    instrument : Instrument
        The instrument the scans were synthesised with (frame rate, scan layout, beams, modulation arm).
    start_time_s : float
        Time of the batch start since the simulation start [s] (the loop warm-up).
    stations : (str, str)
        Stations of beams A and B.

    Returns
    -------
    xarray.Dataset
        Frame series (``frame``), per-beam series (``frame``, ``beam``), per-scan truth (``scan``) and the
        spectral visibility (``wavelength``), with the frame times [s] and the scan layout as coordinates.
    """
    frame_rate_hz, frames_per_scan, n_scans = instrument.frame_rate_hz, instrument.frames_per_scan, instrument.n_scans
    beams, modulation_arm = instrument.beams, instrument.modulation_arm
    n_frames = n_scans * frames_per_scan
    t = start_time_s + (np.arange(n_frames) + 0.5) / frame_rate_hz
    localopd = np.zeros((n_frames, 2))
    localopd[:, beams.index(modulation_arm)] = result["scan_opd_m"]
    ds = xr.Dataset(
        {
            "PA": var(result["PA"], "frame", "adu", "photometric output of beam A"),
            "PB": var(result["PB"], "frame", "adu", "photometric output of beam B"),
            "I1": var(result["I1"], "frame", "adu", "interferometric output 1"),
            "I2": var(result["I2"], "frame", "adu", "interferometric output 2 (antiphase)"),
            "opd": var(result["opd_m"], "frame", "m", "frame-mean OPD A-B including the scan"),
            "residual_opd": var(result["residual_opd_m"], "frame", "m", "frame-mean OPD A-B without the scan"),
            "localopd": var(localopd, ("frame", "beam"), "m", "scan modulation per beam (LOCALOPD)"),
            "coupling_efficiency": var(result["coupling"].T, ("frame", "beam"), "1",
                                       "fiber coupling efficiency at the band centre"),
            "coupled_rate": var(result["coupled_rate"].T, ("frame", "beam"), "s-1",
                                "photon rate coupled into each fiber"),
            "white_light_fringe_opd_true": var(result["white_light_fringe_opd_m"], "scan", "m",
                                               "true scan OPD at zero total OPD (white-light fringe)"),
            "kappa": var(result["kappa"], ("output2", "beam"), "1", "flux fractions to I1, I2 (kappa matrix)"),
            "spectral_visibility": var(result["visibility"], "wavelength", "1", "source visibility per channel"),
        },
        coords={
            "time": var(t, "frame", "s", "frame mid-time since the simulation start"),
            "scan_index": var(np.repeat(np.arange(n_scans), frames_per_scan), "frame", "1", "scan of the frame"),
            "stepping_phase": var(np.tile(np.arange(1, frames_per_scan + 1), n_scans), "frame", "1",
                                  "frame index within its scan, 1-based"),
            "wavelength": var(1.0 / result["sigma_m"], "wavelength", "m", "spectral channel centre"),
            "beam_station": ("beam", np.array(stations, dtype=object)),
        },
        attrs={"frame_rate_hz": frame_rate_hz, "frames_per_scan": frames_per_scan, "n_scans": n_scans,
               "scan_speed_m_s": result["scan_speed_m_s"], "sub_samples_per_frame": result["sub_samples"],
               "beam_arms": list(beams), "modulation_arm": modulation_arm},
    )
    return ds
