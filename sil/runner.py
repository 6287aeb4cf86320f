"""The lockstep loop: the plant owns time, the flight computer steps once per tick and answers.

Per tick k (t = k T, T the flight-code period of the manifest):

1. a set-point due at t is sent by the ground station; the tick waits for the FCU's CRM_SETPOINT_ACK;
2. the plant's sensors at t are published, stamped t (CAN sample set closed by IMU_TIME, or HIL_SENSOR);
3. the FCU steps once on the sample and answers with the servo commands (CAN) or HIL_ACTUATOR_CONTROLS;
4. telemetry goes out on the ground link; the plant integrates to t + T holding the commands;
5. the scenario's divergence envelope is checked on the plant's true state: outside it the run stops.

Nothing here depends on wall-clock time, so a run is the same at any speed and when repeated. The loop only
executes the scenario: set-points, uncertainty and limits all come from the scenario file.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .build import Build, period_us
from .scenario import Scenario

MODES = ("inproc", "process")
# Read the ground station's socket every 32 ticks (about 13 datagrams of telemetry, 1 MB buffer; the end
# drains the rest): the per-read cost is paid less often, and the .tlog is the same whenever it is read.
GROUND_POLL_TICKS = 32
RAD = math.pi / 180.0


@dataclass
class RunResult:
    scenario: Scenario
    mode: str
    numeric: str
    out_dir: Path
    diverged: bool
    reason: str
    t_end_s: float
    traces: dict[str, np.ndarray]
    telemetry: dict[str, np.ndarray]
    counts: dict[str, int]
    wall_s: float
    files: dict[str, str] = field(default_factory=dict)


def flight_condition(manifest: dict) -> tuple[float, float]:
    """Mach and altitude (ft) of the design the flight code was generated from (its [condition], which codegen
    copies into manifest.json)."""
    from generator.errors import DesignFileError

    cond = manifest.get("condition", {})
    try:
        return float(cond["mach"]), float(cond["altitude_ft"])
    except (KeyError, TypeError, ValueError) as exc:
        raise DesignFileError(f"{manifest.get('design_file')}: condition.mach / condition.altitude_ft needed by the "
                              f"SIL (missing {exc})") from None


def run(scenario: Scenario, build: Build, out_dir: Path, mode: str = "inproc",
        duration_s: float | None = None, pace: float | None = None,
        gcs_mirror: tuple[str, int] | None = None, hil_quantise_like_can: bool = False) -> RunResult:
    """Fly ``scenario`` with the FCU of ``build``; write the logs into ``out_dir``.

    ``duration_s`` shortens the flight (tests); the scenario's own duration otherwise. ``pace`` slows the loop
    to at most that many times real time (e.g. 1.0 to watch it live from a ground station); it changes when
    ticks happen on the wall clock, never what they compute. ``gcs_mirror`` (127.0.0.1, port): an outside ground
    station (MAVProxy: ``mavproxy.py --master=udpin:127.0.0.1:PORT``), the FCU's ground link 1: the FCU sends
    its telemetry there and serves what comes back (sil/ground.py).
    ``hil_quantise_like_can`` (separate-process mode): round the HIL values to the CAN resolutions (sil/hil.py).
    """
    if pace is not None and not pace > 0:
        raise ValueError(f"pace must be > 0, got {pace!r}")
    from sil.plant import Plant, PlantConfig, TrimError, Uncertainty

    from .scenario import ScenarioError

    if mode not in MODES:
        raise ValueError(f"mode must be one of {MODES}, got {mode!r}")
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    T = period_us(build.manifest) * 1e-6
    duration = scenario.duration_s if duration_s is None else min(duration_s, scenario.duration_s)
    n_ticks = int(round(duration / T))
    mach, alt = flight_condition(build.manifest)

    unc = Uncertainty(effectiveness=scenario.effectiveness, cg_shift_ft=scenario.cg_shift_ft,
                      roll_scale=scenario.cl_scale, roll_scale_controls=scenario.cl_scale_controls)
    plant = Plant(PlantConfig(uncertainty=unc))   # the plant's compiled kernel (its default)
    try:
        tp = plant.trim(mach, alt)
    except TrimError as exc:
        raise ScenarioError(f"{scenario.path}: plant: {exc}") from None
    if scenario.trim == "plant":
        fcu_trim, y_trim = tp.commands_deg, plant.sensors()
    else:
        nominal = Plant(PlantConfig())
        fcu_trim, y_trim = nominal.trim(mach, alt).commands_deg, nominal.sensors()
    return fly(scenario, build, out_dir, plant, fcu_trim, y_trim, mode=mode, n_ticks=n_ticks, pace=pace,
               gcs_mirror=gcs_mirror, hil_quantise_like_can=hil_quantise_like_can)


def fly(scenario: Scenario, build: Build, out_dir: Path, plant, fcu_trim, y_trim, mode: str = "inproc",
        n_ticks: int | None = None, pace: float | None = None, gcs_mirror: tuple[str, int] | None = None,
        hil_quantise_like_can: bool = False) -> RunResult:
    """Fly a plant that is already built and trimmed (its state is the initial condition) with the FCU of
    ``build``, engaged about ``fcu_trim`` (surfaces, deg) and ``y_trim`` (sensor values).

    :func:`run` builds the plant of a scenario and calls this; a campaign (sil.campaign.fullstack) passes a
    dispersed plant whose ``sensors()`` adds the case's sensor errors.
    """
    from sil.plant import VehicleLost

    from .ground import GroundStation, load_dialect

    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    tick_us = period_us(build.manifest)
    T = tick_us * 1e-6
    if n_ticks is None:
        n_ticks = int(round(scenario.duration_s / T))
    limits = [float(plant.config.actuators.pos_max_deg)] * 3
    sp0 = scenario.setpoints[0]

    dialect = load_dialect(build.pymav)
    ground = GroundStation(dialect, None, out_dir / "ground.tlog")
    if mode == "inproc":
        from .inproc import InProcess
        link = InProcess(build, out_dir / "can.blf", tick_us=tick_us, initial_cmd_deg=fcu_trim,
                         outside_gcs=gcs_mirror)
    else:
        from .hil import SeparateProcess
        link = SeparateProcess(build, out_dir / "hil.tlog", dialect, quantise_like_can=hil_quantise_like_can,
                               outside_gcs=gcs_mirror)
    try:
        link.start(u_trim_deg=fcu_trim, y_trim=y_trim, limits_deg=limits, phi_cmd_rad=sp0.phi_deg * RAD,
                   q_cmd_rad_s=sp0.q_deg_s * RAD, adapt=scenario.adapt)
        ground.fcu_addr = link.gcs_addr
        link.set_ground(ground.addr)
        return _loop(scenario, mode, build, out_dir, plant, VehicleLost, ground, link, n_ticks, tick_us, T,
                     pace)
    finally:
        link.close()
        ground.close()


def _loop(scenario, mode, build, out_dir, plant, VehicleLost, ground, link, n_ticks, period_us, T,
          pace) -> RunResult:
    names = ("t", "phi", "theta", "psi", "p", "q", "r", "alpha", "beta", "cmd_elev", "cmd_ail", "cmd_rud",
             "pos_elev", "pos_ail", "pos_rud", "rate_elev", "rate_ail", "rate_rud", "phi_cmd", "q_cmd")
    rows = []   # one tuple of floats per tick, in the order of names
    no_cmd = (math.nan,) * 3
    setpoints = list(scenario.setpoints)
    sp_next = 0
    phi_cmd = q_cmd = 0.0
    diverged, reason = False, ""
    k_end = n_ticks
    wall0 = time.perf_counter()
    for k in range(n_ticks + 1):
        t_us = k * period_us
        t_s = t_us * 1e-6
        if pace is not None:
            lag = wall0 + t_s / pace - time.perf_counter()
            if lag > 0:
                time.sleep(lag)
        while sp_next < len(setpoints) and setpoints[sp_next].t_s <= t_s + 1e-12:
            sp = setpoints[sp_next]
            phi_cmd, q_cmd = sp.phi_deg * RAD, sp.q_deg_s * RAD
            seq = ground.send_setpoint(t_us, phi_cmd, q_cmd, scenario.adapt)
            ground.wait(lambda: seq in ground.acks, pump=link.pump_ground, what=f"CRM_SETPOINT_ACK {seq}")
            if ground.acks[seq] != 0:
                raise ValueError(f"{scenario.path}: setpoint[{sp_next}] refused by the FCU (outside the design's "
                                 f"command range)")
            sp_next += 1
        s = plant.sensors()
        x = plant.state.tolist()
        head = (t_s, s["phi"], s["theta"], s["psi"], s["p"], s["q"], s["r"], s["alpha"], s["beta"])
        tail = (*x[12:18], phi_cmd, q_cmd)   # surface positions and rates, set-points
        why = _diverged(scenario, x, s)
        if why or k == n_ticks:   # the last row: no command
            rows.append(head + no_cmd + tail)
            if why:
                diverged, reason, k_end = True, why, k
            break
        u = link.exchange(k, t_s, t_us, s, x)
        rows.append(head + tuple(u) + tail)
        if k % GROUND_POLL_TICKS == 0:
            ground.poll()   # telemetry is stamped with its own time: when it is read does not matter
        try:
            plant.step(u, T)
        except VehicleLost as exc:
            diverged, reason, k_end = True, str(exc), k + 1
            rows.append((math.nan,) * len(names))   # the tick the vehicle did not reach
            break
    counts = link.finish(ground)
    wall = time.perf_counter() - wall0
    ground.poll()
    ground.write_tlog()
    counts.update({"gcs_sent": ground.sent, "gcs_received": ground.received, "gcs_bad": ground.bad})
    tr = np.array(rows, dtype=float)
    traces = {n: tr[:, i].copy() for i, n in enumerate(names)}
    return RunResult(scenario=scenario, mode=mode, numeric=build.numeric, out_dir=out_dir, diverged=diverged,
                     reason=reason, t_end_s=k_end * T, traces=traces, telemetry=_telemetry(ground),
                     counts=counts, wall_s=wall, files=link.files() | {"ground_tlog": str(ground.tlog_path)})


def _diverged(scenario: Scenario, x, s: dict) -> str:
    """Why the run stops at plant state x (a sequence of floats) and sensors s; '' if it goes on."""
    if not all(map(math.isfinite, x)):
        return "non-finite plant state"
    a, b = abs(s["alpha"]) / RAD, abs(s["beta"]) / RAD
    if not (a <= scenario.abs_alpha_deg):
        return f"|alpha| = {a:.2f} deg beyond the envelope {scenario.abs_alpha_deg:g} deg"
    if not (b <= scenario.abs_beta_deg):
        return f"|beta| = {b:.2f} deg beyond the envelope {scenario.abs_beta_deg:g} deg"
    return ""


def _telemetry(ground) -> dict[str, np.ndarray]:
    arr = np.array(ground.adapt, dtype=float).reshape(-1, 3)
    return {"t": arr[:, 0] * 1e-6, "theta_norm_lon": arr[:, 1], "theta_norm_lat": arr[:, 2]}
