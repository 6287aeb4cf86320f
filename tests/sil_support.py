"""Shared set-up of the SIL tests: the flight code of the SIL's design, generated from its committed record once
per test process and built once."""

from __future__ import annotations

import functools
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
DESIGN = ROOT / "vehicles" / "ghv_m6_80kft_linearized.toml"
SCENARIOS = ROOT / "scenarios"
# Inside build/: a later run skips the compile when nothing changed (sil.build's stamp).
OUT = ROOT / "build" / "sil-test"


@functools.lru_cache(maxsize=None)
def generated(design: Path, gen: Path, numeric: str) -> Path:
    """What ``crmgen codegen design -o gen --numeric numeric`` writes for a committed design, generated in this
    process from its committed record, once per test process (the same folder, byte for byte, as the command's:
    tests/test_record.py; the record's agreement with a fresh synthesis: the same file)."""
    from codegen_harness import generate_committed, write

    write(generate_committed(str(Path(design).relative_to(ROOT)), numeric), gen)
    return gen


def built(numeric: str = "float32"):
    from sil import build

    gen = generated(DESIGN, OUT / "gen" / numeric, numeric)
    return build.build(gen, OUT / "fcu" / numeric)
