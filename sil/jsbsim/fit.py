"""Fit the starting tuning of a JSBSim design file to the aircraft's actuators, judged by the flight check.

The starting tuning (sil/jsbsim/tuning.py) asks every aircraft for the same command ranges (q +-0.5 rad/s,
phi +-1.2 rad) and response (state-feedback step time constants 0.25 s and 0.6 s). A light aircraft's elevator
cannot hold 0.5 rad/s at the design's uncertain effectiveness, and a transport's slow, rate-limited ailerons
cannot follow a 0.6 s roll loop without a limit cycle. So ``crmgen linearize`` designs the file it wrote and
flies the design-time flight check (generator/flightcheck.py) on it, and where a flight fails:

* a step the surfaces cannot hold narrows that axis' command range to 90 % of what they hold, from the flight
  check's steady state (trim and uncertainty included);
* a flight that limit-cycles, does not settle or diverges slows that axis' loop: its time constant times 1.6
  (the surfaces' rate limits are then followed);

and writes the file again, at most FIT_ROUNDS times. Each change is said in the file beside its key and on the
command's output; a setting given with --set is never changed. What still fails is left to ``crmgen design``,
which reports it (the certificate fails, or warns as the file chooses); a file that does not design at all (an
assumption of the paper fails, e.g. a transmission zero in the right half-plane) is written as it is.
"""

from __future__ import annotations

import math

import numpy as np

from generator.errors import CrmgenError

FIT_ROUNDS = 6
SLOWER = 1.6
HOLD_SHARE = 0.9


def _sig2(x: float) -> float:
    """x rounded down to two significant digits (a command range a reader can take in)."""
    if x <= 0.0:
        return 0.0
    e = math.floor(math.log10(x)) - 1
    return math.floor(x / 10.0 ** e) * 10.0 ** e


def holdable_range(design: dict, axis: str, flights: list[dict]) -> float | None:
    """The largest command magnitude the surfaces hold at rest in every failing direction and effectiveness,
    times HOLD_SHARE (None when no flight failed as not holdable)."""
    from generator import flightcheck
    from generator.codegen import discretize

    bad = [f for f in flights if f["outcome"] == "not holdable"]
    if not bad:
        return None
    d = discretize.build(design, axis)
    trim = flightcheck.trim_of(design, axis)
    best = math.inf
    for f in bad:
        r = np.zeros(d.n_e)
        r[f["output"]] = f["command"]
        ss = flightcheck.steady_state(d, f["effectiveness"], r, trim)
        if ss is None:
            continue
        du = ss[1] - trim                      # linear in the command: the share of it the surfaces allow
        room = np.where(du > 0, d.u_max - trim, d.u_min - trim)
        with np.errstate(divide="ignore", invalid="ignore"):
            share = np.where(np.abs(du) > 0, room / du, np.inf)
        best = min(best, abs(f["command"]) * float(np.min(share)))
    return None if not math.isfinite(best) else HOLD_SHARE * best


def fit(write, tuning_for, axes: dict, user_set: set[str]) -> tuple[dict, list[str]]:
    """Write, design and fly the file until its flight check passes or FIT_ROUNDS are spent.

    ``write(tuning, commands)`` writes the file and returns its path; ``tuning_for(tau_s, why_tau)`` gives the
    starting tuning for those time constants; ``axes``: {axis: (default cmd_max, default time constant s)};
    ``user_set``: the axes whose LQR weights were set on the command line (their speed is left alone).
    Returns (commands, notes): the command ranges written and what was changed, one line each."""
    from generator import design

    tau = {a: t for a, (_, t) in axes.items()}
    cmd = {a: c for a, (c, _) in axes.items()}
    why_tau: dict[str, str] = {}
    commands: dict[str, tuple[float, str]] = {}
    notes: list[str] = []
    for _ in range(FIT_ROUNDS):
        path = write(tuning_for(tau, why_tau), commands)
        try:
            d = design.run(path)
        except CrmgenError as exc:     # the design fails before any flight (an assumption): crmgen design says so
            notes.append(f"not fitted: the file does not design ({exc})")
            break
        changed = False
        for axis in axes:
            fc = d["axes"][axis].get("flight_check")
            if not fc or fc["ok"]:
                continue
            flights = fc["flights"]
            hold = holdable_range(d, axis, flights)
            if hold is not None and hold < cmd[axis] * 0.999:
                new = _sig2(hold)
                name, unit = fc["outputs"][0], d["axes"][axis]["signals"]["regulated"][0]["unit"]
                why = (f"command range +-{new:g} {unit}: the surfaces hold {hold / HOLD_SHARE:.3g} {unit} at rest "
                       f"at {fc['effectiveness']:.0%} effectiveness with the trim (90 % of that; "
                       f"+-{axes[axis][0]:g} asked for more, the flight check's steady state)")
                cmd[axis] = new
                commands[axis] = (new, why)
                notes.append(f"{axis}: {name} {why}")
                changed = True
                continue
            moving = [f for f in flights if f["outcome"] in ("limit cycle", "not settled", "diverged")]
            if moving and axis not in user_set:
                old = tau[axis]
                tau[axis] = float(f"{old * SLOWER:.3g}")
                kinds = sorted({f["outcome"] for f in moving})
                why_tau[axis] = (f"slowed from {axes[axis][1]:g} s until the flight check's steps fly ("
                                 f"{', '.join(kinds)} at {old:g} s: the surfaces' rate limits)")
                notes.append(f"{axis}: time constant {old:g} s -> {tau[axis]:g} s ({', '.join(kinds)} in the flight "
                             "check)")
                changed = True
        if not changed:
            break
    return commands, notes
