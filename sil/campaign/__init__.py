"""Monte Carlo campaigns: N dispersed cases of a SIL scenario, each flown with the baseline and the
adaptive flight code, on local processes or a Dask cluster, in batches of many vehicles per process.

    config.py       campaign files (campaigns/*.toml): schema and validation
    dispersions.py  seeded distributions, per-case seeds and values, the dispersed vehicle of a case
    cbatch.py       the batch C step (batch.c.j2): N instances of the generated controllers and the plant
                    kernel stepped in one call, built against the generated code and loaded with cffi
    sim.py          flying cases: batch (many vehicles per call) and single (the plant's Plant/SensorModel API)
    engine.py       local processes (default) or Dask distributed (--scheduler)
    store.py        per-case results (CSV), resume
    summary.py      loss rates, tracking-error percentiles, worst cases, robustness maps (PNG)
    fullstack.py    a sample of cases through the full CAN/MAVLink SIL stack (the flight core, sil/flight.py)
    cli.py          ``crmgen campaign``
"""
