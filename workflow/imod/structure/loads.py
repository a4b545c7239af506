"""Disturbances driving the structure: von Kármán wind-force PSDs per load case and seismic ground acceleration.

Wind (docs/physics.md §2; Wilhelm et al. 2002 §3.2.2): per load case the quasi-steady drag force
F = ½ ρ C_d A (U + u)² linearised about the mean speed U gives

    S_F(f) = (ρ C_d A U)² |χ(f)|² S_u(f),
    S_u(f) = 4 σ_u² (L_u / U) / [1 + 70.8 (f L_u / U)²]^(5/6)      (von Kármán longitudinal, one-sided)
    σ_u = I_u U,   |χ(f)|² = 1 / [1 + (2 f √A / U)^(4/3)]         (Vickery aerodynamic admittance)

Seismic: Peterson (1993, USGS OFR 93-322) NLNM / NHNM acceleration PSD P_dB(T) = A + B log10(T), T = 1/f,
from the table ``data/structure/peterson_nlnm_nhnm.csv``, or a site table (``frequency_hz,psd_m2_s4_hz``,
interpolated log-log; the Paranal-like default ``data/structure/paranal_site_psd.csv`` is the geometric mean of
NLNM and NHNM, a stated assumption: no Paranal micro-seismic PSD is published). Neither is extrapolated flat above
its highest frequency f_max (Peterson: 10 Hz, T = 0.1 s): there the PSD rolls off as (f / f_max)^-n,
n = ``seismic.rolloff_exponent`` (default 4, [assumption]: the man-made vibration above 10 Hz is carried by the
mirror line table of :mod:`imod.structure.vibration`, not by the ground). Below the lowest tabulated frequency the
first value is held. The same PSD is applied to x, y, z.
"""

from __future__ import annotations

import csv
from pathlib import Path

import numpy as np

from imod.atmosphere.timeseries import synthesize


def von_karman_velocity_psd(f_hz, *, mean_speed_m_s: float, turbulence_intensity: float,
                            length_scale_m: float) -> np.ndarray:
    """One-sided longitudinal von Kármán velocity PSD S_u(f) [(m/s)²/Hz]; ∫S_u df = σ_u²."""
    f = np.asarray(f_hz, float)
    U, L = mean_speed_m_s, length_scale_m
    su2 = (turbulence_intensity * U) ** 2
    return 4 * su2 * (L / U) / (1 + 70.8 * (f * L / U) ** 2) ** (5 / 6)


def wind_force_psd(f_hz, *, air_density_kg_m3: float, drag_coefficient: float, area_m2: float,
                   mean_speed_m_s: float, turbulence_intensity: float, length_scale_m: float,
                   admittance: bool = True) -> np.ndarray:
    """One-sided fluctuating drag-force PSD S_F(f) [N²/Hz] of one load case (module docstring)."""
    f = np.asarray(f_hz, float)
    U = mean_speed_m_s
    chi2 = 1.0 / (1 + (2 * f * np.sqrt(area_m2) / U) ** (4 / 3)) if admittance else np.ones_like(f)
    su = von_karman_velocity_psd(f, mean_speed_m_s=U, turbulence_intensity=turbulence_intensity,
                                 length_scale_m=length_scale_m)
    return (air_density_kg_m3 * drag_coefficient * area_m2 * U) ** 2 * chi2 * su


def wind_psds(f_hz, wind: dict, load_cases: dict) -> dict[str, np.ndarray]:
    """Force PSDs [N²/Hz] per load case: site ``wind`` section and the telescope's ``wind_load_cases``."""
    out = {}
    for name, lc in load_cases.items():
        out[name] = wind_force_psd(
            f_hz, air_density_kg_m3=wind["air_density_kg_m3"], drag_coefficient=lc["drag_coefficient"],
            area_m2=lc["area_m2"], mean_speed_m_s=lc.get("mean_speed_m_s", wind["mean_speed_m_s"]),
            turbulence_intensity=lc.get("turbulence_intensity", wind["turbulence_intensity"]),
            length_scale_m=lc.get("length_scale_m", wind["length_scale_m"]), admittance=wind["admittance"])
    return out


def read_peterson_table(path: str | Path) -> dict[str, np.ndarray]:
    """Peterson model coefficients: {model: (n, 3) array of (period_from_s, A_db, B_db)} sorted by period."""
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"{path}: Peterson NLNM/NHNM table not found")
    out: dict[str, list] = {}
    with path.open(newline="") as fh:
        for r in csv.DictReader(line for line in fh if not line.startswith("#")):
            out.setdefault(r["model"], []).append([float(r["period_from_s"]), float(r["a_db"]), float(r["b_db"])])
    return {k: np.array(sorted(v)) for k, v in out.items()}


def _rolloff(f: np.ndarray, f_max: float, exponent: float) -> np.ndarray:
    """(f / f_max)^-n above f_max, 1 below (the PSD is never held flat beyond its table)."""
    return np.where(f > f_max, (np.maximum(f, f_max) / f_max) ** (-float(exponent)), 1.0)


def peterson_psd(f_hz, table: np.ndarray, *, rolloff_exponent: float = 0.0) -> np.ndarray:
    """Ground-acceleration PSD [(m/s²)²/Hz] of one Peterson model.

    Parameters
    ----------
    f_hz : array_like
        Frequencies [Hz].
    table : ndarray, shape (n, 3)
        (period_from_s, A_db, B_db) rows of the model (:func:`read_peterson_table`).
    rolloff_exponent : float
        Above the model's highest frequency 1 / T_min (10 Hz) the T_min value times (f T_min)^-n; 0 holds it.

    Returns
    -------
    ndarray
    """
    f = np.asarray(f_hz, float)
    T = np.clip(1.0 / np.maximum(f, 1e-12), table[0, 0], 1e5)
    k = np.clip(np.searchsorted(table[:, 0], T, side="right") - 1, 0, len(table) - 1)
    return 10 ** ((table[k, 1] + table[k, 2] * np.log10(T)) / 10) * _rolloff(f, 1.0 / table[0, 0], rolloff_exponent)


def site_psd(f_hz, path: str | Path, *, rolloff_exponent: float = 0.0) -> np.ndarray:
    """Site table (frequency_hz, psd_m2_s4_hz), log-log interpolated [(m/s²)²/Hz].

    Parameters
    ----------
    f_hz : array_like
        Frequencies [Hz].
    path : str or Path
        The table.
    rolloff_exponent : float
        Above the last row the last value times (f / f_last)^-n (0: held); below the first row the first value.

    Returns
    -------
    ndarray
    """
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"{path}: seismic site table not found")
    with path.open(newline="") as fh:
        rows = [r for r in csv.DictReader(line for line in fh if not line.startswith("#"))]
    try:
        fr = np.array([float(r["frequency_hz"]) for r in rows])
        ps = np.array([float(r["psd_m2_s4_hz"]) for r in rows])
    except (KeyError, ValueError) as exc:
        raise ValueError(f"{path}: expected columns frequency_hz,psd_m2_s4_hz with positive numbers") from exc
    if np.any(fr <= 0) or np.any(ps <= 0) or np.any(np.diff(fr) <= 0):
        raise ValueError(f"{path}: frequencies must increase and PSD values be > 0")
    f_in = np.asarray(f_hz, float)
    f = np.clip(f_in, fr[0], fr[-1])
    return np.exp(np.interp(np.log(f), np.log(fr), np.log(ps))) * _rolloff(f_in, fr[-1], rolloff_exponent)


def seismic_psd(f_hz, seismic: dict, *, root: str | Path = ".") -> np.ndarray:
    """Ground-acceleration PSD [(m/s²)²/Hz] per the ``seismic`` config section (model NLNM, NHNM or site; schema
    defaults filled), rolled off above the table (module docstring)."""
    from imod.config.params import with_defaults

    seismic = with_defaults(seismic, "seismic")
    n = seismic["rolloff_exponent"]
    if seismic["model"] == "site":
        if not seismic["site_table"]:
            raise ValueError("seismic.model = site needs seismic.site_table")
        return site_psd(f_hz, Path(root) / seismic["site_table"], rolloff_exponent=n) * seismic["psd_scale"]
    tables = read_peterson_table(Path(root) / seismic["peterson_table"])
    return peterson_psd(f_hz, tables[seismic["model"]], rolloff_exponent=n) * seismic["psd_scale"]


def disturbance_series(wind: dict, seismic: dict, load_cases: dict, *, sample_rate_hz: float, n_samples: int,
                       root: str | Path = ".") -> dict[str, np.ndarray]:
    """Random wind-force series per load case [N] and ground acceleration x, y, z [m/s²] (seeded).

    Draw order (documented for reproducibility): one generator ``default_rng(wind.seed)`` draws the load
    cases in config order; one generator ``default_rng(seismic.seed)`` draws x, y, z.
    """
    from imod.atmosphere.timeseries import frequency_grid

    f = frequency_grid(n_samples, sample_rate_hz)
    fpos = np.where(f > 0, f, f[1])
    rng = np.random.default_rng(wind["seed"])
    out = {}
    for name, psd in wind_psds(fpos, wind, load_cases).items():
        out[f"wind_{name}"] = synthesize(psd, sample_rate_hz=sample_rate_hz, n_samples=n_samples, rng=rng)
    rng = np.random.default_rng(seismic["seed"])
    ps = seismic_psd(fpos, seismic, root=root)
    for a in ("x", "y", "z"):
        out[f"ground_a{a}"] = synthesize(ps, sample_rate_hz=sample_rate_hz, n_samples=n_samples, rng=rng)
    return out


def add_structural_disturbances(ds, *, wind: dict, seismic: dict, load_cases: list, sample_rate_hz: float,
                                n_samples: int, root: str | Path = ".", preroll_samples: int = 0):
    """Add wind-force and ground-acceleration series to a case's ``disturbances`` dataset.

    Parameters
    ----------
    ds : xarray.Dataset
        The atmospheric disturbances (dims ``arm``, ``time``); returned with ``structure_wind_force``
        (arm, load_case, time) [N] and ``structure_ground_acceleration`` (arm, axis3, time) [m s-2] added.
    load_cases : list of dict or None
        Per arm the telescope's ``wind_load_cases`` (None: no structure model → zeros for that arm).
        All structured arms must share the load-case names.
    preroll_samples : int
        With ``> 0``, also ``structure_wind_force_preroll`` / ``structure_ground_acceleration_preroll`` (arm, ·,
        preroll): the samples that precede t = 0 in the periodic synthetic series (its last samples), so a
        simulation of the structure can start in its stationary response instead of from rest at t = 0.

    Arm ``a`` uses seeds ``wind.seed + 1000 a`` and ``seismic.seed + 1000 a`` (independent arms; partial
    ground-motion coherence over the baseline is not modelled, docs/physics.md §3).
    """
    from imod.io.netcdf import var

    names = next(list(lc) for lc in load_cases if lc)
    n_t = ds.sizes["time"]
    npre = int(preroll_samples)
    if npre < 0 or npre + n_t > n_samples:
        raise ValueError(f"preroll_samples = {preroll_samples}: expected 0 <= preroll <= n_samples - n_time "
                         f"= {n_samples - n_t}")
    force = np.zeros((len(load_cases), len(names), n_t + npre))
    acc = np.zeros((len(load_cases), 3, n_t + npre))
    for a, lc in enumerate(load_cases):
        if not lc:
            continue
        if list(lc) != names:
            raise ValueError(f"arm {a}: wind load cases {list(lc)} differ from {names} of the other arms")
        ser = disturbance_series(dict(wind, seed=wind["seed"] + 1000 * a),
                                 dict(seismic, seed=seismic["seed"] + 1000 * a), lc,
                                 sample_rate_hz=sample_rate_hz, n_samples=n_samples, root=root)
        order = np.r_[np.arange(n_samples - npre, n_samples), np.arange(n_t)]    # periodic: preroll, then run
        force[a] = [ser[f"wind_{k}"][order] for k in names]
        acc[a] = [ser[f"ground_a{x}"][order] for x in "xyz"]
    out = ds.copy()
    out["structure_wind_force"] = var(force[..., npre:], ("arm", "load_case", "time"), "N",
                                      "fluctuating wind drag force per load case (von Karman)")
    out["structure_ground_acceleration"] = var(acc[..., npre:], ("arm", "axis3", "time"), "m s-2",
                                               "ground acceleration along x, y, z (Peterson model or site table)")
    if npre:
        out["structure_wind_force_preroll"] = var(force[..., :npre], ("arm", "load_case", "preroll"), "N",
                                                  "wind force in the preroll before t = 0 (periodic series)")
        out["structure_ground_acceleration_preroll"] = var(acc[..., :npre], ("arm", "axis3", "preroll"), "m s-2",
                                                           "ground acceleration in the preroll before t = 0")
    out = out.assign_coords(load_case=("load_case", names))
    return out
