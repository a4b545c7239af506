# Structure chain (imod.structure, the paper's SMI), per telescope type with a `structure` section:
#   structure_fem -> fem.{K,M}.mtx + node/DOF tables (the FE export) -> structure_modal -> modal.nc
#   -> structure_plant -> plant_full.nc -> structure_reduce -> plant_reduced.nc + figures/
# With telescopes.<T>.structure.fem (an external FE file: UFF, ANSYS .rst, Matrix Market, netCDF) structure_modal
# reads that file instead and structure_fem is not in the DAG (imod.structure.external: the input contracts).
# Build the UT chain:  snakemake --cores 2 results/telescopes/UT/structure/plant_reduced.nc

include: "structure_functions.smk"


rule structure_fem:
    output:
        fem=multiext("results/telescopes/{telescope}/structure/fem.", *FEM_FILES),
    params:
        structure=get_structure_fem_params,
        code=script_code("structure_fem.py"),
    log:
        "results/logs/structure_fem/{telescope}.log",
    benchmark:
        "results/benchmarks/structure_fem/{telescope}.tsv"
    conda:
        "../envs/imod.yaml"
    script:
        "../scripts/structure_fem.py"


rule structure_modal:
    input:
        fem=get_structure_modal_input,  # the parametric export, or the files of structure.fem
    output:
        modal="results/telescopes/{telescope}/structure/modal.nc",
    params:
        structure=get_structure_modal_params,
        code=script_code("structure_modal.py"),
    threads: 1  # shift-invert Lanczos on one sparse LU; BLAS threads gain nothing here
    resources:
        mem_mb=2000,  # sparse LU of ~10^4 DOF and 300 dense mode shapes
    log:
        "results/logs/structure_modal/{telescope}.log",
    benchmark:
        "results/benchmarks/structure_modal/{telescope}.tsv"
    conda:
        "../envs/imod.yaml"
    script:
        "../scripts/structure_modal.py"


rule structure_plant:
    input:
        modal="results/telescopes/{telescope}/structure/modal.nc",
        tables=get_structure_tables,
    output:
        plant="results/telescopes/{telescope}/structure/plant_full.nc",
    params:
        structure=get_structure_plant_params,
        code=script_code("structure_plant.py"),
    log:
        "results/logs/structure_plant/{telescope}.log",
    benchmark:
        "results/benchmarks/structure_plant/{telescope}.tsv"
    conda:
        "../envs/imod.yaml"
    script:
        "../scripts/structure_plant.py"


rule structure_reduce:
    input:
        plant="results/telescopes/{telescope}/structure/plant_full.nc",
        modal="results/telescopes/{telescope}/structure/modal.nc",
    output:
        plant="results/telescopes/{telescope}/structure/plant_reduced.nc",
        # the figures of the reduction (Hankel singular values, effective mass, Bode, PSDs, mode shapes), one
        # report entry each
        figures=report(directory("results/telescopes/{telescope}/structure/figures"), patterns=["{figure}.png"],
                       caption="../report/structure_figures.rst", category="Structure", subcategory="{telescope}",
                       labels={"telescope": "{telescope}", "figure": "{figure}"}),
    params:
        reduce=get_structure_reduce_params,
        code=script_code("structure_reduce.py"),
    resources:
        mem_mb=2000,  # frequency responses of the full plant on ~4000 frequencies
    log:
        "results/logs/structure_reduce/{telescope}.log",
    benchmark:
        "results/benchmarks/structure_reduce/{telescope}.tsv"
    conda:
        "../envs/imod.yaml"
    script:
        "../scripts/structure_reduce.py"
