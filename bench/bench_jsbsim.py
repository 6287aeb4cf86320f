"""JSBSim plant cost per 400 Hz tick (step + sensors + truth: what the flight core calls each frame) against the
GHV plant's (sil.plant.Plant, its compiled kernel: 5 RK4 steps per frame), measured side by side in this run.
Target: the JSBSim plant costs at most 2x the GHV plant per tick."""

import sys
import time

from bench_plant import best_of   # bench/ is the script's folder, first on sys.path

TARGET = 2.0
TICKS = 4000                 # 10 s of flight at 400 Hz


def per_tick(plant, commands, restart) -> float:
    def run():
        restart()
        for _ in range(TICKS):
            plant.step(commands, 1.0 / 400.0)
            plant.sensors()
            plant.truth()
    t_restart = best_of(restart, 5)
    return (best_of(run, 5) - t_restart) / TICKS


def main() -> int:
    from sil.jsbsim import INTEGRATOR_NAME, JsbsimPlant
    from sil.plant import Plant

    ghv = Plant()
    tp = ghv.trim(6.0, 80000.0)
    ghv_u = tuple(float(x) for x in tp.commands_deg)
    f16 = JsbsimPlant("f16")
    f16_u = f16.trim(0.6, 15000.0).commands_deg

    t_ghv = per_tick(ghv, ghv_u, lambda: ghv.trim(6.0, 80000.0))
    t_f16 = per_tick(f16, f16_u, lambda: f16.set_initial({}))
    ratio = t_f16 / t_ghv
    print(f"GHV plant (compiled kernel, 5 RK4 steps of 0.5 ms per tick): {1e6 * t_ghv:.1f} us per tick "
          f"({1.0 / (400.0 * t_ghv):.0f}x real time)")
    print(f"JSBSim F-16 (1 step of 2.5 ms per tick, {INTEGRATOR_NAME}): {1e6 * t_f16:.1f} us per tick "
          f"({1.0 / (400.0 * t_f16):.0f}x real time)")
    print(f"JSBSim / GHV per tick: {ratio:.2f}x; target <= {TARGET:g}x: "
          f"{'met' if ratio <= TARGET else 'MISSED'}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
