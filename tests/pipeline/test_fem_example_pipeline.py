"""Pipeline tier of the external-FEM example (issue 14): config/fem_example.yaml over config/config.yaml in a
temporary directory: `results/telescopes/EX/structure/plant_reduced.nc` from the shipped UFF (structure_fem not in
the DAG), then the integrated case ex_pair on two EX telescopes (≈ 15 s + 40 s on 2 cores). Must show: the
frequencies in the file equal those of modal.nc (1e-6), and the integrated case built on it runs."""

import json
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from imod.io.netcdf import read_dataset

ROOT = Path(__file__).resolve().parents[2]
pytestmark = pytest.mark.pipeline
STRUCT = "results/telescopes/EX/structure"
CASE = "results/cases/ex_pair/closed_loop.nc"


def _snakemake(wd, *targets, dry=False):
    cmd = [sys.executable, "-m", "snakemake", "--snakefile", str(ROOT / "Snakefile"), "--directory", str(wd),
           "--configfile", str(wd / "config/fem_example.yaml"), "--cores", "2", *(["-n"] if dry else []), *targets]
    return subprocess.run(cmd, capture_output=True, text=True, timeout=600, cwd=wd)


@pytest.fixture(scope="module")
def wd(tmp_path_factory):
    wd = tmp_path_factory.mktemp("fem_example")
    shutil.copytree(ROOT / "config", wd / "config")
    shutil.copytree(ROOT / "data", wd / "data")
    proc = _snakemake(wd, f"{STRUCT}/plant_reduced.nc")
    assert proc.returncode == 0, proc.stdout[-3000:] + proc.stderr[-3000:]
    return wd


def test_structure_fem_is_not_in_the_dag_and_the_file_is_read(wd):
    assert not (wd / STRUCT / "fem.K.mtx").exists()              # the parametric frame was not built
    modal = read_dataset(wd / STRUCT / "modal.nc")
    assert modal.attrs["fem_file"] == "data/structure/example/EX.uff" and modal.sizes["mode"] == 40


def test_frequencies_in_the_file_equal_modal_nc(wd):
    import pyuff

    sets = pyuff.UFF(str(wd / "data/structure/example/EX.uff")).read_sets()
    f_file = np.sort([float(s["freq"]) for s in sets if s["type"] == 55])
    modal = read_dataset(wd / STRUCT / "modal.nc")
    assert f_file.size == 40
    np.testing.assert_allclose(modal["frequency"].values, f_file, rtol=1e-6)
    # the participation factors come from the shipped mass matrix: the 40 modes hold > 50 % of the mass per axis
    assert np.all(modal["effective_mass_cumulative"].values[-1] > 0.5)


def test_reduced_plant_error_bound_holds(wd):
    red = read_dataset(wd / STRUCT / "plant_reduced.nc")
    full = read_dataset(wd / STRUCT / "plant_full.nc")
    assert red.sizes["state"] < full.sizes["state"]
    assert 0 < red.attrs["hinf_error_grid"] <= red.attrs["error_bound"]
    order = json.loads(red.attrs["reduction_steps"])["order_elastic"]
    np.testing.assert_allclose(red.attrs["error_bound"], 2 * red["hankel_singular_values"].values[order:].sum(),
                               rtol=1e-12)
    out = [str(o) for o in full["output"].values]
    assert out[:48] == [f"M{m}_{d}" for m in range(1, 9) for d in ("tx", "ty", "tz", "rx", "ry", "rz")]
    assert red.attrs["fem_file"] == "data/structure/example/EX.uff" and red.sizes["node"] == 189


def test_integrated_case_on_the_example_runs(wd):
    proc = _snakemake(wd, CASE)
    assert proc.returncode == 0, proc.stdout[-3000:] + proc.stderr[-3000:]
    cl = read_dataset(wd / CASE)
    assert cl.attrs["model"] == "integrated" and cl.sizes["arm"] == 2 and cl.attrs["arm0_telescope"] == "EX"
    labels = [str(s) for s in cl["beam_state"].values]
    # fringe tracking: residual OPD finite, below the open-loop differential piston and < 300 nm
    dp = (cl["piston_open_loop"].values[0] - cl["piston_open_loop"].values[1]).std()
    res = cl["residual_opd_rms"].values
    assert np.all(np.isfinite(res)) and res.max() < min(0.3 * dp, 300e-9)
    # the example structure (wind + seismic through its modes and the AT LOM) gives a real, sub-micron piston
    z1 = cl["beam_state_structure_rms"].values[:, labels.index("Z1")]
    assert np.all((z1 > 1e-9) & (z1 < 2e-6))
    # fast tip/tilt (AT kind: M6 on the wavefront tilt Z2/Z3) cuts the tilt > 5x per axis (measured ~20-40x)
    rows = [labels.index("Z2"), labels.index("Z3")]
    closed = cl["beam_state_closed_loop"].values[:, rows, cl.sizes["time"] // 2:].std(axis=-1)
    assert np.all(closed < 0.2 * cl["beam_state_open_loop_rms"].values[:, rows])
