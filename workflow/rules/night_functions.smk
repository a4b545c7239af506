# Inputs and params of the night rules (workflow/rules/night.smk): the raw files named in a night's sheet.
import os

from imod.drs.night import SheetError, read_observations


def night_sheet(wildcards):
    return f"data/nights/{wildcards.night}/observations.csv"


def get_night_inputs(wildcards):
    """The sheet and the raw files it names that exist: a missing file does not stop planning; the stage reports
    it with its sheet row. A sheet that breaks its schema stops planning, naming the sheet, row and column."""
    sheet = night_sheet(wildcards)
    if not os.path.exists(sheet):
        raise WorkflowError(f"night {wildcards.night!r}: no observing sheet {sheet}")
    try:
        rows = read_observations(sheet)
    except SheetError as err:
        raise WorkflowError(str(err))
    return [r.path for r in rows if os.path.exists(r.path)]


def get_night_params(wildcards):
    return {"night": wildcards.night, "drs": {k: v for k, v in drs_base().items() if k != "calibrator"}}


def get_night_station_table(wildcards):
    """The base config's station table (OI_ARRAY STAXYZ of the night's OIFITS)."""
    return next(iter(CASES.values()))["array"]["station_table"]
