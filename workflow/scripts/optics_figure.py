"""Snakemake adapter for the optics figure rules: ``pupil_field_figure`` (input ``field``: the static exit-pupil
field, paper Fig. 1) and a rule with input ``lom`` (the heat map of the LOM sensitivity matrix); output ``png``."""
from imod.io.atomic import atomic_path
from imod.io.netcdf import read_dataset
from imod.logs import configure_logging
from imod.optics.figures import lom_figure, pupil_field_figure

configure_logging(snakemake.log[0])
with atomic_path(snakemake.output.png) as tmp:
    if "lom" in snakemake.input.keys():
        lom_figure(read_dataset(snakemake.input.lom), str(tmp))
    else:
        pupil_field_figure(read_dataset(snakemake.input.field), str(tmp))
