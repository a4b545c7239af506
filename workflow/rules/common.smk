# Shared helpers: config validation (before any job runs), resolved cases, config slices for params.
import copy
import os
import re

import yaml
from snakemake.sourcecache import LocalSourceFile

from imod.campaign.expansion import expand_campaign
from imod.config.cases import ConfigError, is_integrated, resolve_cases
from imod.config.schema import deep_merge, load_yaml
from imod.provenance import code_digest


with open(workflow.source_path("../schemas/config.schema.yaml")) as _fh:
    SCHEMA = yaml.safe_load(_fh)

# Paths: results and the user's data are relative to the working directory (--directory); the data the workflow
# ships (data/..., named so by config/config.yaml and the schema defaults) are found in the workflow's own copy when
# the working directory has no such file, so the workflow runs as a Snakemake module or deployed by snakedeploy
# (a working directory with only config/). A relative path that exists in the working directory always wins.
_SHIPPED_PATH = re.compile(r"[\w.+-]+(/[\w.+-]+)+")


# this file's directory (workflow/rules) as Snakemake knows it: a local path, or a remote source (a module from GitHub)
_RULES_DIR = workflow.current_basedir


def shipped_path(path):
    """``path`` (a config value) as the rules and scripts open it: unchanged when it is absolute, exists relative to
    the working directory or is no workflow file; else the workflow's copy (a local workflow: the file itself, so a
    prescription finds the file it appends beside it; a remote one: ``workflow.source_path``'s cached copy)."""
    if not isinstance(path, str) or not _SHIPPED_PATH.fullmatch(path) or os.path.exists(path):
        return path
    if isinstance(_RULES_DIR, LocalSourceFile):
        candidate = os.path.normpath(os.path.join(_RULES_DIR.get_path_or_uri(secret_free=True), "..", "..", path))
    else:
        try:
            candidate = str(workflow.source_path(f"../../{path}"))
        except Exception:  # the remote workflow has no such file
            return path
    return candidate if os.path.isfile(candidate) else path


def _resolve_shipped(node):
    """Every path-like string of a config (or of the schema: its defaults) through shipped_path, in place."""
    items = node.items() if isinstance(node, dict) else enumerate(node) if isinstance(node, list) else ()
    for k, v in items:
        if isinstance(v, (dict, list)):
            _resolve_shipped(v)
        elif isinstance(v, str):
            node[k] = shipped_path(v)


def _resolve_shipped_config(cfg):
    _resolve_shipped(cfg)
    # the prescription of a telescope type without optics.prescription: data/optics/<kind>.yaml (imod.telescope);
    # named explicitly only where that file is the workflow's copy, so runs in a clone keep their params
    for tel in (cfg.get("telescopes") or {}).values():
        if isinstance(tel, dict) and not (tel.get("optics") or {}).get("prescription") and tel.get("kind"):
            default = f"data/optics/{tel['kind']}.yaml"
            if shipped_path(default) != default:
                tel["optics"] = {**(tel.get("optics") or {}), "prescription": shipped_path(default)}


def _changed(before, after):
    """The leaves of ``after`` that differ from ``before`` (same nesting)."""
    if isinstance(before, dict) and isinstance(after, dict):
        out = {k: _changed(before.get(k), v) for k, v in after.items() if before.get(k) != v}
        return out
    return after


def _campaign_overrides():
    """The command-line config that expand_campaign merges over ``campaign.base``, with the shipped paths of both
    (the base file's ``data/...`` too) through shipped_path; unchanged when there is no command-line config."""
    over = workflow.config_settings.overwrite_config
    if not over:
        return over
    over = copy.deepcopy(over)
    _resolve_shipped(over)
    base = (config.get("campaign") or {}).get("base")
    if isinstance(base, str) and os.path.isfile(base):
        loaded = load_yaml(base)
        resolved = copy.deepcopy(loaded)
        _resolve_shipped_config(resolved)
        over = deep_merge(_changed(loaded, resolved), over)
    return over


_resolve_shipped(SCHEMA)

# A config with a `campaign:` section (config/campaigns/<name>.yaml) expands into its cases (imod.campaign.expansion);
# CAMPAIGN is None otherwise and CASES are the config's own `cases`.
CAMPAIGN = None
# Snakemake deep-merges --configfile/--config over the Snakefile's configfile (config/config.yaml); for `cases`
# that would add the default cases to every other config. A config given on the command line with `cases`
# replaces them: its cases are the ones that run.
_OVERRIDE = workflow.config_settings.overwrite_config or {}
if "cases" in _OVERRIDE:
    config["cases"] = _OVERRIDE["cases"]
_resolve_shipped_config(config)
try:
    # Snakemake parses the config files itself with plain PyYAML, which keeps the last of two equal keys without a
    # word; re-reading them with imod's loader refuses duplicated keys (file and line named).
    for _path in workflow.configfiles:
        load_yaml(_path)
    if config.get("campaign"):
        CAMPAIGN = expand_campaign(config, SCHEMA, root=".", overrides=_campaign_overrides())
        CASES = CAMPAIGN.resolved
    else:
        CASES = resolve_cases(config, SCHEMA, root=".")
except ConfigError as _err:
    raise WorkflowError(str(_err))

# A single-arm case (array.arms of length 1, integrated model only) has no baseline: it produces closed_loop.nc and
# integrated_report.html, no vinci.nc / vinci.fits / drs.nc / vis2.oifits, and is not part of the all-cases report.
# PAIR_CASES: the cases with >= 2 arms (everything downstream of the fringe tracker).
PAIR_CASES = {c: cfg for c, cfg in CASES.items() if len(cfg["array"]["arms"]) >= 2}
if CAMPAIGN is not None and len(PAIR_CASES) < len(CASES):
    raise WorkflowError(f"campaign {CAMPAIGN.name!r}: the cases {sorted(set(CASES) - set(PAIR_CASES))} have a single "
                        "arm (config key 'array.arms'); a campaign aggregates VINCI and DRS results, which need at "
                        "least 2 arms per case")


wildcard_constraints:
    case="[A-Za-z0-9_]+",
    telescope="[A-Za-z0-9_]+",


def script_code(script):
    """The ``code`` param of a rule: digest of the library code its script reaches through its imports
    (imod.provenance.code_digest), so that editing a library module re-runs exactly the rules that import it."""
    return code_digest(workflow.source_path(f"../scripts/{script}"))


def case_cfg(wildcards):
    """Fully merged, validated config of the case."""
    return CASES[wildcards.case]


def batch_duration_s(cfg):
    """Simulated time: warm-up plus the scans [s]."""
    v = cfg["vinci"]
    return cfg["control"]["warmup_s"] + v["n_scans"] * v["frames_per_scan"] / v["frame_rate_hz"]


def single_arm(cfg):
    """The case has one arm (no baseline: no fringe tracking, VINCI, FITS or DRS)."""
    return len(cfg["array"]["arms"]) == 1


def require_pair(wildcards, what):
    """Stop planning with a clear message when a stage that needs a pair of arms is asked for a single-arm case."""
    if single_arm(case_cfg(wildcards)):
        raise WorkflowError(f"case {wildcards.case!r} has a single arm (config key 'cases.{wildcards.case}.array.arms'):"
                            f" {what} needs at least 2 arms; a single-arm case produces only closed_loop.nc and "
                            "integrated_report.html")


def integrated_types(cfg):
    """Telescope types of the case's arms (sorted): each contributes its lom.nc (and plant if structured)."""
    return sorted({a["telescope"] for a in cfg["array"]["arms"]})


def get_telescope_params(wildcards):
    """Telescope-type slice (cases cannot override telescopes, so any case's copy is the base)."""
    return next(iter(CASES.values()))["telescopes"][wildcards.telescope]


def case_mem_mb(stage, floor_mb):
    """``resources: mem_mb`` of a per-case rule: the estimated peak of the stage for the case's sizes
    (imod.config.resources.stage_mem_mb, measured model with a 1.2 margin), never below ``floor_mb``."""
    from imod.config.resources import stage_mem_mb

    def mem_mb(wildcards):
        return max(int(floor_mb), stage_mem_mb(CASES[wildcards.case]).get(stage, 0))

    return mem_mb
