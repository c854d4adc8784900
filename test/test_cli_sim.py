"""``balancer-sim`` as a user runs it: the installed console script, its outputs and its errors."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

from balancer_bringup_scripts.bag import read_trace_bag
from balancer_bringup_scripts.metrics import compute_metrics
from balancer_bringup_scripts.scenario import load_scenario
from balancer_bringup_scripts.sim import simulate

SCRIPT = Path(sys.executable).parent / 'balancer-sim'
JSON_KEYS = {'settling_time_q2_s', 'settling_time_s', 'overshoot_q2_deg', 'wrong_way_q2_deg',
             'peak_torque_nm', 'steady_state_error_q1_deg', 'steady_state_error_q2_deg',
             'tracking_rms_q2_deg', 'tracking_max_q2_deg', 'fell'}


def balancer_sim(*args: str, cwd: Path) -> subprocess.CompletedProcess[str]:
    """Run the installed console script."""
    return subprocess.run([str(SCRIPT), *args], cwd=cwd, capture_output=True, text=True,
                          timeout=120, check=False)


def test_run_writes_table_plot_and_json_equal_to_the_library(tmp_path: Path) -> None:
    result = balancer_sim('run', 'straighten', '--out', 'o', '--json', 'm.json', cwd=tmp_path)
    assert result.returncode == 0, result.stderr
    assert 'settling time' in result.stdout
    png = tmp_path / 'o' / 'straighten.png'
    assert png.read_bytes()[:8] == b'\x89PNG\r\n\x1a\n'
    data = json.loads((tmp_path / 'm.json').read_text())
    assert set(data) >= JSON_KEYS
    expected = compute_metrics(simulate(load_scenario('straighten'))).as_dict()
    assert data == pytest.approx(expected)


def test_run_writes_a_bag_with_the_same_metrics(tmp_path: Path) -> None:
    result = balancer_sim('run', 'straighten', '--duration', '2', '--bag', 'b', '--json', 'm.json',
                          cwd=tmp_path)
    assert result.returncode == 0, result.stderr
    from_bag = compute_metrics(read_trace_bag(tmp_path / 'b')).as_dict()
    assert from_bag == pytest.approx(json.loads((tmp_path / 'm.json').read_text()))
    again = balancer_sim('run', 'straighten', '--bag', 'b', cwd=tmp_path)
    assert again.returncode == 2
    assert 'exists already' in again.stderr


def test_run_overrides_controller_pole_and_duration(tmp_path: Path) -> None:
    result = balancer_sim('run', 'crouch', '--controller', 'angular_momentum_2012',
                          '--pole', '6', '--duration', '2', '--json', 'm.json', cwd=tmp_path)
    assert result.returncode == 0, result.stderr
    data = json.loads((tmp_path / 'm.json').read_text())
    expected = compute_metrics(simulate(load_scenario('crouch').with_overrides(
        controller='angular_momentum_2012', pole=6.0, duration=2.0))).as_dict()
    assert data == pytest.approx(expected)
    assert data['settling_time_s'] is None  # the 2012 law needs > 4 s to crouch


def test_sweep_and_compare_write_one_overlay_and_a_json_list(tmp_path: Path) -> None:
    result = balancer_sim('run', 'poles', '--out', 'p', '--json', 'p.json', '--duration', '2',
                          cwd=tmp_path)
    assert result.returncode == 0, result.stderr
    rows = json.loads((tmp_path / 'p.json').read_text())
    assert [row['pole'] for row in rows] == [4.0, 5.5, 7.0, 8.5, 10.0]
    assert {row['controller'] for row in rows} == {'angular_momentum'}
    assert (tmp_path / 'p' / 'poles.png').is_file()
    result = balancer_sim('compare', 'straighten', '--controllers',
                          'angular_momentum,angular_momentum_2012', '--json', 'c.json',
                          '--out', 'c', cwd=tmp_path)
    assert result.returncode == 0, result.stderr
    rows = json.loads((tmp_path / 'c.json').read_text())
    assert [row['controller'] for row in rows] == ['angular_momentum', 'angular_momentum_2012']
    assert rows[0]['settling_time_s'] < rows[1]['settling_time_s']
    assert set(rows[0]) >= JSON_KEYS


def test_gains_prints_the_poles_at_minus_p(tmp_path: Path) -> None:
    result = balancer_sim('gains', '--q2d', '-90deg', '--pole', '5', cwd=tmp_path)
    assert result.returncode == 0, result.stderr
    assert 'q1d = 1.929630 rad' in result.stdout
    eigen_lines = [line for line in result.stdout.splitlines() if line.startswith('  -')]
    assert len(eigen_lines) == 4
    assert all(abs(float(line.split()[0]) + 5.0) < 0.01 for line in eigen_lines)


def test_list_names_the_paper_scenarios_and_controllers(tmp_path: Path) -> None:
    result = balancer_sim('list', cwd=tmp_path)
    assert result.returncode == 0
    for name in ('straighten', 'crouch', 'track', 'poles', 'angular_momentum',
                 'angular_momentum_2012'):
        assert name in result.stdout


@pytest.mark.parametrize(('args', 'message'), [
    (['run', 'nowhere'], 'no scenario'),
    (['run', 'straighten', '--controller', 'pid'], 'unknown controller'),
    (['run', 'straighten', '--pole', '-3'], 'pole'),
    (['run', 'straighten', '--pole', 'nan'], 'finite'),
    (['run', 'straighten', '--duration', '0'], 'duration'),
    (['gains', '--q2d', 'nan'], 'finite'),
    (['gains', '--q2d', 'up'], 'expected an angle'),
    (['gains', '--q2d', '2.5', '--controller', 'angular_momentum_2012'], 'pointing upward'),
    (['compare', 'straighten', '--controllers', ','], 'at least one'),
])
def test_bad_input_is_a_clear_error_with_exit_code_2(tmp_path: Path, args: list[str],
                                                      message: str) -> None:
    result = balancer_sim(*args, cwd=tmp_path)
    assert result.returncode == 2
    assert message in result.stderr
    assert 'Traceback' not in result.stderr


def test_malformed_scenario_file_names_the_field(tmp_path: Path) -> None:
    bad = tmp_path / 'bad.yaml'
    bad.write_text('duration: 2\ninitial_state: {q2: ninety}\n', encoding='utf-8')
    result = balancer_sim('run', str(bad), cwd=tmp_path)
    assert result.returncode == 2
    assert 'initial_state.q2' in result.stderr
    assert 'Traceback' not in result.stderr


def test_a_fall_is_reported_with_exit_code_1(tmp_path: Path) -> None:
    falling = tmp_path / 'fall.yaml'
    falling.write_text('duration: 3\ninitial_state: {q1: 60 deg, q2: 0}\n'
                       'controller: {params: {pole: 2}}\ncommand: [{at: 0, step: 0.1}]\n',
                       encoding='utf-8')
    result = balancer_sim('run', str(falling), '--json', 'f.json', cwd=tmp_path)
    assert result.returncode == 1
    assert 'FELL' in result.stderr
    assert json.loads((tmp_path / 'f.json').read_text())['fell'] is True


def test_help_explains_the_commands(tmp_path: Path) -> None:
    result = balancer_sim('--help', cwd=tmp_path)
    assert result.returncode == 0
    for word in ('run', 'compare', 'list', 'gains', 'examples'):
        assert word in result.stdout


def test_engines_give_the_same_metrics_perfect_and_imperfect(tmp_path: Path) -> None:
    pytest.importorskip('numba')
    for flags in ((), ('--imperfect', '--bias-deg', '1')):
        for engine in ('python', 'compiled'):
            result = balancer_sim('run', 'crouch', *flags, '--engine', engine, '--json',
                                  f'{engine}.json', cwd=tmp_path)
            assert result.returncode == 0, result.stderr
        assert (json.loads((tmp_path / 'python.json').read_text())
                == json.loads((tmp_path / 'compiled.json').read_text()))


def test_a_bad_engine_is_refused(tmp_path: Path) -> None:
    refused = balancer_sim('run', 'crouch', '--engine', 'fast', cwd=tmp_path)
    assert refused.returncode == 2
    assert 'engine' in refused.stderr
