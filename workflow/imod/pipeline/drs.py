"""Pipeline stages ``drs`` and ``drs_observation``: raw VINCI file to per-scan mu2 and OIFITS v2."""

from __future__ import annotations

import logging
from typing import Any

import numpy as np
import xarray as xr
from astropy.io import fits

from imod.config.schema import ConfigError
from imod.config.stations import load_station_table, station_staxyz_m
from imod.drs.calibration import Calibrator, calibrate
from imod.drs.fourier import Reduction, reduce_batch
from imod.drs.oifits import OiArray, OiHeader, OiTarget, OiVis2, OiWavelength, write_oifits_vis2
from imod.io.netcdf import read_dataset, var
from imod.progress import Progress
from imod.vinci.fits import VinciFormatError, VinciRaw, read_vinci_raw

log = logging.getLogger(__name__)

#: Raw primary-header keywords the OIFITS file needs.
_OIFITS_KEYS = ("HIERARCH ESO ISS PBL12 START", "HIERARCH ESO ISS PBL12 END", "HIERARCH ESO ISS PBLA12 START",
                "HIERARCH ESO ISS PBLA12 END", "HIERARCH ESO ISS CONF STATION1", "HIERARCH ESO ISS CONF STATION2",
                "OBJECT", "RA", "DEC", "DATE-OBS")

#: Calibration results stored in the dataset: calibrate() key -> (variable name, long name).
_CALIBRATION_VARIABLES = {
    "vis2": ("vis2_calibrated", "calibrated squared visibility mu2 / T2"),
    "vis2_err": ("vis2_calibrated_err", "total error of vis2_calibrated (stat + sys in quadrature)"),
    "vis2_err_stat": ("vis2_calibrated_err_stat", "statistical error of vis2_calibrated"),
    "vis2_err_sys": ("vis2_calibrated_err_sys", "systematic error of vis2_calibrated (calibrator diameter)"),
    "transfer_function": ("transfer_function", "transfer function T2 = mu2_cal / V2_model(cal)"),
    "transfer_function_err": ("transfer_function_err", "statistical error of the transfer function"),
    "transfer_function_sys": ("transfer_function_sys", "systematic error of T2 (calibrator diameter)"),
    "cal_model_vis2": ("calibrator_model_vis2", "broadband uniform-disk model V2 of the calibrator"),
}


def station_xyz(stations: list[str], station_table: str | None) -> list[list[float]] | None:
    """OIFITS ``STAXYZ`` of the stations from the station table (None, with a warning, if a station is unknown).

    Parameters
    ----------
    stations : list of str
        Station names (raw header ``ISS CONF STATION1/2``).
    station_table : str or None
        The station table CSV (``array.station_table``, data/vlti_stations.csv); None: unknown.

    Returns
    -------
    list of list of float or None
        Geocentric offsets from the array centre, shape (n, 3) [m]
        (:func:`imod.config.stations.station_staxyz_m`); None when unknown.
    """
    if station_table is None:
        return None
    try:
        return station_staxyz_m(stations, load_station_table(station_table))
    except ConfigError as exc:
        log.warning("OI_ARRAY STAXYZ written as zeros: %s", exc)
        return None


def drs_stage(fits_path: str, oifits_path: str, *, calibrator: dict | None = None,
              calibrator_input: str | None = None, station_table: str | None = None, **drs: Any) -> xr.Dataset:
    """Reduce a raw VINCI file (ours or a user's, same layout) to per-scan μ² and write OIFITS v2.

    Parameters
    ----------
    fits_path, oifits_path : str
        Raw VINCI file in; OIFITS v2 file out.
    calibrator : dict, optional
        ``drs.calibrator`` (:class:`imod.drs.calibration.Calibrator`): ``case`` or ``file``,
        ``uniform_disk_diameter_mas``, ``uniform_disk_diameter_err_mas``. None: no calibration, the OIFITS
        holds the uncalibrated μ² (``CALSTAT = 'U'``).
    calibrator_input : str, optional
        The calibrator's reduced ``drs.nc`` (``case``) or raw file (``file``, reduced here with the same
        parameters). None with a calibrator set means this file is the calibrator itself: not calibrated.
    station_table : str, optional
        Station table CSV (``array.station_table``): ``OI_ARRAY.STAXYZ`` from it (:func:`station_xyz`); None
        writes zeros.
    **drs
        The rest of the ``drs`` config slice (:class:`imod.drs.fourier.Reduction`; keys it leaves out take
        their schema defaults).

    Returns
    -------
    xarray.Dataset
        :func:`imod.drs.fourier.reduce_batch` output plus, when calibrated, ``vis2_calibrated``, its errors,
        ``transfer_function`` and ``calibrator_model_vis2``.
    """
    reduction = Reduction.from_config(drs)
    cal_params = Calibrator.from_config(calibrator) if calibrator is not None else None
    progress = Progress("drs")
    progress.start(f"{fits_path} -> {oifits_path}, estimator {reduction.estimator}, "
                   + (f"calibrator {cal_params.name} ({calibrator_input})" if cal_params is not None
                      and calibrator_input is not None else "not calibrated"))
    ds, raw, diameters, tel_names = reduce_file(fits_path, reduction)
    cal = None
    if cal_params is not None and calibrator_input is not None:
        if str(calibrator_input).endswith(".nc"):
            cds = read_dataset(calibrator_input)
        else:
            cds = reduce_file(calibrator_input, reduction)[0]
        cal = calibrate(float(ds["vis2"]), float(ds["vis2_err"]), float(cds["vis2"]), float(cds["vis2_err"]),
                        cal_params, reduction, cal_baseline_m=float(cds.attrs["projected_baseline_m"]))
        for key, (name, long_name) in _CALIBRATION_VARIABLES.items():
            ds[name] = var(cal[key], (), "1", long_name)
        ds["calibrator_mu2"] = var(float(cds["vis2"]), (), "1", "calibrator batch squared coherence factor")
        ds.attrs["calibrator"] = cal_params.name
        ds.attrs["calibrator_source"] = str(calibrator_input)
        ds.attrs["calibrator_diameter_mas"] = float(cal_params.uniform_disk_diameter_mas)
    ds.attrs["calibrated"] = int(cal is not None)
    _write_oifits(oifits_path, ds, raw, reduction, cal, cal_params, diameters, tel_names, station_table)
    progress.finish(f"{int(ds['n_accepted'])}/{ds.sizes['scan']} scans, mu2 = {float(ds['vis2']):.4f}"
                    + (f", V2 calibrated = {cal['vis2']:.4f} +- {cal['vis2_err']:.4f}" if cal else ""))
    return ds


def _write_oifits(oifits_path: str, ds: xr.Dataset, raw: VinciRaw, reduction: Reduction, cal: dict | None,
                  cal_params: Calibrator | None, diameters: list[float], tel_names: list[str] | None,
                  station_table: str | None = None) -> None:
    """The batch's μ² (or calibrated V²) as OIFITS v2, with the DRS and calibration keywords."""
    h = raw.header
    pbl = float(ds.attrs["projected_baseline_m"])
    pba = np.deg2rad(0.5 * (h["HIERARCH ESO ISS PBLA12 START"] + h["HIERARCH ESO ISS PBLA12 END"]))
    stations = [str(h["HIERARCH ESO ISS CONF STATION1"]), str(h["HIERARCH ESO ISS CONF STATION2"])]
    value, err = (cal["vis2"], cal["vis2_err"]) if cal else (float(ds["vis2"]), float(ds["vis2_err"]))
    extra = {"HIERARCH IMOD DRS ESTIMATOR": (reduction.estimator, "mu2 estimator"),
             "HIERARCH IMOD DRS NACCEPT": (int(ds["n_accepted"]), "[1] accepted scans"),
             "HIERARCH IMOD DRS NSCANS": (int(ds.sizes["scan"]), "[1] scans in file"),
             "HIERARCH IMOD DRS BANDSHAPE": (reduction.band_shape, "band shape")}
    if cal:
        extra.update({"HIERARCH IMOD CAL NAME": (ds.attrs["calibrator"], "calibrator"),
                      "HIERARCH IMOD CAL DIAM": (float(cal_params.uniform_disk_diameter_mas),
                                                 "[mas] calibrator UD diameter"),
                      "HIERARCH IMOD CAL T2": (round(cal["transfer_function"], 6), "[1] transfer function"),
                      "HIERARCH IMOD CAL VIS2SYS": (round(cal["vis2_err_sys"], 6),
                                                    "[1] systematic error")})
    write_oifits_vis2(
        oifits_path,
        OiTarget(name=str(h["OBJECT"]), ra_deg=float(h["RA"]), dec_deg=float(h["DEC"])),
        OiArray(station_names=stations, telescope_names=tel_names or stations, diameters_m=diameters,
                station_xyz_m=station_xyz(stations, station_table)),
        OiWavelength(eff_wave_m=reduction.wavelength_m, eff_band_m=reduction.band_max_m - reduction.band_min_m),
        OiVis2(vis2=np.atleast_1d(value), vis2_err=np.atleast_1d(err), mjd=np.atleast_1d(float(ds["mjd"].values)),
               int_time_s=np.atleast_1d(float(ds["int_time_s"].values)),
               ucoord_m=np.atleast_1d(pbl * np.sin(pba)), vcoord_m=np.atleast_1d(pbl * np.cos(pba)),
               calibrated=cal is not None),
        OiHeader(date_obs=str(h["DATE-OBS"]), extra_header=extra))


def reduce_file(fits_path: str, reduction: Reduction
                 ) -> tuple[xr.Dataset, VinciRaw, list[float], list[str] | None]:
    """Read a raw VINCI file and reduce it (:func:`imod.drs.fourier.reduce_batch`) with the OIFITS attributes.

    Parameters
    ----------
    fits_path : str
        Raw VINCI file.
    reduction : Reduction
        The ``drs`` parameters.

    Returns
    -------
    tuple
        (dataset with attrs ``projected_baseline_m`` [m], ``object``, ``fringe_tracker``, ``source_file``;
        the raw file; OI_ARRAY diameters [m] (0 unknown); telescope names or None).

    Raises
    ------
    VinciFormatError
        The file is not VINCI-like (the message names the file, HDU or keyword); ``VinciFileNotFoundError``
        when it does not exist.
    """
    raw = read_vinci_raw(fits_path)
    with fits.open(fits_path) as hdul:
        if "ARRAY_GEOMETRY" in hdul:
            diameters = [float(d) for d in hdul["ARRAY_GEOMETRY"].data["DIAMETER"]]
            tel_names = [str(t) for t in hdul["ARRAY_GEOMETRY"].data["TEL_NAME"]]
        else:
            log.warning("%s has no ARRAY_GEOMETRY HDU: OI_ARRAY diameters set to 0", fits_path)
            diameters, tel_names = [0.0, 0.0], None
    ds = reduce_batch(raw, reduction)
    h = raw.header
    for key in _OIFITS_KEYS:
        if key not in h:
            raise VinciFormatError(f"{fits_path}: primary header lacks keyword {key} (needed for OIFITS)")
    ds.attrs["projected_baseline_m"] = 0.5 * (float(h["HIERARCH ESO ISS PBL12 START"])
                                              + float(h["HIERARCH ESO ISS PBL12 END"]))
    ds.attrs["object"] = str(h["OBJECT"])
    ds.attrs["fringe_tracker"] = str(h.get("HIERARCH ESO DEL FT STATUS", "unknown"))
    ds.attrs["source_file"] = str(fits_path)
    return ds, raw, [d if np.isfinite(d) else 0.0 for d in diameters], tel_names
