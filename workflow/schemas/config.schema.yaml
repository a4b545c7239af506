$schema: "https://json-schema.org/draft/2020-12/schema"
title: VLTI integrated-model pipeline configuration
description: >
  All quantities SI unless the key says otherwise; the unit is in every key name. The base sections
  define the paper's case; `cases` holds named partial overrides deep-merged over the base.
type: object
additionalProperties: false
required: [telescopes, array, source, observation, atmosphere, control, vinci, drs, report, cases]

$defs:
  positive: {type: number, exclusiveMinimum: 0}
  fraction: {type: number, minimum: 0, maximum: 1}
  telescope:
    type: object
    additionalProperties: false
    required: [kind, aperture_diameter_m, exit_pupil_diameter_m]
    properties:
      kind: {type: string, enum: [SID, AT, UT], description: "photon collector type"}
      aperture_diameter_m: {type: number, exclusiveMinimum: 0, maximum: 10,
                            description: "effective entrance aperture diameter on sky [m]"}
      central_obscuration_ratio: {type: number, minimum: 0, maximum: 0.5, default: 0.0,
                                  description: "central obscuration diameter / aperture diameter"}
      exit_pupil_diameter_m: {type: number, exclusiveMinimum: 0, maximum: 0.1,
                              description: "diameter of the exit pupil in the beam-combination lab [m]"}
      pupil_grid_points: {type: integer, minimum: 16, maximum: 1024, default: 128,
                          description: "samples across the exit-pupil grid"}
      fast_tiptilt: {type: boolean, default: false, description: "fast tip/tilt loop available (not on SID)"}
      optics:
        type: object
        additionalProperties: false
        default: {}
        description: ray-traced optical train (imod.optics; BeamWarrior's role)
        properties:
          prescription: {type: string, default: "",
                         description: "optical-train file; empty = data/optics/<kind>.yaml"}
          wavelength_m: {type: number, minimum: 3.0e-7, maximum: 2.0e-5, default: 2.2e-6,
                         description: "band-centre wavelength of the OPD phase and coating indices [m]"}
          traced_field: {type: boolean, default: true,
                         description: "pupil_field.nc ray traced (true) or the analytic flat-top (SID only)"}
          rays_across: {type: integer, minimum: 8, maximum: 1024, default: 116,
                        description: "rays across the entrance pupil for the LOM (116 gives >= 1e4 rays)"}
          zernike_terms: {type: integer, minimum: 3, maximum: 37, default: 37,
                          description: "Noll Zernike terms in the beam state"}
          translation_step_m: {type: number, exclusiveMinimum: 0, maximum: 1.0e-3, default: 1.0e-6,
                               description: "finite-difference step of the rigid-body translations [m]"}
          rotation_step_rad: {type: number, exclusiveMinimum: 0, maximum: 1.0e-3, default: 1.0e-7,
                              description: "finite-difference step of the rigid-body rotations [rad]"}
          linearity_tolerance: {type: number, exclusiveMinimum: 0, maximum: 1, default: 0.1,
                                description: "relative linear-prediction error that bounds the linearity range"}
      structure: {$ref: "#/$defs/structure"}
      vibration:
        type: object
        additionalProperties: false
        default: {}
        description: "narrow-band mirror vibration lines (imod.structure.vibration), applied as mirror-normal motions
                      through the LOM in the integrated model (telescopes with a LOM only)"
        properties:
          enabled: {type: boolean, default: false, description: "apply the vibration lines of the table"}
          table: {type: string, default: data/vibration/UT_vibration_lines.csv,
                  description: "line table (telescope,mirror,axis,frequency_hz,width_hz,opd_rms_nm,drift_hz,...),
                                every row with its source"}
          telescope_id: {type: string, default: station,
                         description: "table telescope of each arm: station (U1 -> UT1 .. U4 -> UT4) or UT1..UT4"}
          mirrors:
            type: array
            items: {type: string, enum: [M1, M2, M3, M4, M5, M6, M7]}
            default: [M1, M2, M3, M4, M5, M6, M7]
            description: "mirrors whose single-mirror rows are applied (MANHATTAN II instruments M1-M7)"
          min_frequency_hz: {type: number, minimum: 0, maximum: 1000, default: 10.0,
                             description: "lines below this frequency are dropped [Hz] (table: < 10 Hz is
                                           accelerometer-noise and 2.5 Hz high-pass dominated)"}
          drift_hz: {type: number, minimum: 0, maximum: 10, default: 0.0,
                     description: "rms frequency wander of lines without a drift_hz value [Hz]; 0 because the
                                   tabulated widths already hold one month of wander (table assumption A2: 0.5)"}
          drift_time_s: {type: number, exclusiveMinimum: 0, maximum: 10000, default: 10.0,
                         description: "correlation time of the frequency wander [s] (assumption)"}
          seed: {type: integer, minimum: 0, maximum: 4294967295, default: 31, description: "seed of the line series (arm a: seed + 1000 a)"}
  beam_section:
    type: object
    additionalProperties: false
    description: beam cross-section and material of a member family (imod.structure.beam.Section)
    properties:
      shape: {type: string, enum: [tube, rectangle], default: tube, description: "cross-section shape"}
      outer_diameter_m: {type: number, exclusiveMinimum: 0, maximum: 20, description: "tube outer diameter [m]"}
      wall_m: {type: number, exclusiveMinimum: 0, maximum: 10, description: "tube wall thickness [m]"}
      width_m: {type: number, exclusiveMinimum: 0, maximum: 20, description: "rectangle width (local y) [m]"}
      height_m: {type: number, exclusiveMinimum: 0, maximum: 20, description: "rectangle height (local z) [m]"}
      youngs_modulus_pa: {type: number, exclusiveMinimum: 0, maximum: 1.0e+13, default: 2.1e+11,
                          description: "Young's modulus [Pa] (default structural steel)"}
      density_kg_m3: {type: number, exclusiveMinimum: 0, maximum: 30000, default: 7850.0,
                      description: "material density [kg/m3] (default steel)"}
      poisson: {type: number, minimum: 0, maximum: 0.5, default: 0.3, description: "Poisson ratio"}
  structure:
    type: object
    additionalProperties: false
    description: >
      structural model of the telescope type (imod.structure, the paper's SMI): parametric FE frame written
      as a Matrix Market export, modal import, state-space plant and its reduction; or an external FE model
      (fem.file) in place of the parametric frame. Exactly one of model and fem (checked at planning).
    required: [tables, wind_load_cases]
    properties:
      fem:
        type: object
        additionalProperties: false
        required: [file]
        description: >-
          external FE model read by the modal stage instead of the parametric frame (imod.structure.external);
          node ids of the tables must exist in it. SI units (m, kg, s; N/m, N m/rad)
        properties:
          file: {type: string, minLength: 1, description: "the FE file (Matrix Market: the K file <prefix>.K.mtx of the set)"}
          format: {type: string, enum: [uff, ansys_rst, matrix_market, netcdf],
                   description: "file format; absent: from the extension (.uff/.unv, .rst, .mtx, .nc)"}
          units: {type: string, enum: [SI], default: SI,
                  description: "units of the file (SI only; a UFF 164 units dataset or node coordinates that disagree are refused)"}
          mode_count: {type: integer, minimum: 1,
                       description: "modes the file holds (required for files with modes: uff, ansys_rst, netcdf)"}
          mass_matrix: {type: string, default: "",
                        description: "Matrix Market mass matrix <prefix>.M.mtx (with <prefix>.dofs.csv) for file modes: normalisation check, participation factors"}
          groups: {type: string, default: "", description: "JSON of named node lists (node groups) of the FE model; empty: none or from the file"}
      model:
        type: object
        additionalProperties: false
        description: parametric 3-D frame + lumped-mass telescope (imod.structure.telescope); lengths [m], masses [kg]
        required: [altitude_axis_height_m, pier_radius_m, pier_height_m, platform_height_m, fork_half_width_m,
                   centerpiece_radius_m, m1_diameter_m, m1_radius_of_curvature_m, m1_below_axis_m, m1_cell_depth_m,
                   m3_above_m1_m, m3_radius_m, top_ring_radius_m, top_ring_above_m1_m, m2_above_m1_m,
                   m2_diameter_m, m1_mass_kg, m1_cell_mass_kg, m2_mass_kg, m2_unit_mass_kg, m3_mass_kg,
                   centerpiece_mass_kg, top_ring_mass_kg, fork_mass_kg, azimuth_mass_kg, sections]
        properties:
          elements_per_member: {type: integer, minimum: 2, maximum: 64, default: 10,
                                description: "beam elements per truss/frame member (mesh density)"}
          azimuth_nodes: {type: integer, minimum: 6, maximum: 128, default: 16,
                          description: "nodes around the pier / azimuth rings"}
          ring_nodes: {type: integer, minimum: 4, maximum: 64, default: 8,
                       description: "nodes around the centerpiece and top ring (Serrurier bays)"}
          m1_rings: {type: integer, minimum: 1, maximum: 40, default: 8, description: "rings of M1 surface nodes"}
          m1_nodes_per_ring: {type: integer, minimum: 6, maximum: 512, default: 64,
                              description: "nodes on the outer M1 ring (inner rings proportionally fewer)"}
          altitude_axis_height_m: {type: number, exclusiveMinimum: 0, maximum: 50, description: "altitude-axis height above ground [m]"}
          pier_radius_m: {type: number, exclusiveMinimum: 0, maximum: 30, description: "pier / azimuth track radius [m]"}
          pier_height_m: {type: number, exclusiveMinimum: 0, maximum: 30, description: "pier height [m]"}
          platform_height_m: {type: number, exclusiveMinimum: 0, maximum: 30, description: "azimuth platform height [m]"}
          fork_half_width_m: {type: number, exclusiveMinimum: 0, maximum: 30, description: "altitude bearing distance from the azimuth axis [m]"}
          centerpiece_radius_m: {type: number, exclusiveMinimum: 0, maximum: 30, description: "centerpiece ring radius [m]"}
          m1_diameter_m: {type: number, exclusiveMinimum: 0, maximum: 50, description: "M1 diameter [m]"}
          m1_radius_of_curvature_m: {type: number, exclusiveMinimum: 0, maximum: 1000, description: "M1 vertex radius of curvature [m]"}
          m1_below_axis_m: {type: number, minimum: 0, maximum: 30, description: "M1 vertex below the altitude axis along the tube [m]"}
          m1_cell_depth_m: {type: number, exclusiveMinimum: 0, maximum: 10, description: "M1 cell grid below the M1 surface [m]"}
          m3_above_m1_m: {type: number, exclusiveMinimum: 0, maximum: 30, description: "M3 centre above the M1 vertex along the tube [m]"}
          m3_radius_m: {type: number, exclusiveMinimum: 0, maximum: 5, description: "radius of the M3 surface nodes [m]"}
          top_ring_radius_m: {type: number, exclusiveMinimum: 0, maximum: 30, description: "top ring radius [m]"}
          top_ring_above_m1_m: {type: number, exclusiveMinimum: 0, maximum: 100, description: "top ring above the M1 vertex [m]"}
          m2_above_m1_m: {type: number, exclusiveMinimum: 0, maximum: 100, description: "M2 vertex above the M1 vertex [m]"}
          m2_diameter_m: {type: number, exclusiveMinimum: 0, maximum: 10, description: "M2 diameter [m]"}
          m1_mass_kg: {type: number, exclusiveMinimum: 0, maximum: 1.0e+6, description: "M1 mass [kg]"}
          m1_cell_mass_kg: {type: number, minimum: 0, maximum: 1.0e+7, description: "lumped M1 cell mass (actuators, equipment) [kg]"}
          m2_mass_kg: {type: number, exclusiveMinimum: 0, maximum: 1.0e+5, description: "M2 mirror mass [kg]"}
          m2_unit_mass_kg: {type: number, minimum: 0, maximum: 1.0e+6, description: "M2 unit (hexapod, housing) mass on the hub [kg]"}
          m3_mass_kg: {type: number, exclusiveMinimum: 0, maximum: 1.0e+5, description: "M3 mirror and mount mass [kg]"}
          centerpiece_mass_kg: {type: number, minimum: 0, maximum: 1.0e+7, description: "lumped centerpiece mass [kg]"}
          top_ring_mass_kg: {type: number, minimum: 0, maximum: 1.0e+6, description: "lumped top ring mass [kg]"}
          fork_mass_kg: {type: number, minimum: 0, maximum: 1.0e+7, description: "lumped fork + bearings mass [kg]"}
          azimuth_mass_kg: {type: number, minimum: 0, maximum: 1.0e+7, description: "lumped azimuth platform mass [kg]"}
          sections:
            type: object
            description: member families (pier, azimuth, fork, centerpiece, m1_cell, m1_glass, m1_support, m3_tower, serrurier, top_ring, spider)
            required: [pier, azimuth, fork, centerpiece, m1_cell, m1_glass, m1_support, m3_tower, serrurier, top_ring, spider]
            additionalProperties: {$ref: "#/$defs/beam_section"}
      altitude_deg: {type: number, minimum: 0, maximum: 90, default: 50.0, description: "tube altitude angle [deg] (paper Fig. 7: 50)"}
      fem_format: {type: string, enum: [matrix_market], default: matrix_market,
                   description: "format of the FE export written and imported by the pipeline"}
      n_modes: {type: integer, minimum: 1, maximum: 5000, default: 300, description: "modes imported into the full plant"}
      damping_ratio: {type: number, exclusiveMinimum: 0, maximum: 0.5, default: 0.02, description: "modal damping ratio zeta"}
      sample_rate_hz: {type: number, exclusiveMinimum: 0, maximum: 100000, default: 4000.0,
                       description: "sampling rate of the zero-order-hold discrete plant [Hz]"}
      tables:
        type: object
        additionalProperties: false
        required: [loads, mirrors]
        description: I/O definition tables (CSV, formats in imod.structure.smi)
        properties:
          loads: {type: string, description: "load sets P_L (load_set,node_id,dof,weight)"}
          mirrors: {type: string, description: "mirror surface nodes for the best-fit rigid-body outputs (mirror,node_id,weight)"}
          virtual_nodes: {type: string, default: "", description: "RBE3-like virtual nodes (virtual_node,node_id,weight)"}
          outputs: {type: string, default: "", description: "extra outputs (output,source,dof)"}
      wind_load_cases:
        type: object
        minProperties: 1
        description: per wind load case (names = load sets of the loads table) the drag parameters
        additionalProperties:
          type: object
          additionalProperties: false
          required: [drag_coefficient, area_m2]
          properties:
            drag_coefficient: {type: number, exclusiveMinimum: 0, maximum: 5, description: "drag coefficient C_d"}
            area_m2: {type: number, exclusiveMinimum: 0, maximum: 10000, description: "effective area normal to the wind [m2]"}
            mean_speed_m_s: {type: number, exclusiveMinimum: 0, maximum: 100, description: "overrides wind.mean_speed_m_s [m/s]"}
            turbulence_intensity: {type: number, exclusiveMinimum: 0, maximum: 2, description: "overrides wind.turbulence_intensity"}
            length_scale_m: {type: number, exclusiveMinimum: 0, maximum: 10000, description: "overrides wind.length_scale_m [m]"}
      reduction:
        type: object
        additionalProperties: false
        default: {}
        description: model reduction steps (imod.structure.reduction), each recorded in plant_reduced.nc
        properties:
          remove_modes: {type: array, items: {type: integer, minimum: 1}, default: [], description: "1-based modes removed manually"}
          max_frequency_hz: {type: [number, "null"], exclusiveMinimum: 0, default: null, description: "drop modes above [Hz]; null = keep"}
          effective_mass_target: {type: [number, "null"], exclusiveMinimum: 0, maximum: 1, default: null,
                                  description: "keep the lowest modes until this cumulative effective-mass fraction in x, y, z; null = off"}
          balanced_truncation: {type: boolean, default: true, description: "balanced truncation of the elastic part"}
          order: {type: [integer, "null"], minimum: 1, default: null, description: "kept elastic states; null = from error_bound_relative"}
          error_bound_relative: {type: number, exclusiveMinimum: 0, maximum: 1, default: 0.01,
                                 description: "truncate while 2 sum(sigma_truncated) <= this x sigma_1"}
          dc_correction: {type: boolean, default: true, description: "singular-perturbation (static gain kept) instead of plain truncation"}
          rigid_frequency_hz: {type: number, exclusiveMinimum: 0, maximum: 1, default: 0.001,
                               description: "modes below this are rigid-body/integrator modes, split off and kept [Hz]"}
          check_max_frequency_hz: {type: [number, "null"], exclusiveMinimum: 0, default: null,
                                   description: "upper end of the quality-check frequency grid; null = 1.5 x highest mode [Hz]"}
          bode_channels:
            type: array
            default: []
            description: "[input, output] pairs plotted full vs reduced"
            items: {type: array, items: {type: string}, minItems: 2, maxItems: 2}
          psd_outputs: {type: array, items: {type: string}, default: [], description: "outputs in the PSD comparison figures"}
  case:
    type: object
    description: partial config deep-merged over the base

properties:
  telescopes:
    type: object
    description: telescope types by name (SID now; AT and UT come with the structure and optics stages)
    minProperties: 1
    propertyNames: {pattern: "^[A-Za-z0-9_]+$"}
    additionalProperties: {$ref: "#/$defs/telescope"}

  array:
    type: object
    additionalProperties: false
    required: [station_table, arms]
    properties:
      station_table: {type: string, description: "CSV of station E/N/U coordinates (data/vlti_stations.csv)"}
      latitude_deg: {type: number, minimum: -90, maximum: 90, default: -24.62794830,
                     description: "array-centre latitude [deg] (ESO VisCalc)"}
      longitude_deg: {type: number, minimum: -180, maximum: 180, default: -70.40479659,
                      description: "array-centre longitude [deg], east positive (ESO VisCalc)"}
      altitude_m: {type: number, minimum: 0, maximum: 6000, default: 2635.0,
                   description: "platform altitude [m]"}
      arms:
        type: array
        minItems: 1
        maxItems: 8
        description: >-
          interferometer arms (one to eight), each a station and a telescope type; two or more arms form
          baselines (fringe tracking, VINCI, FITS, DRS); a single arm runs only the per-arm subsystem of the
          integrated model (structure, optics, fast tip/tilt, lateral pupil of one telescope: closed_loop.nc and
          integrated_report.html, no fringe tracking, VINCI, FITS or DRS) and needs control.model integrated (or
          auto with a telescope type that has a structure)
        items:
          type: object
          additionalProperties: false
          required: [station, telescope]
          properties:
            station: {type: string, description: "station name from the station table"}
            telescope: {type: string, description: "key under `telescopes`"}

  source:
    type: object
    additionalProperties: false
    required: [name, ra_deg, dec_deg, magnitude_k, magnitude_h]
    properties:
      name: {type: string, minLength: 1, maxLength: 35, pattern: "^[!-~]([ -~]*[!-~])?$",
             description: "target name: printable ASCII, no leading/trailing blank, <= 35 characters (FITS OBJECT and HIERARCH ESO OBS TARG NAME card; a quote counts twice)"}
      ra_deg: {type: number, minimum: 0, maximum: 360, description: "right ascension J2000 [deg]"}
      dec_deg: {type: number, minimum: -90, maximum: 90, description: "declination J2000 [deg]"}
      magnitude_k: {type: number, minimum: -10, maximum: 20, description: "apparent K magnitude"}
      magnitude_h: {type: number, minimum: -10, maximum: 20, description: "apparent H magnitude (fringe sensor)"}
      magnitude_v: {type: [number, "null"], minimum: -10, maximum: 25, default: null,
                    description: "apparent V magnitude (tip/tilt sensor); null: the H magnitude is used"}
      uniform_disk_diameter_mas: {type: number, minimum: 0, maximum: 100, default: 0.0,
                                  description: "uniform-disk angular diameter [mas]; 0 = point source"}

  observation:
    type: object
    additionalProperties: false
    required: [date_obs]
    properties:
      date_obs: {type: string, pattern: "^[0-9]{4}-[0-9]{2}-[0-9]{2}T[0-9]{2}:[0-9]{2}:[0-9]{2}(\\.[0-9]+)?$",
                 description: "UTC start of the batch, ISO 8601"}

  atmosphere:
    type: object
    additionalProperties: false
    required: [r0_m, r0_wavelength_m, wind_speed_m_s, seed]
    properties:
      r0_m: {type: number, exclusiveMinimum: 0, maximum: 100, description: "Fried parameter [m] at r0_wavelength_m"}
      r0_wavelength_m: {type: number, exclusiveMinimum: 0, maximum: 2.0e-5, description: "wavelength of r0 [m]"}
      wind_speed_m_s: {type: number, exclusiveMinimum: 0, maximum: 100,
                       description: "turbulence-weighted mean wind speed (Taylor frozen flow) [m/s]"}
      wind_azimuth_deg: {type: number, minimum: -360, maximum: 360, default: 45.0,
                         description: "direction the wind blows toward, from North through East [deg]"}
      outer_scale_m: {type: [number, "null"], exclusiveMinimum: 0, default: null,
                      description: "von Karman outer scale L0 [m]; null = Kolmogorov (L0 -> infinity)"}
      min_series_duration_s: {type: number, exclusiveMinimum: 0, maximum: 100000, default: 60.0,
                              description: "length of the periodic synthetic series cut into scans [s]"}
      seed: {type: integer, minimum: 0, maximum: 4294967295, description: "random seed of the atmospheric realisation (unsigned 32 bit)"}
      phase_screen:
        type: object
        additionalProperties: false
        default: {}
        description: "moving von Karman phase screens per aperture -> higher-order Zernike series (integrated model)"
        properties:
          max_noll: {type: integer, minimum: 4, maximum: 66, default: 37,
                     description: "highest Noll index of the higher-order modes Z4..Z<max_noll>"}
          pupil_points: {type: integer, minimum: 16, maximum: 256, default: 64,
                         description: "screen samples across the aperture (shift step D/pupil_points)"}

  control:
    type: object
    additionalProperties: false
    required: [simulation_rate_hz, fringe_tracking]
    properties:
      simulation_rate_hz: {type: number, exclusiveMinimum: 0, maximum: 100000, default: 4000.0,
                           description: "base rate of the dynamic simulation [Hz]"}
      warmup_s: {type: number, minimum: 0, maximum: 100, default: 1.0,
                 description: "simulated time before the first scan (loop settling) [s]"}
      fringe_tracking: {type: boolean, description: "close the FINITO/OPDC/DL fringe-tracking loop"}
      reference_arm: {type: integer, minimum: 0, maximum: 7, default: 1,
                      description: "arm whose delay line stays on its model (star topology)"}
      model: {type: string, enum: [auto, piston, integrated], default: auto,
              description: "auto: the integrated model (structure, optics, tip/tilt, lateral pupil, FT) when an
                            arm's telescope has a structure model, else the piston-only fringe-tracking loop"}
      tiptilt:
        type: object
        additionalProperties: false
        default: {}
        description: "fast tip/tilt loop of telescopes with fast_tiptilt (UT: M2, AT: M6), sensing at the Coude focus"
        properties:
          sensor_rate_hz: {type: number, exclusiveMinimum: 0, maximum: 100000, default: 1000.0,
                           description: "tip/tilt sensor and controller rate [Hz]"}
          latency_samples: {type: integer, minimum: 1, maximum: 20, default: 1,
                            description: "command applied latency_samples sensor periods after its measurement"}
          gain: {type: number, minimum: 0, maximum: 2, default: 0.35,
                 description: "integrator gain per sample (0 = loop open)"}
          actuator_frequency_hz: {type: number, exclusiveMinimum: 0, maximum: 50000, default: 200.0,
                                  description: "natural frequency of the tip/tilt mirror mechanism [Hz]"}
          actuator_damping: {type: number, exclusiveMinimum: 0, maximum: 10, default: 0.7,
                             description: "damping ratio of the tip/tilt mechanism"}
          wavelength_m: {type: number, exclusiveMinimum: 0, maximum: 1.0e-5, default: 0.55e-6,
                         description: "tip/tilt sensor wavelength (visible, V band) [m]"}
          bandwidth_m: {type: number, exclusiveMinimum: 0, maximum: 1.0e-5, default: 0.09e-6,
                        description: "tip/tilt sensor bandwidth [m]"}
          throughput: {type: number, exclusiveMinimum: 0, maximum: 1, default: 0.1,
                       description: "sky-to-detector transmission of the tip/tilt sensor incl. QE"}
          noise: {type: boolean, default: true, description: "photon-noise centroid error on the measurement"}
          sensor: {type: string, enum: [centroid, zernike], default: centroid,
                   description: "what the sensor measures: centroid = image centroid (G-tilt, mean wavefront slope
                                 over the pupil: quad cell / imager), zernike = the Z-tilt a2, a3 (idealised)"}
      lateral_pupil:
        type: object
        additionalProperties: false
        default: {}
        description: "lateral pupil loop: (dv, dw) sensed in the laboratory, acting on M10"
        properties:
          sensor_rate_hz: {type: number, exclusiveMinimum: 0, maximum: 100000, default: 10.0,
                           description: "pupil sensor rate [Hz]"}
          latency_samples: {type: integer, minimum: 1, maximum: 20, default: 1,
                            description: "command latency [sensor periods]"}
          gain: {type: number, minimum: 0, maximum: 2, default: 0.0,
                 description: "integrator gain per sample; 0 by default (no lateral pupil control at the VLTI)"}
      scan_modulation:
        type: object
        additionalProperties: false
        default: {}
        description: "optional OPD scan modulation (sawtooth) commanded on one arm's delay line, fed forward and
                      used as the OPD controller's set-point (off with peak_to_valley_m = 0)"
        properties:
          arm: {type: integer, minimum: 0, maximum: 7, default: 0, description: "arm whose delay line scans"}
          peak_to_valley_m: {type: number, minimum: 0, maximum: 0.01, default: 0.0,
                             description: "sawtooth OPD peak-to-valley [m]; 0 = no modulation"}
          period_s: {type: number, exclusiveMinimum: 0, maximum: 1000, default: 1.0,
                     description: "sawtooth period [s]"}
      vibration_feedforward:
        type: object
        additionalProperties: false
        default: {}
        description: "accelerometer feed-forward of the mirror vibrations to the delay line, as MANHATTAN II
                      (imod.integrated.feedforward; integrated model only)"
        properties:
          enabled: {type: boolean, default: false, description: "feed the estimated OPD forward to the delay line"}
          mirrors:
            type: array
            items: {type: string, enum: [M1, M2, M3, M4, M5, M6, M7]}
            default: [M1, M2, M3]
            description: "instrumented mirrors (MANHATTAN feed-forward on M1-M3, Di Lieto et al. 2007)"
          high_pass_hz: {type: number, exclusiveMinimum: 0, maximum: 100, default: 2.5,
                         description: "corner of the 2nd-order high-pass of the double integration [Hz] (MNII
                                       analogue chain, VLT-MAN-ESO-15400-4234 via MN2_filter_TF.py)"}
          noise_m_s2_rthz: {type: number, minimum: 0, maximum: 1.0, default: 3.0e-6,
                            description: "white acceleration noise per mirror [m s-2 Hz-1/2] (assumption: a seismic
                                          piezo accelerometer, ~0.3 ug/rtHz)"}
          latency_s: {type: number, minimum: 0, maximum: 0.1, default: 1.0e-3,
                      description: "delay from acceleration to delay-line command [s] (assumption)"}
          gain: {type: number, minimum: 0, maximum: 2, default: 1.0, description: "feed-forward gain"}
          seed: {type: integer, minimum: 0, maximum: 4294967295, default: 41, description: "seed of the accelerometer noise"}
      acquisition: {type: boolean, default: true,
                    description: "pre-position the DLs on the white-light fringe before closing the loop"}
      seed: {type: integer, minimum: 0, maximum: 4294967295, default: 2, description: "seed of the fringe-sensor noise"}
      delay_line:
        type: object
        additionalProperties: false
        default: {}
        properties:
          piezo_frequency_hz: {type: number, exclusiveMinimum: 0, maximum: 10000, default: 300.0,
                               description: "piezo fine-stage natural frequency [Hz] (assumption)"}
          piezo_damping: {type: number, exclusiveMinimum: 0, maximum: 2, default: 0.7,
                          description: "piezo damping ratio (assumption)"}
          carriage_bandwidth_hz: {type: number, exclusiveMinimum: 0, maximum: 100, default: 2.0,
                                  description: "carriage offload bandwidth [Hz] (assumption)"}
      fringe_sensor:
        type: object
        additionalProperties: false
        default: {}
        properties:
          wavelength_m: {type: number, exclusiveMinimum: 0, maximum: 1.0e-5, default: 1.65e-6,
                         description: "FINITO central wavelength, H band [m]"}
          bandwidth_m: {type: number, exclusiveMinimum: 0, maximum: 1.0e-5, default: 0.30e-6,
                        description: "FINITO spectral bandwidth [m]"}
          sample_rate_hz: {type: number, exclusiveMinimum: 0, maximum: 100000, default: 1000.0,
                           description: "FINITO sampling rate [Hz]"}
          latency_samples: {type: integer, minimum: 0, maximum: 20, default: 1,
                            description: "pure delay of the measurement [sensor samples]"}
          throughput: {type: number, exclusiveMinimum: 0, maximum: 1, default: 0.02,
                       description: "sky-to-detector transmission of the FSU path incl. QE, without the fibre
                         injection (single_mode_coupling) (assumption)"}
          visibility: {type: number, exclusiveMinimum: 0, maximum: 1, default: 0.8,
                       description: "instrumental fringe contrast of the FSU (assumption)"}
          read_noise_e: {type: number, minimum: 0, maximum: 1000, default: 10.0,
                         description: "detector read noise per pixel [e-] (assumption)"}
          lock_threshold_snr: {type: number, minimum: 0, maximum: 100, default: 2.0,
                               description: "fringe S/N per sample (zero OPD, from the flux) below which the loop
                                 loses lock; 0 = always locked. [assumption] 2 = 0.5 rad phase-noise rms, where a
                                 phase sensor starts slipping fringes (the FINITO lock logic is not public)"}
          relock_time_s: {type: number, minimum: 0, maximum: 10, default: 0.02,
                          description: "time with the S/N back above the threshold before the loop re-locks [s]
                            [assumption: 20 sensor samples]; no fringe search is modelled"}
          single_mode_coupling: {type: boolean, default: true,
                                 description: "feed the FSU with each arm's H-band single-mode fibre coupling per
                                   sample (false: full-aperture flux, coupling 1)"}
          coupling_grid_points: {type: integer, minimum: 16, maximum: 256, default: 48,
                                 description: "pupil pixels across for the FSU coupling overlap integral with
                                   coupling_quadrature grid (48: < 1 % from 96 for Z2-Z37,
                                   tests/unit/test_control_injection.py)"}
          coupling_quadrature: {type: string, enum: [polar, grid], default: polar,
                                description: "rule of the FSU coupling overlap integral of integrated cases: polar
                                  (12 x 36 Gauss-Legendre x midpoint nodes on the annulus, within 1.5e-3 of the
                                  converged coupling, 4x fewer nodes than the grid) or grid (coupling_grid_points
                                  pixels, within 6e-3; docs/physics.md section 5, issue 17). A beam with a
                                  phase-screen residual beyond max_noll always uses the grid (the polar nodes do
                                  not resolve the residual: ~16 % vs ~3 % mean error)"}
      controller:
        type: object
        additionalProperties: false
        default: {}
        properties:
          kind: {type: string, enum: [I, PI], default: PI, description: "OPD controller law (velocity-form PI)"}
          integral_gain: {type: number, exclusiveMinimum: 0, maximum: 2, default: 0.25,
                          description: "integral gain per sensor sample (dimensionless)"}
          proportional_gain: {type: number, minimum: 0, maximum: 2, default: 0.10,
                              description: "proportional gain (dimensionless)"}

  vinci:
    type: object
    additionalProperties: false
    required: [frame_rate_hz, frames_per_scan, n_scans, scan_opd_peak_to_valley_m]
    properties:
      beam1_arm: {type: integer, minimum: 0, maximum: 7, default: 0, description: "arm feeding VINCI beam A"}
      beam2_arm: {type: integer, minimum: 0, maximum: 7, default: 1, description: "arm feeding VINCI beam B"}
      modulation_arm: {type: integer, minimum: 0, maximum: 7, default: 0,
                       description: "arm carrying the sawtooth OPD scan (LOCALOPD)"}
      frame_rate_hz: {type: number, exclusiveMinimum: 0, maximum: 100000, description: "frame rate [Hz]"}
      frames_per_scan: {type: integer, minimum: 16, maximum: 65536, description: "frames per scan"}
      n_scans: {type: integer, minimum: 1, maximum: 10000, description: "scans per batch"}
      scan_opd_peak_to_valley_m: {type: number, exclusiveMinimum: 0, maximum: 0.01,
                                  description: "sawtooth OPD excursion per scan [m]"}
      band_min_m: {type: number, exclusiveMinimum: 0, maximum: 2.0e-5, default: 2.0e-6,
                   description: "short edge of the K filter [m]"}
      band_max_m: {type: number, exclusiveMinimum: 0, maximum: 2.0e-5, default: 2.4e-6,
                   description: "long edge of the K filter [m]"}
      n_channels: {type: integer, minimum: 64, maximum: 4096, default: 96,
                   description: "spectral channels of the polychromatic sum (>= 64)"}
      n_coupling_wavelengths: {type: integer, minimum: 2, maximum: 64, default: 5,
                               description: "wavelength nodes at which the fiber coupling is computed"}
      fiber_focal_length_m: {type: number, exclusiveMinimum: 0, maximum: 1, default: 0.0468,
                             description: "focal length of the fiber injection optics [m] (paper)"}
      fiber_mode_field_radius_m: {type: number, exclusiveMinimum: 0, maximum: 1.0e-4, default: 4.1e-6,
                                  description: "LP01 mode-field radius in the fiber [m] (paper)"}
      photometric_fraction: {type: number, minimum: 0.01, maximum: 0.99, default: 0.3,
                             description: "fraction of each beam tapped to PA/PB by the Y couplers (assumption)"}
      coupler_split: {type: number, minimum: 0.01, maximum: 0.99, default: 0.5,
                      description: "power fraction of the X coupler sent to I1"}
      throughput: {type: number, exclusiveMinimum: 0, maximum: 1, default: 0.05,
                   description: "sky-to-fiber-input transmission in K (assumption)"}
      quantum_efficiency: {type: number, exclusiveMinimum: 0, maximum: 1, default: 0.6,
                           description: "detector quantum efficiency (assumption)"}
      read_noise_e: {type: number, minimum: 0, maximum: 1000, default: 15.0,
                     description: "read noise per pixel and frame [e-] (assumption)"}
      gain_e_per_adu: {type: number, exclusiveMinimum: 0, maximum: 1000, default: 4.0,
                       description: "detector conversion gain [e-/adu] (assumption)"}
      photon_noise: {type: boolean, default: true, description: "draw Poisson photon noise"}
      seed: {type: integer, minimum: 0, maximum: 4294967295, default: 3, description: "seed of the detector noise"}

  drs:
    type: object
    additionalProperties: false
    default: {}
    properties:
      wavelength_m: {type: number, exclusiveMinimum: 0, maximum: 2.0e-5, default: 2.2e-6,
                     description: "effective wavelength of the band [m]"}
      band_min_m: {type: number, exclusiveMinimum: 0, maximum: 2.0e-5, default: 2.0e-6,
                   description: "short edge of the filter band used for the fringe band [m]"}
      band_max_m: {type: number, exclusiveMinimum: 0, maximum: 2.0e-5, default: 2.4e-6,
                   description: "long edge of the filter band [m]"}
      photometry_cutoff_hz: {type: number, exclusiveMinimum: 0, maximum: 10000, default: 30.0,
                             description: "low-pass cut-off applied to PA/PB before normalisation [Hz]"}
      min_photometry_sigma: {type: number, minimum: 0, maximum: 1000, default: 5.0,
                             description: "reject scans whose filtered photometry falls below k sigma"}
      max_frequency_offset: {type: number, exclusiveMinimum: 0, maximum: 1, default: 0.2,
                             description: "reject scans whose fringe-peak frequency departs by more than this fraction"}
      bootstrap_samples: {type: integer, minimum: 10, maximum: 100000, default: 1000,
                          description: "bootstrap resamples of the batch"}
      seed: {type: integer, minimum: 0, maximum: 4294967295, default: 4, description: "bootstrap seed"}
      band_shape: {type: string, enum: [flat_wavelength, flat_wavenumber], default: flat_wavelength,
                   description: "spectral density assumed by the mu2 normalisation: photon density flat per unit wavelength (S ~ 1/sigma^2, as imod.vinci simulates) or flat in wavenumber"}
      kappa_source: {type: string, enum: [auto, fit, calibration], default: auto,
                     description: "kappa matrix from single-beam frames (TARTYP A/B) of the raw file, a least-squares fit of the batch, or auto (calibration frames when present)"}
      bias_method: {type: string, enum: [fit, background], default: fit,
                    description: "noise bias of the power spectrum: a + b f fitted out of band per scan (pndrs), or the PSD of the sky frames (TARTYP S; detector noise only)"}
      wavelet: {type: boolean, default: true,
                description: "wavelet (complex Morlet CWT) fringe detection, piston-jump test and wavelet mu2"}
      max_phase_residual_rad: {type: number, exclusiveMinimum: 0, maximum: 3.2, default: 0.08,
                               description: "reject a scan whose wavelet ridge-phase residual exceeds this plus 3 x its noise expectation [rad]"}
      sigma_clip: {type: number, minimum: 0, maximum: 100, default: 4.0,
                   description: "iterative k-sigma clipping of per-scan mu2 (0 = off) [sigma]"}
      estimator: {type: string, enum: [fourier, wavelet], default: fourier,
                  description: "per-scan mu2 estimator averaged into the batch vis2"}
      calibrator:
        type: object
        additionalProperties: false
        description: "transfer-function calibrator (absent: the OIFITS holds uncalibrated mu2). Exactly one of case (another case of this run) or file (a raw VINCI file)"
        required: [uniform_disk_diameter_mas]
        oneOf:
          - required: [case]
          - required: [file]
        properties:
          case: {type: string, pattern: "^[A-Za-z0-9_]+$", description: "name of the calibrator case under `cases`"}
          file: {type: string, description: "raw VINCI file of the calibrator, relative to the working directory"}
          uniform_disk_diameter_mas: {type: number, minimum: 0, maximum: 100,
                                      description: "calibrator uniform-disk diameter [mas]"}
          uniform_disk_diameter_err_mas: {type: number, minimum: 0, maximum: 100, default: 0.0,
                                          description: "1-sigma uncertainty of the calibrator diameter [mas] (systematic error)"}

  report:
    type: object
    additionalProperties: false
    default: {}
    properties:
      title: {type: string, default: "VLTI integrated model"}
      scans_to_plot: {type: integer, minimum: 1, maximum: 50, default: 5,
                      description: "scans per batch in the Figure-8-style plot"}

  wind:
    type: object
    additionalProperties: false
    default: {}
    description: >
      site wind driving the telescope structures (imod.structure.loads): von Karman longitudinal
      turbulence at the telescope, quasi-steady drag per load case (areas and C_d under telescopes.<T>.structure)
    properties:
      air_density_kg_m3: {type: number, exclusiveMinimum: 0, maximum: 2, default: 0.91,
                          description: "air density at Paranal, 2635 m, 743 hPa, 283 K [kg/m3] (docs/physics.md §2.2)"}
      mean_speed_m_s: {type: number, exclusiveMinimum: 0, maximum: 60, default: 10.0,
                       description: "mean wind speed at the telescope inside the enclosure [m/s]"}
      turbulence_intensity: {type: number, exclusiveMinimum: 0, maximum: 2, default: 0.15,
                             description: "longitudinal turbulence intensity sigma_u / U"}
      length_scale_m: {type: number, exclusiveMinimum: 0, maximum: 10000, default: 5.0,
                       description: "longitudinal integral length scale L_u [m]"}
      admittance: {type: boolean, default: true, description: "apply the Vickery aerodynamic admittance"}
      seed: {type: integer, minimum: 0, maximum: 4294967295, default: 21, description: "seed of the wind-force series"}
  seismic:
    type: object
    additionalProperties: false
    default: {}
    description: ground-acceleration PSD applied as base excitation along x, y, z (imod.structure.loads)
    properties:
      model: {type: string, enum: [NLNM, NHNM, site], default: NHNM,
              description: "Peterson (1993) low/high noise model, or a user site table"}
      peterson_table: {type: string, default: data/structure/peterson_nlnm_nhnm.csv,
                       description: "Peterson coefficient table (model,period_from_s,a_db,b_db)"}
      site_table: {type: [string, "null"], default: null,
                   description: "site PSD table (frequency_hz,psd_m2_s4_hz) used when model = site"}
      psd_scale: {type: number, exclusiveMinimum: 0, maximum: 1.0e+6, default: 1.0,
                  description: "factor on the Peterson PSD"}
      rolloff_exponent: {type: number, minimum: 0, maximum: 20, default: 4.0,
                         description: "above the highest frequency of the table (Peterson: 10 Hz) the acceleration
                                       PSD falls as (f / f_max)^-n (assumption; never held flat)"}
      seed: {type: integer, minimum: 0, maximum: 4294967295, default: 22, description: "seed of the ground-acceleration series"}

  cases:
    type: object
    minProperties: 1
    propertyNames: {pattern: "^[A-Za-z0-9_]+$"}
    additionalProperties: {$ref: "#/$defs/case"}

  campaign:
    type: object
    additionalProperties: false
    required: [name]
    description: >
      A sweep over config keys (config/campaigns/<name>.yaml), expanded into named cases by imod.campaign;
      its cases replace `cases`. Outputs under results/campaigns/<name>/.
    properties:
      name: {type: string, pattern: "^[A-Za-z0-9_]+$", description: "campaign name (prefix of its case names)"}
      base: {type: string, description: "config file (relative to the working directory) replacing config/config.yaml's sections; the campaign file's own sections are merged over it"}
      set: {type: object, default: {}, description: "dotted config keys set for every case of the campaign"}
      grid:
        type: object
        default: {}
        description: >
          Cartesian product of axes: `dotted.key: [values]`, or `axis_name: {dotted.key: [values], ...}` whose
          keys move together (zipped, equal lengths)
        additionalProperties: {type: [array, object]}
      list:
        type: array
        default: []
        description: "explicit cases `{name: optional, dotted.key: value, ...}`, crossed with the grid"
        items: {type: object}
      labels:
        type: object
        default: {}
        description: "short label of a grid key or axis in case names (default: the key's last component)"
        additionalProperties: {type: string, pattern: "^[A-Za-z0-9_]+$"}
      replicates: {type: integer, minimum: 1, maximum: 1000, default: 1,
                   description: "Monte-Carlo replicates per condition; replicate r adds r to every seed in seed_keys"}
      seed_keys:
        type: array
        default: [atmosphere.seed, control.seed, vinci.seed]
        items: {type: string}
        description: "dotted seed keys offset by the replicate index"
      max_cases: {type: integer, minimum: 1, maximum: 100000, default: 2000,
                  description: "most cases the campaign may expand to (grid points x list entries x replicates),
                                counted before expanding; raise it explicitly for a larger campaign [cases].
                                Planning (snakemake -n) costs ~11 ms and ~0.14 MB per case, 98 % of it in
                                Snakemake's DAG of 6 jobs per case: 2000 cases 26 s and 0.53 GB, 10^4 2 min and
                                1.5 GB (measured); with campaign.chain (one job per condition) ~2000
                                single-replicate cases planned in 18 s instead of 22 s (measured, issue 17)"}
      chain:
        type: boolean
        default: true
        description: >
          true: one job per condition runs the per-case stages (array_geometry, disturbances, closed_loop, vinci,
          vinci_fits, drs) of its replicates in sequence in one process (rule case_chain, wildcard condition; the same
          stage scripts, the same artefacts, logs and benchmark files); false: one job per stage and case (a DRS-only
          change then reruns only the DRS). Measured on 2 cores, magnitude_seeing (120 cases): see README, "Campaigns"
      max_name_length: {type: integer, minimum: 24, maximum: 200, default: 80,
                        description: "longer case names are cut and suffixed with a hash of the assignment"}
      report:
        type: object
        additionalProperties: false
        default: {}
        properties:
          magnitude_key: {type: string, default: source.magnitude_k,
                          description: "dotted key on the x axis of the magnitude figures"}
          reference_wavelength_m: {type: number, exclusiveMinimum: 0, maximum: 2.0e-5, default: 5.0e-7,
                                   description: "wavelength at which seeing is quoted [m] (0.5 um by convention)"}
