"""Frozen parameter dataclasses as flat ``prefix.field`` values (ROS parameters) and back. Pure.

The bringup flattens a scenario's robot and actuator into a node's parameters; the node rebuilds
the same dataclasses from them, so every check of the dataclasses applies to ROS parameters too.
"""

from __future__ import annotations

import dataclasses
import typing
from collections.abc import Mapping
from typing import Any, TypeVar

from balancer_plant.errors import BalancerError, ParameterError

T = TypeVar('T')

UNITS: dict[str, str] = {
    'm1': 'kg', 'm2': 'kg', 'l1': 'm', 'l2': 'm', 'lc1': 'm', 'lc2': 'm', 'I1': 'kg m^2',
    'I2': 'kg m^2', 'g': 'm/s^2', 'hip_inertia': 'kg m^2', 'resistance': 'ohm',
    'inductance': 'H', 'torque_constant': 'N m/A', 'speed_constant_rpm_per_v': 'rpm/V',
    'rotor_inertia': 'kg m^2', 'ratio': '1', 'efficiency': '1', 'creep_speed': 'rad/s',
    'kp': 'V s/rad', 'ki': 'V/rad', 'voltage_limit': 'V', 'substeps': '1'}
"""Units of the dataclass fields that become parameters (Table 1, Table 2, the servo)."""


def flatten(obj: Any, prefix: str) -> dict[str, Any]:
    """``{prefix.field[.sub]: value}`` of a (nested) dataclass instance."""
    out: dict[str, Any] = {}
    for item in dataclasses.fields(obj):
        if not item.init or not item.compare:
            continue
        value = getattr(obj, item.name)
        name = f'{prefix}.{item.name}'
        if dataclasses.is_dataclass(value):
            out.update(flatten(value, name))
        else:
            out[name] = value
    return out


def rebuild(cls: type[T], values: Mapping[str, Any], prefix: str) -> T:
    """The dataclass ``cls`` from the flat values under ``prefix`` (missing fields: defaults)."""
    hints = typing.get_type_hints(cls)
    kwargs: dict[str, Any] = {}
    for item in dataclasses.fields(cls):  # type: ignore[arg-type]
        if not item.init or not item.compare:
            continue
        name = f'{prefix}.{item.name}'
        kind = hints[item.name]
        if isinstance(kind, type) and dataclasses.is_dataclass(kind):
            kwargs[item.name] = rebuild(kind, values, name)
        elif name in values:
            kwargs[item.name] = values[name]
    try:
        return cls(**kwargs)
    except BalancerError as error:
        raise ParameterError(f'{prefix}: {error}') from None
