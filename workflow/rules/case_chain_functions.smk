# Helpers of workflow/rules/case_chain.smk: the stages of a campaign case as the stage rules declare them, the
# conditions that run as chains, and the chain job's inputs, params and resources.
# the stages of a case in the order of the DAG; each is the stage rule's script and the names its snakemake object
# carries (built below with the stage rule's own input/param functions)
CHAIN_STAGES = ["array_geometry", "disturbances", "closed_loop", "vinci", "vinci_fits", "drs"]
CHAIN_SCRIPTS = {"array_geometry": "array_geometry.py", "disturbances": "disturbances.py",
                 "closed_loop": "closed_loop.py", "vinci": "vinci.py", "vinci_fits": "vinci_fits.py", "drs": "drs.py"}


class _CaseWildcards:
    """The ``wildcards`` the stage rules' input and param functions receive, for one case."""

    def __init__(self, case):
        self.case = case


def case_stage_specs(case):
    """The six stages of ``case``: per stage its rule, script, input, output and params (as the stage rules of
    workflow/rules/{array,disturbances,control,vinci,drs}.smk declare them), log and benchmark file."""
    w = _CaseWildcards(case)
    d = f"results/cases/{case}"
    spec = {
        "array_geometry": ({"stations": config["array"]["station_table"]}, {"geometry": f"{d}/geometry.nc"},
                           {"geometry": get_geometry_params(w)}),
        "disturbances": ({"geometry": f"{d}/geometry.nc"}, {"disturbances": f"{d}/disturbances.nc"},
                         {"disturbances": get_disturbance_params(w)}),
        "closed_loop": (get_closed_loop_inputs(w), {"closed_loop": f"{d}/closed_loop.nc"},
                        {"control": get_control_params(w)}),
        "vinci": ({"closed_loop": f"{d}/closed_loop.nc", "disturbances": f"{d}/disturbances.nc",
                   "geometry": f"{d}/geometry.nc", "fields": get_pupil_fields(w)}, {"vinci": f"{d}/vinci.nc"},
                  {"vinci": get_vinci_params(w)}),
        "vinci_fits": ({"vinci": f"{d}/vinci.nc", "geometry": f"{d}/geometry.nc", "closed_loop": f"{d}/closed_loop.nc"},
                       {"fits": f"{d}/vinci.fits"}, {"fits": get_fits_params(w)}),
        "drs": ({"fits": f"{d}/vinci.fits", "calibrator": get_drs_calibrator(w), "stations": get_drs_station_table(w)},
                {"drs": f"{d}/drs.nc", "oifits": f"{d}/vis2.oifits"}, {"drs": get_drs_params(w)}),
    }
    return [{"rule": r, "script": CHAIN_SCRIPTS[r], "input": spec[r][0], "output": spec[r][1], "params": spec[r][2],
             "log": f"results/logs/{r}/{case}.log", "benchmark": f"results/benchmarks/{r}/{case}.tsv"}
            for r in CHAIN_STAGES]


def _files(value):
    return list(value) if isinstance(value, (list, tuple)) else [value]


#: the files of a case that the chain writes (the stage rules' outputs, in stage order)
CHAIN_CASE_FILES = ["geometry.nc", "disturbances.nc", "closed_loop.nc", "vinci.nc", "vinci.fits", "drs.nc",
                    "vis2.oifits"]


def chain_conditions(campaign):
    """``({condition: [cases]}, suffixes)``: the conditions whose case names are ``<condition><suffix>`` for the
    replicate suffixes (``["__rep0", "__rep1", ...]``, or ``[""]`` without replicates), each condition's cases with
    its calibrator cases (drs.calibrator.case of any case) first, so a chain reduces its own calibrators before the
    cases they calibrate (a calibrator in another chain is an input of this one). Conditions whose names were cut
    and hashed (longer than campaign.max_name_length) do not qualify: their cases run stage by stage."""
    n_rep = max(campaign.replicate.values()) + 1
    suffixes = [""] if n_rep == 1 else [f"__rep{r}" for r in range(n_rep)]
    conditions = {}
    for c in campaign.resolved:
        conditions.setdefault(campaign.condition[c], []).append(c)
    calibrators = {(cfg["drs"].get("calibrator") or {}).get("case") for cfg in campaign.resolved.values()}
    regular = {k: v for k, v in conditions.items() if sorted(v) == sorted(k + s for s in suffixes)}
    return {k: sorted(v, key=lambda c: c not in calibrators) for k, v in regular.items()}, suffixes


def names_regex(names):
    """A regular expression matching exactly the strings ``names`` (a trie: linear in the length of the string
    matched, whatever the number of names; a plain alternation of 10^3 names makes Snakemake's planning slow)."""
    trie = {}
    for name in names:
        node = trie
        for ch in name:
            node = node.setdefault(ch, {})
        node[""] = {}

    def rx(node):
        alts = [("" if ch == "" else re.escape(ch) + rx(sub)) for ch, sub in sorted(node.items())]
        if len(alts) == 1:
            return alts[0]
        optional = "" in node
        body = "|".join(a for a in alts if a)
        return f"(?:{body})?" if optional else f"(?:{body})"

    return rx(trie) if names else "(?!)"


def chain_script_digest():
    """sha256 of the six stage scripts' text (Snakemake tracks only the chain script's own code)."""
    import hashlib

    h = hashlib.sha256()
    for r in CHAIN_STAGES:
        with open(workflow.source_path(f"../scripts/{CHAIN_SCRIPTS[r]}"), "rb") as fh:
            h.update(fh.read())
    return h.hexdigest()[:16]


def chain_steps(condition):
    """The stage specs of a condition's cases, in the order the chain runs them."""
    if condition not in CHAIN_CONDITIONS:
        raise WorkflowError(f"case chain {condition!r}: no such condition in campaign {CAMPAIGN.name!r}")
    return [s for c in CHAIN_CONDITIONS[condition] for s in case_stage_specs(c)]


def get_case_chain_inputs(wildcards):
    """Files the chain reads that it does not make (station table, pupil fields, LOMs, plants, calibrators)."""
    steps = chain_steps(wildcards.condition)
    made = {f for s in steps for v in s["output"].values() for f in _files(v)}
    return sorted({f for s in steps for v in s["input"].values() for f in _files(v)} - made)


def get_case_chain_steps(wildcards):
    """Per stage and case: rule, script, input, output, params (the stage rule's), log, benchmark file."""
    return chain_steps(wildcards.condition)


def get_case_chain_code(wildcards):
    """The code digests of the six stage scripts (as their rules' ``code`` params) and of their text."""
    return CHAIN_CODE


def get_case_chain_mem_mb(wildcards):
    """The largest stage's estimated peak over the chain's cases (imod.config.resources), at least 2000 MB."""
    from imod.config.resources import stage_mem_mb

    cases = CHAIN_CONDITIONS[wildcards.condition]
    return max([2000] + [stage_mem_mb(CASES[c]).get(r, 0) for c in cases for r in CHAIN_STAGES])


def get_case_chain_threads(wildcards):
    """The most threads of any of the chain's stages (2 when a case runs the integrated model, else 1)."""
    return max(get_closed_loop_threads(_CaseWildcards(c)) for c in CHAIN_CONDITIONS[wildcards.condition])


def get_case_chain_runtime(wildcards):
    """[min]: 5 plus 3 per case (a case of the paper's configuration takes ~1-2 s in a chain)."""
    return 5 + 3 * len(CHAIN_CONDITIONS[wildcards.condition])


# {condition: its cases} of the loaded campaign that run as chains (empty without a campaign or with
# campaign.chain: false), the replicate suffixes of their case names, and the wildcard constraint of rule
# case_chain (exactly these condition names)
CHAIN_CONDITIONS, CHAIN_SUFFIXES = ({}, [""])
if CAMPAIGN is not None and CAMPAIGN.chain:
    CHAIN_CONDITIONS, CHAIN_SUFFIXES = chain_conditions(CAMPAIGN)
CHAIN_CONDITION_REGEX = names_regex(sorted(CHAIN_CONDITIONS))
CHAIN_CODE = ({**{r: script_code(CHAIN_SCRIPTS[r]) for r in CHAIN_STAGES}, "scripts": chain_script_digest()}
              if CHAIN_CONDITIONS else {})
# the rule's output patterns must be what the stage rules write (a check of this file against itself, at parse time)
if CHAIN_CONDITIONS:
    _cond = next(iter(CHAIN_CONDITIONS))
    _declared = {f"results/cases/{_cond}{s}/{n}" for s in CHAIN_SUFFIXES for n in CHAIN_CASE_FILES}
    _specs = {f for st in chain_steps(_cond) for v in st["output"].values() for f in _files(v)}
    if _declared != _specs:
        raise WorkflowError(f"the case_chain rule's outputs {sorted(_declared ^ _specs)} differ from the stage rules'")
