"""Visibility report of one reduced VINCI batch (``drs.nc``): figures with captions and the rejection table.

Written by rule ``drs_report`` as ``results/{cases,observations}/<name>/drs_report.html`` with four PNGs beside
it (also registered in the Snakemake report, category "DRS"):

1. μ² per scan (Fourier and wavelet estimators), accepted and rejected scans, batch value ± bootstrap error;
2. histogram of the per-scan μ² (accepted vs rejected);
3. Fourier vs wavelet μ² per scan (Kervella et al. 2004 compare both);
4. transfer function: calibrator μ², its broadband model V² and T² = μ²_cal/V²_model, the target μ² and the
   calibrated V² with statistical and systematic errors — or a statement that no calibrator is configured.
"""

from __future__ import annotations

import html
import os

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import xarray as xr  # noqa: E402

from imod.io.atomic import atomic_path  # noqa: E402
from imod.report.html import file_data_uri as _embedded  # noqa: E402


def _save(fig, path: str | os.PathLike) -> None:
    with atomic_path(path) as tmp:
        fig.savefig(tmp, format="png", dpi=110, metadata={"Software": None})
    plt.close(fig)


def _f(ds: xr.Dataset, name: str) -> float:
    return float(ds[name].values) if name in ds else float("nan")


def summary(ds: xr.Dataset) -> dict:
    """Scalars of the report (also convenient for the main report): counts, μ², V², T².

    Parameters
    ----------
    ds : xarray.Dataset
        Output of :func:`imod.pipeline.drs.drs_stage` (``drs.nc``).

    Returns
    -------
    dict
        ``n_scans``, ``n_accepted``, ``vis2``, ``vis2_err``, ``vis2_fourier``, ``vis2_wavelet``, ``calibrated``,
        ``estimator``; when calibrated also ``vis2_calibrated`` and its errors, ``transfer_function`` and its
        error, ``calibrator_model_vis2``, ``calibrator_mu2`` (NaN where absent).
    """
    acc = ds["accepted"].values.astype(bool)
    out = {
        "n_scans": int(ds.sizes["scan"]), "n_accepted": int(acc.sum()),
        "vis2": _f(ds, "vis2"), "vis2_err": _f(ds, "vis2_err"),
        "vis2_fourier": _f(ds, "vis2_fourier"), "vis2_wavelet": _f(ds, "vis2_wavelet"),
        "calibrated": bool(ds.attrs.get("calibrated", 0)),
        "estimator": str(ds.attrs.get("estimator", "fourier")),
    }
    if out["calibrated"]:
        for k in ("vis2_calibrated", "vis2_calibrated_err", "vis2_calibrated_err_stat", "vis2_calibrated_err_sys",
                  "transfer_function", "transfer_function_err", "calibrator_model_vis2", "calibrator_mu2"):
            out[k] = _f(ds, k)
    return out


def drs_report(ds: xr.Dataset, html_path: str | os.PathLike, *, mu2_png: str | os.PathLike,
               histogram_png: str | os.PathLike, wavelet_png: str | os.PathLike,
               transfer_png: str | os.PathLike, title: str = "VINCI visibility report") -> dict:
    """Write the visibility report of a reduced batch.

    Parameters
    ----------
    ds : xarray.Dataset
        Output of :func:`imod.pipeline.drs.drs_stage` (``drs.nc``).
    html_path : path-like
        HTML file; the PNGs are referenced by file name, so write them in the same directory.
    mu2_png, histogram_png, wavelet_png, transfer_png : path-like
        The four figures.
    title : str
        Page title.

    Returns
    -------
    dict
        :func:`summary` of the batch.
    """
    s = summary(ds)
    mu2 = ds["mu2"].values
    mu2w = ds["mu2_wavelet"].values if "mu2_wavelet" in ds else np.full_like(mu2, np.nan)
    acc = ds["accepted"].values.astype(bool)
    k = np.arange(mu2.size)
    est = s["estimator"]

    fig, ax = plt.subplots(figsize=(7, 3.6))
    ax.plot(k[acc], mu2[acc], "o", ms=4, label="Fourier, accepted")
    ax.plot(k[~acc], mu2[~acc], "x", color="C3", ms=6, label="Fourier, rejected")
    ax.plot(k, mu2w, ".", color="C2", ms=3, label="wavelet")
    ax.axhline(s["vis2"], color="k", lw=1, label=f"batch ({est}) {s['vis2']:.4f} ± {s['vis2_err']:.4f}")
    ax.axhspan(s["vis2"] - s["vis2_err"], s["vis2"] + s["vis2_err"], color="k", alpha=0.15)
    ax.set_xlabel("scan")
    ax.set_ylabel("μ² (squared coherence factor)")
    ax.legend(fontsize=7)
    fig.tight_layout()
    _save(fig, mu2_png)

    fig, ax = plt.subplots(figsize=(5, 3.4))
    finite = np.isfinite(mu2)
    bins = np.histogram_bin_edges(mu2[finite], bins=min(40, max(5, int(np.sqrt(finite.sum())) + 1))) \
        if finite.any() else 10
    ax.hist(mu2[acc & finite], bins=bins, alpha=0.7, label=f"accepted ({int(acc.sum())})")
    if (~acc & finite).any():
        ax.hist(mu2[~acc & finite], bins=bins, alpha=0.7, color="C3", label=f"rejected ({int((~acc).sum())})")
    ax.set_xlabel("Fourier μ² per scan")
    ax.set_ylabel("scans")
    ax.legend(fontsize=7)
    fig.tight_layout()
    _save(fig, histogram_png)

    fig, ax = plt.subplots(figsize=(4.2, 4.0))
    ax.plot(mu2[acc], mu2w[acc], "o", ms=4, label="accepted")
    ax.plot(mu2[~acc], mu2w[~acc], "x", color="C3", label="rejected")
    both = np.concatenate([mu2[np.isfinite(mu2)], mu2w[np.isfinite(mu2w)]])
    if both.size:
        lo, hi = float(both.min()), float(both.max())
        ax.plot([lo, hi], [lo, hi], "k-", lw=0.8, label="1:1")
    ax.set_xlabel("Fourier μ²")
    ax.set_ylabel("wavelet μ²")
    ax.legend(fontsize=7)
    fig.tight_layout()
    _save(fig, wavelet_png)

    fig, ax = plt.subplots(figsize=(5.4, 3.4))
    if s["calibrated"]:
        names = ["μ² calibrator", "V² model (cal)", "T²", "μ² target", "V² target"]
        vals = [s["calibrator_mu2"], s["calibrator_model_vis2"], s["transfer_function"], s["vis2"],
                s["vis2_calibrated"]]
        errs = [np.nan, np.nan, s["transfer_function_err"], s["vis2_err"], s["vis2_calibrated_err"]]
        ax.errorbar(range(5), vals, yerr=np.nan_to_num(errs), fmt="o", capsize=3)
        ax.set_xticks(range(5), names, fontsize=7)
        ax.set_ylabel("dimensionless")
    else:
        ax.text(0.5, 0.5, "no calibrator configured (drs.calibrator):\nthe OIFITS holds the uncalibrated μ²",
                ha="center", va="center", transform=ax.transAxes)
        ax.set_axis_off()
    fig.tight_layout()
    _save(fig, transfer_png)

    rej = [(int(i), float(mu2[i]), str(ds["reject_reason"].values[i])) for i in np.flatnonzero(~acc)]
    rows = "".join(f"<tr><td>{i}</td><td>{m:.4f}</td><td>{html.escape(r)}</td></tr>" for i, m, r in rej) \
        or "<tr><td colspan=3>none</td></tr>"
    if s["calibrated"]:
        cal = (f"<p>Calibrated with {html.escape(str(ds.attrs.get('calibrator')))} "
               f"(uniform disk {ds.attrs.get('calibrator_diameter_mas')} mas): T² = {s['transfer_function']:.4f} ± "
               f"{s['transfer_function_err']:.4f}; <b>V² = {s['vis2_calibrated']:.4f} ± "
               f"{s['vis2_calibrated_err_stat']:.4f} (stat) ± {s['vis2_calibrated_err_sys']:.4f} (sys)</b>.</p>")
    else:
        cal = "<p>No calibrator configured: <code>vis2.oifits</code> holds μ² (CALSTAT = 'U').</p>"
    a = ds.attrs
    page = f"""<!DOCTYPE html><html><head><meta charset="utf-8"><title>{html.escape(title)}</title>
<style>body{{font-family:sans-serif;max-width:60em;margin:auto}} figure{{margin:1em 0}}
figcaption{{font-size:90%;color:#333}} td,th{{padding:2px 8px;border-bottom:1px solid #ddd}}</style></head><body>
<h1>{html.escape(title)}</h1>
<p>Source file <code>{html.escape(str(a.get('source_file', '')))}</code>,
object {html.escape(str(a.get('object', '')))},
fringe tracker {html.escape(str(a.get('fringe_tracker', '')))}; {s['n_accepted']} of {s['n_scans']} scans accepted.
Batch μ² ({est}) = <b>{s['vis2']:.4f} ± {s['vis2_err']:.4f}</b> (bootstrap, {a.get('bootstrap_samples')} resamples);
Fourier {s['vis2_fourier']:.4f}, wavelet {s['vis2_wavelet']:.4f}.
Band {a.get('band_min_m', 0) * 1e6:.2f}–{a.get('band_max_m', 0) * 1e6:.2f} µm,
shape {html.escape(str(a.get('band_shape', '')))}; κ from {html.escape(str(a.get('kappa_source', '')))};
bias {html.escape(str(a.get('bias_method', '')))};
{a.get('background_frames', 0)} background frames.</p>
{cal}
<figure><img src="{_embedded(mu2_png)}" alt="{os.path.basename(mu2_png)}">
<figcaption>Figure 1. Squared coherence factor μ² per scan: Fourier
estimator (circles accepted, crosses rejected) and wavelet estimator (dots); line and band: batch mean and its
bootstrap standard error.</figcaption></figure>
<figure><img src="{_embedded(histogram_png)}" alt="{os.path.basename(histogram_png)}">
<figcaption>Figure 2. Histogram of the per-scan Fourier μ² of the
accepted and rejected scans.</figcaption></figure>
<figure><img src="{_embedded(wavelet_png)}" alt="{os.path.basename(wavelet_png)}">
<figcaption>Figure 3. Wavelet vs Fourier μ² per scan. The wavelet
estimator integrates |W|² over the fringe band and a ±{a.get('wavelet_window', 2.5)} coherence-length window
around the packet; scans off the 1:1 line carry energy outside the packet (piston) or have a distorted packet.
</figcaption></figure>
<figure><img src="{_embedded(transfer_png)}" alt="{os.path.basename(transfer_png)}">
<figcaption>Figure 4. Transfer function: calibrator μ², its
broadband uniform-disk model V², T² = μ²_cal / V²_model, the target μ² and calibrated V² (total error).
</figcaption></figure>
<h2>Rejected scans</h2><table><tr><th>scan</th><th>μ²</th><th>reason</th></tr>{rows}</table>
</body></html>
"""
    with atomic_path(html_path) as tmp, open(tmp, "w", encoding="utf-8") as fh:
        fh.write(page)
    return s
