"""Report figures of the optics: the static exit-pupil field (the paper's Figure 1): |E| and phase of the v and w
components for both star polarizations; and the linear optical model (``lom.nc``) as a heat map of its
sensitivity matrix (beam-state outputs against the mirrors' rigid-body perturbations)."""

from __future__ import annotations

import numpy as np
import xarray as xr

#: row groups of the LOM heat map, in order: (title, test of the beam-state label); unmatched labels: "other"
LOM_ROW_GROUPS = (
    ("pupil shift, size (dv, dw, dR)", lambda s: s in ("dv", "dw", "dR")),
    ("piston, tip, tilt (Z1-Z3)", lambda s: s in ("Z1", "Z2", "Z3")),
    ("higher Zernikes (Z4-)", lambda s: s.startswith("Z") and s[1:].isdigit() and int(s[1:]) >= 4),
    ("image position at the foci", lambda s: s.startswith(("dX_", "dY_"))),
)


def pupil_field_figure(ds: xr.Dataset, path: str) -> None:
    """Write a PNG with 4 rows (s→v, s→w, p→v, p→w) × 2 columns (amplitude, phase) of ``pupil_field.nc``."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    f = ds["field_real"].values + 1j * ds["field_imag"].values
    x_mm = ds["v"].values * 1e3
    ext = [x_mm[0], x_mm[-1], x_mm[0], x_mm[-1]]
    fig, axes = plt.subplots(4, 2, figsize=(7.5, 13), constrained_layout=True)
    for row, (ip, ic) in enumerate([(0, 0), (0, 1), (1, 0), (1, 1)]):
        e = f[ip, ic].T
        amp = np.abs(e)
        lab = f"star {ds.polarization.values[ip]} → E_{ds.component.values[ic]}"
        im = axes[row, 0].imshow(amp, origin="lower", extent=ext, cmap="magma")
        fig.colorbar(im, ax=axes[row, 0], label="|E| [m⁻¹]")
        axes[row, 0].set_title(f"{lab}: amplitude (max {amp.max():.3g})")
        ref = f[ip, ip][f[ip, ip] != 0]
        ph = np.where(amp > 0, np.angle(e * np.conj(ref.mean() / abs(ref.mean()))), np.nan)
        im = axes[row, 1].imshow(ph, origin="lower", extent=ext, cmap="twilight", vmin=-np.pi, vmax=np.pi)
        fig.colorbar(im, ax=axes[row, 1], label="phase [rad]")
        axes[row, 1].set_title(f"{lab}: phase")
        for a in axes[row]:
            a.set_xlabel("v [mm]")
            a.set_ylabel("w [mm]")
    fig.suptitle(f"Static exit-pupil field, {ds.attrs.get('telescope', '')} (VCM adjusted; paper Fig. 1)")
    fig.savefig(path, dpi=90, format="png")
    plt.close(fig)


def lom_blocks(ds: xr.Dataset) -> dict:
    """Block normalisation of the LOM for its heat map: row groups x perturbation units, each block / its max |S|.

    Parameters
    ----------
    ds : xarray.Dataset
        ``lom.nc``: ``sensitivity`` (beam_state, perturbation) [state unit / perturbation unit], coordinates
        ``beam_state``, ``perturbation``, ``beam_state_unit``, ``perturbation_unit``.

    Returns
    -------
    dict
        ``groups`` (list of (title, row indices)) in :data:`LOM_ROW_GROUPS` order, empty groups left out, then
        ``"other"``; ``units`` (list of (perturbation unit, column indices)); ``scale`` (n_group, n_unit) max
        |sensitivity| of each block [state unit / perturbation unit] (0 for a zero block); ``normalised``
        (n_state, n_perturbation) the sensitivity divided by its block's scale (0 in a zero block), in [-1, 1].
    """
    labels = [str(s) for s in ds["beam_state"].values]
    sens = np.asarray(ds["sensitivity"].values, dtype=float)
    taken = np.zeros(len(labels), dtype=bool)
    groups = []
    for title, test in LOM_ROW_GROUPS:
        rows = np.array([i for i, s in enumerate(labels) if test(s) and not taken[i]], dtype=int)
        if rows.size:
            taken[rows] = True
            groups.append((title, rows))
    if not taken.all():
        groups.append(("other", np.flatnonzero(~taken)))
    punits = [str(u) for u in ds["perturbation_unit"].values]
    units = [(u, np.array([j for j, v in enumerate(punits) if v == u], dtype=int)) for u in dict.fromkeys(punits)]
    scale = np.zeros((len(groups), len(units)))
    normalised = np.zeros_like(sens)
    for a, (_, rows) in enumerate(groups):
        for b, (_, cols) in enumerate(units):
            block = sens[np.ix_(rows, cols)]
            scale[a, b] = np.abs(block).max()
            if scale[a, b] > 0:
                normalised[np.ix_(rows, cols)] = block / scale[a, b]
    return {"groups": groups, "units": units, "scale": scale, "normalised": normalised}


def _row_order(blocks: dict) -> np.ndarray:
    return np.concatenate([rows for _, rows in blocks["groups"]])


def lom_heatmap_figure(ds: xr.Dataset):
    """Heat map of the LOM sensitivity matrix, normalised per block (:func:`lom_blocks`), page width.

    Parameters
    ----------
    ds : xarray.Dataset
        ``lom.nc`` (see :func:`lom_blocks`; attribute ``train`` names the telescope).

    Returns
    -------
    matplotlib.figure.Figure
        11.8 in wide (about 1200 px at 100 dpi with the labels): the normalised matrix (rows in group order,
        :func:`lom_blocks`), diverging colour map with symmetric limits [-1, 1], the block scales written beside
        each row group; the image has gid ``"lom"``.
    """
    from matplotlib.figure import Figure

    blocks = lom_blocks(ds)
    order = _row_order(blocks)
    labels = [str(s) for s in ds["beam_state"].values]
    plabels = [str(p).replace("_", " ") for p in ds["perturbation"].values]
    img = blocks["normalised"][order]
    n_r, n_c = img.shape
    fig = Figure(figsize=(11.8, max(4.0, 0.16 * n_r + 2.2)), layout="constrained")
    ax = fig.add_subplot()
    im = ax.imshow(img, cmap="RdBu_r", vmin=-1.0, vmax=1.0, aspect="auto", interpolation="nearest", gid="lom")
    ax.set_yticks(range(n_r), [labels[i] for i in order], fontsize=6.5)
    ax.set_xticks(range(n_c), plabels, fontsize=6.5, rotation=90)
    elements = [p.split(" ")[0] for p in plabels]
    for j in range(1, n_c):
        if elements[j] != elements[j - 1]:
            ax.axvline(j - 0.5, color="0.3", lw=0.6)
    start = 0
    for a, (title, rows) in enumerate(blocks["groups"]):
        if start:
            ax.axhline(start - 0.5, color="k", lw=1.0)
        scales = ", ".join(f"{blocks['scale'][a, b]:.3g} m/{u}" for b, (u, _) in enumerate(blocks["units"]))
        ax.text(1.01, 1.0 - (start + 0.5 * rows.size) / n_r, f"{title}\nmax |S|: {scales}", transform=ax.transAxes,
                fontsize=7, va="center", ha="left")
        start += rows.size
    ax.set_xlabel("rigid-body perturbation (element, DOF: t = translation [m], r = rotation [rad])")
    ax.set_ylabel("beam-state output [m]")
    fig.colorbar(im, ax=ax, location="bottom", pad=0.01, shrink=0.5, aspect=40,
                 label="∂ output / ∂ perturbation ÷ max |∂ output / ∂ perturbation| of its block "
                       "(row group × perturbation unit, max written at the right) [-]")
    ax.set_title(f"Linear optical model, {ds.attrs.get('train', '')}: sensitivity matrix (central differences)",
                 fontsize=10)
    return fig


def lom_figure(ds: xr.Dataset, path: str) -> None:
    """Write the LOM heat map (:func:`lom_heatmap_figure`) as a PNG.

    Parameters
    ----------
    ds : xarray.Dataset
        ``lom.nc``.
    path : str
        Destination PNG (100 dpi: 1200 px wide).
    """
    fig = lom_heatmap_figure(ds)
    fig.savefig(path, dpi=100, format="png", bbox_inches="tight", metadata={"Software": None})
