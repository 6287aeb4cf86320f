"""The codegen manifest (``manifest.json``): the contract between ``crmgen codegen`` and every consumer.

Codegen writes it; the SIL, the campaign batch, the firmware glue, the PIL reference, verify and the benches
read it only through :func:`read` (or :func:`parse` for a manifest already in memory). The reader checks what
they rely on and gives one-line errors naming the file and the key.

What a consumer may rely on (manifest schema 3):

- ``axes``: an ordered list of axis objects, in the design file's order. Every consumer steps, indexes and
  lists axes in this order (:attr:`Manifest.axes`, :attr:`Manifest.names`) and finds one by name with
  :meth:`Manifest.axis`; nobody sorts axis names. Each object has

  - ``name``, and ``role``: what the axis does for the flight computer, one of :data:`ROLES`
    (``longitudinal``: the pitch axis, ``lateral``: roll and yaw; ``other``: an axis the SIL's adapter has
    no surface for). Consumers read the role; they never guess it from the axis name;
  - ``signals``: measured outputs ``y`` and regulated outputs ``z`` with units and ranges, surfaces ``u``
    with limits, states ``x``; ``formats`` (fixed back-end): every vector's bound and fractional bits.

- ``period_us``: the sample period in whole microseconds (the design file's rate was checked to be one when
  it was read), and ``rate_hz``.
- ``design_sha256``: SHA-256 of the canonical design; ``runtime_abi``: ``CRM_RUNTIME_ABI`` the code was made
  for.
- ``design_record``: ``path`` of the design record written beside the code (every number the code is made
  of; :meth:`Manifest.record` reads it) and ``source``, the committed record file it is a copy of (null: a
  record of the machine's own synthesis, the design having none).
- ``files``: every file codegen wrote beside the manifest, by name: the generated modules and the copy of
  the runtime files of its back-end (its ``runtime_files``, generator/codegen/backends/), nothing of
  another back-end. :attr:`Manifest.sources` are the C sources to compile, in that order; a build compiles
  those, not every ``.c`` file it finds.

Schema 2 (an object of axes keyed by name beside an ``axis_order`` list) and older are refused with one line
naming the file and ``manifest_schema``: regenerate with ``crmgen codegen``.
"""

from __future__ import annotations

import json
import re
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from .errors import CrmgenError

SCHEMA = 3
ROLES = ("longitudinal", "lateral", "other")
_SHA = re.compile(r"[0-9a-f]{64}")


class ManifestError(CrmgenError, ValueError):
    """A codegen manifest is missing, not JSON, of another schema, or lacks a key a consumer relies on."""


def role_of(axis_name: str) -> str:
    """The role codegen records for an axis of a design file: the design's axis tables are named for their
    role (``[axes.longitudinal]``, ``[axes.lateral]``); any other name is an axis of role ``other``."""
    return axis_name if axis_name in ROLES[:2] else "other"


@dataclass(frozen=True)
class Axis:
    """One axis of the manifest, as consumers see it."""

    name: str
    role: str
    prefix: str
    header: str
    source: str
    signals: dict[str, list[dict[str, Any]]]
    formats: dict[str, list[dict[str, Any]]] | None   # fixed back-end only
    raw: dict[str, Any]                               # the whole entry (margins, MAC counts, ...)

    def names(self, kind: str) -> list[str]:
        """Signal names of ``kind`` (``x``, ``y``, ``u`` or ``z``) in the controller's order."""
        return [s["name"] for s in self.signals[kind]]


@dataclass(frozen=True)
class Manifest:
    """A read and checked codegen manifest."""

    path: str
    numeric: str
    rate_hz: float
    period_us: int
    design_file: str
    design_sha256: str
    runtime_abi: int
    vehicle: str
    forced: bool
    warnings: tuple[str, ...]
    axes: tuple[Axis, ...]            # in the design file's order
    files: tuple[str, ...]            # every file codegen wrote beside the manifest, by name
    raw: dict[str, Any]

    def axis(self, name: str) -> Axis:
        for a in self.axes:
            if a.name == name:
                return a
        raise ManifestError(f"{self.path}: axes: no axis {name!r} (axes: {', '.join(self.names)})")

    @property
    def names(self) -> list[str]:
        """Axis names in manifest order."""
        return [a.name for a in self.axes]

    @property
    def sources(self) -> tuple[str, ...]:
        """The C sources of the flight code, by name, in manifest order: the generated modules and the
        back-end's runtime source."""
        return tuple(f for f in self.files if f.endswith(".c"))

    @property
    def runtime_sources(self) -> tuple[str, ...]:
        """The runtime's C sources among :attr:`sources` (those of no axis): the back-end's runtime copy."""
        modules = {a.source for a in self.axes}
        return tuple(f for f in self.sources if f not in modules)

    def index(self, role: str) -> int:
        """Position of the axis of ``role`` in manifest order, -1 if the design has none."""
        return next((i for i, a in enumerate(self.axes) if a.role == role), -1)

    def record(self) -> dict:
        """The design record the code beside this manifest was made from (``design_record``), checked to be
        the file the manifest lists (SHA-256) and of the manifest's design: what a model of this code (the
        PIL reference, a verifier) must be built from, so that it has the code's numbers to the last bit."""
        import hashlib

        from . import record

        ref = self.raw.get("design_record")
        if not isinstance(ref, dict) or not isinstance(ref.get("path"), str):
            raise ManifestError(f"{self.path}: design_record: missing (regenerate with `crmgen codegen`)")
        path = Path(self.path).parent / ref["path"]
        listed = next((f.get("sha256") for f in self.raw.get("files", []) if f.get("path") == ref["path"]), None)
        try:
            data = path.read_bytes()
        except FileNotFoundError:
            raise ManifestError(f"{path}: missing (the manifest names it as the design record)") from None
        if listed != hashlib.sha256(data).hexdigest():
            raise ManifestError(f"{path}: not the design record the manifest lists (sha256 differs): "
                                "regenerate with `crmgen codegen`")
        rec = record.read(path)
        if rec["design_sha256"] != self.design_sha256:
            raise ManifestError(f"{path}: a record of another design than the manifest's")
        return rec


def read(path: str | Path) -> Manifest:
    """Read ``path`` (a ``manifest.json``, or the directory codegen wrote it into) and check it.

    Raises
    ------
    ManifestError
        Missing file, not JSON, another schema, a missing or malformed key (named with the file).
    """
    path = Path(path)
    if path.is_dir():
        path = path / "manifest.json"
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise ManifestError(f"{path}: no codegen manifest; run `crmgen codegen DESIGN -o {path.parent}` "
                            "first") from None
    except json.JSONDecodeError as exc:
        raise ManifestError(f"{path}: not JSON ({exc.msg}, line {exc.lineno})") from None
    return parse(data, str(path))


def _need(d: dict, key: str, kind: type | tuple[type, ...], where: str) -> Any:
    if key not in d:
        raise ManifestError(f"{where}{key}: missing")
    v = d[key]
    kinds = kind if isinstance(kind, tuple) else (kind,)
    if not isinstance(v, kinds) or (isinstance(v, bool) and bool not in kinds):
        name = " or ".join(k.__name__ for k in kinds)
        raise ManifestError(f"{where}{key}: expected {name}, got {json.dumps(v)[:40]}")
    return v


def parse(data: Any, where: str) -> Manifest:
    """Check a manifest already parsed from JSON; ``where`` names it in errors (usually its path)."""
    if not isinstance(data, dict):
        raise ManifestError(f"{where}: expected a JSON object")
    at = f"{where}: "
    schema = data.get("manifest_schema")
    if schema != SCHEMA:
        raise ManifestError(f"{at}manifest_schema: {schema!r}, this crmgen reads {SCHEMA} (regenerate with "
                            "`crmgen codegen`)")
    from .codegen import backends

    numeric = _need(data, "numeric", str, at)
    if numeric not in backends.names():
        raise ManifestError(f"{at}numeric: {numeric!r} is not {' or '.join(backends.names())}")
    backend = backends.get(numeric)
    rate_hz = float(_need(data, "rate_hz", (int, float), at))
    period = _need(data, "period_us", int, at)
    if period < 1 or abs(period * rate_hz - 1e6) > 1e-9 * 1e6:
        raise ManifestError(f"{at}period_us: {period} is not the period of rate_hz {rate_hz:g}")
    sha = _need(data, "design_sha256", str, at)
    if not _SHA.fullmatch(sha):
        raise ManifestError(f"{at}design_sha256: must be 64 lower-case hex digits, got {sha[:70]!r}")
    abi = _need(data, "runtime_abi", int, at)
    entries = _need(data, "axes", list, at)
    if not entries:
        raise ManifestError(f"{at}axes: no axes")
    axes: list[Axis] = []
    for k, ax in enumerate(entries):
        wa = f"{at}axes[{k}]."
        if not isinstance(ax, dict):
            raise ManifestError(f"{at}axes[{k}]: expected an object, got {json.dumps(ax)[:40]}")
        name = _need(ax, "name", str, wa)
        if name in [a.name for a in axes]:
            raise ManifestError(f"{wa}name: {name!r} twice")
        role = _need(ax, "role", str, wa)
        if role not in ROLES:
            raise ManifestError(f"{wa}role: {role!r} is not one of {', '.join(ROLES)}")
        if role != "other" and [a.role for a in axes].count(role):
            raise ManifestError(f"{wa}role: two axes of role {role!r}")
        signals = _need(ax, "signals", dict, wa)
        for kind in ("x", "y", "u", "z"):
            for i, s in enumerate(_need(signals, kind, list, f"{wa}signals.")):
                if not isinstance(s, dict) or not isinstance(s.get("name"), str):
                    raise ManifestError(f"{wa}signals.{kind}[{i}]: needs a name")
        formats = backend.check_manifest_axis(ax, wa, _need)
        axes.append(Axis(name=name, role=role, prefix=_need(ax, "prefix", str, wa),
                         header=_need(ax, "header", str, wa), source=_need(ax, "source", str, wa),
                         signals=signals, formats=formats, raw=ax))
    files: list[str] = []
    for k, f in enumerate(_need(data, "files", list, at)):
        path = f.get("path") if isinstance(f, dict) else None
        if not isinstance(path, str) or not path or "/" in path or "\\" in path:
            raise ManifestError(f"{at}files[{k}].path: needs a file name in the manifest's directory, got "
                                f"{json.dumps(path)[:40]}")
        files.append(path)
    return Manifest(path=where.removesuffix(": "), numeric=numeric, rate_hz=rate_hz, period_us=period,
                    design_file=str(data.get("design_file", "")), design_sha256=sha, runtime_abi=abi,
                    vehicle=str(data.get("vehicle", "")), forced=bool(data.get("forced", False)),
                    warnings=tuple(data.get("warnings", [])), axes=tuple(axes), files=tuple(files), raw=data)
