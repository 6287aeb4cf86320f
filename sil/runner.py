"""``crmgen sil run``'s flight of one scenario: the scenario's plant, trimmed at the design's flight condition,
flown by the flight core (sil/flight.py) with the FCU of a build.

The loop itself, its order of events per tick and its hooks are in sil/flight.py; this module only chooses
what to fly from the scenario file.
"""

from __future__ import annotations

from pathlib import Path

from .build import Build
from .flight import MODES, RunResult, flight_condition, fly, trimmed
from .scenario import Scenario

__all__ = ["MODES", "RunResult", "flight_condition", "run"]


def run(scenario: Scenario, build: Build, out_dir: Path, mode: str = "inproc",
        duration_s: float | None = None, pace: float | None = None,
        gcs_mirror: tuple[str, int] | None = None, hil_quantise_like_can: bool = False,
        hooks=(), signing_key: bytes | None = None) -> RunResult:
    """Fly ``scenario`` with the FCU of ``build``; write the logs into ``out_dir``.

    ``duration_s`` shortens the flight (tests); the scenario's own duration otherwise. ``pace``, ``gcs_mirror``
    (an outside ground station: the FCU's ground link 1), ``hil_quantise_like_can``, ``hooks`` and
    ``signing_key`` (MAVLink 2 signing on both ground links): see sil.flight.fly.
    """
    from .build import period_us

    T = period_us(build.manifest) * 1e-6
    duration = scenario.duration_s if duration_s is None else min(duration_s, scenario.duration_s)
    plant, fcu_trim, y_trim, summary = trimmed(scenario, build)
    return fly(scenario, build, out_dir, plant, fcu_trim, y_trim, mode=mode, n_ticks=int(round(duration / T)),
               pace=pace, gcs_mirror=gcs_mirror, hil_quantise_like_can=hil_quantise_like_can, hooks=hooks,
               trim_summary=summary, signing_key=signing_key)
