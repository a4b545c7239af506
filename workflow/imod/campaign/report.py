"""Campaign report: figures of the aggregate (residual OPD and V² against magnitude and seeing, coupling,
rejected scans), the summary JSON and the HTML page. The numbers come from :mod:`imod.campaign.aggregate`.
"""


from __future__ import annotations

import html
import json

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import matplotlib.ticker  # noqa: E402
import numpy as np  # noqa: E402
import xarray as xr  # noqa: E402

from imod import __version__  # noqa: E402
from imod.campaign.aggregate import METRICS, runtime_table, two_regime_fit  # noqa: E402
from imod.report.html import data_uri, png_bytes, write_atomic  # noqa: E402


# ------------------------------------------------------------------------------------------------ figures
def _series(ds: xr.Dataset, x: str, group: str, metric: str):
    """Yield (group value, x values, mean, std) over conditions, grouped by ``group``, sorted by x."""
    xs = ds[f"condition_{x}"].values
    gs = ds[f"condition_{group}"].values
    for g in np.unique(gs):
        sel = np.nonzero(gs == g)[0]
        sel = sel[np.argsort(xs[sel])]
        yield g, xs[sel], ds[f"{metric}_mean"].values[sel], ds[f"{metric}_std"].values[sel]


def _errorbar(ax, x, y, e, label):
    e = np.where(np.isfinite(e), e, 0.0)
    ax.errorbar(x, y, yerr=e, marker="o", ms=5, capsize=4, lw=1.2, label=label)


def figure_opd_vs_magnitude(ds: xr.Dataset) -> tuple[bytes, dict]:
    """Residual OPD rms against magnitude per seeing, with the two-regime fit at each seeing.

    Parameters
    ----------
    ds : xarray.Dataset
        The campaign aggregate (:func:`imod.campaign.aggregate.aggregate`, ``aggregate.nc``): uses
        ``condition_magnitude`` [mag], ``condition_seeing`` [arcsec], ``condition_fringe_tracking``,
        ``residual_opd_rms_mean`` and ``residual_opd_rms_std`` [m] (dim ``condition``) and the attribute
        ``magnitude_key``.

    Returns
    -------
    png : bytes
        The figure as PNG bytes (one series per seeing and fringe-tracking state, error bars ±1 sample standard
        deviation over the seeds, OPD plotted in nm).
    fits : dict
        ``{f"{seeing:.3f}": {"sigma_floor_m": float, "sigma_noise_at_m0_m": float}}``: the two-regime fit
        (:func:`imod.campaign.aggregate.two_regime_fit`, ``m_ref = 0``) [m] of the condition means, per seeing
        [arcsec] with fringe tracking on and at least two distinct magnitudes.
    """
    fig, ax = plt.subplots(figsize=(6.4, 4.4))
    fits = {}
    for ft in np.unique(ds["condition_fringe_tracking"].values):
        sub = ds.isel(condition=np.nonzero(ds["condition_fringe_tracking"].values == ft)[0])
        for s, x, y, e in _series(sub, "magnitude", "seeing", "residual_opd_rms"):
            lab = f'seeing {s:.2f}", FT {"on" if ft else "off"}'
            _errorbar(ax, x, y * 1e9, e * 1e9, lab)
            if ft and len(np.unique(x)) >= 2:
                floor, noise = two_regime_fit(x, y, m_ref=0.0)
                fits[f"{s:.3f}"] = {"sigma_floor_m": floor, "sigma_noise_at_m0_m": noise}
                mm = np.linspace(x.min() - 0.5, x.max() + 0.5, 100)
                ax.plot(mm, np.sqrt(floor**2 + noise**2 * 10 ** (0.4 * mm)) * 1e9, ls=":", color="0.4", lw=1)
    ax.set_yscale("log")
    ax.yaxis.set_major_formatter(matplotlib.ticker.ScalarFormatter())
    ax.yaxis.set_minor_formatter(matplotlib.ticker.ScalarFormatter())
    ax.set_xlabel(f"magnitude ({ds.attrs['magnitude_key']})")
    ax.set_ylabel("residual OPD rms [nm]")
    ax.set_title("Residual OPD vs magnitude (±1σ over seeds; dotted: two-regime fit)", fontsize=9)
    ax.grid(alpha=0.3, which="both")
    ax.legend(fontsize=7)
    return png_bytes(fig), fits


def _figure_metric(ds: xr.Dataset, x: str, group: str, metric: str, ylabel: str, title: str,
                   scale: float = 1.0, xlabel: str = "") -> bytes:
    fig, ax = plt.subplots(figsize=(6.4, 4.4))
    for ft in np.unique(ds["condition_fringe_tracking"].values):
        sub = ds.isel(condition=np.nonzero(ds["condition_fringe_tracking"].values == ft)[0])
        for g, xv, y, e in _series(sub, x, group, metric):
            unit = '"' if group == "seeing" else " mag"
            _errorbar(ax, xv, y * scale, e * scale, f'{group} {g:.2f}{unit}, FT {"on" if ft else "off"}')
    ax.set_xlabel(xlabel or x)
    ax.set_ylabel(ylabel)
    ax.set_title(title, fontsize=9)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7)
    return png_bytes(fig)


def campaign_figures(ds: xr.Dataset) -> tuple[dict[str, bytes], dict]:
    """All campaign figures as PNG bytes, keyed by file stem; plus the two-regime fit parameters.

    Parameters
    ----------
    ds : xarray.Dataset
        The campaign aggregate (:func:`imod.campaign.aggregate.aggregate`, ``aggregate.nc``), dim ``condition``
        with the ``condition_<parameter>`` and ``<metric>_mean``/``<metric>_std`` variables and the attributes
        ``magnitude_key`` and ``reference_wavelength_m`` [m].

    Returns
    -------
    figures : dict of str to bytes
        PNG bytes keyed by file stem: ``opd_vs_magnitude``, ``opd_vs_seeing``, ``vis2_vs_magnitude``,
        ``vis2_vs_seeing``, ``coupling_vs_seeing``, ``rejected_vs_magnitude``.
    fits : dict
        The two-regime fit per seeing, as returned by :func:`figure_opd_vs_magnitude`.
    """
    mag = f"magnitude ({ds.attrs['magnitude_key']})"
    see = f'seeing FWHM at {ds.attrs["reference_wavelength_m"] * 1e6:.1f} µm ["]'
    opd, fits = figure_opd_vs_magnitude(ds)
    figs = {
        "opd_vs_magnitude": opd,
        "opd_vs_seeing": _figure_metric(ds, "seeing", "magnitude", "residual_opd_rms", "residual OPD rms [nm]",
                                        "Residual OPD vs seeing (±1σ over seeds)", 1e9, see),
        "vis2_vs_magnitude": _figure_metric(ds, "magnitude", "seeing", "vis2", "V² (μ², uncalibrated)",
                                            "V² vs magnitude (±1σ over seeds)", 1.0, mag),
        "vis2_vs_seeing": _figure_metric(ds, "seeing", "magnitude", "vis2", "V² (μ², uncalibrated)",
                                         "V² vs seeing (±1σ over seeds)", 1.0, see),
        "coupling_vs_seeing": _figure_metric(ds, "seeing", "magnitude", "coupling_efficiency",
                                             "mean coupling efficiency ρ", "Fiber coupling vs seeing (±1σ)", 1.0,
                                             see),
        "rejected_vs_magnitude": _figure_metric(ds, "magnitude", "seeing", "rejected_fraction",
                                                "fraction of rejected scans", "Rejected scans (±1σ over seeds)",
                                                1.0, mag),
    }
    return figs, fits


# ------------------------------------------------------------------------------------------------- report
def summary_dict(ds: xr.Dataset, fits: dict) -> dict:
    """JSON-able per-condition statistics and the two-regime fit (deterministic: no run times).

    Parameters
    ----------
    ds : xarray.Dataset
        The campaign aggregate (:func:`imod.campaign.aggregate.aggregate`), dim ``condition``.
    fits : dict
        The two-regime fit per seeing from :func:`campaign_figures` (stored as given).

    Returns
    -------
    dict
        ``{"conditions": {condition: row}, "two_regime_fit": fits}``; each row holds ``magnitude`` [mag],
        ``r0`` [m], ``seeing`` [arcsec], ``fringe_tracking`` (1.0 or 0.0), ``n_replicates`` (int) and, for each
        metric of :data:`imod.campaign.aggregate.METRICS`, ``<metric>_mean`` and ``<metric>_std`` (in the
        metric's units, NaN where undefined).
    """
    out = {"conditions": {}, "two_regime_fit": fits}
    for i, k in enumerate(ds["condition"].values.tolist()):
        row = {p: float(ds[f"condition_{p}"].values[i]) for p in ("magnitude", "r0", "seeing", "fringe_tracking")}
        row["n_replicates"] = int(ds["n_replicates"].values[i])
        for m in METRICS:
            row[f"{m}_mean"] = float(ds[f"{m}_mean"].values[i])
            row[f"{m}_std"] = float(ds[f"{m}_std"].values[i])
        out["conditions"][k] = row
    return out


def build_campaign_report(ds: xr.Dataset, benchmark_files: list[str], *, name: str, html_path: str, summary_path: str,
                          runtimes_path: str, figure_paths: dict[str, str]) -> dict:
    """Write the campaign's figures (PNG), ``summary.json``, ``runtimes.tsv`` and the HTML page.

    ``benchmark_files`` are the Snakemake benchmark TSVs of the campaign's jobs (see :func:`runtime_table`).

    Everything except ``runtimes.tsv`` and the run-time table of the page is a deterministic function of the
    aggregate, so a campaign run locally and on a cluster gives identical figures and summary.

    Parameters
    ----------
    ds : xarray.Dataset
        The campaign aggregate (:func:`imod.campaign.aggregate.aggregate`, ``aggregate.nc``).
    benchmark_files : list of str
        Paths of the Snakemake benchmark TSVs of the campaign's jobs (``results/benchmarks/<rule>/<case>.tsv``);
        missing files are skipped.
    name : str
        Campaign name (page title and heading).
    html_path : str
        Output HTML page (``results/campaigns/<name>/report.html``), self-contained (figures as data URIs).
    summary_path : str
        Output ``summary.json``: the return value, as JSON.
    runtimes_path : str
        Output ``runtimes.tsv``: the rows of :func:`runtime_table`, one per rule.
    figure_paths : dict of str to str
        ``{file stem: PNG path}`` of the figures to write; the stems are keys of :func:`campaign_figures`.

    Returns
    -------
    dict
        The summary written to ``summary_path`` (see :func:`summary_dict`).
    """
    runtimes = runtime_table(benchmark_files)
    figs, fits = campaign_figures(ds)
    for stem, path in figure_paths.items():
        write_atomic(path, figs[stem])
    summary = summary_dict(ds, fits)
    write_atomic(summary_path, json.dumps(summary, indent=2, sort_keys=True, allow_nan=True))
    cols = ["rule", "jobs", "total_s", "mean_s", "max_s", "max_rss_mb"]
    tsv = "\t".join(cols) + "\n" + "".join(
        "\t".join(str(r[c]) if c in ("rule", "jobs") else f"{r[c]:.3f}" for c in cols) + "\n" for r in runtimes)
    write_atomic(runtimes_path, tsv)

    def fmt(v, scale=1.0, nd=3):
        return "–" if not np.isfinite(v) else f"{v * scale:.{nd}f}"

    rows = []
    for k, r in summary["conditions"].items():
        rows.append(
            f"<tr><td>{html.escape(k)}</td><td>{r['magnitude']:.2f}</td><td>{r['seeing']:.2f}</td>"
            f"<td>{'on' if r['fringe_tracking'] else 'off'}</td><td>{r['n_replicates']}</td>"
            f"<td>{fmt(r['residual_opd_rms_mean'], 1e9, 1)} ± {fmt(r['residual_opd_rms_std'], 1e9, 1)}</td>"
            f"<td>{fmt(r['vis2_mean'])} ± {fmt(r['vis2_std'])}</td>"
            f"<td>{fmt(r['coupling_efficiency_mean'])} ± {fmt(r['coupling_efficiency_std'])}</td>"
            f"<td>{fmt(r['rejected_fraction_mean'], 1, 2)}</td></tr>")
    rt = "".join(f"<tr><td>{html.escape(r['rule'])}</td><td>{r['jobs']}</td><td>{r['total_s']:.1f}</td>"
                 f"<td>{r['mean_s']:.2f}</td><td>{r['max_s']:.2f}</td><td>{fmt(r['max_rss_mb'], 1, 0)}</td></tr>"
                 for r in runtimes)
    fit_txt = "; ".join(f'seeing {float(s):.2f}": σ_floor = {fmt(v["sigma_floor_m"], 1e9, 1)} nm, '
                        f'σ_noise(m=0) = {fmt(v["sigma_noise_at_m0_m"], 1e9, 2)} nm' for s, v in fits.items())

    def img(stem, caption):
        return (f'<figure><img src="{data_uri(figs[stem])}" alt="{stem}">'
                f"<figcaption>{caption}</figcaption></figure>")

    page = f"""<!DOCTYPE html>
<html><head><meta charset="utf-8"><title>Campaign {html.escape(name)}</title>
<style>body{{font-family:sans-serif;max-width:1200px;margin:auto}} table{{border-collapse:collapse}}
td,th{{border:1px solid #999;padding:2px 8px;text-align:right}} figure{{display:inline-block;margin:6px}}
figcaption{{font-size:85%;color:#333;max-width:600px}}</style></head><body>
<h1>Campaign <code>{html.escape(name)}</code></h1>
<p>Generated by imod {html.escape(__version__)}: {ds.sizes['case']} cases in {ds.sizes['condition']} conditions.
Error bars: ±1 sample standard deviation over the Monte-Carlo seeds of a condition (atmosphere, fringe-sensor
and detector noise seeds offset together).</p>
<h2>Fringe tracking against magnitude and seeing</h2>
{img("opd_vs_magnitude", "Residual OPD rms during the batch against magnitude. Expected shape (Choquet et al. "
     "2014, A&A 569, A2): flat at bright magnitudes (atmospheric residual of the finite loop bandwidth), rising "
     "where the fringe-sensor noise dominates. Dotted: σ² = σ_floor² + σ_n² 10^(0.4 m). Fit: " + html.escape(fit_txt))}
{img("opd_vs_seeing", "Residual OPD rms against seeing: the bright-star floor grows with the piston PSD, "
     "∝ r0^(-5/3).")}
<h2>Visibility and scan rejection</h2>
{img("vis2_vs_magnitude", "DRS V² (uncalibrated μ²) against magnitude.")}
{img("vis2_vs_seeing", "DRS V² against seeing.")}
{img("rejected_vs_magnitude", "Fraction of scans rejected by the DRS selection (photometry, fringe frequency, "
     "envelope).")}
<h2>Fiber coupling</h2>
{img("coupling_vs_seeing", "Mean coupling into the VINCI fibers against seeing (no tip/tilt correction on the "
     "siderostats; flat-top optimum 0.8145).")}
<h2>Per-condition table</h2>
<table><tr><th>condition</th><th>magnitude</th><th>seeing ["]</th><th>FT</th><th>seeds</th>
<th>OPD rms [nm]</th><th>V²</th><th>coupling ρ</th><th>rejected</th></tr>{''.join(rows)}</table>
<h2>Run times per rule (from results/benchmarks/)</h2>
<p>Wall time per stage and case (depends on the machine and the load): with campaign.chain (the default, one job per
condition) the stage's time inside the chain process, start-up and imports counted in the first case of each
chain, max RSS the process's peak so far; with campaign.chain: false, the stage job as measured by Snakemake's
benchmark directive.</p>
<table><tr><th>rule</th><th>jobs</th><th>total [s]</th><th>mean [s]</th><th>max [s]</th><th>max RSS [MB]</th></tr>
{rt}</table>
</body></html>
"""
    write_atomic(html_path, page)
    return summary
