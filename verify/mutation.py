"""Seeded defects: does the evidence catch what a user could plausibly break? (`make mutation`)

A fixed set of defects (MUTANTS), each a small, explicit, named source substitution on the generated C of one
axis or on the runtime copied beside it. A substitution whose pattern is not found as often as it says fails
the run loudly (MutationError): a template or runtime change must be noticed, never leave a mutant silently
unapplied. Each mutant is applied to a fresh copy of the generated code and put through the checks:

- ``back-to-back``: the compiled step against the generator's Python model of the same discrete algorithm
  (fixed point bit for bit, float32 within 2e-3 deg / 1e-3 of Theta / 99 % equal status words) on random,
  saturating, faulty and closed-loop input sequences (verify/harness.py, as in the test suite);
- ``frequency``: the step's frequency response against the continuous compensator built with python-control
  from the design object (verify/harness.py, step_frequency_response_error);
- ``eva``: Frama-C Eva's gate on the step (verify/eva.py: the fixed point's invariant-box proof, the float32
  limits);
- ``fuzz``: the step harness (verify/fuzz/fuzz_step.c, ASan + UBSan + its invariants) on the committed seeds
  and a fixed number of executions from a fixed seed.

The checks run on the lateral axis (two inputs) of the design the SIL flies, with the projection bound and a
dead-zone made small enough that the input sequences reach both (MUTATION_ADAPTIVE): a defect in code the
sequences never run could not be caught by anything. The unmutated code must pass every check (the control
row of the matrix) or the run stops. build/verify/mutation.md is the kill matrix (defect x check); a defect
no check catches fails the run (exit 1) and the matrix names it.
"""

from __future__ import annotations

import argparse
import copy
import re
import shutil
import sys
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .common import DESIGN, OUT, ROOT, VerifyError, rel

MUT_OUT = OUT / "mutation"
AXIS = "lateral"
# the lateral axis' adaptive settings for the mutation runs: a bound and a dead-zone the sequences reach
MUTATION_ADAPTIVE = {"theta_max": 0.5, "deadzone": 0.02}
CHECKS = ("back-to-back", "frequency", "eva", "fuzz")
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
class Mutant:
    name: str
    numeric: str            # the back-end whose code it mutates
    what: str               # the defect, as a reviewer would describe it
    subs: tuple[Sub, ...]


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
           (Sub("{p}.c", r"^(    xn\[0\] = crm_rshift_rnd64\(\(int64_t\)ctl->xc\[0\] \* )(\d+)()", _plus(1)),)),
    Mutant("update_law_sign_flipped", "fixed", "Theta += instead of -= Gamma x_m (S1 e_y)^T sgn(Lambda) T",
           (Sub("{p}.c", r"^(\s+int64_t t = \(int64_t\)ctl->theta\[i\]\[j\]) -$", r"\1 +"),)),
    Mutant("update_law_sign_flipped", "float32", "Theta += instead of -= Gamma x_m (S1 e_y)^T sgn(Lambda) T",
           (Sub("{p}.c", r"^(\s+ctl->theta\[\d\]\[\d\]) -= (g\[\d\] \* s\[\d\];)$", r"\1 += \2", count=10),)),
    Mutant("deadzone_doubled", "fixed", "the dead-zone on ||S1 e_y|| twice the design's (its square 4x)",
           (Sub("{p}.c", r"^(    \} else if \(\(int64_t\)s\[0\] \* s\[0\] \+ \(int64_t\)s\[1\] \* s\[1\] <= INT64_C\()"
                r"(\d+)(\)\) \{)$", _times(4.0)),)),
    Mutant("deadzone_doubled", "float32", "the dead-zone on ||S1 e_y|| twice the design's (its square 4x)",
           (Sub("{p}.c", r"^(    \} else if \(s\[0\] \* s\[0\] \+ s\[1\] \* s\[1\] <= )([0-9.e+-]+)(f\) \{)$",
                _times(4.0, True)),)),
    Mutant("projection_bound_doubled", "fixed", "the projection onto ||Theta||_F <= 2 theta_max",
           (Sub("{p}.c", r"^(        if \(sumsq > INT64_C\()(\d+)(\)\) \{)$", _times(4.0)),
            Sub("{p}.c", r"^(            crm_project_q\(&ctl->theta\[0\]\[0\], \w+ \* \w+, \(uint64_t\)sumsq, )(\d+)(\);)$",
                _times(2.0)))),
    Mutant("projection_bound_doubled", "float32", "the projection onto ||Theta||_F <= 2 theta_max",
           (Sub("{p}.c", r"^(        if \(sumsq > )([0-9.e+-]+)(f\) \{)$", _times(4.0, True)),
            Sub("{p}.c", r"^(            crm_project_f\(&ctl->theta\[0\]\[0\], \w+ \* \w+, sumsq, )([0-9.e+-]+)(f\);)$",
                _times(2.0, True)))),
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
    Mutant("shift_off_by_one", "fixed", "the rounding shift of the CRM row x_m[1] one bit short",
           (Sub("{p}.c", r"^(    xn\[1\] = crm_rshift_rnd64\(.*, )(\d+)(u\);)$", _plus(-1)),)),
    # defects in the accessors and set_trim
    Mutant("set_trim_writes_before_refusing", "fixed",
           "set_trim stores y_trim before its range checks (a refused trim changes the state)",
           (Sub("{p}.c", r"^(    if \(\(ctl == NULL\) \|\| \(y_trim == NULL\) \|\| \(u_trim == NULL\)\) \{\n"
                r"        return CRM_ERR_INVALID_ARGUMENT;\n    \}\n)",
                r"\1    (void)memcpy(ctl->y_trim, y_trim, sizeof ctl->y_trim);\n"),)),
    Mutant("norm_q_returns_the_square", "fixed", "crm_norm_q returns the squared norm (saturated to uint32)",
           (Sub("crm_runtime_fixed.c", r"^    return crm_isqrt_ceil64\(sumsq\);$",
                "    return (sumsq > UINT32_MAX) ? UINT32_MAX : (uint32_t)sumsq;"),)),
    # One or two Newton steps fewer are no defect (the error is below float rounding after 4 of the 6: 0.24 ->
    # 0.086 -> 0.011 -> 1.9e-4 -> 5e-8); three fewer leave 1.9e-4 relative.
    Mutant("rsqrt_three_newton_steps", "float32", "the reciprocal square root shared by crm_rsqrt_f and the projection's scale "
           "(crm_rsqrt_above_1_f) takes 3 Newton steps instead of 6",
           (Sub("crm_runtime_float32.c", r"^(    for \(k = 0u; k < )6(u; \+\+k\) \{\n        r = r \* \(1\.5f)", r"\g<1>3\2"),)),
)


def apply(mutant: Mutant, gen: Path, dst: Path, prefix: str) -> Path:
    """A copy of ``gen`` in ``dst`` with the mutant's substitutions applied. Raises MutationError if a
    pattern matches other than ``count`` times, or if the substitution changed nothing."""
    if dst.exists():
        shutil.rmtree(dst)
    shutil.copytree(gen, dst, ignore=shutil.ignore_patterns("_cffi"))
    for sub in mutant.subs:
        path = dst / sub.file.format(p=prefix)
        text = path.read_text()
        new, n = re.subn(sub.pattern, sub.repl, text, flags=re.MULTILINE)
        if n != sub.count or new == text:
            raise MutationError(f"mutant {mutant.name} ({mutant.numeric}): pattern {sub.pattern!r} matched {n} "
                                f"time(s) in {path.name}, expected {sub.count}: the generated code or runtime "
                                "changed; rewrite the mutant")
        path.write_text(new)
    return dst


# ---- the checks ----------------------------------------------------------------------------------------------

def _harness():
    from . import harness

    return harness


def mutation_design() -> dict:
    """The design object the mutants are checked on (see MUTATION_ADAPTIVE)."""
    from generator.design import run

    h = _harness()
    return h.design_with(run(DESIGN), AXIS, **MUTATION_ADAPTIVE)


class Baseline:
    """The unmutated generated code of both back-ends (the mutation design) and what the checks need."""

    def __init__(self, out: Path = MUT_OUT):
        from generator.codegen.generate import generate
        from generator.codegen.render import write_outputs

        self.design = mutation_design()
        self.out = out
        self.gen, self.result = {}, {}
        for numeric in ("fixed", "float32"):
            g = generate(copy.deepcopy(self.design), numeric=numeric, axes=[AXIS])
            d = out / f"gen-{numeric}"
            if d.exists():
                shutil.rmtree(d)
            write_outputs(d, g.files, g.manifest, g.record_text)
            self.gen[numeric], self.result[numeric] = d, g.axes[0]
        self.prefix = self.result["fixed"].prefix
        self.fixed_formats = _manifest(self.gen["fixed"]).axis(AXIS).formats


def _manifest(gen: Path):
    from generator import contract

    return contract.read(gen)


def check_back_to_back(base: Baseline, numeric: str, gen: Path) -> tuple[bool, str]:
    from generator.codegen.reference import FixedModel, FloatModel, closed_loop_sequence, to_raw

    h = _harness()
    r = base.result[numeric]
    c = h.Compiled(gen, r.ir)
    d = r.discrete
    zstep = 0.05 * float(np.min(d.z_max - d.z_min))
    seqs = {kind: h.sequences(d, 1500, 11, kind) for kind in ("random", "saturating", "faults")}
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
        Uc, Sc, Um, Sm, tc, tm = h.run_pair(c, FloatModel(d), Y, Z, A)
        du = float(np.max(np.abs(Uc - Um))) if np.all(np.isfinite(Uc)) else float("inf")
        dth = float(np.max(np.abs(tc - tm)))
        if du > 2e-3 or dth > 1e-3 * max(1.0, float(np.max(np.abs(tm)))) or np.mean(Sc == Sm) < 0.99:
            return False, f"{kind}: |u - model| {du:.3g} deg, |Theta - model| {dth:.3g}, status equal on " \
                          f"{100 * np.mean(Sc == Sm):.1f} %"
    return True, "within tolerance on 4 x 1500 steps"


def check_frequency(base: Baseline, numeric: str, gen: Path) -> tuple[bool, str]:
    h = _harness()
    r = base.result[numeric]
    c = h.Compiled(gen, r.ir)
    try:
        err = h.step_frequency_response_error(c, r, base.design["axes"][AXIS])
    except AssertionError as exc:
        return False, str(exc)
    return err <= 1.0, f"{err:.3g} x the tolerance"


def check_eva(base: Baseline, numeric: str, gen: Path, out: Path) -> tuple[bool, str]:
    from . import eva

    # the step from the invariant box, then P_set_trim and the accessors from any state (eva.API_STATES)
    runs = [eva.run_one(gen, numeric, AXIS, base.fixed_formats, out)]
    runs += [eva.run_one(gen, numeric, AXIS, base.fixed_formats, out / f"api-{state}", state=state, kind="api")
             for state in eva.API_STATES[numeric]]
    bad = [r for r in runs if not r.proven]
    if not bad:
        return True, f"{sum(r.alarms for r in runs)} alarms, {sum(len(r.gated) for r in runs)} gated assertions " \
                     f"valid ({len(runs)} runs)"
    r = bad[0]
    unproved = sorted(k for k, v in r.gated.items() if v != "Valid")
    return False, f"{r.function} ({r.state}): {r.alarms} alarm(s), {r.preconditions_open} open precondition(s), " \
                  f"unproved: {', '.join(unproved[:4]) or '-'}"


def check_fuzz(base: Baseline, numeric: str, gen: Path, out: Path) -> tuple[bool, str]:
    from . import fuzz

    t = fuzz.build_step(gen, AXIS, base.fixed_formats, out)
    rep = fuzz.replay(t, out)
    if rep.crashed:
        return False, f"a committed seed crashes it (log {rel(rep.log)})"
    r = fuzz.fuzz(t, out=out, runs=FUZZ_RUNS, seed=FUZZ_SEED)
    if r.crashed:
        return False, f"crash after at most {FUZZ_RUNS} executions (seed {FUZZ_SEED}; log {rel(r.log)})"
    return True, f"{r.executions} executions, no crash"


def run_checks(base: Baseline, numeric: str, gen: Path, work: Path, checks=CHECKS) -> dict[str, tuple[bool, str]]:
    """Every check on the generated code in ``gen``: name -> (passed, detail)."""
    try:
        return _run_checks(base, numeric, gen, work, checks)
    except Exception as exc:    # noqa: BLE001 - a mutant the C compiler refuses is a broken mutant, not a kill
        if type(exc).__name__ in ("VerificationError", "CompileError"):
            raise MutationError(f"{gen}: the mutated code does not compile ({exc}); rewrite the mutant") from exc
        raise


def _run_checks(base: Baseline, numeric: str, gen: Path, work: Path, checks) -> dict[str, tuple[bool, str]]:
    out = {}
    for name in checks:
        if name == "back-to-back":
            out[name] = check_back_to_back(base, numeric, gen)
        elif name == "frequency":
            out[name] = check_frequency(base, numeric, gen)
        elif name == "eva":
            out[name] = check_eva(base, numeric, gen, work / "eva")
        elif name == "fuzz":
            out[name] = check_fuzz(base, numeric, gen, work / "fuzz")
        else:
            raise VerifyError(f"unknown check {name!r} (checks: {', '.join(CHECKS)})")
    return out


@dataclass
class Row:
    mutant: Mutant | None       # None: the unmutated code (control)
    numeric: str
    results: dict[str, tuple[bool, str]]
    seconds: float

    @property
    def killed_by(self) -> list[str]:
        return [k for k, (ok, _) in self.results.items() if not ok]


def run(mutants=MUTANTS, checks=CHECKS, out: Path = MUT_OUT) -> tuple[list[Row], list[Row]]:
    """(control rows, mutant rows). Raises VerifyError if the unmutated code fails a check."""
    base = Baseline(out)
    controls = []
    for numeric in sorted({m.numeric for m in mutants}):
        t0 = time.perf_counter()
        res = run_checks(base, numeric, base.gen[numeric], out / f"control-{numeric}", checks)
        controls.append(Row(None, numeric, res, time.perf_counter() - t0))
        bad = {k: v[1] for k, v in res.items() if not v[0]}
        if bad:
            raise VerifyError(f"the unmutated {numeric} code fails {', '.join(bad)}: {bad}")
    rows = []
    for m in mutants:
        work = out / f"{m.name}-{m.numeric}"
        gen = apply(m, base.gen[m.numeric], work / "gen", base.prefix)
        t0 = time.perf_counter()
        rows.append(Row(m, m.numeric, run_checks(base, m.numeric, gen, work, checks), time.perf_counter() - t0))
    return controls, rows


def report(controls: list[Row], rows: list[Row], path: Path, checks=CHECKS) -> str:
    L = ["# Seeded defects: kill matrix", "",
         f"Design {rel(DESIGN)}, axis {AXIS}, adaptive settings {MUTATION_ADAPTIVE} (so that the projection and "
         "the dead-zone act in the sequences). Mutants: verify/mutation.py MUTANTS. `killed` = the check fails on "
         "the mutated code; `-` = it still passes.", "",
         "| defect | back-end | " + " | ".join(checks) + " | verdict |",
         "|---|---|" + "---|" * len(checks) + "---|"]
    for r in controls:
        L.append(f"| (none: the generated code) | {r.numeric} | " + " | ".join(
            "passes" if r.results[c][0] else "FAILS" for c in checks) + " | control |")
    for r in rows:
        cells = ["killed" if not r.results[c][0] else "-" for c in checks]
        verdict = f"caught by {', '.join(r.killed_by)}" if r.killed_by else "**NOT CAUGHT: a gap in the evidence**"
        L.append(f"| {r.mutant.name} | {r.numeric} | " + " | ".join(cells) + f" | {verdict} |")
    L += ["", "## Details", ""]
    for r in rows:
        L.append(f"- {r.mutant.name} ({r.numeric}): {r.mutant.what}. " + "; ".join(
            f"{c}: {r.results[c][1]}" for c in checks) + f" ({r.seconds:.0f} s)")
    text = "\n".join(L) + "\n"
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(text)
    return text


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m verify.mutation", description=__doc__.splitlines()[0])
    ap.add_argument("--only", action="append", help="mutant name(s)")
    ap.add_argument("--numeric", choices=("fixed", "float32"), action="append", help="back-end(s)")
    args = ap.parse_args(argv)
    mutants = [m for m in MUTANTS if (not args.only or m.name in args.only)
               and (not args.numeric or m.numeric in args.numeric)]
    if not mutants:
        print("verify.mutation: no mutant selected", file=sys.stderr)
        return 2
    try:
        controls, rows = run(mutants)
    except VerifyError as exc:
        print(f"verify.mutation: {exc}", file=sys.stderr)
        return 2
    path = OUT / "mutation.md"
    print(report(controls, rows, path), end="")
    print(f"report: {rel(path)}")
    gaps = [f"{r.mutant.name} ({r.numeric})" for r in rows if not r.killed_by]
    if gaps:
        print(f"verify.mutation: FAILED: not caught by any check: {', '.join(gaps)}", file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
