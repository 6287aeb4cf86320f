"""`crmgen linearize --fdm jsbsim`: a schema-1 design file from a JSBSim aircraft's trim and linearisation.

The file carries the trim (kind and residuals in its header), [plant] (what the SIL needs to rebuild the
plant), the design axes' Ap, Bp (central differences, cross-checked with FGLinearization; both agreements and
the dropped cross-coupling in the header), the surfaces' position and rate limits as the plant has them, and
starting tuning with a comment per default saying how it was chosen (``tuning_defaults``). It is written by
generator.tomlio.dumps, with a comment above each tuning default; ``generator.model.load`` checks it before the
command succeeds.
"""

from __future__ import annotations

import math
import shlex
import textwrap
from typing import Any
from pathlib import Path

import numpy as np

from generator import tomlio
from generator.errors import CrmgenError

from .cli import differ
from .linearize import AGREE, Linearization, axis_matrices
from .tuning import SET

#: Design axes: states, inputs, measured outputs (with declared ranges), regulated output and command range.
AXES: dict[str, dict[str, Any]] = {
    "longitudinal": {"prefix": "lon", "states": (("alpha", "rad"), ("q", "rad/s")), "inputs": ("elevator",),
                     "outputs": (("q", "rad/s", -2.0, 2.0),), "regulated": ("q", "rad/s", -0.5, 0.5)},
    "lateral": {"prefix": "lat", "states": (("beta", "rad"), ("p", "rad/s"), ("r", "rad/s"), ("phi", "rad")),
                "inputs": ("aileron", "rudder"),
                "outputs": (("p", "rad/s", -6.0, 6.0), ("r", "rad/s", -2.0, 2.0), ("phi", "rad", -3.2, 3.2)),
                "regulated": ("phi", "rad", -1.2, 1.2)},
}
OUTPUT_RANGE_NOTE = {
    "longitudinal": "declared ranges: q +-2 rad/s (115 deg/s) is beyond any pitch rate of a manned fighter; the "
                    "command q_cmd +-0.5 rad/s (29 deg/s)",
    "lateral": "declared ranges: p +-6 rad/s (344 deg/s, above a fighter's peak roll rate), r +-2 rad/s, phi +-3.2 "
               "rad (a full turn of the wrapped angle); the command phi_cmd +-1.2 rad (69 deg)",
}


def _ten(value):
    """Numbers to 10 significant digits (the linearisation agrees to about 1e-9), -0 as 0; the rest as it is."""
    if isinstance(value, bool) or isinstance(value, str):
        return value
    if isinstance(value, (int, np.integer)):
        return int(value)
    if isinstance(value, (float, np.floating)):
        v = float(value)
        return v if math.isinf(v) else float(f"{v:.10g}") + 0.0
    if isinstance(value, (list, tuple, np.ndarray)):
        return [_ten(v) for v in value]
    if isinstance(value, dict):
        return {k: _ten(v) for k, v in value.items()}
    raise TypeError(type(value))


def rounded_rows(Ap: np.ndarray, Bp: np.ndarray, digits: int = 8) -> tuple[np.ndarray, np.ndarray]:
    """Ap and Bp with each row of each rounded to ``digits`` significant digits of that row's largest entry: the
    two linearisations agree to about 1e-9 of it, so the digits below are differencing noise (they move with the
    trim's last digits), and dropping them keeps the file the same where only that noise changes."""
    def rounded(M: np.ndarray) -> np.ndarray:
        out = np.empty_like(M)
        for i, row in enumerate(M):
            big = float(np.abs(row).max())
            q = 10.0 ** (math.floor(math.log10(big)) - digits + 1) if big > 0.0 else 1.0
            out[i] = np.round(row / q) * q + 0.0
        return out

    return rounded(Ap), rounded(Bp)


def command_line(args) -> str:
    """The canonical command that regenerates the file (its header records it)."""
    parts = ["crmgen", "linearize", "--fdm", "jsbsim", "--aircraft", args.aircraft]
    if args.aircraft_dir:
        parts += ["--aircraft-dir", args.aircraft_dir]
    parts += ["--mach", f"{args.mach:g}", "--altitude-ft", f"{args.altitude_ft:g}"]
    if args.gamma_deg != 0.0:
        parts += ["--gamma-deg", f"{args.gamma_deg:g}"]
    for flag, value, default in (("--fallback-limit-deg", args.fallback_limit_deg, 25.0),
                                 ("--fallback-rate-deg-s", args.fallback_rate_deg_s, 60.0),
                                 ("--max-residual-g", args.max_residual_g, None)):
        if value != default:
            parts += [flag, f"{value:g}"]
    for item in args.set:
        parts += ["--set", item]
    parts += ["--out", args.out]
    return " ".join(shlex.quote(p) for p in parts)


def vehicle_name(aircraft: str, mach: float, altitude_ft: float) -> str:
    """e.g. f16_m06_15kft: the aircraft, the Mach number without its point, the altitude in kft."""
    m = f"{mach:g}".replace(".", "")
    h = f"{altitude_ft / 1000.0:g}".replace(".", "p")
    name = "".join(c if c.isalnum() else "_" for c in aircraft.lower())
    name = name if name[:1].isalpha() else f"a_{name}"
    return f"{name}_m{m}_{h}kft"


def write(path: Path, args, plant, lin: Linearization, tuning: dict, lateral: str = "",
          commands: dict | None = None) -> str:
    """Write the design file and return its text (``lateral``: the warning on the trim's roll and yaw
    residuals, if any; ``commands``: {axis: (cmd_max, why)}, the command range +-cmd_max where it is not the
    default of AXES)."""
    commands = commands or {}
    tp = plant.trim_point
    res = ", ".join(f"{k} {v:.1e}" if abs(v) >= 1e-12 else f"{k} < 1e-12" for k, v in tp.residuals.items())
    header = (f"Generated by `{command_line(args)}`\n"
              f"from JSBSim {_jsbsim_version()}'s aircraft {args.aircraft!r} through a copy whose flight control "
              f"passes the flight code's surface\ncommands through rate-limited actuators (docs/jsbsim-plant.md). "
              f"Regenerate, do not edit.\n"
              f"Trim: {tp.summary()}.\n"
              f"  residuals (ft/s^2, rad/s^2): {res}; throttle fcs/throttle-cmd-norm {tp.throttle_cmd:.6f}.\n"
              + ("".join(line + "\n" for line in textwrap.wrap(lateral + ".", 114, initial_indent="  warning: ",
                                                              subsequent_indent="    ")) if lateral else "")
              + "Linearisation: central differences (written below), cross-checked with JSBSim's FGLinearization: "
              "largest difference\n  " + ", ".join(f"{k} {_below(v)}" for k, v in lin.disagreement.items())
              + " of the row's largest entry"
              + ".\n"
              + "".join("\n".join(textwrap.wrap(differ(plant, lin, k) + ".", 114, initial_indent="  warning: ",
                                                 subsequent_indent="    ")) + "\n"
                        for k, v in lin.disagreement.items() if v > AGREE)
              + "Dropped cross-coupling (||other axis' columns|| / ||own [Ap Bp]||, 2-norms): "
              + ", ".join(f"{k} {v:.1e}" for k, v in lin.coupling.items()) + "."
              + "".join("\n" + line for line in plant.describe()[1:]))
    name = vehicle_name(args.aircraft, args.mach, args.altitude_ft)
    notes = {"plant": "The nonlinear plant the SIL rebuilds to fly this design.",
             "plant.rate_hz": "JSBSim's integration rate (a whole multiple of flight_code.rate_hz)",
             "condition.axial_acceleration_ft_s2": "dV/dt left at trim (non-zero only for a frozen-point trim)"}
    pl = {"fdm": "jsbsim", "aircraft": args.aircraft}
    if args.aircraft_dir:
        pl["aircraft_dir"] = str(Path(args.aircraft_dir).resolve())
        notes["plant.aircraft_dir"] = ("the folder the aircraft was read from, resolved: the SIL flies the aircraft "
                                       "there")
    pl.update(gamma_deg=float(args.gamma_deg), rate_hz=plant.rate_hz, fallback_limit_deg=float(args.fallback_limit_deg),
              fallback_rate_deg_s=float(args.fallback_rate_deg_s))
    if args.max_residual_g is not None:
        pl["max_residual_g"] = float(args.max_residual_g)
        notes["plant.max_residual_g"] = "the trim's bound on unbalanced acceleration, g (--max-residual-g; default 1)"
    doc: dict[str, Any] = {"schema": 1, "vehicle": name,
           "description": f"JSBSim {args.aircraft} linearised at Mach {args.mach:g}, {args.altitude_ft:g} ft, gamma "
                          f"{args.gamma_deg:g} deg ({tp.kind} trim)",
           "plant": pl,
           "condition": {"mach": float(args.mach), "altitude_ft": float(args.altitude_ft),
                         "dynamic_pressure_psf": round(tp.qbar_psf, 4), "airspeed_ft_s": round(tp.airspeed_ft_s, 4),
                         "alpha_trim_deg": round(tp.alpha_deg, 6), "elevator_trim_deg": round(tp.surfaces_deg[0], 6),
                         "throttle_trim": round(tp.throttle_cmd, 6),
                         "axial_acceleration_ft_s2": round(tp.axial_ft_s2, 6)},
           "flight_code": {"rate_hz": 400.0},
           "axes": {}}
    for axis, spec in AXES.items():
        Ap, Bp = rounded_rows(*axis_matrices(lin.A, lin.B, axis))
        states = [s for s, _ in spec["states"]]
        t = tuning[axis]
        key = f"axes.{axis}"
        notes[key] = OUTPUT_RANGE_NOTE[axis]
        notes[f"{key}.inputs"] = ("surface limits: those of the plant's actuators, per side (see the header for "
                                  "where each comes from)")
        z, unit, lo, hi = spec["regulated"]
        if axis in commands:
            hi, notes[f"{key}.regulated"] = commands[axis]
            lo = -hi
        ax = {"prefix": f"{name.split('_m')[0]}_{spec['prefix']}",
              "states": [{"name": s, "unit": u} for s, u in spec["states"]],
              "inputs": [{"name": s, "unit": "deg", "min": round(plant.surfaces[s].position_min_deg, 4),
                          "max": round(plant.surfaces[s].position_max_deg, 4),
                          "rate_max": round(plant.surfaces[s].rate_limit_deg_s, 4)} for s in spec["inputs"]],
              "outputs": [{"name": s, "unit": u, "min": lo_, "max": hi_} for s, u, lo_, hi_ in spec["outputs"]],
              "regulated": [{"name": z, "unit": unit, "cmd_min": lo, "cmd_max": hi}],
              "Ap": Ap, "Bp": Bp,
              "Cp": [[1.0 if s == o[0] else 0.0 for s in states] for o in spec["outputs"]],
              "Cpz": [[1.0 if s == z else 0.0 for s in states]]}
        for section in ("lqr", "adaptive", "tuning", "tuning.L"):
            table: dict[str, Any] = ax
            for part in section.split("."):
                table = table.setdefault(part, {})
            for k, (value, why) in t[section].items():
                table[k] = value
                notes[f"{key}.{section}.{k}"] = why
        doc["axes"][axis] = ax
    text = tomlio.dumps(_ten(doc), header=header, notes=notes)
    path.write_text(text)         # its folder was checked before the trim (sil.plant.cli.out_file)
    return text


def _below(x: float) -> str:
    """A differencing-noise figure as the power of ten it stays below ("< 1e-9"): its digits are noise."""
    return f"< 1e{math.floor(math.log10(x)) + 1}" if x > 0.0 else "0"


def _jsbsim_version() -> str:
    import jsbsim

    return jsbsim.__version__


def apply_sets(tuning: dict, items: list[str]) -> None:
    """--set axes.AXIS.SECTION.KEY=VALUE on the tuning (the only settings a user changes in this file)."""
    import tomllib

    for item in items:
        key, sep, text = item.partition("=")
        parts = key.strip().split(".")
        if not sep or len(parts) < 4 or parts[0] != "axes" or parts[1] not in tuning:
            raise CrmgenError(f"linearize: --set {item!r}: expected axes.AXIS.SECTION.KEY=VALUE with AXIS one of "
                              f"{', '.join(tuning)}")
        section, leaf = ".".join(parts[2:-1]), parts[-1]
        if section not in tuning[parts[1]] or leaf not in tuning[parts[1]][section]:
            known = ", ".join(f"{s}.{k}" for s, kv in tuning[parts[1]].items() for k in kv)
            raise CrmgenError(f"linearize: --set {key}: not a tuning key of the generated file (keys: {known})")
        try:
            value = tomllib.loads(f"v = {text}")["v"]
        except tomllib.TOMLDecodeError as exc:
            raise CrmgenError(f"linearize: --set {key}: value {text!r} is not a TOML value ({exc})") from None
        tuning[parts[1]][section][leaf] = (value, f"{SET} (--set {key}=...)")
