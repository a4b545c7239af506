"""Pipeline stage ``night``: a night's observing sheet to one merged, calibrated OIFITS v2 and a per-file table.

Every file of the sheet (:func:`imod.drs.night.read_observations`) is reduced as a single file is
(:func:`imod.pipeline.drs.reduce_file`); a file that is missing, unreadable or not VINCI-like is reported with its
sheet row and reason and the others go on. The calibrators' transfer functions are interpolated in time to the
targets (:mod:`imod.drs.night`); ``vis2.oifits`` holds every target's record (``OI_TARGET`` one row per target
star, ``OI_VIS2`` one row per target file).
"""

from __future__ import annotations

import logging
import os
from typing import Any

import numpy as np
import xarray as xr

from imod.drs.fourier import Reduction
from imod.drs.night import (
    TF_METHOD,
    CalibratorPoint,
    SheetRow,
    calibrate_night,
    calibrator_point,
    night_flags,
    read_observations,
)
from imod.drs.oifits import OiArray, OiHeader, OiTarget, OiVis2, OiWavelength, write_oifits_vis2_multi
from imod.io.netcdf import MJD_EPOCH, time_attrs, var
from imod.pipeline.drs import reduce_file, station_xyz
from imod.progress import Progress
from imod.vinci.fits import VinciFileNotFoundError, VinciFormatError

log = logging.getLogger(__name__)

#: Photometry samples kept per file for the report (block means of the frames).
QC_PHOT_SAMPLES = 1024


def _failure(row: SheetRow, exc: BaseException) -> tuple[str, str]:
    """(status, reason) of a file that did not reduce."""
    text = f"{type(exc).__name__}: {exc}"
    if isinstance(exc, VinciFileNotFoundError | FileNotFoundError) or not os.path.exists(row.path):
        return "missing", f"file not found: {row.path}"
    unreadable = ("not a FITS file", "not a readable FITS file", "corrupt FITS", "truncated")
    if isinstance(exc, OSError) or isinstance(exc, VinciFormatError) and any(u in str(exc) for u in unreadable):
        return "unreadable", text
    if isinstance(exc, VinciFormatError):
        return "not_vinci", text
    return "reduction_failed", text


def _qc(ds: xr.Dataset, raw: Any) -> dict[str, Any]:
    """Quality-check arrays of one reduced file: one scan's interferogram and the photometry (block means)."""
    acc = np.flatnonzero(ds["accepted"].values.astype(bool))
    scan = int(acc[0]) if acc.size else 0
    pa, pb = (np.asarray(raw.signals[k], dtype=np.float64) for k in ("PA", "PB"))
    t = (np.asarray(raw.time_mjd) - float(raw.time_mjd[0])) * 86400.0
    nb = max(1, int(np.ceil(pa.size / QC_PHOT_SAMPLES)))
    m = (pa.size // nb) * nb

    def blocks(a: np.ndarray) -> np.ndarray:
        return a[:m].reshape(-1, nb).mean(axis=1)

    rej = [f"scan {i}: {r}" for i, r in enumerate(ds["reject_reason"].values) if str(r)]
    return {"scan": scan, "ic": ds["normalized_interferogram"].values[scan], "opd": ds["opd"].values[scan],
            "pa": blocks(pa), "pb": blocks(pb), "t": blocks(t), "rejections": "; ".join(rej),
            "fringe_band_hz": np.asarray(ds.attrs["fringe_band_hz"], dtype=float),
            "bias_windows_hz": np.asarray(ds.attrs["bias_windows_hz"], dtype=float).ravel(),
            "frame_rate_hz": float(ds.attrs["frame_rate_hz"])}


def _reduce_row(row: SheetRow, reduction: Reduction) -> dict[str, Any]:
    """Reduce one sheet row; a dict with ``status`` ('ok' or the failure), ``reason`` and the values."""
    out: dict[str, Any] = {"row": row, "status": "ok", "reason": ""}
    try:
        ds, raw, diameters, tel_names = reduce_file(row.path, reduction)
    except (VinciFormatError, OSError, ValueError, KeyError) as exc:
        out["status"], out["reason"] = _failure(row, exc)
        log.warning("%s row %d (%s): %s", row.role, row.row, row.file, out["reason"])
        return out
    h = raw.header
    pba = 0.5 * (float(h["HIERARCH ESO ISS PBLA12 START"]) + float(h["HIERARCH ESO ISS PBLA12 END"]))
    out.update({
        "mjd": float(ds["mjd"]), "mu2": float(ds["vis2"]), "mu2_err": float(ds["vis2_err"]),
        "n_accepted": int(ds["n_accepted"]), "n_scans": int(ds.sizes["scan"]),
        "baseline_m": float(ds.attrs["projected_baseline_m"]), "pa_deg": pba,
        "int_time_s": float(ds["int_time_s"]), "ra_deg": float(h["RA"]), "dec_deg": float(h["DEC"]),
        "date_obs": str(h["DATE-OBS"]), "header_object": str(h["OBJECT"]),
        "stations": [str(h["HIERARCH ESO ISS CONF STATION1"]), str(h["HIERARCH ESO ISS CONF STATION2"])],
        "diameters": diameters, "tel_names": tel_names, "qc": _qc(ds, raw)})
    if out["n_accepted"] == 0 or not np.isfinite(out["mu2"]) or not out["mu2_err"] > 0:
        out["status"], out["reason"] = "rejected", f"no usable batch mu2 ({out['n_accepted']} accepted scans)"
    return out


def _calibrate(recs: list[dict[str, Any]], reduction: Reduction) -> tuple[list[CalibratorPoint], list[str]]:
    """Transfer function of the calibrator rows, then the targets' calibrated V² (in place)."""
    band = (reduction.band_min_m, reduction.band_max_m, reduction.band_shape)
    points = []
    for r in recs:
        row = r["row"]
        if row.role != "calibrator" or r["status"] != "ok":
            continue
        p = calibrator_point(r["mu2"], r["mu2_err"], r["mjd"], r["baseline_m"], row.object, row.diameter_mas,
                             row.diameter_err_mas, band)
        r.update(t2=p.t2, t2_err_stat=p.t2_err, t2_err_sys=abs(p.dt2_dtheta) * p.theta_err_mas,
                 cal_model_vis2=p.model_vis2)
        points.append(p)
    flags = night_flags(len(points), len({p.star for p in points}))
    tg = [r for r in recs if r["row"].role == "target" and r["status"] == "ok"]
    if points and tg:
        cal = calibrate_night([r["mu2"] for r in tg], [r["mu2_err"] for r in tg], [r["mjd"] for r in tg], points)
        for i, r in enumerate(tg):
            r.update({k: float(cal[k][i]) for k in ("vis2", "vis2_err_stat", "vis2_err_sys", "vis2_err", "t2",
                                                    "t2_err_stat", "t2_err_sys")})
            r["extrapolated"] = bool(cal["extrapolated"][i])
    return points, flags


def _column(recs: list[dict[str, Any]], key: str, fill: Any = np.nan) -> list[Any]:
    return [r.get(key, fill) for r in recs]


def _dataset(recs: list[dict[str, Any]], flags: list[str], night: str, sheet: str) -> xr.Dataset:
    """The per-file table ``night.nc`` (dim ``input``: the sheet's rows) with the QC arrays."""
    rows = [r["row"] for r in recs]
    ok = [r for r in recs if "qc" in r]
    n_fr = max([r["qc"]["ic"].size for r in ok], default=1)
    n_ph = max([r["qc"]["pa"].size for r in ok], default=1)

    def qc(key: str, n: int) -> np.ndarray:
        a = np.full((len(recs), n), np.nan)
        for i, r in enumerate(recs):
            if "qc" in r:
                v = np.asarray(r["qc"][key], dtype=float).ravel()
                a[i, :v.size] = v
        return a

    # dimension names from the vocabulary imod.io.netcdf.DIMENSIONS: "input" = the sheet's files (rows)
    f = "input"
    s = xr.Variable
    dv = {
        "row": var(np.array([r.row for r in rows], dtype=np.int32), f, "1", "data row of the observing sheet"),
        "file_name": s(f, np.array([r.file for r in rows], dtype=object), attrs={"long_name": "raw file (sheet)"}),
        "role": s(f, np.array([r.role for r in rows], dtype=object), attrs={"long_name": "target or calibrator"}),
        "object": s(f, np.array([r.object for r in rows], dtype=object), attrs={"long_name": "star (sheet)"}),
        "status": s(f, np.array(_column(recs, "status"), dtype=object),
                    attrs={"long_name": "ok, missing, unreadable, not_vinci, reduction_failed or rejected"}),
        "reason": s(f, np.array(_column(recs, "reason"), dtype=object),
                    attrs={"long_name": "why the file was not used (empty if used)"}),
        "scan_rejections": s(f, np.array([r.get("qc", {}).get("rejections", "") for r in recs], dtype=object),
                             attrs={"long_name": "rejected scans of the file and their reasons"}),
        "diameter_mas": var(np.array([r.diameter_mas for r in rows]), f, "mas", "uniform-disk diameter (sheet)"),
        "diameter_err_mas": var(np.array([r.diameter_err_mas for r in rows]), f, "mas",
                                "1-sigma diameter error (sheet)"),
        "qc_interferogram": var(qc("ic", n_fr), (f, "frame"), "1", "normalised interferogram of the QC scan"),
        "qc_opd": var(qc("opd", n_fr), (f, "frame"), "m", "scanner OPD of the QC scan"),
        "qc_pa": var(qc("pa", n_ph), (f, "time"), "adu", "photometry P_A (block means of the frames)"),
        "qc_pb": var(qc("pb", n_ph), (f, "time"), "adu", "photometry P_B (block means of the frames)"),
        "qc_time": var(qc("t", n_ph), (f, "time"), "s", "time from the first frame of the file"),
        "qc_fringe_band_hz": var(qc("fringe_band_hz", 2), (f, "axis"), "Hz", "fringe band v/lambda_max..min"),
        "qc_bias_windows_hz": var(qc("bias_windows_hz", 4), (f, "axis2"), "Hz", "noise-bias fit windows"),
        "qc_frame_rate_hz": var(np.array([r.get("qc", {}).get("frame_rate_hz", np.nan) for r in recs]), f, "Hz",
                                "frame rate"),
        "qc_scan": var(np.array([r.get("qc", {}).get("scan", -1) for r in recs], dtype=np.int32), f, "1",
                       "scan shown in the QC plots (first accepted; -1 none)"),
        "extrapolated": var(np.array([int(r.get("extrapolated", False)) for r in recs], dtype=np.int32), f, "1",
                            "1 if the target is outside the calibrators' time span (nearest calibrator's T2)"),
    }
    for key, units, long_name in (
            ("mjd", "d", "mean MJD of the accepted scans"), ("mu2", "1", "batch squared coherence factor"),
            ("mu2_err", "1", "bootstrap error of mu2"), ("n_accepted", "1", "accepted scans"),
            ("n_scans", "1", "scans in the file"), ("baseline_m", "m", "projected baseline (header mean)"),
            ("pa_deg", "deg", "baseline position angle east of north (header mean)"),
            ("int_time_s", "s", "exposure time of the accepted scans"),
            ("cal_model_vis2", "1", "broadband UD model V2 of a calibrator"),
            ("t2", "1", "transfer function: measured (calibrator) or interpolated (target)"),
            ("t2_err_stat", "1", "statistical error of t2"), ("t2_err_sys", "1", "systematic error of t2"),
            ("vis2", "1", "calibrated squared visibility mu2 / T2 (targets)"),
            ("vis2_err_stat", "1", "statistical error of vis2"),
            ("vis2_err_sys", "1", "systematic error of vis2 (calibrator diameters)"),
            ("vis2_err", "1", "total error of vis2 (stat and sys in quadrature)")):
        dv[key] = var(np.array(_column(recs, key), dtype=np.float64), f, units, long_name)
    dv["mjd"].attrs.update(time_attrs(MJD_EPOCH, unit="days", coordinate=False))   # CF epoch: days since MJD 0
    return xr.Dataset(dv, attrs={"night": night, "sheet": str(sheet), "transfer_function_method": TF_METHOD,
                                 "flags": " | ".join(flags) or "none",
                                 "n_calibrator_points": int(sum(1 for r in recs if r["row"].role == "calibrator"
                                                                and "t2" in r)),
                                 "calibrated": int(any("vis2" in r for r in recs))})


def night_stage(sheet_path: str, oifits_path: str, *, night: str, station_table: str | None = None,
                **drs: Any) -> xr.Dataset:
    """Reduce a night (observing sheet), calibrate the targets and write the merged OIFITS v2.

    Parameters
    ----------
    sheet_path : str
        ``data/nights/<night>/observations.csv``.
    oifits_path : str
        ``results/nights/<night>/vis2.oifits``.
    night : str
        Night name (attributes and headers).
    station_table : str, optional
        Station table CSV for ``OI_ARRAY.STAXYZ`` (:func:`imod.pipeline.drs.station_xyz`).
    **drs
        The ``drs`` config slice (:class:`imod.drs.fourier.Reduction`; ``calibrator`` is ignored: the sheet
        names the calibrators).

    Returns
    -------
    xarray.Dataset
        The per-file table (dim ``input``, one entry per sheet row, in sheet order; the QC arrays have dims
        (``input``, ``frame``) and (``input``, ``time``)).

    Raises
    ------
    imod.drs.night.SheetError
        The sheet is missing or breaks its schema.
    ValueError
        No target file of the sheet could be used (every row's reason is in the message).
    """
    reduction = Reduction.from_config({k: v for k, v in drs.items() if k != "calibrator"})
    rows = read_observations(sheet_path)
    progress = Progress(f"night {night}: files reduced", len(rows))
    progress.start(f"{len(rows)} files of {sheet_path} "
                   f"({sum(r.role == 'calibrator' for r in rows)} calibrator rows)")
    drs_log = logging.getLogger("imod.drs.fourier")      # one line per file here, not the batch steps of each
    level, recs = drs_log.level, []
    drs_log.setLevel(max(level, logging.WARNING))
    try:
        for row in rows:
            recs.append(_reduce_row(row, reduction))
            progress.step()
    finally:
        drs_log.setLevel(level)
    progress.finish(f"{sum(r['status'] == 'ok' for r in recs)} ok, "
                    f"{sum(r['status'] != 'ok' for r in recs)} missing, rejected or failed")
    points, flags = _calibrate(recs, reduction)
    for fl in flags:
        log.warning("night %s: %s", night, fl)
    ds = _dataset(recs, flags, night, sheet_path)
    targets = [r for r in recs if r["row"].role == "target" and r["status"] == "ok"]
    if not targets:
        lines = [f"row {r['row'].row} ({r['row'].file}, {r['row'].role}): {r['status']} {r['reason']}"
                 for r in recs]
        raise ValueError(f"night {night}: no target file could be used ({sheet_path}):\n  " + "\n  ".join(lines))
    _write_night_oifits(oifits_path, targets, reduction, bool(points), flags, night, station_table)
    return ds


def _write_night_oifits(path: str, targets: list[dict[str, Any]], reduction: Reduction, calibrated: bool,
                        flags: list[str], night: str, station_table: str | None = None) -> None:
    """``OI_TARGET`` per target star, ``OI_ARRAY`` every station of the night, ``OI_VIS2`` per target file."""
    stars = list(dict.fromkeys(r["row"].object for r in targets))
    stations, tels, diams = [], [], []
    for r in targets:
        for i, s in enumerate(r["stations"]):
            if s not in stations:
                stations.append(s)
                tels.append((r["tel_names"] or r["stations"])[i])
                diams.append(r["diameters"][i])
    first = {s: next(r for r in targets if r["row"].object == s) for s in stars}
    pa = np.deg2rad([r["pa_deg"] for r in targets])
    b = np.array([r["baseline_m"] for r in targets])
    value = [r["vis2"] if calibrated else r["mu2"] for r in targets]
    err = [r["vis2_err"] if calibrated else r["mu2_err"] for r in targets]
    extra = {"HIERARCH IMOD NIGHT NAME": (night, "night"),
             "HIERARCH IMOD NIGHT NFILES": (len(targets), "[1] target files"),
             "HIERARCH IMOD DRS ESTIMATOR": (reduction.estimator, "mu2 estimator"),
             "HIERARCH IMOD DRS BANDSHAPE": (reduction.band_shape, "band shape"),
             "COMMENT": [f"Transfer function: {TF_METHOD}."] + [f"Flag: {f}" for f in flags]}
    write_oifits_vis2_multi(
        path,
        [OiTarget(name=s, ra_deg=first[s]["ra_deg"], dec_deg=first[s]["dec_deg"], category="SCI") for s in stars],
        OiArray(station_names=stations, telescope_names=tels, diameters_m=diams,
                station_xyz_m=station_xyz(stations, station_table)),
        OiWavelength(eff_wave_m=reduction.wavelength_m, eff_band_m=reduction.band_max_m - reduction.band_min_m),
        OiVis2(vis2=value, vis2_err=err, mjd=[r["mjd"] for r in targets],
               int_time_s=[r["int_time_s"] for r in targets], ucoord_m=b * np.sin(pa), vcoord_m=b * np.cos(pa),
               calibrated=calibrated, target_id=[stars.index(r["row"].object) + 1 for r in targets],
               sta_index=[[stations.index(s) + 1 for s in r["stations"]] for r in targets]),
        OiHeader(date_obs=min(r["date_obs"] for r in targets), extra_header=extra))
