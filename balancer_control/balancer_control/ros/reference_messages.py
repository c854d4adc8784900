"""Schedule entries <-> ROS messages (BalanceSetpoint, JointTrajectory), checked on the way in."""

from __future__ import annotations

from typing import Any

from builtin_interfaces.msg import Duration
from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint

from balancer_control.reference_schedule import (
    Entry,
    Setpoint,
    Trajectory,
    check_setpoint,
    check_trajectory,
)
from balancer_msgs.msg import BalanceSetpoint
from balancer_plant.ros.conversions import stamp, stamp_to_ns
from balancer_plant.timebase import ns_to_seconds, seconds_to_ns, split_ns
from balancer_plant.topics import HIP_JOINT


def entry_message(entry: Entry) -> BalanceSetpoint | JointTrajectory:
    """The message that carries a schedule entry (times in whole nanoseconds)."""
    if isinstance(entry, Setpoint):
        message = BalanceSetpoint(q2=float(entry.q2))
        message.header.stamp = stamp(seconds_to_ns(entry.start))
        return message
    trajectory = JointTrajectory(joint_names=[HIP_JOINT])
    trajectory.header.stamp = stamp(seconds_to_ns(entry.start))
    for point in entry.points:
        sec, nanosec = split_ns(seconds_to_ns(point.time))
        trajectory.points.append(JointTrajectoryPoint(
            positions=[point.position],
            velocities=[] if point.velocity is None else [point.velocity],
            accelerations=[] if point.acceleration is None else [point.acceleration],
            time_from_start=Duration(sec=sec, nanosec=nanosec)))
    return trajectory


def setpoint_entry(message: Any, now: float) -> Setpoint:
    """A checked setpoint from a BalanceSetpoint; a stamp before ``now`` (or zero) means now."""
    start = max(ns_to_seconds(stamp_to_ns(message.header.stamp)), now)
    return check_setpoint(start, message.q2)


def trajectory_entry(message: Any, now: float) -> Trajectory:
    """A checked trajectory from a JointTrajectory; a stamp before ``now`` means now."""
    start = max(ns_to_seconds(stamp_to_ns(message.header.stamp)), now)
    points = list(message.points)
    return check_trajectory(
        start, list(message.joint_names),
        [ns_to_seconds(stamp_to_ns(p.time_from_start)) for p in points],
        [list(p.positions) for p in points], [list(p.velocities) for p in points],
        [list(p.accelerations) for p in points])
