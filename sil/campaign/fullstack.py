"""A sample of a campaign's cases flown through the full SIL stack: the FCU application (libfcu.so) over
python-can's virtual CAN bus with the DBC codecs, set-points and telemetry over the MAVLink ground link, logs
written, by the flight core (sil/flight.py) with the case's dispersed vehicle, initial state and sensor errors.

The outcome is compared with the campaign's own flight of the same case: the same loss or survival, and the
difference in roll tracking that the CAN encoding's resolution explains.
"""

from __future__ import annotations

import json
import math
from dataclasses import replace
from pathlib import Path

import numpy as np

from sil.flight import Hook

from .dispersions import cases as make_cases
from .sim import RAD, Flight, _scenario


class _TruePhi(Hook):
    """Keeps the true phi of every tick the flight sampled (the one it ended at included)."""

    def __init__(self):
        self.phi: list[float] = []

    def tick(self, ctx, tick) -> None:
        self.phi.append(tick.sensors["phi"])


def fly_case(flight: Flight, index: int, controller: str, out: Path, build) -> dict:
    from sil import flight as core
    from sil.build import period_us
    from sil.plant import SensorModel

    camp = flight.campaign
    sc = _scenario(camp)
    T = period_us(build.manifest) * 1e-6
    duration = sc.duration_s if camp.duration_s is None else camp.duration_s
    n_ticks = int(round(duration / T))
    (case,) = make_cases(camp, [index])
    plant, fcu_trim, y_trim, summary = core.trimmed(sc, build, plant=case.plant(sc, build.manifest))
    case.set_initial_state(plant)
    true_phi = _TruePhi()
    scenario = replace(sc, adapt=(controller == "adaptive"), duration_s=duration)
    d = out / f"case{index:06d}_{controller}"
    res = core.fly(scenario, build, d, plant, fcu_trim, y_trim, mode="inproc", n_ticks=n_ticks,
                   sensor_model=SensorModel(case.sensor_errors(), rate_hz=1.0 / T), hooks=(true_phi,),
                   trim_summary=summary)
    # the roll RMS error as the campaign's record takes it (sim._Record: true phi against the command of each
    # tick the loop sampled, the one it stopped at included, summed in tick order); the set-points are the
    # loop's own, one row per sample (a loss in the plant's step adds a NaN row, the tick not reached)
    phi = np.array(true_phi.phi)
    e = (res.traces["phi_cmd"][:phi.size] - phi) / RAD
    sq = 0.0
    for v in (e * e).tolist():
        sq += v
    rmse = math.sqrt(sq / max(phi.size, 1))
    return {"case": index, "controller": controller, "lost": bool(res.diverged), "t_end_s": float(res.t_end_s),
            "phi_rmse_deg": rmse, "can_frames_sent": int(res.counts.get("can_frames_sent", 0)),
            "can_frames_rejected": int(res.counts.get("can_frames_rejected", 0)), "reason": res.reason,
            "logs": str(d)}


def run_sample(flight: Flight, rows: list[dict], out: Path) -> list[str]:
    """Fly the first ``engine.full_stack_sample`` trimmable cases through the full stack; compare with
    the campaign's rows; write ``fullstack.json``; return Markdown lines for the summary."""
    from sil.build import build as build_fcu

    camp = flight.campaign
    out = Path(out)
    b = build_fcu(Path(flight.gen), out / "fcu" / camp.numeric)
    direct = {(r["case"], r["controller"]): r for r in rows}
    picked = [c for c in sorted({r["case"] for r in rows})
              if not direct[(c, camp.controllers[0])]["reason"].startswith("no trim")][: camp.full_stack_sample]
    results = []
    for c in picked:
        for name in camp.controllers:
            fs = fly_case(flight, c, name, out / "fullstack", b)
            dr = direct[(c, name)]
            fs["direct_lost"] = dr["lost"]
            fs["direct_t_end_s"] = dr["t_end_s"]
            fs["direct_phi_rmse_deg"] = dr["phi_rmse_deg"]
            results.append(fs)
    (out / "fullstack.json").write_text(json.dumps(results, indent=1) + "\n")
    lines = [f"Full CAN/MAVLink SIL stack on a sample of {len(picked)} cases (the flight core, sil/flight.py; logs in "
             f"`fullstack/`), against this campaign's own flight of the same case:", "",
             "| case | controller | campaign: outcome, phi RMSE deg | full stack: outcome, phi RMSE deg | CAN frames "
             "sent / rejected |", "|---|---|---|---|---|"]
    for r in results:
        def o(lost, t):
            return f"lost at {t:.2f} s" if lost else "kept"
        lines.append(f"| {r['case']} | {r['controller']} | {o(r['direct_lost'], r['direct_t_end_s'])}, "
                     f"{r['direct_phi_rmse_deg']:.4f} | {o(r['lost'], r['t_end_s'])}, {r['phi_rmse_deg']:.4f} | "
                     f"{r['can_frames_sent']} / {r['can_frames_rejected']} |")
    agree = sum(1 for r in results if r["lost"] == r["direct_lost"])
    lines += ["", f"Outcome agreement: {agree} of {len(results)} flights."]
    return lines
