"""Snakemake adapter for rule ``integrated_report``."""
from imod.integrated.report import build_integrated_report
from imod.io.netcdf import read_dataset
from imod.logs import configure_logging

configure_logging(snakemake.log[0])
build_integrated_report(read_dataset(snakemake.input.closed_loop), read_dataset(snakemake.input.vinci),
                        snakemake.output.html, case=snakemake.wildcards.case)
