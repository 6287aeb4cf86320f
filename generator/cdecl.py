"""Constants and declarations read from the project's C headers, so that Python never repeats them.

A header is read by the C compiler itself (``gcc -E``), so that ``#include``, ``#if`` and ``#error`` mean what
they mean in the build:

* :func:`macros`: the object-like macros defined when the preprocessor is done, whose value is an integer
  constant expression (``0x01u``, ``(-4)``, ``(1u << 3)``, other macros), evaluated to Python ints;
* :func:`enums`: the enumeration constants the header declares, with their values;
* :func:`cdef`: the header's typedefs, function prototypes, enums and extern objects as text cffi's
  ``FFI.cdef`` accepts: only the text of the project's own headers is kept (the preprocessor's line markers
  say where each line came from; cffi knows the standard types), parsed with pycparser and printed again
  with every array length evaluated to a number. A ``static inline`` function becomes a prototype (callable
  through cffi's API mode) or, with ``inline=False``, nothing (ABI mode: not in the library's symbols).

A header is preprocessed once per process (one ``gcc -E -dD`` gives the text and the macros) however many
callers ask, and again only when a file the preprocessor read has changed (its bytes' digest).
"""

from __future__ import annotations

import ast
import functools
import hashlib
import re
import shutil
import subprocess
import tempfile
from dataclasses import dataclass
from pathlib import Path

from .errors import CrmgenError

CC = "gcc"
# Standard types a project header may use without declaring them: cffi knows them natively, pycparser only
# needs to know that they name types.
_STD_TYPES = ("int8_t", "int16_t", "int32_t", "int64_t", "uint8_t", "uint16_t", "uint32_t", "uint64_t",
              "intptr_t", "uintptr_t", "intmax_t", "uintmax_t", "size_t", "ptrdiff_t", "wchar_t", "bool")
_PRELUDE = "".join(f"typedef int {t};\n" for t in _STD_TYPES)
_LINEMARK = re.compile(r'^# (\d+) "((?:[^"\\]|\\.)*)"')
_INT = re.compile(r"\b(0[xX][0-9A-Fa-f]+|0[0-7]*|[1-9][0-9]*)([uU]?[lL]{0,2}|[lL]{1,2}[uU])(?![\w.])")


class CdeclError(CrmgenError, RuntimeError):
    """A header could not be read: no compiler, a preprocessor error, or a declaration cffi cannot take."""


@dataclass(frozen=True, eq=False)
class _Pre:
    """One reading of a header by the preprocessor (``gcc -E -dD``: the text and the macro definitions in one
    run), and the digests of the files it read. Compared by identity: a new reading is a new
    key of the caches below."""
    header: str
    text: str
    raw: dict[str, str]
    stamps: tuple[tuple[str, bytes], ...]


def _args(include) -> list[str]:
    out = ["-std=c99"]
    for d in include:
        out += ["-I", str(d)]
    return out


def _run(cmd: list[str], header: Path) -> str:
    if shutil.which(cmd[0]) is None:
        raise CdeclError(f"{cmd[0]}: C compiler not found (needed to read {header})")
    res = subprocess.run(cmd, capture_output=True, text=True)
    if res.returncode != 0:
        first = next((ln for ln in res.stderr.splitlines() if "error" in ln), res.stderr.strip()[:300])
        raise CdeclError(f"{header}: the preprocessor refused it: {first}")
    return res.stdout


def _stamp(path: str) -> bytes:
    """The digest of a file's bytes (empty if it is gone): a time stamp could not tell two writes within its
    resolution apart."""
    try:
        return hashlib.sha256(Path(path).read_bytes()).digest()
    except OSError:
        return b""


_READ: dict[tuple, _Pre] = {}


def _pre(header, include=()) -> _Pre:
    """The header preprocessed, once per process unless a file it read has changed since."""
    header = Path(header).resolve()
    if not header.is_file():
        raise CdeclError(f"{header}: no such header")
    include = tuple(str(Path(d).resolve()) for d in include)
    k = (str(header), include)
    hit = _READ.get(k)
    if hit is not None and all(_stamp(p) == st for p, st in hit.stamps):
        return hit
    with tempfile.TemporaryDirectory() as tmp:
        dep = Path(tmp) / "h.d"
        text = _run([CC, *_args(include), "-E", "-dD", "-MD", "-MF", str(dep), str(header)], header)
        deps = dep.read_text().replace("\\\n", " ").split()[1:]
    raw: dict[str, str] = {}
    for line in text.splitlines():
        if line.startswith("#define "):
            m = re.match(r"#define ([A-Za-z_]\w*) (.*)$", line)
            if m:
                raw[m.group(1)] = m.group(2)
        elif line.startswith("#undef "):
            raw.pop(line.split()[1], None)
    pre = _Pre(str(header), text, raw, tuple((str(Path(d).resolve()), _stamp(d)) for d in deps))
    _READ[k] = pre
    return pre


# ---- macros ------------------------------------------------------------------------------------------------

def _c_to_py(expr: str) -> str:
    def lit(m):
        digits = m.group(1)
        if len(digits) > 1 and digits[0] == "0" and digits[1] not in "xX":
            return "0o" + digits[1:]
        return digits
    return _INT.sub(lit, expr)


def _cdiv(a: int, b: int) -> int:
    """C's integer division: truncated toward zero."""
    q = abs(a) // abs(b)
    return q if (a >= 0) == (b >= 0) else -q


_BIN = {ast.Add: lambda a, b: a + b, ast.Sub: lambda a, b: a - b, ast.Mult: lambda a, b: a * b,
        ast.Div: _cdiv, ast.Mod: lambda a, b: a - _cdiv(a, b) * b, ast.LShift: lambda a, b: a << b,
        ast.RShift: lambda a, b: a >> b, ast.BitOr: lambda a, b: a | b, ast.BitAnd: lambda a, b: a & b,
        ast.BitXor: lambda a, b: a ^ b}
_C_BIN = {"+": ast.Add, "-": ast.Sub, "*": ast.Mult, "/": ast.Div, "%": ast.Mod, "<<": ast.LShift,
          ">>": ast.RShift, "|": ast.BitOr, "&": ast.BitAnd, "^": ast.BitXor}
_UN = {ast.USub: lambda a: -a, ast.UAdd: lambda a: a, ast.Invert: lambda a: ~a}


def _eval(expr: str, raw: dict[str, str], seen: tuple[str, ...] = ()) -> int | None:
    """Value of an integer constant expression of C (macros expanded from ``raw``), None if it is not one:
    numbers (suffixes u, l), other macros, + - * / % << >> & | ^ ~ and parentheses."""
    try:
        tree = ast.parse(_c_to_py(expr.strip()), mode="eval")
    except SyntaxError:
        return None

    def ev(n):
        if isinstance(n, ast.Constant) and type(n.value) is int:
            return n.value
        if isinstance(n, ast.Name) and n.id in raw and n.id not in seen:
            v = _eval(raw[n.id], raw, seen + (n.id,))
            if v is None:
                raise ValueError(n.id)
            return v
        if isinstance(n, ast.BinOp) and type(n.op) in _BIN:
            return _BIN[type(n.op)](ev(n.left), ev(n.right))
        if isinstance(n, ast.UnaryOp) and type(n.op) in _UN:
            return _UN[type(n.op)](ev(n.operand))
        raise ValueError(ast.dump(n))

    try:
        return ev(tree.body)
    except (ValueError, ArithmeticError):
        return None


@functools.lru_cache(maxsize=None)
def _macros(pre: _Pre) -> dict[str, int]:
    out = {}
    for name, val in pre.raw.items():
        v = _eval(val, pre.raw)
        if v is not None:
            out[name] = v
    return out


def macros(header, prefixes: tuple[str, ...] | str, include=()) -> dict[str, int]:
    """Integer-valued object-like macros of ``header`` whose names start with one of ``prefixes``.

    Raises
    ------
    CdeclError
        No compiler, a preprocessor error, or no integer macro with any of the prefixes.
    """
    prefixes = (prefixes,) if isinstance(prefixes, str) else tuple(prefixes)
    got = {k: v for k, v in _macros(_pre(header, include)).items() if k.startswith(prefixes)}
    if not got:
        raise CdeclError(f"{header}: no integer macro named {' or '.join(p + '*' for p in prefixes)}")
    return dict(sorted(got.items(), key=lambda kv: (kv[1], kv[0])))


def macro(header, name: str, include=()) -> int:
    """One integer macro of ``header`` (CdeclError naming the header and the macro if it has none)."""
    pre = _pre(header, include)
    got, raw = _macros(pre), pre.raw
    if name not in got:
        if name in raw:
            raise CdeclError(f"{header}: {name} is `{raw[name]}`, not an integer constant expression (a number, "
                             "macros, + - * / % << >> & | ^ ~)")
        raise CdeclError(f"{header}: no integer macro {name}")
    return got[name]


# ---- declarations ------------------------------------------------------------------------------------------

def _under(path: str, dirs: tuple[str, ...]) -> bool:
    return any(path == d or path.startswith(d.rstrip("/") + "/") for d in dirs)


def _own_text(pre: str, own: tuple[str, ...]) -> str:
    """The lines of ``gcc -E`` output that come from files under the ``own`` directories (line count kept)."""
    out = []
    keep = False
    for line in pre.splitlines():
        m = _LINEMARK.match(line)
        if m:
            path = str(Path(m.group(2)).resolve()) if not m.group(2).startswith("<") else ""
            keep = _under(path, own)
            out.append(f'# {m.group(1)} "{path}"' if keep else "")
            continue
        out.append(line if keep and not line.startswith(("#define ", "#undef ")) else "")
    return "\n".join(out) + "\n"


class _Printer:
    """pycparser AST -> cffi cdef text, array lengths evaluated, inline bodies dropped."""

    def __init__(self, consts: dict[str, int], inline: bool, where: str):
        from pycparser import c_ast, c_generator

        self.c_ast = c_ast
        self.gen = c_generator.CGenerator()
        self.consts = consts
        self.inline = inline
        self.where = where

    def value(self, node) -> int:
        c = self.c_ast
        if isinstance(node, c.Constant) and node.type in ("int", "unsigned int", "long int", "unsigned long int",
                                                           "long long int", "unsigned long long int", "char"):
            v = _eval(node.value, {})
            if v is not None:
                return v
        if isinstance(node, c.ID) and node.name in self.consts:
            return self.consts[node.name]
        if isinstance(node, c.UnaryOp) and node.op in ("-", "+", "~"):
            return _UN[{"-": ast.USub, "+": ast.UAdd, "~": ast.Invert}[node.op]](self.value(node.expr))
        if isinstance(node, c.Cast):
            return self.value(node.expr)
        if isinstance(node, c.BinaryOp) and node.op in _C_BIN:
            try:
                return _BIN[_C_BIN[node.op]](self.value(node.left), self.value(node.right))
            except ArithmeticError:
                pass
        raise CdeclError(f"{self.where}: not an integer constant: {self.gen.visit(node)}")

    def fold(self, node) -> None:
        """Replace every array length under ``node`` by its value; note enum values."""
        c = self.c_ast
        for _, child in node.children():
            self.fold(child)
        if isinstance(node, c.ArrayDecl) and node.dim is not None:
            node.dim = c.Constant("int", str(self.value(node.dim)))
        if isinstance(node, c.Enum) and node.values is not None:
            nxt = 0
            for e in node.values.enumerators:
                nxt = self.value(e.value) if e.value is not None else nxt
                self.consts[e.name] = nxt
                e.value = c.Constant("int", str(nxt))
                nxt += 1

    def decl(self, ext) -> str | None:
        c = self.c_ast
        if isinstance(ext, c.FuncDef):
            if not self.inline:
                self.fold(ext.decl)
                return None
            ext = ext.decl
        if isinstance(ext, c.Pragma):
            return None
        self.fold(ext)
        if isinstance(ext, c.Decl):
            ext.storage = [s for s in ext.storage if s != "static"]
            ext.funcspec = [f for f in ext.funcspec if f != "inline"]
            if isinstance(ext.type, c.FuncDecl) and "extern" in ext.storage:
                ext.storage.remove("extern")
        return self.gen.visit(ext) + ";"


def _parse(text: str, where: str):
    from pycparser import c_parser

    ParseError = getattr(c_parser, "ParseError", None)      # pycparser 3
    if ParseError is None:
        from pycparser import plyparser                       # pycparser 2

        ParseError = plyparser.ParseError
    try:
        return c_parser.CParser().parse(_PRELUDE + text, filename=where)
    except ParseError as exc:
        raise CdeclError(f"{where}: pycparser cannot read a declaration: {exc}") from None


@functools.lru_cache(maxsize=None)
def _cdef(pre: _Pre, own: tuple[str, ...], emit: tuple[str, ...],
          inline: bool) -> tuple[str, tuple[tuple[str, int], ...]]:
    header = Path(pre.header)
    text = _own_text(pre.text, own)
    ast_ = _parse(text, str(header))
    printer = _Printer({}, inline, str(header))
    lines = []
    for ext in ast_.ext[len(_STD_TYPES):]:
        s = printer.decl(ext)
        if s is not None and _under(str(ext.coord.file) if ext.coord else "", emit):
            lines.append(s)
    return "\n".join(lines) + "\n", tuple(sorted(printer.consts.items()))


def _own(header: Path, include) -> tuple[str, ...]:
    """The directories whose headers' text is read: the header's own and ``include``."""
    return tuple(str(Path(d).resolve()) for d in (header.parent, *include))


def cdef(header, include=(), emit=None, inline: bool = False) -> str:
    """cffi declarations of ``header`` and of the project headers it includes.

    The text of the headers under the header's directory and ``include`` is read; anything else the
    preprocessor reads (the C library's headers) is left to cffi, which knows its types.
    ``emit``: the directories, or single headers, whose declarations are printed (default: those read), e.g.
    a generated header's own without the runtime's it uses, or one runtime header without the common one it
    includes.
    ``inline``: True prints each ``static inline`` function as a prototype (cffi API mode: the compiled
    module calls it); False drops it (ABI mode: a shared library exports no inline function).
    """
    header = Path(header).resolve()
    own_ = _own(header, include)
    emit_ = own_ if emit is None else tuple(str(Path(d).resolve()) for d in emit)
    return _cdef(_pre(header, include), own_, emit_, inline)[0]


def enums(header, prefixes: tuple[str, ...] | str, include=()) -> dict[str, int]:
    """Enumeration constants declared in the project headers read by ``header``, by prefix, in value order."""
    prefixes = (prefixes,) if isinstance(prefixes, str) else tuple(prefixes)
    header = Path(header).resolve()
    own_ = _own(header, include)
    consts = _cdef(_pre(header, include), own_, own_, False)[1]
    got = {k: v for k, v in consts if k.startswith(prefixes)}
    if not got:
        raise CdeclError(f"{header}: no enumeration constant named {' or '.join(p + '*' for p in prefixes)}")
    return dict(sorted(got.items(), key=lambda kv: (kv[1], kv[0])))


def names(header, prefix: str, count: str | None = None, include=()) -> tuple[str, ...]:
    """The suffixes of an enumeration ``PREFIX_<NAME> = 0, 1, ...`` in lower case, in value order: the names
    of a list C indexes (``FCU_SIG_P, FCU_SIG_Q, ...`` -> ``("p", "q", ...)``). ``count``: the enumerator
    that counts them (``FCU_N_SIG``), left out and checked against the list's length."""
    got = enums(header, prefix, include=include)
    vals = list(got.values())
    if vals != list(range(len(vals))):
        raise CdeclError(f"{header}: {prefix}* are not 0, 1, ... in order ({got})")
    out = tuple(k[len(prefix):].lower() for k in got)
    if count is not None:
        n = enums(header, count, include=include).get(count)
        if n != len(out):
            raise CdeclError(f"{header}: {count} = {n}, but {len(out)} {prefix}* constants")
    return out
