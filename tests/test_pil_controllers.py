"""Processor-in-the-loop: the generated controllers in the fixed-rate firmware loop under QEMU must produce
what their host build (same sources, host gcc) produces, step for step, for an input sequence that drives
them through tracking, saturation, sensor faults and frozen or reset adaptation.

Fixed point: bit for bit on the Cortex-M4F and on ARMv6-M (the cortex-m0plus build, run on QEMU's micro:bit
Cortex-M0). float32: also bit for bit. Both sides compile with -ffp-contract=off (no fused multiply-add on
either), the generated code calls no libm, and x86-64 SSE and the Cortex-M4 FPU both round single
precision per IEEE 754 with subnormals kept, so the stated tolerance is zero; the sequence includes a
subnormal input to check the last point."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from codegen_harness import PX4_MATH_FLAGS
from generator import contract
import tools

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "firmware" / "tools"))
import fw_pil as pil  # noqa: E402
import stack_report  # noqa: E402

FW = ROOT / "build" / "fw"
RUNS = [("float32", "m4"), ("fixed", "m4"), ("fixed", "m0plus")]
N_TICKS = 1600


@pytest.fixture(scope="module")
def built():
    tools.need("make", "arm-none-eabi-gcc", "qemu-system-arm")
    targets = [f"build/fw/{cpu}-{num}/image.elf" for num, cpu in RUNS] + \
              [f"build/fw/host-{num}/image.elf" for num in ("float32", "fixed")] + ["fw-plugin"]
    r = subprocess.run(["make", "-s", "--no-print-directory", *targets], cwd=ROOT, capture_output=True, text=True)
    assert r.returncode == 0, r.stdout + r.stderr
    return True


_cache: dict = {}


def pil_result(numeric: str, cpu: str):
    if (numeric, cpu) not in _cache:
        _cache[(numeric, cpu)] = pil.pil_run(numeric, cpu, N_TICKS)
    return _cache[(numeric, cpu)]


@pytest.mark.parametrize("numeric,cpu", RUNS)
def test_pil_target_output_matches_host_twin_bit_for_bit(built, numeric, cpu):
    build, cmp, run = pil_result(numeric, cpu)
    assert cmp.state_sizes_match
    assert cmp.identical, cmp.first


@pytest.mark.parametrize("numeric,cpu", RUNS)
def test_pil_sequence_drives_every_axis_through_limits_faults_and_frozen_adaptation(built, numeric, cpu):
    build, cmp, run = pil_result(numeric, cpu)
    for ax in build.axes:
        seen = cmp.status_seen[ax.name]
        for flag in ("input_fault", "pos_limited", "rate_limited", "adapt_frozen"):
            assert seen[flag] > 0, f"{ax.name}: {flag} never set: the comparison would not cover that path"
        assert seen["pos_limited"] < N_TICKS, f"{ax.name}: saturated on every step, the linear path is untested"


@pytest.mark.parametrize("numeric", ["float32", "fixed"])
def test_pil_loop_runs_every_period_at_the_design_rate_without_overrun(built, numeric):
    build, cmp, run = pil_result(numeric, "m4")
    assert run.summary["ticks"] == N_TICKS
    assert run.summary["overruns"] == 0
    assert run.summary["period_cycles"] * build.manifest["rate_hz"] == 25_000_000  # SysTick of the 25 MHz core


@pytest.mark.parametrize("numeric,cpu", RUNS)
def test_pil_instruction_window_brackets_the_whole_step(built, numeric, cpu):
    """Each step executes at least one instruction per multiply-accumulate the generator counted."""
    build, cmp, run = pil_result(numeric, cpu)
    for ax in build.axes:
        macs = contract.parse(build.manifest, "manifest.json").axis(ax.name).raw["macs_per_step"]["nonzero"]
        assert cmp.insns[ax.name]["min"] >= macs


@pytest.mark.parametrize("numeric,cpu", RUNS)
def test_pil_measured_stack_is_within_the_static_worst_case(built, numeric, cpu):
    build, cmp, run = pil_result(numeric, cpu)
    rep = stack_report.build_report(FW / f"{cpu}-{numeric}")
    assert rep["bounded"], rep["unbounded"]
    assert 0 < run.summary["stack_used"] <= rep["worst_case_stack"] <= rep["stack_reserved"]


def test_pil_fixed_target_matches_the_generators_bit_exact_python_model(built):
    """An answer independent of any C compiler: generator.codegen.reference.FixedModel, stepped on the same
    inputs, gives every command and status word the Cortex-M4 gave."""
    build, cmp, run = pil_result("fixed", "m4")     # the PIL run of the sequence below, output kept
    trim, frames = pil.sequence(build, N_TICKS)
    target = pil.target_u_status(build, run.output.frames)
    ref = pil.reference_outputs(build, trim, frames)
    diff = target != ref
    assert not diff.any(), f"first difference at step {int(np.argwhere(diff)[0][0])}"


def _m4_float32_image_with(name: str, math_flags: tuple[str, ...]) -> Path:
    """The float32 PIL image for the Cortex-M4F built as a firmware with these math flags would build it."""
    out = FW / f"m4-float32-{name}"
    r = subprocess.run(["make", "-s", "--no-print-directory", "-f", "firmware/image.mk", f"OUT=build/fw/{out.name}",
                        "CPU=m4", "APP=pil", "GEN_DIR=build/fw/gen-float32", "GLUE_DIR=build/fw/glue-float32",
                        f"FW_MATH_CFLAGS={' '.join(math_flags)}"], cwd=ROOT, capture_output=True, text=True)
    assert r.returncode == 0, r.stdout + r.stderr
    return out / "image.elf"


def test_pil_float32_image_built_with_px4s_math_flags_matches_the_host_twin_bit_for_bit(built):
    """On the target PX4 flies: -fno-signed-zeros -fno-trapping-math -freciprocal-math -fno-math-errno change
    the M4F's code but no output word of the PIL sequence (the host twin keeps the default flags)."""
    build, cmp, run = pil.pil_run("float32", "m4", N_TICKS, elf=_m4_float32_image_with("px4", PX4_MATH_FLAGS))
    assert cmp.identical, cmp.first


def test_pil_float32_image_with_fused_multiply_adds_stays_within_tolerance_of_its_host_twin_not_bit_for_bit(built):
    """-ffp-contract=fast fuses into the M4F's VFMA: the outputs are no longer the host twin's, bit for bit
    (why the fragments set -ffp-contract=off), but within the float32 tolerance of the back-to-back tests."""
    elf = _m4_float32_image_with("fma", ("-ffp-contract=fast",))
    dis = subprocess.run(["arm-none-eabi-objdump", "-d", str(elf)], check=True, capture_output=True, text=True).stdout
    assert "vfma" in dis
    build, cmp, run = pil.pil_run("float32", "m4", N_TICKS, elf=elf)
    assert not cmp.identical and cmp.mismatches > 0
    assert 0.0 < cmp.max_abs_diff_u <= 2e-3, cmp.max_abs_diff_u
