"""C literals of numbers, with numpy alone (no synthesis, no scipy): for the emit stage and for the SIL's
adapter, which its campaign workers import."""

from __future__ import annotations

import math

import numpy as np


def f32_literal(x: float) -> str:
    """A float literal that rounds to the same float32 as x, with the f suffix (no double in the code)."""
    with np.errstate(over="ignore"):
        v = float(np.float32(x))
    if v == 0.0:
        return "0.0f"
    if not math.isfinite(v):
        raise ValueError(f"non-finite coefficient {x!r}")
    s = f"{v:.9g}"
    if "e" not in s and "." not in s:
        s += ".0"
    return s + "f"
