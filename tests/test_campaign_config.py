"""Campaign files and dispersions: validation naming the file and key, seeded and reproducible draws."""

from __future__ import annotations

import subprocess
import sys

import numpy as np
import pytest

from campaign_support import DESIGN, ROOT, SCENARIO, small

from sil.campaign import config, dispersions
from sil.campaign.config import CampaignError


def _write(tmp_path, body: str):
    p = tmp_path / "c.toml"
    p.write_text(f'schema = 1\nname = "t"\nscenario = "{SCENARIO}"\ndesign = "{DESIGN}"\ncases = 4\nseed = 1\n'
                 + body)
    return p


@pytest.mark.parametrize("body, key", [
    ("typo = 1\n", "typo"),
    ("[dispersions]\ncg_shift = 1.0\n", "dispersions.cg_shift"),
    ('[dispersions]\ncg_shift_ft = { dist = "gauss", mean = 0 }\n', "dispersions.cg_shift_ft.dist"),
    ('[dispersions]\ncg_shift_ft = { dist = "uniform", low = 0 }\n', "dispersions.cg_shift_ft.high"),
    ('[dispersions]\ncg_shift_ft = { dist = "uniform", low = 0, high = 9 }\n', "dispersions.cg_shift_ft"),
    ('[dispersions]\neffectiveness = { dist = "normal", mean = 0.6, std = 0.1 }\n', "dispersions.effectiveness.low"),
    ('[dispersions.noise]\nq = -1.0\n', "dispersions.noise.q"),
    ('[dispersions.noise]\nqq = 1.0\n', "dispersions.noise.qq"),
    ('[dispersions.initial]\nphi = 1.0\n', "dispersions.initial.phi"),
    ('[engine]\nbatch_size = 0\n', "engine.batch_size"),
    ('controllers = ["baseline", "mrac"]\n', "controllers"),
    ('numeric = "double"\n', "numeric"),
])
def test_bad_campaign_file_names_the_file_and_the_key(tmp_path, body, key):
    p = _write(tmp_path, body)
    with pytest.raises(CampaignError) as e:
        config.load(p)
    assert str(e.value).startswith(f"{p}: {key}:")


def test_missing_scenario_is_reported_relative_to_the_campaign_file(tmp_path):
    p = tmp_path / "c.toml"
    p.write_text('schema = 1\nname = "t"\nscenario = "nope.toml"\ndesign = "x"\ncases = 1\nseed = 1\n')
    with pytest.raises(CampaignError, match=r"c.toml: scenario: no such file 'nope.toml'"):
        config.load(p)


def test_cli_reports_a_bad_campaign_in_one_line_with_exit_2(tmp_path):
    p = _write(tmp_path, "[dispersions]\ncl_scale = -1.0\n")
    proc = subprocess.run([sys.executable, "-m", "generator.cli", "campaign", str(p), "--out", str(tmp_path / "o")],
                          capture_output=True, text=True, cwd=ROOT)
    assert proc.returncode == 2
    assert proc.stderr.strip().count("\n") == 0
    assert proc.stderr.startswith(f"crmgen: {p}: dispersions.cl_scale:")
    assert "Traceback" not in proc.stderr


def test_cases_are_reproducible_from_their_seed_alone(tmp_path):
    camp = config.load(small(tmp_path / "c.toml", cases=6))
    cases = dispersions.cases(camp)
    assert len({c.seed for c in cases}) == 6
    for c in cases:
        again = dispersions.case_from_seed(camp, c.index, c.seed)
        assert again.values == c.values
    assert [c.values for c in dispersions.cases(camp, [4, 2])] == [cases[2].values, cases[4].values]


def test_adding_a_dispersion_leaves_the_other_draws_unchanged(tmp_path):
    a = config.load(small(tmp_path / "a.toml"))
    p = tmp_path / "b.toml"
    p.write_text(small(tmp_path / "b.toml").read_text().replace(
        "[dispersions.noise]", 'effectiveness_elevator = { dist = "uniform", low = 0.5, high = 1.0 }\n[dispersions.noise]'))
    b = config.load(p)
    for ca, cb in zip(dispersions.cases(a), dispersions.cases(b)):
        assert cb.values.pop("effectiveness_elevator") != 1.0
        ca.values.pop("effectiveness_elevator")
        assert ca.values == cb.values


def test_distributions_respect_their_support_and_statistics(tmp_path):
    p = _write(tmp_path, '[dispersions]\ncg_shift_ft = { dist = "uniform", low = 0.5, high = 1.5 }\n'
                         'effectiveness = { dist = "normal", mean = 0.8, std = 0.2, low = 0.6, high = 1.0 }\n'
                         'delay_s = { dist = "choice", values = [0.0, 0.01] }\n')
    camp = config.load(p, cases=4000)
    cs = dispersions.cases(camp)
    cg = np.array([c.values["cg_shift_ft"] for c in cs])
    eff = np.array([c.values["effectiveness"] for c in cs])
    delay = np.array([c.values["delay_s"] for c in cs])
    assert cg.min() >= 0.5 and cg.max() <= 1.5 and abs(cg.mean() - 1.0) < 0.02
    assert eff.min() == 0.6 and eff.max() == 1.0          # clipped, and the clip is reached
    # mass of N(0.8, 0.2) beyond one sigma on each side: 15.9 % each
    assert abs(np.mean(eff == 0.6) - 0.159) < 0.025 and abs(np.mean(eff == 1.0) - 0.159) < 0.025
    assert set(delay) == {0.0, 0.01} and abs(np.mean(delay == 0.0) - 0.5) < 0.03


def test_centre_of_undispersed_knobs_is_the_scenario_plant(tmp_path):
    camp = config.load(_write(tmp_path, ""))
    (c,) = dispersions.cases(camp, [0])
    # scenarios/c_uncertain_adaptive.toml: the paper's uncertainties
    assert (c.values["effectiveness"], c.values["cg_shift_ft"], c.values["cl_scale"]) == (0.6, 1.6, 0.1)


def test_surface_effectiveness_on_all_surfaces_is_the_plant_effectiveness_knob():
    from sil.plant import PlantConfig, Uncertainty, trim

    a = trim(dispersions.DispersedConfig(surface_effectiveness=(0.7, 0.7, 0.7)), 6.0, 80000.0)
    b = trim(PlantConfig(uncertainty=Uncertainty(effectiveness=0.7)), 6.0, 80000.0)
    np.testing.assert_allclose(a.state, b.state, rtol=0, atol=1e-9)
    # the elevator alone: the trim elevator grows by 1/k, the lateral trim stays
    c = trim(dispersions.DispersedConfig(surface_effectiveness=(0.5, 1.0, 1.0)), 6.0, 80000.0)
    n = trim(PlantConfig(), 6.0, 80000.0)
    assert c.surfaces_deg[0] == pytest.approx(n.surfaces_deg[0] / 0.5, rel=1e-6)


def test_a_scenario_with_an_input_delay_is_refused_by_a_campaign(tmp_path):
    # the campaign's batch flights have no input delay line: flying such a scenario would silently drop it
    scen = tmp_path / "late.toml"
    scen.write_text(SCENARIO.read_text().replace("[plant]\n", "[plant]\ninput_delay_ms = 5.0\n"))
    p = tmp_path / "c.toml"
    p.write_text(f'schema = 1\nname = "t"\nscenario = "{scen}"\ndesign = "{DESIGN}"\ncases = 4\nseed = 1\n')
    with pytest.raises(CampaignError) as e:
        config.load(p)
    assert str(e.value).startswith(f"{p}: scenario: {scen}: plant.input_delay_ms: a campaign's batch flights have "
                                   f"no input delay line")
    assert "\n" not in str(e.value)
