"""`crmgen linearize --fdm jsbsim`: trim a JSBSim aircraft, linearise it two ways and write a design file.

    crmgen linearize --fdm jsbsim --aircraft f16 --mach 0.6 --altitude-ft 15000 --out vehicles/f16_m06_15kft.toml

Prints the plant (surfaces, their limits and where each comes from, what of the aircraft's FCS was bypassed),
the trim (kind and residuals), both linearisations' agreement, the dropped cross-coupling and the design axes'
Ap, Bp. Every bad input is a one-line error (exit 2).
"""

from __future__ import annotations

import argparse
import math
from pathlib import Path

from generator.errors import CrmgenError

from sil.plant.cli import out_file


def lateral_residual(plant, lin) -> str:
    """The roll and yaw accelerations the trim leaves, where balancing them takes more than LATERAL_SHARE_WARN of
    the aileron's or rudder's travel (the lateral B of the linearisation gives the deflections): one line, or ''.
    Beyond the whole travel there is no trim, and that is an error."""
    import numpy as np

    from sil.plant.errors import TrimError

    from .linearize import axis_matrices
    from .trim import LATERAL_SHARE_WARN

    tp = plant.trim_point
    _, Bp = axis_matrices(lin.A, lin.B, "lateral")         # rows beta, p, r, phi; columns aileron, rudder
    res = np.array([tp.residuals["pdot"], tp.residuals["rdot"]])
    try:
        du = np.linalg.solve(Bp[1:3], -res)
    except np.linalg.LinAlgError:
        return ""                                           # no lateral control to balance with: nothing to say
    shares = []
    for name, d in zip(("aileron", "rudder"), du):
        s = plant.surfaces[name]
        side = s.position_max_deg if d > 0.0 else -s.position_min_deg
        shares.append((name, float(d), abs(d) / side if side > 0.0 else float("inf")))
    worst = max(sh for _, _, sh in shares)
    if worst <= LATERAL_SHARE_WARN:
        return ""
    said = (f"the trim leaves p-dot {res[0]:+.3g} and r-dot {res[1]:+.3g} rad/s^2 (roll and yaw) unbalanced: "
            f"balancing them takes " + ", ".join(f"{d:+.2f} deg of {n} ({100 * sh:.0f} % of its travel)"
                                                  for n, d, sh in shares))
    if worst > 1.0:
        raise TrimError(f"no trim at Mach {tp.mach:g}, {tp.altitude_ft:g} ft, gamma {tp.gamma_deg:g} deg: {said}")
    return said


def differ(plant, lin, axis: str) -> str:
    """One line on where the two linearisations of ``axis`` differ, and what is known of why."""
    from .linearize import AGREE, known_cause

    row, col, a, b = lin.worst[axis]
    return (f"{axis}: the two linearisations differ by {lin.disagreement[axis]:.1e} of a row's largest entry "
            f"(beyond {AGREE:g}), most in d({row}-dot)/d({col}): central differences {a:.8g}, FGLinearization "
            f"{b:.8g}; the file carries the central differences; {known_cause(plant, axis, row)}")


def run(args: argparse.Namespace) -> int:
    import numpy as np

    from generator import model

    from . import design_file
    from .linearize import AGREE, axis_matrices, linearize
    from .plant import JsbsimPlant
    from .fit import fit
    from .tuning import TARGET_TAU_S, restate, tuning_defaults

    if not args.out:
        raise CrmgenError("linearize: --out FILE is required")
    if not args.aircraft:
        raise CrmgenError("linearize: --fdm jsbsim needs --aircraft NAME (e.g. f16)")
    for flag in ("effectiveness", "cg_shift_ft", "roll_scale"):
        if getattr(args, flag) != {"effectiveness": 1.0, "cg_shift_ft": 0.0, "roll_scale": 1.0}[flag]:
            raise CrmgenError(f"linearize: --{flag.replace('_', '-')} is an option of the GHV plant; a JSBSim "
                              f"design file is of the nominal aircraft (the SIL sets the knobs)")
    if args.roll_scale_controls or args.base != "vehicles/ghv_m6_80kft.toml":
        raise CrmgenError("linearize: --roll-scale-controls and --base are options of the GHV plant")
    if args.mach is None or args.altitude_ft is None:
        raise CrmgenError("linearize: --fdm jsbsim needs --mach and --altitude-ft")
    for flag, value in (("--mach", args.mach), ("--altitude-ft", args.altitude_ft), ("--gamma-deg", args.gamma_deg),
                        ("--fallback-limit-deg", args.fallback_limit_deg),
                        ("--fallback-rate-deg-s", args.fallback_rate_deg_s)):
        if not math.isfinite(value):
            raise CrmgenError(f"linearize: {flag} must be finite, got {value!r}")
    if args.max_residual_g is not None and not (math.isfinite(args.max_residual_g) and args.max_residual_g > 0.0):
        raise CrmgenError(f"linearize: --max-residual-g must be a positive number, got {args.max_residual_g!r}")
    if args.aircraft_dir is not None and not Path(args.aircraft_dir).is_dir():
        raise CrmgenError(f"linearize: --aircraft-dir {args.aircraft_dir!r}: not a folder")
    path = out_file(args.out)

    plant = JsbsimPlant(args.aircraft, aircraft_dir=args.aircraft_dir, fallback_limit_deg=args.fallback_limit_deg,
                        fallback_rate_deg_s=args.fallback_rate_deg_s, max_residual_g=args.max_residual_g)
    plant.trim(args.mach, args.altitude_ft, args.gamma_deg)
    lin = linearize(plant)
    lateral = lateral_residual(plant, lin)
    def tuning_for(tau_s, why_tau):
        tuning = tuning_defaults(plant, lin, tau_s, why_tau)
        design_file.apply_sets(tuning, args.set)
        restate(tuning, lin)
        return tuning

    def write(tuning, commands):
        design_file.write(path, args, plant, lin, tuning, lateral, commands)
        model.load(path)   # the file must be a valid design file; a failure here is a bug, shown as such
        return path

    user_set = {item.split(".")[1] for item in args.set if item.startswith("axes.") and ".lqr." in item.split("=")[0]}
    axes = {a: (design_file.AXES[a]["regulated"][3], TARGET_TAU_S[a]) for a in design_file.AXES}
    _, fitted = fit(write, tuning_for, axes, user_set)

    if not args.quiet:
        np.set_printoptions(precision=5, suppress=False, linewidth=120)
        for line in plant.describe():
            print(line)
        tp = plant.trim_point
        assert tp is not None                   # the plant was trimmed when it was made
        print(f"trim: {tp.summary()}")
        print("  residuals (ft/s^2, rad/s^2): " + ", ".join(f"{k} {v:.1e}" for k, v in tp.residuals.items()))
        if lateral:
            print(f"warning: {lateral}")
        print("linearisation: central differences against JSBSim's FGLinearization, largest difference "
              + ", ".join(f"{k} {v:.1e}" for k, v in lin.disagreement.items()) + " (of the row's largest entry)")
        for name, d in lin.disagreement.items():
            if d > AGREE:
                print(f"warning: {differ(plant, lin, name)}")
        print("dropped cross-coupling: " + ", ".join(f"{k} {v:.1e}" for k, v in lin.coupling.items()))
        for name in ("longitudinal", "lateral"):
            Ap, Bp = axis_matrices(lin.A, lin.B, name)
            print(f"{name}: Ap =\n{Ap}\nBp (per deg) =\n{Bp}")
        for note in fitted:
            print(f"fitted to the actuators: {note}")
        print(f"wrote {path}")
    return 0
