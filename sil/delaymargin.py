"""The input delay each controller tolerates in the SIL: `python -m sil.delaymargin` (``make delay-margin-sil``).

Each row flies one scenario's plant (nominal, or with the paper's uncertainty: its ``[plant]`` knobs) with the
FCU in baseline only (adaptation off) or adaptive, through the SIL in-process (the FCU over CAN and the MAVLink
ground link, the 6-DOF plant with its actuators; ``--mode process``: the FCU as a process over MAVLink HIL),
with the surface commands delayed on their way to the plant by d whole flight-code periods (the scenario key
``plant.input_delay_ms``, applied by the flight core).

Criterion: a flight **meets** it when it keeps the vehicle for the scenario's whole duration (no envelope
exit, no non-finite state, the plant's state never leaves its model), its roll angle settles within the
scenario's settling band (5 % of the step) no later than ``SETTLED_BY_S`` before the end and stays there, and its
roll overshoot is at most ``MAX_OVERSHOOT_PCT``. The tolerated delay is the largest d such that every delay
0, 1, ..., d meets the criterion: found by bisection between 0 and ``MAX_SAMPLES`` (one period resolution, 2.5 ms
at 400 Hz), then every delay below the edge not flown by the bisection is flown to confirm it. A row whose
flight without delay fails is reported as tolerating nothing; one that meets the criterion at ``MAX_SAMPLES``
as tolerating at least that.
"""

from __future__ import annotations

import argparse
import sys
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np

from generator.codegen import backends
from generator.errors import CrmgenError

from .flight import MODES

#: Roll overshoot allowed, % of the step.
MAX_OVERSHOOT_PCT = 25.0
#: The roll angle must be inside the settling band, for good, this long before the end of the flight, s.
SETTLED_BY_S = 2.0
#: The bisection's upper end, flight-code periods (100 ms at 400 Hz).
MAX_SAMPLES = 40
#: The SIL's design, and the scenarios the rows fly (the nominal plant; the paper's uncertain plant).
DESIGN = "vehicles/ghv_m6_80kft_linearized.toml"
SCENARIOS = ("scenarios/a_nominal_baseline.toml", "scenarios/c_uncertain_adaptive.toml")
#: The same authors' 2013 gain-scheduled study's figures, for comparison.
PAPER_2013 = "the CRM adaptive law kept at least 70 % of the baseline's delay margin, 15 to 41 ms tolerated"


@dataclass(frozen=True)
class Outcome:
    samples: int
    ok: bool
    why: str          # what failed ('' when it meets the criterion)
    overshoot_pct: float | None
    settle_s: float | None
    result: object = field(default=None, repr=False, compare=False)   # the flight (sil.flight.RunResult)


def judge(result) -> tuple[bool, str, float | None, float | None]:
    """Whether a flight (sil.flight.RunResult) meets the criterion, and why not."""
    from .report import step_response

    sc, tr = result.scenario, result.traces
    if result.diverged:
        return False, f"lost at {result.t_end_s:.2f} s ({result.reason})", None, None
    steps = [(sp.t_s, sp.phi_deg) for sp in sc.setpoints]
    overshoot, settle = step_response(tr["t"], np.degrees(tr["phi"]), steps, result.t_end_s, sc.settle_band_pct,
                                      False)
    prev, t_step = 0.0, 0.0     # the roll step step_response measures from: the last change of the command
    for ts, v in steps:
        if v != prev:
            t_step = ts
        prev = v
    if settle is None or t_step + settle > result.t_end_s - SETTLED_BY_S:
        return (False, f"roll not settled within {sc.settle_band_pct:g} % by {result.t_end_s - SETTLED_BY_S:g} s",
                overshoot, settle)
    if overshoot is None or overshoot > MAX_OVERSHOOT_PCT:
        return False, f"roll overshoot {overshoot:.1f} % > {MAX_OVERSHOOT_PCT:g} %", overshoot, settle
    return True, "", overshoot, settle


def fly(scenario, build, samples: int, out: Path, mode: str = "inproc") -> Outcome:
    """Fly ``scenario`` with the input delayed by ``samples`` periods (``mode``: sil.flight.MODES); judge it."""
    from .build import period_us
    from .runner import run

    ms = samples * period_us(build.manifest) * 1e-3
    sc = replace(scenario, input_delay_ms=ms)
    res = run(sc, build, out / f"{scenario.name}_d{samples:03d}", mode=mode)
    ok, why, over, settle = judge(res)
    return Outcome(samples, ok, why, over, settle, res)


def tolerated(scenario, build, out: Path, max_samples: int = MAX_SAMPLES, log=None, mode: str = "inproc") -> dict:
    """The largest d such that every delay 0..d meets the criterion (bisection, then the delays below confirmed)."""
    flown: dict[int, Outcome] = {}

    def at(d: int) -> Outcome:
        if d not in flown:
            flown[d] = fly(scenario, build, d, out, mode)
            if log:
                o = flown[d]
                log(f"  {scenario.name}: {d} samples: {'meets' if o.ok else 'fails: ' + o.why}")
        return flown[d]

    if not at(0).ok:
        edge = -1
    elif at(max_samples).ok:
        edge = max_samples
    else:
        lo, hi = 0, max_samples            # lo meets the criterion, hi fails it
        while hi - lo > 1:
            mid = (lo + hi) // 2
            lo, hi = (mid, hi) if at(mid).ok else (lo, mid)
        edge = lo
        for d in range(1, edge):           # tolerated means every smaller delay too
            if not at(d).ok:
                edge = d - 1
                break
    first = None if edge >= max_samples else at(edge + 1)
    return {"scenario": scenario.name, "adaptive": scenario.adapt, "samples": max(edge, 0), "fails_at_0": edge < 0,
            "first_failure": first, "searched_to": max_samples, "flown": sorted(flown)}


def rows_for(scenario_files, build, out: Path, max_samples: int = MAX_SAMPLES, log=None,
             mode: str = "inproc") -> list[dict]:
    from .scenario import load

    rows = []
    for f in scenario_files:
        base = load(f)
        for adapt in (False, True):
            sc = replace(base, adapt=adapt, name=f"{base.name}_{'adaptive' if adapt else 'baseline'}")
            r = tolerated(sc, build, out, max_samples, log, mode)
            r["uncertain"] = base.knobs()
            rows.append(r)
    return rows


def _plant(knobs: dict) -> str:
    if not knobs:
        return "nominal"
    names = {"effectiveness": "effectiveness {:.0%}", "cg_shift_ft": "CG {:g} ft aft", "cl_scale": "C_l x {:g}"}
    return ", ".join(names.get(k, k + " {}").format(v) for k, v in knobs.items())


def cell_why(o: Outcome) -> str:
    """A failing flight as the table's last column gives it (Markdown: the bars of |beta| escaped)."""
    return f"{o.why} at {o.samples}".replace("|", "\\|")


def table(rows: list[dict], period_ms: float) -> str:
    """The Markdown table: one line per plant, baseline and adaptive side by side."""
    out = ["| plant | baseline tolerates | adaptive tolerates | adaptive / baseline | first failure |",
           "|---|---|---|---|---|"]

    def cell(r):
        if r["fails_at_0"]:
            return "none (fails without delay)"
        s = f"{r['samples'] * period_ms:.1f} ms ({r['samples']})"
        return s + (f" or more (searched to {r['searched_to']})" if r["first_failure"] is None else "")

    by: dict[str, dict] = {}
    for r in rows:
        by.setdefault(_plant(r["uncertain"]), {})[r["adaptive"]] = r
    for plant, pair in by.items():
        b, a = pair[False], pair[True]
        ratio = f"{a['samples'] / b['samples']:.0%}" if b["samples"] > 0 else "-"
        why = "; ".join(f"{k}: {cell_why(r['first_failure'])}"
                        for k, r in (("baseline", b), ("adaptive", a)) if r["first_failure"])
        out.append(f"| {plant} | {cell(b)} | {cell(a)} | {ratio} | {why} |")
    return "\n".join(out)


def criterion_text(period_ms: float) -> str:
    return (f"A flight meets the criterion when it keeps the vehicle for the scenario's whole duration, its roll "
            f"angle is inside the settling band (5 % of the step) for good from {SETTLED_BY_S:g} s before the end "
            f"at the latest, and its roll overshoot is at most {MAX_OVERSHOOT_PCT:g} %. Tolerated: the largest "
            f"delay d such that every delay 0..d meets it (bisection over 0..{MAX_SAMPLES} periods, resolution "
            f"{period_ms:g} ms, the delays below the edge then flown too).")


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="python -m sil.delaymargin", description=__doc__.splitlines()[0])
    p.add_argument("scenarios", nargs="*", default=list(SCENARIOS))
    p.add_argument("--design", default=DESIGN)
    p.add_argument("--numeric", default=backends.default().name, choices=backends.names())
    p.add_argument("--out", default="build/delay-margin-sil")
    p.add_argument("--md", default="build/delay-margin-sil.md")
    p.add_argument("--max-samples", type=int, default=MAX_SAMPLES)
    p.add_argument("--mode", default="inproc", choices=MODES,
                   help="in-process (CAN, default) or separate-process (MAVLink HIL) SIL")
    args = p.parse_args(argv)
    from . import build as sil_build
    from .build import period_us
    from .scenario import load

    out = Path(args.out)
    if args.max_samples < 1:
        print(f"error: --max-samples: must be >= 1, got {args.max_samples}", file=sys.stderr)
        return 2
    try:
        for f in args.scenarios:
            load(f)   # every file checked before anything is built
        gen = out / "gen" / args.numeric
        sil_build.codegen(Path(args.design), gen, args.numeric)
        b = sil_build.build(gen, out / "fcu" / args.numeric)
        period_ms = period_us(b.manifest) * 1e-3
        rows = rows_for(args.scenarios, b, out / "flights", args.max_samples,
                        log=lambda s: print(s, file=sys.stderr, flush=True), mode=args.mode)
    except CrmgenError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    text = "\n".join([
        f"# Input delay tolerated in the SIL ({args.design}, {args.numeric}, "
        f"{'in-process' if args.mode == 'inproc' else 'separate-process'}, "
        f"{1e3 / period_ms:g} Hz)", "",
        f"Scenarios: {', '.join(args.scenarios)}, each flown baseline only and adaptive. "
        + criterion_text(period_ms), "",
        table(rows, period_ms), "",
        f"The same authors' 2013 gain-scheduled study: {PAPER_2013}.", ""])
    Path(args.md).parent.mkdir(parents=True, exist_ok=True)
    Path(args.md).write_text(text)
    print(text)
    return 0


if __name__ == "__main__":
    sys.exit(main())
