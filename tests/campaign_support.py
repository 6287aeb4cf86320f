"""Shared set-up of the campaign tests: the SIL design's flight code (the SIL tests' own build,
sil_support.built), and small campaign files (a few cases of a few seconds) written where a test wants them."""

from __future__ import annotations

import functools
from pathlib import Path

from sil_support import DESIGN, ROOT, built

SCENARIO = ROOT / "scenarios" / "c_uncertain_adaptive.toml"

SMALL = """schema = 1
name = "small"
description = "test campaign"
scenario = "{scenario}"
design = "{design}"
cases = {cases}
seed = {seed}
duration_s = {duration}
[engine]
batch_size = {batch}
full_stack_sample = {sample}
[dispersions]
cg_shift_ft = {{ dist = "uniform", low = 0.0, high = 2.6 }}
effectiveness = {{ dist = "uniform", low = 0.35, high = 1.0 }}
effectiveness_rudder = {{ dist = "uniform", low = 0.7, high = 1.0 }}
cl_scale = {{ dist = "uniform", low = 0.1, high = 1.0 }}
delay_s = {{ dist = "choice", values = [0.0, 0.005] }}
[dispersions.noise]
p = 2e-4
phi = 1e-4
airspeed = 1.0
[dispersions.bias]
q = {{ dist = "uniform", low = -1e-4, high = 1e-4 }}
[dispersions.initial]
phi_deg = {{ dist = "uniform", low = -2.0, high = 2.0 }}
beta_deg = {{ dist = "normal", mean = 0.0, std = 0.1, low = -0.3, high = 0.3 }}
"""


@functools.lru_cache(maxsize=None)
def gen(numeric: str = "float32") -> Path:
    """The generated flight code of the SIL tests (generated and its FCU built once per session)."""
    return built(numeric).gen.resolve()


def small(path: Path, cases: int = 8, seed: int = 5, duration: float = 2.0, batch: int = 4, sample: int = 0) -> Path:
    path.write_text(SMALL.format(scenario=SCENARIO, design=DESIGN, cases=cases, seed=seed, duration=duration,
                                 batch=batch, sample=sample))
    return path


def flight(path: Path, **kw):
    from sil.campaign import config
    from sil.campaign.sim import Flight

    return Flight(config.load(small(path, **kw)), str(gen()))


def same(a: list[dict], b: list[dict]) -> bool:
    """Rows equal field by field, NaN equal to NaN (bit-for-bit floats otherwise)."""
    import math

    if len(a) != len(b):
        return False
    for r, s in zip(a, b):
        if r.keys() != s.keys():
            return False
        for k in r:
            x, y = r[k], s[k]
            if isinstance(x, float) and isinstance(y, float) and math.isnan(x) and math.isnan(y):
                continue
            if x != y or type(x) is not type(y):
                return False
    return True
