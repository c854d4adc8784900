"""Seeded Gaussian noise beyond the paper: on what the controller measures, and on the hip torque.

Both are drawn from ``numpy.random.default_rng(seed)`` in a fixed order, so a run is
reproducible and both simulator engines read the same numbers: measurement noise is one
``standard_normal(4)`` row per control period (q1, q2, q1', q2', in that order), torque noise
one ``standard_normal()`` per period, each times its sigma. Drawing one row at a time gives the
same numbers as drawing all of a run's rows at once (:meth:`MeasurementNoise.draws`), which the
compiled loop reads.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from balancer_plant.checks import check_number
from balancer_plant.errors import ParameterError

FloatArray = npt.NDArray[np.float64]


def _check_seed(where: str, seed: int) -> None:
    if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
        raise ParameterError(f'{where}.seed must be a whole number >= 0, got {seed!r}')


@dataclass(frozen=True)
class MeasurementNoise:
    """Standard deviations of the noise added to the measured angles and the rates handed to the
    controller (the angle noise after the encoders, before the observers)."""

    q1: float = 0.0
    """On the measured q1 (rad)."""
    q2: float = 0.0
    """On the measured q2 (rad)."""
    q1_dot: float = 0.0
    """On the q1 rate handed to the controller (rad/s)."""
    q2_dot: float = 0.0
    """On the q2 rate handed to the controller (rad/s)."""
    seed: int = 0
    """Seed of ``numpy.random.default_rng``."""

    def __post_init__(self) -> None:
        for name, unit in (('q1', 'rad'), ('q2', 'rad'), ('q1_dot', 'rad/s'),
                           ('q2_dot', 'rad/s')):
            check_number(f'noise.{name}', getattr(self, name), minimum=0.0, maximum=1e3,
                         unit=unit)
        _check_seed('noise', self.seed)

    @property
    def sigmas(self) -> FloatArray:
        """(q1, q2, q1', q2') standard deviations, the order of a row of draws."""
        return np.array([self.q1, self.q2, self.q1_dot, self.q2_dot], dtype=np.float64)

    def generator(self) -> np.random.Generator:
        """A fresh generator at the start of this noise's sequence."""
        return np.random.default_rng(self.seed)

    def draws(self, samples: int) -> FloatArray:
        """The noise of periods 0..samples-1, shape (samples, 4)."""
        return self.generator().standard_normal((samples, 4)) * self.sigmas

    def describe(self) -> str:
        """One line for reports."""
        return (f'measurement noise q1 {self.q1:g} rad, q2 {self.q2:g} rad, q1_dot '
                f'{self.q1_dot:g} rad/s, q2_dot {self.q2_dot:g} rad/s (seed {self.seed})')


@dataclass(frozen=True)
class TorqueNoise:
    """Standard deviation of the noise added to the hip torque the plant applies."""

    sigma: float = 0.0
    """N m."""
    seed: int = 0
    """Seed of ``numpy.random.default_rng``."""

    def __post_init__(self) -> None:
        check_number('torque_noise.sigma', self.sigma, minimum=0.0, maximum=1e3, unit='N m')
        _check_seed('torque_noise', self.seed)

    def generator(self) -> np.random.Generator:
        """A fresh generator at the start of this noise's sequence."""
        return np.random.default_rng(self.seed)

    def draws(self, samples: int) -> FloatArray:
        """The torque noise of periods 0..samples-1, shape (samples,)."""
        return self.generator().standard_normal(samples) * self.sigma

    def describe(self) -> str:
        """One line for reports."""
        return f'torque noise {self.sigma:g} N m (seed {self.seed})'


def check_torque_response(value: float) -> float:
    """The torque response factor K of tau = tau_prev + K (tau_des - tau_prev), 0 < K <= 1."""
    return check_number('torque_response', value, minimum=0.0, exclusive_minimum=True,
                        maximum=1.0)
