"""Structure → LOM frame transformation (imod.integrated.frames), UT and AT.

Structure motions are built here from rigid displacement fields of the structure's own nodes, fitted with
imod.structure.smi.rigid_fit_matrix exactly as the plant outputs are; optical responses come from the LOM
(imod.optics.lom.sensitivity_matrix) and from direct ray traces. Expected numbers come from first-order optics
(focal lengths, wavefront tilt theta*D/4, path changes), not from the transform under test.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
import yaml

from imod.integrated.frames import (
    FrameError,
    frame_mapping,
    mirror_motion_labels,
    structure_geometry,
    structure_to_lom,
    tiptilt_actuator_columns,
)
from imod.optics.analysis import (
    adjust_curvature,
    beam_state,
    focal_length,
    launch,
    nominal_reference,
    pupil_samples,
    zernike_projector,
)
from imod.optics.lom import sensitivity_matrix
from imod.optics.prescription import load_train
from imod.optics.raytrace import to_plane, trace
from imod.structure.params import StructureModel
from imod.structure.smi import MIRRORS, read_table, rigid_fit_matrix
from imod.structure.telescope import build_telescope_frame

ROOT = Path(__file__).resolve().parents[2]
RAYS_ACROSS = 12          # small pupil grid: first-order quantities converge far faster than the tolerances
THETA = 1e-7              # rad, small rotation (the LOM's rotation step)
DELTA = 1e-6              # m, small translation (the LOM's translation step)
EX, EZ, ZERO = np.array([1.0, 0, 0]), np.array([0, 0, 1.0]), np.zeros(3)


class Tel:
    """Everything one telescope's checks need (built once per module)."""

    def __init__(self, kind: str):
        cfg = yaml.safe_load((ROOT / "config/config.yaml").read_text())["telescopes"][kind]
        st = cfg["structure"]
        self.kind, self.model, self.alt = kind, st["model"], math.radians(st["altitude_deg"])
        self.tube_axis = np.array([0.0, math.cos(self.alt), math.sin(self.alt)])   # telescope.py docstring
        table = ROOT / st["tables"]["mirrors"]
        self.geo = structure_geometry(StructureModel.from_config(st["model"]), st["altitude_deg"], table,
                                      name=f"{kind} structure")
        self.frame, _ = build_telescope_frame(StructureModel.from_config(st["model"]), st["altitude_deg"])
        self.rows = read_table(table, ["mirror", "node_id", "weight"])
        self.train, _ = adjust_curvature(load_train(ROOT / f"data/optics/{kind}.yaml"))
        lom = sensitivity_matrix(self.train, rays_across=RAYS_ACROSS, zernike_terms=4, translation_step_m=DELTA,
                                 rotation_step_rad=THETA, linearity=False)
        self.S, self.states, self.perts = lom["sensitivity"], lom["state_labels"], lom["perturbation_labels"]
        self.T = structure_to_lom(self.train, self.geo, perturbation_labels=self.perts)
        self.map = frame_mapping(self.train, self.geo)
        self.x, self.y = pupil_samples(self.train, RAYS_ACROSS)
        self.ref = nominal_reference(self.train, self.x, self.y)
        self.proj = zernike_projector(self.ref, self.x, self.y, 4)
        self.s0 = beam_state(self.train, self.train.surfaces, self.ref, self.x, self.y, self.proj)

    def motion(self, mirrors, t=ZERO, theta=ZERO, pivot=ZERO) -> np.ndarray:
        """48 plant mirror outputs of the rigid displacement u(p) = t + theta x (p - pivot) of ``mirrors``."""
        y = np.zeros(48)
        for k, m in enumerate(MIRRORS):
            sel = [r for r in self.rows if r["mirror"] == m and r["node_id"].lower() != "ground"]
            if m not in mirrors or not sel:
                continue
            p = np.array([self.frame.xyz(int(r["node_id"])) for r in sel])
            u = t + np.cross(theta, p - pivot)
            y[6 * k:6 * k + 6] = (np.r_[u[0], theta] if len(sel) == 1
                                  else rigid_fit_matrix(p, np.array([float(r["weight"]) for r in sel])) @ u.ravel())
        return y

    def response(self, y) -> dict:
        return dict(zip(self.states, self.S @ (self.T @ y), strict=True))

    def local(self, y, element) -> np.ndarray:
        i = self.perts.index(f"{element}_tx")
        return (self.T @ y)[i:i + 6]


@pytest.fixture(scope="module", params=["UT", "AT"])
def tel(request):
    return Tel(request.param)


@pytest.fixture(scope="module")
def ut():
    return Tel("UT")


def _rx(angle):
    c, s = math.cos(angle), math.sin(angle)
    return np.array([[1, 0, 0], [0, c, -s], [0, s, c]])


def test_blocks_are_proper_rotations_plus_lever_coupling(tel):
    labels = mirror_motion_labels()
    assert labels[:6] == ["M1_tx", "M1_ty", "M1_tz", "M1_rx", "M1_ry", "M1_rz"] and len(labels) == 48
    for R in (tel.map.rotation_tube, tel.map.rotation_fork):
        np.testing.assert_allclose(R @ R.T, np.eye(3), atol=1e-12)
        assert np.linalg.det(R) == pytest.approx(1.0, abs=1e-12)
    for m in tel.train.perturbed:
        r = slice(tel.perts.index(f"{m}_tx"), tel.perts.index(f"{m}_tx") + 6)
        if f"{m}_tx" not in labels:          # a perturbed mirror the structure does not carry (UT M10, Coude room)
            np.testing.assert_array_equal(tel.T[r], 0.0)
            continue
        c = slice(labels.index(f"{m}_tx"), labels.index(f"{m}_tx") + 6)
        B = tel.T[r, c]
        Qt = B[3:, 3:]
        np.testing.assert_allclose(Qt @ Qt.T, np.eye(3), atol=1e-12)
        assert np.linalg.det(Qt) == pytest.approx(1.0, abs=1e-12)
        np.testing.assert_array_equal(B[3:, :3], 0.0)               # a translation never rotates the mirror
        np.testing.assert_allclose(B[:3, :3], Qt, atol=1e-15)
        # lever coupling: Q^T (-[d]x) Q is antisymmetric with |d| = the lever arm
        K = B[:3, 3:] @ Qt.T
        np.testing.assert_allclose(K, -K.T, atol=1e-12)
        d = np.array([K[2, 1], K[0, 2], K[1, 0]])
        assert np.linalg.norm(d) == pytest.approx(np.linalg.norm(tel.map.lever_arms_m[m]), abs=1e-12)
        # the rest of the row block is zero (a mirror is moved only by its own structure outputs)
        rest = np.delete(tel.T[r], np.arange(c.start, c.stop), axis=1)
        np.testing.assert_array_equal(rest, 0.0)


def test_frame_derivation_matches_the_documented_axes(tel):
    q1 = tel.map.local_axes["M1"]
    np.testing.assert_allclose(q1[:, 2], tel.tube_axis, atol=1e-12)        # M1 vertex normal = tube axis (sky)
    # Nasmyth beam (after M3) runs along the altitude axis toward the bearing carrying M4 (node 302 at -x)
    k3 = tel.map.rotation_tube @ tel.train.frames[tel.train.index("M3")][2]
    np.testing.assert_allclose(k3, -EX, atol=1e-12)
    np.testing.assert_allclose(tel.map.rotation_fork @ -tel.train.pupil_direction, EZ, atol=1e-12)
    # the tracer's layout is the zenith-pointed telescope: tube frame = fork frame tilted about +x by a - 90 deg
    np.testing.assert_allclose(tel.map.rotation_tube, _rx(tel.alt - math.pi / 2) @ tel.map.rotation_fork,
                               atol=1e-12)
    assert all(tel.map.mounts[m] == "tube" for m in ("M1", "M2", "M3"))
    assert all(tel.map.mounts[m] == "fork" for m in tel.train.perturbed[3:])


def test_vertices_and_fork_lever_arms(tel):
    """Optical vertices placed with the explicit mapping (fork: 180 deg about the vertical, tracer x -> -x;
    tube: that tilted by a - 90 deg about +x), anchored at node 1000; rotating each fork mirror's attachment node
    about its optical vertex must leave the vertex fixed (zero LOM translation)."""
    fork = np.diag([-1.0, -1.0, 1.0])
    tube = _rx(tel.alt - math.pi / 2) @ fork
    s = {e.name: e for e in tel.train.surfaces}
    p1, p3 = s["M1"].origin_m, s["M3"].origin_m
    anchor3 = tel.frame.xyz(1000) + tube @ (p3 - p1)
    for m in tel.train.perturbed:
        expect = (tel.frame.xyz(1000) + tube @ (s[m].origin_m - p1) if m in ("M1", "M2", "M3")
                  else anchor3 + fork @ (s[m].origin_m - p3))
        np.testing.assert_allclose(tel.map.vertices_m[m], expect, atol=1e-9)
    for m in ("M4", "M5", "M6"):
        for axis in np.eye(3):
            loc = tel.local(tel.motion([m], theta=THETA * axis, pivot=tel.map.vertices_m[m]), m)
            np.testing.assert_allclose(loc[:3], 0.0, atol=1e-12 * THETA)
            assert np.linalg.norm(loc[3:]) == pytest.approx(THETA, rel=1e-12)


def test_m1_piston_along_tube_axis(tel):
    y = tel.motion(["M1"], t=DELTA * tel.tube_axis)                          # toward the sky
    np.testing.assert_allclose(tel.local(y, "M1") / DELTA, [0, 0, 1, 0, 0, 0], atol=1e-12)
    # pupil-mean piston of an axially moved paraboloid: -delta <1 + cos 2i> = -delta <8 f^2 / (4 f^2 + r^2)>
    f = 0.5 / tel.train.surfaces[0].curvature_1_per_m
    R, eps = tel.train.pupil_diameter_m / 2, tel.train.obscuration_ratio
    mean = 8 * f**2 * math.log((4 * f**2 + R**2) / (4 * f**2 + (eps * R) ** 2)) / (R**2 * (1 - eps**2))
    z1 = tel.response(y)["Z1"] / DELTA
    assert z1 == pytest.approx(-mean, rel=1e-3)
    assert z1 == pytest.approx(-2.0, rel=0.015)                              # the LOM's documented Z1 = -2 tz
    # chief ray (normal incidence at the vertex): exactly -2 delta, traced through the perturbed train
    pert = tel.T @ y
    moved = tel.train.perturbed_surfaces({e: pert[6 * i:6 * i + 6] for i, e in enumerate(tel.train.perturbed)})
    zero = np.zeros(1)
    opl = []
    for surfs in (tel.train.surfaces, moved):
        tc = trace(surfs, *launch(tel.train, zero, zero))
        t_pl, _ = to_plane(tc.position_m, tc.direction, tel.ref.plane_origin_m, tel.ref.normal)
        opl.append(tc.opl_m[0] + t_pl[0])
    assert (opl[1] - opl[0]) / DELTA == pytest.approx(-2.0, rel=1e-6)


def test_tube_rotation_is_a_pointing_change(tel):
    """Rigid rotation of M1-M3 about the Nasmyth beam line (parallel to the altitude axis x through the optical
    M3 vertex): pure pointing. The star appears rotated by +theta about the tracer's +x (structure +x is the
    tracer's -x: the Nasmyth beam leaves along tracer +x toward the -x bearing), i.e. a wavefront OPD
    +theta*y at the entrance pupil, field (0, +theta)."""
    m3 = tel.train.surfaces[tel.train.index("M3")].origin_m - tel.train.surfaces[0].origin_m
    pivot = tel.frame.xyz(1000) + float(m3 @ EZ) * tel.tube_axis              # optics M1->M3 along the tube
    y = tel.motion(["M1", "M2", "M3"], theta=THETA * EX, pivot=pivot)
    got = tel.response(y)
    rad = tel.train.pupil_diameter_m / 2
    z_exp = tel.proj @ (THETA * rad * tel.y)                                  # Zernikes of OPD = theta * y
    tilt = math.hypot(got["Z2"], got["Z3"])
    assert tilt == pytest.approx(THETA * tel.train.pupil_diameter_m / 4, rel=1e-3)
    np.testing.assert_allclose([got["Z2"], got["Z3"]], z_exp[1:3], atol=1e-3 * tilt)
    if tel.kind == "UT":
        star = dict(zip(tel.states, beam_state(tel.train, tel.train.surfaces, tel.ref, tel.x, tel.y, tel.proj,
                                               field_rad=(0.0, THETA)) - tel.s0, strict=True))
        for focus in ("nasmyth_focus", "coude_focus"):
            shift = np.array([got[f"dX_{focus}"], got[f"dY_{focus}"]])
            expect = np.array([star[f"dX_{focus}"], star[f"dY_{focus}"]])
            np.testing.assert_allclose(shift, expect, atol=1e-4 * np.linalg.norm(expect))
            assert np.linalg.norm(shift) == pytest.approx(focal_length(tel.train, focus) * THETA, rel=1e-3)
        # about the structure's own altitude axis the tube also translates: the 2.4 m (optics) vs 2.0 m
        # (structure) M3 height offsets the Nasmyth line from the axis, adding 0.4 m * theta at the focus
        y2 = tel.motion(["M1", "M2", "M3"], theta=THETA * EX, pivot=tel.geo.altitude_axis_point_m)
        got2 = tel.response(y2)
        offset = float(m3 @ EZ) - tel.model["m1_below_axis_m"]
        extra = np.hypot(got2["dX_nasmyth_focus"] - got["dX_nasmyth_focus"],
                         got2["dY_nasmyth_focus"] - got["dY_nasmyth_focus"])
        assert extra == pytest.approx(abs(offset) * THETA, rel=1e-3)


def test_m1_tilt_about_its_vertex(tel):
    """Rotation of M1 about its vertex (node 1000) and the structure x axis: the node-centroid fit has a
    translation theta x (p_c - p_vertex) that the lever arm must cancel; the beam turns by 2 theta."""
    y = tel.motion(["M1"], theta=THETA * EX, pivot=tel.frame.xyz(1000))
    assert np.linalg.norm(y[:3]) > 0.01 * THETA                               # centroid is off the vertex
    loc = tel.local(y, "M1")
    np.testing.assert_allclose(loc[:3], 0.0, atol=1e-12 * THETA)
    np.testing.assert_allclose(loc[3:], [-THETA, 0, 0], atol=1e-12 * THETA)   # M1 local x = structure -x
    got = tel.response(y)
    ref = tel.response(tel.motion(["M1", "M2", "M3"], theta=THETA * EX, pivot=tel.geo.altitude_axis_point_m))
    tilt = math.hypot(got["Z2"], got["Z3"])
    # first-order optics: M1 tilt theta = pointing 2 theta; the full-aperture tilt of the real (decentred)
    # beam on M2 differs by ~1 % (linear decentre aberrations), hence 2 %
    assert tilt == pytest.approx(2 * THETA * tel.train.pupil_diameter_m / 4, rel=0.02)
    assert got["Z3"] / ref["Z3"] == pytest.approx(2.0, rel=0.02)              # same sense as the pointing
    if tel.kind == "UT":
        shift = math.hypot(got["dX_nasmyth_focus"], got["dY_nasmyth_focus"])
        assert shift == pytest.approx(2 * THETA * focal_length(tel.train, "nasmyth_focus"), rel=0.02)


def test_path_change_of_translations_along_the_nasmyth_beam(tel):
    """Geometric path: the tube moved by delta along the Nasmyth beam (structure -x) shortens the M3->M4 leg by
    delta; M4 moved the same way lengthens it by delta; M4 moved vertically slides in its own plane (zero)."""
    z1 = tel.response(tel.motion(["M1", "M2", "M3"], t=-DELTA * EX))["Z1"] / DELTA
    assert z1 == pytest.approx(-1.0, rel=1e-3)        # UT: cone cosine of the f/15 beam, 1 - 3e-4
    z1 = tel.response(tel.motion(["M4"], t=-DELTA * EX))["Z1"] / DELTA
    assert z1 == pytest.approx(1.0, rel=1e-3)
    up = tel.response(tel.motion(["M4"], t=DELTA * EZ))
    assert max(abs(v) for v in up.values()) < 1e-9 * DELTA


def test_ground_absent_and_extra_outputs(tel):
    labels = mirror_motion_labels()
    absent = [m for m in MIRRORS if m not in tel.train.perturbed]
    assert absent == ([] if tel.kind == "UT" else ["M8"])
    for m in absent:                                                          # AT M8: zero columns
        np.testing.assert_array_equal(tel.T[:, labels.index(f"{m}_tx"):labels.index(f"{m}_tx") + 6], 0.0)
    for m in ("M7", "M8"):
        if m in tel.train.perturbed:                                          # ground: no lever arm
            np.testing.assert_array_equal(tel.map.lever_arms_m[m], 0.0)
    extra = [*labels, "M1_piston_virtual", "top_ring_ty"]
    T2 = structure_to_lom(tel.train, tel.geo, perturbation_labels=tel.perts, structure_outputs=extra)
    np.testing.assert_array_equal(T2[:, :48], tel.T)
    np.testing.assert_array_equal(T2[:, 48:], 0.0)


def test_geometry_disagreements_are_reported_and_bounded(ut):
    d = {x["quantity"]: x for x in ut.map.disagreements}
    s = {e.name: e.origin_m - ut.train.surfaces[0].origin_m for e in ut.train.surfaces}
    m = ut.model
    # config: structure M3 2.0 m above M1 (axis 2.0 m) vs optics 2.4 m; M2 surface nodes 0.05 m below the
    # 12.4 m hub (telescope.py) = 12.35 m vs optics 12.39668 m
    assert d["M1 vertex to M3 along the tube axis"]["difference"] == pytest.approx(
        m["m3_above_m1_m"] - s["M3"][2], abs=1e-9)
    assert d["Nasmyth beam (M3 vertex) distance from the altitude axis"]["structure"] == pytest.approx(
        abs(s["M3"][2] - m["m1_below_axis_m"]), abs=1e-9)
    assert d["M1 vertex to M2 along the tube axis"]["difference"] == pytest.approx(
        m["m2_above_m1_m"] - 0.05 - s["M2"][2], abs=1e-9)
    assert abs(d["M1 vertex to M3 along the tube axis"]["difference"]) > 0.3      # the 0.4 m UT disagreement
    with pytest.raises(FrameError, match="M1 vertex to M3"):
        frame_mapping(ut.train, ut.geo, position_tolerance_m=0.3)
    with pytest.raises(ValueError, match="position_tolerance_m"):
        frame_mapping(ut.train, ut.geo, position_tolerance_m=-1.0)
    with pytest.raises(ValueError, match="perturbation_labels"):
        structure_to_lom(ut.train, ut.geo, perturbation_labels=["M1_tq"])


def test_tiptilt_actuator_columns(tel):
    cols = tiptilt_actuator_columns(tel.perts, tel.kind)
    mirror = {"UT": "M2", "AT": "M6"}[tel.kind]
    assert [tel.perts[i] for i in cols] == [f"{mirror}_rx", f"{mirror}_ry"]
    if tel.kind == "AT":
        # flat at 45 deg in the 80 mm beam (1.8 m / 22.5, docs/physics.md §4.2): rotation about the in-plane local x
        # turns the beam by 2 theta cos 45, about y by 2 theta; exit-pupil tilt = beam angle * d / 4
        rows = [tel.states.index("Z2"), tel.states.index("Z3")]
        G = np.abs(tel.S[np.ix_(rows, cols)])
        d = tel.train.pupil_diameter_m / 22.5
        np.testing.assert_allclose(np.diag(G), [2 * math.cos(math.pi / 4) * d / 4, 2 * d / 4], rtol=1e-4)
        assert G[0, 1] < 1e-6 * G[1, 1] and G[1, 0] < 1e-6 * G[0, 0]
    else:
        # M2 tilt theta turns the beam by 2 theta at M2; focus q = 16.694 m after M2 (UT.yaml), relayed by M5
        # with magnification 376/120 to the Coude focus (first order; ~1 % decentre aberration: 2 %)
        rows = [tel.states.index("dX_coude_focus"), tel.states.index("dY_coude_focus")]
        G = tel.S[np.ix_(rows, cols)]
        tr = tel.train
        q = (np.linalg.norm(tr.surfaces[tr.index("M3")].origin_m - tr.surfaces[tr.index("M2")].origin_m)
             + tr.outputs["nasmyth_focus"]["distance_m"])
        mag = focal_length(tel.train, "coude_focus") / focal_length(tel.train, "nasmyth_focus")
        np.testing.assert_allclose(np.sort(np.abs(np.linalg.svd(G, compute_uv=False))), [2 * q * mag] * 2,
                                   rtol=0.02)
    with pytest.raises(ValueError, match="telescope_kind"):
        tiptilt_actuator_columns(tel.perts, "SID")
    with pytest.raises(ValueError, match="M2_rx"):
        tiptilt_actuator_columns(["M1_rx"], "UT")


def test_mirror_outputs_are_only_rigid_body_motions():
    """Plant outputs like the UT's M3_tower_top_uy (a tower displacement) are not mirror motions: the structure's
    mirror port is the 48 M1..M8 rigid-body motions."""
    from imod.integrated.frames import mirror_outputs

    outs = mirror_motion_labels() + ["M3_tower_top_uy", "top_ring_centre_ux", "M10_rx", "Mx_tx", "M2_rotx"]
    assert mirror_outputs(outs) == mirror_motion_labels() + ["M10_rx"]
