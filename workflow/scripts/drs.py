"""Snakemake adapter for rules ``drs`` and ``drs_observation``."""
from imod.io.netcdf import write_dataset
from imod.logs import configure_logging
from imod.pipeline.drs import drs_stage

configure_logging(snakemake.log[0])
p = snakemake.params.drs
cal = [str(c) for c in snakemake.input.calibrator] if not isinstance(snakemake.input.calibrator, str) else [
    snakemake.input.calibrator]
ds = drs_stage(snakemake.input.fits, snakemake.output.oifits, **p, calibrator_input=cal[0] if cal else None,
               station_table=snakemake.input.stations)
write_dataset(ds, snakemake.output.drs, title="VINCI DRS: per-scan squared coherence factors", config_slice=p)
