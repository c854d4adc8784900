"""Section 3: cost of a run against its length, and of a bag against its length.

Each run is a process of its own (bench/sim_child.py) so that its peak RSS (ru_maxrss, as
/usr/bin/time reports it) is its own. Linear scaling shows as a constant cost per simulated
second; the table prints it, and ``worst_growth`` is the largest ratio of the cost per simulated
second of a longer run to that of the shortest one (1 = linear; > 1 = worse than linear).
"""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path
from typing import Any

from bench.config import Config

CHILD = Path(__file__).with_name('sim_child.py')


def child(mode: str, duration: float, *, imperfect: bool = False,
          timeout: float = 1800.0) -> dict[str, Any]:
    """Run bench/sim_child.py with this interpreter; its JSON, or the reason it failed."""
    command = [sys.executable, '-P', str(CHILD), mode, f'{duration:g}']
    if imperfect:
        command.append('--imperfect')
    try:
        done = subprocess.run(command, capture_output=True, text=True, timeout=timeout,
                              check=False)
    except subprocess.TimeoutExpired:
        return {'status': 'failed', 'error': f'timed out after {timeout:g} s'}
    if done.returncode != 0:
        return {'status': 'failed', 'error': done.stderr.strip().splitlines()[-1:]}
    result: dict[str, Any] = json.loads(done.stdout)
    result['status'] = 'ok'
    return result


def per_second(runs: list[dict[str, Any]], key: str) -> None:
    """Add ``KEY_per_sim_s`` (wall seconds per simulated second) to every successful run."""
    for run in runs:
        if run.get('status') == 'ok' and key in run:
            run[f'{key}_per_sim_s'] = run[key] / run['duration_s']


def growth(runs: list[dict[str, Any]], key: str) -> float | None:
    """Largest cost per simulated second of a longer run over that of the shortest one."""
    costs: list[float] = [run[f'{key}_per_sim_s'] for run in runs if f'{key}_per_sim_s' in run]
    if len(costs) < 2:
        return None
    return float(max(cost / costs[0] for cost in costs[1:]))


def run(config: Config) -> dict[str, Any]:
    """Section 3: perfect and imperfect runs of each length, and bags of each length."""
    out: dict[str, Any] = {}
    for label, imperfect in (('perfect', False), ('imperfect', True)):
        runs = [child('sim', d, imperfect=imperfect) for d in config.scaling_durations]
        per_second(runs, 'sim_wall_s')
        out[f'sim_{label}'] = {'runs': runs, 'worst_growth': growth(runs, 'sim_wall_s')}
    bags = [child('bag', d) for d in config.bag_durations]
    for key in ('write_wall_s', 'read_wall_s'):
        per_second(bags, key)
    out['bag'] = {'runs': bags, 'worst_growth_write': growth(bags, 'write_wall_s'),
                  'worst_growth_read': growth(bags, 'read_wall_s')}
    return out
