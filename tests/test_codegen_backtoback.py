"""Back-to-back: the generated C (compiled with cffi) against the Python models of the same discrete step.

* fixed: bit for bit against FixedModel (every command, every status word, Theta at the end);
* float32: within 2e-3 deg (commands) and 1e-3 relative (Theta) of the float64 model, with the status
  words equal on at least 99 % of the steps (a limit decided differently by one rounding may flip one).
  Measured: up to 8e-4 deg on saturating sequences, 4e-5 deg on random ones.

Axes: the GHV longitudinal axis (one input) and the lateral axis of the plant's own linearisation
(vehicles/ghv_m6_80kft_linearized.toml: two inputs, three measurements).

The same step built with other compiler flags (firmware/README.md, "Compiler flags"): bit for bit the default
build under the flags that keep float32 results, within the float32 tolerance under those that reassociate or
fuse, and the fixed-point step bit for bit the model under every float flag.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from codegen_harness import (BIT_EXACT_FLAGS, PX4_MATH_FLAGS, REFUSED_FLOAT32_FLAGS, TOLERANCE_FLAGS, Compiled,
                             closed_loop_sequence, design_with, flag_id, ghv_design, host_has_fma, linearized_design,
                             run_pair, sequences, write)
from generator.codegen.generate import generate
from generator.codegen.reference import (ADAPT_FROZEN, DEADZONE, INPUT_FAULT, POS_LIMITED, PROJECTED, RATE_LIMITED,
                                         FixedModel, FloatModel, to_raw)

STEPS = 1500


def _axis(kind: str):
    """(design, axis) of the two test axes."""
    if kind == "longitudinal":
        return ghv_design(), "longitudinal"
    return linearized_design(), "lateral"


_BUILT: dict = {}


def _build(design, axis, numeric, tmp_path_factory, tag=""):
    key = (id(design), axis, numeric, tag)
    if key not in _BUILT:
        gen = generate(design, numeric=numeric, axes=[axis])
        out = write(gen, tmp_path_factory.mktemp(f"{axis}_{numeric}{tag}"))
        r = gen.axes[0]
        _BUILT[key] = (Compiled(out, r.ir), r)
    return _BUILT[key]


def _scenarios(d, seed):
    zstep = 0.05 * float(np.min(d.z_max - d.z_min))
    out = {kind: sequences(d, STEPS, seed, kind) for kind in ("random", "saturating", "faults")}
    out["closed_loop"] = closed_loop_sequence(d, FloatModel(d), STEPS, zstep, 1e-4, seed)
    return out


def _fixed_inputs(fm):
    fy, fz = fm.frac["y"][0], fm.frac["zc"][0]
    bad = 2 ** 31 - 1

    def conv(y, z):
        return ([to_raw(v, fy) if np.isfinite(v) else bad for v in y],
                [to_raw(v, fz) if np.isfinite(v) else -bad for v in z])
    return conv


@pytest.mark.parametrize("axis_kind", ["longitudinal", "lateral"])
def test_fixed_point_c_matches_python_model_bit_for_bit(axis_kind, tmp_path_factory):
    design, axis = _axis(axis_kind)
    c, r = _build(design, axis, "fixed", tmp_path_factory)
    seen = 0
    for kind, (Y, Z, A) in _scenarios(r.discrete, 11).items():
        Uc, Sc, Um, Sm, tc, tm = run_pair(c, FixedModel(r.discrete, r.formats), Y, Z, A, _fixed_inputs(r.formats))
        assert np.array_equal(Uc, Um), f"{kind}: first mismatch at step {int(np.argmax(np.any(Uc != Um, axis=1)))}"
        assert np.array_equal(Sc, Sm), kind
        assert np.array_equal(tc, tm), kind
        seen |= int(np.bitwise_or.reduce(Sm))
    # The sequences exercised the limiters, the input checks and the freezing of adaptation.
    for flag in (POS_LIMITED, RATE_LIMITED, INPUT_FAULT, ADAPT_FROZEN):
        assert seen & flag, hex(flag)


@pytest.mark.parametrize("axis_kind", ["longitudinal", "lateral"])
def test_float32_c_stays_within_tolerance_of_float64_model(axis_kind, tmp_path_factory):
    design, axis = _axis(axis_kind)
    c, r = _build(design, axis, "float32", tmp_path_factory)
    d = r.discrete
    model = FloatModel(d)
    for kind, (Y, Z, A) in _scenarios(d, 12).items():
        Uc, Sc, Um, Sm, tc, tm = run_pair(c, model, Y, Z, A)
        assert np.all(np.isfinite(Uc)), kind
        assert np.max(np.abs(Uc - Um)) <= 2e-3, (kind, float(np.max(np.abs(Uc - Um))))
        assert np.mean(Sc == Sm) >= 0.99, kind
        assert np.max(np.abs(tc - tm)) <= 1e-3 * max(1.0, float(np.max(np.abs(tm)))), kind


@pytest.mark.parametrize("numeric", ["float32", "fixed"])
def test_projection_keeps_theta_within_bound_and_matches_model(numeric, tmp_path_factory):
    design = design_with(ghv_design(), "longitudinal", theta_max=0.05)
    c, r = _build(design, "longitudinal", numeric, tmp_path_factory, tag="_proj")
    d = r.discrete
    Y, Z, A = sequences(d, STEPS, 5, "saturating")
    if numeric == "fixed":
        Uc, Sc, Um, Sm, tc, tm = run_pair(c, FixedModel(d, r.formats), Y, Z, A, _fixed_inputs(r.formats))
        assert np.array_equal(Uc, Um) and np.array_equal(Sc, Sm) and np.array_equal(tc, tm)
        bound = r.formats.ints["theta_max"][0]
        norm = np.sqrt(np.sum(tc.astype(float) ** 2))
    else:
        Uc, Sc, Um, Sm, tc, tm = run_pair(c, FloatModel(d), Y, Z, A)
        assert np.max(np.abs(Uc - Um)) <= 2e-3
        bound, norm = 0.05, float(np.sqrt(np.sum(tc ** 2)))
    assert np.any(Sc & PROJECTED), "the scenario must make the projection act"
    assert norm <= bound


@pytest.mark.parametrize("numeric", ["float32", "fixed"])
def test_update_law_freezes_when_inputs_invalid_or_adapt_off(numeric, tmp_path_factory):
    c, r = _build(ghv_design(), "longitudinal", numeric, tmp_path_factory)
    d = r.discrete
    conv = _fixed_inputs(r.formats) if numeric == "fixed" else (lambda y, z: (y, z))
    c.init()
    y_ok = [0.05]
    for _ in range(50):                       # build up some Theta
        c.step(*conv(y_ok, [0.1]), True)
    theta0 = c.theta().copy()
    assert np.any(theta0 != 0)
    for bad in ([np.nan], [np.inf], [5.0 * d.y_max[0]]):
        u_before = c.out.u[0]
        u, status = c.step(*conv(bad, [0.1]), True)
        assert status & INPUT_FAULT and status & ADAPT_FROZEN
        assert np.array_equal(c.theta(), theta0)
        assert np.isfinite(u[0])
        lo, hi = (d.u_min[0], d.u_max[0])
        scale = 1.0 if numeric == "float32" else 2.0 ** -r.formats.frac["u"][0]
        assert lo <= u[0] * scale <= hi and abs(u[0] - u_before) * scale <= d.du_max[0] * (1 + 1e-6)
    assert c.ctl.y_faults[0] == 3 and c.ctl.counters.input_faults == 3
    u, status = c.step(*conv(y_ok, [0.1]), False)
    assert status & ADAPT_FROZEN and np.array_equal(c.theta(), theta0)


def test_deadzone_stops_adaptation_for_small_errors(tmp_path_factory):
    design = design_with(ghv_design(), "longitudinal", deadzone=1e3)
    c, r = _build(design, "longitudinal", "float32", tmp_path_factory, tag="_dz")
    c.init()
    for _ in range(20):
        _, status = c.step([0.05], [0.1], True)
        assert status & DEADZONE
    assert np.all(c.theta() == 0.0)


def test_trim_is_added_and_limits_apply_to_the_total_command(tmp_path_factory):
    c, r = _build(ghv_design(), "longitudinal", "float32", tmp_path_factory)
    d = r.discrete
    m = FloatModel(d)
    c.init()
    assert c.set_trim([0.0], [29.0]) == 0 and m.set_trim([0.0], [29.0]) == 0
    assert c.set_trim([0.0], [31.0]) != 0 and c.set_trim([np.nan], [0.0]) != 0
    u, status = c.step([0.0], [0.0], False)
    assert u[0] == pytest.approx(29.0, abs=1e-5)
    hit = 0
    for _ in range(200):                      # a large error drives the total onto a limit
        u, status = c.step([-0.9], [0.2], False)
        assert d.u_min[0] <= u[0] <= d.u_max[0]
        hit |= status
    assert hit & POS_LIMITED
    c.init()
    m.init()
    c.set_trim([0.0], [7.8])
    m.set_trim([0.0], [7.8])
    Y, Z, A = sequences(d, 400, 9, "saturating")
    for k in range(400):
        u1, s1 = c.step(Y[k], Z[k], A[k])
        u2, s2 = m.step(Y[k], Z[k], A[k])
        assert abs(u1[0] - u2[0]) <= 2e-3 and d.u_min[0] <= u1[0] <= d.u_max[0]


@pytest.mark.parametrize("numeric", ["float32", "fixed"])
def test_reset_adaptation_zeroes_theta_and_keeps_the_rest(numeric, tmp_path_factory):
    c, r = _build(ghv_design(), "longitudinal", numeric, tmp_path_factory)
    conv = _fixed_inputs(r.formats) if numeric == "fixed" else (lambda y, z: (y, z))
    c.init()
    for _ in range(100):
        c.step(*conv([0.05], [0.1]), True)
    xc, steps = c.xc().copy(), c.ctl.counters.steps
    assert np.any(c.theta() != 0)
    c.fn("reset_adaptation")(c.ctl)
    assert np.all(c.theta() == 0) and np.array_equal(c.xc(), xc) and c.ctl.counters.steps == steps


def _state_bytes(c) -> bytes:
    return bytes(c.ffi.buffer(c.ctl))


@pytest.mark.parametrize("numeric", ["float32", "fixed"])
def test_set_trim_returns_the_named_error_of_each_case_and_leaves_the_state_unchanged(numeric, tmp_path_factory):
    c, r = _build(*_axis("lateral"), numeric, tmp_path_factory)
    k, ffi, api = c.const, c.ffi, r.ir["api"]
    d = r.discrete
    if numeric == "fixed":
        y_ok = [int(s["raw_min"]) for s in api["y"]]
        u_ok = [int(s["raw_max"]) for s in api["u"]]
        y_bad = {"below": int(api["y"][1]["raw_min"]) - 1, "above": int(api["y"][1]["raw_max"]) + 1,
                 "sentinel": c.const[f"{c.prefix.upper()}_SAMPLE_INVALID"]}
        u_bad = {"below": int(api["u"][1]["raw_min"]) - 1, "above": int(api["u"][1]["raw_max"]) + 1}
        assert y_bad["sentinel"] == -2 ** 31
    else:
        y_ok, u_ok = list(d.y_min), list(d.u_max)
        y_bad = {"below": float(np.nextafter(np.float32(d.y_min[1]), np.float32(-np.inf))),
                 "above": float(np.nextafter(np.float32(d.y_max[1]), np.float32(np.inf))),
                 "nan": np.nan, "inf": np.inf}
        u_bad = {"below": d.u_min[1] - 0.01, "above": d.u_max[1] + 0.01, "nan": np.nan}
    model = FixedModel(d, r.formats) if numeric == "fixed" else FloatModel(d)
    c.init()
    for _ in range(5):
        c.step(y_ok, [0] * len(api["z"]), False)
    assert c.set_trim(y_ok, u_ok) == k["CRM_OK"] == model.set_trim(y_ok, u_ok)   # the bounds are inside
    before = _state_bytes(c)
    for case, v in y_bad.items():
        y = list(y_ok)
        y[1] = v
        assert c.set_trim(y, u_ok) == k["CRM_ERR_Y_TRIM_RANGE"] == model.set_trim(y, u_ok), case
        assert _state_bytes(c) == before, case
    for case, v in u_bad.items():
        u = list(u_ok)
        u[1] = v
        assert c.set_trim(y_ok, u) == k["CRM_ERR_U_TRIM_RANGE"] == model.set_trim(y_ok, u), case
        assert _state_bytes(c) == before, case
    yt = ffi.new(f"{c.real}[]", [c._conv(v) for v in y_ok])
    ut = ffi.new(f"{c.real}[]", [c._conv(v) for v in u_ok])
    set_trim = c.fn("set_trim")
    for args in ((ffi.NULL, yt, ut), (c.ctl, ffi.NULL, ut), (c.ctl, yt, ffi.NULL)):
        assert set_trim(*args) == k["CRM_ERR_INVALID_ARGUMENT"]
        assert _state_bytes(c) == before
    codes = {k["CRM_OK"], k["CRM_ERR_INVALID_ARGUMENT"], k["CRM_ERR_Y_TRIM_RANGE"], k["CRM_ERR_U_TRIM_RANGE"]}
    assert len(codes) == 4 and k["CRM_OK"] == 0 and all(e < 0 for e in codes - {0})


@pytest.mark.parametrize("numeric", ["float32", "fixed"])
def test_theta_norm_accessor_agrees_with_numpy_norm_of_the_state(numeric, tmp_path_factory):
    c, r = _build(*_axis("lateral"), numeric, tmp_path_factory)
    d = r.discrete
    conv = _fixed_inputs(r.formats) if numeric == "fixed" else (lambda y, z: (y, z))
    norm = c.ffi.new(f"{c.real} *")
    get = c.fn("get_theta_norm")
    c.init()
    assert get(c.ctl, norm) == c.const["CRM_OK"] and norm[0] == 0
    Y, Z, A = sequences(d, 600, 11, "saturating")
    seen = 0
    for k in range(600):
        c.step(*conv(Y[k], Z[k]), True)
        if k % 7:
            continue
        th = c.theta()
        assert get(c.ctl, norm) == c.const["CRM_OK"]
        if numeric == "fixed":
            ss = int(sum(int(v) ** 2 for v in th.ravel()))
            root = math.isqrt(ss)
            assert norm[0] == root + (0 if root * root == ss else 1)       # the exact ceiling
            assert 0 <= norm[0] - np.linalg.norm(th.astype(float)) < 1.0  # within one LSB of numpy
        else:
            exact = float(np.linalg.norm(th.astype(np.float64)))
            assert abs(norm[0] - exact) <= (th.size + 3) * np.finfo(np.float32).eps * exact
        seen += norm[0] > 0
    assert seen > 10
    assert get(c.ffi.NULL, norm) == c.const["CRM_ERR_INVALID_ARGUMENT"]
    assert get(c.ctl, c.ffi.NULL) == c.const["CRM_ERR_INVALID_ARGUMENT"]


@pytest.mark.parametrize("numeric", ["float32", "fixed"])
def test_adapt_status_and_counters_accessors_report_the_last_step(numeric, tmp_path_factory):
    c, r = _build(*_axis("lateral"), numeric, tmp_path_factory)
    d = r.discrete
    conv = _fixed_inputs(r.formats) if numeric == "fixed" else (lambda y, z: (y, z))
    st = c.ffi.new("crm_adapt_status_t *")
    get = c.fn("get_adapt_status")
    c.init()
    assert get(c.ctl, st) == c.const["CRM_OK"]
    assert not (st.adapting or st.frozen or st.deadzone or st.projected) and st.projections == 0
    Y, Z, A = sequences(d, 800, 12, "faults")
    for k in range(800):
        _, status = c.step(*conv(Y[k], Z[k]), A[k])
        assert get(c.ctl, st) == c.const["CRM_OK"]
        assert st.frozen == bool(status & ADAPT_FROZEN) and st.deadzone == bool(status & DEADZONE)
        assert st.projected == bool(status & PROJECTED)
        assert st.adapting == (not st.frozen and not st.deadzone)
        assert st.projections == c.ctl.counters.projections
    counters = c.fn("get_counters")(c.ctl)
    assert counters == c.ffi.addressof(c.ctl.counters) and counters.steps == 800
    assert c.fn("get_counters")(c.ffi.NULL) == c.ffi.NULL
    assert get(c.ffi.NULL, st) == c.const["CRM_ERR_INVALID_ARGUMENT"] and get(c.ctl, c.ffi.NULL) == c.const["CRM_ERR_INVALID_ARGUMENT"]


def test_fixed_invalid_sample_marker_is_rejected_held_and_counted(tmp_path_factory):
    c, r = _build(*_axis("lateral"), "fixed", tmp_path_factory)
    invalid = c.const[f"{c.prefix.upper()}_SAMPLE_INVALID"]
    api = r.ir["api"]
    y_ok = [(int(s["raw_min"]) + int(s["raw_max"])) // 2 + 1000 for s in api["y"]]
    c.init()
    u_ok, status = c.step(y_ok, [0], True)
    assert not status & INPUT_FAULT
    for i in range(len(y_ok)):
        y = list(y_ok)
        y[i] = invalid
        before = (c.ctl.y_faults[i], c.ctl.counters.input_faults, c.theta().copy())
        _, status = c.step(y, [0], True)
        assert status & INPUT_FAULT and status & ADAPT_FROZEN
        assert c.ctl.y_faults[i] == before[0] + 1 and c.ctl.counters.input_faults == before[1] + 1
        assert np.array_equal(c.theta(), before[2])
        assert c.ctl.y_hold[i] == y_ok[i]                      # the last accepted value is held
    _, status = c.step(y_ok, [invalid], True)
    assert status & INPUT_FAULT and c.ctl.z_faults[0] == 1


# ---- the same step built with other compiler flags (firmware/README.md, "Compiler flags") ---------------------

_GEN: dict = {}


def _compiled_with(axis_kind, numeric, flags, tmp_path_factory):
    """The generated step of one test axis compiled with extra compiler flags (one generation per axis and
    back-end), and its generated result."""
    if "-mfma" in flags and not host_has_fma():
        pytest.skip("this host has no FMA unit: -mfma code cannot run here")
    key = (axis_kind, numeric)
    if key not in _GEN:
        design, axis = _axis(axis_kind)
        gen = generate(design, numeric=numeric, axes=[axis])
        _GEN[key] = (write(gen, tmp_path_factory.mktemp(f"{axis}_{numeric}_flags")), gen.axes[0])
    out, r = _GEN[key]
    return Compiled(out, r.ir, extra_cflags=tuple(flags)), r


def _edge_sequence(d, steps: int = 120):
    """Zeros, negative zeros and subnormals from the zero state, then a small command step: where a flag that
    drops the sign of zero or flushes subnormals would show."""
    Y, Z, A = np.zeros((steps, d.ell)), np.zeros((steps, d.n_e)), np.ones(steps, dtype=bool)
    third = steps // 3
    A[:third:2] = False
    Y[third:2 * third], Z[third:2 * third] = -0.0, -0.0
    Y[2 * third:] = 1e-40 * (-1.0) ** np.arange(steps - 2 * third)[:, None]
    Z[2 * third:] = -1e-41
    Z[-third // 2:] = 0.01 * d.z_max
    return Y, Z, A


def _float32_bits(c, seqs) -> list[tuple]:
    """Every command and status word, and Theta and x_c after each sequence, as float32 bit patterns."""
    out = []
    for Y, Z, A in seqs:
        c.init()
        for k in range(len(A)):
            u, status = c.step(Y[k], Z[k], A[k])
            out.append((np.asarray(u, np.float32).view(np.uint32).tobytes(), status))
        out.append((np.asarray(c.theta(), np.float32).view(np.uint32).tobytes(),
                    np.asarray(c.xc(), np.float32).view(np.uint32).tobytes()))
    return out


@pytest.mark.parametrize("flags", BIT_EXACT_FLAGS, ids=flag_id)
@pytest.mark.parametrize("axis_kind", ["longitudinal", "lateral"])
def test_float32_step_built_with_an_accepted_math_flag_is_bit_for_bit_the_default_build(axis_kind, flags,
                                                                                      tmp_path_factory):
    """-freciprocal-math, -fno-signed-zeros, -fno-trapping-math, -fno-math-errno, PX4's four together, and
    -ffast-math -fno-fast-math (the per-file override for a firmware built with -ffast-math): the same command,
    status, Theta and CRM state bits as the default build, on every back-to-back scenario and on signed zeros and
    subnormals."""
    base, r = _compiled_with(axis_kind, "float32", (), tmp_path_factory)
    c, _ = _compiled_with(axis_kind, "float32", flags, tmp_path_factory)
    seqs = [*_scenarios(r.discrete, 12).values(), _edge_sequence(r.discrete)]
    want, got = _float32_bits(base, seqs), _float32_bits(c, seqs)
    assert len(got) == len(want) > 6000
    assert got == want, f"first difference at record {next(k for k, (a, b) in enumerate(zip(got, want)) if a != b)}"


@pytest.mark.parametrize("flags", TOLERANCE_FLAGS, ids=flag_id)
@pytest.mark.parametrize("axis_kind", ["longitudinal", "lateral"])
def test_float32_step_built_with_reassociation_or_contraction_stays_within_the_float32_tolerance(axis_kind, flags,
                                                                                              tmp_path_factory):
    """-fassociative-math (with the two flags it needs), -funsafe-math-optimizations, -ffast-math
    -fno-finite-math-only and -ffp-contract=fast with an FMA unit change float32 rounding (not bit for bit the
    default build: nor the Cortex-M4F's PIL twin, built with -ffp-contract=off), yet stay within the tolerance of
    the float32 back-to-back test against the float64 model, every command within its position and rate limits."""
    c, r = _compiled_with(axis_kind, "float32", flags, tmp_path_factory)
    d = r.discrete
    # prev +- du rounded to float32: at most half a float32 spacing at the largest surface limit beyond du
    rate_slack = float(np.spacing(np.float32(np.max(np.abs([d.u_min, d.u_max]))))) / 2.0
    for kind, (Y, Z, A) in _scenarios(d, 12).items():
        Uc, Sc, Um, Sm, tc, tm = run_pair(c, FloatModel(d), Y, Z, A)
        assert np.all(np.isfinite(Uc)), kind
        assert np.max(np.abs(Uc - Um)) <= 2e-3, (kind, float(np.max(np.abs(Uc - Um))))
        assert np.mean(Sc == Sm) >= 0.99, kind
        assert np.max(np.abs(tc - tm)) <= 1e-3 * max(1.0, float(np.max(np.abs(tm)))), kind
        assert np.all(Uc >= d.u_min) and np.all(Uc <= d.u_max), kind
        assert np.all(np.abs(np.diff(Uc, axis=0)) <= d.du_max + rate_slack), kind


@pytest.mark.parametrize("flags", [(f,) for f in sorted(REFUSED_FLOAT32_FLAGS)] + [PX4_MATH_FLAGS], ids=flag_id)
@pytest.mark.parametrize("axis_kind", ["longitudinal", "lateral"])
def test_fixed_point_step_built_with_any_float_flag_matches_the_model_bit_for_bit(axis_kind, flags, tmp_path_factory):
    """The fixed-point back-end has no float: the flags the float32 part refuses, and PX4's, leave it exact."""
    c, r = _compiled_with(axis_kind, "fixed", flags, tmp_path_factory)
    for kind, (Y, Z, A) in _scenarios(r.discrete, 11).items():
        Uc, Sc, Um, Sm, tc, tm = run_pair(c, FixedModel(r.discrete, r.formats), Y, Z, A, _fixed_inputs(r.formats))
        assert np.array_equal(Uc, Um) and np.array_equal(Sc, Sm) and np.array_equal(tc, tm), kind
