"""Shared set-up of the SIL tests: the flight code of the SIL's design, generated and built once."""

from __future__ import annotations

from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
DESIGN = ROOT / "vehicles" / "ghv_m6_80kft_linearized.toml"
SCENARIOS = ROOT / "scenarios"
# Inside build/: a later run skips the compile when nothing changed (sil.build's stamp).
OUT = ROOT / "build" / "sil-test"


def built(numeric: str = "float32"):
    from sil import build

    gen = OUT / "gen" / numeric
    build.codegen(DESIGN, gen, numeric)
    return build.build(gen, OUT / "fcu" / numeric)
