"""libFuzzer harnesses (clang, ASan + UBSan) of the flight code and of the FCU's bus paths.

Targets (sources in verify/fuzz/, binaries and working corpora in build/verify/fuzz/):

- ``can-<numeric>``: the FCU's CAN receive path (frame checks, cantools decoders) and the steps it triggers;
- ``mavlink-<numeric>``: the FCU's MAVLink parser and CRM_SETPOINT handling, interleaved with steps;
- ``datagrams-<numeric>``: the ground link as sequences of datagrams (garbage, cut packets, valid requests),
  without and with a MAVLink 2 signing key: a valid request alone in its datagram is always parsed and
  answered, whatever came before it; with a key, unsigned, wrongly signed and replayed requests never are, each
  counts in its own counter, and everything the FCU sends verifies with the key;
- ``step-<numeric>-<prefix>``: one generated controller step fed arbitrary bytes as inputs.

Each harness aborts on a violated invariant (non-finite or out-of-limit command, a rate step exceeded, an
invalid input not flagged or adapted on, Theta beyond its bound); ASan and UBSan (no recovery) abort on
memory errors and undefined behaviour. ``python -m verify.fuzz run --seconds S`` fuzzes every target for S
seconds starting from the committed seeds (verify/fuzz/corpus/<target>/, never written by a run) and prints
the executions; ``replay`` runs every committed seed once. Exit 1 on any crash, 2 if a harness cannot be built.
"""

from __future__ import annotations

import argparse
import hashlib
import os
import math
import re
import shutil
import struct
import subprocess
import sys
from dataclasses import dataclass
from pathlib import Path

from generator import contract
from generator.codegen.ir import theta_norm_rel_err

from .common import (DESIGN, NUMERICS, OUT, ROOT, VerifyError, axis_names, c_num, codegen, declared_ranges, locked,
                     manifest, need, rel)

SRC = ROOT / "verify" / "fuzz"
CORPUS = SRC / "corpus"
FUZZ_OUT = OUT / "fuzz"
SAN = ["-fsanitize=fuzzer,address,undefined,float-divide-by-zero", "-fno-sanitize-recover=all"]
CFLAGS = ["-std=c99", "-g", "-O1", "-fno-omit-frame-pointer", "-Wall", "-Wno-address-of-packed-member",
          "-Wno-unused-parameter", "-Wno-sign-compare", "-Wno-unused-function"]
# What a step harness' corpus must drive the step through (fz_report of fuzz_step.c): the Theta projection,
# the command limiters and the input checks; a run whose corpus leaves one of them at zero fails.
MUST_REACH = ("projections", "limited", "input_faults")


@dataclass
class Target:
    name: str
    kind: str          # can, mavlink, step
    numeric: str
    binary: Path


@dataclass
class FuzzResult:
    target: str
    executions: int
    seconds: float
    crashed: bool
    artifacts: list[str]
    corpus_size: int
    log: Path
    reached: dict[str, int] | None = None   # step harnesses after a run: counters summed over the corpus

    @property
    def exercised(self) -> str:
        return ", ".join(f"{k} {v}" for k, v in sorted(self.reached.items())) if self.reached else ""

    @property
    def unreached(self) -> list[str]:
        """The counters of MUST_REACH a step harness' corpus left at zero (empty for other targets)."""
        if self.reached is None:
            return []
        return [k for k in MUST_REACH if self.reached.get(k, 0) <= 0]


def _arr(name: str, ctype: str, vals, fixed: bool) -> str:
    return f"static const {ctype} {name}[] = {{ {', '.join(c_num(v, fixed) for v in vals)} }};"


def render_step_limits(m: contract.Manifest, axis: str, formats: dict) -> str:
    """fuzz_limits.h of a step harness: the declared ranges and limits, in the back-end's number format.

    Fixed point: raw values rounded inward (lo up, hi and the rate step down), as the generator does, so
    that the harness' idea of "valid" is the flight code's.
    """
    ax = m.axis(axis).raw
    sig, d, p = ax["signals"], ax["dims"], ax["prefix"]
    fixed = m.numeric == "fixed"
    rate = m.rate_hz
    theta_max = float(formats["theta"][0]["bound"])
    r = declared_ranges(ax, formats, fixed)
    (y_lo, y_hi), (z_lo, z_hi), (u_lo, u_hi) = r["y"], r["z"], r["u"]
    if fixed:
        fu = [e["frac_bits"] for e in formats["u"]]
        ft = formats["theta"][0]["frac_bits"]
        du = [max(1, math.floor(s["rate_max"] / rate * 2.0 ** f)) for s, f in zip(sig["u"], fu)]
        th = math.floor(theta_max * 2.0 ** ft)
    else:
        du = [s["rate_max"] / rate for s in sig["u"]]
        th = theta_max
    t = f"{p}_real_t"
    return "\n".join([
        f"/* Rendered by verify/fuzz.py from the codegen manifest ({m.numeric}, {p}) -- do not edit. */",
        "#ifndef CRMGEN_FUZZ_LIMITS_H", "#define CRMGEN_FUZZ_LIMITS_H", f"#include \"{p}.h\"",
        f"#define FZ_FIXED {1 if fixed else 0}", f"#define FZ_NY {d['NY']}u", f"#define FZ_NZ {d['NZ']}u",
        f"#define FZ_NU {d['NU']}u", f"#define FZ_NX {d['NX']}u",
        f"#define FZ_NORM_REL_ERR {theta_norm_rel_err(d['NX'] * d['NU'])!r}   /* the header's float32 norm contract */",
        _arr("fz_y_lo", t, y_lo, fixed), _arr("fz_y_hi", t, y_hi, fixed),
        _arr("fz_z_lo", t, z_lo, fixed), _arr("fz_z_hi", t, z_hi, fixed),
        _arr("fz_u_lo", t, u_lo, fixed), _arr("fz_u_hi", t, u_hi, fixed), _arr("fz_du", t, du, fixed),
        f"static const {t} fz_theta_max = {c_num(th, fixed)};", "#endif", ""])


def render_fcu_limits(m: contract.Manifest) -> str:
    from sil.build import SURFACES

    lo, hi = [0.0] * len(SURFACES), [0.0] * len(SURFACES)
    for ax in m.axes:
        for s in ax.signals["u"]:
            i = SURFACES.index(s["name"])
            lo[i], hi[i] = s["min"], s["max"]
    return "\n".join([
        "/* Rendered by verify/fuzz.py from the codegen manifest: surface limits in FCU order -- do not edit. */",
        "#ifndef CRMGEN_FUZZ_LIMITS_H", "#define CRMGEN_FUZZ_LIMITS_H",
        _arr("fz_surf_lo", "float", lo, False), _arr("fz_surf_hi", "float", hi, False), "#endif", ""])


def _clang(args: list[str], what: str) -> None:
    """Compile, unless a stamp shows the same command over the same sources and include directories."""
    out = Path(args[args.index("-o") + 1])
    h = hashlib.sha256("\0".join(args).encode())
    dirs = [Path(args[k + 1]) for k, a in enumerate(args) if a == "-I"]
    files = [Path(a) for a in args if a.endswith(".c")] + [p for d in dirs for p in sorted(d.rglob("*.h"))]
    for f in files:
        h.update(str(f).encode())
        h.update(f.read_bytes())
    stamp = out.with_suffix(".stamp")
    if out.exists() and stamp.exists() and stamp.read_text() == h.hexdigest():
        return
    proc = subprocess.run([need("clang"), *args], capture_output=True, text=True)
    if proc.returncode != 0:
        raise VerifyError(f"clang ({what}) failed: {proc.stderr.strip()[-600:]}")
    stamp.write_text(h.hexdigest())


def build(design: Path = DESIGN, out: Path = FUZZ_OUT) -> list[Target]:
    """Generate the flight code, the SIL codecs (sil.build) and compile every harness."""
    from sil import build as silbuild

    targets = []
    fixed_formats = {a.name: a.formats for a in manifest(codegen("fixed", design, OUT)).axes}
    for numeric in NUMERICS:
        gen = codegen(numeric, design, OUT)
        m = manifest(gen)
        runtime = [str(gen / f) for f in m.runtime_sources]
        # the FCU: cantools/mavgen codecs and the axis adapter, as the SIL builds them
        with locked():
            sb = silbuild.build(gen, OUT / f"sil-{numeric}")
        d = out / f"fcu-{numeric}"
        d.mkdir(parents=True, exist_ok=True)
        (d / "fuzz_limits.h").write_text(render_fcu_limits(m))
        inc = ["-I", str(d), "-I", str(SRC), "-I", str(ROOT / "sil" / "fcu"), "-I", str(gen),
               "-I", str(sb.out / "can"), "-I", str(sb.out / "mavlink")]
        fcu_src = [*map(str, silbuild.FCU_SOURCES), str(sb.out / "fcu_axes.c"), str(sb.out / "can" / "ghv.c"),
                   *map(str, sorted(gen.glob("ghv_*.c"))), *runtime]
        for kind in ("can", "mavlink", "datagrams"):
            name = f"{kind}-{numeric}"
            binary = out / "bin" / name
            binary.parent.mkdir(parents=True, exist_ok=True)
            _clang([*CFLAGS, *SAN, *inc, str(SRC / f"fuzz_{kind}.c"), *fcu_src, "-lm", "-o", str(binary)], name)
            targets.append(Target(name, kind, numeric, binary))
        for axis in axis_names(gen):
            targets.append(build_step(gen, axis, fixed_formats[axis], out))
    return targets


def build_step(gen: Path, axis: str, fixed_formats: dict, out: Path = FUZZ_OUT) -> Target:
    """The step harness of one axis of the generated code in ``gen`` (its manifest, the fixed back-end's
    formats of the same design for the limits the harness asserts)."""
    m = manifest(gen)
    numeric = m.numeric
    p = m.axis(axis).prefix
    name = f"step-{numeric}-{p}"
    d = out / name
    d.mkdir(parents=True, exist_ok=True)
    (d / "fuzz_limits.h").write_text(render_step_limits(m, axis, fixed_formats))
    binary = out / "bin" / name
    binary.parent.mkdir(parents=True, exist_ok=True)
    _clang([*CFLAGS, *SAN, "-I", str(d), "-I", str(SRC), "-I", str(gen), f"-DFZ_PREFIX={p}",
            str(SRC / "fuzz_step.c"), str(gen / f"{p}.c"), *(str(gen / f) for f in m.runtime_sources), "-lm", "-o",
            str(binary)], name)
    return Target(name, "step", numeric, binary)


_EXECS = re.compile(r"stat::number_of_executed_units:\s*(\d+)")


def _artifacts(d: Path) -> list[str]:
    return sorted(str(p) for p in d.glob("*") if p.name.split("-")[0] in ("crash", "leak", "timeout", "oom"))


def fuzz(t: Target, seconds: int | None = None, out: Path = FUZZ_OUT, runs: int | None = None,
         seed: int | None = None) -> FuzzResult:
    """Fuzz ``t`` from its committed seeds for ``seconds`` (exploring: libFuzzer picks its seed) or, for the
    tests, for ``runs`` executions from a fixed ``seed`` (the same inputs on every run, no wall clock)."""
    if (seconds is None) == (runs is None):
        raise VerifyError("fuzz: give seconds or runs")
    seeds = CORPUS / t.name
    if not seeds.is_dir() or not any(seeds.iterdir()):
        raise VerifyError(f"{rel(seeds)}: no committed seed corpus for {t.name}")
    work = out / "corpus" / t.name
    work.mkdir(parents=True, exist_ok=True)
    art = out / "artifacts" / t.name
    if art.exists():
        shutil.rmtree(art)
    art.mkdir(parents=True)
    log = out / f"{t.name}.log"
    budget = [f"-max_total_time={seconds}"] if seconds is not None else [f"-runs={runs}"]
    if seed is not None:
        budget.append(f"-seed={seed}")
    cmd = [str(t.binary), *budget, "-print_final_stats=1", "-timeout=10", "-rss_limit_mb=2048",
           "-max_len=4096", f"-artifact_prefix={art}/", str(work), str(seeds)]
    proc = subprocess.run(cmd, capture_output=True, text=True, timeout=(seconds or 600) * 3 + 120)
    text = proc.stdout + proc.stderr
    log.write_text(" ".join(cmd) + "\n\n" + text)
    m = _EXECS.search(text)
    arts = _artifacts(art)
    crashed = proc.returncode != 0 or bool(arts)
    if m is None and not crashed:
        raise VerifyError(f"{t.name}: libFuzzer printed no execution count; log {rel(log)}")
    return FuzzResult(t.name, int(m.group(1)) if m else 0, float(seconds or 0.0), crashed, arts,
                      sum(1 for _ in work.iterdir()), log, None if crashed else exercised(t, work))


def exercised(t: Target, corpus: Path) -> dict[str, int] | None:
    """What the corpus reached in a step harness: steps, projections, limited steps, refused inputs (summed);
    None for the other harnesses."""
    if t.kind != "step":
        return None
    proc = subprocess.run([str(t.binary), "-runs=0", str(corpus)], capture_output=True, text=True, timeout=600,
                          env={**os.environ, "FZ_REPORT": "1"})
    tot: dict[str, int] = {}
    for ln in proc.stderr.splitlines():
        if ln.startswith("fz_report "):
            for kv in ln.split()[1:]:
                k, v = kv.split("=")
                tot[k] = tot.get(k, 0) + int(v)
    if not tot:
        raise VerifyError(f"{t.name}: the harness printed no fz_report over {rel(corpus)}")
    return tot


def replay(t: Target, out: Path = FUZZ_OUT) -> FuzzResult:
    seeds = CORPUS / t.name
    files = sorted(p for p in seeds.iterdir()) if seeds.is_dir() else []
    if not files:
        raise VerifyError(f"{rel(seeds)}: no committed seed corpus for {t.name}")
    art = out / "artifacts" / f"replay-{t.name}"
    if art.exists():
        shutil.rmtree(art)
    art.mkdir(parents=True)
    log = out / f"replay-{t.name}.log"
    cmd = [str(t.binary), f"-artifact_prefix={art}/", "-runs=1", *map(str, files)]
    proc = subprocess.run(cmd, capture_output=True, text=True, timeout=600)
    text = proc.stdout + proc.stderr
    log.write_text(" ".join(cmd) + "\n\n" + text)
    ran = len(re.findall(r"^Running: ", text, flags=re.M))
    arts = _artifacts(art)
    if ran != len(files) and proc.returncode == 0:
        raise VerifyError(f"{t.name}: replay ran {ran} of {len(files)} seeds; log {rel(log)}")
    return FuzzResult(f"replay {t.name}", ran, 0.0, proc.returncode != 0 or bool(arts), arts, len(files), log)


# ---- committed seeds -----------------------------------------------------------------------------------------

def _can_seeds() -> dict[str, bytes]:
    """Sample sets as the plant's sensor node sends them (CRC fixed by the harness, counters in order)."""
    def frame(sel: int, data: bytes, flag: int = 3) -> bytes:
        return bytes([sel, 8]) + data + bytes([flag])

    def sample(k: int) -> bytes:
        c = k & 0x0F
        out = b""
        for sel in (0, 1, 2, 3):          # rates, attitude, accelerations, air data: small values, counter c
            out += frame(sel, struct.pack("<hhh", 10 * k % 300, -5 * k % 200, 3) + bytes([c, 0]))
        out += frame(4, struct.pack("<I", 2500 * k) + bytes([0, 0, c, 0]))     # IMU_TIME closes the set
        return out

    nominal = b"".join(sample(k) for k in range(1, 40))
    corrupt = (sample(1) + frame(5, bytes(8), 0) + bytes([0, 7]) + bytes(8) + b"\x03" + sample(2) + sample(2)
               + frame(0xE5, bytes(8)) + sample(4))
    return {"nominal_sets": nominal, "corrupted_frames": corrupt, "garbage": bytes(range(256))}


def _mavlink_seeds() -> dict[str, bytes]:
    sp = lambda phi, q, adapt, sel=0x80: bytes([sel, 1, 7, 0]) + struct.pack("<ff", phi, q) + bytes([adapt])
    steps = bytes([0xCF]) * 20
    return {"setpoint_then_steps": sp(0.5, 0.01, 1) + steps + sp(0.0, 0.0, 0) + steps,
            "nan_and_range": sp(float("nan"), 0.0, 1) + steps + sp(10.0, 0.0, 1) + steps + sp(0.1, 0.0, 7) + steps,
            "corrupted": sp(0.3, 0.0, 1, sel=0x82) + bytes([5, 0xFF]) + steps,
            "garbage": bytes([0x7F]) + bytes((i * 37) & 0xFF for i in range(128)) + steps}


def _datagram_seeds() -> dict[str, bytes]:
    # first byte: 0 no key, 1 link 0 keyed (fuzz_datagrams.c); 0xE0..0xE3 the probes a keyed link refuses
    probe, steps, refused = bytes([0x80]), bytes([0xC3]), bytes([0xE0, 0xE1, 0xE2, 0xE3])
    plain = {"cut_then_probe": bytes([0xA5]) + probe + steps + bytes([2, 0xFD, 0x05, 0x00]) + probe,
             "garbage_then_probes": bytes([0x3F]) + bytes((i * 53 + 7) & 0xFF for i in range(64)) + probe * 3 + steps,
             "half_packet": bytes([0x10]) + bytes([0xFD, 0x21, 0, 0, 0, 0xFF, 0xE6, 0x4C, 0, 0]) + bytes(7) + probe}
    seeds = {name: bytes([0]) + data for name, data in plain.items()}
    seeds |= {f"keyed_{name}": bytes([1]) + data for name, data in plain.items()}
    seeds["keyed_refusals"] = bytes([1]) + refused + probe + steps + refused + probe + refused + steps
    seeds["unkeyed_refusals"] = bytes([0]) + refused + probe + steps + refused
    return seeds


def _step_seeds() -> dict[str, bytes]:
    def rec(flags: int, reps: int, n_vals: int, pattern: bytes) -> bytes:
        return bytes([flags, reps]) + (pattern * n_vals)[: 4 * n_vals]

    n = 8   # enough values for the widest axis (NY + NZ <= 8); extra bytes start the next record
    inrange = bytes([3]) + bytes(40) + b"".join(rec(7, 255, n, struct.pack("<I", 0x9E3779B9 * k & 0xFFFFFFFF))
                                                for k in range(1, 12))
    nonfinite = bytes([0]) + bytes(40) + rec(4, 20, n, struct.pack("<f", float("nan"))) + \
        rec(4, 20, n, struct.pack("<f", float("inf"))) + rec(7, 200, n, b"\x10\x20\x30\x40")
    return {"in_range_adapting": inrange, "nonfinite_and_out_of_range": nonfinite}


def write_seeds(targets: list[Target]) -> None:
    for t in targets:
        seeds = {"can": _can_seeds, "mavlink": _mavlink_seeds, "datagrams": _datagram_seeds,
                 "step": _step_seeds}[t.kind]()
        d = CORPUS / t.name
        d.mkdir(parents=True, exist_ok=True)
        for name, data in seeds.items():
            (d / name).write_bytes(data)


def report(results: list[FuzzResult], path: Path) -> str:
    L = ["# Fuzzing (libFuzzer, clang, -fsanitize=fuzzer,address,undefined,float-divide-by-zero, no recovery)", "",
         "| target | executions | seconds | corpus | result | corpus exercised (step harnesses) |",
         "|---|---|---|---|---|---|"]
    for r in results:
        res = "CRASH: " + ", ".join(rel(a) for a in r.artifacts) if r.crashed else "no crash"
        if r.crashed and not r.artifacts:
            res = f"FAILED (see {rel(r.log)})"
        elif r.unreached:
            res = "FAILED: corpus never reached " + ", ".join(r.unreached)
        L.append(f"| {r.target} | {r.executions} | {r.seconds:g} | {r.corpus_size} | {res} | {r.exercised} |")
    text = "\n".join(L) + "\n"
    path.write_text(text)
    return text


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m verify.fuzz", description=__doc__.splitlines()[0])
    ap.add_argument("command", choices=("run", "replay", "seeds"))
    ap.add_argument("--seconds", type=int, default=60, help="time budget per target (run)")
    ap.add_argument("--only", action="append", help="target name(s), default all")
    args = ap.parse_args(argv)
    try:
        targets = build()
        if args.only:
            targets = [t for t in targets if t.name in args.only]
            if not targets:
                raise VerifyError(f"no target named {args.only}")
        if args.command == "seeds":
            write_seeds(targets)
            print(f"seeds written to {rel(CORPUS)}/")
            return 0
        results = [replay(t) if args.command == "replay" else fuzz(t, args.seconds) for t in targets]
    except VerifyError as exc:
        print(f"verify.fuzz: {exc}", file=sys.stderr)
        return 2
    path = FUZZ_OUT / f"{args.command}.md"
    print(report(results, path), end="")
    print(f"report: {rel(path)}")
    for r in results:
        if r.unreached:
            print(f"verify.fuzz: {r.target}: the corpus never reached {', '.join(r.unreached)}", file=sys.stderr)
    return 1 if any(r.crashed or r.unreached for r in results) else 0


if __name__ == "__main__":
    sys.exit(main())
