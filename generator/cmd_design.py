"""`crmgen design FILE [--json OUT]`: synthesise a design file, print the report, optionally write JSON."""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("design", help="synthesise a design file: checks, LQR, S1/L, certificate, margins",
                       description="Synthesise a design file and print the report (exit 1 if the certificate "
                                   "fails, 2 on bad input).")
    p.add_argument("file", help="design file (TOML)")
    p.add_argument("--json", metavar="OUT", help="write the design object as JSON ('-' for stdout)")
    p.add_argument("--quiet", action="store_true", help="no report on stdout")
    p.set_defaults(func=run)


def write_json(design: dict, out: str) -> None:
    text = json.dumps(design, indent=1, sort_keys=True, allow_nan=False) + "\n"
    if out == "-":
        sys.stdout.write(text)
        return
    path = Path(out)
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(text)


def run(args: argparse.Namespace) -> int:
    from . import design, report

    d = design.run(args.file)
    if not args.quiet and args.json != "-":
        print(report.render(d))
    if args.json:
        write_json(d, args.json)
    return 0 if d["certificate_ok"] else 1
