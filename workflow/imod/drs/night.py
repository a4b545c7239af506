"""A night of VINCI files: the observing sheet and the transfer function interpolated between calibrators.

The sheet ``data/nights/<night>/observations.csv`` lists the raw files of the night, one row each, with the
columns of :data:`SHEET_COLUMNS` (schema: workflow/schemas/observations.schema.yaml). Its files are named
relative to the sheet's directory.

Transfer function over the night (Kervella et al. 2003, A&A 404, 1087 and 2004, A&A 413, 251 calibrate VINCI
targets with the transfer function measured on calibrators observed before and after them [unverified];
pndrs, the PIONIER pipeline, interpolates it in time between calibrators the same way [unverified]):

* each calibrator observation k gives T²_k = μ²_k / V²_UD,k, the broadband uniform-disk model V² of the star
  on its projected baseline (:func:`imod.drs.calibration.uniform_disk_vis2_broadband`);
* at a target's epoch t, T²(t) = Σ_k w_k(t) T²_k with the weights of **linear interpolation in time between
  the two calibrator observations that bracket t**, and of the nearest calibrator observation (w = 1) before
  the first or after the last one (no extrapolation of the drift);
* errors, kept apart (both are 1-sigma):
  statistical  σ²_T,stat(t) = Σ_k w_k² σ²_k, with σ_k = σ(μ²_k) / V²_UD,k (independent bootstrap errors);
  systematic   σ²_T,sys(t) = Σ_s (Σ_{k ∈ s} w_k ∂T²_k/∂θ_s)² σ²_θ,s, summed over calibrator stars s: the
               diameter error of a star is common to all its observations, so their terms add linearly
               (∂T²/∂θ = −T² (∂V²_UD/∂θ) / V²_UD, central difference over ±σ_θ);
* calibrated V² = μ²_target / T²(t), with
  σ_V²,stat = V² √((σ_μ²/μ²)² + (σ_T,stat/T²)²) and σ_V²,sys = V² σ_T,sys / T²; the total error is their
  quadrature sum (what ``VIS2ERR`` holds).

A night with one calibrator observation has a constant T² (flagged: the drift is not followed); with none, the
targets' μ² are written uncalibrated (``CALSTAT = 'U'``, flagged).
"""

from __future__ import annotations

import csv
import math
import os
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import jsonschema
import numpy as np
import yaml

from imod.drs.calibration import uniform_disk_vis2_broadband

#: Columns of the observing sheet, in order.
SHEET_COLUMNS = ("file", "role", "object", "uniform_disk_diameter_mas", "uniform_disk_diameter_err_mas")

#: Roles of a sheet row.
ROLES = ("target", "calibrator")

#: The interpolation method, in words (OIFITS header, report, night.nc).
TF_METHOD = ("linear interpolation in time between the bracketing calibrator observations; nearest calibrator "
             "beyond the first/last; stat errors through the weights, sys (calibrator diameters) correlated per star")

_SCHEMA_PATH = Path(__file__).resolve().parents[2] / "schemas" / "observations.schema.yaml"
_NUMERIC = ("uniform_disk_diameter_mas", "uniform_disk_diameter_err_mas")


class SheetError(ValueError):
    """The observing sheet is missing or a row breaks the schema (the message names the sheet, row and column)."""


@dataclass(frozen=True)
class SheetRow:
    """One row of the observing sheet.

    Parameters
    ----------
    row : int
        Data row number, 1-based (the CSV line is ``row + 1``, after the header).
    file : str
        Raw file as written in the sheet (relative to the sheet's directory).
    path : str
        The raw file's path (sheet directory / ``file``).
    role : {"target", "calibrator"}
        What the file is.
    object : str
        Star name.
    diameter_mas, diameter_err_mas : float
        Uniform-disk diameter and its 1-sigma error [mas] (NaN: not given, targets only).
    """

    row: int
    file: str
    path: str
    role: str
    object: str
    diameter_mas: float
    diameter_err_mas: float


def _schema() -> dict:
    with _SCHEMA_PATH.open() as fh:
        return yaml.safe_load(fh)


def _cell_number(value: str) -> float | str | None:
    """A numeric cell: '' -> None, a number -> float (NaN/inf kept for the finiteness check), else the str."""
    value = value.strip()
    if value == "":
        return None
    try:
        return float(value)
    except ValueError:
        return value


def _row_errors(path: Path, i: int, rec: dict, validator: jsonschema.Draft7Validator) -> list[str]:
    errors = []
    for key in _NUMERIC:
        v = rec.get(key)
        if isinstance(v, float) and not math.isfinite(v):
            errors.append(f"{path}: row {i} column {key}: {v!r} is not a finite number")
            rec[key] = 0.0
    for err in sorted(validator.iter_errors(rec), key=lambda e: list(e.path)):
        column = err.path[0] if err.path else (err.message.split("'")[1] if "'" in err.message else "?")
        errors.append(f"{path}: row {i} column {column}: {err.message}")
    return errors


def read_observations(path: str | os.PathLike) -> list[SheetRow]:
    """Read and validate a night's observing sheet.

    Parameters
    ----------
    path : path-like
        The CSV sheet (header row with the :data:`SHEET_COLUMNS`; ``#`` comment lines and blank lines skipped).

    Returns
    -------
    list of SheetRow
        The rows in sheet order. Whether each file exists and is a VINCI file is not checked here (the
        reduction reports it per row, so that one bad file does not stop the others).

    Raises
    ------
    SheetError
        The sheet is missing, has no rows, lacks a column, or rows break the schema (every problem is listed,
        each naming the sheet path, the row number and the column).
    """
    path = Path(path)
    if not path.is_file():
        raise SheetError(f"observing sheet not found: {path}")
    with path.open(newline="") as fh:
        lines = [ln for ln in fh if ln.strip() and not ln.lstrip().startswith("#")]
    reader = csv.DictReader(lines)
    missing = [c for c in SHEET_COLUMNS if c not in (reader.fieldnames or [])]
    if missing:
        raise SheetError(f"{path}: header lacks column(s) {missing}; expected {list(SHEET_COLUMNS)}")
    validator = jsonschema.Draft7Validator(_schema())
    rows, errors = [], []
    for i, raw in enumerate(reader, start=1):
        extra = [k for k in raw if k not in SHEET_COLUMNS]
        if extra or None in raw.values():
            errors.append(f"{path}: row {i}: unexpected column(s) or cells {extra or 'beyond the header'}")
            continue
        rec = {k: (raw[k] or "").strip() for k in ("file", "role", "object")}
        rec.update({k: _cell_number(raw[k] or "") for k in _NUMERIC})
        errs = _row_errors(path, i, rec, validator)
        if errs:
            errors.extend(errs)
            continue
        d, e = (float("nan") if rec[k] is None else float(rec[k]) for k in _NUMERIC)
        rows.append(SheetRow(row=i, file=rec["file"], path=str(path.parent / rec["file"]), role=rec["role"],
                             object=rec["object"], diameter_mas=d, diameter_err_mas=0.0 if math.isnan(e) else e))
    if errors:
        raise SheetError("observing sheet is invalid:\n  " + "\n  ".join(errors))
    if not rows and not errors:
        raise SheetError(f"{path}: no rows")
    return rows


@dataclass(frozen=True)
class CalibratorPoint:
    """The transfer function measured on one calibrator observation.

    Parameters
    ----------
    mjd : float
        Epoch [d].
    t2, t2_err : float
        T² = μ² / V²_UD and its statistical error σ(μ²) / V²_UD.
    dt2_dtheta : float
        ∂T²/∂θ [1/mas] (for the correlated systematic error).
    star : str
        Calibrator star (observations of one star share its diameter error).
    theta_err_mas : float
        1-sigma diameter error of the star [mas].
    model_vis2 : float
        Broadband uniform-disk model V² of the calibrator.
    """

    mjd: float
    t2: float
    t2_err: float
    dt2_dtheta: float
    star: str
    theta_err_mas: float
    model_vis2: float


def calibrator_point(mu2: float, mu2_err: float, mjd: float, baseline_m: float, star: str, diameter_mas: float,
                     diameter_err_mas: float, band: tuple[float, float, str]) -> CalibratorPoint:
    """T² of a calibrator observation from its μ² and uniform-disk diameter.

    Parameters
    ----------
    mu2, mu2_err : float
        Batch squared coherence factor and its bootstrap error (dimensionless).
    mjd : float
        Epoch [d].
    baseline_m : float
        Projected baseline [m].
    star : str
        Calibrator name.
    diameter_mas, diameter_err_mas : float
        Uniform-disk diameter and its 1-sigma error [mas].
    band : tuple (band_min_m, band_max_m, band_shape)
        The reduction's band [m] and shape (:func:`imod.drs.calibration.uniform_disk_vis2_broadband`).

    Returns
    -------
    CalibratorPoint
    """
    if not mu2 > 0:
        raise ValueError(f"calibrator {star}: mu2 = {mu2!r}; expected > 0 (no accepted scan?)")
    v2m = uniform_disk_vis2_broadband(diameter_mas, baseline_m, *band)
    d = max(diameter_err_mas, 1e-3)
    dv2 = (uniform_disk_vis2_broadband(diameter_mas + d, baseline_m, *band)
           - uniform_disk_vis2_broadband(max(diameter_mas - d, 0.0), baseline_m, *band)) / (
        diameter_mas + d - max(diameter_mas - d, 0.0))
    t2 = mu2 / v2m
    return CalibratorPoint(mjd=float(mjd), t2=float(t2), t2_err=float(mu2_err / v2m),
                           dt2_dtheta=float(-t2 * dv2 / v2m), star=star, theta_err_mas=float(diameter_err_mas),
                           model_vis2=float(v2m))


def interpolation_weights(cal_mjd: Sequence[float], mjd: Sequence[float]) -> np.ndarray:
    """Weights of the calibrator observations in T²(t): linear in time between the bracketing two, nearest beyond.

    Parameters
    ----------
    cal_mjd : sequence of float, shape (n_cal,)
        Calibrator epochs [d] (any order; n_cal >= 1).
    mjd : sequence of float, shape (n,)
        Epochs at which T² is wanted [d].

    Returns
    -------
    ndarray, shape (n, n_cal)
        Non-negative weights, each row summing to 1 (at most two non-zero).
    """
    tc = np.asarray(cal_mjd, dtype=np.float64)
    t = np.atleast_1d(np.asarray(mjd, dtype=np.float64))
    if tc.size == 0:
        raise ValueError("interpolation_weights: no calibrator observation")
    order = np.argsort(tc, kind="stable")
    ts = tc[order]
    w = np.zeros((t.size, tc.size))
    for i, ti in enumerate(t):
        if tc.size == 1 or ti <= ts[0]:
            w[i, order[0]] = 1.0
        elif ti >= ts[-1]:
            w[i, order[-1]] = 1.0
        else:
            j = int(np.searchsorted(ts, ti, side="right"))  # ts[j-1] <= ti < ts[j]
            a = (ts[j] - ti) / (ts[j] - ts[j - 1])
            w[i, order[j - 1]] += a
            w[i, order[j]] += 1.0 - a
    return w


def interpolate_transfer_function(points: Sequence[CalibratorPoint], mjd: Sequence[float]) -> dict[str, np.ndarray]:
    """T²(t) at the given epochs and its statistical and systematic errors (module docstring).

    Parameters
    ----------
    points : sequence of CalibratorPoint, length n_cal >= 1
        The calibrator observations.
    mjd : sequence of float, shape (n,)
        Epochs [d].

    Returns
    -------
    dict of ndarray, each shape (n,)
        ``t2``, ``t2_err_stat``, ``t2_err_sys``; ``weights`` (n, n_cal); ``extrapolated`` (bool: the epoch is
        outside the calibrators' time span, T² is the nearest calibrator's).
    """
    w = interpolation_weights([p.mjd for p in points], mjd)
    t2 = w @ np.array([p.t2 for p in points])
    stat = np.sqrt((w ** 2) @ np.array([p.t2_err for p in points]) ** 2)
    sys2 = np.zeros(w.shape[0])
    for star in sorted({p.star for p in points}):
        k = [i for i, p in enumerate(points) if p.star == star]
        deriv = np.array([points[i].dt2_dtheta for i in k])
        sys2 += (w[:, k] @ deriv) ** 2 * points[k[0]].theta_err_mas ** 2
    tc = np.array([p.mjd for p in points])
    t = np.atleast_1d(np.asarray(mjd, dtype=np.float64))
    return {"t2": t2, "t2_err_stat": stat, "t2_err_sys": np.sqrt(sys2), "weights": w,
            "extrapolated": (t < tc.min()) | (t > tc.max()) if tc.size > 1 else np.ones(t.size, dtype=bool)}


def calibrate_night(mu2: Sequence[float], mu2_err: Sequence[float], mjd: Sequence[float],
                    points: Sequence[CalibratorPoint]) -> dict[str, np.ndarray]:
    """Calibrated V² of the targets with the interpolated transfer function.

    Parameters
    ----------
    mu2, mu2_err : sequence of float, shape (n,)
        Targets' batch μ² and bootstrap errors.
    mjd : sequence of float, shape (n,)
        Targets' epochs [d].
    points : sequence of CalibratorPoint, length >= 1
        Calibrator observations.

    Returns
    -------
    dict of ndarray, each shape (n,)
        ``vis2``, ``vis2_err_stat``, ``vis2_err_sys``, ``vis2_err`` (quadrature sum), ``t2``,
        ``t2_err_stat``, ``t2_err_sys``, ``extrapolated``.
    """
    m, e = np.asarray(mu2, dtype=np.float64), np.asarray(mu2_err, dtype=np.float64)
    tf = interpolate_transfer_function(points, mjd)
    v2 = m / tf["t2"]
    with np.errstate(divide="ignore", invalid="ignore"):
        rel_mu = np.where(m != 0, e / np.abs(m), np.inf)
    stat = np.abs(v2) * np.hypot(rel_mu, tf["t2_err_stat"] / tf["t2"])
    stat = np.where(np.isfinite(stat), stat, e / tf["t2"])
    sys = np.abs(v2) * tf["t2_err_sys"] / tf["t2"]
    return {"vis2": v2, "vis2_err_stat": stat, "vis2_err_sys": sys, "vis2_err": np.hypot(stat, sys),
            "t2": tf["t2"], "t2_err_stat": tf["t2_err_stat"], "t2_err_sys": tf["t2_err_sys"],
            "extrapolated": tf["extrapolated"]}


def night_flags(n_calibrator_points: int, n_calibrator_stars: int) -> list[str]:
    """The night's calibration flags, in words (report, OIFITS COMMENT, night.nc ``flags``).

    Parameters
    ----------
    n_calibrator_points : int
        Calibrator observations that gave a transfer function.
    n_calibrator_stars : int
        Distinct calibrator stars among them.

    Returns
    -------
    list of str
        Empty for a night with calibrators before and after (normal case).
    """
    if n_calibrator_points == 0:
        return ["NO_CALIBRATOR: no calibrator observation gave a transfer function; vis2.oifits holds the "
                "uncalibrated mu2 (CALSTAT = 'U')"]
    flags = []
    if n_calibrator_points == 1:
        flags.append("SINGLE_CALIBRATOR: one calibrator observation; the transfer function is constant over the "
                     "night (its drift is not followed)")
    if n_calibrator_stars == 1:
        flags.append("ONE_CALIBRATOR_STAR: the calibrator diameter error is common to every target (not "
                     "cross-checked by a second calibrator)")
    return flags


def fit_uniform_disk(vis2: Sequence[float], vis2_err: Sequence[float], baseline_m: Sequence[float],
                     band: tuple[float, float, str], guess_mas: float = 1.0,
                     vis2_err_sys: Sequence[float] | None = None) -> dict[str, float]:
    """Weighted least-squares uniform-disk diameter of one star from its calibrated broadband V².

    Parameters
    ----------
    vis2, vis2_err : sequence of float, shape (n,)
        Calibrated V² and their 1-sigma errors: the statistical ones when ``vis2_err_sys`` is given, else the
        total ones (then treated as independent).
    baseline_m : sequence of float, shape (n,)
        Projected baselines [m].
    band : tuple (band_min_m, band_max_m, band_shape)
        Band of the broadband model (:func:`imod.drs.calibration.uniform_disk_vis2_broadband`).
    guess_mas : float
        Starting diameter [mas].
    vis2_err_sys : sequence of float, shape (n,), optional
        Systematic errors (calibrator diameters), taken as fully correlated between the points (the same
        calibrators serve the star all night): σ_θ,sys = |Σ_i a_i σ_sys,i| with a_i = ∂θ/∂V²_i of the
        statistically weighted fit.

    Returns
    -------
    dict of float
        ``diameter_mas``; ``diameter_err_stat_mas`` (curvature of χ²), ``diameter_err_sys_mas`` (0 without
        ``vis2_err_sys``), ``diameter_err_mas`` (quadrature sum); ``chi2`` (with ``vis2_err``) and ``n``.
    """
    from scipy.optimize import least_squares

    v, e, b = (np.asarray(a, dtype=np.float64) for a in (vis2, vis2_err, baseline_m))

    def model(theta: float) -> np.ndarray:
        return np.array([uniform_disk_vis2_broadband(max(theta, 0.0), bi, *band) for bi in b])

    sol = least_squares(lambda p: (model(p[0]) - v) / e, [guess_mas], diff_step=1e-4)
    theta = float(sol.x[0])
    h = 1e-4 * max(theta, 1e-2)
    jac = (model(theta + h) - model(theta - h)) / (2 * h)          # ∂V²/∂θ [1/mas], shape (n,)
    info = float(np.sum(jac ** 2 / e ** 2))
    stat = 1.0 / np.sqrt(info)
    sys = 0.0
    if vis2_err_sys is not None:
        a = jac / e ** 2 / info                                      # ∂θ/∂V²_i
        sys = float(abs(np.sum(a * np.asarray(vis2_err_sys, dtype=np.float64))))
    return {"diameter_mas": theta, "diameter_err_stat_mas": float(stat), "diameter_err_sys_mas": sys,
            "diameter_err_mas": float(np.hypot(stat, sys)), "chi2": float(np.sum(sol.fun ** 2)), "n": int(v.size)}
