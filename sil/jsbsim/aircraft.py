"""A copy of a JSBSim aircraft whose flight-control system is a pass-through from the flight code's surface
commands (deg) to the surface positions its aerodynamics read.

``build(aircraft, aircraft_dir, cache_dir, knobs)`` reads the aircraft's XML and writes, into a folder of its
own under ``cache_dir`` (named by a hash of what it contains, so the same input gives the same folder and
bytes; the installed jsbsim package is never written), a copy in which:

- the aircraft's own ``<flight_control>`` and ``<autopilot>``, and every ``<system>`` that writes a surface
  position or command, are removed; the channels of its flight control that only drive engine controls
  (throttle, mixture, ...) are kept;
- one channel per surface takes the command ``fcs/crm/<surface>-cmd-deg`` plus JSBSim's normalised command and
  trim (``fcs/elevator-cmd-norm + fcs/pitch-trim-cmd-norm``, mapped as the aircraft maps a full command: +1 to
  the upper limit, -1 to the lower one; JSBSim's own trim and FGLinearization drive the surfaces through them),
  clips it to the surface's travel, and moves an ``<actuator>`` rate-limited at the surface's rate limit (no
  lag: the aircraft's own actuators are rate limiters, and the design plant has no actuator dynamics). The
  actuator's position ``fcs/crm/<surface>-pos-deg`` is the servo feedback; the aerodynamics read it times
  ``fcs/crm/<surface>-effectiveness`` (and, where they read a normalised position too, that over the limit of
  its side);
- every other ``fcs/`` property the aerodynamics read that nothing writes any more (flaps, leading-edge
  flaps, speed brake) is declared and held at 0: the clean configuration;
- the CG shift and mass knobs are written into ``<mass_balance>`` (every mass item moved aft by the shift:
  the inertia about the CG is unchanged; the empty weight and empty inertias scaled by the mass factor).

Position and rate limits are those the aircraft's flight control gives the surface (sil/jsbsim/fcs.py: where a
full normalised command puts it, per side, and the slowest rate of the rate limiters above it, through every
range, gain, clipto and unit conversion on the way); otherwise the caller's fallbacks, and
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

from . import fcs

SURFACES = ("elevator", "aileron", "rudder")

#: Aerodynamic properties a surface may drive, with the sign of the command (JSBSim's convention: the right
#: aileron deflects opposite to the left one). A surface needs one in rad or deg; a normalised position the
#: aerodynamics read beside it (the Concorde's drag reads ``fcs/elevator-pos-norm``) is driven too, as the
#: deflection over the limit of its side (what the aircraft's own normaliser writes).
CANDIDATES = {
    "elevator": (("fcs/elevator-pos-rad", 1.0), ("fcs/elevator-pos-deg", 1.0)),
    "aileron": (("fcs/aileron-pos-rad", 1.0), ("fcs/aileron-pos-deg", 1.0),
                ("fcs/left-aileron-pos-rad", 1.0), ("fcs/left-aileron-pos-deg", 1.0),
                ("fcs/right-aileron-pos-rad", -1.0), ("fcs/right-aileron-pos-deg", -1.0)),
    "rudder": (("fcs/rudder-pos-rad", 1.0), ("fcs/rudder-pos-deg", 1.0)),
}
NORM_CANDIDATES = {
    "elevator": (("fcs/elevator-pos-norm", 1.0),),
    "aileron": (("fcs/aileron-pos-norm", 1.0), ("fcs/left-aileron-pos-norm", 1.0),
                ("fcs/right-aileron-pos-norm", -1.0)),
    "rudder": (("fcs/rudder-pos-norm", 1.0),),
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
#: The properties JSBSim's FGFCS defines itself in every aircraft (commands, and the positions of the surfaces
#: it ties, with their magnitudes ``fcs/mag-...-pos-rad``, which it computes from the position): never declared
#: again, never said to be held at 0 (tests/test_jsbsim_plant.py holds the list to a model that declares
#: nothing). The engine controls have one per engine.
STANDARD = frozenset(
    [f"fcs/{s}-cmd-norm" for s in ("aileron", "elevator", "rudder", "flap", "speedbrake", "spoiler", "pitch-trim",
                                   "roll-trim", "yaw-trim", "steer", "left-brake", "right-brake", "center-brake")]
    + [f"fcs/{s}-pos-{u}" for s in fcs.TIED_SURFACES for u in ("rad", "deg", "norm")]
    + [f"fcs/mag-{s}-pos-rad" for s in fcs.TIED_SURFACES if s != "flap"]
    + ["fcs/wing-fold-pos-norm", "fcs/parachute_reef_pos_norm", "gear/gear-cmd-norm", "gear/gear-pos-norm",
       "gear/tailhook-pos-norm"])
ENGINE_STANDARD = re.compile(r"^fcs/(throttle|mixture|advance|feather)-(cmd|pos)-norm(\[\d+\])?$")
#: The rates of the aerodynamic angles an aircraft's aerodynamics may read (C_L_alpha-dot, C_m_alpha-dot, ...):
#: where they do, JSBSim's FGLinearization is known to differ from the central differences (docs/jsbsim-plant.md).
ANGLE_RATES = ("aero/alphadot-rad_sec", "aero/alphadot-deg_sec", "aero/betadot-rad_sec", "aero/betadot-deg_sec")
DEG = 180.0 / math.pi
FORMAT = 2   # bump when the generated copy changes, so that cached copies are rebuilt


def standard(prop: str) -> bool:
    """A property JSBSim defines itself (STANDARD, ENGINE_STANDARD)."""
    return prop in STANDARD or bool(ENGINE_STANDARD.match(prop))


class AircraftError(CrmgenError, ValueError):
    """The aircraft cannot be flown by the flight code (unknown aircraft, a missing surface or property)."""


@dataclass(frozen=True)
class Surface:
    """One commanded surface of the copy: its travel per side (deg; min <= 0 <= max) and rate limit."""

    name: str
    aero_properties: tuple[tuple[str, float], ...]   # (property, sign) the aerodynamics read, in rad or deg
    position_min_deg: float
    position_max_deg: float
    rate_limit_deg_s: float
    position_source: str                             # where the limits came from, one line
    rate_source: str
    norm_properties: tuple[tuple[str, float], ...] = ()   # normalised positions the aerodynamics also read

    @property
    def position_limit_deg(self) -> float:
        """The larger side of the travel (the FCU's normalised-command scale and its SURF_LIM parameter)."""
        return max(-self.position_min_deg, self.position_max_deg)

    @property
    def travel(self) -> str:
        """The travel as the output prints it: "-27.99/+23 deg"."""
        return f"{self.position_min_deg:+.4g}/{self.position_max_deg:+.4g} deg"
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
    angle_rates: tuple[str, ...] = ()    # rates of the aerodynamic angles the aerodynamics read (ANGLE_RATES)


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


def _number(elem: ET.Element | None) -> float | None:
    if elem is None:
        return None
    try:
        value = float((elem.text or "").strip())
    except ValueError:
        return None               # a property, not a constant
    return value if math.isfinite(value) else None


def _written(comp: ET.Element) -> list[str]:
    """Properties a component writes: its <output>s and the property its name binds to (fcs.property_name)."""
    return [fcs._signed(o.text)[0] for o in comp.findall("output")] + [fcs.property_name(comp.get("name", "?"))]


def _components_of(part: ET.Element) -> list[ET.Element]:
    """The components of a channel, or of every channel of a system."""
    if part.tag == "channel":
        return [c for c in part if c.tag in fcs.COMPONENTS]
    return fcs.channel_components(part)


def _reads(part: ET.Element) -> set[str]:
    """Properties a flight-control part reads: inputs, function properties, table variables, and the
    property paths of its switch tests (``velocities/mach gt 0.9``)."""
    names = {fcs._signed(e.text)[0] for tag in ("input", "property", "independentVar") for e in part.iter(tag)}
    for test in part.iter("test"):
        names.update(tok.lstrip("-") for tok in (test.text or "").split() if "/" in tok)
    return {n for n in names if n}


def _aerodynamics(tree: ET.Element, folder: Path, root: Path) -> ET.Element | None:
    """The aircraft's <aerodynamics>, read from its file= where it has one (the Submarine Scout's)."""
    aero = tree.find("aerodynamics")
    if aero is None:
        return None
    try:
        return fcs.include(aero, folder, root, systems=False)
    except fcs.FcsError as exc:
        raise AircraftError(str(exc)) from None


def _aero_reads(aero: ET.Element | None) -> set[str]:
    if aero is None:
        return set()
    return {fcs._signed(e.text)[0] for tag in ("property", "independentVar") for e in aero.iter(tag)}


def _sub(parent: ET.Element, tag: str, text: str | None = None, **attrs) -> ET.Element:
    e = ET.SubElement(parent, tag, {k: str(v) for k, v in attrs.items()})
    if text is not None:
        e.text = text
    return e


def _fmt(x: float) -> str:
    return repr(float(x))


def _clipto(parent: ET.Element, lo: float, hi: float) -> None:
    clip = _sub(parent, "clipto")
    _sub(clip, "min", _fmt(lo))
    _sub(clip, "max", _fmt(hi))


def _pass_through(surfaces: tuple[Surface, ...], held: tuple[str, ...], kept: list[ET.Element]) -> ET.Element:
    fc = ET.Element("flight_control", {"name": "crmgen pass-through"})
    for s in surfaces:
        _sub(fc, "property", "fcs/crm/%s-cmd-deg" % s.name, value="0")
        _sub(fc, "property", "fcs/crm/%s-effectiveness" % s.name, value="1")
    for p in held:
        _sub(fc, "property", p, value="0")
    for s in surfaces:
        ch = _sub(fc, "channel", name=f"crmgen {s.name}")
        lo, hi = s.position_min_deg, s.position_max_deg
        # JSBSim's normalised command and trim, mapped as the aircraft maps a full command: +1 to the upper
        # limit, -1 to the lower one (a zero-centred scale, one slope per side), added to the flight code's.
        norm = _sub(ch, "summer", name=f"fcs/crm/{s.name}-norm-sum")
        for p in NORM_COMMANDS[s.name]:
            _sub(norm, "input", p)
        scale = _sub(ch, "aerosurface_scale", name=f"fcs/crm/{s.name}-norm-deg")
        _sub(scale, "input", f"fcs/crm/{s.name}-norm-sum")
        dom = _sub(scale, "domain")
        _sub(dom, "min", "-1")
        _sub(dom, "max", "1")
        rng = _sub(scale, "range")
        _sub(rng, "min", _fmt(lo))
        _sub(rng, "max", _fmt(hi))
        demand = _sub(ch, "summer", name=f"fcs/crm/{s.name}-demand-deg")
        _sub(demand, "input", f"fcs/crm/{s.name}-cmd-deg")
        _sub(demand, "input", f"fcs/crm/{s.name}-norm-deg")
        _clipto(demand, lo, hi)
        act = _sub(ch, "actuator", name=f"fcs/crm/{s.name}-pos-deg")
        _sub(act, "input", f"fcs/crm/{s.name}-demand-deg")
        _sub(act, "rate_limit", _fmt(s.rate_limit_deg_s))
        _clipto(act, lo, hi)
        seen = _sub(ch, "fcs_function", name=f"fcs/crm/{s.name}-seen-deg")   # what the aerodynamics see
        prod = _sub(_sub(seen, "function"), "product")
        _sub(prod, "property", f"fcs/crm/{s.name}-pos-deg")
        _sub(prod, "property", f"fcs/crm/{s.name}-effectiveness")
        for prop, sign in s.aero_properties:
            unit = prop.rsplit("-", 1)[-1]
            f = _sub(ch, "pure_gain", name=f"fcs/crm/{s.name}-to-{prop.replace('/', '-')}")
            _sub(f, "input", f"fcs/crm/{s.name}-seen-deg")
            _sub(f, "gain", _fmt(sign * (1.0 / DEG if unit == "rad" else 1.0)))
            _sub(f, "output", prop)
        for prop, sign in s.norm_properties:
            f = _sub(ch, "aerosurface_scale", name=f"fcs/crm/{s.name}-to-{prop.replace('/', '-')}")
            _sub(f, "input", f"fcs/crm/{s.name}-seen-deg")
            _sub(f, "gain", _fmt(sign))
            dom = _sub(f, "domain")
            _sub(dom, "min", _fmt(lo))
            _sub(dom, "max", _fmt(hi))
            rng = _sub(f, "range")
            _sub(rng, "min", "-1")
            _sub(rng, "max", "1")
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
            if x is None or v is None:
                raise AircraftError(f"{src}: a mass location's x is not a number")
            unit = loc.get("unit", "IN").upper()
            per_ft = {"IN": 12.0, "FT": 1.0, "M": 0.3048}.get(unit)
            if per_ft is None:
                raise AircraftError(f"{src}: mass location unit {unit!r} not understood (IN, FT, M)")
            x.text = f" {_fmt(v + knobs.cg_shift_ft * per_ft)} "


def _tied_forms(prop: str) -> set[str]:
    """``prop`` and, for a surface position JSBSim ties in rad and deg, its other unit."""
    t = fcs._tied(prop)
    return {prop} if t is None else {f"fcs/{t[0]}-pos-rad", f"fcs/{t[0]}-pos-deg"}


def plan(aircraft: str, aircraft_dir=None, fallback_limit_deg: float = 25.0,
         fallback_rate_deg_s: float = 60.0) -> tuple[ET.Element, Path, tuple[Surface, ...], tuple[str, ...],
                                                    list[ET.Element], tuple[str, ...], frozenset[str]]:
    """Read the aircraft and decide the copy (without writing it): the tree, its file, the surfaces, the
    properties held at 0, the channels kept, what was removed, and what the aerodynamics read."""
    src = source_file(aircraft, aircraft_dir)
    folder, root = src.parent, default_root()
    tree = _parse(src)
    if tree.tag != "fdm_config":
        raise AircraftError(f"{src}: not a JSBSim aircraft (root element <{tree.tag}>, expected <fdm_config>)")
    reads = _aero_reads(_aerodynamics(tree, folder, root))
    try:
        comps = fcs.components(tree, folder, root)
        rest = fcs.declared(tree, folder, root)
    except fcs.FcsError as exc:
        raise AircraftError(str(exc)) from None
    found: list[Surface] = []
    for name in SURFACES:
        props = tuple((p, sgn) for p, sgn in CANDIDATES[name] if p in reads)
        norms = tuple((p, sgn) for p, sgn in NORM_CANDIDATES[name] if p in reads)
        if not props:
            also = (f" (they read {', '.join(p for p, _ in norms)}, a normalised position with no deflection in "
                    f"degrees)" if norms else "")
            raise AircraftError(f"{src}: the aerodynamics read none of {', '.join(p for p, _ in CANDIDATES[name])}"
                                f"{also}: the aircraft has no {name} the flight code can command")
        pos = rate = None
        pos_src = rate_src = ""
        for prop, sign in props:
            lim = fcs.surface_limits(comps, prop, name, rest, sign)
            if pos is None and lim.position_deg is not None:
                pos, pos_src = lim.position_deg, f"the aircraft's FCS ({lim.position_source})"
            if rate is None and lim.rate_deg_s is not None:
                rate, rate_src = lim.rate_deg_s, f"the aircraft's FCS ({lim.rate_source})"
            if pos is None:
                pos_src = lim.position_source
            if rate is None:
                rate_src = lim.rate_source
        if pos is None:
            pos, pos_src = (-fallback_limit_deg, fallback_limit_deg), f"fallback --fallback-limit-deg ({pos_src})"
        if rate is None:
            rate, rate_src = fallback_rate_deg_s, f"fallback --fallback-rate-deg-s ({rate_src})"
        found.append(Surface(name=name, aero_properties=props, position_min_deg=float(pos[0]),
                                position_max_deg=float(pos[1]), rate_limit_deg_s=float(rate),
                                position_source=pos_src, rate_source=rate_src, norm_properties=norms))
    surfaces = tuple(found)
    driven = {p for s in surfaces for p, _ in (*s.aero_properties, *s.norm_properties)}
    kept, removed = [], []
    removed_written: set[str] = set()      # what the removed parts wrote: read elsewhere, it is held at 0
    kept_parts: list[ET.Element] = []
    watched = {f for p in driven for f in _tied_forms(p)} | {p for s in SURFACES for p in NORM_COMMANDS[s]}
    for where, elem, content in fcs.parts(tree, folder, root):
        if where == "flight_control":
            for ch in (content.iter("channel") if content is not None else ()):
                written = [p for c in ch if c.tag in fcs.COMPONENTS for p in _written(c)]
                # what the channel hands the rest of the aircraft: its outputs and the properties named as
                # paths (a name without a path binds a property only the channel's own steps read)
                handed = [p for c in ch if c.tag in fcs.COMPONENTS for p in _written(c)[:-1] +
                          ([c.get("name", "").strip()] if "/" in c.get("name", "") else [])]
                if handed and all(ENGINE_CONTROL.match(p) for p in handed):
                    kept.append(ch)
                    kept_parts.append(ch)
                else:
                    removed.append(f"flight_control channel {ch.get('name', '?')!r}")
                    removed_written.update(written)
        elif where == "autopilot":
            removed.append(f"autopilot {elem.get('file') or elem.get('name', '?')!r}")
        elif content is not None:    # a system file JSBSim cannot find it reports itself when loading
            written = [p for c in fcs.channel_components(content) for p in _written(c)]
            if any(p in watched for p in written):
                removed.append(where)
                removed_written.update(written)
            else:
                kept_parts.append(content)
    kept_written = {p for part in kept_parts for c in _components_of(part) for p in _written(c)}
    still_read = reads | {p for part in kept_parts for p in _reads(part)}
    held = tuple(sorted(p for p in (still_read & removed_written) | {r for r in reads if r.startswith("fcs/")}
                        if p not in driven and p not in kept_written and not standard(p)))
    return tree, src, surfaces, held, kept, tuple(removed), frozenset(reads)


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
    tree, src, surfaces, held, kept, removed, reads = plan(aircraft, aircraft_dir, fallback_limit_deg,
                                                           fallback_rate_deg_s)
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
                held_at_zero=held, removed=removed, gear_retractable=retractable,
                angle_rates=tuple(p for p in ANGLE_RATES if p in reads))
