"""Runs per second of ``balancer-sim robustness`` on 0 (in-process), 1 and 2 Dask workers.

Not in ``make bench`` (Dask's TCP needs the loopback-only namespace):
``tools/loopback-run .venv/bin/python -P -m bench.robustness_rate [--repeat N]``. Two fixed
workloads, each without the cache: the paper's controller's 41 x 41 basin on straighten (perfect
modelling: the compiled engine) and its 11 x 11 m2 error x delay grid (a link delay: the Python
engine). Each timing is the benchmark alone; the LocalCluster's start is timed apart.
docs/performance.md has the figures.
"""

from __future__ import annotations

import argparse
import json
import os
import time

from balancer_bringup_scripts.robustness.benchmark import Benchmark, Config
from balancer_bringup_scripts.robustness.execution import ProgressBar, RunCache, open_executor

WORKLOADS = {
    'basin (compiled)': Config(scenarios=('straighten',), controllers=('angular_momentum',),
                               studies=('basin',)),
    'm2 x delay (python)': Config(scenarios=('straighten',), controllers=('angular_momentum',),
                                  studies=('model_m2_x_delay',)),
}


def measure(workers: int, repeat: int) -> list[dict[str, object]]:
    """Every workload ``repeat`` times on one executor; its start-up time with the first."""
    rows: list[dict[str, object]] = []
    started = time.perf_counter()
    with open_executor(None, workers) as executor:
        startup = time.perf_counter() - started
        for name, config in WORKLOADS.items():
            for _ in range(repeat):
                # The first batch also loads the compiled kernel on each worker (once per process).
                start = time.perf_counter()
                benchmark = Benchmark(config, executor, RunCache(None), ProgressBar(False))
                benchmark.run()
                wall = time.perf_counter() - start
                rows.append({'workers': workers, 'workload': name, 'runs': benchmark.computed,
                             'wall_s': round(wall, 3),
                             'runs_per_s': round(benchmark.computed / wall, 1),
                             'startup_s': round(startup, 2)})
    return rows


def main() -> None:
    """Print one line per (workers, workload, repeat) and the JSON of them all."""
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument('--repeat', type=int, default=2)
    args = parser.parse_args()
    print(f'load average before: {os.getloadavg()}')
    rows = [row for workers in (0, 1, 2) for row in measure(workers, args.repeat)]
    for row in rows:
        print(f"workers {row['workers']}  {row['workload']:20s} {row['runs']:5d} runs "
              f"{row['wall_s']:7.2f} s  {row['runs_per_s']:7.1f} runs/s  "
              f"(cluster start {row['startup_s']} s)")
    print(f'load average after: {os.getloadavg()}')
    print(json.dumps(rows))


if __name__ == '__main__':
    main()
