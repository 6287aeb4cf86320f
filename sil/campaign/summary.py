"""Summary of a campaign: loss rate per controller, tracking-error percentiles, worst cases with their seeds,
the paired comparison (same vehicle, same noise: lost by one controller and kept by the other), and
robustness maps (two dispersed quantities against each other, kept or lost, baseline beside adaptive).

Writes ``summary.json``, ``summary.md`` and ``map_<x>_vs_<y>.png`` into the results directory.
"""

from __future__ import annotations

import json
import math
from collections.abc import Callable
from pathlib import Path

import numpy as np

from .config import Campaign

PERCENTILES = (50, 90, 99)
#: Map axes, in order of preference: each pair whose two quantities are both dispersed gets a map.
MAP_PAIRS = (("cg_shift_ft", "effectiveness"), ("cg_shift_ft", "cl_scale"), ("effectiveness", "cl_scale"),
             ("cg_shift_ft", "effectiveness_elevator"))
WORST = 5
LABELS = {"cg_shift_ft": "CG shift aft, ft", "effectiveness": "control effectiveness (all surfaces)",
          "cl_scale": "C_l scale (airframe rolling terms)", "effectiveness_elevator": "elevator effectiveness",
          "effectiveness_aileron": "aileron effectiveness", "effectiveness_rudder": "rudder effectiveness",
          "delay_s": "sensor delay, s"}


def _pct(values: list[float]) -> dict:
    v = np.array([x for x in values if math.isfinite(x)])
    if v.size == 0:
        return {f"p{p}": None for p in PERCENTILES} | {"max": None, "n": 0}
    return {f"p{p}": float(np.percentile(v, p)) for p in PERCENTILES} | {"max": float(v.max()), "n": int(v.size)}


def dispersed(campaign: Campaign) -> list[str]:
    return [d.key.removeprefix("dispersions.") for d in campaign.dispersions if d.kind != "constant"]


def summarise(campaign: Campaign, rows: list[dict]) -> dict:
    """The summary as data (what summary.json holds)."""
    by = {c: [r for r in rows if r["controller"] == c] for c in campaign.controllers}
    cases = sorted({r["case"] for r in rows})
    out: dict = {"campaign": campaign.name, "cases": len(cases), "controllers": {}, "dispersions": {
        d.key.removeprefix("dispersions."): d.describe() for d in campaign.dispersions}}
    shown = [k for k in ("cg_shift_ft", "effectiveness", "cl_scale") if k in rows[0]] if rows else []
    shown += [k for k in dispersed(campaign) if k not in shown and "." not in k]   # scalar knobs, not noise etc.
    for c, all_rs in by.items():
        # a vehicle that has no trim within the surface limits is not flown: it is counted apart, since no
        # flight code can be judged on it
        rs = [r for r in all_rs if not _untrimmable(r)]
        lost = [r for r in rs if r["lost"]]
        kept = [r for r in rs if not r["lost"]]
        worst = sorted(rs, key=lambda r: (not r["lost"], r["t_end_s"] if r["lost"] else -r["phi_rmse_deg"]))[:WORST]
        out["controllers"][c] = {
            "untrimmable": len(all_rs) - len(rs),
            "flights": len(rs), "lost": len(lost), "loss_rate": len(lost) / len(rs) if rs else None,
            "reasons": _reasons(lost),
            "phi_rmse_deg_kept": _pct([r["phi_rmse_deg"] for r in kept]),
            "phi_err_final_deg_kept": _pct([r["phi_err_final_deg"] for r in kept]),
            "max_abs_surface_deg_kept": _pct([r["max_abs_surface_deg"] for r in kept]),
            "worst": [{"case": r["case"], "seed": r["seed"], "lost": r["lost"], "t_end_s": r["t_end_s"],
                       "phi_rmse_deg": r["phi_rmse_deg"], "reason": r["reason"],
                       **{k: r[k] for k in shown}} for r in worst],
        }
    out["bins"] = _bins(campaign, rows)
    if "baseline" in by and "adaptive" in by:
        b = {r["case"]: r for r in by["baseline"]}
        a = {r["case"]: r for r in by["adaptive"]}
        both = sorted(c for c in set(a) & set(b) if not _untrimmable(a[c]))
        out["paired"] = {
            "cases": len(both),
            "lost_by_baseline_kept_by_adaptive": [c for c in both if b[c]["lost"] and not a[c]["lost"]],
            "lost_by_adaptive_kept_by_baseline": [c for c in both if a[c]["lost"] and not b[c]["lost"]],
            "lost_by_both": sum(1 for c in both if a[c]["lost"] and b[c]["lost"]),
            "kept_by_both": sum(1 for c in both if not a[c]["lost"] and not b[c]["lost"]),
        }
    return out


BINS = 4


def _equal_to(v: float) -> Callable[[float], bool]:
    return lambda x: x == v


def _in_bin(a: float, b: float, last: bool) -> Callable[[float], bool]:
    """[a, b), and [a, b] for the last bin."""
    return lambda x: a <= x < b or (last and x == b)


def _bins(campaign: Campaign, rows: list[dict]) -> list[dict]:
    """Loss rate of the flown cases per controller in BINS equal bins of each dispersed map quantity, and per
    value of each dispersed quantity drawn from a choice (e.g. the sensor delay)."""
    out = []
    keys = [k for k in dict.fromkeys(k for pair in MAP_PAIRS for k in pair) if k in dispersed(campaign)]
    keys += [d.key.removeprefix("dispersions.") for d in campaign.dispersions if d.kind == "choice"
             and d.key.removeprefix("dispersions.") not in keys]
    for key in keys:
        d = campaign.dist(f"dispersions.{key}")
        if d is None:
            continue
        lo, hi = d.support
        if not hi > lo:
            continue
        cells: list[tuple[float, float, Callable[[float], bool]]]
        if d.kind == "choice":
            cells = [(v, v, _equal_to(v)) for v in sorted(set(d.params))]
        else:
            edges = np.linspace(lo, hi, BINS + 1)
            cells = [(edges[i], edges[i + 1], _in_bin(edges[i], edges[i + 1], i == BINS - 1)) for i in range(BINS)]
        for a, b, inside in cells:
            cell = {"key": key, "low": float(a), "high": float(b)}
            for c in campaign.controllers:
                rs = [r for r in rows if r["controller"] == c and not _untrimmable(r) and inside(r[key])]
                cell[c] = {"flights": len(rs), "lost": sum(r["lost"] for r in rs)}
            out.append(cell)
    return out


def _untrimmable(r: dict) -> bool:
    return r["lost"] and r["reason"].startswith("no trim")


def _reasons(lost: list[dict]) -> dict:
    kinds: dict[str, int] = {}
    for r in lost:
        why = r["reason"]
        k = ("no trim" if why.startswith("no trim") else "alpha envelope" if "|alpha|" in why
             else "beta envelope" if "|beta|" in why else "left the model" if "left the model" in why
             else "non-finite" if "non-finite" in why else why)
        kinds[k] = kinds.get(k, 0) + 1
    return dict(sorted(kinds.items()))


def maps(campaign: Campaign, rows: list[dict], out: Path) -> list[Path]:
    """One PNG per MAP_PAIRS pair that is dispersed: kept (o) and lost (x) per controller, side by side."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    disp = set(dispersed(campaign))
    files = []
    for xk, yk in MAP_PAIRS:
        if xk not in disp or yk not in disp:
            continue
        ctl = list(campaign.controllers)
        fig, axes = plt.subplots(1, len(ctl), figsize=(5.2 * len(ctl), 4.8), sharex=True, sharey=True,
                                 squeeze=False)
        for ax, c in zip(axes[0], ctl):
            rs = [r for r in rows if r["controller"] == c]
            kept = [r for r in rs if not r["lost"]]
            lost = [r for r in rs if r["lost"] and not _untrimmable(r)]
            untr = [r for r in rs if _untrimmable(r)]
            if untr:
                ax.scatter([r[xk] for r in untr], [r[yk] for r in untr], s=10, marker="s", c="0.75",
                           label=f"no trim, not flown ({len(untr)})")
            ax.scatter([r[xk] for r in kept], [r[yk] for r in kept], s=14, marker="o", c="tab:green",
                       label=f"kept ({len(kept)})")
            ax.scatter([r[xk] for r in lost], [r[yk] for r in lost], s=20, marker="x", c="tab:red",
                       label=f"lost ({len(lost)})")
            ax.set_title(f"{c}: {len(lost)} of {len(rs) - len(untr)} flights lost")
            ax.set_xlabel(LABELS.get(xk, xk))
            ax.grid(True, alpha=0.3)
            ax.legend(loc="upper center", bbox_to_anchor=(0.5, -0.14), ncol=3, fontsize=8, frameon=False)
        axes[0][0].set_ylabel(LABELS.get(yk, yk))
        fig.suptitle(f"{campaign.name}: robustness map ({len({r['case'] for r in rows})} cases)")
        fig.tight_layout()
        path = out / f"map_{xk}_vs_{yk}.png"
        fig.savefig(path, dpi=110)
        plt.close(fig)
        files.append(path)
    return files


def _f(v, fmt=".2f") -> str:
    return "-" if v is None or (isinstance(v, float) and not math.isfinite(v)) else format(v, fmt)


def markdown(campaign: Campaign, s: dict, map_files: list[Path], rows: list[dict],
             extra: list[str] | None = None) -> str:
    lines = [f"# Campaign {campaign.name}", "", campaign.description, "",
             f"{s['cases']} cases, each flown with: {', '.join(campaign.controllers)}. Config `{campaign.path}`, "
             f"seed {campaign.seed}.", "", "Dispersions: " + "; ".join(f"{k} {v}" for k, v in s["dispersions"].items()),
             "", "Flights: cases that trim within the surface limits (the others cannot be flown by any flight code "
             "and are counted as untrimmable). Lost: left the scenario's envelope or the model.", "",
             "| controller | untrimmable | flights | lost | loss rate | why lost "
             "| phi RMSE p50 / p90 / p99 / max (kept), deg | final phi error p50 / p90 / max (kept), deg |",
             "|---|---|---|---|---|---|---|---|"]
    for c, d in s["controllers"].items():
        r, f = d["phi_rmse_deg_kept"], d["phi_err_final_deg_kept"]
        why = ", ".join(f"{k} {n}" for k, n in d["reasons"].items()) or "-"
        rate = "-" if d["loss_rate"] is None else f"{100 * d['loss_rate']:.1f} %"
        lines.append(f"| {c} | {d['untrimmable']} | {d['flights']} | {d['lost']} | {rate} | {why} | "
                     f"{_f(r['p50'])} / {_f(r['p90'])} / {_f(r['p99'])} / {_f(r['max'])} | "
                     f"{_f(f['p50'], '.3f')} / {_f(f['p90'], '.3f')} / {_f(f['max'], '.3f')} |")
    if "paired" in s:
        p = s["paired"]
        lines += ["", f"Paired (same vehicle, same sensor noise), {p['cases']} cases: lost by the baseline and kept "
                      f"by the adaptive code **{len(p['lost_by_baseline_kept_by_adaptive'])}**; lost by the adaptive "
                      f"code and kept by the baseline **{len(p['lost_by_adaptive_kept_by_baseline'])}**; lost by both "
                      f"{p['lost_by_both']}; kept by both {p['kept_by_both']}."]
        seeds = {r["case"]: r["seed"] for r in rows}
        rev = p["lost_by_adaptive_kept_by_baseline"]
        if rev:
            lines += ["", "Lost by the adaptive code and kept by the baseline (case: seed): "
                      + ", ".join(f"{c}: {seeds[c]}" for c in rev[:20]) + (" ..." if len(rev) > 20 else "")]
    if s.get("bins"):
        ctl = list(campaign.controllers)
        lines += ["", "Where vehicles are lost (flown cases in each bin of one quantity, the others dispersed):", "",
                  "| quantity | bin | " + " | ".join(f"{c} lost / flights" for c in ctl) + " |",
                  "|---|---|" + "---|" * len(ctl)]
        for cell in s["bins"]:
            parts = []
            for c in ctl:
                f, n = cell[c]["flights"], cell[c]["lost"]
                parts.append(f"{n} / {f}" + (f" ({100 * n / f:.0f} %)" if f else ""))
            where = f"{cell['low']:.3g}" if cell["low"] == cell["high"] else f"{cell['low']:.3g} .. {cell['high']:.3g}"
            lines.append(f"| {cell['key']} | {where} | " + " | ".join(parts) + " |")
    for c, d in s["controllers"].items():
        keys = [k for k in d["worst"][0] if k not in ("case", "seed", "lost", "t_end_s", "phi_rmse_deg", "reason")] \
            if d["worst"] else []
        lines += ["", f"Worst {c} cases (lost first, earliest loss first; then largest phi RMSE):", "",
                  "| case | seed | outcome | phi RMSE, deg | " + " | ".join(keys) + " |",
                  "|---|---|---|---|" + "---|" * len(keys)]
        for w in d["worst"]:
            outcome = f"lost at {w['t_end_s']:.2f} s" if w["lost"] else "kept"
            lines.append(f"| {w['case']} | {w['seed']} | {outcome} | {_f(w['phi_rmse_deg'])} | "
                         + " | ".join(_f(w[k], '.3g') for k in keys) + " |")
    if map_files:
        lines += ["", "Robustness maps:", ""] + [f"![{p.stem}]({p.name})" for p in map_files]
    lines += ["", "Reproduce a case: `crmgen campaign " + campaign.path + " --replay SEED`."]
    if extra:
        lines += ["", *extra]
    return "\n".join(lines) + "\n"


def write(campaign: Campaign, rows: list[dict], out: Path, extra: list[str] | None = None) -> dict:
    out = Path(out)
    s = summarise(campaign, rows)
    files = maps(campaign, rows, out) if rows else []
    s["maps"] = [p.name for p in files]
    (out / "summary.json").write_text(json.dumps(_clean(s), indent=1, allow_nan=False) + "\n")
    (out / "summary.md").write_text(markdown(campaign, s, files, rows, extra))
    return s


def _clean(v):
    """NaN and infinities as null (JSON has neither)."""
    if isinstance(v, float) and not math.isfinite(v):
        return None
    if isinstance(v, dict):
        return {k: _clean(x) for k, x in v.items()}
    if isinstance(v, list):
        return [_clean(x) for x in v]
    return v
