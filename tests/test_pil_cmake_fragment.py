"""The CMake integration fragment (firmware/crmgen.cmake) builds a firmware image equivalent to the Make
one (firmware/crmgen.mk, used by firmware/image.mk): the example project firmware/cmake/ links the same
PIL program against the library crmgen_add_library() makes from the manifest, and under QEMU it produces
the host twin's outputs bit for bit."""

from __future__ import annotations

import shutil
import subprocess
import sys
from pathlib import Path
import tools

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "firmware" / "tools"))
import fw_pil as pil  # noqa: E402

FW = ROOT / "build" / "fw"


def test_pil_image_built_with_the_cmake_fragment_matches_the_host_twin():
    tools.need("make", "cmake", "arm-none-eabi-gcc", "qemu-system-arm")
    r = subprocess.run(["make", "-s", "--no-print-directory", "build/fw/glue-float32/fw_axes.h",
                        "build/fw/host-float32/image.elf", "fw-plugin"], cwd=ROOT, capture_output=True, text=True)
    assert r.returncode == 0, r.stdout + r.stderr
    out = FW / "cmake-float32"
    shutil.rmtree(out, ignore_errors=True)
    cfg = subprocess.run(["cmake", "-S", str(ROOT / "firmware" / "cmake"), "-B", str(out),
                          f"-DCMAKE_TOOLCHAIN_FILE={ROOT / 'firmware' / 'cmake' / 'arm-none-eabi-m4.cmake'}",
                          f"-DCRMGEN_GEN_DIR={FW / 'gen-float32'}", f"-DFW_GLUE_DIR={FW / 'glue-float32'}"],
                         capture_output=True, text=True)
    assert cfg.returncode == 0, cfg.stdout + cfg.stderr
    assert "crmgen: flight_control from" in cfg.stdout
    bld = subprocess.run(["cmake", "--build", str(out)], capture_output=True, text=True)
    assert bld.returncode == 0, bld.stdout + bld.stderr
    build, cmp, run = pil.pil_run("float32", "m4", 400, elf=out / "pil_image.elf")
    assert cmp.identical, cmp.first
    assert run.summary["ticks"] == 400
