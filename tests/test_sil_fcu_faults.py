"""The FCU's fault detection (verify/FINDINGS.md, rows 8-12): the sample-period watchdog, the time-stamp check,
ground-link parse errors, the surface monitor, and every counter in CRM_STATUS; and no false alarm in a clean
flight. The FCU library is driven directly through cffi (exact counts), and short SIL runs close the loop."""

import math
from pathlib import Path

import pytest

from sil import bus, faults, runner
from sil import scenario as scen
from sil.build import SIGNALS
from sil.fcu_lib import (FLAG_SAMPLE_LATE, FLAG_SENSOR_LOST, FLAG_SURF_AIL, FLAG_SURF_ELEV, FLAG_SURF_RUD,
                         Fcu, _ffi)
from sil.ground import load_dialect
from sil_support import SCENARIOS, built

ROOT = Path(__file__).resolve().parents[1]
FAULTS = ROOT / "scenarios" / "faults"
PERIOD_US = 2500
LIMIT_DEG = 30.0
TRIM_DEG = [7.8, 0.0, 0.0]
MAV_STATE_CRITICAL = 5   # common.xml MAV_STATE
NEW_FLAGS = FLAG_SENSOR_LOST | FLAG_SURF_ELEV | FLAG_SURF_AIL | FLAG_SURF_RUD | FLAG_SAMPLE_LATE
NEW_COUNTERS = ("gcs_parse_errors", "time_stale", "time_gap", "sample_missed", "sample_late", "sensor_lost",
                "surf_fault_elev", "surf_fault_ail", "surf_fault_rud")


@pytest.fixture(scope="module", params=["float32", "fixed"])
def b(request):
    return built(request.param)


@pytest.fixture(scope="module")
def mav(b):
    d = load_dialect(b.pymav)
    m = d.MAVLink(None, srcSystem=255, srcComponent=190)
    m.robust_parsing = True
    return m


class Bench:
    """The FCU on the bench: sample sets as CAN frames with good counters and checksums, the scheduler's tick,
    servo feedback, and the ground-link messages it queued, decoded."""

    def __init__(self, lib_path, mav):
        self.fcu = Fcu(lib_path)
        self.fcu.init(TRIM_DEG, {}, [LIMIT_DEG] * 3, 0.0, 0.0, True)
        self.db = bus.load_dbc()
        self.framers = {}
        self.mav = mav

    def frame(self, name, values):
        fr = self.framers.setdefault(name, bus._Framer(self.db.get_message_by_name(name)))
        return fr.id, bytes(fr.encode(values))

    def sample(self, t_us, roll_rate=0.0):
        """One sample set (rates, attitude, time); returns what fcu_can_rx answered on IMU_TIME."""
        self.fcu.can_rx(*self.frame("IMU_RATES", {"P": roll_rate, "Q": 0.0, "R": 0.0}))
        self.fcu.can_rx(*self.frame("IMU_ATT", {"PHI": 0.0, "THETA": 0.0, "PSI": 0.0}))
        valid = bus.VALID_BITS["IMU_RATES"] | bus.VALID_BITS["IMU_ATT"]
        rc = self.fcu.can_rx(*self.frame("IMU_TIME", {"TIME_US": t_us & 0xFFFFFFFF, "VALID": valid}))
        list(self.fcu.can_tx())
        return rc

    def feedback(self, surface_tag, pos_deg):
        self.fcu.can_rx(*self.frame(f"SRV_FB_{surface_tag}", {"POS": pos_deg, "RATE": 0.0, "AT_LIMIT": 0}))

    def ground(self):
        out = []
        for buf in self.fcu.gcs_tx():
            out += [m for m in self.mav.parse_buffer(buf) or [] if m.get_type() != "BAD_DATA"]
        return out

    def commands_ok(self):
        u = list(self.fcu.status().u_cmd_deg)
        return all(math.isfinite(v) and abs(v) <= LIMIT_DEG for v in u)


@pytest.fixture
def bench(b, mav):
    return Bench(b.lib, mav)


def _statuses(msgs):
    return [m for m in msgs if m.get_type() == "CRM_STATUS"]


# ---- item 8: total dropout --------------------------------------------------------------------------------

def test_watchdog_counts_every_missed_period_and_declares_sensor_loss_after_four(bench):
    for k in range(10):
        assert bench.sample(k * PERIOD_US) == Fcu.STEPPED
        bench.fcu.tick(k * PERIOD_US)
    bench.ground()
    held = list(bench.fcu.status().u_cmd_deg)
    steps = bench.fcu.counters()["steps"]
    for k in range(10, 10 + 12):                 # no frame at all for 12 periods; the scheduler still ticks
        bench.fcu.tick(k * PERIOD_US)
        st = bench.fcu.status()
        lost = bool(st.flags & FLAG_SENSOR_LOST)
        assert lost == (k - 9 >= 4), k           # declared at the 4th missed period
        if k == 13:
            msgs = bench.ground()                # told at once: HEARTBEAT critical and CRM_STATUS
            hb = [m for m in msgs if m.get_type() == "HEARTBEAT"]
            assert hb and hb[0].system_status == MAV_STATE_CRITICAL
            s = _statuses(msgs)
            assert s and s[-1].flags & FLAG_SENSOR_LOST and s[-1].sample_missed == 4 and s[-1].sensor_lost == 1
    c = bench.fcu.counters()
    assert c["sample_missed"] == 12 and c["sensor_lost"] == 1
    assert c["steps"] == steps                   # no step: the servos hold the last command, Theta does not move
    assert list(bench.fcu.status().u_cmd_deg) == held and bench.commands_ok()
    # the sensors come back: the flag clears, the jump in the time stamps is counted as skipped periods
    assert bench.sample(22 * PERIOD_US) == Fcu.STEPPED
    bench.fcu.tick(22 * PERIOD_US)
    c = bench.fcu.counters()
    assert not bench.fcu.status().flags & FLAG_SENSOR_LOST
    assert c["time_gap"] == 12 and c["sample_missed"] == 12 and c["sensor_lost"] == 1
    assert _statuses(bench.ground())[-1].flags & FLAG_SENSOR_LOST == 0


def test_total_dropout_in_the_sil_is_counted_and_declared_with_finite_commands(b, tmp_path):
    # f03: every frame, IMU_TIME included, lost over [2.0, 2.1) s: 40 periods at 400 Hz
    fs = faults.load(FAULTS / "f03_total_dropout.toml")
    r = faults.run(fs, b, tmp_path, duration_s=3.0)
    c = Fcu(b.lib).counters()                   # one FCU per process: the flight's final state
    assert c["sample_missed"] == 40 and c["time_gap"] == 40 and c["sensor_lost"] == 1
    assert r.nonfinite_cmd == 0 and r.limit_violations == 0 and not r.diverged and r.logs_complete
    from pymavlink import mavutil
    log = mavutil.mavlink_connection(str(tmp_path / "ground.tlog"), dialect="crmgen")
    lost = []
    while (m := log.recv_match(type="CRM_STATUS")) is not None:
        if m.flags & FLAG_SENSOR_LOST:
            lost.append(m.time_boot_ms)
    # declared in telemetry at the 4th missed period (the samples of 2000, 2002.5, 2005, 2007.5 ms), cleared
    # by the first sample after the dropout (2100 ms)
    assert lost[0] == 2007 and lost[-1] < 2100


# ---- item 9: time stamps ----------------------------------------------------------------------------------

def test_a_sample_whose_time_stamp_does_not_advance_by_one_period_is_refused_and_counted(bench):
    for k in range(4):
        assert bench.sample(k * PERIOD_US) == Fcu.STEPPED
    steps = bench.fcu.counters()["steps"]
    assert bench.sample(3 * PERIOD_US) == 0                 # repeated
    assert bench.sample(1 * PERIOD_US) == 0                 # older
    assert bench.sample(3 * PERIOD_US + 1000) == 0          # less than one period later
    c = bench.fcu.counters()
    assert c["time_stale"] == 3 and c["steps"] == steps and c["can_rejected"] == 0
    assert bench.sample(6 * PERIOD_US) == Fcu.STEPPED       # two periods skipped: stepped, counted
    assert bench.fcu.counters()["time_gap"] == 2
    # the HIL path checks the same
    sig = _ffi.new("float[]", [0.0] * len(SIGNALS))
    assert bench.fcu.lib.fcu_step_sample(6 * PERIOD_US, sig) == 0
    assert bench.fcu.lib.fcu_step_sample(7 * PERIOD_US, sig) == 1
    assert bench.fcu.counters()["time_stale"] == 4 and bench.commands_ok()


def test_imu_time_wraps_at_32_bits_without_a_false_stale(bench):
    t0 = (1 << 32) - 2 * PERIOD_US
    for k in range(5):                                      # the frame's TIME_US wraps between k = 1 and 2
        assert bench.sample(t0 + k * PERIOD_US) == Fcu.STEPPED
    c = bench.fcu.counters()
    assert c["time_stale"] == 0 and c["time_gap"] == 0
    assert bench.fcu.status().t_us == t0 + 4 * PERIOD_US


def test_a_late_sample_is_stepped_but_counted_against_the_schedulers_time(bench):
    for k in range(3):
        bench.sample(k * PERIOD_US)
        bench.fcu.tick(k * PERIOD_US)
    assert bench.fcu.counters()["sample_late"] == 0
    bench.sample(3 * PERIOD_US)
    bench.fcu.tick(5 * PERIOD_US)                           # the sample of t = 3 arrives in the tick of t = 5
    assert bench.fcu.counters()["sample_late"] == 1 and bench.fcu.status().flags & FLAG_SAMPLE_LATE


def test_jittered_samples_are_refused_when_stale_and_the_flight_stays_finite(b, tmp_path):
    fs = faults.load(FAULTS / "f13_sensor_jitter.toml")
    r = faults.run(fs, b, tmp_path, duration_s=3.0)
    c = Fcu(b.lib).counters()
    assert c["time_stale"] > 50 and c["time_gap"] > 0 and c["sample_late"] > 0
    assert r.nonfinite_cmd == 0 and r.limit_violations == 0 and r.theta_moved_on_fault == 0


# ---- item 10: ground-link garbage -------------------------------------------------------------------------

def test_ground_link_parse_errors_are_counted_when_they_happen(bench, mav):
    good = mav.crm_setpoint_encode(1, 0, 7, 0.1, 0.0, 1).pack(mav)
    bad = bytearray(good)
    bad[-1] ^= 0xFF
    assert bench.fcu.gcs_rx(bytes(bad)) == 0
    assert bench.fcu.counters()["gcs_parse_errors"] == 1    # not one byte later
    assert bench.fcu.gcs_rx(good) == 1                       # a good packet after it: parsed, no new error
    bench.fcu.gcs_rx(bytes([0xFD, 0x09, 0x80]) + good)      # incompatible flags: error, then resynchronised
    c = bench.fcu.counters()
    assert c["gcs_parse_errors"] == 2 and c["gcs_rx"] == 2
    bench.fcu.lib.fcu_gcs_send_status()
    assert _statuses(bench.ground())[-1].gcs_parse_errors == 2


def test_gcs_garbage_in_the_sil_shows_as_parse_errors_in_telemetry(b, tmp_path):
    fs = faults.load(FAULTS / "f14_gcs_garbage.toml")
    r = faults.run(fs, b, tmp_path, duration_s=3.0)
    c = Fcu(b.lib).counters()
    assert c["gcs_parse_errors"] > 0 and r.nonfinite_cmd == 0 and r.limit_violations == 0
    from pymavlink import mavutil
    log = mavutil.mavlink_connection(str(tmp_path / "ground.tlog"), dialect="crmgen")
    last = None
    while (m := log.recv_match(type="CRM_STATUS")) is not None:
        last = m
    assert last.gcs_parse_errors == c["gcs_parse_errors"]


# ---- item 11: surface monitor -----------------------------------------------------------------------------

def test_a_surface_off_its_command_for_three_feedback_samples_is_declared_and_cleared(bench):
    bench.sample(0)                                          # a command goes out: the monitor has a reference
    cmd = bench.fcu.status().u_cmd_deg[1]
    for _ in range(2):
        bench.feedback("AIL", cmd + 2.5)
    assert not bench.fcu.status().flags & FLAG_SURF_AIL
    bench.feedback("AIL", cmd + 1.9)                         # inside the 2 deg band: the run of samples restarts
    bench.feedback("AIL", cmd + 2.5)
    bench.feedback("AIL", cmd - 2.5)
    assert not bench.fcu.status().flags & FLAG_SURF_AIL
    bench.ground()
    bench.feedback("AIL", cmd + 10.0)                        # third outside in a row
    st = bench.fcu.status()
    assert st.flags & FLAG_SURF_AIL and st.counters.surf_fault_ail == 1
    assert not st.flags & (FLAG_SURF_ELEV | FLAG_SURF_RUD)
    s = _statuses(bench.ground())
    assert s and s[-1].flags & FLAG_SURF_AIL and s[-1].surf_fault_ail == 1   # in telemetry at once
    for _ in range(3):
        bench.feedback("AIL", cmd)
    assert not bench.fcu.status().flags & FLAG_SURF_AIL and bench.fcu.counters()["surf_fault_ail"] == 1


def test_a_hard_over_aileron_in_the_sil_is_flagged_and_the_healthy_surfaces_are_not(b, tmp_path):
    fs = faults.load(FAULTS / "f17_aileron_stuck_hardover.toml")
    r = faults.run(fs, b, tmp_path, duration_s=2.5)
    c = Fcu(b.lib).counters()
    assert c["surf_fault_ail"] >= 1 and c["surf_fault_elev"] == 0 and c["surf_fault_rud"] == 0
    assert r.nonfinite_cmd == 0 and r.limit_violations == 0


# ---- item 12: every counter in CRM_STATUS -----------------------------------------------------------------

def test_crm_status_carries_every_counter_of_the_fcu_by_name(bench, mav):
    bench.sample(0)
    bench.sample(PERIOD_US)
    fid, good = bench.frame("IMU_RATES", {"P": 0.0, "Q": 0.0, "R": 0.0})
    bench.fcu.can_rx(fid, good)
    bench.fcu.can_rx(fid, good)                             # repeated counter
    bench.fcu.can_rx(0x7FF, good)                           # unknown id
    bench.fcu.can_rx(fid, good[:7])                         # wrong length
    bench.framers["IMU_RATES"].counter += 3
    bench.sample(2 * PERIOD_US)                             # counter skipped
    bench.fcu.gcs_rx(mav.crm_setpoint_encode(1, 0, 9, 10.0, 0.0, 1).pack(mav))   # refused set-point
    bench.ground()
    bench.fcu.lib.fcu_gcs_send_status()
    s = _statuses(bench.ground())[-1]
    c = bench.fcu.counters()
    assert c["can_repeated"] and c["can_bad_id"] and c["can_bad_len"] and c["can_skipped"] and c["gcs_bad_setpoint"]
    for name, value in c.items():
        if not name.startswith("gcs_out_"):   # ground link 1's: in its own CRM_STATUS, as gcs_* (test_sil_gcs.py)
            assert getattr(s, name) == value, name
    assert s.flags == bench.fcu.status().flags
    # the separate-process copy on the HIL link: the same fields
    buf = _ffi.new("uint8_t[]", 300)
    n = bench.fcu.lib.fcu_hil_status(buf, 300)
    h = [m for m in mav.parse_buffer(bytes(_ffi.buffer(buf, n))) if m.get_type() == "CRM_STATUS"][0]
    for name, value in c.items():
        if not name.startswith("gcs_out_"):
            assert getattr(h, name) == value, name


# ---- no false alarm ---------------------------------------------------------------------------------------

def _clean_flight_checks(statuses, counters):
    assert statuses
    for m in statuses:
        assert m.flags & NEW_FLAGS == 0, m
        for name in NEW_COUNTERS:
            assert getattr(m, name) == 0, (name, m)
    for name in NEW_COUNTERS:
        assert counters[name] == 0, name


def test_a_clean_flight_of_scenario_c_raises_no_new_flag_or_counter(b, tmp_path):
    sc = scen.load(SCENARIOS / "c_uncertain_adaptive.toml")
    res = runner.run(sc, b, tmp_path, duration_s=4.0)
    assert not res.diverged
    c = Fcu(b.lib).counters()
    assert c["steps"] == 1600
    from pymavlink import mavutil
    log = mavutil.mavlink_connection(str(tmp_path / "ground.tlog"), dialect="crmgen")
    statuses = []
    while (m := log.recv_match(type="CRM_STATUS")) is not None:
        statuses.append(m)
    _clean_flight_checks(statuses, c)


def test_a_clean_flight_in_separate_process_mode_raises_no_new_flag(b, tmp_path):
    sc = scen.load(SCENARIOS / "c_uncertain_adaptive.toml")
    res = runner.run(sc, b, tmp_path, mode="process", duration_s=2.0)
    assert not res.diverged and res.counts["fcu_steps"] == 800
    from pymavlink import mavutil
    log = mavutil.mavlink_connection(str(tmp_path / "ground.tlog"), dialect="crmgen")
    statuses = []
    while (m := log.recv_match(type="CRM_STATUS")) is not None:
        statuses.append(m)
    last = statuses[-1]
    _clean_flight_checks(statuses, {n: getattr(last, n) for n in NEW_COUNTERS})
