"""Seeded defects: does the evidence catch what a user could plausibly break? (`make mutation`)

A fixed set of defects (MUTANTS), each named, at one stage of the chain from the synthesis to the runtime, on one
axis (lateral or longitudinal) and one back-end:

- ``synthesis``, ``discretisation``, ``IR``, ``fixed-point``: a small named substitution of the generator's
  Python (a record entry changed before codegen, or a function of generator/codegen wrapped while codegen runs
  and restored after it: :func:`patched`), never an edit of the committed code;
- ``C`` and ``runtime``: a source substitution on the generated C or on the runtime copied beside it. A
  substitution whose pattern is not found as often as it says fails the run loudly (MutationError).

The design is the one the SIL flies (verify.common.DESIGN, from its committed record), both axes. Its dead-zone
is 0 and its projection bounds (200 and 400) are beyond what the input sequences reach, so the mutants of those
two pieces of code run on stated variants (VARIANTS): the committed dead-zone design, and the flying design
with theta_max 0.5 on the lateral axis.

Checks (CHECKS), each on the compiled step:

- ``codegen``: the generator's own refusal (`crmgen codegen` without --force: certificate, sampled closed
  loop, range analysis); the other checks then run on the code --force gives;
- ``back-to-back``: the compiled step against the generator's Python model of the same discrete algorithm,
  as the generator built it (fixed point bit for bit, float32 within 2e-3 deg / 1e-3 of Theta / 99 % equal
  status words) on random, saturating, faulty and closed-loop input sequences;
- ``frequency``: verify/harness.py's check against the continuous compensator (tolerance 0.6 |s| T);
- ``freq-record-off`` / ``freq-record-on``: verify/independent.py, the step's frequency response against the
  exact ZOH of the continuous compensator built from the design record, adaptation off / on, with a tolerance
  derived from the back-end's error bound;
- ``update-law``: every step's Theta against the closed form of the sampled law from the record;
- ``closed-loop``: the step flying the record's plant with lost effectiveness (tests/test_adaptive_law.py's
  criteria);
- ``contract``: position and rate limits, trim, input checks and status bits against the record's limits;
- ``eva``: Frama-C Eva's gate on the step (verify/eva.py);
- ``fuzz``: the step harness (verify/fuzz/fuzz_step.c, ASan + UBSan) on the committed seeds and a fixed number
  of executions from a fixed seed.

The unmutated code must pass every check (the control rows) or the run stops. build/verify/mutation.md is the
kill matrix (defect x check); a defect no check catches, or one whose set of catching checks differs from the
``caught_by`` its entry declares, fails the run (exit 1).
"""

from __future__ import annotations

import argparse
import contextlib
import copy
import importlib
import math
import re
import shutil
import sys
import time
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Callable

import numpy as np

from .common import DESIGN, OUT, ROOT, VerifyError, rel

MUT_OUT = OUT / "mutation"
AXES = ("lateral", "longitudinal")
STAGES = ("synthesis", "discretisation", "IR", "fixed-point", "C", "runtime")
# The variants the dead-zone and projection mutants run on (the flying design reaches neither): name ->
# (design file, adaptive settings changed per axis; the flight-code numbers of a changed axis are recomputed).
VARIANTS = {
    "deadzone": ("vehicles/ghv_m6_80kft_linearized_deadzone.toml", {}),
    "projection": ("vehicles/ghv_m6_80kft_linearized.toml", {"lateral": {"theta_max": 0.5}}),
}
CHECKS = ("codegen", "back-to-back", "frequency", "freq-record-off", "freq-record-on", "update-law", "closed-loop", "contract",
          "eva", "fuzz")
# The closed-loop check asks what adaptation does on the flying design's own settings (tests/test_adaptive_law.py):
# a dead-zone of 0.1 or a projection bound of 0.5 stops adaptation before it keeps the 30 % lateral case, so it is
# not run on the variants (the matrix says "not run").
NOT_ON_VARIANTS = ("closed-loop",)
# the checks that share nothing with the generator's model (verify/independent.py)
INDEPENDENT = ("freq-record-off", "freq-record-on", "update-law", "closed-loop", "contract")
FUZZ_RUNS = 20000
FUZZ_SEED = 1


class MutationError(VerifyError):
    """A mutant could not be applied as written (its pattern is gone: a template or runtime change)."""


@dataclass(frozen=True)
class Sub:
    """One substitution: ``pattern`` (regex, MULTILINE) replaced by ``repl`` (re.sub syntax, or a function of
    the match) in ``file`` (``{p}`` stands for the axis prefix), exactly ``count`` times."""

    file: str
    pattern: str
    repl: object
    count: int = 1


@dataclass(frozen=True)
class Patch:
    """A function of the generator wrapped while codegen runs: ``target`` "module:attribute" is replaced by
    ``wrap(original)``."""

    target: str
    wrap: Callable


@dataclass(frozen=True)
class Mutant:
    name: str
    numeric: str            # the back-end whose code it mutates
    what: str               # the defect, as a reviewer would describe it
    subs: tuple[Sub, ...] = ()
    axis: str = "lateral"
    stage: str = "C"
    variant: str | None = None                  # a key of VARIANTS, or None: the flying design
    edit: Callable | None = None                # generator stage: changes the record's axis (a dict) in place
    patches: tuple[Patch, ...] = ()             # generator stage: functions wrapped during codegen
    rebuild: bool = False                       # recompute the axis' flight-code numbers (under the patches)
    why_single: str = ""                        # why no second check can see it, if only one does

    @property
    def generator_stage(self) -> bool:
        return self.stage not in ("C", "runtime")

    @property
    def key(self) -> str:
        return f"{self.name}-{self.axis}-{self.numeric}"


@contextlib.contextmanager
def patched(patches):
    """The generator with ``patches`` applied; every original restored on exit, whatever happens."""
    saved = []
    try:
        for p in patches:
            mod_name, attr = p.target.split(":")
            mod = importlib.import_module(mod_name)
            saved.append((mod, attr, getattr(mod, attr)))
            setattr(mod, attr, p.wrap(getattr(mod, attr)))
        yield
    finally:
        for mod, attr, orig in reversed(saved):
            setattr(mod, attr, orig)


# -- generator-stage substitutions ---------------------------------------------------------------------------

def _scale_adaptive(key: str, f: float):
    def edit(ax):
        ax["adaptive"][key] = (np.array(ax["adaptive"][key], dtype=float) * f).tolist()
    return edit


def _scale_entry(key: str, i: int, j: int, f: float):
    def edit(ax):
        M = np.array(ax[key], dtype=float)
        M[i, j] *= f
        ax[key] = M.tolist()
    return edit


def _scale_column(key: str, j: int, f: float):
    def edit(ax):
        M = np.array(ax[key], dtype=float)
        M[:, j] *= f
        ax[key] = M.tolist()
    return edit


def _euler(orig):
    def zoh(A, B, T):
        return np.eye(A.shape[0]) + A * T, B * T
    return zoh


def _period(f: float):
    return lambda orig: (lambda A, B, T: orig(A, B, T * f))


def _step_matrices(change: Callable):
    """Wrap generate.step_matrices: ``change(d, st)`` returns the changed Step."""
    def wrap(orig):
        return lambda d: change(d, orig(d))
    return wrap


def _replace(st, **kw):
    from dataclasses import replace
    return replace(st, **kw)


def _swap_rows(A, i, j):
    B = A.copy()
    B[[i, j]] = B[[j, i]]
    return B


def _swap_cols(A, i, j):
    B = A.copy()
    B[:, [i, j]] = B[:, [j, i]]
    return B


def _transpose_ad(d, st):
    nc = d.n + d.n_e
    M = st.M.copy()
    M[:, :nc] = st.M[:, :nc].T
    return _replace(st, M=M)


def _declared_frac(vec: str, delta: int):
    """Wrap fixedpoint.analyse: the format it declares for ``vec`` (header, manifest) moved by ``delta`` bits,
    the arithmetic (rows, limits) left in the format analysed."""
    def wrap(orig):
        def analyse(*a, **k):
            fm = orig(*a, **k)
            fm.frac[vec] = [f + delta for f in fm.frac[vec]]
            return fm
        return analyse
    return wrap


_SM = "generator.codegen.generate:step_matrices"


def _plus(k: int):
    return lambda mm: f"{mm.group(1)}{int(mm.group(2)) + k}{mm.group(3) if mm.lastindex >= 3 else ''}"


def _times(f: float, real: bool = False):
    """Group 2 (an integer, or with ``real`` a float literal whose suffix is in group 3) times f."""
    return lambda mm: f"{mm.group(1)}{_fmt(float(mm.group(2)) * f, real)}{mm.group(3) if mm.lastindex >= 3 else ''}"


def _fmt(v: float, real: bool) -> str:
    if not real:
        return str(int(round(v)))
    text = f"{v:.9g}"
    return text if any(c in text for c in ".en") else text + ".0"     # 1 -> 1.0 (then the literal's f)


MUTANTS: tuple[Mutant, ...] = (
    Mutant("crm_coefficient_off_by_one_lsb", "fixed",
           "the first coefficient of the CRM row x_m[0] (A_d[0][0]) one resolution step too large",
           (Sub("{p}.c", r"^(    xn\[0\] = crm_rshift_rnd64\(\(int64_t\)ctl->xc\[0\] \* )(\d+)()", _plus(1)),),
           why_single='one LSB of one coefficient moves the response far less than the quantisation error every tolerance that admits correct fixed-point code must allow: only the bit-exact comparison sees it'),
    Mutant("update_law_sign_flipped", "fixed", "Theta += instead of -= Gamma x_m (S1 e_y)^T sgn(Lambda) T",
           (Sub("{p}.c", r"^(\s+int64_t t = \(int64_t\)ctl->theta\[i\]\[j\]) -$", r"\1 +"),)),
    Mutant("update_law_sign_flipped", "float32", "Theta += instead of -= Gamma x_m (S1 e_y)^T sgn(Lambda) T",
           (Sub("{p}.c", r"^(\s+ctl->theta\[\d\]\[\d\]) -= (g\[\d\] \* s\[\d\];)$", r"\1 += \2", count=10),)),
    Mutant("deadzone_doubled", "fixed", "the dead-zone on ||S1 e_y|| twice the design's (its square 4x)",
           (Sub("{p}.c", r"^(    \} else if \(\(int64_t\)s\[0\] \* s\[0\] \+ \(int64_t\)s\[1\] \* s\[1\] <= INT64_C\()"
                r"(\d+)(\)\) \{)$", _times(4.0)),), variant="deadzone"),
    Mutant("deadzone_doubled", "float32", "the dead-zone on ||S1 e_y|| twice the design's (its square 4x)",
           (Sub("{p}.c", r"^(    \} else if \(s\[0\] \* s\[0\] \+ s\[1\] \* s\[1\] <= )([0-9.e+-]+)(f\) \{)$",
                _times(4.0, True)),), variant="deadzone"),
    Mutant("projection_bound_doubled", "fixed", "the projection onto ||Theta||_F <= 2 theta_max",
           (Sub("{p}.c", r"^(        if \(sumsq > INT64_C\()(\d+)(\)\) \{)$", _times(4.0)),
            Sub("{p}.c", r"^(            crm_project_q\(&ctl->theta\[0\]\[0\], \w+ \* \w+, \(uint64_t\)sumsq, )(\d+)(\);)$",
                _times(2.0))), variant="projection"),
    Mutant("projection_bound_doubled", "float32", "the projection onto ||Theta||_F <= 2 theta_max",
           (Sub("{p}.c", r"^(        if \(sumsq > )([0-9.e+-]+)(f\) \{)$", _times(4.0, True)),
            Sub("{p}.c", r"^(            crm_project_f\(&ctl->theta\[0\]\[0\], \w+ \* \w+, sumsq, )([0-9.e+-]+)(f\);)$",
                _times(2.0, True))), variant="projection"),
    Mutant("input_check_removed", "fixed", "the range check of the roll-rate measurement y[1] removed",
           (Sub("{p}.c", r"^    if \(\(in->y\[1\] >= -?\d+\) && \(in->y\[1\] <= \d+\)\) \{$", "    if (1) {"),)),
    Mutant("input_check_removed", "float32", "the range (and NaN) check of the roll-rate measurement y[1] removed",
           (Sub("{p}.c", r"^    if \(crm_in_range_f\(in->y\[1\], [^)]*\)\) \{$", "    if (1) {"),)),
    Mutant("position_limit_removed", "fixed", "the runtime's position limit (crm_limit_q) never clips",
           (Sub("crm_runtime_fixed.c", r"^(int32_t crm_limit_q\(.*\n\{\n    int32_t out = cmd;\n)    if \(out < lo\) \{$",
                r"\1    if (0) {"),
            Sub("crm_runtime_fixed.c", r"^(        \*status \|= CRM_STATUS_POS_LIMITED;\n    \} else if )\(out > hi\)( \{\n"
                r"        out = hi;\n        \*status \|= CRM_STATUS_POS_LIMITED;\n    \} else \{\n"
                r"        /\* within limits \*/\n    \}\n    if \(\(int64_t\)out)", r"\1(0)\2"))),
    Mutant("position_limit_removed", "float32", "the runtime's position limit (crm_limit_f) never clips high",
           (Sub("crm_runtime_float32.c", r"^(        \*status \|= CRM_STATUS_POS_LIMITED;\n    \} else if )\(out > hi\)( \{\n"
                r"        out = hi;\n        \*status \|= CRM_STATUS_POS_LIMITED;\n    \} else \{\n"
                r"        /\* within limits \*/\n    \}\n    if \(out > prev \+ du\))", r"\1(0)\2"),
            Sub("crm_runtime_float32.c", r"^(    if \(!\(out >= lo\)\) \{ +/\* only if prev broke its contract.*\n"
                r"        out = lo;\n    \} else if )\(out > hi\)", r"\1(0)"))),
    Mutant("saturation_removed", "fixed", "crm_sat32 truncates instead of saturating (int32 wrap-around)",
           (Sub("crm_runtime_fixed.h", r"^(static inline int32_t crm_sat32\(int64_t x\)\n\{\n)(?:.*\n){6}(    return \(int32_t\)x;)$",
                r"\1\2"),)),
    Mutant("rate_limit_off_by_one_lsb", "fixed", "the surface rate limit one LSB per step looser",
           (Sub("{p}.c", r"^(    out->u\[0\] = crm_limit_q\(.*, )(\d+)(, &status\);)$", _plus(1)),)),
    Mutant("rate_limit_off_by_one_step", "float32", "the surface rate limit one rate step per step looser (2 du)",
           (Sub("{p}.c", r"^(        static const float du\[\w+\] = \{ )([0-9.e+-]+)(f, )", _times(2.0, True)),)),
    Mutant("antiwindup_dropped", "fixed", "the integral error no longer frozen while a command is limited",
           (Sub("{p}.c", r"^    if \(ctl->limited\) \{(\n        status \|= CRM_STATUS_INTEGRATOR_HELD;\n"
                r"        \(void\)memset\(v, 0, sizeof v\);)", r"    if (0) {\1"),)),
    Mutant("antiwindup_dropped", "float32", "the integral error no longer frozen while a command is limited",
           (Sub("{p}.c", r"^(        v\[i\] = )ctl->limited \? 0\.0f : \((zc\[i\] - z\[i\])\);$", r"\1\2;"),)),
    Mutant("shift_off_by_one", "fixed", "the rounding shift of the CRM state row z[1] (x_m = T z) one bit short",
           (Sub("{p}.c", r"^(    xn\[1\] = crm_rshift_rnd64\(.*, )(\d+)(u\);)$", _plus(-1)),)),
    # defects in the accessors and set_trim
    Mutant("set_trim_writes_before_refusing", "fixed",
           "set_trim stores y_trim before its range checks (a refused trim changes the state)",
           (Sub("{p}.c", r"^(    if \(\(ctl == NULL\) \|\| \(y_trim == NULL\) \|\| \(u_trim == NULL\)\) \{\n"
                r"        return CRM_ERR_INVALID_ARGUMENT;\n    \}\n)",
                r"\1    (void)memcpy(ctl->y_trim, y_trim, sizeof ctl->y_trim);\n"),)),
    Mutant("norm_q_returns_the_square", "fixed", "crm_norm_q returns the squared norm (saturated to uint32)",
           (Sub("crm_runtime_fixed.c", r"^    return crm_isqrt_ceil64\(sumsq\);$",
                "    return (sumsq > UINT32_MAX) ? UINT32_MAX : (uint32_t)sumsq;"),),
           why_single="P_get_theta_norm is an accessor no step-level check calls; the fuzzer's invariant compares it with the state"),
    # One or two Newton steps fewer are no defect (the error is below float rounding after 4 of the 6: 0.24 ->
    # 0.086 -> 0.011 -> 1.9e-4 -> 5e-8); three fewer leave 1.9e-4 relative.
    Mutant("rsqrt_three_newton_steps", "float32", "the reciprocal square root shared by crm_rsqrt_f and the projection's scale "
           "(crm_rsqrt_above_1_f) takes 3 Newton steps instead of 6",
           (Sub("crm_runtime_float32.c", r"^(    for \(k = 0u; k < )6(u; \+\+k\) \{\n        r = r \* \(1\.5f)", r"\g<1>3\2"),), variant="projection"),
    # -- C: the step's logic (both axes)
    Mutant("update_law_sign_flipped", "fixed", "Theta += instead of -= Gamma x_m (S1 e_y)^T sgn(Lambda) T",
           (Sub("{p}.c", r"^(\s+int64_t t = \(int64_t\)ctl->theta\[i\]\[j\]) -$", r"\1 +"),), axis="longitudinal"),
    Mutant("update_law_sign_flipped", "float32", "Theta += instead of -= Gamma x_m (S1 e_y)^T sgn(Lambda) T",
           (Sub("{p}.c", r"^(\s+ctl->theta\[\d\]\[\d\]) -= (g\[\d\] \* s\[\d\];)$", r"\1 += \2", count=3),),
           axis="longitudinal"),
    Mutant("input_check_removed", "float32", "the range (and NaN) check of the pitch-rate measurement y[0] removed",
           (Sub("{p}.c", r"^    if \(crm_in_range_f\(in->y\[0\], [^)]*\)\) \{$", "    if (1) {"),), axis="longitudinal"),
    Mutant("adapt_ignored", "fixed", "the adapt input ignored: Theta adapts with adapt = 0",
           (Sub("{p}.c", r"^    if \(!in->adapt \|\| !valid\) \{$", "    if (!valid) {"),)),
    Mutant("adapt_ignored", "float32", "the adapt input ignored: Theta adapts with adapt = 0",
           (Sub("{p}.c", r"^    if \(!in->adapt \|\| !valid\) \{$", "    if (!valid) {"),), axis="longitudinal"),
    Mutant("theta_not_frozen_on_refused_input", "fixed", "Theta adapts on a step whose input was refused",
           (Sub("{p}.c", r"^    if \(!in->adapt \|\| !valid\) \{$", "    if (!in->adapt) {"),), axis="longitudinal"),
    Mutant("theta_not_frozen_on_refused_input", "float32", "Theta adapts on a step whose input was refused",
           (Sub("{p}.c", r"^    if \(!in->adapt \|\| !valid\) \{$", "    if (!in->adapt) {"),)),
    Mutant("antiwindup_inverted", "fixed", "the integral error frozen while NOT limited, integrating while limited",
           (Sub("{p}.c", r"^    if \(ctl->limited\) \{(\n        status \|= CRM_STATUS_INTEGRATOR_HELD;\n"
                r"        \(void\)memset\(v, 0, sizeof v\);)", r"    if (!ctl->limited) {\1"),), axis="longitudinal"),
    Mutant("antiwindup_inverted", "float32", "the integral error frozen while NOT limited, integrating while limited",
           (Sub("{p}.c", r"^(        v\[i\] = )ctl->limited \? 0\.0f : \((zc\[i\] - z\[i\])\);$", r"\1ctl->limited ? (\2) : 0.0f;"),)),
    Mutant("deadzone_inverted", "float32", "adaptation runs only inside the dead-zone (<= became >)",
           (Sub("{p}.c", r"^(    \} else if \(s\[0\] \* s\[0\] \+ s\[1\] \* s\[1\]) <= ", r"\1 > "),), variant="deadzone"),
    Mutant("deadzone_inverted", "fixed", "adaptation runs only inside the dead-zone (<= became >)",
           (Sub("{p}.c", r"^(    \} else if \(\(int64_t\)s\[0\] \* s\[0\]) <= ", r"\1 > "),), axis="longitudinal",
           variant="deadzone"),
    Mutant("rate_limiter_state_not_updated", "fixed", "u_prev never updated: the rate limit measured from trim",
           (Sub("{p}.c", r"^    \(void\)memcpy\(ctl->u_prev, out->u, sizeof ctl->u_prev\);\n", ""),)),
    Mutant("rate_limiter_state_not_updated", "float32", "u_prev never updated: the rate limit measured from trim",
           (Sub("{p}.c", r"^    \(void\)memcpy\(ctl->u_prev, out->u, sizeof ctl->u_prev\);\n", ""),), axis="longitudinal"),
    # the limiter's ordering: a position limit the rate stage then overrides, and a rate limiter whose state is
    # taken before the position clamp (a rate-limiter block followed by a saturation block, each with its own
    # state: the state winds up beyond the limit and holds the surface there after the command comes back)
    Mutant("rate_limit_overrides_position_limit", "fixed",
           "the rate stage of crm_limit_q compares and limits the raw command, not the position-limited one: a "
           "rate-limited output goes past the position limit",
           (Sub("crm_runtime_fixed.c", r"^    if \(\(int64_t\)out > \(int64_t\)prev \+ \(int64_t\)du\) \{$",
                "    if ((int64_t)cmd > (int64_t)prev + (int64_t)du) {"),
            Sub("crm_runtime_fixed.c", r"^    \} else if \(\(int64_t\)out < \(int64_t\)prev - \(int64_t\)du\) \{$",
                "    } else if ((int64_t)cmd < (int64_t)prev - (int64_t)du) {"))),
    Mutant("rate_limit_overrides_position_limit", "float32",
           "the rate stage of crm_limit_f compares and limits the raw command, not the position-limited one (its "
           "final clamp then puts the output back inside the limits)",
           (Sub("crm_runtime_float32.c", r"^    if \(out > prev \+ du\) \{$", "    if (cmd > prev + du) {"),
            Sub("crm_runtime_float32.c", r"^    \} else if \(out < prev - du\) \{$", "    } else if (cmd < prev - du) {")),
           axis="longitudinal"),
    Mutant("rate_state_before_position_clamp", "fixed",
           "rate limit first, its state u_prev kept before the position clamp (rate limiter then saturation): "
           "u_prev winds up past the limit",
           (Sub("{p}.c", r"^    out->u\[(\d)\] = crm_limit_q\((.*), ctl->u_prev\[\d\], (-?\d+), (-?\d+), (\d+), &status\);$",
                r"    ctl->u_prev[\1] = crm_limit_q(\2, ctl->u_prev[\1], INT32_MIN, INT32_MAX, \5, &status);\n"
                r"    out->u[\1] = crm_limit_q(ctl->u_prev[\1], ctl->u_prev[\1], \3, \4, INT32_MAX, &status);"),
            Sub("{p}.c", r"^    \(void\)memcpy\(ctl->u_prev, out->u, sizeof ctl->u_prev\);\n", "")),
           axis="longitudinal"),
    Mutant("rate_state_before_position_clamp", "float32",
           "rate limit first, its state u_prev kept before the position clamp (rate limiter then saturation): "
           "u_prev winds up past the limit",
           (Sub("{p}.c", r"^            out->u\[i\] = crm_limit_f\((ctl->u_trim\[i\] \+ uc\[i\]), ctl->u_prev\[i\], "
                r"(\w+_u_lo\[i\]), (\w+_u_hi\[i\]), du\[i\],\n *&status\);$",
                r"            ctl->u_prev[i] = crm_limit_f(\1, ctl->u_prev[i], -FLT_MAX, FLT_MAX, du[i], &status);\n"
                r"            out->u[i] = crm_limit_f(ctl->u_prev[i], ctl->u_prev[i], \2, \3, FLT_MAX, &status);"),
            Sub("{p}.c", r"^    \(void\)memcpy\(ctl->u_prev, out->u, sizeof ctl->u_prev\);\n", ""),
            Sub("{p}.c", r"^(#include <string\.h>)$", r"\1\n#include <float.h>"))),
    Mutant("u_trim_not_added", "fixed", "the surface trim not added to the command",
           (Sub("{p}.c", r"crm_add_sat32\(ctl->u_trim\[(\d)\], (uc\[\d\])\)", r"\2", count=2),),
           why_single="every other check runs at trim 0 (the sequences and the flights start at the trimmed point): only the contract's trim case sets a trim"),
    Mutant("y_trim_not_subtracted", "float32", "the output trim not subtracted from the measurements",
           (Sub("{p}.c", r"^(        dy\[i\] = ctl->y_hold\[i\]) - ctl->y_trim\[i\];$", r"\1;"),), axis="longitudinal",
           why_single="every other check runs at trim 0 (the sequences and the flights start at the trimmed point): only the contract's trim case sets a trim"),
    Mutant("nan_command_accepted", "float32", "the command check lets NaN through (two comparisons instead of crm_in_range_f)",
           (Sub("{p}.c", r"^    if \(crm_in_range_f\(in->z_cmd\[0\], ([^,]+), ([^)]+)\)\) \{$",
                r"    if (!(in->z_cmd[0] < \1) && !(in->z_cmd[0] > \2)) {"),)),
    Mutant("status_input_fault_dropped", "fixed", "the INPUT_FAULT status bit never set",
           (Sub("{p}.c", r"^        status \|= CRM_STATUS_INPUT_FAULT;\n", ""),), axis="longitudinal"),
    Mutant("status_adapt_frozen_dropped", "float32", "the ADAPT_FROZEN status bit never set",
           (Sub("{p}.c", r"^        status \|= CRM_STATUS_ADAPT_FROZEN;\n", ""),)),
    # -- synthesis: the record's numbers as the synthesis would have written them (flight code rebuilt)
    Mutant("lambda_sign_flipped", "float32", "sgn(Lambda) flipped by the synthesis", axis="lateral",
           stage="synthesis", edit=_scale_adaptive("lambda_sign", -1.0), rebuild=True),
    Mutant("lambda_sign_flipped", "fixed", "sgn(Lambda) flipped by the synthesis", axis="longitudinal",
           stage="synthesis", edit=_scale_adaptive("lambda_sign", -1.0), rebuild=True),
    Mutant("gamma_x400", "fixed", "Gamma 400 times the design's", stage="synthesis",
           edit=_scale_adaptive("gamma", 400.0), rebuild=True,
           why_single="Gamma only scales adaptation: the linear response is unchanged, the generator's model is built with the same Gamma, and the closed loop still keeps the axis with the larger gain; the one-step law sees the 400x step"),
    Mutant("gamma_div10", "float32", "Gamma a tenth of the design's", axis="longitudinal", stage="synthesis",
           edit=_scale_adaptive("gamma", 0.1), rebuild=True),
    Mutant("kx_perturbed", "float32", "Kx[0][0] 10 % off", axis="longitudinal", stage="synthesis",
           edit=_scale_entry("Kx", 0, 0, 1.1), rebuild=True),
    Mutant("l_perturbed", "fixed", "the observer gain's third column (the bank-angle measurement's) doubled",
           stage="synthesis", edit=_scale_column("L", 2, 2.0), rebuild=True),
    # -- discretisation (the record's discrete matrices rebuilt under the patch)
    Mutant("euler_for_zoh", "float32", "forward Euler (I + A T, B T) instead of the exact ZOH",
           stage="discretisation", patches=(Patch("generator.codegen.discretize:zoh", _euler),), rebuild=True),
    Mutant("euler_for_zoh", "float32", "forward Euler (I + A T, B T) instead of the exact ZOH", axis="longitudinal",
           stage="discretisation", patches=(Patch("generator.codegen.discretize:zoh", _euler),), rebuild=True),
    Mutant("wrong_period", "fixed", "the compensator sampled at 1.25 T (320 Hz) while the code runs at 400 Hz",
           axis="longitudinal", stage="discretisation",
           patches=(Patch("generator.codegen.discretize:zoh", _period(1.25)),), rebuild=True),
    Mutant("wrong_period", "float32", "the compensator sampled at 1.25 T (320 Hz) while the code runs at 400 Hz",
           stage="discretisation", patches=(Patch("generator.codegen.discretize:zoh", _period(1.25)),), rebuild=True),
    Mutant("T_missing_from_update_law", "float32", "the update law's gain Gamma instead of T Gamma",
           stage="discretisation", patches=(Patch(_SM, _step_matrices(lambda d, st: _replace(st, TG=st.TG / d.T))),)),
    Mutant("T_missing_from_update_law", "float32", "the update law's gain Gamma instead of T Gamma",
           axis="longitudinal", stage="discretisation",
           patches=(Patch(_SM, _step_matrices(lambda d, st: _replace(st, TG=st.TG / d.T))),)),
    # -- IR: the step's matrices as the IR holds them
    Mutant("crm_rows_swapped", "float32", "the CRM rows x_m[0] and x_m[1] swapped", stage="IR",
           patches=(Patch(_SM, _step_matrices(lambda d, st: _replace(st, M=_swap_rows(st.M, 0, 1)))),)),
    Mutant("ad_transposed", "fixed", "the CRM's state matrix transposed", axis="longitudinal", stage="IR",
           patches=(Patch(_SM, _step_matrices(_transpose_ad)),)),
    Mutant("u_channels_swapped", "fixed", "the control law's rows swapped (aileron and rudder commands exchanged)",
           stage="IR", patches=(Patch(_SM, _step_matrices(lambda d, st: _replace(st, KxT=_swap_rows(st.KxT, 0, 1)))),)),
    Mutant("y_channels_swapped", "float32", "the CRM's inputs dy[0] (p) and dy[1] (r) exchanged", stage="IR",
           patches=(Patch(_SM, _step_matrices(lambda d, st: _replace(st, M=_swap_cols(st.M, d.n + 2 * d.n_e, d.n + 2 * d.n_e + 1)))),)),
    Mutant("ey_rows_swapped", "float32", "the output errors e_y[0] and e_y[1] exchanged (an index swap in C x_m)",
           axis="longitudinal", stage="IR",
           patches=(Patch(_SM, _step_matrices(lambda d, st: _replace(st, Cy=_swap_rows(st.Cy, 0, 1)))),)),
    # -- fixed point: the Q format declared in the header and manifest one bit off the one computed in
    Mutant("y_format_one_bit_finer", "fixed", "y declared Q(f+1) while the step computes in Q f", stage="fixed-point",
           patches=(Patch("generator.codegen.fixedpoint:analyse", _declared_frac("y", 1)),)),
    Mutant("u_format_one_bit_coarser", "fixed", "u declared Q(f-1) while the step computes in Q f",
           axis="longitudinal", stage="fixed-point",
           patches=(Patch("generator.codegen.fixedpoint:analyse", _declared_frac("u", -1)),)),
)

MUTANTS = tuple(replace(m, stage="runtime") if m.subs and all(s.file.startswith("crm_runtime") for s in m.subs)
                else m for m in MUTANTS)


def apply(mutant: Mutant, gen: Path, dst: Path, prefix: str) -> Path:
    """A copy of ``gen`` in ``dst`` with the mutant's source substitutions applied. Raises MutationError if a
    pattern matches other than ``count`` times, or if the substitution changed nothing."""
    if dst.exists():
        shutil.rmtree(dst)
    shutil.copytree(gen, dst, ignore=shutil.ignore_patterns("_cffi"))
    for sub in mutant.subs:
        path = dst / sub.file.format(p=prefix)
        text = path.read_text()
        new, n = re.subn(sub.pattern, sub.repl, text, flags=re.MULTILINE)
        if n != sub.count or new == text:
            raise MutationError(f"mutant {mutant.key}: pattern {sub.pattern!r} matched {n} "
                                f"time(s) in {path.name}, expected {sub.count}: the generated code or runtime "
                                "changed; rewrite the mutant")
        path.write_text(new)
    return dst


def generate_mutant(mutant: Mutant, rec: dict, dst: Path):
    """The generator-stage mutant's code in ``dst``: the record's axis edited and/or its flight-code numbers
    rebuilt and the code generated with the patches applied (restored after). Returns the AxisResult."""
    from generator import record as records
    from generator.codegen.generate import generate
    from generator.codegen.render import write_outputs

    from generator.errors import CrmgenError

    rec = copy.deepcopy(rec)
    with patched(mutant.patches), np.errstate(all="ignore"):
        if mutant.edit is not None:
            mutant.edit(rec["axes"][mutant.axis])
        if mutant.rebuild:
            rec["axes"][mutant.axis]["flight_code"] = records._flight_code(rec, mutant.axis)
        try:
            generate(copy.deepcopy(rec), numeric=mutant.numeric, axes=[mutant.axis])
            refusal = None
        except CrmgenError as exc:
            refusal = str(exc)
        g = generate(rec, numeric=mutant.numeric, axes=[mutant.axis], force=True)
    if dst.exists():
        shutil.rmtree(dst)
    write_outputs(dst, g.files, g.manifest, g.record_text)
    return g.axes[0], refusal


# ---- the checks ----------------------------------------------------------------------------------------------

def _harness():
    from . import harness

    return harness


def variant_record(variant: str | None) -> dict:
    """The design record the mutants of ``variant`` run on (None: the flying design's committed record)."""
    from generator import record as records

    if variant is None:
        return records.read(records.path_for(DESIGN))
    design_file, changes = VARIANTS[variant]
    rec = records.read(records.path_for(ROOT / design_file))
    for axis, adaptive in changes.items():
        rec["axes"][axis]["adaptive"].update(adaptive)
        rec["axes"][axis]["flight_code"] = records._flight_code(rec, axis)
    return rec


class Baseline:
    """The unmutated generated code of every (variant, axis, back-end) the mutants use, made on demand, with
    the record each was generated from."""

    def __init__(self, out: Path = MUT_OUT):
        self.out = out
        self.records: dict = {}
        self.cache: dict = {}

    def record(self, variant):
        if variant not in self.records:
            self.records[variant] = variant_record(variant)
        return self.records[variant]

    def get(self, variant, axis: str, numeric: str):
        """(gen directory, AxisResult) of the unmutated code."""
        from generator.codegen.generate import generate
        from generator.codegen.render import write_outputs

        key = (variant, axis, numeric)
        if key not in self.cache:
            g = generate(copy.deepcopy(self.record(variant)), numeric=numeric, axes=[axis])
            d = self.out / f"gen-{variant or 'flying'}-{axis}-{numeric}"
            if d.exists():
                shutil.rmtree(d)
            write_outputs(d, g.files, g.manifest, g.record_text)
            self.cache[key] = (d, g.axes[0])
        return self.cache[key]


def _manifest(gen: Path):
    from generator import contract

    return contract.read(gen)


def _sequences(d, steps: int = 1500):
    h = _harness()
    return {kind: h.sequences(d, steps, 11, kind) for kind in ("random", "saturating", "faults")}


def check_back_to_back(r, numeric: str, gen: Path) -> tuple[bool, str]:
    """The compiled step against the generator's model built from ``r`` (the AxisResult the code was generated
    with: for a generator-stage mutant, its own)."""
    from generator.codegen.reference import FixedModel, FloatModel, closed_loop_sequence, to_raw

    h = _harness()
    c = h.Compiled(gen, r.ir)
    d = r.discrete
    zstep = 0.05 * float(np.min(d.z_max - d.z_min))
    seqs = _sequences(d)
    with np.errstate(all="ignore"):
        seqs["closed_loop"] = closed_loop_sequence(d, FloatModel(d), 1500, zstep, 1e-4, 11)
    if numeric == "fixed":
        fy, fz = r.formats.frac["y"][0], r.formats.frac["zc"][0]
        bad = 2 ** 31 - 1
        conv = lambda y, z: ([to_raw(v, fy) if np.isfinite(v) else bad for v in y],
                             [to_raw(v, fz) if np.isfinite(v) else -bad for v in z])
        for kind, (Y, Z, A) in seqs.items():
            Uc, Sc, Um, Sm, tc, tm = h.run_pair(c, FixedModel(d, r.formats), Y, Z, A, conv)
            if not (np.array_equal(Uc, Um) and np.array_equal(Sc, Sm) and np.array_equal(tc, tm)):
                k = int(np.argmax(np.any(Uc != Um, axis=1) | (Sc != Sm))) if len(Uc) else 0
                return False, f"{kind}: differs from the bit-exact model (first at step {k})"
        return True, "bit for bit on 4 x 1500 steps"
    for kind, (Y, Z, A) in seqs.items():
        with np.errstate(all="ignore"):
            Uc, Sc, Um, Sm, tc, tm = h.run_pair(c, FloatModel(d), Y, Z, A)
        du = float(np.max(np.abs(Uc - Um))) if np.all(np.isfinite(Uc)) and np.all(np.isfinite(Um)) else float("inf")
        dth = float(np.max(np.abs(tc - tm))) if np.all(np.isfinite(tc)) and np.all(np.isfinite(tm)) else float("inf")
        if not du <= 2e-3 or not dth <= 1e-3 * max(1.0, float(np.max(np.abs(tm)))) or np.mean(Sc == Sm) < 0.99:
            return False, f"{kind}: |u - model| {du:.3g} deg, |Theta - model| {dth:.3g}, status equal on " \
                          f"{100 * np.mean(Sc == Sm):.1f} %"
    return True, "within tolerance on 4 x 1500 steps"


def check_frequency(r, rec: dict, gen: Path) -> tuple[bool, str]:
    h = _harness()
    c = h.Compiled(gen, r.ir)
    try:
        with np.errstate(all="ignore"):
            err = h.step_frequency_response_error(c, r, rec["axes"][r.name])
    except AssertionError as exc:
        return False, str(exc)
    return bool(err <= 1.0), f"{err:.3g} x the tolerance"


def independent_io(r, gen: Path, numeric: str):
    from . import independent

    import json

    c = _harness().Compiled(gen, r.ir)
    axes = json.loads((gen / "manifest.json").read_text())["axes"]
    return independent.Io(c, next(a for a in axes if a["name"] == r.name), numeric)


def check_independent(name: str, r, rec: dict, numeric: str, gen: Path, truth) -> tuple[bool, str]:
    """One of the checks of verify/independent.py: expected values from the record ``rec`` (the unmutated
    design), the compiled step read through its API and manifest."""
    from . import independent as ind

    io = independent_io(r, gen, numeric)
    with np.errstate(all="ignore"):
        try:
            if name in ("freq-record-off", "freq-record-on"):
                ok, detail, _ = ind.frequency(io, truth, adapt=name.endswith("on"))
            elif name == "update-law":
                ok, detail, _ = ind.update_law(io, truth, _sequences(r.discrete, 600))
            elif name == "closed-loop":
                ok, detail = ind.closed_loop(io, truth, r.name)
            else:
                ok, detail = ind.contract(io, truth, _sequences(r.discrete, 1500))
        except AssertionError as exc:
            return False, str(exc)
    return bool(ok), detail


def check_eva(gen: Path, numeric: str, axis: str, formats: dict, out: Path) -> tuple[bool, str]:
    from . import eva

    # the step from the invariant box, then P_set_trim and the accessors from any state (eva.API_STATES)
    runs = [eva.run_one(gen, numeric, axis, formats, out)]
    runs += [eva.run_one(gen, numeric, axis, formats, out / f"api-{state}", state=state, kind="api")
             for state in eva.API_STATES[numeric]]
    bad = [r for r in runs if not r.proven]
    if not bad:
        return True, f"{sum(r.alarms for r in runs)} alarms, {sum(len(r.gated) for r in runs)} gated assertions " \
                     f"valid ({len(runs)} runs)"
    r = bad[0]
    unproved = sorted(k for k, v in r.gated.items() if v != "Valid")
    return False, f"{r.function} ({r.state}): {r.alarms} alarm(s), {r.preconditions_open} open precondition(s), " \
                  f"unproved: {', '.join(unproved[:4]) or '-'}"


def check_fuzz(gen: Path, axis: str, formats: dict, out: Path) -> tuple[bool, str]:
    from . import fuzz

    t = fuzz.build_step(gen, axis, formats, out)
    rep = fuzz.replay(t, out)
    if rep.crashed:
        return False, f"a committed seed crashes it (log {rel(rep.log)})"
    r = fuzz.fuzz(t, out=out, runs=FUZZ_RUNS, seed=FUZZ_SEED)
    if r.crashed:
        return False, f"crash after at most {FUZZ_RUNS} executions (seed {FUZZ_SEED}; log {rel(r.log)})"
    return True, f"{r.executions} executions, no crash"


@dataclass
class Case:
    """What the checks of one compiled axis need: its code, the AxisResult it was generated with, the record
    that says what it must compute (the unmutated design's), and the fixed-point formats for Eva and the fuzzer."""

    variant: str | None
    axis: str
    numeric: str
    gen: Path
    result: object
    rec: dict
    formats: dict


def run_checks(case: Case, work: Path, checks=CHECKS, refusal: str | None = None) -> dict[str, tuple[bool, str]]:
    """Every check on the generated code of ``case``: name -> (passed, detail); ``refusal``: what codegen
    without --force said, if it refused."""
    from . import independent

    try:
        truth = independent.truth(case.rec, case.axis)
        out = {}
        for name in checks:
            if name == "codegen":
                out[name] = (refusal is None, refusal or "generates")
            elif name == "back-to-back":
                out[name] = check_back_to_back(case.result, case.numeric, case.gen)
            elif name == "frequency":
                out[name] = check_frequency(case.result, case.rec, case.gen)
            elif name == "closed-loop" and case.variant is not None:
                continue        # not run: see NOT_ON_VARIANTS
            elif name in INDEPENDENT:
                out[name] = check_independent(name, case.result, case.rec, case.numeric, case.gen, truth)
            elif name == "eva":
                out[name] = check_eva(case.gen, case.numeric, case.axis, case.formats, work / "eva")
            elif name == "fuzz":
                out[name] = check_fuzz(case.gen, case.axis, case.formats, work / "fuzz")
            else:
                raise VerifyError(f"unknown check {name!r} (checks: {', '.join(CHECKS)})")
        return out
    except Exception as exc:    # noqa: BLE001 - a mutant the C compiler refuses is a broken mutant, not a kill
        if type(exc).__name__ in ("VerificationError", "CompileError"):
            raise MutationError(f"{case.gen}: the mutated code does not compile ({exc}); rewrite the mutant") from exc
        raise


def control_case(base: Baseline, variant, axis: str, numeric: str) -> Case:
    gen, r = base.get(variant, axis, numeric)
    fixed_gen, _ = base.get(variant, axis, "fixed")
    return Case(variant, axis, numeric, gen, r, base.record(variant), _manifest(fixed_gen).axis(axis).formats)


def mutant_case(base: Baseline, m: Mutant, work: Path) -> tuple[Case, str | None]:
    """The mutated code of ``m`` in work/gen and its Case; codegen's refusal without --force, if any."""
    ctl = control_case(base, m.variant, m.axis, m.numeric)
    if m.generator_stage:
        r, refusal = generate_mutant(m, ctl.rec, work / "gen")
        formats = _manifest(work / "gen").axis(m.axis).formats if m.numeric == "fixed" else ctl.formats
        return Case(m.variant, m.axis, m.numeric, work / "gen", r, ctl.rec, formats), refusal
    gen = apply(m, ctl.gen, work / "gen", ctl.result.prefix)
    return Case(m.variant, m.axis, m.numeric, gen, ctl.result, ctl.rec, ctl.formats), None


@dataclass
class Row:
    mutant: Mutant | None       # None: the unmutated code (control)
    variant: str | None
    axis: str
    numeric: str
    results: dict[str, tuple[bool, str]]
    seconds: float

    @property
    def killed_by(self) -> list[str]:
        return [k for k, (ok, _) in self.results.items() if not ok]


def run(mutants=MUTANTS, checks=CHECKS, out: Path = MUT_OUT, log=None, save=None,
        done: tuple[list[Row], list[Row]] = ([], [])) -> tuple[list[Row], list[Row]]:
    """(control rows, mutant rows). Raises VerifyError if the unmutated code fails a check. ``save(controls,
    rows)`` is called after every control and defect (the rows file of a run that can be resumed); ``done``
    holds the rows of an earlier run of the same checks, whose controls and defects are not run again."""
    base = Baseline(out)
    controls = list(done[0])
    have = {(r.variant, r.axis, r.numeric) for r in controls}
    for variant, axis, numeric in sorted({(m.variant or "", m.axis, m.numeric) for m in mutants}):
        variant = variant or None
        if (variant, axis, numeric) in have:
            continue
        t0 = time.perf_counter()
        res = run_checks(control_case(base, variant, axis, numeric), out / f"control-{variant or 'flying'}-{axis}-{numeric}",
                         checks)
        controls.append(Row(None, variant, axis, numeric, res, time.perf_counter() - t0))
        bad = {k: v[1] for k, v in res.items() if not v[0]}
        if bad:
            raise VerifyError(f"the unmutated {numeric} code ({axis}, {variant or 'flying design'}) fails "
                              f"{', '.join(bad)}: {bad}")
        if log:
            log(f"control {variant or 'flying'} {axis} {numeric}: passes ({controls[-1].seconds:.0f} s)")
        if save:
            save(controls, [])
    rows = [r for r in done[1] if r.mutant in mutants]
    finished = {r.mutant.key for r in rows}
    for m in mutants:
        if m.key in finished:
            continue
        work = out / m.key
        t0 = time.perf_counter()
        case, refusal = mutant_case(base, m, work)
        rows.append(Row(m, m.variant, m.axis, m.numeric, run_checks(case, work, checks, refusal),
                        time.perf_counter() - t0))
        if log:
            log(f"{m.key}: {', '.join(rows[-1].killed_by) or 'NOT CAUGHT'} ({rows[-1].seconds:.0f} s)")
        if save:
            save(controls, rows)
    order = {m.key: i for i, m in enumerate(MUTANTS)}
    rows.sort(key=lambda r: order[r.mutant.key])
    return controls, rows


def rows_to_json(controls: list[Row], rows: list[Row]) -> list[dict]:
    return [{"key": r.mutant.key if r.mutant else None, "variant": r.variant, "axis": r.axis, "numeric": r.numeric,
             "results": {k: list(v) for k, v in r.results.items()}, "seconds": r.seconds} for r in controls + rows]


def rows_from_json(parts: list[list[dict]]) -> tuple[list[Row], list[Row]]:
    """Rows of several partial runs (each a subset of the checks) merged per defect, in MUTANTS order."""
    by_key = {m.key: m for m in MUTANTS}
    merged: dict = {}
    for part in parts:
        for e in part:
            k = (e["key"], e["variant"], e["axis"], e["numeric"])
            if e["key"] is not None:        # a later part's row of a mutant replaces one on another variant
                for stale in [x for x in merged if x[0] == e["key"] and x != k]:
                    del merged[stale]
            row = merged.setdefault(k, Row(by_key[e["key"]] if e["key"] else None, e["variant"], e["axis"],
                                           e["numeric"], {}, 0.0))
            row.results.update({c: (bool(v[0]), v[1]) for c, v in e["results"].items()})
            row.seconds += e["seconds"]
    controls = sorted((r for r in merged.values() if r.mutant is None),
                      key=lambda r: (r.variant or "", r.axis, r.numeric))
    order = {m.key: i for i, m in enumerate(MUTANTS)}
    rows = sorted((r for r in merged.values() if r.mutant is not None), key=lambda r: order[r.mutant.key])
    return controls, rows


def _where(variant, axis) -> str:
    return f"{axis}{'' if variant is None else ', ' + variant + ' variant'}"


def report(controls: list[Row], rows: list[Row], path: Path, checks=CHECKS) -> str:
    L = ["# Seeded defects: kill matrix", "",
         f"Design {rel(DESIGN)} (the one the SIL flies, from its committed record), both axes. Variants: "
         + "; ".join(f"{k}: {v[0]}" + (f" with {v[1]}" if v[1] else "") for k, v in VARIANTS.items())
         + " (the flying design's dead-zone is 0 and its projection bounds are not reached by the sequences). "
         "Mutants: verify/mutation.py MUTANTS. `killed` = the check fails on the mutated code; `-` = it still "
         "passes; `not run` = not run on this row (closed-loop: not on the variants, whose dead-zone or bound stops "
         "adaptation by design; any other: a partial run that left the check out, --skip or --check). "
         "Checks that share nothing with the generator's model: " + ", ".join(INDEPENDENT) + ".", "",
         "| defect | stage | axis | back-end | " + " | ".join(checks) + " | caught by |",
         "|---|---|---|---|" + "---|" * len(checks) + "---|"]
    for r in controls:
        L.append(f"| (none: the generated code) | - | {_where(r.variant, r.axis)} | {r.numeric} | " + " | ".join(
            ("passes" if r.results[c][0] else "FAILS") if c in r.results else "not run" for c in checks) + " | control |")
    for r in rows:
        cells = [("killed" if not r.results[c][0] else "-") if c in r.results else "not run" for c in checks]
        verdict = ", ".join(r.killed_by) if r.killed_by else "**NOT CAUGHT: a gap in the evidence**"
        L.append(f"| {r.mutant.name} | {r.mutant.stage} | {_where(r.variant, r.axis)} | {r.numeric} | "
                 + " | ".join(cells) + f" | {verdict} |")
    L += ["", "## Summary", ""] + summary(rows, checks)
    L += ["", "## Share of the tolerance the unmutated code uses", ""]
    for r in controls:
        L.append(f"- {_where(r.variant, r.axis)}, {r.numeric}: " + "; ".join(
            f"{c}: {r.results[c][1]}" for c in ("frequency", "freq-record-off", "freq-record-on", "update-law")
            if c in r.results))
    L += ["", "## Details", ""]
    for r in rows:
        L.append(f"- {r.mutant.key} ({r.mutant.stage}): {r.mutant.what}. " + "; ".join(
            f"{c}: {r.results[c][1]}" for c in checks if c in r.results)
            + (f"; single check: {r.mutant.why_single}" if r.mutant.why_single else "") + f" ({r.seconds:.0f} s)")
    text = "\n".join(L) + "\n"
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(text)
    return text


def summary(rows: list[Row], checks=CHECKS) -> list[str]:
    """Counts per stage: mutants, caught, caught by an independent check, caught by one check only."""
    L = ["| stage | mutants | caught | by an independent check | by back-to-back | by one check only |",
         "|---|---|---|---|---|---|"]
    for stage in STAGES:
        sel = [r for r in rows if r.mutant.stage == stage]
        if not sel:
            continue
        L.append(f"| {stage} | {len(sel)} | {sum(bool(r.killed_by) for r in sel)} | "
                 f"{sum(any(c in INDEPENDENT for c in r.killed_by) for r in sel)} | "
                 f"{sum('back-to-back' in r.killed_by for r in sel)} | "
                 f"{sum(len(r.killed_by) == 1 for r in sel)} |")
    return L


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m verify.mutation", description=__doc__.splitlines()[0])
    ap.add_argument("--only", action="append", help="mutant name(s)")
    ap.add_argument("--numeric", choices=("fixed", "float32"), action="append", help="back-end(s)")
    ap.add_argument("--stage", choices=STAGES, action="append", help="stage(s)")
    ap.add_argument("--axis", choices=AXES, action="append", help="axis (axes)")
    ap.add_argument("--skip", choices=CHECKS, action="append", default=[], help="check(s) to leave out")
    ap.add_argument("--check", choices=CHECKS, action="append", help="run only these check(s)")
    ap.add_argument("--work", type=Path, default=MUT_OUT, help="folder for the generated code (default %(default)s)")
    ap.add_argument("--tag", default="all", help="name of this run's rows file (build/verify/mutation/rows-TAG.json)")
    ap.add_argument("--merge", nargs="+", metavar="TAG", help="no run: the matrix of the rows files of these tags")
    ap.add_argument("--resume", action="store_true",
                    help="go on with the rows file of --tag, written after every defect: what it holds (with the "
                         "same checks) is not run again")
    args = ap.parse_args(argv)
    if args.merge:
        import json

        try:
            parts = [json.loads((MUT_OUT / f"rows-{t}.json").read_text()) for t in args.merge]
        except (OSError, ValueError) as exc:
            print(f"verify.mutation: --merge: {exc}", file=sys.stderr)
            return 2
        controls, rows = rows_from_json(parts)
        return _finish(controls, rows, CHECKS, None)
    mutants = [m for m in MUTANTS if (not args.only or m.name in args.only)
               and (not args.numeric or m.numeric in args.numeric) and (not args.stage or m.stage in args.stage)
               and (not args.axis or m.axis in args.axis)]
    checks = tuple(c for c in CHECKS if c not in args.skip and (not args.check or c in args.check))
    if not mutants:
        print("verify.mutation: no mutant selected", file=sys.stderr)
        return 2
    import json

    MUT_OUT.mkdir(parents=True, exist_ok=True)
    rows_file, checks_file = MUT_OUT / f"rows-{args.tag}.json", MUT_OUT / f"rows-{args.tag}.checks.json"
    done: tuple[list[Row], list[Row]] = ([], [])
    if args.resume and rows_file.exists():
        try:
            before = json.loads(checks_file.read_text())
            done = rows_from_json([json.loads(rows_file.read_text())])
        except (OSError, ValueError, KeyError) as exc:
            print(f"verify.mutation: --resume: {rows_file}: {exc}", file=sys.stderr)
            return 2
        if before != list(checks):
            print(f"verify.mutation: --resume: {rows_file} was run with the checks {', '.join(before)}, not "
                  f"{', '.join(checks)}", file=sys.stderr)
            return 2
    checks_file.write_text(json.dumps(list(checks)))

    def save(controls, rows):
        rows_file.write_text(json.dumps(rows_to_json(controls, rows), indent=1))

    try:
        controls, rows = run(mutants, checks, out=args.work.resolve(),
                             log=lambda msg: print(msg, file=sys.stderr, flush=True), save=save, done=done)
    except VerifyError as exc:
        print(f"verify.mutation: {exc}", file=sys.stderr)
        return 2
    save(controls, rows)
    # the run's time: every control and defect it holds, over however many invocations made them
    return _finish(controls, rows, checks, math.fsum(r.seconds for r in controls + rows))


# What `make mutation` measured, per defect: every check that caught it (build/verify/mutation.md). A run whose
# kills differ from this, over the checks it made, fails: a change of the code or of a check that moves a kill is
# seen, and the README's figures (tests/test_verify_mutation.py) are the ones measured.
CAUGHT_BY: dict[str, tuple[str, ...]] = {
    'crm_coefficient_off_by_one_lsb-lateral-fixed': ('back-to-back',),
    'update_law_sign_flipped-lateral-fixed': ('back-to-back', 'update-law', 'closed-loop'),
    'update_law_sign_flipped-lateral-float32': ('back-to-back', 'update-law', 'closed-loop'),
    'deadzone_doubled-lateral-fixed': ('back-to-back', 'update-law'),
    'deadzone_doubled-lateral-float32': ('back-to-back', 'update-law'),
    'projection_bound_doubled-lateral-fixed': ('back-to-back', 'update-law', 'fuzz'),
    'projection_bound_doubled-lateral-float32': ('back-to-back', 'update-law', 'fuzz'),
    'input_check_removed-lateral-fixed': ('back-to-back', 'update-law', 'contract', 'eva', 'fuzz'),
    'input_check_removed-lateral-float32': ('back-to-back', 'update-law', 'contract', 'eva', 'fuzz'),
    'position_limit_removed-lateral-fixed': ('back-to-back', 'contract', 'eva', 'fuzz'),
    'position_limit_removed-lateral-float32': ('back-to-back', 'contract', 'eva', 'fuzz'),
    'saturation_removed-lateral-fixed': ('back-to-back', 'eva'),
    'rate_limit_off_by_one_lsb-lateral-fixed': ('back-to-back', 'contract', 'fuzz'),
    'rate_limit_off_by_one_step-lateral-float32': ('back-to-back', 'contract', 'fuzz'),
    'antiwindup_dropped-lateral-fixed': ('back-to-back', 'contract'),
    'antiwindup_dropped-lateral-float32': ('back-to-back', 'contract'),
    'shift_off_by_one-lateral-fixed': ('back-to-back', 'closed-loop', 'eva'),
    'set_trim_writes_before_refusing-lateral-fixed': ('contract', 'eva', 'fuzz'),
    'norm_q_returns_the_square-lateral-fixed': ('fuzz',),
    'rsqrt_three_newton_steps-lateral-float32': ('update-law', 'fuzz'),
    'update_law_sign_flipped-longitudinal-fixed': ('back-to-back', 'update-law', 'closed-loop'),
    'update_law_sign_flipped-longitudinal-float32': ('back-to-back', 'update-law', 'closed-loop'),
    'input_check_removed-longitudinal-float32': ('back-to-back', 'update-law', 'contract', 'eva', 'fuzz'),
    'adapt_ignored-lateral-fixed': ('back-to-back', 'update-law', 'closed-loop', 'contract', 'fuzz'),
    'adapt_ignored-longitudinal-float32': ('back-to-back', 'update-law', 'closed-loop', 'contract', 'fuzz'),
    'theta_not_frozen_on_refused_input-longitudinal-fixed': ('back-to-back', 'update-law', 'contract', 'fuzz'),
    'theta_not_frozen_on_refused_input-lateral-float32': ('back-to-back', 'update-law', 'contract', 'fuzz'),
    'antiwindup_inverted-longitudinal-fixed': ('back-to-back', 'frequency', 'freq-record-off', 'freq-record-on', 'contract'),
    'antiwindup_inverted-lateral-float32': ('back-to-back', 'frequency', 'freq-record-off', 'freq-record-on', 'closed-loop', 'contract'),
    'deadzone_inverted-lateral-float32': ('back-to-back', 'update-law'),
    'deadzone_inverted-longitudinal-fixed': ('back-to-back', 'update-law'),
    'rate_limiter_state_not_updated-lateral-fixed': ('back-to-back', 'closed-loop', 'contract', 'fuzz'),
    'rate_limiter_state_not_updated-longitudinal-float32': ('back-to-back', 'closed-loop', 'contract', 'fuzz'),
    'rate_limit_overrides_position_limit-lateral-fixed': ('back-to-back', 'contract', 'eva', 'fuzz'),
    'rate_limit_overrides_position_limit-longitudinal-float32': ('back-to-back', 'contract'),
    'rate_state_before_position_clamp-longitudinal-fixed': ('back-to-back', 'contract', 'eva'),
    'rate_state_before_position_clamp-lateral-float32': ('back-to-back', 'contract', 'eva'),
    'u_trim_not_added-lateral-fixed': ('contract',),
    'y_trim_not_subtracted-longitudinal-float32': ('contract',),
    'nan_command_accepted-lateral-float32': ('back-to-back', 'update-law', 'contract', 'fuzz'),
    'status_input_fault_dropped-longitudinal-fixed': ('back-to-back', 'contract', 'fuzz'),
    'status_adapt_frozen_dropped-lateral-float32': ('back-to-back', 'contract', 'fuzz'),
    'lambda_sign_flipped-lateral-float32': ('update-law', 'closed-loop'),
    'lambda_sign_flipped-longitudinal-fixed': ('update-law', 'closed-loop'),
    'gamma_x400-lateral-fixed': ('update-law',),
    'gamma_div10-longitudinal-float32': ('update-law', 'closed-loop'),
    'kx_perturbed-longitudinal-float32': ('frequency', 'freq-record-off', 'freq-record-on'),
    'l_perturbed-lateral-fixed': ('freq-record-off', 'freq-record-on'),
    'euler_for_zoh-lateral-float32': ('codegen', 'back-to-back', 'frequency', 'freq-record-off', 'freq-record-on', 'update-law', 'closed-loop', 'contract', 'fuzz'),
    'euler_for_zoh-longitudinal-float32': ('codegen', 'back-to-back', 'frequency', 'freq-record-off', 'freq-record-on', 'update-law', 'closed-loop', 'contract', 'fuzz'),
    'wrong_period-longitudinal-fixed': ('frequency', 'freq-record-off', 'freq-record-on'),
    'wrong_period-lateral-float32': ('frequency', 'freq-record-off', 'freq-record-on', 'closed-loop'),
    'T_missing_from_update_law-lateral-float32': ('back-to-back', 'update-law'),
    'T_missing_from_update_law-longitudinal-float32': ('back-to-back', 'update-law', 'closed-loop'),
    'crm_rows_swapped-lateral-float32': ('back-to-back', 'frequency', 'freq-record-off', 'freq-record-on', 'closed-loop'),
    'ad_transposed-longitudinal-fixed': ('update-law', 'closed-loop', 'contract', 'eva'),
    'u_channels_swapped-lateral-fixed': ('freq-record-off', 'freq-record-on', 'closed-loop'),
    'y_channels_swapped-lateral-float32': ('back-to-back', 'frequency', 'freq-record-off', 'freq-record-on', 'closed-loop'),
    'ey_rows_swapped-longitudinal-float32': ('back-to-back', 'update-law', 'closed-loop'),
    'y_format_one_bit_finer-lateral-fixed': ('freq-record-off', 'freq-record-on', 'update-law', 'closed-loop', 'contract', 'eva', 'fuzz'),
    'u_format_one_bit_coarser-longitudinal-fixed': ('frequency', 'freq-record-off', 'freq-record-on', 'contract', 'eva', 'fuzz'),
}


def differences(rows: list[Row]) -> list[str]:
    """Where a run's kills differ from CAUGHT_BY, over the checks the run made."""
    out = []
    for r in rows:
        declared = set(CAUGHT_BY.get(r.mutant.key, ())) & set(r.results)
        if set(r.killed_by) != declared:
            out.append(f"{r.mutant.key}: caught by {', '.join(r.killed_by) or 'nothing'}, CAUGHT_BY says "
                       f"{', '.join(sorted(declared)) or 'nothing'}")
    return out


def _finish(controls, rows, checks, seconds) -> int:
    path = OUT / "mutation.md"
    print(report(controls, rows, path, checks), end="")
    print(f"report: {rel(path)} ({len(rows)} mutants" + (f", {seconds:.0f} s)" if seconds is not None else ")"))
    rc = 0
    gaps = [r.mutant.key for r in rows if not r.killed_by]
    if gaps:
        print(f"verify.mutation: FAILED: not caught by any check: {', '.join(gaps)}", file=sys.stderr)
        rc = 1
    for d in differences(rows):
        print(f"verify.mutation: FAILED: {d}", file=sys.stderr)
        rc = 1
    return rc


if __name__ == "__main__":
    sys.exit(main())
