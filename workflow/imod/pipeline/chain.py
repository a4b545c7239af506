"""Run a sequence of rule scripts in one process: the campaign case chains (``workflow/rules/case_chain.smk``).

A case chain job runs the per-case stage scripts (``array_geometry.py`` … ``drs.py``) of a campaign condition's
replicates one after the other, each with a stand-in for the ``snakemake`` object that carries exactly the input,
output, params and log of the stage rule. The scripts, and so the artefacts, are the ones a one-job-per-stage run
executes; what is saved is the interpreter start-up and the imports (numpy, scipy, xarray, netCDF4, astropy),
paid once per chain instead of once per stage and case.

Each stage also gets the benchmark file the stage rule's ``benchmark:`` directive would write
(``results/benchmarks/<rule>/<case>.tsv``, Snakemake's columns) from in-process measurements, so the campaign
report's run-time table reads the same files in both modes. This module does not import snakemake.
"""

from __future__ import annotations

import os
import resource
import runpy
import time
from collections.abc import Mapping
from typing import Any

__all__ = ["BENCHMARK_COLUMNS", "Named", "StageJob", "run_stage", "run_stages", "write_benchmark"]

#: header of a Snakemake benchmark file (snakemake.benchmark.BenchmarkRecord, version 9)
BENCHMARK_COLUMNS = ("s", "h:m:s", "max_rss", "max_vms", "max_uss", "max_pss", "io_in", "io_out", "mean_load",
                     "cpu_time")


class Named(list):
    """A list of values that also answers by name, like Snakemake's ``input``/``output``/``params`` objects.

    Parameters
    ----------
    items : mapping
        ``{name: value}`` in declaration order; a value is a path (str), a list of paths, or a param.
    """

    def __init__(self, items: Mapping[str, Any]):
        super().__init__(items.values())
        self._names = dict(items)

    def __getattr__(self, name: str) -> Any:
        try:
            return self.__dict__["_names"][name]
        except KeyError:
            raise AttributeError(name) from None

    def keys(self):
        """The names, in declaration order."""
        return self._names.keys()


class StageJob:
    """Stand-in for the ``snakemake`` object of one stage rule's job.

    Parameters
    ----------
    rule : str
        The stage rule's name (``array_geometry``, …).
    input, output, params : mapping
        The job's named inputs, outputs (paths) and params, as the stage rule declares them.
    log : str
        The job's log file.
    threads : int
        Threads granted to the job.
    """

    def __init__(self, rule: str, input: Mapping, output: Mapping, params: Mapping, log: str, threads: int = 1):
        self.rule = rule
        self.input = Named(input)
        self.output = Named(output)
        self.params = Named(params)
        self.log = [log]
        self.threads = threads
        self.wildcards = Named({})


def _hms(seconds: float) -> str:
    s = int(seconds)
    return f"{s // 3600}:{s % 3600 // 60:02d}:{s % 60:02d}"


def write_benchmark(path: str | os.PathLike, *, wall_s: float, cpu_s: float, max_rss_mb: float) -> None:
    """Write a benchmark file in Snakemake's format, one row.

    Parameters
    ----------
    path : path-like
        The file (``results/benchmarks/<rule>/<case>.tsv``); its directory is created.
    wall_s : float
        Wall time of the stage [s] (column ``s``).
    cpu_s : float
        CPU time of the process during the stage, all threads [s] (column ``cpu_time``).
    max_rss_mb : float
        Peak resident set size of the process so far [MB] (column ``max_rss``): in a chain, the largest of this
        stage and the stages before it in the same process.
    """
    row = {c: "NA" for c in BENCHMARK_COLUMNS}
    row.update({"s": f"{wall_s:.4f}", "h:m:s": _hms(wall_s), "max_rss": f"{max_rss_mb:.2f}",
                "cpu_time": f"{cpu_s:.2f}"})
    os.makedirs(os.path.dirname(os.fspath(path)) or ".", exist_ok=True)
    with open(path, "w") as fh:
        fh.write("\t".join(BENCHMARK_COLUMNS) + "\n" + "\t".join(row[c] for c in BENCHMARK_COLUMNS) + "\n")


def run_stage(script: str | os.PathLike, job: StageJob) -> None:
    """Execute one rule script with ``job`` as its ``snakemake`` object (in this process, fresh globals).

    Parameters
    ----------
    script : path-like
        The stage rule's script (``workflow/scripts/<rule>.py``).
    job : StageJob
        What the script reads as ``snakemake``.
    """
    runpy.run_path(os.fspath(script), init_globals={"snakemake": job}, run_name="__snakemake_stage__")


def _note(chain_log: str | None, text: str) -> None:
    """Append one line to the chain's own log (the stage scripts take over the logging module in turn)."""
    if chain_log:
        with open(chain_log, "a", encoding="utf-8") as fh:
            fh.write(f"{time.strftime('%Y-%m-%d %H:%M:%S')} imod.pipeline.chain INFO {text}\n")


def run_stages(steps: list[Mapping], scripts_dir: str | os.PathLike, *, threads: int = 1,
               chain_log: str | None = None) -> list[dict]:
    """Run stage scripts in order, each with its job, and write each stage's benchmark file.

    Parameters
    ----------
    steps : list of mapping
        Per stage: ``rule``, ``script`` (file name under ``scripts_dir``), ``input``, ``output``, ``params``
        (mappings as the stage rule declares them), ``log`` and ``benchmark`` (paths).
    scripts_dir : path-like
        The workflow's ``scripts`` directory.
    threads : int
        Threads granted to every stage.
    chain_log : str, optional
        The chain's own log: one line per stage (rule, case log, wall and CPU time) and, on failure, the stage
        that failed and the log that holds its traceback.

    Returns
    -------
    list of dict
        Per stage: ``rule``, ``log``, ``wall_s`` and ``cpu_s`` [s].

    Raises
    ------
    Exception
        Whatever a stage script raises (its own log holds the message and traceback); later stages do not run.
    """
    done = []
    for i, step in enumerate(steps, 1):
        job = StageJob(step["rule"], step["input"], step["output"], step["params"], step["log"], threads)
        t0, c0 = time.perf_counter(), time.process_time()
        try:
            run_stage(os.path.join(scripts_dir, step["script"]), job)
        except BaseException as exc:
            _note(chain_log, f"stage {i}/{len(steps)} ({step['rule']}) FAILED: {type(exc).__name__}: {exc} "
                             f"(message and traceback in {step['log']})")
            raise
        wall, cpu = time.perf_counter() - t0, time.process_time() - c0
        write_benchmark(step["benchmark"], wall_s=wall, cpu_s=cpu,
                        max_rss_mb=resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024)
        _note(chain_log, f"stage {i}/{len(steps)} ({step['rule']}, log {step['log']}): done in {wall:.2f} s "
                         f"({cpu:.2f} s CPU)")
        done.append({"rule": step["rule"], "log": step["log"], "wall_s": wall, "cpu_s": cpu})
    return done
