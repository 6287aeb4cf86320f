"""The JSBSim plant: its trims against JSBSim's own trim of the unmodified aircraft, the trim kinds, sensors
against the equilibrium they must show, initial conditions, repeatability, and the pass-through copy."""

import math

import numpy as np
import pytest

from sil.jsbsim import JsbsimPlant, aircraft, trim as trim_mod
from sil.plant import CHANNELS, TrimError
from sil.plant.interface import FlightPlant

@pytest.fixture(scope="module")
def f16():
    plant = JsbsimPlant("f16")
    plant.trim(0.6, 15000.0)
    return plant


def jsbsim_own_trim_of_the_unmodified_f16(gear: float = 1.0):
    """JSBSim's F-16 as installed (its own flight control), trimmed by JSBSim: the independent reference
    (``gear``: JSBSim's default is down, gear/gear-pos-norm = 1)."""
    import jsbsim

    from sil.jsbsim.quiet import quiet

    with quiet():
        jsbsim.FGJSBBase().debug_lvl = 0
        fdm = jsbsim.FGFDMExec(None)
        fdm.set_debug_level(0)
        fdm.load_model("f16")
        fdm["ic/h-sl-ft"] = 15000.0
        fdm["ic/mach"] = 0.6
        fdm.set_dt(1.0 / 400.0)
        fdm["gear/gear-cmd-norm"] = gear
        fdm["gear/gear-pos-norm"] = gear
        fdm.run_ic()
        fdm["propulsion/set-running"] = -1
        fdm.run()
        fdm["simulation/do_simple_trim"] = 1
    return {"alpha_deg": fdm["aero/alpha-deg"], "elevator_deg": fdm["fcs/elevator-pos-deg"],
            "throttle": fdm["fcs/throttle-cmd-norm"], "gear": fdm["gear/gear-pos-norm"]}


def test_plant_implements_the_flight_core_interface(f16):
    assert isinstance(f16, FlightPlant)
    assert f16.model == "jsbsim:f16" and f16.dt_s == pytest.approx(1.0 / 400.0)
    assert f16.knobs == {"effectiveness", "effectiveness_elevator", "effectiveness_aileron", "effectiveness_rudder",
                         "cg_shift_ft", "mass_scale"}


def test_trim_matches_jsbsims_own_trim_of_the_unmodified_aircraft(f16):
    ref = jsbsim_own_trim_of_the_unmodified_f16()
    tp = f16.trim_point
    assert tp.kind == "jsbsim"
    # The copy differs from the original only in its flight control (flaperon and leading-edge flap held at 0,
    # where the original holds them at about 1e-10 rad): the trims agree to the trim's own tolerance.
    assert tp.alpha_deg == pytest.approx(ref["alpha_deg"], abs=1e-3)
    assert tp.surfaces_deg[0] == pytest.approx(ref["elevator_deg"], abs=1e-3)
    assert tp.throttle_cmd == pytest.approx(ref["throttle"], abs=1e-4)
    assert ref["gear"] == 1.0 and f16.fdm["gear/gear-pos-norm"] == 1.0
    assert tp.alpha_deg == pytest.approx(1.94, abs=0.01) and tp.surfaces_deg[0] == pytest.approx(-1.1, abs=0.01)
    assert f16.fdm["fcs/throttle-pos-norm"] == pytest.approx(0.71, abs=0.01)


def test_retracted_gear_matches_jsbsims_gear_up_trim_and_sheds_the_gears_drag(f16):
    ref = jsbsim_own_trim_of_the_unmodified_f16(gear=0.0)
    plant = JsbsimPlant("f16", retract_gear=True)
    plant.trim(0.6, 15000.0)
    tp = plant.trim_point
    assert ref["gear"] == 0.0 and plant.fdm["gear/gear-pos-norm"] == 0.0
    assert tp.alpha_deg == pytest.approx(ref["alpha_deg"], abs=1e-3)
    assert tp.surfaces_deg[0] == pytest.approx(ref["elevator_deg"], abs=1e-3)
    assert tp.throttle_cmd == pytest.approx(ref["throttle"], abs=1e-4)
    assert plant.fdm["aero/coefficient/CDgear"] == 0.0 < f16.fdm["aero/coefficient/CDgear"]
    assert plant.fdm["propulsion/engine/thrust-lbs"] < 0.6 * f16.fdm["propulsion/engine/thrust-lbs"]


def test_newton_trim_finds_the_same_point_where_jsbsims_trim_is_not_used(monkeypatch, f16):
    ref = f16.trim_point
    plant = JsbsimPlant("f16")
    monkeypatch.setattr(trim_mod, "_jsbsim_trim", lambda *a: "not used in this test")
    trim = plant.trim(0.6, 15000.0)
    tp = plant.trim_point
    assert tp.kind == "newton" and "newton trim" in trim.summary
    assert tp.alpha_deg == pytest.approx(ref.alpha_deg, abs=1e-3)
    assert tp.surfaces_deg[0] == pytest.approx(ref.surfaces_deg[0], abs=1e-3)
    assert tp.throttle_cmd == pytest.approx(ref.throttle_cmd, abs=1e-4)
    assert max(abs(v) for v in tp.residuals.values()) < 1e-6


def test_trimmed_sensors_show_the_equilibrium(f16):
    f16.set_initial({})
    y = f16.sensors()
    assert set(y) == set(CHANNELS)
    theta = y["theta"]
    # Unaccelerated flight: the specific force balances gravity, f = -g_body (ft/s^2, no gravity in it); the
    # Earth's rotation (JSBSim models it; the trim starts on the equator) takes 0.35 % off the local gravity.
    g = f16.fdm["accelerations/gravity-ft_sec2"]
    assert y["ax"] == pytest.approx(-y["az"] * math.tan(theta), abs=1e-3)    # JSBSim's trim leaves 2.3e-4
    assert math.hypot(y["ax"], y["az"]) == pytest.approx(g, rel=5e-3)
    assert y["alpha"] == pytest.approx(theta, abs=1e-9)           # level: gamma = 0
    assert y["mach"] == pytest.approx(0.6, abs=1e-9) and y["altitude"] == pytest.approx(15000.0)
    assert y["elevator"] == pytest.approx(f16.trim_point.surfaces_deg[0])
    for _ in range(400):                                           # one second: the trim holds
        f16.step(f16.trim_point.surfaces_deg, 1.0 / 400.0)
    y1 = f16.sensors()
    assert abs(y1["q"]) < 1e-5 and abs(y1["alpha"] - y["alpha"]) < 1e-5 and abs(y1["airspeed"] - y["airspeed"]) < 0.01


def test_frozen_point_trim_keeps_the_axial_acceleration_it_reports():
    plant = JsbsimPlant("f16")
    trim = plant.trim(0.6, 15000.0, gamma_deg=-30.0)     # a steep dive: at idle thrust still exceeds the drag
    tp = plant.trim_point
    assert tp.kind == "frozen-point" and tp.throttle_cmd == 0.0
    assert "frozen-point" in trim.summary and "axial acceleration kept" in trim.summary
    assert tp.axial_ft_s2 > 1.0
    v0 = plant.sensors()["airspeed"]
    for _ in range(40):                                     # 0.1 s: the airspeed grows at the stated rate
        plant.step(tp.surfaces_deg, 1.0 / 400.0)
    assert (plant.sensors()["airspeed"] - v0) / 0.1 == pytest.approx(tp.axial_ft_s2, rel=0.02)
    assert abs(plant.sensors()["q"]) < 1e-3                  # lift and pitch are trimmed


def test_trim_beyond_the_elevators_authority_is_one_line_naming_it():
    plant = JsbsimPlant("f16", uncertainty={"effectiveness_elevator": 0.05})
    with pytest.raises(TrimError, match="beyond the pitch control's authority") as exc:
        plant.trim(0.3, 5000.0)
    assert "\n" not in str(exc.value)


def test_initial_offsets_start_from_the_trim(f16):
    tp = f16.trim_point
    f16.set_initial({"phi_deg": 5.0, "alpha_deg": 1.0, "beta_deg": -2.0, "p_deg_s": 3.0, "q_deg_s": 2.0,
                     "r_deg_s": -1.0})
    y = f16.sensors()
    assert math.degrees(y["phi"]) == pytest.approx(5.0)
    assert math.degrees(y["alpha"]) == pytest.approx(tp.alpha_deg + 1.0, abs=1e-6)
    assert math.degrees(y["beta"]) == pytest.approx(-2.0, abs=1e-6)
    assert [math.degrees(y[k]) for k in "pqr"] == pytest.approx([3.0, 2.0, -1.0])
    assert y["airspeed"] == pytest.approx(tp.airspeed_ft_s)
    assert math.degrees(y["theta"]) == pytest.approx(tp.theta_deg)
    with pytest.raises(ValueError, match="unknown offset 'theta_deg'"):
        f16.set_initial({"theta_deg": 1.0})


def run_doublet(plant):
    plant.set_initial({"phi_deg": 2.0, "q_deg_s": 1.0})
    u0 = np.array(plant.trim_point.surfaces_deg)
    out = []
    for k in range(300):
        du = np.array([1.0, -2.0, 1.0]) * (1.0 if k < 100 else -1.0 if k < 200 else 0.0)
        plant.step(tuple(u0 + du), 1.0 / 400.0)
        out.append(plant.sensors())
        out.append(plant.truth())
    return out


def test_the_same_run_gives_the_same_numbers():
    runs = []
    for _ in range(2):
        plant = JsbsimPlant("f16")
        plant.trim(0.6, 15000.0)
        runs.append(run_doublet(plant))
    assert runs[0] == runs[1]                 # bit for bit


def test_steps_are_whole_multiples_of_the_plant_step(f16):
    f16.set_initial({})
    with pytest.raises(ValueError, match="whole multiple"):
        f16.step(f16.trim_point.surfaces_deg, 1.0 / 600.0)
    with pytest.raises(ValueError, match="finite"):
        f16.step((math.nan, 0.0, 0.0), 1.0 / 400.0)
    fast = JsbsimPlant("f16", rate_hz=1200.0)
    fast.trim(0.6, 15000.0)
    fast.step(fast.trim_point.surfaces_deg, 1.0 / 400.0)       # three JSBSim steps
    assert fast.t_s == pytest.approx(1.0 / 400.0)


def test_servo_feedback_is_the_actuator_while_effectiveness_scales_the_aerodynamics():
    plant = JsbsimPlant("f16", uncertainty={"effectiveness_aileron": 0.5})
    plant.trim(0.6, 15000.0)
    u = list(plant.trim_point.surfaces_deg)
    u[1] += 30.0                                              # beyond the +-21.5 deg limit, at 60 deg/s
    for _ in range(4):
        plant.step(tuple(u), 1.0 / 400.0)
    t = plant.truth()
    assert t.surface_deg[1] == pytest.approx(4 * 60.0 / 400.0)          # rate limited
    assert t.surface_rate_deg_s[1] == pytest.approx(60.0)
    assert math.degrees(plant.fdm["fcs/aileron-pos-rad"]) == pytest.approx(0.5 * t.surface_deg[1])
    for _ in range(400):
        plant.step(tuple(u), 1.0 / 400.0)
        if not plant.truth().finite:
            break
    assert plant.truth().surface_deg[1] == pytest.approx(plant.limits_deg[1])    # position limited


def test_copy_bypasses_the_aircrafts_flight_control_and_keeps_the_installed_package(tmp_path):
    import jsbsim
    from pathlib import Path

    original = Path(jsbsim.get_default_root_dir()) / "aircraft" / "f16" / "f16.xml"
    before = original.read_bytes()
    c = aircraft.build("f16", tmp_path)
    again = aircraft.build("f16", tmp_path)
    assert c.aircraft_path == again.aircraft_path and original.read_bytes() == before
    text = (Path(c.aircraft_path) / "f16" / "f16.xml").read_text()
    assert "fcs/roll-rate-pid" not in text and "fcs/g-load-pid" not in text     # the F-16's SAS is gone
    assert "fcs/throttle1" in text                                              # its engine channel stays
    limits = {s.name: (s.position_limit_deg, s.rate_limit_deg_s) for s in c.surfaces}
    assert limits["elevator"] == pytest.approx((math.degrees(0.436), math.degrees(0.436) * 2.0 / 0.3))
    assert limits["rudder"] == pytest.approx((math.degrees(0.524), math.degrees(0.524) * 2.0 / 0.4))
    assert limits["aileron"] == pytest.approx((math.degrees(0.375), 60.0))     # rate: the fallback
    assert "fallback" in c.surfaces[1].rate_source and "aircraft's FCS" in c.surfaces[0].rate_source


def test_cache_keeps_the_most_recently_used_copies(tmp_path, monkeypatch):
    monkeypatch.setattr(aircraft, "CACHE_COPIES", 3)
    paths = [aircraft.build("f16", tmp_path, knobs=aircraft.Knobs(cg_shift_ft=0.1 * i)).aircraft_path
             for i in range(3)]
    aircraft.build("f16", tmp_path, knobs=aircraft.Knobs(cg_shift_ft=0.0))      # reused: now the most recent
    newest = aircraft.build("f16", tmp_path, knobs=aircraft.Knobs(cg_shift_ft=0.3)).aircraft_path
    left = {str(p / "aircraft") for p in tmp_path.iterdir() if not p.name.startswith(".")}
    assert left == {paths[0], paths[2], newest}                  # the least recently used (0.1 ft) went
