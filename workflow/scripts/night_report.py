"""Snakemake adapter for rule ``night_report``."""
from imod.drs.night_report import night_report
from imod.io.netcdf import read_dataset
from imod.logs import configure_logging

configure_logging(snakemake.log[0])
o = snakemake.output
d = snakemake.params.night["drs"]
night_report(read_dataset(snakemake.input.table), o.html, tf_png=o.tf, vis2_png=o.vis2, qc_png=o.qc,
             band=(d["band_min_m"], d["band_max_m"], d["band_shape"]),
             title=f"VINCI night {snakemake.params.night['night']}")
