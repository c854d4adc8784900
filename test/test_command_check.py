"""The plant's plausibility check of a hip command (issue 14, item 1), without ROS."""

from __future__ import annotations

import math

import pytest

from balancer_bringup_scripts.scenario import load_scenario
from balancer_bringup_scripts.sim import simulate
from balancer_plant.command_check import (
    MAX_HIP_TORQUE,
    MODE_TORQUE,
    MODE_VELOCITY,
    SERVO_MARGIN,
    STEP_WINDOW,
    CommandLimits,
    command_problem,
    servo_velocity_limit,
)
from balancer_plant.motor import ActuatorParameters

TORQUE = CommandLimits.for_plant(None)


@pytest.mark.parametrize(('mode', 'value', 'kind'), [
    (MODE_TORQUE, 1.39, ''), (MODE_TORQUE, -MAX_HIP_TORQUE, ''),
    (MODE_TORQUE, 1e300, 'beyond'), (MODE_TORQUE, 1.7e308, 'beyond'),
    (MODE_TORQUE, -math.inf, 'not finite'), (MODE_TORQUE, math.nan, 'not finite'),
    (MODE_VELOCITY, 0.1, 'mode'), (7, 0.1, 'mode'),
])
def test_values_and_modes(mode: int, value: float, kind: str) -> None:
    assert TORQUE.value_problem(mode, value, 3)[0] == kind


@pytest.mark.parametrize(('step', 'k', 'refused'), [
    (10, 10, False), (9, 10, False), (10 - STEP_WINDOW, 10 + 0, False),
    (11, 10, True), (2**64 - 1, 10, True), (0, STEP_WINDOW + 1, True),
])
def test_steps_outside_the_window_are_refused(step: int, k: int, refused: bool) -> None:
    step_problem, _ = command_problem(TORQUE, MODE_TORQUE, 0.0, step, k)
    assert bool(step_problem) == refused


def test_a_servo_plant_takes_velocities_within_its_range() -> None:
    limits = CommandLimits.for_plant(ActuatorParameters())
    reach = servo_velocity_limit(ActuatorParameters())
    assert reach == pytest.approx(48.0 * 274.0 * 2 * math.pi / 60 / 66)  # eq 27, Table 2
    assert limits.value_problem(MODE_VELOCITY, reach, 0) == ('', '')
    assert limits.value_problem(MODE_VELOCITY, 1.01 * SERVO_MARGIN * reach, 0)[0] == 'beyond'
    assert limits.value_problem(MODE_TORQUE, 0.1, 0)[0] == 'mode'


@pytest.mark.parametrize('controller', ['angular_momentum', 'lqr', 'berkemeier_fearing'])
def test_the_torque_limit_is_above_every_shipped_controllers_peak(controller: str) -> None:
    trace = simulate(load_scenario('crouch').with_overrides(controller=controller))
    assert float(abs(trace.torque).max()) < MAX_HIP_TORQUE
