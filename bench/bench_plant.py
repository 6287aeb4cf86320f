"""GHV 6-DOF plant speed: 1 s of flight at the plant's integration rate (2000 Hz, RK4) single (target
< 10 ms), and 1,000 vehicles stepped together (target: at least 50x cheaper per vehicle than one)."""

import sys
import time

import numpy as np


def best_of(fn, repeats):
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return min(times)


def main() -> int:
    from sil.plant import RATE_HZ, Plant, PlantConfig, Uncertainty
    from sil.plant.batch import PlantBatch

    steps = int(RATE_HZ)                         # 1 s of flight
    config = PlantConfig(uncertainty=Uncertainty.paper())
    print(f"plant: RK4 at {RATE_HZ:.0f} Hz, 18 states (12 rigid body + 6 actuator), paper's three uncertainties")

    results = {}
    for backend in ("c", "numpy"):
        plant = Plant(config, backend=backend)
        tp = plant.trim()
        u = tp.commands_deg

        def per_step():
            plant.trim()
            for _ in range(steps):
                plant.step(u)

        def per_frame():                         # the SIL's use: one call per 400 Hz frame, 5 RK4 steps
            plant.trim()
            for _ in range(400):
                plant.step(u, 1.0 / 400.0)

        reps = 7 if backend == "c" else 2
        t_trim = best_of(lambda: plant.trim(), reps)
        s_best = best_of(per_step, reps)
        f_best = best_of(per_frame, reps)
        s_best -= t_trim
        f_best -= t_trim
        results[backend] = s_best / steps
        print(f"single ({backend:5s}): 1 s of flight = {steps} steps called one by one: {1e3 * s_best:.2f} ms "
              f"({steps / s_best:,.0f} steps/s); as 400 calls of 5 steps: {1e3 * f_best:.2f} ms; "
              f"target < 10 ms: ratio {s_best / 0.010:.3f}{'' if s_best < 0.010 else '  MISSED'}")

    n = 1000
    rng = np.random.default_rng(1)
    configs = [PlantConfig(uncertainty=Uncertainty(effectiveness=float(rng.uniform(0.6, 1.0)),
                                                   cg_shift_ft=float(rng.uniform(0.0, 1.6)),
                                                   roll_scale=float(rng.uniform(0.1, 1.0))))
               for _ in range(n)]
    batch = PlantBatch(configs)
    t0 = time.perf_counter()
    batch.trim()
    t_trim = time.perf_counter() - t0
    k = 100
    b_best = best_of(lambda: batch.step(batch.u, k / RATE_HZ), 3)
    per_vehicle = b_best / k / n
    print(f"batch (numpy) of {n} vehicles, own knobs each: trim {1e3 * t_trim:.0f} ms; "
          f"{1e6 * b_best / k:.0f} us per step of all = {1e6 * per_vehicle:.2f} us per vehicle-step; "
          f"1 s of flight of all {n}: {b_best / k * steps:.1f} s (target: per vehicle-step, against the two below)")
    for backend, label in (("numpy", "numpy single step (same code, N = 1)"), ("c", "compiled single step")):
        ratio = results[backend] / per_vehicle
        print(f"  per vehicle vs the {label} ({1e6 * results[backend]:.2f} us): {ratio:.1f}x cheaper; "
              f"target >= 50x: ratio {ratio / 50.0:.2f}{'' if ratio >= 50.0 else '  MISSED'}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
