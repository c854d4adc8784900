"""Linear state feedback about the target's balanced configuration, shared by the Sect. 8 laws.

tau = tau_eq - K x~, x~ = (q1 - q1d, q2 - q2d, q1', q2'), with K designed on the linearisation of
:mod:`balancer_control.linearisation` about the target. Both linear comparison controllers (Spong's
LQR, Berkemeier & Fearing) are this law with different designs of K. They regulate to setpoints: a
trajectory sample is treated as the setpoint q2d(t), its derivatives ignored (docs/comparison.md).

Balance range (:mod:`balancer_control.balance_range`): the targets whose linearisation is
controllable and where the designed K makes A - B K stable, both checked when retargeting; for
Table 1 that is all of |q2d| <= pi (the crouched target is in range, yet a step there from
upright leaves the region of attraction).
"""

from __future__ import annotations

from abc import abstractmethod
from collections.abc import Mapping
from typing import Any

import numpy as np

from balancer_control.controllers.base import LAW_LINEAR, CompiledLaw, Controller, Reference
from balancer_control.linearisation import FloatArray, Linearisation, linearise
from balancer_plant.errors import TargetError
from balancer_plant.jit import jitable
from balancer_plant.model import JointState, RobotModel

GAIN_NAMES = ('k_q1', 'k_q2', 'k_q1_dot', 'k_q2_dot')
"""Report names of the four gains, in state order (N m/rad, N m/rad, N m s/rad, N m s/rad)."""


@jitable
def linear_feedback_torque(tau_eq: float, k1: float, k2: float, k3: float, k4: float,
                           q1d: float, q2d: float, q1: float, q2: float, w1: float, w2: float
                           ) -> float:
    """tau = tau_eq - K x~, x~ = (q1 - q1d, q2 - q2d, q1', q2'), K = (k1, k2, k3, k4)."""
    return tau_eq - (k1 * (q1 - q1d) + k2 * (q2 - q2d) + k3 * w1 + k4 * w2)


class LinearFeedbackController(Controller):
    """tau = tau_eq - K x~ about the balanced configuration of q2d; subclasses design K."""

    stable_by_design = True
    """Retargeting refuses a gain that does not make A - B K stable."""

    def __init__(self, model: RobotModel, params: Mapping[str, Any] | None = None) -> None:
        super().__init__(model, params)
        self._gains_q2d: float | None = None
        self.gain = np.zeros(4)
        self.q1d = self.q2d = self.tau_eq = 0.0
        self.slowest_pole = 0.0
        self._last: dict[str, float] = {}

    @abstractmethod
    def design_gain(self, lin: Linearisation) -> FloatArray:
        """The gain row K (shape (4,)) for a linearisation; raise TargetError if impossible."""

    def _retarget(self, reference: Reference) -> None:
        if reference.q2 == self._gains_q2d:
            return
        lin = linearise(self.model, reference.q2)
        gain = self.design_gain(lin)
        poles = np.linalg.eigvals(lin.A - np.outer(lin.B, gain))
        if not np.all(np.isfinite(gain)) or np.max(poles.real) >= 0.0:
            raise TargetError(f'{self.name}: q2d = {reference.q2:.6g} rad: the designed gain does '
                              f'not stabilise the linearisation (poles {np.round(poles, 3)})')
        self.gain = gain
        self.q1d, self.q2d, self.tau_eq = lin.coefficients.q1d, reference.q2, lin.tau_eq
        self.slowest_pole = float(np.max(poles.real))
        self._gains_q2d = reference.q2

    def torque(self, state: JointState) -> float:
        """tau = tau_eq - K x~ (setpoint regulation about the current target)."""
        self.require_reference()
        k1, k2, k3, k4 = self.gain.tolist()
        q1, q2, w1, w2 = state
        tau = linear_feedback_torque(self.tau_eq, k1, k2, k3, k4, self.q1d, self.q2d,
                                     q1, q2, w1, w2)
        self._last = {'torque': tau}
        return tau

    @classmethod
    def has_compiled_law(cls) -> bool:
        """True unless a subclass changes the law (a design of K alone keeps it)."""
        return cls._uses(LinearFeedbackController, 'torque', 'compiled_law')

    def compiled_law(self) -> CompiledLaw | None:
        """tau_eq - K x~ with this reference's gain (None for a subclass that changes the law)."""
        self.require_reference()
        if not self.has_compiled_law():
            return None
        k1, k2, k3, k4 = self.gain.tolist()
        return CompiledLaw(LAW_LINEAR, (self.tau_eq, k1, k2, k3, k4, self.q1d, self.q2d, 0.0))

    def report(self) -> dict[str, float]:
        """The torque, the target, tau_eq, the gain row and the slowest designed pole (1/s)."""
        gains = {name: float(value) for name, value in zip(GAIN_NAMES, self.gain, strict=True)}
        return {**self._last, 'q1d': self.q1d, 'q2d': self.q2d, 'tau_eq': self.tau_eq,
                **gains, 'slowest_pole': self.slowest_pole}
