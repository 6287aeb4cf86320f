"""A fixed-point image for a core without an FPU holds no float code: linked for the Cortex-M0+ without
--gc-sections, through the Make fragment (firmware/crmgen.mk, by firmware/image.mk) and through the CMake
fragment (firmware/crmgen.cmake, by the example project firmware/cmake/), as an integrator would, it references
and links no float or double helper of libgcc (__aeabi_f*, __aeabi_d*, __aeabi_cf*, __aeabi_i2f, __addsf3,
...). That holds because codegen copies only the fixed-point part of the runtime (crm_runtime_fixed.c) and the
fragments compile what the manifest lists, not because the linker drops unused sections. The images still give
the host twin's outputs bit for bit under QEMU."""

from __future__ import annotations

import re
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "firmware" / "tools"))
import fw_pil as pil  # noqa: E402

FW = ROOT / "build" / "fw"
M0PLUS = ["-mcpu=cortex-m0plus", "-mthumb", "-mfloat-abi=soft"]
# Without -Wl,--gc-sections: every object of the link is kept whole.
LINK_NO_GC = ["-nostartfiles", "-specs=nano.specs", "-Wl,--no-warn-rwx-segments"]

# The run-time ABI's float and double helpers (arithmetic, compares, conversions) and libgcc's own names.
FLOAT_HELPER = re.compile(r"^(?:__aeabi_(?:c?[fd][a-z0-9]+|[a-z0-9]+2[fd])|__[a-z]+[sd]f[0-9])$")
FLOAT_MEMBER = re.compile(r"libgcc\.a\((\w*(?:sf|df)\w*\.o)\)")


def float_helpers(elf: Path, objects: list[Path], link_map: Path) -> list[str]:
    """Every trace of a float helper: a symbol of the image, an undefined symbol of an object it links, a
    libgcc member the map says was pulled in."""
    found = []
    syms = subprocess.run(["arm-none-eabi-nm", str(elf)], check=True, capture_output=True, text=True).stdout
    found += [f"image: {s}" for s in re.findall(r"^\S*\s+\w\s+(\S+)$", syms, re.M) if FLOAT_HELPER.match(s)]
    for obj in objects:
        und = subprocess.run(["arm-none-eabi-nm", "-u", str(obj)], check=True, capture_output=True, text=True).stdout
        found += [f"{obj.name}: {s}" for s in und.split() if FLOAT_HELPER.match(s)]
    found += [f"map: {m}" for m in sorted(set(FLOAT_MEMBER.findall(link_map.read_text())))]
    return found


def _linked_objects(link_map: Path) -> set[str]:
    """The input files (objects, and archive members as lib.a(member)) the map says code was taken from."""
    return {Path(m).name for m in re.findall(r"^\s*\.text\S*\s+0x\w+\s+0x\w+\s+(\S+)$", link_map.read_text(), re.M)}


@pytest.fixture(scope="module")
def fixed_build():
    for tool in ("arm-none-eabi-gcc", "cmake", "qemu-system-arm"):
        if shutil.which(tool) is None:
            pytest.fail(f"{tool} is needed for the Cortex-M0+ images")
    r = subprocess.run(["make", "-s", "--no-print-directory", "build/fw/glue-fixed/fw_axes.h",
                        "build/fw/host-fixed/image.elf", "fw-plugin"], cwd=ROOT, capture_output=True, text=True)
    assert r.returncode == 0, r.stdout + r.stderr
    return FW / "gen-fixed", FW / "glue-fixed"


@pytest.fixture(scope="module")
def make_image(fixed_build):
    gen, glue = fixed_build
    out = FW / "m0plus-fixed-nogc"
    shutil.rmtree(out, ignore_errors=True)
    r = subprocess.run(["make", "--no-print-directory", "-f", "firmware/image.mk", f"OUT={out.relative_to(ROOT)}",
                        "CPU=m0plus", "APP=pil", f"GEN_DIR={gen.relative_to(ROOT)}", f"GLUE_DIR={glue.relative_to(ROOT)}",
                        "FW_GC="], cwd=ROOT, capture_output=True, text=True)
    assert r.returncode == 0, r.stdout + r.stderr
    link = [ln for ln in r.stdout.splitlines() if "-o " in ln and "image.elf" in ln]
    assert len(link) == 1 and "--gc-sections" not in link[0] and "-T" in link[0], link
    return out / "image.elf", sorted((out / "obj").rglob("*.o")), out / "image.map"


@pytest.fixture(scope="module")
def cmake_image(fixed_build):
    gen, glue = fixed_build
    out = FW / "cmake-m0plus-fixed-nogc"
    shutil.rmtree(out, ignore_errors=True)
    cfg = subprocess.run(["cmake", "-S", str(ROOT / "firmware" / "cmake"), "-B", str(out),
                          f"-DCMAKE_TOOLCHAIN_FILE={ROOT / 'firmware' / 'cmake' / 'arm-none-eabi-m0plus.cmake'}",
                          f"-DCMAKE_EXE_LINKER_FLAGS={' '.join(LINK_NO_GC)}", "-DFW_LD_SCRIPT=cortex_m0plus.ld",
                          f"-DCRMGEN_GEN_DIR={gen}", f"-DFW_GLUE_DIR={glue}"], capture_output=True, text=True)
    assert cfg.returncode == 0, cfg.stdout + cfg.stderr
    assert "crm_runtime_fixed.c" in cfg.stdout and "crm_runtime_float32" not in cfg.stdout
    bld = subprocess.run(["cmake", "--build", str(out), "--verbose"], capture_output=True, text=True)
    assert bld.returncode == 0, bld.stdout + bld.stderr
    link = [ln for ln in bld.stdout.splitlines() if "pil_image.elf" in ln and " -o " in ln]
    assert len(link) == 1 and "--gc-sections" not in link[0], link
    return out / "pil_image.elf", sorted([*out.rglob("*.o"), *out.rglob("*.obj")]), out / "pil_image.map"


@pytest.mark.parametrize("image", ["make_image", "cmake_image"])
def test_fixed_point_image_for_cortex_m0plus_linked_without_gc_sections_has_no_float_helper(image, request):
    elf, objects, link_map = request.getfixturevalue(image)
    linked = _linked_objects(link_map)
    assert any("crm_runtime_fixed" in f for f in linked), sorted(linked)
    assert not any("crm_runtime_float32" in f for f in linked), sorted(linked)
    assert len(objects) >= 10, objects
    assert float_helpers(elf, objects, link_map) == []


@pytest.mark.parametrize("image", ["make_image", "cmake_image"])
def test_fixed_point_image_linked_without_gc_sections_matches_the_host_twin_under_qemu(image, request):
    elf, _, _ = request.getfixturevalue(image)
    build, cmp, run = pil.pil_run("fixed", "m0plus", 400, elf=elf)
    assert cmp.identical, cmp.first
    assert run.summary["ticks"] == 400


def test_the_float_helper_check_sees_the_helpers_of_a_float32_runtime_linked_in(make_image, tmp_path):
    """The same objects and the float32 runtime part, linked the same way: the check finds its helpers in the
    objects, the image and the map (what the fixed-point image pulled in when one runtime file held both)."""
    elf, objects, _ = make_image
    f32 = tmp_path / "crm_runtime_float32.o"
    subprocess.run(["arm-none-eabi-gcc", "-std=c99", "-Os", *M0PLUS, "-I", str(ROOT / "c_runtime"), "-c",
                    str(ROOT / "c_runtime" / "crm_runtime_float32.c"), "-o", str(f32)], check=True)
    bad_elf, bad_map = tmp_path / "image.elf", tmp_path / "image.map"
    subprocess.run(["arm-none-eabi-gcc", *M0PLUS, *LINK_NO_GC, f"-L{ROOT / 'firmware' / 'ld'}",
                    f"-T{ROOT / 'firmware' / 'ld' / 'cortex_m0plus.ld'}", f"-Wl,-Map={bad_map}",
                    *map(str, objects), str(f32), "-lm", "-lc", "-lgcc", "-o", str(bad_elf)], check=True)
    found = float_helpers(bad_elf, [*objects, f32], bad_map)
    assert any(f.startswith("crm_runtime_float32.o: __aeabi_f") for f in found), found
    assert any(f.startswith("image: __aeabi_fadd") for f in found), found
    assert any(f.startswith("map: ") and "sf" in f for f in found), found
    assert FLOAT_HELPER.match("__aeabi_cfcmple") and FLOAT_HELPER.match("__aeabi_i2f") and \
        FLOAT_HELPER.match("__eqsf2") and FLOAT_HELPER.match("__aeabi_dadd")
    assert not any(FLOAT_HELPER.match(s) for s in ("__aeabi_lmul", "__aeabi_llsl", "__aeabi_lasr", "__aeabi_uldivmod",
                                                   "__aeabi_idiv", "__clzsi2", "__aeabi_memcpy"))
