"""When the robot counts as fallen: the rule that ends a run, offline and in the ROS plant alike."""

from __future__ import annotations

import math

from balancer_plant import dynamics
from balancer_plant.model import JointState, RobotModel


def fall_reason(model: RobotModel, state: JointState) -> str:
    """Why the robot counts as fallen in this state, or '' if it has not.

    Fallen means: a joint or the tip of link 2 at or below the ground (y <= 0), or a state that is
    no longer finite (:func:`balancer_plant.dynamics.fall_code`, which the compiled simulator loop
    calls too). This is what ends a run early; see docs/scenarios.md.
    """
    code = dynamics.fall_code(model.parameters.l1, model.parameters.l2, *state)
    if code == dynamics.FALL_NOT_FINITE:
        return 'the state is no longer finite'
    if code == dynamics.FALL_HIP:
        return f'the hip touched the ground (q1 = {math.degrees(state.q1):.1f} deg)'
    if code == dynamics.FALL_TIP:
        return 'the tip of link 2 touched the ground'
    return ''
