"""Time integration of the rigid-body plant, eqs (1)-(2), with the hip torque held per step."""

from __future__ import annotations

from balancer_plant.model import JointState, RobotModel


def rk4_step(model: RobotModel, state: JointState, torque: float, dt: float) -> JointState:
    """One classical Runge-Kutta step of length dt (s) with a constant hip torque (N m)."""
    q1, q2, w1, w2 = state
    f = model.forward_dynamics
    a1, b1 = f(state, torque)
    h = 0.5 * dt
    s2 = JointState(q1 + h * w1, q2 + h * w2, w1 + h * a1, w2 + h * b1)
    a2, b2 = f(s2, torque)
    s3 = JointState(q1 + h * s2.q1_dot, q2 + h * s2.q2_dot, w1 + h * a2, w2 + h * b2)
    a3, b3 = f(s3, torque)
    s4 = JointState(q1 + dt * s3.q1_dot, q2 + dt * s3.q2_dot, w1 + dt * a3, w2 + dt * b3)
    a4, b4 = f(s4, torque)
    k = dt / 6.0
    return JointState(
        q1 + k * (w1 + 2.0 * s2.q1_dot + 2.0 * s3.q1_dot + s4.q1_dot),
        q2 + k * (w2 + 2.0 * s2.q2_dot + 2.0 * s3.q2_dot + s4.q2_dot),
        w1 + k * (a1 + 2.0 * a2 + 2.0 * a3 + a4),
        w2 + k * (b1 + 2.0 * b2 + 2.0 * b3 + b4),
    )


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
        dt = period / self.substeps
        state = self.state
        for _ in range(self.substeps):
            state = rk4_step(self.model, state, torque, dt)
        self.state = state
        return state
