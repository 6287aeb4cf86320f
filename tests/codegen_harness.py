"""Helpers of the codegen tests: the committed designs and records, generation into a directory; the compiled
axis, the input sequences and the frequency check come from verify/harness.py (the verification uses them too).

Not a test module; imported by tests/test_codegen_*.py.
"""

from __future__ import annotations

import copy
import functools
from pathlib import Path

from generator import design, record
from generator.codegen import reference
from generator.codegen.generate import Generated, generate
from generator.codegen.render import write_outputs
from generator.codegen.reference import closed_loop_sequence  # noqa: F401  (re-exported for the tests)
from verify.harness import (FREQ_W, STEP_DRIVER, Compiled, continuous_compensator, design_with, run_pair,  # noqa: F401
                            sequences, step_frequency_response_error)

ROOT = Path(__file__).resolve().parents[1]
GHV_FILE = "vehicles/ghv_m6_80kft.toml"
GHV = str(ROOT / GHV_FILE)
WARN = ["-std=c99", "-Wall", "-Wextra", "-Werror", "-pedantic", "-Wconversion", "-Wdouble-promotion", "-Wshadow"]

# Compiler flags against the flight code's contract (firmware/README.md, "Compiler flags"), gcc 12 and clang 14.
# Refused: the float32 runtime stops the build with an #error that names the flag (flag given -> flag named).
REFUSED_FLOAT32_FLAGS = {"-ffast-math": "-ffast-math", "-Ofast": "-Ofast", "-ffinite-math-only": "-ffinite-math-only"}
# PX4's math flags (PX4-Autopilot's px4_add_common_flags: every module is built with them).
PX4_MATH_FLAGS = ("-fno-signed-zeros", "-fno-trapping-math", "-freciprocal-math", "-fno-math-errno")
# Accepted, float32 results bit for bit the default build's.
BIT_EXACT_FLAGS = (("-freciprocal-math",), ("-fno-signed-zeros",), ("-fno-trapping-math",), ("-fno-math-errno",),
                   PX4_MATH_FLAGS, ("-ffast-math", "-fno-fast-math"))
# Accepted, float32 results within the back-to-back tolerance of the float64 model but not bit for bit the
# default build's (reassociated sums, fused multiply-adds: -mfma gives the host the FMA unit the Cortex-M4F has).
TOLERANCE_FLAGS = (("-fassociative-math", "-fno-signed-zeros", "-fno-trapping-math"), ("-funsafe-math-optimizations",),
                   ("-ffast-math", "-fno-finite-math-only"), ("-ffp-contract=fast", "-mfma"))
# PX4's other flags of every module, as px4_add_common_flags sets them for C (its -include visibility.h, a PX4
# header, left out): for every compiler, for gcc only, for clang only.
PX4_COMMON_FLAGS = ("-fdata-sections", "-ffunction-sections", "-fomit-frame-pointer", "-fmerge-all-constants",
                    "-fno-strict-aliasing", "-fvisibility=hidden", "-Wall", "-Wextra", "-Werror", "-Warray-bounds",
                    "-Wcast-align", "-Wdisabled-optimization", "-Wdouble-promotion", "-Wfatal-errors",
                    "-Wfloat-equal", "-Wformat-security", "-Winit-self", "-Wlogical-op", "-Wpointer-arith",
                    "-Wshadow", "-Wuninitialized", "-Wunknown-pragmas", "-Wunused-variable",
                    "-Wno-missing-field-initializers", "-Wno-missing-include-dirs", "-Wno-unused-parameter",
                    "-fno-common", "-Wbad-function-cast", "-Wnested-externs", "-Wstrict-prototypes")
PX4_GCC_FLAGS = ("-fno-builtin-printf", "-fno-strength-reduce", "-Wformat=1", "-Wunused-but-set-variable",
                 "-Wno-format-truncation")
PX4_CLANG_FLAGS = ("-Qunused-arguments", "-Wno-unknown-warning-option", "-Wno-unused-const-variable", "-Wno-varargs")


def host_has_fma() -> bool:
    """Whether this x86-64 host has the FMA unit that -mfma code needs (else it would die on SIGILL)."""
    try:
        return " fma " in f" {Path('/proc/cpuinfo').read_text().replace(chr(10), ' ')} "
    except OSError:
        return False


def flag_id(flags) -> str:
    return " ".join(flags) or "default"


@functools.lru_cache(maxsize=None)
def _synthesised(design_file: str) -> dict:
    return design.run(ROOT / design_file)


def committed_design(design_file: str) -> dict:
    """A fresh synthesis on this machine of a committed design file of vehicles/ (what ``crmgen design`` makes of
    it), run once per test process; each caller gets a copy of its own to change."""
    return copy.deepcopy(_synthesised(design_file))


@functools.lru_cache(maxsize=None)
def ghv_design() -> dict:
    """The Appendix design, synthesised on this machine (a design object: tests change it and generate again)."""
    return committed_design(GHV_FILE)


@functools.lru_cache(maxsize=None)
def committed_record(design_file: str) -> dict:
    """The committed design record of a design file of vehicles/ (what `crmgen codegen` generates from)."""
    return record.read(record.path_for(ROOT / design_file))


def generate_committed(design_file: str, numeric: str, axes: list[str] | None = None) -> Generated:
    """What `crmgen codegen` writes for a committed design: generated from its record, the same on any machine."""
    rec = committed_record(design_file)
    return generate(rec, numeric=numeric, axes=axes, record_source=record.path_for(ROOT / design_file).name)


@functools.lru_cache(maxsize=None)
def ghv_generated(numeric: str) -> Generated:
    """The GHV longitudinal axis of the Appendix design (its lateral axis as printed is refused)."""
    return generate_committed(GHV_FILE, numeric, axes=["longitudinal"])


def write(gen: Generated, outdir: Path) -> Path:
    write_outputs(outdir, gen.files, gen.manifest, gen.record_text)
    return outdir


LINEARIZED = "vehicles/ghv_m6_80kft_linearized.toml"


@functools.lru_cache(maxsize=None)
def linearized_design() -> dict:
    """The design built from the plant's own linearisation (physical phi row): both axes pass their
    certificates and the discrete closed-loop check, so the lateral (two-input) axis is generated unforced."""
    return committed_design(LINEARIZED)


@functools.lru_cache(maxsize=None)
def linearized_generated(numeric: str) -> Generated:
    """Both axes of the SIL's design (the lateral axis is the one with two inputs), from its committed record."""
    return generate_committed(LINEARIZED, numeric)


