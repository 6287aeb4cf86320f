"""Every counter of the SIL's FCU saturates at UINT32_MAX instead of wrapping (sil/fcu/fcu.h, fcu_count_add).

tests/fcu_counters_driver.c drives each counter through the FCU's own code path (frames, samples, the
watchdog, the surface monitor, both ground links) from a start value: from 0 the events must reach every
counter the FCU counts (else the saturation check would prove nothing), from UINT32_MAX and UINT32_MAX - 1
each must end at UINT32_MAX (a wrapping counter ends near 0)."""

from __future__ import annotations

import subprocess

import pytest

from sil import build as silbuild
from sil.fcu_lib import _ffi
from sil_support import ROOT, built

U32_MAX = 2**32 - 1
# Values the FCU copies or is told, not counts it makes: the flight code's own fault counts, the axes that
# refused the trim (fcu_init), the HIL process's counts (fcu_hil_counted; fcu_main.c counts them with the
# same fcu_count_add) and the kernel's drop counts of the ground sockets (fcu_gcs_link_kernel_dropped).
NOT_COUNTED_HERE = {"faults_lon", "faults_lat", "trim_refused", "hil_rx", "hil_tx", "gcs_kernel_dropped",
                    "gcs_out_kernel_dropped"}


@pytest.fixture(scope="module")
def driver(tmp_path_factory):
    b = built("float32")
    exe = tmp_path_factory.mktemp("fcu_counters") / "fcu_counters_driver"
    cmd = ["gcc", *silbuild.CFLAGS, "-Wall", "-Wextra", "-Werror", "-I", str(silbuild.FCU_DIR), "-I", str(b.gen),
           "-isystem", str(b.out / "can"), "-isystem", str(b.out / "mavlink"),
           str(ROOT / "tests" / "fcu_counters_driver.c"), str(b.lib), f"-Wl,-rpath,{b.lib.parent}", "-lm",
           "-o", str(exe)]
    subprocess.run(cmd, check=True, capture_output=True, text=True)

    def run(start: int) -> dict[str, int]:
        out = subprocess.run([str(exe), str(start)], check=True, capture_output=True, text=True).stdout
        return {k: int(v) for k, v in (line.split() for line in out.splitlines())}

    return run


def test_driver_reports_every_counter_of_the_status(driver):
    fields = [k for k, _ in _ffi.typeof("fcu_counters_t").fields]
    assert list(driver(0)) == fields


def test_the_events_reach_every_counter_the_fcu_counts(driver):
    after = driver(0)
    untouched = sorted(k for k, v in after.items() if v == 0 and k not in NOT_COUNTED_HERE)
    assert untouched == []
    assert after["can_rejected"] == after["can_bad_id"] + after["can_bad_len"] + after["can_bad_crc"] \
        + after["can_repeated"]
    assert after["time_gap"] == 5 and after["sensor_lost"] == 1


@pytest.mark.parametrize("start", [U32_MAX, U32_MAX - 1])
def test_a_counter_at_its_maximum_stays_there(driver, start):
    after = driver(start)
    below = {k: v for k, v in after.items() if k not in {"faults_lon", "faults_lat"} and v != U32_MAX
             and not (k in NOT_COUNTED_HERE and v == start)}
    assert below == {}
