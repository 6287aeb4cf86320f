"""The runtime ABI lock: a change of the runtime's or the generated API's declarations bumps CRM_RUNTIME_ABI.

The fingerprint is the SHA-256 of a normalised text of the declarations, as the C compiler and pycparser read
them (generator/cdecl.py), so comments and layout do not count:

* each runtime header (``c_runtime/crm_runtime*.h``: the common part and each back-end's), under its own
  name: the typedefs and prototypes it declares itself (its static inline helpers included) and the integer
  macros it defines, with their values, except ``CRM_RUNTIME_ABI`` itself; a declaration moved from one
  header to another is a change (code generated for the old layout would include the wrong header);
* the headers generated from the bundled designs' records (``vehicles/*.record.json``, both back-ends, every
  axis codegen accepts): their own typedefs and prototypes with the axis prefix replaced by ``P`` and every
  array length by ``N``, and the names of their macros: the shape of the generated API, not the numbers of a
  design.

``c_runtime/abi.lock`` names the ABI number and the fingerprint; ``c_runtime/abi.decl`` holds the normalised
text, so that a change reads as a diff. ``python -m generator.abi`` checks; ``--update`` (``make abi-lock``)
rewrites both files, and only when the declarations are unchanged or the number was bumped.
"""

from __future__ import annotations

import argparse
import hashlib
import re
import sys
import tomllib
from dataclasses import dataclass
from pathlib import Path

from . import cdecl
from .errors import CrmgenError

from . import resources

RUNTIME_DIR = resources.folder("c_runtime")
RUNTIME_H = RUNTIME_DIR / "crm_runtime.h"       # the common header: it holds CRM_RUNTIME_ABI
LOCK = RUNTIME_DIR / "abi.lock"
DECL = RUNTIME_DIR / "abi.decl"
UPDATE = "make abi-lock"


class AbiLockError(CrmgenError):
    """The declarations changed without a bump of CRM_RUNTIME_ABI, or the lock file is unreadable."""


@dataclass(frozen=True)
class Fingerprint:
    abi: int
    sha256: str
    text: str


def generated_headers(folder: Path) -> list[Path]:
    """The headers of the bundled designs' records, generated into ``folder`` (one subfolder per design and
    back-end): every form of the generated API the designs give."""
    from . import record
    from .codegen import backends
    from .codegen.generate import generate

    out = []
    for rp in sorted(resources.folder("vehicles").glob("*" + record.SUFFIX)):
        rec = record.read(rp)
        for numeric in backends.names():
            for name in rec["axes"]:
                try:
                    gen = generate(rec, numeric=numeric, axes=[name])
                except CrmgenError:
                    continue                    # an axis codegen refuses has no API
                sub = folder / f"{rp.name.removesuffix(record.SUFFIX)}-{numeric}"
                sub.mkdir(parents=True, exist_ok=True)
                for fname, (_, text) in gen.files.items():
                    if fname.endswith(".h"):
                        (sub / fname).write_text(text)
                        out.append(sub / fname)
    return sorted(out)


def _generated_api(header: Path, runtime_dir: Path) -> str:
    prefix = header.stem
    decl = cdecl.cdef(header, include=[runtime_dir], emit=[header.parent])
    names = sorted(cdecl.macros(header, prefix.upper() + "_", include=[runtime_dir]))
    text = decl + "".join(f"#define {n}\n" for n in names)
    text = re.sub(rf"\b{re.escape(prefix)}_", "P_", text)
    text = re.sub(rf"\b{re.escape(prefix.upper())}_", "P_", text)
    return re.sub(r"\[\d+\]", "[N]", text)


def runtime_headers(runtime_dir: Path = RUNTIME_DIR) -> list[Path]:
    """The runtime's headers (``crm_runtime.h`` and each back-end's ``crm_runtime_*.h``), sorted by name."""
    return sorted(Path(runtime_dir).glob("crm_runtime*.h"))


def _runtime_part(header: Path) -> str:
    """The declarations and integer macros of one runtime header itself (not of the headers it includes)."""
    own = set(re.findall(r"^\s*#\s*define\s+(\w+)", header.read_text(), re.M)) - {"CRM_RUNTIME_ABI"}
    values = {k: v for k, v in cdecl.macros(header, "CRM_").items() if k in own}
    return (f"/* c_runtime/{header.name} */\n" + cdecl.cdef(header, inline=True, emit=[header])
            + "".join(f"#define {k} {v}\n" for k, v in sorted(values.items())))


def fingerprint(runtime_dir: Path = RUNTIME_DIR, generated: list[Path] | None = None) -> Fingerprint:
    """The ABI number of the runtime in ``runtime_dir`` and the fingerprint of the declarations (see the
    module's text)."""
    runtime_dir = Path(runtime_dir)
    if generated is None:
        import tempfile

        with tempfile.TemporaryDirectory() as tmp:
            return fingerprint(runtime_dir, generated_headers(Path(tmp)))
    abi = cdecl.macro(runtime_dir / RUNTIME_H.name, "CRM_RUNTIME_ABI")
    parts = [_runtime_part(h) for h in runtime_headers(runtime_dir)]
    apis = sorted({_generated_api(h, runtime_dir) for h in generated})
    for i, api in enumerate(apis):
        parts += [f"/* generated API, form {i + 1} of {len(apis)} */\n", api]
    text = _normalise("".join(parts))
    return Fingerprint(abi, hashlib.sha256(text.encode()).hexdigest(), text)


def _normalise(text: str) -> str:
    """One declaration, comment or macro per line, blanks only where a token needs one: the layout of the
    printer (pycparser's version) does not count."""
    flat = " ".join(text.split())
    flat = re.sub(r"\s*([()\[\],;{}])\s*", r"\1", flat)
    flat = flat.replace(",", ", ").replace("{", " { ").replace("}", " } ")
    flat = re.sub(r"(/\*.*?\*/|#define \S+(?: -?\d+)?)", r"\n\1\n", flat).replace(";", ";\n")
    return "\n".join(" ".join(ln.split()) for ln in flat.splitlines() if ln.strip()) + "\n"


def read_lock(lock: Path = LOCK) -> tuple[int, str]:
    try:
        data = tomllib.loads(lock.read_text())
        return int(data["abi"]), str(data["fingerprint"])
    except (OSError, tomllib.TOMLDecodeError, KeyError, ValueError) as exc:
        raise AbiLockError(f"{lock}: unreadable ABI lock ({exc}); run `{UPDATE}`") from None


def check(fp: Fingerprint, lock: Path = LOCK) -> str:
    """'ok': the lock holds; 'stale': the number was bumped (or only it changed): the lock needs `make abi-lock`.

    Raises
    ------
    AbiLockError
        The declarations differ from the lock's and CRM_RUNTIME_ABI did not change.
    """
    abi, sha = read_lock(lock)
    if fp.sha256 == sha and fp.abi == abi:
        return "ok"
    if fp.sha256 != sha and fp.abi == abi:
        raise AbiLockError(
            f"the declarations of the runtime headers (c_runtime/crm_runtime*.h) or of the generated API changed "
            f"(fingerprint {fp.sha256[:12]}, {lock.name} has {sha[:12]}) but CRM_RUNTIME_ABI is still {abi}: bump "
            f"CRM_RUNTIME_ABI in c_runtime/crm_runtime.h, then run `{UPDATE}` and refresh the golden files (make "
            f"codegen-golden) (`python -m generator.abi --diff` shows what changed)")
    return "stale"


def update(fp: Fingerprint, lock: Path = LOCK, decl: Path = DECL) -> str:
    """Rewrite the lock and the declaration text; refused (AbiLockError) when the declarations changed under
    the same number. Returns what it did."""
    if lock.exists() and check(fp, lock) == "ok":
        return f"{lock}: up to date (ABI {fp.abi})"
    lock.write_text("# Runtime ABI lock (generator/abi.py): CRM_RUNTIME_ABI and the SHA-256 of the normalised\n"
                    f"# declarations in {decl.name}. Rewritten by `{UPDATE}` only after CRM_RUNTIME_ABI was bumped.\n"
                    f"abi = {fp.abi}\nfingerprint = \"{fp.sha256}\"\n")
    decl.write_text(fp.text)
    return f"{lock}: written (ABI {fp.abi}, {fp.sha256[:12]})"


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m generator.abi", description=__doc__.splitlines()[0])
    ap.add_argument("--update", action="store_true", help="rewrite the lock after CRM_RUNTIME_ABI was bumped")
    ap.add_argument("--diff", action="store_true", help=f"the declarations now against {DECL.name}")
    args = ap.parse_args(argv)
    try:
        fp = fingerprint()
        if args.diff:
            import difflib

            old = DECL.read_text() if DECL.exists() else ""
            sys.stdout.writelines(difflib.unified_diff(old.splitlines(True), fp.text.splitlines(True),
                                                       f"c_runtime/{DECL.name}", "now"))
            return 0
        if args.update:
            print(update(fp))
            return 0
        if check(fp) == "stale":
            print(f"{LOCK}: CRM_RUNTIME_ABI is {fp.abi}, the lock is older: run `{UPDATE}`", file=sys.stderr)
            return 1
        print(f"{LOCK}: ABI {fp.abi} holds")
        return 0
    except CrmgenError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
