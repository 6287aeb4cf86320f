"""In-process mode: the FCU as a shared library (cffi), CAN frames on python-can's virtual bus.

Nodes on the bus: the sensor node, one servo node per surface, the FCU node, and a bus monitor that writes
the CAN log (BLF, through can.Logger). The ground links are real UDP on 127.0.0.1 (sil/ground.py): link 0 to
the SIL's ground station, link 1 to an outside one when ``outside_gcs`` is given.
"""

from __future__ import annotations

import itertools
from pathlib import Path

from .build import SURFACES, Build
from .bus import BusMonitor, FcuNode, SensorNode, ServoNode, load_dbc
from .fcu_lib import OUT_LINK, Fcu, fcu_counts
from .ground import FcuGroundPort, LinkError

_run_ids = itertools.count()


class InProcess:
    def __init__(self, build: Build, can_log: Path, tick_us: int, initial_cmd_deg,
                 outside_gcs: tuple[str, int] | None = None, key: bytes | None = None):
        self.can_log = Path(can_log)
        self.key = key
        self.fcu = Fcu(build.lib)
        db = load_dbc(build.dbc)
        channel = f"crmgen-sil-{next(_run_ids)}"
        self.monitor = BusMonitor(channel, str(self.can_log))
        self.sensor = SensorNode(db, channel)
        self.servos = [ServoNode(db, channel, s, initial_cmd_deg[i]) for i, s in enumerate(SURFACES)]
        self.node = FcuNode(self.fcu, channel)
        self.port = FcuGroundPort(self.fcu)
        self.gcs_addr = self.port.addr
        self.outside = None if outside_gcs is None else FcuGroundPort(self.fcu, link=1, peer=outside_gcs)
        self.travel_deg: list[tuple[float, float]] = []

    def start(self, u_trim_deg, y_trim, limits_deg, phi_cmd_rad, q_cmd_rad_s, adapt,
              surface_limits_deg=None) -> None:
        """``limits_deg``: the FCU's scale of each surface (the larger side); ``surface_limits_deg``: the travel
        per side, (min, max), which the servos report their stops against (symmetric if not given)."""
        self.fcu.init(u_trim_deg, y_trim, limits_deg, phi_cmd_rad, q_cmd_rad_s, adapt)
        if self.key is not None:   # both ground links sign (fcu_init cleared any key)
            from .signing import wall_clock_stamp
            self.fcu.set_key(0, self.key)                       # from the simulation's time alone
            self.fcu.set_key(1, self.key, wall_clock_stamp())   # an outside station judges it by its clock
        if self.outside is not None:
            self.fcu.gcs_link_enable(1)
            self.outside.flush()
        self.travel_deg = ([(float(lo), float(hi)) for lo, hi in surface_limits_deg] if surface_limits_deg else
                           [(-float(v), float(v)) for v in limits_deg])

    def set_ground(self, addr) -> None:
        self.port.peer = addr

    def pump_ground(self, timeout_s: float = 0.0) -> None:
        self.port.pump(timeout_s)

    def exchange(self, k: int, t_s: float, t_us: int, sample: dict, truth) -> list[float]:
        """One tick: servo feedback and the sample set on the bus, the FCU's step, its commands delivered."""
        self.servo_feedback(k, t_s, truth)
        self.sensor.publish(k, t_s, t_us, sample)
        if self.node.poll(t_s, t_us) != 1:
            raise LinkError(f"t = {t_s:.4f} s: the FCU did not step exactly once on the sample set")
        return self.deliver()

    def servo_feedback(self, k: int, t_s: float, truth) -> None:
        """Each servo reports the surface's true position and rate (sil.plant.interface.Truth)."""
        for i, servo in enumerate(self.servos):
            pos, rate = truth.surface_deg[i], truth.surface_rate_deg_s[i]
            lo, hi = self.travel_deg[i]
            servo.feedback(k, t_s, pos, rate, pos >= hi - 1e-9 or pos <= lo + 1e-9)

    def send_sensor_frame(self, frame_id: int, data: bytes, t_s: float) -> None:
        """A frame put on the bus as the sensor node would (a fault injector's own frames)."""
        import can

        self.sensor.bus.send(can.Message(timestamp=t_s, arbitration_id=frame_id, data=bytes(data),
                                         is_extended_id=False))

    def step_sample(self, sample_us: int, signals, t_s: float) -> None:
        """Hand the FCU a sample directly on its sample path (fcu_step_sample, as a HIL_SENSOR carries one:
        floats, so NaN and Inf can be), and put its commands on the bus."""
        import can

        self.fcu.step_sample(sample_us, signals)
        for fid, data in self.fcu.can_tx():
            self.node.bus.send(can.Message(timestamp=t_s, arbitration_id=fid, data=data, is_extended_id=False))
            self.node.counts.sent += 1

    def deliver(self) -> list[float]:
        """After the FCU's turn: servos take their command frames, the ground link and the bus log catch up;
        the surface commands (deg) the servos now hold."""
        for servo in self.servos:
            servo.poll()
        self.port.pump()
        if self.outside is not None:
            self.outside.pump()
        self.monitor.poll()
        return [servo.command_deg for servo in self.servos]

    def finish(self, ground) -> dict[str, int]:
        """Ask for the final CRM_STATUS, wait until the ground has every message the FCU sent; the counts."""
        self.fcu.lib.fcu_gcs_send_status()
        self.port.flush()
        if self.outside is not None:   # what the last tick queued for the outside station goes out too
            self.outside.flush()
        ground.wait(lambda: ground.received >= self.port.tx, pump=self.port.pump, what="final telemetry")
        self.monitor.poll()
        c = self.fcu.counters()
        link1 = {k_as: c[k] for k, k_as in OUT_LINK.items()}
        plant_sent = self.sensor.counts.sent + sum(s.counts.sent for s in self.servos)
        return {
            "can_frames_sent": plant_sent + self.node.counts.sent,
            "can_frames_on_wire": self.monitor.frames,
            "can_plant_sent": plant_sent,
            "can_fcu_received": self.node.counts.received,
            "can_fcu_accepted": c["can_rx"],
            "can_fcu_sent": self.node.counts.sent,
            "can_servo_received": sum(s.counts.received for s in self.servos),
            "can_frames_rejected": c["can_rejected"] + sum(s.counts.rejected for s in self.servos),
            "can_counter_skips": c["can_skipped"],
            "can_fcu_tx_dropped": c["can_tx_dropped"],
            "hil_sent": 0,
            "hil_received": 0,
            **fcu_counts({**c, "flags": self.fcu.status().flags}, link1),
        }

    def files(self) -> dict[str, str]:
        return {"can_log": str(self.can_log)}

    def close(self) -> None:
        self.monitor.close()
        for bus in (self.sensor.bus, self.node.bus, *(s.bus for s in self.servos)):
            bus.shutdown()
        self.port.close()
        if self.outside is not None:
            self.outside.close()
