"""Key tables of the input files for the READMEs, generated from their JSON Schemas (so from the models).

One row per key, dotted as in the file (``axes.NAME.lqr.Q``): what values it takes (type, bounds, choices,
default) and its description. A README holds a table between the two markers of :func:`markers`; ``crmgen
schema --readme FILE`` rewrites it there and tests/test_schema.py checks that it is the generated one.
"""

from __future__ import annotations

import json
import re
from collections.abc import Callable
from pathlib import Path
from . import KINDS, json_schema

#: The placeholder a table of key-value pairs uses for a key of the user's choosing, by table.
NAME = {"axes": "NAME", "condition": "NAME", "noise": "CHANNEL"}


def markers(kind: str) -> tuple[str, str]:
    return (f"<!-- key table of the {kind} file: generated from its schema by `crmgen schema --readme`, "
            f"do not edit -->", f"<!-- end of the {kind} key table -->")


def _resolve(s: dict, root: dict) -> dict:
    while "$ref" in s:
        s = root["$defs"][s["$ref"].split("/")[-1]]
    return s


def _num(v: float) -> str:
    return f"{v:g}" if isinstance(v, float) else str(v)


def _value(s: dict, root: dict) -> str:
    """What a key takes, in words: type, bounds, choices."""
    s = _resolve(s, root)
    if "const" in s:
        return json.dumps(s["const"])
    if "enum" in s:
        return " or ".join(json.dumps(v) for v in s["enum"])
    if "anyOf" in s or "oneOf" in s:
        parts = [_value(x, root) for x in s.get("anyOf", s.get("oneOf", [])) if x.get("type") != "null"]
        return " or ".join(dict.fromkeys(parts))
    t = s.get("type")
    if t in ("number", "integer"):
        word = "number" if t == "number" else "integer"
        lo = ("[", s["minimum"]) if "minimum" in s else ("(", s["exclusiveMinimum"]) if "exclusiveMinimum" in s \
            else None
        hi = ("]", s["maximum"]) if "maximum" in s else (")", s["exclusiveMaximum"]) if "exclusiveMaximum" in s \
            else None
        if lo and hi:
            return f"{word} in {lo[0]}{_num(lo[1])}, {_num(hi[1])}{hi[0]}"
        if lo:
            return f"{word} {'>=' if lo[0] == '[' else '>'} {_num(lo[1])}"
        if hi:
            return f"{word} {'<=' if hi[0] == ']' else '<'} {_num(hi[1])}"
        return word
    if t == "string":
        return "string"
    if t == "boolean":
        return "true or false"
    if t == "array":
        items = _resolve(s.get("items", {}), root)
        if "properties" in items:
            return "[{" + ", ".join(items["properties"]) + "}]"
        if "oneOf" in items or "anyOf" in items:
            return "[[tables]], one of: " + "; ".join(_table_words(x, root)
                                                       for x in items.get("oneOf") or items.get("anyOf") or [])
        if items.get("type") == "array":
            return "matrix (list of rows)"
        if "prefixItems" in s or ("minItems" in s and s.get("minItems") == s.get("maxItems")):
            return f"[{', '.join([_value(items, root)] * s['minItems'])}]"
        if "enum" in items:
            return f"list, each {_value(items, root)}"
        return f"list of {_value(items, root)}s"
    if t == "object" and "properties" in s:
        return _table_words(s, root)
    return t or "any"


def _table_words(s: dict, root: dict) -> str:
    s = _resolve(s, root)
    props = s.get("properties", {})
    kind = props.get("kind", props.get("dist", {}))
    head = json.dumps(kind["const"]) if "const" in kind else json.dumps(kind.get("enum", ["?"])[0]) if kind else ""
    rest = [k for k in props if k not in ("kind", "dist")]
    return f"{head} {{{', '.join(rest)}}}".strip()


def _default(s: dict) -> str:
    if "default" not in s or s["default"] in (None, {}, "", []):
        return ""
    d = s["default"]
    if isinstance(d, dict):
        return ""
    return f"; default {json.dumps(d) if not isinstance(d, float) else _num(d)}"


def _cell(text: str) -> str:
    return re.sub(r"\s+", " ", text).replace("|", "\\|").strip()


def rows(kind: str) -> list[tuple[str, str, str]]:
    """(key, value, description) of every key of the file kind, in schema order."""
    root = json_schema(kind)
    out: list[tuple[str, str, str]] = []

    def walk(s: dict, prefix: str, last: str) -> None:
        s = _resolve(s, root)
        if s.get("type") == "object" and "properties" in s:
            for k, sub in s["properties"].items():
                key = f"{prefix}.{k}" if prefix else k
                r = _resolve(sub, root)
                if r.get("type") == "object" and ("properties" in r or isinstance(r.get("additionalProperties"),
                                                                                  dict)):
                    out.append((f"[{key}]", "table", sub.get("description") or r.get("description", "")))
                    walk(r, key, k)
                elif "anyOf" in sub and any("$ref" in x for x in sub["anyOf"]) and \
                        all(x.get("type") == "null" or "$ref" in x for x in sub["anyOf"]):
                    ref = next(x for x in sub["anyOf"] if "$ref" in x)
                    out.append((f"[{key}]", "table, optional", sub.get("description", "")))
                    walk(ref, key, k)
                else:
                    out.append((key, _value(sub, root) + _default(sub), sub.get("description", "")))
        elif isinstance(s.get("additionalProperties"), dict):
            sub = s["additionalProperties"]
            key = f"{prefix}.{NAME.get(last, 'NAME')}"
            r = _resolve(sub, root)
            if "properties" in r:
                out.append((f"[{key}]", "table", r.get("description", "")))
                walk(r, key, last)
            else:
                out.append((key, _value(sub, root), sub.get("description", "")))

    walk(root, "", "")
    return out


def key_table(kind: str) -> str:
    """The Markdown key table of a file kind, with its markers."""
    begin, end = markers(kind)
    lines = [begin, "| key | value | meaning, units |", "|---|---|---|"]
    lines += [f"| `{k}` | {_cell(v)} | {_cell(d)} |" for k, v, d in rows(kind)]
    return "\n".join([*lines, end]) + "\n"


def _literally(text: str) -> Callable[[re.Match], str]:
    return lambda _: text


def replace_tables(text: str, kinds=None) -> str:
    """``text`` with every generated key table in it replaced by the current one."""
    for kind in kinds or KINDS:
        begin, end = markers(kind)
        pattern = re.compile(re.escape(begin) + r".*?" + re.escape(end) + r"\n", re.S)
        # the table as a literal replacement (a function: re would read backslashes in it as escapes)
        text = pattern.sub(_literally(key_table(kind)), text)
    return text


def tables_in(path: Path) -> list[str]:
    """The kinds whose generated key table ``path`` holds."""
    text = path.read_text()
    return [k for k in KINDS if markers(k)[0] in text]


def check(path: Path) -> list[str]:
    """Kinds whose table in ``path`` differs from the generated one."""
    text = path.read_text()
    return [k for k in tables_in(path) if key_table(k) not in text]


__all__ = ["check", "key_table", "markers", "replace_tables", "rows", "tables_in"]
