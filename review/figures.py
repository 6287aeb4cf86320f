"""The report's figures: pole map, singular-value curves, Bode and Nichols of each loop at a time.

Every curve is evaluated with the generator's own functions from the design object: the loops of
``generator.margins`` (continuous) and ``generator.codegen.discretize`` (sampled), on the margin functions' own
frequency grids. A marked margin is the design object's number where it has one (continuous loops), else what
``generator.margins`` finds on the sampled loop (the function codegen's sampled margins come from).

Figures are drawn for print (black on white, line styles as well as colours, 9 pt text) and exported twice: SVG
text for the page (fonts as paths: the page needs no font) and PNG beside it.
"""

from __future__ import annotations

import io
import math
import re
from pathlib import Path

import numpy as np

from generator import margins as gm

#: Line styles per series, so that a grey-scale print still tells the curves apart.
STYLES = ({"color": "#1f4e9a", "ls": "-"}, {"color": "#b2182b", "ls": "--"}, {"color": "#1a7837", "ls": "-."},
          {"color": "#6a3d9a", "ls": ":"}, {"color": "#e08214", "ls": (0, (5, 1, 1, 1))},
          {"color": "#000000", "ls": (0, (1, 1))})
DPI_PNG = 150


def _plt():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    plt.rcParams.update({"font.size": 9, "axes.titlesize": 9.5, "legend.fontsize": 7.5, "svg.fonttype": "path",
                         "axes.grid": True, "grid.alpha": 0.35, "figure.dpi": 100})
    return plt


def export(fig, name: str, outdir: Path) -> str:
    """Write ``outdir/name.png`` and return the figure as SVG text for inlining (no XML prolog, ids salted
    with the figure name so that several figures on one page never share an id; no date: same input, same
    bytes)."""
    import matplotlib
    import matplotlib.pyplot as plt

    outdir.mkdir(parents=True, exist_ok=True)
    fig.savefig(outdir / f"{name}.png", dpi=DPI_PNG, metadata={"Software": None})
    fig.set_layout_engine("none")       # keep the layout just computed: the SVG is the same figure, laid out once
    buf = io.StringIO()
    with matplotlib.rc_context({"svg.hashsalt": name}):
        fig.savefig(buf, format="svg", metadata={"Date": None, "Creator": None})
    plt.close(fig)
    svg = buf.getvalue()
    svg = svg[svg.index("<svg"):]
    # glyph and clip-path ids are the same in every figure (DejaVuSans-31, ...): prefix them with the figure's
    # name so that the page's ids stay unique and each figure refers to its own definitions
    svg = re.sub(r'\bid="([^"]+)"', rf'id="{name}-\1"', svg)
    svg = re.sub(r'\b(xlink:href|href)="#([^"]+)"', rf'\1="#{name}-\2"', svg)
    return re.sub(r"url\(#([^)]+)\)", rf"url(#{name}-\1)", svg)


def _arr(ax: dict, key: str) -> np.ndarray:
    return np.array(ax[key], dtype=float)


def loops(ax: dict) -> dict[str, gm.Loop]:
    """The two continuous loops at the plant input, built by the generator's functions from the design object."""
    A, B, C, Kx, L = (_arr(ax, k) for k in ("A", "B", "C", "Kx", "L"))
    return {"state_feedback": gm.state_feedback_loop(A, B, Kx), "output_feedback": gm.output_feedback_loop(A, B, C, Kx, L)}


LOOP_LABEL = {"state_feedback": "state feedback (LQR)", "output_feedback": "output feedback (CRM observer)"}


def pole_map(name: str, ax: dict):
    """Open-loop plant poles, the closed loop with the output-feedback compensator, the CRM poles (Remark 5) and
    the transmission zeros, on symmetric-log axes (the CRM modes are 1e5 times faster than the slowest)."""
    plt = _plt()
    A, B, C, Kx, L = (_arr(ax, k) for k in ("A", "B", "C", "Kx", "L"))
    n_e = len(ax["signals"]["regulated"])
    n_p = A.shape[0] - n_e
    of = loops(ax)["output_feedback"]
    series = [("open-loop plant, eig(Ap)", np.linalg.eigvals(A[:n_p, :n_p]), "x", 40),
              ("reference model, eig(A + B Kx^T)", np.linalg.eigvals(A + B @ Kx.T), "+", 50),
              ("CRM, eig(A + B Kx^T + L C)", np.linalg.eigvals(A + B @ Kx.T + L @ C), "s", 22),
              ("closed loop with the compensator", np.linalg.eigvals(of.A - of.B @ of.C), "^", 18),
              ("transmission zeros", np.array([complex(r, i) for r, i in ax["zeros"]], dtype=complex), "o", 36)]
    fig, a = plt.subplots(figsize=(7.5, 4.2), layout="constrained")
    for k, (label, z, marker, size) in enumerate(series):
        st = STYLES[k]
        if marker in ("o", "s", "^"):     # hollow, so that coinciding poles of two series both show
            a.scatter(z.real, z.imag, marker=marker, s=size, facecolors="none", edgecolors=st["color"], label=label,
                      linewidths=1.0, zorder=3)
        else:
            a.scatter(z.real, z.imag, marker=marker, s=size, c=st["color"], label=label, linewidths=1.0, zorder=3)
    a.set_xscale("symlog", linthresh=0.01)
    a.set_yscale("symlog", linthresh=0.1)
    # every other decade on the real axis: a tick per decade over 1e-2 .. 1e5 would print labels on each other
    lo, hi = a.get_xlim()
    ticks = [0.0] + [s * 10.0 ** e for e in range(-1, 7, 2) for s in (-1.0, 1.0) if lo <= s * 10.0 ** e <= hi]
    a.set_xticks(sorted(ticks))
    a.axvline(0.0, color="k", lw=0.8)
    a.set_xlabel("Re s, rad/s (symmetric log scale, linear within 0.01)")
    a.set_ylabel("Im s, rad/s (symmetric log, linear within 0.1)")
    a.set_title(f"{name}: poles and zeros")
    fig.legend(*a.get_legend_handles_labels(), loc="outside right center")
    return fig


def _mark(a, x, y, text, color, k: int = 0):
    """A marked point with its label; ``k`` (the series index) staggers labels of neighbouring points."""
    a.plot([x], [y], "o", ms=5, mfc="none", mec=color, mew=1.2, zorder=4)
    right = (k // 3) % 2 == 0          # three heights on the right, then three on the left
    a.annotate(text, (x, y), textcoords="offset points", xytext=(6 if right else -6, 5 + 11 * (k % 3)),
               ha="left" if right else "right", fontsize=7.5, color=color)


def _phase_deg(Lw: np.ndarray) -> np.ndarray:
    """Unwrapped phase, deg, shifted by whole turns so that it starts in (-360, 0]."""
    ph = np.degrees(np.unwrap(np.angle(Lw)))
    return ph - 360.0 * math.ceil(ph[0] / 360.0)


def sigma_curves(ax: dict, sampled: dict | None) -> list[dict]:
    """The curves of the singular-value figure: per loop, w (rad/s, the margin functions' own grid), sigma_min(I +
    L) and sigma_min(I + L^-1), and the points alpha and beta as (w, value).

    Continuous loops are marked with the design object's alpha and beta. ``sampled`` holds the sampled loops
    (see page.sampled_loops) when the design could be discretised; they are marked with what
    generator.margins.singular_value_margins finds on them, the function codegen's sampled margins come from."""
    out = []
    marked = [(key, loop, ax["margins"][key], "continuous") for key, loop in loops(ax).items()]
    if sampled:
        for key, loop in (("state_feedback", sampled["sf"]), ("output_feedback", sampled["of"])):
            marked.append((key, loop, gm.singular_value_margins(loop), f"sampled at {1.0 / loop.dt:g} Hz"))
    for key, loop, mg, how in marked:
        w = gm.grid(loop)
        sS, sT = gm.sigma_max_S_T(loop.freq(w))
        out.append({"label": f"{LOOP_LABEL[key]}, {how}", "w": w, "a": 1.0 / sS, "b": 1.0 / sT,
                    "alpha": (mg["w_alpha_rad_s"], mg["alpha"]), "beta": (mg["w_beta_rad_s"], mg["beta"])})
    return out


def sigma_plot(name: str, curves: list[dict], nyquist_rad_s: float | None):
    plt = _plt()
    # stacked, 7.5 in wide like every figure: printed on A4 at about its own size, so 9 pt stays 9 pt
    fig, axs = plt.subplots(2, 1, figsize=(7.5, 7.0), layout="constrained", sharex=True)
    for k, c in enumerate(curves):
        st = STYLES[k]
        for a, key, mark, sym in ((axs[0], "a", "alpha", "alpha"), (axs[1], "b", "beta", "beta")):
            a.loglog(c["w"], c[key], color=st["color"], ls=st["ls"], lw=1.2, label=c["label"])
            wm, v = c[mark]
            _mark(a, wm, v, f"{sym} = {v:.3g}", st["color"], k)
    for a, what in ((axs[0], "sigma_min(I + L(jw))"), (axs[1], "sigma_min(I + L(jw)^-1)")):
        if nyquist_rad_s:
            a.axvline(nyquist_rad_s, color="0.3", lw=0.8, ls=":")
            a.annotate("Nyquist", (nyquist_rad_s, 0.02), xycoords=("data", "axes fraction"), fontsize=7,
                       ha="right", va="bottom", rotation=90)
        a.set_ylabel(f"{what}, dimensionless")
        a.set_title(f"{name}: {what}")
    axs[1].set_xlabel("frequency w, rad/s")
    fig.legend(*axs[0].get_legend_handles_labels(), loc="outside lower center", ncols=2)
    return fig


def _channel_names(ax: dict) -> list[str]:
    return [s["name"] for s in ax["signals"]["inputs"]]


CLASSICAL = {"state_feedback": "classical", "output_feedback": "classical_output_feedback"}


def classical_series(ax: dict, sampled: dict | None = None) -> list[tuple[str, gm.Loop, np.ndarray, dict]]:
    """Each loop at a time to draw: (label, the SISO loop, its frequency grid, its classical margins).

    The continuous loops carry the design object's margins; the sampled output-feedback loop (the flight code
    on the sampled plant, when ``sampled`` is given) those generator.margins.classical_margins finds on it, the
    function codegen's sampled margins come from."""
    sets = [(key, loop, ax["margins"][CLASSICAL[key]]["channels"], "") for key, loop in loops(ax).items()]
    if sampled:
        of = sampled["of"]
        sets.append(("output_feedback", of, gm.classical_margins(of)["channels"], f", sampled at {1.0 / of.dt:g} Hz"))
    out = []
    for key, loop, chans, how in sets:
        w = gm.grid(loop)
        for i, ch in enumerate(_channel_names(ax)):
            out.append((f"{ch} loop, {LOOP_LABEL[key]}{how}", gm.loop_at_a_time(loop, i), w, chans[str(i)]))
    return out


def bode_plot(name: str, ax: dict, sampled: dict | None = None):
    """Each loop at a time (the other inputs' loops closed): both continuous loops and, given ``sampled``, the
    flight code's sampled loop; the classical margins marked at their crossover frequencies."""
    plt = _plt()
    fig, (am, ap) = plt.subplots(2, 1, figsize=(7.5, 6.6), layout="constrained", sharex=True)
    for k, (label, li, w, mg) in enumerate(classical_series(ax, sampled), start=1):
        st = STYLES[(k - 1) % len(STYLES)]
        Lw = li.freq(w)[:, 0, 0]
        ph = _phase_deg(Lw)
        am.semilogx(w, 20.0 * np.log10(np.abs(Lw)), color=st["color"], ls=st["ls"], lw=1.1, label=label)
        ap.semilogx(w, ph, color=st["color"], ls=st["ls"], lw=1.1, label=label)
        wgc = mg.get("w_gain_crossover_rad_s")
        if wgc and mg["phase_margin_deg"] is not None:
            _mark(ap, wgc, float(np.interp(math.log10(wgc), np.log10(w), ph)),
                  f"PM {mg['phase_margin_deg']:.1f} deg", st["color"], k)
        for wpc, g in zip(mg["w_phase_crossover_rad_s"], mg["gain_margin_db"]):
            if wpc and g is not None:
                _mark(am, wpc, -g, f"GM {g:+.1f} dB", st["color"], k)
    am.axhline(0.0, color="k", lw=0.7)
    for a in (am, ap):
        a.margins(y=0.2)               # room above the curves for the margins' labels
    am.set_ylabel("|L(jw)|, dB")
    ap.set_ylabel("phase of L(jw), deg (unwrapped)")
    ap.set_xlabel("frequency w, rad/s")
    am.set_title(f"{name}: loop at a time, Bode (classical margins marked)")
    fig.legend(*am.get_legend_handles_labels(), loc="outside lower center", ncols=2)
    return fig


def nichols_plot(name: str, ax: dict, sampled: dict | None = None):
    plt = _plt()
    fig, a = plt.subplots(figsize=(7.5, 5.4), layout="constrained")
    crit = set()
    for k, (label, li, w, mg) in enumerate(classical_series(ax, sampled), start=1):
        st = STYLES[(k - 1) % len(STYLES)]
        Lw = li.freq(w)[:, 0, 0]
        mag = 20.0 * np.log10(np.abs(Lw))
        ph = _phase_deg(Lw)
        wgc = mg.get("w_gain_crossover_rad_s")
        # shift by whole turns so that the gain crossover lies in [-360, 0) deg, where -180 is critical
        ref = float(np.interp(math.log10(wgc), np.log10(w), ph)) if wgc else float(ph[0])
        ph = ph - 360.0 * (math.floor(ref / 360.0) + 1)
        a.plot(ph, mag, color=st["color"], ls=st["ls"], lw=1.1, label=label)
        if wgc and mg["phase_margin_deg"] is not None:
            _mark(a, float(np.interp(math.log10(wgc), np.log10(w), ph)), 0.0,
                  f"PM {mg['phase_margin_deg']:.1f} deg", st["color"], k)
        for wpc, g in zip(mg["w_phase_crossover_rad_s"], mg["gain_margin_db"]):
            if wpc and g is not None:
                p = float(np.interp(math.log10(wpc), np.log10(w), ph))
                _mark(a, p, -g, f"GM {g:+.1f} dB", st["color"], k)
                crit.add(round((p + 180.0) / 360.0) * 360.0 - 180.0)
    crit.add(-180.0)
    for c in sorted(crit):
        a.plot([c], [0.0], "k+", ms=10, mew=1.5)
    a.set_ylim(-80.0, 80.0)
    a.set_xlabel("phase of L(jw), deg (unwrapped; + marks the critical points)")
    a.set_ylabel("|L(jw)|, dB")
    a.set_title(f"{name}: loop at a time, Nichols")
    fig.legend(*a.get_legend_handles_labels(), loc="outside lower center", ncols=2)
    return fig
