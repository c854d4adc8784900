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
from typing import Any, ClassVar

import numpy as np
import numpy.typing as npt

from balancer_control.controllers.angular_momentum import POLE, AngularMomentumController
from balancer_control.controllers.base import (
    LAW_ANGULAR_MOMENTUM_INTEGRAL,
    LAW_STATE_SLOTS,
    CompiledLaw,
    ParameterSpec,
)
from balancer_plant.dynamics import Constants, com_x, gravity_torque_hip, mass_matrix
from balancer_plant.jit import jitable
from balancer_plant.model import JointState, RobotModel

ObserverState = tuple[float, float, float, float, float, float, float, float, float]
"""(started, p0_1, p0_2, integral_1, integral_2, rate_1, rate_2, r1, r2): the momentum
observer's state (started 0.0 before the first step, 1.0 after)."""

OBSERVER_RATIO = ParameterSpec(
    name='observer_ratio', default=1.0, unit='1', minimum=0.0, maximum=100.0,
    exclusive_minimum=True,
    description='the momentum observer\'s two poles sit at -observer_ratio * pole')


@jitable
def momentum_observer_step(k: Constants, ko: float, ts: float, observer: ObserverState,
                           last_torque: float, q1: float, q2: float, w1: float, w2: float
                           ) -> ObserverState:
    """Advance r = ko (p - p0 - integral of (p'_model + r)) by one period, per joint.

    p = H(q2) q' (p1 = L of eq 4) and p'_model = (-c g X, -c3 sin q2 (q1'^2 + q1' q2') - tau_g)
    with the controller's model ``k``. The integral is trapezoidal in the state-dependent part
    of p', and takes the hip torque ``last_torque`` as held over the period (it was).
    """
    started, p01, p02, i1, i2, m1, m2, r1, r2 = observer
    h11, h12, h22 = mass_matrix(k, q2)
    momentum1 = h11 * w1 + h12 * w2
    momentum2 = h12 * w1 + h22 * w2
    rate1 = -k[0] * k[6] * com_x(k, q1, q2)
    rate2 = -k[3] * math.sin(q2) * (w1 * w1 + w1 * w2) - gravity_torque_hip(k, q1, q2)
    if started == 0.0:
        return 1.0, momentum1, momentum2, i1, i2, rate1, rate2, r1, r2
    i1 = i1 + ts * (0.5 * (m1 + rate1) + r1)
    i2 = i2 + ts * (0.5 * (m2 + rate2) + last_torque + r2)
    return (started, p01, p02, i1, i2, rate1, rate2, ko * (momentum1 - p01 - i1),
            ko * (momentum2 - p02 - i2))


@jitable
def integral_hip_term(spring_and_gravity: float, kd: float, r1: float, r2: float) -> float:
    """Eq (12)'s spring and tau_g, with kd r1 (the L' correction) and -r2 (tau_g's) added."""
    return spring_and_gravity - r2 + kd * r1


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
        self.observer: ObserverState = (0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
        self._last_torque = 0.0

    @property
    def disturbance(self) -> tuple[float, float]:
        """(r1, r2): the estimates of the foot and hip momentum-rate errors (N m)."""
        return self.observer[7], self.observer[8]

    @property
    def observer_gain(self) -> float:
        """ko (1/s): the observer's poles are at -ko."""
        return self.params['pole'] * self.params['observer_ratio']

    def torque(self, state: JointState) -> float:
        """Eq (12) with L' and tau_g corrected by the observer's estimates."""
        self.observer = momentum_observer_step(self.model.constants, self.observer_gain,
                                               self.period, self.observer, self._last_torque,
                                               *state)
        self._last_torque = super().torque(state)
        return self._last_torque

    def _hip_term(self, state: JointState) -> float:
        """Eq (12)'s spring and tau_g, with kd r1 (the L' correction) and -r2 (tau_g's) added."""
        foot, hip = self.disturbance
        return integral_hip_term(super()._hip_term(state), self.kd, foot, hip)

    LAW_METHODS: ClassVar[tuple[str, ...]] = ('torque', '_hip_term', 'law_state', 'load_law_state')

    def _compiled_law(self) -> CompiledLaw:
        """Eq (12)'s gains with ko; the observer's state goes in :meth:`law_state`."""
        return CompiledLaw(LAW_ANGULAR_MOMENTUM_INTEGRAL, (self.kp, self.kd, self.kdd, self.ks,
                                                           self.l_ref, self.q2d,
                                                           self.observer_gain, 0.0))

    def law_state(self) -> npt.NDArray[np.float64]:
        """The observer's state and the last torque, as the compiled loop keeps them."""
        state = np.zeros(LAW_STATE_SLOTS)
        state[:9] = self.observer
        state[9] = self._last_torque
        return state

    def load_law_state(self, state: npt.NDArray[np.float64]) -> None:
        """Take back the state the compiled loop left (:meth:`law_state`'s layout)."""
        values = state.tolist()
        self.observer = (values[0], values[1], values[2], values[3], values[4], values[5],
                         values[6], values[7], values[8])
        self._last_torque = values[9]

    def report(self) -> dict[str, float]:
        """The base report plus the disturbance estimates."""
        foot, hip = self.disturbance
        return {**super().report(), 'disturbance_foot': foot, 'disturbance_hip': hip}
