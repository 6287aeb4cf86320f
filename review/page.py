"""The design review page: a model of every table and figure (numbers formatted here, with the place in the
inputs each comes from), rendered by Jinja2 into one self-contained ``index.html``.

Every number in a table carries ``data-src="KIND:KEY:PATH"`` naming where it was read (``design::axes.lateral.
checks.cond_P.value``, ``manifest:float32:axes...``, ``metrics:a_nominal_baseline:phi_rmse_deg``, ``campaign:
ghv_roll45:controllers.baseline.loss_rate``), so that a test can compare the page with its inputs. Numbers the
report computes itself (open-loop poles, matrix norms) carry no ``data-src`` and say so.
"""

from __future__ import annotations

import base64
import html
import math
import mimetypes
import re
from dataclasses import dataclass
from pathlib import Path

import jinja2
import numpy as np

from generator import __version__, certificate, linsys, resources
from generator.errors import CrmgenError

from . import figures, inputs

TEMPLATE = resources.package_folder("review", "report.html.j2")


def num(x, src: str | None = None, spec: str = ".4g", none: str = "none", calc: str | None = None) -> dict:
    """A table cell: the number as shown and where it came from (``src``), or for a number the report computes
    how (``calc``, "KIND:ARGS": sub:A|B is B - A, pow2neg:A is 2^-A, per:A is 1e6 / A, norm2:M and cond:M of a
    matrix, damp:AXIS:SET:FIELD a closed-loop pole's, count:AXIS:WHAT the controller's size,
    bytes:NUMERIC:PATH a file's size, blank an empty place). Integers exactly, floats to
    ``spec``."""
    if x is None:
        text = none
    elif isinstance(x, bool):
        text = "yes" if x else "no"
    elif isinstance(x, int):
        text = str(x)
    else:
        text = format(float(x) + 0.0, spec)    # + 0.0: a negative zero shows as 0
    return {"text": text, "src": src, "calc": calc}


def _gm(pair, src: str | None, spec: str = "+.2f") -> list[dict]:
    """Gain-margin interval cells; None is an infinite bound (-inf below, +inf above)."""
    lo, hi = pair if pair is not None else (None, None)
    return [num(lo, src and f"{src}.0", spec, "-inf"), num(hi, src and f"{src}.1", spec, "+inf")]


def data_uri(path: Path) -> str:
    """The file inlined as a data: URI (the page loads nothing beside itself)."""
    mime = mimetypes.guess_type(path.name)[0] or "application/octet-stream"
    return f"data:{mime};base64," + base64.b64encode(path.read_bytes()).decode("ascii")


def markdown_html(path: Path) -> str:
    """A report another stage wrote in Markdown, as HTML, its local images inlined (a missing one named)."""
    import markdown

    body = markdown.markdown(path.read_text(encoding="utf-8"), extensions=["tables", "fenced_code"])

    def inline(m: re.Match) -> str:
        src = html.unescape(m.group(2))
        f = path.parent / src
        if re.match(r"^[a-z]+:", src) or not f.is_file():
            return f'<span class="missing">[image {html.escape(src)} not found beside {html.escape(path.name)}]</span>'
        return f'<img{m.group(1)}src="{data_uri(f)}"{m.group(3)}>'

    body = re.sub(r'<img\b([^>]*?)\bsrc="([^"]*)"([^>]*)>', inline, body)
    # links to other files of the build would leave the page: keep their text, drop the target
    return re.sub(r'<a\b[^>]*href="(?!#)[^"]*"[^>]*>(.*?)</a>', r"\1", body, flags=re.S)


@dataclass
class Figure:
    name: str
    caption: str
    svg: str


@dataclass
class Inputs:
    design_arg: str
    sil: str | None = None
    campaign: str | None = None
    verify: str | None = None


def _augmented(ax: dict) -> tuple[list[tuple[str, str]], list[tuple[str, str]]]:
    """(name, unit) of the augmented state x = [x_p; x_e] and output y = [y_p; x_e] (eqs. 3-4)."""
    sig = ax["signals"]
    xe = [(f"x_e {r['name']}", f"{r['unit']}*s") for r in sig["regulated"]]
    return ([(s["name"], s["unit"]) for s in sig["states"]] + xe,
            [(s["name"], s["unit"]) for s in sig["outputs"]] + xe)


def _state_names(ax: dict) -> tuple[list[str], list[str]]:
    states, outputs = _augmented(ax)
    return [f"{n} [{u}]" for n, u in states], [f"{n} [{u}]" for n, u in outputs]


def _matrix(ax_name: str, ax: dict, key: str, rows: list[str], cols: list[str]) -> dict:
    M = ax[key]
    return {"name": key, "cols": cols,
            "rows": [{"label": rows[i], "cells": [num(v, f"design::axes.{ax_name}.{key}.{i}.{j}")
                                                  for j, v in enumerate(r)]} for i, r in enumerate(M)]}


def _eig_text(eigs: np.ndarray) -> str:
    z = sorted(eigs, key=lambda v: (v.real, v.imag))
    return ", ".join(f"{v.real:.4g}" + (f" {'+' if v.imag >= 0 else '-'} {abs(v.imag):.4g}j" if abs(v.imag) > 1e-12
                                        else "") for v in z)


def _check_rows(ax_name: str, ax: dict, criteria: dict, keys: list[str]) -> list[dict]:
    return [{"name": k, "value": num(ax["checks"][k]["value"], f"design::axes.{ax_name}.checks.{k}.value"),
             "criterion": criteria.get(k, "criterion not documented by the generator"),
             "ok": ax["checks"][k]["ok"]} for k in keys]


MARGIN_ROWS = (("state feedback, singular value", "state_feedback", "state_feedback"),
               ("output feedback, singular value", "output_feedback", "output_feedback"),
               ("state feedback, loop at a time", "classical", "classical"),
               ("output feedback, loop at a time", "classical_output_feedback", None))


def _margin_rows(ax_name: str, ax: dict) -> list[dict]:
    ref = ax.get("reference") or {}
    rows = []
    for label, key, refkey in MARGIN_ROWS:
        mg = ax["margins"][key]
        src = f"design::axes.{ax_name}.margins.{key}"
        r = ref.get(refkey) if refkey else None
        rsrc = f"design::axes.{ax_name}.reference.{refkey}"
        rows.append({"label": label,
                     "ours": _gm(mg["gain_margin_db"], f"{src}.gain_margin_db")
                     + [num(mg["phase_margin_deg"], f"{src}.phase_margin_deg", ".2f", "inf")],
                     "ref": (_gm(r["gain_margin_db"], f"{rsrc}.gain_margin_db", "+.1f")
                             + [num(r["phase_margin_deg"], f"{rsrc}.phase_margin_deg", ".1f", "inf")]) if r else None,
                     "freq": [_freq(mg.get("w_alpha_rad_s"), f"{src}.w_alpha_rad_s"),
                              _freq(mg.get("w_beta_rad_s"), f"{src}.w_beta_rad_s")] if "alpha" in mg else None})
    # the flight code's sampled loop (the design object's, where the synthesis could discretise the axis)
    for kind, label in (("singular_value", "singular value"), ("classical", "loop at a time")):
        sm = (ax.get("sampled_margins") or {}).get(kind)
        if sm:
            src = f"design::axes.{ax_name}.sampled_margins.{kind}"
            rows.append({"label": f"output feedback, {label}, sampled (flight code's rate)",
                         "ours": _gm(sm["gain_margin_db"], f"{src}.gain_margin_db")
                         + [num(sm["phase_margin_deg"], f"{src}.phase_margin_deg", ".2f", "inf")],
                         "ref": None, "freq": None})
    return rows


def _requirement_rows(ax_name: str, ax: dict) -> list[dict]:
    """What the axis is held to besides the paper's certificate (the design object's requirements), the trim's
    headroom per surface, and the sampled loop's loop-at-a-time margins the margin requirement reads."""
    req, src = ax["requirements"], f"design::axes.{ax_name}"
    rows = [{"label": "margin level, loop at a time (continuous and sampled)",
             "cells": [num(req["gain_margin_db"], f"{src}.requirements.gain_margin_db", "g"),
                       num(req["phase_margin_deg"], f"{src}.requirements.phase_margin_deg", "g")],
             "note": f"dB, deg; below it the design {'fails' if req['margins'] == 'fail' else 'warns'}"},
            {"label": "control effectiveness flown by the flight check",
             "cells": [num(req["effectiveness"], f"{src}.requirements.effectiveness", "g")],
             "note": "beside 1; a failed flight "
                     + ("fails the certificate" if req["flight_check"] == "fail" else "warns")}]
    for key, what, unit in (("overshoot_pct", "largest overshoot of a flight-check step", "%"),
                            ("settling_s", "longest settling time (5 %) of a flight-check step", "s"),
                            ("duration_s", "flight-check flight duration", "s")):
        if req.get(key) is not None:
            rows.append({"label": what, "cells": [num(req[key], f"{src}.requirements.{key}", "g")],
                         "note": f"{unit}; the design file's requirement"})
    sm = ax.get("sampled_margins")
    if sm:
        rows.append({"label": "sampled loop, loop at a time",
                     "cells": _gm(sm["classical"]["gain_margin_db"], f"{src}.sampled_margins.classical.gain_margin_db")
                     + [num(sm["classical"]["phase_margin_deg"], f"{src}.sampled_margins.classical.phase_margin_deg",
                            ".2f", "inf")], "note": "GM low, GM high (dB), PM (deg) at the flight code's rate"})
    for i, t in enumerate(ax.get("trim_headroom") or []):
        rows.append({"label": f"trim of {t['surface']}",
                     "cells": [num(t["trim_deg"], f"{src}.trim_headroom.{i}.trim_deg", "+.2f"),
                               num(t["share"], f"{src}.trim_headroom.{i}.share", ".2f")],
                     "note": f"deg, share of that side's travel (warning above {req['trim_headroom']:g})"})
    return rows


def _flight_check_rows(ax_name: str, ax: dict) -> dict | None:
    """The design-time flight check's flights (generator/flightcheck.py), as the design object holds them."""
    fc = ax.get("flight_check")
    if not fc:
        return None
    src = f"design::axes.{ax_name}.flight_check.flights"
    rows = []
    for k, f in enumerate(fc["flights"]):
        rows.append({"output": fc["outputs"][f["output"]], "mode": "adaptive" if f["adaptive"] else "baseline",
                     "outcome": f["outcome"], "ok": f["outcome"] == "ok",
                     "cells": [num(f["command"], f"{src}.{k}.command", "+.4g"),
                               num(f["effectiveness"], f"{src}.{k}.effectiveness", "g"),
                               num(f["overshoot_pct"], f"{src}.{k}.overshoot_pct", ".1f", "-"),
                               num(f["settling_s"], f"{src}.{k}.settling_s", ".2f", "never"),
                               num(f["steady_state_error_pct"], f"{src}.{k}.steady_state_error_pct", "+.2f", "-")]})
    return {"ok": fc["ok"], "rows": rows, "failures": fc["failures"],
            "duration": num(fc["duration_s"], f"design::axes.{ax_name}.flight_check.duration_s", ".1f"),
            "trim": ", ".join(f"{n} {t:+.2f} deg" for n, t in zip(fc["surfaces"], fc["trim_deg"]))}


def _channel_rows(ax_name: str, ax: dict) -> list[dict]:
    """Loop-at-a-time margins per input channel (the design object's), python-control's answer beside them."""
    rows = []
    for key, label in (("classical", "state feedback"), ("classical_output_feedback", "output feedback")):
        for i, sig in enumerate(ax["signals"]["inputs"]):
            ch = ax["margins"][key]["channels"][str(i)]
            src = f"design::axes.{ax_name}.margins.{key}.channels.{i}"
            pc = ch.get("python_control") or {"gain_margin_db": None, "phase_margin_deg": None}
            rows.append({"label": f"{sig['name']} loop, {label}",
                         "cells": _gm(ch["gain_margin_db"], f"{src}.gain_margin_db")
                         + [num(ch["phase_margin_deg"], f"{src}.phase_margin_deg", ".2f", "inf"),
                            _freq(ch["w_gain_crossover_rad_s"], f"{src}.w_gain_crossover_rad_s")]
                         + [_freq(w, f"{src}.w_phase_crossover_rad_s.{k}")
                            for k, w in enumerate(ch["w_phase_crossover_rad_s"])]
                         + _gm(pc["gain_margin_db"], f"{src}.python_control.gain_margin_db")
                         + [num(pc["phase_margin_deg"], f"{src}.python_control.phase_margin_deg", ".2f", "inf")]})
    return rows


def _freq(w, src: str, w_max: float = figures.gm.W_MAX) -> dict:
    """A margin's frequency: the number, or what a grid end means ("at DC": the value of omega -> 0; "beyond the
    grid": that of omega -> infinity); the cell keeps its data-src and says which in ``at``."""
    end = figures.grid_end(w, w_max)
    if end == "DC" or w == 0.0:
        return {"text": "at DC (w = 0)" if w == 0.0 else "at DC (grid start)", "src": src, "at": "DC"}
    if end == "inf":
        return {"text": "beyond the grid (w -> inf)", "src": src, "at": "inf"}
    return num(w, src, ".4g", "-")


def _flag(rows, reason: str | None, keys=("ours", "freq", "cells")) -> None:
    """Mark every number cell of ``rows`` as coming from an invalid loop (the page and its print say so)."""
    if not reason:
        return
    for r in rows:
        for k in keys:
            for c in r.get(k) or []:
                c["invalid"] = reason


def damping_rows(ax: dict, name: str = "") -> list[dict]:
    """Damping and natural frequency of the closed-loop poles: the reference model eig(A + B Kx^T) and the CRM
    observer eig(A + B Kx^T + L C) (together the poles of the loop with the compensator, by separation); a
    conjugate pair once. Computed by the report from the design's matrices."""
    A, B, C, Kx, L = (np.array(ax[k], dtype=float) for k in ("A", "B", "C", "Kx", "L"))
    Am = A + B @ Kx.T
    rows = []
    for label, M, key in (("reference model", Am, "reference"), ("CRM observer (A_m + L C)", Am + L @ C, "crm")):
        poles = [p for p in np.linalg.eigvals(M) if p.imag >= 0.0 or abs(p.imag) < 1e-12 * max(1.0, abs(p))]
        for p in sorted(poles, key=lambda p: (abs(p), p.imag)):
            wn = abs(p)
            zeta = -p.real / wn if wn > 0.0 else 1.0
            c = f"damp:{name}:{key}:"
            rows.append({"set": label, "cells": [num(p.real, None, ".5g", calc=c + "re"),
                                                 num(abs(p.imag), None, ".5g", calc=c + "im"),
                                                 num(wn, None, ".5g", calc=c + "wn"),
                                                 num(zeta, None, ".4f", calc=c + "zeta"),
                                                 num(1.0 / -p.real if p.real < 0.0 else None, None, ".4g", "-",
                                                     c + "tau")],
                         "stable": p.real < 0.0})
    return rows


def observability_index(A: np.ndarray, C: np.ndarray) -> int:
    """The smallest nu with rank [C; C A; ...; C A^(nu-1)] = n (n when the pair is not observable)."""
    n = A.shape[0]
    O = C
    for nu in range(1, n + 1):
        if np.linalg.matrix_rank(O) == n:
            return nu
        O = np.vstack([O, C @ np.linalg.matrix_power(A, nu)])
    return n


def _adaptive(name: str, ax: dict) -> dict:
    """The adaptive law's settings, the weights, the surfaces' limits and the controller's size."""
    src = f"design::axes.{name}"
    ad = ax["adaptive"]
    G = np.array(ad["gamma"], dtype=float)
    diag = not np.count_nonzero(G - np.diag(np.diag(G)))
    sig = ax["signals"]
    states, _ = _state_names(ax)
    settings = [("Gamma (adaptation gain, diagonal per state of x_m)" if diag else "Gamma (adaptation gain)",
                 [num(G[i, i], f"{src}.adaptive.gamma.{i}.{i}", "g") for i in range(G.shape[0])] if diag else
                 [num(v, f"{src}.adaptive.gamma.{i}.{j}", "g") for i, r in enumerate(ad["gamma"]) for j, v in
                  enumerate(r)]),
                ("theta_max (projection bound on ||Theta||_F)",
                 [num(ad["theta_max"], f"{src}.adaptive.theta_max", "g")]),
                ("Omega (bound on ||Psi||_2, Assumption 1E-b)", [num(ad["omega"], f"{src}.adaptive.omega", "g")]),
                ("dead-zone on ||S1 e_y||", [num(ad["deadzone"], f"{src}.adaptive.deadzone", "g")]),
                ("sgn(Lambda) (diagonal)", [num(v, f"{src}.adaptive.lambda_sign.{i}", "+g")
                                            for i, v in enumerate(ad["lambda_sign"])])]
    limits = ([{"signal": f"u {s['name']}", "unit": s["unit"], "kind": "surface",
                "cells": [num(s["min"], f"{src}.signals.inputs.{i}.min", "g"),
                          num(s["max"], f"{src}.signals.inputs.{i}.max", "g"),
                          num(s.get("rate_max"), f"{src}.signals.inputs.{i}.rate_max", "g", "-")]}
               for i, s in enumerate(sig["inputs"])]
              + [{"signal": f"y {s['name']}", "unit": s["unit"], "kind": "measurement (refused outside)",
                  "cells": [num(s["min"], f"{src}.signals.outputs.{i}.min", "g"),
                            num(s["max"], f"{src}.signals.outputs.{i}.max", "g"), num(None, None, "g", "-", "blank")]}
                 for i, s in enumerate(sig["outputs"])]
              + [{"signal": f"z_cmd {s['name']}", "unit": s["unit"], "kind": "command (accepted range)",
                  "cells": [num(s["cmd_min"], f"{src}.signals.regulated.{i}.cmd_min", "g"),
                            num(s["cmd_max"], f"{src}.signals.regulated.{i}.cmd_max", "g"),
                            num(None, None, "g", "-", "blank")]}
                 for i, s in enumerate(sig["regulated"])])
    A, C = np.array(ax["A"], dtype=float), np.array(ax["C"], dtype=float)
    n, m, p = A.shape[0], len(ax["B"][0]), C.shape[0]
    n_e = len(sig["regulated"])
    nu = observability_index(A, C)
    weights = [_matrix(name, ax, "Q", states, states)]
    lqr = ax.get("lqr")
    if lqr:
        ins = [f"{s['name']} [{s['unit']}]" for s in sig["inputs"]]
        for key, rows, cols in (("Q", states, states), ("R", ins, ins)):
            weights.append({"name": f"LQR {key} (the weight the synthesis used for Kx)", "cols": cols,
                            "rows": [{"label": rows[i], "cells": [num(v, f"{src}.lqr.{key}.{i}.{j}")
                                                                  for j, v in enumerate(r)]}
                                     for i, r in enumerate(lqr[key])]})
    sizes = {"n": n, "params": n * m, "code_states": n + n_e, "classical_states": 2 * m * nu,
             "classical_params": 2 * m * m * nu}
    return {"settings": settings, "limits": limits, "weights": weights, "lqr_given": bool(lqr),
            "cells": {k: num(v, calc=f"count:{name}:{k}") for k, v in sizes.items()},
            "size": {"n": n, "m": m, "p": p, "n_e": n_e, "nu": nu, "code_states": n + n_e, "params": n * m,
                     "classical_states": 2 * m * nu, "classical_params": 2 * m * m * nu, "square": p == m}}


def _robustness(name: str, ax: dict) -> list[dict] | None:
    """The robustness figures of the design object (``robustness``: per loop, continuous and sampled), as
    tables; None when the design object has none."""
    rob = ax.get("robustness")
    if not rob:
        return None
    out = []
    for loop, label in (("state_feedback", "state feedback (LQR)"), ("output_feedback", "output feedback (CRM)")):
        for how in ("continuous", "sampled"):
            R = (rob.get(loop) or {}).get(how)
            if not R:
                continue
            src = f"design::axes.{name}.robustness.{loop}.{how}"
            rows = []
            if R.get("stable") is False:       # no margin exists: the figures' own reason says why
                out.append({"loop": label, "how": how, "id": f"robust-{name}-{loop}-{how}", "rows": [], "peaks": [],
                            "unstable": R.get("reason", "the closed loop is unstable")})
                continue
            for i, d in enumerate(R.get("disk_loop_at_a_time") or []):
                s = f"{src}.disk_loop_at_a_time.{i}"
                rows.append({"label": f"disk margin, {d.get('channel')} loop at a time (skew {d.get('skew')})",
                             "cells": [_val(d.get("alpha"), f"{s}.alpha", ".4g")] + _rgm(d.get("gm_db"), f"{s}.gm_db")
                             + [_val(d.get("pm_deg"), f"{s}.pm_deg", ".2f"), _val(d.get("omega_rad_s"),
                                                                                 f"{s}.omega_rad_s", ".4g")]})
            d = R.get("disk_multiloop")
            if d:
                s = f"{src}.disk_multiloop"
                rows.append({"label": "disk margin, multiloop (all inputs at once)",
                             "cells": [_val(d.get("alpha"), f"{s}.alpha", ".4g")] + _rgm(d.get("gm_db"), f"{s}.gm_db")
                             + [_val(d.get("pm_deg"), f"{s}.pm_deg", ".2f"), _val(d.get("omega_rad_s"),
                                                                                 f"{s}.omega_rad_s", ".4g")]})
            o = R.get("output") or {}
            sv = o.get("singular_value")
            if sv:
                s = f"{src}.output.singular_value"
                rows.append({"label": "at the plant output, singular value",
                             "cells": [_val(sv.get("alpha"), f"{s}.alpha", ".4g")] + _rgm(sv.get("gain_margin_db"),
                                                                                       f"{s}.gain_margin_db")
                             + [_val(sv.get("phase_margin_deg"), f"{s}.phase_margin_deg", ".2f", "inf"),
                                _freq(sv.get("w_alpha_rad_s"), f"{s}.w_alpha_rad_s")]})
            cl = o.get("classical") or []
            # a list of channels, or the input side's shape: {"channels": {"0": ..., ...}, worst over them}
            chans: list[tuple[int | str, dict]] = (list(enumerate(cl)) if isinstance(cl, list) else
                     [(f"channels.{k}", v) for k, v in (cl.get("channels") or {}).items()])
            outputs = [o_["name"] for o_ in ax["signals"]["outputs"]] + [f"x_e {r['name']}" for r in
                                                                        ax["signals"]["regulated"]]
            for where, ch in chans:
                s = f"{src}.output.classical.{where}"
                k = str(where).split(".")[-1]
                who = (ch.get("channel") or ch.get("name")
                       or (outputs[int(k)] if k.isdigit() and int(k) < len(outputs) else f"output {k}"))
                rows.append({"label": f"at the plant output, {who} loop at a time",
                             "cells": [num(None, None, "g", "-", "blank")]
                             + _rgm(ch.get("gain_margin_db"), f"{s}.gain_margin_db")
                             + [_val(ch.get("phase_margin_deg"), f"{s}.phase_margin_deg", ".2f", "inf"),
                                _freq(ch.get("w_gain_crossover_rad_s"), f"{s}.w_gain_crossover_rad_s")]})
            peaks = []
            for key, what in (("peak_S", "peak |S| = max sigma_max(S)"), ("peak_T", "peak |T| = max sigma_max(T)")):
                pk = R.get(key)
                if pk:
                    s = f"{src}.{key}"
                    peaks.append({"label": what, "cells": [_val(pk.get("value"), f"{s}.value", ".4g"),
                                                           _val(pk.get("db"), f"{s}.db", "+.2f"),
                                                           _val(pk.get("omega_rad_s"), f"{s}.omega_rad_s", ".4g")]})
            dm = R.get("delay_margin_s")
            for s, d in ([(f"{src}.delay_margin_s", dm)] if dm else []) + [
                    (f"{src}.delay_margin_s.channels.{i}", c) for i, c in enumerate((dm or {}).get("channels") or [])]:
                peaks.append({"label": f"time-delay margin at the plant input, s (delayed: {d.get('channel')})",
                              "cells": [_val(d.get("value"), f"{s}.value", ".4g"),
                                        num(d["samples"], f"{s}.samples") if "samples" in d
                                        else num(None, None, "g", "-", "blank"),
                                        _val(d.get("omega_rad_s"), f"{s}.omega_rad_s", ".4g")]})
            out.append({"loop": label, "how": how, "id": f"robust-{name}-{loop}-{how}", "rows": rows,
                        "peaks": peaks, "unstable": None})
    return out


def _val(x, src: str, spec: str, none: str = "none") -> dict:
    """A robustness figure: a number, "inf" (the design object's word for an unbounded one) or null (shown as
    ``none``: "inf" for a phase margin, the margins' convention for a loop without gain crossover)."""
    if isinstance(x, str):
        return {"text": "+inf" if x.strip("+") == "inf" else x, "src": src}
    return num(x, src, spec, none)


def _rgm(pair, src: str) -> list[dict]:
    """A robustness gain-margin interval: an absent or infinite bound is -inf below and +inf above."""
    lo, hi = pair if pair else (None, None)
    cells = []
    for k, (v, inf) in enumerate(((lo, "-inf"), (hi, "+inf"))):
        if v is None or isinstance(v, str) or not math.isfinite(float(v)):
            cells.append({"text": inf, "src": f"{src}.{k}"})
        else:
            cells.append(num(v, f"{src}.{k}", "+.2f"))
    return cells


def sampled_loops(design: dict, name: str) -> dict:
    """The axis discretised as codegen does (generator.codegen.discretize), the spectral radius of its sampled
    closed loop and the sampled LQR loop; ``error`` when the design cannot be discretised."""
    from generator.codegen import discretize

    try:
        d = discretize.build(design, name)
    except CrmgenError as exc:
        return {"error": str(exc)}
    ax = design["axes"][name]
    rho = float(np.max(np.abs(np.linalg.eigvals(discretize.closed_loop_discrete(d)))))
    sf = discretize.sampled_state_feedback_loop(np.array(ax["A"]), np.array(ax["B"]), np.array(ax["Kx"]), d.T)
    return {"d": d, "sf": sf, "of": discretize.loop_at_input(d), "rho": rho, "stable": rho < 1.0}


def _axis(design: dict, name: str, outdir: Path) -> dict:
    ax = design["axes"][name]
    A = np.array(ax["A"])
    n_e = len(ax["signals"]["regulated"])
    n_p = A.shape[0] - n_e
    states, outputs = _state_names(ax)
    ins = [f"{s['name']} [{s['unit']}]" for s in ax["signals"]["inputs"]]
    regs = [f"z {s['name']} [{s['unit']}]" for s in ax["signals"]["regulated"]]
    assumption_keys = sorted(k for k in ax["checks"] if k in linsys.CRITERIA)
    cert_keys = sorted(k for k in ax["checks"] if k not in linsys.CRITERIA)
    sampled = sampled_loops(design, name)
    figs = []
    ok_sampled = "d" in sampled
    invalid = (None if ok_sampled and sampled["stable"] else
               f"sampled loop unstable (rho {sampled['rho']:.4g})" if ok_sampled else "no sampled loop")

    def export(fig, fname: str) -> str:
        if invalid:
            figures.stamp_invalid(fig, invalid)
        return figures.export(fig, fname, outdir)

    fig = figures.pole_map(name, ax)
    figs.append(Figure(f"{name}_poles", "Poles and zeros. The closed loop with the compensator has the reference "
                       "model's poles and those of A + L C (separation); the CRM's own poles are those of Remark 5. "
                       "Every pole in the right half-plane is labelled with its value.",
                       export(fig, f"{name}_poles")))
    curves = figures.sigma_curves(ax, sampled if ok_sampled else None)
    nyq = math.pi * float(design["rate_hz"]) if ok_sampled else None
    cap = ("Singular values behind the margins at the plant input: alpha = min sigma(I + L), beta = min sigma(I + "
           "L^-1), marked where they occur (continuous: the design object's; sampled: found on the sampled loop, up "
           "to the Nyquist frequency, by the margin function codegen's sampled margins come from).")
    if ok_sampled and not sampled["stable"]:
        cap += (f" The sampled closed loop is UNSTABLE (spectral radius {sampled['rho']:.4g}): its curves are not "
                "margins.")
    if not ok_sampled:
        cap += f" No sampled curves: {sampled['error']}"
    figs.append(Figure(f"{name}_sigma", cap, export(figures.sigma_plot(name, curves, nyq,
                                                                       figures.frequency_range(ax)), f"{name}_sigma")))
    sampled_ok = sampled if ok_sampled and sampled["stable"] else None
    how = ("continuous state-feedback and output-feedback loops with the design object's classical margins, and "
           "the flight code's sampled loop (up to Nyquist) with the margins found on it" if sampled_ok else
           "continuous state-feedback and output-feedback loops with the design object's classical margins "
           "(no sampled loop: " + (sampled.get("error") or "unstable at the design rate") + ")")
    figs.append(Figure(f"{name}_bode", f"Each input loop broken with the others closed: {how}; the margins marked "
                       "at their crossovers.",
                       export(figures.bode_plot(name, ax, sampled_ok), f"{name}_bode")))
    figs.append(Figure(f"{name}_nichols", "The same loops in the Nichols plane, the same margins marked.",
                       export(figures.nichols_plot(name, ax, sampled_ok), f"{name}_nichols")))
    figs.append(Figure(f"{name}_step", "Step of each command (its largest accepted value) through the reference "
                       "model and through the linear closed loop of the plant with the CRM compensator (continuous, "
                       "adaptation off; simulated with python-control from the design's matrices). By separation the "
                       "two coincide: the observer error is not excited by the command.",
                       export(figures.step_plot(name, ax), f"{name}_step")))
    P, Kx, U, X = (np.array(ax[k]) for k in ("P", "Kx", "U", "X"))
    tun = ax["tuning"]
    src = f"design::axes.{name}"
    conditioning = [
        ("cond(P)", num(ax["checks"]["cond_P"]["value"], f"{src}.checks.cond_P.value"), "certificate item"),
        ("||L||_2", num(ax["figures"]["norm_L"], f"{src}.figures.norm_L"), "observer gain"),
        ("fastest CRM mode, rad/s",
         num(ax["figures"]["fastest_crm_mode_rad_s"], f"{src}.figures.fastest_crm_mode_rad_s"),
         "max |eig(A + B Kx^T + L C)|"),
        ("LMI (18) margin", num(tun["lmi_margin"], f"{src}.tuning.lmi_margin"), "-lambda_max of (18)"),
        ("LMI strictness margin (relative)", num(tun["solver"].get("strictness_margin_rel"),
                                                 f"{src}.tuning.solver.strictness_margin_rel"), "solver set-up"),
        ("Q_eps factor", num(tun["q_eps_factor"], f"{src}.tuning.q_eps_factor"), "design file"),
        ("||Kx||_2", num(float(np.linalg.norm(Kx, 2)), calc=f"norm2:{src}.Kx"), "computed by the report from Kx"),
        ("||P||_2", num(float(np.linalg.norm(P, 2)), calc=f"norm2:{src}.P"), "computed by the report from P"),
        ("||U||_2", num(float(np.linalg.norm(U, 2)), calc=f"norm2:{src}.U"), "computed by the report from U"),
        ("cond(X)", num(float(np.linalg.cond(X)), calc=f"cond:{src}.X"), "computed by the report from X"),
    ]
    solver = tun["solver"]
    margins, channels, requirements = _margin_rows(name, ax), _channel_rows(name, ax), _requirement_rows(name, ax)
    robustness = _robustness(name, ax)
    _flag(margins, invalid)
    _flag(channels, invalid)
    _flag([r for r in requirements if r["label"].startswith("sampled loop")], invalid)
    for blk in robustness or []:
        _flag(blk["rows"] + blk["peaks"], invalid)
    return {
        "name": name, "prefix": ax["prefix"], "n": A.shape[0], "m": len(ax["B"][0]), "p": len(ax["C"]),
        "n_p": n_p, "n_e": n_e,
        "matrices": [_matrix(name, ax, "A", states, states), _matrix(name, ax, "B", states, ins),
                     _matrix(name, ax, "C", outputs, states),
                     _matrix(name, ax, "Cpz", regs, states[:n_p]), _matrix(name, ax, "Dpz", regs, ins)],
        "gain": _matrix(name, ax, "Kx", states, ins),
        "open_loop_poles": _eig_text(np.linalg.eigvals(A[:n_p, :n_p])),
        "zeros": [{"re": num(z[0], f"{src}.zeros.{i}.0"), "im": num(z[1], f"{src}.zeros.{i}.1")}
                  for i, z in enumerate(ax["zeros"])],
        "assumptions": _check_rows(name, ax, linsys.CRITERIA, assumption_keys),
        "certificate": _check_rows(name, ax, certificate.CRITERIA, cert_keys),
        "certificate_ok": ax["certificate_ok"],
        "failed": [k for k in sorted(ax["checks"]) if not ax["checks"][k]["ok"]],
        "conditioning": conditioning,
        "solver": f"{solver.get('name')} {solver.get('status')}, {solver.get('iterations')} iterations, objective "
                  f"{solver.get('objective_used')}" + (f"; retries: {'; '.join(solver['retries'])}"
                                                       if solver.get("retries") else ""),
        "margins": margins, "channels": channels, "requirements": requirements,
        "invalid": invalid,
        "damping": damping_rows(ax, name),
        "adaptive": _adaptive(name, ax),
        "robustness": robustness,
        "flight_check": _flight_check_rows(name, ax),
        "reference_source": (ax.get("reference") or {}).get("source"),
        "warnings": list(ax["warnings"]),
        "sampled": {"rho": sampled.get("rho"), "stable": sampled.get("stable"), "error": sampled.get("error")},
        "figures": figs,
    }


#: The order of the formats table (the generated header's, then the step's working vectors); a vector of the
#: manifest not named here follows in name order, so none is left out.
FORMAT_VECTORS = ("y", "dy", "zc", "u", "v", "xm", "xo", "xe", "ey", "s", "g", "theta", "xc", "xn", "u_prev")


def _format_names(ax: dict, vec: str, k: int, modal: bool = False) -> tuple[str, str]:
    """(signal, unit) of element k of a fixed-point vector, from the design object's signal list (``modal``: the
    CRM state is held in modal coordinates z, x_m = T z)."""
    sig = ax["signals"]
    states, outputs = _augmented(ax)
    reg = sig["regulated"]
    # the flight code's controller state x_c = [x_m; x_e] (modal: [z; x_e]): the CRM state, then the integrator
    crm = [(f"z[{i}] (CRM state, modal coordinates)", "") for i in range(len(states))] if modal else \
        [(f"x_m {n}", u) for n, u in states]
    xc = crm + [(f"x_e {r['name']}", f"{r['unit']}*s") for r in reg]
    table = {"y": [(f"y {s['name']}", s["unit"]) for s in sig["outputs"]],
             "dy": [(f"dy {s['name']} (y - y_trim)", s["unit"]) for s in sig["outputs"]],
             "zc": [(f"z_cmd {s['name']}", s["unit"]) for s in reg],
             "u": [(f"u {s['name']}", s["unit"]) for s in sig["inputs"]],
             "v": [(f"v {s['name']} (z_cmd - z)", s["unit"]) for s in reg],
             "xm": crm,
             "xo": [(f"x_m {n} (T z)", u) for n, u in states],
             "xe": [(f"x_e {s['name']}", f"{s['unit']}*s") for s in reg],
             "ey": [(f"e_y {n} (y - y_m)", u) for n, u in outputs],
             "s": [(f"s[{i}] (sgn(Lambda) S1 e_y)", "") for i in range(len(sig["inputs"]))],
             "g": [(f"g[{i}] (T Gamma x_m)", "") for i in range(len(states))],
             "theta": [("Theta (every element)", "")],
             "xc": [(f"x_c: {n} (controller state)", u) for n, u in xc],
             "xn": [(f"x_c+: {n} (next controller state)", u) for n, u in xc],
             "u_prev": [(f"u_prev {s['name']} (last command)", s["unit"]) for s in sig["inputs"]]}
    names = table.get(vec, [])
    return names[k] if k < len(names) else (f"{vec}[{k}]", "")


def _flight_code(design: dict, fc: inputs.FlightCode) -> dict:
    m = fc.manifest
    src = f"manifest:{fc.numeric}"
    axes = []
    for pos, ma in enumerate(m["axes"]):  # the manifest's order (inputs.load_gen read it through the contract)
        name = ma["name"]
        dcl = ma["discrete_closed_loop"]
        asrc = f"{src}:axes.{pos}.discrete_closed_loop"
        rows = []
        mg = dcl.get("margins") or {}
        for kind, label in (("singular_value", "singular value"), ("classical", "loop at a time")):
            if "continuous" not in mg:
                break
            c, dd = mg["continuous"][kind], mg["discrete"][kind]
            loss = [None if (a is None or b is None) else b - a
                    for a, b in ((c["gain_margin_db"][1], dd["gain_margin_db"][1]),
                                 (c["phase_margin_deg"], dd["phase_margin_deg"]))]
            rows.append({"label": label,
                         "cont": _gm(c["gain_margin_db"], f"{asrc}.margins.continuous.{kind}.gain_margin_db")
                         + [num(c["phase_margin_deg"], f"{asrc}.margins.continuous.{kind}.phase_margin_deg",
                                ".2f", "inf")],
                         "disc": _gm(dd["gain_margin_db"], f"{asrc}.margins.discrete.{kind}.gain_margin_db")
                         + [num(dd["phase_margin_deg"], f"{asrc}.margins.discrete.{kind}.phase_margin_deg",
                                ".2f", "inf")],
                         "loss": [num(loss[0], None, "+.2f", "-",
                                      f"sub:{asrc}.margins.continuous.{kind}.gain_margin_db.1"
                                      f"|{asrc}.margins.discrete.{kind}.gain_margin_db.1"),
                                  num(loss[1], None, "+.2f", "-",
                                      f"sub:{asrc}.margins.continuous.{kind}.phase_margin_deg"
                                      f"|{asrc}.margins.discrete.{kind}.phase_margin_deg")]})
        formats = []
        if "formats" in ma:
            dax = design["axes"].get(name)
            vecs = [v for v in FORMAT_VECTORS if v in ma["formats"]]
            for vec in vecs + sorted(set(ma["formats"]) - set(vecs)):
                for k, e in enumerate(ma["formats"][vec]):
                    modal = (ma.get("realization") or {}).get("coordinates") == "modal"
                    sig, unit = _format_names(dax, vec, k, modal) if dax else (f"{vec}[{k}]", "")
                    f = e["frac_bits"]
                    fsrc = f"{src}:axes.{pos}.formats.{vec}.{k}"
                    formats.append({"signal": sig, "unit": unit, "format": f"Q{31 - f}.{f} (int32)",
                                    "frac": num(f, f"{fsrc}.frac_bits"), "bound": num(e["bound"], f"{fsrc}.bound"),
                                    "res": num(2.0 ** -f, None, ".3g", calc=f"pow2neg:{fsrc}.frac_bits")})
        q = ma.get("quantisation_effect") or {}
        axes.append({"name": name, "prefix": ma["prefix"],
                     "rho": num(dcl["spectral_radius"], f"{asrc}.spectral_radius", ".6f"), "stable": dcl["stable"],
                     "macs": num(ma["macs_per_step"]["nonzero"], f"{src}:axes.{pos}.macs_per_step.nonzero"),
                     "macs_dense": num(ma["macs_per_step"]["dense"], f"{src}:axes.{pos}.macs_per_step.dense"),
                     "margins": rows, "formats": formats,
                     "quant": {"diff": num(q.get("max_command_difference_deg"),
                                           f"{src}:axes.{pos}.quantisation_effect.max_command_difference_deg", ".3g"),
                               "max": num(q.get("max_command_deg"),
                                          f"{src}:axes.{pos}.quantisation_effect.max_command_deg", ".3g"),
                               "scenario": q.get("scenario", "")}})
    files = [{"path": f.path, "template": f.template, "size": num(f.size_bytes, None, "d", "missing",
                                                                          f"bytes:{fc.numeric}:{f.path}"),
              "sha256": f.sha256_disk or "missing", "ok": f.sha256_disk == f.sha256_manifest} for f in fc.files]
    return {"numeric": fc.numeric, "folder": fc.folder, "origin": fc.origin,
            "rate": num(m["rate_hz"], f"{src}:rate_hz", "g"),
            "period_us": num(1e6 / float(m["rate_hz"]), None, "g", calc=f"per:{src}:rate_hz"),
            "runtime_abi": m.get("runtime_abi"), "generator": m.get("generator", ""), "axes": axes, "files": files,
            "warnings": list(m.get("warnings", [])),
            "same_design": m.get("design_sha256") == design["design_sha256"],
            "design_file": m.get("design_file", "")}


#: Column headings of the metrics the SIL defines (sil/report.py documents each); a key without one is shown
#: by its name.
METRIC_LABELS = {"diverged": "lost", "t_end_s": "flown, s", "phi_rmse_deg": "phi RMSE, deg",
                 "phi_overshoot_pct": "phi overshoot, %", "settle_time_s": "phi settle (band), s",
                 "q_rmse_deg_s": "q RMSE, deg/s", "q_overshoot_pct": "q overshoot, %",
                 "q_settle_time_s": "q settle (band), s",
                 "max_abs_q_deg_s": "max |q|, deg/s", "max_surface_deg": "peak surface position, deg",
                 "max_elevator_from_trim_deg": "peak elevator from trim, deg",
                 "max_aileron_from_trim_deg": "peak aileron from trim, deg",
                 "max_rudder_from_trim_deg": "peak rudder from trim, deg",
                 "max_surface_rate_deg_s": "peak surface rate, deg/s", "theta_norm_end": "||Theta|| end",
                 "can_frames_sent": "CAN frames sent", "can_frames_rejected": "CAN frames rejected",
                 "mavlink_msgs": "MAVLink messages", "wall_s": "wall time, s", "realtime_factor": "x real time"}


#: What the summary says of each run, beside kept or lost: the flight time, the tracking of each command the
#: run's schedule stepped (run.json "commanded"; roll alone for a run.json without it), the peaks.
SUMMARY_METRICS = (("t_end_s", "flown", "s"),)
SUMMARY_TRACKING = {"phi": (("phi_overshoot_pct", "phi overshoot", "%"), ("settle_time_s", "phi settle", "s")),
                    "q": (("q_overshoot_pct", "q overshoot", "%"), ("q_settle_time_s", "q settle", "s"))}
SUMMARY_PEAKS = (("max_surface_deg", "peak surface position", "deg"), ("theta_norm_end", "||Theta|| end", ""))


def _short(v, unit: str) -> str:
    if v is None:
        return "never"
    return f"{v:.3g}" + (f" {unit}" if unit else "")


def _metric_keys(runs: list[inputs.SilRun]) -> list[str]:
    """The metrics of the runs: the SIL's order (sil.report.METRIC_KEYS), then any other key by name."""
    from sil.report import METRIC_KEYS

    present = {k for r in runs for k in r.metrics} - {"scenario"}
    return [k for k in METRIC_KEYS if k in present] + sorted(present - set(METRIC_KEYS))


def _sil(sil: inputs.Sil) -> dict:
    runs = []
    keys = _metric_keys(sil.runs)
    for r in sil.runs:
        cells = []
        for key in keys:
            v = r.metrics.get(key)
            spec = "d" if isinstance(v, int) and not isinstance(v, bool) else ".3g"
            never = ("never" if key.endswith("settle_time_s") else
                     "lost" if key.endswith("overshoot_pct") and r.metrics.get("diverged") else "none")
            cells.append(num(v, f"metrics:{r.name}:{key}", spec, never) if key in r.metrics
                         else num(None, None, spec, "-", "blank"))
        m = r.metrics
        said = list(SUMMARY_METRICS)
        for cmd in ([] if m.get("diverged") else r.run.get("commanded", ["phi"])):   # a lost run has no response
            said += SUMMARY_TRACKING.get(cmd, ())
        said += SUMMARY_PEAKS
        brief = ", ".join(f"{label} {_short(m[k], unit)}" for k, label, unit in said if k in m)
        runs.append({"name": r.name, "scenario": r.metrics.get("scenario", r.name), "cells": cells, "brief": brief,
                     "lost": bool(r.metrics.get("diverged")), "reason": r.run.get("reason", ""),
                     "mode": r.run.get("mode", ""), "numeric": r.run.get("numeric", ""),
                     "png": data_uri(r.png) if r.png else None})
    return {"folder": sil.folder, "labels": [METRIC_LABELS.get(k, k) for k in keys], "runs": runs,
            "faults": markdown_html(sil.faults_md) if sil.faults_md else None}


def _campaign(c: inputs.CampaignResult) -> dict:
    s = c.summary
    tag = Path(c.folder).name
    ctrls = []
    for name, v in s["controllers"].items():
        src = f"campaign:{tag}:controllers.{name}"
        pr = v.get("phi_rmse_deg_kept") or {}
        ctrls.append({"name": name, "flights": num(v["flights"], f"{src}.flights"),
                      "untrimmable": num(v.get("untrimmable"), f"{src}.untrimmable"),
                      "lost": num(v["lost"], f"{src}.lost"),
                      "loss_rate": num(v["loss_rate"], f"{src}.loss_rate", ".3g"),
                      "p50": num(pr.get("p50"), f"{src}.phi_rmse_deg_kept.p50", ".3g"),
                      "p90": num(pr.get("p90"), f"{src}.phi_rmse_deg_kept.p90", ".3g"),
                      "reasons": ", ".join(f"{k} {n}" for k, n in sorted((v.get("reasons") or {}).items()))})
    paired = s.get("paired")
    return {"name": s.get("campaign", tag), "folder": c.folder, "tag": tag,
            "cases": num(s.get("cases"), f"campaign:{tag}:cases"), "controllers": ctrls,
            "paired": paired and {
                "cases": num(paired["cases"], f"campaign:{tag}:paired.cases"),
                "b_not_a": len(paired["lost_by_baseline_kept_by_adaptive"]),
                "a_not_b": len(paired["lost_by_adaptive_kept_by_baseline"]),
                "both": num(paired["lost_by_both"], f"campaign:{tag}:paired.lost_by_both"),
                "neither": num(paired["kept_by_both"], f"campaign:{tag}:paired.kept_by_both")},
            "dispersions": sorted((k, str(v)) for k, v in (s.get("dispersions") or {}).items()),
            "maps": [{"name": p.name, "png": data_uri(p)} for p in c.maps]}


def open_warnings(design: dict, axes: list[dict], fcs: list[dict]) -> list[str]:
    """The summary's open warnings: the synthesis' per axis, codegen's, flight code from another design or
    changed since codegen, and unstable sampled loops."""
    warnings = [f"{a['name']}: {w}" for a in axes for w in a["warnings"]]
    for fc in fcs:
        warnings += [f"flight code {fc['numeric']}: {w}" for w in fc["warnings"]]
        if not fc["same_design"]:
            warnings.append(f"flight code {fc['numeric']} in {fc['folder']} was generated from another design "
                            f"({fc['design_file']}, other sha256)")
        bad = [f["path"] for f in fc["files"] if not f["ok"]]
        if bad:
            warnings.append(f"flight code {fc['numeric']} in {fc['folder']}: {', '.join(bad)} missing or changed "
                            "since codegen (SHA-256 differs from manifest.json)")
    for a in axes:
        if a["sampled"]["stable"] is False:
            warnings.append(f"{a['name']}: the sampled closed loop at {design['rate_hz']:g} Hz is unstable "
                            f"(spectral radius {a['sampled']['rho']:.4g}); codegen refuses it")
    return warnings


@dataclass
class Page:
    html: str
    certificate_ok: bool
    figures: list[str]


def build(design: dict, outdir: Path, *, flight_code: list[inputs.FlightCode], sil: inputs.Sil | None,
          campaigns: list[inputs.CampaignResult] | None, verify: list[Path] | None, given: Inputs,
          notes: list[str]) -> Page:
    """Compose the page. ``notes`` are facts about the inputs (missing folders, refused codegen) for the summary;
    ``None`` for sil/campaigns/verify means the input was not given or not found (the note says which)."""
    axes = [_axis(design, name, outdir) for name in design["axes"]]
    fcs = [_flight_code(design, fc) for fc in flight_code]
    warnings = open_warnings(design, axes, fcs)
    sil_page = _sil(sil) if sil is not None else None
    model = {
        "design": design, "version": __version__, "given": given, "axes": axes, "flight_code": fcs,
        "sil": sil_page, "campaigns": [_campaign(c) for c in campaigns] if campaigns is not None else None,
        "verify": [{"name": str(p.relative_to(Path(given.verify))) if given.verify else p.name,
                    "html": markdown_html(p)} for p in verify] if verify is not None else None,
        "notes": notes, "warnings": warnings,
        "condition": sorted((design.get("condition") or {}).items()),
        "plant": sorted((design.get("plant") or {}).items()),
    }
    env = jinja2.Environment(loader=jinja2.FileSystemLoader(str(TEMPLATE.parent)), undefined=jinja2.StrictUndefined,
                             autoescape=True, trim_blocks=True, lstrip_blocks=True)
    env.filters["safe_svg"] = lambda s: jinja2.utils.markupsafe.Markup(s)
    page = env.get_template(TEMPLATE.name).render(**model)
    return Page(html=page, certificate_ok=bool(design["certificate_ok"]),
                figures=[f.name for a in axes for f in a["figures"]])
