"""Report figure of the fringe-tracking loop: Bode plot of the open loop with its margins, the closed-loop
rejection |S| and complementary |T| with the rejection measured on the simulated record, and the residual-OPD
budget (disturbance through S plus sensor noise through T).

The linear model is that of :func:`imod.control.controller.loop_transfer_functions` (sensor rate ``f_s``,
frequencies up to the sensor Nyquist frequency ``f_s / 2``); the margins annotated are
:func:`imod.control.controller.loop_margins`. The sensor noise ``n`` enters the error as the disturbance does
(``e = -(y + n)``), so the residual OPD is ``y = S p - T n``: ``T`` is also the noise transfer (noise -> residual
OPD, and noise -> delay-line OPD). Measured rejection: Welch PSD of the residual OPD over the PSD of the loop's
input (the open-loop differential piston of the same baseline) of a ``closed_loop.nc`` record; the ratio is
``|S|^2`` where the disturbance dominates, above it where the sensor noise does.

Written with matplotlib's object API (no pyplot state); the caller renders the returned figure.
"""

from __future__ import annotations

import numpy as np
from matplotlib.figure import Figure

from imod.control.controller import (
    Controller,
    FringeTracker,
    frequency_response,
    loop_margins,
    loop_transfer_functions,
)
from imod.control.delay_line import DelayLine
from imod.control.fringe_sensor import FringeSensor

__all__ = ["fringe_tracker_from_attrs", "loop_figure", "loop_figures", "loop_response", "margins_text",
           "measured_rejection"]

#: attributes of ``closed_loop.nc`` that define the linear loop (records equal in these share one figure)
LOOP_KEYS = ("simulation_rate_hz", "sensor_rate_hz", "latency_samples", "controller_kind", "integral_gain",
             "proportional_gain", "piezo_frequency_hz", "piezo_damping", "carriage_bandwidth_hz")

#: width of the figure [in]: the report pages' width (1200 px at 100 dpi)
PAGE_WIDTH_IN = 12.0
_MEASURED_COLOURS = ("tab:orange", "tab:purple", "tab:brown", "tab:pink", "tab:olive", "tab:cyan", "tab:red")


def fringe_tracker_from_attrs(attrs: dict) -> FringeTracker:
    """The loop :class:`~imod.control.controller.FringeTracker` recorded in the attributes of ``closed_loop.nc``.

    Parameters
    ----------
    attrs : dict
        Attributes written by :func:`imod.control.loop.simulate_fringe_tracking`: ``simulation_rate_hz``,
        ``sensor_rate_hz`` [Hz], ``latency_samples``, ``controller_kind``, ``integral_gain``, ``proportional_gain``,
        ``sensor_*`` (wavelength, bandwidth [m], photons per sample, visibility, read noise [e-], pixels),
        ``piezo_frequency_hz``, ``piezo_damping``, ``carriage_bandwidth_hz``, ``fringe_tracking``,
        ``reference_arm``, ``acquisition``.

    Returns
    -------
    FringeTracker
        The loop with the recorded rates, latency, controller and delay line (the linear model depends on
        these only; the sensor's noise parameters are carried along).
    """
    a = attrs
    sensor = FringeSensor(
        wavelength_m=float(a["sensor_wavelength_m"]), bandwidth_m=float(a["sensor_bandwidth_m"]),
        sample_rate_hz=float(a["sensor_rate_hz"]), latency_samples=int(a["latency_samples"]),
        photons_per_sample=float(a["sensor_photons_per_sample"]), visibility=float(a["sensor_visibility"]),
        read_noise_e=float(a["sensor_read_noise_e"]), n_pixels=int(a.get("sensor_n_pixels", 4)))
    ctrl = Controller(kind=str(a["controller_kind"]), integral_gain=float(a["integral_gain"]),
                      proportional_gain=float(a["proportional_gain"]))
    dl = DelayLine(piezo_frequency_hz=float(a["piezo_frequency_hz"]), piezo_damping=float(a["piezo_damping"]),
                   carriage_bandwidth_hz=float(a["carriage_bandwidth_hz"]))
    return FringeTracker(sensor=sensor, controller=ctrl, delay_line=dl,
                         simulation_rate_hz=float(a["simulation_rate_hz"]),
                         fringe_tracking=bool(int(a.get("fringe_tracking", 1))),
                         reference_arm=int(a.get("reference_arm", 0)), acquisition=bool(int(a.get("acquisition", 0))))


def loop_response(ft: FringeTracker, freq_hz: np.ndarray) -> dict[str, np.ndarray]:
    """Complex frequency responses of the sampled loop.

    Parameters
    ----------
    ft : FringeTracker
        The loop.
    freq_hz : array_like, shape (n,)
        Frequencies [Hz], at most the sensor Nyquist frequency.

    Returns
    -------
    dict
        ``L`` (open loop), ``S`` (sensitivity 1/(1+L), from the closed-loop system), ``T`` (complementary
        L/(1+L), also the sensor-noise transfer), each complex, shape (n,) [-].
    """
    tfs = loop_transfer_functions(ft)
    f = np.asarray(freq_hz, dtype=float)
    return {"L": frequency_response(tfs["open_loop"], f), "S": frequency_response(tfs["sensitivity"], f),
            "T": frequency_response(tfs["complementary"], f)}


def measured_rejection(cl, *, nperseg: int = 2048) -> list[dict]:
    """Measured rejection of every baseline of a closed-loop record: residual PSD over open-loop piston PSD.

    Parameters
    ----------
    cl : xarray.Dataset
        ``closed_loop.nc`` with fringe tracking on: ``piston_opd`` (arm, time) [m] (the loop's input),
        ``residual_opd`` (baseline, time) [m], coordinate ``baseline_arm``, optional ``sensor_noise_rms``
        (baseline, sample) [m]; attributes ``simulation_rate_hz``, ``sensor_rate_hz``, ``reference_arm``.
    nperseg : int
        Welch segment length [samples] (at most the record length).

    Returns
    -------
    list of dict
        One per baseline: ``label``, ``frequency`` [Hz] (Welch frequencies in (0, f_s/2]), ``psd_open`` and
        ``psd_residual`` [m^2/Hz] (one-sided), ``ratio`` = psd_residual / psd_open [-] (|S|^2 where the
        disturbance dominates), ``noise_psd`` [m^2/Hz] (white sensor noise, ``2 sigma^2 / f_s`` with ``sigma``
        the rms of ``sensor_noise_rms``; 0 without it).
    """
    from scipy.signal import welch

    fs = float(cl.attrs["simulation_rate_hz"])
    nyq = 0.5 * float(cl.attrs["sensor_rate_hz"])
    ref = int(cl.attrs.get("reference_arm", 0))
    p = cl["piston_opd"].values
    res = cl["residual_opd"].values
    n = min(int(nperseg), res.shape[-1])
    out = []
    for b, i in enumerate(int(a) for a in cl["baseline_arm"].values):
        f, po = welch(p[i] - p[ref], fs=fs, nperseg=n, detrend="linear")
        _, pr = welch(res[b], fs=fs, nperseg=n, detrend="linear")
        keep = (f > 0) & (f <= nyq) & (po > 0)
        sig2 = float(np.mean(cl["sensor_noise_rms"].values[b] ** 2)) if "sensor_noise_rms" in cl else 0.0
        out.append({"label": f"baseline ({i},{ref})", "frequency": f[keep], "psd_open": po[keep],
                    "psd_residual": pr[keep], "ratio": pr[keep] / po[keep],
                    "noise_psd": 2.0 * sig2 / float(cl.attrs["sensor_rate_hz"])})
    return out


def _db(x: np.ndarray) -> np.ndarray:
    with np.errstate(divide="ignore"):
        return 20.0 * np.log10(np.abs(x))


def _phase_deg(L: np.ndarray) -> np.ndarray:
    """Unwrapped phase of L [deg], shifted by a multiple of 360 so that it starts in (-360, 0]."""
    ph = np.degrees(np.unwrap(np.angle(L)))
    return ph - 360.0 * np.ceil(ph[0] / 360.0)


def margins_text(mg: dict) -> str:
    """The annotation of the margins (the values of :func:`imod.control.controller.loop_margins`).

    Parameters
    ----------
    mg : dict
        :func:`~imod.control.controller.loop_margins` output.

    Returns
    -------
    str
        Lines ``PM = .. deg``, ``GM = .. dB``, crossover, phase crossover, bandwidths [Hz], peak |S|.
    """
    return (f"PM = {mg['phase_margin_deg']:.1f}° at f_c = {mg['gain_crossover_hz']:.1f} Hz\n"
            f"GM = {mg['gain_margin_db']:.1f} dB at f_180 = {mg['phase_crossover_hz']:.1f} Hz\n"
            f"|S| = 1 at {mg['sensitivity_bandwidth_hz']:.1f} Hz (rejection bandwidth)\n"
            f"|T| = −3 dB at {mg['closed_loop_bandwidth_hz']:.1f} Hz\n"
            f"max |S| = {mg['sensitivity_peak']:.2f} ({20.0 * np.log10(mg['sensitivity_peak']):.1f} dB)")


def _open_loop_panels(ax_mag, ax_ph, f, r, mg) -> None:
    """|L| [dB] and arg L [deg] with the crossover, the gain margin and the phase margin marked."""
    fc, f180 = mg["gain_crossover_hz"], mg["phase_crossover_hz"]
    ph = _phase_deg(r["L"])
    ax_mag.semilogx(f, _db(r["L"]), "k", lw=1.3, label="|L|", gid="L_mag")
    ax_ph.semilogx(f, ph, "k", lw=1.3, label="arg L", gid="L_phase")
    ax_mag.axhline(0.0, color="0.5", lw=0.8)
    ax_ph.axhline(-180.0, color="0.5", lw=0.8)
    show_gm = bool(np.isfinite(f180) and f180 > 0 and np.isfinite(mg["gain_margin_db"]))   # log axis: f180 > 0
    for ax in (ax_mag, ax_ph):
        ax.axvline(fc, color="tab:blue", ls=":", lw=1)
        if show_gm:
            ax.axvline(f180, color="tab:red", ls=":", lw=1)
    ax_mag.plot([fc], [0.0], "o", color="tab:blue", gid="crossover")
    if show_gm:
        ax_mag.annotate("", xy=(f180, 0.0), xytext=(f180, -mg["gain_margin_db"]),
                        arrowprops=dict(arrowstyle="<->", color="tab:red"))
        ax_mag.text(f180 * 1.08, -0.5 * mg["gain_margin_db"], f"GM {mg['gain_margin_db']:.1f} dB",
                    color="tab:red", fontsize=8, va="center")
    ph_c = float(np.interp(fc, f, ph))
    ax_ph.annotate("", xy=(fc, ph_c), xytext=(fc, -180.0), arrowprops=dict(arrowstyle="<->", color="tab:blue"))
    ax_ph.text(fc / 1.1, 0.5 * (ph_c - 180.0), f"PM {mg['phase_margin_deg']:.1f}°", color="tab:blue", fontsize=8,
               ha="right", va="center")
    ax_mag.set_ylabel("open-loop gain |L| [dB]")
    ax_ph.set_ylabel("phase of L [deg]")
    ax_ph.set_xlabel("frequency [Hz]")
    ax_mag.set_title("Open loop L = C z$^{-(1+d)}$ G (sensor rate)", fontsize=10)
    ax_ph.set_ylim(max(ph.min(), -540.0) - 10.0, 0.0)


def _closed_loop_panel(ax, f, r, mg, measured) -> None:
    """|S| and |T| [dB] of the model, with the measured rejection of each baseline overlaid."""
    for k, m in enumerate(measured):       # drawn over the model (zorder), in colours other than the model's
        ax.semilogx(m["frequency"], 10.0 * np.log10(m["ratio"]), lw=0.9, alpha=0.85, zorder=3,
                    color=_MEASURED_COLOURS[k % len(_MEASURED_COLOURS)],
                    label=f"simulated {m['label']}: residual / open-loop PSD", gid="S_measured")
    ax.semilogx(f, _db(r["S"]), "k", lw=1.5, label="|S| = |1/(1+L)| (disturbance rejection)", gid="S_model")
    ax.semilogx(f, _db(r["T"]), "tab:green", lw=1.3, ls="--",
                label="|T| = |L/(1+L)| (complementary = sensor-noise transfer)", gid="T_model")
    ax.axhline(0.0, color="0.5", lw=0.8)
    ax.axhline(-3.0, color="0.7", lw=0.6, ls=":")
    ax.axvline(mg["sensitivity_bandwidth_hz"], color="tab:blue", ls=":", lw=1)
    ax.text(0.02, 0.03, margins_text(mg), transform=ax.transAxes, fontsize=8, va="bottom", gid="margins",
            bbox=dict(fc="white", ec="0.6", alpha=0.9))
    ax.set_ylabel("closed-loop gain [dB]")
    ax.set_xlabel("frequency [Hz]")
    ax.set_ylim(-60.0, 25.0)
    ax.set_title("Closed loop: rejection |S| and complementary |T|", fontsize=10)
    ax.legend(fontsize=7, loc="upper left")


def _budget_panel(ax, ft: FringeTracker, measured) -> None:
    """PSDs [m^2/Hz] of the loop input, the simulated residual and the model |S|^2 P_open + |T|^2 P_noise."""
    if not measured:
        ax.text(0.5, 0.5, "no closed-loop record (loop model only)", ha="center", va="center",
                transform=ax.transAxes)
        ax.set_axis_off()
        return
    m = measured[0]
    f = m["frequency"]
    r = loop_response(ft, f)
    s2, t2 = np.abs(r["S"]) ** 2, np.abs(r["T"]) ** 2
    ax.loglog(f, m["psd_open"], color="0.4", lw=0.9, label="open-loop differential piston (loop input)")
    ax.loglog(f, m["psd_residual"], color="tab:orange", lw=0.9, label="residual OPD (simulated)")
    ax.loglog(f, s2 * m["psd_open"] + t2 * m["noise_psd"], "k--", lw=1.2,
              label="model |S|² P$_{open}$ + |T|² P$_{noise}$", gid="residual_model")
    if m["noise_psd"] > 0:
        ax.loglog(f, t2 * m["noise_psd"], "tab:green", ls=":", lw=1.2, label="sensor noise through T")
    ax.set_xlabel("frequency [Hz]")
    ax.set_ylabel("OPD PSD [m²/Hz]")
    ax.set_title(f"Residual budget, {m['label']}", fontsize=10)
    ax.legend(fontsize=7, loc="lower left")


def loop_figure(ft: FringeTracker, measured: list[dict] | None = None, *, title: str = "",
                n_freq: int = 600) -> Figure:
    """Bode / rejection figure of the fringe-tracking loop, page width.

    Parameters
    ----------
    ft : FringeTracker
        The loop (:func:`fringe_tracker_from_attrs` of a ``closed_loop.nc``).
    measured : list of dict, optional
        :func:`measured_rejection` of one or more records of this loop, overlaid on |S| (and the first one's
        PSDs in the budget panel); None or empty: the model only.
    title : str
        Figure title.
    n_freq : int
        Frequencies of the model curves, log-spaced from ``1e-3 f_s/2`` to the sensor Nyquist ``f_s/2``.

    Returns
    -------
    matplotlib.figure.Figure
        2 x 2 panels, 12 in wide: |L| [dB], arg L [deg] (crossover, gain and phase margins marked), |S| and |T|
        [dB] with the measured rejection and the margins box (gid ``"margins"``), PSD budget [m^2/Hz]. Model
        lines carry gids ``"L_mag"``, ``"L_phase"``, ``"S_model"``, ``"T_model"``.
    """
    measured = list(measured or [])
    nyq = 0.5 * ft.sensor_rate_hz
    f = np.logspace(np.log10(nyq * 1e-3), np.log10(nyq), int(n_freq))
    r = loop_response(ft, f)
    mg = loop_margins(ft)
    fig = Figure(figsize=(PAGE_WIDTH_IN, 7.5), layout="constrained")
    gs = fig.add_gridspec(2, 2)
    ax_mag = fig.add_subplot(gs[0, 0])
    ax_ph = fig.add_subplot(gs[1, 0], sharex=ax_mag)
    ax_s = fig.add_subplot(gs[0, 1], sharex=ax_mag)
    ax_b = fig.add_subplot(gs[1, 1])
    _open_loop_panels(ax_mag, ax_ph, f, r, mg)
    _closed_loop_panel(ax_s, f, r, mg, measured)
    _budget_panel(ax_b, ft, measured)
    for ax in (ax_mag, ax_ph, ax_s, ax_b):
        ax.grid(True, which="both", alpha=0.3)
    ax_mag.set_xlim(f[0], f[-1])
    ki, kp = ft.controller.gains
    fig.suptitle(title or (f"Fringe-tracking loop: {ft.controller.kind} k_i = {ki:g}, k_p = {kp:g}, sensor "
                           f"{ft.sensor_rate_hz:g} Hz, latency {ft.latency_samples} sample(s)"), fontsize=11)
    return fig


def loop_figures(records: dict) -> list[tuple[str, Figure]]:
    """One :func:`loop_figure` per distinct loop among closed-loop records, with their measured rejection.

    Parameters
    ----------
    records : dict
        ``{name: closed_loop.nc dataset}`` (attributes of :func:`imod.control.loop.simulate_fringe_tracking`);
        a record without them (no fringe-tracking loop) is skipped.

    Returns
    -------
    list of (str, matplotlib.figure.Figure)
        Per distinct loop (:data:`LOOP_KEYS`), in the order of first appearance: the names of its records and the
        figure; the measured rejection of every baseline of each record with fringe tracking on is overlaid
        (``"<name>, baseline (i,ref)"``), a loop whose records all ran open is drawn from the model only.
    """
    groups: dict[tuple, list[str]] = {}
    for name, cl in records.items():
        if all(k in cl.attrs for k in LOOP_KEYS):
            groups.setdefault(tuple(str(cl.attrs[k]) for k in LOOP_KEYS), []).append(name)
    out = []
    for names in groups.values():
        ft = fringe_tracker_from_attrs(records[names[0]].attrs)
        measured = []
        for name in names:
            cl = records[name]
            if int(cl.attrs.get("fringe_tracking", 0)) and "residual_opd" in cl and "baseline_arm" in cl.coords:
                for m in measured_rejection(cl):
                    measured.append(dict(m, label=f"{name}, {m['label']}"))
        out.append((", ".join(names), loop_figure(ft, measured)))
    return out
