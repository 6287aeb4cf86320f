"""A copy of a JSBSim aircraft whose flight-control system is a pass-through from the flight code's surface
commands (deg) to the surface positions its aerodynamics read.

``build(aircraft, aircraft_dir, cache_dir, knobs)`` reads the aircraft's XML and writes, into a folder of its
own under ``cache_dir`` (named by a hash of what it contains, so the same input gives the same folder and
bytes; the installed jsbsim package is never written), a copy in which:

- the aircraft's own ``<flight_control>`` and ``<autopilot>``, and every ``<system>`` that writes a surface
  position or command, are removed; the channels of its flight control that only drive engine controls
  (throttle, mixture, ...) are kept;
- one channel per surface takes the command ``fcs/crm/<surface>-cmd-deg`` plus JSBSim's normalised command and
  trim (``fcs/elevator-cmd-norm + fcs/pitch-trim-cmd-norm``, scaled by the position limit: JSBSim's own trim
  and FGLinearization drive the surfaces through them), clips it to the position limit, and moves an
  ``<actuator>`` rate-limited at the surface's rate limit (no lag: the aircraft's own actuators are rate
  limiters, and the design plant has no actuator dynamics). The actuator's position ``fcs/crm/<surface>-pos-deg``
  is the servo feedback; the aerodynamics read it times ``fcs/crm/<surface>-effectiveness``;
- every other ``fcs/`` property the aerodynamics read that nothing writes any more (flaps, leading-edge
  flaps, speed brake) is declared and held at 0: the clean configuration;
- the CG shift and mass knobs are written into ``<mass_balance>`` (every mass item moved aft by the shift:
  the inertia about the CG is unchanged; the empty weight and empty inertias scaled by the mass factor).

Position and rate limits come from the aircraft's flight-control system where it defines them on the path to
the aerodynamic property (an ``aerosurface_scale`` range or a ``clipto`` for the position, a ``kinematic`` or an
``actuator`` upstream for the rate, scaled by the gains between); otherwise from the caller's fallbacks, and
``Surface.position_source`` / ``rate_source`` say which.
"""

from __future__ import annotations

import copy
import hashlib
import math
import os
import re
import shutil
import tempfile
import xml.etree.ElementTree as ET
from dataclasses import dataclass
from pathlib import Path

from generator.errors import CrmgenError

SURFACES = ("elevator", "aileron", "rudder")

#: Aerodynamic properties a surface may drive, with the sign of the command (JSBSim's convention: the right
#: aileron deflects opposite to the left one).
CANDIDATES = {
    "elevator": (("fcs/elevator-pos-rad", 1.0), ("fcs/elevator-pos-deg", 1.0)),
    "aileron": (("fcs/aileron-pos-rad", 1.0), ("fcs/aileron-pos-deg", 1.0),
                ("fcs/left-aileron-pos-rad", 1.0), ("fcs/left-aileron-pos-deg", 1.0),
                ("fcs/right-aileron-pos-rad", -1.0), ("fcs/right-aileron-pos-deg", -1.0)),
    "rudder": (("fcs/rudder-pos-rad", 1.0), ("fcs/rudder-pos-deg", 1.0)),
}
#: JSBSim's normalised command and trim of each surface (FGFCS), which its trim and FGLinearization move.
NORM_COMMANDS = {
    "elevator": ("fcs/elevator-cmd-norm", "fcs/pitch-trim-cmd-norm"),
    "aileron": ("fcs/aileron-cmd-norm", "fcs/roll-trim-cmd-norm"),
    "rudder": ("fcs/rudder-cmd-norm", "fcs/yaw-trim-cmd-norm"),
}
#: Engine controls: a channel of the aircraft's flight control that writes only these is kept.
ENGINE_CONTROL = re.compile(r"^(fcs/(throttle|mixture|advance|feather|propeller|magneto|starter|cutoff|"
                            r"augmentation|injection|reverser)|propulsion/)")
#: Properties JSBSim's FGFCS defines itself (commands, and positions of the standard surfaces): at 0 unless
#: written, never declared again.
STANDARD = re.compile(r"^fcs/((elevator|aileron|rudder|flap|speedbrake|spoiler|steer|throttle|mixture|"
                      r"pitch-trim|roll-trim|yaw-trim)-cmd-norm|(left-aileron|right-aileron|elevator|rudder|flap|"
                      r"speedbrake|spoiler)-pos-(rad|deg|norm|mag)|(throttle|mixture)-pos-norm)|^gear/gear-(cmd|pos)-norm$")
COMPONENTS = ("actuator", "aerosurface_scale", "kinematic", "pure_gain", "summer", "scheduled_gain", "switch",
              "fcs_function", "pid", "lag_filter", "lead_lag_filter", "washout_filter", "second_order_filter",
              "integrator", "deadband", "gradient", "distributor", "linear_actuator", "magnetometer",
              "accelerometer", "gyro", "sensor", "angle", "waypoint_heading", "waypoint_distance")
DEG = 180.0 / math.pi
FORMAT = 1   # bump when the generated copy changes, so that cached copies are rebuilt


class AircraftError(CrmgenError, ValueError):
    """The aircraft cannot be flown by the flight code (unknown aircraft, a missing surface or property)."""


@dataclass(frozen=True)
class Surface:
    """One commanded surface of the copy."""

    name: str
    aero_properties: tuple[tuple[str, float], ...]   # (property, sign) the aerodynamics read
    position_limit_deg: float
    rate_limit_deg_s: float
    position_source: str                             # where the limit came from, one line
    rate_source: str


@dataclass(frozen=True)
class Knobs:
    """What the copy bakes in: CG shift (ft, positive aft) and mass factor of the empty aircraft."""

    cg_shift_ft: float = 0.0
    mass_scale: float = 1.0


@dataclass(frozen=True)
class Copy:
    """A generated copy: load it with ``FGFDMExec(root_dir)``, ``set_aircraft_path(aircraft_path)``,
    ``load_model(name)``."""

    name: str
    root_dir: str
    aircraft_path: str
    surfaces: tuple[Surface, ...]
    held_at_zero: tuple[str, ...]        # aerodynamic fcs/ properties nothing drives (clean configuration)
    removed: tuple[str, ...]             # what of the aircraft's own FCS was removed, one entry per item
    gear_retractable: bool               # the plant flies a retractable gear up


def default_root() -> Path:
    import jsbsim

    return Path(jsbsim.get_default_root_dir())


def source_file(aircraft: str, aircraft_dir: str | os.PathLike | None) -> Path:
    """The aircraft's main XML file: ``<dir>/<aircraft>/<aircraft>.xml`` (dir: the installed jsbsim's aircraft
    folder, or ``aircraft_dir``)."""
    if not re.fullmatch(r"[A-Za-z0-9][A-Za-z0-9_.-]*", aircraft or ""):
        raise AircraftError(f"aircraft {aircraft!r}: expected the name of an aircraft folder")
    base = default_root() / "aircraft" if aircraft_dir is None else Path(aircraft_dir)
    if aircraft_dir is not None and not base.is_dir():
        raise AircraftError(f"aircraft_dir {str(base)!r}: not a folder")
    path = base / aircraft / f"{aircraft}.xml"
    if not path.is_file():
        where = "the installed jsbsim package" if aircraft_dir is None else str(base)
        known = sorted(p.name for p in base.iterdir() if (p / f"{p.name}.xml").is_file()) if base.is_dir() else []
        hint = f" (has: {', '.join(known[:12])}{', ...' if len(known) > 12 else ''})" if known else ""
        raise AircraftError(f"aircraft {aircraft!r}: no {aircraft}/{aircraft}.xml in {where}{hint}")
    return path


def _parse(path: Path) -> ET.Element:
    try:
        return ET.parse(path).getroot()
    except (ET.ParseError, OSError) as exc:
        raise AircraftError(f"{path}: not readable as XML ({exc})") from None


def _system_root(elem: ET.Element, folder: Path, root: Path) -> ET.Element | None:
    """The content of a <system>/<flight_control>/<autopilot> element, read from its file= if it has one."""
    name = elem.get("file")
    if name is None:
        return elem
    for cand in (folder / "Systems" / f"{name}.xml", folder / f"{name}.xml", root / "systems" / f"{name}.xml"):
        if cand.is_file():
            return _parse(cand)
    return None


def _prop(text: str | None) -> str:
    t = (text or "").strip()
    return t[1:] if t.startswith("-") else t


def _components(fcs: ET.Element) -> list[ET.Element]:
    return [c for ch in fcs.iter("channel") for c in ch if c.tag in COMPONENTS]


def _written(comp: ET.Element) -> list[str]:
    """Properties a component writes: its name (when it is a property path) and its <output>s."""
    out = [_prop(o.text) for o in comp.findall("output")]
    name = comp.get("name", "")
    if "/" in name:
        out.append(name.strip())
    return out


def _read(comp: ET.Element) -> list[str]:
    return [_prop(i.text) for i in comp.findall("input")]


def _number(elem: ET.Element | None) -> float | None:
    if elem is None:
        return None
    try:
        value = float((elem.text or "").strip())
    except ValueError:
        return None               # a property, not a constant: not a limit this code can read
    return value if math.isfinite(value) else None


def _minmax(elem: ET.Element | None) -> tuple[float, float] | None:
    if elem is None:
        return None
    lo, hi = _number(elem.find("min")), _number(elem.find("max"))
    return None if lo is None or hi is None else (lo, hi)


def _limits(fcs: ET.Element | None, prop: str) -> tuple[float | None, str, float | None, str]:
    """Position limit and rate limit of the aerodynamic property ``prop`` (in its own unit, and per s) as the
    aircraft's flight control defines them, with a one-line source for each (None where it defines none)."""
    if fcs is None:
        return None, "the aircraft has no flight-control system", None, "the aircraft has no flight-control system"
    comps = _components(fcs)
    writers = [i for i, c in enumerate(comps) if prop in _written(c)]
    if not writers:
        return None, f"its flight control does not write {prop}", None, f"its flight control does not write {prop}"
    i = writers[-1]
    comp = comps[i]
    pos = pos_src = None
    rng = _minmax(comp.find("range"))
    clip = _minmax(comp.find("clipto"))
    label = f"{comp.tag} {comp.get('name', '?')!r}"
    if comp.tag == "aerosurface_scale" and rng is not None:
        pos, pos_src = min(-rng[0], rng[1]), f"range of {label}"
    elif clip is not None:
        pos, pos_src = min(-clip[0], clip[1]), f"clipto of {label}"
    if pos is not None and pos <= 0.0:
        pos = None
    if pos is None:
        pos_src = f"{label} writes {prop} without a constant range or clipto"
    # Rate: walk upstream through single-input scaling components to a rate limiter.
    gain, path = 1.0, [label]
    while True:
        if comp.tag == "kinematic":
            pts = [(_number(s.find("position")), _number(s.find("time"))) for s in comp.iter("setting")]
            rates = [abs(p1 - p0) / t1 for (p0, _), (p1, t1) in zip(pts, pts[1:])
                     if None not in (p0, p1, t1) and t1 > 0.0]
            if rates:
                return pos, pos_src, gain * min(rates), "traverse of " + " <- ".join(path)
            break
        if comp.tag == "actuator":
            rate = _number(comp.find("rate_limit"))
            if rate is not None and rate > 0.0:
                return pos, pos_src, gain * rate, "rate_limit of " + " <- ".join(path)
        inputs = _read(comp)
        if len(inputs) != 1:
            break
        if comp.tag == "pure_gain":
            g = _number(comp.find("gain"))
            if g is None:
                break
            gain *= abs(g)
        elif comp.tag == "aerosurface_scale":
            r = _minmax(comp.find("range")) or (-1.0, 1.0)
            d = _minmax(comp.find("domain")) or (-1.0, 1.0)
            gain *= (r[1] - r[0]) / (d[1] - d[0])
        elif comp.tag != "actuator":
            break
        up = [j for j in range(i) if inputs[0] in _written(comps[j])]
        if not up:
            break
        i = up[-1]
        comp = comps[i]
        path.append(f"{comp.tag} {comp.get('name', '?')!r}")
    return pos, pos_src, None, "no rate limiter on the path " + " <- ".join(path)


def _components_of(part: ET.Element) -> list[ET.Element]:
    """The components of a channel, or of every channel of a system."""
    if part.tag == "channel":
        return [c for c in part if c.tag in COMPONENTS]
    return _components(part)


def _reads(part: ET.Element) -> set[str]:
    """Properties a flight-control part reads: inputs, function properties, table variables, and the
    property paths of its switch tests (``velocities/mach gt 0.9``)."""
    names = {_prop(e.text) for tag in ("input", "property", "independentVar") for e in part.iter(tag)}
    for test in part.iter("test"):
        names.update(tok.lstrip("-") for tok in (test.text or "").split() if "/" in tok)
    return {n for n in names if n}


def _aero_reads(tree: ET.Element) -> set[str]:
    aero = tree.find("aerodynamics")
    if aero is None:
        return set()
    names = set()
    for tag in ("property", "independentVar"):
        for e in aero.iter(tag):
            names.add(_prop(e.text))
    return names


def _sub(parent: ET.Element, tag: str, text: str | None = None, **attrs) -> ET.Element:
    e = ET.SubElement(parent, tag, {k: str(v) for k, v in attrs.items()})
    if text is not None:
        e.text = text
    return e


def _fmt(x: float) -> str:
    return repr(float(x))


def _pass_through(surfaces: tuple[Surface, ...], held: tuple[str, ...], kept: list[ET.Element]) -> ET.Element:
    fc = ET.Element("flight_control", {"name": "crmgen pass-through"})
    for s in surfaces:
        _sub(fc, "property", "fcs/crm/%s-cmd-deg" % s.name, value="0")
        _sub(fc, "property", "fcs/crm/%s-effectiveness" % s.name, value="1")
    for p in held:
        _sub(fc, "property", p, value="0")
    for s in surfaces:
        ch = _sub(fc, "channel", name=f"crmgen {s.name}")
        lim = s.position_limit_deg
        demand = _sub(ch, "fcs_function", name=f"fcs/crm/{s.name}-demand-deg")
        fn = _sub(demand, "function")
        total = _sub(fn, "sum")
        _sub(total, "property", f"fcs/crm/{s.name}-cmd-deg")
        prod = _sub(total, "product")
        _sub(prod, "value", _fmt(lim))
        norms = _sub(prod, "sum")
        for p in NORM_COMMANDS[s.name]:
            _sub(norms, "property", p)
        clip = _sub(demand, "clipto")
        _sub(clip, "min", _fmt(-lim))
        _sub(clip, "max", _fmt(lim))
        act = _sub(ch, "actuator", name=f"fcs/crm/{s.name}-pos-deg")
        _sub(act, "input", f"fcs/crm/{s.name}-demand-deg")
        _sub(act, "rate_limit", _fmt(s.rate_limit_deg_s))
        clip = _sub(act, "clipto")
        _sub(clip, "min", _fmt(-lim))
        _sub(clip, "max", _fmt(lim))
        for prop, sign in s.aero_properties:
            unit = prop.rsplit("-", 1)[-1]
            f = _sub(ch, "fcs_function", name=f"fcs/crm/{s.name}-to-{prop.replace('/', '-')}")
            fn = _sub(f, "function")
            prod = _sub(fn, "product")
            _sub(prod, "property", f"fcs/crm/{s.name}-pos-deg")
            _sub(prod, "property", f"fcs/crm/{s.name}-effectiveness")
            _sub(prod, "value", _fmt(sign * (1.0 / DEG if unit == "rad" else 1.0)))
            _sub(f, "output", prop)
    for ch in kept:
        fc.append(copy.deepcopy(ch))
    return fc


def _apply_knobs(tree: ET.Element, knobs: Knobs, src: Path) -> None:
    mb = tree.find("mass_balance")
    if mb is None:
        raise AircraftError(f"{src}: no <mass_balance>")
    if knobs.mass_scale != 1.0:
        for tag in ("emptywt", "ixx", "iyy", "izz", "ixy", "ixz", "iyz"):
            e = mb.find(tag)
            if e is not None:
                v = _number(e)
                if v is None:
                    raise AircraftError(f"{src}: mass_balance/{tag} is not a number")
                e.text = f" {_fmt(v * knobs.mass_scale)} "
    if knobs.cg_shift_ft != 0.0:
        # Every mass item moves aft together (structural x is positive aft): the CG moves by the shift and the
        # inertia about it is unchanged.
        locs = [mb.find("location")] + [pm.find("location") for pm in mb.iter("pointmass")]
        prop = tree.find("propulsion")
        if prop is not None:
            locs += [t.find("location") for t in prop.iter("tank")]
        for loc in locs:
            if loc is None:
                continue
            x = loc.find("x")
            v = _number(x)
            if v is None:
                raise AircraftError(f"{src}: a mass location's x is not a number")
            unit = loc.get("unit", "IN").upper()
            per_ft = {"IN": 12.0, "FT": 1.0, "M": 0.3048}.get(unit)
            if per_ft is None:
                raise AircraftError(f"{src}: mass location unit {unit!r} not understood (IN, FT, M)")
            x.text = f" {_fmt(v + knobs.cg_shift_ft * per_ft)} "


def plan(aircraft: str, aircraft_dir=None, fallback_limit_deg: float = 25.0,
         fallback_rate_deg_s: float = 60.0) -> tuple[ET.Element, Path, tuple[Surface, ...], tuple[str, ...],
                                                    list[ET.Element], tuple[str, ...]]:
    """Read the aircraft and decide the copy (without writing it)."""
    src = source_file(aircraft, aircraft_dir)
    folder, root = src.parent, default_root()
    tree = _parse(src)
    if tree.tag != "fdm_config":
        raise AircraftError(f"{src}: not a JSBSim aircraft (root element <{tree.tag}>, expected <fdm_config>)")
    reads = _aero_reads(tree)
    fcs_elem = tree.find("flight_control")
    fcs = _system_root(fcs_elem, folder, root) if fcs_elem is not None else None
    surfaces = []
    for name in SURFACES:
        props = tuple((p, sgn) for p, sgn in CANDIDATES[name] if p in reads)
        if not props:
            raise AircraftError(f"{src}: the aerodynamics read none of {', '.join(p for p, _ in CANDIDATES[name])}: "
                                f"the aircraft has no {name} the flight code can command")
        pos = rate = None
        pos_src = rate_src = ""
        for prop, _ in props:
            p, ps, r, rs = _limits(fcs, prop)
            scale = DEG if prop.endswith("-rad") else 1.0
            if pos is None and p is not None:
                pos, pos_src = p * scale, f"the aircraft's FCS ({ps})"
            if rate is None and r is not None:
                rate, rate_src = r * scale, f"the aircraft's FCS ({rs})"
            if pos is None:
                pos_src = ps
            if rate is None:
                rate_src = rs
        if pos is None:
            pos, pos_src = fallback_limit_deg, f"fallback --fallback-limit-deg ({pos_src})"
        if rate is None:
            rate, rate_src = fallback_rate_deg_s, f"fallback --fallback-rate-deg-s ({rate_src})"
        surfaces.append(Surface(name=name, aero_properties=props, position_limit_deg=float(pos),
                                rate_limit_deg_s=float(rate), position_source=pos_src, rate_source=rate_src))
    surfaces = tuple(surfaces)
    driven = {p for s in surfaces for p, _ in s.aero_properties}
    kept, removed = [], []
    removed_written: set[str] = set()      # what the removed parts wrote: read elsewhere, it is held at 0
    kept_parts: list[ET.Element] = []
    if fcs is not None:
        for ch in fcs.iter("channel"):
            written = [p for c in ch if c.tag in COMPONENTS for p in _written(c)]
            if written and all(ENGINE_CONTROL.match(p) for p in written):
                kept.append(ch)
                kept_parts.append(ch)
            else:
                removed.append(f"flight_control channel {ch.get('name', '?')!r}")
                removed_written.update(written)
    watched = driven | {p for s in SURFACES for p in NORM_COMMANDS[s]}
    for tag in ("system", "autopilot"):
        for elem in tree.findall(tag):
            content = _system_root(elem, folder, root)
            if tag == "autopilot":
                removed.append(f"autopilot {elem.get('file') or elem.get('name', '?')!r}")
                continue
            if content is None:
                continue        # JSBSim will report a system file it cannot find itself
            written = [p for c in _components(content) for p in _written(c)]
            if any(p in watched for p in written):
                removed.append(f"system {elem.get('file') or elem.get('name', '?')!r}")
                removed_written.update(written)
            else:
                kept_parts.append(content)
    kept_written = {p for part in kept_parts for c in _components_of(part) for p in _written(c)}
    still_read = reads | {p for part in kept_parts for p in _reads(part)}
    held = tuple(sorted(p for p in (still_read & removed_written) | {r for r in reads if r.startswith("fcs/")}
                        if p not in driven and p not in kept_written and not STANDARD.match(p)))
    return tree, src, surfaces, held, kept, tuple(removed)


#: Copies kept in a cache folder (about 80 kB each for the F-16): a campaign that disperses the CG or the mass
#: writes one per case, JSBSim reads a copy only while it loads it, so the least recently used go beyond this.
CACHE_COPIES = 256


def _prune(cache: Path, keep: Path) -> None:
    """Remove the least recently used copies beyond CACHE_COPIES (never ``keep``, the one just built)."""
    copies = [p for p in cache.iterdir() if p.is_dir() and not p.name.startswith(".") and p != keep]
    if len(copies) < CACHE_COPIES:
        return
    def used(p: Path) -> float:
        try:
            return p.stat().st_mtime
        except OSError:                    # removed meanwhile by another process's prune
            return math.inf
    copies.sort(key=used)
    for p in copies[:len(copies) - CACHE_COPIES + 1]:
        shutil.rmtree(p, ignore_errors=True)


def build(aircraft: str, cache_dir: str | os.PathLike, aircraft_dir=None, knobs: Knobs = Knobs(),
          fallback_limit_deg: float = 25.0, fallback_rate_deg_s: float = 60.0) -> Copy:
    """Write (or reuse) the pass-through copy of ``aircraft`` under ``cache_dir`` and describe it."""
    if not (math.isfinite(knobs.cg_shift_ft) and math.isfinite(knobs.mass_scale) and knobs.mass_scale > 0.0):
        raise AircraftError(f"knobs: cg_shift_ft must be finite and mass_scale positive, got {knobs}")
    for name, v in (("fallback_limit_deg", fallback_limit_deg), ("fallback_rate_deg_s", fallback_rate_deg_s)):
        if not (math.isfinite(v) and v > 0.0):
            raise AircraftError(f"{name}: expected a positive number, got {v!r}")
    tree, src, surfaces, held, kept, removed = plan(aircraft, aircraft_dir, fallback_limit_deg, fallback_rate_deg_s)
    out = copy.deepcopy(tree)
    for tag in ("flight_control", "autopilot"):
        for e in out.findall(tag):
            out.remove(e)
    removed_systems = {r.split("'")[1] for r in removed if r.startswith("system ")}
    for e in out.findall("system"):
        if (e.get("file") or e.get("name", "?")) in removed_systems:
            out.remove(e)
    fc = _pass_through(surfaces, held, kept)
    # JSBSim reads the flight control before the aerodynamics: put it where the original was, or before them.
    children = list(out)
    at = next((i for i, c in enumerate(children) if c.tag == "aerodynamics"), len(children))
    out.insert(at, fc)
    _apply_knobs(out, knobs, src)
    for e in list(out.findall("output")):      # the copy writes no data logs
        out.remove(e)
    ET.indent(out, space=" ")
    body = ET.tostring(out, encoding="unicode")
    text = (f"<?xml version=\"1.0\"?>\n<!-- Generated by crmgen (sil/jsbsim/aircraft.py, format {FORMAT}) from "
            f"{aircraft}/{aircraft}.xml: pass-through flight control; CG shift {knobs.cg_shift_ft!r} ft aft, "
            f"mass scale {knobs.mass_scale!r}. Do not edit. -->\n{body}\n")
    others = sorted(p for p in src.parent.rglob("*") if p.is_file() and p != src and "__pycache__" not in p.parts)
    h = hashlib.sha256(text.encode())
    for p in others:
        h.update(str(p.relative_to(src.parent)).encode())
        h.update(p.read_bytes())
    tag = h.hexdigest()[:16]
    base = Path(cache_dir) / f"{aircraft}-{tag}"
    target = base / "aircraft" / aircraft
    if not (target / f"{aircraft}.xml").is_file():
        base.parent.mkdir(parents=True, exist_ok=True)
        tmp = Path(tempfile.mkdtemp(prefix=f".{aircraft}-", dir=base.parent))
        dst = tmp / "aircraft" / aircraft
        shutil.copytree(src.parent, dst, ignore=shutil.ignore_patterns("__pycache__"))
        (dst / f"{aircraft}.xml").write_text(text)
        try:
            os.rename(tmp, base)           # atomic: a concurrent build of the same copy wins or loses whole
        except OSError:
            shutil.rmtree(tmp, ignore_errors=True)
            if not (target / f"{aircraft}.xml").is_file():
                raise
        _prune(base.parent, keep=base)
    else:
        os.utime(base)                     # most recently used: the last a prune removes
    root = default_root()
    retractable = any((_number(c.find("retractable")) or 0.0) != 0.0 for c in tree.iter("contact"))
    return Copy(name=aircraft, root_dir=str(root), aircraft_path=str(base / "aircraft"), surfaces=surfaces,
                held_at_zero=held, removed=removed, gear_retractable=retractable)
