"""The fixed back-end's realization: the CRM state in real modal coordinates (x_m = T z), its invariant box, and
the quantisation's share of the command response, on every committed design and on random tall plants.

Independent truths: numpy's eigenvalues and products (not the generator's exact sums), the float64 step model in
the design's coordinates (generator.codegen.reference.FloatModel, which never sees T), the continuous compensator
built with python-control from the design record (verify/harness.py)."""

from __future__ import annotations

import numpy as np
import pytest

from codegen_harness import ROOT, Compiled, committed_record, generate_committed, step_frequency_response_error, write
from generator.codegen import fixedpoint, reference
from generator.codegen.reference import FixedModel, FloatModel, closed_loop_sequence, to_raw
from randplants import design_toml, tall_plant

COMMITTED = sorted(p.relative_to(ROOT).as_posix() for p in (ROOT / "vehicles").glob("*.toml")
                   if (ROOT / "vehicles" / (p.stem + ".record.json")).exists())


def _certified_axes():
    for f in COMMITTED:
        for name, ax in committed_record(f)["axes"].items():
            if ax["certificate_ok"] and ax["flight_code"]["closed_loop"]["stable"]:
                yield f, name


AXES = list(_certified_axes())


def test_modal_transform_block_diagonalises_with_the_closed_form_box_radius():
    """A matrix with known poles (0.9, 0.5 and the pair 0.95 +- 0.04j) in random coordinates: T^-1 A T has one
    block per mode with those poles, and rho(|A_zz|) is the closed form |a| + |b| of the pair (0.99), while
    rho(|A|) of the random coordinates is above 1 (no box invariant there)."""
    rng = np.random.default_rng(5)
    J = np.zeros((4, 4))
    J[0, 0], J[3, 3] = 0.9, 0.5
    J[1:3, 1:3] = [[0.95, 0.04], [-0.04, 0.95]]
    S = rng.standard_normal((4, 4))
    A = S @ J @ np.linalg.inv(S)
    assert np.max(np.abs(np.linalg.eigvals(np.abs(A)))) > 1.0
    T, Tinv, blocks = fixedpoint.modal_transform(A)
    assert sorted(blocks) == [1, 1, 2]
    Az = Tinv @ A @ T
    mask = fixedpoint.block_mask(blocks)
    assert np.max(np.abs(Az[~mask])) < 1e-12
    k = 0
    for b in blocks:
        blk = Az[k:k + b, k:k + b]
        if b == 2:
            assert blk[0, 0] == pytest.approx(0.95, abs=1e-12) and blk[1, 1] == pytest.approx(0.95, abs=1e-12)
            assert abs(blk[0, 1]) == pytest.approx(0.04, abs=1e-12) and blk[0, 1] == pytest.approx(-blk[1, 0], abs=1e-12)
        k += b
    assert fixedpoint.box_spectral_radius(np.where(mask, Az, 0.0), blocks) == pytest.approx(0.99, abs=1e-12)
    assert np.max(np.abs(np.linalg.eigvals(np.abs(np.where(mask, Az, 0.0))))) == pytest.approx(0.99, abs=1e-12)


@pytest.mark.parametrize("design_file,axis", AXES, ids=lambda v: str(v).replace("vehicles/", ""))
def test_every_committed_axis_has_a_box_one_step_maps_into_itself(design_file, axis):
    """From the manifest alone (its T and bounds) and the record's discrete matrices, with numpy products: the
    CRM state's box b satisfies |A_zz| b + |B_z| w <= b for the manifest's input bounds w (the F-16 lateral axis,
    whose design coordinates have no invariant box, included)."""
    gen = generate_committed(design_file, "fixed", axes=[axis])
    ma = gen.manifest["axes"][0]
    assert ma["xc_box_invariant"] is True
    assert ma["realization"]["coordinates"] == "modal"
    fc = committed_record(design_file)["axes"][axis]["flight_code"]
    r = gen.axes[0]
    n, n_e, ell = r.discrete.n, r.discrete.n_e, r.discrete.ell
    Ad, Bd = np.array(fc["discrete"]["Ad"]), np.array(fc["discrete"]["Bd"])
    T = np.array(ma["realization"]["T"])
    Tinv = np.linalg.inv(T)
    A_zz = Tinv @ Ad[:n, :n] @ T
    B_z = Tinv @ np.hstack([Ad[:n, n:], Bd[:n]])
    f = ma["formats"]
    b = np.array([e["bound"] for e in f["xm"]])
    w = np.array([e["bound"] for vec in ("xe", "zc", "dy", "v") for e in f[vec]])
    assert w.size == n_e + n_e + ell + n_e
    assert np.all(np.abs(A_zz) @ b + np.abs(B_z) @ w <= b * (1.0 + 1e-9))


def test_the_committed_axes_without_a_box_in_the_designs_coordinates_are_the_f16_and_concorde_lateral_axes():
    """What the README says: in the design's coordinates (rho(|A_mm|) >= 1, numpy) the F-16's and the
    Concorde's lateral axes have no invariant box; in modal coordinates every certified axis has one (above)."""
    none = set()
    for design_file, axis in AXES:
        fc = committed_record(design_file)["axes"][axis]["flight_code"]
        n = len(committed_record(design_file)["axes"][axis]["A"])
        Amm = np.array(fc["discrete"]["Ad"])[:n, :n]
        if np.max(np.abs(np.linalg.eigvals(np.abs(Amm)))) >= 1.0:
            none.add((design_file, axis))
    assert none == {("vehicles/f16_m06_15kft.toml", "lateral"), ("vehicles/concorde_m2_55kft.toml", "lateral")}


@pytest.mark.parametrize("design_file,axis", AXES, ids=lambda v: str(v).replace("vehicles/", ""))
def test_quantisation_takes_at_most_one_percent_of_the_response_to_a_tenth_of_the_command_range(design_file, axis):
    """The bit-exact fixed model against the float64 model in the design's coordinates, flying the design plant
    through a z_cmd step of 10 % of the command range (adaptation on): the largest command difference is at most
    1 % of the largest command, and it is the figure the manifest reports."""
    gen = generate_committed(design_file, "fixed", axes=[axis])
    r = gen.axes[0]
    d, fm = r.discrete, r.formats
    U0: list = []
    z_step = 0.10 * float(np.min(d.z_max - d.z_min))
    Y, Z, A = closed_loop_sequence(d, FloatModel(d), 800, z_step, 0.0, 0, commands=U0)
    q = FixedModel(d, fm)
    fy, fz, fu = fm.frac["y"][0], fm.frac["zc"][0], fm.frac["u"][0]
    du = max(float(np.max(np.abs(np.array(q.step([to_raw(v, fy) for v in Y[k]], [to_raw(v, fz) for v in Z[k]],
                                                          A[k])[0]) * 2.0 ** -fu - U0[k]))) for k in range(800))
    umax = float(np.max(np.abs(np.array(U0))))
    assert du <= 0.01 * umax, f"{axis}: {du:.3g} of {umax:.3g} deg"
    assert gen.manifest["axes"][0]["quantisation_share"] == pytest.approx(du / umax, rel=1e-3, abs=1e-9)
    assert not [w for w in gen.warnings if axis in w]


def test_modal_state_is_the_design_crm_through_T_within_the_proven_error():
    """F-16 lateral: the fixed model's state, taken back through T, follows the float64 model's x_m (which runs
    in the design's coordinates) within the range analysis' proven x_m error bound, on random inputs that are
    exactly representable (so that both see the same measurements)."""
    from codegen_harness import sequences

    gen = generate_committed("vehicles/f16_m06_15kft.toml", "fixed", axes=["lateral"])
    r = gen.axes[0]
    d, fm = r.discrete, r.formats
    T = np.array(fm.realization["T"])
    fy, fz = fm.frac["y"][0], fm.frac["zc"][0]
    Y, Z, _ = sequences(d, 1500, 4, "random")
    fl, fx = FloatModel(d), FixedModel(d, fm)
    worst = 0.0
    for k in range(len(Y)):
        yr, zr = [to_raw(v, fy) for v in Y[k]], [to_raw(v, fz) for v in Z[k]]
        fx.step(yr, zr, False)
        fl.step(np.array(yr) * 2.0 ** -fy, np.array(zr) * 2.0 ** -fz, False)
        z = np.array(fx.xc[:d.n], dtype=float) * 2.0 ** -np.array(fm.frac["xm"], dtype=float)
        worst = max(worst, float(np.max(np.abs(T @ z - fl.xc[:d.n]) / np.array(fm.xm_err))))
    assert 0.0 < worst <= 1.0, worst


@pytest.mark.parametrize("numeric", ["float32", "fixed"])
def test_f16_lateral_c_step_matches_the_continuous_compensator(numeric, tmp_path):
    """Both back-ends' compiled steps of the F-16 lateral axis against the continuous compensator from the
    record (verify/harness.py: tolerance 0.6 |s| T for the sampling, plus for fixed point the proven x_m
    rounding bound carried to u): the same compensator in modal coordinates as in the design's."""
    gen = generate_committed("vehicles/f16_m06_15kft.toml", numeric, axes=["lateral"])
    r = gen.axes[0]
    c = Compiled(write(gen, tmp_path), r.ir)
    err = step_frequency_response_error(c, r, committed_record("vehicles/f16_m06_15kft.toml")["axes"]["lateral"])
    assert err <= 1.0, err


# Random tall plants (tests/randplants.py) as held-out designs: (seed, n_p, m, ell).
RANDOM = [(0, 3, 1, 2), (1, 4, 2, 3), (2, 5, 1, 3), (5, 4, 2, 4), (6, 5, 1, 2), (8, 3, 1, 3)]


@pytest.fixture(scope="module")
def random_designs(tmp_path_factory):
    from generator import design, record

    out = {}
    for seed, n_p, m, ell in RANDOM:
        f = tmp_path_factory.mktemp("rnd") / "plant.toml"
        f.write_text(design_toml(*tall_plant(np.random.default_rng(seed), n_p, m, ell)))
        out[seed] = record.build(design.run(f, requirements=False))
    return out


@pytest.mark.parametrize("seed", [c[0] for c in RANDOM])
def test_random_plant_gets_a_box_exactly_when_every_crm_pole_allows_one_and_codegen_warns_otherwise(seed,
                                                                                                   random_designs):
    """A box of the modal state is invariant under interval arithmetic exactly when every CRM pole a +- jb has
    |a| + |b| < 1 (numpy's eigenvalues of the record's A_mm); where one does not, codegen warns with rho(|A_zz|);
    where the quantisation takes more than 1 % of the response to a 10 % step, it warns with the share."""
    from generator.codegen.generate import generate

    rec = random_designs[seed]
    gen = generate(rec, numeric="fixed")
    r = gen.axes[0]
    n = r.discrete.n
    lam = np.linalg.eigvals(r.discrete.Ad[:n, :n])
    allowed = bool(np.all(np.abs(lam.real) + np.abs(lam.imag) < 1.0))
    assert r.formats.xc_invariant == allowed
    box = [w for w in gen.warnings if "no box of the CRM state is invariant" in w]
    if allowed:
        assert not box
        # the design's coordinates had none on these plants
        assert np.max(np.abs(np.linalg.eigvals(np.abs(r.discrete.Ad[:n, :n])))) >= 1.0
    else:
        assert len(box) == 1
        rho = float(box[0].split("rho(|A_zz|) = ")[1].split()[0])
        assert rho == pytest.approx(float(np.max(np.abs(lam.real) + np.abs(lam.imag))), rel=1e-5) and rho >= 1.0
    share = reference.quantisation_share(r.quantisation)
    said = [w for w in gen.warnings if "of the command response" in w]
    assert bool(said) == (share > reference.QUANTISATION_SHARE)
    if said:
        assert f"{100 * share:.3g} %" in said[0]
    assert gen.manifest["forced"] is False
