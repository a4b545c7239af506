"""Pipeline stage of the integrated model: ``closed_loop.nc`` of a case with structure/optics arms.

Inputs: the case's ``disturbances.nc`` (atmospheric piston, tilt, higher-order Zernikes; wind forces and ground
acceleration per arm) and, per telescope type of the array, its reduced structure plant
(``plant_reduced.nc``) and linear optical model (``lom.nc``). See :mod:`imod.integrated.model`.
"""

from __future__ import annotations

import logging

import numpy as np
import xarray as xr

from imod.config.params import with_defaults
from imod.integrated.closed_loop import (
    ArmVibration,
    build_arm_models,
    integrated_dataset,
    simulate_arms,
    single_arm_piston_dataset,
)
from imod.integrated.feedforward import VibrationFeedforward
from imod.integrated.frames import mirror_outputs
from imod.integrated.model import ArmModel
from imod.integrated.params import ArmTelescope, LateralPupil, TipTilt, TipTiltSource
from imod.io.netcdf import time_origin, with_time_origin
from imod.progress import Progress

log = logging.getLogger(__name__)


def arm_telescopes(telescopes: list[dict], telescope_names: list[str], stations: list[str]) -> list[ArmTelescope]:
    """The arms' telescopes from their ``telescopes.<T>`` slices (schema defaults filled), names and stations."""
    out = []
    for tel, name, station in zip(telescopes, telescope_names, stations, strict=True):
        t = with_defaults(tel, "telescopes.*")
        out.append(ArmTelescope(name=name, station=station, kind=t["kind"],
                                aperture_diameter_m=t["aperture_diameter_m"],
                                central_obscuration_ratio=t["central_obscuration_ratio"],
                                fast_tiptilt=bool(t["fast_tiptilt"])))
    return out


def tiptilt_source(source: dict, atmosphere: dict) -> TipTiltSource:
    """Tip/tilt guide source: the V magnitude where the source has one, else H; r0 from ``atmosphere``."""
    mag = source.get("magnitude_v")
    band = "V" if mag is not None else "H"
    mag = mag if mag is not None else source["magnitude_h"]
    return TipTiltSource(magnitude=mag, band=band, r0_m=atmosphere["r0_m"],
                         r0_wavelength_m=atmosphere["r0_wavelength_m"])


def build_arms(*, telescopes: list[dict], telescope_names: list[str], stations: list[str], plants: dict,
               loms: dict, transforms: dict | None, control: dict, source: dict, atmosphere: dict) -> list[ArmModel]:
    """ArmModel per arm (:func:`imod.integrated.closed_loop.build_arm_models`) from the per-type artefacts and the
    config slices."""
    return build_arm_models(arm_telescopes(telescopes, telescope_names, stations), plants=plants, loms=loms,
                            transforms=transforms, base_rate_hz=float(control["simulation_rate_hz"]),
                            tiptilt=TipTilt.from_config(control.get("tiptilt")),
                            lateral=LateralPupil.from_config(control.get("lateral_pupil")),
                            source=tiptilt_source(source, atmosphere))


def integrated_closed_loop_stage(disturbances: xr.Dataset, *, plants: dict, loms: dict, control: dict,
                                 source: dict, atmosphere: dict, telescopes: list[dict], telescope_names: list[str],
                                 stations: list[str], transforms: dict | None = None,
                                 fringe_sensor_noise: bool = True, root: str = ".", threads: int = 1) -> xr.Dataset:
    """Integrated closed loop of one case (structure + optics + tip/tilt + lateral pupil + fringe tracking).

    Returns the :func:`imod.control.loop.simulate_fringe_tracking` dataset (piston = the arms' total Z1) plus
    ``beam_state`` (arm, beam_state, time) closed-loop, ``beam_state_open_loop_rms``, image motion open/closed,
    tip/tilt commands and mirror rotations, pupil shift; attrs describe every loop. With a single arm there is
    no baseline: fringe tracking (and scan modulation) is not simulated, the piston part is
    :func:`imod.integrated.closed_loop.single_arm_piston_dataset` (``fringe_tracking`` = 0, ``delay_line_opd`` = 0,
    no ``baseline`` dimension, no ``reference_arm`` attr) and everything else is computed as for several arms
    (the arms are independent apart from fringe tracking, which does not feed back into the beam state).
    Vibration lines (``telescopes.<T>.vibration``, table path relative to ``root``) add to the beam state through
    the LOM; with ``control.vibration_feedforward.enabled`` the accelerometer estimate is fed forward to the delay
    lines (:func:`with_feedforward`).

    ``threads`` (>= 1) is the number of worker threads of every pool of this call (structure outputs, vibration
    lines over arms, FSU coupling chunks): the pipeline passes the cores its rule declares (``snakemake.threads``).
    The result is bitwise the same for any value (``tests/unit/test_integrated_fast_path.py``).
    """
    from imod.control.loop import simulate_fringe_tracking
    from imod.integrated.wiring import block_model
    rate = float(control["simulation_rate_hz"])
    progress = Progress("closed loop", steps=["arm models", "beam states and arm loops", "FSU coupling",
                                              "fringe-tracking loop", "dataset"])
    n_t = disturbances.sizes["time"]
    progress.start(f"integrated model, {len(telescopes)} arms ({', '.join(telescope_names)}), {n_t} steps at "
                   f"{rate:g} Hz ({n_t / rate:g} s), {disturbances.sizes.get('noll', 0)} higher-order Zernikes")
    progress.begin("arm models")
    lateral = LateralPupil.from_config(control.get("lateral_pupil"))
    tiptilt = TipTilt.from_config(control.get("tiptilt"))
    arms = build_arm_models(arm_telescopes(telescopes, telescope_names, stations), plants=plants, loms=loms,
                            transforms=transforms, base_rate_hz=rate, tiptilt=tiptilt, lateral=lateral,
                            source=tiptilt_source(source, atmosphere))
    model = block_model(arms, lateral=lateral, base_rate_hz=rate,
                        fringe_sensor_rate_hz=float(control["fringe_sensor"]["sample_rate_hz"]),
                        n_zernike_ho=disturbances.sizes.get("noll", 0))
    model.check()                                   # mis-wired ports stop here, before anything runs
    ff = VibrationFeedforward.from_config(control.get("vibration_feedforward"))
    progress.begin("beam states and arm loops", "structure through the LOM, vibration lines, atmosphere; tip/tilt "
                                                "and lateral-pupil loops")
    run = simulate_arms(arms, disturbances, seed=control["seed"],
                        vibration=arm_vibrations(telescopes, stations, has_lom=[t in loms for t in telescope_names],
                                                 root=root),
                        sensed_mirrors=list(ff.mirrors) if ff.enabled and len(arms) > 1 else None,
                        sample_rate_hz=rate, threads=threads)
    rng = np.random.default_rng(control["seed"])
    if len(arms) == 1:
        # one arm: no baseline, so no fringe sensor, OPD controller or delay-line correction (and no scan
        # modulation, which feeds VINCI); the arm-level variables of the fringe-tracking dataset, DL at rest
        ds = single_arm_piston_dataset(run.piston, sample_rate_hz=rate)
    else:
        # fringe tracking across arms on the total piston (incl. structure and tip/tilt cross-coupling)
        from imod.pipeline.closed_loop import fringe_sensor, fringe_tracker

        sensor = fringe_sensor(control["fringe_sensor"], magnitude_h=source["magnitude_h"], telescopes=telescopes,
                               noise=fringe_sensor_noise)
        ft = fringe_tracker(control, sensor)
        from imod.pipeline.closed_loop import arm_photons_per_sample, fsu_coupling_from_beam_state, with_fsu_coupling
        from imod.pipeline.disturbances import screen_residuals

        # FINITO flux per sample: full-aperture flux x the arm's H-band single-mode coupling (issue 13)
        full = arm_photons_per_sample(control["fringe_sensor"], magnitude_h=source["magnitude_h"],
                                      telescopes=telescopes)
        progress.begin("FSU coupling", "single-mode coupling from the closed-loop beam state, per sensor sample")
        coupling = None if sensor.noise_free else fsu_coupling_from_beam_state(
            control["fringe_sensor"], run.beam_state, run.labels, telescopes=telescopes, decimation=ft.decimation,
            screen_residuals=screen_residuals(disturbances), simulation_rate_hz=rate, threads=threads)
        ff_opd = feedforward_opd(run, ff, control, rate) if ff.enabled else None   # vibration feed-forward
        piston = run.piston if ff_opd is None else run.piston + ff_opd
        progress.begin("fringe-tracking loop", f"sensor {float(ft.sensor.sample_rate_hz):g} Hz, fringe tracking "
                                               f"{'on' if ft.fringe_tracking else 'off'}")
        ds = simulate_fringe_tracking(piston, ft, rng=rng,
                                      arm_photons=None if coupling is None else full[:, None] * coupling)
        if ff_opd is not None:                      # the same loop and noise draw without it, for the comparison
            ref = simulate_fringe_tracking(run.piston, ft, rng=np.random.default_rng(control["seed"]),
                                           arm_photons=None if coupling is None else full[:, None] * coupling)
            ds = with_feedforward(ds, run, ff_opd, ff, ref)
        if coupling is not None:
            ds = with_fsu_coupling(ds, coupling, full)
        from imod.pipeline.closed_loop import with_scan_modulation

        ds = with_scan_modulation(ds, control)
        ds.attrs["fsu_photons_per_sample"] = sensor.photons_per_sample
    progress.begin("dataset")
    ds = integrated_dataset(ds, arms, run, model, sample_rate_hz=rate)
    if len(arms) > 1:                               # one arm: no star topology, control.reference_arm does not apply
        ds.attrs["reference_arm"] = int(control["reference_arm"])
    from imod.pipeline.closed_loop import loop_summary

    progress.finish(loop_summary(ds, progress.elapsed))
    # the record starts at the batch start: the epoch of the disturbances' time coordinate
    return with_time_origin(ds, time_origin(disturbances["time"]), ("time", "sample_time"))


def arm_vibrations(telescopes: list[dict], stations: list[str], *, has_lom: list[bool],
                   root: str = ".") -> list[ArmVibration | None]:
    """Per arm its vibration lines from ``telescopes.<T>.vibration`` (None: disabled or no LOM), table telescope
    from the station (U1 -> UT1) or the configured ``telescope_id``; arm ``a`` seeds ``seed + 1000 a``."""
    from pathlib import Path

    from imod.structure.vibration import Vibration, read_vibration_lines, telescope_id_for_station

    out: list[ArmVibration | None] = []
    for a, (tel, station, lom) in enumerate(zip(telescopes, stations, has_lom, strict=True)):
        v = Vibration.from_config(tel.get("vibration"))
        if not v.enabled or not lom:
            out.append(None)
            continue
        tid = telescope_id_for_station(station) if v.telescope_id == "station" else v.telescope_id
        lines = read_vibration_lines(Path(root) / v.table, tid, v)
        out.append(ArmVibration(telescope_id=tid, lines=lines, mirrors=list(v.mirrors), seed=v.seed + 1000 * a,
                                drift_time_s=v.drift_time_s))
    return out


def feedforward_opd(run, ff: VibrationFeedforward, control: dict, rate: float) -> np.ndarray:
    """DL OPD (n_arm, n_t) [m] of the accelerometer feed-forward command -g e(t) per arm
    (:mod:`imod.integrated.feedforward`; arm ``a``'s sensor noise from ``ff.seed + 1000 a``)."""
    from imod.control.delay_line import DelayLine
    from imod.integrated.feedforward import accelerometer_estimate, delay_line_feedforward

    cmd = np.stack([-ff.gain * accelerometer_estimate(run.sensed_opl[a], run.sensed_weights[a], ff,
                                                      sample_rate_hz=rate,
                                                      rng=np.random.default_rng(ff.seed + 1000 * a))
                    for a in range(run.sensed_opl.shape[0])])
    return delay_line_feedforward(cmd, DelayLine.from_config(control["delay_line"]), sample_rate_hz=rate)


def with_feedforward(ds: xr.Dataset, run, ff_opd: np.ndarray, ff: VibrationFeedforward,
                     reference: xr.Dataset) -> xr.Dataset:
    """The fringe-tracking dataset run on p + m (m = ``ff_opd``, the DL's response to the feed-forward) restated
    as the exact superposition: ``piston_opd`` = p, ``delay_line_opd`` += m (``path_opd``, ``residual_opd``
    unchanged); adds ``vibration_feedforward_opd``, ``accelerometer_sensed_opd`` (arm, time) [m],
    ``residual_opd_rms_without_feedforward`` (baseline) and its attr ``*_m`` from ``reference`` (the same loop and
    noise draw without feed-forward)."""
    from imod.io.netcdf import var

    out = ds.copy()
    for key, sign in (("piston_opd", -1.0), ("delay_line_opd", 1.0)):
        attrs = dict(ds[key].attrs)
        out[key] = ds[key] + sign * ff_opd
        out[key].attrs = attrs
    out["vibration_feedforward_opd"] = var(ff_opd, ("arm", "time"), "m",
                                           "delay-line OPD of the accelerometer feed-forward command")
    out["accelerometer_sensed_opd"] = var(run.sensed_opl, ("arm", "time"), "m",
                                          "true OPD of the instrumented mirrors' normal motion (feed-forward input)")
    out["residual_opd_rms_without_feedforward"] = var(reference["residual_opd_rms"].values, ("baseline",), "m",
                                                      "residual OPD rms of the same loop without feed-forward")
    out.attrs.update(vibration_feedforward=1, vibration_feedforward_mirrors=",".join(ff.mirrors),
                     vibration_feedforward_high_pass_hz=ff.high_pass_hz, vibration_feedforward_latency_s=ff.latency_s,
                     vibration_feedforward_gain=ff.gain, vibration_feedforward_noise_m_s2_rthz=ff.noise_m_s2_rthz,
                     residual_opd_rms_without_feedforward_m=reference.attrs["residual_opd_rms_m"])
    return out


def structure_transforms(loms: dict, plants: dict, telescopes: dict, *, root: str = ".") -> dict:
    """Per structured telescope type: (n_pert, n_mirror_out) map of structure-frame mirror motions to the LOM's
    mirror-local frames (:func:`imod.integrated.frames.structure_to_lom`: optics layout vs the structure model
    built at ``structure.altitude_deg``, lever arm from the node centroid to the optical vertex)."""
    from pathlib import Path

    from imod.integrated.frames import structure_geometry, structure_to_lom
    from imod.optics.prescription import load_train
    from imod.pipeline.optics import optics_prescription
    from imod.structure.external import geometry_source
    from imod.structure.params import Structure, StructureTables

    out = {}
    for name, plant in plants.items():
        tel = telescopes[name]
        st = tel["structure"]
        train = load_train(str(Path(root) / optics_prescription(tel)))
        model, frame, groups = geometry_source(st, plant)      # parametric frame, or an external FE model
        altitude = Structure.from_config(st).altitude_deg
        mirrors = StructureTables.from_config(st["tables"]).mirrors
        geo = structure_geometry(model, altitude, Path(root) / mirrors, name=name, frame=frame, groups=groups)
        outs = [str(o) for o in plant["output"].values]
        mirror = mirror_outputs(outs)
        pert = [str(p) for p in loms[name]["perturbation"].values]
        out[name] = structure_to_lom(train, geo, perturbation_labels=pert, structure_outputs=mirror)
    return out


def integrated_stage(disturbances: xr.Dataset, *, lom_paths: list[str], plant_paths: list[str], control: dict,
                     integrated: dict, telescopes: list[dict], magnitude_h: float | None = None,
                     root: str = ".", threads: int = 1) -> xr.Dataset:
    """Integrated model closed loop (:func:`imod.pipeline.integrated.integrated_closed_loop_stage`) from the
    per-type artefacts: ``lom_paths`` in ``integrated.lom_types`` order, ``plant_paths`` in
    ``integrated.plant_types`` order (``magnitude_h``: unused, the source slice is in ``integrated``);
    ``threads``: worker threads of every pool of the call (the rule's ``snakemake.threads``; the result does not
    depend on it)."""
    from imod.io.netcdf import read_dataset

    loms = {t: read_dataset(p) for t, p in zip(integrated["lom_types"], lom_paths, strict=True)}
    plants = {t: read_dataset(p) for t, p in zip(integrated["plant_types"], plant_paths, strict=True)}
    kinds = dict(zip(integrated["telescope_names"], telescopes, strict=True))
    transforms = structure_transforms(loms, plants, kinds, root=root)
    from imod.pipeline.optics import field_rotated_loms
    loms = field_rotated_loms(loms, plants, kinds, root=root)   # issue 13: field rotation at the altitude
    return integrated_closed_loop_stage(
        disturbances, plants=plants, loms=loms, control=control, source=integrated["source"],
        atmosphere=integrated["atmosphere"], telescopes=telescopes, telescope_names=integrated["telescope_names"],
        stations=integrated["stations"], transforms=transforms, root=root, threads=threads)
