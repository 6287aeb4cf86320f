"""Python models of the generated step: float64, and bit-exact fixed point.

Both follow the C step of ``templates/controller_*.c.j2`` operation by operation (same order, same
decisions), using the matrices of :func:`.ir.step_matrices` (float64) or the integers of
:class:`.fixedpoint.Formats` (fixed). They are the independent answers of the back-to-back tests: the
fixed-point C must match :class:`FixedModel` bit for bit, the float32 C must stay within a stated tolerance
of :class:`FloatModel`.
"""

from __future__ import annotations

import math
import types

import numpy as np

from . import render
from .discretize import DiscreteAxis
from .ir import Step, step_matrices



# The status flags and error codes of c_runtime/crm_runtime.h (CRM_STATUS_INPUT_FAULT -> "INPUT_FAULT": 0x1;
# CRM_OK -> "OK", CRM_ERR_Y_TRIM_RANGE -> "Y_TRIM_RANGE", ...): read from the header, never copied here.
STATUS_FLAGS = {k[len("CRM_STATUS_"):]: v for k, v in render.runtime_macros("CRM_STATUS_").items()}
ERROR_CODES = {("OK" if k == "CRM_OK" else k[len("CRM_ERR_"):]): v
               for k, v in render.runtime_macros("CRM_OK", "CRM_ERR_").items()}
_flag = types.SimpleNamespace(**STATUS_FLAGS)


def __getattr__(name: str) -> int:
    """``reference.INPUT_FAULT`` and the other flags, as module attributes."""
    if name in STATUS_FLAGS:
        return STATUS_FLAGS[name]
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


class FloatModel:
    """The step in float64 (the algorithm as designed, without float32 rounding)."""

    def __init__(self, d: DiscreteAxis, st: Step | None = None):
        self.d = d
        self.st = st or step_matrices(d)
        self.init()

    def init(self) -> None:
        d = self.d
        self.xc = np.zeros(d.n + d.n_e)
        self.theta = np.zeros((d.n, d.m))
        self.u_prev = np.zeros(d.m)
        self.y_hold = np.zeros(d.ell)
        self.z_hold = np.zeros(d.n_e)
        self.y_trim = np.zeros(d.ell)
        self.u_trim = np.zeros(d.m)
        self.limited = False
        self.primed = False
        self.y_faults = np.zeros(d.ell, dtype=int)
        self.z_faults = np.zeros(d.n_e, dtype=int)

    def set_trim(self, y_trim, u_trim) -> int:
        d = self.d
        y_trim, u_trim = np.asarray(y_trim, float), np.asarray(u_trim, float)
        if not (np.all(y_trim >= d.y_min) and np.all(y_trim <= d.y_max)):
            return ERROR_CODES["Y_TRIM_RANGE"]
        if not (np.all(u_trim >= d.u_min) and np.all(u_trim <= d.u_max)):
            return ERROR_CODES["U_TRIM_RANGE"]
        self.y_trim, self.y_hold, self.u_trim = y_trim.copy(), y_trim.copy(), u_trim.copy()
        if not self.primed:
            self.u_prev = u_trim.copy()
        return ERROR_CODES["OK"]

    def reset_adaptation(self) -> None:
        self.theta[:] = 0.0

    def step(self, y, z_cmd, adapt: bool) -> tuple[np.ndarray, int]:
        d, st = self.d, self.st
        n, n_e = d.n, d.n_e
        status = 0
        if not self.primed:
            self.u_prev = self.u_trim.copy()
            self.primed = True
        valid = True
        for i, yi in enumerate(y):
            if d.y_min[i] <= yi <= d.y_max[i]:
                self.y_hold[i] = yi
            else:
                self.y_faults[i] += 1
                valid = False
        for i, zi in enumerate(z_cmd):
            if d.z_min[i] <= zi <= d.z_max[i]:
                self.z_hold[i] = zi
            else:
                self.z_faults[i] += 1
                valid = False
        if not valid:
            status |= _flag.INPUT_FAULT
        dy = self.y_hold - self.y_trim
        zc = self.z_hold.copy()
        z = st.Ez @ np.concatenate([dy, self.u_prev])
        v = np.zeros(n_e) if self.limited else zc - z
        if self.limited:
            status |= _flag.INTEGRATOR_HELD
        xm = self.xc[:n]
        ey = np.concatenate([dy, self.xc[n:]]) - st.Cy @ xm
        s = st.S1l @ ey
        g = st.TG @ xm
        xn = st.M @ np.concatenate([self.xc, zc, dy, v])
        for j in range(n_e):
            lim = d.xe_max[j]
            if abs(xn[n + j]) > lim:
                xn[n + j] = math.copysign(lim, xn[n + j])
                status |= _flag.INTEGRATOR_HELD
        if not adapt or not valid:
            status |= _flag.ADAPT_FROZEN
        elif float(s @ s) <= d.deadzone ** 2:
            status |= _flag.DEADZONE
        else:
            self.theta = self.theta - np.outer(g, s)
            sumsq = float(np.sum(self.theta ** 2))
            if sumsq > d.theta_max ** 2:
                self.theta *= d.theta_max / math.sqrt(sumsq)
                status |= _flag.PROJECTED
        self.xc = xn
        uc = st.KxT @ xn[:n] + self.theta.T @ xn[:n]
        out = np.empty(d.m)
        for j in range(d.m):
            out[j], status = _limit(self.u_trim[j] + uc[j], self.u_prev[j], d.u_min[j], d.u_max[j], d.du_max[j], status)
        self.u_prev = out.copy()
        self.limited = bool(status & (_flag.POS_LIMITED | _flag.RATE_LIMITED))
        return out, status


class FloatBatch:
    """:class:`FloatModel`'s step for a batch of independent flights at once (arrays with a leading batch
    dimension B): the same algorithm and decisions, its products grouped by operand (so equal to FloatModel to
    rounding, not bit for bit). It flies the design-time flight check (generator/flightcheck.py);
    tests/test_flight_check.py holds it to FloatModel run flight by flight."""

    def __init__(self, d: DiscreteAxis, batch: int, st: Step | None = None):
        self.d, self.B = d, batch
        st = st or step_matrices(d)
        B, n, n_e, m, ell = batch, d.n, d.n_e, d.m, d.ell
        nc = n + n_e
        # Every row that reads [dy; x_c; u_prev] as one matrix over that operand vector, once:
        # z = Ez [dy; u_prev], s = S1l ([dy; x_e] - Cy x_m), g = T Gamma x_m, and the CRM's x_c and dy terms.
        k = ell + nc + m
        Gz, Gs, Gg, Gx = (np.zeros((k, n_e)), np.zeros((k, d.m)), np.zeros((k, n)), np.zeros((k, nc)))
        Gz[:ell], Gz[ell + nc:] = st.Ez[:, :ell].T, st.Ez[:, ell:].T
        Gs[:ell] = st.S1l[:, :ell].T
        Gs[ell + n:ell + nc] = st.S1l[:, ell:].T
        Gs[ell:ell + n] = -(st.S1l @ st.Cy).T
        Gg[ell:ell + n] = st.TG.T
        M = st.M
        Gx[:ell], Gx[ell:ell + nc] = M[:, nc + n_e:nc + n_e + ell].T, M[:, :nc].T
        self._G = np.hstack([Gz, Gs, Gg, Gx])
        self._cut = np.cumsum([n_e, d.m, n])
        self._MzT, self._MvT = M[:, nc:nc + n_e].T.copy(), M[:, nc + n_e + ell:].T.copy()
        self._KxT = st.KxT.T.copy()
        self._xe_max = np.broadcast_to(d.xe_max, (B, n_e))
        self.xc = np.zeros((B, nc))
        self.theta = np.zeros((B, n, m))
        self.u_trim = np.zeros((B, m))
        self.u_prev = np.zeros((B, m))
        self.y_hold = np.zeros((B, ell))
        self.z_hold = np.zeros((B, n_e))
        self.limited = np.zeros(B, dtype=bool)

    def set_trim(self, u_trim) -> None:
        """The surfaces' trim of every flight (B x m), before the first step; y_trim is 0 (perturbations)."""
        self.u_trim = np.array(u_trim, dtype=float).reshape(self.B, self.d.m)
        self.u_prev = self.u_trim.copy()

    def step(self, y: np.ndarray, z_cmd: np.ndarray, adapt: np.ndarray,
             status: bool = True) -> tuple[np.ndarray, np.ndarray | None]:
        """One step of every flight: y (B x ell), z_cmd (B x n_e), adapt (B,) -> u (B x m) and the status word
        (B,), or None when ``status`` is false (the flight check needs no status)."""
        d, n = self.d, self.d.n
        y_ok = (y >= d.y_min) & (y <= d.y_max)
        z_ok = (z_cmd >= d.z_min) & (z_cmd <= d.z_max)
        self.y_hold = np.where(y_ok, y, self.y_hold)
        self.z_hold = np.where(z_ok, z_cmd, self.z_hold)
        valid = y_ok.all(axis=1) & z_ok.all(axis=1)
        zc, held = self.z_hold, self.limited
        w = np.concatenate([self.y_hold, self.xc, self.u_prev], axis=1) @ self._G
        c1, c2, c3 = self._cut
        z, s, g, xn = w[:, :c1], w[:, c1:c2], w[:, c2:c3], w[:, c3:]
        v = (zc - z) * ~held[:, None]
        xn += zc @ self._MzT + v @ self._MvT
        xe = xn[:, n:]
        over = np.abs(xe) > self._xe_max
        xn[:, n:] = np.where(over, np.copysign(self._xe_max, xe), xe)
        frozen = ~(adapt & valid)
        dead = ~frozen & (np.einsum("bj,bj->b", s, s) <= d.deadzone ** 2)
        upd = ~frozen & ~dead
        theta = self.theta - (g * upd[:, None])[:, :, None] * s[:, None, :]
        sumsq = np.einsum("bij,bij->b", theta, theta)
        proj = upd & (sumsq > d.theta_max ** 2)
        if proj.any():
            theta = theta * np.where(proj, d.theta_max / np.sqrt(np.where(proj, sumsq, 1.0)), 1.0)[:, None, None]
        self.theta = theta
        self.xc = xn
        xnm = xn[:, :n]
        uc = xnm @ self._KxT + np.einsum("bij,bi->bj", theta, xnm)
        out, pos, rate = _limit_batch(self.u_trim + uc, self.u_prev, d.u_min, d.u_max, d.du_max)
        self.u_prev = out
        self.limited = pos | rate
        if not status:
            return out, None
        word = (np.where(valid, 0, _flag.INPUT_FAULT) | np.where(held | over.any(axis=1), _flag.INTEGRATOR_HELD, 0)
                | np.where(frozen, _flag.ADAPT_FROZEN, 0) | np.where(dead, _flag.DEADZONE, 0)
                | np.where(proj, _flag.PROJECTED, 0) | np.where(pos, _flag.POS_LIMITED, 0)
                | np.where(rate, _flag.RATE_LIMITED, 0))
        return out, word


def _limit_batch(cmd, prev, lo, hi, du):
    """:func:`_limit` on arrays (B x m): the same decisions, element by element; (out, position limited, rate
    limited) per flight."""
    low = ~(cmd >= lo)
    high = cmd > hi
    out = np.where(low, np.where(cmd != cmd, prev, lo), np.where(high, hi, cmd))
    up, dn = out > prev + du, out < prev - du
    out = np.where(up, prev + du, np.where(dn, prev - du, out))
    out = np.where(~(out >= lo), lo, np.where(out > hi, hi, out))
    return out, (low | high).any(axis=1), (up | dn).any(axis=1)


def _limit(cmd, prev, lo, hi, du, status):
    out = cmd
    if not out >= lo:
        out = prev if out != out else lo
        status |= _flag.POS_LIMITED
    elif out > hi:
        out = hi
        status |= _flag.POS_LIMITED
    if out > prev + du:
        out = prev + du
        status |= _flag.RATE_LIMITED
    elif out < prev - du:
        out = prev - du
        status |= _flag.RATE_LIMITED
    if not out >= lo:
        out = lo
    elif out > hi:
        out = hi
    return out, status


# ------------------------------------------------------------------------------------------------------------
# Bit-exact fixed point

_I64 = 2 ** 63


def _chk64(x: int) -> int:
    if not -_I64 <= x < _I64:
        raise OverflowError(f"int64 overflow in the fixed-point step ({x}): the C code would be undefined")
    return x


def sat32(x: int) -> int:
    return max(-2 ** 31, min(2 ** 31 - 1, x))


def rshift_rnd64(acc: int, s: int) -> int:
    return sat32(_chk64(acc + (1 << (s - 1))) >> s)


def isqrt_ceil(x: int) -> int:
    r = math.isqrt(x)
    return r if r * r == x else r + 1


def limit_q(cmd: int, prev: int, lo: int, hi: int, du: int, status: int) -> tuple[int, int]:
    out = cmd
    if out < lo:
        out = lo
        status |= _flag.POS_LIMITED
    elif out > hi:
        out = hi
        status |= _flag.POS_LIMITED
    if out > prev + du:
        out = sat32(prev + du)
        status |= _flag.RATE_LIMITED
    elif out < prev - du:
        out = sat32(prev - du)
        status |= _flag.RATE_LIMITED
    return out, status


def to_raw(x: float, frac: int) -> int:
    """A design-unit value as a raw int32 of the given format (round to nearest, saturate)."""
    return sat32(int(round(x * 2.0 ** frac)))


class FixedModel:
    """The fixed-point step in Python integers, operation for operation as templates/controller_fixed.c.j2."""

    def __init__(self, d: DiscreteAxis, fm):
        self.d, self.fm = d, fm
        self.init()

    def init(self) -> None:
        d = self.d
        self.xc = [0] * (self.fm.state_entries + d.n_e)     # [z; x_e]: z has more than n entries where a pair is lifted
        self.theta = [[0] * d.m for _ in range(d.n)]
        self.u_prev = [0] * d.m
        self.y_hold = [0] * d.ell
        self.z_hold = [0] * d.n_e
        self.y_trim = [0] * d.ell
        self.u_trim = [0] * d.m
        self.limited = False
        self.primed = False
        self.y_faults = [0] * d.ell
        self.z_faults = [0] * d.n_e

    def set_trim(self, y_trim, u_trim) -> int:
        I = self.fm.ints
        if any(not I["y_lo"][i] <= v <= I["y_hi"][i] for i, v in enumerate(y_trim)):
            return ERROR_CODES["Y_TRIM_RANGE"]
        if any(not I["u_lo"][i] <= v <= I["u_hi"][i] for i, v in enumerate(u_trim)):
            return ERROR_CODES["U_TRIM_RANGE"]
        self.y_trim, self.y_hold, self.u_trim = list(y_trim), list(y_trim), list(u_trim)
        if not self.primed:
            self.u_prev = list(u_trim)
        return ERROR_CODES["OK"]

    def reset_adaptation(self) -> None:
        self.theta = [[0] * self.d.m for _ in range(self.d.n)]

    @staticmethod
    def _row(r, vec: dict) -> int:
        acc = 0
        for c, (name, i) in r.terms:
            acc = _chk64(acc + c * vec[name][i])
        if r.fine:
            fine = 0
            for c, (name, i) in r.fine:
                fine = _chk64(fine + c * vec[name][i])
            acc = _chk64(acc + (fine >> r.fine_shift))
        return rshift_rnd64(acc, r.shift)

    def step(self, y, z_cmd, adapt: bool) -> tuple[list[int], int]:
        d, fm, I = self.d, self.fm, self.fm.ints
        n, n_e, m = d.n, d.n_e, d.m
        status = 0
        if not self.primed:
            self.u_prev = list(self.u_trim)
            self.primed = True
        valid = True
        for i, v in enumerate(y):
            if I["y_lo"][i] <= v <= I["y_hi"][i]:
                self.y_hold[i] = int(v)
            else:
                self.y_faults[i] += 1
                valid = False
        for i, v in enumerate(z_cmd):
            if I["z_lo"][i] <= v <= I["z_hi"][i]:
                self.z_hold[i] = int(v)
            else:
                self.z_faults[i] += 1
                valid = False
        if not valid:
            status |= _flag.INPUT_FAULT
        vec = {"dy": [sat32(a - b) for a, b in zip(self.y_hold, self.y_trim)], "zc": list(self.z_hold),
               "u_prev": self.u_prev, "xc": self.xc}
        if self.limited:
            status |= _flag.INTEGRATOR_HELD
            vec["v"] = [0] * n_e
        else:
            vec["v"] = [self._row(r, vec) for r in fm.rows["v"]]
        vec["ey"] = [self._row(r, vec) for r in fm.rows["ey"]]
        s = [self._row(r, vec) for r in fm.rows["s"]]
        g = [self._row(r, vec) for r in fm.rows["g"]]
        xn = [self._row(r, vec) for r in fm.rows["xn"]]
        nz = fm.state_entries
        for j in range(n_e):
            lim = I["xe_max"][j]
            if abs(xn[nz + j]) > lim:
                xn[nz + j] = lim if xn[nz + j] > 0 else -lim
                status |= _flag.INTEGRATOR_HELD
        if not adapt or not valid:
            status |= _flag.ADAPT_FROZEN
        elif sum(x * x for x in s) <= I["deadzone_sq"][0]:
            status |= _flag.DEADZONE
        else:
            tmax = I["theta_max"][0]
            sumsq = 0
            for i in range(n):
                for j in range(m):
                    t = sat32(self.theta[i][j] - rshift_rnd64(g[i] * s[j], fm.theta_shift[i]))
                    t = max(-tmax, min(tmax, t))
                    self.theta[i][j] = t
                    sumsq = _chk64(sumsq + t * t)
            if sumsq > I["theta_max_sq"][0]:
                r = isqrt_ceil(sumsq)
                factor = (tmax << 31) // r
                for i in range(n):
                    for j in range(m):
                        t = self.theta[i][j]
                        mag = (abs(t) * factor) >> 31
                        self.theta[i][j] = -mag if t < 0 else mag
                status |= _flag.PROJECTED
        self.xc = xn
        vec["xn"] = xn
        # x_m = T z when the state is in modal coordinates (rows "xo"), else the state itself
        xo = [self._row(r, vec) for r in fm.rows["xo"]] if fm.rows["xo"] else xn
        out = []
        for j, r in enumerate(fm.rows["u"]):
            acc = 0
            for c, (name, i) in r.terms:
                acc = _chk64(acc + c * vec[name][i])
            for i in range(n):
                acc = _chk64(acc + ((self.theta[i][j] * xo[i]) >> fm.u_theta_shift[j][i]))
            uc = rshift_rnd64(acc, r.shift)
            u, status = limit_q(sat32(self.u_trim[j] + uc), self.u_prev[j], I["u_lo"][j], I["u_hi"][j], I["du"][j],
                                status)
            out.append(u)
        self.u_prev = list(out)
        self.limited = bool(status & (_flag.POS_LIMITED | _flag.RATE_LIMITED))
        return out, status


# ------------------------------------------------------------------------------------------------------------
# Scenario and quantisation effect

def closed_loop_sequence(d: DiscreteAxis, model, steps: int, z_step: float, noise: float, seed: int,
                         adapt: bool = True, commands: list | None = None):
    """A scenario: ``model`` flies the design plant (ZOH at the flight-code rate) through a step of z_cmd of
    size z_step at 10 % of the run, with white measurement noise of std ``noise`` (design units).

    Returns (Y, Z, A): measurements consistent with the plant, to replay into other models or the C step;
    the model's commands are appended to ``commands`` when it is given.
    """
    from .discretize import zoh

    rng = np.random.default_rng(seed)
    Phi, Gam = zoh(d.Ap, d.Bp, d.T)
    x = np.zeros(d.n_p)
    model.init()
    Y = np.zeros((steps, d.ell))
    Z = np.zeros((steps, d.n_e))
    Z[steps // 10:, :] = z_step
    A = np.full(steps, adapt)
    for k in range(steps):
        Y[k] = np.clip(d.Cp @ x + noise * rng.standard_normal(d.ell), d.y_min, d.y_max)
        u, _ = model.step(Y[k], Z[k], A[k])
        if commands is not None:
            commands.append(u)
        x = Phi @ x + Gam @ np.asarray(u, dtype=float)
    return Y, Z, A


# The share of the command response that the quantisation may take: at most this for a z_cmd step of
# QUANTISATION_STEP of the command range (codegen warns with the number where an axis exceeds it).
QUANTISATION_SHARE = 0.01
QUANTISATION_STEP = 0.10


def quantisation_effect(d: DiscreteAxis, numeric: str, formats=None, steps: int = 800, st: Step | None = None) -> dict:
    """Largest command difference between the float64 model and the back-end's quantised model
    (``Backend.quantised_model``; ``formats``: the back-end's analysis of the axis) on a fixed scenario (design
    plant, z_cmd step of 5 % of its range, adaptation on, seed 0), and under ``step`` the same for a step of
    QUANTISATION_STEP of the range (its share of the command is held to QUANTISATION_SHARE).

    float32: the float64 model with float32-rounded coefficients (the coefficient effect; float32
    arithmetic is measured against it in the back-to-back tests). fixed: the bit-exact fixed-point model.
    """
    out = _quantisation_run(d, numeric, formats, steps, st, 0.05)
    out["step"] = _quantisation_run(d, numeric, formats, steps, st, QUANTISATION_STEP)
    return out


def quantisation_share(q: dict) -> float | None:
    """The share of the command response the quantisation takes in ``q["step"]`` (None: not measured)."""
    s = (q or {}).get("step") or {}
    if s.get("max_command_deg") in (None, 0.0) or s.get("max_command_difference_deg") is None:
        return None
    return s["max_command_difference_deg"] / s["max_command_deg"]


def _quantisation_run(d: DiscreteAxis, numeric: str, formats, steps: int, st: Step | None, share: float) -> dict:
    z_step = share * float(np.min(d.z_max - d.z_min))
    U0: list = []                           # the float64 model's commands on its own flight
    st = st or step_matrices(d)
    Y, Z, A = closed_loop_sequence(d, FloatModel(d, st), steps, z_step, 0.0, 0, commands=U0)
    from . import backends

    q, conv, scale = backends.get(numeric).quantised_model(d, formats, st)
    du = 0.0
    umax = 0.0
    for k in range(steps):
        u0 = np.asarray(U0[k], dtype=float)
        y, z = conv(Y[k], Z[k])
        u1, _ = q.step(y, z, A[k])
        du = max(du, float(np.max(np.abs(np.asarray(u1, dtype=float) * scale - u0))))
        umax = max(umax, float(np.max(np.abs(u0))))
    return {"scenario": f"design plant, z_cmd step {z_step:g}, {steps} steps, adaptation on",
            "max_command_difference_deg": du, "max_command_deg": umax}
