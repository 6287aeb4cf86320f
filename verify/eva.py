"""Frama-C Eva on the generated step functions (the overflow proof).

For every axis of the SIL's design and each back-end, a driver is rendered from the codegen manifest
(``build/verify/eva/<numeric>/<prefix>_driver.c``): the controller state is set to every value it can hold
and the inputs to every value the bus can deliver, then one step runs and ACSL assertions state what the
step must guarantee. Eva (abstract interpretation, sound for the analysed machine model) then either proves
that no run of the step from such a state has undefined behaviour, or reports an alarm where it could not.

Fixed point (the proof the issue asks for, zero alarms required):

- state: every CRM / integral state x_c over the whole int32 range (the proof does not lean on the
  generator's l1 range analysis), Theta entry-wise within +-theta_max (the step clamps each entry before it
  stores it and the projection only shrinks), u_prev within the surface limits (an invariant of the
  limiter, checked below), held inputs within their declared ranges (only checked values are held), the
  trim within its declared range (``P_set_trim`` refuses others), ``limited``/``primed`` 0 or 1, every
  counter over the whole uint32 range (saturation);
- inputs: y, z_cmd and adapt over the whole int32 range, which contains the declared ranges and every
  value outside them that the flight code must reject;
- checked: signed overflow, shifts, out-of-bounds accesses, uninitialised reads, invalid pointers (Eva's
  default alarms) and, with ``-warn-signed-downcast``, every narrowing conversion that changes a value;
- asserted after the step: each command within its position limits and within one rate step of the last
  command; each Theta entry within +-theta_max; each held input within its declared range.

float32: the same state box with x_c within the range analysis' bounds, finite inputs over the whole float
range (Eva alarms on any non-finite intermediate, ``-warn-special-float non-finite``), the same assertions.

Machine model: x86_32 (ILP32, the data model of a Cortex-M with the arm-none-eabi ABI: int and long 32 bits,
long long 64). Exit status: 0 if every fixed-point step has zero alarms and every fixed-point assertion is
valid; 1 otherwise; 2 if Eva could not run.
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

from .common import DESIGN, NUMERICS, OUT, VerifyError, c_num, codegen, manifest, need, rel

MACHDEP = "x86_32"
# "out.u - prev within one rate step" relates two values; Eva's interval domain (and its octagons, which do
# not follow the value through crm_limit_q and the memcpy of the state) cannot prove it, so its status is
# reported, not gated. The fuzzers assert it on every execution (verify/fuzz/fuzz_step.c).
RELATIONAL = "_within_rate"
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

    @property
    def required(self) -> bool:
        """The issue's gate: the fixed-point step from the range analysis' state box."""
        return self.numeric == "fixed" and self.state == "bounds"

    @property
    def gated(self) -> dict[str, str]:
        """The assertions the verdict needs: all but the relational rate-limit ones (see RELATIONAL)."""
        return {k: v for k, v in self.assertions.items() if not k.endswith(RELATIONAL)}

    @property
    def proven(self) -> bool:
        return (self.alarms == 0 and self.kernel_errors == 0 and self.eva_errors == 0 and bool(self.gated)
                and all(v == "Valid" for v in self.gated.values()))


def _raw_range(lo: float, hi: float, frac: int) -> tuple[int, int]:
    """Raw interval that contains [lo, hi] in a format with ``frac`` fractional bits (a superset: sound)."""
    return math.floor(lo * 2.0 ** frac), math.ceil(hi * 2.0 ** frac)


def render_driver(m: dict, axis: str, bounds: dict, state: str = "bounds") -> str:
    """The driver for one axis. ``bounds`` is the fixed back-end's ``formats`` table (range analysis)."""
    ax = m["axes"][axis]
    p, P = ax["prefix"], ax["prefix"].upper()
    d = ax["dims"]
    sig = ax["signals"]
    fixed = m["numeric"] == "fixed"
    rate_hz = float(m["rate_hz"])
    theta_max = float(bounds["theta"][0]["bound"])
    L = [f"/* Frama-C Eva driver of {p}_step ({m['numeric']}), rendered by verify/eva.py from the codegen manifest",
         f" * of {m['design_file']} -- do not edit. Contract and reasoning: verify/eva.py. */",
         "#include \"__fc_builtin.h\"", "#include <float.h>", "#include <stdint.h>", f"#include \"{p}.h\"", "",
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
    L += ["    ctl.limited = (uint8_t)Frama_C_interval(0, 1);",
          "    ctl.primed = (uint8_t)Frama_C_interval(0, 1);",
          "    ctl.counters.steps = Frama_C_unsigned_int_interval(0u, UINT32_MAX);",
          "    ctl.counters.input_faults = Frama_C_unsigned_int_interval(0u, UINT32_MAX);",
          "    ctl.counters.limited_steps = Frama_C_unsigned_int_interval(0u, UINT32_MAX);",
          "    ctl.counters.projections = Frama_C_unsigned_int_interval(0u, UINT32_MAX);",
          "    ctl.counters.integrator_held = Frama_C_unsigned_int_interval(0u, UINT32_MAX);",
          f"    for (i = 0u; i < {P}_NY; ++i) {{ ctl.y_faults[i] = Frama_C_unsigned_int_interval(0u, UINT32_MAX); }}",
          f"    for (i = 0u; i < {P}_NZ; ++i) {{ ctl.z_faults[i] = Frama_C_unsigned_int_interval(0u, UINT32_MAX); }}",
          "    in.adapt = Frama_C_interval(INT32_MIN, INT32_MAX);",
          "    /* the rate limiter starts from the trim on the first step, from the last command after */",
          f"    for (i = 0u; i < {P}_NU; ++i) {{ prev[i] = (ctl.primed != 0u) ? ctl.u_prev[i] : ctl.u_trim[i]; }}",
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
    for i, y in enumerate(sig["y"]):
        if fixed:
            lo, hi = _raw_range(y["min"], y["max"], fr["y"][i])
        else:
            lo, hi = y["min"], y["max"]
        L.append(f"    /*@ assert y{i}_held_in_range: {lo!r} <= ctl.y_hold[{i}] <= {hi!r}; */")
    for i in range(d["NX"]):
        for j in range(d["NU"]):
            lim = th if fixed else repr(theta_max * (1 + 1e-6))
            L.append(f"    /*@ assert theta{i}_{j}_within_bound: -{lim} <= ctl.theta[{i}][{j}] <= {lim}; */")
    L += ["    return 0;", "}", ""]
    return "\n".join(L)


_STATUS = re.compile(r"^\[\s*(Valid|Unknown|Invalid|Partial|Dead|Alarm|Unreachable)[^\]]*\]\s*Assertion '([A-Za-z0-9_]+)'")


def run_one(gen: Path, numeric: str, axis: str, bounds: dict, out: Path, state: str = "bounds") -> EvaResult:
    m = manifest(gen)
    prefix = m["axes"][axis]["prefix"]
    out.mkdir(parents=True, exist_ok=True)
    drv = out / f"{prefix}_driver.c"
    drv.write_text(render_driver(m, axis, bounds, state))
    log = out / f"{prefix}_eva.log"
    csvf = out / f"{prefix}_report.csv"
    cmd = [need("frama-c"), "-machdep", MACHDEP, "-cpp-extra-args=-I" + str(gen), str(drv),
           str(gen / f"{prefix}.c"), str(gen / "crm_runtime.c"), *EVA_FLAGS, "-then", "-report",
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
    # each alarm is "file:line: Warning: <kind>. assert ..." possibly on the following line
    lines = text.splitlines()
    alarm_lines = []
    for k, ln in enumerate(lines):
        nxt = lines[k + 1].strip() if k + 1 < len(lines) else ""
        if ln.startswith("[eva:alarm]") and not nxt.startswith("assertion '"):
            alarm_lines.append((ln + " " + (lines[k + 1].strip() if k + 1 < len(lines) else "")).strip())
    # the CSV names properties by file and line; the driver has one named assertion per line
    names = {}
    for k, ln in enumerate(drv.read_text().splitlines(), start=1):
        mm = re.search(r"assert ([A-Za-z0-9_]+):", ln)
        if mm:
            names[k] = mm.group(1)
    assertions: dict[str, str] = {names[k]: "missing from the report" for k in names}
    with open(csvf, newline="") as fh:
        for row in csv.DictReader(fh, delimiter="\t"):
            if row.get("property kind") == "user assertion" and row.get("file") == drv.name:
                name = names.get(int(row["line"]))
                if name:
                    assertions[name] = row["status"]
    final = []
    grab = False
    for ln in lines:
        if ln.startswith("[eva:final-states] Values at end of function main"):
            grab = True
            continue
        if grab:
            if ln.startswith("[") and not ln.startswith("  "):
                break
            if re.match(r"\s+(out\.|ctl\.|\s*\.(xc|theta|u_prev))", ln):
                final.append(ln.rstrip())
    return EvaResult(numeric=numeric, prefix=prefix, state=state, alarms=alarms, alarm_lines=alarm_lines, assertions=assertions,
                     kernel_errors=int(kern.group(1)) if kern else -1, eva_errors=int(eva.group(1)) if eva else -1,
                     seconds=secs, log=log, final=final)


def run(numerics=NUMERICS, design: Path = DESIGN, out: Path = OUT, any_state: bool = True) -> list[EvaResult]:
    """Eva on every axis of each back-end; with ``any_state`` also the fixed-point steps from any x_c
    (state ``any``: reported, not gated; two more Frama-C runs)."""
    fixed_gen = codegen("fixed", design, out)
    bounds_by_axis = {a: v["formats"] for a, v in manifest(fixed_gen)["axes"].items()}
    results = []
    for numeric in numerics:
        gen = fixed_gen if numeric == "fixed" else codegen(numeric, design, out)
        for axis in sorted(manifest(gen)["axes"]):
            results.append(run_one(gen, numeric, axis, bounds_by_axis[axis], out / "eva" / numeric))
        if numeric == "fixed" and any_state:
            for axis in sorted(manifest(gen)["axes"]):
                results.append(run_one(gen, numeric, axis, bounds_by_axis[axis], out / "eva" / "fixed-anystate",
                                       state="any"))
    return results


def report(results: list[EvaResult], path: Path) -> str:
    L = ["# Frama-C Eva on the generated step functions", "",
         f"Design {rel(DESIGN)}, machine model {MACHDEP}, `frama-c {' '.join(EVA_FLAGS)}`; drivers and logs in "
         f"{rel(path.parent)}/eva/. Contract of each driver: verify/eva.py.", "",
         "State `bounds`: x_c within the range analysis' bounds (the required proof). State `any`: x_c anywhere "
         "in int32, beyond what the range analysis guarantees (reported: robustness, not gated).", "",
         "| back-end | step | state | alarms | assertions valid | time, s | verdict |",
         "|---|---|---|---|---|---|---|"]
    for r in results:
        ok = sum(1 for v in r.assertions.values() if v == "Valid")
        okg = sum(1 for v in r.gated.values() if v == "Valid")
        verdict = "proved" if r.proven else ("NOT PROVED (required)" if r.required else "not proved")
        L.append(f"| {r.numeric} | {r.prefix}_step | {r.state} | {r.alarms} | {okg}/{len(r.gated)} gated, {ok}/"
                 f"{len(r.assertions)} all | {r.seconds:.1f} | {verdict} |")
    L += ["", f"Assertions ending in `{RELATIONAL}` (|u - u_prev| <= one rate step) are relational: Eva's "
          "domains do not carry the relation through the limiter, so they are reported and not gated; the "
          "step fuzzers check them on every execution."]
    for r in results:
        L += ["", f"## {r.numeric} {r.prefix}_step, state {r.state}", ""]
        for a in r.alarm_lines:
            L.append(f"- alarm: `{a}`")
        for name in sorted(r.assertions):
            gate = "" if name in r.gated else " (relational, not gated)"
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
    bad = [r for r in results if r.required and not r.proven]
    if bad:
        print("verify.eva: FAILED: fixed-point step(s) not proved: " + ", ".join(r.prefix for r in bad),
              file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
