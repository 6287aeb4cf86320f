"""The README's robustness table, rendered from a design object (tests/test_robustness_readme.py pins it)."""

from __future__ import annotations


def _disk(dk):
    hi = dk["gm_db"][1]
    return ("+-inf dB" if hi is None else f"+-{hi:.1f} dB") + f", {dk['pm_deg']:.1f} deg"


def _gm(pair):
    lo, hi = pair
    return f"[{'-inf' if lo is None else f'{lo:+.1f}'}, {'inf' if hi is None else f'{hi:+.1f}'}] dB"


def rows(design: dict) -> list[str]:
    out = []
    for axis, ax in design["axes"].items():
        for kind in ("continuous", "sampled"):
            R = ax["robustness"]["output_feedback"][kind]
            laat = "; ".join(f"{c['channel']} {_disk(c)}" for c in R["disk_loop_at_a_time"])
            o = R["output"]["classical"]
            dm = R["delay_margin_s"]
            delay = f"{1e3 * dm['value']:.1f} ms" + (f" ({dm['samples']} samples)" if "samples" in dm else "")
            out.append(f"| {axis}, {kind} | {_disk(R['disk_multiloop'])} | {laat} | "
                       f"{_gm(o['gain_margin_db'])}, {o['phase_margin_deg']:.1f} deg | "
                       f"{R['peak_S']['value']:.3f}, {R['peak_T']['value']:.3f} | {delay} |")
    return out
