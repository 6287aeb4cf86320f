"""Robustness figures (generator/robustness.py) against independent truth.

* disk margins: python-control's ``disk_margins`` (SISO: the magnitude; MIMO: SLICOT AB13MD's mu upper bound)
  on loops built here with python-control from the design object, loop at a time and multiloop, continuous and
  sampled, on the committed GHV design and on random tall plants;
* margins at the plant output: python-control's ``stability_margins`` of L_o = -P K built here;
* peaks of S and T: a dense sweep of python-control's frequency response;
* delay margins: the closed loop with the delay, by Pade approximation (eigenvalues) and by a time-domain
  simulation with an exact delay line; sampled: the loop augmented with whole sample delays, and a
  simulation of the continuous plant under the held, delayed flight-code commands.
"""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from codegen_harness import linearized_design
from randplants import design_toml, tall_plant
from generator import robustness as R
from generator.codegen import discretize

REL = 1e-4      # agreement asked of two computations of the same figure


def _m(ax, k):
    return np.atleast_2d(np.array(ax[k], dtype=float))


# ------------------------------------------------------------------------------------------------------------
# Loops built with python-control from the design object

def _sf_parts(ax):
    import control

    A, B, Kx = _m(ax, "A"), _m(ax, "B"), _m(ax, "Kx")
    return control.ss(A, B, np.eye(A.shape[0]), 0), control.ss([], [], [], Kx.T)


def _of_parts(ax):
    """Plant y_p = P u and the compensator u = K y_p (CRM with the integral state), for Dpz = 0."""
    import control

    A, B, C, Kx, L, Cpz, Dpz = (_m(ax, k) for k in ("A", "B", "C", "Kx", "L", "Cpz", "Dpz"))
    assert not np.any(Dpz)
    n_e, ell = len(ax["signals"]["regulated"]), len(ax["signals"]["outputs"])
    n_p = A.shape[0] - n_e
    P = control.ss(A[:n_p, :n_p], B[:n_p], C[:ell, :n_p], 0)
    E = np.linalg.lstsq(C[:ell, :n_p].T, Cpz.T, rcond=None)[0].T          # z = E y_p
    # [y_p; x_e] from y_p: x_e' = -z
    meas = control.ss(np.zeros((n_e, n_e)), -E, np.vstack([np.zeros((ell, n_e)), np.eye(n_e)]),
                      np.vstack([np.eye(ell), np.zeros((n_e, ell))]))
    crm = control.ss(A + B @ Kx.T + L @ C, -L, Kx.T, 0)
    return P, crm * meas


def _loop_at_a_time(Lsys, i):
    import control

    m = Lsys.ninputs
    S_o = np.eye(m)
    S_o[i, i] = 0.0
    closed = control.feedback(Lsys, control.ss([], [], [], S_o), sign=-1)
    return control.ss(closed.A, closed.B[:, [i]], closed.C[[i], :], closed.D[[i]][:, [i]], Lsys.dt)


def _grid(ours_w, dt=None):
    hi = 1e5 if dt is None else math.pi / dt
    w = np.logspace(-4, math.log10(hi), 600)
    extra = [x for x in ours_w if isinstance(x, float) and 0.0 < x <= hi]
    return np.sort(np.concatenate([w[w < hi], extra, [hi * (1 - 1e-9)] if dt else []]))


def _pc_disk(Lsys, w):
    import control

    return float(control.disk_margins(Lsys, w, skew=0.0)[0])


def _check_disk(Lsys, fig, names):
    """Our alpha (a refined minimum over w) <= python-control's minimum over a grid holding our frequencies, and
    equal to it at our frequency."""
    dm = fig["disk_multiloop"]
    w = _grid([dm["omega_rad_s"]], Lsys.dt if Lsys.isdtime() else None)
    if dm["omega_rad_s"] != "inf":
        pc = _pc_disk(Lsys, w)
        assert dm["alpha"] <= pc * (1 + REL) and dm["alpha"] >= pc * (1 - 2e-3), (dm, pc)
        if dm["omega_rad_s"] and dm["omega_rad_s"] > 0:
            at = _pc_disk(Lsys, np.array([dm["omega_rad_s"]]))
            assert abs(at - dm["alpha"]) <= REL * dm["alpha"], (at, dm)
    for i, c in enumerate(fig["disk_loop_at_a_time"]):
        assert c["channel"] == names[i]
        li = _loop_at_a_time(Lsys, i)
        wi = _grid([c["omega_rad_s"]], Lsys.dt if Lsys.isdtime() else None)
        pc = _pc_disk(li, wi)
        assert c["alpha"] <= pc * (1 + REL) and c["alpha"] >= pc * (1 - 2e-3), (c, pc)
        # gain and phase of the balanced disk (closed forms)
        a = c["alpha"]
        if a < 2:
            assert c["gm_db"][1] == pytest.approx(20 * math.log10((2 + a) / (2 - a)), rel=1e-12)
            assert c["gm_db"][0] == -c["gm_db"][1]
        assert c["pm_deg"] == pytest.approx(math.degrees(2 * math.atan(a / 2)), rel=1e-12)


def _check_peaks(Lsys, fig):
    import control

    m = Lsys.ninputs
    dt = Lsys.dt if Lsys.isdtime() else None
    w = _grid([fig["peak_S"]["omega_rad_s"], fig["peak_T"]["omega_rad_s"]], dt)
    Lw = np.moveaxis(np.atleast_3d(control.frequency_response(Lsys, w).complex).reshape(m, m, -1), -1, 0)
    S = np.linalg.inv(np.eye(m)[None] + Lw)
    for key, M in (("peak_S", S), ("peak_T", Lw @ S)):
        brute = float(np.linalg.svd(M, compute_uv=False)[:, 0].max())
        if key == "peak_S" and dt is None:
            brute = max(brute, 1.0)
        assert fig[key]["value"] == pytest.approx(brute, rel=1e-3)
        assert fig[key]["value"] >= brute * (1 - 1e-9)
        assert fig[key]["db"] == pytest.approx(20 * math.log10(fig[key]["value"]), rel=1e-12)


def _check_output_classical(Lo, fig):
    """Continuous: python-control's stability_margins per channel. Sampled (python-control's discrete margins
    come from polynomial roots, unreliable here): each finite gain margin is where the channel's closed loop,
    that gain applied, leaves the unit circle, and the phase margin is the phase at |L| = 1 on a dense sweep."""
    import control

    out = fig["output"]["classical"]
    for i in range(Lo.ninputs):
        li = _loop_at_a_time(Lo, i)
        got_lo, got_hi = out["channels"][str(i)]["gain_margin_db"]
        mine = out["channels"][str(i)]["phase_margin_deg"]
        if not Lo.isdtime():
            gm, pm, *_ = control.stability_margins(li, returnall=True)
            pm = [abs(p) for p in np.atleast_1d(pm) if np.isfinite(p)]
            if pm:
                assert mine == pytest.approx(min(pm), abs=0.05)
            gm = [20 * math.log10(g) for g in np.atleast_1d(gm) if np.isfinite(g) and 1e-8 < g < 1e8]
            lo = max([g for g in gm if g < 0], default=None)
            hi = min([g for g in gm if g > 0], default=None)
            for a, b in ((got_lo, lo), (got_hi, hi)):
                assert (a is None) == (b is None), (i, got_lo, got_hi, lo, hi)
                if a is not None:
                    assert a == pytest.approx(b, abs=0.05)
            continue
        rho = lambda k: float(np.max(np.abs(np.linalg.eigvals(li.A - k * li.B @ li.C))))
        assert rho(1.0) < 1.0
        for g_db in (got_lo, got_hi):
            if g_db is not None:
                g = 10 ** (g_db / 20)
                assert rho(g * (1 - 1e-3) if g > 1 else g * (1 + 1e-3)) < 1.0 < rho(g * (1 + 1e-3) if g > 1
                                                                                 else g * (1 - 1e-3))
        if mine is not None:
            w = np.logspace(-4, math.log10(math.pi / Lo.dt), 40000)
            L = control.frequency_response(li, w).complex.reshape(-1)
            k = np.where(np.diff(np.sign(np.abs(L) - 1.0)) != 0)[0]
            pms = [abs(180 - abs(math.degrees(np.angle(L[j])))) for j in k]
            assert mine == pytest.approx(min(pms), abs=0.05)


@pytest.fixture(scope="module")
def ghv():
    return linearized_design()


@pytest.mark.parametrize("axis", ["longitudinal", "lateral"])
def test_disk_margins_peaks_and_output_margins_match_python_control_on_the_ghv(ghv, axis):
    import control

    ax = ghv["axes"][axis]
    rb = ax["robustness"]
    ins = [s["name"] for s in ax["signals"]["inputs"]]
    T = 1.0 / ghv["rate_hz"]
    Psf, Ksf = _sf_parts(ax)
    Pof, Kof = _of_parts(ax)
    Psf_d = control.c2d(Psf, T, "zoh")
    d = discretize.build(ghv, axis)
    Kd = control.ss(*discretize._controller_ss(d, True), T)
    Pof_d = control.c2d(Pof, T, "zoh")
    cases = [(rb["state_feedback"]["continuous"], -(Ksf * Psf), -(Psf * Ksf)),
             (rb["state_feedback"]["sampled"], -(Ksf * Psf_d), -(Psf_d * Ksf)),
             (rb["output_feedback"]["continuous"], -(Kof * Pof), -(Pof * Kof)),
             (rb["output_feedback"]["sampled"], -(Kd * Pof_d), -(Pof_d * Kd))]
    for fig, Li, Lo in cases:
        assert fig["stable"]
        _check_disk(Li, fig, ins)
        _check_peaks(Li, fig)
        _check_output_classical(Lo, fig)


def test_output_feedback_input_loop_is_the_design_s_margins_loop(ghv):
    """The continuous loop of the robustness figures, broken at the plant input, is the loop of the design's
    margins (the integral state counted in the plant there, in the compensator here): the same disk margins."""
    from generator import margins

    for axis, ax in ghv["axes"].items():
        A, B, C, Kx, L = (_m(ax, k) for k in ("A", "B", "C", "Kx", "L"))
        lp = margins.output_feedback_loop(A, B, C, Kx, L)
        assert R.disk_multiloop(lp)["alpha"] == pytest.approx(
            ax["robustness"]["output_feedback"]["continuous"]["disk_multiloop"]["alpha"], rel=1e-6)


# ------------------------------------------------------------------------------------------------------------
# Delay margins

def _closed_with_pade(Lsys, tau, order=12):
    """Closed loop u = -e^(-s tau) L u with a Pade delay at every input: largest real part of its poles."""
    import control

    num, den = control.pade(tau, order)
    D = control.tf2ss(num, den)
    m = Lsys.ninputs
    Dm = control.append(*([D] * m)) if m > 1 else D
    cl = control.feedback(Lsys * Dm, np.eye(m), sign=-1)
    return float(np.max(np.linalg.eigvals(cl.A).real))


def _growth(peaks: np.ndarray) -> float:
    """Peak over the last fifth of a run over the peak over its second fifth: > 1 growing, < 1 decaying."""
    q = peaks.size // 5
    return float(peaks[4 * q:].max() / peaks[q:2 * q].max())


def _simulate_delay(Lsys, tau, periods, w):
    """x' = A x + B v, v(t) = -C x(t - tau) exactly delayed (a delay line of N steps of h = tau / N, the plant
    by ZOH over h): ratio of the state's peak over the last fifth of the run to that over its second fifth."""
    from scipy.linalg import expm

    A, B, C = Lsys.A, Lsys.B, Lsys.C
    N = 64
    h = tau / N
    n, m = B.shape
    M = expm(np.block([[A, B], [np.zeros((m, n + m))]]) * h)
    Phi, Gam = M[:n, :n], M[:n, n:]
    steps = int(periods * 2 * math.pi / w / h)
    rng = np.random.default_rng(0)
    x = rng.standard_normal(n) * 1e-3
    line = [np.zeros(m)] * N
    peaks = np.empty(steps)
    for k in range(steps):
        v = line[k % N]
        line[k % N] = -C @ x
        x = Phi @ x + Gam @ v
        peaks[k] = np.linalg.norm(C @ x)
    return _growth(peaks)


@pytest.mark.parametrize("axis", ["longitudinal", "lateral"])
def test_continuous_delay_margin_is_where_the_delayed_closed_loop_goes_unstable(ghv, axis):
    import control

    ax = ghv["axes"][axis]
    Pof, Kof = _of_parts(ax)
    Li = -(Kof * Pof)
    dm = ax["robustness"]["output_feedback"]["continuous"]["delay_margin_s"]
    tau, w = dm["value"], dm["omega_rad_s"]
    assert dm["channel"] == "all" and 0.0 < tau < 1.0
    assert _closed_with_pade(Li, 0.98 * tau) < 0.0 < _closed_with_pade(Li, 1.02 * tau)
    assert _simulate_delay(Li, 0.97 * tau, 60, w) < 1.0 < _simulate_delay(Li, 1.03 * tau, 60, w)
    # per channel: that channel delayed, the others not (a Pade delay on one input)
    for i, c in enumerate(dm["channels"]):
        for k, sign in ((0.98, -1), (1.02, 1)):
            num, den = control.pade(k * c["value"], 12)
            D = control.tf2ss(num, den)
            blocks = [D if j == i else control.ss([], [], [], 1.0) for j in range(Li.ninputs)]
            Dm = control.append(*blocks) if len(blocks) > 1 else D
            cl = control.feedback(Li * Dm, np.eye(Li.ninputs), sign=-1)
            assert sign * float(np.max(np.linalg.eigvals(cl.A).real)) > 0.0, (c, k)


def test_delay_margin_of_an_integrator_loop_is_its_closed_form():
    """L = k / s: crossover at k rad/s with 90 deg of phase margin, tau = pi / (2 k); L = k / (s (s + 1)):
    tau = PM / w_c by the crossover's closed form."""
    from generator.margins import Loop

    k = 3.0
    dm = R.delay_margin_continuous(Loop(np.zeros((1, 1)), np.eye(1), k * np.eye(1)), ["u"])
    assert dm["value"] == pytest.approx(math.pi / (2 * k), rel=1e-9)
    assert dm["omega_rad_s"] == pytest.approx(k, rel=1e-9)
    wc = math.sqrt((-1 + math.sqrt(1 + 4 * k * k)) / 2)          # |k / (jw (jw + 1))| = 1
    pm = math.pi / 2 - math.atan(wc)
    dm = R.delay_margin_continuous(Loop(np.array([[0.0, 1.0], [0.0, -1.0]]), np.array([[0.0], [1.0]]),
                                        np.array([[k, 0.0]])), ["u"])
    assert dm["value"] == pytest.approx(pm / wc, rel=1e-9)
    # a stable loop whose gain stays below one never crosses: infinite
    dm = R.delay_margin_continuous(Loop(-np.eye(1), np.eye(1), 0.5 * np.eye(1)), ["u"])
    assert dm["value"] == "inf"


def _whole_sample_delay_rho(Ld, d):
    """Spectral radius of the sampled loop with d whole samples of delay at every input (a delay line)."""
    import control

    m = Ld.ninputs
    if d == 0:
        D = control.ss([], [], [], np.eye(m), Ld.dt)
    else:
        Ad = np.zeros((d * m, d * m))
        Ad[m:, :-m] = np.eye((d - 1) * m)
        Bd = np.vstack([np.eye(m), np.zeros(((d - 1) * m, m))])
        Cd = np.hstack([np.zeros((m, (d - 1) * m)), np.eye(m)])
        D = control.ss(Ad, Bd, Cd, np.zeros((m, m)), Ld.dt)
    cl = control.feedback(Ld * D, np.eye(m), sign=-1)
    return float(np.max(np.abs(np.linalg.eigvals(cl.A))))


def _simulate_sampled(Ap, Bp, Cp, Kd, T, tau, seconds):
    """The continuous plant (substeps of T / 10) under the flight code's commands, held and delayed by tau
    (rounded to a substep): peak of y over the last fifth over that of the second fifth."""
    from scipy.linalg import expm

    Ak, Bk, Ck, Dk = Kd
    sub = 10
    h = T / sub
    n, m = Bp.shape
    M = expm(np.block([[Ap, Bp], [np.zeros((m, n + m))]]) * h)
    Phi, Gam = M[:n, :n], M[:n, n:]
    N = int(round(tau / h))
    x = np.random.default_rng(1).standard_normal(n) * 1e-3
    xk = np.zeros(Ak.shape[0])
    held = np.zeros(m)
    line = [np.zeros(m)] * (N + 1)
    steps = int(seconds / h)
    peaks = np.empty(steps)
    for j in range(steps):
        if j % sub == 0:
            y = Cp @ x
            held = Ck @ xk + Dk @ y
            xk = Ak @ xk + Bk @ y
        line[j % (N + 1)] = held
        v = line[(j - N) % (N + 1)]
        x = Phi @ x + Gam @ v
        peaks[j] = np.linalg.norm(Cp @ x)
    return _growth(peaks)


@pytest.mark.parametrize("axis", ["longitudinal", "lateral"])
def test_sampled_delay_margin_by_whole_samples_and_by_a_simulation(ghv, axis):
    import control

    ax = ghv["axes"][axis]
    T = 1.0 / ghv["rate_hz"]
    d = discretize.build(ghv, axis)
    Kd = discretize._controller_ss(d, True)
    Pof, _ = _of_parts(ax)
    Ld = -(control.ss(*Kd, T) * control.c2d(Pof, T, "zoh"))
    dm = ax["robustness"]["output_feedback"]["sampled"]["delay_margin_s"]
    s = dm["samples"]
    assert s * T < dm["value"] <= (s + 1) * T
    assert _whole_sample_delay_rho(Ld, s) < 1.0 < _whole_sample_delay_rho(Ld, s + 1)
    w = dm["omega_rad_s"]
    secs = 50 * 2 * math.pi / w
    Ap, Bp, Cp = Pof.A, Pof.B, Pof.C
    assert _simulate_sampled(Ap, Bp, Cp, Kd, T, 0.96 * dm["value"], secs) < 1.0 \
        < _simulate_sampled(Ap, Bp, Cp, Kd, T, 1.04 * dm["value"], secs)


# ------------------------------------------------------------------------------------------------------------
# Random tall plants, the JSON and the report

@pytest.mark.parametrize("seed,m,ell,n_p", [(3, 2, 3, 4), (11, 3, 4, 5)])
def test_disk_margins_match_python_control_on_random_tall_plants(tmp_path, seed, m, ell, n_p):
    from generator import design

    f = tmp_path / "plant.toml"
    f.write_text(design_toml(*tall_plant(np.random.default_rng(seed), n_p, m, ell)))
    dsg = design.run(f, requirements=False)
    ax = dsg["axes"]["a"]
    rb = R.axis_robustness(ax, dsg["rate_hz"], None)
    ins = [s["name"] for s in ax["signals"]["inputs"]]
    Psf, Ksf = _sf_parts(ax)
    Pof, Kof = _of_parts(ax)
    for fig, Li, Lo in ((rb["state_feedback"]["continuous"], -(Ksf * Psf), -(Psf * Ksf)),
                        (rb["output_feedback"]["continuous"], -(Kof * Pof), -(Pof * Kof))):
        assert fig["stable"]
        _check_disk(Li, fig, ins)
        _check_peaks(Li, fig)
        tau = fig["delay_margin_s"]["value"]
        if tau != "inf":
            assert _closed_with_pade(Li, 0.98 * tau) < 0.0 < _closed_with_pade(Li, 1.02 * tau)
    json.dumps(rb, allow_nan=False)


def test_mu_bound_of_two_channels_is_the_d_scaled_minimum():
    """The closed form for two channels against a brute-force search over the scaling."""
    rng = np.random.default_rng(5)
    M = rng.standard_normal((50, 2, 2)) + 1j * rng.standard_normal((50, 2, 2))
    ds = np.logspace(-4, 4, 20001)
    for k in range(50):
        brute = min(np.linalg.svd(np.array([[M[k, 0, 0], M[k, 0, 1] * d], [M[k, 1, 0] / d, M[k, 1, 1]]]),
                                  compute_uv=False)[0] for d in ds[::50])
        got = R.mu_upper(M[k:k + 1])[0]
        assert got <= brute * (1 + 1e-9)
        assert got >= np.max(np.abs(np.linalg.eigvals(M[k]))) * (1 - 1e-12)       # rho <= mu


def test_design_json_shape_and_text_report(ghv):
    from generator import report

    text = json.dumps(ghv, allow_nan=False)
    assert "NaN" not in text and "Infinity" not in text
    for ax in ghv["axes"].values():
        rb = ax["robustness"]
        for loop in ("state_feedback", "output_feedback"):
            for kind in ("continuous", "sampled"):
                fig = rb[loop][kind]
                assert set(fig) >= {"disk_loop_at_a_time", "disk_multiloop", "output", "peak_S", "peak_T",
                                    "delay_margin_s"}
                assert set(fig["disk_multiloop"]) >= {"alpha", "gm_db", "pm_deg", "omega_rad_s"}
                assert set(fig["output"]) >= {"classical", "singular_value"}
                assert set(fig["output"]["classical"]) >= {"gain_margin_db", "phase_margin_deg", "channels"}
                assert set(fig["peak_S"]) == {"value", "db", "omega_rad_s"}
                assert fig["delay_margin_s"]["channel"] == "all"
        assert "state_feedback" in ax["sampled_margins"]
    rep = report.render(ghv)
    assert rep.count("delay margin, all inputs") == 8 and rep.count("disk multiloop") == 8
    assert "sampled (400 Hz)" in rep


def test_an_unstable_sampled_loop_has_no_figures_and_says_why():
    """The Appendix lateral axis as printed: its sampled loop at 400 Hz is unstable (spectral radius 1.04)."""
    from codegen_harness import ghv_design

    fig = ghv_design()["axes"]["lateral"]["robustness"]["output_feedback"]["sampled"]
    assert fig["stable"] is False and "spectral radius 1.04" in fig["reason"]
    assert set(fig) == {"stable", "reason"}


def test_delay_tolerance_refuses_a_bad_design_file_in_one_line(tmp_path, capsys):
    from generator import delaytolerance

    bad = tmp_path / "bad.toml"
    bad.write_text("schema = 1\nvehicle = \"x\"\n[axes.a]\nprefix = 3\n")
    assert delaytolerance.main([str(bad)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "bad.toml" in err[0] and "Traceback" not in err[0]
