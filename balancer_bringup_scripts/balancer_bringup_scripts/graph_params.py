"""A scenario as the ROS graph's parameters: {node name: {parameter: value}}, and its YAML file.

The nodes get their whole configuration from these parameters (robot, initial state, period,
imperfections, controller and gains, command profile), so the graph runs the same loop as
:func:`balancer_bringup_scripts.sim.simulate`. A scenario with link faults adds the relay node
``link`` (real-time mode only). Pure: no rclpy.
"""

from __future__ import annotations

import json
from typing import Any

import yaml

from balancer_bringup_scripts.fields import ScenarioError, load_yaml
from balancer_bringup_scripts.profile import CommandProfile
from balancer_bringup_scripts.reference_plan import SINE_SPACING
from balancer_bringup_scripts.scenario import Scenario
from balancer_bringup_scripts.sim import stage_specs

PLANT = 'plant'
SENSORS = 'sensors'
CONTROLLER = 'controller'
REFERENCE = 'reference'
NODES = (PLANT, SENSORS, CONTROLLER, REFERENCE)
"""Node names of the graph (also the keys of the params file)."""
LINK = 'link'
"""The relay node between controller and plant, in the graph only with link faults."""
MODES = ('lockstep', 'realtime')
COMMAND_TIMEOUT = 5.0
"""Default bound (s, wall clock) on the plant's wait for a step's command in lockstep."""

GraphParams = dict[str, dict[str, Any]]


def graph_params(scenario: Scenario, *, mode: str = 'lockstep',
                 command_timeout: float = COMMAND_TIMEOUT, run_forever: bool = False,
                 sine_spacing: float = SINE_SPACING) -> GraphParams:
    """Every node's parameters for a run of ``scenario``; ``run_forever`` ignores its duration."""
    if mode not in MODES:
        raise ScenarioError(f'--mode: {mode!r} is not one of {", ".join(MODES)}')
    imperfect = scenario.imperfections
    if imperfect.link is not None and mode != 'realtime':
        raise ScenarioError('link faults (--link-delay, --link-loss) need --mode realtime: in '
                            'lockstep the plant waits for every command, so one lost command '
                            'stops the run')
    specs = stage_specs(scenario)
    plant: dict[str, Any] = {
        'mode': mode, 'control_period': float(scenario.control_period),
        'duration': 0.0 if run_forever else float(scenario.duration),
        'command_timeout': float(command_timeout),
        'command_watchdog': float(imperfect.command_watchdog),
        **specs.plant.values(),
    }
    # Real time: fresh states over a queue, so a node that fell behind answers the present step.
    # Not for observing sensors: a Harnefors-Nee observer is a per-sample filter, fed every
    # k-th sample it would integrate k periods as one; they read every state (cheap) instead.
    latest = {'latest_only': True} if mode == 'realtime' else {}
    observing = specs.sensors.observer_rho is not None
    sensors: dict[str, Any] = {**specs.sensors.values(), **({} if observing else latest)}
    controller: dict[str, Any] = {**specs.control.values(), **latest}
    reference = {'initial': float(scenario.command.initial),
                 'segments': segments_json(scenario.command),
                 'sine_spacing': float(sine_spacing)}
    params = {PLANT: plant, SENSORS: sensors, CONTROLLER: controller, REFERENCE: reference}
    if imperfect.link is not None:
        link = imperfect.link
        params[LINK] = {'delay': float(link.delay), 'loss': float(link.loss),
                        'seed': int(link.seed)}
        plant['clock_every'] = 1  # the relay releases commands on the plant's /clock
        plant['closed_loop_start'] = False  # ... so step 0's command waits for the clock to run
    return params


def segments_json(profile: CommandProfile) -> str:
    """The profile's segments as the JSON list of a scenario's ``command:`` (angles in rad)."""
    items: list[dict[str, Any]] = []
    for segment in profile.segments:
        item: dict[str, Any] = {'at': segment.at}
        if segment.kind == 'step':
            item['step'] = segment.value
        elif segment.kind == 'ramp':
            item.update(ramp=segment.value, duration=segment.duration)
        elif segment.kind == 'sine':
            item.update(sine=segment.amplitude, frequency=segment.frequency,
                        duration=segment.duration)
        else:
            item['points'] = [[t, value] for t, value in segment.points]
        items.append(item)
    return json.dumps(items)


def nested(flat: dict[str, Any]) -> dict[str, Any]:
    """``{'a.b': 1}`` as ``{'a': {'b': 1}}`` (the layout of ROS params files)."""
    out: dict[str, Any] = {}
    for name, value in flat.items():
        *parents, leaf = name.split('.')
        level = out
        for part in parents:
            level = level.setdefault(part, {})
        level[leaf] = value
    return out


def params_yaml(params: GraphParams) -> str:
    """The ROS 2 params file (``--ros-args --params-file``) of :func:`graph_params`' output."""
    return yaml.safe_dump({node: {'ros__parameters': nested(values)}
                           for node, values in params.items()}, sort_keys=True)


def read_params_yaml(text: str, where: str) -> GraphParams:
    """A params file back as flat {node: {param: value}}, for --params overrides."""
    data = load_yaml(text, where)
    if not isinstance(data, dict):
        raise ScenarioError(f'{where}: expected {{node: {{ros__parameters: {{...}}}}}}')
    out: GraphParams = {}
    for node, body in data.items():
        node_name = str(node).strip('/')
        if node_name not in (*NODES, LINK):
            raise ScenarioError(f'{where}: unknown node {node!r}; the graph has '
                                f'{", ".join((*NODES, LINK))}')
        if not isinstance(body, dict) or not isinstance(body.get('ros__parameters'), dict):
            raise ScenarioError(f'{where}: {node}: expected a ros__parameters mapping')
        out[node_name] = flat_keys(body['ros__parameters'], '')
    return out


def flat_keys(tree: dict[str, Any], prefix: str) -> dict[str, Any]:
    """The inverse of :func:`nested`."""
    out: dict[str, Any] = {}
    for key, value in tree.items():
        name = f'{prefix}{key}'
        if isinstance(value, dict):
            out.update(flat_keys(value, name + '.'))
        else:
            out[name] = value
    return out


def merged(params: GraphParams, overrides: GraphParams) -> GraphParams:
    """``params`` with ``overrides`` laid over them node by node."""
    return {node: {**values, **overrides.get(node, {})} for node, values in params.items()}
