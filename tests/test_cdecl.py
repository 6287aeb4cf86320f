"""generator/cdecl.py against the C compiler: macro values against what a compiled program prints, struct sizes
and offsets of the parsed declarations against sizeof/offsetof, and the headers' own declarations taken whole."""

from __future__ import annotations

import ast
import subprocess
from pathlib import Path

import cffi
import pytest

from codegen_harness import ROOT
from generator import cdecl

RUNTIME_H = ROOT / "c_runtime" / "crm_runtime.h"
FCU_H = ROOT / "sil" / "fcu" / "fcu.h"
PIL_H = ROOT / "firmware" / "src" / "pil_core.h"
BATCH_H = ROOT / "sil" / "campaign" / "batch.h"

# A header in the style of the generated API after its move to bool flags and named error codes: bool members
# and returns, an enum of error codes, a static inline accessor, macros built from macros, an array length
# from an expression, an extern const.
NEW_STYLE = """#ifndef T_H
#define T_H
#include <stdbool.h>
#include <stddef.h>
#include <stdint.h>
#define T_ABI 3
#define T_N (2u * 3u)
#define T_FLAG_A 0x01u
#define T_FLAG_B (T_FLAG_A << 3)
#define T_NEG (-7)
#define T_BIG 0xFFFFFFFFUL
#define T_OCT 017
#define T_SCALE 2.5f
#if T_ABI != 3
#error "wrong ABI"
#endif
typedef enum { T_OK = 0, T_ERR_RANGE = -1, T_ERR_NAN = -2 } t_err_t;
typedef struct { bool valid; uint8_t k; double v[T_N + 1]; int32_t w[T_N][2]; } t_state_t;
typedef struct { t_state_t s; bool on; uint64_t t_us; } t_t;
t_err_t t_set_trim(t_t *t, const float y[T_N], bool force);
static inline bool t_valid(const t_t *t) { return t->s.valid && t->on; }
extern const size_t t_size;
#endif
"""


def _compile_and_run(tmp: Path, header: Path, body: str, include=()) -> str:
    src = tmp / "probe.c"
    src.write_text(f'#include <stdio.h>\n#include <stddef.h>\n#include "{header}"\nint main(void)\n{{\n{body}'
                   "    return 0;\n}\n")
    exe = tmp / "probe"
    inc = [a for d in include for a in ("-I", str(d))]
    subprocess.run(["gcc", "-std=c99", *inc, str(src), "-o", str(exe)], check=True)
    return subprocess.run([str(exe)], check=True, capture_output=True, text=True).stdout


@pytest.fixture(scope="module")
def new_style(tmp_path_factory) -> Path:
    d = tmp_path_factory.mktemp("cdecl")
    (d / "t.h").write_text(NEW_STYLE)
    return d / "t.h"


@pytest.mark.parametrize("header, prefixes", [(RUNTIME_H, ("CRM_",)), (FCU_H, ("FCU_FLAG_", "FCU_RX_", "FCU_GCS_",
                                                                              "FCU_MODE_", "FCU_SENSOR_", "FCU_VALID_")),
                                              (PIL_H, ("PIL_",))], ids=["runtime", "fcu", "pil"])
def test_macro_values_are_what_a_compiled_program_prints(header, prefixes, tmp_path):
    got = cdecl.macros(header, prefixes)
    body = "".join(f'    printf("%s %lld\\n", "{k}", (long long)({k}));\n' for k in got)
    out = _compile_and_run(tmp_path, header, body)
    printed = {k: int(v) for k, v in (ln.split() for ln in out.splitlines())}
    assert printed == got and len(got) >= 4


def test_new_style_header_macros_enums_and_a_float_left_out(new_style, tmp_path):
    got = cdecl.macros(new_style, "T_")
    assert "T_SCALE" not in got                          # not an integer constant expression
    body = "".join(f'    printf("%s %lld\\n", "{k}", (long long)({k}));\n' for k in got)
    body += "".join(f'    printf("%s %lld\\n", "{k}", (long long)({k}));\n' for k in ("T_OK", "T_ERR_RANGE",
                                                                                      "T_ERR_NAN"))
    printed = {k: int(v) for k, v in (ln.split() for ln in _compile_and_run(tmp_path, new_style, body).splitlines())}
    enums = cdecl.enums(new_style, "T_")
    assert printed == {**got, **enums}
    assert got["T_BIG"] == 2 ** 32 - 1 and got["T_OCT"] == 15 and got["T_FLAG_B"] == 8


def _layout_probe(ffi: cffi.FFI, types: list[str]) -> tuple[str, dict[str, int]]:
    """printf of sizeof and offsetof of every field of ``types``, and what cffi says of the same."""
    body, want = "", {}
    for t in types:
        body += f'    printf("{t} %zu\\n", sizeof({t}));\n'
        want[t] = ffi.sizeof(t)
        for name, field in ffi.typeof(t).fields:
            body += f'    printf("{t}.{name} %zu\\n", offsetof({t}, {name}));\n'
            want[f"{t}.{name}"] = field.offset
    return body, want


@pytest.mark.parametrize("header, types, include", [
    (FCU_H, ["fcu_status_t", "fcu_config_t", "fcu_can_frame_t", "fcu_counters_t", "fcu_axes_telem_t"], ()),
    (PIL_H, ["pil_in_header_t", "pil_out_header_t"], ()),
    (BATCH_H, ["cb_run_t"], ()),
    (RUNTIME_H, ["crm_counters_t"], ()),
    (ROOT / "tests" / "golden" / "float32" / "ghv_lon.h", ["ghv_lon_t", "ghv_lon_in_t", "ghv_lon_out_t"],
     (RUNTIME_H.parent,)),
    (ROOT / "tests" / "golden" / "fixed" / "linearized" / "ghv_lat.h", ["ghv_lat_t", "ghv_lat_in_t", "ghv_lat_out_t"],
     (RUNTIME_H.parent,)),
], ids=["fcu", "pil", "batch", "runtime", "generated-float32", "generated-fixed"])
def test_struct_sizes_and_offsets_of_the_parsed_declarations_are_the_compilers(header, types, include, tmp_path):
    ffi = cffi.FFI()
    ffi.cdef(cdecl.cdef(header, include=include))
    body, want = _layout_probe(ffi, types)
    out = _compile_and_run(tmp_path, header, body, include)
    assert {k: int(v) for k, v in (ln.split() for ln in out.splitlines())} == want


def test_bool_members_inline_accessors_and_error_enums_are_taken_as_declared(new_style, tmp_path):
    text = cdecl.cdef(new_style, inline=True)
    assert "t_valid" in text and "return" not in text                 # the inline body is gone
    assert "t_valid" not in cdecl.cdef(new_style)                     # ABI mode: no inline function at all
    ffi = cffi.FFI()
    ffi.cdef(text)
    body, want = _layout_probe(ffi, ["t_state_t", "t_t"])
    out = _compile_and_run(tmp_path, new_style, body)
    assert {k: int(v) for k, v in (ln.split() for ln in out.splitlines())} == want
    assert ffi.typeof("t_t").fields[1][1].type.cname == "_Bool"
    # and the helper really is callable through cffi's API mode
    ffi.set_source("_cdecl_probe", f'#include "{new_style}"\nconst size_t t_size = sizeof(t_t);\n'
                   "t_err_t t_set_trim(t_t *t, const float y[T_N], bool force)\n"
                   "{ (void)y; t->on = force; return force ? T_OK : T_ERR_RANGE; }\n",
                   extra_compile_args=["-std=c99"])
    lib = _load(ffi, tmp_path)
    t = lib.ffi.new("t_t *")
    assert lib.lib.t_set_trim(t, lib.ffi.new("float[6]"), False) == -1 and not lib.lib.t_valid(t)
    t.s.valid = True
    assert lib.lib.t_set_trim(t, lib.ffi.new("float[6]"), True) == lib.lib.T_OK and lib.lib.t_valid(t)
    assert lib.lib.t_size == ffi.sizeof("t_t")
    fn = lib.ffi.typeof(lib.lib.t_set_trim)
    assert fn.result.kind == "enum" and fn.args[2].cname == "_Bool"


def _load(ffi, tmp: Path):
    import importlib.util

    path = ffi.compile(tmpdir=str(tmp))
    spec = importlib.util.spec_from_file_location("_cdecl_probe", path)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def test_the_system_headers_declarations_are_left_to_cffi():
    text = cdecl.cdef(FCU_H)
    assert "printf" not in text and "__" not in text and "fcu_init" in text and "fcu_axes_step" in text


def test_a_header_the_preprocessor_refuses_is_a_one_line_error(new_style, tmp_path):
    bad = tmp_path / "bad.h"
    bad.write_text(NEW_STYLE.replace("#define T_ABI 3", "#define T_ABI 2"))
    with pytest.raises(cdecl.CdeclError, match="bad.h: the preprocessor refused it: .*wrong ABI"):
        cdecl.cdef(bad)
    with pytest.raises(cdecl.CdeclError, match=r"t.h: no integer macro named NOPE_\*"):
        cdecl.macros(new_style, "NOPE_")


def test_an_edited_header_is_read_again(tmp_path):
    h = tmp_path / "e.h"
    h.write_text("#define E_X 1\n")
    assert cdecl.macros(h, "E_") == {"E_X": 1}
    h.write_text("#define E_X 2\n")
    assert cdecl.macros(h, "E_") == {"E_X": 2}


def test_signal_lists_are_the_fcu_headers_enumerations_and_the_dbc_carries_each_signal():
    import cantools

    from sil.build import COMMANDS, DBC, SIGNALS

    from sil import bus

    sig = cdecl.enums(ROOT / "sil" / "fcu" / "fcu_axes.h", ("FCU_SIG_", "FCU_CMD_"))
    assert [SIGNALS[sig[f"FCU_SIG_{n.upper()}"]] for n in SIGNALS] == list(SIGNALS)
    assert [COMMANDS[sig[f"FCU_CMD_{n.upper()}"]] for n in COMMANDS] == list(COMMANDS)
    # the sensor frames the bus packs (sil/bus.py's own table) carry exactly the FCU's signals
    assert set(SIGNALS) == {v for f in bus.SENSOR_FRAMES.values() for v in f.values()}
    carried = {s.name for m in cantools.database.load_file(str(DBC)).messages if m.senders == ["IMU"]
               for s in m.signals}
    assert {n.upper() for n in SIGNALS} <= carried


def _literal_cdefs(source: str) -> list[int]:
    """Lines where ``<x>.cdef(...)`` is given text written in Python (a string or f-string literal, or a name
    bound to one in the module) instead of a header's declarations."""
    tree = ast.parse(source)
    literal_names = {t.id for n in ast.walk(tree) if isinstance(n, ast.Assign)
                     and isinstance(n.value, (ast.Constant, ast.JoinedStr)) for t in n.targets if isinstance(t, ast.Name)}
    out = []
    for n in ast.walk(tree):
        if isinstance(n, ast.Call) and isinstance(n.func, ast.Attribute) and n.func.attr == "cdef" and n.args:
            a = n.args[0]
            if isinstance(a, (ast.Constant, ast.JoinedStr)) or (isinstance(a, ast.Name) and a.id in literal_names):
                out.append(n.lineno)
    return out


def test_no_python_file_declares_c_for_cffi_by_hand():
    files = [f for d in ("sil", "generator", "tests", "firmware", "verify", "bench", "tools", "review")
             for f in sorted((ROOT / d).rglob("*.py"))]
    bad = [f"{f.relative_to(ROOT)}:{ln}" for f in files for ln in _literal_cdefs(f.read_text())]
    assert not bad, f"cffi declarations written in Python instead of read from a header (generator/cdecl.py): {bad}"


def test_the_hand_declaration_check_sees_a_literal_and_a_name_bound_to_one():
    src = 'import cffi\nCDEF = """int f(void);"""\nffi = cffi.FFI()\nffi.cdef(CDEF)\nffi.cdef(f"int {x};")\nffi.cdef(t)\n'
    assert _literal_cdefs(src) == [4, 5]


def test_a_macro_that_is_no_integer_is_named_with_its_text(new_style):
    with pytest.raises(cdecl.CdeclError, match=r"T_SCALE is `2.5f`, not an integer constant expression"):
        cdecl.macro(new_style, "T_SCALE")
    assert cdecl.macro(new_style, "T_FLAG_B") == 8


def test_the_generators_compiler_free_reading_of_the_runtime_header_gives_the_compilers_values():
    """generator/codegen/render.py reads the runtime's integer macros from the header's text (codegen needs no C
    compiler): the ABI, the status flags and the error codes it reads are what the preprocessor gives."""
    from generator.codegen import render

    text = render.runtime_macros("CRM_")
    cc = cdecl.macros(RUNTIME_H, "CRM_")
    need = {k for k in cc if k.startswith(("CRM_STATUS_", "CRM_ERR_")) or k in ("CRM_OK", "CRM_RUNTIME_ABI")}
    assert len(need) >= 12 and need <= set(text)
    assert text == {k: cc[k] for k in text}


def test_generating_code_needs_no_c_compiler(monkeypatch):
    """crmgen codegen reads what it needs of the runtime header as text: with no compiler, it still generates."""
    from generator.codegen.generate import generate
    from generator.codegen.source import load_design

    monkeypatch.setattr(cdecl, "CC", "no-such-compiler")
    monkeypatch.setattr(cdecl, "_READ", {})            # nothing read earlier in this process helps
    monkeypatch.chdir(ROOT)
    gen = generate(load_design("vehicles/ghv_m6_80kft_linearized.toml"), numeric="float32")
    assert {"ghv_lon.h", "ghv_lon.c", "ghv_lat.h", "ghv_lat.c"} <= set(gen.files)
