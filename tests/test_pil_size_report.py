"""Size and stack report of the firmware images (firmware/tools/stack_report.py), checked against the toolchain's own
figures: module sizes from the linker map must add up to arm-none-eabi-size, and frame sizes read from
prologues must equal GCC's -fstack-usage wherever both exist."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

from generator import contract
import tools

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "firmware" / "tools"))
import stack_report  # noqa: E402

FW = ROOT / "build" / "fw"
IMAGES = ["m4-float32", "m4-fixed", "m0plus-fixed", "m4-selftest", "m0plus-selftest"]


@pytest.fixture(scope="module")
def reports():
    tools.need("make", "arm-none-eabi-gcc", "arm-none-eabi-size", "arm-none-eabi-objdump")
    r = subprocess.run(["make", "-s", "--no-print-directory", *[f"build/fw/{i}/image.elf" for i in IMAGES]],
                       cwd=ROOT, capture_output=True, text=True)
    assert r.returncode == 0, r.stdout + r.stderr
    return {i: stack_report.build_report(FW / i) for i in IMAGES}


def _size(elf: Path) -> tuple[int, int, int]:
    out = subprocess.run(["arm-none-eabi-size", str(elf)], check=True, capture_output=True, text=True).stdout
    text, data, bss = (int(v) for v in out.splitlines()[1].split()[:3])
    return text, data, bss


@pytest.mark.parametrize("image", IMAGES)
def test_pil_module_sizes_add_up_to_arm_none_eabi_size(reports, image):
    rep = reports[image]
    text, data, bss = _size(FW / image / "image.elf")
    assert rep["total"]["text"] == text
    assert rep["total"]["data"] == data
    assert rep["total"]["bss"] + rep["stack_reserved"] == bss  # size counts the NOLOAD stack region as bss


@pytest.mark.parametrize("image", IMAGES)
def test_pil_prologue_frames_agree_with_gcc_stack_usage(reports, image):
    checks = reports[image]["frame_checks"]
    assert checks["differ"] == []
    assert checks["agree"] >= 15


@pytest.mark.parametrize("image", ["m4-float32", "m4-fixed", "m0plus-fixed"])
def test_pil_every_controller_step_has_a_bounded_stack(reports, image):
    rep = reports[image]
    assert rep["bounded"], rep["unbounded"]
    numeric = image.split("-", 1)[1]
    prefixes = {ax.prefix for ax in contract.read(FW / f"gen-{numeric}").axes}
    assert prefixes and set(rep["steps"]) == {f"{p}_step" for p in prefixes}
    for step in rep["steps"].values():
        assert step["unbounded"] == [] and step["bytes"] > 0


@pytest.mark.parametrize("image", ["m4-fixed", "m0plus-fixed"])
def test_each_copy_of_a_static_header_function_is_its_own_node_of_the_call_graph(reports, image):
    """crm_count (static inline in crm_runtime.h) is kept out of line at -Os, one copy per axis module, all
    named alike: every copy is a function of the graph, so no branch into one resolves to its neighbour (which
    made ghv_lat_step "call" main when the first copy followed main)."""
    elf = FW / image / "image.elf"
    syms = subprocess.run(["arm-none-eabi-nm", str(elf)], check=True, capture_output=True, text=True).stdout
    copies = sorted(int(a, 16) for a, t, n in (ln.split() for ln in syms.splitlines() if len(ln.split()) == 3)
                    if n == "crm_count" and t in "tT")
    assert len(copies) >= 2, copies
    funcs = stack_report.parse_disassembly(elf)
    assert sorted(f.addr for f in funcs.values() if f.name.split("@")[0] == "crm_count") == copies
    assert [n for n, f in funcs.items() if "main" in f.calls] == ["fw_reset_handler"]
