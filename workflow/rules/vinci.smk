include: "vinci_functions.smk"


rule vinci:
    input:
        closed_loop="results/cases/{case}/closed_loop.nc",
        disturbances="results/cases/{case}/disturbances.nc",
        geometry="results/cases/{case}/geometry.nc",
        fields=get_pupil_fields,
    output:
        vinci="results/cases/{case}/vinci.nc",
    params:
        vinci=get_vinci_params,
        code=script_code("vinci.py"),
    log:
        "results/logs/vinci/{case}.log",
    benchmark:
        "results/benchmarks/vinci/{case}.tsv"
    # polychromatic frames of a batch (96 channels x 2560 frames): ~2 s, ~160 MB measured
    threads: 1
    resources:
        mem_mb=case_mem_mb("vinci", 1000),
        runtime=15,
    conda:
        "../envs/imod.yaml"
    script:
        "../scripts/vinci.py"


rule vinci_fits:
    input:
        vinci="results/cases/{case}/vinci.nc",
        geometry="results/cases/{case}/geometry.nc",
        closed_loop="results/cases/{case}/closed_loop.nc",
    output:
        fits="results/cases/{case}/vinci.fits",
    params:
        fits=get_fits_params,
        code=script_code("vinci_fits.py"),
    log:
        "results/logs/vinci_fits/{case}.log",
    benchmark:
        "results/benchmarks/vinci_fits/{case}.tsv"
    # FITS tables of a few thousand rows: ~1 s, ~150 MB
    threads: 1
    resources:
        mem_mb=case_mem_mb("vinci_fits", 1000),
        runtime=10,
    conda:
        "../envs/imod.yaml"
    script:
        "../scripts/vinci_fits.py"
