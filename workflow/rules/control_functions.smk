# Inputs and params of the closed-loop rule (workflow/rules/control.smk).
def get_closed_loop_inputs(wildcards):
    """disturbances.nc, plus per telescope type lom.nc and plant_reduced.nc for the integrated model."""
    cfg = case_cfg(wildcards)
    out = {"disturbances": f"results/cases/{wildcards.case}/disturbances.nc"}
    if is_integrated(cfg):
        types = integrated_types(cfg)
        out["loms"] = [f"results/telescopes/{t}/optics/lom.nc" for t in types]
        out["plants"] = [f"results/telescopes/{t}/structure/plant_reduced.nc" for t in types
                         if cfg["telescopes"][t].get("structure")]
        # vibration line tables (imod.structure.vibration) of the types that apply them: a table edit reruns the loop
        vib = [cfg["telescopes"][t].get("vibration") or {} for t in types]
        out["vibration_tables"] = sorted({v["table"] for v in vib if v.get("enabled")})
    return out


def get_control_params(wildcards):
    cfg = case_cfg(wildcards)
    arms = cfg["array"]["arms"]
    out = {
        "control": cfg["control"],
        "magnitude_h": cfg["source"]["magnitude_h"],
        "telescopes": [cfg["telescopes"][a["telescope"]] for a in arms],
    }
    if is_integrated(cfg):
        types = integrated_types(cfg)
        out["integrated"] = {
            "lom_types": types,
            "plant_types": [t for t in types if cfg["telescopes"][t].get("structure")],
            "telescope_names": [a["telescope"] for a in arms],
            "stations": [a["station"] for a in arms],
            "source": cfg["source"],
            "atmosphere": {k: cfg["atmosphere"][k] for k in ("r0_m", "r0_wavelength_m")},
        }
    return out



def get_closed_loop_threads(wildcards):
    """Threads of the closed_loop rule (2 for the integrated model with its worker pools, 1 for the piston model)."""
    return 2 if is_integrated(case_cfg(wildcards)) else 1
