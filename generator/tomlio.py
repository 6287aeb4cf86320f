"""Reading TOML input files (design files, scenarios, campaigns) with one-line errors that name the file."""

from __future__ import annotations

import tomllib
from pathlib import Path
from typing import Any


def read(path: str | Path, error: type[Exception], what: str = "file") -> dict[str, Any]:
    """Parse a TOML file; every failure becomes ``error("<path>: <reason>")``.

    Parameters
    ----------
    path : the file
    error : exception class raised (a CrmgenError subclass, so the CLI prints one line)
    what : the kind of file, for the message ("no such design file")
    """
    p = str(path)
    try:
        with open(p, "rb") as fh:
            return tomllib.load(fh)
    except FileNotFoundError:
        raise error(f"{p}: no such {what}") from None
    except IsADirectoryError:
        raise error(f"{p}: is a directory, not a {what}") from None
    except tomllib.TOMLDecodeError as exc:
        raise error(f"{p}: not valid TOML: {exc}") from None
    except OSError as exc:
        raise error(f"{p}: cannot read: {exc.strerror}") from None


def check_top(path: str | Path, doc: dict[str, Any], known, error: type[Exception], schema: int = 1) -> None:
    """The checks every input file starts with: no unknown top-level key, and ``schema`` equal to ``schema``.

    Raises ``error("<path>: <key>: <reason>")``.
    """
    for k in sorted(doc):
        if k not in known:
            raise error(f"{path}: {k}: unknown key (known: {', '.join(sorted(known))})")
    if doc.get("schema") != schema:
        raise error(f"{path}: schema: expected {schema}, got {doc.get('schema')!r}")


def merge(base: dict[str, Any], over: dict[str, Any]) -> dict[str, Any]:
    """Deep merge: tables merge key by key, any other value of ``over`` replaces the one of ``base``."""
    out = dict(base)
    for k, v in over.items():
        if isinstance(v, dict) and isinstance(out.get(k), dict):
            out[k] = merge(out[k], v)
        else:
            out[k] = v
    return out


def read_extending(path: str | Path, error: type[Exception], what: str = "file", depth: int = 0) -> dict[str, Any]:
    """Like :func:`read`, following ``extends = "other.toml"`` (relative to the file) and merging over it."""
    path = Path(path)
    data = read(path, error, what)
    if "extends" in data:
        base = data.pop("extends")
        if not isinstance(base, str):
            raise error(f"{path}: extends: expected a file name, got {base!r}")
        if depth > 4:
            raise error(f"{path}: extends: chain deeper than 5 files")
        data = merge(read_extending(path.parent / base, error, what, depth + 1), data)
    return data
