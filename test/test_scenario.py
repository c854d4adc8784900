"""Scenario files and command profiles: the shipped experiments load, bad files name their field."""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import pytest
import yaml

from balancer_bringup_scripts.fields import ScenarioError
from balancer_bringup_scripts.profile import CommandProfile, Segment
from balancer_bringup_scripts.scenario import load_scenario, parse_scenario, shipped_scenarios
from balancer_plant.errors import BalancerError
from balancer_plant.model import TABLE1_SIMULATOR, RobotModel

BASE: dict[str, Any] = {
    'duration': 2.0,
    'initial_state': {'q2': '-90 deg'},
    'command': [{'at': 0.0, 'step': '0 deg'}],
}


def with_changes(**changes: Any) -> dict[str, Any]:
    """BASE with top-level fields replaced."""
    return {**BASE, **changes}


def test_every_shipped_scenario_loads() -> None:
    names = set(shipped_scenarios())
    assert {'straighten', 'crouch', 'track', 'poles'} <= names
    for name in names:
        scenario = load_scenario(name)
        assert scenario.duration > 0
        assert scenario.description


def test_straighten_is_fig3() -> None:
    scenario = load_scenario('straighten')
    assert scenario.initial_state.q2 == pytest.approx(-math.pi / 2)
    assert scenario.initial_state.q1 == pytest.approx(RobotModel(TABLE1_SIMULATOR)
                                                      .balanced_q1(-math.pi / 2))
    assert scenario.command(0.0).q2 == 0.0
    assert scenario.controller == 'angular_momentum'
    assert scenario.controller_params == {'pole': 7.0}
    assert scenario.controller_model == scenario.robot == TABLE1_SIMULATOR


def test_poles_scenario_sweeps_the_pole() -> None:
    sweep = load_scenario('poles').sweep
    assert sweep is not None
    assert sweep[0] == 'pole'
    assert len(sweep[1]) >= 3


def test_profile_steps_ramps_sines_and_points() -> None:
    profile = CommandProfile(-1.0, [
        Segment('step', 1.0, value=0.0),
        Segment('ramp', 2.0, value=1.0, duration=2.0),
        Segment('sine', 5.0, amplitude=0.5, frequency=0.25, duration=4.0),
        Segment('points', 10.0, duration=2.0, points=((1.0, 0.0), (2.0, 0.5))),
    ])
    assert profile(0.5).q2 == -1.0
    assert profile(1.5).q2 == 0.0
    assert profile(1.5).is_setpoint
    ramp = profile(3.0)
    assert (ramp.q2, ramp.q2_dot) == pytest.approx((0.5, 0.5))
    assert profile(4.5).q2 == pytest.approx(1.0)
    assert profile(4.5).q2_dot == 0.0
    sine = profile(6.0)  # a quarter period in: top of the sine, velocity zero
    assert sine.q2 == pytest.approx(1.5)
    assert sine.q2_dot == pytest.approx(0.0, abs=1e-12)
    assert sine.q2_ddot == pytest.approx(-0.5 * (2 * math.pi * 0.25) ** 2)
    assert profile(9.5).q2 == pytest.approx(1.0)  # after four seconds: back to the start value
    assert profile(10.5).q2 == pytest.approx(0.5)
    assert profile(10.5).q2_dot == pytest.approx(-1.0)
    assert profile(11.5).q2 == pytest.approx(0.25)
    assert profile(20.0).q2 == pytest.approx(0.5)


def test_profile_derivatives_are_the_derivatives() -> None:
    profile = CommandProfile(0.0, [Segment('sine', 0.0, amplitude=0.4, frequency=0.3,
                                           duration=10.0)])
    h = 1e-6
    for t in (0.3, 1.7, 4.2):
        ref = profile(t)
        assert ref.q2_dot == pytest.approx((profile(t + h).q2 - profile(t - h).q2) / (2 * h),
                                           rel=1e-5)
        assert ref.q2_dddot == pytest.approx(
            (profile(t + h).q2_ddot - profile(t - h).q2_ddot) / (2 * h), rel=1e-5)


def test_angles_accept_degrees_and_radians() -> None:
    scenario = parse_scenario(with_changes(initial_state={'q2': -1.2},
                                           command=[{'at': 0, 'step': '30 deg'}]))
    assert scenario.initial_state.q2 == -1.2
    assert scenario.command(0.1).q2 == pytest.approx(math.radians(30))


@pytest.mark.parametrize(('data', 'message'), [
    (with_changes(duration=-1), 'duration: must be > 0'),
    (with_changes(duration='long'), 'duration: expected a number'),
    (with_changes(durration=1), 'unknown field.*durration'),
    (with_changes(initial_state={'q2': '90 degrees'}), 'initial_state.q2: expected an angle'),
    (with_changes(initial_state={'q2': '-90 deg', 'q3': 0}), 'initial_state: unknown.*q3'),
    (with_changes(command=[{'at': 0, 'step': 'x deg'}]), r'command\[0\].step'),
    (with_changes(command=[{'at': 0}]), r'command\[0\]: needs exactly one of'),
    (with_changes(command=[{'at': 0, 'step': 0, 'ramp': 1, 'duration': 1}]), 'exactly one'),
    (with_changes(command=[{'at': 1.0, 'step': 0}, {'at': 0.5, 'step': 0.1}]),
     r'command\[1\].at: .*starts before'),
    (with_changes(command=[{'at': 5.0, 'step': 0}]), 'not before the end of the run'),
    (with_changes(command=[{'at': 0, 'ramp': 0, 'duration': 0}]), r'command\[0\].duration'),
    (with_changes(command=[{'at': 0, 'points': [[1, 0], [0.5, 1]]}]), r'points\[1\]'),
    (with_changes(controller={'name': 'pid'}), 'controller.name: unknown controller'),
    (with_changes(controller={'params': {'pole': -3}}), 'pole'),
    (with_changes(controller={'params': {'pol': 3}}), 'unknown parameter.*pol'),
    (with_changes(controller={'model': 'table9'}), 'controller.model: unknown parameter set'),
    (with_changes(robot={'m1': -1}), 'm1 must be positive'),
    (with_changes(robot={'mass': 1}), 'unknown parameter.*mass'),
    (with_changes(control_period=0), 'control_period'),
    (with_changes(metrics={'tracking_window': [3, 1]}), 'tracking_window'),
    (with_changes(metrics={'step': 3}), 'metrics.step'),
    (with_changes(sweep={'parameter': 'pole', 'values': [5, -1]}), r'sweep.values\[1\]'),
    (with_changes(sweep={'parameter': 'gain', 'values': [5]}), 'sweep.parameter'),
    ([1, 2], 'expected a mapping'),
    # a required field missing
    ({key: value for key, value in BASE.items() if key != 'duration'},
     r'^duration: missing \(required\)'),
    (with_changes(command=[{'at': 0, 'ramp': 0.5}]), r'command\[0\].duration: missing'),
    (with_changes(command=[{'step': 0.5}]), r'command\[0\].at: missing'),
    # an unknown key in a nested section
    (with_changes(command=[{'at': 0, 'step': 0, 'hold': 1}]), r'command\[0\]: unknown.*hold'),
    (with_changes(controller={'name': 'lqr', 'gains': {}}), 'controller: unknown.*gains'),
    (with_changes(imperfections={'delayy': True}), 'imperfections: unknown.*delayy'),
    # a unit where the field takes a bare SI number, or a unit that is not an angle's
    (with_changes(duration='2 s'), "duration: expected a number in s, got '2 s'"),
    (with_changes(initial_state={'q2': 0, 'q1_dot': '10 deg/s'}),
     "initial_state.q1_dot: expected a number in rad/s, got '10 deg/s'"),
    (with_changes(command=[{'at': '500 ms', 'step': 0}]), r'command\[0\].at: expected a number'),
    (with_changes(initial_state={'q2': '90 grad'}), 'initial_state.q2: expected an angle'),
    (with_changes(robot={'m1': '0.5 kg'}), "m1 must be a number, got '0.5 kg'"),
    (with_changes(controller={'params': {'pole': '7 1/s'}}),
     "controller.params: angular_momentum: parameter pole must be a number, got '7 1/s'"),
])
def test_malformed_scenarios_name_the_offending_field(data: Any, message: str) -> None:
    with pytest.raises(ScenarioError, match=message):
        parse_scenario(data)


def test_load_scenario_errors_name_the_file(tmp_path: Path) -> None:
    with pytest.raises(ScenarioError, match='no scenario'):
        load_scenario('no_such_scenario')
    broken = tmp_path / 'broken.yaml'
    broken.write_text('duration: [1, 2\n', encoding='utf-8')
    with pytest.raises(ScenarioError, match=r'broken\.yaml: not valid YAML'):
        load_scenario(str(broken))
    bad = tmp_path / 'bad.yaml'
    bad.write_text(yaml.safe_dump(with_changes(duration=0)), encoding='utf-8')
    with pytest.raises(ScenarioError, match=r'bad.yaml: duration'):
        load_scenario(str(bad))


def test_user_robot_and_estimated_model() -> None:
    scenario = parse_scenario(with_changes(
        robot={'m2': 0.2},
        controller={'model': 'table1_controller'}))
    assert scenario.robot.m2 == 0.2
    assert scenario.robot.m1 == TABLE1_SIMULATOR.m1
    assert scenario.controller_model.m1 == 0.44


def test_overrides_are_checked() -> None:
    scenario = load_scenario('straighten')
    assert scenario.with_overrides(pole=5.0).controller_params['pole'] == 5.0
    assert scenario.with_overrides(controller='angular_momentum_2012').controller == \
        'angular_momentum_2012'
    for bad in ({'pole': -1.0}, {'pole': math.nan}, {'controller': 'nope'},
                {'duration': 0.0}):
        with pytest.raises(BalancerError):
            scenario.with_overrides(**bad)
