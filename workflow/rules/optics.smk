# Optics (BeamWarrior's role): ray-traced static exit-pupil field and linear optical model per telescope type.
include: "optics_functions.smk"


rule pupil_field:
    input:
        get_optics_files,
    output:
        field="results/telescopes/{telescope}/optics/pupil_field.nc",
    params:
        telescope=get_telescope_params,
        code=script_code("pupil_field.py"),
    log:
        "results/logs/pupil_field/{telescope}.log",
    benchmark:
        "results/benchmarks/pupil_field/{telescope}.tsv"
    threads: 1  # one ray trace of n_points^2 rays, numpy single-threaded
    resources:
        mem_mb=1000,  # a few (n, 3, 3) complex arrays for 128^2 rays
    conda:
        "../envs/imod.yaml"
    script:
        "../scripts/pupil_field.py"


rule lom:
    input:
        get_optics_files,
    output:
        lom="results/telescopes/{telescope}/optics/lom.nc",
    params:
        telescope=get_telescope_params,
        code=script_code("optics_lom.py"),
    log:
        "results/logs/lom/{telescope}.log",
    benchmark:
        "results/benchmarks/lom/{telescope}.tsv"
    threads: 1  # sequential finite differences (about 10 traces of 1e4 rays per perturbation)
    resources:
        mem_mb=1000,  # per-surface ray arrays of 1e4 rays
    conda:
        "../envs/imod.yaml"
    script:
        "../scripts/optics_lom.py"


rule pupil_field_figure:
    input:
        field="results/telescopes/{telescope}/optics/pupil_field.nc",
    output:
        png=report("results/telescopes/{telescope}/optics/pupil_field.png", caption="../report/pupil_field.rst",
                   category="Optics", subcategory="{telescope}",
                   labels={"telescope": "{telescope}", "figure": "static exit-pupil field"}),
    params:
        code=script_code("optics_figure.py"),
    log:
        "results/logs/pupil_field_figure/{telescope}.log",
    benchmark:
        "results/benchmarks/pupil_field_figure/{telescope}.tsv"
    # one small figure: runs beside Snakemake, never a cluster job
    localrule: True
    conda:
        "../envs/imod.yaml"
    script:
        "../scripts/optics_figure.py"


rule lom_figure:
    input:
        lom="results/telescopes/{telescope}/optics/lom.nc",
    output:
        png=report("results/telescopes/{telescope}/optics/lom_sensitivity.png", caption="../report/lom_figure.rst",
                   category="Optics", subcategory="{telescope}",
                   labels={"telescope": "{telescope}", "figure": "LOM sensitivities"}),
    params:
        code=script_code("optics_figure.py"),
    log:
        "results/logs/lom_figure/{telescope}.log",
    benchmark:
        "results/benchmarks/lom_figure/{telescope}.tsv"
    # one heat map (~1 s): runs beside Snakemake, never a cluster job
    localrule: True
    conda:
        "../envs/imod.yaml"
    script:
        "../scripts/optics_figure.py"
