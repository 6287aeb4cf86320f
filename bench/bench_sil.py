"""SIL harness cost: the full stack (plant + CAN or MAVLink HIL + ground link + generated C) on one core, for
the GHV's scenario (c) (uncertain, adaptive) and, in the same run, the F-16 of JSBSim (scenarios/f16/,
uncertain, adaptive).

Real-time factors differ by 4x and more between machines, so each mode is stated as its cost per tick against
the plant alone (the same number of ticks of sensors + truth + step, commands held) measured beside it: the
separate-process mode is the full-stack benchmark; CAN in the loop (in-process) is measured and reported,
without a target. The F-16's figures are also given against the GHV's of the same run."""

import os
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
FLIGHT_S = 5.0
MODES = (("inproc", "in-process: cffi FCU, python-can virtual CAN (6 nodes), BLF log, UDP ground link"),
         ("process", "separate process: FCU executable, MAVLink HIL over UDP, UDP ground link"))


def _plant_tick_s(sc, b) -> float:
    """Seconds per tick of the scenario's plant alone (sensors + truth + step), the better of two runs."""
    from sil.flight import condition, make_plant

    p = make_plant(sc, b.manifest)
    tp = p.trim(*condition(sc, b.manifest))
    n = int(FLIGHT_S * b.manifest["rate_hz"])
    T = 1.0 / b.manifest["rate_hz"]
    best = None
    for _ in range(2):
        t0 = time.perf_counter()
        for _ in range(n):
            p.sensors()
            p.truth()
            p.step(tp.commands_deg, T)
        w = (time.perf_counter() - t0) / n
        best = w if best is None else min(best, w)
    return best


def measure(label: str, design: Path, scenario_file: Path, out: Path) -> dict:
    """Per mode the tick cost of the whole stack (the better of two flights) and the plant's alone."""
    from sil import build, runner, scenario

    gen = out / "gen" / "float32"
    build.codegen(design, gen, "float32")
    b = build.build(gen, out / "fcu" / "float32")
    sc = scenario.load(scenario_file)
    plant_s = _plant_tick_s(sc, b)
    print(f"{label}: scenario {sc.name}, {FLIGHT_S:g} s of flight at {b.manifest['rate_hz']:g} Hz, one core "
          f"(cpu {sorted(os.sched_getaffinity(0))}); plant alone (sensors + truth + step) {1e6 * plant_s:.1f} us "
          f"per tick")
    res = {"plant": plant_s}
    for mode, what in MODES:
        best = None
        for _ in range(2):
            r = runner.run(sc, b, out / mode, mode=mode, duration_s=FLIGHT_S)
            tick = r.wall_s / round(r.t_end_s * b.manifest["rate_hz"])
            best = tick if best is None else min(best, tick)
            if mode == "inproc":
                res["fps"] = r.counts["can_frames_sent"] / r.t_end_s   # CAN frames per second of flight
        res[mode] = best
        print(f"  {what}: {1e6 * best:.0f} us per tick ({1.0 / (best * b.manifest['rate_hz']):.1f}x real time), "
              f"{best / plant_s:.1f}x the plant alone")
    return res


def main() -> int:
    os.sched_setaffinity(0, {min(os.sched_getaffinity(0))})   # one core; the FCU process inherits it
    ghv = measure("GHV", ROOT / "vehicles" / "ghv_m6_80kft_linearized.toml",
                  ROOT / "scenarios" / "c_uncertain_adaptive.toml", ROOT / "build" / "sil" / "bench")
    f16 = measure("F-16 (JSBSim)", ROOT / "vehicles" / "f16_m06_15kft.toml",
                  ROOT / "scenarios" / "f16" / "d_uncertain_adaptive.toml", ROOT / "build" / "sil" / "bench-f16")
    print(f"F-16 against the GHV in this run: plant {f16['plant'] / ghv['plant']:.2f}x per tick, "
          + ", ".join(f"{mode} {f16[mode] / ghv[mode]:.2f}x" for mode, _ in MODES))
    fps = ghv["fps"]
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


if __name__ == "__main__":
    sys.exit(main())
