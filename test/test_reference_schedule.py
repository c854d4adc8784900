"""The controller's reference schedule and the profile -> messages plan (pure, no rclpy)."""

from __future__ import annotations

import math

import pytest

from balancer_bringup_scripts.profile import CommandProfile, Segment
from balancer_bringup_scripts.reference_plan import profile_entries, profile_schedule
from balancer_bringup_scripts.scenario import load_scenario, shipped_scenarios
from balancer_control.controllers.base import Reference
from balancer_control.reference_schedule import (
    ReferenceSchedule,
    ScheduleError,
    Setpoint,
    Trajectory,
    TrajectoryPoint,
    check_setpoint,
    check_trajectory,
)


@pytest.mark.parametrize('name', sorted(shipped_scenarios()))
def test_schedule_of_each_shipped_profile_equals_the_profile_at_every_sample(name: str) -> None:
    scenario = load_scenario(name)
    schedule = profile_schedule(scenario.command)
    profile = scenario.command
    kinds = {segment.kind for segment in profile.segments}
    for k in range(round(scenario.duration / scenario.control_period) + 1):
        t = k * scenario.control_period
        expected, got = profile(t), schedule.sample(t)
        assert got is not None
        if kinds <= {'step', 'ramp', 'points'}:
            assert got == expected, t  # steps, ramps and lines: exactly
        else:
            assert got.q2 == pytest.approx(expected.q2, abs=1e-9), t
            assert got.q2_dot == pytest.approx(expected.q2_dot, abs=1e-9), t
            assert got.q2_ddot == pytest.approx(expected.q2_ddot, abs=1e-6), t


def test_ramp_points_and_sine_profile_is_reproduced() -> None:
    profile = CommandProfile(0.1, [
        Segment('ramp', 0.25, value=-0.5, duration=0.75),
        Segment('points', 1.5, duration=0.6, points=((0.2, 0.3), (0.6, -0.2))),
        Segment('sine', 2.5, amplitude=0.4, frequency=1.5, duration=1.0),
        Segment('step', 4.0, value=0.2)])
    schedule = profile_schedule(profile)
    assert [type(e).__name__ for e in schedule.entries] == ['Setpoint', 'Trajectory',
                                                           'Trajectory', 'Trajectory', 'Setpoint']
    for k in range(5001):
        t = k * 0.001
        expected, got = profile(t), schedule.sample(t)
        assert got is not None
        assert got.q2 == pytest.approx(expected.q2, abs=1e-9), t
        assert got.q2_dot == pytest.approx(expected.q2_dot, abs=1e-7), t
        if t < 2.5:
            assert got == expected, t


def test_quintic_hermite_matches_a_quintic_polynomial_exactly() -> None:
    def p(t: float) -> tuple[float, float, float]:
        return (0.1 + 0.2 * t - 0.3 * t**2 + 0.4 * t**3 - 0.5 * t**4 + 0.6 * t**5,
                0.2 - 0.6 * t + 1.2 * t**2 - 2.0 * t**3 + 3.0 * t**4,
                -0.6 + 2.4 * t - 6.0 * t**2 + 12.0 * t**3)
    trajectory = Trajectory(0.0, tuple(TrajectoryPoint(t, *p(t)) for t in (0.0, 0.7)))
    for tau in (0.1, 0.35, 0.69):
        sample = trajectory.sample(tau)
        assert (sample.q2, sample.q2_dot, sample.q2_ddot) == pytest.approx(p(tau), abs=1e-12)
        assert sample.q2_dddot == pytest.approx(2.4 - 12.0 * tau + 36.0 * tau**2, abs=1e-9)


def test_cubic_hermite_with_velocities_only() -> None:
    trajectory = check_trajectory(0.0, ['hip'], [0.0, 1.0], [[0.0], [1.0]], [[0.0], [0.0]])
    middle = trajectory.sample(0.5)
    assert middle.q2 == pytest.approx(0.5)
    assert middle.q2_dot == pytest.approx(1.5)  # 3 t^2 - 2 t^3: slope 6 t (1 - t)


def test_a_trajectory_holds_its_last_position_and_later_entries_take_over() -> None:
    schedule = ReferenceSchedule()
    schedule.add(Setpoint(0.0, 0.0))
    schedule.add(check_trajectory(1.0, ['hip'], [0.0, 1.0], [[0.0], [-1.0]]))
    schedule.add(Setpoint(3.0, 0.5))
    assert schedule.sample(0.5) == Reference(0.0)
    assert schedule.sample(1.5) == Reference(-0.5, -1.0)
    assert schedule.sample(2.5) == Reference(-1.0)
    assert schedule.sample(3.0) == Reference(0.5)
    assert schedule.counts() == (2, 1)


def test_nothing_before_the_first_entry_and_same_start_replaces() -> None:
    schedule = ReferenceSchedule()
    schedule.add(Setpoint(1.0, 0.2))
    assert schedule.sample(0.999) is None
    schedule.add(Setpoint(1.0, 0.3))
    assert len(schedule) == 1
    assert schedule.sample(1.0) == Reference(0.3)


def test_a_trajectory_starting_after_its_stamp_begins_from_the_present_reference() -> None:
    schedule = ReferenceSchedule()
    schedule.add(Setpoint(0.0, -1.0))
    stored = schedule.add(check_trajectory(2.0, ['hip'], [1.0], [[0.0]]))
    assert isinstance(stored, Trajectory)
    assert stored.points[0] == TrajectoryPoint(0.0, -1.0)
    assert schedule.sample(2.5) == Reference(-0.5, 1.0)
    with pytest.raises(ScheduleError, match='no earlier reference'):
        ReferenceSchedule().add(check_trajectory(0.0, ['hip'], [1.0], [[0.0]]))


@pytest.mark.parametrize(('kwargs', 'message'), [
    ({'joint_names': ['foot']}, "joint_names must be \\['hip'\\]"),
    ({'joint_names': ['hip', 'foot']}, 'joint_names'),
    ({'times': [], 'positions': []}, 'no points'),
    ({'times': [0.0, 0.0]}, 'not after the previous point'),
    ({'times': [0.5, 0.2]}, 'times must increase'),
    ({'times': [0.0, math.nan]}, 'time_from_start must be finite'),
    ({'positions': [[0.0], [math.nan]]}, 'position must be finite'),
    ({'positions': [[0.0], [5.0]]}, 'beyond'),
    ({'positions': [[0.0], [1.0, 2.0]]}, 'one position'),
    ({'velocities': [[0.0], [500.0]]}, 'velocity = 500'),
    ({'velocities': [[0.0], []]}, 'one value per point'),
    ({'accelerations': [[0.0], [0.0]]}, 'need velocities'),
    ({'times': [0.0, 0.001], 'positions': [[0.0], [1.0]]}, 'velocity implied'),
])
def test_bad_trajectories_are_refused_with_a_reason(kwargs: dict[str, object],
                                                    message: str) -> None:
    fields: dict[str, object] = {'joint_names': ['hip'], 'times': [0.0, 1.0],
                                 'positions': [[0.0], [0.5]]}
    fields.update(kwargs)
    with pytest.raises(ScheduleError, match=message):
        check_trajectory(0.0, **fields)  # type: ignore[arg-type]


@pytest.mark.parametrize(('start', 'q2', 'message'), [
    (0.0, math.nan, 'setpoint q2 must be finite'), (0.0, 4.0, 'beyond'),
    (-1.0, 0.0, 'start time'), (math.inf, 0.0, 'start time')])
def test_bad_setpoints_are_refused(start: float, q2: float, message: str) -> None:
    with pytest.raises(ScheduleError, match=message):
        check_setpoint(start, q2)


def test_plan_stamps_are_whole_nanoseconds_and_a_late_first_segment_gets_the_initial() -> None:
    profile = CommandProfile(-1.0, [Segment('step', 0.3000000001234, value=0.0)])
    entries = profile_entries(profile)
    assert entries[0] == Setpoint(0.0, -1.0)
    assert entries[1] == Setpoint(0.3, 0.0)
