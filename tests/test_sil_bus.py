"""The CAN side: the DBC's checksum in Python and C against the CRC-8/SAE-J1850 standard, the C FCU's frame
checks and counters, and the C codec (cantools generate_c_source) against the Python one (cantools)."""

import math
import random

import pytest

from sil import bus
from sil.build import SIGNALS
from sil.fcu_lib import RX, Fcu
from sil_support import built


@pytest.fixture(scope="module")
def fcu():
    f = Fcu(built().lib)
    f.init([7.8, 0.0, 0.0], {}, [30.0] * 3, 0.0, 0.0, False)
    return f


def _crc8_reference(data: bytes) -> int:
    """Bit-by-bit CRC-8/SAE-J1850: poly 0x1D, init 0xFF, no reflection, xorout 0xFF."""
    crc = 0xFF
    for byte in data:
        crc ^= byte
        for _ in range(8):
            crc = ((crc << 1) ^ 0x1D) & 0xFF if crc & 0x80 else (crc << 1) & 0xFF
    return crc ^ 0xFF


def test_reference_crc_has_the_catalogued_check_value():
    assert _crc8_reference(b"123456789") == 0x4B   # reveng catalogue, CRC-8/SAE-J1850


def test_python_and_c_checksums_agree_with_the_standard_crc():
    rng = random.Random(5)
    lib = Fcu(built().lib).lib
    for _ in range(500):
        fid = rng.randrange(0x800)
        data = bytes(rng.randrange(256) for _ in range(8))
        want = _crc8_reference(bytes([fid & 0xFF, fid >> 8]) + data[:7])
        assert bus.crc8(fid, data) == want
        assert lib.fcu_crc8(fid, data) == want


def _frame(db, name, values, counter):
    fr = bus._Framer(db.get_message_by_name(name))
    fr.counter = counter
    return fr.id, bytes(fr.encode(values))


def test_fcu_rejects_bad_frames_and_counts_each_reason(fcu):
    db = bus.load_dbc()
    before = fcu.counters()
    fid, good = _frame(db, "IMU_RATES", {"P": 0.1, "Q": 0.0, "R": 0.0}, counter=3)
    assert fcu.can_rx(fid, good) == RX["FCU_RX_OK"]
    assert fcu.can_rx(fid, good) == RX["FCU_RX_REPEATED"]   # same counter again: stale data
    bad_crc = bytearray(good)
    bad_crc[0] ^= 0x01
    assert fcu.can_rx(fid, bytes(bad_crc)) == RX["FCU_RX_BAD_CRC"]
    assert fcu.can_rx(fid, good[:7]) == RX["FCU_RX_BAD_LEN"]
    assert fcu.can_rx(0x7FF, good) == RX["FCU_RX_BAD_ID"]
    _, skipped = _frame(db, "IMU_RATES", {"P": 0.1, "Q": 0.0, "R": 0.0}, counter=9)
    assert fcu.can_rx(fid, skipped) == RX["FCU_RX_OK"]      # a jump is accepted but counted
    after = fcu.counters()
    d = {k: after[k] - before[k] for k in after}
    assert (d["can_repeated"], d["can_bad_crc"], d["can_bad_len"], d["can_bad_id"]) == (1, 1, 1, 1)
    assert d["can_rejected"] == 4 and d["can_rx"] == 2 and d["can_skipped"] == 1


def test_c_codec_decodes_what_python_cantools_encodes_to_half_a_bit(fcu):
    db = bus.load_dbc()
    rng = random.Random(11)
    counters = {}
    for n in range(50):
        sample = {"p": rng.uniform(-3, 3), "q": rng.uniform(-1, 1), "r": rng.uniform(-1, 1),
                  "phi": rng.uniform(-3.1, 3.1), "theta": rng.uniform(-1, 1), "psi": rng.uniform(-3.1, 3.1),
                  "ax": rng.uniform(-300, 300), "ay": rng.uniform(-300, 300), "az": rng.uniform(-300, 300),
                  "alpha": rng.uniform(-0.5, 0.5), "beta": rng.uniform(-0.5, 0.5), "mach": rng.uniform(0, 8)}
        for name, sig in (*bus.SENSOR_FRAMES.items(), ("IMU_TIME", None)):
            # one sample period apart: the FCU refuses a sample whose stamp does not advance (time_stale)
            values = {"TIME_US": 2500 * n, "VALID": 15} if sig is None else {k: sample[v] for k, v in sig.items()}
            c = counters.get(name, 0)
            counters[name] = (c + 1) & 15
            fid, data = _frame(db, name, values, c)
            rc = fcu.can_rx(fid, data)
            assert rc == (1 if name == "IMU_TIME" else 0)
        for fid, data in fcu.can_tx():
            assert len(data) == 8 and bus.crc8(fid, data) == data[7]
        got = list(fcu.status().sig)
        for i, s in enumerate(SIGNALS):
            msg, sig_name = next((m, k) for m, sg in bus.SENSOR_FRAMES.items() for k, v in sg.items() if v == s)
            scale = db.get_message_by_name(msg).get_signal_by_name(sig_name).scale
            assert abs(got[i] - sample[s]) <= 0.5 * scale * (1 + 1e-3) + 4e-7 * abs(sample[s]), s
    assert fcu.counters()["can_tx_dropped"] == 0


def test_fcu_refuses_to_start_on_a_trim_outside_the_declared_ranges():
    from generator.errors import CrmgenError

    f = Fcu(built().lib)
    with pytest.raises(CrmgenError, match="refused the trim"):
        f.init([45.0, 0.0, 0.0], {}, [30.0] * 3, 0.0, 0.0, False)
    assert f.counters()["trim_refused"] == 1
    f.init([7.8, 0.0, 0.0], {}, [30.0] * 3, 0.0, 0.0, False)
    assert f.counters()["trim_refused"] == 0


def test_a_sample_flagged_invalid_is_stepped_as_missing_and_the_flight_code_counts_it(fcu):
    db = bus.load_dbc()
    fcu.init([7.8, 0.0, 0.0], {}, [30.0] * 3, 0.0, 0.0, False)
    for k, valid in enumerate((0b11, 0b01, 0b11)):          # the middle set: attitude flagged invalid
        for name, values in (("IMU_RATES", {"P": 0.0, "Q": 0.0, "R": 0.0}),
                             ("IMU_ATT", {"PHI": 0.1, "THETA": 0.0, "PSI": 0.0}),
                             ("IMU_TIME", {"TIME_US": 2500 * k, "VALID": valid})):
            fid, data = _frame(db, name, values, counter=k)
            fcu.can_rx(fid, data)
        list(fcu.can_tx())
        if k == 1:
            assert math.isnan(fcu.status().sig[SIGNALS.index("phi")])
    c = fcu.counters()
    assert c["steps"] == 3 and c["stale"] == 1 and c["faults_lat"] == 1 and c["faults_lon"] == 0
    assert all(math.isfinite(u) and abs(u) <= 30.0 for u in fcu.status().u_cmd_deg)
