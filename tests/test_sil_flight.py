"""The flight core (sil/flight.py): one loop, and what its hooks see and may change."""

from __future__ import annotations

import math

import numpy as np
import pytest

from sil import flight, scenario
from sil.plant import SensorErrors, SensorModel

from sil_support import SCENARIOS, built

RAD = math.pi / 180.0


@pytest.fixture(scope="module")
def fcu_build():
    return built("float32")


@pytest.fixture(scope="module")
def adaptive():
    return scenario.load(SCENARIOS / "c_uncertain_adaptive.toml")


class Recorder(flight.Hook):
    def __init__(self):
        self.started = self.finished = 0
        self.ticks: list[flight.Tick] = []

    def start(self, ctx):
        self.started += 1

    def tick(self, ctx, tick):
        self.ticks.append(tick)

    def finish(self, ctx):
        self.finished += 1


def _fly(sc, b, out, n_ticks, **kw):
    plant, u_trim, y_trim, summary = flight.trimmed(sc, b)
    return flight.fly(sc, b, out, plant, u_trim, y_trim, n_ticks=n_ticks, trim_summary=summary, **kw)


def test_observers_see_every_tick_and_the_last_one_without_a_command(fcu_build, adaptive, tmp_path):
    rec = Recorder()
    res = _fly(adaptive, fcu_build, tmp_path, 40, hooks=(rec,))
    assert rec.started == rec.finished == 1
    assert [t.k for t in rec.ticks] == list(range(41))
    assert all(t.u is not None for t in rec.ticks[:-1]) and rec.ticks[-1].u is None
    # the trace rows are the ticks' true values and the FCU's commands
    assert np.array_equal(res.traces["phi"], [t.truth.phi for t in rec.ticks])
    assert np.array_equal(res.traces["cmd_ail"][:-1], [t.u[1] for t in rec.ticks[:-1]])
    assert np.array_equal(res.traces["pos_elev"], [t.truth.surface_deg[0] for t in rec.ticks])
    assert res.trim.startswith("GHV trim at Mach 6, 80000 ft") and res.plant == "ghv"


def test_a_plant_commands_hook_changes_what_the_plant_gets_not_what_the_fcu_sent(fcu_build, adaptive, tmp_path):
    class HoldAileron(flight.Hook):
        held = None

        def plant_commands(self, ctx, k, t_s, u, truth):
            self.held = ctx.fcu_trim[1] + 5.0
            return [u[0], self.held, u[2]]

    rec, hold = Recorder(), HoldAileron()
    res = _fly(adaptive, fcu_build, tmp_path, 400, hooks=(hold, rec))
    sent = np.array([t.u[1] for t in rec.ticks[:-1]])
    given = np.array([t.u_plant[1] for t in rec.ticks[:-1]])
    assert np.all(given == hold.held)
    assert np.array_equal(res.traces["cmd_ail"][:-1], sent)     # the trace keeps what the FCU sent
    assert np.ptp(sent) > 0.1                      # the FCU fights the held surface
    # the actuator converges to the held 5 deg step from trim (second order, 150 rad/s: settled in 0.1 s)
    assert rec.ticks[-1].truth.surface_deg[1] == pytest.approx(given[0], abs=1e-3)


def test_the_sensor_model_sits_between_the_plant_and_the_fcu(fcu_build, adaptive, tmp_path):
    rec = Recorder()
    model = SensorModel(SensorErrors(bias={"p": 0.01}, noise={"q": 1e-3}, seed=7), rate_hz=400.0)
    _fly(adaptive, fcu_build, tmp_path, 20, hooks=(rec,), sensor_model=model)
    t = rec.ticks[5]
    assert t.sample["p"] - t.sensors["p"] == pytest.approx(0.01, abs=1e-15)
    assert t.sample["q"] != t.sensors["q"] and t.sample["phi"] == t.sensors["phi"]


def test_a_hooks_setpoint_is_answered_and_kept_with_the_scheduled_ones(fcu_build, adaptive, tmp_path):
    class Beyond(flight.Hook):
        def before_tick(self, ctx, k, t_s, t_us):
            if k == 3:
                ctx.send_setpoint(t_us, 100.0 * RAD, 0.0, True, label="beyond")

    acks = {}

    class Keep(flight.Hook):
        def finish(self, ctx):
            acks.update(ctx.acks)

    _fly(adaptive, fcu_build, tmp_path, 10, hooks=(Beyond(), Keep()))
    assert list(acks) == ["setpoint[0]", "beyond"]
    assert acks["setpoint[0]"] == 0 and acks["beyond"] != 0     # 100 deg: outside the design's command range


def test_only_one_hook_may_take_the_exchange_over(fcu_build, adaptive, tmp_path):
    class Taker(flight.Hook):
        def exchange(self, ctx, k, t_s, t_us, sample, truth):
            return ctx.link.exchange(k, t_s, t_us, sample, truth)

    with pytest.raises(ValueError, match="at most one hook may do the exchange"):
        _fly(adaptive, fcu_build, tmp_path, 5, hooks=(Taker(), Taker()))
    res = _fly(adaptive, fcu_build, tmp_path / "one", 5, hooks=(Taker(),))
    assert not res.diverged and res.counts["fcu_steps"] == 5


def test_a_design_linearised_from_another_plant_is_refused(adaptive):
    """A scenario naming the GHV is refused with the F-16's design; one naming no plant flies the design's, where
    the GHV's C_l knob does not exist."""
    import dataclasses

    manifest = {"condition": {"mach": 0.6, "altitude_ft": 15000.0}, "plant": {"fdm": "jsbsim", "aircraft": "f16"},
                "design_file": "vehicles/f16_m06_15kft.toml"}
    with pytest.raises(scenario.ScenarioError, match=r"plant\.model: 'ghv', but the design .* was linearised "
                                                     r"from 'jsbsim'"):
        flight.make_plant(dataclasses.replace(adaptive, plant_model="ghv"), manifest)
    with pytest.raises(scenario.ScenarioError, match=r"plant\.cl_scale: not an uncertainty the JSBSim plant \(f16\)"):
        flight.make_plant(adaptive, manifest)


@pytest.mark.parametrize("which", ["ghv", "f16"])
def test_both_plants_linearise_through_the_interface_to_their_design_files(which):
    """FlightPlant.linearize at the trim gives the A_p, B_p the committed design file holds (written by
    `crmgen linearize` from the same plant): the GHV's to 1e-9 of the largest entry, the F-16's to the
    rounding of its file (8 significant digits of B's largest entry: 2e-8 of it)."""
    from generator import model
    from sil.jsbsim import JsbsimPlant
    from sil.plant import Plant, PlantConfig
    from sil.plant.interface import FlightPlant

    from sil_support import ROOT

    if which == "ghv":
        plant, path, cond, tol = Plant(PlantConfig()), "ghv_m6_80kft_linearized.toml", (6.0, 80000.0), 1e-9
    else:
        plant, path, cond, tol = JsbsimPlant("f16"), "f16_m06_15kft.toml", (0.6, 15000.0), 2e-8
    assert isinstance(plant, FlightPlant)
    plant.trim(*cond)
    lin = plant.linearize()
    design = model.load(ROOT / "vehicles" / path)
    for name, (Ap, Bp) in lin.items():
        ax = design.axes[name]
        for got, want in ((Ap, ax.Ap), (Bp, ax.Bp)):
            want = np.asarray(want)
            assert got.shape == want.shape
            assert np.max(np.abs(got - want)) <= tol * np.max(np.abs(want))


def _with_delay(tmp_path, name: str, line: str | None):
    """scenario (c) with ``line`` added to its [plant] table (None: the file as it is), written as ``name``."""
    text = (SCENARIOS / "c_uncertain_adaptive.toml").read_text()
    p = tmp_path / f"{name}.toml"
    p.write_text(text if line is None else text.replace("[plant]\n", f"[plant]\n{line}\n"))
    return scenario.load(p)


def test_an_input_delay_of_zero_flies_the_same_bytes_as_no_delay_key(fcu_build, tmp_path):
    plain, zero = _with_delay(tmp_path, "plain", None), _with_delay(tmp_path, "zero", "input_delay_ms = 0.0")
    res = {}
    for tag, sc in (("plain", plain), ("zero", zero)):
        res[tag] = _fly(sc, fcu_build, tmp_path / f"fly_{tag}", 400)     # 1 s: the 45 deg step at 0.5 s included
    for log in ("can.blf", "ground.tlog"):
        assert (tmp_path / "fly_plain" / log).read_bytes() == (tmp_path / "fly_zero" / log).read_bytes(), log
    for n in flight.TRACE_NAMES:
        assert np.array_equal(res["plain"].traces[n], res["zero"].traces[n], equal_nan=True), n


@pytest.mark.parametrize("mode", flight.MODES)
def test_an_input_delay_of_k_samples_gives_the_plant_the_fcu_s_commands_k_ticks_late(fcu_build, tmp_path, mode):
    k_delay, n = 3, 400
    sc = _with_delay(tmp_path, "late", f"input_delay_ms = {2.5 * k_delay}")
    rec = Recorder()
    res = _fly(sc, fcu_build, tmp_path / "fly", n, hooks=(rec,), mode=mode)
    assert not res.diverged
    sent = np.array([t.u for t in rec.ticks[:-1]])
    given = np.array([t.u_plant for t in rec.ticks[:-1]])
    start = np.array(rec.ticks[0].truth.surface_deg)
    assert np.array_equal(given[k_delay:], sent[:-k_delay])
    assert np.all(given[:k_delay] == start)               # before: what held the trimmed plant
    assert np.ptp(sent[:, 1]) > 0.1                          # the roll step moves the aileron
    # an independent replay: a fresh plant, trimmed the same way, fed the FCU's commands shifted by k ticks,
    # reaches the flight's surface positions and attitude at every tick
    plant, _, _, _ = flight.trimmed(sc, fcu_build)
    T = 1.0 / 400.0
    shifted = np.vstack([np.repeat(start[None, :], k_delay, axis=0), sent[:-k_delay]])
    pos, phi = [], []
    for u in shifted:
        pos.append(plant.truth().surface_deg)
        phi.append(plant.truth().phi)
        plant.step([float(v) for v in u], T)
    pos.append(plant.truth().surface_deg)
    phi.append(plant.truth().phi)
    pos = np.array(pos)
    for i, tag in enumerate(("elev", "ail", "rud")):
        assert np.array_equal(res.traces[f"pos_{tag}"], pos[:, i]), tag
    assert np.array_equal(res.traces["phi"], phi)
    # and the plant's surfaces answer the commands k ticks late: the aileron's first move off trim comes k
    # ticks after the FCU's first aileron command off trim
    moved_cmd = int(np.argmax(np.abs(sent[:, 1] - start[1]) > 1e-6))
    moved_pos = int(np.argmax(np.abs(res.traces["pos_ail"] - start[1]) > 1e-9))
    assert moved_pos == moved_cmd + k_delay + 1              # +1: a command acts over the step after it


def test_an_input_delay_that_is_no_whole_number_of_periods_is_refused_before_the_flight(fcu_build, tmp_path):
    sc = _with_delay(tmp_path, "odd", "input_delay_ms = 3.0")
    with pytest.raises(scenario.ScenarioError) as exc:
        _fly(sc, fcu_build, tmp_path / "fly", 10)
    assert str(exc.value) == (f"{sc.path}: plant.input_delay_ms: 3 ms is not a whole number of the flight code's "
                              f"2.5 ms periods")
    assert not (tmp_path / "fly").exists()


def test_crmgen_sil_run_refuses_such_a_delay_in_one_line_before_any_scenario_flies(fcu_build, tmp_path):
    import subprocess
    import sys

    from sil_support import ROOT

    odd = _with_delay(tmp_path, "odd", "input_delay_ms = 3.0")
    proc = subprocess.run([sys.executable, "-m", "generator.cli", "sil", "run",
                           str(SCENARIOS / "a_nominal_baseline.toml"), str(odd.path), "--gen", str(fcu_build.gen),
                           "--out", str(tmp_path / "out"), "--duration", "0.1"], capture_output=True, text=True,
                          cwd=ROOT)
    assert proc.returncode == 2 and "Traceback" not in proc.stderr
    assert proc.stderr.strip() == (f"crmgen: {odd.path}: plant.input_delay_ms: 3 ms is not a whole number of the "
                                   f"flight code's 2.5 ms periods")
    assert not (tmp_path / "out" / "a_nominal_baseline").exists()     # the first scenario did not fly either
