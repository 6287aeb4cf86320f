"""From a design record to the generated files: the checks, the IR of every axis, rendering, the manifest.

Every number of the generated files is the record's or is made from it by exact operations (rounding to
float32, scaling by powers of two, integer rounding): the same record gives the same bytes on any machine.
"""

from __future__ import annotations

from dataclasses import dataclass, field

from .. import __version__, contract, record as records
from ..model import period_us
from ..errors import CertificateError, CrmgenError
from . import backends, discretize, reference, render
from .ir import build_ir, step_matrices


@dataclass
class AxisResult:
    name: str
    prefix: str
    discrete: discretize.DiscreteAxis
    loop: discretize.LoopCheck
    ir: dict
    formats: object | None                    # the back-end's analysis of the axis (fixed: its Formats)
    quantisation: dict                        # what the back-end's rounding does to the commands
    backend: backends.Backend


@dataclass
class Generated:
    files: dict[str, tuple[str, str]]          # output name -> (template, text)
    manifest: dict
    record_text: str = ""                      # the design record the files were made from, as written
    axes: list[AxisResult] = field(default_factory=list)
    warnings: list[str] = field(default_factory=list)


def _failed_checks(ax: dict) -> list[str]:
    return sorted(name for name, c in ax.get("checks", {}).items() if not c.get("ok", False))


def flight_axis(rec: dict, name: str, numeric: str) -> tuple[discretize.DiscreteAxis, object | None]:
    """The discrete axis of a record, and the back-end's analysis of it (the fixed back-end: its formats),
    rebuilt from the record's numbers (the matrices as recorded, the formats from the recorded bounds by exact
    operations).

    Raises CrmgenError when the record holds the back-end's analysis' own failure for this axis."""
    backend = backends.get(numeric)
    fc = rec["axes"][name]["flight_code"]
    d = discretize.build(rec, name, recorded=fc["discrete"])
    return d, backend.analyse(d, step_matrices(d), recorded=fc.get(backend.name))


def generate(design: dict, numeric: str | None = None, force: bool = False,
             axes: list[str] | None = None, record_source: str | None = None) -> Generated:
    """Generate the flight code of the selected axes (all, in design order, by default).

    ``numeric`` names the back-end (generator/codegen/backends; None: the default, float32).
    ``design`` is a design record (generator/record.py), or a design object, whose record is then built here
    (its numbers are this machine's). ``record_source`` names the record file it was read from, for the
    manifest (None: a record of this machine's synthesis).

    Raises
    ------
    CertificateError
        If an axis' certificate failed or its discrete closed loop is unstable, unless ``force``.
    CrmgenError
        For an unknown back-end or axis.
    """
    backend = backends.get(numeric) if numeric is not None else backends.default()
    numeric = backend.name
    if not records.is_record(design):
        design = records.build(design)
    names = list(design["axes"])
    if axes:
        unknown = [a for a in axes if a not in design["axes"]]
        if unknown:
            raise CrmgenError(f"--axis: no axis {unknown[0]!r} in {design['design_file']} (axes: {', '.join(names)})")
        names = [a for a in names if a in axes]
    sha = design["design_sha256"]           # SHA-256 of the canonical (validated) design, not the file bytes
    warnings: list[str] = []
    results: list[AxisResult] = []
    files: dict[str, tuple[str, str]] = {}
    env = render.environment(backend)
    for name in names:
        ax = design["axes"][name]
        if not ax.get("certificate_ok", False):
            failed = _failed_checks(ax)
            msg = (f"axis {name}: certificate failed ({', '.join(failed) or 'certificate_ok is false'}); "
                   "refusing to generate flight code (use --force to override)")
            if not force:
                raise CertificateError(msg)
            warnings.append("forced: " + msg)
        cl = ax["flight_code"]["closed_loop"]
        loop = discretize.LoopCheck(rho=cl["spectral_radius"], ok=cl["stable"], margins=cl["margins"])
        if not loop.ok:
            msg = discretize.unstable_message(name, loop.rho, float(design["rate_hz"]))
            if not force:
                raise CertificateError(msg + " (use --force to generate anyway)")
            warnings.append(f"forced: axis {name}: discrete closed loop unstable (spectral radius {loop.rho:.4g})")
        d, formats = flight_axis(design, name, numeric)
        st = step_matrices(d)               # the step's matrices, for every stage below
        ir = build_ir(design, d, backend, sha, __version__, formats, st)
        quant = ax["flight_code"]["quantisation"].get(numeric)
        if quant is None:
            raise CrmgenError(f"axis {name}: the design record holds no quantisation figures of the {numeric} "
                              "back-end: write it again with `crmgen record` (with the back-end registered)")
        if "error" in quant:
            raise CrmgenError(quant["error"])
        warnings += backend.warnings(name, formats)
        share = reference.quantisation_share(quant)
        if share is not None and share > reference.QUANTISATION_SHARE:
            warnings.append(f"axis {name}: {numeric} quantisation takes {100 * share:.3g} % of the command response "
                            f"to a z_cmd step of {100 * reference.QUANTISATION_STEP:g} % of its range (limit "
                            f"{100 * reference.QUANTISATION_SHARE:g} %)")
        results.append(AxisResult(name=name, prefix=d.prefix, discrete=d, loop=loop, ir=ir, formats=formats,
                                  quantisation=quant, backend=backend))
        files.update(render.render_axis(ir, env))
    manifest = {
        "generator": f"crmgen {__version__}",
        "vehicle": design["vehicle"],
        "design_file": design["design_file"],
        "design_sha256": sha,
        "numeric": numeric,
        "manifest_schema": contract.SCHEMA,
        "rate_hz": float(design["rate_hz"]),
        "period_us": period_us(float(design["rate_hz"])),
        "condition": {k: float(v) for k, v in sorted(design.get("condition", {}).items())},
        **({"plant": dict(sorted(design["plant"].items()))} if design.get("plant") else {}),
        "runtime_abi": render.RUNTIME_ABI,
        "design_record": {"path": render.RECORD_FILE, "source": record_source},
        "forced": any(w.startswith("forced: ") for w in warnings),
        "warnings": warnings,
        "axes": [_manifest_axis(r) for r in results],   # a list: the design file's order
    }
    return Generated(files=files, manifest=manifest, axes=results, warnings=warnings,
                     record_text=records.dumps(design))


def _manifest_axis(r: AxisResult) -> dict:
    ir = r.ir
    out = {
        "name": r.name,
        "role": contract.role_of(r.name),
        "prefix": r.prefix,
        "header": f"{r.prefix}.h",
        "source": f"{r.prefix}.c",
        "dims": ir["dims"],
        "signals": ir["signals"],
        "macs_per_step": ir["macs"],
        "discrete_closed_loop": {"spectral_radius": r.loop.rho, "stable": r.loop.ok, "margins": r.loop.margins},
        "integrator_clamp": r.discrete.xe_max.tolist(),
        "quantisation_effect": r.quantisation,
        "quantisation_share": reference.quantisation_share(r.quantisation),
    }
    out.update(r.backend.manifest_axis(r.formats))
    return out
