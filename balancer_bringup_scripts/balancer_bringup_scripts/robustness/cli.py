"""``balancer-sim robustness``: the options and the handler (the subcommand is added in cli_sim)."""

from __future__ import annotations

import argparse
import os
from pathlib import Path

from balancer_bringup_scripts.robustness.axes import BALANCE_BAND_DEG, STUDIES
from balancer_bringup_scripts.robustness.benchmark import (
    DEFAULT_SCENARIOS,
    QUICK_CONTROLLERS,
    QUICK_SCENARIOS,
    Benchmark,
    Config,
)
from balancer_bringup_scripts.robustness.execution import ProgressBar, RunCache, open_executor
from balancer_bringup_scripts.robustness.outputs import (
    boundary_table,
    score_table,
    write_heatmaps,
    write_json,
    write_rows,
)
from balancer_control.registry import CONTROLLERS
from balancer_plant.errors import ParameterError


def _names(text: str | None, option: str) -> tuple[str, ...] | None:
    if text is None:
        return None
    names = tuple(name.strip() for name in text.split(',') if name.strip())
    if not names:
        raise ParameterError(f'{option}: expected a comma-separated list, got {text!r}')
    return names


def add_parser(sub: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    """The ``robustness`` subcommand of balancer-sim."""
    parser = sub.add_parser(
        'robustness', help='robustness benchmark of the controllers (Dask; docs/robustness.md)',
        description='Sweep every axis (model error, measurement and torque noise, torque lag, '
                    'delay, loss, encoders, basin of attraction, target, pole) for each '
                    'controller and scenario, refine each '
                    'boundary by bisection, print the score table, write runs.csv, heatmaps '
                    f'and JSON. "Balanced": no fall, steady-state errors within '
                    f'{BALANCE_BAND_DEG:g} deg (docs/robustness.md).')
    parser.add_argument('--scenarios', metavar='A,B',
                        help=f'scenarios (default {",".join(DEFAULT_SCENARIOS)})')
    parser.add_argument('--controllers', metavar='A,B',
                        help=f'controllers (default all: {",".join(CONTROLLERS)})')
    parser.add_argument('--axes', metavar='A,B', help=f'studies (default all: {",".join(STUDIES)})')
    parser.add_argument('--quick', action='store_true',
                        help=f'a small version (under a minute): {",".join(QUICK_CONTROLLERS)} '
                             f'on {",".join(QUICK_SCENARIOS)}, runs of 3 s, 3 levels per '
                             'axis, a 5 x 5 basin, coarse boundaries')
    parser.add_argument('--seed', type=int, default=0, metavar='N',
                        help='seed of every run\'s random draws (default 0)')
    parser.add_argument('--scheduler', metavar='tcp://HOST:PORT',
                        help='an existing Dask scheduler (default: a LocalCluster here)')
    parser.add_argument('--workers', type=int, metavar='N',
                        help='LocalCluster worker processes (default: the cores, '
                             f'{os.cpu_count()}); 0 runs in this process without Dask')
    parser.add_argument('--out', default='out/robustness', metavar='DIR',
                        help='folder for runs.csv, heatmaps and the cache (default '
                             'out/robustness)')
    parser.add_argument('--json', metavar='FILE', help='write one object per (controller, axis)')
    parser.add_argument('--fresh', action='store_true',
                        help='ignore the cache of finished runs (DIR/cache.jsonl) and start over')
    parser.add_argument('--quiet', action='store_true', help='no progress bar on stderr')
    parser.set_defaults(handler=command_robustness)


def command_robustness(args: argparse.Namespace) -> int:
    """Run the benchmark; print the tables; write the files. Exit 0 (a fall is a result here)."""
    quick = bool(args.quick)
    config = Config(
        scenarios=_names(args.scenarios, '--scenarios') or (
            QUICK_SCENARIOS if quick else DEFAULT_SCENARIOS),
        controllers=_names(args.controllers, '--controllers') or (
            QUICK_CONTROLLERS if quick else tuple(CONTROLLERS)),
        studies=_names(args.axes, '--axes') or tuple(STUDIES), quick=quick, seed=args.seed)
    if args.seed < 0:
        raise ParameterError(f'--seed must be a whole number >= 0, got {args.seed}')
    if args.scheduler is not None and args.workers is not None:
        raise ParameterError('--workers sizes a LocalCluster: not with --scheduler')
    out = Path(args.out)
    cache = RunCache(out / 'cache.jsonl', fresh=args.fresh)
    workers = os.cpu_count() or 1 if args.workers is None else args.workers
    with open_executor(args.scheduler, workers) as executor:
        benchmark = Benchmark(config, executor, cache, ProgressBar(not args.quiet))
        results = benchmark.run()
    print(score_table(results))
    print()
    print(boundary_table(results))
    print(f'\nruns: {benchmark.computed} computed, {benchmark.cached} from the cache '
          f'({cache.path})')
    for path in (*write_rows(out, benchmark.rows.values()), *write_heatmaps(out, results)):
        print(f'wrote {path}')
    if args.json:
        write_json(Path(args.json), results)
        print(f'json: {args.json}')
    return 0
