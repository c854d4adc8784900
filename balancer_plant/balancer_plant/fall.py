"""When the robot counts as fallen: the rule that ends a run, offline and in the ROS plant alike."""

from __future__ import annotations

import math

from balancer_plant.model import JointState, RobotModel


def fall_reason(model: RobotModel, state: JointState) -> str:
    """Why the robot counts as fallen in this state, or '' if it has not.

    Fallen means: a joint or the tip of link 2 at or below the ground (y <= 0), or a state that is
    no longer finite. This is what ends a run early; see docs/scenarios.md.
    """
    if not all(math.isfinite(v) for v in state):
        return 'the state is no longer finite'
    _, hip, tip = model.joint_positions(state.q1, state.q2)
    if hip[1] <= 0.0:
        return f'the hip touched the ground (q1 = {math.degrees(state.q1):.1f} deg)'
    if tip[1] <= 0.0:
        return 'the tip of link 2 touched the ground'
    return ''
