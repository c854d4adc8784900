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

from balancer_plant.errors import BalancerError, ParameterError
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
    limits += param.bounds()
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


def parameter_help(params: Sequence[Param]) -> str:
    """A node's ``--help`` epilog: every parameter with its default, unit, range, and whether it
    can be set at run time (the descriptor's text, from the same Param table)."""
    lines = ['parameters (--ros-args -p NAME:=VALUE or --params-file FILE; '
             '* = settable at run time):']
    for param in params:
        tunable = '*' if not param.read_only else ' '
        lines.append(f' {tunable}{param.name} (default {param.default!r}): '
                     f'{descriptor(param).description}')
    return '\n'.join(lines)


Check = Callable[[dict[str, Value]], str]
"""A whole-node check of the values after a change: '' if fine, else the reason."""

NODE_OPTIONS: dict[str, Any] = {'automatically_declare_parameters_from_overrides': True}
"""The Node options a node with a ParameterTable is made with: rclpy declares every override
(params file, ``-p``, ``parameter_overrides``) as given, and the table reads them back through
the public parameter API, checks their names and types, and declares them again with their
descriptors."""
ROS_OWN = frozenset({'use_sim_time', 'start_type_description_service'})
"""The parameters rclpy declares on every node (in no table)."""
STAND_IN = 'use_sim_time'
"""rclpy's own run-time settable parameter, which stands in for an unknown name (see
ParameterTable)."""


class ParameterTable:
    """A node's declared parameters: on-set checks (no side effects), post-set handlers.

    The node must be made with :data:`NODE_OPTIONS`. At start-up an unknown name or a value of
    the wrong type is a BalancerError naming it (the node exits 2); an integer for a double is
    the double (:meth:`Param.coerce`), at start-up and at run time. Every refused set at run time
    is reported through ``rejections`` (input ``parameters``), and its reason is the table's own,
    also for an unknown name (which rclpy would refuse before any callback of ours runs, with
    "Invalid access to undeclared parameter(s)": the pre-set callback stands rclpy's own
    ``use_sim_time`` in for it, and the on-set callback refuses that with the reason).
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
        self._refusal = ''
        given = {name: node.get_parameter(name).value
                 for name in node.list_parameters([], 0).names if name not in ROS_OWN}
        unknown = sorted(set(given) - set(self.params))
        if unknown:
            raise BalancerError(f'{node.get_name()}: unknown parameter(s) {", ".join(unknown)}; '
                                f'it takes: {", ".join(self.params)}')
        node.add_pre_set_parameters_callback(self._screen)
        node.add_on_set_parameters_callback(self._validate)
        node.add_post_set_parameters_callback(self._applied)
        for param in params:
            value = param.default
            if param.name in given:
                try:
                    value = param.coerce(given[param.name])
                except ParameterError as error:
                    raise BalancerError(f'{node.get_name()}: parameter {error}') from None
                node.undeclare_parameter(param.name)
            self.values[param.name] = node.declare_parameter(
                param.name, value, descriptor(param), ignore_override=True).value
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
            if parameter.name in ROS_OWN:
                return ''
            return (f'{parameter.name} is not a parameter of {self.node.get_name()} '
                    f'(its parameters: {", ".join(self.params)})')
        if param.read_only:
            return (f'{param.name} is read-only: it builds the node, so it is given at start-up '
                    f'(--params-file)')
        try:
            value = param.coerce(parameter.value)
        except ParameterError as error:
            return str(error)
        return param.problem(value)

    def _screen(self, parameters: list[Parameter]) -> list[Parameter]:
        """Pre-set callback: an integer for a double becomes the double; an unknown name is
        replaced by rclpy's own parameter, refused by _validate with the reason; the first
        refused value is reported."""
        self._refusal = ''
        screened = []
        reported = False
        for given in parameters:
            param = self.params.get(given.name)
            parameter = given
            if (param is not None and isinstance(param.default, float)
                    and given.type_ == Parameter.Type.INTEGER):
                parameter = Parameter(given.name, Parameter.Type.DOUBLE, float(given.value))
            reason = self.problem(parameter)
            if reason and not reported:
                self._reject(parameter.name, parameter.value, reason)
                reported = True
            if param is None and given.name not in ROS_OWN:
                self._refusal = self._refusal or reason
                parameter = Parameter(STAND_IN, value=self.node.get_parameter(STAND_IN).value)
            screened.append(parameter)
        return screened

    def _reject(self, name: str, value: Any, reason: str) -> None:
        kept = f'{name} = {self.values[name]!r}' if name in self.values else 'all parameters'
        self.rejections.reject('parameters', reason, parameter=name, value=repr(value),
                               kept=kept)

    def _validate(self, parameters: list[Parameter]) -> SetParametersResult:
        """On-set callback: refuse with the reason (the per-parameter ones reported by _screen,
        which does not run while the parameters are declared at start-up)."""
        if self._refusal:
            reason, self._refusal = self._refusal, ''
            return SetParametersResult(successful=False, reason=reason)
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


