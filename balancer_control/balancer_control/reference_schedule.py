"""The controller's time-indexed reference: setpoints and hip trajectories, sampled at t_k.

A setpoint holds q2d from its start time until the next entry. A trajectory gives points
(time from its start, q2d and optionally its velocity and acceleration): between points q2d is
linear (positions only), a cubic Hermite (with velocities) or a quintic Hermite (with
accelerations) curve; after its last point the last position holds. Entries come from ROS
messages (BalanceSetpoint, JointTrajectory), so they are checked here and refused with a reason.
Pure Python, no rclpy: the controller node and the tests call it alike.
"""

from __future__ import annotations

import bisect
import itertools
import math
from collections.abc import Sequence
from dataclasses import dataclass

from balancer_control.controllers.base import Reference
from balancer_plant.errors import BalancerError
from balancer_plant.topics import HIP_JOINT

MAX_ANGLE = math.pi
"""Largest |q2d| accepted (rad): link 2 folded back onto link 1 is the mechanical limit."""
MAX_VELOCITY = 50.0
"""Largest |q2d'| accepted (rad/s), given or implied by two points; beyond it is a typo."""
MAX_ACCELERATION = 1.0e4
"""Largest |q2d''| accepted (rad/s^2)."""
SWEEP_SAMPLES = 8
"""Samples inside each Hermite segment when finding the range a trajectory sweeps."""


class ScheduleError(BalancerError):
    """A setpoint or trajectory that cannot be followed; the message says which field is wrong."""


@dataclass(frozen=True)
class Setpoint:
    """Hold q2d = ``q2`` (rad) from ``start`` (s) on."""

    start: float
    q2: float


@dataclass(frozen=True)
class TrajectoryPoint:
    """One point: ``time`` (s) after the trajectory's start, q2d (rad), q2d' and q2d'' or None."""

    time: float
    position: float
    velocity: float | None = None
    acceleration: float | None = None


@dataclass(frozen=True)
class Trajectory:
    """A q2d trajectory starting at ``start`` (s); validated by :func:`check_trajectory`."""

    start: float
    points: tuple[TrajectoryPoint, ...]

    @property
    def end(self) -> float:
        """Time (s) of the last point."""
        return self.start + self.points[-1].time

    def sample(self, tau: float) -> Reference:
        """The reference ``tau`` s after the start (the last position once it is over)."""
        points = self.points
        if tau >= points[-1].time:
            return Reference(points[-1].position)
        index = max(bisect.bisect_right([p.time for p in points], tau) - 1, 0)
        return _interpolate(points[index], points[index + 1], tau)

    def swept_range(self) -> tuple[float, float]:
        """The lowest and highest q2d (rad) the trajectory passes through: its points and, where
        a Hermite segment may overshoot them, SWEEP_SAMPLES samples inside that segment."""
        values = [point.position for point in self.points]
        for a, b in itertools.pairwise(self.points):
            if a.velocity is not None and b.velocity is not None:
                step = (b.time - a.time) / (SWEEP_SAMPLES + 1)
                values.extend(_interpolate(a, b, a.time + i * step).q2
                              for i in range(1, SWEEP_SAMPLES + 1))
        return min(values), max(values)


Entry = Setpoint | Trajectory


def _interpolate(a: TrajectoryPoint, b: TrajectoryPoint, tau: float) -> Reference:
    """Linear, cubic or quintic Hermite between two points, by what the points carry."""
    h = b.time - a.time
    u = tau - a.time
    dp = b.position - a.position
    if a.velocity is None or b.velocity is None:
        rate = dp / h
        return Reference(a.position + rate * u, rate)
    v0, v1 = a.velocity, b.velocity
    if a.acceleration is None or b.acceleration is None:
        c = (a.position, v0, (3.0 * dp / h - 2.0 * v0 - v1) / h, (-2.0 * dp / h + v0 + v1) / h ** 2,
             0.0, 0.0)
    else:
        a0, a1 = a.acceleration, b.acceleration
        # What the cubic, quartic and quintic terms must add at u = h to p, p' and p''.
        dq = dp - v0 * h - 0.5 * a0 * h * h
        dv = (v1 - v0 - a0 * h) * h
        da = (a1 - a0) * h * h
        c = (a.position, v0, 0.5 * a0, (10.0 * dq - 4.0 * dv + 0.5 * da) / h ** 3,
             (-15.0 * dq + 7.0 * dv - da) / h ** 4, (6.0 * dq - 3.0 * dv + 0.5 * da) / h ** 5)
    q = c[0] + u * (c[1] + u * (c[2] + u * (c[3] + u * (c[4] + u * c[5]))))
    q_dot = c[1] + u * (2.0 * c[2] + u * (3.0 * c[3] + u * (4.0 * c[4] + u * 5.0 * c[5])))
    q_ddot = 2.0 * c[2] + u * (6.0 * c[3] + u * (12.0 * c[4] + u * 20.0 * c[5]))
    q_dddot = 6.0 * c[3] + u * (24.0 * c[4] + u * 60.0 * c[5])
    return Reference(q, q_dot, q_ddot, q_dddot)


def _finite(where: str, value: float, limit: float, unit: str) -> float:
    """``value`` as a float if finite and within +-limit, else ReferenceRejected."""
    number = float(value)
    if not math.isfinite(number):
        raise ScheduleError(f'{where} must be finite, got {number}')
    if abs(number) > limit:
        raise ScheduleError(f'{where} = {number:g} {unit} is beyond +-{limit:g} {unit}')
    return number


def check_start(start: float, where: str) -> float:
    """A start time (s): finite and not negative."""
    number = float(start)
    if not math.isfinite(number) or number < 0.0:
        raise ScheduleError(f'{where}: start time must be a finite time >= 0 s, got {number}')
    return number


def check_setpoint(start: float, q2: float) -> Setpoint:
    """A validated setpoint (q2d finite and within +-pi)."""
    return Setpoint(check_start(start, 'setpoint'),
                    _finite('setpoint q2', q2, MAX_ANGLE, 'rad'))


def _optional_column(where: str, rows: Sequence[Sequence[float]], count: int
                     ) -> list[float] | None:
    """One value per point, or None when every point leaves the field empty."""
    lengths = {len(row) for row in rows}
    if lengths == {0}:
        return None
    if lengths != {1}:
        raise ScheduleError(f'{where}: give one value per point (joint hip) or none at all; '
                                f'got lengths {[len(row) for row in rows]}')
    return [float(row[0]) for row in rows][:count]


def check_trajectory(start: float, joint_names: Sequence[str], times: Sequence[float],
                     positions: Sequence[Sequence[float]],
                     velocities: Sequence[Sequence[float]] | None = None,
                     accelerations: Sequence[Sequence[float]] | None = None) -> Trajectory:
    """A validated hip trajectory from JointTrajectory fields (times in s from ``start``)."""
    start = check_start(start, 'trajectory')
    if list(joint_names) != [HIP_JOINT]:
        raise ScheduleError(f'trajectory joint_names must be [{HIP_JOINT!r}] (only the hip is '
                                f'actuated), got {list(joint_names)}')
    count = len(times)
    if count == 0:
        raise ScheduleError('trajectory has no points')
    velocities = velocities if velocities is not None else [[] for _ in range(count)]
    accelerations = accelerations if accelerations is not None else [[] for _ in range(count)]
    if not len(positions) == len(velocities) == len(accelerations) == count:
        raise ScheduleError('trajectory points differ in number of times and values')
    if any(len(row) != 1 for row in positions):
        raise ScheduleError(f'trajectory positions: every point needs one position (hip), '
                                f'got lengths {[len(row) for row in positions]}')
    position = [_finite(f'trajectory point {i} position', row[0], MAX_ANGLE, 'rad')
                for i, row in enumerate(positions)]
    velocity = _optional_column('trajectory velocities', velocities, count)
    acceleration = _optional_column('trajectory accelerations', accelerations, count)
    if acceleration is not None and velocity is None:
        raise ScheduleError('trajectory accelerations need velocities too')
    previous = -math.inf
    points = []
    for i, time in enumerate(times):
        t = float(time)
        if not math.isfinite(t) or t < 0.0:
            raise ScheduleError(f'trajectory point {i} time_from_start must be finite and '
                                    f'>= 0 s, got {t}')
        if t <= previous:
            raise ScheduleError(f'trajectory point {i} time_from_start {t:g} s is not after '
                                    f'the previous point ({previous:g} s): times must increase')
        if i > 0 and velocity is None:
            _finite(f'trajectory velocity implied between points {i - 1} and {i}',
                    (position[i] - position[i - 1]) / (t - previous), MAX_VELOCITY, 'rad/s')
        points.append(TrajectoryPoint(
            t, position[i],
            None if velocity is None else _finite(f'trajectory point {i} velocity', velocity[i],
                                                  MAX_VELOCITY, 'rad/s'),
            None if acceleration is None else _finite(f'trajectory point {i} acceleration',
                                                      acceleration[i], MAX_ACCELERATION,
                                                      'rad/s^2')))
        previous = t
    return Trajectory(start, tuple(points))


class ReferenceSchedule:
    """Setpoints and trajectories by start time; :meth:`sample` gives the reference at t."""

    def __init__(self) -> None:
        self._entries: list[Entry] = []
        self._starts: list[float] = []

    def __len__(self) -> int:
        return len(self._entries)

    @property
    def entries(self) -> tuple[Entry, ...]:
        """The entries in start-time order."""
        return tuple(self._entries)

    def counts(self) -> tuple[int, int]:
        """How many setpoints and trajectories the schedule holds."""
        setpoints = sum(isinstance(entry, Setpoint) for entry in self._entries)
        return setpoints, len(self._entries) - setpoints

    def prepare(self, entry: Entry) -> Entry:
        """The entry as :meth:`add` stores it (to check before adding it).

        A trajectory whose first point is after its start begins from the reference the
        schedule gives at its start (as a ROS trajectory controller starts from where it is).
        """
        if isinstance(entry, Trajectory) and entry.points[0].time > 0.0:
            return self._anchored(entry)
        return entry

    def add(self, entry: Entry) -> Entry:
        """Insert an entry (one with the same start replaces it); return what was stored."""
        entry = self.prepare(entry)
        index = bisect.bisect_left(self._starts, entry.start)
        if index < len(self._starts) and self._starts[index] == entry.start:
            self._entries[index] = entry
        else:
            self._entries.insert(index, entry)
            self._starts.insert(index, entry.start)
        return entry

    def _anchored(self, trajectory: Trajectory) -> Trajectory:
        """The trajectory with a first point at time 0: the present reference at its start."""
        now = self.sample(trajectory.start)
        if now is None:
            raise ScheduleError('trajectory: its first point is after its start and there '
                                    'is no earlier reference to start from')
        first = trajectory.points[0]
        anchor = TrajectoryPoint(0.0, now.q2,
                                 None if first.velocity is None else now.q2_dot,
                                 None if first.acceleration is None else now.q2_ddot)
        return Trajectory(trajectory.start, (anchor, *trajectory.points))

    def entry_at(self, t: float) -> Entry | None:
        """The entry in effect at time t (s), or None before the first."""
        index = bisect.bisect_right(self._starts, t) - 1
        return self._entries[index] if index >= 0 else None

    def sample(self, t: float) -> Reference | None:
        """The reference at time t (s), or None before the first entry."""
        index = bisect.bisect_right(self._starts, t) - 1
        if index < 0:
            return None
        entry = self._entries[index]
        if isinstance(entry, Setpoint):
            return Reference(entry.q2)
        return entry.sample(t - entry.start)
