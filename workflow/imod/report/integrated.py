"""Report page of an integrated-model case: block diagram (SVG, scaled to the page width), OPD and tilt PSDs with and
without each loop, cumulative rms, the fringe-tracking loop's Bode / rejection figure (model margins, |S| and |T|,
measured rejection), measured vs predicted tip/tilt rejection, coupling efficiency over time, rms budget of the beam
state. A single-arm case (no baseline, no VINCI, no fringe tracking) shows the arm piston PSD / cumulative rms instead
of the OPD residuals, and neither the fringe-tracking loop nor the coupling."""

from __future__ import annotations

import html
import json
import tempfile
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from scipy.signal import welch  # noqa: E402

from imod.integrated.ports import Block, Model, Port  # noqa: E402
from imod.report.html import (  # noqa: E402
    PAGE_WIDTH_PX,
    page_png_data_uri,
    png_data_uri,
    svg_data_uri,
    write_atomic,
)


def model_from_dict(d: dict) -> Model:
    """Rebuild a :class:`imod.integrated.ports.Model` from its ``to_dict`` (stored in ``closed_loop.nc``).

    Parameters
    ----------
    d : dict
        The output of :meth:`imod.integrated.ports.Model.to_dict` (in ``closed_loop.nc`` as the JSON attribute
        ``block_model``): ``name`` (default ``"model"``), ``blocks`` (each with ``name``, ``kind``, ``inputs``
        and ``outputs`` port lists of ``name``, ``size``, ``rate_hz`` [Hz], ``unit``, ..., and ``group``,
        ``multiplicity``, ``params``), ``connections`` as ``["block.port", "block.port"]`` pairs.

    Returns
    -------
    imod.integrated.ports.Model
        The model with the same blocks, ports and connections; its wiring check (``Model.check``) is not run.
    """
    m = Model(d.get("name", "model"))

    def port(p):
        return Port(p["name"], p["size"], p["rate_hz"], p["unit"], label=p.get("label", ""),
                    optional=p.get("optional", False), groups=tuple(p.get("groups", ())))

    for b in d["blocks"]:
        m.add(Block(b["name"], b["kind"], {p["name"]: port(p) for p in b["inputs"]},
                    {p["name"]: port(p) for p in b["outputs"]}, group=b.get("group", ""),
                    multiplicity=b.get("multiplicity", 1), params=b.get("params", {})))
    for src, dst in d["connections"]:
        m.connect(src, dst)
    return m


def _psd(x: np.ndarray, fs: float, nperseg: int = 4096):
    n = min(nperseg, x.shape[-1])
    return welch(x, fs=fs, nperseg=n, axis=-1, detrend="linear")


def _cumulative_rms(f: np.ndarray, p: np.ndarray) -> np.ndarray:
    """sqrt of the integral of the PSD from f to fs/2 (reverse cumulative, the usual vibration budget curve)."""
    df = np.gradient(f)
    return np.sqrt(np.cumsum((p * df)[..., ::-1], axis=-1)[..., ::-1])


def _opd_pairs(cl):
    ref = int(cl.attrs.get("reference_arm", 1))
    arms = [int(a) for a in cl["baseline_arm"].values]
    return ref, arms


def _psd_and_cumulative_figure(curves, fs: float, *, quantity: str, title: str) -> str:
    """Two panels: PSD [m^2/Hz] and reverse-cumulative rms [nm] of each (series [m], legend label, short label,
    line style) in ``curves``; ``quantity`` names the signal on the axes."""
    fig, ax = plt.subplots(1, 2, figsize=(11, 4))
    for x, label, short, ls in curves:
        f, p = _psd(x, fs)
        ax[0].loglog(f[1:], p[1:], ls, lw=1, label=label)
        ax[1].semilogx(f[1:], 1e9 * _cumulative_rms(f, p)[1:], ls, lw=1, label=short)
    ax[0].set_xlabel("frequency [Hz]")
    ax[0].set_ylabel(f"{quantity} PSD [m$^2$/Hz]")
    ax[0].legend(fontsize=7)
    ax[1].set_xlabel("frequency [Hz]")
    ax[1].set_ylabel(f"cumulative {quantity.split()[0]} rms above f [nm]")
    ax[1].set_yscale("log")
    fig.suptitle(title)
    return png_data_uri(fig)


def opd_figure(cl) -> str:
    ref, arms = _opd_pairs(cl)
    curves = []
    for b, i in enumerate(arms):
        open_opd = cl["piston_open_loop"].values[i] - cl["piston_open_loop"].values[ref]
        tt_opd = cl["piston_opd"].values[i] - cl["piston_opd"].values[ref]
        res = cl["residual_opd"].values[b]
        for x, lab, ls in ((open_opd, "all loops open", "-"), (tt_opd, "tip/tilt on, FT off", "--"),
                           (res, "tip/tilt + FT on", "-")):
            curves.append((x, f"baseline ({i},{ref}) {lab}", f"({i},{ref}) {lab}", ls))
    return _psd_and_cumulative_figure(curves, float(cl.attrs["simulation_rate_hz"]), quantity="OPD",
                                      title="OPD with and without the loops")


def piston_figure(cl) -> str:
    """PSD and reverse-cumulative rms of each arm's piston Z1 [m], all loops open vs tip/tilt + pupil loops closed
    (single-arm case: no baseline, so the arm piston stands in for the OPD residuals)."""
    curves = [(cl[key].values[i], f"arm {i} {lab}", f"arm {i} {lab}", ls) for i in range(cl.sizes["arm"])
              for key, lab, ls in (("piston_open_loop", "all loops open", "-"),
                                   ("piston_opd", "tip/tilt + pupil loops closed (no FT)", "--"))]
    return _psd_and_cumulative_figure(
        curves, float(cl.attrs["simulation_rate_hz"]), quantity="piston Z1",
        title="Arm piston (atmosphere + wind + seismic + loop cross-coupling), no fringe tracking")


def tilt_figure(cl) -> str:
    fs = float(cl.attrs["simulation_rate_hz"])
    fig, ax = plt.subplots(1, 2, figsize=(11, 4))
    for i in range(cl.sizes["arm"]):
        if not int(cl.attrs.get(f"arm{i}_tiptilt", 0)) or not np.any(cl["image_open_loop"].values[i]):
            continue                       # no tip/tilt loop, or a train without a Coude image (senses Z2/Z3)
        focal = float(cl.attrs[f"arm{i}_tiptilt_scale_m_per_rad"])
        for key, lab in (("image_open_loop", "tip/tilt open"), ("image_closed_loop", "tip/tilt closed")):
            x = cl[key].values[i] / focal * 206264.806e3     # on-sky mas
            f, p = _psd(x, fs)
            p = p.sum(axis=0)
            ax[0].loglog(f[1:], p[1:], lw=1, label=f"arm {i} {lab}")
            ax[1].semilogx(f[1:], _cumulative_rms(f, p)[1:], lw=1, label=f"arm {i} {lab}")
    ax[0].set_xlabel("frequency [Hz]")
    ax[0].set_ylabel("image motion PSD (x + y) [mas$^2$/Hz, on sky]")
    ax[0].legend(fontsize=7)
    ax[1].set_xlabel("frequency [Hz]")
    ax[1].set_ylabel("cumulative tilt rms above f [mas]")
    fig.suptitle("Image motion at the Coude focus (atmosphere + wind + seismic), with and without fast tip/tilt")
    return png_data_uri(fig)


def rejection_figure(cl) -> str | None:
    from imod.integrated.loops import LoopSpec, rejection_db

    arms = [i for i in range(cl.sizes["arm"]) if int(cl.attrs.get(f"arm{i}_tiptilt", 0))]
    if not arms:
        return None
    fs = float(cl.attrs["simulation_rate_hz"])
    i = arms[0]
    spec = LoopSpec(**json.loads(cl.attrs[f"arm{i}_tiptilt_spec"]))
    if spec.gain == 0:
        return None
    m = spec.substeps
    n = cl.sizes["time"] // m * m
    o = cl["image_open_loop"].values[i, :, :n].reshape(2, -1, m).mean(axis=2)
    c = cl["image_closed_loop"].values[i, :, :n].reshape(2, -1, m).mean(axis=2)
    f, po = _psd(o, spec.sensor_rate_hz, 1024)
    _, pc = _psd(c, spec.sensor_rate_hz, 1024)
    fig, ax = plt.subplots(figsize=(6, 4))
    ax.semilogx(f[1:], 10 * np.log10(pc.sum(0)[1:] / po.sum(0)[1:]), label="simulated: closed / open PSD")
    ax.semilogx(f[1:], rejection_db(spec, f[1:]), "--", label="1 / (1 + L(z)) from the same discrete models")
    ax.set_xlabel("frequency [Hz]")
    ax.set_ylabel("rejection [dB]")
    ax.set_title(f"fast tip/tilt rejection, arm {i} (sensor {spec.sensor_rate_hz:.0f} Hz, gain {spec.gain})")
    ax.legend(fontsize=8)
    ax.grid(True, which="both", alpha=0.3)
    del fs
    return png_data_uri(fig)


def coupling_figure(vinci) -> str:
    fig, ax = plt.subplots(figsize=(10, 3.5))
    t = vinci["time"].values
    eta = vinci["coupling_efficiency"].values
    for b in range(eta.shape[1]):
        ax.plot(t, eta[:, b], lw=0.6, label=f"beam {b}: mean {eta[:, b].mean():.3f}, rms {eta[:, b].std():.3f}")
    ax.set_xlabel("time [s]")
    ax.set_ylabel("fibre coupling efficiency (K)")
    ax.legend(fontsize=8)
    return png_data_uri(fig)


def budget_table(cl) -> str:
    labels = [str(s) for s in cl["beam_state"].values]
    keep = [k for k in ("Z1", "Z2", "Z3", "Z4", "Z5", "Z6", "Z7", "Z8", "Z11", "dv", "dw",
                        "dX_coude_focus", "dY_coude_focus") if k in labels]
    rows = []
    for i in range(cl.sizes["arm"]):
        for k in keep:
            j = labels.index(k)
            scale, unit = (1e6, "µm") if k.startswith("d") else (1e9, "nm")
            rows.append(f"<tr><td>{i}</td><td>{k}</td><td>{unit}</td>"
                        f"<td>{cl['beam_state_structure_rms'].values[i, j] * scale:.3g}</td>"
                        f"<td>{cl['beam_state_open_loop_rms'].values[i, j] * scale:.3g}</td>"
                        f"<td>{cl['beam_state_closed_loop'].values[i, j].std() * scale:.3g}</td></tr>")
    return ("<table><tr><th>arm</th><th>beam state</th><th>unit</th><th>structure only (rms)</th>"
            "<th>open loop: atmosphere + structure</th><th>tip/tilt + pupil loops closed</th></tr>"
            + "".join(rows) + "</table>")


#: title of the block-diagram section (the page embeds the diagram as a scalable SVG)
DIAGRAM_TITLE = "Assembled model (ports: size @ rate, unit; checked before the run)"


def diagram_svg(cl, case: str) -> bytes:
    """Block diagram of the wiring stored in ``closed_loop.nc`` (attribute ``block_model``) as SVG.

    Parameters
    ----------
    cl : xarray.Dataset
        The case's ``closed_loop.nc``.
    case : str
        Case name (diagram title).

    Returns
    -------
    bytes
        The SVG document (:func:`imod.integrated.diagram.draw_block_diagram`, root ``<svg>`` with a ``viewBox``).
    """
    from imod.integrated.diagram import draw_block_diagram

    model = model_from_dict(json.loads(cl.attrs["block_model"]))
    with tempfile.TemporaryDirectory() as tmp:
        svg = Path(tmp) / "diagram.svg"
        draw_block_diagram(model, str(svg), title=f"integrated model, case {case}")
        return svg.read_bytes()


def _diagram(cl, case: str) -> str:
    """Block diagram of the stored wiring as an SVG data URI."""
    return svg_data_uri(diagram_svg(cl, case))


def _figure_html(title: str, src: str) -> str:
    """Section of one figure; the block diagram (SVG) fills the page width, a click shows it at full size."""
    if src.startswith("data:image/svg+xml"):
        img = ("<div style='overflow-x:auto'><img src='" + src + "' alt='block diagram' style='width:100%' "
               "title='click: full size / page width' onclick=\"this.style.width=this.style.width=='100%'?"
               "'auto':'100%'\"></div><p style='font-size:90%'>Scalable (SVG): zoom in, or click for full size.</p>")
    else:
        img = f"<img src='{src}' style='max-width:100%;height:auto' alt='{html.escape(title)}'>"
    return f"<h2>{html.escape(title)}</h2>{img}"


def _page(case: str, summary: str, figs: list[tuple[str, str]], cl, note: str = "") -> str:
    body = "".join(_figure_html(t, src) for t, src in figs)
    return (f"<!doctype html><html><head><meta charset='utf-8'><title>integrated model: {html.escape(case)}</title>"
            f"<style>body{{font-family:sans-serif;max-width:{PAGE_WIDTH_PX}px;margin:auto}}"
            "table{border-collapse:collapse}td,th{border:1px solid #999;padding:2px 6px;font-size:12px}</style>"
            f"</head><body><h1>Integrated model, case {html.escape(case)}</h1><p>{summary}</p>{note}"
            f"{body}<h2>Beam-state rms budget</h2>{budget_table(cl)}</body></html>")


def loop_bode_figure(cl) -> str | None:
    """Bode / rejection figure of the case's fringe-tracking loop (:func:`imod.control.figures.loop_figures`), with
    the rejection measured on this record when the loop is closed; None without the loop's attributes.

    Parameters
    ----------
    cl : xarray.Dataset
        The case's ``closed_loop.nc`` (two or more arms).

    Returns
    -------
    str or None
        PNG data URI, page width.
    """
    from imod.control.figures import loop_figures

    figs = loop_figures({"this case": cl})
    return page_png_data_uri(figs[0][1]) if figs else None


def _single_arm_page(cl, case: str) -> str:
    """Report of a single-arm case: the per-arm subsystem (no baseline, no fringe tracking, no VINCI)."""
    figs = [(DIAGRAM_TITLE, _diagram(cl, case)), ("Arm piston", piston_figure(cl)), ("Tip/tilt", tilt_figure(cl))]
    rej = rejection_figure(cl)
    if rej:
        figs.append(("Fast tip/tilt loop: simulated rejection vs 1/(1+L)", rej))
    res = []
    for i in range(cl.sizes["arm"]):
        line = (f"arm {i} ({html.escape(str(cl.attrs.get(f'arm{i}_telescope', '?')))}): piston rms "
                f"{cl['piston_open_loop'].values[i].std() * 1e9:.1f} nm open, "
                f"{cl['piston_opd'].values[i].std() * 1e9:.1f} nm with the tip/tilt and pupil loops")
        o, c = cl["image_open_loop"].values[i].std(axis=-1), cl["image_closed_loop"].values[i].std(axis=-1)
        if int(cl.attrs.get(f"arm{i}_tiptilt", 0)) and np.all(c > 0):
            line += f"; image motion reduced {o[0] / c[0]:.1f}x (x), {o[1] / c[1]:.1f}x (y) by fast tip/tilt"
        res.append(line)
    note = ("<p><b>Single arm:</b> no baseline, so no fringe tracking (no fringe sensor, OPD controller or "
            "delay-line correction), no VINCI, FITS or DRS; hence no OPD-residual or fibre-coupling figure "
            "(coupling needs VINCI). Shown: the per-arm subsystem (structure, optics, fast tip/tilt, lateral "
            "pupil).</p>")
    return _page(case, "; ".join(res) + ". Fringe tracking: not applicable (single arm).", figs, cl, note)


def build_integrated_report(cl, vinci, html_path: str, *, case: str) -> None:
    """Write the self-contained HTML page of one integrated case.

    Parameters
    ----------
    cl : xarray.Dataset
        The case's ``closed_loop.nc``.
    vinci : xarray.Dataset or None
        The case's ``vinci.nc`` (two or more arms); ``None`` for a single-arm case (no baseline: the page shows the
        arm piston instead of the OPD residuals and states that there is no coupling figure without VINCI).
    html_path : str
        Output page.
    case : str
        Case name (title).
    """
    if cl.sizes["arm"] == 1:
        write_atomic(html_path, _single_arm_page(cl, case))
        return
    if vinci is None:
        raise ValueError(f"case {case!r}: {cl.sizes['arm']} arms need their vinci.nc for the coupling figure")
    figs = [(DIAGRAM_TITLE, _diagram(cl, case)), ("Optical path difference", opd_figure(cl))]
    bode = loop_bode_figure(cl)
    if bode:
        figs.append(("Fringe-tracking loop: open-loop gain, margins, rejection |S| and |T| (model vs simulated)",
                     bode))
    figs.append(("Tip/tilt", tilt_figure(cl)))
    rej = rejection_figure(cl)
    if rej:
        figs.append(("Fast tip/tilt loop: simulated rejection vs 1/(1+L)", rej))
    figs.append(("Fibre coupling efficiency over time (time-dependent pupil fields)", coupling_figure(vinci)))
    res = [f"baseline ({int(a)}, ref): residual OPD rms {r * 1e9:.1f} nm"
           for a, r in zip(cl["baseline_arm"].values, cl["residual_opd_rms"].values, strict=True)]
    summary = (f"{'; '.join(res)}. "
               f"Fringe tracking {'on' if int(cl.attrs.get('fringe_tracking', 0)) else 'off'}.")
    write_atomic(html_path, _page(case, summary, figs, cl))
