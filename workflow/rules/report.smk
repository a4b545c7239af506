rule report:
    input:
        vinci=expand("results/cases/{case}/vinci.nc", case=CASES),
        closed_loop=expand("results/cases/{case}/closed_loop.nc", case=CASES),
        drs=expand("results/cases/{case}/drs.nc", case=CASES),
        disturbances=expand("results/cases/{case}/disturbances.nc", case=CASES),
        drs_reports=expand("results/cases/{case}/drs_report.html", case=CASES),
        pupil_figures=expand(
            "results/telescopes/{telescope}/optics/pupil_field.png",
            telescope=sorted({a["telescope"] for c in CASES.values() for a in c["array"]["arms"]}),
        ),
    output:
        html="results/report/index.html",
        summary="results/report/summary.json",
    params:
        report=report_params(),
        cases=list(CASES),
        code=source_digest(["report"]),
    log:
        "results/logs/report/report.log",
    benchmark:
        "results/benchmarks/report/report.tsv"
    # matplotlib figures of every case's series: a few s, memory grows with the number of cases
    threads: 1
    resources:
        mem_mb=2000,
        runtime=15,
    script:
        "../scripts/report.py"


rule integrated_report:
    input:
        closed_loop="results/cases/{case}/closed_loop.nc",
        vinci="results/cases/{case}/vinci.nc",
    output:
        html="results/cases/{case}/integrated_report.html",
    params:
        code=source_digest(["integrated", "report"]),
    log:
        "results/logs/integrated_report/{case}.log",
    benchmark:
        "results/benchmarks/integrated_report/{case}.tsv"
    # block diagram + PSD figures of a few arms: a few s, < 500 MB
    threads: 1
    resources:
        mem_mb=1000,
        runtime=10,
    script:
        "../scripts/integrated_report.py"
