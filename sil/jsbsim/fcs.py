"""What a JSBSim aircraft's flight control does between a normalised command and a surface position, read from
its XML the way JSBSim runs it (src/models/flight_control/ of JSBSim 1.3: FGGain, FGKinemat, FGActuator,
FGSummer, FGFCSComponent::Clip; FGFCS for the surface properties it ties).

``components(tree, folder, root)`` lists every flight-control component in JSBSim's execution order: the
``<system>`` elements in document order, then ``<autopilot>``, then ``<flight_control>`` (FGFDMExec::LoadModel),
each with the properties it reads and writes (its ``<output>``s and the property its name binds to:
``fcs/`` + the name in lower case with spaces as dashes, unless the name is a property path).

``surface_limits(comps, prop, surface)`` answers, for the property ``prop`` the aerodynamics read:

- **position**: where a full normalised command puts the surface, -1 and +1 on the surface's command
  (``fcs/elevator-cmd-norm``, ...), the trims and every other command at 0 and the aircraft at rest (every
  property no component writes at the value the aircraft declares, else 0). Each component maps the interval
  its inputs can take to the interval of its output, as JSBSim computes it at steady state: a summer adds, a
  gain multiplies, an ``aerosurface_scale`` maps its domain onto its range (zero-centred unless it says
  otherwise) and then multiplies by its ``gain``, a ``kinematic`` scales by its last detent and stays between
  its first and last, an ``actuator`` passes its input (one with a ``lag`` of 0 keeps its first output, 0, as
  FGActuator does), every ``clipto`` clips; a component whose steady output this reading cannot know (a PID or
  an integrator driven by the command, a table-scheduled gain, an ``fcs_function``) can give anything its
  ``clipto`` allows. The limits are the hull of the two intervals, per
  side (a surface that moves -28 and +23 deg keeps both), in deg: a ``-rad`` property is converted, and a
  writer of the ``-deg`` form of a surface JSBSim ties to the ``-rad`` one (FGFCS: elevator, left and right
  aileron, rudder, flap, speedbrake, spoiler) counts for it;
- **rate**: the slowest rate the surface moves at anywhere on its travel, from the rate limiters on the chain
  of single-input components above it (a ``kinematic``'s traverse, segment by segment; an ``actuator``'s
  constant ``rate_limit``, the smaller of its increasing and decreasing senses), each multiplied by the slope of
  what lies between it and the surface at each point of the travel (a zero-centred scale has one slope per
  side). A component with more than one input on the chain (a summer adding a stability augmentation)
  ends it: what is above it does not bound the surface's rate.

Either is None where the flight control defines none, with a one-line reason.
"""

from __future__ import annotations

import math
import re
import xml.etree.ElementTree as ET
from dataclasses import dataclass, field
from pathlib import Path

#: Flight-control components JSBSim knows (FGFCSComponent), by element name.
COMPONENTS = ("actuator", "aerosurface_scale", "kinematic", "pure_gain", "summer", "scheduled_gain", "switch",
              "fcs_function", "pid", "lag_filter", "lead_lag_filter", "washout_filter", "second_order_filter",
              "integrator", "deadband", "gradient", "distributor", "linear_actuator", "magnetometer",
              "accelerometer", "gyro", "sensor", "angle", "waypoint_heading", "waypoint_distance")
DEG = 180.0 / math.pi
#: Surfaces whose -rad and -deg positions FGFCS ties together (writing one sets the other); -norm is separate.
TIED_SURFACES = ("elevator", "left-aileron", "right-aileron", "rudder", "flap", "speedbrake", "spoiler")
#: The normalised pilot command of each commanded surface (FGFCS), and the trims beside it.
COMMANDS = {"elevator": "fcs/elevator-cmd-norm", "aileron": "fcs/aileron-cmd-norm", "rudder": "fcs/rudder-cmd-norm"}
INF = math.inf


class FcsError(ValueError):
    """An aircraft file the reading cannot follow (a system file that is not XML)."""


# -- intervals ---------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class Interval:
    lo: float
    hi: float

    @property
    def bounded(self) -> bool:
        return math.isfinite(self.lo) and math.isfinite(self.hi)

    def __add__(self, other: "Interval") -> "Interval":
        return Interval(self.lo + other.lo, self.hi + other.hi)

    def scale(self, g: float) -> "Interval":
        if g == 0.0:
            return ZERO
        a, b = self.lo * g, self.hi * g
        return Interval(min(a, b), max(a, b))

    def clip(self, lo: float, hi: float) -> "Interval":
        return Interval(min(max(self.lo, lo), hi), max(min(self.hi, hi), lo))

    def hull(self, other: "Interval") -> "Interval":
        return Interval(min(self.lo, other.lo), max(self.hi, other.hi))

    def point(self) -> bool:
        return self.lo == self.hi


ZERO = Interval(0.0, 0.0)
ANY = Interval(-INF, INF)


def _number(text: str | None) -> float | None:
    try:
        v = float((text or "").strip())
    except ValueError:
        return None
    return v if math.isfinite(v) else None


def _num(elem: ET.Element | None) -> float | None:
    return None if elem is None else _number(elem.text)


def _minmax(elem: ET.Element | None) -> tuple[float, float] | None:
    if elem is None:
        return None
    lo, hi = _num(elem.find("min")), _num(elem.find("max"))
    return None if lo is None or hi is None else (lo, hi)


def property_name(name: str) -> str:
    """The property a component named ``name`` binds to (FGFCSComponent::bind, mkPropertyName)."""
    if "/" in name:
        return name.strip()
    return "fcs/" + "".join("-" if c.isspace() else c.lower() for c in name.strip())


def _signed(text: str | None) -> tuple[str, float]:
    t = (text or "").strip()
    return (t[1:].strip(), -1.0) if t.startswith("-") else (t, 1.0)


# -- the components ----------------------------------------------------------------------------------------
@dataclass
class Component:
    tag: str
    name: str
    elem: ET.Element
    inputs: list[tuple[str, float]]      # (property, sign)
    writes: list[str]
    order: int
    where: str                           # "flight_control", "autopilot" or "system 'NAME'"

    @property
    def label(self) -> str:
        return f"{self.tag} {self.name!r}"


def include(elem: ET.Element, folder: Path, root: Path, systems: bool) -> ET.Element | None:
    """The content of an element with ``file=`` as JSBSim finds it (FGModelLoader, CheckPathName: the name with
    ``.xml`` appended unless it has that extension, in the aircraft's folder; for a system also its
    ``Systems/``, ``systems/`` and the installation's ``systems/``); the element itself without ``file=``; None
    when the file is not found (JSBSim reports that itself when it loads the aircraft)."""
    name = elem.get("file")
    if name is None:
        return elem
    fname = name if name.endswith(".xml") else name + ".xml"
    places = [folder] + ([folder / "Systems", folder / "systems", root / "systems"] if systems else [])
    for base in places:
        cand = base / fname
        if cand.is_file():
            try:
                return ET.parse(cand).getroot()
            except ET.ParseError as exc:
                raise FcsError(f"{cand}: not readable as XML ({exc})") from None
    return None


def parts(tree: ET.Element, folder: Path, root: Path) -> list[tuple[str, ET.Element, ET.Element | None]]:
    """(where, element, content) of every system, the autopilot and the flight control, in JSBSim's order."""
    out = []
    for e in tree.findall("system"):
        out.append((f"system {(e.get('file') or e.get('name') or '?')!r}", e, include(e, folder, root, True)))
    for tag in ("autopilot", "flight_control"):
        found = tree.find(tag)
        if found is not None:
            out.append((tag, found, include(found, folder, root, True)))
    return out


def channel_components(content: ET.Element) -> list[ET.Element]:
    return [c for ch in content.iter("channel") for c in ch if c.tag in COMPONENTS]


def components(tree: ET.Element, folder: Path, root: Path) -> list[Component]:
    comps: list[Component] = []
    for where, _, content in parts(tree, folder, root):
        if content is None:
            continue
        for c in channel_components(content):
            name = c.get("name", "?")
            writes = [_signed(o.text)[0] for o in c.findall("output")]
            writes.append(property_name(name))
            inputs = [_signed(i.text) for i in c.findall("input")]
            comps.append(Component(c.tag, name, c, inputs, writes, len(comps), where))
    return comps


def declared(tree: ET.Element, folder: Path, root: Path) -> dict[str, float]:
    """Properties the aircraft declares with a value (``<property value="1">...</property>`` in its systems and
    flight control): their value at rest."""
    out: dict[str, float] = {}
    for _, _, content in parts(tree, folder, root):
        if content is None:
            continue
        for p in content.iter("property"):
            v = _number(p.get("value"))
            if v is not None and p.text and p.text.strip():
                out[p.text.strip()] = v
    return out


def _tied(prop: str) -> tuple[str, str] | None:
    m = re.fullmatch(r"fcs/(" + "|".join(TIED_SURFACES) + r")-pos-(rad|deg)", prop)
    return (m.group(1), m.group(2)) if m else None


def writers(comps: list[Component], prop: str) -> list[tuple[Component, float]]:
    """The components that write ``prop``, in execution order, with the factor from what they write to
    ``prop`` (a writer of a tied surface's other unit counts, converted)."""
    tied = _tied(prop)
    other, factor = None, 1.0
    if tied is not None:
        other = f"fcs/{tied[0]}-pos-{'deg' if tied[1] == 'rad' else 'rad'}"
        factor = 1.0 / DEG if tied[1] == "rad" else DEG
    out = []
    for c in comps:
        if prop in c.writes:
            out.append((c, 1.0))
        elif other is not None and other in c.writes:
            out.append((c, factor))
    return out


# -- steady state at a full command ------------------------------------------------------------------------
class _Evaluator:
    """Intervals of every property at steady state for one command (see the module docstring)."""

    def __init__(self, comps: list[Component], rest: dict[str, float], sources: dict[str, float]):
        self.comps, self.rest, self.sources = comps, rest, sources
        self.memo: dict[tuple[str, int], Interval] = {}
        self.busy: set[tuple[str, int]] = set()

    def value(self, prop: str, before: int = 1 << 30) -> Interval:
        """``prop`` as a component at position ``before`` of the execution order reads it (the last writer
        before it; without one, the last writer of the frame before)."""
        if prop in self.sources:
            return Interval(self.sources[prop], self.sources[prop])
        ws = writers(self.comps, prop)
        if not ws:
            v = self.rest.get(prop, 0.0)
            return Interval(v, v)
        earlier = [w for w in ws if w[0].order < before]
        comp, factor = (earlier or ws)[-1]
        key = (prop, comp.order)
        if key in self.memo:
            return self.memo[key]
        if key in self.busy:            # a loop through the frame before: its steady value is not read here
            return ANY
        self.busy.add(key)
        out = self.output(comp).scale(factor)
        self.busy.discard(key)
        self.memo[key] = out
        return out

    def inputs(self, c: Component) -> list[Interval]:
        return [self.value(p, c.order).scale(s) for p, s in c.inputs]

    def output(self, c: Component) -> Interval:
        e, tag = c.elem, c.tag
        ins = self.inputs(c)
        first = ins[0] if ins else ZERO
        quiet = all(i == ZERO for i in ins)
        if tag == "summer":
            out = ZERO
            for i in ins:
                out = out + i
            bias = _num(e.find("bias"))
            out = out + Interval(bias, bias) if bias else out
        elif tag in ("pure_gain", "scheduled_gain"):
            g = _num(e.find("gain")) if e.find("gain") is not None else 1.0
            if quiet:
                out = ZERO
            elif tag == "pure_gain" and g is not None:
                out = first.scale(g)
            else:
                out = ANY                # a gain from a property or a table: not known here
        elif tag == "aerosurface_scale":
            out = _scale_image(e, first)
        elif tag == "kinematic":
            det = _detents(e)
            if det is None:
                out = ANY
            else:
                lo, hi = det[0][0], det[-1][0]
                x = first.scale(hi) if e.find("noscale") is None else first
                out = x.clip(lo, hi) if x.bounded else Interval(lo, hi)
        elif tag == "actuator":
            bias = _num(e.find("bias")) or 0.0
            lag = _num(e.find("lag")) if e.find("lag") is not None else None
            # FGActuator::Lag with a lag of 0 keeps the output of its first frame for ever (ca = 0, cb = 1): at
            # rest, 0 (the F-22's elevator actuator)
            out = ZERO if lag is not None and lag <= 0.0 else first + Interval(bias, bias)
        elif tag in ("lag_filter", "lead_lag_filter", "second_order_filter", "washout_filter"):
            dc = _dc_gain(e)
            out = ZERO if quiet else (ANY if dc is None else first.scale(dc))
        elif tag == "deadband":
            w = _num(e.find("width")) or 0.0
            g = _num(e.find("gain")) if e.find("gain") is not None else 1.0
            band = lambda x: 0.0 if abs(x) <= w / 2 else x - math.copysign(w / 2, x)  # noqa: E731
            out = ANY if g is None or not first.bounded else Interval(band(first.lo), band(first.hi)).scale(g)
        elif tag == "switch":
            out = None
            for v in [d.get("value") for d in e.iter("default")] + [t.get("value") for t in e.iter("test")]:
                if v is None:
                    continue
                n = _number(v)
                iv = Interval(n, n) if n is not None else self.value(*_signed(v)[:1], c.order).scale(_signed(v)[1])
                out = iv if out is None else out.hull(iv)
            out = ZERO if out is None else out
        else:                            # pid, integrator, fcs_function, sensors, ...: anything when driven
            out = ZERO if quiet and tag in ("pid", "integrator") else ANY
        clip_e = e.find("clipto")
        clip = _minmax(clip_e)
        if clip is not None and clip_e is not None and clip[0] <= clip[1] and clip_e.get("type") != "cyclic":
            out = out.clip(*clip)
        return out


def _detents(e: ET.Element) -> list[tuple[float, float]] | None:
    pts = [(_num(s.find("position")), _num(s.find("time"))) for s in e.iter("setting")]
    out = [(p, t) for p, t in pts if p is not None and t is not None]
    if len(pts) < 2 or len(out) != len(pts):
        return None
    return out


def _domain_range(e: ET.Element) -> tuple[tuple[float, float], tuple[float, float]] | None:
    rng = _minmax(e.find("range"))
    dom = _minmax(e.find("domain")) or (-1.0, 1.0)
    return None if rng is None else (dom, rng)


def _zero_centred(e: ET.Element) -> bool:
    z = e.find("zero_centered")
    return not (z is not None and (z.text or "").strip() in ("0", "false"))


def scale_function(e: ET.Element):
    """FGGain's aerosurface_scale as a function of its input (None where its range or gain is not a number)."""
    dr = _domain_range(e)
    g = _num(e.find("gain")) if e.find("gain") is not None else 1.0
    if dr is None or g is None:
        return None
    (dmin, dmax), (rmin, rmax) = dr
    if _zero_centred(e):
        def f(x: float) -> float:
            if x == 0.0:
                return 0.0
            return (x / dmax * rmax if x > 0.0 else x / dmin * rmin) * g
    else:
        def f(x: float) -> float:
            return (rmin + (x - dmin) / (dmax - dmin) * (rmax - rmin)) * g
    return f


def _scale_image(e: ET.Element, x: Interval) -> Interval:
    f = scale_function(e)
    dr = _domain_range(e)
    if f is None or dr is None:
        return ANY
    if not x.bounded:                   # an input this reading cannot bound: the domain it is made for
        x = Interval(*dr[0])
    pts = [x.lo, x.hi] + ([0.0] if x.lo < 0.0 < x.hi else [])
    vals = [f(p) for p in pts]
    return Interval(min(vals), max(vals))


def _dc_gain(e: ET.Element) -> float | None:
    c = {k: _num(e.find(k)) for k in ("c1", "c2", "c3", "c4", "c5", "c6")}
    if e.tag == "lag_filter":
        return 1.0
    if e.tag == "washout_filter":
        return 0.0
    num, den = (c["c2"], c["c4"]) if e.tag == "lead_lag_filter" else (c["c3"], c["c6"])
    if num is None or den is None or den == 0.0:
        return None
    return num / den


# -- what a surface gets -----------------------------------------------------------------------------------
@dataclass(frozen=True)
class Limits:
    """A surface's limits in deg and deg/s as the flight control defines them, each None where it defines none,
    with one line saying where each came from (or why there is none)."""

    position_deg: tuple[float, float] | None
    position_source: str
    rate_deg_s: float | None
    rate_source: str
    path: tuple[str, ...] = field(default_factory=tuple)   # the components from the surface up to the command


def _unit(prop: str) -> float:
    return DEG if prop.endswith("-rad") else 1.0


def surface_limits(comps: list[Component], prop: str, surface: str, rest: dict[str, float] | None = None,
                   sign: float = 1.0) -> Limits:
    """Limits of the surface ``surface`` (elevator, aileron, rudder) as its aerodynamic property ``prop`` (times
    ``sign``: the right aileron deflects opposite to the aileron) shows them; see the module docstring."""
    rest = rest or {}
    ws = writers(comps, prop)
    if not ws:
        why = f"nothing in the aircraft's flight control writes {prop}"
        return Limits(None, why, None, why)
    unit = _unit(prop) * sign
    ivs = []
    for u in (-1.0, 1.0):
        sources = {p: 0.0 for p in (*COMMANDS.values(), "fcs/pitch-trim-cmd-norm", "fcs/roll-trim-cmd-norm",
                                    "fcs/yaw-trim-cmd-norm")}
        sources[COMMANDS[surface]] = u
        ivs.append(_Evaluator(comps, rest, sources).value(prop).scale(unit))
    hull = ivs[0].hull(ivs[1])
    path = _command_path(comps, prop, surface, rest)
    through = " <- ".join(path)
    if not hull.bounded:
        pos, pos_src = None, f"no bound on {prop} at a full command ({through})"
    elif hull.lo == hull.hi:
        pos, pos_src = None, f"a full command leaves {prop} at {hull.lo:.4g} deg ({through})"
    elif not hull.lo <= 0.0 <= hull.hi:
        pos, pos_src = None, (f"a full command moves {prop} to {hull.lo:.4g}..{hull.hi:.4g} deg, a travel that "
                              f"does not include 0 ({through})")
    else:
        pos, pos_src = (hull.lo, hull.hi), f"a full command through {through}"
    rate, rate_src = _rate(comps, prop, surface, rest, unit)
    return Limits(pos, pos_src, rate, rate_src, tuple(path))


def _command_path(comps, prop, surface, rest) -> list[str]:
    """Labels of the components from the surface up the inputs that carry the command."""
    out = []
    evs = []
    for u in (-1.0, 1.0):
        srcs = {COMMANDS[surface]: u}
        evs.append(_Evaluator(comps, rest, srcs))
    cur, before = prop, 1 << 30
    for _ in range(40):
        ws = [w for w in writers(comps, cur) if w[0].order < before] or writers(comps, cur)
        if not ws:
            break
        c = ws[-1][0]
        if c.label in out:
            break
        out.append(c.label)
        carrying = [p for p, _ in c.inputs if evs[0].value(p, c.order) != evs[1].value(p, c.order)]
        if not carrying:
            break
        cur, before = carrying[0], c.order
    return out


def _rate(comps, prop, surface, rest, unit) -> tuple[float | None, str]:
    """The surface's slowest rate over its travel from the rate limiters above it (module docstring)."""
    chain: list[tuple[Component, float]] = []       # (component, factor to the property below it)
    cur, before = prop, 1 << 30
    found: list[tuple[float, str]] = []
    for _ in range(40):
        ws = [w for w in writers(comps, cur) if w[0].order < before] or writers(comps, cur)
        if not ws:
            break
        c, factor = ws[-1]
        chain.append((c, factor))
        limiter = _limiter(c)
        if limiter is not None:
            travel = _Evaluator(comps, rest, {COMMANDS[surface]: -1.0}).output(c).hull(
                _Evaluator(comps, rest, {COMMANDS[surface]: 1.0}).output(c))
            r = _slowest(limiter, chain, travel)
            if r is not None:
                found.append((abs(r * unit), " <- ".join(x.label for x, _ in chain)))
        if len(c.inputs) != 1:
            break
        cur, before = c.inputs[0][0], c.order
    labels = " <- ".join(x.label for x, _ in chain) or prop
    if not found:
        return None, f"no rate limiter on the path {labels}"
    rate, path = min(found)
    return rate, f"the slowest point of the travel, rate limiter on the path {path}"


def _limiter(c: Component):
    """(kind, segments) of a rate limiter: segments [(x0, x1, rate)] of its output (rate inf: no limit)."""
    if c.tag == "kinematic":
        det = _detents(c.elem)
        if det is None:
            return None
        segs = [(p0, p1, abs(p1 - p0) / t1 if t1 > 0.0 else INF) for (p0, _), (p1, t1) in zip(det, det[1:])]
        return segs
    if c.tag == "actuator":
        rates = []
        for r in c.elem.findall("rate_limit"):
            v = _num(r)
            if v is None:
                return None               # a rate from a property: not known here
            rates.append(abs(v))
        if not rates or min(rates) == 0.0:
            return None                   # JSBSim reads a zero rate limit as none
        return [(-INF, INF, min(rates))]
    return None


def _slowest(segs, chain, travel: Interval) -> float | None:
    """Min over the limiter's travel of its rate times the slope from its output to the surface (chain[0] is the
    surface's writer, chain[-1] the limiter)."""
    below = chain[:-1][::-1]                        # from just below the limiter down to the surface
    fs = []
    for c, factor in below:
        f = _map(c)
        if f is None:
            return None
        fs.append((f, factor))
    lim_factor = chain[-1][1]

    def down(x: float) -> float:
        v = x * lim_factor
        for f, factor in fs:
            v = f(v) * factor
        return v

    lo, hi = travel.lo, travel.hi
    if not (math.isfinite(lo) and math.isfinite(hi)) or hi <= lo:
        return None
    # Piecewise linear: breakpoints at the segments' ends and at 0 (a zero-centred scale's kink), refined.
    cuts = sorted({lo, hi, *(x for s in segs for x in s[:2] if lo < x < hi), *([0.0] if lo < 0.0 < hi else [])})
    pts = []
    for a, b in zip(cuts, cuts[1:]):
        pts += [a + (b - a) * k / 64.0 for k in range(64)]
    pts.append(hi)
    best = None
    for a, b in zip(pts, pts[1:]):
        slope = abs(down(b) - down(a)) / (b - a)
        if slope <= 1e-12:
            continue                                 # clipped downstream: the surface does not move there
        mid = 0.5 * (a + b)
        rate = next((s[2] for s in segs if s[0] <= mid <= s[1]), segs[0][2])
        r = rate * slope
        best = r if best is None else min(best, r)
    return None if best is None or not math.isfinite(best) else best


def _map(c: Component):
    """The steady map of a single-input component below a rate limiter (None where not known here)."""
    e = c.elem
    clip = _minmax(e.find("clipto"))

    def clipped(f):
        if clip is None:
            return f
        return lambda x: min(max(f(x), clip[0]), clip[1])

    sign = c.inputs[0][1] if c.inputs else 1.0
    if c.tag == "aerosurface_scale":
        f = scale_function(e)
        return None if f is None else clipped(lambda x: f(sign * x))
    if c.tag == "pure_gain":
        g = _num(e.find("gain"))
        return None if g is None else clipped(lambda x: g * sign * x)
    if c.tag in ("actuator", "summer"):
        bias = _num(e.find("bias")) or 0.0
        return clipped(lambda x: sign * x + bias)
    if c.tag == "lag_filter":
        return clipped(lambda x: sign * x)
    if c.tag == "kinematic":
        det = _detents(e)
        if det is None:
            return None
        lo, hi = det[0][0], det[-1][0]
        k = hi if e.find("noscale") is None else 1.0
        return clipped(lambda x: min(max(sign * x * k, lo), hi))
    return None
