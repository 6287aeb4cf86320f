"""Seeded defects (verify/mutation.py; `make mutation` runs all of them through every check): every mutant still
applies to the code the generator writes today (a template change that removes a pattern fails here, never leaves
a mutant silently unapplied), a generator-stage mutant changes the generated code and leaves the generator as it
was, the unmutated code passes the independent checks with a stated share of their tolerance, a short subset of
each stage is caught by the checks the matrix names for it, and the README's paragraph matches the mutant table."""

import re
import sys
from collections import Counter
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from verify import independent, mutation  # noqa: E402

BY_KEY = {m.key: m for m in mutation.MUTANTS}

# A few mutants of every stage with the cheapest independent check that catches each in `make mutation`
# (build/verify/mutation.md; mutation.CAUGHT_BY), and back-to-back where it catches it too.
SHORT = [
    ("lambda_sign_flipped-lateral-float32", "update-law"),
    ("gamma_x400-lateral-fixed", "update-law"),
    ("kx_perturbed-longitudinal-float32", "freq-record-off"),
    ("wrong_period-longitudinal-fixed", "freq-record-off"),
    ("T_missing_from_update_law-longitudinal-float32", "update-law"),
    ("crm_rows_swapped-lateral-float32", "freq-record-off"),
    ("u_channels_swapped-lateral-fixed", "freq-record-off"),
    ("y_format_one_bit_finer-lateral-fixed", "contract"),
    ("u_format_one_bit_coarser-longitudinal-fixed", "freq-record-off"),
    ("update_law_sign_flipped-longitudinal-fixed", "update-law"),
    ("update_law_sign_flipped-longitudinal-fixed", "back-to-back"),
    ("adapt_ignored-lateral-fixed", "update-law"),
    ("theta_not_frozen_on_refused_input-lateral-float32", "contract"),
    ("status_input_fault_dropped-longitudinal-fixed", "contract"),
    ("input_check_removed-lateral-float32", "contract"),
    ("position_limit_removed-lateral-float32", "contract"),
    ("position_limit_removed-lateral-float32", "back-to-back"),
    ("rate_state_before_position_clamp-longitudinal-fixed", "contract"),
]


@pytest.fixture(scope="module")
def base(tmp_path_factory):
    return mutation.Baseline(tmp_path_factory.mktemp("mutation"))


def test_the_mutant_set_covers_every_stage_on_both_axes():
    keys = [m.key for m in mutation.MUTANTS]
    assert len(set(keys)) == len(keys), "two mutants with the same name, axis and back-end"
    for stage in mutation.STAGES:
        axes = {m.axis for m in mutation.MUTANTS if m.stage == stage}
        assert axes == set(mutation.AXES) or stage == "runtime", (stage, axes)   # the runtime has no axis
    names = {m.name for m in mutation.MUTANTS}
    for defect in ("lambda_sign_flipped", "gamma_x400", "gamma_div10", "kx_perturbed", "l_perturbed",
                   "euler_for_zoh", "wrong_period", "T_missing_from_update_law", "crm_rows_swapped", "ad_transposed",
                   "u_channels_swapped", "y_channels_swapped", "y_format_one_bit_finer", "adapt_ignored",
                   "theta_not_frozen_on_refused_input", "deadzone_inverted", "antiwindup_inverted",
                   "rate_limiter_state_not_updated", "u_trim_not_added", "y_trim_not_subtracted",
                   "nan_command_accepted", "status_input_fault_dropped", "update_law_sign_flipped"):
        assert defect in names, defect
    # only the dead-zone and projection mutants (the rsqrt is the projection's scale) run on a variant
    assert {m.name for m in mutation.MUTANTS if m.variant} <= {"deadzone_doubled", "deadzone_inverted",
                                                               "projection_bound_doubled", "rsqrt_three_newton_steps"}


@pytest.mark.parametrize("m", [m for m in mutation.MUTANTS if not m.generator_stage], ids=lambda m: m.key)
def test_every_source_mutant_applies_to_the_generated_code_exactly_as_written(base, m, tmp_path):
    gen0, r = base.get(m.variant, m.axis, m.numeric)
    gen = mutation.apply(m, gen0, tmp_path / "gen", r.prefix)
    changed = [p.name for p in sorted(gen.iterdir()) if p.is_file() and p.read_bytes() != (gen0 / p.name).read_bytes()]
    assert changed == sorted({s.file.format(p=r.prefix) for s in m.subs})


@pytest.mark.parametrize("m", [m for m in mutation.MUTANTS if m.generator_stage], ids=lambda m: m.key)
def test_every_generator_mutant_changes_the_code_and_restores_the_generator(base, m, tmp_path):
    from generator.codegen import discretize, fixedpoint, generate

    before = (discretize.zoh, fixedpoint.analyse, generate.step_matrices)
    gen0, r = base.get(m.variant, m.axis, m.numeric)
    mutation.generate_mutant(m, base.record(m.variant), tmp_path / "gen")
    assert (discretize.zoh, fixedpoint.analyse, generate.step_matrices) == before
    differs = [p.name for p in sorted((tmp_path / "gen").iterdir()) if p.is_file() and p.name != "design.record.json"
               and p.read_bytes() != (gen0 / p.name).read_bytes()]
    assert differs, f"{m.key}: the generated code is unchanged"


def test_patched_restores_the_original_even_when_the_body_raises():
    from generator.codegen import discretize

    orig = discretize.zoh
    with pytest.raises(RuntimeError):
        with mutation.patched((mutation.Patch("generator.codegen.discretize:zoh", mutation._euler),)):
            assert discretize.zoh is not orig
            raise RuntimeError
    assert discretize.zoh is orig


def test_a_mutant_whose_pattern_is_gone_fails_loudly(base, tmp_path):
    m = mutation.MUTANTS[0]
    gone = replace(m, subs=(replace(m.subs[0], pattern=r"^this line is not generated$"),))
    gen0, r = base.get(m.variant, m.axis, m.numeric)
    with pytest.raises(mutation.MutationError, match="matched 0 time"):
        mutation.apply(gone, gen0, tmp_path / "gen", r.prefix)


def test_the_independent_model_is_the_generators_sampling_by_another_method(base):
    """scipy's ZOH of the record's continuous compensator against the record's own discrete matrices (the
    generator's block exponential): the same numbers to 1e-9, so the checks' truth is not a looser model."""
    rec = base.record(None)
    for axis in mutation.AXES:
        tr = independent.truth(rec, axis)
        disc = rec["axes"][axis]["flight_code"]["discrete"]
        Ad = np.array(disc["Ad"])
        Bd = np.array(disc["Bd"])
        n_e, ell = tr.n_e, tr.ell
        E = np.array(disc["E"])
        Bw = np.hstack([Bd[:, :n_e] + Bd[:, n_e + ell:], Bd[:, n_e:n_e + ell] - Bd[:, n_e + ell:] @ E])
        assert np.max(np.abs(tr.Ad - Ad)) < 1e-9 * max(1.0, np.max(np.abs(Ad)))
        assert np.max(np.abs(tr.Bd - Bw)) < 1e-9 * max(1.0, np.max(np.abs(Bw)))
        # and in the step's own form (inputs [z_cmd; dy; v]), to what the float32 bound counts as a coefficient error
        assert independent.sampling_disagreement(tr, disc) <= independent.SAMPLING_AGREEMENT


@pytest.mark.parametrize("axis", mutation.AXES)
@pytest.mark.parametrize("numeric", ("fixed", "float32"))
def test_the_unmutated_code_passes_the_independent_checks_with_a_stated_share_of_their_tolerance(base, axis, numeric):
    case = mutation.control_case(base, None, axis, numeric)
    tr = independent.truth(case.rec, axis)
    io = mutation.independent_io(case.result, case.gen, numeric)
    ok, detail, share = independent.frequency(io, tr, adapt=False)
    assert ok, detail
    # correct code uses a meaningful share of the frequency tolerance (the bound is not 100x loose)
    assert 0.01 <= share <= 1.0, detail
    want_freq, want_law = README_SHARES.get((axis, numeric), (None, None))
    if want_freq:
        assert f"{100 * share:.2g} %" == want_freq, detail
    ok, detail, share = independent.update_law(io, tr, mutation._sequences(case.result.discrete, 600))
    assert ok and share > 0.01, detail
    if want_law:
        assert f"{round(100 * share)} %" == want_law, detail
    ok, detail = independent.contract(io, tr, mutation._sequences(case.result.discrete, 300))
    assert ok, detail


@pytest.mark.parametrize("key,check", SHORT, ids=[f"{k}:{c}" for k, c in SHORT])
def test_seeded_defect_is_caught_by_the_check_the_matrix_names(base, key, check, tmp_path):
    m = BY_KEY[key]
    assert check in mutation.CAUGHT_BY[key], f"{key}: the matrix does not name {check}"
    case, refusal = mutation.mutant_case(base, m, tmp_path)
    res = mutation.run_checks(case, tmp_path, (check,), refusal)
    assert not res[check][0], f"{key} not caught by {check}: {res[check][1]}"


def test_a_set_trim_that_changes_the_state_before_refusing_is_caught_by_eva_from_any_state(base, tmp_path):
    """The read-only state of the API analysis (verify/eva.py) is what proves "unchanged on error": the mutant
    that stores y_trim before its range checks must fail Eva's gate."""
    m = BY_KEY["set_trim_writes_before_refusing-lateral-fixed"]
    case, _ = mutation.mutant_case(base, m, tmp_path)
    ok, detail = mutation.check_eva(case.gen, m.numeric, m.axis, case.formats, tmp_path / "eva")
    assert not ok, detail
    # caught by what the read-only state makes of a write: an open precondition (memcpy's) or an alarm
    assert "_set_trim" in detail and re.search(r"([1-9]\d* alarm|[1-9]\d* open precondition)", detail), detail


def test_the_declared_kills_cover_every_mutant_and_every_single_check_kill_says_why():
    assert set(mutation.CAUGHT_BY) == set(BY_KEY)
    for key, checks in mutation.CAUGHT_BY.items():
        assert checks, f"{key}: caught by no check"
        assert set(checks) <= set(mutation.CHECKS), key
        if len(checks) == 1:
            assert BY_KEY[key].why_single, f"{key}: caught by {checks[0]} alone and no reason given"


def test_the_readme_states_what_the_kill_matrix_shows():
    text = re.sub(r"\s+", " ", (ROOT / "README.md").read_text())
    para = text[text.index("`make mutation` (`build/verify/mutation.md`"):]
    para = para[:para.index("## ")]
    stages = Counter(m.stage for m in mutation.MUTANTS)
    axes = Counter(m.axis for m in mutation.MUTANTS)
    assert f"{len(mutation.MUTANTS)} seeded defects" in para
    for stage, n in stages.items():
        assert f"{stage} {n}" in para, (stage, n)
    assert f"{axes['lateral']} on the lateral axis and {axes['longitudinal']} on the longitudinal" in para
    indep = sum(any(c in mutation.INDEPENDENT for c in v) for v in mutation.CAUGHT_BY.values())
    b2b = sum("back-to-back" in v for v in mutation.CAUGHT_BY.values())
    gen_b2b = sum("back-to-back" in mutation.CAUGHT_BY[m.key] for m in mutation.MUTANTS if m.generator_stage)
    n_gen = sum(m.generator_stage for m in mutation.MUTANTS)
    single = sum(len(v) == 1 for v in mutation.CAUGHT_BY.values())
    assert f"{indep} by at least one independent check" in para
    assert f"{b2b} by back-to-back" in para
    assert f"{gen_b2b} of the {n_gen} generator-stage ones" in para
    assert f"{single} by a single check" in para
    count = lambda check: sum(check in v for v in mutation.CAUGHT_BY.values())
    assert f"the old frequency check catches {count('frequency')}, Eva {count('eva')} and the fuzzer {count('fuzz')}," \
        in para
    assert f"codegen's refusal {count('codegen')}" in para
    assert f"ran every check on every defect ({len(mutation.MUTANTS)} defects" in para
    assert not any(m.why_single for m in mutation.MUTANTS if len(mutation.CAUGHT_BY[m.key]) > 1), \
        "a reason for a single check on a defect more than one check catches"
    assert f"catches {len({k for k, _ in SHORT})} defects of every stage" in para
    assert f"({len(SHORT)} defect-check pairs" in para
    assert mutation.VARIANTS["projection"][1] == {"lateral": {"theta_max": 0.5}}
    assert "theta_max 0.5 on the lateral axis" in para
    assert {m.name for m in mutation.MUTANTS if m.name == "gamma_x400" or m.name == "gamma_div10"} == \
        {"gamma_x400", "gamma_div10"} and "Gamma x400 or /10" in para
    for (axis, numeric), (freq, law) in README_SHARES.items():
        for share in (freq, law):
            if share is not None:
                assert share in para, share


# The shares of their tolerance the unmutated code uses, as the README states them (frequency, update law).
README_SHARES = {("lateral", "fixed"): ("1.3 %", None), ("lateral", "float32"): ("2.5 %", "4 %"),
                 ("longitudinal", "float32"): ("6.3 %", None),
                 ("longitudinal", "fixed"): ("6.7 %", "24 %")}
def test_a_resumed_run_runs_only_what_its_rows_file_lacks_and_refuses_other_checks(tmp_path, monkeypatch, capsys):
    """`make mutation` takes hours with Eva and the fuzzer: its rows file is written after every defect, and
    --resume goes on from it. Checks are replaced by a stub that records what it is asked to run (the bookkeeping
    is under test here, not the checks)."""
    ran = []

    def fake_checks(case, work, checks=mutation.CHECKS, refusal=None):
        ran.append(case)
        return {c: (case != "mutant", "stub") for c in checks}

    class FakeBase:
        def __init__(self, out):
            pass

    monkeypatch.setattr(mutation, "MUT_OUT", tmp_path)
    monkeypatch.setattr(mutation, "OUT", tmp_path)
    monkeypatch.setattr(mutation, "Baseline", FakeBase)
    monkeypatch.setattr(mutation, "control_case", lambda base, variant, axis, numeric: "control")
    monkeypatch.setattr(mutation, "mutant_case", lambda base, m, work: ("mutant", None))
    monkeypatch.setattr(mutation, "run_checks", fake_checks)
    first, second = "gamma_x400", "lambda_sign_flipped"
    args = ["--only", first, "--check", "contract", "--tag", "t", "--work", str(tmp_path / "w")]
    mutation.main(args)
    n_first = len(ran)
    rows = __import__("json").loads((tmp_path / "rows-t.json").read_text())
    assert {r["key"].split("-")[0] for r in rows if r["key"]} == {first}
    mutation.main(["--only", first, "--only", second, "--check", "contract", "--tag", "t", "--work",
                   str(tmp_path / "w"), "--resume"])
    again = ran[n_first:]
    want = sum(1 for m in mutation.MUTANTS if m.name == second)
    # the first defect's rows and the controls it shares are not run again; the second's are
    assert again.count("mutant") == want, again
    rows = __import__("json").loads((tmp_path / "rows-t.json").read_text())
    assert {r["key"].split("-")[0] for r in rows if r["key"]} == {first, second}
    capsys.readouterr()
    rc = mutation.main(["--only", first, "--check", "update-law", "--tag", "t", "--resume"])
    assert rc == 2 and "was run with the checks contract" in capsys.readouterr().err
