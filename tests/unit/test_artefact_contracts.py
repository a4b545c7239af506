"""Nothing silently wrong (issue 15): artefacts read back, writes that fail, killed writers, rule logs.

Each bad input has one message naming the file, what is wrong, and for an artefact its producing rule and the cure
(``snakemake --forcerun <rule>``); a full disk or a denied permission names the destination; a killed writer's
temporary file is removed by the next write; an uncaught exception in a rule script lands in the rule log.
"""

from __future__ import annotations

import errno
import os
import re
import shutil
import subprocess
import sys
import textwrap
import time
from collections import namedtuple
from pathlib import Path

import numpy as np
import pytest
import xarray as xr

from imod.io import atomic
from imod.io.atomic import atomic_path, remove_stale_temporaries
from imod.io.errors import ArtefactError, ArtefactWriteError
from imod.io.netcdf import read_dataset, require_variables, var, write_dataset
from imod.io.producers import PRODUCERS, producer

ROOT = Path(__file__).resolve().parents[2]
DIST = "results/cases/c1/disturbances.nc"


def _ds(n=2000):
    rng = np.random.default_rng(0)
    return xr.Dataset({"piston_opd": var(rng.normal(size=(n, 2)), ("time", "arm"), "m", "piston")},
                      coords={"time": var(np.arange(n) / 4000.0, "time", "s", "time")})


@pytest.fixture
def artefact(tmp_path, monkeypatch):
    """A real disturbances-like artefact at results/cases/c1/disturbances.nc below a working directory."""
    monkeypatch.chdir(tmp_path)
    write_dataset(_ds(), DIST, title="t")
    return Path(DIST)


# ---------------------------------------------------------------- read-back contracts
def _assert_cure(msg, path, rule):
    assert str(path) in msg
    assert f"made by rule {rule}" in msg
    assert f"snakemake --forcerun {rule}" in msg


def test_truncated_netcdf_names_file_sizes_rule_and_cure(artefact):
    data = artefact.read_bytes()
    artefact.write_bytes(data[: len(data) // 2])
    with pytest.raises(ArtefactError) as e:
        read_dataset(artefact)
    msg = str(e.value)
    assert f"truncated netCDF/HDF5 file: {len(data) // 2} bytes on disk, its superblock says {len(data)} bytes" in msg
    _assert_cure(msg, artefact, "disturbances")
    assert e.value.rule == "disturbances"


def test_empty_file_is_reported_as_truncated(artefact):
    artefact.write_bytes(b"")
    with pytest.raises(ArtefactError, match=r"empty file \(0 bytes\): truncated") as e:
        read_dataset(artefact)
    _assert_cure(str(e.value), artefact, "disturbances")


def test_corrupt_body_is_reported_as_corrupt(artefact):
    data = artefact.read_bytes()
    artefact.write_bytes(data[:2048] + bytes(len(data) - 2048))
    with pytest.raises(ArtefactError, match=r"corrupt netCDF/HDF5 file \(\d+ bytes\)"):
        read_dataset(artefact)


def test_fits_file_at_a_netcdf_artefact_path(artefact):
    from astropy.io import fits

    fits.HDUList([fits.PrimaryHDU(np.zeros(4))]).writeto(artefact, overwrite=True)
    with pytest.raises(ArtefactError, match=r"not a netCDF file \(a FITS file, 5760 bytes starting b'SIMPLE") as e:
        read_dataset(artefact)
    _assert_cure(str(e.value), artefact, "disturbances")


def test_text_file_at_a_netcdf_artefact_path(artefact):
    artefact.write_text("version https://git-lfs.github.com/spec/v1\n")
    with pytest.raises(ArtefactError, match=r"not a netCDF file \(a Git LFS pointer, 43 bytes starting .* expected "
                                            "the netCDF-4/HDF5 signature"):
        read_dataset(artefact)


def test_png_at_a_netcdf_artefact_path_is_named_a_png(artefact):
    artefact.write_bytes(b"\x89PNG\r\n\x1a\n" + bytes(100))
    with pytest.raises(ArtefactError, match=r"not a netCDF file \(a PNG image, 108 bytes"):
        read_dataset(artefact)


def test_corrupt_artefact_in_a_manifest_is_named(artefact):
    from imod.io.manifest import manifest

    artefact.write_bytes(b"\x89HDF\r\n\x1a\n" + bytes(100))
    with pytest.raises(ArtefactError, match=r"disturbances.nc: cannot digest it .*made by rule disturbances"):
        manifest("results")


def test_missing_variable_is_named_with_what_the_file_has(artefact):
    with pytest.raises(ArtefactError) as e:
        read_dataset(artefact, variables=["piston_opd", "tilt"])
    msg = str(e.value)
    assert "variable(s) ['tilt'] missing (it has ['piston_opd', 'time'])" in msg
    _assert_cure(msg, artefact, "disturbances")


def test_wrong_dims_are_named_with_the_expected_ones(artefact):
    ds = read_dataset(artefact)
    with pytest.raises(ArtefactError, match=r"'piston_opd' has dims \('time', 'arm'\), expected \('arm', 'time'\)"):
        require_variables(ds, {"piston_opd": ("arm", "time"), "time": None}, artefact)
    require_variables(ds, {"piston_opd": ("time", "arm")}, artefact)  # the right ones pass
    require_variables(ds, "time", artefact)


def test_stage_check_without_a_path_names_the_file_read(artefact):
    ds = read_dataset(artefact)  # a stage gets the dataset only: the path comes from ds.encoding["source"]
    with pytest.raises(ArtefactError, match=r"c1/disturbances.nc: variable\(s\) \[.tilt.\] missing .*disturbances"):
        require_variables(ds, ["tilt"])
    with pytest.raises(ArtefactError, match=r"^in-memory dataset: variable\(s\) \['tilt'\] missing"):
        require_variables(_ds(), ["tilt"])


def test_missing_artefact_names_its_rule(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    with pytest.raises(FileNotFoundError, match=r"vinci.nc not found\. It is made by rule vinci"):
        read_dataset("results/cases/x/vinci.nc")
    Path("results/cases/x/vinci.nc").mkdir(parents=True)
    with pytest.raises(FileNotFoundError, match="is a directory, not a netCDF file"):
        read_dataset("results/cases/x/vinci.nc")


def test_bad_input_file_outside_results_is_called_an_input(tmp_path):
    p = tmp_path / "mine.nc"
    p.write_bytes(b"\x89HDF\r\n\x1a\n" + bytes(100))
    with pytest.raises(ArtefactError, match="not made by the pipeline .*replace it with a valid one") as e:
        read_dataset(p)
    assert e.value.rule is None


def test_good_artefact_reads_back_unchanged(artefact):
    ds = read_dataset(artefact, variables={"piston_opd": ("time", "arm")})
    xr.testing.assert_identical(ds.drop_attrs(), _ds().drop_attrs())


# ---------------------------------------------------------------- producers table
def _declared_outputs() -> dict[str, tuple[str, ...]]:
    """rule -> output patterns parsed from workflow/rules/*.smk (``{{x}}`` -> ``{x}``, multiext prefix + ``{ext}``)."""
    out = {}
    for f in sorted((ROOT / "workflow" / "rules").glob("*.smk")):
        text = f.read_text()
        for m in re.finditer(r"^(?:rule|checkpoint) (\w+):\n(.*?)(?=^\S|\Z)", text, re.S | re.M):
            name, body = m.groups()
            o = re.search(r"^    output:\n(.*?)(?=^    \w+:|\Z)", body, re.S | re.M)
            if o:
                pats = re.findall(r'(multiext\()?"(results/[^"]*)"', o.group(1))
                out[name] = tuple((p + "{ext}" if mx else p).replace("{{", "{").replace("}}", "}") for mx, p in pats)
    return out


def test_producers_table_matches_the_rules_outputs():
    declared = _declared_outputs()
    assert len(declared) >= 20, declared  # the parse found the rules
    assert {r: set(p) for r, p in PRODUCERS.items()} == {r: set(p) for r, p in declared.items()}


@pytest.mark.parametrize("path, rule", [
    ("results/cases/a/disturbances.nc", "disturbances"),
    ("/scratch/run 1/results/cases/a/vinci.fits", "vinci_fits"),
    ("results/cases/a/drs.nc", "drs"),
    ("results/observations/o/drs.nc", "drs_observation"),
    ("results/cases/a/drs_report.html", "drs_report"),
    ("results/telescopes/UT/structure/fem.K.mtx", "structure_fem"),
    ("results/telescopes/UT/structure/figures/x.png", "structure_reduce"),
    ("results/telescopes/UT/structure/plant_reduced.nc", "structure_reduce"),
    ("data/observations/x.fits", None),
    ("results/cases/a/notes.txt", None),
])
def test_producer_of_paths(path, rule):
    assert producer(path) == rule


# ---------------------------------------------------------------- disk full, permission, read-only
def test_disk_full_real_tmpfs_names_path_and_free_space(tmp_path):
    """A 1 MiB tmpfs (needs root and mount rights; skipped elsewhere): the real netCDF4 'HDF error'."""
    mnt = tmp_path / "tiny"
    mnt.mkdir()
    if os.geteuid() != 0 or shutil.which("mount") is None:
        pytest.skip("mounting a tmpfs needs root")
    if subprocess.run(["mount", "-t", "tmpfs", "-o", "size=1m", "tmpfs", str(mnt)], capture_output=True).returncode:
        pytest.skip("cannot mount a tmpfs here")
    try:
        dest = mnt / "results" / "cases" / "c" / "disturbances.nc"
        with pytest.raises(ArtefactWriteError) as e:
            write_dataset(_ds(200_000), dest, title="t")
        assert e.value.errno == errno.ENOSPC
        assert f"cannot write {dest}: no space left on device: " in str(e.value)
        assert f"free on {mnt}" in str(e.value)
        assert list(dest.parent.iterdir()) == []  # nothing left behind
    finally:
        subprocess.run(["umount", "-l", str(mnt)], check=False)  # lazy: netCDF4 may still hold the failed file


def test_disk_full_hdf_error_is_translated(tmp_path, monkeypatch):
    def full(self, path, **kw):
        Path(path).write_bytes(b"\x89HDF partial")
        raise RuntimeError("NetCDF: HDF error")

    monkeypatch.setattr(xr.Dataset, "to_netcdf", full)
    monkeypatch.setattr("imod.io.errors.shutil.disk_usage", lambda p: namedtuple("U", "total used free")(10, 10, 0))
    dest = tmp_path / "out" / "a.nc"
    with pytest.raises(ArtefactWriteError) as e:
        write_dataset(_ds(), dest, title="t")
    assert e.value.errno == errno.ENOSPC and e.value.filename == str(dest)
    assert f"cannot write {dest}: no space left on device: 0 bytes free on " in str(e.value)
    assert "(RuntimeError: NetCDF: HDF error)" in str(e.value)
    assert isinstance(e.value.__cause__, RuntimeError)
    assert list(dest.parent.iterdir()) == []


def test_hdf_error_with_room_left_is_not_called_disk_full(tmp_path, monkeypatch):
    def broken(self, path, **kw):
        raise RuntimeError("NetCDF: HDF error")

    monkeypatch.setattr(xr.Dataset, "to_netcdf", broken)
    with pytest.raises(RuntimeError, match="^NetCDF: HDF error$"):
        write_dataset(_ds(), tmp_path / "a.nc", title="t")
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize("code, words", [(errno.ENOSPC, "no space left on device"),
                                         (errno.EDQUOT, "disk quota exceeded"),
                                         (errno.EROFS, "read-only file system")])
def test_oserror_inside_the_block_is_translated(tmp_path, code, words):
    dest = tmp_path / "x.html"
    with pytest.raises(ArtefactWriteError, match=f"cannot write {re.escape(str(dest))}: {words}") as e:
        with atomic_path(dest) as tmp:
            Path(tmp).write_text("half")
            raise OSError(code, os.strerror(code))
    assert e.value.errno == code
    assert list(tmp_path.iterdir()) == []


def test_permission_denied_by_mode(tmp_path):
    if os.geteuid() == 0:
        pytest.skip("root ignores directory modes (the monkeypatched test below covers root)")
    d = tmp_path / "ro"
    d.mkdir()
    d.chmod(0o555)
    try:
        with pytest.raises(ArtefactWriteError, match=rf"cannot write {re.escape(str(d))}/a.nc: permission denied: "
                                                     rf"directory {re.escape(str(d))} is dr-xr-xr-x"):
            write_dataset(_ds(), d / "a.nc", title="t")
    finally:
        d.chmod(0o755)


def test_permission_denied_names_directory_and_mode(tmp_path, monkeypatch):
    def denied(*a, **kw):
        raise PermissionError(errno.EACCES, "Permission denied")

    monkeypatch.setattr(atomic.tempfile, "mkstemp", denied)
    dest = tmp_path / "results" / "a.nc"
    with pytest.raises(ArtefactWriteError) as e:
        write_dataset(_ds(), dest, title="t")
    assert e.value.errno == errno.EACCES
    assert f"cannot write {dest}: permission denied: directory {dest.parent} is drwx" in str(e.value)
    assert f"you are uid {os.geteuid()}" in str(e.value)


def test_other_errors_pass_unchanged(tmp_path):
    with pytest.raises(ValueError, match="^mine$"):
        with atomic_path(tmp_path / "a.txt"):
            raise ValueError("mine")
    with pytest.raises(FileNotFoundError):
        with atomic_path(tmp_path / "b.txt"):
            raise FileNotFoundError(errno.ENOENT, "gone")
    assert list(tmp_path.iterdir()) == []


# ---------------------------------------------------------------- leftovers of killed writers
def _dead_pid() -> int:
    p = subprocess.Popen([sys.executable, "-c", "pass"])
    p.wait()
    return p.pid


def test_temporary_name_carries_host_and_pid(tmp_path):
    with atomic_path(tmp_path / "a.nc") as tmp:
        assert re.fullmatch(rf"\.a\.nc\.{atomic._HOST}-{os.getpid()}\.[a-z0-9_]+\.tmp", Path(tmp).name)


def test_leftover_of_a_dead_writer_is_removed_live_ones_kept(tmp_path):
    dest = tmp_path / "disturbances.nc"
    dead = tmp_path / f".disturbances.nc.{atomic._HOST}-{_dead_pid()}.abc123.tmp"
    live = tmp_path / f".disturbances.nc.{atomic._HOST}-{os.getppid()}.def456.tmp"
    foreign_old = tmp_path / ".disturbances.nc.0badc0de-12.ghi789.tmp"
    foreign_new = tmp_path / ".disturbances.nc.0badc0de-13.jkl012.tmp"
    untagged_old = tmp_path / ".disturbances.nc.k2j3h4g5.tmp"
    other = tmp_path / f".disturbances.nc.bak.{atomic._HOST}-{_dead_pid()}.mno345.tmp"  # another destination's
    for p in (dead, live, foreign_old, foreign_new, untagged_old, other):
        p.write_bytes(b"partial")
    old = time.time() - 2 * atomic.FOREIGN_STALE_S
    os.utime(foreign_old, (old, old))
    os.utime(untagged_old, (old, old))
    write_dataset(_ds(), dest, title="t")
    left = sorted(p.name for p in tmp_path.iterdir())
    assert left == sorted([dest.name, live.name, foreign_new.name, other.name])


def test_remove_stale_temporaries_reports_what_it_removed(tmp_path):
    dead = tmp_path / f".a.fits.{atomic._HOST}-{_dead_pid()}.x1.tmp"
    dead.write_bytes(b"")
    assert remove_stale_temporaries(tmp_path / "a.fits") == [dead]
    assert remove_stale_temporaries(tmp_path / "missing" / "a.fits") == []


# ---------------------------------------------------------------- the rule log holds the failure
def _run_script(tmp_path, body):
    script = tmp_path / "rule_script.py"
    script.write_text(textwrap.dedent(body))
    log = tmp_path / "results" / "logs" / "myrule" / "case1.log"
    env = {**os.environ, "PYTHONPATH": str(ROOT / "workflow")}
    proc = subprocess.run([sys.executable, str(script), str(log)], capture_output=True, text=True, env=env,
                          timeout=120)
    return proc, log


def test_uncaught_exception_lands_in_the_rule_log(tmp_path):
    proc, log = _run_script(tmp_path, """
        import logging, sys
        from imod.logs import configure_logging
        configure_logging(sys.argv[1])
        logging.getLogger("stage").info("reading inputs")
        def stage():
            raise ValueError("expected 2 arms, got 1")
        stage()
    """)
    assert proc.returncode == 1
    text = log.read_text()
    assert "stage INFO reading inputs" in text
    assert "CRITICAL rule myrule failed: ValueError: expected 2 arms, got 1" in text
    assert "Traceback (most recent call last):" in text and 'raise ValueError("expected 2 arms, got 1")' in text
    assert proc.stderr.count("Traceback (most recent call last):") == 1  # the terminal gets it once


def test_exception_in_a_thread_lands_in_the_rule_log(tmp_path):
    proc, log = _run_script(tmp_path, """
        import sys, threading
        from imod.logs import configure_logging
        configure_logging(sys.argv[1])
        def work():
            raise KeyError("psd_piston")
        t = threading.Thread(target=work, name="worker-1")
        t.start(); t.join()
    """)
    assert proc.returncode == 0
    text = log.read_text()
    assert "rule myrule (thread worker-1) failed: KeyError: 'psd_piston'" in text and "Traceback" in text


def test_fatal_signal_stack_lands_in_the_rule_log(tmp_path):
    proc, log = _run_script(tmp_path, """
        import faulthandler, sys
        from imod.logs import configure_logging
        configure_logging(sys.argv[1])
        faulthandler._sigsegv()
    """)
    assert proc.returncode != 0
    assert "Fatal Python error: Segmentation fault" in log.read_text()


def test_every_rule_script_configures_its_log_before_any_work():
    """The hooks above only help if each rule script calls ``configure_logging(snakemake.log[0])`` before any other
    statement than imports and its docstring (and every rule with a script declares a log)."""
    import ast

    late = []
    for f in sorted((ROOT / "workflow" / "scripts").glob("*.py")):
        body = [n for n in ast.parse(f.read_text()).body
                if not isinstance(n, ast.Import | ast.ImportFrom)
                and not (isinstance(n, ast.Expr) and isinstance(n.value, ast.Constant))]
        first = ast.unparse(body[0]) if body else ""
        if first != "configure_logging(snakemake.log[0])":
            late.append(f"{f.name}: {first}")
    assert late == []
    for f in sorted((ROOT / "workflow" / "rules").glob("*.smk")):
        for m in re.finditer(r"^rule (\w+):\n(.*?)(?=^\S|\Z)", f.read_text(), re.S | re.M):
            if re.search(r"^    script:", m.group(2), re.M):
                assert re.search(r"^    log:", m.group(2), re.M), f"rule {m.group(1)} ({f.name}) has no log:"
