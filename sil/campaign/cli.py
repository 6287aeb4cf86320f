"""``crmgen campaign``: Monte Carlo campaigns of a SIL scenario with baseline and adaptive flight code.

    crmgen campaign CONFIG [--cases N] [--out DIR] [--scheduler tcp://HOST:PORT [--scheduler-timeout S]]
                           [--workers N] [--gen DIR]
                           [--replay SEED] [--no-progress]

Generates the flight code of the campaign's design into ``<out>/gen/<numeric>`` (or takes ``--gen``), flies
the cases not yet in ``<out>/results.csv`` (an interrupted campaign resumes where it stopped) on local
processes or the Dask cluster of ``--scheduler``, flies the configured sample through the full CAN/MAVLink
SIL stack, and writes ``summary.md``, ``summary.json`` and the robustness maps. ``--replay SEED`` flies the
one case of that seed (as listed in the summary) and prints its rows. Lost vehicles are results, not errors:
the exit code is 0 when the campaign ran.
"""

from __future__ import annotations

import argparse
import sys


def register(subparsers) -> None:
    p = subparsers.add_parser("campaign", help="Monte Carlo campaign: dispersed cases, baseline and adaptive",
                              description="Fly N dispersed cases of a SIL scenario with the baseline and the "
                                          "adaptive flight code; summary and robustness maps.")
    p.add_argument("config", help="campaign file (campaigns/*.toml)")
    p.add_argument("--cases", type=int, default=None, help="number of cases (default: the file's)")
    p.add_argument("--out", default=None, help="results directory (default build/campaign/<name>)")
    p.add_argument("--scheduler", default=None, metavar="ADDR",
                   help="run on the Dask distributed cluster of this scheduler (tcp://HOST:PORT)")
    p.add_argument("--scheduler-timeout", type=float, default=10.0, metavar="S",
                   help="longest wait for the scheduler's answer and for a first worker (default 10 s)")
    p.add_argument("--workers", type=int, default=None, help="local processes (default: all cores)")
    p.add_argument("--gen", default=None, help="use flight code already generated in this directory")
    p.add_argument("--replay", type=int, default=None, metavar="SEED", help="fly the one case of this seed")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.set_defaults(func=cmd_campaign)


def _gen(args, camp, out):
    from pathlib import Path

    from sil.build import codegen

    if args.gen is not None:
        gen = Path(args.gen)
    else:
        gen = out / "gen" / camp.numeric
        codegen(Path(camp.design_path), gen, camp.numeric)
    return gen.resolve()


def cmd_campaign(args: argparse.Namespace) -> int:
    import time
    from pathlib import Path

    from . import cbatch, config, engine, store, summary
    from .config import CampaignError
    from .sim import Flight

    if args.workers is not None and args.workers < 1:
        raise CampaignError(f"--workers: expected a positive integer, got {args.workers}")
    camp = config.load(args.config, cases=args.cases)
    if not args.scheduler_timeout > 0:
        raise CampaignError(f"--scheduler-timeout: must be > 0 s, got {args.scheduler_timeout:g}")
    eng = (engine.DaskEngine(args.scheduler, timeout_s=args.scheduler_timeout) if args.scheduler
           else engine.LocalEngine(args.workers))   # a malformed address is refused before anything is built
    out = Path(args.out) if args.out else Path("build/campaign") / camp.name
    if out.exists() and not out.is_dir():
        raise CampaignError(f"--out {out}: exists and is not a folder")
    gen = _gen(args, camp, out)
    lib = cbatch.build(gen)
    if lib.manifest.get("numeric") != camp.numeric:
        raise CampaignError(f"{gen}/manifest.json: numeric back-end {lib.manifest.get('numeric')!r}, the campaign "
                            f"asks {camp.numeric!r}")
    flight = Flight(campaign=camp, gen=str(gen))
    if args.replay is not None:
        return _replay(flight, args.replay)

    st = store.Store(out, camp)
    rows = st.open()
    done = store.completed(rows, camp.controllers)
    todo = [i for i in range(camp.cases) if i not in done]
    tasks = engine.batches(todo, camp.batch_size)
    n_done = camp.cases - len(todo)
    print(f"crmgen campaign: {camp.name}: {camp.cases} cases x {len(camp.controllers)} controllers, "
          f"{len(todo)} to fly ({n_done} already in {st.csv}) on {eng.describe()}", flush=True)

    def on_plan(flown):
        print(f"crmgen campaign: {camp.name}: {len(flown)} tasks of up to {max(map(len, flown))} cases",
              flush=True)
    from tqdm import tqdm

    bar = tqdm(total=camp.cases, initial=n_done, unit="case", disable=args.no_progress, file=sys.stderr,
               dynamic_ncols=True)
    t0 = time.perf_counter()
    try:
        def on_rows(new):
            st.append(new)
            rows.extend(new)
            bar.update(len({r["case"] for r in new}))

        eng.run(flight, tasks, on_rows, on_plan)
    finally:
        bar.close()
    wall = time.perf_counter() - t0
    final = store.ordered(rows, camp.controllers, camp.cases)
    extra = [f"This run flew {len(todo)} cases in {wall:.1f} s wall on {eng.describe()}."]
    if camp.full_stack_sample:
        from . import fullstack

        extra += fullstack.run_sample(flight, final, out)
    s = summary.write(camp, final, out, extra)
    for c, d in s["controllers"].items():
        r = d["phi_rmse_deg_kept"]
        p50 = "-" if r["p50"] is None else f"{r['p50']:.2f}"
        p90 = "-" if r["p90"] is None else f"{r['p90']:.2f}"
        rate = "-" if d["loss_rate"] is None else f"{100 * d['loss_rate']:.1f} %"
        print(f"crmgen campaign: {c}: lost {d['lost']} of {d['flights']} flights ({rate}; {d['untrimmable']} cases "
              f"untrimmable, not flown); phi RMSE of kept flights p50 {p50} / p90 {p90} deg")
    if "paired" in s:
        p = s["paired"]
        print(f"crmgen campaign: lost by the baseline and kept by the adaptive code: "
              f"{len(p['lost_by_baseline_kept_by_adaptive'])}; the reverse: "
              f"{len(p['lost_by_adaptive_kept_by_baseline'])}")
    print(f"crmgen campaign: {wall:.1f} s wall; summary {out / 'summary.md'}; maps "
          f"{', '.join(s['maps']) or 'none (fewer than two dispersed knobs of a map)'}")
    return 0


def _replay(flight, seed: int) -> int:
    from .config import CampaignError
    from .sim import fly_single

    if not 0 <= seed < 2**64:
        raise CampaignError(f"--replay: a case seed is an integer in [0, 2^64), got {seed}")
    for r in fly_single(flight, -1, seed=seed):
        vals = ", ".join(f"{k} {r[k]:.6g}" for k in r if k not in ("case", "seed", "controller", "lost", "reason")
                         and isinstance(r[k], float))
        state = f"LOST at {r['t_end_s']:.3f} s ({r['reason']})" if r["lost"] else f"kept for {r['t_end_s']:.2f} s"
        print(f"crmgen campaign: seed {seed} {r['controller']}: {state}; {vals}")
    return 0
