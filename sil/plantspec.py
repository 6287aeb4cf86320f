"""The one place that decides which nonlinear plant a SIL flight flies, and the one place that builds it.

The design decides: a design file linearised from a plant carries it in ``[plant]`` (``fdm``, ``aircraft``,
``aircraft_dir``, the JSBSim build options), which codegen copies into ``manifest.json``; the SIL flies that
plant. A scenario may restate it (``[plant] model``, ``aircraft``, ``aircraft_dir``) but not change it: a
scenario naming another plant, another aircraft or another aircraft folder is refused, naming the scenario's
key and the design, before anything is generated or built (``sil run`` decides every scenario first). A design
without ``[plant]`` (the Appendix as printed) was linearised from none, and flies the plant the scenario names
(the GHV unless it names JSBSim). The scenario always gives the uncertainty knobs, and a knob the plant does
not implement is refused here too.

    spec = decide(scenario, manifest.get("plant", {}), manifest["design_file"])
    plant = spec.build(scenario.knobs())            # a sil.plant.interface.FlightPlant
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from .scenario import Scenario, ScenarioError

#: The JSBSim plant's build options a design's [plant] carries (sil.jsbsim.JsbsimPlant's keyword arguments).
JSBSIM_OPTIONS = ("rate_hz", "fallback_limit_deg", "fallback_rate_deg_s", "gamma_deg", "max_residual_g")


def knobs_of(model: str) -> frozenset[str]:
    """The uncertainty knobs the plant ``model`` implements (its class says; nothing is built)."""
    if model == "ghv":
        from .plant import Plant

        return Plant.knobs
    from .jsbsim.plant import JsbsimPlant

    return JsbsimPlant.knobs


@dataclass(frozen=True)
class PlantSpec:
    """A plant to fly: the model, for JSBSim its aircraft and folder (absolute; None: installed with jsbsim) and
    build options, and what decided it (for the messages)."""

    model: str
    aircraft: str | None = None
    aircraft_dir: str | None = None
    options: tuple[tuple[str, float], ...] = ()
    decided_by: str = ""

    def describe(self) -> str:
        if self.model == "ghv":
            return "the GHV 6-DOF plant"
        where = f"from {self.aircraft_dir}" if self.aircraft_dir else "installed with jsbsim"
        return f"JSBSim's {self.aircraft!r} ({where})"

    def build(self, knobs: dict | None = None):
        """The plant, untrimmed, with the uncertainty ``knobs`` (names of sil.plant.interface.KNOBS)."""
        knobs = dict(knobs or {})
        if self.model == "ghv":
            from .plant import Plant, PlantConfig, Uncertainty

            unc = Uncertainty(effectiveness=knobs.get("effectiveness", 1.0), cg_shift_ft=knobs.get("cg_shift_ft", 0.0),
                              roll_scale=knobs.get("cl_scale", 1.0),
                              roll_scale_controls=knobs.get("cl_scale_controls", False))
            return Plant(PlantConfig(uncertainty=unc))   # the plant's compiled kernel (its default)
        from .jsbsim import JsbsimPlant

        if self.aircraft is None:
            raise ValueError(f"{self.decided_by or 'plant'}: a JSBSim plant needs its aircraft")
        options: dict[str, Any] = dict(self.options)
        return JsbsimPlant(aircraft=self.aircraft, aircraft_dir=self.aircraft_dir, uncertainty=knobs, **options)


def _same_folder(a: str, b: str) -> bool:
    try:
        return os.path.samefile(a, b)
    except OSError:
        return Path(a).resolve() == Path(b).resolve()


def decide(scenario: Scenario, design_plant: dict, design: str) -> PlantSpec:
    """The plant ``scenario`` flies with the flight code of ``design`` (its file name, for the messages), whose
    ``[plant]`` is ``design_plant`` (empty: the design names none). Raises ScenarioError, one line naming the
    scenario's key and the design, where the scenario names another plant, aircraft or aircraft folder, or sets
    a knob the plant does not implement; DesignFileError where the design's aircraft folder is not absolute."""
    from generator.errors import DesignFileError

    sc = scenario
    if design_plant:
        model = design_plant.get("fdm", "ghv")
        aircraft = design_plant.get("aircraft")
        folder = design_plant.get("aircraft_dir") or None
        if folder is not None and not os.path.isabs(folder):
            raise DesignFileError(f"{design}: plant.aircraft_dir: {folder!r} is not an absolute path (`crmgen "
                                  f"linearize` writes the folder resolved; the SIL cannot tell what it is relative to)")
        theirs = f"the design {design} was linearised from"
        if sc.plant_model is not None and sc.plant_model != model:
            raise ScenarioError(f"{sc.path}: plant.model: {sc.plant_model!r}, but {theirs} {model!r} (the SIL flies "
                                f"the design's plant: leave plant.model out, or name {model!r})")
        if model == "jsbsim":
            if sc.aircraft is not None and sc.aircraft != aircraft:
                raise ScenarioError(f"{sc.path}: plant.aircraft: {sc.aircraft!r}, but {theirs} {aircraft!r} (the SIL "
                                    f"flies the design's plant)")
            if sc.aircraft_dir is not None and (folder is None or not _same_folder(sc.aircraft_dir, folder)):
                was = f"the aircraft in {folder}" if folder else "the aircraft installed with jsbsim"
                raise ScenarioError(f"{sc.path}: plant.aircraft_dir: {sc.aircraft_dir}, but {theirs} {was} (the SIL "
                                    f"flies the design's plant: leave plant.aircraft_dir out)")
        options = tuple((k, float(design_plant[k])) for k in JSBSIM_OPTIONS if k in design_plant)
        spec = PlantSpec(model, aircraft if model == "jsbsim" else None, folder if model == "jsbsim" else None,
                         options if model == "jsbsim" else (), f"the design {design}")
    else:
        model = sc.plant_model or "ghv"
        spec = PlantSpec(model, sc.aircraft if model == "jsbsim" else None,
                         sc.aircraft_dir if model == "jsbsim" else None, (),
                         f"the scenario {sc.path} (the design {design} names no plant)")
    what = "the GHV plant" if spec.model == "ghv" else f"the JSBSim plant ({spec.aircraft})"
    have = knobs_of(spec.model)
    for name in sorted(sc.knobs()):
        if name not in have:
            raise ScenarioError(f"{sc.path}: plant.{name}: not an uncertainty {what} implements "
                                f"(it has: {', '.join(sorted(have))})")
    return spec


def of_design_file(path: str | os.PathLike) -> tuple[dict, str]:
    """The ``[plant]`` of a design file and its name, read without synthesis (for deciding before codegen)."""
    from generator import model

    v = model.load(Path(path))
    return dict(v.plant), Path(path).name


def of_manifest(manifest: dict) -> tuple[dict, str]:
    """The ``[plant]`` a codegen manifest carries (the design's) and the design's name."""
    return dict(manifest.get("plant", {})), str(manifest.get("design_file", "the design"))
