"""The controller registry: name -> class. A new controller is one module plus one entry here."""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

from balancer_control.controllers.angular_momentum import (
    AngularMomentum2012Controller,
    AngularMomentumController,
)
from balancer_control.controllers.angular_momentum_integral import (
    AngularMomentumIntegralController,
)
from balancer_control.controllers.base import Controller
from balancer_control.controllers.berkemeier_fearing import BerkemeierFearingController
from balancer_control.controllers.grizzle import GrizzleController
from balancer_control.controllers.lqr import LqrController
from balancer_plant.errors import ParameterError
from balancer_plant.model import RobotModel

CONTROLLERS: dict[str, type[Controller]] = {
    cls.name: cls for cls in (
        AngularMomentumController,
        AngularMomentum2012Controller,
        LqrController,
        BerkemeierFearingController,
        GrizzleController,
        AngularMomentumIntegralController,
    )
}
"""Every controller the project ships, by registry name."""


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
