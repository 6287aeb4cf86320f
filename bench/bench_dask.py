"""A campaign on a Dask cluster against local processes, side by side in one run: target within 1.2x.

Starts a Dask scheduler and N = 2 workers (one thread each, as `dask scheduler` / `dask worker` by hand, from a
temporary folder, on 127.0.0.1 ports the system picks), and flies the same 40 cases of the example campaign
(campaigns/ghv_roll45.toml, batch mode only) once on the cluster and once on N local processes, with the same
cut into tasks. Prints both wall times and their ratio, and the per-task overhead of each engine (a task that
does nothing, 200 of them), which is what batching the cases has to amortise. The cluster run is cold: the
workers get the flight code and the batch library shipped and import the package on their first task, as in
a user's first campaign on a fresh cluster.
BENCH_DASK_CASES=N flies N cases instead.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
CONFIG = ROOT / "campaigns" / "ghv_roll45.toml"
TARGET = 1.2
WORKERS = 2
CASES = 40
NOOP_TASKS = 200
PRELOAD = "sil.campaign.engine"   # what the README suggests: the worker imports the package when it starts


def _noop(i):
    return i


def _cluster(where: Path, preload: bool):
    dask = str(Path(sys.executable).parent / "dask")
    env = {k: v for k, v in os.environ.items() if k != "PYTHONPATH"}
    sfile = where / "scheduler.json"
    log = open(where / "cluster.log", "w")
    procs = [subprocess.Popen([dask, "scheduler", "--host", "127.0.0.1", "--port", "0", "--no-dashboard",
                               "--scheduler-file", str(sfile)], cwd=where, env=env, stdout=log, stderr=log)]
    deadline = time.monotonic() + 60
    while not sfile.exists() or not sfile.read_text().strip():
        if time.monotonic() > deadline:
            raise RuntimeError(f"dask scheduler did not start (see {where / 'cluster.log'})")
        time.sleep(0.2)
    time.sleep(0.2)
    for i in range(WORKERS):
        procs.append(subprocess.Popen([dask, "worker", "--scheduler-file", str(sfile), "--nthreads", "1",
                                       "--no-nanny", "--no-dashboard", "--host", "127.0.0.1", "--local-directory",
                                       str(where / f"w{i}"), *(["--preload", PRELOAD] if preload else [])],
                                      cwd=where, env=env, stdout=log, stderr=log))
    return procs, json.loads(sfile.read_text())["address"]


def main() -> int:
    from distributed import Client

    from sil.build import codegen
    from sil.campaign import cbatch, config, engine
    from sil.campaign.sim import Flight

    n = int(os.environ.get("BENCH_DASK_CASES", CASES))
    (ROOT / "build" / "campaign").mkdir(parents=True, exist_ok=True)
    cfg = ROOT / "build" / "campaign" / "bench_dask_ghv_roll45.toml"
    text = CONFIG.read_text().replace('"../', f'"{CONFIG.parent}/../')
    cfg.write_text(text.replace("full_stack_sample = 2", "full_stack_sample = 0"))
    camp = config.load(cfg, cases=n)
    gen = ROOT / "build" / "campaign" / "bench-gen" / camp.numeric
    codegen(Path(camp.design_path), gen, camp.numeric)
    cbatch.build(gen)
    flight = Flight(camp, str(gen.resolve()))
    tasks = engine.batches(range(n), camp.batch_size)
    cut = engine.recut(tasks, WORKERS)
    print(f"campaign {camp.name}: {n} cases x {len(camp.controllers)} controllers of {camp.duration_s:g} s, "
          f"{len(cut)} tasks of up to {max(map(len, cut))} cases; {WORKERS} Dask workers (1 thread) against "
          f"{WORKERS} local processes, each engine cutting the cases as it does for a campaign")
    ok = True
    for preload in (False, True):
        ok &= _compare(flight, tasks, camp, preload)
    return 0 if ok else 1


def _compare(flight, tasks, camp, preload: bool) -> bool:
    from distributed import Client

    from sil.campaign import engine

    print(f"workers {'with --preload ' + PRELOAD if preload else 'without --preload'} "
          f"(load average {os.getloadavg()[0]:.1f}):")
    with tempfile.TemporaryDirectory(prefix="bench-dask-") as tmp:
        procs, address = _cluster(Path(tmp), preload)
        try:
            with Client(address, timeout=30) as c:
                c.wait_for_workers(WORKERS, timeout=60)
            rows_l, rows_d = [], []
            t0 = time.perf_counter()
            engine.LocalEngine(WORKERS).run(flight, tasks, rows_l.extend)
            wall_l = time.perf_counter() - t0
            t0 = time.perf_counter()
            engine.DaskEngine(address).run(flight, tasks, rows_d.extend)
            wall_d = time.perf_counter() - t0
            t0 = time.perf_counter()
            engine.DaskEngine(address).run(flight, tasks, [].extend)
            wall_w = time.perf_counter() - t0
            key = lambda r: (r["case"], r["controller"])
            same = [sorted(map(str, sorted(r.items()))) for r in sorted(rows_l, key=key)] == \
                   [sorted(map(str, sorted(r.items()))) for r in sorted(rows_d, key=key)]
            # per-task overhead: tasks that do nothing
            import multiprocessing as mp

            with mp.get_context("fork").Pool(WORKERS) as pool:
                t0 = time.perf_counter()
                list(pool.imap_unordered(_noop, range(NOOP_TASKS)))
                noop_l = (time.perf_counter() - t0) / NOOP_TASKS
            with Client(address, timeout=30) as c:
                t0 = time.perf_counter()
                c.gather(c.map(engine.batches, [[i] for i in range(NOOP_TASKS)], [1] * NOOP_TASKS, pure=False))
                noop_d = (time.perf_counter() - t0) / NOOP_TASKS
        finally:
            for p in procs[::-1]:
                p.terminate()
                p.wait(timeout=30)
    ratio = wall_d / wall_l
    print(f"  local processes: {wall_l:.2f} s wall; Dask cluster (cold): {wall_d:.2f} s wall; ratio {ratio:.2f}, "
          f"target <= {TARGET:g}{'' if ratio <= TARGET else '  MISSED'}; per-case results identical: {same}")
    print(f"  the same campaign again on the now warm cluster: {wall_w:.2f} s wall, ratio {wall_w / wall_l:.2f}")
    print(f"  per-task overhead (a task that does nothing, {NOOP_TASKS} of them): local pool {1e3 * noop_l:.2f} ms, "
          f"Dask {1e3 * noop_d:.2f} ms; a task of this campaign takes about "
          f"{wall_l * WORKERS / max(1, len(engine.recut(tasks, WORKERS))):.2f} s locally")
    return same


if __name__ == "__main__":
    sys.exit(main())
