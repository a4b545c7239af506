# One row of a night's observing sheet, data/nights/<night>/observations.csv (imod.drs.night.read_observations).
# The CSV's cells are strings; the reader converts the two diameter columns to numbers (an empty cell: null)
# before validating each row against this schema.
$schema: "http://json-schema.org/draft-07/schema#"
title: VINCI night observing-sheet row
type: object
additionalProperties: false
required: [file, role, object, uniform_disk_diameter_mas, uniform_disk_diameter_err_mas]
properties:
  file:
    type: string
    minLength: 1
    pattern: "^[^/\\\\].*$"
    description: "raw VINCI FITS file, relative to the sheet's directory"
  role:
    type: string
    enum: [target, calibrator]
    description: "target (calibrated and written to vis2.oifits) or calibrator (gives the transfer function)"
  object:
    type: string
    minLength: 1
    description: "star name (OI_TARGET.TARGET); files of the same object are the same star"
  uniform_disk_diameter_mas:
    type: [number, "null"]
    minimum: 0
    description: "uniform-disk angular diameter [mas]: required for a calibrator; for a target an optional prior (empty: unknown)"
  uniform_disk_diameter_err_mas:
    type: [number, "null"]
    minimum: 0
    description: "1-sigma uncertainty of the diameter [mas] (the systematic error of the calibration)"
allOf:
  - if: {properties: {role: {const: calibrator}}}
    then:
      properties:
        uniform_disk_diameter_mas: {type: number}
        uniform_disk_diameter_err_mas: {type: number}
