"""Module use (issue 16): the workflow runs as a Snakemake ``module`` from a working directory outside the clone that
holds only a Snakefile and a copy of config/ (as snakedeploy deploys it), and gives the same artefacts as a run on
the clone's Snakefile in a working directory with config/ and data/.

The shipped data (data/vlti_stations.csv, data/optics/*.yaml, ...) are then read from the workflow's own copy
(workflow/rules/common.smk: shipped_path); results stay in the working directory.
"""

import shutil
from pathlib import Path

import pytest

from imod.io.manifest import compare_manifests, manifest

ROOT = Path(__file__).resolve().parents[2]

pytestmark = pytest.mark.pipeline

CASE = "fringe_tracking"
TARGETS = [f"results/cases/{CASE}/drs.nc", f"results/cases/{CASE}/drs_report.html"]
WRAPPER = f'''configfile: "config/config.yaml"


module imod:
    snakefile:
        "{ROOT / "Snakefile"}"
    config:
        config


use rule * from imod as imod_*
'''


@pytest.fixture(scope="module")
def module_run(tmp_path_factory, snakemake):
    wd = tmp_path_factory.mktemp("module_use")
    assert ROOT not in wd.parents
    shutil.copytree(ROOT / "config", wd / "config")
    (wd / "Snakefile").write_text(WRAPPER)
    proc = snakemake(wd, "--cores", "2", *TARGETS, snakefile=wd / "Snakefile")
    return wd, proc


@pytest.fixture(scope="module")
def clone_run(workdir, snakemake):
    wd = workdir("module_use_clone")
    snakemake(wd, "--cores", "2", *TARGETS)
    return wd


def test_module_run_outside_the_clone_uses_the_workflows_data(module_run):
    wd, proc = module_run
    assert not (wd / "data").exists()
    log = proc.stdout + proc.stderr
    for rule in ("imod_array_geometry", "imod_pupil_field", "imod_closed_loop", "imod_vinci", "imod_drs",
                 "imod_drs_report"):
        assert rule in log, rule
    for target in TARGETS:
        assert (wd / target).is_file(), target
    assert (wd / "results/cases" / CASE / "vis2.oifits").is_file()


def test_module_run_gives_the_artefacts_of_a_run_in_the_clone(module_run, clone_run):
    wd, _ = module_run
    a, b = manifest(clone_run / "results"), manifest(wd / "results")
    assert len(a) >= 7, sorted(a)
    assert compare_manifests(a, b) == []


def test_module_run_is_complete_on_a_second_plan(module_run, snakemake, planned_rules):
    """The resolved data paths are stable: nothing reruns (params and inputs unchanged)."""
    wd, _ = module_run
    assert planned_rules(snakemake(wd, "-n", *TARGETS, snakefile=wd / "Snakefile")) == {}
