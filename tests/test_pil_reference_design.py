"""The PIL reference (firmware/tools/fw_pil.py) models the controller the firmware was generated from: it is built
from the design record codegen wrote beside the code, and a record that is missing, changed since codegen, or of
another design is refused in one line before any model is built."""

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

from codegen_harness import ghv_generated, write  # noqa: E402
from generator import record  # noqa: E402


@pytest.fixture()
def gen(tmp_path):
    return write(ghv_generated("fixed"), tmp_path / "gen")


def _reference(gen_dir: Path):
    build = pil.load_build("fixed", gen_dir)
    return pil.reference_outputs(build, np.zeros(4, dtype=np.uint32), np.zeros((3, 4), dtype=np.uint32))


def test_reference_is_built_from_the_record_beside_the_code(gen):
    build = pil.load_build("fixed", gen)
    assert pil.design_record(build) == record.read(ROOT / "vehicles" / "ghv_m6_80kft.record.json")
    assert _reference(gen).shape == (3, 2)


def test_reference_refuses_a_record_changed_since_codegen(gen):
    rp = gen / "design.record.json"
    rec = record.read(rp)
    rec["axes"]["longitudinal"]["L"][0][0] *= 1.5
    record.write(rec, rp)
    with pytest.raises(pil.PilError) as exc:
        _reference(gen)
    msg = str(exc.value)
    assert "\n" not in msg and msg.startswith(f"{rp}: not the design record the manifest lists")


def test_reference_refuses_a_record_of_another_design(gen):
    other = ROOT / "vehicles" / "ghv_m6_80kft_linearized.record.json"
    shutil.copyfile(other, gen / "design.record.json")
    manifest = json.loads((gen / "manifest.json").read_text())
    for f in manifest["files"]:
        if f["path"] == "design.record.json":
            f["sha256"] = record.sha256(record.read(other))
    (gen / "manifest.json").write_text(json.dumps(manifest))
    with pytest.raises(pil.PilError, match=r"design\.record\.json: a record of another design"):
        _reference(gen)


def test_reference_reports_a_missing_record_in_one_line(gen):
    (gen / "design.record.json").unlink()
    with pytest.raises(pil.PilError, match=r"design\.record\.json: missing \(the manifest names it"):
        _reference(gen)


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
