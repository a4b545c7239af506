include: "array_functions.smk"


rule array_geometry:
    input:
        stations=config["array"]["station_table"],
    output:
        geometry="results/cases/{case}/geometry.nc",
    params:
        geometry=get_geometry_params,
        code=script_code("array_geometry.py"),
    log:
        "results/logs/array_geometry/{case}.log",
    benchmark:
        "results/benchmarks/array_geometry/{case}.tsv"
    # astropy frame transforms over the batch: ~1 s, ~200 MB measured (results/benchmarks/)
    threads: 1
    resources:
        mem_mb=1000,
        runtime=10,
    conda:
        "../envs/imod.yaml"
    script:
        "../scripts/array_geometry.py"
