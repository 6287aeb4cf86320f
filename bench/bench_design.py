"""Synthesis speed: both GHV axes after imports (target < 200 ms) and `crmgen design` as a process (< 3 s)."""

import statistics
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
DESIGNS = [ROOT / "vehicles" / "ghv_m6_80kft.toml", ROOT / "vehicles" / "ghv_m6_80kft_linearized.toml"]


def main() -> int:
    t0 = time.perf_counter()
    from generator import linsys, model, synthesis  # noqa: F401
    t_import = time.perf_counter() - t0
    print(f"imports (numpy, scipy, cvxpy, clarabel, generator): {1e3 * t_import:.0f} ms (reference: paid once by "
          f"the process below, inside its < 3 s target)")
    for path in DESIGNS:
        if not path.exists():
            continue
        v = model.load(path)
        runs = []
        for _ in range(7):
            t0 = time.perf_counter()
            for ax in v.axes.values():
                synthesis.synthesise(ax, linsys.augment(ax))
            runs.append(time.perf_counter() - t0)
        first, med = runs[0], statistics.median(runs[1:])
        print(f"synthesis of both axes of {path.name} (LQR, nine steps, LMI): first {1e3 * first:.0f} ms, "
              f"median of 6 more {1e3 * med:.0f} ms; target < 200 ms: first/target = {first / 0.2:.2f}")
    # `crmgen design` exits 0 when the certificate passes, 1 when it fails (README); anything else (a crash, a
    # refused input) would time as fast, so the process must give the code its certificate calls for.
    from generator import design
    expected = 0 if design.run(DESIGNS[0])["certificate_ok"] else 1
    crmgen = Path(sys.executable).with_name("crmgen")
    walls = []
    for _ in range(3):
        t0 = time.perf_counter()
        p = subprocess.run([str(crmgen), "design", str(DESIGNS[0]), "--quiet"], capture_output=True, text=True)
        walls.append(time.perf_counter() - t0)
        if p.returncode != expected:
            print(f"bench_design: `crmgen design {DESIGNS[0].name}` exited {p.returncode}, expected {expected} "
                  f"(certificate {'passes' if expected == 0 else 'fails'}):\n{p.stdout}{p.stderr}", file=sys.stderr)
            return 1
    print(f"`crmgen design {DESIGNS[0].name}` as a process (synthesis, certificate, margins, report): "
          f"median {statistics.median(walls):.2f} s of 3 (exit {p.returncode}, as its certificate calls for); "
          f"target < 3 s: ratio {statistics.median(walls) / 3.0:.2f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
