# Small version of config/config.yaml for the pipeline test: three scans per batch, a shorter atmospheric
# series, a coarser pupil grid and 64 spectral channels. Same physics, same stages.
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
    pupil_grid_points: 48
    fast_tiptilt: false                   # paper Sect. 3.2.1: "tip/tilt control is not available on a SID"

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
  uniform_disk_diameter_mas: 0.0

observation:
  date_obs: "2001-03-17T00:30:00"         # assumption: source at ~77 deg altitude from Paranal

atmosphere:
  r0_m: 1.1                               # paper: r0 = 1.1 m at 2.2 um (0.55" seeing at 500 nm)
  r0_wavelength_m: 2.2e-6                 # docs/physics.md §0: r0 = 1.1 m is the K-band value
  wind_speed_m_s: 11.6                    # paper: mean wind speed (tau0 = 5 ms at 500 nm)
  wind_azimuth_deg: 45.0                  # assumption: the paper gives no direction; oblique to the baseline
  outer_scale_m: null                     # paper: Kolmogorov statistics (L0 -> infinity)
  min_series_duration_s: 20.0
  seed: 20020822

control:
  simulation_rate_hz: 4000.0              # 5 sub-samples per 800 Hz VINCI frame
  warmup_s: 1.0
  fringe_tracking: true                   # overridden per case below
  reference_arm: 1                        # I1 delay line stays on its model; G0's DL corrects
  acquisition: true
  seed: 7
  delay_line:
    piezo_frequency_hz: 300.0             # assumption (docs/physics.md §4.2: no public transfer function)
    piezo_damping: 0.7
    carriage_bandwidth_hz: 2.0
  fringe_sensor:                          # FINITO, H band (Gai et al. 2003)
    wavelength_m: 1.65e-6
    bandwidth_m: 0.30e-6
    sample_rate_hz: 1000.0                # docs/physics.md §4.2: "of order 1 kHz" [unverified]
    latency_samples: 1
    throughput: 0.02
    visibility: 0.8
    read_noise_e: 10.0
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
  n_scans: 3
  scan_opd_peak_to_valley_m: 225.0e-6     # paper: 225 um = 18 coherence lengths, 352 um/s, 5 frames/fringe
  band_min_m: 2.0e-6                      # paper: lambda = 2.2 um, delta-lambda = 400 nm
  band_max_m: 2.4e-6
  n_channels: 64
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
  bootstrap_samples: 200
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
  scans_to_plot: 3

cases:
  no_fringe_tracking:
    control: {fringe_tracking: false}
  fringe_tracking:
    control: {fringe_tracking: true}
