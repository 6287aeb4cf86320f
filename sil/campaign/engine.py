"""Engines: where the batches of a campaign run.

A campaign is cut into tasks of ``engine.batch_size`` consecutive case indices (those not yet in the results).
Each task is ``sim.fly_batch(flight, indices)`` and returns its rows; the engine hands them to ``on_rows`` as
tasks finish (any order: a case's result does not depend on its batch or on the order tasks run in).

- ``LocalEngine``: a multiprocessing pool on all cores (``os.cpu_count()``), or ``workers``.
- ``DaskEngine``: a Dask distributed cluster at ``tcp://HOST:PORT`` (``--scheduler``). The workers import
  this package and read the generated flight code from the path the client gives, so they share the
  client's filesystem (a checkout at the same path); each builds the batch library on first use.
"""

from __future__ import annotations

import os
import signal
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

    def run(self, flight: Flight, tasks: list[list[int]], on_rows: Callable[[list[dict]], None]) -> None:
        if not tasks:
            return
        if self.workers == 1 or len(tasks) == 1:
            for idx in tasks:
                on_rows(fly_batch(flight, idx))
            return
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
        if not address.startswith(("tcp://", "tls://", "inproc://")) or ":" not in address.split("://", 1)[1]:
            raise CampaignError(f"--scheduler: expected tcp://HOST:PORT, got {address!r}")
        self.address = address
        self.timeout_s = timeout_s

    def describe(self) -> str:
        return f"Dask scheduler {self.address}"

    def run(self, flight: Flight, tasks: list[list[int]], on_rows: Callable[[list[dict]], None]) -> None:
        if not tasks:
            return
        from distributed import Client, as_completed

        try:
            client = Client(self.address, timeout=self.timeout_s)
        except (OSError, TimeoutError) as exc:
            raise CampaignError(f"--scheduler {self.address}: cannot connect ({exc})") from None
        futures = []
        try:
            remote_flight = client.scatter(flight, broadcast=True)
            futures = [client.submit(fly_batch, remote_flight, idx, key=f"campaign-{flight.campaign.name}-{idx[0]}-"
                                                                          f"{idx[-1]}-{os.getpid()}", pure=False)
                       for idx in tasks]
            for fut in as_completed(futures):
                on_rows(fut.result())
        except BaseException:
            if futures:
                client.cancel(futures)
            raise
        finally:
            client.close()
