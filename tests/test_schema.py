"""The input files' schemas: the committed JSON Schemas and the README's key table are the generated ones, every
committed input file is valid against the JSON Schema .taplo.toml associates it with, and the JSON Schemas
refuse what the loaders refuse (checked by a JSON Schema validator of its own here, independent of pydantic)."""

from __future__ import annotations

import copy
import math
import re
import tomllib
from pathlib import Path

import pytest

from generator import cli, tomlio
from sil.schema import KINDS, docs, file_name, json_schema, json_text

ROOT = Path(__file__).resolve().parents[1]
SCHEMAS = ROOT / "docs" / "schema"
#: The Markdown files with generated key tables, and which.
READMES = {"README.md": ["design"], "sil/README.md": ["scenario", "faults"], "campaigns/README.md": ["campaign"]}


# ---- a JSON Schema validator (draft 2020-12, the keywords the schemas use; any other is an error) -------------

IGNORED = {"$schema", "title", "description", "default", "$defs", "discriminator"}


def errors(schema: dict, value, root: dict | None = None, where: str = "") -> list[str]:
    """Every violation of ``schema`` by ``value``, as "<where>: <keyword>"."""
    root = root if root is not None else schema
    out: list[str] = []
    for kw, arg in schema.items():
        if kw in IGNORED:
            continue
        if kw == "$ref":
            target = root
            for part in arg.removeprefix("#/").split("/"):
                target = target[part]
            out += errors(target, value, root, where)
        elif kw == "type":
            ok = {"object": isinstance(value, dict), "array": isinstance(value, list),
                  "string": isinstance(value, str), "boolean": isinstance(value, bool),
                  "integer": isinstance(value, int) and not isinstance(value, bool),
                  "number": isinstance(value, (int, float)) and not isinstance(value, bool),
                  "null": value is None}[arg]
            if not ok:
                return out + [f"{where}: type {arg}"]
        elif kw == "enum":
            if not any(value == v and type(value) is type(v) for v in arg):
                out.append(f"{where}: enum")
        elif kw == "const":
            if not (value == arg and type(value) is type(arg)):
                out.append(f"{where}: const")
        elif kw == "properties":
            if isinstance(value, dict):
                for k, sub in arg.items():
                    if k in value:
                        out += errors(sub, value[k], root, f"{where}.{k}")
        elif kw == "additionalProperties":
            if isinstance(value, dict):
                for k in value:
                    if k not in schema.get("properties", {}):
                        if arg is False:
                            out.append(f"{where}.{k}: additionalProperties")
                        elif isinstance(arg, dict):
                            out += errors(arg, value[k], root, f"{where}.{k}")
        elif kw == "required":
            if isinstance(value, dict):
                out += [f"{where}.{k}: required" for k in arg if k not in value]
        elif kw == "items":
            if isinstance(value, list):
                start = len(schema.get("prefixItems", []))
                for i, v in enumerate(value[start:], start):
                    out += errors(arg, v, root, f"{where}[{i}]")
        elif kw == "prefixItems":
            if isinstance(value, list):
                for i, (sub, v) in enumerate(zip(arg, value)):
                    out += errors(sub, v, root, f"{where}[{i}]")
        elif kw in ("minItems", "maxItems", "minLength", "uniqueItems"):
            if kw == "minItems" and isinstance(value, list) and len(value) < arg:
                out.append(f"{where}: minItems")
            if kw == "maxItems" and isinstance(value, list) and len(value) > arg:
                out.append(f"{where}: maxItems")
            if kw == "minLength" and isinstance(value, str) and len(value) < arg:
                out.append(f"{where}: minLength")
            if kw == "uniqueItems" and arg and isinstance(value, list) and len(set(map(repr, value))) < len(value):
                out.append(f"{where}: uniqueItems")
        elif kw in ("minimum", "maximum", "exclusiveMinimum", "exclusiveMaximum"):
            if isinstance(value, (int, float)) and not isinstance(value, bool) and not math.isnan(value):
                bad = {"minimum": value < arg, "maximum": value > arg, "exclusiveMinimum": value <= arg,
                       "exclusiveMaximum": value >= arg}[kw]
                if bad:
                    out.append(f"{where}: {kw}")
        elif kw == "anyOf":
            if all(errors(sub, value, root, where) for sub in arg):
                out.append(f"{where}: anyOf")
        elif kw == "oneOf":
            if sum(not errors(sub, value, root, where) for sub in arg) != 1:
                out.append(f"{where}: oneOf")
        elif kw == "allOf":
            for sub in arg:
                out += errors(sub, value, root, where)
        elif kw == "not":
            if not errors(arg, value, root, where):
                out.append(f"{where}: not")
        elif kw == "if":
            branch = "then" if not errors(arg, value, root, where) else "else"
            if branch in schema:
                out += errors(schema[branch], value, root, where)
        elif kw in ("then", "else"):
            continue
        else:
            raise AssertionError(f"the schema uses the keyword {kw!r}, which this validator does not implement")
    return out


def _validate_with_jsonschema(schema: dict, doc: dict) -> list[str] | None:
    """The jsonschema package's verdict too, where it is installed (None where it is not)."""
    try:
        import jsonschema
    except ModuleNotFoundError:
        return None
    return [e.message for e in jsonschema.Draft202012Validator(schema).iter_errors(doc)]


# ---- the Taplo association --------------------------------------------------------------------------------

def _glob(pattern: str) -> re.Pattern:
    out = ""
    i = 0
    while i < len(pattern):
        if pattern.startswith("**/", i):
            out += "(?:.*/)?"
            i += 3
        elif pattern[i] == "*":
            out += "[^/]*"
            i += 1
        elif pattern[i] == "?":
            out += "[^/]"
            i += 1
        else:
            out += re.escape(pattern[i])
            i += 1
    return re.compile(out + r"\Z")


def _taplo() -> dict:
    return tomllib.loads((ROOT / ".taplo.toml").read_text())


def _schema_of(rel: str) -> str:
    """The schema file .taplo.toml gives the file at ``rel`` (exactly one rule must apply)."""
    hits = [r["schema"]["path"] for r in _taplo()["rule"]
            if any(_glob(p).match(rel) for p in r["include"]) and not any(_glob(p).match(rel)
                                                                         for p in r.get("exclude", []))]
    assert len(hits) == 1, (rel, hits)
    return hits[0]


def _input_files() -> list[str]:
    files = set()
    for pattern in _taplo()["include"]:
        files |= {str(p.relative_to(ROOT)) for p in ROOT.glob(pattern) if p.is_file()}
    return sorted(files)


def test_glob_matches_as_taplo_globs_do():
    assert _glob("scenarios/**/*.toml").match("scenarios/a.toml")
    assert _glob("scenarios/**/*.toml").match("scenarios/f16/faults/x.toml")
    assert not _glob("vehicles/*.toml").match("vehicles/sub/x.toml")
    assert _glob("scenarios/**/faults/f*.toml").match("scenarios/faults/f01_rates_dropout.toml")
    assert not _glob("scenarios/**/faults/f*.toml").match("scenarios/faults/base_level_uncertain_adaptive.toml")


# ---- the tests --------------------------------------------------------------------------------------------

@pytest.mark.parametrize("kind", list(KINDS))
def test_committed_json_schema_is_the_generated_one(kind):
    assert (SCHEMAS / file_name(kind)).read_text() == json_text(kind), \
        "regenerate with `crmgen schema`"


def test_crmgen_schema_writes_the_committed_files_and_check_sees_a_stale_one(tmp_path, capsys):
    assert cli.main(["schema", "--out", str(tmp_path)]) == 0
    for kind in KINDS:
        assert (tmp_path / file_name(kind)).read_bytes() == (SCHEMAS / file_name(kind)).read_bytes()
    readmes = [a for r in READMES for a in ("--readme", str(ROOT / r))]
    assert cli.main(["schema", "--out", str(tmp_path), "--check", *readmes]) == 0
    (tmp_path / "scenario.schema.json").write_text("{}\n")
    capsys.readouterr()
    assert cli.main(["schema", "--out", str(tmp_path), "--check"]) == 1
    assert "scenario.schema.json: differs from the generated one" in capsys.readouterr().out
    assert cli.main(["schema", "--out", str(tmp_path / "nope")]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("crmgen: schema: --out ") and "\n" not in err


@pytest.mark.parametrize("readme", sorted(READMES))
def test_readme_key_tables_are_the_generated_ones(readme):
    path = ROOT / readme
    assert docs.tables_in(path) == READMES[readme]
    assert docs.check(path) == [], f"regenerate with `crmgen schema --readme {readme}`"


def test_key_table_has_a_row_per_leaf_key_with_its_bounds_and_default():
    rows = {k: (v, d) for k, v, d in docs.rows("design")}
    assert rows["axes.NAME.tuning.q_eps_factor"][0] == "number > 1; default 1.05"
    assert rows["axes.NAME.requirements.effectiveness"][0] == "number in (0, 1]; default 0.5"
    assert rows["axes.NAME.tuning.L.objective"][0] == '"kalman" or "feasibility"; default "kalman"'
    assert rows["flight_code.rate_hz"][0] == "number > 0"
    # every key a design model has is in the table
    from generator.schema import design

    def keys(model, prefix):
        for name, f in model.model_fields.items():
            key = f"{prefix}{f.alias or name}"
            yield key
            sub = getattr(f.annotation, "model_fields", None)
            if sub is not None:
                yield from keys(f.annotation, key + ".")

    table = {k.strip("[]") for k in rows}
    assert set(keys(design.Axis, "axes.NAME.")) <= table
    assert set(keys(design.Design, "")) - {"axes"} <= table


@pytest.mark.parametrize("rel", _input_files())
def test_every_committed_input_file_is_valid_against_its_json_schema(rel):
    schema_path = _schema_of(rel)
    kind = Path(schema_path).name.removesuffix(".schema.json")
    schema = json_schema(kind)
    doc = tomllib.loads((ROOT / rel).read_text())
    assert errors(schema, doc) == [], rel
    assert _validate_with_jsonschema(schema, doc) in (None, [])


def test_every_kind_has_files_and_every_file_loads():
    """The association covers each kind, and each file's own loader accepts it."""
    from generator import model
    from sil import faults, scenario
    from sil.campaign import config

    by_kind: dict[str, list[str]] = {}
    for rel in _input_files():
        by_kind.setdefault(Path(_schema_of(rel)).name.removesuffix(".schema.json"), []).append(rel)
    assert set(by_kind) == set(KINDS)
    load = {"design": model.load, "scenario": scenario.load, "campaign": config.load, "faults": faults.load}
    for kind, files in by_kind.items():
        for rel in files:
            load[kind](ROOT / rel)


MUTATIONS = [
    ("design", "vehicles/ghv_m6_80kft.toml", lambda d: d["axes"]["lateral"]["adaptive"].update(omgea=1.0)),
    ("design", "vehicles/ghv_m6_80kft.toml", lambda d: d["flight_code"].update(rate_hz="400")),
    ("design", "vehicles/ghv_m6_80kft.toml", lambda d: d["axes"]["lateral"]["tuning"].update(q_eps_factor=1.0)),
    ("design", "vehicles/ghv_m6_80kft.toml", lambda d: d["axes"]["lateral"].pop("Bp")),
    ("design", "vehicles/ghv_m6_80kft.toml", lambda d: d["axes"]["lateral"]["tuning"].update(L={"objective": "x"})),
    ("design", "vehicles/ghv_m6_80kft.toml", lambda d: d["axes"]["lateral"]["adaptive"].update(lambda_sign=[1, 0])),
    ("scenario", "scenarios/c_uncertain_adaptive.toml", lambda d: d["plant"].update(mass_scale=3.0)),
    ("scenario", "scenarios/c_uncertain_adaptive.toml", lambda d: d["fcu"].update(adapt=1)),
    ("scenario", "scenarios/c_uncertain_adaptive.toml", lambda d: d.update(schema=2)),
    ("scenario", "scenarios/c_uncertain_adaptive.toml", lambda d: d["diverged"].update(nonfinite=False)),
    ("campaign", "campaigns/ghv_roll45.toml", lambda d: d["dispersions"].update(cg_shift=1.0)),
    ("campaign", "campaigns/ghv_roll45.toml", lambda d: d["dispersions"].update(cl_scale={"dist": "gauss"})),
    ("campaign", "campaigns/ghv_roll45.toml", lambda d: d["engine"].update(batch_size=0)),
    ("campaign", "campaigns/ghv_roll45.toml", lambda d: d.update(controllers=["baseline", "mrac"])),
    ("faults", "scenarios/faults/f01_rates_dropout.toml", lambda d: d["fault"][0].update(colour=3)),
    ("faults", "scenarios/faults/f01_rates_dropout.toml", lambda d: d["fault"][0].update(kind="repeat",
                                                                                         frame="ALL")),
    ("faults", "scenarios/faults/f01_rates_dropout.toml", lambda d: d["expect"].update(outcome="crashes")),
]


@pytest.mark.parametrize("kind, rel, edit", MUTATIONS)
def test_json_schema_refuses_what_the_loader_refuses(kind, rel, edit, tmp_path):
    from generator.errors import CrmgenError
    from generator import model
    from sil import faults, scenario
    from sil.campaign import config

    doc = tomllib.loads((ROOT / rel).read_text())
    bad = copy.deepcopy(doc)
    edit(bad)
    schema = json_schema(kind)
    assert errors(schema, doc) == [] and errors(schema, bad) != []
    verdict = _validate_with_jsonschema(schema, bad)
    assert verdict is None or verdict
    # the loader, reading the same document (its relative paths made absolute) from a file of its own
    for key in ("scenario", "design", "base"):
        if isinstance(bad.get(key), str):
            bad[key] = str((ROOT / rel).parent / bad[key])
    f = tmp_path / "bad.toml"
    f.write_text(tomlio.dumps(bad))
    load = {"design": model.load, "scenario": scenario.load, "campaign": config.load, "faults": faults.load}
    with pytest.raises(CrmgenError) as exc:
        load[kind](f)
    assert str(exc.value).startswith(f"{f}: ") and "\n" not in str(exc.value)


@pytest.mark.parametrize("rel, edit, line", [
    ("vehicles/ghv_m6_80kft.toml", lambda d: d["axes"]["longitudinal"]["lqr"].update(Q=[0.0, "x", 1.0]),
     "axes.longitudinal.lqr.Q[1]: expected a number, got str 'x'"),
    ("vehicles/ghv_m6_80kft.toml", lambda d: d["axes"]["lateral"]["adaptive"].update(omgea=1.0),
     "axes.lateral.adaptive.omgea: unknown key (known: deadzone, gamma, lambda_sign, omega, theta_max)"),
    ("scenarios/c_uncertain_adaptive.toml", lambda d: d["setpoint"][1].update(phi_deg=200.0),
     "setpoint[1].phi_deg: must be <= 180, got 200"),
    ("scenarios/faults/f01_rates_dropout.toml", lambda d: d["fault"][0].update(colour=3),
     "fault[0].colour: unknown key (known: frame, kind, t_end_s, t_start_s)"),
    ("scenarios/faults/f01_rates_dropout.toml", lambda d: d["fault"][0].update(kind="dorp"),
     "fault[0].kind: expected one of drop, repeat, "),
    ("campaigns/ghv_roll45.toml", lambda d: d["dispersions"]["initial"].update(phi_deg={"dist": "uniform",
                                                                                        "low": 0.0}),
     "dispersions.initial.phi_deg.high: missing key"),
])
def test_a_message_names_the_key_path_as_the_file_writes_it(rel, edit, line, tmp_path):
    from generator.errors import CrmgenError
    from generator import model
    from sil import faults, scenario
    from sil.campaign import config

    doc = tomllib.loads((ROOT / rel).read_text())
    edit(doc)
    for key in ("scenario", "design", "base"):
        if isinstance(doc.get(key), str):
            doc[key] = str((ROOT / rel).parent / doc[key])
    f = tmp_path / "bad.toml"
    f.write_text(tomlio.dumps(doc))
    load = {"vehicles": model.load, "scenarios": faults.load if "/faults/" in rel else scenario.load,
            "campaigns": config.load}[rel.split("/")[0]]
    with pytest.raises(CrmgenError) as exc:
        load(f)
    assert str(exc.value).startswith(f"{f}: {line}")
