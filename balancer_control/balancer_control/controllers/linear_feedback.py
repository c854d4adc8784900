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

import math
from abc import abstractmethod
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any, ClassVar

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


@dataclass(frozen=True)
class LinearDesign:
    """One retargeting's result: the gain row, the target's q1d and tau_eq, the slowest pole."""

    gain: tuple[float, ...]
    q1d: float
    tau_eq: float
    slowest_pole: float


DESIGN_MEMO_SIZE = 4096
"""Designs kept per process (the oldest goes first). A design is a pure function of the
controller class, the model's parameters, the controller's parameters and the target q2d (its
sign too, for q2d = -0.0), so a repeated run (the robustness benchmark's thousands, a sweep, a
bench's best of N) reuses the Riccati or Ackermann solve (2-3 ms, more with OpenBLAS threads
spinning on a loaded machine) instead of redoing it; refusals are not kept, they raise again."""

_DESIGNS: dict[tuple[Any, ...], LinearDesign] = {}


def forget_designs() -> None:
    """Empty the design memo: the next retargeting designs again, as a process's first run
    does (what the benchmark's first-run figures time)."""
    _DESIGNS.clear()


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
        """The gain row K (shape (4,)) for a linearisation; raise TargetError if impossible.

        A function of ``lin`` and ``self.params`` alone: its result is memoised on them
        (:data:`DESIGN_MEMO_SIZE`)."""

    def _retarget(self, reference: Reference) -> None:
        if reference.q2 == self._gains_q2d:
            return
        key = (type(self), self.model.parameters, tuple(sorted(self.params.items())),
               reference.q2, math.copysign(1.0, reference.q2))
        design = _DESIGNS.get(key)
        if design is None:
            design = self._design(reference.q2)
            if len(_DESIGNS) >= DESIGN_MEMO_SIZE:
                del _DESIGNS[next(iter(_DESIGNS))]
            _DESIGNS[key] = design
        self.gain = np.array(design.gain)
        self.q1d, self.q2d, self.tau_eq = design.q1d, reference.q2, design.tau_eq
        self.slowest_pole = design.slowest_pole
        self._gains_q2d = reference.q2

    def _design(self, q2d: float) -> LinearDesign:
        """Linearise about q2d, design K, check that A - B K is stable (TargetError if not)."""
        lin = linearise(self.model, q2d)
        gain = self.design_gain(lin)
        poles = np.linalg.eigvals(lin.A - np.outer(lin.B, gain))
        if not np.all(np.isfinite(gain)) or np.max(poles.real) >= 0.0:
            raise TargetError(f'{self.name}: q2d = {q2d:.6g} rad: the designed gain does '
                              f'not stabilise the linearisation (poles {np.round(poles, 3)})')
        return LinearDesign(tuple(gain.tolist()), lin.coefficients.q1d, lin.tau_eq,
                            float(np.max(poles.real)))

    def torque(self, state: JointState) -> float:
        """tau = tau_eq - K x~ (setpoint regulation about the current target)."""
        self.require_reference()
        k1, k2, k3, k4 = self.gain.tolist()
        q1, q2, w1, w2 = state
        tau = linear_feedback_torque(self.tau_eq, k1, k2, k3, k4, self.q1d, self.q2d,
                                     q1, q2, w1, w2)
        self._last = {'torque': tau}
        return tau

    LAW_METHODS: ClassVar[tuple[str, ...]] = ('torque',)
    """A subclass that designs K alone (LQR, Berkemeier-Fearing) keeps the compiled law."""

    def _compiled_law(self) -> CompiledLaw:
        """tau_eq - K x~ with this reference's gain."""
        k1, k2, k3, k4 = self.gain.tolist()
        return CompiledLaw(LAW_LINEAR, (self.tau_eq, k1, k2, k3, k4, self.q1d, self.q2d, 0.0))

    def report(self) -> dict[str, float]:
        """The torque, the target, tau_eq, the gain row and the slowest designed pole (1/s)."""
        gains = {name: float(value) for name, value in zip(GAIN_NAMES, self.gain, strict=True)}
        return {**self._last, 'q1d': self.q1d, 'q2d': self.q2d, 'tau_eq': self.tau_eq,
                **gains, 'slowest_pole': self.slowest_pole}
