# Snakemake profile for a Slurm cluster through snakemake-executor-plugin-slurm (pinned in environment.txt).
# Use:  snakemake --profile profiles/slurm --configfile config/campaigns/example.yaml
# Per-rule threads, mem_mb and runtime [min] are stated in the rules (workflow/rules/*.smk) with a reason; the
# defaults below apply to rules without them. On your cluster set the partition (and the account, if your site
# needs one) here or on the command line, e.g. --default-resources slurm_partition=short slurm_account=myproj.
executor: slurm
jobs: 100                     # at most this many Slurm jobs queued or running at once
latency-wait: 30              # shared file systems can show an output a few seconds after the job ends
retries: 1                    # one resubmission for node failures
rerun-incomplete: true
printshellcmds: false
default-resources:
  mem_mb: 1000
  runtime: 15
# Campaigns (campaign.chain: true, the default) already run a condition's cases as one job (rule
# case_chain, workflow/rules/case_chain.smk): one Slurm job per condition. The groups below apply to
# cases outside a campaign and to campaigns with campaign.chain: false (.ci/slurm.sh runs the example campaign so,
# against a local chained run, and requires identical artefacts).
# One Slurm job per case: a case's six stages (geometry -> disturbances -> closed loop -> VINCI -> FITS -> DRS)
# run in sequence inside one allocation, so a 10-60 s chain costs one queue wait instead of six. Telescope-level
# rules (pupil_field, structure, optics) and the campaign aggregate/report stay separate jobs, built once.
# Raise group-components (e.g. case=10) to pack several cases into one job on clusters with long queue waits.
groups:
  - array_geometry=case
  - disturbances=case
  - closed_loop=case
  - vinci=case
  - vinci_fits=case
  - drs=case
group-components:
  - case=1
# Status checks: with accounting (slurmdbd) the plugin uses sacct, the right choice on a production cluster.
# Without accounting (a test cluster, like the CI one) add:  --slurm-status-command squeue
#   (needs MinJobAge >= 3 x slurm-init-seconds-before-status-checks in slurm.conf; see .ci/slurm.sh).
