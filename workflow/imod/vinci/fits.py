"""VINCI raw fringe-scan FITS files: writer, tolerant reader, validation.

Layout: the ESO/NEVEC "interferometry raw data" FITS binary-table family (defined by Jaffe & Cotton for NEVEC, with
VLTI, MIDI and VINCI specialisations; read by J.-B. Le Bouquin's generic ``imgFitsUtils.i`` distributed with pndrs,
written by MIDI and MATISSE). The VINCI interface control document is not public, so the VINCI-specific names below
are this pipeline's proposal:

* primary HDU (no data): ``INSTRUME='VINCI'``, ``DATE-OBS``, ``MJD-OBS``, ``RA``, ``DEC`` and
  ``HIERARCH ESO ...`` keywords. ESO names (ISS, DEL, DPR) are the VLTI ones; ``DET SCAN ST`` and
  ``DET SCAN NREADS`` are the PIONIER names (pndrs ``pndrsFiles.i``); ``DET FRAM FREQ``,
  ``DET SCAN SPEED``, ``DET SCAN LENGTH``, ``DET NSCANS`` are **invented** for this pipeline (the VINCI
  dictionary is not public) and are listed in :data:`PROPOSAL_KEYWORDS`.
* ``ARRAY_GEOMETRY`` (optional stub), ``IMAGING_DETECTOR`` (one row per region, ``REGNAME`` = PA, PB,
  I1, I2 in that order), ``IMAGING_DATA`` (one row per frame; ``DATA1..DATA4`` in ``IMAGING_DETECTOR``
  order).

Baseline OPD convention: each ``LOCALOPD`` (and ``OPD``) column holds the OPD added in that beam, and the
baseline OPD is beam 1 minus beam 2, ``opd = LOCALOPD[:, 0] - LOCALOPD[:, 1]`` [m] (= OPD_A − OPD_B, as in
``imod.vinci.synthesis``); see :attr:`VinciRaw.baseline_opd_m`. pndrs ``pndrsProcess.i`` forms
``LOCALOPD[t2] - LOCALOPD[t1]``, the opposite sign; only the sign of the fringe-position
coordinate depends on this choice.

Reader (:func:`read_vinci_raw`): tolerant of what real raw files lack (no ``TARTYP``, ``STEPPING_PHASE``, ``EXPTIME`` or
``OPD``; sky frames in separate files) and guarded by input contracts checked before any large allocation (sizes from
the header against the file and :data:`MAX_RAW_BYTES`, frames per scan against ``NAXIS2``), then on the columns
(``TIME`` in MJD near ``MJD-OBS`` and increasing, ``EXPTIME`` and the frame rate, the ``LOCALOPD`` stroke against the
header's scan length with unit mix-ups named, absurd ``DATA`` samples with their frame). Each refusal is one
:class:`VinciFormatError` naming the file, the value, what was expected and the cure.
"""

from __future__ import annotations

import logging
import math
import os
import warnings
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from types import SimpleNamespace
from typing import Any

import numpy as np
from astropy.io import fits
from numpy.typing import ArrayLike, NDArray

from imod import __version__
from imod.io.atomic import atomic_path
from imod.io.errors import file_kind

__all__ = ["EXPTIME_TOLERANCE", "FRAME_PERIOD_TOLERANCE", "FRAME_TYPES", "MAX_ABS_ADU", "MAX_ABS_OPD_M",
           "MAX_RAW_BYTES", "MJD_RANGE_D", "PROPOSAL_KEYWORDS", "REGION_ALIASES", "REGION_NAMES",
           "REQUIRED_HEADER_KEYS", "SCAN_STROKE_FACTOR", "SCAN_STROKE_RANGE_M", "TIME_WINDOW_D", "ArrayGeometry",
           "VinciFileNotFoundError", "VinciFormatError", "VinciFrames", "VinciRaw",
           "build_primary_header", "complete_scan_index", "read_vinci_raw", "write_vinci_raw"]

log = logging.getLogger(__name__)

#: Region names in ``IMAGING_DETECTOR`` order (= ``DATA1..DATA4``).
REGION_NAMES = ("PA", "PB", "I1", "I2")

#: Tolerated aliases for ``REGNAME`` on read (the names written here and a few variants).
REGION_ALIASES = {
    "PA": "PA", "PHOT_A": "PA", "PHOTA": "PA", "P_A": "PA",
    "PB": "PB", "PHOT_B": "PB", "PHOTB": "PB", "P_B": "PB",
    "I1": "I1", "INTERF_1": "I1", "INTERF1": "I1", "I_1": "I1",
    "I2": "I2", "INTERF_2": "I2", "INTERF2": "I2", "I_2": "I2",
}

#: Beams feeding each region (``IMAGING_DETECTOR.PORTS``) and whether it is interferometric.
_PORTS = {"PA": (1, 0), "PB": (2, 0), "I1": (1, 2), "I2": (1, 2)}
_CORRELATION = {"PA": 0, "PB": 0, "I1": 1, "I2": 1}

#: Frame types of ``IMAGING_DATA.TARTYP``: target, sky/background, beam A only, beam B only.
FRAME_TYPES = {"T": "target", "S": "sky/background", "A": "beam A only", "B": "beam B only"}

#: Primary-header keywords invented for the simulation (the VINCI keyword dictionary is not public).
PROPOSAL_KEYWORDS = (
    "HIERARCH ESO DET FRAM FREQ",
    "HIERARCH ESO DET SCAN SPEED",
    "HIERARCH ESO DET SCAN LENGTH",
    "HIERARCH ESO DET NSCANS",
)

#: Required ``header`` keys of :func:`write_vinci_raw`.
REQUIRED_HEADER_KEYS = (
    "OBJECT", "DATE-OBS", "MJD-OBS", "RA", "DEC", "STATION1", "STATION2", "PBL12_START", "PBL12_END",
    "PBLA12_START", "PBLA12_END", "FT_STATUS", "FRAME_RATE_HZ", "SCAN_SPEED_M_S", "SCAN_LENGTH_M",
    "NSCANS", "FRAMES_PER_SCAN",
)

# Optional convenience keys of ``header`` -> (FITS keyword, comment). Comments of numeric cards start
# with the unit in brackets (the project's header convention).
_OPTIONAL_KEYS = {
    "TAU0_S": ("HIERARCH ESO ISS AMBI TAU0 START", "[s] coherence time at start"),
    "TAU0_END_S": ("HIERARCH ESO ISS AMBI TAU0 END", "[s] coherence time at end"),
    "SEEING_ARCSEC": ("HIERARCH ESO ISS AMBI FWHM START", "[arcsec] seeing at start"),
    "SEEING_END_ARCSEC": ("HIERARCH ESO ISS AMBI FWHM END", "[arcsec] seeing at end"),
    "LST_S": ("LST", "[s] local sidereal time at start"),
    "UTC_S": ("UTC", "[s] UTC time at start"),
    "ALT_DEG": ("HIERARCH ESO ISS ALT", "[deg] altitude at start"),
    "AZ_DEG": ("HIERARCH ESO ISS AZ", "[deg] azimuth at start"),
    "T1NAME": ("HIERARCH ESO ISS CONF T1NAME", "telescope of beam 1"),
    "T2NAME": ("HIERARCH ESO ISS CONF T2NAME", "telescope of beam 2"),
    "PROG_ID": ("HIERARCH ESO OBS PROG ID", "programme identifier"),
    "FRNG_FREQ_HZ": ("HIERARCH ESO INS FRNG FREQ", "[Hz] nominal fringe frequency"),
}
_DPR_DEFAULTS = {"DPR_CATG": "SCIENCE", "DPR_TYPE": "OBJECT", "DPR_TECH": "INTERFEROMETRY"}
_HANDLED_KEYS = set(REQUIRED_HEADER_KEYS) | set(_OPTIONAL_KEYS) | set(_DPR_DEFAULTS) | {
    "ORIGIN", "DATE", "TELESCOP", "FILT1_NAME", "HISTORY", "COMMENT"}


class VinciFormatError(ValueError):
    """A VINCI raw file or writer argument does not follow the documented layout."""


class VinciFileNotFoundError(VinciFormatError, FileNotFoundError):
    """The VINCI raw file does not exist (also a ``FileNotFoundError``)."""


# --------------------------------------------------------------------------------------------- writer
def _card_value(value: Any, what: str) -> Any:
    """Return a FITS-serialisable header value or raise ``VinciFormatError``."""
    if isinstance(value, np.generic):
        value = value.item()
    if isinstance(value, bool | str):
        return value
    if isinstance(value, int | float):
        if isinstance(value, float) and not math.isfinite(value):
            raise VinciFormatError(f"header value {what} = {value!r}: FITS headers cannot hold NaN/inf")
        return value
    raise VinciFormatError(f"header value {what} = {value!r} has type {type(value).__name__}; "
                           "expected bool, int, float or str")


def _num(header: Mapping[str, Any], key: str, kind: type = float) -> float | int:
    """Header value ``key`` converted to ``kind`` or a ``VinciFormatError`` naming the key."""
    try:
        value = kind(header[key])
    except (TypeError, ValueError):
        raise VinciFormatError(f"write_vinci_raw: header {key} = {header[key]!r}; "
                               "expected a number") from None
    if kind is int and value != float(header[key]):
        raise VinciFormatError(f"write_vinci_raw: header {key} = {header[key]!r}; expected an integer")
    return value


def _set(hdr: fits.Header, key: str, value: Any, comment: str) -> None:
    hdr[key] = (_card_value(value, key), comment)


def _frames_array(name: str, value: ArrayLike, n: int | None, dtype: type, ncol: int | None = None
                  ) -> NDArray:
    arr = np.asarray(value, dtype=dtype)
    expected = (n,) if ncol is None else (n, ncol)
    if n is not None and arr.shape != expected:
        raise VinciFormatError(f"write_vinci_raw: argument {name} has shape {arr.shape}; expected "
                               f"{expected} (n_frames{'' if ncol is None else f', {ncol}'})")
    if arr.dtype.kind == "f" and not np.all(np.isfinite(arr)):
        bad = int(np.flatnonzero(~np.isfinite(arr.reshape(arr.shape[0], -1)).any(axis=1))[0])
        raise VinciFormatError(f"write_vinci_raw: argument {name} has a non-finite value at frame {bad}")
    return arr


def _date_from_obs(date_obs: str) -> str:
    """Deterministic ``DATE`` (file creation) derived from ``DATE-OBS``: ISO, seconds resolution."""
    return str(date_obs)[:19]


def _apply_extras(hdr: fits.Header, extras: Mapping[str, Any]) -> None:
    """Write free-form extra header entries (see :func:`write_vinci_raw`, ``header``)."""
    for key, value in extras.items():
        if key in ("HISTORY", "COMMENT"):
            lines = [value] if isinstance(value, str) else list(value)
            for line in lines:
                (hdr.add_history if key == "HISTORY" else hdr.add_comment)(str(line))
            continue
        val, comment = value if isinstance(value, tuple) else (value, "")
        if not comment and not isinstance(val, bool | str):
            comment = "[?] extra value, unit not given"
        upper = key.upper()
        if upper.startswith("HIERARCH "):
            card = key
        elif upper.startswith("ESO "):
            card = f"HIERARCH {key}"
        elif len(key) <= 8 and key.replace("-", "").replace("_", "").isalnum() and key == upper:
            card = key
        else:
            card = f"HIERARCH {key}"
        _set(hdr, card, val, comment)


def build_primary_header(header: Mapping[str, Any]) -> fits.Header:
    """Primary header of a VINCI raw file from the ``header`` mapping of :func:`write_vinci_raw`.

    Parameters
    ----------
    header : mapping
        See :func:`write_vinci_raw`.

    Returns
    -------
    astropy.io.fits.Header
    """
    missing = [k for k in REQUIRED_HEADER_KEYS if k not in header]
    if missing:
        raise VinciFormatError(f"write_vinci_raw: header is missing required keys {missing}")
    ft = str(header["FT_STATUS"]).upper()
    if ft not in ("ON", "OFF"):
        raise VinciFormatError(f"write_vinci_raw: header FT_STATUS = {header['FT_STATUS']!r}; "
                               "expected 'ON' or 'OFF'")
    h = fits.Header()
    _set(h, "ORIGIN", header.get("ORIGIN", f"imod {__version__} simulation"), "origin of the file")
    _set(h, "DATE", header.get("DATE", _date_from_obs(header["DATE-OBS"])),
         "file creation date (derived from DATE-OBS)")
    _set(h, "TELESCOP", header.get("TELESCOP", "ESO-VLTI"), "telescope")
    _set(h, "INSTRUME", "VINCI", "instrument")
    _set(h, "OBJECT", header["OBJECT"], "target name")
    _set(h, "DATE-OBS", header["DATE-OBS"], "UTC start of observation")
    _set(h, "MJD-OBS", _num(header, "MJD-OBS"), "[d] MJD at start of observation")
    _set(h, "RA", _num(header, "RA"), "[deg] right ascension (J2000)")
    _set(h, "DEC", _num(header, "DEC"), "[deg] declination (J2000)")
    _set(h, "EQUINOX", 2000.0, "[yr] equinox of RA, DEC")
    _set(h, "HIERARCH ESO OBS TARG NAME", header["OBJECT"], "target name")
    for key, default in _DPR_DEFAULTS.items():
        _set(h, f"HIERARCH ESO DPR {key[4:]}", header.get(key, default), "data product category")
    _set(h, "HIERARCH ESO ISS CONF STATION1", header["STATION1"], "station of beam 1")
    _set(h, "HIERARCH ESO ISS CONF STATION2", header["STATION2"], "station of beam 2")
    _set(h, "HIERARCH ESO ISS PBL12 START", _num(header, "PBL12_START"), "[m] proj. baseline, start")
    _set(h, "HIERARCH ESO ISS PBL12 END", _num(header, "PBL12_END"), "[m] proj. baseline, end")
    _set(h, "HIERARCH ESO ISS PBLA12 START", _num(header, "PBLA12_START"), "[deg] baseline PA, start")
    _set(h, "HIERARCH ESO ISS PBLA12 END", _num(header, "PBLA12_END"), "[deg] baseline PA, end")
    _set(h, "HIERARCH ESO DEL FT STATUS", ft, "fringe tracker status")
    _set(h, "HIERARCH ESO DET SCAN ST", True, "scanning on (pndrs name)")
    _set(h, "HIERARCH ESO DET SCAN NREADS", _num(header, "FRAMES_PER_SCAN", int),
         "[1] frames per scan (pndrs)")
    _set(h, "HIERARCH ESO DET FRAM FREQ", _num(header, "FRAME_RATE_HZ"), "[Hz] frame rate (proposal)")
    _set(h, "HIERARCH ESO DET SCAN SPEED", _num(header, "SCAN_SPEED_M_S"), "[m/s] OPD speed (proposal)")
    _set(h, "HIERARCH ESO DET SCAN LENGTH", _num(header, "SCAN_LENGTH_M"), "[m] OPD stroke (proposal)")
    _set(h, "HIERARCH ESO DET NSCANS", _num(header, "NSCANS", int), "[1] scans in file (proposal)")
    _set(h, "HIERARCH ESO INS FILT1 NAME", header.get("FILT1_NAME", "K"), "filter")
    for key, (card, comment) in _OPTIONAL_KEYS.items():
        if key in header:
            _set(h, card, header[key], comment)
    _apply_extras(h, {k: v for k, v in header.items() if k not in _HANDLED_KEYS})
    _apply_extras(h, {k: header[k] for k in ("COMMENT", "HISTORY") if k in header})
    h.add_comment("Invented keywords (VINCI dictionary not public): " + ", ".join(
        k.removeprefix("HIERARCH ESO ") for k in PROPOSAL_KEYWORDS))
    h.add_comment("Baseline OPD = LOCALOPD[1] - LOCALOPD[2] (1-based beams: beam A minus beam B)")
    return h


@dataclass(frozen=True, eq=False)
class VinciFrames:
    """The per-frame content of a VINCI raw file (one row of ``IMAGING_DATA`` per frame).

    Parameters
    ----------
    pa : array_like, shape (n_frames,)
        Photometric output of beam A [adu] (``DATA1``, ``REGNAME`` PA).
    pb : array_like, shape (n_frames,)
        Photometric output of beam B [adu] (``DATA2``, PB).
    i1 : array_like, shape (n_frames,)
        Interferometric output 1 [adu] (``DATA3``, I1).
    i2 : array_like, shape (n_frames,)
        Interferometric output 2, in antiphase [adu] (``DATA4``, I2).
    time_mjd : array_like, shape (n_frames,)
        Frame times, MJD [d] (float64).
    exptime_s : float or array_like, shape (n_frames,)
        Frame exposure time [s] (1 / frame rate for a continuously read detector).
    opd_m : array_like, shape (n_frames, 2)
        Per-beam total OPD (delay line + scanner) [m].
    localopd_m : array_like, shape (n_frames, 2)
        Per-beam scanner OPD [m]. The baseline OPD used by the DRS is ``localopd_m[:, 0] - localopd_m[:, 1]``
        (beam A minus beam B).
    stepping_phase : array_like of int, shape (n_frames,)
        1-based frame index within its scan, restarting at 1 every scan (1..FRAMES_PER_SCAN).
    tartyp : array_like of str, shape (n_frames,), optional
        Frame type per frame (``TARTYP``): ``'T'`` target (default for every frame), ``'S'`` sky /
        background (shutters closed or off-source; DRS step 0), ``'A'`` / ``'B'`` only beam A / B open
        (single-beam calibration frames for the κ matrix). Only ``'T'`` frames form the scans.

    Notes
    -----
    The values are checked (shapes, finite numbers, integer phases, frame types) when the file is written, by
    :func:`write_vinci_raw`, whose messages name the field.
    """

    pa: ArrayLike
    pb: ArrayLike
    i1: ArrayLike
    i2: ArrayLike
    time_mjd: ArrayLike
    exptime_s: ArrayLike
    opd_m: ArrayLike
    localopd_m: ArrayLike
    stepping_phase: ArrayLike
    tartyp: ArrayLike | None = None


@dataclass(frozen=True, eq=False)
class ArrayGeometry:
    """The two telescopes of a VINCI file, written as the ``ARRAY_GEOMETRY`` stub.

    Parameters
    ----------
    tel_name : sequence of str, length 2
        Telescope names of beams 1 and 2 (``TEL_NAME``).
    sta_name : sequence of str, length 2
        Station names (``STA_NAME``).
    diameter_m : sequence of float, length 2, optional
        Aperture diameters [m] (``DIAMETER``; NaN when not given).
    staxyz_m : array_like, shape (2, 3), optional
        Geocentric station offsets from the VLTI array centre [m] (``STAXYZ``; zeros when not given).
    """

    tel_name: Sequence[str]
    sta_name: Sequence[str]
    diameter_m: Sequence[float] | None = None
    staxyz_m: ArrayLike | None = None


def _frame_columns(frames: VinciFrames) -> dict[str, NDArray]:
    """The validated, typed columns of ``frames`` (keys: the region names and time, exptime, opd, localopd,
    stepping_phase, tartyp)."""
    pa_arr = _frames_array("pa", frames.pa, None, np.float64)
    if pa_arr.ndim != 1 or pa_arr.size == 0:
        raise VinciFormatError(f"write_vinci_raw: argument pa has shape {pa_arr.shape}; expected (n_frames,)")
    n = pa_arr.shape[0]
    cols = {"PA": pa_arr, "PB": _frames_array("pb", frames.pb, n, np.float64),
            "I1": _frames_array("i1", frames.i1, n, np.float64), "I2": _frames_array("i2", frames.i2, n, np.float64)}
    cols["time"] = _frames_array("time_mjd", frames.time_mjd, n, np.float64)
    exptime_in = np.asarray(frames.exptime_s, dtype=np.float64)
    if exptime_in.ndim == 0:
        exptime_in = np.full(n, float(exptime_in))
    cols["exptime"] = _frames_array("exptime_s", exptime_in, n, np.float64)
    cols["opd"] = _frames_array("opd_m", frames.opd_m, n, np.float64, 2)
    cols["localopd"] = _frames_array("localopd_m", frames.localopd_m, n, np.float64, 2)
    sp_in = np.asarray(frames.stepping_phase)
    if sp_in.dtype.kind not in "iu" and not np.all(np.mod(sp_in, 1) == 0):
        raise VinciFormatError("write_vinci_raw: argument stepping_phase must hold integers")
    cols["stepping_phase"] = _frames_array("stepping_phase", sp_in, n, np.int64)
    if frames.tartyp is None:
        cols["tartyp"] = np.full(n, "T")
    else:
        tt = np.char.upper(np.asarray(frames.tartyp).astype(str))
        if tt.shape != (n,) or not np.all(np.isin(tt, list(FRAME_TYPES))):
            raise VinciFormatError(f"write_vinci_raw: argument tartyp must be ({n},) of {list(FRAME_TYPES)}")
        cols["tartyp"] = tt
    return cols


def write_vinci_raw(path: str | os.PathLike, frames: VinciFrames, header: Mapping[str, Any],
                    array_geometry: ArrayGeometry | None = None) -> Path:
    """Write one VINCI raw fringe-scan FITS file atomically.

    Parameters
    ----------
    path : path-like
        Destination; written under a temporary name in the same directory, then renamed, so an error
        never leaves a partial file. Overwrites an existing file.
    frames : VinciFrames
        Detector signals [adu] (stored as float32 in ``DATA1..DATA4``, ``REGNAME`` PA, PB, I1, I2), frame
        times [MJD], exposure times [s], per-beam OPD and scanner OPD [m], stepping phase and frame types.
    header : mapping
        Primary-header values. Required: ``OBJECT``, ``DATE-OBS`` (ISO), ``MJD-OBS`` [d], ``RA``,
        ``DEC`` [deg], ``STATION1``, ``STATION2``, ``PBL12_START``, ``PBL12_END`` [m],
        ``PBLA12_START``, ``PBLA12_END`` [deg], ``FT_STATUS`` ('ON'/'OFF'), ``FRAME_RATE_HZ``,
        ``SCAN_SPEED_M_S``, ``SCAN_LENGTH_M``, ``NSCANS``, ``FRAMES_PER_SCAN``. Optional:
        ``ORIGIN``, ``DATE`` (default: ``DATE-OBS`` to the second, so that identical inputs give
        identical bytes), ``TELESCOP``, ``FILT1_NAME`` (default 'K'), ``DPR_CATG``/``DPR_TYPE``/
        ``DPR_TECH``, the convenience keys of ``_OPTIONAL_KEYS`` (``TAU0_S``, ``SEEING_ARCSEC``,
        ``LST_S``, ``T1NAME``, ...), ``HISTORY``/``COMMENT`` (str or list of str, e.g. simulation
        provenance) and any other key: written verbatim if it is a legal 8-character keyword, else
        as ``HIERARCH <key>`` (``ESO ...`` keys get the ``HIERARCH`` prefix); a value may be a
        ``(value, comment)`` tuple.
    array_geometry : ArrayGeometry, optional
        If given, an ``ARRAY_GEOMETRY`` stub is written (telescope and station names, diameters [m], station
        offsets [m]).

    Returns
    -------
    pathlib.Path
        The written file.

    Raises
    ------
    VinciFormatError
        An argument has the wrong shape, holds NaN/inf, or a required header key is missing.
    """
    path = Path(path)
    cols = _frame_columns(frames)
    hdr0 = build_primary_header(header)
    fps = _num(header, "FRAMES_PER_SCAN", int)
    sp = cols["stepping_phase"]
    if sp.min() < 1 or sp.max() > fps:
        raise VinciFormatError(f"write_vinci_raw: stepping_phase spans {sp.min()}..{sp.max()}; expected "
                               f"1..FRAMES_PER_SCAN = 1..{fps}")

    hdus = [fits.PrimaryHDU(header=hdr0)]
    if array_geometry is not None:
        hdus.append(_array_geometry_hdu(array_geometry))
    hdus.append(_imaging_detector_hdu())
    hdus.append(_imaging_data_hdu(cols, fps, header))
    hdul = fits.HDUList(hdus)
    _atomic_writeto(hdul, path)
    return path


def _atomic_writeto(hdul: fits.HDUList, path: Path) -> None:
    """Write ``hdul`` to a temporary file next to ``path`` and rename it (no partial file on error)."""
    with atomic_path(path) as tmp, warnings.catch_warnings():
        warnings.simplefilter("error", fits.verify.VerifyWarning)  # truncated cards are bugs here
        hdul.writeto(tmp, overwrite=True, checksum=False, output_verify="exception")


def _array_geometry_hdu(geo: ArrayGeometry) -> fits.BinTableHDU:
    tel = [str(t) for t in geo.tel_name]
    sta = [str(s) for s in geo.sta_name]
    if len(tel) != 2 or len(sta) != 2:
        raise VinciFormatError("write_vinci_raw: array_geometry tel_name and sta_name need 2 entries")
    diam = np.asarray([np.nan, np.nan] if geo.diameter_m is None else geo.diameter_m, dtype=np.float32)
    xyz = np.asarray(np.zeros((2, 3)) if geo.staxyz_m is None else geo.staxyz_m, dtype=np.float64)
    if diam.shape != (2,) or xyz.shape != (2, 3):
        raise VinciFormatError("write_vinci_raw: array_geometry diameter_m must be (2,), staxyz_m (2, 3)")
    hdu = fits.BinTableHDU.from_columns([
        fits.Column("TEL_NAME", "16A", array=np.array(tel)),
        fits.Column("STA_NAME", "16A", array=np.array(sta)),
        fits.Column("STA_INDEX", "1I", array=np.array([1, 2], dtype=np.int16)),
        fits.Column("DIAMETER", "1E", unit="m", array=diam),
        fits.Column("STAXYZ", "3D", unit="m", array=xyz),
    ], name="ARRAY_GEOMETRY")
    hdu.header["ARRNAME"] = ("VLTI", "array name")
    hdu.header["FRAME"] = ("GEOCENTRIC", "coordinate frame")
    # VLTI array centre, as in pndrs pndrsOiData.i
    for axis, value in zip("XYZ", (1945458.40719, -5464447.67009, -2658804.58123), strict=True):
        hdu.header[f"ARRAY{axis}"] = (value, f"[m] array centre {axis} (geocentric)")
    return hdu


def _imaging_detector_hdu() -> fits.BinTableHDU:
    hdu = fits.BinTableHDU.from_columns([
        fits.Column("REGION", "1I", array=np.arange(1, 5, dtype=np.int16)),
        fits.Column("DETECTOR", "1I", array=np.ones(4, dtype=np.int16)),
        fits.Column("PORTS", "2I", array=np.array([_PORTS[r] for r in REGION_NAMES], dtype=np.int16)),
        fits.Column("CORRELATION", "1I", array=np.array([_CORRELATION[r] for r in REGION_NAMES],
                                                        dtype=np.int16)),
        fits.Column("REGNAME", "16A", array=np.array(REGION_NAMES)),
    ], name="IMAGING_DETECTOR")
    hdu.header["NREGION"] = (4, "[1] number of detector regions")
    hdu.header["MAXTEL"] = (2, "[1] number of beams")
    return hdu


def _imaging_data_hdu(data: dict[str, NDArray], fps: int, header: Mapping[str, Any]) -> fits.BinTableHDU:
    """``IMAGING_DATA`` from the validated columns of :func:`_frame_columns`."""
    n = data["time"].shape[0]
    cols = [
        fits.Column("FRAMECNT", "1J", array=np.arange(1, n + 1, dtype=np.int32)),
        fits.Column("TIME", "1D", unit="d", array=data["time"]),
        fits.Column("EXPTIME", "1E", unit="s", array=data["exptime"].astype(np.float32)),
        fits.Column("OPD", "2D", unit="m", array=data["opd"]),
        fits.Column("LOCALOPD", "2D", unit="m", array=data["localopd"]),
        fits.Column("STEPPING_PHASE", "1I", array=data["stepping_phase"].astype(np.int16)),
        fits.Column("TARTYP", "1A", array=data["tartyp"]),
        fits.Column("TARGET", "1I", array=np.ones(n, dtype=np.int16)),
    ]
    cols += [fits.Column(f"DATA{k + 1}", "1E", unit="adu", array=data[name].astype(np.float32))
             for k, name in enumerate(REGION_NAMES)]
    hdu = fits.BinTableHDU.from_columns(cols, name="IMAGING_DATA")
    hdu.header["NREGION"] = (4, "[1] number of detector regions")
    hdu.header["MAXTEL"] = (2, "[1] number of beams")
    hdu.header["MAXSTEP"] = (fps, "[1] frames per scan")
    hdu.header["MJD-OBS"] = (_num(header, "MJD-OBS"), "[d] MJD at start of observation")
    hdu.header["DATE-OBS"] = (str(header["DATE-OBS"]), "UTC start of observation")
    return hdu


# --------------------------------------------------------------------------------------------- reader
@dataclass
class VinciRaw:
    """Content of one VINCI raw file (frames in file order, SI units).

    Parameters
    ----------
    signals : dict of str to ndarray, shape (n_frames,)
        ``"PA"``, ``"PB"``, ``"I1"``, ``"I2"`` detector signals [adu] (float64).
    time_mjd : ndarray, shape (n_frames,)
        Frame times, MJD [d].
    exptime_s : ndarray, shape (n_frames,)
        Exposure time per frame [s].
    opd_m : ndarray, shape (n_frames, 2)
        Per-beam total OPD [m].
    localopd_m : ndarray, shape (n_frames, 2)
        Per-beam scanner OPD [m].
    stepping_phase : ndarray of int, shape (n_frames,)
        1-based frame index within the scan.
    header : astropy.io.fits.Header
        Primary header.
    frames_per_scan : int
        Frames per complete scan (``IMAGING_DATA`` ``MAXSTEP``).
    n_scans : int
        Number of complete scans (runs 1..frames_per_scan of ``stepping_phase``); set from
        ``scan_frame_index`` on construction (the value passed is ignored).
    scan_frame_index : ndarray of int, shape (n_scans, frames_per_scan)
        Frame indices of each complete scan; computed from ``stepping_phase`` if not given.
    source : str
        File name (for messages).
    tartyp : ndarray of str, shape (n_frames,), optional
        Frame type (:data:`FRAME_TYPES`); None means every frame is a target frame. Scans are formed from
        the ``'T'`` frames only.
    sky_sources : tuple of str
        Separate sky files whose frames were appended (``read_vinci_raw(..., sky=...)``); empty by default.
    """

    signals: dict[str, NDArray[np.float64]]
    time_mjd: NDArray[np.float64]
    exptime_s: NDArray[np.float64]
    opd_m: NDArray[np.float64]
    localopd_m: NDArray[np.float64]
    stepping_phase: NDArray[np.int64]
    header: fits.Header
    frames_per_scan: int
    n_scans: int = -1
    scan_frame_index: NDArray[np.int64] | None = field(default=None, repr=False)
    source: str = "<memory>"
    tartyp: NDArray[np.str_] | None = None
    sky_sources: tuple[str, ...] = ()

    def __post_init__(self) -> None:
        if self.scan_frame_index is None:
            target = None if self.tartyp is None else (np.asarray(self.tartyp) == "T")
            self.scan_frame_index = complete_scan_index(self.stepping_phase, self.frames_per_scan,
                                                        source=self.source, target=target)
        self.n_scans = int(self.scan_frame_index.shape[0])

    @property
    def baseline_opd_m(self) -> NDArray[np.float64]:
        """Baseline scanner OPD ``LOCALOPD[:, 0] - LOCALOPD[:, 1]`` (beam A − beam B) [m], shape (n_frames,)."""
        return self.localopd_m[:, 0] - self.localopd_m[:, 1]

    @property
    def frame_rate_hz(self) -> float:
        """Frame rate [Hz]: header ``ESO DET FRAM FREQ`` if present, else 1 / median ``EXPTIME``."""
        value = self.header.get("HIERARCH ESO DET FRAM FREQ")
        if value is not None and float(value) > 0:
            return float(value)
        return float(1.0 / np.median(self.exptime_s))

    @property
    def scan_speed_m_s(self) -> float | None:
        """Header scan speed ``ESO DET SCAN SPEED`` [m/s], or None if absent."""
        value = self.header.get("HIERARCH ESO DET SCAN SPEED")
        return None if value is None else float(value)

    def frames_of_type(self, kind: str) -> NDArray[np.int64]:
        """Indices of the frames whose ``TARTYP`` is ``kind`` ('T', 'S', 'A' or 'B'), shape (n,)."""
        if self.tartyp is None:
            return np.arange(self.time_mjd.shape[0]) if kind == "T" else np.zeros(0, dtype=np.int64)
        return np.flatnonzero(np.asarray(self.tartyp) == kind)

    def to_scans(self, values: ArrayLike) -> NDArray:
        """Reshape a per-frame array (n_frames, ...) to (n_scans, frames_per_scan, ...)."""
        return np.asarray(values)[self.scan_frame_index]

    def scan_signals(self) -> dict[str, NDArray[np.float64]]:
        """Signals reshaped to (n_scans, frames_per_scan) [adu], keyed PA, PB, I1, I2."""
        return {k: self.to_scans(v) for k, v in self.signals.items()}


def complete_scan_index(stepping_phase: ArrayLike, frames_per_scan: int, *, source: str = "<memory>",
                        target: ArrayLike | None = None) -> NDArray[np.int64]:
    """Frame indices of the complete scans found in ``stepping_phase``.

    A complete scan is a run of consecutive frames whose phases are 1, 2, ..., ``frames_per_scan``
    (pndrs ``pndrsReformData`` reshapes the same way with ``DET SCAN NREADS``). Incomplete runs
    (typically a truncated last scan) are dropped with a logged warning. Memory is O(n_frames) whatever
    ``frames_per_scan`` is (a run is complete when it starts at phase 1 and every step within it is +1).

    Parameters
    ----------
    stepping_phase : array_like of int, shape (n_frames,)
        1-based frame index within the scan.
    frames_per_scan : int
        Expected frames per scan (>= 1).
    source : str
        File name for messages.
    target : array_like of bool, shape (n_frames,), optional
        Frames that may belong to a scan (``TARTYP == 'T'``); default all.

    Returns
    -------
    ndarray of int, shape (n_scans, frames_per_scan)
    """
    sp = np.asarray(stepping_phase, dtype=np.int64)
    fps = int(frames_per_scan)
    if fps < 1:
        raise VinciFormatError(f"{source}: frames per scan = {fps}; expected >= 1")
    if target is not None:
        sp = np.where(np.asarray(target, dtype=bool), sp, 0)  # non-target frames break every run
    n = sp.shape[0]
    starts = np.flatnonzero(sp == 1)
    if starts.size == 0:
        raise VinciFormatError(f"{source}: HDU IMAGING_DATA column STEPPING_PHASE never equals 1; "
                               "expected scans numbered 1..MAXSTEP")
    # broken[i] = 1 where frame i+1 does not continue frame i (phase + 1); a run s..s+fps-1 is complete iff it fits
    # in the file and has no break inside
    broken = np.concatenate([[0], np.cumsum(sp[1:] != sp[:-1] + 1)])
    ends = starts + fps - 1
    inside = ends < n
    ok = np.zeros(starts.size, dtype=bool)
    ok[inside] = broken[ends[inside]] == broken[starts[inside]]
    n_bad = int((~ok).sum())
    if n_bad:
        log.warning("%s: dropped %d incomplete scan(s) (STEPPING_PHASE not a full 1..%d run)",
                    source, n_bad, fps)
    n_lead = int(starts[0] if target is None else np.sum(np.asarray(target, dtype=bool)[:starts[0]]))
    if n_lead > 0:
        log.warning("%s: dropped %d leading target frame(s) before the first STEPPING_PHASE = 1", source, n_lead)
    if not ok.any():
        raise VinciFormatError(f"{source}: HDU IMAGING_DATA holds no complete scan of "
                               f"{fps} frames (STEPPING_PHASE 1..{fps})")
    return starts[ok][:, None] + np.arange(fps)[None, :]


# ------------------------------------------------------------------------- reader contracts: limits and their reasons
#: Cap [bytes] on the reader's working copy of one file's ``IMAGING_DATA``, estimated from the header before any data
#: is read: rows (``NAXIS2``) x values per row (the sum of the ``TFORM`` repeat counts) x 8 bytes (each value held
#: as float64). 512 MiB is 4.8 million frames of the 14 values a VINCI frame holds, ~9 000 scans of 512 frames: 18
#: times the largest batch this pipeline simulates and reduces (rule ``drs``: 500 scans of 512 frames, ~1.5 GB in the
#: DRS). A header claiming more is corrupt or not one VINCI batch; pass ``max_raw_bytes`` to :func:`read_vinci_raw`
#: to read it anyway.
MAX_RAW_BYTES = 512 * 2**20

#: Window [d] around ``MJD-OBS`` within which every frame's ``TIME`` must lie. A VINCI batch lasts minutes, so 1 d
#: refuses seconds or frame counters in ``TIME`` and JD (= MJD + 2400000.5) while accepting any real batch.
TIME_WINDOW_D = 1.0

#: ``TIME`` range [MJD] when the header has no ``MJD-OBS``: 1950-01-01 to 2100-01-01.
MJD_RANGE_D = (33282.0, 88069.0)

#: Largest relative difference between the median ``TIME`` step and the frame period 1 / frame rate (header
#: ``DET FRAM FREQ``, else 1 / median ``EXPTIME``: the rate the DRS puts on the fringe frequencies).
FRAME_PERIOD_TOLERANCE = 0.1

#: ``EXPTIME`` may exceed the frame period 1 / ``DET FRAM FREQ`` by this fraction at most (float32 storage and a
#: rounded header rate; a frame cannot integrate longer than it lasts).
EXPTIME_TOLERANCE = 0.01

#: Largest |``DATA``| [adu] accepted. Not an ADC range: the digitisation of VINCI's LISA camera (ESO VINCI instrument
#: page) is not in a public document, and the simulation does not saturate (bright-star frames on the UTs reach ~1e6
#: adu). 1e12 adu is 1.5e7 pixels at the full scale of a 16-bit converter: it flags fill values (float32 max 3.4e38)
#: and overflowed sums, never a photon count.
MAX_ABS_ADU = 1e12

#: Largest |``OPD``| [m]: a VLTI delay line adds at most ~120 m of optical path (a 60 m carriage rail, double pass;
#: ESO VLTI delay-line description); 300 m leaves a margin and still catches µm (x 1e6) or mm (x 1e3) stored as m.
MAX_ABS_OPD_M = 300.0

#: The measured scan stroke (peak-to-valley of the baseline ``LOCALOPD`` per scan, median over scans) and the header's
#: (``DET SCAN LENGTH``, else ``DET SCAN SPEED`` x frames per scan / frame rate) must agree within this factor.
SCAN_STROKE_FACTOR = 2.0

#: Scan stroke window [m] when the header gives neither length nor speed: a scan must cover more than 1 µm (the
#: K-band coherence length is ~12 µm) and less than 0.1 m (a piezo scanner's range is < 1 mm).
SCAN_STROKE_RANGE_M = (1e-6, 0.1)

# TUNIT of a length column -> factor to metres (FITS standard, Pence et al. 2010, A&A 524, A42, Table 3).
_LENGTH_UNITS = {"": 1.0, "m": 1.0, "meter": 1.0, "metre": 1.0, "meters": 1.0, "metres": 1.0, "mm": 1e-3,
                 "um": 1e-6, "micron": 1e-6, "microns": 1e-6, "µm": 1e-6, "μm": 1e-6, "nm": 1e-9}
# powers of ten that a length stored in the wrong unit shows: exponent of (found / expected) -> likely mix-up
_UNIT_MIXUPS = {3: "mm stored as m", 6: "µm stored as m", 9: "nm stored as m",
                -3: "m stored where mm are expected", -6: "m stored where µm are expected"}
_PRODUCER = ("results", "cases")


def _cure(path: Path) -> str:
    """The cure appended to a reader message: the producer rule for a pipeline artefact, else fixing the file."""
    parts = Path(os.path.abspath(path)).parts
    if len(parts) >= 4 and parts[-4:-2] == _PRODUCER and parts[-1] == "vinci.fits":
        return (f" [this file is made by rule vinci_fits (results/cases/{parts[-2]}/vinci.fits): rerun it with "
                "`snakemake --forcerun vinci_fits`]")
    return (" [a user's raw file (e.g. data/observations/<name>.fits) is made by no rule: the cure is fixing the "
            "file (re-export it, or correct the named keyword or column)]")


def _unit_hint(ratio: float) -> str:
    """'; looks like <unit mix-up>' when ``ratio`` is within a factor 3 of a power of ten in :data:`_UNIT_MIXUPS`."""
    if not (ratio > 0 and math.isfinite(ratio)):
        return ""
    exponent = round(math.log10(ratio))
    if exponent in _UNIT_MIXUPS and abs(math.log10(ratio) - exponent) < math.log10(3):
        return f"; a factor ~1e{exponent:+03d}: a unit mix-up ({_UNIT_MIXUPS[exponent]})?"
    return ""


def _header_number(hdr: fits.Header, key: str, path: Path, where: str) -> float | None:
    """Numeric header value ``key`` (None if absent) or a message naming the keyword and its value."""
    value = hdr.get(key)
    if value is None:
        return None
    try:
        out = float(value)
        if isinstance(value, bool) or not math.isfinite(out):
            raise ValueError
    except (TypeError, ValueError):
        raise VinciFormatError(f"{path}: {where} keyword {key.removeprefix('HIERARCH ')} = {value!r}; "
                               "expected a finite number") from None
    return out


def _open_hdul(path: Path) -> fits.HDUList:
    if not path.is_file():
        raise VinciFileNotFoundError(f"VINCI raw file not found: {path}")
    hdul = None
    try:
        with warnings.catch_warnings():  # a truncation is reported by _check_truncation, with the cure
            warnings.filterwarnings("ignore", message="File may have been truncated")
            warnings.simplefilter("ignore", fits.verify.VerifyWarning)  # the message below says it
            hdul = fits.open(path, memmap=False)
            hdul.verify("silentfix")
            _ = hdul[0].header
            hdul.readall()  # the headers of every HDU (the data stays on disk until read)
    except (OSError, fits.VerifyError, IndexError, ValueError) as exc:
        if hdul is not None:
            hdul.close()
        size = path.stat().st_size
        block = "" if size % 2880 == 0 else ", not a multiple of the 2880-byte FITS block"
        kind = file_kind(path)
        if kind and "FITS" not in kind:
            what = f"it is {kind}, not FITS (file size {size} bytes)"
        else:
            what = f"truncated or corrupt FITS (file size {size} bytes{block})"
        raise VinciFormatError(f"{path}: not a readable FITS file: {what}; {type(exc).__name__}: {exc}") from exc
    return hdul


def _hdu(hdul: fits.HDUList, name: str, path: Path) -> fits.BinTableHDU:
    try:
        hdu = hdul[name]
    except KeyError:
        names = [h.name for h in hdul]
        raise VinciFormatError(f"{path}: HDU {name} is missing (HDUs present: {names})") from None
    if not isinstance(hdu, fits.BinTableHDU):
        raise VinciFormatError(f"{path}: HDU {name} is a {type(hdu).__name__}; expected a binary table")
    return hdu


def _check_truncation(hdul: fits.HDUList, path: Path) -> None:
    """Refuse an HDU whose data (header ``NAXISn``, ``PCOUNT``) extends beyond the end of the file."""
    size = path.stat().st_size
    block = "" if size % 2880 == 0 else ", not a multiple of the 2880-byte FITS block"
    for k, hdu in enumerate(hdul):
        info = hdu.fileinfo()
        if isinstance(hdu, fits.hdu.base._CorruptedHDU) or info is None:
            raise VinciFormatError(f"{path}: truncated or corrupt FITS: HDU {k} ({hdu.name}) cannot be parsed "
                                   f"(file size {size} bytes{block})")
        need = int(info["datLoc"]) + int(hdu.size)
        if need > size:
            raise VinciFormatError(
                f"{path}: truncated or corrupt FITS: HDU {k} ({hdu.name or 'PRIMARY'}) declares {hdu.size} bytes of "
                f"data (NAXIS1 x NAXIS2 = {hdu.header.get('NAXIS1')} x {hdu.header.get('NAXIS2')}) ending at byte "
                f"{need}, but the file holds {size} bytes{block}")


def _check_memory(data_hdu: fits.BinTableHDU, path: Path, max_raw_bytes: int) -> int:
    """Rows of ``IMAGING_DATA`` from its header; refuse a table whose float64 copy would exceed ``max_raw_bytes``."""
    rows = int(data_hdu.header.get("NAXIS2", 0))
    per_row = sum(1 if c.format.format == "A" else max(int(c.format.repeat or 1), 1) for c in data_hdu.columns)
    need = rows * per_row * 8
    if need > max_raw_bytes:
        raise VinciFormatError(
            f"{path}: HDU IMAGING_DATA declares NAXIS2 = {rows} rows of {per_row} values: {need / 2**20:.0f} MiB as "
            f"float64; expected <= max_raw_bytes = {max_raw_bytes / 2**20:.0f} MiB (a VINCI batch of a few hundred "
            "scans is < 30 MiB; pass max_raw_bytes to read a larger file)")
    return rows


def _header_frames_per_scan(data_hdu: fits.BinTableHDU, header: fits.Header, rows: int, path: Path) -> int | None:
    """Frames per scan from ``IMAGING_DATA`` ``MAXSTEP`` / primary ``DET SCAN NREADS``, checked against ``NAXIS2``."""
    found = {}
    for where, hdr, key in (("HDU IMAGING_DATA", data_hdu.header, "MAXSTEP"),
                            ("primary header", header, "HIERARCH ESO DET SCAN NREADS")):
        value = _header_number(hdr, key, path, where)
        if value is None:
            continue
        name = f"{where} keyword {key.removeprefix('HIERARCH ')}"
        if not value.is_integer() or value < 1:
            raise VinciFormatError(f"{path}: {name} = {hdr[key]!r} frames per scan; expected a positive integer "
                                   f"(1 <= frames per scan <= NAXIS2 = {rows} rows)")
        if value > rows:
            raise VinciFormatError(f"{path}: {name} = {int(value)} frames per scan, but HDU IMAGING_DATA holds "
                                   f"NAXIS2 = {rows} rows; expected <= {rows} (a scan cannot hold more frames than "
                                   "the file)")
        found[name] = int(value)
    if len(set(found.values())) > 1:
        raise VinciFormatError(f"{path}: frames per scan disagree: {found}; expected the same value")
    return next(iter(found.values()), None)


def _column(hdu: fits.BinTableHDU, name: str, path: Path, n: int, width: int | None = None,
            dtype: type = np.float64, aliases: tuple[str, ...] = (), optional: bool = False) -> NDArray | None:
    names = [c.upper() for c in hdu.columns.names]
    for candidate in (name, *aliases):
        if candidate in names:
            break
    else:
        if optional:
            return None
        raise VinciFormatError(f"{path}: HDU {hdu.name} has no column {name}"
                               f"{' (or ' + ', '.join(aliases) + ')' if aliases else ''}; "
                               f"columns present: {hdu.columns.names}")
    col = hdu.columns[candidate]
    arr = np.asarray(hdu.data[candidate])
    expected = (n,) if width is None else (n, width)
    if arr.shape != expected:
        per_row = "1 value" if width is None else f"{width} values"
        raise VinciFormatError(f"{path}: HDU {hdu.name} column {candidate} (TFORM {col.format}) has shape "
                               f"{arr.shape}; expected {expected}, i.e. {per_row} per row")
    if dtype is str:
        return np.char.strip(np.char.upper(arr.astype(str)))
    out = np.array(arr, dtype=dtype)
    if out.dtype.kind == "f":
        bad = ~np.isfinite(out.reshape(n, -1)).all(axis=1)
        if bad.any():
            row = int(np.flatnonzero(bad)[0])
            raise VinciFormatError(f"{path}: HDU {hdu.name} column {candidate} has a non-finite value "
                                   f"{out.reshape(n, -1)[row].tolist()} (NaN/inf) at row {row + 1} (frame index "
                                   f"{row}); {int(bad.sum())} bad row(s) in total; expected finite numbers")
    return out


def _length_column(hdu: fits.BinTableHDU, name: str, path: Path, n: int, optional: bool = False) -> NDArray | None:
    """A (n, 2) length column converted to metres through its ``TUNIT`` (m, mm, um/micron, nm)."""
    out = _column(hdu, name, path, n, width=2, optional=optional)
    if out is None:
        return None
    unit = str(hdu.columns[name].unit or "").strip()
    scale = _LENGTH_UNITS.get(unit.lower())
    if scale is None:
        raise VinciFormatError(f"{path}: HDU IMAGING_DATA column {name} has TUNIT {unit!r}; expected a length unit "
                               f"({', '.join(repr(u) for u in _LENGTH_UNITS if u)} or none, meaning m)")
    if scale != 1.0:
        log.warning("%s: column %s in %r: converted to m", path, name, unit)
        out = out * scale
    return out


def _region_map(det: fits.BinTableHDU, path: Path) -> dict[str, int]:
    """``DATA<k>`` column number of each of PA, PB, I1, I2 from ``IMAGING_DETECTOR.REGNAME`` (aliases accepted)."""
    nregion = det.data.shape[0] if det.data is not None else 0
    regnames = _column(det, "REGNAME", path, nregion, dtype=str)
    mapped: dict[str, int] = {}
    for k, raw_name in enumerate(regnames):
        canonical = REGION_ALIASES.get(str(raw_name).replace(" ", "_"))
        if canonical is not None and canonical not in mapped:
            mapped[canonical] = k + 1
    missing = [r for r in REGION_NAMES if r not in mapped]
    if missing:
        need = ("the photometric outputs PA, PB normalise the interferograms (Coude du Foresto et al. 1997, "
                "A&AS 121, 379, §6)" if {"PA", "PB"} & set(missing) else "the two interferometric outputs I1, I2 "
                "form the fringe signal")
        raise VinciFormatError(f"{path}: HDU IMAGING_DETECTOR column REGNAME = {list(regnames)} lacks "
                               f"regions {missing}; expected PA, PB, I1, I2 (or PHOT_A, PHOT_B, "
                               f"INTERF_1, INTERF_2): {need}")
    return mapped


def _check_samples(signals: dict[str, NDArray], mapped: dict[str, int], path: Path) -> None:
    """Refuse a detector sample beyond :data:`MAX_ABS_ADU`, naming the column, the value and the frame."""
    for region in REGION_NAMES:
        bad = np.abs(signals[region]) > MAX_ABS_ADU
        if bad.any():
            row = int(np.flatnonzero(bad)[0])
            raise VinciFormatError(
                f"{path}: HDU IMAGING_DATA column DATA{mapped[region]} (REGNAME {region}) = "
                f"{signals[region][row]:.6g} adu at row {row + 1} (frame index {row}); expected |value| <= "
                f"{MAX_ABS_ADU:g} adu (a fill value or an overflow); {int(bad.sum())} such sample(s) in total")


def _check_time(time: NDArray, mjd_obs: float | None, path: Path) -> None:
    """``TIME`` is MJD [d] within :data:`TIME_WINDOW_D` of ``MJD-OBS`` (or in :data:`MJD_RANGE_D`), increasing."""
    n = time.shape[0]
    counter = n > 1 and bool(np.all(time == np.round(time))) and bool(np.all(np.diff(time) == 1))
    what = (f"TIME = {time[0]:g} .. {time[-1]:g}, consecutive integers: a frame counter, not MJD"
            if counter else None)
    if mjd_obs is not None:
        bad = np.abs(time - mjd_obs) >= TIME_WINDOW_D
        expected = f"MJD [d] within {TIME_WINDOW_D:g} d of MJD-OBS = {mjd_obs:.6f}"
    else:
        bad = (time < MJD_RANGE_D[0]) | (time > MJD_RANGE_D[1])
        expected = f"MJD [d] in {MJD_RANGE_D[0]:g}..{MJD_RANGE_D[1]:g} (1950-2100; the header has no MJD-OBS)"
    if bad.any():
        row = int(np.flatnonzero(bad)[0])
        what = what or f"TIME = {time[row]:.8g} at row {row + 1} (frame index {row}), {int(bad.sum())} such frame(s)"
        raise VinciFormatError(f"{path}: HDU IMAGING_DATA column {what}; expected {expected}")
    step = np.diff(time)
    if (step <= 0).any():
        k = int(np.flatnonzero(step <= 0)[0]) + 1
        raise VinciFormatError(
            f"{path}: HDU IMAGING_DATA column TIME is not strictly increasing: frame index {k} (row {k + 1}) has "
            f"{time[k]:.10f}, frame index {k - 1} {time[k - 1]:.10f}; {int((step <= 0).sum())} non-increasing "
            "step(s) in total; expected frames in time order (shuffled or reversed rows?)")


def _check_exptime(exptime: NDArray, time: NDArray, header: fits.Header, path: Path) -> None:
    """``EXPTIME`` > 0 and <= the frame period; the median ``TIME`` step equals the frame period the DRS will use."""
    bad = exptime <= 0
    if bad.any():
        row = int(np.flatnonzero(bad)[0])
        raise VinciFormatError(f"{path}: HDU IMAGING_DATA column EXPTIME = {exptime[row]:g} s at row {row + 1} "
                               f"(frame index {row}), {int(bad.sum())} such frame(s); expected > 0 s")
    freq = _header_number(header, "HIERARCH ESO DET FRAM FREQ", path, "primary header")
    if freq is not None and freq > 0:
        period, source = 1.0 / freq, f"1 / DET FRAM FREQ = 1 / {freq:g} Hz"
        over = exptime > period * (1 + EXPTIME_TOLERANCE)
        if over.any():
            row = int(np.flatnonzero(over)[0])
            raise VinciFormatError(
                f"{path}: HDU IMAGING_DATA column EXPTIME = {exptime[row]:g} s at row {row + 1} (frame index {row}) "
                f"exceeds the frame period {source} = {period:g} s; expected EXPTIME <= {period:g} s")
    else:
        period, source = float(np.median(exptime)), "the median EXPTIME (no DET FRAM FREQ in the header)"
    step = np.diff(time)
    if step.size:
        dt = float(np.median(step)) * 86400.0
        if abs(dt / period - 1.0) > FRAME_PERIOD_TOLERANCE:
            raise VinciFormatError(
                f"{path}: HDU IMAGING_DATA column TIME steps by {dt:.4g} s (median), but the frame period is "
                f"{source} = {period:.4g} s; expected them within {FRAME_PERIOD_TOLERANCE:.0%} (the DRS puts the "
                "frame rate on the fringe frequencies)")


def _check_opd(opd: NDArray | None, path: Path) -> None:
    """Per-beam ``OPD`` within :data:`MAX_ABS_OPD_M` (a unit mix-up named)."""
    if opd is None:
        return
    big = np.abs(opd).max(axis=1) > MAX_ABS_OPD_M
    if big.any():
        row = int(np.flatnonzero(big)[0])
        value = float(np.abs(opd[row]).max())
        hint = next((f"; a unit mix-up ({what})?" for scale, what in ((1e-3, "mm stored as m"),
                     (1e-6, "µm stored as m"), (1e-9, "nm stored as m")) if value * scale <= MAX_ABS_OPD_M), "")
        raise VinciFormatError(
            f"{path}: HDU IMAGING_DATA column OPD = {opd[row].tolist()} m at row {row + 1} (frame index {row}); "
            f"expected |OPD| <= {MAX_ABS_OPD_M:g} m (VLTI delay-line range){hint}")


def _check_stroke(raw: VinciRaw, path: Path) -> None:
    """The scan stroke measured on ``LOCALOPD`` against the header's scan length (unit mix-ups named)."""
    x = raw.to_scans(raw.baseline_opd_m)
    stroke = float(np.median(x.max(axis=1) - x.min(axis=1)))
    measured = (f"the scan stroke of column LOCALOPD (peak-to-valley of LOCALOPD[:,0]-LOCALOPD[:,1] per scan, "
                f"median of {raw.n_scans} scans) is {stroke:.6g} m")
    h = raw.header
    length = _header_number(h, "HIERARCH ESO DET SCAN LENGTH", path, "primary header")
    speed = _header_number(h, "HIERARCH ESO DET SCAN SPEED", path, "primary header")
    if length is not None and length > 0:
        expected, source = length, f"DET SCAN LENGTH = {length:.6g} m"
    elif speed is not None and speed > 0:
        expected = speed * raw.frames_per_scan / raw.frame_rate_hz
        source = (f"DET SCAN SPEED x frames per scan / frame rate = {speed:.6g} m/s x {raw.frames_per_scan} / "
                  f"{raw.frame_rate_hz:g} Hz = {expected:.6g} m")
    else:
        lo, hi = SCAN_STROKE_RANGE_M
        if not lo <= stroke <= hi:
            fits_in = [f"{unit} ({stroke * scale:.4g} m)" for unit, scale in (("mm", 1e-3), ("µm", 1e-6), ("nm", 1e-9))
                       if lo <= stroke * scale <= hi]
            hint = f"; a unit mix-up: the column in {' or '.join(fits_in)} stored as m?" if fits_in else ""
            raise VinciFormatError(f"{path}: HDU IMAGING_DATA {measured}; expected {lo:g}..{hi:g} m (the header "
                                   f"gives no scan length){hint}")
        return
    ratio = stroke / expected
    if not 1.0 / SCAN_STROKE_FACTOR <= ratio <= SCAN_STROKE_FACTOR:
        raise VinciFormatError(f"{path}: HDU IMAGING_DATA {measured}, but the header's {source}; ratio {ratio:.3g}, "
                               f"expected within a factor {SCAN_STROKE_FACTOR:g}{_unit_hint(ratio)}")


def _optional_columns(data_hdu: fits.BinTableHDU, header: fits.Header, path: Path, n: int
                      ) -> tuple[NDArray, NDArray | None, NDArray | None]:
    """``EXPTIME`` (else 1 / ``DET FRAM FREQ``), ``OPD`` (else NaN) and ``TARTYP`` (None: all target)."""
    exptime = _column(data_hdu, "EXPTIME", path, n, optional=True)
    if exptime is None:
        freq = _header_number(header, "HIERARCH ESO DET FRAM FREQ", path, "primary header")
        if freq is None or freq <= 0:
            raise VinciFormatError(f"{path}: HDU IMAGING_DATA has no column EXPTIME and the primary header no "
                                   "positive DET FRAM FREQ; expected one of them (the frame rate of the DRS)")
        log.warning("%s: no EXPTIME column: EXPTIME = 1 / DET FRAM FREQ = %g s for every frame", path, 1 / freq)
        exptime = np.full(n, 1.0 / freq)
    opd = _length_column(data_hdu, "OPD", path, n, optional=True)
    if opd is None:
        log.warning("%s: no OPD column (per-beam delay-line OPD, unused by the DRS): set to NaN", path)
    tartyp = _column(data_hdu, "TARTYP", path, n, dtype=str, aliases=("TARTYPE",), optional=True)
    if tartyp is None:
        log.warning("%s: HDU IMAGING_DATA has no TARTYP column: all %d frames taken as target frames ('T')", path, n)
    else:
        unknown = sorted(set(np.unique(tartyp)) - set(FRAME_TYPES))
        if unknown:
            raise VinciFormatError(f"{path}: HDU IMAGING_DATA column TARTYP holds {unknown}; expected "
                                   f"{list(FRAME_TYPES)} ({', '.join(FRAME_TYPES.values())})")
    return exptime, opd, tartyp


def _stepping_phase(data_hdu: fits.BinTableHDU, path: Path, n: int, fps: int | None,
                    tartyp: NDArray | None, scans: bool) -> tuple[NDArray, int | None]:
    """``STEPPING_PHASE`` and frames per scan; without the column, phases 1..fps over the target frames in order
    (pndrs ``pndrsReformData`` reshapes by ``DET SCAN NREADS`` the same way). A sky-only file (not ``scans``) needs
    neither: its phases are kept as read (0 without the column) and the frames per scan is None."""
    sp = _column(data_hdu, "STEPPING_PHASE", path, n, dtype=np.int64, optional=True)
    if not scans:
        return (np.zeros(n, dtype=np.int64) if sp is None else sp), None
    if sp is None:
        if fps is None:
            raise VinciFormatError(f"{path}: HDU IMAGING_DATA has no column STEPPING_PHASE and the headers give no "
                                   "frames per scan (IMAGING_DATA MAXSTEP or DET SCAN NREADS); expected one of them")
        target = np.ones(n, dtype=bool) if tartyp is None else tartyp == "T"
        sp = np.zeros(n, dtype=np.int64)
        sp[target] = np.arange(int(target.sum())) % fps + 1
        log.warning("%s: no STEPPING_PHASE column: scans of %d consecutive target frames from the first", path, fps)
    if fps is None:
        fps = int(sp.max())
        if not 1 <= fps <= n:
            raise VinciFormatError(f"{path}: HDU IMAGING_DATA column STEPPING_PHASE peaks at {fps} (no MAXSTEP or "
                                   f"DET SCAN NREADS in the headers); expected 1..NAXIS2 = {n} frames per scan")
    return sp, fps


def _read_file(path: Path, max_raw_bytes: int, *, scans: bool) -> SimpleNamespace:
    """Open, check before allocation, read and check the columns of one raw file (``scans``: it must hold scans)."""
    with _open_hdul(path) as hdul:
        header = hdul[0].header.copy()
        _check_truncation(hdul, path)
        vinci = str(header.get("INSTRUME", "VINCI")).strip().upper() == "VINCI"
        tables = any(isinstance(h, fits.BinTableHDU) for h in hdul)
        if "IMAGING_DATA" not in hdul and not (vinci and tables):
            raise VinciFormatError(
                f"{path}: not a VINCI raw file: INSTRUME = {header.get('INSTRUME')!r}, HDUs "
                f"{[h.name for h in hdul]} ({', '.join(type(h).__name__ for h in hdul)}); expected INSTRUME = "
                "'VINCI' and the binary tables IMAGING_DETECTOR and IMAGING_DATA (HDU IMAGING_DATA is missing)")
        if not vinci:
            log.warning("%s: INSTRUME = %r, not 'VINCI': read as the VINCI layout", path, header["INSTRUME"])
        det = _hdu(hdul, "IMAGING_DETECTOR", path)
        data_hdu = _hdu(hdul, "IMAGING_DATA", path)
        n = _check_memory(data_hdu, path, max_raw_bytes)
        if n == 0:
            raise VinciFormatError(f"{path}: HDU IMAGING_DATA has no rows (NAXIS2 = 0); expected frames")
        fps = _header_frames_per_scan(data_hdu, header, n, path) if scans else None
        mjd_obs = _header_number(data_hdu.header, "MJD-OBS", path, "HDU IMAGING_DATA")
        if mjd_obs is None:
            mjd_obs = _header_number(header, "MJD-OBS", path, "primary header")
        mapped = _region_map(det, path)
        try:
            data_hdu.data  # noqa: B018 - the whole table, once
            datasum_ok = "DATASUM" not in data_hdu.header or data_hdu.verify_datasum() != 0
        except (ValueError, OSError, TypeError) as exc:
            raise VinciFormatError(f"{path}: truncated or corrupt FITS: HDU IMAGING_DATA cannot be read "
                                   f"({exc})") from exc
        if not datasum_ok:  # ESO archive files carry DATASUM/CHECKSUM (FITS checksum convention, Seaman et al.)
            raise VinciFormatError(f"{path}: truncated or corrupt FITS: HDU IMAGING_DATA data do not match its "
                                   f"DATASUM = {data_hdu.header['DATASUM']!r}; expected the checksum of an intact file")
        signals = {r: _column(data_hdu, f"DATA{mapped[r]}", path, n) for r in REGION_NAMES}
        _check_samples(signals, mapped, path)
        time = _column(data_hdu, "TIME", path, n)
        _check_time(time, mjd_obs, path)
        exptime, opd, tartyp = _optional_columns(data_hdu, header, path, n)
        _check_exptime(exptime, time, header, path)
        localopd = _length_column(data_hdu, "LOCALOPD", path, n)
        _check_opd(opd, path)
        sp, fps = _stepping_phase(data_hdu, path, n, fps, tartyp, scans)
    return SimpleNamespace(header=header, mapped=mapped, n=n, fps=fps, mjd_obs=mjd_obs, signals=signals,
                           time=time, exptime=exptime, opd=np.full((n, 2), np.nan) if opd is None else opd,
                           localopd=localopd, sp=sp, tartyp=tartyp)


def _add_sky(raw: VinciRaw, sky_files: Sequence[str | os.PathLike], max_raw_bytes: int) -> VinciRaw:
    """``raw`` with the sky frames of ``sky_files`` appended after its own frames (``TARTYP = 'S'``)."""
    parts = {k: [v] for k, v in (("time", raw.time_mjd), ("exptime", raw.exptime_s), ("opd", raw.opd_m),
                                 ("localopd", raw.localopd_m), ("sp", raw.stepping_phase))}
    signals = {k: [v] for k, v in raw.signals.items()}
    tartyp = [np.full(raw.time_mjd.shape[0], "T") if raw.tartyp is None else np.asarray(raw.tartyp)]
    mjd0 = float(raw.time_mjd[raw.scan_frame_index[0, 0]])
    exp0 = float(np.median(raw.exptime_s[raw.scan_frame_index]))
    names = []
    for sky_path in map(Path, sky_files):
        try:
            t = _read_file(sky_path, max_raw_bytes, scans=False)
            keep = np.ones(t.n, dtype=bool) if t.tartyp is None or not (t.tartyp == "S").any() else t.tartyp == "S"
            far = float(np.abs(t.time[keep] - mjd0).max())
            if far >= TIME_WINDOW_D:
                raise VinciFormatError(f"{sky_path}: sky frames up to {far:.3f} d from the target file {raw.source} "
                                       f"(MJD {mjd0:.6f}); expected the same night (within {TIME_WINDOW_D:g} d)")
            exp = float(np.median(t.exptime[keep]))
            if abs(exp / exp0 - 1.0) > EXPTIME_TOLERANCE:
                raise VinciFormatError(f"{sky_path}: sky EXPTIME = {exp:g} s (median), the target file {raw.source} "
                                       f"{exp0:g} s; expected the same exposure (the background scales with it)")
        except VinciFormatError as exc:
            raise type(exc)(f"{exc}{_cure(sky_path)}") from exc.__cause__
        log.info("%s: %d sky frames from %s", raw.source, int(keep.sum()), sky_path)
        for key in parts:
            parts[key].append(getattr(t, key)[keep])
        for k in signals:
            signals[k].append(t.signals[k][keep])
        tartyp.append(np.full(int(keep.sum()), "S"))
        names.append(str(sky_path))
    cat = {k: np.concatenate(v) for k, v in parts.items()}
    return VinciRaw(signals={k: np.concatenate(v) for k, v in signals.items()}, time_mjd=cat["time"],
                    exptime_s=cat["exptime"], opd_m=cat["opd"], localopd_m=cat["localopd"], stepping_phase=cat["sp"],
                    header=raw.header, frames_per_scan=raw.frames_per_scan,
                    scan_frame_index=raw.scan_frame_index, source=raw.source, tartyp=np.concatenate(tartyp),
                    sky_sources=(*raw.sky_sources, *names))


def read_vinci_raw(path: str | os.PathLike, *, check_photometry: bool = True,
                   sky: Sequence[str | os.PathLike] | None = None, max_raw_bytes: int = MAX_RAW_BYTES) -> VinciRaw:
    """Read and validate a VINCI raw file (and optional separate sky files).

    The detector regions are mapped to PA, PB, I1, I2 through ``IMAGING_DETECTOR.REGNAME`` (aliases
    PHOT_A, PHOT_B, INTERF_1, INTERF_2 accepted); ``TARTYP`` or ``TARTYPE`` is accepted.

    Tolerated absences (a logged warning names the file): no ``TARTYP`` column (every frame a target frame); no
    ``STEPPING_PHASE`` (scans of ``MAXSTEP`` / ``DET SCAN NREADS`` consecutive target frames from the first, as
    pndrs ``pndrsReformData``); no ``EXPTIME`` (1 / ``DET FRAM FREQ``); no ``OPD`` (NaN: the DRS does not use it);
    ``OPD`` / ``LOCALOPD`` in mm, um or nm by their ``TUNIT`` (converted to m). Refused, naming the column: no
    ``TIME`` (the OIFITS MJD), no ``LOCALOPD`` (scan speed and fringe position), no ``DATA`` column of a region.

    Contracts, checked in this order, before the data is read where the header suffices (the limits are module
    constants, each documented with its reason):

    * the file is not truncated (every HDU's declared data size fits in the file) and is a VINCI layout;
    * rows x values per row x 8 bytes <= ``max_raw_bytes`` (:data:`MAX_RAW_BYTES`);
    * frames per scan (``IMAGING_DATA`` ``MAXSTEP``, primary ``DET SCAN NREADS``: equal when both are given) is an
      integer in 1..``NAXIS2``;
    * ``DATA`` finite and |value| <= :data:`MAX_ABS_ADU`;
    * ``TIME`` in MJD within :data:`TIME_WINDOW_D` of ``MJD-OBS`` (a frame counter is named as such) and strictly
      increasing (the first offending frame named);
    * ``EXPTIME`` > 0 and <= 1 / ``DET FRAM FREQ``; median ``TIME`` step = the frame period within
      :data:`FRAME_PERIOD_TOLERANCE`;
    * |``OPD``| <= :data:`MAX_ABS_OPD_M`; the ``LOCALOPD`` scan stroke within :data:`SCAN_STROKE_FACTOR` of the header's
      ``DET SCAN LENGTH`` (else speed x frames / rate, else within :data:`SCAN_STROKE_RANGE_M`); a factor 1e3, 1e6
      or 1e9 is named as a unit mix-up.

    Every message names the file, the keyword or column (and the frame), the value and what was expected, and
    ends with the cure: for ``results/cases/<case>/vinci.fits`` the producer rule ``vinci_fits`` and
    ``snakemake --forcerun vinci_fits``; for any other (a user's) file, fixing the file.

    Parameters
    ----------
    path : path-like
        VINCI raw FITS file.
    check_photometry : bool
        If True (default), a photometric channel (PA or PB) whose median over the target frames is <= 0 is an
        error; set False to read dark or shutter-closed sequences.
    sky : sequence of path-like, optional
        Raw files of the same night holding the sky / background frames taken apart from the target file (the DRS
        step 0: their mean level per channel is subtracted, and with ``bias_method='background'`` their power
        spectrum is the noise bias). From each, the frames with ``TARTYP = 'S'`` are taken, or all of its frames
        when it has no ``TARTYP`` column or no 'S' frame; they must pass the same checks (except the scan ones),
        lie within :data:`TIME_WINDOW_D` of the target file and share its exposure time. They are appended after
        the file's own frames, in the order given, as ``TARTYP = 'S'`` frames (:attr:`VinciRaw.sky_sources` lists
        the files); the scans are the target file's.
    max_raw_bytes : int
        Cap [bytes] on the float64 copy of one file's ``IMAGING_DATA``, checked from its header before reading.

    Returns
    -------
    VinciRaw

    Raises
    ------
    VinciFileNotFoundError
        The file does not exist.
    VinciFormatError
        Any contract above, a missing HDU or required column, a column of the wrong shape, NaN/inf in a numeric
        column, non-positive photometry.
    """
    path = Path(path)
    try:
        t = _read_file(path, max_raw_bytes, scans=True)
        on = np.ones(t.n, dtype=bool) if t.tartyp is None else t.tartyp == "T"
        if check_photometry:
            for r in ("PA", "PB"):
                med = float(np.median(t.signals[r][on])) if on.any() else 0.0
                if med <= 0:
                    raise VinciFormatError(f"{path}: HDU IMAGING_DATA column DATA{t.mapped[r]} (REGNAME {r}) has "
                                           f"median {med:g} adu; expected positive photometry")
        raw = VinciRaw(signals=t.signals, time_mjd=t.time, exptime_s=t.exptime, opd_m=t.opd, localopd_m=t.localopd,
                       stepping_phase=t.sp, header=t.header, frames_per_scan=t.fps, source=str(path),
                       tartyp=None if t.tartyp is None or np.all(t.tartyp == "T") else t.tartyp)
        _check_stroke(raw, path)
    except VinciFormatError as exc:
        raise type(exc)(f"{exc}{_cure(path)}") from exc.__cause__
    nscans_hdr = raw.header.get("HIERARCH ESO DET NSCANS")
    if nscans_hdr is not None and str(nscans_hdr) != str(raw.n_scans):
        log.warning("%s: header DET NSCANS = %s but %d complete scans found", path, nscans_hdr, raw.n_scans)
    return _add_sky(raw, sky, max_raw_bytes) if sky else raw
