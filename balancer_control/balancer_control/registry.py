"""The controller registry: every control law installed, found through Python entry points.

A control law is a :class:`~balancer_control.controllers.base.Controller` subclass registered in
the entry-point group ``balancer_control.controllers`` under its registry name. This package
registers its six laws in its own setup.py; any other installed package can add its own the same
way (``entry_points={'balancer_control.controllers': ['hip_pd = my_pkg.hip_pd:HipPd']}``), and the
controller node, ``balancer-sim`` and the docs pick it up without this repository being edited.
"""

from __future__ import annotations

import re
import warnings
from collections.abc import Mapping
from importlib.metadata import EntryPoint, entry_points
from typing import Any

from balancer_control.controllers.base import Controller
from balancer_plant.errors import BalancerError, ParameterError
from balancer_plant.model import RobotModel

ENTRY_POINT_GROUP = 'balancer_control.controllers'
"""The entry-point group a package registers its controllers in (name = registry name)."""
PACKAGE = 'balancer_control'
"""The distribution whose laws come first, in the order its setup.py lists them."""


def _canonical(name: str) -> str:
    """A distribution name as PEP 503 compares them (metadata may spell it balancer-control)."""
    return re.sub(r'[-_.]+', '-', name).lower()


def _is_ours(point: EntryPoint) -> bool:
    """Whether an entry point comes from this package's own distribution."""
    return point.dist is not None and _canonical(point.dist.name) == _canonical(PACKAGE)


class RegistryError(BalancerError):
    """The controllers cannot be found (balancer_control is not installed)."""


def _load(point: EntryPoint) -> type[Controller] | None:
    """The class an entry point names, or None (with a warning) if it is not a usable law."""
    where = f'{point.name} = {point.value}'
    try:
        cls = point.load()
    except Exception as error:
        warnings.warn(f'{ENTRY_POINT_GROUP}: {where} cannot be loaded: {error}', stacklevel=3)
        return None
    if not (isinstance(cls, type) and issubclass(cls, Controller)):
        warnings.warn(f'{ENTRY_POINT_GROUP}: {where} is not a Controller subclass', stacklevel=3)
        return None
    if getattr(cls, 'name', None) != point.name:
        warnings.warn(f'{ENTRY_POINT_GROUP}: {where}: the class is named '
                      f'{getattr(cls, "name", None)!r}, not {point.name!r}', stacklevel=3)
        return None
    return cls


def discover() -> dict[str, type[Controller]]:
    """Every installed controller by registry name: this package's first, then the others'.

    A name registered twice keeps its first registration (with a warning about the second).
    """
    points = list(entry_points(group=ENTRY_POINT_GROUP))
    own = [point for point in points if _is_ours(point)]
    if not own:
        raise RegistryError(f'no {ENTRY_POINT_GROUP} entry points from {PACKAGE}: it is not '
                            f'installed (pip install -e ./{PACKAGE}, or source a colcon install)')
    others = sorted((point for point in points if point not in own),
                    key=lambda point: (point.dist.name if point.dist else '', point.name))
    found: dict[str, type[Controller]] = {}
    values: dict[str, str] = {}
    for point in own + others:
        if values.get(point.name) == point.value:
            continue  # the same registration seen twice (an egg-info and a dist-info)
        if point.name in found:
            warnings.warn(f'{ENTRY_POINT_GROUP}: {point.name} is registered twice; the second '
                          f'({point.value}) is ignored', stacklevel=2)
            continue
        cls = _load(point)
        if cls is not None:
            found[point.name], values[point.name] = cls, point.value
    return found


CONTROLLERS: dict[str, type[Controller]] = discover()
"""Every controller installed, by registry name (this package ships six)."""


def controller_class(name: str) -> type[Controller]:
    """The class registered as ``name``, or a ParameterError listing the known names."""
    try:
        return CONTROLLERS[name]
    except KeyError:
        raise ParameterError(f'unknown controller {name!r}; known: '
                             f'{", ".join(CONTROLLERS)}') from None


def make_controller(name: str, model: RobotModel,
                    params: Mapping[str, Any] | None = None) -> Controller:
    """A controller instance by registry name, with its parameters checked."""
    return controller_class(name)(model, params)
