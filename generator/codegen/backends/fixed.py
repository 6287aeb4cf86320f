"""The fixed-point back-end: int32 signals and states in Q formats, int64 accumulators, integers only.

Its analysis is the range analysis of :mod:`generator.codegen.fixedpoint` (bounds, realization, Q formats,
integer coefficients): the design record keeps its floating-point part (``flight_code.fixed``) and codegen
rebuilds the formats from it by exact operations. Its reference model is the bit-exact
:class:`~generator.codegen.reference.FixedModel`, on the same integers.
"""

from __future__ import annotations

from .base import Backend, Printer

INT32_MIN = -(2 ** 31)     # CRM_Q_INVALID, the marker of an invalid sample


class Fixed(Backend):
    name = "fixed"
    order = 1
    description = "int32 Q formats, int64 accumulators, no float code"
    integer = True
    source_template = "controller_fixed.c.j2"
    header_partial = "controller_header_fixed.j2"
    runtime_parts = ("crm_runtime_fixed.h", "crm_runtime_fixed.c")

    # -- analysis and record -----------------------------------------------------------------------------------

    def analyse(self, d, st, recorded: dict | None = None):
        from ...errors import CrmgenError
        from .. import fixedpoint

        if recorded is not None and "error" in recorded:
            raise CrmgenError(recorded["error"])
        return fixedpoint.analyse(d, st, recorded=recorded)

    def recorded(self, analysis) -> dict | None:
        return analysis.recorded

    def record_summary(self, entry: dict) -> str | None:
        return "fixed point: " + (entry.get("error") or ("box invariant" if entry.get("xc_invariant") else
                                                         "no invariant box"))

    # -- IR --------------------------------------------------------------------------------------------------

    def state_entries(self, d, analysis) -> int:
        return analysis.state_entries

    def ir_fields(self, d, st, analysis) -> dict:
        return analysis.ir_fields(d, st)

    def api_signal(self, d, analysis, s: dict, vec: str, i: int, key: str) -> dict:
        """The signal's Q format and raw int32 range, which must lie above ``CRM_Q_INVALID`` (INT32_MIN), the
        marker of an invalid sample, so that the step always rejects it; a format that leaves no room is a
        SynthesisError."""
        from ...errors import SynthesisError

        frac = analysis.frac[vec][i]
        raw_lo, raw_hi = analysis.ints[f"{key}_lo"][i], analysis.ints[f"{key}_hi"][i]
        if raw_lo <= INT32_MIN:
            raise SynthesisError(f"axis {d.name}: {vec}[{i}] ({s['name']}): raw range starts at {raw_lo}, "
                                 "no room below it for the invalid-sample marker INT32_MIN")
        return {"frac": frac, "raw_min": int(raw_lo), "raw_max": int(raw_hi)}

    def api_rate(self, analysis, i: int) -> dict:
        return {"raw_du": int(analysis.ints["du"][i])}

    def api_extra(self, analysis) -> dict:
        return {"theta_frac": analysis.theta_frac}

    # -- emit ------------------------------------------------------------------------------------------------

    @property
    def printer(self) -> Printer:
        from ..emit_c import format_table, q_format, q_int64, q_out_of_range, q_row, q_sum, q_theta_term

        def extra(ir: dict, ctx: dict) -> None:
            ctx["format_table"] = format_table(ir["format_table"], modal=ir["realization"] == "modal")
            xm = "xo" if ir["xo_rows"] else "xn"
            ctx["xm_transform"] = ([", ".join(f"{v:.9g}" for v in row) for row in ir["xm_transform"]]
                                   if ir["xm_transform"] else None)
            ctx["theta_shifts"] = ", ".join(f"{v}u" for v in ir["theta_shifts"])
            ctx["theta_q"] = q_format(ir["theta_frac"])
            ctx["u_rows"] = [{"j": u["j"], "acc": q_sum(u["row"].terms), "shift": u["shift"],
                              "theta_terms": [q_theta_term(t["i"], u["j"], t["shift"], xm) for t in u["theta_terms"]]}
                             for u in ir["u_rows"]]
            ctx["y_trim_out_of_range"] = q_out_of_range("y_trim", ctx["y_checks"])
            ctx["u_trim_out_of_range"] = q_out_of_range("u_trim", ctx["u_limits"])

        return Printer(literal=str, wide=q_int64, row=q_row, scalar="int32_t", wide_products=True,
                       rows=("v_rows", "ey_rows", "s_rows", "g_rows", "crm_rows", "xo_rows"), extra=extra)

    # -- reference model -------------------------------------------------------------------------------------

    def quantised_model(self, d, analysis, st):
        from ..reference import FixedModel, to_raw

        fy, fz, fu = analysis.frac["y"][0], analysis.frac["zc"][0], analysis.frac["u"][0]
        conv = lambda y, z: ([to_raw(v, fy) for v in y], [to_raw(v, fz) for v in z])  # noqa: E731
        return FixedModel(d, analysis), conv, 2.0 ** -fu

    # -- codegen's report, the manifest ----------------------------------------------------------------------

    def warnings(self, axis: str, analysis) -> list[str]:
        if analysis.xc_invariant:
            return []
        rho = f" = {analysis.box_rho:.6g}" if analysis.box_rho is not None else " >= 1"
        return [f"axis {axis}: fixed point: no box of the CRM state is invariant under the step "
                f"(rho(|A_zz|){rho} in {analysis.realization['coordinates']} coordinates): its range "
                "proof holds for the states reachable from 0, not from step to step"]

    def manifest_axis(self, analysis) -> dict:
        out = {"formats": analysis.manifest(),
               "xc_box_invariant": analysis.xc_invariant}   # formats.xc bounds: a box one step maps into itself
        real = analysis.realization
        out["realization"] = {"coordinates": real["coordinates"], "blocks": real["blocks"], "T": real["T"]}
        if "directions" in real:        # state entries per block where a pole pair is lifted (T is n x N)
            out["realization"]["directions"] = real["directions"]
        return out

    def summary(self, analysis) -> list[str]:
        return list(analysis.summary())

    def check_manifest_axis(self, ax: dict, where: str, need):
        from ...contract import ManifestError

        formats = need(ax, "formats", dict, where)
        theta = formats.get("theta")
        if not (isinstance(theta, list) and theta and isinstance(theta[0].get("frac_bits"), int)):
            raise ManifestError(f"{where}formats.theta[0].frac_bits: missing (fixed back-end)")
        return formats


BACKEND = Fixed()
