"""US 1976 atmosphere against the standard's published values and the paper's trim condition (docs/paper.md)."""

import math

import numpy as np
import pytest

from sil.plant.atmosphere import ALT_MAX_FT, FT, PSF, SLUG_FT3, atmosphere, density_and_sound


def test_mach6_80kft_matches_the_paper_notes_condition():
    t, p, rho, a = atmosphere(80000.0)
    assert t == pytest.approx(220.94, abs=0.005)
    assert p * PSF == pytest.approx(2801.5, abs=0.1)
    assert rho == pytest.approx(8.571e-5, rel=2e-4)
    assert a == pytest.approx(977.6, abs=0.05)
    V = 6.0 * a
    assert V == pytest.approx(5865.7, abs=0.1)
    assert 0.5 * rho * V * V == pytest.approx(1474.5, abs=0.05)


@pytest.mark.parametrize("h_geopotential_m, t_k, p_pa", [
    (0.0, 288.15, 101325.0),
    (11000.0, 216.65, 22632.06),     # the standard's base values of layers 1 to 3
    (20000.0, 216.65, 5474.889),
    (32000.0, 228.65, 868.0187),
])
def test_layer_bases_match_the_1976_standard_tables(h_geopotential_m, t_k, p_pa):
    r0 = 6356766.0
    z_ft = r0 * h_geopotential_m / (r0 - h_geopotential_m) / FT
    t, p, _, _ = atmosphere(z_ft)
    assert t == pytest.approx(t_k, abs=1e-9)
    assert p * PSF == pytest.approx(p_pa, rel=2e-6)


def test_vectorised_density_and_sound_equal_the_scalar_model():
    alts = np.linspace(0.0, ALT_MAX_FT, 97)
    rho, a = density_and_sound(alts)
    for h, r_, a_ in zip(alts, rho, a):
        _, _, r1, a1 = atmosphere(float(h))
        assert r_ == pytest.approx(r1, rel=1e-13)
        assert a_ == pytest.approx(a1, rel=1e-13)


def test_outside_the_model_is_an_error_not_an_extrapolation():
    with pytest.raises(ValueError, match="outside the US 1976"):
        atmosphere(-1.0)
    with pytest.raises(ValueError, match="outside the US 1976"):
        atmosphere(ALT_MAX_FT + 1.0)


def test_density_is_continuous_across_layer_boundaries():
    r0 = 6356766.0
    for hb in (11000.0, 20000.0, 32000.0, 47000.0, 51000.0, 71000.0):
        z = r0 * hb / (r0 - hb) / FT
        below = atmosphere(z - 1e-6)[2]
        above = atmosphere(z + 1e-6)[2]
        assert math.isclose(below, above, rel_tol=1e-9), hb
        assert below * SLUG_FT3 > 0.0
