"""Pipeline stages ``pupil_field`` and ``lom``: the optics of a telescope type; the LOM turned to a case's altitude
(field rotation) for the integrated model."""

from __future__ import annotations

from pathlib import Path

import xarray as xr

from imod.optics.pupil import pupil_field_dataset
from imod.telescope import OpticsSettings, Telescope


def optics_prescription(telescope: dict) -> str:
    """Optical-train file of a telescope type (``optics.prescription`` or ``data/optics/<kind>.yaml``)."""
    return OpticsSettings.from_config(telescope.get("optics")).prescription_path(telescope["kind"])


#: the repository the package is part of (``workflow/imod/pipeline/optics.py`` -> its root): its data/ is the data the
#: workflow ships
_WORKFLOW_ROOT = Path(__file__).resolve().parents[3]


def _shipped_name(path: str) -> str:
    """``path`` as the config names a shipped file: the workflow's copy (an absolute path inside the repository, as
    the workflow resolves ``data/...`` when it runs as a module) becomes ``data/...``; any other path unchanged.
    So the artefacts' attributes do not depend on where the workflow lives."""
    p = Path(path)
    if p.is_absolute() and p.resolve().is_relative_to(_WORKFLOW_ROOT):
        return p.resolve().relative_to(_WORKFLOW_ROOT).as_posix()
    return str(path)


def _named_as_shipped(ds: xr.Dataset, path: str) -> xr.Dataset:
    name = _shipped_name(path)
    if name != str(path):
        for key in ("prescription", "model"):
            if isinstance(ds.attrs.get(key), str):
                ds.attrs[key] = ds.attrs[key].replace(str(path), name)
    return ds


def pupil_field_stage(name: str, telescope: dict) -> xr.Dataset:
    """Static exit-pupil field of a telescope type (ray traced through its optical train, VCM adjusted)."""
    tel = Telescope.from_config(telescope)
    return _named_as_shipped(pupil_field_dataset(name, tel), tel.prescription_path)


def lom_stage(telescope: dict) -> xr.Dataset:
    """Linear optical model (``lom.nc``) of a telescope type: FD sensitivities, convergence, linearity range."""
    from imod.optics.lom import lom_dataset

    tel = Telescope.from_config(telescope)
    return _named_as_shipped(lom_dataset(tel.prescription_path, tel.optics), tel.prescription_path)


def field_rotated_loms(loms: dict, plants: dict, telescopes: dict, *, root: str = ".") -> dict:
    """The LOMs of the structured telescope types turned to their structure model's altitude (field rotation).

    Per type with a plant: the joint of :func:`imod.integrated.frames.altitude_joints` (tube vs fork, at
    ``structure.altitude_deg``) applied with :func:`imod.optics.rotation.rotate_sensitivity` to ``sensitivity``;
    attrs ``field_rotation_deg`` and ``field_rotation_joint``. Types without a plant are returned unchanged.

    Parameters
    ----------
    loms : dict of str -> xarray.Dataset
        ``lom.nc`` per telescope type.
    plants : dict of str -> xarray.Dataset
        ``plant_reduced.nc`` per structured type.
    telescopes : dict of str -> dict
        ``telescopes.<T>`` config slices per type name.
    root : str
        Repository root (prescription and structure tables are relative to it).

    Returns
    -------
    dict of str -> xarray.Dataset
    """
    import math
    from pathlib import Path

    from imod.integrated.frames import altitude_joints, structure_geometry
    from imod.optics.prescription import load_train
    from imod.optics.rotation import rotate_sensitivity
    from imod.structure.external import geometry_source
    from imod.structure.params import Structure, StructureTables

    out = dict(loms)
    for name in plants:
        tel = telescopes[name]
        st = tel["structure"]
        train = load_train(str(Path(root) / optics_prescription(tel)))
        model, frame, groups = geometry_source(st, plants[name])    # parametric frame, or an external FE model
        geo = structure_geometry(model, Structure.from_config(st).altitude_deg,
                                 Path(root) / StructureTables.from_config(st["tables"]).mirrors, name=name,
                                 frame=frame, groups=groups)
        joints = altitude_joints(train, geo)
        lom = loms[name]
        sens = rotate_sensitivity(lom["sensitivity"].values, [str(s) for s in lom["beam_state"].values],
                                  [str(p) for p in lom["perturbation"].values], train, joints)
        ds = lom.copy()
        ds["sensitivity"] = (lom["sensitivity"].dims, sens, lom["sensitivity"].attrs)
        ds.attrs["field_rotation_deg"] = math.degrees(joints[0][1])
        ds.attrs["field_rotation_joint"] = joints[0][0]
        out[name] = ds
    return out
