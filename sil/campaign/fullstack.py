"""A sample of a campaign's cases flown through the full SIL stack: the FCU application (libfcu.so) over
python-can's virtual CAN bus with the DBC codecs, set-points and telemetry over the MAVLink ground link, logs
written (sil/runner.py's lockstep loop), with the case's dispersed vehicle, initial state and sensor errors.

The runner builds its plant from a scenario file, which knows neither per-surface effectiveness, nor initial
offsets, nor sensor errors; so the case's plant is built here as the runner builds its own and flown by
``runner.fly``, wrapped so that the FCU reads the case's sensor model. alpha and beta stay
true in what the wrapper returns, because the runner's envelope check reads them there (the designs do not
measure them; a design that does is refused here). The outcome is compared with the campaign's own flight of
the same case: the same loss or survival, and the difference in roll tracking that the CAN encoding's
resolution explains.
"""

from __future__ import annotations

import json
import math
from dataclasses import replace
from pathlib import Path

import numpy as np

from .config import CampaignError
from .dispersions import cases as make_cases
from .sim import RAD, Flight, _scenario

TRUE_CHANNELS = ("alpha", "beta")


class _Sensed:
    """The plant as the runner's loop sees it: sensors() gives the case's sensor model's reading (alpha and
    beta true), and the true phi of every sample is kept for the campaign's roll RMS error."""

    def __init__(self, plant, sensors):
        self.plant = plant
        self.model = sensors
        self.config = plant.config
        self.phi: list[float] = []       # true phi of each tick the loop sampled

    @property
    def state(self):
        return self.plant.state

    def sensors(self):
        s = self.plant.sensors()
        self.phi.append(s["phi"])
        m = self.model.read(s)
        for k in TRUE_CHANNELS:
            m[k] = s[k]
        return m

    def step(self, u, dt_s=None):
        self.plant.step(u, dt_s)


def fly_case(flight: Flight, index: int, controller: str, out: Path, build) -> dict:
    from sil import runner
    from sil.build import period_us
    from sil.plant import Plant, PlantConfig, SensorModel

    camp = flight.campaign
    sc = _scenario(camp)
    mach, alt = runner.flight_condition(build.manifest)
    T = period_us(build.manifest) * 1e-6
    duration = sc.duration_s if camp.duration_s is None else camp.duration_s
    n_ticks = int(round(duration / T))
    (case,) = make_cases(camp, [index])
    for ax in build.manifest["axes"].values():
        used = {s["name"] for s in ax["signals"]["y"]}
        if used & set(TRUE_CHANNELS) and (case.noise or case.bias or case.values["delay_s"]):
            raise CampaignError(f"{camp.path}: engine.full_stack_sample: the design measures "
                                f"{', '.join(sorted(used & set(TRUE_CHANNELS)))}, which the full-stack sample "
                                f"keeps true")
    plant = Plant(case.plant_config(sc.cl_scale_controls), backend="c")
    tp = plant.trim(mach, alt)
    if sc.trim == "plant":
        fcu_trim, y_trim = tp.commands_deg, plant.sensors()
    else:
        nominal = Plant(PlantConfig(), backend="c")
        fcu_trim, y_trim = nominal.trim(mach, alt).commands_deg, nominal.sensors()
    plant.state = case.initial_state(tp.state)
    sensed = _Sensed(plant, SensorModel(case.sensor_errors(), rate_hz=1.0 / T))
    scenario = replace(sc, adapt=(controller == "adaptive"), duration_s=duration)
    d = out / f"case{index:06d}_{controller}"
    res = runner.fly(scenario, build, d, sensed, fcu_trim, y_trim, mode="inproc", n_ticks=n_ticks)
    # the roll RMS error as the campaign's record takes it (sim._Record: true phi against the command of each
    # tick the loop sampled, the one it stopped at included, summed in tick order); the set-points are the
    # loop's own, one row per sample (a loss in the plant's step adds a NaN row, the tick not reached)
    phi = np.array(sensed.phi)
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
    lines = [f"Full CAN/MAVLink SIL stack on a sample of {len(picked)} cases (sil/runner.py's loop, logs in "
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
