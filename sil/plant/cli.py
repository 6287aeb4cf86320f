"""`crmgen linearize`: write a design file of the plant's own linearisation at a flight condition.

    crmgen linearize [--mach 6] [--altitude-ft 80000] [--effectiveness 0.6] [--cg-shift-ft 1.6]
                     [--roll-scale 0.1 [--roll-scale-controls]] [--base vehicles/ghv_m6_80kft.toml] --out FILE
    crmgen linearize --fdm jsbsim --aircraft NAME [--aircraft-dir DIR] --mach M --altitude-ft H [--gamma-deg G]
                     [--fallback-limit-deg 25] [--fallback-rate-deg-s 60] [--set KEY=VALUE] --out FILE

The output keeps every non-matrix setting of the base design file (LQR weights, adaptive and tuning settings,
signal ranges) and replaces the flight condition and, per axis, Ap, Bp, Cp, Cpz by the plant's linearisation
at its trim. It is checked with generator.model.load before the command succeeds. With knobs set, it also
prints Lambda and Psi of eq. (1) relative to the nominal vehicle's linearisation.

With ``--fdm jsbsim`` the plant is a JSBSim aircraft (sil/jsbsim, docs/jsbsim-plant.md) and the file is written
from scratch with starting tuning (sil/jsbsim/design_file.py); the GHV-only options are refused there.
"""

from __future__ import annotations

import argparse
import shlex
import sys
from pathlib import Path

DEFAULT_BASE = "vehicles/ghv_m6_80kft.toml"


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("linearize", help="write a design file of the 6-DOF plant's own linearisation",
                       description="Trim the GHV 6-DOF plant (or, with --fdm jsbsim, a JSBSim aircraft), linearise "
                                   "it and write a design file: for the GHV with the base file's settings and the "
                                   "plant's Ap, Bp, Cp, Cpz; for JSBSim with starting tuning.")
    p.add_argument("--fdm", choices=("ghv", "jsbsim"), default="ghv",
                   help="the plant: the GHV 6-DOF (default) or a JSBSim aircraft")
    p.add_argument("--aircraft", help="--fdm jsbsim: the aircraft (a folder of --aircraft-dir, default the "
                                      "aircraft installed with jsbsim, e.g. f16)")
    p.add_argument("--aircraft-dir", help="--fdm jsbsim: folder holding NAME/NAME.xml (a user's own aircraft)")
    p.add_argument("--gamma-deg", type=float, default=0.0, help="--fdm jsbsim: flight-path angle, deg (default 0)")
    p.add_argument("--fallback-limit-deg", type=float, default=25.0,
                   help="--fdm jsbsim: surface position limit where the aircraft's FCS defines none (default 25)")
    p.add_argument("--fallback-rate-deg-s", type=float, default=60.0,
                   help="--fdm jsbsim: surface rate limit where the aircraft's FCS defines none (default 60)")
    p.add_argument("--max-residual-g", type=float, default=None,
                   help="--fdm jsbsim: the largest translational acceleration the trim may leave unbalanced, g "
                        "(default 1: a frozen-point trim keeps its axial acceleration)")
    p.add_argument("--mach", type=float, default=None, help="flight Mach number (GHV default 6)")
    p.add_argument("--altitude-ft", type=float, default=None, help="geometric altitude, ft (GHV default 80000)")
    p.add_argument("--effectiveness", type=float, default=1.0, help="control effectiveness, fraction (paper 0.6)")
    p.add_argument("--cg-shift-ft", type=float, default=0.0, help="CG shift, ft, positive aft (paper 1.6)")
    p.add_argument("--roll-scale", type=float, default=1.0, help="scale of C_lb, C_lp, C_lr (paper 0.1)")
    p.add_argument("--roll-scale-controls", action="store_true", help="also scale C_lda, C_ldr by --roll-scale")
    p.add_argument("--base", default=DEFAULT_BASE,
                   help=f"design file whose settings are kept (default {DEFAULT_BASE}, the bundled Appendix design)")
    p.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                   help="override a setting of the base, KEY a dotted path, VALUE a TOML value "
                        "(e.g. axes.lateral.tuning.X22='\"eq34\"'); repeatable")
    p.add_argument("--out", help="design file to write (required)")
    p.add_argument("--quiet", action="store_true", help="print nothing on success")

    def one_line_error(message: str) -> None:
        print(f"crmgen linearize: {message}", file=sys.stderr)
        sys.exit(2)

    p.error = one_line_error  # argparse's own errors (bad number, unknown option) as one line, exit 2
    p.set_defaults(func=run)


def _base_file(base: str) -> str:
    """The base design file: as given, or the bundled Appendix design when it is the default (named by its
    repository path in the output, wherever crmgen is installed)."""
    if base == DEFAULT_BASE:
        from generator import resources

        return str(resources.folder("vehicles") / Path(DEFAULT_BASE).name)
    return base


def _command(args: argparse.Namespace) -> str:
    """The canonical command line that regenerates the output (recorded in its header)."""
    parts = ["crmgen", "linearize", "--mach", f"{args.mach:g}", "--altitude-ft", f"{args.altitude_ft:g}"]
    for flag, value, default in (("--effectiveness", args.effectiveness, 1.0), ("--cg-shift-ft", args.cg_shift_ft, 0.0),
                                 ("--roll-scale", args.roll_scale, 1.0)):
        if value != default:
            parts += [flag, f"{value:g}"]
    if args.roll_scale_controls:
        parts.append("--roll-scale-controls")
    if args.base != DEFAULT_BASE:
        parts += ["--base", args.base]
    for item in args.set:
        parts += ["--set", item]
    parts += ["--out", args.out]
    return " ".join(shlex.quote(p) for p in parts)


def _override(data: dict, item: str) -> None:
    """Apply one --set KEY=VALUE to the raw design data, in place."""
    import tomllib

    from generator.errors import CrmgenError

    key, sep, text = item.partition("=")
    path = key.strip().split(".")
    if not sep or not all(p.strip() for p in path):
        raise CrmgenError(f"linearize: --set {item!r}: expected KEY=VALUE with a dotted KEY")
    try:
        value = tomllib.loads(f"v = {text}")["v"]
    except tomllib.TOMLDecodeError as exc:
        raise CrmgenError(f"linearize: --set {key}: value {text!r} is not a TOML value ({exc})") from None
    table = data
    for i, part in enumerate(path[:-1]):
        nxt = table.get(part)
        if not isinstance(nxt, dict):
            raise CrmgenError(f"linearize: --set {key}: {'.'.join(path[:i + 1])} is not a table of the base")
        table = nxt
    table[path[-1]] = value


def out_file(out: str) -> Path:
    """``--out`` as a file to write: its folder must exist (the command creates none), and it must not be a
    folder itself; checked before the plant is trimmed."""
    from generator.errors import CrmgenError

    p = Path(out)
    if p.is_dir():
        raise CrmgenError(f"linearize: --out {out}: is a folder, expected the design file to write")
    if not p.parent.is_dir():
        raise CrmgenError(f"linearize: --out {out}: no folder {p.parent} (the command creates none)")
    return p


def run(args: argparse.Namespace) -> int:
    if args.fdm == "jsbsim":
        from sil.jsbsim.cli import run as run_jsbsim

        return run_jsbsim(args)
    return run_ghv(args)


def run_ghv(args: argparse.Namespace) -> int:
    """`crmgen linearize` of the GHV plant: the base design file with the plant's own Ap, Bp, Cp, Cpz at its
    trim written over its axes."""
    from generator import model, tomlio
    from generator.errors import DesignFileError

    from .config import PlantConfig
    from .linearize import jacobian
    from .trim import trim

    path, unc = _ghv_arguments(args)
    base_file = _base_file(args.base)
    base = model.load(base_file)
    _check_ghv_axes(base, args.base)
    raw = tomlio.read_extending(base_file, DesignFileError)   # the base file's settings as written
    for item in args.set:
        _override(raw, item)
    tp = trim(PlantConfig(uncertainty=unc), args.mach, args.altitude_ft)
    A, B = jacobian(tp)
    out, results = _ghv_design(args, base, raw, unc, tp, A, B)
    path.write_text(tomlio.dumps(out, header=_ghv_header(args, tp)))
    model.load(path)   # the file must be a valid design file; a failure here is a bug, shown as such
    if not args.quiet:
        _print_ghv(args, unc, tp, results)
        print(f"wrote {path}")
    return 0


def _ghv_arguments(args: argparse.Namespace):
    """The output file and the uncertainty of a GHV linearisation; refuses the JSBSim-only options, a missing
    --out and a condition that is not finite. Sets the default condition (Mach 6, 80,000 ft) in ``args``."""
    import math

    from generator.errors import CrmgenError

    from .uncertainty import Uncertainty

    if not args.out:
        raise CrmgenError("linearize: --out FILE is required")
    jsbsim_only = (("--aircraft", args.aircraft is not None), ("--aircraft-dir", args.aircraft_dir is not None),
                   ("--gamma-deg", args.gamma_deg != 0.0), ("--fallback-limit-deg", args.fallback_limit_deg != 25.0),
                   ("--fallback-rate-deg-s", args.fallback_rate_deg_s != 60.0),
                   ("--max-residual-g", args.max_residual_g is not None))
    for flag, given in jsbsim_only:
        if given:
            raise CrmgenError(f"linearize: {flag} needs --fdm jsbsim")
    path = out_file(args.out)
    args.mach = 6.0 if args.mach is None else args.mach
    args.altitude_ft = 80000.0 if args.altitude_ft is None else args.altitude_ft
    for name in ("mach", "altitude_ft"):
        if not math.isfinite(getattr(args, name)):
            raise CrmgenError(f"linearize: --{name.replace('_', '-')} must be finite")
    try:
        unc = Uncertainty(effectiveness=args.effectiveness, cg_shift_ft=args.cg_shift_ft,
                          roll_scale=args.roll_scale, roll_scale_controls=args.roll_scale_controls)
    except ValueError as exc:
        raise CrmgenError(f"linearize: {exc}") from None
    return path, unc


def _check_ghv_axes(base, name: str) -> None:
    """The base file's axes must be the plant's: its axis names, states and inputs, outputs among the states."""
    from generator.errors import DesignFileError

    from .linearize import AXES

    for axis_name, axis in base.axes.items():
        if axis_name not in AXES:
            raise DesignFileError(f"{name}: axes.{axis_name}: the plant linearises only the axes "
                                  f"{', '.join(sorted(AXES))}")
        states, inputs = AXES[axis_name]
        have = tuple(s.name for s in axis.states)
        if have != states:
            raise DesignFileError(f"{name}: axes.{axis_name}.states: the plant's are {list(states)}, got "
                                  f"{list(have)}")
        have = tuple(s.name for s in axis.inputs)
        if have != inputs:
            raise DesignFileError(f"{name}: axes.{axis_name}.inputs: the plant's are {list(inputs)}, got "
                                  f"{list(have)}")
        for key, sigs in (("outputs", axis.outputs), ("regulated", axis.regulated)):
            for s in sigs:
                if s.name not in states:
                    raise DesignFileError(f"{name}: axes.{axis_name}.{key}: {s.name!r} is not a state of the axis "
                                          f"({', '.join(states)}); the plant measures states directly")


def _ghv_design(args, base, raw: dict, unc, tp, A, B) -> tuple[dict, dict]:
    """The design file's document: the base file's settings with the condition and each axis' Ap, Bp, Cp, Cpz
    of the linearisation; and (Ap, Bp) per axis."""
    import numpy as np

    from .linearize import AXES, axis_matrices

    out = dict(raw)
    out["vehicle"] = f"{base.vehicle}_linearized"
    out["description"] = (f"GHV 6-DOF plant (sil/plant) linearised at Mach {args.mach:g}, {args.altitude_ft:g} ft, "
                          f"{unc.describe()}; settings from {args.base}")
    cond = dict(raw.get("condition", {}))
    cond.update(mach=float(args.mach), altitude_ft=float(args.altitude_ft),
                dynamic_pressure_psf=round(tp.qbar_psf, 3), elevator_trim_deg=round(tp.surfaces_deg[0], 4))
    out["condition"] = cond
    out["axes"] = {k: dict(v) for k, v in raw["axes"].items()}
    results = {}
    for name, axis in base.axes.items():
        states, _ = AXES[name]
        Ap, Bp = axis_matrices(A, B, name)
        Cp = np.array([[1.0 if s == o.name else 0.0 for s in states] for o in axis.outputs])
        Cpz = np.array([[1.0 if s == o.name else 0.0 for s in states] for o in axis.regulated])
        sig = lambda M: [[float(f"{v:.10g}") for v in row] for row in M]  # noqa: E731 (FD noise is ~1e-10)
        out["axes"][name].update(Ap=sig(Ap), Bp=sig(Bp), Cp=Cp.tolist(), Cpz=Cpz.tolist())
        results[name] = (Ap, Bp)
    return out, results


def _ghv_header(args, tp) -> str:
    import math

    return (f"Generated by `{_command(args)}` from the GHV 6-DOF plant (sil/plant, docs/ghv-model.md): the plant's "
            f"own\nlinearisation at its trim (alpha {math.degrees(tp.alpha_rad):.4f} deg, elevator "
            f"{tp.surfaces_deg[0]:.4f} deg, thrust {tp.thrust_lbf:.2f} lbf, residual {tp.residual:.1e}).\n"
            f"Settings other than the condition and Ap, Bp, Cp, Cpz are those of {args.base}. "
            "Regenerate, do not edit.")


def _print_ghv(args, unc, tp, results: dict) -> None:
    """The trim and each axis' matrices; with an uncertain plant, its Lambda and Psi against the nominal one."""
    import math

    import numpy as np

    from .config import PlantConfig
    from .linearize import axis_matrices, jacobian, lambda_psi
    from .trim import trim
    from .uncertainty import Uncertainty

    np.set_printoptions(precision=5, suppress=False, linewidth=120)
    print(f"trim: Mach {args.mach:g}, {args.altitude_ft:g} ft, {unc.describe()}: alpha "
          f"{math.degrees(tp.alpha_rad):.4f} deg, elevator {tp.surfaces_deg[0]:.4f} deg, thrust "
          f"{tp.thrust_lbf:.2f} lbf, qbar {tp.qbar_psf:.2f} psf, residual {tp.residual:.1e}")
    nominal = None
    if unc != Uncertainty():
        nominal = jacobian(trim(PlantConfig(), args.mach, args.altitude_ft))
    for name, (Ap, Bp) in results.items():
        print(f"{name}: Ap =\n{Ap}\nBp =\n{Bp}")
        if nominal is not None:
            A0, B0 = axis_matrices(*nominal, name)
            lp = lambda_psi(A0, B0, Ap, Bp)
            print(f"  against the nominal plant: Lambda =\n{lp.Lambda}\n  Psi (n_p x m) =\n{lp.Psi}\n"
                  f"  ||Psi||_2 = {lp.psi_norm:.4g}, unmatched ||dA - B Psi^T|| = {lp.psi_residual:.3g}, "
                  f"||B1 - B0 Lambda|| = {lp.lambda_residual:.3g}")
