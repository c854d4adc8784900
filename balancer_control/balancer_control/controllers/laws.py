"""The compiled controllers' laws behind one entry point, for the offline simulator's compiled loop.

:func:`law_torque` computes a :class:`~balancer_control.controllers.base.CompiledLaw` by calling
the very functions the controller classes' :meth:`torque` methods call (eq 12's
:func:`~balancer_control.controllers.angular_momentum.eq12_torque`, the linear
:func:`~balancer_control.controllers.linear_feedback.linear_feedback_torque`, Grizzle et al.'s
:func:`~balancer_control.controllers.grizzle.grizzle_output`, the integral controller's
:func:`~balancer_control.controllers.angular_momentum_integral.momentum_observer_step`), so a
compiled run and a Python run apply the same law.
"""

from __future__ import annotations

import math

import numpy as np
import numpy.typing as npt

from balancer_control.controllers.angular_momentum import eq12_torque, spring_hip_term
from balancer_control.controllers.angular_momentum_integral import (
    integral_hip_term,
    momentum_observer_step,
)
from balancer_control.controllers.base import (
    LAW_ANGULAR_MOMENTUM_2012,
    LAW_ANGULAR_MOMENTUM_INTEGRAL,
    LAW_GRIZZLE,
    LAW_LINEAR,
    LawParameters,
)
from balancer_control.controllers.grizzle import grizzle_output, grizzle_singular, grizzle_torque
from balancer_control.controllers.linear_feedback import linear_feedback_torque
from balancer_plant.dynamics import Constants
from balancer_plant.jit import jitable


@jitable
def law_torque(law: int, p: LawParameters, k: Constants, period: float,
               state: npt.NDArray[np.float64], q1: float, q2: float, w1: float, w2: float
               ) -> tuple[float, bool]:
    """Hip torque (N m) of compiled law ``law`` (a LAW_* code) with parameters ``p`` and the
    controller's model ``k``, and False where the law refuses the state (Grizzle's
    singularity: the Python class raises there). ``state`` is the law's internal state
    (:data:`~balancer_control.controllers.base.LAW_STATE_SLOTS`), updated in place."""
    if law == LAW_LINEAR:
        return linear_feedback_torque(p[0], p[1], p[2], p[3], p[4], p[5], p[6], q1, q2, w1,
                                      w2), True
    if law == LAW_GRIZZLE:
        y0, y1, y2, a3, b = grizzle_output(k, p[1], p[2], p[3], p[4], q1, q2, w1, w2)
        if grizzle_singular(b, p[6]):
            return math.nan, False
        return grizzle_torque(p[0], y0, y1, y2, a3, b, p[5]), True
    if law == LAW_ANGULAR_MOMENTUM_INTEGRAL:
        observer = momentum_observer_step(
            k, p[6], period, (state[0], state[1], state[2], state[3], state[4], state[5],
                              state[6], state[7], state[8]), state[9], q1, q2, w1, w2)
        for i in range(9):
            state[i] = observer[i]
        hip = integral_hip_term(spring_hip_term(k, p[3], p[5], q1, q2), p[1], observer[7],
                                observer[8])
        tau = eq12_torque(k, p[0], p[1], p[2], p[4], hip, q1, q2, w1, w2)[0]
        state[9] = tau
        return tau, True
    hip = p[6] if law == LAW_ANGULAR_MOMENTUM_2012 else spring_hip_term(k, p[3], p[5], q1, q2)
    return eq12_torque(k, p[0], p[1], p[2], p[4], hip, q1, q2, w1, w2)[0], True
