"""A night of VINCI files (issue 14): the observing sheet, the transfer function interpolated between calibrators
(imod.drs.night), the night stage (imod.pipeline.night) on a simulated night with a known answer
(imod.drs.simulate_night), and the flags of nights with one calibrator or none."""

from __future__ import annotations

import json
import shutil

import numpy as np
import pytest
from scipy import stats

from imod.drs.night import (
    CalibratorPoint,
    SheetError,
    calibrate_night,
    fit_uniform_disk,
    interpolate_transfer_function,
    interpolation_weights,
    read_observations,
)
from imod.drs.oifits import read_oifits_vis2
from imod.drs.simulate_night import simulate_night
from imod.pipeline.night import night_stage

HEADER = "file,role,object,uniform_disk_diameter_mas,uniform_disk_diameter_err_mas\n"
BAND = (2.0e-6, 2.4e-6, "flat_wavelength")


@pytest.fixture(scope="module")
def night(tmp_path_factory, repo_root):
    d = tmp_path_factory.mktemp("night") / "sim"
    truth = simulate_night(d, station_table=repo_root / "data/vlti_stations.csv", n_scans=8)
    ds = night_stage(str(d / "observations.csv"), str(d / "vis2.oifits"), night="sim",
                     station_table=str(repo_root / "data/vlti_stations.csv"))
    return d, truth, ds


def _sheet(tmp_path, body):
    p = tmp_path / "observations.csv"
    p.write_text(HEADER + body)
    return p


def test_sheet_errors_name_sheet_row_and_column(tmp_path):
    p = _sheet(tmp_path, "a.fits,target,A,,\nb.fits,calib,B,0.5,0.05\nc.fits,calibrator,C,,0.1\n"
                         "d.fits,calibrator,D,-1,0.1\ne.fits,target,E,nan,\n")
    with pytest.raises(SheetError) as exc:
        read_observations(p)
    msg = str(exc.value)
    assert f"{p}: row 2 column role" in msg and "'calib' is not one of" in msg
    assert f"{p}: row 3 column uniform_disk_diameter_mas" in msg          # a calibrator needs its diameter
    assert f"{p}: row 4 column uniform_disk_diameter_mas" in msg and "minimum" in msg
    assert f"{p}: row 5 column uniform_disk_diameter_mas" in msg and "not a finite number" in msg
    assert "row 1" not in msg
    with pytest.raises(SheetError, match="lacks column"):
        (tmp_path / "bad.csv").write_text("file,role\na.fits,target\n")
        read_observations(tmp_path / "bad.csv")
    with pytest.raises(SheetError, match="not found"):
        read_observations(tmp_path / "none.csv")
    rows = read_observations(_sheet(tmp_path, "a.fits,target,A,,\nb.fits,calibrator,B,0.5,0.05\n"))
    assert [r.row for r in rows] == [1, 2] and rows[1].diameter_mas == 0.5 and np.isnan(rows[0].diameter_mas)
    assert rows[0].path == str(tmp_path / "a.fits")


def test_interpolation_weights_and_error_propagation():
    w = interpolation_weights([1.0, 0.0, 2.0], [-1.0, 0.25, 1.5, 3.0])
    np.testing.assert_allclose(w, [[0, 1, 0], [0.25, 0.75, 0], [0.5, 0, 0.5], [0, 0, 1]])
    pts = [CalibratorPoint(0.0, 0.8, 0.01, 0.05, "C1", 0.1, 0.9), CalibratorPoint(1.0, 0.7, 0.02, 0.04, "C1", 0.1, 0.9),
           CalibratorPoint(2.0, 0.6, 0.01, 0.03, "C2", 0.2, 0.9)]
    tf = interpolate_transfer_function(pts, [0.5, 1.5])
    np.testing.assert_allclose(tf["t2"], [0.75, 0.65])
    np.testing.assert_allclose(tf["t2_err_stat"], [np.hypot(0.005, 0.01), np.hypot(0.01, 0.005)])
    # the same star's diameter error adds linearly (correlated), different stars in quadrature
    np.testing.assert_allclose(tf["t2_err_sys"], [(0.5 * 0.05 + 0.5 * 0.04) * 0.1,
                                                  np.hypot(0.5 * 0.04 * 0.1, 0.5 * 0.03 * 0.2)])
    cal = calibrate_night([0.6, 0.3], [0.006, 0.003], [0.5, 1.5], pts)
    np.testing.assert_allclose(cal["vis2"], [0.6 / 0.75, 0.3 / 0.65])
    np.testing.assert_allclose(cal["vis2_err"], np.hypot(cal["vis2_err_stat"], cal["vis2_err_sys"]))
    np.testing.assert_allclose(cal["vis2_err_sys"], cal["vis2"] * tf["t2_err_sys"] / tf["t2"])


def test_simulated_night_every_target_within_error_of_truth(night):
    d, truth, ds = night
    role = [str(r) for r in ds["role"].values]
    i = [k for k, r in enumerate(role) if r == "target"]
    true = np.array([truth["files"][k]["vis2_true"] for k in i])
    v2, err = ds["vis2"].values[i], ds["vis2_err"].values[i]
    z = (v2 - true) / err
    assert len(i) == 6 and np.all(np.abs(z) < 3), z
    # chi2 of all targets consistent with the statistical errors (two-sided 99 % interval of chi2 with 6 dof): the
    # simulated calibrators have exactly the sheet's diameters, so the systematic part is not realised here (it is
    # common to the targets, not independent per point; test_interpolation_weights_and_error_propagation checks it)
    chi2 = float(np.sum(((v2 - true) / ds["vis2_err_stat"].values[i]) ** 2))
    assert stats.chi2.ppf(0.005, len(i)) < chi2 < stats.chi2.ppf(0.995, len(i)), chi2
    np.testing.assert_allclose(ds["vis2_err"].values[i], np.hypot(ds["vis2_err_stat"].values[i],
                                                                  ds["vis2_err_sys"].values[i]))
    assert np.all(ds["vis2_err_stat"].values[i] > 0) and np.all(ds["vis2_err_sys"].values[i] > 0)
    # the transfer function drifted (> 10 % over the night) and was followed
    cal = [k for k, r in enumerate(role) if r == "calibrator"]
    t2 = ds["t2"].values[cal]
    assert t2.max() - t2.min() > 0.08
    np.testing.assert_allclose(t2, [truth["files"][k]["t2_true"] for k in cal], rtol=0.02)
    assert ds.attrs["flags"] == "none" and int(ds["extrapolated"].values[i].sum()) == 0


def test_simulated_night_uniform_disk_diameters_recovered(night):
    d, truth, ds = night
    role, obj = [str(r) for r in ds["role"].values], [str(o) for o in ds["object"].values]
    for star in ("SIM_TGT_A", "SIM_TGT_B", "SIM_TGT_C"):
        i = [k for k in range(len(role)) if obj[k] == star]
        f = fit_uniform_disk(ds["vis2"].values[i], ds["vis2_err_stat"].values[i], ds["baseline_m"].values[i], BAND,
                             vis2_err_sys=ds["vis2_err_sys"].values[i])
        true = truth["stars"][star]["diameter_mas"]
        # the simulated calibrators have exactly the sheet's diameters: only the statistical error is realised
        assert abs(f["diameter_mas"] - true) < 3 * f["diameter_err_stat_mas"], (star, f, true)
        assert 0 < f["diameter_err_stat_mas"] < f["diameter_err_mas"] < 0.1 * true
        assert f["diameter_err_mas"] == pytest.approx(np.hypot(f["diameter_err_stat_mas"], f["diameter_err_sys_mas"]))
        # without the split (total errors as independent) the same diameter within the errors
        g = fit_uniform_disk(ds["vis2"].values[i], ds["vis2_err"].values[i], ds["baseline_m"].values[i], BAND)
        assert abs(g["diameter_mas"] - f["diameter_mas"]) < g["diameter_err_mas"] and g["diameter_err_sys_mas"] == 0


def test_bad_files_reported_with_row_while_others_reduce(night, tmp_path):
    d, truth, _ = night
    for f in d.glob("*.fits"):
        shutil.copy(f, tmp_path / f.name)
    (tmp_path / "corrupt.fits").write_bytes(b"not a fits file at all" * 100)
    from astropy.io import fits
    fits.PrimaryHDU().writeto(tmp_path / "empty.fits")
    sheet = (d / "observations.csv").read_text() + ("gone.fits,target,SIM_TGT_A,,\ncorrupt.fits,target,SIM_TGT_B,,\n"
                                                    "empty.fits,calibrator,SIM_CAL_1,0.6,0.05\n")
    (tmp_path / "observations.csv").write_text(sheet)
    ds = night_stage(str(tmp_path / "observations.csv"), str(tmp_path / "vis2.oifits"), night="bad")
    status = dict(zip(ds["row"].values.tolist(), [str(s) for s in ds["status"].values], strict=True))
    assert status[14] == "missing" and status[15] == "unreadable" and status[16] == "not_vinci"
    assert [status[k] for k in range(1, 14)] == ["ok"] * 13
    assert "IMAGING_DATA" in str(ds["reason"].values[15]) or "IMAGING" in str(ds["reason"].values[15])
    assert read_oifits_vis2(tmp_path / "vis2.oifits")["vis2"].size == 6


def _subset(d, tmp_path, keep):
    lines = (d / "observations.csv").read_text().splitlines()
    for ln in lines[1:]:
        shutil.copy(d / ln.split(",")[0], tmp_path / ln.split(",")[0])
    (tmp_path / "observations.csv").write_text("\n".join([lines[0]] + [lines[k] for k in keep]) + "\n")
    return tmp_path / "observations.csv"


def test_single_calibrator_night_constant_and_flagged(night, tmp_path):
    d, truth, _ = night
    sheet = _subset(d, tmp_path, [1, 2, 4, 6])       # CAL_1 at the start, then targets A, B, C
    ds = night_stage(str(sheet), str(tmp_path / "vis2.oifits"), night="one")
    assert "SINGLE_CALIBRATOR" in ds.attrs["flags"] and "ONE_CALIBRATOR_STAR" in ds.attrs["flags"]
    t2 = ds["t2"].values
    assert np.all(t2 == t2[0]) and ds["extrapolated"].values[1:].all()
    oi = read_oifits_vis2(tmp_path / "vis2.oifits")
    assert oi["calibrated"]
    from astropy.io import fits
    with fits.open(tmp_path / "vis2.oifits") as h:
        assert "SINGLE_CALIBRATOR" in str(h[0].header["COMMENT"])


def test_no_calibrator_night_uncalibrated_and_flagged(night, tmp_path):
    d, truth, _ = night
    sheet = _subset(d, tmp_path, [2, 4])
    ds = night_stage(str(sheet), str(tmp_path / "vis2.oifits"), night="none")
    assert "NO_CALIBRATOR" in ds.attrs["flags"] and ds.attrs["calibrated"] == 0
    oi = read_oifits_vis2(tmp_path / "vis2.oifits")
    assert not oi["calibrated"] and oi["header"]["VISCAL"] == "UNCALIBRATED"
    assert oi["header"]["PRODCATG"] == "SCIENCE.VISIBILITY.UNCALIBRATED"
    np.testing.assert_allclose(oi["vis2"], ds["mu2"].values)
    assert json.loads((d / "truth.json").read_text())["seed"] == 20031


def test_simulate_night_cli_is_seeded_and_writes_a_readable_sheet(tmp_path, repo_root, capsys):
    from imod.drs.simulate_night import main

    table = str(repo_root / "data/vlti_stations.csv")
    for name in ("a", "b"):
        assert main([str(tmp_path / name), "--n-scans", "2", "--station-table", table]) == 0
    assert "13 files written" in capsys.readouterr().out
    rows = read_observations(tmp_path / "a" / "observations.csv")
    assert len(rows) == 13 and {r.role for r in rows} == {"target", "calibrator"}
    assert all((tmp_path / "a" / r.file).is_file() for r in rows)
    # every draw from the seed: the same seed gives the same bytes
    assert all((tmp_path / "a" / r.file).read_bytes() == (tmp_path / "b" / r.file).read_bytes() for r in rows)


def test_oifits_validator_accepts_the_night_and_single_files(night, tmp_path, capsys, repo_root):
    import warnings

    import oifits

    from imod.pipeline.drs import drs_stage

    d, truth, _ = night
    cal = {"file": str(d / truth["files"][0]["file"]), "uniform_disk_diameter_mas": 0.6,
           "uniform_disk_diameter_err_mas": 0.05}
    drs_stage(str(d / truth["files"][1]["file"]), str(tmp_path / "single.oifits"), calibrator=cal,
              calibrator_input=cal["file"], station_table=str(repo_root / "data/vlti_stations.csv"))
    for path in (d / "vis2.oifits", tmp_path / "single.oifits"):
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", ResourceWarning)
            obj = oifits.open(str(path), quiet=True)
        assert obj.isconsistent() and obj.isvalid(), path
    assert "ERROR" not in capsys.readouterr().out
    assert len(oifits.open(str(d / "vis2.oifits"), quiet=True).vis2) == 6
