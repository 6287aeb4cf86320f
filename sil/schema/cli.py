"""``crmgen schema [--out DIR] [--readme FILE ...] [--check]``: the input files' JSON Schemas and key tables."""

from __future__ import annotations

import argparse


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("schema", help="write the input files' JSON Schemas (for TOML editors) and key tables",
                       description="Write the JSON Schema of each input file kind (design, scenario, campaign, "
                                   "faults) as DIR/<kind>.schema.json, generated from the models that validate "
                                   "them (generator/schema/, sil/schema/), and rewrite the generated key tables of "
                                   "the given Markdown files. Exit 0 written or up to date, 1 with --check when a file "
                                   "differs from the generated one, 2 on bad input.")
    p.add_argument("--out", default="docs/schema", metavar="DIR", help="folder of the JSON Schemas (default "
                                                                         "docs/schema)")
    p.add_argument("--readme", action="append", default=[], metavar="FILE",
                   help="a Markdown file whose generated key tables are rewritten (repeatable)")
    p.add_argument("--check", action="store_true", help="only compare, write nothing")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from pathlib import Path

    from generator.errors import CrmgenError

    from . import KINDS, docs, file_name, json_text

    out = Path(args.out)
    if not out.is_dir():
        raise CrmgenError(f"schema: --out {out}: no such folder")
    stale = []
    for kind in KINDS:
        path = out / file_name(kind)
        text = json_text(kind)
        if not path.is_file() or path.read_text() != text:
            stale.append(str(path))
            if not args.check:
                path.write_text(text)
    for readme in map(Path, args.readme):
        if not readme.is_file():
            raise CrmgenError(f"schema: --readme {readme}: no such file")
        if not docs.tables_in(readme):
            raise CrmgenError(f"schema: --readme {readme}: holds no generated key table")
        text = readme.read_text()
        new = docs.replace_tables(text)
        if new != text:
            stale.append(str(readme))
            if not args.check:
                readme.write_text(new)
    verb = "differs from the generated one" if args.check else "written"
    for s in stale:
        print(f"crmgen schema: {s}: {verb}")
    return 1 if args.check and stale else 0
