# Inputs and params of the report rules (workflow/rules/report.smk).

# the published VLTI figures the validation page compares with (shipped with the workflow: common.smk shipped_path)
VALIDATION_TABLE = shipped_path("data/validation/vlti_published.csv")


def get_report_params():
    return next(iter(CASES.values()))["report"]


def get_report_pair_cases(wildcards):
    """No input file; stops planning of the all-cases report when no case has >= 2 arms (nothing to compare)."""
    if not PAIR_CASES:
        raise WorkflowError("results/report/index.html: every case has a single arm (config key 'array.arms'); the "
                            "all-cases report compares VINCI/DRS results and needs a case with >= 2 arms (single-arm "
                            "cases: results/cases/<case>/integrated_report.html)")
    return []


def get_report_lom_figures(wildcards):
    """LOM heat maps of the telescope types the integrated cases use (their lom.nc is built anyway; piston-model
    cases need no LOM, so none is computed for the report alone)."""
    types = sorted({a["telescope"] for c in PAIR_CASES.values() if is_integrated(c) for a in c["array"]["arms"]})
    return [f"results/telescopes/{t}/optics/lom_sensitivity.png" for t in types]


def get_integrated_report_inputs(wildcards):
    """closed_loop.nc, plus vinci.nc (coupling figure) for a case with >= 2 arms."""
    out = {"closed_loop": f"results/cases/{wildcards.case}/closed_loop.nc"}
    if not single_arm(case_cfg(wildcards)):
        out["vinci"] = f"results/cases/{wildcards.case}/vinci.nc"
    return out



def get_validation_cases():
    """Per case (in CASES order) what the validation page needs of its config: the arms (station, telescope type
    and its kind SID/AT/UT) and whether fringe tracking is on."""
    return {
        case: {
            "arms": [{"station": a["station"], "telescope": a["telescope"],
                      "kind": cfg["telescopes"][a["telescope"]]["kind"]} for a in cfg["array"]["arms"]],
            "fringe_tracking": bool(cfg["control"]["fringe_tracking"]),
        }
        for case, cfg in CASES.items()
    }
