"""One wiring for both runners: the offline simulator and the nodes build their stages from the
same descriptions (PlantSpec, SensorSpec, ControlSpec), so they cannot drift apart.

For every shipped scenario, perfect and with imperfections: the descriptions survive the trip
through the nodes' parameters (the params file the bringup writes, read back as a node reads it)
unchanged, and the stages built from either side run the same loop bit for bit.
"""

from __future__ import annotations

from dataclasses import replace
from typing import Any

import numpy as np
import pytest
import yaml

from balancer_bringup_scripts.graph_params import (
    CONTROLLER,
    PLANT,
    SENSORS,
    flat_keys,
    graph_params,
    params_yaml,
)
from balancer_bringup_scripts.scenario import Scenario, load_scenario, shipped_scenarios
from balancer_bringup_scripts.sim import build_stages, stage_specs
from balancer_control.control_stage import ControlStage
from balancer_control.sensor_stage import SensorStage
from balancer_control.stage_specs import (
    SENSOR_PARAMS,
    ControlSpec,
    SensorSpec,
    control_params,
)
from balancer_plant.noise import MeasurementNoise, TorqueNoise
from balancer_plant.plant_spec import PLANT_PARAMS, PlantSpec
from balancer_plant.plant_stage import PlantStage

STEPS = 400


def variants() -> list[tuple[str, Scenario]]:
    """Every shipped scenario as it is, and with every imperfection the graph models."""
    out = []
    for name in sorted(shipped_scenarios()):
        scenario = load_scenario(name).sweep_variants()[0][1]
        out.append((name, scenario))
        out.append((f'{name}-imperfect', scenario.with_imperfections(
            imperfect=True, passive_bias=0.0174)))
        noisy = replace(scenario.imperfections, noise=MeasurementNoise(1e-3, 2e-3, 0.01, 0.02, 7))
        if noisy.actuator is None:  # torque imperfections act on a torque command
            noisy = replace(noisy, torque_noise=TorqueNoise(0.05, 3), torque_response=0.6)
        out.append((f'{name}-noise', replace(scenario, imperfections=noisy)))
    return out


VARIANTS = variants()


def node_values(scenario: Scenario) -> dict[str, dict[str, Any]]:
    """Each node's parameter values as the node reads them: through the YAML params file."""
    mode = 'lockstep' if scenario.imperfections.link is None else 'realtime'
    text = params_yaml(graph_params(scenario, mode=mode))
    return {node: flat_keys(body['ros__parameters'], '')
            for node, body in yaml.safe_load(text).items()}


@pytest.mark.parametrize(('label', 'scenario'), VARIANTS, ids=[label for label, _ in VARIANTS])
def test_the_nodes_parameters_describe_the_same_stages(label: str, scenario: Scenario) -> None:
    del label
    specs = stage_specs(scenario)
    values = node_values(scenario)
    assert PlantSpec.from_values(values[PLANT]) == specs.plant
    assert SensorSpec.from_values(values[SENSORS]) == specs.sensors
    assert ControlSpec.from_values(values[CONTROLLER]) == specs.control


def run(plant: PlantStage, sensors: SensorStage, control: ControlStage, scenario: Scenario
        ) -> np.ndarray:
    """STEPS periods of the loop (the reference of t = 0 held): every state and command."""
    control.set_reference(scenario.command(0.0))
    rows = []
    for _ in range(STEPS):
        state = plant.state
        output = control.step(sensors.sample(state).estimate)
        plant.advance(output.command, scenario.control_period)
        rows.append((*state, output.torque, output.command))
    return np.array(rows)


@pytest.mark.parametrize(('label', 'scenario'), VARIANTS, ids=[label for label, _ in VARIANTS])
def test_simulate_and_the_nodes_build_stages_that_run_the_same(label: str,
                                                              scenario: Scenario) -> None:
    del label
    values = node_values(scenario)
    # The link between controller and plant is not a stage (the relay node's job on the graph).
    unlinked = replace(scenario, imperfections=replace(scenario.imperfections, link=None))
    offline = run(*build_stages(unlinked), scenario)
    graph = run(PlantSpec.from_values(values[PLANT]).build(),
                SensorSpec.from_values(values[SENSORS]).build(),
                ControlSpec.from_values(values[CONTROLLER]).build(), scenario)
    assert np.array_equal(offline, graph)


def test_the_node_tables_declare_every_value_of_a_description() -> None:
    scenario = load_scenario('crouch').with_imperfections(imperfect=True)
    specs = stage_specs(scenario)
    assert set(specs.plant.values()) == {param.name for param in PLANT_PARAMS}
    assert set(specs.sensors.values()) == {param.name for param in SENSOR_PARAMS}
    assert set(specs.control.values()) <= {param.name for param in control_params()}


def test_the_declared_defaults_describe_the_default_stages() -> None:
    """A node started with no parameters builds what the specs' defaults describe: Table 1's
    robot upright at rest, perfect sensors, the paper's controller."""
    def defaults(params: list[Any]) -> dict[str, Any]:
        return {param.name: param.default for param in params}
    assert PlantSpec.from_values(defaults(PLANT_PARAMS)) == PlantSpec()
    assert SensorSpec.from_values(defaults(SENSOR_PARAMS)) == SensorSpec()
    control = ControlSpec.from_values(defaults(control_params()))
    assert (control.controller, control.model, control.period) == ('angular_momentum',
                                                                  ControlSpec().model, 0.001)
