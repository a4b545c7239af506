"""Every key of the config schema is documented in config/README.md.

The key paths are collected here by an independent walk of ``workflow/schemas/config.schema.yaml`` (properties,
local ``$ref``, ``oneOf``/``anyOf``/``allOf`` branches, maps written ``<placeholder>``, list items written ``[]``),
and each must appear in ``config/README.md`` as a code span: `` `atmosphere.r0_m` ``. Regenerate the tables with
``.venv/bin/python docs/tools/config_tables.py --update`` after adding a key to the schema, then describe it.
"""

from __future__ import annotations

import importlib.util
from pathlib import Path

import yaml

ROOT = Path(__file__).resolve().parents[2]
SCHEMA = ROOT / "workflow" / "schemas" / "config.schema.yaml"
README = ROOT / "config" / "README.md"
TOOL = ROOT / "docs" / "tools" / "config_tables.py"
PLACEHOLDERS = {"telescopes": "<type>", "cases": "<case>", "wind_load_cases": "<load_case>",
                "sections": "<family>", "labels": "<key>", "grid": "<axis>"}


def _resolve(node, root):
    while isinstance(node, dict) and "$ref" in node:
        target = root
        for part in node["$ref"].lstrip("#/").split("/"):
            target = target[part]
        node = {**target, **{k: v for k, v in node.items() if k != "$ref"}}
    return node


def _paths(schema: dict) -> set[str]:
    out: set[str] = set()

    def rec(node, prefix):
        node = _resolve(node, schema)
        for branch in [node] + [_resolve(b, schema) for k in ("oneOf", "anyOf", "allOf") for b in node.get(k, [])]:
            for key, sub in branch.get("properties", {}).items():
                path = f"{prefix}.{key}" if prefix else key
                out.add(path)
                sub = _resolve(sub, schema)
                rec(sub, path)
                items = _resolve(sub.get("items"), schema) if isinstance(sub.get("items"), dict) else None
                if items and items.get("properties"):
                    rec(items, f"{path}[]")
            extra = branch.get("additionalProperties")
            if isinstance(extra, dict):
                extra = _resolve(extra, schema)
                if extra.get("properties") or extra.get("additionalProperties") or extra.get("description"):
                    name = PLACEHOLDERS.get(prefix.rsplit(".", 1)[-1] if prefix else "", "<name>")
                    if extra.get("properties") or extra.get("description"):
                        out.add(f"{prefix}.{name}")
                    rec(extra, f"{prefix}.{name}")

    rec(schema, "")
    return out


def _schema() -> dict:
    with open(SCHEMA, encoding="utf-8") as fh:
        return yaml.safe_load(fh)


def test_every_schema_key_is_in_config_readme():
    text = README.read_text(encoding="utf-8")
    paths = _paths(_schema())
    assert len(paths) > 100  # the walk found the schema's keys
    missing = sorted(p for p in paths if f"`{p}`" not in text)
    assert not missing, (f"{len(missing)} config keys of {SCHEMA.name} are not documented in config/README.md "
                         f"(run .venv/bin/python docs/tools/config_tables.py --update): {missing}")


def test_table_generator_covers_every_schema_key():
    spec = importlib.util.spec_from_file_location("config_tables", TOOL)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    schema = _schema()
    assert set(mod.key_paths(schema)) == _paths(schema)
    block = mod.tables(schema)
    assert all(f"`{p}`" in block for p in _paths(schema))
