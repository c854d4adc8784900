"""The plant's command watchdog (real-time mode): no fresh command for too long -> safe state.

Counted in plant steps, i.e. in the robot's own (sim) time: the robot falls, and a held command
acts on it, in sim time; a plant process that is itself late ticks late and does not trip it
early; and the step at which it trips follows from the step at which the last fresh command
arrived alone, whatever the machine's load. It latches (the convention of an emergency stop):
once tripped it stays tripped, and a command that arrives afterwards does not re-arm it, because
a controller that comes back after a stall would start from a state the robot has left. Pure
Python, no rclpy; the plant node and the offline simulator's CommandLink both use it.
"""

from __future__ import annotations

from balancer_plant.checks import check_number
from balancer_plant.jit import jitable

COMMAND_WATCHDOG = 0.05
"""Default bound (s of sim time without a fresh command): 50 periods at 1 kHz. The longest run of
steps without their own command measured in a 5 s real-time run (one process, quiet machine) was
8 periods; a robot holding a stale torque for 50 ms has not fallen yet."""

TRIPPED = 'command watchdog: no fresh command'
"""How a tripped watchdog's reason begins (/plant_status.safe_state_reason, the bringup's fault)."""

MAX_WATCHDOG = 3600.0
"""Longest command watchdog bound accepted (s)."""


def link_watchdog(delay: float) -> float:
    """The default bound behind a link with a fixed ``delay`` (s): no command at all can arrive
    for the first ``delay`` s of a run, so the delay comes on top of :data:`COMMAND_WATCHDOG`."""
    return COMMAND_WATCHDOG + delay


def watchdog_steps(seconds: float, period: float) -> int:
    """The watchdog bound in whole plant steps: ``seconds`` rounded to periods, at least one."""
    check_number('command_watchdog', seconds, minimum=0.0, exclusive_minimum=True, unit='s')
    return max(1, round(seconds / period))


@jitable
def watchdog_observe(newest: int, seen_at: int, tripped_at: int, k: int, command_step: int,
                     limit: int) -> tuple[int, int, int]:
    """:meth:`CommandWatchdog.observe` on plain integers, -1 standing for None: the new
    (newest, seen_at, tripped_at)."""
    if tripped_at >= 0:
        return newest, seen_at, tripped_at
    if command_step > newest:
        return command_step, k, tripped_at
    if k - seen_at > limit:
        return newest, seen_at, k
    return newest, seen_at, tripped_at


class CommandWatchdog:
    """Trips once more than ``limit`` plant steps have passed without a fresh command.

    A command is fresh when it answers a later step than any command seen before (a late one
    still shows the sender is alive; a repeat does not). Armed at step 0: a controller that never
    answers trips it as well. With the last fresh command first seen at step j, steps j+1 ..
    j+limit hold it and step j+limit+1 is the first in the safe state: the actuator is safe at
    most ``limit + 1`` periods after the last fresh command arrived.
    """

    def __init__(self) -> None:
        self.newest = -1
        """Step answered by the freshest command seen (-1: none yet)."""
        self.seen_at = 0
        """Plant step at which that command was first seen (0 before any)."""
        self.tripped_at: int | None = None
        """Plant step at which the watchdog tripped, or None."""

    @property
    def tripped(self) -> bool:
        """Whether it has tripped (it stays tripped)."""
        return self.tripped_at is not None

    def observe(self, k: int, command_step: int | None, limit: int) -> bool:
        """Called before plant step ``k`` is integrated, with the step of the newest command the
        plant holds (None before any); True from the step at which it trips on."""
        self.newest, self.seen_at, tripped_at = watchdog_observe(
            self.newest, self.seen_at, -1 if self.tripped_at is None else self.tripped_at, k,
            -1 if command_step is None else command_step, limit)
        self.tripped_at = None if tripped_at < 0 else tripped_at
        return self.tripped_at is not None

    def reason(self, period: float, seconds: float) -> str:
        """Why it tripped, for /plant_status and the log ('' while it has not)."""
        if self.tripped_at is None:
            return ''
        last = ('no command at all since the start' if self.newest < 0 else
                f'the last fresh one answered step {self.newest} and arrived at step '
                f'{self.seen_at} (t = {self.seen_at * period:.3f} s)')
        return (f'{TRIPPED} for more than {seconds:g} s '
                f'({last}); actuator in its safe state from step {self.tripped_at} '
                f'(t = {self.tripped_at * period:.3f} s), latched')
