"""Model reduction with every step recorded, and the quality checks of a reduced plant.

Steps (``reduce_plant``): (1) manual removal of listed modes; (2) effective-modal-mass table and, optionally,
keeping the lowest modes until a cumulative fraction is reached in every direction; (3) balanced truncation
(square-root method, SLICOT AB09AD via python-control ``balred``; ``matchdc`` = singular-perturbation
approximation, which keeps the static gain: the optional DC correction) of the *elastic* part, after splitting
off rigid-body/integrator modes (ω < ``rigid_frequency_hz``), which are kept unchanged. Input and output
scalings (typical input rms, output units) are applied before balancing and undone after, and recorded.
The truncation error bound ‖G − G_r‖∞ ≤ 2 Σ σ_truncated holds for the scaled elastic part (Glover 1984;
Enns 1984; also for SPA, Liu & Anderson 1989).
"""

from __future__ import annotations

import control as ct
import numpy as np

from imod.progress import Progress


def freqresp(A, B, C, D, f_hz) -> np.ndarray:
    """Frequency response G(j2πf) (n_f, n_out, n_in) of a continuous system via eigen-decomposition of A."""
    lam, V = np.linalg.eig(A)
    Bm = np.linalg.solve(V, B)
    Cm = C @ V
    s = 2j * np.pi * np.asarray(f_hz, float)
    out = np.empty((s.size, C.shape[0], B.shape[1]), complex)
    for i, si in enumerate(s):
        out[i] = (Cm / (si - lam)) @ Bm + D
    return out


def modal_freqresp(frequency_hz, damping, Bq, Cq, f_hz) -> np.ndarray:
    """Frequency response of the modal displacement plant, Σ_j c_j b_jᵀ / (ω_j² − ω² + 2iζω_jω)."""
    w = 2 * np.pi * np.asarray(frequency_hz)
    z = np.broadcast_to(np.asarray(damping, float), w.shape)
    om = 2 * np.pi * np.asarray(f_hz)[:, None]
    h = 1.0 / (w**2 - om**2 + 2j * z * w * om)                   # (n_f, n_modes)
    return np.einsum("pj,fj,jm->fpm", Cq, h, Bq)


def frequency_grid(frequency_hz, *, f_min_hz: float = 0.05, f_max_hz: float | None = None,
                   n: int = 3000) -> np.ndarray:
    """Log grid with the natural frequencies and their half-power points inserted (peaks are not missed)."""
    fn = np.asarray(frequency_hz)
    fn = fn[fn > 0]
    f_max = f_max_hz or 1.5 * fn.max()
    g = np.geomspace(f_min_hz, f_max, n)
    return np.unique(np.concatenate([g, fn[fn < f_max], fn[fn < f_max] * 0.999, fn[fn < f_max] * 1.001]))


def hinf_on_grid(G: np.ndarray) -> tuple[float, int]:
    """max_f σ_max(G(f)) and the grid index where it occurs."""
    sv = np.linalg.svd(G, compute_uv=False)[:, 0]
    k = int(np.argmax(sv))
    return float(sv[k]), k


def output_psd(G: np.ndarray, input_psd: np.ndarray) -> np.ndarray:
    """Output PSDs (n_f, n_out) of independent inputs with PSDs (n_f, n_in): Σ_k |G_ik|² S_k."""
    return np.einsum("fpm,fm->fp", np.abs(G) ** 2, input_psd)


def rms_from_psd(f_hz, psd) -> np.ndarray:
    """rms = sqrt(∫ S df) by the trapezoidal rule along axis 0."""
    return np.sqrt(np.trapezoid(psd, f_hz, axis=0))


def balanced_truncation(A, B, C, D, *, order: int | None = None, error_bound_relative: float | None = None,
                        dc_correction: bool = False, rigid_frequency_hz: float = 1e-3) -> dict:
    """Balanced truncation of the elastic part, rigid-body/integrator modes split off and kept.

    Parameters
    ----------
    A, B, C, D : arrays of the (already scaled) continuous system
    order : int, optional
        States kept in the elastic part; if None, the smallest order with 2Σσ_trunc ≤
        ``error_bound_relative`` × σ_1 (the H∞ bound relative to the largest Hankel singular value).
    error_bound_relative : float, optional
        Relative H∞ error bound that chooses the order when ``order`` is None.
    dc_correction : bool
        Singular-perturbation approximation (static gain preserved) instead of plain truncation.
    rigid_frequency_hz : float
        Eigenvalues with |λ| < 2π × this are rigid-body/integrator modes: kept, not reduced.

    Returns
    -------
    dict with ``A, B, C, D`` (reduced), ``hsv`` (Hankel singular values of the elastic part),
    ``order_elastic``, ``n_rigid``, ``error_bound`` (2 Σ σ_truncated), ``method``.
    """
    lam, V = np.linalg.eig(A)
    rigid = np.abs(lam) < 2 * np.pi * rigid_frequency_hz
    if rigid.any():
        # real invariant subspaces: modal blocks (q, qdot) are uncoupled, so select states by block
        n = A.shape[0]
        blocks = [slice(i, i + 2) for i in range(0, n, 2)]
        rigid_states = np.zeros(n, bool)
        for s in blocks:
            w = np.linalg.eigvals(A[s, s])
            if np.all(np.abs(w) < 2 * np.pi * rigid_frequency_hz):
                rigid_states[s] = True
        off = A[np.ix_(rigid_states, ~rigid_states)], A[np.ix_(~rigid_states, rigid_states)]
        if any(np.any(o) for o in off):
            raise ValueError("rigid-body modes are coupled to elastic states; give a modal (block-diagonal) plant")
    else:
        rigid_states = np.zeros(A.shape[0], bool)
    e = ~rigid_states
    progress = Progress("balanced truncation", steps=["Hankel singular values", "balred"])
    progress.begin("Hankel singular values", f"{int(e.sum())} elastic states ({int(rigid_states.sum())} rigid kept), "
                                             f"{B.shape[1]} inputs, {C.shape[0]} outputs")
    sys_e = ct.ss(A[np.ix_(e, e)], B[e], C[:, e], np.zeros_like(D))
    hsv = np.sort(np.real(np.asarray(ct.hankel_singular_values(sys_e))))[::-1]
    if order is None:
        tail = 2 * np.cumsum(hsv[::-1])[::-1]                    # tail[k] = 2 Σ_{i ≥ k} σ_i
        ok = np.flatnonzero(np.r_[tail, 0.0] <= (error_bound_relative or 0.0) * hsv[0])
        order = int(ok[0])
    order = int(min(max(order, 1), hsv.size))
    progress.begin("balred", f"order {order} of {hsv.size}, {'matchdc' if dc_correction else 'truncate'}")
    red = ct.balred(sys_e, order, method="matchdc" if dc_correction else "truncate")
    progress.finish()
    Ar, Br, Cr, Dr = (np.asarray(x) for x in (red.A, red.B, red.C, red.D))
    nr = int(rigid_states.sum())
    if nr:
        Ar = np.block([[A[np.ix_(rigid_states, rigid_states)], np.zeros((nr, Ar.shape[0]))],
                       [np.zeros((Ar.shape[0], nr)), Ar]])
        Br = np.vstack([B[rigid_states], Br])
        Cr = np.hstack([C[:, rigid_states], Cr])
    return {"A": Ar, "B": Br, "C": Cr, "D": D + Dr, "hsv": hsv, "order_elastic": order, "n_rigid": nr,
            "error_bound": float(2 * hsv[order:].sum()), "method": "matchdc" if dc_correction else "truncate"}


def select_modes(frequency_hz, cumulative_fraction, *, remove_modes=(), max_frequency_hz=None,
                 effective_mass_target=None) -> tuple[np.ndarray, dict]:
    """Boolean mask of the modes kept by the manual and effective-mass steps, and the record of each step.

    Parameters
    ----------
    frequency_hz : array_like, shape (n_modes,)
        Natural frequencies [Hz].
    cumulative_fraction : array_like, shape (n_modes, 3), or None
        Cumulative effective-mass fraction in x, y, z (None: the effective-mass step is skipped).
    remove_modes : sequence of int
        1-based mode numbers removed manually.
    max_frequency_hz : float, optional
        Drop modes above [Hz] (None: keep).
    effective_mass_target : float, optional
        Keep the lowest modes until the cumulative effective mass fraction reaches the target in every direction
        (all modes if never reached; None: off).

    Returns
    -------
    keep : ndarray of bool, shape (n_modes,)
    record : dict
        The steps applied and their results (stored in ``plant_reduced.nc`` attr ``reduction_steps``).
    """
    n = len(frequency_hz)
    keep = np.ones(n, bool)
    bad = [m for m in remove_modes if not 1 <= m <= n]
    if bad:
        raise ValueError(f"structure.reduction.remove_modes: modes {bad} do not exist (1..{n})")
    keep[np.asarray(list(remove_modes), int) - 1] = False
    rec = {"removed_manually": list(remove_modes)}
    if max_frequency_hz is not None:
        keep &= np.asarray(frequency_hz) <= max_frequency_hz
        rec["max_frequency_hz"] = max_frequency_hz
    if effective_mass_target is not None and cumulative_fraction is not None:
        reached = np.all(np.asarray(cumulative_fraction) >= effective_mass_target, axis=1)
        n_keep = int(np.argmax(reached)) + 1 if reached.any() else n
        keep[n_keep:] = False
        rec["effective_mass_target"] = effective_mass_target
        rec["effective_mass_target_reached"] = bool(reached.any())
        rec["effective_mass_modes"] = n_keep
    rec["n_modes_kept"] = int(keep.sum())
    return keep, rec
