"""What every input file's schema shares: the model base, the custom error, and one-line messages.

A schema is a pydantic model of the parsed TOML document. Its configuration makes it strict: an unknown key is
an error (``extra="forbid"``), a string is never coerced to a number nor a number to a boolean, and no number
may be infinite or NaN unless its field says so. A validation failure becomes one line,
``<file>: <key path>: <what was expected>``, with the key path dotted as in the file (``axes.lateral.Bp``,
``setpoint[1].t_s``).
"""

from __future__ import annotations

import re
import types
import typing
from collections.abc import Mapping
from typing import Any

from pydantic import BaseModel, ConfigDict, Tag, ValidationError
from pydantic_core import PydanticCustomError

from ..errors import AssumptionError


class Schema(BaseModel):
    """Base of every table of every input file: strict, closed, immutable; attribute docstrings are the docs."""

    model_config = ConfigDict(extra="forbid", strict=True, frozen=True, allow_inf_nan=False,
                              use_attribute_docstrings=True, validate_default=False)


#: Prefix of a union member's tag; the tag is part of pydantic's error location and dropped from the key path.
TAG = "~"


def fail(msg: str, key: str | None = None) -> PydanticCustomError:
    """An error of a validator: ``msg`` at the validated table, or at ``key`` (dotted) below it."""
    ctx = {"msg": msg}
    if key is not None:
        ctx["key"] = key
    return PydanticCustomError("crmgen", "{msg}", ctx)


def assumption(msg: str) -> PydanticCustomError:
    """A violated assumption of the paper, reported as AssumptionError rather than as a malformed file."""
    return PydanticCustomError("assumption", "{msg}", {"msg": msg})


def key_path(loc: tuple) -> str:
    """pydantic's error location as the file's key path: ``("setpoint", 1, "t_s")`` -> ``setpoint[1].t_s``."""
    out = ""
    for part in loc:
        if isinstance(part, int):
            out += f"[{part}]"
        elif part == "[key]" or str(part).startswith(TAG):
            continue
        else:
            out += f".{part}" if out else str(part)
    return out


def _unwrap(tp: Any) -> Any:
    """The type a field's annotation validates as, without Annotated and Optional."""
    while True:
        origin = typing.get_origin(tp)
        if origin is typing.Annotated:
            tp = typing.get_args(tp)[0]
        elif origin in (typing.Union, types.UnionType):
            args = [a for a in typing.get_args(tp) if a is not type(None)]
            if len(args) != 1:
                return tp
            tp = args[0]
        else:
            return tp


def _table_at(root: type[BaseModel], loc: tuple) -> type[BaseModel] | None:
    """The model class of the table at ``loc`` (None where no single model is there)."""
    tp: Any = root
    for part in loc:
        tp = _unwrap(tp)
        if isinstance(part, str) and part.startswith(TAG):
            # a tagged union's member: the one whose Tag is the part
            tp = next((a for a in typing.get_args(tp) if typing.get_origin(a) is typing.Annotated
                       and any(isinstance(m, Tag) and m.tag == part for m in a.__metadata__)), None)
            continue
        if isinstance(tp, type) and issubclass(tp, BaseModel):
            if part not in tp.model_fields:
                return None
            tp = tp.model_fields[part].annotation
        elif typing.get_origin(tp) is dict:
            tp = typing.get_args(tp)[1]
        elif typing.get_origin(tp) in (list, tuple):
            tp = typing.get_args(tp)[0]
        else:
            return None
    tp = _unwrap(tp)
    return tp if isinstance(tp, type) and issubclass(tp, BaseModel) else None


def known_keys(model: type[BaseModel]) -> list[str]:
    """The keys a table of ``model`` may have, as written in the file."""
    return sorted(f.alias or name for name, f in model.model_fields.items())


def _got(v: Any) -> str:
    return f"{type(v).__name__} {v!r}" if not isinstance(v, (dict, list)) else ("a table" if isinstance(v, dict)
                                                                               else "an array")


def _num(v: Any) -> str:
    return f"{v:g}" if isinstance(v, (int, float)) and not isinstance(v, bool) else repr(v)


def message(root: type[BaseModel], err: Mapping[str, Any]) -> tuple[str, str, str]:
    """(key path, message, kind) of one pydantic error of validating ``root``; kind is "file" or "assumption"."""
    kind, loc, ctx, v = err["type"], tuple(err["loc"]), err.get("ctx") or {}, err.get("input")
    if kind in ("crmgen", "assumption"):
        if "key" in ctx:
            loc = loc + tuple(int(t[1:-1]) if t.startswith("[") else t
                              for t in re.findall(r"\[\d+\]|[^.\[\]]+", ctx["key"]))
        return key_path(loc), ctx["msg"], "assumption" if kind == "assumption" else "file"
    if kind == "missing":
        text = "missing key"
    elif kind == "extra_forbidden":
        model = _table_at(root, loc[:-1])
        text = f"unknown key (known: {', '.join(known_keys(model))})" if model is not None else "unknown key"
    elif kind in ("float_type", "float_parsing"):
        text = f"expected a number, got {_got(v)}"
    elif kind in ("int_type", "int_parsing", "int_from_float"):
        text = f"expected an integer, got {_got(v)}"
    elif kind == "bool_type":
        text = f"expected true or false, got {_got(v)}"
    elif kind == "string_type":
        text = f"expected a string, got {_got(v)}"
    elif kind == "string_too_short":
        text = "expected a non-empty string"
    elif kind == "finite_number":
        text = f"must be finite, got {v!r}"
    elif kind in ("greater_than", "greater_than_equal", "less_than", "less_than_equal"):
        op, bound = {"greater_than": (">", "gt"), "greater_than_equal": (">=", "ge"), "less_than": ("<", "lt"),
                     "less_than_equal": ("<=", "le")}[kind]
        text = f"must be {op} {_num(ctx[bound])}, got {_num(v)}"
    elif kind == "literal_error":
        choices = ctx["expected"].replace("'", "").replace(" or ", ", ")
        text = f"expected one of {choices}, got {v!r}"
    elif kind in ("model_type", "dict_type", "model_attributes_type"):
        text = f"expected a table, got {_got(v)}"
    elif kind in ("list_type", "tuple_type"):
        text = f"expected an array, got {_got(v)}"
    elif kind == "too_short":
        text = f"expected at least {ctx['min_length']} entries, got {ctx['actual_length']}"
    elif kind == "too_long":
        text = f"expected at most {ctx['max_length']} entries, got {ctx['actual_length']}"
    elif kind == "value_error":
        text = str(ctx["error"])
    else:
        text = err["msg"]
    return key_path(loc), text, "file"


def validate(model: type[Schema], doc: dict[str, Any], src: str, error: type[Exception]) -> Any:
    """``model`` validated from the parsed file ``doc``; the first failure raises ``error`` (or AssumptionError)
    as ``"<src>: <key path>: <message>"``."""
    try:
        return model.model_validate(doc)
    except ValidationError as exc:
        where, text, kind = message(model, exc.errors(include_url=False)[0])
        cls = AssumptionError if kind == "assumption" else error
        raise cls(f"{src}: {where}: {text}" if where else f"{src}: {text}") from None
