# Inputs of the optics rules (workflow/rules/optics.smk).
import os

import yaml

from imod.pipeline.optics import optics_prescription


def get_optics_files(wildcards):
    """The telescope type's prescription file and the file it appends (``append:``, same directory; the shipped
    prescriptions append vlti_common.yaml, the common VLTI path): inputs of pupil_field and lom."""
    prescription = optics_prescription(get_telescope_params(wildcards))
    files = [prescription]
    if os.path.isfile(prescription):
        with open(prescription) as fh:
            doc = yaml.safe_load(fh) or {}
        if isinstance(doc, dict) and doc.get("append"):
            files.append(os.path.join(os.path.dirname(prescription), doc["append"]))
    return files
