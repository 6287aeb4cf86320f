"""The design record: flight code made from it is the same on any machine, and a stale record is refused.

* codegen of a committed design, run as a user runs it (the CLI, in a subprocess, from a folder of its own),
  gives the same bytes under two OpenBLAS kernels, the oldest and the newest this CPU runs (the kernel in use
  is read back from OpenBLAS itself), two BLAS thread counts, two time zones and locales, and from other working
  directories; `make test-long` runs every kernel this CPU runs, each with both thread counts;
* a record written and read back is the record (every float exactly), and gives the same bytes;
* every committed design's record matches a fresh synthesis within the stated tolerance;
* a record of another design, a record moved beyond the tolerance, a missing or malformed record: one line
  naming the file and the key, exit 2.
"""

from __future__ import annotations

import copy
import hashlib
import json
import os
import platform
import subprocess
import sys
from pathlib import Path

import pytest

from codegen_harness import ROOT, committed_design, committed_record, generate_committed, write
from generator import design, record
from generator.codegen.generate import generate

CRMGEN = str(Path(sys.executable).with_name("crmgen"))
LINEARIZED = ROOT / "vehicles" / "ghv_m6_80kft_linearized.toml"
F16 = ROOT / "vehicles" / "f16_m06_15kft.toml"
COMMITTED = sorted((ROOT / "vehicles").glob("*.toml"))

# OpenBLAS kernels to try, per machine architecture; each is kept only if this CPU runs it.
KERNELS = {"x86_64": ("Prescott", "Nehalem", "Sandybridge", "Haswell", "Zen", "SkylakeX", "Cooperlake",
                      "SapphireRapids"),
           "aarch64": ("ARMV8", "CORTEXA57", "NEOVERSEN1", "NEOVERSEV1", "NEOVERSEN2", "ARMV8SVE")}

# The kernel OpenBLAS (numpy's copy) runs with, as OpenBLAS itself names it.
_CORENAME = """
import ctypes, glob, os, numpy
libs = glob.glob(os.path.join(os.path.dirname(numpy.__file__), os.pardir, "numpy.libs", "libscipy_openblas*"))
lib = ctypes.CDLL(libs[0])
get = next(getattr(lib, n) for n in ("scipy_openblas_get_corename64_", "scipy_openblas_get_corename",
                                      "openblas_get_corename") if hasattr(lib, n))
get.restype = ctypes.c_char_p
numpy.ones((64, 64)) @ numpy.ones((64, 64))
print(get().decode())
"""


def _files(folder: Path) -> dict[str, bytes]:
    return {p.name: p.read_bytes() for p in sorted(folder.iterdir())}


def _codegen(design_file: Path, out: Path, numeric: str, cwd: Path, **env) -> None:
    cwd.mkdir(parents=True, exist_ok=True)
    r = subprocess.run([CRMGEN, "codegen", str(design_file), "-o", str(out), "--numeric", numeric], cwd=cwd,
                       env={**os.environ, **env}, capture_output=True, text=True)
    assert r.returncode == 0, r.stderr


def _usable_kernels() -> list[str]:
    """The OpenBLAS kernels this CPU runs, oldest first, each a different one as OpenBLAS itself names it in use
    (it names some by their family: Prescott runs as Katmai)."""
    usable: dict[str, str] = {}
    for k in KERNELS.get(platform.machine(), ()):
        r = subprocess.run([sys.executable, "-c", _CORENAME], env={**os.environ, "OPENBLAS_CORETYPE": k},
                           capture_output=True, text=True)
        if r.returncode == 0 and r.stdout.strip() not in usable.values():   # SIGILL: not for this CPU
            usable[k] = r.stdout.strip()
    return list(usable)


def _same_bytes_under(kernels: list[str], runs: list[tuple[str, str]], tmp_path: Path) -> None:
    """codegen of the GHV under each (kernel, BLAS threads) of ``runs`` and of the F-16 under each kernel gives
    the same bytes, time zone, locale and working directory changing from run to run."""
    seen: dict[tuple[str, str], dict[str, bytes]] = {}
    for i, (k, threads) in enumerate(runs):
        # the fixed back-end (integer coefficients: the most sensitive bytes) in every run, float32 in every other
        for numeric in ("fixed",) + (("float32",) if i % 2 == 0 else ()):
            out = tmp_path / f"{k}-{threads}-{numeric}"
            # each run from a folder of its own, the design named by its absolute path
            _codegen(LINEARIZED, out, numeric, tmp_path / f"cwd{i}" / "deeper" if i % 2 else tmp_path / f"cwd{i}",
                     OPENBLAS_CORETYPE=k, OPENBLAS_NUM_THREADS=threads, OMP_NUM_THREADS=threads,
                     TZ=("UTC", "Pacific/Chatham", "America/St_Johns")[i % 3], LC_ALL=("C.UTF-8", "POSIX")[i % 2])
            files = _files(out)
            first = seen.setdefault(("ghv", numeric), files)
            assert files == first, f"{k}, {threads} thread(s), {numeric}: " + ", ".join(
                n for n in files if files[n] != first.get(n))
    # The F-16 (its synthesis moves most between kernels: 2.4e-7 in the integrator clamp) under each kernel.
    for k in kernels:
        out = tmp_path / f"f16-{k}"
        _codegen(F16, out, "fixed", tmp_path / "f16cwd", OPENBLAS_CORETYPE=k)
        assert _files(out) == seen.setdefault(("f16", "fixed"), _files(out)), k
    # and what the tests generate in-process from the committed record (the SIL tests fly it) is the folder the
    # command wrote, file for file
    for (key, numeric), want in seen.items():
        design_file = {"ghv": LINEARIZED, "f16": F16}[key]
        got = write(generate_committed(str(design_file.relative_to(ROOT)), numeric), tmp_path / f"in-{key}-{numeric}")
        assert _files(got) == want, f"{key} {numeric}: " + ", ".join(
            sorted(n for n in set(want) | set(_files(got)) if _files(got).get(n) != want.get(n)))


def test_codegen_gives_the_same_bytes_under_two_blas_kernels_both_thread_counts_working_directories_and_locales(
        tmp_path):
    """The short run: the oldest and the newest kernel this CPU runs (the most apart), the first with one BLAS
    thread, the second with two; every kernel with both thread counts is the test below, marked long."""
    usable = _usable_kernels()
    assert len(usable) >= 2, f"only {usable} of {KERNELS.get(platform.machine())} run on this CPU: cannot show " \
                             "that the bytes do not depend on the BLAS kernel"
    kernels = [usable[0], usable[-1]]
    _same_bytes_under(kernels, [(kernels[0], "1"), (kernels[1], "2")], tmp_path)


@pytest.mark.long
def test_codegen_gives_the_same_bytes_under_every_blas_kernel_thread_count_working_directory_and_locale(tmp_path):
    kernels = _usable_kernels()
    assert len(kernels) >= 3, f"only {kernels} of {KERNELS.get(platform.machine())} run on this CPU: cannot show " \
                              "that the bytes do not depend on the BLAS kernel"
    _same_bytes_under(kernels, [(k, t) for k in kernels for t in ("1", "2")], tmp_path)


def test_no_generated_file_names_a_folder_of_the_machine(tmp_path):
    """The design is named by its file name wherever it lies; the working directory never appears."""
    where = tmp_path / "some" / "folder"
    where.mkdir(parents=True)
    copy_of = where / LINEARIZED.name
    copy_of.write_bytes(LINEARIZED.read_bytes())
    record.path_for(copy_of).write_bytes(record.path_for(LINEARIZED).read_bytes())
    _codegen(copy_of, tmp_path / "a", "float32", where)
    _codegen(Path(LINEARIZED.name), tmp_path / "b", "float32", LINEARIZED.parent)
    a, b = _files(tmp_path / "a"), _files(tmp_path / "b")
    assert a == b
    for name, data in a.items():
        for folder in (str(tmp_path), str(ROOT)) + (("vehicles/",) if name != "design.record.json" else ()):
            assert folder.encode() not in data, f"{name} names {folder}"   # (the record holds the description)
        if name.endswith((".c", ".h")) and not name.startswith("crm_runtime"):
            assert data.splitlines()[1].startswith(b" * Design: ghv_m6_80kft_linearized.toml,"), name


def test_a_record_reads_back_exactly_and_gives_the_same_bytes(tmp_path):
    fresh = record.build(committed_design("vehicles/ghv_m6_80kft_linearized.toml"))
    path = tmp_path / "x.record.json"
    record.write(fresh, path)
    back = record.read(path)
    assert back == fresh                                   # every float equal, not merely close
    floats = []

    def walk(a, b):
        if isinstance(a, dict):
            for k in a:
                walk(a[k], b[k])
        elif isinstance(a, list):
            for x, y in zip(a, b):
                walk(x, y)
        elif isinstance(a, float):
            floats.append((a.hex(), b.hex()))
    walk(fresh, back)
    assert len(floats) > 400 and all(x == y for x, y in floats)
    for numeric in ("float32", "fixed"):
        g1, g2 = generate(fresh, numeric=numeric), generate(back, numeric=numeric)
        assert {n: t for n, (_, t) in g1.files.items()} == {n: t for n, (_, t) in g2.files.items()}
        assert g1.manifest == g2.manifest
    assert path.read_text() == record.dumps(back)          # the written text is canonical


@pytest.mark.parametrize("design_file", COMMITTED, ids=lambda p: p.stem)
def test_every_committed_design_has_a_record_that_a_fresh_synthesis_matches(design_file):
    rp = record.path_for(design_file)
    assert rp.exists(), f"{rp.relative_to(ROOT)} missing: crmgen record {design_file.relative_to(ROOT)}"
    recorded = record.read(rp)
    assert rp.read_text() == record.dumps(recorded), f"{rp.name} is not as crmgen record writes it"
    fresh = record.build(committed_design(str(design_file.relative_to(ROOT))))
    record.check(fresh, recorded, rp, design_file)
    # and the tolerance leaves room: this machine's synthesis sits well inside it (a canary on a new machine)
    worst = max((d.relative for d in record.differences(fresh, recorded, 0.0, 0.0)), default=0.0)
    assert worst < record.TOLERANCE / 10, record.differences(fresh, recorded, record.TOLERANCE / 10)[0]


def _run(*args, cwd=ROOT):
    return subprocess.run([CRMGEN, *map(str, args)], cwd=cwd, capture_output=True, text=True)


def _one_line_error(r, *needles):
    assert r.returncode == 2, (r.returncode, r.stdout, r.stderr)
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("crmgen: ") and "Traceback" not in r.stderr, r.stderr
    for n in needles:
        assert n in lines[0], (n, lines[0])
    return lines[0]


@pytest.fixture()
def design_copy(tmp_path):
    d = tmp_path / "d.toml"
    d.write_bytes(LINEARIZED.read_bytes())
    rec = copy.deepcopy(committed_record("vehicles/ghv_m6_80kft_linearized.toml"))
    return d, rec


def test_a_record_moved_beyond_the_tolerance_is_refused_naming_the_key_and_the_difference(design_copy, tmp_path):
    d, rec = design_copy
    L = rec["axes"]["lateral"]["L"]
    i, j = max(((i, j) for i in range(len(L)) for j in range(len(L[0]))), key=lambda ij: abs(L[ij[0]][ij[1]]))
    L[i][j] *= 1.0 + 3e-3                                   # L's largest entry moves by 3e-3 of itself
    record.write(rec, record.path_for(d))
    line = _one_line_error(_run("codegen", d, "-o", tmp_path / "out"), "d.record.json", "axes.lateral.L",
                           "relative", f"tolerance {record.TOLERANCE:g}", "crmgen record")
    assert not (tmp_path / "out").exists(), "a refused record must write nothing"
    rel = float(line.split(" differs by ")[1].split()[0])
    assert rel == pytest.approx(3e-3, rel=1e-6)
    assert _run("record", d, "--check").returncode == 1
    # within the tolerance it is the same design: the record's numbers are generated, not this machine's
    L[i][j] = committed_record("vehicles/ghv_m6_80kft_linearized.toml")["axes"]["lateral"]["L"][i][j] * (1.0 + 1e-6)
    record.write(rec, record.path_for(d))
    assert _run("codegen", d, "-o", tmp_path / "ok").returncode == 0


def test_a_record_of_another_design_is_refused(design_copy, tmp_path):
    d, rec = design_copy
    record.write(rec, record.path_for(d))
    d.write_text(d.read_text().replace('description = "', 'description = "changed: ', 1))
    _one_line_error(_run("codegen", d, "-o", tmp_path / "out"), "d.record.json", "another version of", "sha256",
                    f"crmgen record {d}")


def test_a_malformed_or_missing_record_is_a_one_line_error(design_copy, tmp_path):
    d, rec = design_copy
    rp = record.path_for(d)
    rp.write_text("{not json")
    _one_line_error(_run("codegen", d, "-o", tmp_path / "o1"), str(rp), "not a design record")
    rp.write_text(json.dumps({"record_schema": 0}))
    _one_line_error(_run("codegen", d, "-o", tmp_path / "o2"), str(rp), "record_schema")
    del rec["axes"]["lateral"]["flight_code"]
    record.write(rec, rp)
    _one_line_error(_run("codegen", d, "-o", tmp_path / "o3"), "axes.lateral.flight_code", "missing")
    _one_line_error(_run("codegen", d, "--record", tmp_path / "none.json", "-o", tmp_path / "o4"), "none.json",
                    "no such design record")


def test_record_writes_a_missing_record_keeps_a_matching_one_and_rewrites_a_stale_one(design_copy):
    d, rec = design_copy
    rp = record.path_for(d)
    r = _run("record", d)
    assert r.returncode == 0 and rp.exists(), r.stderr
    assert record.check(record.build(design.run(d)), record.read(rp), rp, d) is None
    written = rp.read_bytes()
    keep = copy.deepcopy(record.read(rp))
    keep["axes"]["longitudinal"]["Kx"][0][0] *= 1.0 + 1e-7   # within the tolerance: kept as it is
    record.write(keep, rp)
    kept = rp.read_bytes()
    r = _run("record", d)
    assert r.returncode == 0 and "up to date" in r.stdout and rp.read_bytes() == kept
    assert _run("record", d, "--check").returncode == 0
    assert _run("record", d, "--force").returncode == 0 and rp.read_bytes() == written
    keep["axes"]["longitudinal"]["Kx"][0][0] *= 1.01         # stale: rewritten with this machine's numbers
    record.write(keep, rp)
    assert _run("record", d).returncode == 0 and rp.read_bytes() == written


def test_codegen_without_a_record_says_so_and_generates_from_the_fresh_synthesis(design_copy, tmp_path):
    d, _ = design_copy
    r = _run("codegen", d, "-o", tmp_path / "out")
    assert r.returncode == 0
    assert "no design record" in r.stderr and f"crmgen record {d}" in r.stderr
    manifest = json.loads((tmp_path / "out" / "manifest.json").read_text())
    assert manifest["design_record"] == {"path": "design.record.json", "source": None}
    # the record written beside the code is the fresh one the code was made from
    assert record.read(tmp_path / "out" / "design.record.json")["design_sha256"] == manifest["design_sha256"]


def test_codegen_writes_the_record_it_generated_from_beside_the_code_and_names_it(tmp_path):
    rp = record.path_for(LINEARIZED)
    _codegen(LINEARIZED, tmp_path / "out", "float32", tmp_path)
    manifest = json.loads((tmp_path / "out" / "manifest.json").read_text())
    assert manifest["design_record"] == {"path": "design.record.json", "source": rp.name}
    assert manifest["design_file"] == LINEARIZED.name
    copy_of = tmp_path / "out" / "design.record.json"
    assert copy_of.read_bytes() == rp.read_bytes()
    entry = next(f for f in manifest["files"] if f["path"] == "design.record.json")
    assert entry["sha256"] == hashlib.sha256(rp.read_bytes()).hexdigest()


def test_a_perturbation_of_the_plant_at_rounding_level_stays_far_inside_the_tolerance(monkeypatch):
    """What machines differ by, made here: the F-16's augmented A and B moved by 4e-16 relative (two units in the
    last place at most) move every compared number of its record by less than a hundredth of its tolerance."""
    import numpy as np

    from generator import linsys

    base = record.build(committed_design("vehicles/f16_m06_15kft.toml"))
    augment = linsys.augment
    rng = np.random.default_rng(0)

    def perturbed(ax):
        aug = augment(ax)
        for M in (aug.A, aug.B):
            M *= 1.0 + 4e-16 * rng.standard_normal(M.shape)
        return aug
    monkeypatch.setattr(linsys, "augment", perturbed)
    fresh = record.build(design.run(F16))
    assert record.differences(fresh, base, 0.0, 0.0), "the perturbation moved nothing: it did not reach the synthesis"
    assert record.differences(fresh, base, record.TOLERANCE / 100, record.QUANTISATION_TOLERANCE / 100) == []
