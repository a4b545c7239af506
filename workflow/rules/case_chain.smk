# Campaign case chains (campaign.chain: true, the default): one job per condition runs the per-case stages of its
# replicates, array_geometry -> disturbances -> closed_loop -> vinci -> vinci_fits -> drs, in one Python process
# (workflow/scripts/case_chain.py runs the six stage scripts in sequence with the inputs, outputs, params and log of
# the stage rule). Same scripts, so the same artefacts, logs and benchmark files, byte for byte (tested against
# campaign.chain: false in tests/pipeline/test_campaign_pipeline.py); the saving is one interpreter start-up and one
# set of imports (numpy, scipy, xarray, netCDF4, astropy: 1-2 s) per condition instead of per stage and case, and
# 6x fewer Snakemake jobs to plan and schedule.
#
# One rule, wildcard {condition} (constrained to the campaign's conditions): its outputs are the seven files of each
# replicate <condition><suffix> plus the stage benchmark files, so `ruleorder` gives it these files over the stage
# rules; the stage rules still make every other case's files (non-campaign runs, campaign.chain: false, and
# conditions whose names were hashed for length).
# Granularity: a change of any stage's params, inputs or code reruns the chains of the conditions it concerns;
# adding a grid value adds the new conditions' chains only. Switching campaign.chain reruns the cases once (their
# params were recorded by the other rules).

include: "case_chain_functions.smk"


if CHAIN_CONDITIONS:

    ruleorder: case_chain > array_geometry
    ruleorder: case_chain > disturbances
    ruleorder: case_chain > closed_loop
    ruleorder: case_chain > vinci
    ruleorder: case_chain > vinci_fits
    ruleorder: case_chain > drs

    rule case_chain:
        input:
            get_case_chain_inputs,
        output:
            [f"results/cases/{{condition}}{s}/{n}" for s in CHAIN_SUFFIXES for n in CHAIN_CASE_FILES],
            [f"results/benchmarks/{r}/{{condition}}{s}.tsv" for s in CHAIN_SUFFIXES for r in CHAIN_STAGES],
        params:
            steps=get_case_chain_steps,
            code=get_case_chain_code,
        log:
            # the chain's own (one line per stage), then each stage's as the stage rule names it
            [f"results/logs/case_chain/{{condition}}.log"]
            + [f"results/logs/{r}/{{condition}}{s}.log" for s in CHAIN_SUFFIXES for r in CHAIN_STAGES],
        benchmark:
            "results/benchmarks/case_chain/{condition}.tsv"
        wildcard_constraints:
            condition=CHAIN_CONDITION_REGEX,
        # the stages one after the other: the largest stage's memory (imod.config.resources, as the stage rules) and
        # threads (2 with an integrated-model case); ~1 s per case of the paper's configuration after one start-up
        threads: get_case_chain_threads
        resources:
            mem_mb=get_case_chain_mem_mb,
            runtime=get_case_chain_runtime,
        conda:
            "../envs/imod.yaml"
        script:
            "../scripts/case_chain.py"
