"""Peak memory per stage as a function of the config, and its enforcement at planning (issue 15: bounded memory).

Each heavy stage's peak resident memory is modelled as a fixed part (the interpreter, numpy, scipy, xarray,
netCDF and astropy loaded: ~110-230 MB) plus a part linear in the array sizes the config sets:

=================  ==============================================  =====================================
stage (rule)       size driving the peak                            keys
=================  ==============================================  =====================================
``disturbances``   N_series (n_arm^2 + 3 n_arm) samples             atmosphere.min_series_duration_s,
                   N_series = max(T, min_series_duration_s) f_sim   control.simulation_rate_hz, T
``closed_loop``    N_sim n_arm samples, N_sim = T f_sim              control.simulation_rate_hz, T, arms
``vinci``          n_frames (n_channels + 8 m) values,               vinci.n_scans, vinci.frames_per_scan,
                   m = f_sim / frame rate sub-samples per frame      vinci.n_channels, frame rate
``vinci_fits``     n_frames frames                                  vinci.n_scans, vinci.frames_per_scan
``drs``            n_frames frames                                  vinci.n_scans, vinci.frames_per_scan
=================  ==============================================  =====================================

with T = control.warmup_s + vinci.n_scans vinci.frames_per_scan / vinci.frame_rate_hz the batch duration [s].
The coefficients (:data:`MODEL`) are fitted to the ``max_rss`` that Snakemake's benchmark files recorded for the
test config (config/test.yaml, 3 scans, 20 s series) and for the same config with 30 scans and a 200 s series
(10x the frames and the series): measured 196 -> 399 MB (disturbances: 28 B per unit), 212 -> 233 MB (closed
loop: 156 B), 128 -> 151 MB (vinci: 15 B), 164 -> 177 MB (vinci_fits: 0.9 kB per frame), 227 -> 213 MB (drs: no
growth resolved; 1 kB per frame assumed). The slopes are rounded up (30, 200, 20, 1000, 1000 B) and the estimate
carries a x 1.2 margin: the model without margin is 1-15 % above the measured peaks, with it 22-38 %. Checked on
a third point not used for the fit, the default config (config/config.yaml, fringe_tracking: 5 scans, 65 s
series, 96 channels, 128-point pupils): measured 206 / 213 / 147 / 165 / 222 MB, model without margin +23 / +2 /
-7 / +2 / +5 % (vinci: the pupil fields grow with pupil_grid_points, not modelled), with margin +48 to +12 %.
The integrated model (UT pair: structure, optics, phase screens) and the structure stages are not modelled here:
their rules keep the measured ``mem_mb`` given in ``workflow/rules/*.smk``.

:func:`memory_problems` refuses, at planning, a case whose estimate for a stage exceeds ``cap_mb``
(:data:`STAGE_CAP_MB` = 16 000 MB: one job must fit a 32 GB machine with a second job beside it), naming the
keys that drive the estimate. :func:`stage_mem_mb` gives the estimate in MB for a rule's ``resources: mem_mb``.
"""

from __future__ import annotations

__all__ = ["MODEL", "STAGE_CAP_MB", "memory_problems", "stage_mem_mb", "stage_sizes"]

#: largest accepted estimate of one stage's peak memory [MB]
STAGE_CAP_MB = 16000
#: per stage: (fixed part [MB], bytes per unit of :func:`stage_sizes`, the keys that set the units)
MODEL = {
    "disturbances": (175.0, 30.0, "atmosphere.min_series_duration_s, control.simulation_rate_hz, vinci.n_scans, "
                                  "vinci.frames_per_scan, array.arms"),
    "closed_loop": (210.0, 200.0, "control.simulation_rate_hz, control.warmup_s, vinci.n_scans, "
                                  "vinci.frames_per_scan, array.arms"),
    "vinci": (130.0, 20.0, "vinci.n_scans, vinci.frames_per_scan, vinci.n_channels, control.simulation_rate_hz, "
                           "vinci.frame_rate_hz"),
    "vinci_fits": (165.0, 1000.0, "vinci.n_scans, vinci.frames_per_scan"),
    "drs": (230.0, 1000.0, "vinci.n_scans, vinci.frames_per_scan"),
}
_MARGIN = 1.2


def stage_sizes(cfg: dict) -> dict[str, float]:
    """The size (units of :data:`MODEL`) each stage's variable memory is proportional to.

    Parameters
    ----------
    cfg : dict
        A validated (defaults filled) config of one case.

    Returns
    -------
    dict of str to float
        ``disturbances``: N_series (n_arm^2 + 3 n_arm) [samples]; ``closed_loop``: N_sim n_arm [samples];
        ``vinci``: n_frames (n_channels + 8 m) [values]; ``vinci_fits`` and ``drs``: n_frames [frames].
    """
    v, c = cfg["vinci"], cfg["control"]
    n_arm = len(cfg["array"]["arms"])
    fs = float(c["simulation_rate_hz"])
    n_frames = float(v["n_scans"]) * float(v["frames_per_scan"])
    duration = float(c["warmup_s"]) + n_frames / float(v["frame_rate_hz"])
    n_series = max(duration, float(cfg["atmosphere"]["min_series_duration_s"])) * fs
    sub = fs / float(v["frame_rate_hz"])
    return {
        "disturbances": n_series * (n_arm**2 + 3 * n_arm),
        "closed_loop": duration * fs * n_arm,
        "vinci": n_frames * (float(v["n_channels"]) + 8.0 * sub),
        "vinci_fits": n_frames,
        "drs": n_frames,
    }


def stage_mem_mb(cfg: dict) -> dict[str, int]:
    """Estimated peak resident memory of each modelled stage [MB] (with the 1.2 margin), e.g. for ``mem_mb``.

    Parameters
    ----------
    cfg : dict
        A validated (defaults filled) config of one case.

    Returns
    -------
    dict of str to int
        Stage (rule name) -> estimated peak [MB], rounded up.
    """
    sizes = stage_sizes(cfg)
    out = {}
    for stage, (fixed_mb, bytes_per_unit, _keys) in MODEL.items():
        out[stage] = int(-(-_MARGIN * (fixed_mb + bytes_per_unit * sizes[stage] / 1e6) // 1))
    return out


def memory_problems(cfg: dict, *, prefix: str, cap_mb: float = STAGE_CAP_MB) -> list[str]:
    """Messages for every stage whose estimated peak memory exceeds ``cap_mb`` (empty: all fit).

    Single-arm cases run only the integrated model (not modelled): no message.

    Parameters
    ----------
    cfg : dict
        A validated (defaults filled) config of one case.
    prefix : str
        Key path prepended to the keys in the messages (``""`` for the base, ``"cases.<name>."``).
    cap_mb : float, optional
        Largest accepted estimate [MB] (default :data:`STAGE_CAP_MB`).

    Returns
    -------
    list of str
        One message per stage over the cap, naming the estimate, the cap and the keys that drive it.
    """
    if len(cfg["array"]["arms"]) < 2:
        return []
    out = []
    for stage, mb in stage_mem_mb(cfg).items():
        if mb > cap_mb:
            keys = ", ".join(f"{prefix}{k.strip()}" for k in MODEL[stage][2].split(","))
            out.append(f"stage '{stage}': estimated peak memory {mb} MB exceeds the cap of {int(cap_mb)} MB "
                       f"(imod.config.resources); reduce the config keys that drive it: {keys}")
    return out
