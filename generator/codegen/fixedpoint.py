"""Fixed-point back-end: range analysis, Q formats and the integer form of every linear row of the step.

Signals are int32 with a per-signal number of fractional bits F (raw r means r 2^-F). A linear row
out = sum_j c_j x_j is computed as acc = sum_j c_int_j x_int_j in int64 with c_int_j = round(c_j
2^(F_out + S - F_j)), then out = sat32(round(acc 2^-S)): one accumulator format per row, no per-term shift.
S is the largest shift for which every coefficient fits int32 and the accumulator provably fits int64.

Ranges (proven bounds on |x|), from the declared input ranges:
* dy: the span of each measurement range (y and its trim both inside the declared range);
* z_cmd, u_prev: their declared ranges; x_e: the integrator clamp (plus one step before the clamp);
* the CRM state: the smallest box invariant under one step in interval arithmetic: b = |A_zz| b + |B_z| wmax
  for z+ = A_zz z + B_z w, w = [x_e; z_cmd; dy; v], i.e. b = (I - |A_zz|)^-1 |B_z| wmax, which exists when the
  spectral radius of |A_zz| is below 1. A state in that box stays in it for every admissible input, which is
  what a one-step proof (Frama-C Eva) can carry from step to step. It contains the l1 bound (the states
  reachable from z = 0: sum_k |A^k B_z| wmax, a finite sum plus a geometric tail bound), which is used
  instead, with a note, for a design with no invariant box (rho(|A_zz|) >= 1);
* the realization: the fixed back-end holds the CRM state in real modal coordinates z, x_m = T z
  (:func:`modal_transform`: A_zz = T^-1 A_mm T block diagonal, a 1 x 1 block per real pole, a 2 x 2 block
  [[a, b], [-b, a]] per pair a +- jb). |A_zz| then has spectral radius max(|lambda|, |a| + |b|): below 1 for
  every pole with |a| + |b| < 1 (a sampled pole of damping above about 0.7 at the sample's angle, or any
  real pole), where |A_mm| of the design coordinates often has it above 1; and a real mode's box is its
  reachable bound, so the formats are tight. The rows that read x_m read z through T (C x_m = (C T) z,
  T Gamma x_m, Kx^T x_m); Theta stays in the design coordinates and multiplies x_m = T z, computed once per
  step (rows ``xo``). The design coordinates (T = I) are kept when they give an invariant box and the modal
  ones do not;
* a lifted pair: a pair with |a| + |b| too close to 1 (or above it) is held as its projections p = C z on k
  directions (:func:`lift_block`), stepped by a k x k G with G C = C A and ||G||_inf <= |lambda| sec(pi/2k),
  so that a box of p (a polygon of the pair) is invariant; x_m = T C^+ p. k is the fewest, up to LIFT_MAX,
  that keeps LIFT_DECAY of the pole's decay (:func:`lift_directions`), which also keeps the box within a few
  times the reachable states; T is then n x N with N > n state entries;
* x_m = T z: the interval image |T| b of the state's box;
* e_y, s, g, v: interval bounds of their rows; Theta: the projection bound theta_max.
The state bound is then re-proven with the quantisation of its rows (rounding and coefficient errors) as an
extra bounded disturbance, and must still fit the chosen format. Every format keeps one guard bit.

The bounds and T take floating-point linear algebra (an eigen-decomposition, a power series, a linear solve),
whose last bits differ between machines; everything made from them (the transformed matrices, by correctly
rounded sums of products; formats, shifts, integer coefficients, limits) takes exact operations only. A design
record (generator/record.py) holds the bounds and T, so the integers are the same on every machine.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from ..errors import CrmgenError
from .discretize import DiscreteAxis
from .ir import Step, step_matrices

I32 = 2 ** 31 - 1
FRAC_MAX = 40
# The vectors of the format table, in the order the header lists them.
TABLE_VECTORS = ("y", "dy", "zc", "u", "v", "xm", "xo", "xe", "ey", "s", "g", "theta")


def frac_for(bound: float, guard: int = 1, limit: float = I32) -> int:
    """Fractional bits so that bound 2^F <= limit / 2^guard."""
    if bound <= 0.0 or not math.isfinite(bound):
        return FRAC_MAX
    return min(FRAC_MAX, floor_log2(limit / (bound * (1.0 + 1e-9))) - guard)


def floor_log2(x: float) -> int:
    """floor(log2(x)) for x > 0, exactly (from the binary exponent: no libm, the same on every machine)."""
    mant, exp = math.frexp(x)
    return exp - 1


def ceil_log2(x: float) -> int:
    """ceil(log2(x)) for x > 0, exactly."""
    mant, exp = math.frexp(x)
    return exp - 1 if mant == 0.5 else exp


def l1_series(A: np.ndarray, B: np.ndarray, tol: float = 1e-12,
              block: int = 256) -> tuple[np.ndarray, np.ndarray, float]:
    """The power series of a stable x+ = A x + B w: (sum_k |A^k B|, sum_k |A^k|, q), summed over k < K where K
    is the first power with q = ||A^K||_inf < tol. With them, for any input bound wmax, sum_k |A^k B| wmax
    and sum_k |A^k| d (quantisation disturbance d) follow without another pass (l1_bound).

    The powers are formed a block at a time (A^j A^(bK) for j < block, one batched product), not one by one.
    """
    n = A.shape[0]
    powers = [np.eye(n)]
    for _ in range(block - 1):
        powers.append(powers[-1] @ A)
    pw = np.stack(powers)                   # A^0 .. A^(block-1)
    step = pw[-1] @ A                       # A^block
    SB = np.zeros((n, B.shape[1]))
    SA = np.zeros((n, n))
    P = np.eye(n)                           # A^(start of the block)
    for _ in range(2_000_000 // block):
        Pk = pw @ P
        absP = np.abs(Pk)
        norms = absP.sum(axis=2).max(axis=1)
        small = np.flatnonzero(norms[1:] < tol)
        j = int(small[0]) + 1 if small.size else block      # terms of this block that enter the sum
        SB += np.abs(Pk[:j] @ B).sum(axis=0)
        SA += absP[:j].sum(axis=0)
        if small.size:
            return SB, SA, float(norms[j])
        q_next = step @ P
        if float(np.max(np.sum(np.abs(q_next), axis=1))) < tol:
            return SB, SA, float(np.max(np.sum(np.abs(q_next), axis=1)))
        P = q_next
    raise CrmgenError("range analysis: the discrete CRM does not decay (is it stable?)")


def invariant_box(A: np.ndarray, B: np.ndarray, w: np.ndarray) -> np.ndarray | None:
    """The smallest box |x| <= b that one step x+ = A x + B w maps into itself in interval arithmetic for every
    |w_j| <= w_j: b = |A| b + |B| w, so b = (I - |A|)^-1 |B| w = sum_k |A|^k |B| w. None if the spectral radius
    of |A| is not below 1 (then no box is invariant under interval arithmetic in these coordinates)."""
    absA = np.abs(A)
    if not np.all(np.isfinite(absA)) or float(np.max(np.abs(np.linalg.eigvals(absA)))) >= 1.0 - 1e-12:
        return None
    b = np.linalg.solve(np.eye(A.shape[0]) - absA, np.abs(B) @ w)
    if np.any(b < 0.0) or np.any(absA @ b + np.abs(B) @ w > b * (1.0 + 1e-9)):
        return None                         # (I - |A|) too badly conditioned to solve reliably
    return b


def l1_bound(S: np.ndarray, w: np.ndarray, q: float) -> np.ndarray:
    """Upper bounds on |x_i| for x+ = A x + B w, x0 = 0, |w_j| <= w_j, from S = sum_{k<K} |A^k B| (l1_series):
    S w plus the tail, bounded by a geometric series in q = ||A^K||_inf < 1 over the head's largest entry."""
    head = S @ w
    return head + q / (1.0 - q) * float(np.max(head))


def modal_transform(A: np.ndarray) -> tuple[np.ndarray, np.ndarray, list[int]] | None:
    """(T, T^-1, block sizes) of the real modal form of A: T^-1 A T block diagonal, a 1 x 1 block per real
    eigenvalue, a 2 x 2 block [[a, b], [-b, a]] per pair a +- jb (columns Re v, Im v of the eigenvector v of
    a + jb). Canonical, so that a fresh synthesis reproduces a record's T to its own accuracy: modes by
    decreasing modulus (then real, imaginary part), each eigenvector of unit 2-norm with its largest entry real
    and positive. None where A is defective or nearly so (cond T > 1e8): then no modal form is usable."""
    n = A.shape[0]
    lam, V = np.linalg.eig(A)
    order = sorted(range(n), key=lambda i: (-round(float(abs(lam[i])), 12), float(lam[i].real), float(lam[i].imag)))
    cols, blocks, used = [], [], set()
    for i in order:
        if i in used:
            continue
        if abs(lam[i].imag) <= 1e-12 * max(1.0, abs(lam[i])):
            v = V[:, i].real / np.linalg.norm(V[:, i].real)
            cols.append(v * math.copysign(1.0, v[int(np.argmax(np.abs(v)))]))
            blocks.append(1)
            used.add(i)
            continue
        j = min((k for k in range(n) if k not in used and k != i), key=lambda k: abs(lam[k] - np.conj(lam[i])))
        if lam[i].imag < 0.0:
            i, j = j, i
        v = V[:, i] / np.linalg.norm(V[:, i])
        k = int(np.argmax(np.abs(v)))
        v = v * (abs(v[k]) / v[k])
        cols += [v.real, v.imag]
        blocks.append(2)
        used |= {i, j}
    T = np.column_stack(cols)
    if not np.all(np.isfinite(T)) or np.linalg.cond(T) > 1e8:
        return None
    return T, np.linalg.inv(T), blocks


def exact_dot(A: np.ndarray, B: np.ndarray) -> np.ndarray:
    """A B with every entry a correctly rounded sum (math.fsum) of the IEEE products: the same bits on every
    machine, whatever BLAS would do."""
    A, B = np.asarray(A, dtype=float), np.asarray(B, dtype=float)
    return np.array([[math.fsum([float(a) * float(b) for a, b in zip(A[i], B[:, j])]) for j in range(B.shape[1])]
                     for i in range(A.shape[0])]).reshape(A.shape[0], B.shape[1])


def block_mask(blocks: list[int]) -> np.ndarray:
    """The block-diagonal pattern of a modal form with these block sizes (True where an entry may be nonzero)."""
    n = sum(blocks)
    mask = np.zeros((n, n), dtype=bool)
    k = 0
    for b in blocks:
        mask[k:k + b, k:k + b] = True
        k += b
    return mask


# Directions of a lifted pole pair: at most this many, and the fewest whose lifted block contracts at least
# LIFT_DECAY of the pole's own decay: ||G||_inf <= 1 - LIFT_DECAY (1 - |lambda|).
LIFT_MAX = 16
LIFT_DECAY = 0.5


def lift_block(a: float, b: float, k: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The lift of a modal 2 x 2 block A = [[a, b], [-b, a]] (pole r e^(j theta)) onto k >= 2 directions
    c_i = (cos(pi i / k), sin(pi i / k)): (C, C^+, G) with p = C z (k x 2), z = C^+ p (C^+ = (2 / k) C^T, a left
    inverse) and G C = C A. Row i of C A is r c(phi_i + theta), which lies between two neighbouring directions
    (c_(i+k) = -c_i): G holds its two coefficients, r sin(pi/k - delta) / sin(pi/k) and r sin(delta) / sin(pi/k),
    delta = theta mod pi/k. Then ||G||_inf = r cos(pi/2k - delta) / cos(pi/2k), at most r sec(pi/2k) (the ratio
    of the regular 2k-gon's circumscribed to inscribed circle): a box of p is invariant under p+ = G p + C B w
    once that is below 1, which a box of z (k = 2: C = I, G = A, ||G||_inf = |a| + |b|) is not for a pole of
    damping below about 0.7. The box of p is the polygon |c_i^T z| <= b_i of z."""
    r, theta = math.hypot(a, b), math.atan2(b, a)
    phi = np.pi * np.arange(k) / k
    C = np.column_stack([np.cos(phi), np.sin(phi)])
    G = np.zeros((k, k))
    w = math.pi / k
    for i in range(k):
        psi = float(phi[i]) + theta
        j = math.floor(psi / w)
        delta = psi - j * w
        for jj, coef in ((j, math.sin(w - delta)), (j + 1, math.sin(delta))):
            sign = -1.0 if (jj // k) % 2 else 1.0
            G[i, jj % k] += sign * r * coef / math.sin(w)
    return C, (2.0 / k) * C.T, G


def lift_directions(a: float, b: float) -> int:
    """The fewest directions (2 .. LIFT_MAX) whose lifted block of the pair a +- jb has
    ||G||_inf <= 1 - LIFT_DECAY (1 - r); if none reaches it, the one with the smallest ||G||_inf."""
    r = math.hypot(a, b)
    norms = {k: float(np.max(np.sum(np.abs(lift_block(a, b, k)[2]), axis=1))) for k in range(2, LIFT_MAX + 1)}
    fit = [k for k, v in norms.items() if v <= 1.0 - LIFT_DECAY * (1.0 - r)]
    return fit[0] if fit else min(norms, key=lambda k: (norms[k], k))


def directions_of(realization: dict) -> list[int]:
    """The state entries per block of a realization: 1 per real pole, 2 per pair, k per pair lifted onto k
    directions (a realization without the key has no lifted pair)."""
    return [int(k) for k in realization.get("directions", realization["blocks"])]


def transformed_step(st: Step, n: int, T: np.ndarray, Tinv: np.ndarray, blocks: list[int],
                     lifted: list | None = None) -> Step:
    """The step's matrices in the coordinates z of x_m = T z (exact_dot: machine-independent): the CRM rows
    z+ = T^-1 (A_mm T z + B_w w), A_zz cut to its block-diagonal pattern (the entries outside it are the
    eigen-solver's residual, zero in exact arithmetic), the rows that read x_m multiplied by T.

    ``blocks`` are the state entries per block (:func:`directions_of`); T is n x N and T^-1 N x n (a left
    inverse's transpose role: T T^-1 = I_n) when a pair is lifted onto k > 2 directions, and ``lifted`` then
    holds each lifted block's G (:func:`lift_block`), in block order, which replaces L A_zz C^+ there."""
    M = np.array(st.M, dtype=float)
    N = sum(blocks)
    top = exact_dot(Tinv, M[:n])
    Azz = np.where(block_mask(blocks), exact_dot(top[:, :n], T), 0.0)
    k, it = 0, iter(lifted or [])
    for b in blocks:
        if b > 2:
            Azz[k:k + b, k:k + b] = np.array(next(it), dtype=float).reshape(b, b)
        k += b
    top = np.hstack([Azz, top[:, n:]])
    bottom = np.hstack([exact_dot(M[n:, :n], T), M[n:, n:]])
    assert top.shape[1] == N + M.shape[1] - n
    return Step(Ez=st.Ez, Cy=exact_dot(st.Cy, T), S1l=st.S1l, TG=exact_dot(st.TG, T), M=np.vstack([top, bottom]),
                KxT=exact_dot(st.KxT, T))


def choose_realization(st: Step, n: int) -> dict:
    """The coordinates the fixed back-end computes the CRM in (floating-point: a record holds the result): the
    modal ones, each pole pair lifted onto the directions :func:`lift_directions` picks (T then n x N), when
    their |A_zz| has spectral radius below 1, else the design coordinates (T = I)."""
    Amm = st.M[:n, :n]
    rho = lambda A: float(np.max(np.abs(np.linalg.eigvals(np.abs(A))))) if A.size else 0.0
    modal = modal_transform(Amm)
    if modal is not None:
        T, Tinv, blocks = modal
        Azz = transformed_step(st, n, T, Tinv, blocks).M[:n, :n]
        dirs, lifted, L, Lp, k = [], [], [], [], 0
        for b in blocks:
            if b == 1:
                dirs.append(1)
                L.append(np.eye(1))
                Lp.append(np.eye(1))
            else:
                a_, b_ = float(Azz[k, k]), float(Azz[k, k + 1])
                kd = lift_directions(a_, b_)
                C, Cp, G = lift_block(a_, b_, kd)
                dirs.append(kd)
                L.append(C if kd > 2 else np.eye(2))
                Lp.append(Cp if kd > 2 else np.eye(2))
                if kd > 2:
                    lifted.append(G.tolist())
            k += b
        N = sum(dirs)
        Lm, Lpm = np.zeros((N, n)), np.zeros((n, N))
        r = c = 0
        for Li, Lpi in zip(L, Lp):
            Lm[r:r + Li.shape[0], c:c + Li.shape[1]] = Li
            Lpm[c:c + Li.shape[1], r:r + Li.shape[0]] = Lpi
            r, c = r + Li.shape[0], c + Li.shape[1]
        TL, TLinv = T @ Lpm, Lm @ Tinv
        Azl = transformed_step(st, n, TL, TLinv, dirs, lifted).M[:N, :N]
        if rho(Azl) < 1.0 - 1e-12 or rho(Amm) >= 1.0 - 1e-12:
            out = {"coordinates": "modal", "T": TL.tolist(), "T_inv": TLinv.tolist(), "blocks": list(blocks)}
            if N > n:
                out.update({"directions": dirs, "lifted": lifted})
            return out
    return {"coordinates": "design", "T": np.eye(n).tolist(), "T_inv": np.eye(n).tolist(), "blocks": [n]}


def state_size(realization: dict, n: int) -> int:
    """The number of CRM state entries the fixed back-end holds: n, or more where a pair is lifted."""
    return sum(directions_of(realization)) if realization.get("coordinates") == "modal" else n


def box_spectral_radius(A: np.ndarray, blocks: list[int]) -> float:
    """rho(|A|) of a block-diagonal A (1 x 1 and 2 x 2 blocks), in closed form per block (the Perron root of a
    nonnegative 2 x 2 matrix: (p + t) / 2 + sqrt(((p - t) / 2)^2 + q s)), from IEEE operations only: the same
    value on every machine. A lifted block (k > 2 entries) gives its largest row sum of |G| (math.fsum), an upper
    bound of its Perron root."""
    out, k = 0.0, 0
    for b in blocks:
        if b == 1:
            out = max(out, abs(float(A[k, k])))
        elif b > 2:
            out = max(out, max(math.fsum(abs(float(x)) for x in A[k + i, k:k + b]) for i in range(b)))
        else:
            p, q, r, t = (abs(float(A[k + i, k + j])) for i, j in ((0, 0), (0, 1), (1, 0), (1, 1)))
            out = max(out, (p + t) / 2.0 + math.sqrt(((p - t) / 2.0) ** 2 + q * r))
        k += b
    return out


def realized_step(st: Step, n: int, realization: dict) -> Step:
    """The step's matrices in the recorded realization's coordinates (the design's own for T = I)."""
    if realization["coordinates"] == "design":
        return st
    N = state_size(realization, n)
    T = np.array(realization["T"], dtype=float).reshape(n, N)
    Tinv = np.array(realization["T_inv"], dtype=float).reshape(N, n)
    return transformed_step(st, n, T, Tinv, directions_of(realization), realization.get("lifted"))


@dataclass
class Row:
    """out = sat32(round((sum_j c_j x_j + (sum_k f_k x_k >> fine_shift)) 2^-shift)).

    ``terms`` are (c_int, (vector, index)) in the row's accumulator format (``acc_frac`` fractional bits: the
    output's plus ``shift``; c_int = round(c_j 2^(acc_frac - F_j)) for an input of F_j bits); ``fine`` holds the small
    coefficients, scaled by a further 2^fine_shift so that they keep about 30 significant bits (one
    accumulator cannot: its shift is capped by the largest term, and a coefficient 1e-5 of the largest would
    keep only a dozen bits, a systematic gain error that slow CRM modes integrate).
    """

    out: tuple[str, int]
    terms: list[tuple[int, tuple[str, int]]]
    shift: int
    coef_err: float        # largest |c_eff - c| / max|c| of the row
    acc_frac: int          # fractional bits of the accumulator: the output's format plus shift
    fine: list[tuple[int, tuple[str, int]]] = field(default_factory=list)
    fine_shift: int = 0


@dataclass
class Formats:
    """Every fixed-point format and integer constant of one axis."""

    frac: dict[str, list[int]]          # vector -> fractional bits per element
    bound: dict[str, list[float]]       # vector -> proven |x| bound per element
    rows: dict[str, list[Row]]          # "v", "ey", "s", "g", "xn", "u"
    theta_frac: int
    theta_shift: list[int]              # Theta update: (g_i s_j) >> shift[i] lands in Theta's format (any j)
    u_theta_shift: list[list[int]]      # control law: (Theta_ij xn_i) >> shift[j][i] lands in u_j's accumulator
    ints: dict[str, list[int]]          # integer constants: limits, clamps, theta_max, deadzone^2
    xm_err: list[float] = field(default_factory=list)   # proven |x_m fixed - x_m exact| bound per x_m entry
    xc_invariant: bool = False          # the CRM state's bounds form a box that one step maps into itself
    state_err: list[float] = field(default_factory=list)  # the same for the CRM state as the C holds it (z)
    realization: dict = field(default_factory=dict)       # coordinates ("modal" or "design"), T, blocks
    box_rho: float | None = None        # rho(|A_zz|) of the modal form (below 1: a box is invariant)
    notes: list[str] = field(default_factory=list)
    # What floating-point linear algebra gave (the bounds before quantisation, the quantised x_m bound and its
    # error, the box flag): a design record holds it, and analyse(..., recorded=...) rebuilds these Formats.
    recorded: dict = field(default_factory=dict)

    # -- reporting -------------------------------------------------------------------------------------
    def table(self) -> list[dict]:
        """Every element's format, as data: vector and index, fractional and integer bits, proven bound,
        resolution, and for the CRM state (``xm``: z, x_m = T z) and x_m (``xo``) the proven rounding error given
        their inputs (None elsewhere). ``xo`` is listed only where the state is in modal coordinates."""
        out = []
        errs = {"xm": self.state_err or self.xm_err, "xo": self.xm_err}
        for vec in TABLE_VECTORS:
            if vec == "xo" and not self.modal:
                continue
            for k, (f, b) in enumerate(zip(self.frac[vec], self.bound[vec])):
                err = errs[vec][k] if vec in errs and errs[vec] else None
                out.append({"vector": vec, "index": k, "frac": f, "int_bits": 31 - f, "bound": float(b),
                            "resolution": math.ldexp(1.0, -f), "rounding_error": err})
        return out

    def manifest(self) -> dict:
        out = {vec: [{"frac_bits": f, "bound": b} for f, b in zip(self.frac[vec], self.bound[vec])]
               for vec in sorted(self.frac)}
        if not self.modal:
            out.pop("xo", None)
        for k, e in enumerate(self.state_err or self.xm_err):
            out["xm"][k]["quantisation_error"] = e
        if self.modal:
            for k, e in enumerate(self.xm_err):
                out["xo"][k]["quantisation_error"] = e
        return out

    @property
    def state_entries(self) -> int:
        """The CRM state entries the step holds (ctl->xc before x_e): n, or more where a pair is lifted."""
        return len(self.frac["xm"])

    @property
    def modal(self) -> bool:
        """The CRM state is held in modal coordinates z (x_m = T z), not in the design's."""
        return self.realization.get("coordinates") == "modal"

    def summary(self) -> list[str]:
        return list(self.notes)

    def ir_fields(self, d: DiscreteAxis, st: Step) -> dict:
        """The fixed back-end's part of the IR: integer limits and constants, the rows (as :class:`Row`), the
        shifts; data only (:mod:`.emit_c` prints the C)."""
        n, m = d.n, d.m
        I = self.ints
        return {
            "api_frac": {"y": self.frac["y"][0], "z": self.frac["zc"][0], "u": self.frac["u"][0]},
            "format_table": self.table(),
            "y_checks": [{"i": i, "lo": I["y_lo"][i], "hi": I["y_hi"][i]} for i in range(d.ell)],
            "z_checks": [{"i": i, "lo": I["z_lo"][i], "hi": I["z_hi"][i]} for i in range(d.n_e)],
            "u_limits": [{"i": i, "lo": I["u_lo"][i], "hi": I["u_hi"][i], "du": I["du"][i]} for i in range(m)],
            "xe_clamp": [{"i": self.state_entries + j, "lim": I["xe_max"][j]} for j in range(d.n_e)],
            "theta_max": I["theta_max"][0],
            "theta_max_sq": I["theta_max_sq"][0],
            "deadzone_sq": I["deadzone_sq"][0],
            "v_rows": list(self.rows["v"]),
            "ey_rows": list(self.rows["ey"]),
            "s_rows": list(self.rows["s"]),
            "g_rows": list(self.rows["g"]),
            "crm_rows": list(self.rows["xn"]),
            "xo_rows": list(self.rows["xo"]),
            "realization": self.realization.get("coordinates", "design"),
            "xm_transform": ([[float(v) for v in row] for row in self.realization["T"]] if self.modal else None),
            "xm_lift": ({"entries": self.state_entries, "last": self.state_entries - 1,
                         "directions": ", ".join(str(k) for k in directions_of(self.realization))}
                        if self.modal and self.state_entries > n else None),
            "theta_shifts": list(self.theta_shift),
            "u_rows": [{"j": j, "row": r, "shift": r.shift,
                        "theta_terms": [{"i": i, "shift": self.u_theta_shift[j][i]} for i in range(n)]}
                       for j, r in enumerate(self.rows["u"])],
            "theta_frac": self.theta_frac,
        }

def _acc_shift(terms: list[tuple[float, tuple[str, int]]], frac: dict, bound: dict, f_out: int,
               extra_bound: float = 0.0, cap: int = 62) -> int:
    """The largest accumulator shift S of a row out = sum_j c_j x_j in the format F_out + S: every integer
    coefficient round(c_j 2^(F_out + S - F_j)) fits int32, and the accumulator, bounded by
    sum_j |c_j| (|x_j| + 1 LSB) + extra_bound, fits int64 with a guard bit; at most ``cap``."""
    fx = lambda ref: frac[ref[0]][ref[1]]
    s_coef = min((floor_log2(I32 / abs(c)) - f_out + fx(ref) for c, ref in terms), default=62)
    acc_bound = math.fsum([abs(c) * (bound[ref[0]][ref[1]] + math.ldexp(1.0, -fx(ref))) for c, ref in terms]
                          + [extra_bound])
    s_acc = 61 - f_out - ceil_log2(max(acc_bound, math.ldexp(1.0, -60)))
    return min(s_coef, s_acc, cap, 62)


def _row(out: tuple[str, int], coefs: list[tuple[float, tuple[str, int]]], frac: dict, bound: dict,
         f_out: int, extra_bound: float = 0.0, cap: int = 62, fine: bool = True, what: str = "row") -> Row:
    """Shift and quantise one linear row (every fixed-point row of the step goes through here).

    ``extra_bound`` enlarges the accumulator's bound and ``cap`` limits its shift, for terms added outside the
    coefficient list (the control law's Theta products); ``fine`` allows the second accumulator for small
    coefficients (see Row)."""
    terms = [(float(c), ref) for c, ref in coefs if c != 0.0]
    if not terms and extra_bound == 0.0:
        return Row(out=out, terms=[], shift=1, coef_err=0.0, acc_frac=f_out + 1)
    S = _acc_shift(terms, frac, bound, f_out, extra_bound, cap)
    if S < 1:
        raise CrmgenError(f"fixed point: {what} {out[0]}[{out[1]}] has no valid accumulator shift (S = {S})")
    cmax = max((abs(c) for c, _ in terms), default=1.0)
    fx = lambda ref: frac[ref[0]][ref[1]]
    # Small coefficients (fewer than 20 significant bits at this shift) go to a second accumulator with a
    # larger shift, if that gains at least 4 bits.
    small = [(c, ref) for c, ref in terms if math.ldexp(abs(c), f_out + S - fx(ref)) < 2.0 ** 20] if fine else []
    fine_shift = 0
    if small:
        S2 = _acc_shift(small, frac, bound, f_out)
        fine_shift = S2 - S if S2 - S >= 4 else 0
    small_refs = {ref for _, ref in small} if fine_shift else set()
    ints: list[tuple[int, tuple[str, int]]] = []
    fine_terms: list = []
    err = 0.0
    for c, ref in terms:
        e = f_out + S - fx(ref) + (fine_shift if ref in small_refs else 0)
        ci = int(round(math.ldexp(c, e)))
        if ci != 0:
            (fine_terms if ref in small_refs else ints).append((ci, ref))
        err = max(err, abs(math.ldexp(ci, -e) - c) / cmax)
    return Row(out=out, terms=ints, shift=S, coef_err=err, acc_frac=f_out + S, fine=fine_terms, fine_shift=fine_shift)


def ranges(d: DiscreteAxis, st: Step, series=None) -> tuple[dict[str, list[float]], bool]:
    """The proven bound of every vector before quantisation, and whether the x_m bound is a box that one step
    maps into itself (see the module docstring). Floating-point linear algebra: its results are what a design
    record holds (generator/record.py), so that the formats chosen from them do not depend on the machine."""
    n = st.M.shape[0] - d.n_e                   # CRM state entries (more than d.n where a pair is lifted)
    y_abs = np.maximum(np.abs(d.y_min), np.abs(d.y_max))
    span = d.y_max - d.y_min
    z_abs = np.maximum(np.abs(d.z_min), np.abs(d.z_max))
    u_abs = np.maximum(np.abs(d.u_min), np.abs(d.u_max))
    # v = z_cmd - Ez [dy; u_prev]
    Bv = z_abs + np.abs(st.Ez) @ np.concatenate([span, u_abs])
    # x_e: clamp, and one step beyond it before the clamp acts.
    Bxe = d.xe_max + d.T * Bv
    # x_m: the box invariant under one step (interval arithmetic), else the l1 bound of the CRM rows.
    Amm, Bw = st.M[:n, :n], st.M[:n, n:]
    wmax = np.concatenate([Bxe, z_abs, span, Bv])
    SB, SA, q_tail = series or l1_series(Amm, Bw)
    Bxm_l1 = l1_bound(SB, wmax, q_tail) * (1.0 + 1e-6)
    Binv = invariant_box(Amm, Bw, wmax)
    Bxm = np.maximum(Binv * (1.0 + 1e-6), Bxm_l1) if Binv is not None else Bxm_l1
    Bey = np.concatenate([span, Bxe]) + np.abs(st.Cy) @ Bxm
    B = {"y": y_abs, "dy": span, "zc": z_abs, "u": u_abs, "v": Bv, "xe": Bxe, "xm": Bxm, "xm_reachable": Bxm_l1,
         "ey": Bey, "s": np.abs(st.S1l) @ Bey, "g": np.abs(st.TG) @ Bxm, "theta": np.array([d.theta_max])}
    return {k: [float(x) for x in v] for k, v in B.items()}, Binv is not None


def _quantised_xm(d: DiscreteAxis, st: Step, bound: dict, dist: list[float], invariant: bool,
                  series) -> tuple[list[float], list[float], bool]:
    """The x_m bound with the quantisation disturbance ``dist`` of the CRM rows added, the proven deviation of
    the fixed-point x_m from the exact recursion, and whether the bound is still an invariant box (floating-point
    linear algebra, recorded as :func:`ranges` is)."""
    n = st.M.shape[0] - d.n_e
    Amm, Bw = st.M[:n, :n], st.M[:n, n:]
    SB, SA, q_tail = series
    w = np.concatenate([bound["xe"], bound["zc"], bound["dy"], bound["v"]])
    dv = np.asarray(dist, dtype=float)
    Bxm_q = l1_bound(np.hstack([SB, SA]), np.concatenate([w, dv]), q_tail) * (1.0 + 1e-6)
    if invariant:
        Binv_q = invariant_box(Amm, np.hstack([Bw, np.eye(n)]), np.concatenate([w, dv]))
        invariant = Binv_q is not None
        if Binv_q is not None:
            Bxm_q = np.maximum(Binv_q * (1.0 + 1e-6), Bxm_q)
    # Deviation of the fixed-point x_m from the exact CRM recursion driven by the same inputs (x_e, z_cmd, dy,
    # v as computed): the l1 norm of the CRM applied to the same quantisation disturbance. It includes the dead
    # band of the slow modes (a state decaying with pole lambda stops within about 0.5 / (1 - lambda) LSB).
    xm_err = l1_bound(SA, dv, q_tail)
    return [float(x) for x in Bxm_q], [float(x) for x in xm_err], bool(invariant)


RECORD_KEYS = ("bound", "xm_quantised", "xm_err", "xc_invariant", "realization")


def analyse(d: DiscreteAxis, st: Step | None = None, recorded: dict | None = None) -> Formats:
    """Range analysis and formats of one axis (see the module docstring).

    The bounds come from floating-point linear algebra (:func:`ranges`, :func:`_quantised_xm`), or from
    ``recorded``, the ``Formats.recorded`` of an earlier analysis as a design record holds it. Everything made
    from the bounds (formats, shifts, integer coefficients, limits) uses exact operations only (powers of two by
    ``ldexp``, exponents by ``frexp``, sums by ``fsum``, integer rounding), so the same bounds give the same
    integers on any machine. ``st`` is the step in the design coordinates; the rows are made in those of the
    realization (:func:`choose_realization`, or the recorded one).
    """
    st = st or step_matrices(d)
    n, n_e, m, ell = d.n, d.n_e, d.m, d.ell
    series = None
    realization = choose_realization(st, n) if recorded is None else recorded["realization"]
    N = state_size(realization, n)          # CRM state entries held: z (n, or more where a pair is lifted)
    Tm = np.array(realization["T"], dtype=float).reshape(n, N)
    modal = realization["coordinates"] == "modal"
    st = realized_step(st, n, realization)
    if recorded is None:
        series = l1_series(st.M[:N, :N], st.M[:N, N:])     # one pass serves both floating-point stages
        bound, invariant = ranges(d, st, series)
    else:
        bound = {k: [float(x) for x in v] for k, v in recorded["bound"].items()}
        invariant = bool(recorded["xc_invariant"])
    F, B = _formats(d, bound, ell, n_e, m, n)
    rows, win = _linear_rows(st, F, B, N, n, n_e, m, ell)
    dist = _crm_disturbance(rows["xn"][:N], st.M, win, F, B)
    if recorded is None:
        xm_q, xm_err, invariant = _quantised_xm(d, st, bound, dist, invariant, series)
    else:
        xm_q, xm_err = [float(x) for x in recorded["xm_quantised"]], [float(x) for x in recorded["xm_err"]]
    for i in range(N):
        if math.ldexp(xm_q[i], F["xm"][i]) >= 2.0 ** 31:
            raise CrmgenError(f"fixed point: x_m[{i}] bound {xm_q[i]:.6g} with quantisation exceeds its format "
                              f"Q{31 - F['xm'][i]}.{F['xm'][i]}")
    B["xm"] = list(xm_q)
    B["xc"] = B["xm"] + B["xe"]
    B["xn"] = B["xc"]
    # x_m = T z for the Theta terms of the control law (modal coordinates; the design's: x_m is the state).
    state_err = list(xm_err)
    if modal:
        xm_err = _modal_output_rows(Tm, xm_q, state_err, rows, F, B, n, N)
    else:
        B["xo"], F["xo"], rows["xo"] = list(B["xm"]), list(F["xm"]), []
    ftheta = F["theta"][0]
    rows["u"], u_theta_shift, theta_shift = _control_rows(st, F, B, d.theta_max, n, m)
    fm = Formats(frac=F, bound=B, rows=rows, theta_frac=ftheta, theta_shift=theta_shift,
                 u_theta_shift=u_theta_shift, ints=_integer_limits(d, F), xm_err=xm_err, xc_invariant=invariant,
                 state_err=state_err, realization=realization,
                 recorded={"bound": bound, "xm_quantised": xm_q, "xm_err": state_err, "xc_invariant": invariant,
                           "realization": realization})
    if modal:
        fm.box_rho = box_spectral_radius(st.M[:N, :N], directions_of(realization))
    fm.notes = _notes(fm, d, bound, xm_q, N, n)
    return fm


def _formats(d: DiscreteAxis, bound: dict, ell: int, n_e: int, m: int, n: int) -> tuple[dict, dict]:
    """Fractional bits (``F``) and bounds (``B``) of every vector, from the proven bounds: one format for the
    measurements and their deviations, one for the commands, one for the surface commands (with room for
    u_trim + u before the limiter), one per element of the internal vectors, s and Theta sized so that their
    sums of squares fit int64."""
    B: dict[str, list[float]] = {k: list(bound[k]) for k in ("y", "dy", "zc", "u", "v", "xe", "xm", "ey", "s", "g",
                                                              "theta")}
    F: dict[str, list[int]] = {}
    fy = frac_for(max(max(a, b) for a, b in zip(B["dy"], B["y"])))
    F["y"], F["dy"] = [fy] * ell, [fy] * ell
    fz = frac_for(max(B["zc"]))
    F["zc"] = [fz] * n_e
    fu = frac_for(max(B["u"]) * 2.0)          # room for u_trim + u before the limiter saturates it
    F["u"] = [fu] * m
    for vec in ("v", "xe", "xm", "ey", "g"):
        F[vec] = [frac_for(b) for b in B[vec]]
    fs = frac_for(max(B["s"]), guard=0, limit=2.0 ** 29)    # s_int < 2^29: sum of squares fits int64
    F["s"] = [fs] * m
    ftheta = frac_for(d.theta_max * math.sqrt(n * m), guard=0)     # sum of n m squares < 2^62
    F["theta"] = [ftheta]
    F["xc"] = F["xm"] + F["xe"]
    B["xc"] = B["xm"] + B["xe"]
    F["xn"], B["xn"] = F["xc"], B["xc"]
    F["u_prev"], B["u_prev"] = F["u"], B["u"]
    return F, B


def _linear_rows(st: Step, F: dict, B: dict, N: int, n: int, n_e: int, m: int, ell: int) -> tuple[dict, list]:
    """The fixed-point rows of v, e_y, s, g and the new CRM and integrator state (``xn``), and the operands of
    the state rows (``win``)."""
    p = ell + n_e
    fs = F["s"][0]
    rows: dict[str, list[Row]] = {}
    ref = lambda vec, count: [(vec, i) for i in range(count)]  # noqa: E731
    # v = [I, -Ez] [zc; dy; u_prev]
    vin = ref("zc", n_e) + ref("dy", ell) + ref("u_prev", m)
    rows["v"] = [_row(("v", i), list(zip(np.concatenate([np.eye(n_e)[i], -st.Ez[i]]), vin)), F, B, F["v"][i])
                 for i in range(n_e)]
    # e_y = [dy; x_e] - Cy x_m
    rows["ey"] = []
    for i in range(p):
        first = ("dy", i) if i < ell else ("xc", N + i - ell)
        coefs = [(1.0, first)] + list(zip(-st.Cy[i], ref("xc", N)))
        rows["ey"].append(_row(("ey", i), coefs, F, B, F["ey"][i]))
    rows["s"] = [_row(("s", j), list(zip(st.S1l[j], ref("ey", p))), F, B, fs) for j in range(m)]
    rows["g"] = [_row(("g", i), list(zip(st.TG[i], ref("xc", N))), F, B, F["g"][i]) for i in range(n)]
    win = ref("xc", N + n_e) + ref("zc", n_e) + ref("dy", ell) + ref("v", n_e)
    rows["xn"] = [_row(("xn", i), list(zip(st.M[i], win)), F, B, F["xc"][i]) for i in range(N + n_e)]
    return rows, win


def _crm_disturbance(crm_rows: list, M: np.ndarray, win: list, F: dict, B: dict) -> list[float]:
    """Quantisation as a disturbance of the CRM rows: rounding of each row (1/2 LSB of x_m) and the
    coefficient errors (at most 1/2 LSB of each integer coefficient times its input's bound). The x_m
    bound must still fit its format with this disturbance added; it is the bound the header states."""
    dist = []
    for i, r in enumerate(crm_rows):
        fine_refs = {ref for _, ref in r.fine}
        terms = [math.ldexp(1.0, -(F["xc"][i] + 1))]                 # the row's own rounding
        for c, ref in zip(M[i], win):
            if c == 0.0:
                continue
            e = F["xc"][i] + r.shift - F[ref[0]][ref[1]] + (r.fine_shift if ref in fine_refs else 0)
            terms.append(math.ldexp(B[ref[0]][ref[1]], -(e + 1)))   # half an LSB of the integer coefficient
        dist.append(math.fsum(terms))
    return dist


def _modal_output_rows(Tm: np.ndarray, xm_q: list, state_err: list, rows: dict, F: dict, B: dict, n: int,
                       N: int) -> list[float]:
    """The rows of x_m = T z (``xo``: what the Theta terms of the control law read, in modal coordinates), their
    formats and bounds into ``rows``, ``F``, ``B``; returns x_m's error: T carries the state's, plus the rows'
    rounding and coefficient errors."""
    absT = np.abs(Tm)
    B["xo"] = [math.fsum([float(a) * b for a, b in zip(absT[i], xm_q)]) * (1.0 + 1e-9) for i in range(n)]
    F["xo"] = [frac_for(b) for b in B["xo"]]
    xn_refs = [("xn", k) for k in range(N)]
    rows["xo"] = [_row(("xo", i), list(zip(Tm[i], xn_refs)), F, B, F["xo"][i]) for i in range(n)]
    xm_err = []
    for i, r in enumerate(rows["xo"]):
        terms = [float(a) * e for a, e in zip(absT[i], state_err)] + [math.ldexp(1.0, -(F["xo"][i] + 1))]
        for c, rf in zip(Tm[i], xn_refs):
            if c != 0.0:
                terms.append(math.ldexp(B["xn"][rf[1]], -(F["xo"][i] + r.shift - F["xn"][rf[1]] + 1)))
        xm_err.append(math.fsum(terms))
    return xm_err


def _control_rows(st: Step, F: dict, B: dict, theta_max: float, n: int, m: int) -> tuple[list, list, list]:
    """Control law: acc_j = sum_i (Kx^T T)_ji z_i (coefficient rows on the new state) + sum_i (Theta_ij x_m,i)
    >> shift; the row's accumulator must also hold the Theta terms: enlarge its bound by theta_max ||x_m||_2.
    Returns the rows, the Theta terms' shifts per row and the Theta update's shifts."""
    fu, ftheta, fs = F["u"][0], F["theta"][0], F["s"][0]
    rows = []
    u_theta_shift = []
    for j in range(m):
        rows.append(_control_row(j, st.KxT[j], F, B, fu, ftheta, theta_max))
        u_theta_shift.append([ftheta + F["xo"][i] - (fu + rows[j].shift) for i in range(n)])
    theta_shift = [F["g"][i] + fs - ftheta for i in range(n)]   # s has one format for every j
    if min(theta_shift) < 1:
        raise CrmgenError("fixed point: Theta increment format finer than g s (shift < 1)")
    return rows, u_theta_shift, theta_shift


def _integer_limits(d: DiscreteAxis, F: dict) -> dict[str, list[int]]:
    """The limits, clamps, theta_max and dead-zone as integers of their formats (rounded inwards)."""
    fy, fz, fu, fs, ftheta = F["y"][0], F["zc"][0], F["u"][0], F["s"][0], F["theta"][0]
    q = lambda x, f: int(round(math.ldexp(x, f)))  # noqa: E731
    up = lambda vs, f: [math.ceil(math.ldexp(v, f)) for v in vs]  # noqa: E731
    down = lambda vs, f: [math.floor(math.ldexp(v, f)) for v in vs]  # noqa: E731
    ints = {
        "y_lo": up(d.y_min, fy), "y_hi": down(d.y_max, fy),
        "z_lo": up(d.z_min, fz), "z_hi": down(d.z_max, fz),
        "u_lo": up(d.u_min, fu), "u_hi": down(d.u_max, fu),
        "du": [max(1, v) for v in down(d.du_max, fu)],
        "xe_max": [math.floor(math.ldexp(v, f)) for v, f in zip(d.xe_max, F["xe"])],
        "theta_max": down([d.theta_max], ftheta),
        "deadzone_sq": [min(2 ** 62, q(d.deadzone, fs) ** 2)],
    }
    ints["theta_max_sq"] = [ints["theta_max"][0] ** 2]
    return ints


def _notes(fm: Formats, d: DiscreteAxis, bound: dict, xm_q: list, N: int, n: int) -> list[str]:
    """What codegen prints of an axis' analysis: Theta's resolution, the quantisation errors, the formats, the
    realization and whether its box is invariant."""
    F, rows, realization, invariant, xm_err = fm.frac, fm.rows, fm.realization, fm.xc_invariant, fm.xm_err
    ftheta, fy, fz, fu = fm.theta_frac, F["y"][0], F["zc"][0], F["u"][0]
    modal = realization["coordinates"] == "modal"
    worst = max(r.coef_err for rs in rows.values() for r in rs)
    typical = 0.1 * max(bound["xm"]) * d.T * float(np.max(np.abs(np.diag(d.gamma))))
    box_ratio = max(a / b for a, b in zip(xm_q, bound["xm_reachable"]))
    lift = (f"; {sum(1 for k in directions_of(realization) if k > 2)} pole pair(s) lifted onto "
            f"{'+'.join(str(k) for k in directions_of(realization) if k > 2)} directions, {N} state entries"
            if N > n else "")
    where = (f"modal coordinates z (x_m = T z, blocks {'+'.join(str(b) for b in realization['blocks'])}{lift})"
             if modal else "the design's coordinates")
    return [
        f"fixed point: Theta resolution 2^-{ftheta} = {math.ldexp(1.0, -ftheta):.3g}; an update at 10 % of the x_m "
        f"bound is lost below |S1 e_y| = {math.ldexp(1.0, -ftheta) / max(typical, 1e-300):.3g}",
        f"fixed point: largest relative coefficient quantisation error {worst:.3g} (of the row's largest); "
        f"x_m rounding error (CRM rows, given their inputs) within [{', '.join(f'{e:.2g}' for e in xm_err)}]",
        f"fixed point: formats y Q{31 - fy}.{fy}, z_cmd Q{31 - fz}.{fz}, u Q{31 - fu}.{fu}, "
        f"Theta Q{31 - ftheta}.{ftheta}",
        (f"fixed point: CRM state in {where}: its box is invariant under the step (rho(|A_zz|) < 1), "
         f"{box_ratio:.3g} x the states reachable from 0 at most" if invariant else
         f"fixed point: CRM state in {where}: no box is invariant under the step's interval arithmetic "
         f"(rho(|A_zz|) {'= %.6g' % fm.box_rho if fm.box_rho is not None else '>= 1'}: a pole pair damped too "
         f"lightly for a box, even of its polygon of {LIFT_MAX} directions): state bound from the states "
         "reachable from 0 (a one-step proof cannot carry it from step to step)"),
    ]


def _control_row(j: int, kx: np.ndarray, F: dict, B: dict, fu: int, ftheta: int, theta_max: float) -> Row:
    """Control law row of u_j: Kx coefficients plus room for sum_i (Theta_ij xn_i) >> shift_i.

    The accumulator format is F_u + S. S must let every Kx coefficient fit int32, the Theta products be
    aligned by right shifts (S <= F_theta + F_xo_i - F_u), and the accumulator hold
    sum |Kx_ij| |xn_i| + theta_max ||x_m||_2 below 2^61 (x_m: ``xo``, T z; the state itself in the design's
    coordinates).
    """
    n = len(F["xo"])                    # x_m entries (kx reads the N >= n state entries)
    xm_lsb = [b + math.ldexp(1.0, -f) for b, f in zip(B["xo"], F["xo"])]
    theta_bound = theta_max * math.sqrt(math.fsum(v * v for v in xm_lsb)) + n
    s_theta = min(ftheta + F["xo"][i] - fu for i in range(n))
    # xn[i] for i < n is x_m[i]: the same format and bound.
    xm = {"xn": F["xm"]}, {"xn": B["xm"]}
    return _row(("u", j), [(c, ("xn", i)) for i, c in enumerate(kx)], xm[0], xm[1], fu, extra_bound=theta_bound,
                cap=s_theta, fine=False, what="control-law row")
