# VINCI data reduction (imod.drs.fourier): the pipeline's own raw files and users' files in the same layout.
#   results/cases/<case>/vinci.fits        -> results/cases/<case>/{drs.nc, vis2.oifits}
#   data/observations/<name>.fits          -> results/observations/<name>/{drs.nc, vis2.oifits}  (wildcard)
#   results/{cases,observations}/<x>/drs.nc -> .../drs_report.html + PNGs (visibility report, own rule)
# A night of files (data/nights/<night>/observations.csv): workflow/rules/night.smk.
# A calibrator (drs.calibrator: {case: ...} or {file: ...}) adds its reduced batch or raw file as an input.
include: "drs_functions.smk"


wildcard_constraints:
    obs="[A-Za-z0-9_.+-]+",
    drs_kind="cases|observations",


rule drs:
    input:
        fits="results/cases/{case}/vinci.fits",
        calibrator=get_drs_calibrator,
        stations=get_drs_station_table,
    output:
        drs="results/cases/{case}/drs.nc",
        oifits="results/cases/{case}/vis2.oifits",
    params:
        drs=get_drs_params,
        code=script_code("drs.py"),
    log:
        "results/logs/drs/{case}.log",
    benchmark:
        "results/benchmarks/drs/{case}.tsv"
    # one batch: < 1 s and ~100 MB for 5 scans; 500 scans of 512 frames take ~5 s and ~1.5 GB (CWT maps)
    threads: 1
    resources:
        mem_mb=case_mem_mb("drs", 2000),
        runtime=15,
    conda:
        "../envs/imod.yaml"
    script:
        "../scripts/drs.py"


rule drs_observation:
    input:
        fits="data/observations/{obs}.fits",
        calibrator=get_observation_calibrator,
        stations=get_observation_station_table,
    output:
        drs="results/observations/{obs}/drs.nc",
        oifits="results/observations/{obs}/vis2.oifits",
    params:
        drs=get_observation_drs_params,
        code=script_code("drs.py"),
    log:
        "results/logs/drs_observation/{obs}.log",
    benchmark:
        "results/benchmarks/drs_observation/{obs}.tsv"
    # a user's batch: 500 scans of 512 frames take ~5 s and ~1.5 GB
    threads: 1
    resources:
        mem_mb=2000,
        runtime=15,
    conda:
        "../envs/imod.yaml"
    script:
        "../scripts/drs.py"


rule drs_report:
    input:
        drs="results/{drs_kind}/{name}/drs.nc",
    output:
        html=report("results/{drs_kind}/{name}/drs_report.html", caption="../report/drs_report.rst",
                    category="DRS", subcategory="{name}", labels={"batch": "{name}", "figure": "report page"}),
        mu2=report("results/{drs_kind}/{name}/drs_mu2_per_scan.png", caption="../report/drs_mu2_per_scan.rst",
                   category="DRS", subcategory="{name}", labels={"batch": "{name}", "figure": "mu2 per scan"}),
        hist=report("results/{drs_kind}/{name}/drs_mu2_histogram.png", caption="../report/drs_mu2_histogram.rst",
                    category="DRS", subcategory="{name}", labels={"batch": "{name}", "figure": "mu2 histogram"}),
        wav=report("results/{drs_kind}/{name}/drs_fourier_vs_wavelet.png",
                   caption="../report/drs_fourier_vs_wavelet.rst", category="DRS", subcategory="{name}",
                   labels={"batch": "{name}", "figure": "Fourier vs wavelet"}),
        tf=report("results/{drs_kind}/{name}/drs_transfer_function.png",
                  caption="../report/drs_transfer_function.rst", category="DRS", subcategory="{name}",
                  labels={"batch": "{name}", "figure": "transfer function"}),
    params:
        report=get_drs_report_params,
        code=script_code("drs_report.py"),
    log:
        "results/logs/drs_report/{drs_kind}_{name}.log",
    benchmark:
        "results/benchmarks/drs_report/{drs_kind}_{name}.tsv"
    # four matplotlib figures: ~2 s
    threads: 1
    resources:
        mem_mb=1000,
        runtime=10,
    # four figures of one batch: seconds, beside Snakemake
    localrule: True
    conda:
        "../envs/imod.yaml"
    script:
        "../scripts/drs_report.py"


rule drs_reports:
    # not a default target: `snakemake drs_reports` builds the visibility report of every case
    input:
        expand("results/cases/{case}/drs_report.html", case=PAIR_CASES),
