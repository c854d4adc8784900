"""Time integration of the rigid-body plant, eqs (1)-(2), with the hip torque held per step.

The steps are :func:`balancer_plant.dynamics.rk4_step` and
:func:`~balancer_plant.dynamics.integrate_period`, the functions the compiled simulator loop calls.
"""

from __future__ import annotations

from balancer_plant import dynamics
from balancer_plant.model import JointState, RobotModel


def rk4_step(model: RobotModel, state: JointState, torque: float, dt: float) -> JointState:
    """One classical Runge-Kutta step of length dt (s) with a constant hip torque (N m)."""
    q1, q2, w1, w2 = state
    return JointState(*dynamics.rk4_step(model.constants, q1, q2, w1, w2, torque, dt))


class TorquePlant:
    """The robot driven by an ideal torque source (Sect. 7.1): RK4 substeps per control period."""

    def __init__(self, model: RobotModel, state: JointState, substeps: int = 1) -> None:
        if substeps < 1:
            raise ValueError(f'substeps must be at least 1, got {substeps}')
        self.model = model
        self.state = state
        self.substeps = substeps

    def advance(self, torque: float, period: float) -> JointState:
        """Integrate over one period (s) with the torque held constant; return the new state."""
        q1, q2, w1, w2 = self.state
        self.state = JointState(*dynamics.integrate_period(self.model.constants, q1, q2, w1, w2,
                                                           torque, period, self.substeps))
        return self.state
