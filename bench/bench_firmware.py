#!/usr/bin/env python3
"""Firmware figures: size and worst-case stack per module of each image, and instructions per controller
step on the target, counted under QEMU by the TCG plugin (firmware/qemu/insn_window.c).

Instruction counts are exact for QEMU's execution of the image; they are not cycle counts (no pipeline,
flash wait states or FPU latencies are modelled). Time figures below assume one cycle per instruction,
which is a lower bound on a Cortex-M4 or M0+.
"""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "firmware" / "tools"))
import fw_pil as pil  # noqa: E402
import pil_sil  # noqa: E402
import stack_report  # noqa: E402

IMAGES = ["m4-float32", "m4-fixed", "m0plus-fixed"]


def main() -> int:
    targets = [f"build/fw/{i}/image.elf" for i in IMAGES] + \
              ["build/fw/host-float32/image.elf", "build/fw/host-fixed/image.elf", "fw-plugin"]
    r = subprocess.run(["make", "-s", "--no-print-directory", *targets], cwd=ROOT, capture_output=True, text=True)
    if r.returncode != 0:
        print(r.stdout + r.stderr, file=sys.stderr)
        return 1
    for image in IMAGES:
        print(stack_report.format_report(stack_report.build_report(ROOT / "build" / "fw" / image)))
        print()
    print("instructions per controller step on the target (call and return included), PIL sequence of "
          "1600 steps:")
    print(f"  {'image':14s} {'board':11s} {'axis':13s} {'min':>6s} {'median':>7s} {'max':>6s}"
          f"   {'max at 25 MHz, 1 cycle/insn':>28s}")
    ok = True
    for image in IMAGES:
        cpu, numeric = image.split("-", 1)
        build, cmp, run = pil.pil_run(numeric, cpu)
        ok = ok and cmp.identical
        period_us = build.manifest["period_us"]   # whole microseconds, checked by the manifest reader
        for ax in build.axes:
            c = cmp.insns[ax.name]
            t_us = c["max"] / 25.0
            print(f"  {image:14s} {pil.MACHINES[cpu][0]:11s} {ax.name:13s} {c['min']:6d} {c['median']:7.0f} "
                  f"{c['max']:6d}   {t_us:8.1f} us = {100 * t_us / period_us:4.1f} % of {period_us:.0f} us")
        print(f"  {'':14s} outputs vs host twin: {'identical' if cmp.identical else 'DIFFER: ' + str(cmp.first)}"
              + (" [FORCED build]" if build.forced else ""))
    print()
    print(f"instructions per step during a SIL flight ({pil_sil.DEFAULT_SCENARIO.name}, replayed on the M4):")
    for numeric in ("float32", "fixed"):
        rep = pil_sil.replay(numeric, pil_sil.DEFAULT_SCENARIO, duration_s=None)
        ok = ok and rep.comparison.identical and rep.matches_sil
        for ax in rep.build.axes:
            c = rep.comparison.insns[ax.name]
            print(f"  m4-{numeric:10s} {ax.name:13s} min {c['min']:5d}  median {c['median']:5.0f}  max {c['max']:5d}")
        print(f"  {'':14s} {rep.recording.steps} steps; target vs SIL surface commands: "
              f"{'identical' if rep.matches_sil else 'DIFFER'}; vs host twin: "
              f"{'identical' if rep.comparison.identical else 'DIFFER'}")
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
