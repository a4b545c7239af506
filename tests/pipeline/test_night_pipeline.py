"""Pipeline tier for a night (issue 14): a simulated night under data/nights/<night>/ (imod.drs.simulate_night)
is reduced by rules ``night`` and ``night_report`` into one merged calibrated OIFITS v2, the per-file table and
the report; a file named in the sheet but missing is reported with its row while the others reduce. Runs
Snakemake in a temporary directory (no simulation stage runs), ~30 s.
"""

import json

import numpy as np
import pytest
import xarray as xr

from imod.drs.oifits import read_oifits_vis2
from imod.drs.simulate_night import simulate_night
from imod.report.html import data_uri

pytestmark = pytest.mark.pipeline


@pytest.fixture(scope="module")
def wd(workdir, snakemake):
    wd = workdir("night_pipeline")
    night = wd / "data" / "nights" / "sim"
    simulate_night(night, station_table=wd / "data" / "vlti_stations.csv", n_scans=8)
    with (night / "observations.csv").open("a") as fh:
        fh.write("VINCI_999_GONE.fits,target,SIM_TGT_A,,\n")      # named in the sheet, not on disk
    snakemake(wd, "--cores", "2",
              "results/nights/sim/vis2.oifits", "results/nights/sim/report.html")
    return wd


def test_night_oifits_every_target_calibrated_within_error(wd):
    truth = json.loads((wd / "data/nights/sim/truth.json").read_text())
    oi = read_oifits_vis2(wd / "results/nights/sim/vis2.oifits")
    assert oi["calibrated"] and oi["header"]["VISCAL"] == "CALIBRATED"
    assert oi["header"]["PRODCATG"] == "SCIENCE.VISIBILITY" and oi["header"]["OBJECT"] == "MULTI"
    assert sorted(oi["target_names"]) == ["SIM_TGT_A", "SIM_TGT_B", "SIM_TGT_C"]
    tg = [f for f in truth["files"] if f["role"] == "target"]
    assert oi["vis2"].size == len(tg) == 6
    true = np.array([f["vis2_true"] for f in tg])
    z = (oi["vis2"] - true) / oi["vis2_err"]
    assert np.all(np.abs(z) < 3), z
    assert np.any(np.abs(oi["station_xyz_m"]) > 1)             # real STAXYZ, not zeros


def test_night_table_reports_missing_row_and_report_written(wd):
    ds = xr.open_dataset(wd / "results/nights/sim/night.nc")
    status, rows = [str(s) for s in ds["status"].values], ds["row"].values
    assert status[-1] == "missing" and rows[-1] == 14 and "VINCI_999_GONE.fits" in str(ds["reason"].values[-1])
    assert status[:-1] == ["ok"] * 13
    ds.close()
    d = wd / "results/nights/sim"
    page = (d / "report.html").read_text()
    assert "Uniform-disk fits" in page and "missing" in page and "Rejected scans" in page
    for name in ("night_transfer_function.png", "night_vis2.png", "night_qc.png"):
        assert (d / name).stat().st_size > 5000, name
        assert f'alt="{name}"' in page
        assert data_uri((d / name).read_bytes()) in page            # embedded: the page stands alone


def test_bad_sheet_stops_planning_naming_sheet_row_and_column(wd, snakemake):
    bad = wd / "data/nights/bad"
    bad.mkdir()
    (bad / "observations.csv").write_text("file,role,object,uniform_disk_diameter_mas,uniform_disk_diameter_err_mas\n"
                                          "x.fits,target,X,,\ny.fits,calibratr,Y,0.5,0.05\n")
    proc = snakemake(wd, "-n", "results/nights/bad/vis2.oifits", check=False)
    text = proc.stdout + proc.stderr
    assert proc.returncode != 0
    assert "data/nights/bad/observations.csv: row 2 column role" in text and "'calibratr' is not one of" in text
