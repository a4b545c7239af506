"""Snakemake adapter for rule ``closed_loop`` (piston fringe-tracking model or the integrated model)."""
from imod.io.netcdf import read_dataset, write_dataset
from imod.logs import configure_logging
from imod.pipeline.closed_loop import closed_loop_stage

configure_logging(snakemake.log[0])
p = snakemake.params.control
dist = read_dataset(snakemake.input.disturbances)
if "integrated" in p:
    # imported here: ~1 s of imports (structure, optics, integrated model) that a piston-model case does not need
    from imod.pipeline.integrated import integrated_stage

    ds = integrated_stage(dist, lom_paths=list(snakemake.input.loms), plant_paths=list(snakemake.input.plants),
                          threads=snakemake.threads, **p)
    title = "integrated model closed loop (structure, optics, tip/tilt, lateral pupil, fringe tracking)"
else:
    ds = closed_loop_stage(dist, **p)
    title = "fringe-tracking closed loop"
write_dataset(ds, snakemake.output.closed_loop, title=title, config_slice=p)
