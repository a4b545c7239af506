"""Reliability tier (issue 15): ``kill -9`` of Snakemake or of a job mid-run, then ``--rerun-incomplete``, gives
artefacts identical to an uninterrupted run, and leaves no temporary file behind.

The moment to kill is found by polling the process table for the job of a given rule (no fixed sleeps); the
killed job of the second test is, when the poll catches it, killed while it writes (its temporary file exists).
"""

import os
import re
import shutil
import signal
import time

import pytest

from imod.io import atomic
from imod.io.manifest import compare_manifests

pytestmark = pytest.mark.reliability


def _dead_pid() -> int:
    import subprocess
    import sys

    p = subprocess.Popen([sys.executable, "-c", "pass"])
    p.wait()
    return p.pid


def test_reference_subset_has_the_expected_artefacts(reference, sm):
    wd, ref = reference
    case = f"cases/{sm.CASE}"  # manifest keys are relative to results/
    assert {f"{case}/{n}" for n in ("geometry.nc", "disturbances.nc", "closed_loop.nc")} == set(ref)
    assert sm.temporaries(wd) == []


def test_kill_9_of_snakemake_then_rerun_incomplete_is_identical(reference, fresh_workdir, sm):
    _, ref = reference
    wd = fresh_workdir("kill_snakemake")
    proc = sm.start(wd, sm.TARGET)
    try:
        sm.wait_for_job(proc, wd, "disturbances")
        os.kill(proc.pid, signal.SIGKILL)  # Snakemake only: its running job is orphaned and runs on
        proc.wait(timeout=30)
        sm.wait_until_no_jobs(wd)
    finally:
        sm.end(proc)
    case = wd / "results" / "cases" / sm.CASE
    assert (case / "geometry.nc").is_file() and not (case / "closed_loop.nc").exists()  # killed mid-run
    # the orphaned job's output was never recorded as complete: Snakemake refuses it and names the cure
    incomplete = sm.run(wd, sm.TARGET, check=False)
    assert incomplete.returncode != 0 and "--rerun-incomplete" in incomplete.stdout + incomplete.stderr
    sm.run(wd, "--unlock")  # the killed Snakemake's lock
    sm.run(wd, "--rerun-incomplete", sm.TARGET)
    assert compare_manifests(ref, sm.manifest(wd)) == []
    assert sm.temporaries(wd) == []


def test_kill_9_of_a_job_then_rerun_incomplete_is_identical(reference, fresh_workdir, sm):
    _, ref = reference
    wd = fresh_workdir("kill_job")
    case = wd / "results" / "cases" / sm.CASE
    proc = sm.start(wd, sm.TARGET)
    try:
        pid = sm.wait_for_job(proc, wd, "closed_loop")
        # kill it while it writes when the poll catches its temporary file, else while it computes
        end = time.monotonic() + 120
        while pid in sm.jobs(wd) and time.monotonic() < end and not list(case.glob(".closed_loop.nc.*.tmp")):
            time.sleep(0.002)
        mid_write = bool(list(case.glob(".closed_loop.nc.*.tmp")))
        os.kill(pid, signal.SIGKILL)
        proc.wait(timeout=180)
    finally:
        sm.end(proc)
    out = sm.output(wd)
    print(f"closed_loop job killed {'while writing' if mid_write else 'while computing'}")
    assert proc.returncode != 0
    assert "Error in rule closed_loop" in out, out[-3000:]
    assert (case / "disturbances.nc").is_file() and not (case / "closed_loop.nc").exists()
    # what a kill in the write leaves (planted, so the check does not depend on the poll's luck)
    planted = case / f".closed_loop.nc.{atomic._HOST}-{_dead_pid()}.planted.tmp"
    planted.write_bytes(b"\x89HDF\r\n\x1a\n partial")
    sm.run(wd, "--rerun-incomplete", sm.TARGET)
    assert compare_manifests(ref, sm.manifest(wd)) == []
    assert sm.temporaries(wd) == []
    log = (wd / "results/logs/closed_loop" / f"{sm.CASE}.log").read_text()
    assert re.search(r"removed [12] temporary file\(s\) left by a killed writer of .*closed_loop.nc: .*planted", log)


def test_corrupt_intermediate_fails_with_the_cure_in_the_rule_log(reference, tmp_path, sm):
    ref_wd, _ = reference
    wd = tmp_path / "corrupt"
    shutil.copytree(ref_wd, wd, symlinks=True)
    dist = wd / "results" / "cases" / sm.CASE / "disturbances.nc"
    data = dist.read_bytes()
    dist.write_bytes(data[: len(data) // 2])  # newer than closed_loop.nc: Snakemake reruns the closed loop
    target = f"results/cases/{sm.CASE}/closed_loop.nc"
    proc = sm.run(wd, target, "--rerun-triggers", "mtime", check=False)  # what changed: the file, not the code
    assert proc.returncode != 0
    log = (wd / "results" / "logs" / "closed_loop" / f"{sm.CASE}.log").read_text()
    for text in ("CRITICAL rule closed_loop failed: imod.io.errors.ArtefactError: results/cases/",
                 f"disturbances.nc: truncated netCDF/HDF5 file: {len(data) // 2} bytes on disk, its superblock "
                 f"says {len(data)} bytes", "It is made by rule disturbances",
                 "`snakemake --forcerun disturbances`", "Traceback (most recent call last):"):
        assert text in log, (text, log)
    assert "ArtefactError" in proc.stdout + proc.stderr
    plan = sm.run(wd, "-n", target, "--forcerun", "disturbances", "--rerun-triggers", "mtime").stdout
    assert "disturbances" in plan and "closed_loop" in plan
