"""The flight core: one lockstep loop that every SIL flight goes through.

``crmgen sil run`` (both modes), the fault runs (sil/faults.py), the campaign's full-stack sample
(sil/campaign/fullstack.py) and the PIL replay (firmware's pil_sil) all call :func:`fly` with a plant
(anything that implements sil.plant.interface.FlightPlant: the GHV, a JSBSim aircraft) and their own
:class:`Hook` objects; none of them has a loop of its own.

Per tick k (t = k T, T the flight-code period of the manifest):

1. the set-point due at t is sent by the ground station and the tick waits for the FCU's CRM_SETPOINT_ACK
   (hooks may send more: a fault scenario's commands beyond the envelope);
2. the plant's true state is checked against the scenario's envelope (non-finite, |alpha|, |beta|): outside,
   the flight ends at t; the last tick (k = n) is sampled and checked, not stepped;
3. the sensors at t are read (true values, then the flight's ``SensorModel`` if it has one, then the hooks'
   ``sample``) and handed to the FCU through the transport (CAN sample set closed by IMU_TIME, or HIL_SENSOR),
   stamped t; the FCU steps once and answers with the servo commands; a hook may take this exchange over
   (a frame injector) - at most one;
4. the commands go through the scenario's input delay line (``plant.input_delay_ms``, d whole periods: the
   plant receives at tick k what the FCU commanded at tick k - d, and for k < d the surface positions the
   trimmed plant started with); hooks may change what the plant receives (a stuck surface, a disturbance);
   telemetry is polled; the plant integrates to t + T holding them (``VehicleLost``: the flight ends at t + T).
   The delay line is the core's, so it is the same in every mode (in-process, separate-process, direct).

Nothing here depends on wall-clock time (``pace`` only sleeps), so a flight is the same at any speed and when
repeated. The loop only executes the scenario: set-points, plant, uncertainty and limits come from the
scenario file and the manifest.
"""

from __future__ import annotations

import math
import time
from collections import deque
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from generator.codegen import backends

from .build import Build, period_us
from .plant.interface import SURFACES, FlightPlant, Truth
from .scenario import Scenario, ScenarioError
from .transport import Transport

if TYPE_CHECKING:
    from .ground import GroundStation

MODES = ("inproc", "process")
#: Modes of the core: the two SIL transports, and "direct" (no bus: the campaign's flights, sil/direct.py)
CORE_MODES = (*MODES, "direct")
# Read the ground station's socket every 32 ticks (about 13 datagrams of telemetry, 1 MB buffer; the end
# drains the rest): the per-read cost is paid less often, and the .tlog is the same whenever it is read.
GROUND_POLL_TICKS = 32
RAD = math.pi / 180.0
#: The per-tick trace of every flight (RunResult.traces), in this order.
TRACE_NAMES = ("t", "phi", "theta", "psi", "p", "q", "r", "alpha", "beta", "cmd_elev", "cmd_ail", "cmd_rud",
               "pos_elev", "pos_ail", "pos_rud", "rate_elev", "rate_ail", "rate_rud", "phi_cmd", "q_cmd")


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
    plant: str = "ghv"
    trim: str = ""
    left_model: bool = False        # the flight ended because the plant's state left its model (VehicleLost)
    limits_deg: tuple[float, ...] = ()   # the larger side of each surface's travel (plant.limits_deg)
    surface_limits_deg: tuple[tuple[float, float], ...] = ()   # the plant's travel per side (min, max)
    # the commands the FCU took (CRM_COMMAND on the SIL's ground link), in order: each a Command
    commands: tuple = ()


@dataclass(frozen=True)
class Command:
    """A command the FCU took, from the step at ``t_s`` on: a set-point or a mode command, from ground link
    ``link`` (0 the SIL's own station, 1 an outside one)."""

    t_s: float
    link: int
    kind: str           # "setpoint" or "mode"
    phi_deg: float
    q_deg_s: float
    adapt: int


def _commands_flown(ground, traces: dict[str, np.ndarray]) -> tuple[Command, ...]:
    """The FCU's own record of what it was commanded (CRM_COMMAND), each at the time of the step that took it;
    the traces' phi_cmd and q_cmd become what the FCU flew (the scenario's schedule and any outside station's
    set-points alike). A command announces the step's time in whole ms: it is the first step at or after it."""
    if ground is None or not ground.commands:
        return ()
    t_us = np.round(traces["t"] * 1e6)
    out = []
    for ms, phi, q, adapt, link, kind in sorted(ground.commands, key=lambda c: c[0]):
        i = int(np.searchsorted(t_us, ms * 1000, side="left"))
        if i >= t_us.size:
            continue   # taken after the flight's last step
        traces["phi_cmd"][i:] = phi
        traces["q_cmd"][i:] = q
        out.append(Command(float(traces["t"][i]), int(link), "mode" if kind == 1 else "setpoint",
                           float(phi) / RAD, float(q) / RAD, int(adapt)))
    return tuple(out)


@dataclass(frozen=True)
class Tick:
    """What a tick's observers see, after the exchange (``u`` None on the tick the flight ended at)."""

    k: int
    t_s: float
    t_us: int
    truth: Truth
    sensors: dict[str, float]      # true channels
    sample: dict[str, float]       # what the FCU was handed (sensor model and sample hooks applied)
    u: list[float] | None          # the FCU's surface commands, deg (order SURFACES)
    u_plant: list[float] | None    # what the plant was given (input delay and hooks' plant_commands applied)
    phi_cmd: float
    q_cmd: float


class Hook:
    """A per-flight observer or injector; every method is optional (the defaults do nothing).

    The flight core calls, for every hook in order: ``start(ctx)`` once the link is up; per tick
    ``before_tick(ctx, k, t_s, t_us)`` after the scheduled set-point (``ctx.send_setpoint`` sends more),
    ``sample(ctx, k, t_s, sample) -> sample``, ``exchange(ctx, k, t_s, t_us, sample, truth) -> u | None`` (a
    frame injector does the tick's exchange itself and returns the commands; at most one hook may),
    ``after_exchange(ctx, k, t_s, t_us)``, ``plant_commands(ctx, k, t_s, u, truth) -> u``, ``tick(ctx, tick)``;
    and ``finish(ctx)`` after the last tick, before the link's final counts.
    """

    def start(self, ctx: "Context") -> None: ...

    def before_tick(self, ctx: "Context", k: int, t_s: float, t_us: int) -> None: ...

    def sample(self, ctx: "Context", k: int, t_s: float, sample: dict[str, float]) -> dict[str, float]:
        return sample

    def exchange(self, ctx: "Context", k: int, t_s: float, t_us: int, sample: dict[str, float],
                 truth: Truth) -> list[float] | None:
        return None

    def after_exchange(self, ctx: "Context", k: int, t_s: float, t_us: int) -> None: ...

    def plant_commands(self, ctx: "Context", k: int, t_s: float, u: list[float], truth: Truth) -> list[float]:
        return u

    def tick(self, ctx: "Context", tick: Tick) -> None: ...

    def finish(self, ctx: "Context") -> None: ...


@dataclass
class Context:
    """What hooks may use: the flight's pieces, and the set-point currently commanded."""

    scenario: Scenario
    build: Build
    plant: FlightPlant
    link: Transport
    ground: GroundStation | None
    fcu_trim: tuple[float, ...]
    y_trim: dict[str, float]
    period_us: int
    limits_deg: tuple[float, ...]
    surface_limits_deg: tuple[tuple[float, float], ...] = ()
    input_delay_samples: int = 0   # the scenario's input delay in flight-code periods
    phi_cmd: float = 0.0
    q_cmd: float = 0.0
    acks: dict[str, int] = field(default_factory=dict)   # label -> the FCU's answer (0 accepted), in order

    def send_setpoint(self, t_us: int, phi_rad: float, q_rad_s: float, adapt: bool, label: str) -> int:
        """Send a set-point over the ground link and wait for its acknowledgement; the FCU's result code
        (0 accepted), also kept in ``acks[label]``. Without a ground link (direct mode) it goes to the flight
        code as it is."""
        g = self.ground
        if g is None:
            from .direct import Direct

            assert isinstance(self.link, Direct), "only the direct transport has no ground link"
            self.acks[label] = self.link.setpoint(phi_rad, q_rad_s, adapt)
            return self.acks[label]
        seq = g.send_setpoint(t_us, phi_rad, q_rad_s, adapt)
        g.wait(lambda: seq in g.acks, pump=self.link.pump_ground, what=f"CRM_SETPOINT_ACK {seq}")
        self.acks[label] = int(g.acks[seq])
        return self.acks[label]


# -- the plant of a scenario ---------------------------------------------------------------------------------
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


def condition(scenario: Scenario, manifest: dict) -> tuple[float, float]:
    """Where the scenario flies: its own [plant] mach / altitude_ft (an off-design flight) where it gives them,
    else the design's flight condition."""
    mach, alt = flight_condition(manifest)
    return (mach if scenario.mach is None else scenario.mach,
            alt if scenario.altitude_ft is None else scenario.altitude_ft)


def make_plant(scenario: Scenario, manifest: dict, uncertain: bool = True) -> FlightPlant:
    """The plant a scenario flies with the flight code of ``manifest`` (sil.plantspec decides: the design's
    [plant], which the scenario may restate but not change), with the scenario's uncertainty knobs
    (``uncertain``) or nominal.

    Raises ScenarioError when the scenario names another plant, aircraft or folder than the design, sets a knob
    the plant does not implement, or names an aircraft JSBSim cannot fly."""
    from .plantspec import decide, of_manifest

    spec = decide(scenario, *of_manifest(manifest))
    if spec.model == "ghv":
        return spec.build(scenario.knobs() if uncertain else {})
    from .jsbsim import AircraftError

    try:
        return spec.build(scenario.knobs() if uncertain else {})
    except AircraftError as exc:
        raise ScenarioError(f"{scenario.path}: plant: {exc}") from None


def jsbsim_options(manifest: dict) -> dict:
    """The JSBSim plant's build options the design was linearised with (its [plant]: integration rate, fallback
    surface limits, flight-path angle, the trim's bound), so that the SIL flies the plant the design describes."""
    from .plantspec import JSBSIM_OPTIONS

    plant = manifest.get("plant", {})
    return {k: float(plant[k]) for k in JSBSIM_OPTIONS if k in plant}


def fcu_trim(scenario: Scenario, manifest: dict, plant: FlightPlant, trim) -> tuple[tuple, dict]:
    """The trim the FCU works about, for ``plant`` just trimmed (``trim``): that of the vehicle flown
    (scenario trim "plant": its commands and its true sensors there) or of the nominal vehicle ("nominal").

    Raises sil.plant.TrimError when the nominal vehicle has no trim."""
    if scenario.trim == "plant":
        return tuple(trim.commands_deg), plant.sensors()
    mach, alt = condition(scenario, manifest)
    nominal = make_plant(scenario, manifest, uncertain=False)
    tn = nominal.trim(mach, alt)
    return tuple(tn.commands_deg), nominal.sensors()


def trimmed(scenario: Scenario, build: Build, plant: FlightPlant | None = None):
    """The scenario's plant trimmed where it flies (``condition``: the design's flight condition unless the
    scenario names its own), and the trim the FCU works about:
    (plant, fcu_trim_deg, y_trim, trim summary). ``plant`` replaces the scenario's own (a campaign's dispersed
    vehicle). A condition with no trim is a ScenarioError naming the scenario."""
    from .plant import TrimError

    mach, alt = condition(scenario, build.manifest)
    plant = make_plant(scenario, build.manifest) if plant is None else plant
    try:
        tp = plant.trim(mach, alt)
        u_trim, y_trim = fcu_trim(scenario, build.manifest, plant, tp)
    except TrimError as exc:
        raise ScenarioError(f"{scenario.path}: plant: {exc}") from None
    return plant, u_trim, y_trim, tp.summary


# -- the loop ---------------------------------------------------------------------------------------------
def fly(scenario: Scenario, build: Build, out_dir: Path, plant: FlightPlant, fcu_trim, y_trim,
        mode: str = "inproc", n_ticks: int | None = None, pace: float | None = None,
        gcs_mirror: tuple[str, int] | None = None, hil_quantise_like_can: bool = False,
        sensor_model=None, hooks=(), trim_summary: str = "", signing_key: bytes | None = None) -> RunResult:
    """Fly ``plant`` (built and trimmed: its state is the initial condition) with the FCU of ``build``,
    engaged about ``fcu_trim`` (surfaces, deg) and ``y_trim`` (sensor values); logs into ``out_dir``.

    ``n_ticks``: flight length in periods (the scenario's duration by default). ``pace``: at most that many
    times real time (e.g. 1.0 to watch it live); it changes when ticks happen on the wall clock, never what they
    compute. ``gcs_mirror`` (127.0.0.1, port): an outside ground station (MAVProxy: ``mavproxy.py
    --master=udpin:127.0.0.1:PORT``), the FCU's ground link 1: the FCU sends its telemetry there and serves what
    comes back (sil/ground.py).
    ``signing_key`` (32 bytes, sil/signing.py): MAVLink 2 message signing on both ground links, the FCU's and
    the SIL's ground station's (None: no signing, unsigned messages taken).
    ``hil_quantise_like_can`` (separate-process mode): the HIL values rounded to the CAN resolutions.
    ``sensor_model`` (sil.plant.SensorModel): measurement errors between the plant's true sensors and the FCU.
    ``hooks``: :class:`Hook` objects (observers, injectors). ``mode="direct"``: no bus and no ground link,
    ``build`` is then the flight code's batch library (sil.campaign.cbatch.BatchLib, see sil/direct.py).
    """
    from .ground import GroundStation, load_dialect

    if pace is not None and not pace > 0:
        raise ValueError(f"pace must be > 0, got {pace!r}")
    if mode not in CORE_MODES:
        raise ValueError(f"mode must be one of {CORE_MODES}, got {mode!r}")
    out_dir = Path(out_dir)
    tick_us = period_us(build.manifest)
    input_delay = scenario.input_delay_samples(tick_us)   # a delay that is no whole number of periods: refused
    if mode != "direct":   # a direct flight writes no logs
        out_dir.mkdir(parents=True, exist_ok=True)
    if n_ticks is None:
        n_ticks = int(round(scenario.duration_s / (tick_us * 1e-6)))
    limits = tuple(float(v) for v in plant.limits_deg)
    travel = tuple((float(lo), float(hi)) for lo, hi in plant.surface_limits_deg)
    sp0 = scenario.setpoints[0]

    link: Transport
    ground: GroundStation | None
    if mode == "direct":
        from .direct import Direct
        ground, link = None, Direct(build)
    else:
        dialect = load_dialect(build.pymav)
        ground = GroundStation(dialect, None, out_dir / "ground.tlog", key=signing_key)
        if mode == "inproc":
            from .inproc import InProcess
            link = InProcess(build, out_dir / "can.blf", tick_us=tick_us, initial_cmd_deg=fcu_trim,
                             outside_gcs=gcs_mirror, key=signing_key)
        else:
            from .hil import SeparateProcess
            link = SeparateProcess(build, out_dir / "hil.tlog", dialect, quantise_like_can=hil_quantise_like_can,
                                   outside_gcs=gcs_mirror, key=signing_key)
    try:
        link.start(u_trim_deg=fcu_trim, y_trim=y_trim, limits_deg=list(limits), phi_cmd_rad=sp0.phi_deg * RAD,
                   q_cmd_rad_s=sp0.q_deg_s * RAD, adapt=scenario.adapt, surface_limits_deg=travel)
        if ground is not None:
            ground.fcu_addr = link.gcs_addr
            link.set_ground(ground.addr)
        ctx = Context(scenario=scenario, build=build, plant=plant, link=link, ground=ground,
                      fcu_trim=tuple(fcu_trim), y_trim=dict(y_trim), period_us=tick_us, limits_deg=limits,
                      surface_limits_deg=travel, input_delay_samples=input_delay)
        for h in hooks:
            h.start(ctx)
        res = _loop(ctx, mode, out_dir, n_ticks, pace, sensor_model, tuple(hooks))
        res.trim = trim_summary
        return res
    finally:
        link.close()
        if ground is not None:
            ground.close()


def _loop(ctx: Context, mode, out_dir, n_ticks, pace, sensor_model, hooks) -> RunResult:
    from .plant import VehicleLost

    scenario, build, plant, link, ground = ctx.scenario, ctx.build, ctx.plant, ctx.link, ctx.ground
    tick_us = ctx.period_us
    T = tick_us * 1e-6
    rows: list[tuple[float, ...]] = []   # one tuple of floats per tick, in the order of TRACE_NAMES
    no_cmd = (math.nan,) * 3
    setpoints = list(scenario.setpoints)
    sp_next = 0
    diverged, reason, left_model = False, "", False
    k_end = n_ticks
    exchangers = [h for h in hooks if type(h).exchange is not Hook.exchange]
    if len(exchangers) > 1:
        raise ValueError(f"at most one hook may do the exchange, got {len(exchangers)}")
    exchanger = exchangers[0] if exchangers else None
    samplers = [h for h in hooks if type(h).sample is not Hook.sample]
    shapers = [h for h in hooks if type(h).plant_commands is not Hook.plant_commands]
    observers = [h for h in hooks if type(h).tick is not Hook.tick]
    pre = [h for h in hooks if type(h).before_tick is not Hook.before_tick]
    post = [h for h in hooks if type(h).after_exchange is not Hook.after_exchange]
    # the commands on their way to the plant, oldest first: before engagement, those holding the trimmed plant
    delay_line = deque(list(plant.truth().surface_deg) for _ in range(ctx.input_delay_samples))
    wall0 = time.perf_counter()
    for k in range(n_ticks + 1):
        t_us = k * tick_us
        t_s = t_us * 1e-6
        if pace is not None:
            lag = wall0 + t_s / pace - time.perf_counter()
            if lag > 0:
                time.sleep(lag)
        while sp_next < len(setpoints) and setpoints[sp_next].t_s <= t_s + 1e-12:
            sp = setpoints[sp_next]
            ctx.phi_cmd, ctx.q_cmd = sp.phi_deg * RAD, sp.q_deg_s * RAD
            if ctx.send_setpoint(t_us, ctx.phi_cmd, ctx.q_cmd, scenario.adapt, f"setpoint[{sp_next}]") != 0:
                raise ScenarioError(f"{scenario.path}: setpoint[{sp_next}] refused by the FCU (outside the design's "
                                    f"command range)")
            sp_next += 1
        for h in pre:
            h.before_tick(ctx, k, t_s, t_us)
        s = plant.sensors()
        tr = plant.truth()
        head = (t_s, s["phi"], s["theta"], s["psi"], s["p"], s["q"], s["r"], s["alpha"], s["beta"])
        tail = (*tr.surface_deg, *tr.surface_rate_deg_s, ctx.phi_cmd, ctx.q_cmd)
        why = _diverged(scenario, tr)
        if why or k == n_ticks:   # the last row: no command
            rows.append(head + no_cmd + tail)
            if why:
                diverged, reason, k_end = True, why, k
            for h in observers:
                h.tick(ctx, Tick(k, t_s, t_us, tr, s, s, None, None, ctx.phi_cmd, ctx.q_cmd))
            break
        sample = sensor_model.read(s) if sensor_model is not None else s
        for h in samplers:
            sample = h.sample(ctx, k, t_s, sample)
        if exchanger is not None:
            u = exchanger.exchange(ctx, k, t_s, t_us, sample, tr)
        else:
            u = link.exchange(k, t_s, t_us, sample, tr)
        for h in post:
            h.after_exchange(ctx, k, t_s, t_us)
        rows.append(head + tuple(u) + tail)
        u_plant = u
        if delay_line:
            delay_line.append(list(u))
            u_plant = delay_line.popleft()
        for h in shapers:
            u_plant = h.plant_commands(ctx, k, t_s, u_plant, tr)
        for h in observers:
            h.tick(ctx, Tick(k, t_s, t_us, tr, s, sample, u, u_plant, ctx.phi_cmd, ctx.q_cmd))
        if k % GROUND_POLL_TICKS == 0 and ground is not None:
            ground.poll()   # telemetry is stamped with its own time: when it is read does not matter
        try:
            plant.step(u_plant, T)
        except VehicleLost as exc:
            diverged, reason, k_end, left_model = True, str(exc), k + 1, True
            rows.append((math.nan,) * len(TRACE_NAMES))   # the tick the vehicle did not reach
            break
    for h in hooks:
        h.finish(ctx)
    counts = link.finish(ground)
    wall = time.perf_counter() - wall0
    files = link.files()
    if ground is not None:
        ground.poll()
        ground.write_tlog()
        counts.update({"gcs_sent": ground.sent, "gcs_received": ground.received, "gcs_bad": ground.bad})
        files["ground_tlog"] = str(ground.tlog_path)
    arr = np.array(rows, dtype=float)
    traces = {n: arr[:, i].copy() for i, n in enumerate(TRACE_NAMES)}
    commands = _commands_flown(ground, traces)
    numeric = str(build.manifest.get("numeric") or backends.default().name)
    return RunResult(scenario=scenario, mode=mode, numeric=numeric,
                     out_dir=out_dir, diverged=diverged, reason=reason, t_end_s=k_end * T, traces=traces,
                     telemetry=_telemetry(ground), counts=counts, wall_s=wall, files=files, plant=plant.model,
                     left_model=left_model, limits_deg=ctx.limits_deg,
                     surface_limits_deg=ctx.surface_limits_deg, commands=commands)


def _diverged(scenario: Scenario, tr: Truth) -> str:
    """Why the flight stops at the true state ``tr``; '' if it goes on."""
    if not tr.finite:
        return "non-finite plant state"
    a, b = abs(tr.alpha) / RAD, abs(tr.beta) / RAD
    if not (a <= scenario.abs_alpha_deg):
        return f"|alpha| = {a:.2f} deg beyond the envelope {scenario.abs_alpha_deg:g} deg"
    if not (b <= scenario.abs_beta_deg):
        return f"|beta| = {b:.2f} deg beyond the envelope {scenario.abs_beta_deg:g} deg"
    return ""


def _telemetry(ground) -> dict[str, np.ndarray]:
    arr = np.array(ground.adapt if ground is not None else [], dtype=float).reshape(-1, 3)
    return {"t": arr[:, 0] * 1e-6, "theta_norm_lon": arr[:, 1], "theta_norm_lat": arr[:, 2]}


__all__ = ["MODES", "SURFACES", "TRACE_NAMES", "Context", "Hook", "RunResult", "Tick", "condition",
           "flight_condition", "fly",
           "make_plant", "trimmed"]
