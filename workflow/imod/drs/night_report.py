"""Report page of a night (``results/nights/<night>/report.html``) from its per-file table ``night.nc``.

Figures (PNGs beside the page, also in the Snakemake report, category "Night"):

1. transfer function over the night: each calibrator observation's T² (statistical error bars; one marker per
   calibrator star), the interpolation used (:mod:`imod.drs.night`) and the targets' interpolated T²;
2. calibrated V² per target against projected baseline, with the fitted uniform-disk model;
3. VINCI quality checks, one row per reduced file: the fringe power spectrum of one scan with the fringe band
   and the noise-bias fit a + b f over the bias windows (pndrs; :func:`imod.drs.fourier.reduce_batch` step 5),
   the wavelet map |W|² of the scan (complex Morlet, :func:`imod.drs.wavelet.cwt`) and the P_A, P_B photometry.

Tables: the night's flags, files not used (with their sheet row and reason), rejected scans and reasons.
"""

from __future__ import annotations

import html
import os

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import xarray as xr  # noqa: E402

from imod.drs.calibration import uniform_disk_vis2_broadband  # noqa: E402
from imod.drs.night import CalibratorPoint, fit_uniform_disk, interpolate_transfer_function  # noqa: E402
from imod.drs.wavelet import cwt  # noqa: E402
from imod.io.atomic import atomic_path  # noqa: E402
from imod.report.html import file_data_uri as _embedded  # noqa: E402


def _save(fig, path: str | os.PathLike) -> None:
    with atomic_path(path) as tmp:
        fig.savefig(tmp, format="png", dpi=100, metadata={"Software": None})
    plt.close(fig)


def _strs(ds: xr.Dataset, name: str) -> list[str]:
    return [str(v) for v in ds[name].values]


def _points(ds: xr.Dataset) -> list[CalibratorPoint]:
    """Calibrator observations of the table (the systematic derivative is not needed for the curve)."""
    role, t2 = _strs(ds, "role"), ds["t2"].values
    return [CalibratorPoint(mjd=float(ds["mjd"].values[i]), t2=float(t2[i]), t2_err=float(ds["t2_err_stat"][i]),
                            dt2_dtheta=0.0, star=_strs(ds, "object")[i], theta_err_mas=0.0,
                            model_vis2=float(ds["cal_model_vis2"][i]))
            for i in range(ds.sizes["input"]) if role[i] == "calibrator" and np.isfinite(t2[i])]


def _tf_figure(ds: xr.Dataset, path: str | os.PathLike) -> None:
    fig, ax = plt.subplots(figsize=(7, 3.6))
    pts = _points(ds)
    mjd0 = np.floor(np.nanmin(ds["mjd"].values)) if np.isfinite(ds["mjd"].values).any() else 0.0
    hours = (ds["mjd"].values - mjd0) * 24.0
    role, obj = _strs(ds, "role"), _strs(ds, "object")
    if pts:
        tt = np.linspace(min(p.mjd for p in pts) - 0.02, max(p.mjd for p in pts) + 0.02, 300)
        ax.plot((tt - mjd0) * 24, interpolate_transfer_function(pts, tt)["t2"], "k-", lw=0.8,
                label="interpolation (linear, nearest beyond)")
        for k, star in enumerate(sorted({p.star for p in pts})):
            i = [j for j in range(len(role)) if role[j] == "calibrator" and obj[j] == star
                 and np.isfinite(ds["t2"].values[j])]
            ax.errorbar(hours[i], ds["t2"].values[i], yerr=ds["t2_err_stat"].values[i], fmt="os^v"[k % 4],
                        capsize=3, label=f"calibrator {star}")
        tg = [j for j in range(len(role)) if role[j] == "target" and np.isfinite(ds["t2"].values[j])]
        ax.plot(hours[tg], ds["t2"].values[tg], "x", color="C3", label="targets (interpolated T²)")
    else:
        ax.text(0.5, 0.5, "no calibrator: no transfer function", ha="center", va="center", transform=ax.transAxes)
    ax.set_xlabel(f"UT hours since MJD {mjd0:.0f}")
    ax.set_ylabel("transfer function T²")
    ax.legend(fontsize=7)
    fig.tight_layout()
    _save(fig, path)


def _vis2_figure(ds: xr.Dataset, band: tuple[float, float, str], path: str | os.PathLike) -> dict[str, dict]:
    fig, ax = plt.subplots(figsize=(7, 3.8))
    role, obj = _strs(ds, "role"), _strs(ds, "object")
    calibrated = bool(ds.attrs.get("calibrated", 0))
    y, e = (ds["vis2"], ds["vis2_err"]) if calibrated else (ds["mu2"], ds["mu2_err"])
    b = ds["baseline_m"].values
    fits = {}
    stars = list(dict.fromkeys(o for o, r in zip(obj, role, strict=True) if r == "target"))
    for k, star in enumerate(stars):
        i = [j for j in range(len(role)) if role[j] == "target" and obj[j] == star and np.isfinite(y.values[j])]
        if not i:
            continue
        ax.errorbar(b[i], y.values[i], yerr=e.values[i], fmt="o", color=f"C{k}", capsize=3, label=star)
        if calibrated:
            f = fit_uniform_disk(ds["vis2"].values[i], ds["vis2_err_stat"].values[i], b[i], band,
                                 vis2_err_sys=ds["vis2_err_sys"].values[i])
            fits[star] = f
            bb = np.linspace(0.9 * b[i].min(), 1.1 * b[i].max(), 60)
            ax.plot(bb, [uniform_disk_vis2_broadband(f["diameter_mas"], x, *band) for x in bb], "-", color=f"C{k}",
                    lw=0.8, label=f"UD {f['diameter_mas']:.3f} ± {f['diameter_err_mas']:.3f} mas")
    ax.set_xlabel("projected baseline [m]")
    ax.set_ylabel("calibrated V²" if calibrated else "uncalibrated μ²")
    ax.legend(fontsize=7, ncol=2)
    fig.tight_layout()
    _save(fig, path)
    return fits


def _qc_row(ds: xr.Dataset, i: int, axes) -> None:
    """Power spectrum with band and bias fit, wavelet map, photometry of file ``i``."""
    ic = ds["qc_interferogram"].values[i]
    ic = ic[np.isfinite(ic)]
    fs = float(ds["qc_frame_rate_hz"].values[i])
    n = ic.size
    freq = np.fft.rfftfreq(n, 1 / fs)
    power = np.abs(np.fft.rfft(ic * np.hanning(n))) ** 2
    bl0, bl1, bh0, bh1 = ds["qc_bias_windows_hz"].values[i]
    f1, f2 = ds["qc_fringe_band_hz"].values[i]
    m = ((freq >= bl0) & (freq <= bl1)) | ((freq >= bh0) & (freq <= bh1))
    coef = np.polyfit(freq[m], power[m], 1)
    ax = axes[0]
    ax.semilogy(freq, np.maximum(power, 1e-12), lw=0.6)
    ax.axvspan(f1, f2, color="C2", alpha=0.2, label="fringe band")
    for lo, hi in ((bl0, bl1), (bh0, bh1)):
        ax.axvspan(lo, hi, color="C1", alpha=0.15)
    ax.plot(freq, np.maximum(np.polyval(coef, freq), 1e-12), "C3-", lw=0.8, label="bias fit a + b f")
    ax.set_ylabel(f"{_strs(ds, 'file_name')[i][:24]}\n|X|²", fontsize=6)
    ax.legend(fontsize=5)
    freqs = np.linspace(0.5 * f1, 1.5 * f2, 40)
    w = np.abs(cwt(ic[None, :], freqs, 1 / fs)[:, 0, :]) ** 2
    axes[1].imshow(w, aspect="auto", origin="lower", extent=(0, n / fs * 1e3, freqs[0], freqs[-1]))
    axes[1].set_ylabel("f [Hz]", fontsize=6)
    t = ds["qc_time"].values[i]
    axes[2].plot(t, ds["qc_pa"].values[i], lw=0.5, label="P_A")
    axes[2].plot(t, ds["qc_pb"].values[i], lw=0.5, label="P_B")
    axes[2].legend(fontsize=5)


def _qc_figure(ds: xr.Dataset, path: str | os.PathLike) -> None:
    used = [i for i in range(ds.sizes["input"]) if int(ds["qc_scan"].values[i]) >= 0]
    fig, axes = plt.subplots(max(1, len(used)), 3, figsize=(11, 1.9 * max(1, len(used))), squeeze=False)
    for row, i in zip(axes, used, strict=False):
        _qc_row(ds, i, row)
    for ax in axes.ravel():
        ax.tick_params(labelsize=6)
    axes[-1][0].set_xlabel("frequency [Hz]", fontsize=7)
    axes[-1][1].set_xlabel("time in scan [ms]", fontsize=7)
    axes[-1][2].set_xlabel("time in file [s]", fontsize=7)
    fig.tight_layout()
    _save(fig, path)


def _tables(ds: xr.Dataset, fits: dict[str, dict]) -> str:
    e = html.escape
    st, rs, rej = _strs(ds, "status"), _strs(ds, "reason"), _strs(ds, "scan_rejections")
    rows, files, roles, objs = ds["row"].values, _strs(ds, "file_name"), _strs(ds, "role"), _strs(ds, "object")
    recs = "".join(
        f"<tr><td>{rows[i]}</td><td>{e(files[i])}</td><td>{e(roles[i])}</td><td>{e(objs[i])}</td><td>{e(st[i])}"
        f"</td><td>{float(ds['mu2'][i]):.4f} ± {float(ds['mu2_err'][i]):.4f}</td><td>"
        + (f"{float(ds['vis2'][i]):.4f} ± {float(ds['vis2_err_stat'][i]):.4f} (stat) ± "
           f"{float(ds['vis2_err_sys'][i]):.4f} (sys)" if np.isfinite(ds['vis2'].values[i]) else "")
        + f"</td><td>{e(rs[i])}</td></tr>" for i in range(len(st)))
    scans = "".join(f"<tr><td>{rows[i]}</td><td>{e(files[i])}</td><td>{e(r)}</td></tr>"
                    for i, r in enumerate(rej) if r) or "<tr><td colspan=3>none</td></tr>"
    ud = "".join(f"<tr><td>{e(s)}</td><td>{f['diameter_mas']:.4f} ± {f['diameter_err_stat_mas']:.4f} (stat) ± "
                 f"{f['diameter_err_sys_mas']:.4f} (sys)</td><td>{f['chi2']:.2f} / {f['n'] - 1}</td></tr>"
                 for s, f in fits.items()) or "<tr><td colspan=3>not calibrated: no fit</td></tr>"
    return (f"<h2>Files</h2><table><tr><th>row</th><th>file</th><th>role</th><th>object</th><th>status</th>"
            f"<th>μ²</th><th>V²</th><th>reason</th></tr>{recs}</table>"
            f"<h2>Uniform-disk fits</h2><table><tr><th>target</th><th>diameter [mas]</th><th>χ² (stat) / dof</th></tr>"
            f"{ud}</table><h2>Rejected scans</h2><table><tr><th>row</th><th>file</th><th>scans and reasons</th>"
            f"</tr>{scans}</table>")


def night_report(ds: xr.Dataset, html_path: str | os.PathLike, *, tf_png: str | os.PathLike,
                 vis2_png: str | os.PathLike, qc_png: str | os.PathLike, band: tuple[float, float, str],
                 title: str = "VINCI night") -> dict[str, dict]:
    """Write the night's report page and its three figures.

    Parameters
    ----------
    ds : xarray.Dataset
        The night's table (:func:`imod.pipeline.night.night_stage`, ``night.nc``).
    html_path : path-like
        The page; the PNGs are referenced by file name (same directory).
    tf_png, vis2_png, qc_png : path-like
        Transfer-function, V²-per-target and quality-check figures.
    band : tuple (band_min_m, band_max_m, band_shape)
        Band of the uniform-disk model [m].
    title : str
        Page title.

    Returns
    -------
    dict
        Uniform-disk fit per target star (:func:`imod.drs.night.fit_uniform_disk`; empty when uncalibrated).
    """
    _tf_figure(ds, tf_png)
    fits = _vis2_figure(ds, band, vis2_png)
    _qc_figure(ds, qc_png)
    a = ds.attrs
    flags = [f for f in str(a.get("flags", "none")).split(" | ") if f != "none"]
    flag_html = "".join(f"<li><b>{html.escape(f)}</b></li>" for f in flags) or "<li>none</li>"
    page = f"""<!DOCTYPE html><html><head><meta charset="utf-8"><title>{html.escape(title)}</title>
<style>body{{font-family:sans-serif;max-width:70em;margin:auto}} figure{{margin:1em 0}} img{{max-width:100%}}
figcaption{{font-size:90%;color:#333}} td,th{{padding:2px 8px;border-bottom:1px solid #ddd}}</style></head><body>
<h1>{html.escape(title)}</h1>
<p>Sheet <code>{html.escape(str(a.get('sheet', '')))}</code>; {a.get('n_calibrator_points', 0)} calibrator
observations. Transfer function: {html.escape(str(a.get('transfer_function_method', '')))}.</p>
<h2>Flags</h2><ul>{flag_html}</ul>
<figure><img src="{_embedded(tf_png)}" alt="{os.path.basename(tf_png)}">
<figcaption>Figure 1. Transfer function T² = μ²/V²_UD of each
calibrator observation (statistical error bars), the interpolation in time and the targets' interpolated T².
</figcaption></figure>
<figure><img src="{_embedded(vis2_png)}" alt="{os.path.basename(vis2_png)}">
<figcaption>Figure 2. Calibrated V² per target (total error) against
projected baseline, with the fitted broadband uniform-disk model.</figcaption></figure>
{_tables(ds, fits)}
<figure><img src="{_embedded(qc_png)}" alt="{os.path.basename(qc_png)}">
<figcaption>Figure 3. VINCI quality checks, one row per reduced file
(first accepted scan): fringe power spectrum with the fringe band (green), the bias windows (orange) and the bias
fit a + b f (red); wavelet map |W|² (complex Morlet) of the scan; photometry P_A, P_B of the file.
</figcaption></figure>
</body></html>
"""
    with atomic_path(html_path) as tmp, open(tmp, "w", encoding="utf-8") as fh:
        fh.write(page)
    return fits
