# VLTI integrated model: FEM/SMI structure, optics, disturbances, closed loops, VINCI, FITS and DRS.
# Run from the repository root:  snakemake   (profiles/default: all local cores; config/config.yaml is the paper's case)
from snakemake.utils import min_version

min_version("9.0")


configfile: "config/config.yaml"


# Snakemake's report (snakemake --report report.html after a run): every figure and page of the rules, by stage
report: "workflow/report/workflow.rst"


# Software: every rule names workflow/envs/imod.yaml (--sdm conda) and this image (--sdm apptainer), a local file
# built from ./Dockerfile (no registry is reachable from the project's machines; README "Software environments").
# Both hold environment.txt's pins; the tested installation is pip install -r environment.txt, without --sdm.
container: "vlti-imod.sif"


include: "workflow/rules/common.smk"
include: "workflow/rules/array.smk"
include: "workflow/rules/optics.smk"
include: "workflow/rules/disturbances.smk"
include: "workflow/rules/control.smk"
include: "workflow/rules/vinci.smk"
include: "workflow/rules/drs.smk"
include: "workflow/rules/night.smk"
include: "workflow/rules/report.smk"
include: "workflow/rules/structure.smk"
include: "workflow/rules/campaign.smk"


rule all:
    default_target: True
    input:
        # cases with >= 2 arms: VINCI FITS and reduced visibilities (a single arm has no baseline)
        expand("results/cases/{case}/vis2.oifits", case=PAIR_CASES),
        expand("results/cases/{case}/vinci.fits", case=PAIR_CASES),
        # with a campaign (--configfile config/campaigns/<name>.yaml): its report instead of the default one;
        # the all-cases report only when there is a case with >= 2 arms
        CAMPAIGN_TARGETS if CAMPAIGN else (["results/report/index.html"] if PAIR_CASES else []),
        # integrated-model cases (issue 6): their report page (block diagram, PSDs, coupling); single-arm cases:
        # closed_loop.nc and this page only
        [f"results/cases/{c}/closed_loop.nc" for c in CASES if single_arm(CASES[c])],
        [f"results/cases/{c}/integrated_report.html" for c in CASES if is_integrated(CASES[c])],
        # issue 13: model vs published VLTI measurements, when there is an integrated case (UT vibration, tip/tilt)
        ["results/report/validation.html"] if not CAMPAIGN and any(is_integrated(c) for c in CASES.values()) else [],
