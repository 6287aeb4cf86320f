"""The discrete algorithm: exact ZOH, the C step's frequency response, the discrete closed-loop check."""

from __future__ import annotations

import numpy as np
import pytest
import scipy.signal

from codegen_harness import Compiled, ghv_design, ghv_generated, write
from generator.codegen import discretize
from generator.codegen.reference import ADAPT_FROZEN
from generator.errors import CertificateError


def test_zoh_of_compensator_matches_scipy_cont2discrete():
    d = discretize.build(ghv_design(), "longitudinal")
    Ad, Bd, *_ = scipy.signal.cont2discrete((d.Ac, d.Bc, np.eye(d.Ac.shape[0]), 0.0), d.T, method="zoh")
    assert np.allclose(d.Ad, Ad, rtol=0, atol=1e-12)
    assert np.allclose(d.Bd, Bd, rtol=0, atol=1e-12)
    # The integrator row is exactly x_e + T v.
    assert np.array_equal(d.Ad[d.n:, d.n:], np.eye(d.n_e)) and np.all(d.Bd[d.n:, -d.n_e:] == d.T)


def _continuous_compensator(ax: dict):
    """From the design object alone (independent of discretize.py): u = Kx^T x_m, inputs [z_cmd; dy]."""
    import control

    A, B, C, Bcmd, Kx, L = (np.array(ax[k], dtype=float) for k in ("A", "B", "C", "Bcmd", "Kx", "L"))
    n, n_e, ell = A.shape[0], len(ax["signals"]["regulated"]), len(ax["signals"]["outputs"])
    E = np.array(ax["Cpz"]) @ np.linalg.pinv(C[:ell, : n - n_e])
    Ak = np.block([[A + B @ Kx.T + L @ C, -L[:, ell:]], [np.zeros((n_e, n + n_e))]])
    Bk = np.block([[Bcmd, -L[:, :ell]], [np.eye(n_e), -E]])
    Ck = np.hstack([Kx.T, np.zeros((Kx.shape[1], n_e))])
    return control.ss(Ak, Bk, Ck, np.zeros((Kx.shape[1], n_e + ell)))


@pytest.mark.parametrize("numeric", ["float32", "fixed"])
def test_c_step_frequency_response_matches_continuous_compensator_below_nyquist(numeric, tmp_path):
    """Impulse responses of the compiled float32 step (adaptation off), z-transformed on |z| = e^(sigma T)
    (sigma = 0.5 1/s, so the integrator's response converges), against the continuous compensator at
    s = sigma + j w. A ZOH on the inputs plus the command from x_m[k+1] gives Gd = Gc (1 + O(s T / 2)):
    the tolerance is 0.6 |s| T, checked up to w = 60 rad/s (5 % of Nyquist). Impulses of 0.05 (z_cmd) and
    1e-3 (y) keep every command change below the 0.25 deg rate limit, so the step stays linear. The fixed
    back-end is evaluated on |z| = e^(5 T) (sigma = 5 1/s): its slow pole 0.9994 rounds a decaying state
    back onto itself below 0.5 / (1 - 0.9994) LSB (the dead band of a fixed-point recursion, here about
    1e-5 rad of the alpha estimate), and with sigma = 0.5 that frozen residual of the small impulse
    response would dominate the 80 s sum.
    """
    gen = ghv_generated(numeric)
    r = gen.axes[0]
    c = Compiled(write(gen, tmp_path), r.ir)
    if numeric == "fixed":
        fy, fz, fu = (r.formats.frac[k][0] for k in ("y", "zc", "u"))
        scale_in = {"y": 2.0 ** fy, "z": 2.0 ** fz}
        scale_u = 2.0 ** -fu
    else:
        scale_in, scale_u = {"y": 1.0, "z": 1.0}, 1.0
    comp = _continuous_compensator(ghv_design()["axes"]["longitudinal"])
    T, sigma = r.discrete.T, (0.5 if numeric == "float32" else 5.0)
    N = int(np.ceil(40.0 / (sigma * T)))
    amp = {"z": 0.05, "y": 1e-3}
    n_e = r.discrete.n_e
    H = []
    for ch in range(n_e + r.discrete.ell):
        a = amp["z"] if ch < n_e else amp["y"]
        c.init()
        h = np.zeros((N, r.discrete.m))
        for k in range(N):
            z = [(a if (k == 0 and ch == j) else 0.0) * scale_in["z"] for j in range(n_e)]
            y = [(a if (k == 0 and ch == n_e + i) else 0.0) * scale_in["y"] for i in range(r.discrete.ell)]
            if numeric == "fixed":
                z, y = [round(v) for v in z], [round(v) for v in y]
            u, status = c.step(y, z, False)
            assert status & ~ADAPT_FROZEN == 0
            h[k] = u * scale_u / a
        H.append(h)
    for w in (0.1, 1.0, 5.0, 20.0, 60.0):
        s = sigma + 1j * w
        zk = np.exp(-s * T * np.arange(N))
        Gc = comp(s)
        for ch, h in enumerate(H):
            Gd = zk @ h
            rel = np.abs(Gd - Gc[:, ch]) / np.abs(Gc[:, ch])
            assert np.all(rel <= 0.6 * abs(s) * T), (w, ch, rel, abs(s) * T)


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
