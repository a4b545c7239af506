"""Snakemake adapter for rule ``report``."""
from imod.io.netcdf import read_dataset
from imod.logs import configure_logging
from imod.report.cases import build_report

configure_logging(snakemake.log[0])
cases = snakemake.params.cases
data = {
    case: {
        kind: read_dataset(getattr(snakemake.input, kind)[i])
        for kind in ("vinci", "closed_loop", "drs", "disturbances")
    }
    for i, case in enumerate(cases)
}
links = {case: snakemake.input.drs_reports[i] for i, case in enumerate(cases)}
lom_figures = list(snakemake.input.lom_figures) if "lom_figures" in snakemake.input.keys() else []
build_report(data, snakemake.output.html, snakemake.output.summary, drs_reports=links,
             pupil_figures=list(snakemake.input.pupil_figures), lom_figures=lom_figures, **snakemake.params.report)
