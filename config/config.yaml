# The paper's case: Wilhelm, Koehler et al., "Integrated Modeling for the VLTI" (SPIE 2002), Sect. 3.3 and
# Figure 8. Two siderostats at G0 and I1 (56 m), VINCI K-band scans, one batch of five scans without and one
# with the fringe-tracking loop (FINITO + OPDC + DL). SI units; the unit is in every key name.
# Values marked "paper" are from the paper; "assumption" marks a stated modelling choice.

telescopes:
  SID:
    kind: SID
    # The 40 cm test siderostats have an effective aperture of 35 cm (Le Bouquin et al. 2004, A&A 424, 719,
    # "35 cm siderostats"); the paper quotes the 40 cm mirror. The 35 cm effective aperture sets the collected
    # flux, the atmospheric piston/tilt filtering and the sky-to-lab magnification 0.35/0.018 = 19.4.
    aperture_diameter_m: 0.35
    central_obscuration_ratio: 0.0        # no obscuration (flat-mirror siderostat)
    exit_pupil_diameter_m: 0.018          # paper Fig. 1 and Sect. 3.3 footnote (R = 9 mm)
    pupil_grid_points: 128
    fast_tiptilt: false                   # paper Sect. 3.2.1: "tip/tilt control is not available on a SID"
    optics:                               # imod.optics ray trace (BeamWarrior's role)
      prescription: data/optics/SID.yaml  # every number cited or a stated assumption in the file
      wavelength_m: 2.2e-6                # VINCI K-band centre (paper Sect. 3.3)
      rays_across: 116                    # >= 1e4 rays in the pupil for the LOM (issue 4)
      zernike_terms: 37                   # Noll Z1..Z37 (issue 4)
      translation_step_m: 1.0e-6          # FD step; converged to < 1e-3 relative vs h/2 (lom.nc step_convergence)
      rotation_step_rad: 1.0e-7           # FD step (0.02 arcsec)
      linearity_tolerance: 0.1            # [assumption] 10 % linear-prediction error bounds the linear range
      traced_field: true                  # pupil_field.nc from the ray trace (issue 4), not the flat top
  UT:
    kind: UT
    # Effective pupil 8.0 m (UT1-3) with central obscuration 1.116 m (ratio 0.1395): ERIS pupil document
    # VLT-SPE-AES-11310-0006 as used by hcipy make_vlt_aperture (docs/physics.md §4.2).
    aperture_diameter_m: 8.0
    central_obscuration_ratio: 0.1395
    exit_pupil_diameter_m: 0.018          # same 18 mm laboratory pupil for every arm (paper Fig. 1)
    pupil_grid_points: 128
    fast_tiptilt: true                    # paper Sect. 3.2.1: integrator on M2
    vibration:                            # issue 13: MANHATTAN II mirror lines, applied as M1-M7 normal motions via the LOM
      enabled: true
      table: data/vibration/UT_vibration_lines.csv   # every row with its source (MNII reference PSDs, q50)
      telescope_id: station               # U1 -> UT1 ... U4 -> UT4
      seed: 31
    optics:                               # imod.optics ray trace (BeamWarrior's role)
      prescription: data/optics/UT.yaml  # every number cited or a stated assumption in the file
      wavelength_m: 2.2e-6                # VINCI K-band centre (paper Sect. 3.3)
      rays_across: 116                    # >= 1e4 rays in the pupil for the LOM (issue 4)
      zernike_terms: 37                   # Noll Z1..Z37 (issue 4)
      translation_step_m: 1.0e-6          # FD step; converged to < 1e-3 relative vs h/2 (lom.nc step_convergence)
      rotation_step_rad: 1.0e-7           # FD step (0.02 arcsec)
      linearity_tolerance: 0.1            # [assumption] 10 % linear-prediction error bounds the linear range
      traced_field: true                  # pupil_field.nc from the ray trace (issue 4), not the flat top
    structure:                            # imod.structure (the paper's SMI). No ESO FE model is public: UT-like
      # parametric frame; "ESO" = public ESO VLT pages (eso.org/public/teles-instr/paranal-observatory/vlt),
      # "assumption" = a stated engineering estimate. Fixed-base boundary condition: pier foot clamped.
      altitude_deg: 50.0                  # paper Fig. 7: "points to an altitude angle of 50 degrees"
      fem_format: matrix_market           # written by rule structure_fem, imported by structure_modal (K/M path)
      n_modes: 300                        # 5.9-229 Hz; 92 % effective mass in x, y, z (modal.nc)
      damping_ratio: 0.02                 # 2 % modal damping, usual for steel telescope structures (assumption)
      sample_rate_hz: 4000.0              # = control.simulation_rate_hz (4 kHz base rate)
      model:
        elements_per_member: 10           # 1624 nodes, 9648 DOF (paper's ANSYS model: 6378 nodes)
        azimuth_nodes: 16
        ring_nodes: 8                     # 8 Serrurier bays (assumption)
        m1_rings: 8
        m1_nodes_per_ring: 64
        altitude_axis_height_m: 9.0       # assumption
        pier_radius_m: 5.0                # assumption (azimuth track)
        pier_height_m: 3.0                # assumption
        platform_height_m: 4.0            # assumption
        fork_half_width_m: 5.5            # assumption
        centerpiece_radius_m: 4.6         # assumption (just outside the 8.2 m M1)
        m1_diameter_m: 8.2                # ESO: 8.2 m Zerodur meniscus
        m1_radius_of_curvature_m: 28.8    # docs/physics.md §4.2 (R = -28.8 m, f = 14.4 m)
        m1_below_axis_m: 2.0              # assumption
        m1_cell_depth_m: 0.8              # assumption
        m3_above_m1_m: 2.0                # assumption (M3 tower top near the altitude axis)
        m3_radius_m: 0.5                  # ~ M3 1.24 x 0.86 m ellipse half size (assumption)
        top_ring_radius_m: 1.8            # assumption
        top_ring_above_m1_m: 12.9         # assumption (0.5 m above M2)
        m2_above_m1_m: 12.4               # docs/physics.md §4.2: M1-M2 ~ 12.4 m
        m2_diameter_m: 1.12               # docs/physics.md §4.2
        m1_mass_kg: 23000.0               # ESO: M1 ~ 23 t (8.2 m x 175 mm Zerodur)
        m1_cell_mass_kg: 10000.0          # actuators, equipment lumped on the cell grid (assumption)
        m2_mass_kg: 42.0                  # beryllium M2 (assumption, order of the published ~40 kg)
        m2_unit_mass_kg: 2500.0           # M2 unit: hexapod, housing, electronics (assumption)
        m3_mass_kg: 300.0                 # M3 and its mount (assumption)
        centerpiece_mass_kg: 40000.0      # lumped; total moving mass ~ 390 t of the public ~430 t (assumption)
        top_ring_mass_kg: 5000.0          # assumption
        fork_mass_kg: 60000.0             # assumption
        azimuth_mass_kg: 60000.0          # assumption
        sections:                         # steel unless stated (E 210 GPa, rho 7850); all assumptions
          pier: {outer_diameter_m: 1.5, wall_m: 0.4, youngs_modulus_pa: 3.5e+10, density_kg_m3: 2500.0, poisson: 0.2}  # concrete
          azimuth: {outer_diameter_m: 1.0, wall_m: 0.03}
          fork: {outer_diameter_m: 1.6, wall_m: 0.04}
          centerpiece: {outer_diameter_m: 1.2, wall_m: 0.03}
          m1_cell: {outer_diameter_m: 0.35, wall_m: 0.01}
          # M1 glass as a beam grid 175 mm thick (ESO), Zerodur E = 90.3 GPa, nu = 0.243 (Schott datasheet);
          # its mass is lumped at the nodes (m1_mass_kg), so the grid density is nominal
          m1_glass: {shape: rectangle, width_m: 0.8, height_m: 0.175, youngs_modulus_pa: 9.03e+10, density_kg_m3: 10.0, poisson: 0.243}
          m1_support: {outer_diameter_m: 0.06, wall_m: 0.01}
          m3_tower: {outer_diameter_m: 0.6, wall_m: 0.02}
          serrurier: {outer_diameter_m: 0.3, wall_m: 0.01}
          top_ring: {outer_diameter_m: 0.5, wall_m: 0.015}
          spider: {shape: rectangle, width_m: 0.04, height_m: 0.4}   # 40 mm vanes (docs/physics.md §4.2)
      tables:
        loads: data/structure/UT_loads.csv
        mirrors: data/structure/UT_mirrors.csv
        virtual_nodes: data/structure/UT_virtual_nodes.csv
        outputs: data/structure/UT_outputs.csv
      wind_load_cases:                    # the paper's four load cases (Sect. 3.2.2); C_d and areas: assumptions
        M1: {drag_coefficient: 1.2, area_m2: 33.9}        # 8.2 m disc projected at 50 deg: 52.8 m2 x cos 50
        M3_tower: {drag_coefficient: 1.2, area_m2: 1.5}
        tube: {drag_coefficient: 1.0, area_m2: 20.0}      # centerpiece + 16 Serrurier bars (lattice)
        top_unit: {drag_coefficient: 1.2, area_m2: 6.0}   # top ring, spiders, M2 housing
      reduction:
        remove_modes: []
        max_frequency_hz: null
        effective_mass_target: null       # table recorded in modal.nc; wind loads need the local modes too
        balanced_truncation: true
        order: null
        error_bound_relative: 0.01        # 2 sum(sigma_trunc) <= 1 % of sigma_1 (rms-scaled inputs)
        dc_correction: true               # singular perturbation: static gain kept
        rigid_frequency_hz: 0.001
        check_max_frequency_hz: null
        bode_channels: [[wind_top_unit, M2_ty], [wind_M1, M1_rx], [ground_ay, M2_ty]]
        psd_outputs: [M1_ty, M2_ty, M3_ty]
  AT:
    kind: AT
    aperture_diameter_m: 1.8              # ESO: 1.8 m Auxiliary Telescopes (docs/physics.md §4.2)
    central_obscuration_ratio: 0.066667   # data/optics/AT.yaml: M2 clear aperture 0.12 m / 1.8 m (checked at pupil_field)
    exit_pupil_diameter_m: 0.018
    pupil_grid_points: 128
    fast_tiptilt: true                    # paper Sect. 3.2.1: integrator on M6
    optics:                               # imod.optics ray trace (BeamWarrior's role)
      prescription: data/optics/AT.yaml  # every number cited or a stated assumption in the file
      wavelength_m: 2.2e-6                # VINCI K-band centre (paper Sect. 3.3)
      rays_across: 116                    # >= 1e4 rays in the pupil for the LOM (issue 4)
      zernike_terms: 37                   # Noll Z1..Z37 (issue 4)
      translation_step_m: 1.0e-6          # FD step; converged to < 1e-3 relative vs h/2 (lom.nc step_convergence)
      rotation_step_rad: 1.0e-7           # FD step (0.02 arcsec)
      linearity_tolerance: 0.1            # [assumption] 10 % linear-prediction error bounds the linear range
      traced_field: true                  # pupil_field.nc from the ray trace (issue 4), not the flat top

    structure:                            # imod.structure (the paper's SMI). No ESO FE model is public: AT-like
      # parametric frame; "ESO" = public ESO VLT pages (eso.org/public/teles-instr/paranal-observatory/vlt),
      # "assumption" = a stated engineering estimate. Fixed-base boundary condition: pier foot clamped.
      altitude_deg: 50.0                  # paper Fig. 7: "points to an altitude angle of 50 degrees"
      fem_format: matrix_market           # written by rule structure_fem, imported by structure_modal (K/M path)
      n_modes: 150                        # modes to several hundred Hz (assumption)
      damping_ratio: 0.02                 # 2 % modal damping, usual for steel telescope structures (assumption)
      sample_rate_hz: 4000.0              # = control.simulation_rate_hz (4 kHz base rate)
      model:
        elements_per_member: 6            # 712 nodes
        azimuth_nodes: 12
        ring_nodes: 8                     # 8 Serrurier bays (assumption)
        m1_rings: 4
        m1_nodes_per_ring: 32
        altitude_axis_height_m: 2.6       # assumption
        pier_radius_m: 1.2                # assumption (azimuth track)
        pier_height_m: 0.8                # assumption
        platform_height_m: 1.1            # assumption
        fork_half_width_m: 1.4            # assumption
        centerpiece_radius_m: 1.2         # assumption (just outside the 1.8 m M1)
        m1_diameter_m: 1.8                # ESO: 1.8 m Auxiliary Telescopes
        m1_radius_of_curvature_m: 8.0     # assumption
        m1_below_axis_m: 0.5              # assumption
        m1_cell_depth_m: 0.25             # assumption
        m3_above_m1_m: 0.6                # assumption
        m3_radius_m: 0.08                 # assumption
        top_ring_radius_m: 1.0            # assumption
        top_ring_above_m1_m: 2.6          # assumption
        m2_above_m1_m: 2.4                # assumption
        m2_diameter_m: 0.14               # assumption
        m1_mass_kg: 500.0                 # assumption
        m1_cell_mass_kg: 800.0            # actuators, equipment lumped on the cell grid (assumption)
        m2_mass_kg: 2.0                   # assumption
        m2_unit_mass_kg: 60.0             # M2 unit: hexapod, housing, electronics (assumption)
        m3_mass_kg: 10.0                  # M3 and its mount (assumption)
        centerpiece_mass_kg: 2500.0       # lumped (assumption); total model mass ~ 23 t
        top_ring_mass_kg: 300.0           # assumption
        fork_mass_kg: 4000.0              # assumption
        azimuth_mass_kg: 6000.0           # assumption
        sections:                         # steel unless stated (E 210 GPa, rho 7850); all assumptions
          pier: {outer_diameter_m: 0.5, wall_m: 0.02}
          azimuth: {outer_diameter_m: 0.3, wall_m: 0.012}
          fork: {outer_diameter_m: 0.4, wall_m: 0.015}
          centerpiece: {outer_diameter_m: 0.25, wall_m: 0.01}
          m1_cell: {outer_diameter_m: 0.12, wall_m: 0.006}
          # M1 glass as a beam grid 120 mm thick (assumption), Zerodur E = 90.3 GPa, nu = 0.243 (Schott datasheet);
          # its mass is lumped at the nodes (m1_mass_kg), so the grid density is nominal
          m1_glass: {shape: rectangle, width_m: 0.3, height_m: 0.12, youngs_modulus_pa: 9.03e+10, density_kg_m3: 10.0, poisson: 0.243}
          m1_support: {outer_diameter_m: 0.03, wall_m: 0.005}
          m3_tower: {outer_diameter_m: 0.15, wall_m: 0.008}
          serrurier: {outer_diameter_m: 0.08, wall_m: 0.004}
          top_ring: {outer_diameter_m: 0.12, wall_m: 0.006}
          spider: {shape: rectangle, width_m: 0.01, height_m: 0.1}
      tables:
        loads: data/structure/AT_loads.csv
        mirrors: data/structure/AT_mirrors.csv
        virtual_nodes: data/structure/AT_virtual_nodes.csv
        outputs: data/structure/AT_outputs.csv
      wind_load_cases:                    # the paper's four load cases (Sect. 3.2.2); C_d and areas: assumptions
        M1: {drag_coefficient: 1.2, area_m2: 1.64}        # 1.8 m disc projected at 50 deg: 2.54 m2 x cos 50
        M3_tower: {drag_coefficient: 1.2, area_m2: 0.1}
        tube: {drag_coefficient: 1.0, area_m2: 1.5}       # centerpiece + 16 Serrurier bars (lattice)
        top_unit: {drag_coefficient: 1.2, area_m2: 0.5}   # top ring, spiders, M2 housing
      reduction:
        remove_modes: []
        max_frequency_hz: null
        effective_mass_target: null       # table recorded in modal.nc; wind loads need the local modes too
        balanced_truncation: true
        order: null
        error_bound_relative: 0.01        # 2 sum(sigma_trunc) <= 1 % of sigma_1 (rms-scaled inputs)
        dc_correction: true               # singular perturbation: static gain kept
        rigid_frequency_hz: 0.001
        check_max_frequency_hz: null
        bode_channels: [[wind_top_unit, M2_ty], [wind_M1, M1_rx], [ground_ay, M2_ty]]
        psd_outputs: [M1_ty, M2_ty, M3_ty]

# Site disturbances of the telescope structures (imod.structure.loads; paper Sect. 3.2.2). The paper's
# values ("rule-of-thumb calculations") are not published: these are stated assumptions within the ranges of
# docs/physics.md §2 (Zago 1995 ESO enclosure studies).
wind:
  air_density_kg_m3: 0.91               # Paranal 2635 m, 743 hPa, 283 K (docs/physics.md §2.2, derived)
  mean_speed_m_s: 10.0                  # at the telescope inside the open enclosure (assumption; VLT limit 12-18 m/s outside)
  turbulence_intensity: 0.15            # assumption (docs/physics.md §2.2: 0.1-0.2)
  length_scale_m: 5.0                   # inside an enclosure L_u ~ a few m (docs/physics.md §2.2; assumption)
  admittance: true                      # Vickery aerodynamic admittance
  seed: 21
seismic:
  # issue 13: Paranal-like site PSD = geometric mean of Peterson NLNM and NHNM (no public Paranal PSD; stated in the
  # table), rolled off as f^-4 above its 10 Hz end instead of held flat (man-made lines are in the vibration table)
  model: site
  peterson_table: data/structure/peterson_nlnm_nhnm.csv
  site_table: data/structure/paranal_site_psd.csv
  rolloff_exponent: 4.0
  psd_scale: 1.0
  seed: 22

array:
  station_table: data/vlti_stations.csv   # ESO VisCalc station table
  arms:
    - {station: G0, telescope: SID}       # paper Sect. 3.3
    - {station: I1, telescope: SID}

source:
  # The paper does not name the Fig. 8 source. We take Sirius, the target of the first VLTI fringes with the
  # siderostats and VINCI (17 March 2001, ESO PR). Coordinates J2000 (SIMBAD); magnitudes H = -1.39,
  # K = -1.39 (SIMBAD, [unverified]). Point source as in the paper (Sect. 3.1).
  name: Sirius
  ra_deg: 101.287155
  dec_deg: -16.716116
  magnitude_k: -1.39
  magnitude_h: -1.39
  magnitude_v: -1.46                      # SIMBAD (tip/tilt sensor, visible)
  uniform_disk_diameter_mas: 0.0

observation:
  date_obs: "2001-03-17T00:30:00"         # assumption: source at ~77 deg altitude from Paranal

atmosphere:
  r0_m: 1.1                               # paper: r0 = 1.1 m at 2.2 um (0.55" seeing at 500 nm)
  r0_wavelength_m: 2.2e-6                 # docs/physics.md §0: r0 = 1.1 m is the K-band value
  wind_speed_m_s: 11.6                    # paper: mean wind speed (tau0 = 5 ms at 500 nm)
  wind_azimuth_deg: 45.0                  # assumption: the paper gives no direction; oblique to the baseline
  outer_scale_m: null                     # paper: Kolmogorov statistics (L0 -> infinity)
  min_series_duration_s: 65.0             # periodic series >> 1/f1 = 1/(0.2 V/B) ~ 25 s (docs/physics.md §1.2)
  seed: 20020822
  phase_screen:                           # integrated-model cases only (imod.atmosphere.phasescreen)
    max_noll: 37                          # issue 6 / paper: higher-order modes up to N = 37
    pupil_points: 64                      # screen step D/64 (12.5 cm on a UT)

control:
  simulation_rate_hz: 4000.0              # 5 sub-samples per 800 Hz VINCI frame
  warmup_s: 1.0
  fringe_tracking: true                   # overridden per case below
  reference_arm: 1                        # I1 delay line stays on its model; G0's DL corrects
  acquisition: true
  seed: 7
  model: auto                             # integrated model for cases whose arms have a structure model (UTs)
  tiptilt:                                # fast tip/tilt at the Coude focus (STRAP-like), UT: M2, AT: M6
    sensor_rate_hz: 1000.0                # assumption (STRAP APD quad cells sample up to kHz rates)
    latency_samples: 1
    gain: 0.35                            # integrator: PM 55 deg, GM 8.6 dB, crossover 55 Hz (loops.loop_models)
    actuator_frequency_hz: 200.0          # assumption: M2 tip/tilt mechanism, 2nd order
    actuator_damping: 0.7                 # assumption
    wavelength_m: 0.55e-6                 # visible sensor (V band)
    bandwidth_m: 0.09e-6                  # Johnson V width (Bessell 1990)
    throughput: 0.1                       # assumption: Coude train + dichroic + APD QE
    noise: true
    sensor: centroid                      # quad cell senses the image centroid (G-tilt), not the Z-tilt
  lateral_pupil:                          # (dv, dw) sensed in the lab, acting on M10
    sensor_rate_hz: 10.0                  # assumption
    latency_samples: 1
    gain: 0.0                             # issue 6: zero gain by default, as at the real VLTI
  delay_line:
    piezo_frequency_hz: 300.0             # assumption (docs/physics.md §4.2: no public transfer function)
    piezo_damping: 0.7
    carriage_bandwidth_hz: 2.0
  fringe_sensor:                          # FINITO, H band (Gai et al. 2003)
    wavelength_m: 1.65e-6
    bandwidth_m: 0.30e-6
    sample_rate_hz: 1000.0                # docs/physics.md §4.2: "of order 1 kHz" [unverified]
    latency_samples: 1
    throughput: 0.02                      # assumption; excludes the fibre injection (single_mode_coupling)
    visibility: 0.8
    read_noise_e: 10.0
    lock_threshold_snr: 2.0               # assumption: 0.5 rad phase noise per sample (FINITO lock logic not public)
    relock_time_s: 0.02                   # assumption: 20 samples with the S/N back before re-lock (no fringe search)
    single_mode_coupling: true            # issue 13: flux per sample = full-aperture flux x H-band fibre coupling
  controller:
    kind: PI
    integral_gain: 0.25                   # PM 61 deg, GM 8.6 dB, crossover 41 Hz (imod.control.loop_margins)
    proportional_gain: 0.10

vinci:
  beam1_arm: 0
  beam2_arm: 1
  modulation_arm: 0                       # paper: sawtooth modulation in arm 1
  frame_rate_hz: 800.0                    # paper
  frames_per_scan: 512                    # paper
  n_scans: 5                              # paper: a batch of five consecutive scans
  scan_opd_peak_to_valley_m: 225.0e-6     # paper: 225 um = 18 coherence lengths, 352 um/s, 5 frames/fringe
  band_min_m: 2.0e-6                      # paper: lambda = 2.2 um, delta-lambda = 400 nm
  band_max_m: 2.4e-6
  n_channels: 96                          # >= 64: synthetic packet period 1/d_sigma = 1.1 mm >> scan
  n_coupling_wavelengths: 5
  fiber_focal_length_m: 0.0468            # paper: VINCI injection optics
  fiber_mode_field_radius_m: 4.1e-6       # paper: optimum for an 18 mm flat-top pupil
  photometric_fraction: 0.3               # assumption (MONA Y couplers)
  coupler_split: 0.5
  throughput: 0.05                        # assumption: ~20 warm reflections + VINCI optics
  quantum_efficiency: 0.6                 # assumption (LISA camera, PICNIC array)
  read_noise_e: 15.0                      # assumption
  gain_e_per_adu: 4.0                     # assumption
  photon_noise: true
  seed: 11

drs:
  wavelength_m: 2.2e-6
  photometry_cutoff_hz: 30.0                # below the 147-176 Hz fringe band and the 51 Hz bias window
  min_photometry_sigma: 5.0
  max_frequency_offset: 0.2
  bootstrap_samples: 1000
  seed: 5
  band_shape: flat_wavelength               # imod.vinci: channels uniform in sigma, photon weights ~ d-lambda
  kappa_source: auto                        # single-beam frames when the raw file has them, else the batch fit
  bias_method: fit                          # pndrs a + b f out of band (includes photon noise)
  wavelet: true                             # Kervella et al. 2004: wavelet selection and wavelet mu2
  max_phase_residual_rad: 0.08              # assumption: clean scans <= 0.05 rad, 0.5 um jump ~ 0.17 rad (K)
  sigma_clip: 4.0                           # assumption: 500 Gaussian scans lose 0.03 good scans on average
  estimator: fourier                        # CdF97 Fourier mu2; the wavelet mu2 is stored beside it
  # calibrator: {case: <case name>, uniform_disk_diameter_mas: 1.0, uniform_disk_diameter_err_mas: 0.05}

report:
  title: "VLTI integrated model: G0-I1 siderostats, VINCI K band (paper Fig. 8)"
  scans_to_plot: 5

cases:
  no_fringe_tracking:
    control: {fringe_tracking: false}
  fringe_tracking:
    control: {fringe_tracking: true}
  # Issue 6: the integrated model on a UT pair (U1-U3, 102 m): structure (wind + seismic) through the LOMs,
  # fast tip/tilt on M2, lateral pupil (gain 0), fringe tracking; VINCI on the time-dependent pupil fields
  ut_pair:
    array:
      arms:
        - {station: U1, telescope: UT}
        - {station: U3, telescope: UT}
    # issue 13: 40 s record (warm-up 36.8 s + 5 scans): the slowest structural mode (5.85 Hz, zeta 2 %, FWHM
    # 0.234 Hz) has its rms within 10 % (1 sigma) between seeds, 1 / (2 sqrt(pi W T)) = 9.2 %; the slowest line
    # (UT1 M1 10.8 Hz, 0.49 Hz) 6.4 % (imod.structure.vibration.rms_relative_scatter; tests/unit/
    # test_structure_vibration.py). The 4.2 s record gave 28 % (the 1.9x between two UTs)
    control: {fringe_tracking: true, warmup_s: 36.8}
  # issue 13: ut_pair under the Paranal median outer scale L0 = 22 m (von Karman; Martin et al. 2000, A&AS 144, 39,
  # data/validation/vlti_published.md 6.1) instead of the paper's Kolmogorov statistics (the cases above keep L0 = inf)
  ut_pair_l0_22:
    array:
      arms:
        - {station: U1, telescope: UT}
        - {station: U3, telescope: UT}
    control: {fringe_tracking: true, warmup_s: 36.8}   # 40 s record, as ut_pair
    atmosphere: {outer_scale_m: 22.0}
  # the same with the fast tip/tilt loop open (gain 0): coupling efficiency without tip/tilt correction
  ut_pair_tiptilt_off:
    array:
      arms:
        - {station: U1, telescope: UT}
        - {station: U3, telescope: UT}
    control: {fringe_tracking: true, tiptilt: {gain: 0.0}, warmup_s: 36.8}   # 40 s record, as ut_pair
