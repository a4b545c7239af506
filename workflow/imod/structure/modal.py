"""Modal data: the modal set container, eigen-solution of K/M (shift-invert Lanczos), effective modal masses.

A ``ModalSet`` is what every importer returns (UFF, Matrix Market K/M, ANSYS .rst, netCDF general format):
node ids and coordinates, a DOF map (node id, DOF index 0..5 = ux, uy, uz, rx, ry, rz), natural frequencies
and mass-normalised mode shapes (Φᵀ M Φ = I), plus, when the mass matrix is known, the participation factors
Γ = Φᵀ M r for unit ground translations along x, y, z and the rigid-body mass rᵀ M r.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla

from imod.progress import Progress
from imod.structure.beam import DOF_NAMES


class FEMError(ValueError):
    """Inconsistent FE input (the message names the file and what is wrong)."""


@dataclass
class ModalSet:
    """Modal data of a structure.

    Attributes
    ----------
    node_ids : (n_nodes,) int
    node_xyz_m : (n_nodes, 3) float, node coordinates [m]
    dof_node : (n_dof,) int, node id of each DOF row of ``shapes``
    dof_index : (n_dof,) int, 0..5 into ``DOF_NAMES``
    frequency_hz : (n_modes,) float, natural frequencies [Hz], ascending
    shapes : (n_dof, n_modes) float, mass-normalised mode shapes [m/√kg or rad/√kg]
    modal_mass_kg : (n_modes,) float, generalised masses of ``shapes`` (1 when mass-normalised)
    participation : (n_modes, 3) float or None, Γ = Φᵀ M r for ground translation x, y, z [√kg]
    rigid_mass_kg : (3,) float or None, rᵀ M r: mass moving with a rigid ground translation [kg]
    source : str, where the data came from
    """

    node_ids: np.ndarray
    node_xyz_m: np.ndarray
    dof_node: np.ndarray
    dof_index: np.ndarray
    frequency_hz: np.ndarray
    shapes: np.ndarray
    modal_mass_kg: np.ndarray | None = None
    participation: np.ndarray | None = None
    rigid_mass_kg: np.ndarray | None = None
    source: str = ""
    groups: dict = field(default_factory=dict)

    def __post_init__(self):
        self.validate()

    def validate(self) -> None:
        """Raise ``FEMError`` naming ``source`` on inconsistent data."""
        src = self.source or "<modal set>"
        f = np.asarray(self.frequency_hz, float)
        if f.ndim != 1 or f.size == 0:
            raise FEMError(f"{src}: no modes found")
        if not np.all(np.isfinite(f)) or np.any(f < 0):
            bad = f[~np.isfinite(f) | (f < 0)]
            raise FEMError(f"{src}: natural frequencies must be finite and ≥ 0 Hz, got {bad[:5].tolist()}")
        if self.shapes.shape != (self.dof_node.size, f.size):
            raise FEMError(f"{src}: mode-shape matrix is {self.shapes.shape}, expected (n_dof={self.dof_node.size}, "
                           f"n_modes={f.size})")
        if not np.all(np.isfinite(self.shapes)):
            raise FEMError(f"{src}: mode shapes contain NaN or inf")
        missing = np.setdiff1d(self.dof_node, self.node_ids)
        if missing.size:
            raise FEMError(f"{src}: DOF map references nodes absent from the node table: {missing[:10].tolist()}")
        if self.node_xyz_m.shape != (self.node_ids.size, 3):
            raise FEMError(f"{src}: node coordinates are {self.node_xyz_m.shape}, expected ({self.node_ids.size}, 3)")

    @property
    def n_modes(self) -> int:
        return int(self.frequency_hz.size)

    def dof_labels(self) -> list[str]:
        return [f"{n}.{DOF_NAMES[i]}" for n, i in zip(self.dof_node, self.dof_index, strict=True)]

    def rows(self, node_id: int, dofs=range(6), *, what: str = "table") -> np.ndarray:
        """Row indices of ``dofs`` of ``node_id`` in ``shapes`` (FEMError if the node or a DOF is absent)."""
        sel = np.flatnonzero(self.dof_node == node_id)
        if sel.size == 0:
            raise FEMError(f"{what}: node {node_id} is not in the FE model ({self.source})")
        out = []
        for d in dofs:
            hit = sel[self.dof_index[sel] == d]
            if hit.size != 1:
                raise FEMError(f"{what}: node {node_id} has no DOF {DOF_NAMES[d]} in the FE model ({self.source})")
            out.append(hit[0])
        return np.asarray(out)

    def xyz(self, node_id: int) -> np.ndarray:
        i = np.flatnonzero(self.node_ids == node_id)
        if i.size == 0:
            raise FEMError(f"node {node_id} is not in the FE model ({self.source})")
        return self.node_xyz_m[i[0]]

    def subset(self, keep: np.ndarray) -> ModalSet:
        """Modal set with only the modes ``keep`` (indices or boolean mask)."""
        keep = np.arange(self.n_modes)[keep]
        return ModalSet(self.node_ids, self.node_xyz_m, self.dof_node, self.dof_index, self.frequency_hz[keep],
                        self.shapes[:, keep],
                        None if self.modal_mass_kg is None else self.modal_mass_kg[keep],
                        None if self.participation is None else self.participation[keep],
                        self.rigid_mass_kg, self.source, self.groups)


def rigid_translation(dof_index: np.ndarray) -> np.ndarray:
    """(n_dof, 3) influence vectors r of unit rigid ground translations along x, y, z."""
    r = np.zeros((dof_index.size, 3))
    for k in range(3):
        r[dof_index == k, k] = 1.0
    return r


def check_mass_normalised(shapes: np.ndarray, M, *, source: str, rtol: float = 1e-6) -> np.ndarray:
    """Return the generalised masses diag(Φᵀ M Φ); FEMError if they differ from 1 by more than ``rtol``."""
    mm = np.einsum("ij,ij->j", shapes, M @ shapes)
    bad = np.flatnonzero(np.abs(mm - 1.0) > rtol)
    if bad.size:
        raise FEMError(f"{source}: modes are not mass-normalised (Φᵀ M Φ diagonal ≠ 1 for modes "
                       f"{(bad + 1)[:10].tolist()}, e.g. {mm[bad[0]]:.6g})")
    return mm


#: relative symmetry tolerance of K and M: max|A - Aᵀ| <= SYMMETRY_RTOL max|A|. An exported symmetric matrix
#: prints K_ij and K_ji from the same number (difference 0); 1e-10 also passes assembly sums taken in another
#: order (~1e-16 relative) and refuses any one-triangle or transposition error.
SYMMETRY_RTOL = 1e-10
#: eigenvalues below -SHIFT_RELATIVE x max(diag K)/max(diag M) [rad²/s²] count as negative (K not PSD): the
#: rounding of the eigenvalues of a free-free model is ~n u max(diag K)/max(diag M) (u = 1.1e-16), far below
SHIFT_RELATIVE = 1e-9


def check_symmetric(A, *, name: str, source: str, rtol: float = SYMMETRY_RTOL) -> None:
    """FEMError unless max|A − Aᵀ| ≤ ``rtol`` max|A| (``name`` = "K" or "M" in the message).

    Parameters
    ----------
    A : sparse or dense (n, n)
        The matrix.
    name : str
        Its name in the message.
    source : str
        The file it came from.
    rtol : float
        Relative tolerance on the largest entry (default :data:`SYMMETRY_RTOL`).
    """
    A = sp.csr_matrix(A)
    if A.shape[0] != A.shape[1]:
        raise FEMError(f"{source}: {name} is {A.shape}; expected a square matrix")
    ref = abs(A).max() if A.nnz else 0.0
    if not np.isfinite(ref) or ref == 0.0:
        raise FEMError(f"{source}: {name} is zero or not finite (max |{name}_ij| = {ref}); expected a finite matrix")
    diff = abs(A - A.T).tocoo()
    d = diff.data.max() if diff.nnz else 0.0
    if d > rtol * ref:
        k = int(np.argmax(diff.data))
        raise FEMError(f"{source}: {name} is not symmetric: max|{name} - {name}^T| = {d:.6g} = {d / ref:.3g} x "
                       f"max|{name}| (at row {diff.row[k]}, column {diff.col[k]}, 0-based); expected <= {rtol:g} x "
                       f"max|{name}| (a symmetric {name}; a one-triangle export must be declared 'symmetric' in its "
                       "Matrix Market header)")


def inertia_negative(A) -> tuple[int, int]:
    """Sturm count of a symmetric matrix: (number of negative, number of zero) eigenvalues, any size.

    Method: LDLᵀ by sparse LU (SuperLU) with a symmetric fill-reducing ordering and diagonal pivots only
    (``diag_pivot_thresh=0``, ``SymmetricMode``): then P A Pᵀ = L U with U = D Lᵀ, and by Sylvester's law of
    inertia A has as many negative eigenvalues as D has negative entries. When SuperLU had to leave the diagonal
    (an exactly zero pivot), a leading principal submatrix of P A Pᵀ is singular and A is not positive definite;
    that case is reported as one zero eigenvalue (the exact count is not needed: callers ask "is it definite?").

    Parameters
    ----------
    A : sparse or dense (n, n)
        Symmetric matrix.

    Returns
    -------
    n_negative : int
    n_zero : int
    """
    A = sp.csc_matrix(A)
    try:
        lu = spla.splu(A, permc_spec="MMD_AT_PLUS_A", diag_pivot_thresh=0.0, options={"SymmetricMode": True})
    except RuntimeError:                                      # exactly singular
        return 0, 1
    if not np.array_equal(lu.perm_r, lu.perm_c):
        return 0, 1
    d = lu.U.diagonal()
    return int(np.sum(d < 0)), int(np.sum(d == 0))


def check_km(K, M, *, source: str) -> float:
    """Refuse K, M that are not symmetric, M not positive definite or K not positive semi-definite.

    K positive semi-definite ⇔ no generalised eigenvalue ω² of K φ = ω² M φ below the shift σ = −SHIFT_RELATIVE ×
    max(diag K)/max(diag M) ⇔ K − σ M positive definite (Sturm count of K − σ M = number of eigenvalues below σ,
    :func:`inertia_negative`), at any size and independent of the modes asked for.

    Parameters
    ----------
    K, M : sparse or dense (n, n)
        Stiffness [N/m] and mass [kg] matrices.
    source : str
        The file(s) they came from, for the messages.

    Returns
    -------
    float
        The shift σ used [rad²/s²].
    """
    check_symmetric(K, name="K", source=source)
    check_symmetric(M, name="M", source=source)
    progress = Progress("Sturm checks (LDL^T of M, of K - sigma M)", 2)
    neg, zero = inertia_negative(M)
    progress.step()
    if neg or zero:
        raise FEMError(f"{source}: M is not positive definite ({neg} negative and {zero} zero pivots in its LDL^T); "
                       "expected a positive definite mass matrix (every free DOF with mass or rotary inertia)")
    scale = abs(K.diagonal()).max() / max(abs(M.diagonal()).max(), 1e-300)
    sigma = -SHIFT_RELATIVE * scale
    neg, zero = inertia_negative(sp.csc_matrix(K) - sigma * sp.csc_matrix(M))
    progress.step()
    if neg or zero:
        raise FEMError(f"{source}: K is not positive semi-definite: {neg + zero} eigenvalue(s) of K phi = w^2 M phi "
                       f"below {sigma:.3g} rad^2/s^2 (Sturm count of K - sigma M by LDL^T inertia); expected none")
    return sigma


def solve_modes(K, M, n_modes: int, *, sigma_hz: float = 0.0, source: str = "K/M") -> tuple[np.ndarray, np.ndarray]:
    """Lowest ``n_modes`` of K φ = ω² M φ by shift-invert Lanczos (``scipy.sparse.linalg.eigsh``).

    Parameters
    ----------
    K, M : sparse or dense (n, n), stiffness [N/m] and mass [kg] (symmetric; M positive definite)
    n_modes : int
    sigma_hz : float
        Shift [Hz]; 0 targets the lowest modes. A small negative shift is used automatically so that
        free-free (singular K) models factorise.
    source : str
        Label of the matrices in messages.

    Returns
    -------
    frequency_hz : (n_modes,) ascending natural frequencies [Hz]
    shapes : (n, n_modes) mass-normalised mode shapes
    """
    K = sp.csc_matrix(K)
    M = sp.csc_matrix(M)
    n = K.shape[0]
    if K.shape != M.shape or K.shape[0] != K.shape[1]:
        raise FEMError(f"{source}: K is {K.shape} and M is {M.shape}; both must be square and equal")
    if n_modes >= n:
        raise FEMError(f"{source}: asked for {n_modes} modes of a model with {n} DOF")
    scale = abs(K.diagonal()).max() / max(abs(M.diagonal()).max(), 1e-300)
    sigma = (2 * np.pi * sigma_hz) ** 2 - 1e-6 * scale if sigma_hz == 0.0 else (2 * np.pi * sigma_hz) ** 2
    progress = Progress("eigen-solution")
    method = "dense generalised eigh" if n <= 400 else f"shift-invert Lanczos at sigma = {sigma:.4g} rad2 s-2"
    progress.start(f"{n_modes} modes of {n} DOF (K {K.nnz} and M {M.nnz} non-zeros), {method}")
    if n <= 400:
        import scipy.linalg as sla
        w2, phi = sla.eigh(K.toarray(), M.toarray(), subset_by_index=[0, n_modes - 1])
    else:
        # a fixed Lanczos start vector: without v0, ARPACK draws a random one per call, and two runs of the same
        # model differed by ~1e-11 relative in the mode shapes (not reproducible bitwise)
        v0 = np.random.default_rng(0).standard_normal(n)
        w2, phi = spla.eigsh(K, k=n_modes, M=M, sigma=sigma, which="LM", v0=v0)
    progress.finish(f"{w2.size} eigenvalues")
    order = np.argsort(w2)
    w2, phi = w2[order], phi[:, order]
    w2 = np.where(np.abs(w2) < 1e-9 * scale, 0.0, w2)
    if np.any(w2 < 0):
        raise FEMError(f"{source}: negative eigenvalues {w2[w2 < 0][:3].tolist()} (K not positive semi-definite)")
    phi = phi / np.sqrt(np.einsum("ij,ij->j", phi, M @ phi))
    # deterministic sign: largest-magnitude component positive
    idx = np.argmax(np.abs(phi), axis=0)
    phi = phi * np.sign(phi[idx, np.arange(phi.shape[1])])
    return np.sqrt(w2) / (2 * np.pi), phi


def effective_mass_table(ms: ModalSet) -> dict[str, np.ndarray]:
    """Effective modal masses m_eff = Γ² [kg] per mode and direction, and their cumulative fraction of rᵀ M r.

    Returns
    -------
    dict with ``effective_mass_kg`` (n_modes, 3), ``cumulative_fraction`` (n_modes, 3) and
    ``rigid_mass_kg`` (3,). Requires participation factors (i.e. a known mass matrix).
    """
    if ms.participation is None or ms.rigid_mass_kg is None:
        raise FEMError(f"{ms.source}: effective masses need participation factors (mass matrix unknown)")
    meff = ms.participation**2
    return {"effective_mass_kg": meff, "cumulative_fraction": np.cumsum(meff, axis=0) / ms.rigid_mass_kg,
            "rigid_mass_kg": ms.rigid_mass_kg}


def modal_set_from_km(K, M, dof_node, dof_index, node_ids, node_xyz_m, n_modes: int, *, source: str,
                      sigma_hz: float = 0.0) -> ModalSet:
    """Solve K/M for the lowest modes and build the ``ModalSet`` with participation factors."""
    if K.shape[0] != dof_node.size:
        raise FEMError(f"{source}: K/M have {K.shape[0]} DOF but the DOF map lists {dof_node.size}")
    progress = Progress("structure modal", steps=["Sturm checks", "eigen-solution", "participation factors"])
    progress.start(f"{source}: {K.shape[0]} DOF, {np.asarray(node_ids).size} nodes, lowest {n_modes} modes")
    progress.begin("Sturm checks", "K and M symmetric, M positive definite, K semi-definite (LDL^T inertia)")
    check_km(K, M, source=source)
    progress.begin("eigen-solution")
    f, phi = solve_modes(K, M, n_modes, sigma_hz=sigma_hz, source=source)
    progress.begin("participation factors")
    r = rigid_translation(dof_index)
    gamma = phi.T @ (M @ r)
    rigid = np.einsum("ij,ij->j", r, M @ r)
    progress.finish(f"{f.size} modes, {f[0]:.3f} .. {f[-1]:.3f} Hz")
    return ModalSet(np.asarray(node_ids), np.asarray(node_xyz_m, float), np.asarray(dof_node), np.asarray(dof_index),
                    f, phi, np.ones(f.size), gamma, rigid, source)
