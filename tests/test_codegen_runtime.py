"""The model-independent runtime (c_runtime/), compiled with cffi and checked against exact answers: with the
default flags and again with every compiler flag measured to keep its contract; the flags that break it
(NaN handling of the float32 part) refused at compile time with an #error naming them."""

from __future__ import annotations

import math
import re
import shutil
import subprocess

import numpy as np
import pytest

from codegen_harness import (BIT_EXACT_FLAGS, REFUSED_FLOAT32_FLAGS, ROOT, TOLERANCE_FLAGS, flag_id,
                             host_has_fma, linearized_design, write)
from generator import cdecl
from generator.codegen.generate import generate

RUNTIME = ROOT / "c_runtime"
RUNTIME_H = RUNTIME / "crm_runtime.h"
PARTS = ("crm_runtime_float32", "crm_runtime_fixed")

# The exact-answer tests below run on the runtime built with each of these (the default flags first).
FLAG_SETS = ((),) + BIT_EXACT_FLAGS + TOLERANCE_FLAGS


def _build(out, flags):
    import cffi
    import importlib.util

    if "-mfma" in flags and not host_has_fma():
        pytest.skip("this host has no FMA unit: -mfma code cannot run here")
    umbrella = out / "crm_runtime_all.h"
    umbrella.write_text("".join(f'#include "{p}.h"\n' for p in PARTS))
    name = "_crm_rt_test_" + re.sub(r"\W", "_", flag_id(flags))
    ffi = cffi.FFI()
    # every declaration of the headers, their static inline helpers as prototypes: cffi's API mode calls them
    ffi.cdef(cdecl.cdef(umbrella, include=[RUNTIME], inline=True))
    ffi.set_source(name, f'#include "{umbrella.name}"', sources=[str(RUNTIME / f"{p}.c") for p in PARTS],
                   include_dirs=[str(out), str(RUNTIME)], extra_compile_args=["-std=c99", "-O2", *flags])
    path = ffi.compile(tmpdir=str(out))
    spec = importlib.util.spec_from_file_location(name, path)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


@pytest.fixture(scope="module", params=FLAG_SETS, ids=flag_id)
def rt(request, tmp_path_factory):
    return _build(tmp_path_factory.mktemp("rt"), request.param)


def test_isqrt_ceil_is_exact(rt):
    rng = np.random.default_rng(0)
    xs = [0, 1, 2, 3, 4, 15, 16, 17, 2 ** 62, 2 ** 63 - 1, (2 ** 31) ** 2, (2 ** 31) ** 2 + 1]
    xs += [int(v) for v in rng.integers(0, 2 ** 63 - 1, size=2000, dtype=np.int64)]
    xs += [int(v) ** 2 + d for v in rng.integers(0, 2 ** 31, size=500) for d in (-1, 0, 1) if int(v) ** 2 + d >= 0]
    for x in xs:
        r = math.isqrt(x)
        assert rt.lib.crm_isqrt_ceil64(x) == (r if r * r == x else r + 1), x


def test_fixed_projection_lands_inside_the_ball(rt):
    rng = np.random.default_rng(1)
    for _ in range(500):
        bound = int(rng.integers(1000, 2 ** 28))
        t = rng.integers(-2 * bound, 2 * bound, size=10)
        sumsq = int(np.sum(t.astype(object) ** 2))
        if sumsq <= bound * bound:
            continue
        buf = rt.ffi.new("int32_t[]", [int(v) for v in t])
        rt.lib.crm_project_q(buf, 10, sumsq, bound)
        got = [buf[i] for i in range(10)]
        assert sum(v * v for v in got) <= bound * bound
        # close to the exact radial projection (within a few LSB per entry), signs kept
        exact = t * (bound / math.sqrt(sumsq))
        assert np.max(np.abs(np.array(got) - exact)) <= 2.0
        assert all((g == 0) or (np.sign(g) == np.sign(v)) for g, v in zip(got, t))


def test_float_projection_scale_is_accurate_and_never_too_large(rt):
    rng = np.random.default_rng(2)
    for _ in range(3000):
        bound = float(np.float32(10.0 ** rng.uniform(-3, 4)))
        sumsq = float(np.float32(bound * bound * 10.0 ** rng.uniform(0.0, 6.0)))
        k = rt.lib.crm_proj_scale_f(sumsq, bound)
        exact = bound / math.sqrt(sumsq)
        assert k <= exact and k >= exact * (1.0 - 2e-6)


def test_rounding_shift_and_saturation(rt):
    for acc, s in [(5, 1), (-5, 1), (3, 2), (-3, 2), (2 ** 40 + 2 ** 9, 10), (-(2 ** 40) - 2 ** 9, 10)]:
        assert rt.lib.crm_rshift_rnd64(acc, s) == max(-2 ** 31, min(2 ** 31 - 1, (acc + 2 ** (s - 1)) >> s))
    for x in (2 ** 31 - 1, 2 ** 31, -(2 ** 31), -(2 ** 31) - 1, 2 ** 62, -(2 ** 62), 0, -1):
        assert rt.lib.crm_sat32(x) == max(-2 ** 31, min(2 ** 31 - 1, x))


def test_float_limiter_never_emits_nan_or_out_of_limit(rt):
    st = rt.ffi.new("uint32_t *")
    for cmd in (float("nan"), float("inf"), -float("inf"), 1e30, -1e30, 3.0):
        for prev in (0.0, 29.9, -29.9):
            st[0] = 0
            u = rt.lib.crm_limit_f(cmd, prev, -30.0, 30.0, 0.25, st)
            assert -30.0 <= u <= 30.0 and abs(u - prev) <= 0.25 + 1e-6
    st[0] = 0
    assert rt.lib.crm_limit_f(float("nan"), float("nan"), -30.0, 30.0, 0.25, st) == -30.0   # broken contract: still in limits


def test_range_check_of_a_vector_fails_on_any_value_outside_nan_or_inf(rt):
    lo, hi = [-1.0, 0.0, -3.0], [1.0, 2.0, 3.0]
    ok = rt.lib.crm_all_in_range_f
    assert ok([-1.0, 2.0, 0.0], lo, hi, 3) == 1                  # the bounds themselves are inside
    for i in range(3):
        for bad in (lo[i] - 0.01, hi[i] + 0.01, math.nan, math.inf, -math.inf):
            x = [0.5, 1.0, 0.0]
            x[i] = bad
            assert ok(x, lo, hi, 3) == 0, (i, bad)
    assert ok([math.nan], lo, hi, 0) == 1                        # n = 0 reads nothing


def test_float_projection_of_a_matrix_lands_inside_the_ball(rt):
    rng = np.random.default_rng(3)
    for _ in range(500):
        bound = float(np.float32(10.0 ** rng.uniform(-2, 3)))
        t = (rng.standard_normal(10) * bound * rng.uniform(0.5, 50.0)).astype(np.float32)
        sumsq = float(np.sum(t.astype(np.float32) * t, dtype=np.float32))
        if not sumsq > bound * bound:
            continue
        buf = rt.ffi.new("float[]", [float(v) for v in t])
        rt.lib.crm_project_f(buf, 10, sumsq, bound)
        got = np.array([buf[i] for i in range(10)], dtype=np.float64)
        assert math.sqrt(float(np.sum(got * got))) <= bound * (1.0 + 1e-6)
        np.testing.assert_allclose(got, t * (bound / math.sqrt(sumsq)), rtol=1e-5, atol=1e-30)


POS, RATE = (cdecl.macro(RUNTIME_H, f"CRM_STATUS_{n}_LIMITED") for n in ("POS", "RATE"))
I32_MIN, I32_MAX, U32_MAX = -2 ** 31, 2 ** 31 - 1, 2 ** 32 - 1


def _limit_reference(cmd, prev, lo, hi, du):
    """The header's contract, written out: clip to [lo, hi] (POS if it clipped), then to [prev - du, prev + du]
    (RATE if it clipped)."""
    flags = 0
    out = min(max(cmd, lo), hi)
    if out != cmd:
        flags |= POS
    if out > prev + du:
        out, flags = prev + du, flags | RATE
    elif out < prev - du:
        out, flags = prev - du, flags | RATE
    return out, flags


def test_fixed_limiter_gives_exact_values_and_flags_on_every_case_of_a_grid(rt):
    lo, hi, du = -1000, 1000, 25
    st = rt.ffi.new("uint32_t *")
    cmds = [I32_MIN, I32_MIN + 1, -1001, -1000, -999, -26, -25, -24, 0, 24, 25, 26, 999, 1000, 1001, I32_MAX]
    prevs = [-1000, -999, -976, -975, -1, 0, 1, 975, 976, 999, 1000]
    for cmd in cmds:
        for prev in prevs:
            st[0] = 0x0100                       # a flag set before the call stays set (a bit no flag uses)
            got = rt.lib.crm_limit_q(cmd, prev, lo, hi, du, st)
            want, flags = _limit_reference(cmd, prev, lo, hi, du)
            assert (got, st[0]) == (want, flags | 0x0100), (cmd, prev)


def test_fixed_limiter_at_the_ends_of_int32_does_not_wrap(rt):
    st = rt.ffi.new("uint32_t *")
    st[0] = 0
    # the widest legal limits: prev + du beyond int32 saturates instead of wrapping
    assert rt.lib.crm_limit_q(I32_MAX, I32_MAX - 1, I32_MIN, I32_MAX, I32_MAX, st) == I32_MAX and st[0] == 0
    assert rt.lib.crm_limit_q(I32_MIN, I32_MIN + 1, I32_MIN, I32_MAX, I32_MAX, st) == I32_MIN and st[0] == 0
    assert rt.lib.crm_limit_q(I32_MIN, I32_MAX, I32_MIN, I32_MAX, 5, st) == I32_MAX - 5 and st[0] == RATE


def test_float_limiter_gives_exact_values_and_flags_and_holds_prev_on_nan(rt):
    st = rt.ffi.new("uint32_t *")
    lo, hi, du = -30.0, 30.0, 0.25
    for cmd in (-31.0, -30.0, -29.5, -0.5, -0.25, 0.0, 0.125, 0.25, 0.5, 29.875, 30.0, 31.0, 1e30, -1e30):
        for prev in (-30.0, -29.75, -0.5, 0.0, 0.5, 29.75, 30.0):
            st[0] = 0
            got = rt.lib.crm_limit_f(cmd, prev, lo, hi, du, st)
            want, flags = _limit_reference(cmd, prev, lo, hi, du)     # every value here is exact in float32
            assert (got, st[0]) == (want, flags), (cmd, prev)
    for prev in (-30.0, 0.5, 30.0):
        st[0] = 0
        assert rt.lib.crm_limit_f(math.nan, prev, lo, hi, du, st) == prev and st[0] == POS


def test_saturating_add_and_subtract_are_exact_at_and_beyond_the_ends_of_int32(rt):
    vals = [I32_MIN, I32_MIN + 1, -(2 ** 30), -1, 0, 1, 2 ** 30, I32_MAX - 1, I32_MAX]
    for a in vals:
        for b in vals:
            assert rt.lib.crm_add_sat32(a, b) == min(I32_MAX, max(I32_MIN, a + b)), (a, b)
            assert rt.lib.crm_sub_sat32(a, b) == min(I32_MAX, max(I32_MIN, a - b)), (a, b)


def test_counters_count_up_to_their_maximum_and_stay_there(rt):
    c = rt.ffi.new("uint32_t *")
    for start, want in ((0, 1), (41, 42), (U32_MAX - 2, U32_MAX - 1), (U32_MAX - 1, U32_MAX), (U32_MAX, U32_MAX)):
        c[0] = start
        rt.lib.crm_count(c)
        assert c[0] == want, start
    rt.lib.crm_count(c)
    assert c[0] == U32_MAX


def test_symmetric_clamps_return_exact_values_and_whether_they_clamped(rt):
    x = rt.ffi.new("int32_t *")
    for v, lim, want, flag in ((5, 5, 5, 0), (6, 5, 5, 1), (-5, 5, -5, 0), (-6, 5, -5, 1), (I32_MIN, I32_MAX, -I32_MAX, 1),
                               (I32_MAX, 0, 0, 1), (0, 0, 0, 0)):
        x[0] = v
        assert rt.lib.crm_clamp_sym_q(x, lim) == flag and x[0] == want, (v, lim)
    f = rt.ffi.new("float *")
    for v, want, flag in ((2.5, 2.5, 0), (2.5000002, 2.5, 1), (-3.0, -2.5, 1), (math.inf, 2.5, 1), (-math.inf, -2.5, 1)):
        f[0] = v
        assert rt.lib.crm_clamp_sym_f(f, 2.5) == flag and f[0] == want, v
    assert [rt.lib.crm_in_range_f(v, -1.0, 1.0) for v in (-1.0, 1.0, 0.0, 1.0000001, math.nan, math.inf)] == \
        [1, 1, 1, 0, 0, 0]


def test_runtime_predicates_and_clamps_return_bool(tmp_path):
    """C11 _Generic tells the type each predicate really returns (not what a cffi declaration claims)."""
    src = tmp_path / "is_bool.c"
    checks = ["crm_in_range_f(0.0f, 0.0f, 1.0f)", "crm_all_in_range_f(&f, &f, &f, 1u)", "crm_clamp_sym_f(&f, 1.0f)",
              "crm_clamp_sym_q(&q, 1)", "crm_adapt_status(0u, true, 0u).adapting"]
    src.write_text('#include "crm_runtime_float32.h"\n#include "crm_runtime_fixed.h"\nstatic float f;\nstatic int32_t q;\nvoid probe(void);\nvoid probe(void)\n{\n' +
                   "".join(f'    _Static_assert(_Generic(({c}), _Bool: 1, default: 0), "{c} is not bool");\n'
                           for c in checks) + "}\n")
    r = subprocess.run(["gcc", "-std=c11", "-Wall", "-Werror", "-c", str(src), "-o", str(tmp_path / "o.o"),
                        f"-I{ROOT / 'c_runtime'}"], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr


def test_reciprocal_square_root_is_within_two_ulp_of_the_exact_one_from_subnormal_to_huge(rt):
    rng = np.random.default_rng(5)
    xs = np.concatenate([np.float32([1.4e-45, 1e-40, 1.1754944e-38, 0.25, 1.0, 1.0000001, 4.0, 4.0000005, 3.4e38]),
                         (2.0 ** rng.uniform(-149, 127.9, 4000)).astype(np.float32)])
    for x in xs:
        got = rt.lib.crm_rsqrt_f(float(x))
        exact = 1.0 / math.sqrt(float(x))
        assert abs(got - exact) <= 2.0 * float(np.spacing(np.float32(exact))), x


def test_float_frobenius_norm_agrees_with_numpy_to_float_rounding(rt):
    rng = np.random.default_rng(6)
    assert rt.lib.crm_norm_f([0.0] * 10, 10) == 0.0
    for _ in range(500):
        t = (rng.standard_normal(10) * 10.0 ** rng.uniform(-6, 3)).astype(np.float32)
        exact = float(np.linalg.norm(t.astype(np.float64)))
        got = rt.lib.crm_norm_f(t.tolist(), len(t))
        assert abs(got - exact) <= (len(t) + 3) * float(np.finfo(np.float32).eps) * exact, (t, got, exact)
    # entries so small that their squares underflow: the absolute bound 2^-75 sqrt(2 count)
    for scale in (1e-20, 1e-25, 1e-40):
        t = (rng.standard_normal(10) * scale).astype(np.float32)
        exact = float(np.linalg.norm(t.astype(np.float64)))
        assert abs(rt.lib.crm_norm_f(t.tolist(), 10) - exact) <= 2.0 ** -75 * math.sqrt(20) + 13 * 1.2e-7 * exact


def test_float_frobenius_norm_is_finite_for_every_finite_theta_and_infinite_for_a_nan_or_infinite_entry(rt):
    """Entries up to FLT_MAX: the norm from float64 (numpy) to the same float rounding while it fits a float,
    FLT_MAX beyond; a NaN or +-Inf entry anywhere gives +Inf (never NaN: a limit check must trip)."""
    rng = np.random.default_rng(8)
    fmax = float(np.finfo(np.float32).max)
    for _ in range(500):
        t = np.clip(rng.standard_normal(10) * 10.0 ** rng.uniform(10, 38.5), -fmax, fmax).astype(np.float32)
        exact = float(np.linalg.norm(t.astype(np.float64)))
        got = rt.lib.crm_norm_f(t.tolist(), len(t))
        assert math.isfinite(got)
        if exact < fmax * (1 - 1e-6):
            assert abs(got - exact) <= (len(t) + 3) * float(np.finfo(np.float32).eps) * exact, (t, got, exact)
        else:
            assert got >= fmax * (1 - 13 * 1.2e-7), (t, got, exact)
    assert rt.lib.crm_norm_f([fmax] * 10, 10) == fmax
    for bad in (math.nan, math.inf, -math.inf):
        for k in (0, 9):
            t = [1.0] * 10
            t[k] = bad
            assert rt.lib.crm_norm_f(t, 10) == math.inf, (bad, k)


def test_fixed_frobenius_norm_is_the_exact_ceiling_of_the_integer_square_root(rt):
    rng = np.random.default_rng(7)
    assert rt.lib.crm_norm_q([0] * 10, 10) == 0
    for _ in range(500):
        t = [int(v) for v in rng.integers(-(2 ** 31) // 4, 2 ** 31 // 4, 10)]
        ss = sum(v * v for v in t)
        want = math.isqrt(ss) + (0 if math.isqrt(ss) ** 2 == ss else 1)
        assert rt.lib.crm_norm_q(t, 10) == want
        assert want - 1 < float(np.linalg.norm(np.array(t, dtype=float))) <= want
    # a sum beyond INT64_MAX saturates to a bound instead of wrapping
    assert rt.lib.crm_norm_q([I32_MIN] * 4, 4) == math.isqrt(2 ** 63 - 1) + 1


def test_fixed_projection_is_the_integer_formula_at_the_extremes(rt):
    """crm_project_q against Python's exact integers: factor floor(bound 2^31 / ceil(sqrt(sumsq))), each entry
    scaled by it and truncated toward zero; bounds and norms up to the int32 and 2^63 limits."""
    rng = np.random.default_rng(3)
    cases = [(2 ** 31 - 1, 2 ** 63 - 1), (2 ** 31 - 1, (2 ** 31 - 1) ** 2 + 1), (1, 2), (1, 2 ** 63 - 1)]
    cases += [(int(b), int(b) ** 2 + int(d)) for b, d in zip(rng.integers(1, 2 ** 31, size=300),
                                                             rng.integers(1, 2 ** 40, size=300))]
    for bound, sumsq in cases:
        t = [int(v) for v in rng.integers(-(2 ** 31) + 1, 2 ** 31, size=4)]
        buf = rt.ffi.new("int32_t[]", t)
        rt.lib.crm_project_q(buf, 4, sumsq, bound)
        r = math.isqrt(sumsq)
        r = r if r * r == sumsq else r + 1
        factor = (bound << 31) // r
        want = [(1 if v >= 0 else -1) * ((abs(v) * factor) >> 31) for v in t]
        assert [buf[i] for i in range(4)] == want, (bound, sumsq)


# ---- compiler flags that break the float32 runtime's NaN handling -------------------------------------------

@pytest.fixture(scope="module")
def float32_lateral(tmp_path_factory):
    """The generated float32 code of the SIL's design (its lateral module has two surfaces)."""
    return write(generate(linearized_design(), numeric="float32", axes=["lateral"]), tmp_path_factory.mktemp("f32"))


def _cc(cc: str):
    if shutil.which(cc) is None:
        pytest.fail(f"{cc} is needed to check the refused flags")
    return cc


@pytest.mark.parametrize("flag", sorted(REFUSED_FLOAT32_FLAGS))
@pytest.mark.parametrize("cc", ["gcc", "clang"])
def test_float32_runtime_and_generated_code_refuse_to_build_under_a_flag_that_breaks_nan_handling_naming_it(
        cc, flag, float32_lateral, tmp_path):
    for src in (RUNTIME / "crm_runtime_float32.c", float32_lateral / "ghv_lat.c"):
        r = subprocess.run([_cc(cc), "-std=c99", "-O2", flag, "-I", str(float32_lateral), "-c", str(src), "-o",
                            str(tmp_path / "x.o")], capture_output=True, text=True)
        assert r.returncode != 0, (cc, flag, src.name)
        err = [ln for ln in r.stderr.splitlines() if "error" in ln and "crm_runtime_float32:" in ln]
        assert err and REFUSED_FLOAT32_FLAGS[flag] in err[0], (cc, flag, src.name, r.stderr)


@pytest.mark.parametrize("flag", sorted(REFUSED_FLOAT32_FLAGS))
def test_the_fixed_point_runtime_builds_under_the_float_flags_the_float32_part_refuses(flag, tmp_path):
    """Integers only: no float flag changes it (bit for bit against the model: test_codegen_backtoback.py)."""
    r = subprocess.run(["gcc", "-std=c99", "-O2", "-Wall", "-Wextra", "-Werror", flag, "-I", str(RUNTIME), "-c",
                        str(RUNTIME / "crm_runtime_fixed.c"), "-o", str(tmp_path / "x.o")],
                       capture_output=True, text=True)
    assert r.returncode == 0, r.stderr


LIMIT_NAN = r"""
#include <stdio.h>
#include <string.h>
#include "crm_runtime_float32.h"
int main(void)
{
    const unsigned bits = 0x7fc00000u;        /* a quiet NaN, made at run time so no flag folds it */
    volatile float cmd;
    float nan_value;
    uint32_t status = 0u;
    float u;
    memcpy(&nan_value, &bits, sizeof nan_value);
    cmd = nan_value;
    u = crm_limit_f(cmd, 1.0f, -30.0f, 30.0f, 0.25f, &status);
    printf("%a %u\n", (double)u, (unsigned)status);
    return 0;
}
"""


@pytest.mark.parametrize("flag", ["-ffast-math", "-ffinite-math-only"])
def test_without_the_refusal_gcc_would_let_a_nan_command_through_the_limiter_under_the_refused_flags(flag, tmp_path):
    """Why the flags are refused, measured: the runtime with its #error taken out, built by gcc with the flag.
    crm_limit_f(NaN, prev = 1, -30, 30, du = 0.25) must hold 1 and flag POS_LIMITED; it does not."""
    for f in RUNTIME.iterdir():
        text = f.read_text()
        if f.name == "crm_runtime_float32.h":
            text, n = re.subn(r"#if defined\(__FAST_MATH__\).*?#endif\n", "", text, flags=re.S)
            assert n == 1
        (tmp_path / f.name).write_text(text)
    (tmp_path / "limit_nan.c").write_text(LIMIT_NAN)
    pos = cdecl.macro(RUNTIME_H, "CRM_STATUS_POS_LIMITED")
    got = {}
    for flags in ((), (flag,)):
        exe = tmp_path / f"limit_nan{len(flags)}"
        subprocess.run(["gcc", "-std=c99", "-O2", *flags, "-I", str(tmp_path), str(tmp_path / "limit_nan.c"),
                        str(tmp_path / "crm_runtime_float32.c"), "-o", str(exe)], check=True)
        u, status = subprocess.run([str(exe)], check=True, capture_output=True, text=True).stdout.split()
        got[flags] = (float.fromhex(u), int(status))
    assert got[()] == (1.0, pos)
    u, status = got[(flag,)]
    assert not (u == 1.0 and status == pos), got    # the NaN passed: a command out of limits, or unflagged


FAST_MATH_MAKEFILE = """\
CRMGEN_GEN_DIR := {gen}
CRMGEN_RUNTIME_DIR := {runtime}
include {root}/firmware/crmgen.mk
CFLAGS := -O2 -ffast-math $(CRMGEN_CFLAGS) $(CRMGEN_INCLUDES)
all: $(CRMGEN_SOURCES:.c=.o)
{override}
%.o: %.c
\tgcc $(CFLAGS) -c $< -o $@
"""

FAST_MATH_CMAKE = """\
cmake_minimum_required(VERSION 3.19)
project(fast_math_firmware C)
include({root}/firmware/crmgen.cmake)
crmgen_add_library(flight_control GEN_DIR {gen} RUNTIME_DIR {runtime})
{override}
"""


@pytest.mark.parametrize("fragment", ["make", "cmake"])
def test_a_firmware_built_with_fast_math_builds_the_flight_code_with_the_per_file_override_of_the_readme(
        fragment, float32_lateral, tmp_path):
    """firmware/README.md, "Compiler flags": without the override the float32 flight code refuses -ffast-math;
    with -fno-fast-math on its files only (Make: a target-specific variable; CMake: on crmgen's library) it
    builds."""
    if shutil.which("make" if fragment == "make" else "cmake") is None:
        pytest.fail(f"{fragment} is needed for the integration fragments")
    results = {}
    for override in (False, True):
        d = tmp_path / f"{fragment}{int(override)}"
        gen = d / "gen"
        shutil.copytree(float32_lateral, gen, ignore=shutil.ignore_patterns("*.o", "_cffi"))
        fmt = dict(gen=gen, runtime=RUNTIME, root=ROOT)
        if fragment == "make":
            (d / "Makefile").write_text(FAST_MATH_MAKEFILE.format(
                **fmt, override="$(CRMGEN_SOURCES:.c=.o): CFLAGS += -fno-fast-math" if override else ""))
            r = subprocess.run(["make", "-C", str(d)], capture_output=True, text=True)
        else:
            (d / "CMakeLists.txt").write_text(FAST_MATH_CMAKE.format(
                **fmt, override="target_compile_options(flight_control PRIVATE -fno-fast-math)" if override else ""))
            r = subprocess.run(["cmake", "-S", str(d), "-B", str(d / "build"), "-DCMAKE_C_COMPILER=gcc",
                                "-DCMAKE_C_FLAGS=-O2 -ffast-math"], capture_output=True, text=True)
            assert r.returncode == 0, r.stdout + r.stderr
            r = subprocess.run(["cmake", "--build", str(d / "build")], capture_output=True, text=True)
        results[override] = r
    assert results[False].returncode != 0 and "crm_runtime_float32: built with -ffast-math" in \
        results[False].stdout + results[False].stderr
    assert results[True].returncode == 0, results[True].stdout + results[True].stderr
