"""``balancer-sim robustness``: how far each controller can be pushed before it fails (issue 16).

One run is a pure function of a frozen :class:`~.runs.RunDescription` (scenario, controller,
axis values, seed) that builds the Scenario variant and simulates it (:mod:`.runs`). The axes
are one table (:mod:`.axes`); sweeps and the bisection of boundaries are :mod:`.search`; the
runs go through Dask in batches, with a cache keyed by each run's description (:mod:`.execution`);
:mod:`.benchmark` plans the sweeps and bisection rounds and scores them; :mod:`.outputs` writes
the tables, CSV/Parquet, JSON and heatmaps. The definitions are in docs/robustness.md.
"""
