"""When the plant integrates its next step: lockstep (on the step's command) or on the wall clock.

Pure bookkeeping for the plant node (no rclpy, no clock of its own: the node passes the wall time
in), so both disciplines are tested without a graph:

- :class:`LockstepStepper`: step k is integrated once the /hip_command for step k is in; a
  bounded wall-clock wait says what is missing.
- :class:`RealtimeStepper`: the loop is closed before the clock runs (step 0 is integrated in
  lockstep, on its own command, with the same bounded wait); from then on step k is due at
  ``start + k Ts`` on the wall clock and is integrated with the latest command. Every command is
  counted by how many periods late it arrived (0: before its step was integrated), and a step for
  which no command ever arrives (a gap in the steps the commands answer) is missing: a link delay
  shows as lateness, a lost command as missing.
"""

from __future__ import annotations

import math
from collections import Counter

from balancer_plant.timebase import seconds_to_ns

MAX_CATCH_UP = 1
"""Steps a real-time plant integrates at most per wake-up when it is behind the wall clock. One:
in one process the nodes share one executor, and bursts of steps starved the sensors and the
controller (measured with 10: a 2 s run behind a lossy link got 9 commands in 305 steps, and
fell); a plant that cannot keep up then runs slower than the wall clock, which the bringup's
real-time factor shows."""


def step_ns(k: int, period: float) -> int:
    """The stamp (ns) of step k: t_k = k Ts in whole nanoseconds."""
    return seconds_to_ns(k * period)


class LockstepStepper:
    """The lockstep handshake of one step and its bounded wait."""

    def __init__(self) -> None:
        self.waiting_since = 0.0
        """Wall time (s, monotonic) at which the present step's state was published."""

    def published(self, now: float) -> None:
        """The present step's state left the plant at ``now``: its wait starts."""
        self.waiting_since = now

    def ready(self, k: int, command_step: int | None) -> bool:
        """Whether step k has its command."""
        return command_step == k

    def overdue(self, now: float, timeout: float) -> bool:
        """Whether the present step has waited longer than ``timeout`` s."""
        return now - self.waiting_since > timeout


def late_summary(histogram: list[int]) -> str:
    """'1990 in time, 9 one period late, 2 two or more (max 3)' from a lateness histogram."""
    on_time = histogram[0] if histogram else 0
    one = histogram[1] if len(histogram) > 1 else 0
    more = sum(histogram[2:])
    text = f'{on_time} in time, {one} 1 period late'
    if more:
        text += f', {more} 2 or more periods late (max {len(histogram) - 1})'
    return text


class RealtimeStepper:
    """The real-time plant's clock, its lateness histogram and its missing count."""

    def __init__(self, period: float, max_catch_up: int = MAX_CATCH_UP) -> None:
        self.period = period
        self.max_catch_up = max_catch_up
        self.started_at: float | None = None
        """Wall time (s, monotonic) at which step 0 was integrated; None before."""
        self.lateness: Counter[int] = Counter()
        """Periods late -> commands (0: arrived before its step was integrated)."""
        self.newest = -1
        """The latest step a command answered (-1: none yet)."""
        self.missing = 0
        """Steps no command answered, known from a gap (a later step's command arrived first)."""

    @property
    def started(self) -> bool:
        """Whether the clock runs (step 0 was integrated on its own command)."""
        return self.started_at is not None

    def start(self, now: float) -> None:
        """Step 0 is integrated at ``now``: step k is due at now + k Ts."""
        self.started_at = now

    def due(self, k: int, now: float) -> int:
        """How many steps (from step k on) to integrate at ``now``: 0 while it is early."""
        if self.started_at is None:
            return 0
        behind = math.floor((now - self.started_at) / self.period) + 1 - k
        return max(0, min(behind, self.max_catch_up))

    def arrived(self, command_step: int, k: int) -> bool:
        """A command for ``command_step`` arrived while step k is the next to integrate; False
        for a repeat or an older one (nothing new: not counted, not used)."""
        if command_step <= self.newest:
            return False
        self.missing += command_step - self.newest - 1
        self.newest = command_step
        self.lateness[max(0, k - command_step)] += 1
        return True

    @property
    def late(self) -> int:
        """Commands that arrived after their step was integrated."""
        return sum(count for periods, count in self.lateness.items() if periods > 0)

    def histogram(self) -> list[int]:
        """Commands by periods late: index i counts those i periods late ([] before any)."""
        if not self.lateness:
            return []
        return [self.lateness.get(i, 0) for i in range(max(self.lateness) + 1)]

    def missing_at_end(self, steps: int) -> int:
        """Missing steps once the run is over after ``steps`` integrated steps: the gaps, and
        the steps after the last command."""
        return self.missing + max(0, steps - 1 - self.newest)
