"""Campaign files (``campaigns/*.toml``): which scenario, which flight code, how many cases, what is dispersed.

The schema is sil/schema/campaign.py (every key is checked; an unknown key is an error, so that a typo
never falls back to a default); docs/schema/campaign.schema.json is its JSON Schema, for editors. An example::

    schema = 1
    name = "ghv_roll45"                      # output directory build/campaign/<name>/ unless --out
    scenario = "../scenarios/c_uncertain_adaptive.toml"   # the centre of every dispersion not given below
    design = "../vehicles/ghv_m6_80kft_linearized.toml"    # the flight code is generated from it
    numeric = "float32"                      # or "fixed"
    cases = 200                              # --cases overrides
    seed = 2014                              # campaign seed: case i has seed SeedSequence([seed, i])
    controllers = ["baseline", "adaptive"]   # flown for every case (same vehicle, same sensor noise)
    [engine]
    batch_size = 32                          # cases per task: 2 x batch_size vehicles stepped per call
    [dispersions]                            # each: a number (constant) or a distribution table
    cg_shift_ft = { dist = "uniform", low = 0.0, high = 2.0 }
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

from dataclasses import dataclass, field
from pathlib import Path

from generator import tomlio
from generator.errors import CrmgenError
from generator.schema.common import validate
from sil.schema import campaign as schema
from sil.schema.campaign import CONTROLLERS, GROUPS, INITIAL, SCALARS

__all__ = ["CONTROLLERS", "Campaign", "CampaignError", "Dist", "INITIAL", "SCALARS", "load"]


class CampaignError(CrmgenError, ValueError):
    """A campaign file or option is malformed; the message names the file and the key."""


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
        return schema.support(self.kind, self.params)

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


def _path(v: str, base: Path, path: str, key: str) -> str:
    p = (base / v).resolve() if not Path(v).is_absolute() else Path(v)
    if not p.is_file():
        raise _fail(path, key, f"no such file {v!r} (relative to the campaign file)")
    return str(p)


def _dists(disp: schema.Dispersions) -> list[Dist]:
    """Every dispersion given, as a seeded distribution named by its key, sorted by key."""
    out = []
    for k in sorted(disp.model_fields_set):
        v = getattr(disp, k)
        if k in SCALARS:
            out.append(Dist(f"dispersions.{k}", *schema.params_of(v, *SCALARS[k][:2])))
            continue
        ranges = (lambda ch: INITIAL[ch]) if k == "initial" else (lambda ch, k=k: GROUPS[k])
        for ch in sorted(v.model_fields_set):
            out.append(Dist(f"dispersions.{k}.{ch}", *schema.params_of(getattr(v, ch), *ranges(ch))))
    return sorted(out, key=lambda d: d.key)


def load(path: str | Path, cases: int | None = None) -> Campaign:
    """Load and validate a campaign file; ``cases`` (from --cases) replaces its case count.

    Raises
    ------
    CampaignError
        Unreadable file, TOML syntax, unknown or missing key, wrong type or a range left, naming the key.
    """
    p = str(path)
    doc = validate(schema.Campaign, tomlio.read(p, CampaignError, "campaign file"), p, CampaignError)
    base = Path(p).resolve().parent
    n = doc.cases
    if cases is not None:
        if isinstance(cases, bool) or not isinstance(cases, int) or cases < 1:
            raise CampaignError(f"--cases: expected a positive integer, got {cases!r}")
        n = cases
    scen = _path(doc.scenario, base, p, "scenario")
    design = _path(doc.design, base, p, "design")
    from sil.scenario import load as load_scenario
    if load_scenario(scen).input_delay_ms != 0.0:   # a bad scenario is reported before anything is built
        raise _fail(p, "scenario", f"{scen}: plant.input_delay_ms: a campaign's batch flights have no input delay "
                                   f"line (a scenario's input delay is flown by `crmgen sil run`)")
    return Campaign(path=p, name=doc.name, description=doc.description, scenario_path=scen, design_path=design,
                    numeric=doc.numeric, cases=n, seed=doc.seed, duration_s=doc.duration_s,
                    controllers=tuple(doc.controllers), batch_size=doc.engine.batch_size,
                    full_stack_sample=doc.engine.full_stack_sample, dispersions=tuple(_dists(doc.dispersions)))
