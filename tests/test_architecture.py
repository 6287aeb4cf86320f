"""The rules between the stages (docs/architecture.md), each checked on the code itself: the runtime knows no
vehicle, templates compute nothing, the plant never imports the synthesis, the controller reads no clock, bus or
parameter, every consumer takes axis order and roles from the manifest's one reader."""

from __future__ import annotations

import ast
import dataclasses
import re
import shutil
import subprocess
import sys
import tomllib
from pathlib import Path

import jinja2
import numpy as np
import pytest
from jinja2 import nodes

from codegen_harness import ROOT, linearized_design, write
from generator import contract
from generator.codegen import emit_c
from generator.codegen.generate import generate
import tools

RUNTIME = ROOT / "c_runtime"
# The controller's templates and the SIL adapter's (the FCU's axes, the campaign's batch step).
TEMPLATES = sorted((ROOT / "templates").glob("*.j2")) + sorted((ROOT / "sil" / "fcu").glob("*.j2")) + \
    sorted((ROOT / "sil" / "campaign").glob("*.j2"))


# -- the runtime knows no vehicle ------------------------------------------------------------------------------

def _vehicle_words() -> set[str]:
    """Every name a design file gives: vehicle, axes, prefixes, signals (three letters or more, so that 'p' or 'q'
    are not mistaken for a vehicle), and the words of the GHV that a runtime has no business knowing."""
    words = {"ghv", "hypersonic", "mach", "scramjet"}
    for f in (ROOT / "vehicles").glob("*.toml"):
        doc = tomllib.loads(f.read_text())
        if "vehicle" in doc:
            words.add(doc["vehicle"])
        for axis, ax in doc.get("axes", {}).items():
            words.add(axis)
            if "prefix" in ax:
                words.add(ax["prefix"])
            for key in ("states", "inputs", "outputs", "regulated"):
                words |= {s["name"] for s in ax.get(key, [])}
    return {w.lower() for w in words if len(w) >= 3}


def test_runtime_sources_name_no_vehicle_axis_or_signal():
    words = _vehicle_words()
    assert {"ghv_m6_80kft", "longitudinal", "lateral", "elevator", "aileron", "rudder", "alpha"} <= words
    pattern = re.compile(r"\b(" + "|".join(sorted(map(re.escape, words))) + r")\b", re.IGNORECASE)
    hits = [f"{f.name}:{n}: {m.group(0)}" for f in sorted(RUNTIME.iterdir())
            for n, line in enumerate(f.read_text().splitlines(), 1) for m in pattern.finditer(line)]
    assert not hits, "the C runtime names a vehicle, axis or signal: " + ", ".join(hits)


def test_runtime_includes_only_the_c_standard_library_and_itself():
    own = {f'"{f.name}"' for f in RUNTIME.glob("*.h")}
    assert {'"crm_runtime.h"', '"crm_runtime_float32.h"', '"crm_runtime_fixed.h"'} <= own
    for f in sorted(RUNTIME.iterdir()):
        for inc in re.findall(r'^\s*#\s*include\s+([<"][^>"]+[>"])', f.read_text(), re.MULTILINE):
            assert inc in own | {"<stdbool.h>", "<stdint.h>", "<stddef.h>", "<string.h>", "<math.h>"}, (f.name, inc)


def _float_words(path: Path) -> list[str]:
    """The float and double type names in a C file's code (comments and string literals left out)."""
    code = re.sub(r'/\*.*?\*/|//[^\n]*|"(?:[^"\\\n]|\\.)*"', " ", path.read_text(), flags=re.S)
    return [f"{path.name}:{code[:m.start()].count(chr(10)) + 1}: {m.group(0)}"
            for m in re.finditer(r"\b(float|double|INFINITY|NAN)\b", code)]


def test_the_common_runtime_header_and_the_fixed_point_runtime_use_no_float():
    """An image of the fixed-point back-end for a core without an FPU must hold no float code: its part of the
    runtime and the header both back-ends share declare and compute in integers only."""
    files = [RUNTIME / "crm_runtime.h", *sorted(RUNTIME.glob("crm_runtime_fixed.*"))]
    assert len(files) == 3
    hits = [h for f in files for h in _float_words(f)]
    assert not hits, "float in the fixed-point back-end's runtime: " + ", ".join(hits)


def test_the_float_check_sees_a_float_in_code_and_not_in_a_comment(tmp_path):
    assert _float_words(RUNTIME / "crm_runtime_float32.h")          # the float32 part is all float
    f = tmp_path / "x.c"
    f.write_text('/* float in a comment */\nconst char *s = "double";\nstatic double d;\n')
    assert _float_words(f) == ["x.c:3: double"]


# -- templates compute nothing ---------------------------------------------------------------------------------

ARITHMETIC_FILTERS = {"abs", "float", "int", "round", "sum", "max", "min", "sort", "unique", "reverse"}


def _arithmetic_in(template: Path) -> list[str]:
    tree = jinja2.Environment().parse(template.read_text())
    found = [f"line {n.lineno}: {type(n).__name__}" for n in tree.find_all((nodes.BinExpr, nodes.Neg, nodes.Pos))]
    found += [f"line {n.lineno}: filter {n.name}" for n in tree.find_all(nodes.Filter)
              if n.name in ARITHMETIC_FILTERS]
    return found


@pytest.mark.parametrize("template", TEMPLATES, ids=lambda p: str(p.relative_to(ROOT)))
def test_template_contains_no_arithmetic(template):
    found = _arithmetic_in(template)
    assert not found, f"{template.relative_to(ROOT)} computes (the generator must hand it the number): {found}"


def test_arithmetic_check_sees_operators_and_numeric_filters(tmp_path):
    t = tmp_path / "t.j2"
    t.write_text("Q{{ 31 - f }}.{{ f }} {{ -x }} {{ xs | sum }} {{ n * 2 }} {{ a ~ b }} {{ xs | join(', ') }}")
    kinds = [s.split(": ")[1] for s in _arithmetic_in(t)]
    assert sorted(kinds) == ["Mul", "Neg", "Sub", "filter sum"]    # string concatenation and join are printing


# Templates decide nothing: the controller's templates and the SIL adapter's (TEMPLATES) take no decision either.
# The rule, on the Jinja2 syntax tree (docs/architecture.md, "Templates compute nothing"): a lookup is a context
# name, or an attribute or item of one (``dims.NU``, ``ij[0]``); then
# - an ``{% if %}`` / ``{% elif %}`` test, and the test of an inline ``a if t else b``, is a lookup or ``not`` of one;
# - no comparison, ``and``/``or``, ``is`` test, filter (``{% filter %}`` blocks included) or slice anywhere;
# - ``{% for %}`` iterates over a lookup, without an inline ``if``;
# - ``{% set %}`` and ``{% with %}`` only name a lookup (no computed value, no ``{% set x %}...{% endset %}``);
# - a call is only of a macro (defined in the template or imported), without arguments (no ``range(n)``,
#   no method such as ``.format()`` or ``.join()``, no ``{% call %}`` block);
# - of the loop variable only ``loop.index0`` and ``loop.index`` are read (no ``loop.first``/``loop.last`` to place
#   separators, no ``loop.length``, ``loop.cycle``, ...).
LOOP_ATTRIBUTES_READ = {"index0", "index"}


def _is_lookup(node: nodes.Node) -> bool:
    while isinstance(node, (nodes.Getattr, nodes.Getitem)):
        if isinstance(node, nodes.Getitem) and isinstance(node.arg, nodes.Slice):
            return False
        node = node.node
    return isinstance(node, nodes.Name) and node.name != "loop"


def _decisions_in(source: str) -> list[str]:
    """Where a template decides or computes beyond placing a string or iterating a list: 'line N: what'."""
    tree = jinja2.Environment().parse(source)
    found = []

    def at(n: nodes.Node, what: str) -> None:
        found.append(f"line {n.lineno}: {what}")

    def plain_test(n: nodes.Node) -> bool:
        return _is_lookup(n.node if isinstance(n, nodes.Not) else n)

    macros = {m.name for m in tree.find_all(nodes.Macro)}
    modules = {i.target for i in tree.find_all(nodes.Import)}
    macros |= {(name if isinstance(name, str) else name[-1]) for i in tree.find_all(nodes.FromImport)
               for name in i.names}
    for n in tree.find_all(nodes.If):
        if not plain_test(n.test):
            at(n, "if on a computed condition")
    for n in tree.find_all(nodes.CondExpr):
        if not plain_test(n.test):
            at(n, "inline if on a computed condition")
    for kind, what in ((nodes.Compare, "comparison"), (nodes.And, "and"), (nodes.Or, "or"), (nodes.Test, "is test"),
                       (nodes.Filter, "filter"), (nodes.FilterBlock, "filter block"), (nodes.Slice, "slice"),
                       (nodes.AssignBlock, "set block"), (nodes.CallBlock, "call block")):
        for n in tree.find_all(kind):
            at(n, what + (f" {n.name}" if isinstance(n, (nodes.Filter, nodes.Test)) else ""))
    for n in tree.find_all(nodes.For):
        if not _is_lookup(n.iter):
            at(n, "for over a computed sequence")
        if n.test is not None:
            at(n, "for with an inline if")
    for n in tree.find_all(nodes.Assign):
        if not _is_lookup(n.node):
            at(n, "set of a computed value")
    for n in tree.find_all(nodes.With):
        if not all(_is_lookup(v) for v in n.values):
            at(n, "with of a computed value")
    for n in tree.find_all(nodes.Call):
        f = n.node
        is_macro = (isinstance(f, nodes.Name) and f.name in macros) or (
            isinstance(f, nodes.Getattr) and isinstance(f.node, nodes.Name) and f.node.name in modules)
        if not is_macro or n.args or n.kwargs or n.dyn_args or n.dyn_kwargs:
            at(n, "call")
    for n in tree.find_all(nodes.Getattr):
        if isinstance(n.node, nodes.Name) and n.node.name == "loop" and n.attr not in LOOP_ATTRIBUTES_READ:
            at(n, f"loop.{n.attr}")
    return sorted(found, key=lambda f: int(f.split(":")[0].split()[1]))


@pytest.mark.parametrize("template", TEMPLATES, ids=lambda p: str(p.relative_to(ROOT)))
def test_template_takes_no_decision(template):
    found = _decisions_in(template.read_text())
    assert not found, (f"{template.relative_to(ROOT)} decides or computes (hand it the string from "
                       f"generator/codegen/emit_c.py or sil/build.py, or a per-back-end partial from render.py): "
                       f"{found}")


@pytest.mark.parametrize("source, what", [
    ('{% if numeric == "fixed" %}a{% endif %}', "comparison"),
    ('{% if numeric == "fixed" %}a{% endif %}', "if on a computed condition"),
    ("{% if t.shift > 0 %}a{% endif %}", "if on a computed condition"),
    ("{% if x is defined %}a{% endif %}", "is test defined"),
    ("{% if not (a or b) %}a{% endif %}", "if on a computed condition"),
    ("{% if a and b %}a{% endif %}", "and"),
    ("{% if xs | length %}a{% endif %}", "filter length"),
    ("{% if f() %}a{% endif %}", "call"),
    ("{% if 1 %}a{% endif %}", "if on a computed condition"),
    ("{% for x in xs %}{% if not loop.first %} + {% endif %}{{ x }}{% endfor %}", "loop.first"),
    ("{% for x in xs %}{{ x }}{{ ', ' if not loop.last }}{% endfor %}", "loop.last"),
    ("{% for x in xs %}{{ x }}{{ loop.cycle('a', 'b') }}{% endfor %}", "loop.cycle"),
    ("{% for x in xs %}{{ loop.length }}{% endfor %}", "loop.length"),
    ("{{ a if b > 0 else c }}", "inline if on a computed condition"),
    ("{% for j in range(dims.NU) %}s[{{ j }}]{% endfor %}", "for over a computed sequence"),
    ("{% for j in range(dims.NU) %}s[{{ j }}]{% endfor %}", "call"),
    ("{% for x in xs[1:] %}{{ x }}{% endfor %}", "slice"),
    ("{% for x in xs if x.on %}{{ x }}{% endfor %}", "for with an inline if"),
    ("{% set n = dims.NU ~ 'u' %}{{ n }}", "set of a computed value"),
    ("{% set n = 3 %}{{ n }}", "set of a computed value"),
    ("{% set t %}{{ a }}{% endset %}{{ t }}", "set block"),
    ('{% with part = "init" %}{{ part }}{% endwith %}', "with of a computed value"),
    ("{{ xs | join(', ') }}", "filter join"),
    ("{{ x | round(3) }}", "filter round"),
    ('{{ "%.9g" | format(v) }}', "filter format"),
    ("{% filter indent(4) %}{{ a }}{% endfilter %}", "filter block"),
    ("{{ ', '.join(xs) }}", "call"),
    ("{% macro m(a) %}{{ a }}{% endmacro %}{{ m(x) }}", "call"),
    ("{% macro m() %}{{ caller() }}{% endmacro %}{% call m() %}x{% endcall %}", "call block"),
])
def test_decision_check_catches_each_forbidden_form(source, what):
    assert what in [f.split(": ", 1)[1] for f in _decisions_in(source)]


def test_decision_check_lets_templates_place_strings_and_iterate_lists():
    source = ('{% import backend_header as backend with context %}{% from "p.j2" import note %}'
              '{% macro m() %}{{ prefix }}{% endmacro %}{% set p = api.y %}{% with q = dims.NU %}{% endwith %}'
              '{{ backend.units() }}{{ note() }}{{ m() }}{% if settings.gamma_diag %}x{% elif not flag %}y{% endif %}'
              '{% for ij in theta_index %}t[{{ ij[0] }}][{{ ij[1] }}] {{ loop.index0 }} {{ a ~ b }}{% endfor %}'
              '{% include "controller_api_init.c.j2" %}')
    assert _decisions_in(source) == []


# -- the IR is data, the emit stage prints C -------------------------------------------------------------------

# C spellings that must not be found in any string of the IR: a state or pointer access, an indexed operand, an
# operator between spaces, a float literal with its f suffix, an integer-constant macro, a cast, a runtime call.
C_SYNTAX = re.compile(r"->|\w\[\d+\]| [-+*/] |(?<![\w.])\d+(\.\d*)?([eE][-+]?\d+)?f\b|INT64_C|\(u?int\d+_t\)"
                      r"|\bcrm_\w+\(|;")
IR_LEAVES = (str, int, float, bool, type(None))


def _c_in_ir(value, path: str = "ir") -> list[str]:
    """Where the IR holds C: a string with C syntax, or a value that is not plain data (numbers, names, lists,
    dicts, tuples and dataclasses of them)."""
    if isinstance(value, str):
        return [f"{path}: {value[:60]!r}"] if C_SYNTAX.search(value) else []
    if isinstance(value, IR_LEAVES):
        return []
    if isinstance(value, dict):
        return [f for k, v in value.items() for f in _c_in_ir(v, f"{path}.{k}")]
    if isinstance(value, (list, tuple)):
        return [f for i, v in enumerate(value) for f in _c_in_ir(v, f"{path}[{i}]")]
    if dataclasses.is_dataclass(value) and not isinstance(value, type):
        return [f for fl in dataclasses.fields(value) for f in _c_in_ir(getattr(value, fl.name), f"{path}.{fl.name}")]
    return [f"{path}: not plain data ({type(value).__name__})"]


@pytest.mark.parametrize("numeric", ["float32", "fixed"])
def test_ir_holds_data_and_no_c(numeric):
    gen = generate(linearized_design(), numeric=numeric)
    found = [f for r in gen.axes for f in _c_in_ir(r.ir, f"{r.name}")]
    assert found == [], "the IR holds C (print it in generator/codegen/emit_c.py): " + "; ".join(found[:5])
    # and the emit stage is what makes C of it: the rows it prints are C expressions of the IR's operands
    rows = emit_c.context(gen.axes[0].ir)["crm_rows"]
    assert rows and all("ctl->xc[" in r for r in rows)


def test_ir_check_sees_each_c_spelling():
    @dataclasses.dataclass
    class Row:
        terms: list

    ir = {"ok": ["lateral", "deg*s", "GHV (Mach 6)", "vehicles/ghv_m6_80kft.toml", ("xc", 3), 1.5, 7, None],
          "a": "ctl->xc[0]", "b": "dy[1]", "c": "0.5f", "d": "x * y", "e": "INT64_C(4)", "f": "(int64_t)v",
          "g": "crm_rshift_rnd64(a, 3u)", "h": Row(terms=[(2, "xn[0]")]), "i": np.float32(1.0), "j": "1e-05f"}
    found = sorted(f.split(":")[0] for f in _c_in_ir(ir))
    assert found == ["ir.a", "ir.b", "ir.c", "ir.d", "ir.e", "ir.f", "ir.g", "ir.h.terms[0][1]", "ir.i", "ir.j"]


# -- the plant never imports the synthesis ---------------------------------------------------------------------

# What the plant may take from the generator: its errors, the design-file schema it writes (crmgen linearize),
# the reader of C headers (its kernel's cffi declarations come from kernel.h), and where its data and cache
# folders are (generator/resources.py: the bundled base design, the kernel's cache).
PLANT_MAY_IMPORT = {"generator.errors", "generator.model", "generator.tomlio", "generator.cdecl",
                    "generator.resources"}


def _generator_imports(path: Path) -> set[str]:
    out = set()
    for n in ast.walk(ast.parse(path.read_text(), filename=str(path))):
        if isinstance(n, ast.Import):
            out |= {a.name for a in n.names if a.name.split(".")[0] == "generator"}
        elif isinstance(n, ast.ImportFrom) and n.level == 0 and n.module.split(".")[0] == "generator":
            out |= {f"{n.module}.{a.name}" if n.module == "generator" else n.module for a in n.names}
    return out


def test_plant_imports_nothing_of_the_generator_but_its_errors_and_design_file_schema():
    bad = {f"{f.relative_to(ROOT)}: {m}" for f in sorted((ROOT / "sil" / "plant").rglob("*.py"))
           for m in _generator_imports(f) if m not in PLANT_MAY_IMPORT}
    assert not bad, f"the plant reaches into the synthesis: {sorted(bad)}"


def test_importing_the_plant_loads_no_synthesis_module():
    code = ("import sys, sil.plant, sil.plant.cli, sil.plant.linearize; "
            "print(' '.join(sorted(m for m in sys.modules if m.split('.')[0] in "
            "('generator', 'cvxpy', 'control', 'slycot', 'clarabel'))))")
    out = subprocess.run([sys.executable, "-c", code], cwd=ROOT, check=True, capture_output=True, text=True)
    loaded = set(out.stdout.split())
    assert loaded <= PLANT_MAY_IMPORT | {"generator"}, sorted(loaded)


def test_import_check_sees_a_forbidden_import(tmp_path):
    f = tmp_path / "m.py"
    f.write_text("def f():\n    from generator import synthesis\n    import generator.margins as mg\n")
    assert _generator_imports(f) == {"generator.synthesis", "generator.margins"}


# -- the generator depends on neither the SIL nor the report ------------------------------------------------------

DOWNSTREAM = ("sil", "review", "verify", "firmware", "bench", "tools")


def _downstream_references(path: Path) -> list[str]:
    """Imports of a downstream package, and string constants that name one of its modules ("sil.cli"), which
    importlib would load: the package cycles the command line must not make."""
    out = []
    for n in ast.walk(ast.parse(path.read_text(), filename=str(path))):
        names = []
        if isinstance(n, ast.Import):
            names = [a.name for a in n.names]
        elif isinstance(n, ast.ImportFrom) and n.level == 0 and n.module:
            names = [n.module]
        elif isinstance(n, ast.Constant) and isinstance(n.value, str) and re.fullmatch(r"[a-z_]+(\.[a-z_]+)+", n.value):
            names = [n.value]
        out += [f"line {n.lineno}: {m}" for m in names if m.split(".")[0] in DOWNSTREAM]
    return out


def test_the_generator_names_no_downstream_package_commands_register_themselves():
    bad = {f"{f.relative_to(ROOT)} {r}" for f in sorted((ROOT / "generator").rglob("*.py"))
           if "data" not in f.relative_to(ROOT).parts for r in _downstream_references(f)}
    assert not bad, f"generator reaches into downstream packages: {sorted(bad)}"
    # every command module of the entry-point group is found, the downstream ones among them
    from generator import cli

    modules = cli.subcommand_modules()
    assert {"sil.cli", "sil.campaign.cli", "sil.plant.cli", "review.cli"} <= set(modules), modules
    commands = set(cli.build_parser()._subparsers._group_actions[0].choices)
    assert {"design", "record", "codegen", "linearize", "sil", "campaign", "report"} <= commands, commands


def test_the_package_rule_sees_an_import_and_a_module_named_in_a_string(tmp_path):
    f = tmp_path / "m.py"
    f.write_text("import importlib\nMODS = ('sil.cli',)\ndef f():\n    from review import page\n"
                 "    return 'a.b is not a module of ours'\n")
    assert sorted(r.split(": ")[1] for r in _downstream_references(f)) == ["review", "sil.cli"]


# -- the controller reads no clock, bus or parameter -----------------------------------------------------------

ALLOWED_EXTERNAL = {"memset", "memcpy"}   # string.h; everything else must be the runtime's own crm_ functions


def _symbols(obj: Path) -> list[tuple[str, str]]:
    out = subprocess.run(["nm", "-P", str(obj)], check=True, capture_output=True, text=True).stdout
    return [(line.split()[0], line.split()[1]) for line in out.splitlines() if line.strip()]


@pytest.fixture(scope="module")
def compiled_controllers(tmp_path_factory):
    tools.need("gcc", "nm")
    out = {}
    for numeric in ("float32", "fixed"):
        gen = write(generate(linearized_design(), numeric=numeric), tmp_path_factory.mktemp(numeric))
        man = contract.read(gen)
        rts = []
        for src in man.runtime_sources:                 # the back-end's runtime copy, as the manifest lists it
            rt = (gen / src).with_suffix(".o")
            subprocess.run(["gcc", "-std=c99", "-O2", "-c", str(gen / src), "-o", str(rt)], check=True)
            rts.append(rt)
        assert [r.name for r in rts] == [f"crm_runtime_{numeric}.o"]
        for ax in man.axes:
            c = gen / ax.source
            o = c.with_suffix(".o")
            subprocess.run(["gcc", "-std=c99", "-O2", "-c", str(c), "-o", str(o)], check=True)
            out[f"{numeric}/{c.name}"] = (c, o, rts)
    assert len(out) == 4, sorted(out)
    return out


def test_controller_calls_only_the_runtime_and_string_h(compiled_controllers):
    for name, (_, obj, rts) in compiled_controllers.items():
        runtime_defs = {s for rt in rts for s, t in _symbols(rt) if t in "TtRr"}
        undefined = {s for s, t in _symbols(obj) if t == "U"}
        assert undefined <= runtime_defs | ALLOWED_EXTERNAL, (name, sorted(undefined - runtime_defs))


def test_runtime_calls_nothing_outside_itself_but_string_h(compiled_controllers):
    rts = {rt for _, _, objs in compiled_controllers.values() for rt in objs}
    assert len(rts) == 2                                  # the float32 and the fixed-point part
    for rt in sorted(rts):
        undefined = {s for s, t in _symbols(rt) if t == "U"}
        assert undefined <= ALLOWED_EXTERNAL, (rt.name, sorted(undefined))


def test_controller_has_no_storage_of_its_own_all_state_is_the_callers(compiled_controllers):
    # Writable data or bss would be state (or a parameter) outside the ctl struct the caller passes in.
    for name, (_, obj, _) in compiled_controllers.items():
        writable = [(s, t) for s, t in _symbols(obj) if t in "DdBbCcGgSs"]
        assert not writable, (name, writable)


def test_controller_includes_only_its_header_the_runtime_and_the_c_library(compiled_controllers):
    for name, (src, _, _) in compiled_controllers.items():
        text = src.read_text()
        incs = set(re.findall(r'^\s*#\s*include\s+([<"][^>"]+[>"])', text, re.MULTILINE))
        header = f'"{src.stem}.h"'
        assert incs == {header, "<string.h>"}, (name, sorted(incs))
        own = src.with_suffix(".h").read_text()
        incs_h = set(re.findall(r'^\s*#\s*include\s+([<"][^>"]+[>"])', own, re.MULTILINE))
        runtime = f'"crm_runtime_{name.split("/")[0]}.h"'    # its back-end's part (which includes crm_runtime.h)
        assert incs_h == {runtime, "<stdbool.h>", "<stdint.h>"}, (name, sorted(incs_h))


# -- one manifest, one reader -------------------------------------------------------------------------------
CONSUMERS = ("sil", "verify", "tools", "bench", "firmware", "review", "tests")


def _consumer_files():
    for top in CONSUMERS:
        yield from sorted((ROOT / top).rglob("*.py"))


def _mentions_axes(node: ast.AST) -> bool:
    """Does the expression read axes: ``m["axes"]``, ``m.get("axes")``, ``x.axes`` or a name ``axes``?"""
    for n in ast.walk(node):
        if isinstance(n, ast.Subscript) and isinstance(n.slice, ast.Constant) and n.slice.value == "axes":
            return True
        if isinstance(n, ast.Call) and isinstance(n.func, ast.Attribute) and n.func.attr == "get" and n.args \
                and isinstance(n.args[0], ast.Constant) and n.args[0].value == "axes":
            return True
        if (isinstance(n, ast.Attribute) and n.attr == "axes") or (isinstance(n, ast.Name) and n.id == "axes"):
            return True
    return False


def _sorted_axes(source: str, name: str) -> list[int]:
    """Lines of ``source`` that call sorted() on something that reads axes."""
    return [n.lineno for n in ast.walk(ast.parse(source, name))
            if isinstance(n, ast.Call) and isinstance(n.func, ast.Name) and n.func.id == "sorted" and n.args
            and _mentions_axes(n.args[0])]


def test_no_consumer_sorts_the_manifest_axes():
    found = [f"{p.relative_to(ROOT)}:{line}" for p in _consumer_files() for line in _sorted_axes(p.read_text(), str(p))]
    assert found == [], "manifest axes sorted (use generator.contract's order): " + ", ".join(found)


def _reads_axis_order(source: str, name: str) -> list[int]:
    """Lines of ``source`` that name the schema-2 key ``axis_order`` (a string constant of exactly that)."""
    return [n.lineno for n in ast.walk(ast.parse(source, name)) if isinstance(n, ast.Constant) and n.value == "axis_order"]


def test_no_consumer_reads_axis_order_the_axes_list_is_the_order():
    files = [p for p in _consumer_files() if p.parts[len(ROOT.parts)] != "tests"]   # tests write schema 2 to see it refused
    files += sorted((ROOT / "generator").rglob("*.py"))
    found = [f"{p.relative_to(ROOT)}:{line}" for p in files for line in _reads_axis_order(p.read_text(), str(p))]
    assert found == [], "schema-2 key axis_order read (the manifest's axes list is in order): " + ", ".join(found)


def test_the_architecture_check_sees_axis_order_read():
    src = 'a = m["axis_order"]\nb = m.get("axis_order", [])\nc = "the axis_order of schema 2"\n'
    assert _reads_axis_order(src, "example.py") == [1, 2]


def test_no_consumer_guesses_an_axis_role_from_its_name():
    pattern = re.compile(r"""\.startswith\(\s*["'](lon|lat)""")
    found = [f"{p.relative_to(ROOT)}:{i}" for p in _consumer_files()
             for i, line in enumerate(p.read_text().splitlines(), 1) if pattern.search(line)]
    assert found == [], "axis role guessed from a name prefix (use Axis.role): " + ", ".join(found)


def test_the_architecture_check_catches_each_way_of_sorting_axes():
    src = ('a = sorted(manifest["axes"])\nb = sorted(m["axes"].items())\naxes = m.get("axes")\nc = sorted(axes)\n'
           'd = sorted(m.get("axes", {}))\ne = sorted(lib.axes)\nf = sorted(m["signals"])\n')
    assert _sorted_axes(src, "example.py") == [1, 2, 4, 5, 6]


def test_a_tool_is_taken_from_wherever_path_has_it(tmp_path, monkeypatch):
    fake = tmp_path / "bin" / "chromium"
    fake.parent.mkdir()
    fake.write_text("#!/bin/sh\n")
    fake.chmod(0o755)
    monkeypatch.setenv("PATH", str(fake.parent))
    assert tools.need("chromium") == [str(fake)]


def test_a_tool_missing_from_path_fails_the_test_with_the_line_that_installs_it(tmp_path, monkeypatch):
    monkeypatch.setenv("PATH", str(tmp_path))
    with pytest.raises(pytest.fail.Exception, match=r"qemu-system-arm is not on PATH: .*sudo apt-get install -y "
                                                     r"qemu-system-arm"):
        tools.need("qemu-system-arm")


def test_every_tool_the_tests_drive_is_installed_by_the_makefile():
    debs = re.search(r"DEBS_TEST := (.*?)\n\n", (ROOT / "Makefile").read_text(), re.S).group(1)
    listed = set(debs.replace("\\", " ").replace("$(DEBS_SIL)", "gcc make").split()) | {"binutils"}  # gcc needs it
    assert set(tools.PACKAGES.values()) <= listed, sorted(set(tools.PACKAGES.values()) - listed)


_READS_TESTS = (r'ROOT\s*/\s*"tests"', r"\bimport codegen_harness\b", r"\bfrom codegen_harness\b", r'"tests/',
                r"\bsil_support\b", r"\bcampaign_support\b")


def _reads_tests(text: str) -> list[str]:
    return [pat for pat in _READS_TESTS if re.search(pat, text)]


def test_no_product_module_reads_the_tests():
    """What the product needs lives in the product: nothing in generator/, sil/, review/, verify/, firmware/tools/
    or bench/ imports from tests/, puts tests/ on sys.path or reads a file under tests/."""
    bad = [f"{f.relative_to(ROOT)}: {pat}" for folder in ("generator", "sil", "review", "verify", "bench", "firmware/tools")
           for f in sorted((ROOT / folder).rglob("*.py")) for pat in _reads_tests(f.read_text())]
    assert not bad, bad


def test_the_rule_against_reading_tests_sees_a_product_module_that_does():
    assert len(_reads_tests('import sys\nsys.path.insert(0, str(ROOT / "tests"))\nimport codegen_harness\n')) == 2
    assert _reads_tests('DRIVER = Path("tests/step_driver.c")\n') and not _reads_tests("from verify import harness\n")


# -- the back-ends are named in their own modules only ------------------------------------------------------------

BACKEND_MODULES = ROOT / "generator" / "codegen" / "backends"


def _docstrings(tree: ast.AST) -> set[int]:
    """ids of the docstring constants of a module, its classes and functions."""
    out = set()
    for n in ast.walk(tree):
        if isinstance(n, (ast.Module, ast.ClassDef, ast.FunctionDef, ast.AsyncFunctionDef)) and n.body:
            first = n.body[0]
            if isinstance(first, ast.Expr) and isinstance(first.value, ast.Constant) \
                    and isinstance(first.value.value, str):
                out.add(id(first.value))
    return out


def _backend_names_in(source: str, name: str, names: tuple[str, ...]) -> list[str]:
    """Lines of ``source`` whose string constants name a back-end: the name itself ("fixed", as a key, a default,
    a comparison, an element of a list of back-ends) or one of its files ("controller_fixed.c.j2",
    "crm_runtime_float32.h"). Docstrings describe and are not read; no other exception is needed (the error
    messages that list back-ends take the registry's names)."""
    tree = ast.parse(source, name)
    docs = _docstrings(tree)
    own_file = re.compile(r"[\w./-]*_(" + "|".join(map(re.escape, names)) + r")\.(c|h|j2|c\.j2)")
    hits = [n for n in ast.walk(tree) if isinstance(n, ast.Constant) and isinstance(n.value, str)
            and id(n) not in docs and (n.value in names or own_file.fullmatch(n.value))]
    return [f"line {n.lineno}: {n.value!r}" for n in sorted(hits, key=lambda n: (n.lineno, n.col_offset))]


def test_no_product_module_outside_the_back_ends_names_a_back_end():
    """The back-ends are the registry's (generator/codegen/backends): generator/, sil/ and review/ ask it for the
    names, the default and each back-end's properties, and name none of them (nor its files) themselves."""
    from generator.codegen import backends

    names = backends.names()
    assert {"float32", "fixed"} <= set(names)
    files = [f for top in ("generator", "sil", "review") for f in sorted((ROOT / top).rglob("*.py"))
             if BACKEND_MODULES not in f.parents and "data" not in f.relative_to(ROOT).parts]
    assert len(files) > 50
    bad = [f"{f.relative_to(ROOT)} {hit}" for f in files for hit in _backend_names_in(f.read_text(), str(f), names)]
    assert not bad, "a back-end named outside generator/codegen/backends (ask the registry): " + "; ".join(bad)
    # and each back-end module names its own
    for b in backends.all_backends():
        if BACKEND_MODULES in Path(sys.modules[type(b).__module__].__file__).parents:
            own = (BACKEND_MODULES / f"{type(b).__module__.rsplit('.', 1)[1]}.py").read_text()
            assert _backend_names_in(own, b.name, (b.name,)), b.name


def test_the_back_end_rule_sees_a_name_a_list_and_a_file_of_a_back_end_and_not_a_docstring():
    src = ('"""The fixed back-end: see float32."""\n'
           'NUMERICS = ("float32", "fixed")\n'
           'def f(numeric="float32"):\n'
           '    """fixed"""\n'
           '    if numeric == "fixed":\n'
           '        return {"fixed": 1}\n'
           '    return "templates/controller_fixed.c.j2", "crm_runtime_float32.h", "a fixed point", "float"\n')
    hits = _backend_names_in(src, "example.py", ("float32", "fixed"))
    assert [h.split(":")[0] for h in hits] == ["line 2", "line 2", "line 3", "line 5", "line 6",
                                               "line 7", "line 7"], hits
