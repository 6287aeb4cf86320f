import sys
from pathlib import Path

import os

import pytest
from hypothesis import settings

# Hypothesis: the same examples on every run of the suite (derandomize, no example database), so a test that
# passes once passes again; `HYPOTHESIS_PROFILE=explore` draws fresh examples (and keeps the failing ones).
settings.register_profile("repeatable", derandomize=True, database=None, print_blob=True)
settings.register_profile("explore", derandomize=False, print_blob=True)
settings.load_profile(os.environ.get("HYPOTHESIS_PROFILE", "repeatable"))

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(Path(__file__).parent))
sys.path.insert(1, str(ROOT))              # verify/ (the checks the tests share with make verify)

GHV = ROOT / "vehicles" / "ghv_m6_80kft.toml"


@pytest.fixture(scope="session")
def ghv_design():
    """The synthesised Appendix design (both axes), computed once per session."""
    from codegen_harness import committed_design

    return committed_design(str(GHV.relative_to(ROOT)))


# `make test` runs the suite on pytest-xdist workers (--dist loadgroup). The tests that build into one folder of
# the checkout's build/ by make or by a fixed path (the firmware and PIL images in build/fw, the verification
# tools' outputs in build/verify) run on one worker, each group in order; so do the tests of a module that share
# a module-scoped fixture (it is computed once, not once per worker). The SIL's builds are locked and skipped
# when unchanged (sil.build); codegen leaves an unchanged file alone and replaces a changed one whole.
XDIST_GROUPS = {"test_pil_": "firmware", "test_verify_": "verify"}


def _module_scoped(item) -> bool:
    info = getattr(item, "_fixtureinfo", None)
    return info is not None and any(defs and defs[-1].scope in ("module", "class", "package")
                                    for defs in info.name2fixturedefs.values())


def pytest_collection_modifyitems(config, items):
    for item in items:
        module = item.module.__name__.rpartition(".")[2] if item.module else ""
        group = next((g for prefix, g in XDIST_GROUPS.items() if module.startswith(prefix)), None)
        if group is None and _module_scoped(item):
            group = module
        if group is not None:
            item.add_marker(pytest.mark.xdist_group(group))
