"""The plant-side CAN nodes and the FCU node, on python-can's virtual bus.

Every node is its own ``can.Bus(interface="virtual")`` on one channel, as separate boxes on one wire would be:
the sensor node (IMU and air data), one servo node per surface, the FCU node (the C flight computer loaded
with cffi) and a bus monitor that writes the CAN log. Frame layouts come from ``sil/can/ghv.dbc`` through
cantools; the C side uses the codec cantools generated from the same file.

Timestamps are simulation time (s): the plant owns time, every frame carries the time of the tick it belongs
to, and the virtual bus is told to keep them (``preserve_timestamps``), so the logs are the same at any speed.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import can
import cantools

from generator import cdecl

from .build import DBC, FCU_DIR
from .build import SURFACE_TAGS as _SURF_TAG

# Sensor frames: DBC signal -> key of the sensor sample dict the flight core builds from the plant's sensors.
SENSOR_FRAMES = {
    "IMU_RATES": {"P": "p", "Q": "q", "R": "r"},
    "IMU_ATT": {"PHI": "phi", "THETA": "theta", "PSI": "psi"},
    "IMU_ACC": {"AX": "ax", "AY": "ay", "AZ": "az"},
    "ADS_AIR": {"ALPHA": "alpha", "BETA": "beta", "MACH": "mach"},
}
# IMU_TIME.VALID: the bit of each sensor frame's group (FCU_VALID_* of sil/fcu/fcu.h).
_VALID = cdecl.macros(FCU_DIR / "fcu.h", "FCU_VALID_")
VALID_BITS = {frame: _VALID[f"FCU_VALID_{group}"]
              for frame, group in (("IMU_RATES", "RATES"), ("IMU_ATT", "ATT"), ("IMU_ACC", "ACC"), ("ADS_AIR", "AIR"))}


def _crc_table() -> tuple[int, ...]:
    table = []
    for i in range(256):
        c = i
        for _ in range(8):
            c = ((c << 1) ^ 0x1D) & 0xFF if c & 0x80 else (c << 1) & 0xFF
        table.append(c)
    return tuple(table)


_CRC = _crc_table()


def crc8(frame_id: int, data: bytes | bytearray) -> int:
    """CRC-8/SAE-J1850 over the frame ID (low byte, high byte) and data[0:7]: the DBC's CHECKSUM (byte 7)."""
    c = 0xFF
    for b in (frame_id & 0xFF, (frame_id >> 8) & 0xFF, *data[:7]):
        c = _CRC[c ^ b]
    return c ^ 0xFF


def load_dbc(path: str | Path | None = None) -> cantools.database.can.Database:
    """A bus database: a build's (``Build.dbc``: the design's scales) or the template ``sil/can/ghv.dbc``."""
    db = cantools.database.load_file(str(DBC if path is None else path))
    if not isinstance(db, cantools.database.can.Database):
        raise ValueError(f"{DBC if path is None else path}: not a CAN database")
    return db


def tick_divider(msg: cantools.database.can.Message) -> int:
    attrs = msg.dbc.attributes if msg.dbc is not None else {}
    return int(attrs["TickDivider"].value) if "TickDivider" in attrs else 1


class _Framer:
    """Encode a DBC message with its rolling counter and checksum; check both on a received one."""

    def __init__(self, msg: cantools.database.can.Message):
        self.msg = msg
        self.id = msg.frame_id
        self.counter = 0
        self.last_rx: int | None = None
        # a signal without a declared range is not clipped
        self.limits = {s.name: (-math.inf if s.minimum is None else s.minimum,
                                math.inf if s.maximum is None else s.maximum) for s in msg.signals}

    def encode(self, values: dict[str, float]) -> bytearray:
        v: dict[str, float] = {}
        for k, x in values.items():
            lo, hi = self.limits[k]
            v[k] = lo if x < lo else hi if x > hi else x  # a sensor saturates at its range
        v["COUNTER"] = self.counter
        v["CHECKSUM"] = 0
        self.counter = (self.counter + 1) & 0x0F
        data = bytearray(self.msg.encode(v, scaling=True, padding=False, strict=False))  # clipped above
        data[7] = crc8(self.id, data)
        return data

    def check(self, data: bytes | bytearray) -> str | None:
        """None if the frame is good, else why it is rejected (length, checksum, repeated counter)."""
        if len(data) != 8:
            return "length"
        if crc8(self.id, data) != data[7]:
            return "checksum"
        c = data[6] & 0x0F
        last, self.last_rx = self.last_rx, c
        if last is not None and c == last:
            return "repeated"
        return None


@dataclass
class NodeCounts:
    sent: int = 0
    received: int = 0
    rejected: int = 0


def _bus(channel: str) -> can.BusABC:
    return can.Bus(interface="virtual", channel=channel, preserve_timestamps=True, receive_own_messages=False)


class SensorNode:
    """IMU and air-data computer: publishes one sample set per tick, closed by IMU_TIME."""

    def __init__(self, db, channel: str):
        self.bus = _bus(channel)
        self.frames = [(_Framer(db.get_message_by_name(n)), sig, tick_divider(db.get_message_by_name(n)))
                       for n, sig in SENSOR_FRAMES.items()]
        self.time = _Framer(db.get_message_by_name("IMU_TIME"))
        self.counts = NodeCounts()

    def drain(self) -> None:
        """A transmit-only node: the virtual bus still queues every other node's frames for it; drop them
        (otherwise a long flight accumulates them all in memory)."""
        while self.bus.recv(timeout=0.0) is not None:
            pass

    def publish(self, tick: int, t_s: float, t_us: int, sample: dict[str, float]) -> None:
        self.drain()
        valid = 0
        for fr, sig, div in self.frames:
            if tick % div:
                continue
            self._send(fr, {k: sample[v] for k, v in sig.items()}, t_s)
            valid |= VALID_BITS[fr.msg.name]
        self._send(self.time, {"TIME_US": t_us & 0xFFFFFFFF, "VALID": valid}, t_s)

    def _send(self, fr: _Framer, values: dict, t_s: float) -> None:
        self.bus.send(can.Message(timestamp=t_s, arbitration_id=fr.id, data=fr.encode(values),
                                  is_extended_id=False))
        self.counts.sent += 1


class ServoNode:
    """One surface's servo: takes SRV_CMD_<S> from the FCU, reports SRV_FB_<S> every TickDivider ticks.

    A rejected command frame leaves the last good command in place (the servo holds)."""

    def __init__(self, db, channel: str, surface: str, initial_cmd_deg: float):
        tag = _SURF_TAG[surface]
        self.cmd_msg = db.get_message_by_name(f"SRV_CMD_{tag}")
        self.cmd = _Framer(self.cmd_msg)
        self.fb = _Framer(db.get_message_by_name(f"SRV_FB_{tag}"))
        self.fb_div = tick_divider(self.fb.msg)
        # No can_filters: BusABC.recv(timeout=0) returns None at the first frame a filter drops, which would
        # leave frames queued; the node takes everything and keeps its own ID, as a servo's controller does.
        self.bus = _bus(channel)
        self.command_deg = float(initial_cmd_deg)
        self.counts = NodeCounts()

    def poll(self) -> None:
        while (m := self.bus.recv(timeout=0.0)) is not None:
            if m.arbitration_id != self.cmd.id:
                continue
            if self.cmd.check(m.data) is not None:
                self.counts.rejected += 1
                continue
            self.counts.received += 1
            d = self.cmd_msg.decode(bytes(m.data), scaling=True, decode_choices=False)
            if d["ENABLE"]:
                self.command_deg = float(d["CMD"])

    def feedback(self, tick: int, t_s: float, pos_deg: float, rate_deg_s: float, at_limit: bool) -> None:
        if tick % self.fb_div:
            return
        data = self.fb.encode({"POS": pos_deg, "RATE": rate_deg_s, "AT_LIMIT": int(at_limit)})
        self.bus.send(can.Message(timestamp=t_s, arbitration_id=self.fb.id, data=data, is_extended_id=False))
        self.counts.sent += 1


class FcuNode:
    """The flight computer on the bus: hands every frame to the C FCU, sends what it queued."""

    def __init__(self, fcu, channel: str):
        self.fcu = fcu
        self.bus = _bus(channel)
        self.counts = NodeCounts()

    def poll(self, t_s: float, t_us: int | None = None) -> int:
        """Deliver the frames waiting on the bus; after a step, send its commands; then tick the FCU's watchdog
        with the tick's time (``t_us``, or ``t_s`` rounded to microseconds): the node is the FCU's scheduler,
        and the watchdog is what notices a tick with no sample at all. Returns steps taken."""
        stepped = 0
        while (m := self.bus.recv(timeout=0.0)) is not None:
            self.counts.received += 1
            if self.fcu.can_rx(m.arbitration_id, m.data) == self.fcu.STEPPED:
                stepped += 1
                for fid, data in self.fcu.can_tx():
                    self.bus.send(can.Message(timestamp=t_s, arbitration_id=fid, data=data,
                                              is_extended_id=False))
                    self.counts.sent += 1
        self.fcu.tick(int(round(t_s * 1e6)) if t_us is None else int(t_us))
        return stepped


class BusMonitor:
    """A passive node that sees every frame on the wire and writes it to the CAN log (can.Logger)."""

    def __init__(self, channel: str, path: str):
        self.bus = _bus(channel)
        self.logger = can.Logger(path)
        self.frames = 0

    def poll(self) -> None:
        while (m := self.bus.recv(timeout=0.0)) is not None:
            m.channel = 0
            self.logger.on_message_received(m)
            self.frames += 1

    def close(self) -> None:
        self.poll()
        self.logger.stop()
        self.bus.shutdown()
