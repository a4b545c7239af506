# VLTI Auxiliary Telescope (AT): afocal Mersenne telescope compressing 1.8 m to the 80 mm VLTI beam (factor 22.5,
# docs/physics.md §4.2 [P]), Coude flats, then the common path. [A] stated assumption; [D] derived.
name: AT
entrance_pupil:
  diameter_m: 1.8            # [P] 1.8 m ATs
  obscuring_element: M2      # [D] central obscuration = M2 clear aperture 2 x 0.06 m / 1.8 m = 0.0667 (prescription.py)
  spider:                    # [A] no public AT spider drawing found: four radial vanes at 45 deg (a cross, as the UT),
    width_m: 0.01            # [A] 10 mm, the spider width of config.yaml telescopes.AT.structure (itself an assumption),
    vanes:                   # [A] from the M2 shadow (r = 0.06 m) to beyond the M1 rim (r = 0.9 m)
      - [0.042426, 0.042426, 0.6717514, 0.6717514]     # r 0.06 -> 0.95 m at 45 deg
      - [-0.042426, 0.042426, -0.6717514, 0.6717514]
      - [-0.042426, -0.042426, -0.6717514, -0.6717514]
      - [0.042426, -0.042426, 0.6717514, -0.6717514]
elements:
  - name: M1
    shape: conic
    radius_m: 5.4            # [A] paraboloid f = 2.7 m (f/1.5)
    conic: -1.0
    distance_m: 1.0          # [A]
    semi_diameter_m: 0.9
    coating: Ag              # [A]
  - name: M2
    shape: conic
    radius_m: -0.24          # [D] convex paraboloid f = 2.7 m / 22.5 = 0.12 m (afocal, 1.8 m -> 80 mm) [P]
    conic: -1.0
    distance_m: 2.58         # [D] confocal: f1 - |f2|
    semi_diameter_m: 0.06
    coating: Ag
  - name: M3
    shape: flat
    distance_m: 2.0          # [A]
    aoi_deg: 45.0
    fold_azimuth_deg: 0.0
    semi_diameter_m: 0.07
    coating: Ag
  - name: M4
    shape: flat
    distance_m: 1.0          # [A]
    aoi_deg: 45.0
    fold_azimuth_deg: 90.0
    semi_diameter_m: 0.07
    coating: Ag
  - name: M5
    shape: flat
    distance_m: 1.0          # [A]
    aoi_deg: 45.0
    fold_azimuth_deg: 0.0
    semi_diameter_m: 0.07
    coating: Ag
  - name: M6
    shape: flat              # [A] tip/tilt mirror (paper Sect. 3.2.1: integrator on M6)
    distance_m: 1.0
    aoi_deg: 45.0
    fold_azimuth_deg: 90.0
    semi_diameter_m: 0.07
    coating: Ag
  - name: M7
    shape: flat              # [A] fold into the light duct
    distance_m: 1.0
    aoi_deg: 45.0
    fold_azimuth_deg: 0.0
    semi_diameter_m: 0.07
    coating: Ag
append: vlti_common.yaml
exit_pupil: {distance_m: 1.0, adjust: VCM}
perturbed: [M1, M2, M3, M4, M5, M6, M7]
