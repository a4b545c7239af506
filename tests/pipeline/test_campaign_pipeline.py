"""Pipeline tier for campaigns: Snakemake on campaign files in a temporary working directory.

A two-case campaign (test config, two seeing values) runs once; the checks: the campaign artefacts and report
exist with per-rule run times and the progress lines in the rule log; adding one grid value schedules exactly
one new case chain (plus the campaign aggregate and report) and no telescope artefact; removing one reruns no case;
the same campaign with ``campaign.chain: false`` (one job per stage and case) gives byte-identical case artefacts,
logs of the same stages and benchmark files of the same rules; the shipped example campaign plans 4 chains of 2
cases sharing one pupil field; bad campaigns stop before any job with a message naming the problem.
"""

import json
import shutil

import pytest
import xarray as xr
import yaml

pytestmark = pytest.mark.pipeline
CASE_RULES = {"array_geometry", "disturbances", "closed_loop", "vinci", "vinci_fits", "drs"}


@pytest.fixture(scope="session")
def campaign_snakemake(snakemake):
    """``campaign_snakemake(workdir, configfile, *args, check=True)``: Snakemake in ``workdir`` with a campaign (or
    other) config file relative to it."""
    return lambda workdir, configfile, *args, check=True: snakemake(workdir, *args, check=check, configfile=configfile)


def write_campaign(wd, name, campaign):
    path = wd / "config/campaigns" / f"{name}.yaml"
    path.write_text(yaml.safe_dump({"campaign": {"name": name, **campaign}}, sort_keys=False))
    return str(path.relative_to(wd))


SMALL = {"base": "config/test.yaml", "grid": {"atmosphere.r0_m": [0.7, 1.1]}, "labels": {"atmosphere.r0_m": "r0"}}


@pytest.fixture(scope="module")
def run(workdir, campaign_snakemake):
    wd = workdir("campaign")
    campaign_snakemake(wd, write_campaign(wd, "small", SMALL), "--cores", "2")
    return wd


def test_campaign_artefacts_and_report(run):
    out = run / "results/campaigns/small"
    with xr.open_dataset(out / "aggregate.nc") as ds:
        assert list(ds["case"].values) == ["small__r0_0p7", "small__r0_1p1"]
        # worse seeing, larger residual piston left by the loop (bright star: the floor regime)
        assert ds["residual_opd_rms"].values[0] > ds["residual_opd_rms"].values[1]
        assert ds["seeing"].values[1] == pytest.approx(0.55, abs=0.01)
    summary = json.loads((out / "summary.json").read_text())
    assert set(summary["conditions"]) == {"small__r0_0p7", "small__r0_1p1"}
    for png in ("opd_vs_magnitude", "vis2_vs_seeing", "coupling_vs_seeing", "rejected_vs_magnitude"):
        assert (out / "figures" / f"{png}.png").read_bytes()[:4] == b"\x89PNG"
    html = (out / "report.html").read_text()
    assert "Run times per rule" in html and "<td>closed_loop</td><td>2</td>" in html
    runtimes = (out / "runtimes.tsv").read_text().splitlines()
    assert {line.split("\t")[0] for line in runtimes[1:]} == CASE_RULES
    log = (run / "results/logs/campaign_aggregate/small.log").read_text()
    assert "campaign aggregate: cases read: 2/2 (100%)" in log
    assert (run / "results/telescopes/SID/optics/pupil_field.nc").is_file()


def test_adding_one_grid_value_schedules_only_the_new_case(run, campaign_snakemake, planned_rules):
    assert planned_rules(campaign_snakemake(run, "config/campaigns/small.yaml", "-n")) == {}
    grown = write_campaign(run, "small", {**SMALL, "grid": {"atmosphere.r0_m": [0.7, 0.9, 1.1]}})
    proc = campaign_snakemake(run, grown, "-n")
    assert planned_rules(proc) == {"case_chain": 1, "campaign_aggregate": 1, "campaign_report": 1}
    assert "wildcards: condition=small__r0_0p9\n" in proc.stdout and "rule pupil_field:" not in proc.stdout
    write_campaign(run, "small", SMALL)  # restore for the other tests


def test_chain_and_per_stage_jobs_give_identical_artefacts(run, workdir, campaign_snakemake):
    """campaign.chain: false (one job per stage and case, as before issue 17) against the default chains."""
    wd = workdir("campaign_per_stage")
    campaign_snakemake(wd, write_campaign(wd, "small", {**SMALL, "chain": False}), "--cores", "2")
    files = sorted(p.relative_to(run) for p in (run / "results/cases").rglob("*") if p.is_file())
    other = sorted(p.relative_to(wd) for p in (wd / "results/cases").rglob("*") if p.is_file())
    assert files == other and len(files) == 2 * 7
    assert [f for f in files if (run / f).read_bytes() != (wd / f).read_bytes()] == []
    assert (run / "results/campaigns/small/aggregate.nc").read_bytes() == (
        wd / "results/campaigns/small/aggregate.nc").read_bytes()
    # the same stage logs and benchmark files (plus the chain's own log and benchmark)
    for kind in ("logs", "benchmarks"):
        assert {p.parent.name for p in (run / "results" / kind).rglob("small__*")} == CASE_RULES | {"case_chain"}
        assert {p.parent.name for p in (wd / "results" / kind).rglob("small__*")} == CASE_RULES
    assert "imod.progress INFO drs: done" in (run / "results/logs/drs/small__r0_0p7.log").read_text()
    chain_log = (run / "results/logs/case_chain/small__r0_0p7.log").read_text()
    assert "stage 6/6 (drs, log results/logs/drs/small__r0_0p7.log): done in" in chain_log
    shutil.rmtree(wd / "results")


def test_removing_a_grid_value_leaves_the_other_cases_untouched(run, campaign_snakemake, planned_rules):
    shrunk = write_campaign(run, "small", {**SMALL, "grid": {"atmosphere.r0_m": [1.1]}})
    assert planned_rules(campaign_snakemake(run, shrunk, "-n")) == {"campaign_aggregate": 1, "campaign_report": 1}
    write_campaign(run, "small", SMALL)  # restore for the other tests


def test_example_campaign_plans_eight_cases_sharing_telescope_artefacts(workdir, campaign_snakemake, planned_rules):
    wd = workdir("example")
    rules = planned_rules(campaign_snakemake(wd, "config/campaigns/example.yaml", "-n"))
    # one case chain per condition (2 magnitudes x 2 seeing values), each of the 2 replicates
    assert rules == {"case_chain": 4, "pupil_field": 1, "campaign_aggregate": 1, "campaign_report": 1}


@pytest.mark.parametrize("campaign,expect", [
    ({"grid": {"atmosphere.r0": [1.0]}}, "unknown config key 'atmosphere.r0'"),
    ({"grid": {"atmosphere.r0_m": [0.5, 200.0]}}, "cases.bad__r0_m_200p0.atmosphere.r0_m' = 200.0"),
    ({"grid": {}}, "empty grid"),
    ({"grid": {"atmosphere.r0_m": []}}, "empty list of values"),
    ({"list": [{"name": "x", "atmosphere.r0_m": 1.0}, {"name": "x", "atmosphere.r0_m": 0.5}]},
     "duplicate case name 'bad__x'"),
])
def test_bad_campaign_stops_before_any_job(workdir, campaign_snakemake, campaign, expect):
    wd = workdir("bad")
    proc = campaign_snakemake(wd, write_campaign(wd, "bad", {"base": "config/test.yaml", **campaign}), "--cores",
                              "1", check=False)
    assert proc.returncode != 0
    assert expect in proc.stdout + proc.stderr
    assert not (wd / "results").exists()
