"""Report pages a person reads: the all-cases report (paper Figure 8) and the integrated-model case page.

Modules
-------
html        shared pieces: figures as PNG bytes or PNG / SVG data URIs, page width, atomic page writes.
cases       the all-cases report (``results/report/index.html``, ``summary.json``): Figure-8 scans, OPD, spectra.
integrated  an integrated-model case page: block diagram, PSDs with/without each loop, rejection, coupling, budget.
validation  model vs published VLTI measurements (``results/report/validation.html``, ``validation.json``).

The DRS visibility report is :mod:`imod.drs.report`, the campaign report :mod:`imod.campaign.report`.
"""

from imod.exports import lazy_exports

_EXPORTS = {
    "build_integrated_report": "imod.report.integrated",
    "build_report": "imod.report.cases",
    "build_validation": "imod.report.validation",
    "data_uri": "imod.report.html",
    "model_from_dict": "imod.report.integrated",
    "page_png_data_uri": "imod.report.html",
    "png_bytes": "imod.report.html",
    "png_data_uri": "imod.report.html",
    "read_published": "imod.report.validation",
    "tau0_s": "imod.report.validation",
    "validation_rows": "imod.report.validation",
    "verdict": "imod.report.validation",
    "summarize": "imod.report.cases",
    "svg_data_uri": "imod.report.html",
    "write_atomic": "imod.report.html",
}
__all__ = sorted(_EXPORTS)
__getattr__, __dir__ = lazy_exports(__name__, _EXPORTS)
