"""The product code (generator, sil, review) is clean under the linter and the type checker configured in
pyproject.toml ([tool.ruff], [tool.mypy]): ruff for errors, likely bugs and line length, mypy for types."""

from __future__ import annotations

import shutil
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
PRODUCT = ("generator", "sil", "review")


def _tool(name: str) -> str:
    exe = Path(sys.executable).with_name(name)
    found = str(exe) if exe.exists() else shutil.which(name)
    if found is None:
        pytest.fail(f"{name} is not installed: pip install -e '.[test]' (make setup)")
    return found


@pytest.mark.xdist_group("lint")
def test_ruff_finds_nothing_in_the_product_code():
    p = subprocess.run([_tool("ruff"), "check", "--no-cache", *PRODUCT], cwd=ROOT, capture_output=True, text=True)
    assert p.returncode == 0, p.stdout + p.stderr


@pytest.mark.xdist_group("lint")
def test_mypy_finds_nothing_in_the_product_code():
    p = subprocess.run([_tool("mypy"), "--no-incremental", "--cache-dir", "/dev/null"], cwd=ROOT,
                       capture_output=True, text=True)
    assert p.returncode == 0, p.stdout + p.stderr


def test_the_lint_bites_on_an_undefined_name_and_a_wrong_type(tmp_path):
    (tmp_path / "pyproject.toml").write_text((ROOT / "pyproject.toml").read_text())
    pkg = tmp_path / "generator"
    pkg.mkdir()
    (pkg / "__init__.py").write_text("")
    (pkg / "bad.py").write_text("def f(x: int) -> str:\n    return x + undefined_name\n")
    r = subprocess.run([_tool("ruff"), "check", "--no-cache", "generator"], cwd=tmp_path, capture_output=True,
                       text=True)
    assert r.returncode != 0 and "F821" in r.stdout, r.stdout
    m = subprocess.run([_tool("mypy"), "--no-incremental", "--cache-dir", "/dev/null", "generator"], cwd=tmp_path,
                       capture_output=True, text=True)
    assert m.returncode != 0 and "bad.py:2" in m.stdout, m.stdout
