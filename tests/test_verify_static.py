"""Static analysis of the generated flight code and c_runtime/ (verify/static.py): cppcheck + MISRA, clang-tidy,
gcc -fanalyzer, against the committed deviation list."""

import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from verify import static  # noqa: E402
from verify.common import VerifyError  # noqa: E402


def test_every_deviation_has_a_justification_and_a_scope():
    devs = static.load_deviations()
    assert devs, "the deviation list is empty or unreadable"
    for d in devs:
        assert d.tool in ("cppcheck", "clang-tidy", "gcc-analyzer"), d


def test_deviation_list_refuses_an_entry_without_justification(tmp_path):
    bad = tmp_path / "dev.txt"
    bad.write_text("cppcheck | misra-c2012-15.5 | * | return | ok\n")
    with pytest.raises(VerifyError, match="justification"):
        static.load_deviations(bad)


def test_a_deviation_covers_only_its_construct():
    d = static.Deviation("cppcheck", "misra-c2012-10.1", "crm_runtime_fixed.h", r">> s\);", "x" * 30, 1)
    hit = static.Finding("cppcheck", "misra-c2012-10.1", "c_runtime", "crm_runtime_fixed.h", 1, "m",
                         "return crm_sat32((acc + ((int64_t)1 << (s - 1u))) >> s);")
    other = static.Finding("cppcheck", "misra-c2012-10.1", "c_runtime", "crm_runtime_fixed.h", 2, "m", "x = y >> 3;")
    assert d.matches(hit) and not d.matches(other)


@pytest.fixture(scope="module")
def result():
    return static.run()


def test_the_analysers_ran_and_saw_the_code(result):
    # the MISRA addon always has something to say about these units (deviated or not): zero would mean it
    # did not run
    assert result.per_tool["cppcheck"] > 0
    units = {f.unit for f in result.findings}
    assert {"gen-fixed", "gen-float32", "c_runtime"} <= units


def test_static_analysis_has_no_finding_outside_the_deviation_list(result):
    static.report(result, static.OUT / "static.md")
    if result.unlisted:
        pytest.fail(f"{len(result.unlisted)} finding(s) outside verify/misra-deviations.txt (routed in "
                    "verify/FINDINGS.md; report build/verify/static.md):\n" + "\n".join(str(f) for f in result.unlisted),
                    pytrace=False)


def test_static_analysis_gates_pass_stale_none_silent_none_and_every_analyser_flags_the_control(result):
    assert not result.stale, [f"line {d.lineno}: {d.tool} {d.rule}" for d in result.stale]
    assert not result.silent, result.silent
    assert not result.canary_missed, result.canary_missed
    assert not result.failed


def test_a_stale_deviation_and_a_silent_analyser_fail_the_run(tmp_path):
    """A deviation that matches nothing, and counts that say gcc -fanalyzer found something on the fixed-point
    code before (it finds nothing there today): both must fail the run, and the exit status with them."""
    devs = tmp_path / "dev.txt"
    devs.write_text(static.DEVIATIONS.read_text() + "cppcheck | misra-c2012-17.7 | ghv_*.c | ^no such line$ | "
                    "A deviation written for code that is no longer generated.\n")
    counts = tmp_path / "counts.txt"
    counts.write_text(static.COUNTS.read_text().replace("gcc-analyzer gen-fixed 0", "gcc-analyzer gen-fixed 3"))
    r = static.run(deviations=devs, counts=counts)
    assert [d.rule for d in r.stale] == ["misra-c2012-17.7"]
    assert r.silent == [("gcc-analyzer", "gen-fixed", 3)]
    assert r.failed and not r.unlisted


def test_counts_file_names_known_tools_only(tmp_path):
    bad = tmp_path / "counts.txt"
    bad.write_text("splint gen-fixed 3\n")
    with pytest.raises(VerifyError, match="tool unit count"):
        static.load_counts(bad)
