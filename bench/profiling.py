"""Function-level profiles of the benchmarked runs: where the time goes (docs/performance.md).

`python -P -m bench.profiling CASE [--top N]`, CASE one of :data:`CASES`: cProfile over one run,
printing the functions by own time (tottime) with their share of the total. cProfile's own
overhead inflates the many small calls; the shares, not the absolute times, are the result.
"""

from __future__ import annotations

import argparse
import cProfile
import pstats
import shutil
import tempfile
from collections.abc import Callable
from pathlib import Path

from balancer_bringup_scripts.bag import read_trace_bag, write_trace_bag
from balancer_bringup_scripts.sim import simulate
from bench.cases import straighten


def bag_round_trip() -> None:
    """Write and read back the bag of a 10 s perfect run."""
    trace = simulate(straighten(duration=10.0), engine='python')
    folder = Path(tempfile.mkdtemp(prefix='bench-profile-'))
    try:
        write_trace_bag(trace, folder / 'bag')
        read_trace_bag(folder / 'bag')
    finally:
        shutil.rmtree(folder, ignore_errors=True)


COMPILED_RUNS = 20
"""Runs per compiled case: one compiled 10 s run is a few ms, too short to profile alone."""


def compiled_runs(controller: str, imperfect: bool) -> Callable[[], object]:
    """:data:`COMPILED_RUNS` repeated compiled runs (the kernel loaded by an untimed run first,
    in :func:`main`; the linear designs memoised after the first: a sweep's view)."""
    scenario = straighten(controller=controller, imperfect=imperfect, duration=10.0)
    return lambda: [simulate(scenario, engine='compiled') for _ in range(COMPILED_RUNS)]


CASES: dict[str, Callable[[], object]] = {
    'perfect': lambda: simulate(straighten(duration=10.0), engine='python'),
    'imperfect': lambda: simulate(straighten(imperfect=True, duration=10.0), engine='python'),
    'lqr': lambda: simulate(straighten(controller='lqr', duration=10.0), engine='python'),
    'compiled': compiled_runs('angular_momentum', imperfect=False),
    'compiled_imperfect': compiled_runs('angular_momentum', imperfect=True),
    'compiled_lqr_imperfect': compiled_runs('lqr', imperfect=True),
    'bag': bag_round_trip,
}
"""Profiled work by name: 10 s straightening runs (Python engine; ``compiled*``: the compiled
engine, :data:`COMPILED_RUNS` runs), and a bag round trip."""


def main() -> int:
    """Profile one case and print its top functions."""
    parser = argparse.ArgumentParser(prog='python -P -m bench.profiling', description=__doc__)
    parser.add_argument('case', choices=sorted(CASES))
    parser.add_argument('--top', type=int, default=15)
    args = parser.parse_args()
    if args.case.startswith('compiled'):
        simulate(straighten(duration=0.01), engine='compiled')  # load the kernel, untimed
    profiler = cProfile.Profile()
    profiler.runcall(CASES[args.case])
    stats = pstats.Stats(profiler)
    total = stats.total_tt  # type: ignore[attr-defined]
    print(f'{args.case}: {total:.3f} s under cProfile')
    print(f'{"own s":>8} {"share":>6} {"calls":>9}  function')
    rows = sorted(stats.stats.items(), key=lambda item: -item[1][2])  # type: ignore[attr-defined]
    for (filename, line, name), (_, calls, own, _, _) in rows[:args.top]:
        where = f'{Path(filename).name}:{line}' if line else filename
        print(f'{own:8.3f} {100 * own / total:5.1f}% {calls:9d}  {name} ({where})')
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
