"""Array geometry: the G0-I1 baseline of the paper, delay and (u, v) consistency."""

import numpy as np
import pytest

from imod.geometry import geometry_dataset

G0 = [45.896, -34.990, 0.0]
I1 = [96.711, -59.789, 0.0]


def _ds(date="2001-03-17T00:30:00", duration=3600.0):
    return geometry_dataset(stations=["G0", "I1"], station_enu_m=np.array([G0, I1]), ra_deg=101.287155,
                            dec_deg=-16.716116, date_obs=date, duration_s=duration, latitude_deg=-24.62794830,
                            longitude_deg=-70.40479659)


def test_g0_i1_is_the_papers_56_m_baseline():
    ds = _ds()
    b = ds["baseline_enu"].values[0]
    assert np.hypot(b[0], b[1]) == pytest.approx(56.54, abs=0.01)  # docs/physics.md §0
    assert np.rad2deg(np.arctan2(b[0], b[1])) % 360 == pytest.approx(116.0, abs=0.1)


def test_projection_identities():
    ds = _ds()
    b = ds["baseline_enu"].values[0]
    bp = ds["projected_baseline"].values[0]
    w = ds["delay"].values[1] - ds["delay"].values[0]  # B·s
    # |B|² = u² + v² + w²
    assert bp**2 + w**2 == pytest.approx(np.full_like(w, b @ b), rel=1e-12)
    assert np.all(bp <= np.linalg.norm(b) + 1e-9)


def test_delay_rate_is_bounded_by_earth_rotation():
    ds = _ds()
    t = ds["time"].values
    w = ds["delay"].values[1] - ds["delay"].values[0]
    rate = np.gradient(w, t)
    omega = 7.2921e-5  # rad/s sidereal rotation
    assert np.max(np.abs(rate)) <= omega * 56.54 * 1.0001
    assert np.max(np.abs(rate)) > 0.1 * omega * 56.54


def test_source_below_horizon_is_an_error():
    with pytest.raises(ValueError, match="altitude"):
        _ds(date="2001-03-17T12:00:00", duration=10.0)
