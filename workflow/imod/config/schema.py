"""Config files and the JSON Schema: loading, deep merge, schema defaults, validation with clear messages.

Errors name the config key path, the offending value and what was expected (``ConfigError``).
"""

from __future__ import annotations

import copy
import math
import os
from pathlib import Path
from typing import Any

import jsonschema
import yaml

__all__ = ["PATTERN_WORDS", "ConfigError", "deep_merge", "fill_defaults", "load_yaml", "non_finite_numbers",
           "resolve_ref", "validate"]


#: plain words for the schema's name patterns (shown in the messages)
PATTERN_WORDS = {
    "^[A-Za-z0-9_]+$": "letters A-Z a-z, digits 0-9 and '_' only: names are Snakemake wildcards in result paths "
                       "such as results/cases/{case}/ (wildcard_constraints [A-Za-z0-9_]+); no spaces, '-' or '.'",
    "^[!-~]([ -~]*[!-~])?$": "printable ASCII (space to '~'), no leading or trailing blank: FITS header values",
}


class ConfigError(ValueError):
    """Invalid pipeline configuration (the message names the key, the value and the expectation)."""


def load_yaml(path: str | os.PathLike) -> dict:
    """Load a YAML file into a dict, with a clear error if it is missing or malformed.

    Parameters
    ----------
    path : str or path-like
        The YAML file to read.

    Returns
    -------
    dict
        The parsed document; an empty file gives ``{}``.

    Raises
    ------
    ConfigError
        If the file does not exist or is not valid YAML.
    """
    path = Path(path)
    if not path.is_file():
        raise ConfigError(f"config file not found: {path}")
    try:
        with path.open() as fh:
            data = yaml.load(fh, Loader=_UniqueKeyLoader)  # noqa: S506 (a SafeLoader subclass)
    except yaml.YAMLError as exc:
        raise ConfigError(f"{path}: not valid YAML: {exc}") from exc
    if data is not None and not isinstance(data, dict):
        raise ConfigError(f"{path}: the top level must be a mapping of config sections, got {type(data).__name__}")
    return data or {}


class _UniqueKeyLoader(yaml.SafeLoader):
    """PyYAML's safe loader refusing a key given twice in one mapping (plain PyYAML silently keeps the last)."""

    def construct_mapping(self, node, deep=False):
        seen: dict = {}
        for key_node, _ in node.value:
            key = self.construct_object(key_node, deep=deep)
            if key in seen:
                raise yaml.constructor.ConstructorError(
                    "while constructing a mapping", node.start_mark,
                    f"found duplicate key {key!r} (first given on line {seen[key] + 1})", key_node.start_mark)
            seen[key] = key_node.start_mark.line
        return super().construct_mapping(node, deep)


def deep_merge(base: dict, override: dict) -> dict:
    """Return ``base`` with ``override`` merged in recursively (mappings merge, other values replace).

    Parameters
    ----------
    base : dict
        The mapping merged into; not modified.
    override : dict
        The mapping whose values win (``None`` or empty: nothing replaced); not modified.

    Returns
    -------
    dict
        A deep copy of ``base`` with ``override`` merged in.
    """
    out = copy.deepcopy(base)
    for key, value in (override or {}).items():
        if isinstance(value, dict) and isinstance(out.get(key), dict):
            out[key] = deep_merge(out[key], value)
        else:
            out[key] = copy.deepcopy(value)
    return out


def resolve_ref(schema: dict, root: dict) -> dict:
    """Follow a local ``$ref`` ("#/$defs/...") to the referenced subschema (repeatedly).

    Parameters
    ----------
    schema : dict
        The (sub)schema, possibly holding a local ``$ref``.
    root : dict
        The root schema against which ``#/...`` references are resolved.

    Returns
    -------
    dict
        The referenced subschema, with the keys given beside ``$ref`` in ``schema`` laid over it; ``schema``
        itself when it has no local ``$ref``.

    Raises
    ------
    ConfigError
        If more than 20 references are followed (a circular ``$ref``).
    """
    seen = 0
    while isinstance(schema, dict) and "$ref" in schema and str(schema["$ref"]).startswith("#/"):
        target = root
        for part in schema["$ref"][2:].split("/"):
            target = target[part]
        schema = {**target, **{k: v for k, v in schema.items() if k != "$ref"}}
        seen += 1
        if seen > 20:
            raise ConfigError(f"schema: circular $ref {schema.get('$ref')}")
    return schema


def fill_defaults(instance: Any, schema: dict, root: dict | None = None) -> None:
    """Insert schema ``default`` values for absent properties, recursively (objects, arrays, local $ref).

    Parameters
    ----------
    instance : object
        The config (sub)tree, modified in place; anything but a dict under an ``object`` schema is left alone.
    schema : dict
        The (sub)schema that ``instance`` follows.
    root : dict, optional
        The root schema for resolving local ``$ref`` (default: ``schema`` itself).
    """
    root = schema if root is None else root
    schema = resolve_ref(schema, root)
    if not isinstance(instance, dict) or schema.get("type") != "object":
        return
    for key, sub in schema.get("properties", {}).items():
        sub = resolve_ref(sub, root)
        if key not in instance and "default" in sub:
            instance[key] = copy.deepcopy(sub["default"])
        if key in instance:
            if sub.get("type") == "object":
                fill_defaults(instance[key], sub, root)
            elif sub.get("type") == "array" and isinstance(instance[key], list):
                for item in instance[key]:
                    fill_defaults(item, sub.get("items", {}), root)
    extra = schema.get("additionalProperties")
    if isinstance(extra, dict):
        for key, value in instance.items():
            if key not in schema.get("properties", {}):
                fill_defaults(value, extra, root)


def _key_path(prefix: str, error: jsonschema.ValidationError) -> str:
    parts = [prefix] if prefix else []
    for p in error.absolute_path:
        if isinstance(p, int):
            parts[-1:] = [f"{parts[-1]}[{p}]"] if parts else [f"[{p}]"]
        else:
            parts.append(str(p))
    return ".".join(parts) or "<top level>"


def _describe(error: jsonschema.ValidationError, prefix: str) -> str:
    key = _key_path(prefix, error)
    desc = error.schema.get("description", "") if isinstance(error.schema, dict) else ""
    if error.validator == "additionalProperties":
        allowed = sorted(error.schema.get("properties", {}))
        extra = sorted(set(error.instance) - set(allowed))
        return f"config key '{key}': unknown key(s) {extra}; allowed keys: {allowed}"
    if error.validator == "required":
        return f"config key '{key}': {error.message}"
    value = error.instance
    expectation = error.message
    words = {"minimum": ">=", "exclusiveMinimum": ">", "maximum": "<=", "exclusiveMaximum": "<",
             "type": "of type", "enum": "one of", "pattern": "matching the pattern",
             "minItems": "with at least this many items:", "maxItems": "with at most this many items:",
             "minLength": "with at least this many characters:", "maxLength": "with at most this many characters:"}
    if error.validator in words:
        expectation = f"expected a value {words[error.validator]} {error.validator_value!r}"
    if error.validator == "pattern" and error.validator_value in PATTERN_WORDS:
        expectation += f" ({PATTERN_WORDS[error.validator_value]})"
    if error.validator == "pattern" and list(error.schema_path)[-2:-1] == ["propertyNames"]:
        return f"config key '{key}': the name {value!r} is not allowed: {expectation}"
    text = f"config key '{key}' = {value!r}: {expectation}"
    if desc:
        text += f" ({desc})"
    return text


def validate(instance: dict, schema: dict, *, prefix: str = "") -> dict:
    """Validate ``instance`` against ``schema`` after filling defaults; return the filled copy.

    Parameters
    ----------
    instance : dict
        The config to validate; not modified.
    schema : dict
        The JSON Schema (draft 2020-12).
    prefix : str, optional
        Key path prepended to the key paths in error messages (e.g. ``"cases.<name>"``; default none).

    Returns
    -------
    dict
        A deep copy of ``instance`` with the schema defaults filled in.

    Raises
    ------
    ConfigError
        Listing every violation as ``config key '<path>' = <value>: <expectation> (<description>)``.
    """
    filled = copy.deepcopy(instance)
    fill_defaults(filled, schema)
    validator = jsonschema.Draft202012Validator(schema)
    errors = sorted(validator.iter_errors(filled), key=lambda e: list(map(str, e.absolute_path)))
    messages = [_describe(e, prefix) for e in errors] + non_finite_numbers(filled, prefix=prefix)
    if messages:
        raise ConfigError("invalid configuration:\n  " + "\n  ".join(messages))
    return filled


def non_finite_numbers(instance: Any, *, prefix: str = "") -> list[str]:
    """Messages for every NaN or infinite number in a config (JSON Schema ranges never fail on NaN).

    ``minimum``/``maximum`` compare with ``<``/``>``, which are false for NaN, so ``drs.sigma_clip: .nan`` passed
    the schema and silently switched sigma clipping off. Every number of the pipeline's config is finite (an
    infinite outer scale is written ``null``), so any non-finite number is refused here, naming its key.

    Parameters
    ----------
    instance : object
        A config (dict, list or scalar), e.g. the filled config before validation.
    prefix : str, optional
        Key path of ``instance`` inside the whole config (for the messages).

    Returns
    -------
    list of str
        One ``config key '<path>' = nan: expected a finite number`` per offending value (empty: all finite).
    """
    out = []
    if isinstance(instance, dict):
        for key, value in instance.items():
            out += non_finite_numbers(value, prefix=f"{prefix}.{key}" if prefix else str(key))
    elif isinstance(instance, list):
        for i, value in enumerate(instance):
            out += non_finite_numbers(value, prefix=f"{prefix}[{i}]")
    elif isinstance(instance, float) and not math.isfinite(instance):
        out.append(f"config key '{prefix or '<top level>'}' = {instance!r}: expected a finite number")
    return out


