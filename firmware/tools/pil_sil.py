#!/usr/bin/env python3
"""Record a PIL input from a SIL flight, replay it on the target, and compare with what the SIL flew.

The SIL (sil/, in-process mode) flies a scenario with the FCU built against the firmware's own generated
code (build/fw/gen-<numeric>). While it flies, this tool reads the FCU's status around every step: the
set-points and adaptation switch the step used (before it), and the sensor sample and surface commands of
the step (after it). From these it writes the controller inputs exactly as the FCU's adapter
(sil/fcu/fcu_axes.c.j2) forms them: y by signal name, z_cmd = command - trim of that signal in float32,
the fixed back-end's rounding conversion, the trim, and a reset of the adaptation where the FCU switched
adaptation off. The PIL run of that file on the target must then give the SIL's surface commands.

    python3 firmware/tools/pil_sil.py [--numeric float32|fixed] [--scenario FILE] [--duration S] [--keep FILE]

It observes the SIL through a hook of the flight core (sil.flight.Hook: the FCU's status read before and after
every step) and changes nothing of the flight.
"""

from __future__ import annotations

import argparse
import math
import sys
import tempfile
from dataclasses import dataclass
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
import fw_pil as pil  # noqa: E402

from sil.flight import Hook  # noqa: E402

ROOT = pil.ROOT
FW = pil.FW
DEFAULT_SCENARIO = ROOT / "scenarios" / "c_uncertain_adaptive.toml"


def to_raw_like_fcu(v: float, frac: int) -> int:
    """The SIL adapter's float -> raw conversion: NaN -> INT32_MAX, saturate, lrint (round half to even)."""
    if math.isnan(v):
        return 2**31 - 1
    s = float(v) * 2.0**frac
    if s >= 2147483647.0:
        return 2**31 - 1
    if s <= -2147483648.0:
        return -(2**31)
    return int(round(s))


def from_raw_like_fcu(r: int, frac: int) -> np.float32:
    return np.float32(math.ldexp(float(r), -frac))


@dataclass
class Recording:
    trim: np.ndarray            # PIL trim words
    frames: np.ndarray          # PIL input frames
    u_sil: np.ndarray           # [n_steps, sum(NU)] float32: the SIL's surface commands of each axis' u
    scenario: str
    steps: int


class _Recorder(Hook):
    """A flight-core hook (sil.flight.Hook) that reads the FCU's status around every step."""

    def __init__(self):
        self.start_cfg = None
        self.steps: list = []
        self._pre = None

    def start(self, ctx) -> None:
        self.start_cfg = ([np.float32(v) for v in ctx.fcu_trim], {k: np.float32(v) for k, v in ctx.y_trim.items()},
                          int(ctx.scenario.adapt))

    def before_tick(self, ctx, k, t_s, t_us) -> None:
        st = ctx.link.fcu.status()
        self._pre = ([np.float32(st.phi_cmd_rad), np.float32(st.q_cmd_rad_s)], int(st.adapt))

    def after_exchange(self, ctx, k, t_s, t_us) -> None:
        st = ctx.link.fcu.status()
        self.steps.append((self._pre, [np.float32(v) for v in st.sig], [np.float32(v) for v in st.u_cmd_deg]))


def record(numeric: str, scenario_path: Path, duration_s: float | None, workdir: Path) -> Recording:
    from sil import runner
    from sil import scenario as scn
    from sil.build import COMMANDS, SIGNALS, SURFACES
    from sil.build import build as sil_build
    build = pil.load_build(numeric)
    sil_b = sil_build(FW / f"gen-{numeric}", FW / f"sil-fcu-{numeric}")
    sc = scn.load(str(scenario_path))
    rec = _Recorder()
    runner.run(sc, sil_b, workdir / "sil", mode="inproc", duration_s=duration_s, hooks=(rec,))
    if rec.start_cfg is None or not rec.steps:
        raise pil.PilError("the SIL run recorded no step")
    cap = {"start": rec.start_cfg, "steps": rec.steps}

    u_trim, y_trim, adapt0 = cap["start"]
    fixed = numeric == "fixed"
    n = len(cap["steps"])
    frames = np.zeros((n, build.words_in), dtype=np.uint32)
    u_sil = np.zeros((n, sum(ax.nu for ax in build.axes)), dtype=np.float32)
    trim: list[int] = []

    def word(v: np.float32, frac: int | None) -> int:
        if fixed:
            return to_raw_like_fcu(float(v), frac) & 0xFFFFFFFF
        return int(np.float32(v).view(np.uint32))

    for ax in build.axes:
        for i, s in enumerate(ax.y):
            trim.append(word(y_trim.get(s["name"], np.float32(0.0)), ax.y_frac[i] if fixed else None))
        for i, s in enumerate(ax.u):
            trim.append(word(u_trim[SURFACES.index(s["name"])], ax.u_frac[i] if fixed else None))
    prev_adapt = adapt0
    for k, ((cmd, adapt), sig, u_cmd) in enumerate(cap["steps"]):
        col, ucol = 0, 0
        ctl = (pil.CTL_ADAPT if adapt else 0) | (pil.CTL_RESET_ADAPTATION if prev_adapt and not adapt else 0)
        prev_adapt = adapt
        for ax in build.axes:
            for i, s in enumerate(ax.y):
                frames[k, col + i] = word(sig[SIGNALS.index(s["name"])], ax.y_frac[i] if fixed else None)
            for j, s in enumerate(ax.z):
                z = np.float32(cmd[COMMANDS.index(s["name"])] - y_trim.get(s["name"], np.float32(0.0)))
                frames[k, col + ax.ny + j] = word(z, ax.z_frac[j] if fixed else None)
            frames[k, col + ax.ny + ax.nz] = ctl
            for i, s in enumerate(ax.u):
                u_sil[k, ucol + i] = u_cmd[SURFACES.index(s["name"])]
            col += ax.words_in
            ucol += ax.nu
    return Recording(trim=np.array(trim, dtype=np.uint32), frames=frames, u_sil=u_sil, scenario=sc.name, steps=n)


def target_u(build: pil.Build, out_frames: np.ndarray) -> np.ndarray:
    """The target's u of every axis, in surface units as the FCU would emit them (float32)."""
    cols = []
    col = 0
    for ax in build.axes:
        for i in range(ax.nu):
            raw = out_frames[:, col + i]
            if build.numeric == "fixed":
                cols.append(np.array([from_raw_like_fcu(int(r), ax.u_frac[i]) for r in raw.view(np.int32)],
                                     dtype=np.float32))
            else:
                cols.append(raw.view(np.float32))
        col += ax.words_out
    return np.stack(cols, axis=1)


@dataclass
class Replay:
    recording: Recording
    comparison: pil.Comparison
    run: pil.TargetRun
    u_target: np.ndarray
    build: pil.Build

    @property
    def matches_sil(self) -> bool:
        return bool(np.array_equal(self.u_target.view(np.uint32), self.recording.u_sil.view(np.uint32)))


def replay(numeric: str = "float32", scenario_path: Path = DEFAULT_SCENARIO, duration_s: float | None = 1.0,
           keep: Path | None = None) -> Replay:
    with tempfile.TemporaryDirectory() as tmp:
        rec = record(numeric, scenario_path, duration_s, Path(tmp))
    if keep is not None:
        pil.write_input(keep, pil.load_build(numeric), rec.trim, rec.frames)
    build, cmp, run = pil.pil_run(numeric, "m4", inputs=(rec.trim, rec.frames))
    return Replay(recording=rec, comparison=cmp, run=run, u_target=target_u(build, run.output.frames), build=build)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--numeric", default="float32", choices=("float32", "fixed"))
    ap.add_argument("--scenario", type=Path, default=DEFAULT_SCENARIO)
    ap.add_argument("--duration", type=float, default=None, help="fly only this many seconds")
    ap.add_argument("--keep", type=Path, help="also write the recorded PIL input file here")
    args = ap.parse_args(argv)
    r = replay(args.numeric, args.scenario, args.duration, args.keep)
    d = np.abs(r.u_target.astype(np.float64) - r.recording.u_sil.astype(np.float64))
    print(pil.format_result(r.build, "m4", r.comparison, r.run))
    print(f"  SIL scenario {r.recording.scenario}, {r.recording.steps} steps: target surface commands vs the "
          f"SIL's: {'identical, bit for bit' if r.matches_sil else f'max difference {d.max():g} deg'}")
    return 0 if (r.comparison.identical and r.matches_sil) else 1


if __name__ == "__main__":
    sys.exit(main())
