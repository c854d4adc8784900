"""Range checks for the plant's and controller's numeric parameters, naming the bad field."""

from __future__ import annotations

import math
from typing import Any

from balancer_plant.errors import ParameterError


def check_number(where: str, value: Any, *, minimum: float = -math.inf,
                 exclusive_minimum: bool = False, maximum: float = math.inf,
                 exclusive_maximum: bool = False, unit: str = '') -> float:
    """Return ``value`` as a float if it is a finite number in range, else raise ParameterError."""
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ParameterError(f'{where} must be a number, got {value!r}')
    number = float(value)
    if not math.isfinite(number):
        raise ParameterError(f'{where} must be finite, got {number}')
    low = number <= minimum if exclusive_minimum else number < minimum
    high = number >= maximum if exclusive_maximum else number > maximum
    if low or high:
        left = '(' if exclusive_minimum else '['
        right = ')' if exclusive_maximum else ']'
        suffix = f' {unit}' if unit else ''
        raise ParameterError(f'{where} = {number:g}{suffix} is outside '
                             f'{left}{minimum:g}, {maximum:g}{right}')
    return number
