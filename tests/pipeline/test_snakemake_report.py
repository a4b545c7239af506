"""Snakemake's report is a deliverable (issue 16): after a run of config/test.yaml, ``snakemake --report
report.html`` writes one self-contained file with every figure and page of the run, by stage (category), with the
captions of workflow/report/ and the labels that tell the cases apart.

The test config builds the siderostat optics, two cases with their DRS reports and the all-cases report; the
structure, integrated-model, validation, campaign and night entries come with configs that build them (the rules
flag every figure and page: tests/unit/test_workflow_rules.py).
"""

import base64
import json
import re

import pytest

pytestmark = pytest.mark.pipeline

CASES = ("fringe_tracking", "no_fringe_tracking")
DRS_FIGURES = ("drs_mu2_per_scan", "drs_mu2_histogram", "drs_fourier_vs_wavelet", "drs_transfer_function")


def _js_object(html, name):
    """The JSON literal assigned to ``var <name> = {...}`` in the report's page (the report's data, not its code)."""
    i = html.index(f"var {name} = {{") + len(f"var {name} = ")
    obj, _ = json.JSONDecoder().raw_decode(html[i:])
    return obj


@pytest.fixture(scope="module")
def report(workdir, snakemake):
    wd = workdir("snakemake_report")
    snakemake(wd, "--cores", "2")
    proc = snakemake(wd, "--report", str(wd / "report.html"))
    # the captions and the description are valid reStructuredText (docutils reports problems as (WARNING/2) etc.)
    assert not re.search(r"\((WARNING|ERROR|SEVERE)/\d\)", proc.stdout + proc.stderr), proc.stderr[-3000:]
    return wd, (wd / "report.html").read_text()


def test_report_has_every_figure_and_page_by_stage(report):
    _, html = report
    categories = _js_object(html, "categories")
    expected = {
        "Optics": {"SID": ["results/telescopes/SID/optics/pupil_field.png"]},
        "All cases": {"Other": ["results/report/index.html"]},
        "DRS": {c: sorted([f"results/cases/{c}/{f}.png" for f in DRS_FIGURES] + [f"results/cases/{c}/drs_report.html"])
                for c in CASES},
    }
    got = {cat: {sub: sorted(paths) for sub, paths in subs.items()} for cat, subs in categories.items()}
    assert got == expected
    assert sum(len(p) for subs in got.values() for p in subs.values()) == 12


def test_report_entries_are_embedded_with_captions_and_labels(report):
    wd, html = report
    results = _js_object(html, "results")
    assert len(results) == 12
    for path, entry in results.items():
        # one file: every entry embedded as a data URI, byte for byte
        mime = "image/png" if path.endswith(".png") else "text/html"
        head, data = entry["data_uri"].split(",", 1)
        assert head.startswith(f"data:{mime}") and head.endswith(";base64"), (path, head)
        assert base64.b64decode(data) == (wd / path).read_bytes(), path
        # a caption from workflow/report/ and labels on every entry
        assert entry["caption"].strip(), path
        assert entry["labels"], path
    assert results["results/telescopes/SID/optics/pupil_field.png"]["labels"] == {
        "telescope": "SID", "figure": "static exit-pupil field"}
    assert "Static exit-pupil field of telescope type SID" in results[
        "results/telescopes/SID/optics/pupil_field.png"]["caption"]
    assert {results[f"results/cases/{c}/drs_mu2_per_scan.png"]["labels"]["batch"] for c in CASES} == set(CASES)
    # the page's own figures are inside it (data URIs), so the embedded all-cases page shows them
    page = base64.b64decode(results["results/report/index.html"]["data_uri"].split(",", 1)[1]).decode()
    assert re.search(r'<img src="data:image/png;base64,', page)
    # the workflow description (workflow/report/workflow.rst)
    assert "Open integrated model of the VLTI" in html
