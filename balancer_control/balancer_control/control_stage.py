"""Stage (c) of the loop: reference + state estimate -> the command sent to the plant (Fig. 7).

The control law (any registered controller) gives the desired hip torque; with a velocity servo
in the plant the actuator path turns it into a hip velocity command, otherwise the torque itself
is the command (ideal torque source).
"""

from __future__ import annotations

from dataclasses import dataclass

from balancer_control.actuator_path import ActuatorPath
from balancer_control.controllers.base import Controller, Reference
from balancer_plant.model import JointState


@dataclass(frozen=True)
class ControlOutput:
    """One control step's result."""

    torque: float
    """Hip torque the control law asked for (N m)."""
    command: float
    """What goes to the plant: the torque (N m), or a hip velocity (rad/s) for a servo."""


class ControlStage:
    """A controller, optionally followed by the actuator path of Fig. 7."""

    def __init__(self, controller: Controller, actuator_path: ActuatorPath | None = None) -> None:
        self.controller = controller
        self.actuator_path = actuator_path

    def set_reference(self, reference: Reference) -> None:
        """Retarget the controller (TargetError leaves the old target in place)."""
        self.controller.set_reference(reference)

    def step(self, estimate: JointState) -> ControlOutput:
        """The torque and the plant command for the estimate at this sample."""
        torque = self.controller.torque(estimate)
        if self.actuator_path is None:
            return ControlOutput(torque, torque)
        return ControlOutput(torque, self.actuator_path.command(estimate, torque))
