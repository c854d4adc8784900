"""The benchmark runner in its smoke configuration writes its JSON with every section's keys.

No timing is asserted: benchmarks are not tests. The runner is loaded from bench/ by path (it
need not be installed; `make bench` installs it for `python -P -m bench`).
"""

from __future__ import annotations

import importlib
import importlib.util
import json
import subprocess
import sys
from pathlib import Path
from types import ModuleType

import pytest

BENCH = Path(__file__).resolve().parents[1] / 'bench'


def bench_runner() -> ModuleType:
    """bench.runner, importing the bench package from its folder if it is not installed."""
    if 'bench' not in sys.modules:
        spec = importlib.util.spec_from_file_location(
            'bench', BENCH / '__init__.py', submodule_search_locations=[str(BENCH)])
        assert spec is not None
        assert spec.loader is not None
        package = importlib.util.module_from_spec(spec)
        sys.modules['bench'] = package
        spec.loader.exec_module(package)
    return importlib.import_module('bench.runner')


def test_smoke_run_writes_json_with_every_section(tmp_path: Path,
                                                  capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / 'smoke.json'
    runner = bench_runner()
    sections = 'sim_speed,step_cost,scaling,peer'
    assert runner.main(['--config', 'smoke', '--only', sections, '--out', str(out)]) == 0
    printed = capsys.readouterr().out
    assert '5. targets' in printed
    results = json.loads(out.read_text(encoding='utf-8'))
    assert {'config', 'machine', 'targets', *sections.split(',')} <= set(results)
    assert results['config']['name'] == 'smoke'
    for section in sections.split(','):
        assert results[section].get('status') != 'failed', results[section].get('traceback')
    speed = results['sim_speed']
    assert set(speed) >= {'controllers', 'perfect_vs_solve_ivp', 'imperfect_accuracy'}
    assert {'perfect', 'imperfect', 'compiled', 'imperfect_compiled'} <= set(
        speed['controllers']['angular_momentum'])
    assert 'rtf_best' in speed['controllers']['angular_momentum']['perfect']
    for case in ('compiled', 'imperfect_compiled'):  # repeated runs, CPU time and first runs
        compiled = speed['controllers']['lqr'][case]
        assert compiled['status'] == 'skipped' or {'rtf_best', 'rtf_cpu_best',
                                                   'rtf_first_best'} <= set(compiled)
    assert 'imperfect first' in printed
    steps = results['step_cost']['controllers']['angular_momentum']
    assert {'steady', 'new_setpoint', 'trajectory'} <= set(steps)
    assert {'sim_perfect', 'sim_imperfect', 'bag'} <= set(results['scaling'])
    assert results['peer']['drake']['status'] in ('ok', 'skipped')
    assert set(results['targets']) >= {'perfect_faster_than_drake', 'imperfect_rtf',
                                       'imperfect_accuracy', 'am_step_with_gains',
                                       'compiled_imperfect_rtf'}


@pytest.mark.os_level
@pytest.mark.ros
def test_the_ros_benchmark_smoke_run_writes_every_case(tmp_path: Path) -> None:
    """bench/ros_lockstep.py --smoke: ring, graph and real-time cases, each with its figures."""
    out = tmp_path / 'ros.json'
    script = Path(__file__).resolve().parents[1] / 'bench' / 'ros_lockstep.py'
    done = subprocess.run([sys.executable, '-P', str(script), '--smoke', '--json', str(out)],
                          capture_output=True, text=True, timeout=300, check=False)
    assert done.returncode == 0, done.stderr[-2000:]
    results = json.loads(out.read_text(encoding='utf-8'))
    assert set(results['ring']) == {'separate processes', 'single process'}
    assert all(ring['laps_per_s'] > 0 for ring in results['ring'].values())
    assert len(results['graph']) == 4
    for case in results['graph'].values():
        assert case['fault'] == ''
        assert case['steps'] == 301
        assert case['rtf'] > 0
    for case in results['realtime_cases'].values():  # on the wall clock: how far it gets
        assert 0 < case['steps'] <= 501                 # depends on the machine's load
        assert 0.0 <= case['late_or_missing_fraction'] <= 1.0
        assert {'latency_p50_ms', 'latency_p99_ms', 'latency_max_ms', 'late'} <= set(case)
    assert 'bare ring, single process' in done.stdout
