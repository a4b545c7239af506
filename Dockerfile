# Container image of the workflow's rules (snakemake --sdm apptainer; the Snakefile's `container:` names the image
# file). Python 3.11 and exactly environment.txt, the tested pip installation (tests/unit/test_envs.py checks that
# this file installs environment.txt on the Python of workflow/envs/imod.yaml). No container registry is reachable
# from the project's machines, so no image is published: build it from the repository root with
#   docker build -t vlti-imod:0.1.0 .
#   apptainer build vlti-imod.sif docker-daemon://vlti-imod:0.1.0
# and run from the working directory that holds vlti-imod.sif:  snakemake --sdm apptainer
FROM python:3.11-slim
ENV PIP_NO_CACHE_DIR=1 PIP_DISABLE_PIP_VERSION_CHECK=1 OPENBLAS_NUM_THREADS=1 MPLCONFIGDIR=/tmp/mpl
WORKDIR /opt/imod
# environment.txt ends with `-e .` (the project library, workflow/imod): its sources come first
COPY environment.txt pyproject.toml README.md LICENSE ./
COPY workflow/ workflow/
RUN python -m pip install -r environment.txt && python -m pip check
