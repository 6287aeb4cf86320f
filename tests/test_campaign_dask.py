"""A Dask cluster as a user starts it: `dask scheduler` and two `dask worker` processes, from a folder other
than the checkout, on 127.0.0.1 ports the system picks. The campaign gives the per-case results of local
processes, and the workers fly from what the client shipped them, not from the client's folders. Every way of
pointing --scheduler at something that is not a usable cluster is a one-line error."""

from __future__ import annotations

import json
import os
import socket
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest

from campaign_support import gen, same, small

from sil.campaign import config, engine, store
from sil.campaign.config import CampaignError

BIN = Path(sys.executable).parent


def _dask(args, cwd: Path, log: Path, extra_env: dict | None = None):
    env = {k: v for k, v in os.environ.items() if k != "PYTHONPATH"}   # the installed package only
    env.update(extra_env or {})
    return subprocess.Popen([str(BIN / "dask"), *args], cwd=cwd, env=env, stdout=open(log, "w"),
                            stderr=subprocess.STDOUT)


def _stop(procs):
    for p in procs:
        if p.poll() is None:
            p.terminate()
    for p in procs:
        try:
            p.wait(timeout=20)
        except subprocess.TimeoutExpired:
            p.kill()
            p.wait()


def _scheduler(where: Path):
    """A scheduler on a port the system picks (--port 0), its address read from its scheduler file."""
    where.mkdir(parents=True, exist_ok=True)
    sfile = where / "scheduler.json"
    # No work stealing: a task given to the cold worker (no --preload: its first task imports the flight stack)
    # stays there instead of moving to the warm one under load, so both workers fly from their own copy.
    p = _dask(["scheduler", "--host", "127.0.0.1", "--port", "0", "--no-dashboard", "--scheduler-file", str(sfile)],
              where, where / "scheduler.log", {"DASK_DISTRIBUTED__SCHEDULER__WORK_STEALING": "False"})
    deadline = time.monotonic() + 60
    while not sfile.exists() or not sfile.read_text().strip():
        if p.poll() is not None or time.monotonic() > deadline:
            _stop([p])
            pytest.fail(f"dask scheduler did not start: {(where / 'scheduler.log').read_text()[-2000:]}")
        time.sleep(0.2)
    time.sleep(0.2)   # the file is written in one go, but let it be complete
    return p, json.loads(sfile.read_text())["address"], sfile


@pytest.fixture(scope="module")
def cluster(tmp_path_factory):
    outside = tmp_path_factory.mktemp("cluster")          # not the checkout, not the campaign's folders
    sched, address, sfile = _scheduler(outside / "scheduler")
    procs = [sched]
    locals_ = []
    try:
        for i in range(2):
            d = outside / f"worker{i}"
            d.mkdir()
            locals_.append(d / "local")
            # one worker as the README starts them (--preload: warmed by engine.dask_setup), one without
            preload = ["--preload", "sil.campaign.engine"] if i == 0 else []
            procs.append(_dask(["worker", "--scheduler-file", str(sfile), "--nthreads", "1", "--no-nanny",
                                "--no-dashboard", "--host", "127.0.0.1", "--local-directory", str(d / "local"),
                                *preload], d, d / "worker.log"))
        from distributed import Client

        with Client(address, timeout=30) as c:
            c.wait_for_workers(2, timeout=60)
            # registered is not yet answering: each worker runs a no-op (the preloaded one once its warm-up is
            # over), so that the campaign below finds both ready and gives each of them tasks
            assert len(c.run(int, 0)) == 2
        yield address, locals_
    finally:
        _stop(procs[1:])
        _stop(procs[:1])


def _campaign(cfg, out, *extra):
    return subprocess.run([sys.executable, "-m", "generator.cli", "campaign", str(cfg), "--gen", str(gen()),
                           "--out", str(out), "--no-progress", *extra], capture_output=True, text=True)


def test_a_hand_started_cluster_gives_the_per_case_results_of_local_processes(cluster, tmp_path):
    address, worker_dirs = cluster
    cfg = small(tmp_path / "c.toml", cases=10, duration=2.0, batch=3)
    p = _campaign(cfg, tmp_path / "dask", "--scheduler", address)
    assert p.returncode == 0, p.stderr
    q = _campaign(cfg, tmp_path / "local", "--workers", "2")
    assert q.returncode == 0, q.stderr
    camp = config.load(cfg)
    rows_d, rows_l = (store.ordered(store.Store(tmp_path / o, camp).read(), camp.controllers, camp.cases)
                      for o in ("dask", "local"))
    assert len(rows_d) == 20 and same(rows_d, rows_l)
    # each worker flew from its own copy of what the client shipped: flight code, scenario, batch library
    for d in worker_dirs:
        copies = list(d.rglob("crmgen-task-*"))   # under the worker's own scratch folder
        assert len(copies) == 1, d
        c = copies[0]
        assert (c / gen().name / "manifest.json").read_bytes() == (gen() / "manifest.json").read_bytes()
        assert list(c.glob("cbatch-*/libcbatch.so")) and (c / "c_uncertain_adaptive.toml").exists()


def test_a_scheduler_address_without_a_port_number_is_a_one_line_error(tmp_path):
    cfg = small(tmp_path / "c.toml")
    p = _campaign(cfg, tmp_path / "o", "--scheduler", "tcp://127.0.0.1:notaport")
    assert p.returncode == 2 and p.stderr.count("\n") == 1 and "notaport" in p.stderr, p.stderr
    assert not (tmp_path / "o").exists()


def test_a_scheduler_without_workers_is_a_one_line_error_after_the_timeout(tmp_path):
    sched, address, _ = _scheduler(tmp_path / "lonely")
    try:
        cfg = small(tmp_path / "c.toml")
        t0 = time.monotonic()
        p = _campaign(cfg, tmp_path / "o", "--scheduler", address, "--scheduler-timeout", "2")
        took = time.monotonic() - t0
    finally:
        _stop([sched])
    assert p.returncode == 2 and p.stderr.count("\n") == 1 and "no worker" in p.stderr, p.stderr
    assert "Traceback" not in p.stderr and took < 60


def test_a_port_that_answers_but_is_not_a_dask_scheduler_is_a_one_line_error_not_a_hang(tmp_path):
    """Two servers that are not Dask: one accepts and says nothing, one answers like a web server."""
    def serve(srv, reply):
        while True:
            try:
                c, _ = srv.accept()
            except OSError:
                return
            c.recv(65536)
            if reply:
                c.sendall(b"HTTP/1.1 400 Bad Request\r\nContent-Length: 0\r\n\r\n" * 4)
            threading.Timer(30, c.close).start()

    for reply in (False, True):
        srv = socket.socket()
        srv.bind(("127.0.0.1", 0))
        srv.listen(4)
        threading.Thread(target=serve, args=(srv, reply), daemon=True).start()
        cfg = small(tmp_path / "c.toml")
        try:
            p = _campaign(cfg, tmp_path / f"o{reply}", "--scheduler", f"tcp://127.0.0.1:{srv.getsockname()[1]}",
                          "--scheduler-timeout", "2")
        finally:
            srv.close()
        assert p.returncode == 2 and p.stderr.count("\n") == 1, p.stderr
        assert ("sent nothing on connecting: not a Dask scheduler" in p.stderr) if not reply else (
            "answered in HTTP: not a Dask scheduler" in p.stderr), p.stderr


def test_the_engine_refuses_malformed_scheduler_addresses():
    for bad in ("127.0.0.1:8786", "tcp://127.0.0.1", "tcp://:8786", "tcp://127.0.0.1:0", "tcp://h:99999"):
        with pytest.raises(CampaignError):
            engine.DaskEngine(bad)


def test_a_small_campaign_is_cut_into_at_least_four_tasks_per_worker_and_no_case_is_lost():
    tasks = engine.batches([i for i in range(40) if i % 7], 25)          # resumed: some cases already done
    for threads in (1, 2, 3, 16):
        cut = engine.recut(tasks, threads)
        assert sorted(i for t in cut for i in t) == sorted(i for t in tasks for i in t)
        assert max(map(len, cut)) <= 25 and len(cut) >= min(4 * threads, 34)
    big = engine.batches(range(1000), 25)
    assert engine.recut(big, 2) == big                                  # a large campaign keeps its batches
    assert engine.recut([], 2) == []


def test_a_worker_that_leaves_is_told_and_losing_every_worker_is_a_one_line_error(tmp_path):
    """Two workers: one killed mid-campaign is told on stderr and the other flies on; the second killed too,
    the campaign ends with a one-line error that says what is kept and how to go on, no traceback; the store
    holds what was flown."""
    sched, address, sfile = _scheduler(tmp_path / "scheduler")
    workers = []
    try:
        for i in range(2):
            d = tmp_path / f"worker{i}"
            d.mkdir()
            workers.append(_dask(["worker", "--scheduler-file", str(sfile), "--nthreads", "1", "--no-nanny",
                                  "--no-dashboard", "--host", "127.0.0.1", "--local-directory", str(d / "local")],
                                 d, d / "worker.log"))
        from distributed import Client

        with Client(address, timeout=30) as c:
            c.wait_for_workers(2, timeout=60)
            assert len(c.run(int, 0)) == 2
        cfg = small(tmp_path / "c.toml", cases=60, duration=10.0, batch=1)
        out = tmp_path / "o"
        p = subprocess.Popen([sys.executable, "-m", "generator.cli", "campaign", str(cfg), "--gen", str(gen()),
                              "--out", str(out), "--no-progress", "--scheduler", address],
                             stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        csv = out / "results.csv"

        def wait_rows(n):
            t0 = time.monotonic()
            while (not csv.exists() or csv.read_text().count("\n") < n) and time.monotonic() - t0 < 120:
                assert p.poll() is None, p.communicate()
                time.sleep(0.05)

        wait_rows(5)
        workers[0].kill()
        workers[0].wait()
        n_then = csv.read_text().count("\n")
        wait_rows(n_then + 6)       # the other flies on
        workers[1].kill()
        workers[1].wait()
        stdout, err = p.communicate(timeout=120)
    finally:
        _stop(workers)
        _stop([sched])
    assert p.returncode == 2, err
    assert "Traceback" not in err, err
    lines = err.strip().splitlines()
    assert any("left the cluster; its tasks go to the others" in ln for ln in lines), err
    assert "lost the campaign's tasks" in lines[-1] and "the same command flies the rest" in lines[-1], err
    camp = config.load(cfg)
    kept = store.completed(store.Store(out, camp).read(), camp.controllers)
    n_told = int(lines[-1].split("): ")[1].split(" of ")[0])
    # some tasks flown and kept, not all (rows are per controller: how many tasks are whole when the last worker
    # goes depends on timing), and the line tells exactly those kept
    assert 1 <= len(kept) < 60 and n_told == len(kept), (len(kept), lines[-1])
