"""Two estimates for one sample instant must agree (issue 14, item 1): the sensors publish one
per stamp, so a second that differs is a spoofed (or another graph's) estimate, flagged at once.

Pure: the controller node calls :meth:`SameStampCheck.conflict` for each estimate it accepts.
"""

from __future__ import annotations

from collections import OrderedDict
from collections.abc import Sequence

REMEMBERED = 64
"""Stamps remembered (the latest ones): a second estimate arrives within a few steps or not at
all, and lockstep never runs more than one step ahead."""


class SameStampCheck:
    """The values of the estimates used for the latest :data:`REMEMBERED` stamps."""

    def __init__(self, remembered: int = REMEMBERED) -> None:
        self.remembered = remembered
        self._seen: OrderedDict[int, tuple[float, ...]] = OrderedDict()

    def conflict(self, ns: int, values: Sequence[float]) -> str:
        """'' for the first estimate of stamp ``ns`` (remembered) or a repeat of it; the reason
        if it differs from the one used for that stamp (which stays the one used)."""
        key = tuple(float(v) for v in values)
        previous = self._seen.get(ns)
        if previous is None:
            self._seen[ns] = key
            if len(self._seen) > self.remembered:
                self._seen.popitem(last=False)
            return ''
        if previous == key:
            return ''
        return (f'a second estimate for stamp {ns} ns disagrees with the one used: '
                f'{list(key)} instead of {list(previous)} (q1, q2, q1\', q2\'): two publishers '
                f'of the estimate, one of them a stranger or another graph')
