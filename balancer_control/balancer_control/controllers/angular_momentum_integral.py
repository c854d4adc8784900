"""Beyond the paper: eq (12) plus integral action through a generalised-momentum observer.

The paper's controller leaves a steady-state error whenever its model of gravity is wrong: a
1 deg passive-encoder bias moves its computed CoM X, so it balances the wrong pose (Sect. 7.3,
about 18 deg in q2), and a wrong c5 makes its gravity compensation tau_g wrong (Sect. 7.2,
crouched). Both are constant offsets in the momentum equations of the two joints:

    p1' = L' = -c g X(q) + d1,      p2' = tau - c3 sin q2 (q1'^2 + q1' q2') - tau_g(q) + d2,

with p = H(q2) q' the generalised momentum (p1 is the paper's L, eq 4) and d the error of the
controller's model. Eq (5) makes the first equation exact for the true robot whatever the torque,
so d1 is purely the gravity-direction error. A momentum observer (De Luca's residual),
r' = ko (d - r), estimates d with two first-order poles at -ko using only the momentum, the known
torque and the model (no accelerations). The control law then uses the corrected quantities,

    tau = kdd L'' + kd (-c g X + r1) + kp (L - L_d) + ks (q2d - q2) + tau_g - r2,

i.e. the true L' and the true gravity torque once r has converged. Any steady state then has
q2 = q2d as the hip encoder reads it and, at rest, L' = 0: the robot truly balanced. The observer
integrates the momentum mismatch, so this is integral action; unlike an integral on the hip error
it is not driven by an ordinary transient (d = 0 for an exact model), so it adds no windup.

Gains: eq (12)'s, by eqs (21)-(23), all four poles at -pole. With an exact model the observer's
error obeys e' = -ko e whatever the state, so the closed loop is block-triangular and its six
poles are the four of eq (13) and two at -ko; ko = observer_ratio * pole (default 1: all six at
-pole). Derivation and limits: docs/integral_action.md.

Balance range: eq (12)'s (every target eq (14) allows; all of |q2d| <= pi for Table 1).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any

from balancer_control.controllers.angular_momentum import POLE, AngularMomentumController
from balancer_control.controllers.base import ParameterSpec
from balancer_plant.model import JointState, RobotModel

OBSERVER_RATIO = ParameterSpec(
    name='observer_ratio', default=1.0, unit='1', minimum=0.0, maximum=100.0,
    exclusive_minimum=True,
    description='the momentum observer\'s two poles sit at -observer_ratio * pole')


class AngularMomentumIntegralController(AngularMomentumController):
    """Eq (12) with the model's gravity errors estimated and removed (module docstring)."""

    name = 'angular_momentum_integral'
    summary = ('beyond the paper: eq (12) + a momentum observer that removes encoder-bias and '
               'model-error offsets (zero steady-state error); poles at -pole')
    parameters = (POLE, OBSERVER_RATIO)

    def __init__(self, model: RobotModel, params: Mapping[str, Any] | None = None) -> None:
        super().__init__(model, params)
        self.reset()

    def reset(self) -> None:
        """Forget the disturbance estimates (they restart from zero at the next step)."""
        self.disturbance: tuple[float, float] = (0.0, 0.0)
        self._momentum0: tuple[float, float] | None = None
        self._integral = (0.0, 0.0)
        self._last_rate = (0.0, 0.0)
        self._last_torque = 0.0

    @property
    def observer_gain(self) -> float:
        """ko (1/s): the observer's poles are at -ko."""
        return self.params['pole'] * self.params['observer_ratio']

    def _model_momentum_rate(self, state: JointState) -> tuple[float, float]:
        """p' predicted by the controller's model, less the hip torque (no disturbance)."""
        model = self.model
        k = model.k
        w1, w2 = state.q1_dot, state.q2_dot
        gravity_foot = -k.c * k.g * model.com_x(state.q1, state.q2)
        hip = (-k.c3 * math.sin(state.q2) * (w1 * w1 + w1 * w2)
               - model.gravity_torque_hip(state.q1, state.q2))
        return gravity_foot, hip

    def _generalised_momentum(self, state: JointState) -> tuple[float, float]:
        """p = H(q2) q' with the controller's model (p1 = L of eq 4)."""
        h11, h12, h22 = self.model.mass_matrix(state.q2)
        return (h11 * state.q1_dot + h12 * state.q2_dot,
                h12 * state.q1_dot + h22 * state.q2_dot)

    def _update_observer(self, state: JointState) -> None:
        """Advance r = ko (p - p0 - integral of (p'_model + r)) by one period, per joint.

        The integral is trapezoidal in the state-dependent part of p', and takes the hip torque
        as held over the period (it was).
        """
        momentum = self._generalised_momentum(state)
        rate = self._model_momentum_rate(state)
        if self._momentum0 is None:
            self._momentum0 = momentum
        else:
            ko, ts = self.observer_gain, self.period
            (i1, i2), (m1, m2), (r1, r2) = self._integral, self._last_rate, self.disturbance
            self._integral = (i1 + ts * (0.5 * (m1 + rate[0]) + r1),
                              i2 + ts * (0.5 * (m2 + rate[1]) + self._last_torque + r2))
            self.disturbance = (ko * (momentum[0] - self._momentum0[0] - self._integral[0]),
                                ko * (momentum[1] - self._momentum0[1] - self._integral[1]))
        self._last_rate = rate

    def torque(self, state: JointState) -> float:
        """Eq (12) with L' and tau_g corrected by the observer's estimates."""
        self._update_observer(state)
        self._last_torque = super().torque(state)
        return self._last_torque

    def _hip_term(self, state: JointState) -> float:
        """Eq (12)'s spring and tau_g, with kd r1 (the L' correction) and -r2 (tau_g's) added."""
        foot, hip = self.disturbance
        return super()._hip_term(state) - hip + self.kd * foot

    def report(self) -> dict[str, float]:
        """The base report plus the disturbance estimates."""
        foot, hip = self.disturbance
        return {**super().report(), 'disturbance_foot': foot, 'disturbance_hip': hip}
