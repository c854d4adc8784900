"""Real time on the ROS graph at several control rates: the late share per layout (benchmark).

Run inside the loopback-only namespace:
  tools/loopback-run .venv/bin/python -P bench/ros_rates.py [--rates 1000,500,250,100]
      [--duration 5] [--busy] [--json OUT]

For each layout (separate processes, one process) and control rate, one real-time run of the
straightening scenario with recording (the README's real-time example at that rate): the share of
steps without their own command in time (late or missing), the command latency (the plant's wall
time from publishing a state to receiving its command), and the settling time beside the offline
run's at the same rate. "Late" means the command arrived after the plant had integrated its step,
i.e. the loop's round trip took longer than one period. ``--busy`` runs a CPU-bound process (a
Python busy loop at nice 0) beside every run: issue 13 asks real time to hold with one. The graph
runs at the nice value balancer-bringup gives a real-time run (``--nice``). The last lines name,
per layout, the highest rate whose late share stays under 1 %.
"""

from __future__ import annotations

import argparse
import json
import multiprocessing
import os
import sys
import tempfile
from dataclasses import replace
from pathlib import Path
from typing import Any

from balancer_bringup_scripts.command_timing import read_command_timing
from balancer_bringup_scripts.graph_params import graph_params
from balancer_bringup_scripts.metrics import compute_metrics
from balancer_bringup_scripts.priority import (
    REALTIME_FIFO,
    REALTIME_NICE,
    realtime_priority,
    run_normally,
    this_process_threads,
)
from balancer_bringup_scripts.ros.graph import run_graph
from balancer_bringup_scripts.scenario import Scenario, load_scenario
from balancer_bringup_scripts.sim import simulate

LAYOUTS = (('separate processes', False), ('single process', True))
"""(label, single_process) of the graph runs."""

LATE_LIMIT = 0.01
"""The late share under which a rate holds (issue 13: fewer than 1 % of the steps late)."""


def busy_loop() -> None:
    """A CPU-bound neighbour at the normal priority (SCHED_OTHER at nice 0, not this bench's):
    spins until terminated."""
    run_normally()
    for thread in this_process_threads():
        os.setpriority(os.PRIO_PROCESS, thread, 0)
    while True:
        pass


def scenario_at(rate: float, duration: float) -> Scenario:
    """The straightening at ``rate`` Hz for ``duration`` s."""
    return replace(load_scenario('straighten').with_overrides(duration=duration),
                   control_period=1.0 / rate)


def rate_case(rate: float, duration: float, *, single_process: bool) -> dict[str, Any]:
    """One real-time run at ``rate`` Hz with recording: late share, latency, settling."""
    scenario = scenario_at(rate, duration)
    with tempfile.TemporaryDirectory(prefix='bench-rates-') as work:
        bag = Path(work) / 'bag'
        result = run_graph(scenario, graph_params(scenario, mode='realtime'), bag,
                           single_process=single_process)
        timing = read_command_timing(bag)
    metrics = compute_metrics(result.trace)
    return {'rate_hz': rate, 'fault': result.fault, 'fell': result.trace.fell,
            'settling_s': metrics.settling_time_s, **timing.summary()}


def run(rates: list[float], duration: float, busy: bool) -> dict[str, Any]:
    """Every layout at every rate (a busy neighbour beside each run if ``busy``)."""
    out: dict[str, Any] = {'duration_s': duration, 'busy_neighbour': busy,
                           'nice': os.getpriority(os.PRIO_PROCESS, 0),
                           'fifo': os.sched_getparam(0).sched_priority
                           if os.sched_getscheduler(0) == os.SCHED_FIFO else 0, 'offline': {},
                           'cases': {label: [] for label, _ in LAYOUTS}}
    for rate in rates:
        offline = compute_metrics(simulate(scenario_at(rate, duration), engine='python'))
        out['offline'][f'{rate:g}'] = offline.settling_time_s
    for label, single in LAYOUTS:
        for rate in rates:
            neighbour = multiprocessing.Process(target=busy_loop, daemon=True) if busy else None
            if neighbour is not None:
                neighbour.start()
            try:
                case = rate_case(rate, duration, single_process=single)
            finally:
                if neighbour is not None:
                    neighbour.terminate()
                    neighbour.join()
            out['cases'][label].append(case)
            print(line(label, case, out['offline'][f'{rate:g}']), file=sys.stderr, flush=True)
    out['table'] = table(out)
    return out


def line(label: str, case: dict[str, Any], offline_settling: float | None) -> str:
    """One row of the table."""
    def seconds(value: float | None) -> str:
        return '-' if value is None else f'{value:.3f}'
    return (f"{label:20s} {case['rate_hz']:7g} {100 * case['late_or_missing_fraction']:7.2f} "
            f"{case['latency_p50_ms']:7.3f} {case['latency_p99_ms']:7.3f} "
            f"{case['latency_max_ms']:8.3f} {seconds(case['settling_s']):>9s} "
            f"{seconds(offline_settling):>9s}"
            + ('  FELL' if case['fell'] else '') + (f"  FAULT {case['fault']}" if case['fault']
                                                    else ''))


def table(out: dict[str, Any]) -> list[str]:
    """The printed lines: one row per layout and rate, then the highest rate that holds."""
    neighbour = ', a CPU-bound process (nice 0) beside it' if out['busy_neighbour'] else ''
    policy = f"SCHED_FIFO {out['fifo']}" if out.get('fifo') else f"nice {out['nice']}"
    lines = [f"straighten in real time, {out['duration_s']:g} s, recording, graph at "
             f"{policy}{neighbour}", '',
             f"{'layout':20s} {'rate Hz':>7s} {'late %':>7s} {'p50 ms':>7s} {'p99 ms':>7s} "
             f"{'max ms':>8s} {'settle s':>9s} {'offline s':>9s}"]
    for label, cases in out['cases'].items():
        lines += [line(label, case, out['offline'][f"{case['rate_hz']:g}"]) for case in cases]
    lines.append('')
    for label, cases in out['cases'].items():
        holding = [case['rate_hz'] for case in cases
                   if case['late_or_missing_fraction'] < LATE_LIMIT and not case['fell']]
        best = f'{max(holding):g} Hz' if holding else 'none of the rates tried'
        lines.append(f'{label}: highest rate with < {100 * LATE_LIMIT:g} % late: {best}')
    return lines


def main() -> None:
    """Run, print the table, write the JSON."""
    parser = argparse.ArgumentParser(description=__doc__.split('\n')[0])
    parser.add_argument('--rates', default='1000,500,250,100',
                        help='control rates in Hz, comma separated (default 1000,500,250,100)')
    parser.add_argument('--duration', type=float, default=5.0,
                        help='simulated (= wall) s of each run (default 5)')
    parser.add_argument('--busy', action='store_true',
                        help='run a CPU-bound process beside every run')
    parser.add_argument('--fifo', type=int, default=REALTIME_FIFO,
                        help=f'the graph\'s SCHED_FIFO priority, as balancer-bringup sets it in '
                             f'real time (default {REALTIME_FIFO}; 0: the normal policy)')
    parser.add_argument('--nice', type=int, default=REALTIME_NICE,
                        help=f'the graph\'s nice value, as balancer-bringup sets it in real time '
                             f'(default {REALTIME_NICE}; 0: the normal priority)')
    parser.add_argument('--json', help='write the results here')
    args = parser.parse_args()
    for warning in realtime_priority(args.fifo, args.nice):
        print(f'warning: {warning}', file=sys.stderr)
    try:
        rates = [float(text) for text in args.rates.split(',')]
    except ValueError:
        parser.error(f'--rates: expected numbers separated by commas, got {args.rates!r}')
    if not rates or min(rates) <= 0:
        parser.error('--rates: every rate must be positive')
    result = run(rates, args.duration, args.busy)
    print('\n'.join(result['table']))
    if args.json:
        Path(args.json).write_text(json.dumps(result, indent=1), encoding='utf-8')


if __name__ == '__main__':
    main()
