"""The report's figures as matplotlib draws them: every axis labelled with its unit, and the margins the design
object states sit where the plotted curves say they are (0 dB and -180 deg + PM at the gain crossover, -GM dB at
the phase crossover, the sigma minima at the design's alpha and beta)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from generator import margins as gm
from review import figures, page

UNIT = ("rad/s", "dB", "deg", "dimensionless")


@pytest.fixture(scope="module")
def drawn(ghv_design):
    out = {}
    for name, ax in ghv_design["axes"].items():
        sampled = page.sampled_loops(ghv_design, name)
        out[name] = {"poles": figures.pole_map(name, ax),
                     "sigma": figures.sigma_plot(name, figures.sigma_curves(ax, sampled), 400 * math.pi,
                                                 figures.frequency_range(ax)),
                     "bode": figures.bode_plot(name, ax), "nichols": figures.nichols_plot(name, ax)}
    yield out
    import matplotlib.pyplot as plt

    plt.close("all")


def test_every_axis_is_labelled_with_its_unit(drawn):
    for figs in drawn.values():
        for fig in figs.values():
            for a in fig.axes:
                labels = [a.get_ylabel()] + ([a.get_xlabel()] if a.get_xlabel() or a is fig.axes[-1] else [])
                for lab in labels:
                    assert any(u in lab for u in UNIT), (fig.axes[0].get_title(), lab)


def test_bode_phase_margin_markers_sit_on_the_curves_at_minus_180_plus_pm(drawn, ghv_design):
    for name, figs in drawn.items():
        am, ap = figs["bode"].axes
        marks = [ln for ln in ap.lines if len(ln.get_xdata()) == 1]
        pms = [ch["phase_margin_deg"] for key in ("classical", "classical_output_feedback")
               for ch in ghv_design["axes"][name]["margins"][key]["channels"].values()
               if ch["phase_margin_deg"] is not None and ch["w_gain_crossover_rad_s"]]
        assert len(marks) == len(pms)
        for ln, pm in zip(marks, pms):
            phase = float(ln.get_ydata()[0])
            off = (phase + 180.0 - pm) % 360.0
            assert min(off, 360.0 - off) < 0.5, (name, phase, pm)
        # and the design's gain crossover is where |L| = 1 on the plotted loop
        for key, loop in figures.loops(ghv_design["axes"][name]).items():
            chans = ghv_design["axes"][name]["margins"]["classical" if key == "state_feedback"
                                                       else "classical_output_feedback"]["channels"]
            for i, ch in chans.items():
                w = ch["w_gain_crossover_rad_s"]
                if w:
                    L = gm.loop_at_a_time(loop, int(i)).freq(w)[0, 0, 0]
                    assert abs(L) == pytest.approx(1.0, abs=1e-6)


def test_sigma_curves_reach_the_design_alpha_and_beta_and_no_lower(drawn, ghv_design):
    for name, ax in ghv_design["axes"].items():
        curves = figures.sigma_curves(ax, None)
        for c, key in zip(curves, ("state_feedback", "output_feedback")):
            mg = ax["margins"][key]
            assert float(np.min(c["a"])) >= mg["alpha"] * (1 - 1e-9)
            assert float(np.min(c["b"])) >= mg["beta"] * (1 - 1e-9)
            # the grid minimum is within the refinement the margins did between grid points
            assert float(np.min(c["b"])) == pytest.approx(mg["beta"], rel=1e-3)


def test_the_sampled_loops_drawn_carry_codegen_s_sampled_margins(ghv_design):
    from generator.codegen import discretize

    sampled = page.sampled_loops(ghv_design, "longitudinal")
    assert sampled["stable"]
    series = figures.classical_series(ghv_design["axes"]["longitudinal"], sampled)
    drawn = [mg for label, _, _, mg in series if "sampled" in label]
    assert len(drawn) == len(ghv_design["axes"]["longitudinal"]["signals"]["inputs"])
    codegen = discretize.check_closed_loop(sampled["d"]).margins["discrete"]["classical"]
    assert min(mg["phase_margin_deg"] for mg in drawn) == codegen["phase_margin_deg"]
    assert min(mg["gain_margin_db"][1] for mg in drawn) == codegen["gain_margin_db"][1]
    # the sampled loop's frequencies end at Nyquist
    w = [w for label, _, w, _ in series if "sampled" in label][0]
    assert w[-1] == pytest.approx(math.pi * ghv_design["rate_hz"])


# -- checks that read the drawn artists against python-control, and proof that each one bites ----------------

def _continuous_series(ax):
    return [s for s in figures.classical_series(ax) if "sampled" not in s[0]]


def bode_problems(fig, ax: dict) -> list[str]:
    """What is wrong with a Bode figure of the design axis ``ax``, each margin and curve recomputed with
    python-control (its frequency response, its own stability margins): an empty list when nothing is."""
    import control

    am, ap = fig.axes[:2]
    out = [f"{a.get_ylabel()}: {a.get_xscale()} frequency axis" for a in (am, ap) if a.get_xscale() != "log"]
    lo, hi = am.get_xlim()
    marks = [ln for ln in am.lines if hasattr(ln, "crm_mark") and ln.crm_mark["kind"] == "GM"]
    curves = {ln.crm_series: ln for ln in am.lines if hasattr(ln, "crm_series")}
    for label, li, w, mg in _continuous_series(ax):
        sys_ = li.to_control()
        ln = curves.get(label)
        if ln is None:
            out.append(f"{label}: no curve")
            continue
        x, y = np.asarray(ln.get_xdata()), np.asarray(ln.get_ydata())
        for k in np.linspace(0, x.size - 1, 17).astype(int):
            truth = 20.0 * math.log10(abs(complex(sys_(1j * x[k]))))
            if abs(y[k] - truth) > 0.01:
                out.append(f"{label}: |L| at {x[k]:.3g} rad/s drawn {y[k]:.2f} dB, python-control {truth:.2f} dB")
                break
        # every finite gain margin python-control finds (its own phase crossovers, omega = 0 included) is drawn
        gms, _, _, wpcs, _, _ = control.stability_margins(sys_, returnall=True)
        for g, wpc in zip(np.atleast_1d(gms), np.atleast_1d(wpcs)):
            if not (np.isfinite(g) and 1e-8 < g < 1e8) or abs(g - 1.0) < 1e-9:
                continue
            g_db = 20.0 * math.log10(g)
            if not any(m.crm_mark["series"] == label and abs(float(m.get_ydata()[0]) + g_db) < 0.01 for m in marks
                       if abs(m.crm_mark["value"] - g_db) < 1e-3 * max(1.0, abs(g_db))):
                # python-control may report crossovers beyond the design's worst pair: only those the design keeps
                if any(v is not None and abs(v - g_db) < 1e-3 * max(1.0, abs(g_db)) for v in
                       mg["python_control"]["gain_margin_db"]):
                    out.append(f"{label}: GM {g_db:+.2f} dB at {wpc:.3g} rad/s not drawn at -GM")
        for m in (m for m in marks if m.crm_mark["series"] == label):
            x0, y0 = float(m.get_xdata()[0]), float(m.get_ydata()[0])
            if m.crm_mark["at"] == "DC":
                truth = 20.0 * math.log10(abs(float(np.squeeze(control.dcgain(sys_)))))
                if x0 != lo:
                    out.append(f"{label}: DC margin not at the left edge ({x0:g})")
            else:
                truth = 20.0 * math.log10(abs(complex(sys_(1j * x0))))
            if abs(y0 - truth) > 0.05:
                out.append(f"{label}: GM marker at {y0:.2f} dB, |L| there is {truth:.2f} dB")
    return out


def label_collisions(fig) -> list[str]:
    """Pairs of margin or pole labels whose rendered text boxes overlap, or a label outside its axes, at the
    resolution of the PNG (text is hinted per resolution: its extent does not scale exactly)."""
    fig.set_dpi(figures.DPI_PNG)
    fig.canvas.draw()
    r = fig.canvas.get_renderer()
    out = []
    for a in fig.axes:
        labels = getattr(a, "crm_labels", [])
        boxes = [figures.text_extent(t, r) for t in labels]
        box = a.get_window_extent(r)
        for i in range(len(boxes)):
            if not (box.x0 - 1 <= boxes[i].x0 and boxes[i].x1 <= box.x1 + 1 and box.y0 - 1 <= boxes[i].y0
                    and boxes[i].y1 <= box.y1 + 1):
                out.append(f"{labels[i].get_text()!r} outside its axes")
            for j in range(i):
                if boxes[i].overlaps(boxes[j]):
                    out.append(f"{labels[i].get_text()!r} on {labels[j].get_text()!r}")
    return out


def pole_problems(fig, ax: dict) -> list[str]:
    import scipy.linalg

    a = fig.axes[0]
    out = [f"{k} axis {s}" for k, s in (("real", a.get_xscale()), ("imaginary", a.get_yscale())) if s != "symlog"]
    A = np.array(ax["A"])
    n_p = A.shape[0] - len(ax["signals"]["regulated"])
    texts = [t.get_text() for t in a.crm_labels]
    for p in scipy.linalg.eigvals(A[:n_p, :n_p]):
        if p.real > 0 and p.imag >= 0 and not any(t.startswith(f"{p.real:+.3g}") for t in texts):
            out.append(f"unstable pole {p:.3g} not labelled")
    lo, hi = a.get_xlim()
    if hi <= max(p.real for p in scipy.linalg.eigvals(A[:n_p, :n_p])):
        out.append("right half-plane cut")
    return out


@pytest.mark.parametrize("name", ["lateral", "longitudinal"])
def test_bode_draws_every_finite_margin_where_python_control_puts_it(drawn, ghv_design, name):
    ax = ghv_design["axes"][name]
    fig = drawn[name]["bode"]
    assert bode_problems(fig, ax) == []
    # each finite gain margin of the design's channels has its marker, at omega = 0 ones included
    marks = [ln for ln in fig.axes[0].lines if hasattr(ln, "crm_mark")]
    finite = [(g, w) for s in _continuous_series(ax) for g, w in zip(s[3]["gain_margin_db"],
                                                                      s[3]["w_phase_crossover_rad_s"]) if g is not None]
    assert len(marks) == len(finite)
    assert sum(m.crm_mark["at"] == "DC" for m in marks) == sum(w == 0.0 for _, w in finite)


def test_the_lateral_dc_margins_are_drawn_among_them_the_one_that_limits(drawn, ghv_design):
    marks = [ln.crm_mark for ln in drawn["lateral"]["bode"].axes[0].lines if hasattr(ln, "crm_mark")]
    dc = [m["value"] for m in marks if m["at"] == "DC"]
    # the state-feedback loop's limiting margin (the summary's GM low) has its phase crossover at omega = 0
    mg = ghv_design["axes"]["lateral"]["margins"]["classical"]
    worst = min(mg["channels"].values(), key=lambda ch: -(ch["gain_margin_db"][0] or -math.inf))
    assert worst["w_phase_crossover_rad_s"][0] == 0.0 and mg["gain_margin_db"][0] in dc and len(dc) >= 3
    nich = [ln.crm_mark for ln in drawn["lateral"]["nichols"].axes[0].lines if hasattr(ln, "crm_mark")
            and ln.crm_mark["kind"] == "GM"]
    assert len(nich) == len(marks)


def _flip_gm_sign(fig):
    for ln in fig.axes[0].lines:
        if hasattr(ln, "crm_mark"):
            ln.set_ydata(-np.asarray(ln.get_ydata()))


def _linear_axis(fig):
    fig.axes[0].set_xscale("linear")


def _curve_10x(fig):
    ln = next(ln for ln in fig.axes[0].lines if hasattr(ln, "crm_series"))
    ln.set_ydata(np.asarray(ln.get_ydata()) + 20.0)


def _drop_a_point(fig):
    next(ln for ln in fig.axes[0].lines if hasattr(ln, "crm_mark")).remove()


@pytest.mark.parametrize("defect", [_flip_gm_sign, _linear_axis, _curve_10x, _drop_a_point])
def test_the_bode_check_reports_each_defect(defect, ghv_design):
    ax = ghv_design["axes"]["lateral"]
    fig = figures.bode_plot("lateral", ax)
    assert bode_problems(fig, ax) == []
    defect(fig)
    assert bode_problems(fig, ax) != []


def test_the_bode_check_sees_margins_at_omega_0_dropped(ghv_design, monkeypatch):
    """A margin whose phase crossover is at omega = 0 dropped (0.0 is false in ``if wpc``): the check sees it."""
    ax = ghv_design["axes"]["lateral"]
    real = figures._gm_marks
    monkeypatch.setattr(figures, "_gm_marks", lambda mg: [(g, w) for g, w in real(mg) if w])
    assert any("not drawn" in p for p in bode_problems(figures.bode_plot("lateral", ax), ax))


def test_margin_and_pole_labels_do_not_collide(drawn):
    for name, figs in drawn.items():
        for kind, fig in figs.items():
            assert label_collisions(fig) == [], (name, kind)


def test_the_collision_check_reports_stacked_labels(ghv_design):
    fig = figures.bode_plot("lateral", ghv_design["axes"]["lateral"])
    labels = fig.axes[0].crm_labels
    assert len(labels) > 1
    for t in labels:
        t.xy = labels[0].xy
        t.set_position((6, 4))
        t.set_ha("left")
        t.set_va("bottom")
    assert any(" on " in p for p in label_collisions(fig))


def test_pole_maps_label_every_unstable_pole(drawn, ghv_design):
    for name, ax in ghv_design["axes"].items():
        assert pole_problems(drawn[name]["poles"], ax) == []
    # the Appendix's unstable plant poles are read on the maps
    texts = [t.get_text() for t in drawn["lateral"]["poles"].axes[0].crm_labels]
    assert any(t.startswith("+1.42 +- 0.565j") for t in texts)
    fig = figures.pole_map("lateral", ghv_design["axes"]["lateral"])
    fig.axes[0].set_xscale("linear")
    assert pole_problems(fig, ghv_design["axes"]["lateral"]) != []


def test_the_frequency_range_comes_from_the_crossovers(drawn, ghv_design):
    for name, ax in ghv_design["axes"].items():
        lo, hi = drawn[name]["bode"].axes[0].get_xlim()
        assert (lo, hi) == figures.frequency_range(ax)
        ws = [ch["w_gain_crossover_rad_s"] for k in figures.CLASSICAL.values()
              for ch in ax["margins"][k]["channels"].values()]
        assert lo <= min(ws) / 100.0 and hi >= max(ws) * 100.0 and hi <= max(ws) * 1e3 * 10
        assert hi < 1e7        # not the margin grid's end


def test_sigma_marks_at_grid_ends_are_drawn_at_the_edge_and_say_so(drawn, ghv_design):
    a0, a1 = drawn["lateral"]["sigma"].axes[:2]
    assert a0.get_xscale() == a1.get_xscale() == a0.get_yscale() == "log"
    sf = ghv_design["axes"]["lateral"]["margins"]["state_feedback"]     # alpha at 1e7 rad/s, beta at 1e-4
    assert sf["w_alpha_rad_s"] > 9e6 and sf["w_beta_rad_s"] < 1.1e-4
    alpha = [ln for ln in a0.lines if hasattr(ln, "crm_mark") and ln.crm_mark["series"].startswith("state feedback")
             and "continuous" in ln.crm_mark["series"]][0]
    beta = [ln for ln in a1.lines if hasattr(ln, "crm_mark") and ln.crm_mark["series"].startswith("state feedback")
            and "continuous" in ln.crm_mark["series"]][0]
    assert alpha.crm_mark["at"] == "inf" and float(alpha.get_xdata()[0]) == a0.get_xlim()[1]
    assert beta.crm_mark["at"] == "DC" and float(beta.get_xdata()[0]) == a1.get_xlim()[0]
    assert float(beta.get_ydata()[0]) == sf["beta"]
    texts = [t.get_text() for t in a0.crm_labels + a1.crm_labels]
    assert any("beyond the grid" in t for t in texts) and any("w = 0 (DC)" in t for t in texts)


def test_step_responses_match_scipy(ghv_design):
    from scipy import signal

    for name, ax in ghv_design["axes"].items():
        sr = figures.step_responses(ax)
        A, B, Kx, Bc = (np.array(ax[k]) for k in ("A", "B", "Kx", "Bcmd"))
        Cpz, Dpz = np.array(ax["Cpz"]), np.array(ax["Dpz"])
        Cz = np.hstack([Cpz, np.zeros((Cpz.shape[0], A.shape[0] - Cpz.shape[1]))]) + Dpz @ Kx.T
        for j, c in enumerate(sr["commands"]):
            u = np.zeros((sr["t"].size, Bc.shape[1]))
            u[:, j] = c["size"]
            _, z, _ = signal.lsim((A + B @ Kx.T, Bc, Cz, np.zeros((Cz.shape[0], Bc.shape[1]))), u, sr["t"])
            z = np.atleast_2d(z.T if z.ndim > 1 else z)
            scale = float(np.max(np.abs(z))) or 1.0
            assert np.max(np.abs(c["reference model"]["z"] - z)) < 1e-6 * scale
            # separation: the closed loop with the compensator follows the reference model
            assert np.max(np.abs(c["closed loop"]["z"] - c["reference model"]["z"])) < 1e-5 * scale


def test_an_unstable_sampled_loop_stamps_every_figure_and_flags_its_numbers(ghv_design, tmp_path):
    import matplotlib.image as mpimg

    lat = page._axis(ghv_design, "lateral", tmp_path)
    assert lat["invalid"] and "1.042" in lat["invalid"]
    rgb = tuple(int(figures.STAMP_COLOR[i:i + 2], 16) / 255 for i in (1, 3, 5))
    for f in lat["figures"]:
        img = mpimg.imread(tmp_path / f"{f.name}.png")[..., :3]
        assert np.count_nonzero(np.all(np.abs(img - rgb) < 1 / 255, axis=-1)) > 200, f.name
    cells = [c for r in lat["margins"] + lat["channels"] for k in ("ours", "freq", "cells") for c in r.get(k) or []]
    assert cells and all(c.get("invalid") for c in cells)
    # the same PNGs of a figure without the stamp hold no pixel of its colour
    fig = figures.bode_plot("lateral", ghv_design["axes"]["lateral"])
    figures.export(fig, "clean", tmp_path)
    img = mpimg.imread(tmp_path / "clean.png")[..., :3]
    assert np.count_nonzero(np.all(np.abs(img - rgb) < 1 / 255, axis=-1)) == 0


def test_damping_table_matches_python_control(ghv_design):
    import control

    ax = ghv_design["axes"]["longitudinal"]
    rows = page.damping_rows(ax)
    A, B, Kx = (np.array(ax[k]) for k in ("A", "B", "Kx"))
    wn, zeta, poles = control.damp(control.ss(A + B @ Kx.T, B, np.eye(A.shape[0]), 0), doprint=False)
    ref = [r for r in rows if r["set"] == "reference model"]
    assert len(ref) == sum(1 for p in poles if p.imag >= 0)
    for r in ref:
        re_, _, w, z, _ = (float(c["text"]) if c["text"] != "-" else None for c in r["cells"])
        k = int(np.argmin(np.abs(wn - w)))
        assert w == pytest.approx(wn[k], rel=1e-4) and z == pytest.approx(zeta[k], abs=1e-4)


def test_controller_size_counts(ghv_design):
    ax = ghv_design["axes"]["lateral"]
    z = page._adaptive("lateral", ax)["size"]
    n, m = np.array(ax["A"]).shape[0], np.array(ax["B"]).shape[1]
    assert (z["params"], z["code_states"]) == (n * m, n + len(ax["signals"]["regulated"]))
    C = np.array(ax["C"])
    O = np.vstack([C @ np.linalg.matrix_power(np.array(ax["A"]), k) for k in range(z["nu"])])
    assert np.linalg.matrix_rank(O) == n and (z["nu"] == 1 or np.linalg.matrix_rank(O[:-C.shape[0]]) < n)
    assert (z["classical_states"], z["classical_params"]) == (2 * m * z["nu"], 2 * m * m * z["nu"])


def test_robustness_output_margins_in_the_input_side_shape_are_shown_per_channel(ghv_design):
    ax = dict(ghv_design["axes"]["longitudinal"])
    cl = ax["margins"]["classical"]            # the input side's shape, reused at the output
    ax["robustness"] = {"state_feedback": {"continuous": {"output": {"classical": cl}}}}
    blocks = page._robustness("longitudinal", ax)
    assert len(blocks) == 1
    rows = blocks[0]["rows"]
    assert len(rows) == len(cl["channels"])
    for r, (k, ch) in zip(rows, cl["channels"].items()):
        src = f"design::axes.longitudinal.robustness.state_feedback.continuous.output.classical.channels.{k}"
        lo, hi = ch["gain_margin_db"]
        assert r["cells"][1]["src"] == f"{src}.gain_margin_db.0"
        assert r["cells"][1]["text"] == ("-inf" if lo is None else f"{lo:+.2f}")
        assert r["cells"][2]["text"] == ("+inf" if hi is None else f"{hi:+.2f}")
    # no robustness figures: no block, no failure
    bare = {k: v for k, v in ghv_design["axes"]["longitudinal"].items() if k != "robustness"}
    assert page._robustness("longitudinal", bare) is None


def test_robustness_of_an_unstable_loop_says_why_and_per_channel_delays_are_shown(ghv_design):
    ax = dict(ghv_design["axes"]["longitudinal"])
    ax["robustness"] = {"output_feedback": {
        "continuous": {"stable": False, "reason": "the closed loop is unstable (largest real part 0.3): no margin"},
        "sampled": {"delay_margin_s": {"value": 0.0125, "samples": 4, "omega_rad_s": 30.0, "channel": "all",
                                       "channels": [{"channel": "elevator", "value": "inf", "samples": None,
                                                     "omega_rad_s": None}]}}}}
    cont, samp = page._robustness("longitudinal", ax)
    assert cont["unstable"].startswith("the closed loop is unstable") and cont["rows"] == []
    cells = [c for r in samp["peaks"] for c in r["cells"]]
    src = "design::axes.longitudinal.robustness.output_feedback.sampled.delay_margin_s"
    shown = {c["src"]: c["text"] for c in cells if c["src"]}
    assert shown == {f"{src}.value": "0.0125", f"{src}.samples": "4", f"{src}.omega_rad_s": "30",
                     f"{src}.channels.0.value": "+inf", f"{src}.channels.0.samples": "none",
                     f"{src}.channels.0.omega_rad_s": "none"}
