"""The README's table of the input delay each controller tolerates in the SIL, flown at its edges.

The full sweep (bisection, then every delay below the edge) is `make delay-margin-sil` (`python -m
sil.delaymargin`); here each cell of the README's table is flown at its stated edge: d periods of input delay
meet the criterion and d + 1 fail it, for the reason the table states, in-process and (the edge only) in
separate-process mode. Any change that moves an edge or changes how a flight fails fails this test.
"""

from __future__ import annotations

import re
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from sil import delaymargin, scenario
from sil.build import period_us

from sil_support import built

ROOT = Path(__file__).resolve().parent.parent
README = (ROOT / "README.md").read_text()
TITLE = "**Input delay in the SIL**"


def _table() -> dict[str, list[str]]:
    block = README.split(TITLE, 1)[1].split("\n\n", 2)[1]
    lines = block.splitlines()
    assert lines[0].startswith("| plant | baseline tolerates | adaptive tolerates |")
    out = {}
    for line in lines[2:]:
        cells = [c.strip() for c in re.split(r"(?<!\\)\|", line.strip())[1:-1]]
        out[cells[0]] = cells
    return out


TABLE = _table()
PLANTS = {"nominal": "scenarios/a_nominal_baseline.toml",
          "effectiveness 60%, CG 1.6 ft aft, C_l x 0.1": "scenarios/c_uncertain_adaptive.toml"}


@pytest.fixture(scope="module")
def fcu_build():
    return built("float32")


def test_readme_table_has_a_row_per_plant_and_the_stated_ratio():
    assert set(TABLE) == set(PLANTS)
    for plant, cells in TABLE.items():
        b, a = (int(re.search(r"\((\d+)\)", c).group(1)) for c in cells[1:3])
        assert cells[3] == f"{a / b:.0%}"
        for c, n in ((cells[1], b), (cells[2], a)):
            assert c.startswith(f"{2.5 * n:.1f} ms ({n})")
        # the rows name the plant the scenario flies
        assert delaymargin._plant(scenario.load(ROOT / PLANTS[plant]).knobs()) == plant


def test_readme_states_the_criterion_the_sweep_applies():
    text = " ".join(README.split(TITLE, 1)[1].split("\n\n", 1)[0].split())
    assert (f"roll angle is inside the 5 % settling band for good from {10 - delaymargin.SETTLED_BY_S:g} s at the "
            f"latest, and its roll overshoot is at most {delaymargin.MAX_OVERSHOOT_PCT:g} %") in text
    assert f"bisected over 0 to {delaymargin.MAX_SAMPLES} periods" in text


@pytest.mark.parametrize("plant", sorted(PLANTS))
@pytest.mark.parametrize("adaptive", [False, True], ids=["baseline", "adaptive"])
def test_readme_delay_edges_fly_as_stated(fcu_build, tmp_path, plant, adaptive):
    cells = TABLE[plant]
    d = int(re.search(r"\((\d+)\)", cells[2 if adaptive else 1]).group(1))
    why = dict(part.split(": ", 1) for part in cells[4].split("; "))["adaptive" if adaptive else "baseline"]
    base = scenario.load(ROOT / PLANTS[plant])
    sc = replace(base, adapt=adaptive, name=f"{base.name}_{'adaptive' if adaptive else 'baseline'}")
    assert period_us(fcu_build.manifest) == 2500
    edge = delaymargin.fly(sc, fcu_build, d, tmp_path)
    assert edge.ok, f"{plant}, {d} periods: {edge.why}"
    past = delaymargin.fly(sc, fcu_build, d + 1, tmp_path)
    assert not past.ok and delaymargin.cell_why(past) == why
    if adaptive and plant == "nominal":
        # what the README says of this flight: the lateral ||Theta|| grows more than tenfold from 4 s on
        tel = past.result.telemetry
        lat = tel["theta_norm_lat"]
        assert lat[-1] > 10.0 * lat[np.searchsorted(tel["t"], 4.0)]


@pytest.mark.parametrize("plant", sorted(PLANTS))
@pytest.mark.parametrize("adaptive", [False, True], ids=["baseline", "adaptive"])
def test_separate_process_mode_tolerates_the_same_delays(fcu_build, tmp_path, plant, adaptive):
    """What the README says of ``--mode process``: the same edge in every cell (MAVLink HIL, no CAN encoding)."""
    d = int(re.search(r"\((\d+)\)", TABLE[plant][2 if adaptive else 1]).group(1))
    base = scenario.load(ROOT / PLANTS[plant])
    sc = replace(base, adapt=adaptive, name=f"{base.name}_{'adaptive' if adaptive else 'baseline'}")
    assert delaymargin.fly(sc, fcu_build, d, tmp_path, mode="process").ok
    assert not delaymargin.fly(sc, fcu_build, d + 1, tmp_path, mode="process").ok


def test_the_criterion_fails_a_lost_an_unsettled_and_an_overshooting_flight():
    """judge() on constructed traces: the three ways a flight fails, and one that meets it."""
    from types import SimpleNamespace

    sc = scenario.load(ROOT / "scenarios" / "a_nominal_baseline.toml")
    t = np.arange(4001) * 0.0025
    rad = np.pi / 180.0

    def flight(phi_deg, diverged=False):
        return SimpleNamespace(scenario=sc, traces={"t": t, "phi": phi_deg * rad}, diverged=diverged,
                               t_end_s=10.0, reason="|beta| beyond")

    step = np.where(t >= 0.5, 45.0 * (1.0 - np.exp(-(t - 0.5) / 0.5)), 0.0)    # settles within 5 % at 2.0 s
    assert delaymargin.judge(flight(step))[0]
    assert delaymargin.judge(flight(step, diverged=True))[1].startswith("lost at 10.00 s")
    late = np.where(t >= 8.5, 45.0, 30.0 * (t >= 0.5))                              # in the band from 8.5 s only
    assert "not settled" in delaymargin.judge(flight(late))[1]
    over = step + np.where((t > 1.0) & (t < 1.5), 25.0, 0.0)                         # up to 64 deg: 42 % over
    ok, why, overshoot, _ = delaymargin.judge(flight(over))
    assert not ok and "overshoot" in why and overshoot > 25.0


@pytest.mark.parametrize("args, message", [
    (["nowhere.toml"], "nowhere.toml: no such scenario file"),
    (["--max-samples", "0"], "--max-samples: must be >= 1, got 0"),
])
def test_the_sweep_reports_bad_input_in_one_line_with_exit_2(tmp_path, args, message):
    import subprocess
    import sys

    proc = subprocess.run([sys.executable, "-m", "sil.delaymargin", *args, "--out", str(tmp_path / "o"),
                           "--md", str(tmp_path / "t.md")], capture_output=True, text=True, cwd=ROOT)
    assert proc.returncode == 2 and "Traceback" not in proc.stderr
    assert len(proc.stderr.strip().splitlines()) == 1 and proc.stderr.strip().endswith(message)
    assert not (tmp_path / "t.md").exists()
