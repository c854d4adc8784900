"""Faults of the controller -> plant link: a fixed delay and a seeded Bernoulli loss (issue 6).

One model for both worlds, both on the sim clock. On the ROS graph the relay node
(:mod:`balancer_plant.ros.link_node`) passes every /hip_command through a :class:`LinkFaults`,
sent at its stamp (the sample instant it answers) and released by the plant's /clock; the
offline simulator passes every period's command through the same class (:class:`CommandLink`),
with the real-time plant node's late and missing counts and its command watchdog. Pure Python,
no rclpy.
"""

from __future__ import annotations

import random
from collections import deque
from dataclasses import dataclass
from typing import Generic, TypeVar

import numpy as np
import numpy.typing as npt

from balancer_plant.checks import check_number
from balancer_plant.errors import ParameterError
from balancer_plant.jit import jitable
from balancer_plant.timebase import seconds_to_ns
from balancer_plant.watchdog import CommandWatchdog, watchdog_observe, watchdog_steps

T = TypeVar('T')

MAX_DELAY = 10.0
"""Longest link delay accepted (s)."""


@dataclass(frozen=True)
class LinkParameters:
    """A link's faults: every message is lost with probability ``loss``, else delayed."""

    delay: float = 0.0
    """Fixed delay (s) of every message that gets through."""
    loss: float = 0.0
    """Probability (0..1) that a message is lost, drawn independently per message."""
    seed: int = 0
    """Seed of the loss draws: the same seed loses the same messages."""

    def __post_init__(self) -> None:
        check_number('link delay', self.delay, minimum=0.0, maximum=MAX_DELAY, unit='s')
        check_number('link loss', self.loss, minimum=0.0, maximum=1.0)
        if isinstance(self.seed, bool) or not isinstance(self.seed, int) or self.seed < 0:
            raise ParameterError(f'link seed must be a whole number >= 0, got {self.seed!r}')

    def describe(self) -> str:
        """One line for reports: 'delay 5 ms, loss 10 % (seed 1)'."""
        return f'delay {self.delay * 1e3:g} ms, loss {self.loss * 100:g} % (seed {self.seed})'



@jitable
def link_lost(draw: float, loss: float) -> bool:
    """Whether a message with this uniform draw in [0, 1) is lost at a loss probability."""
    return draw < loss


@jitable
def link_due(sent_ns: int, delay_ns: int, now_ns: int) -> bool:
    """Whether a message sent at ``sent_ns`` has arrived by ``now_ns``."""
    return sent_ns + delay_ns <= now_ns


class LinkFaults(Generic[T]):
    """A one-way link: each message is lost (seeded Bernoulli) or delivered ``delay`` later.

    Times are integer nanoseconds on the caller's clock. A fixed delay keeps the order, so
    delivery is first in, first out. One random draw per message whatever
    the loss: with one seed, the messages lost at a loss p are among those lost at any larger p.
    """

    def __init__(self, parameters: LinkParameters) -> None:
        self.parameters = parameters
        self.delay_ns = seconds_to_ns(parameters.delay)
        self._random = random.Random(parameters.seed)
        self._queue: deque[tuple[int, T]] = deque()
        self.sent = 0
        """Messages offered to the link."""
        self.dropped = 0
        """Messages it lost."""
        self.delivered = 0
        """Messages it has handed on."""

    def send(self, now_ns: int, item: T) -> bool:
        """Offer a message sent at ``now_ns``; False if the link lost it."""
        self.sent += 1
        if link_lost(self._random.random(), self.parameters.loss):
            self.dropped += 1
            return False
        self._queue.append((now_ns, item))
        return True

    def deliver(self, now_ns: int) -> list[T]:
        """The messages whose delay is over at ``now_ns``, oldest first."""
        queue = self._queue
        out = []
        while queue and link_due(queue[0][0], self.delay_ns, now_ns):
            out.append(queue.popleft()[1])
        self.delivered += len(out)
        return out

    @property
    def pending(self) -> int:
        """Messages in flight (sent, not lost, not yet delivered)."""
        return len(self._queue)

    def counts(self) -> dict[str, int]:
        """sent, dropped, delivered and pending, for status reports."""
        return {'sent': self.sent, 'dropped': self.dropped, 'delivered': self.delivered,
                'pending': self.pending}


IntArray = npt.NDArray[np.int64]
FloatArray = npt.NDArray[np.float64]

LINK_K, LINK_HEAD, LINK_SIZE, LINK_HELD_STEP, LINK_LATE, LINK_MISSING = range(6)
LINK_NEWEST, LINK_SEEN_AT, LINK_TRIPPED_AT, LINK_DROPPED = range(6, 10)
"""Slots of :class:`CommandLink`'s integer state (-1 standing for None)."""
LINK_SLOTS = 10


def link_draws(parameters: LinkParameters, count: int) -> FloatArray:
    """The first ``count`` loss draws of a link's seed, one per message (as :class:`LinkFaults`
    and :class:`CommandLink` draw them)."""
    generator = random.Random(parameters.seed)
    return np.array([generator.random() for _ in range(count)], dtype=np.float64)


@jitable
def link_transfer(ints: IntArray, steps: IntArray, values: FloatArray, held: float,
                  command: float, draw: float, loss: float, delay_ns: int, period_ns: int,
                  limit: int) -> float:
    """One period of :class:`CommandLink`: send ``command`` (lost if ``draw < loss``), deliver
    what is due (a first-in-first-out ring in ``steps``/``values``), count late and missing
    commands, observe the watchdog; returns the command the plant integrates with."""
    k = ints[LINK_K]
    now = k * period_ns
    capacity = len(steps)
    if not link_lost(draw, loss):
        tail = (ints[LINK_HEAD] + ints[LINK_SIZE]) % capacity
        steps[tail] = k
        values[tail] = command
        ints[LINK_SIZE] += 1
    else:
        ints[LINK_DROPPED] += 1
    while ints[LINK_SIZE] > 0 and link_due(steps[ints[LINK_HEAD]] * period_ns, delay_ns, now):
        head = ints[LINK_HEAD]
        if steps[head] < k:
            ints[LINK_LATE] += 1
        ints[LINK_HELD_STEP] = steps[head]
        held = values[head]
        ints[LINK_HEAD] = (head + 1) % capacity
        ints[LINK_SIZE] -= 1
    if ints[LINK_HELD_STEP] != k:
        ints[LINK_MISSING] += 1
    ints[LINK_NEWEST], ints[LINK_SEEN_AT], ints[LINK_TRIPPED_AT] = watchdog_observe(
        ints[LINK_NEWEST], ints[LINK_SEEN_AT], ints[LINK_TRIPPED_AT], k, ints[LINK_HELD_STEP],
        limit)
    ints[LINK_K] = k + 1
    return held


class CommandLink:
    """Offline: what the real-time plant node gets through the link, period by period.

    The command u_k computed from the sample at t_k is sent at t_k and, if not lost, arrives at
    t_k + d; step j is integrated with the newest command that has arrived by t_j, so a delay d
    shifts the commands by ceil(d / Ts) periods (the relay node releases a command when the
    plant's /clock reaches its stamp plus d, just before the plant integrates that step). As in
    the plant node, a step integrated without its own command is *missing* (the last command is
    held; before any, the hold command), a command that arrives after its step was integrated
    is *late*, and the command watchdog (:class:`~balancer_plant.watchdog.CommandWatchdog`'s
    rule) puts the actuator in its safe state after ``watchdog`` s (sim time) without a fresh
    command. The state is plain arrays and the step is :func:`link_transfer`, which the
    compiled simulator loop calls too; the loss draws are :func:`link_draws`'.
    """

    def __init__(self, parameters: LinkParameters, period: float, hold: float,
                 watchdog: float) -> None:
        self.parameters = parameters
        self.period_ns = seconds_to_ns(period)
        self.delay_ns = seconds_to_ns(parameters.delay)
        self.held = hold
        self.ints = np.zeros(LINK_SLOTS, dtype=np.int64)
        self.ints[[LINK_HELD_STEP, LINK_NEWEST, LINK_TRIPPED_AT]] = -1
        capacity = self.delay_ns // max(self.period_ns, 1) + 3
        self.steps = np.zeros(capacity, dtype=np.int64)
        self.values = np.zeros(capacity, dtype=np.float64)
        self._random = random.Random(parameters.seed)
        self.watchdog_limit = watchdog_steps(watchdog, period)
        self.watchdog_seconds = watchdog

    def transfer(self, command: float) -> float:
        """Send this period's command; the command the plant integrates this period with."""
        self.held = float(link_transfer(self.ints, self.steps, self.values, self.held, command,
                                        self._random.random(), self.parameters.loss,
                                        self.delay_ns, self.period_ns, self.watchdog_limit))
        return self.held

    @property
    def late(self) -> int:
        """Commands delivered after the step they answer."""
        return int(self.ints[LINK_LATE])

    @property
    def dropped(self) -> int:
        """Commands the link lost."""
        return int(self.ints[LINK_DROPPED])

    @property
    def missing(self) -> int:
        """Steps integrated without their own command."""
        return int(self.ints[LINK_MISSING])

    @property
    def watchdog(self) -> CommandWatchdog:
        """The watchdog's state as a :class:`CommandWatchdog` (for its reason text)."""
        dog = CommandWatchdog()
        dog.newest, dog.seen_at = int(self.ints[LINK_NEWEST]), int(self.ints[LINK_SEEN_AT])
        tripped = int(self.ints[LINK_TRIPPED_AT])
        dog.tripped_at = None if tripped < 0 else tripped
        return dog

    @property
    def tripped(self) -> bool:
        """Whether the watchdog has put the actuator in its safe state."""
        return bool(self.ints[LINK_TRIPPED_AT] >= 0)
