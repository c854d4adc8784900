"""A command profile as the reference node's messages: setpoints for steps, trajectories otherwise.

Steps become setpoints; ramps and piecewise lines become trajectories of positions only (linear
interpolation, which reproduces the profile exactly); sines become dense points carrying position,
velocity and acceleration (quintic Hermite, within ~1e-12 rad at the default spacing). Pure.
"""

from __future__ import annotations

import math

from balancer_bringup_scripts.profile import CommandProfile
from balancer_control.reference_schedule import (
    Entry,
    ReferenceSchedule,
    Setpoint,
    Trajectory,
    TrajectoryPoint,
)
from balancer_plant.timebase import ns_to_seconds, seconds_to_ns

SINE_SPACING = 0.01
"""Default time between the points of a sine (s)."""


def profile_entries(profile: CommandProfile, sine_spacing: float = SINE_SPACING) -> list[Entry]:
    """The schedule entries that reproduce ``profile``, in time order, stamps in whole ns."""
    entries: list[Entry] = []
    if not profile.segments or profile.segments[0].at > 0.0:
        entries.append(Setpoint(0.0, profile.initial))
    for index, segment in enumerate(profile.segments):
        start = profile.start_value(index)
        if segment.kind == 'step' or (segment.kind == 'ramp' and segment.duration == 0.0):
            entries.append(Setpoint(segment.at, segment.value))
        elif segment.kind == 'ramp':
            entries.append(Trajectory(segment.at, (TrajectoryPoint(0.0, start),
                                                   TrajectoryPoint(segment.duration,
                                                                   segment.value))))
        elif segment.kind == 'points':
            entries.append(Trajectory(segment.at, (TrajectoryPoint(0.0, start), *(
                TrajectoryPoint(t, value) for t, value in segment.points))))
        else:
            count = max(math.ceil(segment.duration / sine_spacing - 1e-9), 1)
            points = []
            for j in range(count + 1):
                tau = segment.duration * j / count
                sample = profile.moving_sample(index, tau)
                points.append(TrajectoryPoint(tau, sample.q2, sample.q2_dot, sample.q2_ddot))
            entries.append(Trajectory(segment.at, tuple(points)))
    return [quantised(entry) for entry in entries]


def quantised(entry: Entry) -> Entry:
    """The entry with its times rounded to whole nanoseconds, as a ROS message carries them."""
    def ns(t: float) -> float:
        return ns_to_seconds(seconds_to_ns(t))
    if isinstance(entry, Setpoint):
        return Setpoint(ns(entry.start), entry.q2)
    return Trajectory(ns(entry.start), tuple(
        TrajectoryPoint(ns(p.time), p.position, p.velocity, p.acceleration)
        for p in entry.points))


def profile_schedule(profile: CommandProfile, sine_spacing: float = SINE_SPACING
                     ) -> ReferenceSchedule:
    """A schedule holding :func:`profile_entries` (what the controller ends up with)."""
    schedule = ReferenceSchedule()
    for entry in profile_entries(profile, sine_spacing):
        schedule.add(entry)
    return schedule
