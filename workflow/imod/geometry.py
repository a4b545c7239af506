"""Array geometry: baselines, projected baselines, (u, v) and geometric delay.

The source direction is computed from the J2000 coordinates precessed to the equinox of date (FK5),
the local apparent sidereal time from astropy (IERS tables bundled with astropy; no download is
attempted), and the station positions in local East/North/Up coordinates. Nutation, aberration and
refraction are neglected (sub-arcminute effects on a 56 m baseline change the delay by < 1 cm, which
the delay-line model tracks anyway; stated assumption).
"""

from __future__ import annotations

import numpy as np
import xarray as xr
from astropy import units as u
from astropy.coordinates import FK5, SkyCoord
from astropy.time import Time
from astropy.utils import iers

from imod.io.netcdf import MJD_EPOCH, time_var, var

iers.conf.auto_download = False  # offline and reproducible: use the IERS tables shipped with astropy


def source_direction_enu(ra_deg: float, dec_deg: float, times: Time, *, latitude_deg: float,
                         longitude_deg: float) -> tuple[np.ndarray, np.ndarray]:
    """Unit vector to the source in local East/North/Up and the hour angle.

    Parameters
    ----------
    ra_deg, dec_deg : float
        J2000 right ascension and declination [deg].
    times : astropy.time.Time, shape (n,)
        UTC epochs.
    latitude_deg, longitude_deg : float
        Observatory latitude and east longitude [deg].

    Returns
    -------
    s_enu : ndarray, shape (n, 3)
        Unit vector (E, N, U).
    hour_angle_rad : ndarray, shape (n,)
    """
    c = SkyCoord(ra=ra_deg * u.deg, dec=dec_deg * u.deg, frame="fk5", equinox="J2000")
    c_now = c.transform_to(FK5(equinox=times[0]))
    lst = times.sidereal_time("mean", longitude=longitude_deg * u.deg).to_value(u.rad)
    h = lst - c_now.ra.to_value(u.rad)
    d = c_now.dec.to_value(u.rad)
    phi = np.deg2rad(latitude_deg)
    s = np.stack([
        -np.cos(d) * np.sin(h),
        np.cos(phi) * np.sin(d) - np.sin(phi) * np.cos(d) * np.cos(h),
        np.sin(phi) * np.sin(d) + np.cos(phi) * np.cos(d) * np.cos(h),
    ], axis=-1)
    return s, np.asarray(h)


def baseline_geometry(station_enu_m: np.ndarray, ra_deg: float, dec_deg: float, times: Time, *,
                      latitude_deg: float, longitude_deg: float, min_altitude_deg: float = 10.0) -> dict:
    """Geometric delay, projected baseline and (u, v) of every arm pair over ``times``.

    Parameters
    ----------
    station_enu_m : ndarray, shape (n_arm, 3)
        Station positions East/North/Up [m].
    ra_deg, dec_deg : float
        J2000 source coordinates [deg].
    times : astropy.time.Time, shape (n,)
    latitude_deg, longitude_deg : float
        Observatory coordinates [deg].
    min_altitude_deg : float
        Raise ``ValueError`` if the source is lower than this at any epoch.

    Returns
    -------
    dict
        ``delay_m`` (n_arm, n): path excess B_i·s of each station relative to the array centre
        (a station nearer the source receives the wavefront earlier: its delay line must add
        ``delay_m``); ``pairs`` list of (i, j); per pair ``baseline_enu_m`` (n_pair, 3) = r_j − r_i,
        ``projected_baseline_m`` (n_pair, n), ``position_angle_deg`` (n_pair, n) east of north,
        ``u_m``, ``v_m`` (n_pair, n); ``altitude_deg``, ``azimuth_deg``, ``hour_angle_rad`` (n,).
    """
    r = np.asarray(station_enu_m, dtype=float)
    s, h = source_direction_enu(ra_deg, dec_deg, times, latitude_deg=latitude_deg, longitude_deg=longitude_deg)
    alt = np.rad2deg(np.arcsin(np.clip(s[:, 2], -1, 1)))
    if alt.min() < min_altitude_deg:
        raise ValueError(f"source at RA={ra_deg} deg, Dec={dec_deg} deg is at altitude {alt.min():.1f} deg "
                         f"at {times[int(np.argmin(alt))].isot} UTC: below {min_altitude_deg} deg; change "
                         "observation.date_obs or the source")
    az = np.rad2deg(np.arctan2(s[:, 0], s[:, 1])) % 360.0
    delay = r @ s.T  # (n_arm, n)
    pole = np.array([0.0, np.cos(np.deg2rad(latitude_deg)), np.sin(np.deg2rad(latitude_deg))])
    e_sky = np.cross(pole, s)
    e_sky /= np.linalg.norm(e_sky, axis=1, keepdims=True)
    n_sky = np.cross(s, e_sky)
    pairs = [(i, j) for i in range(len(r)) for j in range(i + 1, len(r))]
    b = np.array([r[j] - r[i] for i, j in pairs], dtype=float).reshape(-1, 3)  # (n_pair, 3); (0, 3) for one arm
    u_m = b @ e_sky.T
    v_m = b @ n_sky.T
    return {
        "delay_m": delay, "pairs": pairs, "baseline_enu_m": b,
        "projected_baseline_m": np.hypot(u_m, v_m), "position_angle_deg": np.rad2deg(np.arctan2(u_m, v_m)),
        "u_m": u_m, "v_m": v_m, "altitude_deg": alt, "azimuth_deg": az, "hour_angle_rad": h,
    }


def geometry_dataset(*, stations: list[str], station_enu_m: np.ndarray, ra_deg: float, dec_deg: float,
                     date_obs: str, duration_s: float, latitude_deg: float, longitude_deg: float,
                     n_epochs: int = 65) -> xr.Dataset:
    """Array geometry over a batch as an artefact (``results/cases/<case>/geometry.nc``).

    Parameters
    ----------
    stations : list of str, length n_arm
    station_enu_m : ndarray, shape (n_arm, 3)
    ra_deg, dec_deg : float
        J2000 coordinates [deg].
    date_obs : str
        ISO UTC start of the batch.
    duration_s : float
        Batch duration [s]; the geometry is sampled at ``n_epochs`` epochs across it.
    latitude_deg, longitude_deg : float
    n_epochs : int
    """
    t0 = Time(date_obs, scale="utc")
    dt = np.linspace(0.0, duration_s, n_epochs)
    times = t0 + dt * u.s
    g = baseline_geometry(station_enu_m, ra_deg, dec_deg, times, latitude_deg=latitude_deg,
                          longitude_deg=longitude_deg)
    labels = [f"{i}-{j}" for i, j in g["pairs"]]
    ds = xr.Dataset(
        {
            "station_enu": var(station_enu_m, ("arm", "axis3"), "m", "station position East/North/Up"),
            "delay": var(g["delay_m"], ("arm", "time"), "m", "geometric path excess of the station (B.s)"),
            "baseline_enu": var(g["baseline_enu_m"], ("baseline", "axis3"), "m", "baseline vector r_j - r_i"),
            "projected_baseline": var(g["projected_baseline_m"], ("baseline", "time"), "m",
                                      "projected baseline length"),
            "position_angle": var(g["position_angle_deg"], ("baseline", "time"), "degree",
                                  "projected baseline position angle east of north"),
            "ucoord": var(g["u_m"], ("baseline", "time"), "m", "u coordinate (east)"),
            "vcoord": var(g["v_m"], ("baseline", "time"), "m", "v coordinate (north)"),
            "altitude": var(g["altitude_deg"], "time", "degree", "source altitude"),
            "azimuth": var(g["azimuth_deg"], "time", "degree", "source azimuth, north through east"),
            "hour_angle": var(g["hour_angle_rad"], "time", "rad", "source hour angle"),
            "mjd": time_var(times.mjd, "time", MJD_EPOCH, "modified Julian date (UTC)", unit="days",
                            coordinate=False),
        },
        coords={
            "time": time_var(dt, "time", date_obs, "time since the batch start"),
            "arm": var(np.arange(len(stations)), "arm", "1", "interferometer arm index"),
            "station": ("arm", np.array(stations, dtype=object)),
            "baseline": ("baseline", np.array(labels, dtype=object)),
            "baseline_arm1": var(np.array([p[0] for p in g["pairs"]]), "baseline", "1", "first arm of baseline"),
            "baseline_arm2": var(np.array([p[1] for p in g["pairs"]]), "baseline", "1", "second arm of baseline"),
        },
        attrs={"date_obs": date_obs, "ra_deg": ra_deg, "dec_deg": dec_deg},
    )
    return ds
