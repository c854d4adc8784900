"""The benchmark runner: every section of :data:`SECTIONS` in order, a table each, one JSON file.

`python -P -m bench [--config full|smoke] [--only a,b] [--out FILE]`. Results go to
``bench/results/CONFIG-YYYYmmdd-HHMMSS.json`` (and ``CONFIG-latest.json``) unless --out names a
file. A section that raises is stored as failed with its error and the others still run; the
exit code is 0 whenever the JSON was written (benchmarks never fail on a timing).
"""

from __future__ import annotations

import argparse
import json
import sys
import time
import traceback
from collections.abc import Callable, Sequence
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

from bench import peer, ros_hook, scaling, sim_speed, step_cost
from bench.config import CONFIGS, Config
from bench.report import RENDERERS
from bench.targets import evaluate
from bench.timing import machine

RESULTS = Path(__file__).with_name('results')


@dataclass(frozen=True)
class Section:
    """One benchmark section: its key in the JSON, its title, and the function that runs it."""

    name: str
    title: str
    run: Callable[[Config], dict[str, Any]]


SECTIONS: tuple[Section, ...] = (
    Section('sim_speed', '1. offline simulation speed and accuracy', sim_speed.run),
    Section('step_cost', '2. controller step cost', step_cost.run),
    Section('scaling', '3. scaling with run length (runs and bags)', scaling.run),
    Section('peer', '4. against a peer: Drake', peer.run),
    Section('ros_lockstep', '4b. the ROS graph in lockstep (bench/ros_lockstep.py)',
            ros_hook.run),
)
"""Every section, in the order they run and print."""


def run_section(section: Section, config: Config) -> dict[str, Any]:
    """A section's results with its wall time; a crash is recorded, not raised."""
    start = time.perf_counter()
    try:
        result = section.run(config)
    except Exception as error:
        result = {'status': 'failed', 'error': f'{type(error).__name__}: {error}',
                  'traceback': traceback.format_exc()}
    result['section_wall_s'] = time.perf_counter() - start
    return result


def print_section(title: str, name: str, result: dict[str, Any]) -> None:
    """The section's title and table (or its failure)."""
    print(f'\n== {title}')
    if result.get('status') == 'failed' and 'error' in result:
        print(f"failed: {result['error']}")
        return
    for line in RENDERERS[name](result):
        print(line)
    sys.stdout.flush()


def output_file(config: Config, out: str | None) -> Path:
    """Where the JSON goes."""
    if out is not None:
        return Path(out)
    return RESULTS / f'{config.name}-{time.strftime("%Y%m%d-%H%M%S")}.json'


def main(argv: Sequence[str] | None = None) -> int:
    """Run the chosen sections, print their tables and the targets, write the JSON."""
    parser = argparse.ArgumentParser(prog='python -P -m bench', description=__doc__)
    parser.add_argument('--config', choices=sorted(CONFIGS), default='full',
                        help='full (default: about ten minutes) or smoke (seconds)')
    parser.add_argument('--only', default='', help='comma-separated section names: '
                        + ', '.join(s.name for s in SECTIONS))
    parser.add_argument('--out', help='JSON file to write (default bench/results/...)')
    args = parser.parse_args(argv)
    config = CONFIGS[args.config]
    chosen = [s for s in SECTIONS if not args.only or s.name in args.only.split(',')]
    unknown = set(filter(None, args.only.split(','))) - {s.name for s in SECTIONS}
    if unknown:
        parser.error(f'unknown section(s) {", ".join(sorted(unknown))}')
    results: dict[str, Any] = {'config': asdict(config), 'machine': machine(),
                               'command': 'python -P -m bench ' + ' '.join(argv or sys.argv[1:])}
    print(f"machine: {results['machine']['cpu']}, {results['machine']['nproc']} cores, Python "
          f"{results['machine']['python']}, numpy {results['machine']['numpy']}; config "
          f'{config.name}')
    for section in chosen:
        results[section.name] = run_section(section, config)
        print_section(section.title, section.name, results[section.name])
    results['targets'] = evaluate(results)
    print_section('5. targets', 'targets', results['targets'])
    path = output_file(config, args.out)
    path.parent.mkdir(parents=True, exist_ok=True)
    text = json.dumps(results, indent=1, default=str)
    path.write_text(text, encoding='utf-8')
    if args.out is None:
        path.with_name(f'{config.name}-latest.json').write_text(text, encoding='utf-8')
    print(f'\nresults: {path}')
    return 0
