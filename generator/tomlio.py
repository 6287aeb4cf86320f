"""Reading TOML input files with one-line errors that name the file, and writing TOML (the one writer)."""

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


def dumps(data: dict[str, Any], header: str = "", notes: dict[str, str] | None = None) -> str:
    """TOML text of ``data`` (tomlkit), laid out for review: the one writer of crmgen's TOML files.

    Keys in the order of ``data``; a table's plain keys before its sub-tables. An array of tables is one inline
    table ``{ k = v }`` per line, an array of arrays one row per line (a matrix reads as a matrix and diffs by
    row), any other array one line. Numbers are written as Python writes them (the shortest text that reads back
    as the same float), so a value round-trips exactly; numpy scalars and arrays are taken as Python ones.

    Parameters
    ----------
    data : the document
    header : comment lines at the top of the file (without the ``#``)
    notes : {dotted key: text}: comment lines just above the key (for a table, above its header)
    """
    import tomlkit
    import tomlkit.items

    notes = notes or {}

    def plain(v: Any) -> Any:
        if hasattr(v, "tolist"):            # numpy scalar or array
            v = v.tolist()
        if isinstance(v, tuple):
            v = list(v)
        return v

    def comment(container, text: str) -> None:
        for line in text.split("\n"):
            container.add(tomlkit.comment(line.rstrip()) if line.strip() else tomlkit.ws("#\n"))

    def value(v: Any):
        v = plain(v)
        if isinstance(v, dict):
            t = tomlkit.inline_table()
            t.update({k: value(x) for k, x in v.items()})
            body = t.value.body        # "{ k = v }": a space inside each brace, as the rest of the files have it
            if body:
                body[0][1].trivia.indent = " "
                body[-1][1].trivia.trail = " "
            return t
        if isinstance(v, list):
            a = tomlkit.array()
            a.extend([value(x) for x in v])
            if v and all(isinstance(plain(x), (dict, list)) for x in v):
                a.multiline(True)
            return a
        return v

    def is_table(v: Any) -> bool:
        return isinstance(v, dict)

    def fill(container, table: dict, path: str) -> None:
        for k, v in table.items():            # plain keys first: a key after a sub-table would belong to it
            if not is_table(v):
                if f"{path}{k}" in notes:
                    comment(container, notes[f"{path}{k}"])
                container.add(k, value(v))
        for k, v in table.items():
            if is_table(v):
                plain_keys = any(not is_table(x) for x in v.values())
                sub = tomlkit.table(is_super_table=not plain_keys and f"{path}{k}" not in notes)
                fill(sub, v, f"{path}{k}.")
                if f"{path}{k}" in notes:           # between the blank line and the table's header (set once
                    first = isinstance(container, tomlkit.items.Table) and container.is_super_table() \
                        and not len(container)      # the super table's own blank line is before it
                    sub.trivia.indent = ("" if first else "\n") + "".join(  # the table is filled: tomlkit
                        f"# {line}".rstrip() + "\n" for line in notes[f"{path}{k}"].split("\n"))  # indents by it)
                container.add(k, sub)

    doc = tomlkit.document()
    if header:
        comment(doc, header)
    fill(doc, data, "")
    return tomlkit.dumps(doc)
