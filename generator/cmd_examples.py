"""``crmgen examples DIR``: copy the bundled design files, scenarios and campaigns into a folder to start from."""

from __future__ import annotations

import argparse

EXAMPLES = ("vehicles", "scenarios", "campaigns")


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("examples", help="copy the bundled designs, scenarios and campaigns into a folder",
                       description="Copy the design files (with their design records), SIL scenarios and "
                                   "campaigns that come with crmgen into DIR/vehicles, DIR/scenarios and "
                                   "DIR/campaigns, keeping their relative references. Files already there are "
                                   "not overwritten (one-line error).")
    p.add_argument("folder", metavar="DIR", help="where to put them (created if missing)")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    import shutil
    from pathlib import Path

    from . import resources
    from .errors import CrmgenError

    out = Path(args.folder)
    if out.exists() and not out.is_dir():
        raise CrmgenError(f"{out}: not a folder")
    pairs = []
    for name in EXAMPLES:
        src = resources.folder(name)
        for f in sorted(src.rglob("*")):
            if f.is_file() and "__pycache__" not in f.parts:
                pairs.append((f, out / name / f.relative_to(src)))
    clash = [dst for _, dst in pairs if dst.exists()]
    if clash:
        raise CrmgenError(f"{clash[0]}: exists already (and {len(clash) - 1} more): not overwritten"
                          if len(clash) > 1 else f"{clash[0]}: exists already: not overwritten")
    for src, dst in pairs:
        dst.parent.mkdir(parents=True, exist_ok=True)
        shutil.copyfile(src, dst)
    print(f"crmgen examples: {len(pairs)} files into {out}/{{{','.join(EXAMPLES)}}}")
    return 0
