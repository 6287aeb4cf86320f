"""What the verification and the tests share to check a generated axis: the axis compiled as a CPython
extension (cffi), the input sequences that exercise it, a run of the compiled step beside a reference model, and
the frequency-response check against the continuous compensator built from the design object alone.

Used by verify/mutation.py (the kill matrix), bench/ and tests/ (through tests/codegen_harness.py); it needs
cffi and a C compiler, the ``sil`` extra's.
"""

from __future__ import annotations

import hashlib
import importlib.util
import sys
from pathlib import Path

import numpy as np

from generator import cdecl
from generator.codegen import backends, reference
from generator.codegen.render import runtime_sources

# The host driver of one generated axis (input records on stdin): verify/step_driver.c.
STEP_DRIVER = Path(__file__).with_name("step_driver.c")


class Compiled:
    """A generated axis compiled as a CPython extension (cffi API mode: struct layouts checked by cffi)."""

    def __init__(self, gendir: Path, ir: dict, extra_cflags: tuple[str, ...] = ()):
        import cffi

        self.ir = ir
        self.prefix = p = ir["prefix"]
        backend = backends.get(ir["numeric"])
        self.real = backend.printer.scalar          # the C type of the API's signals
        self.integer = backend.integer
        src = [gendir / f"{p}.c"] + [gendir / f for f in runtime_sources(ir["numeric"])]
        tag = hashlib.sha256(b"".join(f.read_bytes() for f in src) + " ".join(extra_cflags).encode()).hexdigest()[:12]
        modname = f"_cg_{p}_{tag}"
        ffi = cffi.FFI()
        ffi.cdef(cdecl.cdef(gendir / f"{p}.h"))   # the generated header as the compiler reads it
        self.const = cdecl.macros(gendir / f"{p}.h", ("CRM_", f"{p.upper()}_"))   # its integer macros
        ffi.set_source(modname, f'#include "{p}.h"', sources=[str(s) for s in src], include_dirs=[str(gendir)],
                       extra_compile_args=["-std=c99", "-O2", *extra_cflags])
        build = gendir / "_cffi"
        build.mkdir(exist_ok=True)
        path = ffi.compile(tmpdir=str(build), verbose=False)
        spec = importlib.util.spec_from_file_location(modname, path)
        mod = importlib.util.module_from_spec(spec)
        spec.loader.exec_module(mod)
        sys.modules[modname] = mod
        self.ffi, self.lib = mod.ffi, mod.lib
        self.fn = lambda name: getattr(self.lib, f"{p}_{name}")
        self.ctl = self.ffi.new(f"{p}_t *")
        self.inp = self.ffi.new(f"{p}_in_t *")
        self.out = self.ffi.new(f"{p}_out_t *")
        self.init()

    def init(self) -> None:
        self.fn("init")(self.ctl)

    def set_trim(self, y_trim, u_trim) -> int:
        yt = self.ffi.new(f"{self.real}[]", [self._conv(v) for v in y_trim])
        ut = self.ffi.new(f"{self.real}[]", [self._conv(v) for v in u_trim])
        return int(self.fn("set_trim")(self.ctl, yt, ut))

    def _conv(self, v):
        return int(v) if self.integer else float(v)

    def step(self, y, z_cmd, adapt) -> tuple[np.ndarray, int]:
        for i, v in enumerate(y):
            self.inp.y[i] = self._conv(v)
        for i, v in enumerate(z_cmd):
            self.inp.z_cmd[i] = self._conv(v)
        self.inp.adapt = 1 if adapt else 0
        self.fn("step")(self.ctl, self.inp, self.out)
        nu = self.ir["dims"]["NU"]
        return np.array([self.out.u[j] for j in range(nu)]), int(self.out.status)

    def theta(self) -> np.ndarray:
        d = self.ir["dims"]
        return np.array([[self.ctl.theta[i][j] for j in range(d["NU"])] for i in range(d["NX"])])

    def xc(self) -> np.ndarray:
        return np.array([self.ctl.xc[i] for i in range(self.ir["dims"]["NC"])])


def sequences(d, steps: int, seed: int, kind: str = "random", amplitude: float = 0.05):
    """Input sequences (y, z_cmd, adapt) per step, in design units, of one of these kinds:

    * ``random``: band-limited random y (``amplitude`` of the half range) and z_cmd, adaptation on;
    * ``saturating``: large commands and measurements that drive the surfaces onto position and rate limits;
    * ``faults``: random sequences with NaN, Inf and out-of-range values injected and adapt toggled.
    """
    rng = np.random.default_rng(seed)
    ell, n_e = d.ell, d.n_e

    def smooth(count, lo, hi, frac):
        # Two cascaded first-order lags (time constants 50 and 20 samples), unit-variance scaled: smooth
        # enough that the controller's large high-frequency gain does not keep the surfaces rate-limited.
        x = np.zeros((steps, count))
        s1 = np.zeros(count)
        s2 = np.zeros(count)
        for k in range(steps):
            s1 = 0.98 * s1 + 0.2 * rng.standard_normal(count)
            s2 = 0.95 * s2 + 0.05 * s1
            x[k] = s2 * 3.0
        mid, half = (hi + lo) / 2.0, (hi - lo) / 2.0
        return mid + frac * half * np.tanh(x / 3.0)

    if kind == "random":
        Y = smooth(ell, d.y_min, d.y_max, amplitude)
        Z = smooth(n_e, d.z_min, d.z_max, min(0.3, 6.0 * amplitude))
        A = np.ones(steps, dtype=bool)
    elif kind == "saturating":
        Y = smooth(ell, d.y_min, d.y_max, 0.9)
        Z = np.where((np.arange(steps) // 200 % 2 == 0)[:, None], d.z_max, d.z_min) * np.ones((1, n_e))
        A = np.ones(steps, dtype=bool)
    elif kind == "faults":
        Y = smooth(ell, d.y_min, d.y_max, amplitude)
        Z = smooth(n_e, d.z_min, d.z_max, min(0.3, 6.0 * amplitude))
        A = (np.arange(steps) // 150) % 3 != 2
        bad = [np.nan, np.inf, -np.inf, 10.0 * d.y_max[0] + 1.0]
        for k in rng.choice(steps, size=steps // 25, replace=False):
            i = rng.integers(ell)
            Y[k, i] = bad[rng.integers(len(bad))]
        for k in rng.choice(steps, size=steps // 50, replace=False):
            Z[k, rng.integers(n_e)] = bad[rng.integers(len(bad))] if rng.random() < 0.5 else 2.0 * d.z_max[0] + 1.0
    else:
        raise ValueError(kind)
    return Y, Z, A


def design_with(design: dict, axis: str, **adaptive) -> dict:
    """A deep copy of a design object with some adaptive settings replaced (e.g. a small theta_max)."""
    import copy

    out = copy.deepcopy(design)
    out["axes"][axis]["adaptive"].update(adaptive)
    return out


def run_pair(c: "Compiled", model, Y, Z, A, to_c=None):
    """Run a sequence through the compiled step and a reference model; returns (Uc, Sc, Um, Sm, theta_c, theta_m)."""
    c.init()
    model.init()
    Uc, Sc, Um, Sm = [], [], [], []
    for k in range(len(A)):
        y, z = (Y[k], Z[k]) if to_c is None else to_c(Y[k], Z[k])
        u1, s1 = c.step(y, z, A[k])
        u2, s2 = model.step(y, z, A[k])
        Uc.append(u1)
        Sc.append(s1)
        Um.append(np.asarray(u2, dtype=float))
        Sm.append(s2)
    return np.array(Uc), np.array(Sc), np.array(Um), np.array(Sm), c.theta(), np.asarray(model.theta, dtype=float)


def continuous_compensator(ax: dict):
    """From the design object alone (independent of generator/codegen/discretize.py), with python-control: the
    flight code's linear part as a continuous system u = Kx^T x_m, inputs [z_cmd; dy]; the CRM of eq. (5)
    driven by the output error, and the integral error v = z_cmd - z with z = E dy (E = C_pz C_p^+)."""
    import control

    A, B, C, Bcmd, Kx, L = (np.array(ax[k], dtype=float) for k in ("A", "B", "C", "Bcmd", "Kx", "L"))
    n, n_e, ell = A.shape[0], len(ax["signals"]["regulated"]), len(ax["signals"]["outputs"])
    E = np.array(ax["Cpz"]) @ np.linalg.pinv(C[:ell, : n - n_e])
    Ak = np.block([[A + B @ Kx.T + L @ C, -L[:, ell:]], [np.zeros((n_e, n + n_e))]])
    Bk = np.block([[Bcmd, -L[:, :ell]], [np.eye(n_e), -E]])
    Ck = np.hstack([Kx.T, np.zeros((Kx.shape[1], n_e))])
    return control.ss(Ak, Bk, Ck, np.zeros((Kx.shape[1], n_e + ell)))


FREQ_W = (0.1, 1.0, 5.0, 20.0, 60.0)


def step_frequency_response_error(c: "Compiled", r, ax: dict) -> float:
    """Largest error of the compiled step's frequency response (adaptation off) against the continuous
    compensator, relative to the tolerance: <= 1 passes.

    Impulse responses of each input channel are z-transformed on |z| = e^(sigma T) (float32 sigma = 0.5 1/s, so
    the integrator's response converges; fixed point sigma = 5 1/s: its slow pole rounds a decaying state back
    onto itself below 0.5 / (1 - pole) LSB, the dead band of a fixed-point recursion, whose frozen residual
    would dominate a longer sum) and compared at s = sigma + j w. A ZOH on the inputs plus the command from
    x_m[k+1] gives Gd = Gc (1 + O(s T / 2)): the tolerance is 0.6 |s| T, up to w = 60 rad/s (5 % of Nyquist).
    Each impulse starts large (the fixed-point dead band, up to 0.5 / (1 - 0.99985) LSB on the lateral axis, is
    then small beside the response) and is halved until no limiter acts (the step must stay linear). An entry of Gc below 1e-6 of its
    column's largest is compared in absolute terms against that largest. Fixed point: plus the proven rounding
    bound of x_m carried to u (see below).
    """
    d = r.discrete
    fixed = backends.get(r.ir["numeric"]).integer
    H, amps, comp, sigma, N = _impulse_responses(c, r, ax)
    T = d.T
    # Fixed point: the x_m of the step differs from the exact recursion by at most the range analysis' proven
    # rounding bound (manifest xm_err), so u by at most du = |Kx^T| xm_err per step, whose z-transform on
    # |z| = e^(sigma T) is at most du / (1 - e^(-sigma T)); divided by the impulse's amplitude it adds to the
    # tolerance. float32: no such term, its rounding is not counted here (verify/independent.py's frequency check
    # holds it to a derived bound); and 0.6 |s| T is a sampling tolerance, not a bound: the exact ZOH in float64
    # exceeds it on some random plants (tests/test_codegen_fixed_realization.py).
    du = np.abs(np.array(ax["Kx"], dtype=float)).T @ np.array(r.formats.xm_err) if fixed else np.zeros(d.m)
    wsum = 1.0 / (1.0 - np.exp(-sigma * T))
    worst = 0.0
    for w in FREQ_W:
        s = sigma + 1j * w
        zk = np.exp(-s * T * np.arange(N))
        Gc = np.atleast_2d(comp(s))
        for ch, h in enumerate(H):
            Gd = zk @ h
            ref = np.abs(Gc[:, ch])
            allowed = 0.6 * abs(s) * T * np.maximum(ref, 1e-6 * float(np.max(ref))) + du * wsum / amps[ch]
            worst = max(worst, float(np.max(np.abs(Gd - Gc[:, ch]) / allowed)))
    return worst


def step_gain_phase_error(c: "Compiled", r, ax: dict, significant: float = 1e-2,
                          freqs: tuple[float, ...] = FREQ_W) -> tuple[float, float]:
    """The compiled step's largest gain error (relative) and phase error (deg) against the continuous
    compensator, over ``freqs`` and every input/output pair whose |Gc| is at least ``significant`` of its column's
    largest: the impulse responses of :func:`step_frequency_response_error` (adaptation off), z-transformed on
    |z| = e^(sigma T) and compared at s = sigma + j w. The sampling itself (ZOH, the command from x_m[k+1])
    accounts for about |s| T / 2 of it (0.04 at 60 rad/s and 400 Hz); the rest is the back-end's."""
    d = r.discrete
    H, amps, comp, sigma, N = _impulse_responses(c, r, ax)
    gain, phase = 0.0, 0.0
    for w in freqs:
        s = sigma + 1j * w
        zk = np.exp(-s * d.T * np.arange(N))
        Gc = np.atleast_2d(comp(s))
        for ch, h in enumerate(H):
            Gd = zk @ h
            ref = np.abs(Gc[:, ch])
            for i in np.flatnonzero(ref >= significant * float(np.max(ref))):
                ratio = Gd[i] / Gc[i, ch]
                gain = max(gain, abs(abs(ratio) - 1.0))
                phase = max(phase, abs(float(np.degrees(np.angle(ratio)))))
    return gain, phase


def _impulse_responses(c: "Compiled", r, ax: dict):
    """The compiled step's impulse response per input channel (adaptation off, each impulse halved until no
    limiter acts), with the impulses' amplitudes, the continuous compensator, sigma and the length N (see
    :func:`step_frequency_response_error`)."""
    d = r.discrete
    fixed = backends.get(r.ir["numeric"]).integer
    if fixed:
        fy, fz, fu = (r.formats.frac[k][0] for k in ("y", "zc", "u"))
        scale_in, scale_u = {"y": 2.0 ** fy, "z": 2.0 ** fz}, 2.0 ** -fu
    else:
        scale_in, scale_u = {"y": 1.0, "z": 1.0}, 1.0
    comp = continuous_compensator(ax)
    T, sigma = d.T, (5.0 if fixed else 0.5)
    N = int(np.ceil(40.0 / (sigma * T)))
    n_e = d.n_e
    u_trim = np.zeros(d.m)
    H, amps = [], []
    for ch in range(n_e + d.ell):
        a = 0.05 if ch < n_e else 0.2       # as large as the limits allow (see below): above the dead band
        for _ in range(24):
            c.init()
            h = np.zeros((N, d.m))
            linear = True
            for k in range(N):
                z = [(a if (k == 0 and ch == j) else 0.0) * scale_in["z"] for j in range(n_e)]
                y = [(a if (k == 0 and ch == n_e + i) else 0.0) * scale_in["y"] for i in range(d.ell)]
                if fixed:
                    z, y = [round(v) for v in z], [round(v) for v in y]
                u, status = c.step(y, z, False)
                if status & (reference.POS_LIMITED | reference.RATE_LIMITED | reference.INTEGRATOR_HELD):
                    linear = False
                    break
                h[k] = (u * scale_u - u_trim) / a
            if linear:
                break
            a /= 2.0
        else:
            raise AssertionError(f"channel {ch}: the step limits even a tiny impulse")
        H.append(h)
        amps.append(a)
    return H, amps, comp, sigma, N
