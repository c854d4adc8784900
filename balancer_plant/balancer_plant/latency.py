"""Command latency: wall time from a step's state leaving the plant to its command arriving.

Pure bookkeeping for the plant node (no rclpy): it stamps each published step with the wall
clock and, when the command answering that step arrives, records the difference until the next
/plant_status takes it (so every arrival is reported once, late ones included). Only the last
``window`` publish times are kept, so memory stays flat over any run length.
"""

from __future__ import annotations

from collections import OrderedDict


class CommandLatency:
    """Publish times of recent steps; the latencies of the commands arrived since last taken."""

    def __init__(self, window: int = 1000) -> None:
        if window < 1:
            raise ValueError(f'window must be at least 1, got {window}')
        self.window = window
        self._published: OrderedDict[int, float] = OrderedDict()
        self._arrived: list[float] = []

    def published(self, step: int, wall: float) -> None:
        """Step ``step``'s state left the plant at wall time ``wall`` (s)."""
        self._published[step] = wall
        while len(self._published) > self.window:
            self._published.popitem(last=False)

    def answered(self, step: int, wall: float) -> None:
        """The command for ``step`` arrived at ``wall``.

        Only the first answer to a step counts (a repeat, or a step not published or older than
        the window, records nothing).
        """
        sent = self._published.pop(step, None)
        if sent is not None:
            self._arrived.append(wall - sent)

    def take(self) -> list[float]:
        """The latencies (s) recorded since the last call, oldest first."""
        arrived, self._arrived = self._arrived, []
        return arrived
