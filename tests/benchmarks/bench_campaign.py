"""Issue 17 benchmark: a campaign's wall time with the case chains (campaign.chain: true, the default) against one
job per stage and case (campaign.chain: false, the path before issue 17), back to back on this machine.

    .venv/bin/python tests/benchmarks/bench_campaign.py [campaign] [--cores 2] [--modes per_stage,chain]
        (default campaign: magnitude_seeing, 120 cases; `example` (8 cases) for a quick look)

Each mode runs the campaign from scratch (`snakemake --cores N --quiet`) in its own temporary working directory
(copies of config/ and data/), one after the other. Printed per mode: the wall time, the jobs run, seconds per case,
and where the time went: the sum over the stage benchmark files (per_stage: whole jobs, i.e. interpreter start-up,
imports and compute; chain: each stage inside the chain process), the chain jobs' own benchmark sum, and the rest
(Snakemake planning and scheduling, the telescope and campaign rules). Then the start-up profile measured in fresh
interpreters: bare `python -c pass` and the imports of each stage script (`import imod.pipeline.<stage>` with what
the script imports), the per-job overhead that a chain pays once. Last: the speed-up (per_stage wall / chain wall),
the target (magnitude_seeing: <= 240 s on 2 cores, i.e. <= 2 s per case) and whether the case artefacts of the two
modes are byte-identical (results/cases/**, the campaign's aggregate.nc).
"""

from __future__ import annotations

import argparse
import csv
import os
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import yaml

ROOT = Path(__file__).resolve().parents[2]
STAGES = ["array_geometry", "disturbances", "closed_loop", "vinci", "vinci_fits", "drs"]
#: what each stage script imports (workflow/scripts/<stage>.py)
IMPORTS = {
    "array_geometry": "imod.io.netcdf, imod.logs, imod.pipeline.geometry",
    "disturbances": "imod.io.netcdf, imod.logs, imod.pipeline.disturbances",
    "closed_loop": "imod.io.netcdf, imod.logs, imod.pipeline.closed_loop",  # integrated: only for such cases
    "vinci": "imod.io.netcdf, imod.logs, imod.pipeline.vinci",
    "vinci_fits": "imod.io.netcdf, imod.logs, imod.pipeline.vinci",
    "drs": "imod.io.netcdf, imod.logs, imod.pipeline.drs",
}
ENV = {**os.environ, "OPENBLAS_NUM_THREADS": "1", "MPLCONFIGDIR": os.environ.get("MPLCONFIGDIR", "/tmp/mpl")}


def _benchmarks(wd: Path) -> dict[str, list[float]]:
    out: dict[str, list[float]] = {}
    for f in (wd / "results/benchmarks").rglob("*.tsv"):
        with f.open() as fh:
            out.setdefault(f.parent.name, []).extend(float(r["s"]) for r in csv.DictReader(fh, delimiter="\t"))
    return out


def run(campaign: str, chain: bool, cores: int, keep: Path) -> dict:
    """Run the campaign in a fresh directory under ``keep``; wall time, jobs and benchmark sums."""
    wd = keep / ("chain" if chain else "per_stage")
    shutil.copytree(ROOT / "config", wd / "config")
    shutil.copytree(ROOT / "data", wd / "data")
    path = wd / f"config/campaigns/{campaign}.yaml"
    cfg = yaml.safe_load(path.read_text())
    cfg["campaign"]["chain"] = chain
    path.write_text(yaml.safe_dump(cfg, sort_keys=False))
    t0 = time.perf_counter()
    proc = subprocess.run([sys.executable, "-m", "snakemake", "--snakefile", str(ROOT / "Snakefile"), "--cores",
                           str(cores), "--configfile", f"config/campaigns/{campaign}.yaml"], cwd=wd, env=ENV,
                          capture_output=True, text=True)
    wall = time.perf_counter() - t0
    if proc.returncode:
        sys.exit(f"campaign run failed (chain={chain}):\n{proc.stderr[-3000:]}")
    jobs = proc.stderr.count("\nrule ") + proc.stderr.count("\nlocalrule ")
    n_cases = len(list((wd / "results/cases").iterdir()))
    return {"wd": wd, "wall": wall, "jobs": jobs, "cases": n_cases, "bench": _benchmarks(wd)}


def import_profile(repeat: int = 3) -> dict[str, float]:
    """Seconds for a fresh interpreter (``python``) and for each stage script's imports (best of ``repeat``)."""
    def best(code: str) -> float:
        times = []
        for _ in range(repeat):
            t0 = time.perf_counter()
            subprocess.run([sys.executable, "-c", code], check=True, env=ENV)
            times.append(time.perf_counter() - t0)
        return min(times)

    out = {"python": best("pass")}
    for stage, mods in IMPORTS.items():
        out[stage] = best(f"import {mods}")
    return out


def identical(a: Path, b: Path, campaign: str) -> tuple[int, list[str]]:
    files = sorted(p.relative_to(a) for p in (a / "results/cases").rglob("*") if p.is_file())
    files.append(Path(f"results/campaigns/{campaign}/aggregate.nc"))
    return len(files), [str(f) for f in files if not (b / f).is_file() or (a / f).read_bytes() != (b / f).read_bytes()]


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("campaign", nargs="?", default="magnitude_seeing")
    ap.add_argument("--cores", type=int, default=2)
    ap.add_argument("--modes", default="per_stage,chain")
    args = ap.parse_args()
    modes = args.modes.split(",")
    print(f"campaign {args.campaign}, --cores {args.cores}, load before: {os.getloadavg()[0]:.2f}")
    with tempfile.TemporaryDirectory(prefix="bench-campaign-") as tmp:
        res = {}
        for m in modes:
            res[m] = r = run(args.campaign, m == "chain", args.cores, Path(tmp))
            stage_sum = sum(sum(r["bench"].get(s, [])) for s in STAGES)
            chain_sum = sum(r["bench"].get("case_chain", []))
            per_stage = {s: statistics.fmean(r["bench"][s]) for s in STAGES if r["bench"].get(s)}
            print(f"{m}: wall {r['wall']:.1f} s for {r['cases']} cases ({r['wall'] / r['cases']:.2f} s per case), "
                  f"{r['jobs']} jobs; stage benchmark sum {stage_sum:.1f} s"
                  + (f", chain jobs {chain_sum:.1f} s" if chain_sum else "")
                  + f"; per stage mean [s]: {', '.join(f'{s} {v:.3f}' for s, v in per_stage.items())}; "
                  f"load after {os.getloadavg()[0]:.2f}")
        prof = import_profile()
        print("start-up profile (fresh interpreter, best of 3) [s]: "
              + ", ".join(f"{k} {v:.2f}" for k, v in prof.items()))
        print(f"  per case, one job per stage pays {sum(prof[s] for s in STAGES):.1f} s of start-up and imports; "
              "a chain pays it once per condition")
        if set(modes) >= {"per_stage", "chain"}:
            a, b = res["per_stage"], res["chain"]
            n, diff = identical(a["wd"], b["wd"], args.campaign)
            print(f"speed-up per_stage / chain: {a['wall'] / b['wall']:.2f}x; chain wall {b['wall']:.1f} s "
                  f"(target <= 240 s for 120 cases on 2 cores); artefacts byte-identical: "
                  f"{n - len(diff)}/{n}" + (f" (differ: {diff[:5]})" if diff else ""))


if __name__ == "__main__":
    main()
