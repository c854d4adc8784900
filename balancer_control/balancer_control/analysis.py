"""Local analysis of any controller on the nonlinear model: the closed-loop Jacobian at a target.

This is deliberately independent of each controller's own gain design (it differentiates the
nonlinear closed loop numerically), so it can check any of them: eq (13)'s claim that all poles sit
at -p, the LQR's Riccati poles, Grizzle's error-equation eigenvalues.
"""

from __future__ import annotations

import numpy as np
import numpy.typing as npt

from balancer_control.controllers.base import Controller, Reference
from balancer_plant.model import JointState, RobotModel

FloatArray = npt.NDArray[np.float64]


def closed_loop_derivative(plant: RobotModel, controller: Controller,
                           x: FloatArray) -> FloatArray:
    """d/dt of the state (q1, q2, q1', q2') with the controller's torque applied to the plant.

    The controller is reset first, so a dynamic controller is evaluated with its internal state
    (integrators, observers) at rest: the Jacobian is that of its static part.
    """
    state = JointState(*(float(v) for v in x))
    controller.reset()
    return np.array(plant.state_derivative(state, controller.torque(state)))


def closed_loop_jacobian(plant: RobotModel, controller: Controller, reference: Reference,
                         step: float = 1e-3) -> FloatArray:
    """Jacobian of the closed loop at the balanced configuration of ``reference`` (a setpoint).

    Central differences with one Richardson extrapolation (error O(step^4)), so that even a
    four-fold pole is located to about 1e-3.
    """
    controller.set_reference(reference)
    q1d = plant.balanced_q1(reference.q2)
    x0 = np.array([q1d, reference.q2, 0.0, 0.0])

    def central(h: float) -> FloatArray:
        jac = np.zeros((4, 4))
        for i in range(4):
            e = np.zeros(4)
            e[i] = h
            jac[:, i] = (closed_loop_derivative(plant, controller, x0 + e)
                         - closed_loop_derivative(plant, controller, x0 - e)) / (2.0 * h)
        return jac

    return (4.0 * central(step / 2.0) - central(step)) / 3.0


def closed_loop_poles(plant: RobotModel, controller: Controller,
                      reference: Reference) -> npt.NDArray[np.complex128]:
    """Eigenvalues of :func:`closed_loop_jacobian`, sorted by real part."""
    poles = np.linalg.eigvals(closed_loop_jacobian(plant, controller, reference))
    return np.asarray(sorted(poles, key=lambda z: (z.real, z.imag)), dtype=np.complex128)
