"""The shipped external-FEM example: an AT-class 1.8 m alt-az telescope FE model exported as UFF.

Not the parametric frame of :mod:`imod.structure.telescope`: another topology, built here node by node with the
beam elements of :mod:`imod.structure.beam`, solved once and shipped as the files a structural engineer would hand
over (``data/structure/example/``): ``EX.uff`` (datasets 15 nodes, 164 units SI, 55 normal modes mass-normalised,
6 DOF per free node; the clamped base nodes are in 15 but not in 55), ``EX.M.mtx`` + ``EX.dofs.csv`` (the mass
matrix: normalisation check and participation factors), ``EX.groups.json`` (node groups) and its I/O tables
``EX_{loads,mirrors,virtual_nodes,outputs}.csv``. Regenerate (deterministic)::

    python -m imod.structure.example data/structure/example

Geometry (x along the altitude axis, z up, tube pointing to azimuth +y at ``ALTITUDE_DEG``): the optical layout of
``data/optics/AT.yaml`` (1.8 m f/1.5 M1, M1-M2 2.58 m: ESO AT 1.8 m [ESO public AT page]; the rest of that file's
stated assumptions); the structure is an assumption of a compact AT-class mount: a clamped 6-leg steel pier
(base ring r 0.7 m at z 0, azimuth platform ring r 0.9 m at z 1.1 m), an A-frame fork to the altitude bearings at
z 2.2 m, a centerpiece ring (8 nodes, r 1.05 m), an M1 cell (8 spokes + ring r 0.95 m), M1 on 19 axial supports,
an M3 tower, 12 Serrurier struts to a 6-node top ring (r 0.35 m) and a 3-vane spider carrying the M2 unit.
Masses (assumptions): M1 450 kg (1.8 m Zerodur-class meniscus, lumped by area), M2 unit 40 kg, M3 10 kg,
centerpiece 8 x 60 kg, bearings/drives 2 x 250 kg, platform 6 x 300 kg, cell equipment 8 x 25 kg.

Result: 189 nodes (6 clamped), 1098 DOF, 9.37 t above the clamp; 40 modes 38.8-230.9 Hz (first: 38.81, 41.36,
56.33, 57.90 Hz), 95 / 91 / 66 % effective mass in x / y / z; EX.uff 0.70 MB, EX.M.mtx 0.28 MB. No modal data of
the ESO ATs is public: the range is an assumption scaled from this pipeline's UT frame (first mode 5.9 Hz for
~390 t moving mass) to a ~9 t, 1.8 m-class mount with short members (a few tens of Hz).
"""

from __future__ import annotations

import csv
import json
import sys
from pathlib import Path

import numpy as np
import scipy.io
import scipy.sparse as sp

from imod.structure.beam import DOF_NAMES, Frame, Section
from imod.structure.modal import modal_set_from_km

ALTITUDE_DEG = 50.0          #: the paper's altitude (Fig. 7), as the UT/AT configs
N_MODES = 40                 #: modes exported in the UFF
AXIS_HEIGHT_M = 2.2          #: altitude axis above the pier foot [m] (assumption)
M1_VERTEX_NODE = 1000        #: node id of the M1 vertex (same convention as imod.structure.telescope)
STEM = "EX"


def _ring(centre, e1, e2, radius, n, phase=0.0):
    return [centre + radius * (np.cos(phase + 2 * np.pi * k / n) * e1 + np.sin(phase + 2 * np.pi * k / n) * e2)
            for k in range(n)]


def _nearest(f: Frame, ids, p):
    return min(ids, key=lambda n: float(np.linalg.norm(f.xyz(n) - p)))


def _mount(f: Frame, g: dict, steel) -> None:
    """Clamped pier, azimuth platform, A-frame fork to the two altitude bearings 301 (+x), 302 (-x)."""
    z, x, y = np.array([0, 0, 1.0]), np.array([1.0, 0, 0]), np.array([0, 1.0, 0])
    base = [f.add_node(1 + k, p) for k, p in enumerate(_ring(np.zeros(3), x, y, 0.7, 6))]
    f.fixed.update(base)
    plat = [f.add_node(201 + k, p) for k, p in enumerate(_ring(1.1 * z, x, y, 0.9, 6))]
    hub = f.add_node(200, 1.1 * z)
    leg, ring = steel(0.30, 0.012), steel(0.35, 0.012)
    nid = 2000
    for k in range(6):
        f.add_beam(base[k], plat[k], leg, n_elements=3, first_new_id=nid, group="pier")
        f.add_beam(base[k], plat[(k + 1) % 6], leg, n_elements=3, first_new_id=nid + 2, group="pier")
        f.add_beam(plat[k], plat[(k + 1) % 6], ring, n_elements=2, first_new_id=nid + 4, group="azimuth")
        f.add_beam(hub, plat[k], ring, n_elements=1, group="azimuth")
        nid += 10
    b1, b2 = f.add_node(301, np.array([1.0, 0, AXIS_HEIGHT_M])), f.add_node(302, np.array([-1.0, 0, AXIS_HEIGHT_M]))
    arm = steel(0.40, 0.015)
    for b, feet in ((b1, (206, 202)), (b2, (203, 205))):
        for foot in feet:
            f.add_beam(foot, b, arm, n_elements=3, first_new_id=nid, group="fork")
            nid += 10
    f.add_beam(201, b1, arm, n_elements=2, first_new_id=nid, group="fork")
    f.add_beam(204, b2, arm, n_elements=2, first_new_id=nid + 10, group="fork")
    g.update(azimuth_platform=plat, fork=[301, 302], fixed=sorted(base))
    for n in plat:
        f.add_mass(n, 300.0, (20.0, 20.0, 20.0))
    for n in (b1, b2):
        f.add_mass(n, 250.0, (15.0, 15.0, 15.0))


def _tube(f: Frame, g: dict, steel) -> None:
    """Centerpiece, M1 cell and supports, M1, M3 tower, Serrurier struts, top ring, spider and M2 unit."""
    a = np.radians(ALTITUDE_DEG)
    t = np.array([0.0, np.cos(a), np.sin(a)])                 # tube axis (toward the sky)
    e1 = np.array([1.0, 0, 0])
    e2 = np.cross(t, e1)
    A = np.array([0, 0, AXIS_HEIGHT_M])
    cp = [f.add_node(401 + k, p) for k, p in enumerate(_ring(A, e1, e2, 1.05, 8))]
    cps, stub = steel(0.30, 0.012), steel(0.40, 0.03)
    nid = 3000
    for k in range(8):
        f.add_beam(cp[k], cp[(k + 1) % 8], cps, n_elements=2, first_new_id=nid, group="centerpiece")
        nid += 10
        f.add_mass(cp[k], 60.0, (5.0, 5.0, 5.0))
    f.add_beam(301, 401, stub, group="fork")
    f.add_beam(302, 405, stub, group="fork")
    c_cell = A - 0.55 * t
    cell_c = f.add_node(500, c_cell)
    cell = [f.add_node(501 + k, p) for k, p in enumerate(_ring(c_cell, e1, e2, 0.95, 8))]
    cellsec = steel(0.20, 0.008)
    spoke_nodes = [cell_c]
    for k in range(8):
        spoke_nodes += f.add_beam(cell_c, cell[k], cellsec, n_elements=3, first_new_id=510 + 10 * k,
                                  group="m1_cell")[1:-1]
        f.add_beam(cell[k], cell[(k + 1) % 8], cellsec, n_elements=1, group="m1_cell")
        f.add_beam(cell[k], cp[k], cps, n_elements=2, first_new_id=nid, group="m1_cell")
        f.add_beam(cell[k], cp[(k + 1) % 8], cps, n_elements=2, first_new_id=nid + 2, group="m1_cell")
        nid += 10
        f.add_mass(cell[k], 25.0, (1.0, 1.0, 1.0))
    # M1 (f/1.5 paraboloid, R = 5.4 m: data/optics/AT.yaml) 0.10 m above the cell grid, 1 + 6 + 12 nodes
    v = A - 0.45 * t
    m1 = [f.add_node(M1_VERTEX_NODE, v)]
    for ring, (r, n) in enumerate(((0.45, 6), (0.82, 12))):
        for k, p in enumerate(_ring(v, e1, e2, r, n, phase=np.pi / n)):
            m1.append(f.add_node(1101 + 100 * ring + k, p + (r**2 / (2 * 5.4)) * t))
    glass = Section.rectangle(0.25, 0.12, youngs_modulus_pa=90.3e9, density_kg_m3=10.0, poisson=0.243)
    support = steel(0.05, 0.008)
    inner, outer = m1[1:7], m1[7:]
    for k in range(6):
        f.add_beam(m1[0], inner[k], glass, group="m1_glass")
        f.add_beam(inner[k], inner[(k + 1) % 6], glass, group="m1_glass")
    for k in range(12):
        f.add_beam(outer[k], outer[(k + 1) % 12], glass, group="m1_glass")
        f.add_beam(outer[k], inner[k // 2], glass, group="m1_glass")
    for n in m1:
        f.add_beam(n, _nearest(f, spoke_nodes + cell, f.xyz(n) - 0.1 * t), support, group="m1_support")
    area = {0: 0.225**2, 1: (0.635**2 - 0.225**2) / 6, 2: (0.9**2 - 0.635**2) / 12}
    w = np.array([area[0]] + [area[1]] * 6 + [area[2]] * 12)
    w = w / w.sum()
    for n, wi in zip(m1, w, strict=True):
        f.add_mass(n, 450.0 * wi, (0.5, 0.5, 0.5))
    # M3 tower from the cell centre to the altitude axis, M3 on 3 nodes around the tower top
    top3 = f.add_node(600, A)
    f.add_beam(cell_c, top3, steel(0.20, 0.01), n_elements=3, first_new_id=610, group="m3_tower")
    m3 = [f.add_node(601 + k, p) for k, p in enumerate(_ring(A, e1, e2, 0.07, 3))]
    for n in m3:
        f.add_beam(top3, n, steel(0.06, 0.01), group="m3_tower")
        f.add_mass(n, 10.0 / 3, (0.01, 0.01, 0.01))
    # Serrurier struts: each top-ring node to its two nearest centerpiece nodes; 3-vane spider to the M2 hub
    m2v = v + 2.58 * t
    top = [f.add_node(701 + k, p) for k, p in enumerate(_ring(m2v + 0.10 * t, e1, e2, 0.35, 6))]
    strut, tr = steel(0.10, 0.005), steel(0.12, 0.006)
    serr = []
    for k in range(6):
        f.add_beam(top[k], top[(k + 1) % 6], tr, group="top_ring")
        f.add_mass(top[k], 8.0, (0.2, 0.2, 0.2))
        ang = 2 * np.pi * k / 6
        for d in (-0.5, 0.5):
            c = min(range(8), key=lambda i, d=d: abs(np.angle(np.exp(1j * (2 * np.pi * i / 8 - ang - d)))))
            serr += f.add_beam(cp[c], top[k], strut, n_elements=4, first_new_id=nid, group="serrurier")[1:-1]
            nid += 10
    hub = f.add_node(800, m2v + 0.05 * t)
    vane = Section.rectangle(0.01, 0.12)
    for k in (0, 2, 4):
        f.add_beam(top[k], hub, vane, n_elements=3, first_new_id=nid, group="spider")
        nid += 10
    f.add_mass(hub, 30.0, (0.3, 0.3, 0.3))
    m2 = [f.add_node(801 + k, p) for k, p in enumerate(_ring(m2v, e1, e2, 0.06, 3))]
    for n in m2:
        f.add_beam(hub, n, steel(0.05, 0.01), group="spider")
        f.add_mass(n, 10.0 / 3, (0.01, 0.01, 0.01))
    g.update(centerpiece=cp, M1=m1, M1_cell=[cell_c] + cell, M3=m3, M2=m2, top_ring=top, serrurier=serr,
             top_unit=top + [800] + m2, tube=cp + serr)


def build_example_frame() -> tuple[Frame, dict[str, list[int]]]:
    """The example telescope's FE model (module docstring) and its node groups.

    Returns
    -------
    frame : Frame
        Nodes [m], beam elements, lumped masses [kg], clamped base nodes.
    groups : dict of str -> list of int
        Named node lists (the groups of :mod:`imod.structure.telescope`, plus ``fixed``).
    """
    f, g = Frame(), {}

    def steel(d, wall):
        return Section.tube(d, wall)

    _mount(f, g, steel)
    _tube(f, g, steel)
    return f, g


def _write_uff(ms, node_ids, xyz, path: Path) -> None:
    import pyuff

    if path.exists():
        path.unlink()
    u = pyuff.UFF(str(path))
    n = len(node_ids)
    u.write_sets(pyuff.prepare_15(node_nums=np.asarray(node_ids), def_cs=np.zeros(n, int), disp_cs=np.zeros(n, int),
                                  color=np.ones(n, int), x=xyz[:, 0], y=xyz[:, 1], z=xyz[:, 2]), mode="add")
    u.write_sets(pyuff.prepare_164(units_code=1, units_description="SI: meter (newton)", temp_mode=2, length=1.0,
                                   force=1.0, temp=1.0, temp_offset=273.15), mode="add")
    free = np.unique(ms.dof_node)
    free = np.array([nd for nd in node_ids if nd in set(free.tolist())])
    idx = {nd: i for i, nd in enumerate(free)}
    rows = np.array([idx[nd] for nd in ms.dof_node])
    for k in range(ms.n_modes):
        r = np.zeros((free.size, 6))
        r[rows, ms.dof_index] = ms.shapes[:, k]
        u.write_sets(pyuff.prepare_55(model_type=1, analysis_type=2, data_ch=2, spec_data_type=8, data_type=2,
                                      n_data_per_node=6, node_nums=free, load_case=1, mode_n=k + 1,
                                      freq=float(ms.frequency_hz[k]), modal_m=1.0, modal_damp_vis=0.0,
                                      modal_damp_his=0.0, r1=r[:, 0], r2=r[:, 1], r3=r[:, 2], r4=r[:, 3],
                                      r5=r[:, 4], r6=r[:, 5]), mode="add")


def _write_csv(path: Path, header: list[str], rows, comments: list[str]) -> None:
    with path.open("w", newline="") as fh:
        for c in comments:
            fh.write(f"# {c}\n")
        w = csv.writer(fh)
        w.writerow(header)
        w.writerows(rows)


def _tables(out: Path, g: dict) -> None:
    head = [f"I/O tables of the external-FEM example ({STEM}.uff, imod.structure.example); node ids of that model."]
    m1 = g["M1"]
    w1 = [0.225**2] + [(0.635**2 - 0.225**2) / 6] * 6 + [(0.9**2 - 0.635**2) / 12] * 12
    rows = [("M1", n, f"{wi / sum(w1):.8f}") for n, wi in zip(m1, w1, strict=True)]
    rows += [("M2", n, 1.0) for n in g["M2"]] + [("M3", n, 1.0) for n in g["M3"]]
    rows += [("M4", 302, 1.0), ("M5", 201, 1.0), ("M6", 204, 1.0), ("M7", "ground", 0), ("M8", "ground", 0)]
    _write_csv(out / f"{STEM}_mirrors.csv", ["mirror", "node_id", "weight"], rows, head + [
        "Best-fit rigid-body motion of each mirror (M1 weights: area); one node = rigid attachment (6 DOF):",
        "M4 on the -x altitude bearing, M5/M6 on the azimuth platform; M7, M8 on the foundation (assumptions)."])
    sets = {"M1": m1, "M3_tower": [610, 611, 600], "tube": g["serrurier"], "top_unit": g["top_unit"]}
    rows = []
    for name, ids in sets.items():
        wts = np.array(w1) / sum(w1) if name == "M1" else np.full(len(ids), 1.0 / len(ids))
        rows += [(name, n, "uy", f"{wi:.8f}") for n, wi in zip(ids, wts, strict=True)]
    _write_csv(out / f"{STEM}_loads.csv", ["load_set", "node_id", "dof", "weight"], rows, head + [
        "Wind load sets (total drag force of each set along +y, split by the weights; sum 1 per set)."])
    rows = [("top_ring_centre", n, 1.0) for n in g["top_ring"]] + [("centerpiece_centre", n, 1.0)
                                                                    for n in g["centerpiece"]]
    _write_csv(out / f"{STEM}_virtual_nodes.csv", ["virtual_node", "node_id", "weight"], rows, head + [
        "RBE3-like virtual nodes: weighted least-squares rigid-body fit of the translations of the nodes."])
    rows = [("top_ring_centre_ux", "top_ring_centre", "ux"), ("top_ring_centre_uy", "top_ring_centre", "uy"),
            ("centerpiece_centre_rx", "centerpiece_centre", "rx"), ("M3_tower_top_uy", 600, "uy"),
            ("bearing_plus_x_uy", 301, "uy")]
    _write_csv(out / f"{STEM}_outputs.csv", ["output", "source", "dof"], rows, head + [
        "Extra outputs (after the 48 mirror DOF): a node id or a virtual node name, and a DOF."])


def write_example(out: str | Path, *, n_modes: int = N_MODES) -> dict:
    """Build, solve and export the example (module docstring) into directory ``out``.

    Parameters
    ----------
    out : str or Path
        Output directory (``data/structure/example``).
    n_modes : int
        Modes exported in the UFF.

    Returns
    -------
    dict
        ``frequency_hz`` (n_modes,) [Hz], ``n_nodes``, ``n_dof``, ``mass_kg`` (total, free part) and the paths.
    """
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    frame, groups = build_example_frame()
    K, M, dof_node, dof_index = frame.assemble()
    xyz = np.array(frame.coords)
    ms = modal_set_from_km(K, M, dof_node, dof_index, np.array(frame.node_ids), xyz, n_modes, source="example")
    _write_uff(ms, frame.node_ids, xyz, out / f"{STEM}.uff")
    with (out / f"{STEM}.M.mtx").open("wb") as fh:
        scipy.io.mmwrite(fh, sp.coo_matrix(M), symmetry="symmetric", precision=12,
                         comment="imod.structure.example mass matrix, SI units (kg, kg m, kg m2)")
    _write_csv(out / f"{STEM}.dofs.csv", ["row", "node_id", "dof"],
               [(i, int(n), DOF_NAMES[d]) for i, (n, d) in enumerate(zip(dof_node, dof_index, strict=True))], [])
    (out / f"{STEM}.groups.json").write_text(json.dumps(groups, indent=1, sort_keys=True) + "\n")
    _tables(out, groups)
    return {"frequency_hz": ms.frequency_hz, "n_nodes": len(frame.node_ids), "n_dof": int(K.shape[0]),
            "mass_kg": frame.total_mass_kg()}


if __name__ == "__main__":
    info = write_example(sys.argv[1] if len(sys.argv) > 1 else "data/structure/example")
    print(f"{info['n_nodes']} nodes, {info['n_dof']} DOF, {info['mass_kg']:.0f} kg; modes "
          f"{np.round(info['frequency_hz'][:8], 2).tolist()} ... {info['frequency_hz'][-1]:.1f} Hz")
