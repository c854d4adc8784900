"""The Harnefors-Nee velocity observer of Sect. 7.2 iv, eqs (25)-(26), one per joint.

Eq (26) as printed has the angle estimate inside the bracket; the intended (and Harnefors &
Nee's) update uses the VELOCITY estimate there:

    w(n+1) = w(n) + Ts rho^2 (theta(n) - theta_hat(n))              (25)
    theta_hat(n+1) = theta_hat(n) + Ts (w(n) + 2 rho (theta(n) - theta_hat(n)))   (26)

For the errors against a constant-velocity angle the update is linear with the matrix
[[1 - 2 rho Ts, Ts], [-rho^2 Ts, 1]], whose eigenvalues are both z = 1 - rho Ts: a critically
damped observer, stable exactly for 0 < rho Ts < 2 (0.8 for rho = 200, Ts = 1 ms).
"""

from __future__ import annotations

from balancer_plant.checks import check_number
from balancer_plant.errors import ParameterError
from balancer_plant.jit import jitable

PAPER_RHO = 200.0
"""rho of Sect. 7.2 iv (1/s)."""


def check_observer_gain(rho: float, period: float, *, where: str = 'observer.rho') -> float:
    """Return rho if the observer is stable at this sample period (0 < rho Ts < 2), else raise."""
    rho = check_number(where, rho, minimum=0.0, exclusive_minimum=True, unit='1/s')
    period = check_number('observer period', period, minimum=0.0, exclusive_minimum=True,
                          unit='s')
    if rho * period >= 2.0:
        raise ParameterError(f'{where} = {rho:g} 1/s with Ts = {period:g} s gives rho Ts = '
                             f'{rho * period:g}: the observer (eqs 25-26) has its double pole '
                             f'at z = 1 - rho Ts = {1.0 - rho * period:g}, unstable unless '
                             f'0 < rho Ts < 2 (rho < {2.0 / period:g} 1/s)')
    return rho


@jitable
def observer_step(angle: float, velocity: float, measured: float, rho: float, ts: float
                  ) -> tuple[float, float]:
    """Eqs (25)-(26) once: (theta_hat(n+1), w(n+1)) from theta_hat(n), w(n) and theta(n)."""
    error = measured - angle
    return angle + ts * (velocity + 2.0 * rho * error), velocity + ts * rho * rho * error


class HarneforsNeeObserver:
    """Eqs (25)-(26) for one joint: angle samples in, velocity estimate out."""

    def __init__(self, rho: float, period: float) -> None:
        self.rho = check_observer_gain(rho, period)
        self.period = period
        self.angle: float | None = None
        """theta_hat: the observer's angle state (rad), None before the first sample."""
        self.velocity = 0.0
        """The velocity estimate (rad/s)."""

    def reset(self, angle: float, velocity: float = 0.0) -> None:
        """Start from a known angle and velocity."""
        self.angle = angle
        self.velocity = velocity

    def update(self, measured: float) -> float:
        """Take the sample theta(n); return w(n+1), the estimate after this sample (rad/s).

        The first sample initialises theta_hat to itself, with the velocity estimate zero.
        """
        if self.angle is None:
            self.reset(measured)
        assert self.angle is not None
        self.angle, self.velocity = observer_step(self.angle, self.velocity, measured, self.rho,
                                                  self.period)
        return self.velocity
