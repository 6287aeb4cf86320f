"""A back-end written by the tests, in this one module and its files in backend_double_files/: IEEE 754 double
precision for a host. The tests register it at run time (generator.codegen.backends.register) and generate,
compile and run its code without any other file naming it: what adding a back-end takes.

Why double: it changes every part a back-end owns (the scalar type of the API and of the state, the literals of
the printer, the templates, the runtime part, the reference model) while its answer is known independently:
the float64 model of the algorithm as designed (generator.codegen.reference.FloatModel on the unrounded step
matrices), which its C must match to double rounding, and the float32 back-end's C, which it must match within
the float32 tolerance of the back-to-back tests.
"""

from __future__ import annotations

import math
from pathlib import Path

from generator.codegen.backends import Backend, Printer

FILES = Path(__file__).with_name("backend_double_files")


def d_literal(x: float) -> str:
    """A double literal that reads back as exactly x (Python's shortest repr: 0.1, 2.0, 1e-05)."""
    v = float(x)
    if not math.isfinite(v):
        raise ValueError(f"non-finite coefficient {x!r}")
    return repr(v)


class Double(Backend):
    name = "double"
    order = 50
    description = "IEEE 754 double precision, signals in design units (host)"
    source_template = "controller_double.c.j2"
    header_partial = "controller_header_double.j2"
    runtime_parts = ("crm_runtime_double.h", "crm_runtime_double.c")

    @property
    def template_dir(self) -> Path:
        return FILES

    @property
    def runtime_dir(self) -> Path:
        return FILES

    def ir_fields(self, d, st, analysis) -> dict:
        """The float32 back-end's rows and limits, unrounded: every coefficient the float64 step matrix's."""
        from generator.codegen.ir import float_fields

        return float_fields(d, st, float)

    @property
    def printer(self) -> Printer:
        from generator.codegen.emit_c import float_row_c, float_tables

        def extra(ir: dict, ctx: dict) -> None:
            ctx["tables"] = float_tables(ctx)     # the initialisers of the step's constant tables

        return Printer(literal=d_literal, wide=d_literal, row=lambda r: float_row_c(r, d_literal, "0.0"),
                       rows=("z_rows", "ey_rows", "s_rows", "g_rows", "crm_rows", "u_rows"), scalar="double",
                       extra=extra)

    def quantised_model(self, d, analysis, st):
        """Its reference model: the float64 model on the same (unrounded) step matrices."""
        from generator.codegen.reference import FloatModel

        return FloatModel(d, st), (lambda y, z: (y, z)), 1.0


BACKEND = Double()
