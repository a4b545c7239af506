"""One writer for every netCDF artefact of the pipeline.

Every artefact carries, on each data variable, ``units`` and ``long_name``; globally ``Conventions``,
``title``, ``source`` (package and version), ``imod_version`` and ``provenance_config`` (the JSON of
the config slice that produced it). Writing is atomic: the file is written next to its destination
under a temporary name and renamed only when complete, so a failed job never leaves a partial file.

Dimension vocabulary (use these names, nothing else, for shared concepts):
``time`` [s], ``frame`` (VINCI frame index), ``scan``, ``arm`` (interferometer arm, 0-based),
``baseline``, ``axis`` (tip/tilt axis: "x", "y"), ``frequency`` [Hz], ``wavelength`` [m],
``polarization`` ("s", "p"), ``component`` (field component "v", "w"), ``v`` and ``w`` [m]
(exit-pupil coordinates), ``state``, ``input``, ``output``, ``mode``.

Time: a variable that is an epoch (the ``time`` coordinates, a sensor sample's start time, an MJD) carries the CF
attributes of :func:`time_attrs`: ``units = "seconds since <ISO start>"`` (the batch start
``observation.date_obs``; ``days since 1858-11-17T00:00:00`` for an MJD), ``calendar``, ``standard_name = "time"``
and, on a coordinate, ``axis = "T"``; the values stay float64 seconds (days), so CF tools read a date and the
numbers do not change. A duration (a lag, an exposure time, a time from the first frame of a file) has
``units = "s"``. :func:`read_dataset` does not decode the epochs (``decode_times=False``): readers get float
seconds, as written.
"""

from __future__ import annotations

import json
import os
import re
from pathlib import Path
from typing import Any

import numpy as np
import xarray as xr

from imod import __version__
from imod.io.atomic import atomic_path
from imod.io.errors import ArtefactError, file_kind
from imod.io.producers import cure

DIMENSIONS = (
    "time", "frame", "scan", "arm", "baseline", "axis", "frequency", "wavelength", "polarization",
    "component", "v", "w", "state", "input", "output", "mode", "node", "tilt_x", "tilt_y", "sample",
    "frequency_fine", "axis3", "beam", "output2", "case", "condition", "beam_state", "perturbation",
    "dof", "state2", "hankel", "load_case", "noll", "preroll", "axis2",
    "vibration_mirror",  # mirrors carrying vibration lines (imod.structure.vibration)
    "strip_row", "strip_column",  # phase-screen strip crossed by the pupil (imod.atmosphere.phasescreen.ScreenResidual)
)


def _jsonable(obj: Any) -> Any:
    if isinstance(obj, dict):
        return {str(k): _jsonable(v) for k, v in obj.items()}
    if isinstance(obj, list | tuple):
        return [_jsonable(v) for v in obj]
    if isinstance(obj, np.generic):
        return obj.item()
    if isinstance(obj, np.ndarray):
        return obj.tolist()
    return obj


def config_json(config_slice: Any) -> str:
    """Canonical JSON (sorted keys) of a config slice, for provenance and digests.

    Parameters
    ----------
    config_slice : object
        JSON-able data (dicts, lists, tuples, scalars; NumPy scalars and arrays are converted to Python ones).

    Returns
    -------
    str
        Compact JSON with sorted keys.
    """
    return json.dumps(_jsonable(config_slice), sort_keys=True, separators=(",", ":"))


def check_metadata(ds: xr.Dataset) -> None:
    """Raise ``ValueError`` if a variable lacks ``units``/``long_name`` or a dim is off-vocabulary.

    Parameters
    ----------
    ds : xarray.Dataset
        The dataset to check: every numeric data variable and coordinate, and every dimension name.

    Raises
    ------
    ValueError
        If a numeric variable lacks ``units`` or ``long_name``, or a dimension is not in :data:`DIMENSIONS`.
    """
    missing = [
        name for name, var in {**ds.data_vars, **ds.coords}.items()
        if var.dtype.kind in "fiuc" and not {"units", "long_name"} <= set(var.attrs)
    ]
    if missing:
        raise ValueError(f"netCDF variables missing 'units' or 'long_name': {sorted(map(str, missing))}")
    unknown = [d for d in ds.dims if d not in DIMENSIONS]
    if unknown:
        raise ValueError(f"dimension names {unknown} are not in the vocabulary imod.io.netcdf.DIMENSIONS")


def write_dataset(ds: xr.Dataset, path: str | os.PathLike, *, title: str, config_slice: Any = None) -> None:
    """Write ``ds`` atomically as netCDF4 with metadata checks and provenance.

    Parameters
    ----------
    ds : xarray.Dataset
        Data to write. Every numeric variable and coordinate needs ``units`` and ``long_name``.
        Complex variables are not allowed (store ``*_real``/``*_imag`` pairs).
    path : path-like
        Destination file; its directory is created if needed.
    title : str
        Human-readable title stored as the global ``title`` attribute.
    config_slice : object, optional
        The configuration that produced the artefact; stored as canonical JSON.
    """
    check_metadata(ds)
    if any(v.dtype.kind == "c" for v in ds.data_vars.values()):
        raise ValueError("complex variables must be stored as *_real/*_imag pairs")
    out = ds.copy()
    out.attrs.update(
        Conventions="CF-1.11",
        title=title,
        source=f"imod {__version__}",
        imod_version=__version__,
        provenance_config=config_json(config_slice if config_slice is not None else {}),
    )
    encoding = {name: {"zlib": True, "complevel": 1} for name in out.data_vars}
    with atomic_path(path) as tmp:
        out.to_netcdf(tmp, engine="netcdf4", encoding=encoding)


_HDF5_SIGNATURE = b"\x89HDF\r\n\x1a\n"


def _hdf5_eof(head: bytes) -> int | None:
    """End-of-file address recorded in an HDF5 superblock at offset 0 (None when not parseable)."""
    if not head.startswith(_HDF5_SIGNATURE) or len(head) < 64:
        return None
    version = head[8]
    if version in (0, 1):
        size_offsets = head[13]
        start = 24 + (4 if version == 1 else 0) + 2 * size_offsets
    elif version in (2, 3):
        size_offsets = head[9]
        start = 12 + 2 * size_offsets
    else:
        return None
    if size_offsets not in (2, 4, 8) or len(head) < start + size_offsets:
        return None
    return int.from_bytes(head[start:start + size_offsets], "little")


def _diagnose(path: Path) -> str:
    """What is wrong with a netCDF file that the library cannot open (size, signature, truncation)."""
    size = path.stat().st_size
    if size == 0:
        return "empty file (0 bytes): truncated netCDF/HDF5 artefact"
    with open(path, "rb") as fh:
        head = fh.read(64)
    if head.startswith(_HDF5_SIGNATURE):
        eof = _hdf5_eof(head)
        if eof is not None and eof > size:
            return f"truncated netCDF/HDF5 file: {size} bytes on disk, its superblock says {eof} bytes"
        return f"corrupt netCDF/HDF5 file ({size} bytes)"
    if head.startswith((b"CDF\x01", b"CDF\x02", b"CDF\x05")):
        return f"corrupt or truncated classic netCDF file ({size} bytes)"
    kind = file_kind(path)
    seen = f"{kind}, " if kind else ""
    return (f"not a netCDF file ({seen}{size} bytes starting {head[:16]!r}); expected the netCDF-4/HDF5 signature "
            f"{_HDF5_SIGNATURE!r}")


def read_dataset(path: str | os.PathLike, *, variables: Any = None) -> xr.Dataset:
    """Read a netCDF artefact fully into memory (the file is closed on return), checking it is sound.

    Parameters
    ----------
    path : str or path-like
        The netCDF file.
    variables : sequence of str or dict, optional
        Variables the caller needs (see :func:`require_variables`); checked after reading.

    Returns
    -------
    xarray.Dataset
        The loaded dataset (attributes included); time variables as written (float seconds, not decoded).

    Raises
    ------
    FileNotFoundError
        If ``path`` is not a file (the message names the rule that makes it, for an artefact).
    imod.io.errors.ArtefactError
        If the file is empty, truncated, corrupt or not netCDF, or lacks one of ``variables``: the message names
        the file, what is wrong, the producing rule and the cure (``snakemake --forcerun <rule>``).
    """
    path = Path(path)
    if not path.is_file():
        what = "is a directory, not a netCDF file" if path.is_dir() else "not found"
        raise FileNotFoundError(f"netCDF artefact {path} {what}. {cure(path)[1]}")
    try:
        # epochs stay float seconds (CF "seconds since ..." units are not decoded to datetime64)
        with xr.open_dataset(path, engine="netcdf4", decode_times=False, decode_timedelta=False) as ds:
            out = ds.load()
    except (OSError, ValueError, KeyError, RuntimeError, IndexError, TypeError) as exc:
        raise ArtefactError(path, f"{_diagnose(path)} ({type(exc).__name__}: {exc})") from exc
    if variables is not None:
        require_variables(out, variables, path)
    return out


def require_variables(ds: xr.Dataset, names: Any, path: str | os.PathLike | None = None) -> None:
    """Raise one :class:`~imod.io.errors.ArtefactError` listing what of ``names`` ``ds`` (read from ``path``) lacks.

    Parameters
    ----------
    ds : xarray.Dataset
        The dataset read back.
    names : sequence of str or dict
        The variables (data variables or coordinates) needed; a dict maps a name to the dimensions it must have
        (a tuple of names, in order) or to None for any.
    path : str or path-like, optional
        The file ``ds`` was read from (named in the message, with its producing rule and the cure); by default the
        ``source`` that :func:`read_dataset` leaves in ``ds.encoding`` (none for a dataset built in memory).

    Raises
    ------
    imod.io.errors.ArtefactError
        If a variable is missing or has other dimensions than required.
    """
    wanted = dict(names) if isinstance(names, dict) else dict.fromkeys([names] if isinstance(names, str) else names)
    have = set(map(str, ds.variables))
    problems = []
    missing = [n for n in wanted if n not in have]
    if missing:
        problems.append(f"variable(s) {missing} missing (it has {sorted(have)})")
    for n, dims in wanted.items():
        if dims is not None and n in have and tuple(ds[n].dims) != tuple(dims):
            problems.append(f"variable {n!r} has dims {tuple(ds[n].dims)}, expected {tuple(dims)}")
    if problems:
        raise ArtefactError(path if path is not None else ds.encoding.get("source"), "; ".join(problems))


def provenance(ds: xr.Dataset) -> dict:
    """Return the config slice stored in an artefact's provenance attribute.

    Parameters
    ----------
    ds : xarray.Dataset
        An artefact as read by :func:`read_dataset`.

    Returns
    -------
    dict
        The parsed ``provenance_config`` attribute (``{}`` when it is absent).
    """
    return json.loads(ds.attrs.get("provenance_config", "{}"))


def var(data: Any, dims: tuple[str, ...] | str, units: str, long_name: str, **attrs: Any) -> xr.Variable:
    """Build an ``xarray.Variable`` with the mandatory metadata (shortcut for artefact builders).

    Parameters
    ----------
    data : array_like
        The values; converted with ``numpy.asarray``, shape one length per entry of ``dims``.
    dims : tuple of str or str
        Dimension names (a single name for 1-D data); :func:`write_dataset` accepts only those in :data:`DIMENSIONS`.
    units : str
        The ``units`` attribute (e.g. ``"m"``, ``"Hz"``, ``"1"``).
    long_name : str
        The ``long_name`` attribute.
    **attrs
        Further attributes of the variable.

    Returns
    -------
    xarray.Variable
        The variable with ``units``, ``long_name`` and ``attrs`` set.
    """
    if isinstance(dims, str):
        dims = (dims,)
    return xr.Variable(dims, np.asarray(data), attrs={"units": units, "long_name": long_name, **attrs})


#: calendar of the epochs (CF "standard": Gregorian after 1582-10-15, the same as "proleptic_gregorian" there)
TIME_CALENDAR = "standard"
#: epoch of the modified Julian date (MJD 0), for ``days since`` units of MJD variables
MJD_EPOCH = "1858-11-17T00:00:00"
_ISO_START = re.compile(r"^\d{4}-\d\d-\d\dT\d\d:\d\d:\d\d(\.\d+)?$")
_SINCE = re.compile(r"^\s*(\w+)\s+since\s+(\S+)\s*$")


def time_attrs(start: str, *, unit: str = "seconds", coordinate: bool = True) -> dict:
    """CF attributes of an epoch variable: ``units = "<unit> since <start>"``, ``calendar``, ``standard_name``.

    Parameters
    ----------
    start : str
        The epoch of value 0, ISO 8601 UTC ``YYYY-MM-DDThh:mm:ss[.fff]`` (e.g. ``observation.date_obs``).
    unit : str
        ``"seconds"`` (default) or ``"days"`` (an MJD: ``start`` = :data:`MJD_EPOCH`).
    coordinate : bool
        Add ``axis = "T"`` (a coordinate variable).

    Returns
    -------
    dict
        The attributes (``units``, ``calendar``, ``standard_name`` and, for a coordinate, ``axis``).

    Raises
    ------
    ValueError
        If ``start`` is not an ISO 8601 date and time or ``unit`` is not seconds or days.
    """
    start = str(start)
    if not _ISO_START.match(start):
        raise ValueError(f"time start {start!r}: expected ISO 8601 'YYYY-MM-DDThh:mm:ss[.fff]' (UTC)")
    if unit not in ("seconds", "days"):
        raise ValueError(f"time unit {unit!r}: expected 'seconds' or 'days'")
    out = {"units": f"{unit} since {start}", "calendar": TIME_CALENDAR, "standard_name": "time"}
    if coordinate:
        out["axis"] = "T"
    return out


def time_var(data: Any, dims: tuple[str, ...] | str, start: str, long_name: str, *, unit: str = "seconds",
             coordinate: bool = True, **attrs: Any) -> xr.Variable:
    """An epoch variable (values in ``unit`` since ``start``, unchanged) with the CF attributes of :func:`time_attrs`.

    Parameters
    ----------
    data : array_like
        The values [``unit`` since ``start``]; kept as given (float64 seconds in the pipeline).
    dims : tuple of str or str
        Dimension names.
    start : str
        ISO 8601 UTC epoch of value 0.
    long_name : str
        The ``long_name`` attribute.
    unit : str
        ``"seconds"`` or ``"days"``.
    coordinate : bool
        Add ``axis = "T"``.
    **attrs
        Further attributes.

    Returns
    -------
    xarray.Variable
    """
    return var(data, dims, long_name=long_name, **{**time_attrs(start, unit=unit, coordinate=coordinate), **attrs})


def time_origin(variable: Any) -> str | None:
    """The epoch of a CF ``seconds since <start>`` variable (None for other units, e.g. ``"s"``).

    Parameters
    ----------
    variable : xarray.Variable or xarray.DataArray
        A time variable as written by :func:`time_var` and read by :func:`read_dataset` (not decoded).

    Returns
    -------
    str or None
        ``<start>`` of its ``units``.
    """
    m = _SINCE.match(str(variable.attrs.get("units", "")))
    return m.group(2) if m and m.group(1) == "seconds" else None


def with_time_origin(ds: xr.Dataset, start: str | None, names: Any = ("time",)) -> xr.Dataset:
    """``ds`` with the CF epoch attributes (:func:`time_attrs`, seconds since ``start``) on the variables ``names``.

    Parameters
    ----------
    ds : xarray.Dataset
        A dataset whose variables ``names`` (those present) hold seconds since ``start``.
    start : str or None
        ISO 8601 UTC epoch; None leaves ``ds`` as it is (no known start).
    names : sequence of str
        The epoch variables; a coordinate among them also gets ``axis = "T"``.

    Returns
    -------
    xarray.Dataset
        ``ds`` itself, its variables' attributes updated in place (the values are not touched).
    """
    if start is None:
        return ds
    for name in names:
        if name in ds.variables:
            ds.variables[name].attrs.update(time_attrs(start, coordinate=name in ds.coords))
    return ds
