"""The interface every balance controller implements, and its parameter descriptions.

A controller is built from the controller's robot model and a mapping of parameters, is told its
target with :meth:`Controller.set_reference` (a setpoint or one sample of a trajectory), and turns
a state estimate into a hip torque with :meth:`Controller.torque`. :meth:`Controller.report` gives
its internal quantities for logging. Everything is plain Python: the offline simulator and the ROS
controller node call the same methods.
"""

from __future__ import annotations

import math
from abc import ABC, abstractmethod
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any, ClassVar, NamedTuple

import numpy as np
import numpy.typing as npt

from balancer_plant.errors import ParameterError, TargetError
from balancer_plant.model import JointState, RobotModel
from balancer_plant.parameters import Param

ParameterSpec = Param
"""A controller's tunable (name, default, unit, meaning, range) is a :class:`Param`, the same
description the nodes' parameters use (the controller node declares each as ``<law>.<name>``)."""


def pole_spec(description: str, default: float = 7.0) -> ParameterSpec:
    """The ``pole`` parameter most controllers take: a pole magnitude p > 0 (poles at -p), 1/s."""
    return ParameterSpec(name='pole', default=default, unit='1/s', minimum=0.0, maximum=1000.0,
                         exclusive_minimum=True, description=description)


@dataclass(frozen=True)
class Reference:
    """One sample of the hip command: q2d (rad) and its time derivatives (zero for a setpoint)."""

    q2: float
    q2_dot: float = 0.0
    q2_ddot: float = 0.0
    q2_dddot: float = 0.0

    def check(self) -> Reference:
        """Return self if every field is finite, else raise TargetError."""
        for name in ('q2', 'q2_dot', 'q2_ddot', 'q2_dddot'):
            value = getattr(self, name)
            if not math.isfinite(value):
                raise TargetError(f'reference {name} must be finite, got {value}')
        return self

    @property
    def is_setpoint(self) -> bool:
        """True when the command is a fixed configuration (no motion along a trajectory)."""
        return self.q2_dot == 0.0 and self.q2_ddot == 0.0 and self.q2_dddot == 0.0


LAW_ANGULAR_MOMENTUM = 1
"""Compiled law: eq (12), :func:`balancer_control.controllers.angular_momentum.eq12_torque`
with the spring and gravity hip term; params (kp, kd, kdd, ks, L_d, q2d, 0, 0)."""
LAW_ANGULAR_MOMENTUM_2012 = 2
"""Compiled law: eq (11), the same with the feed-forward tau_g^d; params (kp, kd, kdd, 0, 0, q2d,
tau_g^d, 0)."""
LAW_LINEAR = 3
"""Compiled law: tau = tau_eq - K x~ (:func:`~balancer_control.controllers.linear_feedback.
linear_feedback_torque`); params (tau_eq, K1, K2, K3, K4, q1d, q2d, 0)."""

LAW_GRIZZLE = 4
"""Compiled law: Grizzle et al.'s (:mod:`balancer_control.controllers.grizzle`); params (pole,
K, r0, r1, r2, r3, b at the target, 0)."""
LAW_ANGULAR_MOMENTUM_INTEGRAL = 5
"""Compiled law: eq (12) with the momentum observer
(:mod:`balancer_control.controllers.angular_momentum_integral`); params (kp, kd, kdd, ks, L_d,
q2d, ko, 0), with the observer's state in the loop (:data:`LAW_STATE_SLOTS`)."""
LAW_STATE_SLOTS = 10
"""Length of a compiled law's internal state array (the integral controller's observer)."""

LawParameters = tuple[float, float, float, float, float, float, float, float]
"""The eight numbers a compiled law takes (unused ones zero)."""


class CompiledLaw(NamedTuple):
    """A controller's law for the current reference, as the compiled simulator loop runs it."""

    law: int
    """One of the LAW_* codes (see :func:`balancer_control.controllers.laws.law_torque`)."""
    params: LawParameters
    """Its gains and targets, from the controller's own (Python) gain design."""


class Controller(ABC):
    """A balance controller: hip torque from a state estimate and a reference."""

    name: ClassVar[str]
    """Registry name, e.g. ``angular_momentum``."""
    summary: ClassVar[str]
    """One line for ``--help`` and the README."""
    parameters: ClassVar[tuple[ParameterSpec, ...]] = ()
    """The tunables this controller accepts."""
    period: float = 0.001
    """Control period Ts (s) for controllers with internal state; whoever runs it may set it."""
    stable_by_design: ClassVar[bool] = False
    """True when a successful :meth:`set_reference` guarantees that the closed loop linearised at
    the target is stable (the gain design places its poles), so the arrival check of
    :mod:`balancer_control.balance_range` need not differentiate it; False (the default, for a
    new controller) has that check compute the closed-loop eigenvalues instead."""

    def __init__(self, model: RobotModel, params: Mapping[str, Any] | None = None) -> None:
        self.model = model
        self.params = self.resolve_parameters(params or {})
        self.reference: Reference | None = None

    @classmethod
    def resolve_parameters(cls, params: Mapping[str, Any]) -> dict[str, float]:
        """Defaults overlaid with ``params``, each checked; unknown names raise ParameterError."""
        known = {spec.name: spec for spec in cls.parameters}
        unknown = sorted(set(params) - set(known))
        if unknown:
            names = ', '.join(known) or 'none'
            raise ParameterError(f'{cls.name}: unknown parameter(s) {", ".join(unknown)}; '
                                 f'it takes: {names}')
        return {name: spec.check(params.get(name, spec.default), owner=cls.name)
                for name, spec in known.items()}

    def set_reference(self, reference: Reference) -> None:
        """Retarget to a setpoint or trajectory sample; on TargetError the old target is kept."""
        reference.check()
        self._retarget(reference)
        self.reference = reference

    def require_reference(self) -> Reference:
        """The current reference, or a clear error if none was given yet."""
        if self.reference is None:
            raise TargetError(f'{self.name}: no reference set; call set_reference first')
        return self.reference

    def reset(self) -> None:  # noqa: B027 - a hook: most controllers have no state to clear
        """Clear internal state (integrators, observers); stateless controllers have none."""

    LAW_METHODS: ClassVar[tuple[str, ...]] = ()
    """The methods a compiled law (:meth:`_compiled_law`) reproduces: a subclass that overrides
    one of them, or ``compiled_law``, changes the law and runs in Python."""

    @classmethod
    def _law_owner(cls) -> type[Controller] | None:
        """The class whose :meth:`_compiled_law` this one inherits (None: no compiled law)."""
        return next((c for c in cls.__mro__
                     if c is not Controller and '_compiled_law' in vars(c)), None)

    @classmethod
    def has_compiled_law(cls) -> bool:
        """Whether :meth:`compiled_law` gives a law (False: the simulator runs it in Python):
        this class uses its law owner's definitions of every method the law reproduces."""
        owner = cls._law_owner()
        return owner is not None and all(
            getattr(cls, name) is getattr(owner, name)
            for name in ('compiled_law', *owner.LAW_METHODS))

    def compiled_law(self) -> CompiledLaw | None:
        """The law for the current reference as plain numbers, for the compiled simulator loop.

        None means this controller has no compiled law (none is defined, or a subclass changed
        the law), so the simulator runs it in Python. A law given here must compute exactly
        what :meth:`torque` computes, by calling the same scalar functions.
        """
        if self._law_owner() is None:
            return None
        self.require_reference()
        return self._compiled_law() if self.has_compiled_law() else None

    def _compiled_law(self) -> CompiledLaw:
        """The numbers of the compiled law, for a controller that defines one (its subclasses
        inherit it while they keep :data:`LAW_METHODS`)."""
        raise NotImplementedError(f'{self.name} defines no compiled law')

    def law_state(self) -> npt.NDArray[np.float64]:
        """The compiled law's internal state (:data:`LAW_STATE_SLOTS` numbers; zeros for a
        stateless law), as the compiled loop starts from it."""
        return np.zeros(LAW_STATE_SLOTS)

    def load_law_state(self, state: npt.NDArray[np.float64]) -> None:  # noqa: B027 - a hook
        """Take back the compiled loop's law state (stateless laws have none)."""

    @abstractmethod
    def _retarget(self, reference: Reference) -> None:
        """Prepare for a new reference (e.g. recompute gains); raise TargetError to refuse it."""

    @abstractmethod
    def torque(self, state: JointState) -> float:
        """Hip torque (N m) for a state estimate, towards the current reference."""

    @abstractmethod
    def report(self) -> dict[str, float]:
        """Internal quantities of the last :meth:`torque` call, for logging (SI units)."""
