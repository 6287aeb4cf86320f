"""Linear-system facts the synthesis needs: augmentation, ranks, transmission zeros, assumption checks.

Tolerances are scaled to the data (``tol = max(shape) * eps * ||M||`` as in numpy's ``matrix_rank``, with a
looser "near" threshold for warnings) so a plant given in other units gets the same verdicts.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import scipy.linalg as sla

from .errors import AssumptionError
from .model import Axis

AB08ND_TOL = 1e-12
NEAR_RANK_REL = 1e-6       # a singular value below this (relative) is "nearly rank deficient"
NEAR_ZERO_ABS = 0.1        # a transmission zero within this distance of the imaginary axis is "near"
NEAR_ZERO_REL = 1e-8       # pencil rank margin below which a square-subsystem zero is a "near" zero of the tall plant
PBH_MIN_REL = 1e-10        # a PBH rank margin at or below this (relative) is a lost mode (Assumption 2a, 2b)

#: The pass criterion of each assumption check, as a reader of a report sees it (the value is in the check).
CRITERIA = {
    "assumption_1d_rank": "rank [[Ap, Bp], [-Cpz, Dpz]] = n_p + n_e (numpy matrix_rank tolerance)",
    "assumption_2a_controllable": f"min PBH rank margin of (A, B), relative > {PBH_MIN_REL:g}",
    "assumption_2b_observable": f"min PBH rank margin of (A, C), relative > {PBH_MIN_REL:g}",
    "assumption_2c_rank_B": "rank B = m",
    "assumption_2c_rank_C": "rank C = p",
    "assumption_2c_rank_CB": "rank C B = m",
    "assumption_2d_zeros_stable": "largest real part of a transmission zero < 0, 1/s",
    "assumption_2f_tall": "p - m > 0 (more outputs than inputs)",
    "transmission_zeros_unconfirmed_stable": "zeros found by one method only (value: count) all have Re < 0",
}


@dataclass(frozen=True)
class Augmented:
    """The integral-augmented system of eqs. (3)-(4): x = [x_p; x_e], y = [y_p; x_e]."""

    A: np.ndarray
    B: np.ndarray
    C: np.ndarray
    Bcmd: np.ndarray


def augment(ax: Axis) -> Augmented:
    """Integral augmentation, eqs. (3)-(4), with the erratum B_cmd = [0_{n_p x n_e}; I]."""
    n_p, n_e, ell = ax.n_p, ax.n_e, ax.ell
    A = np.block([[ax.Ap, np.zeros((n_p, n_e))], [-ax.Cpz, np.zeros((n_e, n_e))]])
    B = np.vstack([ax.Bp, -ax.Dpz])
    C = np.block([[ax.Cp, np.zeros((ell, n_e))], [np.zeros((n_e, n_p)), np.eye(n_e)]])
    Bcmd = np.vstack([np.zeros((n_p, n_e)), np.eye(n_e)])
    return Augmented(A=A, B=B, C=C, Bcmd=Bcmd)


def rank_and_margin(M: np.ndarray) -> tuple[int, float]:
    """Numerical rank and the relative size of the smallest singular value kept (sigma_r / sigma_1)."""
    s = np.linalg.svd(M, compute_uv=False)
    if s.size == 0 or s[0] == 0.0:
        return 0, 0.0
    r = int(np.sum(s > max(M.shape) * np.finfo(float).eps * s[0]))
    return r, float(s[r - 1] / s[0]) if r else 0.0


def pbh_uncontrollable(A: np.ndarray, B: np.ndarray) -> tuple[float, float]:
    """Smallest relative PBH rank margin over the eigenvalues of A: min_i sigma_n([A - l_i I, B]) / scale.

    Returns (margin, eigenvalue at which it occurs). Better conditioned than the Kalman matrix for n ~ 10.
    """
    n = A.shape[0]
    scale = max(np.linalg.norm(A, 2), np.linalg.norm(B, 2), 1e-300)
    worst, where = np.inf, 0.0
    for lam in np.linalg.eigvals(A):
        s = np.linalg.svd(np.hstack([A - lam * np.eye(n), B]), compute_uv=False)
        if s[n - 1] / scale < worst:
            worst, where = float(s[n - 1] / scale), lam
    return worst, where


def transmission_zeros(A: np.ndarray, B: np.ndarray, C: np.ndarray, D: np.ndarray | None = None) -> np.ndarray:
    """Finite transmission (invariant) zeros of (A, B, C, D) from the Rosenbrock system pencil.

    SLICOT's AB08ND (through slycot) reduces the pencil [[A - sI, B], [C, D]] by orthogonal transformations to a
    regular pencil (Af - s Bf) of the same finite zeros (Emami-Naeini and Van Dooren, 1982); the zeros are its
    generalised eigenvalues. Cross-checked by ``zeros_by_minors``.

    Returns
    -------
    ndarray of complex, sorted, rad/s
    """
    from slycot import ab08nd

    n, m = B.shape
    p = C.shape[0]
    D = np.zeros((p, m)) if D is None else D
    # Rank decisions: SLICOT's default tolerance misses exact zeros of some random plants; 1e-12 (a reciprocal
    # condition number) finds them and is still far below the near-zeros of the lateral GHV data (1e-10).
    out = ab08nd(n, m, p, np.array(A, dtype=float), np.array(B, dtype=float), np.array(C, dtype=float),
                 np.array(D, dtype=float), equil="S", tol=AB08ND_TOL)
    nu = out[0]
    if nu == 0:
        return np.zeros(0, dtype=complex)
    w = sla.eigvals(out[8][:nu, :nu], out[9][:nu, :nu])
    return np.sort_complex(w[np.isfinite(w)].astype(complex))


def pencil_margin(A, B, C, D, z) -> float:
    """sigma_min of the system pencil at z relative to its norm: 0 at an exact transmission zero."""
    n, m = B.shape
    P = np.block([[A - z * np.eye(n), B], [C, D]])
    s = np.linalg.svd(P, compute_uv=False)
    return float(s[min(P.shape) - 1] / max(s[0], 1e-300))


def _square_subsystems(A: np.ndarray, B: np.ndarray, C: np.ndarray, D: np.ndarray):
    """Each square subsystem of m of the p outputs: (its output rows, the generalised eigenvalues of its
    Rosenbrock pencil [[A, B], [C_r, D_r]] - s [[I, 0], [0, 0]])."""
    from itertools import combinations

    n, m = B.shape
    Nsq = np.block([[np.eye(n), np.zeros((n, m))], [np.zeros((m, n + m))]])
    for rows in combinations(range(C.shape[0]), m):
        r = list(rows)
        yield r, sla.eigvals(np.block([[A, B], [C[r], D[r]]]), Nsq)


def zeros_by_minors(A: np.ndarray, B: np.ndarray, C: np.ndarray, D: np.ndarray | None = None) -> np.ndarray:
    """Second method: zeros of a tall system as the zeros of each square subsystem of m outputs that are
    common to all of them (a zero of the tall system is a zero of every square subsystem).
    """
    m = B.shape[1]
    D = np.zeros((C.shape[0], m)) if D is None else D
    common: list[complex] | None = None
    for r, w in _square_subsystems(A, B, C, D):
        # A square subsystem whose pencil is singular (normal rank < n + m, e.g. an output and its integral)
        # has every s as a "zero": it says nothing and is skipped.
        if any(pencil_margin(A, B, C[r], D[r], s0) < 1e-10 for s0 in (0.3711 + 1.2917j, -2.113 + 0.517j)):
            continue
        w = w[np.isfinite(w) & (np.abs(w) < 1e8 * max(1.0, float(np.linalg.norm(A, 2))))]
        if common is None:
            common = list(w)
        else:
            common = [z for z in common if np.min(np.abs(w - z), initial=np.inf) <= 1e-6 * max(1.0, abs(z))]
    return np.sort_complex(np.array(common or [], dtype=complex))


@dataclass
class AssumptionReport:
    checks: dict[str, dict] = field(default_factory=dict)
    warnings: list[str] = field(default_factory=list)
    zeros: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=complex))


def _fmt_complex(z: complex) -> str:
    return f"{z.real:+.5g}" if abs(z.imag) < 1e-12 else f"{z.real:+.5g}{z.imag:+.5g}j"


def check_assumptions(ax: Axis, aug: Augmented) -> AssumptionReport:
    """Check Assumption 2 a-f (and 1D's rank condition) and return the numbers, raising on a violation.

    Raises
    ------
    AssumptionError
        Naming the assumption and the number that broke it.
    """
    A, B, C = aug.A, aug.B, aug.C
    n, m = B.shape
    p = C.shape[0]
    rep = AssumptionReport()

    # 2f: tall. The design-file loader refuses a square or wide system (model.py, naming the key); the number
    # is reported with the others.
    rep.checks["assumption_2f_tall"] = {"value": p - m, "ok": p > m}

    # 1D rank condition on the plant (first: without it the augmentation loses controllability, Remark 1):
    # rank [[Ap, Bp], [-Cpz, Dpz]] = n_p + n_e.
    R1d = np.block([[ax.Ap, ax.Bp], [-ax.Cpz, ax.Dpz]])
    r, rel = rank_and_margin(R1d)
    rep.checks["assumption_1d_rank"] = {"value": r, "ok": r == ax.n_p + ax.n_e}
    if r < ax.n_p + ax.n_e:
        raise AssumptionError(f"Assumption 1D: rank [[Ap, Bp], [-Cpz, Dpz]] = {r} < n_p + n_e = "
                              f"{ax.n_p + ax.n_e}")
    if rel < NEAR_RANK_REL:
        rep.warnings.append(f"Assumption 1D: [[Ap, Bp], [-Cpz, Dpz]] nearly rank deficient: ratio {rel:.3g}")

    # 2a, 2b: controllability and observability, by the PBH test (relative rank margin).
    c_margin, c_at = pbh_uncontrollable(A, B)
    o_margin, o_at = pbh_uncontrollable(A.T, C.T)
    rep.checks["assumption_2a_controllable"] = {"value": c_margin, "ok": c_margin > PBH_MIN_REL}
    rep.checks["assumption_2b_observable"] = {"value": o_margin, "ok": o_margin > PBH_MIN_REL}
    if c_margin <= PBH_MIN_REL:
        raise AssumptionError(f"Assumption 2a: (A, B) is not controllable: mode {_fmt_complex(c_at)} has PBH "
                              f"rank margin {c_margin:.3g}")
    if o_margin <= PBH_MIN_REL:
        raise AssumptionError(f"Assumption 2b: (A, C) is not observable: mode {_fmt_complex(o_at)} has PBH "
                              f"rank margin {o_margin:.3g}")
    for label, marg, at in (("controllable", c_margin, c_at), ("observable", o_margin, o_at)):
        if marg < NEAR_RANK_REL:
            rep.warnings.append(f"Assumption 2{'a' if label == 'controllable' else 'b'}: nearly un{label}: "
                                f"mode {_fmt_complex(at)} has PBH rank margin {marg:.3g}")

    # 2c: B, C and CB full rank.
    for name, M, full in (("B", B, m), ("C", C, p), ("CB", C @ B, m)):
        r, rel = rank_and_margin(M)
        rep.checks[f"assumption_2c_rank_{name}"] = {"value": r, "ok": r == full}
        if r < full:
            raise AssumptionError(f"Assumption 2c: {name} is rank deficient: rank {r} < {full} "
                                  f"(smallest singular value ratio {np.linalg.svd(M, compute_uv=False)[-1]:.3g})")
        if rel < NEAR_RANK_REL:
            rep.warnings.append(f"Assumption 2c: {name} is nearly rank deficient: sigma_min/sigma_max = {rel:.3g}")

    # 2d: finite transmission zeros strictly stable. A zero counts when both methods find it; a candidate of
    # only one method is reported (it is a zero of a slightly different plant, or a numerical artefact).
    z1 = transmission_zeros(A, B, C)
    z2 = zeros_by_minors(A, B, C)
    def _in(z, zs):
        return zs.size > 0 and float(np.min(np.abs(zs - z))) <= 1e-6 * max(1.0, abs(z))
    zeros = np.array([z for z in z1 if _in(z, z2)], dtype=complex)
    unconfirmed = [z for z in z1 if not _in(z, z2)] + [z for z in z2 if not _in(z, z1)]
    # Candidates of one method only are not counted as zeros, but an unstable one would still be a concern.
    rep.checks["transmission_zeros_unconfirmed_stable"] = {
        "value": len(unconfirmed), "ok": all(z.real < 0.0 for z in unconfirmed)}
    for z in unconfirmed:
        rep.warnings.append(f"transmission zeros: candidate {_fmt_complex(z)} found by one method only "
                            f"(pencil rank margin {pencil_margin(A, B, C, np.zeros((p, m)), z):.3g}); not counted")
    rep.zeros = zeros
    worst = max((z.real for z in zeros), default=-np.inf)
    rep.checks["assumption_2d_zeros_stable"] = {"value": None if not np.isfinite(worst) else float(worst),
                                                "ok": bool(worst < 0.0)}
    if worst >= 0.0:
        bad = max(zeros, key=lambda z: z.real)
        raise AssumptionError(f"Assumption 2d: transmission zero at {_fmt_complex(bad)} is not strictly stable")
    for z in zeros:
        if z.real > -NEAR_ZERO_ABS:
            rep.warnings.append(f"Assumption 2d: transmission zero at {_fmt_complex(z)} is close to the imaginary axis")

    # Near-zeros: a square subsystem zero that is almost common to all (e.g. the lateral -0.0726).
    near = _near_zeros(A, B, C, np.concatenate([zeros, np.array(unconfirmed, dtype=complex)]))
    for z, dist in near:
        rep.warnings.append(f"near transmission zero at {_fmt_complex(z)}: pencil rank margin {dist:.3g} "
                            "(exact under a small change of the data)")
    return rep


def _near_zeros(A, B, C, exact: np.ndarray) -> list[tuple[complex, float]]:
    """Candidates from square subsystems where the tall pencil almost loses rank (relative margin < NEAR_ZERO_REL)."""
    m = B.shape[1]
    p = C.shape[0]
    seen: list[tuple[complex, float]] = []
    for _, w in _square_subsystems(A, B, C, np.zeros((p, m))):
        for z in w:
            if not np.isfinite(z) or abs(z) > 1e6:
                continue
            if exact.size and np.min(np.abs(exact - z)) < 1e-6 * max(1.0, abs(z)):
                continue
            s = pencil_margin(A, B, C, np.zeros((p, m)), z)
            if s < NEAR_ZERO_REL and not any(abs(z - w) < 1e-3 * max(1.0, abs(z)) for w, _ in seen):
                seen.append((complex(z), float(s)))
    return seen
