"""The design record: a design's synthesis and every number of its flight code that floating-point linear
algebra computes, written so that each float reads back exactly.

A solver's results differ between machines (BLAS kernel, thread count) in the last digits, and an LMI with a
badly conditioned P turns that into differences of about 1e-7 relative in L; the flight code's coefficients
would follow. So the numbers are made once, by ``crmgen record DESIGN``, and kept beside the design file
(``vehicles/x.toml`` -> ``vehicles/x.record.json``, committed with it). ``crmgen codegen`` makes the C from
the record with exact operations only (rounding to float32, scaling by powers of two, integer rounding,
``frexp``, ``fsum``): the same record gives the same bytes on any machine. Codegen also synthesises the design
afresh and holds the record to it (:func:`differences`): a record made from another version of the design
file, or by another version of the generator, is refused with the key and the relative difference.

Layout (schema 1; matrices as lists of rows, infinite margins as null)::

    {"record_schema", "crmgen_version", "vehicle", "description", "design_file" (its name), "design_sha256",
     "rate_hz", "condition", "plant" (if any), "certificate_ok",
     "axes": [{"name", "prefix", "signals", "adaptive", "requirements", "A", "B", "C", "Bcmd", "Cpz", "Dpz", "Kx",
               "S1", "L", "margins", "checks": {NAME: {"ok"}}, "certificate_ok",
                     "flight_code": {"discrete": {"Ad", "Bd", "E", "xe_max"},
                                     "closed_loop": {"spectral_radius", "stable", "margins"},
                                     BACKEND: {...} | {"error"} (a back-end's analysis, where it keeps one:
                                               the fixed back-end's {"bound", "xm_quantised", "xm_err",
                                               "xc_invariant", "realization": {"coordinates", "T", "T_inv",
                                               "blocks", ["directions", "lifted"]}}),
                                     "quantisation": {BACKEND: {...} | {"error"}, ...}}}, ...]}

The axes are a list in the design file's order; in memory (:func:`read`) they are a dict in that order, as a
design object's are.

An axis of a record has every key of a design object's axis that codegen reads, so a record is also a design
object for :func:`build` and :func:`generator.codegen.generate.generate`.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from . import __version__
from .errors import CrmgenError

SCHEMA = 1
SUFFIX = ".record.json"

# How far a fresh synthesis may move from the record: relative to the largest entry of each key. Measured
# between machines: 1.4e-7 (a CRM coefficient of the GHV longitudinal axis, AMD EPYC against the machine the
# record was made on); with the plant's matrices moved by two units in the last place the F-16's record moves
# by less than 1e-6 (tests/test_record.py). The LMI solver stops at a duality gap of 1e-8, which leaves its
# solution accurate to about the square root of that where the problem is badly conditioned: hence 1e-4.
# A change of the design file is caught by its SHA-256; a change of the synthesis moves the numbers by more.
TOLERANCE = 1e-4
# The quantisation figures are differences of nearly equal commands: held to this share of the largest command.
QUANTISATION_TOLERANCE = 1e-3
_ABS_FLOOR = 1e-12           # entries at or below this (in their own unit) count as zero
# Keys not held to the tolerance: the cross-checks' own residuals (method against method), provenance (the
# design's name: its SHA-256 is compared), and where a margin is attained (``w_*``, rad/s: the minimum of a flat
# curve moves with the last digits).
_UNCOMPARED = frozenset({"cross_check", "crmgen_version", "design_file"})
_UNCOMPARED_PREFIX = "w_"

_AXIS_KEYS = ("prefix", "signals", "adaptive", "requirements", "A", "B", "C", "Bcmd", "Cpz", "Dpz", "Kx", "S1", "L",
              "certificate_ok")
_TOP_KEYS = ("vehicle", "description", "design_file", "design_sha256", "rate_hz", "condition", "certificate_ok")


class RecordError(CrmgenError, ValueError):
    """A design record is missing, unreadable, made from another design, or stale (one line, exit 2)."""


def path_for(design: str | Path) -> Path:
    """Where the record of a design file lives: beside it, ``x.toml`` -> ``x.record.json``."""
    p = Path(design)
    return p.with_name(p.stem + SUFFIX) if p.suffix == ".toml" else p.with_name(p.name + SUFFIX)


def is_record(obj: dict) -> bool:
    return isinstance(obj, dict) and "record_schema" in obj


def _finite_or_none(x):
    if isinstance(x, dict):
        return {k: _finite_or_none(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [_finite_or_none(v) for v in x]
    if isinstance(x, (float, np.floating)):
        return float(x) if math.isfinite(x) else None
    if isinstance(x, np.integer):
        return int(x)
    if isinstance(x, np.bool_):
        return bool(x)
    return x


def _backend_figures(backend, d, st) -> tuple[dict | None, dict]:
    """What the record keeps of one back-end for one axis: its analysis' entry (None: it keeps none) and its
    quantisation figures (each ``{"error"}`` where the analysis or its model fails)."""
    from .codegen.reference import quantisation_effect

    try:
        analysis = backend.analyse(d, st)
    except CrmgenError as exc:
        return {"error": str(exc)}, {"error": str(exc)}
    with np.errstate(all="ignore"):             # a forced, unstable axis diverges: its figures are then null
        try:
            quant = quantisation_effect(d, backend.name, analysis, st=st)
        except (CrmgenError, OverflowError) as exc:
            quant = {"error": str(exc)}
    return backend.recorded(analysis), quant


def _flight_code(design: dict, name: str) -> dict:
    """The numbers of one axis' flight code that take floating-point linear algebra (see the module text): for
    every back-end its analysis' record (under its name, where it keeps one) and its quantisation figures."""
    from .codegen import backends, discretize
    from .codegen.ir import step_matrices

    d = discretize.build(design, name)
    loop = discretize.check_closed_loop(d, force=True)
    st = step_matrices(d)
    own: dict = {}
    quant = {}
    for backend in backends.all_backends():
        entry, quant[backend.name] = _backend_figures(backend, d, st)
        if entry is not None:
            own[backend.name] = entry
    return _finite_or_none({
        "discrete": discretize.record_entry(d),
        "closed_loop": {"spectral_radius": loop.rho, "stable": loop.ok, "margins": loop.margins},
        **own,
        "quantisation": quant,
    })


def with_backend(rec: dict, name: str) -> dict:
    """A copy of a record with the figures of back-end ``name`` (one registered after the record was written)
    made from the record's own discrete matrices, as :func:`build` makes them; the other back-ends' untouched."""
    import copy

    from .codegen import backends, discretize
    from .codegen.ir import step_matrices

    backend = backends.get(name)
    out = copy.deepcopy(rec)
    for axis, ax in out["axes"].items():
        fc = ax["flight_code"]
        d = discretize.build(out, axis, recorded=fc["discrete"])
        entry, quant = _backend_figures(backend, d, step_matrices(d))
        if entry is not None:
            fc[name] = _finite_or_none(json.loads(json.dumps(_finite_or_none(entry))))
        fc["quantisation"][name] = _finite_or_none(json.loads(json.dumps(_finite_or_none(quant))))
    return out


def build(design: dict) -> dict:
    """The record of a design object (``generator.design.run``) or of another record's synthesis: its axes'
    synthesis as it stands, and their flight-code numbers computed here (on this machine)."""
    axes = {}
    for name, ax in design["axes"].items():
        entry = {k: ax[k] for k in _AXIS_KEYS}
        entry["margins"] = ax["margins"]
        entry["checks"] = {k: {"ok": bool(c.get("ok", False))} for k, c in sorted(ax.get("checks", {}).items())}
        entry["flight_code"] = _flight_code(design, name)
        axes[name] = entry
    top = {"description": "", "condition": {}, "certificate_ok": all(a["certificate_ok"] for a in axes.values())}
    top.update({k: design[k] for k in _TOP_KEYS if k in design})
    out = {"record_schema": SCHEMA, "crmgen_version": __version__, **top, "axes": axes}
    if design.get("plant"):
        out["plant"] = design["plant"]
    return _finite_or_none(json.loads(json.dumps(_finite_or_none(out))))


def dumps(rec: dict) -> str:
    """The record as written: sorted keys, every float as Python's shortest repr (it reads back exactly), the
    axes as a list in the design file's order (each with its ``name``)."""
    text = {**rec, "axes": [{"name": name, **ax} for name, ax in rec["axes"].items()]}
    return json.dumps(text, indent=1, sort_keys=True, allow_nan=False) + "\n"


def write(rec: dict, path: str | Path) -> None:
    Path(path).write_text(dumps(rec), encoding="utf-8", newline="\n")


def read(path: str | Path) -> dict:
    """A record file, checked for its schema and top-level keys. Raises RecordError naming the file."""
    p = Path(path)
    try:
        data = json.loads(p.read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise RecordError(f"{p}: no such design record") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise RecordError(f"{p}: cannot read: {exc}") from None
    except json.JSONDecodeError as exc:
        raise RecordError(f"{p}: not a design record (JSON: {exc})") from None
    if not isinstance(data, dict) or data.get("record_schema") != SCHEMA:
        got = data.get("record_schema") if isinstance(data, dict) else type(data).__name__
        raise RecordError(f"{p}: record_schema: expected {SCHEMA}, got {got!r} (write it again with crmgen record)")
    for key in (*_TOP_KEYS, "axes"):
        if key not in data:
            raise RecordError(f"{p}: {key}: missing")
    if not isinstance(data["axes"], list) or not all(isinstance(a, dict) and isinstance(a.get("name"), str)
                                                     for a in data["axes"]):
        raise RecordError(f"{p}: axes: expected a list of axis objects, each with its name")
    axes: dict[str, dict] = {a["name"]: {k: v for k, v in a.items() if k != "name"} for a in data["axes"]}
    data["axes"] = axes
    for name, ax in axes.items():
        for key in (*_AXIS_KEYS, "margins", "checks", "flight_code"):
            if key not in ax:
                raise RecordError(f"{p}: axes.{name}.{key}: missing")
    return data


# ------------------------------------------------------------------------------------------------------------
# Holding a record to a fresh synthesis

@dataclass(frozen=True)
class Difference:
    key: str                 # dotted key path
    relative: float          # |fresh - recorded|, relative to the key's largest entry (inf: structure differs)
    tolerance: float
    what: str = ""           # for a structural difference: what differs

    def __str__(self) -> str:
        if self.what:
            return f"{self.key}: {self.what}"
        return f"{self.key} differs by {self.relative:.2g} relative to its largest entry (tolerance {self.tolerance:g})"


def _is_numbers(x) -> bool:
    if isinstance(x, bool):
        return False
    if x is None or isinstance(x, (int, float)):
        return True
    return isinstance(x, list) and len(x) > 0 and all(_is_numbers(v) for v in x)


def _array(x) -> np.ndarray:
    return np.array(x if isinstance(x, list) else [x], dtype=float)  # None -> nan


def _compare_numbers(fresh, rec, key: str, tol: float, scale: float | None, out: list[Difference]) -> None:
    a, b = _array(fresh), _array(rec)
    if a.shape != b.shape:
        out.append(Difference(key, math.inf, tol, f"shape {list(a.shape)} in the fresh synthesis, "
                                                   f"{list(b.shape)} in the record"))
        return
    if not np.array_equal(np.isnan(a), np.isnan(b)):
        out.append(Difference(key, math.inf, tol, "an infinite (null) entry in one and a finite one in the other"))
        return
    fin = ~np.isnan(b)
    if not fin.any():
        return
    diff = float(np.max(np.abs(a[fin] - b[fin])))
    ref = float(np.max(np.abs(b[fin]))) if scale is None else scale
    rel = diff / max(ref, _ABS_FLOOR)
    if diff > 0.0 and rel > tol:
        out.append(Difference(key, rel, tol))


def _walk(fresh, rec, key: str, out: list[Difference], tol: tuple[float, float], structure_only: bool = False) -> None:
    if isinstance(rec, dict) and isinstance(fresh, dict):
        if ("error" in rec) != ("error" in fresh):
            failed = "the record" if "error" in rec else "the fresh synthesis"
            msg = rec.get("error") or fresh.get("error")
            out.append(Difference(key, math.inf, TOLERANCE, f"fails in {failed} only ({msg})"))
            return
        if "error" in rec:
            return
        if "max_command_difference_deg" in rec and "max_command_deg" in rec:
            scale = max(abs(rec["max_command_deg"] or 0.0), _ABS_FLOOR)
            _compare_numbers(fresh.get("max_command_difference_deg"), rec["max_command_difference_deg"],
                             f"{key}.max_command_difference_deg", math.inf if structure_only else tol[1], scale,
                             out)
            rec = {k: v for k, v in rec.items() if k != "max_command_difference_deg"}
            fresh = {k: v for k, v in fresh.items() if k != "max_command_difference_deg"}
        for k in sorted(set(rec) | set(fresh)):
            if k in _UNCOMPARED or k.startswith(_UNCOMPARED_PREFIX):
                continue
            sub = f"{key}.{k}" if key else k
            if k not in fresh or k not in rec:
                out.append(Difference(sub, math.inf, TOLERANCE,
                                      "missing in the " + ("fresh synthesis" if k not in fresh else "record")))
                continue
            _walk(fresh[k], rec[k], sub, out, tol, structure_only)
    elif _is_numbers(rec) and _is_numbers(fresh):
        _compare_numbers(fresh, rec, key, math.inf if structure_only else tol[0], None, out)
    elif isinstance(rec, list) and isinstance(fresh, list) and len(rec) == len(fresh):
        for i, (f, r) in enumerate(zip(fresh, rec)):
            _walk(f, r, f"{key}[{i}]", out, tol, structure_only)
    elif fresh != rec:
        out.append(Difference(key, math.inf, TOLERANCE, f"{fresh!r} in the fresh synthesis, {rec!r} in the record"))


def differences(fresh: dict, recorded: dict, tolerance: float = TOLERANCE,
                quantisation_tolerance: float = QUANTISATION_TOLERANCE) -> list[Difference]:
    """Every key where ``recorded`` is not ``fresh`` to the tolerance, worst first (tolerance 0: every key
    that differs at all, to measure).

    An axis whose certificate fails in both is held to the record in its structure and verdicts only (keys,
    shapes, flags, texts), not in its numbers: they are at the edge of double precision (that is what its
    certificate says: the Appendix lateral axis, cond P = 1.7e12, moves by 1e-4 between OpenBLAS kernels), and
    codegen refuses the axis unless forced.
    """
    out: list[Difference] = []
    axes_f, axes_r = fresh.get("axes", {}), recorded.get("axes", {})
    tol = (tolerance, quantisation_tolerance)
    _walk({k: v for k, v in fresh.items() if k != "axes"}, {k: v for k, v in recorded.items() if k != "axes"},
          "", out, tol)
    for name in sorted(set(axes_f) | set(axes_r)):
        if name not in axes_f or name not in axes_r:
            out.append(Difference(f"axes.{name}", math.inf, TOLERANCE,
                                  "missing in the " + ("fresh synthesis" if name not in axes_f else "record")))
            continue
        failing = not axes_f[name].get("certificate_ok") and not axes_r[name].get("certificate_ok")
        _walk(axes_f[name], axes_r[name], f"axes.{name}", out, tol, structure_only=failing)
    return sorted(out, key=lambda d: -d.relative)


def check(fresh: dict, recorded: dict, record_path: str | Path, design_path: str | Path) -> None:
    """RecordError unless ``recorded`` is the record of ``fresh``'s design (same SHA-256) within tolerance."""
    refresh = f"refresh it with `crmgen record {design_path}`"
    if recorded["design_sha256"] != fresh["design_sha256"]:
        raise RecordError(f"{record_path}: made from another version of {design_path} (design sha256 "
                          f"{recorded['design_sha256'][:12]}... in the record, {fresh['design_sha256'][:12]}... now): "
                          f"{refresh}")
    diffs = differences(fresh, recorded)
    if diffs:
        more = f" (and {len(diffs) - 1} more keys)" if len(diffs) > 1 else ""
        raise RecordError(f"{record_path}: {diffs[0]} from a fresh synthesis{more}: the record is stale; {refresh}")


@dataclass(frozen=True)
class Resolved:
    """The record codegen works from, with the fresh design object it was held to."""

    record: dict
    design: dict
    path: Path | None        # the record file, or None when there is none (a record of this machine's synthesis)
    fresh: dict


def resolve(design_path: str | Path, record_path: str | Path | None = None) -> Resolved:
    """The record of a design file: the one beside it (or ``record_path``), held to a fresh synthesis, or,
    when the design has none, the fresh record itself (its numbers are this machine's).

    Raises RecordError for a record that is stale, of another design or unreadable, and the design's own
    errors (DesignFileError, AssumptionError, ...) as ``generator.design.run`` does.
    """
    from . import design as design_mod

    rp = Path(record_path) if record_path is not None else path_for(design_path)
    # an unreadable record is said before the synthesis it would be held to is run
    recorded = read(rp) if record_path is not None or rp.exists() else None
    fresh_design = design_mod.run(design_path)
    fresh = build(fresh_design)
    if recorded is None:
        return Resolved(record=fresh, design=fresh_design, path=None, fresh=fresh)
    check(fresh, recorded, rp, design_path)
    # The file is named as given (its name, not its folder): a record copied with its design under another
    # name generates code that names the file it was given (the SHA-256 says it is the same design).
    recorded["design_file"] = fresh["design_file"]
    return Resolved(record=recorded, design=fresh_design, path=rp, fresh=fresh)


def sha256(rec: dict) -> str:
    """SHA-256 of the record as written (its canonical text)."""
    import hashlib

    return hashlib.sha256(dumps(rec).encode()).hexdigest()


def summary(rec: dict) -> list[str]:
    """One line per axis: certificate, sampled loop, each back-end's analysis (the fixed back-end's)."""
    from .codegen import backends

    lines = []
    for name, ax in rec["axes"].items():
        fc = ax["flight_code"]
        own = [p for b in backends.all_backends() if b.name in fc for p in [b.record_summary(fc[b.name])] if p]
        lines.append(f"  {name:<13} certificate {'PASS' if ax['certificate_ok'] else 'FAIL'}, sampled loop spectral "
                     f"radius {fc['closed_loop']['spectral_radius']:.6f}" + "".join(f", {p}" for p in own))
    return lines


def as_design(rec: dict[str, Any]) -> dict[str, Any]:
    """A copy of a record without its flight-code numbers: a design object to change and build again."""
    import copy

    out = copy.deepcopy(rec)
    out.pop("record_schema", None)
    for ax in out["axes"].values():
        ax.pop("flight_code", None)
    return out
