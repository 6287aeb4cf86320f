"""Monte Carlo campaign throughput: 1,000 cases of 30 s (each flown twice: baseline and adaptive) of the
example campaign (campaigns/ghv_roll45.toml) in batch mode on all local cores; target under 60 s wall.

``crmgen campaign`` is run as a user runs it (fresh results directory, flight code generated beforehand and
passed with --gen so that code generation is not timed). Prints the wall time against the target, the CPU
time of the workers (the machine may be shared: CPU time per case does not depend on that), and, for scale,
the per-case cost of the single-case reference path (the plant's Python API, one call per tick).
BENCH_CAMPAIGN_CASES=N runs N cases instead and extrapolates linearly to 1,000, saying so.
"""

from __future__ import annotations

import os
import resource
import shutil
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
CONFIG = ROOT / "campaigns" / "ghv_roll45.toml"
TARGET_S = 60.0
CASES = 1000


def main() -> int:
    from generator.cli import main as crmgen
    from sil.build import codegen
    from sil.campaign import config, sim

    n = int(os.environ.get("BENCH_CAMPAIGN_CASES", CASES))
    (ROOT / "build" / "campaign").mkdir(parents=True, exist_ok=True)
    # batch mode only: the example without its full-stack sample (that is the SIL's speed, bench_sil.py)
    cfg = ROOT / "build" / "campaign" / "bench_ghv_roll45.toml"
    text = CONFIG.read_text().replace('"../', f'"{CONFIG.parent}/../')
    cfg.write_text(text.replace("full_stack_sample = 2", "full_stack_sample = 0"))
    camp = config.load(cfg, cases=n)
    if camp.full_stack_sample != 0:
        print(f"bench_campaign: {CONFIG}: could not switch the full-stack sample off")
        return 1
    gen = ROOT / "build" / "campaign" / "bench-gen" / camp.numeric
    codegen(Path(camp.design_path), gen, camp.numeric)
    cores = os.cpu_count() or 1
    load = os.getloadavg()[0]
    out = Path(tempfile.mkdtemp(prefix="bench-campaign-", dir=ROOT / "build" / "campaign"))
    try:
        # untimed warm-up: builds the batch library (cached by content hash) and the plant kernel
        sim.fly_batch(sim.Flight(camp, str(gen)), [0])
        r0 = resource.getrusage(resource.RUSAGE_CHILDREN)
        s0 = resource.getrusage(resource.RUSAGE_SELF)
        t0 = time.perf_counter()
        rc = crmgen(["campaign", str(cfg), "--cases", str(n), "--out", str(out), "--gen", str(gen),
                     "--no-progress"])
        wall = time.perf_counter() - t0
        r1 = resource.getrusage(resource.RUSAGE_CHILDREN)
        s1 = resource.getrusage(resource.RUSAGE_SELF)
        if rc != 0:
            print(f"bench_campaign: crmgen campaign exited {rc}")
            return 1
        cpu = (r1.ru_utime - r0.ru_utime + r1.ru_stime - r0.ru_stime
               + s1.ru_utime - s0.ru_utime + s1.ru_stime - s0.ru_stime)
        flights = n * len(camp.controllers)
        print(f"campaign: {n} cases x {len(camp.controllers)} controllers ({flights} flights) of "
              f"{camp.duration_s:g} s, batch {camp.batch_size} cases per task, {cores} cores, load average "
              f"{load:.1f} before the run")
        print(f"  wall {wall:.1f} s ({n / wall:.1f} cases/s), CPU {cpu:.1f} s ({1e3 * cpu / n:.0f} ms per case, "
              f"{1e3 * cpu / flights / camp.duration_s:.2f} ms per flight-second; "
              f"{flights * camp.duration_s / cpu:.0f}x real time per core)")
        if n == CASES:
            ratio = wall / TARGET_S
            print(f"  1,000 cases of 30 s: {wall:.1f} s wall, target < {TARGET_S:.0f} s: ratio {ratio:.2f}"
                  f"{'' if wall < TARGET_S else '  MISSED'}")
        else:
            est = wall * CASES / n
            print(f"  EXTRAPOLATED from {n} cases (linear): 1,000 cases ~ {est:.0f} s wall, target < "
                  f"{TARGET_S:.0f} s: ratio {est / TARGET_S:.2f}{'' if est < TARGET_S else '  MISSED'}")
        print(f"  CPU-bound estimate on {cores} idle cores: {cpu * CASES / n / cores:.0f} s for 1,000 cases "
              f"(CPU time / cores; an estimate, not a measurement)")
        # the single-case reference path, for scale (3 cases)
        fl = sim.Flight(camp, str(gen))
        t0 = time.perf_counter()
        for i in range(3):
            sim.fly_single(fl, i)
        single = (time.perf_counter() - t0) / 3
        t0 = time.perf_counter()
        sim.fly_batch(fl, [0, 1, 2])
        batch3 = (time.perf_counter() - t0) / 3
        print(f"  per case on one core: single-case reference (Plant API, a Python call per tick) {single:.2f} s; "
              f"batch step {batch3:.3f} s ({single / batch3:.0f}x)")
    finally:
        shutil.rmtree(out, ignore_errors=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
