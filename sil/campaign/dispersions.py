"""Cases of a campaign: per-case seeds, the dispersed values, and the vehicle they describe.

Case i of a campaign with seed S has the seed ``SeedSequence([S, i]).generate_state(1, uint64)[0]``. Every
dispersed quantity draws from its own generator, ``default_rng([case_seed, crc32(key)])``, so a value depends
only on the case seed and its own distribution: adding a dispersion to a campaign leaves the others' draws as
they were, and a case is reproduced from its seed alone (``crmgen campaign CONFIG --replay SEED``, or
:func:`case_from_seed`). The sensor noise of a case is seeded the same way (key ``"sensor_noise"``), and the
baseline and adaptive flights of a case see the same vehicle and the same noise.
"""

from __future__ import annotations

import math
import zlib
from dataclasses import dataclass, field

import numpy as np

from sil.plant import PlantConfig, SensorErrors, Uncertainty
from sil.plant.sixdof import IP, IX

from .config import Campaign, CampaignError

#: Coefficients scaled by each surface's own effectiveness: every force and moment increment of that surface.
SURFACE_COEFFS = {"elevator": ("CLde", "Cmde"), "aileron": ("CYda", "Clda", "Cnda"),
                  "rudder": ("CYdr", "Cldr", "Cndr")}
SURFACES = ("elevator", "aileron", "rudder")
RAD = math.pi / 180.0


@dataclass(frozen=True)
class DispersedConfig(PlantConfig):
    """A PlantConfig with an effectiveness per surface, on top of the plant's common effectiveness knob.

    The plant scales every control increment by one ``effectiveness`` (Lambda = lambda I); a campaign also
    disperses each surface on its own, which scales that surface's coefficients in the parameter vector
    (Lambda = diag). Trim, the batch and the single step all read ``params``, so all see the same vehicle.
    """

    surface_effectiveness: tuple[float, ...] = (1.0, 1.0, 1.0)   # per surface, in SURFACES order

    def params(self, thrust_lbf: float) -> np.ndarray:
        P = super().params(thrust_lbf)
        for surface, k in zip(SURFACES, self.surface_effectiveness):
            for name in SURFACE_COEFFS[surface]:
                P[IP[name]] *= k
        return P


@dataclass(frozen=True)
class Case:
    """One dispersed case: its index, seed and the value of every dispersed (or centred) quantity."""

    index: int
    seed: int
    values: dict[str, float] = field(default_factory=dict)   # keys: see columns()

    @property
    def noise(self) -> dict[str, float]:
        return {k.split(".")[-1]: v for k, v in sorted(self.values.items()) if k.startswith("noise.")}

    @property
    def bias(self) -> dict[str, float]:
        return {k.split(".")[-1]: v for k, v in sorted(self.values.items()) if k.startswith("bias.")}

    @property
    def sensor_seed(self) -> int:
        return _stream_seed(self.seed, "sensor_noise")

    def plant_config(self, cl_scale_controls: bool) -> DispersedConfig:
        v = self.values
        unc = Uncertainty(effectiveness=v["effectiveness"], cg_shift_ft=v["cg_shift_ft"], roll_scale=v["cl_scale"],
                          roll_scale_controls=cl_scale_controls)
        return DispersedConfig(uncertainty=unc, surface_effectiveness=tuple(
            v[f"effectiveness_{s}"] for s in SURFACES))

    def plant(self, scenario, manifest: dict):
        """This case's vehicle as a flight-core plant (sil.plant.interface.FlightPlant) of the plant the flight
        code's design names (sil.plantspec decides), untrimmed."""
        from sil.plant import Plant
        from sil.plantspec import decide, of_manifest

        v = self.values
        spec = decide(scenario, *of_manifest(manifest))
        if spec.model == "ghv":
            if v.get("mass_scale", 1.0) != 1.0:
                raise CampaignError(f"{scenario.path}: dispersions.mass_scale: the GHV plant has no mass knob")
            return Plant(self.plant_config(scenario.cl_scale_controls), backend="c")
        from sil.jsbsim import JsbsimPlant

        if v.get("cl_scale", 1.0) != 1.0 or scenario.cl_scale_controls:
            raise CampaignError(f"{scenario.path}: dispersions.cl_scale: the JSBSim plant has no C_l knob "
                                f"(knobs: {', '.join(sorted(JsbsimPlant.knobs))})")
        knobs = {k: v[k] for k in ("effectiveness", "effectiveness_elevator", "effectiveness_aileron",
                                   "effectiveness_rudder", "cg_shift_ft", "mass_scale") if k in v}
        return spec.build(knobs)

    def set_initial_state(self, plant) -> None:
        """Move a trimmed plant to this case's initial condition (offsets from its trim)."""
        if hasattr(plant, "set_initial"):   # a JSBSim plant: offsets by name
            plant.set_initial({k.removeprefix("initial."): val for k, val in self.values.items()
                               if k.startswith("initial.")})
        else:
            plant.state = self.initial_state(plant.state)

    def sensor_errors(self) -> SensorErrors:
        return SensorErrors(noise=self.noise, bias=self.bias, delay_s=self.values["delay_s"], seed=self.sensor_seed)

    def initial_state(self, trim_state: np.ndarray) -> np.ndarray:
        """The trim state with this case's initial-condition offsets (alpha and beta keep the airspeed)."""
        x = np.array(trim_state, dtype=float)
        v = self.values
        V = math.sqrt(x[3] ** 2 + x[4] ** 2 + x[5] ** 2)
        alpha = math.atan2(x[5], x[3]) + v.get("initial.alpha_deg", 0.0) * RAD
        beta = math.asin(x[4] / V) + v.get("initial.beta_deg", 0.0) * RAD
        if "initial.alpha_deg" in v or "initial.beta_deg" in v:
            x[3] = V * math.cos(alpha) * math.cos(beta)
            x[4] = V * math.sin(beta)
            x[5] = V * math.sin(alpha) * math.cos(beta)
        x[IX["phi"]] += v.get("initial.phi_deg", 0.0) * RAD
        x[IX["p"]] += v.get("initial.p_deg_s", 0.0) * RAD
        x[IX["q"]] += v.get("initial.q_deg_s", 0.0) * RAD
        x[IX["r"]] += v.get("initial.r_deg_s", 0.0) * RAD
        return x


def _stream_seed(case_seed: int, key: str) -> int:
    return int(np.random.SeedSequence([case_seed, zlib.crc32(key.encode())]).generate_state(1, np.uint64)[0])


def case_seed(campaign_seed: int, index: int) -> int:
    return int(np.random.SeedSequence([campaign_seed, index]).generate_state(1, np.uint64)[0])


def _centre(campaign: Campaign) -> dict[str, float]:
    """Values of the quantities no distribution is given for: the scenario's plant knobs, nominal otherwise."""
    from sil.scenario import load as load_scenario

    from sil.plantspec import decide, of_design_file

    sc = load_scenario(campaign.scenario_path)
    centre = {"cg_shift_ft": sc.cg_shift_ft, "effectiveness": sc.effectiveness,
              "effectiveness_elevator": sc.effectiveness_elevator, "effectiveness_aileron": sc.effectiveness_aileron,
              "effectiveness_rudder": sc.effectiveness_rudder, "delay_s": 0.0}
    if decide(sc, *of_design_file(campaign.design_path)).model == "ghv":
        centre["cl_scale"] = sc.cl_scale
    else:
        centre["mass_scale"] = sc.mass_scale
    return centre


def columns(campaign: Campaign) -> list[str]:
    """The value columns of every case of this campaign, sorted."""
    keys = set(_centre(campaign)) | {d.key.removeprefix("dispersions.") for d in campaign.dispersions}
    return sorted(keys)


def case_from_seed(campaign: Campaign, index: int, seed: int, centre: dict[str, float] | None = None) -> Case:
    """The case of a given seed (the index is carried along, it does not enter the draws)."""
    values = dict(_centre(campaign) if centre is None else centre)
    for d in campaign.dispersions:
        key = d.key.removeprefix("dispersions.")
        values[key] = d.sample(np.random.default_rng([seed, zlib.crc32(key.encode())]))
    return Case(index=index, seed=seed, values=dict(sorted(values.items())))


def cases(campaign: Campaign, indices=None) -> list[Case]:
    """Cases ``indices`` (default: all of the campaign's), in index order."""
    centre = _centre(campaign)
    idx = range(campaign.cases) if indices is None else sorted(indices)
    return [case_from_seed(campaign, i, case_seed(campaign.seed, i), centre) for i in idx]

