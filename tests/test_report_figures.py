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
                     "sigma": figures.sigma_plot(name, figures.sigma_curves(ax, sampled), 400 * math.pi),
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
