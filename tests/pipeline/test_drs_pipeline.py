"""Pipeline tier for the DRS: users' raw files under data/observations/ are found by the wildcard rule,
reduced, calibrated with a raw calibrator file named in the config, and reported; a bad raw file stops its
job with a message naming the file and HDU and leaves no output. Runs Snakemake in a temporary directory on
small synthetic files (no simulation stage runs), ~30 s.
"""

import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import xarray as xr
import yaml
from astropy.io import fits

from imod.config.stations import load_station_table, station_staxyz_m
from imod.drs.calibration import uniform_disk_vis2_broadband
from imod.drs.oifits import read_oifits_vis2
from imod.report.html import data_uri

ROOT = Path(__file__).resolve().parents[2]
pytestmark = pytest.mark.pipeline


def snakemake(wd, *targets, check=True):
    cmd = [sys.executable, "-m", "snakemake", "--snakefile", str(ROOT / "Snakefile"), "--directory", str(wd),
           "--configfile", str(wd / "config/test.yaml"), "--cores", "2", *targets]
    proc = subprocess.run(cmd, capture_output=True, text=True, timeout=600, cwd=wd)
    if check and proc.returncode != 0:
        raise AssertionError(f"snakemake failed:\n{proc.stdout[-4000:]}\n{proc.stderr[-4000:]}")
    return proc


@pytest.fixture(scope="module")
def wd(tmp_path_factory, synth):
    wd = tmp_path_factory.mktemp("drs_pipeline")
    shutil.copytree(ROOT / "config", wd / "config")
    shutil.copytree(ROOT / "data", wd / "data", ignore=shutil.ignore_patterns("observations"))
    obs = wd / "data" / "observations"
    obs.mkdir()
    t2 = 0.8
    v2cal = uniform_disk_vis2_broadband(2.0, 56.5, 2e-6, 2.4e-6, "flat_wavenumber")
    synth.write(obs / "star.fits", synth.make_scans(n_scans=30, vis2=0.45 * t2, seed=51)[0], "STAR")
    synth.write(obs / "cal.fits", synth.make_scans(n_scans=30, vis2=v2cal * t2, seed=52)[0], "CAL")
    synth.write(obs / "broken.fits", synth.make_scans(n_scans=2, vis2=0.5, seed=53)[0], "BROKEN")
    with fits.open(obs / "broken.fits") as h:
        fits.HDUList([h[0], h["IMAGING_DETECTOR"]]).writeto(obs / "broken.fits", overwrite=True)
    cfg = yaml.safe_load((wd / "config/test.yaml").read_text())
    cfg["drs"]["band_shape"] = "flat_wavenumber"    # the synthetic generator's band
    cfg["drs"]["calibrator"] = {"file": "data/observations/cal.fits", "uniform_disk_diameter_mas": 2.0,
                                "uniform_disk_diameter_err_mas": 0.05}
    (wd / "config/test.yaml").write_text(yaml.safe_dump(cfg))
    snakemake(wd, "results/observations/star/vis2.oifits", "results/observations/star/drs_report.html",
              "results/observations/cal/vis2.oifits")
    return wd


def test_observation_reduced_and_calibrated(wd):
    d = wd / "results/observations/star"
    ds = xr.open_dataset(d / "drs.nc")
    v2, err = float(ds.vis2_calibrated), float(ds.vis2_calibrated_err)
    assert abs(v2 - 0.45) < 0.015 and abs(v2 - 0.45) < 3 * err
    oi = read_oifits_vis2(d / "vis2.oifits")
    assert oi["calibrated"] and oi["vis2"][0] == pytest.approx(v2)
    assert oi["header"]["VISCAL"] == "CALIBRATED" and oi["header"]["PRODCATG"] == "SCIENCE.VISIBILITY"
    # OI_ARRAY STAXYZ: the station table's E0 and G0 in the geocentric frame (issue 14)
    table = load_station_table(wd / "data/vlti_stations.csv")
    np.testing.assert_allclose(oi["station_xyz_m"], station_staxyz_m(["E0", "G0"], table), atol=1e-9)
    ds.close()
    # the calibrator file itself is not calibrated by itself: its OIFITS holds mu2
    cal = read_oifits_vis2(wd / "results/observations/cal/vis2.oifits")
    v2cal = uniform_disk_vis2_broadband(2.0, 56.5, 2e-6, 2.4e-6, "flat_wavenumber")
    assert not cal["calibrated"] and cal["vis2"][0] == pytest.approx(0.8 * v2cal, abs=0.01)


def test_visibility_report_written(wd):
    d = wd / "results/observations/star"
    page = (d / "drs_report.html").read_text()
    assert "Figure 4" in page and "Rejected scans" in page and "T² =" in page
    for name in ("drs_mu2_per_scan.png", "drs_mu2_histogram.png", "drs_fourier_vs_wavelet.png",
                 "drs_transfer_function.png"):
        assert (d / name).stat().st_size > 5000, name
        assert f'alt="{name}"' in page
        assert data_uri((d / name).read_bytes()) in page            # embedded: the page stands alone


def test_bad_raw_file_fails_naming_file_and_hdu_and_writes_nothing(wd):
    proc = snakemake(wd, "results/observations/broken/vis2.oifits", check=False)
    assert proc.returncode != 0
    text = proc.stdout + proc.stderr + "".join(
        p.read_text() for p in (wd / "results/logs/drs_observation").glob("broken*.log"))
    assert "broken.fits" in text and "HDU IMAGING_DATA is missing" in text
    assert not (wd / "results/observations/broken/vis2.oifits").exists()
    assert not (wd / "results/observations/broken/drs.nc").exists()
