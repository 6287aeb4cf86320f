"""JSBSim's own answer to "where does this surface go, and how fast": the unmodified aircraft as installed, its
flight control as it is, held still in the air (JSBSim's ``forces/hold-down``: the state does not move, so its
stability augmentation sees the aircraft at rest) while its normalised command is set to -1 and +1.

The independent truth of tests/test_jsbsim_limits.py: nothing here reads the aircraft's XML; the surface is
read from the property its aerodynamics read, after the flight control has settled.
"""

from __future__ import annotations

import math
import re
import tempfile
from dataclasses import dataclass

DT_S = 1.0 / 400.0
#: Settled: the surface property unchanged (to 1e-12 relative) for this many frames in a row ...
STILL_FRAMES = 200
#: ... within this much simulated time.
SETTLE_S = 120.0
#: A rate limiter shows as a run of frames at one rate: this many at least.
RUN_FRAMES = 10
#: A run that ends this close to 0 (rounding of a traverse through it) is not on the other side.
EPS_DEG = 1e-9
COMMANDS = {"elevator": "fcs/elevator-cmd-norm", "aileron": "fcs/aileron-cmd-norm", "rudder": "fcs/rudder-cmd-norm"}
DEG = 180.0 / math.pi
#: Where the aircraft's own data logs would go (removed with the process).
_LOGS = tempfile.TemporaryDirectory(prefix="jsbsim-truth-")


def original(name: str):
    """The installed aircraft ``name``, loaded as JSBSim loads it (at 400 Hz), in the air at 10,000 ft and
    200 kt and held there. A property it reads that only FlightGear would provide (``/sim/...``, ``/controls/...``)
    is created at 0, as FlightGear would leave it untouched."""
    import jsbsim

    from sil.jsbsim.quiet import quiet

    with quiet():
        jsbsim.FGJSBBase().debug_lvl = 0
        fdm = jsbsim.FGFDMExec(None)
        fdm.set_debug_level(0)
        fdm.set_dt(DT_S)
        # the aircraft's own <output> logs (B17, global5000, ...) go to a folder of their own, and none is written
        fdm.set_output_path(_LOGS.name)
        if not fdm.load_model(name):
            raise RuntimeError(f"JSBSim does not load {name}")
        fdm.disable_output()
        fdm["ic/h-sl-ft"] = 10000.0
        fdm["ic/vc-kts"] = 200.0
        pm = fdm.get_property_manager()
        for _ in range(20):
            try:
                fdm.run_ic()
                break
            except jsbsim.BaseError as exc:
                missing = re.search(r"The property (\S+) does not exist", str(exc))
                if missing is None:
                    raise
                pm.get_node(missing.group(1), True).set_double_value(0.0)
        fdm["forces/hold-down"] = 1
    return fdm


def _settle(fdm, prop: str) -> list[float]:
    """Run until ``prop`` stops changing (or SETTLE_S); the values, one per frame."""
    out, still = [], 0
    for _ in range(int(SETTLE_S / DT_S)):
        fdm.run()
        v = fdm[prop]
        if out and abs(v - out[-1]) <= 1e-12 * (1.0 + abs(v)):
            still += 1
        else:
            still = 0
        out.append(v)
        if still >= STILL_FRAMES:
            break
    return out


@dataclass(frozen=True)
class Measured:
    """A surface of the original aircraft, in the aircraft convention of the surface (deg, deg/s)."""

    at_minus_1: float                 # settled position at a full negative command
    at_plus_1: float
    settled: bool                     # both settled within SETTLE_S
    runs: tuple[tuple[float, float, float, int], ...]   # (rate, from, to, frames) of every constant-rate run

    @property
    def travel(self) -> tuple[float, float]:
        return min(self.at_minus_1, self.at_plus_1), max(self.at_minus_1, self.at_plus_1)

    def rate(self) -> float | None:
        """The slowest side's fastest constant-rate run (a rate limiter's traverse shows as runs at its rate; a
        zero-centred scale gives each side its own); None where no run reaches RUN_FRAMES on a side the
        surface moves on (no rate limiter: a jump, or a lag's exponential)."""
        lo, hi = self.travel
        sides = []
        sides_ = ((lambda a, b: min(a, b) < -EPS_DEG, lo < 0.0), (lambda a, b: max(a, b) > EPS_DEG, hi > 0.0))
        for on_side, moves in sides_:
            if not moves:
                continue
            rs = [abs(r) for r, a, b, _ in self.runs if on_side(a, b)]
            if not rs:
                return None
            sides.append(max(rs))
        return min(sides) if sides else None


def measure(name: str, surface: str, prop: str, sign: float = 1.0) -> Measured:
    """Command the surface to -1, then +1, then -1 again on the original aircraft; read ``prop`` (deg if its
    name ends in -deg, else rad) times ``sign`` after each settles, and the constant-rate runs of both steps."""
    fdm = original(name)
    unit = 1.0 if prop.endswith("-deg") else DEG
    cmd = COMMANDS[surface]
    traces, settled = [], True
    for u in (-1.0, 1.0, -1.0):
        fdm[cmd] = u
        tr = [sign * unit * v for v in _settle(fdm, prop)]
        settled = settled and len(tr) < int(SETTLE_S / DT_S)
        traces.append(tr)
    runs = []
    for tr in traces[1:]:
        runs += _runs(tr)
    return Measured(at_minus_1=traces[0][-1], at_plus_1=traces[1][-1], settled=settled, runs=tuple(runs))


def _runs(trace: list[float]) -> list[tuple[float, float, float, int]]:
    rates = [(b - a) / DT_S for a, b in zip(trace, trace[1:])]
    out, start = [], 0
    for k in range(1, len(rates) + 1):
        if k < len(rates) and rates[k] != 0.0 and abs(rates[k] - rates[start]) <= 1e-6 * abs(rates[start]):
            continue
        n = k - start
        if rates[start] != 0.0 and n >= RUN_FRAMES:
            out.append((rates[start], trace[start], trace[k], n))
        start = k
    return out
