"""The angular-momentum balance controllers: eq (12) of the 2015 paper and the 2012 eq (11).

Both compute L (eq 4), L' = -c g X (eq 5) and L'' = -c g X' (eq 6) from the state with the
controller's own model, and differ in the term that pulls the hip to its target:

* 2015, eq (12): a virtual spring ks (q2d - q2) plus the gravity compensator tau_g of the
  current configuration. Gains by pole placement, eqs (21)-(23): all four poles at -pole.
* 2012, eq (11): the feed-forward tau_g^d of the target configuration. Its mechanism fixes the
  product of the poles; see :func:`balancer_control.gains.gains_2012`. It has no L_d: a
  trajectory is followed as a moving setpoint (gains still scheduled on q2d(t)).

Trajectory following (Sect. 6, the 2015 controller): L is replaced by L - L_d, L_d from eq (24),
and the gains are scheduled on q2d(t) (recomputed whenever q2d changes).

Balance range (:mod:`balancer_control.balance_range`): eq (12) balances at every q2d where eq (14)
is neither neutral (gamma2 = 0) nor uncontrollable (K = 0), since eqs (21)-(23) then put all four
poles at -pole: for Table 1 that is all of |q2d| <= pi. Eq (11) also needs both links pointing
upward (Sect. 3.1): for Table 1, |q2d| < 1.95 rad.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any, ClassVar

from balancer_control.controllers.base import (
    LAW_ANGULAR_MOMENTUM,
    LAW_ANGULAR_MOMENTUM_2012,
    CompiledLaw,
    Controller,
    ParameterSpec,
    Reference,
    pole_spec,
)
from balancer_control.gains import balance_coefficients, gains_2012, pole_placement_gains
from balancer_plant.dynamics import (
    Constants,
    angular_momentum,
    com_x,
    com_x_rate,
    gravity_torque_hip,
)
from balancer_plant.jit import jitable
from balancer_plant.model import JointState, RobotModel

POLE = pole_spec('closed-loop poles are placed at -pole (eqs 21-23); larger is faster, with '
                 'more overshoot and wrong-way motion (Fig. 6)')


@jitable
def eq12_torque(k: Constants, kp: float, kd: float, kdd: float, l_ref: float, hip: float,
                q1: float, q2: float, w1: float, w2: float
                ) -> tuple[float, float, float, float]:
    """Eqs (11)/(12): tau = kdd L'' + kd L' + kp (L - L_d) + hip, with L' = -c g X (eq 5) and
    L'' = -c g X' (eq 6); returns (tau, L, X, X'). ``hip`` is the law's hip term."""
    cg = k[0] * k[6]
    big_l = angular_momentum(k, q2, w1, w2)
    x = com_x(k, q1, q2)
    x_dot = com_x_rate(k, q1, q2, w1, w2)
    tau = kdd * (-cg * x_dot) + kd * (-cg * x) + kp * (big_l - l_ref) + hip
    return tau, big_l, x, x_dot


@jitable
def spring_hip_term(k: Constants, ks: float, q2d: float, q1: float, q2: float) -> float:
    """Eq (12)'s hip term: the virtual spring ks (q2d - q2) plus the gravity compensator tau_g."""
    return ks * (q2d - q2) + gravity_torque_hip(k, q1, q2)


class AngularMomentumController(Controller):
    """Eq (12): tau = kdd L'' + kd L' + kp (L - L_d) + ks (q2d - q2) + tau_g."""

    name = 'angular_momentum'
    summary = 'Azad & Featherstone 2015, eq (12): angular momentum + virtual spring, poles at -pole'
    parameters: ClassVar[tuple[ParameterSpec, ...]] = (POLE,)
    stable_by_design = True
    """Eqs (21)-(23) place the four poles at -pole wherever eq (14) allows a target; eq (11)'s
    design puts three at -pole and the fourth at -p0^4/pole^3 < 0 (gains_2012)."""

    def __init__(self, model: RobotModel, params: Mapping[str, Any] | None = None) -> None:
        super().__init__(model, params)
        self._gains_q2d: float | None = None
        self.kp = self.kd = self.kdd = self.ks = 0.0
        self.q1d = self.q2d = 0.0
        self.l_ref = 0.0
        self.hip_feedforward = 0.0
        self._last: dict[str, float] = {}

    def _retarget(self, reference: Reference) -> None:
        if reference.q2 != self._gains_q2d:
            self._schedule_gains(reference.q2)
            self._gains_q2d = reference.q2
        self.l_ref = self._momentum_reference(reference)

    def _momentum_reference(self, reference: Reference) -> float:
        """L_d of eq (24): zero for a setpoint, the balanced momentum along a trajectory."""
        return self.model.balanced_angular_momentum(reference.q2, reference.q2_dot)

    def _schedule_gains(self, q2d: float) -> None:
        """Recompute the gains for the balanced configuration of q2d (eqs 14, 21-23)."""
        coeffs = balance_coefficients(self.model, q2d)
        gains = pole_placement_gains(coeffs, self.params['pole'])
        self.kp, self.kd, self.kdd, self.ks = gains.kp, gains.kd, gains.kdd, gains.ks
        self.q1d, self.q2d = coeffs.q1d, q2d

    def _hip_term(self, state: JointState) -> float:
        """Virtual spring plus gravity compensator of eq (12)."""
        return spring_hip_term(self.model.constants, self.ks, self.q2d, state.q1, state.q2)

    def torque(self, state: JointState) -> float:
        """Eq (12), with L - L_d for trajectories (Sect. 6)."""
        self.require_reference()
        q1, q2, w1, w2 = state
        tau, big_l, x, x_dot = eq12_torque(self.model.constants, self.kp, self.kd, self.kdd,
                                           self.l_ref, self._hip_term(state), q1, q2, w1, w2)
        self._last = {'L': big_l, 'L_ref': self.l_ref, 'X': x, 'X_dot': x_dot, 'torque': tau}
        return tau

    LAW_METHODS: ClassVar[tuple[str, ...]] = ('torque', '_hip_term')

    def _compiled_law(self) -> CompiledLaw:
        """Eq (12) with this reference's gains."""
        return CompiledLaw(LAW_ANGULAR_MOMENTUM, (self.kp, self.kd, self.kdd, self.ks,
                                                  self.l_ref, self.q2d, 0.0, 0.0))

    def report(self) -> dict[str, float]:
        """L, L_d, X, X', the target, the torque and the gains of the last step."""
        return {**self._last, 'q1d': self.q1d, 'q2d': self.q2d, 'kp': self.kp, 'kd': self.kd,
                'kdd': self.kdd, 'ks': self.ks}


class AngularMomentum2012Controller(AngularMomentumController):
    """Eq (11): tau = kdd L'' + kd L' + kp L + tau_g^d (Azad & Featherstone 2012)."""

    name = 'angular_momentum_2012'
    summary = ('Azad & Featherstone 2012, eq (11): angular momentum + feed-forward tau_g^d; '
               'three poles at -pole, the fourth fixed by the mechanism')
    parameters = (pole_spec('three closed-loop poles at -pole; the fourth is fixed by the '
                            'mechanism at -p0^4/pole^3 (see gains_2012)'),)

    def _schedule_gains(self, q2d: float) -> None:
        coeffs = balance_coefficients(self.model, q2d)
        gains = gains_2012(coeffs, self.model.k.c4, self.model.k.c5, self.params['pole'])
        self.kp, self.kd, self.kdd, self.ks = gains.kp, gains.kd, gains.kdd, 0.0
        self.q1d, self.q2d = coeffs.q1d, q2d
        self.hip_feedforward = self.model.gravity_torque_hip(coeffs.q1d, q2d)

    def _hip_term(self, state: JointState) -> float:
        """The feed-forward gravity torque of the target configuration, tau_g^d of eq (9)."""
        return self.hip_feedforward

    def _compiled_law(self) -> CompiledLaw:
        """Eq (11) with this reference's gains and tau_g^d."""
        return CompiledLaw(LAW_ANGULAR_MOMENTUM_2012, (self.kp, self.kd, self.kdd, 0.0,
                                                       self.l_ref, self.q2d,
                                                       self.hip_feedforward, 0.0))

    def _momentum_reference(self, reference: Reference) -> float:
        """Zero: L_d (eq 24) is the 2015 paper's addition; the 2012 law regulates L to zero and
        follows a trajectory only as a moving setpoint, hence the lag of Fig. 5."""
        return 0.0
