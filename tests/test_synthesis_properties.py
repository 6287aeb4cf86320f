"""Property tests: on random tall plants satisfying Assumption 2, every certificate item holds, and every design
goes through the user's whole path: the text report, the JSON object and codegen of both back-ends (ten plants in
`make test`, forty in `make test-long`)."""

import io
import json
import re

import numpy as np
import pytest
from hypothesis import HealthCheck, assume, given, note, settings
from hypothesis import strategies as st

from generator.errors import CertificateError, SynthesisError
from randplants import design_toml, tall_plant


@st.composite
def plants(draw):
    seed = draw(st.integers(0, 2**31 - 1))
    m = draw(st.integers(1, 4))
    ell = draw(st.integers(m + 1, m + 4))           # tall plant: more measured outputs than inputs
    n_p = draw(st.integers(ell, 9))                  # n = n_p + 1 <= 10
    with_zero = draw(st.booleans()) and n_p > ell
    zero = -draw(st.floats(0.2, 5.0)) if with_zero else None
    note(f"seed={seed} m={m} ell={ell} n_p={n_p} zero={zero}")
    rng = np.random.default_rng(seed)
    return tall_plant(rng, n_p, m, ell, zero), zero


@settings(max_examples=10, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(plants())
def test_every_certificate_item_holds_on_random_tall_plants(tmp_path_factory, case):
    _certificate_items_hold(tmp_path_factory, case)


@pytest.mark.long
@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(plants())
def test_every_certificate_item_holds_on_forty_random_tall_plants(tmp_path_factory, case):
    _certificate_items_hold(tmp_path_factory, case)


def _certificate_items_hold(tmp_path_factory, case):
    from generator import design

    (Ap, Bp, Cp, Cpz), zero = case
    f = tmp_path_factory.mktemp("rnd") / "plant.toml"
    f.write_text(design_toml(Ap, Bp, Cp, Cpz))
    try:
        d = design.run(f, requirements=False)     # the paper's certificate (the flight check: test_flight_check.py)
    except SynthesisError as exc:
        # The one refusal allowed: a P so badly conditioned (from steps 3-8) that neither Clarabel nor SCS
        # returns a point inside the strict LMI in double precision. It must say so, with cond(P).
        cond = float(re.search(r"cond\(P\) = ([0-9.e+]+)", str(exc)).group(1))
        assert cond > 1e8, str(exc)
        assume(False)   # counted as filtered, not as a pass
    ax = d["axes"]["a"]
    failed = {k: v["value"] for k, v in ax["checks"].items() if not v["ok"]}
    assert not failed
    if zero is not None:
        zs = [complex(re, im) for re, im in ax["zeros"]]
        assert min(abs(z - zero) for z in zs) < 1e-6 * max(1.0, abs(zero))
    # Independent check of the SPR relation P B = (S1 C)^T and of the LMI (18).
    A, B, C = (np.array(ax[k]) for k in "ABC")
    P, L, Q, S1 = (np.array(ax[k]) for k in ("P", "L", "Q", "S1"))
    assert np.allclose(P @ B, (S1 @ C).T, atol=1e-8 * np.linalg.norm(P @ B))
    Acl = A + L @ C
    assert np.max(np.linalg.eigvalsh(Acl.T @ P + P @ Acl + Q)) < 0.0
    _report_json_codegen(d)


def _report_json_codegen(d):
    """What `crmgen design` (with its report), `--json` and `crmgen codegen` do with the design object."""
    from generator import cmd_design, report
    from generator.codegen.generate import generate

    text = report.render(d)
    assert "certificate: PASS" in text
    buf = io.StringIO()
    real, cmd_design.sys.stdout = cmd_design.sys.stdout, buf
    try:
        cmd_design.write_json(d, "-")
    finally:
        cmd_design.sys.stdout = real
    obj = json.loads(buf.getvalue())
    for numeric in ("float32", "fixed"):
        try:
            gen = generate(obj, numeric=numeric)
        except CertificateError as exc:
            # codegen's one refusal of a passing certificate: the sampled loop at 400 Hz is unstable
            assert "spectral radius" in str(exc), str(exc)
            return
        assert [a["name"] for a in gen.manifest["axes"]] == ["a"]
        assert any(name.endswith(".c") for name in gen.files)


def test_report_prints_loop_at_a_time_margins_infinite_on_both_sides(tmp_path):
    """A plant whose loop-at-a-time gain margin is infinite both ways (python-control puts a lower margin at
    1e-16, rounding) used to crash the text report on the cross-check; it must print [-inf, inf] dB."""
    from generator import design, report

    f = tmp_path / "plant.toml"
    f.write_text(design_toml(*tall_plant(np.random.default_rng(18), 2, 1, 2)))
    d = design.run(f)
    cl = d["axes"]["a"]["margins"]["classical"]
    assert cl["gain_margin_db"] == [None, None]
    assert cl["cross_check"]["max_gain_margin_diff_db"] < 1e-6
    assert "[-inf, inf] dB" in report.render(d)


def test_zero_construction_places_the_requested_transmission_zero():
    from generator import linsys

    rng = np.random.default_rng(7)
    Ap, Bp, Cp, _ = tall_plant(rng, 6, 2, 3, zero=-1.25)
    zs = linsys.transmission_zeros(Ap, Bp, Cp)
    assert np.min(np.abs(zs + 1.25)) < 1e-9
    assert np.min(np.abs(linsys.zeros_by_minors(Ap, Bp, Cp) + 1.25)) < 1e-9


def test_lqr_gain_matches_python_control():
    import control

    from conftest import GHV
    from generator import linsys, model, synthesis

    for ax in model.load(GHV).axes.values():
        aug = linsys.augment(ax)
        K = synthesis.lqr(aug.A, aug.B, ax.lqr_Q, ax.lqr_R)
        Kc, _, _ = control.lqr(aug.A, aug.B, ax.lqr_Q, ax.lqr_R)
        assert np.allclose(K, Kc, rtol=1e-8, atol=1e-10)
