"""Synthesis: the LQR baseline and the nine-step S1 / L procedure of Section IV-B.

Conventions follow the paper: A_m = A + B Kx^T (so Kx = -K_lqr^T), the CRM is
x_m' = A_m x_m + B_cmd z_cmd + L (y_m - y), and the error model (14) is made SPR with P B = (S1 C)^T.
"""

from __future__ import annotations

import time
import warnings
from dataclasses import dataclass, field

import clarabel  # noqa: F401  (imported here so that cvxpy's first solve does not pay for it)
import cvxpy as cp
import numpy as np
import scipy.linalg as sla

from .errors import AssumptionError, SynthesisError
from .linsys import Augmented
from .model import Axis


def lqr(A: np.ndarray, B: np.ndarray, Q: np.ndarray, R: np.ndarray) -> np.ndarray:
    """Continuous LQR gain K (u = -K x) from the stabilising solution of the CARE.

    Raises
    ------
    SynthesisError
        If the Riccati equation has no stabilising solution (e.g. (A, Q) has unobservable modes on the
        imaginary axis).
    """
    try:
        X = sla.solve_continuous_are(A, B, Q, R)
    except (np.linalg.LinAlgError, ValueError) as exc:
        raise SynthesisError(f"LQR: no stabilising Riccati solution ({exc})") from None
    K = np.linalg.solve(R, B.T @ X)
    if np.max(np.linalg.eigvals(A - B @ K).real) >= 0.0:
        raise SynthesisError("LQR: the Riccati solution does not stabilise A - B K "
                             "(check that (A, Q^1/2) has no unobservable modes on the imaginary axis)")
    return K


def kalman_gain(A: np.ndarray, B: np.ndarray, C: np.ndarray, q: float, w0: float) -> np.ndarray:
    """Loop-transfer-recovery Kalman gain in the CRM's sign convention (L(y_m - y)): L_KF = -P C^T.

    Process noise W = w0 I + q^2 B B^T, measurement noise V = I.
    """
    n = A.shape[0]
    W = w0 * np.eye(n) + q * q * (B @ B.T)
    Pf = sla.solve_continuous_are(A.T, C.T, W, np.eye(C.shape[0]))
    return -(Pf @ C.T)


@dataclass
class Steps:
    """What steps 1 to 8 give: S1, U and A32 of step 3, Q and Q_eps of (43), X of (33) and P of (22); whether
    Remark 4's X22 chose U."""

    S1: np.ndarray
    U: np.ndarray
    A32: np.ndarray
    Q: np.ndarray
    Q_eps: np.ndarray
    X: np.ndarray
    P: np.ndarray
    remark4: bool


@dataclass
class CrmDesign(Steps):
    """What the nine steps produce for the design (named as in the paper): the steps' results and the LQR gain,
    L of step 9 and its LMI's report; the intermediate quantities of the steps (Bperp, M, G, H, J, K, N2, F, Xi,
    N) stay local to the synthesis."""

    Kx: np.ndarray
    L: np.ndarray
    L_target: np.ndarray | None
    lmi_margin: float          # delta of the strict LMI (18): lambda_max(...) <= -delta
    solver: dict = field(default_factory=dict)
    timing_s: dict = field(default_factory=dict)
    warnings: list[str] = field(default_factory=list)


def _full_col_rank(M: np.ndarray) -> bool:
    if M.shape[1] == 0:
        return True
    s = np.linalg.svd(M, compute_uv=False)
    if s.size < M.shape[1] or s[0] == 0.0:
        return False
    return bool(s[M.shape[1] - 1] > 1e-8 * s[0] and s[M.shape[1] - 1] > 1e-12)


def _stabilise_reduced(G: np.ndarray, H: np.ndarray, weight: float) -> np.ndarray:
    """Step 3: U such that A32 = G + U H is Hurwitz, as an LQR on the dual pair (G^T, H^T).

    Only the part of the state space that (G^T, H^T) controls is moved; its uncontrollable modes are the
    transmission zeros (Section IV-A) and must already be stable.
    """
    k = G.shape[0]
    if k == 0:                      # n = p: the whole state is measured, there is no A32 to stabilise
        return np.zeros((0, H.shape[0]))
    if H.size == 0 or np.linalg.norm(H) <= 1e-14 * max(1.0, float(np.linalg.norm(G))):
        U = np.zeros((k, H.shape[0]))
    else:
        # Scale the input so the Riccati equation is well posed even for a tiny H (lateral as printed). The
        # CARE has a stabilising solution exactly when (G^T, H^T) is stabilisable, i.e. when the uncontrollable
        # modes (the transmission zeros) are stable.
        Bd = H.T
        bscale = max(np.linalg.norm(Bd, 2), 1e-300)
        try:
            Kd = lqr(G.T, Bd / bscale, np.eye(k), weight * np.eye(Bd.shape[1])) / bscale
        except SynthesisError:
            Kd = np.zeros((Bd.shape[1], k))
        U = -Kd.T                                     # U^T = -K in the dual problem
    A32 = G + U @ H
    worst = np.max(np.linalg.eigvals(A32).real)
    if worst >= 0.0:
        raise AssumptionError(f"Assumption 2d: A32 = G + U H keeps an eigenvalue at {worst:+.5g} that no U can "
                              "move (a transmission zero that is not strictly stable)")
    return U


def synthesise(ax: Axis, aug: Augmented) -> CrmDesign:
    """Run the LQR design and the nine steps of Section IV-B, then solve LMI (18) for L.

    Raises
    ------
    AssumptionError, SynthesisError
    """
    A, B, C = aug.A, aug.B, aug.C
    timing: dict[str, float] = {}
    notes: list[str] = []

    t0 = time.perf_counter()
    K_lqr = lqr(A, B, ax.lqr_Q, ax.lqr_R)
    Kx = -K_lqr.T
    timing["lqr"] = time.perf_counter() - t0

    t0 = time.perf_counter()
    st = _nine_steps(ax, A, B, C)
    timing["nine_steps"] = time.perf_counter() - t0

    t0 = time.perf_counter()
    L, delta, solver, L_target = _observer_gain(ax, A, B, C, Kx, st.P, st.Q, notes)
    timing["lmi"] = time.perf_counter() - t0
    return CrmDesign(**vars(st), Kx=Kx, L=L, L_target=L_target, lmi_margin=delta, solver=solver, timing_s=timing,
                     warnings=notes)


def _nine_steps(ax: Axis, A: np.ndarray, B: np.ndarray, C: np.ndarray) -> Steps:
    """Steps 1 to 8 of Section IV-B: S1, the annihilators, U (step 3, or Remark 4's X22), K and N2, F, N, X22
    and X, and P."""
    n, m = B.shape
    p = C.shape[0]
    # Step 1: S1 as the left inverse of CB, eq. (17).
    CB = C @ B
    S1 = np.linalg.solve(CB.T @ CB, CB.T)
    Cs = S1 @ C
    # Step 2: annihilators, orthonormal: B^T Bperp = 0, C Cperp = 0.
    Bperp = sla.null_space(B.T)
    Cperp = sla.null_space(C)
    M = Cperp
    # Step 3: G, H, J of (39), (41), (42); U with A32 = G + U H Hurwitz.
    T = Bperp.T @ Cperp
    Tp = np.linalg.pinv(T)
    J = T @ Tp
    BAC = Bperp.T @ A @ Cperp
    G = Tp @ BAC
    H = (np.eye(n - m) - J) @ BAC
    Q = 2.0 * ax.omega * np.linalg.norm(Cs, 2) * np.eye(n)          # eq. (43)
    Q_eps = ax.q_eps_factor * Q
    MQM = M.T @ Q_eps @ M
    remark4 = ax.X22 is not None
    if remark4:
        if not _full_col_rank(H):
            s = np.linalg.svd(H, compute_uv=False) if H.size else np.zeros(0)
            raise AssumptionError(
                f"Remark 4: tuning.X22 was given but H does not have full column rank "
                f"(singular values {', '.join(f'{v:.3g}' for v in s) or 'none'}); use X22 = \"eq34\"")
        X22 = np.array(ax.X22)
        # A32* solving A32*^T X22 + X22 A32* = -M^T Q_eps M: the symmetric choice -X22^-1 M^T Q_eps M / 2.
        A32_star = -0.5 * np.linalg.solve(X22, MQM)
        U = (A32_star - G) @ np.linalg.pinv(H)                         # eq. (44)
    else:
        U = _stabilise_reduced(G, H, ax.u_weight)
    A32 = G + U @ H                                                     # eq. (40)
    # Step 4: K of (38) and N2 of (35).
    K = Tp + U @ (np.eye(n - m) - J)
    N2 = K @ Bperp.T
    # Step 5: F in null(N2), orthonormal, orthogonal to range(B), so that Xi = [B F M] is invertible.
    nullN2 = sla.null_space(N2)
    Qb, _ = np.linalg.qr(B)
    proj = nullN2 - Qb @ (Qb.T @ nullN2)
    Uf = np.linalg.svd(proj, full_matrices=False)[0]
    F = Uf[:, : p - m]
    Xi = np.hstack([B, F, M])
    if np.linalg.cond(Xi) > 1e12:
        raise SynthesisError(f"step 5: Xi = [B F M] is singular to working precision (cond {np.linalg.cond(Xi):.3g})")
    # Step 6: N = N0 Xi^-1 (last n - m rows of Xi^-1), M = Cperp.
    Xi_inv = np.linalg.inv(Xi)
    N = Xi_inv[m:, :]
    # Step 7: X22 from (34) unless chosen by Remark 4; X = blkdiag(X11, X22) of (33).
    if not remark4 and n == p:
        X22 = np.zeros((0, 0))
    elif not remark4:
        X22 = sla.solve_continuous_lyapunov(A32.T, -MQM)
        X22 = 0.5 * (X22 + X22.T)
    if X22.size and np.min(np.linalg.eigvalsh(X22)) <= 0.0:
        raise SynthesisError("step 7: X22 from (34) is not positive definite")
    X = sla.block_diag(np.array(ax.X11), X22)
    # Step 8: P of (22).
    P = Cs.T @ np.linalg.solve((Cs @ B).T, Cs) + N.T @ X @ N
    P = 0.5 * (P + P.T)
    return Steps(S1=S1, U=U, A32=A32, Q=Q, Q_eps=Q_eps, X=X, P=P, remark4=remark4)


def _observer_gain(ax: Axis, A: np.ndarray, B: np.ndarray, C: np.ndarray, Kx: np.ndarray, P: np.ndarray,
                   Q: np.ndarray, notes: list[str]) -> tuple[np.ndarray, float, dict, np.ndarray | None]:
    """Step 9: L from LMI (18), towards the Kalman target when tuning.L asks for one, with Remark 5 enforced;
    (L, the LMI's margin, the solver's report, the target used). What it had to do is added to ``notes``."""
    L_target = None
    if ax.L_objective == "kalman":
        try:
            L_target = kalman_gain(A, B, C, ax.kalman_q, ax.kalman_w0)
        except (np.linalg.LinAlgError, ValueError) as exc:
            raise SynthesisError(f"tuning.L: Kalman target has no stabilising Riccati solution ({exc})") from None
    L, delta, solver = solve_lmi_18(A, C, P, Q, L_target)
    # Remark 5: the CRM A + L C + B Kx^T must be Hurwitz. It is not implied by (18); when the first L misses
    # it, it is enforced by the sufficient condition He(P (A_m + L C)) < 0, also an LMI in L for this P.
    Am = A + B @ Kx.T
    if np.max(np.linalg.eigvals(Am + L @ C).real) >= 0.0:
        try:
            L2, delta2, solver2 = solve_lmi_18(A, C, P, Q, L_target, Am=Am)
        except SynthesisError as exc:
            notes.append(f"Remark 5: A + LC + B Kx^T is not Hurwitz, and the added LMI He(P(A_m + LC)) < 0 "
                         f"is not feasible ({exc})")
        else:
            notes.append("Remark 5: the first L left A + LC + B Kx^T unstable; enforced by the added LMI "
                         "He(P (A_m + L C)) < 0")
            L, delta, solver = L2, delta2, solver2
    if np.max(np.linalg.eigvals(Am + L @ C).real) >= 0.0 and L_target is not None:
        # Last resort: move the Kalman target (its weight q by decades); report the q used.
        for factor in (10.0, 0.1, 100.0, 0.01):
            q2 = ax.kalman_q * factor
            try:
                Lt2 = kalman_gain(A, B, C, q2, ax.kalman_w0)
                L2, delta2, solver2 = solve_lmi_18(A, C, P, Q, Lt2)
            except (SynthesisError, np.linalg.LinAlgError, ValueError):
                continue
            if np.max(np.linalg.eigvals(Am + L2 @ C).real) < 0.0:
                notes.append(f"Remark 5: met with the Kalman target at q = {q2:g} instead of tuning.L.kalman_q = "
                             f"{ax.kalman_q:g}")
                L, delta, solver, L_target = L2, delta2, solver2, Lt2
                break
    return L, delta, solver, L_target


def solve_lmi_18(A: np.ndarray, C: np.ndarray, P: np.ndarray, Q: np.ndarray,
                 L_target: np.ndarray | None, Am: np.ndarray | None = None) -> tuple[np.ndarray, float, dict]:
    """Solve (A + L C)^T P + P (A + L C) + Q < 0 for L with cvxpy and Clarabel.

    The LMI is solved after the congruence T = P^-1/2, in which it reads
    He(P^1/2 A P^-1/2 + W C P^-1/2) + P^-1/2 Q P^-1/2 < 0 with W = P^1/2 L. This removes P's conditioning
    (1e12 for the lateral Appendix design) from the solver's tolerances: in the original coordinates terms of
    size ||P|| ||A|| have to cancel to within ||Q||, which is beyond double precision there. Strictness is a
    margin of 1e-6 ||P^-1/2 Q P^-1/2|| in the scaled problem. With a target, ||L - L_target||_F / ||L_target||_F is
    minimised; without, a plain feasibility problem (zero objective) is solved. With ``Am``, the extra
    constraint He(P (Am + L C)) < 0 (a sufficient condition for Remark 5) is added.

    Returns
    -------
    L, delta (minus the largest eigenvalue of the unscaled left-hand side), solver info.
    """
    n, p = A.shape[0], C.shape[0]
    w, V = np.linalg.eigh(P)
    if w.min() <= 0.0:
        raise SynthesisError(f"LMI (18): P is not positive definite (smallest eigenvalue {w.min():.3g})")
    Pih = (V * w ** -0.5) @ V.T          # P^-1/2
    Ph = (V * w ** 0.5) @ V.T            # P^1/2
    As = Ph @ A @ Pih
    Cs = C @ Pih
    Qs = Pih @ Q @ Pih
    Qs = 0.5 * (Qs + Qs.T)
    # Normalise the scaled LMI (dividing by sc changes nothing but the solver's numerics).
    sc = max(float(np.linalg.norm(As, 2)), float(np.linalg.norm(Qs, 2)), 1e-300)
    As, Qs = As / sc, Qs / sc
    qn = float(np.linalg.norm(Qs, 2))
    failures = []
    # The strictness margin starts at 1e-6 ||Qs||; if Clarabel fails or returns a point that does not satisfy
    # the strict LMI when checked in double precision, the margin is raised (a smaller feasible set, further
    # from the boundary), then SCS is tried, then the objective is dropped. Every point is verified.
    attempts = [("CLARABEL", 1e-6, L_target), ("CLARABEL", 1e-4, L_target), ("CLARABEL", 1e-3, L_target),
                ("SCS", 1e-4, L_target), ("CLARABEL", 1e-4, None), ("SCS", 1e-4, None)]
    seen = set()
    for solver, rel, target in attempts:
        if (solver, rel, target is None) in seen:
            continue
        seen.add((solver, rel, target is None))
        eps = rel * qn
        Wvar = cp.Variable((n, p))          # W / sc
        Y = As + Wvar @ Cs
        lhs = Y + Y.T + Qs
        constraints = [0.5 * (lhs + lhs.T) << -eps * np.eye(n)]
        if Am is not None:
            Y5 = Ph @ Am @ Pih / sc + Wvar @ Cs
            constraints.append(0.5 * (Y5 + Y5.T) << -eps * np.eye(n))
        if target is not None:
            norm_t = max(float(np.linalg.norm(target)), 1e-12)
            objective = cp.Minimize(cp.norm(sc * (Pih @ Wvar) - target, "fro") / norm_t)
        else:
            objective = cp.Minimize(0)
        prob = cp.Problem(objective, constraints)
        tag = f"{solver} margin {rel:g}{'' if target is not None else ' feasibility'}"
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            try:
                prob.solve(solver=solver)
            except cp.error.SolverError as exc:
                failures.append(f"{tag}: {str(exc).split('.')[0]}")
                continue
        if prob.status not in ("optimal", "optimal_inaccurate") or Wvar.value is None:
            failures.append(f"{tag}: {prob.status}")
            continue
        Wv = Wvar.value
        Ms = As + Wv @ Cs
        lam_s = float(np.max(np.linalg.eigvalsh(Ms + Ms.T + Qs)))
        if lam_s >= 0.0:
            failures.append(f"{tag}: point outside the strict LMI (lambda_max {lam_s:.3g})")
            continue
        L = sc * (Pih @ Wv)
        Acl = A + L @ C
        lam = float(np.max(np.linalg.eigvalsh(Acl.T @ P + P @ Acl + Q)))
        info = {"name": solver, "status": prob.status, "objective": float(prob.value),
                "strictness_margin_rel": rel, "objective_used": "target" if target is not None else "feasibility",
                "retries": failures,
                "iterations": int(prob.solver_stats.num_iters or 0) if prob.solver_stats else 0,
                "solve_time_s": float(prob.solver_stats.solve_time or 0.0) if prob.solver_stats else 0.0}
        return L, -lam, info
    raise SynthesisError(f"LMI (18): no strictly feasible L found with cond(P) = {w.max() / w.min():.3g} ("
                         + "; ".join(failures) + ")")
