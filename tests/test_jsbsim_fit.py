"""crmgen linearize fits the starting tuning to the aircraft's actuators: the command range the surfaces hold at
the design's uncertain effectiveness, and a loop slow enough for their rate limits, each judged by the design-time
flight check and said in the file and on the command's output."""

from __future__ import annotations

import re

import pytest

from generator import design
from generator.cli import main as crmgen


@pytest.fixture(scope="module")
def c172(tmp_path_factory):
    out = tmp_path_factory.mktemp("c172") / "c172p.toml"
    assert crmgen(["linearize", "--fdm", "jsbsim", "--aircraft", "c172p", "--mach", "0.15", "--altitude-ft", "5000",
                   "--quiet", "--out", str(out)]) == 0
    return out


def test_a_light_aircraft_gets_the_pitch_rate_command_its_elevator_holds(c172):
    text = c172.read_text()
    m = re.search(r'\{ name = "q", unit = "rad/s", cmd_min = (-[0-9.]+), cmd_max = ([0-9.]+) \}', text)
    lo, hi = float(m.group(1)), float(m.group(2))
    assert lo == -hi and 0.05 < hi < 0.5                       # narrowed from the default +-0.5 rad/s
    assert "# command range +-" in text and "at 50% effectiveness with the trim" in text
    d = design.run(c172)
    fc = d["axes"]["longitudinal"]["flight_check"]
    assert fc["ok"] and d["certificate_ok"]
    # every step of the range is holdable, and the surfaces would not hold one a third wider
    assert all(f["holdable"] for f in fc["flights"])
    from generator import flightcheck
    from generator.codegen import discretize
    import numpy as np

    dd = discretize.build(d, "longitudinal")
    trim = flightcheck.trim_of(d, "longitudinal")
    rest = [flightcheck.steady_state(dd, 0.5, np.array([sign * 1.3 * hi]), trim)[1] for sign in (1.0, -1.0)]
    assert any(not ((dd.u_min <= u).all() and (u <= dd.u_max).all()) for u in rest)


def test_a_transport_gets_a_roll_loop_its_rate_limited_ailerons_follow(tmp_path, capsys):
    out = tmp_path / "b737.toml"
    assert crmgen(["linearize", "--fdm", "jsbsim", "--aircraft", "737", "--mach", "0.78", "--altitude-ft", "35000",
                   "--out", str(out)]) == 0
    said = capsys.readouterr().out
    assert re.search(r"fitted to the actuators: lateral: time constant 0\.6 s -> [0-9.]+ s \(limit cycle", said)
    text = out.read_text()
    assert "slowed from 0.6 s until the flight check's steps fly (limit cycle at 0.6 s" in text
    d = design.run(out)
    assert d["axes"]["lateral"]["flight_check"]["ok"] and d["certificate_ok"]


def test_an_aircraft_whose_design_fails_an_assumption_is_still_written_and_said_so(tmp_path, capsys):
    """The PA-28 at Mach 0.15 has a right-half-plane transmission zero: no fitting, the file as the starting
    tuning makes it, and the command says why (crmgen design then refuses it in one line)."""
    out = tmp_path / "pa28.toml"
    assert crmgen(["linearize", "--fdm", "jsbsim", "--aircraft", "pa28", "--mach", "0.15", "--altitude-ft", "3000",
                   "--out", str(out)]) == 0
    said = capsys.readouterr().out
    assert "fitted to the actuators: not fitted: the file does not design (" in said and "Assumption 2d" in said
    assert out.exists() and crmgen(["design", str(out), "--quiet"]) == 2
