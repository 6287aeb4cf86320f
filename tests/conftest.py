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
    from generator import design

    return design.run(GHV)
