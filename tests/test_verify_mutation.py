"""Seeded defects (verify/mutation.py, `make mutation` runs all of them through every check): every mutant still
applies to the code the generator writes today (a template change that removes a pattern fails here, never
leaves a mutant silently unapplied), and a short subset is caught by the back-to-back check."""

import re
import sys
from dataclasses import replace
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from verify import mutation  # noqa: E402

# cheap to run, each caught by the back-to-back check in `make mutation` (build/verify/mutation.md)
SHORT = [("update_law_sign_flipped", "fixed"), ("input_check_removed", "float32"), ("antiwindup_dropped", "fixed"),
         ("position_limit_removed", "float32")]


@pytest.fixture(scope="module")
def base(tmp_path_factory):
    return mutation.Baseline(tmp_path_factory.mktemp("mutation"))


def test_the_mutant_set_covers_every_defect_class_in_both_back_ends_where_it_exists():
    names = {(m.name, m.numeric) for m in mutation.MUTANTS}
    assert len(names) == len(mutation.MUTANTS), "two mutants with the same name and back-end"
    for defect in ("update_law_sign_flipped", "deadzone_doubled", "projection_bound_doubled", "input_check_removed",
                   "position_limit_removed", "antiwindup_dropped"):
        assert {(defect, "fixed"), (defect, "float32")} <= names, defect
    for defect in ("crm_coefficient_off_by_one_lsb", "saturation_removed", "rate_limit_off_by_one_lsb",
                   "shift_off_by_one"):
        assert (defect, "fixed") in names, defect


@pytest.mark.parametrize("m", mutation.MUTANTS, ids=lambda m: f"{m.name}-{m.numeric}")
def test_every_mutant_applies_to_the_generated_code_exactly_as_written(base, m, tmp_path):
    gen = mutation.apply(m, base.gen[m.numeric], tmp_path / "gen", base.prefix)
    changed = [p.name for p in sorted(gen.iterdir()) if p.is_file()
               and p.read_bytes() != (base.gen[m.numeric] / p.name).read_bytes()]
    assert changed == sorted({s.file.format(p=base.prefix) for s in m.subs})


def test_a_mutant_whose_pattern_is_gone_fails_loudly(base, tmp_path):
    m = mutation.MUTANTS[0]
    gone = replace(m, subs=(replace(m.subs[0], pattern=r"^this line is not generated$"),))
    with pytest.raises(mutation.MutationError, match="matched 0 time"):
        mutation.apply(gone, base.gen[m.numeric], tmp_path / "gen", base.prefix)


def test_the_unmutated_code_passes_the_back_to_back_check(base):
    for numeric in ("fixed", "float32"):
        ok, detail = mutation.check_back_to_back(base, numeric, base.gen[numeric])
        assert ok, f"{numeric}: {detail}"


@pytest.mark.parametrize("name,numeric", SHORT)
def test_seeded_defect_is_caught_by_the_back_to_back_check(base, name, numeric, tmp_path):
    m = next(x for x in mutation.MUTANTS if x.name == name and x.numeric == numeric)
    gen = mutation.apply(m, base.gen[numeric], tmp_path / "gen", base.prefix)
    ok, detail = mutation.check_back_to_back(base, numeric, gen)
    assert not ok, f"{name} ({numeric}) not caught: {detail}"


def test_a_set_trim_that_changes_the_state_before_refusing_is_caught_by_eva_from_any_state(base, tmp_path):
    """The read-only state of the API analysis (verify/eva.py) is what proves "unchanged on error": the mutant
    that stores y_trim before its range checks must fail Eva's gate."""
    m = next(x for x in mutation.MUTANTS if x.name == "set_trim_writes_before_refusing")
    gen = mutation.apply(m, base.gen[m.numeric], tmp_path / "gen", base.prefix)
    ok, detail = mutation.check_eva(base, m.numeric, gen, tmp_path / "eva")
    assert not ok, detail
    # caught by what the read-only state makes of a write: an open precondition (memcpy's) or an alarm
    assert "_set_trim" in detail and re.search(r"([1-9]\d* alarm|[1-9]\d* open precondition)", detail), detail
