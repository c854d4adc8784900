"""The plant's steppers: lockstep handshake and bounded wait; real time's clock, lateness, gaps."""

from __future__ import annotations

from balancer_plant.stepping import (
    MAX_CATCH_UP,
    LockstepStepper,
    RealtimeStepper,
    late_summary,
)

TS = 0.001


def test_a_lockstep_step_needs_its_own_command() -> None:
    stepper = LockstepStepper()
    assert stepper.ready(3, 3)
    assert not stepper.ready(3, 2)  # the previous step's command
    assert not stepper.ready(3, 4)  # a command for a step not yet published
    assert not stepper.ready(0, None)
    stepper.published(10.0)
    assert not stepper.overdue(11.0, 1.0)
    assert stepper.overdue(11.5, 1.0)


def test_the_real_time_clock_runs_only_from_step_0s_command() -> None:
    stepper = RealtimeStepper(TS, max_catch_up=10)
    assert not stepper.started
    assert stepper.due(0, 100.0) == 0  # however late it is: the loop is not closed yet
    assert stepper.arrived(0, 0)
    stepper.start(5.0)
    assert stepper.due(1, 5.0005) == 0  # step 1 is due at 5.001
    assert stepper.due(1, 5.0015) == 1
    assert stepper.due(1, 5.0035) == 3  # behind: catch up
    assert stepper.due(1, 6.0) == 10  # far behind: a bounded burst per wake-up
    plant = RealtimeStepper(TS)
    plant.start(5.0)
    assert plant.due(1, 6.0) == MAX_CATCH_UP == 1  # the plant's: no burst


def test_a_command_is_counted_by_how_many_periods_late_it_came() -> None:
    stepper = RealtimeStepper(TS)
    assert stepper.arrived(0, 0)  # in time
    assert stepper.arrived(1, 2)  # step 1 integrated without it: 1 period late
    assert stepper.arrived(2, 5)  # 3 periods late
    assert not stepper.arrived(2, 5)  # a repeat: nothing new
    assert not stepper.arrived(1, 6)  # older than the newest: not used
    assert stepper.histogram() == [1, 1, 0, 1]
    assert stepper.late == 2
    assert stepper.missing == 0
    assert late_summary(stepper.histogram()) == ('1 in time, 1 1 period late, 1 2 or more periods '
                                                 'late (max 3)')


def test_a_delay_is_lateness_and_a_lost_command_is_missing() -> None:
    delayed = RealtimeStepper(TS)
    for j in range(100):  # a link of 20 periods: every command 20 periods late, none missing
        assert delayed.arrived(j, j + 20)
    assert delayed.histogram()[20] == 100
    assert delayed.missing == 0
    lossy = RealtimeStepper(TS)
    for j in (0, 1, 4, 5, 9):  # 2, 3, 6, 7, 8 never came
        lossy.arrived(j, j)
    assert lossy.missing == 5
    assert lossy.late == 0
    assert lossy.missing_at_end(12) == 5 + 2  # steps 10 and 11 never got theirs either
