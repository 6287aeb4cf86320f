"""SIL real-time factor: the full stack (plant + CAN or MAVLink HIL + ground link + generated C) on one core,
scenario (c) (uncertain GHV, adaptive) and, beside it in the same run, the F-16 of JSBSim (scenarios/f16/,
uncertain, adaptive). Target: at least 50x real time for the GHV's separate-process mode.

Prints, per plant and mode, simulated seconds over wall seconds of the lockstep loop, and, to show where the
time goes, the plant alone (the same number of ticks with the commands held) on the same core."""

import os
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
TARGET = 50.0
FLIGHT_S = 5.0


def main() -> int:
    os.sched_setaffinity(0, {min(os.sched_getaffinity(0))})   # one core; the FCU process inherits it
    from sil import build, runner, scenario
    from sil.plant import Plant, PlantConfig, Uncertainty

    out = ROOT / "build" / "sil" / "bench"
    gen = out / "gen" / "float32"
    build.codegen(ROOT / "vehicles" / "ghv_m6_80kft_linearized.toml", gen, "float32")
    b = build.build(gen, out / "fcu" / "float32")
    sc = scenario.load(ROOT / "scenarios" / "c_uncertain_adaptive.toml")
    ghv = {}
    print(f"scenario {sc.name}, {FLIGHT_S:g} s of flight at {b.manifest['rate_hz']:g} Hz, one core "
          f"(cpu {sorted(os.sched_getaffinity(0))})")
    for mode, what in (("inproc", "in-process: cffi FCU, python-can virtual CAN (6 nodes), BLF log, UDP ground link"),
                       ("process", "separate process: FCU executable, MAVLink HIL over UDP, UDP ground link")):
        best = None
        for _ in range(2):
            r = runner.run(sc, b, out / mode, mode=mode, duration_s=FLIGHT_S)
            rtf = r.t_end_s / r.wall_s
            best = rtf if best is None else max(best, rtf)
            if mode == "inproc":
                fps = r.counts["can_frames_sent"] / r.t_end_s   # CAN frames per second of flight
        ghv[mode] = best
        print(f"{what}: {best:.1f}x real time ({1e6 / (best * b.manifest['rate_hz']):.0f} us per tick, the "
              f"better of two runs); target >= {TARGET:g}x: ratio {best / TARGET:.2f}")
    p = Plant(PlantConfig(uncertainty=Uncertainty(0.6, 1.6, 0.1)))
    tp = p.trim(6.0, 80000.0)
    n = int(FLIGHT_S * b.manifest["rate_hz"])
    t0 = time.perf_counter()
    for _ in range(n):
        p.sensors()
        p.step(tp.commands_deg, 1.0 / b.manifest["rate_hz"])
    wall = time.perf_counter() - t0
    print(f"plant alone ({p.backend} kernel, sensors + step per tick): {FLIGHT_S / wall:.0f}x real time "
          f"({1e6 * wall / n:.0f} us per tick)")
    _f16(build, runner, scenario, out, ghv, wall / n)
    # What one CAN frame costs on python-can's virtual bus with the SIL's six nodes (send + every node's recv).
    import can

    buses = [can.Bus(interface="virtual", channel="bench-sil", preserve_timestamps=True) for _ in range(6)]
    msg = can.Message(arbitration_id=0x100, data=bytes(8), is_extended_id=False)
    frames = 4000
    t0 = time.perf_counter()
    for _ in range(frames):
        buses[0].send(msg)
        for bb in buses[1:]:
            bb.recv(timeout=0.0)
    per_frame = (time.perf_counter() - t0) / frames
    for bb in buses:
        bb.shutdown()
    print(f"python-can virtual bus, 6 nodes: {1e6 * per_frame:.0f} us per frame delivered; the SIL's "
          f"{fps:.0f} frames per second of flight alone cap the in-process mode at {1.0 / (fps * per_frame):.0f}x "
          "real time")
    return 0


def _f16(build, runner, scenario, out, ghv: dict, ghv_plant_tick_s: float) -> None:
    """The F-16 of JSBSim through the same stack, beside the GHV's figures of this run."""
    from sil.flight import flight_condition, make_plant

    gen = out / "gen-f16" / "float32"
    build.codegen(ROOT / "vehicles" / "f16_m06_15kft.toml", gen, "float32")
    b = build.build(gen, out / "fcu-f16" / "float32")
    sc = scenario.load(ROOT / "scenarios" / "f16" / "d_uncertain_adaptive.toml")
    print(f"F-16 (JSBSim), scenario {sc.name}, {FLIGHT_S:g} s:")
    for mode in ("inproc", "process"):
        best = None
        for _ in range(2):
            r = runner.run(sc, b, out / f"f16-{mode}", mode=mode, duration_s=FLIGHT_S)
            best = max(best or 0.0, r.t_end_s / r.wall_s)
        print(f"  {mode}: {best:.1f}x real time ({1e6 / (best * b.manifest['rate_hz']):.0f} us per tick); the GHV's "
              f"in the same run {ghv[mode]:.1f}x: ratio {best / ghv[mode]:.2f}")
    p = make_plant(sc, b.manifest)
    tp = p.trim(*flight_condition(b.manifest))
    n = int(FLIGHT_S * b.manifest["rate_hz"])
    T = 1.0 / b.manifest["rate_hz"]
    t0 = time.perf_counter()
    for _ in range(n):
        p.sensors()
        p.truth()
        p.step(tp.commands_deg, T)
    wall = time.perf_counter() - t0
    print(f"  plant alone (JSBSim, sensors + truth + step per tick): {1e6 * wall / n:.0f} us per tick, "
          f"{wall / n / ghv_plant_tick_s:.2f}x the GHV plant's")


if __name__ == "__main__":
    sys.exit(main())
