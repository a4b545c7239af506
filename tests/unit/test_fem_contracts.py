"""External FE models (issue 14) and the FE input contracts (issue 15): every bad input is refused with a message
naming the file (or config key), the value and what was expected; the shipped example reads back as exported."""

import json
from pathlib import Path

import numpy as np
import pytest
import scipy.io
import scipy.sparse as sp

from imod.config.schema import ConfigError
from imod.structure.external import (
    check_tables,
    fem_frame_from_plant,
    fem_params,
    geometry_variables,
    planning_problems,
    read_external,
)
from imod.structure.fem_io import modal_dataset, read_matrix_market, read_uff, write_matrix_market, write_uff
from imod.structure.modal import FEMError, ModalSet, check_km, inertia_negative
from imod.structure.params import StructureFEM, StructureTables

ROOT = Path(__file__).resolve().parents[2]
EX = ROOT / "data/structure/example"
EX_FEM = {"file": "data/structure/example/EX.uff", "mode_count": 40, "mass_matrix": "data/structure/example/EX.M.mtx",
          "groups": "data/structure/example/EX.groups.json"}


# ------------------------------------------------------------------------------------------------ helpers
def _chain(n=500, k=1e6, m=1.0):
    """n-DOF fixed-free spring-mass chain (ux of nodes 1..n): K tridiagonal [N/m], M diagonal [kg]."""
    main = np.full(n, 2 * k)
    main[-1] = k
    K = sp.diags([main, -k * np.ones(n - 1), -k * np.ones(n - 1)], [0, 1, -1], format="lil")
    return K, sp.identity(n, format="lil") * m


def _write_set(prefix: Path, K, M, *, symmetry="general"):
    n = K.shape[0]
    for name, A in (("K", K), ("M", M)):
        with open(f"{prefix}.{name}.mtx", "wb") as fh:
            scipy.io.mmwrite(fh, sp.coo_matrix(A), symmetry=symmetry, precision=17)
    Path(f"{prefix}.nodes.csv").write_text("node_id,x_m,y_m,z_m\n" + "".join(f"{i + 1},{0.01 * i},0,0\n"
                                                                            for i in range(n)))
    Path(f"{prefix}.dofs.csv").write_text("row,node_id,dof\n" + "".join(f"{i},{i + 1},ux\n" for i in range(n)))
    return prefix


def _small_set(n_modes=5):
    """A 6-DOF-per-node modal set of 4 nodes (a tetrahedron 1 m) with M = I: orthonormal shapes."""
    ids = np.array([1, 2, 3, 4])
    xyz = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1.0]])
    dn, di = np.repeat(ids, 6), np.tile(np.arange(6), 4)
    q, _ = np.linalg.qr(np.random.default_rng(3).standard_normal((24, n_modes)))
    return ModalSet(ids, xyz, dn, di, np.linspace(10.0, 50.0, n_modes), q, np.ones(n_modes), None, None, "small")


def _uff_with_mass(tmp_path, ms, *, name="m.uff"):
    write_uff(ms, tmp_path / name)
    with open(tmp_path / "m.M.mtx", "wb") as fh:
        scipy.io.mmwrite(fh, sp.identity(ms.dof_node.size, format="coo"), symmetry="symmetric")
    (tmp_path / "m.dofs.csv").write_text("row,node_id,dof\n" + "".join(
        f"{i},{n},{['ux', 'uy', 'uz', 'rx', 'ry', 'rz'][d]}\n"
        for i, (n, d) in enumerate(zip(ms.dof_node, ms.dof_index, strict=True))))
    return StructureFEM.from_config({"file": name, "mode_count": ms.n_modes, "mass_matrix": "m.M.mtx"})


# ------------------------------------------------------------------------------------------------ K and M
def test_non_symmetric_k_is_refused_naming_the_file_and_the_asymmetry(tmp_path):
    K, M = _chain()
    K[10, 11] = 0.0                                   # one triangle entry lost (a general file of one triangle)
    p = _write_set(tmp_path / "bad", K, M)
    with pytest.raises(FEMError) as e:
        read_matrix_market(p, 10)
    msg = str(e.value)
    assert "bad.K.mtx" in msg and "K is not symmetric" in msg and "max|K - K^T| = 1e+06" in msg
    assert "row 10, column 11" in msg or "row 11, column 10" in msg
    assert "expected <= 1e-10 x max|K|" in msg


def test_indefinite_k_at_n_above_400_is_refused_by_the_sturm_count(tmp_path):
    """n = 500 takes the shift-invert Lanczos path (n > 400) that used to return the good model's modes."""
    K, M = _chain()
    good = _write_set(tmp_path / "good", K, M)
    f_good = read_matrix_market(good, 5).frequency_hz
    K[250, 250] = -1e6                                 # one strongly negative pivot: an eigenvalue ~ -1e6 N/m
    assert inertia_negative(K.tocsc())[0] == 1
    p = _write_set(tmp_path / "bad", K, M)
    with pytest.raises(FEMError) as e:
        read_matrix_market(p, 5)
    msg = str(e.value)
    assert "bad.K.mtx" in msg and "K is not positive semi-definite: 1 eigenvalue(s)" in msg and "Sturm" in msg
    assert f_good[0] > 0 and "expected none" in msg


def test_m_not_positive_definite_is_refused(tmp_path):
    K, M = _chain(n=50)
    M[7, 7] = 0.0
    with pytest.raises(FEMError, match=r"x\.K\.mtx.*M is not positive definite \(0 negative and 1 zero"):
        read_matrix_market(_write_set(tmp_path / "x", K, M), 5)
    M[7, 7] = -2.0
    with pytest.raises(FEMError, match=r"M is not positive definite \(1 negative"):
        check_km(K.tocsc(), M.tocsc(), source="y.mtx")


def test_free_free_model_passes_the_semidefinite_check():
    """A free-free chain (singular K, one rigid mode) is positive semi-definite: accepted."""
    n, k = 30, 1e6
    main = np.full(n, 2 * k)
    main[[0, -1]] = k
    K = sp.diags([main, -k * np.ones(n - 1), -k * np.ones(n - 1)], [0, 1, -1], format="csc")
    sigma = check_km(K, sp.identity(n, format="csc"), source="free")
    assert -1e-2 < sigma < 0


# ------------------------------------------------------------------------------------------------ mode sets
def test_uff_cut_at_a_dataset_boundary_is_refused_against_the_declared_count(tmp_path):
    ms = _small_set(5)
    fem = _uff_with_mass(tmp_path, ms)
    lines = (tmp_path / "m.uff").read_text().splitlines(keepends=True)
    ends = [i for i, ln in enumerate(lines) if ln.strip() == "-1"][1::2]      # each dataset is "-1 / body / -1"
    # cut after the 5th dataset (15 nodes + 4 modes): a whole UFF, the 5th mode missing
    (tmp_path / "m.uff").write_text("".join(lines[:ends[4] + 1]))
    assert read_uff(tmp_path / "m.uff").n_modes == 4          # a whole, valid UFF: only the count tells
    with pytest.raises(FEMError) as e:
        read_external(fem, 4, root=tmp_path)
    msg = str(e.value)
    assert "m.uff" in msg and "holds 4 normal modes" in msg and "5 are declared" in msg and "mode_count" in msg


def test_mode_file_without_declared_count_is_refused():
    with pytest.raises(ConfigError, match=r"telescopes\.EX\.structure\.fem\.mode_count' = None: expected the number "
                                          r"of modes the uff file holds"):
        fem_params({"fem": {"file": "a.uff"}}, "EX")


def test_declared_count_mismatch_netcdf(tmp_path):
    ms = _small_set(5)
    ms.participation, ms.rigid_mass_kg = np.zeros((5, 3)), np.ones(3)
    modal_dataset(ms).to_netcdf(tmp_path / "m.nc", engine="netcdf4")
    fem = StructureFEM.from_config({"file": "m.nc", "mode_count": 6})
    with pytest.raises(FEMError, match=r"m\.nc: holds 5 modes but 6 are declared"):
        read_external(fem, 5, root=tmp_path)


def test_unnormalised_modes_are_refused_against_m_and_against_the_modal_mass(tmp_path):
    ms = _small_set(5)
    ms.shapes[:, 2] *= 2.0                                      # mode 3: generalised mass 4 kg
    fem = _uff_with_mass(tmp_path, ms)
    with pytest.raises(FEMError) as e:
        read_external(fem, 5, root=tmp_path)
    msg = str(e.value)
    assert "m.uff" in msg and "modes [3] are not mass-normalised" in msg and "diagonal 4" in msg
    assert "expected 1 +- 0.0005" in msg
    # no mass matrix (netCDF with participation): the file's generalised masses must be 1 kg
    ms2 = _small_set(5)
    ms2.participation, ms2.rigid_mass_kg = np.zeros((5, 3)), np.ones(3)
    ms2.modal_mass_kg = np.array([1, 1, 2.5, 1, 1.0])
    modal_dataset(ms2).to_netcdf(tmp_path / "u.nc", engine="netcdf4")
    with pytest.raises(FEMError, match=r"u\.nc: modes \[3\] are not mass-normalised: generalised \(modal\) "
                                       r"mass 2\.5 kg"):
        read_external(StructureFEM.from_config({"file": "u.nc", "mode_count": 5}), 5, root=tmp_path)


def test_units_dataset_and_coordinate_extent_are_checked(tmp_path):
    import pyuff

    ms = _small_set(3)
    fem = _uff_with_mass(tmp_path, ms)
    assert read_external(fem, 3, root=tmp_path).n_modes == 3
    u = pyuff.UFF(str(tmp_path / "m.uff"))
    u.write_sets(pyuff.prepare_164(units_code=5, units_description="mm (milli newton)", temp_mode=2,
                                   length=1000.0, force=1000.0, temp=1.0, temp_offset=273.15), mode="add")
    with pytest.raises(FEMError, match=r"m\.uff: units dataset 164 declares units code 5 .*length factor 1000.*"
                                       r"expected SI"):
        read_external(fem, 3, root=tmp_path)
    mm = _small_set(3)
    mm.node_xyz_m = mm.node_xyz_m * 1000.0                     # a millimetre export read as metres
    fem = _uff_with_mass(tmp_path, mm, name="mm.uff")
    with pytest.raises(FEMError, match=r"mm\.uff: node coordinates span 1000 .*expected 0\.3-300 m"):
        read_external(fem, 3, root=tmp_path)
    with pytest.raises(ConfigError, match=r"fem\.units' = 'mm': expected 'SI'"):
        StructureFEM.from_config({"file": "x.uff", "mode_count": 3, "units": "mm"})


# ------------------------------------------------------------------------------------------------ config, planning
def test_missing_file_and_uninferable_format_are_refused_naming_the_key(tmp_path):
    s = {"fem": {**EX_FEM, "file": "data/structure/example/nope.uff"}, "tables": {}, "wind_load_cases": {}}
    probs = planning_problems(s, "EX", root=ROOT)
    assert len(probs) == 1
    assert "'telescopes.EX.structure.fem.file' = 'data/structure/example/nope.uff': file" in probs[0]
    assert "not found" in probs[0]
    s = {"fem": {"file": "model.dat", "mode_count": 3}}
    probs = planning_problems(s, "EX", root=ROOT)
    assert "telescopes.EX.structure.fem.format' = None" in probs[0] and "'.dat'" in probs[0]
    assert "'.uff'" in probs[0]
    assert "both 'model' and 'fem'" in planning_problems({"fem": EX_FEM, "model": {"a": 1}}, "EX")[0]
    assert planning_problems({"fem": EX_FEM}, "EX", root=ROOT) == []
    no_m = planning_problems({"fem": {"file": EX_FEM["file"], "mode_count": 40}}, "EX", root=ROOT)
    assert "fem.mass_matrix' = ''" in no_m[0]


def test_format_is_inferred_from_the_extension():
    for f, fmt in (("a.uff", "uff"), ("a.UNV", "uff"), ("a.rst", "ansys_rst"), ("a.nc", "netcdf")):
        assert StructureFEM.from_config({"file": f, "mode_count": 2}).format == fmt
    mm = StructureFEM.from_config({"file": "x/fem.K.mtx"})
    assert mm.format == "matrix_market" and mm.prefix == "x/fem" and not mm.holds_modes
    assert mm.input_files() == ["x/fem.K.mtx", "x/fem.M.mtx", "x/fem.nodes.csv", "x/fem.dofs.csv"]
    with pytest.raises(ConfigError, match=r"fem\.file' = 'x/fem\.mtx': expected the stiffness file"):
        StructureFEM.from_config({"file": "x/fem.mtx"})


# ------------------------------------------------------------------------------------------------ I/O tables
@pytest.fixture(scope="module")
def example():
    return read_external(StructureFEM.from_config(EX_FEM), 40, root=ROOT)


def _tables(tmp_path, **edit):
    names = {k: f"EX_{k}.csv" for k in ("loads", "mirrors", "virtual_nodes", "outputs")}
    for k, fn in names.items():
        text = (EX / fn).read_text()
        if k in edit:
            text = edit[k](text)
        (tmp_path / fn).write_text(text)
    return StructureTables.from_config(names)


def test_shipped_tables_pass(example, tmp_path):
    check_tables(example, _tables(tmp_path), root=tmp_path)


def test_table_id_missing_from_the_model_names_file_line_and_id(example, tmp_path):
    t = _tables(tmp_path, mirrors=lambda s: s.replace("M5,201,", "M5,99999,"))
    line = next(i + 1 for i, ln in enumerate((tmp_path / "EX_mirrors.csv").read_text().splitlines())
                if ln.startswith("M5,"))
    with pytest.raises(FEMError) as e:
        check_tables(example, t, root=tmp_path)
    assert f"EX_mirrors.csv, line {line}: node id 99999 is not in the FE model" in str(e.value)
    assert "EX.uff" in str(e.value)
    t = _tables(tmp_path, outputs=lambda s: s.replace("M3_tower_top_uy,600,uy", "M3_tower_top_uy,12345,uy"))
    with pytest.raises(FEMError, match=r"EX_outputs\.csv, line \d+: node id 12345 is not in the FE model"):
        check_tables(example, t, root=tmp_path)


def test_mirror_with_too_few_or_collinear_nodes_is_refused(example, tmp_path):
    t = _tables(tmp_path, mirrors=lambda s: s.replace("M2,803,1.0\n", ""))
    with pytest.raises(FEMError, match=r"EX_mirrors\.csv, lines \d+-\d+: mirror 'M2' has 2 nodes \[801, 802\]; "
                                       r"expected 1 node \(rigid attachment\) or >= 3 non-collinear"):
        check_tables(example, t, root=tmp_path)
    # three nodes on one line: the M3 tower axis (610, 611 between the cell centre 500 and its top 600)
    t = _tables(tmp_path, virtual_nodes=lambda s: s + "tower,500,1.0\ntower,610,1.0\ntower,600,1.0\n")
    with pytest.raises(FEMError, match=r"virtual node 'tower' has 3 collinear nodes \[500, 610, 600\]"):
        check_tables(example, t, root=tmp_path)


# ------------------------------------------------------------------------------------------------ the example
def test_example_is_reproducible_and_the_uff_matches_the_matrix_market_path(tmp_path, example):
    """The generator rebuilds the shipped files byte for byte; its K/M set (Matrix Market path) and the shipped UFF
    (mode path) give the same frequencies to the 6 significant digits a UFF stores."""
    from imod.structure.example import build_example_frame, write_example

    info = write_example(tmp_path / "ex")
    for name in ("EX.uff", "EX.M.mtx", "EX.dofs.csv", "EX.groups.json", "EX_mirrors.csv", "EX_loads.csv"):
        assert (tmp_path / "ex" / name).read_bytes() == (EX / name).read_bytes(), name
    frame, groups = build_example_frame()
    write_matrix_market(frame, tmp_path / "mm" / "ex", groups=groups)
    mm = read_external(StructureFEM.from_config({"file": "mm/ex.K.mtx"}), 40, root=tmp_path)
    np.testing.assert_allclose(example.frequency_hz, mm.frequency_hz, rtol=1e-5)
    np.testing.assert_allclose(info["frequency_hz"], mm.frequency_hz, rtol=1e-12)
    # participation factors from the shipped M agree with the K/M solution (|Gamma| per mode, sign-free)
    np.testing.assert_allclose(np.abs(example.participation), np.abs(mm.participation), rtol=1e-3,
                               atol=1e-3 * np.abs(mm.participation).max())
    assert 180 <= info["n_nodes"] <= 400 and (EX / "EX.uff").stat().st_size < 3e6
    assert 30 < example.frequency_hz[0] < 60 and example.frequency_hz[-1] < 300


def test_example_geometry_travels_in_the_plant(example):
    """The integrated stage's geometry of an external model: nodes, groups, clamped base, M1 radius of curvature
    fitted to the M1 nodes (5.4 m: f/1.5, data/optics/AT.yaml)."""
    ds = modal_dataset(example)
    ds.attrs["fem_file"] = "EX.uff"
    geo = geometry_variables(ds)
    ds2 = ds.assign(geo["vars"]).assign_attrs(geo["attrs"])
    frame, groups = fem_frame_from_plant(ds2)
    assert frame.fixed == {1, 2, 3, 4, 5, 6} and groups["fork"] == [301, 302]
    assert frame.m1_radius_of_curvature_m == pytest.approx(5.4, rel=1e-6)
    assert 1000 in groups["M1"] and json.loads(ds2.attrs["fem_fixed_nodes"]) == [1, 2, 3, 4, 5, 6]
    assert geometry_variables(modal_dataset(example)) == {}       # the parametric path adds nothing


def test_ansys_rst_through_the_pipeline_path():
    reader = pytest.importorskip("ansys.mapdl.reader", reason="optional: pip install -r requirements-ansys.txt")
    from ansys.mapdl.reader import examples

    root = Path(examples.rstfile).parent
    fem = StructureFEM.from_config({"file": Path(examples.rstfile).name, "mode_count": 7})
    assert fem.format == "ansys_rst" and reader is not None
    with pytest.raises(FEMError, match=r"holds 6 modes but 7 are declared"):
        read_external(fem, 6, root=root)
    fem = StructureFEM.from_config({"file": Path(examples.rstfile).name, "mode_count": 6})
    with pytest.raises(FEMError, match=r"no participation factors in the file and no structure\.fem\.mass_matrix"):
        read_external(fem, 6, root=root)


def test_planning_check_of_the_config_names_the_key():
    """imod.config.cases.structure_problems (run by semantic_checks before any job) on the shipped configs."""
    import yaml

    from imod.config.cases import structure_problems

    cfg = yaml.safe_load((ROOT / "config/config.yaml").read_text())
    cfg["telescopes"].update(yaml.safe_load((ROOT / "config/fem_example.yaml").read_text())["telescopes"])
    assert structure_problems(cfg, prefix="", root=ROOT) == []
    cfg["telescopes"]["EX"]["structure"]["fem"]["mass_matrix"] = "data/structure/example/none.M.mtx"
    del cfg["telescopes"]["AT"]["structure"]["model"]
    probs = structure_problems(cfg, prefix="", root=ROOT)
    assert any("'telescopes.AT.structure': has neither 'model' nor 'fem'" in p for p in probs)
    assert any("'telescopes.EX.structure.fem.mass_matrix' = 'data/structure/example/none.M.mtx': file "
               "'data/structure/example/none.M.mtx' not found" in p for p in probs)
    assert any("file 'data/structure/example/none.dofs.csv' not found" in p for p in probs)
