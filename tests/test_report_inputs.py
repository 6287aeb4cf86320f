"""What `crmgen report` reads, without a browser: generated files checked against their manifest, flight code
of another design named, malformed inputs refused with one line naming the file."""

from __future__ import annotations

import hashlib
import json
import shutil

import pytest

from campaign_support import gen

from generator.cli import main as crmgen
from review import inputs, page


@pytest.fixture(scope="module")
def gen_copy(tmp_path_factory):
    d = tmp_path_factory.mktemp("gen") / "float32"
    shutil.copytree(gen("float32"), d)
    return d


def test_generated_files_are_hashed_again_on_disk(gen_copy):
    fc = inputs.load_gen(gen_copy, "--gen")
    m = json.loads((gen_copy / "manifest.json").read_text())
    assert [f.path for f in fc.files] == [e["path"] for e in m["files"]]
    for f in fc.files:
        data = (gen_copy / f.path).read_bytes()
        assert (f.size_bytes, f.sha256_disk) == (len(data), hashlib.sha256(data).hexdigest())
        assert f.sha256_disk == f.sha256_manifest


def test_a_changed_generated_file_and_flight_code_of_another_design_are_open_warnings(gen_copy, tmp_path,
                                                                                        ghv_design):
    d = tmp_path / "g"
    shutil.copytree(gen_copy, d)
    src = d / "ghv_lat.c"
    src.write_text(src.read_text() + "/* edited by hand */\n")
    (d / "ghv_lon.h").unlink()
    fc = page._flight_code(ghv_design, inputs.load_gen(d, "--gen"))
    warnings = page.open_warnings(ghv_design, [], [fc])
    # the SIL's flight code comes from the linearised design, not from the Appendix as printed
    assert any("generated from another design" in w and "ghv_m6_80kft_linearized.toml" in w for w in warnings)
    changed = [w for w in warnings if "changed since codegen" in w]
    assert len(changed) == 1 and "ghv_lat.c" in changed[0] and "ghv_lon.h" in changed[0]
    assert {f["path"]: f["sha256"] for f in fc["files"]}["ghv_lon.h"] == "missing"


@pytest.mark.parametrize("where,text,expect", [
    ("campaign", "{", "not JSON"),
    ("campaign", '{"campaign": "x"}', "not a campaign summary"),
    ("sil", "[1,", "not JSON"),
])
def test_a_malformed_result_file_is_refused_naming_it(where, text, expect, tmp_path, capsys):
    folder = tmp_path / where
    f = folder / ("summary.json" if where == "campaign" else "run_a/metrics.json")
    f.parent.mkdir(parents=True)
    f.write_text(text)
    design = tmp_path / "d.json"
    design.write_text(json.dumps({"vehicle": "v", "design_file": "d.toml", "design_sha256": "0", "rate_hz": 1,
                                  "axes": {}}))
    assert crmgen(["report", str(design), f"--{where}", str(folder), "-o", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and str(f) in err[0] and expect in err[0]
