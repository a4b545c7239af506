"""Helpers of the reliability tier, as fixtures: start Snakemake in a working directory (in the foreground or in
the background, to kill it), find the processes of its jobs, digest its results.

The tier runs a subset of config/test.yaml: one case up to its closed loop (geometry, disturbances, closed loop: three
jobs of a few seconds each, in a chain), long enough to be killed mid-run and short enough for CI on two cores. The
whole DAG's reproducibility is tests/pipeline/test_pipeline.py::test_same_config_gives_identical_artefact_data.
"""

from __future__ import annotations

import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path
from types import SimpleNamespace

import pytest

ROOT = Path(__file__).resolve().parents[2]
CASE = "fringe_tracking"
TARGET = f"results/cases/{CASE}/closed_loop.nc"


def _cmd(wd: Path, *args: str) -> list[str]:
    return [sys.executable, "-m", "snakemake", "--snakefile", str(ROOT / "Snakefile"), "--directory", str(wd),
            "--configfile", str(wd / "config" / "test.yaml"), "--cores", "2", *args]


def _run(wd: Path, *args: str, check: bool = True, timeout: float = 300) -> subprocess.CompletedProcess:
    proc = subprocess.run(_cmd(wd, *args), capture_output=True, text=True, cwd=wd, timeout=timeout)
    if check and proc.returncode != 0:
        raise AssertionError(f"snakemake {args} failed ({proc.returncode}):\n{proc.stdout[-3000:]}\n"
                             f"{proc.stderr[-3000:]}")
    return proc


def _start(wd: Path, *args: str) -> subprocess.Popen:
    """Snakemake in the background, in a session of its own (so that a test can end every process it left)."""
    with open(wd / "snakemake.out", "w") as out:  # a file, not a pipe: an orphaned job must never block on it
        return subprocess.Popen(_cmd(wd, *args), stdout=out, stderr=subprocess.STDOUT, cwd=wd, start_new_session=True)


def _output(wd: Path) -> str:
    """What the background Snakemake of ``wd`` printed."""
    return (wd / "snakemake.out").read_text(errors="replace")


def _jobs(wd: Path) -> dict[int, str]:
    """{pid: rule} of the live rule-script processes of ``wd`` (``.snakemake/scripts/tmp*.<rule>.py``)."""
    prefix = f"{wd}/.snakemake/scripts/"
    out = {}
    for d in Path("/proc").iterdir():
        if not d.name.isdigit():
            continue
        try:
            args = (d / "cmdline").read_bytes().split(b"\0")
        except OSError:
            continue
        for a in args:
            s = a.decode(errors="replace")
            if s.startswith(prefix) and s.endswith(".py"):
                out[int(d.name)] = s.rsplit(".", 2)[-2]
    return out


def _wait_for_job(proc: subprocess.Popen, wd: Path, rule: str, timeout: float = 180) -> int:
    """Poll until a job of ``rule`` runs in ``wd``; its pid (fails if Snakemake ends first or time runs out)."""
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        pids = [pid for pid, r in _jobs(wd).items() if r == rule]
        if pids:
            return pids[0]
        if proc.poll() is not None:
            raise AssertionError(f"snakemake ended ({proc.returncode}) before a {rule} job ran:\n"
                                 f"{_output(wd)[-3000:]}")
        time.sleep(0.02)
    raise AssertionError(f"no {rule} job within {timeout} s")


def _wait_until_no_jobs(wd: Path, timeout: float = 180) -> None:
    end = time.monotonic() + timeout
    while _jobs(wd):
        if time.monotonic() > end:
            raise AssertionError(f"jobs still running after {timeout} s: {_jobs(wd)}")
        time.sleep(0.05)


def _end(proc: subprocess.Popen) -> None:
    """SIGKILL whatever is left of the session of ``proc`` (Snakemake and its jobs); reap it."""
    try:
        os.killpg(proc.pid, signal.SIGKILL)
    except ProcessLookupError:
        pass
    proc.wait(timeout=30)


def _manifest(wd: Path) -> dict:
    from imod.io.manifest import manifest

    return manifest(wd / "results")


def _temporaries(wd: Path) -> list[str]:
    return sorted(str(p.relative_to(wd)) for p in (wd / "results").rglob(".*.tmp"))


@pytest.fixture(scope="session")
def sm() -> SimpleNamespace:
    """Snakemake helpers: ``run(wd, *args, check=True)``, ``start(wd, *args) -> Popen`` (its output:
    ``output(wd)``), ``jobs(wd) -> {pid: rule}``,
    ``wait_for_job(proc, wd, rule) -> pid``, ``wait_until_no_jobs(wd)``, ``end(proc)``, ``manifest(wd)``,
    ``temporaries(wd)``; ``TARGET`` (the subset's final artefact) and ``CASE``."""
    if not Path("/proc/self/cmdline").exists():
        pytest.skip("the reliability tier finds job processes through /proc (Linux)")
    return SimpleNamespace(run=_run, start=_start, output=_output, jobs=_jobs, wait_for_job=_wait_for_job,
                           wait_until_no_jobs=_wait_until_no_jobs, end=_end, manifest=_manifest,
                           temporaries=_temporaries, TARGET=TARGET, CASE=CASE)


@pytest.fixture(scope="session")
def fresh_workdir(tmp_path_factory):
    """``fresh_workdir(name) -> Path``: a temporary directory with copies of the repository's config/ and data/."""
    def make(name):
        wd = tmp_path_factory.mktemp(name)
        shutil.copytree(ROOT / "config", wd / "config")
        shutil.copytree(ROOT / "data", wd / "data")
        return wd
    return make


@pytest.fixture(scope="session")
def reference(fresh_workdir, sm):
    """The subset run uninterrupted: ``(workdir, manifest)``."""
    wd = fresh_workdir("reference")
    sm.run(wd, TARGET)
    return wd, sm.manifest(wd)
