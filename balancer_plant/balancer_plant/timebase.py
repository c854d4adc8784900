"""Time as ROS carries it: integer nanoseconds (stamps, durations, bag log times) and seconds.

The one conversion between the two, used by the nodes, the bag writer and reader and the
reference schedule alike, so a sample time means the same integer everywhere. Pure.
"""

from __future__ import annotations

NS_PER_SECOND = 1_000_000_000


def seconds_to_ns(seconds: float) -> int:
    """Seconds as integer nanoseconds (the resolution of ROS stamps and durations)."""
    return round(seconds * 1e9)


def ns_to_seconds(ns: int) -> float:
    """Integer nanoseconds (a ROS stamp or duration) as seconds, correctly rounded."""
    return ns / 1e9


def split_ns(ns: int) -> tuple[int, int]:
    """(sec, nanosec) of a builtin_interfaces/Time or Duration for ``ns`` nanoseconds."""
    return ns // NS_PER_SECOND, ns % NS_PER_SECOND


def join_ns(sec: int, nanosec: int) -> int:
    """Integer nanoseconds of a (sec, nanosec) stamp or duration."""
    return int(sec) * NS_PER_SECOND + int(nanosec)
