"""Which rule makes which artefact: the output patterns of ``workflow/rules/*.smk``, for error messages.

A reader that finds an artefact corrupt or incomplete names the rule that makes it and the cure
(``snakemake --forcerun <rule>``). The table mirrors the rules' ``output:`` declarations (``{{x}}`` written ``{x}``,
a ``multiext`` prefix followed by ``{ext}``); ``tests/unit/test_artefact_contracts.py`` parses the rule files and
fails when the two drift apart.
"""

from __future__ import annotations

import os
import re
from functools import lru_cache
from pathlib import Path

__all__ = ["CASE_CHAIN_RULES", "PRODUCERS", "cure", "producer"]

#: the per-case stage rules that a campaign runs inside its case chains (workflow/rules/case_chain.smk)
CASE_CHAIN_RULES = ("array_geometry", "disturbances", "closed_loop", "vinci", "vinci_fits", "drs")

#: rule -> output patterns, as declared in workflow/rules/*.smk
PRODUCERS: dict[str, tuple[str, ...]] = {
    "array_geometry": ("results/cases/{case}/geometry.nc",),
    "disturbances": ("results/cases/{case}/disturbances.nc",),
    "closed_loop": ("results/cases/{case}/closed_loop.nc",),
    "vinci": ("results/cases/{case}/vinci.nc",),
    "vinci_fits": ("results/cases/{case}/vinci.fits",),
    "drs": ("results/cases/{case}/drs.nc", "results/cases/{case}/vis2.oifits"),
    "drs_observation": ("results/observations/{obs}/drs.nc", "results/observations/{obs}/vis2.oifits"),
    "drs_report": tuple(f"results/{{drs_kind}}/{{name}}/{n}" for n in (
        "drs_report.html", "drs_mu2_per_scan.png", "drs_mu2_histogram.png", "drs_fourier_vs_wavelet.png",
        "drs_transfer_function.png")),
    "pupil_field": ("results/telescopes/{telescope}/optics/pupil_field.nc",),
    "lom": ("results/telescopes/{telescope}/optics/lom.nc",),
    "pupil_field_figure": ("results/telescopes/{telescope}/optics/pupil_field.png",),
    "lom_figure": ("results/telescopes/{telescope}/optics/lom_sensitivity.png",),
    "report": ("results/report/index.html", "results/report/summary.json"),
    "integrated_report": ("results/cases/{case}/integrated_report.html",),
    "validation": ("results/report/validation.html", "results/report/validation.json"),
    "structure_fem": ("results/telescopes/{telescope}/structure/fem.{ext}",),
    "structure_modal": ("results/telescopes/{telescope}/structure/modal.nc",),
    "structure_plant": ("results/telescopes/{telescope}/structure/plant_full.nc",),
    "structure_reduce": ("results/telescopes/{telescope}/structure/plant_reduced.nc",
                         "results/telescopes/{telescope}/structure/figures"),
    "night": ("results/nights/{night}/vis2.oifits", "results/nights/{night}/night.nc"),
    "night_report": tuple(f"results/nights/{{night}}/{n}" for n in (
        "report.html", "night_transfer_function.png", "night_vis2.png", "night_qc.png")),
    "campaign_aggregate": ("results/campaigns/{campaign}/aggregate.nc",),
    "campaign_report": ("results/campaigns/{campaign}/report.html", "results/campaigns/{campaign}/summary.json",
                        "results/campaigns/{campaign}/runtimes.tsv", "results/campaigns/{campaign}/figures/{fig}.png"),
}


def _regex(pattern: str) -> re.Pattern:
    parts = re.split(r"(\{\w+\})", pattern)
    body = "".join("[^/]+" if p.startswith("{") and p.endswith("}") else re.escape(p) for p in parts)
    return re.compile(rf"(?:^|/){body}(?:/.*)?$")


@lru_cache(maxsize=1)
def _table() -> list[tuple[int, re.Pattern, str]]:
    # most literal characters first, so that results/cases/{case}/drs.nc wins over results/{drs_kind}/{name}/...
    rows = [(len(re.sub(r"\{\w+\}", "", p)), _regex(p), rule) for rule, pats in PRODUCERS.items() for p in pats]
    return sorted(rows, key=lambda r: -r[0])


def producer(path: str | os.PathLike) -> str | None:
    """The rule whose output ``path`` is, or None when it is not a pipeline artefact.

    Parameters
    ----------
    path : str or path-like
        A file path, relative to the working directory or absolute (matched from its ``results/`` part on).

    Returns
    -------
    str or None
        The rule name, from :data:`PRODUCERS`.
    """
    p = Path(path).as_posix()
    for _, rx, rule in _table():
        if rx.search(p):
            return rule
    return None


def cure(path: str | os.PathLike) -> tuple[str | None, str]:
    """The producing rule of ``path`` and the sentence that tells how to remake it.

    Parameters
    ----------
    path : str or path-like
        The artefact (or input file) found wrong.

    Returns
    -------
    tuple of (str or None, str)
        ``(rule, sentence)``: for an artefact, ``"made by rule <rule>; remake it with snakemake --forcerun <rule>
        (...)"``; for any other file, that it is an input of the pipeline to be replaced by a valid one.
    """
    rule = producer(path)
    if rule is None:
        return None, "It is not made by the pipeline (an input file): replace it with a valid one"
    chained = (" (for a campaign case, whose stages run in one job per condition, rule case_chain: delete the "
               "file and run snakemake again, or `--forcerun case_chain`)" if rule in CASE_CHAIN_RULES else "")
    return rule, (f"It is made by rule {rule}: remake it with `snakemake --forcerun {rule}` (plus your usual "
                  f"--configfile/--cores options), or delete it and run snakemake again{chained}")
