"""What a SIL run shows: metrics.json, the plots of Figures 2-4, and the summary page of several runs.

Metric definitions (all from the plant's true state, not from what the FCU believes):

- ``phi_rmse_deg``: RMS of phi - phi_cmd over the whole flight (phi_cmd: the commands the FCU took, from the
  FCU's own record of them, CRM_COMMAND: the scenario's schedule and any outside station's set-points; the
  scenario's schedule where there is no such record);
- ``phi_overshoot_pct``: for the last roll step, the largest excursion past the new command, in % of the step
  (0 if phi never passes it; null when the run diverged: the excursion of a lost vehicle is no overshoot);
- ``settle_time_s``: time from the last roll step until |phi - phi_cmd| stays inside the scenario's band
  (``settle_band_pct`` of the step) to the end of the flight; null if it never does (or the run diverged);
- ``q_rmse_deg_s``, ``q_overshoot_pct``, ``q_settle_time_s``: the same for the pitch rate q against q_cmd
  (its last step in the schedule; 0 and null when the schedule has no pitch-rate step);
- ``max_abs_q_deg_s``, ``max_surface_deg``, ``max_surface_rate_deg_s``: peaks of the plant's q and of the
  actuator positions (trim included: how near a stop a surface came) and rates (all three surfaces);
- ``max_elevator_from_trim_deg``, ``max_aileron_from_trim_deg``, ``max_rudder_from_trim_deg``: each surface's
  largest deflection from where it started (the trim the plant was flown from): what the flight code moved;
- ``theta_norm_end``: sqrt(||Theta_lon||_F^2 + ||Theta_lat||_F^2) in the last CRM_ADAPT telemetry;
- ``can_frames_sent``: CAN frames sent by every node; ``can_frames_rejected``: rejected by any receiver;
- ``mavlink_msgs``: MAVLink messages on the ground link (both ways) plus the HIL link (separate-process mode);
- ``wall_s``: wall time of the lockstep loop; ``realtime_factor``: t_end_s / wall_s.
"""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:
    from .flight import RunResult

#: The keys of metrics.json, in order (metrics() builds them in this order, tests/test_sil_run.py checks the
#: file against it).
METRIC_KEYS = ("scenario", "diverged", "t_end_s", "phi_rmse_deg", "phi_overshoot_pct", "settle_time_s",
               "q_rmse_deg_s", "q_overshoot_pct", "q_settle_time_s", "max_abs_q_deg_s", "max_surface_deg",
               "max_elevator_from_trim_deg", "max_aileron_from_trim_deg", "max_rudder_from_trim_deg",
               "max_surface_rate_deg_s", "theta_norm_end",
               "can_frames_sent", "can_frames_rejected", "mavlink_msgs", "wall_s", "realtime_factor")
DEG = 180.0 / math.pi
#: The surfaces, by their trace names and their names in the design files.
SURFACE_TRACES = (("elev", "elevator"), ("ail", "aileron"), ("rud", "rudder"))


def _finite_max(a: np.ndarray) -> float:
    a = np.abs(a[np.isfinite(a)])
    return float(a.max()) if a.size else float("nan")


def step_response(t: np.ndarray, y_deg: np.ndarray, steps, t_end_s: float, band_pct: float,
                  diverged: bool) -> tuple[float | None, float | None]:
    """Overshoot (%) and settling time (s, None: never) of the last step of ``steps`` ((t_s, value) of the
    set-point schedule, values in the unit of ``y_deg``) that the flight reached by ``t_end_s``.

    Overshoot: the largest excursion of y past the new command after the step, in % of the step (0 if y never
    passes it; None if the flight diverged: what a vehicle does while it is lost is no overshoot). Settling:
    from the step until |y - command| stays within ``band_pct`` % of the step to the end of the flight (None if
    it never does, or the flight diverged). No step reached: (0, None)."""
    overshoot: float | None = 0.0
    settle: float | None = None
    prev = 0.0
    step_t, step_from, step_to = None, 0.0, 0.0
    for ts, v in steps:
        if ts <= t_end_s and v != prev:
            step_t, step_from, step_to = ts, prev, v
        prev = v
    if step_t is None:
        return overshoot, settle
    amp = step_to - step_from
    after = t >= step_t - 1e-12
    ya = y_deg[after]
    past = (ya - step_to) * math.copysign(1.0, amp)
    overshoot = max(0.0, float(np.nanmax(past)) / abs(amp) * 100.0) if past.size else 0.0
    if diverged:
        overshoot = None
    band = band_pct / 100.0 * abs(amp)
    outside = np.nonzero(~(np.abs(ya - step_to) <= band))[0]
    if not diverged:
        if outside.size == 0:
            settle = 0.0
        elif outside[-1] + 1 < ya.size:
            settle = float(t[after][outside[-1] + 1] - step_t)
    return overshoot, settle


def schedule(result):
    """The set-points flown, (t_s, phi_deg, q_deg_s) each: the commands the FCU took (result.commands), else
    the scenario's schedule."""
    from .scenario import Setpoint

    if getattr(result, "commands", ()):
        return tuple(Setpoint(c.t_s, c.phi_deg, c.q_deg_s) for c in result.commands)
    return tuple(result.scenario.setpoints)


def metrics(result) -> dict:
    tr, sc = result.traces, result.scenario
    flown = schedule(result)
    t = tr["t"]
    err = (tr["phi"] - tr["phi_cmd"]) * DEG
    rmse = float(np.sqrt(np.mean(err ** 2))) if t.size else float("nan")
    q_err = (tr["q"] - tr["q_cmd"]) * DEG
    q_rmse = float(np.sqrt(np.mean(q_err ** 2))) if t.size else float("nan")
    overshoot, settle = step_response(t, tr["phi"] * DEG, [(sp.t_s, sp.phi_deg) for sp in flown],
                                      result.t_end_s, sc.settle_band_pct, result.diverged)
    q_overshoot, q_settle = step_response(t, tr["q"] * DEG, [(sp.t_s, sp.q_deg_s) for sp in flown],
                                          result.t_end_s, sc.settle_band_pct, result.diverged)
    surf = np.concatenate([tr["pos_elev"], tr["pos_ail"], tr["pos_rud"]])
    rate = np.concatenate([tr["rate_elev"], tr["rate_ail"], tr["rate_rud"]])
    tel = result.telemetry
    theta_end = float(math.hypot(tel["theta_norm_lon"][-1], tel["theta_norm_lat"][-1])) if tel["t"].size else 0.0
    c = result.counts
    wall = result.wall_s
    m = {
        "scenario": sc.name,
        "diverged": bool(result.diverged),
        "t_end_s": round(result.t_end_s, 6),
        "phi_rmse_deg": rmse,
        "phi_overshoot_pct": overshoot,
        "settle_time_s": settle,
        "q_rmse_deg_s": q_rmse,
        "q_overshoot_pct": q_overshoot,
        "q_settle_time_s": q_settle,
        "max_abs_q_deg_s": _finite_max(tr["q"] * DEG),
        "max_surface_deg": _finite_max(surf),
        **{f"max_{name}_from_trim_deg": _finite_max(tr[f"pos_{tag}"] - tr[f"pos_{tag}"][0]) if t.size else float("nan")
           for tag, name in SURFACE_TRACES},
        "max_surface_rate_deg_s": _finite_max(rate),
        "theta_norm_end": theta_end,
        "can_frames_sent": int(c.get("can_frames_sent", 0)),
        "can_frames_rejected": int(c.get("can_frames_rejected", 0)),
        "mavlink_msgs": int(c["gcs_sent"] + c["gcs_received"] + c.get("hil_sent", 0) + c.get("hil_received", 0)),
        "wall_s": wall,
        "realtime_factor": result.t_end_s / wall if wall > 0 else float("inf"),
    }
    return m


#: The commands a scenario can step, with their metrics: (name, set-point field, unit, RMSE, overshoot, settle).
TRACKED = (("phi", "phi_deg", "deg", "phi_rmse_deg", "phi_overshoot_pct", "settle_time_s"),
           ("q", "q_deg_s", "deg/s", "q_rmse_deg_s", "q_overshoot_pct", "q_settle_time_s"))


def tracking(sc, m: dict, flown=None) -> str:
    """One line on the tracking of each command stepped (RMSE, overshoot, settling): in ``flown`` (the
    set-points flown, report.schedule), else in the scenario's schedule."""
    parts = []
    for name, field, unit, rmse, over, settle in TRACKED:
        if not any(getattr(sp, field) != 0.0 for sp in (sc.setpoints if flown is None else flown)):
            continue
        if m["diverged"]:
            parts.append(f"{name} RMSE {m[rmse]:.2f} {unit} until lost")
            continue
        st = "never" if m[settle] is None else f"{m[settle]:.2f} s"
        parts.append(f"{name} RMSE {m[rmse]:.2f} {unit}, overshoot {m[over]:.1f} %, settle {st}")
    return "; ".join(parts) if parts else "no command step"


def peak_deflection(m: dict) -> tuple[str, float]:
    """The surface that moved furthest from its trim, and how far (deg)."""
    name = max((n for _, n in SURFACE_TRACES), key=lambda n: _nan_low(m[f"max_{n}_from_trim_deg"]))
    return name, m[f"max_{name}_from_trim_deg"]


def _nan_low(v: float) -> float:
    return v if isinstance(v, float) and math.isfinite(v) else -math.inf


def surfaces_line(m: dict) -> str:
    """"peak deflection from trim 11.2 deg (aileron), peak position 11.5 deg": what the flight code moved, and
    how near a stop any surface came (the position includes the trim)."""
    name, dev = peak_deflection(m)
    return (f"peak deflection from trim {dev:.1f} deg ({name}), peak surface position {m['max_surface_deg']:.1f} "
            f"deg")


def _json_safe(v):
    if isinstance(v, float) and not math.isfinite(v):
        return None
    return v


def write(result, out_dir: Path | None = None) -> dict:
    """Write metrics.json, run.json (every counter of both sides), commands.csv and the plot; return the
    metrics."""
    out = Path(out_dir or result.out_dir)
    out.mkdir(parents=True, exist_ok=True)
    m = metrics(result)
    (out / "metrics.json").write_text(json.dumps({k: _json_safe(v) for k, v in m.items()}, indent=2) + "\n")
    flown = schedule(result)
    commanded = [name for name, field, *_ in TRACKED if any(getattr(sp, field) != 0.0 for sp in flown)]
    write_commands(result, out / "commands.csv")
    extra = {"mode": result.mode, "numeric": result.numeric, "reason": result.reason, "counts": result.counts,
             "files": result.files, "plant": result.plant, "trim": result.trim, "commanded": commanded}
    (out / "run.json").write_text(json.dumps(extra, indent=2, sort_keys=True) + "\n")
    plot(result, out / "response.png")
    return m


def write_commands(result, path: Path) -> None:
    """commands.csv: every command the FCU took, set-points and mode commands, from either ground link, with
    the time of the step that took it (the FCU's own record, CRM_COMMAND). Written for every run; only the
    header where the run has no such record."""
    lines = ["t_s,link,source,kind,phi_deg,q_deg_s,adapt"]
    for c in getattr(result, "commands", ()):
        src = "sil" if c.link == 0 else "outside"
        lines.append(f"{c.t_s:.6f},{c.link},{src},{c.kind},{c.phi_deg:.6g},{c.q_deg_s:.6g},{c.adapt}")
    path.write_text("\n".join(lines) + "\n")


def plot(result, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    tr, tel = result.traces, result.telemetry
    t = tr["t"]
    fig, ax = plt.subplots(4, 2, figsize=(11, 11), sharex=True)
    title = f"{result.scenario.name}: {result.scenario.description}"
    if result.diverged:
        title += f"\nDIVERGED at t = {result.t_end_s:.3f} s: {result.reason}"
    fig.suptitle(title, fontsize=10)
    a = ax[0, 0]
    a.plot(t, tr["phi"] * DEG, label="phi")
    a.plot(t, tr["phi_cmd"] * DEG, "k--", lw=0.8, label="phi_cmd")
    a.set_ylabel("roll angle, deg")
    a.legend(fontsize=8)
    a = ax[0, 1]
    a.plot(t, tr["q"] * DEG, label="q")
    a.plot(t, tr["q_cmd"] * DEG, "k--", lw=0.8, label="q_cmd")
    a.set_ylabel("pitch rate, deg/s")
    a.legend(fontsize=8)
    ax[1, 0].plot(t, tr["alpha"] * DEG)
    ax[1, 0].set_ylabel("alpha, deg")
    ax[1, 1].plot(t, tr["beta"] * DEG)
    ax[1, 1].set_ylabel("beta, deg")
    for name, lab in (("elev", "elevator"), ("ail", "aileron"), ("rud", "rudder")):
        ax[2, 0].plot(t, tr[f"pos_{name}"], label=lab)
        ax[2, 1].plot(t, tr[f"rate_{name}"], label=lab)
        ax[3, 1].plot(t, tr[f"cmd_{name}"], label=lab)
    ax[2, 0].set_ylabel("surface deflection, deg")
    ax[2, 1].set_ylabel("surface rate, deg/s")
    ax[3, 1].set_ylabel("FCU surface command, deg")
    ax[2, 0].legend(fontsize=8)
    a = ax[3, 0]
    a.plot(tel["t"], tel["theta_norm_lon"], label="longitudinal")
    a.plot(tel["t"], tel["theta_norm_lat"], label="lateral")
    a.set_ylabel("||Theta||_F (telemetry)")
    a.legend(fontsize=8)
    for a in ax[3]:
        a.set_xlabel("t, s")
    for a in ax.flat:
        a.grid(True, lw=0.3)
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)


def _fmt(v) -> str:
    if v is None:
        return "never"
    if isinstance(v, bool):
        return "yes" if v else "no"
    if isinstance(v, float):
        return "n/a" if not math.isfinite(v) else f"{v:.4g}"
    return str(v)


def _travel(result) -> tuple[tuple[float, float], ...]:
    """The plant's travel per side (symmetric about its limits where the run does not carry it)."""
    return tuple(result.surface_limits_deg) or tuple((-v, v) for v in result.limits_deg)


def _on_stop(pos: np.ndarray, lo: float, hi: float) -> bool:
    p = pos[np.isfinite(pos)]
    return bool(p.size) and (float(p.max()) >= hi - 1e-6 or float(p.min()) <= lo + 1e-6)


def summary(results: list[tuple[RunResult, dict]], path: Path, numeric: str, design: str) -> None:
    """One Markdown page with the scenarios side by side, their plots, and what the numbers say."""
    names = [m["scenario"] for _, m in results]
    plants = sorted({r.plant for r, _ in results})
    lines = [f"# SIL: scenarios flown with the generated flight code ({numeric})", "",
             f"Design: `{design}`. Lockstep, plant {', '.join(plants)}, FCU {results[0][0].mode if results else ''}"
             " mode. Metrics from the plant's true state; definitions in `sil/report.py`.", "",
             "| metric | " + " | ".join(names) + " |", "|---|" + "---|" * len(names)]
    for k in METRIC_KEYS[1:]:
        lines.append(f"| {k} | " + " | ".join(_fmt(m[k]) for _, m in results) + " |")
    lines += ["", "## What it shows", ""]
    for r, m in results:
        sc = r.scenario
        if m["diverged"]:
            verdict = f"**lost the vehicle** at t = {m['t_end_s']:.2f} s ({r.reason})"
        else:
            parts = [f"kept the vehicle for {m['t_end_s']:.1f} s"]
            for name, key, _, _, over, settle in TRACKED:
                if not any(getattr(sp, key) != 0.0 for sp in schedule(r)):
                    continue   # no step of this command in the schedule
                what = {"phi": "roll", "q": "pitch rate"}[name]
                tracked = (f"{what} settled within {sc.settle_band_pct:g} % in {m[settle]:.2f} s"
                           if m[settle] is not None else f"{what} did **not** settle within the band")
                parts.append(f"{tracked}, overshoot {m[over]:.1f} %")
            verdict = "; ".join(parts)
        on = [name for (tag, name), (lo, hi) in zip(SURFACE_TRACES, _travel(r))
              if _on_stop(r.traces[f"pos_{tag}"], lo, hi)]
        limits = f"**on the stop**: {', '.join(on)}" if on else "within every surface's limit"
        lines.append(f"- `{sc.name}` ({sc.description}): {verdict}; {surfaces_line(m)} ({limits}), peak rate "
                     f"{m['max_surface_rate_deg_s']:.0f} deg/s, ||Theta|| at the end {m['theta_norm_end']:.3g}.")
    by = {m["scenario"]: (r, m) for r, m in results}
    if "b_uncertain_baseline" in by and not by["b_uncertain_baseline"][1]["diverged"]:
        m = by["b_uncertain_baseline"][1]
        lines += ["", f"Scenario (b) did **not** lose the vehicle in this model, unlike the paper's Figure 3: "
                  f"phi RMSE {m['phi_rmse_deg']:.2f} deg, overshoot {m['phi_overshoot_pct']:.1f} %, peak surface "
                  f"{m['max_surface_deg']:.1f} deg over {m['t_end_s']:.1f} s. The plant was not tuned to make it so."]
    if "c_uncertain_adaptive" in by:
        lines += ["", "Adaptation in (c) is outside what the theory covers here (docs/paper.md: ||Psi|| beyond Omega, "
                  "non-diagonal Lambda, a trim bias): a recovery is empirical evidence from this model, not a proof."]
    lines += [""]
    lines += ["## Side by side", "", "| " + " | ".join(names) + " |", "|" + "---|" * len(names),
              "| " + " | ".join(f"![{n}]({n}/response.png)" for n in names) + " |", ""]
    Path(path).write_text("\n".join(lines) + "\n")
