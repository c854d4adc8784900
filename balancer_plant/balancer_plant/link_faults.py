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

from balancer_plant.checks import check_number
from balancer_plant.errors import ParameterError
from balancer_plant.watchdog import CommandWatchdog, watchdog_steps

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



class LinkFaults(Generic[T]):
    """A one-way link: each message is lost (seeded Bernoulli) or delivered ``delay`` later.

    Times are integer nanoseconds on the caller's clock. A fixed delay keeps the order, so
    delivery is first in, first out. One random draw per message whatever
    the loss: with one seed, the messages lost at a loss p are among those lost at any larger p.
    """

    def __init__(self, parameters: LinkParameters) -> None:
        self.parameters = parameters
        self.delay_ns = round(parameters.delay * 1e9)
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
        if self._random.random() < self.parameters.loss:
            self.dropped += 1
            return False
        self._queue.append((now_ns + self.delay_ns, item))
        return True

    def deliver(self, now_ns: int) -> list[T]:
        """The messages whose delay is over at ``now_ns``, oldest first."""
        queue = self._queue
        out = []
        while queue and queue[0][0] <= now_ns:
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


class CommandLink:
    """Offline: what the real-time plant node gets through the link, period by period.

    The command u_k computed from the sample at t_k is sent at t_k and, if not lost, arrives at
    t_k + d; step j is integrated with the newest command that has arrived by t_j, so a delay d
    shifts the commands by ceil(d / Ts) periods (the relay node releases a command when the
    plant's /clock reaches its stamp plus d, just before the plant integrates that step). As in
    the plant node, a step integrated without its own command is *missing* (the last command is
    held; before any, the hold command), a command that arrives after its step was integrated
    is *late*, and the command watchdog puts the actuator in its safe state after ``watchdog`` s
    (sim time) without a fresh command.
    """

    def __init__(self, parameters: LinkParameters, period: float, hold: float,
                 watchdog: float) -> None:
        self.faults: LinkFaults[tuple[int, float]] = LinkFaults(parameters)
        self.period_ns = round(period * 1e9)
        self.held = hold
        self.held_step: int | None = None
        self.k = 0
        self.late = 0
        self.missing = 0
        self.watchdog = CommandWatchdog()
        self.watchdog_limit = watchdog_steps(watchdog, period)
        self.watchdog_seconds = watchdog

    def transfer(self, command: float) -> float:
        """Send this period's command; the command the plant integrates this period with."""
        k = self.k
        self.faults.send(k * self.period_ns, (k, command))
        for step, value in self.faults.deliver(k * self.period_ns):
            if step < k:
                self.late += 1
            self.held_step, self.held = step, value
        if self.held_step != k:
            self.missing += 1
        self.watchdog.observe(k, self.held_step, self.watchdog_limit)
        self.k = k + 1
        return self.held

    @property
    def tripped(self) -> bool:
        """Whether the watchdog has put the actuator in its safe state."""
        return self.watchdog.tripped
