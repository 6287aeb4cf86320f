"""crmgen as a user installs it: a wheel built from this tree, installed into a fresh virtual environment in a
temporary folder, run from another temporary folder with no checkout on sys.path.

The wheel is installed without its dependencies (pip --no-deps --no-index: no network), and the fresh
environment is given distributions of this test run's environment as links in its site-packages: first only
those the core requirements name, with their own requirements, then all of them. With the core alone, design, record and codegen work (and give the golden bytes), and every
command that needs an extra says which in one line. With everything, the SIL flies a bundled scenario, the
report is written and a JSBSim aircraft is linearised. The tree the wheel was built from (a copy of the checkout's
files) is deleted once the wheel is built and nothing makes it again; the checkout is untouched (git status),
the installed package is unchanged, the working folder holds only what --out named, and the caches are in the
per-user cache folder.
"""

from __future__ import annotations

import importlib.metadata as md
import os
import shutil
import subprocess
import sys
import zipfile
from pathlib import Path

import pytest
from packaging.requirements import Requirement

ROOT = Path(__file__).resolve().parents[1]
GOLDEN = ROOT / "tests" / "golden"
WARN = ["-std=c99", "-Wall", "-Wextra", "-Werror", "-pedantic", "-Wconversion", "-Wdouble-promotion", "-Wshadow"]


def _run(cmd, cwd, env, ok=True):
    r = subprocess.run([str(c) for c in cmd], cwd=cwd, env=env, capture_output=True, text=True)
    if ok:
        assert r.returncode == 0, f"{' '.join(map(str, cmd))} (exit {r.returncode}):\n{r.stdout[-2000:]}\n{r.stderr[-3000:]}"
    return r


def _tree(folder: Path) -> set[str]:
    return {str(p.relative_to(folder)) for p in folder.rglob("*") if "__pycache__" not in p.parts} \
        if folder.exists() else set()


def _closure(names: list[str]) -> set[str]:
    """The distributions ``names`` need, with what they need in turn (markers evaluated, extras ignored)."""
    seen: set[str] = set()
    todo = list(names)
    while todo:
        name = todo.pop()
        dist = md.distribution(name)
        key = dist.metadata["Name"].lower()
        if key in seen:
            continue
        seen.add(key)
        for spec in dist.requires or []:
            req = Requirement(spec)
            if req.marker is None or req.marker.evaluate({"extra": ""}):
                todo.append(req.name)
    return seen


def _link(site: Path, dists: set[str]) -> None:
    """Make these distributions of this run's environment installed in ``site`` too: a link per top-level file
    and folder (what the fresh environment has of its own, pip and setuptools, is kept)."""
    for name in sorted(dists):
        dist = md.distribution(name)
        for f in dist.files or []:
            top = f.parts[0]
            if top == ".." or top.endswith(".pth") or top.startswith("__editable__"):
                continue
            src = Path(dist.locate_file(top))
            if src.exists() and not (site / top).exists() and not (site / top).is_symlink():
                (site / top).symlink_to(src)


@pytest.fixture(scope="module")
def installed(tmp_path_factory):
    """The fresh environment with the wheel of this tree installed: its python, crmgen, site-packages, env."""
    tmp = tmp_path_factory.mktemp("wheel")
    src = tmp / "src"
    listed = subprocess.run(["git", "ls-files", "-co", "--exclude-standard", "-z"], cwd=ROOT, check=True,
                            capture_output=True).stdout.decode().split("\0")
    for rel in filter(None, listed):
        if (ROOT / rel).is_file():
            (src / rel).parent.mkdir(parents=True, exist_ok=True)
            shutil.copy2(ROOT / rel, src / rel)
    env = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "CRMGEN_CACHE_DIR", "VIRTUAL_ENV")}
    _run([sys.executable, "-m", "pip", "wheel", "--no-deps", "--no-build-isolation", "--no-index", "-q",
          "-w", tmp / "dist", src], tmp, env)
    wheel = next((tmp / "dist").glob("crmgen-*.whl"))
    shutil.rmtree(src)                    # what the installed crmgen reads or writes, it cannot find here
    venv = tmp / "venv"
    _run([sys.executable, "-m", "venv", venv], tmp, env)
    py = venv / "bin" / "python"
    _run([py, "-m", "pip", "install", "-q", "--no-deps", "--no-index", wheel], tmp, env)
    purelib = Path(_run([py, "-c", "import sysconfig; print(sysconfig.get_paths()['purelib'])"], tmp,
                        env).stdout.strip())
    work = tmp / "work"
    work.mkdir()
    env = {**env, "XDG_CACHE_HOME": str(tmp / "xdg"), "PATH": f"{venv / 'bin'}{os.pathsep}{env['PATH']}"}
    return {"py": py, "crmgen": venv / "bin" / "crmgen", "env": env, "work": work, "purelib": purelib,
            "wheel": wheel, "tmp": tmp, "src": src}


def test_the_wheel_holds_what_crmgen_reads_at_run_time(installed):
    names = set(zipfile.ZipFile(installed["wheel"]).namelist())
    for must in ("generator/data/templates/controller.h.j2", "generator/data/c_runtime/crm_runtime.h",
                 "generator/data/c_runtime/crm_runtime_float32.c", "generator/data/c_runtime/crm_runtime_fixed.c",
                 "generator/data/vehicles/ghv_m6_80kft_linearized.toml",
                 "generator/data/vehicles/ghv_m6_80kft_linearized.record.json",
                 "generator/data/scenarios/a_nominal_baseline.toml", "generator/data/scenarios/f16/a_nominal_roll30.toml",
                 "generator/data/scenarios/faults/f01_rates_dropout.toml", "generator/data/campaigns/ghv_roll45.toml",
                 "sil/fcu/fcu.c", "sil/fcu/fcu_axes.c.j2", "sil/can/ghv.dbc", "sil/mavlink/crmgen.xml",
                 "sil/campaign/batch.c.j2", "sil/plant/kernel.c", "review/report.html.j2"):
        assert must in names, must
    with zipfile.ZipFile(installed["wheel"]) as whl:       # no file of it names the folders it was built from
        named = [n for n in names if any(str(p).encode() in whl.read(n) for p in (ROOT, installed["src"]))]
    assert named == [], named
    for folder in ("templates", "c_runtime", "vehicles", "scenarios", "campaigns"):
        committed = {p.relative_to(ROOT / folder).as_posix() for p in (ROOT / folder).rglob("*") if p.is_file()}
        packed = {n.removeprefix(f"generator/data/{folder}/") for n in names if n.startswith(f"generator/data/{folder}/")}
        assert committed <= packed, f"{folder}: not in the wheel: {sorted(committed - packed)}"


def test_with_the_core_dependencies_design_and_codegen_work_and_the_other_commands_name_their_extra(installed):
    py, crmgen, env, work = installed["py"], installed["crmgen"], installed["env"], installed["work"] / "core"
    work.mkdir()
    core = [Requirement(r).name for r in md.distribution("crmgen").requires or [] if "extra ==" not in r]
    _link(installed["purelib"], _closure(core))
    git_before = subprocess.run(["git", "status", "--porcelain"], cwd=ROOT, capture_output=True, text=True).stdout
    where = _run([py, "-c", "import generator, sys; print(generator.__file__); print(sys.path)"], work, env).stdout
    assert where.startswith(str(installed["purelib"])) and str(ROOT) not in where, where
    for gone in ("dask", "jsbsim", "can", "cantools", "pymavlink", "playwright", "markdown"):
        assert _run([py, "-c", f"import {gone}"], work, env, ok=False).returncode != 0, f"{gone} is in the core view"

    _run([crmgen, "examples", "ex"], work, env)
    (work / "v").mkdir()
    (work / "v" / "static.md").write_text("# Static analysis\n\nno finding\n")   # verification reports: markdown
    design = Path("ex/vehicles/ghv_m6_80kft_linearized.toml")
    _run([crmgen, "design", design, "--quiet"], work, env)
    _run([crmgen, "record", design, "--check"], work, env)
    for numeric in ("float32", "fixed"):
        _run([crmgen, "codegen", design, "-o", f"gen-{numeric}", "--numeric", numeric], work, env)
        gold = GOLDEN / numeric / "linearized"
        for f in sorted(gold.iterdir()):
            assert (work / f"gen-{numeric}" / f.name).read_bytes() == f.read_bytes(), f"{numeric}: {f.name}"
        for c in sorted((work / f"gen-{numeric}").glob("*.c")):
            _run(["gcc", *WARN, "-O2", "-c", c, "-o", c.with_suffix(".o")], work / f"gen-{numeric}", env)
    for args, extra in ((["sil", "run", "ex/scenarios/a_nominal_baseline.toml", "--out", "s"], "sil"),
                        (["linearize", "--out", "l.toml"], "sil"),
                        (["linearize", "--fdm", "jsbsim", "--aircraft", "f16", "--mach", "0.6", "--altitude-ft",
                          "15000", "--out", "j.toml"], "jsbsim"),
                        (["campaign", "ex/campaigns/ghv_roll45.toml", "--cases", "2", "--out", "c"], "campaign"),
                        (["report", design, "--verify", "v", "-o", "r"], "report")):
        r = _run([crmgen, *args], work, env, ok=False)
        lines = r.stderr.strip().splitlines()
        assert r.returncode == 2 and len(lines) == 1 and "Traceback" not in r.stderr, (args, r.stderr[-2000:])
        assert lines[0].startswith(f"crmgen: crmgen {args[0]} needs the optional dependencies '{extra}' (module ") \
            and lines[0].endswith(f"pip install 'crmgen[{extra}]'"), lines[0]
    # the report itself needs no extra: the design review page without verification reports
    _run([crmgen, "report", design, "-o", "r2"], work, env)
    assert (work / "r2" / "index.html").exists()
    assert subprocess.run(["git", "status", "--porcelain"], cwd=ROOT, capture_output=True, text=True).stdout == \
        git_before
    assert not installed["src"].exists()


def test_with_every_extra_the_sil_the_report_and_jsbsim_work_from_outside_the_checkout(installed):
    py, crmgen, env, work = installed["py"], installed["crmgen"], installed["env"], installed["work"] / "full"
    work.mkdir()
    _link(installed["purelib"], {d.metadata["Name"] for d in md.distributions()} - {"crmgen"})
    git_before = subprocess.run(["git", "status", "--porcelain"], cwd=ROOT, capture_output=True, text=True).stdout
    package_before = {p: _tree(installed["purelib"] / p) for p in ("generator", "sil", "review")}
    where = _run([py, "-c", "import generator, sil, review; print(generator.__file__, sil.__file__)"], work, env)
    assert str(ROOT) not in where.stdout and where.stdout.startswith(str(installed["purelib"])), where.stdout

    _run([crmgen, "examples", "ex"], work, env)
    design = "ex/vehicles/ghv_m6_80kft_linearized.toml"
    r = _run([crmgen, "sil", "run", "ex/scenarios/a_nominal_baseline.toml", "--duration", "2", "--out", "sil"], work,
             env)
    assert "flew 2.00 s" in r.stdout, r.stdout
    assert (work / "sil" / "a_nominal_baseline" / "metrics.json").exists()
    _run([crmgen, "report", design, "--sil", "sil", "-o", "rep"], work, env)
    assert (work / "rep" / "index.html").stat().st_size > 10_000
    _run([crmgen, "linearize", "--fdm", "jsbsim", "--aircraft", "f16", "--mach", "0.6", "--altitude-ft", "15000",
          "--out", "f16.toml"], work, env)
    _run([crmgen, "design", "f16.toml", "--quiet"], work, env)

    assert {p.name for p in work.iterdir()} == {"ex", "sil", "rep", "f16.toml"}
    cache = Path(env["XDG_CACHE_HOME"]) / "crmgen"
    assert (cache / "plant-kernel").is_dir() and any((cache / "jsbsim").iterdir()), _tree(cache)
    assert {p: _tree(installed["purelib"] / p) for p in package_before} == package_before
    assert subprocess.run(["git", "status", "--porcelain"], cwd=ROOT, capture_output=True, text=True).stdout == \
        git_before
    assert not installed["src"].exists()
