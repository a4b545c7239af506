"""Fast simulation of discrete linear systems in modal form, zero initial state.

x[k+1] = Ad x[k] + Bd u[k],  y[k] = C x[k] + D u[k],  x[0] = 0.

Modal form. A dense Ad is first brought to real modal form, Ad = T diag(A_j) T⁻¹ with A_j = [[a, b], [−b, a]]
per complex pair λ = a ± ib (columns Re v, Im v of T) or 1×1 blocks for real λ; the SMI plants are already
block-diagonal (2×2 ZOH blocks), and each of their blocks with a complex pair is brought to the same
rotation–scaling form by a 2×2 similarity. A rotation block acts on the complex coordinate ζ = x₀ + i x₁ as
multiplication by μ = a − ib, so these modes (and real 1×1 modes, padded by a dummy state) are complex scalars.
Blocks with a real (possibly defective, e.g. rigid-body) eigenvalue pair stay general real 2×2 blocks.

Lifting. The time axis is cut into chunks of L samples (Khargonekar–Poolla–Tannenbaum lifting):

    s_{c+1} = A^L s_c + E_c,   E_c = R u_c,     R = [A^(L−1) B, …, A B, B]
    y_c     = [O  T] [s_c; u_c],                O = [C; C A; …; C A^(L−1)],  T = lower block-Toeplitz of D, C A^k B

with u_c, y_c the stacked inputs/outputs of chunk c and s_c the state at its start. Everything is stored time-major
(one row per chunk: [state at the chunk start | the chunk's inputs]), so E = U Rᵀ and Y = [S U] [O T]ᵀ are
float64 GEMMs over many chunks (and all batch members) at once with D folded into the second, and Y reshapes for
free into time-major (N, p) outputs; ``simulate`` returns their transposed *view* (Fortran order), which saves a
transposing copy as large as the output. Identically-zero outputs are not computed.

Chunk-boundary recursion. In modal coordinates s_{c+1} = μ^L s_c + E_c is elementwise. The chunks are processed in
panels of P chunks whose work arrays stay in the L2 cache. Within a panel the recursion is one rescaled cumulative
sum, s_k = μ^(Lk) (z + Σ_{l<k} μ^(−L(l+1)) E_l), z the state at the panel start; its rounding error is that of the
sequential recursion (the partial sums are multiplied back by μ^(Lk) before they are used), and P is limited so
that |μ|^(−LP) stays below 10^200. Modes that decay below 2^−56 within a few chunks (|μ^L| tiny, e.g. the fast
real pole a balanced truncation with DC matching leaves) are instead an exact-to-rounding FIR over the previous
chunks' E; general 2×2 blocks are scanned once for the whole record beforehand.

Cost per sample ≈ 2 p (n + L m) + 2 n m + O(n) flops (the output GEMM dominates; its floor is 2 p n) against
the O(n²) per-sample recursion of ``scipy.signal.dlsim`` and ``control.forced_response``; outputs equal those to
rounding (tests: rel. 1e-9). The modal transform refuses near-defective dense Ad (condition number > 1e8).
"""

from __future__ import annotations

import os
import threading

import numpy as np
import scipy.linalg as sla

__all__ = ["ModalSimulator", "real_modal_form", "simulate"]

DEFAULT_CHUNK = 8       # samples; chosen by measurement (tests/benchmarks/bench_structure.py, 133- and 600-state UT)
QMAX_FIR = 8            # fast modes whose chunk multiplier falls below 2^-56 within this many chunks: FIR taps
PANEL_ROWS = 384        # chunk rows (all batch members) per panel: work arrays near the L2 size (measured)
PANEL_MIN_CHUNKS = 128  # but at least this many chunks per panel (batches: fewer, larger panels; measured)
PREROLL_CHUNK = 64      # samples per coarse chunk when only the state after a discarded preroll is needed
RANGE_DECADES = 200.0   # largest |mu|^-P in the rescaled panel scan, decades (float64 overflows at ~308)


#: default worker threads for the output stage (the GEMMs of independent panels) when ``simulate`` is not given
#: ``threads``: 1 (a pipeline job gets the cores its rule declares and passes them down), or ``IMOD_OUTPUT_THREADS``
OUTPUT_THREADS = int(os.environ.get("IMOD_OUTPUT_THREADS", 1))


def _blocks(Ad: np.ndarray) -> list[slice] | None:
    """Diagonal blocks of size 1 or 2 if Ad is block-diagonal with such blocks, else None."""
    n = Ad.shape[0]
    nz = Ad != 0
    if n > 1 and np.any(np.triu(nz, 2) | np.tril(nz, -2)):      # fast exit for dense Ad
        return None
    out, i = [], 0
    while i < n:
        size = 2 if i + 1 < n and (nz[i, i + 1] or nz[i + 1, i]) else 1
        out.append(slice(i, i + size))
        i += size
    mask = np.zeros_like(nz)
    for s in out:
        mask[s, s] = True
    return out if not np.any(nz & ~mask) else None


def real_modal_form(Ad, Bd, C, *, max_condition: float = 1e8):
    """Real modal form of (Ad, Bd, C).

    Parameters
    ----------
    Ad : (n, n) array
        Discrete state matrix (diagonalisable).
    Bd : (n, m) array
    C : (p, n) array
    max_condition : float
        Largest accepted condition number of the modal transform T (LAPACK 1-norm estimate, ``dgecon``).

    Returns
    -------
    Am : (n, n) array
        Block-diagonal: [[a, b], [−b, a]] per complex pair a ± ib (b > 0, sorted by decreasing b), then 1×1 blocks
        for real eigenvalues.
    Bm : (n, m) array
        T⁻¹ Bd.
    Cm : (p, n) array
        C T.
    """
    Ad, Bd, C = (np.asarray(x, float) for x in (Ad, Bd, C))
    lam, V = np.linalg.eig(Ad)
    n = lam.size
    tol = 1e-12 * max(1.0, np.abs(lam).max())
    order = np.argsort(-lam.imag, kind="stable")
    lam, V = lam[order], V[:, order]
    cpx = lam.imag > tol
    real = np.abs(lam.imag) <= tol
    nc = int(cpx.sum())
    if 2 * nc + int(real.sum()) != n:
        raise ValueError("Ad: eigenvalues do not pair into complex conjugates")
    Vc = V[:, cpx]                                            # eig returns unit-norm columns
    Vr = V[:, real].real
    T = np.empty((n, n))
    T[:, 0:2 * nc:2] = Vc.real
    T[:, 1:2 * nc:2] = Vc.imag
    T[:, 2 * nc:] = Vr / np.linalg.norm(Vr, axis=0)
    Am = np.zeros((n, n))
    i = np.arange(nc)
    a, b = lam[cpx].real, lam[cpx].imag
    Am[2 * i, 2 * i] = Am[2 * i + 1, 2 * i + 1] = a
    Am[2 * i, 2 * i + 1] = b
    Am[2 * i + 1, 2 * i] = -b
    j = np.arange(2 * nc, n)
    Am[j, j] = lam[real].real
    lu, piv, info = sla.lapack.dgetrf(T)
    rcond = sla.lapack.dgecon(lu, np.abs(T).sum(axis=0).max(), norm="1")[0] if info == 0 else 0.0
    cond = 1.0 / rcond if rcond > 0 else np.inf
    if not np.isfinite(cond) or cond > max_condition:
        raise ValueError(f"Ad is (near) defective: modal transform condition number {cond:.3g} > {max_condition:g}")
    Bm = sla.lu_solve((lu, piv), Bd, check_finite=False)
    return Am, Bm, C @ T


def _canonical_blocks(Ad, blocks, max_condition):
    """Classify the diagonal blocks of a block-diagonal Ad (vectorised over blocks).

    Returns ``(zsl, Tz, lam, gsl)``: slices of the complex-scalar blocks (1×1, or 2×2 with a complex pair),
    their 2×2 transforms T_j (identity for 1×1 and rotation-form blocks; T_j⁻¹ M T_j = [[a, b], [−b, a]]),
    their per-sample multipliers μ = a − ib acting on ζ = x₀ + i x₁, and slices of the general 2×2 blocks
    (real or defective eigenvalue pair, or a transform with condition number above ``max_condition``).
    """
    one = [s for s in blocks if s.stop - s.start == 1]
    two = [s for s in blocks if s.stop - s.start == 2]
    zsl, Tz, lam, gsl = list(one), [np.eye(2)] * len(one), [complex(Ad[s, s][0, 0]) for s in one], []
    if two:
        st = np.array([s.start for s in two])
        p, q, r, t = Ad[st, st], Ad[st, st + 1], Ad[st + 1, st], Ad[st + 1, st + 1]
        disc = (p - t) ** 2 + 4.0 * q * r
        cpx = disc < 0.0
        lm = 0.5 * (p + t) + 0.5j * np.sqrt(np.where(cpx, -disc, 0.0))
        big_q = np.abs(q) >= np.abs(r)                        # eigenvector [q, λ − p] or [λ − t, r]
        v0 = np.where(big_q, q, lm - t)
        v1 = np.where(big_q, lm - p, r)
        T = np.stack([np.stack([v0.real, v0.imag], -1), np.stack([v1.real, v1.imag], -1)], 1)   # (nb2, 2, 2)
        T /= np.sqrt(0.5 * (T**2).sum(axis=(1, 2)))[:, None, None]       # rotation-form block -> T = I
        T[~cpx] = np.eye(2)                                   # (unused: general blocks)
        sv = np.linalg.svd(T, compute_uv=False)
        with np.errstate(divide="ignore"):
            cond = sv[:, 0] / sv[:, 1]
        ok = cpx & np.isfinite(cond) & (cond <= max_condition)
        for j, s in enumerate(two):
            if ok[j]:
                zsl.append(s)
                Tz.append(T[j])
                lam.append(complex(lm[j].conjugate()))
            else:
                gsl.append(s)
    return zsl, Tz, np.array(lam, complex), gsl


class ModalSimulator:
    """Pre-factorised simulator of one discrete system (module docstring).

    The constructor does all the plant-dependent work (modal form, lifted matrices); build it once per plant and
    call :meth:`simulate` for every input history.

    Parameters
    ----------
    Ad : (n, n) array
        Discrete state matrix.
    Bd : (n, m) array
        Discrete input matrix.
    C : (p, n) array
        Output matrix.
    D : (p, m) array
        Feed-through matrix.
    chunk : int, optional
        Chunk length L [samples], default ``DEFAULT_CHUNK`` (balances the lifted Toeplitz work, ∝ p m L per
        sample, against the chunk-boundary scan over N/L chunks; chosen with the benchmark).
    max_condition : float
        Largest accepted condition number of the modal transform (dense Ad) or of a 2×2 block transform.

    Attributes
    ----------
    path : str
        ``"block"`` if Ad was already 1×1/2×2 block-diagonal, ``"transformed"`` if it went through
        :func:`real_modal_form`.
    L : int
        Chunk length [samples].
    n, m, p_all : int
        States, inputs, outputs of the system.
    rows : (p,) int array
        Outputs that are not identically zero (only these are computed; the others are returned as 0).
    n2, nz, nzs, ng, nfir : int
        Simulator states (complex modes as Re/Im pairs, 1×1 blocks padded), complex modes, of which slow (panel
        scan), general 2×2 blocks, FIR taps of the fast modes.
    mu : (nz,) complex array
        Chunk multipliers μ^L of the complex modes.
    P_max : int
        Largest panel length [chunks] for which the rescaled scan stays within ``RANGE_DECADES``.
    flops_per_sample : float
        Floating-point operations per simulated sample and input history (GEMMs and scan).
    """

    def __init__(self, Ad, Bd, C, D, *, chunk: int | None = None, max_condition: float = 1e8):
        Ad, Bd, C, D = (np.asarray(x, float) for x in (Ad, Bd, C, D))
        if Ad.ndim != 2 or Ad.shape[0] != Ad.shape[1]:
            raise ValueError(f"Ad has shape {Ad.shape}, expected a square (n, n) matrix")
        n = Ad.shape[0]
        if Bd.ndim != 2 or Bd.shape[0] != n:
            raise ValueError(f"Bd has shape {Bd.shape}, expected ({n}, m)")
        m = Bd.shape[1]
        if C.ndim != 2 or C.shape[1] != n:
            raise ValueError(f"C has shape {C.shape}, expected (p, {n})")
        if D.shape != (C.shape[0], m):
            raise ValueError(f"D has shape {D.shape}, expected ({C.shape[0]}, {m})")
        if chunk is not None and (int(chunk) != chunk or chunk < 1):
            raise ValueError(f"chunk is {chunk!r}, expected a positive integer number of samples")
        L = self.L = int(chunk) if chunk else DEFAULT_CHUNK
        self.n, self.m, self.p_all = n, m, C.shape[0]
        blocks = _blocks(Ad)
        self.path = "block" if blocks is not None else "transformed"
        if blocks is None:
            Ad, Bd, C = real_modal_form(Ad, Bd, C, max_condition=max_condition)
            blocks = _blocks(Ad)
        self.rows = np.flatnonzero(np.any(C != 0, axis=1) | np.any(D != 0, axis=1))   # identically-zero outputs
        if self.rows.size < self.p_all:                                               # are not computed
            C, D = C[self.rows], D[self.rows]
        p = self.p = C.shape[0]
        brk = np.flatnonzero(np.diff(self.rows) != 1) + 1        # contiguous runs of computed outputs
        self._runs = [(int(r[0]), int(r[-1]) + 1, int(i0))
                      for r, i0 in zip(np.split(self.rows, brk), np.r_[0, brk], strict=True) if r.size]
        edges = [0] + [e for a, b, _ in self._runs for e in (a, b)] + [self.p_all]
        self._gaps = [(a, b) for a, b in zip(edges[::2], edges[1::2], strict=True) if b > a]
        # do the computed outputs form one cyclic run a..p_all-1, 0..b-1 (one block of zero outputs b..a-1)?
        r = self._runs
        self._wrap = None
        if len(r) == 2 and r[0][0] == 0 and r[1][1] == self.p_all:
            self._wrap = (r[1][0], r[0][1])

        # simulator coordinates: complex-scalar modes (pairs Re, Im; 1x1 blocks padded with a dummy state),
        # slow ones first, then fast ones (FIR), then the general 2x2 blocks
        zsl, Tz, mu1, gsl = _canonical_blocks(Ad, blocks, max_condition)
        muL = mu1**L
        with np.errstate(divide="ignore"):
            taps = np.where(np.abs(muL) < 1.0, np.ceil(-56 * np.log(2) / np.log(np.abs(muL))), np.inf)
        taps = np.maximum(taps, 1.0)
        fast = taps <= QMAX_FIR
        order = np.r_[np.flatnonzero(~fast), np.flatnonzero(fast)]
        zsl, Tz, mu1 = [zsl[i] for i in order], [Tz[i] for i in order], mu1[order]
        nz, ng = len(zsl), len(gsl)
        self.nzs, self.nz, self.ng = int((~fast).sum()), nz, ng
        self.nfir = int(taps[fast].max()) if fast.any() else 0
        n2 = self.n2 = 2 * (nz + ng)
        B2 = np.zeros((n2, m))
        C2 = np.zeros((p, n2))
        if nz:                                                    # x = T_j x~ per block, vectorised
            st = np.array([s.start for s in zsl])
            two = np.array([s.stop - s.start == 2 for s in zsl])
            i1 = np.where(two, st + 1, n)                             # index n: a zero row/column (1x1 block)
            Bp = np.vstack([Bd, np.zeros((1, m))])
            Cp = np.hstack([C, np.zeros((p, 1))])
            Tzs = np.array(Tz)                                        # (nz, 2, 2)
            det = Tzs[:, 0, 0] * Tzs[:, 1, 1] - Tzs[:, 0, 1] * Tzs[:, 1, 0]
            Tinv = np.stack([np.stack([Tzs[:, 1, 1], -Tzs[:, 0, 1]], -1),
                             np.stack([-Tzs[:, 1, 0], Tzs[:, 0, 0]], -1)], 1) / det[:, None, None]
            Bb = np.stack([Bp[st], Bp[i1]], 1)                        # (nz, 2, m)
            B2[:2 * nz] = (Tinv @ Bb).reshape(2 * nz, m)
            Cb = np.stack([Cp[:, st], Cp[:, i1]], -1)                 # (p, nz, 2)
            C2[:, :2 * nz] = np.einsum("pji,jik->pjk", Cb, Tzs).reshape(p, 2 * nz)
        Mg1 = np.empty((ng, 2, 2))
        for j, s in enumerate(gsl):
            B2[2 * (nz + j):2 * (nz + j) + 2] = Bd[s]
            C2[:, 2 * (nz + j):2 * (nz + j) + 2] = C[:, s]
            Mg1[j] = Ad[s, s]

        # powers A^k, k = 0..L, in simulator coordinates
        mupow = mu1[None, :] ** np.arange(L + 1)[:, None]                     # (L+1, nz)
        Mgpow = np.empty((L + 1, ng, 2, 2))
        Mgpow[0] = np.eye(2)
        for k in range(L):
            Mgpow[k + 1] = Mg1 @ Mgpow[k]
        self.mu, self.Mg = mupow[L], Mgpow[L]                                  # chunk-boundary A^L
        self._mu1 = mu1                                                        # per-sample multipliers
        self._B2z = B2[0:2 * nz:2] + 1j * B2[1:2 * nz:2]                       # (nz, m) complex-mode inputs
        self._pre_cache: dict[int, np.ndarray] = {}

        def apply_pow(k, X):
            """A^k X for X (n2, q) in simulator coordinates."""
            out = np.empty_like(X)
            xz = X[0:2 * nz:2] + 1j * X[1:2 * nz:2]
            yz = mupow[k][:, None] * xz
            out[0:2 * nz:2], out[1:2 * nz:2] = yz.real, yz.imag
            out[2 * nz:] = (Mgpow[k] @ X[2 * nz:].reshape(ng, 2, X.shape[1])).reshape(2 * ng, X.shape[1])
            return out

        # E^T = U^T R^T: row q*L + l of R^T is (A^(L-1-l) B)[:, q]  (chunk inputs ordered input-major)
        AkB = [B2]
        for _ in range(1, L):
            AkB.append(apply_pow(1, AkB[-1]))
        self.Rt = np.ascontiguousarray(np.stack([AkB[L - 1 - ell].T for ell in range(L)], 1).reshape(m * L, n2))
        # C A^i: Re(conj(c) zeta) = c0 x0 + c1 x1 for the complex modes
        CAk = [C2]
        cz = C2[:, 0:2 * nz:2] - 1j * C2[:, 1:2 * nz:2]
        for i in range(1, L):
            g = cz * mupow[i][None, :]
            Ci = np.empty_like(C2)
            Ci[:, 0:2 * nz:2], Ci[:, 1:2 * nz:2] = g.real, -g.imag
            Ci[:, 2 * nz:] = np.einsum("pgi,gij->pgj", C2[:, 2 * nz:].reshape(p, ng, 2), Mgpow[i]).reshape(p, 2 * ng)
            CAk.append(Ci)
        # Markov parameters: H[0] = D, H[k] = C A^(k-1) B; T[i, l] = H[i - l] for l <= i, else 0
        H = np.zeros((L + 1, p, m))
        H[0] = D
        for k in range(1, L):
            H[k] = CAk[k - 1] @ B2
        ii, ll = np.meshgrid(np.arange(L), np.arange(L), indexing="ij")
        T4 = H[np.where(ll <= ii, ii - ll, L)]                                 # (i, l, p, m); index L = zero
        # output GEMM: Y (chunks, L p) = [S | U] (chunks, n2 + L m) @ G
        G = np.empty((n2 + L * m, L * p))
        G[:n2] = np.stack(CAk).transpose(2, 0, 1).reshape(n2, L * p)           # column i*p + r: (C A^i)[r, :]
        G[n2:] = T4.transpose(3, 1, 0, 2).reshape(m * L, L * p)                # row q*L + l
        self.G = G
        # panel scan constants for the slow modes: |mu|^-P within RANGE_DECADES
        mus = self.mu[:self.nzs]
        amin = np.abs(mus).min() if mus.size else 1.0
        self.P_max = max(1, int(RANGE_DECADES / -np.log10(amin))) if amin < 1.0 else 1 << 30
        # per simulated sample: the two GEMMs (E, then [S U] G) and the panel scan (3 complex ops per slow mode)
        self.flops_per_sample = 2 * (n2 + L * m) * p + 2 * m * n2 + 14 * self.nzs / L
        self._panel_cache: dict[int, tuple] = {}

    def _panel_consts(self, P):
        """(mu^k for k = 0..P, mu^-(k+1) for k = 0..P-1) of the slow modes, cached per panel length P."""
        c = self._panel_cache.get(P)
        if c is None:
            mus = self.mu[:self.nzs]
            k = np.arange(P + 1)[:, None]
            pw = mus[None, :] ** k
            with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
                inv = np.where(pw[1:] != 0, 1.0 / pw[1:], 0.0)
            c = self._panel_cache[P] = (pw, inv)
        return c

    def simulate(self, u: np.ndarray, *, discard: int = 0, layout: str = "time",
                 threads: int | None = None, moments: bool = False):
        """Outputs for inputs u, zero initial state.

        Parameters
        ----------
        u : (m, N) or (batch, m, N) array
            Input history (inputs × samples), or ``batch`` independent histories through the same plant
            (one set of GEMMs over all of them).
        discard : int
            Leading samples whose outputs are not wanted (a preroll that brings the state to its stationary
            response): their states are propagated but the output GEMMs of the panels that end before
            ``discard`` are skipped; the result starts at sample ``discard``.
        layout : {"time", "state"}
            Memory layout of the result. ``"time"``: a transposed view of a time-major C-contiguous array
            (Fortran order for (p, N); the cheapest when the outputs are consumed sample by sample).
            ``"state"``: C-contiguous (batch, p, N), each output's time series contiguous (the cheapest for
            later per-output row operations; each panel is transposed once while it is in the cache).
        threads : int, optional
            Threads (None: :data:`OUTPUT_THREADS`): with 2 or more, the panels' output GEMMs run on that many
            workers while the calling thread computes the next panels' states. The result does not depend on it
            (the same GEMM per panel).
        moments : bool
            Also return each output's sum and sum of squares over the returned samples (``layout="state"``
            only), taken from each panel while it is in the cache and summed in panel order (the same values for
            any ``threads``).

        Returns
        -------
        y : (p, N) or (batch, p, N) array
            Outputs, in the units of C x + D u.
        s1, s2 : (p,) or (batch, p) arrays
            With ``moments``: sum and sum of squares of each output over its N - discard returned samples.
        """
        if layout not in ("time", "state"):
            raise ValueError(f"layout = {layout!r}: expected 'time' or 'state'")
        if moments and layout != "state":
            raise ValueError("simulate: moments=True needs layout='state'")
        u = np.asarray(u, float)
        if u.ndim not in (2, 3):
            raise ValueError(f"u has shape {u.shape}, expected (m, N) or (batch, m, N) with m = {self.m}")
        u3 = u[None] if u.ndim == 2 else u
        nb, m, N = u3.shape
        if m != self.m:
            raise ValueError(f"u has {m} inputs (shape {u.shape}), the system {self.m}")
        L, n2, nz, nzs, p = self.L, self.n2, self.nz, self.nzs, self.p
        nc = -(-N // L)                                           # chunks (the last one zero-padded)
        if not 0 <= int(discard) <= N:
            raise ValueError(f"discard = {discard}: expected 0 <= discard <= N = {N}")
        discard = int(discard)
        P = max(1, min(max(PANEL_ROWS // nb, PANEL_MIN_CHUNKS), self.P_max, nc)) if N else 1   # chunks per panel
        first = (discard // (P * L)) * P * L                      # first sample whose panel's outputs are computed
        state_major = layout == "state"
        direct = self.rows.size == self.p_all
        n_keep = N - discard
        if state_major:     # the result itself; rows that are identically zero are zeroed once
            Y = np.empty((nb, self.p_all, n_keep))
            for a, b in self._gaps:
                Y[:, a:b] = 0.0
        else:               # time-major, starting at the first computed panel
            Y = np.empty((nb, nc * L - first, self.p_all))
        panel_moments: dict = {}

        def result(out):
            if not moments:
                return out[0] if u.ndim == 2 else out
            s1, s2 = np.zeros((nb, self.p_all)), np.zeros((nb, self.p_all))
            for ip in sorted(panel_moments):
                m1, m2 = panel_moments[ip]
                s1[:, self.rows] += m1
                s2[:, self.rows] += m2
            return (out[0], s1[0], s2[0]) if u.ndim == 2 else (out, s1, s2)

        if N == 0:
            return result(Y if state_major else Y.transpose(0, 2, 1))
        Sg = self._general_states(u3, nc) if self.ng else None
        Kw = n2 + L * m
        z = np.zeros((nb, nzs), complex)                          # slow-mode state at the panel start
        Q = self.nfir
        hist = np.zeros((nb, Q + P, nz - nzs), complex)           # fast-mode E history (FIR taps)
        fir = self.mu[nzs:][None, :] ** np.arange(Q)[:, None] if Q else None
        bufs = {}
        local = threading.local()
        c_start = 0
        if first and nz:
            # a discarded preroll: the complex-mode state at sample `first` in one pass over coarse chunks (its
            # outputs are not wanted, so the fine chunk scan is not needed); fast modes enter the FIR history as
            # the state itself (s_k = E_{k-1} with E_{k-1} := s_k reproduces the recursion)
            zeta = self._state_at(u3, first)
            z[:] = zeta[:, :nzs]
            if Q:
                hist[:, Q - 1] = zeta[:, nzs:]
            c_start = first // L

        def outputs(W, t0, pc, ip):
            # the panel's outputs: one GEMM into a cache-resident panel buffer, then the copy into y
            ns = pc * L
            key = (nb, ns)
            if getattr(local, "key", None) != key:
                local.key = key
                local.Yp = np.empty((nb, ns, p))
                local.Yg = None if direct or state_major else np.zeros((nb, ns, self.p_all))   # zero gaps stay 0
                local.Yt = np.empty((nb, p, ns)) if state_major else None
            Yp = local.Yp
            np.matmul(W[:, :pc].reshape(nb * pc, Kw), self.G, out=Yp.reshape(nb * pc, L * p))
            if state_major:
                # transpose in the cache (contiguous destination), then contiguous row segments into y
                np.copyto(local.Yt, Yp.transpose(0, 2, 1))
                a0, a1 = max(t0, discard), min(t0 + ns, N)
                src = local.Yt[:, :, a0 - t0:a1 - t0]
                if moments:
                    panel_moments[ip] = (src @ np.ones(src.shape[-1]), np.vecdot(src, src))
                if direct:
                    np.copyto(Y[:, :, a0 - discard:a1 - discard], src)
                else:
                    for a, b, ya in self._runs:
                        np.copyto(Y[:, a:b, a0 - discard:a1 - discard], src[:, ya:ya + b - a])
                return
            if not direct:
                self._spread(Yp, local.Yg)
            np.copyto(Y[:, t0 - first:t0 - first + ns], Yp if direct else local.Yg)

        # the panel outputs are independent once the panel's states are known: they run on `threads` worker
        # threads while the calling thread computes the next panels' states (numpy releases the GIL in
        # matmul/copy; the states are ~1/4 of the work, so the workers and the caller share the cores).
        # Panel work arrays come from a small ring (cache-resident, no allocation per call); a buffer is reused
        # once the outputs that read it are done.
        n_panels = -(-nc // P)
        pool = None
        workers = OUTPUT_THREADS if threads is None else max(1, int(threads))
        if workers > 1 and n_panels > 1:
            from concurrent.futures import ThreadPoolExecutor

            pool = ThreadPoolExecutor(workers)
        ring = [np.empty((nb, P, Kw)) for _ in range(1 if pool is None else workers + 2)]
        busy: list = [None] * len(ring)
        for ip, c0 in enumerate(range(c_start, nc, P)):
            pc = min(P, nc - c0)
            if pc not in bufs:
                E = np.empty((nb, pc, n2))
                T = np.empty((nb, pc + 1, nzs), complex)
                bufs[pc] = (E, T, E[..., :2 * nz].view(complex), *self._panel_consts(pc))
            slot = ip % len(ring)
            if busy[slot] is not None:
                busy[slot].result()
                busy[slot] = None
            t0 = c0 * L
            self._panel_states(ring[slot], bufs[pc], u3, c0, pc, P, z, hist, fir, Sg)
            if t0 + pc * L <= first:
                continue                                          # a discarded panel: states only
            if pool is None:
                outputs(ring[slot], t0, pc, ip)
            else:
                busy[slot] = pool.submit(outputs, ring[slot], t0, pc, ip)
        if pool is not None:
            for f in busy:
                if f is not None:
                    f.result()
            pool.shutdown()
        if state_major:
            return result(Y)
        return result(Y[:, discard - first:N - first].transpose(0, 2, 1))

    def _panel_states(self, Wfull: np.ndarray, buf: tuple, u3: np.ndarray, c0: int, pc: int, P: int,
                      z: np.ndarray, hist: np.ndarray, fir: np.ndarray | None, Sg: np.ndarray | None) -> None:
        """States of the ``pc`` chunks of the panel starting at chunk ``c0`` into the work array ``Wfull``
        (its first ``pc`` rows: modal states, then the chunk inputs), advancing ``z`` (slow modes) and ``hist``
        (fast-mode FIR history) in place."""
        nb, m, N = u3.shape
        L, n2, nz, nzs, Q = self.L, self.n2, self.nz, self.nzs, self.nfir
        E, T, Ez, pw, inv = buf
        W = Wfull[:, :pc]
        Uv, Sz = W[..., n2:], W[..., :2 * nz].view(complex)
        # the panel's chunk inputs, input-major: column q*L + l = input q at sample l of the chunk
        t0, t1 = c0 * L, min((c0 + pc) * L, N)
        nfull = (t1 - t0) // L
        np.reshape(Uv[:, :nfull], (nb, nfull, m, L), copy=False)[...] = (
            u3[:, :, t0:t0 + nfull * L].reshape(nb, m, nfull, L).transpose(0, 2, 1, 3))
        if nfull < pc:                                        # last, partial chunk: zero-padded
            rest = t1 - t0 - nfull * L
            Ul = np.reshape(Uv[:, nfull], (nb, m, L), copy=False)
            Ul[...] = 0.0
            Ul[:, :, :rest] = u3[:, :, t1 - rest:t1]
        if pc == P:                                           # one GEMM over all batch members
            np.matmul(Wfull[..., n2:].reshape(nb * P, m * L), self.Rt, out=E.reshape(nb * P, n2))
        else:
            np.matmul(Uv, self.Rt, out=E)                     # forced state at each chunk end
        if nzs:
            # s_k = mu^k (z + sum_{l<k} mu^-(l+1) E_l): one rescaled cumulative sum per panel
            T[:, 0] = z
            np.multiply(Ez[..., :nzs], inv, out=T[:, 1:])
            np.cumsum(T, axis=1, out=T)
            np.multiply(T[:, :pc], pw[:pc], out=Sz[..., :nzs])
            np.multiply(T[:, pc], pw[pc], out=z)
        if Q:
            # fast modes: s_k = sum_{q=1..Q} mu^(q-1) E_{k-q} (|mu|^Q < 2^-56), E history across panels
            hist[:, Q:Q + pc] = Ez[..., nzs:]
            Sf = Sz[..., nzs:]
            np.copyto(Sf, hist[:, Q - 1:Q - 1 + pc])
            for q in range(2, Q + 1):
                Sf += fir[q - 1] * hist[:, Q - q:Q - q + pc]
            hist[:, :Q] = hist[:, pc:pc + Q]
        if Sg is not None:
            W[..., 2 * nz:n2] = Sg[:, c0:c0 + pc]

    def _state_at(self, u3: np.ndarray, K: int) -> np.ndarray:
        """Complex-mode states ζ at sample K (zero state at 0) for inputs u3 (batch, m, >= K): (batch, nz).

        Coarse chunks of ``Lb`` = ``PREROLL_CHUNK`` samples (or L if K is not a multiple of it): one GEMM gives
        each chunk's forced state e_j, then ζ_K = Σ_j μ^(Lb (J-1-j)) e_j (weights below 1, no overflow; terms
        that underflow are below 2^-1074 of the largest).
        """
        nb, m, _ = u3.shape
        nz = self.nz
        Lb = PREROLL_CHUNK if K % PREROLL_CHUNK == 0 else self.L
        J = K // Lb
        Rb = self._pre_cache.get(Lb)
        if Rb is None:
            pw = self._mu1[None, :] ** np.arange(Lb - 1, -1, -1)[:, None]          # (Lb, nz): A^(Lb-1-l)
            R = (self._B2z.T[:, None, :] * pw[None]).reshape(m * Lb, nz)           # row q Lb + l
            Rb = self._pre_cache[Lb] = np.ascontiguousarray(np.stack([R.real, R.imag], -1).reshape(m * Lb, 2 * nz))
        U = u3[:, :, :K].reshape(nb, m, J, Lb).transpose(0, 2, 1, 3).reshape(nb * J, m * Lb)
        E = (U @ Rb).view(complex).reshape(nb, J, nz)
        muL = self._mu1**Lb                                # (J, nz): mu^(Lb k), k = J-1..0, as exp(k log mu^Lb);
        with np.errstate(divide="ignore"):                 # a multiplier that underflowed to 0 gives 1, 0, 0, ...
            lg = np.where(muL == 0, -1e300 + 0j, np.log(np.where(muL == 0, 1.0, muL)))
        w = np.exp(np.arange(J - 1, -1, -1)[:, None] * lg[None, :])
        return np.einsum("bjz,jz->bz", E, w)

    def _spread(self, Yp, Yg):
        """Yg[..., rows] = Yp: the computed outputs into the panel buffer (its other outputs are zero).

        If the computed outputs form one cyclic run (a..p_all-1, 0..b-1 with a >= b, as when the zero outputs
        are one block b..a-1), each row's tail a.. and the next row's head ..b are adjacent in both flat
        buffers: one strided copy of rows of length p moves them (instead of one copy per run and row).
        """
        if self._wrap is None:
            for a, b, ya in self._runs:
                Yg[..., a:b] = Yp[..., ya:ya + b - a]
            return
        a, b = self._wrap
        pa, p = self.p_all, self.p
        row = np.dtype((np.void, 8 * p))                          # one run of p outputs as one item: a single
        for yg, yp in zip(Yg, Yp, strict=True):                   # copy loop of ns items (batch members)
            ns = yp.shape[0]
            if ns > 1:
                src = np.ndarray((ns - 1,), dtype=row, buffer=yp, offset=8 * b, strides=(8 * p,))
                dst = np.ndarray((ns - 1,), dtype=row, buffer=yg, offset=8 * a, strides=(8 * pa,))
                np.copyto(dst, src)
            yg[0, :b] = yp[0, :b]
            yg[ns - 1, a:] = yp[ns - 1, b:]

    def _general_states(self, u3, nc):
        """States of the general 2x2 blocks at every chunk start, (batch, nc, 2 ng), by a square-root scan."""
        nb, m, N = u3.shape
        L, nz, ng = self.L, self.nz, self.ng
        up = np.zeros((nb, m, nc * L))
        up[:, :, :N] = u3
        U = up.reshape(nb, m, nc, L).transpose(0, 2, 1, 3).reshape(nb, nc, m * L)    # input-major, as Rt
        E = U @ self.Rt[:, 2 * nz:]                               # (nb, nc, 2 ng)
        K, ngrp = _groups(nc)
        Ep = np.zeros((nb, K * ngrp, 2 * ng))
        Ep[:, :nc] = E
        Ek = np.ascontiguousarray(Ep.reshape(nb, ngrp, K, ng, 2).transpose(2, 0, 1, 3, 4))
        Sk = np.empty_like(Ek)
        _scan(Ek, Sk, self.Mg, _gmul)
        return Sk.transpose(1, 2, 0, 3, 4).reshape(nb, K * ngrp, 2 * ng)[:, :nc]


def _scan(E, S, M, mul):
    """In place: S[k, .., g] = state at the start of chunk g K + k of s_{c+1} = M s_c + E_c, s_0 = 0.

    E, S : (K, batch, groups, modes, 2); M : (modes, 2, 2) real blocks; ``mul(M, x, out)`` applies M to x.
    Square-root scan: zero-start prefix within each group (K steps over all groups at once), group-start
    states (one step per group), then S[k] += M^k z_g.
    """
    K, ngrp = S.shape[0], S.shape[2]
    S[0] = 0.0
    for k in range(1, K):
        mul(M, S[k - 1], S[k])
        S[k] += E[k - 1]
    if ngrp == 1:
        return
    F = mul(M, S[K - 1], None)
    F += E[K - 1]                                                 # zero-start state at each group's end
    Mpow = [None, M]
    for _ in range(2, K + 1):
        Mpow.append(M @ Mpow[-1])
    Z = np.empty_like(F)                                          # state at each group's start
    Z[:, 0] = 0.0
    for g in range(1, ngrp):
        mul(Mpow[K], Z[:, g - 1], Z[:, g])
        Z[:, g] += F[:, g - 1]
    S[0] = Z
    tmp = np.empty_like(Z)
    for k in range(1, K):
        S[k] += mul(Mpow[k], Z, tmp)


def _gmul(M, x, out):
    """M_j x_j for general real 2x2 blocks: M (ng, 2, 2), x (.., ng, 2)."""
    r = np.einsum("gij,...gj->...gi", M, x)
    if out is None:
        return r
    out[...] = r
    return out


def _groups(nc: int) -> tuple[int, int]:
    """(K, G): nc chunks as G groups of K, K ≈ √nc, preferring a divisor of nc (no padding)."""
    r = max(1, int(round(np.sqrt(nc))))
    for d in range(0, r // 2 + 1):
        for K in (r - d, r + d):
            if K >= 1 and nc % K == 0:
                return K, nc // K
    return r, -(-nc // r)


def simulate(Ad, Bd, C, D, u, *, chunk: int | None = None) -> np.ndarray:
    """One-shot convenience wrapper around ``ModalSimulator`` (zero initial state); u (m, N) or (batch, m, N)."""
    return ModalSimulator(Ad, Bd, C, D, chunk=chunk).simulate(u)
