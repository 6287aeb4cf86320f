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
from generator.codegen.ir import step_matrices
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
    assert "directions" not in ma["realization"]       # no committed pair needs a lift (README)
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


@pytest.mark.parametrize("k", [2, 3, 5, 10, 16])
@pytest.mark.parametrize("r,theta", [(0.999, 0.004), (0.99, 0.3), (0.95, 2.5), (0.9, -1.2)])
def test_lifted_pair_satisfies_g_c_equals_c_a_with_the_polygon_norm_in_closed_form(r, theta, k):
    """lift_block against numpy and the closed form: for the pair r e^(j theta), G C = C A, C^+ C = I, and
    ||G||_inf = r cos(pi/2k - delta) / cos(pi/2k) (delta = theta mod pi/k), at most r sec(pi/2k); with k = 2 the
    lift is the modal block itself (C = I, G = A)."""
    a, b = r * np.cos(theta), r * np.sin(theta)
    A = np.array([[a, b], [-b, a]])
    C, Cp, G = fixedpoint.lift_block(a, b, k)
    phi = np.pi * np.arange(k) / k
    assert np.allclose(C, np.column_stack([np.cos(phi), np.sin(phi)]), atol=1e-15)
    assert np.max(np.abs(G @ C - C @ A)) < 1e-14
    assert np.max(np.abs(Cp @ C - np.eye(2))) < 1e-14
    delta = np.mod(theta, np.pi / k)
    assert np.max(np.abs(G).sum(axis=1)) == pytest.approx(r * np.cos(np.pi / (2 * k) - delta) / np.cos(np.pi / (2 * k)),
                                                          rel=1e-12)
    assert np.max(np.abs(G).sum(axis=1)) <= r / np.cos(np.pi / (2 * k)) * (1 + 1e-12)
    if k == 2:
        assert np.allclose(C, np.eye(2), atol=1e-15) and np.allclose(G, A, atol=1e-15)
    # the fewest directions that keep half the pole's decay (lift_directions), checked by brute force
    norm = lambda kk: np.max(np.abs(fixedpoint.lift_block(a, b, kk)[2]).sum(axis=1))
    fit = [kk for kk in range(2, fixedpoint.LIFT_MAX + 1) if norm(kk) <= 1 - fixedpoint.LIFT_DECAY * (1 - r)]
    assert fixedpoint.lift_directions(a, b) == (fit[0] if fit else min(range(2, fixedpoint.LIFT_MAX + 1), key=norm))


# Random tall plants (tests/randplants.py) as held-out designs: (seed, n_p, m, ell), seeds 0 to 11. Seeds 1, 3, 4, 6
# have a CRM pole pair of damping 0.29 to 0.50 (no box of its two modal coordinates is invariant), seeds 2, 7, 11
# one whose box is many times its reachable set (11.7 x on seed 2 without the lift).
RANDOM = [(0, 3, 1, 2), (1, 4, 2, 3), (2, 5, 1, 3), (3, 3, 2, 3), (4, 4, 2, 3), (5, 4, 2, 4), (6, 5, 1, 2),
          (7, 4, 1, 3), (8, 3, 1, 3), (9, 3, 2, 3), (10, 4, 2, 3), (11, 5, 2, 4)]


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
def test_random_plant_gets_an_invariant_box_and_quantisation_within_one_percent(seed, random_designs):
    """Every held-out random plant: the manifest's box of the CRM state is mapped into itself by one step
    (numpy: |A_zz| b + |B_z| w <= b with the manifest's bounds), where A_zz, B_z realize the record's CRM (numpy:
    T A_zz = A_mm T and T B_z = B_w, T the manifest's n x N map x_m = T z); a pole pair a +- jb with |a| + |b| >= 1
    (no box of its two modal coordinates is invariant) is lifted onto more directions; the quantisation takes at
    most 1 % of the response to a 10 % step, and codegen warns of neither."""
    from generator.codegen.generate import generate

    rec = random_designs[seed]
    gen = generate(rec, numeric="fixed")
    r = gen.axes[0]
    n, n_e = r.discrete.n, r.discrete.n_e
    ma = gen.manifest["axes"][0]
    assert ma["xc_box_invariant"] is True and r.formats.xc_invariant
    T = np.array(ma["realization"]["T"])
    N = T.shape[1]
    assert ma["dims"]["NC"] == N + n_e
    st = fixedpoint.realized_step(step_matrices(r.discrete), n, r.formats.realization)
    A_zz, B_z = st.M[:N, :N], st.M[:N, N:]
    fc = rec["axes"]["a"]["flight_code"]["discrete"]
    Ad, Bd = np.array(fc["Ad"]), np.array(fc["Bd"])
    A_mm, B_w = Ad[:n, :n], np.hstack([Ad[:n, n:], Bd[:n]])
    assert np.max(np.abs(T @ A_zz - A_mm @ T)) <= 1e-9 * max(1.0, np.max(np.abs(A_mm)))
    assert np.max(np.abs(T @ B_z - B_w)) <= 1e-9 * max(1.0, np.max(np.abs(B_w)))
    f = ma["formats"]
    b = np.array([e["bound"] for e in f["xm"]])
    w = np.array([e["bound"] for vec in ("xe", "zc", "dy", "v") for e in f[vec]])
    assert b.size == N and np.all(np.abs(A_zz) @ b + np.abs(B_z) @ w <= b * (1.0 + 1e-9))
    lam = np.linalg.eigvals(A_mm)
    pairs = lam[lam.imag > 1e-12]
    if np.any(np.abs(pairs.real) + np.abs(pairs.imag) >= 1.0):
        assert N > n and ma["realization"]["directions"] != ma["realization"]["blocks"]
    share = reference.quantisation_share(r.quantisation)
    assert share <= reference.QUANTISATION_SHARE, f"seed {seed}: {100 * share:.3g} %"
    assert gen.warnings == [] and gen.manifest["forced"] is False


def test_four_random_plants_have_a_pair_too_lightly_damped_for_a_box_of_its_modal_coordinates(random_designs):
    """What the README says of the twelve: seeds 1, 3, 4 and 6 have a CRM pole pair with |a| + |b| >= 1 (numpy's
    eigenvalues of the record's A_mm), of damping 0.29 to 0.50 (zeta = -ln|lambda| / |ln lambda|)."""
    light, zetas = set(), []
    for seed, rec in random_designs.items():
        Ad = np.array(rec["axes"]["a"]["flight_code"]["discrete"]["Ad"])
        n = len(rec["axes"]["a"]["A"])
        lam = np.linalg.eigvals(Ad[:n, :n])
        bad = [l for l in lam if l.imag > 1e-12 and abs(l.real) + abs(l.imag) >= 1.0]
        if bad:
            light.add(seed)
            zetas += [-np.log(abs(l)) / abs(np.log(l)) for l in bad]
    assert light == {1, 3, 4, 6}
    assert 0.285 <= min(zetas) and max(zetas) <= 0.50


def test_codegen_warns_with_rho_where_no_lift_gives_a_box(monkeypatch, tmp_path):
    """Seed 6 with the lift capped at 2 directions (the plain modal block): no box is invariant, and codegen
    says so with rho(|A_zz|), which is |a| + |b| of the pair (numpy's eigenvalues of the record's A_mm)."""
    from generator import design, record
    from generator.codegen.generate import generate

    monkeypatch.setattr(fixedpoint, "LIFT_MAX", 2)
    f = tmp_path / "plant.toml"
    f.write_text(design_toml(*tall_plant(np.random.default_rng(6), 5, 1, 2)))
    gen = generate(record.build(design.run(f, requirements=False)), numeric="fixed")
    r = gen.axes[0]
    n = r.discrete.n
    assert not r.formats.xc_invariant and r.formats.state_entries == n
    lam = np.linalg.eigvals(r.discrete.Ad[:n, :n])
    box = [w for w in gen.warnings if "no box of the CRM state is invariant" in w]
    assert len(box) == 1
    rho = float(box[0].split("rho(|A_zz|) = ")[1].split()[0])
    assert rho == pytest.approx(float(np.max(np.abs(lam.real) + np.abs(lam.imag))), rel=1e-5) and rho >= 1.0


def test_lifted_random_plant_c_is_the_fixed_model_bit_for_bit_and_the_continuous_compensator(random_designs, tmp_path):
    """Seed 6 (a CRM pair of damping 0.30, lifted): the compiled fixed C step equals the bit-exact model on random
    sequences, its state taken back through T follows the float64 model in the design's coordinates within the
    proven x_m error, and its frequency response meets the continuous compensator from the record within the
    harness' tolerance."""
    from codegen_harness import sequences
    from generator.codegen.generate import generate
    from verify.harness import run_pair

    rec = random_designs[6]
    gen = generate(rec, numeric="fixed")
    r = gen.axes[0]
    d, fm = r.discrete, r.formats
    assert fm.state_entries > d.n
    c = Compiled(write(gen, tmp_path), r.ir)
    fy, fz = fm.frac["y"][0], fm.frac["zc"][0]
    Y, Z, A = sequences(d, 1500, 3, "random")
    raw = lambda y, z: ([to_raw(v, fy) for v in y], [to_raw(v, fz) for v in z])
    Uc, Sc, Um, Sm, th_c, th_m = run_pair(c, FixedModel(d, fm), Y, Z, A, to_c=raw)
    assert np.array_equal(Uc, Um) and np.array_equal(Sc, Sm) and np.array_equal(th_c, th_m)
    T = np.array(fm.realization["T"])
    fl, fx = FloatModel(d), FixedModel(d, fm)
    worst = 0.0
    for k in range(len(Y)):
        yr, zr = raw(Y[k], Z[k])
        fx.step(yr, zr, False)
        fl.step(np.array(yr) * 2.0 ** -fy, np.array(zr) * 2.0 ** -fz, False)
        z = np.array(fx.xc[:fm.state_entries], dtype=float) * 2.0 ** -np.array(fm.frac["xm"], dtype=float)
        worst = max(worst, float(np.max(np.abs(T @ z - fl.xc[:d.n]) / np.array(fm.xm_err))))
    assert 0.0 < worst <= 1.0, worst
    assert step_frequency_response_error(c, r, rec["axes"]["a"]) <= 1.0


def test_lifted_realization_survives_the_record_file(random_designs, tmp_path):
    """Seed 6: the record written and read back (its T, T^-1, directions and G as JSON) generates the same fixed
    C bytes as the record in memory, so the lift's integers come from the record alone."""
    from generator import record
    from generator.codegen.generate import generate

    rec = random_designs[6]
    p = tmp_path / "plant.record.json"
    p.write_text(record.dumps(rec))
    back = record.read(p)
    assert back["axes"]["a"]["flight_code"]["fixed"]["realization"]["directions"][0] > 2
    g1, g2 = generate(rec, numeric="fixed"), generate(back, numeric="fixed")
    assert g1.files.keys() == g2.files.keys() and all(g1.files[k] == g2.files[k] for k in g1.files)


# The share of the derived float32 rounding bound (verify.independent.f32_window_bound) that correct float32
# code uses in the frequency check against the exact ZOH of the record, as the README states it.
README_F32_SHARES = {"f16": "1.8 % to 13 %", "random": "0.68 % to 5.6 %"}


def _frequency_shares(rec: dict, numeric: str, outdir) -> dict[str, float]:
    """verify.independent.frequency (adaptation off) on every axis of ``rec``'s generated code: axis -> share of
    the tolerance used; fails if an axis exceeds it."""
    import copy

    from generator.codegen.generate import generate
    from verify import independent

    gen = generate(copy.deepcopy(rec), numeric=numeric)
    d = write(gen, outdir)
    out = {}
    for r, ma in zip(gen.axes, gen.manifest["axes"]):
        io = independent.Io(Compiled(d, r.ir), ma, numeric)
        tr = independent.truth(rec, r.name)
        # the float32 bound counts the generator's sampling as scipy's within SAMPLING_AGREEMENT
        disc = rec["axes"][r.name]["flight_code"]["discrete"]
        assert independent.sampling_disagreement(tr, disc) <= independent.SAMPLING_AGREEMENT, r.name
        ok, detail, share = independent.frequency(io, tr)
        assert ok, f"{r.name}, {numeric}: {detail}"
        out[r.name] = share
    return out


def _share_range(shares) -> str:
    return f"{100 * min(shares):.2g} % to {100 * max(shares):.2g} %"


def _readme() -> str:
    import re

    return re.sub(r"\s+", " ", (ROOT / "README.md").read_text())


def test_both_back_ends_of_every_random_plant_meet_the_derived_frequency_tolerance(random_designs, tmp_path):
    """Seeds 0 to 11, fixed point and float32: the compiled step's frequency response against scipy's exact ZOH
    of the record's compensator, within the back-end's error bound (verify/independent.py), the lifted and the
    lightly damped plants (1, 3, 4, 6) included; float32 uses a stated share of its derived bound."""
    f32 = []
    for seed, rec in random_designs.items():
        for numeric in ("fixed", "float32"):
            share = _frequency_shares(rec, numeric, tmp_path / f"{seed}-{numeric}")["a"]
            assert share >= 1e-3, f"seed {seed}, {numeric}: the bound is {1 / share:.3g} x what the code uses"
            if numeric == "float32":
                f32.append(share)
    assert _share_range(f32) == README_F32_SHARES["random"]
    assert f"{README_F32_SHARES['random']} on the twelve random tall plants" in _readme()


def test_float32_f16_uses_the_stated_share_of_the_derived_frequency_tolerance(tmp_path):
    shares = _frequency_shares(committed_record("vehicles/f16_m06_15kft.toml"), "float32", tmp_path)
    assert _share_range(shares.values()) == README_F32_SHARES["f16"]
    assert f"{README_F32_SHARES['f16']} on the F-16" in _readme()


def test_the_exact_zoh_itself_exceeds_the_harness_sampling_tolerance_on_two_random_plants(random_designs):
    """verify/harness.py's tolerance, 0.6 |s| T of each entry of the continuous compensator (float32: sigma = 0.5
    1/s, N = 40 / (sigma T)), applied to scipy's exact ZOH of the record in float64 (no rounding of the step at
    all): random plants 1 and 3 exceed it by the factors the README states."""
    from verify import harness, independent

    stated = {1: "14.8", 3: "1.39"}
    for seed, want in stated.items():
        rec = random_designs[seed]
        tr = independent.truth(rec, "a")
        comp = harness.continuous_compensator(rec["axes"]["a"])
        sigma = 0.5
        N = int(np.ceil(40.0 / (sigma * tr.T)))
        hm = np.zeros((N, tr.m, tr.n_e + tr.ell))
        X = tr.Bd.copy()
        for k in range(N):
            hm[k] = tr.Kc @ X
            X = tr.Ad @ X
        worst = 0.0
        for w in harness.FREQ_W:
            s = sigma + 1j * w
            Gd = np.einsum("k,kjc->jc", np.exp(-s * tr.T * np.arange(N)), hm)
            Gc = np.atleast_2d(comp(s))
            ref = np.abs(Gc)
            allowed = 0.6 * abs(s) * tr.T * np.maximum(ref, 1e-6 * np.max(ref, axis=0))
            worst = max(worst, float(np.max(np.abs(Gd - Gc) / allowed)))
        assert f"{worst:.3g}" == want, (seed, worst)
    assert "exceeds it on random plants 1 and 3 (14.8 and 1.39 times)" in _readme()
