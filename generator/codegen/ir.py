"""The intermediate representation of one axis: every number computed, every name chosen, as data.

:func:`build_ir` turns a :class:`~.discretize.DiscreteAxis` (and the back-end's analysis of it, for the fixed
back-end its :class:`~.fixedpoint.Formats`) into plain dicts, lists, numbers and names in a fixed order. It holds no C:
a linear row is its list of (coefficient, operand) terms, an operand is a (vector, index) reference, a limit
is a number, a fixed-point row carries its accumulator shift. :mod:`.emit_c` prints C from it; the templates
place what the emit stage printed. The same data (after pruning of negligible coefficients, and for float32
after rounding of the coefficients) feeds the Python reference models in :mod:`.reference`, so C and model run
the same algorithm.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .discretize import DiscreteAxis

PRUNE_ABS = 1e-30          # coefficients below this are exact zeros for the flight code (|c x| < 1e-24)

# The vectors a row's operand can name: the step's locals and the controller state it reads.
OPERANDS = ("dy", "zc", "u_prev", "xc", "v", "ey", "xn", "xo")

Ref = tuple[str, int]      # an operand: (vector of OPERANDS, index)


@dataclass(frozen=True)
class Step:
    """The matrices of one step, as the flight code uses them (float64, pruned). Rows name the outputs.

    * ``Ez`` (n_e x (ell + m)): z = Ez [dy; u_prev]
    * ``Cy`` (p x n): y_m = Cy x_m; e_y = [dy; x_e] - y_m
    * ``S1l`` (m x p): s = diag(sgn Lambda) S1 e_y
    * ``TG`` (n x n): g = T Gamma x_m
    * ``M`` ((n + n_e) x (n + n_e + n_e + ell + n_e)): x_c+ = M [x_c; z_cmd; dy; v]
    * ``KxT`` (m x n): u = (KxT + Theta^T) x_m
    """

    Ez: np.ndarray
    Cy: np.ndarray
    S1l: np.ndarray
    TG: np.ndarray
    M: np.ndarray
    KxT: np.ndarray


@dataclass(frozen=True)
class FloatRow:
    """A float32 row: out = sum_k c_k x_k over ``terms`` (c_k a float32 value, nonzero, in operand order), or
    out = minuend - sum_k c_k x_k when ``minuend`` is given (the output error e_y = [dy; x_e] - C x_m)."""

    terms: tuple[tuple[float, Ref], ...]
    minuend: Ref | None = None


def theta_norm_rel_err(count: int) -> float:
    """The relative error that the float32 P_get_theta_norm promises (crm_norm_f over ``count`` entries):
    count + 3 float32 rounding errors (the sum of squares, the reciprocal root, the product)."""
    return (count + 3) * 2.0 ** -23


def _prune(A: np.ndarray) -> np.ndarray:
    B = np.array(A, dtype=float)
    B[np.abs(B) < PRUNE_ABS] = 0.0
    return B


def step_matrices(d: DiscreteAxis) -> Step:
    return Step(Ez=_prune(np.hstack([d.E, d.Dz])), Cy=_prune(d.C), S1l=_prune(d.lambda_sign[:, None] * d.S1),
                TG=_prune(d.T * d.gamma), M=_prune(np.hstack([d.Ad, d.Bd])), KxT=_prune(d.Kx.T))


def float32_coefficients(st: Step) -> Step:
    """The step matrices rounded to float32, as the float32 back-end stores them."""
    return Step(**{k: getattr(st, k).astype(np.float32).astype(float) for k in ("Ez", "Cy", "S1l", "TG", "M", "KxT")})


def mac_count(st: Step, d: DiscreteAxis) -> dict:
    """Multiply-accumulates of one step: dense (as the algorithm is written) and nonzero (as emitted)."""
    n, m = d.n, d.m
    mats = [st.Ez, st.Cy, st.S1l, st.TG, st.M, st.KxT]
    dense = sum(A.size for A in mats) + 3 * n * m        # + Theta^T x_m, Theta update, ||Theta||^2
    nonzero = sum(int(np.count_nonzero(A)) for A in mats) + 3 * n * m
    return {"dense": int(dense), "nonzero": int(nonzero)}


def f32(x: float) -> float:
    """x rounded to the nearest float32, as a Python float (inf beyond float32's range: the emit stage refuses it)."""
    with np.errstate(over="ignore"):
        return float(np.float32(x))


def _refs(vec: str, count: int, start: int = 0) -> list[Ref]:
    return [(vec, start + i) for i in range(count)]


def float_row(coefs: np.ndarray, refs: list[Ref], minuend: Ref | None = None, rnd=f32) -> FloatRow:
    """The row sum_j coefs[j] refs[j] over the coefficients that are nonzero once rounded by ``rnd`` (float32 by
    default), in operand order."""
    terms = tuple((rnd(c), ref) for c, ref in zip(coefs, refs) if rnd(c) != 0.0)
    return FloatRow(terms=terms, minuend=minuend)


def float_fields(d: DiscreteAxis, st: Step, rnd=f32) -> dict:
    """The IR fields of a floating-point back-end (the design's realization): the limits and the rows of the
    step, every number rounded by ``rnd`` as the back-end stores it (float32: :func:`f32`; ``float``: as is)."""
    n, n_e, m, ell = d.n, d.n_e, d.m, d.ell
    p = ell + n_e
    ir: dict = {"realization": "design", "xm_transform": None, "xm_lift": None}
    ir["y_checks"] = [{"i": i, "lo": rnd(d.y_min[i]), "hi": rnd(d.y_max[i])} for i in range(ell)]
    ir["z_checks"] = [{"i": i, "lo": rnd(d.z_min[i]), "hi": rnd(d.z_max[i])} for i in range(n_e)]
    ir["u_limits"] = [{"i": i, "lo": rnd(d.u_min[i]), "hi": rnd(d.u_max[i]), "du": rnd(d.du_max[i])}
                      for i in range(m)]
    ir["xe_clamp"] = [{"i": n + j, "lim": rnd(d.xe_max[j])} for j in range(n_e)]
    ir["theta_max"] = rnd(d.theta_max)
    ir["theta_max_sq"] = rnd(d.theta_max ** 2)
    ir["deadzone_sq"] = rnd(d.deadzone ** 2)
    xm = _refs("xc", n)
    row = lambda coefs, refs, minuend=None: float_row(coefs, refs, minuend, rnd)  # noqa: E731
    ir["z_rows"] = [row(st.Ez[i], _refs("dy", ell) + _refs("u_prev", m)) for i in range(n_e)]
    yfull = _refs("dy", ell) + _refs("xc", n_e, start=n)
    ir["ey_rows"] = [row(st.Cy[i], xm, minuend=yfull[i]) for i in range(p)]
    ir["s_rows"] = [row(st.S1l[j], _refs("ey", p)) for j in range(m)]
    ir["g_rows"] = [row(st.TG[i], xm) for i in range(n)]
    w = _refs("xc", n + n_e) + _refs("zc", n_e) + _refs("dy", ell) + _refs("v", n_e)
    ir["crm_rows"] = [row(st.M[i], w) for i in range(n + n_e)]
    ir["u_rows"] = [row(st.KxT[j], _refs("xn", n)) for j in range(m)]
    return ir


def _sig_list(signals: list[dict], keys: tuple[str, ...]) -> list[dict]:
    return [{k: s.get(k) for k in ("name", "unit") + keys} for s in signals]


def _floats(v) -> list[float]:
    return [float(x) for x in v]


def build_ir(design: dict, d: DiscreteAxis, backend, sha256: str, version: str, analysis=None,
             st: Step | None = None) -> dict:
    """The IR of one axis for one back-end (a name or a :class:`~.backends.Backend`; ``analysis``: its analysis
    of the axis, if it has one); ``st``: its step_matrices, if at hand."""
    from . import backends

    backend = backends.get(backend) if isinstance(backend, str) else backend
    st = st or step_matrices(d)
    ax = design["axes"][d.name]
    sig = ax["signals"]
    n, n_e, m, ell = d.n, d.n_e, d.m, d.ell
    p = ell + n_e
    prefix = d.prefix
    gamma = np.asarray(d.gamma, dtype=float)
    ir: dict = {
        "prefix": prefix,
        "PREFIX": prefix.upper(),
        "axis": d.name,
        "vehicle": design["vehicle"],
        "design_file": design["design_file"],
        "sha256": sha256,
        "version": version,
        "numeric": backend.name,
        "rate_hz": 1.0 / d.T,
        "period_us": int(round(d.T * 1e6)),
        "dims": {"NY": ell, "NZ": n_e, "NU": m, "NX": n,
                 "NC": backend.state_entries(d, analysis) + n_e, "NP": p,
                 "NTHETA": n * m},
        "signals": {
            "y": _sig_list(sig["outputs"], ("min", "max")),
            "z": _sig_list(sig["regulated"], ("cmd_min", "cmd_max")),
            "u": _sig_list(sig["inputs"], ("min", "max", "rate_max")),
            "x": [{"name": s["name"], "unit": s["unit"]} for s in sig["states"]] +
                 [{"name": f"xe_{s['name']}", "unit": f"{s['unit']}*s"} for s in sig["regulated"]],
        },
        "macs": mac_count(st, d),
        "theta_index": [[i, j] for i in range(n) for j in range(m)],
        "settings": {
            "theta_max": float(d.theta_max),
            "deadzone": float(d.deadzone),
            # Gamma's diagonal when it is diagonal, else None (a full matrix: the design object holds it).
            "gamma_diag": _floats(np.diag(gamma)) if np.count_nonzero(gamma - np.diag(np.diag(gamma))) == 0
            else None,
            "xe_max": _floats(d.xe_max),
            "lambda_sign": _floats(d.lambda_sign),
        },
    }
    ir.update(backend.ir_fields(d, st, analysis))
    ir["api"] = api_fields(d, sig, backend, analysis)
    return ir


def api_fields(d: DiscreteAxis, sig: dict, backend, analysis=None) -> dict:
    """What the generated header documents per API signal: name, unit, declared range, the rate limit of each
    surface, and what the back-end adds (the fixed back-end: raw int32 range and Q format)."""
    def entry(s: dict, lo: float, hi: float, vec: str, i: int, key: str) -> dict:
        e = {"name": s["name"], "unit": s["unit"], "min": float(lo), "max": float(hi)}
        e.update(backend.api_signal(d, analysis, s, vec, i, key))
        return e

    y = [entry(s, d.y_min[i], d.y_max[i], "y", i, "y") for i, s in enumerate(sig["outputs"])]
    z = [entry(s, d.z_min[i], d.z_max[i], "zc", i, "z") for i, s in enumerate(sig["regulated"])]
    u = []
    for i, s in enumerate(sig["inputs"]):
        e = entry(s, d.u_min[i], d.u_max[i], "u", i, "u")
        e["rate"] = float(s["rate_max"])
        e.update(backend.api_rate(analysis, i))
        u.append(e)
    out: dict = {"y": y, "z": z, "u": u}
    out["norm_rel_err"] = theta_norm_rel_err(d.n * d.m)
    out.update(backend.api_extra(analysis))
    return out
