"""Artefact input/output shared by every stage: netCDF with metadata and provenance, atomic writes, manifests.

Modules
-------
atomic    ``atomic_path``: write beside the destination, rename when complete (no partial artefact ever); removes
          the temporary files of killed writers (``remove_stale_temporaries``).
netcdf    the one netCDF writer/reader (units and long_name checked, provenance attached, read-back contracts:
          ``require_variables``) and ``var``.
errors    ``ArtefactError`` (an artefact read back is corrupt, truncated or incomplete: file, problem, producing
          rule, cure) and ``ArtefactWriteError`` (disk full, quota, permission, read-only: destination and cause).
producers which rule makes which artefact (the rules' output patterns), for the cure in error messages.
manifest  content digests of a results tree less provenance (artefacts identical before/after a change).

Instrument formats live with their domain: the VINCI raw FITS in :mod:`imod.vinci.fits`, OIFITS v2 in
:mod:`imod.drs.oifits`.
"""

from imod.exports import lazy_exports

_EXPORTS = {
    "ArtefactError": "imod.io.errors",
    "ArtefactWriteError": "imod.io.errors",
    "DIMENSIONS": "imod.io.netcdf",
    "artefact_digest": "imod.io.manifest",
    "atomic_path": "imod.io.atomic",
    "check_metadata": "imod.io.netcdf",
    "compare_manifests": "imod.io.manifest",
    "config_json": "imod.io.netcdf",
    "file_kind": "imod.io.errors",
    "manifest": "imod.io.manifest",
    "provenance": "imod.io.netcdf",
    "producer": "imod.io.producers",
    "read_dataset": "imod.io.netcdf",
    "remove_stale_temporaries": "imod.io.atomic",
    "require_variables": "imod.io.netcdf",
    "var": "imod.io.netcdf",
    "write_dataset": "imod.io.netcdf",
}
__all__ = sorted(_EXPORTS)
__getattr__, __dir__ = lazy_exports(__name__, _EXPORTS)
