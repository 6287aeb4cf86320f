"""The design certificate: each item a number and a verdict (Section IV-A, Lemma 1, Remark 5).

Items and their pass criteria (thresholds relative to the data where a ratio is meaningful):

================================  =====================================================================
P_positive_definite               lambda_min(P) / lambda_max(P) > 0 (P symmetric by construction)
PB_minus_S1C_T                    ||P B - (S1 C)^T||_2 / (||P||_2 ||B||_2) < 1e-10 (eq. (16))
lmi18_lambda_max                  lambda_max((A+LC)^T P + P (A+LC) + Q) < 0 (eq. (18))
lmi18_lambda_max_scaled           the same after the congruence P^-1/2 (what the solver saw) < 0
spr_A_LC_hurwitz                  max Re eig(A + L C) < 0
spr_frequency_min_eig             min over the sweep of lambda_min(G(jw) + G(jw)^H) > 0, G = S1 C (sI-A-LC)^-1 B
spr_high_frequency                lambda_min(-(S1 C (A+LC) B + (.)^T)) > 0: w^2 He G(jw) stays positive as w -> inf
remark5_crm_hurwitz               max Re eig(A + L C + B Kx^T) < 0
cond_P                            cond(P) < 1e10 (beyond, the LMI certificate is not meaningful in double)
================================  =====================================================================

Figures reported beside them, without a pass criterion: norm_L = ||L||_2 and fastest_crm_mode_rad_s =
max |eig(A + B Kx^T + L C)| (the CRM's fastest mode; codegen discretises the CRM exactly, so any is sampled
correctly, and checks the sampled closed loop instead).
"""

from __future__ import annotations

import numpy as np

from .margins import Loop

COND_P_MAX = 1e10
PB_REL_TOL = 1e-10

#: The pass criterion of each item, as a reader of a report sees it (the table above, one line each).
CRITERIA = {
    "P_positive_definite": "lambda_min(P) / lambda_max(P) > 0",
    "PB_minus_S1C_T": f"||P B - (S1 C)^T|| / (||P|| ||B||) < {PB_REL_TOL:g} (eq. 16)",
    "lmi18_lambda_max": "lambda_max((A+LC)^T P + P (A+LC) + Q) < 0 (eq. 18)",
    "lmi18_lambda_max_scaled": "the same after the congruence P^-1/2 < 0",
    "spr_A_LC_hurwitz": "max Re eig(A + L C) < 0, 1/s",
    "spr_frequency_min_eig": "min_w lambda_min(G + G^H) / ||G|| > 0, G = S1 C (jwI - A - LC)^-1 B",
    "spr_high_frequency": "lambda_min(-(S1 C (A+LC) B + (.)^T)) > 0",
    "remark5_crm_hurwitz": "max Re eig(A + L C + B Kx^T) < 0, 1/s (Remark 5)",
    "cond_P": f"cond(P) < {COND_P_MAX:g}",
    # from the design's requirements (generator/design.py, verify_axis), where they are set to fail:
    "flight_check": "no flight of the design-time flight check fails (generator/flightcheck.py); value: failed",
    "margin_requirement": "loop-at-a-time margins at each surface, continuous and sampled, at least the "
                          "requirement (MIL-F-9490D 6 dB, 45 deg by default); value: the smallest gain margin, dB",
}


def _item(value: float | None, ok: bool) -> dict:
    return {"value": None if value is None else float(value), "ok": bool(ok)}


def certify(A: np.ndarray, B: np.ndarray, C: np.ndarray, Kx: np.ndarray, S1: np.ndarray, L: np.ndarray,
            P: np.ndarray, Q: np.ndarray, w_grid: np.ndarray | None = None) -> tuple[dict[str, dict], dict]:
    """Compute every certificate item and the reported figures: ({name: {"value": float, "ok": bool}},
    {name: float})."""
    checks: dict[str, dict] = {}
    eigP = np.linalg.eigvalsh(P)
    checks["P_positive_definite"] = _item(eigP[0] / eigP[-1], eigP[0] > 0.0)
    PB = P @ B
    # Relative to ||P|| ||B||: P = Cs^T (Cs B)^-T Cs + N^T X N meets (16) only to rounding in N B = 0, whose size
    # grows with ||N^T X N|| ~ ||P||, not with ||P B||.
    rel = np.linalg.norm(PB - (S1 @ C).T, 2) / max(float(np.linalg.norm(P, 2) * np.linalg.norm(B, 2)), 1e-300)
    checks["PB_minus_S1C_T"] = _item(rel, rel < PB_REL_TOL)
    Acl = A + L @ C
    M = Acl.T @ P + P @ Acl + Q
    lam = float(np.max(np.linalg.eigvalsh(0.5 * (M + M.T))))
    checks["lmi18_lambda_max"] = _item(lam, lam < 0.0)
    if eigP[0] > 0.0:
        w, V = np.linalg.eigh(P)
        T = (V * w ** -0.5) @ V.T
        Ms = T @ M @ T
        lam_s = float(np.max(np.linalg.eigvalsh(0.5 * (Ms + Ms.T))))
        checks["lmi18_lambda_max_scaled"] = _item(lam_s, lam_s < 0.0)
    ev = np.linalg.eigvals(Acl)
    checks["spr_A_LC_hurwitz"] = _item(float(np.max(ev.real)), np.max(ev.real) < 0.0)
    # Frequency-domain SPR test of (A+LC, B, S1 C) on a sweep that covers the slowest and fastest modes.
    Cs = S1 @ C
    if w_grid is None:
        lo = max(1e-4, 0.01 * float(np.min(np.abs(ev))))
        hi = 100.0 * float(np.max(np.abs(ev)))
        w_grid = np.logspace(np.log10(lo), np.log10(hi), 1500)
    G = Loop(Acl, B, Cs).freq(w_grid)
    He = G + np.conj(np.transpose(G, (0, 2, 1)))
    min_eig = np.linalg.eigvalsh(He)[:, 0]
    # Relative to the size of G at that frequency, so the test is meaningful where |G| ~ 1/w is small.
    scale = np.maximum(np.linalg.norm(G, axis=(1, 2), ord=2), 1e-300)
    worst = float(np.min(min_eig / scale))
    checks["spr_frequency_min_eig"] = _item(worst, worst > 0.0 and np.max(ev.real) < 0.0)
    Hinf = -(Cs @ Acl @ B)
    Hinf = Hinf + Hinf.T
    hf = float(np.min(np.linalg.eigvalsh(Hinf)))
    checks["spr_high_frequency"] = _item(hf, hf > 0.0)
    ev5 = np.linalg.eigvals(A + L @ C + B @ Kx.T)
    checks["remark5_crm_hurwitz"] = _item(float(np.max(ev5.real)), np.max(ev5.real) < 0.0)
    condP = float(eigP[-1] / eigP[0]) if eigP[0] > 0.0 else float("inf")
    checks["cond_P"] = _item(condP if np.isfinite(condP) else None, condP < COND_P_MAX)
    figures = {"norm_L": float(np.linalg.norm(L, 2)), "fastest_crm_mode_rad_s": float(np.max(np.abs(ev5)))}
    return checks, figures
