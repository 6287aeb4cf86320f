"""``crmgen sil``: fly scenarios with the generated flight code in the loop.

    crmgen sil run scenarios/a_nominal_baseline.toml [...] [--design FILE | --gen DIR] [--numeric float32|fixed]
                   [--mode inproc|process] [--out build/sil] [--duration S]
    crmgen sil build [--design FILE | --gen DIR] [--numeric ...]     (codecs + FCU only)
    crmgen mavlink-dialect (--out DIR | --install)                    (the ground link's dialect for other tools)

``run`` generates the flight code of the design into ``<out>/gen/<numeric>`` (or takes ``--gen``), builds the
FCU into ``<out>/fcu/<numeric>``, flies each scenario into ``<out>/<scenario>/`` (float32) or
``<out>/fixed/<scenario>/`` and writes ``summary.md`` beside them. A diverged scenario is a result, not an
error: the exit code is 0 when every run completed.
"""

from __future__ import annotations

import argparse

from generator.codegen import backends

# The design flown when none is given: the bundled GHV design (generator/resources.py finds it, installed or in a
# checkout; `crmgen examples DIR` writes a copy to edit).
DEFAULT_DESIGN = "ghv_m6_80kft_linearized.toml"


def default_design() -> str:
    from generator import resources

    return str(resources.folder("vehicles") / DEFAULT_DESIGN)


def register(subparsers) -> None:
    p = subparsers.add_parser("sil", help="software-in-the-loop: fly scenarios against a 6-DOF plant",
                              description="Fly the generated flight code in lockstep against the plant each scenario "
                                          "names (the GHV 6-DOF, or a JSBSim aircraft), over virtual CAN "
                                          "(in-process) or MAVLink HIL (separate process).")
    sub = p.add_subparsers(dest="sil_command", metavar="SUBCOMMAND", required=True)

    def common(q):
        g = q.add_mutually_exclusive_group()
        g.add_argument("--design", default=None,
                       help=f"design file to generate from (default: the bundled {DEFAULT_DESIGN}, of which "
                            "`crmgen examples DIR` writes a copy)")
        g.add_argument("--gen", default=None, help="use flight code already generated in this directory")
        q.add_argument("--numeric", default=backends.default().name, choices=backends.names(), help="back-end")
        q.add_argument("--out", default="build/sil", help="output directory (default build/sil)")

    r = sub.add_parser("run", help="fly scenario files")
    r.add_argument("scenarios", nargs="+", help="scenario files (TOML)")
    common(r)
    r.add_argument("--mode", default="inproc", choices=("inproc", "process"),
                   help="inproc: FCU library over virtual CAN (default); process: FCU executable over MAVLink HIL")
    r.add_argument("--duration", type=float, default=None, help="shorten every flight to this many seconds")
    r.add_argument("--pace", type=float, default=None,
                   help="run at most this many times real time (1: live); the results do not change")
    r.add_argument("--gcs", "--gcs-mirror", dest="gcs", default=None, metavar="127.0.0.1:PORT",
                   help="an outside ground station listening there, e.g. MAVProxy with "
                        "--master=udpin:127.0.0.1:PORT: the FCU sends it its telemetry and serves what it sends "
                        "back (set-points, mode, parameters); use with --pace 1 to fly live")
    r.add_argument("--signing-key", default=None, metavar="FILE",
                   help="MAVLink 2 message signing on both ground links with the key in FILE (64 hex digits, or a "
                        "passphrase as MAVProxy's `signing setup PASSPHRASE` takes it): the FCU takes only "
                        "commands signed with it and signs what it sends; no default key")
    r.add_argument("--one-core", action="store_true",
                   help="run the simulator and the FCU process on one CPU (the lowest this process may use): the "
                        "lockstep then costs no cross-core wake-up per message (separate-process mode about 3x "
                        "faster on a 2-core VM); the results do not change")
    r.set_defaults(func=cmd_run)
    b = sub.add_parser("build", help="generate the codecs and build the FCU")
    common(b)
    b.set_defaults(func=cmd_build)

    d = subparsers.add_parser("mavlink-dialect", help="the ground link's MAVLink dialect, for outside tools",
                              description="Write the SIL's MAVLink dialect (sil/mavlink/crmgen.xml with the "
                                          "pymavlink message definitions it includes, mavgen's Python module and C "
                                          "headers) into a folder, or install it into this environment's "
                                          "pymavlink, where MAVProxy (--dialect=crmgen) and mavutil "
                                          "(dialect=\"crmgen\") find it.")
    g = d.add_mutually_exclusive_group(required=True)
    g.add_argument("--out", default=None, help="folder to write into (created)")
    g.add_argument("--install", action="store_true",
                   help="install as pymavlink.dialects.v20.crmgen in the running Python's pymavlink")
    d.set_defaults(func=cmd_dialect)


def out_folder(path, option: str = "--out"):
    """``path`` as a folder to write into: an error naming it if it exists and is not a folder."""
    from pathlib import Path

    from .build import BuildError

    p = Path(path)
    if p.exists() and not p.is_dir():
        raise BuildError(f"{option} {p}: exists and is not a folder")
    return p


def install_dialect(dialects):
    """The dialect's pymavlink module and XML into ``dialects`` (pymavlink's ``dialects`` folder): as
    ``v20.crmgen``, and the same MAVLink 2 module as ``v10.crmgen``, where mavutil looks without MAVLINK20 set
    (the dialect's message ids are above 255, which MAVLink 1 cannot carry: there is no MAVLink 1 module to
    make). Returns the v20 folder."""
    import tempfile
    from pathlib import Path

    from .build import dialect_xml, mavgen

    dialects = Path(dialects)
    with tempfile.TemporaryDirectory() as tmp:
        xml = dialect_xml(Path(tmp))
        mavgen(xml, "Python3", Path(tmp) / "crmgen.py")
        for version in ("v20", "v10"):
            for name in ("crmgen.py", "crmgen.xml"):
                (dialects / version / name).write_bytes((Path(tmp) / name).read_bytes())
    return dialects / "v20"


def cmd_dialect(args: argparse.Namespace) -> int:
    from .build import INCLUDED_XML, _mavlink_xml_dir, dialect_xml, mavgen

    if args.install:
        dest = install_dialect(_mavlink_xml_dir().parent)
        print(f"crmgen mavlink-dialect: installed {dest / 'crmgen.py'} (pymavlink.dialects.v20.crmgen, and as "
              f"v10.crmgen): mavproxy.py --dialect=crmgen, mavutil.mavlink_connection(..., dialect=\"crmgen\")")
        return 0
    out = out_folder(args.out)
    xml = dialect_xml(out)
    mavgen(xml, "Python3", out / "crmgen.py")
    mavgen(xml, "C", out / "c")
    print(f"crmgen mavlink-dialect: {xml} (with {', '.join(INCLUDED_XML)} "
          f"beside it: `mavgen.py --lang=C --wire-protocol=2.0 {xml}` works there), {out / 'crmgen.py'} (pymavlink "
          f"module), {out / 'c'} (C headers)")
    return 0


def _build(args):
    from pathlib import Path

    from .build import build, codegen

    out = Path(args.out)
    if args.gen is not None:
        gen = Path(args.gen)
    else:
        gen = out / "gen" / args.numeric
        codegen(Path(args.design or default_design()), gen, args.numeric)
    b = build(gen, out / "fcu" / args.numeric)
    if b.numeric != args.numeric:
        from .build import BuildError
        raise BuildError(f"{gen}/manifest.json: numeric back-end is {b.numeric!r}, --numeric asked {args.numeric!r}")
    return b


def cmd_build(args: argparse.Namespace) -> int:
    out_folder(args.out)
    b = _build(args)
    print(f"crmgen sil build: {b.lib} and {b.exe} ({b.numeric}, from {b.gen})")
    return 0


def cmd_run(args: argparse.Namespace) -> int:
    from pathlib import Path

    from . import report, runner, scenario

    from .scenario import ScenarioError

    for opt in ("duration", "pace"):
        v = getattr(args, opt)
        if v is not None and not v > 0:
            raise ScenarioError(f"--{opt}: must be > 0, got {v:g}")
    mirror = None
    if args.gcs is not None:
        from .ground import loopback_address
        mirror = loopback_address(args.gcs, "--gcs")
    key = None
    if args.signing_key is not None:
        from .signing import load_key
        key = load_key(args.signing_key)
    out_folder(args.out)
    scenarios = [scenario.load(p) for p in args.scenarios]   # every file checked before anything flies
    names = [s.name for s in scenarios]
    if len(set(names)) != len(names):
        raise ScenarioError(f"{scenarios[0].path}: two scenarios named the same ({', '.join(names)})")
    # the plant of every scenario decided (the design's, sil/plantspec.py) before anything is generated or built
    from . import plantspec

    if args.gen is not None:
        from .build import load_manifest

        designed = plantspec.of_manifest(load_manifest(Path(args.gen)))
    else:
        designed = plantspec.of_design_file(args.design or default_design())
    for sc in scenarios:
        plantspec.decide(sc, *designed)
    if args.one_core:
        import os
        os.sched_setaffinity(0, {min(os.sched_getaffinity(0))})   # the FCU process inherits it
    b = _build(args)
    from .build import period_us

    for sc in scenarios:   # an input delay that is no whole number of the flight code's periods, before any flight
        sc.input_delay_samples(period_us(b.manifest))
    out = Path(args.out) if args.numeric == backends.default().name else Path(args.out) / args.numeric
    if args.mode == "process":
        out = out / "process"
    results = []
    for sc in scenarios:
        r = runner.run(sc, b, out / sc.name, mode=args.mode, duration_s=args.duration, pace=args.pace,
                       gcs_mirror=mirror, signing_key=key)
        m = report.write(r)
        results.append((r, m))
        state = f"DIVERGED at {m['t_end_s']:.3f} s ({r.reason})" if m["diverged"] else f"flew {m['t_end_s']:.2f} s"
        print(f"crmgen sil: {sc.name}: {r.plant}, {r.trim}")
        print(f"crmgen sil: {sc.name}: {state}; {report.tracking(sc, m, report.schedule(r))}; "
              f"{report.surfaces_line(m)}, ||Theta|| {m['theta_norm_end']:.3g}; CAN {m['can_frames_sent']} sent / "
              f"{m['can_frames_rejected']} rejected, MAVLink {m['mavlink_msgs']}; {m['realtime_factor']:.1f}x "
              f"real time -> {out / sc.name}")
    design = b.manifest.get("design_file", str(b.gen))
    report.summary(results, out / "summary.md", b.numeric, design)
    print(f"crmgen sil: summary {out / 'summary.md'}")
    return 0
