"""The PIL reference (firmware/tools/fw_pil.py) models the controller of the design the firmware was generated from:
a design file whose canonical SHA-256 differs from the manifest's is refused before any synthesis."""

from __future__ import annotations

import json
import shutil
import sys
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "firmware" / "tools"))
import fw_pil as pil  # noqa: E402

from generator import model  # noqa: E402

GOLDEN = ROOT / "tests" / "golden" / "fixed" / "manifest.json"


def _build_with_design(tmp_path: Path, design: Path):
    manifest = json.loads(GOLDEN.read_text())
    manifest["design_file"] = str(design)
    (tmp_path / "manifest.json").write_text(json.dumps(manifest))
    return pil.load_build("fixed", tmp_path)


def test_reference_refuses_a_design_file_changed_since_codegen(tmp_path):
    design = tmp_path / "ghv.toml"
    text = (ROOT / "vehicles" / "ghv_m6_80kft.toml").read_text()
    design.write_text(text.replace('description = "GHV at Mach 6', 'description = "Edited GHV at Mach 6', 1))
    assert model.load(design).sha256 != json.loads(GOLDEN.read_text())["design_sha256"]   # really another design
    build = _build_with_design(tmp_path, design)
    with pytest.raises(pil.PilError) as exc:
        pil.reference_outputs(build, np.zeros(8, dtype=np.uint32), np.zeros((1, 8), dtype=np.uint32))
    msg = str(exc.value)
    assert "\n" not in msg and msg.startswith(f"{design}: design sha256 ")
    assert "differs from the manifest's 5f2edacf85d8" in msg


def test_reference_accepts_the_design_file_the_manifest_names(tmp_path):
    design = tmp_path / "ghv.toml"
    shutil.copyfile(ROOT / "vehicles" / "ghv_m6_80kft.toml", design)
    build = _build_with_design(tmp_path, design)
    pil.check_design_matches(design, build.manifest)     # the same canonical design: no error


def test_reference_reports_a_missing_design_file_in_one_line(tmp_path):
    build = _build_with_design(tmp_path, tmp_path / "gone.toml")
    with pytest.raises(pil.PilError, match=r"gone\.toml"):
        pil.check_design_matches(tmp_path / "gone.toml", build.manifest)


def test_firmware_axis_list_follows_the_manifest_order_and_refuses_an_old_manifest(tmp_path):
    import subprocess

    two = ROOT / "tests" / "golden" / "fixed" / "linearized" / "manifest.json"
    out = tmp_path / "fw_axes.h"
    r = subprocess.run([sys.executable, str(ROOT / "firmware" / "tools" / "fw_axes.py"), str(two), str(out)],
                       capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    assert "#define FW_AXES(X) X(ghv_lon, GHV_LON) X(ghv_lat, GHV_LAT)\n" in out.read_text()
    old = json.loads(two.read_text())
    old["manifest_schema"] = 2
    old["axis_order"] = [a["name"] for a in old["axes"]]
    old["axes"] = {a.pop("name"): a for a in old["axes"]}      # as schema 2 wrote it
    (tmp_path / "manifest.json").write_text(json.dumps(old))
    r = subprocess.run([sys.executable, str(ROOT / "firmware" / "tools" / "fw_axes.py"), str(tmp_path / "manifest.json"),
                        str(out)], capture_output=True, text=True)
    assert r.returncode == 2 and r.stderr.count("\n") == 1
    assert r.stderr.startswith(f"fw_axes.py: {tmp_path / 'manifest.json'}: manifest_schema: 2, this crmgen reads 3")
