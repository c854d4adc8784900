"""Command profiles: the hip command q2d(t) as steps, ramps, sines and piecewise lines.

A profile is a list of segments, each starting at its own time ``at`` (s). Before the first one
the command is the profile's initial value; a segment starts from the value the command has when
it begins, and once it is over its last value holds until the next segment.

* step: jumps to ``value`` at ``at`` (a setpoint: the controller balances there).
* ramp: goes linearly to ``value`` over ``duration`` (a trajectory: L_d of eq 24 follows it).
* sine: adds ``amplitude * sin(2 pi frequency (t - at))`` to the start value for ``duration``.
* points: piecewise linear through ``points`` [[t, value], ...], t relative to ``at``, starting
  from (0, start value).

A step is a setpoint (all derivatives zero); the others are trajectories.
"""

from __future__ import annotations

import bisect
import math
from dataclasses import dataclass, replace

from balancer_control.controllers.base import Reference


@dataclass(frozen=True)
class Segment:
    """One piece of a profile. ``points`` is used by the 'points' kind only."""

    kind: str
    at: float
    value: float = 0.0
    duration: float = 0.0
    amplitude: float = 0.0
    frequency: float = 0.0
    points: tuple[tuple[float, float], ...] = ()

    @property
    def end(self) -> float:
        """Time (s) at which the segment is over."""
        return self.at + self.duration


KINDS = ('step', 'ramp', 'sine', 'points')


class CommandProfile:
    """q2d(t) and its derivatives from an initial value and ordered segments."""

    def __init__(self, initial: float, segments: list[Segment]) -> None:
        self.initial = initial
        self.segments = list(segments)
        self._starts = [segment.at for segment in self.segments]
        self._start_values: list[float] = []
        value = initial
        for segment in self.segments:
            self._start_values.append(value)
            value = self._evaluate(segment, value, segment.end).q2

    def start_value(self, index: int) -> float:
        """The command's value when segment ``index`` begins."""
        return self._start_values[index]

    def __call__(self, t: float) -> Reference:
        """The reference sample at time t (s)."""
        index = bisect.bisect_right(self._starts, t) - 1
        if index < 0:
            return Reference(self.initial)
        segment = self.segments[index]
        return self._evaluate(segment, self._start_values[index], min(t, segment.end))

    def moving_sample(self, index: int, tau: float) -> Reference:
        """Segment ``index`` at ``tau`` s after its start with its motion continued past its end.

        For a sine: the velocity and acceleration its last trajectory point must carry.
        """
        segment = replace(self.segments[index], duration=math.inf)
        return self._evaluate(segment, self._start_values[index], segment.at + tau)

    @staticmethod
    def _evaluate(segment: Segment, start: float, t: float) -> Reference:
        tau = t - segment.at
        if segment.kind == 'step':
            return Reference(segment.value)
        if segment.kind == 'ramp':
            if segment.duration == 0.0 or tau >= segment.duration:
                return Reference(segment.value)
            rate = (segment.value - start) / segment.duration
            return Reference(start + rate * tau, rate)
        if segment.kind == 'sine':
            w = 2.0 * math.pi * segment.frequency
            a = segment.amplitude
            if tau >= segment.duration:
                return Reference(start + a * math.sin(w * segment.duration))
            return Reference(start + a * math.sin(w * tau), a * w * math.cos(w * tau),
                             -a * w * w * math.sin(w * tau), -a * w ** 3 * math.cos(w * tau))
        if segment.kind == 'points':
            times = [0.0] + [p[0] for p in segment.points]
            values = [start] + [p[1] for p in segment.points]
            if tau >= times[-1]:
                return Reference(values[-1])
            i = bisect.bisect_right(times, tau) - 1
            rate = (values[i + 1] - values[i]) / (times[i + 1] - times[i])
            return Reference(values[i] + rate * (tau - times[i]), rate)
        raise ValueError(f'unknown segment kind {segment.kind!r}')

    def change_times(self) -> list[float]:
        """Times at which the command starts or stops moving (segment starts and ends)."""
        return sorted({s.at for s in self.segments} | {s.end for s in self.segments})

    def is_trajectory_at(self, t: float) -> bool:
        """True while a ramp, sine or points segment is in progress at time t."""
        index = bisect.bisect_right(self._starts, t) - 1
        return index >= 0 and self.segments[index].kind != 'step' and t < self.segments[index].end
