"""The README's robustness figures: the table of the GHV's robustness figures rendered from a fresh design, and the
delay each controller tolerates, flown at the README's edge (d samples pass, d + 1 fail) for every row.

The full sweep (every delay from 0) is `make delay-margin` (`python -m generator.delaytolerance DESIGN`); the test
flies the delays from the smallest stated edge of an axis to one past its largest, so that any change moving an
edge fails it.
"""

from __future__ import annotations

import contextlib
import re
from pathlib import Path

import pytest

from codegen_harness import linearized_design
from robust_table import rows

ROOT = Path(__file__).resolve().parent.parent
README = (ROOT / "README.md").read_text()


def test_readme_robustness_table_is_the_design_s():
    for row in rows(linearized_design()):
        assert row in README, row


def test_readme_states_the_per_channel_delay_margins():
    dm = linearized_design()["axes"]["lateral"]["robustness"]["output_feedback"]["continuous"]["delay_margin_s"]
    by = {c["channel"]: c["value"] for c in dm["channels"]}
    text = " ".join(README.split())
    assert (f"rudder alone is tolerated up to {1e3 * by['rudder']:.1f} ms, at the aileron alone up to "
            f"{1e3 * by['aileron']:.1f} ms (continuous), at both together {1e3 * dm['value']:.1f} ms") in text


def _delay_rows(title: str) -> list[tuple[str, float, int, int, str]]:
    block = README.split(title, 1)[1].split("\n\n", 2)[1]
    out = []
    for line in block.splitlines()[2:]:
        cells = [c.strip() for c in line.strip("|").split("|")]
        axis, eff, base, adap, ratio = cells[:5]
        b = int(re.search(r"\((\d+)\)", base).group(1))
        a = int(re.search(r"\((\d+)\)", adap).group(1))
        out.append((axis, float(eff.rstrip("%")) / 100.0, b, a, ratio))
    return out


@pytest.mark.parametrize("title,design_file", [
    ("GHV (`vehicles/ghv_m6_80kft_linearized.toml`, 400 Hz):", "vehicles/ghv_m6_80kft_linearized.toml"),
    ("F-16 (`vehicles/f16_m06_15kft.toml`, 400 Hz):", "vehicles/f16_m06_15kft.toml")])
def test_readme_delay_tolerance_edges_fly_as_stated(title, design_file):
    from generator import delaytolerance
    from generator import design as design_mod

    table = _delay_rows(title)
    assert len(table) == 4
    if "ghv" in design_file:
        dsg = linearized_design()
    else:
        with contextlib.chdir(ROOT):
            dsg = design_mod.run(design_file)
    for axis in {r[0] for r in table}:
        mine = [r for r in table if r[0] == axis]
        lo = min(min(r[2], r[3]) for r in mine)
        hi = max(max(r[2], r[3]) for r in mine) + 1
        # every delay from the smallest edge to one past the largest: the edges are where the first failure is
        res = delaytolerance.tolerated(dsg, axis, hi, min_samples=lo)
        got = {(c["effectiveness"], c["adaptive"]): c for c in res["controllers"]}
        for _, eff, b, a, ratio in mine:
            for adaptive, n in ((False, b), (True, a)):
                c = next(v for k, v in got.items() if abs(k[0] - eff) < 1e-9 and k[1] == adaptive)
                assert c["samples"] == n and c["first_failure"]["samples"] == n + 1, (axis, eff, adaptive, c)
            assert ratio == f"{a / b:.0%}"
