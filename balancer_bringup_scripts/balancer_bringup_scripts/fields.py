"""Reading typed, unit-checked fields out of a parsed YAML mapping, naming the field on error.

Angles are written as a number in radians (REP 103) or as a string with a unit, ``'-90 deg'`` or
``'1.5708 rad'``; other quantities are numbers in SI units. Every error names the offending field
by its path in the file, e.g. ``command[1].at``.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any

from balancer_plant.errors import BalancerError

ANGLE_UNITS = {'rad': 1.0, 'deg': math.pi / 180.0}


class ScenarioError(BalancerError, ValueError):
    """A scenario or parameter file is malformed; the message names the file and the field."""


def angle_value(value: Any, where: str) -> float:
    """An angle in rad from a number (rad) or a string '<number> deg|rad'."""
    if isinstance(value, str):
        parts = value.split()
        if len(parts) == 2 and parts[1] in ANGLE_UNITS:
            try:
                number = float(parts[0])
            except ValueError:
                number = math.nan
            if math.isfinite(number):
                return number * ANGLE_UNITS[parts[1]]
        raise ScenarioError(f"{where}: expected an angle such as '-90 deg', '1.57 rad' or a "
                            f'number in rad, got {value!r}')
    return number_value(value, where, unit='rad')


def number_value(value: Any, where: str, *, unit: str = '', minimum: float = -math.inf,
                 exclusive_minimum: bool = False, maximum: float = math.inf) -> float:
    """A finite number within range, else ScenarioError naming the field."""
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        hint = f' in {unit}' if unit else ''
        raise ScenarioError(f'{where}: expected a number{hint}, got {value!r}')
    number = float(value)
    if not math.isfinite(number):
        raise ScenarioError(f'{where}: must be finite, got {value!r}')
    too_low = number <= minimum if exclusive_minimum else number < minimum
    if too_low or number > maximum:
        relation = '>' if exclusive_minimum else '>='
        bound = f'{relation} {minimum:g}' if too_low else f'<= {maximum:g}'
        raise ScenarioError(f'{where}: must be {bound}{" " + unit if unit else ""}, got {number:g}')
    return number


class Section:
    """A mapping being read field by field; :meth:`finish` refuses any field not read."""

    def __init__(self, data: Any, where: str) -> None:
        if data is None:
            data = {}
        if not isinstance(data, Mapping):
            raise ScenarioError(f'{where}: expected a mapping of fields, got {data!r}')
        self.data: Mapping[str, Any] = data
        self.where = where
        self._read: set[str] = set()

    def path(self, key: str) -> str:
        """The dotted path of a field, for messages."""
        return f'{self.where}.{key}' if self.where else key

    def has(self, key: str) -> bool:
        """Whether the field is present."""
        return key in self.data

    def raw(self, key: str, default: Any = None, *, required: bool = False) -> Any:
        """The field's value as parsed, marking it read."""
        self._read.add(key)
        if key not in self.data:
            if required:
                raise ScenarioError(f'{self.path(key)}: missing (required)')
            return default
        return self.data[key]

    def number(self, key: str, default: float | None = None, **limits: Any) -> float:
        """A number field (see :func:`number_value`); required when default is None."""
        value = self.raw(key, default, required=default is None)
        return number_value(value, self.path(key), **limits)

    def angle(self, key: str, default: float | None = None) -> float:
        """An angle field (see :func:`angle_value`); required when default is None."""
        value = self.raw(key, default, required=default is None)
        return angle_value(value, self.path(key))

    def text(self, key: str, default: str | None = None, *,
             choices: tuple[str, ...] = ()) -> str:
        """A string field, optionally one of ``choices``."""
        value = self.raw(key, default, required=default is None)
        if not isinstance(value, str):
            raise ScenarioError(f'{self.path(key)}: expected a string, got {value!r}')
        if choices and value not in choices:
            raise ScenarioError(f'{self.path(key)}: must be one of {", ".join(choices)}, '
                                f'got {value!r}')
        return value

    def flag(self, key: str, default: bool) -> bool:
        """A true/false field."""
        value = self.raw(key, default)
        if not isinstance(value, bool):
            raise ScenarioError(f'{self.path(key)}: expected true or false, got {value!r}')
        return value

    def section(self, key: str) -> Section:
        """A nested mapping (empty if absent)."""
        return Section(self.raw(key, {}), self.path(key))

    def finish(self) -> None:
        """Refuse the fields that were never read: they are typos or unsupported."""
        unknown = sorted(set(self.data) - self._read)
        if unknown:
            known = ', '.join(sorted(self._read)) or 'none'
            raise ScenarioError(f'{self.where or "file"}: unknown field(s) '
                                f'{", ".join(map(str, unknown))}; known here: {known}')
