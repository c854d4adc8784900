"""One measured run in a process of its own, for its wall time and peak memory (section 3).

Run by path, ``python -P bench/sim_child.py sim|bag DURATION [--imperfect]``, it imports only the
balancer packages (not ``bench``, so it needs no install) and prints one JSON object: wall seconds
of the work, this process's peak RSS (MiB, ru_maxrss like /usr/bin/time) before and after it.

* ``sim``: simulate the straightening (Fig. 3) for DURATION simulated seconds (``--engine``:
  python by default, or compiled).
* ``bag``: simulate it, then time write_trace_bag and read_trace_bag on the trace.
"""

from __future__ import annotations

import argparse
import json
import resource
import shutil
import tempfile
import time
from pathlib import Path
from typing import Any

from balancer_bringup_scripts.bag import read_trace_bag, write_trace_bag
from balancer_bringup_scripts.scenario import load_scenario
from balancer_bringup_scripts.sim import simulate
from balancer_bringup_scripts.trace import SERIES


def peak_mib() -> float:
    """Peak resident set size of this process so far (MiB)."""
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0


def main() -> int:
    """Parse the arguments, do the run, print its JSON."""
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument('mode', choices=('sim', 'bag'))
    parser.add_argument('duration', type=float)
    parser.add_argument('--imperfect', action='store_true')
    parser.add_argument('--engine', choices=('python', 'compiled'), default='python')
    args = parser.parse_args()

    # The same run as bench.cases.straighten (kept import-free of bench on purpose).
    scenario = load_scenario('straighten').with_overrides(duration=args.duration)
    scenario = scenario.with_imperfections(imperfect=args.imperfect)
    # Peak RSS once everything is imported: what the run itself adds comes on top of this.
    out: dict[str, Any] = {'mode': args.mode, 'duration_s': args.duration,
                           'imperfect': args.imperfect, 'rss_before_mib': peak_mib()}
    start = time.perf_counter()
    trace = simulate(scenario, engine=args.engine)
    out['sim_wall_s'] = time.perf_counter() - start
    out['rows'] = len(trace)
    out['fell'] = trace.fell
    out['trace_mib'] = sum(getattr(trace, name).nbytes for name, _, _ in SERIES) / 2**20
    out['rss_after_sim_mib'] = peak_mib()
    if args.mode == 'bag':
        folder = Path(tempfile.mkdtemp(prefix='bench-bag-'))
        try:
            start = time.perf_counter()
            write_trace_bag(trace, folder / 'bag')
            out['write_wall_s'] = time.perf_counter() - start
            out['bag_mib'] = sum(f.stat().st_size for f in (folder / 'bag').rglob('*')
                                 if f.is_file()) / 2**20
            out['rss_after_write_mib'] = peak_mib()
            start = time.perf_counter()
            back = read_trace_bag(folder / 'bag')
            out['read_wall_s'] = time.perf_counter() - start
            out['read_rows'] = len(back)
            out['rss_after_read_mib'] = peak_mib()
        finally:
            shutil.rmtree(folder, ignore_errors=True)
    print(json.dumps(out))
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
