# Campaigns (config/campaigns/<name>.yaml, imod.campaign.expansion): aggregate artefacts and the campaign report under
# results/campaigns/<name>/. The rules exist always; their targets only when a campaign is loaded.


include: "campaign_functions.smk"
include: "case_chain.smk"


rule campaign_aggregate:
    input:
        vinci=get_campaign_case_files("vinci.nc"),
        drs=get_campaign_case_files("drs.nc"),
    output:
        aggregate="results/campaigns/{campaign}/aggregate.nc",
    params:
        table=get_campaign_table,
        report=get_campaign_report_params,
        code=script_code("campaign_aggregate.py"),
    log:
        "results/logs/campaign_aggregate/{campaign}.log",
    benchmark:
        "results/benchmarks/campaign_aggregate/{campaign}.tsv"
    # reads two small artefacts per case, one at a time: ~200 MB whatever the campaign size
    threads: 1
    resources:
        mem_mb=1000,
        runtime=10,
    # reads two small artefacts per case: seconds, beside Snakemake
    localrule: True
    conda:
        "../envs/imod.yaml"
    script:
        "../scripts/campaign_aggregate.py"


rule campaign_report:
    input:
        aggregate="results/campaigns/{campaign}/aggregate.nc",
        benchmarks=get_campaign_benchmarks,
    output:
        html=report("results/campaigns/{campaign}/report.html", caption="../report/campaign_report.rst",
                    category="Campaign", subcategory="{campaign}",
                    labels={"campaign": "{campaign}", "figure": "report page"}),
        summary="results/campaigns/{campaign}/summary.json",
        runtimes="results/campaigns/{campaign}/runtimes.tsv",
        figures=[report(f"results/campaigns/{{campaign}}/figures/{fig}.png", caption="../report/campaign_figure.rst",
                        category="Campaign", subcategory="{campaign}", labels={"campaign": "{campaign}", "figure": fig})
                 for fig in CAMPAIGN_FIGURES],
    params:
        figures=CAMPAIGN_FIGURES,
        code=script_code("campaign_report.py"),
    log:
        "results/logs/campaign_report/{campaign}.log",
    benchmark:
        "results/benchmarks/campaign_report/{campaign}.tsv"
    # six matplotlib figures of a few points each
    threads: 1
    resources:
        mem_mb=1000,
        runtime=10,
    # six small figures: seconds, beside Snakemake
    localrule: True
    conda:
        "../envs/imod.yaml"
    script:
        "../scripts/campaign_report.py"
