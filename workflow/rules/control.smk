include: "control_functions.smk"


rule closed_loop:
    input:
        unpack(get_closed_loop_inputs),
    output:
        closed_loop="results/cases/{case}/closed_loop.nc",
    params:
        control=get_control_params,
        code=script_code("closed_loop.py"),
    log:
        "results/logs/closed_loop/{case}.log",
    benchmark:
        "results/benchmarks/closed_loop/{case}.tsv"
    # piston model: sample-by-sample loop over ~17 000 steps, < 1 s, ~230 MB measured, serial by nature (1 thread);
    # integrated model (UT pair, 40 s at 4 kHz, vibration lines, per-sample FSU coupling): ~1 GB max RSS measured
    # (results/benchmarks/closed_loop/ut_pair.tsv), 2 threads: the coupling integral and the vibration lines are
    # split over worker threads (imod.pipeline.integrated.integrated_stage(threads=...), bitwise the same result)
    threads: get_closed_loop_threads
    resources:
        mem_mb=case_mem_mb("closed_loop", 2000),
        runtime=15,
    conda:
        "../envs/imod.yaml"
    script:
        "../scripts/closed_loop.py"
