"""Integrated closed loop of one case: the arms' models from the per-type artefacts, the arms' beam states with
their tip/tilt and lateral-pupil loops closed, and the ``closed_loop.nc`` variables of the integrated model.

The fringe tracking across arms (:func:`imod.control.loop.simulate_fringe_tracking`) runs between
:func:`simulate_arms` and :func:`integrated_dataset` (in :mod:`imod.pipeline.integrated`); a single arm has no
baseline and gets :func:`single_arm_piston_dataset` instead. See :mod:`imod.integrated.model` for the model.
"""

from __future__ import annotations

import dataclasses
import json
import os
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import xarray as xr

from imod.integrated.frames import FAST_TIPTILT_MIRROR, mirror_outputs
from imod.integrated.model import (
    ArmModel,
    atmosphere_beam_state,
    atmosphere_terms,
    rms_about_mean,
    rms_from_moments,
    simulate_arm_loops,
    state_labels,
    structure_beam_state,
    tilt_to_image_matrix,
)
from imod.integrated.params import ArmTelescope, LateralPupil, TipTilt, TipTiltSource
from imod.integrated.ports import Model
from imod.io.netcdf import var
from imod.progress import Progress
from imod.structure.vibration import line_phase_rad

__all__ = ["LATERAL_MIRROR", "SINGLE_ARM_NOTE", "TIPTILT_MIRROR", "TIPTILT_OUTPUT", "ArmVibration", "ArmsRun",
           "beam_state_labels", "build_arm_models", "centroid_noise_rad", "integrated_dataset", "sensed_structure_opl",
           "line_displacements", "simulate_arms", "single_arm_piston_dataset", "structure_inputs",
           "vibration_beam_state"]

#: mirror carrying the fast tip/tilt correction per telescope kind (paper Sect. 3.2.1: "M2 (UT) or M6 (AT)")
TIPTILT_MIRROR = FAST_TIPTILT_MIRROR
#: mirror of the lateral-pupil actuator (paper Sect. 3.2.1): M10 of the UT Coude train sits near the Coude focus, so
#: its rotation shifts the laboratory pupil (dv, dw) without moving the image (UT lom.nc: |d(dv, dw)/d(rx, ry)| =
#: 1.67-1.69 m/rad, Z2/Z3 below 1e-8 of that). The AT and siderostat trains in data/optics have no M10: there
#: an ideal pupil-shift actuator stands in (stated in closed_loop.nc attrs ``arm<i>_lateral_pupil_actuator``)
LATERAL_MIRROR = "M10"
#: focal-plane output where the tip/tilt sensor sits (transmitted Coudé focus, paper Sect. 3.2.1)
TIPTILT_OUTPUT = "coude_focus"
#: the optimised simulation path (issue 17): vibration lines by :func:`line_displacements`, threaded over arms;
#: False: the reference path (:func:`imod.structure.vibration.vibration_displacements`, serial), equal to ~1e-15
FAST_PATH = True
#: default worker threads over the arms' vibration lines when :func:`simulate_arms` is not given ``threads``: 1, or
#: ``IMOD_VIBRATION_THREADS``
VIBRATION_THREADS = int(os.environ.get("IMOD_VIBRATION_THREADS", 1))
#: closed_loop.nc attr ``fringe_tracking_note`` of a single-arm case
SINGLE_ARM_NOTE = ("single arm: no baseline, so no fringe tracking (fringe sensor, OPD controller, delay-line "
                   "correction) and no VINCI/FITS/DRS; delay_line_opd = 0, path_opd = piston_opd")


def centroid_noise_rad(*, magnitude: float, band: str, diameter_m: float, obscuration_ratio: float,
                       bandwidth_m: float, throughput: float, sample_rate_hz: float, wavelength_m: float,
                       r0_m: float, r0_wavelength_m: float) -> tuple[float, float]:
    """Photon-noise centroid error per axis and sample [rad on sky] and photons per sample.

    sigma = FWHM / (2.355 sqrt(N)) (centroid of a Gaussian spot of N photons; Rousset 1999 for the
    photon-noise-limited centroid), FWHM = max(0.98 lambda / r0(lambda), 1.03 lambda / D) (seeing or diffraction
    limited image at the sensor wavelength).

    Parameters
    ----------
    magnitude : float
        Source magnitude in ``band``.
    band : str
        Photometric band (:func:`imod.photometry.photon_rate`).
    diameter_m : float
        Aperture diameter D [m].
    obscuration_ratio : float
        Central obscuration diameter / D.
    bandwidth_m : float
        Sensor bandwidth [m].
    throughput : float
        Sky-to-detector transmission incl. QE.
    sample_rate_hz : float
        Sensor rate [Hz] (photons per sample = rate / sample_rate_hz).
    wavelength_m : float
        Sensor wavelength lambda [m].
    r0_m : float
        Fried parameter [m] at ``r0_wavelength_m``.
    r0_wavelength_m : float
        Wavelength of ``r0_m`` [m].

    Returns
    -------
    sigma_rad : float
        Centroid error per axis and sample [rad on sky].
    photons : float
        Photons per sample.
    """
    from imod.atmosphere.spectra import r0_at_wavelength
    from imod.photometry import photon_rate

    n = photon_rate(magnitude, band, diameter_m=diameter_m, bandwidth_m=bandwidth_m, throughput=throughput,
                    obscuration_ratio=obscuration_ratio) / sample_rate_hz
    r0 = float(r0_at_wavelength(r0_m, r0_wavelength_m, wavelength_m))
    fwhm = max(0.98 * wavelength_m / r0, 1.03 * wavelength_m / diameter_m)
    return fwhm / (2.355 * np.sqrt(max(n, 1e-30))), float(n)


# ---------------------------------------------------------------------------------------------------------------
# arm models


def _remap_rows(lom: xr.Dataset, labels: list[str]) -> np.ndarray:
    """LOM sensitivity on the common beam-state labels (zero rows where the LOM has no such state)."""
    own = [str(s) for s in lom["beam_state"].values]
    sens = np.asarray(lom["sensitivity"].values, float)
    out = np.zeros((len(labels), sens.shape[1]))
    for i, lab in enumerate(own):
        out[labels.index(lab)] = sens[i]
    return out


def _cached(cache: dict, key, make):
    """One object per telescope type (arms of a type share plant, LOM and transform: batched simulation)."""
    if key not in cache:
        cache[key] = make()
    return cache[key]


def beam_state_labels(loms: dict[str, xr.Dataset]) -> list[str]:
    """Beam-state labels common to all arms.

    The default LOM rows (dv, dw, dR, Z1..Z<n>, dX/dY at the Nasmyth and Coude foci, with n the largest Zernike
    count of the LOMs, 37 without LOM) followed by any other row a LOM has; a LOM lacking rows (e.g. a train
    without a Coude focus output) contributes zero there.

    Parameters
    ----------
    loms : dict of str -> xarray.Dataset
        ``lom.nc`` per telescope type (coordinate ``beam_state``).

    Returns
    -------
    list of str
    """
    n_z = max([sum(1 for s in loms[n]["beam_state"].values if str(s).startswith("Z")) for n in loms] or [37])
    labels = state_labels(n_z)
    for n in loms:
        extra = [str(s) for s in loms[n]["beam_state"].values if str(s) not in labels]
        labels += extra
    return labels


def _attach_lom(arm: ArmModel, name: str, lom: xr.Dataset, cache: dict) -> None:
    labels = arm.state_labels
    arm.lom = _cached(cache, (name, "lom"), lambda lom=lom: _remap_rows(lom, labels))
    arm.perturbation_labels = [str(p) for p in lom["perturbation"].values]
    has_image = f"dX_{TIPTILT_OUTPUT}" in [str(s) for s in lom["beam_state"].values]
    if has_image:
        arm.tilt_to_image = tilt_to_image_matrix(arm.lom, labels, arm.perturbation_labels,
                                                 arm.aperture_diameter_m, image=TIPTILT_OUTPUT)


def _attach_plant(arm: ArmModel, name: str, p: xr.Dataset, transforms: dict | None, cache: dict) -> None:
    outs = [str(o) for o in p["output"].values]
    mirror = mirror_outputs(outs)
    arm.plant = _cached(cache, (name, "plant"), lambda p=p, outs=outs: {
        "Ad": p["Ad"].values, "Bd": p["Bd"].values, "C": p["C"].values, "D": p["D"].values,
        "inputs": [str(i) for i in p["input"].values], "outputs": outs})
    arm.mirror_outputs = mirror
    # the plant's own rate goes into its ports: a plant sampled at another rate than the simulation is
    # a rate mismatch that the wiring check reports (naming both ends) before anything runs
    arm.plant["rate_hz"] = 1.0 / float(p.attrs["dt_s"])
    t = None if transforms is None else transforms.get(name)
    if t is None:
        raise ValueError(f"telescope {name!r}: no structure-to-LOM frame transform given")
    arm.to_lom = _cached(cache, (name, "to_lom"), lambda t=t: np.asarray(t, float))


def _attach_tiptilt(arm: ArmModel, tel: ArmTelescope, tiptilt: TipTilt, source: TipTiltSource,
                    base_rate_hz: float) -> None:
    labels = arm.state_labels
    mirror = TIPTILT_MIRROR.get(tel.kind)
    if mirror is None or f"{mirror}_rx" not in arm.perturbation_labels:
        raise ValueError(f"telescopes.{tel.name}.fast_tiptilt: no tip/tilt mirror for kind {tel.kind!r} "
                         f"in its LOM (expected {mirror}_rx, {mirror}_ry)")
    arm.tiptilt_columns = (arm.perturbation_labels.index(f"{mirror}_rx"),
                           arm.perturbation_labels.index(f"{mirror}_ry"))
    # sensed quantity: the image at the Coude focus; a train without that output (the AT file) senses
    # the wavefront tilt Z2/Z3 of the beam instead (stated: same loop, sensor units m of Noll coefficient)
    sense = ("dX", "dY") if arm.tilt_to_image is not None else None
    arm.image_rows = ((labels.index(f"dX_{TIPTILT_OUTPUT}"), labels.index(f"dY_{TIPTILT_OUTPUT}"))
                      if sense else (labels.index("Z2"), labels.index("Z3")))
    f_tt = float(tiptilt.sensor_rate_hz)
    sig_rad, n_ph = centroid_noise_rad(
        magnitude=source.magnitude, band=source.band, diameter_m=arm.aperture_diameter_m,
        obscuration_ratio=float(tel.central_obscuration_ratio),
        bandwidth_m=float(tiptilt.bandwidth_m), throughput=float(tiptilt.throughput),
        sample_rate_hz=f_tt, wavelength_m=float(tiptilt.wavelength_m),
        r0_m=source.r0_m, r0_wavelength_m=source.r0_wavelength_m)
    focal = (float(np.sqrt(abs(np.linalg.det(arm.tilt_to_image)))) if arm.tilt_to_image is not None
             else arm.aperture_diameter_m / 4.0)          # m of sensed quantity per rad on sky
    arm.tiptilt = tiptilt.loop_spec(base_rate_hz, focal * sig_rad)
    arm.tiptilt_info = {"photons_per_sample": n_ph, "noise_rad": sig_rad, "focal_length_m": focal,
                        "mirror": mirror}
    arm.tiptilt_sensor = str(tiptilt.sensor)


def _attach_lateral(arm: ArmModel, name: str, lateral: LateralPupil, base_rate_hz: float) -> None:
    labels = arm.state_labels
    if arm.lateral_columns is not None and arm.image_rows is not None:
        # the loops are closed one after the other (tip/tilt, then pupil): exact only if the pupil actuator
        # does not move what the tip/tilt sensor sees (M10 sits downstream of the Coude focus)
        lc = list(arm.lateral_columns)
        pupil = [labels.index("dv"), labels.index("dw")]
        leak = np.abs(arm.lom[np.ix_(list(arm.image_rows), lc)]).max()
        if leak > 1e-6 * np.abs(arm.lom[np.ix_(pupil, lc)]).max():
            raise ValueError(f"telescope {name!r}: the lateral-pupil actuator {LATERAL_MIRROR} moves the "
                             f"tip/tilt sensor's quantity (|S| = {leak:.3g} in its LOM); the integrated model "
                             "needs the pupil actuator downstream of the tip/tilt sensor")
    arm.lateral = lateral.loop_spec(base_rate_hz)


def build_arm_models(telescopes: Sequence[ArmTelescope], *, plants: dict[str, xr.Dataset],
                     loms: dict[str, xr.Dataset], transforms: dict[str, np.ndarray] | None, base_rate_hz: float,
                     tiptilt: TipTilt, lateral: LateralPupil, source: TipTiltSource) -> list[ArmModel]:
    """One :class:`imod.integrated.model.ArmModel` per arm from the per-type artefacts and the loop parameters.

    Arms of one telescope type share the same plant, LOM and transform objects (batched simulation).

    Parameters
    ----------
    telescopes : sequence of ArmTelescope
        The arms, in array order.
    plants : dict of str -> xarray.Dataset
        Reduced structure plant (``plant_reduced.nc``: ``Ad, Bd, C, D``, ``input``/``output`` labels, attr
        ``dt_s`` [s]) per structured telescope type.
    loms : dict of str -> xarray.Dataset
        Linear optical model (``lom.nc``: ``sensitivity`` (beam_state, perturbation)) per telescope type.
    transforms : dict of str -> ndarray, shape (n_pert, n_mirror_out), or None
        Structure-frame mirror motions -> LOM perturbations per structured type (required for each plant).
    base_rate_hz : float
        Simulation rate [Hz].
    tiptilt : TipTilt
        Fast tip/tilt loop (arms whose telescope has ``fast_tiptilt`` and a LOM).
    lateral : LateralPupil
        Lateral pupil loop (arms with a LOM, when its gain is > 0).
    source : TipTiltSource
        Source and seeing of the tip/tilt sensor's photon noise.

    Returns
    -------
    list of ArmModel

    Raises
    ------
    ValueError
        A plant without transform, a tip/tilt telescope whose LOM lacks its mirror's rx/ry columns, or a pupil
        actuator that moves the tip/tilt sensor's quantity.
    """
    labels = beam_state_labels(loms)
    arms = []
    cache: dict = {}
    for tel in telescopes:
        name = tel.name
        arm = ArmModel(telescope=name, station=tel.station, aperture_diameter_m=float(tel.aperture_diameter_m),
                       state_labels=labels)
        if name in loms:
            _attach_lom(arm, name, loms[name], cache)
        if name in plants:
            _attach_plant(arm, name, plants[name], transforms, cache)
        if tel.fast_tiptilt and name in loms:     # gain 0 keeps the loop, open (its output is zero)
            _attach_tiptilt(arm, tel, tiptilt, source, base_rate_hz)
        if f"{LATERAL_MIRROR}_rx" in arm.perturbation_labels:
            arm.lateral_columns = (arm.perturbation_labels.index(f"{LATERAL_MIRROR}_rx"),
                                   arm.perturbation_labels.index(f"{LATERAL_MIRROR}_ry"))
        if name in loms and lateral.closed:
            _attach_lateral(arm, name, lateral, base_rate_hz)
        arms.append(arm)
    return arms


# ---------------------------------------------------------------------------------------------------------------
# simulation


def structure_inputs(arms: list[ArmModel], disturbances: xr.Dataset, n_pre: int) -> np.ndarray | list:
    """Plant input histories (preroll + run) per arm.

    Parameters
    ----------
    arms : list of ArmModel
    disturbances : xarray.Dataset
        ``disturbances.nc``: ``structure_wind_force`` (arm, load_case, time) [N], ``structure_ground_acceleration``
        (arm, axis3, time) [m s-2] and, with a preroll, their ``*_preroll`` (arm, ., preroll) counterparts.
    n_pre : int
        Preroll samples before t = 0 (0: none).

    Returns
    -------
    ndarray, shape (n_arm, n_in, n_pre + n_time), or list
        One array when every structured arm's plant has the same number of inputs (filled in one copy; arms
        without a plant get zero rows), else a list with None for arms without a plant.
    """
    plant_arms = [i for i, a in enumerate(arms) if a.plant is not None]
    if not plant_arms:
        return [None] * len(arms)
    if "structure_wind_force" not in disturbances:
        i = plant_arms[0]
        raise ValueError(f"disturbances.nc: arm {i} ({arms[i].telescope}) has a structure plant but the file has no "
                         "structure_wind_force (the disturbances rule needs the telescope's wind_load_cases)")
    cases = [str(c) for c in disturbances["load_case"].values]
    n_t = disturbances.sizes["time"]
    src = {"wind": (disturbances["structure_wind_force"].values,
                    disturbances["structure_wind_force_preroll"].values if n_pre else None),
           "ground": (disturbances["structure_ground_acceleration"].values,
                      disturbances["structure_ground_acceleration_preroll"].values if n_pre else None)}
    n_in = {len(arms[i].plant["inputs"]) for i in plant_arms}
    out = np.zeros((len(arms), n_in.pop(), n_pre + n_t)) if len(n_in) == 1 else [None] * len(arms)
    for i in plant_arms:
        names = arms[i].plant["inputs"]
        u = out[i] if isinstance(out, np.ndarray) else np.empty((len(names), n_pre + n_t))
        for k, name in enumerate(names):
            if name.startswith("wind_"):
                key, row = "wind", cases.index(name[5:])
            elif name.startswith("ground_a"):
                key, row = "ground", "xyz".index(name[-1])
            else:
                raise ValueError(f"plant input {name!r} of telescope {arms[i].telescope!r}: no disturbance drives it")
            run, pre = src[key]
            u[k, n_pre:] = run[i, row]
            if n_pre:   # the samples before t = 0: the structure enters the run in its stationary response
                u[k, :n_pre] = pre[i, row]
        if not isinstance(out, np.ndarray):
            out[i] = u
    return out


@dataclass(frozen=True)
class ArmVibration:
    """The vibration lines of one arm (:mod:`imod.structure.vibration`).

    Parameters
    ----------
    telescope_id : str
        Table telescope (``UT1`` ..).
    lines : list of imod.structure.vibration.VibrationLine
    mirrors : list of str
        Mirrors carrying lines (each ``<mirror>_tz`` a LOM column).
    seed : int
        Seed of this arm's line series.
    drift_time_s : float
        Correlation time of the frequency wander [s].
    """

    telescope_id: str
    lines: list
    mirrors: list
    seed: int
    drift_time_s: float


def _tz_columns(arm: ArmModel, mirrors: Sequence[str]) -> list[int]:
    missing = [m for m in mirrors if f"{m}_tz" not in arm.perturbation_labels]
    if missing:
        raise ValueError(f"telescope {arm.telescope!r}: no LOM column {[m + '_tz' for m in missing]} for the "
                         "vibration lines / accelerometers (telescopes.<T>.vibration.mirrors)")
    return [arm.perturbation_labels.index(f"{m}_tz") for m in mirrors]


def vibration_beam_state(arm: ArmModel, vib: ArmVibration, *, n_time: int, sample_rate_hz: float,
                         out: np.ndarray, reference: bool = False, displacement: np.ndarray | None = None) -> dict:
    """Add one arm's vibration beam state S[:, <mirror>_tz] x(t) into ``out`` (n_state, n_time) in place.

    Parameters
    ----------
    arm : ArmModel
        With a LOM.
    vib : ArmVibration
    n_time : int
        Samples.
    sample_rate_hz : float
        [Hz]
    out : ndarray, shape (n_state, n_time)
        Beam state, added to.
    reference : bool
        The unoptimised path (:func:`imod.structure.vibration.vibration_displacements`, the beam state formed
        and its rms taken): the reference of the fast path (equal to ~1e-12 relative).
    displacement : ndarray, shape (n_mirror, n_time), optional
        The lines' mirror displacements [m] when already synthesised (:func:`line_displacements` with this arm's
        lines and seed); None: synthesised here.

    Returns
    -------
    dict
        ``displacement`` (n_mirror, n_t) [m], ``beam_rms`` (n_state,) [m] rms of the vibration beam state,
        ``opd_rms`` (n_mirror,) [m] rms of each mirror's Z1, ``table_opl_rms`` (n_mirror,) [m] quadrature sum of
        the table's lines per mirror, ``piston`` (n_t,) [m] the vibration Z1, ``mirrors`` (the rows of the others).
    """
    from imod.integrated.model import add_product

    if arm.lom is None:
        raise ValueError(f"telescope {arm.telescope!r}: vibration lines need a LOM")
    cols = _tz_columns(arm, vib.mirrors)
    x = displacement
    if x is None:
        x = arm_line_displacements(vib, n_time=n_time, sample_rate_hz=sample_rate_hz, reference=reference)
    iz1 = arm.state_labels.index("Z1")
    w = arm.lom[iz1, cols]
    table = np.array([np.sqrt(sum(ln.opl_rms_m ** 2 for ln in vib.lines if ln.mirror == m)) for m in vib.mirrors])
    m = arm.lom[:, cols]
    if reference:
        zv = np.zeros((len(arm.state_labels), n_time))
        add_product(zv, m, x)
        out += zv
        beam_rms, piston = rms_about_mean(zv), zv[iz1]
    else:
        # z_v = M x is not formed: its rms from the moments of x (mean M s1 / n, mean square diag(M X X^T M^T) / n,
        # the same formula as rms_about_mean), M x added to out in one GEMM pass
        s1, s2 = x @ np.ones(n_time) / n_time, (x @ x.T) / n_time
        beam_rms = np.sqrt(np.maximum(np.einsum("ij,jk,ik->i", m, s2, m) - (m @ s1) ** 2, 0.0))
        piston = w @ x
        add_product(out, m, x)
    return {"displacement": x, "beam_rms": beam_rms, "opd_rms": np.abs(w) * rms_about_mean(x),
            "table_opl_rms": table, "piston": piston, "mirrors": list(vib.mirrors)}


def arm_line_displacements(vib: ArmVibration, *, n_time: int, sample_rate_hz: float,
                           reference: bool = False) -> np.ndarray:
    """Mirror displacements of one arm's lines: :func:`line_displacements`, or with ``reference``
    :func:`imod.structure.vibration.vibration_displacements` (equal to ~1e-12 relative).

    Parameters
    ----------
    vib : ArmVibration
        The arm's lines, mirrors, seed and wander correlation time.
    n_time : int
        Samples.
    sample_rate_hz : float
        [Hz]
    reference : bool
        The per-sample reference synthesis.

    Returns
    -------
    ndarray, shape (len(vib.mirrors), n_time)
        Mirror-normal displacement [m].
    """
    from imod.structure.vibration import vibration_displacements

    make = vibration_displacements if reference else line_displacements
    return make(vib.lines, list(vib.mirrors), sample_rate_hz=sample_rate_hz, n_samples=n_time, seed=vib.seed,
                drift_time_s=vib.drift_time_s)


def line_displacements(lines: list, mirrors: list[str], *, sample_rate_hz: float, n_samples: int, seed: int,
                       drift_time_s: float = 10.0) -> np.ndarray:
    """:func:`imod.structure.vibration.vibration_displacements` (the reference) as small GEMMs.

    The same generator draws in the same order (each line's envelope nodes, then its phase draws,
    :func:`imod.structure.vibration.line_envelope_nodes`, :func:`imod.structure.vibration.line_phase_rad`). A line
    without frequency wander is, over each block of B = ``ENVELOPE_MAX_STEP`` samples (a multiple of every line's
    node step D), sqrt(2) Re(sum_q c_q h_q(j) exp(i 2 pi f0 dt j)), j = 0..B-1: the block's B / D + 1 envelope
    nodes c_q times the carrier at the block start, h_q the linear-interpolation hat of node q. So each mirror's
    series is one real GEMM (n_blocks x 2 K)·(2 K x B) over its K node columns, with one cos and sin per line and
    block instead of per sample. Lines with wander are summed per sample. Equal to the reference to rounding
    (~1e-14 relative, ``tests/unit/test_integrated_fast_path.py``).

    Parameters
    ----------
    lines : list of imod.structure.vibration.VibrationLine
    mirrors : list of str
        Output rows.
    sample_rate_hz : float
        [Hz]
    n_samples : int
    seed : int
        ``default_rng(seed)`` draws the lines in list order.
    drift_time_s : float
        Correlation time of the frequency wander [s].

    Returns
    -------
    ndarray, shape (len(mirrors), n_samples)
        Mirror-normal displacement [m].
    """
    from imod.structure.vibration import ENVELOPE_MAX_STEP, envelope_step, line_envelope_nodes

    rng = np.random.default_rng(seed)
    n = int(n_samples)
    dt = 1.0 / sample_rate_hz
    B = ENVELOPE_MAX_STEP
    nb = -(-n // B)                                              # blocks (the last one padded)
    out = np.zeros((len(mirrors), nb * B))
    j = np.arange(B)
    cols: dict[int, list] = {}                                   # mirror row -> [(C (nb, K) complex, G (K, B))]
    for line in lines:
        d = envelope_step(line.width_hz, sample_rate_hz)
        nodes = line_envelope_nodes(line, n, dt, d, rng, line.displacement_rms_m)
        phase = line_phase_rad(line, n, dt, drift_time_s, rng) if line.drift_hz > 0 else None
        row = mirrors.index(line.mirror)
        if phase is not None:                                    # wander: per sample, as the reference
            k = np.arange(n)
            f = (k % d) / d
            env = (1.0 - f) * nodes[k // d] + f * nodes[np.minimum(k // d + 1, len(nodes) - 1)]
            out[row, :n] += np.sqrt(2.0) * (env.real * np.cos(phase) - env.imag * np.sin(phase))
            continue
        u = rng.uniform()                                        # the start phase (line_phase_rad's draw)
        per = B // d
        full = np.zeros(nb * per + 1, complex)
        full[:len(nodes)] = nodes
        win = np.lib.stride_tricks.sliding_window_view(full, per + 1)[::per]          # (nb, per + 1) node window
        start = 2 * np.pi * u + 2 * np.pi * (line.frequency_hz * dt) * (np.arange(nb) * B + 1.0)
        c = win * (np.sqrt(2.0) * (np.cos(start) + 1j * np.sin(start)))[:, None]
        hat = np.maximum(0.0, 1.0 - np.abs(j[None, :] - d * np.arange(per + 1)[:, None]) / d)   # (per + 1, B)
        w = 2 * np.pi * (line.frequency_hz * dt) * j
        cols.setdefault(row, []).append((c, hat * (np.cos(w) + 1j * np.sin(w))[None, :]))
    for row, parts in cols.items():
        c = np.hstack([p[0] for p in parts])
        g = np.vstack([p[1] for p in parts])
        # Re(C G) = [Re C, Im C] [Re G; -Im G]
        out[row] += (np.hstack([c.real, c.imag]) @ np.vstack([g.real, -g.imag])).ravel()
    return out[:, :n]


def sensed_structure_opl(arm: ArmModel, inputs: np.ndarray, mirrors: Sequence[str], *, preroll: int,
                         threads: int | None = None) -> np.ndarray:
    """OPD of the structure's normal motion of the instrumented mirrors, sum_k S[Z1, <k>_tz] tz_k(t) (the part of the
    structure response an accelerometer feed-forward sees), shape (n_t,).

    Parameters
    ----------
    arm : ArmModel
        With a plant, LOM and frame transform.
    inputs : ndarray, shape (n_in, preroll + n_t)
        The arm's plant inputs (:func:`structure_inputs`).
    mirrors : sequence of str
        Instrumented mirrors.
    preroll : int
        Leading samples whose outputs are discarded.
    threads : int, optional
        Threads of the simulator (:meth:`imod.structure.simulate.ModalSimulator.simulate`).

    Returns
    -------
    ndarray
    """
    from imod.structure.simulate import ModalSimulator

    cols = _tz_columns(arm, mirrors)
    plant = arm.plant
    rows = [list(plant["outputs"]).index(o) for o in arm.mirror_outputs]
    w = np.zeros(len(arm.perturbation_labels))
    w[cols] = arm.lom[arm.state_labels.index("Z1"), cols]
    row = (w @ arm.to_lom)[None, :]
    sim = ModalSimulator(plant["Ad"], plant["Bd"], row @ np.asarray(plant["C"])[rows],
                         row @ np.asarray(plant["D"])[rows])
    return sim.simulate(np.asarray(inputs, float)[None], discard=preroll, layout="state", threads=threads)[0, 0]


@dataclass
class ArmsRun:
    """The arms' beam states of one run (:func:`simulate_arms`).

    Parameters
    ----------
    beam_state : ndarray, shape (n_arm, n_state, n_time)
        Beam state with the tip/tilt and pupil loops closed [m] (Z1 before the delay line).
    open_loop_rms : ndarray, shape (n_arm, n_state)
        Rms of the open-loop beam state (atmosphere + structure) [m].
    structure_rms : ndarray, shape (n_arm, n_state)
        Rms of the structure-induced beam state [m] (0 for arms without a plant).
    image_open : ndarray, shape (n_arm, 2, n_time)
        Image position at the Coude focus, loops open [m].
    piston_open : ndarray, shape (n_arm, n_time)
        Arm piston Z1, loops open [m].
    loops : dict
        :func:`imod.integrated.model.simulate_arm_loops` result.
    labels : list of str
        Beam-state labels (n_state).
    vibration : list of dict or None
        Per arm the :func:`vibration_beam_state` result (None: no vibration lines on that arm).
    vibration_ids : list of str or None
        Per arm the table telescope of its lines.
    sensed_opl : ndarray, shape (n_arm, n_time), or None
        With accelerometers (``sensed_mirrors``): OPD of the instrumented mirrors' normal motion, vibration and
        structure [m] (:func:`sensed_structure_opl`), the feed-forward's input.
    sensed_weights : list of ndarray or None
        Per arm S[Z1, <mirror>_tz] of the instrumented mirrors [m/m].
    """

    beam_state: np.ndarray
    open_loop_rms: np.ndarray
    structure_rms: np.ndarray
    image_open: np.ndarray
    piston_open: np.ndarray
    loops: dict
    labels: list[str]
    vibration: list | None = None
    vibration_ids: list | None = None
    sensed_opl: np.ndarray | None = None
    sensed_weights: list | None = None

    @property
    def piston(self) -> np.ndarray:
        """Closed-loop arm piston Z1 [m], shape (n_arm, n_time): the fringe tracker's input."""
        return self.beam_state[:, self.labels.index("Z1")]


def _image_rows(labels: list[str]) -> list[int]:
    return [labels.index(f"dX_{TIPTILT_OUTPUT}"), labels.index(f"dY_{TIPTILT_OUTPUT}")]


def _vibration_and_sensing(arms, z, inputs, n_pre, *, rate, vibration, sensed_mirrors, threads, early=None):
    """Vibration lines into z (in place) and the accelerometers' sensed OPD per arm (simulate_arms); ``early``:
    per arm the future of its line displacements started before the structure (:func:`_start_lines`)."""
    n_arm, _, n_t = z.shape
    vib_out = [None] * n_arm
    if vibration is not None:
        todo = [i for i, v in enumerate(vibration) if v is not None and v.lines]
        if len(vibration) != n_arm:
            raise ValueError(f"vibration has {len(vibration)} entries; expected one per arm ({n_arm})")

        def one(i):
            x = early[i].result() if early is not None and i in early else None
            vib_out[i] = vibration_beam_state(arms[i], vibration[i], n_time=n_t, sample_rate_hz=rate, out=z[i],
                                              reference=not FAST_PATH, displacement=x)

        workers = VIBRATION_THREADS if threads is None else max(1, int(threads))
        if FAST_PATH and workers > 1 and len(todo) > 1:
            # arms are independent (own generator, own rows of z); numpy releases the GIL in the draws, filters,
            # transcendentals and GEMMs
            from concurrent.futures import ThreadPoolExecutor

            with ThreadPoolExecutor(min(workers, len(todo))) as pool:
                list(pool.map(one, todo))
        else:
            for i in todo:
                one(i)
    if not sensed_mirrors:
        return vib_out, None, None
    sensed = np.zeros((n_arm, n_t))
    weights = []
    iz1 = arms[0].state_labels.index("Z1")
    for i, arm in enumerate(arms):
        cols = _tz_columns(arm, sensed_mirrors) if arm.lom is not None else []
        weights.append(arm.lom[iz1, cols] if cols else np.zeros(0))
        if vib_out[i] is not None:
            v = vibration[i]
            for k, m in enumerate(sensed_mirrors):
                if m in v.mirrors:
                    sensed[i] += weights[i][k] * vib_out[i]["displacement"][list(v.mirrors).index(m)]
        if arm.plant is not None:
            sensed[i] += sensed_structure_opl(arm, inputs[i], sensed_mirrors, preroll=n_pre, threads=threads)
    return vib_out, sensed, weights


def _map_arms(fn, n_arm: int, threads) -> list:
    """[fn(i) for i in range(n_arm)], over a pool of ``threads`` workers when that is 2 or more (``fn`` touches
    arm i's rows only; numpy releases the GIL in its array work)."""
    workers = 1 if threads is None else max(1, int(threads))
    if workers < 2 or n_arm < 2:
        return [fn(i) for i in range(n_arm)]
    from concurrent.futures import ThreadPoolExecutor

    with ThreadPoolExecutor(min(workers, n_arm)) as pool:
        return list(pool.map(fn, range(n_arm)))


def _arms_rms(z: np.ndarray, threads) -> np.ndarray:
    """:func:`imod.integrated.model.rms_about_mean` of each arm's rows (n_arm, n_state, n_t) -> (n_arm, n_state),
    arm by arm (the same operations on any number of threads)."""
    return np.stack(_map_arms(lambda i: rms_about_mean(z[i]), z.shape[0], threads))


def _add_rows_rms(z: np.ndarray, terms: list) -> np.ndarray:
    """Fast path of ``z[r] += series`` for the (r, series) ``terms`` (:func:`imod.integrated.model.atmosphere_terms`)
    and then :func:`imod.integrated.model.rms_about_mean` of every row of z (n_state, n_t), row by row: each row's
    moments are taken right after its terms were added, while it is in the cache (one pass over z instead of
    three), with rms_about_mean's formula."""
    n_state, n_t = z.shape
    by_row: dict = {}
    for r, series in terms:
        by_row.setdefault(r, []).append(series)
    ones = np.ones(n_t)
    s1, s2 = np.empty(n_state), np.empty(n_state)
    for r in range(n_state):
        zr = z[r]
        for series in by_row.get(r, ()):
            zr += series
        s1[r] = zr @ ones
        s2[r] = zr @ zr
    return rms_from_moments(s1, s2, n_t)


def _start_lines(vibration, n_t: int, rate, threads):
    """With 2 or more threads on the fast path: a pool of ``threads - 1`` workers synthesising the arms' line
    displacements while the structure is simulated (independent work; the result is the same), and the futures
    per arm; else (None, None)."""
    workers = VIBRATION_THREADS if threads is None else max(1, int(threads))
    if not FAST_PATH or workers < 2 or vibration is None or rate is None:
        return None, None
    from concurrent.futures import ThreadPoolExecutor

    pool = ThreadPoolExecutor(workers - 1)
    futures = {i: pool.submit(arm_line_displacements, v, n_time=n_t, sample_rate_hz=rate)
               for i, v in enumerate(vibration) if v is not None and v.lines}
    return pool, futures


def simulate_arms(arms: list[ArmModel], disturbances: xr.Dataset, *, seed: int, vibration: list | None = None,
                  sensed_mirrors: Sequence[str] | None = None, sample_rate_hz: float | None = None,
                  threads: int | None = None) -> ArmsRun:
    """Open-loop beam states (structure through the LOM, vibration lines, atmosphere) and the arms' loops closed
    on them.

    Parameters
    ----------
    arms : list of ArmModel
        From :func:`build_arm_models` (wiring checked before: :func:`imod.integrated.wiring.block_model`).
    disturbances : xarray.Dataset
        ``disturbances.nc``: ``piston_opd`` (arm, time) [m], ``tilt`` (arm, axis, time) [rad], optional
        ``zernike_opd`` (arm, noll, time) [m], and the structure inputs (:func:`structure_inputs`).
    seed : int
        ``control.seed``; the loops' sensor noise draws from ``seed + 1``.
    vibration : list of ArmVibration or None, optional
        Per arm its vibration lines (None: none), applied as mirror-normal motions through the LOM.
    sensed_mirrors : sequence of str, optional
        Mirrors with accelerometers (feed-forward): their normal motion's OPD is returned in ``sensed_opl``.
    sample_rate_hz : float, optional
        Simulation rate [Hz] (required with ``vibration``).
    threads : int, optional
        Worker threads of the structure simulator's outputs and of the vibration lines over arms (None: the module
        defaults :data:`VIBRATION_THREADS`, :data:`imod.structure.simulate.OUTPUT_THREADS`); the result does not
        depend on it.

    Returns
    -------
    ArmsRun
    """
    n_t = disturbances.sizes["time"]
    piston = disturbances["piston_opd"].values
    tilt = disturbances["tilt"].values
    zern = disturbances["zernike_opd"].values if "zernike_opd" in disturbances else None
    noll = [int(j) for j in disturbances["noll"].values] if zern is not None else None
    n_pre = disturbances.sizes.get("preroll", 0) if "structure_wind_force_preroll" in disturbances else 0
    inputs = structure_inputs(arms, disturbances, n_pre)
    labels = arms[0].state_labels
    progress = Progress("integrated arms", steps=["structure", "vibration and accelerometers", "atmosphere", "loops"])
    progress.begin("structure", f"{sum(a.plant is not None for a in arms)} arms with a plant, {n_pre} preroll + "
                                f"{n_t} samples, {len(labels)} beam-state rows")
    if (vibration is not None or sensed_mirrors) and sample_rate_hz is None:
        raise ValueError("simulate_arms: sample_rate_hz is required with vibration lines or accelerometers")
    if vibration is not None and len(vibration) != len(arms):
        raise ValueError(f"vibration has {len(vibration)} entries; expected one per arm ({len(arms)})")
    pool, early = _start_lines(vibration, n_t, sample_rate_hz, threads)
    try:
        has_struct = np.array([arm.plant is not None for arm in arms])
        shape = (len(arms), len(labels), n_t)
        if FAST_PATH:       # the moments from the simulator's panels while they are in the cache
            z, s1, s2 = structure_beam_state(arms, inputs, shape, preroll=n_pre, threads=threads, moments=True)
            z_struct_rms = rms_from_moments(s1, s2, n_t)
        else:
            z = structure_beam_state(arms, inputs, shape, preroll=n_pre, threads=threads)
            z_struct_rms = _arms_rms(z, threads)
        z_struct_rms = np.where(has_struct[:, None], z_struct_rms, 0.0)
        progress.begin("vibration and accelerometers")
        vib, sensed, weights = _vibration_and_sensing(arms, z, inputs, n_pre, rate=sample_rate_hz,
                                                      vibration=vibration, sensed_mirrors=sensed_mirrors,
                                                      threads=threads, early=early)
    finally:
        if pool is not None:
            pool.shutdown(wait=True, cancel_futures=True)
    centroid = disturbances["centroid_tilt"].values if "centroid_tilt" in disturbances else None
    progress.begin("atmosphere")
    atm = dict(zernike_noll=noll)
    if FAST_PATH:
        z_open_rms = np.stack(_map_arms(lambda i: _add_rows_rms(z[i], atmosphere_terms(
            arms[i], piston_m=piston[i], tilt_rad=tilt[i], zernike_m=None if zern is None else zern[i],
            centroid_tilt_rad=None if centroid is None else centroid[i], **atm)), len(arms), threads))
    else:
        _map_arms(lambda i: atmosphere_beam_state(arms[i], piston_m=piston[i], tilt_rad=tilt[i],
                                                  zernike_m=None if zern is None else zern[i], out=z[i],
                                                  centroid_tilt_rad=None if centroid is None else centroid[i],
                                                  **atm), len(arms), threads)
        z_open_rms = _arms_rms(z, threads)
    iz1 = labels.index("Z1")
    rows = _image_rows(labels)
    image_open = z[:, rows].copy()
    piston_open = z[:, iz1].copy()
    progress.begin("loops", "tip/tilt and lateral pupil, closed on the open-loop beam states")
    loops = simulate_arm_loops(arms, z, np.random.default_rng(seed + 1))
    progress.finish()
    ids = None if vibration is None else [None if v is None else v.telescope_id for v in vibration]
    return ArmsRun(beam_state=z, open_loop_rms=z_open_rms, structure_rms=z_struct_rms, image_open=image_open,
                   piston_open=piston_open, loops=loops, labels=labels, vibration=vib, vibration_ids=ids,
                   sensed_opl=sensed, sensed_weights=weights)


# ---------------------------------------------------------------------------------------------------------------
# closed_loop.nc


def single_arm_piston_dataset(piston_m: np.ndarray, *, sample_rate_hz: float,
                              start_time_s: float = 0.0) -> xr.Dataset:
    """Arm-level piston variables of a single-arm integrated case, in place of the fringe-tracking dataset.

    Parameters
    ----------
    piston_m : array_like, shape (1, n_time)
        Total piston Z1 of the arm at the simulation rate [m] (atmosphere + structure + loop cross-coupling).
    sample_rate_hz : float
        Simulation rate [Hz].
    start_time_s : float
        Time of the first sample [s].

    Returns
    -------
    xarray.Dataset
        Coordinates ``time`` (n_time) [s] and ``arm`` (1), as :func:`imod.control.loop.simulate_fringe_tracking`;
        variables (arm, time) [m]: ``piston_opd`` (the input), ``delay_line_opd`` (zeros: no fringe tracking),
        ``path_opd`` = ``piston_opd``. No ``baseline`` dimension. Attributes ``simulation_rate_hz``,
        ``fringe_tracking`` = 0, ``fringe_tracking_note`` (why: :data:`SINGLE_ARM_NOTE`).
    """
    p = np.asarray(piston_m, float)
    if p.ndim != 2 or p.shape[0] != 1:
        raise ValueError(f"piston_m: expected shape (1, n_time) for a single arm, got {p.shape}")
    fs = float(sample_rate_hz)
    t = float(start_time_s) + np.arange(p.shape[1]) / fs
    coords = {"time": var(t, "time", "s", "time"),
              "arm": var(np.arange(1), "arm", "1", "interferometer arm index (0-based)")}
    data = {"piston_opd": var(p, ("arm", "time"), "m", "piston OPD p_i of each arm (input)"),
            "delay_line_opd": var(np.zeros_like(p), ("arm", "time"), "m",
                                  "delay-line OPD correction d_i (none: single arm, no fringe tracking)"),
            "path_opd": var(p.copy(), ("arm", "time"), "m", "total optical-path excess L_i = p_i + d_i")}
    return xr.Dataset(data_vars=data, coords=coords,
                      attrs={"simulation_rate_hz": fs, "fringe_tracking": 0, "fringe_tracking_note": SINGLE_ARM_NOTE})


def _beam_variables(ds: xr.Dataset, run: ArmsRun) -> xr.Dataset:
    """The per-arm beam-state, image, mirror-rotation and piston variables (in place, with their coordinates)."""
    labels = run.labels
    z_cl = run.beam_state
    rows = _image_rows(labels)
    n_t = z_cl.shape[-1]
    loops = run.loops
    ds = ds.assign_coords(beam_state=("beam_state", np.array(labels, dtype=object)),
                          axis2=("axis2", np.array(["x", "y"], dtype=object)))
    ds["beam_state"].attrs.update(units="1", long_name="beam-state label (LOM rows)")
    ds["axis2"].attrs.update(units="1", long_name="focal-plane / pupil axis")
    new = {}                                    # added in one merge (each ds[k] = v is a merge of its own)
    new["beam_state_closed_loop"] = var(z_cl, ("arm", "beam_state", "time"), "m",
                                        "beam state z_i(t) with tip/tilt and pupil loops closed (Z1 before the DL)")
    new["beam_state_open_loop_rms"] = var(run.open_loop_rms, ("arm", "beam_state"), "m",
                                          "rms of the open-loop beam state (atmosphere + structure)")
    new["beam_state_structure_rms"] = var(run.structure_rms, ("arm", "beam_state"), "m",
                                          "rms of the structure-induced beam state (wind + seismic through the LOM)")
    new["image_open_loop"] = var(run.image_open, ("arm", "axis2", "time"), "m",
                                 "image position at the Coude focus, tip/tilt loop open")
    new["image_closed_loop"] = var(z_cl[:, rows], ("arm", "axis2", "time"), "m",
                                   "image position at the Coude focus, tip/tilt loop closed")
    rot = np.stack([np.zeros((2, n_t)) if r is None else r for r in loops["tiptilt_rotation"]])
    new["tiptilt_rotation"] = var(rot, ("arm", "axis2", "time"), "rad",
                                  "rotation (rx, ry) of the tip/tilt mirror (M2 on a UT, M6 on an AT)")
    if any(r is not None for r in loops["lateral_rotation"]):
        lrot = np.stack([np.zeros((2, n_t)) if r is None else r for r in loops["lateral_rotation"]])
        new["lateral_pupil_rotation"] = var(lrot, ("arm", "axis2", "time"), "rad",
                                            "rotation (rx, ry) of M10, the lateral-pupil actuator (0 where ideal)")
    new["piston_open_loop"] = var(run.piston_open, ("arm", "time"), "m", "arm piston Z1, all loops open")
    ds = ds.assign(new)
    if run.vibration is not None and any(v is not None for v in run.vibration):
        ds = _vibration_variables(ds, run)
    return ds


def _vibration_variables(ds: xr.Dataset, run: ArmsRun) -> xr.Dataset:
    """``vibration_*`` variables: per arm and mirror the model's and the table's OPD rms, the vibration piston and
    the rms of the vibration beam state."""
    mirrors = sorted({m for v in run.vibration if v is not None for m in _mirrors_of(v)},
                     key=lambda m: int(m[1:]))
    n_arm, n_state, n_t = run.beam_state.shape
    model = np.zeros((n_arm, len(mirrors)))
    table = np.zeros((n_arm, len(mirrors)))
    piston = np.zeros((n_arm, n_t))
    beam = np.zeros((n_arm, n_state))
    for i, v in enumerate(run.vibration):
        if v is None:
            continue
        for k, m in enumerate(_mirrors_of(v)):
            model[i, mirrors.index(m)] = v["opd_rms"][k]
            table[i, mirrors.index(m)] = v["table_opl_rms"][k]
        piston[i], beam[i] = v["piston"], v["beam_rms"]
    ds = ds.assign_coords(vibration_mirror=("vibration_mirror", np.array(mirrors, dtype=object)))
    ds["vibration_mirror"].attrs.update(units="1", long_name="mirror carrying vibration lines")
    ds = ds.assign({
        "vibration_opd_rms": var(model, ("arm", "vibration_mirror"), "m",
                                 "rms OPD (Z1) of each mirror's vibration lines through the LOM (model)"),
        "vibration_opd_rms_table": var(table, ("arm", "vibration_mirror"), "m",
                                       "quadrature sum of the table's line OPL rms per mirror (input)"),
        "vibration_piston": var(piston, ("arm", "time"), "m", "arm piston Z1 of the vibration lines (all mirrors)"),
        "beam_state_vibration_rms": var(beam, ("arm", "beam_state"), "m",
                                        "rms of the vibration-induced beam state (mirror lines through the LOM)")})
    for i, tid in enumerate(run.vibration_ids or []):
        if tid is not None:
            ds.attrs[f"arm{i}_vibration_telescope"] = tid
    return ds


def _mirrors_of(v: dict) -> list[str]:
    return list(v["mirrors"])


def _arm_attrs(arm: ArmModel, pre: str) -> dict:
    """``closed_loop.nc`` attributes ``arm<i>_*`` of one arm (telescope, which loops, their parameters)."""
    attrs = {pre + "telescope": arm.telescope, pre + "structure": int(arm.plant is not None),
             pre + "tiptilt": int(arm.tiptilt is not None)}
    if arm.tiptilt is not None:
        info = arm.tiptilt_info
        attrs[pre + "tiptilt_mirror"] = info["mirror"]
        attrs[pre + "tiptilt_photons_per_sample"] = info["photons_per_sample"]
        attrs[pre + "tiptilt_noise_rad"] = info["noise_rad"]
        attrs[pre + "tiptilt_scale_m_per_rad"] = info["focal_length_m"]   # sensed m per rad on sky
        attrs[pre + "tiptilt_sensor_rate_hz"] = arm.tiptilt.sensor_rate_hz
        attrs[pre + "tiptilt_gain"] = arm.tiptilt.gain
        attrs[pre + "tiptilt_spec"] = json.dumps(dataclasses.asdict(arm.tiptilt), sort_keys=True)
        attrs[pre + "tiptilt_sensed"] = "image at the Coude focus" if arm.tilt_to_image is not None \
            else "wavefront tilt Z2/Z3"
        attrs[pre + "tiptilt_sensor"] = arm.tiptilt_sensor if arm.tilt_to_image is not None else "zernike"
    attrs[pre + "lateral_pupil"] = int(arm.lateral is not None)
    if arm.lateral is not None:
        attrs[pre + "lateral_pupil_actuator"] = (f"{LATERAL_MIRROR} rx, ry through the LOM"
                                                 if arm.lateral_columns is not None
                                                 else "ideal pupil shift (no M10 in the train's LOM)")
    return attrs


def integrated_dataset(ds: xr.Dataset, arms: list[ArmModel], run: ArmsRun, model: Model, *,
                       sample_rate_hz: float) -> xr.Dataset:
    """``closed_loop.nc`` of the integrated model: the piston dataset plus the arms' beam states and loops.

    Parameters
    ----------
    ds : xarray.Dataset
        Piston part: the fringe-tracking dataset (:func:`imod.control.loop.simulate_fringe_tracking`) or, with one
        arm, :func:`single_arm_piston_dataset`.
    arms : list of ArmModel
    run : ArmsRun
        :func:`simulate_arms` result.
    model : imod.integrated.ports.Model
        The checked block model (stored as JSON in attr ``block_model``).
    sample_rate_hz : float
        Simulation rate [Hz].

    Returns
    -------
    xarray.Dataset
        ``ds`` plus coordinates ``beam_state``, ``axis2``; ``beam_state_closed_loop`` (arm, beam_state, time) [m],
        ``beam_state_open_loop_rms``, ``beam_state_structure_rms`` (arm, beam_state) [m], ``image_open_loop``,
        ``image_closed_loop`` (arm, axis2, time) [m], ``tiptilt_rotation`` and (pupil loop through M10)
        ``lateral_pupil_rotation`` (arm, axis2, time) [rad], ``piston_open_loop`` (arm, time) [m]; attrs
        ``model`` = "integrated", ``simulation_rate_hz``, per arm ``arm<i>_*`` and ``block_model``.
    """
    ds.attrs["model"] = "integrated"
    ds = _beam_variables(ds, run)
    ds.attrs["simulation_rate_hz"] = sample_rate_hz
    for i, arm in enumerate(arms):
        ds.attrs.update(_arm_attrs(arm, f"arm{i}_"))
    ds.attrs["block_model"] = json.dumps(model.to_dict(), sort_keys=True)
    return ds
