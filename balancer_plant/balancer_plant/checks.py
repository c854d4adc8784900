"""The one range check of a number: every numeric field, option and parameter goes through it.

:meth:`Limits.problem` decides (a number? finite? inside the range?); :func:`check_number` raises
ParameterError naming the field. The scenario fields (``balancer_bringup_scripts.fields``), the
parameter descriptions (:class:`balancer_plant.parameters.Param`), the robot's parameters
(:data:`balancer_plant.model.ROBOT_LIMITS`) and the pole of the gain design all call it, so a
range reads and behaves the same wherever a number enters.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Literal

from balancer_plant.errors import ParameterError

Problem = Literal['', 'type', 'finite', 'low', 'high']
"""What is wrong with a number: nothing, not a number, not finite, below or above the range."""


@dataclass(frozen=True)
class Limits:
    """A closed, open or half-open range of a number, with its unit and why it is bounded."""

    minimum: float = -math.inf
    maximum: float = math.inf
    exclusive_minimum: bool = False
    exclusive_maximum: bool = False
    unit: str = ''
    reason: str = ''
    """Why the bounds are where they are (shown in the refusal and in the docs)."""

    def problem(self, value: Any) -> Problem:
        """What is wrong with ``value`` for this range ('' if nothing)."""
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            return 'type'
        number = float(value)
        if not math.isfinite(number):
            return 'finite'
        if number <= self.minimum if self.exclusive_minimum else number < self.minimum:
            return 'low'
        if number >= self.maximum if self.exclusive_maximum else number > self.maximum:
            return 'high'
        return ''

    def interval(self) -> str:
        """The range as text, e.g. ``(0, 1000] kg``."""
        left = '(' if self.exclusive_minimum else '['
        right = ')' if self.exclusive_maximum else ']'
        suffix = f' {self.unit}' if self.unit else ''
        return f'{left}{self.minimum:g}, {self.maximum:g}{right}{suffix}'

    def bound_text(self, problem: Problem) -> str:
        """The violated bound as text, e.g. ``> 0 s`` or ``<= 100 m/s^2``."""
        suffix = f' {self.unit}' if self.unit else ''
        if problem == 'low':
            return f'{">" if self.exclusive_minimum else ">="} {self.minimum:g}{suffix}'
        return f'{"<" if self.exclusive_maximum else "<="} {self.maximum:g}{suffix}'

    def message(self, where: str, value: Any) -> str:
        """Why ``value`` is refused, naming ``where`` ('' if it is fine)."""
        problem = self.problem(value)
        if problem == '':
            return ''
        if problem == 'type':
            return f'{where} must be a number, got {value!r}'
        if problem == 'finite':
            return f'{where} must be finite, got {value}'
        why = f' ({self.reason})' if self.reason else ''
        if problem == 'low' and self.exclusive_minimum and self.minimum == 0:
            return f'{where} must be positive, got {float(value):g}{why}'
        return f'{where} = {float(value):g}{" " + self.unit if self.unit else ""} is outside ' \
               f'{self.interval()}{why}'


def check_number(where: str, value: Any, *, minimum: float = -math.inf,
                 exclusive_minimum: bool = False, maximum: float = math.inf,
                 exclusive_maximum: bool = False, unit: str = '', reason: str = '') -> float:
    """Return ``value`` as a float if it is a finite number in range, else raise ParameterError."""
    limits = Limits(minimum, maximum, exclusive_minimum, exclusive_maximum, unit, reason)
    message = limits.message(where, value)
    if message:
        raise ParameterError(message)
    return float(value)
