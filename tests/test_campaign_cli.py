"""`crmgen campaign` end to end: results per case, a summary that counts what the results hold, robustness
maps, a replay of a case from its seed, and the full CAN/MAVLink stack on a sample agreeing with the batch."""

from __future__ import annotations

import json
import math

import pytest

from campaign_support import gen, small

from generator.cli import main as crmgen
from sil.campaign import config, store


@pytest.fixture(scope="module")
def run(tmp_path_factory):
    d = tmp_path_factory.mktemp("cli")
    cfg = small(d / "c.toml", cases=8, duration=2.0, batch=4, sample=1)
    out = d / "out"
    assert crmgen(["campaign", str(cfg), "--out", str(out), "--gen", str(gen()), "--no-progress"]) == 0
    camp = config.load(cfg)
    rows = store.ordered(store.Store(out, camp).read(), camp.controllers, camp.cases)
    return cfg, out, camp, rows


def test_summary_counts_what_the_results_hold(run):
    _, out, camp, rows = run
    s = json.loads((out / "summary.json").read_text())
    assert s["cases"] == 8 and len(rows) == 16
    for c in camp.controllers:
        rs = [r for r in rows if r["controller"] == c]
        untrimmable = [r for r in rs if r["lost"] and r["reason"].startswith("no trim")]
        flown = [r for r in rs if r not in untrimmable]
        lost = [r for r in flown if r["lost"]]
        d = s["controllers"][c]
        assert (d["untrimmable"], d["flights"], d["lost"]) == (len(untrimmable), len(flown), len(lost))
        assert d["loss_rate"] == pytest.approx(len(lost) / len(flown))
        kept = sorted(r["phi_rmse_deg"] for r in flown if not r["lost"])
        assert d["phi_rmse_deg_kept"]["max"] == pytest.approx(kept[-1])
        # the worst case comes first: the earliest loss if any, else the largest roll error
        w = d["worst"][0]
        if lost:
            assert w["lost"] and w["t_end_s"] == min(r["t_end_s"] for r in lost)
        else:
            assert w["phi_rmse_deg"] == pytest.approx(kept[-1])
    b = {r["case"]: r for r in rows if r["controller"] == "baseline"}
    a = {r["case"]: r for r in rows if r["controller"] == "adaptive"}
    assert s["paired"]["lost_by_baseline_kept_by_adaptive"] == sorted(
        c for c in b if b[c]["lost"] and not a[c]["lost"] and not b[c]["reason"].startswith("no trim"))


def test_maps_are_written_as_png_and_linked_from_the_summary(run):
    _, out, _, _ = run
    s = json.loads((out / "summary.json").read_text())
    assert "map_cg_shift_ft_vs_effectiveness.png" in s["maps"]
    md = (out / "summary.md").read_text()
    for name in s["maps"]:
        assert (out / name).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
        assert f"]({name})" in md


def test_replay_of_a_seed_reproduces_its_results(run, capsys):
    cfg, out, camp, rows = run
    r = next(r for r in rows if not r["reason"].startswith("no trim"))
    capsys.readouterr()
    assert crmgen(["campaign", str(cfg), "--out", str(out), "--gen", str(gen()), "--replay", str(r["seed"])]) == 0
    text = capsys.readouterr().out
    for row in (x for x in rows if x["case"] == r["case"]):
        line = next(ln for ln in text.splitlines() if f" {row['controller']}: " in ln)
        assert f"phi_rmse_deg {row['phi_rmse_deg']:.6g}," in line
        assert ("LOST" in line) == row["lost"]


def test_full_stack_sample_agrees_with_the_batch_flight(run):
    _, out, _, rows = run
    fs = json.loads((out / "fullstack.json").read_text())
    assert len(fs) == 2 and {r["controller"] for r in fs} == {"baseline", "adaptive"}
    for r in fs:
        assert r["can_frames_sent"] > 0 and r["can_frames_rejected"] == 0
        assert r["lost"] == r["direct_lost"]
        if not r["lost"]:
            # the CAN encoding's resolution is all that separates the two flights
            assert math.isclose(r["phi_rmse_deg"], r["direct_phi_rmse_deg"], rel_tol=0, abs_tol=0.02)
    assert "Full CAN/MAVLink SIL stack" in (out / "summary.md").read_text()


def test_the_task_count_printed_is_the_number_of_tasks_flown(tmp_path, capsys, monkeypatch):
    """The engines cut small campaigns finer than batch_size: the count told is the one after that cut, each
    task counted here as the store takes its rows."""
    cfg = small(tmp_path / "c.toml", cases=8, duration=0.5, batch=4, sample=0)
    appended = []
    real = store.Store.append
    monkeypatch.setattr(store.Store, "append", lambda self, rows: (appended.append(len(rows)), real(self, rows)))
    assert crmgen(["campaign", str(cfg), "--out", str(tmp_path / "out"), "--gen", str(gen()), "--no-progress",
                   "--workers", "2"]) == 0
    out = capsys.readouterr().out
    told = [ln for ln in out.splitlines() if " tasks of up to " in ln]
    assert len(told) == 1, out
    n = int(told[0].split(" tasks of up to ")[0].rsplit(" ", 1)[1])
    assert n == len(appended) > 2, (out, appended)
