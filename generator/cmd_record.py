"""``crmgen record DESIGN [-o FILE] [--check] [--force]``: write, refresh or check a design's record."""

from __future__ import annotations

import argparse


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("record", help="write or check the design record codegen works from",
                       description="Synthesise a design file and write its design record (the numbers of its "
                                   "flight code, x.toml -> x.record.json beside it), which codegen makes the same "
                                   "bytes from on any machine. An existing record that a fresh synthesis still "
                                   "matches is kept as it is. Exit 0 written or up to date, 1 with --check when the "
                                   "record is stale or missing, 2 on bad input.")
    p.add_argument("design", help="design file (TOML)")
    p.add_argument("-o", "--output", default=None, metavar="FILE",
                   help="record file (default: beside the design file, x.toml -> x.record.json)")
    p.add_argument("--check", action="store_true", help="only check the record against a fresh synthesis")
    p.add_argument("--force", action="store_true",
                   help="write this machine's numbers even where the record still matches them")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    import sys
    from pathlib import Path

    from . import design, record

    out = Path(args.output) if args.output else record.path_for(args.design)
    fresh = record.build(design.run(args.design))
    stale = None
    if out.exists():
        try:
            record.check(fresh, record.read(out), out, args.design)
        except record.RecordError as exc:
            stale = str(exc)
    else:
        stale = f"{out}: no design record (write it with `crmgen record {args.design}`)"
    if args.check:
        if stale:
            print(f"crmgen record: {stale}", file=sys.stderr)
            return 1
        print(f"crmgen record: {out} matches a fresh synthesis of {args.design} (tolerance {record.TOLERANCE:g})")
        return 0
    if stale is None and not args.force:
        print(f"crmgen record: {out} is up to date (a fresh synthesis matches it within {record.TOLERANCE:g}): "
              "kept as it is")
        return 0
    if not out.parent.is_dir():
        raise record.RecordError(f"{out}: folder {out.parent} does not exist")
    record.write(fresh, out)
    print(f"crmgen record: {args.design} -> {out}")
    for line in record.summary(fresh):
        print(line)
    return 0
