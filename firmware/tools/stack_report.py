#!/usr/bin/env python3
"""Size and worst-case stack report of a firmware image built by firmware/image.mk.

Sizes come from the linker map (what was kept after --gc-sections, per input object, archive members
included), so they add up to what ``arm-none-eabi-size`` prints for the ELF. Stack figures combine two
sources:

* frame sizes from GCC's ``-fstack-usage`` files (``obj/**/*.su``) for everything compiled here, and, for
  library code (newlib, libgcc) that has none, from the function's prologue in the disassembly (``push``,
  ``vpush``, ``sub sp``);
* the call graph from the disassembly of the linked image (``bl``/``blx`` to a symbol, and ``b`` to the
  start of another function, a tail call), i.e. after inlining and garbage collection.

The worst case of a root is its frame plus the deepest path below it. Indirect calls (``blx rN``), dynamic
frames and recursion make a bound impossible: they are reported, never hidden. An exception adds its
hardware stack frame (8 words, 26 with the FPU's lazily stacked context on a core with an FPU) and its
handler's own worst case on top of the deepest thread-mode path.

    python3 firmware/tools/stack_report.py build/fw/m4-float32 [--json]
"""

from __future__ import annotations

import argparse
import bisect
import json
import re
import subprocess
import sys
from dataclasses import dataclass, field
from pathlib import Path

OBJDUMP = "arm-none-eabi-objdump"
ROOT = Path(__file__).resolve().parents[2]  # firmware/image.mk runs here: map paths are relative to it

# Output sections of firmware/ld/sections.ld and the column of the report they count in.
SECTION_KIND = {".text": "text", ".ARM.exidx": "text", ".data": "data", ".bss": "bss"}


class ReportError(RuntimeError):
    """The image or its build products are not what the report needs."""


# ---------------------------------------------------------------------------------------------------------
# Linker map: per input object, the bytes it contributes to each output section, and which object defines
# each symbol.


@dataclass
class MapInfo:
    sizes: dict[str, dict[str, int]]  # object -> kind -> bytes
    fill: dict[str, int]               # kind -> alignment padding
    symbol_object: dict[str, str]      # symbol -> defining object
    stack_bytes: int                   # the reserved stack region


_MAP_SECTION = re.compile(r"^ (\.\S+|COMMON)\s*(0x[0-9a-f]+)?\s*(0x[0-9a-f]+)?\s*(\S.*)?$")
_MAP_SYMBOL = re.compile(r"^\s+(0x[0-9a-f]+)\s+([A-Za-z_][\w.$]*)\s*$")
_MAP_FILL = re.compile(r"^ \*fill\*\s+(0x[0-9a-f]+)\s+(0x[0-9a-f]+)")
_MAP_OUT = re.compile(r"^(\.\S+)\s+(0x[0-9a-f]+)\s+(0x[0-9a-f]+)")


def parse_map(path: Path) -> MapInfo:
    lines = path.read_text().splitlines()
    try:
        start = next(i for i, line in enumerate(lines) if line.startswith("Linker script and memory map"))
    except StopIteration:
        raise ReportError(f"{path}: no memory map section") from None
    sizes: dict[str, dict[str, int]] = {}
    fill = {"text": 0, "data": 0, "bss": 0}
    symbol_object: dict[str, str] = {}
    stack = 0
    out_kind: str | None = None
    current_obj: str | None = None
    hi = 0   # end address of what the current output section has counted so far
    i = start
    while i < len(lines):
        line = lines[i]
        m = _MAP_OUT.match(line)
        if m or (re.match(r"^\.\S+\s*$", line) and not line.startswith(" ")):
            name = m.group(1) if m else line.strip()
            out_kind = SECTION_KIND.get(name)
            if name == ".stack":
                if not m:
                    m2 = re.match(r"^\s+(0x[0-9a-f]+)\s+(0x[0-9a-f]+)", lines[i + 1])
                    stack = int(m2.group(2), 16) if m2 else 0
                else:
                    stack = int(m.group(3), 16)
            current_obj = None
            hi = 0
            i += 1
            continue
        if out_kind is None:
            i += 1
            continue
        f = _MAP_FILL.match(line)
        if f:
            fill[out_kind] += int(f.group(2), 16)
            hi = max(hi, int(f.group(1), 16) + int(f.group(2), 16))
            i += 1
            continue
        m = _MAP_SECTION.match(line)
        if m and not line.startswith(" *(") and m.group(1) is not None:
            addr, size, obj = m.group(2), m.group(3), m.group(4)
            if addr is None:  # long section name: address, size and object on the next line
                nxt = re.match(r"^\s+(0x[0-9a-f]+)\s+(0x[0-9a-f]+)\s+(\S.*)$", lines[i + 1] if i + 1 < len(lines) else "")
                if not nxt:
                    i += 1
                    continue
                addr, size, obj = nxt.group(1), nxt.group(2), nxt.group(3)
                i += 1
            if size is not None and obj is not None:
                obj = obj.strip()
                # Merged string sections (SHF_MERGE, .rodata.*.str1.1) can overlap: the map lists one at the
                # start of another whose strings absorbed it. Count each byte once, for the first listed.
                lo, n = int(addr, 16), int(size, 16)
                counted = max(0, lo + n - max(lo, hi))
                hi = max(hi, lo + n)
                sizes.setdefault(obj, {"text": 0, "data": 0, "bss": 0})[out_kind] += counted
                current_obj = obj
                # -ffunction-sections names a function's section after it: this also places static
                # functions, which the map does not list as symbols.
                if m.group(1).startswith(".text.") and int(size, 16) > 0:
                    symbol_object.setdefault(m.group(1)[len(".text."):], obj)
            i += 1
            continue
        s = _MAP_SYMBOL.match(line)
        if s and current_obj is not None:
            symbol_object.setdefault(s.group(2), current_obj)
        i += 1
    return MapInfo(sizes=sizes, fill=fill, symbol_object=symbol_object, stack_bytes=stack)


# ---------------------------------------------------------------------------------------------------------
# Disassembly: functions, their calls and their prologues.


@dataclass
class Function:
    name: str
    addr: int
    calls: set[str] = field(default_factory=set)
    targets: set[tuple[int, bool]] = field(default_factory=set)  # (address, is a bl/blx) before resolution
    indirect: bool = False      # calls through a register
    prologue_bytes: int = 0     # frame from push / vpush / sub sp before the first branch
    prologue_dynamic: bool = False


_FUNC = re.compile(r"^([0-9a-f]+) <([^>]+)>:$")
_INSN = re.compile(r"^\s*([0-9a-f]+):\s+(\S+)\s*(.*)$")
_ADDR = re.compile(r"^\s*([0-9a-f]+)\s+<")


def _reglist_count(text: str) -> int:
    body = text[text.index("{") + 1: text.index("}")]
    n = 0
    for part in body.split(","):
        part = part.strip()
        if "-" in part:
            a, b = part.split("-")
            n += int(re.sub(r"\D", "", b)) - int(re.sub(r"\D", "", a)) + 1
        elif part:
            n += 1
    return n


def parse_disassembly(elf: Path) -> dict[str, Function]:
    text = subprocess.run([OBJDUMP, "-d", "--no-show-raw-insn", str(elf)], check=True, capture_output=True,
                          text=True).stdout
    funcs: dict[str, Function] = {}
    cur: Function | None = None
    in_prologue = False
    for line in text.splitlines():
        m = _FUNC.match(line)
        if m:
            addr, name = int(m.group(1), 16), m.group(2)
            # A static function of a header (crm_count of crm_runtime.h, kept out of line at -Os) has one copy
            # per object, all under one name: each copy is a function of its own, or the branches into the
            # first copy would resolve to whatever function precedes it.
            if name in funcs:
                name = f"{name}@{addr:x}"
            cur = Function(name=name, addr=addr)
            funcs[cur.name] = cur
            in_prologue = True
            continue
        if cur is None:
            continue
        m = _INSN.match(line)
        if not m:
            continue
        op, args = m.group(2), m.group(3)
        base = op.split(".")[0]
        if base in ("bl", "blx"):
            a = _ADDR.match(args)
            if a:
                cur.targets.add((int(a.group(1), 16), True))
            else:
                cur.indirect = True
            in_prologue = False
        elif base == "b" or re.match(r"^b(eq|ne|cs|cc|hs|lo|mi|pl|vs|vc|hi|ls|ge|lt|gt|le)$", base) or \
                base in ("cbz", "cbnz"):
            a = _ADDR.search(args)
            if a:
                cur.targets.add((int(a.group(1), 16), False))
            in_prologue = False
        elif base == "bx":
            if not args.startswith("lr"):
                cur.indirect = True
            in_prologue = False
        elif in_prologue:
            if base == "push" or (base == "stmdb" and args.startswith("sp!")):
                cur.prologue_bytes += 4 * _reglist_count(args)
            elif base == "vpush":
                cur.prologue_bytes += (8 if "{d" in args else 4) * _reglist_count(args)
            elif base in ("sub", "subw") and args.startswith("sp,"):
                imm = re.search(r"#(\d+)", args)
                if imm:
                    cur.prologue_bytes += int(imm.group(1))
                else:
                    cur.prologue_dynamic = True
    # Resolve branch targets by address, not by objdump's label (which may name an absolute linker symbol
    # that happens to lie below the target). A bl into the middle of its own function is a far branch
    # (ARMv6-M has no long conditional branch), a branch to the start of another function a (tail) call.
    starts = sorted((f.addr, f.name) for f in funcs.values())
    addrs = [a for a, _ in starts]
    for f in funcs.values():
        for addr, is_call in f.targets:
            i = bisect.bisect_right(addrs, addr) - 1
            if i < 0:
                continue
            start, name = starts[i]
            if name == f.name and addr != start:
                continue
            if addr == start or is_call:
                f.calls.add(name)
    return funcs


# ---------------------------------------------------------------------------------------------------------
# -fstack-usage files.


@dataclass
class Frame:
    bytes: int
    dynamic: bool      # 'dynamic' (unbounded) qualifier
    source: str        # "su" or "prologue"


def parse_su(obj_dir: Path) -> dict[tuple[str, str], tuple[int, str]]:
    """(object path as in the map, function) -> (bytes, qualifier)."""
    out: dict[tuple[str, str], tuple[int, str]] = {}
    for su in sorted(obj_dir.rglob("*.su")):
        obj = str(su.with_suffix(".o").resolve())
        for line in su.read_text().splitlines():
            loc, nbytes, qual = line.rsplit("\t", 2)
            func = loc.rsplit(":", 1)[1]
            out[(obj, func)] = (int(nbytes), qual)
    return out


# ---------------------------------------------------------------------------------------------------------
# The report.


def module_of(obj: str) -> str:
    """Group an input object into a module a firmware engineer would recognise."""
    lib = re.search(r"lib(c_nano|c|m|gcc|nosys|rdimon)\.a\(", obj)
    if lib:
        return {"c_nano": "newlib libc", "c": "newlib libc", "m": "newlib libm", "gcc": "libgcc"}.get(
            lib.group(1), "lib" + lib.group(1))
    p = Path(obj)
    # codegen copies its back-end's runtime (crm_runtime_float32.c or crm_runtime_fixed.c) beside its output
    if "/c_runtime/" in f"/{obj}" or p.stem.startswith("crm_runtime"):
        return "crm runtime"
    if p.parent.name.startswith("gen-") or "/gen" in str(p.parent):
        return f"controller {p.stem}"
    if p.stem in ("startup", "fw_loop", "fw_window"):
        return "board + loop driver"
    if p.stem in ("semihost", "fw_text", "pil_main", "pil_core", "selftest_main"):
        return "PIL harness (semihosting I/O)"
    return p.stem


@dataclass
class StackResult:
    bytes: int
    path: list[str]
    unbounded: list[str]   # reasons


def worst_stack(root: str, funcs: dict[str, Function], frame: dict[str, Frame]) -> StackResult:
    memo: dict[str, StackResult] = {}

    def visit(name: str, stack: tuple[str, ...]) -> StackResult:
        if name in memo:
            return memo[name]
        if name in stack:
            return StackResult(0, [name], [f"recursion through {name}"])
        fr = frame.get(name)
        fn = funcs.get(name)
        reasons: list[str] = []
        if fr is None:
            reasons.append(f"no frame size for {name}")
            own = 0
        else:
            own = fr.bytes
            if fr.dynamic:
                reasons.append(f"dynamic frame in {name}")
        if fn is not None and fn.indirect:
            reasons.append(f"indirect call in {name}")
        best = StackResult(0, [], [])
        for callee in sorted(fn.calls if fn else ()):
            r = visit(callee, stack + (name,))
            reasons.extend(x for x in r.unbounded if x not in reasons)
            if r.bytes > best.bytes or not best.path:
                best = r
        res = StackResult(own + best.bytes, [name] + best.path, reasons)
        memo[name] = res
        return res

    return visit(root, ())


def build_report(image_dir: Path) -> dict:
    elf = image_dir / "image.elf"
    mp = image_dir / "image.map"
    for p in (elf, mp):
        if not p.exists():
            raise ReportError(f"{p} not found: build the image first (make firmware)")
    info = parse_map(mp)
    funcs = parse_disassembly(elf)
    su = parse_su(image_dir / "obj")
    has_fpu = _elf_has_fpu(elf)

    frame: dict[str, Frame] = {}
    for name, fn in funcs.items():
        obj = info.symbol_object.get(name)
        obj = str((ROOT / obj).resolve()) if obj else None
        key = (obj, name) if obj else None
        if key not in su and obj:
            key = (obj, re.sub(r"\.\d+$", "", name))  # .su names a clone "f.constprop", the ELF "f.constprop.0"
        if key in su:
            nbytes, qual = su[key]
            frame[name] = Frame(nbytes, qual.startswith("dynamic") and "bounded" not in qual, "su")
        else:
            frame[name] = Frame(fn.prologue_bytes, fn.prologue_dynamic, "prologue")

    modules: dict[str, dict[str, int]] = {}
    for obj, sz in info.sizes.items():
        mod = modules.setdefault(module_of(obj), {"text": 0, "data": 0, "bss": 0})
        for k in sz:
            mod[k] += sz[k]
    # .data occupies flash too (its load image); arm-none-eabi-size counts it under data only, as here.
    total = {k: sum(m[k] for m in modules.values()) + info.fill[k] for k in ("text", "data", "bss")}

    exc_frame = 26 * 4 if has_fpu else 8 * 4
    roots = {}
    for root in ("fw_reset_handler", "main", "fw_systick_handler", "fw_default_handler"):
        if root in funcs:
            r = worst_stack(root, funcs, frame)
            roots[root] = {"bytes": r.bytes, "path": r.path, "unbounded": r.unbounded}
    steps = {}
    for name in sorted(funcs):
        if name.endswith("_step") and not name.startswith(("fw_", "sh_", "pil_")):
            r = worst_stack(name, funcs, frame)
            steps[name] = {"bytes": r.bytes, "path": r.path, "unbounded": r.unbounded}
    handlers = [h for h in ("fw_systick_handler", "fw_default_handler") if h in roots]
    worst_handler = max((roots[h]["bytes"] for h in handlers), default=0)
    thread = roots.get("fw_reset_handler", {"bytes": 0, "unbounded": ["no fw_reset_handler"]})
    unbounded = sorted({u for r in roots.values() for u in r["unbounded"]})
    worst_total = thread["bytes"] + exc_frame + worst_handler
    reachable = _reachable(roots, funcs)
    return {
        "image": str(image_dir),
        "modules": dict(sorted(modules.items())),
        "objects": {k: v for k, v in sorted(info.sizes.items()) if any(v.values())},
        "fill": info.fill,
        "total": total,
        "stack_reserved": info.stack_bytes,
        "roots": roots,
        "steps": steps,
        "exception_frame_bytes": exc_frame,
        "worst_case_stack": worst_total,
        "bounded": not unbounded,
        "unbounded": unbounded,
        "frames_from_prologue": sorted(n for n, f in frame.items() if f.source == "prologue" and n in reachable),
        "frame_checks": _frame_checks(funcs, frame),
    }


def _elf_has_fpu(elf: Path) -> bool:
    out = subprocess.run(["arm-none-eabi-readelf", "-A", str(elf)], check=True, capture_output=True,
                         text=True).stdout
    return "Tag_FP_arch" in out


def _reachable(roots: dict, funcs: dict[str, Function]) -> set[str]:
    """Every function the call graph reaches from the roots."""
    seen: set[str] = set()
    todo = [r for r in roots]
    while todo:
        n = todo.pop()
        if n in seen:
            continue
        seen.add(n)
        todo.extend(funcs[n].calls if n in funcs else ())
    return seen


def _frame_checks(funcs, frame) -> dict:
    """Where both exist, the -fstack-usage frame must equal the prologue's: a cross-check of the parser."""
    agree, differ = 0, []
    for name, fr in frame.items():
        if fr.source != "su" or fr.dynamic:
            continue
        if funcs[name].prologue_bytes == fr.bytes:
            agree += 1
        else:
            differ.append((name, fr.bytes, funcs[name].prologue_bytes))
    return {"agree": agree, "differ": differ}


def format_report(rep: dict) -> str:
    lines = [f"size and stack: {rep['image']}", f"  {'module':34s} {'text':>8s} {'data':>8s} {'bss':>8s}"]
    for name, m in rep["modules"].items():
        lines.append(f"  {name:34s} {m['text']:8d} {m['data']:8d} {m['bss']:8d}")
    f = rep["fill"]
    lines.append(f"  {'(alignment fill)':34s} {f['text']:8d} {f['data']:8d} {f['bss']:8d}")
    t = rep["total"]
    lines.append(f"  {'total (= arm-none-eabi-size)':34s} {t['text']:8d} {t['data']:8d} {t['bss']:8d}"
                 f"   + stack region {rep['stack_reserved']} B")
    lines.append("  worst-case stack (frame sizes: -fstack-usage; library code: prologue; graph: disassembly)")
    for name, s in rep["steps"].items():
        lines.append(f"    {name:32s} {s['bytes']:6d} B   {' > '.join(s['path'])}")
    for name, s in rep["roots"].items():
        lines.append(f"    {name:32s} {s['bytes']:6d} B   {' > '.join(s['path'])}")
    lines.append(f"    {'whole image':32s} {rep['worst_case_stack']:6d} B   thread + exception frame "
                 f"{rep['exception_frame_bytes']} B + deepest handler")
    if rep["unbounded"]:
        lines.append("    NOT BOUNDED: " + "; ".join(rep["unbounded"]))
    if rep["frames_from_prologue"]:
        lines.append("    frames read from prologues (no .su): " + ", ".join(rep["frames_from_prologue"]))
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("image_dir", nargs="+", type=Path)
    ap.add_argument("--json", action="store_true", help="print the report as JSON")
    args = ap.parse_args(argv)
    reps = []
    for d in args.image_dir:
        try:
            reps.append(build_report(d))
        except ReportError as exc:
            print(f"stack_report: {exc}", file=sys.stderr)
            return 2
    if args.json:
        print(json.dumps(reps if len(reps) > 1 else reps[0], indent=1))
    else:
        print("\n\n".join(format_report(r) for r in reps))
    return 0


if __name__ == "__main__":
    sys.exit(main())
