"""FE exchange formats: Matrix Market K/M + node/DOF tables, UFF (pyuff), ANSYS .rst, netCDF general format.

Matrix Market set (``<prefix>.K.mtx``, ``<prefix>.M.mtx``, ``<prefix>.nodes.csv``, ``<prefix>.dofs.csv``):
  K, M symmetric (n_dof × n_dof) in SI (N/m, kg; rotational DOF in N·m/rad, kg·m²); the node table has
  columns ``node_id,x_m,y_m,z_m``; the DOF map has ``row,node_id,dof`` with dof in ux,uy,uz,rx,ry,rz and
  row = 0-based matrix row. Constrained DOFs are absent (the nodes remain in the node table).

netCDF general format (the paper's "general format" for other FE packages; ``modal_dataset`` writes it and
``read_general_netcdf`` reads it; it is also the pipeline's ``modal.nc``):
  dims ``node``, ``dof``, ``mode``, ``axis3``; variables ``node_id`` (node), ``node_xyz`` (node, axis3) [m],
  ``dof_node`` (dof), ``dof_index`` (dof, 0..5), ``frequency`` (mode) [Hz], ``mode_shape`` (dof, mode)
  [mass-normalised], ``modal_mass`` (mode) [kg]; optional ``participation`` (mode, axis3) [kg^0.5] and
  ``rigid_mass`` (axis3) [kg]; global attribute ``node_groups`` (JSON of named node lists).
"""

from __future__ import annotations

import csv
import json
import os
from pathlib import Path

import numpy as np
import scipy.io
import scipy.sparse as sp
import xarray as xr

from imod.io.netcdf import var
from imod.structure.beam import DOF_NAMES, Frame
from imod.structure.modal import FEMError, ModalSet, check_mass_normalised, modal_set_from_km, rigid_translation


# --------------------------------------------------------------------------------------------------- Matrix Market
def write_matrix_market(frame: Frame, prefix: str | os.PathLike, *, groups: dict | None = None) -> list[Path]:
    """Assemble ``frame`` and write its K/M Matrix Market set (and node groups as JSON); returns the paths."""
    from imod.io.atomic import atomic_path

    K, M, dof_node, dof_index = frame.assemble()
    prefix = Path(prefix)
    prefix.parent.mkdir(parents=True, exist_ok=True)
    paths = []
    for name, mat in (("K", K), ("M", M)):
        p = prefix.with_name(prefix.name + f".{name}.mtx")
        with atomic_path(p) as tmp, open(tmp, "wb") as fh:
            scipy.io.mmwrite(fh, sp.coo_matrix(mat), symmetry="symmetric", precision=17,
                             comment=f"imod structure {name} matrix, SI units")
        paths.append(p)
    p = prefix.with_name(prefix.name + ".nodes.csv")
    with atomic_path(p) as tmp, open(tmp, "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(["node_id", "x_m", "y_m", "z_m"])
        for nid, xyz in zip(frame.node_ids, frame.coords, strict=True):
            w.writerow([nid, *(repr(float(c)) for c in xyz)])
    paths.append(p)
    p = prefix.with_name(prefix.name + ".dofs.csv")
    with atomic_path(p) as tmp, open(tmp, "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(["row", "node_id", "dof"])
        for i, (n, d) in enumerate(zip(dof_node, dof_index, strict=True)):
            w.writerow([i, int(n), DOF_NAMES[d]])
    paths.append(p)
    p = prefix.with_name(prefix.name + ".groups.json")
    with atomic_path(p) as tmp, open(tmp, "w") as fh:
        json.dump(groups or {}, fh, indent=1, sort_keys=True)
    paths.append(p)
    return paths


def _read_csv(path: Path, columns: list[str]) -> list[dict]:
    if not path.is_file():
        raise FEMError(f"{path}: file not found")
    with path.open(newline="") as fh:
        rows = [r for r in csv.DictReader(row for row in fh if not row.startswith("#"))]
    if not rows:
        raise FEMError(f"{path}: no data rows")
    missing = [c for c in columns if c not in rows[0]]
    if missing:
        raise FEMError(f"{path}: missing columns {missing}; expected {columns}")
    return rows


def read_node_table(path: str | os.PathLike) -> tuple[np.ndarray, np.ndarray]:
    """Node table (node_id, x_m, y_m, z_m) → ids (n,), coordinates (n, 3) [m]."""
    path = Path(path)
    rows = _read_csv(path, ["node_id", "x_m", "y_m", "z_m"])
    try:
        ids = np.array([int(r["node_id"]) for r in rows])
        xyz = np.array([[float(r["x_m"]), float(r["y_m"]), float(r["z_m"])] for r in rows])
    except (TypeError, ValueError) as exc:
        raise FEMError(f"{path}: malformed row ({exc})") from exc
    if np.unique(ids).size != ids.size:
        raise FEMError(f"{path}: duplicate node ids")
    return ids, xyz


def read_dof_map(path: str | os.PathLike) -> tuple[np.ndarray, np.ndarray]:
    """DOF map (row, node_id, dof) → node id and DOF index (0..5) per matrix row."""
    path = Path(path)
    rows = _read_csv(path, ["row", "node_id", "dof"])
    try:
        order = np.array([int(r["row"]) for r in rows])
        node = np.array([int(r["node_id"]) for r in rows])
        dof = np.array([DOF_NAMES.index(r["dof"].strip()) for r in rows])
    except (TypeError, ValueError) as exc:
        raise FEMError(f"{path}: malformed row ({exc}); dof must be one of {DOF_NAMES}") from exc
    if not np.array_equal(np.sort(order), np.arange(order.size)):
        raise FEMError(f"{path}: rows must be 0..{order.size - 1} exactly once")
    inv = np.argsort(order)
    return node[inv], dof[inv]


def read_mtx(path: str | os.PathLike) -> sp.csr_matrix:
    """Read one Matrix Market matrix with a clear error on missing/truncated files."""
    path = Path(path)
    if not path.is_file():
        raise FEMError(f"{path}: file not found")
    try:
        mat = scipy.io.mmread(str(path))
    except Exception as exc:  # noqa: BLE001 - scipy raises several types on corrupt input
        raise FEMError(f"{path}: not a readable Matrix Market file (truncated or corrupt?): {exc}") from exc
    return sp.csr_matrix(mat)


def read_matrix_market(prefix: str | os.PathLike, n_modes: int, *, sigma_hz: float = 0.0) -> ModalSet:
    """Read a K/M Matrix Market set and solve it for the lowest ``n_modes`` (shift-invert Lanczos)."""
    prefix = Path(prefix)
    kp, mp = (prefix.with_name(prefix.name + s) for s in (".K.mtx", ".M.mtx"))
    K, M = read_mtx(kp), read_mtx(mp)
    if K.shape != M.shape:
        raise FEMError(f"{kp}, {mp}: K is {K.shape} but M is {M.shape}")
    ids, xyz = read_node_table(prefix.with_name(prefix.name + ".nodes.csv"))
    dp = prefix.with_name(prefix.name + ".dofs.csv")
    dof_node, dof_index = read_dof_map(dp)
    if dof_node.size != K.shape[0]:
        raise FEMError(f"{dp}: DOF map lists {dof_node.size} DOF but {kp} has {K.shape[0]} rows (DOF count mismatch)")
    missing = np.setdiff1d(dof_node, ids)
    if missing.size:
        raise FEMError(f"{dp}: nodes {missing[:10].tolist()} are not in the node table")
    ms = modal_set_from_km(K, M, dof_node, dof_index, ids, xyz, n_modes, source=str(kp), sigma_hz=sigma_hz)
    gp = prefix.with_name(prefix.name + ".groups.json")
    if gp.is_file():
        ms.groups = json.loads(gp.read_text())
    return ms


# ----------------------------------------------------------------------------------------------------------- UFF
def write_uff(ms: ModalSet, path: str | os.PathLike) -> None:
    """Write nodes (dataset 15) and normal modes (dataset 55, 6 values per node) with pyuff."""
    import pyuff

    path = Path(path)
    if path.exists():
        path.unlink()
    u = pyuff.UFF(str(path))
    n = ms.node_ids.size
    u.write_sets(pyuff.prepare_15(node_nums=ms.node_ids.astype(int), def_cs=np.zeros(n, int),
                                  disp_cs=np.zeros(n, int), color=np.ones(n, int), x=ms.node_xyz_m[:, 0],
                                  y=ms.node_xyz_m[:, 1], z=ms.node_xyz_m[:, 2]), mode="add")
    idx = {nid: i for i, nid in enumerate(ms.node_ids)}
    for k in range(ms.n_modes):
        r = np.zeros((n, 6))
        rows = np.array([idx[nd] for nd in ms.dof_node])
        r[rows, ms.dof_index] = ms.shapes[:, k]
        u.write_sets(pyuff.prepare_55(model_type=1, analysis_type=2, data_ch=2, spec_data_type=8, data_type=2,
                                      n_data_per_node=6, node_nums=ms.node_ids.astype(int), load_case=1,
                                      mode_n=k + 1, freq=float(ms.frequency_hz[k]),
                                      modal_m=float(ms.modal_mass_kg[k]) if ms.modal_mass_kg is not None else 1.0,
                                      modal_damp_vis=0.0, modal_damp_his=0.0,
                                      r1=r[:, 0], r2=r[:, 1], r3=r[:, 2], r4=r[:, 3], r5=r[:, 4], r6=r[:, 5]),
                     mode="add")


def read_uff(path: str | os.PathLike, *, M=None, M_dof_node=None, M_dof_index=None,
             mode_count: int | None = None) -> ModalSet:
    """Read nodes (dataset 15 or 2411) and normal modes (dataset 55) from a UFF file with pyuff.

    DOFs are the node DOFs present in the dataset-55 records (3 or 6 per node). When a mass matrix
    ``M`` with its DOF map is given, the modes are checked to be mass-normalised against it and the
    participation factors are computed. A units dataset 164, when present, must declare SI (length and force
    factors 1); the dataset-55 mode numbers must be distinct; with ``mode_count`` the file must hold exactly
    that many modes (a file cut at a dataset boundary is whole UFF, one mode short).

    Parameters
    ----------
    path : str or path-like
        The UFF file.
    M : sparse (n, n), optional
        Mass matrix [kg, kg m²].
    M_dof_node, M_dof_index : ndarray (n,), optional
        Node id and DOF index (0..5) of each row of ``M``.
    mode_count : int, optional
        Number of modes the file must hold.

    Returns
    -------
    ModalSet
    """
    import pyuff

    path = Path(path)
    if not path.is_file():
        raise FEMError(f"{path}: file not found")
    lines = [ln.strip() for ln in path.read_text(errors="replace").splitlines() if ln.strip()]
    delimiters = sum(1 for ln in lines if ln == "-1")
    if delimiters % 2 or not lines or lines[-1] != "-1":
        raise FEMError(f"{path}: truncated UFF file (a dataset is not closed by its '-1' delimiter)")
    try:
        sets = pyuff.UFF(str(path)).read_sets()
    except Exception as exc:  # noqa: BLE001 - pyuff raises generic errors on malformed files
        raise FEMError(f"{path}: not a readable UFF file (truncated or corrupt?): {exc}") from exc
    if isinstance(sets, dict):
        sets = [sets]
    nodes = [s for s in sets if s.get("type") in (15, 2411)]
    modes = [s for s in sets if s.get("type") == 55 and s.get("analysis_type") == 2]
    if not nodes:
        raise FEMError(f"{path}: no node dataset (15 or 2411)")
    if not modes:
        raise FEMError(f"{path}: no normal-mode dataset 55 (analysis type 2)")
    _check_uff_units(sets, path)
    numbers = [int(s.get("mode_n", k + 1)) for k, s in enumerate(modes)]
    if len(set(numbers)) != len(numbers):
        dup = sorted({n for n in numbers if numbers.count(n) > 1})
        raise FEMError(f"{path}: dataset-55 mode numbers {dup[:10]} appear more than once; expected distinct modes")
    if mode_count is not None and len(modes) != mode_count:
        raise FEMError(f"{path}: holds {len(modes)} normal modes (dataset 55, mode numbers {min(numbers)}.."
                       f"{max(numbers)}) but {mode_count} are declared (structure.fem.mode_count); expected "
                       f"{mode_count}: a file cut at a dataset boundary loses the last modes")
    ids = np.concatenate([np.asarray(s["node_nums"]).astype(int) for s in nodes])
    xyz = np.concatenate([np.column_stack([s["x"], s["y"], s["z"]]) for s in nodes])
    mnodes = np.asarray(modes[0]["node_nums"]).astype(int)
    n_per = 6 if all(modes[0].get(f"r{i}") is not None for i in (4, 5, 6)) else 3
    for k, s in enumerate(modes):
        if not np.array_equal(np.asarray(s["node_nums"]).astype(int), mnodes):
            raise FEMError(f"{path}: mode {k + 1} lists a different node set (DOF count mismatch)")
    missing = np.setdiff1d(mnodes, ids)
    if missing.size:
        raise FEMError(f"{path}: mode shapes reference nodes {missing[:10].tolist()} absent from the node dataset")
    dof_node = np.repeat(mnodes, n_per)
    dof_index = np.tile(np.arange(n_per), mnodes.size)
    shapes = np.column_stack([np.column_stack([np.real(np.asarray(s[f"r{i + 1}"], float)) for i in range(n_per)]
                                              ).ravel() for s in modes])
    freq = np.array([float(np.real(s["freq"])) for s in modes])
    mm = np.array([float(s.get("modal_m", 1.0) or 1.0) for s in modes])
    order = np.argsort(freq, kind="stable")
    part = rigid = None
    if M is not None:
        perm = _align(dof_node, dof_index, M_dof_node, M_dof_index, str(path))
        Mu = sp.csr_matrix(M)[perm][:, perm]
        check_mass_normalised(shapes, Mu, source=str(path), rtol=5e-4)    # UFF stores 6 significant digits
        r = rigid_translation(dof_index)
        part = shapes.T @ (Mu @ r)
        rigid = np.einsum("ij,ij->j", r, Mu @ r)
        part = part[order]
    return ModalSet(ids, xyz, dof_node, dof_index, freq[order], shapes[:, order], mm[order], part, rigid, str(path))


def _check_uff_units(sets: list[dict], path: Path) -> None:
    """FEMError unless every units dataset 164 declares SI (units code 1, length and force factors 1)."""
    for s in sets:
        if s.get("type") != 164:
            continue
        code = int(s.get("units_code", 0))
        length, force = float(s.get("length", np.nan)), float(s.get("force", np.nan))
        if code != 1 or abs(length - 1.0) > 1e-9 or abs(force - 1.0) > 1e-9:
            raise FEMError(f"{path}: units dataset 164 declares units code {code} "
                           f"({str(s.get('units_description', '')).strip()!r}), length factor {length:g}, force "
                           f"factor {force:g}; expected SI (code 1, factors 1: m, N, kg) as structure.fem.units = SI")


def _align(dn, di, mn, mi, source):
    if mn is None or mi is None:
        raise FEMError(f"{source}: a mass matrix needs its DOF map")
    key = {(int(a), int(b)): k for k, (a, b) in enumerate(zip(mn, mi, strict=True))}
    try:
        return np.array([key[(int(a), int(b))] for a, b in zip(dn, di, strict=True)])
    except KeyError as exc:
        raise FEMError(f"{source}: DOF {exc} of the mode shapes is not in the mass matrix DOF map "
                       f"(DOF count mismatch)") from exc


# ------------------------------------------------------------------------------------------------------ ANSYS rst
def read_ansys_rst(path: str | os.PathLike) -> ModalSet:
    """Read a modal ANSYS binary result (.rst) with ``ansys-mapdl-reader`` (optional dependency).

    Mode shapes are taken as stored by MAPDL (mass-normalised by default for modal analyses); translational
    DOFs only (the example solid model has no rotational DOF).
    """
    try:
        from ansys.mapdl import reader as pymapdl_reader
    except ImportError as exc:
        raise FEMError(f"{path}: reading .rst needs the optional package ansys-mapdl-reader "
                       "(pip install -r requirements-ansys.txt)") from exc
    path = Path(path)
    if not path.is_file():
        raise FEMError(f"{path}: file not found")
    try:
        rst = pymapdl_reader.read_binary(str(path))
    except Exception as exc:  # noqa: BLE001
        raise FEMError(f"{path}: not a readable ANSYS result file: {exc}") from exc
    freq = np.asarray(rst.time_values, float)
    ids = np.asarray(rst.mesh.nnum).astype(int)
    xyz = np.asarray(rst.mesh.nodes)[:, :3]
    cols = []
    for k in range(freq.size):
        nnum, disp = rst.nodal_displacement(k)
        if not np.array_equal(np.asarray(nnum), ids):
            raise FEMError(f"{path}: result set {k + 1} lists a different node set")
        cols.append(np.asarray(disp)[:, :3].ravel())
    return ModalSet(ids, xyz, np.repeat(ids, 3), np.tile(np.arange(3), ids.size), freq, np.column_stack(cols),
                    np.ones(freq.size), None, None, str(path))


# -------------------------------------------------------------------------------------------- netCDF general format
def modal_dataset(ms: ModalSet, *, telescope: str = "") -> xr.Dataset:
    """The netCDF general format / ``modal.nc`` of a modal set (see the module docstring)."""
    dv = {
        "node_id": var(ms.node_ids.astype(np.int64), "node", "1", "FE node id"),
        "node_xyz": var(ms.node_xyz_m, ("node", "axis3"), "m", "node coordinates (x along altitude axis, z up)"),
        "dof_node": var(ms.dof_node.astype(np.int64), "dof", "1", "node id of each DOF"),
        "dof_index": var(ms.dof_index.astype(np.int64), "dof", "1", "DOF index 0..5 = ux, uy, uz, rx, ry, rz"),
        "frequency": var(ms.frequency_hz, "mode", "Hz", "natural frequency"),
        "mode_shape": var(ms.shapes, ("dof", "mode"), "kg-0.5",
                          "mass-normalised mode shape (m/sqrt(kg) translations, rad/sqrt(kg) rotations)"),
        "modal_mass": var(ms.modal_mass_kg if ms.modal_mass_kg is not None else np.ones(ms.n_modes), "mode", "kg",
                          "generalised mass of the stored shape"),
    }
    if ms.participation is not None:
        eff = ms.participation**2
        dv["participation"] = var(ms.participation, ("mode", "axis3"), "kg0.5",
                                  "participation factor Gamma = Phi^T M r for ground translation x, y, z")
        dv["effective_mass"] = var(eff, ("mode", "axis3"), "kg", "effective modal mass Gamma^2")
        dv["rigid_mass"] = var(ms.rigid_mass_kg, "axis3", "kg", "mass moving with a rigid ground translation r^T M r")
        dv["effective_mass_cumulative"] = var(np.cumsum(eff, axis=0) / ms.rigid_mass_kg, ("mode", "axis3"), "1",
                                              "cumulative effective mass / rigid mass")
    ds = xr.Dataset(dv, coords={"axis3": ("axis3", ["x", "y", "z"])})
    ds.attrs.update(node_groups=json.dumps(ms.groups, sort_keys=True), fe_source=str(ms.source), telescope=telescope)
    return ds


def modal_set_from_dataset(ds: xr.Dataset, *, source: str = "<dataset>") -> ModalSet:
    """Inverse of ``modal_dataset`` (validates the content)."""
    need = ["node_id", "node_xyz", "dof_node", "dof_index", "frequency", "mode_shape"]
    missing = [k for k in need if k not in ds]
    if missing:
        raise FEMError(f"{source}: general-format netCDF lacks variables {missing}")
    part = ds["participation"].values if "participation" in ds else None
    rigid = ds["rigid_mass"].values if "rigid_mass" in ds else None
    ms = ModalSet(ds["node_id"].values.astype(int), ds["node_xyz"].values, ds["dof_node"].values.astype(int),
                  ds["dof_index"].values.astype(int), ds["frequency"].values.astype(float),
                  ds["mode_shape"].values.astype(float),
                  ds["modal_mass"].values if "modal_mass" in ds else None, part, rigid, source)
    ms.groups = json.loads(ds.attrs.get("node_groups", "{}"))
    return ms


def read_general_netcdf(path: str | os.PathLike) -> ModalSet:
    """Read the netCDF general modal format."""
    path = Path(path)
    if not path.is_file():
        raise FEMError(f"{path}: file not found")
    try:
        with xr.open_dataset(path, engine="netcdf4") as ds:
            ds = ds.load()
    except Exception as exc:  # noqa: BLE001
        raise FEMError(f"{path}: not a readable netCDF file (truncated or corrupt?): {exc}") from exc
    return modal_set_from_dataset(ds, source=str(path))


def read_modal(path: str | os.PathLike, *, fmt: str, n_modes: int = 100, sigma_hz: float = 0.0) -> ModalSet:
    """Dispatch on ``fmt`` in {"matrix_market", "uff", "ansys_rst", "netcdf"}."""
    if fmt == "matrix_market":
        return read_matrix_market(path, n_modes, sigma_hz=sigma_hz)
    if fmt == "uff":
        return read_uff(path).subset(slice(0, n_modes))
    if fmt == "ansys_rst":
        return read_ansys_rst(path).subset(slice(0, n_modes))
    if fmt == "netcdf":
        return read_general_netcdf(path).subset(slice(0, n_modes))
    raise FEMError(f"unknown FE format {fmt!r}; expected matrix_market, uff, ansys_rst or netcdf")
