"""The codegen manifest's one reader (generator/contract.py): axis order, roles, the period, the design's hash,
and its one-line errors. That no consumer reads order or roles around it: tests/test_architecture.py."""

import copy
import json
import re
from pathlib import Path

import pytest

from generator import contract, model

ROOT = Path(__file__).resolve().parents[1]
GOLDEN = ROOT / "tests" / "golden"
TWO_AXES = GOLDEN / "fixed" / "linearized" / "manifest.json"


def _two_axes() -> dict:
    return json.loads(TWO_AXES.read_text())


def _toml_axis_order(path: Path) -> list[str]:
    """The [axes.NAME] tables of a design file in the order they are written (read as text: an independent
    answer to the TOML parser's, which the generator uses)."""
    names = []
    for line in path.read_text().splitlines():
        m = re.match(r"\[axes\.([A-Za-z_][A-Za-z0-9_]*)\]\s*$", line.strip())
        if m and m.group(1) not in names:
            names.append(m.group(1))
    return names


def test_reader_gives_axes_in_the_design_files_order_not_sorted_by_name():
    m = contract.read(TWO_AXES)
    assert m.names == ["longitudinal", "lateral"]          # sorted by name it would be lateral first
    assert m.names == _toml_axis_order(ROOT / "vehicles" / m.design_file)


def test_manifest_lists_the_axes_in_order_each_object_naming_its_axis():
    data = _two_axes()
    assert data["manifest_schema"] == 3 and "axis_order" not in data
    assert [a["name"] for a in data["axes"]] == _toml_axis_order(ROOT / "vehicles" / data["design_file"])
    m = contract.parse(data, "gen/manifest.json")
    assert [m.axis(n).raw is a for n, a in zip(m.names, data["axes"])] == [True, True]


def test_reader_follows_the_list_order_whatever_it_is():
    data = _two_axes()
    data["axes"].reverse()
    m = contract.parse(data, "gen/manifest.json")
    assert m.names == ["lateral", "longitudinal"] and (m.index("longitudinal"), m.index("lateral")) == (1, 0)


def test_reader_reports_each_axis_role_and_the_position_of_a_role():
    m = contract.read(TWO_AXES)
    assert [(a.name, a.role) for a in m.axes] == [("longitudinal", "longitudinal"), ("lateral", "lateral")]
    assert (m.index("longitudinal"), m.index("lateral")) == (0, 1)
    one = contract.read(GOLDEN / "float32" / "manifest.json")
    assert one.index("longitudinal") == 0 and one.index("lateral") == -1


def test_reader_gives_signal_names_units_and_fixed_point_formats_of_an_axis():
    ax = contract.read(TWO_AXES).axis("longitudinal")
    assert ax.names("u") == ["elevator"] and ax.names("z") == ["q"]
    assert ax.signals["y"][0]["unit"] == "rad/s" and (ax.signals["u"][0]["min"], ax.signals["u"][0]["max"]) == \
        (-30.0, 30.0)
    assert isinstance(ax.formats["theta"][0]["frac_bits"], int)
    assert (ax.prefix, ax.header, ax.source) == ("ghv_lon", "ghv_lon.h", "ghv_lon.c")


def test_period_is_the_whole_microseconds_of_the_design_rate_and_the_sha_is_the_canonical_designs():
    m = contract.read(TWO_AXES)
    assert m.period_us * m.rate_hz == 1e6 and m.period_us == 2500
    assert m.design_sha256 == model.load(ROOT / "vehicles" / m.design_file).sha256
    assert m.runtime_abi >= 1 and m.numeric == "fixed"


def test_reader_lists_the_files_and_the_c_sources_a_build_compiles_with_only_the_back_ends_runtime():
    for numeric, m in (("fixed", contract.read(TWO_AXES)),
                       ("float32", contract.read(GOLDEN / "float32" / "linearized" / "manifest.json"))):
        assert m.files == tuple(f["path"] for f in json.loads(Path(m.path).read_text())["files"])
        assert m.sources == ("ghv_lat.c", "ghv_lon.c", f"crm_runtime_{numeric}.c")
        assert m.runtime_sources == (f"crm_runtime_{numeric}.c",)
        assert {"crm_runtime.h", f"crm_runtime_{numeric}.h"} <= set(m.files)
        assert not any("float32" in f for f in m.files) if numeric == "fixed" else \
            not any("fixed" in f for f in m.files)


def test_unknown_axis_is_a_one_line_error_naming_the_file():
    m = contract.read(TWO_AXES)
    with pytest.raises(contract.ManifestError, match=r"manifest\.json: axes: no axis 'roll'"):
        m.axis("roll")


def _error(data: dict) -> str:
    with pytest.raises(contract.ManifestError) as exc:
        contract.parse(data, "gen/manifest.json")
    msg = str(exc.value)
    assert "\n" not in msg
    return msg


def _with(change) -> dict:
    d = copy.deepcopy(_two_axes())
    change(d)
    return d


def _schema2(d: dict) -> None:
    """The same manifest as schema 2 wrote it: axes an object keyed by name, their order in axis_order."""
    d["axis_order"] = [a["name"] for a in d["axes"]]
    d["axes"] = {a.pop("name"): a for a in d["axes"]}
    d["manifest_schema"] = 2


@pytest.mark.parametrize("change, message", [
    (lambda d: d.pop("manifest_schema"), "gen/manifest.json: manifest_schema: None, this crmgen reads 3"),
    (lambda d: d.update(manifest_schema=1), "gen/manifest.json: manifest_schema: 1, this crmgen reads 3"),
    (_schema2, "gen/manifest.json: manifest_schema: 2, this crmgen reads 3 (regenerate with `crmgen codegen`)"),
    (lambda d: d.pop("axes"), "gen/manifest.json: axes: missing"),
    (lambda d: d.update(axes={"lateral": d["axes"][1]}), "gen/manifest.json: axes: expected list, got {"),
    (lambda d: d.update(axes=[]), "gen/manifest.json: axes: no axes"),
    (lambda d: d["axes"].__setitem__(1, "lateral"), "gen/manifest.json: axes[1]: expected an object, got \"lateral\""),
    (lambda d: d["axes"][1].pop("name"), "gen/manifest.json: axes[1].name: missing"),
    (lambda d: d["axes"][1].update(name="longitudinal"), "gen/manifest.json: axes[1].name: 'longitudinal' twice"),
    (lambda d: d["axes"][1].pop("role"), "gen/manifest.json: axes[1].role: missing"),
    (lambda d: d["axes"][1].update(role="yaw"), "axes[1].role: 'yaw' is not one of longitudinal"),
    (lambda d: d["axes"][1].update(role="longitudinal"), "axes[1].role: two axes of role"),
    (lambda d: d.update(period_us=2499), "gen/manifest.json: period_us: 2499 is not the period of rate_hz 400"),
    (lambda d: d.update(period_us=2500.0), "gen/manifest.json: period_us: expected int, got 2500.0"),
    (lambda d: d.update(rate_hz=True), "gen/manifest.json: rate_hz: expected int or float, got true"),
    (lambda d: d.update(design_sha256="ABC"), "gen/manifest.json: design_sha256: must be 64 lower-case hex"),
    (lambda d: d.update(numeric="double"), "gen/manifest.json: numeric: 'double' is not float32 or fixed"),
    (lambda d: d["axes"][0]["signals"].pop("z"), "axes[0].signals.z: missing"),
    (lambda d: d["axes"][0]["signals"]["y"][0].pop("name"), "axes[0].signals.y[0]: needs"),
    (lambda d: d["axes"][0].pop("formats"), "axes[0].formats: missing"),
    (lambda d: d["axes"][1]["formats"].pop("theta"), "axes[1].formats.theta[0].frac_bits: missing"),
    (lambda d: d.pop("files"), "gen/manifest.json: files: missing"),
    (lambda d: d["files"][0].pop("path"), "gen/manifest.json: files[0].path: needs a file name"),
    (lambda d: d["files"][1].update(path="../c_runtime/crm_runtime.h"), "files[1].path: needs a file name in the"),
])
def test_malformed_manifest_is_a_one_line_error_naming_file_and_key(change, message):
    assert message in _error(_with(change))


def test_missing_and_broken_files_are_one_line_errors(tmp_path):
    with pytest.raises(contract.ManifestError, match=r"manifest\.json: no codegen manifest; run `crmgen codegen"):
        contract.read(tmp_path)
    (tmp_path / "manifest.json").write_text("{not json")
    with pytest.raises(contract.ManifestError, match=r"manifest\.json: not JSON \(.*line 1\)"):
        contract.read(tmp_path)


def test_codegen_writes_the_axes_in_design_order_with_roles(tmp_path):
    from codegen_harness import LINEARIZED, linearized_design
    from generator.codegen.generate import generate
    from generator.codegen.render import write_outputs

    gen = generate(linearized_design(), numeric="float32")
    write_outputs(tmp_path, gen.files, gen.manifest, gen.record_text)
    m = contract.read(tmp_path)
    design = ROOT / LINEARIZED
    assert m.names == _toml_axis_order(design)
    assert [a.role for a in m.axes] == [contract.role_of(n) for n in m.names]
    assert m.period_us == model.period_us(model.load(design).rate_hz)
