"""Sequential, vectorised geometric ray tracing through reflective quadric surfaces.

Design (why not batoid): the VLTI trains are short sequences of mirrors whose surfaces are all quadrics
(conic of revolution, cylinder, flat), so a ray–surface intersection is the exact root of a quadratic and
needs no iteration; a few numpy operations per surface trace 10⁴–10⁶ rays at memory bandwidth. The tracer
keeps, per surface, the incident and reflected directions and the surface normals, which the 3-D
polarization ray tracing (Chipman matrices, :mod:`imod.optics.polarization`) needs; batoid 0.9 has no
polarization ray tracing and pulls in GalSim (≈ 200 MB, docs/dependencies.md §4).

Conventions
-----------
Global right-handed frame; on the telescopes z points to the zenith, light from the star travels along −z.
Each surface has a local frame (origin = vertex, rotation matrix ``R`` whose columns are the local axes in
global coordinates); the local z axis is the vertex normal pointing towards the side the light comes from.
Surface equation in local coordinates: ``F = ax·x² + ay·y² + az·z² − 2z = 0`` with

- conic of revolution: ax = ay = c, az = (1 + k)·c (sag z = c r²/(1 + √(1 − (1+k)c²r²)));
- cylinder (power about local x, i.e. curvature along y): ax = 0, ay = az = c;
- flat: ax = ay = az = 0.

c = 1/R > 0 is a concave mirror (centre of curvature on the incident side). Zemax-style prescriptions with
light travelling along +z and R < 0 for a concave mirror map to c = −1/R_zemax.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace

import numpy as np


@dataclass(frozen=True)
class Surface:
    """One reflective (or pass-through) surface of a sequential train.

    Parameters
    ----------
    name : str
        Element name (e.g. ``"M1"``).
    shape : {"conic", "cylinder", "flat"}
    curvature_1_per_m : float
        Vertex curvature c = 1/R [m⁻¹] (> 0 concave).
    conic : float
        Conic constant k (conic only).
    origin_m : ndarray, shape (3,)
        Vertex position, global [m].
    rotation : ndarray, shape (3, 3)
        Columns: local x, y, z axes in global coordinates.
    semi_diameter_m : float
        Clear-aperture radius about the vertex (local x, y) [m]; ``inf`` for none.
    inner_radius_m : float
        Central hole radius [m] (rays inside are not vignetted in the model, only flagged).
    coating : str
        Coating name for the Fresnel coefficients ("Al", "Ag", "Au") or "none" for a pass-through surface.
    transmit : bool
        Pass-through (dichroic in transmission, thin: no deviation, no path change).
    meta : dict
        Free-form information of the element (``file``: the prescription file it comes from), not used by the trace.
    """

    name: str
    shape: str
    curvature_1_per_m: float
    conic: float
    origin_m: np.ndarray
    rotation: np.ndarray
    semi_diameter_m: float = np.inf
    inner_radius_m: float = 0.0
    coating: str = "Ag"
    transmit: bool = False
    meta: dict = field(default_factory=dict)

    @property
    def quadric(self) -> tuple[float, float, float]:
        c = self.curvature_1_per_m
        if self.shape == "conic":
            return c, c, (1.0 + self.conic) * c
        if self.shape == "cylinder":
            return 0.0, c, c
        return 0.0, 0.0, 0.0

    def perturbed(self, delta: np.ndarray) -> Surface:
        """Copy moved by a rigid-body perturbation ``delta = (tx, ty, tz, rx, ry, rz)`` [m, rad].

        Translations along the local axes; rotations (small-angle exact: R·Rx(rx)·Ry(ry)·Rz(rz)) about the
        local axes through the vertex.
        """
        tx, ty, tz, rx, ry, rz = (float(d) for d in delta)
        return replace(self, origin_m=self.origin_m + self.rotation @ np.array([tx, ty, tz]),
                       rotation=self.rotation @ rotation_xyz(rx, ry, rz))


def rotation_xyz(rx: float, ry: float, rz: float) -> np.ndarray:
    """Rotation matrix Rx(rx)·Ry(ry)·Rz(rz) [rad]."""
    cx, sx, cy, sy, cz, sz = np.cos(rx), np.sin(rx), np.cos(ry), np.sin(ry), np.cos(rz), np.sin(rz)
    mx = np.array([[1, 0, 0], [0, cx, -sx], [0, sx, cx]])
    my = np.array([[cy, 0, sy], [0, 1, 0], [-sy, 0, cy]])
    mz = np.array([[cz, -sz, 0], [sz, cz, 0], [0, 0, 1]])
    return mx @ my @ mz


class RayMissError(ValueError):
    """Rays miss a surface (no real intersection) or fall outside its clear aperture."""


@dataclass
class Trace:
    """Result of :func:`trace`: per-surface ray data (surfaces along the first axis).

    Parameters
    ----------
    points_m : list of ndarray, n_surf × shape (n_rays, 3)
        Intersection points, global [m].
    k_in, k_out : list of ndarray, n_surf × shape (n_rays, 3)
        Unit propagation directions before and after each surface.
    normals : list of ndarray, n_surf × shape (n_rays, 3)
        Unit surface normals (towards the incident side).
    opl_m : ndarray, shape (n_rays,)
        Optical path length from the launch points to the last intersection [m] (vacuum, n = 1).
    position_m, direction : ndarray, shape (n_rays, 3)
        Final ray positions and directions.
    vignetted : ndarray of bool, shape (n_rays,)
        Ray fell outside a clear aperture (semi-diameter) somewhere.
    """

    points_m: list
    k_in: list
    k_out: list
    normals: list
    opl_m: np.ndarray
    position_m: np.ndarray
    direction: np.ndarray
    vignetted: np.ndarray


def intersect(surface: Surface, p: np.ndarray, d: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Exact intersection of rays with a quadric surface.

    Parameters
    ----------
    surface : Surface
    p, d : ndarray, shape (3, n)
        Ray origins [m] and unit directions, global (component-major for speed).

    Returns
    -------
    t : ndarray, shape (n,)
        Path length to the intersection [m] (NaN where the ray misses).
    x : ndarray, shape (3, n)
        Intersection points, global [m].
    nrm : ndarray, shape (3, n)
        Unit normals at the intersections, global, pointing to the local +z side.
    """
    r = surface.rotation
    pl = r.T @ (p - surface.origin_m[:, None])  # local coordinates
    dl = r.T @ d
    ax, ay, az = surface.quadric
    px, py, pz = pl
    dx, dy, dz = dl
    if ax == 0.0 and ay == 0.0 and az == 0.0:
        with np.errstate(invalid="ignore", divide="ignore"):
            t = -pz / dz
        t = np.where(t > -1e-9, t, np.nan)
        xl = pl + t * dl
        nl = np.zeros_like(xl)
        nl[2] = 1.0
    else:
        a = ax * dx * dx + ay * dy * dy + az * dz * dz
        b = ax * px * dx + ay * py * dy + az * pz * dz - dz
        c = ax * px * px + ay * py * py + az * pz * pz - 2.0 * pz
        disc = b * b - a * c
        with np.errstate(invalid="ignore", divide="ignore"):
            sq = np.sqrt(disc)
            q = -(b + np.where(b >= 0, sq, -sq))
            t1 = q / a if a.all() else np.where(a != 0, q / np.where(a != 0, a, 1.0), np.inf)
            t2 = c / q  # the root continuous with the flat limit t = -c / (2b)
            # keep the root on the sheet through the vertex (az * z < 1), ahead of the ray
            ok1 = np.isfinite(t1) & (t1 > -1e-9) & (az * (pz + t1 * dz) < 1.0)
            ok2 = np.isfinite(t2) & (t2 > -1e-9) & (az * (pz + t2 * dz) < 1.0)
        t = np.where(ok1 & ok2, np.minimum(t1, t2), np.where(ok1, t1, np.where(ok2, t2, np.nan)))
        xl = pl + t * dl
        nl = np.stack([-ax * xl[0], -ay * xl[1], 1.0 - az * xl[2]])
        nl /= np.sqrt(nl[0] ** 2 + nl[1] ** 2 + nl[2] ** 2)
    return t, surface.origin_m[:, None] + r @ xl, r @ nl


#: ray counts from which :func:`trace` runs in blocks of :data:`BLOCK_RAYS` rays: the ~60 elementwise passes per
#: surface then work on cache-resident arrays instead of streaming all rays through memory each time (the same
#: operations on each ray, so the same values); below it (the LOM's 1e4 rays, the pupil fields) one pass, as before
BLOCK_MIN_RAYS = 32768
BLOCK_RAYS = 8192


def _trace_blocked(surfaces: list[Surface], p0: np.ndarray, d0: np.ndarray, *, file: str,
                   check_aperture: bool) -> Trace:
    """:func:`trace` block by block (each block through all surfaces), assembled into one :class:`Trace`."""
    n, ns = len(p0), len(surfaces)
    p0, d0 = np.asarray(p0, float), np.asarray(d0, float)
    store = [[np.empty((3, n)) for _ in range(ns)] for _ in range(4)]      # points, k_in, k_out, normals
    opl, vig = np.empty(n), np.empty(n, dtype=bool)
    pos, dirs = np.empty((3, n)), np.empty((3, n))
    for b0 in range(0, n, BLOCK_RAYS):
        sl = slice(b0, min(b0 + BLOCK_RAYS, n))
        part = _trace_pass(surfaces, p0[sl], d0[sl], file=file, check_aperture=check_aperture)
        for arrays, got in zip(store, (part.points_m, part.k_in, part.k_out, part.normals), strict=True):
            for i in range(ns):
                arrays[i][:, sl] = got[i].T
        opl[sl], vig[sl], pos[:, sl], dirs[:, sl] = part.opl_m, part.vignetted, part.position_m.T, part.direction.T
    pts, kin, kout, nrms = ([a.T for a in arrays] for arrays in store)
    return Trace(pts, kin, kout, nrms, opl, pos.T, dirs.T, vig)


def trace(surfaces: list[Surface], p0: np.ndarray, d0: np.ndarray, *, file: str = "<train>",
          check_aperture: bool = False) -> Trace:
    """Trace rays sequentially through ``surfaces`` (reflection, or pass-through where ``transmit``).

    Parameters
    ----------
    surfaces : list of Surface
        The surfaces in sequence.
    p0, d0 : ndarray, shape (n, 3)
        Launch points [m] and unit directions, global.
    file : str
        Prescription file name for error messages.
    check_aperture : bool
        Raise :class:`RayMissError` when rays fall outside a clear aperture (nominal-geometry validation).

    Returns
    -------
    Trace
        Per-surface intersection points, directions and normals, optical path lengths [m], final rays.

    Raises
    ------
    RayMissError
        Rays miss a surface (no intersection ahead of them), naming the file and the element.
    """
    if len(p0) >= BLOCK_MIN_RAYS and len(p0) > BLOCK_RAYS:
        try:
            return _trace_blocked(surfaces, p0, d0, file=file, check_aperture=check_aperture)
        except RayMissError:
            pass                    # the message with the counts over all rays: from the one-pass trace below
    return _trace_pass(surfaces, p0, d0, file=file, check_aperture=check_aperture)


def _trace_pass(surfaces: list[Surface], p0: np.ndarray, d0: np.ndarray, *, file: str,
                check_aperture: bool) -> Trace:
    """:func:`trace` of all rays in one pass per surface."""
    n = len(p0)
    pts, kin, kout, nrms = [], [], [], []
    opl = np.zeros(n)
    vig = np.zeros(n, dtype=bool)
    p, d = np.ascontiguousarray(np.asarray(p0, float).T), np.ascontiguousarray(np.asarray(d0, float).T)
    for s in surfaces:
        t, x, nrm = intersect(s, p, d)
        bad = ~np.isfinite(t)
        if bad.any():
            raise RayMissError(
                f"{file}: element {s.name!r}: {int(bad.sum())} of {n} rays miss the {s.shape} surface "
                "(no intersection ahead of the rays): impossible geometry (check distances, angles, curvature)")
        if np.isfinite(s.semi_diameter_m) or check_aperture:
            loc = s.rotation.T @ (x - s.origin_m[:, None])
            rr = np.hypot(loc[0], loc[1])
            out = rr > s.semi_diameter_m * (1 + 1e-9)
            if check_aperture and out.any():
                raise RayMissError(
                    f"{file}: element {s.name!r}: {int(out.sum())} of {n} rays land outside the clear aperture "
                    f"(radius up to {rr.max():.4g} m > semi_diameter_m {s.semi_diameter_m:.4g} m): the beam "
                    "misses the mirror")
            vig |= out
        opl += t
        if s.transmit:
            d_new = d
        else:
            d_new = d - 2.0 * (d[0] * nrm[0] + d[1] * nrm[1] + d[2] * nrm[2]) * nrm
        pts.append(x.T)
        kin.append(d.T)
        kout.append(d_new.T)
        nrms.append(nrm.T)
        p, d = x, d_new
    return Trace(pts, kin, kout, nrms, opl, p.T, d.T, vig)


def to_plane(p: np.ndarray, d: np.ndarray, origin_m: np.ndarray, normal: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Propagate rays to a plane; return (path lengths [m], points [m])."""
    t = ((origin_m - p) @ normal) / (d @ normal)
    return t, p + t[:, None] * d


def to_sphere(p: np.ndarray, d: np.ndarray, centre_m: np.ndarray, radius_m: float) -> tuple[np.ndarray, np.ndarray]:
    """Propagate rays to a reference sphere (centre, signed radius: root nearest the ray origin + radius side).

    The sphere passes through the exit-pupil point at distance ``|radius_m|`` from ``centre_m``; the root taken is
    the one on the pupil side (the intersection before the rays reach the centre for converging beams).
    """
    oc = p - centre_m
    b = np.sum(oc * d, axis=1)
    c = np.sum(oc * oc, axis=1) - radius_m**2
    disc = np.sqrt(np.maximum(b * b - c, 0.0))
    t = -b - disc if radius_m > 0 else -b + disc
    return t, p + t[:, None] * d
