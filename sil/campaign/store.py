"""Per-case results of a campaign: ``<out>/results.csv`` (one row per case and controller) and
``<out>/campaign.json`` (what decides the results: a resumed campaign must be the same campaign).

Rows are appended a batch at a time, in one write, flushed and fsync'ed, so an interrupted campaign leaves
whole batches behind (a torn last line, if the machine died mid-write, is dropped on resume). Floats are
written with ``repr`` and read back exactly, so a resumed campaign gives the same numbers as an
uninterrupted one. Row order follows completion; readers sort by (case, controller order).
"""

from __future__ import annotations

import csv
import io
import json
import os
from pathlib import Path

from .config import Campaign, CampaignError
from .dispersions import columns as value_columns
from .sim import METRICS

INTS = {"case", "seed", "faults_lon", "faults_lat"}
STRS = {"controller", "reason"}
BOOLS = {"lost"}


def header(campaign: Campaign) -> list[str]:
    return ["case", "seed", "controller", *value_columns(campaign), *METRICS]


def _fmt(v) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, float):
        return repr(v)
    return str(v)


def _parse(name: str, text: str, where: str):
    try:
        if name in INTS:
            return int(text)
        if name in STRS:
            return text
        if name in BOOLS:
            if text not in ("true", "false"):
                raise ValueError(text)
            return text == "true"
        return float(text)
    except ValueError:
        raise CampaignError(f"{where}: column {name}: cannot read {text!r}") from None


class Store:
    """The results directory of one campaign."""

    def __init__(self, out: str | Path, campaign: Campaign):
        self.out = Path(out)
        self.campaign = campaign
        self.csv = self.out / "results.csv"
        self.meta = self.out / "campaign.json"
        self.header = header(campaign)

    def open(self) -> list[dict]:
        """Create the directory, or check it holds this campaign; return the rows already there (resume)."""
        canon = self.campaign.canonical()
        self.out.mkdir(parents=True, exist_ok=True)
        if self.meta.exists():
            try:
                old = json.loads(self.meta.read_text())
            except json.JSONDecodeError as exc:
                raise CampaignError(f"{self.meta}: not JSON ({exc.msg}); delete the directory or use another --out") \
                    from None
            if old.get("canonical") != canon:
                raise CampaignError(f"{self.out}: holds results of a different campaign (scenario, design, seed, "
                                    f"duration or dispersions differ); use another --out or delete it")
        else:
            self.meta.write_text(json.dumps({"name": self.campaign.name, "config": self.campaign.path,
                                             "canonical": canon, "columns": self.header}, indent=1) + "\n")
        if not self.csv.exists():
            with open(self.csv, "w", newline="") as fh:
                fh.write(",".join(self.header) + "\n")
            return []
        return self.read()

    def read(self) -> list[dict]:
        text = self.csv.read_text()
        if text and not text.endswith("\n"):          # torn last line: drop it (its batch is redone)
            text = text[: text.rfind("\n") + 1]
            with open(self.csv, "w", newline="") as fh:
                fh.write(text)
        reader = csv.reader(io.StringIO(text))
        try:
            head = next(reader)
        except StopIteration:
            raise CampaignError(f"{self.csv}: empty (no header); delete it to start again") from None
        if head != self.header:
            raise CampaignError(f"{self.csv}: columns differ from this campaign's; use another --out or delete it")
        rows = []
        for n, rec in enumerate(reader, start=2):
            where = f"{self.csv}:{n}"
            if len(rec) != len(head):
                raise CampaignError(f"{where}: {len(rec)} fields, expected {len(head)}")
            rows.append({k: _parse(k, v, where) for k, v in zip(head, rec)})
        return rows

    def append(self, rows: list[dict]) -> None:
        buf = io.StringIO()
        w = csv.writer(buf, lineterminator="\n")
        for r in rows:
            w.writerow([_fmt(r[k]) for k in self.header])
        with open(self.csv, "a", newline="") as fh:
            fh.write(buf.getvalue())
            fh.flush()
            os.fsync(fh.fileno())


def completed(rows: list[dict], controllers: tuple[str, ...]) -> set[int]:
    """Cases with a row for every controller."""
    seen: dict[int, set[str]] = {}
    for r in rows:
        seen.setdefault(r["case"], set()).add(r["controller"])
    return {c for c, s in seen.items() if s >= set(controllers)}


def ordered(rows: list[dict], controllers: tuple[str, ...], n_cases: int) -> list[dict]:
    """The rows of cases 0 .. n_cases - 1, one per (case, controller), sorted; duplicates (a batch redone
    after a torn write) keep the first."""
    keep: dict[tuple[int, str], dict] = {}
    for r in rows:
        key = (r["case"], r["controller"])
        if r["case"] < n_cases and key not in keep:
            keep[key] = r
    order = {c: i for i, c in enumerate(controllers)}
    return [keep[k] for k in sorted(keep, key=lambda k: (k[0], order.get(k[1], 99)))]
