"""Where crmgen finds the files it reads at run time beside its Python code, and where it keeps its caches.

Installed (``pip install crmgen``, a wheel), the C runtime, the controller templates and the bundled examples
are package data of ``generator`` (``generator/data/<folder>``; pyproject.toml maps the repository's
top-level folders there); in a checkout they are those folders themselves. Everything reads them through
:func:`folder`, never by a path relative to a module or to the working directory.

Caches (the JSBSim aircraft copies, the compiled plant kernel) go to one per-user folder,
``$CRMGEN_CACHE_DIR`` or else the platform's user cache folder for crmgen (``~/.cache/crmgen`` on Linux,
after XDG_CACHE_HOME): never into the installed package, the checkout or the working directory. Each entry
is named by a hash of what it was made from, so a stale one is never reused.
"""

from __future__ import annotations

import os
from importlib import resources
from pathlib import Path

# The data folders, by the names they have in the repository.
FOLDERS = ("templates", "c_runtime", "vehicles", "scenarios", "campaigns")
CACHE_ENV = "CRMGEN_CACHE_DIR"


def folder(name: str) -> Path:
    """The data folder ``name`` (one of FOLDERS): the installed package's copy, else the checkout's."""
    if name not in FOLDERS:
        raise ValueError(f"no data folder {name!r} (folders: {', '.join(FOLDERS)})")
    package = resources.files("generator")
    installed = package.joinpath("data", name)
    if installed.is_dir():
        return Path(str(installed))
    return Path(str(package)).parent / name


def package_folder(package: str, *parts: str) -> Path:
    """A folder of package data inside one of crmgen's own packages (``sil``: its C sources, DBC, dialect)."""
    return Path(str(resources.files(package).joinpath(*parts)))


def cache_dir(*parts: str) -> Path:
    """A folder of the per-user cache (created): ``$CRMGEN_CACHE_DIR/<parts>``, else the user cache folder."""
    base = os.environ.get(CACHE_ENV)
    if not base:
        import platformdirs

        base = platformdirs.user_cache_dir("crmgen", appauthor=False)
    path = Path(base).joinpath(*parts)
    path.mkdir(parents=True, exist_ok=True)
    return path
