"""Benchmark of the generated flight code, per axis and back-end.

* instructions per step (valgrind --tool=callgrind, host x86-64 gcc -O2, inclusive cost of P_step over
  2000 steps of a typical scenario and of a stress sequence, adaptation on), against the multiply-accumulate count of the
  algorithm (nonzero MACs as emitted; dense MACs as written).
* text/data/bss of the axis module (cortex-m4, -Os, float32 with the hard-float ABI), worst-case stack of
  P_step with everything it calls (gcc -fcallgraph-info=su over the module and crm_runtime) and sizeof(P_t);
  RAM = sizeof(P_t) + step stack.

No targets here: the flight code's targets are ratios to CasADi's generated step, measured side by side by
bench/bench_casadi.py (an absolute count of instructions or bytes depends on the compiler and the core).

Design: vehicles/ghv_m6_80kft_linearized.toml (the default of make codegen: both axes pass), or the
file given as the first argument (generated with force=True: size and speed do not depend on whether the
design is good).

Run: .venv/bin/python bench/bench_codegen.py  (or make bench-codegen)
"""

from __future__ import annotations

import re
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from generator.codegen.generate import generate  # noqa: E402
from generator.codegen.reference import to_raw  # noqa: E402
from generator.codegen.render import runtime_sources, write_outputs  # noqa: E402
from verify.harness import STEP_DRIVER  # noqa: E402
from generator.codegen.source import load_design  # noqa: E402

DESIGN = "vehicles/ghv_m6_80kft_linearized.toml"
OUT = ROOT / "build" / "bench-codegen"
STEPS = 2000
M4 = ["-mcpu=cortex-m4", "-mthumb", "-mfloat-abi=hard", "-mfpu=fpv4-sp-d16"]

DRIVER = STEP_DRIVER.read_text()

SIZEOF = "#include HEADER\n#define CAT_(a, b) a##b\n#define CAT(a, b) CAT_(a, b)\nchar sizeof_ctl[sizeof(CAT(PFX, _t))];\n"


def sh(args, cwd, **kw):
    r = subprocess.run(args, cwd=cwd, capture_output=True, text=True, **kw)
    if r.returncode != 0:
        raise SystemExit(f"bench_codegen: {' '.join(map(str, args))} failed:\n{r.stderr}")
    return r


def inputs(r, numeric: str, kind: str) -> bytes:
    """Input records of one of two runs: "scenario" (the float64 model flies the design plant through a
    z_cmd step: typical flight, adaptation on) or "stress" (large random inputs that keep the surfaces on
    their limits and Theta growing)."""
    from verify.harness import sequences
    from generator.codegen.reference import FloatModel, closed_loop_sequence

    d = r.discrete
    if kind == "scenario":
        zstep = 0.05 * float(np.min(d.z_max - d.z_min))
        Y, Z, A = closed_loop_sequence(d, FloatModel(d), STEPS, zstep, 1e-4, 3)
    else:
        Y, Z, A = sequences(d, STEPS, 3, "saturating")
    real = np.float32 if numeric == "float32" else np.int32
    if numeric == "fixed":
        fy, fz = r.formats.frac["y"][0], r.formats.frac["zc"][0]
        Y = np.array([[to_raw(v, fy) for v in row] for row in Y])
        Z = np.array([[to_raw(v, fz) for v in row] for row in Z])
    return b"".join(np.asarray(Y[k], dtype=real).tobytes() + np.asarray(Z[k], dtype=real).tobytes() +
                    np.int32(1).tobytes() for k in range(STEPS))


# Source lines of the generated step that are the multiply-accumulate rows (both back-ends): the linear rows,
# the Theta update with its sum of squares, and the Theta terms of the control law.
MAC_LINE = re.compile(r"^\s*((xn|s|ey|g|z|v|uc)\[\d+\] \+?= |acc \+?= |ctl->theta\[\d+\]\[\d+\] -= |sumsq \+= |"
                      r"int64_t t = |\(int64_t\)crm_rshift_rnd64\(\(int64_t\)g)")


def build_driver(out: Path, prefix: str, numeric: str) -> str:
    """The host step driver of one axis (x86-64 gcc -O2; -g does not change gcc's code, it gives callgrind
    the source lines)."""
    exe = f"drv_{prefix}"
    sh(["gcc", "-std=c99", "-O2", "-g", f'-DHEADER="{prefix}.h"', f"-DPFX={prefix}", "drv.c", f"{prefix}.c",
        *runtime_sources(numeric), "-o", exe], out)
    return exe


def callgrind_ir(out: Path, exe: str, prefix: str, data: bytes, kind: str) -> tuple[float, float]:
    """Instructions per step of P_step with its callees, and the part spent on the MAC rows' source lines
    (the rows' rounding and saturation, inlined from crm_runtime_fixed.h, count as the rest)."""
    cg = out / f"callgrind.{prefix}.{kind}.out"
    r = subprocess.run(["valgrind", "--tool=callgrind", f"--callgrind-out-file={cg}",
                        f"--toggle-collect={prefix}_step", f"./{exe}"], cwd=out, input=data, capture_output=True)
    if r.returncode != 0:
        raise SystemExit(f"bench_codegen: valgrind failed: {r.stderr.decode()[-1000:]}")
    m = re.search(r"^summary:\s+(\d+)", cg.read_text(), re.M) or re.search(r"^totals:\s+(\d+)", cg.read_text(), re.M)
    ann = sh(["callgrind_annotate", "--auto=no", "--show-percs=no", "--threshold=100", str(cg), f"{prefix}.c"],
             out).stdout
    rows = 0
    for line in ann.splitlines():
        mm = re.match(r"^\s*([\d,]+) (.*)$", line)
        if mm and MAC_LINE.match(mm.group(2)):
            rows += int(mm.group(1).replace(",", ""))
    return int(m.group(1)) / STEPS, rows / STEPS


def _callgraph(ci_text: str, nodes: dict, edges: dict) -> None:
    """Add the nodes (stack bytes) and edges of one gcc -fcallgraph-info=su file."""
    for m in re.finditer(r'node: \{ title: "([^"]+)" label: "[^"]*?(?:\\n(\d+) bytes \([^)]*\))?"', ci_text):
        if m.group(2) is not None:
            nodes[m.group(1).split(":")[-1]] = int(m.group(2))
    for m in re.finditer(r'edge: \{ sourcename: "([^"]+)" targetname: "([^"]+)"', ci_text):
        edges.setdefault(m.group(1).split(":")[-1], set()).add(m.group(2).split(":")[-1])


def _worst_stack(fn: str, nodes: dict, edges: dict) -> int:
    """Deepest stack of fn and whatever it calls (the call graph is acyclic: no recursion); compiler
    built-ins (memcpy, memset) count as leaves of 0 bytes."""
    return nodes.get(fn, 0) + max((_worst_stack(c, nodes, edges) for c in edges.get(fn, ()) if c != fn), default=0)


def _m4_object(out: Path, src: str, obj: str, nodes: dict, edges: dict) -> list[str]:
    """Compile src for the M4 (-Os), add its call graph to nodes/edges; the text/data/bss of the object."""
    sh(["arm-none-eabi-gcc", "-std=c99", *M4, "-Os", "-ffunction-sections", "-fdata-sections", "-fcallgraph-info=su",
        "-c", src, "-o", obj], out)
    _callgraph((out / (obj[:-2] + ".ci")).read_text(), nodes, edges)
    return sh(["arm-none-eabi-size", obj], out).stdout.splitlines()[1].split()


def runtime_graph(out: Path, numeric: str) -> tuple[int, dict, dict]:
    """The back-end's runtime on the M4: its text and its call graph (shared by every axis)."""
    nodes: dict = {}
    edges: dict = {}
    text = 0
    for src in runtime_sources(numeric):
        text += int(_m4_object(out, src, f"{Path(src).stem}.m4.o", nodes, edges)[0])
    return text, nodes, edges


def m4_sizes(out: Path, prefix: str, rt_nodes: dict, rt_edges: dict) -> dict:
    nodes = dict(rt_nodes)
    edges = {k: set(v) for k, v in rt_edges.items()}
    sz = _m4_object(out, f"{prefix}.c", f"{prefix}.m4.o", nodes, edges)
    (out / "sizeof.c").write_text(SIZEOF)
    sh(["arm-none-eabi-gcc", "-std=c99", *M4, "-Os", f'-DHEADER="{prefix}.h"', f"-DPFX={prefix}", "-c", "sizeof.c",
        "-o", "sizeof.o"], out)
    nm = sh(["arm-none-eabi-nm", "-S", "sizeof.o"], out).stdout
    ctl = int(re.search(r"^\S+\s+(\S+)\s+\w\s+sizeof_ctl", nm, re.M).group(1), 16)
    return {"text": int(sz[0]), "data": int(sz[1]), "bss": int(sz[2]), "stack": _worst_stack(f"{prefix}_step", nodes, edges),
            "ctl": ctl}


def main() -> int:
    for tool in ("valgrind", "arm-none-eabi-gcc", "gcc"):
        if shutil.which(tool) is None:
            raise SystemExit(f"bench_codegen: {tool} not found (make setup installs it)")
    path = sys.argv[1] if len(sys.argv) > 1 else DESIGN
    design = load_design(path)
    print(f"bench_codegen: {path}, {STEPS} steps per run; figures without targets: the flight code's targets are "
          "stated against CasADi's generated step, side by side (bench/bench_casadi.py)")
    print("instr/step: typical scenario (stress run in brackets); instr/MAC from the scenario")
    print(f"{'axis':<13}{'numeric':<9}{'instr/step':>19}{'MACs nz/dense':>15}{'instr/MAC':>11}"
          f"{'text':>7}{'data':>6}{'bss':>5}{'stack':>7}{'ctl':>6}{'RAM':>6}")
    rows = []
    for numeric in ("float32", "fixed"):
        gen = generate(design, numeric=numeric, force=True)
        out = OUT / numeric
        write_outputs(out, gen.files, gen.manifest, gen.record_text)
        (out / "drv.c").write_text(DRIVER)
        rt_text, rt_nodes, rt_edges = runtime_graph(out, numeric)
        for r in gen.axes:
            exe = build_driver(out, r.prefix, numeric)
            ipstep, in_rows = callgrind_ir(out, exe, r.prefix, inputs(r, numeric, "scenario"), "scenario")
            stress, _ = callgrind_ir(out, exe, r.prefix, inputs(r, numeric, "stress"), "stress")
            macs = r.ir["macs"]
            ipm = ipstep / macs["nonzero"]
            s = m4_sizes(out, r.prefix, rt_nodes, rt_edges)
            ram = s["ctl"] + s["stack"]
            rows.append(f"{r.name:<13}{numeric:<9}{in_rows / macs['nonzero']:>9.2f}{ipstep - in_rows:>9.1f}")
            print(f"{r.name:<13}{numeric:<9}{ipstep:>10.1f} [{stress:>6.1f}]{macs['nonzero']:>8d}/{macs['dense']:<6d}{ipm:>11.2f}"
                  f"{s['text']:>7d}{s['data']:>6d}{s['bss']:>5d}{s['stack']:>7d}{s['ctl']:>6d}{ram:>6d}")
        print(f"  runtime ({', '.join(runtime_sources(numeric))}, shared by all axes, gc-sections keeps what is used): "
              f"text {rt_text} B")
    print("where the instructions go (scenario run): the MAC rows' source lines per nonzero MAC, and the rest of the "
          "step (input checks, rounding and saturation, limits, status, counters)")
    print(f"{'axis':<13}{'numeric':<9}{'rows/MAC':>9}{'rest':>9}")
    print("\n".join(rows))
    return 0


if __name__ == "__main__":
    sys.exit(main())
