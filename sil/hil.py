"""Separate-process mode: the FCU executable over MAVLink HIL on UDP 127.0.0.1, as PX4 SITL does.

Per tick the simulator sends HIL_STATE_QUATERNION (attitude) and HIL_SENSOR (gyros, accelerometers), both
stamped with simulation time; the FCU steps once on HIL_SENSOR and answers HIL_ACTUATOR_CONTROLS with the
same time_usec (controls[0..2]: elevator, aileron, rudder over their position limits). The simulator waits
for that answer before it integrates: lockstep. Every HIL message, both ways, goes to ``hil.tlog``.

Encoding against the in-process mode: here the FCU receives float32 rates and a float32 quaternion (phi from
atan2f in the FCU, about 1e-7 rad), and the plant receives float32 normalised commands; on CAN the rates and
angles are 1e-4 rad(/s) integers (rounding error up to 5e-5) and the commands 0.001 deg integers (up to
5e-4 deg). The two modes therefore differ by that quantisation, fed through the closed loop
(tests/test_sil_run.py states and checks the bound). ``quantise_like_can`` rounds the HIL values to the
DBC's resolutions on the simulator side (rates and angles before sending, commands after receiving): the
difference between the modes then shrinks 5x to 200x (tests/test_sil_run.py), the rest being half-LSB ties
that float32 and float64 rounding resolve differently and float32 rounding of the quaternion path.
"""

from __future__ import annotations

import math
import os
import select
import socket
import struct
import subprocess
from pathlib import Path

from .build import Build
from .fcu_lib import fcu_counts
from .ground import WAIT_S, LinkError, parse_datagram, udp_socket

SIM_COMPID = 200   # the simulator's component ID on the HIL link
FT = 0.3048
G0 = 9.80665
_stamp = struct.Struct(">Q").pack   # .tlog record stamp: microseconds, big-endian


def _quat(phi: float, theta: float, psi: float) -> list[float]:
    cr, sr = math.cos(phi / 2), math.sin(phi / 2)
    cp, sp = math.cos(theta / 2), math.sin(theta / 2)
    cy, sy = math.cos(psi / 2), math.sin(psi / 2)
    return [cr * cp * cy + sr * sp * sy, sr * cp * cy - cr * sp * sy,
            cr * sp * cy + sr * cp * sy, cr * cp * sy - sr * sp * cy]


def _i16(v: float) -> int:
    """v rounded and saturated to int16 (comparisons: cheaper than min/max calls at six a tick)."""
    r = round(v)
    return r if -32768 <= r <= 32767 else (32767 if r > 0 else -32768)


def _can_lsb(dbc) -> dict:
    """Resolutions of the signals the controllers use, from the build's bus database (the CAN path's
    quantisation): per sensor signal, and per surface command (``cmd``, in the FCU's surface order)."""
    from .build import SURFACE_TAGS, SURFACES
    from .bus import load_dbc

    db = load_dbc(dbc)
    lsb: dict = {k.lower(): db.get_message_by_name("IMU_RATES").get_signal_by_name(k).scale for k in ("P", "Q", "R")}
    lsb |= {k.lower(): db.get_message_by_name("IMU_ATT").get_signal_by_name(k).scale for k in ("PHI", "THETA", "PSI")}
    lsb["cmd"] = [db.get_message_by_name(f"SRV_CMD_{SURFACE_TAGS[s]}").get_signal_by_name("CMD").scale
                  for s in SURFACES]
    return lsb


class SeparateProcess:
    def __init__(self, build: Build, hil_tlog: Path, dialect, quantise_like_can: bool = False,
                 outside_gcs: tuple[str, int] | None = None, key: bytes | None = None):
        self.outside_gcs = outside_gcs   # ground link 1 of the FCU executable (--gcs-out)
        self.key = key                   # both ground links sign with it (--key-file)
        self.build = build
        self.lsb = _can_lsb(build.dbc) if quantise_like_can else None
        self.d = dialect
        self.tlog_path = Path(hil_tlog)
        self.sock = udp_socket()
        # Blocking, with the kernel's receive timeout: send and recv are one syscall each (settimeout would
        # poll before each); recv raises BlockingIOError after WAIT_S without a datagram.
        self.sock.setblocking(True)
        self.sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVTIMEO, struct.pack("ll", int(WAIT_S), 0))
        self.mav = dialect.MAVLink(None, srcSystem=1, srcComponent=SIM_COMPID)
        self.mav.robust_parsing = True
        # The two HIL messages of a tick, created once: exchange updates their fields and packs them again
        # (cheaper than encoding new ones). lat, lon and the sensors not simulated stay 0.
        self._state = self.mav.hil_state_quaternion_encode(0, [1.0, 0.0, 0.0, 0.0], 0.0, 0.0, 0.0, 0, 0, 0, 0, 0, 0,
                                                           0, 0, 0, 0, 0)
        self._sensor = self.mav.hil_sensor_encode(0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0,
                                                  0x3F, 0)   # fields_updated: accelerometer and gyro axes
        self.proc: subprocess.Popen | None = None
        self.fcu_addr: tuple[str, int] | None = None
        self.gcs_addr: tuple[str, int] | None = None
        self.limits = [30.0, 30.0, 30.0]
        self.sent = 0
        self.received = 0
        self._tlog = open(self.tlog_path, "wb")
        self._t_last = 0

    def start(self, u_trim_deg, y_trim, limits_deg, phi_cmd_rad, q_cmd_rad_s, adapt,
              surface_limits_deg=None) -> None:
        """``limits_deg``: the scale of HIL's normalised controls (each surface's larger side, as the FCU divides
        by it); the travel per side is the plant's to enforce, HIL carries no stop flag."""
        from .build import SIGNALS

        self.limits = [float(v) for v in limits_deg]
        lst = lambda vs: ",".join(repr(float(v)) for v in vs)
        cmd = [str(self.build.exe), "--hil", "0", "--gcs", "0", "--u-trim", lst(u_trim_deg),
               "--y-trim", lst(float(y_trim.get(s, 0.0)) for s in SIGNALS), "--limit", lst(self.limits),
               "--phi-cmd", repr(float(phi_cmd_rad)), "--q-cmd", repr(float(q_cmd_rad_s)),
               "--adapt", "1" if adapt else "0"]
        if self.outside_gcs is not None:
            cmd += ["--gcs-out", str(int(self.outside_gcs[1]))]
        fds: tuple[int, ...] = ()
        if self.key is not None:
            # the key through a pipe the FCU reads as its key file: never on a command line, never on disk
            r, w = os.pipe()
            os.write(w, self.key.hex().encode() + b"\n")
            os.close(w)
            fds = (r,)
            cmd += ["--key-file", f"/dev/fd/{r}"]
        try:
            proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, pass_fds=fds)
        finally:
            for fd in fds:
                os.close(fd)
        self.proc = proc
        assert proc.stdout is not None and proc.stderr is not None     # both are pipes
        ready, _, _ = select.select([proc.stdout], [], [], WAIT_S)
        line = proc.stdout.readline().split() if ready else []
        if len(line) != 4 or line[:2] != ["fcu_sil", "ready"]:
            err = proc.stderr.read() if proc.poll() is not None else ""
            raise LinkError(f"{self.build.exe}: did not start ({err.strip() or 'no ready line'})")
        self.fcu_addr = ("127.0.0.1", int(line[2]))
        self.sock.connect(self.fcu_addr)   # send without an address; receive from the FCU only
        self.gcs_addr = ("127.0.0.1", int(line[3]))

    def set_ground(self, addr) -> None:
        """The FCU executable answers the ground station at the address it hears from (as PX4 does)."""

    def pump_ground(self, timeout_s: float = 0.0) -> None:
        """Nothing to pump: the FCU process serves its ground socket itself."""

    def _send(self, t_us: int, *msgs) -> None:
        """Send messages in one datagram (MAVLink over UDP allows several), each logged on its own."""
        mav = self.mav
        bufs = []
        for m in msgs:   # ground.pack's sequence step, inline: this runs twice a tick
            bufs.append(m.pack(mav))
            mav.seq = (mav.seq + 1) & 0xFF
        self.sock.send(b"".join(bufs))
        stamp = _stamp(t_us)
        self._tlog.write(stamp + stamp.join(bufs))   # each message after its stamp
        self.sent += len(bufs)

    def _recv_until(self, want: str, t_us: int, check=None):
        while True:
            try:
                data = self.sock.recv(65535)
            except (BlockingIOError, ConnectionRefusedError):   # nothing for WAIT_S; nobody at the FCU's port
                if self.proc is not None and self.proc.poll() is not None:
                    err = self.proc.stderr.read().strip() if self.proc.stderr is not None else ""
                    raise LinkError(f"{self.build.exe}: exited with {self.proc.returncode} ({err})") from None
                raise LinkError(f"HIL link: no {want} within {WAIT_S:g} s at t = {t_us * 1e-6:.4f} s") from None
            for m in parse_datagram(self.d, self.mav, data):
                kind = m.get_type()
                if kind == "BAD_DATA":
                    continue
                self.received += 1
                self._tlog.write(_stamp(t_us) + m.get_msgbuf())
                if kind == want and (check is None or check(m)):
                    return m

    def exchange(self, k: int, t_s: float, t_us: int, s: dict, truth) -> list[float]:
        self._t_last = t_us
        if self.lsb is not None:
            s = dict(s)
            for name in ("p", "q", "r", "phi", "theta", "psi"):
                s[name] = round(s[name] / self.lsb[name]) * self.lsb[name]
        p, q, r, ax, ay, az = s["p"], s["q"], s["r"], s["ax"], s["ay"], s["az"]
        tas = min(65535, round(s["airspeed"] * FT * 100.0))
        st, se = self._state, self._sensor
        st.time_usec, st.attitude_quaternion = t_us, _quat(s["phi"], s["theta"], s["psi"])
        st.rollspeed, st.pitchspeed, st.yawspeed = p, q, r
        st.alt = round(s["altitude"] * FT * 1000.0)
        vu, vv, vw = truth.velocity_body_ft_s
        st.vx, st.vy, st.vz = _i16(vu * FT * 100.0), _i16(vv * FT * 100.0), _i16(vw * FT * 100.0)  # cm/s
        st.ind_airspeed = st.true_airspeed = tas
        st.xacc, st.yacc, st.zacc = (_i16(ax * FT / G0 * 1000.0), _i16(ay * FT / G0 * 1000.0),  # milli-g
                                     _i16(az * FT / G0 * 1000.0))
        se.time_usec, se.xgyro, se.ygyro, se.zgyro = t_us, p, q, r
        se.xacc, se.yacc, se.zacc = ax * FT, ay * FT, az * FT   # m/s^2
        self._send(t_us, st, se)   # the state first: the FCU steps on HIL_SENSOR
        m = self._recv_until("HIL_ACTUATOR_CONTROLS", t_us, lambda m: m.time_usec == t_us)
        c, lim = m.controls, self.limits
        u = [c[0] * lim[0], c[1] * lim[1], c[2] * lim[2]]
        if self.lsb is not None:
            u = [round(v / q) * q for v, q in zip(u, self.lsb["cmd"])]
        return u

    def finish(self, ground) -> dict[str, int]:
        t_us = self._t_last
        self._send(t_us, self.mav.command_long_encode(1, 1, self.d.MAV_CMD_REQUEST_MESSAGE, 0,
                                                      float(self.d.MAVLINK_MSG_ID_CRM_STATUS), 0, 0, 0, 0, 0, 0))
        st = self._recv_until("CRM_STATUS", t_us, lambda m: m.link == 0)
        # ground link 1's counters follow in a CRM_STATUS of their own when it is served
        st1 = None if self.outside_gcs is None else self._recv_until("CRM_STATUS", t_us, lambda m: m.link == 1)
        ground.wait(lambda: ground.received >= st.gcs_tx, what="final telemetry")
        return {
            "can_frames_sent": 0, "can_frames_rejected": 0,
            "hil_sent": self.sent, "hil_received": self.received,
            **fcu_counts(st, st1),
        }

    def files(self) -> dict[str, str]:
        return {"hil_tlog": str(self.tlog_path)}

    def close(self) -> None:
        if self.proc is not None and self.proc.poll() is None:
            self.proc.terminate()
            try:
                self.proc.wait(timeout=5)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait()
        if self.proc is not None:
            for f in (self.proc.stdout, self.proc.stderr):
                if f is not None:
                    f.close()
        self._tlog.close()
        self.sock.close()
