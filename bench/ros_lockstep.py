"""Real-time factor of a lockstep run of the ROS graph (a benchmark, not a test).

Run inside the loopback-only namespace, e.g.
  unshare -n sh -c 'ip link set lo up; ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST \
      .venv/bin/python -P bench/ros_lockstep.py --duration 10'
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

from balancer_bringup_scripts.bringup import run_graph
from balancer_bringup_scripts.graph_params import graph_params
from balancer_bringup_scripts.scenario import load_scenario
from balancer_bringup_scripts.sim import simulate


def main() -> None:
    """Print wall time and real-time factor for offline, single-process and separate processes."""
    parser = argparse.ArgumentParser()
    parser.add_argument('--scenario', default='straighten')
    parser.add_argument('--duration', type=float, default=10.0)
    args = parser.parse_args()
    scenario = load_scenario(args.scenario).with_overrides(duration=args.duration)
    start = time.perf_counter()
    simulate(scenario)
    print(f'offline simulate:              {time.perf_counter() - start:7.2f} s wall, '
          f'real-time factor {scenario.duration / (time.perf_counter() - start):6.2f}')
    for label, single in (('separate processes (recording)', False),
                          ('single process (recording)', True)):
        with tempfile.TemporaryDirectory() as work:
            start = time.perf_counter()
            result = run_graph(scenario, graph_params(scenario), Path(work) / 'bag',
                               single_process=single)
            wall = time.perf_counter() - start
        print(f'{label:30s} {wall:7.2f} s wall (incl. start-up), real-time factor '
              f'{scenario.duration / wall:6.2f}, {len(result.trace)} steps {result.fault}')


if __name__ == '__main__':
    main()
