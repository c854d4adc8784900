"""Gain design of the angular-momentum controllers by pole placement (Sects. 4-5, eqs 13-23).

The closed loop of eq (12) linearised about a balanced configuration has the characteristic
polynomial (13), whose coefficients depend on the target through the quantities of eq (14).
Placing all four poles at -p gives the gains of eqs (21)-(23).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from balancer_plant.checks import check_number
from balancer_plant.errors import TargetError
from balancer_plant.model import RobotModel

NEUTRAL_TOLERANCE = 1e-3
"""|gamma2| below this fraction of g (c4 + c5) is treated as neutral balance (gamma2 = 0)."""

UNCONTROLLABLE_TOLERANCE = 1e-4
"""|G_V| = |K| / (r H11) below this is treated as uncontrollable (K = 0); G_V is the dimensionless
velocity gain of Appendix II (eq 39; about -0.17 upright for Table 1).

Both tolerances exist because the gains grow like 1/gamma2 and 1/K: a target that is merely close
to neutral or uncontrollable would command absurd torques, so it is refused as well.
"""


@dataclass(frozen=True)
class BalanceCoefficients:
    """The target-dependent quantities of eq (14), at the balanced configuration (q1d, q2d)."""

    q1d: float
    q2d: float
    a: float
    """Determinant of the mass matrix at q2d (a of eq 14), kg^2 m^4."""
    K: float
    """Controllability coefficient K of eq (14); zero means uncontrollable."""
    beta: float
    gamma1: float
    gamma2: float
    """-g (c4 sin q1d + c5 sin(q1d + q2d)); zero means neutral balance."""
    g: float
    """Acceleration of gravity of the model (m/s^2)."""


MAX_POLE = 1e3
"""Largest pole magnitude p (1/s): the gains grow as p^4 (eq 23) and overflow a float near 1e77;
poles beyond 1000/s are far past what a 1 ms control period can realise anyway."""


def validate_pole(pole: float) -> float:
    """``pole`` as a float if it is a usable magnitude p (poles at -p), else ParameterError."""
    return check_number('pole', pole, minimum=0.0, exclusive_minimum=True, maximum=MAX_POLE,
                        unit='1/s', reason='the poles are placed at -pole; the gains grow as '
                        'pole^4')


def balance_coefficients(model: RobotModel, q2d: float) -> BalanceCoefficients:
    """Evaluate eq (14) at the balanced configuration of hip angle ``q2d``.

    Raises TargetError where the Routh-Hurwitz condition (18) fails: gamma2 = 0 (neutral balance)
    or K = 0 (the robot is uncontrollable there, Appendix II), or for a non-finite ``q2d``.
    """
    if not math.isfinite(q2d):
        raise TargetError(f'q2d must be finite, got {q2d}')
    k = model.k
    q1d = model.balanced_q1(q2d)
    cos2 = math.cos(q2d)
    s1 = math.sin(q1d)
    s12 = math.sin(q1d + q2d)
    a = k.c1 * k.c2 - (k.c3 * cos2) ** 2
    big_k = k.c4 * s1 * (k.c2 + k.c3 * cos2) - k.c5 * s12 * (k.c1 + k.c3 * cos2)
    beta = k.g * (k.c3 * k.c5 * cos2 * s12 - k.c2 * k.c4 * s1)
    gamma1 = k.c1 + k.c2 + 2.0 * k.c3 * cos2
    gamma2 = -k.g * (k.c4 * s1 + k.c5 * s12)
    if abs(gamma2) < NEUTRAL_TOLERANCE * k.g * (k.c4 + k.c5):
        raise TargetError(f'q2d = {q2d:.6g} rad is (close to) a neutral balance: gamma2 = '
                          f'{gamma2:.3g} (eq 14), the CoM is over the foot for every q1')
    r = math.sqrt(k.c4 ** 2 + k.c5 ** 2 + 2.0 * k.c4 * k.c5 * cos2)
    velocity_gain = -big_k / (r * gamma1)
    if abs(velocity_gain) < UNCONTROLLABLE_TOLERANCE:
        raise TargetError(f'q2d = {q2d:.6g} rad is (close to) uncontrollable: K = {big_k:.3g} '
                          f'(eq 14), velocity gain G_V = {velocity_gain:.3g} (eq 39): the hip '
                          'torque has no effect on the CoM there (Appendix II)')
    return BalanceCoefficients(q1d=q1d, q2d=q2d, a=a, K=big_k, beta=beta,
                               gamma1=gamma1, gamma2=gamma2, g=k.g)


@dataclass(frozen=True)
class AngularMomentumGains:
    """Gains of eq (12): virtual spring ks (N m/rad), and kp, kd, kdd on L, L', L''."""

    ks: float
    kp: float
    kd: float
    kdd: float


def pole_placement_gains(coeffs: BalanceCoefficients, pole: float) -> AngularMomentumGains:
    """Gains of eqs (21)-(23): all four closed-loop poles at -pole."""
    p = validate_pole(pole)
    g_k = coeffs.g * coeffs.K
    ks = coeffs.a * p ** 4 / coeffs.gamma2
    return AngularMomentumGains(
        ks=ks,
        kp=4.0 * p ** 3 * coeffs.a / g_k,
        kd=(6.0 * p ** 2 * coeffs.a - coeffs.beta - coeffs.gamma1 * ks) / g_k,
        kdd=4.0 * p * coeffs.a / g_k,
    )


def characteristic_polynomial(coeffs: BalanceCoefficients,
                              gains: AngularMomentumGains) -> np.ndarray:
    """Coefficients of eq (13), highest power first, divided by a (monic)."""
    c = coeffs
    g = c.g
    poly = np.array([c.a, g * c.K * gains.kdd, g * c.K * gains.kd + c.beta + c.gamma1 * gains.ks,
                     g * c.K * gains.kp, c.gamma2 * gains.ks])
    return poly / c.a


@dataclass(frozen=True)
class Gains2012:
    """Gains of the 2012 law, eq (11), with the pole its mechanism fixes (Sect. 3.1)."""

    kp: float
    kd: float
    kdd: float
    mechanism_pole: float
    """p0 with p0^4 = g^2 c4 c5 sin q1d sin(q1d + q2d) / a: the product of the four poles."""
    fourth_pole: float
    """Magnitude of the pole left over once three are placed at -pole: p0^4 / pole^3."""


def gains_2012(coeffs: BalanceCoefficients, c4: float, c5: float, pole: float) -> Gains2012:
    """Pole placement for eq (11): three poles at -pole, the fourth where the mechanism puts it.

    Linearised, the mismatch tau_g^d - tau_g of eq (11) acts as a virtual spring of fixed stiffness
    ks_eq = g^2 c4 c5 sin q1d sin(q1d+q2d) / gamma2 plus a shift of kd by g c5 sin(q1d+q2d)/gamma2,
    so the constant term of eq (13), and with it the product of the four poles, is not a free
    design choice. With three free gains we place three poles at -pole; the fourth lands at
    -p0^4 / pole^3. (pole = p0 puts all four at -p0.) Needs sin q1d sin(q1d+q2d) > 0: limitation 1
    of Sect. 3.1, both links pointing upward.
    """
    p = validate_pole(pole)
    g = coeffs.g
    s1 = math.sin(coeffs.q1d)
    s12 = math.sin(coeffs.q1d + coeffs.q2d)
    if s1 * s12 <= 1e-6:
        raise TargetError(f'q2d = {coeffs.q2d:.6g} rad: the 2012 controller (eq 11) balances only '
                          'with both links pointing upward, sin q1d > 0 and sin(q1d + q2d) > 0 '
                          f'(Sect. 3.1); here they are {s1:.3g} and {s12:.3g}')
    ks_eq = g * g * c4 * c5 * s1 * s12 / coeffs.gamma2
    p0_4 = coeffs.gamma2 * ks_eq / coeffs.a
    r = p0_4 / p ** 3
    a3, a2, a1 = 3.0 * p + r, 3.0 * p * p + 3.0 * p * r, p ** 3 + 3.0 * p * p * r
    g_k = g * coeffs.K
    return Gains2012(
        kp=coeffs.a * a1 / g_k,
        kd=((coeffs.a * a2 - coeffs.beta - coeffs.gamma1 * ks_eq) / g_k
            + g * c5 * s12 / coeffs.gamma2),
        kdd=coeffs.a * a3 / g_k,
        mechanism_pole=p0_4 ** 0.25,
        fourth_pole=r,
    )
