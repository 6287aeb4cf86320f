"""Engines and the results store: local processes and a Dask cluster on 127.0.0.1 give the same per-case
results; an interrupted campaign resumes to the results of an uninterrupted one."""

from __future__ import annotations

import signal
import subprocess
import sys
import time

import pytest

from campaign_support import ROOT, flight, gen, same, small

from sil.campaign import config, engine, store


def _collect(eng, fl, tasks):
    rows = []
    eng.run(fl, tasks, rows.extend)
    return store.ordered(rows, fl.campaign.controllers, fl.campaign.cases)


@pytest.fixture(scope="module")
def fl(tmp_path_factory):
    return flight(tmp_path_factory.mktemp("eng") / "c.toml", cases=8, duration=2.0, batch=3)


@pytest.fixture(scope="module")
def local_rows(fl):
    tasks = engine.batches(range(8), fl.campaign.batch_size)
    return _collect(engine.LocalEngine(2), fl, tasks)


def test_local_processes_give_the_results_of_one_process(fl, local_rows):
    one = _collect(engine.LocalEngine(1), fl, engine.batches(range(8), 8))
    assert same(local_rows, one)
    assert len(local_rows) == 16


def test_dask_cluster_on_loopback_gives_the_same_per_case_results(fl, local_rows):
    from distributed import LocalCluster

    with LocalCluster(n_workers=2, threads_per_worker=1, processes=True, host="127.0.0.1",
                      dashboard_address=None) as cluster:
        assert cluster.scheduler_address.startswith("tcp://127.0.0.1:")
        # a different cut into tasks too: a case's result does not depend on its batch
        rows = _collect(engine.DaskEngine(cluster.scheduler_address), fl, engine.batches(range(8), 2))
    assert same(rows, local_rows)


def test_cli_scheduler_option_runs_the_campaign_on_dask(tmp_path, fl, local_rows):
    from distributed import LocalCluster

    from generator.cli import main as crmgen

    cfg = small(tmp_path / "c.toml", cases=8, duration=2.0, batch=3)
    with LocalCluster(n_workers=1, threads_per_worker=2, processes=True, host="127.0.0.1",
                      dashboard_address=None) as cluster:
        assert crmgen(["campaign", str(cfg), "--out", str(tmp_path / "o"), "--gen", str(gen()), "--no-progress",
                       "--scheduler", cluster.scheduler_address]) == 0
    camp = config.load(cfg)
    rows = store.ordered(store.Store(tmp_path / "o", camp).read(), camp.controllers, camp.cases)
    assert same(rows, local_rows)       # read back from the CSV: the store round-trips every float exactly


def test_unreachable_scheduler_is_a_one_line_error():
    from sil.campaign.config import CampaignError

    with pytest.raises(CampaignError, match=r"--scheduler tcp://127.0.0.1:9: cannot connect"):
        engine.DaskEngine("tcp://127.0.0.1:9", timeout_s=1.0).run(None, [[0]], lambda rows: None)
    with pytest.raises(CampaignError, match=r"--scheduler: expected tcp://HOST:PORT"):
        engine.DaskEngine("localhost")


def _cli(args, **kw):
    return subprocess.Popen([sys.executable, "-m", "generator.cli", "campaign", *map(str, args)], cwd=ROOT,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, **kw)


def _lines(path):
    return path.read_text().count("\n") if path.exists() else 0


def test_interrupted_campaign_resumes_to_the_uninterrupted_results(tmp_path):
    cfg = small(tmp_path / "c.toml", cases=60, duration=10.0, batch=1)
    g = gen()
    ref_out, out = tmp_path / "ref", tmp_path / "run"
    p = _cli([cfg, "--out", ref_out, "--gen", g, "--workers", "1", "--no-progress"])
    assert p.wait(timeout=600) == 0, p.stderr.read()

    p = _cli([cfg, "--out", out, "--gen", g, "--workers", "1", "--no-progress"])
    csv = out / "results.csv"
    t0 = time.monotonic()
    while _lines(csv) < 3 and p.poll() is None and time.monotonic() - t0 < 300:
        time.sleep(0.005)
    p.send_signal(signal.SIGINT)
    rc = p.wait(timeout=120)
    err = p.stderr.read()
    assert rc == 130, err
    assert "crmgen: interrupted" in err and "Traceback" not in err
    camp = config.load(cfg)
    partial = store.Store(out, camp).read()
    n_partial = len(store.completed(partial, camp.controllers))
    assert 1 <= n_partial < 60

    with open(csv, "a") as fh:            # a torn last line, as if the machine died mid-write
        fh.write("59,123,base")
    p = _cli([cfg, "--out", out, "--gen", g, "--workers", "2", "--no-progress"])
    stdout, err = p.communicate(timeout=600)
    assert p.returncode == 0, err
    assert f"{60 - n_partial} to fly ({n_partial} already in" in stdout
    a = store.ordered(store.Store(ref_out, camp).read(), camp.controllers, 60)
    b = store.ordered(store.Store(out, camp).read(), camp.controllers, 60)
    assert len(a) == 120 and same(a, b)
    assert (ref_out / "summary.md").read_text().split("This run flew")[0] == (out / "summary.md").read_text().split("This run flew")[0]


def test_results_of_another_campaign_are_not_mixed_in(tmp_path):
    from sil.campaign.config import CampaignError

    camp = config.load(small(tmp_path / "a.toml", seed=1))
    store.Store(tmp_path / "o", camp).open()
    other = config.load(small(tmp_path / "b.toml", seed=2))
    with pytest.raises(CampaignError, match="holds results of a different campaign"):
        store.Store(tmp_path / "o", other).open()
    # the case count is not part of the identity: more cases extend the same campaign
    more = config.load(small(tmp_path / "c.toml", seed=1, cases=20))
    assert store.Store(tmp_path / "o", more).open() == []


@pytest.mark.parametrize("kind", ["http", "silent", "garbage"])
def test_a_port_that_is_not_a_scheduler_is_told_as_such_at_once(kind):
    """A Dask scheduler speaks first (its handshake, on connecting); an HTTP server (the dashboard's port, any
    web server) waits for a request, or answers HTTP. Each is told for what it is, well before the timeout."""
    import socket
    import threading

    from sil.campaign.config import CampaignError

    srv = socket.socket()
    srv.bind(("127.0.0.1", 0))
    srv.listen(4)
    held = []

    def serve():
        while True:
            try:
                c, _ = srv.accept()
            except OSError:
                return
            held.append(c)
            if kind == "http":       # as a web server answers bytes that are no HTTP request
                c.recv(65536)
                c.sendall(b"HTTP/1.1 400 Bad Request\r\nContent-Length: 0\r\nConnection: close\r\n\r\n")
            elif kind == "garbage":
                c.sendall(b"\xff" * 64)

    th = threading.Thread(target=serve, daemon=True)
    th.start()
    addr = f"tcp://127.0.0.1:{srv.getsockname()[1]}"
    want = {"http": r"answered in HTTP: not a Dask scheduler \(a dashboard or web server\?",
            "silent": r"sent nothing on connecting: not a Dask scheduler \(a Dask scheduler speaks first",
            "garbage": r"not a Dask scheduler \(its first bytes are not Dask's handshake"}[kind]
    t0 = time.monotonic()
    try:
        with pytest.raises(CampaignError, match=want) as exc:
            engine.DaskEngine(addr, timeout_s=10.0).probe()
    finally:
        srv.close()
        for c in held:
            c.close()
    assert time.monotonic() - t0 < 5.0
    assert "\n" not in str(exc.value) and "EiB" not in str(exc.value)
