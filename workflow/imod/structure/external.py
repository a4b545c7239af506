"""External FE models in the pipeline (``telescopes.<T>.structure.fem``): reading, input contracts, table checks.

With ``structure.fem.file`` set, the parametric frame is not built: the modal stage reads the user's file
(:func:`read_external`) and writes the same ``modal.nc``. The contracts, each refused with a :class:`FEMError`
naming the file (or config key), the value and what was expected:

* **K and M** (Matrix Market): symmetric to :data:`imod.structure.modal.SYMMETRY_RTOL` (1e-10) of the largest
  entry, M positive definite, K positive semi-definite (Sturm count of K − σM by LDLᵀ inertia, any size;
  :func:`imod.structure.modal.check_km`); the modes are then solved (shift-invert Lanczos).
* **A mode set from the file** (UFF 55, ANSYS .rst, netCDF): exactly ``fem.mode_count`` modes (a UFF cut at a
  dataset boundary is a valid file one mode short), distinct mode numbers, frequencies finite and ≥ 0; mass
  normalised: with ``fem.mass_matrix`` Φᵀ M Φ = I (diagonal within :data:`NORMALISATION_RTOL`, off-diagonal
  within :data:`ORTHOGONALITY_ATOL`; UFF stores 6 significant digits), else the file's generalised masses (UFF 55
  ``modal_m``, netCDF ``modal_mass``) equal 1 kg within :data:`MODAL_MASS_RTOL`. ANSYS .rst carries no
  generalised mass: its modes are MAPDL's mass-normalised ones (the MAPDL default, assumption) unless a mass matrix
  is given. The plant's ground excitation needs participation factors Γ = Φᵀ M r: a mode file without them (UFF,
  .rst) needs ``fem.mass_matrix``.
* **Units**: SI only (``fem.units``); a UFF units dataset 164 must say SI, and the node coordinates must span
  :data:`EXTENT_RANGE_M` (a telescope in metres; a millimetre export spans 1000x more).
* **I/O tables** (:func:`check_tables`): every node id of the loads, mirrors, virtual-node and output tables in
  the FE model with the DOF used (message: table file, line, id); a mirror or virtual node fitted from 2 nodes or
  from collinear nodes is refused (a 6-DOF rigid-body fit needs ≥ 3 non-collinear nodes; 1 node = rigid
  attachment).
"""

from __future__ import annotations

import csv
import json
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import scipy.sparse as sp

from imod.config.schema import ConfigError
from imod.io.netcdf import var
from imod.structure.beam import DOF_NAMES
from imod.structure.fem_io import (
    _align,
    read_ansys_rst,
    read_dof_map,
    read_general_netcdf,
    read_matrix_market,
    read_mtx,
    read_uff,
)
from imod.structure.modal import FEMError, ModalSet, check_symmetric, inertia_negative, rigid_translation
from imod.structure.params import StructureFEM, StructureModel, StructureTables, mass_dof_map

#: diagonal of Φᵀ M Φ within 1 ± this (UFF 55 stores E13.5: 6 significant digits per shape value)
NORMALISATION_RTOL = 5e-4
#: off-diagonal of Φᵀ M Φ within ± this (same rounding; an M of another model gives O(0.1-1))
ORTHOGONALITY_ATOL = 2e-3
#: generalised mass of a mass-normalised mode in the file [kg], within 1 ± this (6 significant digits)
MODAL_MASS_RTOL = 1e-4
#: largest extent of the node coordinates of a telescope model in metres [m] (a 0.35 m siderostat to a 40 m ELT
#: structure; a millimetre export of either is outside)
EXTENT_RANGE_M = (0.3, 300.0)


def fem_params(structure: dict, telescope: str) -> StructureFEM | None:
    """The ``fem`` section of ``telescopes.<telescope>.structure`` (None without one); messages name the type.

    Parameters
    ----------
    structure : dict
        The ``telescopes.<T>.structure`` slice.
    telescope : str
        The type name ``<T>``, for the messages.

    Returns
    -------
    StructureFEM or None
    """
    if not structure.get("fem"):
        return None
    try:
        return StructureFEM.from_config(structure["fem"])
    except ConfigError as exc:
        raise ConfigError(str(exc).replace("telescopes.*.", f"telescopes.{telescope}.")) from exc


def planning_problems(structure: dict, telescope: str, *, root: str | Path = ".") -> list[str]:
    """What is wrong with a structure section before any job runs (model vs fem, files of ``fem``).

    Parameters
    ----------
    structure : dict
        The ``telescopes.<T>.structure`` slice.
    telescope : str
        The type name, for the messages.
    root : str or Path
        Directory the configured paths are relative to.

    Returns
    -------
    list of str
        One message per problem (empty: fine).
    """
    key = f"telescopes.{telescope}.structure"
    has_model, has_fem = bool(structure.get("model")), bool(structure.get("fem"))
    if has_model == has_fem:
        which = "both 'model' and 'fem'" if has_model else "neither 'model' nor 'fem'"
        return [f"config key '{key}': has {which}; expected exactly one (model: the parametric frame is built; "
                "fem: the external FE file is read)"]
    if not has_fem:
        return []
    try:
        fem = fem_params(structure, telescope)
    except ConfigError as exc:
        return [str(exc)]
    out = []
    for path in fem.input_files():
        which = ("mass_matrix" if fem.mass_matrix and path in (fem.mass_matrix, mass_dof_map(fem.mass_matrix))
                 else "groups" if path == fem.groups else "file")
        if not (Path(root) / path).is_file():
            out.append(f"config key '{key}.fem.{which}' = {getattr(fem, which)!r}: file {path!r} not found "
                       f"(expected an existing {fem.format} file{' set' if fem.format == 'matrix_market' else ''})")
    if fem.holds_modes and fem.format != "netcdf" and not fem.mass_matrix:
        out.append(f"config key '{key}.fem.mass_matrix' = '': a {fem.format} mode file carries no participation "
                   "factors; expected the Matrix Market mass matrix <prefix>.M.mtx of the model (ground excitation, "
                   "normalisation check)")
    return out


def _mass(fem: StructureFEM, root: Path):
    if not fem.mass_matrix:
        return None, None, None
    path = root / fem.mass_matrix
    M = read_mtx(path)
    check_symmetric(M, name="M", source=str(path))
    neg, zero = inertia_negative(M)
    if neg or zero:
        raise FEMError(f"{path}: M is not positive definite ({neg} negative and {zero} zero pivots in its LDL^T); "
                       "expected a positive definite mass matrix")
    dof_node, dof_index = read_dof_map(root / mass_dof_map(fem.mass_matrix))
    if dof_node.size != M.shape[0]:
        raise FEMError(f"{path}: {M.shape[0]} rows but its DOF map lists {dof_node.size}; expected equal")
    return M, dof_node, dof_index


def check_mass_normalisation(ms: ModalSet, *, source: str, M=None, M_dof=None) -> None:
    """Refuse a mode set that is not mass-normalised (module docstring: tolerances).

    Parameters
    ----------
    ms : ModalSet
        The modes read from the file.
    source : str
        The file, for the message.
    M : sparse (n, n), optional
        Mass matrix [kg, kg m²]; None: the set's generalised masses are checked instead.
    M_dof : tuple of ndarray, optional
        (node id, DOF index) of each row of ``M``.
    """
    if M is not None:
        perm = _align(ms.dof_node, ms.dof_index, M_dof[0], M_dof[1], source)
        Mu = sp.csr_matrix(M)[perm][:, perm]
        G = ms.shapes.T @ (Mu @ ms.shapes)
        d = np.diag(G)
        bad = np.flatnonzero(np.abs(d - 1.0) > NORMALISATION_RTOL)
        if bad.size:
            raise FEMError(f"{source}: modes {(bad + 1)[:10].tolist()} are not mass-normalised: Phi^T M Phi diagonal "
                           f"{d[bad[0]]:.6g} at mode {bad[0] + 1}; expected 1 +- {NORMALISATION_RTOL:g}")
        off = np.abs(G - np.diag(d))
        i, j = np.unravel_index(np.argmax(off), off.shape)
        if off[i, j] > ORTHOGONALITY_ATOL:
            raise FEMError(f"{source}: modes {i + 1} and {j + 1} are not M-orthogonal: Phi^T M Phi = {G[i, j]:.3g}; "
                           f"expected |.| <= {ORTHOGONALITY_ATOL:g} (is the mass matrix that of this model?)")
        return
    mm = ms.modal_mass_kg
    if mm is None:
        raise FEMError(f"{source}: the file has no generalised masses; expected mass-normalised modes with their "
                       "modal masses, or structure.fem.mass_matrix to check them")
    bad = np.flatnonzero(np.abs(np.asarray(mm, float) - 1.0) > MODAL_MASS_RTOL)
    if bad.size:
        raise FEMError(f"{source}: modes {(bad + 1)[:10].tolist()} are not mass-normalised: generalised (modal) mass "
                       f"{mm[bad[0]]:.6g} kg at mode {bad[0] + 1}; expected 1 kg +- {MODAL_MASS_RTOL:g} "
                       "(export the modes normalised to the mass matrix)")


def check_units(ms: ModalSet, *, source: str) -> None:
    """Refuse node coordinates whose extent is not that of a telescope in metres (:data:`EXTENT_RANGE_M`).

    Parameters
    ----------
    ms : ModalSet
        The model.
    source : str
        The file, for the message.
    """
    ext = float(np.ptp(ms.node_xyz_m, axis=0).max())
    lo, hi = EXTENT_RANGE_M
    if not lo <= ext <= hi:
        raise FEMError(f"{source}: node coordinates span {ext:.6g} (largest extent); expected {lo:g}-{hi:g} m for a "
                       "telescope in SI units (structure.fem.units = SI): the file is in other units (mm?)")


def _with_participation(ms: ModalSet, M, M_dof, source: str) -> ModalSet:
    perm = _align(ms.dof_node, ms.dof_index, M_dof[0], M_dof[1], source)
    Mu = sp.csr_matrix(M)[perm][:, perm]
    r = rigid_translation(ms.dof_index)
    part = ms.shapes.T @ (Mu @ r)
    rigid = np.einsum("ij,ij->j", r, Mu @ r)
    return ModalSet(ms.node_ids, ms.node_xyz_m, ms.dof_node, ms.dof_index, ms.frequency_hz, ms.shapes,
                    ms.modal_mass_kg, part, rigid, ms.source, ms.groups)


def read_external(fem: StructureFEM, n_modes: int, *, root: str | Path = ".") -> ModalSet:
    """Read the external FE model with every contract of the module docstring checked.

    Parameters
    ----------
    fem : StructureFEM
        The ``structure.fem`` section.
    n_modes : int
        Modes kept (``structure.n_modes``; at most ``fem.mode_count`` for a mode file).
    root : str or Path
        Directory the configured paths are relative to.

    Returns
    -------
    ModalSet
        The lowest ``n_modes`` modes, ascending, with participation factors.
    """
    root = Path(root)
    path = root / fem.file
    src = str(path)
    if not (root / fem.file).is_file():
        raise FEMError(f"{src}: file not found (structure.fem.file)")
    if fem.format == "matrix_market":
        ms = read_matrix_market(root / fem.prefix, n_modes)        # check_km inside (symmetry, PD, PSD)
    else:
        if n_modes > fem.mode_count:
            raise FEMError(f"{src}: structure.n_modes = {n_modes} but the file declares {fem.mode_count} modes "
                           "(structure.fem.mode_count); expected n_modes <= mode_count")
        M, dn, di = _mass(fem, root)
        if fem.format == "uff":
            ms = read_uff(path, mode_count=fem.mode_count)
        elif fem.format == "ansys_rst":
            ms = read_ansys_rst(path)
        else:
            ms = read_general_netcdf(path)
        if fem.format != "uff" and ms.n_modes != fem.mode_count:
            raise FEMError(f"{src}: holds {ms.n_modes} modes but {fem.mode_count} are declared "
                           "(structure.fem.mode_count); expected equal")
        if fem.format != "ansys_rst" or M is not None:
            check_mass_normalisation(ms, source=src, M=M, M_dof=(dn, di))
        if M is not None:
            ms = _with_participation(ms, M, (dn, di), src)
        elif ms.participation is None:
            raise FEMError(f"{src}: no participation factors in the file and no structure.fem.mass_matrix; expected "
                           "the model's mass matrix (ground excitation of the plant)")
        ms = ms.subset(slice(0, n_modes))
    check_units(ms, source=src)
    if fem.groups:
        ms.groups = json.loads((root / fem.groups).read_text())
    ms.source = src
    return ms


# ------------------------------------------------------------------------------------------------ I/O tables
def _rows_with_lines(path: Path) -> list[tuple[int, dict]]:
    """(1-based line number, row) of a CSV table with ``#`` comment lines."""
    if not path.is_file():
        raise FEMError(f"{path}: I/O table not found")
    lines = path.read_text().splitlines()
    data = [(i + 1, ln) for i, ln in enumerate(lines) if ln.strip() and not ln.lstrip().startswith("#")]
    if len(data) < 2:
        raise FEMError(f"{path}: table has no rows")
    header = next(csv.reader([data[0][1]]))
    out = []
    for no, ln in data[1:]:
        vals = next(csv.reader([ln]))
        out.append((no, {k.strip(): v.strip() for k, v in zip(header, vals, strict=False)}))
    return out


def _need(ms: ModalSet, path: Path, line: int, text: str, dofs) -> int:
    try:
        nid = int(text)
    except ValueError as exc:
        raise FEMError(f"{path}, line {line}: node id {text!r} is not an integer") from exc
    sel = ms.dof_index[ms.dof_node == nid]
    if sel.size == 0:
        raise FEMError(f"{path}, line {line}: node id {nid} is not in the FE model ({ms.source}); expected a node "
                       "of the model")
    missing = [DOF_NAMES[d] for d in dofs if d not in sel]
    if missing:
        raise FEMError(f"{path}, line {line}: node id {nid} has no DOF {missing} in the FE model ({ms.source}); "
                       f"it has {[DOF_NAMES[d] for d in sorted(sel)]}")
    return nid


def _check_fit(ms: ModalSet, path: Path, kind: str, groups: dict[str, list[tuple[int, int]]]) -> None:
    for name, members in groups.items():
        lines = [ln for ln, _ in members]
        ids = [n for _, n in members]
        if len(ids) == 1:
            _need(ms, path, lines[0], str(ids[0]), range(6))         # rigid attachment: the node's 6 DOF
            continue
        pts = np.array([ms.xyz(n) for n in ids])
        d = pts - pts.mean(axis=0)
        sv = np.linalg.svd(d, compute_uv=False) if len(ids) >= 2 else np.zeros(1)
        span = max(sv[0], 1e-300)
        if len(ids) < 3 or sv[1] <= 1e-6 * span:
            raise FEMError(f"{path}, lines {lines[0]}-{lines[-1]}: {kind} {name!r} has {len(ids)} "
                           f"{'collinear ' if len(ids) >= 3 else ''}nodes {ids[:10]}; expected 1 node (rigid "
                           "attachment) or >= 3 non-collinear nodes (6-DOF rigid-body fit)")


def check_tables(ms: ModalSet, tables: StructureTables, *, root: str | Path = ".") -> None:
    """Every id of the I/O tables in the FE model, every rigid-body fit well posed (module docstring).

    Parameters
    ----------
    ms : ModalSet
        The FE model's modes (``modal.nc``).
    tables : StructureTables
        The ``structure.tables`` section.
    root : str or Path
        Directory the table paths are relative to.
    """
    root = Path(root)
    p = root / tables.loads
    for line, r in _rows_with_lines(p):
        if r.get("dof") not in DOF_NAMES:
            raise FEMError(f"{p}, line {line}: DOF {r.get('dof')!r}; expected one of {DOF_NAMES}")
        _need(ms, p, line, r.get("node_id", ""), [DOF_NAMES.index(r["dof"])])
    virt: dict[str, list] = {}
    if tables.virtual_nodes:
        p = root / tables.virtual_nodes
        for line, r in _rows_with_lines(p):
            nid = _need(ms, p, line, r.get("node_id", ""), range(3))
            virt.setdefault(r.get("virtual_node", ""), []).append((line, nid))
        _check_fit(ms, p, "virtual node", virt)
    p = root / tables.mirrors
    mir: dict[str, list] = {}
    for line, r in _rows_with_lines(p):
        if str(r.get("node_id", "")).lower() == "ground":
            continue
        nid = _need(ms, p, line, r.get("node_id", ""), range(3))
        mir.setdefault(r.get("mirror", ""), []).append((line, nid))
    _check_fit(ms, p, "mirror", mir)
    if tables.outputs:
        p = root / tables.outputs
        for line, r in _rows_with_lines(p):
            if r.get("dof") not in DOF_NAMES:
                raise FEMError(f"{p}, line {line}: DOF {r.get('dof')!r}; expected one of {DOF_NAMES}")
            if r.get("source") not in virt:
                _need(ms, p, line, r.get("source", ""), [DOF_NAMES.index(r["dof"])])


# ------------------------------------------------------------------------------- geometry for the integrated model
@dataclass
class FEMFrame:
    """Node geometry of an external FE model, with the interface of :class:`imod.structure.beam.Frame` that
    :func:`imod.integrated.frames.structure_geometry` reads (``node_ids``, ``xyz``, ``fixed``).

    Attributes
    ----------
    node_ids : list of int
    coords : ndarray (n, 3), node coordinates [m]
    fixed : set of int, the clamped (foundation) nodes
    m1_radius_of_curvature_m : float, M1 vertex radius of curvature fitted to the ``M1`` group [m] (nan: no fit)
    """

    node_ids: list[int]
    coords: np.ndarray
    fixed: set[int] = field(default_factory=set)
    m1_radius_of_curvature_m: float = float("nan")

    def xyz(self, node_id: int) -> np.ndarray:
        """Coordinates [m] of ``node_id``.

        Parameters
        ----------
        node_id : int
            The node.

        Returns
        -------
        ndarray (3,)
        """
        return self.coords[self.node_ids.index(int(node_id))]


def geometry_variables(modal) -> dict:
    """Node geometry of an external FE model for ``plant_reduced.nc`` (empty for the parametric frame).

    The integrated stage rebuilds the parametric frame from ``structure.model``; an external model has no such
    section, so its node ids, coordinates, groups and clamped nodes travel in the plant it already reads.

    Parameters
    ----------
    modal : xarray.Dataset
        ``modal.nc`` (attribute ``fem_file`` set by the modal stage for an external model).

    Returns
    -------
    dict
        Variables ``fem_node_id`` (node), ``fem_node_xyz`` (node, axis3) [m] and attributes
        ``fem_node_groups``, ``fem_fixed_nodes`` (JSON), or nothing.
    """
    if "fem_file" not in modal.attrs:
        return {}
    ids = modal["node_id"].values.astype(np.int64)
    groups = json.loads(modal.attrs.get("node_groups", "{}"))
    free = set(modal["dof_node"].values.astype(int).tolist())
    fixed = groups.get("fixed") or [int(n) for n in ids if int(n) not in free]
    return {"vars": {"fem_node_id": var(ids, "node", "1", "FE node id (external FE model)"),
                     "fem_node_xyz": var(modal["node_xyz"].values, ("node", "axis3"), "m",
                                         "FE node coordinates (external FE model)")},
            "attrs": {"fem_node_groups": json.dumps(groups, sort_keys=True),
                      "fem_fixed_nodes": json.dumps(sorted(int(n) for n in fixed)),
                      "fem_file": modal.attrs["fem_file"]}}


def fem_frame_from_plant(plant) -> tuple[FEMFrame, dict[str, list[int]]]:
    """The external FE model's node geometry and groups stored in ``plant_reduced.nc`` (:func:`geometry_variables`).

    Parameters
    ----------
    plant : xarray.Dataset
        ``plant_reduced.nc`` of a telescope type with ``structure.fem``.

    Returns
    -------
    frame : FEMFrame
    groups : dict of str -> list of int
    """
    if "fem_node_id" not in plant:
        raise FEMError("plant_reduced.nc has no FE node geometry (fem_node_id): rebuild it with structure.fem set")
    ids = [int(n) for n in plant["fem_node_id"].values]
    xyz = np.asarray(plant["fem_node_xyz"].values, float)
    groups = {k: [int(n) for n in v] for k, v in json.loads(plant.attrs["fem_node_groups"]).items()}
    fr = FEMFrame(ids, xyz, set(json.loads(plant.attrs["fem_fixed_nodes"])))
    fr.m1_radius_of_curvature_m = _m1_radius(fr, groups)
    return fr, groups


def _m1_radius(fr: FEMFrame, groups: dict) -> float:
    """Vertex radius of curvature [m] of the M1 nodes: sag s = ρ²/(2R) fitted about the ``M1_vertex`` node (or
    the node nearest the centroid), along the normal of the best-fit plane."""
    nodes = [n for n in groups.get("M1", []) if n in fr.node_ids]
    if len(nodes) < 4:
        return float("nan")
    p = np.array([fr.xyz(n) for n in nodes])
    c = p.mean(axis=0)
    vid = (groups.get("M1_vertex") or [nodes[int(np.argmin(np.linalg.norm(p - c, axis=1)))]])[0]
    nrm = np.linalg.svd(p - c)[2][-1]
    d = p - fr.xyz(vid)
    s = d @ nrm
    rho2 = np.einsum("ij,ij->i", d, d) - s**2
    a = float(rho2 @ s) / max(float(rho2 @ rho2), 1e-300)       # s = a ρ², R = 1/(2a)
    return float(abs(1.0 / (2 * a))) if a != 0 else float("inf")


def geometry_source(structure: dict, plant) -> tuple[StructureModel | None, FEMFrame | None, dict | None]:
    """What :func:`imod.integrated.frames.structure_geometry` builds its geometry from, for one telescope type.

    Parameters
    ----------
    structure : dict
        The ``telescopes.<T>.structure`` slice.
    plant : xarray.Dataset
        Its ``plant_reduced.nc``.

    Returns
    -------
    model : StructureModel or None
        The parametric frame's parameters (None for an external FE model).
    frame : FEMFrame or None
        The external model's node geometry (None for the parametric frame: it is rebuilt from ``model``).
    groups : dict or None
        The external model's node groups.
    """
    if structure.get("fem"):
        frame, groups = fem_frame_from_plant(plant)
        return None, frame, groups
    return StructureModel.from_config(structure["model"]), None, None
