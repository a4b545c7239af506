# VLT Unit Telescope (UT) in its Cassegrain configuration: M1 + M2 only (M3 out of the beam, the light passes
# through the central hole of M1: ESO eso9201a caption, https://www.eso.org/public/images/eso9201a/) with M2
# refocused (moved along the axis) to put the focus below the primary.
# Companion of UT.yaml (same M1 and M2 prescription; the pipeline uses UT.yaml, this file only checks the
# Cassegrain focal length). Format: workflow/imod/optics/prescription.py; sign conventions as in UT.yaml.
# Sources: [P] docs/physics.md §4.2 (prescription marked [unverified?] there);
# [C] A&A 343, L1 (1999), sect. 3 (http://aa.springer.de/papers/9343001/23000l1/sc3.htm): "the Cassegrain focus
#     which provides a plate scale of 528 microns per arcsecond at f13.6" -> F = 0.528 mm / 1 arcsec = 108.908 m,
#     F / 8.0 m pupil = f/13.61 (M2 is the aperture stop, so the f-ratio refers to the 8.0 m effective pupil);
# [A] stated assumption; [D] derived here from the cited numbers (formula given).
# Not modelled: in the Cassegrain configuration the active optics bends M1 to remove the spherical aberration
# left by the refocus (Noethe & Guisard 2000, A&AS 144, 157, sect. 4.1); the conics stay those of the Nasmyth RC
# design, which does not change the paraxial focal length and back focus checked here.
# Derivation [D]: f1 = R1/2 = 14.4 m, |f2| = |R2|/2 = 2.2765 m, m = F/f1 = 7.563043 (secondary magnification);
# M2 vertex to prime focus p = |f2| (m-1)/m = 1.975497 m; M1-M2 spacing d = f1 - p = 12.424503 m (the Nasmyth
# spacing 12.39668 m of UT.yaml plus a 27.8 mm M2 refocus); M2 to Cassegrain focus q = m p = 14.940767 m;
# back focus behind the M1 vertex b = q - d = 2.516264 m. No published back-focal distance was found, so b is
# derived from the cited plate scale (like the Nasmyth spacing in UT.yaml is derived from F = 120 m). F is
# insensitive to b: an assumed round b = 2.5 m would give F = 108.81 m (f/13.60), -0.09 %.
# With the unbent Nasmyth conics the refocused system keeps spherical aberration: the marginal ray crosses the
# axis 58 mm beyond the paraxial focus (traced); the paraxial focal length is unaffected.
name: UT_cassegrain
entrance_pupil:
  diameter_m: 8.0            # [P] effective pupil 8.0 m (UT1-3), ERIS pupil doc VLT-SPE-AES-11310-0006
  obscuration_ratio: 0.1395  # [P] central obscuration 1.116 m / 8.0 m
elements:
  - name: M1
    shape: conic
    radius_m: 28.8           # [P] R = -28.8 m (Zemax sign), f = 14.4 m
    conic: -1.004616         # [P]
    distance_m: 1.0          # [A] entrance-pupil plane 1 m above the M1 vertex (as UT.yaml)
    aoi_deg: 0.0
    semi_diameter_m: 4.1     # [P] M1 8.2 m
    coating: Al              # [A]
  - name: M2
    shape: conic
    radius_m: -4.553         # [P] convex, R = -4.553 m
    conic: -1.66926          # [P]
    distance_m: 12.424503185 # [D] d = f1 - |f2| (m-1)/m, m = 108.908 m / 14.4 m [C] (Cassegrain refocus of M2)
    semi_diameter_m: 0.56    # [P] M2 ~1.12 m diameter
    coating: Al              # [A]
outputs:
  cassegrain_focus: {after: M2, distance_m: 14.940767152}   # [D] q = m p; 2.516264 m behind the M1 vertex
focal_only: true             # analysed only at its focus (no exit-pupil plane: the exit pupil, the image of the
                             # entrance-pupil plane through M1 and M2, is virtual, 1.948 m before M2 along the beam)
perturbed: []
