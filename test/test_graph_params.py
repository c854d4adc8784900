"""Scenario -> the graph's parameters and params file (pure, no rclpy)."""

from __future__ import annotations

import json
import math
from importlib.metadata import distribution

import pytest
import yaml

from balancer_bringup_scripts.fields import ScenarioError
from balancer_bringup_scripts.graph_params import (
    CONTROLLER,
    LINK,
    NODES,
    PLANT,
    REFERENCE,
    SENSORS,
    graph_params,
    merged,
    params_yaml,
    read_params_yaml,
)
from balancer_bringup_scripts.scenario import load_scenario, parse_command
from balancer_control.registry import CONTROLLERS, ENTRY_POINT_GROUP
from balancer_plant.link_faults import LinkParameters
from balancer_plant.model import RobotParameters
from balancer_plant.motor import ActuatorParameters
from balancer_plant.param_tree import flatten, rebuild


def test_perfect_scenario_params() -> None:
    scenario = load_scenario('straighten')
    params = graph_params(scenario)
    assert set(params) == set(NODES)
    plant = params[PLANT]
    assert plant['mode'] == 'lockstep'
    assert plant['duration'] == scenario.duration
    assert plant['control_period'] == scenario.control_period
    assert plant['robot.m1'] == scenario.robot.m1
    assert plant['initial.q2'] == scenario.initial_state.q2
    assert plant['actuator.enabled'] is False
    assert plant['delay'] is False
    assert params[SENSORS]['encoders.enabled'] is False
    assert params[SENSORS]['observer.enabled'] is False
    controller = params[CONTROLLER]
    assert controller['controller'] == 'angular_momentum'
    assert controller['angular_momentum.pole'] == scenario.controller_params['pole']
    assert controller['velocity_command'] is False
    segments = json.loads(params[REFERENCE]['segments'])
    profile = parse_command(segments, params[REFERENCE]['initial'])
    assert [s.kind for s in profile.segments] == [s.kind for s in scenario.command.segments]


def test_imperfect_scenario_params_rebuild_the_same_dataclasses() -> None:
    scenario = load_scenario('straighten_imperfect')
    params = graph_params(scenario, mode='realtime', run_forever=True)
    plant, sensors, controller = params[PLANT], params[SENSORS], params[CONTROLLER]
    assert plant['mode'] == 'realtime'
    assert plant['duration'] == 0.0
    assert plant['delay'] is True
    assert plant['actuator.enabled'] is True
    assert rebuild(ActuatorParameters, plant, 'actuator') == scenario.imperfections.actuator
    assert rebuild(RobotParameters, plant, 'robot') == scenario.robot
    assert rebuild(RobotParameters, controller, 'model') == scenario.controller_model
    assert controller['velocity_command'] is True
    encoders = scenario.imperfections.encoders
    assert encoders is not None
    assert sensors['encoders.q2.counts_per_rev'] == encoders[1].counts_per_rev
    assert sensors['observer.rho'] == scenario.imperfections.observer_rho
    assert all(isinstance(v, float) for k, v in plant.items()
               if k.startswith(('robot.', 'initial.')))  # ROS doubles refuse ints


def test_every_profile_kind_survives_the_segments_json() -> None:
    scenario = load_scenario('track')
    reference = graph_params(scenario)[REFERENCE]
    profile = parse_command(json.loads(reference['segments']), reference['initial'])
    for k in range(0, 40001, 7):
        t = k * 0.001
        assert profile(t) == scenario.command(t)


def test_params_yaml_round_trip_and_layout() -> None:
    params = graph_params(load_scenario('crouch_imperfect'))
    text = params_yaml(params)
    data = yaml.safe_load(text)
    assert data[PLANT]['ros__parameters']['robot']['m1'] == params[PLANT]['robot.m1']
    assert read_params_yaml(text, 'x') == params


def test_overrides_and_bad_files() -> None:
    params = graph_params(load_scenario('straighten'))
    text = '/controller:\n  ros__parameters:\n    angular_momentum:\n      pole: 5.0\n'
    changed = merged(params, read_params_yaml(text, 'f.yaml'))
    assert changed[CONTROLLER]['angular_momentum.pole'] == 5.0
    assert changed[PLANT] == params[PLANT]
    with pytest.raises(ScenarioError, match="unknown node 'ctrl'"):
        read_params_yaml('ctrl:\n  ros__parameters: {a: 1}\n', 'f.yaml')
    with pytest.raises(ScenarioError, match='ros__parameters'):
        read_params_yaml('plant: {a: 1}\n', 'f.yaml')
    with pytest.raises(ScenarioError, match='--mode'):
        graph_params(load_scenario('straighten'), mode='fast')


def test_flatten_rebuild_round_trip_and_bad_value_names_the_field() -> None:
    actuator = ActuatorParameters()
    flat = flatten(actuator, 'actuator')
    assert flat['actuator.motor.resistance'] == actuator.motor.resistance
    assert rebuild(ActuatorParameters, flat, 'actuator') == actuator
    with pytest.raises(Exception, match=r'gearbox\.efficiency'):
        rebuild(ActuatorParameters, dict(flat, **{'actuator.gearbox.efficiency': 1.5}),
                'actuator')
    robot = flatten(load_scenario('straighten').robot, 'robot')
    with pytest.raises(Exception, match=r'm1 must be positive'):
        rebuild(RobotParameters, dict(robot, **{'robot.m1': -1.0}), 'robot')
    assert not math.isnan(robot['robot.m1'])


def test_one_console_script_per_shipped_controller() -> None:
    """Every law balancer_control registers has its preset console script `<name>_controller`."""
    dist = distribution('balancer_control')
    shipped = {p.name for p in dist.entry_points if p.group == ENTRY_POINT_GROUP}
    scripts = {p.name for p in dist.entry_points if p.group == 'console_scripts'}
    assert len(shipped) == 6
    assert shipped <= set(CONTROLLERS)
    assert {f'{name}_controller' for name in shipped} <= scripts


def test_a_link_relay_gets_the_plants_clock_every_step() -> None:
    """The relay releases delayed commands on /clock: at the default 100 Hz a 2 ms delay would
    round to 10 ms, so a scenario with a link has the plant publish /clock every step."""
    scenario = load_scenario('straighten')
    assert 'clock_every' not in graph_params(scenario)[PLANT]  # the node's default (10)
    linked = scenario.with_imperfections(link=LinkParameters(delay=0.002))
    params = graph_params(linked, mode='realtime')
    assert params[PLANT]['clock_every'] == 1
    assert params[LINK]['delay'] == pytest.approx(0.002)


@pytest.mark.parametrize(('name', 'sensors_latest'), [('straighten', True),
                                                      ('straighten_imperfect', False)])
def test_real_time_readers_take_the_newest_state_except_observing_sensors(
        name: str, sensors_latest: bool) -> None:
    """Real time: the controller reads the newest estimate (keep last 1); so do stateless
    sensors, but sensors with Harnefors-Nee observers read every state (a per-sample filter fed
    every k-th sample would integrate k periods as one). Lockstep keeps every queue deep."""
    scenario = load_scenario(name)
    realtime = graph_params(scenario, mode='realtime')
    assert realtime[CONTROLLER]['latest_only'] is True
    assert realtime[SENSORS].get('latest_only', False) is sensors_latest
    assert realtime[SENSORS]['observer.enabled'] is not sensors_latest
    lockstep = graph_params(scenario)
    assert 'latest_only' not in lockstep[CONTROLLER]
    assert 'latest_only' not in lockstep[SENSORS]
