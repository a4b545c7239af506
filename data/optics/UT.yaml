# VLT Unit Telescope (UT) beam train to the VLTI delay-line tunnel, for the sequential ray tracer imod.optics.
# Format: workflow/imod/optics/prescription.py. Sign convention: radius_m > 0 concave (centre of curvature on the
# incident side); Zemax-style R < 0 concave maps to radius_m > 0. Distances along the chief ray [m].
# Sources: [P] docs/physics.md §4.2 (ESO UT page; prescription marked [unverified?] there);
# [A] stated assumption of this file; [D] derived here from the cited numbers (formula given).
name: UT
entrance_pupil:
  diameter_m: 8.0            # [P] effective pupil 8.0 m (UT1-3), ERIS pupil doc VLT-SPE-AES-11310-0006
  obscuration_ratio: 0.1395  # [P] central obscuration 1.116 m / 8.0 m
  obscuring_element: M2      # [D] check: 2 x 0.56 m / 8.0 m = 0.140 agrees with 0.1395 within 0.005 (prescription.py)
  spider:                    # [P] hcipy make_vlt_aperture (UT1-3) from the ERIS pupil document VLT-SPE-AES-11310-0006:
    width_m: 0.040           # [P] four 40 mm vanes (docs/physics.md §4.2),
    # [P] each vane line 0.4045 m from the centre, 101 deg between the two vanes leaving one attachment point, out to
    # r = 4.2197 m; [D] attachment points +-(0.37068, 0.37068) m = 0.52422 m x (cos 45, sin 45),
    # 0.52422 = 0.4045 / cos(45 - (101 - 90) / 2 deg). [A] the ERIS x, y axes taken as the prescription's x, y.
    vanes:
      - [-0.37068, -0.37068, -4.2197, 0.0]
      - [-0.37068, -0.37068, 0.0, -4.2197]
      - [0.37068, 0.37068, 4.2197, 0.0]
      - [0.37068, 0.37068, 0.0, 4.2197]
elements:
  - name: M1
    shape: conic
    radius_m: 28.8           # [P] R = -28.8 m (Zemax sign), f = 14.4 m
    conic: -1.004616         # [P]
    distance_m: 1.0          # [A] entrance-pupil plane 1 m above the M1 vertex
    aoi_deg: 0.0
    semi_diameter_m: 4.1     # [P] M1 8.2 m
    coating: Al              # [A] aluminised primary
  - name: M2
    shape: conic
    radius_m: -4.553         # [P] convex, R = -4.553 m
    conic: -1.66926          # [P]
    distance_m: 12.39668     # [D] d = f1 - |f2| (m-1)/m with m = F_Nasmyth / f1 = 120 / 14.4 (docs/physics.md §4.2: ~12.4 m)
    semi_diameter_m: 0.56    # [P] M2 ~1.12 m diameter
    coating: Al              # [A]
  - name: M3
    shape: flat
    distance_m: 9.99668      # [A] M3 2.4 m above the M1 vertex (on the altitude axis)
    aoi_deg: 45.0            # [A] Nasmyth fold at 45 deg
    fold_azimuth_deg: 0.0
    semi_diameter_m: 0.6
    coating: Al              # [A]
  # Coude train [A]: the layout (fold angles, fold planes alternating by 90 deg, distances) is a stated assumption
  # that keeps the mirror count M4-M8 and the cited focal ratios: f/15 Nasmyth (F = 120 m) relayed by M5 to
  # the Coude focus at f/47 (F = 376 m) [P].
  - name: M4
    shape: flat
    distance_m: 2.0          # [A] picks the beam 2 m after M3 (4.70 m before the Nasmyth focus)
    aoi_deg: 45.0
    fold_azimuth_deg: 90.0
    semi_diameter_m: 0.4
    coating: Ag              # [A] protected silver on the Coude/VLTI train
  - name: M5
    shape: conic
    radius_m: 6.064516129    # [D] R5 = 2 s s'/(s + s'), s = 4.0 m [A], s' = s * 376/120 = 12.5333 m
    conic: -0.266389178      # [D] ellipsoid with foci at the Nasmyth and Coude foci: k = -((s'-s)/(s'+s))^2
    distance_m: 8.69765333   # [D] (Nasmyth focus distance after M4, 4.69765 m) + s
    aoi_deg: 0.0             # [A] used on axis (sequential model)
    semi_diameter_m: 0.3
    coating: Ag
  - name: M6
    shape: flat
    distance_m: 3.0          # [A]
    aoi_deg: 45.0
    fold_azimuth_deg: 0.0
    semi_diameter_m: 0.3
    coating: Ag
  - name: M7
    shape: flat
    distance_m: 3.0          # [A]
    aoi_deg: 45.0
    fold_azimuth_deg: 90.0
    semi_diameter_m: 0.3
    coating: Ag
  - name: M8
    shape: flat              # [A] flat (later the MACAO deformable mirror, docs/physics.md §4.2)
    distance_m: 3.0          # [A]
    aoi_deg: 10.0            # [A]
    fold_azimuth_deg: 0.0
    semi_diameter_m: 0.3
    coating: Ag
  - name: M9
    shape: flat              # dichroic: reflects the IR to the VLTI, transmits to the tip/tilt sensor focus
    distance_m: 2.0          # [A] Coude focus 1.5333 m behind it (s' - 11 m)
    aoi_deg: 45.0
    fold_azimuth_deg: 90.0
    semi_diameter_m: 0.2
    coating: Ag
  - name: M10
    shape: flat              # [A] field mirror at the Coude focus (flat: no pupil relay power assumed)
    distance_m: 1.5333333333 # [D] s' - (3 + 3 + 3 + 2) m
    aoi_deg: 10.0
    fold_azimuth_deg: 0.0
    semi_diameter_m: 0.1
    coating: Ag
  - name: M11
    shape: conic
    radius_m: 7.52           # [D] collimator paraboloid f = F_Coude * 0.080 m / 8.0 m = 3.76 m -> 80 mm beam [P]
    conic: -1.0
    distance_m: 3.76         # [D] confocal with the Coude focus
    aoi_deg: 0.0             # [A] on axis (sequential model)
    semi_diameter_m: 0.1
    coating: Ag
  - name: M12
    shape: flat              # [A] fold into the light duct / tunnel
    distance_m: 2.0
    aoi_deg: 45.0
    fold_azimuth_deg: 0.0
    semi_diameter_m: 0.1
    coating: Ag
append: vlti_common.yaml
outputs:
  nasmyth_focus: {after: M3, distance_m: 6.69765333}     # [D] q - 9.99668 m, q = m p = 16.69433 m after M2
  coude_focus: {after: M9, distance_m: 1.5333333333, transmitted: true}   # tip/tilt sensing below M9
exit_pupil: {distance_m: 1.0, adjust: VCM}              # [A] lab pupil 1 m after the last compressor mirror
perturbed: [M1, M2, M3, M4, M5, M6, M7, M8, M10]   # M10: the lateral-pupil actuator (issue 6)
