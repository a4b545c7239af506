"""Campaigns: config-driven sweeps expanded into named cases of the pipeline.

A campaign is a config with a ``campaign:`` section (``config/campaigns/<name>.yaml``)::

    campaign:
      name: example                 # outputs under results/campaigns/example/
      base: config/test.yaml        # optional; replaces config/config.yaml's sections
      set: {vinci.n_scans: 3}       # dotted keys set for every case
      grid:                         # Cartesian product of the axes
        atmosphere.r0_m: [0.7, 1.1]                       # a simple axis
        magnitude:                                        # a zipped axis: the keys move together
          source.magnitude_k: [-1.39, 4.0]
          source.magnitude_h: [-1.39, 4.0]
      list:                         # explicit cases (optional), crossed with the grid
        - {name: no_ft, control.fringe_tracking: false}
      replicates: 3                 # Monte-Carlo replicates: replicate r adds r to every seed in seed_keys
      labels: {atmosphere.r0_m: r0} # short names of axes in case names
      max_cases: 2000               # cap on the number of cases (default 2000), checked before expanding

Every case is a set of dotted-key assignments; its name is built from the axis labels and values only
(``example__r0_0p7__magnitude_m1p39__rep0``), so it does not depend on the position of a value in its list:
adding a value to an axis adds cases and leaves every existing name, and hence every existing artefact,
unchanged. Names longer than ``max_name_length`` are cut and suffixed with a hash of the assignment.

The expanded config is an ordinary pipeline config whose ``cases`` are the campaign's cases; it goes through
the same validation as any config (:func:`imod.config.cases.resolve_cases`), so an unknown key or an out-of-range
value anywhere in the grid is refused before any job runs, with the case and key named. Telescope-level
keys (``telescopes.*``) cannot be swept: those artefacts are shared by every case (``set`` may change them
for the whole campaign).
"""

from __future__ import annotations

import copy
import hashlib
import itertools
import json
import math
import os
import re
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from imod.config.cases import ConfigError, deep_merge, load_yaml, resolve_cases, validate

NAME_RE = re.compile(r"^[A-Za-z0-9_]+$")
DEFAULT_SEED_KEYS = ("atmosphere.seed", "control.seed", "vinci.seed")


@dataclass(frozen=True)
class Axis:
    """One grid axis: a label and one or more dotted keys whose value lists are zipped.

    Parameters
    ----------
    label : str
        Short name of the axis in case names (``<label>_<value token>``): the ``campaign.labels`` entry of the
        key, else the key's last part for a simple axis, the entry name for a zipped axis.
    keys : tuple of str
        The dotted config keys the axis sets (one for a simple axis, several for a zipped one).
    values : tuple of tuple
        The points of the axis, shape (n_points, len(keys)): ``values[i]`` is the i-th point, one value per key
        in the order of ``keys``; values are in the units of their config keys.
    """

    label: str
    keys: tuple[str, ...]
    values: tuple[tuple[Any, ...], ...]  # values[i] = the i-th point, one value per key


@dataclass
class Campaign:
    """An expanded campaign.

    Built by :func:`expand_campaign`; the constructor fields are kept as attributes of the same names.

    Parameters
    ----------
    name : str
        Campaign name (outputs under ``results/campaigns/<name>/``).
    config : dict
        The pipeline config the campaign expands to (base sections plus ``cases``; no ``campaign`` key).
    assignments : dict
        ``{case_name: {dotted_key: value}}``: what each case sets over the base (replicate seeds included).
    replicate : dict
        ``{case_name: replicate index}`` (0 when ``replicates`` is 1).
    condition : dict
        ``{case_name: condition name}``: the case name without its replicate part; cases of one condition
        differ only in their seeds and give the error bars of the campaign report.
    axes : list of Axis, optional
        The grid axes (explicit-list entries are recorded in ``assignments``); default empty.
    resolved : dict, optional
        ``{case_name: fully merged, validated config}`` from :func:`imod.config.cases.resolve_cases`;
        default empty.
    report : dict, optional
        The ``campaign.report`` settings (``magnitude_key``; ``reference_wavelength_m`` of the quoted
        seeing [m]); default empty.
    chain : bool, optional
        ``campaign.chain``: one Snakemake job per condition for the per-case stages (True, default) or one job
        per stage and case (False); see ``workflow/rules/case_chain.smk``.
    """

    name: str
    config: dict
    assignments: dict[str, dict[str, Any]]
    replicate: dict[str, int]
    condition: dict[str, str]
    axes: list[Axis] = field(default_factory=list)
    resolved: dict[str, dict] = field(default_factory=dict)
    report: dict[str, Any] = field(default_factory=dict)
    chain: bool = True


# ----------------------------------------------------------------------------------------------- dotted keys
def _deref(node: dict, schema: dict) -> dict:
    while isinstance(node, dict) and "$ref" in node:
        ref = node["$ref"]
        if not ref.startswith("#/"):
            raise ConfigError(f"schema: unsupported $ref {ref!r}")
        node = schema
        for part in ref[2:].split("/"):
            node = node[part]
    return node


def check_key(key: str, schema: dict, *, where: str) -> None:
    """Raise :class:`ConfigError` unless the dotted ``key`` names a config key of ``schema``.

    ``where`` names the campaign entry (for the message), e.g. ``campaign.grid``.

    Parameters
    ----------
    key : str
        Dotted config key, e.g. ``"atmosphere.r0_m"``; keys under ``cases`` or ``campaign`` are refused.
    schema : dict
        The pipeline's JSON schema (``workflow/schemas/config.schema.yaml``); local ``$ref`` entries are
        followed, ``additionalProperties`` mappings accept any key.
    where : str
        Campaign entry the key comes from, named in the error message.

    Raises
    ------
    ConfigError
        Malformed key, a part not found in the schema (the allowed keys at that level named), or a key of the
        ``cases`` or ``campaign`` section.
    """
    parts = key.split(".")
    if not key or any(not p for p in parts):
        raise ConfigError(f"{where}: {key!r} is not a dotted config key (e.g. 'atmosphere.r0_m')")
    node = schema
    done: list[str] = []
    for part in parts:
        node = _deref(node, schema)
        props = node.get("properties", {}) if isinstance(node, dict) else {}
        extra = node.get("additionalProperties") if isinstance(node, dict) else None
        if part in props:
            node = props[part]
        elif isinstance(extra, dict):
            node = extra
        else:
            here = ".".join(done) or "<top level>"
            raise ConfigError(f"{where}: unknown config key {key!r}: no key {part!r} under {here!r}; "
                              f"allowed there: {sorted(props)}")
        done.append(part)
    top = parts[0]
    if top in ("cases", "campaign"):
        raise ConfigError(f"{where}: {key!r}: a campaign cannot sweep the '{top}' section")


def set_dotted(cfg: dict, key: str, value: Any) -> None:
    """Set ``cfg[a][b][c] = value`` for ``key = "a.b.c"``, creating mappings on the way.

    Parameters
    ----------
    cfg : dict
        Nested config mapping, modified in place; a non-mapping on the way is replaced by an empty mapping.
    key : str
        Dotted config key, e.g. ``"atmosphere.r0_m"``.
    value : object
        Value to set (a deep copy is stored), in the units of the config key.
    """
    parts = key.split(".")
    node = cfg
    for p in parts[:-1]:
        if not isinstance(node.get(p), dict):
            node[p] = {}
        node = node[p]
    node[parts[-1]] = copy.deepcopy(value)


def get_dotted(cfg: dict, key: str) -> Any:
    """``cfg[a][b][c]`` for ``key = "a.b.c"`` (``KeyError`` naming the key if absent).

    Parameters
    ----------
    cfg : dict
        Nested config mapping.
    key : str
        Dotted config key, e.g. ``"atmosphere.r0_m"``.

    Returns
    -------
    object
        The value stored under the key (not a copy), in the units of the config key.

    Raises
    ------
    KeyError
        A part of the key is absent or its parent is not a mapping.
    """
    node = cfg
    for p in key.split("."):
        if not isinstance(node, dict) or p not in node:
            raise KeyError(f"config key {key!r} not set")
        node = node[p]
    return node


def nested(assignment: dict[str, Any]) -> dict:
    """Partial config (nested mappings) from ``{dotted_key: value}``.

    Parameters
    ----------
    assignment : dict
        ``{dotted_key: value}``, e.g. a case's entry of :attr:`Campaign.assignments`.

    Returns
    -------
    dict
        Nested mappings with deep copies of the values (keys set in sorted order), e.g.
        ``{"atmosphere": {"r0_m": 0.7}}`` for ``{"atmosphere.r0_m": 0.7}``.
    """
    out: dict = {}
    for key in sorted(assignment):
        set_dotted(out, key, assignment[key])
    return out


# ----------------------------------------------------------------------------------------------------- names
def _hash(obj: Any, n: int = 8) -> str:
    text = json.dumps(obj, sort_keys=True, separators=(",", ":"), default=str)
    return hashlib.sha256(text.encode()).hexdigest()[:n]


def value_token(value: Any) -> str:
    """Name-safe token of a value: ``-1.39`` -> ``m1p39``, ``2.2e-06`` -> ``2p2em06``, ``True`` -> ``on``.

    Floats use their shortest round-trip form (``repr``), so distinct values give distinct tokens; lists and
    mappings give ``h`` + a hash of their canonical JSON.

    Parameters
    ----------
    value : object
        An axis or list-entry value: bool, None, int, float, str, or any JSON-able list or mapping.

    Returns
    -------
    str
        Token of letters, digits and ``_``: ``on``/``off`` for booleans, ``none`` for None, the ``repr`` of a
        number with ``-`` -> ``m``, ``.`` -> ``p`` and ``+`` dropped, a string with runs of other characters
        turned into ``_``, else ``h`` + an 8-digit hex hash.
    """
    if isinstance(value, bool):
        return "on" if value else "off"
    if value is None:
        return "none"
    if isinstance(value, int | float):
        return repr(value).replace("-", "m").replace("+", "").replace(".", "p")
    if isinstance(value, str):
        tok = re.sub(r"[^A-Za-z0-9]+", "_", value).strip("_")
        return tok or "h" + _hash(value)
    return "h" + _hash(value)


def _label(key: str, labels: dict[str, str]) -> str:
    return labels.get(key, key.split(".")[-1])


def case_name(campaign: str, parts: list[str], assignment: dict[str, Any], max_length: int) -> str:
    """``<campaign>__<part>__<part>...``, cut and suffixed with a hash of ``assignment`` if too long.

    Parameters
    ----------
    campaign : str
        Campaign name (the first part of every case name).
    parts : list of str
        Name parts in order (list-entry parts, ``<label>_<value token>`` per grid axis, ``rep<r>``); empty
        gives ``<campaign>__base``.
    assignment : dict
        ``{dotted_key: value}`` of the case; hashed (10 hex digits) when the name is cut.
    max_length : int
        Longest name kept whole [characters] (``campaign.max_name_length``); longer names are cut to
        ``max_length`` characters at most, ending in ``__<hash>``.

    Returns
    -------
    str
        The case name.
    """
    name = "__".join([campaign, *parts]) if parts else f"{campaign}__base"
    if len(name) > max_length:
        h = _hash(assignment, 10)
        name = name[: max_length - len(h) - 2].rstrip("_") + "__" + h
    return name


# ------------------------------------------------------------------------------------------------- expansion
def _axes(grid: dict, labels: dict[str, str], schema: dict) -> list[Axis]:
    axes = []
    for entry, spec in grid.items():
        where = f"campaign.grid.{entry}"
        if isinstance(spec, list):
            check_key(entry, schema, where="campaign.grid")
            if not spec:
                raise ConfigError(f"{where}: empty list of values (empty grid axis)")
            axes.append(Axis(_label(entry, labels), (entry,), tuple((v,) for v in spec)))
        elif isinstance(spec, dict):
            if not NAME_RE.match(entry):
                raise ConfigError(f"{where}: a zipped axis needs a name of letters, digits and '_' "
                                  f"(or give a dotted key with a list of values)")
            if not spec:
                raise ConfigError(f"{where}: zipped axis with no keys (empty grid axis)")
            lengths = {}
            for key, values in spec.items():
                check_key(key, schema, where=where)
                if not isinstance(values, list):
                    raise ConfigError(f"{where}.{key}: expected a list of values, got {values!r}")
                lengths[key] = len(values)
            if len(set(lengths.values())) != 1:
                raise ConfigError(f"{where}: zipped keys need value lists of equal length, got {lengths}")
            if not next(iter(lengths.values())):
                raise ConfigError(f"{where}: empty lists of values (empty grid axis)")
            keys = tuple(spec)
            axes.append(Axis(labels.get(entry, entry), keys, tuple(zip(*(spec[k] for k in keys), strict=True))))
        else:
            raise ConfigError(f"{where}: expected a list of values or a mapping of dotted keys to lists, "
                              f"got {spec!r}")
    seen: dict[str, str] = {}
    for ax in axes:
        for key in ax.keys:
            if key in seen:
                raise ConfigError(f"campaign.grid: key {key!r} appears in two axes ({seen[key]!r}, {ax.label!r})")
            seen[key] = ax.label
    return axes


def _list_entries(entries: list, labels: dict[str, str], schema: dict) -> list[tuple[list[str], dict]]:
    out = []
    for i, entry in enumerate(entries):
        where = f"campaign.list[{i}]"
        if not isinstance(entry, dict) or not entry:
            raise ConfigError(f"{where}: expected a mapping of dotted keys to values, got {entry!r}")
        entry = dict(entry)
        name = entry.pop("name", None)
        for key in entry:
            check_key(key, schema, where=where)
        if name is not None:
            if not isinstance(name, str) or not NAME_RE.match(name):
                raise ConfigError(f"{where}.name = {name!r}: expected letters, digits and '_'")
            parts = [name]
        else:
            parts = [f"{_label(k, labels)}_{value_token(v)}" for k, v in entry.items()]
        out.append((parts, entry))
    return out


def check_size(name: str, axes: list[Axis], n_entries: int, replicates: int, max_cases: int) -> int:
    """Number of cases a campaign expands to, counted without expanding; refuse more than ``max_cases``.

    Parameters
    ----------
    name : str
        Campaign name (for the message).
    axes : list of Axis
        The grid axes.
    n_entries : int
        Entries of ``campaign.list`` (0: none; the grid is crossed with them).
    replicates : int
        ``campaign.replicates``.
    max_cases : int
        ``campaign.max_cases``, the cap [cases].

    Returns
    -------
    int
        The number of cases (product of the axis lengths, list entries and replicates).

    Raises
    ------
    ConfigError
        Naming the count, its factors, the cap and the key that raises it.
    """
    factors = [len(ax.values) for ax in axes] + [max(n_entries, 1), replicates]
    count = math.prod(factors)
    if count > max_cases:
        detail = " x ".join([f"{ax.label} {len(ax.values)}" for ax in axes]
                            + ([f"list {n_entries}"] if n_entries else []) + [f"replicates {replicates}"])
        raise ConfigError(f"campaign '{name}': {count} cases ({detail}) exceed the cap config key "
                          f"'campaign.max_cases' = {max_cases}; planning costs ~11 ms and ~0.14 MB per case "
                          "(Snakemake's DAG of 6 jobs per case: 10^4 cases ~2 min and ~1.5 GB): set "
                          "campaign.max_cases explicitly (at most 100000) to plan more, or make the grid smaller")
    return count


def expand_campaign(config: dict, schema: dict, *, root: str | os.PathLike = ".",
                    overrides: dict | None = None) -> Campaign:
    """Expand the ``campaign:`` section of ``config`` into named, validated cases.

    Parameters
    ----------
    config : dict
        The loaded config (with Snakemake: ``config/config.yaml`` with the campaign file merged over it).
    schema : dict
        The pipeline's JSON schema (``workflow/schemas/config.schema.yaml``).
    root : path-like
        Working directory: ``campaign.base`` and the station table are resolved against it.
    overrides : dict, optional
        What the command line gave (Snakemake's ``--configfile``/``--config`` content). With
        ``campaign.base`` the campaign config is ``base`` with ``overrides`` merged over it, so that the
        campaign file's own sections still apply; default: ``config`` itself.

    Returns
    -------
    Campaign

    Raises
    ------
    ConfigError
        Unknown key, out-of-range value (with the case and key named), empty grid, duplicate case names,
        bad ``base`` file; always before any job runs.
    """
    raw = copy.deepcopy(config)
    spec = raw.get("campaign")
    if not isinstance(spec, dict):
        raise ConfigError("config key 'campaign': expected a mapping with at least 'name'")
    # the campaign section itself against the schema (names the key and value)
    camp_schema = schema["properties"]["campaign"]
    spec = validate(spec, {**camp_schema, "$defs": schema.get("$defs", {})}, prefix="campaign")
    name = spec["name"]
    if spec.get("base"):
        base_path = Path(root) / spec["base"]
        try:
            base = load_yaml(base_path)
        except ConfigError as exc:
            raise ConfigError(f"config key 'campaign.base' = {spec['base']!r}: {exc}") from exc
        raw = deep_merge(base, copy.deepcopy(overrides if overrides is not None else config))
    raw.pop("campaign", None)
    labels = spec.get("labels", {})
    for key in spec.get("set", {}):
        check_key(key, schema, where="campaign.set")
        set_dotted(raw, key, spec["set"][key])

    axes = _axes(spec.get("grid", {}), labels, schema)
    entries = _list_entries(spec.get("list", []), labels, schema)
    replicates = spec["replicates"]
    seed_keys = list(spec["seed_keys"])
    for key in seed_keys:
        check_key(key, schema, where="campaign.seed_keys")
    check_key(spec["report"]["magnitude_key"], schema, where="campaign.report.magnitude_key")
    if not axes and not entries and replicates == 1:
        raise ConfigError(f"campaign '{name}': empty grid: give at least one axis under 'campaign.grid', "
                          "one entry under 'campaign.list', or replicates > 1")
    swept = {k for ax in axes for k in ax.keys} | {k for _, e in entries for k in e}
    if replicates > 1:
        clash = sorted(swept & set(seed_keys))
        if clash:
            raise ConfigError(f"campaign '{name}': {clash} are both swept and replicate seeds "
                              "(campaign.seed_keys); drop them from one of the two")

    check_size(name, axes, len(entries), replicates, spec["max_cases"])
    # the base with defaults, to read the seeds replicates offset
    base_filled = validate({**raw, "cases": {"base": {}}}, schema, prefix="")
    assignments: dict[str, dict[str, Any]] = {}
    replicate: dict[str, int] = {}
    condition: dict[str, str] = {}
    origin: dict[str, str] = {}
    points = itertools.product(entries or [([], {})], *[range(len(ax.values)) for ax in axes])
    for point in points:
        (lparts, lassign), idx = point[0], point[1:]
        parts = list(lparts)
        assign = dict(lassign)
        for ax, i in zip(axes, idx, strict=True):
            vals = ax.values[i]
            parts.append(f"{ax.label}_{value_token(vals[0])}")
            assign.update(dict(zip(ax.keys, vals, strict=True)))
        for r in range(replicates):
            a = dict(assign)
            p = list(parts)
            if replicates > 1:
                for key in seed_keys:
                    try:
                        a[key] = int(get_dotted(base_filled, key)) + r
                    except KeyError as exc:
                        raise ConfigError(f"campaign.seed_keys: {key!r} has no value in the base config") from exc
                p.append(f"rep{r}")
            cname = case_name(name, p, a, spec["max_name_length"])
            if cname in assignments:
                raise ConfigError(f"campaign '{name}': duplicate case name {cname!r} for {origin[cname]} and "
                                  f"{json.dumps(a, sort_keys=True, default=str)}; make the values (or the "
                                  "'name' of list entries) distinct")
            assignments[cname] = a
            origin[cname] = json.dumps(a, sort_keys=True, default=str)
            replicate[cname] = r
            condition[cname] = case_name(name, parts, assign, spec["max_name_length"])

    raw["cases"] = {c: nested(a) for c, a in assignments.items()}
    try:
        resolved = resolve_cases(raw, schema, root=root)
    except ConfigError as exc:
        raise ConfigError(f"campaign '{name}': {exc}") from exc
    return Campaign(name=name, config=raw, assignments=assignments, replicate=replicate, condition=condition,
                    axes=axes, resolved=resolved, report=dict(spec["report"]), chain=bool(spec["chain"]))


def load_campaign(path: str | os.PathLike, schema: dict, *, root: str | os.PathLike = ".",
                  default_config: str | os.PathLike | None = "config/config.yaml") -> Campaign:
    """Expand a campaign file the way ``snakemake --configfile <path>`` does (file merged over the default).

    Parameters
    ----------
    path : path-like
        Campaign file (``config/campaigns/<name>.yaml``), YAML with a ``campaign:`` section; opened as given
        (not resolved against ``root``).
    schema : dict
        The pipeline's JSON schema (``workflow/schemas/config.schema.yaml``).
    root : path-like, optional
        Working directory: ``default_config``, ``campaign.base`` and the station table are resolved against it;
        default ``"."``.
    default_config : path-like or None, optional
        Default config, relative to ``root``, that the campaign file is merged over (the file's content is also
        the ``overrides`` of :func:`expand_campaign`); ``None`` or empty: no default. Default
        ``"config/config.yaml"``.

    Returns
    -------
    Campaign
        The expanded, validated campaign (see :func:`expand_campaign`).

    Raises
    ------
    ConfigError
        As :func:`expand_campaign`, or a missing or malformed YAML file.
    """
    camp = load_yaml(path)
    base = load_yaml(Path(root) / default_config) if default_config else {}
    return expand_campaign(deep_merge(base, camp), schema, root=root, overrides=camp)
