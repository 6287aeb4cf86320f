"""The vectorised batch gives the numbers of the single-vehicle step (compiled kernel and numpy path)."""

import numpy as np
import pytest

from sil.plant import Plant, PlantConfig, Uncertainty, VehicleLost
from sil.plant.batch import PlantBatch

KNOBS = [Uncertainty(), Uncertainty(effectiveness=0.6), Uncertainty(cg_shift_ft=0.8, roll_scale=0.5),
         Uncertainty(effectiveness=0.8, roll_scale=0.1, roll_scale_controls=True)]


def commands(k, trim_deg):
    """A doublet on every surface (2 deg, 10 deg/s-scale content) around the trim, 400 Hz frames."""
    u = trim_deg.copy()
    phase = (k // 30) % 4
    u += np.array([1.0, 2.0, -1.5]) * (1.0 if phase == 1 else -1.0 if phase == 2 else 0.0)
    return u


@pytest.mark.parametrize("backend", ["c", "numpy"])
def test_batch_equals_single_vehicles(backend):
    configs = [PlantConfig(uncertainty=u) for u in KNOBS]
    batch = PlantBatch(configs)
    batch.trim()
    singles = [Plant(c, backend=backend) for c in configs]
    for p in singles:
        p.trim()
    trims = np.array([tp.surfaces_deg for tp in batch.trim_points]).T
    for k in range(120):                      # 0.3 s of 400 Hz frames, 5 plant steps each
        U = np.stack([commands(k, trims[:, i]) for i in range(len(configs))], axis=1)
        batch.step(U, 1.0 / 400.0)
        for i, p in enumerate(singles):
            p.step(U[:, i], 1.0 / 400.0)
    for i, p in enumerate(singles):
        scale = np.maximum(np.abs(p.state), 1.0)
        assert np.max(np.abs(batch.x[:, i] - p.state) / scale) < 1e-12, KNOBS[i].describe()
    # The motion was not trivial: the rates moved well away from trim.
    assert np.max(np.abs(batch.x[9:12])) > 1e-2


def test_batch_sensors_equal_single_sensors():
    configs = [PlantConfig(uncertainty=u) for u in KNOBS]
    batch = PlantBatch(configs)
    batch.trim()
    batch.step(batch.u + 1.0, 0.05)
    ys = batch.sensors()
    for i, c in enumerate(configs):
        p = Plant(c)
        p.trim()
        p.state = batch.x[:, i]
        y = p.sensors()
        for name, value in y.items():
            assert ys[name][i] == pytest.approx(value, rel=1e-12, abs=1e-12), name


def test_a_lost_vehicle_is_frozen_and_the_others_fly_on():
    configs = [PlantConfig(), PlantConfig(uncertainty=Uncertainty(cg_shift_ft=1.6))]
    batch = PlantBatch(configs)
    batch.trim()
    U = batch.u.copy()
    U[0, 1] = -30.0                          # full nose-up elevator on the unstable CG-shifted vehicle
    single = Plant(configs[1])
    single.trim()
    with pytest.raises(VehicleLost) as lost:
        single.step(U[:, 1], 1.0)
    batch.step(U, 1.0)
    assert batch.lost.tolist() == [False, True]
    assert batch.t_lost_s[1] == pytest.approx(lost.value.t_s, abs=1e-9)
    assert np.all(np.isfinite(batch.x))
    np.testing.assert_allclose(batch.x[:, 1], single.state, rtol=1e-12, atol=1e-9)


@pytest.mark.parametrize("backend", ["c", "numpy"])
def test_non_finite_command_is_refused_before_it_reaches_the_dynamics(backend):
    plant = Plant(PlantConfig(), backend=backend)
    plant.trim()
    x0 = plant.state
    with pytest.raises(ValueError, match="must be finite"):
        plant.step((float("nan"), 0.0, 0.0), 1.0 / 400.0)
    np.testing.assert_array_equal(plant.state, x0)
    batch = PlantBatch([PlantConfig()])
    batch.trim()
    with pytest.raises(ValueError, match="must be finite"):
        batch.step(np.array([0.0, float("inf"), 0.0]))
