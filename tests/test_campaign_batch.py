"""Batch mode: many vehicles per call give the numbers of single runs, bit for bit; the batch C step's
flight computer is the SIL FCU's, bit for bit."""

from __future__ import annotations

import math

import numpy as np
import pytest

from campaign_support import flight, same
from sil_support import built

from sil.campaign import cbatch, sim


@pytest.fixture(scope="module")
def small_flight(tmp_path_factory):
    return flight(tmp_path_factory.mktemp("batch") / "c.toml", cases=6, duration=2.0)


@pytest.fixture(scope="module")
def batch_rows(small_flight):
    return sim.fly_batch(small_flight, list(range(6)))


def test_batch_gives_the_numbers_of_single_runs_through_the_plant_api(small_flight, batch_rows):
    single = [r for i in range(6) for r in sim.fly_single(small_flight, i)]
    assert same(batch_rows, single)
    # the small campaign has both outcomes and every kind of dispersion, so the comparison means something
    assert {r["lost"] for r in batch_rows} == {True, False}
    assert any(r["delay_s"] > 0 for r in batch_rows) and any(r["delay_s"] == 0 for r in batch_rows)


def test_a_case_gives_the_same_result_in_any_batch(small_flight, batch_rows):
    alone = sim.fly_batch(small_flight, [3])
    other = sim.fly_batch(small_flight, [5, 3, 1])
    assert same(alone, [r for r in batch_rows if r["case"] == 3])
    assert same(other, [r for r in batch_rows if r["case"] in (1, 3, 5)])


def test_rows_hold_every_case_value_and_metric(small_flight, batch_rows):
    assert [(r["case"], r["controller"]) for r in batch_rows] == [(i, c) for i in range(6)
                                                                  for c in ("baseline", "adaptive")]
    for r in batch_rows:
        assert set(sim.METRICS) <= set(r)
        if not r["lost"]:
            assert r["t_end_s"] == pytest.approx(2.0)
            assert r["reason"] == "" and math.isfinite(r["phi_rmse_deg"])
        elif not r["reason"].startswith("no trim"):
            assert 0.0 < r["t_end_s"] < 2.0 and ("envelope" in r["reason"] or "left the model" in r["reason"])
        if r["controller"] == "baseline":
            assert r["theta_norm_lat"] == 0.0 and r["theta_norm_lon"] == 0.0


def test_a_trim_the_flight_code_refuses_is_reported_and_not_flown(small_flight, batch_rows, monkeypatch):
    """One case's FCU trim outside the flight code's declared ranges (aileron trim 40 deg, beyond its 30 deg
    limit: the lateral axis refuses it, as fcu_axes_init would): that case is recorded as not flown, with the
    untrimmable ones, in a batch and alone; the other vehicles of the batch keep their numbers."""
    from sil.campaign import summary
    from sil.campaign.dispersions import cases
    from sil.runner import flight_condition

    flown = [r["case"] for r in batch_rows[::2] if not r["reason"].startswith("no trim")]
    target = flown[1]
    scenario = sim._scenario(small_flight.campaign)
    mach, alt = flight_condition(cbatch.build(small_flight.gen).manifest)
    (bad,) = sim._trims(cases(small_flight.campaign, [target]), scenario, mach, alt)
    real = sim._fcu_trim
    hits = []

    def fcu_trim(tp, *args):
        ut, yt = real(tp, *args)
        if np.array_equal(tp.state, bad.state) and np.array_equal(tp.params, bad.params):
            hits.append(tp)
            ut = np.array(ut, dtype=float)
            ut[1] = 40.0
        return ut, yt

    def core_fcu_trim(scenario_, manifest, plant, tp):   # fly_single's flights: the flight core's FCU trim
        ut, yt = real_core(scenario_, manifest, plant, tp)
        if np.array_equal(tp.state, bad.state) and np.array_equal(tp.params, bad.params):
            hits.append(tp)
            ut = (ut[0], 40.0, ut[2])
        return ut, yt

    from sil import flight
    real_core = flight.fcu_trim
    monkeypatch.setattr(sim, "_fcu_trim", fcu_trim)
    monkeypatch.setattr(flight, "fcu_trim", core_fcu_trim)
    rows = sim.fly_batch(small_flight, list(range(6)))
    alone = sim.fly_single(small_flight, target)
    assert len(hits) == 1 + len(small_flight.campaign.controllers)
    mine = [r for r in rows if r["case"] == target]
    assert same(mine, alone) and len(mine) == 2
    for r in mine:
        assert r["lost"] and r["t_end_s"] == 0.0 and summary._untrimmable(r)
        assert r["reason"].startswith("no trim: the flight code refused the FCU trim on 1 axis")
    assert same([r for r in rows if r["case"] != target], [r for r in batch_rows if r["case"] != target])


@pytest.mark.parametrize("numeric", ["float32", "fixed"])
def test_batch_flight_computer_commands_equal_the_sil_fcu_bit_for_bit(numeric):
    """Same trim, same samples, same set-point: the batch adapter (batch.c.j2) and the SIL FCU's
    fcu_axes (through fcu_step_sample of libfcu.so) give identical commands, for both back-ends."""
    from sil.build import SIGNALS
    from sil.fcu_lib import Fcu
    from sil.plant import Plant, PlantConfig, Uncertainty

    b = built(numeric)
    lib = cbatch.build(b.gen)
    plant = Plant(PlantConfig(uncertainty=Uncertainty.paper()))
    tp = plant.trim()
    y_trim = plant.sensors()
    phi_cmd = math.radians(45.0)
    fcu = Fcu(b.lib)
    fcu.init(tp.commands_deg, y_trim, [30.0] * 3, phi_cmd, 0.0, True)
    veh_mem, veh = lib.vehicles(1)
    yt = np.array([[y_trim[s] for s in SIGNALS]], dtype=np.float32)
    ut = np.array([tp.commands_deg], dtype=np.float32)
    refused = np.ones(1, dtype=np.uint8)
    lib.lib.cb_init(veh, 1, lib.ptr(yt, "float"), lib.ptr(ut, "float"), lib.ptr(refused, "uint8_t"))
    assert refused[0] == 0
    rng = np.random.default_rng(3)
    sig = np.zeros((1, len(SIGNALS)), dtype=np.float32)
    cmd = np.array([[phi_cmd, 0.0]], dtype=np.float32)
    adapt = np.ones(1, dtype=np.uint8)
    u = np.zeros((1, 3), dtype=np.float32)
    th = np.zeros((1, len(lib.axes)), dtype=np.float32)
    fa = np.zeros((1, len(lib.axes)), dtype=np.uint32)
    ffi_fcu = __import__("sil.fcu_lib", fromlist=["_ffi"])._ffi
    differ = 0
    for k in range(800):
        phase = k / 400.0
        s = {n: y_trim[n] for n in SIGNALS}
        s["phi"] = y_trim["phi"] + 0.6 * (1 - math.exp(-phase)) + 1e-3 * rng.standard_normal()
        s["p"] = 0.6 * math.exp(-phase) + 1e-3 * rng.standard_normal()
        s["q"] = y_trim["q"] + 2e-3 * rng.standard_normal()
        s["r"] = 1e-3 * rng.standard_normal()
        sig[0] = [s[n] for n in SIGNALS]
        fcu.lib.fcu_step_sample(k * 2500, ffi_fcu.new("float[]", [float(v) for v in sig[0]]))
        lib.lib.cb_step(veh, 1, lib.ptr(sig, "float"), lib.ptr(cmd, "float"), lib.ptr(adapt, "uint8_t"),
                        lib.ptr(u, "float"), lib.ptr(th, "float"), lib.ptr(fa, "uint32_t"))
        st = fcu.status()
        ref = np.array([st.u_cmd_deg[i] for i in range(3)], dtype=np.float32)
        differ += int(np.any(ref.view(np.uint32) != u[0].view(np.uint32)))
    assert differ == 0
    assert float(th[0].max()) > 0.0      # adaptation ran: the comparison covers the update law too
