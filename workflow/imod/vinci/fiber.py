"""Single-mode fiber modal filtering: complex coupling efficiency (paper eqs. 3-4).

The LP01 mode is approximated by a Gaussian of mode-field radius ω0 in the fiber; back-propagated to
the exit pupil through the injection optics of focal length f it is a Gaussian of radius
W = λ f / (π ω0) (paper eq. 4). With both fields normalised to unit power, the complex coupling
amplitude of field component c is η_c = ∫ E_c(x) Ψ(x) dS and the coupling efficiency ρ = Σ_c |η_c|²
(Shaklan & Roddier 1988; Coudé du Foresto et al. 2000, A&AS 145, 305, eqs. 1-2). For a uniform
circular pupil of radius R the closed form is ρ = 2[(1 − exp(−β²))/β]², β = R/W, maximal (0.8145) at
β = 1.1209, i.e. ω0 = 1.12 λ f/(π R) (paper footnote, Sect. 3.3).

A wavefront tilt θ (in the exit-pupil plane) multiplies the field by exp(i 2π θ·x / λ); the coupling
amplitude as a function of tilt is then a separable 2-D Fourier sum that is evaluated exactly on a tilt
grid by two matrix products and interpolated in time.

Time-dependent fields (issue 6): :func:`coupling_amplitude_series` evaluates the same overlap integral
exactly per time sample for an aberrated (OPD maps or Zernike series, :func:`zernike_pupil_basis`),
tilted and laterally shifted pupil, the shift entering analytically through the Gaussian mode; the
phase-screen residual beyond the carried modes (issue 13) adds to the phase as maps interpolated in time.
"""

from __future__ import annotations

import os
import threading

import numpy as np
from scipy import ndimage

__all__ = ["SHAKLAN_RODDIER_BETA_OPT", "coupling_amplitude", "coupling_amplitude_nodes", "coupling_amplitude_series",
           "coupling_map", "gaussian_mode", "interpolate_map", "mode_radius_in_pupil", "optimal_mode_field_radius",
           "polar_pupil_nodes", "shaklan_roddier_efficiency", "zernike_pupil_basis"]

#: default worker threads of :func:`coupling_amplitude_series` over its time chunks when it is not given
#: ``threads``: 1, or ``IMOD_COUPLING_THREADS`` (the result is the same either way, each chunk is computed by the
#: same operations)
COUPLING_THREADS = int(os.environ.get("IMOD_COUPLING_THREADS", 1))
SHAKLAN_RODDIER_BETA_OPT = 1.1209  # argmax of 2[(1-exp(-b^2))/b]^2 (derived; docs/physics.md §5)
#: largest bound of the shift exponent |m| = |2 y·δ| / W² over a time chunk for which the float32 coupling takes
#: exp(m) as 1 + m + m²/2 (remainder <= |m|³/6 e^|m| = 2.1e-8, below float32 resolution; :func:`_coupling_chunk_phase`)
SHIFT_SERIES_MAX = 5e-3


def mode_radius_in_pupil(wavelength_m: float | np.ndarray, focal_length_m: float, mode_field_radius_m: float
                         ) -> np.ndarray:
    """Back-propagated LP01 Gaussian radius W = λ f / (π ω0) in the exit pupil [m].

    Parameters
    ----------
    wavelength_m : float or ndarray
        Wavelength(s) λ [m].
    focal_length_m : float
        Focal length f of the injection optics [m].
    mode_field_radius_m : float
        LP01 mode-field radius ω0 in the fibre [m].

    Returns
    -------
    ndarray
        W [m], the shape of ``wavelength_m`` (0-d for a scalar).
    """
    return np.asarray(wavelength_m) * focal_length_m / (np.pi * mode_field_radius_m)


def gaussian_mode(x_m: np.ndarray, radius_m: float) -> np.ndarray:
    """Unit-power LP01 Gaussian Ψ(v, w) = sqrt(2/π)/W exp(−r²/W²) on the grid (paper eq. 4).

    Parameters
    ----------
    x_m : ndarray, shape (n,)
        Grid coordinates, the same for v and w [m].
    radius_m : float
        Mode radius W in the pupil [m] (:func:`mode_radius_in_pupil`).

    Returns
    -------
    ndarray, shape (n, n)
        Ψ [m⁻¹], normalised so that Σ Ψ² ΔvΔw ≈ 1.
    """
    r2 = x_m[:, None] ** 2 + x_m[None, :] ** 2
    return np.sqrt(2.0 / np.pi) / radius_m * np.exp(-r2 / radius_m**2)


def shaklan_roddier_efficiency(beta: float | np.ndarray, obscuration_ratio: float = 0.0) -> np.ndarray:
    """Closed-form coupling of a uniform (annular) pupil into a Gaussian mode, ρ(α, β).

    ρ = 2 [(exp(−β²α²) − exp(−β²))/β]² / (1 − α²) with β = R/W, α the obscuration ratio
    (Shaklan & Roddier 1988; Ruilier 1998; docs/physics.md §5).

    Parameters
    ----------
    beta : float or ndarray
        Pupil radius over mode radius in the pupil, β = R/W (dimensionless).
    obscuration_ratio : float
        Central obscuration diameter / pupil diameter α.

    Returns
    -------
    ndarray
        Coupling efficiency ρ (dimensionless), the shape of ``beta``.
    """
    beta = np.asarray(beta, dtype=float)
    a = obscuration_ratio
    return 2.0 * ((np.exp(-(beta**2) * a**2) - np.exp(-(beta**2))) / beta) ** 2 / (1.0 - a**2)


def optimal_mode_field_radius(wavelength_m: float, focal_length_m: float, pupil_radius_m: float) -> float:
    """ω0 maximising the coupling of a flat-top pupil: β_opt λ f / (π R) [m].

    Parameters
    ----------
    wavelength_m : float
        Wavelength λ [m].
    focal_length_m : float
        Focal length f of the injection optics [m].
    pupil_radius_m : float
        Exit-pupil radius R [m].

    Returns
    -------
    float
        Mode-field radius ω0 in the fibre [m].
    """
    return SHAKLAN_RODDIER_BETA_OPT * wavelength_m * focal_length_m / (np.pi * pupil_radius_m)


def coupling_amplitude(field: np.ndarray, x_m: np.ndarray, *, wavelength_m: float, focal_length_m: float,
                       mode_field_radius_m: float) -> np.ndarray:
    """Complex coupling amplitudes η = ∫ E Ψ dS for an untilted field.

    Parameters
    ----------
    field : ndarray, complex, shape (..., n, n)
        Unit-power field samples [m⁻¹] on the grid ``x_m`` (leading axes e.g. (pol, component)).
    x_m : ndarray, shape (n,)
        Grid coordinates, uniform (same for v and w) [m].
    wavelength_m : float
        Wavelength [m].
    focal_length_m : float
        Focal length of the injection optics [m].
    mode_field_radius_m : float
        LP01 mode-field radius in the fibre [m].

    Returns
    -------
    ndarray, complex, shape (...)
        η (dimensionless); coupling efficiency of a polarisation = Σ_component |η|².
    """
    dx = x_m[1] - x_m[0]
    psi = gaussian_mode(x_m, float(mode_radius_in_pupil(wavelength_m, focal_length_m, mode_field_radius_m)))
    return np.sum(field * psi, axis=(-2, -1)) * dx * dx


def coupling_map(field: np.ndarray, x_m: np.ndarray, tilt_grid_rad: np.ndarray, *, wavelength_m: float,
                 focal_length_m: float, mode_field_radius_m: float) -> np.ndarray:
    """Coupling amplitude η(θx, θy) on a grid of exit-pupil tilts.

    η(θ) = Σ_{v,w} E(v, w) Ψ(v, w) exp(i 2π (θx v + θy w)/λ) ΔvΔw, evaluated exactly as
    F_vᵀ (E Ψ) F_w with F[j, a] = exp(i 2π θ_a x_j / λ).

    Parameters
    ----------
    field : ndarray, complex, shape (..., n, n)
        Unit-power field samples [m⁻¹] on the grid ``x_m``.
    x_m : ndarray, shape (n,)
        Grid coordinates, uniform (same for v and w) [m].
    tilt_grid_rad : ndarray, shape (m,)
        Tilt samples (same for both axes) in the exit-pupil plane [rad].
    wavelength_m : float
        Wavelength [m].
    focal_length_m : float
        Focal length of the injection optics [m].
    mode_field_radius_m : float
        LP01 mode-field radius in the fibre [m].

    Returns
    -------
    ndarray, complex, shape (..., m, m)
        η[..., i_x, i_y].
    """
    dx = x_m[1] - x_m[0]
    psi = gaussian_mode(x_m, float(mode_radius_in_pupil(wavelength_m, focal_length_m, mode_field_radius_m)))
    f = np.exp(1j * 2.0 * np.pi * np.outer(x_m, tilt_grid_rad) / wavelength_m)  # (n, m)
    g = field * psi
    return np.einsum("ja,...jk,kb->...ab", f, g, f, optimize=True) * dx * dx


def interpolate_map(eta_map: np.ndarray, tilt_grid_rad: np.ndarray, tilt_x_rad: np.ndarray,
                    tilt_y_rad: np.ndarray) -> np.ndarray:
    """Cubic-spline interpolation of a complex coupling map at tilts (θx, θy).

    Parameters
    ----------
    eta_map : ndarray, complex, shape (m, m)
        Coupling amplitude on the tilt grid (:func:`coupling_map`).
    tilt_grid_rad : ndarray, shape (m,)
        The uniform tilt grid of ``eta_map`` [rad].
    tilt_x_rad : ndarray, shape (n_t,)
        Tilts along the first grid axis [rad].
    tilt_y_rad : ndarray, shape (n_t,)
        Tilts along the second grid axis [rad].

    Returns
    -------
    ndarray, complex, shape (n_t,)
        Interpolated coupling amplitude (dimensionless).
    """
    step = tilt_grid_rad[1] - tilt_grid_rad[0]
    coords = np.stack([(tilt_x_rad - tilt_grid_rad[0]) / step, (tilt_y_rad - tilt_grid_rad[0]) / step])
    if coords.min() < 0 or coords.max() > len(tilt_grid_rad) - 1:
        raise ValueError("tilt outside the coupling-map grid; enlarge the grid")
    re = ndimage.map_coordinates(eta_map.real, coords, order=3, mode="nearest")
    im = ndimage.map_coordinates(eta_map.imag, coords, order=3, mode="nearest")
    return re + 1j * im


def zernike_pupil_basis(noll_indices, x_m: np.ndarray, radius_m: float) -> np.ndarray:
    """Noll Zernike maps on the square pupil grid, shape (n_modes, n, n).

    ``Z_j(v/R, w/R)`` with the Zernike x axis along the first grid axis v and y along w (the axes of
    ``field[..., v, w]`` and of the tilt in :func:`coupling_map`), so a Z2 coefficient a [m rms] is the
    exit-pupil tilt θ_v = 2a/R. Unit rms over the disc of radius ``radius_m`` (Noll 1976; docs/physics.md
    §1.4); the polynomials are extrapolated outside it (edge cells of an anti-aliased pupil).

    Parameters
    ----------
    noll_indices : sequence of int
        Noll indices j (1..37).
    x_m : ndarray, shape (n,)
        Grid coordinates (same for v and w) [m].
    radius_m : float
        Normalisation radius, the exit-pupil radius [m].

    Returns
    -------
    ndarray, shape (n_modes, n, n)
        Dimensionless Zernike values; OPD [m] = Σ_j a_j Z_j with coefficients a_j [m rms].
    """
    from imod.optics.zernike import MAX_NOLL, zernike_basis

    noll = np.asarray(noll_indices)
    if noll.ndim != 1 or noll.size == 0 or not np.issubdtype(noll.dtype, np.integer) \
            or noll.min() < 1 or noll.max() > MAX_NOLL:
        raise ValueError(f"noll_indices = {noll_indices!r}: expected a non-empty sequence of integers in 1..{MAX_NOLL}")
    if not np.isfinite(radius_m) or radius_m <= 0:
        raise ValueError(f"radius_m = {radius_m}: expected a positive pupil radius [m]")
    x = np.asarray(x_m, dtype=float) / radius_m
    xv, xw = np.meshgrid(x, x, indexing="ij")
    b = zernike_basis(int(noll.max()), xv, xw)
    return np.moveaxis(b[..., noll - 1], -1, 0)


def _residual_inputs(residual_opd_m, space: tuple, n_t: int, *others):
    """Validated ``residual_opd_m`` of :func:`coupling_amplitude_series` / :func:`coupling_amplitude_nodes`: (maps
    (n_maps, *space), integer index k, fraction f) per time sample, or (None, None, None); ``space`` is (n, n)
    (grid) or (N,) (nodes)."""
    if residual_opd_m is None:
        return None, None, None
    if not isinstance(residual_opd_m, tuple | list) or len(residual_opd_m) != 2:
        raise ValueError("residual_opd_m must be the pair (maps (n_maps, ...), position (n_t,))")
    maps = np.asarray(residual_opd_m[0])
    pos = np.asarray(residual_opd_m[1], dtype=float)
    if maps.ndim != 1 + len(space) or maps.shape[1:] != tuple(space) or maps.shape[0] < 1:
        sp = ", ".join(map(str, space))
        raise ValueError(f"residual_opd_m maps have shape {maps.shape}; expected (n_maps, {sp})")
    inputs_given = any(o is not None for o in others)
    if pos.ndim != 1 or (inputs_given and pos.size != n_t):
        raise ValueError(f"residual_opd_m position has shape {pos.shape}; expected ({n_t},) like the other inputs")
    if pos.size and (pos.min() < 0 or pos.max() > maps.shape[0] - 1 or not np.all(np.isfinite(pos))):
        raise ValueError(f"residual_opd_m positions {pos.min()}..{pos.max()} outside the maps 0..{maps.shape[0] - 1}")
    k = np.minimum(np.floor(pos).astype(np.int64), maps.shape[0] - 1)
    return maps, k, pos - k


def _buf(work: dict | None, key: str, shape: tuple, dtype) -> np.ndarray:
    """A work array from ``work`` (created there once per key, shape and dtype), or a new one without it."""
    if work is None:
        return np.empty(shape, dtype=dtype)
    k = (key, shape, np.dtype(dtype).char)
    a = work.get(k)
    if a is None:
        a = work[k] = np.empty(shape, dtype=dtype)
    return a


def _cexp(phase, phase_scale, real, real_scale, single: bool = False, work: dict | None = None,
          tag: str = "x", inplace: bool = False) -> np.ndarray:
    """exp(i·phase_scale·phase + real_scale·real) for real arrays (either may be None), complex result.

    ``single``: evaluated in float32 (complex64 result) as cos/sin of the phase times a real exponential, which
    numpy vectorises (SIMD) about ten times faster than the float64 transcendentals or the complex exp.
    ``work``: reusable work arrays (the result is one of them, tagged ``tag``): memory already touched, not
    allocated and returned to the system per time chunk (page faults, costly on a virtual machine).
    ``inplace``: the scaled phase and real part overwrite ``phase`` and ``real`` (float32 inputs no longer needed:
    a smaller cache footprint, the same products)."""
    if single:
        shape = phase.shape if phase is not None else real.shape
        z = _buf(work, tag, shape, np.complex64)
        if phase is None:
            z.real[...] = np.exp(np.multiply(real, np.float32(real_scale), dtype=np.float32))
            z.imag[...] = 0.0
            return z
        own = inplace and phase.dtype == np.float32
        a = np.multiply(phase, np.float32(phase_scale), dtype=np.float32,
                        out=phase if own else _buf(work, "a", shape, np.float32))
        if real is None:
            np.cos(a, out=z.real)
            np.sin(a, out=z.imag)
            return z
        # cos·m and sin·m written once each into the interleaved result (same float32 products as scaling the
        # stored cos/sin, without the strided read-modify-write passes)
        own = inplace and real.dtype == np.float32
        m = np.multiply(real, np.float32(real_scale), dtype=np.float32,
                        out=real if own else _buf(work, "m", shape, np.float32))
        np.exp(m, out=m)
        c = np.cos(a, out=_buf(work, "c", shape, np.float32))
        np.multiply(c, m, out=z.real)
        np.sin(a, out=c)
        np.multiply(c, m, out=z.imag)
        return z
    if real is None:
        z = np.empty(phase.shape, dtype=complex)
        a = phase_scale * phase
        np.cos(a, out=z.real)
        np.sin(a, out=z.imag)
        return z
    if phase is None:
        return np.exp(real_scale * real).astype(complex)
    z = np.empty(phase.shape, dtype=complex)
    np.multiply(real, real_scale, out=z.real)
    np.multiply(phase, phase_scale, out=z.imag)
    return np.exp(z, out=z)


def _residual_chunk(rm: np.ndarray, k: np.ndarray, f: np.ndarray) -> np.ndarray:
    """Residual OPD (N, nt) of a time chunk, (1 − f) rm[k] + f rm[k + 1] per sample, from ``rm`` (n_maps, N).

    When the chunk spans few maps (dense sampling, the FSU), one GEMM maps (N × n_span)·(n_span × nt) with the
    two interpolation weights per column; otherwise (sparse samples spanning many maps) the two gathers."""
    k1 = np.minimum(k + 1, len(rm) - 1)
    lo, hi = int(k.min()), int(k1.max())
    if hi - lo + 1 <= 8:
        cols = np.arange(len(k))
        w = np.zeros((hi - lo + 1, len(k)), dtype=rm.dtype)
        w[k - lo, cols] = 1.0 - f
        w[k1 - lo, cols] += f
        return rm[lo:hi + 1].T @ w
    return rm[k].T * (1.0 - f)[None, :] + rm[k1].T * f[None, :]


def _phase_setup(ctx: dict, basis_m: np.ndarray, vw64: np.ndarray) -> dict:
    """Work arrays of :func:`_coupling_chunk_phase` (float32, one wavelength, modal OPD): the modal maps, residual
    maps and node coordinates pre-scaled to phase [rad] and to the shift exponent (-2 y / W^2 [m^-1]), the weights as
    the real matrix [Re w; Im w] (2 n_comp, N)."""
    s0, kappa = ctx["sigma"][0], ctx["kappa"]
    w = ctx["weights"][0].astype(complex)
    rm = ctx["rm"]
    v, u = vw64[:, 0], vw64[:, 1]
    poly = np.stack([np.ones_like(v), v, u, 0.5 * v * v, v * u, 0.5 * u * u])       # (6, N) [1, m, m, m2, ..]
    w6 = (poly[:, None, :] * w[None, :, :]).reshape(-1, w.shape[-1])                   # (6 n_comp, N)
    real = not np.any(w.imag)          # a real field (the FSU's): the imaginary rows are zero and left out
    return {"bt": np.ascontiguousarray((basis_m * (2.0 * np.pi * s0)).T, dtype=np.float32),
            "rm": None if rm is None else np.asarray(rm * np.float32(2.0 * np.pi * s0), dtype=np.float32),
            "vw": np.ascontiguousarray(vw64 * (-2.0 * kappa * s0**2), dtype=np.float32),
            "w2": np.ascontiguousarray(w.real if real else np.vstack([w.real, w.imag]), dtype=np.float32),
            "w12": np.ascontiguousarray(w6.real if real else np.vstack([w6.real, w6.imag]), dtype=np.float32),
            "real": real, "vmax": float(np.abs(v).max(initial=0.0)), "wmax": float(np.abs(u).max(initial=0.0))}


def _coupling_chunk_phase(ctx: dict, t0: int, t1: int) -> None:
    """:func:`_coupling_chunk` for float32, one wavelength and a modal OPD (the FSU's case), as real arrays.

    Per node and sample: the phase 2πσΦ (one GEMM of the pre-scaled modal maps, plus the pre-scaled residual),
    cos and sin written to contiguous arrays, each times the shift factor exp(−2 y·δ/W²) (one GEMM of the
    pre-scaled coordinates and an exp), and the overlap as real GEMMs [Re w; Im w]·cos and ·sin combined into
    η = (Re w cos − Im w sin) + i (Re w sin + Im w cos): the same products as the complex path without the
    interleaved complex work array.

    When the chunk's shift exponent m = −2(v δv + w δw)/W² is bounded by :data:`SHIFT_SERIES_MAX` on every node
    (|m| <= |α| max|v| + |β| max|w|, α = −2δv/W², β = −2δw/W²), exp(m) is its series 1 + m + m²/2, whose
    remainder |m|³/6 e^|m| <= 2.1e-8 is below float32 resolution (6e-8): the series' six node polynomials
    (1, v, w, v²/2, v w, w²/2) go into the weights (one GEMM of 6 × more rows) and their per-sample coefficients
    (1, α, β, α², α β, β²) are applied to the node sums, so the shift costs no work per node."""
    p, coef, tilt, shift, rows, out = ctx["phase1"], ctx["coef"], ctx["tilt"], ctx["shift"], ctx["rows"], ctx["out"]
    work = ctx["local"].__dict__.setdefault("work", {})        # this thread's work arrays
    shape = (ctx["n_nodes"], t1 - t0)
    c = coef[:, t0:t1] if tilt is None else np.vstack([coef[:, t0:t1], tilt[:, t0:t1]])
    phi = np.matmul(p["bt"], c, out=_buf(work, "phi", shape, np.float32))
    if p["rm"] is not None:
        phi += _residual_chunk(p["rm"], ctx["res_k"][t0:t1], ctx["res_f"][t0:t1])
    cs = np.cos(phi, out=_buf(work, "c", shape, np.float32))
    sn = np.sin(phi, out=phi)
    n = len(rows)
    series = None
    if shift is not None:
        scale = -2.0 * ctx["kappa"] * ctx["sigma"][0] ** 2
        al, be = scale * shift[0, t0:t1], scale * shift[1, t0:t1]
        if np.abs(al).max() * p["vmax"] + np.abs(be).max() * p["wmax"] <= SHIFT_SERIES_MAX:
            series = np.stack([np.ones_like(al), al, be, al * al, al * be, be * be])       # (6, nt)
        else:
            m = np.matmul(p["vw"], ctx["shift_f"][:, t0:t1], out=_buf(work, "m", shape, np.float32))
            np.exp(m, out=m)
            cs *= m
            sn *= m
    nr = 1 if p["real"] else 2
    if series is None:
        a = p["w2"] @ cs
        b = p["w2"] @ sn
    else:   # rows (real | imaginary part) x (polynomial k) x component, summed over k with the series weights
        a = np.einsum("rkcn,kn->rcn", (p["w12"] @ cs).reshape(nr, 6, n, -1), series).reshape(nr * n, -1)
        b = np.einsum("rkcn,kn->rcn", (p["w12"] @ sn).reshape(nr, 6, n, -1), series).reshape(nr * n, -1)
    if p["real"]:
        eta = a + 1j * b
    else:
        eta = (a[:n] - b[n:]) + 1j * (b[:n] + a[n:])
    if shift is not None:
        eta *= np.exp(-ctx["kappa"] * ctx["sigma"][0] ** 2 * (shift[0, t0:t1] ** 2 + shift[1, t0:t1] ** 2))[None, :]
    out[0, rows, t0:t1] = eta


def _coupling_chunk(ctx: dict, t0: int, t1: int) -> None:
    """Columns t0:t1 of :func:`coupling_amplitude_series` into ``ctx["out"]`` (one time chunk)."""
    if ctx.get("phase1") is not None:
        _coupling_chunk_phase(ctx, t0, t1)
        return
    basis, coef, cube, tilt, shift = ctx["basis"], ctx["coef"], ctx["cube"], ctx["tilt"], ctx["shift"]
    n_nodes, vw, rm, single, lam = ctx["n_nodes"], ctx["vw"], ctx["rm"], ctx["single"], ctx["lam"]
    sigma, uniform, kappa, weights, rows, out = (ctx["sigma"], ctx["uniform"], ctx["kappa"], ctx["weights"],
                                                 ctx["rows"], ctx["out"])
    basis_t, shift_f = ctx["basis_t"], ctx["shift_f"]
    work = ctx["local"].__dict__.setdefault("work", {})        # this thread's work arrays
    phi = None  # OPD + tilt path [m], (N, nt)
    if basis is not None:
        c = coef[:, t0:t1] if tilt is None else np.vstack([coef[:, t0:t1], tilt[:, t0:t1]])
        phi = np.matmul(basis_t, c, out=_buf(work, "phi", (n_nodes, t1 - t0), np.result_type(basis_t, c)))
    elif cube is not None:
        idx = ctx["cube_index"]                                  # grid cube (n_t, n, n): the pupil pixels
        phi = (cube[t0:t1] if idx is None else cube[t0:t1, idx[0], idx[1]]).T
        if tilt is not None:
            phi = phi + vw @ tilt[:, t0:t1]
    elif tilt is not None:
        phi = vw @ tilt[:, t0:t1]
    if rm is not None:
        k, f = ctx["res_k"][t0:t1], ctx["res_f"][t0:t1]         # rm: (n_maps, N) -> interpolated (N, nt)
        r = _residual_chunk(rm, k, f)
        phi = r if phi is None else phi + r
    ydot = s2 = None
    if shift is not None:
        sh = (shift_f if single else shift)[:, t0:t1]
        ydot = np.matmul(vw, sh, out=_buf(work, "ydot", (n_nodes, t1 - t0), np.result_type(vw, sh)))  # y·δ [m²]
        s2 = shift[0, t0:t1] ** 2 + shift[1, t0:t1] ** 2
    # per pixel and sample: exp(i 2πσ_k Φ − 2 κ σ_k² y·δ), κσ² = 1/W² (analytic Gaussian-mode shift)
    if phi is None and shift is None:
        for k in range(len(lam)):
            out[k, rows, t0:t1] = np.sum(weights[k], axis=1)[:, None]
        return
    if uniform:  # recurrence over uniformly spaced wavenumbers: X_{k+1} = X_k R_k, R_{k+1} = R_k Q
        ds = sigma[1] - sigma[0]
        xk = _cexp(phi, 2.0 * np.pi * sigma[0], ydot, -2.0 * kappa * sigma[0] ** 2, single, work, "x")
        rk = _cexp(phi, 2.0 * np.pi * ds, ydot, -2.0 * kappa * (sigma[1] ** 2 - sigma[0] ** 2), single, work, "r")
        qk = None if shift is None else _cexp(None, 0.0, ydot, -4.0 * kappa * ds**2, single, work, "q")
    for k in range(len(lam)):
        if not uniform:     # one wavelength: phi and ydot are not needed afterwards (overwritten)
            xk = _cexp(phi, 2.0 * np.pi * sigma[k], ydot, -2.0 * kappa * sigma[k] ** 2, single, work, "x",
                       inplace=len(lam) == 1 and rm is None and basis is not None)
        elif k > 0:
            np.multiply(xk, rk, out=xk)
            if qk is not None:
                np.multiply(rk, qk, out=rk)
        eta = weights[k] @ xk
        if shift is not None:
            eta *= np.exp(-kappa * sigma[k] ** 2 * s2)[None, :]
        out[k, rows, t0:t1] = eta


def _time_inputs(phase_opd_m, tilt_exit_rad, shift_m, space: tuple):
    """Validated time-dependent inputs of :func:`coupling_amplitude_series` (``space`` = (n, n), the grid) or
    :func:`coupling_amplitude_nodes` (``space`` = (N,), the nodes) and their common length n_t.

    Returns ``(basis, coef, cube, tilt, shift, n_t)``: the modal pair (or None), the OPD cube (or None), the tilt
    and shift as float arrays (or None) and the number of time samples (1 when all inputs are None).
    """
    lengths = {}
    basis = coef = cube = None
    sp = ", ".join(map(str, space))
    if phase_opd_m is not None:
        if isinstance(phase_opd_m, tuple | list):
            if len(phase_opd_m) != 2:
                raise ValueError(f"phase_opd_m is a sequence of length {len(phase_opd_m)}; expected the pair "
                                 f"(basis (n_modes, {sp}), coefficients (n_modes, n_t))")
            basis, coef = (np.asarray(a, dtype=float) for a in phase_opd_m)
            if basis.ndim != 1 + len(space) or basis.shape[1:] != tuple(space):
                raise ValueError(f"phase_opd_m basis has shape {basis.shape}; expected (n_modes, {sp})")
            if coef.ndim != 2 or coef.shape[0] != basis.shape[0]:
                raise ValueError(f"phase_opd_m coefficients have shape {coef.shape}; expected "
                                 f"({basis.shape[0]}, n_t) matching the basis")
            lengths["phase_opd_m"] = coef.shape[1]
        else:
            cube = np.asarray(phase_opd_m, dtype=float)
            if cube.ndim != 1 + len(space) or cube.shape[1:] != tuple(space):
                raise ValueError(f"phase_opd_m has shape {cube.shape}; expected (n_t, {sp}) or a "
                                 "(basis, coefficients) pair")
            lengths["phase_opd_m"] = cube.shape[0]
    for name, arr in (("tilt_exit_rad", tilt_exit_rad), ("shift_m", shift_m)):
        if arr is not None:
            arr = np.asarray(arr)
            if arr.ndim != 2 or arr.shape[0] != 2:
                raise ValueError(f"{name} has shape {arr.shape}; expected (2, n_t)")
            lengths[name] = arr.shape[1]
    if len(set(lengths.values())) > 1:
        raise ValueError(f"time-sample counts differ between the inputs: {lengths}; expected one n_t")
    n_t = next(iter(lengths.values())) if lengths else 1
    tilt = None if tilt_exit_rad is None else np.asarray(tilt_exit_rad, dtype=float)
    shift = None if shift_m is None else np.asarray(shift_m, dtype=float)
    return basis, coef, cube, tilt, shift, n_t


def _wavelengths(wavelength_m, chunk_elements: int) -> np.ndarray:
    """Validated wavelength(s) as a 1-D array [m] (and a positive ``chunk_elements``)."""
    lam = np.atleast_1d(np.asarray(wavelength_m, dtype=float))
    if lam.ndim != 1 or not np.all(np.isfinite(lam)) or np.any(lam <= 0):
        raise ValueError(f"wavelength_m = {wavelength_m!r}: expected a positive float or 1-D array [m]")
    if chunk_elements < 1:
        raise ValueError(f"chunk_elements = {chunk_elements}: expected a positive integer")
    return lam


def coupling_amplitude_series(field: np.ndarray, x_m: np.ndarray, *, wavelength_m, focal_length_m: float,
                              mode_field_radius_m: float, phase_opd_m=None, tilt_exit_rad: np.ndarray | None = None,
                              shift_m: np.ndarray | None = None, chunk_elements: int = 2**17,
                              residual_opd_m=None, single_precision: bool = False,
                              threads: int | None = None) -> np.ndarray:
    """Exact coupling amplitude of an aberrated, tilted, laterally shifted pupil field, per time sample.

    η(t) = Σ_{v,w} E(y) exp(i 2π/λ [Δφ(y, t) + θ(t)·y]) Ψ(y + δ(t)) ΔvΔw, y = (v, w),

    the overlap integral of :func:`coupling_amplitude` (same normalisation: ρ = Σ_component |η|² is the
    coupling efficiency of a unit-power polarisation) with the OPD map Δφ, the exit-pupil tilt θ and the
    lateral pupil shift δ. The pupil (field, aberration and tilt) moves by +δ relative to the fibre mode,
    which is the same as moving the Gaussian mode by −δ in pupil coordinates; for the Gaussian this is
    exact and analytic, Ψ(y + δ) = Ψ(y) exp(−(2 y·δ + |δ|²)/W²), so no field resampling is needed. The
    tilt phase is referenced to the pupil centre (it moves with the beam): the shift adds no piston
    (assumption: the piston of the beam is its pupil-mean OPD).

    The grid's non-zero pixels are the nodes of :func:`coupling_amplitude_nodes` (weight ΔvΔw each), which
    evaluates the sum; see there for the cost.

    Parameters
    ----------
    field : ndarray, complex, shape (..., n, n)
        Unit-power field samples [m⁻¹] on the grid ``x_m`` (leading axes e.g. (pol, component)).
    x_m : ndarray, shape (n,)
        Grid coordinates, uniform (same for v and w) [m].
    wavelength_m : float or ndarray, shape (n_lambda,)
        Wavelength(s) [m].
    focal_length_m : float
        Injection focal length f [m].
    mode_field_radius_m : float
        LP01 mode-field radius ω0 [m] (mode radius in the pupil W = λf/(πω0)).
    phase_opd_m : ndarray, shape (n_t, n, n), or tuple (basis, coefficients), optional
        OPD Δφ [m]: either maps per time sample, or a modal pair ``basis`` (n_modes, n, n) (dimensionless,
        e.g. :func:`zernike_pupil_basis`) with ``coefficients`` (n_modes, n_t) [m]. None: no aberration.
    tilt_exit_rad : ndarray, shape (2, n_t), optional
        Wavefront tilt (θ_v, θ_w) in the exit-pupil plane [rad], phase exp(i 2π θ·y/λ) as in
        :func:`coupling_map`.
    shift_m : ndarray, shape (2, n_t), optional
        Lateral shift (δv, δw) of the pupil relative to the fibre-mode axis [m].
    chunk_elements : int
        Pixels × time samples processed at once (memory ≈ 16 bytes × this, several arrays).
    residual_opd_m : tuple (maps, position), optional
        OPD added to Δφ [m], linearly interpolated in time between maps: ``maps`` (n_maps, n, n) and
        ``position`` (n_t,) fractional map index, Δφ += (1 − f) maps[k] + f maps[k + 1] with k = ⌊position⌋
        (the phase-screen residual beyond the modes, :meth:`imod.atmosphere.phasescreen.ScreenResidual.sample`).
        Cost: two multiply-adds per pixel and sample (a GEMM with the few maps a time chunk spans).
    single_precision : bool
        Evaluate the exponentials and the pixel sum in float32 / complex64 (the OPD map itself stays float64):
        about 10 times faster (SIMD cos/sin/exp); the coupling efficiency |η|² agrees with the float64 result
        to ~1e-6 relative (tested, ``tests/unit/test_control_injection_residual.py``). Default False (float64,
        the VINCI path); the result is complex128 either way.
    threads : int, optional
        Worker threads over the time chunks (None: :data:`COUPLING_THREADS`; 1: the serial loop). The chunks
        are independent and computed by the same operations, so the result does not depend on it.

    Returns
    -------
    ndarray, complex, shape (..., n_t) or (n_lambda, ..., n_t)
        η (dimensionless); the leading wavelength axis is present when ``wavelength_m`` is an array.
        n_t = 1 when all of ``phase_opd_m``, ``tilt_exit_rad``, ``shift_m`` are None.
    """
    field = np.asarray(field)
    x_m = np.asarray(x_m, dtype=float)
    n = len(x_m)
    if field.ndim < 2 or field.shape[-2:] != (n, n):
        raise ValueError(f"field has shape {field.shape}; expected (..., {n}, {n}) on the grid x_m of length {n}")
    lam = _wavelengths(wavelength_m, chunk_elements)
    basis, coef, cube, tilt, shift, n_t = _time_inputs(phase_opd_m, tilt_exit_rad, shift_m, (n, n))
    res = _residual_inputs(residual_opd_m, (n, n), n_t, phase_opd_m, tilt_exit_rad, shift_m)
    if res[0] is not None and phase_opd_m is None and tilt_exit_rad is None and shift_m is None:
        n_t = len(res[1])
    # the masked pupil pixels are the nodes, each of weight dv dw
    f2 = field.reshape(-1, n, n)
    iv, iw = np.nonzero(np.any(f2 != 0, axis=0))
    dx = x_m[1] - x_m[0]
    nodes = dict(field=f2[:, iv, iw], v=x_m[iv], w=x_m[iw], area=np.full(len(iv), dx * dx),
                 basis=None if basis is None else basis[:, iv, iw], cube=cube, cube_index=(iv, iw),
                 residual=None if res[0] is None else (res[0][:, iv, iw], res[1], res[2]))
    out = _coupling_nodes(nodes, lam, n_t, coef=coef, tilt=tilt, shift=shift, focal_length_m=focal_length_m,
                          mode_field_radius_m=mode_field_radius_m, chunk_elements=chunk_elements,
                          single_precision=single_precision, threads=threads)
    out = out.reshape(lam.shape + field.shape[:-2] + (n_t,))
    return out[0] if np.ndim(wavelength_m) == 0 else out


def coupling_amplitude_nodes(field: np.ndarray, v_m: np.ndarray, w_m: np.ndarray, area_m2: np.ndarray, *,
                             wavelength_m, focal_length_m: float, mode_field_radius_m: float, phase_opd_m=None,
                             tilt_exit_rad: np.ndarray | None = None, shift_m: np.ndarray | None = None,
                             chunk_elements: int = 2**17, residual_opd_m=None, single_precision: bool = False,
                             threads: int | None = None) -> np.ndarray:
    """The overlap integral of :func:`coupling_amplitude_series` by a quadrature rule on pupil nodes.

    η(t) = Σ_p a_p E_p exp(i 2π/λ [Δφ_p(t) + θ(t)·y_p]) Ψ(y_p + δ(t)), y_p = (v_p, w_p), a_p the node weights
    (areas), e.g. :func:`polar_pupil_nodes` (a product Gauss rule on the annulus) or the grid pixels (what
    :func:`coupling_amplitude_series` passes). Unit power of the field means Σ_p a_p |E_p|² = 1.

    Cost: on the N nodes where the field is non-zero, the OPD (and tilt) map of a time chunk is one GEMM
    (N × modes)·(modes × times); per time sample and node, two complex exponentials when the wavelengths are
    uniform in wavenumber (exp(i2πσ₀Δφ) and the step exp(i2πΔσΔφ), then products), one per wavelength
    otherwise (float32: a cos, a sin and, with a shift, an exp); the sum over nodes is a GEMM
    (components × N)·(N × times).

    Parameters
    ----------
    field : ndarray, complex, shape (..., N)
        Unit-power field at the nodes [m⁻¹].
    v_m, w_m : ndarray, shape (N,)
        Node coordinates [m] (v: first pupil axis, w: second).
    area_m2 : ndarray, shape (N,)
        Quadrature weight of each node [m²].
    wavelength_m, focal_length_m, mode_field_radius_m
        As :func:`coupling_amplitude_series`.
    phase_opd_m : ndarray, shape (n_t, N), or tuple (basis (n_modes, N), coefficients (n_modes, n_t)), optional
        OPD Δφ [m] at the nodes (maps per sample or a modal pair).
    tilt_exit_rad, shift_m, chunk_elements
        As :func:`coupling_amplitude_series`.
    residual_opd_m : tuple (maps (n_maps, N), position (n_t,)), optional
        OPD added to Δφ [m], linear in time between maps (as :func:`coupling_amplitude_series`).
    single_precision, threads
        As :func:`coupling_amplitude_series`.

    Returns
    -------
    ndarray, complex, shape (..., n_t) or (n_lambda, ..., n_t)
        η (dimensionless), as :func:`coupling_amplitude_series`.
    """
    field = np.asarray(field)
    v_m, w_m, area_m2 = (np.asarray(a, dtype=float) for a in (v_m, w_m, area_m2))
    n = len(v_m)
    if v_m.ndim != 1 or w_m.shape != (n,) or area_m2.shape != (n,) or field.ndim < 1 or field.shape[-1] != n:
        raise ValueError(f"nodes: v_m {v_m.shape}, w_m {w_m.shape}, area_m2 {area_m2.shape}, field {field.shape}; "
                         "expected (N,), (N,), (N,), (..., N)")
    lam = _wavelengths(wavelength_m, chunk_elements)
    basis, coef, cube, tilt, shift, n_t = _time_inputs(phase_opd_m, tilt_exit_rad, shift_m, (n,))
    res = _residual_inputs(residual_opd_m, (n,), n_t, phase_opd_m, tilt_exit_rad, shift_m)
    if res[0] is not None and phase_opd_m is None and tilt_exit_rad is None and shift_m is None:
        n_t = len(res[1])
    f2 = field.reshape(-1, n)
    keep = np.flatnonzero(np.any(f2 != 0, axis=0))
    nodes = dict(field=f2[:, keep], v=v_m[keep], w=w_m[keep], area=area_m2[keep],
                 basis=None if basis is None else basis[:, keep], cube=None if cube is None else cube[:, keep],
                 cube_index=None, residual=None if res[0] is None else (res[0][:, keep], res[1], res[2]))
    out = _coupling_nodes(nodes, lam, n_t, coef=coef, tilt=tilt, shift=shift, focal_length_m=focal_length_m,
                          mode_field_radius_m=mode_field_radius_m, chunk_elements=chunk_elements,
                          single_precision=single_precision, threads=threads)
    out = out.reshape(lam.shape + field.shape[:-1] + (n_t,))
    return out[0] if np.ndim(wavelength_m) == 0 else out


def _coupling_nodes(nodes: dict, lam: np.ndarray, n_t: int, *, coef, tilt, shift, focal_length_m: float,
                    mode_field_radius_m: float, chunk_elements: int, single_precision: bool,
                    threads: int | None) -> np.ndarray:
    """η (n_lambda, n_comp, n_t) on validated nodes (``nodes``: field (n_comp, N), v, w, area (N,), basis
    (n_modes, N) or None, cube and its grid index, residual (maps (n_maps, N), k, f) or None)."""
    fm_all, v, w = nodes["field"], nodes["v"], nodes["w"]
    rows = np.flatnonzero(np.any(fm_all != 0, axis=1))
    fm = fm_all[rows]
    radius_w = np.asarray(mode_radius_in_pupil(lam, focal_length_m, mode_field_radius_m), dtype=float)
    r2 = v**2 + w**2
    weights = [fm * (np.sqrt(2.0 / np.pi) / wr * np.exp(-r2 / wr**2) * nodes["area"]) for wr in radius_w]
    single = bool(single_precision)
    if single:
        weights = [wk.astype(np.complex64) for wk in weights]
    sigma = 1.0 / lam
    uniform = len(lam) > 1 and np.allclose(np.diff(sigma), sigma[1] - sigma[0], rtol=1e-9, atol=0.0)
    basis, basis_t, basis_m = nodes["basis"], None, None
    if basis is not None:
        basis_m = basis if tilt is None else np.vstack([basis, v[None, :], w[None, :]])   # tilt: maps v, w
        basis_t = basis_m.T  # (N, n_modes)
        if single:
            basis_t = np.ascontiguousarray(basis_t, dtype=np.float32)
            coef = coef.astype(np.float32)
            if tilt is not None:
                tilt = tilt.astype(np.float32)
    out = np.zeros((len(lam), fm_all.shape[0], n_t), dtype=complex)
    vw = np.stack([v, w], axis=1)  # (N, 2) node coordinates [m]
    shift_f = None
    if single:  # the OPD and y·δ maps in float32 too (relative precision 6e-8 of each term)
        vw = vw.astype(np.float32)
        shift_f = None if shift is None else shift.astype(np.float32)
    res = nodes["residual"]
    rm = None if res is None else np.asarray(res[0], dtype=np.float32 if single else float)
    kappa = (np.pi * mode_field_radius_m / focal_length_m) ** 2  # dimensionless: 1/W² = κ σ² [m⁻²]
    step = max(1, int(chunk_elements) // max(len(v), 1))
    ctx = dict(basis=basis, coef=coef, cube=nodes["cube"], cube_index=nodes["cube_index"], tilt=tilt, shift=shift,
               n_nodes=len(v), vw=vw, rm=rm, res_k=None if res is None else res[1],
               res_f=None if res is None else res[2], basis_t=basis_t, shift_f=shift_f, single=single, lam=lam,
               sigma=sigma, uniform=uniform, kappa=kappa, weights=weights, rows=rows, out=out,
               local=threading.local())
    if single and len(lam) == 1 and basis_m is not None and len(rows):
        ctx["phase1"] = _phase_setup(ctx, basis_m, np.stack([v, w], axis=1))
    starts = list(range(0, n_t if len(rows) else 0, step))
    workers = min(len(starts), COUPLING_THREADS if threads is None else max(1, int(threads)))
    if workers > 1:
        # the chunks are independent (each writes its own columns of out) and numpy releases the GIL in the
        # GEMMs and the transcendentals: the same operations on each chunk, so the same result as one thread
        from concurrent.futures import ThreadPoolExecutor

        with ThreadPoolExecutor(workers) as pool:
            list(pool.map(lambda t0: _coupling_chunk(ctx, t0, min(t0 + step, n_t)), starts))
    else:
        for t0 in starts:
            _coupling_chunk(ctx, t0, min(t0 + step, n_t))
    return out


def polar_pupil_nodes(radius_m: float, obscuration_ratio: float = 0.0, n_radial: int = 12,
                      n_azimuthal: int = 36) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Product quadrature of the annulus ε R <= r <= R: Gauss–Legendre in r (weight r dr), midpoint in θ.

    ∫∫ f dS ≈ Σ_p a_p f(v_p, w_p) with r_i the ``n_radial`` Gauss–Legendre nodes on [εR, R], θ_j = (j + ½) 2π /
    ``n_azimuthal``, a_p = g_i r_i (R − εR)/2 · 2π/n_azimuthal. Exact for f = r^k cos(mθ) with k <= 2 n_radial − 2
    and |m| < n_azimuthal (so Σ a_p is the annulus area to rounding); for the smooth integrand of the coupling
    overlap (a Gaussian mode times exp(i 2π Δφ/λ)) it converges spectrally, unlike a pixel grid whose staircase
    edge limits it to ~1e-2 (docs/physics.md §5, ``tests/unit/test_fiber_polar.py``).

    Parameters
    ----------
    radius_m : float
        Pupil radius R [m].
    obscuration_ratio : float
        ε, central obscuration diameter / pupil diameter, in [0, 1).
    n_radial, n_azimuthal : int
        Nodes in r and θ (>= 1, >= 3).

    Returns
    -------
    v_m, w_m : ndarray, shape (n_radial * n_azimuthal,)
        Node coordinates [m] (radius-major).
    area_m2 : ndarray, shape (n_radial * n_azimuthal,)
        Node weights [m²].
    """
    if not (np.isfinite(radius_m) and radius_m > 0) or not 0.0 <= obscuration_ratio < 1.0:
        raise ValueError(f"radius_m = {radius_m!r}, obscuration_ratio = {obscuration_ratio!r}: expected R > 0 [m] "
                         "and 0 <= ratio < 1")
    if int(n_radial) < 1 or int(n_azimuthal) < 3:
        raise ValueError(f"n_radial = {n_radial!r}, n_azimuthal = {n_azimuthal!r}: expected >= 1 and >= 3")
    g, gw = np.polynomial.legendre.leggauss(int(n_radial))
    r0 = obscuration_ratio * radius_m
    half = 0.5 * (radius_m - r0)
    r = r0 + (g + 1.0) * half
    th = (np.arange(int(n_azimuthal)) + 0.5) * (2.0 * np.pi / int(n_azimuthal))
    area = np.repeat(gw * half * r * (2.0 * np.pi / int(n_azimuthal)), int(n_azimuthal))
    return (r[:, None] * np.cos(th)[None, :]).ravel(), (r[:, None] * np.sin(th)[None, :]).ravel(), area
