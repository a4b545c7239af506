# Workflow profile: Snakemake reads profiles/default/ beside the Snakefile on every run (unless
# --workflow-profile none), so plain `snakemake` runs the default target on all local cores.
# Command-line options override it (snakemake --cores 2); with --profile profiles/slurm it adds nothing that changes
# the cluster run (with an executor, --cores does not limit the jobs submitted; jobs: 100 does).
cores: all
