"""Tests of the OIFITS 2 writer/reader (imod.drs.oifits), checked with the independent ``oifits`` package."""

from __future__ import annotations

import warnings

import numpy as np
import oifits
import pytest
from astropy.io import fits

from imod.drs import oifits as imod_oifits
from imod.drs.oifits import (
    OiArray,
    OifitsFormatError,
    OiHeader,
    OiTarget,
    OiVis2,
    OiWavelength,
    read_oifits_vis2,
    write_oifits_vis2,
)


def _kwargs(**over):
    kw = {
        "target_name": "HD 128620", "ra_deg": 219.9021, "dec_deg": -60.8340,
        "mjd": np.array([52685.10, 52685.12, 52685.15]), "int_time_s": np.array([320.0, 310.0, 300.0]),
        "vis2": np.array([0.512, 0.498, 0.505]), "vis2_err": np.array([0.004, 0.005, 0.0045]),
        "ucoord_m": np.array([14.1, 14.3, 14.6]), "vcoord_m": np.array([-7.2, -6.9, -6.5]),
        "eff_wave_m": 2.18e-6, "eff_band_m": 0.4e-6, "station_names": ["E0", "G0"],
        "station_xyz_m": np.array([[-4.0, 20.1, 2.0], [-5.5, 36.0, 3.1]]),
        "telescope_names": ["SID1", "SID2"],
        "diameters_m": [0.4, 0.4], "date_obs": "2003-02-15T02:24:00.000", "calibrated": False,
        "extra_header": {"HIERARCH IMOD DRS APODIZATION": "tukey(alpha=0.5)",
                         "HISTORY": "reduce_batch seed=0"},
        "category": "SCI",
    }
    kw.update(over)
    return kw


def _tables(**over):
    """``_kwargs`` as the writer's per-table objects (the arguments of write_oifits_vis2 after ``path``)."""
    kw = _kwargs(**over)
    return {"target": OiTarget(kw["target_name"], kw["ra_deg"], kw["dec_deg"], category=kw["category"]),
            "array": OiArray(kw["station_names"], kw["telescope_names"], kw["diameters_m"], kw["station_xyz_m"]),
            "wavelength": OiWavelength(kw["eff_wave_m"], kw["eff_band_m"]),
            "vis2": OiVis2(kw["vis2"], kw["vis2_err"], kw["mjd"], kw["int_time_s"], kw["ucoord_m"], kw["vcoord_m"],
                           calibrated=kw["calibrated"]),
            "header": OiHeader(kw["date_obs"], extra_header=kw["extra_header"])}


def _open_independent(path):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", ResourceWarning)  # oifits.open leaves its file handle to the GC
        return oifits.open(str(path), quiet=True)


def test_independent_reader_validates_and_values_round_trip(tmp_path, capsys):
    path = write_oifits_vis2(tmp_path / "t.oifits", **_tables())
    obj = _open_independent(path)
    assert obj.isconsistent()
    assert obj.isvalid()
    assert "ERROR" not in capsys.readouterr().out
    assert len(obj.vis2) == 3
    kw = _kwargs()
    for k, meas in enumerate(obj.vis2):
        assert meas.revision == 2
        assert meas.vis2data[0] == kw["vis2"][k] and meas.vis2err[0] == kw["vis2_err"][k]
        assert meas.ucoord == kw["ucoord_m"][k] and meas.vcoord == kw["vcoord_m"][k]
        assert meas.int_time == kw["int_time_s"][k]
        assert not meas.flag[0]
        assert [s.sta_name for s in meas.station] == ["E0", "G0"]
        assert meas.target.target == "HD 128620"
        assert meas.wavelength.eff_wave[0] == pytest.approx(2.18e-6, rel=1e-7)
    # oifits rebuilds the epoch from MJD (TIME is 0): 52685.12 d = 2003-02-15 02:52:48
    assert obj.vis2[1].timeobs.isoformat(timespec="seconds") == "2003-02-15T02:52:48"
    assert obj.target[0].revision == 2 and obj.target[0].category == "SCI"
    assert obj.wavelength["VINCI_K"].revision == 2
    array = obj.array["VLTI"]
    assert array.revision == 2 and array.frame == "GEOCENTRIC"
    np.testing.assert_array_equal(array.arrxyz, imod_oifits.VLTI_ARRAY_CENTRE_M)
    assert [s.tel_name for s in array.station] == ["SID1", "SID2"]
    assert array.station[0].fov == pytest.approx(2.18e-6 / 0.4 * 206264.806, rel=1e-6)
    assert array.station[0].fovtype == "FWHM"


def test_oifits2_structure_and_astropy_verify(tmp_path):
    path = write_oifits_vis2(tmp_path / "t.oifits", **_tables())
    with fits.open(path) as hdul:
        hdul.verify("exception")
        assert [h.name for h in hdul] == ["PRIMARY", "OI_TARGET", "OI_ARRAY", "OI_WAVELENGTH", "OI_VIS2"]
        prim = hdul[0].header
        for key in ("ORIGIN", "DATE", "DATE-OBS", "CONTENT", "TELESCOP", "INSTRUME", "OBSERVER", "INSMODE",
                    "OBJECT"):
            assert key in prim, key
        assert prim["CONTENT"] == "OIFITS2" and prim["INSTRUME"] == "VINCI" and prim["OBJECT"] == "HD 128620"
        assert prim["DATE"] == "2003-02-15T02:24:00"  # deterministic, derived from DATE-OBS
        assert prim["CALSTAT"] == "U"
        assert any("UNCALIBRATED squared coherence factor" in str(c) for c in prim["COMMENT"])
        assert prim["HIERARCH IMOD DRS APODIZATION"] == "tukey(alpha=0.5)"
        for name in ("OI_TARGET", "OI_ARRAY", "OI_WAVELENGTH", "OI_VIS2"):
            assert hdul[name].header["OI_REVN"] == 2, name
        vis = hdul["OI_VIS2"]
        np.testing.assert_array_equal(vis.data["TIME"], 0.0)
        assert vis.header["DATE-OBS"] == "2003-02-15"
        assert vis.header["ARRNAME"] == hdul["OI_ARRAY"].header["ARRNAME"] == "VLTI"
        assert vis.header["INSNAME"] == hdul["OI_WAVELENGTH"].header["INSNAME"] == "VINCI_K"
        np.testing.assert_array_equal(vis.data["STA_INDEX"], [[1, 2]] * 3)
        np.testing.assert_array_equal(vis.data["TARGET_ID"], 1)
        assert set(vis.data["STA_INDEX"].ravel()) <= set(hdul["OI_ARRAY"].data["STA_INDEX"])
        assert {c.name for c in hdul["OI_ARRAY"].columns} >= {"TEL_NAME", "STA_NAME", "STA_INDEX", "DIAMETER",
                                                               "STAXYZ", "FOV", "FOVTYPE"}
        assert hdul["OI_ARRAY"].header["ARRAYY"] == -5464447.67009
        np.testing.assert_array_equal(hdul["OI_ARRAY"].data["STAXYZ"], _kwargs()["station_xyz_m"])


def test_calibrated_flag_and_minimal_reader(tmp_path):
    path = write_oifits_vis2(tmp_path / "cal.oifits",
                             **_tables(calibrated=True, vis2_err=[0.004, np.nan, 0.0045]))
    d = read_oifits_vis2(path)
    assert d["calibrated"] is True and d["header"]["CALSTAT"] == "C"
    np.testing.assert_array_equal(d["vis2"], _kwargs()["vis2"])
    np.testing.assert_array_equal(d["flag"], [False, True, False])  # non-finite error -> flagged
    np.testing.assert_array_equal(d["mjd"], _kwargs()["mjd"])
    assert d["station_names"] == ["E0", "G0"] and d["telescope_names"] == ["SID1", "SID2"]
    assert d["target_name"] == "HD 128620" and d["insname"] == "VINCI_K" and d["arrname"] == "VLTI"
    assert d["eff_wave_m"] == pytest.approx(2.18e-6, rel=1e-7)
    assert read_oifits_vis2(write_oifits_vis2(tmp_path / "u.oifits", **_tables()))["calibrated"] is False


def test_deterministic_bytes_and_atomic_write(tmp_path, monkeypatch):
    a = write_oifits_vis2(tmp_path / "a.oifits", **_tables())
    b = write_oifits_vis2(tmp_path / "b.oifits", **_tables())
    assert a.read_bytes() == b.read_bytes()

    def broken(self, name, *args, **kwargs):
        with open(name, "wb") as fh:
            fh.write(b"SIMPLE")
        raise OSError("disk full")

    monkeypatch.setattr(imod_oifits.fits.HDUList, "writeto", broken)
    with pytest.raises(OSError, match="disk full"):
        write_oifits_vis2(tmp_path / "c.oifits", **_tables())
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a.oifits", "b.oifits"]


def test_bad_arguments(tmp_path):
    with pytest.raises(OifitsFormatError, match="vis2_err has shape"):
        write_oifits_vis2(tmp_path / "x.oifits", **_tables(vis2_err=[0.1, 0.2]))
    with pytest.raises(OifitsFormatError, match="station_xyz_m has shape"):
        write_oifits_vis2(tmp_path / "x.oifits", **_tables(station_xyz_m=np.zeros(3)))
    with pytest.raises(OifitsFormatError, match="date_obs"):
        write_oifits_vis2(tmp_path / "x.oifits", **_tables(date_obs="15/02/2003"))
    assert list(tmp_path.iterdir()) == []
    with pytest.raises(FileNotFoundError):
        read_oifits_vis2(tmp_path / "absent.oifits")


def test_calibration_keywords_users_tools_read(tmp_path):
    """PRODCATG (ESO SDP) and VISCAL (PMOIRED's loadOI reads both) follow CALSTAT."""
    for calibrated, calstat, prodcatg, viscal in ((True, "C", "SCIENCE.VISIBILITY", "CALIBRATED"),
                                                  (False, "U", "SCIENCE.VISIBILITY.UNCALIBRATED", "UNCALIBRATED")):
        path = write_oifits_vis2(tmp_path / f"{calstat}.oifits", **_tables(calibrated=calibrated))
        with fits.open(path) as hdul:
            prim = hdul[0].header
            assert (prim["CALSTAT"], prim["PRODCATG"], prim["VISCAL"]) == (calstat, prodcatg, viscal)
            assert "verbose=False" in str(prim["COMMENT"])


def _night_tables():
    from imod.config.stations import load_station_table, station_staxyz_m
    from imod.drs.oifits import write_oifits_vis2_multi

    table = load_station_table(imod_oifits.Path(__file__).resolve().parents[2] / "data/vlti_stations.csv")
    xyz = station_staxyz_m(["U1", "U3", "U4"], table)
    targets = [OiTarget("STAR A", 10.0, -40.0, category="SCI"), OiTarget("STAR B", 20.0, -20.0, category="SCI")]
    vis2 = OiVis2([0.8, 0.6, 0.79, 0.55], [0.01] * 4, [52685.1, 52685.2, 52685.3, 52685.4], 60.0,
                  [50.0, 60.0, 70.0, 40.0], [80.0, 70.0, 60.0, 30.0], calibrated=True, target_id=[1, 2, 1, 2],
                  sta_index=[[1, 2], [1, 2], [1, 3], [2, 3]])
    array = OiArray(["U1", "U3", "U4"], ["UT1", "UT3", "UT4"], [8.2] * 3, xyz)
    return write_oifits_vis2_multi, targets, array, vis2, table, xyz


def test_multi_target_file_valid_for_independent_reader(tmp_path, capsys):
    write_multi, targets, array, vis2, _, _ = _night_tables()
    path = write_multi(tmp_path / "night.oifits", targets, array, OiWavelength(2.2e-6, 0.4e-6), vis2,
                       OiHeader("2003-02-15T03:00:00"))
    obj = _open_independent(path)
    assert obj.isconsistent() and obj.isvalid()
    assert "ERROR" not in capsys.readouterr().out
    assert [m.target.target for m in obj.vis2] == ["STAR A", "STAR B", "STAR A", "STAR B"]
    assert [[s.sta_name for s in m.station] for m in obj.vis2][2:] == [["U1", "U4"], ["U3", "U4"]]
    d = read_oifits_vis2(path)
    assert d["target_names"] == ["STAR A", "STAR B"] and d["target_id"].tolist() == [1, 2, 1, 2]
    assert d["header"]["OBJECT"] == "MULTI" and "RA" not in d["header"] and d["calibrated"]
    with pytest.raises(OifitsFormatError, match="target_id spans"):
        write_multi(tmp_path / "x.oifits", targets[:1], array, OiWavelength(2.2e-6, 0.4e-6), vis2,
                    OiHeader("2003-02-15T03:00:00"))


def test_staxyz_is_the_station_table_rotated_to_geocentric(tmp_path):
    _, _, _, _, table, xyz = _night_tables()
    xyz = np.asarray(xyz)
    enu = np.array([[table[s]["E_m"], table[s]["N_m"], table[s]["U_m"]] for s in ("U1", "U3", "U4")])
    for i, j in ((0, 1), (0, 2), (1, 2)):
        # a rotation: baseline lengths from STAXYZ equal the station table's to 1 mm
        assert abs(np.linalg.norm(xyz[j] - xyz[i]) - np.linalg.norm(enu[j] - enu[i])) < 1e-3
    # geocentric frame: the local Up of the array centre is the radial direction of VLTI_ARRAY_CENTRE_M, so a
    # station at U = 0 has an offset perpendicular to it (horizontal), and North has a +Z component (south of
    # the equator the northward tangent points towards the pole)
    centre = np.asarray(imod_oifits.VLTI_ARRAY_CENTRE_M)
    up = centre / np.linalg.norm(centre)
    assert np.all(np.abs(xyz @ up) < 0.05 * np.linalg.norm(xyz, axis=1))
    from imod.config.stations import station_staxyz_m
    north = np.asarray(station_staxyz_m(["N"], {"N": {"E_m": 0.0, "N_m": 100.0, "U_m": 0.0}})[0])
    assert north[2] > 90 and abs(north @ up) < 0.2
    # UT1-UT3 is 102.4 m long (ESO VisCalc station table)
    assert np.linalg.norm(xyz[1] - xyz[0]) == pytest.approx(102.43, abs=0.01)
