"""Print the key tables of ``config/README.md`` from ``workflow/schemas/config.schema.yaml``.

Every key of the schema becomes one table row: dotted path, type, unit, default, allowed range or values,
whether it is required, and the schema's description. A map whose names the user chooses (telescope types,
cases, wind load cases, member families) is written with a placeholder in angle brackets
(``telescopes.<type>.aperture_diameter_m``); list items with ``[]`` (``array.arms[].station``).

Usage, from the repository root::

    .venv/bin/python docs/tools/config_tables.py                 # print the tables
    .venv/bin/python docs/tools/config_tables.py --update         # rewrite the generated block of config/README.md

The generated block of ``config/README.md`` lies between the lines ``<!-- BEGIN GENERATED KEY TABLES -->`` and
``<!-- END GENERATED KEY TABLES -->``; everything outside it is hand-written. ``tests/unit/test_config_readme.py``
fails when a schema key is missing from ``config/README.md``.
"""

from __future__ import annotations

import argparse
import json
import re
import sys
from pathlib import Path

import yaml

ROOT = Path(__file__).resolve().parents[2]
SCHEMA = ROOT / "workflow" / "schemas" / "config.schema.yaml"
README = ROOT / "config" / "README.md"
BEGIN = "<!-- BEGIN GENERATED KEY TABLES -->"
END = "<!-- END GENERATED KEY TABLES -->"

#: placeholder for the user-chosen names of a map (additionalProperties), by the map's key
PLACEHOLDERS = {"telescopes": "<type>", "cases": "<case>", "wind_load_cases": "<load_case>",
                "sections": "<family>", "labels": "<key>", "grid": "<axis>"}

#: unit from the key-name suffix (longest suffix first); the schema puts the unit in every key name
SUFFIX_UNITS = (
    ("_m_s2_rthz", "m s⁻² Hz⁻½"), ("_kg_m3", "kg m⁻³"), ("_m_s", "m s⁻¹"), ("_rad_s", "rad s⁻¹"),
    ("_m2", "m²"), ("_hz", "Hz"), ("_deg", "deg"), ("_rad", "rad"), ("_mas", "mas"), ("_kg", "kg"),
    ("_pa", "Pa"), ("_s", "s"), ("_m", "m"), ("_e", "e⁻"), ("_e_per_adu", "e⁻/adu"),
)


#: meaning of keys whose schema entry has no description (the schema's own description wins when it has one)
FALLBACK = {
    "array": "stations and interferometer arms (imod.geometry)",
    "source": "the observed star (imod.photometry, FITS/OIFITS target)",
    "observation": "observation epoch",
    "atmosphere": "atmospheric turbulence: r0, Taylor frozen flow, outer scale, phase screens (imod.atmosphere)",
    "control": "dynamic simulation and control loops (imod.control, imod.integrated)",
    "vinci": "VINCI instrument: scans, band, fibre injection, couplers, detector (imod.vinci)",
    "drs": "data reduction of the VINCI scans (imod.drs)",
    "report": "HTML report (imod.report)",
    "cases": "named cases: partial configs deep-merged over the base sections",
    "telescopes.<type>": "one photon-collector type (its name is the key; arms refer to it)",
    "telescopes.<type>.structure.wind_load_cases.<load_case>":
        "one wind load case (name = a load set of the loads table)",
    "control.delay_line": "delay-line model: piezo fine stage + carriage (imod.control.delay_line) [assumption]",
    "control.fringe_sensor": "FINITO-like H-band fringe sensor (imod.control.fringe_sensor)",
    "control.controller": "OPD controller (OPDC) law (imod.control.controller)",
    "report.title": "title of the HTML report",
    "campaign.report": "figures of the campaign report",
}


def load_schema(path: Path = SCHEMA) -> dict:
    """The schema as a dict."""
    with open(path, encoding="utf-8") as fh:
        return yaml.safe_load(fh)


def _resolve(node: dict, root: dict) -> dict:
    """Follow a local ``$ref`` (``#/$defs/name``), keeping sibling keys of the reference."""
    while isinstance(node, dict) and "$ref" in node:
        ref = node["$ref"]
        target = root
        for part in ref.lstrip("#/").split("/"):
            target = target[part]
        node = {**target, **{k: v for k, v in node.items() if k != "$ref"}}
    return node


def unit_of(key: str, description: str) -> str:
    """Unit of a key: from its name suffix, else from a ``[...]`` bracket in the description, else ``—``."""
    for suffix, unit in sorted(SUFFIX_UNITS, key=lambda s: -len(s[0])):
        if key.endswith(suffix):
            return unit
    m = re.search(r"\[([^\]]{1,20})\]", description or "")
    if m and not m.group(1).startswith(("assumption", "proposal", "unverified")):
        return m.group(1)
    return "—"


def _type(node: dict) -> str:
    t = node.get("type", "object" if "properties" in node else "")
    t = "/".join(t) if isinstance(t, list) else t
    if t == "array" and isinstance(node.get("items"), dict) and node["items"].get("type"):
        it = node["items"]["type"]
        t = f"array of {'/'.join(it) if isinstance(it, list) else it}"
    return t or "any"


def _range(node: dict) -> str:
    parts = []
    if "enum" in node:
        parts.append(" | ".join(f"`{v}`" for v in node["enum"]))
    lo = ("≥", node["minimum"]) if "minimum" in node else ((">", node["exclusiveMinimum"])
                                                          if "exclusiveMinimum" in node else None)
    hi = ("≤", node["maximum"]) if "maximum" in node else (("<", node["exclusiveMaximum"])
                                                          if "exclusiveMaximum" in node else None)
    if lo:
        parts.append(f"{lo[0]} {lo[1]:g}" if isinstance(lo[1], int | float) else f"{lo[0]} {lo[1]}")
    if hi:
        parts.append(f"{hi[0]} {hi[1]:g}" if isinstance(hi[1], int | float) else f"{hi[0]} {hi[1]}")
    for k, label in (("minItems", "items ≥"), ("maxItems", "items ≤"), ("minLength", "length ≥"),
                     ("maxLength", "length ≤"), ("minProperties", "entries ≥")):
        if k in node:
            parts.append(f"{label} {node[k]}")
    if "pattern" in node:
        parts.append(f"pattern `{node['pattern']}`")
    return ", ".join(parts) if parts else "—"


def _default(node: dict) -> str:
    if "default" not in node:
        return "—"
    d = json.dumps(node["default"], ensure_ascii=False)
    return f"`{d}`" if len(d) <= 60 else f"`{d[:57]}...`"


def _cell(text: str) -> str:
    """One table cell: one line, pipes escaped, ``<``/``>`` escaped outside code spans (not read as HTML)."""
    parts = " ".join(str(text).split()).split("`")
    parts = [p if i % 2 else p.replace("<", "&lt;").replace(">", "&gt;") for i, p in enumerate(parts)]
    return "`".join(parts).replace("|", "\\|")


def walk(schema: dict):
    """Yield ``(section_path, key_path, node, required)`` for every key of the schema, depth first.

    ``section_path`` is the dotted path of the object holding the key (``""`` for the top level).
    """
    def rec(node: dict, prefix: str):
        node = _resolve(node, schema)
        branches = [node] + [_resolve(b, schema) for k in ("oneOf", "anyOf", "allOf") for b in node.get(k, [])]
        seen = set()
        for br in branches:
            req = set(br.get("required", []))
            for key, sub in br.get("properties", {}).items():
                if key in seen:
                    continue
                seen.add(key)
                sub = _resolve(sub, schema)
                path = f"{prefix}.{key}" if prefix else key
                yield prefix, path, sub, key in req
                yield from rec(sub, path)
                items = sub.get("items")
                if isinstance(items, dict):
                    items = _resolve(items, schema)
                    if items.get("properties"):
                        yield from rec(items, f"{path}[]")
            extra = br.get("additionalProperties")
            if isinstance(extra, dict):
                extra = _resolve(extra, schema)
                if extra.get("properties") or extra.get("additionalProperties") or "$ref" in extra \
                        or extra.get("description"):
                    last = prefix.rsplit(".", 1)[-1] if prefix else ""
                    name = PLACEHOLDERS.get(last, "<name>")
                    path = f"{prefix}.{name}"
                    if extra.get("properties") or extra.get("description"):
                        yield prefix, path, extra, False
                    yield from rec(extra, path)
    yield from rec(schema, "")


def key_paths(schema: dict) -> list[str]:
    """All documented key paths of the schema, in schema order."""
    return [path for _, path, _, _ in walk(schema)]


def tables(schema: dict) -> str:
    """Markdown: one table per object of the schema (top level, then each section and sub-section)."""
    groups: dict[str, list[tuple[str, dict, bool]]] = {}
    for section, path, node, req in walk(schema):
        groups.setdefault(section, []).append((path, node, req))
    out = []
    for section, rows in groups.items():
        title = f"`{section}`" if section else "top level"
        out.append(f"#### {title}\n")
        out.append("| key | type | unit | default | range / values | req. | meaning |")
        out.append("|---|---|---|---|---|---|---|")
        for path, node, req in rows:
            desc = node.get("description", node.get("title", "")) or FALLBACK.get(path, "")
            key = path.rsplit(".", 1)[-1]
            out.append(f"| `{path}` | {_cell(_type(node))} | {_cell(unit_of(key, desc))} | {_cell(_default(node))} "
                       f"| {_cell(_range(node))} | {'yes' if req else ''} | {_cell(desc)} |")
        out.append("")
    return "\n".join(out)


def update_readme(readme: Path = README, schema_path: Path = SCHEMA) -> None:
    """Replace the generated block of ``readme`` with freshly generated tables."""
    text = readme.read_text(encoding="utf-8")
    if BEGIN not in text or END not in text:
        raise SystemExit(f"{readme}: markers {BEGIN!r} / {END!r} not found")
    head, rest = text.split(BEGIN, 1)
    _, tail = rest.split(END, 1)
    block = tables(load_schema(schema_path))
    readme.write_text(f"{head}{BEGIN}\n<!-- generated by docs/tools/config_tables.py from "
                      f"workflow/schemas/config.schema.yaml; do not edit by hand -->\n\n{block}\n{END}{tail}",
                      encoding="utf-8")


def main(argv: list[str] | None = None) -> int:
    """Command line: print the tables, or ``--update`` config/README.md."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--update", action="store_true", help="rewrite the generated block of config/README.md")
    ap.add_argument("--keys", action="store_true", help="print the key paths only")
    args = ap.parse_args(argv)
    schema = load_schema()
    if args.update:
        update_readme()
    elif args.keys:
        print("\n".join(key_paths(schema)))
    else:
        sys.stdout.write(tables(schema))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
