"""Pipeline tier: Snakemake on config/test.yaml in a temporary working directory.

One module-scoped run feeds several checks: the artefacts exist and carry metadata, the paper's Figure 8
effect (white-light-fringe scatter without fringe tracking ≥ 5× with it, and < λ/2 with it), caching
(a DRS parameter reruns only DRS and report; r0 reruns the case stages but no telescope artefact),
bitwise reproducibility, and config errors that stop before any job runs.
"""

import json

import numpy as np
import pytest
import xarray as xr
import yaml

pytestmark = pytest.mark.pipeline


@pytest.fixture(scope="module")
def run(workdir, snakemake):
    wd = workdir("pipeline")
    snakemake(wd, "--cores", "2")
    return wd


def test_artefacts_exist_with_metadata(run):
    for case in ("no_fringe_tracking", "fringe_tracking"):
        d = run / "results" / "cases" / case
        for name in ("geometry.nc", "disturbances.nc", "closed_loop.nc", "vinci.nc", "vinci.fits", "vis2.oifits",
                     "drs.nc"):
            assert (d / name).is_file(), name
        with xr.open_dataset(d / "vinci.nc") as ds:
            for v in ds.data_vars.values():
                if v.dtype.kind in "fiu":
                    assert "units" in v.attrs and "long_name" in v.attrs, v.name
            assert json.loads(ds.attrs["provenance_config"])["vinci"]["n_scans"] == 3
            assert ds.attrs["imod_version"]
    assert (run / "results/telescopes/SID/optics/pupil_field.nc").is_file()
    html = (run / "results/report/index.html").read_text()
    assert "Figure 8" in html and "data:image/png;base64" in html
    assert 'href="../cases/fringe_tracking/drs_report.html"' in html
    assert (run / "results/cases/fringe_tracking/drs_report.html").is_file()


def test_fringe_tracking_stabilises_the_white_light_fringe(run):
    s = json.loads((run / "results/report/summary.json").read_text())
    off, on = s["no_fringe_tracking"], s["fringe_tracking"]
    assert not off["fringe_tracking"] and on["fringe_tracking"]
    # issue 2: scatter without FT ≥ 5× scatter with FT, which stays below λ/2
    assert off["wlf_scatter_m"] >= 5 * on["wlf_scatter_m"]
    assert on["wlf_scatter_m"] < 2.2e-6 / 2
    # the DRS estimate agrees with the true packet position within λ/4 in every scan
    for c in (off, on):
        assert np.allclose(c["white_light_fringe_opd_m"], c["white_light_fringe_opd_true_m"], atol=0.55e-6)


def test_second_run_has_nothing_to_do(run, snakemake, planned_rules):
    assert planned_rules(snakemake(run, "-n")) == {}


@pytest.fixture
def with_change(run, snakemake, planned_rules):
    """``with_change(section, key, value)``: the dry-run plan of the test config with one key changed."""
    def change(section, key, value):
        cfg = yaml.safe_load((run / "config/test.yaml").read_text())
        cfg[section][key] = value
        # sorted keys on purpose: key order must not matter (params are canonicalised)
        (run / "config/test_changed.yaml").write_text(yaml.safe_dump(cfg, sort_keys=True))
        return planned_rules(snakemake(run, "-n", configfile="config/test_changed.yaml"))
    return change


def test_drs_parameter_reruns_only_drs_and_report(with_change):
    rules = with_change("drs", "bootstrap_samples", 321)
    assert rules == {"drs": 2, "drs_report": 2, "report": 1}


def test_r0_reruns_case_stages_but_no_telescope_artefact(with_change):
    rules = with_change("atmosphere", "r0_m", 1.0)
    assert set(rules) == {"disturbances", "closed_loop", "vinci", "vinci_fits", "drs", "drs_report", "report"}
    assert rules["disturbances"] == 2
    assert "pupil_field" not in rules and "array_geometry" not in rules


def test_same_config_gives_identical_artefact_data(run, workdir, snakemake):
    wd = workdir("again")
    snakemake(wd, "--cores", "2", "results/cases/fringe_tracking/vis2.oifits")
    for name in ("disturbances.nc", "closed_loop.nc", "vinci.nc", "drs.nc"):
        a = xr.open_dataset(run / "results/cases/fringe_tracking" / name)
        b = xr.open_dataset(wd / "results/cases/fringe_tracking" / name)
        xr.testing.assert_identical(a, b)
        a.close()
        b.close()
    raw = [(d / "results/cases/fringe_tracking/vinci.fits").read_bytes() for d in (run, wd)]
    assert raw[0] == raw[1]


@pytest.mark.parametrize("section,key,value,expect", [
    ("atmosphere", "r0_m", -1.0, "atmosphere.r0_m"),
    ("vinci", "no_such_key", 1, "no_such_key"),
])
def test_bad_config_stops_before_any_job(workdir, snakemake, section, key, value, expect):
    wd = workdir("bad")
    cfg = yaml.safe_load((wd / "config/test.yaml").read_text())
    cfg[section][key] = value
    (wd / "config/test.yaml").write_text(yaml.safe_dump(cfg))
    proc = snakemake(wd, "--cores", "1", check=False)
    assert proc.returncode != 0
    assert expect in proc.stdout + proc.stderr
    assert not (wd / "results").exists()


def test_unknown_station_stops_before_any_job(workdir, snakemake):
    wd = workdir("badstation")
    cfg = yaml.safe_load((wd / "config/test.yaml").read_text())
    cfg["array"]["arms"][0]["station"] = "Q7"
    (wd / "config/test.yaml").write_text(yaml.safe_dump(cfg))
    proc = snakemake(wd, "--cores", "1", check=False)
    assert proc.returncode != 0
    assert "array.arms[0].station" in proc.stdout + proc.stderr and "'Q7'" in proc.stdout + proc.stderr
    assert not (wd / "results").exists()


def test_time_coordinates_carry_cf_units_and_long_jobs_log_progress(run):
    """Issue 16: every coordinate named ``time`` of every netCDF artefact is a CF epoch (seconds since the batch
    start, read back as float seconds), and the closed-loop, disturbance, VINCI and DRS rule logs say what the job
    does with its sizes and how long it took."""
    import re

    from imod.io.netcdf import read_dataset

    seen = 0
    for path in sorted((run / "results").rglob("*.nc")):
        with xr.open_dataset(path, decode_times=False) as ds:
            if "time" not in ds.variables:
                continue
            a = ds["time"].attrs
            assert re.match(r"^seconds since \d{4}-\d\d-\d\dT\d\d:\d\d:\d\d", a.get("units", "")), (path, a)
            assert a.get("calendar") in ("standard", "proleptic_gregorian") and a.get("standard_name") == "time", path
            seen += 1
        assert read_dataset(path)["time"].dtype == np.float64, path
    assert seen >= 8                                # geometry, disturbances, closed_loop, vinci of both cases
    for rule, start in (("closed_loop", "closed loop: piston model, 2 arms, "),
                        ("disturbances", "disturbances: 2 arms, "), ("vinci", "vinci: 3 scans of "), ("drs", "drs: ")):
        log = (run / "results/logs" / rule / "fringe_tracking.log").read_text()
        assert start in log, (rule, log)
        assert re.search(r"done in \d+\.\d s", log), (rule, log)
