# VLTI test siderostat (SID): flat siderostat + beam compressor to the 80 mm VLTI beam, then the common path.
# [C] config.yaml: 35 cm effective aperture (Le Bouquin et al. 2004); [P] docs/physics.md §4.2; [A] stated assumption.
name: SID
entrance_pupil:
  diameter_m: 0.35           # [C]
  obscuration_ratio: 0.0     # [C] flat siderostat, no obscuration
elements:
  - name: SID_M1
    shape: flat              # siderostat flat (40 cm mirror)
    distance_m: 1.0          # [A]
    aoi_deg: 45.0            # [A] pointing dependent; 45 deg as the reference case
    fold_azimuth_deg: 0.0
    semi_diameter_m: 0.25    # [A] covers the 45 deg footprint of the 35 cm beam (0.247 m semi-axis)
    coating: Ag              # [A]
  - name: SID_BC1
    shape: conic
    radius_m: 2.8            # [A] compressor paraboloid f = 1.4 m
    conic: -1.0
    distance_m: 2.0          # [A]
    semi_diameter_m: 0.2
    coating: Ag
  - name: SID_BC2
    shape: conic
    radius_m: 0.64           # [D] f = 1.4 m * 0.080/0.35 = 0.32 m: 350 mm -> 80 mm [P]
    conic: -1.0
    distance_m: 1.72         # [D] confocal, f1 + f2
    semi_diameter_m: 0.05
    coating: Ag
  - name: SID_M4
    shape: flat              # [A] fold into the light duct
    distance_m: 1.0
    aoi_deg: 45.0
    fold_azimuth_deg: 0.0
    semi_diameter_m: 0.1
    coating: Ag
append: vlti_common.yaml
exit_pupil: {distance_m: 1.0, adjust: VCM}
perturbed: [SID_M1, SID_BC1, SID_BC2, SID_M4]
