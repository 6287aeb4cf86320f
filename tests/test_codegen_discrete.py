"""The discrete algorithm: exact ZOH, the C step's frequency response, the discrete closed-loop check."""

from __future__ import annotations

import numpy as np
import pytest
import scipy.signal

from codegen_harness import (Compiled, ghv_design, ghv_generated, linearized_design, step_frequency_response_error,
                             write)
from generator.codegen.generate import generate
from generator.codegen import discretize
from generator.codegen.reference import ADAPT_FROZEN
from generator.errors import CertificateError


@pytest.mark.parametrize("axis_kind", ["longitudinal", "lateral"])
def test_zoh_of_compensator_matches_scipy_cont2discrete(axis_kind):
    design, axis = (ghv_design(), "longitudinal") if axis_kind == "longitudinal" else (linearized_design(), "lateral")
    d = discretize.build(design, axis)
    assert d.m == (1 if axis_kind == "longitudinal" else 2)
    Ad, Bd, *_ = scipy.signal.cont2discrete((d.Ac, d.Bc, np.eye(d.Ac.shape[0]), 0.0), d.T, method="zoh")
    assert np.allclose(d.Ad, Ad, rtol=0, atol=1e-12)
    assert np.allclose(d.Bd, Bd, rtol=0, atol=1e-12)
    # The integrator row is exactly x_e + T v.
    assert np.array_equal(d.Ad[d.n:, d.n:], np.eye(d.n_e)) and np.all(d.Bd[d.n:, -d.n_e:] == d.T)


@pytest.mark.parametrize("numeric", ["float32", "fixed"])
@pytest.mark.parametrize("axis_kind", ["longitudinal", "lateral"])
def test_c_step_frequency_response_matches_continuous_compensator_below_nyquist(axis_kind, numeric, tmp_path):
    """The compiled step's impulse responses, z-transformed, against the continuous compensator built with
    python-control from the design object alone (codegen_harness.step_frequency_response_error): the
    longitudinal axis of the Appendix and the two-input lateral axis of the design the SIL flies."""
    design, axis = (ghv_design(), "longitudinal") if axis_kind == "longitudinal" else (linearized_design(), "lateral")
    gen = generate(design, numeric=numeric, axes=[axis])
    r = gen.axes[0]
    c = Compiled(write(gen, tmp_path), r.ir)
    err = step_frequency_response_error(c, r, design["axes"][axis])
    assert err <= 1.0, f"{axis} {numeric}: frequency-response error {err:.3g} x the tolerance"


def test_discrete_closed_loop_converges_to_continuous_as_rate_increases():
    design = dict(ghv_design())
    cont = np.max(np.linalg.eigvals(discretize.closed_loop_continuous(discretize.build(design, "longitudinal"))).real)
    errs = []
    for hz in (400.0, 4000.0):
        design["rate_hz"] = hz
        d = discretize.build(design, "longitudinal")
        rho = np.max(np.abs(np.linalg.eigvals(discretize.closed_loop_discrete(d))))
        errs.append(abs(np.log(rho) * hz - cont))
    assert errs[1] < errs[0] and errs[1] < 1e-3 * abs(cont) + 1e-6


def test_longitudinal_discretisation_costs_little_margin():
    d = discretize.build(ghv_design(), "longitudinal")
    chk = discretize.check_closed_loop(d)
    assert chk.ok and chk.rho < 1.0
    c, q = chk.margins["continuous"]["singular_value"], chk.margins["discrete"]["singular_value"]
    # continuous figures are the design's (paper: [-14.2, 33.2] dB, 59 deg)
    assert c["gain_margin_db"][0] == pytest.approx(-14.2, abs=1.0) and c["phase_margin_deg"] == pytest.approx(59, abs=2)
    assert abs(q["gain_margin_db"][0] - c["gain_margin_db"][0]) < 0.5
    assert abs(q["phase_margin_deg"] - c["phase_margin_deg"]) < 2.0
    cl = chk.margins["discrete"]["classical"]
    assert cl["phase_margin_deg"] > 60.0


def test_lateral_axis_as_printed_is_refused_unstable_at_400_hz():
    d = discretize.build(ghv_design(), "lateral")
    with pytest.raises(CertificateError, match=r"spectral radius 1\.0\d+ >= 1"):
        discretize.check_closed_loop(d)
    forced = discretize.check_closed_loop(d, force=True)
    assert not forced.ok and forced.rho > 1.0
