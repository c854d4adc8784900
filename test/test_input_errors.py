"""Every file and size error is a clear ``error: ...`` naming the file or option, exit code 2,
before the run where it can be known before (issue 14, item 6); exit 1 only for a fall."""

from __future__ import annotations

import math
import re
from pathlib import Path
from typing import Any

import pytest
import yaml

from balancer_bringup_scripts.bag import read_trace_bag, write_trace_bag
from balancer_bringup_scripts.bag.repair import repair_bag
from balancer_bringup_scripts.cli_sim import main as balancer_sim
from balancer_bringup_scripts.fields import ScenarioError
from balancer_bringup_scripts.scenario import load_scenario, parse_scenario
from balancer_bringup_scripts.sim import simulate
from balancer_bringup_scripts.trace import MAX_STEPS
from balancer_control.gains import MAX_POLE, validate_pole
from balancer_plant.checks import Limits, check_number
from balancer_plant.errors import BalancerError, ParameterError
from balancer_plant.model import MAX_RATE, ROBOT_LIMITS, TABLE1_SIMULATOR, RobotParameters
from balancer_plant.parameters import Param

BASE: dict[str, Any] = {'duration': 0.2, 'initial_state': {'q2': '-90 deg'},
                        'command': [{'at': 0.0, 'step': '0 deg'}]}
NOT_UTF8 = b'duration: 2\nname: \xff\xfe caf\xe9\n'


def run_sim(capsys: pytest.CaptureFixture[str], *args: str) -> tuple[int, str, str]:
    """balancer-sim in this process: (exit code, stdout, stderr)."""
    code = balancer_sim(list(args))
    out, err = capsys.readouterr()
    return code, out, err


def scenario_file(tmp_path: Path, **changes: Any) -> str:
    """A small scenario file with ``changes`` over BASE."""
    path = tmp_path / 'scenario.yaml'
    path.write_text(yaml.safe_dump({**BASE, **changes}), encoding='utf-8')
    return str(path)


# --- one range check --------------------------------------------------------------------------

def test_one_range_check_serves_fields_params_robot_and_pole() -> None:
    limits = Limits(0.0, 10.0, exclusive_minimum=True, unit='s')
    assert [limits.problem(v) for v in (5, 0.0, 11, math.nan, '5', True)] == \
        ['', 'low', 'high', 'finite', 'type', 'type']
    with pytest.raises(ParameterError, match=r'x = 11 s is outside \(0, 10\] s'):
        check_number('x', 11, minimum=0.0, exclusive_minimum=True, maximum=10.0, unit='s')
    assert 'outside' in Param('p', 1.0, 's', 'a period', minimum=0.0, maximum=10.0).problem(11.0)
    with pytest.raises(ParameterError, match='pole = 1e\\+300 1/s is outside'):
        validate_pole(1e300)
    assert validate_pole(MAX_POLE) == MAX_POLE
    for name, value in TABLE1_SIMULATOR.as_dict().items():
        assert ROBOT_LIMITS[name].problem(value) == '', name  # Table 1 is inside every range


@pytest.mark.parametrize(('changes', 'message'), [
    pytest.param({'initial_state': {'q2': 0, 'q1_dot': 1e300}},
                 f'initial_state.q1_dot: must be <= {MAX_RATE:g} rad/s', id='q1_dot-1e300'),
    pytest.param({'robot': {'g': 1e300}}, 'robot parameter g = 1e+300 m/s^2 is outside',
                 id='g-1e300'),
    pytest.param({'robot': {'m1': 1e300}}, 'robot parameter m1 = 1e+300 kg is outside',
                 id='m1-1e300'),
    pytest.param({'control_period': 1e-9}, 'steps, more than', id='period-1e-9'),
    pytest.param({'duration': 0.001, 'control_period': 0.01, 'command': []},
                 'shorter than one control period', id='period-over-duration'),
    pytest.param({'name': '../../x'}, "name: '../../x' is not a plain file name", id='dot-dot'),
    pytest.param({'name': 'a/b'}, 'is not a plain file name', id='slash'),
])
def test_out_of_range_scenarios_are_refused_naming_the_field(changes: dict[str, Any],
                                                             message: str) -> None:
    with pytest.raises(ScenarioError, match=re.escape(message)):
        parse_scenario({**BASE, **changes})


def test_a_robot_parameter_out_of_range_is_refused_by_the_dataclass() -> None:
    with pytest.raises(ParameterError, match='m1 must be positive'):
        RobotParameters(**{**TABLE1_SIMULATOR.as_dict(), 'm1': -1.0})
    with pytest.raises(ParameterError, match='I2 = 100000 kg m\\^2 is outside'):
        RobotParameters(**{**TABLE1_SIMULATOR.as_dict(), 'I2': 1e5})


def test_duration_beyond_the_step_limit_is_refused_before_the_run(
        capsys: pytest.CaptureFixture[str], tmp_path: Path,
        monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.chdir(tmp_path)
    code, out, err = run_sim(capsys, 'run', 'straighten', '--duration', '1e9')
    assert code == 2
    assert err.startswith('error: --duration')
    assert f'{MAX_STEPS:,}' in err
    assert 'Traceback' not in err
    assert not out


# --- files ------------------------------------------------------------------------------------

def test_a_non_utf8_scenario_names_the_file(capsys: pytest.CaptureFixture[str],
                                            tmp_path: Path) -> None:
    path = tmp_path / 'latin1.yaml'
    path.write_bytes(NOT_UTF8)
    code, _, err = run_sim(capsys, 'run', str(path))
    assert code == 2
    assert f'{path}' in err
    assert 'not UTF-8' in err


def test_duplicate_yaml_keys_are_refused(tmp_path: Path) -> None:
    path = tmp_path / 'dup.yaml'
    path.write_text('duration: 2\nduration: 3\n', encoding='utf-8')
    with pytest.raises(ScenarioError, match="duplicate key 'duration'"):
        load_scenario(str(path))
    path.write_text('duration: 2\nrobot: {m1: 0.5, m1: 0.6}\n', encoding='utf-8')
    with pytest.raises(ScenarioError, match="duplicate key 'm1'"):
        load_scenario(str(path))


def test_a_non_utf8_trajectory_file_names_the_option(tmp_path: Path) -> None:
    from balancer_bringup_scripts.ros.cli_cmd import trajectory_from_file  # noqa: PLC0415

    path = tmp_path / 'trajectory.yaml'
    path.write_bytes(NOT_UTF8)
    with pytest.raises(ScenarioError, match=r'--file .*not UTF-8'):
        trajectory_from_file(path)


# --- output paths, checked before the run ------------------------------------------------------

@pytest.mark.parametrize(('option', 'target', 'message'), [
    pytest.param('--out', '/proc/x', '--out: cannot write in /proc/x', id='out-proc'),
    pytest.param('--out', 'FILE', 'exists and is not a folder', id='out-file'),
    pytest.param('--json', '/dev/full', '--json: /dev/full is not a regular file', id='json-full'),
    pytest.param('--json', 'DIR', 'is a folder, not a file', id='json-dir'),
    pytest.param('--bag', '/proc/x', '--bag: cannot write in /proc', id='bag-proc'),
])
def test_unusable_outputs_are_refused_before_the_run(
        capsys: pytest.CaptureFixture[str], tmp_path: Path, monkeypatch: pytest.MonkeyPatch,
        option: str, target: str, message: str) -> None:
    monkeypatch.chdir(tmp_path)
    (tmp_path / 'FILE').write_text('x', encoding='utf-8')
    (tmp_path / 'DIR').mkdir()
    ran: list[object] = []
    monkeypatch.setattr('balancer_bringup_scripts.cli_sim.simulate',
                        lambda *a, **k: ran.append(a))
    code, out, err = run_sim(capsys, 'run', scenario_file(tmp_path), option, target)
    assert code == 2
    assert message in err
    assert err.startswith('error: ')
    assert not ran  # refused before the run, not after it
    assert not out


def test_a_bad_watchdog_is_reported_as_watchdog(capsys: pytest.CaptureFixture[str],
                                                tmp_path: Path) -> None:
    code, _, err = run_sim(capsys, 'run', scenario_file(tmp_path), '--watchdog', '-1')
    assert code == 2
    assert 'error: --watchdog' in err
    assert '--bias-deg' not in err


# --- bringup: refused before any node starts --------------------------------------------------

def bringup_prepare(*argv: str) -> Any:
    """balancer-bringup's prepare() of a command line."""
    from balancer_bringup_scripts.ros import bringup  # noqa: PLC0415

    return bringup.prepare(bringup.build_parser().parse_args(list(argv)))


def test_bringup_refuses_a_sweep() -> None:
    with pytest.raises(ScenarioError, match=r'poles sweeps pole over .* offline'):
        bringup_prepare('poles', '--no-bag')


def test_bringup_params_with_an_unknown_key_or_a_bad_value(tmp_path: Path) -> None:
    params = tmp_path / 'params.yaml'
    params.write_text('plant: {ros__parameters: {no_such: 1}}\n', encoding='utf-8')
    with pytest.raises(ScenarioError, match="node plant has no parameter 'no_such'"):
        bringup_prepare('straighten', '--no-bag', '--params', str(params))
    params.write_text('plant: {ros__parameters: {initial: {q1_dot: 1.0e+300}}}\n',
                      encoding='utf-8')
    with pytest.raises(ScenarioError, match=r'initial\.q1_dot = 1e\+300'):
        bringup_prepare('straighten', '--no-bag', '--params', str(params))
    params.write_bytes(NOT_UTF8)
    with pytest.raises(ScenarioError, match=r'--params: .* is not UTF-8'):
        bringup_prepare('straighten', '--no-bag', '--params', str(params))


def test_bringup_checks_its_outputs_before_the_run(tmp_path: Path) -> None:
    with pytest.raises(BalancerError, match='--bag: cannot write in /proc'):
        bringup_prepare('straighten', '--bag', '/proc/x/bag')
    with pytest.raises(BalancerError, match='--json: /dev/full is not a regular file'):
        bringup_prepare('straighten', '--no-bag', '--json', '/dev/full')
    with pytest.raises(BalancerError, match='--watchdog'):
        bringup_prepare('straighten', '--no-bag', '--watchdog', 'nan')
    with pytest.raises(BalancerError, match=r'--nice must be in -20\.\.19, got 30'):
        bringup_prepare('straighten', '--no-bag', '--nice', '30')
    with pytest.raises(BalancerError, match=r'--fifo must be 0 \(off\) or in 1\.\.99, got 100'):
        bringup_prepare('straighten', '--no-bag', '--mode', 'realtime', '--fifo', '100')
    with pytest.raises(BalancerError, match='--fifo is for --mode realtime'):
        bringup_prepare('straighten', '--no-bag', '--fifo', '10')


# --- repair -----------------------------------------------------------------------------------

def cut_bag(folder: Path) -> Path:
    """A bag whose MCAP file is cut at 70 % and has no metadata.yaml."""
    bag = write_trace_bag(simulate(load_scenario('straighten').with_overrides(duration=2.0)),
                          folder)
    mcap = next(bag.glob('*.mcap'))
    data = mcap.read_bytes()
    mcap.write_bytes(data[: len(data) * 7 // 10])
    (bag / 'metadata.yaml').unlink()
    return mcap


def test_a_second_repair_keeps_every_earlier_file(tmp_path: Path) -> None:
    mcap = cut_bag(tmp_path / 'bag')
    original = mcap.read_bytes()
    repair_bag(mcap.parent)
    first = mcap.read_bytes()
    report = repair_bag(mcap.parent)  # again, on the repaired bag
    damaged = mcap.with_name(mcap.name + '.damaged')
    assert damaged.read_bytes() == original  # the original cut file is still there
    assert mcap.with_name(mcap.name + '.damaged.2').read_bytes() == first
    assert (mcap.parent / 'metadata.yaml.damaged').is_file()
    assert 'damaged.2' in report
    assert len(read_trace_bag(mcap.parent)) > 0


def test_repair_skips_a_channel_whose_schema_is_not_utf8(tmp_path: Path) -> None:
    mcap = cut_bag(tmp_path / 'bag')
    data = bytearray(mcap.read_bytes())
    # The /run_info schema (std_msgs/String: 'string data') becomes a type the reader does not
    # know, defined by bytes that are not UTF-8; every record keeps its length.
    at = data.find(b'string data')
    assert at > 0
    data[at:at + 6] = b'\xff\xfe\xfd\xfc\xfb\xfa'
    data = bytearray(bytes(data).replace(b'std_msgs/msg/String', b'std_msgs/msg/Strinx'))
    mcap.write_bytes(bytes(data))
    report = repair_bag(mcap.parent)
    assert any(line.split()[:2] == ['/run_info', 'skipped:'] and 'Strinx' in line
               for line in report.splitlines())
    assert len(read_trace_bag(mcap.parent)) > 0


def test_bringup_params_of_the_wrong_type_are_refused(tmp_path: Path) -> None:
    params = tmp_path / 'params.yaml'
    params.write_text('plant: {ros__parameters: {duration: long}}\n', encoding='utf-8')
    with pytest.raises(ScenarioError, match=r"duration must be a number .*got 'long'"):
        bringup_prepare('straighten', '--no-bag', '--params', str(params))
