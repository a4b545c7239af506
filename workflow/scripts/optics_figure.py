"""Snakemake adapter for rule ``pupil_field_figure``."""
from imod.io.atomic import atomic_path
from imod.io.netcdf import read_dataset
from imod.logs import configure_logging
from imod.optics.figures import pupil_field_figure

configure_logging(snakemake.log[0])
with atomic_path(snakemake.output.png) as tmp:
    pupil_field_figure(read_dataset(snakemake.input.field), str(tmp))
