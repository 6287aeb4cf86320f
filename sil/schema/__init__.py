"""The schemas of crmgen's input files, one pydantic model per file kind, and their JSON Schema files.

``design`` (vehicles/*.toml: generator/schema/design.py), ``scenario`` (scenarios/**/*.toml), ``campaign``
(campaigns/*.toml) and ``faults`` (the fault scenarios of scenarios/**/faults/), the last three here. Each loader
validates with its model (generator/schema/common.py's ``validate``) and reads typed objects from it.
``crmgen schema`` writes the JSON Schema of each (docs/schema/<kind>.schema.json), which TOML editors (Taplo,
Even Better TOML: .taplo.toml) use for completion and validation while a user types.
"""

from __future__ import annotations

import importlib
import json
from typing import Any

#: File kind -> (module of its model, the model's name, title of its JSON Schema).
KINDS = {
    "design": ("generator.schema.design", "Design", "crmgen design file"),
    "scenario": ("sil.schema.scenario", "Scenario", "crmgen scenario file"),
    "campaign": ("sil.schema.campaign", "Campaign", "crmgen campaign file"),
    "faults": ("sil.schema.faults", "FaultScenario", "crmgen fault scenario file"),
}
DIALECT = "https://json-schema.org/draft/2020-12/schema"


def model(kind: str):
    module, name, _ = KINDS[kind]
    return getattr(importlib.import_module(module), name)


def _partial(node: Any) -> Any:
    """A copy of a schema node with no key required, its references to the partial copies."""
    if isinstance(node, dict):
        return {k: ("#/$defs/Partial" + v.split("/")[-1] if k == "$ref" else _partial(v))
                for k, v in node.items() if k != "required"}
    if isinstance(node, list):
        return [_partial(v) for v in node]
    return node


def json_schema(kind: str) -> dict[str, Any]:
    """The JSON Schema of a file kind, as TOML editors read it.

    A file kind with ``extends`` (a design file may start from another) has its keys checked everywhere and the
    required ones required only of a file without ``extends``: the root's properties are those of a copy of the
    schema with nothing required, and a file without ``extends`` must also be valid against the whole schema."""
    body = model(kind).model_json_schema(by_alias=True, mode="validation")
    head = {"$schema": DIALECT, "title": KINDS[kind][2]}
    if "extends" not in body["properties"]:
        return {**head, **{k: v for k, v in body.items() if k != "title"}}
    defs = body.pop("$defs")
    whole = {k: v for k, v in body.items() if k != "title"}
    partial = {f"Partial{k}": _partial(v) for k, v in defs.items()}
    return {**head, "description": body.get("description", ""), "type": "object", "additionalProperties": False,
            "properties": _partial(body["properties"]),
            "if": {"not": {"required": ["extends"]}}, "then": {"$ref": "#/$defs/Whole"},
            "$defs": {**defs, **partial, "Whole": whole}}


def json_text(kind: str) -> str:
    """The JSON Schema file's text: two-space indent, one trailing newline, no machine-dependent content."""
    return json.dumps(json_schema(kind), indent=2, ensure_ascii=False) + "\n"


def file_name(kind: str) -> str:
    return f"{kind}.schema.json"
