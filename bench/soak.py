"""The long-run check of issue 6: a 10-minute (sim time) lockstep run at 1 kHz with recording.

Run inside the loopback-only namespace:
  tools/loopback-run .venv/bin/python -P bench/soak.py [--duration 600] [--single-process]

While the graph runs, samples the resident memory (VmRSS) of this process (recorder included) and
of every node process every ``--every`` seconds; after it, counts the bag's messages per topic
against the steps. Prints the memory at 10 % of the run and at its end per process (flat means
the growth is a small fraction of the start), the bag's counts, and writes JSON with --json.
A benchmark, not a test: it reports, it does not fail on a figure.
"""

from __future__ import annotations

import argparse
import json
import os
import tempfile
import threading
import time
from pathlib import Path
from typing import Any

from balancer_bringup_scripts.bag import open_bag
from balancer_bringup_scripts.graph_params import graph_params
from balancer_bringup_scripts.ros.graph import run_graph
from balancer_bringup_scripts.scenario import load_scenario
from balancer_plant.topics import STEP_TOPICS


def rss_mib(pid: int) -> float | None:
    """VmRSS of a process (MiB), None once it is gone."""
    try:
        text = Path(f'/proc/{pid}/status').read_text(encoding='utf-8')
    except OSError:
        return None
    for line in text.splitlines():
        if line.startswith('VmRSS:'):
            return int(line.split()[1]) / 1024.0
    return None


def children(pid: int) -> dict[int, str]:
    """Direct child processes of ``pid``: pid -> the module they run (or the command)."""
    found: dict[int, str] = {}
    for entry in Path('/proc').iterdir():
        if not entry.name.isdigit():
            continue
        try:
            stat = (entry / 'stat').read_text(encoding='utf-8')
            command = (entry / 'cmdline').read_bytes().split(b'\0')
        except OSError:
            continue
        if int(stat.rsplit(')', 1)[1].split()[1]) == pid:
            words = [w.decode() for w in command if w]
            found[int(entry.name)] = words[2] if len(words) > 2 and words[1] == '-m' else ' '.join(
                words[:3])
    return found


class MemorySampler(threading.Thread):
    """Samples the RSS of this process and its children until stopped."""

    def __init__(self, every: float) -> None:
        super().__init__(daemon=True)
        self.every = every
        self.samples: list[tuple[float, dict[str, float]]] = []
        self.stopped = threading.Event()

    def run(self) -> None:
        """Sample until stop() is called."""
        start = time.monotonic()
        while not self.stopped.wait(self.every):
            row = {'bringup+recorder': rss_mib(os.getpid()) or 0.0}
            for pid, name in children(os.getpid()).items():
                value = rss_mib(pid)
                if value is not None:
                    row[name] = value
            self.samples.append((time.monotonic() - start, row))

    def stop(self) -> None:
        """End the sampling."""
        self.stopped.set()
        self.join()


def bag_counts(bag: Path) -> dict[str, int]:
    """Messages per topic in the bag (from the MCAP index, not metadata.yaml)."""
    counts: dict[str, int] = {}
    with open_bag(bag) as reader:
        for connection in reader.connections:
            counts[connection.topic] = counts.get(connection.topic, 0) + connection.msgcount
    return counts


def main() -> None:
    """Run the soak and report."""
    parser = argparse.ArgumentParser(description=__doc__.split('\n')[0])
    parser.add_argument('--duration', type=float, default=600.0, help='simulated s (600)')
    parser.add_argument('--every', type=float, default=5.0, help='memory sample period (s)')
    parser.add_argument('--single-process', action='store_true')
    parser.add_argument('--json', help='write the results here')
    args = parser.parse_args()
    scenario = load_scenario('straighten').with_overrides(duration=args.duration)
    sampler = MemorySampler(args.every)
    with tempfile.TemporaryDirectory(prefix='bench-soak-') as work:
        bag = Path(work) / 'bag'
        sampler.start()
        start = time.perf_counter()
        result = run_graph(scenario, graph_params(scenario), bag,
                           single_process=args.single_process)
        wall = time.perf_counter() - start
        sampler.stop()
        counts = bag_counts(bag)
        bag_mib = sum(f.stat().st_size for f in bag.iterdir()) / 2**20
    steps = result.steps
    lost = {topic: steps - counts.get(topic, 0) for topic in STEP_TOPICS
            if counts.get(topic, 0) != steps}
    out: dict[str, Any] = {'duration_s': args.duration, 'steps': steps, 'fault': result.fault,
                           'wall_s': wall, 'stepping_s': result.stepping_s, 'bag_mib': bag_mib,
                           'bag_counts': counts, 'lost': lost, 'memory': memory_table(sampler)}
    print(f'{args.duration:g} s simulated ({steps} steps) in {result.stepping_s:.0f} s of '
          f'stepping, {wall:.0f} s in all; fault: {result.fault or "none"}')
    print(f'bag {bag_mib:.0f} MiB; per-step topics with a message missing: {lost or "none"}')
    print(f"{'process':36s} {'RSS at 10 % MiB':>16s} {'at the end MiB':>15s} {'growth':>8s}")
    for name, row in out['memory'].items():
        print(f"{name:36s} {row['early_mib']:16.1f} {row['late_mib']:15.1f} "
              f"{row['growth_mib']:+8.1f}")
    if args.json:
        Path(args.json).write_text(json.dumps(out, indent=1), encoding='utf-8')


def memory_table(sampler: MemorySampler) -> dict[str, dict[str, float]]:
    """Per process: RSS at 10 % of the run and at its last sample (and the peak).

    The run is the span in which node processes exist (with --single-process, every sample but
    the last 3 %): the bringup reads the whole trace back afterwards, which allocates.
    """
    samples = [(t, row) for t, row in sampler.samples if len(row) > 1]
    if not samples and sampler.samples:
        end = sampler.samples[-1][0]
        samples = [(t, row) for t, row in sampler.samples if t <= 0.97 * end]
    if not samples:
        return {}
    first, last = samples[0][0], samples[-1][0]
    names = {name for _, row in samples for name in row}
    table: dict[str, dict[str, float]] = {}
    for name in sorted(names):
        series = [(t, row[name]) for t, row in samples if name in row]
        early = next((v for t, v in series if t >= first + 0.1 * (last - first)), series[0][1])
        table[name] = {'early_mib': early, 'late_mib': series[-1][1],
                       'growth_mib': series[-1][1] - early,
                       'peak_mib': max(v for _, v in series)}
    return table


if __name__ == '__main__':
    main()
