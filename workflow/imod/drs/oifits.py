"""OIFITS version 2 writer and minimal reader for broadband VINCI squared visibilities.

Layout after Duvert, Young & Hummel 2017, A&A 597, A8 (OIFITS 2), as summarised in
docs/formats.md §2: primary header with the mandatory keywords ``ORIGIN, DATE, DATE-OBS,
CONTENT='OIFITS2', TELESCOP, INSTRUME, OBSERVER, INSMODE, OBJECT`` (jsy1001/oifitslib ``oicheck.c``
``check_header``), then ``OI_TARGET``, ``OI_ARRAY``, ``OI_WAVELENGTH`` and ``OI_VIS2``, each with
``OI_REVN = 2``. One wavelength channel (VINCI is a broadband K instrument). ``TIME`` is 0 as OIFITS 2
requires; the epoch is in ``MJD``.

Whether ``VIS2DATA`` holds a calibrated V² or the uncalibrated squared coherence factor μ² (the
instrumental, transfer-function-affected value) is stated by the primary keyword ``CALSTAT`` ('C' or
'U', the OIFITS 2 code used for ``OI_FLUX``), by COMMENT cards in the primary and ``OI_VIS2``
headers, and by the keywords users' tools read: ``PRODCATG`` (ESO Science Data Products standard,
ESO-044286 [unverified]: 'SCIENCE.VISIBILITY' for calibrated interferometric visibilities; the uncalibrated
file gets 'SCIENCE.VISIBILITY.UNCALIBRATED', the string PMOIRED tests) and ``VISCAL`` ('CALIBRATED' /
'UNCALIBRATED'). PMOIRED 26.10.1
(``pmoired/oifits.py`` ``loadOI``) sets its ``calibrated`` flag True when ``VISCAL == 'CALIBRATED'`` and
False when ``PRODCATG`` contains 'UNCALIBRATED'; without either it reports "calibrated: unknown".

Single channel and PMOIRED: ``loadOI(verbose=True)`` (PMOIRED's default) prints the channel pitch
``mean(WL / np.gradient(WL))``, which raises for one wavelength channel (numpy needs two samples); that
line is outside any writer's reach short of inventing a second channel, so load VINCI files with
``pmoired.OI(path, verbose=False)`` (a primary COMMENT card says so). Loading, the calibrated flag and
model fits work with one channel.

:func:`write_oifits_vis2` writes one target; :func:`write_oifits_vis2_multi` several (a night: one
``OI_TARGET`` row per star, ``OI_VIS2.TARGET_ID`` per record, primary ``OBJECT = 'MULTI'`` as OIFITS 2
prescribes for several targets, no primary ``RA``/``DEC``).

:func:`write_oifits_vis2` takes one typed object per table: :class:`OiTarget` (``OI_TARGET``),
:class:`OiArray` (``OI_ARRAY``), :class:`OiWavelength` (``OI_WAVELENGTH``), :class:`OiVis2` (the ``OI_VIS2``
records) and :class:`OiHeader` (the primary header's observation keywords); each validates its values when
built, and one private builder per HDU writes it.
"""

from __future__ import annotations

import math
import os
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from astropy.io import fits
from numpy.typing import ArrayLike

from imod import __version__
from imod.io.atomic import atomic_path

#: VLTI array centre, geocentric [m] (pndrs ``pndrsOiData.i``; docs/formats.md §1.1).
VLTI_ARRAY_CENTRE_M = (1945458.40719, -5464447.67009, -2658804.58123)

_RAD_TO_ARCSEC = 180.0 / math.pi * 3600.0


class OifitsFormatError(ValueError):
    """An OIFITS file or writer argument is not what the OIFITS 2 layout requires."""


def _card(value: Any, what: str) -> Any:
    if isinstance(value, np.generic):
        value = value.item()
    if isinstance(value, float) and not math.isfinite(value):
        raise OifitsFormatError(f"header value {what} = {value!r}: FITS headers cannot hold NaN/inf")
    if not isinstance(value, bool | int | float | str):
        raise OifitsFormatError(f"header value {what} = {value!r} has type {type(value).__name__}; "
                                "expected bool, int, float or str")
    return value


def _per_row(name: str, value: ArrayLike, n: int) -> np.ndarray:
    arr = np.asarray(value, dtype=np.float64)
    if arr.ndim == 0:
        arr = np.full(n, float(arr))
    if arr.shape != (n,):
        raise OifitsFormatError(f"OiVis2: argument {name} has shape {arr.shape}; expected () or ({n},)")
    return arr


@dataclass(frozen=True)
class OiTarget:
    """The observed target (``OI_TARGET`` row; primary ``OBJECT``, ``RA``, ``DEC``).

    Parameters
    ----------
    name : str
        Target name (``OBJECT``, ``OI_TARGET.TARGET``).
    ra_deg, dec_deg : float
        Target coordinates at equinox J2000 [deg].
    category : {"SCI", "CAL"}, optional
        ``OI_TARGET.CATEGORY`` (column omitted if None).
    """

    name: str
    ra_deg: float
    dec_deg: float
    category: str | None = None

    def __post_init__(self) -> None:
        if self.category is not None and self.category not in ("SCI", "CAL"):
            raise OifitsFormatError(f"OiTarget: category = {self.category!r}; expected 'SCI', 'CAL' or None")


@dataclass(frozen=True, eq=False)
class OiArray:
    """The stations (``OI_ARRAY``, ``STA_INDEX`` 1, 2, ...): the two of a baseline, or every station of a night.

    Parameters
    ----------
    station_names : sequence of str, length n >= 2
        Stations of beams 1 and 2 (or of ``STA_INDEX`` 1..n).
    telescope_names : sequence of str, length n
        Telescope names.
    diameters_m : sequence of float, length n
        Telescope diameters [m] (0: unknown).
    station_xyz_m : array_like, shape (n, 3), or None
        Station offsets from the array centre, geocentric [m]; None writes zeros and says so in a COMMENT.
    arrname : str
        ``OI_ARRAY`` name referenced by ``OI_VIS2``.
    fov_arcsec : float, optional
        ``OI_ARRAY.FOV`` [arcsec], FWHM; default λ/D of each telescope (single-mode fibre lobe, approximate).
    """

    station_names: Sequence[str]
    telescope_names: Sequence[str]
    diameters_m: Sequence[float]
    station_xyz_m: ArrayLike | None = None
    arrname: str = "VLTI"
    fov_arcsec: float | None = None

    def __post_init__(self) -> None:
        n = len(self.station_names)
        if n < 2 or len(self.telescope_names) != n or len(self.diameters_m) != n:
            raise OifitsFormatError("OiArray: station_names, telescope_names and diameters_m need the same number "
                                    f"(>= 2) of entries; got {n}, {len(self.telescope_names)}, "
                                    f"{len(self.diameters_m)}")
        if self.station_xyz_m is not None:
            shape = np.shape(np.asarray(self.station_xyz_m, dtype=np.float64))
            if shape != (n, 3):
                raise OifitsFormatError(f"OiArray: station_xyz_m has shape {shape}; expected ({n}, 3)")

    @property
    def xyz_m(self) -> np.ndarray:
        """Station offsets, shape (n, 3) [m] (zeros when unknown)."""
        if self.station_xyz_m is None:
            return np.zeros((len(self.station_names), 3))
        return np.asarray(self.station_xyz_m, dtype=np.float64)


@dataclass(frozen=True)
class OiWavelength:
    """The single broadband channel (``OI_WAVELENGTH``).

    Parameters
    ----------
    eff_wave_m, eff_band_m : float
        Effective wavelength and bandwidth of the channel [m].
    insname : str
        ``OI_WAVELENGTH`` name referenced by ``OI_VIS2``.
    """

    eff_wave_m: float
    eff_band_m: float
    insname: str = "VINCI_K"

    def __post_init__(self) -> None:
        if not (self.eff_wave_m > 0 and self.eff_band_m > 0):
            raise OifitsFormatError(f"OiWavelength: eff_wave_m = {self.eff_wave_m}, eff_band_m = {self.eff_band_m}; "
                                    "expected > 0")


@dataclass(frozen=True, eq=False)
class OiVis2:
    """The squared-visibility records (``OI_VIS2`` rows), normalised to float64 arrays of shape (n,).

    Parameters
    ----------
    vis2, vis2_err : array_like, shape (n,)
        Squared visibility (or μ², see ``calibrated``) and its 1-sigma error (dimensionless).
    mjd : float or array_like, shape (n,)
        Epoch of each measurement, MJD [d] (``OI_VIS2.MJD``).
    int_time_s : float or array_like, shape (n,)
        Integration time of each measurement [s].
    ucoord_m, vcoord_m : float or array_like, shape (n,)
        Projected baseline east and north components [m].
    calibrated : bool
        True if ``vis2`` is a calibrated V²; False if it is the uncalibrated squared coherence factor μ²
        (primary ``CALSTAT``, COMMENT cards).
    flag : array_like of bool, shape (n,), optional
        ``FLAG``; default True where ``vis2`` or ``vis2_err`` is not finite or ``vis2_err`` <= 0.
    target_id : array_like of int, shape (n,), optional
        ``OI_TARGET.TARGET_ID`` of each record; default 1.
    sta_index : array_like of int, shape (n, 2), optional
        ``OI_ARRAY.STA_INDEX`` pair of each record; default (1, 2).
    """

    vis2: ArrayLike
    vis2_err: ArrayLike
    mjd: float | ArrayLike
    int_time_s: float | ArrayLike
    ucoord_m: float | ArrayLike
    vcoord_m: float | ArrayLike
    calibrated: bool = False
    flag: ArrayLike | None = None
    target_id: ArrayLike | None = None
    sta_index: ArrayLike | None = None

    def __post_init__(self) -> None:
        v2 = np.atleast_1d(np.asarray(self.vis2, dtype=np.float64))
        if v2.ndim != 1 or v2.size == 0:
            raise OifitsFormatError(f"OiVis2: argument vis2 has shape {v2.shape}; expected (n,) with n >= 1")
        n = v2.size
        rows = {"vis2": v2, "vis2_err": _per_row("vis2_err", self.vis2_err, n)}
        for name in ("mjd", "int_time_s", "ucoord_m", "vcoord_m"):
            rows[name] = _per_row(name, getattr(self, name), n)
        for name in ("mjd", "int_time_s", "ucoord_m", "vcoord_m"):
            if not np.all(np.isfinite(rows[name])):
                raise OifitsFormatError(f"OiVis2: argument {name} holds NaN/inf")
        e2 = rows["vis2_err"]
        if self.flag is None:
            rows["flag"] = ~np.isfinite(v2) | ~np.isfinite(e2) | ~(e2 > 0)
        else:
            rows["flag"] = np.asarray(self.flag, dtype=bool).reshape(n)
        rows["target_id"] = (np.ones(n, dtype=np.int16) if self.target_id is None
                             else np.asarray(self.target_id, dtype=np.int16).reshape(n))
        rows["sta_index"] = (np.tile(np.array([1, 2], dtype=np.int16), (n, 1)) if self.sta_index is None
                             else np.asarray(self.sta_index, dtype=np.int16).reshape(n, 2))
        for name, arr in rows.items():
            object.__setattr__(self, name, arr)

    @property
    def status(self) -> str:
        """What ``VIS2DATA`` holds, in words (COMMENT cards)."""
        return "calibrated squared visibility V^2" if self.calibrated else \
            "UNCALIBRATED squared coherence factor mu^2 (instrumental)"


@dataclass(frozen=True)
class OiHeader:
    """Observation keywords of the primary header (the mandatory OIFITS 2 ones and extra cards).

    Parameters
    ----------
    date_obs : str
        UTC start of the observation, ISO 8601 (``YYYY-MM-DD[Thh:mm:ss...]``); the ``OI_VIS2`` header gets
        the date part only, as OIFITS 2 prescribes.
    extra_header : mapping, optional
        Extra primary-header cards: ``KEY: value`` or ``KEY: (value, comment)``; keys longer than 8
        characters become ``HIERARCH``; ``HISTORY``/``COMMENT`` take a str or list of str.
    date : str, optional
        ``DATE`` (file creation) keyword; default ``date_obs`` to the second, so that the same inputs give
        identical bytes.
    observer, insmode, telescop, origin : str
        Mandatory primary keywords ``OBSERVER``, ``INSMODE``, ``TELESCOP``, ``ORIGIN``.
    """

    date_obs: str
    extra_header: Mapping[str, Any] | None = None
    date: str | None = None
    observer: str = "imod simulation"
    insmode: str = "K broadband scanning"
    telescop: str = "ESO-VLTI"
    origin: str = "imod"

    def __post_init__(self) -> None:
        date_obs = str(self.date_obs)
        object.__setattr__(self, "date_obs", date_obs)
        day = date_obs[:10]
        if len(day) != 10 or day[4] != "-" or day[7] != "-":
            raise OifitsFormatError(f"OiHeader: date_obs = {date_obs!r}; expected ISO 8601 YYYY-MM-DD...")

    @property
    def day(self) -> str:
        """The date part ``YYYY-MM-DD`` of ``date_obs``."""
        return self.date_obs[:10]


def _extra_cards(h: fits.Header, extra: Mapping[str, Any]) -> None:
    """Append the ``OiHeader.extra_header`` cards to the primary header ``h``."""
    for key, value in extra.items():
        if key in ("HISTORY", "COMMENT"):
            for line in [value] if isinstance(value, str) else list(value):
                (h.add_history if key == "HISTORY" else h.add_comment)(str(line))
            continue
        val, comment = value if isinstance(value, tuple) else (value, "")
        card = key if (len(key) <= 8 and key == key.upper() and " " not in key) or \
            key.upper().startswith("HIERARCH ") else f"HIERARCH {key}"
        h[card] = (_card(val, key), comment)


def _primary_hdu(header: OiHeader, targets: Sequence[OiTarget], array: OiArray, wavelength: OiWavelength,
                 vis2: OiVis2) -> fits.PrimaryHDU:
    """Primary HDU: mandatory OIFITS 2 keywords, calibration status, extra cards (``OBJECT = 'MULTI'`` and no
    ``RA``/``DEC`` for several targets)."""
    prim = fits.PrimaryHDU()
    h = prim.header
    date_obs, eff_wave_m, eff_band_m = header.date_obs, wavelength.eff_wave_m, wavelength.eff_band_m
    target = targets[0]
    single = len(targets) == 1
    cal = vis2.calibrated
    cards = (
        ("ORIGIN", header.origin, "institution or software"),
        ("DATE", header.date if header.date is not None else date_obs[:19],
         "file creation date (derived from DATE-OBS)"),
        ("DATE-OBS", date_obs, "UTC start of observation"),
        ("CONTENT", "OIFITS2", "OIFITS version 2 (Duvert et al. 2017)"),
        ("TELESCOP", header.telescop, "facility"),
        ("INSTRUME", "VINCI", "instrument"),
        ("OBSERVER", header.observer, "observer"),
        ("INSMODE", header.insmode, "instrument mode"),
        ("OBJECT", target.name if single else "MULTI", "target name" if single else "several targets (OI_TARGET)"),
        ("CALSTAT", "C" if cal else "U", "VIS2DATA calibrated (C) or uncalibrated (U)"),
        ("PRODCATG", "SCIENCE.VISIBILITY" if cal else "SCIENCE.VISIBILITY.UNCALIBRATED",
         "ESO SDP product category"),
        ("VISCAL", "CALIBRATED" if cal else "UNCALIBRATED", "visibility calibration (read by PMOIRED)"),
    ) + ((
        ("RA", float(target.ra_deg), "[deg] target right ascension (J2000)"),
        ("DEC", float(target.dec_deg), "[deg] target declination (J2000)"),
        ("EQUINOX", 2000.0, "[yr] equinox of RA, DEC"),
    ) if single else ()) + (
        ("MJD-OBS", float(vis2.mjd.min()), "[d] MJD of the first measurement"),
        ("MJD-END", float(vis2.mjd.max()), "[d] MJD of the last measurement"),
        ("WAVELMIN", float(eff_wave_m - eff_band_m / 2), "[m] shortest wavelength"),
        ("WAVELMAX", float(eff_wave_m + eff_band_m / 2), "[m] longest wavelength"),
        ("NUM_CHAN", 1, "[1] number of spectral channels"),
        ("PROCSOFT", f"imod {__version__}", "data processing software"),
    )
    for key, value, comment in cards:
        h[key] = (_card(value, key), comment)
    h.add_comment(f"VIS2DATA holds the {vis2.status}.")
    if not vis2.calibrated:
        h.add_comment("Divide by the transfer function (calibrator mu^2 / model V^2) to obtain V^2.")
    if array.station_xyz_m is None:
        h.add_comment("OI_ARRAY STAXYZ unknown: written as zeros.")
    h.add_comment("One spectral channel: load with pmoired.OI(path, verbose=False) (its verbose print-out "
                  "needs >= 2 channels).")
    _extra_cards(h, header.extra_header or {})
    return prim


def _target_hdu(targets: Sequence[OiTarget]) -> fits.BinTableHDU:
    """``OI_TARGET``: one row per target, ``TARGET_ID`` 1, 2, ..."""
    m = len(targets)
    tlen = max(16, *(len(t.name) for t in targets))
    z = np.zeros(m)
    tcols = [
        fits.Column("TARGET_ID", "1I", array=np.arange(1, m + 1, dtype=np.int16)),
        fits.Column("TARGET", f"{tlen}A", array=np.array([t.name for t in targets])),
        fits.Column("RAEP0", "1D", unit="deg", array=np.array([t.ra_deg for t in targets], dtype=np.float64)),
        fits.Column("DECEP0", "1D", unit="deg", array=np.array([t.dec_deg for t in targets], dtype=np.float64)),
        fits.Column("EQUINOX", "1E", unit="yr", array=np.full(m, 2000.0, dtype=np.float32)),
        fits.Column("RA_ERR", "1D", unit="deg", array=z),
        fits.Column("DEC_ERR", "1D", unit="deg", array=z),
        fits.Column("SYSVEL", "1D", unit="m/s", array=z),
        fits.Column("VELTYP", "8A", array=np.array(["UNKNOWN"] * m)),
        fits.Column("VELDEF", "8A", array=np.array(["OPTICAL"] * m)),
        fits.Column("PMRA", "1D", unit="deg/yr", array=z),
        fits.Column("PMDEC", "1D", unit="deg/yr", array=z),
        fits.Column("PMRA_ERR", "1D", unit="deg/yr", array=z),
        fits.Column("PMDEC_ERR", "1D", unit="deg/yr", array=z),
        fits.Column("PARALLAX", "1E", unit="deg", array=np.zeros(m, dtype=np.float32)),
        fits.Column("PARA_ERR", "1E", unit="deg", array=np.zeros(m, dtype=np.float32)),
        fits.Column("SPECTYP", "16A", array=np.array(["UNKNOWN"] * m)),
    ]
    if any(t.category is not None for t in targets):
        tcols.append(fits.Column("CATEGORY", "3A", array=np.array([t.category or "SCI" for t in targets])))
    hdu = fits.BinTableHDU.from_columns(tcols, name="OI_TARGET")
    hdu.header["OI_REVN"] = (2, "[1] OIFITS revision")
    return hdu


def _array_hdu(array: OiArray, wavelength: OiWavelength) -> fits.BinTableHDU:
    """``OI_ARRAY``: the stations, geocentric frame centred on :data:`VLTI_ARRAY_CENTRE_M`."""
    diam = np.asarray(array.diameters_m, dtype=np.float32)
    n = diam.size
    if array.fov_arcsec is None:
        d64 = diam.astype(np.float64)
        # ~ lambda/D, single-mode fibre lobe; 0 when the diameter is unknown (0)
        fov = np.where(d64 > 0, wavelength.eff_wave_m / np.where(d64 > 0, d64, 1.0) * _RAD_TO_ARCSEC, 0.0)
    else:
        fov = np.full(n, float(array.fov_arcsec))
    hdu = fits.BinTableHDU.from_columns([
        fits.Column("TEL_NAME", "16A", array=np.array([str(t) for t in array.telescope_names])),
        fits.Column("STA_NAME", "16A", array=np.array([str(s) for s in array.station_names])),
        fits.Column("STA_INDEX", "1I", array=np.arange(1, n + 1, dtype=np.int16)),
        fits.Column("DIAMETER", "1E", unit="m", array=diam),
        fits.Column("STAXYZ", "3D", unit="m", array=array.xyz_m),
        fits.Column("FOV", "1D", unit="arcsec", array=fov),
        fits.Column("FOVTYPE", "6A", array=np.array(["FWHM"] * n)),
    ], name="OI_ARRAY")
    hdu.header["OI_REVN"] = (2, "[1] OIFITS revision")
    hdu.header["ARRNAME"] = (array.arrname, "array name")
    hdu.header["FRAME"] = ("GEOCENTRIC", "coordinate frame")
    for axis, value in zip("XYZ", VLTI_ARRAY_CENTRE_M, strict=True):
        hdu.header[f"ARRAY{axis}"] = (value, f"[m] array centre {axis} (geocentric)")
    return hdu


def _wavelength_hdu(wavelength: OiWavelength) -> fits.BinTableHDU:
    """``OI_WAVELENGTH``: one channel."""
    hdu = fits.BinTableHDU.from_columns([
        fits.Column("EFF_WAVE", "1E", unit="m", array=np.array([wavelength.eff_wave_m], dtype=np.float32)),
        fits.Column("EFF_BAND", "1E", unit="m", array=np.array([wavelength.eff_band_m], dtype=np.float32)),
    ], name="OI_WAVELENGTH")
    hdu.header["OI_REVN"] = (2, "[1] OIFITS revision")
    hdu.header["INSNAME"] = (wavelength.insname, "instrument / detector name")
    return hdu


def _vis2_hdu(vis2: OiVis2, header: OiHeader, array: OiArray, wavelength: OiWavelength) -> fits.BinTableHDU:
    """``OI_VIS2``: one row per record, ``TIME`` = 0 (OIFITS 2), the records' stations and targets."""
    n = vis2.vis2.size
    hdu = fits.BinTableHDU.from_columns([
        fits.Column("TARGET_ID", "1I", array=vis2.target_id),
        fits.Column("TIME", "1D", unit="s", array=np.zeros(n)),
        fits.Column("MJD", "1D", unit="d", array=vis2.mjd),
        fits.Column("INT_TIME", "1D", unit="s", array=vis2.int_time_s),
        fits.Column("VIS2DATA", "1D", array=vis2.vis2),
        fits.Column("VIS2ERR", "1D", array=vis2.vis2_err),
        fits.Column("UCOORD", "1D", unit="m", array=vis2.ucoord_m),
        fits.Column("VCOORD", "1D", unit="m", array=vis2.vcoord_m),
        fits.Column("STA_INDEX", "2I", array=vis2.sta_index),
        fits.Column("FLAG", "1L", array=vis2.flag),
    ], name="OI_VIS2")
    hdu.header["OI_REVN"] = (2, "[1] OIFITS revision")
    hdu.header["DATE-OBS"] = (header.day, "UTC start date of observations")
    hdu.header["ARRNAME"] = (array.arrname, "OI_ARRAY reference")
    hdu.header["INSNAME"] = (wavelength.insname, "OI_WAVELENGTH reference")
    hdu.header.add_comment(f"VIS2DATA holds the {vis2.status}.")
    return hdu


def write_oifits_vis2(path: str | os.PathLike, target: OiTarget, array: OiArray, wavelength: OiWavelength,
                      vis2: OiVis2, header: OiHeader) -> Path:
    """Write broadband squared visibilities as an OIFITS 2 file, atomically and deterministically.

    Parameters
    ----------
    path : path-like
        Destination (temporary file in the same directory, then ``os.replace``).
    target : OiTarget
        The target (``OI_TARGET``; primary ``OBJECT``, ``RA``, ``DEC``).
    array : OiArray
        The two stations (``OI_ARRAY``).
    wavelength : OiWavelength
        The broadband channel (``OI_WAVELENGTH``).
    vis2 : OiVis2
        The squared-visibility records (``OI_VIS2``) and whether they are calibrated.
    header : OiHeader
        Observation date and the other primary-header keywords.

    Returns
    -------
    pathlib.Path
        The written file.
    """
    return write_oifits_vis2_multi(path, [target], array, wavelength, vis2, header)


def write_oifits_vis2_multi(path: str | os.PathLike, targets: Sequence[OiTarget], array: OiArray,
                            wavelength: OiWavelength, vis2: OiVis2, header: OiHeader) -> Path:
    """Write the squared visibilities of several targets (a night) as one OIFITS 2 file, atomically.

    Parameters
    ----------
    path : path-like
        Destination (temporary file in the same directory, then ``os.replace``).
    targets : sequence of OiTarget
        ``OI_TARGET`` rows, ``TARGET_ID`` 1..m in this order; one target gives the single-target layout of
        :func:`write_oifits_vis2` (primary ``OBJECT``, ``RA``, ``DEC``), several give ``OBJECT = 'MULTI'``.
    array : OiArray
        The stations (``OI_ARRAY``).
    wavelength : OiWavelength
        The broadband channel (``OI_WAVELENGTH``).
    vis2 : OiVis2
        The records, with ``target_id`` (1..m) and ``sta_index`` per record.
    header : OiHeader
        Observation date and the other primary-header keywords.

    Returns
    -------
    pathlib.Path
        The written file.
    """
    targets = list(targets)
    if not targets:
        raise OifitsFormatError("write_oifits_vis2_multi: no target")
    if vis2.target_id.min() < 1 or vis2.target_id.max() > len(targets):
        raise OifitsFormatError(f"OiVis2: target_id spans {vis2.target_id.min()}..{vis2.target_id.max()}; "
                                f"expected 1..{len(targets)} (OI_TARGET rows)")
    n_sta = len(array.station_names)
    if vis2.sta_index.min() < 1 or vis2.sta_index.max() > n_sta:
        raise OifitsFormatError(f"OiVis2: sta_index spans {vis2.sta_index.min()}..{vis2.sta_index.max()}; "
                                f"expected 1..{n_sta} (OI_ARRAY rows)")
    path = Path(path)
    hdul = fits.HDUList([_primary_hdu(header, targets, array, wavelength, vis2), _target_hdu(targets),
                         _array_hdu(array, wavelength), _wavelength_hdu(wavelength),
                         _vis2_hdu(vis2, header, array, wavelength)])
    with atomic_path(path) as tmp:
        hdul.writeto(tmp, overwrite=True, checksum=False, output_verify="exception")
    return path


def read_oifits_vis2(path: str | os.PathLike) -> dict[str, Any]:
    """Read the broadband ``OI_VIS2`` content of an OIFITS 2 file written by :func:`write_oifits_vis2`.

    Parameters
    ----------
    path : path-like
        OIFITS file.

    Returns
    -------
    dict
        ``target_name``, ``ra_deg``, ``dec_deg`` [deg]; ``mjd`` [d], ``int_time_s`` [s], ``vis2``,
        ``vis2_err``, ``flag``, ``ucoord_m``, ``vcoord_m`` [m] (arrays, shape (n,), first channel);
        ``sta_index`` (n, 2); ``eff_wave_m``, ``eff_band_m`` [m]; ``station_names``, ``telescope_names``,
        ``diameters_m``; ``insname``, ``arrname``, ``date_obs``, ``calibrated`` (bool from ``CALSTAT``),
        ``header`` (primary header as a dict); ``target_names`` (all ``OI_TARGET`` rows), ``target_id``
        (n,) per record, ``station_xyz_m`` (n_sta, 3) [m].

    Raises
    ------
    FileNotFoundError
        The file does not exist.
    OifitsFormatError
        A mandatory table, column or keyword is missing (the message names the HDU and the column).
    """
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"OIFITS file not found: {path}")
    try:
        hdul = fits.open(path, memmap=False)
    except OSError as exc:
        raise OifitsFormatError(f"{path}: not a readable FITS file ({exc})") from exc
    with hdul:
        def table(name: str) -> fits.BinTableHDU:
            try:
                return hdul[name]
            except KeyError:
                raise OifitsFormatError(f"{path}: HDU {name} is missing") from None

        def col(hdu: fits.BinTableHDU, name: str) -> np.ndarray:
            if name not in hdu.columns.names:
                raise OifitsFormatError(f"{path}: HDU {hdu.name} has no column {name}")
            return np.array(hdu.data[name])

        prim = hdul[0].header
        if prim.get("CONTENT") != "OIFITS2":
            raise OifitsFormatError(f"{path}: primary keyword CONTENT = {prim.get('CONTENT')!r}; "
                                    "expected 'OIFITS2'")
        vis, tgt, arr, wave = table("OI_VIS2"), table("OI_TARGET"), table("OI_ARRAY"), table("OI_WAVELENGTH")

        def first(a: np.ndarray) -> np.ndarray:
            return a.reshape(a.shape[0], -1)[:, 0]

        return {
            "target_name": str(col(tgt, "TARGET")[0]).strip(),
            "ra_deg": float(col(tgt, "RAEP0")[0]),
            "dec_deg": float(col(tgt, "DECEP0")[0]),
            "mjd": col(vis, "MJD").astype(np.float64),
            "int_time_s": col(vis, "INT_TIME").astype(np.float64),
            "vis2": first(col(vis, "VIS2DATA")).astype(np.float64),
            "vis2_err": first(col(vis, "VIS2ERR")).astype(np.float64),
            "flag": first(col(vis, "FLAG")).astype(bool),
            "ucoord_m": col(vis, "UCOORD").astype(np.float64),
            "vcoord_m": col(vis, "VCOORD").astype(np.float64),
            "sta_index": col(vis, "STA_INDEX").astype(np.int64),
            "eff_wave_m": float(col(wave, "EFF_WAVE")[0]),
            "eff_band_m": float(col(wave, "EFF_BAND")[0]),
            "station_names": [str(s).strip() for s in col(arr, "STA_NAME")],
            "telescope_names": [str(s).strip() for s in col(arr, "TEL_NAME")],
            "diameters_m": col(arr, "DIAMETER").astype(np.float64),
            "insname": str(vis.header.get("INSNAME", "")),
            "arrname": str(vis.header.get("ARRNAME", "")),
            "date_obs": str(prim.get("DATE-OBS", "")),
            "calibrated": prim.get("CALSTAT", "U") == "C",
            "header": dict(prim.items()),
            "target_names": [str(t).strip() for t in col(tgt, "TARGET")],
            "target_id": col(vis, "TARGET_ID").astype(np.int64),
            "station_xyz_m": col(arr, "STAXYZ").astype(np.float64),
        }
