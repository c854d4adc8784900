"""Stage (b) of the loop: true state -> what the controller knows (Fig. 7, Sects. 7.2 iii-iv, 7.3).

Encoders (balancer_plant.encoders) turn the true angles into readings; the Harnefors-Nee
observers estimate the velocities from those readings. Each part is optional: without encoders
the readings are the true angles, without observers the velocities are the true ones (Fig. 14:
a biased encoder alone). With neither, the estimate IS the true state (Sect. 7.1).

Beyond the paper, seeded Gaussian noise (:class:`~balancer_plant.noise.MeasurementNoise`, one
row of four draws per sample): the angle noise is added to the readings after the encoders (so
the observers differentiate noisy angles), the rate noise to the rates handed to the controller
(the observers' estimates, or the true rates without observers).
"""

from __future__ import annotations

from dataclasses import dataclass

from balancer_control.observer import HarneforsNeeObserver
from balancer_plant.encoders import Encoder
from balancer_plant.model import JointState
from balancer_plant.noise import MeasurementNoise


@dataclass(frozen=True)
class SensorSample:
    """One sample: the encoder readings and the state estimate handed to the controller."""

    q1_measured: float
    q2_measured: float
    estimate: JointState
    """Measured angles with estimated (or true) velocities."""


class SensorStage:
    """Encoders and velocity observers; None for a part means it is perfect."""

    def __init__(self, encoders: tuple[Encoder, Encoder] | None = None,
                 observer_rho: float | None = None, period: float = 0.001,
                 noise: MeasurementNoise | None = None) -> None:
        self.encoders = encoders
        self.noise = noise
        self._noise = noise.generator() if noise is not None else None
        self.observers: tuple[HarneforsNeeObserver, HarneforsNeeObserver] | None = None
        if observer_rho is not None:
            self.observers = (HarneforsNeeObserver(observer_rho, period),
                              HarneforsNeeObserver(observer_rho, period))

    @property
    def perfect(self) -> bool:
        """True when the estimate is the true state (no encoders, observers, noise: Sect. 7.1)."""
        return self.encoders is None and self.observers is None and self.noise is None

    def sample(self, state: JointState) -> SensorSample:
        """Read the encoders and update the observers at a sample instant."""
        if self.perfect:
            return SensorSample(state.q1, state.q2, state)
        q1, q2 = state.q1, state.q2
        if self.encoders is not None:
            q1, q2 = self.encoders[0].read(q1), self.encoders[1].read(q2)
        noise = None
        if self._noise is not None and self.noise is not None:
            noise = (self._noise.standard_normal(4) * self.noise.sigmas).tolist()
            q1, q2 = q1 + noise[0], q2 + noise[1]
        w1, w2 = state.q1_dot, state.q2_dot
        if self.observers is not None:
            w1, w2 = self.observers[0].update(q1), self.observers[1].update(q2)
        if noise is not None:
            w1, w2 = w1 + noise[2], w2 + noise[3]
        return SensorSample(q1, q2, JointState(q1, q2, w1, w2))
