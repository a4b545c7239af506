include: "disturbances_functions.smk"


rule disturbances:
    input:
        geometry="results/cases/{case}/geometry.nc",
    output:
        disturbances="results/cases/{case}/disturbances.nc",
    params:
        disturbances=get_disturbance_params,
        code=script_code("disturbances.py"),
    log:
        "results/logs/disturbances/{case}.log",
    benchmark:
        "results/benchmarks/disturbances/{case}.tsv"
    # FFT synthesis of a 2^16-2^18-sample series per arm: 2-3 s and ~250 MB measured (paper and test configs);
    # single-threaded numpy (OPENBLAS_NUM_THREADS=1), 4x memory margin for longer series
    threads: 1
    resources:
        mem_mb=case_mem_mb("disturbances", 1000),
        runtime=15,
    conda:
        "../envs/imod.yaml"
    script:
        "../scripts/disturbances.py"
