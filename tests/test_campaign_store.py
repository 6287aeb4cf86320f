"""The results store: every value read back exactly as written, torn lines dropped, duplicates resolved."""

from __future__ import annotations

import math

from hypothesis import given, settings, strategies as st

from campaign_support import same, small

from sil.campaign import config, store
from sil.campaign.sim import METRICS


def _row(camp, case: int, controller: str, f: float, lost: bool, reason: str) -> dict:
    r = {"case": case, "seed": 2**64 - 1 - case, "controller": controller}
    for k in store.header(camp)[3:]:
        r[k] = f
    r.update(lost=lost, reason=reason, faults_lon=case, faults_lat=0)
    return r


@settings(max_examples=40, deadline=None)
@given(f=st.floats(allow_nan=True, allow_infinity=True), lost=st.booleans(),
       reason=st.text(alphabet=st.characters(blacklist_categories=("Cs",), blacklist_characters="\r\x00"),
                      max_size=40))
def test_store_reads_back_every_value_exactly(tmp_path_factory, f, lost, reason):
    d = tmp_path_factory.mktemp("store")
    camp = config.load(small(d / "c.toml"))
    s = store.Store(d / "o", camp)
    assert s.open() == []
    rows = [_row(camp, 0, "baseline", f, lost, reason), _row(camp, 0, "adaptive", -0.0, not lost, "")]
    s.append(rows)
    back = s.read()
    assert same(back, rows)
    assert math.copysign(1.0, back[1]["phi_rmse_deg"]) == -1.0     # even the sign of zero


def test_torn_line_is_dropped_and_duplicates_keep_the_first(tmp_path):
    camp = config.load(small(tmp_path / "c.toml", cases=3))
    s = store.Store(tmp_path / "o", camp)
    s.open()
    first = [_row(camp, 1, c, 1.5, False, "") for c in camp.controllers]
    s.append(first)
    s.append([_row(camp, 1, "baseline", 9.0, False, "")])        # a batch redone after a torn write
    with open(s.csv, "a") as fh:
        fh.write("2,5,adapt")
    rows = s.read()
    assert len(rows) == 3 and not s.csv.read_text().endswith("adapt")
    assert store.completed(rows, camp.controllers) == {1}
    ordered = store.ordered(rows, camp.controllers, 3)
    assert [r["phi_rmse_deg"] for r in ordered] == [1.5, 1.5]
    assert set(METRICS) <= set(ordered[0])
