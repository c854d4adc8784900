"""Reference messages refused for their content alone, remembered by their bytes (issue 14).

/balance_setpoint and /hip_trajectory take no run token (users command the robot with
``ros2 topic pub`` and ``balancer-cmd``), so the controller must read every one; a stranger's
flood of one refused message over and over would cost a deserialisation and a full check each
and starve the lockstep loop. A message whose wire bytes equal one refused for its fields (a
non-finite q2, wrong joint names, ...: a verdict no state of the controller can change) is
refused again on a dictionary look-up. Refusals that depend on the active law (the balance range)
are never remembered. Pure: no rclpy.
"""

from __future__ import annotations

from collections import OrderedDict

MAX_REMEMBERED = 64
"""Distinct refused messages kept (the least recently seen is forgotten first): a flood that
varies its bytes is read in full, at no more memory."""


class RefusedContent:
    """bytes -> (reason, value) of messages refused for their content, bounded."""

    def __init__(self, size: int = MAX_REMEMBERED) -> None:
        self.size = size
        self._verdicts: OrderedDict[bytes, tuple[str, str]] = OrderedDict()
        self.hits = 0
        """Messages refused on their bytes alone so far."""

    def verdict(self, data: bytes) -> tuple[str, str] | None:
        """The (reason, value) ``data`` was refused for before, or None (never seen, or
        forgotten)."""
        found = self._verdicts.get(data)
        if found is not None:
            self._verdicts.move_to_end(data)
            self.hits += 1
        return found

    def remember(self, data: bytes, reason: str, value: str) -> None:
        """``data`` was refused for ``reason`` (its fields as ``value``)."""
        self._verdicts[data] = (reason, value)
        self._verdicts.move_to_end(data)
        while len(self._verdicts) > self.size:
            self._verdicts.popitem(last=False)
