"""The emit stage (generator/codegen/emit_c.py): C text from the IR's data, and the IR's rows as the reference
models read them."""

from __future__ import annotations

import numpy as np
import pytest

from codegen_harness import linearized_generated
from generator.codegen import emit_c
from generator.codegen.fixedpoint import Row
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
    """c_int = round(c 2^(acc_frac - F_in)) (fine terms: a further 2^fine_shift), against the float64 step."""
    gen = linearized_generated("fixed")
    for r in gen.axes:
        d, fm, ir = r.discrete, r.formats, r.ir
        st = step_matrices(d)
        n, n_e, ell = d.n, d.n_e, d.ell
        refs = lambda vec, count, start=0: [(vec, start + i) for i in range(count)]
        w = refs("xc", n + n_e) + refs("zc", n_e) + refs("dy", ell) + refs("v", n_e)
        checked = 0
        for key, A, cols in (("crm_rows", st.M, w), ("g_rows", st.TG, refs("xc", n)),
                             ("s_rows", st.S1l, refs("ey", ell + n_e))):
            for i, row in enumerate(ir[key]):
                assert row.acc_frac == fm.frac[row.out[0]][row.out[1]] + row.shift
                for extra, terms in ((0, row.terms), (row.fine_shift, row.fine)):
                    for c_int, ref in terms:
                        e = row.acc_frac + extra - fm.frac[ref[0]][ref[1]]
                        assert c_int == round(A[i, cols.index(ref)] * 2.0 ** e), (key, i, ref)
                        checked += 1
        assert checked >= 20, checked
