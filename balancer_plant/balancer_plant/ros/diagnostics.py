"""How a node refuses bad input: an error in its log and a DiagnosticStatus on /diagnostics
(REP 107)."""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import TypeVar

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from rclpy.node import Node

from balancer_plant.errors import BalancerError
from balancer_plant.ros.qos import DIAGNOSTICS_QOS
from balancer_plant.topics import DIAGNOSTICS

HARDWARE_ID = 'balancer'
"""hardware_id of every DiagnosticStatus the balancer nodes publish."""

T = TypeVar('T')

REPORTS_PER_SECOND = 10.0
"""Reports (log line and DiagnosticStatus) per input and second of wall time, after a burst of
:data:`REPORT_BURST`: a flood of refused input (issue 14) costs the node a counter per message,
not a log line and a /diagnostics message each; what is held back is counted in the next report
(``unreported``) or in one at most a second later."""
REPORT_BURST = 20
"""Reports per input that may go out back to back before :data:`REPORTS_PER_SECOND` applies."""


@dataclass
class _Budget:
    """A token bucket of reports for one input, and the refusals it held back."""

    tokens: float = float(REPORT_BURST)
    when: float = field(default_factory=time.monotonic)
    held: int = 0
    last: tuple[str, int, dict[str, object]] | None = None

    def take(self, now: float) -> bool:
        """True if a report may go out now (and spends it)."""
        self.tokens = min(float(REPORT_BURST), self.tokens + (now - self.when) * REPORTS_PER_SECOND)
        self.when = now
        if self.tokens >= 1.0:
            self.tokens -= 1.0
            return True
        return False


@dataclass
class _Streak:
    """Refusals of one input in a row with the same ``repeat_key`` and nothing accepted between."""

    key: object
    count: int
    reason: str
    values: dict[str, object]
    reported: bool


class Rejections:
    """How a node refuses bad input: an error in its log and a DiagnosticStatus on /diagnostics.

    Each refusal is one status (REP 107): level ERROR, name ``<node>/<input>`` (e.g.
    ``controller/balance_setpoint``), message = the reason, hardware_id ``balancer``, and
    key/values: what was refused (``value``, ...), what the node keeps instead (``kept``) and
    ``count``. The node itself keeps its previous valid state and goes on; this only reports.

    Inputs that arrive every step (commands, joint states) pass a ``repeat_key``: refusals of the
    same input with the same key and nothing accepted in between form a streak, of which the 1st,
    2nd, 4th, 8th, ... are reported, and the last when the streak ends (an accepted input, or a
    refusal for another reason), so a broken publisher at 1 kHz cannot flood the log and the bag
    while ``count`` still says how many were refused.

    Whatever the streaks, at most :data:`REPORTS_PER_SECOND` reports per input go out (after a
    burst of :data:`REPORT_BURST`): a stranger's flood interleaved with valid input would end
    and start a streak every step. Held-back refusals are counted (``unreported``) in the next
    report of the input, or in one sent by a once-a-second timer.
    """

    def __init__(self, node: Node) -> None:
        self.node = node
        self.publisher = node.create_publisher(DiagnosticArray, DIAGNOSTICS, DIAGNOSTICS_QOS)
        self._streaks: dict[str, _Streak] = {}
        self._budgets: dict[str, _Budget] = {}
        node.create_timer(1.0, self.flush)

    def reject(self, input_name: str, reason: str, *, repeat_key: object = None,
               **values: object) -> None:
        """Log and publish the refusal of ``input_name`` (e.g. 'balance_setpoint') for ``reason``.

        ``values`` become the status' key/values (``value=``, ``kept=``, ...), as text.
        """
        streak = self._streaks.get(input_name)
        if streak is not None and repeat_key is not None and streak.key == repeat_key:
            streak.count += 1
            streak.reason, streak.values = reason, values
            streak.reported = not streak.count & (streak.count - 1)  # a power of two
            if streak.reported:
                self._publish(input_name, reason, streak.count, values)
            return
        self.accept(input_name)
        if repeat_key is not None:
            self._streaks[input_name] = _Streak(repeat_key, 1, reason, values, True)
        self._publish(input_name, reason, 1, values)

    def accept(self, input_name: str) -> None:
        """An input of this kind was accepted: a streak of its refusals ends (its length is
        reported if the last refusal was not). Cheap: it runs for every accepted message."""
        if input_name in self._streaks:
            streak = self._streaks.pop(input_name)
            if not streak.reported:
                self._publish(input_name, streak.reason, streak.count, streak.values)

    def admit(self, input_name: str, read: Callable[[], T], **values: object) -> T | None:
        """``read()`` (which checks a per-step input), or None after rejecting the input with the
        BalancerError it raised (``values`` as in :meth:`reject`); a streak per reason."""
        try:
            result = read()
        except BalancerError as error:
            self.reject(input_name, str(error), repeat_key=str(error), **values)
            return None
        self.accept(input_name)
        return result

    def flush(self) -> None:
        """Report the refusals held back by the rate limit: the last one of each input, with the
        number of the others."""
        for input_name, budget in self._budgets.items():
            if budget.last is not None and budget.take(time.monotonic()):
                unreported, budget.held, last, budget.last = budget.held - 1, 0, budget.last, None
                self._emit(input_name, *last, unreported)

    def _publish(self, input_name: str, reason: str, count: int,
                 values: dict[str, object]) -> None:
        budget = self._budgets.setdefault(input_name, _Budget())
        if not budget.take(time.monotonic()):
            budget.held += 1
            budget.last = (reason, count, values)
            return
        unreported, budget.held, budget.last = budget.held, 0, None
        self._emit(input_name, reason, count, values, unreported)

    def _emit(self, input_name: str, reason: str, count: int, values: dict[str, object],
              unreported: int) -> None:
        name = f'{self.node.get_name()}/{input_name}'
        items = {**{key: str(value) for key, value in values.items()}, 'count': str(count)}
        if unreported:
            items['unreported'] = str(unreported)
        kept = f' (kept: {items["kept"]})' if 'kept' in items else ''
        again = f' [{count} in a row]' if count > 1 else ''
        again += f' [{unreported} more report(s) held back by the rate limit]' if unreported else ''
        self.node.get_logger().error(f'refused {input_name}: {reason}{kept}{again}')
        status = DiagnosticStatus(level=DiagnosticStatus.ERROR, name=name, message=reason,
                                  hardware_id=HARDWARE_ID,
                                  values=[KeyValue(key=k, value=v) for k, v in items.items()])
        array = DiagnosticArray(status=[status])
        array.header.stamp = self.node.get_clock().now().to_msg()
        self.publisher.publish(array)




SINGLE_PUBLISHER_CHECK = 0.25
"""How often (s, wall clock) a node counts the publishers of a topic that must have one."""


class PublisherWatch:
    """Says on /diagnostics, within :data:`SINGLE_PUBLISHER_CHECK` s, when a topic that must
    have one publisher (the plant's /hip_command, the controller's /joint_states/estimated, the
    plant's own /joint_states) has more: a second graph on the domain, or a stranger (issue 14).

    It reports; it cannot tell which publisher is the right one (DDS does not say who sent a
    message; docs/security.md). One refusal streak per topic, ended when the count is back to
    one.
    """

    def __init__(self, node: Node, rejections: Rejections, topics: dict[str, str]) -> None:
        self.node = node
        self.rejections = rejections
        self.topics = topics
        """topic -> the input name of its reports (e.g. '/hip_command' -> 'hip_command')."""
        self.counts = dict.fromkeys(topics, 0)
        node.create_timer(SINGLE_PUBLISHER_CHECK, self.check)

    def check(self) -> None:
        """Count each topic's publishers; report a second one, and when it is gone."""
        for topic, name in self.topics.items():
            count = self.node.count_publishers(topic)
            if count == self.counts[topic]:
                continue
            self.counts[topic] = count
            if count > 1:
                self.rejections.reject(
                    f'{name} publishers', f'{count} publishers on {topic}, which must have one: '
                    f'another graph on this ROS domain, or a stranger; its messages cannot be '
                    f'told from the graph\'s own', repeat_key='publishers', publishers=count)
            else:
                self.rejections.accept(f'{name} publishers')
