"""Lockstep runs of the real generated flight code: repeatable to the byte, nothing lost, logs readable by
python-can and pymavlink, divergence stops the run, and the two transports agree within their encodings."""

import dataclasses
import json
import math

import can
import numpy as np
import pytest

from sil import bus, report, runner, scenario
from sil_support import SCENARIOS, built

FLIGHT_S = 2.0
RAD = math.pi / 180.0


@pytest.fixture(scope="module")
def fcu_build():
    return built()


@pytest.fixture(scope="module")
def adaptive():
    return scenario.load(SCENARIOS / "c_uncertain_adaptive.toml")


@pytest.fixture(scope="module")
def twice(fcu_build, adaptive, tmp_path_factory):
    """Scenario (c), flown twice in-process."""
    return [runner.run(adaptive, fcu_build, tmp_path_factory.mktemp(f"run{i}"), duration_s=FLIGHT_S)
            for i in range(2)]


@pytest.fixture(scope="module")
def separate(fcu_build, adaptive, tmp_path_factory):
    return [runner.run(adaptive, fcu_build, tmp_path_factory.mktemp(f"proc{i}"), mode="process",
                       duration_s=FLIGHT_S) for i in range(2)]


def test_repeated_runs_write_identical_logs_and_traces(twice):
    a, b = twice
    for name in ("can.blf", "ground.tlog"):
        assert (a.out_dir / name).read_bytes() == (b.out_dir / name).read_bytes(), name
    for k in a.traces:
        np.testing.assert_array_equal(a.traces[k], b.traces[k], err_msg=k)


def test_separate_process_runs_are_repeatable_too(separate):
    a, b = separate
    for name in ("hil.tlog", "ground.tlog"):
        assert (a.out_dir / name).read_bytes() == (b.out_dir / name).read_bytes(), name


def test_every_frame_and_message_is_counted_on_both_sides_and_none_is_lost(twice, fcu_build):
    r = twice[0]
    c = r.counts
    ticks = int(round(FLIGHT_S * fcu_build.manifest["rate_hz"]))
    assert c["fcu_steps"] == ticks
    assert c["can_frames_on_wire"] == c["can_frames_sent"]
    assert c["can_fcu_received"] == c["can_fcu_accepted"] == c["can_plant_sent"]
    assert c["can_servo_received"] == c["can_fcu_sent"] == 3 * ticks
    assert c["can_frames_rejected"] == 0 and c["can_counter_skips"] == 0 and c["can_fcu_tx_dropped"] == 0
    assert c["fcu_stale"] == 0 and c["fcu_faults_lon"] == 0 and c["fcu_faults_lat"] == 0
    assert c["gcs_sent"] == c["fcu_gcs_rx"] == len(r.scenario.setpoints)
    assert c["gcs_received"] == c["fcu_gcs_tx"] and c["fcu_gcs_dropped"] == 0 and c["gcs_bad"] == 0


def test_separate_process_counts_match_on_both_ends_of_the_hil_link(separate, fcu_build):
    c = separate[0].counts
    ticks = int(round(FLIGHT_S * fcu_build.manifest["rate_hz"]))
    assert c["fcu_steps"] == ticks
    assert c["hil_sent"] == c["fcu_hil_rx"] == 2 * ticks + 1      # two messages a tick + the status request
    assert c["hil_received"] == c["fcu_hil_tx"] == ticks + 1
    assert c["gcs_received"] == c["fcu_gcs_tx"] and c["gcs_sent"] == c["fcu_gcs_rx"]


def test_can_log_reads_back_with_python_can_in_simulation_time(twice, fcu_build):
    r = twice[0]
    db = bus.load_dbc()
    period = 1.0 / fcu_build.manifest["rate_hz"]
    msgs = list(can.LogReader(str(r.out_dir / "can.blf")))
    assert len(msgs) == r.counts["can_frames_sent"]
    ticks = [m.timestamp / period for m in msgs]
    assert all(abs(t - round(t)) < 1e-3 for t in ticks)            # stamped on the tick grid, not wall time
    assert msgs[-1].timestamp == pytest.approx(FLIGHT_S - period, abs=1e-6)
    names = {db.get_message_by_frame_id(m.arbitration_id).name for m in msgs}
    assert {"IMU_RATES", "IMU_ATT", "IMU_TIME", "SRV_CMD_ELEV", "SRV_FB_RUD"} <= names
    last_time = [m for m in msgs if m.arbitration_id == 0x10F][-1]
    assert db.decode_message(0x10F, last_time.data)["TIME_US"] == round((FLIGHT_S - period) * 1e6)


def test_tlog_reads_back_with_pymavlink_mavutil(twice):
    from pymavlink import mavutil

    r = twice[0]
    mlog = mavutil.mavlink_connection(str(r.out_dir / "ground.tlog"), dialect="crmgen")
    types, stamps = {}, []
    while (m := mlog.recv_match()) is not None:
        types[m.get_type()] = types.get(m.get_type(), 0) + 1
        stamps.append(m._timestamp)
    assert sum(types.values()) == r.counts["gcs_sent"] + r.counts["gcs_received"]
    for t in ("HEARTBEAT", "ATTITUDE", "CRM_SURFACES", "CRM_ADAPT", "CRM_STATUS", "CRM_SETPOINT",
              "CRM_SETPOINT_ACK"):
        assert types.get(t, 0) > 0, t
    assert stamps == sorted(stamps) and 0.0 <= stamps[0] and stamps[-1] <= FLIGHT_S + 1e-9


def test_adaptation_runs_only_when_the_scenario_enables_it(twice, fcu_build, tmp_path):
    assert twice[0].telemetry["theta_norm_lat"][-1] > 0.0
    base = scenario.load(SCENARIOS / "b_uncertain_baseline.toml")
    r = runner.run(base, fcu_build, tmp_path, duration_s=1.0)
    assert np.all(r.telemetry["theta_norm_lon"] == 0.0) and np.all(r.telemetry["theta_norm_lat"] == 0.0)


def test_leaving_the_scenario_envelope_stops_the_run_there(fcu_build, adaptive, tmp_path):
    tight = dataclasses.replace(adaptive, abs_beta_deg=0.05)
    r = runner.run(tight, fcu_build, tmp_path, duration_s=FLIGHT_S)
    assert r.diverged and "beta" in r.reason
    beta = np.abs(r.traces["beta"]) / RAD
    assert beta[-1] > 0.05 and np.all(beta[:-1] <= 0.05)             # stopped at the first sample outside
    assert 0.5 < r.t_end_s < FLIGHT_S
    m = report.write(r)
    assert m["diverged"] is True and m["settle_time_s"] is None
    ticks = int(round(r.t_end_s * fcu_build.manifest["rate_hz"]))
    assert r.counts["fcu_steps"] == ticks                              # nothing flown past the stop
    assert len(list(can.LogReader(str(tmp_path / "can.blf")))) == r.counts["can_frames_sent"]


# In-process the FCU sees rates and angles rounded to 1e-4 rad(/s) on CAN (<= 5e-5 per sample) and the servos
# commands rounded to 0.001 deg (<= 5e-4 deg); over MAVLink HIL both are float32 (about 1e-7 relative).
# Fed through the closed loop these per-sample differences stay small: over 2 s of scenario (c), with the
# adaptive laws running, we require phi within 0.02 deg (4 LSB of IMU_ATT), q within 0.05 deg/s and every
# surface within 0.2 deg (200 LSB of the command, the loop's gain from a 5e-5 rad/s rate error to the
# elevator being of order 1e3 deg per rad/s). Measured: about 0.001 deg, 0.005 deg/s and 0.04 deg.
BOUND = {"phi": 0.02 * RAD, "q": 0.05 * RAD, "beta": 0.02 * RAD, "pos_elev": 0.2, "pos_ail": 0.2, "pos_rud": 0.2}


def test_in_process_and_separate_process_agree_within_the_encoding_bound(twice, separate):
    a, b = twice[0], separate[0]
    assert a.t_end_s == b.t_end_s and not a.diverged and not b.diverged
    diffs = {k: float(np.max(np.abs(a.traces[k] - b.traces[k]))) for k in BOUND}
    for k, bound in BOUND.items():
        assert diffs[k] <= bound, (k, diffs[k], bound)
    # and they are not the same run: the encodings do differ
    assert diffs["pos_elev"] > 0.0


def test_metrics_file_has_exactly_the_keys_of_the_issue(twice):
    m = report.write(twice[0])
    on_disk = json.loads((twice[0].out_dir / "metrics.json").read_text())
    assert tuple(on_disk) == report.METRIC_KEYS == tuple(m)
    assert on_disk["scenario"] == "c_uncertain_adaptive" and on_disk["diverged"] is False
    assert on_disk["can_frames_rejected"] == 0 and on_disk["mavlink_msgs"] > 0
    assert (twice[0].out_dir / "response.png").stat().st_size > 10_000


def test_a_run_paced_to_real_time_writes_the_same_logs_as_a_run_at_full_speed(fcu_build, adaptive, tmp_path):
    fast = runner.run(adaptive, fcu_build, tmp_path / "fast", duration_s=0.6)
    slow = runner.run(adaptive, fcu_build, tmp_path / "slow", duration_s=0.6, pace=1.0)
    assert slow.wall_s >= 0.55          # paced: never faster than the flight (no upper bound: the machine may be busy)
    for name in ("can.blf", "ground.tlog"):
        assert (fast.out_dir / name).read_bytes() == (slow.out_dir / name).read_bytes(), name


def test_crmgen_sil_run_writes_metrics_plots_and_summary(fcu_build, tmp_path):
    import subprocess
    import sys

    from sil_support import ROOT

    proc = subprocess.run([sys.executable, "-m", "generator.cli", "sil", "run",
                           str(SCENARIOS / "a_nominal_baseline.toml"), "--gen", str(fcu_build.gen),
                           "--out", str(tmp_path), "--duration", "1.0"], capture_output=True, text=True, cwd=ROOT)
    assert proc.returncode == 0, proc.stderr
    assert "a_nominal_baseline: flew 1.00 s" in proc.stdout
    m = json.loads((tmp_path / "a_nominal_baseline" / "metrics.json").read_text())
    assert tuple(m) == report.METRIC_KEYS and m["t_end_s"] == 1.0
    assert (tmp_path / "a_nominal_baseline" / "response.png").exists()
    assert "| phi_rmse_deg |" in (tmp_path / "summary.md").read_text()


def test_one_core_changes_the_speed_of_a_separate_process_run_not_its_logs(fcu_build, adaptive, tmp_path):
    import subprocess
    import sys

    from sil_support import ROOT

    proc = subprocess.run([sys.executable, "-m", "generator.cli", "sil", "run", str(adaptive.path), "--gen",
                           str(fcu_build.gen), "--out", str(tmp_path / "pinned"), "--duration", "0.5", "--mode",
                           "process", "--one-core"], capture_output=True, text=True, cwd=ROOT)
    assert proc.returncode == 0, proc.stderr
    free = runner.run(adaptive, fcu_build, tmp_path / "free", mode="process", duration_s=0.5)
    pinned = tmp_path / "pinned" / "process" / adaptive.name
    for name in ("hil.tlog", "ground.tlog"):
        assert (pinned / name).read_bytes() == (free.out_dir / name).read_bytes(), name


def test_an_outside_ground_station_gets_every_telemetry_packet(fcu_build, adaptive, tmp_path):
    import socket

    gcs = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    gcs.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 1 << 20)
    gcs.bind(("127.0.0.1", 0))
    gcs.settimeout(2.0)
    r = runner.run(adaptive, fcu_build, tmp_path, duration_s=0.5, gcs_mirror=gcs.getsockname())
    got = []
    while len(got) < r.counts["fcu_gcs_out_tx"]:
        got.append(gcs.recv(65535))
    gcs.settimeout(0.2)
    with pytest.raises(TimeoutError):   # and nothing more
        gcs.recv(65535)
    gcs.close()
    from sil.ground import load_dialect

    mav = load_dialect(fcu_build.pymav).MAVLink(None)
    types = {m.get_type() for d in got for m in (mav.parse_buffer(d) or [])}
    assert {"HEARTBEAT", "ATTITUDE", "CRM_ADAPT", "CRM_SURFACES", "CRM_STATUS"} <= types


def test_the_ground_link_refuses_anything_but_loopback():
    from sil.ground import LinkError, loopback_address

    assert loopback_address("udpout:127.0.0.1:14550", "x") == ("127.0.0.1", 14550)
    for bad in ("10.0.0.1:14550", "224.0.0.1:5000", "127.0.0.1:99999", "127.0.0.1"):
        with pytest.raises(LinkError):
            loopback_address(bad, "--gcs-mirror")


def test_with_can_resolution_on_the_hil_link_the_mode_difference_collapses(twice, separate, fcu_build, adaptive,
                                                                           tmp_path):
    """The encodings are what separates the modes: give the HIL values CAN's resolutions and the difference
    shrinks in every channel (measured 5x on aileron and rudder to 200x on the elevator). What is left: values
    within float32 rounding of a half-LSB tie that C's roundf and the simulator's round resolve differently
    (one 0.001 deg command step), and float32 rounding of the quaternion and atan2f path."""
    q = runner.run(adaptive, fcu_build, tmp_path, mode="process", duration_s=FLIGHT_S, hil_quantise_like_can=True)
    a = twice[0]
    plain = {k: float(np.max(np.abs(a.traces[k] - separate[0].traces[k]))) for k in BOUND}
    quant = {k: float(np.max(np.abs(a.traces[k] - q.traces[k]))) for k in BOUND}
    for k in BOUND:
        assert quant[k] <= plain[k] / 4.0, (k, quant[k], plain[k])
    assert quant["pos_elev"] <= plain["pos_elev"] / 50.0


def test_fcu_executable_flies_clean_under_address_and_undefined_behaviour_sanitizers(fcu_build, adaptive,
                                                                                    tmp_path):
    """The C application layer, codecs and generated controllers, built with ASan and UBSan (abort on the
    first finding), fly a second of scenario (c) in separate-process mode to the end."""
    from sil import build

    from sil_support import OUT

    b = build.build(fcu_build.gen, OUT / "fcu" / "float32-sanitize", sanitize=True)
    r = runner.run(adaptive, b, tmp_path, mode="process", duration_s=1.0)
    assert not r.diverged and r.counts["fcu_steps"] == int(round(1.0 * b.manifest["rate_hz"]))


def test_fixed_point_flight_code_flies_the_scenario_like_the_float32_code(twice, adaptive, tmp_path):
    """The same 2 s of scenario (c) with the fixed-point back-end. Both see the same CAN-quantised sensors;
    they differ by float32 against Q-format rounding inside the controllers (the generator reports about
    1e-4 deg on the design plant), amplified by the closed loop and the adaptive laws. Measured: phi 6e-6 rad,
    elevator 0.017 deg, Theta_lat norm within 0.3 %."""
    from sil_support import built as built_numeric

    r = runner.run(adaptive, built_numeric("fixed"), tmp_path, duration_s=FLIGHT_S)
    f = twice[0]
    assert r.numeric == "fixed" and not r.diverged and r.counts["can_frames_rejected"] == 0
    assert np.max(np.abs(r.traces["phi"] - f.traces["phi"])) <= 0.01 * RAD
    for k in ("pos_elev", "pos_ail", "pos_rud"):
        assert np.max(np.abs(r.traces[k] - f.traces[k])) <= 0.1, k
    th_f, th_x = f.telemetry["theta_norm_lat"][-1], r.telemetry["theta_norm_lat"][-1]
    assert th_x == pytest.approx(th_f, rel=0.02) and th_x > 0.0


def test_a_scenario_the_plant_cannot_trim_is_a_one_line_error_naming_the_file(fcu_build, adaptive, tmp_path):
    from sil.scenario import ScenarioError

    with pytest.raises(ScenarioError) as exc:
        runner.run(dataclasses.replace(adaptive, cg_shift_ft=4.0), fcu_build, tmp_path, duration_s=0.1)
    msg = str(exc.value)
    assert msg.startswith(f"{adaptive.path}: plant: trim") and "beyond its" in msg and "\n" not in msg


def test_logs_open_in_the_usual_command_line_tools(twice, tmp_path):
    """mavlogdump (pymavlink) prints the ground link with the common dialect; python-can's logconvert turns the
    BLF into ASC with the same frames."""
    import subprocess
    import sys
    from pathlib import Path

    r = twice[0]
    dump = Path(sys.executable).with_name("mavlogdump.py")
    proc = subprocess.run([sys.executable, str(dump), "--types", "ATTITUDE", str(r.out_dir / "ground.tlog")],
                          capture_output=True, text=True, timeout=120)
    lines = [ln for ln in proc.stdout.splitlines() if "ATTITUDE" in ln]
    assert proc.returncode == 0 and len(lines) == int(FLIGHT_S * 50)          # 50 Hz telemetry
    assert lines[0].startswith("1970-01-01 00:00:00.00") and "time_boot_ms : 0" in lines[0]
    asc = tmp_path / "can.asc"
    proc = subprocess.run([sys.executable, "-m", "can.logconvert", str(r.out_dir / "can.blf"), str(asc)],
                          capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr
    assert len(list(can.LogReader(str(asc)))) == r.counts["can_frames_sent"]
