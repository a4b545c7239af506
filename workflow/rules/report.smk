# the all-cases report covers the cases with >= 2 arms (PAIR_CASES): a single-arm case has no VINCI/DRS results
include: "report_functions.smk"


rule report:
    input:
        vinci=expand("results/cases/{case}/vinci.nc", case=PAIR_CASES),
        closed_loop=expand("results/cases/{case}/closed_loop.nc", case=PAIR_CASES),
        drs=expand("results/cases/{case}/drs.nc", case=PAIR_CASES),
        disturbances=expand("results/cases/{case}/disturbances.nc", case=PAIR_CASES),
        drs_reports=expand("results/cases/{case}/drs_report.html", case=PAIR_CASES),
        pupil_figures=expand(
            "results/telescopes/{telescope}/optics/pupil_field.png",
            telescope=sorted({a["telescope"] for c in PAIR_CASES.values() for a in c["array"]["arms"]}),
        ),
        lom_figures=get_report_lom_figures,
        pair_cases=get_report_pair_cases,
    output:
        html=report("results/report/index.html", caption="../report/report_index.rst", category="All cases",
                    labels={"page": "all-cases report (paper Fig. 8)"}),
        summary="results/report/summary.json",
    params:
        report=get_report_params(),
        cases=list(PAIR_CASES),
        code=script_code("report.py"),
    log:
        "results/logs/report/report.log",
    benchmark:
        "results/benchmarks/report/report.tsv"
    # matplotlib figures of every case's series: a few s, memory grows with the number of cases
    threads: 1
    resources:
        mem_mb=2000,
        runtime=15,
    # reads the cases' artefacts and draws figures: seconds, beside Snakemake
    localrule: True
    conda:
        "../envs/imod.yaml"
    script:
        "../scripts/report.py"


rule integrated_report:
    input:
        # closed_loop.nc, and vinci.nc for a case with >= 2 arms (a single arm has no VINCI)
        unpack(get_integrated_report_inputs),
    output:
        html=report("results/cases/{case}/integrated_report.html", caption="../report/integrated_report.rst",
                    category="Integrated model", subcategory="{case}",
                    labels={"case": "{case}", "page": "integrated-model report"}),
    params:
        code=script_code("integrated_report.py"),
    log:
        "results/logs/integrated_report/{case}.log",
    benchmark:
        "results/benchmarks/integrated_report/{case}.tsv"
    # block diagram + PSD figures of a few arms: a few s, < 500 MB
    threads: 1
    resources:
        mem_mb=1000,
        runtime=10,
    # a few figures of one case: seconds, beside Snakemake
    localrule: True
    conda:
        "../envs/imod.yaml"
    script:
        "../scripts/integrated_report.py"


# issue 13: model vs published VLTI measurements (data/validation/vlti_published.csv); every case's closed loop and
# disturbances, VINCI/DRS results of the cases with >= 2 arms
rule validation:
    input:
        published=VALIDATION_TABLE,
        closed_loop=expand("results/cases/{case}/closed_loop.nc", case=CASES),
        disturbances=expand("results/cases/{case}/disturbances.nc", case=CASES),
        vinci=expand("results/cases/{case}/vinci.nc", case=PAIR_CASES),
        drs=expand("results/cases/{case}/drs.nc", case=PAIR_CASES),
    output:
        html=report("results/report/validation.html", caption="../report/validation.rst", category="Validation",
                    labels={"page": "model vs published VLTI measurements"}),
        json="results/report/validation.json",
    params:
        cases=get_validation_cases(),
        pair_cases=list(PAIR_CASES),
        code=script_code("validation.py"),
    log:
        "results/logs/report/validation.log",
    benchmark:
        "results/benchmarks/report/validation.tsv"
    # reads every case's closed_loop.nc / disturbances.nc (~30 MB each for a UT case), one figure: ~2 s, < 1 GB
    threads: 1
    resources:
        mem_mb=1500,
        runtime=10,
    # one page and one figure: seconds, beside Snakemake
    localrule: True
    conda:
        "../envs/imod.yaml"
    script:
        "../scripts/validation.py"
