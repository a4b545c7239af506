"""Report figures of the structure chain (PNG, matplotlib Agg): reduction quality (Hankel singular values,
effective mass, Bode and PSD comparisons) and the first structural mode shapes of the FE model."""

from __future__ import annotations

from pathlib import Path

import numpy as np

#: largest drawn modal displacement as a fraction of the structure's bounding-box diagonal [-]
MODE_SHAPE_FRACTION = 0.08


def reduction_figures(out: Path, *, f_grid, Gf, Gr, inputs, outputs, hsv, order, rms, modal, channels,
                      psd_outputs) -> list[Path]:
    """Hankel singular values, effective-mass table, Bode comparisons, full-vs-reduced output PSDs, mode shapes
    (``mode_shapes.png``, :func:`mode_shapes_figure`, when ``modal`` has the node geometry and mode shapes)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    out.mkdir(parents=True, exist_ok=True)
    paths = []

    fig, ax = plt.subplots(figsize=(6, 4))
    if hsv.size:
        ax.semilogy(np.arange(1, hsv.size + 1), hsv, ".", label="Hankel singular values")
        if order:
            ax.axvline(order + 0.5, color="r",
                       label=f"truncation (kept {order}); bound 2Σσ = {2 * hsv[order:].sum():.3g}")
        ax.legend(fontsize=8)
    ax.set_xlabel("state index")
    ax.set_ylabel("σ (rms-scaled inputs)")
    ax.set_title("Balanced truncation")
    paths.append(out / "hankel_singular_values.png")
    fig.savefig(paths[-1], dpi=110, bbox_inches="tight")
    plt.close(fig)

    if "effective_mass_cumulative" in modal:
        fig, ax = plt.subplots(figsize=(6, 4))
        fr = modal["frequency"].values
        for k, a in enumerate("xyz"):
            ax.plot(fr, modal["effective_mass_cumulative"].values[:, k], label=a)
        ax.set_xlabel("frequency [Hz]")
        ax.set_ylabel("cumulative effective mass / rigid mass")
        ax.set_title("Effective modal mass (fixed base)")
        ax.legend()
        paths.append(out / "effective_mass.png")
        fig.savefig(paths[-1], dpi=110, bbox_inches="tight")
        plt.close(fig)

    for inp, outp in channels:
        i, o = inputs.index(inp), outputs.index(outp)
        fig, (a1, a2) = plt.subplots(2, 1, figsize=(6, 5), sharex=True)
        for G, lab, st in ((Gf, "full", "-"), (Gr, "reduced", "--")):
            a1.loglog(f_grid, np.abs(G[:, o, i]), st, label=lab)
            a2.semilogx(f_grid, np.degrees(np.unwrap(np.angle(G[:, o, i]))), st)
        a1.set_ylabel("|G|")
        a2.set_ylabel("phase [deg]")
        a2.set_xlabel("frequency [Hz]")
        a1.set_title(f"{inp} → {outp}")
        a1.legend()
        paths.append(out / f"bode_{inp}_{outp}.png".replace("/", "_"))
        fig.savefig(paths[-1], dpi=110, bbox_inches="tight")
        plt.close(fig)

    for kind, (rf, rr, _re, pf, prd) in rms.items():
        fig, ax = plt.subplots(figsize=(6, 4))
        for name in psd_outputs:
            o = outputs.index(name)
            ax.loglog(f_grid, pf[:, o], "-", label=f"{name} full (rms {rf[o]:.3g})")
            ax.loglog(f_grid, prd[:, o], "--", label=f"{name} reduced (rms {rr[o]:.3g})")
        ax.set_xlabel("frequency [Hz]")
        ax.set_ylabel("PSD [unit²/Hz]")
        ax.set_title(f"Output PSDs under the {kind} input")
        ax.legend(fontsize=7)
        paths.append(out / f"psd_{kind}.png")
        fig.savefig(paths[-1], dpi=110, bbox_inches="tight")
        plt.close(fig)

    if {"node_xyz", "mode_shape", "dof_node", "dof_index"} <= set(modal.variables):
        fig = mode_shapes_figure(modal)
        paths.append(out / "mode_shapes.png")
        fig.savefig(paths[-1], dpi=100, bbox_inches="tight", metadata={"Software": None})
    return paths


def mode_translations(modal, mode: int) -> tuple[np.ndarray, np.ndarray]:
    """Node coordinates and translational part of one mode shape.

    Parameters
    ----------
    modal : xarray.Dataset
        ``modal.nc``: ``node_id`` (node), ``node_xyz`` (node, axis3) [m], ``dof_node``, ``dof_index`` (dof; 0-2 the
        translations ux, uy, uz), ``mode_shape`` (dof, mode) [m / sqrt(kg), mass-normalised].
    mode : int
        Mode index (0-based, ascending frequency).

    Returns
    -------
    xyz : numpy.ndarray, shape (n_node, 3)
        Node coordinates [m].
    u : numpy.ndarray, shape (n_node, 3)
        Translations of the mode at each node [m / sqrt(kg)]; 0 for a node without that DOF (e.g. fixed).
    """
    xyz = np.asarray(modal["node_xyz"].values, dtype=float)
    index = {int(n): i for i, n in enumerate(modal["node_id"].values)}
    dn, di = modal["dof_node"].values, modal["dof_index"].values
    phi = np.asarray(modal["mode_shape"].values[:, int(mode)], dtype=float)
    u = np.zeros_like(xyz)
    for r in np.flatnonzero(di < 3):
        u[index[int(dn[r])], int(di[r])] = phi[r]
    return xyz, u


def mode_shape_scale(xyz: np.ndarray, u: np.ndarray, fraction: float = MODE_SHAPE_FRACTION) -> float:
    """Drawing scale of a mode shape: its largest node translation becomes ``fraction`` of the structure size.

    Parameters
    ----------
    xyz : numpy.ndarray, shape (n_node, 3)
        Node coordinates [m].
    u : numpy.ndarray, shape (n_node, 3)
        Mode translations [m / sqrt(kg)].
    fraction : float
        Largest drawn displacement / bounding-box diagonal of ``xyz`` [-].

    Returns
    -------
    float
        Factor ``s`` [sqrt(kg)]: the deformed shape drawn is ``xyz + s u``; 0 for a zero mode.
    """
    peak = float(np.linalg.norm(u, axis=1).max())
    size = float(np.linalg.norm(xyz.max(axis=0) - xyz.min(axis=0)))
    return fraction * size / peak if peak > 0 else 0.0


def wireframe_edges(xyz: np.ndarray, k: int = 3, ratio: float = 1.6) -> np.ndarray:
    """Edges of a wireframe through the nodes (``modal.nc`` stores no element connectivity): each node is joined to
    those of its ``k`` nearest neighbours closer than ``ratio`` times its nearest-neighbour distance, plus the
    edges of the minimum spanning tree of the ``2 k``-nearest-neighbour graph (so that sparsely meshed members,
    whose nodes are farther apart than those of their neighbours, are drawn too).

    Parameters
    ----------
    xyz : numpy.ndarray, shape (n_node, 3)
        Node coordinates [m].
    k : int
        Neighbours considered per node.
    ratio : float
        Largest edge length / the node's nearest-neighbour distance [-].

    Returns
    -------
    numpy.ndarray of int, shape (n_edge, 2)
        Node index pairs ``(i, j)``, ``i < j``, unique.
    """
    import scipy.sparse as sp
    from scipy.sparse.csgraph import minimum_spanning_tree
    from scipy.spatial import cKDTree

    n = xyz.shape[0]
    if n < 2:
        return np.zeros((0, 2), dtype=int)
    kk = min(2 * k, n - 1) + 1
    d, j = cKDTree(xyz).query(xyz, k=kk)
    d, j = d[:, 1:], j[:, 1:]
    i = np.repeat(np.arange(n)[:, None], kk - 1, axis=1)
    keep = (np.arange(kk - 1) < k)[None, :] & (d <= ratio * d[:, :1])
    graph = sp.coo_matrix((np.maximum(d.ravel(), 1e-12), (i.ravel(), j.ravel())), shape=(n, n)).tocsr()
    tree = minimum_spanning_tree(graph).tocoo()
    pairs = np.vstack((np.column_stack((i[keep], j[keep])), np.column_stack((tree.row, tree.col))))
    return np.unique(np.sort(pairs, axis=1), axis=0)


def mode_shapes_figure(modal, n_modes: int = 6, fraction: float = MODE_SHAPE_FRACTION):
    """The first structural modes as deformed wireframes (3-D projections), page width.

    Parameters
    ----------
    modal : xarray.Dataset
        ``modal.nc`` (see :func:`mode_translations`; ``frequency`` (mode) [Hz], optional ``effective_mass``
        (mode, axis3) [kg] and ``rigid_mass`` (axis3) [kg]; attribute ``telescope``).
    n_modes : int
        Modes drawn (the lowest), at most the modes stored; 3 per row.
    fraction : float
        Largest drawn displacement / structure size (:func:`mode_shape_scale`).

    Returns
    -------
    matplotlib.figure.Figure
        12 in wide, one 3-D axis per mode: undeformed wireframe (grey), deformed wireframe and nodes coloured by
        the translation magnitude (the nodes: a scatter with gid ``"mode<k>"``, at ``xyz + s u``); titles: mode
        number, frequency [Hz], effective mass x/y/z [% of the rigid mass], scale ``s``.
    """
    from matplotlib.figure import Figure
    from mpl_toolkits.mplot3d.art3d import Line3DCollection

    n = min(int(n_modes), modal.sizes["mode"])
    n_col = min(3, n)
    n_row = -(-n // n_col)
    fig = Figure(figsize=(12.0, 4.0 * n_row), layout="constrained")
    xyz, _ = mode_translations(modal, 0)
    edges = wireframe_edges(xyz)
    span = np.maximum(xyz.max(axis=0) - xyz.min(axis=0), 1e-9)
    freq = modal["frequency"].values
    has_mass = "effective_mass" in modal and "rigid_mass" in modal
    for k in range(n):
        ax = fig.add_subplot(n_row, n_col, k + 1, projection="3d")
        _, u = mode_translations(modal, k)
        s = mode_shape_scale(xyz, u, fraction)
        mag = np.linalg.norm(u, axis=1)
        mag = mag / mag.max() if mag.max() > 0 else mag
        dx = xyz + s * u
        ax.add_collection3d(Line3DCollection(xyz[edges], colors="0.75", linewidths=0.4))
        ax.add_collection3d(Line3DCollection(dx[edges], array=mag[edges].mean(axis=1), cmap="viridis",
                                             linewidths=0.8, clim=(0.0, 1.0)))
        ax.scatter(*dx.T, c=mag, cmap="viridis", vmin=0.0, vmax=1.0, s=1.5, depthshade=False, gid=f"mode{k}")
        lo, hi = np.minimum(xyz.min(0), dx.min(0)), np.maximum(xyz.max(0), dx.max(0))
        ax.set(xlim=(lo[0], hi[0]), ylim=(lo[1], hi[1]), zlim=(lo[2], hi[2]))
        ax.set_box_aspect(np.maximum(hi - lo, 0.05 * span.max()))
        ax.view_init(elev=20.0, azim=-60.0)
        ax.set_xlabel("x [m]", fontsize=7, labelpad=-8)
        ax.set_ylabel("y [m]", fontsize=7, labelpad=-8)
        ax.set_zlabel("z [m]", fontsize=7, labelpad=-8)
        ax.tick_params(labelsize=6, pad=-3)
        title = f"mode {k + 1}: {freq[k]:.2f} Hz"
        if has_mass:
            em = 100.0 * modal["effective_mass"].values[k] / modal["rigid_mass"].values
            title += "\neff. mass x/y/z " + "/".join(f"{v:.1f}" for v in em) + " %"
        ax.set_title(title + f", scale {s:.3g} √kg", fontsize=9)
    fig.suptitle(f"Structural mode shapes, {modal.attrs.get('telescope', '')} (fixed base; largest translation "
                 f"drawn {100 * fraction:g} % of the structure size; colour: |u| / max |u|)", fontsize=10)
    return fig
