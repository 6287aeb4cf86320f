"""SIL fault campaign: every scenarios/faults/f*.toml flown with each back-end, and the parameter-drift runs
(scenarios/faults/d*.toml) with each back-end too, with a table and plots in build/sil/faults.md.

For each fault scenario the table gives: the fault, whether the FCU detected it (the counters the scenario
names rose, in the FCU and in the CRM_STATUS telemetry the ground received), the outcome (kept flying or left
the envelope, declared), the worst tracking errors after the fault and the worst deviation from the same
flight without the fault, NaN or out-of-limit commands (any is a failure), steps whose input was refused
while Theta still moved (any is a failure), and whether the logs are complete.

Exit status 1 if any scenario has a NaN or out-of-limit command, adaptation not frozen on refused data,
incomplete logs, an expected detection missing, an outcome other than the expected one, or (drift) ||Theta||
beyond its projection bound; 2 if the campaign could not run.
"""

from __future__ import annotations

import argparse
import math
import sys
import time
from dataclasses import replace
from pathlib import Path

import numpy as np

from generator import contract

from .common import DESIGN, NUMERICS, OUT, ROOT, VerifyError, codegen, locked, rel

FAULT_DIR = ROOT / "scenarios" / "faults"
#: Fault scenarios of other aircraft, each naming the design it flies (``design``): the F-16 of JSBSim.
OTHER_FAULT_DIRS = (ROOT / "scenarios" / "f16" / "faults",)
SIL_OUT = ROOT / "build" / "sil"


def _build(numeric: str, design: Path, out: Path = OUT):
    from sil import build as silbuild

    gen = codegen(numeric, design, out)
    with locked():
        return silbuild.build(gen, out / f"sil-{numeric}")


def theta_bounds(design: Path = DESIGN, out: Path = OUT) -> dict[str, float]:
    """Projection bound of ||Theta||_F per axis role (lon, lat), from the fixed-point manifest's Theta format
    (generated into ``out``: a design other than the default uses a directory of its own, as _build does)."""
    m = contract.read(codegen("fixed", design, out))
    short = {"longitudinal": "lon", "lateral": "lat"}
    return {short[a.role]: float(a.formats["theta"][0]["bound"]) for a in m.axes if a.role in short}


def _deviation(r, ref) -> tuple[float, float]:
    """Worst |phi - phi_ref| (deg) and |q - q_ref| (deg/s) after the fault onset, on common sample times."""
    t0 = r.scenario.t_fault_s
    n = min(len(r.traces["t"]), len(ref.traces["t"]))
    if n == 0:
        return float("nan"), float("nan")
    sel = r.traces["t"][:n] >= t0 - 1e-9
    if not sel.any():
        return 0.0, 0.0
    dphi = np.abs(r.traces["phi_deg"][:n] - ref.traces["phi_deg"][:n])[sel]
    dq = np.abs(r.traces["q_deg_s"][:n] - ref.traces["q_deg_s"][:n])[sel]
    return float(np.max(dphi)), float(np.max(dq))


def drift_png(r) -> str:
    return f"faults_drift_{r.scenario.name}_{r.numeric}.png"


def _design_of(r) -> dict:
    """The axes' settings of the design a drift run flew (validated model, canonical form)."""
    from generator import model

    return model.load(r.scenario.design or DESIGN).canonical["axes"]


def verdict(r, dev, bounds=None) -> list[str]:
    """What is wrong with a result (empty: the row passes)."""
    fs = r.scenario
    bad = []
    if r.nonfinite_cmd:
        bad.append(f"{r.nonfinite_cmd} non-finite commands")
    if r.limit_violations:
        bad.append(f"{r.limit_violations} out-of-limit commands")
    if r.theta_moved_on_fault:
        bad.append(f"Theta moved on {r.theta_moved_on_fault} refused steps")
    if not r.logs_complete:
        bad.append(f"logs incomplete ({r.logs_detail})")
    if fs.counters and not r.detected:
        bad.append(f"not detected: expected {', '.join(fs.counters)} to rise, rose {r.rose() or 'nothing'}")
    outcome = "lost" if r.diverged else "flies"
    if fs.faults and outcome != fs.outcome:
        bad.append(f"outcome {outcome} ({r.reason or 'in the envelope'}), expected {fs.outcome}")
    if not fs.faults and r.diverged:
        bad.append(f"left the envelope: {r.reason}")
    if bounds is not None:
        for role in ("lon", "lat"):
            th = r.traces[f"theta_norm_{role}"]
            if th.size and not np.all(th <= bounds[role] * (1.0 + 1e-5)):
                bad.append(f"||Theta_{role}|| {np.nanmax(th):.6g} beyond the bound {bounds[role]:g}")
    limit = fs.drift.max_growth_per_s
    if limit is not None:
        for role, slope in growth(r).items():
            if slope > limit:
                bad.append(f"||Theta_{role}|| grows {slope:.3g} /s over the second half, more than {limit:g} /s")
    return bad


def growth(r) -> dict[str, float]:
    """Slope of ||Theta||_F per axis over the second half of a run (1/s, least squares); 0 for short runs."""
    t = r.traces["t"]
    half = t >= t[-1] / 2 if t.size else t
    out = {}
    for role in ("lon", "lat"):
        th = r.traces[f"theta_norm_{role}"]
        out[role] = float(np.polyfit(t[half], th[half], 1)[0]) if t.size > 2 and half.sum() > 2 else 0.0
    return out


def _fault_text(fs) -> str:
    parts = []
    for f in fs.faults:
        ps = ", ".join(f"{k}={v}" for k, v in sorted(f.params.items()))
        parts.append(f"{f.kind}({ps}) {f.t_start_s:g}-{f.t_end_s:g} s")
    return "; ".join(parts)


def _detected_text(r) -> str:
    fs = r.scenario
    rose = r.rose()
    rose.pop("gcs_rx", None)
    tel = ", ".join(f"{k} {v}" for k, v in sorted(r.telemetry_status.items()) if k != "gcs_rx" and v)
    if fs.counters:
        word = "yes" if r.detected else "NO"
        return f"{word}: {', '.join(f'{k} +{v}' for k, v in sorted(rose.items()))} (telemetry: {tel or 'nothing'})"
    return f"not detectable: {fs.undetectable}" + (f" (counters: {rose})" if rose else "")


def plot_drift(r, bounds: dict, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(2, 2, figsize=(11, 6), sharex=True)
    for row, role, name in ((0, "lon", "longitudinal"), (1, "lat", "lateral")):
        th = r.traces[f"theta_norm_{role}"]
        for col in (0, 1):
            a = ax[row][col]
            a.plot(r.traces["t"], th, lw=0.8, label=r"$\|\Theta\|_F$")
            if col == 0:
                a.axhline(bounds[role], color="r", ls="--", lw=0.8, label=r"projection bound $\theta_{max}$")
                a.set_ylim(0.0, bounds[role] * 1.1)
                a.set_ylabel(name)
            else:
                a.set_title("same, own scale", fontsize=8)
            a.grid(True, lw=0.3)
            a.legend(loc="upper left", fontsize=8)
    for col in (0, 1):
        ax[1][col].set_xlabel("t, s")
    fig.suptitle(f"{r.scenario.name} ({r.numeric}): ||Theta|| over {r.t_end_s:g} s, sensor noise and a bounded "
                 "disturbance", fontsize=9)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


SHORT_AFTER_S = 0.5     # a short run: the fault's first second at most, then this long to see the recovery


def short_duration(fs) -> float:
    """Flight time of a short run of fault scenario ``fs`` (``make test``): up to the end of its faults (at most
    one second of each) plus SHORT_AFTER_S; the whole flight when the scenario expects the vehicle lost (the
    run stops there) or has no fault."""
    if not fs.faults or fs.outcome == "lost":
        return fs.duration_s
    end = max(min(f.t_end_s, f.t_start_s + 1.0) for f in fs.faults)
    return min(fs.duration_s, end + SHORT_AFTER_S)


def campaign(numerics=NUMERICS, drift_numerics=NUMERICS, names=None, drift_s: float | None = None,
             design: Path = DESIGN, out: Path = SIL_OUT / "faults", short: bool = False) -> tuple[list, list]:
    """Every fault scenario (or ``names``) with each back-end of ``numerics``, and the drift runs with each of
    ``drift_numerics``. ``short``: each fault scenario flown for short_duration(fs) only (and its reference
    flight as long), for the test suite."""
    from sil import faults

    files = sorted([*FAULT_DIR.glob("f*.toml"), *FAULT_DIR.glob("d*.toml")])   # base_*.toml are base flights
    files += sorted(f for d in OTHER_FAULT_DIRS for f in d.glob("*.toml"))
    if names:
        files = [f for f in files if f.stem in names]
    scen = [faults.load(f) for f in files]
    bounds = theta_bounds(design)
    rows, drift = [], []
    for numeric in numerics:
        builds = {}
        refs = {}
        for fs in scen:
            if not fs.faults:
                continue
            # a scenario naming its own design (another aircraft) flies that design, built in a folder of its own
            own = Path(fs.design) if fs.design else None
            if own not in builds:
                builds[own] = _build(numeric, own, OUT / own.stem) if own else _build(numeric, design)
            b = builds[own]
            dur = short_duration(fs) if short else fs.duration_s
            key = (fs.base.path, dur)
            if key not in refs:
                ref_fs = replace(fs, name=f"reference_{fs.base.name}", faults=())
                refs[key] = faults.run(ref_fs, b, out / numeric / f"{ref_fs.name}_{dur:g}s", duration_s=dur)
            t0 = time.perf_counter()
            r = faults.run(fs, b, out / numeric / fs.name, duration_s=dur)
            dev = _deviation(r, refs[key])
            rows.append((r, dev, verdict(r, dev), time.perf_counter() - t0))
    for numeric in drift_numerics:
        for fs in scen:
            if fs.faults:
                continue
            # A drift run may fly its own design (e.g. with a dead-zone): built in a directory of its own.
            own = Path(fs.design) if fs.design else None
            b = _build(numeric, own, OUT / own.stem) if own else _build(numeric, design)
            r = faults.run(fs, b, out / numeric / fs.name, duration_s=drift_s)
            own_bounds = theta_bounds(own, OUT / own.stem) if own else bounds
            drift.append((r, verdict(r, None, own_bounds), own_bounds))
    return rows, drift


def report(rows, drift, path: Path) -> str:
    L = ["# SIL fault scenarios", "",
         f"Design {rel(DESIGN)}; base flight: each scenario's `base` (the paper's Figure 4 case: uncertain plant, "
         "adaptation on, 45 deg roll step at 0.5 s). Faults injected between the plant's nodes and the FCU "
         "(sil/faults.py). Worst errors are after the fault onset: tracking |phi - phi_cmd|, |q - q_cmd|, and the "
         "deviation from the same flight without the fault.", "",
         "| scenario | back-end | fault | detected | outcome | worst error phi deg / q deg/s | deviation from "
         "no-fault phi deg / q deg/s | NaN / limit | Theta frozen on refused input | logs | verdict |",
         "|---|---|---|---|---|---|---|---|---|---|---|"]
    for r, dev, bad, _ in rows:
        outcome = f"lost (declared: {r.reason})" if r.diverged else f"flies ({r.t_end_s:g} s)"
        frozen = (f"yes ({r.fault_steps} refused steps, Theta moved on 0)" if r.fault_steps and
                  not r.theta_moved_on_fault else (f"NO ({r.theta_moved_on_fault} of {r.fault_steps})"
                                                    if r.theta_moved_on_fault else "n/a (no input refused)"))
        name = r.scenario.name + (f" ({rel(Path(r.scenario.design))})" if r.scenario.design else "")
        L.append(f"| {name} | {r.numeric} | {_fault_text(r.scenario)} | {_detected_text(r)} | {outcome} "
                 f"| {r.worst_phi_err_deg:.3g} / {r.worst_q_err_deg_s:.3g} | {dev[0]:.3g} / {dev[1]:.3g} | "
                 f"{r.nonfinite_cmd} / {r.limit_violations} | {frozen} | "
                 f"{'complete' if r.logs_complete else 'INCOMPLETE'} | {'ok' if not bad else 'FAIL: ' + '; '.join(bad)} |")
    if any(r.setpoint_acks for r, *_ in rows):
        L += ["", "Set-point answers (CRM_SETPOINT_ACK result, 0 accepted): " + "; ".join(
            f"{r.scenario.name}/{r.numeric}: {r.setpoint_acks}" for r, *_ in rows
            if any(k.startswith("fault") for k in r.setpoint_acks))]
    for r, bad, bounds in drift:
        th_lon, th_lat = r.traces["theta_norm_lon"], r.traces["theta_norm_lat"]
        L += ["", f"## Parameter drift: {r.scenario.name} ({r.numeric})", "",
              f"{r.scenario.description}. Flown {r.t_end_s:g} s; "
              f"{'left the envelope: ' + r.reason if r.diverged else 'in the envelope throughout'}.", "",
              "| axis | max ‖Theta‖_F | bound | ‖Theta‖ at 10 % / 50 % / end of the run |", "|---|---|---|---|"]
        for role, th in (("lon", th_lon), ("lat", th_lat)):
            n = len(th)
            pick = [th[max(0, int(n * f) - 1)] for f in (0.1, 0.5, 1.0)] if n else [float("nan")] * 3
            L.append(f"| {role} | {np.nanmax(th):.4g} | {bounds[role]:g} | {' / '.join(f'{v:.4g}' for v in pick)} |")
        rates = []
        for (role, slope), th in zip(growth(r).items(), (th_lon, th_lat)):
            eta = (bounds[role] - th[-1]) / slope / 3600.0 if slope > 0 and th.size else float("inf")
            rates.append(f"{role} {slope:.3g} /s over the second half"
                         + (f" (the bound would be reached after another {eta:.3g} h at that rate)"
                            if math.isfinite(eta) else ""))
        limit = r.scenario.drift.max_growth_per_s
        if limit is not None:
            rates.append(f"required at most {limit:g} /s")
        dz = {name: ax["adaptive"]["deadzone"] for name, ax in _design_of(r).items()}
        if any(dz.values()):
            why = ("The design has a dead-zone on ||S1 e_y|| (" + ", ".join(f"{k} {v:g}" for k, v in dz.items())
                   + "): errors below it, the level flight's noise and disturbance, do not feed the update law.")
        else:
            why = ("The design has no dead-zone (adaptive.deadzone = 0), so noise and the disturbance keep feeding "
                   "the update law; the projection is what bounds it.")
        L += ["", f"Design {rel(Path(r.scenario.design)) if r.scenario.design else rel(DESIGN)}.",
              "", "Growth of ||Theta||: " + ("; ".join(rates) or "none") + ". " + why]
        L += ["", f"Worst tracking error: phi {r.worst_phi_err_deg:.3g} deg, q {r.worst_q_err_deg_s:.3g} deg/s; "
              f"NaN / limit: {r.nonfinite_cmd} / {r.limit_violations}; logs {r.logs_detail}.", "",
              f"Verdict: {'ok' if not bad else 'FAIL: ' + '; '.join(bad)}", "",
              f"![||Theta|| over time]({drift_png(r)})"]
    text = "\n".join(L) + "\n"
    path.write_text(text)
    return text


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m verify.faults", description=__doc__.splitlines()[0])
    ap.add_argument("--numeric", choices=NUMERICS, action="append", help="back-end(s) of the fault runs (both)")
    ap.add_argument("--drift-numeric", choices=NUMERICS, action="append", help="back-end(s) of the drift runs "
                    "(both)")
    ap.add_argument("--only", action="append", help="scenario file stem(s)")
    ap.add_argument("--drift-s", type=float, help="shorten the drift run (s)")
    args = ap.parse_args(argv)
    try:
        rows, drift = campaign(tuple(args.numeric or NUMERICS), tuple(args.drift_numeric or NUMERICS),
                               args.only, args.drift_s)
    except (VerifyError, OSError, ValueError, RuntimeError) as exc:
        print(f"verify.faults: {exc}", file=sys.stderr)
        return 2
    SIL_OUT.mkdir(parents=True, exist_ok=True)
    for r, _, bounds in drift:
        plot_drift(r, bounds, SIL_OUT / drift_png(r))
    path = SIL_OUT / "faults.md"
    print(report(rows, drift, path), end="")
    print(f"report: {rel(path)}")
    failed = [r.scenario.name for r, _, bad, _ in rows if bad] + [r.scenario.name for r, bad, _ in drift if bad]
    if failed:
        print(f"verify.faults: FAILED: {', '.join(failed)}", file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
