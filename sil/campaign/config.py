"""Campaign files (``campaigns/*.toml``): which scenario, which flight code, how many cases, what is dispersed.

Schema (every key is checked; an unknown key is an error, so that a typo never falls back to a default)::

    schema = 1
    name = "ghv_roll45"                      # output directory build/campaign/<name>/ unless --out
    description = "..."
    scenario = "../scenarios/c_uncertain_adaptive.toml"   # set-points, envelope, FCU trim, plant knobs (the
                                                           # centre of every dispersion not given below)
    design = "../vehicles/ghv_m6_80kft_linearized.toml"    # the flight code is generated from it
    numeric = "float32"                      # or "fixed"
    cases = 200                              # --cases overrides
    seed = 2014                              # campaign seed: case i has seed SeedSequence([seed, i])
    duration_s = 30.0                        # optional: overrides the scenario's duration
    controllers = ["baseline", "adaptive"]   # flown for every case (same vehicle, same sensor noise)
    [engine]
    batch_size = 32                          # cases per task: 2 x batch_size vehicles stepped per call
    full_stack_sample = 2                    # the first K cases are also flown through the CAN/MAVLink SIL
    [dispersions]                            # each: a number (constant) or a distribution table
    cg_shift_ft = { dist = "uniform", low = 0.0, high = 2.0 }
    effectiveness = { dist = "uniform", low = 0.4, high = 1.0 }   # every surface
    effectiveness_elevator = 1.0             # per surface, multiplies the above
    effectiveness_aileron = 1.0
    effectiveness_rudder = 1.0
    cl_scale = { dist = "normal", mean = 0.5, std = 0.2, low = 0.1, high = 1.0 }   # clipped to [low, high]
    delay_s = { dist = "choice", values = [0.0, 0.0025, 0.005] }
    [dispersions.noise]                      # sensor noise standard deviation per channel (channel units)
    p = 1e-4
    [dispersions.bias]                       # sensor bias per channel (channel units)
    q = { dist = "uniform", low = -1e-4, high = 1e-4 }
    [dispersions.initial]                    # offsets from the trim of the vehicle flown
    phi_deg = { dist = "uniform", low = -2.0, high = 2.0 }

Relative paths are relative to the campaign file. Distributions: ``constant`` (value), ``uniform`` (low,
high), ``normal`` (mean, std, and low/high where the quantity is bounded: the draw is clipped), ``choice``
(values, equally likely).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from generator import tomlio
from generator.codegen import backends
from generator.errors import CrmgenError


class CampaignError(CrmgenError, ValueError):
    """A campaign file or option is malformed; the message names the file and the key."""


CONTROLLERS = ("baseline", "adaptive")
DISTS = {"constant": ("value",), "uniform": ("low", "high"), "normal": ("mean", "std", "low", "high"),
         "choice": ("values",)}

#: Scalar dispersions and the range a value must lie in (None: unbounded on that side), with units.
SCALARS = {
    "cg_shift_ft": (-5.0, 5.0, "ft, positive aft"),
    "effectiveness": (0.05, 1.5, "fraction of nominal, every surface"),
    "effectiveness_elevator": (0.05, 1.5, "fraction, elevator (multiplies effectiveness)"),
    "effectiveness_aileron": (0.05, 1.5, "fraction, aileron"),
    "effectiveness_rudder": (0.05, 1.5, "fraction, rudder"),
    "cl_scale": (0.01, 2.0, "scale of C_lb, C_lp, C_lr (GHV)"),
    "mass_scale": (0.5, 2.0, "mass and inertia scale (JSBSim: empty weight and inertias)"),
    "delay_s": (0.0, 0.1, "s, sensor delay (whole 400 Hz samples)"),
}
#: Initial-condition offsets from trim, and their ranges.
INITIAL = {
    "phi_deg": (-60.0, 60.0), "alpha_deg": (-5.0, 5.0), "beta_deg": (-5.0, 5.0),
    "p_deg_s": (-30.0, 30.0), "q_deg_s": (-10.0, 10.0), "r_deg_s": (-10.0, 10.0),
}
_TOP = {"schema", "name", "description", "scenario", "design", "numeric", "cases", "seed", "duration_s",
        "controllers", "engine", "dispersions"}
_ENGINE = {"batch_size": 32, "full_stack_sample": 0}


@dataclass(frozen=True)
class Dist:
    """One seeded distribution; ``key`` is where it came from (for messages and result columns)."""

    key: str
    kind: str
    params: tuple[float, ...]

    def sample(self, rng) -> float:
        if self.kind == "constant":
            return self.params[0]
        if self.kind == "uniform":
            return float(rng.uniform(self.params[0], self.params[1]))
        if self.kind == "normal":
            mean, std, lo, hi = self.params
            return float(min(max(rng.normal(mean, std), lo), hi))
        return float(self.params[int(rng.integers(len(self.params)))])

    @property
    def support(self) -> tuple[float, float]:
        if self.kind == "constant":
            return self.params[0], self.params[0]
        if self.kind in ("uniform", "normal"):
            return (self.params[0], self.params[1]) if self.kind == "uniform" else (self.params[2], self.params[3])
        return min(self.params), max(self.params)

    def describe(self) -> str:
        p = self.params
        if self.kind == "constant":
            return f"{p[0]:g}"
        if self.kind == "uniform":
            return f"U({p[0]:g}, {p[1]:g})"
        if self.kind == "normal":
            return f"N({p[0]:g}, {p[1]:g}^2) in [{p[2]:g}, {p[3]:g}]"
        return "one of {" + ", ".join(f"{v:g}" for v in p) + "}"


@dataclass(frozen=True)
class Campaign:
    path: str
    name: str
    description: str
    scenario_path: str
    design_path: str
    numeric: str
    cases: int
    seed: int
    duration_s: float | None
    controllers: tuple[str, ...]
    batch_size: int
    full_stack_sample: int
    dispersions: tuple[Dist, ...] = field(default_factory=tuple)   # sorted by key

    def dist(self, key: str) -> Dist | None:
        for d in self.dispersions:
            if d.key == key:
                return d
        return None

    def canonical(self) -> dict:
        """What decides every case's result (not the case count): resume refuses results of another."""
        import hashlib

        def sha(path: str) -> str:
            return hashlib.sha256(Path(path).read_bytes()).hexdigest()

        return {"scenario_sha256": sha(self.scenario_path), "design_sha256": sha(self.design_path),
                "numeric": self.numeric,
                "seed": self.seed, "duration_s": self.duration_s, "controllers": list(self.controllers),
                "dispersions": [[d.key, d.kind, list(d.params)] for d in self.dispersions]}


def _fail(path: str, key: str, msg: str) -> CampaignError:
    return CampaignError(f"{path}: {key}: {msg}")


def _num(v: Any, path: str, key: str) -> float:
    if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(float(v)):
        raise _fail(path, key, f"expected a finite number, got {v!r}")
    return float(v)


def _int(v: Any, path: str, key: str, lo: int, hi: int) -> int:
    if isinstance(v, bool) or not isinstance(v, int):
        raise _fail(path, key, f"expected an integer, got {v!r}")
    if not lo <= v <= hi:
        raise _fail(path, key, f"must be in [{lo}, {hi}], got {v}")
    return v


def _dist(v: Any, path: str, key: str, lo: float | None, hi: float | None) -> Dist:
    if not isinstance(v, dict):
        d = Dist(key, "constant", (_num(v, path, key),))
    else:
        kind = v.get("dist")
        if kind not in DISTS:
            raise _fail(path, f"{key}.dist", f"expected one of {', '.join(DISTS)}, got {kind!r}")
        names = DISTS[kind]
        for k in sorted(v):
            if k != "dist" and k not in names:
                raise _fail(path, f"{key}.{k}", f"unknown key for dist = {kind!r} (known: {', '.join(names)})")
        if kind == "choice":
            vals = v.get("values")
            if not isinstance(vals, list) or not vals:
                raise _fail(path, f"{key}.values", "expected a non-empty list of numbers")
            d = Dist(key, kind, tuple(_num(x, path, f"{key}.values[{i}]") for i, x in enumerate(vals)))
        else:
            params = []
            for k in names:
                if k not in v:
                    if kind == "normal" and k in ("low", "high"):
                        bound = lo if k == "low" else hi
                        if bound is None:
                            params.append(-math.inf if k == "low" else math.inf)
                            continue
                        raise _fail(path, f"{key}.{k}", "missing: a normal dispersion of a bounded quantity needs "
                                                        "low and high (the draw is clipped to them)")
                    raise _fail(path, f"{key}.{k}", "missing")
                params.append(_num(v[k], path, f"{key}.{k}"))
            d = Dist(key, kind, tuple(params))
            a, b = d.support
            if a > b:
                raise _fail(path, key, f"low {a:g} is above high {b:g}")
            if kind == "normal" and params[1] < 0.0:
                raise _fail(path, f"{key}.std", f"must be >= 0, got {params[1]:g}")
    a, b = d.support
    if (lo is not None and a < lo) or (hi is not None and b > hi):
        rng = f"[{'-inf' if lo is None else f'{lo:g}'}, {'inf' if hi is None else f'{hi:g}'}]"
        raise _fail(path, key, f"values {a:g} .. {b:g} leave the valid range {rng}")
    return d


def _path(v: Any, base: Path, path: str, key: str) -> str:
    if not isinstance(v, str) or not v:
        raise _fail(path, key, f"expected a file path, got {v!r}")
    p = (base / v).resolve() if not Path(v).is_absolute() else Path(v)
    if not p.is_file():
        raise _fail(path, key, f"no such file {v!r} (relative to the campaign file)")
    return str(p)


def load(path: str | Path, cases: int | None = None) -> Campaign:
    """Load and validate a campaign file; ``cases`` (from --cases) replaces its case count.

    Raises
    ------
    CampaignError
        Unreadable file, TOML syntax, unknown or missing key, wrong type or a range left, naming the key.
    """
    from sil.plant.sensors import CHANNELS

    p = str(path)
    doc = tomlio.read(p, CampaignError, "campaign file")
    base = Path(p).resolve().parent
    tomlio.check_top(p, doc, _TOP, CampaignError)
    for k in ("name", "scenario", "design", "cases", "seed"):
        if k not in doc:
            raise _fail(p, k, "missing")
    name = doc["name"]
    if not isinstance(name, str) or not name or not all(c.isalnum() or c in "_-" for c in name):
        raise _fail(p, "name", f"expected letters, digits, '_' or '-', got {name!r}")
    desc = doc.get("description", "")
    if not isinstance(desc, str):
        raise _fail(p, "description", "expected a string")
    numeric = doc.get("numeric", backends.default().name)
    if numeric not in backends.names():
        raise _fail(p, "numeric", f"expected one of {', '.join(backends.names())}, got {numeric!r}")
    n = _int(doc["cases"], p, "cases", 1, 10_000_000)
    if cases is not None:
        if isinstance(cases, bool) or not isinstance(cases, int) or cases < 1:
            raise CampaignError(f"--cases: expected a positive integer, got {cases!r}")
        n = cases
    seed = _int(doc["seed"], p, "seed", 0, 2**63 - 1)
    duration = None
    if "duration_s" in doc:
        duration = _num(doc["duration_s"], p, "duration_s")
        if not 0.0 < duration <= 3600.0:
            raise _fail(p, "duration_s", f"must be in (0, 3600], got {duration:g}")
    ctl = doc.get("controllers", list(CONTROLLERS))
    if not isinstance(ctl, list) or not ctl or any(c not in CONTROLLERS for c in ctl) or len(set(ctl)) != len(ctl):
        raise _fail(p, "controllers", f"expected a non-empty list of distinct names from {', '.join(CONTROLLERS)}, "
                                      f"got {ctl!r}")
    eng = doc.get("engine", {})
    if not isinstance(eng, dict):
        raise _fail(p, "engine", "expected a table")
    for k in sorted(eng):
        if k not in _ENGINE:
            raise _fail(p, f"engine.{k}", f"unknown key (known: {', '.join(sorted(_ENGINE))})")
    batch = _int(eng.get("batch_size", _ENGINE["batch_size"]), p, "engine.batch_size", 1, 100_000)
    sample = _int(eng.get("full_stack_sample", _ENGINE["full_stack_sample"]), p, "engine.full_stack_sample",
                  0, 10_000)

    disp = doc.get("dispersions", {})
    if not isinstance(disp, dict):
        raise _fail(p, "dispersions", "expected a table")
    dists: list[Dist] = []
    groups = {"noise": (0.0, None), "bias": (None, None)}
    for k in sorted(disp):
        key = f"dispersions.{k}"
        if k in SCALARS:
            lo, hi, _ = SCALARS[k]
            dists.append(_dist(disp[k], p, key, lo, hi))
        elif k in groups or k == "initial":
            t = disp[k]
            if not isinstance(t, dict):
                raise _fail(p, key, "expected a table")
            known = sorted(INITIAL) if k == "initial" else list(CHANNELS)
            for ch in sorted(t):
                if ch not in known:
                    raise _fail(p, f"{key}.{ch}", f"unknown {'initial-condition offset' if k == 'initial' else 'sensor channel'}"
                                                  f" (known: {', '.join(known)})")
                lo, hi = INITIAL[ch] if k == "initial" else groups[k]
                dists.append(_dist(t[ch], p, f"{key}.{ch}", lo, hi))
        else:
            known = sorted([*SCALARS, "noise", "bias", "initial"])
            raise _fail(p, key, f"unknown dispersion (known: {', '.join(known)})")
    dists.sort(key=lambda d: d.key)

    scen = _path(doc["scenario"], base, p, "scenario")
    design = _path(doc["design"], base, p, "design")
    from sil.scenario import load as load_scenario
    if load_scenario(scen).input_delay_ms != 0.0:   # a bad scenario is reported before anything is built
        raise _fail(p, "scenario", f"{scen}: plant.input_delay_ms: a campaign's batch flights have no input delay "
                                   f"line (a scenario's input delay is flown by `crmgen sil run`)")
    return Campaign(path=p, name=name, description=desc, scenario_path=scen, design_path=design, numeric=numeric,
                    cases=n, seed=seed, duration_s=duration, controllers=tuple(ctl), batch_size=batch,
                    full_stack_sample=sample, dispersions=tuple(dists))
