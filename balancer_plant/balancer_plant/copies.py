"""Each sample once, when one topic reaches a node through two subscriptions.

The reference topics are subscribed twice (:func:`balancer_plant.ros.qos.subscribe_schedule`):
transient local, for the history a late joiner needs, and volatile, so that a default-QoS
publisher (``ros2 topic pub``) matches too. A transient-local publisher's live sample comes
through both; a volatile publisher's only through the second, and history only through the
first. Pairing by content drops exactly the second copy of a sample, never a message a user
really sent twice (both copies of that arrive through the same subscription). Pure: no rclpy.
"""

from __future__ import annotations

from collections import deque
from typing import Any

PAIRING_WINDOW = 10.0
"""s (monotonic): how long a sample waits for its copy from the other subscription."""
MAX_PENDING = 1000
"""Unpaired samples kept per subscription (older ones are taken as having no copy)."""


class PairedCopies:
    """Admits a sample arriving through subscription 0 or 1 unless it is the copy of one that
    arrived through the other (equal content, within PAIRING_WINDOW)."""

    def __init__(self, window: float = PAIRING_WINDOW) -> None:
        self.window = window
        self._pending: tuple[deque[tuple[float, Any]], deque[tuple[float, Any]]] = (
            deque(maxlen=MAX_PENDING), deque(maxlen=MAX_PENDING))
        self.dropped = 0
        """Copies dropped so far."""

    def admit(self, side: int, sample: Any, now: float) -> bool:
        """True for a sample to use; False (and forgotten) for the copy of an earlier one."""
        for pending in self._pending:
            while pending and pending[0][0] < now - self.window:
                pending.popleft()
        other = self._pending[1 - side]
        for index, (_, earlier) in enumerate(other):
            if earlier == sample:
                del other[index]
                self.dropped += 1
                return False
        self._pending[side].append((now, sample))
        return True
