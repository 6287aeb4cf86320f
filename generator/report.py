"""The readable design report printed by `crmgen design`: one block of tables per axis."""

from __future__ import annotations

from typing import Any


def _db(x: float | None) -> str:
    return "inf" if x is None else f"{x:+.1f}"


def _gm(pair: list | None) -> str:
    if pair is None:
        return "-"
    lo, hi = pair
    return f"[{'-inf' if lo is None else f'{lo:+.1f}'}, {_db(hi)}] dB"


def _pm(x: float | None) -> str:
    return "inf" if x is None else f"{x:.1f} deg"


def _diff(x: float | None, unit: str) -> str:
    """A cross-check difference; None (infinite in JSON) means one method found a finite margin, the other none."""
    return "DISAGREE (finite in one method, infinite in the other)" if x is None else f"{x:.2g} {unit}"


def _num(x: Any) -> str:
    if x is None:
        return "-"
    if isinstance(x, bool):
        return str(x)
    if isinstance(x, int):
        return str(x)
    return f"{x:.4g}"


def _w(w) -> str:
    if w is None:
        return ""
    return " at w inf" if w == "inf" else f" at {w:.3g} rad/s"


def _disk(dk: dict) -> str:
    lo, hi = dk["gm_db"]
    gm = "+-inf dB" if hi is None else f"+-{hi:.1f} dB"
    return f"alpha {dk['alpha']:.3f}: {gm}, {dk['pm_deg']:.1f} deg{_w(dk['omega_rad_s'])}"


def _delay(dm: dict) -> str:
    v = dm.get("value")
    if v is None:
        return "none (" + dm.get("reason", "") + ")"
    if v == "inf":
        return "inf"
    txt = f"{1e3 * v:.2f} ms{_w(dm.get('omega_rad_s'))}"
    if "samples" in dm and dm["samples"] is not None:
        txt += f" ({dm['samples']} whole samples stable)"
    return txt


def _robustness(ax: dict, rate_hz: float) -> list[str]:
    """The robustness figures (generator/robustness.py), continuous and sampled, per loop."""
    rb = ax.get("robustness")
    if not rb:
        return []
    lines = [f"  robustness (disk margins balanced, skew 0; input side unless said; sampled at {rate_hz:g} Hz):"]
    for loop, label in (("state_feedback", "state feedback"), ("output_feedback", "output feedback")):
        for kind in ("continuous", "sampled"):
            R = rb[loop].get(kind)
            head = f"    {label}, {kind}:"
            if R is None:
                lines.append(f"{head} none ({rb[loop].get(kind + '_reason', '')})")
                continue
            if not R.get("stable", True):
                lines.append(f"{head} none ({R['reason']})")
                continue
            lines.append(head)
            lines.append(f"      disk multiloop           {_disk(R['disk_multiloop'])}")
            for c in R["disk_loop_at_a_time"]:
                lines.append(f"      disk at {c['channel']:16s} {_disk(c)}")
            o = R["output"]
            lines.append(f"      at the plant output      loop at a time {_gm(o['classical']['gain_margin_db'])}, "
                         f"{_pm(o['classical']['phase_margin_deg'])}; singular value "
                         f"{_gm(o['singular_value']['gain_margin_db'])}, "
                         f"{_pm(o['singular_value']['phase_margin_deg'])}")
            for key, name in (("peak_S", "S"), ("peak_T", "T")):
                pk = R[key]
                lines.append(f"      peak sigma_max({name})       {pk['value']:.4g} ({pk['db']:+.2f} dB)"
                             f"{_w(pk['omega_rad_s'])}")
            dm = R["delay_margin_s"]
            lines.append(f"      delay margin, all inputs {_delay(dm)}")
            for c in dm.get("channels", []):
                lines.append(f"      delay margin, {c['channel']:10s} {_delay(c)}")
    return lines


def _flight_check(ax: dict) -> list[str]:
    """The flight check's flights as a table: per regulated output, step and effectiveness, baseline | adaptive."""
    fc = ax.get("flight_check")
    if not fc:
        return []
    lines = [f"  flight check ({fc['duration_s']:.1f} s flights, design plant, surfaces' limits, trim "
             + ", ".join(f"{n} {t:+.2f} deg" for n, t in zip(fc["surfaces"], fc["trim_deg"])) + "):",
             f"    {'output':8s} {'step':>9s} {'eff':>5s}   {'baseline: outcome, overshoot %, settle s':44s} adaptive"]

    def cell(r):
        if r["outcome"] in ("diverged", "not holdable"):
            return r["outcome"]
        st = "never" if r["settling_s"] is None else f"{r['settling_s']:.2f}"
        return f"{r['outcome']}, {r['overshoot_pct']:.1f}, {st}"
    rows: dict = {}
    for r in fc["flights"]:
        rows.setdefault((r["output"], r["command"], r["effectiveness"]), {})[r["adaptive"]] = r
    for (j, cmd, eff), pair in rows.items():
        lines.append(f"    {fc['outputs'][j]:8s} {cmd:+9.4g} {eff:5.0%}   {cell(pair[False]):44s} {cell(pair[True])}")
    return lines


def render(design: dict[str, Any]) -> str:
    lines = [f"crmgen {design['crmgen_version']} design report: {design['vehicle']} ({design['design_file']})",
             f"design sha256 {design['design_sha256'][:16]}...  flight-code rate {design['rate_hz']:g} Hz", ""]
    for name, ax in design["axes"].items():
        n, m, p = len(ax["A"]), len(ax["B"][0]), len(ax["C"])
        lines.append(f"== axis {name} (prefix {ax['prefix']}): n = {n}, m = {m}, p = {p}")
        zeros = ", ".join(f"{re:+.5g}" + (f"{im:+.5g}j" if im else "") for re, im in ax["zeros"]) or "none"
        lines.append(f"transmission zeros: {zeros}")
        kx = "; ".join(" ".join(f"{v:+.4g}" for v in col) for col in zip(*ax["Kx"]))
        lines.append(f"Kx^T = [{kx}]   (A_m = A + B Kx^T)")
        lines.append("X = diag(" + ", ".join(f"{ax['X'][i][i]:.4g}" for i in range(len(ax["X"]))) + ")"
                     + ("  (Remark 4: X22 chosen)" if ax["tuning"]["remark4"] else "  (X22 from eq. (34))"))
        lines.append(f"L objective: {ax['tuning']['L_objective']}"
                     + (f" (Kalman target q = {ax['tuning']['kalman_q']:g})" if ax["tuning"]["L_objective"] == "kalman"
                        else ""))
        lines.append("")
        lines.append(f"  {'check':34s} {'value':>12s}  verdict")
        for key in sorted(ax["checks"]):
            item = ax["checks"][key]
            lines.append(f"  {key:34s} {_num(item['value']):>12s}  {'pass' if item['ok'] else 'FAIL'}")
        for key in sorted(ax["figures"]):
            lines.append(f"  {key:34s} {_num(ax['figures'][key]):>12s}  (reported)")
        lines.append(f"  certificate: {'PASS' if ax['certificate_ok'] else 'FAIL'}")
        lines.append("")
        ref = ax.get("reference") or {}
        sm = ax.get("sampled_margins")
        smk = {"state_feedback": (sm or {}).get("state_feedback", {}).get("singular_value"),
               "output_feedback": (sm or {}).get("singular_value"),
               "classical": (sm or {}).get("state_feedback", {}).get("classical"),
               "classical_output_feedback": (sm or {}).get("classical")}
        lines.append(f"  {'margins at the plant input':34s} {'gain margin':>22s} {'phase':>10s}   "
                     f"{'sampled (' + format(design['rate_hz'], 'g') + ' Hz)':>34s}   reference")
        rows = (("state feedback (singular value)", "state_feedback", "state_feedback"),
                ("output feedback (singular value)", "output_feedback", "output_feedback"),
                ("state feedback (loop at a time)", "classical", "classical"),
                ("output feedback (loop at a time)", "classical_output_feedback", None))
        for label, key, refkey in rows:
            mg = ax["margins"][key]
            r = ref.get(refkey) if refkey else None
            rtxt = f"{_gm(r['gain_margin_db'])}, {_pm(r['phase_margin_deg'])}" if r else ""
            s_mg = smk[key]
            stxt = (f"{_gm(s_mg['gain_margin_db'])}, {_pm(s_mg['phase_margin_deg'])}" if s_mg
                    else ("unstable" if sm is None and "sampled_margins" in ax else "-"))
            lines.append(f"  {label:34s} {_gm(mg['gain_margin_db']):>22s} {_pm(mg['phase_margin_deg']):>10s}   "
                         f"{stxt:>34s}   {rtxt}")
        if ref.get("source"):
            lines.append(f"  (reference: {ref['source']})")
        cc = ax["margins"]["classical"]["cross_check"]
        lines.append(f"  python-control cross-check: max |dGM| {_diff(cc['max_gain_margin_diff_db'], 'dB')}, "
                     f"max |dPM| {_diff(cc['max_phase_margin_diff_deg'], 'deg')}")
        lines.extend(_robustness(ax, design["rate_hz"]))
        req = ax["requirements"]
        lines.append(f"  requirements: margins +-{req['gain_margin_db']:g} dB, {req['phase_margin_deg']:g} deg "
                     f"({req['margins']}); flight check at {req['effectiveness']:.0%} effectiveness "
                     f"({req['flight_check']})")
        lines.extend(_flight_check(ax))
        t = ax["timing_s"]
        lines.append(f"  timing: synthesis {1e3 * t['synthesis']:.1f} ms (LMI {1e3 * t['lmi']:.1f} ms), "
                     f"margins {1e3 * t['margins']:.1f} ms"
                     + (f", requirements and flight check {1e3 * t['requirements']:.0f} ms" if "requirements" in t
                        else ""))
        for w in ax["warnings"]:
            lines.append(f"  warning: {w}")
        lines.append("")
    lines.append(f"certificate: {'PASS' if design['certificate_ok'] else 'FAIL'} for all axes"
                 if design["certificate_ok"] else
                 "certificate: FAIL for " + ", ".join(k for k, a in design["axes"].items() if not a["certificate_ok"]))
    return "\n".join(lines)
