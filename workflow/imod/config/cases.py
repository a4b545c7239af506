"""Named cases: the base config and its ``cases:`` deep-merged, validated, with semantic checks.

The pipeline's config has a base part and a ``cases:`` mapping; each case is a partial config that is
deep-merged over the base. Both the base and every merged case are validated against the same schema
(``workflow/schemas/config.schema.yaml``), and semantic checks (station names exist, rates divide, the cross-key
relations and FITS-safe strings of :mod:`imod.config.checks`, the stage memory estimates of
:mod:`imod.config.resources`) run before any job. Errors name the config key path, the offending value and what
was expected.
"""

from __future__ import annotations

import copy
import json
import os
from functools import lru_cache
from pathlib import Path
from typing import Any

from imod.config.checks import config_problems
from imod.config.resources import memory_problems
from imod.config.schema import ConfigError, deep_merge, load_yaml, validate
from imod.config.stations import load_station_table

__all__ = ["ConfigError", "canonical", "deep_merge", "is_integrated", "load_station_table", "load_yaml",
           "resolve_cases", "semantic_checks", "validate"]


def is_integrated(cfg: dict) -> bool:
    """Whether a case runs the integrated model (:mod:`imod.integrated`).

    ``control.model``: ``"integrated"``; ``"piston"``: no; ``"auto"`` (default): an arm's telescope type has a
    ``structure`` section. Arms whose telescope type is not defined under ``telescopes`` count as without structure
    (:func:`semantic_checks` reports them).

    Parameters
    ----------
    cfg : dict
        A validated (defaults filled) config of one case, with ``control``, ``telescopes`` and ``array.arms``.

    Returns
    -------
    bool
        True if the case runs the integrated model.
    """
    model = cfg["control"].get("model", "auto")
    if model == "auto":
        return any((cfg["telescopes"].get(a["telescope"]) or {}).get("structure") for a in cfg["array"]["arms"])
    return model == "integrated"


def semantic_checks(cfg: dict, *, prefix: str, root: str | os.PathLike = ".") -> None:
    """Checks beyond the schema: stations exist, telescope types defined, rates are consistent.

    A single-arm case (``array.arms`` of length 1) is the per-arm subsystem of the integrated model (structure,
    optics, tip/tilt, lateral pupil; no fringe tracking, VINCI, FITS or DRS): it must run the integrated model, and
    the keys naming an arm of a pair or of the fringe tracker (``control.reference_arm``,
    ``control.scan_modulation.arm``, ``vinci.beam1_arm``, ``vinci.beam2_arm``, ``vinci.modulation_arm``) do not
    apply to it and are not checked.

    Parameters
    ----------
    cfg : dict
        A validated (defaults filled) config of one case, without ``cases``.
    prefix : str
        Key path prepended to the key paths in error messages (``""`` for the base, ``"cases.<name>."``).
    root : str or path-like, optional
        Directory against which ``array.station_table`` is resolved (default the working directory).

    Raises
    ------
    ConfigError
        Listing every problem found.
    """
    problems = []
    stations = _station_names(str(Path(root) / cfg["array"]["station_table"]))
    arms = cfg["array"]["arms"]
    for i, arm in enumerate(arms):
        if arm["station"] not in stations:
            problems.append(
                f"config key '{prefix}array.arms[{i}].station' = {arm['station']!r}: unknown station; "
                f"known stations in {cfg['array']['station_table']}: {sorted(stations)}")
        if arm["telescope"] not in cfg["telescopes"]:
            problems.append(
                f"config key '{prefix}array.arms[{i}].telescope' = {arm['telescope']!r}: no such entry under "
                f"'telescopes' (defined: {sorted(cfg['telescopes'])})")
    names = [a["station"] for a in arms]
    if len(set(names)) != len(names):
        problems.append(f"config key '{prefix}array.arms': a station is used twice: {names}")
    if len(arms) == 1:
        # one arm: the per-arm subsystem of the integrated model only (no baseline: no fringe tracking, VINCI, DRS)
        if not is_integrated(cfg):
            model = cfg["control"].get("model", "auto")
            problems.append(
                f"config key '{prefix}array.arms' = {arms}: a single arm runs only the integrated model (structure, "
                f"optics, tip/tilt, lateral pupil of one telescope); expected control.model 'integrated', or 'auto' "
                f"with a telescope type that has a 'structure' section (got control.model = {model!r}), or at least "
                "2 arms for the piston fringe-tracking model, VINCI and the DRS")
    else:
        ref = cfg["control"]["reference_arm"]
        if ref >= len(arms):
            problems.append(f"config key '{prefix}control.reference_arm' = {ref}: must be < number of arms "
                            f"({len(arms)})")
        mod = cfg["vinci"]["modulation_arm"]
        if mod >= len(arms):
            problems.append(f"config key '{prefix}vinci.modulation_arm' = {mod}: must be < number of arms")
        sm = cfg["control"].get("scan_modulation") or {}
        if sm.get("arm", 0) >= len(arms):
            problems.append(f"config key '{prefix}control.scan_modulation.arm' = {sm['arm']}: must be < number of "
                            f"arms ({len(arms)})")
        for key in ("beam1_arm", "beam2_arm"):
            if cfg["vinci"][key] >= len(arms):
                problems.append(f"config key '{prefix}vinci.{key}' = {cfg['vinci'][key]}: must be < number of arms")
    sim = cfg["control"]["simulation_rate_hz"]
    frame = cfg["vinci"]["frame_rate_hz"]
    fsu = cfg["control"]["fringe_sensor"]["sample_rate_hz"]
    for key, rate in ((f"{prefix}vinci.frame_rate_hz", frame), (f"{prefix}control.fringe_sensor.sample_rate_hz", fsu)):
        ratio = sim / rate
        if abs(ratio - round(ratio)) > 1e-9 or round(ratio) < 1:
            problems.append(f"config key '{key}' = {rate}: must divide control.simulation_rate_hz = {sim} "
                            f"(ratio {ratio:.6g} is not an integer)")
    if cfg["vinci"]["band_min_m"] >= cfg["vinci"]["band_max_m"]:
        problems.append(f"config key '{prefix}vinci.band_min_m' = {cfg['vinci']['band_min_m']}: must be below "
                        f"vinci.band_max_m = {cfg['vinci']['band_max_m']}")
    problems += config_problems(cfg, prefix=prefix) + memory_problems(cfg, prefix=prefix)
    problems += structure_problems(cfg, prefix=prefix, root=root)
    if problems:
        raise ConfigError("invalid configuration:\n  " + "\n  ".join(problems))


def _station_names(path: str) -> frozenset[str]:
    """Station names of the table at ``path``, read once per file version (size, mtime) per process."""
    try:
        st = os.stat(path)
        key = (path, st.st_size, st.st_mtime_ns)
    except OSError:
        key = (path, -1, -1)
    return _station_names_cached(key)


@lru_cache(maxsize=16)
def _station_names_cached(key: tuple) -> frozenset[str]:
    return frozenset(load_station_table(key[0]))


def canonical(obj: Any) -> Any:
    """Recursively key-sorted copy of a config slice.

    Snakemake compares a rule's params by their representation; sorting keys makes that independent of
    the order in which keys appear in the YAML files, so reordering a config file reruns nothing.

    Parameters
    ----------
    obj : object
        A config slice (dicts, lists, tuples and scalars).

    Returns
    -------
    object
        The same structure with every dict's keys sorted and tuples turned into lists; scalars as given.
    """
    if isinstance(obj, dict):
        return {k: canonical(obj[k]) for k in sorted(obj)}
    if isinstance(obj, list | tuple):
        return [canonical(v) for v in obj]
    return obj


def resolve_cases(config: dict, schema: dict, *, root: str | os.PathLike = ".") -> dict[str, dict]:
    """Validate the base config and every case; return {case_name: fully merged, validated config}.

    Each case is the validated base with its override deep-merged in; only the top-level sections the override
    touches are validated again (the schema has no relation across sections, so this gives the messages of a
    whole-config validation) and copied: the untouched sections of every case are one shared, key-sorted copy of
    the base's (read-only). A 10^4-case campaign resolves in ~3 s instead of ~67 s (issue 15).

    Parameters
    ----------
    config : dict
        The raw config (base sections plus ``cases``).
    schema : dict
        The JSON schema (``workflow/schemas/config.schema.yaml``).
    root : path-like
        Directory against which relative data paths (the station table) are resolved.

    Returns
    -------
    dict of str to dict
        Case name -> the merged, validated, key-sorted (:func:`canonical`) config, without ``cases``; do not
        modify it in place (sections are shared between cases).

    Raises
    ------
    ConfigError
        If the config has no named case, a case overrides ``telescopes``, or validation or a semantic check fails.
    """
    base = validate(config, schema)
    cases = base.get("cases") or {}
    if not cases:
        raise ConfigError("config key 'cases': at least one named case is required")
    resolved = {}
    case_schema = copy.deepcopy(schema)
    case_schema["required"] = [k for k in schema.get("required", []) if k != "cases"]
    case_schema["properties"] = {k: v for k, v in schema["properties"].items() if k != "cases"}
    base_no_cases = {k: v for k, v in base.items() if k != "cases"}
    semantic_checks(base_no_cases, prefix="", root=root)
    shared = {k: canonical(v) for k, v in base_no_cases.items()}
    memo: dict = {}
    for name, override in cases.items():
        if override and "telescopes" in override:
            raise ConfigError(f"config key 'cases.{name}.telescopes': telescope-level artefacts are shared by all "
                              "cases; define another telescope type under 'telescopes' and select it in "
                              "'array.arms' instead")
        merged = _merge_case(base_no_cases, override or {}, case_schema, prefix=f"cases.{name}", memo=memo)
        if override:
            semantic_checks({**base_no_cases, **merged}, prefix=f"cases.{name}.", root=root)
        resolved[name] = {k: merged[k] if k in merged else shared[k] for k in sorted({**shared, **merged})}
    return resolved


def _merge_case(base: dict, override: dict, case_schema: dict, *, prefix: str, memo: dict) -> dict:
    """The sections an override touches, merged over the validated ``base``, validated and key-sorted.

    Each touched section is validated on its own (the schema has no relation across sections), and the result is
    kept in ``memo`` under the section name and the override's value: the cases of a grid share the section
    values they have in common (a 100 x 100 grid validates 200 sections, not 20 000). An override that is not a
    mapping, or names a section the schema does not know, is validated as a whole config (the schema's message
    names the unknown key); it then returns every section.
    """
    props = case_schema["properties"]
    if not isinstance(override, dict) or any(k not in props for k in override):
        full = validate(deep_merge(base, override if isinstance(override, dict) else {}), case_schema, prefix=prefix)
        return {k: canonical(v) for k, v in full.items()}
    out, problems = {}, []
    for k in sorted(override):
        key = (k, json.dumps(override[k], sort_keys=True, default=repr))
        if key not in memo:
            part = deep_merge({k: base[k]} if k in base else {}, {k: override[k]})
            sub = {"type": "object", "properties": {k: props[k]}, "$defs": case_schema.get("$defs", {})}
            try:
                memo[key] = canonical(validate(part, sub, prefix=prefix)[k])
            except ConfigError as exc:  # not kept: the message names this case
                problems += str(exc).split("\n  ")[1:]
                continue
        out[k] = memo[key]
    if problems:
        raise ConfigError("invalid configuration:\n  " + "\n  ".join(problems))
    return out


def structure_problems(cfg: dict, *, prefix: str, root: str | os.PathLike = ".") -> list[str]:
    """Structure sections at planning: exactly one of ``model`` and ``fem``; the files of ``fem`` exist, its
    format is known (:func:`imod.structure.external.planning_problems`). Telescope types are shared by all cases
    (a case cannot override ``telescopes``), so only the base config (``prefix`` empty) is checked.

    Parameters
    ----------
    cfg : dict
        A validated config.
    prefix : str
        Key path of the case (``""`` for the base).
    root : str or path-like
        Directory the configured paths are relative to.

    Returns
    -------
    list of str
        One message per problem, naming the config key.
    """
    if prefix:
        return []
    from imod.structure.external import planning_problems

    return [p for name, tel in cfg["telescopes"].items() if tel.get("structure")
            for p in planning_problems(tel["structure"], name, root=root)]
