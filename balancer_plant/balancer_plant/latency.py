"""Command latency: wall time from a step's state leaving the plant to its command arriving.

Pure bookkeeping for the plant node (no rclpy): it stamps each published step with the wall
clock and, when the command answering that step arrives, hands back the difference. Only the
last ``window`` steps are kept, so memory stays flat over any run length.
"""

from __future__ import annotations

import math
from collections import OrderedDict


class CommandLatency:
    """Publish times of recent steps, and the latency of each step's command once it arrived."""

    def __init__(self, window: int = 1000) -> None:
        if window < 1:
            raise ValueError(f'window must be at least 1, got {window}')
        self.window = window
        self._published: OrderedDict[int, float] = OrderedDict()
        self._latency: OrderedDict[int, float] = OrderedDict()

    def published(self, step: int, wall: float) -> None:
        """Step ``step``'s state left the plant at wall time ``wall`` (s)."""
        self._published[step] = wall
        while len(self._published) > self.window:
            self._published.popitem(last=False)

    def answered(self, step: int, wall: float) -> float:
        """The command for ``step`` arrived at ``wall``; its latency (s), NaN if step unknown.

        The first answer counts: a repeated command for the same step does not move it.
        """
        sent = self._published.get(step)
        if sent is None:
            return math.nan
        latency = self._latency.setdefault(step, wall - sent)
        while len(self._latency) > self.window:
            self._latency.popitem(last=False)
        return latency

    def of(self, step: int) -> float:
        """The latency of ``step``'s command, NaN if it has not arrived (or fell out of the
        window)."""
        return self._latency.get(step, math.nan)
