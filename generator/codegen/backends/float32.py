"""The float32 back-end: IEEE 754 single precision, signals in design units, no double and no libm.

Its IR stores every limit and coefficient rounded to float32 (the coefficients are exactly those its
reference model, :class:`~generator.codegen.reference.FloatModel` on :func:`~generator.codegen.ir.float32_coefficients`,
holds); its printer spells them as float literals with the ``f`` suffix.
"""

from __future__ import annotations

from .base import Backend, Printer


class Float32(Backend):
    name = "float32"
    order = 0
    description = "IEEE 754 single precision, signals in design units"
    source_template = "controller_float32.c.j2"
    header_partial = "controller_header_float32.j2"
    runtime_parts = ("crm_runtime_float32.h", "crm_runtime_float32.c")

    def ir_fields(self, d, st, analysis) -> dict:
        from ..ir import f32, float32_coefficients, float_fields

        # the coefficients the float32 C and its reference model hold, and the limits, rounded to float32
        return float_fields(d, float32_coefficients(st), f32)

    @property
    def printer(self) -> Printer:
        from ..emit_c import float_row_c, float_tables
        from ..literals import f32_literal

        def extra(ir: dict, ctx: dict) -> None:
            ctx["tables"] = float_tables(ctx)     # the initialisers of the step's constant tables

        return Printer(literal=f32_literal, wide=f32_literal, row=lambda r: float_row_c(r, f32_literal),
                       rows=("z_rows", "ey_rows", "s_rows", "g_rows", "crm_rows", "u_rows"), scalar="float",
                       extra=extra)

    def quantised_model(self, d, analysis, st):
        """The float64 model with the float32-rounded coefficients (the coefficient effect; float32 arithmetic
        is measured against it in the back-to-back tests)."""
        from ..ir import float32_coefficients
        from ..reference import FloatModel

        return FloatModel(d, float32_coefficients(st)), (lambda y, z: (y, z)), 1.0


BACKEND = Float32()
