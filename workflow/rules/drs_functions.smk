# Inputs and params of the DRS rules (workflow/rules/drs.smk): calibrator inputs, users' observation files,
# visibility reports.
import os

def get_drs_params(wildcards):
    require_pair(wildcards, "the DRS (drs.nc, vis2.oifits)")
    return case_cfg(wildcards)["drs"]


def drs_base():
    """drs slice for users' observation files: the base config (cases cannot differ for a user file)."""
    return next(iter(CASES.values()))["drs"]


def calibrator_input(drs, this_case=None, this_file=None):
    """Input path of the calibrator of a reduction ([] when none or when the file is its own calibrator)."""
    cal = drs.get("calibrator")
    if not cal:
        return []
    if "case" in cal:
        name = cal["case"]
        if name not in CASES:
            raise WorkflowError(f"config key 'drs.calibrator.case' = {name!r}: no such case (cases: {list(CASES)})")
        if name == this_case:
            return []
        other = CASES[name]["drs"].get("calibrator") or {}
        if other.get("case") not in (None, name) or "file" in other:
            raise WorkflowError(f"config key 'drs.calibrator.case' = {name!r}: the calibrator case must not be "
                                f"calibrated itself (its drs.calibrator is {other})")
        return [f"results/cases/{name}/drs.nc"]
    if this_file is not None and os.path.normpath(cal["file"]) == os.path.normpath(this_file):
        return []
    return [cal["file"]]


def get_drs_calibrator(wildcards):
    return calibrator_input(case_cfg(wildcards)["drs"], this_case=wildcards.case)


def get_observation_drs_params(wildcards):
    return drs_base()


def get_observation_calibrator(wildcards):
    return calibrator_input(drs_base(), this_file=f"data/observations/{wildcards.obs}.fits")


def get_drs_station_table(wildcards):
    """The case's station table (OI_ARRAY STAXYZ of the OIFITS)."""
    return case_cfg(wildcards)["array"]["station_table"]


def get_observation_station_table(wildcards):
    """The base config's station table (users' files, night sheets)."""
    return next(iter(CASES.values()))["array"]["station_table"]


def get_drs_report_params(wildcards):
    return {"name": wildcards.name, "kind": wildcards.drs_kind}

