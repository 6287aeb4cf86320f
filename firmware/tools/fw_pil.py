#!/usr/bin/env python3
"""Processor-in-the-loop: run the firmware images under QEMU and compare them with their host twins.

For each back-end, the same input sequence goes to the target image (``qemu-system-arm -semihosting``,
fixed-rate loop, instruction-count windows from the TCG plugin ``build/fw/insn_window.so``) and to the host
build of the same sources (``build/fw/host-<numeric>/image.elf``). Both write every output of every step and
a hash of every controller state after it; the comparison is word for word.

    python3 firmware/tools/fw_pil.py [--numeric float32 fixed] [--ticks N] [--input FILE]

The input is a deterministic sequence from :func:`sequence` (nominal tracking, saturation, sensor faults,
adaptation off and reset), or, with ``--input``, a recorded one (the file format of firmware/src/pil_core.h).
Needs ``make firmware`` first.
"""

from __future__ import annotations

import argparse
import math
import re
import shutil
import struct
import subprocess
import sys
import tempfile
from dataclasses import dataclass
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT))
from generator import cdecl, contract  # noqa: E402
from generator.errors import CrmgenError  # noqa: E402
from generator.codegen import reference  # noqa: E402

FW = ROOT / "build" / "fw"

PIL_CORE_H = ROOT / "firmware" / "src" / "pil_core.h"
# The file format and control bits of firmware/src/pil_core.h (PIL_MAGIC_*, PIL_FORMAT, PIL_CTL_*), read from
# the header (generator/cdecl.py).
_PIL = cdecl.macros(PIL_CORE_H, "PIL_")
PIL_MAGIC_IN, PIL_MAGIC_OUT, PIL_FORMAT = _PIL["PIL_MAGIC_IN"], _PIL["PIL_MAGIC_OUT"], _PIL["PIL_FORMAT"]
CTL_ADAPT, CTL_RESET_ADAPTATION = _PIL["PIL_CTL_ADAPT"], _PIL["PIL_CTL_RESET_ADAPTATION"]
IN_CTL_WORDS, OUT_TAIL_WORDS = _PIL["PIL_IN_CTL_WORDS"], _PIL["PIL_OUT_TAIL_WORDS"]   # per axis, after the signals


def _header_format(ffi, name: str) -> str:
    """struct format of a file header of pil_core.h (``ffi``: its declarations): little-endian words, one per
    uint32_t field."""
    kinds = {f.type.cname for _, f in ffi.typeof(name).fields}
    if kinds != {"uint32_t"}:
        raise PilError(f"{PIL_CORE_H}: {name} has fields of types {sorted(kinds)}; the PIL tools read uint32_t")
    return f"<{len(ffi.typeof(name).fields)}I"


# Status flags of c_runtime/crm_runtime.h (P_out_t.status): CRM_STATUS_POS_LIMITED -> "pos_limited", ...
STATUS = {k.lower(): v for k, v in reference.STATUS_FLAGS.items()}

# QEMU boards: AN386 is the Cortex-M4F, AN385 the same board with a Cortex-M3 (no FPU); the micro:bit's nRF51 is a Cortex-M0, ARMv6-M like the M0+ (QEMU 7.2
# has no M0+ board), so it executes the cortex-m0plus image instruction for instruction. Its RAM is 16 KiB.
MACHINES = {"m4": ("mps2-an386", None), "m3": ("mps2-an385", None), "m0plus": ("microbit", 0x20004000)}
ICOUNT = "shift=5,sleep=off"  # 32 ns of virtual time per instruction; idle time is skipped, not slept


class PilError(RuntimeError):
    """A PIL run could not be made or did not finish."""


def _pil_ffi():
    import cffi

    ffi = cffi.FFI()
    ffi.cdef(cdecl.cdef(PIL_CORE_H))
    return ffi


_FFI = _pil_ffi()
HEAD_IN, HEAD_OUT = _header_format(_FFI, "pil_in_header_t"), _header_format(_FFI, "pil_out_header_t")


# ---------------------------------------------------------------------------------------------------------
# The axes of a build, from its manifest.


@dataclass(frozen=True)
class Axis:
    name: str
    prefix: str
    ny: int
    nz: int
    nu: int
    y: list[dict]
    z: list[dict]
    u: list[dict]
    y_frac: list[int] | None   # fixed back-end: fraction bits of each y (raw = round(value * 2^frac))
    z_frac: list[int] | None
    u_frac: list[int] | None

    @property
    def words_in(self) -> int:
        return self.ny + self.nz + IN_CTL_WORDS

    @property
    def words_out(self) -> int:
        return self.nu + OUT_TAIL_WORDS


@dataclass(frozen=True)
class Build:
    numeric: str
    manifest: dict
    axes: list[Axis]
    contract: contract.Manifest

    @property
    def words_in(self) -> int:
        return sum(a.words_in for a in self.axes)

    @property
    def words_out(self) -> int:
        return sum(a.words_out for a in self.axes)

    @property
    def trim_words(self) -> int:
        return sum(a.ny + a.nu for a in self.axes)

    @property
    def forced(self) -> bool:
        return bool(self.manifest.get("forced"))


def _fracs(ax: dict, kind: str, n: int) -> list[int]:
    """Fraction bits of the fixed back-end's signals, from the manifest's formats (generator.codegen.generate
    writes them for every fixed-point axis)."""
    fmts = ax.get("formats", {}).get({"y": "y", "z": "zc", "u": "u"}[kind])
    if fmts is None:
        raise PilError(f"manifest: no {kind} formats for {ax['prefix']}: cannot scale the fixed-point inputs")
    if len(fmts) != n:
        raise PilError(f"manifest: {len(fmts)} formats for {n} {kind} signals of {ax['prefix']}")
    return [int(f["frac_bits"]) for f in fmts]


def load_build(numeric: str, gen_dir: Path | None = None) -> Build:
    gen_dir = gen_dir or FW / f"gen-{numeric}"
    path = gen_dir / "manifest.json"
    if not path.exists():
        raise PilError(f"{path} not found: run make firmware")
    try:
        m = contract.read(path)
    except contract.ManifestError as exc:
        raise PilError(str(exc)) from None
    manifest = m.raw
    axes = []
    for a in m.axes:
        name, ax = a.name, a.raw
        d, s = ax["dims"], ax["signals"]
        fixed = manifest["numeric"] == "fixed"
        axes.append(Axis(
            name=name, prefix=ax["prefix"], ny=d["NY"], nz=d["NZ"], nu=d["NU"], y=s["y"], z=s["z"], u=s["u"],
            y_frac=_fracs(ax, "y", d["NY"]) if fixed else None,
            z_frac=_fracs(ax, "z", d["NZ"]) if fixed else None,
            u_frac=_fracs(ax, "u", d["NU"]) if fixed else None))
    return Build(numeric=manifest["numeric"], manifest=manifest, axes=axes, contract=m)


# ---------------------------------------------------------------------------------------------------------
# The input sequence.


def _encode(values: np.ndarray, numeric: str, frac: list[int] | None) -> np.ndarray:
    """Physical values (float64, may hold NaN/Inf) -> the 32-bit words the back-end reads."""
    if numeric == "float32":
        return values.astype(np.float32).view(np.uint32)
    # Fixed point has no NaN or Inf: a sensor fault there is a value outside the declared range, and the
    # extremes of int32 stand in for a failed converter.
    scale = np.ldexp(1.0, np.asarray(frac, dtype=np.int64))
    raw = np.where(np.isnan(values), np.iinfo(np.int32).min,
                   np.where(np.isposinf(values), np.iinfo(np.int32).max,
                            np.where(np.isneginf(values), np.iinfo(np.int32).min + 1, 0)))
    finite = np.isfinite(values)
    scaled = np.round(np.where(finite, values, 0.0) * scale)
    scaled = np.clip(scaled, np.iinfo(np.int32).min, np.iinfo(np.int32).max)
    raw = np.where(finite, scaled, raw).astype(np.int64)
    return raw.astype(np.int32).view(np.uint32)


def sequence(build: Build, n_ticks: int = 1600, seed: int = 8) -> tuple[np.ndarray, np.ndarray]:
    """Deterministic inputs covering the controller's paths: (trim words, frames[n_ticks, words_in]).

    Phases (fractions of the run): 0-25 % nominal tracking (sinusoids and noise within 3.5 % of the
    declared ranges, command steps within half the command range); 25-45 % saturation (commands at their
    limits against measurements at 80 % of theirs, so that position and rate limits act); 45-55 % sensor
    faults, one every 8 steps (NaN, +-Inf, +-150 % of range, command out of range, a subnormal, -0.0);
    55-65 % adaptation off; 65-100 % nominal tracking, with a reset of the adaptation at 65 % and every
    200 steps after. Outside the saturation phase a measured output that is also regulated (same name)
    follows its command 0.1 s late, as it would in closed loop. The trim is y_trim = 0 and u_trim = a
    quarter of each upper surface limit, so that the trim path is exercised too.
    """
    rng = np.random.default_rng(seed)
    t = np.arange(n_ticks)
    ph = t / n_ticks
    frames = np.zeros((n_ticks, build.words_in), dtype=np.uint32)
    trim = []
    col = 0
    for k, ax in enumerate(build.axes):
        ymax = np.array([s["max"] for s in ax.y])
        zmax = np.array([s["cmd_max"] for s in ax.z])
        y = np.zeros((n_ticks, ax.ny))
        z = np.zeros((n_ticks, ax.nz))
        for i in range(ax.ny):
            y[:, i] = 0.03 * ymax[i] * np.sin(2 * np.pi * (0.7 + 0.3 * i + 0.1 * k) * t / 400.0) \
                + 0.005 * ymax[i] * rng.standard_normal(n_ticks)
        steps = np.repeat(rng.uniform(-0.5, 0.5, (n_ticks // 100 + 1, ax.nz)), 100, axis=0)[:n_ticks]
        z[:] = steps * zmax
        # Outside the saturation phase a measured output that is also regulated follows its command, as it
        # would in closed loop, so that the tracking error stays small and the controller linear.
        for j, reg in enumerate(ax.z):
            for i, out in enumerate(ax.y):
                if out["name"] == reg["name"]:
                    lag = np.concatenate([np.zeros(40), z[:-40, j]])
                    y[:, i] = lag + 0.01 * ymax[i] * rng.standard_normal(n_ticks)
        sat = (ph >= 0.25) & (ph < 0.45)
        sign = np.where((t // 100) % 2 == 0, 1.0, -1.0)
        z[sat] = (sign[sat, None] * zmax)
        y[sat] = (-0.8 * sign[sat, None] * ymax)
        faults = np.flatnonzero((ph >= 0.45) & (ph < 0.55) & (t % 8 == 0))
        kinds = [np.nan, np.inf, -np.inf, 1.5, -1.5, "z", "znan", 1e-41, -0.0]
        for j, tick in enumerate(faults):
            kind = kinds[j % len(kinds)]
            i = j % ax.ny
            if kind == "z":
                z[tick, j % ax.nz] = 1.5 * zmax[j % ax.nz]
            elif kind == "znan":
                z[tick, j % ax.nz] = np.nan
            elif kind in (1.5, -1.5):
                y[tick, i] = kind * ymax[i]
            else:
                y[tick, i] = kind
        ctl = np.full(n_ticks, CTL_ADAPT, dtype=np.uint32)
        ctl[(ph >= 0.55) & (ph < 0.65)] = 0
        first_after = int(np.ceil(0.65 * n_ticks))
        ctl[first_after::200] |= CTL_RESET_ADAPTATION
        frames[:, col:col + ax.ny] = _encode(y, build.numeric, ax.y_frac)
        frames[:, col + ax.ny:col + ax.ny + ax.nz] = _encode(z, build.numeric, ax.z_frac)
        frames[:, col + ax.ny + ax.nz] = ctl
        col += ax.words_in
        u_trim = np.array([0.25 * s["max"] for s in ax.u])
        trim.append(_encode(np.zeros(ax.ny), build.numeric, ax.y_frac))
        trim.append(_encode(u_trim, build.numeric, ax.u_frac))
    return np.concatenate(trim).astype(np.uint32), frames


def write_input(path: Path, build: Build, trim: np.ndarray, frames: np.ndarray) -> None:
    head = struct.pack(HEAD_IN, PIL_MAGIC_IN, PIL_FORMAT, len(build.axes), frames.shape[0], build.words_in)
    path.write_bytes(head + trim.astype("<u4").tobytes() + frames.astype("<u4").tobytes())


def read_input(path: Path, build: Build) -> tuple[np.ndarray, np.ndarray]:
    data = path.read_bytes()
    magic, fmt, n_axes, n_ticks, words_in = struct.unpack_from(HEAD_IN, data)
    if (magic, fmt, n_axes, words_in) != (PIL_MAGIC_IN, PIL_FORMAT, len(build.axes), build.words_in):
        raise PilError(f"{path}: not a PIL input for this build ({n_axes} axes, {words_in} words per frame)")
    words = np.frombuffer(data, dtype="<u4", offset=struct.calcsize(HEAD_IN))
    trim = words[:build.trim_words]
    frames = words[build.trim_words:].reshape(n_ticks, words_in)
    return trim.copy(), frames.copy()


@dataclass
class Output:
    state_bytes: list[int]
    frames: np.ndarray  # [n_ticks, words_out] uint32


def read_output(path: Path, build: Build) -> Output:
    data = path.read_bytes()
    magic, fmt, n_axes, n_ticks, words_out = struct.unpack_from(HEAD_OUT, data)
    if (magic, fmt, n_axes, words_out) != (PIL_MAGIC_OUT, PIL_FORMAT, len(build.axes), build.words_out):
        raise PilError(f"{path}: not a PIL output of this build")
    words = np.frombuffer(data, dtype="<u4", offset=struct.calcsize(HEAD_OUT))
    if words.size != n_axes + n_ticks * words_out:
        raise PilError(f"{path}: {words.size} words, expected {n_axes + n_ticks * words_out} (run cut short?)")
    return Output(state_bytes=[int(w) for w in words[:n_axes]],
                  frames=words[n_axes:].reshape(n_ticks, words_out).copy())


# ---------------------------------------------------------------------------------------------------------
# Runs.


def symbol(elf: Path, name: str) -> int:
    out = subprocess.run(["arm-none-eabi-nm", str(elf)], check=True, capture_output=True, text=True).stdout
    for line in out.splitlines():
        parts = line.split()
        if len(parts) == 3 and parts[2] == name:
            return int(parts[0], 16) & ~1
    raise PilError(f"{elf}: no symbol {name}")


def run_host(exe: Path, inp: Path, out: Path) -> None:
    r = subprocess.run([str(exe), str(inp), str(out)], capture_output=True, text=True, timeout=60)
    if r.returncode != 0:
        raise PilError(f"host run failed ({r.returncode}): {r.stderr.strip()}")


@dataclass
class TargetRun:
    returncode: int
    console: str
    summary: dict[str, int]
    windows: list[int]      # instruction counts, in order; windows[0] is the empty calibration window
    output: "Output | None" = None   # what the image wrote (pil_run fills it in)


def run_qemu(elf: Path, args: list[str], cwd: Path, cpu: str = "m4", timeout: float = 120.0,
             count_insns: bool = True) -> TargetRun:
    """Run an image with semihosting; args are its command line (file names relative to cwd)."""
    machine, ram_end = MACHINES[cpu]
    if ram_end is not None and symbol(elf, "__stack_top") > ram_end:
        raise PilError(f"{elf}: stack top above the {machine} board's RAM end 0x{ram_end:x}")
    for a in args:
        if "," in a or " " in a:
            raise PilError(f"semihosting argument {a!r}: no commas or spaces")
    if shutil.which("qemu-system-arm") is None:
        raise PilError("qemu-system-arm is not on PATH (make setup installs it: Debian package qemu-system-arm)")
    cmd = ["qemu-system-arm", "-M", machine, "-nographic", "-monitor", "none", "-serial", "none",
           "-semihosting-config", "enable=on,target=native," + ",".join(f"arg={a}" for a in args),
           "-icount", ICOUNT, "-kernel", str(elf)]
    win = cwd / "windows.txt"
    if count_insns:
        plugin = FW / "insn_window.so"
        if not plugin.exists():
            raise PilError(f"{plugin} not found: run make firmware")
        cmd += ["-plugin", f"{plugin},open=0x{symbol(elf, 'fw_window_open'):x},"
                           f"close=0x{symbol(elf, 'fw_window_close'):x},out={win}"]
    try:
        r = subprocess.run(cmd, cwd=cwd, capture_output=True, text=True, timeout=timeout)
    except subprocess.TimeoutExpired as exc:
        raise PilError(f"QEMU did not finish within {timeout} s: {' '.join(cmd)}") from exc
    console = r.stdout + r.stderr
    summary = {}
    m = re.search(r"^(?:pil|selftest): (\w+=\d+.*)$", console, re.M)
    if m:
        summary = {k: int(v) for k, v in re.findall(r"(\w+)=(\d+)", m.group(1))}
    windows: list[int] = []
    if count_insns and win.exists():
        for line in win.read_text().splitlines():
            if line.startswith("#"):
                if "unmatched_close 0 open_at_exit 0" not in line:
                    raise PilError(f"instruction windows unbalanced: {line}")
            else:
                windows.append(int(line))
    return TargetRun(returncode=r.returncode, console=console, summary=summary, windows=windows)


# ---------------------------------------------------------------------------------------------------------
# Comparison and report.


@dataclass
class Comparison:
    identical: bool
    mismatches: int                 # words that differ
    first: str | None               # where the first difference is
    max_abs_diff_u: float           # float32: largest |u_target - u_host|; fixed: in raw counts
    state_sizes_match: bool
    status_seen: dict[str, dict[str, int]]  # per axis: flag -> steps with it set
    insns: dict[str, dict[str, float]]      # per axis: min/median/max instructions per step


def compare(build: Build, host: Output, target: Output, run: TargetRun | None = None) -> Comparison:
    if host.frames.shape != target.frames.shape:
        raise PilError(f"host wrote {host.frames.shape}, target {target.frames.shape} frames")
    diff = host.frames != target.frames
    first = None
    if diff.any():
        tick, word = (int(v) for v in np.argwhere(diff)[0])
        col = 0
        for ax in build.axes:
            if word < col + ax.words_out:
                k = word - col
                field = f"u[{k}]" if k < ax.nu else ("status" if k == ax.nu else "state hash")
                first = f"step {tick}, {ax.name} {field}: host 0x{host.frames[tick, word]:08x}, " \
                        f"target 0x{target.frames[tick, word]:08x}"
                break
            col += ax.words_out
    max_u = 0.0
    status_seen = {}
    col = 0
    for ax in build.axes:
        hu, tu = host.frames[:, col:col + ax.nu], target.frames[:, col:col + ax.nu]
        if build.numeric == "float32":
            d = np.abs(hu.view(np.float32).astype(np.float64) - tu.view(np.float32).astype(np.float64))
        else:
            d = np.abs(hu.view(np.int32).astype(np.int64) - tu.view(np.int32).astype(np.int64)).astype(float)
        max_u = max(max_u, float(np.nanmax(d)) if d.size else 0.0)
        st = host.frames[:, col + ax.nu]
        status_seen[ax.name] = {k: int(np.count_nonzero(st & v)) for k, v in STATUS.items()}
        col += ax.words_out
    insns = {}
    if run is not None and run.windows:
        calib = run.windows[0]
        per = np.array(run.windows[1:], dtype=np.int64) - calib
        n_ax = len(build.axes)
        if per.size != host.frames.shape[0] * n_ax:
            raise PilError(f"{per.size} instruction windows for {host.frames.shape[0]} steps of {n_ax} axes")
        per = per.reshape(-1, n_ax)
        for k, ax in enumerate(build.axes):
            c = per[:, k]
            insns[ax.name] = {"min": int(c.min()), "median": float(np.median(c)), "max": int(c.max()),
                              "mean": float(c.mean()), "calibration": int(calib)}
    return Comparison(identical=not diff.any(), mismatches=int(diff.sum()), first=first, max_abs_diff_u=max_u,
                      state_sizes_match=host.state_bytes == target.state_bytes, status_seen=status_seen,
                      insns=insns)


def design_record(build: Build) -> dict:
    """The design record the firmware's code was generated from (written beside it by codegen, checked by the
    manifest's reader): the reference models exactly the controller on the target, whatever the design file
    has become since. A missing, changed or foreign record is a PilError naming the file."""
    try:
        return build.contract.record()
    except CrmgenError as exc:
        raise PilError(str(exc)) from None


def reference_outputs(build: Build, trim: np.ndarray, frames: np.ndarray) -> np.ndarray:
    """u and status of every step from the generator's bit-exact Python model of the fixed-point step
    (generator.codegen.reference.FixedModel), for the same inputs: [n_ticks, sum(NU + 1)] uint32.

    An answer independent of any C compiler: the target must equal it bit for bit."""
    if build.numeric != "fixed":
        raise PilError("the bit-exact reference model exists for the fixed back-end only")
    from generator.codegen.generate import flight_axis

    # The same path as generator.codegen.generate for the fixed back-end: the record's discrete axis and formats.
    rec = design_record(build)
    out = np.zeros((frames.shape[0], sum(ax.nu + 1 for ax in build.axes)), dtype=np.uint32)
    ti, col_in, col_out = 0, 0, 0
    for ax in build.axes:
        model = reference.FixedModel(*flight_axis(rec, ax.name, "fixed"))
        y_trim = [int(v) for v in trim[ti:ti + ax.ny].view(np.int32)]
        u_trim = [int(v) for v in trim[ti + ax.ny:ti + ax.ny + ax.nu].view(np.int32)]
        ti += ax.ny + ax.nu
        if model.set_trim(y_trim, u_trim) != 0:
            raise PilError(f"{ax.name}: the reference model refuses the trim")
        block = frames[:, col_in:col_in + ax.words_in]
        y_all = block[:, :ax.ny].view(np.int32)
        z_all = block[:, ax.ny:ax.ny + ax.nz].view(np.int32)
        ctl = block[:, ax.ny + ax.nz]
        for k in range(frames.shape[0]):
            if ctl[k] & CTL_RESET_ADAPTATION:
                model.reset_adaptation()
            u, status = model.step([int(v) for v in y_all[k]], [int(v) for v in z_all[k]],
                                   bool(ctl[k] & CTL_ADAPT))
            out[k, col_out:col_out + ax.nu] = np.array(u, dtype=np.int64).astype(np.int32).view(np.uint32)
            out[k, col_out + ax.nu] = status
        col_in += ax.words_in
        col_out += ax.nu + 1
    return out


def target_u_status(build: Build, frames: np.ndarray) -> np.ndarray:
    """The u and status words of output frames (the state hashes dropped), as reference_outputs lays them."""
    cols, col = [], 0
    for ax in build.axes:
        cols.extend(range(col, col + ax.nu + 1))
        col += ax.words_out
    return frames[:, cols]


def pil_run(numeric: str, cpu: str = "m4", n_ticks: int = 1600, input_file: Path | None = None,
            workdir: Path | None = None, elf: Path | None = None,
            inputs: tuple[np.ndarray, np.ndarray] | None = None) -> tuple[Build, Comparison, TargetRun]:
    """Make one PIL comparison: same input to the host twin and to the target image under QEMU.

    The input: ``inputs`` (trim words, frames), else ``input_file``, else :func:`sequence` of n_ticks.
    elf: another image of the same build (default build/fw/<cpu>-<numeric>/image.elf). The target's output
    comes back in the run's ``output``."""
    build = load_build(numeric)
    elf = elf or FW / f"{cpu}-{numeric}" / "image.elf"
    host_exe = FW / f"host-{numeric}" / "image.elf"
    for p in (elf, host_exe):
        if not p.exists():
            raise PilError(f"{p} not found: run make firmware")
    with tempfile.TemporaryDirectory(dir=workdir) as tmp:
        d = Path(tmp)
        if inputs is not None:
            trim, frames = inputs
        elif input_file is not None:
            trim, frames = read_input(input_file, build)
        else:
            trim, frames = sequence(build, n_ticks)
        write_input(d / "in.bin", build, trim, frames)
        run_host(host_exe, d / "in.bin", d / "host.bin")
        run = run_qemu(elf, ["pil", "in.bin", "target.bin"], d, cpu=cpu)
        if run.returncode != 0:
            raise PilError(f"target run failed (exit {run.returncode}): {run.console.strip()}")
        run.output = read_output(d / "target.bin", build)
        cmp = compare(build, read_output(d / "host.bin", build), run.output, run)
    return build, cmp, run


def format_result(build: Build, cpu: str, cmp: Comparison, run: TargetRun) -> str:
    s = run.summary
    lines = [f"PIL {cpu}-{build.numeric} ({MACHINES[cpu][0]}) vs host twin: "
             + ("identical, bit for bit" if cmp.identical else f"{cmp.mismatches} words DIFFER; first at {cmp.first}")
             + (" [FORCED build: " + "; ".join(build.manifest.get("warnings", [])) + "]" if build.forced else "")]
    if cpu == "m4":
        lines.append(f"  steps {s.get('ticks')} at {build.manifest['rate_hz']:g} Hz, overruns {s.get('overruns')}, "
                     f"busy max {s.get('busy_max_cycles')} of {s.get('period_cycles')} SysTick counts per period "
                     f"(virtual clock, -icount {ICOUNT}), stack used {s.get('stack_used')} B (painted)")
    else:
        lines.append(f"  steps {s.get('ticks')}, stack used {s.get('stack_used')} B (painted); no timing figures: "
                     f"the image assumes a 25 MHz core clock, the {MACHINES[cpu][0]} model's differs")
    lines.append(f"  max |u_target - u_host| = {cmp.max_abs_diff_u:g}"
                 + (" (raw counts)" if build.numeric == "fixed" else " deg")
                 + f"; state sizes equal: {cmp.state_sizes_match}")
    for ax in build.axes:
        seen = ", ".join(f"{k} {v}" for k, v in cmp.status_seen[ax.name].items() if v)
        lines.append(f"  {ax.name:12s} status flags over the run: {seen or 'none'}")
        if ax.name in cmp.insns:
            c = cmp.insns[ax.name]
            lines.append(f"  {ax.name:12s} instructions per step: min {c['min']}, median {c['median']:.0f}, "
                         f"max {c['max']} (call included; window overhead {c['calibration']} subtracted)")
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--numeric", nargs="+", default=["float32", "fixed"])
    ap.add_argument("--ticks", type=int, default=1600)
    ap.add_argument("--input", type=Path, help="recorded PIL input file instead of the built-in sequence")
    args = ap.parse_args(argv)
    ok = True
    for numeric in args.numeric:
        cpus = ["m4"] + (["m0plus"] if numeric == "fixed" else [])
        for cpu in cpus:
            try:
                build, cmp, run = pil_run(numeric, cpu, args.ticks, args.input)
            except PilError as exc:
                print(f"pil: {cpu}-{numeric}: {exc}", file=sys.stderr)
                ok = False
                continue
            print(format_result(build, cpu, cmp, run))
            ok = ok and cmp.identical
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
