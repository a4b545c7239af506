"""The assembled integrated model (paper Sect. 3.2, Figures 3-5): per-arm structure + linear optics +
fast tip/tilt + lateral pupil loops, delay lines and fringe tracking across arms.

Per arm i (paper Figure 5), at the base rate f_b (structure, optics, actuators; 4 kHz by default):

    u_i(t)   = [4 wind load-case forces, 3 ground accelerations]           (7 structure inputs)
    m_i(t)   = G_i(u_i)                48 mirror rigid-body motions M1..M8 in the structure frame (SMI plant)
    p_i(t)   = T_i m_i                 the same motions in the LOM's mirror-local frames (imod.integrated.frames)
    z_i(t)   = S_i (p_i + p_act,i) + a_i(t)                               beam state (LOM rows: dv, dw, dR,
               Z1..Z37 [m OPD, Noll rms], image dX, dY at each train output [m])
    a_i(t)   = atmosphere: piston -> Z1, tilt -> Z2, Z3 and the focal-plane image motion, higher-order
               Zernikes Z4..Z37 from the moving phase screen (imod.atmosphere.phasescreen)

The structure is driven only by the exogenous wind and ground motion: the tip/tilt and pupil actuators are
kinematic (mirror rotation commanded, no reaction force into the telescope model, a stated assumption of the
paper's architecture too), so the structure and the LOM are evaluated for the whole run at once (batched over
arms of the same telescope type), and the loops then close on the LOM outputs:

- fast tip/tilt (UT: M2, AT: M6): senses (dX, dY) at the transmitted Coudé focus at f_tt, integrator, actuator
  dynamics, acts through the LOM columns of the actuated mirror's rx, ry (so its cross-coupling into OPD,
  Zernikes and pupil position is kept); none on a siderostat;
- lateral pupil: senses (dv, dw) in the laboratory, integrator (zero gain by default, as at the VLTI), acting
  through the LOM columns of M10's rx, ry where the train's LOM has them (UT: M10 near the Coude focus shifts the
  pupil and leaves the image), otherwise an ideal pupil-shift actuator (AT, siderostat trains: stated);
- fringe tracking: the arms' total piston z_Z1 goes to :func:`imod.control.loop.simulate_fringe_tracking`
  (FINITO-like sensor on the star baselines around the reference arm, OPD controller, delay lines).

Loops at their own rates with explicit rate transitions (boxcar average into the sensor, ZOH out of the
controller); the port wiring of the whole model is declared in :func:`block_model` and checked before
anything runs.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from imod.integrated.loops import LoopSpec, simulate_loop


@dataclass
class ArmModel:
    """Everything the integrated model needs about one arm.

    Parameters
    ----------
    telescope : str
        Telescope type name (config key under ``telescopes``).
    station : str
    aperture_diameter_m : float
    state_labels : list of str
        Beam-state labels (LOM rows) shared by all arms of the model.
    lom : ndarray, shape (n_state, n_pert) or None
        LOM sensitivity (None: no optics model needed — no structure and no actuator).
    perturbation_labels : list of str
        LOM columns.
    plant : dict or None
        Discrete structure plant at the base rate: ``Ad, Bd, C, D`` and ``inputs``/``outputs`` labels.
    to_lom : ndarray, shape (n_pert, n_mirror_out) or None
        Mirror motion (structure frame, plant outputs ``mirror_outputs``) -> LOM perturbations.
    mirror_outputs : list of str
        Plant output labels multiplied by ``to_lom``.
    tiptilt : LoopSpec or None
        Fast tip/tilt loop (None: no tip/tilt control).
    tiptilt_columns : (int, int)
        LOM columns of the actuated mirror's rx, ry.
    image_rows : (int, int)
        Beam-state rows of the sensed image position (dX, dY at the Coudé focus).
    lateral : LoopSpec or None
        Lateral pupil loop.
    lateral_columns : (int, int) or None
        LOM columns of M10's rx, ry (the pupil actuator); None: ideal pupil-shift actuator.
    tilt_to_image : ndarray, shape (2, 2)
        d(dX, dY) / d(on-sky tilt x, y) [m/rad] (effective focal length and axes from the LOM).
    tiptilt_info : dict
        Tip/tilt sensor figures recorded in ``closed_loop.nc``: photons per sample, noise [rad on sky], sensed
        metres per radian on sky, actuated mirror.
    tiptilt_sensor : str
        What the image rows (the tip/tilt sensor's quantity) carry of the atmosphere: ``"centroid"`` (the
        G-tilt, mean wavefront slope over the pupil, as a quad cell or imager measures it) or ``"zernike"``
        (the Z-tilt a2, a3). Centroid needs the disturbances' ``centroid_tilt``, else the Z-tilt is used.
    """

    telescope: str
    station: str
    aperture_diameter_m: float
    state_labels: list[str]
    lom: np.ndarray | None = None
    perturbation_labels: list[str] = field(default_factory=list)
    plant: dict | None = None
    to_lom: np.ndarray | None = None
    mirror_outputs: list[str] = field(default_factory=list)
    tiptilt: LoopSpec | None = None
    tiptilt_columns: tuple[int, int] | None = None
    image_rows: tuple[int, int] | None = None
    lateral: LoopSpec | None = None
    lateral_columns: tuple[int, int] | None = None
    tilt_to_image: np.ndarray | None = None
    tiptilt_info: dict = field(default_factory=dict)
    tiptilt_sensor: str = "centroid"


def state_labels(n_zernike: int = 37, outputs: tuple[str, ...] = ("nasmyth_focus", "coude_focus")) -> list[str]:
    """Default beam-state labels (the LOM's).

    Parameters
    ----------
    n_zernike : int
        Noll Zernike terms Z1..Z<n_zernike>.
    outputs : tuple of str
        Train outputs with an image position (dX, dY) each.

    Returns
    -------
    list of str
        ``dv, dw, dR, Z1..Zn, dX_<o>, dY_<o>`` per output.
    """
    out = ["dv", "dw", "dR"] + [f"Z{j}" for j in range(1, n_zernike + 1)]
    for o in outputs:
        out += [f"dX_{o}", f"dY_{o}"]
    return out


def tilt_to_image_matrix(lom: np.ndarray, state_labels_: list[str], perturbation_labels: list[str],
                         aperture_diameter_m: float, image: str = "coude_focus", mirror: str = "M1") -> np.ndarray:
    """(2, 2) image motion per on-sky wavefront tilt [m/rad], from the LOM's own upstream mirror columns.

    A rotation of M1 changes Z2/Z3 in the exit pupil and the image position together; the ratio is the
    optical relation between wavefront tilt and image motion of the train (axes and signs included). An on-sky
    tilt theta gives Noll coefficients a2, a3 = theta D / 4 [m], hence d(dX, dY) = Q (D / 4) theta with
    Q = S[image, M1 r] S[Z2:3, M1 r]^-1.
    """
    si = [state_labels_.index(f"dX_{image}"), state_labels_.index(f"dY_{image}")]
    sz = [state_labels_.index("Z2"), state_labels_.index("Z3")]
    cols = [perturbation_labels.index(f"{mirror}_rx"), perturbation_labels.index(f"{mirror}_ry")]
    q = lom[np.ix_(si, cols)] @ np.linalg.inv(lom[np.ix_(sz, cols)])
    return q * aperture_diameter_m / 4.0


def atmosphere_beam_state(arm: ArmModel, *, piston_m: np.ndarray, tilt_rad: np.ndarray,
                          zernike_m: np.ndarray | None, zernike_noll: list[int] | None,
                          out: np.ndarray | None = None, centroid_tilt_rad: np.ndarray | None = None) -> np.ndarray:
    """Atmospheric part a_i(t) of the beam state, shape (n_state, n_t); added into ``out`` when given.

    Z1 = piston, (Z2, Z3) = Z-tilt x D / 4, Z4.. = ``zernike_m``; the image rows (dX, dY) get the image motion
    of the tilt the sensor sees: ``tilt_to_image @ centroid_tilt_rad`` (G-tilt: the image centroid) when
    ``arm.tiptilt_sensor`` is ``"centroid"`` and the G-tilt is given, else of the Z-tilt ``tilt_rad``. The
    M2 actuator moves Z2/Z3 and the image alike (a pure tilt has G = Z), so a loop nulling the centroid leaves
    the Z-tilt residual -(G - Z) of coma and the higher odd modes (Tyler 1994, JOSA A 11, 358).

    Parameters
    ----------
    arm : ArmModel
    piston_m : ndarray, shape (n_t,)
        Atmospheric piston OPD [m].
    tilt_rad : ndarray, shape (2, n_t)
        Z-tilt on sky (East, North) [rad].
    zernike_m : ndarray, shape (n_modes, n_t) or None
        Higher-order Noll coefficients [m], rows ``zernike_noll``.
    zernike_noll : list of int or None
    out : ndarray, shape (n_state, n_t), optional
    centroid_tilt_rad : ndarray, shape (2, n_t), optional
        G-tilt on sky (East, North) [rad] (``disturbances.nc`` ``centroid_tilt``).

    Returns
    -------
    ndarray, shape (n_state, n_t)
    """
    n_t = piston_m.shape[-1]
    a = np.zeros((len(arm.state_labels), n_t)) if out is None else out
    for r, series in atmosphere_terms(arm, piston_m=piston_m, tilt_rad=tilt_rad, zernike_m=zernike_m,
                                      zernike_noll=zernike_noll, centroid_tilt_rad=centroid_tilt_rad):
        a[r] += series
    return a


def atmosphere_terms(arm: ArmModel, *, piston_m: np.ndarray, tilt_rad: np.ndarray,
                     zernike_m: np.ndarray | None, zernike_noll: list[int] | None,
                     centroid_tilt_rad: np.ndarray | None = None) -> list[tuple[int, np.ndarray]]:
    """The atmospheric beam state of :func:`atmosphere_beam_state` as (row, series) terms, in the order they are
    added: ``a[row] += series`` for each (a row may appear more than once). Arguments as there."""
    lab = arm.state_labels
    row = {s: k for k, s in enumerate(lab)}
    terms = [(row["Z1"], piston_m), (row["Z2"], tilt_rad[0] * (arm.aperture_diameter_m / 4.0)),
             (row["Z3"], tilt_rad[1] * (arm.aperture_diameter_m / 4.0))]
    if arm.tilt_to_image is not None:
        sensed = centroid_tilt_rad if (arm.tiptilt_sensor == "centroid" and centroid_tilt_rad is not None) \
            else tilt_rad
        img = arm.tilt_to_image @ sensed
        for name in [s for s in lab if s.startswith("dX_")]:
            o = name[3:]
            if o == "coude_focus" or arm.image_rows is None:
                terms += [(row[f"dX_{o}"], img[0]), (row[f"dY_{o}"], img[1])]
    if zernike_m is not None:
        for k, j in enumerate(zernike_noll):
            r = row.get(f"Z{j}")
            if r is not None:
                terms.append((r, zernike_m[k]))
    return terms


def rms_about_mean(z: np.ndarray) -> np.ndarray:
    """Standard deviation over the last axis from the sum and the sum of squares (BLAS matrix-vector product and
    ``np.vecdot``: one fast pass each; z is metre-scale, no cancellation issue at float64). Shape ``z.shape[:-1]``."""
    n = z.shape[-1]
    return rms_from_moments(z @ np.ones(n), np.vecdot(z, z), n)


def rms_from_moments(s1: np.ndarray, s2: np.ndarray, n: int) -> np.ndarray:
    """Standard deviation of n samples from their sum ``s1`` and sum of squares ``s2`` (same shape): the formula of
    :func:`rms_about_mean`, for moments accumulated elsewhere (the structure simulator's panels, row passes)."""
    return np.sqrt(np.maximum(s2 / n - (s1 / n) ** 2, 0.0))


#: ModalSimulator per folded system (SHA-1 of Ad, Bd, S T C, S T D), the 8 most recent: a process running several
#: cases (a campaign chain, a benchmark) factorises each plant once
_SIMULATORS: dict = {}


def folded_structure_system(arm: ArmModel) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """The arm's discrete structure plant with the optics folded into its output equation.

    z = (S T C) x + (S T D) u: S the LOM (n_state, n_pert), T the frame transform ``to_lom`` (n_pert, n_mirror_out),
    C, D the plant's rows ``mirror_outputs`` (one GEMM of n_state rows per sample instead of n_mirror_out rows and a
    second GEMM).

    Parameters
    ----------
    arm : ArmModel
        An arm with a structure plant (``arm.plant`` not None).

    Returns
    -------
    Ad : ndarray, shape (n, n)
    Bd : ndarray, shape (n, n_in)
        Discrete plant (inputs in the plant's units: N, m s-2).
    C : ndarray, shape (n_state, n)
    D : ndarray, shape (n_state, n_in)
        Beam-state rows [m per state unit, m per input unit]; all C-contiguous float64.
    """
    plant = arm.plant
    if plant is None:
        raise ValueError(f"arm with telescope {arm.telescope!r} has no structure plant")
    rows = [list(plant["outputs"]).index(o) for o in arm.mirror_outputs]
    st = arm.lom @ arm.to_lom
    return tuple(np.ascontiguousarray(a, dtype=float) for a in (
        plant["Ad"], plant["Bd"], st @ np.asarray(plant["C"])[rows], st @ np.asarray(plant["D"])[rows]))


def structure_beam_state(arms: list[ArmModel], inputs, shape: tuple[int, int, int], *,
                         preroll: int = 0, threads: int | None = None, moments: bool = False):
    """S_i T_i G_i(u_i) of every arm, shape ``(n_arm, n_state, n_t)`` (zero for arms without a structure plant).

    Arms with equal folded systems (plant, LOM and frame transform; the same objects or equal values) are
    simulated as one batch; when that batch is the whole array the simulator's output array is returned as is (no
    copy; C-contiguous, each beam-state row's time series contiguous).
    ``inputs[i]`` (n_in, preroll + n_t): the first ``preroll`` samples precede t = 0; their states are propagated,
    their outputs not computed. ``inputs`` is a list (None for arms without a plant) or one (n_arm, n_in,
    preroll + n_t) array. ``threads``: of the simulator's outputs (:meth:`imod.structure.simulate.ModalSimulator.
    simulate`; the result does not depend on it). ``moments``: also return the sum and the sum of squares of each
    row over time, (n_arm, n_state) each (zero for arms without a plant), taken by the simulator while each panel
    is in the cache: ``(z, s1, s2)``.
    """
    import hashlib

    from imod.structure.simulate import ModalSimulator

    # arms whose folded systems are equal (the same objects, or telescope types with equal plant, LOM and frame
    # transform) are one batch: one simulator, one set of GEMMs, the whole array's output without a copy
    folded: dict[tuple, tuple] = {}
    groups: dict[bytes, list[int]] = {}
    systems: dict[bytes, tuple] = {}
    for i, arm in enumerate(arms):
        if arm.plant is None:
            continue
        ids = (id(arm.plant), id(arm.lom), id(arm.to_lom))
        if ids not in folded:
            system = folded_structure_system(arm)
            h = hashlib.sha1()
            for a in system:
                h.update(repr(a.shape).encode())
                h.update(a.tobytes())
            folded[ids] = (h.digest(), system)
        key, system = folded[ids]
        groups.setdefault(key, []).append(i)
        systems[key] = system
    out = None
    s1, s2 = np.zeros(shape[:2]), np.zeros(shape[:2])
    for key, idx in groups.items():
        sim = _SIMULATORS.get(key)
        if sim is None:                 # the plant-dependent factorisation, once per folded system and process
            sim = ModalSimulator(*systems[key])
            while len(_SIMULATORS) >= 8:
                _SIMULATORS.pop(next(iter(_SIMULATORS)))
            _SIMULATORS[key] = sim
        if isinstance(inputs, np.ndarray) and idx == list(range(idx[0], idx[-1] + 1)):
            u = inputs[idx[0]:idx[-1] + 1]                        # consecutive arms of one array: no copy
        else:
            u = np.stack([inputs[i] for i in idx])
        y = sim.simulate(u, discard=preroll, layout="state", threads=threads,      # (batch, n_state, n_t)
                         moments=moments)
        if moments:
            y, s1[idx], s2[idx] = y
        if len(groups) == 1 and idx == list(range(len(arms))) and y.shape == tuple(shape):
            return (y, s1, s2) if moments else y
        if out is None:
            out = np.zeros(shape)
        out[idx] = y
    out = np.zeros(shape) if out is None else out
    return (out, s1, s2) if moments else out


def simulate_arm_loops(arms: list[ArmModel], z: np.ndarray, rng: np.random.Generator) -> dict:
    """Close the tip/tilt and lateral-pupil loops of every arm on its open-loop beam state, in place.

    Arms with identical loop parameters are simulated as one set of channels.

    Parameters
    ----------
    z : ndarray, shape (n_arm, n_state, n_t)
        Open-loop beam states; overwritten with the closed-loop ones.

    Returns
    -------
    dict
        ``tiptilt`` / ``lateral``: per arm the :func:`imod.integrated.loops.simulate_loop` result restricted to the
        arm's two channels (None where absent); ``tiptilt_rotation`` / ``lateral_rotation``: per arm (2, n_t)
        rotation of the actuated mirror [rad] (None where absent or, for the pupil, where the actuator is ideal).
    """
    n_arm = len(arms)
    tt_out: list = [None] * n_arm
    lp_out: list = [None] * n_arm
    rot: list = [None] * n_arm
    lrot: list = [None] * n_arm
    # mirror corrections S[:, cols] r of each arm, added to z in one pass at the end (one GEMM with the columns
    # of both loops' mirrors side by side); a later loop senses its rows with the earlier loops' corrections
    products: list = [[] for _ in range(n_arm)]

    def sensed(i, r):
        d = z[i, r]
        for m, rm in products[i]:
            d = d + m[r] @ rm
        return d

    for kind in ("tiptilt", "lateral"):
        groups: dict = {}
        for i, arm in enumerate(arms):
            spec = getattr(arm, kind)
            if spec is not None:
                groups.setdefault(spec, []).append(i)
        for spec, idx in groups.items():
            rows = [list(arms[i].image_rows) if kind == "tiptilt" else
                    [arms[i].state_labels.index("dv"), arms[i].state_labels.index("dw")] for i in idx]
            d = np.concatenate([sensed(i, r) for i, r in zip(idx, rows, strict=True)])
            res = simulate_loop(spec, d, rng)
            for b, (i, r) in enumerate(zip(idx, rows, strict=True)):
                part = {k: v[2 * b:2 * b + 2] for k, v in res.items()}
                arm = arms[i]
                cols = arm.tiptilt_columns if kind == "tiptilt" else arm.lateral_columns
                if cols is not None:
                    # the sensed correction as a rotation of the actuated mirror, seen through the whole LOM
                    k_inv = np.linalg.inv(arm.lom[np.ix_(r, list(cols))])
                    r_mirror = k_inv @ part["correction"]               # mirror rotation [rad]
                    products[i].append((arm.lom[:, list(cols)], r_mirror))
                else:
                    r_mirror = None
                    z[i, r] += part["correction"]                       # ideal pupil-shift actuator
                if kind == "tiptilt":
                    rot[i], tt_out[i] = r_mirror, part
                else:
                    lrot[i], lp_out[i] = r_mirror, part
    for i in range(n_arm):
        if products[i]:
            add_product(z[i], np.hstack([m for m, _ in products[i]]), np.vstack([rm for _, rm in products[i]]))
    return {"tiptilt": tt_out, "lateral": lp_out, "tiptilt_rotation": rot, "lateral_rotation": lrot}


def add_product(z: np.ndarray, M: np.ndarray, r: np.ndarray) -> None:
    """``z += M @ r`` in place, one pass over ``z``: BLAS ``dgemm`` with beta = 1 on the transposed (Fortran-order)
    view when ``z`` is C-contiguous float64 (no (n_state, n_t) temporary), else numpy.

    Parameters
    ----------
    z : ndarray, shape (n_state, n_t)
    M : ndarray, shape (n_state, k)
    r : ndarray, shape (k, n_t)
    """
    from scipy.linalg.blas import dgemm

    if z.dtype == np.float64 and z.flags.c_contiguous and z.ndim == 2:
        out = dgemm(1.0, np.ascontiguousarray(r, float).T, np.ascontiguousarray(M, float).T, beta=1.0, c=z.T,
                    overwrite_c=True)
        if np.shares_memory(out, z):
            return
        z[...] = out.T                                       # BLAS wrapper copied (not expected): still correct
        return
    z += M @ r

