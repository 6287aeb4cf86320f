"""The plant linearised at its trim reproduces the Appendix A_p, B_p of both axes (phi row excepted)."""

import math
from pathlib import Path

import numpy as np
import pytest

from generator import model
from sil.plant import PlantConfig, trim
from sil.plant.aero import APPENDIX_LAT_A, APPENDIX_LAT_B, APPENDIX_LON_A, APPENDIX_LON_B
from sil.plant.linearize import axis_matrices, jacobian

REL = 3e-10     # the README states "to about 1e-10 relative"; measured 1.1e-10 (longitudinal A_p)


@pytest.fixture(scope="module")
def nominal():
    tp = trim(PlantConfig(), 6.0, 80000.0)
    return tp, jacobian(tp)


def assert_entries_match(got, want, rel=REL, rows=None):
    got, want = np.asarray(got), np.asarray(want)
    rows = range(want.shape[0]) if rows is None else rows
    for i in rows:
        for j in range(want.shape[1]):
            w, g = want[i, j], got[i, j]
            tol = rel * abs(w) if w != 0.0 else 1e-9
            assert abs(g - w) <= tol, f"entry [{i}][{j}]: plant {g:.8g}, Appendix {w:.8g}"


def test_appendix_constants_are_the_design_file_matrices():
    v = model.load(Path(__file__).resolve().parents[1] / "vehicles" / "ghv_m6_80kft.toml")
    np.testing.assert_array_equal(v.axes["longitudinal"].Ap, APPENDIX_LON_A)
    np.testing.assert_array_equal(v.axes["longitudinal"].Bp, APPENDIX_LON_B)
    np.testing.assert_array_equal(v.axes["lateral"].Ap, APPENDIX_LAT_A)
    np.testing.assert_array_equal(v.axes["lateral"].Bp, APPENDIX_LAT_B)


def test_longitudinal_linearisation_reproduces_the_appendix(nominal):
    _, (A, B) = nominal
    Ap, Bp = axis_matrices(A, B, "longitudinal")
    assert_entries_match(Ap, APPENDIX_LON_A)
    assert_entries_match(Bp, APPENDIX_LON_B)


def test_lateral_linearisation_reproduces_the_appendix_except_the_phi_row(nominal):
    _, (A, B) = nominal
    Ap, Bp = axis_matrices(A, B, "lateral")
    assert_entries_match(Ap, APPENDIX_LAT_A, rows=range(3))
    assert_entries_match(Bp, APPENDIX_LAT_B)


def test_phi_row_is_rigid_body_kinematics(nominal):
    tp, (A, B) = nominal
    Ap, Bp = axis_matrices(A, B, "lateral")
    theta = tp.state[7]
    # phi' = p + tan(theta) (q sin phi + r cos phi): at phi = 0, d/dp = 1, d/dr = tan(theta).
    np.testing.assert_allclose(Ap[3], [0.0, 1.0, math.tan(theta), 0.0], rtol=1e-8, atol=1e-10)
    np.testing.assert_allclose(Bp[3], [0.0, 0.0], atol=1e-12)


def test_axes_are_decoupled_at_the_symmetric_trim(nominal):
    _, (A, B) = nominal
    lon, lat = [1, 4], [2, 3, 5, 6]
    assert np.max(np.abs(A[np.ix_(lon, lat)])) < 1e-9
    assert np.max(np.abs(A[np.ix_(lat, lon)])) < 1e-9
    assert np.max(np.abs(B[np.ix_(lon, [1, 2])])) < 1e-9
    assert np.max(np.abs(B[np.ix_(lat, [0])])) < 1e-9
