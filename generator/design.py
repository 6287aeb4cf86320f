"""The whole synthesis of a design file, as one JSON-ready object (what `crmgen design --json` writes).

Layout of the object (matrices as lists of rows, infinite margins as null)::

    {"vehicle", "design_file", "design_sha256", "rate_hz", "crmgen_version", "certificate_ok",
     "axes": {AXIS: {"A","B","C","Bcmd": augmented matrices, "Kx","S1","L","P","X","U","Q": matrices,
                     "lqr": {"Q", "R"}: the LQR weights the synthesis used for Kx (full matrices),
                     "Cpz","Dpz", "prefix", "signals": {...}, "adaptive": {...},
                     "margins": {"state_feedback", "output_feedback", "classical", "classical_output_feedback"},
                     "sampled_margins": {"singular_value", "classical", "state_feedback": {...}},
                     "robustness": {"state_feedback"|"output_feedback": {"continuous"|"sampled": R}}
                         (disk margins, margins at the plant output, peaks of S and T, delay margin:
                          generator/robustness.py),
                     "checks": {NAME: {"value", "ok"}}, "figures": {NAME: value}, "certificate_ok": bool,
                     "zeros": [[re, im]...], "warnings": [str], "timing_s": {...}}}}

Downstream code (codegen, SIL) consumes only this object; it never re-runs the synthesis its own way.
"""

from __future__ import annotations

import math
import time
from pathlib import Path
from typing import Any

import numpy as np

from . import __version__
from . import certificate, linsys, margins, model, synthesis
from .errors import CrmgenError


def _mat(M: np.ndarray) -> list[list[float]]:
    return [[float(x) for x in row] for row in np.atleast_2d(M)]


def _finite_or_none(x):
    if isinstance(x, list):
        return [_finite_or_none(v) for v in x]
    if isinstance(x, dict):
        return {k: _finite_or_none(v) for k, v in x.items()}
    if isinstance(x, float) and not np.isfinite(x):
        return None
    return x


def _signal(s: model.Signal) -> dict[str, Any]:
    out: dict[str, Any] = {"name": s.name, "unit": s.unit}
    for key in ("min", "max", "rate_max"):
        if getattr(s, key) is not None:
            out[key] = getattr(s, key)
    return out


def design_axis(ax: model.Axis) -> dict[str, Any]:
    """Synthesise one axis: assumptions, LQR, nine steps, LMI, certificate, margins."""
    t_all = time.perf_counter()
    aug = linsys.augment(ax)
    t0 = time.perf_counter()
    assumptions = linsys.check_assumptions(ax, aug)
    t_checks = time.perf_counter() - t0
    crm = synthesis.synthesise(ax, aug)
    t0 = time.perf_counter()
    checks = dict(assumptions.checks)
    cert, figures = certificate.certify(aug.A, aug.B, aug.C, crm.Kx, crm.S1, crm.L, crm.P, crm.Q)
    checks.update(cert)
    t_cert = time.perf_counter() - t0
    t0 = time.perf_counter()
    sf_loop = margins.state_feedback_loop(aug.A, aug.B, crm.Kx)
    of_loop = margins.output_feedback_loop(aug.A, aug.B, aug.C, crm.Kx, crm.L)
    mg = {
        "state_feedback": margins.singular_value_margins(sf_loop),
        "output_feedback": margins.singular_value_margins(of_loop),
        "classical": margins.classical_margins(sf_loop),
        "classical_output_feedback": margins.classical_margins(of_loop),
    }
    t_margins = time.perf_counter() - t0
    warnings = list(assumptions.warnings) + list(crm.warnings)
    if crm.solver.get("retries"):
        warnings.append("LMI (18): solved on retry (" + "; ".join(crm.solver["retries"]) + "), with strictness "
                        f"margin {crm.solver['strictness_margin_rel']:g} and the {crm.solver['objective_used']} "
                        "objective")
    if not cert["cond_P"]["ok"]:
        warnings.append(f"cond(P) = {cert['cond_P']['value']:.3g}: the SPR certificate is at the edge of double "
                        "precision (expected for the lateral Appendix data as printed, docs/paper.md)")
    if crm.L_target is not None:
        rel = float(np.linalg.norm(crm.L - crm.L_target) / np.linalg.norm(crm.L_target))
        if rel > 1e-3:
            warnings.append(f"L objective: the Kalman target violates LMI (18); L is {rel:.3g} (relative) away "
                            f"from it (||L|| = {np.linalg.norm(crm.L, 2):.3g}, ||L_KF|| = "
                            f"{np.linalg.norm(crm.L_target, 2):.3g})")
    cert_ok = all(item["ok"] for item in checks.values())
    timing = {"assumptions": t_checks, **crm.timing_s, "certificate": t_cert, "margins": t_margins,
              "total": time.perf_counter() - t_all}
    timing["synthesis"] = crm.timing_s["lqr"] + crm.timing_s["nine_steps"] + crm.timing_s["lmi"]
    return {
        "prefix": ax.prefix,
        "requirements": ax.requirements.as_dict(),
        "A": _mat(aug.A), "B": _mat(aug.B), "C": _mat(aug.C), "Bcmd": _mat(aug.Bcmd),
        "Cpz": _mat(ax.Cpz), "Dpz": _mat(ax.Dpz),
        "Kx": _mat(crm.Kx), "S1": _mat(crm.S1), "L": _mat(crm.L), "P": _mat(crm.P), "X": _mat(crm.X),
        "lqr": {"Q": _mat(ax.lqr_Q), "R": _mat(ax.lqr_R)},
        "U": _mat(crm.U), "Q": _mat(crm.Q), "Q_eps": _mat(crm.Q_eps), "A32": _mat(crm.A32),
        "L_target": None if crm.L_target is None else _mat(crm.L_target),
        "signals": {"states": [_signal(s) for s in ax.states], "inputs": [_signal(s) for s in ax.inputs],
                    "outputs": [_signal(s) for s in ax.outputs],
                    "regulated": [{"name": s.name, "unit": s.unit, "cmd_min": s.min, "cmd_max": s.max}
                                  for s in ax.regulated]},
        "adaptive": {"gamma": _mat(ax.gamma), "lambda_sign": [float(x) for x in ax.lambda_sign],
                     "theta_max": ax.theta_max, "deadzone": ax.deadzone, "omega": ax.omega},
        "tuning": {"remark4": crm.remark4, "L_objective": ax.L_objective, "kalman_q": ax.kalman_q,
                   "q_eps_factor": ax.q_eps_factor, "lmi_margin": crm.lmi_margin, "solver": crm.solver},
        "zeros": [[float(z.real), float(z.imag)] for z in assumptions.zeros],
        "margins": _finite_or_none(mg),
        "reference": _finite_or_none(ax.reference),
        "checks": _finite_or_none(checks),
        "figures": _finite_or_none(figures),
        "certificate_ok": bool(cert_ok),
        "warnings": warnings,
        "timing_s": timing,
    }


def design_name(path: str | Path) -> str:
    """The design file as generated code, records and reports name it: its file name. Neither the folder it lies
    in nor the working directory reaches a generated file (the same design gives the same bytes wherever it
    is); the design's SHA-256 says which design it is."""
    return Path(path).name


def design_vehicle(vehicle: model.Vehicle, requirements: bool = True) -> dict[str, Any]:
    """Synthesise every axis of a validated design file (axes in file order; JSON is written sorted), then hold
    each to its requirements (:func:`verify_axis`; ``requirements=False``: the paper's synthesis and certificate
    only, as the property tests check them on random plants)."""
    axes = {name: design_axis(ax) for name, ax in vehicle.axes.items()}
    out = {
        "vehicle": vehicle.vehicle,
        "description": vehicle.description,
        "design_file": design_name(vehicle.path),
        "design_sha256": vehicle.sha256,
        "rate_hz": vehicle.rate_hz,
        "condition": vehicle.condition,
        **({"plant": vehicle.plant} if vehicle.plant else {}),   # the nonlinear plant the SIL rebuilds
        "crmgen_version": __version__,
        "axes": axes,
    }
    for name in axes if requirements else ():
        verify_axis(out, name)
    out["certificate_ok"] = all(a["certificate_ok"] for a in axes.values())
    return out


def _margin_text(mg: dict) -> tuple[float, float, float]:
    lo, hi = mg["gain_margin_db"]
    pm = mg["phase_margin_deg"]
    return (-math.inf if lo is None else lo, math.inf if hi is None else hi, math.inf if pm is None else pm)


def verify_axis(design: dict[str, Any], name: str) -> None:
    """Hold a synthesised axis to its requirements (model.Requirements), in its entry of ``design``: the
    loop-at-a-time margins at each surface (continuous, and of the sampled loop the flight code makes), the
    design-time flight check (generator/flightcheck.py) and the trim's headroom. What is set to fail becomes a
    certificate item (``margin_requirement``, ``flight_check``); the rest, and every shortfall, a warning. Adds
    ``sampled_margins`` (the flight code's output-feedback loop; ``state_feedback``: the LQR loop sampled),
    ``robustness`` (generator/robustness.py), ``flight_check`` and ``trim_headroom`` to the entry."""
    from . import flightcheck
    from .codegen import discretize

    from . import robustness

    ax = design["axes"][name]
    req = ax["requirements"]
    t0 = time.perf_counter()
    try:
        d = discretize.build(design, name)
    except CrmgenError as exc:          # no flight code can be made: the flight check cannot fly (codegen says why)
        ax["warnings"].append(f"flight check not flown: {exc}")
        ax["flight_check"] = None
        ax["robustness"] = robustness.axis_robustness(ax, design["rate_hz"], None)
        return
    loop = discretize.check_closed_loop(d, force=True)
    ax["sampled_margins"] = dict(loop.margins["discrete"]) if loop.ok else None
    if ax["sampled_margins"] is not None:
        A, B, Kx = (np.array(ax[k], dtype=float) for k in ("A", "B", "Kx"))
        sf = discretize.sampled_state_feedback_loop(A, B, Kx, 1.0 / design["rate_hz"])
        pick = lambda mg: {"gain_margin_db": mg["gain_margin_db"], "phase_margin_deg": mg["phase_margin_deg"]}
        ax["sampled_margins"]["state_feedback"] = {"singular_value": pick(margins.singular_value_margins(sf)),
                                                   "classical": pick(margins.classical_margins(sf))}
    t1 = time.perf_counter()
    ax["robustness"] = robustness.axis_robustness(ax, design["rate_hz"], d)
    ax["timing_s"]["robustness"] = time.perf_counter() - t1
    short, worst_gm = [], math.inf
    kinds = (("continuous", ax["margins"]["classical_output_feedback"]),
             ("sampled", ax["sampled_margins"]["classical"] if ax["sampled_margins"] else None))
    for label, mg in kinds:
        if mg is None:
            short.append(f"{label}: the sampled loop at {design['rate_hz']:g} Hz is unstable")
            worst_gm = -math.inf
            continue
        lo, hi, pm = _margin_text(mg)
        worst_gm = min(worst_gm, -lo, hi)
        if lo > -req["gain_margin_db"] or hi < req["gain_margin_db"] or pm < req["phase_margin_deg"]:
            short.append(f"{label} [{lo:+.1f}, {hi:+.1f}] dB, {pm:.1f} deg")
    if req["margins"] == "fail":
        ax["checks"]["margin_requirement"] = {"value": None if not math.isfinite(worst_gm) else float(worst_gm),
                                              "ok": not short}
    if short:
        ax["warnings"].append(f"margins below the requirement of +-{req['gain_margin_db']:g} dB and "
                              f"{req['phase_margin_deg']:g} deg (output feedback, loop at a time at each surface): "
                              + "; ".join(short))
    fc = flightcheck.check_axis(design, name, d)
    ax["flight_check"] = fc
    if req["flight_check"] == "fail":
        ax["checks"]["flight_check"] = {"value": float(len(fc["failures"])), "ok": fc["ok"]}
    for f in fc["failures"]:
        ax["warnings"].append(f"flight check: {f}")
    headroom = []
    for i, s in enumerate(ax["signals"]["inputs"]):
        trim = fc["trim_deg"][i]
        share = max(trim / s["max"] if trim > 0 else 0.0, trim / s["min"] if trim < 0 else 0.0)
        headroom.append({"surface": s["name"], "trim_deg": trim, "share": share})
        if share > req["trim_headroom"]:
            ax["warnings"].append(f"trim: {s['name']} at {trim:+.2f} deg uses {share:.0%} of its travel on that side "
                                  f"(more than {req['trim_headroom']:.0%})")
    ax["trim_headroom"] = headroom
    ax["certificate_ok"] = all(item["ok"] for item in ax["checks"].values())
    ax["timing_s"]["requirements"] = time.perf_counter() - t0


def run(path: str | Path, requirements: bool = True) -> dict[str, Any]:
    """Load, validate and synthesise a design file, and hold it to its requirements (see design_vehicle).
    Raises CrmgenError subclasses on bad input."""
    return design_vehicle(model.load(path), requirements)
