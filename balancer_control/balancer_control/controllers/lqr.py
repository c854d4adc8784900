"""Spong's LQR (1995) as compared in Sect. 8: tau = tau_eq - K x~, K from the Riccati equation.

Q = q_weight I and R = r_weight on the linearisation about the target; the paper's values are
Q = I, R = 100 (Sect. 8). Setpoints only: a new q2d means a new linearisation and a new K.
"""

from __future__ import annotations

import numpy as np
from scipy.linalg import solve_continuous_are

from balancer_control.controllers.base import ParameterSpec
from balancer_control.controllers.linear_feedback import LinearFeedbackController
from balancer_control.linearisation import FloatArray, Linearisation


def lqr_gain(lin: Linearisation, q_weight: float, r_weight: float) -> FloatArray:
    """K = R^-1 B^T P, P the stabilising solution of the continuous algebraic Riccati equation."""
    b = lin.check_controllable().B.reshape(4, 1)
    p = solve_continuous_are(lin.A, b, q_weight * np.eye(4), np.array([[r_weight]]))
    return np.asarray((b.T @ p).ravel() / r_weight, dtype=np.float64)


class LqrController(LinearFeedbackController):
    """Spong's LQR: tau = tau_eq - R^-1 B^T P x~ (Sect. 8, Q = I, R = 100)."""

    name = 'lqr'
    summary = "Spong's LQR (Sect. 8): Riccati gain on the linearisation about the target"
    parameters = (
        ParameterSpec(name='q_weight', default=1.0, unit='1', minimum=0.0, maximum=1e6,
                      exclusive_minimum=True,
                      description='state weight, Q = q_weight * I (rad, rad/s); paper: 1'),
        ParameterSpec(name='r_weight', default=100.0, unit='1/(N m)^2', minimum=0.0, maximum=1e9,
                      exclusive_minimum=True,
                      description='torque weight R; larger is gentler and slower; paper: 100'),
    )

    def design_gain(self, lin: Linearisation) -> FloatArray:
        """The Riccati gain for this controller's weights."""
        return lqr_gain(lin, self.params['q_weight'], self.params['r_weight'])
