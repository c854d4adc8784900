"""Grizzle, Moog & Chevallereau's nonlinear controller (2005) as compared in Sect. 8, reconstructed.

The output y = (L - L_d) + K (gamma0 - gamma0_d) combines the conjugate momentum L (eq 4) with the
partially integrated momentum gamma0 = q1 + Gamma(q2), gamma0' = L / H11. It has relative degree
three, y''' = A3 + b tau, and the law tau = (v - A3 + r''') / b imposes (s + pole)^3 on y; the
zero dynamics are gamma0~' = -(K / H11) gamma0~. Derivation and choices: docs/comparison.md.

Balance range (:mod:`balancer_control.balance_range`): where eq (14) allows the target (b* =
-g K / det H is then non-zero), the closed loop linearised there is (s + pole)^3 (s + K/H11),
stable: for Table 1 all of |q2d| <= pi. The singularity of b away from the target is a property
of the motion, refused while running (ControllerSingularityError), not of the target.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from typing import Any, ClassVar

from balancer_control.controllers.base import (
    LAW_GRIZZLE,
    CompiledLaw,
    Controller,
    ParameterSpec,
    Reference,
    pole_spec,
)
from balancer_control.gains import balance_coefficients
from balancer_plant.dynamics import Constants, forward_dynamics, mass_matrix
from balancer_plant.errors import BalancerError
from balancer_plant.jit import jitable
from balancer_plant.model import JointState, RobotModel

SINGULARITY_FRACTION = 0.1
"""|b| below this fraction of its value at the target (or of the other sign) is refused."""

DERIVATIVE_STEP = 1e-2
"""Step (rad) of the finite differences of L_d / q2d' and gamma0_d in q2d, for trajectories."""


class ControllerSingularityError(BalancerError, ArithmeticError):
    """The control law is at (or near) its singularity and would command an absurd torque."""


def gamma_offset(model: RobotModel, q2: float) -> float:
    """Gamma(q2) = integral of H12/H11 from 0 to q2, so that d(q1 + Gamma)/dt = L / H11 (eq 4)."""
    return gamma(model.constants, q2)


@jitable
def gamma(k: Constants, q2: float) -> float:
    """:func:`gamma_offset` for the constants ``k`` (c1 = k[1], c2 = k[2], c3 = k[3])."""
    big_a, big_b = k[1] + k[2], 2.0 * k[3]
    root = math.sqrt(big_a * big_a - big_b * big_b)
    turns = round(q2 / (2.0 * math.pi))
    x = q2 - 2.0 * math.pi * turns
    half = 0.5 * x
    if abs(abs(x) - math.pi) < 1e-12:
        inner = math.copysign(0.5 * math.pi, x)
    else:
        inner = math.atan(math.sqrt((big_a - big_b) / (big_a + big_b)) * math.tan(half))
    per_turn = math.pi + (k[2] - k[1]) * math.pi / root
    return half + (k[2] - k[1]) / root * inner + turns * per_turn


@jitable
def grizzle_output(k: Constants, big_k: float, r0: float, r1: float, r2: float, q1: float,
                   q2: float, w1: float, w2: float
                   ) -> tuple[float, float, float, float, float]:
    """y, y', y'' (reference part r removed), and A3, b of the third derivative of y,
    A3 + b tau, at the state (docs/comparison.md)."""
    g = k[6]
    c3, c4, c5 = k[3], k[4], k[5]
    h11, h12, h22 = mass_matrix(k, q2)
    det = h11 * h22 - h12 * h12
    h11_squared = h11 * h11  # products, not **: numba and CPython round powers differently
    h11_cubed = h11_squared * h11
    s1, s12, s2 = math.sin(q1), math.sin(q1 + q2), math.sin(q2)
    cos1, cos12, cos2 = math.cos(q1), math.cos(q1 + q2), math.cos(q2)
    w12 = w1 + w2
    big_l = h11 * w1 + h12 * w2
    g1 = g * (c4 * cos1 + c5 * cos12)
    y0 = big_l + big_k * (q1 + gamma(k, q2))
    y1 = -g1 + big_k * big_l / h11
    y2 = (g * (c4 * s1 * w1 + c5 * s12 * w12)
          + big_k * (-g1 / h11 + 2.0 * c3 * s2 * big_l * w2 / h11_squared))
    df_dw1 = g * (c4 * s1 + c5 * s12) + 2.0 * big_k * c3 * s2 * w2 / h11
    df_dw2 = g * c5 * s12 + 2.0 * big_k * c3 * s2 * (h12 * w2 + big_l) / h11_squared
    df_dq1 = (g * (c4 * cos1 * w1 + c5 * cos12 * w12)
              + big_k * g * (c4 * s1 + c5 * s12) / h11)
    df_dq2 = g * c5 * cos12 * w12 + big_k * (
        g * c5 * s12 / h11 - 2.0 * c3 * s2 * g1 / h11_squared
        + 2.0 * c3 * w2 * ((cos2 * big_l - c3 * s2 * s2 * (2.0 * w1 + w2)) / h11_squared
                           + 4.0 * c3 * s2 * s2 * big_l / h11_cubed))
    a1, a2 = forward_dynamics(k, q1, q2, w1, w2, 0.0)
    a3 = df_dq1 * w1 + df_dq2 * w2 + df_dw1 * a1 + df_dw2 * a2
    b = (-df_dw1 * h12 + df_dw2 * h11) / det
    return y0 - r0, y1 - r1, y2 - r2, a3, b


@jitable
def grizzle_singular(b: float, b_target: float) -> bool:
    """Whether |b| is below SINGULARITY_FRACTION of its value at the target (or changed sign)."""
    return b * b_target <= 0.0 or abs(b) < SINGULARITY_FRACTION * abs(b_target)


@jitable
def grizzle_torque(pole: float, y0: float, y1: float, y2: float, a3: float, b: float,
                   r3: float) -> float:
    """tau = (v - A3 + r3) / b with v = -3p y'' - 3p^2 y' - p^3 y (r3: the reference's third
    derivative)."""
    v = -3.0 * pole * y2 - 3.0 * pole * pole * y1 - pole * pole * pole * y0
    return (v - a3 + r3) / b


def derivatives(f: Callable[[float], float], x: float, h: float) -> tuple[float, float, float]:
    """First three derivatives of a smooth scalar function by five-point central differences."""
    fm2, fm1, f0, fp1, fp2 = (f(x + i * h) for i in (-2, -1, 0, 1, 2))
    return ((fm2 - 8.0 * fm1 + 8.0 * fp1 - fp2) / (12.0 * h),
            (-fm2 + 16.0 * fm1 - 30.0 * f0 + 16.0 * fp1 - fp2) / (12.0 * h * h),
            (-fm2 + 2.0 * fm1 - 2.0 * fp1 + fp2) / (2.0 * h ** 3))


class GrizzleController(Controller):
    """tau = (v - A3 + r''') / b, v = -3p y'' - 3p^2 y' - p^3 y (Grizzle et al. 2005)."""

    name = 'grizzle'
    summary = ("Grizzle et al. (Sect. 8), reconstructed: output L + K (gamma0 - gamma0_d) of "
               'relative degree three, error-equation eigenvalues at -pole')
    stable_by_design = True
    """Linearised at the target the closed loop is (s + pole)^3 (s + K / H11(q2d))."""
    parameters = (
        pole_spec('the error equation of y has a triple eigenvalue at -pole; paper: 7 (Sect. 8)'),
        ParameterSpec(name='k_gain', default=0.8, unit='N m s/rad', minimum=0.0, maximum=100.0,
                      exclusive_minimum=True,
                      description='the K of Grizzle et al.: zero-dynamics eigenvalue -K/H11(q2d);'
                                  ' too large drives b to zero (singularity) during the motions'),
    )

    def __init__(self, model: RobotModel, params: Mapping[str, Any] | None = None) -> None:
        super().__init__(model, params)
        self.q1d = self.q2d = 0.0
        self.b_target = 0.0
        self.r = (0.0, 0.0, 0.0, 0.0)
        """The reference part of y and its first three derivatives: L_d + K gamma0_d."""
        self._last: dict[str, float] = {}

    def _retarget(self, reference: Reference) -> None:
        coeffs = balance_coefficients(self.model, reference.q2)
        h11, h12, h22 = self.model.mass_matrix(reference.q2)
        big_k = self.params['k_gain']
        q2d = reference.q2
        self.q1d, self.q2d = coeffs.q1d, q2d
        self.b_target = -coeffs.g * coeffs.K / (h11 * h22 - h12 * h12)
        n0 = self.model.balanced_q1(q2d) + gamma_offset(self.model, q2d)
        if reference.is_setpoint:
            self.r = (big_k * n0, 0.0, 0.0, 0.0)
            return
        m0 = self.model.balanced_angular_momentum(q2d, 1.0)
        m1, m2, m3 = derivatives(lambda s: self.model.balanced_angular_momentum(s, 1.0), q2d,
                                 DERIVATIVE_STEP)
        n1, n2, n3 = derivatives(
            lambda s: self.model.balanced_q1(s) + gamma_offset(self.model, s), q2d,
            DERIVATIVE_STEP)
        w, a, j = reference.q2_dot, reference.q2_ddot, reference.q2_dddot
        ld = (m0 * w, m1 * w * w + m0 * a, m2 * w ** 3 + 3.0 * m1 * w * a + m0 * j,
              m3 * w ** 4 + 6.0 * m2 * w * w * a + 3.0 * m1 * a * a + 4.0 * m1 * w * j)
        nd = (n0, n1 * w, n2 * w * w + n1 * a, n3 * w ** 3 + 3.0 * n2 * w * a + n1 * j)
        self.r = (ld[0] + big_k * nd[0], ld[1] + big_k * nd[1], ld[2] + big_k * nd[2],
                  ld[3] + big_k * nd[3])

    def output(self, state: JointState) -> tuple[float, float, float, float, float]:
        """y, y', y'' (reference removed), and A3, b (:func:`grizzle_output`), at ``state``."""
        r0, r1, r2, _ = self.r
        return grizzle_output(self.model.constants, self.params['k_gain'], r0, r1, r2, *state)

    def torque(self, state: JointState) -> float:
        """Input-output linearisation of y: tau = (v - A3 + r''') / b.

        Raises ControllerSingularityError where |b| has fallen below SINGULARITY_FRACTION of its
        value at the target (or changed sign): the torque would grow without bound.
        """
        self.require_reference()
        p = self.params['pole']
        y0, y1, y2, a3, b = self.output(state)
        if grizzle_singular(b, self.b_target):
            raise ControllerSingularityError(
                f'{self.name}: decoupling term b = {b:.4g} (y\'\'\' = A3 + b tau) is below '
                f'{SINGULARITY_FRACTION:g} of its value {self.b_target:.4g} at the target '
                f'q2d = {self.q2d:.4g} rad, at q1 = {state.q1:.4g} rad, q2 = {state.q2:.4g} rad, '
                f'L = {self.model.angular_momentum(state):.4g} kg m^2/s: the law is near its '
                f"singularity; lower k_gain (now {self.params['k_gain']:g} N m s/rad)")
        tau = grizzle_torque(p, y0, y1, y2, a3, b, self.r[3])
        self._last = {'y': y0, 'y_dot': y1, 'y_ddot': y2, 'A3': a3, 'b': b, 'torque': tau}
        return tau

    LAW_METHODS: ClassVar[tuple[str, ...]] = ('torque', 'output')

    def _compiled_law(self) -> CompiledLaw:
        """The law with this reference's r and b at the target."""
        r0, r1, r2, r3 = self.r
        return CompiledLaw(LAW_GRIZZLE, (self.params['pole'], self.params['k_gain'], r0, r1, r2,
                                         r3, self.b_target, 0.0))

    def report(self) -> dict[str, float]:
        """y, y', y'', A3, b of the last step, b at the target and the target itself."""
        return {**self._last, 'b_target': self.b_target, 'q1d': self.q1d, 'q2d': self.q2d,
                'r': self.r[0]}
