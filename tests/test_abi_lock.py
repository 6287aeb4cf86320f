"""The runtime ABI lock (generator/abi.py, c_runtime/abi.lock): a change of a declaration of the runtime or
of the generated API fails unless CRM_RUNTIME_ABI was bumped."""

from __future__ import annotations

import shutil
from pathlib import Path

import pytest

from generator import abi

from generator.codegen.render import RUNTIME_ABI as ABI_NOW  # noqa: E402


def test_the_committed_lock_holds_for_the_runtime_and_the_generated_headers(tmp_path):
    fp = abi.fingerprint()
    try:
        state = abi.check(fp)
    except abi.AbiLockError as exc:
        pytest.fail(str(exc))
    assert state == "ok", (f"CRM_RUNTIME_ABI is {fp.abi} but {abi.LOCK.name} was written for another number: run "
                           f"`{abi.UPDATE}`")
    heads = abi.generated_headers(tmp_path)
    assert fp.abi == ABI_NOW and len(heads) >= 4
    # both back-ends' forms of the API, and nothing but the API's shape: the fingerprint of other designs' headers
    # (the F-16's alone) is the same
    assert {h.parent.name.rsplit("-", 1)[1] for h in heads} == {"float32", "fixed"}
    assert abi.fingerprint(abi.RUNTIME_DIR, [h for h in heads if h.parent.name.startswith("f16")]).sha256 == fp.sha256


def _copy(tmp: Path, runtime_edit=None, generated_edit=None, bump: bool = False, runtime_edits=()):
    """A copy of the runtime headers and of the generated headers in tmp, edited; the fingerprint of the copy.
    ``runtime_edit``: (old, new) in the one runtime header that holds ``old``; ``runtime_edits``: (header name,
    old, new) each."""
    rt = tmp / "rt"
    rt.mkdir(parents=True)
    texts = {h.name: h.read_text() for h in abi.runtime_headers()}
    edits = list(runtime_edits)
    if runtime_edit:
        holders = [name for name, t in texts.items() if runtime_edit[0] in t]
        assert len(holders) == 1, (runtime_edit[0], holders)
        edits.append((holders[0], *runtime_edit))
    for name, old, new in edits:
        assert old in texts[name], (name, old)
        texts[name] = texts[name].replace(old, new)
    if bump:
        texts[abi.RUNTIME_H.name] = texts[abi.RUNTIME_H.name].replace(f"#define CRM_RUNTIME_ABI {ABI_NOW}",
                                                                      f"#define CRM_RUNTIME_ABI {ABI_NOW + 1}")
    for name, text in texts.items():
        (rt / name).write_text(text)
    heads, edited = [], False
    made = tmp / "made"
    for h in abi.generated_headers(made):
        dst = tmp / "gold" / h.relative_to(made)
        dst.parent.mkdir(parents=True, exist_ok=True)
        g = h.read_text()
        if generated_edit:
            edited = edited or generated_edit[0] in g
            g = g.replace(*generated_edit)
        if bump:   # the headers regenerated for the new number
            g = g.replace(f"CRM_RUNTIME_ABI != {ABI_NOW}", f"CRM_RUNTIME_ABI != {ABI_NOW + 1}")
        dst.write_text(g)
        heads.append(dst)
    assert edited or not generated_edit, f"no generated header holds {generated_edit[0]!r}"
    return abi.fingerprint(rt, heads)


PROTOTYPE = ("uint32_t crm_isqrt_ceil64(uint64_t x);", "uint32_t crm_isqrt_ceil64(uint64_t x, unsigned bits);")


def test_a_changed_runtime_prototype_under_the_same_abi_number_fails_with_what_to_do(tmp_path):
    fp = _copy(tmp_path, runtime_edit=PROTOTYPE)
    with pytest.raises(abi.AbiLockError, match=rf"CRM_RUNTIME_ABI is still {ABI_NOW}: bump CRM_RUNTIME_ABI .*"
                                               r"make abi-lock"):
        abi.check(fp)
    lock = tmp_path / "abi.lock"
    shutil.copy(abi.LOCK, lock)
    with pytest.raises(abi.AbiLockError):
        abi.update(fp, lock, tmp_path / "abi.decl")            # the update mode refuses it too
    assert lock.read_text() == abi.LOCK.read_text()


def test_the_same_change_with_the_number_bumped_passes_and_the_lock_is_then_rewritten(tmp_path):
    fp = _copy(tmp_path, runtime_edit=PROTOTYPE, bump=True)
    assert fp.abi == ABI_NOW + 1
    lock, decl = tmp_path / "abi.lock", tmp_path / "abi.decl"
    shutil.copy(abi.LOCK, lock)
    assert abi.check(fp, lock) == "stale"                     # not refused: the lock needs `make abi-lock`
    abi.update(fp, lock, decl)
    assert abi.check(fp, lock) == "ok"
    assert "crm_isqrt_ceil64(uint64_t x, unsigned bits)" in decl.read_text()


def test_a_changed_status_flag_or_generated_api_member_fails_and_comments_do_not(tmp_path):
    flag = _copy(tmp_path / "a", runtime_edit=("CRM_STATUS_DEADZONE        0x0010u", "CRM_STATUS_DEADZONE 0x0080u"))
    member = _copy(tmp_path / "b", generated_edit=("    bool primed;", "    uint8_t primed;"))
    comment = _copy(tmp_path / "c", runtime_edit=("/* calls of the step since init */", "/* steps */"),
                    generated_edit=("Cannot fail:", "Never fails:"))
    for fp in (flag, member):
        with pytest.raises(abi.AbiLockError):
            abi.check(fp)
    assert abi.check(comment) == "ok" and comment.sha256 == abi.fingerprint().sha256


def test_a_declaration_moved_to_another_runtime_header_under_the_same_abi_number_fails(tmp_path):
    """Code generated for the old layout includes the header that no longer declares the function (under gcc 12
    without -Werror an implicit int declaration, silently wrong for a float result): a move is a change."""
    proto = "uint32_t crm_isqrt_ceil64(uint64_t x);"
    moved = _copy(tmp_path, runtime_edits=[("crm_runtime_fixed.h", proto, ""),
                                           ("crm_runtime.h", "#ifdef __cplusplus\n}", proto + "\n#ifdef __cplusplus\n}")])
    assert proto in moved.text.split("/* c_runtime/crm_runtime_fixed.h */")[0]
    with pytest.raises(abi.AbiLockError, match=rf"CRM_RUNTIME_ABI is still {ABI_NOW}"):
        abi.check(moved)


def test_the_command_line_check_exits_0_and_names_the_abi(capsys):
    assert abi.main([]) == 0
    assert f"ABI {ABI_NOW} holds" in capsys.readouterr().out
