"""Pipeline stage ``closed_loop``: the fringe-tracking loop (piston cases) or the integrated model.

The config slices become the typed objects of :mod:`imod.control` here: :class:`~imod.control.fringe_sensor.
FringeSensorConfig` -> :class:`~imod.control.fringe_sensor.FringeSensor` (with the photon rate of the source),
:class:`~imod.control.controller.Controller`, :class:`~imod.control.delay_line.DelayLine`,
:class:`~imod.control.loop.ScanModulation` and the loop :class:`~imod.control.controller.FringeTracker`.

FINITO's flux per sample (issue 13) is each arm's full-aperture H-band flux through the FSU throughput
(:meth:`~imod.control.fringe_sensor.FringeSensorConfig.arm_photons_per_sample`) times the arm's single-mode
coupling at the sensor band (:mod:`imod.control.injection`): from the on-sky tilt for the piston cases
(:func:`fsu_coupling_from_tilt`), from the closed-loop beam state (Zernikes and pupil shift) plus the phase-screen
residual beyond Z<max_noll> (where ``disturbances.nc`` has the screen strips) for the integrated cases
(:func:`fsu_coupling_from_beam_state`).
"""

from __future__ import annotations

import numpy as np
import xarray as xr

from imod.io.netcdf import time_origin, with_time_origin
from imod.progress import Progress


def fringe_sensor(fs: dict, *, magnitude_h: float, telescopes: list[dict], noise: bool = True):
    """FINITO-like :class:`imod.control.fringe_sensor.FringeSensor` from the ``control.fringe_sensor`` slice.

    Photons per sample on a baseline: the two beams' H-band fluxes through the smaller aperture (the larger
    obscuration) of the array; ``noise=False``: noise-free sensor (infinite photons).
    """
    from imod.control.fringe_sensor import FringeSensorConfig

    cfg = FringeSensorConfig.from_config(fs)
    d = min(t["aperture_diameter_m"] for t in telescopes)
    obs = max(t["central_obscuration_ratio"] for t in telescopes)
    photons = cfg.photons_per_sample(magnitude_h, diameter_m=d, obscuration_ratio=obs) if noise else np.inf
    return cfg.sensor(photons)


def arm_photons_per_sample(fs: dict, *, magnitude_h: float, telescopes: list[dict]) -> np.ndarray:
    """Photo-electrons per sensor sample of each arm at unit fibre coupling (its aperture x FSU throughput).

    Parameters
    ----------
    fs : dict
        ``control.fringe_sensor`` slice.
    magnitude_h : float
        Source H magnitude.
    telescopes : list of dict
        ``telescopes.<T>`` slice of each arm (``aperture_diameter_m``, ``central_obscuration_ratio``).

    Returns
    -------
    numpy.ndarray, shape (n_arm,)
    """
    from imod.control.fringe_sensor import FringeSensorConfig

    cfg = FringeSensorConfig.from_config(fs)
    return np.array([cfg.arm_photons_per_sample(magnitude_h, diameter_m=t["aperture_diameter_m"],
                                                obscuration_ratio=t["central_obscuration_ratio"]) for t in telescopes])


def fsu_coupling_from_tilt(fs: dict, tilt_rad: np.ndarray, *, telescopes: list[dict], decimation: int) -> np.ndarray:
    """H-band fibre coupling of each arm per sensor sample from its on-sky tilt (piston / siderostat cases).

    Parameters
    ----------
    fs : dict
        ``control.fringe_sensor`` slice (wavelength, grid, ``single_mode_coupling``).
    tilt_rad : numpy.ndarray, shape (n_arm, 2, n_time)
        On-sky wavefront tilt at the simulation rate [rad] (``disturbances.nc`` ``tilt``).
    telescopes : list of dict
        ``telescopes.<T>`` slice of each arm.
    decimation : int
        Simulation samples per sensor sample.

    Returns
    -------
    numpy.ndarray, shape (n_arm, ceil(n_time / decimation))
        Coupling efficiency [-] (ones with ``single_mode_coupling: false``).
    """
    from imod.control.fringe_sensor import FringeSensorConfig
    from imod.control.injection import period_mean, tilt_coupling

    cfg = FringeSensorConfig.from_config(fs)
    tilt = period_mean(tilt_rad, decimation)
    if not cfg.single_mode_coupling:
        return np.ones((tilt.shape[0], tilt.shape[-1]))
    return np.array([tilt_coupling(tilt[i], diameter_m=t["aperture_diameter_m"],
                                   obscuration_ratio=t["central_obscuration_ratio"], wavelength_m=cfg.wavelength_m,
                                   grid_points=cfg.coupling_grid_points) for i, t in enumerate(telescopes)])


def fsu_coupling_from_beam_state(fs: dict, beam_state: np.ndarray, labels: list[str], *, telescopes: list[dict],
                                 decimation: int, screen_residuals: list | None = None,
                                 simulation_rate_hz: float | None = None, threads: int | None = None) -> np.ndarray:
    """H-band fibre coupling of each arm per sensor sample from the closed-loop beam state (integrated cases).

    The beam state's Noll rows ``Z2..`` (residual tilt and higher orders after the tip/tilt loop, OPD on the
    laboratory exit pupil) and the pupil shift ``dv``, ``dw`` [m], as for VINCI (:mod:`imod.pipeline.vinci`), plus
    the phase-screen residual beyond Z<max_noll> of the same screens (``screen_residuals``, from
    :func:`imod.pipeline.disturbances.screen_residuals`) at each sensor sample's mean time (the period mean of
    the simulation-sample times, like the beam state), on the FSU's coupling grid.

    Parameters
    ----------
    fs : dict
        ``control.fringe_sensor`` slice.
    beam_state : numpy.ndarray, shape (n_arm, n_state, n_time)
        Closed-loop beam state [m].
    labels : list of str
        Beam-state labels (n_state).
    telescopes : list of dict
        ``telescopes.<T>`` slice of each arm (``central_obscuration_ratio``, ``exit_pupil_diameter_m``: the
        laboratory pupil of the shift; a slice without it gets the coupling without the pupil shift).
    decimation : int
        Simulation samples per sensor sample.
    screen_residuals : list of (ScreenResidual or None), optional
        Per arm the residual screen (:class:`imod.atmosphere.phasescreen.ScreenResidual`); None (cases without
        screen strips, e.g. the benchmark's synthetic disturbances): Zernikes only, as before issue 13.
    simulation_rate_hz : float, optional
        Rate of the beam-state samples [Hz], sample 0 at t = 0 of the screen series (required with
        ``screen_residuals``).
    threads : int, optional
        Worker threads of the overlap integral (None: :data:`imod.vinci.fiber.COUPLING_THREADS`); the result
        does not depend on it.

    Returns
    -------
    numpy.ndarray, shape (n_arm, ceil(n_time / decimation))
        Coupling efficiency [-] (ones with ``single_mode_coupling: false``); the overlap rule is
        ``coupling_quadrature`` (:func:`imod.control.injection.beam_state_coupling`).
    """
    from imod.config.params import with_defaults
    from imod.control.fringe_sensor import FringeSensorConfig
    from imod.control.injection import beam_state_coupling, period_mean

    cfg = FringeSensorConfig.from_config(fs)
    noll = [int(s[1:]) for s in labels if s.startswith("Z") and s[1:].isdigit() and int(s[1:]) >= 2]
    rows = [labels.index(f"Z{j}") for j in noll]
    shift_rows = [labels.index("dv"), labels.index("dw")] if "dv" in labels and "dw" in labels else None
    used = rows + (shift_rows or [])
    lo, hi = (min(used), max(used) + 1) if used else (0, 0)
    if screen_residuals is not None:
        if len(screen_residuals) != len(telescopes):
            raise ValueError(f"screen_residuals has {len(screen_residuals)} entries; expected one per arm "
                             f"({len(telescopes)})")
        if simulation_rate_hz is None or not simulation_rate_hz > 0:
            raise ValueError(f"simulation_rate_hz = {simulation_rate_hz!r}: a positive rate is required with "
                             "screen_residuals")
        times = period_mean(np.arange(beam_state.shape[-1], dtype=float), decimation) / float(simulation_rate_hz)
    workers = 1 if threads is None else max(1, int(threads))
    arm_pool = workers > 1 and len(telescopes) > 1

    def one(i: int) -> np.ndarray:
        t = with_defaults(telescopes[i], "telescopes.*")
        if not cfg.single_mode_coupling:
            return np.ones(-(-beam_state.shape[-1] // decimation))
        # period means of the span of rows the overlap reads (a view of consecutive rows: no copy)
        z = period_mean(beam_state[i, lo:hi], decimation)
        # the Zernike OPDs do not depend on the pupil scale; the shift [m] is in the laboratory pupil, so it
        # enters only where that pupil's diameter is in the slice
        lab = t.get("exit_pupil_diameter_m")
        shift = None if shift_rows is None or lab is None else z[[r - lo for r in shift_rows]]
        # with several arms the threads go over arms, each arm's time chunks then serial (the same chunks and
        # operations either way: the result does not depend on the thread count)
        return beam_state_coupling(z[[r - lo for r in rows]], noll, pupil_diameter_m=lab or t["aperture_diameter_m"],
                                   obscuration_ratio=t["central_obscuration_ratio"],
                                   wavelength_m=cfg.wavelength_m, shift_m=shift,
                                   grid_points=cfg.coupling_grid_points, quadrature=cfg.coupling_quadrature,
                                   screen_residual=None if screen_residuals is None else screen_residuals[i],
                                   times_s=None if screen_residuals is None else times,
                                   threads=1 if arm_pool else threads)

    progress = Progress("FSU coupling: arms", len(telescopes))
    if arm_pool:
        from concurrent.futures import ThreadPoolExecutor

        with ThreadPoolExecutor(min(workers, len(telescopes))) as pool:
            out = []
            for r in pool.map(one, range(len(telescopes))):
                out.append(r)
                progress.step()
    else:
        out = []
        for i in range(len(telescopes)):
            out.append(one(i))
            progress.step()
    return np.array(out)


def with_fsu_coupling(ds: xr.Dataset, coupling: np.ndarray, photons_full: np.ndarray) -> xr.Dataset:
    """Add the FSU coupling per arm and sample (``fsu_coupling``) and its mean to a fringe-tracking dataset."""
    from imod.io.netcdf import var

    n = ds.sizes["sample"]
    ds["fsu_coupling"] = var(coupling[:, :n], ("arm", "sample"), "1",
                             "H-band single-mode fibre coupling of each arm per sensor sample (FSU flux factor)")
    ds.attrs["fsu_coupling_mean"] = coupling[:, :n].mean(axis=1)
    ds.attrs["fsu_arm_photons_full_coupling"] = np.asarray(photons_full, dtype=float)
    return ds


def fringe_tracker(control: dict, sensor):
    """The loop :class:`imod.control.controller.FringeTracker` from the ``control`` slice and the sensor model."""
    from imod.control.controller import Controller, FringeTracker
    from imod.control.delay_line import DelayLine

    return FringeTracker(sensor=sensor, controller=Controller.from_config(control["controller"]),
                         delay_line=DelayLine.from_config(control["delay_line"]),
                         simulation_rate_hz=control["simulation_rate_hz"], fringe_tracking=control["fringe_tracking"],
                         reference_arm=control["reference_arm"], acquisition=control["acquisition"])


def with_scan_modulation(ds: xr.Dataset, control: dict) -> xr.Dataset:
    """Apply ``control.scan_modulation`` (when its peak-to-valley is > 0) to a fringe-tracking result."""
    from imod.control.loop import ScanModulation

    scan = ScanModulation.from_config(control.get("scan_modulation"))
    if not scan.enabled:
        return ds
    from imod.control.delay_line import DelayLine
    from imod.control.loop import add_scan_modulation

    return add_scan_modulation(ds, scan, DelayLine.from_config(control["delay_line"]))


def closed_loop_stage(disturbances: xr.Dataset, *, control: dict, magnitude_h: float,
                      telescopes: list[dict]) -> xr.Dataset:
    """Fringe-tracking loop (FINITO + OPDC + delay lines) or open loop, per the case."""
    from imod.control.loop import simulate_fringe_tracking

    sensor = fringe_sensor(control["fringe_sensor"], magnitude_h=magnitude_h, telescopes=telescopes)
    ft = fringe_tracker(control, sensor)
    rng = np.random.default_rng(control["seed"])
    with Progress("closed loop", steps=["FSU coupling", "fringe-tracking loop", "scan modulation"]) as progress:
        progress.start(loop_description(disturbances["piston_opd"].shape, ft, "piston model"))
        progress.begin("FSU coupling", "single-mode coupling of each arm from its tilt, per sensor sample")
        full = arm_photons_per_sample(control["fringe_sensor"], magnitude_h=magnitude_h, telescopes=telescopes)
        coupling = fsu_coupling_from_tilt(control["fringe_sensor"], disturbances["tilt"].values,
                                          telescopes=telescopes, decimation=ft.decimation)
        progress.begin("fringe-tracking loop")
        ds = simulate_fringe_tracking(disturbances["piston_opd"].values, ft, rng=rng,
                                      arm_photons=full[:, None] * coupling)
        ds.attrs["fsu_photons_per_sample"] = sensor.photons_per_sample
        ds = with_fsu_coupling(ds, coupling, full)
        progress.begin("scan modulation")
        ds = with_scan_modulation(ds, control)
        progress.finish(loop_summary(ds, progress.elapsed))
    # the record starts at the batch start: the epoch of the disturbances' time coordinate
    return with_time_origin(ds, time_origin(disturbances["time"]), ("time", "sample_time"))


def loop_description(shape: tuple[int, ...], ft, model: str) -> str:
    """What a closed-loop job simulates, with its sizes (the start line of its progress report).

    Parameters
    ----------
    shape : tuple of int
        ``(n_arm, n_time)`` of the piston input.
    ft : imod.control.controller.FringeTracker
        The loop (rates, fringe tracking on or off).
    model : str
        ``"piston model"`` or ``"integrated model"``.

    Returns
    -------
    str
        E.g. ``"piston model, 2 arms, 160000 steps at 4000 Hz (40 s), sensor 1000 Hz, fringe tracking on"``.
    """
    n_arm, n_time = shape[0], shape[-1]
    rate = float(ft.simulation_rate_hz)
    return (f"{model}, {n_arm} arms, {n_time} steps at {rate:g} Hz ({n_time / rate:g} s), sensor "
            f"{float(ft.sensor.sample_rate_hz):g} Hz, fringe tracking {'on' if ft.fringe_tracking else 'off'}")


def loop_summary(ds: xr.Dataset, wall_s: float) -> str:
    """The end line of a closed-loop job's progress report: simulated time, speed, residual OPD rms.

    Parameters
    ----------
    ds : xarray.Dataset
        The fringe-tracking dataset (``time``; ``residual_opd_rms`` per baseline where there is one).
    wall_s : float
        Wall time of the job so far [s].

    Returns
    -------
    str
        E.g. ``"40 s simulated (12.9x real time); residual OPD rms 0-1: 85.2 nm"``.
    """
    n = ds.sizes["time"]
    sim = n / float(ds.attrs["simulation_rate_hz"]) if "simulation_rate_hz" in ds.attrs else float("nan")
    out = f"{sim:g} s simulated ({sim / wall_s:.3g}x real time)" if wall_s > 0 else f"{sim:g} s simulated"
    if "residual_opd_rms" in ds and "baseline" in ds.dims:
        rms = ", ".join(f"{b}: {1e9 * r:.1f} nm" for b, r in zip(ds["baseline"].values, ds["residual_opd_rms"].values,
                                                                   strict=True))
        out += f"; residual OPD rms {rms}"
    return out
