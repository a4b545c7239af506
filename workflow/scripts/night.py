"""Snakemake adapter for rule ``night``."""
from imod.io.netcdf import write_dataset
from imod.logs import configure_logging
from imod.pipeline.night import night_stage

configure_logging(snakemake.log[0])
p = snakemake.params.night
ds = night_stage(snakemake.input.sheet, snakemake.output.oifits, night=p["night"],
                 station_table=snakemake.input.stations, **p["drs"])
write_dataset(ds, snakemake.output.table, title=f"VINCI night {p['night']}: per-file reduction and calibration",
              config_slice=p)
