# Software environment of every rule (snakemake --sdm conda): Python 3.11 from conda-forge and, through pip, exactly
# the pins of ../../environment.txt (tests/unit/test_envs.py keeps the two equal; edit both together), then the
# project library (imod, workflow/imod) from this workflow's checkout. The tested installation is the pip one
# (README: python -m pip install -r environment.txt); no conda channel is reachable from the project's machines, so
# this file is checked for consistency, not solved, in CI. Container: ../../Dockerfile (the same pins).
name: imod
channels:
  - conda-forge
  - nodefaults
dependencies:
  - python=3.11
  - pip
  - pip:
      - snakemake==9.27.1
      - numpy==2.4.6
      - scipy==1.17.1
      - control==0.10.2
      - slycot==0.7.1
      - xarray==2026.9.0
      - netCDF4==1.7.5.1.post1
      - astropy==8.0.3
      - jsonschema==4.26.0
      - pyyaml==6.0.4
      - matplotlib==3.11.2
      - pytest==9.2.0
      - oifits==0.6.1
      - pmoired==26.10.1
      - PyWavelets==1.9.0
      - ruff==0.17.7
      - numpydoc==1.11.0
      - snakemake-executor-plugin-slurm==2.8.0
      - snakemake-executor-plugin-slurm-jobstep==0.6.1
      - throttler==1.2.3
      - pyuff==2.5.8
      - -e ../..
