"""Snakemake adapter for rule ``structure_modal``: import the FE export and solve for the modes."""
from imod.io.netcdf import write_dataset
from imod.logs import configure_logging
from imod.pipeline.structure import modal_stage

configure_logging(snakemake.log[0])
p = snakemake.params.structure
# with structure.fem the inputs are the user's FE files and the stage reads them from the config (prefix unused)
prefix = None if p.get("fem") else snakemake.input.fem[0][: -len(".K.mtx")]
ds = modal_stage(prefix, structure=p, telescope=snakemake.wildcards.telescope)
write_dataset(ds, snakemake.output.modal, title=f"{snakemake.wildcards.telescope} modal data", config_slice=p)
