"""The report's figures: pole map, singular-value curves, Bode and Nichols of each loop at a time, step responses.

Every curve is evaluated with the generator's own functions from the design object: the loops of
``generator.margins`` (continuous) and ``generator.codegen.discretize`` (sampled), on the margin functions' own
frequency grids. A marked margin is the design object's number where it has one (continuous loops), else what
``generator.margins`` finds on the sampled loop (the function codegen's sampled margins come from).

Figures are drawn for print (black on white, line styles as well as colours, 9 pt text) and exported twice: SVG
text for the page (fonts as paths: the page needs no font) and PNG beside it. Each marked point and each curve
keeps what it shows on its artist (``crm_mark``: kind, series, value, frequency, where on the axis;
``crm_series``), so that a test can hold the drawing to an independent computation.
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
    return {"state_feedback": gm.state_feedback_loop(A, B, Kx),
            "output_feedback": gm.output_feedback_loop(A, B, C, Kx, L)}


LOOP_LABEL = {"state_feedback": "state feedback (LQR)", "output_feedback": "output feedback (CRM observer)"}


#: Colour of the stamp on a figure of an invalid loop (no curve uses it, so a test can find it in the PNG).
STAMP_COLOR = "#cc0000"

#: The label of a margin found at omega = 0, drawn at the left edge of a log frequency axis.
DC = "w = 0 (DC)"


def stamp_invalid(fig, reason: str) -> None:
    """Stamp the figure "INVALID: reason" across its middle (the loop it shows is not the loop that flies)."""
    t = fig.text(0.5, 0.5, f"INVALID: {reason}", ha="center", va="center", rotation=18, fontsize=17,
                 fontweight="bold", color=STAMP_COLOR, zorder=100,
                 bbox={"boxstyle": "round", "facecolor": "white", "alpha": 0.75, "edgecolor": STAMP_COLOR, "lw": 2})
    t.set_in_layout(False)
    fig.crm_invalid = reason


def grid_end(w: float | None, w_max: float = gm.W_MAX) -> str | None:
    """"DC" when a frequency the margin functions found is the start of their grid (the value is that of
    omega -> 0), "inf" when it is the end of a continuous loop's grid (omega -> infinity), else None."""
    if w is None:
        return None
    if w <= gm.W_MIN * 1.01:
        return "DC"
    if w >= w_max * 0.99:
        return "inf"
    return None


def _decade_range(freqs, lo_max: float, hi_max: float, pad: float = 2.0) -> tuple[float, float]:
    """Two decades either side of the given frequencies (rad/s), in whole decades, within [lo_max, hi_max]."""
    f = [abs(float(x)) for x in freqs if x is not None and np.isfinite(x) and abs(x) > 0.0]
    if not f:
        return lo_max, hi_max
    lo = 10.0 ** (math.floor(math.log10(min(f)) - pad))
    hi = 10.0 ** (math.ceil(math.log10(max(f)) + pad))
    return max(lo, lo_max), min(hi, hi_max)


def frequency_range(ax: dict) -> tuple[float, float]:
    """The plotted frequency range of an axis: two decades either side of its loops' own gain and phase
    crossovers (omega = 0 and grid ends excepted) and of the moduli of the plant's and the reference model's
    poles, in whole decades; within the margin functions' grid."""
    A, B, Kx = (_arr(ax, k) for k in ("A", "B", "Kx"))
    n_p = A.shape[0] - len(ax["signals"]["regulated"])
    f = list(np.abs(np.linalg.eigvals(A[:n_p, :n_p]))) + list(np.abs(np.linalg.eigvals(A + B @ Kx.T)))
    for key in CLASSICAL.values():
        for ch in ax["margins"][key]["channels"].values():
            f.append(ch["w_gain_crossover_rad_s"])
            f += [w for w in ch["w_phase_crossover_rad_s"] if w and grid_end(w) is None]
    return _decade_range(f, gm.W_MIN, gm.W_MAX)


def pole_map(name: str, ax: dict):
    """Open-loop plant poles, the reference model, the CRM poles (Remark 5), the closed loop with the
    output-feedback compensator and the transmission zeros, on symmetric-log axes (the CRM modes are 1e5 times
    faster than the slowest); every right-half-plane pole is labelled with its value."""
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
    fig, a = plt.subplots(figsize=(7.5, 4.6), layout="constrained")
    a.crm_labels = []
    for k, (label, z, marker, size) in enumerate(series):
        st = STYLES[k]
        if marker in ("o", "s", "^"):     # hollow, so that coinciding poles of two series both show
            a.scatter(z.real, z.imag, marker=marker, s=size, facecolors="none", edgecolors=st["color"], label=label,
                      linewidths=1.0, zorder=3)
        else:
            a.scatter(z.real, z.imag, marker=marker, s=size, c=st["color"], label=label, linewidths=1.0, zorder=3)
        if "zeros" in label:
            continue
        seen = set()
        for p in z:
            key = (round(p.real, 6), round(abs(p.imag), 6))
            if p.real > 0.0 and key not in seen:   # a conjugate pair is labelled once
                seen.add(key)
                text = f"{p.real:+.3g}" + (f" +- {abs(p.imag):.3g}j" if abs(p.imag) > 1e-9 else "")
                _mark(a, p.real, p.imag, text, st["color"], {"kind": "unstable pole", "series": label,
                                                              "value": [p.real, abs(p.imag)]}, None)
    a.set_xscale("symlog", linthresh=0.01)
    a.set_yscale("symlog", linthresh=0.1)
    lo, hi = a.get_xlim()
    a.set_xlim(lo, max(hi, 10.0 ** math.ceil(math.log10(max(1e-2, hi)))))   # room for the right half-plane labels
    # a labelled tick per decade in the right half-plane (where unstable poles are read), every other decade on
    # the left (1e-2 .. 1e5 there would print labels on each other)
    lo, hi = a.get_xlim()
    ticks = [0.0] + [-(10.0 ** e) for e in range(-1, 7, 2) if -(10.0 ** e) >= lo] + \
            [10.0 ** e for e in range(-2, 7) if 10.0 ** e <= hi]
    a.set_xticks(sorted(ticks))
    a.axvline(0.0, color="k", lw=0.8)
    a.axvspan(0.0, hi, color="#fde0dd", alpha=0.5, zorder=0, lw=0)
    a.set_xlabel("Re s, rad/s (symmetric log scale, linear within 0.01; shaded: right half-plane)")
    a.set_ylabel("Im s, rad/s (symmetric log, linear within 0.1)")
    a.set_title(f"{name}: poles and zeros (right half-plane poles labelled)")
    fig.legend(*a.get_legend_handles_labels(), loc="outside lower center", ncols=2)
    layout_labels(fig)
    return fig


def _mark(a, x, y, text, color, info: dict, marker: str | None = "o", **mk):
    """A marked point (``marker`` None: the point is drawn already) and its label, placed later by
    layout_labels. ``info`` is kept on the marker and the label (``crm_mark``) for the tests to read."""
    ln = None
    if marker:
        ln, = a.plot([x], [y], marker, ms=mk.pop("ms", 5), mfc="none", mec=color, mew=1.2, zorder=4, **mk)
        ln.crm_mark = info
    t = a.annotate(text, (x, y), textcoords="offset points", xytext=(6, 5), ha="left", va="bottom", fontsize=7.5,
                   color=color, annotation_clip=False, bbox={"boxstyle": "square,pad=0.1", "fc": "white", "ec": "none",
                                                             "alpha": 0.8},
                   arrowprops={"arrowstyle": "-", "color": color, "lw": 0.6, "shrinkA": 0, "shrinkB": 3})
    t.set_in_layout(False)
    t.crm_mark = info
    a.crm_labels.append(t)
    return ln


#: Offsets (points) a label may take from its point, tried in order: beside it first, then further away.
OFFSETS = [(sx * 6, sy * 4) for sy in (1, -1) for sx in (1, -1)] + \
          [(sx * 8 * r, sy * 11 * r) for r in range(1, 9) for sy in (1, -1) for sx in (1, -1)]


def text_extent(t, renderer):
    """The display box of a label's text alone (an annotation's own extent includes its leader line)."""
    from matplotlib.text import Text

    t.update_positions(renderer)
    return Text.get_window_extent(t, renderer)


def layout_labels(fig) -> None:
    """Place every axes' labels (the rule): each at the first offset of OFFSETS at which its text overlaps no
    label placed before, no marker and stays inside its axes; labels are placed in order of their point's
    position from left to right. A label placed away from its point keeps a leader line to it."""
    fig.canvas.draw()
    renderer = fig.canvas.get_renderer()
    for a in fig.axes:
        labels = getattr(a, "crm_labels", [])
        if not labels:
            continue
        box = a.get_window_extent(renderer)
        points = [a.transData.transform(t.xy) for t in labels]
        placed: list = []
        order = sorted(range(len(labels)), key=lambda i: (points[i][0], points[i][1]))
        for i in order:
            t = labels[i]
            best: tuple[int, int, int] | None = None
            for dx, dy in OFFSETS:
                t.set_position((dx, dy))
                t.set_ha("left" if dx > 0 else "right")
                t.set_va("bottom" if dy > 0 else "top")
                bb = text_extent(t, renderer).padded(5.0)   # a margin for hinting at the PNG resolution
                inside = (bb.x0 >= box.x0 and bb.x1 <= box.x1 and bb.y0 >= box.y0 and bb.y1 <= box.y1)
                hits = sum(bb.overlaps(o) for o in placed) + sum(
                    bb.x0 - 2 <= p[0] <= bb.x1 + 2 and bb.y0 - 2 <= p[1] <= bb.y1 + 2 for p in points)
                score = hits + (0 if inside else 100)
                if best is None or score < best[0]:
                    best = (score, dx, dy)
                if score == 0:
                    break
            assert best is not None            # OFFSETS is not empty
            _, dx, dy = best
            t.set_position((dx, dy))
            t.set_ha("left" if dx > 0 else "right")
            t.set_va("bottom" if dy > 0 else "top")
            placed.append(text_extent(t, renderer))
    # the layout the labels were placed in is the one exported: a new layout would move the points under them
    fig.set_layout_engine("none")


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


def _freq_mark(a, w, y, text, color, info: dict, w_max: float):
    """A margin point at frequency w on a log frequency axis: where it is, or at the axis' left edge with a
    left-pointing marker when it is at omega = 0 (DC), or at the right edge with a right-pointing one when the
    margin is that of omega -> infinity (the end of a continuous loop's grid)."""
    lo, hi = a.get_xlim()
    end = grid_end(w, w_max) if w is not None else None
    if w == 0.0 or end == "DC":
        return _mark(a, lo, y, f"{text} at {DC}", color, {**info, "at": "DC"}, "<", ms=7, clip_on=False)
    if end == "inf":
        return _mark(a, hi, y, f"{text} as w -> inf (beyond the grid)", color, {**info, "at": "inf"}, ">", ms=7,
                     clip_on=False)
    return _mark(a, w, y, text, color, {**info, "at": float(w)})


def sigma_plot(name: str, curves: list[dict], nyquist_rad_s: float | None, xlim: tuple[float, float] | None = None):
    plt = _plt()
    # stacked, 7.5 in wide like every figure: printed on A4 at about its own size, so 9 pt stays 9 pt
    fig, axs = plt.subplots(2, 1, figsize=(7.5, 7.0), layout="constrained", sharex=True)
    for a in axs:
        a.crm_labels = []
    for k, c in enumerate(curves):
        st = STYLES[k]
        for a, key in ((axs[0], "a"), (axs[1], "b")):
            a.loglog(c["w"], c[key], color=st["color"], ls=st["ls"], lw=1.2, label=c["label"])
    axs[0].set_xlim(*(xlim or axs[0].get_xlim()))     # fixed before the marks at its edges are drawn
    lo, hi = axs[0].get_xlim()
    for a, key, mark in ((axs[0], "a", "alpha"), (axs[1], "b", "beta")):   # the ordinate spans the range drawn
        vals = np.concatenate([c[key][(c["w"] >= lo) & (c["w"] <= hi)] for c in curves]
                              + [[c[mark][1] for c in curves]])
        vals = vals[np.isfinite(vals) & (vals > 0)]
        a.set_ylim(float(vals.min()) / 4.0, float(vals.max()) * 8.0)
    for k, c in enumerate(curves):
        st = STYLES[k]
        for a, mark in ((axs[0], "alpha"), (axs[1], "beta")):
            wm, v = c[mark]
            _freq_mark(a, wm, v, f"{mark} = {v:.3g}", st["color"], {"kind": mark, "series": c["label"],
                                                                     "value": v, "w": wm},
                       math.inf if "sampled" in c["label"] else gm.W_MAX)
    for a, what in ((axs[0], "sigma_min(I + L(jw))"), (axs[1], "sigma_min(I + L(jw)^-1)")):
        if nyquist_rad_s:
            a.axvline(nyquist_rad_s, color="0.3", lw=0.8, ls=":")
            t = a.annotate("Nyquist", (nyquist_rad_s, 0.02), xycoords=("data", "axes fraction"), fontsize=7,
                           ha="right", va="bottom", rotation=90)
            t.set_in_layout(False)
        a.set_ylabel(f"{what}, dimensionless")
        a.set_title(f"{name}: {what}")
    axs[1].set_xlabel("frequency w, rad/s (log scale; range: two decades either side of the loops' crossovers)")
    fig.legend(*axs[0].get_legend_handles_labels(), loc="outside lower center", ncols=2)
    layout_labels(fig)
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


def _gm_marks(mg: dict):
    """(dB, w) of each finite gain margin of a channel: the lower (gain reduction) and the upper one; w = 0.0 is a
    phase crossover at omega = 0 (a negative real DC gain)."""
    return [(g, w) for w, g in zip(mg["w_phase_crossover_rad_s"], mg["gain_margin_db"]) if g is not None]


def bode_plot(name: str, ax: dict, sampled: dict | None = None):
    """Each loop at a time (the other inputs' loops closed): both continuous loops and, given ``sampled``, the
    flight code's sampled loop; every finite classical margin marked at its crossover (one at omega = 0 at the
    left edge of the frequency axis), on a frequency range chosen from the loops' crossovers."""
    plt = _plt()
    fig, (am, ap) = plt.subplots(2, 1, figsize=(7.5, 7.2), layout="constrained", sharex=True)
    am.crm_labels, ap.crm_labels = [], []
    series = classical_series(ax, sampled)
    drawn = []
    for k, (label, li, w, mg) in enumerate(series, start=1):
        st = STYLES[(k - 1) % len(STYLES)]
        Lw = li.freq(w)[:, 0, 0]
        ph = _phase_deg(Lw)
        ln, = am.semilogx(w, 20.0 * np.log10(np.abs(Lw)), color=st["color"], ls=st["ls"], lw=1.1, label=label)
        ln.crm_series = label
        ln2, = ap.semilogx(w, ph, color=st["color"], ls=st["ls"], lw=1.1, label=label)
        ln2.crm_series = label
        drawn.append((label, li, w, mg, st, ph))
    am.set_xlim(*frequency_range(ax))
    for label, li, w, mg, st, ph in drawn:
        wgc = mg.get("w_gain_crossover_rad_s")
        if wgc and mg["phase_margin_deg"] is not None:
            _mark(ap, wgc, float(np.interp(math.log10(wgc), np.log10(w), ph)),
                  f"PM {mg['phase_margin_deg']:.1f} deg", st["color"],
                  {"kind": "PM", "series": label, "value": mg["phase_margin_deg"], "w": wgc})
        for g, wpc in _gm_marks(mg):
            _freq_mark(am, wpc, -g, f"GM {g:+.1f} dB", st["color"], {"kind": "GM", "series": label, "value": g,
                                                                     "w": wpc}, gm.W_MAX if li.dt is None else math.inf)
    am.axhline(0.0, color="k", lw=0.7)
    lo, hi = am.get_xlim()
    for a, k in ((am, 0), (ap, 1)):    # the ordinate spans what is drawn within the frequency range, with room
        vals = np.concatenate([(20.0 * np.log10(np.abs(li.freq(w)[:, 0, 0])) if k == 0 else ph)[(w >= lo) & (w <= hi)]
                               for _, li, w, _, _, ph in drawn] + [np.array([0.0] if k == 0 else [-180.0])]
                              + [np.atleast_1d(ln.get_ydata()) for ln in a.lines if hasattr(ln, "crm_mark")])
        span = max(float(vals.max() - vals.min()), 10.0)
        a.set_ylim(float(vals.min()) - 0.15 * span, float(vals.max()) + 0.3 * span)
    am.set_ylabel("|L(jw)|, dB")
    ap.set_ylabel("phase of L(jw), deg (unwrapped)")
    ap.set_xlabel("frequency w, rad/s (log scale; range: two decades either side of the loops' crossovers)")
    am.set_title(f"{name}: loop at a time, Bode (every finite classical margin marked; < : at w = 0)")
    fig.legend(*am.get_legend_handles_labels(), loc="outside lower center", ncols=2)
    layout_labels(fig)
    return fig


def nichols_plot(name: str, ax: dict, sampled: dict | None = None):
    plt = _plt()
    fig, a = plt.subplots(figsize=(7.5, 6.0), layout="constrained")
    a.crm_labels = []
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
        ln, = a.plot(ph, mag, color=st["color"], ls=st["ls"], lw=1.1, label=label)
        ln.crm_series = label
        if wgc and mg["phase_margin_deg"] is not None:
            _mark(a, float(np.interp(math.log10(wgc), np.log10(w), ph)), 0.0,
                  f"PM {mg['phase_margin_deg']:.1f} deg", st["color"],
                  {"kind": "PM", "series": label, "value": mg["phase_margin_deg"], "w": wgc})
        for g, wpc in _gm_marks(mg):
            if wpc == 0.0 or grid_end(wpc) == "DC":
                # L(0) is real and negative: the phase there is -180 deg plus the whole turns the curve starts at
                p = round((float(ph[0]) + 180.0) / 360.0) * 360.0 - 180.0
                text = f"GM {g:+.1f} dB at {DC}"
            else:
                p = float(np.interp(math.log10(wpc), np.log10(w), ph))
                text = f"GM {g:+.1f} dB"
            _mark(a, p, -g, text, st["color"], {"kind": "GM", "series": label, "value": g, "w": wpc})
            crit.add(round((p + 180.0) / 360.0) * 360.0 - 180.0)
    crit.add(-180.0)
    for c in sorted(crit):
        a.plot([c], [0.0], "k+", ms=10, mew=1.5)
    a.set_ylim(-80.0, 80.0)
    a.set_xlabel("phase of L(jw), deg (unwrapped; + marks the critical points)")
    a.set_ylabel("|L(jw)|, dB")
    a.set_title(f"{name}: loop at a time, Nichols")
    fig.legend(*a.get_legend_handles_labels(), loc="outside lower center", ncols=2)
    layout_labels(fig)
    return fig


def step_responses(ax: dict) -> dict:
    """Responses to a step of each command (its largest accepted value, cmd_max) of the reference model
    (x' = A_m x + B_cmd z_cmd, A_m = A + B Kx^T) and of the linear closed loop with the CRM compensator (plant,
    x_m' = (A_m + L C) x_m - L y + B_cmd z_cmd, u = Kx^T x_m), simulated with python-control: t, and per command
    the regulated outputs z and the surfaces u of each."""
    import control

    A, B, C, Kx, L, Bc = (_arr(ax, k) for k in ("A", "B", "C", "Kx", "L", "Bcmd"))
    Cpz, Dpz = _arr(ax, "Cpz"), _arr(ax, "Dpz")
    n, n_e = A.shape[0], Bc.shape[1]
    Cz = np.hstack([Cpz, np.zeros((Cpz.shape[0], n - Cpz.shape[1]))])
    Am = A + B @ Kx.T
    ref = control.ss(Am, Bc, np.vstack([Cz + Dpz @ Kx.T, Kx.T]), 0)
    Acl = np.block([[A, B @ Kx.T], [-L @ C, Am + L @ C]])
    cl = control.ss(Acl, np.vstack([Bc, Bc]), np.vstack([np.hstack([Cz, Dpz @ Kx.T]),
                                                         np.hstack([np.zeros_like(Kx.T), Kx.T])]), 0)
    slow = min(abs(e.real) for e in np.linalg.eigvals(Am))
    t = np.linspace(0.0, float(np.clip(6.0 / max(slow, 1e-9), 2.0, 60.0)), 1201)
    out: dict = {"t": t, "commands": []}
    for j, r in enumerate(ax["signals"]["regulated"]):
        size = float(r["cmd_max"])
        resp: dict[str, dict] = {}
        for key, sys_ in (("reference model", ref), ("closed loop", cl)):
            y = control.forced_response(sys_, t, np.full((n_e, t.size), 0.0) + size * (np.arange(n_e) == j)[:, None]).y
            resp[key] = {"z": y[:n_e], "u": y[n_e:]}
        out["commands"].append({"name": r["name"], "unit": r["unit"], "size": size, **resp})
    return out


def step_plot(name: str, ax: dict):
    plt = _plt()
    sr = step_responses(ax)
    k = len(sr["commands"])
    fig, axs = plt.subplots(2, k, figsize=(7.5, 5.6), layout="constrained", squeeze=False, sharex=True)
    ins = ax["signals"]["inputs"]
    regs = ax["signals"]["regulated"]
    for j, c in enumerate(sr["commands"]):
        az, au = axs[0, j], axs[1, j]
        for s, (key, ls) in enumerate((("reference model", "-"), ("closed loop", "--"))):
            for i in range(len(regs)):
                ln, = az.plot(sr["t"], c[key]["z"][i], color=STYLES[i]["color"], ls=ls, lw=1.2 if s == 0 else 1.6,
                              label=f"z {regs[i]['name']}, {key}")
                ln.crm_series = (key, "z", j, i)
            for i in range(len(ins)):
                ln, = au.plot(sr["t"], c[key]["u"][i], color=STYLES[i]["color"], ls=ls, lw=1.2 if s == 0 else 1.6,
                              label=f"u {ins[i]['name']}, {key}")
                ln.crm_series = (key, "u", j, i)
        az.set_title(f"{name}: step of {c['name']} command, {c['size']:g} {c['unit']}")
        az.set_ylabel(f"regulated output z, {c['unit']}")
        au.set_ylabel(f"surface u from trim, {ins[0]['unit']}")
        au.set_xlabel("time t, s")
        az.legend(fontsize=7)
        au.legend(fontsize=7)
    return fig
