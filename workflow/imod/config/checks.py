"""Semantic checks at planning beyond what the JSON Schema expresses: cross-key relations and FITS-safe strings.

Called by :func:`imod.config.cases.semantic_checks` for the base config and every case, so that a config that
would crash a job or write a silently wrong artefact is refused before any job runs. Each message names the
config key (dotted path, ``cases.<name>.`` prefixed for a case), the value and what was expected.

What is checked here, and why:

* ``vinci.beam1_arm`` != ``vinci.beam2_arm`` (a baseline needs two arms) and ``vinci.modulation_arm`` is one of
  them (the LOCALOPD scan must modulate the pair's OPD; :class:`imod.vinci.instrument.Instrument` refused it at
  run time only).
* ``observation.date_obs``: a real calendar date and time (the schema's pattern accepts ``2001-13-45``), UTC,
  in [``DATE_MIN``, ``DATE_MAX``). 1973-01-02 is the first epoch of the IERS Earth-orientation table bundled
  with astropy (``iers.conf.auto_download = False`` in :mod:`imod.geometry`): before it polar motion and
  UT1 - UTC are unknown and UTC (before 1972) was not counted in SI seconds. 2100-01-01 bounds the use of the
  leap-second table and ERFA's precession models (ERFA flags "dubious year" after the table's end; within
  2100 the geometric delay stays correct to the ~1 s UT1 - UTC prediction error, ~1e-4 of the delay rate).
  Second 60 is accepted only for an actual leap second.
* FITS-safe strings (:mod:`imod.vinci.fits` writes with ``output_verify="exception"`` and card-truncation
  warnings as errors): ``source.name`` goes to ``OBJECT`` and ``HIERARCH ESO OBS TARG NAME = '<name>' / target
  name``; that card holds a value of at most ``OBJECT_MAX_CHARS`` = 35 characters (80-character card, a quote
  written twice counts twice; 36 to 49 characters fail only when the FITS file is written, after the whole
  simulation). Printable ASCII, no leading or trailing blank (FITS drops trailing blanks). The beam arms'
  ``<telescope>_<station>`` is the ``TEL_NAME`` column, ``16A`` in ARRAY_GEOMETRY and OI_ARRAY (astropy cuts
  longer strings silently): at most ``TABLE_NAME_MAX_CHARS`` = 16 characters.
* Filter bands: ``drs.band_min_m`` < ``drs.band_max_m``, ``drs.wavelength_m`` inside the DRS band; the FSU and
  tip/tilt bandwidths below twice their wavelengths (else the short band edge is <= 0 m).
* Fringe sampling: the sawtooth OPD step per frame (``vinci.scan_opd_peak_to_valley_m`` /
  ``vinci.frames_per_scan``) below half the shortest wavelength ``vinci.band_min_m`` (else the fringes alias and
  the DRS measures a wrong fringe peak).

Seeds are bounded by the schema (``maximum: 4294967295``, unsigned 32 bit): ``numpy.random.default_rng`` takes
any non-negative integer, but seeds are stored as netCDF attributes (64-bit integers at most: ``2**80``
crashed the writer after the simulation), and the code adds offsets (``+ 1000 a``, ``+ 7919 (a + 1)``, campaign
replicates ``+ r``) that stay far below 2**63.
"""

from __future__ import annotations

import datetime as _dt
import re
from functools import lru_cache

__all__ = ["DATE_MAX", "DATE_MIN", "OBJECT_MAX_CHARS", "TABLE_NAME_MAX_CHARS", "config_problems", "date_problem",
           "fits_string_problem"]

#: first accepted ``observation.date_obs`` (UTC): first epoch of astropy's bundled IERS table
DATE_MIN = _dt.datetime(1973, 1, 2)
#: first refused ``observation.date_obs`` (UTC)
DATE_MAX = _dt.datetime(2100, 1, 1)
#: longest ``source.name`` [characters] that the ``HIERARCH ESO OBS TARG NAME`` card of the raw file holds
OBJECT_MAX_CHARS = 35
#: longest ``<telescope>_<station>`` [characters]: the ``TEL_NAME`` column is ``16A``
TABLE_NAME_MAX_CHARS = 16
_DATE_RE = re.compile(r"^(\d{4})-(\d{2})-(\d{2})T(\d{2}):(\d{2}):(\d{2})(\.\d+)?$")


def fits_string_problem(value: str, max_chars: int) -> str | None:
    """Why ``value`` cannot be a FITS header string of at most ``max_chars`` characters (None: it can).

    Parameters
    ----------
    value : str
        The string.
    max_chars : int
        Longest value the card holds [characters]; a single quote is written twice and counts twice.

    Returns
    -------
    str or None
        The expectation that fails, or None.
    """
    if not isinstance(value, str) or not value:
        return "expected a non-empty string"
    bad = sorted({c for c in value if not " " <= c <= "~"})
    if bad:
        return (f"expected printable ASCII characters only (space to '~'), got {bad}: FITS header values "
                "cannot hold them")
    if value != value.strip():
        return "expected no leading or trailing blanks (FITS drops trailing blanks)"
    n = len(value) + value.count("'")
    if n > max_chars:
        return (f"expected at most {max_chars} characters (a quote counts twice), got {n}: the FITS card of "
                "80 characters holds no more")
    return None


@lru_cache(maxsize=256)
def date_problem(date_obs: str) -> str | None:
    """Why ``date_obs`` is not a usable UTC start of the batch (None: it is).

    Parameters
    ----------
    date_obs : str
        ISO 8601 ``YYYY-MM-DDThh:mm:ss[.fff]`` (UTC).

    Returns
    -------
    str or None
        The expectation that fails, or None.
    """
    m = _DATE_RE.match(str(date_obs))
    if not m:
        return "expected ISO 8601 'YYYY-MM-DDThh:mm:ss[.fff]' (UTC)"
    year, month, day, hour, minute, second = (int(g) for g in m.groups()[:6])
    leap = second == 60
    try:
        t = _dt.datetime(year, month, day, hour, minute, 59 if leap else second)
    except ValueError as exc:
        return f"not a calendar date and time ({exc})"
    if leap:
        import erfa

        d = _dt.date(year, month, day)
        nxt = d + _dt.timedelta(days=1)
        is_leap = (hour, minute) == (23, 59) and erfa.dat(nxt.year, nxt.month, nxt.day, 0.0) != erfa.dat(
            year, month, day, 0.0)
        if not is_leap:
            return "second 60 exists only in a leap second (23:59:60 before a leap-second step)"
    if not DATE_MIN <= t < DATE_MAX:
        return (f"expected a UTC date from {DATE_MIN:%Y-%m-%d} (first epoch of the bundled IERS Earth-orientation "
                f"table) to before {DATE_MAX:%Y-%m-%d} (leap-second and precession models)")
    return None


def _beams(cfg: dict, prefix: str) -> list[str]:
    v, arms = cfg["vinci"], cfg["array"]["arms"]
    if len(arms) < 2:
        return []
    out = []
    b1, b2 = v["beam1_arm"], v["beam2_arm"]
    if b1 == b2:
        out.append(f"config keys '{prefix}vinci.beam1_arm' = {b1} and '{prefix}vinci.beam2_arm' = {b2}: expected two "
                   "different arms (a VINCI baseline needs two beams)")
    elif v["modulation_arm"] not in (b1, b2) and v["modulation_arm"] < len(arms):
        out.append(f"config key '{prefix}vinci.modulation_arm' = {v['modulation_arm']}: expected one of the beam arms "
                   f"vinci.beam1_arm = {b1}, vinci.beam2_arm = {b2} (the LOCALOPD scan modulates the pair's OPD)")
    for key, b in (("beam1_arm", b1), ("beam2_arm", b2)):
        if b < len(arms):
            arm = arms[b]
            name = f"{arm['telescope']}_{arm['station']}"
            why = fits_string_problem(name, TABLE_NAME_MAX_CHARS)
            if why:
                out.append(f"config keys '{prefix}array.arms[{b}].telescope' = {arm['telescope']!r} and "
                           f"'{prefix}array.arms[{b}].station' = {arm['station']!r} (arm of vinci.{key}): their "
                           f"FITS TEL_NAME {name!r}: {why} (16A column)")
    return out


def _bands(cfg: dict, prefix: str) -> list[str]:
    out = []
    d = cfg["drs"]
    if d["band_min_m"] >= d["band_max_m"]:
        out.append(f"config key '{prefix}drs.band_min_m' = {d['band_min_m']}: expected below drs.band_max_m = "
                   f"{d['band_max_m']}")
    elif not d["band_min_m"] <= d["wavelength_m"] <= d["band_max_m"]:
        out.append(f"config key '{prefix}drs.wavelength_m' = {d['wavelength_m']}: expected inside the DRS band "
                   f"[drs.band_min_m, drs.band_max_m] = [{d['band_min_m']}, {d['band_max_m']}] m")
    for sec in ("fringe_sensor", "tiptilt"):
        s = cfg["control"].get(sec) or {}
        if "bandwidth_m" in s and "wavelength_m" in s and s["bandwidth_m"] >= 2 * s["wavelength_m"]:
            out.append(f"config key '{prefix}control.{sec}.bandwidth_m' = {s['bandwidth_m']}: expected below twice "
                       f"control.{sec}.wavelength_m = {s['wavelength_m']} (else the short band edge is <= 0 m)")
    v = cfg["vinci"]
    step = v["scan_opd_peak_to_valley_m"] / v["frames_per_scan"]
    if step >= 0.5 * v["band_min_m"]:
        out.append(f"config keys '{prefix}vinci.scan_opd_peak_to_valley_m' = {v['scan_opd_peak_to_valley_m']} and "
                   f"'{prefix}vinci.frames_per_scan' = {v['frames_per_scan']}: OPD step {step:.4g} m per frame; "
                   f"expected below half of vinci.band_min_m = {v['band_min_m']} m (fewer than 2 frames per fringe: "
                   "the fringes alias)")
    return out


def config_problems(cfg: dict, *, prefix: str) -> list[str]:
    """Every cross-key and FITS-string problem of one validated (defaults filled) case config.

    Parameters
    ----------
    cfg : dict
        A validated config of one case, without ``cases``.
    prefix : str
        Key path prepended to the keys in the messages (``""`` for the base, ``"cases.<name>."``).

    Returns
    -------
    list of str
        One message per problem (empty: none), each naming the key(s), the value(s) and the expectation.
    """
    out = _beams(cfg, prefix) + _bands(cfg, prefix)
    why = date_problem(cfg["observation"]["date_obs"])
    if why:
        out.append(f"config key '{prefix}observation.date_obs' = {cfg['observation']['date_obs']!r}: {why}")
    why = fits_string_problem(cfg["source"]["name"], OBJECT_MAX_CHARS)
    if why:
        out.append(f"config key '{prefix}source.name' = {cfg['source']['name']!r}: {why} (FITS OBJECT and HIERARCH "
                   "ESO OBS TARG NAME of vinci.fits)")
    return out
