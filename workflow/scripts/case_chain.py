"""Snakemake adapter for rule ``case_chain`` (one job per campaign condition): the six stage scripts of its cases in
sequence in this process (imod.pipeline.chain), each with its stage rule's input, output, params, log and
benchmark file."""
from imod.logs import configure_logging
from imod.pipeline.chain import run_stages

configure_logging(snakemake.log[0])
run_stages(snakemake.params.steps, snakemake.scriptdir, threads=snakemake.threads, chain_log=snakemake.log[0])
