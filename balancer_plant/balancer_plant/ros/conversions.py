"""Messages <-> the library's types: stamps, sensor_msgs/JointState."""

from __future__ import annotations

import math
from collections.abc import Iterable, Sequence
from typing import Any

from builtin_interfaces.msg import Time
from sensor_msgs.msg import JointState as JointStateMsg

from balancer_plant.errors import BalancerError
from balancer_plant.model import JointState
from balancer_plant.timebase import join_ns, split_ns


def message_fields(message: Any) -> dict[str, Any]:
    """A message's (or a service reply's) fields by name, e.g. a ControllerStatus reply."""
    return {name: getattr(message, name) for name in message.get_fields_and_field_types()}


def stamp(ns: int) -> Time:
    """A builtin_interfaces/Time from integer nanoseconds."""
    sec, nanosec = split_ns(ns)
    return Time(sec=sec, nanosec=nanosec)


def stamp_to_ns(time: Time) -> int:
    """Integer nanoseconds of a builtin_interfaces/Time (or Duration)."""
    return join_ns(time.sec, time.nanosec)


def joint_state(ns: int, names: Sequence[str], position: Iterable[float],
                velocity: Iterable[float] = (), effort: Iterable[float] = ()) -> JointStateMsg:
    """A sensor_msgs/JointState stamped at ``ns`` (sim time)."""
    message = JointStateMsg(name=list(names), position=[float(v) for v in position],
                            velocity=[float(v) for v in velocity],
                            effort=[float(v) for v in effort])
    message.header.stamp = stamp(ns)
    return message


def read_joint_state(message: JointStateMsg, names: Sequence[str]) -> JointState:
    """(q1, q2, q1', q2') of the joints ``names`` (foot, hip) of a sensor_msgs/JointState.

    BalancerError naming what is wrong: a joint missing, fewer positions or velocities than
    names, or a value that is not finite (a state no encoder or observer can take).
    """
    listed = list(message.name)
    try:
        i, j = listed.index(names[0]), listed.index(names[1])
    except ValueError:
        raise BalancerError(f'JointState without the joints {tuple(names)}: it names '
                            f'{listed}') from None
    position, velocity = message.position, message.velocity
    if len(position) != len(listed) or len(velocity) != len(listed):
        raise BalancerError(f'JointState with {len(listed)} name(s) but {len(position)} '
                            f'position(s) and {len(velocity)} velocity(ies)')
    state = JointState(position[i], position[j], velocity[i], velocity[j])
    if not (math.isfinite(state.q1) and math.isfinite(state.q2) and math.isfinite(state.q1_dot)
            and math.isfinite(state.q2_dot)):
        raise BalancerError(f'JointState values must be finite, got {names[0]} '
                            f'{state.q1} rad, {state.q1_dot} rad/s, {names[1]} {state.q2} rad, '
                            f'{state.q2_dot} rad/s')
    return state


