import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(Path(__file__).parent))

GHV = ROOT / "vehicles" / "ghv_m6_80kft.toml"


@pytest.fixture(scope="session")
def ghv_design():
    """The synthesised Appendix design (both axes), computed once per session."""
    from generator import design

    return design.run(GHV)
