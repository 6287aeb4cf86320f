"""Fault layer of the SIL: fault scenarios as data (``scenarios/faults/*.toml``), injected between the
plant's nodes and the flight computer, with the FCU's answer measured every tick.

A fault scenario names a nominal scenario (``base``, flown through the flight core as ``crmgen sil run`` flies
it: plant, FCU set-up, set-points) and a list of faults, each active over a time window::

    schema = 1
    name = "f01_rates_dropout"
    description = "IMU_RATES frames lost for 0.5 s"
    base = "../c_uncertain_adaptive.toml"
    design = "../../vehicles/x.toml"      # optional: the design to fly (default: the fault table's design)
    duration_s = 6.0                      # optional: shorter than the base scenario
    [[fault]]
    kind = "drop"                         # see KINDS
    frame = "IMU_RATES"
    t_start_s = 2.0
    t_end_s = 2.5
    [expect]
    counters = ["stale", "faults_lon", "faults_lat"]   # FCU counters that must rise (the detection)
    # or: undetectable = "why the FCU cannot see this fault"  (reported as such, never as detected)
    outcome = "flies"                     # "flies", or "lost" (the vehicle leaves the envelope, declared)
    [drift]                               # optional (a long run with no [[fault]]): measurement errors and a
    noise = { p = 0.002, q = 0.002 }      # bounded disturbance; noise: standard deviation per sensor channel
    disturbance_deg = 0.5                 # amplitude of three sines added to the surface positions the plant gets
    disturbance_period_s = 7.0            # base period of the sines (periods 7, 5.4, 10 s by default)
    seed = 600                            # of the noise generator

Fault kinds (frame: IMU_RATES, IMU_ATT, IMU_ACC, ADS_AIR, IMU_TIME, or ALL for drop):

- ``drop`` frame: not sent; ``repeat`` frame: the last frame sent before the window, resent unchanged (stale
  data, repeated counter); ``skip_counter`` frame: the rolling counter jumps by 2; ``bad_crc`` frame: one data
  bit flipped after the checksum; ``bad_length`` frame: sent with 7 bytes; ``unknown_id``: ``count`` extra
  frames per tick with identifier ``id``; ``value`` frame/signal/value: a physical value encoded in place of
  the measurement (the DBC clips to its range; values beyond the flight code's declared range must be
  refused); ``nonfinite`` signal/value (nan, inf, -inf): the sample handed to the FCU on its sample path
  (fcu_step_sample, as a HIL_SENSOR float carries it: CAN's integer signals cannot);
- ``flood`` factor: factor - 1 extra copies of every frame of the tick (repeated counters) and as many frames
  of an unknown identifier: the bus at ``factor`` times its nominal rate;
- ``delay`` ticks: every sample is the one of ``ticks`` ticks earlier; ``jitter`` max_ticks seed: each tick's
  sample is 0..max_ticks ticks old (random, seeded), so samples repeat and go back in time;
- ``gcs_garbage`` bytes seed: that many random bytes per tick on the ground link; ``gcs_malformed`` at t_start:
  a CRM_SETPOINT with a bad CRC, a truncated one, one with NaN, one with an unknown message id;
- ``surface_stuck`` surface [at_deg]: from t_start the surface stays where it was (or at at_deg);
- ``setpoint`` phi_deg q_deg_s at t_start: a set-point beyond the design's command envelope, sent by the ground.

Per tick the FCU's own status is read (commands, Theta norms, counters); the result has what the report
needs: NaN or limit violations, which counters rose, whether Theta moved on a step whose input was refused,
whether the vehicle stayed in the envelope, the worst tracking error after the fault, and whether the logs
are complete (every CAN frame on the wire in the CAN log, every ground-link message received).
"""

from __future__ import annotations

import math
import random
from collections import deque
import struct
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from generator import tomlio
from generator.schema.common import validate

from .build import SIGNALS
from . import build as silbuild
from .flight import Context, Hook
from .plant.interface import SURFACES
from .scenario import Scenario, ScenarioError
from .scenario import load as load_scenario
from .schema import faults as schema
from .schema.faults import COUNTERS, KINDS  # noqa: F401 (KINDS: callers read faults.KINDS)

RAD = math.pi / 180.0


@dataclass(frozen=True)
class Fault:
    kind: str
    t_start_s: float
    t_end_s: float
    params: dict

    def active(self, t_s: float) -> bool:
        return self.t_start_s <= t_s + 1e-12 < self.t_end_s


@dataclass(frozen=True)
class FaultScenario:
    path: str
    name: str
    description: str
    base: Scenario
    duration_s: float
    faults: tuple[Fault, ...]
    counters: tuple[str, ...]
    undetectable: str
    outcome: str
    drift: schema.Drift = field(default_factory=schema.Drift)  # a long run's noise and disturbance (none)
    design: str = ""              # the design file to fly (default: the fault table's), resolved path

    @property
    def t_fault_s(self) -> float:
        return min((f.t_start_s for f in self.faults), default=0.0)


def _fail(path, key, msg):
    return ScenarioError(f"{path}: {key}: {msg}")


_WINDOW = ("kind", "t_start_s", "t_end_s")


def load(path: str | Path) -> FaultScenario:
    """Load and check a fault scenario (the schema: sil/schema/faults.py); ScenarioError names the file
    and the key."""
    p = str(path)
    doc = validate(schema.FaultScenario, tomlio.read(p, ScenarioError, "fault scenario"), p, ScenarioError)
    base = load_scenario(Path(p).parent / doc.base)
    duration = base.duration_s if doc.duration_s is None else doc.duration_s
    faults = []
    for i, f in enumerate(doc.fault):
        key = f"fault[{i}]"
        if f.t_start_s > duration:
            raise _fail(p, f"{key}.t_start_s", f"must be <= {duration:g}, got {f.t_start_s:g}")
        t1 = duration if f.t_end_s is None else f.t_end_s
        if not f.t_start_s <= t1 <= duration:
            raise _fail(p, f"{key}.t_end_s", f"must be in [{f.t_start_s:g}, {duration:g}], got {t1:g}")
        params = {k: getattr(f, k) for k in type(f).model_fields if k not in _WINDOW and k in f.model_fields_set}
        faults.append(Fault(f.kind, f.t_start_s, t1, params))
    design = ""
    if doc.design is not None:
        design = str((Path(p).parent / doc.design).resolve())
        if not Path(design).is_file():
            raise _fail(p, "design", f"no such design file {design}")
    drift = doc.drift if doc.drift is not None else schema.Drift()
    return FaultScenario(p, doc.name, doc.description, base, duration, tuple(faults), tuple(doc.expect.counters),
                         doc.expect.undetectable, doc.expect.outcome, drift, design)


# ---- the run ---------------------------------------------------------------------------------------------------

@dataclass
class FaultResult:
    scenario: FaultScenario
    numeric: str
    ticks: int
    t_end_s: float
    diverged: bool
    reason: str
    nonfinite_cmd: int            # ticks with a non-finite command held by the FCU or sent to a servo
    limit_violations: int         # ticks with a command beyond its position limit
    counters_before: dict
    counters_end: dict
    telemetry_status: dict        # last CRM_STATUS received by the ground
    theta_moved_on_fault: int     # steps where an axis refused its input and its Theta still changed
    fault_steps: int              # steps where an axis refused its input
    worst_phi_err_deg: float
    worst_q_err_deg_s: float
    setpoint_acks: dict
    logs_complete: bool
    logs_detail: str
    traces: dict = field(default_factory=dict)

    def rose(self) -> dict[str, int]:
        return {c: self.counters_end[c] - self.counters_before[c] for c in COUNTERS
                if self.counters_end[c] != self.counters_before[c]}

    @property
    def detected(self) -> bool:
        if not self.scenario.counters:
            return False
        r = self.rose()
        return all(r.get(c, 0) > 0 for c in self.scenario.counters)


def run(fs: FaultScenario, build, out_dir: Path, duration_s: float | None = None) -> FaultResult:
    """Fly ``fs`` in-process with the FCU of ``build`` through the flight core (sil/flight.py), the faults
    injected by a :class:`FaultHook`; logs into ``out_dir``."""
    from sil.plant.sensors import SensorErrors, SensorModel

    from .flight import fly, trimmed

    sc = fs.base
    rate_hz = float(build.manifest["rate_hz"])   # the sensor model's rate
    T = silbuild.period_us(build.manifest) * 1e-6
    duration = fs.duration_s if duration_s is None else min(duration_s, fs.duration_s)
    plant, fcu_trim, y_trim, summary = trimmed(sc, build)
    noise = SensorModel(SensorErrors(noise=dict(fs.drift.noise), seed=fs.drift.seed), rate_hz) \
        if fs.drift.noise else None
    hook = FaultHook(fs, build)
    res = fly(sc, build, out_dir, plant, fcu_trim, y_trim, mode="inproc", n_ticks=int(round(duration / T)),
              sensor_model=noise, hooks=(hook,), trim_summary=summary)
    return hook.result(res)


class FaultHook(Hook):
    """The fault scenario's injections and the per-tick measurements of the FCU's answer.

    It takes over the tick's exchange (the sensor node's frames, with the faults applied to the frames and
    samples it sends), sends the scenario's own set-points beyond the envelope, garbles the ground link, holds
    stuck surfaces and adds the drift run's disturbance to what the plant receives; it reads the FCU's status
    around every step (NaN and limit checks, Theta frozen on refused inputs)."""

    def __init__(self, fs: FaultScenario, build):
        self.fs = fs
        self.numeric = build.numeric
        self.sent = 0                       # sensor-side frames put on the wire (faulty ones included)
        self.last: dict[int, bytes] = {}    # last frame sent per identifier (for repeat)
        self.rng = {id(f): random.Random(int(f.params.get("seed", 0))) for f in fs.faults}
        self.malformed_done: set[int] = set()
        self.samples: deque[dict] = deque(maxlen=256)   # the last samples (delay, jitter), not the whole flight
        self.before: dict | None = None
        self.nonfinite = self.violations = self.moved = self.fault_steps = 0
        self.worst_phi = self.worst_q = 0.0
        self.rows: list[tuple] = []
        self.stuck: dict[int, float] = {}
        self.dist_amp = fs.drift.disturbance_deg
        self.dist_period = fs.drift.disturbance_period_s
        # the adapter's axis order is the manifest's (sil/build.py), the roles are the manifest's
        m = silbuild.contract_of(build.manifest)
        self.n_axes = len(m.axes)
        self.lon_i, self.lat_i = m.index("longitudinal"), m.index("lateral")
        self._ucmd: list[float] = []
        self._theta: list[float] = []
        self._ctx: Context | None = None

    def _active(self, t_s: float, kind: str):
        return [f for f in self.fs.faults if f.kind == kind and f.active(t_s)]

    # -- hooks ------------------------------------------------------------------------------------------------
    def start(self, ctx) -> None:
        self._ctx = ctx

    def before_tick(self, ctx, k, t_s, t_us) -> None:
        if self.before is None and t_s + 1e-12 >= self.fs.t_fault_s:
            self.before = ctx.link.fcu.counters()
        for f in self.fs.faults:
            if f.kind == "setpoint" and f.active(t_s) and f"fault@{f.t_start_s:g}" not in ctx.acks:
                ctx.send_setpoint(t_us, f.params["phi_deg"] * RAD, f.params["q_deg_s"] * RAD, ctx.scenario.adapt,
                                  label=f"fault@{f.t_start_s:g}")

    def sample(self, ctx, k, t_s, sample):
        self.samples.append(sample)
        return sample

    def exchange(self, ctx, k, t_s, t_us, sample, truth) -> list[float]:
        fcu = ctx.link.fcu
        st0 = fcu.status()
        th0 = [float(st0.axes.theta_norm[i]) for i in range(self.n_axes)]
        f0 = [int(st0.axes.faults[i]) for i in range(self.n_axes)]
        u = self._inject(ctx, k, t_s, t_us, truth)
        self._ground_faults(ctx, t_us, t_s)
        st = fcu.status()
        ucmd = [float(st.u_cmd_deg[i]) for i in range(3)]
        travel = ctx.surface_limits_deg
        for i in range(3):
            lo, hi = travel[i]
            if not math.isfinite(ucmd[i]) or not math.isfinite(u[i]):
                self.nonfinite += 1
            elif not (lo - 1e-6 <= ucmd[i] <= hi + 1e-6 and lo - 1e-3 <= u[i] <= hi + 1e-3):
                self.violations += 1
        for i in range(self.n_axes):
            if int(st.axes.faults[i]) != f0[i]:
                self.fault_steps += 1
                if float(st.axes.theta_norm[i]) != th0[i]:
                    self.moved += 1
        self._ucmd = ucmd
        self._theta = [float(st.axes.theta_norm[i]) for i in range(self.n_axes)]
        return u

    def plant_commands(self, ctx, k, t_s, u, truth) -> list[float]:
        for f in self.fs.faults:
            if f.kind == "surface_stuck" and f.active(t_s):
                i = SURFACES.index(f.params["surface"])
                self.stuck.setdefault(i, float(f.params.get("at_deg", truth.surface_deg[i])))
        u_plant = list(u)
        for i, v in self.stuck.items():
            u_plant[i] = v
        if self.dist_amp > 0.0:
            w = 2.0 * math.pi / self.dist_period
            d = self.dist_amp * np.array([math.sin(w * t_s), math.sin(1.3 * w * t_s + 1.0),
                                          math.sin(0.7 * w * t_s + 2.0)])
            u_plant = [u_plant[i] + float(d[i]) for i in range(3)]
        return u_plant

    def tick(self, ctx, tick) -> None:
        if tick.u is None:      # the tick the flight ended at: sampled, not stepped
            return
        s, t_s = tick.sensors, tick.t_s
        if t_s + 1e-12 >= self.fs.t_fault_s:
            self.worst_phi = max(self.worst_phi, abs(s["phi"] - tick.phi_cmd) / RAD)
            self.worst_q = max(self.worst_q, abs(s["q"] - tick.q_cmd) / RAD)
        if tick.k % 4 == 0:
            th = self._theta
            self.rows.append((t_s, s["phi"] / RAD, tick.phi_cmd / RAD, s["q"] / RAD, tick.q_cmd / RAD, *self._ucmd,
                              th[self.lon_i] if self.lon_i >= 0 else float("nan"),
                              th[self.lat_i] if self.lat_i >= 0 else float("nan")))

    def finish(self, ctx) -> None:
        if self.before is None:
            self.before = ctx.link.fcu.counters()

    # -- the result -----------------------------------------------------------------------------------------
    def result(self, res) -> FaultResult:
        """The FaultResult of the flight ``res`` (sil.flight.RunResult) this hook was part of."""
        ctx = self._ctx
        if ctx is None or self.before is None:
            raise RuntimeError("FaultHook.result: the hook was not part of a flight")
        from .inproc import InProcess

        link, ground = ctx.link, ctx.ground
        if not isinstance(link, InProcess) or ground is None:
            raise RuntimeError("FaultHook.result: fault scenarios fly in-process, with the ground link")
        counts = res.counts
        end = link.fcu.counters()
        wire = link.monitor.frames
        sent = self.sent + counts["can_plant_sent"] - link.sensor.counts.sent + counts["can_fcu_sent"]
        complete = (wire == sent) and ground.received >= link.port.tx and ground.bad == 0
        detail = (f"CAN: {wire} frames logged of {sent} sent; ground link: {ground.received} of {link.port.tx} "
                  f"FCU messages received, {ground.bad} bad")
        status_msg = ground.last.get("CRM_STATUS")
        tel = {c: int(getattr(status_msg, c)) for c in (*COUNTERS, "flags")} if status_msg is not None else {}
        names = ("t", "phi_deg", "phi_cmd_deg", "q_deg_s", "q_cmd_deg_s", "cmd_elev", "cmd_ail", "cmd_rud",
                 "theta_norm_lon", "theta_norm_lat")
        arr = np.array(self.rows, dtype=float).reshape(-1, len(names))
        traces = {n: arr[:, i] for i, n in enumerate(names)}
        T = ctx.period_us * 1e-6
        ticks = int(round(res.t_end_s / T))
        return FaultResult(self.fs, self.numeric, ticks, res.t_end_s, res.diverged, res.reason, self.nonfinite,
                           self.violations, {c: int(self.before.get(c, 0)) for c in COUNTERS},
                           {c: int(end.get(c, 0)) for c in COUNTERS}, tel, self.moved, self.fault_steps,
                           self.worst_phi, self.worst_q, dict(ctx.acks), complete, detail, traces)

    # -- the injections -----------------------------------------------------------------------------------------
    def _sample(self, k: int, t_s: float) -> tuple[dict, int]:
        """The sample handed over at tick k and the tick it was taken at (older under delay or jitter)."""
        samples = self.samples
        age = 0
        for f in self._active(t_s, "delay"):
            age = max(age, int(f.params["ticks"]))
        for f in self._active(t_s, "jitter"):
            age = max(age, self.rng[id(f)].randint(0, int(f.params["max_ticks"])))
        age = min(age, len(samples) - 1)
        return samples[len(samples) - 1 - age], k - age

    def _inject(self, ctx, k: int, t_s: float, t_us: int, truth) -> list[float]:
        from .bus import VALID_BITS

        link = ctx.link
        link.servo_feedback(k, t_s, truth)
        sample, j = self._sample(k, t_s)
        sample_us = j * ctx.period_us
        nonfinite = self._active(t_s, "nonfinite")
        if nonfinite:
            # the HIL sample path: floats, so NaN and Inf can be carried
            sig = [float(sample[n]) for n in SIGNALS]
            for f in nonfinite:
                sig[SIGNALS.index(f.params["signal"])] = float(f.params["value"])
            link.step_sample(sample_us, sig, t_s)
        else:
            sensor = link.sensor
            sensor.drain()
            frames = []
            valid = 0
            for fr, sig, div in sensor.frames:
                if k % div:
                    continue
                values = {kk: sample[v] for kk, v in sig.items()}
                for f in self._active(t_s, "value"):
                    if f.params["frame"] == fr.msg.name:
                        values[_dbc_signal(f.params["signal"])] = float(f.params["value"])
                frames.append((fr, values))
                valid |= VALID_BITS[fr.msg.name]
            frames.append((sensor.time, {"TIME_US": sample_us & 0xFFFFFFFF, "VALID": valid}))
            drop_all = any(f.params["frame"] == "ALL" for f in self._active(t_s, "drop"))
            wire: list[tuple[int, bytes]] = []
            for fr, values in frames:
                name = fr.msg.name
                if drop_all or any(f.params["frame"] == name for f in self._active(t_s, "drop")):
                    continue
                if any(f.params["frame"] == name for f in self._active(t_s, "repeat")) and fr.id in self.last:
                    wire.append((fr.id, self.last[fr.id]))
                    continue
                if any(f.params["frame"] == name for f in self._active(t_s, "skip_counter")):
                    fr.counter = (fr.counter + 1) & 0x0F
                data = bytearray(fr.encode(values))
                self.last[fr.id] = bytes(data)
                if any(f.params["frame"] == name for f in self._active(t_s, "bad_crc")):
                    data[0] ^= 0x01
                if any(f.params["frame"] == name for f in self._active(t_s, "bad_length")):
                    data = data[:7]
                wire.append((fr.id, bytes(data)))
            for f in self._active(t_s, "unknown_id"):
                wire[:0] = [(int(f.params["id"]), bytes(8))] * int(f.params["count"])
            for f in self._active(t_s, "flood"):
                extra: list[tuple[int, bytes]] = []
                for fid, payload in wire:
                    extra += [(fid, payload)] * (int(f.params["factor"]) - 1)
                    extra += [(0x7F0, bytes(8))] * (int(f.params["factor"]) - 1)
                wire += extra
            for fid, payload in wire:
                link.send_sensor_frame(fid, payload, t_s)
                self.sent += 1
            stepped = link.node.poll(t_s)
            if stepped > 1:
                from .ground import LinkError
                raise LinkError(f"t = {t_s:.4f} s: the FCU stepped {stepped} times on one tick")
        return link.deliver()

    def _ground_faults(self, ctx, t_us: int, t_s: float) -> None:
        g = ctx.ground
        for f in self._active(t_s, "gcs_garbage"):
            r = self.rng[id(f)]
            g.send_raw(t_us, bytes(r.randrange(256) for _ in range(int(f.params["bytes"]))))
        for f in self._active(t_s, "gcs_malformed"):
            if id(f) in self.malformed_done:
                continue
            self.malformed_done.add(id(f))
            mav = g.mav
            good = mav.crm_setpoint_encode(1, 0, 60000, 0.1, 0.0, 1).pack(mav)
            bad_crc = bytearray(good)
            bad_crc[-1] ^= 0xFF
            nan_sp = mav.crm_setpoint_encode(1, 0, 60001, float("nan"), 0.0, 1).pack(mav)
            unknown = bytearray(good)
            unknown[7:10] = struct.pack("<I", 0x00FFFE)[:3]        # a message id no dialect defines
            # the truncated packet goes last: the parser would take the next packet's bytes as its remainder
            for buf in (nan_sp, bytes(bad_crc), bytes(unknown), good[: len(good) // 2]):
                g.send_raw(t_us, buf)
        ctx.link.pump_ground()


def _dbc_signal(name: str) -> str:
    return name.upper()
