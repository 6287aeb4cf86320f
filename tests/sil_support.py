"""Shared set-up of the SIL tests: the flight code of the SIL's design, generated from its committed record once
per test process and built once."""

from __future__ import annotations

import functools
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
DESIGN = ROOT / "vehicles" / "ghv_m6_80kft_linearized.toml"
SCENARIOS = ROOT / "scenarios"
# Inside build/: a later run skips the compile when nothing changed (sil.build's stamp).
OUT = ROOT / "build" / "sil-test"


@functools.lru_cache(maxsize=None)
def generated(design: Path, gen: Path, numeric: str) -> Path:
    """What ``crmgen codegen design -o gen --numeric numeric`` writes for a committed design, generated in this
    process from its committed record, once per test process (the same folder, byte for byte, as the command's:
    tests/test_record.py; the record's agreement with a fresh synthesis: the same file)."""
    from codegen_harness import generate_committed, write

    write(generate_committed(str(Path(design).relative_to(ROOT)), numeric), gen)
    return gen


def built(numeric: str = "float32"):
    from sil import build

    gen = generated(DESIGN, OUT / "gen" / numeric, numeric)
    return build.build(gen, OUT / "fcu" / numeric)


# Fixtures of the ground-link tests (imported by them): the float32 SIL build and its MAVLink dialect.
@pytest.fixture(scope="module")
def b():
    return built()


@pytest.fixture(scope="module")
def d(b):
    from sil.ground import load_dialect

    return load_dialect(b.pymav)


# MAVProxy from PyPI, run as `mavproxy.py` in a fresh interpreter, the dialect module of a folder that
# `crmgen mavlink-dialect --out` wrote (argv[1]) registered first
MAVPROXY_LAUNCH = ("import runpy, sys; from sil.ground import load_dialect; load_dialect(sys.argv.pop(1)); "
                   "sys.argv[0] = 'mavproxy.py'; runpy.run_module('MAVProxy.mavproxy', run_name='__main__')")


def free_udp_port() -> int:
    import socket

    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    s.bind(("127.0.0.1", 0))
    port = s.getsockname()[1]
    s.close()
    return port


def fly_with_station(b, out, mode, duration_s, on_datagram, quiet_s=3.0, signing_key=None):
    """Scenario (c) flown at real time with an outside station on a thread: ``on_datagram(data, addr, sock)``
    for every datagram the FCU sends it, until the link has been quiet for ``quiet_s``. ``signing_key``: the
    run's (sil.runner.run). The run's outputs are written (report.write); returns the run."""
    import socket
    import threading

    from sil import report, runner, scenario

    gcs = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    gcs.bind(("127.0.0.1", 0))
    gcs.settimeout(quiet_s)

    def station():
        try:
            while True:
                data, addr = gcs.recvfrom(65535)
                on_datagram(data, addr, gcs)
        except (TimeoutError, OSError):
            pass

    th = threading.Thread(target=station)
    th.start()
    sc = scenario.load(SCENARIOS / "c_uncertain_adaptive.toml")
    r = runner.run(sc, b, out, mode=mode, duration_s=duration_s, pace=1.0, gcs_mirror=gcs.getsockname(),
                   signing_key=signing_key)
    th.join(timeout=10)
    gcs.close()
    report.write(r)
    return r
