# Common VLTI path after each telescope's 80 mm collimated output: tunnel, delay-line cat's eye with the variable
# curvature mirror (VCM), beam compression to the 18 mm laboratory exit pupil. Appended to UT/AT/SID.yaml.
# [P] docs/physics.md §4.2 (80 mm beam in the light duct); [F] paper Fig. 1 / Sect. 3.3 footnote (18 mm exit pupil);
# [A] stated assumption; [D] derived.
elements:
  - name: DL_M1
    shape: conic
    radius_m: 4.5            # [A] cat's-eye primary paraboloid f = 2.25 m
    conic: -1.0
    distance_m: 50.0         # [A] tunnel path to the delay line (station dependent)
    semi_diameter_m: 0.25
    coating: Ag
  - name: VCM
    shape: conic
    radius_m: 1000.0         # start value; solved by exit_pupil.adjust (VCM adjusted, then fixed)
    conic: 0.0
    distance_m: 2.25         # [D] at the cat's-eye focus
    semi_diameter_m: 0.01
    coating: Ag
  - name: DL_M1b             # second pass on the cat's-eye primary (same paraboloid, sequential model)
    shape: conic
    radius_m: 4.5
    conic: -1.0
    distance_m: 2.25
    semi_diameter_m: 0.25
    coating: Ag
  - name: DL_out
    shape: flat
    distance_m: 2.0          # [A]
    aoi_deg: 45.0
    fold_azimuth_deg: 0.0
    semi_diameter_m: 0.1
    coating: Ag
  - name: BC1
    shape: conic
    radius_m: 1.6            # [A] lab beam compressor paraboloid f = 0.8 m
    conic: -1.0
    distance_m: 10.0         # [A]
    semi_diameter_m: 0.06
    coating: Au              # [A] gold-coated laboratory optics
  - name: BC2
    shape: conic
    radius_m: 0.36           # [D] f = 0.8 m * 18/80 = 0.18 m: compression 80 mm -> 18 mm [P, F]
    conic: -1.0
    distance_m: 0.98         # [D] confocal pair, f1 + f2
    semi_diameter_m: 0.015
    coating: Au
