# A night of VINCI files (imod.drs.night, imod.pipeline.night):
#   data/nights/<night>/observations.csv + the raw files it names
#       -> results/nights/<night>/{vis2.oifits, night.nc}  (every target, transfer function interpolated in time)
#       -> results/nights/<night>/report.html + PNGs
include: "night_functions.smk"


wildcard_constraints:
    night="[A-Za-z0-9_.+-]+",


rule night:
    input:
        sheet="data/nights/{night}/observations.csv",
        raw=get_night_inputs,
        stations=get_night_station_table,
    output:
        oifits="results/nights/{night}/vis2.oifits",
        table="results/nights/{night}/night.nc",
    params:
        night=get_night_params,
        code=script_code("night.py"),
    log:
        "results/logs/night/{night}.log",
    benchmark:
        "results/benchmarks/night/{night}.tsv"
    # ~0.5 s and ~150 MB per file of 12 scans x 512 frames; a night of 13 such files: ~7 s
    threads: 1
    resources:
        mem_mb=2000,
        runtime=30,
    conda:
        "../envs/imod.yaml"
    script:
        "../scripts/night.py"


rule night_report:
    input:
        table="results/nights/{night}/night.nc",
    output:
        html=report("results/nights/{night}/report.html", caption="../report/night_report.rst", category="Night",
                    subcategory="{night}", labels={"night": "{night}", "figure": "report page"}),
        tf=report("results/nights/{night}/night_transfer_function.png",
                  caption="../report/night_transfer_function.rst", category="Night", subcategory="{night}",
                  labels={"night": "{night}", "figure": "transfer function"}),
        vis2=report("results/nights/{night}/night_vis2.png", caption="../report/night_vis2.rst",
                    category="Night", subcategory="{night}", labels={"night": "{night}", "figure": "vis2"}),
        qc=report("results/nights/{night}/night_qc.png", caption="../report/night_qc.rst", category="Night",
                  subcategory="{night}", labels={"night": "{night}", "figure": "quality control"}),
    params:
        night=get_night_params,
        code=script_code("night_report.py"),
    log:
        "results/logs/night_report/{night}.log",
    benchmark:
        "results/benchmarks/night_report/{night}.tsv"
    # three figures, a CWT per file: ~5 s
    threads: 1
    resources:
        mem_mb=1000,
        runtime=10,
    # three figures of one night: seconds, beside Snakemake
    localrule: True
    conda:
        "../envs/imod.yaml"
    script:
        "../scripts/night_report.py"
