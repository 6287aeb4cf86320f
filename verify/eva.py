"""Frama-C Eva on the generated step functions (the overflow proof), P_set_trim and the accessors.

For every axis of the SIL's design and each back-end, a driver is rendered from the codegen manifest
(``build/verify/eva/<numeric>/<prefix>_driver.c``): the controller state is set to every value it can hold
and the inputs to every value the bus can deliver, then one step runs and ACSL assertions state what the
step must guarantee. Eva (abstract interpretation, sound for the analysed machine model) then either proves
that no run of the step from such a state has undefined behaviour, or reports an alarm where it could not.

Fixed point, state ``bounds`` (gated):

- state: x_c within the manifest's box (generator/codegen/fixedpoint.py: the box that one step maps into
  itself for every admissible input, ``xc_box_invariant``), Theta entry-wise within +-theta_max (the step
  clamps each entry before it stores it and the projection only shrinks), u_prev within the surface limits,
  held inputs within their declared ranges (only checked values are held), the trim within its declared range
  (``P_set_trim`` refuses others), ``limited``/``primed`` false or true, every counter and the last status
  word over the whole uint32 range (the driver sets the private fields too: it is a white-box proof);
- inputs: y and z_cmd over the whole int32 range, which contains the declared ranges and every value outside
  them that the flight code must reject (``P_SAMPLE_INVALID`` = INT32_MIN included), adapt false or true;
- checked: signed overflow, shifts, out-of-bounds accesses, uninitialised reads, invalid pointers (Eva's
  default alarms) and, with ``-warn-signed-downcast``, every narrowing conversion that changes a value;
- asserted after the step: each command within its position limits and within one rate step of the last
  command; the rate limiter's state u_prev within the position limits; each Theta entry within +-theta_max;
  each held input within its declared range; each x_c back in its starting box. Together: the state the step leaves satisfies the assumptions the step started from, so
  the one-step proof holds for every step of a flight;
- no saturation alters the algorithm: the step is analysed in a copy whose every saturating call asserts
  that its exact result fits int32 (instrument_saturations; the sites a clamp follows are reported).

Fixed point, state ``any`` (gated on no alarm): x_c anywhere in int32, the rest as above: no run-time error
from any state, whatever the state's history.

float32 (gated: no alarm, commands finite and within limits): the same state box, finite inputs over the
whole float range (Eva alarms on any non-finite intermediate, ``-warn-special-float non-finite``), the same
assertions; those that stay unknown are listed in UNPROVED_FLOAT32 with the reason.

P_set_trim and the accessors (gated; render_api_driver, one run per axis and state of API_STATES, about a
second each): the state is an ``extern const`` object that ``-lib-entry`` leaves with every byte any value.
It is read-only, so a write to it is an alarm (an invalid memcpy precondition counts: every precondition of a
called function must be proved): set_trim's error paths run on it, which proves that a refused call leaves
the state unchanged (Eva's relational domains cannot prove "equal to a copy" of a state this wide). Its
inputs are split into cases whose union is every input (a NULL argument; each y_trim[k] and u_trim[k] below
or above its range, float32 from any bits also +-Inf; all within range) and each case asserts the code the
header names. The accessors read a copy with its bool fields false or true; they must refuse NULL arguments,
give a norm >= 0 (fixed: saturated at INT32_MAX beyond the bound; float32 from finite values: finite; from any
bits: never NaN), and get_counters the state's own counters. NaN trims are left to the step fuzzer: Eva 25
evaluates a comparison with NaN to "true or false".

Machine model: x86_32 (ILP32, the data model of a Cortex-M with the arm-none-eabi ABI: int and long 32 bits,
long long 64). Exit status: 0 if every run passes its gate; 1 otherwise; 2 if Eva could not run.
"""

from __future__ import annotations

import argparse
import csv
import math
import re
import subprocess
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path

from generator import contract
from generator.codegen.literals import f32_literal

from .common import (DESIGN, NUMERICS, OUT, VerifyError, axis_names, c_num, codegen, declared_ranges, manifest, need,
                     rel)

MACHDEP = "x86_32"
# "out.u - prev within one rate step" relates two values; Eva's interval domain (and its octagons, which do
# not follow the value through crm_limit_q and the memcpy of the state) cannot prove it, so its status is
# reported, not gated. The fuzzers assert it on every execution (verify/fuzz/fuzz_step.c).
RELATIONAL = "_within_rate"
# The post-step assertions that x_c is back in its starting box (the invariant of the range analysis).
INVARIANT = "_in_box_after_step"
# float32 assertions reported, not gated, and why Eva leaves them unknown
UNPROVED_FLOAT32 = (
    ("_within_bound", "Theta after the projection: the bound follows from the scale factor and the sum of "
     "squares together, a relation Eva's non-relational float domain does not keep"),
    (INVARIANT, "x_c back in its box: float32 rounding of each row (about 1e-7 relative) is amplified by up to "
     "1 / (1 - rho(|A_mm|)) (1.7e3 to 6.9e3 on the GHV axes), more than the box's 1e-6 margin"),
    (RELATIONAL, "relational, as in fixed point"),
)
NO_SAT = "_never_saturates"                 # gated
CLAMPED = "_saturates_before_a_clamp"      # reported: see CLAMPED_NEXT
# The fixed-point run from the box analyses a copy of the generated source in which every saturating call
# (crm_rshift_rnd64, crm_add_sat32, crm_sub_sat32) goes through a wrapper that asserts its exact result
# already fits int32: within the declared ranges the saturations must never alter the algorithm. Two kinds of
# site may saturate without altering it, because a clamp to a much narrower range follows at once (and a
# saturation to +-2^31 keeps the sign, so saturate-then-clamp equals clamp): the control law's sum
# (u_trim + u, then the position limit, |limit| < 2^30 raw) and the Theta increment (then the clamp to
# +-theta_max, 2 theta_max < 2^31 raw). Each site's status is reported; the others are gated.
SATURATING = ("crm_rshift_rnd64", "crm_add_sat32", "crm_sub_sat32")
CLAMPED_NEXT = (("uc[", "the position limit (crm_limit_q) follows"),
                ("crm_add_sat32(ctl->u_trim", "the position limit (crm_limit_q) follows"),
                ("k_theta_shift", "the clamp to +-theta_max follows"))
EVA_FLAGS = ["-eva", "-eva-precision", "5", "-warn-signed-downcast", "-warn-special-float", "non-finite",
             "-eva-warn-undefined-pointer-comparison", "pointer"]


@dataclass
class EvaResult:
    numeric: str
    prefix: str
    state: str
    alarms: int
    alarm_lines: list[str]
    assertions: dict[str, str]          # name -> Valid / Unknown / Invalid
    kernel_errors: int
    eva_errors: int
    seconds: float
    log: Path
    final: list[str] = field(default_factory=list)
    sat_sites: list = field(default_factory=list)

    box_invariant: bool = False         # the manifest's x_c bounds are a box one step maps into itself
    kind: str = "step"                  # "step" (render_driver) or "api" (render_api_driver)
    preconditions_open: int = 0         # preconditions of called functions not proved (unknown or invalid)

    @property
    def function(self) -> str:
        """What the run analyses, as the report names it."""
        if self.kind == "api":
            return f"{self.prefix}_set_trim, _get_theta_norm, _get_adapt_status, _get_counters"
        return f"{self.prefix}_step"

    @property
    def gated(self) -> dict[str, str]:
        """The assertions the verdict needs. Fixed point from the box: all but the relational rate-limit ones
        (RELATIONAL) and the saturations a clamp follows (CLAMPED). float32: what the README claims, commands
        finite and within their limits (the others are reported, with the reason they stay unproved, in
        UNPROVED_FLOAT32). Fixed point from any state: none (the gate is no alarm: no run-time error)."""
        if self.kind == "api":
            return {k: v for k, v in self.assertions.items() if not k.endswith(tuple(x for x, _ in API_UNGATED))}
        if self.state == "any":
            return {}
        if self.numeric == "float32":
            return {k: v for k, v in self.assertions.items() if k.endswith(("_finite", "_within_limits"))}
        return {k: v for k, v in self.assertions.items() if not k.endswith((RELATIONAL, CLAMPED))}

    @property
    def proven(self) -> bool:
        """Every run is gated: no alarm, no analyser error, every gated assertion valid; and, for the fixed
        point from the box, the box is the invariant one (else a one-step proof says nothing of step two)."""
        clean = self.alarms == 0 and self.kernel_errors == 0 and self.eva_errors == 0
        if self.kind == "api":
            # a write to the read-only state is a precondition of memcpy or an alarm: both gated
            return clean and self.preconditions_open == 0 and bool(self.gated) and \
                all(v == "Valid" for v in self.gated.values())
        if self.state == "any":
            return clean
        ok = clean and bool(self.gated) and all(v == "Valid" for v in self.gated.values())
        return ok and (self.box_invariant or self.numeric == "float32")


def _raw_range(lo: float, hi: float, frac: int) -> tuple[int, int]:
    """Raw interval that contains [lo, hi] in a format with ``frac`` fractional bits (a superset: sound)."""
    return math.floor(lo * 2.0 ** frac), math.ceil(hi * 2.0 ** frac)


def render_driver(m: contract.Manifest, axis: str, bounds: dict, state: str = "bounds") -> str:
    """The driver for one axis. ``bounds`` is the fixed back-end's ``formats`` table (range analysis)."""
    ax = m.axis(axis).raw
    p, P = ax["prefix"], ax["prefix"].upper()
    d = ax["dims"]
    sig = ax["signals"]
    fixed = m.numeric == "fixed"
    rate_hz = m.rate_hz
    theta_max = float(bounds["theta"][0]["bound"])
    L = [f"/* Frama-C Eva driver of {p}_step ({m.numeric}), rendered by verify/eva.py from the codegen manifest",
         f" * of {m.design_file} -- do not edit. Contract and reasoning: verify/eva.py. */",
         "#include \"__fc_builtin.h\"", "#include <float.h>", "#include <stdbool.h>", "#include <stdint.h>", f"#include \"{p}.h\"", "",
         f"static {p}_t ctl;", "", "int main(void)", "{", f"    {p}_in_t in;", f"    {p}_out_t out;",
         f"    {p}_real_t prev[{P}_NU];", "    unsigned i;", f"    {p}_init(&ctl);"]
    if fixed:
        fr = {k: [e["frac_bits"] for e in bounds[k]] for k in ("y", "zc", "u", "theta")}
        th = math.floor(theta_max * 2.0 ** fr["theta"][0])
        if state == "any":
            L.append("    /* state: x_c anywhere in int32 (beyond the range analysis) */")
            L.append(f"    for (i = 0u; i < {P}_NC; ++i) {{ ctl.xc[i] = Frama_C_interval(INT32_MIN, INT32_MAX); }}")
        else:
            L.append("    /* state: x_c within the range analysis' bounds (raw, rounded outward) */")
            for i, b in enumerate(bounds["xc"]):
                r = min(math.ceil(b["bound"] * 2.0 ** b["frac_bits"]), 2**31 - 1)
                L.append(f"    ctl.xc[{i}] = Frama_C_interval({-r}, {r});")
        for i in range(d["NX"]):
            for j in range(d["NU"]):
                L.append(f"    ctl.theta[{i}][{j}] = Frama_C_interval({-th}, {th});")
        for j, u in enumerate(sig["u"]):
            lo, hi = _raw_range(u["min"], u["max"], fr["u"][j])
            L.append(f"    ctl.u_prev[{j}] = Frama_C_interval({lo}, {hi});")
            L.append(f"    ctl.u_trim[{j}] = Frama_C_interval({lo}, {hi});")
        for i, y in enumerate(sig["y"]):
            lo, hi = _raw_range(y["min"], y["max"], fr["y"][i])
            L.append(f"    ctl.y_hold[{i}] = Frama_C_interval({lo}, {hi});")
            L.append(f"    ctl.y_trim[{i}] = Frama_C_interval({lo}, {hi});")
        for i, z in enumerate(sig["z"]):
            lo, hi = _raw_range(z["cmd_min"], z["cmd_max"], fr["zc"][i])
            L.append(f"    ctl.z_hold[{i}] = Frama_C_interval({lo}, {hi});")
        L.append(f"    for (i = 0u; i < {P}_NY; ++i) {{ in.y[i] = Frama_C_interval(INT32_MIN, INT32_MAX); }}")
        L.append(f"    for (i = 0u; i < {P}_NZ; ++i) {{ in.z_cmd[i] = Frama_C_interval(INT32_MIN, INT32_MAX); }}")
    else:
        L.append("    /* state: x_c within the range analysis' bounds */")
        for i, b in enumerate(bounds["xc"]):
            lo, hi = c_num(-b["bound"], outward=True), c_num(b["bound"], outward=True)
            L.append(f"    ctl.xc[{i}] = Frama_C_float_interval({lo}, {hi});")
        for i in range(d["NX"]):
            for j in range(d["NU"]):
                L.append(f"    ctl.theta[{i}][{j}] = Frama_C_float_interval({c_num(-theta_max)}, {c_num(theta_max)});")
        for j, u in enumerate(sig["u"]):
            L.append(f"    ctl.u_prev[{j}] = Frama_C_float_interval({c_num(u['min'])}, {c_num(u['max'])});")
            L.append(f"    ctl.u_trim[{j}] = Frama_C_float_interval({c_num(u['min'])}, {c_num(u['max'])});")
        for i, y in enumerate(sig["y"]):
            L.append(f"    ctl.y_hold[{i}] = Frama_C_float_interval({c_num(y['min'])}, {c_num(y['max'])});")
            L.append(f"    ctl.y_trim[{i}] = Frama_C_float_interval({c_num(y['min'])}, {c_num(y['max'])});")
        for i, z in enumerate(sig["z"]):
            L.append(f"    ctl.z_hold[{i}] = Frama_C_float_interval({c_num(z['cmd_min'])}, {c_num(z['cmd_max'])});")
        L.append("    /* inputs: any finite float */")
        L.append(f"    for (i = 0u; i < {P}_NY; ++i) {{ in.y[i] = Frama_C_float_interval(-FLT_MAX, FLT_MAX); }}")
        L.append(f"    for (i = 0u; i < {P}_NZ; ++i) {{ in.z_cmd[i] = Frama_C_float_interval(-FLT_MAX, FLT_MAX); }}")
    L += ["    ctl.limited = (Frama_C_interval(0, 1) != 0);",
          "    ctl.primed = (Frama_C_interval(0, 1) != 0);",
          "    ctl.last_status = Frama_C_unsigned_int_interval(0u, UINT32_MAX);",
          "    ctl.counters.steps = Frama_C_unsigned_int_interval(0u, UINT32_MAX);",
          "    ctl.counters.input_faults = Frama_C_unsigned_int_interval(0u, UINT32_MAX);",
          "    ctl.counters.limited_steps = Frama_C_unsigned_int_interval(0u, UINT32_MAX);",
          "    ctl.counters.projections = Frama_C_unsigned_int_interval(0u, UINT32_MAX);",
          "    ctl.counters.integrator_held = Frama_C_unsigned_int_interval(0u, UINT32_MAX);",
          f"    for (i = 0u; i < {P}_NY; ++i) {{ ctl.y_faults[i] = Frama_C_unsigned_int_interval(0u, UINT32_MAX); }}",
          f"    for (i = 0u; i < {P}_NZ; ++i) {{ ctl.z_faults[i] = Frama_C_unsigned_int_interval(0u, UINT32_MAX); }}",
          "    in.adapt = (Frama_C_interval(0, 1) != 0);",
          "    /* the rate limiter starts from the trim on the first step, from the last command after */",
          f"    for (i = 0u; i < {P}_NU; ++i) {{ prev[i] = ctl.primed ? ctl.u_prev[i] : ctl.u_trim[i]; }}",
          f"    {p}_step(&ctl, &in, &out);"]
    for j, u in enumerate(sig["u"]):
        du = float(u["rate_max"]) / rate_hz
        if fixed:
            lo, hi = _raw_range(u["min"], u["max"], fr["u"][j])
            dur = math.ceil(du * 2.0 ** fr["u"][j])
            L.append(f"    /*@ assert u{j}_within_limits: {lo} <= out.u[{j}] <= {hi}; */")
            L.append(f"    /*@ assert u{j}_within_rate: -{dur} <= out.u[{j}] - prev[{j}] <= {dur}; */")
        else:
            L.append(f"    /*@ assert u{j}_finite: \\is_finite(out.u[{j}]); */")
            L.append(f"    /*@ assert u{j}_within_limits: {u['min']!r} <= out.u[{j}] <= {u['max']!r}; */")
            # one float32 ulp of the limit of slack: prev +- du is rounded
            L.append(f"    /*@ assert u{j}_within_rate: -{du * (1 + 2e-7)!r} <= out.u[{j}] - prev[{j}] <= "
                     f"{du * (1 + 2e-7)!r}; */")
    # the rate limiter's state is back in the box it started from (within the position limits), as the next
    # step's proof assumes
    for j, u in enumerate(sig["u"]):
        if fixed:
            lo, hi = _raw_range(u["min"], u["max"], fr["u"][j])
        else:
            lo, hi = repr(u["min"]), repr(u["max"])
        L.append(f"    /*@ assert u_prev{j}_within_limits: {lo} <= ctl.u_prev[{j}] <= {hi}; */")
    # float32: the step accepts what lies within the float32 roundings of the declared bounds (3.2f is above
    # 3.2), so that is the range a held input is asserted to be in
    held = [("y", "y_hold", "y", "min", "max", i, sig_i) for i, sig_i in enumerate(sig["y"])] + \
           [("z", "z_hold", "zc", "cmd_min", "cmd_max", i, sig_i) for i, sig_i in enumerate(sig["z"])]
    for tag, field_, fmt, kmin, kmax, i, sg in held:
        if fixed:
            lo, hi = _raw_range(sg[kmin], sg[kmax], fr[fmt][i])
        else:
            lo, hi = c_num(sg[kmin]), c_num(sg[kmax])
        L.append(f"    /*@ assert {tag}{i}_held_in_range: {lo} <= ctl.{field_}[{i}] <= {hi}; */")
    if state == "bounds":
        # The invariant: the state the step leaves is back in the box it started from (x_c; Theta, u_prev and
        # the held inputs are asserted above), so the one-step proof carries over to every later step.
        for i, b in enumerate(bounds["xc"]):
            if fixed:
                r = min(math.ceil(b["bound"] * 2.0 ** b["frac_bits"]), 2**31 - 1)
                L.append(f"    /*@ assert xc{i}{INVARIANT}: {-r} <= ctl.xc[{i}] <= {r}; */")
            else:
                lo, hi = c_num(-b["bound"], outward=True), c_num(b["bound"], outward=True)
                L.append(f"    /*@ assert xc{i}{INVARIANT}: {lo} <= ctl.xc[{i}] <= {hi}; */")
    for i in range(d["NX"]):
        for j in range(d["NU"]):
            lim = th if fixed else repr(theta_max * (1 + 1e-6))
            L.append(f"    /*@ assert theta{i}_{j}_within_bound: -{lim} <= ctl.theta[{i}][{j}] <= {lim}; */")
    L += ["    return 0;", "}", ""]
    return "\n".join(L)


# The accessors and P_set_trim, analysed from any state (render_api_driver). The state is an `extern const`
# object that -lib-entry leaves with every byte any value: read-only, so a write to it is an alarm (the
# accessors, and P_set_trim on every error, must not write the state); P_set_trim's success case writes to a
# copy. float32 runs twice: every float field finite (non-finite results are alarms, the norm must be finite)
# and every field any bit pattern, NaN and infinities included (non-finite values are then not alarms; the
# contract still excludes a NaN norm).
API_STATES = {"fixed": ("any",), "float32": ("any", "any-bits")}
API_EVA_FLAGS = ["-lib-entry"]
# API assertions reported, not gated, and why Eva leaves them unknown
API_UNGATED = (
    ("_for_theta_within_bound", "the bit-by-bit integer square root (32 iterations) loses the bound in Eva's "
     "intervals; the step fuzzer checks the exact ceiling of the square root on every step"),
)


def _f32_next(v: float, up: bool) -> str:
    """The float32 neighbour of float32(v), above or below it, as a C literal (exact: 9 significant digits)."""
    import numpy as np
    f = np.float32(v)
    n = np.nextafter(f, np.float32(np.inf) if up else np.float32(-np.inf))
    return f32_literal(float(n))


def render_api_driver(m: contract.Manifest, axis: str, bounds: dict, state: str = "any") -> str:
    """The driver of one axis' P_set_trim and accessors from any state (see API_STATES).

    P_set_trim's inputs are split into cases whose union is every input: a NULL argument; y_trim[k] outside
    its range for each k (the rest any); every y_trim within range and u_trim[k] outside for each k; all within
    range. Each case asserts the code the header promises; the error cases run on the read-only state."""
    ax = m.axis(axis).raw
    p, P = ax["prefix"], ax["prefix"].upper()
    d = ax["dims"]
    fixed = m.numeric == "fixed"
    bits = state == "any-bits"
    rng = declared_ranges(ax, bounds, fixed)
    real = f"{p}_real_t"
    L = [f"/* Frama-C Eva driver of {p}_set_trim and the accessors ({m.numeric}, state {state}), rendered by",
         f" * verify/eva.py from the codegen manifest of {m.design_file} -- do not edit. Contract: verify/eva.py. */",
         "#include \"__fc_builtin.h\"", "#include <float.h>", "#include <math.h>", "#include <stdbool.h>",
         "#include <stddef.h>",
         "#include <stdint.h>", f"#include \"{p}.h\"", "",
         f"extern const {p}_t any_state;   /* -lib-entry: every byte any value; read-only */",
         f"static {p}_t ctl;", ""]
    if fixed:
        L += [f"static {real} any(void) {{ return Frama_C_interval(INT32_MIN, INT32_MAX); }}",
              f"static {real} within({real} lo, {real} hi) {{ return Frama_C_interval(lo, hi); }}"]
    else:
        if bits:
            L += ["static float any(void) { float v; Frama_C_make_unknown((char *)&v, sizeof v); return v; }"]
        else:
            L += ["static float any(void) { return Frama_C_float_interval(-FLT_MAX, FLT_MAX); }"]
        L += ["static float within(float lo, float hi) { return Frama_C_float_interval(lo, hi); }"]

    def _outside(side: str, lo: str, hi: str, blo: str, bhi: str, fixed: bool) -> str:
        if side == "below":
            return f"Frama_C_interval(INT32_MIN, {lo} - 1)" if fixed else f"Frama_C_float_interval(-FLT_MAX, {blo})"
        if side == "above":
            return f"Frama_C_interval({hi} + 1, INT32_MAX)" if fixed else f"Frama_C_float_interval({bhi}, FLT_MAX)"
        return {"plus_inf": "INFINITY", "minus_inf": "-INFINITY"}[side]

    def lim(name: str, k: int) -> tuple[str, str, str, str]:
        lo, hi = rng[name][0][k], rng[name][1][k]
        if fixed:
            return str(lo), str(hi), str(lo), str(hi)
        return c_num(lo), c_num(hi), _f32_next(lo, False), _f32_next(hi, True)

    def fill(arr: str, name: str, n: int, how: str, bad: int = -1, side: str = "") -> list[str]:
        out = []
        for k in range(n):
            lo, hi, blo, bhi = lim(name, k)
            if k == bad:
                out.append(f"        {arr}[{k}] = {_outside(side, lo, hi, blo, bhi, fixed)};")
            elif how == "within":
                out.append(f"        {arr}[{k}] = within({lo}, {hi});")
            else:
                out.append(f"        {arr}[{k}] = any();")
        return out

    ro = f"(({p}_t *)&any_state)"
    L += ["", "int main(void)", "{", f"    {real} yt[{P}_NY];", f"    {real} ut[{P}_NU];", "    int32_t rc;",
          "    unsigned i;", f"    {real} norm;", "    crm_adapt_status_t st;", "    const crm_counters_t *cnt;",
          f"    const {p}_t *s;", "",
          "    /* P_set_trim: a NULL argument (at least one), the rest any; on the read-only state */",
          "    {", "        bool cn = (Frama_C_interval(0, 1) != 0);", "        bool yn = (Frama_C_interval(0, 1) != 0);",
          "        bool un = !cn && !yn ? true : (Frama_C_interval(0, 1) != 0);",
          *fill("yt", "y", d["NY"], "any"), *fill("ut", "u", d["NU"], "any"),
          f"        rc = {p}_set_trim(cn ? NULL : {ro}, yn ? NULL : yt, un ? NULL : ut);",
          "        /*@ assert set_trim_null_is_invalid_argument: rc == CRM_ERR_INVALID_ARGUMENT; */", "    }"]
    # float32 from any bits: the infinities too. Not NaN: Eva evaluates a comparison with NaN to "true or false"
    # (25.0), so it cannot follow the check; the step fuzzer feeds NaN trims and checks the code and the state.
    sides = ("below", "above", "plus_inf", "minus_inf") if bits else ("below", "above")
    for k in range(d["NY"]):
        for side in sides:
            L += [f"    /* P_set_trim: y_trim[{k}] {side} its range, the rest any; on the read-only state */", "    {",
                  *fill("yt", "y", d["NY"], "any", bad=k, side=side), *fill("ut", "u", d["NU"], "any"),
                  f"        rc = {p}_set_trim({ro}, yt, ut);",
                  f"        /*@ assert set_trim_y{k}_{side}_is_y_trim_range: rc == CRM_ERR_Y_TRIM_RANGE; */", "    }"]
    for k in range(d["NU"]):
        for side in sides:
            L += [f"    /* P_set_trim: y_trim within range, u_trim[{k}] {side} its range, the rest any; on the "
                  "read-only state */",
                  "    {", *fill("yt", "y", d["NY"], "within"), *fill("ut", "u", d["NU"], "any", bad=k, side=side),
                  f"        rc = {p}_set_trim({ro}, yt, ut);",
                  f"        /*@ assert set_trim_u{k}_{side}_is_u_trim_range: rc == CRM_ERR_U_TRIM_RANGE; */", "    }"]
    L += ["    /* P_set_trim: everything within range; on a copy of the state (bool fields false or true) */", "    {",
          "        ctl = any_state;", "        ctl.limited = (Frama_C_interval(0, 1) != 0);",
          "        ctl.primed = (Frama_C_interval(0, 1) != 0);",
          *fill("yt", "y", d["NY"], "within"), *fill("ut", "u", d["NU"], "within"),
          f"        rc = {p}_set_trim(&ctl, yt, ut);",
          "        /*@ assert set_trim_within_range_is_ok: rc == CRM_OK; */"]
    for k in range(d["NY"]):
        lo, hi, _, _ = lim("y", k)
        L.append(f"        /*@ assert set_trim_stores_y{k}_in_range: {lo} <= ctl.y_trim[{k}] <= {hi} && "
                 f"{lo} <= ctl.y_hold[{k}] <= {hi}; */")
    for k in range(d["NU"]):
        lo, hi, _, _ = lim("u", k)
        L.append(f"        /*@ assert set_trim_stores_u{k}_in_range: {lo} <= ctl.u_trim[{k}] <= {hi}; */")
    L.append("    }")
    # the accessors: on the read-only state, except float32 from finite values (a copy whose floats are set)
    L += ["    /* the accessors: a copy of the state with its bool fields false or true (a _Bool holds no other",
          "     * value)" + ("" if fixed or bits else ", every float field any finite value") + " */",
          "    ctl = any_state;", "    ctl.limited = (Frama_C_interval(0, 1) != 0);",
          "    ctl.primed = (Frama_C_interval(0, 1) != 0);"]
    if not (fixed or bits):
        L += [
              f"    for (i = 0u; i < {P}_NC; ++i) {{ ctl.xc[i] = any(); }}",
              f"    for (i = 0u; i < {P}_NU; ++i) {{ ctl.u_trim[i] = any(); ctl.u_prev[i] = any(); }}",
              f"    for (i = 0u; i < {P}_NY; ++i) {{ ctl.y_trim[i] = any(); ctl.y_hold[i] = any(); }}",
              f"    for (i = 0u; i < {P}_NZ; ++i) {{ ctl.z_hold[i] = any(); }}",
              f"    for (i = 0u; i < {P}_NX; ++i) {{",
              f"        unsigned j;", f"        for (j = 0u; j < {P}_NU; ++j) {{ ctl.theta[i][j] = any(); }}", "    }"]
    L.append("    s = &ctl;")
    sentinel = "12345" if fixed else "12345.0f"
    L += [f"    norm = {sentinel};", f"    rc = {p}_get_theta_norm(NULL, &norm);",
          f"    /*@ assert theta_norm_null_state_is_invalid_argument: rc == CRM_ERR_INVALID_ARGUMENT && norm == {sentinel}; */",
          f"    rc = {p}_get_theta_norm(s, NULL);",
          "    /*@ assert theta_norm_null_out_is_invalid_argument: rc == CRM_ERR_INVALID_ARGUMENT; */",
          f"    rc = {p}_get_theta_norm(s, &norm);",
          "    /*@ assert theta_norm_ok: rc == CRM_OK; */"]
    if fixed:
        L.append("    /*@ assert theta_norm_nonnegative: 0 <= norm; */")
        th = math.floor(float(bounds["theta"][0]["bound"]) * 2.0 ** bounds["theta"][0]["frac_bits"])
        nth = d["NX"] * d["NU"]
        bound = math.isqrt(nth * th * th - 1) + 1 if th else 0     # ceil(sqrt(NX NU) th): the ball's worst case
        L += ["    /* a Theta within its bound (each entry within +-theta_max, raw): the norm within sqrt(NX NU)",
              "     * theta_max, rounded up */",
              f"    for (i = 0u; i < {P}_NX; ++i) {{",
              "        unsigned j;",
              f"        for (j = 0u; j < {P}_NU; ++j) {{ ctl.theta[i][j] = Frama_C_interval({-th}, {th}); }}", "    }",
              f"    rc = {p}_get_theta_norm(&ctl, &norm);",
              f"    /*@ assert theta_norm_within_bound_for_theta_within_bound: rc == CRM_OK && 0 <= norm <= {bound}; */"]
    elif bits:
        L.append("    /*@ assert theta_norm_not_nan_and_nonnegative: norm >= 0.0f; */")
    else:
        L.append("    /*@ assert theta_norm_finite_and_nonnegative: \\is_finite(norm) && norm >= 0.0f; */")
    L += [f"    rc = {p}_get_adapt_status(NULL, &st);",
          "    /*@ assert adapt_status_null_state_is_invalid_argument: rc == CRM_ERR_INVALID_ARGUMENT; */",
          f"    rc = {p}_get_adapt_status(s, NULL);",
          "    /*@ assert adapt_status_null_out_is_invalid_argument: rc == CRM_ERR_INVALID_ARGUMENT; */",
          f"    rc = {p}_get_adapt_status(s, &st);",
          "    /*@ assert adapt_status_ok: rc == CRM_OK; */",
          "    ctl.primed = false;",
          f"    rc = {p}_get_adapt_status(&ctl, &st);",
          "    /*@ assert adapt_status_all_false_before_the_first_step: rc == CRM_OK && !st.adapting && !st.frozen "
          "&& !st.deadzone && !st.projected; */",
          f"    cnt = {p}_get_counters(NULL);",
          "    /*@ assert counters_null_state_is_null: cnt == \\null; */",
          f"    cnt = {p}_get_counters(s);",
          "    /*@ assert counters_are_the_state_s: cnt == &s->counters; */",
          "    return 0;", "}", ""]
    return "\n".join(L)


_STATUS = re.compile(r"^\[\s*(Valid|Unknown|Invalid|Partial|Dead|Alarm|Unreachable)[^\]]*\]\s*Assertion '([A-Za-z0-9_]+)'")


@dataclass
class SatSite:
    name: str           # the assertion's name: sat_L<line>_<k>
    line: int           # line of the generated source
    call: str           # crm_rshift_rnd64 / crm_add_sat32 / crm_sub_sat32
    clamped_by: str     # "" (gated) or why a saturation there cannot alter the result


def instrument_saturations(src: str, header: str) -> tuple[str, list[SatSite]]:
    """A copy of generated source ``src`` whose saturating calls assert that they do not saturate (see
    SATURATING); the wrappers go on the first blank line after ``#include "<header>"``, so every line keeps
    its number.
    Raises VerifyError if the source has no saturating call or no include line (a template change)."""
    lines = src.split("\n")
    inc = [k for k, ln in enumerate(lines) if ln.strip() == f'#include "{header}"']
    if not inc:
        raise VerifyError(f"saturation instrumentation: no '#include \"{header}\"' line in the generated source")
    wrappers, sites = [], []
    call_re = re.compile(r"\b(" + "|".join(SATURATING) + r")\(")
    for k, ln in enumerate(lines):
        if k <= inc[0] or ln.lstrip().startswith(("/*", "*")):
            continue

        def wrap(mm: re.Match, k: int = k, ln: str = ln) -> str:
            call = mm.group(1)
            name = f"sat_L{k + 1}_{len(sites)}"
            why = next((w for pat, w in CLAMPED_NEXT if pat in ln), "")
            sites.append(SatSite(name, k + 1, call, why))
            if call == "crm_rshift_rnd64":
                wrappers.append(f"static int32_t w_{name}(int64_t acc, unsigned s) {{ /*@ assert {name}: "
                                f"INT32_MIN <= ((acc + ((int64_t)1 << (s - 1u))) >> s) <= INT32_MAX; */ "
                                f"return crm_rshift_rnd64(acc, s); }}")
            else:
                op = "+" if call == "crm_add_sat32" else "-"
                wrappers.append(f"static int32_t w_{name}(int32_t a, int32_t b) {{ /*@ assert {name}: "
                                f"INT32_MIN <= (int64_t)a {op} (int64_t)b <= INT32_MAX; */ return {call}(a, b); }}")
            return f"w_{name}("

        lines[k] = call_re.sub(wrap, ln)
    if not sites:
        raise VerifyError("saturation instrumentation: no saturating call found in the generated source")
    blank = next((k for k in range(inc[0] + 1, len(lines)) if not lines[k].strip()), None)
    if blank is None:
        raise VerifyError(f"saturation instrumentation: no blank line after '#include \"{header}\"'")
    lines[blank] = " ".join(wrappers)
    return "\n".join(lines), sites


def run_one(gen: Path, numeric: str, axis: str, bounds: dict, out: Path, state: str = "bounds",
            kind: str = "step") -> EvaResult:
    """Eva on one axis: its step (``kind`` "step", state "bounds" or "any") or its P_set_trim and accessors
    (``kind`` "api", a state of API_STATES)."""
    m = manifest(gen)
    prefix = m.axis(axis).prefix
    out.mkdir(parents=True, exist_ok=True)
    tag = "" if kind == "step" else "_api"
    drv = out / f"{prefix}{tag}_driver.c"
    drv.write_text(render_driver(m, axis, bounds, state) if kind == "step" else
                   render_api_driver(m, axis, bounds, state))
    log = out / f"{prefix}{tag}_eva.log"
    csvf = out / f"{prefix}{tag}_report.csv"
    src = gen / f"{prefix}.c"
    sites: list[SatSite] = []
    flags = list(EVA_FLAGS)
    if kind == "api":
        flags += API_EVA_FLAGS
        if state == "any-bits":
            flags[flags.index("-warn-special-float") + 1] = "none"
    if kind == "step" and numeric == "fixed" and state == "bounds":
        text, sites = instrument_saturations(src.read_text(), f"{prefix}.h")
        src = out / f"{prefix}_satcheck.c"
        src.write_text(text)
    cmd = [need("frama-c"), "-machdep", MACHDEP, "-cpp-extra-args=-I" + str(gen), str(drv),
           str(src), *(str(gen / f) for f in m.runtime_sources), *flags, "-then", "-report",
           "-report-csv", str(csvf)]
    t0 = time.perf_counter()
    proc = subprocess.run(cmd, capture_output=True, text=True)
    secs = time.perf_counter() - t0
    text = proc.stdout + proc.stderr
    log.write_text(" ".join(cmd) + "\n\n" + text)
    if proc.returncode != 0 or "alarms generated by the analysis" not in text:
        raise VerifyError(f"frama-c on {rel(drv)} failed (exit {proc.returncode}); log in {rel(log)}")
    alarms = int(re.search(r"(\d+) alarms? generated by the analysis", text).group(1))
    kern = re.search(r"by the Frama-C kernel:\s+(\d+) errors", text)
    eva = re.search(r"by the Eva analyzer:\s+(\d+) errors", text)
    # A run without a single warning (the fixed-point runtime has no float literal for the kernel to warn
    # about) has no per-analyser lines in its summary, only this sentence: zero errors of either.
    quiet = "No errors or warnings raised during the analysis." in text
    pre = re.search(r"Preconditions\s+\d+ valid\s+(\d+) unknown\s+(\d+) invalid", text)
    # each alarm is "file:line: Warning: <kind>. assert ..." possibly on the following line
    lines = text.splitlines()
    alarm_lines = []
    for k, ln in enumerate(lines):
        nxt = lines[k + 1].strip() if k + 1 < len(lines) else ""
        if ln.startswith("[eva:alarm]") and not nxt.startswith("assertion '"):
            alarm_lines.append((ln + " " + (lines[k + 1].strip() if k + 1 < len(lines) else "")).strip())
    # the CSV names properties by file and line (the driver has one named assertion per line) or, for the
    # saturation wrappers, which all sit on one line, by the function that holds them
    names = {}
    for k, ln in enumerate(drv.read_text().splitlines(), start=1):
        mm = re.search(r"assert ([A-Za-z0-9_]+):", ln)
        if mm:
            names[k] = mm.group(1)
    assertions: dict[str, str] = {names[k]: "missing from the report" for k in names}
    sat_status = {site.name: "missing from the report" for site in sites}
    with open(csvf, newline="") as fh:
        for row in csv.DictReader(fh, delimiter="\t"):
            if row.get("property kind") != "user assertion":
                continue
            if row.get("file") == drv.name:
                name = names.get(int(row["line"]))
                if name:
                    assertions[name] = row["status"]
            elif row.get("function", "").startswith("w_sat_L"):
                sat_status[row["function"][2:]] = row["status"]
    for site in sites:
        assertions[f"{site.name}{NO_SAT}" if not site.clamped_by else f"{site.name}{CLAMPED}"] = sat_status[site.name]
    final = []
    grab = False
    for ln in lines if kind == "step" else []:      # the state after the step; an API run has no step
        if ln.startswith("[eva:final-states] Values at end of function main"):
            grab = True
            continue
        if grab:
            if ln.startswith("[") and not ln.startswith("  "):
                break
            if re.match(r"\s+(out\.|ctl\.|\s*\.(xc|theta|u_prev))", ln):
                final.append(ln.rstrip())
    return EvaResult(numeric=numeric, prefix=prefix, state=state, alarms=alarms, alarm_lines=alarm_lines, assertions=assertions,
                     kernel_errors=int(kern.group(1)) if kern else (0 if quiet else -1),
                     eva_errors=int(eva.group(1)) if eva else (0 if quiet else -1),
                     seconds=secs, log=log, final=final, sat_sites=sites,
                     box_invariant=bool(m.axis(axis).raw.get("xc_box_invariant", False)) if numeric == "fixed" else False,
                     kind=kind, preconditions_open=int(pre.group(1)) + int(pre.group(2)) if pre else -1)


def run(numerics=NUMERICS, design: Path = DESIGN, out: Path = OUT, any_state: bool = True,
        api: bool = True) -> list[EvaResult]:
    """Eva on every axis of each back-end; with ``any_state`` also the fixed-point steps from any x_c
    (state ``any``, gated on no alarm; two more Frama-C runs); with ``api`` P_set_trim and the accessors
    from any state (API_STATES: one run per axis and state, a few seconds each)."""
    fixed_gen = codegen("fixed", design, out)
    bounds_by_axis = {a.name: a.formats for a in manifest(fixed_gen).axes}
    results = []
    for numeric in numerics:
        gen = fixed_gen if numeric == "fixed" else codegen(numeric, design, out)
        for axis in axis_names(gen):
            results.append(run_one(gen, numeric, axis, bounds_by_axis[axis], out / "eva" / numeric))
        if numeric == "fixed" and any_state:
            for axis in axis_names(gen):
                results.append(run_one(gen, numeric, axis, bounds_by_axis[axis], out / "eva" / "fixed-anystate",
                                       state="any"))
        if api:
            for state in API_STATES[numeric]:
                for axis in axis_names(gen):
                    results.append(run_one(gen, numeric, axis, bounds_by_axis[axis],
                                           out / "eva" / f"{numeric}-api-{state}", state=state, kind="api"))
    return results


def report(results: list[EvaResult], path: Path) -> str:
    L = ["# Frama-C Eva on the generated flight code", "",
         f"Design {rel(DESIGN)}, machine model {MACHDEP}, `frama-c {' '.join(EVA_FLAGS)}`; drivers and logs in "
         f"{rel(path.parent)}/eva/. Contract of each driver: verify/eva.py.", "",
         "State `bounds`: x_c within the range analysis' box, which one step maps into itself (fixed point: no "
         "alarm, the step leaves x_c, Theta, u_prev and the held inputs in their boxes, and no saturation of "
         "the step alters the algorithm; float32: no alarm with finite inputs, commands finite and within "
         "their limits). State `any`: x_c anywhere in int32 (gated: no alarm, i.e. no run-time error from any "
         "state).", "",
         "P_set_trim and the accessors (`-lib-entry`): the state is a read-only object whose every byte is any "
         "value (a write to it is an alarm), copied with its bool fields false or true where a function must "
         "write or read a bool; state `any`: fixed point every int32, float32 every finite float; "
         "`any-bits`: float32 any bit pattern, NaN and infinities included (`-warn-special-float none`). "
         "Gated: no alarm, every precondition of a called function proved (memcpy into the read-only state "
         "would fail one), set_trim's code in every case of its inputs (a NULL argument; each y_trim[k] and "
         "u_trim[k] below or above its range; all within), the state untouched on every error (the "
         "read-only object), the norm >= 0 (float32 from finite values: finite), NULL arguments refused.", "",
         "Every row is gated.", "",
         "| back-end | function(s) | state | alarms | assertions valid | time, s | verdict |",
         "|---|---|---|---|---|---|---|"]
    for r in results:
        ok = sum(1 for v in r.assertions.values() if v == "Valid")
        okg = sum(1 for v in r.gated.values() if v == "Valid")
        verdict = "proved" if r.proven else "NOT PROVED"
        if r.numeric == "fixed" and r.state == "bounds" and not r.box_invariant:
            verdict += " (the manifest's x_c box is not invariant: no step-to-step proof)"
        L.append(f"| {r.numeric} | {r.function} | {r.state} | {r.alarms} | {okg}/{len(r.gated)} gated, {ok}/"
                 f"{len(r.assertions)} all | {r.seconds:.1f} | {verdict} |")
    L += ["", f"Assertions ending in `{RELATIONAL}` (|u - u_prev| <= one rate step) are relational: Eva's "
          "domains do not carry the relation through the limiter, so they are reported and not gated; the "
          "step fuzzers check them on every execution."]
    for r in results:
        L += ["", f"## {r.numeric} {r.function}, state {r.state}", ""]
        for a in r.alarm_lines:
            L.append(f"- alarm: `{a}`")
        if r.preconditions_open:
            L.append(f"- preconditions not proved: {r.preconditions_open} (log {rel(r.log)})")
        clamps = {site.name: site for site in r.sat_sites}
        for name in sorted(r.assertions):
            if name in r.gated:
                gate = ""
            elif r.kind == "api":
                gate = " (not gated: " + next(why for suf, why in API_UNGATED if name.endswith(suf)) + ")"
            elif name.endswith(CLAMPED):
                site = clamps[name[: -len(CLAMPED)]]
                gate = f" (line {site.line}, {site.call}: not gated, {site.clamped_by})"
            elif r.numeric == "float32":
                gate = " (not gated: " + next((why for suf, why in UNPROVED_FLOAT32 if name.endswith(suf)),
                                               "reported") + ")"
            else:
                gate = " (not gated)"
            L.append(f"- `{name}`: {r.assertions[name]}{gate}")
        if r.final:
            L += ["", "Values after the step (Eva's final state):", "", "```", *r.final, "```"]
    text = "\n".join(L) + "\n"
    path.write_text(text)
    return text


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m verify.eva", description=__doc__.splitlines()[0])
    ap.add_argument("--numeric", choices=NUMERICS, action="append", help="back-end(s), default both")
    args = ap.parse_args(argv)
    try:
        results = run(tuple(args.numeric or NUMERICS))
    except VerifyError as exc:
        print(f"verify.eva: {exc}", file=sys.stderr)
        return 2
    path = OUT / "eva.md"
    print(report(results, path), end="")
    print(f"report: {rel(path)}")
    bad = [r for r in results if not r.proven]
    if bad:
        print("verify.eva: FAILED: not proved: " + ", ".join(f"{r.numeric} {r.function} ({r.state})" for r in bad),
              file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
