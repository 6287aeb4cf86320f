"""Engines: where the batches of a campaign run.

A campaign is cut into tasks of ``engine.batch_size`` consecutive case indices (those not yet in the results).
Each task is ``sim.fly_batch(flight, indices)`` and returns its rows; the engine hands them to ``on_rows`` as
tasks finish (any order: a case's result does not depend on its batch or on the order tasks run in).

- ``LocalEngine``: a multiprocessing pool on all cores (``os.cpu_count()``), or ``workers``.
- Both cut small campaigns finer than ``batch_size`` (:func:`recut`): at least four tasks per worker.
- ``DaskEngine``: a Dask distributed cluster at ``tcp://HOST:PORT`` (``--scheduler``). A worker needs only
  this package installed: the client ships what a task reads besides it (the generated flight code, the
  scenario file and the batch library the client built) once to every worker, which writes them into its
  local directory and flies from there (a worker whose package renders a different batch step builds its
  own library from the shipped code).
"""

from __future__ import annotations

import asyncio
import dataclasses
import hashlib
import os
import signal
import tempfile
from pathlib import Path
from typing import Callable, Iterable

from .config import CampaignError
from .sim import Flight, fly_batch


def batches(indices: Iterable[int], size: int) -> list[list[int]]:
    idx = sorted(indices)
    return [idx[i:i + size] for i in range(0, len(idx), size)]


def _ignore_sigint() -> None:
    # Ctrl-C goes to the whole process group: the parent handles it and terminates the pool.
    signal.signal(signal.SIGINT, signal.SIG_IGN)


def _task(args):
    flight, idx = args
    return fly_batch(flight, idx)


class LocalEngine:
    name = "local"

    def __init__(self, workers: int | None = None):
        self.workers = workers or os.cpu_count() or 1

    def describe(self) -> str:
        return f"local processes ({self.workers})"

    def run(self, flight: Flight, tasks: list[list[int]], on_rows: Callable[[list[dict]], None],
            on_plan: Callable[[list[list[int]]], None] | None = None) -> None:
        """Fly ``tasks`` (cut again for the workers, :func:`recut`), ``on_rows`` with each task's rows as it
        ends; ``on_plan`` with the tasks as they are flown, before the first."""
        if not tasks:
            return
        if self.workers == 1 or len(tasks) == 1:
            _plan(on_plan, tasks)
            for idx in tasks:
                on_rows(fly_batch(flight, idx))
            return
        tasks = recut(tasks, self.workers)
        _plan(on_plan, tasks)
        import multiprocessing as mp

        ctx = mp.get_context("fork")
        pool = ctx.Pool(min(self.workers, len(tasks)), initializer=_ignore_sigint)
        try:
            for rows in pool.imap_unordered(_task, [(flight, idx) for idx in tasks]):
                on_rows(rows)
            pool.close()
        except BaseException:
            pool.terminate()
            raise
        finally:
            pool.join()


class DaskEngine:
    name = "dask"

    def __init__(self, address: str, timeout_s: float = 10.0):
        scheme, _, rest = address.partition("://")
        host, _, port = rest.rpartition(":")
        if scheme not in ("tcp", "tls") or not host or not port.isdigit() or not 0 < int(port) < 65536:
            raise CampaignError(f"--scheduler: expected tcp://HOST:PORT with PORT 1 to 65535, got {address!r}")
        self.address = address
        self.timeout_s = timeout_s

    def describe(self) -> str:
        return f"Dask scheduler {self.address}"

    def probe(self) -> dict:
        """The scheduler's identity (its ``identity`` handler), asked over Dask's own comm with every wait
        bounded by ``timeout_s``: Client(timeout=...) bounds the TCP connect only, and waits for ever on a
        port that accepts but never answers Dask's handshake."""
        from distributed.comm import connect

        async def ask():
            comm = await asyncio.wait_for(connect(self.address, timeout=self.timeout_s), self.timeout_s)
            try:
                await asyncio.wait_for(comm.write({"op": "identity", "reply": True}), self.timeout_s)
                return await asyncio.wait_for(comm.read(), self.timeout_s)
            finally:
                comm.abort()

        where = f"--scheduler {self.address}"
        # A plain TCP connect first: a refused or unreachable port is told at once and as such (Dask's own
        # connect retries a refused port until its timeout, which would then race the bound below).
        import socket

        host, _, port = self.address.partition("://")[2].rpartition(":")
        try:
            sock = socket.create_connection((host, int(port)), timeout=self.timeout_s)
        except OSError as exc:
            raise CampaignError(f"{where}: cannot connect ({exc})") from None
        with sock:
            first_bytes(sock, min(self.timeout_s, FIRST_BYTES_S), where)
        try:
            info = asyncio.run(ask())
        except (asyncio.TimeoutError, TimeoutError):
            raise CampaignError(f"{where}: no Dask scheduler answered within {self.timeout_s:g} s") from None
        except OSError as exc:
            raise CampaignError(f"{where}: cannot connect ({exc})") from None
        except Exception as exc:   # a server that answers, but not in Dask's protocol
            raise CampaignError(f"{where}: not a Dask scheduler ({type(exc).__name__}: {exc})") from None
        if not isinstance(info, dict) or info.get("type") != "Scheduler":
            raise CampaignError(f"{where}: not a Dask scheduler (it answered {str(info)[:60]!r})")
        return info

    def run(self, flight: Flight, tasks: list[list[int]], on_rows: Callable[[list[dict]], None],
            on_plan: Callable[[list[list[int]]], None] | None = None) -> None:
        """As LocalEngine.run, cut for the worker threads the scheduler has when the run starts."""
        if not tasks:
            return
        self.probe()
        from distributed import Client, as_completed

        try:
            client = Client(self.address, timeout=self.timeout_s)
        except (OSError, TimeoutError) as exc:
            raise CampaignError(f"--scheduler {self.address}: cannot connect ({exc})") from None
        futures = []
        try:
            try:
                client.wait_for_workers(1, timeout=self.timeout_s)
            except TimeoutError:
                raise CampaignError(f"--scheduler {self.address}: no worker joined within {self.timeout_s:g} s "
                                    f"(start one with `dask worker {self.address}`)") from None
            shipped = client.scatter(payload(flight), broadcast=True, hash=False)
            workers = client.scheduler_info()["workers"]
            threads = sum(w.get("nthreads", 1) for w in workers.values())
            tasks = recut(tasks, threads)
            _plan(on_plan, tasks)
            # The first task of every worker thread goes to that worker (a loose restriction: another takes it
            # if the worker leaves), so that every worker flies from the start, a cold one too, instead of a warm
            # worker taking the whole campaign while a cold one still imports; the rest go to whoever is free.
            first = [a for a in sorted(workers) for _ in range(max(1, workers[a].get("nthreads", 1)))]
            futures = [client.submit(fly_shipped, shipped, flight.campaign, idx,
                                     key=f"campaign-{flight.campaign.name}-{idx[0]}-{idx[-1]}-{os.getpid()}",
                                     pure=False,
                                     **({"workers": [first[i]], "allow_other_workers": True} if i < len(first)
                                        else {}))
                       for i, idx in enumerate(tasks)]
            import concurrent.futures

            from distributed import KilledWorker

            done = 0
            for fut in as_completed(futures):
                try:
                    rows = fut.result()
                except (concurrent.futures.CancelledError, KilledWorker) as exc:
                    # the scheduler gave the task up: every worker left (FutureCancelledError), or the task
                    # killed the workers it ran on (KilledWorker)
                    raise CampaignError(
                        f"--scheduler {self.address}: the cluster lost the campaign's tasks "
                        f"({type(exc).__name__}: {str(exc)[:80]}; did every worker leave?): {done} of "
                        f"{len(tasks)} tasks flown, their results kept; the same command flies the rest") from None
                on_rows(rows)
                done += 1
                workers = _workers_changed(client, workers)
        except BaseException:
            if futures:
                client.cancel(futures)
            raise
        finally:
            client.close()


#: How long a server may stay silent on connecting before it is told not to be a Dask scheduler (which sends
#: its handshake at once), and how long an HTTP server then has to answer a request.
FIRST_BYTES_S = 2.0
#: A Dask handshake's first 8 bytes: the little-endian byte count of the frames that follow, small.
HANDSHAKE_MAX_BYTES = 1 << 20


def first_bytes(sock, wait_s: float, where: str) -> None:
    """What a server sends on connecting, checked to be the start of Dask's handshake (a uint64 byte count):
    a server that sends nothing (the dashboard, a web server: they wait for a request) is asked for an HTTP
    page, so that an HTTP server is told as one; CampaignError otherwise. Bounded by ``wait_s`` twice."""
    import struct

    def recv() -> bytes:
        sock.settimeout(wait_s)
        got = b""
        try:
            while len(got) < 8:
                chunk = sock.recv(8 - len(got))
                if not chunk:
                    break
                got += chunk
        except (TimeoutError, OSError):
            pass
        return got

    got = recv()
    if not got:
        try:
            sock.sendall(b"GET / HTTP/1.0\r\n\r\n")
        except OSError:
            pass
        got = recv()
        if not got.startswith(b"HTTP/"):
            raise CampaignError(f"{where}: sent nothing on connecting: not a Dask scheduler (a Dask scheduler "
                                f"speaks first, at once)")
    if got.startswith(b"HTTP/"):
        raise CampaignError(f"{where}: answered in HTTP: not a Dask scheduler (a dashboard or web server? a "
                            f"scheduler listens on a port of its own, 8786 by default)")
    if len(got) < 8 or struct.unpack("<Q", got)[0] > HANDSHAKE_MAX_BYTES:
        raise CampaignError(f"{where}: not a Dask scheduler (its first bytes are not Dask's handshake: "
                            f"{got[:16]!r})")


def _workers_changed(client, before: dict) -> dict:
    """The scheduler's workers now; each that left or joined since ``before`` told on stderr (a worker that
    dies and is replaced: its tasks are flown again by the others)."""
    import sys

    try:
        now = client.scheduler_info()["workers"]
    except Exception:   # the scheduler's answer is for the message only
        return before
    for a in sorted(set(before) - set(now)):
        print(f"crmgen campaign: worker {a} left the cluster; its tasks go to the others", file=sys.stderr,
              flush=True)
    for a in sorted(set(now) - set(before)):
        print(f"crmgen campaign: worker {a} joined the cluster", file=sys.stderr, flush=True)
    return now


def _plan(on_plan, tasks: list[list[int]]) -> None:
    if on_plan is not None:
        on_plan(tasks)


TASKS_PER_THREAD = 4


def recut(tasks: list[list[int]], threads: int) -> list[list[int]]:
    """The cases of ``tasks`` cut again for ``threads`` workers (local processes or Dask worker threads): at
    least TASKS_PER_THREAD tasks per worker (never larger than the tasks given), so that a slow or late
    worker (a Dask worker's first task also imports the package and writes the shipped files) takes fewer
    and the last tasks end together. A task costs about 0.1 ms locally and 2 ms on Dask, a case about 40 ms
    of CPU (bench/bench_dask.py); batches of 5 cases cost about 10 % more CPU per case than batches of 40."""
    cases = sorted(i for t in tasks for i in t)
    if not cases:
        return []
    size = max(1, min(max(map(len, tasks)), len(cases) // (TASKS_PER_THREAD * max(1, threads))))
    return batches(cases, size)


# ---- what a worker needs besides the package --------------------------------------------------------------

def payload(flight: Flight) -> dict:
    """Everything a task reads besides this package, as bytes: the generated flight code (``flight.gen``:
    its manifest, C sources and headers), the campaign's scenario file, and the batch library built from
    them (which the worker uses when its own package renders the same batch step: the same content hash)."""
    from . import cbatch

    gen = Path(flight.gen)
    lib = cbatch.build(gen)
    scen = Path(flight.campaign.scenario_path)
    files = {p.name: p.read_bytes() for p in sorted(gen.iterdir())
             if p.is_file() and (p.suffix in (".c", ".h") or p.name == "manifest.json")}
    h = hashlib.sha256()
    for name, data in [*files.items(), (scen.name, scen.read_bytes()), (lib.path.parent.name, b"")]:
        h.update(name.encode() + b"\0" + hashlib.sha256(data).digest())
    return {"key": h.hexdigest()[:24], "gen_name": gen.name, "gen": files, "scenario_name": scen.name,
            "scenario": scen.read_bytes(), "lib_dir": lib.path.parent.name, "lib": lib.path.read_bytes()}


_MATERIALISED: dict[str, Path] = {}


def materialise(shipped: dict, where: Path | None = None) -> Path:
    """Write a :func:`payload` into ``where`` (a Dask worker's local directory; else the temporary one) once
    per process, atomically (a folder renamed into place); returns the folder that holds it."""
    key = shipped["key"]
    if key in _MATERIALISED:
        return _MATERIALISED[key]
    if where is None:
        try:
            from distributed import get_worker

            where = Path(get_worker().local_directory)
        except (ImportError, ValueError):
            where = Path(tempfile.gettempdir())
    root = where / f"crmgen-task-{key}"
    if not root.exists():
        tmp = Path(tempfile.mkdtemp(prefix=".crmgen-task-", dir=where))
        gen = tmp / shipped["gen_name"]
        gen.mkdir()
        for name, data in shipped["gen"].items():
            (gen / name).write_bytes(data)
        (tmp / shipped["scenario_name"]).write_bytes(shipped["scenario"])
        (tmp / shipped["lib_dir"]).mkdir()
        (tmp / shipped["lib_dir"] / "libcbatch.so").write_bytes(shipped["lib"])
        try:
            os.rename(tmp, root)
        except OSError:   # another process of this worker's machine put it there first
            import shutil

            shutil.rmtree(tmp, ignore_errors=True)
    _MATERIALISED[key] = root
    return root


def fly_shipped(shipped: dict, campaign, indices: list[int]) -> list[dict]:
    """A Dask task: :func:`sil.campaign.sim.fly_batch` on the worker's copy of what the client shipped."""
    root = materialise(shipped)
    camp = dataclasses.replace(campaign, scenario_path=str(root / shipped["scenario_name"]))
    return fly_batch(Flight(campaign=camp, gen=str(root / shipped["gen_name"])), indices)


def dask_setup(worker) -> None:
    """Warm a Dask worker started with ``--preload sil.campaign.engine`` before its first task: the modules a
    task imports (scipy's root finder for the trims, cffi for the batch library) and the plant's compiled
    kernel, so that the first campaign on a fresh cluster does not pay them inside its tasks."""
    from sil.plant import kernel, trim  # noqa: F401

    from . import cbatch, dispersions  # noqa: F401

    kernel.load()
