"""The back-end registry (generator/codegen/backends): the built-in back-ends are found by themselves, and a back-end
written in one module outside the generator (tests/backend_double.py and its files) is registered at run time,
generated for both axes of vehicles/ghv_m6_80kft_linearized.toml, compiled with gcc and run back-to-back:

* against its own reference model (the float64 model on the same step matrices): commands within 1e-9 deg and
  every status word equal (double rounding against numpy's sums of the same products);
* against the float32 back-end's compiled step on the same inputs: commands within 2e-3 deg, the float32 tolerance
  of tests/test_codegen_backtoback.py, and the status words equal on at least 99 % of the steps.
"""

from __future__ import annotations

import subprocess
from importlib.metadata import EntryPoint

import numpy as np
import pytest

import backend_double
import tools
from codegen_harness import LINEARIZED, STEP_DRIVER, WARN, closed_loop_sequence, committed_record, sequences, write
from generator import contract, record
from generator.codegen import backends
from generator.codegen.generate import flight_axis, generate
from generator.codegen.ir import step_matrices
from generator.errors import CrmgenError

STEPS = 1200
KINDS = ("random", "saturating", "faults", "closed_loop")


@pytest.fixture(scope="module")
def double():
    backends.register(backend_double.BACKEND)
    yield backend_double.BACKEND
    backends.unregister(backend_double.BACKEND.name)


@pytest.fixture(scope="module")
def rec(double):
    """The committed record with the double back-end's figures added from its own discrete matrices."""
    return record.with_backend(committed_record(LINEARIZED), double.name)


def _compile(gen, prefix: str, man: contract.Manifest, out_dir):
    """The axis compiled with the step driver (gcc, every warning an error)."""
    exe = out_dir / f"{prefix}_{man.numeric}_driver"
    subprocess.run(["gcc", *WARN, "-O2", f'-DHEADER="{prefix}.h"', f"-DPFX={prefix}", "-DSTEP_DRIVER_WRITE_OUTPUTS",
                    "-I", str(gen), str(STEP_DRIVER), str(gen / f"{prefix}.c"),
                    *[str(gen / s) for s in man.runtime_sources], "-o", str(exe), "-lm"], check=True)
    return exe


def _drive(exe, Y, Z, A, dtype, nu: int):
    """The compiled step run on (Y, Z, A), one record per step: (U, status)."""
    data = b"".join(np.asarray(Y[k], dtype).tobytes() + np.asarray(Z[k], dtype).tobytes() +
                    np.int32(1 if A[k] else 0).tobytes() for k in range(len(A)))
    raw = subprocess.run([str(exe)], input=data, capture_output=True, check=True).stdout
    rows = np.frombuffer(raw, dtype=np.dtype([("u", dtype, (nu,)), ("status", "<u4")]))
    assert len(rows) == len(A)
    return rows["u"].astype(float), rows["status"].astype(int)


def _runs(rec, axis: str):
    d, _ = flight_axis(rec, axis, "double")
    zstep = 0.05 * float(np.min(d.z_max - d.z_min))
    out = {kind: sequences(d, STEPS, 7, kind) for kind in KINDS[:3]}
    model = backend_double.BACKEND.quantised_model(d, None, step_matrices(d))[0]   # its own reference model
    out["closed_loop"] = closed_loop_sequence(d, model, STEPS, zstep, 1e-4, 7)
    return d, model, out


def test_the_built_in_back_ends_are_found_by_the_registry_and_the_first_is_the_default():
    names = backends.names()
    assert names[:2] == ("float32", "fixed") and backends.default().name == "float32"
    assert {b.name: b.runtime_sources() for b in backends.all_backends()}["fixed"] == ["crm_runtime_fixed.c"]
    with pytest.raises(CrmgenError, match=r"^--numeric: expected one of float32, fixed.*, got 'q7'$"):
        backends.get("q7")
    with pytest.raises(CrmgenError, match="registered twice"):
        backends.register(type(backends.get("fixed"))())


def test_a_back_end_declared_in_the_entry_point_group_is_found(monkeypatch):
    ep = EntryPoint(name="double", value="backend_double:BACKEND", group=backends.ENTRY_POINT_GROUP)
    import importlib.metadata

    monkeypatch.setattr(importlib.metadata, "entry_points",
                        lambda group=None: [ep] if group == backends.ENTRY_POINT_GROUP else [])
    monkeypatch.setattr(backends, "_registry", {})
    monkeypatch.setattr(backends, "_found", False)
    assert backends.names() == ("float32", "fixed", "double")
    assert backends.get("double") is backend_double.BACKEND


def test_a_record_without_a_back_ends_figures_is_refused_in_one_line(double):
    with pytest.raises(CrmgenError, match=r"^axis longitudinal: the design record holds no quantisation figures of "
                                          r"the double back-end"):
        generate(committed_record(LINEARIZED), numeric="double")


def test_the_double_back_end_generates_compiles_and_matches_its_model_and_the_float32_code(double, rec, tmp_path):
    tools.need("gcc")
    gen = generate(rec, numeric="double")
    gdir = write(gen, tmp_path / "double")
    man = contract.read(gdir)
    assert man.numeric == "double" and list(man.names) == ["longitudinal", "lateral"]
    assert man.runtime_sources == ("crm_runtime_double.c",)
    assert {f["template"] for f in man.raw["files"]} >= {"backend_double_files/controller_double.c.j2",
                                                         "templates/controller.h.j2",
                                                         "backend_double_files/crm_runtime_double.c (copied)"}
    f32 = generate(committed_record(LINEARIZED), numeric="float32")
    fdir = write(f32, tmp_path / "float32")
    fman = contract.read(fdir)
    worst_model, worst_f32, status_f32 = 0.0, 0.0, 1.0
    for ax in man.axes:
        text = (gdir / ax.source).read_text()
        assert "float" not in text and "0.0f" not in text
        nu = len(ax.signals["u"])
        d, model, runs = _runs(rec, ax.name)
        exe = _compile(gdir, ax.prefix, man, tmp_path)
        exe_f32 = _compile(fdir, fman.axis(ax.name).prefix, fman, tmp_path)
        for kind, (Y, Z, A) in runs.items():
            Uc, Sc = _drive(exe, Y, Z, A, np.float64, nu)
            model.init()
            Um, Sm = zip(*(model.step(Y[k], Z[k], A[k]) for k in range(len(A))))
            Um, Sm = np.array(Um), np.array(Sm)
            assert np.all(np.isfinite(Uc)), (ax.name, kind)
            worst_model = max(worst_model, float(np.max(np.abs(Uc - Um))))
            assert np.array_equal(Sc, Sm), (ax.name, kind, int(np.sum(Sc != Sm)))
            Uf, Sf = _drive(exe_f32, Y, Z, A, np.float32, nu)
            worst_f32 = max(worst_f32, float(np.max(np.abs(Uc - Uf))))
            status_f32 = min(status_f32, float(np.mean(Sc == Sf)))
    print(f"double C - its model: {worst_model:.3g} deg; double C - float32 C: {worst_f32:.3g} deg, status words "
          f"equal on {100 * status_f32:.4g} % of the steps")
    assert worst_model <= 1e-9, worst_model
    assert worst_f32 <= 2e-3, worst_f32
    assert status_f32 >= 0.99, status_f32


def test_the_sil_adapter_takes_the_built_in_apis_and_refuses_another_in_one_line(double):
    from sil.build import BuildError, adapter_backend

    assert [adapter_backend(n).integer for n in ("float32", "fixed")] == [False, True]
    with pytest.raises(BuildError, match=r"^back-end double: its signals are double; the FCU's adapter passes float"):
        adapter_backend("double")
