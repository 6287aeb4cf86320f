"""The design-time flight check: the discrete flight code flown against the design's linear plant.

What flies: the step of the flight code as designed (:class:`generator.codegen.reference.FloatBatch`, operation
for operation the float64 model the generated C is held to), at the design's rate, with adaptation off
(baseline) and on, against the design plant (Ap, Bp, Cp) by an exact zero-order hold, every surface's effect
scaled by the control effectiveness. The flight code's own limiter keeps each surface within the design's
position and rate limits (the actuators'), around the trim the design file states (``<surface>_trim_deg`` in
[condition]; 0 where it states none). Outputs are perturbations from trim.

Flights, per regulated output: command steps of 25, 50 and 100 % of the command range, toward ``cmd_max`` and
toward ``cmd_min``, at the nominal effectiveness and at the design's uncertainty
(``requirements.effectiveness``, 50 % by default), baseline and adaptive: 24 flights of
``requirements.duration_s`` per regulated output (by default six times the settling time of the nominal linear
loop, 8 to 30 s), flown as one batch; the batch ends early once every flight has been at rest for 1 s (output
and surfaces within 0.2 % of the step and of the travel), and a flight still swinging at its end is flown again for
30 s, so that a limit cycle is told from a slow settling.

What is measured of each flight, on the regulated output z against the command r (a simulated criterion):

* holdable: the steady state of the linear closed loop at that command (no limits) keeps every surface within its
  limits, trim included; a step that is not asks for more than the surfaces have at that effectiveness;
* diverged: a measured output leaves its declared range, or |z - r| ends above 3 |r|;
* limit cycle: over the last quarter of the flight z swings by more than 10 % of |r| peak to peak and crosses its
  mean at least 4 times, or a surface swings over more than 10 % of its travel there and crosses its mean at least
  4 times (a response still converging does not cross);
* not settled: no limit cycle, but z still swings by more than 10 % of |r| over the last quarter;
* steady-state error: the mean of z over the last tenth, against r (% of |r|);
* settling time: the last time z is outside 5 % of |r| around r; overshoot: z beyond r in the step's direction, %
  of |r|.

A flight fails when its step is holdable and it diverges, cycles, does not settle or ends more than 2 % from its
command; a step
that is not holdable fails as such (the command range asks for more than the surfaces have under the design's
uncertainty). ``requirements.overshoot_pct`` and ``settling_s``, when given, apply to the flights at the nominal
effectiveness. What the check does not model: actuator and sensor dynamics, computation delay, the nonlinear
plant, cross-coupling between axes (the SIL flies those).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

FRACTIONS = (0.25, 0.5, 1.0)
SETTLE_BAND = 0.05
SS_ERROR_MAX = 0.02
CYCLE_SWING = 0.10
CYCLE_CROSSINGS = 4
SURFACE_SWING = 0.10
DIVERGED_FACTOR = 3.0
LONG_FLIGHT_S = 30.0          # a flight still swinging at its end is flown again this long
QUIET = 0.002                 # a flight whose output and surfaces move less than this share of the step and
QUIET_WINDOW_S = 1.0          # of the travel over this window, from QUIET_FROM_S on, is at rest: when every
QUIET_FROM_S = 2.0            # flight of the batch is, the batch ends there


@dataclass(frozen=True)
class Flight:
    output: int
    fraction: float
    sign: int                 # +1 toward cmd_max, -1 toward cmd_min
    effectiveness: float
    adaptive: bool


def trim_of(design: dict, axis: str) -> np.ndarray:
    """The surfaces' trim (deg) the design file states in [condition] (``<surface>_trim_deg``), 0 elsewhere."""
    cond = design.get("condition", {}) or {}
    names = [s["name"] for s in design["axes"][axis]["signals"]["inputs"]]
    return np.array([float(cond.get(f"{n}_trim_deg", 0.0)) for n in names])


def steady_state(d, effectiveness: float, r: np.ndarray, u_trim: np.ndarray):
    """(x_c, u) of the linear closed loop (design plant with ``effectiveness``, the discrete flight code without
    limits or adaptation) at rest under the constant command ``r`` (u: the total command), or None
    (:func:`generator.codegen.discretize.steady_state`)."""
    from .codegen.discretize import steady_state as rest, zoh

    Phi, Gam = zoh(d.Ap, d.Bp * effectiveness, d.T)
    return rest(d.Ad, d.Bd, d.E, d.Dz, d.Kx, Phi, Gam, d.Cp, r, u_trim)


def nominal_settling_s(d, Cpz: np.ndarray, horizon_s: float) -> float:
    """The longest settling time (5 % band) of the regulated outputs' step responses of the nominal linear closed
    loop (design plant, discrete flight code, no limits, no adaptation), over ``horizon_s``."""
    from .codegen.discretize import zoh

    n_e, ell, m, n_p, nc = d.n_e, d.ell, d.m, d.n_p, d.n + d.n_e
    Phi, Gam = zoh(d.Ap, d.Bp, d.T)
    Kc = np.hstack([d.Kx.T, np.zeros((m, n_e))])
    Bz, By, Bv = d.Bd[:, :n_e], d.Bd[:, n_e:n_e + ell], d.Bd[:, n_e + ell:]
    # one step as one matrix over [x_p; x_c; u_prev] with the command as input (u = Kc x_c[k+1], as the step)
    Ac = np.hstack([(By - Bv @ d.E) @ d.Cp, d.Ad, -Bv @ d.Dz])
    A = np.vstack([np.hstack([Phi, np.zeros((n_p, nc + m))]) + Gam @ Kc @ np.hstack([np.zeros((nc, 0)), Ac]),
                   np.hstack([np.zeros((nc, 0)), Ac]), Kc @ Ac])
    B = np.vstack([Gam @ Kc @ (Bz + Bv), Bz + Bv, Kc @ (Bz + Bv)])
    C = np.hstack([Cpz, np.zeros((n_e, nc + m))])
    steps = int(round(horizon_s / d.T))
    X = np.zeros((n_p + nc + m, n_e))            # the responses to unit steps of each command, side by side
    last = np.zeros(n_e, dtype=int)
    with np.errstate(all="ignore"):
        for k in range(steps):
            X = A @ X + B
            last[~(np.abs(np.einsum("ij,ji->i", C, X) - 1.0) <= SETTLE_BAND)] = k + 1
    return float(np.max(last)) * d.T


def flights(d, effectiveness: float) -> list[Flight]:
    return [Flight(j, f, s, e, a) for j in range(d.n_e) for f in FRACTIONS for s in (1, -1)
            for e in (1.0, effectiveness) for a in (False, True)]


def fly(d, cases: list[Flight], duration_s: float, u_trim: np.ndarray, Cpz: np.ndarray,
        delay_steps: np.ndarray | None = None):
    """Fly every case at once; returns (t, z of the commanded output [steps x B], r [B], u [steps x B x m],
    left_range [B]: a measured output left its declared range). ``delay_steps`` (per flight, whole samples):
    the plant sees the flight code's command that many steps late (at trim before the first one arrives)."""
    from .codegen.discretize import zoh
    from .codegen.reference import FloatBatch

    B, steps = len(cases), max(1, int(round(duration_s / d.T)))
    model = FloatBatch(d, B)
    model.set_trim(np.tile(u_trim, (B, 1)))
    r = np.zeros((B, d.n_e))
    for b, c in enumerate(cases):
        r[b, c.output] = c.fraction * (d.z_max[c.output] if c.sign > 0 else d.z_min[c.output])
    adapt = np.array([c.adaptive for c in cases])
    plants = {e: zoh(d.Ap, d.Bp * e, d.T) for e in sorted({c.effectiveness for c in cases})}
    PhiT = np.stack([plants[c.effectiveness][0].T for c in cases])      # B x n_p x n_p
    GamT = np.stack([plants[c.effectiveness][1].T for c in cases])      # B x m x n_p
    x = np.zeros((B, d.n_p))
    Z = np.empty((steps, B))
    U = np.empty((steps, B, d.m))
    left = np.zeros(B, dtype=bool)
    CpzB = Cpz[[c.output for c in cases]]                          # each flight's commanded output row
    mag = np.abs(r[np.arange(B), [c.output for c in cases]])
    span = d.u_max - d.u_min
    window, every, earliest = int(round(QUIET_WINDOW_S / d.T)), int(round(0.25 / d.T)), int(round(QUIET_FROM_S / d.T))
    line = None
    lag = np.zeros(B, dtype=int)                 # per flight, the input delay in whole steps
    if delay_steps is not None and np.any(delay_steps):
        lag = np.asarray(delay_steps, dtype=int)
        depth = int(lag.max()) + 1
        line = np.tile(np.asarray(u_trim, dtype=float), (depth, B, 1))
    with np.errstate(all="ignore"):
        for k in range(steps):
            if k >= earliest and k % every == 0:
                # every flight at rest (or departed) for a while: the rest of the flight would repeat it
                quiet = ((np.ptp(Z[k - window:k], axis=0) <= QUIET * mag)
                         & np.all(np.ptp(U[k - window:k], axis=0) <= QUIET * span, axis=1))
                if np.all(quiet | left):
                    steps = k
                    Z, U = Z[:k], U[:k]
                    break
            y = x @ d.Cp.T
            out = ~((y >= d.y_min) & (y <= d.y_max)).all(axis=1)
            if out.any():               # a departure: the outcome is decided; stop that plant before it overflows
                left |= out
                x[out] = 0.0
                y[out] = 0.0
            u, _ = model.step(y, r, adapt, status=False)
            U[k] = u
            if line is not None:
                line[k % depth] = u
                u = line[(k - lag) % depth, np.arange(B)]
            x = np.einsum("bi,bij->bj", x, PhiT) + np.einsum("bi,bij->bj", u - u_trim, GamT)
            Z[k] = np.einsum("bi,bi->b", x, CpzB)
    return np.arange(1, steps + 1) * d.T, Z, r[np.arange(B), [c.output for c in cases]], U, left


def _crossings(e: np.ndarray) -> int:
    c = e - np.mean(e)
    return int(np.count_nonzero(np.signbit(c[1:]) != np.signbit(c[:-1])))


def evaluate(d, case: Flight, t, z, r: float, u, left: bool, holdable: bool, span: np.ndarray) -> dict:
    """The measures of one flight (module docstring) and its outcome."""
    mag = abs(r)
    e = z - r
    tail = z[int(0.9 * z.size):]
    quarter = slice(int(0.75 * z.size), None)
    finite = bool(np.all(np.isfinite(z)))
    ss = float((np.mean(tail) - r) / mag) if finite else math.inf
    diverged = left or not finite or abs(e[-1]) > DIVERGED_FACTOR * mag
    swing = float(np.ptp(z[quarter])) / mag if finite else math.inf
    surf = np.ptp(u[quarter], axis=0) / span if finite else np.full(span.size, math.inf)
    cycle = not diverged and ((swing > CYCLE_SWING and _crossings(z[quarter]) >= CYCLE_CROSSINGS)
                              or any(surf[i] > SURFACE_SWING and _crossings(u[quarter, i]) >= CYCLE_CROSSINGS
                                     for i in range(span.size)))
    surf = float(np.max(surf))
    outside = np.nonzero(~(np.abs(e) <= SETTLE_BAND * mag))[0]
    settle = None if outside.size and outside[-1] == z.size - 1 else (float(t[outside[-1]]) if outside.size else 0.0)
    over = float(np.max(z * math.copysign(1.0, r)) - mag) / mag * 100.0 if finite else math.inf
    if not holdable:
        outcome = "not holdable"
    elif diverged:
        outcome = "diverged"
    elif cycle:
        outcome = "limit cycle"
    elif swing > CYCLE_SWING:
        outcome = "not settled"
    elif abs(ss) > SS_ERROR_MAX:
        outcome = "steady-state error"
    else:
        outcome = "ok"
    return {"output": case.output, "fraction": case.fraction, "command": r, "effectiveness": case.effectiveness,
            "adaptive": case.adaptive, "holdable": holdable, "outcome": outcome,
            "steady_state_error_pct": None if diverged else 100.0 * ss,
            "overshoot_pct": None if diverged else max(over, 0.0),
            "settling_s": None if diverged else settle,
            "swing_pct": None if diverged else 100.0 * swing, "surface_swing_pct": None if diverged else 100.0 * surf}


def check_axis(design: dict, axis: str, d=None) -> dict:
    """The flight check of one axis of a design object (or record): every flight's measures and outcome, the
    failures as sentences, and ``ok``."""
    from .codegen import discretize

    ax = design["axes"][axis]
    req = ax.get("requirements") or {}
    unc = float(req.get("effectiveness", 0.5))
    d = d or discretize.build(design, axis)
    u_trim = trim_of(design, axis)
    Cpz = np.array(ax["Cpz"], dtype=float)
    duration = req.get("duration_s")
    if duration is None:                # six times the nominal loop's settling, 8 to 30 s
        duration = min(30.0, max(8.0, 6.0 * nominal_settling_s(d, Cpz, horizon_s=5.0)))
    cases = flights(d, unc)
    t, Z, R, U, left = fly(d, cases, duration, u_trim, Cpz)
    span = d.u_max - d.u_min
    # A flight still swinging at the end is flown again, longer, to tell a limit cycle from a slow settling.
    again = [b for b, c in enumerate(cases) if not left[b] and np.all(np.isfinite(Z[:, b]))
             and np.ptp(Z[int(0.75 * Z.shape[0]):, b]) > CYCLE_SWING * abs(R[b])]
    long = {}
    if again and duration < LONG_FLIGHT_S:
        t2, Z2, R2, U2, left2 = fly(d, [cases[b] for b in again], LONG_FLIGHT_S, u_trim, Cpz)
        long = {b: (Z2[:, i], U2[:, i, :], bool(left2[i])) for i, b in enumerate(again)}
    names = [s["name"] for s in ax["signals"]["regulated"]]
    units = [s["unit"] for s in ax["signals"]["regulated"]]
    surfaces = [s["name"] for s in ax["signals"]["inputs"]]
    results, failures, holds = [], [], {}
    for b, c in enumerate(cases):
        key = (c.output, c.fraction, c.sign, c.effectiveness)
        if key not in holds:
            rv = np.zeros(d.n_e)
            rv[c.output] = R[b]
            ss = steady_state(d, c.effectiveness, rv, u_trim)
            holds[key] = ss is not None and bool(np.all(ss[1] >= d.u_min) and np.all(ss[1] <= d.u_max))
            if ss is not None and not holds[key] and not c.adaptive:
                worst = int(np.argmax(np.maximum(ss[1] - d.u_max, d.u_min - ss[1])))
                failures.append(f"{names[c.output]} step {R[b]:+.4g} {units[c.output]} ({c.fraction:.0%} of the "
                                f"command range) at {c.effectiveness:.0%} effectiveness needs {surfaces[worst]} "
                                f"at {ss[1][worst]:.1f} deg in steady state (limits {d.u_min[worst]:g} to "
                                f"{d.u_max[worst]:g}): not holdable")
            elif ss is None and not c.adaptive:
                failures.append(f"{names[c.output]} step {R[b]:+.4g} {units[c.output]} at {c.effectiveness:.0%} "
                                "effectiveness: the linear closed loop has no steady state")
        if b in long:
            res = evaluate(d, c, t2, long[b][0], float(R[b]), long[b][1], long[b][2], holds[key], span)
        else:
            res = evaluate(d, c, t, Z[:, b], float(R[b]), U[:, b, :], bool(left[b]), holds[key], span)
        results.append(res)
        if res["outcome"] not in ("ok", "not holdable"):
            failures.append(f"{names[c.output]} step {R[b]:+.4g} {units[c.output]} ({c.fraction:.0%}), "
                            f"{c.effectiveness:.0%} effectiveness, {'adaptive' if c.adaptive else 'baseline'}: "
                            f"{res['outcome']}" + (f" ({res['steady_state_error_pct']:+.1f} % of the step)"
                                                   if res["outcome"] == "steady-state error" else ""))
    for req_key in ("overshoot_pct", "settling_s"):
        limit = req.get(req_key)
        if limit is None:
            continue
        for res in results:
            if res["effectiveness"] != 1.0 or res["outcome"] != "ok":
                continue
            val = res[key]
            if val is None or val > limit:
                what = "overshoot" if key == "overshoot_pct" else "settling time"
                failures.append(f"{names[res['output']]} step {res['command']:+.4g} ({res['fraction']:.0%}), "
                                f"{'adaptive' if res['adaptive'] else 'baseline'}: {what} "
                                f"{'never' if val is None else f'{val:.3g}'} against the requirement {limit:g}")
    return {"flights": results, "failures": failures, "ok": not failures, "effectiveness": unc,
            "flown_again_s": LONG_FLIGHT_S if long else None,
            "duration_s": float(duration), "trim_deg": u_trim.tolist(), "surfaces": surfaces, "outputs": names}
