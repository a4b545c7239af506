"""Pipeline tier for the structure chain and the integrated model: `snakemake
results/telescopes/UT/structure/plant_reduced.nc` plus the UT-pair integrated cases on config/config.yaml in a
temporary directory (≈ 100-120 s on 2 cores), then the issues' "must show" facts: on the UT plant H∞ error ≤
2Σσ_truncated, wind-driven output rms within 2 %, 48 mirror outputs, labels, figures (issue 3); on the UT pair the
loops reject what they should, the phase-screen modes have Noll's size, the pupil fields feed VINCI (issue 6); a
single-arm UT case (U1 alone, same plant) runs the per-arm subsystem without fringe tracking or VINCI."""

import json
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from imod.io.netcdf import provenance, read_dataset
from imod.pipeline.structure import plant_statespace

ROOT = Path(__file__).resolve().parents[2]
pytestmark = pytest.mark.pipeline
TARGET = "results/telescopes/UT/structure/plant_reduced.nc"
INTEGRATED = ["results/cases/ut_pair/integrated_report.html", "results/cases/ut_pair_tiptilt_off/vinci.nc"]
# a single-arm case (U1 alone, same UT plant and LOM): the per-arm subsystem only, no fringe tracking / VINCI
SINGLE = {"ut_single": {"array": {"arms": [{"station": "U1", "telescope": "UT"}]}}}


@pytest.fixture(scope="module")
def ut(tmp_path_factory):
    import yaml

    wd = tmp_path_factory.mktemp("structure")
    shutil.copytree(ROOT / "config", wd / "config")
    shutil.copytree(ROOT / "data", wd / "data")
    cfg = yaml.safe_load((wd / "config/config.yaml").read_text())
    cfg["cases"].update(SINGLE)
    (wd / "config/config.yaml").write_text(yaml.safe_dump(cfg, sort_keys=False))
    cmd = [sys.executable, "-m", "snakemake", "--snakefile", str(ROOT / "Snakefile"), "--directory", str(wd),
           "--configfile", str(wd / "config/config.yaml"), "--cores", "2", TARGET, *INTEGRATED,
           "results/cases/ut_single/integrated_report.html"]
    proc = subprocess.run(cmd, capture_output=True, text=True, timeout=900, cwd=wd)
    assert proc.returncode == 0, proc.stdout[-3000:] + proc.stderr[-3000:]
    return wd / "results/telescopes/UT/structure"


def test_artefacts_and_fem_export(ut):
    for name in ("fem.K.mtx", "fem.M.mtx", "fem.nodes.csv", "fem.dofs.csv", "modal.nc", "plant_full.nc",
                 "plant_reduced.nc", "figures/hankel_singular_values.png", "figures/psd_wind.png",
                 "figures/effective_mass.png"):
        assert (ut / name).is_file(), name
    modal = read_dataset(ut / "modal.nc")
    assert modal.sizes["node"] > 1500 and modal.sizes["mode"] == 300
    assert np.all(np.diff(modal["frequency"].values) >= 0) and modal["frequency"].values[0] > 1.0
    assert provenance(modal)["altitude_deg"] == 50.0


def test_reduced_plant_error_bound_and_wind_rms(ut):
    red = read_dataset(ut / "plant_reduced.nc")
    full = read_dataset(ut / "plant_full.nc")
    assert red.sizes["state"] < full.sizes["state"] / 2
    assert 0 < red.attrs["hinf_error_grid"] <= red.attrs["error_bound"]
    np.testing.assert_allclose(red.attrs["error_bound"],
                               2 * red["hankel_singular_values"].values[json.loads(red.attrs["reduction_steps"])
                                                                        ["order_elastic"]:].sum(), rtol=1e-12)
    rf, rr = red["rms_full_wind"].values, red["rms_reduced_wind"].values
    units = red["output_units"].values
    for u in ("m", "rad"):
        sig = (units == u) & (rf >= 0.01 * rf[units == u].max())     # outputs above 1 % of the largest of its unit
        assert sig.sum() >= 10
        assert np.max(np.abs(rr[sig] - rf[sig]) / rf[sig]) < 0.02


def test_mirror_vector_and_state_space_labels(ut):
    full = read_dataset(ut / "plant_full.nc")
    out = [str(o) for o in full["output"].values]
    assert out[:48] == [f"M{m}_{d}" for m in range(1, 9) for d in ("tx", "ty", "tz", "rx", "ry", "rz")]
    C = full["C"].values
    assert not C[36:48].any()                      # M7, M8 on the foundation: no motion relative to the ground
    assert np.abs(C[:6]).max() > 0 and np.abs(C[6:12]).max() > 0
    sys_c = plant_statespace(full)
    sys_d = plant_statespace(full, discrete=True)
    assert sys_c.input_labels[:4] == ["wind_M1", "wind_M3_tower", "wind_tube", "wind_top_unit"]
    assert sys_d.dt == pytest.approx(2.5e-4) and sys_d.noutputs == len(out)
    # static check: DC gain of the modal plant equals C A^-1 B of its discrete twin (ZOH keeps DC)
    g = np.asarray(sys_c.dcgain())
    gd = np.asarray(sys_d.dcgain())
    np.testing.assert_allclose(gd, g, rtol=1e-6, atol=1e-9 * np.abs(g).max())


# ------------------------------------------------------------------ issue 6: the integrated model on the UT pair
def _case(ut, case, name):
    return read_dataset(ut.parents[2] / "cases" / case / name)


def test_integrated_ut_pair_loops_and_wiring(ut):
    import json

    from imod.report.integrated import model_from_dict

    cl = _case(ut, "ut_pair", "closed_loop.nc")
    assert cl.attrs["model"] == "integrated" and cl.sizes["arm"] == 2
    labels = [str(s) for s in cl["beam_state"].values]
    assert labels[:5] == ["dv", "dw", "dR", "Z1", "Z2"] and "Z37" in labels and "dX_coude_focus" in labels
    model = model_from_dict(json.loads(cl.attrs["block_model"]))
    model.check()                                               # the stored wiring is consistent
    assert {"arm0.structure", "arm0.tt_sensor", "arm1.tt_actuator", "fringe_sensor"} <= set(model.blocks)
    # fast tip/tilt: the image motion at the Coude focus drops by > 5x per axis (measured ~20-40x)
    o, c = cl["image_open_loop"].values.std(axis=-1), cl["image_closed_loop"].values.std(axis=-1)
    assert np.all(c < 0.2 * o)
    # fringe tracking across the arms: residual OPD well below the open-loop differential piston and < 300 nm
    dp = (cl["piston_open_loop"].values[0] - cl["piston_open_loop"].values[1]).std()
    assert cl["residual_opd_rms"].values.max() < min(0.3 * dp, 300e-9)
    # the structure (wind + seismic through frames and LOM) contributes a real, sub-micron piston
    iz1 = labels.index("Z1")
    assert np.all((cl["beam_state_structure_rms"].values[:, iz1] > 20e-9)
                  & (cl["beam_state_structure_rms"].values[:, iz1] < 2e-6))
    off = _case(ut, "ut_pair_tiptilt_off", "closed_loop.nc")
    np.testing.assert_array_equal(off["image_closed_loop"].values, off["image_open_loop"].values)


def test_integrated_ut_pair_phase_screen_modes_have_noll_size(ut):
    """Open-loop Z4..Z10 rms (atmosphere dominates) vs Noll (1976) for D/r0 = 8/1.1 at 2.2 um: the 4.2 s run covers
    ~6 apertures of screen, so only the mean over 7 modes x 2 arms is compared (30 %)."""
    from imod.atmosphere.phasescreen import noll_variance

    cl = _case(ut, "ut_pair", "closed_loop.nc")
    labels = [str(s) for s in cl["beam_state"].values]
    rows = [labels.index(f"Z{j}") for j in range(4, 11)]
    rad = 2 * np.pi / 2.2e-6
    ratio = (cl["beam_state_open_loop_rms"].values[:, rows] * rad) ** 2 / np.array(
        [noll_variance(j) * (8.0 / 1.1) ** (5 / 3) for j in range(4, 11)])
    assert 0.7 < ratio.mean() < 1.3


def test_integrated_ut_pair_coupling_with_and_without_tiptilt(ut):
    on = _case(ut, "ut_pair", "vinci.nc")["coupling_efficiency"].values
    off = _case(ut, "ut_pair_tiptilt_off", "vinci.nc")["coupling_efficiency"].values
    assert np.all(on.mean(axis=0) > 2 * off.mean(axis=0))     # measured 0.086/0.077 vs 0.017/0.005
    assert np.all(on.mean(axis=0) < 0.3)                      # K band, D/r0 = 7.3, no AO: far below 0.8145
    html = (ut.parents[2] / "cases/ut_pair/integrated_report.html").read_text()
    assert html.count("data:image/png;base64,") >= 5


def test_single_arm_ut_case_runs_the_per_arm_subsystem(ut):
    """U1 alone: closed_loop.nc with one arm and no baseline (no fringe tracking), fast tip/tilt reduces the image
    motion > 5x per axis, the wiring has no fringe sensor, the report page exists; no VINCI artefact."""
    from imod.report.integrated import model_from_dict

    cl = _case(ut, "ut_single", "closed_loop.nc")
    assert cl.attrs["model"] == "integrated" and cl.sizes["arm"] == 1 and "baseline" not in cl.dims
    assert cl.attrs["fringe_tracking"] == 0 and cl.attrs["arm0_structure"] == 1
    o, c = cl["image_open_loop"].values.std(axis=-1), cl["image_closed_loop"].values.std(axis=-1)
    assert np.all(c < 0.2 * o)
    model = model_from_dict(json.loads(cl.attrs["block_model"]))
    model.check()
    assert "arm0.structure" in model.blocks and "fringe_sensor" not in model.blocks
    case_dir = ut.parents[2] / "cases/ut_single"
    html = (case_dir / "integrated_report.html").read_text()
    assert html.count("data:image/png;base64,") >= 3 and "Single arm" in html
    assert html.count("data:image/svg+xml;base64,") == 1     # the block diagram, as SVG
    assert not (case_dir / "vinci.nc").exists()


def test_tiptilt_gain_reruns_only_the_integrated_case_it_changes(ut, planned_rules):
    """Caching of the integrated stages: the base tip/tilt gain changes the ut_pair closed loop and what follows;
    ut_pair_tiptilt_off (gain overridden to 0), the disturbances and every telescope artefact stay."""
    import yaml

    wd = ut.parents[2].parent
    cfg = yaml.safe_load((wd / "config/config.yaml").read_text())
    cfg["control"]["tiptilt"]["gain"] = 0.3
    (wd / "config/changed.yaml").write_text(yaml.safe_dump(cfg, sort_keys=True))
    cmd = [sys.executable, "-m", "snakemake", "--snakefile", str(ROOT / "Snakefile"), "--directory", str(wd),
           "--configfile", str(wd / "config/changed.yaml"), "-n", TARGET, *INTEGRATED]
    proc = subprocess.run(cmd, capture_output=True, text=True, timeout=300, cwd=wd)
    assert proc.returncode == 0, proc.stdout[-3000:] + proc.stderr[-3000:]
    assert planned_rules(proc) == {"closed_loop": 1, "vinci": 1, "integrated_report": 1}
