"""Reading typed, unit-checked fields out of a parsed YAML mapping, naming the field on error.

Angles are written as a number in radians (REP 103) or as a string with a unit, ``'-90 deg'`` or
``'1.5708 rad'``; other quantities are numbers in SI units. Every error names the offending field
by its path in the file, e.g. ``command[1].at``.
"""

from __future__ import annotations

import math
from collections.abc import Hashable, Mapping
from pathlib import Path
from typing import Any

import yaml

from balancer_plant.checks import Limits
from balancer_plant.errors import BalancerError

ANGLE_UNITS = {'rad': 1.0, 'deg': math.pi / 180.0}


class ScenarioError(BalancerError, ValueError):
    """A scenario or parameter file is malformed; the message names the file and the field."""


MAX_FILE_BYTES = 16 * 1024 * 1024
"""Largest scenario, params or trajectory file read (16 MiB): the shipped ones are a few kB."""


class _UniqueKeyLoader(yaml.SafeLoader):
    """yaml.SafeLoader that refuses a mapping with the same key twice (YAML 1.2 forbids it; PyYAML
    would silently keep the last one)."""


def _unique_mapping(loader: _UniqueKeyLoader, node: yaml.MappingNode) -> dict[Hashable, Any]:
    """A mapping node as a dict, or ConstructorError at the second occurrence of a key."""
    seen: set[Hashable] = set()
    for key_node, _ in node.value:
        key = loader.construct_object(key_node, deep=True)  # type: ignore[no-untyped-call]
        if isinstance(key, Hashable) and key in seen:
            raise yaml.constructor.ConstructorError(
                None, None, f'duplicate key {key!r}', key_node.start_mark)
        if isinstance(key, Hashable):
            seen.add(key)
    return dict(loader.construct_mapping(node, deep=True))


_UniqueKeyLoader.add_constructor(yaml.resolver.BaseResolver.DEFAULT_MAPPING_TAG, _unique_mapping)


def load_yaml(text: str, where: str) -> Any:
    """Parse YAML text, refusing duplicate keys; errors name ``where`` (the file)."""
    try:
        return yaml.load(text, Loader=_UniqueKeyLoader)
    except yaml.YAMLError as error:
        raise ScenarioError(f'{where}: not valid YAML: {error}') from None


def read_text_file(path: Path, where: str) -> str:
    """A text file's contents: UTF-8, at most MAX_FILE_BYTES; errors name ``where``."""
    try:
        with path.open('rb') as stream:
            data = stream.read(MAX_FILE_BYTES + 1)
    except OSError as error:
        raise ScenarioError(f'{where}: cannot read {path}: {error.strerror}') from None
    if len(data) > MAX_FILE_BYTES:
        raise ScenarioError(f'{where}: {path} is larger than {MAX_FILE_BYTES // 2**20} MiB; '
                            f'not a scenario, params or trajectory file')
    try:
        return data.decode('utf-8')
    except UnicodeDecodeError as error:
        raise ScenarioError(f'{where}: {path} is not UTF-8 text (byte {error.start}: '
                            f'{error.reason})') from None


def read_yaml_file(path: Path, where: str) -> Any:
    """A YAML file parsed (see :func:`read_text_file`, :func:`load_yaml`)."""
    return load_yaml(read_text_file(path, where), where)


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
                 exclusive_minimum: bool = False, maximum: float = math.inf,
                 reason: str = '') -> float:
    """A finite number within range (the check of :class:`Limits`), else ScenarioError."""
    limits = Limits(minimum, maximum, exclusive_minimum, unit=unit, reason=reason)
    problem = limits.problem(value)
    if problem == 'type':
        hint = f' in {unit}' if unit else ''
        raise ScenarioError(f'{where}: expected a number{hint}, got {value!r}')
    if problem == 'finite':
        raise ScenarioError(f'{where}: must be finite, got {value!r}')
    if problem:
        why = f' ({reason})' if reason else ''
        raise ScenarioError(f'{where}: must be {limits.bound_text(problem)}, '
                            f'got {float(value):g}{why}')
    return float(value)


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
