"""Our OIFITS files in PMOIRED (issue 14, "OIFITS that users' tools read"): a single case calibrated by the DRS stage
and a night's merged file load in PMOIRED 26.10.1 (``pmoired.OI``), its calibrated flag is set from our keywords
(``VISCAL``, ``PRODCATG``), and PMOIRED's uniform-disk fit of the simulated night gives the known diameters within
their errors. PMOIRED runs with matplotlib's Agg backend and with network connections refused (it imports
astroquery; loading and fitting must not need the network)."""

from __future__ import annotations

import socket
import warnings

import matplotlib
import numpy as np
import pytest

from imod.drs.calibration import uniform_disk_vis2_broadband

matplotlib.use("Agg")
pmoired = pytest.importorskip("pmoired")


@pytest.fixture(autouse=True)
def no_network(monkeypatch):
    def refuse(*args, **kwargs):
        raise OSError("network access refused in tests")
    monkeypatch.setattr(socket.socket, "connect", refuse)
    monkeypatch.setattr(socket, "create_connection", refuse)


def _oi(path, **kw):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return pmoired.OI(str(path), verbose=False, **kw)


@pytest.fixture(scope="module")
def night(tmp_path_factory, repo_root):
    from imod.drs.simulate_night import simulate_night
    from imod.pipeline.night import night_stage

    d = tmp_path_factory.mktemp("pmoired_night") / "sim"
    truth = simulate_night(d, station_table=repo_root / "data/vlti_stations.csv", n_scans=8)
    night_stage(str(d / "observations.csv"), str(d / "vis2.oifits"), night="sim",
                station_table=str(repo_root / "data/vlti_stations.csv"))
    return d, truth


def test_single_case_loads_with_calibrated_flag(tmp_path, synth, repo_root):
    from imod.pipeline.drs import drs_stage

    t2, v2cal = 0.8, uniform_disk_vis2_broadband(2.0, 56.5, 2e-6, 2.4e-6, "flat_wavenumber")
    synth.write(tmp_path / "star.fits", synth.make_scans(n_scans=12, vis2=0.45 * t2, seed=61)[0], "STAR")
    synth.write(tmp_path / "cal.fits", synth.make_scans(n_scans=12, vis2=v2cal * t2, seed=62)[0], "CAL")
    cal = {"file": str(tmp_path / "cal.fits"), "uniform_disk_diameter_mas": 2.0, "uniform_disk_diameter_err_mas": 0.05}
    stations = str(repo_root / "data/vlti_stations.csv")
    drs_stage(str(tmp_path / "star.fits"), str(tmp_path / "star.oifits"), calibrator=cal,
              calibrator_input=str(tmp_path / "cal.fits"), station_table=stations, band_shape="flat_wavenumber")
    drs_stage(str(tmp_path / "cal.fits"), str(tmp_path / "cal.oifits"), station_table=stations,
              band_shape="flat_wavenumber")
    oi = _oi(tmp_path / "star.oifits")
    d = oi.data[0]
    assert d["calibrated"] is True and d["targname"] == "STAR" and d["insname"] == "VINCI_K"
    assert d["telescopes"] == ["E0", "G0"]
    v2 = d["OI_VIS2"]["E0G0"]["V2"]
    assert v2.shape == (1, 1) and abs(v2[0, 0] - 0.45) < 0.02
    assert _oi(tmp_path / "cal.oifits").data[0]["calibrated"] is False       # uncalibrated mu2: PRODCATG


def test_pmoired_verbose_printout_needs_two_channels(tmp_path, night):
    # PMOIRED's verbose print-out computes mean(WL / np.gradient(WL)), which numpy refuses for one channel: the
    # reason our files tell users to load with verbose=False (imod.drs.oifits). If PMOIRED fixes it, this fails:
    # drop the COMMENT card then.
    d, _ = night
    with pytest.raises(ValueError, match="numerical gradient"):
        pmoired.OI(str(d / "vis2.oifits"), targname="SIM_TGT_A", verbose=True)


def test_night_loads_and_pmoired_ud_fit_recovers_diameters(night):
    d, truth = night
    for star in ("SIM_TGT_A", "SIM_TGT_B", "SIM_TGT_C"):
        oi = _oi(d / "vis2.oifits", targname=star)
        assert oi.data[0]["calibrated"] is True and oi.data[0]["targname"] == star
        assert len(oi.data[0]["OI_VIS2"]["U1U3"]["MJD"]) == 2
        oi.setupFit({"obs": ["V2"]})
        oi.doFit({"ud": 1.0}, verbose=0)
        # PMOIRED scales its uncertainties by sqrt(reduced chi2) (dpfit normalizedUncer); with two points per star
        # that scale is itself uncertain, so the test takes the error that the data's VIS2ERR give
        fit = oi.bestfit["best"]["ud"]
        err = oi.bestfit["uncer"]["ud"] / np.sqrt(oi.bestfit["chi2"])
        true = truth["stars"][star]["diameter_mas"]
        print(f"PMOIRED UD {star}: {fit:.4f} +- {err:.4f} mas (true {true})")
        assert abs(fit - true) < 3 * err, (star, fit, err, true)
        assert err < 0.1 * true
