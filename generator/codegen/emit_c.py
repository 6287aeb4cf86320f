"""The emit stage: C99 text from the IR of one axis.

:func:`context` turns the data of :func:`.ir.build_ir` (numbers, operand references, rows of terms, shifts) into
the strings the templates place: C literals (``1.5f``, ``INT64_C(...)``), operand names (``ctl->xc[3]``) and
row expressions. Every C spelling of the generator lives here; the IR holds none, and the templates print
these strings as they are. The context has the IR's keys (plus ``theta_q``, the Theta format's Q notation).
"""

from __future__ import annotations

from . import backends
from .fixedpoint import Row
from .ir import FloatRow, Ref
from .literals import f32_literal

# How each operand vector of a row is spelled in the generated step (locals, or the controller state).
OPERAND_C = {"dy": "dy[{i}]", "zc": "zc[{i}]", "u_prev": "ctl->u_prev[{i}]", "xc": "ctl->xc[{i}]", "v": "v[{i}]",
             "ey": "ey[{i}]", "xn": "xn[{i}]", "xo": "xo[{i}]"}

# Labels of the fixed back-end's format table in the header, per vector.
_TABLE_LABEL = {"y": "y[{i}]", "dy": "dy[{i}] (y - y_trim)", "zc": "z_cmd[{i}]", "u": "u[{i}]",
                "v": "v[{i}] (z_cmd - z)", "xm": "x_m[{i}]", "xo": "x_m[{i}] (T z)", "xe": "x_e[{i}]", "ey": "e_y[{i}]",
                "s": "s[{i}] (sgn(Lambda) S1 e_y)", "g": "g[{i}] (T Gamma x_m)", "theta": "Theta[i][j]"}


def c_operand(ref: Ref) -> str:
    """The C name of an operand (vector, index)."""
    return OPERAND_C[ref[0]].format(i=ref[1])


# -- floating point (float32; another floating type through ``literal``) ---------------------------------------

def float_sum(terms, literal=f32_literal, zero: str = "0.0f") -> str:
    """C expression of sum_k c_k x_k in a floating type, in term order: a unit coefficient is dropped, a negative
    one printed as a subtraction; ``literal`` spells a coefficient (float32: with the f suffix)."""
    parts = []
    for c, ref in terms:
        x = c_operand(ref)
        if c == 1.0:
            parts.append(("+", x))
        elif c == -1.0:
            parts.append(("-", x))
        elif c < 0.0:
            parts.append(("-", f"{literal(-c)} * {x}"))
        else:
            parts.append(("+", f"{literal(c)} * {x}"))
    if not parts:
        return zero
    first_sign, first = parts[0]
    out = first if first_sign == "+" else f"-{first}"
    for sign, t in parts[1:]:
        out += f" {sign} {t}"
    return out


def float_row_c(row: FloatRow, literal=f32_literal, zero: str = "0.0f") -> str:
    """C expression of a floating-point row (see :class:`.ir.FloatRow`)."""
    if row.minuend is not None:
        return f"{c_operand(row.minuend)} - ({float_sum(row.terms, literal, zero)})"
    return float_sum(row.terms, literal, zero)


def f32_row(row: FloatRow) -> str:
    """C expression of a float32 row (see :class:`.ir.FloatRow`)."""
    return float_row_c(row)


# -- fixed point -----------------------------------------------------------------------------------------------

def q_sum(terms) -> str:
    """C expression of sum c_int * x in int64, in term order (negative coefficients as subtractions)."""
    if not terms:
        return "(int64_t)0"
    parts = []
    for k, (c, ref) in enumerate(terms):
        prod = f"(int64_t){c_operand(ref)}" if abs(c) == 1 else f"(int64_t){c_operand(ref)} * {abs(c)}"
        if k == 0:
            parts.append(prod if c > 0 else f"-({prod})")
        else:
            parts.append(("+ " if c > 0 else "- ") + prod)
    return " ".join(parts)


def q_row(r: Row) -> str:
    """C expression of a fixed-point row: its accumulator (and fine accumulator), shifted and rounded to int32."""
    if r.fine:
        # MISRA 10.1 deviation: arithmetic right shift of the fine accumulator (see crm_runtime_fixed.h).
        return f"crm_rshift_rnd64({q_sum(r.terms)} + (({q_sum(r.fine)}) >> {r.fine_shift}), {r.shift}u)"
    return f"crm_rshift_rnd64({q_sum(r.terms)}, {r.shift}u)"


def q_int64(v: int) -> str:
    return f"INT64_C({v})"


def q_format(frac: int) -> str:
    """The Q notation of an int32 with ``frac`` fractional bits."""
    return f"Q{31 - frac}.{frac}"


def format_table(table: list[dict], modal: bool = False) -> list[dict]:
    """The header's format table: one line's fields per element of :meth:`.fixedpoint.Formats.table` (``modal``:
    the CRM state is z, x_m = T z)."""
    out = []
    for e in table:
        err = "" if e["rounding_error"] is None else f", rounding error <= {e['rounding_error']:.3g} given its inputs"
        label = "z[{i}] (CRM state, modal coordinates)" if modal and e["vector"] == "xm" else _TABLE_LABEL[e["vector"]]
        out.append({"name": label.format(i=e["index"]), "frac": e["frac"],
                    "int_bits": e["int_bits"], "bound": f"{e['bound']:.6g}", "res": f"{e['resolution']:.3g}{err}"})
    return out


# -- the template context --------------------------------------------------------------------------------------

def _limits(entries: list[dict], lit) -> list[dict]:
    return [{k: (v if k == "i" else lit(v)) for k, v in e.items()} for e in entries]


def c_list(values) -> str:
    """The elements of a C initialiser list: ``a, b, c``."""
    return ", ".join(values)


def float_tables(ctx: dict) -> dict:
    """The initialisers of a floating-point step's constant tables (y and u limits, rate limits), from the
    printed limits of the context."""
    return {k: c_list(c[field] for c in ctx[key]) for k, key, field in
            (("y_lo", "y_checks", "lo"), ("y_hi", "y_checks", "hi"), ("u_lo", "u_limits", "lo"),
             ("u_hi", "u_limits", "hi"), ("du", "u_limits", "du"))}


def deadzone_sum(nu: int, wide: bool) -> str:
    """||s||^2 as one C expression, term by term (the fixed back-end's products in int64)."""
    cast = "(int64_t)" if wide else ""
    return " + ".join(f"{cast}s[{j}] * s[{j}]" for j in range(nu))


def q_theta_term(i: int, j: int, shift: int, xm: str = "xn") -> str:
    """Theta[i][j] x_m[i] of the fixed control law in int64, aligned to the row's accumulator by an arithmetic
    right shift (MISRA 10.1 deviation, see crm_runtime_fixed.h) when the row's format is coarser; ``xm`` the
    vector that holds x_m (the new state, or xo = T z in modal coordinates)."""
    prod = f"(int64_t)ctl->theta[{i}][{j}] * {xm}[{i}]"
    return f"({prod}) >> {shift}" if shift > 0 else prod


def q_out_of_range(name: str, checks: list[dict]) -> str:
    """The fixed set_trim's test that some name[i] is outside [lo, hi]: one disjunction, a line per entry (the
    continuation lines start in column 1, as the generated files have always had them)."""
    return " ||\n".join(f"({name}[{c['i']}] < {c['lo']}) || ({name}[{c['i']}] > {c['hi']})" for c in checks)


def _api(api: dict) -> dict:
    """The header's table of API signals: ranges and rates as the design file gives them (``%g``), and for the
    fixed back-end the Q notation and raw integers."""
    def signal(e: dict) -> dict:
        out = {k: (f"{v:g}" if k in ("min", "max", "rate") else str(v) if k.startswith("raw_") else v)
               for k, v in e.items()}
        if "frac" in e:
            out["q"] = q_format(e["frac"])
        return out

    out: dict = {key: [signal(e) for e in api[key]] for key in ("y", "z", "u")}
    out["norm_rel_err"] = f"{api['norm_rel_err']:.2g}"
    if "theta_frac" in api:
        out["theta_frac"] = api["theta_frac"]
        out["theta_q"] = q_format(api["theta_frac"])
    return out


def _settings(s: dict) -> dict:
    gamma = ("diag(" + ", ".join(f"{g:g}" for g in s["gamma_diag"]) + ")" if s["gamma_diag"] is not None
             else "a full matrix (design object)")
    return {"theta_max": f"{s['theta_max']:g}", "deadzone": f"{s['deadzone']:g}", "gamma": gamma,
            "xe_max": ", ".join(f"{v:.6g}" for v in s["xe_max"]),
            "lambda_sign": ", ".join(f"{v:+g}" for v in s["lambda_sign"])}


def context(ir: dict) -> dict:
    """The template context of one axis: the IR's keys, with every number, row and format printed as C (or as
    the header's text) by the back-end's printer. Keys the emit stage does not print are handed on as they are."""
    ctx = dict(ir)
    ctx["rate_hz"] = f"{ir['rate_hz']:g}"
    ctx["period_us"] = f"{ir['period_us']:d}"
    ctx["settings"] = _settings(ir["settings"])
    # the header's note on the controller state's layout
    ctx["xc_layout"] = '[z; x_e], x_m = T z (see "CRM state")' if ir["realization"] == "modal" else "[x_m; x_e]"
    ctx["api"] = _api(ir["api"])
    p = backends.get(ir["numeric"]).printer
    for key in ("y_checks", "z_checks", "u_limits", "xe_clamp"):
        ctx[key] = _limits(ir[key], p.literal)
    ctx["deadzone_sum"] = deadzone_sum(ir["dims"]["NU"], wide=p.wide_products)
    ctx["theta_max"] = p.literal(ir["theta_max"])
    ctx["theta_max_sq"] = p.wide(ir["theta_max_sq"])
    ctx["deadzone_sq"] = p.wide(ir["deadzone_sq"])
    for key in p.rows:
        ctx[key] = [p.row(r) for r in ir[key]]
    if p.extra is not None:
        p.extra(ir, ctx)
    return ctx
