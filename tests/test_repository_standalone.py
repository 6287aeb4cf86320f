"""A user clones only this repository: no tracked file may point at notes kept outside it or at tracker issue
numbers (the reasoning belongs in docs/)."""

from __future__ import annotations

import re
import subprocess
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]

# Built from pieces so that this file does not match itself.
OUTSIDE = re.compile("|".join([re.escape("PAPER" + "-NOTES"), re.escape(".." + "/shared"),
                               re.escape("/" + "work/")]))
ISSUE_NUMBER = re.compile(r"\b[Ii]ssues?\s+#?\d+\b|\b[Ii]ssue\s*#\d+\b")


def _tracked_text_files() -> list[Path]:
    out = subprocess.run(["git", "ls-files", "-z"], cwd=ROOT, check=True, capture_output=True).stdout
    files = [ROOT / name for name in out.decode().split("\0") if name]
    assert len(files) > 50, f"git ls-files listed only {len(files)} files under {ROOT}"
    return [f for f in files if f.is_file() and b"\0" not in f.read_bytes()[:8192]]


def _offending_lines(pattern: re.Pattern) -> list[str]:
    hits = []
    for f in _tracked_text_files():
        for n, line in enumerate(f.read_text(encoding="utf-8", errors="replace").splitlines(), 1):
            if pattern.search(line):
                hits.append(f"{f.relative_to(ROOT)}:{n}: {line.strip()[:100]}")
    return hits


def test_no_tracked_file_refers_to_notes_outside_the_repository():
    hits = _offending_lines(OUTSIDE)
    assert not hits, "references to files outside the repository (write it in docs/ instead):\n" + "\n".join(hits)


def test_no_tracked_file_refers_to_an_issue_number():
    hits = _offending_lines(ISSUE_NUMBER)
    assert not hits, "references to issue numbers (say what is meant instead):\n" + "\n".join(hits)


def test_the_checks_recognise_what_they_forbid():
    # The patterns themselves, on lines of the kind that were removed (split so this file passes its own test).
    assert OUTSIDE.search("margins (" + "PAPER" + "-NOTES, \"Which margins\")")
    assert OUTSIDE.search("see .." + "/shared/paper/")
    assert ISSUE_NUMBER.search("# SIL (" + "issue" + " 5): make sil")
    assert ISSUE_NUMBER.search("Builds on " + "issues" + " 3, 5")
    assert ISSUE_NUMBER.search("fixed in " + "Issue" + " #12")
    assert not ISSUE_NUMBER.search("a known issue with 2 cores")
    assert not OUTSIDE.search("see docs/paper.md")
