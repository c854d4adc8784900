"""The controller's actuator path of Fig. 7: desired torque -> desired hip velocity for the servo.

The control law's torque goes through the forward dynamics (eq 28 and its q2 counterpart) of the
controller's OWN (estimated) model at the estimated state, giving a desired hip acceleration,
which a first-order (Euler) integrator turns into the velocity command:

    v(k) = v(k-1) + Ts q2''_desired(k),   v(-1) = the estimated hip velocity at the first sample.

The integrator is the controller's stored state and is never re-anchored to the estimated
velocity: re-anchoring (v(k) = q2'_hat(k) + Ts q2''_desired) would ask the servo for a velocity
error of only Ts q2'' and turn it into a weak torque source (docs/imperfections.md).
"""

from __future__ import annotations

from balancer_plant.checks import check_number
from balancer_plant.dynamics import Constants, forward_dynamics
from balancer_plant.jit import jitable
from balancer_plant.model import JointState, RobotModel


@jitable
def actuator_path_step(k: Constants, velocity: float, period: float, q1: float, q2: float,
                       w1: float, w2: float, torque: float) -> tuple[float, float]:
    """(v(k), q2''_desired(k)): the forward dynamics of the model ``k`` at the estimate, then
    v(k) = v(k-1) + Ts q2''_desired (Fig. 7); ``velocity`` is v(k-1)."""
    _, acceleration = forward_dynamics(k, q1, q2, w1, w2, torque)
    return velocity + period * acceleration, acceleration


class ActuatorPath:
    """Forward dynamics of the estimated model, then an Euler integrator (Fig. 7)."""

    def __init__(self, model: RobotModel, period: float) -> None:
        self.model = model
        self.period = check_number('actuator path period', period, minimum=0.0,
                                   exclusive_minimum=True, unit='s')
        self.velocity: float | None = None
        """The integrator: the last hip velocity command (rad/s), None before the first."""
        self.acceleration = 0.0
        """The last desired hip acceleration (rad/s^2)."""

    def command(self, estimate: JointState, torque: float) -> float:
        """The hip velocity command (rad/s) for the control law's torque (N m)."""
        previous = estimate.q2_dot if self.velocity is None else self.velocity
        self.velocity, self.acceleration = actuator_path_step(
            self.model.constants, previous, self.period, *estimate, torque)
        return self.velocity
