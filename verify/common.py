"""Shared pieces of the verification commands: paths, code generation into build/verify, tool checks."""

from __future__ import annotations

import contextlib
import fcntl
import hashlib
import math
import shutil
import subprocess
import sys
from pathlib import Path

from generator import contract

ROOT = Path(__file__).resolve().parent.parent
OUT = ROOT / "build" / "verify"
DESIGN = ROOT / "vehicles" / "ghv_m6_80kft_linearized.toml"
NUMERICS = ("fixed", "float32")


class VerifyError(RuntimeError):
    """A verification step could not run (missing tool, failing code generation): never a silent pass."""



def c_num(v: float | int, fixed: bool = False, outward: bool = False) -> str:
    """A C literal of v: a raw integer for the fixed back-end, else a float literal (rounded away from zero by
    1e-7 relative when ``outward``: a superset box)."""
    if fixed:
        return str(int(v))
    v = float(v)
    if outward:
        v = v * (1.0 + 1e-7)
    t = f"{v:.9g}"
    if not any(c in t for c in ".en"):
        t += ".0"
    return t + "f"

def declared_ranges(ax: dict, formats: dict, fixed: bool) -> dict[str, tuple[list, list]]:
    """The declared ranges of y, z_cmd and u of one manifest axis (``ax``: its raw dict) as (lo, hi) lists, in
    the back-end's number format: fixed point raw, rounded inward (lo up, hi down) as the generator does, so
    that a verifier's idea of "valid" is the flight code's; float32 the declared reals."""
    sig = ax["signals"]
    keys = {"y": ("y", "min", "max"), "z": ("zc", "cmd_min", "cmd_max"), "u": ("u", "min", "max")}
    out = {}
    for name, (fmt, kmin, kmax) in keys.items():
        sigs = sig[name]
        if fixed:
            fr = [e["frac_bits"] for e in formats[fmt]]
            out[name] = ([math.ceil(s[kmin] * 2.0 ** f) for s, f in zip(sigs, fr)],
                         [math.floor(s[kmax] * 2.0 ** f) for s, f in zip(sigs, fr)])
        else:
            out[name] = ([s[kmin] for s in sigs], [s[kmax] for s in sigs])
    return out


def need(tool: str) -> str:
    path = shutil.which(tool)
    if path is None:
        raise VerifyError(f"{tool}: not installed (run `make setup`, which installs DEBS_TEST)")
    return path


def crmgen() -> list[str]:
    exe = Path(sys.executable).with_name("crmgen")
    return [str(exe)] if exe.exists() else [sys.executable, "-m", "generator.cli"]


def _inputs_sha(design: Path, numeric: str) -> str:
    """SHA-256 of everything codegen reads: the design (and what it extends), the design records beside it,
    generator, templates, runtime."""
    h = hashlib.sha256(numeric.encode())
    h.update(rel(design.resolve()).encode())   # which design of its folder (they share the file set below)
    files = sorted(design.parent.glob("*.toml")) + sorted(design.parent.glob("*.record.json")) + sorted(
        p for d in ("generator", "templates", "c_runtime") for p in (ROOT / d).rglob("*")
        if p.is_file() and p.suffix in (".py", ".j2", ".c", ".h"))
    for p in files:
        h.update(rel(p).encode())
        h.update(p.read_bytes())
    return h.hexdigest()


@contextlib.contextmanager
def locked(out: Path = OUT):
    """Serialise what rewrites build/verify (codegen, the SIL build) between concurrent verification runs."""
    out.mkdir(parents=True, exist_ok=True)
    with open(out / ".lock", "w") as fh:
        fcntl.flock(fh, fcntl.LOCK_EX)
        try:
            yield
        finally:
            fcntl.flock(fh, fcntl.LOCK_UN)


def codegen(numeric: str, design: Path = DESIGN, out: Path = OUT) -> Path:
    """Generate the flight code of ``design`` into ``out/gen-<numeric>`` (see _codegen), under the lock."""
    with locked(out):
        return _codegen(numeric, design, out)


def _codegen(numeric: str, design: Path, out: Path) -> Path:
    """Generate the flight code of ``design`` into ``out/gen-<numeric>`` (a directory of our own).

    Skipped when a stamp shows the same inputs (design files, generator, templates, runtime) made it.
    """
    gen = out / f"gen-{numeric}"
    key = _inputs_sha(Path(design), numeric)
    stamp = out / f"gen-{numeric}.stamp"
    if stamp.exists() and stamp.read_text() == key and (gen / "manifest.json").exists():
        return gen
    if gen.exists():
        shutil.rmtree(gen)
    out.mkdir(parents=True, exist_ok=True)
    proc = subprocess.run([*crmgen(), "codegen", str(design), "-o", str(gen), "--numeric", numeric],
                          capture_output=True, text=True)
    if proc.returncode != 0:
        tail = (proc.stderr or proc.stdout).strip().splitlines()
        raise VerifyError(f"crmgen codegen {design.name} --numeric {numeric} failed (exit {proc.returncode}): "
                          f"{tail[-1] if tail else 'no output'}")
    stamp.write_text(key)
    return gen


def manifest(gen: Path) -> contract.Manifest:
    """The codegen manifest of ``gen``, read and checked by the one reader (generator/contract.py)."""
    return contract.read(gen)


def axis_names(gen: Path) -> list[str]:
    """The axes of the code in ``gen`` in manifest order (the design file's)."""
    return contract.read(gen).names


def rel(p: Path | str) -> str:
    p = Path(p)
    try:
        return str(p.resolve().relative_to(ROOT))
    except ValueError:
        return str(p)
