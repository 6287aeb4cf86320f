"""``crmgen codegen FILE -o DIR [--numeric BACKEND] [--force] [--axis NAME]``.

The back-ends (``--numeric``) are the registry's: generator/codegen/backends."""

from __future__ import annotations

import argparse


def register(subparsers) -> None:
    from . import backends

    p = subparsers.add_parser("codegen", help="generate the C99 flight code of a design",
                              description="Generate C99 flight code (one module per axis), the runtime and "
                                          "manifest.json from a design file.")
    p.add_argument("design", help="design file (TOML)")
    p.add_argument("-o", "--output", default="build/gen", help="output directory (default build/gen)")
    p.add_argument("--numeric", default=backends.default().name, choices=backends.names(),
                   help=f"back-end (default {backends.default().name})")
    p.add_argument("--force", action="store_true",
                   help="generate even if a certificate or the discrete closed-loop check fails")
    p.add_argument("--axis", action="append", default=None, help="generate this axis only (repeatable)")
    p.add_argument("--record", default=None, metavar="FILE",
                   help="the design record to generate from (default: the design file's, x.toml -> "
                        "x.record.json, when it exists; it is held to a fresh synthesis)")
    p.set_defaults(func=run)


def _fmt_margin(m: dict) -> str:
    """As `crmgen design` prints a margin (generator/report.py): a missing lower gain margin is -inf dB (no gain
    reduction destabilises the loop), a missing upper one +inf."""
    g = m["gain_margin_db"]
    f = lambda x, inf: inf if x is None else f"{x:+.1f}"  # noqa: E731
    pm = m["phase_margin_deg"]
    return f"[{f(g[0], '-inf')}, {f(g[1], 'inf')}] dB, {'inf' if pm is None else f'{pm:.1f}'} deg"


def run(args: argparse.Namespace) -> int:
    import sys
    from pathlib import Path

    from .. import record
    from .generate import generate
    from .reference import QUANTISATION_SHARE
    from .render import write_outputs

    res = record.resolve(args.design, args.record)
    design = res.record
    gen = generate(design, numeric=args.numeric, force=args.force, axes=args.axis,
                   record_source=res.path.name if res.path else None)
    names = write_outputs(Path(args.output), gen.files, gen.manifest, gen.record_text)
    print(f"crmgen codegen: {design['design_file']} -> {args.output} ({args.numeric}, {design['rate_hz']:g} Hz)")
    if res.path:
        print(f"  from the design record {res.path} (held to a fresh synthesis within {record.TOLERANCE:g})")
    else:
        print(f"crmgen codegen: note: {args.design} has no design record ({record.path_for(args.design)}): the "
              f"numbers are this machine's synthesis; `crmgen record {args.design}` keeps them", file=sys.stderr)
    for r in gen.axes:
        mg = r.loop.margins
        line = f"  {r.name:<13} {r.prefix}.c/.h  spectral radius {r.loop.rho:.6f}"
        print(line)
        if mg and "discrete" in mg:
            for kind in ("singular_value", "classical"):
                print(f"    {kind:<15} continuous {_fmt_margin(mg['continuous'][kind])}  ->  "
                      f"discrete {_fmt_margin(mg['discrete'][kind])}")
        q = r.quantisation
        print(f"    quantisation: max |u - u_float64| = {q['max_command_difference_deg']:.3g} deg "
              f"(of {q['max_command_deg']:.3g} deg) on {q['scenario']}")
        if q.get("step"):
            s = q["step"]
            print(f"    quantisation: {100 * s['max_command_difference_deg'] / s['max_command_deg']:.3g} % of the "
                  f"command response ({s['max_command_difference_deg']:.3g} of {s['max_command_deg']:.3g} deg) on "
                  f"{s['scenario']} (limit {100 * QUANTISATION_SHARE:g} %)")
        for line in r.backend.summary(r.formats):
            print("    " + line)
    print("  files: " + " ".join(names))
    for w in gen.warnings:
        print(f"  warning: {w}")
    return 0
