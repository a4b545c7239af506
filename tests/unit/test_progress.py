"""Progress reports (issue 16): one helper, imod.progress.Progress, throttled lines with a fake clock, the ETA and
simulated-time arithmetic, the named steps of a stage, and the start and end lines of the heavy pipeline functions
(a small closed loop, a small DRS batch) in the log."""

from __future__ import annotations

import logging

import numpy as np
import pytest
import xarray as xr

from imod.progress import DEFAULT_INTERVAL_S, Progress


class Clock:
    """A fake monotonic clock: ``clock.t`` seconds, advanced by the test."""

    def __init__(self):
        self.t = 100.0

    def __call__(self):
        return self.t


def test_throttled_to_one_line_per_interval_first_and_last_always():
    clock = Clock()
    p = Progress("loop", 1000, interval_s=10.0, clock=clock)
    for _ in range(1000):
        clock.t += 0.1                              # 100 s in all: 0.1 s per step
        p.step()
    assert p.lines[0].startswith("loop: 1/1000 (0%)")
    assert p.lines[-1].startswith("loop: 1000/1000 (100%), 100.0 s elapsed")
    assert len(p.lines) == 11                       # first + one per 10 s (t = 10.1 ... 90.1 s) + last
    counts = [int(line.split(": ")[1].split("/")[0]) for line in p.lines]
    assert counts == sorted(counts) and len(set(counts)) == len(counts)
    p.step()                                        # past the end: no repeated last line
    p.update(1000)
    assert len(p.lines) == 11


def test_throttle_with_many_steps_in_one_burst():
    clock = Clock()
    p = Progress("burst", 10, interval_s=5.0, clock=clock)
    for _ in range(9):
        p.step()                                    # no time passes: only the first line
    assert len(p.lines) == 1
    p.step()
    assert len(p.lines) == 2 and "10/10 (100%)" in p.lines[-1]


def test_eta_arithmetic():
    clock = Clock()
    p = Progress("eta", 10, interval_s=0.0, clock=clock)
    clock.t += 3.0
    p.step(3)                                       # 3 of 10 in 3 s: 7 s left
    assert p.lines[-1] == "eta: 3/10 (30%), 3.0 s elapsed, about 7.0 s left"
    assert p.eta(3.0) == pytest.approx(7.0)
    clock.t += 1.0
    p.update(8)                                     # 8 of 10 in 4 s: 1 s left
    assert p.lines[-1] == "eta: 8/10 (80%), 4.0 s elapsed, about 1.0 s left"
    assert Progress("none", 5, clock=clock).eta(1.0) is None


def test_simulated_time_and_speed_against_real_time():
    clock = Clock()
    p = Progress("closed loop", 160_000, rate_hz=4000.0, interval_s=0.0, clock=clock)
    clock.t += 10.0
    p.update(80_000)                                # 20 s simulated in 10 s wall
    assert p.lines[-1] == ("closed loop: 80000/160000 (50%), 10.0 s elapsed, about 10.0 s left, "
                           "20.00 s simulated (2x real time)")


def test_stage_steps_are_numbered_and_the_end_has_the_wall_time(caplog):
    clock = Clock()
    caplog.set_level(logging.INFO, logger="imod.progress")
    with Progress("structure modal", steps=["read", "Sturm checks", "eigen-solution"], clock=clock) as p:
        p.start("6000 DOF, 300 modes")
        p.begin("read")
        clock.t += 2.0
        p.begin("eigen-solution", "shift-invert Lanczos")
        clock.t += 10.3
    assert p.lines == ["structure modal: 6000 DOF, 300 modes",
                       "structure modal: step 1/3 (read), 0.0 s elapsed",
                       "structure modal: step 3/3 (eigen-solution): shift-invert Lanczos, 2.0 s elapsed",
                       "structure modal: done in 12.3 s"]
    assert [r.getMessage() for r in caplog.records if r.name == "imod.progress"] == p.lines
    with pytest.raises(ValueError, match="not one of"):
        p.begin("no such step")


def test_steps_without_names_count_up_and_a_failure_is_reported():
    clock = Clock()
    with pytest.raises(RuntimeError), Progress("stage", clock=clock) as p:
        p.begin("first")
        p.begin("second")
        clock.t += 1.5
        raise RuntimeError("boom")
    assert p.lines[:2] == ["stage: step 1/1 (first), 0.0 s elapsed", "stage: step 2/2 (second), 0.0 s elapsed"]
    assert p.lines[-1] == "stage: failed in step 'second' after 1.5 s (RuntimeError)"


def test_arguments_checked_and_default_interval():
    assert 5.0 <= DEFAULT_INTERVAL_S <= 10.0
    with pytest.raises(ValueError, match="total"):
        Progress("x", -1)
    with pytest.raises(ValueError, match="rate_hz"):
        Progress("x", 3, rate_hz=0.0)


# ------------------------------------------------------------------------ the heavy functions report
def _messages(caplog):
    return [r.getMessage() for r in caplog.records]


def test_small_closed_loop_logs_start_with_sizes_and_end(caplog):
    from imod.config.params import with_defaults
    from imod.pipeline.closed_loop import closed_loop_stage

    n = 4000
    rng = np.random.default_rng(0)
    t = np.arange(n) / 4000.0
    piston = 1e-6 * np.cumsum(rng.standard_normal((2, n)), axis=1) / np.sqrt(n)
    dist = xr.Dataset({"piston_opd": (("arm", "time"), piston),
                       "tilt": (("arm", "axis", "time"), 1e-7 * rng.standard_normal((2, 2, n)))},
                      coords={"time": ("time", t, {"units": "seconds since 2001-03-17T00:30:00"})})
    control = with_defaults({"fringe_tracking": True, "reference_arm": 1}, "control")
    tel = {"aperture_diameter_m": 0.35, "central_obscuration_ratio": 0.0}
    caplog.set_level(logging.INFO)
    ds = closed_loop_stage(dist, control=control, magnitude_h=-1.39, telescopes=[tel, tel])
    msgs = _messages(caplog)
    assert any(m.startswith("closed loop: piston model, 2 arms, 4000 steps at 4000 Hz (1 s)") for m in msgs), msgs
    assert any(m.startswith("closed loop: step 2/3 (fringe-tracking loop)") for m in msgs)
    end = [m for m in msgs if m.startswith("closed loop: done in ")]
    assert len(end) == 1 and "1 s simulated" in end[0] and "residual OPD rms 0-1:" in end[0]
    # CF epoch carried over from the disturbances' time coordinate
    assert ds["time"].attrs["units"] == "seconds since 2001-03-17T00:30:00"
    assert ds["sample_time"].attrs["standard_name"] == "time"


def test_small_drs_batch_logs_steps_and_end(caplog, make_scans):
    from imod.drs.fourier import Reduction, reduce_batch

    raw, _ = make_scans(n_scans=4, vis2=0.6, seed=3)
    caplog.set_level(logging.INFO)
    reduce_batch(raw, Reduction.from_config({"band_shape": "flat_wavenumber", "seed": 0,
                                             "photometry_cutoff_hz": None}))
    msgs = _messages(caplog)
    assert any(m.startswith("drs reduction: step 2/4 (spectra and fringe): 4 scans of 512 frames") for m in msgs), msgs
    end = [m for m in msgs if m.startswith("drs reduction: done in ")]
    assert len(end) == 1 and "/4 scans accepted, vis2 = " in end[0]
