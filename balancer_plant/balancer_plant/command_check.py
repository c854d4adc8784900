"""Is a hip command plausible? The plant's check of every /hip_command before it is used.

A command is refused (and the previous valid one kept) when its value is not finite or beyond
what the actuator can do, when it is in the wrong mode, or when its step number is outside a
small window around the plant's own step: such a command is no controller's answer to the state
the plant published, whoever sent it (issue 14). Pure: the plant node calls :func:`command_problem`
and keeps the node edit to the call site.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from balancer_plant.motor import ActuatorParameters

MAX_HIP_TORQUE = 10.0
"""Default bound on a torque command (N m): about 7 times the peak of the paper's straightening
(1.39 N m, Fig. 3) and above the peak of every shipped scenario with every shipped controller; a
torque beyond it is no balancing control law's answer (the real robot's motor could not give it
either: 34.8 mN m/A x 66:1 at 3.7 A stall is about 8.5 N m)."""
STEP_WINDOW = 1000
"""Default number of steps behind the plant's own a command may be (1 s at 1 kHz): far more
than the command watchdog (at most 51 periods) or the link relay's delay allow; a command is
never for a step the plant has not published yet."""
SERVO_MARGIN = 2.0
"""A velocity command may ask up to twice what the servo can reach (it saturates there anyway);
beyond, it is no command the servo loop could follow."""
MODE_TORQUE = 0
MODE_VELOCITY = 1
"""balancer_msgs/HipCommand modes (the message constants, repeated here without ROS)."""


def servo_velocity_limit(actuator: ActuatorParameters) -> float:
    """Fastest hip velocity the servo can reach (rad/s): the voltage limit over K_e, through the
    gearbox (eq 27 at steady state, no load); 20.9 rad/s for Table 2."""
    motor = actuator.motor
    return actuator.servo.voltage_limit / motor.back_emf_constant / actuator.gearbox.ratio


@dataclass(frozen=True)
class CommandLimits:
    """What the plant accepts on /hip_command."""

    mode: int = MODE_TORQUE
    """The mode this plant takes: torque, or velocity with the servo (Sect. 7.2 v)."""
    max_value: float = MAX_HIP_TORQUE
    """|value| at most this (N m for torque, rad/s for velocity)."""
    window: int = STEP_WINDOW
    """A command's step may be at most this many steps behind the plant's."""

    @classmethod
    def for_plant(cls, actuator: ActuatorParameters | None, max_torque: float = MAX_HIP_TORQUE,
                  window: int = STEP_WINDOW) -> CommandLimits:
        """The limits of a plant: torque commands, or velocity commands within the servo's
        range when it has an actuator."""
        if actuator is None:
            return cls(MODE_TORQUE, max_torque, window)
        return cls(MODE_VELOCITY, SERVO_MARGIN * servo_velocity_limit(actuator), window)

    def value_problem(self, mode: int, value: float, step: int) -> tuple[str, str]:
        """(kind, why) a command's mode or value is refused; ('', '') if neither is. The kind
        ('mode', 'not finite', 'beyond') groups repeated refusals into one streak."""
        if mode != self.mode:
            kind = 'velocity' if self.mode == MODE_VELOCITY else 'torque'
            return 'mode', (f'mode {mode} but this plant takes {kind} commands (step {step}; '
                            f'set velocity_command on the controller to match)')
        if not math.isfinite(value):
            return 'not finite', f'value {value} for step {step} is not finite'
        if abs(value) > self.max_value:
            unit = 'rad/s' if self.mode == MODE_VELOCITY else 'N m'
            return 'beyond', (f'value {value:g} {unit} for step {step} is beyond the '
                              f'actuator\'s {self.max_value:g} {unit}')
        return '', ''

    def step_problem(self, step: int, k: int) -> str:
        """Why a command's step number is refused at plant step ``k`` ('' if it is not)."""
        if step > k:
            return f'step {step} is ahead of the plant\'s step {k}: no state was published for it'
        if step < k - self.window:
            return f'step {step} is more than {self.window} steps behind the plant\'s step {k}'
        return ''


def command_problem(limits: CommandLimits, mode: int, value: float, step: int, k: int
                    ) -> tuple[str, tuple[str, str]]:
    """(why the step is refused, (kind, why) the value is refused): a command with a step
    problem is dropped; one with only a value problem stands for its step with the previous
    valid value."""
    return limits.step_problem(step, k), limits.value_problem(mode, value, step)
