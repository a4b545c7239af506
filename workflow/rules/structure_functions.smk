# Config slices and inputs of the structure rules (workflow/rules/structure.smk).
from imod.config.params import with_defaults

FEM_FILES = ["K.mtx", "M.mtx", "nodes.csv", "dofs.csv", "groups.json"]


def structure_slice(wildcards):
    """`telescopes.<T>.structure` with schema defaults (error if the type has no structure section)."""
    tel = get_telescope_params(wildcards)
    if "structure" not in tel:
        raise WorkflowError(f"config key 'telescopes.{wildcards.telescope}.structure' is missing: "
                            "the structure stages need it (see config/config.yaml UT/AT)")
    return with_defaults(tel["structure"], "telescopes.*.structure")


def get_structure_fem_params(wildcards):
    s = structure_slice(wildcards)
    if "model" not in s:
        raise WorkflowError(f"config key 'telescopes.{wildcards.telescope}.structure.model' is missing: the parametric "
                            "FE export is built only for a type without 'structure.fem' (an external FE model)")
    return {k: s[k] for k in ("model", "altitude_deg", "fem_format")}


def get_structure_modal_params(wildcards):
    s = structure_slice(wildcards)
    # "fem" only where set: the parametric types keep the same params (no rerun of their modal stage)
    return {k: s[k] for k in ("altitude_deg", "fem_format", "n_modes", "fem") if k in s}


def get_structure_modal_input(wildcards):
    """The FE files the modal stage reads: the parametric export of rule structure_fem, or with
    `telescopes.<T>.structure.fem` the user's file(s) (structure_fem is then not in the DAG). Refused at planning,
    naming the config key, when a file is missing or the section is inconsistent."""
    from imod.structure.external import fem_params, planning_problems

    s = structure_slice(wildcards)
    if not s.get("fem"):
        return [f"results/telescopes/{wildcards.telescope}/structure/fem.{e}" for e in FEM_FILES]
    problems = planning_problems(s, wildcards.telescope, root=".")
    if problems:
        raise WorkflowError("invalid configuration:\n  " + "\n  ".join(problems))
    return fem_params(s, wildcards.telescope).input_files()


def get_structure_plant_params(wildcards):
    s = structure_slice(wildcards)
    return {k: s[k] for k in ("tables", "wind_load_cases", "damping_ratio", "sample_rate_hz")}


def get_structure_reduce_params(wildcards):
    base = next(iter(CASES.values()))
    return {"structure": {k: v for k, v in structure_slice(wildcards).items() if k in ("reduction", "wind_load_cases")},
            "wind": base["wind"], "seismic": base["seismic"]}


def get_structure_tables(wildcards):
    t = structure_slice(wildcards)["tables"]
    return [v for v in t.values() if v]
