"""HTML report a person reads: the Figure-8-style scans (any number of cases, page width), the fringe-tracking
loop's Bode / rejection figure, OPD series, per-scan table, pupil fields, LOM heat maps (when given), spectra.

The page is self-contained (figures embedded as PNG data URIs) and written atomically, together with a
``summary.json`` of the headline numbers (white-light-fringe scatter per case, μ², V²).
"""

from __future__ import annotations

import html
import json
import os
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from imod import __version__  # noqa: E402
from imod.report.html import (  # noqa: E402
    PAGE_WIDTH_PX,
    data_uri,
    page_png_data_uri,
    png_data_uri,
    write_atomic,
)


def case_label(ds_vinci) -> str:
    return "with fringe tracking" if int(ds_vinci.attrs.get("fringe_tracking", 0)) else "without fringe tracking"


def summarize(data: dict) -> dict:
    """Headline numbers per case: white-light-fringe positions and scatter, μ², V².

    Parameters
    ----------
    data : dict
        ``{case: {"vinci": Dataset, "drs": Dataset, ...}}``: per case its ``vinci.nc`` (attribute
        ``fringe_tracking``; ``white_light_fringe_opd_true`` [m], dim ``scan``; ``residual_opd`` [m], dim
        ``frame``; ``coupling_efficiency`` [1], dims (``frame``, ``beam``)) and its ``drs.nc``
        (``white_light_fringe_opd`` [m] and ``mu2`` [1], dim ``scan``; scalars ``vis2``, ``vis2_err`` [1]).

    Returns
    -------
    dict
        ``{case: {...}}`` with ``fringe_tracking`` (bool), ``white_light_fringe_opd_m`` and
        ``white_light_fringe_opd_true_m`` (per-scan lists [m], DRS estimate and truth), ``wlf_scatter_m`` and
        ``wlf_scatter_true_m`` (their sample standard deviations [m], 0 for a single scan), ``mu2`` (per-scan
        list [1]), ``vis2`` and ``vis2_err`` [1], ``residual_opd_rms_m`` [m] and ``mean_coupling`` (list over
        beams [1]); plus ``_ratio_wlf_scatter_off_over_on`` (first case without over first case with fringe
        tracking) when both kinds are present.
    """
    out = {}
    for case, d in data.items():
        v, r = d["vinci"], d["drs"]
        wlf_true = v["white_light_fringe_opd_true"].values
        wlf = r["white_light_fringe_opd"].values
        out[case] = {
            "fringe_tracking": bool(int(v.attrs.get("fringe_tracking", 0))),
            "white_light_fringe_opd_m": wlf.tolist(),
            "white_light_fringe_opd_true_m": wlf_true.tolist(),
            "wlf_scatter_m": float(np.std(wlf, ddof=1)) if len(wlf) > 1 else 0.0,
            "wlf_scatter_true_m": float(np.std(wlf_true, ddof=1)) if len(wlf_true) > 1 else 0.0,
            "mu2": r["mu2"].values.tolist(),
            "vis2": float(r["vis2"].values), "vis2_err": float(r["vis2_err"].values),
            "residual_opd_rms_m": float(np.std(v["residual_opd"].values)),
            "mean_coupling": v["coupling_efficiency"].values.mean(axis=0).tolist(),
        }
    ft = [c for c, s in out.items() if s["fringe_tracking"]]
    nft = [c for c, s in out.items() if not s["fringe_tracking"]]
    if ft and nft:
        out["_ratio_wlf_scatter_off_over_on"] = out[nft[0]]["wlf_scatter_m"] / max(out[ft[0]]["wlf_scatter_m"], 1e-15)
    return out


#: Figure 8: cases side by side per row, at most this many columns (more cases: more rows)
FIGURE8_MAX_COLUMNS = 2


def figure8_figure(data: dict, scans_to_plot: int):
    """Figure 8 of the paper for any number of cases: a batch of consecutive scans per case, page width.

    Parameters
    ----------
    data : dict
        ``{case: {"vinci": Dataset, ...}}``; per case ``vinci.nc`` with ``I1`` (frame) [ADU] and attributes
        ``n_scans``, ``frames_per_scan``, ``fringe_tracking``.
    scans_to_plot : int
        Consecutive scans per case (at most the smallest ``n_scans``), one axis each.

    Returns
    -------
    matplotlib.figure.Figure
        ``PAGE_WIDTH_PX / PAGE_DPI`` inches wide (the page width at ``PAGE_DPI``) whatever the number of cases:
        the cases fill a grid of at most :data:`FIGURE8_MAX_COLUMNS` columns, row after row, each case a panel of
        ``n`` stacked scan axes (I1 / batch mean against frame number) whose first axis is titled with the case;
        the height grows with the rows of cases (1.25 in per scan row). The axes carry gids ``"<case>/scan<k>"``.
    """
    from matplotlib.figure import Figure

    from imod.report.html import PAGE_DPI, PAGE_WIDTH_PX

    cases = list(data)
    n = max(1, min(scans_to_plot, min(int(d["vinci"].attrs["n_scans"]) for d in data.values())))
    n_col = min(FIGURE8_MAX_COLUMNS, len(cases))
    n_row = -(-len(cases) // n_col)
    fig = Figure(figsize=(PAGE_WIDTH_PX / PAGE_DPI, n_row * (1.25 * n + 0.55) + 0.45), layout="constrained")
    subs = np.atleast_1d(fig.subfigures(n_row, n_col, squeeze=False)).reshape(n_row, n_col)
    scans = {}                              # per case: frames per scan, I1 / batch mean of the plotted scans
    for case in cases:
        v = data[case]["vinci"]
        fps = int(v.attrs["frames_per_scan"])
        i1 = v["I1"].values
        scans[case] = (fps, (i1 / i1.mean())[: n * fps])
    lo = min(float(x.min()) for _, x in scans.values())    # one intensity scale for every case
    hi = max(float(x.max()) for _, x in scans.values())
    for j in range(len(cases), n_row * n_col):
        subs.flat[j].set_visible(False)
    for sub, case in zip(subs.flat, cases, strict=False):
        v = data[case]["vinci"]
        fps, norm = scans[case]
        axes = sub.subplots(n, 1, sharex=True, sharey=True, squeeze=False)[:, 0]
        for k, ax in enumerate(axes):
            ax.plot(np.arange(1, fps + 1), norm[k * fps:(k + 1) * fps], lw=0.7, color="k")
            ax.set_ylabel(f"scan {k + 1}", fontsize=8)
            ax.tick_params(labelsize=7)
            ax.set_gid(f"{case}/scan{k + 1}")
        axes[0].set_title(f"{case}: {case_label(v)}", fontsize=9)
        axes[-1].set_xlabel("frame number")
        axes[0].set_xlim(1, fps)
        axes[0].set_ylim(lo - 0.05 * (hi - lo), hi + 0.05 * (hi - lo))
    fig.suptitle("VINCI scans, I1 normalised to the batch mean (cf. paper Fig. 8)", fontsize=10)
    return fig


def figure8(data: dict, scans_to_plot: int) -> str:
    """Figure 8 (:func:`figure8_figure`) as a PNG data URI, ``PAGE_WIDTH_PX`` pixels wide.

    Parameters
    ----------
    data : dict
        As for :func:`figure8_figure`.
    scans_to_plot : int
        Consecutive scans per case.

    Returns
    -------
    str
        The data URI.
    """
    return page_png_data_uri(figure8_figure(data, scans_to_plot))


def loop_section(data: dict) -> str:
    """HTML of the fringe-tracking loop: Bode / rejection figure per distinct loop (:func:`imod.control.figures.
    loop_figures`) with the measured rejection of the cases that close it.

    Parameters
    ----------
    data : dict
        ``{case: {"closed_loop": Dataset, ...}}``.

    Returns
    -------
    str
        ``<h2>`` and one ``<figure>`` per loop; empty if no record carries the loop's attributes.
    """
    from imod.control.figures import loop_figures

    figs = loop_figures({case: d["closed_loop"] for case, d in data.items()})
    if not figs:
        return ""
    out = "<h2>Fringe-tracking loop: Bode plot, margins and rejection</h2>"
    for names, fig in figs:
        out += (f'<figure><img src="{page_png_data_uri(fig)}" alt="fringe-tracking loop Bode plot"><figcaption>'
                f"Cases {html.escape(names)}. Open-loop gain L (sensor rate, FSU boxcar + latency + OPD controller + "
                "delay line) with the gain crossover f_c, the gain margin GM (at the -180° phase crossover) and the "
                "phase margin PM; closed-loop rejection |S| = |1/(1+L)| and complementary |T| = |L/(1+L)| (the "
                "sensor-noise transfer: residual OPD = S·piston − T·noise), with the rejection measured on the "
                "simulated record (Welch PSD of the residual over that of the open-loop differential piston; above "
                "|S| where the sensor noise dominates); residual budget |S|²·P_open + |T|²·P_noise against the "
                "simulated residual.</figcaption></figure>")
    return out


def opd_figure(data: dict) -> str:
    fig, ax = plt.subplots(figsize=(9, 3.2))
    for case, d in data.items():
        v = d["vinci"]
        ax.plot(v["time"].values, v["residual_opd"].values * 1e6, lw=0.8, label=f"{case} ({case_label(v)})")
    ax.set_xlabel("time [s]")
    ax.set_ylabel("OPD A−B without scan [µm]")
    ax.legend(fontsize=8)
    ax.grid(alpha=0.3)
    ax.set_title("Residual OPD during the batch", fontsize=10)
    return png_data_uri(fig)


def psd_figure(data: dict) -> str:
    from scipy import signal

    fig, ax = plt.subplots(figsize=(6.5, 4))
    d = next(iter(data.values()))["disturbances"]
    f = d["frequency"].values
    ax.loglog(f, d["psd_differential_piston"].values[0], label="model, differential piston")
    ax.loglog(f, d["psd_piston"].values[0], label="model, single-aperture piston", ls="--")
    p = d["piston_opd"].values
    fs = 1.0 / float(d["time"].values[1] - d["time"].values[0])
    fw, pw = signal.welch(p[0] - p[1], fs=fs, nperseg=min(len(p[0]), 8192))
    ax.loglog(fw[1:], pw[1:], lw=0.6, alpha=0.7, label="realisation (Welch, kept interval)")
    ax.set_xlabel("frequency [Hz]")
    ax.set_ylabel("OPD PSD [m²/Hz]")
    ax.legend(fontsize=8)
    ax.grid(alpha=0.3, which="both")
    return png_data_uri(fig)


def coupling_figure(data: dict) -> str:
    fig, ax = plt.subplots(figsize=(9, 2.8))
    for case, d in data.items():
        v = d["vinci"]
        for b in range(v.sizes["beam"]):
            ax.plot(v["time"].values, v["coupling_efficiency"].values[:, b], lw=0.6,
                    label=f"{case}, beam {str(v['beam_station'].values[b])}")
    ax.set_xlabel("time [s]")
    ax.set_ylabel("coupling ρ")
    ax.legend(fontsize=7, ncol=2)
    ax.grid(alpha=0.3)
    return png_data_uri(fig)


def lom_section(paths: list) -> str:
    """HTML of the LOM sensitivity heat maps (PNG files, embedded), one per telescope type.

    Parameters
    ----------
    paths : list of str
        ``results/telescopes/<T>/optics/lom_sensitivity.png`` files (the type is the third path part from the end).

    Returns
    -------
    str
        ``<h2>`` and one ``<figure>`` per file; empty without files.
    """
    out = ""
    for p in paths:
        kind = Path(p).parts[-3]
        out += (f'<figure><img src="{data_uri(Path(p).read_bytes())}" alt="LOM sensitivity {html.escape(kind)}">'
                f"<figcaption>Linear optical model of the {html.escape(kind)} train: sensitivity of the beam state "
                "(lateral pupil shift and size, Zernike coefficients, image position at the foci) to the rigid-body "
                "translations and rotations of each mirror (central differences), each block (row group × "
                "perturbation unit) divided by its largest |value|, written beside it.</figcaption></figure>")
    return "<h2>Optical sensitivity (linear optical model)</h2>" + out if out else ""


def build_report(data: dict, html_path: str, summary_path: str, *, title: str, scans_to_plot: int = 5,
                 drs_reports: dict | None = None, pupil_figures: list | None = None,
                 lom_figures: list | None = None) -> dict:
    """Write the HTML report and the JSON summary; return the summary.

    Parameters
    ----------
    data : dict
        {case: {"vinci": Dataset, "closed_loop": Dataset, "drs": Dataset, "disturbances": Dataset}}.
    html_path, summary_path : str
        Output HTML page (``results/report/index.html``, self-contained) and JSON summary (``summary.json``).
    title : str
        Page title and heading.
    scans_to_plot : int
        Number of consecutive scans per case in the Figure-8 panel (at most the smallest ``n_scans`` of the
        cases); default 5.
    drs_reports : dict, optional
        {case: path of the case's DRS visibility report}; linked relative to ``html_path``.
    pupil_figures : list of str, optional
        PNG files of the static exit-pupil fields (paper Fig. 1) of the telescope types in use; embedded.
    lom_figures : list of str, optional
        PNG files of the LOM sensitivity heat maps (:func:`imod.optics.figures.lom_figure`,
        ``results/telescopes/<T>/optics/lom_sensitivity.png``) of the telescope types in use; embedded.

    Returns
    -------
    dict
        The summary written to ``summary_path`` (see :func:`summarize`).
    """
    summary = summarize(data)
    rows = []
    for case, s in summary.items():
        if case.startswith("_"):
            continue
        for k, (w, wt, m) in enumerate(zip(s["white_light_fringe_opd_m"], s["white_light_fringe_opd_true_m"],
                                           s["mu2"], strict=True)):
            rows.append(f"<tr><td>{html.escape(case)}</td><td>{k + 1}</td><td>{w * 1e6:.3f}</td>"
                        f"<td>{wt * 1e6:.3f}</td><td>{m:.4f}</td></tr>")
    stats = []
    for case, s in summary.items():
        if case.startswith("_"):
            continue
        stats.append(f"<tr><td>{html.escape(case)}</td><td>{'on' if s['fringe_tracking'] else 'off'}</td>"
                     f"<td>{s['wlf_scatter_m'] * 1e6:.3f}</td><td>{s['wlf_scatter_true_m'] * 1e6:.3f}</td>"
                     f"<td>{s['residual_opd_rms_m'] * 1e6:.3f}</td><td>{s['vis2']:.4f} ± {s['vis2_err']:.4f}</td>"
                     f"<td>{', '.join(f'{c:.3f}' for c in s['mean_coupling'])}</td></tr>")
    links = ""
    if drs_reports:
        base = Path(html_path).resolve().parent
        items = "".join(
            f'<li><a href="{html.escape(os.path.relpath(Path(p).resolve(), base))}">{html.escape(c)}</a></li>'
            for c, p in drs_reports.items())
        links = f"<h2>Visibility reports (DRS)</h2><ul>{items}</ul>"
    pupils = ""
    for p in pupil_figures or []:
        uri = data_uri(Path(p).read_bytes())
        kind = Path(p).parts[-3]
        pupils += (f'<figure><img src="{uri}" alt="pupil field {html.escape(kind)}"><figcaption>Static exit-pupil '
                   f"field of the {html.escape(kind)} arms, amplitude and phase of the s and p components (cf. paper "
                   "Fig. 1), ray traced through the train with the VCM adjusted.</figcaption></figure>")
    if pupils:
        pupils = "<h2>Static exit-pupil fields (paper Figure 1)</h2>" + pupils
    pupils += lom_section(lom_figures or [])
    ratio = summary.get("_ratio_wlf_scatter_off_over_on")
    ratio_txt = f"<p>White-light-fringe scatter ratio (off / on): <b>{ratio:.1f}</b></p>" if ratio else ""
    page = f"""<!DOCTYPE html>
<html><head><meta charset="utf-8"><title>{html.escape(title)}</title>
<style>body{{font-family:sans-serif;max-width:{PAGE_WIDTH_PX}px;margin:auto}} table{{border-collapse:collapse}}
img{{max-width:100%;height:auto}} figure{{margin:1em 0}}
td,th{{border:1px solid #999;padding:2px 8px;text-align:right}} figcaption{{font-size:90%;color:#333}}</style>
</head><body>
<h1>{html.escape(title)}</h1>
<p>Generated by imod {html.escape(__version__)}. Cases: {', '.join(html.escape(c) for c in data)}.</p>
{'<p><a href="validation.html">Validation: model vs published VLTI measurements</a></p>'
 if any(d['closed_loop'].attrs.get('model') == 'integrated' for d in data.values()) else ''}
<h2>Fringe scans (paper Figure 8)</h2>
<figure><img src="{figure8(data, scans_to_plot)}" alt="VINCI scans"><figcaption>Consecutive VINCI K-band scans,
intensity I1 normalised to the batch mean, against frame number (800 Hz, 512 frames, 225 µm sawtooth). Without
fringe tracking the atmospheric piston moves the white-light fringe from scan to scan; with FINITO + OPDC + DL
it stays put.</figcaption></figure>
<h2>Batch statistics</h2>
<table><tr><th>case</th><th>FT</th><th>WLF scatter (DRS) [µm]</th><th>WLF scatter (true) [µm]</th>
<th>residual OPD rms [µm]</th><th>V² (μ², uncalibrated)</th><th>mean coupling ρ</th></tr>
{''.join(stats)}</table>
{ratio_txt}
{loop_section(data)}
<h2>Per-scan white-light-fringe position and μ²</h2>
<table><tr><th>case</th><th>scan</th><th>WLF OPD, DRS [µm]</th><th>WLF OPD, true [µm]</th><th>μ²</th></tr>
{''.join(rows)}</table>
{links}
{pupils}
<h2>OPD time series</h2>
<figure><img src="{opd_figure(data)}" alt="OPD"><figcaption>OPD between the two beams (scan removed) during
the batch, with and without the fringe-tracking loop.</figcaption></figure>
<h2>Fiber coupling</h2>
<figure><img src="{coupling_figure(data)}" alt="coupling"><figcaption>Coupling efficiency into the VINCI fibers
(uncorrected siderostat tip/tilt; flat-top optimum 0.8145).</figcaption></figure>
<h2>Piston spectra</h2>
<figure><img src="{psd_figure(data)}" alt="PSD"><figcaption>Model one-sided OPD spectra (Conan et al. 1995 with
the baseline cross-spectrum) and the realised differential piston.</figcaption></figure>
</body></html>
"""
    write_atomic(html_path, page)
    write_atomic(summary_path, json.dumps(summary, indent=2, sort_keys=True))
    return summary
