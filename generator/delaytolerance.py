"""The input delay each controller tolerates, measured by flying: `python -m generator.delaytolerance DESIGN`.

The design-time flight check's flights (generator/flightcheck.py: the float64 model of the flight code, its
limiters, the design's linear plant by zero-order hold around the stated trim) are flown with the plant's input
delayed by d whole samples, d = 0, 1, 2, ...: the command steps of 50 % of each command range toward both ends,
baseline and adaptive, at full effectiveness and at the design's uncertain effectiveness
(``requirements.effectiveness``). A controller tolerates d samples when every holdable one of its flights with
delays 0 to d passes the flight check's criterion (neither diverged, nor a limit cycle, nor not settled, nor
more than 2 % off its command at the end). The tolerated delay is the largest such d, in samples and in s.

This is the linear design plant, not the SIL's nonlinear vehicle: no actuator or sensor dynamics beyond the
delay, no cross-coupling between axes.
"""

from __future__ import annotations

import argparse
import math
import sys

import numpy as np

from . import flightcheck
from .flightcheck import Flight


def tolerated(design: dict, axis: str, max_samples: int, d=None, min_samples: int = 0) -> dict:
    """Per (effectiveness, adaptive): the largest whole-sample delay every flight up to which passes, with the
    first failing delay's outcome (delays min_samples to max_samples flown; below min_samples taken as passing,
    for a check of a known edge)."""
    from .codegen import discretize

    ax = design["axes"][axis]
    req = ax.get("requirements") or {}
    unc = float(req.get("effectiveness", 0.5))
    d = d or discretize.build(design, axis)
    u_trim = flightcheck.trim_of(design, axis)
    Cpz = np.array(ax["Cpz"], dtype=float)
    duration = req.get("duration_s")
    if duration is None:
        duration = min(30.0, max(8.0, 6.0 * flightcheck.nominal_settling_s(d, Cpz, horizon_s=5.0)))
    configs = [(e, a) for e in (1.0, unc) for a in (False, True)]
    cases, delays = [], []
    for k in range(min_samples, max_samples + 1):
        for e, a in configs:
            for j in range(d.n_e):
                for sign in (1, -1):
                    cases.append(Flight(j, 0.5, sign, e, a))
                    delays.append(k)
    t, Z, R, U, left = flightcheck.fly(d, cases, duration, u_trim, Cpz, np.array(delays))
    span = d.u_max - d.u_min
    fails: dict = {}
    holds: dict = {}
    for b, c in enumerate(cases):
        key = (c.output, c.sign, c.effectiveness)
        if key not in holds:
            rv = np.zeros(d.n_e)
            rv[c.output] = R[b]
            ss = flightcheck.steady_state(d, c.effectiveness, rv, u_trim)
            holds[key] = ss is not None and bool(np.all(ss[1] >= d.u_min) and np.all(ss[1] <= d.u_max))
        if not holds[key]:
            continue
        res = flightcheck.evaluate(d, c, t, Z[:, b], R[b], U[:, b, :], bool(left[b]), True, span)
        if res["outcome"] != "ok":
            cfg = (c.effectiveness, c.adaptive)
            if cfg not in fails or delays[b] < fails[cfg][0]:
                fails[cfg] = (delays[b], res["outcome"])
    out = []
    for e, a in configs:
        first, why = fails.get((e, a), (None, None))
        n = max_samples if first is None else first - 1
        out.append({"effectiveness": e, "adaptive": a, "samples": n, "seconds": n * d.T,
                    "first_failure": None if first is None else {"samples": first, "outcome": why},
                    "searched_to": max_samples})
    return {"axis": axis, "rate_hz": 1.0 / d.T, "duration_s": duration, "controllers": out}


def table(design: dict, results: list[dict]) -> str:
    rows = ["| axis | effectiveness | baseline tolerates | adaptive tolerates | adaptive / baseline | "
            "linear delay margin (sampled, output feedback) | first failure (samples) |",
            "|---|---|---|---|---|---|---|"]
    for r in results:
        dm = design["axes"][r["axis"]]["robustness"]["output_feedback"]["sampled"]["delay_margin_s"]
        by: dict = {}
        for c in r["controllers"]:
            by.setdefault(c["effectiveness"], {})[c["adaptive"]] = c
        for e, pair in by.items():
            b, a = pair[False], pair[True]
            cell = lambda c: (f"{1e3 * c['seconds']:.1f} ms ({c['samples']})"
                              + ("" if c["first_failure"] else f" or more (searched to {c['searched_to']})"))
            ratio = f"{a['samples'] / b['samples']:.0%}" if b["samples"] > 0 else "-"
            why = "; ".join(f"{k}: {c['first_failure']['outcome']} at {c['first_failure']['samples']}"
                            for k, c in (("baseline", b), ("adaptive", a)) if c["first_failure"])
            rows.append(f"| {r['axis']} | {e:.0%} | {cell(b)} | {cell(a)} | {ratio} | "
                        f"{1e3 * dm['value']:.1f} ms ({dm['samples']}) | {why} |")
    return "\n".join(rows)


def main(argv: list[str] | None = None) -> int:
    from . import design as design_mod
    from .errors import CrmgenError

    p = argparse.ArgumentParser(prog="python -m generator.delaytolerance", description=__doc__.splitlines()[0])
    p.add_argument("design")
    p.add_argument("--factor", type=float, default=2.0,
                   help="search delays up to this multiple of the linear sampled delay margin (default 2)")
    args = p.parse_args(argv)
    try:
        dsg = design_mod.run(args.design)
    except CrmgenError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    results = []
    for name, ax in dsg["axes"].items():
        dm = (ax.get("robustness") or {}).get("output_feedback", {}).get("sampled") or {}
        dmv = (dm.get("delay_margin_s") or {}).get("samples")
        if not isinstance(dmv, int):
            print(f"{args.design}: axes.{name}: no sampled delay margin (the sampled loop is unstable or has none)",
                  file=sys.stderr)
            continue
        results.append(tolerated(dsg, name, max(2, int(math.ceil(args.factor * (dmv + 1))))))
    print(table(dsg, results))
    return 0


if __name__ == "__main__":
    sys.exit(main())
