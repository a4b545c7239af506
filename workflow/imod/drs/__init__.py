"""VINCI data reduction: raw batches to squared coherence factors μ², calibrated V² and OIFITS v2.

FLUOR/VINCI method (Coudé du Foresto, Ridgway & Mariotti 1997; Kervella et al. 2004; docs/methods.md
§1.2). One concept per module:

fourier      :func:`reduce_batch` (steps 0-7: background, κ, normalisation, power spectrum and bias,
             white-light fringe, selection, batch average) with its parameters :class:`Reduction` (config
             section ``drs``) and :class:`ReductionMethod` (method constants); band shapes and coherence function.
wavelet      complex Morlet CWT: wavelet μ², ridge-phase piston-jump test.
calibration  transfer-function calibration (:class:`Calibrator`, config section ``drs.calibrator``).
oifits       OIFITS 2 writer (one typed object per table) and minimal reader.
report       visibility report of a reduced batch and of a night.
night        a night's observing sheet, transfer function interpolated between calibrators, UD fit.
simulate_night  a simulated night with a known answer (raw files, sheet, truth).

Library code imports from the modules (``from imod.drs.fourier import reduce_batch``), not from this package.
"""

from imod.exports import lazy_exports

_EXPORTS = {
    "BAND_SHAPES": "imod.drs.fourier",
    "BIAS_METHODS": "imod.drs.fourier",
    "Calibrator": "imod.drs.calibration",
    "CoherenceFunction": "imod.drs.fourier",
    "ESTIMATORS": "imod.drs.fourier",
    "KAPPA_NAMES": "imod.drs.fourier",
    "KAPPA_SOURCES": "imod.drs.fourier",
    "MAS_TO_RAD": "imod.drs.calibration",
    "OiArray": "imod.drs.oifits",
    "OiHeader": "imod.drs.oifits",
    "OiTarget": "imod.drs.oifits",
    "OiVis2": "imod.drs.oifits",
    "OiWavelength": "imod.drs.oifits",
    "OifitsFormatError": "imod.drs.oifits",
    "Reduction": "imod.drs.fourier",
    "ReductionMethod": "imod.drs.fourier",
    "VLTI_ARRAY_CENTRE_M": "imod.drs.oifits",
    "WAVELET": "imod.drs.wavelet",
    "band_spectrum": "imod.drs.fourier",
    "calibrate": "imod.drs.calibration",
    "cwt": "imod.drs.wavelet",
    "drs_report": "imod.drs.report",
    "equivalent_width_factor": "imod.drs.fourier",
    "filter_energy": "imod.drs.wavelet",
    "read_oifits_vis2": "imod.drs.oifits",
    "reduce_batch": "imod.drs.fourier",
    "summary": "imod.drs.report",
    "uniform_disk_vis2_broadband": "imod.drs.calibration",
    "wavelet_analysis": "imod.drs.wavelet",
    "write_oifits_vis2": "imod.drs.oifits",
    "write_oifits_vis2_multi": "imod.drs.oifits",
    "read_observations": "imod.drs.night",
    "fit_uniform_disk": "imod.drs.night",
    "interpolate_transfer_function": "imod.drs.night",
}
__all__ = sorted(_EXPORTS)
__getattr__, __dir__ = lazy_exports(__name__, _EXPORTS)
