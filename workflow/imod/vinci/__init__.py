"""VINCI, the fibre beam combiner: fibre coupling, polychromatic fringe synthesis of scans, raw FITS files.

* :mod:`imod.vinci.instrument` -- :class:`Instrument` (config section ``vinci``) and the per-arm
  :class:`Aperture` feeding a fibre.
* :mod:`imod.vinci.fiber` -- single-mode fibre modal filtering: complex coupling of static, tilted, aberrated and
  shifted exit-pupil fields.
* :mod:`imod.vinci.synthesis` -- sawtooth OPD scans and partially coherent polychromatic fringes
  (:func:`synthesize_scans`, the ``vinci.nc`` artefact).
* :mod:`imod.vinci.fits` -- the raw fringe-scan FITS layout: writer, tolerant reader (separate sky files), input
  contracts.

Library code imports from the concrete modules (``from imod.vinci.synthesis import synthesize_scans``); this
package re-exports their public names for interactive use.
"""

from imod.exports import lazy_exports

_EXPORTS = {
    "Aperture": "imod.vinci.instrument",
    "ArrayGeometry": "imod.vinci.fits",
    "BeamPaths": "imod.vinci.synthesis",
    "FRAME_TYPES": "imod.vinci.fits",
    "Instrument": "imod.vinci.instrument",
    "MAS_TO_RAD": "imod.vinci.synthesis",
    "MAX_RAW_BYTES": "imod.vinci.fits",
    "PROPOSAL_KEYWORDS": "imod.vinci.fits",
    "REGION_NAMES": "imod.vinci.fits",
    "SHAKLAN_RODDIER_BETA_OPT": "imod.vinci.fiber",
    "VinciFileNotFoundError": "imod.vinci.fits",
    "VinciFormatError": "imod.vinci.fits",
    "VinciFrames": "imod.vinci.fits",
    "VinciRaw": "imod.vinci.fits",
    "build_primary_header": "imod.vinci.fits",
    "coherent_term": "imod.vinci.synthesis",
    "complete_scan_index": "imod.vinci.fits",
    "coupling_amplitude": "imod.vinci.fiber",
    "coupling_amplitude_nodes": "imod.vinci.fiber",
    "coupling_amplitude_series": "imod.vinci.fiber",
    "coupling_map": "imod.vinci.fiber",
    "gaussian_mode": "imod.vinci.fiber",
    "interpolate_map": "imod.vinci.fiber",
    "mode_radius_in_pupil": "imod.vinci.fiber",
    "optimal_mode_field_radius": "imod.vinci.fiber",
    "polar_pupil_nodes": "imod.vinci.fiber",
    "read_vinci_raw": "imod.vinci.fits",
    "scan_modulation": "imod.vinci.synthesis",
    "shaklan_roddier_efficiency": "imod.vinci.fiber",
    "spectral_channels": "imod.vinci.instrument",
    "synthesize_scans": "imod.vinci.synthesis",
    "uniform_disk_visibility": "imod.vinci.synthesis",
    "vinci_dataset": "imod.vinci.synthesis",
    "white_light_fringe_positions": "imod.vinci.synthesis",
    "write_vinci_raw": "imod.vinci.fits",
    "zernike_pupil_basis": "imod.vinci.fiber",
}
__all__ = sorted(_EXPORTS)
__getattr__, __dir__ = lazy_exports(__name__, _EXPORTS)
