"""Surface limits as the aircraft defines them, for every aircraft installed with jsbsim: the pass-through copy's
travel (per side) and rate of each surface against JSBSim itself flying the unmodified aircraft
(tests/jsbsim_truth.py: held still in the air, the normalised command at -1 and +1, the surface read where the
aerodynamics read it), and the copy honouring both sides."""

from __future__ import annotations

import math
from pathlib import Path

import pytest

import jsbsim_truth as truth

ROOT_AIRCRAFT = Path(__import__("jsbsim").get_default_root_dir()) / "aircraft"
INSTALLED = sorted(p.name for p in ROOT_AIRCRAFT.iterdir() if (p / f"{p.name}.xml").is_file())
DEG = 180.0 / math.pi
#: Surfaces whose original does not settle at a full command, each with the test that measures what the copy's
#: limits rest on instead.
UNSETTLED = {("f16", "rudder"): "test_the_f16_rudder_follows_its_yaw_pid_and_the_copy_takes_its_kinematic_and_range"}


def _accepted(name: str, tmp_path):
    """The plant `crmgen linearize --fdm jsbsim` would trim (its copy loads and initialises), else the one-line
    reason it refuses the aircraft."""
    from sil.jsbsim import AircraftError, JsbsimPlant
    from sil.jsbsim.trim import level_ic

    try:
        plant = JsbsimPlant(name, cache_dir=tmp_path)
        plant.apply_ic(level_ic(plant, 0.3, 10000.0, 0.0, 2.0), (0.0, 0.0, 0.0), 0.5)
    except AircraftError as exc:
        return str(exc)
    return plant


@pytest.fixture(scope="module")
def cache(tmp_path_factory):
    return tmp_path_factory.mktemp("copies")


@pytest.mark.parametrize("name", INSTALLED)
def test_every_surface_gets_the_travel_and_rate_jsbsim_gives_a_full_command(name, cache):
    plant = _accepted(name, cache)
    if isinstance(plant, str):
        # refused: one line naming the aircraft and why (no surface the flight code can command, no
        # initialisation), and nothing flown
        assert "\n" not in plant and (name in plant or "aircraft" in plant), plant
        return
    for s in plant.copy.surfaces:
        prop, sign = s.aero_properties[0]
        m = truth.measure(name, s.name, prop, sign)
        lo, hi = m.travel
        if not m.settled:
            assert (name, s.name) in UNSETTLED, f"{name} {s.name}: the original does not settle"
            assert s.position_min_deg <= lo and hi <= s.position_max_deg       # the copy's travel holds it
            continue
        if "fallback" in s.position_source:
            # the aircraft's flight control moves nothing at a full command (or nothing this reading bounds)
            assert lo == hi == 0.0, f"{name} {s.name}: JSBSim moves it {lo:.4f}..{hi:.4f}, the copy falls back"
        else:
            assert (s.position_min_deg, s.position_max_deg) == pytest.approx((lo, hi), abs=1e-6), \
                f"{name} {s.name}: {s.position_source}"
        rate = m.rate()
        if "fallback" in s.rate_source:
            assert rate is None, f"{name} {s.name}: JSBSim moves it at {rate:.4g} deg/s, the copy falls back"
        else:
            assert rate == pytest.approx(s.rate_limit_deg_s, rel=1e-6), f"{name} {s.name}: {s.rate_source}"


def test_the_sweep_flies_most_installed_aircraft(cache):
    """The sweep above is not vacuous: most installed aircraft are accepted (43 of 60 with jsbsim 1.3.3)."""
    flown = [n for n in INSTALLED if not isinstance(_accepted(n, cache), str)]
    assert len(flown) >= 40 and {"Concorde", "c172p", "f15", "f16", "X15", "A320"} <= set(flown)


def test_the_f16_rudder_follows_its_yaw_pid_and_the_copy_takes_its_kinematic_and_range(cache):
    """In the original F-16 the yaw PID writes fcs/rudder-pos-norm, the rudder kinematic's own output, every frame
    before the kinematic runs: the kinematic moves one frame's travel from the PID's output and the rudder creeps
    with the PID. What the copy's limits rest on is measured there: the scheduler at a full command saturates at
    1, the kinematic steps 2 units per 0.4 s, the scale maps 1 to 0.524 rad."""
    from sil.jsbsim import JsbsimPlant

    fdm = truth.original("f16")
    fdm["fcs/rudder-cmd-norm"] = 1.0
    steps, ratios = [], []
    for _ in range(400):
        fdm.run()
        norm, pid = fdm["fcs/rudder-pos-norm"], fdm["fcs/yaw-load-pid"]
        steps.append((norm - pid) / truth.DT_S)
        ratios.append(fdm["fcs/rudder-pos-rad"] / norm)
    assert fdm["fcs/yaw-scheduler"] == 1.0
    assert min(steps) == pytest.approx(max(steps)) and steps[-1] == pytest.approx(2.0 / 0.4)
    assert min(ratios) == pytest.approx(max(ratios)) and ratios[-1] == pytest.approx(0.524)
    rudder = JsbsimPlant("f16", cache_dir=cache).surfaces["rudder"]
    assert (rudder.position_min_deg, rudder.position_max_deg) == pytest.approx((-0.524 * DEG, 0.524 * DEG))
    assert rudder.rate_limit_deg_s == pytest.approx(steps[-1] * ratios[-1] * DEG)


def test_an_uneven_travel_keeps_both_sides_in_the_copy(cache):
    """c172p's elevator moves -28 and +23 deg (x 0.01745 rad/deg): the copy's actuator stops at each side, and
    JSBSim's normalised command maps +-1 onto the two sides as the original does."""
    from sil.jsbsim import JsbsimPlant
    from sil.jsbsim.trim import level_ic

    plant = JsbsimPlant("c172p", cache_dir=cache)
    e = plant.surfaces["elevator"]
    assert (e.position_min_deg, e.position_max_deg) == pytest.approx((-28 * 0.01745 * DEG, 23 * 0.01745 * DEG))
    assert plant.surface_limits_deg[0] == (e.position_min_deg, e.position_max_deg)
    assert plant.limits_deg[0] == -e.position_min_deg          # the larger side: the FCU's scale
    plant.apply_ic(level_ic(plant, 0.15, 5000.0, 0.0, 2.0), (0.0, 0.0, 0.0), 0.5)
    for command, stop in ((-60.0, e.position_min_deg), (60.0, e.position_max_deg)):
        for _ in range(2000):
            plant.step((command, 0.0, 0.0))
        assert plant.truth().surface_deg[0] == pytest.approx(stop, abs=1e-9)
    original = truth.original("c172p")
    for norm in (-1.0, 1.0, 0.5):
        plant.fdm["fcs/elevator-cmd-norm"] = norm
        original["fcs/elevator-cmd-norm"] = norm
        plant.fdm["fcs/crm/elevator-cmd-deg"] = 0.0
        plant.fdm.run()
        original.run()
        assert plant.fdm["fcs/crm/elevator-demand-deg"] == pytest.approx(original["fcs/elevator-pos-deg"], abs=1e-9)


def test_the_concorde_reads_its_elevators_normalised_position_and_the_copy_drives_it(cache):
    """The Concorde's drag reads fcs/elevator-pos-norm beside fcs/elevator-pos-rad; the original's normaliser
    writes 1 at a full command, and the copy writes the deflection over the limit of its side."""
    from sil.jsbsim import JsbsimPlant
    from sil.jsbsim.trim import level_ic

    plant = JsbsimPlant("Concorde", cache_dir=cache)
    assert plant.surfaces["elevator"].norm_properties == (("fcs/elevator-pos-norm", 1.0),)
    original = truth.original("Concorde")
    original["fcs/elevator-cmd-norm"] = 1.0
    for _ in range(10):
        original.run()
    limit = plant.surfaces["elevator"].position_max_deg
    assert original["fcs/elevator-pos-norm"] == 1.0 and original["fcs/elevator-pos-deg"] == pytest.approx(limit)
    plant.apply_ic(level_ic(plant, 0.9, 30000.0, 0.0, 2.0), (0.5 * limit, 0.0, 0.0), 0.5)
    assert plant.fdm["fcs/elevator-pos-norm"] == pytest.approx(0.5)
    assert plant.fdm["fcs/elevator-pos-deg"] == pytest.approx(0.5 * limit)


def test_jsbsims_own_properties_are_those_a_model_that_declares_nothing_has():
    """The properties the copy never declares nor says are held at 0 (aircraft.STANDARD) are JSBSim's own: every
    one exists in its ball, which declares none."""
    from sil.jsbsim import aircraft

    fdm = truth.original("ball")
    catalog = {line.split()[0] for line in fdm.query_property_catalog("/").split("\n") if line.strip()}
    assert aircraft.STANDARD <= catalog


def test_the_elevators_magnitude_follows_the_elevator_in_the_copy_and_is_not_said_to_be_held(cache):
    """fcs/mag-elevator-pos-rad (read by the 737's drag) is computed by JSBSim from the elevator's position."""
    from sil.jsbsim import JsbsimPlant
    from sil.jsbsim.trim import level_ic

    plant = JsbsimPlant("737", cache_dir=cache)
    assert "fcs/mag-elevator-pos-rad" not in plant.copy.held_at_zero
    assert not any("mag-elevator" in line and "held" in line for line in plant.describe())
    plant.apply_ic(level_ic(plant, 0.5, 20000.0, 0.0, 2.0), (-5.0, 0.0, 0.0), 0.5)
    assert plant.fdm["fcs/mag-elevator-pos-rad"] == pytest.approx(math.radians(5.0))
