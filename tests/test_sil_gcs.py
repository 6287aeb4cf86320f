"""The FCU's ground links: the SIL's own ground station (link 0) and an outside one (link 1, MAVProxy).

The FCU library is driven directly through cffi for exact answers (commands, parameters, refusals, what each
link gets); short SIL runs check the set-point answers and that a healthy run reports no fault; MAVProxy from
PyPI, headless, commands a paced run."""

import contextlib
import math
import os
import socket
import struct
import subprocess
import sys
from pathlib import Path
from xml.etree import ElementTree

import can
import numpy as np
import pytest

from sil import runner, scenario
from sil.build import DIALECT
from sil.fcu_lib import Fcu, _ffi
from sil.ground import load_dialect
from sil_support import b, d, MAVPROXY_LAUNCH, ROOT, SCENARIOS, built, free_udp_port, fly_with_station

PERIOD_US = 2500
LIMIT_DEG = 30.0
TRIM_DEG = [7.8, 0.0, 0.0]
# the dialect's CRM_MODE, as a ground station reads it (sil/mavlink/crmgen.xml)
_MODES = {e.get("name"): int(e.get("value")) for en in ElementTree.parse(DIALECT).iter("enum")
          if en.get("name") == "CRM_MODE" for e in en.iter("entry")}
MODE_BASELINE, MODE_ADAPTIVE, MODE_ADAPT_FROZEN, MODE_HOLD = (
    _MODES[f"CRM_MODE_{n}"] for n in ("BASELINE", "ADAPTIVE", "ADAPT_FROZEN", "HOLD"))
# common.xml
MAV_CMD_DO_SET_MODE, MAV_CMD_COMPONENT_ARM_DISARM, MAV_CMD_REQUEST_MESSAGE = 176, 400, 512
MAV_RESULT_ACCEPTED, MAV_RESULT_DENIED, MAV_RESULT_UNSUPPORTED = 0, 2, 3
MAV_MODE_FLAG_CUSTOM_MODE_ENABLED = 1
# every counter that means a fault: none may be non-zero on a healthy run
FAULT_COUNTERS = ("can_rejected", "can_bad_id", "can_bad_len", "can_bad_crc", "can_repeated", "can_skipped",
                  "can_tx_dropped", "gcs_dropped", "gcs_bad_setpoint", "gcs_parse_errors", "gcs_bad_command",
                  "stale", "faults_lon", "faults_lat", "time_stale", "time_gap", "sample_missed", "sample_late",
                  "sensor_lost", "surf_fault_elev", "surf_fault_ail", "surf_fault_rud", "trim_refused")


class Station:
    """One ground station's end of an FCU link, in memory: packs with its own sequence, parses what it gets."""

    def __init__(self, d, fcu, link, sysid=255, compid=230):
        self.fcu, self.link = fcu, link
        self.mav = d.MAVLink(None, srcSystem=sysid, srcComponent=compid)
        self.mav.robust_parsing = True

    def send(self, msg):
        buf = msg.pack(self.mav)
        self.mav.seq = (self.mav.seq + 1) % 256
        return self.fcu.gcs_rx(buf, self.link)

    def receive(self):
        """(raw datagrams, decoded messages) queued for this station."""
        raw = list(self.fcu.gcs_tx(self.link))
        msgs = [m for buf in raw for m in (self.mav.parse_buffer(buf) or []) if m.get_type() != "BAD_DATA"]
        return raw, msgs


def _fcu(b, outside: bool):
    fcu = Fcu(b.lib)
    fcu.init(TRIM_DEG, {}, [LIMIT_DEG] * 3, 0.0, 0.0, True)
    if outside:
        fcu.gcs_link_enable(1)
    return fcu


def _step(fcu, k):
    sig = _ffi.new("float[12]", [0.0] * 12)
    assert fcu.lib.fcu_step_sample(k * PERIOD_US, sig) == 1
    fcu.tick(k * PERIOD_US)


def _of(msgs, kind):
    return [m for m in msgs if m.get_type() == kind]


def test_an_outside_station_leaves_the_sils_own_link_byte_for_byte_the_same(b, d):
    """Link 1's heartbeats, parameter fetch, refused commands and requests change nothing link 0 carries."""
    def fly(outside):
        fcu = _fcu(b, outside)
        own, gcs = Station(d, fcu, 0, compid=190), Station(d, fcu, 1)
        raw0 = []
        for k in range(120):
            if k == 3:
                own.send(own.mav.crm_setpoint_encode(1, 0, 1, 0.2, 0.0, 1))
            if outside and k % 10 == 0:
                gcs.send(gcs.mav.heartbeat_encode(6, 8, 0, 0, 0, 3))
                gcs.send(gcs.mav.param_request_list_encode(1, 1))
                gcs.send(gcs.mav.command_long_encode(1, 1, MAV_CMD_REQUEST_MESSAGE, 0, 54004, 0, 0, 0, 0, 0, 0))
                gcs.send(gcs.mav.command_long_encode(1, 1, MAV_CMD_DO_SET_MODE, 0, 1, MODE_HOLD, 0, 0, 0, 0, 0))
                gcs.send(gcs.mav.param_set_encode(1, 1, b"FCU_RATE_HZ", 50.0, 9))
            _step(fcu, k)
            raw0 += own.receive()[0]
            if outside:
                gcs.receive()
        return raw0, fcu.counters()

    alone, c_alone = fly(False)
    watched, c_watched = fly(True)
    assert alone == watched
    assert c_watched["gcs_out_rx"] == 5 * 12 and c_watched["gcs_out_tx"] > 0 and c_alone["gcs_out_tx"] == 0
    assert c_watched["gcs_out_bad_command"] == 2 * 12       # the mode it may not set, the parameter write
    assert c_watched["gcs_bad_command"] == 0


def test_commands_are_answered_on_the_link_they_came_on_and_refusals_are_counted(b, d):
    fcu = _fcu(b, True)
    own, gcs = Station(d, fcu, 0, compid=190), Station(d, fcu, 1)
    _step(fcu, 0)
    own.receive(), gcs.receive()

    def ask(cmd, *params):
        gcs.send(gcs.mav.command_long_encode(1, 1, cmd, 0, *params, *[0.0] * (7 - len(params))))
        acks = _of(gcs.receive()[1], "COMMAND_ACK")
        assert len(acks) == 1 and acks[0].command == cmd and acks[0].target_system == 255
        return acks[0].result

    assert ask(MAV_CMD_DO_SET_MODE, MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, MODE_BASELINE) == MAV_RESULT_ACCEPTED
    assert fcu.status().adapt == 0
    hb = _of(own.receive()[1], "HEARTBEAT")                   # the change is announced on every link
    assert [h.custom_mode for h in hb] == [MODE_BASELINE] and not _of(own.receive()[1], "COMMAND_ACK")
    assert ask(MAV_CMD_DO_SET_MODE, MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, MODE_ADAPT_FROZEN) == MAV_RESULT_DENIED
    assert ask(MAV_CMD_DO_SET_MODE, 0, MODE_ADAPTIVE) == MAV_RESULT_DENIED        # base mode without custom
    assert ask(MAV_CMD_COMPONENT_ARM_DISARM, 1) == MAV_RESULT_ACCEPTED            # it flies armed
    assert ask(MAV_CMD_COMPONENT_ARM_DISARM, 0) == MAV_RESULT_DENIED              # and may not disarm
    assert ask(31000) == MAV_RESULT_UNSUPPORTED                                   # not a refusal: not counted
    assert ask(MAV_CMD_DO_SET_MODE, MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, MODE_ADAPTIVE) == MAV_RESULT_ACCEPTED
    gcs.receive()
    gcs.send(gcs.mav.set_mode_encode(1, MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, MODE_BASELINE))   # legacy SET_MODE
    assert [a.result for a in _of(gcs.receive()[1], "COMMAND_ACK")] == [MAV_RESULT_ACCEPTED]
    assert fcu.status().adapt == 0
    gcs.send(gcs.mav.crm_setpoint_encode(1, 0, 5, 3.0, 0.0, 1))               # 172 deg: outside the envelope
    gcs.send(gcs.mav.crm_setpoint_encode(1, 0, 6, 0.3, 0.0, 1))
    acks = _of(gcs.receive()[1], "CRM_SETPOINT_ACK")
    assert [(a.seq, a.result) for a in acks] == [(5, 1), (6, 0)]
    assert fcu.status().phi_cmd_rad == pytest.approx(0.3) and fcu.status().adapt == 1
    assert not _of(own.receive()[1], "CRM_SETPOINT_ACK")
    c = fcu.counters()
    assert c["gcs_out_bad_command"] == 3 and c["gcs_out_bad_setpoint"] == 1
    assert c["gcs_bad_command"] == 0 and c["gcs_bad_setpoint"] == 0
    gcs.send(gcs.mav.command_long_encode(1, 1, MAV_CMD_REQUEST_MESSAGE, 0, 54004, 0, 0, 0, 0, 0, 0))
    st = _of(gcs.receive()[1], "CRM_STATUS")[0]                    # link 1's own counters under gcs_*
    c = fcu.counters()
    assert (st.gcs_rx, st.gcs_bad_command, st.gcs_bad_setpoint) == (c["gcs_out_rx"], 3, 1)
    assert st.gcs_tx == c["gcs_out_tx"] and c["gcs_rx"] == 0   # itself and the SYS_STATUS after it counted


def test_the_parameters_give_the_design_hash_rate_back_end_limits_and_ranges(b, d):
    fcu = _fcu(b, True)
    gcs = Station(d, fcu, 1)
    _step(fcu, 0)
    gcs.receive()
    gcs.send(gcs.mav.param_request_list_encode(1, 1))
    params = {m.param_id: m for m in _of(gcs.receive()[1], "PARAM_VALUE")}
    assert len(params) == params["FCU_RATE_HZ"].param_count == 29
    assert sorted(m.param_index for m in params.values()) == list(range(29))
    assert fcu.counters()["gcs_out_dropped"] == 0          # streamed as the link drains, never over the queue
    sha = "".join(f"{int(params[f'DSGN_SHA256_{i:02X}'].param_value):04x}" for i in range(16))
    assert sha == b.manifest["design_sha256"]
    assert params["FCU_RATE_HZ"].param_value == b.manifest["rate_hz"]
    assert params["FCU_NUMERIC"].param_value == 0                           # float32 back-end
    for i, s in enumerate(("ELEV", "AIL", "RUD")):
        assert params[f"SURF_LIM_{s}"].param_value == LIMIT_DEG
        assert params[f"TRIM_{s}"].param_value == pytest.approx(TRIM_DEG[i])
    z = {s["name"]: s for ax in b.manifest["axes"] for s in ax["signals"]["z"]}
    for name, key in (("PHI", "phi"), ("Q", "q")):
        assert params[f"CMD_{name}_MIN"].param_value == pytest.approx(z[key]["cmd_min"], rel=1e-7)
        assert params[f"CMD_{name}_MAX"].param_value == pytest.approx(z[key]["cmd_max"], rel=1e-7)
    gcs.send(gcs.mav.param_request_read_encode(1, 1, b"CMD_Q_MAX", -1))
    gcs.send(gcs.mav.param_set_encode(1, 1, b"FCU_RATE_HZ", 50.0, 9))          # read-only: the value stays
    got = _of(gcs.receive()[1], "PARAM_VALUE")
    assert [(m.param_id, m.param_index) for m in got] == [("CMD_Q_MAX", 28), ("FCU_RATE_HZ", 16)]
    assert got[1].param_value == b.manifest["rate_hz"]


def test_each_link_numbers_its_packets_in_sequence(b, d):
    fcu = _fcu(b, True)
    own, gcs = Station(d, fcu, 0, compid=190), Station(d, fcu, 1)
    seqs = {0: [], 1: []}
    for k in range(200):
        _step(fcu, k)
        for link, st in ((0, own), (1, gcs)):
            seqs[link] += [buf[4] for buf in st.receive()[0]]   # MAVLink 2 header: seq is byte 4
        if k == 50:
            gcs.send(gcs.mav.param_request_list_encode(1, 1))  # link 1 only: link 0 numbering goes on
    for link, s in seqs.items():
        assert len(s) > 60 and all((b_ - a_) % 256 == 1 for a_, b_ in zip(s, s[1:])) and s[0] == 0, link


def _tlog(path: Path):
    """(stamp_us, packet bytes) of every record of a .tlog."""
    data, out, i = path.read_bytes(), [], 0
    while i < len(data):
        stamp = struct.unpack(">Q", data[i:i + 8])[0]
        n = data[i + 9] + 12                                    # MAVLink 2, unsigned: header 10, CRC 2
        out.append((stamp, data[i + 8:i + 8 + n]))
        i += 8 + n
    return out


@pytest.fixture(scope="module")
def short_runs(b, tmp_path_factory):
    sc = scenario.load(SCENARIOS / "c_uncertain_adaptive.toml")
    return {mode: runner.run(sc, b, tmp_path_factory.mktemp(mode), mode=mode, duration_s=0.75)
            for mode in ("inproc", "process")}


@pytest.mark.parametrize("mode", ["inproc", "process"])
def test_a_setpoint_is_acknowledged_with_the_time_of_the_step_that_takes_it(short_runs, d, mode):
    r = short_runs[mode]
    mav = d.MAVLink(None)
    recs = [(t, m) for t, buf in _tlog(r.out_dir / "ground.tlog") for m in mav.parse_buffer(buf) or []]
    sent = [(t, m) for t, m in recs if m.get_type() == "CRM_SETPOINT"]
    acks = {m.seq: (t, m) for t, m in recs if m.get_type() == "CRM_SETPOINT_ACK"}
    assert [round(s.t_s * 1e6) for s in r.scenario.setpoints] == [t for t, _ in sent]
    for t, m in sent:
        t_ack, ack = acks[m.seq]
        assert ack.result == 0 and ack.time_boot_ms == t // 1000 and t_ack >= t
    # the SIL's ground station numbers its packets: consecutive sequence numbers
    assert [m.get_seq() for _, m in sent] == list(range(len(sent)))


@pytest.mark.parametrize("mode", ["inproc", "process"])
def test_a_healthy_run_reports_no_fault_in_either_mode(short_runs, d, mode):
    r = short_runs[mode]
    mav = d.MAVLink(None)
    msgs = [m for _, buf in _tlog(r.out_dir / "ground.tlog") for m in mav.parse_buffer(buf) or []]
    st = _of(msgs, "CRM_STATUS")[-1]
    assert {k: getattr(st, k) for k in FAULT_COUNTERS if getattr(st, k)} == {} and st.flags == 0
    assert st.steps == 300
    assert {h.custom_mode for h in _of(msgs, "HEARTBEAT")} == {MODE_ADAPTIVE}
    sys_status = _of(msgs, "SYS_STATUS")
    assert sys_status and all(s.onboard_control_sensors_health == s.onboard_control_sensors_present
                              for s in sys_status)
    if mode == "process":
        assert st.can_tx == 0                         # servos over HIL: no frame queued that nothing drains


def test_the_dialect_cli_gives_mavgen_a_folder_it_can_build_and_pymavlink_a_module(b, tmp_path, short_runs):
    out = tmp_path / "dialect"
    p = subprocess.run([sys.executable, "-m", "generator.cli", "mavlink-dialect", "--out", str(out)],
                       capture_output=True, text=True, cwd=tmp_path)
    assert p.returncode == 0, p.stderr
    c = tmp_path / "c"
    p = subprocess.run([sys.executable, "-m", "pymavlink.tools.mavgen", "--lang=C", "--wire-protocol=2.0", "-o",
                        str(c), str(out / "crmgen.xml")], capture_output=True, text=True, cwd=tmp_path)
    assert p.returncode == 0, p.stderr
    assert (c / "crmgen" / "mavlink_msg_crm_setpoint.h").exists()
    # the module written reads the SIL's ground log (a fresh interpreter: nothing registered before)
    code = ("import importlib.util, sys; s = importlib.util.spec_from_file_location('crmgen', sys.argv[1]); "
            "m = importlib.util.module_from_spec(s); s.loader.exec_module(m); mav = m.MAVLink(None); "
            "mav.robust_parsing = True; d = open(sys.argv[2], 'rb').read(); "
            "print(sum(1 for x in (mav.parse_buffer(d) or []) if x.get_type() == 'CRM_STATUS'))")
    tlog = short_runs["inproc"].out_dir / "ground.tlog"
    p = subprocess.run([sys.executable, "-c", code, str(out / "crmgen.py"), str(tlog)], capture_output=True,
                       text=True)
    mav = load_dialect(b.pymav).MAVLink(None)
    n_status = sum(1 for _, buf in _tlog(tlog) for m in mav.parse_buffer(buf) or [] if m.get_type() == "CRM_STATUS")
    assert p.returncode == 0 and int(p.stdout) == n_status > 5, p.stderr


def test_the_installed_dialect_reads_a_log_with_mavutil_without_mavlink20(b, d, tmp_path, short_runs):
    """`crmgen mavlink-dialect --install` (here into a copy of pymavlink's dialect folders, put first on their
    packages' paths in a fresh interpreter without MAVLINK20): mavutil.mavlink_connection(tlog,
    dialect="crmgen") reads the SIL's ground log (with the v20 module alone mavutil looks for v10.crmgen and
    raises)."""
    from sil.cli import install_dialect

    for v in ("v10", "v20"):
        (tmp_path / v).mkdir()
    install_dialect(tmp_path)
    tlog = short_runs["inproc"].out_dir / "ground.tlog"
    code = ("import sys, pymavlink.dialects.v10 as a, pymavlink.dialects.v20 as b; a.__path__.insert(0, sys.argv[1]); "
            "b.__path__.insert(0, sys.argv[2]); from pymavlink import mavutil; "
            "m = mavutil.mavlink_connection(sys.argv[3], dialect='crmgen'); n = 0\n"
            "while (x := m.recv_match(type='CRM_STATUS')) is not None: n += 1\n"
            "print(n)")
    env = {k: v for k, v in os.environ.items() if k != "MAVLINK20"}
    run = lambda: subprocess.run([sys.executable, "-c", code, str(tmp_path / "v10"), str(tmp_path / "v20"), str(tlog)],
                                 capture_output=True, text=True, env=env, cwd=tmp_path)
    mav = d.MAVLink(None)
    n_status = sum(1 for _, buf in _tlog(tlog) for m in mav.parse_buffer(buf) or [] if m.get_type() == "CRM_STATUS")
    p = run()
    assert p.returncode == 0 and int(p.stdout) == n_status > 5, p.stderr


def test_the_dbc_states_each_frames_cycle_time_as_its_tick_divider_at_the_flight_code_rate(b):
    from sil.bus import load_dbc, tick_divider

    db = load_dbc()
    for m in db.messages:
        assert m.cycle_time == pytest.approx(tick_divider(m) * 1e3 / b.manifest["rate_hz"]), m.name


@pytest.mark.parametrize("args", [["sil", "run", str(SCENARIOS / "a_nominal_baseline.toml")],
                                  ["sil", "build"], ["mavlink-dialect"],
                                  ["campaign", str(ROOT / "campaigns" / "ghv_roll45.toml")]])
def test_out_naming_an_existing_file_is_a_one_line_error(tmp_path, args):
    f = tmp_path / "results"
    f.write_text("not a folder")
    p = subprocess.run([sys.executable, "-m", "generator.cli", *args, "--out", str(f)], capture_output=True,
                       text=True, cwd=ROOT)
    assert p.returncode == 2 and p.stderr.strip().count("\n") == 0 and str(f) in p.stderr, p.stderr
    assert "Traceback" not in p.stderr and f.read_text() == "not a folder"


# ---- MAVProxy ------------------------------------------------------------------------------------------

def test_mavproxy_fetches_parameters_and_sets_the_roll_setpoint_and_the_mode_of_a_live_run(b, d, tmp_path):
    """MAVProxy (PyPI), headless, on the dialect `crmgen mavlink-dialect` writes: it sees the vehicle, fetches
    the parameters, sends a 20 deg roll set-point and then the baseline mode (tests/mavproxy_crm_script.py
    types what a user would, once the answer before has come). The flight takes both; the SIL's own logs are
    those of a flight without MAVProxy up to the first command it took."""
    import MAVProxy  # noqa: F401  (the test extra installs it; missing, this fails rather than skips)
    dialect = tmp_path / "dialect"
    subprocess.run([sys.executable, "-m", "generator.cli", "mavlink-dialect", "--out", str(dialect)], check=True,
                   capture_output=True, cwd=tmp_path)
    sc = scenario.load(SCENARIOS / "c_uncertain_adaptive.toml")
    flight_s = 8.0
    port = free_udp_port()
    state = tmp_path / "mavproxy"
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(ROOT / "tests"), str(ROOT)]),
           "CRM_SCRIPT_PHI_RAD": repr(math.radians(20.0)), "CRM_SCRIPT_MODE": str(MODE_BASELINE)}
    mp = subprocess.Popen([sys.executable, "-c", MAVPROXY_LAUNCH, str(dialect), f"--master=udpin:127.0.0.1:{port}",
                           "--non-interactive", "--dialect=crmgen", "--default-modules=link,param,mode,message",
                           "--load-module=mavproxy_crm_script", f"--state-basedir={state}"],
                          stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, env=env, cwd=tmp_path)
    try:
        r = runner.run(sc, b, tmp_path / "live", duration_s=flight_s, pace=1.0, gcs_mirror=("127.0.0.1", port))
    finally:
        mp.terminate()
        out = mp.communicate(timeout=20)[0]
    script = [ln.split("crm-script: ", 1)[1] for ln in out.splitlines() if "crm-script: " in ln]  # after a prompt
    assert len(script) == 5 and script[0] == "vehicle custom_mode 101", out
    assert script[1].startswith("params 29 in "), out
    assert script[2].startswith("setpoint ack result 0 ") and script[3] == "mode ack result 0", out
    assert script[4] == "vehicle custom_mode 100" and "Mode(100)" in out, out
    t_cmd_ms = int(script[2].rsplit(" ", 1)[1])
    assert 0 < t_cmd_ms < (flight_s - 3.0) * 1e3, "MAVProxy's set-point came too late to show in the flight"

    # the flight shows both: phi goes toward 20 deg from the scenario's 45, Theta back to 0 in baseline
    mav = d.MAVLink(None)
    msgs = [(t, m) for t, buf in _tlog(r.out_dir / "ground.tlog") for m in mav.parse_buffer(buf) or []]
    adapt = [(t, m) for t, m in msgs if m.get_type() == "CRM_ADAPT"]
    assert adapt[-1][1].adapt == 0 and adapt[-1][1].theta_norm_lat == 0.0
    assert max(m.theta_norm_lat for t, m in adapt if t < t_cmd_ms * 1000) > 0.0
    phi_end = math.degrees(r.traces["phi"][-1])
    assert abs(phi_end - 20.0) < abs(phi_end - 45.0) and 10.0 < phi_end < 30.0, phi_end
    assert {m.custom_mode for t, m in msgs if m.get_type() == "HEARTBEAT"} == {MODE_ADAPTIVE, MODE_BASELINE}
    # nothing of MAVProxy's in the SIL's ground log, and its counters are link 0's alone
    assert not [m for _, m in msgs if m.get_srcSystem() == 255 and m.get_srcComponent() != 190]
    st = [m for _, m in msgs if m.get_type() == "CRM_STATUS"][-1]
    assert st.gcs_rx == len(sc.setpoints) and st.gcs_bad_command == 0 and st.gcs_bad_setpoint == 0
    assert r.counts["fcu_gcs_out_rx"] > 3

    # the SIL's own logs, up to the step that took MAVProxy's set-point, are those of a flight without it
    ref = runner.run(sc, b, tmp_path / "alone", duration_s=flight_s)
    # (a HEARTBEAT that announces the mode carries no time: the ground station stamps it with the time of the
    # message before it, telemetry of up to FCU_TELEM_DIV = 8 steps before, in whole ms)
    t_cut = t_cmd_ms * 1000 - 8 * PERIOD_US - 1000
    before = lambda recs: [x for x in recs if x[0] < t_cut]
    assert before(_tlog(r.out_dir / "ground.tlog")) == before(_tlog(ref.out_dir / "ground.tlog"))
    frames = lambda run: [(m.timestamp, m.arbitration_id, bytes(m.data))
                          for m in can.LogReader(str(run.out_dir / "can.blf")) if m.timestamp < t_cut * 1e-6]
    assert frames(r) == frames(ref)
    k_cut = int(t_cut // PERIOD_US)
    np.testing.assert_array_equal(r.traces["phi"][:k_cut], ref.traces["phi"][:k_cut])


def test_stock_mavproxy_gets_every_parameter_within_2_s_of_param_fetch(b, d, tmp_path):
    """MAVProxy at its default settings and modules asks for the parameter file over MAVLink FTP first; the FCU
    does not serve FTP and answers each request with a NAK, as ArduPilot and PX4 do, so MAVProxy falls back to
    PARAM_REQUEST_LIST at once instead of retrying its FTP request."""
    import MAVProxy  # noqa: F401
    dialect = tmp_path / "dialect"
    subprocess.run([sys.executable, "-m", "generator.cli", "mavlink-dialect", "--out", str(dialect)], check=True,
                   capture_output=True, cwd=tmp_path)
    sc = scenario.load(SCENARIOS / "c_uncertain_adaptive.toml")
    port = free_udp_port()
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(ROOT / "tests"), str(ROOT)]),
           "CRM_SCRIPT_PARAMS_ONLY": "1"}
    mp = subprocess.Popen([sys.executable, "-c", MAVPROXY_LAUNCH, str(dialect), f"--master=udpin:127.0.0.1:{port}",
                           "--non-interactive", "--dialect=crmgen", "--load-module=mavproxy_crm_script",
                           f"--state-basedir={tmp_path / 'mavproxy'}"],
                          stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, env=env, cwd=tmp_path)
    try:
        r = runner.run(sc, b, tmp_path / "live", duration_s=6.0, pace=1.0, gcs_mirror=("127.0.0.1", port))
    finally:
        mp.terminate()
        out = mp.communicate(timeout=20)[0]
    script = [ln.split("crm-script: ", 1)[1] for ln in out.splitlines() if "crm-script: " in ln]
    assert len(script) == 2 and script[1].startswith("params 29 in "), out
    took_s = float(script[1].split()[3])
    assert took_s < 2.0, out
    # the refusals went to MAVProxy alone and are no fault of the link
    assert r.counts["fcu_gcs_out_rx"] > 0


def test_ftp_requests_are_answered_with_the_nak_of_a_vehicle_that_does_not_serve_ftp(b, d):
    """Every FILE_TRANSFER_PROTOCOL request gets one answer on its own link, addressed to its sender: a NAK
    (MAVLink FTP: opcode 129, size 1, the request's opcode, sequence + 1, same session) with
    ERR_UnknownCommand; TerminateSession and ResetSessions are acknowledged (there is no session to end)."""
    fcu = _fcu(b, True)
    own, gcs = Station(d, fcu, 0, compid=190), Station(d, fcu, 1)
    _step(fcu, 0)
    own.receive(), gcs.receive()
    for opcode, want in ((4, (129, 1, 7)), (3, (129, 1, 7)), (15, (129, 1, 7)), (1, (128, 0, None)),
                         (2, (128, 0, None))):
        name = b"@PARAM/param.pck?withdefaults=1"
        req = struct.pack("<HBBBBBBI", 41, 3, opcode, len(name), 0, 0, 0, 0) + name
        gcs.send(gcs.mav.file_transfer_protocol_encode(0, 1, 1, list(req.ljust(251, b"\0"))))
        ans = _of(gcs.receive()[1], "FILE_TRANSFER_PROTOCOL")
        assert len(ans) == 1 and (ans[0].target_system, ans[0].target_component) == (255, 230), opcode
        seq, session, op, size, req_op, burst, _pad, offset = struct.unpack("<HBBBBBBI", bytes(ans[0].payload[:12]))
        assert (seq, session, req_op, burst, offset) == (42, 3, opcode, 0, 0)
        assert (op, size) == want[:2] and (want[2] is None or ans[0].payload[12] == want[2]), opcode
    # addressed to another vehicle: no answer
    gcs.send(gcs.mav.file_transfer_protocol_encode(0, 7, 1, [0] * 251))
    assert not _of(gcs.receive()[1], "FILE_TRANSFER_PROTOCOL") and not _of(own.receive()[1], "FILE_TRANSFER_PROTOCOL")
    c = fcu.counters()
    assert c["gcs_out_bad_command"] == 0 and c["gcs_out_parse_errors"] == 0 and c["gcs_out_rx"] == 6


def _frame(msgid: int, payload: bytes, crc_extra: int, seq: int = 0) -> bytes:
    """A MAVLink 2 packet of any length and message id, CRC by pymavlink's x25crc (not the FCU's codec)."""
    from pymavlink.generator.mavcrc import x25crc
    body = bytes([len(payload), 0, 0, seq, 255, 230]) + struct.pack("<I", msgid)[:3] + payload
    crc = x25crc(body)
    crc.accumulate(bytes([crc_extra]))
    return b"\xFD" + body + struct.pack("<H", crc.crc)


@pytest.mark.parametrize("link", [0, 1])
def test_no_parser_state_carries_from_one_datagram_into_the_next(b, d, link):
    """Over UDP a MAVLink packet never spans datagrams: what a datagram leaves unfinished (half a packet, the
    3 bytes FD 05 00) is one parse error, and the next datagram's packet is answered."""
    fcu = _fcu(b, True)
    gcs = Station(d, fcu, link)
    _step(fcu, 0)
    gcs.receive()
    errors = "gcs_parse_errors" if link == 0 else "gcs_out_parse_errors"

    def answered():
        gcs.send(gcs.mav.command_long_encode(1, 1, MAV_CMD_REQUEST_MESSAGE, 0, 0, 0, 0, 0, 0, 0, 0))
        return [a.result for a in _of(gcs.receive()[1], "COMMAND_ACK")] == [MAV_RESULT_ACCEPTED]

    whole = gcs.mav.crm_setpoint_encode(1, 0, 3, 0.1, 0.0, 1).pack(gcs.mav)
    for junk in (whole[:len(whole) // 2], b"\xFD\x05\x00", b"\xFD", whole[:-1]):
        before = fcu.counters()[errors]
        assert fcu.gcs_rx(junk, link) == 0
        assert fcu.counters()[errors] == before + 1, junk.hex()
        assert answered(), junk.hex()
    rng = np.random.default_rng(23)
    for trial in range(40):
        for _ in range(20):
            fcu.gcs_rx(bytes(rng.integers(0, 256, int(rng.integers(1, 300)), dtype=np.uint8)), link)
        assert [answered() for _ in range(3)] == [True] * 3, trial


def test_a_payload_longer_than_its_message_is_a_parse_error_and_an_unknown_id_is_not(b, d):
    """"Bad length": a packet whose payload is longer than its message's (CRC good) is refused and counted. A
    message id the dialect does not have is skipped and not counted (its CRC cannot be checked: it may be
    another dialect's message, as MAVLink routing expects)."""
    fcu = _fcu(b, False)
    gcs = Station(d, fcu, 0)
    _step(fcu, 0)
    gcs.receive()
    cl = d.MAVLink_command_long_message
    good = gcs.mav.command_long_encode(1, 1, MAV_CMD_REQUEST_MESSAGE, 0, 0, 0, 0, 0, 0, 0, 0)
    payload = good.pack(gcs.mav)[10:-2]
    assert fcu.gcs_rx(_frame(cl.id, payload, cl.crc_extra), 0) == 1           # the frame builder is right
    assert _of(gcs.receive()[1], "COMMAND_ACK")
    assert fcu.gcs_rx(_frame(cl.id, payload.ljust(40, b"\0"), cl.crc_extra), 0) == 0
    assert not _of(gcs.receive()[1], "COMMAND_ACK")
    c = fcu.counters()
    assert c["gcs_parse_errors"] == 1 and c["gcs_rx"] == 1
    assert d.mavlink_map.get(42424) is None
    assert fcu.gcs_rx(_frame(42424, b"\x01\x02\x03", 99), 0) == 0
    c = fcu.counters()
    assert c["gcs_parse_errors"] == 1 and c["gcs_rx"] == 1


def test_the_fcu_process_takes_a_datagram_of_any_size_whole(b, d):
    """Separate-process mode: a datagram far over 2048 bytes (98 HEARTBEATs, 2058 bytes; 3000 of them, 63000
    bytes, near UDP's limit) is read whole: every packet counted, no parse error, and the next datagram's
    request answered."""
    with _fcu_process(b, d) as (proc, gcs, fcu_addr, mav):
        n_sent = 0
        for n in (98, 3000):
            hb = b"".join(mav.heartbeat_encode(6, 8, 0, 0, 0, 3).pack(mav) for _ in range(n))
            assert len(hb) == 21 * n
            gcs.sendto(hb, fcu_addr)
            n_sent += n
            st = _status(gcs, fcu_addr, mav)
            n_sent += 1
            assert (st.gcs_rx, st.gcs_parse_errors) == (n_sent, 0), n


@contextlib.contextmanager
def _fcu_process(b, d):
    """The FCU executable on free ports, and a station's socket: (process, socket, FCU's ground address,
    the station's MAVLink). The process is killed on leaving."""
    proc = subprocess.Popen([str(b.exe), "--hil", "0", "--gcs", "0"], stdout=subprocess.PIPE, text=True)
    gcs = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    try:
        gcs.bind(("127.0.0.1", 0))
        gcs.settimeout(10.0)
        fcu_addr = ("127.0.0.1", int(proc.stdout.readline().split()[3]))
        yield proc, gcs, fcu_addr, d.MAVLink(None, srcSystem=255, srcComponent=230)
    finally:
        gcs.close()
        proc.kill()
        proc.wait()


def _status(gcs, fcu_addr, mav):
    """The FCU's CRM_STATUS on request (MAV_CMD_REQUEST_MESSAGE), as the station's socket gets it."""
    gcs.sendto(mav.command_long_encode(1, 1, MAV_CMD_REQUEST_MESSAGE, 0, 54004, 0, 0, 0, 0, 0, 0).pack(mav), fcu_addr)
    while True:
        st = next((m for m in mav.parse_buffer(gcs.recv(65535)) or [] if m.get_type() == "CRM_STATUS"), None)
        if st is not None:
            return st


def _fly_with_station(b, d, out, mode, duration_s, on_datagram):
    """sil_support.fly_with_station, ``on_datagram(data, addr, mav, sock)`` given the station's MAVLink (255/230),
    quiet for 3 s."""
    mav = d.MAVLink(None, srcSystem=255, srcComponent=230)
    return fly_with_station(b, out, mode, duration_s, lambda data, addr, sock: on_datagram(data, addr, mav, sock))


@pytest.mark.parametrize("mode", ["inproc", "process"])
def test_run_json_holds_every_fcu_counter_of_both_links(b, d, tmp_path, mode):
    """run.json's counts carry every counter of fcu_counters_t and the flags as fcu_<name>, in both modes:
    link 0's equal the last CRM_STATUS of ground.tlog, link 1's (fcu_gcs_out_*) what an outside station did."""
    import json

    got = {"n": 0, "port": None}

    def on_datagram(data, addr, mav, sock):
        got["n"] += sum(1 for m in mav.parse_buffer(data) or [] if m.get_type() != "BAD_DATA")
        if got["port"] is None:
            got["port"] = addr
            for buf in (mav.heartbeat_encode(6, 8, 0, 0, 0, 3).pack(mav), b"\xFD\x05\x00",
                        mav.crm_setpoint_encode(1, 0, 1, 3.0, 0.0, 1).pack(mav),
                        mav.param_set_encode(1, 1, b"FCU_RATE_HZ", 50.0, 9).pack(mav),
                        mav.heartbeat_encode(6, 8, 0, 0, 0, 3).pack(mav)):
                sock.sendto(buf, addr)
                mav.seq += 1

    r = _fly_with_station(b, d, tmp_path, mode, 1.5, on_datagram)
    counts = json.loads((tmp_path / "run.json").read_text())["counts"]
    names = [k for k, _ in _ffi.typeof("fcu_counters_t").fields] + ["flags"]
    assert [k for k in names if f"fcu_{k}" not in counts] == []
    mav0 = d.MAVLink(None)
    st = [m for _, buf in _tlog(r.out_dir / "ground.tlog") for m in mav0.parse_buffer(buf) or []
          if m.get_type() == "CRM_STATUS"][-1]
    for k in names:
        if not k.startswith("gcs_out_"):
            assert counts[f"fcu_{k}"] == getattr(st, k), k
    out = {k: counts[f"fcu_gcs_out_{k}"] for k in ("rx", "parse_errors", "bad_setpoint", "bad_command")}
    assert out == {"rx": 4, "parse_errors": 1, "bad_setpoint": 1, "bad_command": 1}
    assert counts["fcu_gcs_out_tx"] >= got["n"] > 0 and counts["fcu_gcs_out_dropped"] == 0


def test_a_parameter_write_of_an_unknown_name_is_answered_and_counted(b, d):
    """PARAM_SET of a name the FCU does not have: PARAM_ERROR MAV_PARAM_ERROR_DOES_NOT_EXIST with that name and
    index -1, on the link it came on, counted in gcs_bad_command like any refused write."""
    fcu = _fcu(b, True)
    own, gcs = Station(d, fcu, 0, compid=190), Station(d, fcu, 1)
    _step(fcu, 0)
    own.receive(), gcs.receive()
    gcs.send(gcs.mav.param_set_encode(1, 1, b"NO_SUCH_PARAM", 1.0, 9))
    msgs = gcs.receive()[1]
    err = _of(msgs, "PARAM_ERROR")
    assert len(err) == 1 and not _of(msgs, "PARAM_VALUE")
    assert (err[0].target_system, err[0].target_component, err[0].param_id, err[0].param_index, err[0].error) == (
        255, 230, "NO_SUCH_PARAM", -1, d.MAV_PARAM_ERROR_DOES_NOT_EXIST)
    assert not _of(own.receive()[1], "PARAM_ERROR")
    c = fcu.counters()
    assert (c["gcs_out_bad_command"], c["gcs_bad_command"]) == (1, 0)


@pytest.mark.parametrize("mode", ["inproc", "process"])
def test_outside_commands_are_recorded_and_the_flight_is_scored_against_them(b, d, tmp_path, mode):
    """An outside station's 20 deg set-point and its mode change: commands.csv records both with the time of
    the step that took them (the times its acknowledgements gave it), phi_cmd in the traces is what the FCU
    flew, and metrics.json's phi RMSE is the RMS of phi against that schedule, built here from the answers the
    station got."""
    import csv
    import json

    acks = {"sent": False}

    def on_datagram(data, fcu_port, mav, sock):
        for m in mav.parse_buffer(data) or []:
            if not acks["sent"] and m.get_type() == "ATTITUDE" and m.time_boot_ms > 600:
                # after the scenario's last set-point (0.5 s)
                sock.sendto(mav.crm_setpoint_encode(1, 0, 9, math.radians(20.0), 0.0, 1).pack(mav), fcu_port)
                acks["sent"] = True
            elif m.get_type() == "CRM_SETPOINT_ACK":
                acks["setpoint"] = (m.time_boot_ms, m.result)
                sock.sendto(mav.command_long_encode(1, 1, MAV_CMD_DO_SET_MODE, 0, MAV_MODE_FLAG_CUSTOM_MODE_ENABLED,
                                                    MODE_BASELINE, 0, 0, 0, 0, 0).pack(mav), fcu_port)
            elif m.get_type() == "COMMAND_ACK" and m.command == MAV_CMD_DO_SET_MODE:
                acks["mode"] = m.result
            elif m.get_type() == "CRM_COMMAND" and m.kind == 1:
                acks["mode_ms"] = m.time_boot_ms

    r = _fly_with_station(b, d, tmp_path, mode, 2.0, on_datagram)
    sc = r.scenario
    m = json.loads((tmp_path / "metrics.json").read_text())
    assert acks["setpoint"][1] == 0 and acks["mode"] == MAV_RESULT_ACCEPTED, acks
    rows = list(csv.DictReader((tmp_path / "commands.csv").open()))
    outside = [row for row in rows if row["source"] == "outside"]
    assert [(row["kind"], row["link"]) for row in outside] == [("setpoint", "1"), ("mode", "1")], rows
    t_sp, t_mode = float(outside[0]["t_s"]), float(outside[1]["t_s"])
    assert math.floor(t_sp * 1e3 + 1e-6) == acks["setpoint"][0] and math.floor(t_mode * 1e3 + 1e-6) == acks["mode_ms"]
    assert float(outside[0]["phi_deg"]) == pytest.approx(20.0, abs=1e-4) and outside[1]["adapt"] == "0"
    assert [float(row["t_s"]) for row in rows if row["source"] == "sil"] == [s_.t_s for s_ in sc.setpoints
                                                                           if s_.t_s < 2.0]
    # the schedule flown, from the scenario and the station's acknowledgement alone
    t = r.traces["t"]
    cmd = np.zeros_like(t)
    events = sorted([(s_.t_s, s_.phi_deg) for s_ in sc.setpoints] + [(t_sp, 20.0)])
    for ts, phi in events:
        cmd[t >= ts - 1e-9] = math.radians(phi)
    assert t_sp > 0.6 and cmd[-1] == pytest.approx(math.radians(20.0))
    np.testing.assert_allclose(r.traces["phi_cmd"], cmd, rtol=0, atol=1e-6)
    rmse = math.degrees(float(np.sqrt(np.mean((r.traces["phi"] - cmd) ** 2))))
    assert m["phi_rmse_deg"] == pytest.approx(rmse, rel=1e-6)


def test_a_change_to_baseline_fades_theta_out_without_a_surface_rate_step(b, tmp_path):
    """Adaptive -> baseline in flight (scenario (c), at 3 s, ||Theta|| about 0.7): Theta is not zeroed at once
    but faded out over FCU_ADAPT_FADE_US (the command blends from the adaptive law, Theta held, to the baseline,
    Theta 0). The surfaces' peak rate during the change stays below twice the largest of the second of adaptive
    flight before it (measured, float32: 1.58 / 1.38 / 1.20 deg/s before, 2.63 / 2.17 / 1.58 during, elevator /
    aileron / rudder; Theta zeroed at once gave 2.47 / 33.9 / 28.6), and Theta is 0 once the fade is over."""
    from sil.flight import Hook

    fade_s = _fcu_define(b, "FCU_ADAPT_FADE_US") * 1e-6
    t_sw = 3.0

    class Switch(Hook):
        def before_tick(self, ctx, k, t_s, t_us):
            if abs(t_s - t_sw) < 1e-9:
                assert ctx.send_setpoint(t_us, ctx.phi_cmd, ctx.q_cmd, False, "baseline") == 0

    sc = scenario.load(SCENARIOS / "c_uncertain_adaptive.toml")
    r = runner.run(sc, b, tmp_path, duration_s=t_sw + fade_s + 0.5, hooks=[Switch()])
    t, tr = r.traces["t"], r.traces
    rate = np.abs(np.stack([tr["rate_elev"], tr["rate_ail"], tr["rate_rud"]]))
    before = rate[:, (t >= t_sw - 1.0) & (t < t_sw)].max(axis=1)
    during = rate[:, (t >= t_sw) & (t < t_sw + fade_s + 0.25)].max(axis=1)
    assert np.all(during < 2.0 * before.max()), (before, during)
    tel = r.telemetry
    assert tel["theta_norm_lat"][tel["t"] < t_sw].max() > 0.3
    assert tel["theta_norm_lat"][(tel["t"] > t_sw) & (tel["t"] < t_sw + 0.05)].min() > 0.3   # held, not zeroed
    assert np.all(tel["theta_norm_lat"][tel["t"] > t_sw + fade_s + 0.05] == 0.0)
    assert np.all(tel["theta_norm_lon"][tel["t"] > t_sw + fade_s + 0.05] == 0.0)


def _fcu_define(b, name: str) -> int:
    """A #define of sil/fcu/fcu.h, read from the header (an integer with a u suffix)."""
    import re
    text = (ROOT / "sil" / "fcu" / "fcu.h").read_text()
    return int(re.search(rf"#define {name} (\d+)u", text).group(1))


N_FLOOD = 20000


def _flood(mav, addr):
    """N_FLOOD HEARTBEATs to addr, one datagram each, faster than anything reads them."""
    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    hb = mav.heartbeat_encode(6, 8, 0, 0, 0, 3).pack(mav)
    for _ in range(N_FLOOD):
        s.sendto(hb, addr)
    s.close()


def test_datagrams_the_kernel_drops_in_a_flood_are_counted_in_process(b, d):
    """The in-process FCU's UDP port (link 0), flooded while nobody reads it: what the kernel drops is counted
    (SO_RXQ_OVFL) in gcs_kernel_dropped, so that received plus dropped is what was sent (all valid packets)."""
    from sil.ground import FcuGroundPort

    fcu = _fcu(b, False)
    port = FcuGroundPort(fcu, link=0)
    try:
        mav = d.MAVLink(None, srcSystem=255, srcComponent=230)
        _flood(mav, port.addr)
        port.pump()
        # the kernel tells the count with each datagram it queues: one more after the flood carries it all
        s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        s.sendto(mav.heartbeat_encode(6, 8, 0, 0, 0, 3).pack(mav), port.addr)
        s.close()
        port.pump(0.5)
    finally:
        port.close()
    c = fcu.counters()
    assert c["gcs_kernel_dropped"] > 0 and c["gcs_rx"] + c["gcs_kernel_dropped"] == N_FLOOD + 1, c


def test_datagrams_the_kernel_drops_in_a_flood_are_counted_by_the_fcu_process(b, d):
    """The same on the FCU process's ground port: stopped (SIGSTOP) while flooded, then asked for its status."""
    import signal
    import time

    with _fcu_process(b, d) as (proc, gcs, fcu_addr, mav):
        proc.send_signal(signal.SIGSTOP)
        _flood(mav, fcu_addr)
        proc.send_signal(signal.SIGCONT)
        time.sleep(0.5)
        st = _status(gcs, fcu_addr, mav)
    assert st.gcs_kernel_dropped > 0 and st.gcs_rx + st.gcs_kernel_dropped == N_FLOOD + 1, (st.gcs_rx,
                                                                                          st.gcs_kernel_dropped)


def test_the_fcu_process_serves_an_outside_station_on_its_own_port(b, d, tmp_path):
    """Separate-process mode: the FCU executable's ground link 1 (--gcs-out), a plain UDP socket as the
    station: it answers the parameter fetch and the mode change from its own port, and the flight takes it."""
    gcs = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    gcs.bind(("127.0.0.1", 0))
    gcs.settimeout(10.0)
    mav = d.MAVLink(None, srcSystem=255, srcComponent=230)
    mav.robust_parsing = True
    got, errors = [], []

    def station():
        try:
            fcu_port = None
            while fcu_port is None:
                data, addr = gcs.recvfrom(65535)
                if any(m.get_type() == "HEARTBEAT" for m in mav.parse_buffer(data) or []):
                    fcu_port = addr
            for msg in (mav.param_request_list_encode(1, 1),
                        mav.command_long_encode(1, 1, MAV_CMD_DO_SET_MODE, 0, MAV_MODE_FLAG_CUSTOM_MODE_ENABLED,
                                                MODE_BASELINE, 0, 0, 0, 0, 0)):
                gcs.sendto(msg.pack(mav), fcu_port)
                mav.seq += 1
            while not (len(_of(got, "PARAM_VALUE")) == 29 and _of(got, "COMMAND_ACK")):
                got.extend(m for m in mav.parse_buffer(gcs.recv(65535)) or [] if m.get_type() != "BAD_DATA")
        except Exception as exc:   # reported by the test below
            errors.append(exc)

    import threading

    th = threading.Thread(target=station)
    th.start()
    sc = scenario.load(SCENARIOS / "c_uncertain_adaptive.toml")
    r = runner.run(sc, b, tmp_path, mode="process", duration_s=3.0, pace=1.0, gcs_mirror=gcs.getsockname())
    th.join(timeout=15)
    gcs.close()
    assert not errors and not th.is_alive(), errors
    assert [a.result for a in _of(got, "COMMAND_ACK")] == [MAV_RESULT_ACCEPTED]
    assert sorted(m.param_index for m in _of(got, "PARAM_VALUE")) == list(range(29))
    mav0 = d.MAVLink(None)
    msgs = [m for _, buf in _tlog(r.out_dir / "ground.tlog") for m in mav0.parse_buffer(buf) or []]
    # baseline from the station's command until the next mode change (the scenario's set-point at 0.5 s asks
    # for adaptation again, if the command came before it), adaptive before
    hb = [i for i, m in enumerate(msgs) if m.get_type() == "HEARTBEAT"]
    k = next(i for i in hb if msgs[i].custom_mode == MODE_BASELINE)
    k2 = next((i for i in hb if i > k), len(msgs))
    during = _of(msgs[k:k2], "CRM_ADAPT")
    assert during and {m.adapt for m in during} == {0} and {m.adapt for m in _of(msgs[:k], "CRM_ADAPT")} == {1}
    assert not _of(msgs, "PARAM_VALUE") and not _of(msgs, "COMMAND_ACK")      # answers went to the station only
