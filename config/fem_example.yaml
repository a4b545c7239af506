# External FE model in the pipeline (issue 14): telescope type EX is an AT-class 1.8 m alt-az telescope whose
# structure is NOT the parametric frame but an FE model handed over as files (data/structure/example/, built by
# `python -m imod.structure.example data/structure/example`: a UFF with 40 mass-normalised normal modes, its mass
# matrix, node groups and I/O tables). Run over config/config.yaml (snakemake deep-merges --configfile over it;
# the cases below replace the default cases):
#   snakemake --cores 2 results/telescopes/EX/structure/plant_reduced.nc results/cases/ex_pair/closed_loop.nc \
#       --configfile config/fem_example.yaml        (targets first: --configfile takes every word after it)
# Least effort for the non-structure parts of the integrated model: EX is of kind AT (1.8 m pupil, fast
# tip/tilt, AT optics prescription data/optics/AT.yaml, whose M1-M2 layout the example's geometry follows); only
# its `structure` section differs from telescopes.AT.

telescopes:
  EX:
    kind: AT
    aperture_diameter_m: 1.8              # ESO: 1.8 m Auxiliary Telescopes (as telescopes.AT)
    central_obscuration_ratio: 0.066667   # as telescopes.AT (data/optics/AT.yaml)
    exit_pupil_diameter_m: 0.018
    pupil_grid_points: 64                 # coarser than telescopes.AT (128) to keep the example run short
    fast_tiptilt: true
    optics:
      prescription: data/optics/AT.yaml
      wavelength_m: 2.2e-6
      rays_across: 48                     # example run: ~1.8e3 rays (telescopes.AT: 116, >= 1e4 rays, issue 4)
      zernike_terms: 37
      translation_step_m: 1.0e-6
      rotation_step_rad: 1.0e-7
      linearity_tolerance: 0.1
      traced_field: true
    structure:
      altitude_deg: 50.0                  # the altitude the example model was built at (imod.structure.example)
      n_modes: 40                         # every mode of the file: 38.8 - 230.9 Hz
      damping_ratio: 0.02                 # as UT/AT (assumption)
      sample_rate_hz: 4000.0              # = control.simulation_rate_hz
      fem:
        file: data/structure/example/EX.uff            # format uff from the extension
        mode_count: 40                                 # declared: a UFF cut at a dataset boundary is refused
        mass_matrix: data/structure/example/EX.M.mtx   # normalisation check and participation factors
        groups: data/structure/example/EX.groups.json
      tables:
        loads: data/structure/example/EX_loads.csv
        mirrors: data/structure/example/EX_mirrors.csv
        virtual_nodes: data/structure/example/EX_virtual_nodes.csv
        outputs: data/structure/example/EX_outputs.csv
      wind_load_cases:                    # as telescopes.AT (assumptions there)
        M1: {drag_coefficient: 1.2, area_m2: 1.64}
        M3_tower: {drag_coefficient: 1.2, area_m2: 0.1}
        tube: {drag_coefficient: 1.0, area_m2: 1.5}
        top_unit: {drag_coefficient: 1.2, area_m2: 0.5}
      reduction:
        balanced_truncation: true
        error_bound_relative: 0.01
        dc_correction: true
        bode_channels: [[wind_top_unit, M2_ty], [wind_M1, M1_rx], [ground_ay, M2_ty]]
        psd_outputs: [M1_ty, M2_ty, M3_ty]

cases:
  # the integrated model on a pair of example telescopes (A0-G1, 64 m AT baseline); a short record
  ex_pair:
    array:
      arms:
        - {station: A0, telescope: EX}
        - {station: G1, telescope: EX}
    control: {fringe_tracking: true, warmup_s: 0.5}
    vinci: {n_scans: 1}
