"""Bare-metal board layer under QEMU, independent of any controller: boot, semihosting file I/O, exit status,
fault reporting, the fixed-rate loop and the instruction-count plugin, on the Cortex-M4F (mps2-an386) and
on ARMv6-M (the cortex-m0plus build on QEMU's micro:bit Cortex-M0)."""

from __future__ import annotations

import subprocess
import sys
import zlib
from pathlib import Path

import pytest
import tools

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "firmware" / "tools"))
import fw_pil as pil  # noqa: E402

FW = ROOT / "build" / "fw"


@pytest.fixture(scope="module")
def images():
    tools.need("make", "arm-none-eabi-gcc", "qemu-system-arm")
    subprocess.run(["make", "-s", "--no-print-directory", "fw-selftest", "fw-plugin"], cwd=ROOT, check=True,
                   capture_output=True)
    return {cpu: FW / f"{cpu}-selftest" / "image.elf" for cpu in ("m4", "m0plus")}


@pytest.mark.parametrize("cpu", ["m4", "m0plus"])
def test_pil_selftest_reads_host_file_and_returns_its_crc32(images, cpu, tmp_path):
    data = bytes((i * 37 + 11) % 251 for i in range(5000))  # not a multiple of the 512-byte read chunk
    (tmp_path / "in.bin").write_bytes(data)
    run = pil.run_qemu(images[cpu], ["selftest", "in.bin", "out.bin"], tmp_path, cpu=cpu)
    crc = zlib.crc32(data)
    assert (tmp_path / "out.bin").read_bytes() == crc.to_bytes(4, "little") + len(data).to_bytes(4, "little")
    assert run.returncode == (crc & 0x3F) + 1  # main's return value, through SYS_EXIT_EXTENDED
    assert run.summary["bytes"] == len(data)


@pytest.mark.parametrize("cpu", ["m4", "m0plus"])
def test_pil_fault_in_image_comes_back_as_exit_status_128_plus_hardfault(images, cpu, tmp_path):
    (tmp_path / "in.bin").write_bytes(b"x")
    run = pil.run_qemu(images[cpu], ["selftest", "in.bin", "out.bin", "fault"], tmp_path, cpu=cpu)
    assert run.returncode == 128 + 3, run.console
    assert "selftest: fault, exception 3" in run.console   # the image names itself (fw_image_tag)


def test_pil_fixed_rate_loop_runs_every_period_without_overrun(images, tmp_path):
    (tmp_path / "in.bin").write_bytes(b"")
    run = pil.run_qemu(images["m4"], ["selftest", "in.bin", "out.bin"], tmp_path)
    assert run.summary["ticks"] == 40
    assert run.summary["overruns"] == 0


def test_pil_fixed_rate_loop_counts_a_long_period_as_one_overrun_and_does_not_catch_up(images, tmp_path):
    (tmp_path / "in.bin").write_bytes(b"")
    run = pil.run_qemu(images["m4"], ["selftest", "in.bin", "out.bin", "overrun"], tmp_path)
    # One late period is one overrun, however many ticks it spanned; the periods after it are on time.
    assert run.summary["overruns"] == 1


@pytest.mark.parametrize("cpu", ["m4", "m0plus"])
def test_pil_instruction_window_counts_exactly_the_bracketed_instructions(images, cpu, tmp_path):
    (tmp_path / "in.bin").write_bytes(b"")
    run = pil.run_qemu(images[cpu], ["selftest", "in.bin", "out.bin"], tmp_path, cpu=cpu)
    # windows[0]: empty calibration window; windows[1]: the same calls around 100 NOPs.
    assert len(run.windows) == 2
    assert run.windows[1] - run.windows[0] == 100


def test_pil_stack_high_water_mark_is_below_the_static_bound(images, tmp_path):
    import stack_report

    (tmp_path / "in.bin").write_bytes(b"abc")
    run = pil.run_qemu(images["m4"], ["selftest", "in.bin", "out.bin"], tmp_path)
    rep = stack_report.build_report(FW / "m4-selftest")
    assert rep["bounded"], rep["unbounded"]
    assert 0 < run.summary["stack_used"] <= rep["worst_case_stack"]
