"""The ROS graph's speed: lockstep real-time factors beside the bare ring capacity (benchmark).

Run inside the loopback-only namespace (``bench/ros_hook.py`` does, for ``python -P -m bench``):
  tools/loopback-run .venv/bin/python -P bench/ros_lockstep.py [--smoke] [--json OUT]

Times the straightening scenario on the graph in lockstep at 1 kHz: each node its own process
and all in one process, each with and without recording; the real-time factor counts the
stepping only (from the plant's start to the run's end; the start-up is reported apart). Beside
them the ring of bench/ros_ring.py (three forwarding nodes, the same executor, QoS and message
type) in one process and in three, so ``ring / graph`` is the graph's own overhead per step.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

from balancer_bringup_scripts.graph_params import graph_params
from balancer_bringup_scripts.priority import REALTIME_FIFO, realtime_priority, run_normally
from balancer_bringup_scripts.ros.graph import run_graph
from balancer_bringup_scripts.scenario import load_scenario

try:
    from bench.ros_rates import LAYOUTS, rate_case
    from bench.ros_ring import ring_capacity
except ImportError:  # a script run without bench/ installed (make test does not install it)
    sys.path.append(str(Path(__file__).resolve().parent))
    from ros_rates import LAYOUTS, rate_case  # type: ignore[import-not-found,no-redef]
    from ros_ring import ring_capacity  # type: ignore[import-not-found,no-redef]


def graph_case(duration: float, *, single_process: bool, record: bool) -> dict[str, Any]:
    """One lockstep run: stepping real-time factor, start-up and total wall time."""
    scenario = load_scenario('straighten').with_overrides(duration=duration)
    with tempfile.TemporaryDirectory(prefix='bench-ros-') as work:
        start = time.perf_counter()
        result = run_graph(scenario, graph_params(scenario),
                           Path(work) / 'bag' if record else None, single_process=single_process)
        total = time.perf_counter() - start
    return {'steps': result.steps, 'fault': result.fault, 'stepping_s': result.stepping_s,
            'total_s': total, 'rtf': result.real_time_factor(scenario.control_period),
            'us_per_step': 1e6 * result.stepping_s / max(result.steps, 1)}


def run(duration: float, laps: int, realtime: float) -> dict[str, Any]:
    """Every ring and graph case, and the ratios; then the real-time runs."""
    out: dict[str, Any] = {'duration_s': duration, 'ring': {}, 'graph': {},
                           'realtime_duration_s': realtime, 'realtime_cases': {}}
    for label, single in LAYOUTS:
        ring = ring_capacity(laps, separate_processes=not single)
        out['ring'][label] = {'laps': laps, 'laps_per_s': ring.laps_per_s,
                              'rtf_at_1khz': ring.laps_per_s / 1000.0}
        for record in (True, False):
            case = graph_case(duration, single_process=single, record=record)
            case['ring_over_graph'] = (out['ring'][label]['rtf_at_1khz'] / case['rtf']
                                       if case['rtf'] else None)
            out['graph'][f'{label}, {"recording" if record else "no bag"}'] = case
    # Real time as balancer-bringup runs it: under SCHED_FIFO (the lockstep cases above are not).
    out['realtime_warnings'] = realtime_priority(REALTIME_FIFO, os.getpriority(os.PRIO_PROCESS, 0))
    try:
        for label, single in LAYOUTS:
            out['realtime_cases'][label] = rate_case(1000.0, realtime, single_process=single)
    finally:
        run_normally()
    out['realtime'] = out['realtime_cases']['single process']
    out['table'] = table(out)
    return out


def table(out: dict[str, Any]) -> list[str]:
    """The printed lines."""
    lines = [f"straighten, {out['duration_s']:g} s simulated, lockstep at 1 kHz "
             '(x real time of the stepping; start-up apart)', '',
             f"{'case':38s} {'x real time':>11s} {'us/step':>8s} {'start-up s':>10s} "
             f"{'ring / graph':>12s}"]
    for label, ring in out['ring'].items():
        lines.append(f"{'bare ring, ' + label:38s} {ring['rtf_at_1khz']:11.2f} "
                     f"{1e6 / ring['laps_per_s']:8.0f} {'':>10s} {'':>12s}")
    for label, case in out['graph'].items():
        ratio = case['ring_over_graph']
        lines.append(f"{'graph, ' + label:38s} {case['rtf']:11.2f} {case['us_per_step']:8.0f} "
                     f"{case['total_s'] - case['stepping_s']:10.2f} "
                     f"{'-' if ratio is None else f'{ratio:.2f}':>12s}"
                     + (f"  FAULT {case['fault']}" if case['fault'] else ''))
    policy = ('the normal policy (SCHED_FIFO refused)' if out.get('realtime_warnings')
              else 'SCHED_FIFO')
    lines += ['', f"real-time mode at 1 kHz, {out['realtime_duration_s']:g} s, recording, "
              f"under {policy} (latency: state published -> its command received, at the "
              'plant)', '',
              f"{'case':38s} {'p50 ms':>7s} {'p99 ms':>7s} {'max ms':>7s} {'late':>6s} "
              f"{'missing':>7s} {'share %':>8s}"]
    for label, case in out['realtime_cases'].items():
        lines.append(f"{label:38s} {case['latency_p50_ms']:7.3f} {case['latency_p99_ms']:7.3f} "
                     f"{case['latency_max_ms']:7.3f} {case['late']:6d} {case['missing']:7d} "
                     f"{100 * case['late_or_missing_fraction']:8.2f}"
                     + (f"  FAULT {case['fault']}" if case['fault'] else '')
                     + ('  FELL' if case['fell'] else ''))
    return lines


def main() -> None:
    """Run, print the table, write the JSON."""
    parser = argparse.ArgumentParser(description=__doc__.split('\n')[0])
    parser.add_argument('--smoke', action='store_true', help='tiny sizes (seconds)')
    parser.add_argument('--duration', type=float, help='simulated s per graph run (default 10)')
    parser.add_argument('--realtime', type=float,
                        help='wall s of each real-time run (default 60)')
    parser.add_argument('--json', help='write the results here')
    args = parser.parse_args()
    duration = args.duration or (0.3 if args.smoke else 10.0)
    realtime = args.realtime or (0.5 if args.smoke else 60.0)
    result = run(duration, 300 if args.smoke else 5000, realtime)
    print('\n'.join(result['table']))
    if args.json:
        Path(args.json).write_text(json.dumps(result, indent=1), encoding='utf-8')


if __name__ == '__main__':
    main()
