"""Frame transformation: structure-model mirror motions → rigid-body perturbations of the linear optical model.

The integrated model multiplies the LOM sensitivity ``S`` (beam_state × perturbation, :mod:`imod.optics.lom`) by
the mirror motions ``y`` of the structure plant (outputs ``M1_tx`` … ``M8_rz``, :mod:`imod.structure.smi`):

    perturbation_lom = T @ y,        beam_state = S @ T @ y,        T = structure_to_lom(...)  (n_pert, 48)

The two models use different frames; ``T`` is block-sparse, one 6 × 6 block per mirror present in both.

Structure frame (:mod:`imod.structure.telescope`)
    Global, right-handed: x along the altitude axis, y horizontal toward the pointing azimuth, z up; the tube axis
    is (0, cos a, sin a) at altitude a. Mirror output ``(t, θ)`` = weighted least-squares rigid fit of the mirror's
    node translations, ``u_i ≈ t + θ × (p_i − p_c)`` with p_c the weighted node centroid
    (:func:`imod.structure.smi.rigid_fit_matrix`); a one-node mirror (M4–M6 on the fork/azimuth structure) is
    that node's own 6 DOF (p_c = the node); ``ground`` mirrors (M7, M8) have zero motion. t [m] and θ [rad]
    (small rotation vector) are in global structure axes; motion relative to the ground.

Optics frame (:mod:`imod.optics.prescription`, :mod:`imod.optics.raytrace`)
    The tracer lays the whole train out rigidly with the telescope pointing at the zenith: light arrives along
    −z (z = zenith), the M1 vertex normal is +z, M3 (aoi 45°) folds the beam along the Nasmyth direction
    k₃ = ``train.frames[i_M3][2]`` (+x for the UT and AT files). Each element has a local frame
    ``Surface.rotation`` (columns x_l, y_l, z_l in optics-global axes, z_l = vertex normal toward the incoming
    beam) at its vertex ``Surface.origin_m``. A LOM perturbation ``(tx, ty, tz, rx, ry, rz)`` moves the vertex by
    ``rotation @ (tx, ty, tz)`` and rotates the surface about its local axes through the vertex
    (``Surface.perturbed``); to first order the global rotation vector is ``rotation @ (rx, ry, rz)``.

Mapping optics → structure (derived from the two models, nothing hard-coded)
    Two rotations (Wahba/SVD fit of two direction pairs, each orthogonal in both models):

    - tube-mounted elements (up to the last mirror whose structure nodes lie on the tube, M3):
      ``R_tube``: M1 vertex normal → tube axis (structure: M1 → M2 node-centroid direction) and k₃ → altitude
      axis oriented toward the side of the first fork-mounted mirror (M4 on the −x bearing, node 302) — the
      Nasmyth beam runs along the altitude axis;
    - fork/ground-mounted elements (after M3): ``R_fork``: optics zenith (−incoming light direction) → structure
      vertical (pier-base centroid → altitude-axis centre) and k₃ → the same altitude-axis direction. The tracer's
      layout is the physical one at altitude 90°, where the tube and fork frames coincide; at altitude a the tube
      is tilted from the zenith by 90° − a about the altitude axis (checked: ``R_tube = R(up → t) R_fork``).

    For the UT and AT files at a = 50°: optics +x → structure −x; optics +z → t (tube) / +z (fork); optics +y →
    (0, −sin a, cos a) (tube) / −y (fork).

    Optical vertices in the structure frame: tube elements ``p = p_M1 + R_tube (p_opt − p_M1,opt)`` anchored at the
    structure's M1 vertex node (1000, telescope.py); fork elements ``p = p_M3 + R_fork (p_opt − p_M3,opt)``
    anchored at that mapped M3 vertex, so the Nasmyth beam is continuous. Local axes in structure axes:
    ``Q = R_mount @ Surface.rotation``.

Per mirror block (d = p_vertex − p_c, the lever arm from the structure's rotation centre to the optical vertex)::

    t_vertex = t_c + θ × d = t_c − [d]× θ
    [t_l; r_l] = [[Qᵀ, −Qᵀ [d]×], [0, Qᵀ]] @ [t_c; θ]

Mirrors the LOM perturbs but the structure lacks (none for the UT/AT files) get zero rows; structure mirrors the LOM
does not perturb (the AT's M8) are zero columns (ignored). Ground mirrors use their vertex as centre (d = 0).

Geometric disagreements between the two models (structure config values are stated assumptions) are measured and
must stay below ``position_tolerance_m`` (default 0.5 m, assumption: the size of the structure config's
assumed dimensions, e.g. "M3 tower top near the altitude axis"); the optical geometry wins for the vertex
positions, the structure supplies the rotation centres. Known (config/config.yaml vs data/optics):
UT M1→M3 2.0 m vs 2.4 m (the Nasmyth beam runs 0.4 m off the structure's altitude axis), M1→M2 surface nodes
12.35 m vs 12.397 m; AT M1→M2 2.35 m vs 2.58 m, M1→M3 0.6 m vs 0.58 m, M1 radius of curvature 8.0 m vs 5.4 m.

Field rotation (issue 13): the LOM is traced in the tracer's single rigid layout (altitude 90°). At altitude a the
tube-side sub-train (M1–M3) is turned about the Nasmyth beam relative to the fork/Coudé side by the angle of
``Q = R_forkᵀ R_tube`` (90° − a; :func:`altitude_joints`). The integrated model turns the zenith LOM exactly by it
(:func:`imod.optics.rotation.rotate_sensitivity`: image/pupil rows of tube columns by the angle, Zernike rows of
fork columns back by it, m-fold terms by m times it; checked against a direct trace of the turned train), at the
structure model's altitude (``structure.altitude_deg``, the altitude its plant and ``T`` are built at). The azimuth
joint (fork vs ground-mounted Coudé mirrors about the vertical) is not applied: the structure and optics layouts
share one azimuth (the structure's pointing direction), and the case's azimuth is not an input of the model.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from imod.optics.analysis import DOFS
from imod.optics.lom import perturbation_labels as lom_perturbation_labels
from imod.optics.prescription import OpticalTrain
from imod.structure.params import StructureModel
from imod.structure.smi import MIRROR_DOFS, MIRRORS, read_table
from imod.structure.telescope import build_telescope_frame

M1_VERTEX_NODE = 1000
"""Structure node id of the M1 vertex (imod.structure.telescope docstring)."""

TUBE_GROUPS = ("M1", "M1_cell", "M2", "M3", "centerpiece", "serrurier", "top_ring", "top_unit", "tube")
"""Node groups of :func:`build_telescope_frame` that rotate with the altitude axis (the tube)."""

ALTITUDE_BEARING_GROUP = "fork"
"""Node group holding the two altitude bearings (nodes 301, 302 on ±x): they define the altitude axis."""

FAST_TIPTILT_MIRROR = {"UT": "M2", "AT": "M6"}
"""Fast tip/tilt actuator per telescope kind (paper Sect. 3.2.1: integrator on M2 for the UT, on M6 for the AT;
config/config.yaml ``fast_tiptilt``, data/optics/AT.yaml M6 comment)."""


class FrameError(ValueError):
    """The structure and optics models cannot be put into one frame (missing mirror, inconsistent geometry)."""


@dataclass(frozen=True)
class StructureGeometry:
    """What the frame mapping needs from the structure model (all in the structure global frame).

    Parameters
    ----------
    name : str
        Label for messages (e.g. ``"UT structure"``).
    altitude_deg : float
        Altitude angle the structure was built at [deg].
    centres_m : dict of str -> ndarray (3,) or None
        Rotation centre of each mirror's output (weighted node centroid, or the node of a one-node mirror) [m];
        None for a ground mirror.
    mounts : dict of str -> {"tube", "fork", "ground"}
        Where each mirror is attached.
    m1_vertex_m : ndarray (3,)
        Structure M1 vertex (node 1000) [m].
    tube_axis : ndarray (3,)
        Unit vector from the M1 to the M2 node centroid.
    altitude_axis : ndarray (3,)
        Unit vector along the altitude bearings, oriented toward the first fork-mounted mirror after the tube.
    altitude_axis_point_m : ndarray (3,)
        Midpoint of the altitude bearings [m].
    vertical : ndarray (3,)
        Unit vector from the pier-base centroid to ``altitude_axis_point_m`` (the azimuth axis, up).
    m1_radius_of_curvature_m : float
        M1 radius of curvature of the structure model's surface nodes [m] (informational).
    """

    name: str
    altitude_deg: float
    centres_m: dict
    mounts: dict
    m1_vertex_m: np.ndarray
    tube_axis: np.ndarray
    altitude_axis: np.ndarray
    altitude_axis_point_m: np.ndarray
    vertical: np.ndarray
    m1_radius_of_curvature_m: float = float("nan")


def _unit(v: np.ndarray, what: str) -> np.ndarray:
    n = float(np.linalg.norm(v))
    if not n > 1e-12:
        raise FrameError(f"{what}: zero-length direction")
    return np.asarray(v, float) / n


def structure_geometry(model: StructureModel | None, altitude_deg: float, mirrors_table: str | Path, *,
                       name: str = "structure", frame=None, groups: dict | None = None) -> StructureGeometry:
    """Mirror rotation centres, mounts and reference directions of the structure model (the parametric frame, or
    an external FE model given as ``frame`` + ``groups``).

    Parameters
    ----------
    model : StructureModel or None
        The ``structure.model`` section (as for :func:`imod.structure.telescope.build_telescope_frame`); None
        with ``frame``.
    altitude_deg : float
        Altitude the structure is built at [deg] (``structure.altitude_deg``).
    mirrors_table : str or Path
        Mirror table ``mirror,node_id,weight`` (``structure.tables.mirrors``), the one the plant used.
    name : str
        Label for messages.
    frame : imod.structure.external.FEMFrame, optional
        Node geometry of an external FE model (``node_ids``, ``xyz``, ``fixed``, ``m1_radius_of_curvature_m``;
        :func:`imod.structure.external.geometry_source`); None: the parametric frame is built from ``model``.
    groups : dict of str -> list of int, optional
        Node groups of ``frame`` (``fork``: the two altitude bearings; tube groups; ``M1_vertex`` optional,
        default node 1000).

    Returns
    -------
    StructureGeometry
    """
    if frame is None:        # the parametric frame; an external FE model comes as frame + groups
        frame, groups = build_telescope_frame(model, altitude_deg)
    tube_nodes = {n for g in TUBE_GROUPS for n in groups.get(g, [])}
    fork_nodes = set(groups.get(ALTITUDE_BEARING_GROUP, []))
    rows = read_table(mirrors_table, ["mirror", "node_id", "weight"])
    nodes: dict[str, tuple[list[int], list[float]]] = {}
    for r in rows:
        g = nodes.setdefault(r["mirror"], ([], []))
        if r["node_id"].lower() != "ground":
            try:
                nid = int(r["node_id"])
            except ValueError as exc:
                raise FrameError(f"{mirrors_table}: node_id {r['node_id']!r} is not an integer or 'ground'") from exc
            if nid not in frame.node_ids:
                raise FrameError(f"{mirrors_table}: mirror {r['mirror']}: node {nid} is not in the {name} model")
            g[0].append(nid)
            g[1].append(float(r["weight"]))
    centres: dict[str, np.ndarray | None] = {}
    mounts: dict[str, str] = {}
    for m, (ids, w) in nodes.items():
        if not ids:
            centres[m], mounts[m] = None, "ground"
            continue
        pts = np.array([frame.xyz(n) for n in ids])
        # same centre as imod.structure.smi: weighted centroid (rigid_fit_matrix), or the single node itself
        centres[m] = pts[0].copy() if len(ids) == 1 else np.average(pts, axis=0, weights=np.asarray(w))
        mounts[m] = "tube" if all(n in tube_nodes for n in ids) else "fork"
    for m in ("M1", "M2"):
        if mounts.get(m) != "tube":
            raise FrameError(f"{mirrors_table}: mirror {m} must be defined on tube nodes (got {mounts.get(m)!r}); "
                             "the tube axis is the M1 -> M2 node-centroid direction")
    if len(fork_nodes) != 2:
        raise FrameError(f"{name}: expected two altitude bearings in group {ALTITUDE_BEARING_GROUP!r}, "
                         f"got {sorted(fork_nodes)}")
    b1, b2 = (frame.xyz(n) for n in sorted(fork_nodes))
    axis_point = (b1 + b2) / 2
    axis = _unit(b2 - b1, f"{name}: altitude bearings")
    # orient the altitude axis toward the first non-tube mirror with nodes, in mirror order (M4 for the UT/AT)
    side = next((m for m in MIRRORS if mounts.get(m) == "fork"), None)
    if side is None:
        raise FrameError(f"{mirrors_table}: no fork-mounted mirror to tell on which side the Nasmyth beam leaves")
    s = float((centres[side] - axis_point) @ axis)
    if abs(s) < 1e-6:
        raise FrameError(f"{mirrors_table}: mirror {side} sits on the azimuth axis; cannot orient the altitude axis")
    axis = axis * math.copysign(1.0, s)
    base = np.array([frame.xyz(n) for n in sorted(frame.fixed)])
    vertical = _unit(axis_point - base.mean(axis=0), f"{name}: azimuth axis")
    return StructureGeometry(
        name=name, altitude_deg=float(altitude_deg), centres_m=centres, mounts=mounts,
        m1_vertex_m=frame.xyz((groups.get("M1_vertex") or [M1_VERTEX_NODE])[0]).copy(),
        tube_axis=_unit(centres["M2"] - centres["M1"], f"{name}: M1 -> M2"), altitude_axis=axis,
        altitude_axis_point_m=axis_point, vertical=vertical,
        m1_radius_of_curvature_m=float(model.m1_radius_of_curvature_m if model is not None
                                       else getattr(frame, "m1_radius_of_curvature_m", float("nan"))))


def align_rotation(a: Sequence[np.ndarray], b: Sequence[np.ndarray], weights: Sequence[float] | None = None
                   ) -> np.ndarray:
    """Proper rotation R (3, 3) minimising Σ w_i |R a_i − b_i|² (Wahba's problem, SVD solution).

    Parameters
    ----------
    a, b : sequence of ndarray (3,)
        Unit directions in the source and target frames (at least two non-parallel pairs).
    weights : sequence of float, optional
        Pair weights (default 1).
    """
    w = np.ones(len(a)) if weights is None else np.asarray(weights, float)
    B = sum(wi * np.outer(bi, ai) for wi, ai, bi in zip(w, a, b, strict=True))
    U, _, Vt = np.linalg.svd(B)
    D = np.diag([1.0, 1.0, np.linalg.det(U @ Vt)])
    return U @ D @ Vt


def _angle(u: np.ndarray, v: np.ndarray) -> float:
    return float(np.arctan2(np.linalg.norm(np.cross(u, v)), u @ v))


def _skew(d: np.ndarray) -> np.ndarray:
    return np.array([[0.0, -d[2], d[1]], [d[2], 0.0, -d[0]], [-d[1], d[0], 0.0]])


@dataclass(frozen=True)
class FrameMapping:
    """Optics → structure frame mapping of one telescope.

    Attributes
    ----------
    rotation_tube, rotation_fork : ndarray (3, 3)
        Optics-global → structure-global rotation for tube- and fork/ground-mounted elements.
    mounts : dict of str -> {"tube", "fork"}
        Frame used per optical element.
    local_axes : dict of str -> ndarray (3, 3)
        Columns: the element's local x, y, z (vertex normal) in structure axes.
    vertices_m : dict of str -> ndarray (3,)
        Optical vertex in the structure frame [m].
    lever_arms_m : dict of str -> ndarray (3,)
        ``p_vertex − p_c`` for the mirrors present in both models [m] (zero for ground mirrors).
    residual_angles_rad : dict of str -> float
        Misfit of each direction pair used to derive the rotations, and of the derived checks [rad].
    disagreements : list of dict
        ``quantity``, ``optics``, ``structure``, ``difference`` (structure − optics), ``unit``, ``tolerance``
        (None: informational) of the compared geometry.
    """

    rotation_tube: np.ndarray
    rotation_fork: np.ndarray
    mounts: dict
    local_axes: dict
    vertices_m: dict
    lever_arms_m: dict
    residual_angles_rad: dict = field(default_factory=dict)
    disagreements: list = field(default_factory=list)


def frame_mapping(train: OpticalTrain, geometry: StructureGeometry, *, position_tolerance_m: float = 0.5,
                  angle_tolerance_rad: float = 1e-3) -> FrameMapping:
    """Derive the optics → structure mapping of a train from the two models' geometry.

    Parameters
    ----------
    train : OpticalTrain
        Laid-out train (:func:`imod.optics.prescription.load_train`; the VCM adjustment does not move frames).
    geometry : StructureGeometry
        From :func:`structure_geometry`.
    position_tolerance_m : float
        Largest tolerated disagreement of the compared distances [m] (default 0.5 m, assumption: see module).
    angle_tolerance_rad : float
        Largest tolerated misfit of the direction pairs [rad] (default 1 mrad, assumption).

    Returns
    -------
    FrameMapping

    Raises
    ------
    FrameError
        Missing M1/M2/M3 in the train, a tube-mounted mirror after a fork-mounted one, or a disagreement beyond
        the tolerances (naming the quantity, both values and the tolerance).
    """
    if not position_tolerance_m > 0:
        raise ValueError(f"position_tolerance_m = {position_tolerance_m!r}: expected a positive length [m]")
    if not angle_tolerance_rad > 0:
        raise ValueError(f"angle_tolerance_rad = {angle_tolerance_rad!r}: expected a positive angle [rad]")
    names = [s.name for s in train.surfaces]
    tube_idx = [i for i, n in enumerate(names) if geometry.mounts.get(n) == "tube"]
    if "M1" not in names or "M2" not in names or not tube_idx:
        raise FrameError(f"{train.file}: train needs elements M1 and M2 (and the tube mirrors of {geometry.name})")
    last = max(tube_idx)
    bad = [n for n in names[:last] if geometry.mounts.get(n) in ("fork", "ground")]
    if bad:
        raise FrameError(f"{train.file}: elements {bad} precede the tube mirror {names[last]} in the train but are "
                         f"fork/ground-mounted in {geometry.name}")
    s1 = train.surfaces[names.index("M1")]
    n1 = s1.rotation[:, 2]
    k3 = np.asarray(train.frames[last][2], float)
    zenith = -np.asarray(train.pupil_direction, float)
    t, ax, up = geometry.tube_axis, geometry.altitude_axis, geometry.vertical
    R_tube = align_rotation([n1, k3], [t, ax], [2.0, 1.0])
    R_fork = align_rotation([zenith, k3], [up, ax], [2.0, 1.0])
    alt = math.radians(geometry.altitude_deg)
    res = {
        "tube: M1 normal vs tube axis": _angle(R_tube @ n1, t),
        f"tube: Nasmyth beam after {names[last]} vs altitude axis": _angle(R_tube @ k3, ax),
        "fork: optics zenith vs vertical": _angle(R_fork @ zenith, up),
        "fork: Nasmyth beam vs altitude axis": _angle(R_fork @ k3, ax),
        "optics: M1 normal vs zenith": _angle(n1, zenith),
        "structure: tube-axis elevation vs altitude_deg": abs(math.asin(float(np.clip(t @ up, -1, 1))) - alt),
        "R_tube vs (vertical -> tube axis rotation) R_fork": float(np.linalg.norm(R_tube - _tilt(up, t) @ R_fork)),
    }
    bad_angles = {k: v for k, v in res.items() if v > angle_tolerance_rad}
    if bad_angles:
        raise FrameError(f"{train.file} vs {geometry.name}: direction misfit beyond angle_tolerance_rad = "
                         f"{angle_tolerance_rad}: " + ", ".join(f"{k} = {v:.3g} rad" for k, v in bad_angles.items()))
    p1 = s1.origin_m
    p_last_struct = geometry.m1_vertex_m + R_tube @ (train.surfaces[last].origin_m - p1)
    mounts, axes, verts, levers = {}, {}, {}, {}
    for i, srf in enumerate(train.surfaces):
        tube = i <= last
        mounts[srf.name] = "tube" if tube else "fork"
        R = R_tube if tube else R_fork
        axes[srf.name] = R @ srf.rotation
        verts[srf.name] = (geometry.m1_vertex_m + R_tube @ (srf.origin_m - p1) if tube
                           else p_last_struct + R_fork @ (srf.origin_m - train.surfaces[last].origin_m))
        if srf.name in geometry.mounts:
            if geometry.mounts[srf.name] == "tube" and not tube:
                raise FrameError(f"{train.file}: element {srf.name} follows the Nasmyth fold but is tube-mounted in "
                                 f"{geometry.name}")
            centre = geometry.centres_m[srf.name]
            levers[srf.name] = np.zeros(3) if centre is None else verts[srf.name] - centre
    # geometric disagreements ----------------------------------------------------------------------------------
    dis = []

    def add(q, opt, struct, unit="m", tol=position_tolerance_m):
        dis.append({"quantity": q, "optics": float(opt), "structure": float(struct),
                    "difference": float(struct - opt), "unit": unit, "tolerance": tol})

    for m in ("M2", names[last]):
        i = names.index(m)
        add(f"M1 vertex to {m} along the tube axis", (train.surfaces[i].origin_m - p1) @ n1,
            (geometry.centres_m[m] - geometry.m1_vertex_m) @ t)
    r = p_last_struct - geometry.altitude_axis_point_m
    add(f"Nasmyth beam ({names[last]} vertex) distance from the altitude axis", 0.0,
        np.linalg.norm(r - (r @ ax) * ax))
    c1 = s1.curvature_1_per_m
    add("M1 vertex radius of curvature", 1.0 / c1 if c1 else float("inf"), geometry.m1_radius_of_curvature_m,
        tol=None)
    over = [d for d in dis if d["tolerance"] is not None and abs(d["difference"]) > d["tolerance"]]
    if over:
        raise FrameError(f"{train.file} vs {geometry.name}: geometry disagrees beyond position_tolerance_m = "
                         f"{position_tolerance_m} m: " + "; ".join(
                             f"{d['quantity']}: optics {d['optics']:.4g} m, structure {d['structure']:.4g} m"
                             for d in over))
    return FrameMapping(R_tube, R_fork, mounts, axes, verts, levers, res, dis)


def altitude_joints(train: OpticalTrain, geometry: StructureGeometry, *, position_tolerance_m: float = 0.5,
                    angle_tolerance_rad: float = 1e-3) -> list[tuple[str, float]]:
    """The field-rotation joint of a train at the structure's altitude: ``[(last tube element, angle_rad)]``.

    The angle is that of the tube's rotation relative to the fork, ``Q = R_forkᵀ R_tube`` of
    :func:`frame_mapping`, about the Nasmyth beam (right-handed about the beam leaving the last tube element;
    magnitude 90° − altitude), the input of :func:`imod.optics.rotation.rotate_sensitivity`.

    Parameters
    ----------
    train : OpticalTrain
        The train the LOM was traced from.
    geometry : StructureGeometry
        From :func:`structure_geometry`.
    position_tolerance_m, angle_tolerance_rad : float
        Passed to :func:`frame_mapping`.

    Returns
    -------
    list of (str, float)
    """
    from imod.optics.rotation import field_rotation_angle

    fm = frame_mapping(train, geometry, position_tolerance_m=position_tolerance_m,
                       angle_tolerance_rad=angle_tolerance_rad)
    names = [s.name for s in train.surfaces]
    last = max(i for i, n in enumerate(names) if fm.mounts[n] == "tube")
    angle = field_rotation_angle(fm.rotation_tube, fm.rotation_fork, train.frames[last][2],
                                 tolerance_rad=angle_tolerance_rad)
    return [(names[last], angle)]


def _tilt(up: np.ndarray, t: np.ndarray) -> np.ndarray:
    """Rotation about ``up × t`` taking the unit vector ``up`` onto ``t`` (identity if parallel)."""
    c = np.cross(up, t)
    if np.linalg.norm(c) < 1e-12:
        return np.eye(3)
    return _about(c / np.linalg.norm(c), _angle(up, t))


def _about(axis: np.ndarray, angle_rad: float) -> np.ndarray:
    """Rotation matrix by ``angle_rad`` about the unit ``axis`` (Rodrigues)."""
    k = _skew(axis)
    return np.eye(3) + math.sin(angle_rad) * k + (1 - math.cos(angle_rad)) * (k @ k)


def mirror_motion_labels() -> list[str]:
    """The 48 structure mirror outputs ``M1_tx`` … ``M8_rz`` in plant order (imod.structure.smi)."""
    return [f"{m}_{d}" for m in MIRRORS for d in MIRROR_DOFS]


def mirror_outputs(outputs: Sequence[str]) -> list[str]:
    """The plant outputs that are mirror rigid-body motions, ``M<k>_<tx|ty|tz|rx|ry|rz>``, in plant order (other
    outputs such as ``M3_tower_top_uy``, a tower displacement, are not mirror motions).

    Parameters
    ----------
    outputs : sequence of str
        Plant output labels.

    Returns
    -------
    list of str
    """
    out = []
    for o in (str(x) for x in outputs):
        el, _, dof = o.partition("_")
        if el[:1] == "M" and el[1:].isdigit() and dof in MIRROR_DOFS:
            out.append(o)
    return out


def structure_to_lom(train: OpticalTrain, geometry: StructureGeometry, *,
                     perturbation_labels: Sequence[str] | None = None,
                     structure_outputs: Sequence[str] | None = None, position_tolerance_m: float = 0.5,
                     angle_tolerance_rad: float = 1e-3) -> np.ndarray:
    """Matrix T with ``perturbation_lom = T @ mirror_motion_structure``.

    Parameters
    ----------
    train : OpticalTrain
        The train the LOM was computed from.
    geometry : StructureGeometry
        From :func:`structure_geometry` (the structure model the plant was built from).
    perturbation_labels : sequence of str, optional
        LOM columns ``<element>_<tx|ty|tz|rx|ry|rz>`` (``lom.nc`` coordinate ``perturbation``); default: those of
        ``train.perturbed`` in :func:`imod.optics.lom.perturbation_labels` order.
    structure_outputs : sequence of str, optional
        Plant outputs (``plant.nc`` coordinate ``output``); default the 48 mirror outputs. Non-mirror outputs get
        zero columns.
    position_tolerance_m, angle_tolerance_rad : float
        Passed to :func:`frame_mapping`.

    Returns
    -------
    ndarray, shape (n_perturbations, n_outputs)
        Dimensionless for translation→translation and rotation→rotation, [m/rad] for the lever-arm coupling
        (rotation column → translation row).
    """
    fm = frame_mapping(train, geometry, position_tolerance_m=position_tolerance_m,
                       angle_tolerance_rad=angle_tolerance_rad)
    pl = lom_perturbation_labels(train)[0] if perturbation_labels is None else [str(p) for p in perturbation_labels]
    so = mirror_motion_labels() if structure_outputs is None else [str(o) for o in structure_outputs]
    col = {lab: j for j, lab in enumerate(so)}
    T = np.zeros((len(pl), len(so)))
    for i, lab in enumerate(pl):
        el, _, dof = lab.rpartition("_")
        if dof not in DOFS or el not in fm.local_axes:
            raise ValueError(f"perturbation_labels: {lab!r} is not <element>_<{'|'.join(DOFS)}> for an element of "
                             f"{train.file}")
        if el not in fm.lever_arms_m:
            continue                                   # element absent from the structure model: zero row
        missing = [f"{el}_{d}" for d in MIRROR_DOFS if f"{el}_{d}" not in col]
        if missing:
            raise ValueError(f"structure_outputs: lacks {missing} for LOM perturbation {lab!r}")
        Qt = fm.local_axes[el].T
        block = np.zeros((6, 6))
        block[:3, :3] = Qt
        block[:3, 3:] = -Qt @ _skew(fm.lever_arms_m[el])
        block[3:, 3:] = Qt
        k = DOFS.index(dof)
        for j, d in enumerate(MIRROR_DOFS):
            T[i, col[f"{el}_{d}"]] = block[k, j]
    return T


def tiptilt_actuator_columns(perturbation_labels: Sequence[str], telescope_kind: str) -> np.ndarray:
    """LOM column indices (rx, ry) of the fast tip/tilt actuator: UT M2, AT M6 (local frame of that mirror).

    Parameters
    ----------
    perturbation_labels : sequence of str
        LOM perturbation labels (``lom.nc`` coordinate ``perturbation``).
    telescope_kind : {"UT", "AT"}
        Telescope type (``telescopes.<name>.kind``).

    Returns
    -------
    ndarray of int, shape (2,)
        Indices of ``<mirror>_rx`` and ``<mirror>_ry``.
    """
    if telescope_kind not in FAST_TIPTILT_MIRROR:
        raise ValueError(f"telescope_kind = {telescope_kind!r}: expected one of {sorted(FAST_TIPTILT_MIRROR)}")
    m = FAST_TIPTILT_MIRROR[telescope_kind]
    labels = [str(p) for p in perturbation_labels]
    want = [f"{m}_rx", f"{m}_ry"]
    missing = [w for w in want if w not in labels]
    if missing:
        raise ValueError(f"perturbation_labels: lacks {missing} (the {telescope_kind} fast tip/tilt acts on {m})")
    return np.array([labels.index(w) for w in want])
