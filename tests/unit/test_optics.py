"""Optics: Zernike conventions, ray tracing against analytic optics and an independent Fermat-path calculation,
UT focal lengths, polarization against direct Fresnel coefficients, prescription errors, pupil fields, LOM."""

from pathlib import Path

import numpy as np
import pytest
import yaml

from imod.optics import analysis as A
from imod.optics.lom import lom_dataset, sensitivity_matrix
from imod.optics.polarization import (
    fresnel_coefficients,
    prt_matrix,
    refractive_index,
    retardance_diattenuation,
    system_prt,
)
from imod.optics.prescription import PrescriptionError, load_train
from imod.optics.pupil import flat_top_field, pupil_field_dataset
from imod.optics.raytrace import RayMissError, Surface, to_plane, to_sphere, trace
from imod.optics.zernike import noll_to_nm, zernike, zernike_basis, zernike_fit
from imod.telescope import OpticsSettings, Telescope

ROOT = Path(__file__).resolve().parents[2]
UT = ROOT / "data/optics/UT.yaml"


@pytest.fixture(scope="module")
def ut():
    return A.adjust_curvature(load_train(UT))[0]


# ---------------------------------------------------------------- Zernike (Noll 1976)
def test_noll_indices():
    table = {1: (0, 0), 2: (1, 1), 3: (1, -1), 4: (2, 0), 5: (2, -2), 6: (2, 2), 7: (3, -1), 8: (3, 1),
             9: (3, -3), 10: (3, 3), 11: (4, 0), 22: (6, 0), 37: (8, 0)}
    for j, nm in table.items():
        assert noll_to_nm(j) == nm


def test_noll_normalisation_and_orthogonality():
    # Gauss-Legendre in r (exact for polynomials) x uniform in theta (exact for trig up to order < n_theta)
    nr, nt = 40, 80
    xr, wr = np.polynomial.legendre.leggauss(nr)
    r = (xr + 1) / 2
    wr = wr / 2
    th = np.arange(nt) * 2 * np.pi / nt
    rr, tt = np.meshgrid(r, th, indexing="ij")
    w = (wr[:, None] * rr * (2 * np.pi / nt)).ravel()
    b = zernike_basis(37, (rr * np.cos(tt)).ravel(), (rr * np.sin(tt)).ravel())
    gram = (b * w[:, None]).T @ b / np.pi
    assert np.allclose(gram, np.eye(37), atol=1e-10)
    assert zernike(4, np.array([1.0]), np.array([0.0]))[0] == pytest.approx(np.sqrt(3))


def test_zernike_fit_recovers_injected_aberrations():
    rng = np.random.default_rng(1)
    coef = rng.normal(size=37) * 1e-7
    g = np.linspace(-1, 1, 81)
    x, y = np.meshgrid(g, g)
    keep = np.hypot(x, y) <= 1
    x, y = x[keep], y[keep]
    data = zernike_basis(37, x, y) @ coef
    assert np.allclose(zernike_fit(x, y, data, 37), coef, rtol=0, atol=1e-18)


# ---------------------------------------------------------------- ray tracing
def test_paraboloid_focuses_collimated_beam_exactly():
    f = 2.0
    s = Surface("P", "conic", 1 / (2 * f), -1.0, np.zeros(3), np.eye(3))
    g = np.linspace(-0.4, 0.4, 21)
    x, y = np.meshgrid(g, g)
    p0 = np.stack([x.ravel(), y.ravel(), np.full(x.size, 5.0)], axis=1)
    d0 = np.tile([0.0, 0.0, -1.0], (x.size, 1))
    tr = trace([s], p0, d0)
    # all rays pass through (0, 0, f) with equal path length to it (Fermat)
    to_f = np.array([0, 0, f]) - tr.position_m
    cross = np.cross(tr.direction, to_f)
    assert np.abs(cross).max() < 1e-12
    total = tr.opl_m + np.linalg.norm(to_f, axis=1)
    assert np.ptp(total) < 1e-12


def test_cylinder_focuses_to_a_line():
    f = 1.5
    s = Surface("C", "cylinder", 1 / (2 * f), 0.0, np.zeros(3), np.eye(3))  # power along local y only
    g = np.linspace(-0.05, 0.05, 11)
    x, y = np.meshgrid(g, g)
    p0 = np.stack([x.ravel(), y.ravel(), np.full(x.size, 1.0)], axis=1)
    d0 = np.tile([0.0, 0.0, -1.0], (x.size, 1))
    tr = trace([s], p0, d0)
    assert np.allclose(tr.direction[:, 0], 0.0, atol=1e-15)  # no power along x
    # paraxial rays cross y = 0 at the (circular-cylinder) focus R/2, up to spherical aberration ~ y^2 / (4 R)
    t = -tr.position_m[:, 1] / np.where(tr.direction[:, 1] == 0, np.inf, tr.direction[:, 1])
    z_cross = tr.position_m[:, 2] + t * tr.direction[:, 2]
    off = np.abs(y.ravel()) > 0
    assert np.allclose(z_cross[off], f, atol=0.05**2 / (2 * f))


def test_exit_pupil_radiometry():
    from imod.photometry import photon_rate

    ds = pupil_field_dataset("UT", Telescope.from_config(dict(
        kind="UT", aperture_diameter_m=8.0, exit_pupil_diameter_m=0.018, pupil_grid_points=32,
        central_obscuration_ratio=0.1395, optics={"prescription": str(UT)})))
    full = photon_rate(0.0, "K", diameter_m=8.0, bandwidth_m=1e-6, throughput=1.0, obscuration_ratio=0.1395)
    for pol in "sp":
        t = ds.attrs[f"throughput_{pol}"]
        # issue 13: the UT spider (4 x 40 mm vanes, data/optics/UT.yaml) shadows a further fraction of the annulus
        spider = ds.attrs["spider_area_fraction"]
        assert 0.011 < spider < 0.0125                  # 4 x 0.04 m x 3.595 m / 49.29 m2 = 1.167 %
        assert ds.attrs[f"photon_rate_k0_per_um_{pol}"] == pytest.approx(0.5 * full * t * (1 - spider), rel=1e-12)
        assert 0.85 < t < 0.95  # 3 Al + 13 Ag + 2 Au reflections at 2.2 µm


def test_ut_focal_lengths_match_cited_values(ut):
    # docs/physics.md §4.2: Nasmyth f/15 (F = 120 m, 8.0 m pupil), Coude f/47 (F = 376 m)
    assert A.focal_length(ut, "nasmyth_focus") == pytest.approx(120.0, rel=1e-4)
    assert A.focal_length(ut, "coude_focus") == pytest.approx(376.0, rel=1e-4)
    # the foci lie where the prescription places the image planes
    assert A.back_focus(ut, "nasmyth_focus") == pytest.approx(ut.outputs["nasmyth_focus"]["distance_m"], abs=1e-4)
    assert A.back_focus(ut, "coude_focus") == pytest.approx(ut.outputs["coude_focus"]["distance_m"], abs=1e-4)
    # exit pupil: 8.0 m / 100 (80 mm duct) / (80/18) = 18 mm, on its plane after the VCM adjustment
    x, y = A.pupil_samples(ut, 48)
    ref = A.nominal_reference(ut, x, y)
    assert 2 * ref.pupil_radius_m == pytest.approx(0.018, rel=1e-3)
    assert A.exit_pupil_distance(ut) == pytest.approx(ut.exit_pupil["distance_m"], abs=1e-6)


UT_CASS = ROOT / "data/optics/UT_cassegrain.yaml"
ARCSEC_RAD = np.pi / 648000.0


def _two_mirror(r1_m, r2_m, d_m):
    """Closed-form two-mirror (Cassegrain) system, written out here independently of the tracer: mirror focal
    lengths f_i = R_i / 2 (R > 0 concave, as in the prescription files), effective focal length
    F = f1 f2 / (f1 + f2 - d) and back focus after the secondary B = f2 (f1 - d) / (f1 + f2 - d)."""
    f1, f2 = r1_m / 2.0, r2_m / 2.0
    return f1 * f2 / (f1 + f2 - d_m), f2 * (f1 - d_m) / (f1 + f2 - d_m)


def _m1_m2(path):
    els = {e["name"]: e for e in yaml.safe_load(path.read_text())["elements"]}
    return els["M1"]["radius_m"], els["M2"]["radius_m"], els["M2"]["distance_m"]


def test_ut_cassegrain_focus_matches_two_mirror_formulas_and_cited_value():
    cass = load_train(UT_CASS)
    assert [s.name for s in cass.surfaces] == ["M1", "M2"]  # M3 out of the beam
    r1, r2, d = _m1_m2(UT_CASS)
    f_cf, b_cf = _two_mirror(r1, r2, d)
    f_tr, b_tr = A.focal_length(cass, "cassegrain_focus"), A.back_focus(cass, "cassegrain_focus")
    # tracer (near-axis ray through the exact conics) against the closed-form paraxial two-mirror system
    assert f_tr == pytest.approx(f_cf, rel=1e-4)
    assert b_tr == pytest.approx(b_cf, rel=1e-4)
    assert cass.outputs["cassegrain_focus"]["distance_m"] == pytest.approx(b_cf, rel=1e-4)
    # cited: A&A 343, L1 (1999) sect. 3, Cassegrain plate scale 528 um/arcsec "at f13.6". Tolerance: half a unit
    # in the last quoted digit (0.5 um/arcsec of 528, i.e. 9.5e-4 relative; 0.05 in the f-number).
    assert f_tr == pytest.approx(0.528e-3 / ARCSEC_RAD, rel=0.5 / 528)
    assert f_tr / cass.pupil_diameter_m == pytest.approx(13.6, abs=0.05)
    # the Cassegrain focus lies behind the M1 vertex, b = B - d > 0, and M2 was refocused away from M1 relative to
    # the Nasmyth spacing (smaller magnification: f/13.6 instead of f/15)
    b_behind_m1 = b_tr - d
    assert 0 < b_behind_m1 < 4.0
    d_nas = _m1_m2(UT)[2]
    assert 0 < d - d_nas < 0.05
    # the full beam (stop 8.0 m) fits the 1.12 m M2 and converges through the central obscuration of M1:
    # every ray crosses the M1 vertex plane inside the M2 shadow radius (0.1395 x 4.0 m)
    x, y = A.pupil_samples(cass, 48)
    tr = trace(cass.surfaces, *A.launch(cass, x, y), file=cass.file, check_aperture=True)
    z_m1 = cass.surfaces[0].origin_m[2]
    t = (z_m1 - tr.position_m[:, 2]) / tr.direction[:, 2]
    r_at_m1 = np.hypot(*(tr.position_m[:, :2] + t[:, None] * tr.direction[:, :2]).T)
    assert r_at_m1.max() < cass.obscuration_ratio * cass.pupil_diameter_m / 2
    assert r_at_m1.max() == pytest.approx(b_behind_m1 * cass.pupil_diameter_m / 2 / f_tr, rel=0.05)


def test_ut_nasmyth_focus_matches_two_mirror_formulas(ut):
    # same closed form for the pipeline train (M3 is a flat fold: it adds no power, only path)
    f_cf, b_cf = _two_mirror(*_m1_m2(UT))
    assert A.focal_length(ut, "nasmyth_focus") == pytest.approx(f_cf, rel=1e-4)
    m3 = yaml.safe_load(UT.read_text())["elements"][2]
    assert m3["name"] == "M3" and m3["shape"] == "flat"
    assert m3["distance_m"] + A.back_focus(ut, "nasmyth_focus") == pytest.approx(b_cf, rel=1e-4)


def test_focal_only_train_has_no_exit_pupil_analysis():
    cass = load_train(UT_CASS)
    x, y = A.pupil_samples(cass, 8)
    with pytest.raises(PrescriptionError, match=r"UT_cassegrain\.yaml: exit_pupil: a focal-only train"):
        A.nominal_reference(cass, x, y)


def test_m1_axial_shift_gives_twice_the_shift_in_piston(ut):
    x, y = A.pupil_samples(ut, 40)
    ref = A.nominal_reference(ut, x, y)
    proj = A.zernike_projector(ref, x, y, 11)
    dz = 1e-6
    s0 = A.beam_state(ut, ut.surfaces, ref, x, y, proj)
    s1 = A.beam_state(ut, ut.perturbed_surfaces({"M1": [0, 0, dz, 0, 0, 0]}), ref, x, y, proj)
    # chief ray (pupil centre): exactly -2 dz (mirror moved towards the sky along its normal shortens the path)
    p, d = A.launch(ut, np.zeros(1), np.zeros(1))
    t0 = trace(ut.surfaces, p, d)
    t1 = trace(ut.perturbed_surfaces({"M1": [0, 0, dz, 0, 0, 0]}), p, d)
    l0 = t0.opl_m + to_plane(t0.position_m, t0.direction, ref.plane_origin_m, ref.normal)[0]
    l1 = t1.opl_m + to_plane(t1.position_m, t1.direction, ref.plane_origin_m, ref.normal)[0]
    assert (l1 - l0)[0] == pytest.approx(-2 * dz, rel=1e-5)
    # pupil-averaged piston Z1: -dz (1 + cos 2α) averaged over the f/1.8 M1 (α up to 7.9°): within 2% of -2 dz
    assert (s1 - s0)[3] == pytest.approx(-2 * dz, rel=0.02)


def _sag(c, k, r2):
    return c * r2 / (1 + np.sqrt(1 - (1 + k) * c * c * r2))


def _fermat_opd(m1, m2, centre, x, y, radius):
    """Independent OPD: path launch plane -> M1 (explicit sag) -> stationary point on M2 -> centre (Fermat)."""
    r2 = (x * radius) ** 2 + (y * radius) ** 2
    z1 = m1.origin_m[2] + _sag(m1.curvature_1_per_m, m1.conic, r2)
    p1 = np.stack([x * radius, y * radius, z1], axis=1)
    l1 = 0.0 - z1  # launch plane z = 0, light along -z

    def point2(uv):
        u, v = uv[:, 0], uv[:, 1]
        loc = np.stack([u, v, _sag(m2.curvature_1_per_m, m2.conic, u * u + v * v)], axis=1)
        return m2.origin_m + loc @ m2.rotation.T

    def length(uv):
        q = point2(uv)
        return np.linalg.norm(q - p1, axis=1) + np.linalg.norm(centre - q, axis=1)

    uv = (p1[:, :2] - m2.origin_m[:2]) * 0.16  # start near the footprint
    h = 1e-5
    for _ in range(30):  # Newton on the gradient of the path length
        e = [np.array([h, 0.0]), np.array([0.0, h])]
        grad = np.stack([(length(uv + ei) - length(uv - ei)) / (2 * h) for ei in e], axis=1)
        hess = np.empty((len(uv), 2, 2))
        for a in range(2):
            for b in range(2):
                hess[:, a, b] = (length(uv + e[a] + e[b]) - length(uv + e[a] - e[b]) - length(uv - e[a] + e[b])
                                 + length(uv - e[a] - e[b])) / (4 * h * h)
        uv = uv - np.linalg.solve(hess, grad[:, :, None])[:, :, 0]
    return l1 + length(uv)


@pytest.mark.parametrize("delta", [[1e-4, 0, 0, 0, 0, 0], [0, 0, 0, 2e-5, 0, 0]], ids=["decenter", "tilt"])
def test_m2_decenter_and_tilt_coma_agree_with_fermat_calculation(ut, delta):
    rc = ut.surfaces[:2]
    m2p = rc[1].perturbed(np.array(delta))
    x, y = A.pupil_samples(ut, 30)
    p, d = A.launch(ut, x, y)
    tr = trace([rc[0], m2p], p, d)
    # image point: centroid of the rays on the nominal Nasmyth image plane (distance q after M2)
    q = 12.39668 + 4.29765333
    nominal = rc[1].origin_m + q * np.array([0, 0, -1.0])
    tpl = (nominal[2] - tr.position_m[:, 2]) / tr.direction[:, 2]
    centre = (tr.position_m + tpl[:, None] * tr.direction).mean(axis=0)
    t_s, _ = to_sphere(tr.position_m, tr.direction, centre, float(np.linalg.norm(centre - rc[1].origin_m)))
    opd_trace = tr.opl_m + t_s
    opd_fermat = _fermat_opd(rc[0], m2p, centre, x, y, 4.0)
    c_t = zernike_fit(x, y, opd_trace - opd_trace.mean(), 11)
    c_f = zernike_fit(x, y, opd_fermat - opd_fermat.mean(), 11)
    coma_t, coma_f = np.hypot(c_t[6], c_t[7]), np.hypot(c_f[6], c_f[7])
    assert coma_t > 1e-9  # a real, resolvable coma (metres RMS)
    assert coma_t == pytest.approx(coma_f, rel=0.02)
    assert c_t[6] == pytest.approx(c_f[6], abs=0.02 * coma_f)
    assert c_t[7] == pytest.approx(c_f[7], abs=0.02 * coma_f)


# ---------------------------------------------------------------- polarization
@pytest.mark.parametrize("coating", ["Al", "Ag", "Au"])
def test_45deg_fold_retardance_and_diattenuation_match_fresnel(coating):
    lam = 2.2e-6
    n = refractive_index(coating, lam)
    # normal-incidence reflectance of the index, closed form
    rs0, _ = fresnel_coefficients(n, np.array(0.0))
    assert abs(rs0) ** 2 == pytest.approx(((n.real - 1) ** 2 + n.imag**2) / ((n.real + 1) ** 2 + n.imag**2), rel=1e-12)
    k_in = np.array([[0.0, 0.0, -1.0]])
    nrm = np.array([[np.sin(np.pi / 4), 0.0, np.cos(np.pi / 4)]])
    k_out = k_in - 2 * (k_in @ nrm.T) * nrm
    p = prt_matrix(k_in, k_out, nrm, n)[0]
    s = np.array([0.0, 1.0, 0.0])  # perpendicular to the plane of incidence (x-z)
    p_in = np.cross(k_in[0], s)
    p_out = np.cross(k_out[0], s)
    rs_prt, rp_prt = s @ p @ s, p_out @ p @ p_in
    rs, rp = fresnel_coefficients(n, np.array(np.pi / 4))
    assert rs_prt == pytest.approx(complex(rs), abs=1e-13)
    assert rp_prt == pytest.approx(complex(rp), abs=1e-13)
    ret, dia = retardance_diattenuation(rs_prt, rp_prt)
    ret0, dia0 = retardance_diattenuation(complex(rs), complex(rp))
    assert ret == pytest.approx(ret0, abs=1e-12) and dia == pytest.approx(dia0, abs=1e-12)
    # textbook behaviour of a metal at 45 deg: |r_p| < |r_s| (D > 0), phase difference r_p/r_s near -pi
    # (Born & Wolf convention) and the PRT keeps the field transverse (P k_in = k_out)
    assert 0 < dia < 0.02
    assert np.pi - abs(ret) < 0.3
    assert np.allclose(p @ k_in[0], k_out[0], atol=1e-14)


def test_ut_train_throughput_and_polarization(ut):
    x, y = A.pupil_samples(ut, 16)
    tr = trace(ut.surfaces, *A.launch(ut, x, y))
    m = system_prt(tr, ut.surfaces, 2.2e-6)
    e_s = m @ ut.pupil_u
    thr = np.mean(np.sum(np.abs(e_s) ** 2, axis=1))
    refl = {c: abs(fresnel_coefficients(refractive_index(c, 2.2e-6), np.array(0.0))[0]) ** 2
            for c in ("Al", "Ag", "Au")}
    upper = np.prod([refl[s.coating] for s in ut.surfaces])  # oblique s reflectance >= normal, p <= normal
    assert 0.8 < thr < 1.0
    assert thr == pytest.approx(upper, rel=0.03)
    # output field transverse to the output ray
    assert np.abs(np.sum(e_s * tr.direction, axis=1)).max() < 1e-12


# ---------------------------------------------------------------- prescription errors
def _write(tmp_path, doc, name="bad.yaml"):
    (tmp_path / "vlti_common.yaml").write_text((ROOT / "data/optics/vlti_common.yaml").read_text())
    f = tmp_path / name
    f.write_text(yaml.safe_dump(doc))
    return f


def _ut_doc():
    return yaml.safe_load(UT.read_text())


def test_unknown_surface_type_names_file_and_element(tmp_path):
    doc = _ut_doc()
    doc["elements"][1]["shape"] = "toroid"
    f = _write(tmp_path, doc)
    with pytest.raises(PrescriptionError, match=r"bad\.yaml: element 'M2': unknown surface type 'toroid'"):
        load_train(f)


def test_missing_field_names_file_and_element(tmp_path):
    doc = _ut_doc()
    del doc["elements"][4]["radius_m"]
    f = _write(tmp_path, doc)
    with pytest.raises(PrescriptionError, match=r"bad\.yaml: element 'M5': missing field 'radius_m'"):
        load_train(f)
    doc = _ut_doc()
    doc["elements"][0]["distance_m"] = "far"
    with pytest.raises(PrescriptionError, match=r"element 'M1': field 'distance_m' = 'far' is not a number"):
        load_train(_write(tmp_path, doc))


def test_rays_missing_a_mirror_name_file_and_element(tmp_path):
    doc = _ut_doc()
    doc["elements"][2]["semi_diameter_m"] = 0.05  # M3 far smaller than the beam footprint
    train = load_train(_write(tmp_path, doc))
    x, y = A.pupil_samples(train, 16)
    with pytest.raises(RayMissError, match=r"bad\.yaml: element 'M3': .* outside the clear aperture"):
        A.nominal_reference(train, x, y)
    doc = _ut_doc()
    doc["elements"][1]["radius_m"] = -0.2  # M2 a tiny convex sphere: the beam cannot meet it
    doc["elements"][1]["conic"] = 0.0
    train = load_train(_write(tmp_path, doc))
    with pytest.raises(RayMissError, match=r"bad\.yaml: element 'M2': .* rays miss the conic surface"):
        trace(train.surfaces, *A.launch(train, x, y), file=train.file)


# ---------------------------------------------------------------- pupil fields and LOM
# issue 13: the AT obscuration is its own M2's (0.12 m / 1.8 m, data/optics/AT.yaml), no longer 0
@pytest.mark.parametrize("kind,diam,obs", [("SID", 0.35, 0.0), ("UT", 8.0, 0.1395), ("AT", 1.8, 0.066667)])
def test_traced_pupil_fields(kind, diam, obs):
    ds = pupil_field_dataset(kind, Telescope.from_config(dict(
        kind=kind, aperture_diameter_m=diam, exit_pupil_diameter_m=0.018, pupil_grid_points=48,
        central_obscuration_ratio=obs, optics={"prescription": str(ROOT / f"data/optics/{kind}.yaml")})))
    f = ds["field_real"].values + 1j * ds["field_imag"].values
    # unit power over the exact illuminated area (flat_top_field convention): the grid sum equals the flat top's
    # (issue 13: with the spider's transmission, mapped as in imod.optics.field, for the UT and AT)
    ref, xg, dxg = flat_top_field(exit_pupil_diameter_m=0.018, n_points=48, obscuration_ratio=obs)
    train = load_train(ROOT / f"data/optics/{kind}.yaml")
    if len(train.spider_vanes_m):
        from imod.optics.aperture import pupil_transmission
        nom = A.nominal_reference(A.adjust_curvature(train)[0], *A.pupil_samples(train, 16))
        frac = pupil_transmission(xg, 0.018, train.obscuration_ratio, vanes_m=train.spider_vanes_m,
                                  vane_width_m=train.spider_width_m,
                                  grid_to_vanes=np.linalg.inv(nom.coord_map) * diam / 0.018)
        ref = np.broadcast_to(frac / np.sqrt(frac.sum() * dxg**2), ref.shape[:1] + (1,) + frac.shape)
    assert np.allclose(np.sum(np.abs(f) ** 2, axis=(1, 2, 3)), np.sum(np.abs(ref) ** 2, axis=(1, 2, 3)), rtol=1e-3)
    # s mostly along v, p along w (cross-polarized leakage of the folds below 1 % in amplitude)
    assert np.abs(f[0, 1]).max() < 0.01 * np.abs(f[0, 0]).max()
    assert np.abs(f[1, 0]).max() < 0.01 * np.abs(f[1, 1]).max()
    assert ds.attrs["traced_exit_pupil_diameter_m"] == pytest.approx(0.018, rel=1e-3)
    assert ds.attrs["opd_rms_m"] < 2.2e-6 / 20  # diffraction-limited nominal train in K
    if obs:
        c = len(ds.v) // 2
        assert np.all(f[:, :, c - 1:c + 1, c - 1:c + 1] == 0)


def test_siderostat_traced_field_couples_like_the_flat_top():
    from imod.vinci.fiber import coupling_amplitude, optimal_mode_field_radius

    ds = pupil_field_dataset("SID", Telescope.from_config(dict(
        kind="SID", aperture_diameter_m=0.35, exit_pupil_diameter_m=0.018, pupil_grid_points=128,
        optics={"prescription": str(ROOT / "data/optics/SID.yaml")})))
    f = ds["field_real"].values + 1j * ds["field_imag"].values
    x = ds.v.values
    w0 = optimal_mode_field_radius(2.2e-6, 0.03, 0.009)
    eta = coupling_amplitude(f, x, wavelength_m=2.2e-6, focal_length_m=0.03, mode_field_radius_m=w0)
    rho = np.sum(np.abs(eta) ** 2, axis=1)
    assert rho == pytest.approx([0.8145, 0.8145], abs=1e-3)  # Shaklan & Roddier 1988 optimum


def test_lom_labels_convergence_and_symmetry():
    ds = lom_dataset(str(UT), OpticsSettings.from_config(dict(rays_across=24, zernike_terms=11, translation_step_m=1e-6,
                                                              rotation_step_rad=1e-7)))
    assert ds.sizes["perturbation"] == 54                      # M1..M8 and M10 (the lateral-pupil actuator)
    assert list(ds.perturbation.values[:6]) == ["M1_tx", "M1_ty", "M1_tz", "M1_rx", "M1_ry", "M1_rz"]
    assert list(ds.beam_state.values[:4]) == ["dv", "dw", "dR", "Z1"]
    assert "dX_coude_focus" in list(ds.beam_state.values)
    assert float(ds.step_convergence.max()) < 1e-3
    s = ds.sensitivity
    # rotation of M1 about its own axis of revolution changes nothing
    assert float(np.abs(s.sel(perturbation="M1_rz")).max()) < 1e-6 * float(np.abs(s.sel(perturbation="M1_rx")).max())
    # M2 decenter moves the image at the Coude focus by ~ (m2 + 1) x relay magnification, linearly
    assert abs(float(s.sel(perturbation="M2_tx", beam_state="dX_coude_focus"))) > 1.0
    assert float(ds.linearity_range.sel(perturbation="M1_tz")) >= 1e-5


def test_lom_rows_match_direct_trace(ut):
    r = sensitivity_matrix(ut, rays_across=20, zernike_terms=6, translation_step_m=1e-6, rotation_step_rad=1e-7,
                           linearity=False)
    j = r["perturbation_labels"].index("M3_rx")
    x, y = A.pupil_samples(ut, 20)
    ref = A.nominal_reference(ut, x, y)
    proj = A.zernike_projector(ref, x, y, 6)
    a = 2e-7
    ds = (A.beam_state(ut, ut.perturbed_surfaces({"M3": [0, 0, 0, a, 0, 0]}), ref, x, y, proj)
          - A.beam_state(ut, ut.surfaces, ref, x, y, proj))
    assert np.allclose(ds, r["sensitivity"][:, j] * a, rtol=1e-3, atol=1e-11)  # OPL rounding ~1e-13 m


def test_lom_m10_is_a_pure_pupil_actuator():
    """M10 (flat, at the Coude focus) tilted by theta deflects the beam by 2 theta at the focus of the collimator
    M11: the 80 mm beam shifts by 2 theta f_M11, the lab pupil (beam compressor f_BC2 / f_BC1) by
    2 f_M11 f_BC2 / f_BC1 per radian, times cos(aoi) for the rotation about the in-plane axis. The image at the
    Coude focus (upstream) does not move, the wavefront tilt stays zero."""
    import yaml

    ds = lom_dataset(str(UT), OpticsSettings.from_config(dict(rays_across=24, zernike_terms=11, translation_step_m=1e-6,
                                                              rotation_step_rad=1e-7)))
    S = ds["sensitivity"]
    el = {e["name"]: e for e in yaml.safe_load(open(UT))["elements"]}
    common = {e["name"]: e for e in yaml.safe_load(open(ROOT / "data/optics/vlti_common.yaml"))["elements"]}
    shift = 2 * el["M11"]["radius_m"] / 2 * (common["BC2"]["radius_m"] / common["BC1"]["radius_m"])   # m/rad
    assert shift == pytest.approx(1.692, rel=1e-3)
    cos_aoi = np.cos(np.radians(el["M10"]["aoi_deg"]))
    dv_ry = float(S.sel(beam_state="dv", perturbation="M10_ry"))
    dw_rx = float(S.sel(beam_state="dw", perturbation="M10_rx"))
    assert abs(dv_ry) == pytest.approx(shift, rel=2e-3)
    assert abs(dw_rx) == pytest.approx(shift * cos_aoi, rel=2e-3)
    for col in ("M10_rx", "M10_ry"):
        for row in ("Z2", "Z3", "dX_coude_focus", "dY_coude_focus"):
            assert abs(float(S.sel(beam_state=row, perturbation=col))) < 1e-6 * shift



def test_telescope_object_from_config():
    t = Telescope.from_config({"kind": "UT", "aperture_diameter_m": 8.0, "exit_pupil_diameter_m": 0.018,
                               "central_obscuration_ratio": 0.1395, "optics": {"rays_across": 24}})
    assert isinstance(t.optics, OpticsSettings) and t.optics.rays_across == 24 and t.optics.zernike_terms == 37
    assert t.prescription_path == "data/optics/UT.yaml" and t.angular_magnification == pytest.approx(8.0 / 0.018)
    assert t.to_config()["optics"]["rays_across"] == 24 and t.pupil_grid_points == 128 and not t.fast_tiptilt
    with pytest.raises(ValueError, match=r"telescopes\.\*\.optics\.zernike_terms"):
        OpticsSettings.from_config({"zernike_terms": 40})
    with pytest.raises(ValueError, match="central_obscuration_ratio"):
        Telescope.from_config({"kind": "AT", "aperture_diameter_m": 1.8, "exit_pupil_diameter_m": 0.018,
                               "central_obscuration_ratio": 1.0})
