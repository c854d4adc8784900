"""A parameter's description: name, default, unit, meaning, range; and the one check of a value.

Pure (no rclpy): the nodes' parameter tables (:mod:`balancer_plant.ros` makes the ROS
descriptor of each) and the controllers' tunables (``Controller.parameters``) are all ``Param``s,
so a range, a unit and a refusal read the same wherever a parameter is set.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

from balancer_plant.checks import Limits
from balancer_plant.errors import ParameterError

Value = bool | int | float | str
"""A parameter value."""
KINDS = {bool: 'true or false', int: 'an integer', float: 'a double (a number)', str: 'a string'}
"""What a parameter of each default's type takes, for the refusal of a value of another type."""


@dataclass(frozen=True)
class Param:
    """A parameter: name, default (its type is the parameter's), unit, meaning, range."""

    name: str
    default: Value
    unit: str
    description: str
    minimum: float = -math.inf
    maximum: float = math.inf
    exclusive_minimum: bool = False
    choices: tuple[str, ...] = ()
    read_only: bool = True
    """True for what builds a node (robot, initial state); False for run-time tunables."""

    def limits(self) -> Limits:
        """The range of a numeric parameter."""
        return Limits(self.minimum, self.maximum, self.exclusive_minimum, unit=self.unit)

    def problem(self, value: Any) -> str:
        """Why ``value`` is refused, or '' if it is fine (the range check of :class:`Limits`)."""
        numeric = isinstance(value, (int, float)) and not isinstance(value, bool)
        wanted = type(self.default)
        if wanted in (int, float) and not numeric:
            return f'{self.name} must be a number ({self.unit or "no unit"}), got {value!r}'
        if wanted in (bool, str) and not isinstance(value, wanted):
            return f'{self.name} must be {"true or false" if wanted is bool else "text"}, ' \
                   f'got {value!r}'
        if numeric:
            limits = self.limits()
            problem = limits.problem(value)
            if problem == 'finite':
                return f'{self.name} must be finite, got {value}'
            if problem:
                return (f'{self.name} = {value:g} {self.unit} is outside {limits.interval()}: '
                        f'{self.description}')
        if self.choices and value not in self.choices:
            return f'{self.name} = {value!r} is not one of: {", ".join(self.choices)}'
        return ''

    def bounds(self) -> list[str]:
        """The numeric range as text: ['> 0', '<= 0.1'] ([] if unbounded)."""
        limits = []
        if math.isfinite(self.minimum):
            limits.append(f'{">" if self.exclusive_minimum else ">="} {self.minimum:g}')
        if math.isfinite(self.maximum):
            limits.append(f'<= {self.maximum:g}')
        return limits

    def coerce(self, value: Any) -> Value:
        """``value`` as this parameter's type: an integer where a double is expected (``pole:
        4`` in a params file, ``ros2 param set ... 4``) is that double; any other type mismatch
        is a ParameterError naming the parameter and what it takes."""
        kind = type(self.default)
        if type(value) is kind:
            return value  # type: ignore[no-any-return]
        if kind is float and type(value) is int:
            return float(value)
        unit = f' ({self.unit})' if self.unit else ''
        raise ParameterError(f'{self.name}{unit} must be {KINDS[kind]}, got {value!r}')

    def check(self, value: Any, *, owner: str) -> float:
        """``value`` as a float if it is a number this parameter takes, else ParameterError."""
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise ParameterError(f'{owner}: parameter {self.name} must be a number, '
                                 f'got {value!r}')
        reason = self.problem(float(value))
        if reason:
            raise ParameterError(f'{owner}: parameter {reason}')
        return float(value)


PIPE = '\\|'
"""A | inside a Markdown table cell."""


def markdown_table(params: list[Param]) -> str:
    """The parameters as a Markdown table (name, default, unit, range, run time, meaning): the
    parameter tables of docs/ros_graph.md are generated from the nodes' Param tables."""
    rows = ['| parameter | default | unit | range | run time | meaning |',
            '|---|---|---|---|---|---|']
    for param in params:
        limits = []
        if param.choices:
            limits.append(f' {PIPE} '.join(param.choices))
        limits += param.bounds()
        default = (str(param.default).lower() if isinstance(param.default, bool)
                   else f'{param.default:g}' if isinstance(param.default, float)
                   else str(param.default) or "''")
        tunable = '' if param.read_only else 'yes'
        meaning = param.description.replace('|', PIPE)
        rows.append(f'| `{param.name}` | {default} | {param.unit} | {", ".join(limits)} | '
                    f'{tunable} | {meaning} |')
    return '\n'.join(rows)
