"""A node's parameters from Param tables: ROS descriptors, on-set checks, refusals on
/diagnostics."""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from typing import Any

from rcl_interfaces.msg import (
    FloatingPointRange,
    IntegerRange,
    ParameterDescriptor,
    ParameterType,
    SetParametersResult,
)
from rclpy.node import Node
from rclpy.parameter import Parameter

from balancer_plant.errors import BalancerError
from balancer_plant.parameters import Param, Value
from balancer_plant.ros.diagnostics import Rejections

_TYPES = {bool: ParameterType.PARAMETER_BOOL, int: ParameterType.PARAMETER_INTEGER,
          float: ParameterType.PARAMETER_DOUBLE, str: ParameterType.PARAMETER_STRING}


def descriptor(param: Param) -> ParameterDescriptor:
    """The ROS descriptor of a parameter: type, description with unit and range, numeric range."""
    unit = f' ({param.unit})' if param.unit else ''
    limits = []
    if param.choices:
        limits.append(f'one of: {", ".join(param.choices)}')
    if math.isfinite(param.minimum):
        limits.append(f'{">" if param.exclusive_minimum else ">="} {param.minimum:g}')
    if math.isfinite(param.maximum):
        limits.append(f'<= {param.maximum:g}')
    text = f'{param.description}{unit}' + (f' [{"; ".join(limits)}]' if limits else '')
    result = ParameterDescriptor(name=param.name, type=_TYPES[type(param.default)],
                                 description=text, read_only=param.read_only)
    bounded = math.isfinite(param.minimum) and math.isfinite(param.maximum)
    if bounded and isinstance(param.default, float):
        result.floating_point_range = [FloatingPointRange(
            from_value=float(param.minimum), to_value=float(param.maximum), step=0.0)]
    elif bounded and isinstance(param.default, int) and not isinstance(param.default, bool):
        result.integer_range = [IntegerRange(from_value=int(param.minimum),
                                             to_value=int(param.maximum), step=1)]
    return result


Check = Callable[[dict[str, Value]], str]
"""A whole-node check of the values after a change: '' if fine, else the reason."""


_KINDS = {bool: 'true or false', int: 'an integer',
          float: 'a double (a number with a decimal point: 5.0, not 5)', str: 'a string'}
"""What a parameter of each default's type takes, for the refusal of a value of another type."""


class ParameterTable:
    """A node's declared parameters: on-set checks (no side effects), post-set handlers.

    Every refused set at run time is reported through ``rejections`` (input ``parameters``):
    the per-parameter problems (unknown name, read-only, type, range, finiteness, choices) before
    rclpy's own descriptor checks, which would refuse some of them first without a word to us;
    the whole-node check's refusals where it runs, in the on-set callback.
    """

    def __init__(self, node: Node, params: Sequence[Param], *, rejections: Rejections,
                 check: Check | None = None,
                 on_change: Callable[[dict[str, Value]], None] | None = None) -> None:
        self.node = node
        self.params = {param.name: param for param in params}
        self.values: dict[str, Value] = {}
        self.rejections = rejections
        self._check = check
        self._on_change = on_change
        self._declaring = True
        node.add_pre_set_parameters_callback(self._screen)
        node.add_on_set_parameters_callback(self._validate)
        node.add_post_set_parameters_callback(self._applied)
        unknown = sorted(set(node._parameter_overrides) - set(self.params) - {'use_sim_time'})
        if unknown:
            raise BalancerError(f'{node.get_name()}: unknown parameter(s) {", ".join(unknown)}; '
                                f'it takes: {", ".join(self.params)}')
        for param in params:
            value = node.declare_parameter(param.name, param.default, descriptor(param)).value
            self.values[param.name] = value
        self._declaring = False
        reason = self._check(dict(self.values)) if self._check else ''
        if reason:
            raise BalancerError(f'{node.get_name()}: {reason}')

    def __getitem__(self, name: str) -> Any:
        return self.values[name]

    def problem(self, parameter: Parameter) -> str:
        """Why this one value is refused ('' if fine): unknown, read-only, type, range, choice."""
        param = self.params.get(parameter.name)
        if param is None:
            if self.node.has_parameter(parameter.name):
                return ''  # one of rclpy's own (use_sim_time)
            return (f'{parameter.name} is not a parameter of {self.node.get_name()} '
                    f'(its parameters: {", ".join(self.params)})')
        if param.read_only:
            return (f'{param.name} is read-only: it builds the node, so it is given at start-up '
                    f'(--params-file)')
        if parameter.type_ != Parameter.Type.from_parameter_value(param.default):
            unit = f' ({param.unit})' if param.unit else ''
            return (f'{param.name}{unit} must be {_KINDS[type(param.default)]}, got '
                    f'{parameter.value!r}')
        return param.problem(parameter.value)

    def _screen(self, parameters: list[Parameter]) -> list[Parameter]:
        """Pre-set callback: report the first refused value; the list goes on unchanged."""
        for parameter in parameters:
            reason = self.problem(parameter)
            if reason:
                self._reject(parameter.name, parameter.value, reason)
                break
        return parameters

    def _reject(self, name: str, value: Any, reason: str) -> None:
        kept = f'{name} = {self.values[name]!r}' if name in self.values else 'all parameters'
        self.rejections.reject('parameters', reason, parameter=name, value=repr(value),
                               kept=kept)

    def _validate(self, parameters: list[Parameter]) -> SetParametersResult:
        """On-set callback: refuse with the reason (the per-parameter ones reported by _screen,
        which does not run while the parameters are declared at start-up)."""
        proposed = dict(self.values)
        for parameter in parameters:
            param = self.params.get(parameter.name)
            if param is None:
                continue
            reason = param.problem(parameter.value)
            if reason:
                return SetParametersResult(successful=False, reason=reason)
            proposed[parameter.name] = parameter.value
        if not self._declaring and self._check is not None:
            reason = self._check(proposed)
            if reason:
                changed = [p for p in parameters if p.name in self.params]
                self._reject(', '.join(p.name for p in changed),
                             ', '.join(repr(p.value) for p in changed), reason)
                return SetParametersResult(successful=False, reason=reason)
        return SetParametersResult(successful=True)

    def _applied(self, parameters: list[Parameter]) -> None:
        changed = {p.name: p.value for p in parameters if p.name in self.params}
        self.values.update(changed)
        if changed and not self._declaring and self._on_change is not None:
            self._on_change(changed)

    def group(self, prefix: str) -> dict[str, Value]:
        """The values under ``prefix.`` with the prefix taken off."""
        start = len(prefix) + 1
        return {name[start:]: value for name, value in self.values.items()
                if name.startswith(prefix + '.')}


