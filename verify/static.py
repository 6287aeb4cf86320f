"""Static analysis of the flight code: cppcheck + MISRA C:2012 addon, clang-tidy, gcc -fanalyzer.

Three units are analysed: the generated code of the SIL's design for each back-end (build/verify/gen-fixed,
build/verify/gen-float32: the axis modules with the copy of the runtime they were generated with) and
c_runtime/ itself. Every finding is compared with verify/misra-deviations.txt; a finding no entry accounts
for fails the run (exit 1). A deviation that no longer matches anything is stale and fails the run too.

A silent analyser must not pass for a clean one, so findings are counted per tool: a positive control
(verify/canary/canary.c, one known defect per analyser: each must report its rule there) and the counts of
the last reviewed run (verify/static-counts.txt: a tool that reports nothing on a unit where it found
something before fails the run; update the file, with the reason in the commit, when a count changes on
purpose).

cppcheck's MISRA addon runs without --rule-texts: Debian ships the addon, not the (licensed) rule texts,
so findings carry the rule number only.
"""

from __future__ import annotations

import argparse
import fnmatch
import re
import subprocess
import sys
from dataclasses import dataclass
from pathlib import Path

from .common import DESIGN, NUMERICS, OUT, ROOT, VerifyError, codegen, need, rel

DEVIATIONS = ROOT / "verify" / "misra-deviations.txt"
COUNTS = ROOT / "verify" / "static-counts.txt"
CANARY = ROOT / "verify" / "canary"
# the rule each analyser must report on the positive control
CANARY_RULES = {"cppcheck": "misra-c2012-15.1", "clang-tidy": "readability-braces-around-statements",
                "gcc-analyzer": "-Wanalyzer-double-free"}
TOOLS = tuple(CANARY_RULES)
TIDY_CHECKS = ",".join([
    "-*", "bugprone-*", "cert-*", "clang-analyzer-*",
    "readability-braces-around-statements", "readability-else-after-return", "readability-misleading-indentation",
    "readability-redundant-*", "readability-non-const-parameter", "readability-inconsistent-declaration-parameter-name",
    "readability-isolate-declaration", "readability-avoid-const-params-in-decls", "readability-implicit-bool-conversion",
])
CFLAGS = ["-std=c99", "-Wall", "-Wextra", "-pedantic"]
_LINE = re.compile(r"^(?P<file>[^:\s][^:]*):(?P<line>\d+):(?P<col>\d+): (?:warning|error): (?P<msg>.*?)"
                   r"(?: \[(?P<rule>[^\]]+)\])?$")


@dataclass(frozen=True)
class Finding:
    tool: str        # cppcheck, clang-tidy, gcc-analyzer
    rule: str        # misra-c2012-15.5, bugprone-..., -Wanalyzer-...
    unit: str        # gen-fixed, gen-float32, c_runtime
    file: str        # file name within the unit
    line: int
    message: str
    source: str      # the source line, stripped

    def __str__(self) -> str:
        return f"{self.unit}/{self.file}:{self.line}: {self.tool} {self.rule}: {self.message} | {self.source}"


@dataclass
class Deviation:
    tool: str
    rule: str
    files: str       # glob on the file name
    pattern: str     # regex searched in the source line
    why: str
    lineno: int
    used: int = 0

    def matches(self, f: Finding) -> bool:
        return (self.tool == f.tool and self.rule == f.rule and fnmatch.fnmatch(f.file, self.files)
                and re.search(self.pattern, f.source) is not None)


def load_deviations(path: Path = DEVIATIONS) -> list[Deviation]:
    """``tool | rule | file glob | source-line regex | justification``, one per line; # comments.

    Raises VerifyError on a malformed line or an entry without a justification.
    """
    out = []
    for k, raw in enumerate(path.read_text().splitlines(), start=1):
        line = raw.strip()
        if not line or line.startswith("#"):
            continue
        parts = [p.strip() for p in line.split(" | ")]
        if len(parts) != 5 or not all(parts[:4]):
            raise VerifyError(f"{rel(path)}:{k}: expected 'tool | rule | files | pattern | justification'")
        if len(parts[4]) < 20:
            raise VerifyError(f"{rel(path)}:{k}: a deviation needs a justification, got {parts[4]!r}")
        re.compile(parts[3])
        out.append(Deviation(*parts, lineno=k))
    return out


def _source(path: Path, line: int) -> str:
    try:
        return path.read_text().splitlines()[line - 1].strip()
    except (OSError, IndexError):
        return ""


def _units(design: Path, out: Path) -> dict[str, Path]:
    units = {f"gen-{n}": codegen(n, design, out) for n in NUMERICS}
    units["c_runtime"] = ROOT / "c_runtime"
    return units


def _finding(tool: str, unit: str, udir: Path, file: str, line: int, rule: str, msg: str) -> Finding | None:
    p = Path(file)
    if not p.is_absolute():
        p = (udir / p) if (udir / p).exists() else (ROOT / p)
    try:
        p.resolve().relative_to(udir.resolve())
    except ValueError:
        return None     # a system header: not ours
    return Finding(tool, rule, unit, p.name, line, msg.strip(), _source(p, line))


def run_cppcheck(unit: str, udir: Path) -> list[Finding]:
    exe = need("cppcheck")
    # no --cppcheck-build-dir: its cache kept addon results (line numbers) of an older version of a header
    srcs = sorted(str(p) for p in udir.glob("*.c"))
    tmpl = "{file}\t{line}\t{id}\t{message}"
    cmd = [exe, "--addon=misra", "--enable=warning,style,performance,portability", "--std=c99", "--platform=unix32",
           "--inline-suppr", "-I", str(udir), "--suppress=missingIncludeSystem",
           "--error-exitcode=0", f"--template={tmpl}", "--quiet", *srcs]
    proc = subprocess.run(cmd, capture_output=True, text=True)
    if proc.returncode != 0:
        raise VerifyError(f"cppcheck failed on {unit} (exit {proc.returncode}): {proc.stderr.strip()[:300]}")
    found = set()
    for ln in proc.stderr.splitlines():
        parts = ln.split("\t")
        if len(parts) != 4 or not parts[1].isdigit():
            if "misra" in ln and "Traceback" in ln:
                raise VerifyError(f"cppcheck MISRA addon crashed on {unit}: {ln}")
            continue
        f = _finding("cppcheck", unit, udir, parts[0], int(parts[1]), parts[2], parts[3])
        if f is not None:
            found.add(f)
    if "Traceback" in proc.stderr or "Bailing out" in proc.stderr:
        raise VerifyError(f"cppcheck addon failed on {unit}: {proc.stderr.strip()[-300:]}")
    return sorted(found, key=lambda f: (f.file, f.line, f.rule))


def run_clang_tidy(unit: str, udir: Path) -> list[Finding]:
    exe = need("clang-tidy")
    found = set()
    for src in sorted(udir.glob("*.c")):
        cmd = [exe, "--quiet", f"--checks={TIDY_CHECKS}", f"--header-filter={re.escape(str(udir))}/.*",
               str(src), "--", *CFLAGS, "-I", str(udir)]
        proc = subprocess.run(cmd, capture_output=True, text=True)
        if proc.returncode != 0 and "error:" in proc.stdout + proc.stderr:
            raise VerifyError(f"clang-tidy failed on {rel(src)}: {(proc.stdout + proc.stderr).strip()[:300]}")
        for ln in proc.stdout.splitlines():
            m = _LINE.match(ln)
            if m and m.group("rule"):
                f = _finding("clang-tidy", unit, udir, m.group("file"), int(m.group("line")), m.group("rule"),
                             m.group("msg"))
                if f is not None:
                    found.add(f)
    return sorted(found, key=lambda f: (f.file, f.line, f.rule))


def run_gcc_analyzer(unit: str, udir: Path) -> list[Finding]:
    exe = need("gcc")
    found = set()
    for src in sorted(udir.glob("*.c")):
        cmd = [exe, *CFLAGS, "-O2", "-fanalyzer", "-fdiagnostics-plain-output", "-c", "-I", str(udir), str(src),
               "-o", "/dev/null"]
        proc = subprocess.run(cmd, capture_output=True, text=True)
        if proc.returncode != 0:
            raise VerifyError(f"gcc -fanalyzer failed on {rel(src)}: {proc.stderr.strip()[:300]}")
        for ln in proc.stderr.splitlines():
            m = _LINE.match(ln)
            if m:
                f = _finding("gcc-analyzer", unit, udir, m.group("file"), int(m.group("line")),
                             m.group("rule") or "warning", m.group("msg"))
                if f is not None:
                    found.add(f)
    return sorted(found, key=lambda f: (f.file, f.line, f.rule))


RUNNERS = {"cppcheck": run_cppcheck, "clang-tidy": run_clang_tidy, "gcc-analyzer": run_gcc_analyzer}


def load_counts(path: Path = COUNTS) -> dict[tuple[str, str], int]:
    """``tool unit count`` per line (# comments): the findings of the last reviewed run."""
    out = {}
    for k, raw in enumerate(path.read_text().splitlines(), start=1):
        line = raw.split("#", 1)[0].strip()
        if not line:
            continue
        parts = line.split()
        if len(parts) != 3 or parts[0] not in TOOLS or not parts[2].isdigit():
            raise VerifyError(f"{rel(path)}:{k}: expected 'tool unit count' with tool one of {', '.join(TOOLS)}")
        out[(parts[0], parts[1])] = int(parts[2])
    return out


@dataclass
class StaticResult:
    findings: list[Finding]
    unlisted: list[Finding]
    deviated: list[tuple[Finding, Deviation]]
    stale: list[Deviation]
    per_tool: dict[str, int]
    per_unit: dict[tuple[str, str], int]          # (tool, unit) -> findings
    silent: list[tuple[str, str, int]]             # (tool, unit, count before): reported nothing this time
    canary_missed: list[str]                       # tools that did not report their rule on the control

    @property
    def failed(self) -> bool:
        return bool(self.unlisted or self.stale or self.silent or self.canary_missed)


def run(design: Path = DESIGN, out: Path = OUT, deviations: Path = DEVIATIONS, counts: Path = COUNTS) -> StaticResult:
    devs = load_deviations(deviations)
    before = load_counts(counts)
    findings: list[Finding] = []
    units = _units(design, out)
    for unit, udir in units.items():
        for tool in TOOLS:
            findings += RUNNERS[tool](unit, udir)
    control = {tool: {f.rule for f in RUNNERS[tool]("canary", CANARY)} for tool in TOOLS}
    canary_missed = [t for t in TOOLS if CANARY_RULES[t] not in control[t]]
    per_unit = {(t, u): sum(1 for f in findings if f.tool == t and f.unit == u) for t in TOOLS for u in units}
    silent = [(t, u, n) for (t, u), n in sorted(before.items()) if n > 0 and per_unit.get((t, u), 0) == 0]
    unlisted, deviated = [], []
    for f in findings:
        d = next((d for d in devs if d.matches(f)), None)
        if d is None:
            unlisted.append(f)
        else:
            d.used += 1
            deviated.append((f, d))
    per_tool = {t: sum(1 for f in findings if f.tool == t) for t in TOOLS}
    return StaticResult(findings, unlisted, deviated, [d for d in devs if d.used == 0], per_tool, per_unit, silent,
                        canary_missed)


def report(r: StaticResult, path: Path) -> str:
    L = ["# Static analysis of the flight code", "",
         f"Units: generated code of {rel(DESIGN)} (fixed, float32) and c_runtime/. Tools: cppcheck "
         "(--enable=warning,style,performance,portability, MISRA C:2012 addon without rule texts: Debian does not "
         f"ship them, findings carry the rule number), clang-tidy ({TIDY_CHECKS}), gcc -fanalyzer.", "",
         "| tool | findings | deviated | unlisted |", "|---|---|---|---|"]
    for t, n in r.per_tool.items():
        dv = sum(1 for f, _ in r.deviated if f.tool == t)
        L.append(f"| {t} | {n} | {dv} | {n - dv} |")
    before = load_counts()
    L += ["", "Findings per tool and unit, against the last reviewed run (verify/static-counts.txt; a tool that "
          "reports nothing where it found something before fails):", "", "| tool | unit | findings | before |",
          "|---|---|---|---|"]
    for (t, u), n in sorted(r.per_unit.items()):
        flag = " **SILENT**" if (t, u, before.get((t, u), 0)) in r.silent else ""
        L.append(f"| {t} | {u} | {n}{flag} | {before.get((t, u), '-')} |")
    L += ["", "Positive control (verify/canary/canary.c): " + ", ".join(
        f"{t} {CANARY_RULES[t]} {'MISSED' if t in r.canary_missed else 'reported'}" for t in TOOLS)]
    L += ["", f"## Unlisted findings ({len(r.unlisted)})", ""] + [f"- `{f}`" for f in r.unlisted]
    by_dev: dict[int, list[Finding]] = {}
    devs = {}
    for f, d in r.deviated:
        by_dev.setdefault(d.lineno, []).append(f)
        devs[d.lineno] = d
    L += ["", "## Deviations in use", ""]
    for k in sorted(by_dev):
        d = devs[k]
        L.append(f"- {d.tool} {d.rule} ({d.files}, `{d.pattern}`): {len(by_dev[k])} finding(s). {d.why}")
    if r.stale:
        L += ["", "## Stale deviations (match nothing: remove them; the run fails until then)", ""]
        L += [f"- line {d.lineno}: {d.tool} {d.rule} {d.files} `{d.pattern}`" for d in r.stale]
    text = "\n".join(L) + "\n"
    path.write_text(text)
    return text


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m verify.static", description=__doc__.splitlines()[0])
    ap.parse_args(argv)
    try:
        r = run()
    except VerifyError as exc:
        print(f"verify.static: {exc}", file=sys.stderr)
        return 2
    path = OUT / "static.md"
    report(r, path)
    print(f"static analysis: {len(r.findings)} findings ({', '.join(f'{t} {n}' for t, n in r.per_tool.items())}), "
          f"{len(r.deviated)} deviated, {len(r.unlisted)} unlisted, {len(r.stale)} stale deviation(s); "
          f"report {rel(path)}")
    for f in r.unlisted:
        print(f"  UNLISTED {f}")
    for d in r.stale:
        print(f"  STALE deviation {rel(DEVIATIONS)}:{d.lineno}: {d.tool} {d.rule} {d.files} {d.pattern}")
    for t, u, n in r.silent:
        print(f"  SILENT {t} on {u}: no finding where the last reviewed run had {n} ({rel(COUNTS)})")
    for t in r.canary_missed:
        print(f"  CONTROL {t} did not report {CANARY_RULES[t]} on {rel(CANARY)}/canary.c: is it running?")
    return 1 if r.failed else 0


if __name__ == "__main__":
    sys.exit(main())
