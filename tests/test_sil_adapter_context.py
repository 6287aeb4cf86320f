"""The SIL adapter's templates take no decision: sil/build.py hands them finished strings. These tests read the
rendered adapter C (sil/fcu/fcu_axes.c.j2, sil/campaign/batch.c.j2) back against the manifest it was made
from, for the SIL's two-axis GHV design in both back-ends."""

from __future__ import annotations

import contextlib
import re
from pathlib import Path

import jinja2
import numpy as np
import pytest

from generator.codegen.generate import generate
from generator.codegen.render import write_outputs
from generator.codegen.source import load_design
from sil import build
from sil.campaign import cbatch

ROOT = Path(__file__).resolve().parents[1]
DESIGN = "vehicles/ghv_m6_80kft_linearized.toml"


@pytest.fixture(scope="module", params=["float32", "fixed"])
def manifest(request, tmp_path_factory):
    with contextlib.chdir(ROOT):
        gen = generate(load_design(DESIGN), numeric=request.param)
    out = tmp_path_factory.mktemp(f"gen-{request.param}")
    write_outputs(out, gen.files, gen.manifest, gen.record_text)
    return build.load_manifest(out), str(out / "manifest.json")


# a C99 decimal floating constant with the f suffix
C_FLOAT = re.compile(r"-?(\d+\.\d*|\.\d+)([eE][+-]?\d+)?f|-?\d+[eE][+-]?\d+f")


def _c_array(text: str, name: str) -> list[str]:
    return re.search(rf"{name}\[FCU_N_CMD\] = \{{ (.*) \}};", text).group(1).split(", ")


def test_fcu_axes_command_limits_are_the_manifests_as_float32_literals(manifest):
    m, where = manifest
    text = build._render_axes(m, where)
    want = {"cmd_min": [0.0] * len(build.COMMANDS), "cmd_max": [0.0] * len(build.COMMANDS)}
    for ax in m["axes"]:
        for s in ax["signals"]["z"]:
            for key in want:
                want[key][build.COMMANDS.index(s["name"])] = s[key]
    for key, values in want.items():
        got = _c_array(text, f"fcu_axes_{key}")
        assert all(C_FLOAT.fullmatch(g) for g in got), got
        assert [np.float32(float(g[:-1])) for g in got] == [np.float32(v) for v in values]


def test_fcu_axes_command_limits_of_whole_numbers_are_float_literals(manifest):
    """A command range of whole numbers (and the 0 of a command no axis regulates) still gives C float
    literals: '1f' or '0f' would not compile."""
    import copy

    m, where = manifest
    m = copy.deepcopy(m)
    z = m["axes"][0]["signals"]["z"][0]
    z["cmd_min"], z["cmd_max"] = -1.0, 1.0
    text = build._render_axes(m, where)
    for key in ("cmd_min", "cmd_max"):
        got = _c_array(text, f"fcu_axes_{key}")
        assert all(C_FLOAT.fullmatch(g) for g in got), got
        assert got[build.COMMANDS.index(z["name"])] == ("-1.0f" if key == "cmd_min" else "1.0f")


def test_fcu_axes_checks_every_later_axis_rate_against_the_first_and_flags_the_back_end(manifest):
    m, where = manifest
    text = build._render_axes(m, where)
    prefixes = [ax["prefix"].upper() for ax in m["axes"]]
    assert len(prefixes) == 2
    checks = re.findall(r"#if (\w+)_PERIOD_us != (\w+)_PERIOD_us", text)
    assert checks == [(p, prefixes[0]) for p in prefixes[1:]]
    assert f"#if FCU_MAX_AXES < {len(prefixes)}\n" in text
    assert f"telem.n_axes = {len(prefixes)}u;" in text
    flag = "1u" if m["numeric"] == "fixed" else "0u"
    assert f"const uint8_t fcu_axes_numeric_fixed = {flag};" in text
    assert ("static int32_t to_raw(float v, int frac)" in text) == (m["numeric"] == "fixed")


def test_fcu_and_batch_step_every_axis_with_their_own_state_and_record(manifest):
    m, where = manifest
    fcu, (batch, _) = build._render_axes(m, where), cbatch._render(m, where)
    for k, ax in enumerate(m["axes"]):
        p = ax["prefix"]
        assert f"    {p}_step(&ctl_{k}, &in, &out);\n" in fcu            # inside the function: 4 spaces
        assert f"    telem.theta_norm[{k}] = th;\n" in fcu
        assert f"            {p}_step(&w->ctl_{k}, &in, &out);\n" in batch   # inside the vehicle loop: 8 + 4
        assert f"            theta_norm[(size_t)i * CB_N_AXES + {k}u] = th;\n" in batch
        assert f"        if ({p}_set_trim(&w->ctl_{k}, yt, ut) != CRM_OK) {{\n" in batch
    assert f"#define CB_N_AXES {len(m['axes'])}\n" in batch


def test_adapter_blocks_are_stripped_then_indented_but_for_blank_lines():
    text = "\n a\n\nb {\n    c;\n}\n\n"
    assert build._indent(text, 4) == "    a\n\n    b {\n        c;\n    }"
    # what Jinja's trim and indent(4, true) filters, which the templates used to apply, make of it
    assert build._indent(text, 4) + "\n" == jinja2.filters.do_indent(text.strip() + "\n", 4, first=True)
