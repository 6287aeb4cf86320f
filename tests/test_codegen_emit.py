"""The emit stage (generator/codegen/emit_c.py): C text from the IR's data, and the IR's rows as the reference
models read them."""

from __future__ import annotations

import subprocess

import numpy as np
import pytest

from codegen_harness import WARN, linearized_generated
from generator.codegen import emit_c
from generator.codegen.fixedpoint import Row, realized_step
from generator.codegen.ir import FloatRow, float32_coefficients, step_matrices


def test_float32_literal_reads_back_as_the_same_float32():
    rng = np.random.default_rng(1)
    xs = np.concatenate([rng.standard_normal(2000) * 10.0 ** rng.integers(-12, 12, 2000), [1.0, -2.0, 1e-30, 3e38]])
    for x in xs:
        lit = emit_c.f32_literal(float(x))
        assert lit.endswith("f") and ("." in lit or "e" in lit), lit
        assert np.float32(float(lit[:-1])) == np.float32(x), (x, lit)


def test_float32_literal_refuses_a_coefficient_float32_cannot_hold():
    with pytest.raises(ValueError, match="non-finite"):
        emit_c.f32_literal(1e39)


def test_float32_row_prints_unit_and_negative_coefficients_as_plain_operands_and_subtractions():
    row = FloatRow(terms=((-1.0, ("dy", 0)), (0.5, ("u_prev", 1)), (-2.0, ("xc", 3)), (1.0, ("v", 0))))
    assert emit_c.f32_row(row) == "-dy[0] + 0.5f * ctl->u_prev[1] - 2.0f * ctl->xc[3] + v[0]"
    assert emit_c.f32_row(FloatRow(terms=())) == "0.0f"
    assert emit_c.f32_row(FloatRow(terms=((0.25, ("xc", 0)),), minuend=("dy", 2))) == "dy[2] - (0.25f * ctl->xc[0])"


def test_fixed_row_prints_one_accumulator_shifted_and_a_fine_one_added_before_the_shift():
    r = Row(out=("xn", 0), terms=[(-1, ("xc", 0)), (7, ("zc", 1))], shift=12, coef_err=0.0, acc_frac=40)
    assert emit_c.q_row(r) == "crm_rshift_rnd64(-((int64_t)ctl->xc[0]) + (int64_t)zc[1] * 7, 12u)"
    r.fine, r.fine_shift = [(3, ("v", 0))], 9
    assert emit_c.q_row(r) == ("crm_rshift_rnd64(-((int64_t)ctl->xc[0]) + (int64_t)zc[1] * 7 + "
                               "(((int64_t)v[0] * 3) >> 9), 12u)")
    assert emit_c.q_sum([]) == "(int64_t)0"


def _matrix(rows, refs) -> np.ndarray:
    """The coefficient matrix a list of IR rows describes over the operand list refs."""
    col = {ref: k for k, ref in enumerate(refs)}
    A = np.zeros((len(rows), len(refs)))
    for i, r in enumerate(rows):
        for c, ref in r.terms:
            A[i, col[ref]] = c
    return A


def test_float32_ir_rows_hold_exactly_the_coefficients_of_the_float32_reference_model():
    gen = linearized_generated("float32")
    for r in gen.axes:
        d, ir = r.discrete, r.ir
        q = float32_coefficients(step_matrices(d))
        n, n_e, m, ell = d.n, d.n_e, d.m, d.ell
        refs = lambda vec, count, start=0: [(vec, start + i) for i in range(count)]
        xm = refs("xc", n)
        w = refs("xc", n + n_e) + refs("zc", n_e) + refs("dy", ell) + refs("v", n_e)
        assert np.array_equal(_matrix(ir["z_rows"], refs("dy", ell) + refs("u_prev", m)), q.Ez)
        assert np.array_equal(_matrix(ir["ey_rows"], xm), q.Cy)
        assert [row.minuend for row in ir["ey_rows"]] == refs("dy", ell) + refs("xc", n_e, n)
        assert np.array_equal(_matrix(ir["s_rows"], refs("ey", ell + n_e)), q.S1l)
        assert np.array_equal(_matrix(ir["g_rows"], xm), q.TG)
        assert np.array_equal(_matrix(ir["crm_rows"], w), q.M)
        assert np.array_equal(_matrix(ir["u_rows"], refs("xn", n)), q.KxT)
        assert all(c != 0.0 for rows in ("z_rows", "crm_rows") for row in ir[rows] for c, _ in row.terms)


def test_fixed_ir_rows_are_the_rows_the_bit_exact_model_runs():
    gen = linearized_generated("fixed")
    for r in gen.axes:
        fm, ir = r.formats, r.ir
        for key, vec in (("v_rows", "v"), ("ey_rows", "ey"), ("s_rows", "s"), ("g_rows", "g"), ("crm_rows", "xn")):
            assert ir[key] == fm.rows[vec]
        assert [u["row"] for u in ir["u_rows"]] == fm.rows["u"]
        ctx = emit_c.context(ir)
        assert ctx["theta_max_sq"] == f"INT64_C({fm.ints['theta_max_sq'][0]})"
        assert ctx["theta_q"] == f"Q{31 - fm.theta_frac}.{fm.theta_frac}"


def test_fixed_ir_coefficients_are_the_step_matrices_rounded_in_each_rows_accumulator_format():
    """c_int = round(c 2^(acc_frac - F_in)) (fine terms: a further 2^fine_shift), against the float64 step in the
    realization's coordinates (x_m = T z: the generator's exact products, held to numpy's to 1e-12)."""
    gen = linearized_generated("fixed")
    for r in gen.axes:
        d, fm, ir = r.discrete, r.formats, r.ir
        n, n_e, ell = d.n, d.n_e, d.ell
        st0 = step_matrices(d)
        st = realized_step(st0, n, fm.realization)
        T = np.array(fm.realization["T"])
        Tinv = np.linalg.inv(T)
        M_np = np.vstack([Tinv @ np.hstack([st0.M[:n, :n] @ T, st0.M[:n, n:]]), st0.M[n:]])
        for ours, theirs in ((st.M, M_np), (st.TG, st0.TG @ T), (st.KxT, st0.KxT @ T), (st.Cy, st0.Cy @ T)):
            assert np.allclose(ours, theirs, rtol=0, atol=1e-12 * np.max(np.abs(theirs)))
        refs = lambda vec, count, start=0: [(vec, start + i) for i in range(count)]
        w = refs("xc", n + n_e) + refs("zc", n_e) + refs("dy", ell) + refs("v", n_e)
        checked = 0
        for key, A, cols in (("crm_rows", st.M, w), ("g_rows", st.TG, refs("xc", n)),
                             ("s_rows", st.S1l, refs("ey", ell + n_e)), ("xo_rows", T, refs("xn", n))):
            for i, row in enumerate(ir[key]):
                assert row.acc_frac == fm.frac[row.out[0]][row.out[1]] + row.shift
                for extra, terms in ((0, row.terms), (row.fine_shift, row.fine)):
                    for c_int, ref in terms:
                        e = row.acc_frac + extra - fm.frac[ref[0]][ref[1]]
                        assert c_int == round(A[i, cols.index(ref)] * 2.0 ** e), (key, i, ref)
                        checked += 1
        assert checked >= 20, checked


# -- the strings the templates place as they are (the emit stage takes every decision) ---------------------------

def _run_c(tmp_path, body: str, decls: str) -> list[str]:
    """Compile and run a C99 program that prints one value a line; its output lines."""
    src = tmp_path / "expr.c"
    src.write_text("#include <stdint.h>\n#include <stdio.h>\n" + decls +
                   "int main(void)\n{\n" + body + "    return 0;\n}\n")
    exe = tmp_path / "expr"
    cc = subprocess.run(["gcc", *WARN, "-o", str(exe), str(src)], capture_output=True, text=True)
    assert cc.returncode == 0, cc.stderr[:2000]
    return subprocess.run([str(exe)], check=True, capture_output=True, text=True).stdout.split()


def test_fixed_strings_mean_in_c_the_sum_of_squares_the_shifted_theta_products_and_the_trim_range_test(tmp_path):
    """Compiled by gcc and run on random integers: the dead-zone sum is sum_j s_j^2 exactly (int64), a Theta
    term is floor(Theta[i][j] xn[i] / 2^shift) with the shift the fixed-point analysis gave that entry, and the
    set_trim test is true exactly when some entry is outside its raw range (tried at lo-1, lo, hi, hi+1)."""
    gen = linearized_generated("fixed")
    rng = np.random.default_rng(7)
    for r in gen.axes:
        ir, fm = r.ir, r.formats
        ctx = emit_c.context(ir)
        n, m = ir["dims"]["NX"], ir["dims"]["NU"]
        decls = f"struct ctl_s {{ int32_t theta[{n}][{m}]; }};\n"
        body, expect = [], []
        for _ in range(20):
            s = rng.integers(-2 ** 30, 2 ** 30, m)
            theta = rng.integers(-2 ** 31, 2 ** 31, (n, m))
            xn = rng.integers(-2 ** 31, 2 ** 31, n)
            init = lambda v: ", ".join(f"{int(x)}" for x in v)
            xm = "xo" if ir["xo_rows"] else "xn"      # the vector that holds x_m (modal state: xo = T z)
            body.append("    {\n"
                        f"        const int32_t s[{m}] = {{ {init(s)} }};\n"
                        f"        const int32_t {xm}[{n}] = {{ {init(xn)} }};\n"
                        "        struct ctl_s c = { { " + ", ".join("{ " + init(t) + " }" for t in theta) + " } };\n"
                        "        const struct ctl_s *ctl = &c;\n"
                        f"        printf(\"%lld\\n\", (long long)({ctx['deadzone_sum']}));\n")
            expect.append(str(sum(int(x) ** 2 for x in s)))
            for u in ctx["u_rows"]:
                j = u["j"]
                assert len(u["theta_terms"]) == n
                for i, term in enumerate(u["theta_terms"]):
                    body.append(f"        printf(\"%lld\\n\", (long long)({term}));\n")
                    expect.append(str((int(theta[i, j]) * int(xn[i])) // 2 ** fm.u_theta_shift[j][i]))
            body.append("    }\n")
        for name, checks, test in (("y_trim", ir["y_checks"], ctx["y_trim_out_of_range"]),
                                   ("u_trim", ir["u_limits"], ctx["u_trim_out_of_range"])):
            for k in range(4 * len(checks)):
                vals = [int(rng.integers(c["lo"], c["hi"] + 1)) for c in checks]
                c = checks[k // 4]
                vals[c["i"]] = (c["lo"] - 1, c["lo"], c["hi"], c["hi"] + 1)[k % 4]
                body.append(f"    {{ const int32_t {name}[{len(vals)}] = {{ {', '.join(map(str, vals))} }};\n"
                            f"      printf(\"%d\\n\", ({test}) ? 1 : 0); }}\n")
                expect.append(str(int(any(v < e["lo"] or v > e["hi"] for v, e in zip(vals, checks)))))
        assert any(sh > 0 for row in fm.u_theta_shift for sh in row), "no shifted Theta term to try"
        assert _run_c(tmp_path, "".join(body), decls) == expect, r.name


def test_float32_strings_are_the_sum_of_squares_in_float32_and_the_limit_tables(tmp_path):
    gen = linearized_generated("float32")
    rng = np.random.default_rng(8)
    for r in gen.axes:
        ir = r.ir
        ctx = emit_c.context(ir)
        m = ir["dims"]["NU"]
        body, expect = [], []
        for _ in range(50):
            s = (rng.standard_normal(m) * 10.0 ** rng.integers(-3, 3)).astype(np.float32)
            body.append(f"    {{ const float s[{m}] = {{ {', '.join(emit_c.f32_literal(float(x)) for x in s)} }};\n"
                        f"      printf(\"%a\\n\", (double)({ctx['deadzone_sum']})); }}\n")
            acc = np.float32(0.0)
            for x in s:
                acc = np.float32(acc + np.float32(x * x))
            expect.append(float(acc).hex())
        got = [float.fromhex(v).hex() for v in _run_c(tmp_path, "".join(body), "")]
        assert got == expect, r.name
        for key, checks, field in (("y_lo", "y_checks", "lo"), ("y_hi", "y_checks", "hi"), ("u_lo", "u_limits", "lo"),
                                   ("u_hi", "u_limits", "hi"), ("du", "u_limits", "du")):
            lits = ctx["tables"][key].split(", ")
            assert [np.float32(float(v[:-1])) for v in lits] == [np.float32(c[field]) for c in ir[checks]], key
