"""Boundaries: the sweep's bracket of the last tolerated value, refined by bisection.

Along an axis, from its nominal value outward (up; and down for a two-sided axis), the boundary
is the furthest value that still balances before the first one that does not. The sweep gives a
bracket [good, bad] between two levels; bisection halves it until it is at most the axis's
resolution wide (whole numbers for an integer axis: one period of delay). The predicate is
assumed monotone inside the bracket, as a boundary search must.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, replace


@dataclass(frozen=True)
class Bracket:
    """The boundary lies between ``good`` (balances) and ``bad`` (does not)."""

    good: float
    bad: float
    resolution: float
    integer: bool = False

    @property
    def done(self) -> bool:
        """Narrow enough: |bad - good| at most the resolution (1 for an integer axis)."""
        step = max(self.resolution, 1.0) if self.integer else self.resolution
        return abs(self.bad - self.good) <= step * (1 + 1e-9)

    def midpoint(self) -> float:
        """The next value to try: halfway (rounded towards ``good`` on an integer axis)."""
        middle = 0.5 * (self.good + self.bad)
        if self.integer:
            middle = math.floor(middle) if self.bad > self.good else math.ceil(middle)
        return round(middle, 9)

    def update(self, value: float, balanced: bool) -> Bracket:
        """The bracket after trying ``value``."""
        return replace(self, good=value) if balanced else replace(self, bad=value)


def bisect_boundary(balances: Callable[[float], bool], good: float, bad: float,
                    resolution: float, integer: bool = False) -> Bracket:
    """Refine [good, bad] with a predicate until done (used one value at a time)."""
    bracket = Bracket(good, bad, resolution, integer)
    while not bracket.done:
        value = bracket.midpoint()
        bracket = bracket.update(value, balances(value))
    return bracket


@dataclass(frozen=True)
class SweepSide:
    """One side of a sweep from the nominal value: its bracket, or a boundary already known."""

    bracket: Bracket | None
    """None when no level on this side failed (or the nominal itself failed)."""
    boundary: float | None
    """The last balanced level walking out from the nominal (None: the nominal fails)."""
    censored: bool
    """True when every valid level on this side balanced: the boundary is at least this."""


def sweep_side(outcomes: Sequence[tuple[float, bool | None]], nominal: float, upward: bool,
               resolution: float, integer: bool = False) -> SweepSide:
    """Walk the levels from ``nominal`` outward; ``outcomes`` is (level, balanced or None for an
    invalid level, which ends the walk as the edge of the valid range)."""
    levels = sorted(((v, ok) for v, ok in outcomes if (v >= nominal if upward else v <= nominal)),
                    key=lambda item: item[0], reverse=not upward)
    last_good: float | None = None
    for value, ok in levels:
        if ok is None:
            break
        if ok:
            last_good = value
            continue
        if last_good is None:
            return SweepSide(None, None, False)
        return SweepSide(Bracket(last_good, value, resolution, integer), last_good, False)
    return SweepSide(None, last_good, last_good is not None)
