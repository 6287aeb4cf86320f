"""The ground link: MAVLink v2 over UDP on 127.0.0.1, with pymavlink and the project dialect.

:class:`GroundStation` is the SIL's own ground station (ground link 0 of the FCU): it sends the scenario's
set-points (CRM_SETPOINT, answered by CRM_SETPOINT_ACK) and receives the telemetry (HEARTBEAT, SYS_STATUS,
ATTITUDE, CRM_SURFACES, CRM_ADAPT, CRM_STATUS). It writes every message of its link, both directions, to a
.tlog: its own packets carry system 255, component 190; the FCU's system 1, component 1.

An outside ground station (MAVProxy, QGroundControl) is ground link 1, linked as ArduPilot's and PX4's SITL
do it: the FCU sends its telemetry to the station's port (``--gcs 127.0.0.1:PORT``) and takes what comes back
to its own port. The FCU answers it on that link only and keeps its counters apart, so link 0, and with it
ground.tlog, is the same with or without it, but for what its own commands change in the flight.

:class:`FcuGroundPort` is the in-process FCU's end of one link: a UDP socket whose datagrams it hands to the
C FCU's MAVLink parser, and which sends what the C FCU queued. (In separate-process mode the FCU executable
owns those sockets itself.)

With a signing key (``key``: 32 bytes, sil/signing.py) the station signs every packet it sends, link id 0, and
takes only packets signed with the key (pymavlink's check: signature, and time stamp newer than the stream's
last); the signature's time stamp is the tick's simulation time in the signing unit of 10 us, at least one more
than the last one sent, so that a run's bytes do not depend on the wall clock (the FCU stamps its own packets
from its time the same way: sil/fcu/fcu.h, fcu_gcs_link_set_key).

Time stamps in the .tlog are simulation time: a set-point is stamped with the tick it was sent at; a received
message with its own ``time_boot_ms`` (or, for a message without one, the stamp of the one before it on the
same stream). The log is therefore the same however fast the run went and however the datagrams were drained.
"""

from __future__ import annotations

import importlib.util
import select
import socket
import struct
import sys
import time
from pathlib import Path

from generator.errors import CrmgenError

DIALECT_MODULE = "pymavlink.dialects.v20.crmgen"
# mavutil imports pymavlink.dialects.v10.<name> unless MAVLINK20 is set; both names get the v2 module.
DIALECT_ALIASES = ("pymavlink.dialects.v10.crmgen",)
GCS_SYSID, GCS_COMPID = 255, 190
FCU_SYSID = 1
WAIT_S = 5.0  # longest wait for an answer on loopback before the link is declared broken


class LinkError(CrmgenError, RuntimeError):
    """A lockstep answer did not arrive (message lost, FCU not running)."""


def load_dialect(pymav_dir: Path):
    """The pymavlink module mavgen generated for sil/mavlink/crmgen.xml, registered as
    ``pymavlink.dialects.v20.crmgen`` so that ``mavutil.mavlink_connection(path, dialect="crmgen")`` reads
    our .tlog files."""
    if DIALECT_MODULE in sys.modules:
        return sys.modules[DIALECT_MODULE]
    path = Path(pymav_dir) / "crmgen.py"
    spec = importlib.util.spec_from_file_location(DIALECT_MODULE, path)
    if spec is None or spec.loader is None:
        raise LinkError(f"{path}: cannot load the generated MAVLink dialect")
    mod = importlib.util.module_from_spec(spec)
    sys.modules[DIALECT_MODULE] = mod
    spec.loader.exec_module(mod)
    for name in (DIALECT_MODULE, *DIALECT_ALIASES):
        sys.modules[name] = mod
        package, _, leaf = name.rpartition(".")
        setattr(importlib.import_module(package), leaf, mod)   # mavutil walks the attributes
    return mod


def loopback_address(text: str, what: str) -> tuple[str, int]:
    """``127.0.0.1:PORT`` (or ``udp:127.0.0.1:PORT``, ``udpout:...`` as MAVProxy writes it); loopback only."""
    t = text.split(":", 1)[1] if text.split(":", 1)[0] in ("udp", "udpout", "udpin") else text
    host, _, port = t.rpartition(":")
    if host not in ("127.0.0.1", "localhost") or not port.isdigit() or not 0 < int(port) < 65536:
        raise LinkError(f"{what}: expected 127.0.0.1:PORT (loopback only), got {text!r}")
    return "127.0.0.1", int(port)


def pack(mav, msg) -> bytes:
    """``msg`` packed by ``mav`` with the link's next sequence number, as ``mav.send`` would (``msg.pack``
    alone leaves the sequence where it is: every packet would carry the same one)."""
    buf = msg.pack(mav)
    mav.seq = (mav.seq + 1) % 256
    mav.total_packets_sent += 1
    mav.total_bytes_sent += len(buf)
    return buf


# Linux's socket option for the count of datagrams the kernel dropped (not in every Python's socket module)
SO_RXQ_OVFL = getattr(socket, "SO_RXQ_OVFL", 40)


def udp_socket() -> socket.socket:
    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    s.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 1 << 20)
    s.bind(("127.0.0.1", 0))
    s.setblocking(False)
    return s


def parse_datagram(d, mav, data: bytes) -> list:
    """The messages of one UDP datagram, as ``mav.parse_buffer`` gives them (``d``: the dialect module).

    A datagram that is exactly one unsigned MAVLink 2 packet, with nothing left in the parser, goes straight
    to ``mav.decode``, which is what parse_buffer would call on it (its byte-by-byte framing costs more than
    the decode; only pymavlink's receive counters are not advanced). Anything else, or a packet decode
    refuses, goes through parse_buffer."""
    n = len(data)
    if n > 2 and data[0] == d.PROTOCOL_MARKER_V2 and data[2] == 0 and n == data[1] + d.HEADER_LEN_V2 + 2 \
            and mav.buf_len() == 0:
        try:
            return [mav.decode(bytearray(data))]
        except d.MAVError:
            pass
    return mav.parse_buffer(data) or []


def _drain(sock: socket.socket, source: tuple[str, int] | None = None) -> list[bytes]:
    """Every datagram waiting on ``sock`` (non-blocking), those from ``source`` only when it is given."""
    out: list[bytes] = []
    while True:
        try:
            data, addr = sock.recvfrom(65535)
        except BlockingIOError:
            return out
        if source is None or addr == source:
            out.append(data)


class GroundStation:
    """Set-points out, telemetry in, everything to a .tlog."""

    def __init__(self, dialect, fcu_addr: tuple[str, int] | None, tlog_path: Path, key: bytes | None = None):
        self.d = dialect
        self.sock = udp_socket()
        self.addr = self.sock.getsockname()
        self.fcu_addr = fcu_addr
        self.mav = dialect.MAVLink(None, srcSystem=GCS_SYSID, srcComponent=GCS_COMPID)
        self.mav.robust_parsing = True
        self.key = key
        self._sign_last = -1                    # signing time stamp of the last packet sent (10 us units)
        if key is not None:
            sg = self.mav.signing
            sg.secret_key, sg.sign_outgoing, sg.link_id, sg.timestamp = bytes(key), True, 0, 0
        self.tlog_path = Path(tlog_path)
        self._records: list[tuple[int, int, int, bytes]] = []   # (stamp_us, direction, index, bytes)
        self._rx_stamp = 0
        self.sent = 0
        self.received = 0
        self.bad = 0
        self.seq = 0
        self.acks: dict[int, int] = {}          # set-point seq -> result
        self._sent_at: dict[int, int] = {}      # set-point seq -> stamp it was sent at (us)
        self.last: dict[str, object] = {}       # last message of each type
        self.adapt: list[tuple[int, float, float]] = []  # each CRM_ADAPT: (stamp_us, theta_norm_lon, _lat)
        # each CRM_COMMAND (a command the FCU took, from either link): (step ms, phi_cmd, q_cmd, adapt, link, kind)
        self.commands: list[tuple[int, float, float, int, int, int]] = []

    def send_setpoint(self, t_us: int, phi_rad: float, q_rad_s: float, adapt: bool) -> int:
        self.seq = (self.seq + 1) & 0xFFFF
        msg = self.mav.crm_setpoint_encode(FCU_SYSID, 0, self.seq, phi_rad, q_rad_s, 1 if adapt else 0)
        self._sent_at[self.seq] = t_us
        self._send(t_us, self.pack(t_us, msg))
        return self.seq

    def pack(self, t_us: int, msg) -> bytes:
        """``msg`` packed as sent at simulation time ``t_us``: with the link's next sequence number and, with a
        key, signed with the time stamp of that time (10 us units; one more than the last, if that is not
        newer): pymavlink's own would follow the wall clock and what was last received."""
        if self.key is not None:
            self._sign_last = max(self._sign_last + 1, int(t_us) // 10)
            self.mav.signing.timestamp = self._sign_last
        return pack(self.mav, msg)

    def send_raw(self, t_us: int, buf: bytes) -> None:
        """Bytes sent to the FCU as they are (a fault scenario's garbage or malformed packets), logged."""
        self._send(t_us, buf)

    def _send(self, t_us: int, buf: bytes) -> None:
        if self.fcu_addr is None:
            raise LinkError("ground link: FCU address unknown")
        self.sock.sendto(buf, self.fcu_addr)
        self._records.append((t_us, 0, len(self._records), buf))
        self.sent += 1

    def poll(self) -> int:
        """Receive what is waiting; returns messages received."""
        n = 0
        for data in _drain(self.sock, self.fcu_addr):   # the FCU's only: nobody else writes to this log
            for m in parse_datagram(self.d, self.mav, data):
                if m.get_type() == "BAD_DATA":
                    self.bad += 1
                    continue
                self._on_message(m)
                n += 1
        return n

    def _on_message(self, m) -> None:
        self.received += 1
        ms = getattr(m, "time_boot_ms", None)
        if ms is not None:
            self._rx_stamp = max(self._rx_stamp, int(ms) * 1000)
        t = m.get_type()
        if t == "CRM_SETPOINT_ACK" and m.seq in self._sent_at:
            # received no earlier than the set-point it answers was sent (its time_boot_ms, the step that
            # takes the set-point, is in whole ms, so it can fall before a tick that is not)
            self._rx_stamp = max(self._rx_stamp, self._sent_at[m.seq])
        self._records.append((self._rx_stamp, 1, len(self._records), m.get_msgbuf()))
        self.last[t] = m
        if t == "CRM_SETPOINT_ACK":
            self.acks[m.seq] = m.result
        elif t == "CRM_ADAPT":
            self.adapt.append((self._rx_stamp, m.theta_norm_lon, m.theta_norm_lat))
        elif t == "CRM_COMMAND":
            self.commands.append((m.time_boot_ms, m.phi_cmd, m.q_cmd, m.adapt, m.link, m.kind))

    def wait(self, done, pump=None, what: str = "answer") -> None:
        """Poll (and run ``pump``, the FCU side in-process) until ``done()``; LinkError after WAIT_S."""
        deadline = time.monotonic() + WAIT_S
        while not done():
            if pump is not None:
                pump(0.001)
            if not done():
                select.select([self.sock], [], [], 0.001 if pump is not None else 0.05)
                self.poll()
            if time.monotonic() > deadline:
                raise LinkError(f"ground link: no {what} within {WAIT_S:g} s (message lost or FCU stopped)")

    def write_tlog(self) -> None:
        """The link as a .tlog: 8-byte big-endian microsecond stamp, then the MAVLink packet."""
        recs = sorted(self._records)
        with open(self.tlog_path, "wb") as fh:
            for stamp, _, _, buf in recs:
                fh.write(struct.pack(">Q", stamp))
                fh.write(buf)

    def close(self) -> None:
        self.sock.close()


class FcuGroundPort:
    """The in-process FCU's UDP end of ground link ``link`` (0: the SIL's ground station, 1: an outside one,
    whose address ``peer`` is known from the start)."""

    def __init__(self, fcu, link: int = 0, peer: tuple[str, int] | None = None):
        self.fcu = fcu
        self.link = link
        self.sock = udp_socket()
        # the kernel's count of datagrams it dropped on this socket, carried with each datagram received
        self.sock.setsockopt(socket.SOL_SOCKET, SO_RXQ_OVFL, 1)
        self.addr = self.sock.getsockname()
        self.peer = peer
        self.fixed_peer = peer is not None
        self.rx = 0
        self.tx = 0

    def pump(self, timeout_s: float = 0.0) -> None:
        """Hand received datagrams to the FCU; send what it queued."""
        if timeout_s > 0.0:
            select.select([self.sock], [], [], timeout_s)
        while True:
            try:
                data, anc, _, peer = self.sock.recvmsg(65535, socket.CMSG_SPACE(4))
            except (BlockingIOError, ConnectionRefusedError):   # refused: an ICMP error of an earlier send
                break
            if not self.fixed_peer:
                self.peer = peer
            for level, kind, value in anc:
                if level == socket.SOL_SOCKET and kind == SO_RXQ_OVFL and len(value) >= 4:
                    self.fcu.lib.fcu_gcs_link_kernel_dropped(self.link, struct.unpack("=I", value[:4])[0])
            self.rx += self.fcu.gcs_rx(data, self.link)
        self.flush()

    def flush(self) -> None:
        for buf in self.fcu.gcs_tx(self.link):
            if self.peer is not None:
                self.sock.sendto(buf, self.peer)
                self.tx += 1

    def close(self) -> None:
        self.sock.close()
