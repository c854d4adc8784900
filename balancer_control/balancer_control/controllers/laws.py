"""The compiled controllers' laws behind one entry point, for the offline simulator's fast path.

:func:`law_torque` computes a :class:`~balancer_control.controllers.base.CompiledLaw` by calling
the very functions the controller classes' :meth:`torque` methods call (eq 12's
:func:`~balancer_control.controllers.angular_momentum.eq12_torque`, the linear
:func:`~balancer_control.controllers.linear_feedback.linear_feedback_torque`), so a compiled run
and a Python run apply the same law.
"""

from __future__ import annotations

from balancer_control.controllers.angular_momentum import eq12_torque, spring_hip_term
from balancer_control.controllers.base import (
    LAW_ANGULAR_MOMENTUM_2012,
    LAW_LINEAR,
    LawParameters,
)
from balancer_control.controllers.linear_feedback import linear_feedback_torque
from balancer_plant.dynamics import Constants
from balancer_plant.jit import jitable


@jitable
def law_torque(law: int, p: LawParameters, k: Constants, q1: float, q2: float, w1: float,
               w2: float) -> float:
    """Hip torque (N m) of compiled law ``law`` (a LAW_* code) with parameters ``p``."""
    if law == LAW_LINEAR:
        return linear_feedback_torque(p[0], p[1], p[2], p[3], p[4], p[5], p[6], q1, q2, w1, w2)
    hip = p[6] if law == LAW_ANGULAR_MOMENTUM_2012 else spring_hip_term(k, p[3], p[5], q1, q2)
    return eq12_torque(k, p[0], p[1], p[2], p[4], hip, q1, q2, w1, w2)[0]
