"""MAVLink 2 message signing on the FCU's ground links (sil/fcu/fcu.h, fcu_gcs_link_set_key; sil/signing.py).

Every signature is checked twice: by pymavlink (a client with ``setup_signing``) and here from the MAVLink 2
specification alone, SHA-256 over key, header, payload, CRC, link id and time stamp, first 6 bytes
(:func:`_sig_ok`, hashlib), so neither the FCU's mavgen helpers nor pymavlink vouch for themselves."""

import contextlib
import hashlib
import json
import math
import os
import subprocess
import sys
import time

import numpy as np
import pytest

from sil import runner, scenario
from sil.fcu_lib import Fcu, _ffi
from sil.ground import load_dialect
from sil.signing import SigningKeyError, load_key
from sil_support import b, d, MAVPROXY_LAUNCH, ROOT, SCENARIOS, built, free_udp_port, fly_with_station

PASSPHRASE = "crm-signing-test"
KEY = hashlib.sha256(PASSPHRASE.encode()).digest()
OTHER_KEY = hashlib.sha256(b"not-the-key").digest()
PERIOD_US = 2500
MAV_CMD_DO_SET_MODE, MAV_CMD_REQUEST_MESSAGE = 176, 512
CRM_STATUS_ID = 54004
EPOCH_2015 = 1420070400
MINUTE = 60 * 100_000          # the signing unit is 10 us


def _packets(data: bytes) -> list[bytes]:
    """The MAVLink 2 packets of a byte string (a datagram or a .tlog's packets), signed or not."""
    out, i = [], 0
    while i < len(data):
        assert data[i] == 0xFD, data[i:].hex()
        n = 12 + data[i + 1] + (13 if data[i + 2] & 1 else 0)
        out.append(data[i:i + n])
        i += n
    return out


def _tlog_packets(path) -> list[tuple[int, bytes]]:
    data, out, i = path.read_bytes(), [], 0
    while i < len(data):
        stamp = int.from_bytes(data[i:i + 8], "big")
        pkt = _packets(data[i + 8:i + 8 + 12 + data[i + 9] + (13 if data[i + 10] & 1 else 0)])[0]
        out.append((stamp, pkt))
        i += 8 + len(pkt)
    return out


def _sig_ok(pkt: bytes, key: bytes) -> bool:
    """The packet carries a signature, and it is the one the MAVLink 2 specification gives for ``key``."""
    return bool(pkt[2] & 1) and hashlib.sha256(key + pkt[:-6]).digest()[:6] == pkt[-6:]


def _sig(pkt: bytes) -> tuple[int, int]:
    """(link id, time stamp) of a signed packet's signature block."""
    return pkt[-13], int.from_bytes(pkt[-12:-6], "little")


def _now_stamp() -> int:
    return int((time.time() - EPOCH_2015) * 1e5)


def _signer(d, key, compid=230, timestamp=None, link_id=7):
    mav = d.MAVLink(None, srcSystem=255, srcComponent=compid)
    mav.robust_parsing = True
    if key is not None:
        mav.signing.secret_key, mav.signing.sign_outgoing, mav.signing.link_id = key, True, link_id
        mav.signing.timestamp = _now_stamp() if timestamp is None else timestamp
    return mav


def _pack(mav, msg) -> bytes:
    buf = msg.pack(mav)
    mav.seq = (mav.seq + 1) % 256
    return bytes(buf)


# ---- key files --------------------------------------------------------------------------------------------

def test_a_passphrase_gives_the_key_mavproxy_makes_of_it_and_hex_the_key_itself(tmp_path):
    from MAVProxy.modules.mavproxy_signing import SigningModule

    f = tmp_path / "key"
    f.write_text(PASSPHRASE + "\n")
    assert load_key(f) == SigningModule.passphrase_to_key(None, PASSPHRASE) == KEY
    f.write_text("  " + KEY.hex().upper() + "\n")
    assert load_key(f) == KEY


@pytest.mark.parametrize("content", [b"", b"  \n", b"two words\n", "caf\u00e9".encode(), b"00" * 32, b"\x00\xff",
                                     b"a\nb"])
def test_a_bad_key_file_is_a_one_line_error_naming_it(tmp_path, content):
    f = tmp_path / "key"
    f.write_bytes(content)
    with pytest.raises(SigningKeyError, match=str(f)):
        load_key(f)
    p = subprocess.run([sys.executable, "-m", "generator.cli", "sil", "run", str(SCENARIOS / "a_nominal_baseline.toml"),
                        "--signing-key", str(f), "--out", str(tmp_path / "out")], capture_output=True, text=True,
                       cwd=ROOT)
    assert p.returncode == 2 and p.stderr.count("\n") == 1 and str(f) in p.stderr, p.stderr
    assert "Traceback" not in p.stderr and not (tmp_path / "out").exists()


def test_a_missing_key_file_is_a_one_line_error(tmp_path):
    f = tmp_path / "absent"
    p = subprocess.run([sys.executable, "-m", "generator.cli", "sil", "run", str(SCENARIOS / "a_nominal_baseline.toml"),
                        "--signing-key", str(f), "--out", str(tmp_path / "out")], capture_output=True, text=True,
                       cwd=ROOT)
    assert p.returncode == 2 and p.stderr.count("\n") == 1 and str(f) in p.stderr, p.stderr


@pytest.mark.parametrize("content", ["", "abc", KEY.hex()[:-1], KEY.hex() + "0", KEY.hex() + " x"])
def test_the_fcu_process_refuses_a_bad_key_file_in_one_line(b, tmp_path, content):
    f = tmp_path / "key"
    f.write_text(content)
    p = subprocess.run([str(b.exe), "--hil", "0", "--gcs", "0", "--key-file", str(f)], capture_output=True, text=True,
                       timeout=10)
    assert p.returncode == 2 and p.stderr.count("\n") == 1 and str(f) in p.stderr and not p.stdout, p.stderr


# ---- the FCU process with a key: a pymavlink client -------------------------------------------------------

@contextlib.contextmanager
def _keyed_fcu_process(b, tmp_path, key=KEY):
    f = tmp_path / "fcu.key"
    f.write_text(key.hex() + "\n")
    proc = subprocess.Popen([str(b.exe), "--hil", "0", "--gcs", "0", "--key-file", str(f)], stdout=subprocess.PIPE,
                            text=True)
    try:
        line = proc.stdout.readline().split()
        assert line[:2] == ["fcu_sil", "ready"], line
        yield ("127.0.0.1", int(line[3]))
    finally:
        proc.kill()
        proc.wait()


def _drain(conn, quiet_s=0.3):
    """Every message the client gets until the link is quiet for ``quiet_s``."""
    out = []
    while (m := conn.recv_match(blocking=True, timeout=quiet_s)) is not None:
        out.append(m)
    return out


def test_a_keyed_fcu_takes_signed_commands_and_refuses_and_counts_unsigned_wrong_key_and_replayed(b, d, tmp_path):
    from pymavlink import mavutil

    with _keyed_fcu_process(b, tmp_path) as addr:
        conn = mavutil.mavlink_connection(f"udpout:{addr[0]}:{addr[1]}", dialect="crmgen", source_system=255,
                                          source_component=230)
        try:
            conn.setup_signing(KEY, sign_outgoing=True, link_id=7)
            raw = []   # every datagram the client gets, as it came
            real_recv = conn.recv

            def recv(n=None):
                data = real_recv(n)
                if data:
                    raw.append(bytes(data))
                return data

            conn.recv = recv

            # signed set-point: answered, ACCEPTED, and the answer signed with the key
            signed_sp = _pack(conn.mav, conn.mav.crm_setpoint_encode(1, 0, 11, 0.2, 0.0, 1))
            conn.write(signed_sp)
            got = _drain(conn)
            acks = [m for m in got if m.get_type() == "CRM_SETPOINT_ACK"]
            assert [(a.seq, a.result) for a in acks] == [(11, 0)]
            assert [m.get_type() for m in got if m.get_type() == "CRM_COMMAND"] == ["CRM_COMMAND"]

            # refused, unanswered: unsigned, another key, the same bytes again, a new stream over a minute old
            refused = [_pack(_signer(d, None), d.MAVLink_crm_setpoint_message(1, 0, 12, 0.1, 0.0, 1)),
                       _pack(_signer(d, OTHER_KEY), d.MAVLink_crm_setpoint_message(1, 0, 13, 0.1, 0.0, 1)),
                       signed_sp,
                       _pack(_signer(d, KEY, compid=231, timestamp=_now_stamp() - 2 * MINUTE),
                             d.MAVLink_crm_setpoint_message(1, 0, 14, 0.1, 0.0, 1)),
                       _pack(_signer(d, None), d.MAVLink_command_long_message(1, 1, MAV_CMD_DO_SET_MODE, 0, 1, 100, 0,
                                                                              0, 0, 0, 0)),
                       _pack(_signer(d, None), d.MAVLink_param_request_list_message(1, 1))]
            for buf in refused:
                conn.write(buf)
            assert [m.get_type() for m in _drain(conn)] == []
            # a new stream less than a minute older than the FCU's own time stamp is taken
            conn.write(_pack(_signer(d, KEY, compid=232, timestamp=_now_stamp() - MINUTE // 2),
                             d.MAVLink_crm_setpoint_message(1, 0, 15, 0.1, 0.0, 1)))
            assert [(m.seq, m.result) for m in _drain(conn) if m.get_type() == "CRM_SETPOINT_ACK"] == [(15, 0)]
            # parameters, signed: all 29
            conn.mav.param_request_list_send(1, 1)
            assert len({m.param_index for m in _drain(conn) if m.get_type() == "PARAM_VALUE"}) == 29

            conn.mav.command_long_send(1, 1, MAV_CMD_REQUEST_MESSAGE, 0, CRM_STATUS_ID, 0, 0, 0, 0, 0, 0)
            st = [m for m in _drain(conn) if m.get_type() == "CRM_STATUS"][-1]
        finally:
            conn.close()
    assert (st.gcs_unsigned, st.gcs_bad_signature, st.gcs_replay) == (3, 1, 2)
    assert st.gcs_rx == 4 and st.gcs_parse_errors == 0 and st.gcs_bad_setpoint == 0   # 2 set-points, list, request
    # every packet the FCU sent is signed with the key (the specification's SHA-256, not pymavlink's check),
    # link id 0, its time stamps strictly rising, and raised to the client's (wall-clock) time stamps
    pkts = [p for data in raw for p in _packets(data)]
    assert len(pkts) > 29 and all(_sig_ok(p, KEY) for p in pkts)
    stamps = [_sig(p)[1] for p in pkts]
    assert {_sig(p)[0] for p in pkts} == {0} and all(b_ > a_ for a_, b_ in zip(stamps, stamps[1:]))
    assert stamps[0] > _now_stamp() - MINUTE
    assert conn.mav.signing.badsig_count == 0 and conn.mav.signing.goodsig_count == len(pkts)


# ---- in memory (the FCU library) ---------------------------------------------------------------------------

def _fcu(b, key0=None, key1=None):
    fcu = Fcu(b.lib)
    fcu.init([7.8, 0.0, 0.0], {}, [30.0] * 3, 0.0, 0.0, True)
    fcu.gcs_link_enable(1)
    fcu.set_key(0, key0)
    fcu.set_key(1, key1)
    return fcu


def _step(fcu, k):
    assert fcu.lib.fcu_step_sample(k * PERIOD_US, _ffi.new("float[12]", [0.0] * 12)) == 1
    fcu.tick(k * PERIOD_US)


def _msgs(mav, raw):
    return [m for buf in raw for m in mav.parse_buffer(buf) or [] if m.get_type() != "BAD_DATA"]


def test_a_signed_setpoint_is_flown_and_an_unsigned_one_is_not(b, d):
    fcu = _fcu(b, key1=KEY)
    gcs = _signer(d, KEY, timestamp=0)
    _step(fcu, 0)
    list(fcu.gcs_tx(1))
    fcu.gcs_rx(_pack(_signer(d, None), d.MAVLink_crm_setpoint_message(1, 0, 1, 0.3, 0.0, 1)), 1)
    _step(fcu, 1)
    assert fcu.status().phi_cmd_rad == 0.0 and not [m for m in _msgs(gcs, fcu.gcs_tx(1))
                                                   if m.get_type() == "CRM_SETPOINT_ACK"]
    fcu.gcs_rx(_pack(gcs, d.MAVLink_crm_setpoint_message(1, 0, 2, 0.3, 0.0, 1)), 1)
    raw = list(fcu.gcs_tx(1))
    assert [(m.seq, m.result) for m in _msgs(gcs, raw) if m.get_type() == "CRM_SETPOINT_ACK"] == [(2, 0)]
    _step(fcu, 2)
    assert fcu.status().phi_cmd_rad == pytest.approx(0.3)
    c = fcu.counters()
    assert (c["gcs_out_unsigned"], c["gcs_out_rx"], c["gcs_unsigned"]) == (1, 1, 0)
    # link 0 has no key: unsigned as before, and nothing of link 1's signing on it
    assert all(p[2] == 0 for p in fcu.gcs_tx(0))
    assert all(_sig_ok(p, KEY) for buf in raw for p in _packets(buf))


def test_a_link_without_a_key_takes_unsigned_and_signed_messages_as_before(b, d):
    """MAVLink 2: a receiver that does not sign ignores a signature. No key: nothing refused, nothing signed."""
    fcu = _fcu(b)
    _step(fcu, 0)
    list(fcu.gcs_tx(0))
    reader = _signer(d, None)
    for k, mav in enumerate((_signer(d, None), _signer(d, OTHER_KEY))):
        fcu.gcs_rx(_pack(mav, d.MAVLink_crm_setpoint_message(1, 0, 5 + k, 0.1, 0.0, 1)), 0)
        assert [m.result for m in _msgs(reader, fcu.gcs_tx(0)) if m.get_type() == "CRM_SETPOINT_ACK"] == [0]
    _step(fcu, 1)
    assert all(p[2] == 0 for p in fcu.gcs_tx(0))
    c = fcu.counters()
    assert c["gcs_rx"] == 2 and c["gcs_unsigned"] == c["gcs_bad_signature"] == c["gcs_replay"] == 0


def test_the_fcu_signs_with_its_step_clock_and_never_goes_back(b, d):
    """Before any signed message is taken the time stamp is the FCU's time in 10 us units (plus one per packet
    sent); a taken message's newer time stamp raises it; it never goes back."""
    fcu = _fcu(b, key0=KEY)
    stamps = []
    for k in range(40):
        _step(fcu, k)
        for buf in fcu.gcs_tx(0):
            stamps += [(k, _sig(p)[1]) for p in _packets(buf)]
    assert stamps and all(k * PERIOD_US // 10 <= s < k * PERIOD_US // 10 + 40 for k, s in stamps)
    ahead = 10**9
    gcs = _signer(d, KEY, timestamp=ahead)
    fcu.gcs_rx(_pack(gcs, d.MAVLink_heartbeat_message(6, 8, 0, 0, 0, 3)), 0)
    _step(fcu, 40)
    later = [_sig(p)[1] for buf in fcu.gcs_tx(0) for p in _packets(buf)]
    assert later and later[0] >= ahead
    seq = [s for _, s in stamps] + later
    assert all(b_ > a_ for a_, b_ in zip(seq, seq[1:]))


# ---- SIL runs with a key: link 0 signs too -------------------------------------------------------------------

def _decoded(d, path):
    """(stamp, type, fields) of every packet of a .tlog, whether signed or not."""
    mav = d.MAVLink(None)
    out = []
    for t, pkt in _tlog_packets(path):
        for m in mav.parse_buffer(pkt) or []:
            out.append((t, m.get_type(), m.get_srcSystem(), m.get_seq(), json.dumps(m.to_dict(), sort_keys=True)))
    return out


@pytest.mark.parametrize("mode", ["inproc", "process"])
def test_with_a_key_the_sils_own_station_signs_the_flight_is_the_same_and_repeats_byte_for_byte(b, d, tmp_path, mode):
    sc = scenario.load(SCENARIOS / "c_uncertain_adaptive.toml")
    plain = runner.run(sc, b, tmp_path / "plain", mode=mode, duration_s=0.6)
    keyed = [runner.run(sc, b, tmp_path / f"keyed{i}", mode=mode, duration_s=0.6, signing_key=KEY) for i in range(2)]
    tl = [r.out_dir / "ground.tlog" for r in keyed]
    assert tl[0].read_bytes() == tl[1].read_bytes()
    pk = _tlog_packets(tl[0])
    assert pk and all(_sig_ok(p, KEY) for _, p in pk)
    assert {_sig(p)[0] for _, p in pk if p[5] == 255} == {0} and {_sig(p)[0] for _, p in pk if p[5] == 1} == {0}
    # the same messages, the same stamps, the same flight: only the signatures differ
    assert _decoded(d, tl[0]) == _decoded(d, plain.out_dir / "ground.tlog")
    np.testing.assert_array_equal(keyed[0].traces["phi"], plain.traces["phi"])
    assert keyed[0].counts["fcu_gcs_rx"] == len(sc.setpoints)
    assert keyed[0].counts["fcu_gcs_unsigned"] == keyed[0].counts["fcu_gcs_replay"] == 0


@pytest.mark.parametrize("mode", ["inproc", "process"])
def test_run_json_counts_each_refusal_by_kind_on_the_outside_link(b, d, tmp_path, mode):
    state = {"sent": False, "acks": []}
    good = _signer(d, KEY)      # its own time stamp from the wall clock, as pymavlink's setup_signing sets it

    def on_datagram(data, addr, sock):
        msgs = good.parse_buffer(data) or []
        state["acks"] += [m.seq for m in msgs if m.get_type() == "CRM_SETPOINT_ACK"]
        if state["sent"] or not any(m.get_type() == "ATTITUDE" and m.time_boot_ms > 600 for m in msgs):
            return   # after the scenario's last set-point (0.5 s)
        state["sent"] = True
        first = _pack(good, d.MAVLink_crm_setpoint_message(1, 0, 21, math.radians(20.0), 0.0, 1))
        for buf in (_pack(_signer(d, None), d.MAVLink_heartbeat_message(6, 8, 0, 0, 0, 3)),
                    _pack(_signer(d, None), d.MAVLink_crm_setpoint_message(1, 0, 22, 0.1, 0.0, 1)),
                    _pack(_signer(d, OTHER_KEY), d.MAVLink_crm_setpoint_message(1, 0, 23, 0.1, 0.0, 1)),
                    first, first):
            sock.sendto(buf, addr)

    r = fly_with_station(b, tmp_path, mode, 1.2, on_datagram, quiet_s=2.0, signing_key=KEY)
    counts = json.loads((tmp_path / "run.json").read_text())["counts"]
    got = {k: counts[f"fcu_gcs_out_{k}"] for k in ("rx", "unsigned", "bad_signature", "replay")}
    assert got == {"rx": 1, "unsigned": 2, "bad_signature": 1, "replay": 1}
    assert all(counts[f"fcu_gcs_{k}"] == 0 for k in ("unsigned", "bad_signature", "replay"))
    assert state["acks"] == [21]
    # link 1 signs from the wall clock at the start on: a station with a clock takes its first packet already
    assert good.signing.badsig_count == 0 and good.signing.goodsig_count > 100
    assert r.traces["phi_cmd"][-1] == pytest.approx(math.radians(20.0), abs=1e-6)


# ---- MAVProxy -----------------------------------------------------------------------------------------------

def _mavproxy_run(b, tmp_path, flight_s, script_env, key):
    import MAVProxy  # noqa: F401  (the test extra installs it)
    dialect = tmp_path / "dialect"
    subprocess.run([sys.executable, "-m", "generator.cli", "mavlink-dialect", "--out", str(dialect)], check=True,
                   capture_output=True, cwd=tmp_path)
    sc = scenario.load(SCENARIOS / "c_uncertain_adaptive.toml")
    port = free_udp_port()
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(ROOT / "tests"), str(ROOT)]), **script_env}
    mp = subprocess.Popen([sys.executable, "-c", MAVPROXY_LAUNCH, str(dialect), f"--master=udpin:127.0.0.1:{port}",
                           "--non-interactive", "--dialect=crmgen", "--default-modules=link,signing,param,mode,message",
                           "--load-module=mavproxy_crm_script", f"--state-basedir={tmp_path / 'mavproxy'}"],
                          stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, env=env, cwd=tmp_path)
    try:
        r = runner.run(sc, b, tmp_path / "live", duration_s=flight_s, pace=1.0, gcs_mirror=("127.0.0.1", port),
                       signing_key=key)
    finally:
        mp.terminate()
        out = mp.communicate(timeout=20)[0]
    script = [ln.split("crm-script: ", 1)[1] for ln in out.splitlines() if "crm-script: " in ln]
    return r, script, out


@pytest.mark.parametrize("command", ["key", "setup"])
def test_mavproxy_with_the_passphrase_fetches_parameters_and_its_signed_commands_are_flown(b, d, tmp_path, command):
    """MAVProxy's own `signing key PASSPHRASE` or `signing setup PASSPHRASE` (typed by tests/mavproxy_crm_script.py
    once it sees the vehicle) against an FCU keyed with the same passphrase: every parameter, a 20 deg roll
    set-point and the baseline mode, all flown. `signing setup` also sends the key in a SETUP_SIGNING, unsigned:
    a keyed link takes no key over the air, so that one is refused and counted, and the rest is signed."""
    r, script, out = _mavproxy_run(b, tmp_path, 7.0, {"CRM_SCRIPT_SIGNING": PASSPHRASE,
                                                      "CRM_SCRIPT_SIGNING_COMMAND": command,
                                                      "CRM_SCRIPT_PHI_RAD": repr(math.radians(20.0)),
                                                      "CRM_SCRIPT_MODE": "100"}, KEY)
    assert len(script) == 6 and script[0] == "vehicle custom_mode 101" and script[1] == f"signing {command} set", \
        out
    assert script[2].startswith("params 29 in ") and script[3].startswith("setpoint ack result 0 "), out
    assert script[4] == "mode ack result 0" and script[5] == "vehicle custom_mode 100", out
    c = r.counts
    assert c["fcu_gcs_out_rx"] > 3 and c["fcu_gcs_out_bad_signature"] == 0 and c["fcu_gcs_out_replay"] == 0
    if command == "setup":
        assert c["fcu_gcs_out_unsigned"] >= 1, c        # at least the SETUP_SIGNING, refused
    phi_end = math.degrees(r.traces["phi"][-1])
    assert abs(r.traces["phi_cmd"][-1] - math.radians(20.0)) < 1e-6 and abs(phi_end - 20.0) < abs(phi_end - 45.0)


def test_mavproxy_without_the_key_sees_the_vehicle_but_its_commands_are_refused_and_counted(b, d, tmp_path):
    r, script, out = _mavproxy_run(b, tmp_path, 5.0, {"CRM_SCRIPT_UNSIGNED": "1",
                                                      "CRM_SCRIPT_PHI_RAD": repr(math.radians(20.0)),
                                                      "CRM_SCRIPT_MODE": "100"}, KEY)
    assert script[:2] == ["vehicle custom_mode 101", "commands sent"], out
    assert not [s for s in script if s.startswith("got ")], out      # no answer to any of them
    c = r.counts
    assert c["fcu_gcs_out_rx"] == 0 and c["fcu_gcs_out_unsigned"] >= 3, c   # heartbeats, fetch, set-point, mode
    assert c["fcu_gcs_out_tx"] > 100                                         # its telemetry went out
    # nothing of its commands flown: every command the FCU announced came from link 0, the mode stayed adaptive
    mav = d.MAVLink(None)
    msgs = [m for _, p in _tlog_packets(r.out_dir / "ground.tlog") for m in mav.parse_buffer(p) or []]
    cmds = [m for m in msgs if m.get_type() == "CRM_COMMAND"]
    assert cmds and {m.link for m in cmds} == {0}
    assert {m.custom_mode for m in msgs if m.get_type() == "HEARTBEAT"} == {101}
    assert r.traces["phi_cmd"][-1] == pytest.approx(math.radians(45.0), abs=1e-6)


def test_a_keyed_link_takes_an_unsigned_radio_status_and_refuses_a_17th_stream(b, d):
    """ArduPilot's exception: a radio's RADIO_STATUS, unsigned, is taken (and not acted on). Each link tracks
    16 streams (sysid, compid, link id); a message of a 17th cannot have its time stamp checked: refused,
    counted with the replays."""
    fcu = _fcu(b, key1=KEY)
    _step(fcu, 0)
    fcu.gcs_rx(_pack(_signer(d, None), d.MAVLink_radio_status_message(200, 190, 50, 10, 5, 0, 0)), 1)
    c = fcu.counters()
    assert (c["gcs_out_rx"], c["gcs_out_unsigned"]) == (1, 0)
    stamp = 10**9
    hb = d.MAVLink_heartbeat_message(6, 8, 0, 0, 0, 3)
    for compid in range(100, 116):                                   # 16 streams: all taken
        fcu.gcs_rx(_pack(_signer(d, KEY, compid=compid, timestamp=stamp), hb), 1)
    assert fcu.counters()["gcs_out_rx"] == 17
    fcu.gcs_rx(_pack(_signer(d, KEY, compid=116, timestamp=stamp + 5), hb), 1)
    c = fcu.counters()
    assert (c["gcs_out_rx"], c["gcs_out_replay"], c["gcs_out_bad_signature"]) == (17, 1, 0)
    # a stream already known goes on being taken
    fcu.gcs_rx(_pack(_signer(d, KEY, compid=100, timestamp=stamp + 9), hb), 1)
    assert fcu.counters()["gcs_out_rx"] == 18


def test_crmgen_sil_run_signing_key_takes_a_mavproxy_passphrase_file(b, d, tmp_path, monkeypatch):
    """`crmgen sil run --signing-key FILE` (in this process, on the tests' build): the passphrase file keys both
    ground links; every packet of ground.tlog verifies with SHA-256 of the passphrase."""
    from generator import cli
    from sil import cli as sil_cli

    monkeypatch.setattr(sil_cli, "_build", lambda args: b)
    f = tmp_path / "passphrase"
    f.write_text(PASSPHRASE + "\n")
    rc = cli.main(["sil", "run", str(SCENARIOS / "c_uncertain_adaptive.toml"), "--duration", "0.3",
                   "--signing-key", str(f), "--out", str(tmp_path / "out")])
    assert rc == 0
    pk = _tlog_packets(tmp_path / "out" / "c_uncertain_adaptive" / "ground.tlog")
    assert len(pk) > 20 and all(_sig_ok(p, KEY) for _, p in pk)
    counts = json.loads((tmp_path / "out" / "c_uncertain_adaptive" / "run.json").read_text())["counts"]
    sent = [sp for sp in scenario.load(SCENARIOS / "c_uncertain_adaptive.toml").setpoints if sp.t_s <= 0.3]
    assert counts["fcu_gcs_rx"] == len(sent) > 0 and counts["fcu_gcs_unsigned"] == 0
